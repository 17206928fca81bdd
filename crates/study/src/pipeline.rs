//! Runs the study: for each controller, every stage of the spec in order (§3.7–3.8).
//!
//! - Scenario files are read from the scenarios folder (`models/study`) and written, with
//!   every file path made absolute and the study's own `.par` files (`<ctrl>-….par`)
//!   pointing into the study folder, to `OUT/scenarios/`; quick mode adds its
//!   [`crate::spec::QUICK`] overrides, recorded in each run's `config.scone`.
//! - Each optimization runs in `OUT/runs/<ctrl>-<stage>/` (an ordinary results folder); the
//!   published `.par` of a stage is copied to `OUT/<ctrl>-<stage>.par`, the two-step and
//!   velocity-step ones with their scenario beside them (`OUT/<ctrl>-two-step.scone`, …)
//!   for the report.
//! - `OUT/study.json` ([`StudyState`]) records per stage: done, wall time [s], free
//!   parameters, best fitness, the gait summary of the published `.par`, the robustness
//!   counts.
//! - Resumable: a stage marked done is skipped; an interrupted optimization resumes from its
//!   checkpoint.

use crate::report::{write_report, ReportOutcome};
use crate::restarts::{self, Standing};
use crate::robustness::{self, MAX_CANDIDATES, MIN_ROBUST, N_SWITCH};
use crate::spec::{self, quick_overrides, Publish, Setting, Stage, PAPER, QUICK_CANDIDATES};
use crate::state::{Attempt, Replayed, StageRecord, StudyState};
use sim::overrides::Override;
use sim::paths::{self, REFERENCE_KEYS};
use sim::results::{read_par, ResultsDir};
use sim::{
    Error, MimicObjective, OptimizationRun, Result, RunEvent, RunOutcome, RunSettings, Scenario,
};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Instant;
use zml::Node;

/// The study's state file.
pub const STUDY_JSON: &str = "study.json";

/// How to run a study.
#[derive(Clone, Debug)]
pub struct StudyOptions {
    /// Study folder (created if missing).
    pub out: PathBuf,
    /// Folder with the `<ctrl>-<stage>.scone` files.
    pub scenarios: PathBuf,
    /// Controllers in order (the study: ubg, tlu).
    pub controllers: Vec<String>,
    /// The stages, in order (the study: [`PAPER`]).
    pub stages: Vec<Stage>,
    /// Evaluation threads; 0 = all cores. Results do not depend on it.
    pub threads: usize,
    /// Random seed of every stage (default: each scenario's `random_seed`).
    pub seed: Option<u64>,
    /// Tiny settings for tests ([`crate::spec::QUICK`]).
    pub quick: bool,
    /// How much faster [m/s] a velocity step must be than the step nested in it before it
    /// stops restarting ([`crate::restarts`]; the study: 0, not below).
    pub nested_margin_mps: f64,
    /// The study variant ([`crate::spec::VARIANTS`]; None: the study as written).
    pub variant: Option<String>,
    /// The budget preset ([`crate::spec::PRESETS`]; None: the first, `local`).
    pub preset: Option<String>,
}

impl StudyOptions {
    /// The study's pipeline for `controllers` into `out`.
    pub fn paper(out: PathBuf, scenarios: PathBuf, controllers: Vec<String>) -> Self {
        StudyOptions {
            out,
            scenarios,
            controllers,
            stages: PAPER.to_vec(),
            threads: 0,
            seed: None,
            quick: false,
            nested_margin_mps: -restarts::NESTED_TOLERANCE_MPS,
            variant: None,
            preset: None,
        }
    }

    /// The scenario settings of the variant and the preset ([`crate::spec::Setting`]).
    pub fn settings(&self) -> Result<Vec<Setting>> {
        let mut s = Vec::new();
        if let Some(v) = &self.variant {
            s.extend_from_slice(spec::variant(v)?.settings);
        }
        if let Some(p) = &self.preset {
            s.extend_from_slice(spec::preset(p)?.settings);
        }
        Ok(s)
    }

    /// The study's CPG validity rule: `cpg-validity.zml` of the scenarios folder with the
    /// variant's overrides, written as applied into the study folder `out` (where the
    /// report and `replay` of its results find it, the nearest one), None when the
    /// scenarios folder has none.
    pub fn validity_rule(&self, out: &Path) -> Result<Option<neuro::ValidityRule>> {
        let src = self.scenarios.join(robustness::VALIDITY_FILE);
        if !src.is_file() {
            return Ok(None);
        }
        let mut root = zml::parse_file(&src)?;
        let mut listed = Vec::new();
        if let Some(v) = &self.variant {
            for (path, value) in spec::variant(v)?.validity {
                let o = Override::new(path, *value);
                listed.push(o.to_string());
                sim::overrides::apply_all(&mut root, std::slice::from_ref(&o))?;
            }
        }
        let dst = out.join(robustness::VALIDITY_FILE);
        let text = format!(
            "# The validity rule of this study: {}{}\n{}",
            src.display(),
            if listed.is_empty() {
                String::new()
            } else {
                format!(" with {}", listed.join(" "))
            },
            root.to_zml()
        );
        sim::results::write_atomic(&dst, text.as_bytes())?;
        robustness::validity_rule(out)
    }
}

/// What a study tells its caller while it goes.
#[derive(Debug)]
pub enum StudyEvent<'a> {
    /// A stage already done is skipped.
    Skipped {
        controller: &'a str,
        stage: &'a str,
    },
    Started {
        controller: &'a str,
        stage: &'a str,
    },
    /// An event of the stage's optimization run.
    Run(RunEvent<'a>),
    /// The stage's optimization run ended.
    RunFinished(&'a RunOutcome),
    /// A velocity step ended below the step nested in it and restarts (issue 13).
    Restart {
        controller: &'a str,
        stage: &'a str,
        /// Restart index (1, 2, …).
        restart: u32,
        /// Where the best attempt so far stands.
        best: Standing,
        /// Where the nested step's published result stands.
        nested: Standing,
    },
    /// One robustness candidate was checked.
    Robustness {
        controller: &'a str,
        par: &'a Path,
        walking: usize,
    },
    Finished {
        controller: &'a str,
        stage: &'a str,
        wall_time_s: f64,
    },
    /// Every stage is done; the report follows.
    AllDone {
        session_s: f64,
        total_s: f64,
    },
    /// The report traces `par` with `scenario`.
    Tracing {
        par: &'a Path,
        scenario: &'a Path,
    },
}

/// How a study ended.
#[derive(Debug)]
pub struct StudyOutcome {
    pub state: StudyState,
    /// The report (an error here does not fail the study; it is recorded in the state).
    pub report: Result<ReportOutcome>,
}

/// Stage file name stem: `<ctrl>-<stage>`.
pub fn stem(ctrl: &str, stage: &str) -> String {
    format!("{ctrl}-{stage}")
}

/// Makes every path in the tree absolute; an `init` file whose name starts with one of
/// `prefixes` (a study stage's own `.par`) points into `out`.
fn absolutize(node: &mut Node, dir: &Path, out: &Path, prefixes: &[String]) {
    let is_path_key = paths::FILE_KEYS.iter().any(|(k, _)| *k == node.key)
        || REFERENCE_KEYS.contains(&node.key.as_str());
    if let (true, Some(v)) = (is_path_key, node.value.clone()) {
        let p = Path::new(&v);
        let name = p.file_name().map(|n| n.to_string_lossy().to_string());
        let is_study_par = node.key == "file"
            && v.ends_with(".par")
            && name
                .as_deref()
                .is_some_and(|n| prefixes.iter().any(|x| n.starts_with(&format!("{x}-"))));
        if is_study_par {
            node.value = Some(out.join(name.unwrap_or_default()).display().to_string());
        } else if !p.is_absolute() {
            if let Some(f) = paths::absolute(node, &v, dir) {
                node.value = Some(f.display().to_string());
            }
        }
    }
    for c in node.children.iter_mut() {
        absolutize(c, dir, out, prefixes);
    }
}

/// Writes the study copy of scenario `src` to `dst`: absolute paths, the study's own `.par`
/// files in `out` (those named after one of `prefixes`, the controllers), and `overrides`
/// applied (and listed in the header).
pub fn prepare_scenario(
    src: &Path,
    dst: &Path,
    out: &Path,
    prefixes: &[String],
    overrides: &[Override],
) -> Result<()> {
    let mut root = zml::parse_file(src)?;
    let dir = src.parent().map(Path::to_path_buf).unwrap_or_default();
    absolutize(&mut root, &dir, out, prefixes);
    sim::overrides::apply_all(&mut root, overrides)?;
    if let Some(d) = dst.parent() {
        std::fs::create_dir_all(d).map_err(Error::io(d))?;
    }
    let listed: Vec<String> = overrides.iter().map(Override::to_string).collect();
    let text = format!(
        "# Generated by `cpg-walk study` from {}\n{}{}",
        src.display(),
        if listed.is_empty() {
            String::new()
        } else {
            format!("# Overrides: {}\n", listed.join(" "))
        },
        root.to_zml()
    );
    sim::results::write_atomic(dst, text.as_bytes())
}

/// Number of free (std > 0) parameters of a scenario after its `init` blocks.
pub fn free_parameter_count(scenario: &Path) -> Result<usize> {
    let (scn, obj) = sim::load(scenario, &[])?;
    Ok(sim::objective::initial_space(&scn, obj.as_ref())?
        .iter()
        .filter(|p| p.std > 0.0)
        .count())
}

fn copy(src: &Path, dst: &Path) -> Result<()> {
    let b = std::fs::read(src).map_err(Error::io(src))?;
    sim::results::write_atomic(dst, &b)
}

/// Writes `scenario` with `overrides` applied to `dst` (a scenario for the report, beside its
/// `.par`).
fn write_scenario(scenario: &Path, overrides: &[Override], dst: &Path) -> Result<()> {
    if overrides.is_empty() {
        return copy(scenario, dst);
    }
    let mut root = zml::parse_file(scenario)?;
    sim::overrides::apply_all(&mut root, overrides)?;
    let listed: Vec<String> = overrides.iter().map(Override::to_string).collect();
    let text = format!(
        "# {} with overrides {}\n{}",
        scenario.display(),
        listed.join(" "),
        root.to_zml()
    );
    sim::results::write_atomic(dst, text.as_bytes())
}

/// Fills the best generation and fitness of `rec` from the best `.par`'s name.
fn set_best(rec: &mut StageRecord, best: &Path) {
    if let Some((g, f)) = best
        .file_stem()
        .and_then(|s| s.to_str())
        .and_then(sim::results::parse_generation_stem)
    {
        rec.best_generation = Some(g);
        rec.best_fitness = Some(f);
    }
}

/// A study in progress.
struct Study<'a, F: FnMut(StudyEvent)> {
    o: &'a StudyOptions,
    out: PathBuf,
    pool: rayon::ThreadPool,
    cancel: &'a AtomicBool,
    on_event: F,
    seed: Option<u64>,
}

/// Runs the study; `cancel` finishes the running stage's generation (resumable);
/// `on_event` sees its progress. Ends with the report of the study folder.
pub fn run(
    o: &StudyOptions,
    cancel: &AtomicBool,
    on_event: impl FnMut(StudyEvent),
) -> Result<StudyOutcome> {
    if o.controllers.is_empty() {
        return Err(Error::input("study: no controller given"));
    }
    if !o.nested_margin_mps.is_finite() {
        return Err(Error::input(format!(
            "study: nested margin {} m/s is not a finite speed",
            o.nested_margin_mps
        )));
    }
    for c in &o.controllers {
        for s in &o.stages {
            let Stage::Optimize { name, .. } = s else {
                continue;
            };
            let p = o.scenarios.join(format!("{c}-{name}.scone"));
            if !p.is_file() {
                return Err(sim::Refusal::NoStageScenario {
                    path: p,
                    controller: c.to_string(),
                    stage: name.to_string(),
                }
                .into());
            }
        }
    }
    std::fs::create_dir_all(&o.out).map_err(Error::io(&o.out))?;
    let out = std::fs::canonicalize(&o.out).map_err(Error::io(&o.out))?;
    let state_path = out.join(STUDY_JSON);
    let mut st = StudyState::load(&state_path)?;
    if let Some(q) = st.quick.filter(|q| *q != o.quick) {
        return Err(sim::Refusal::HoldsOther {
            path: state_path,
            what: format!("a study run with quick = {q}"),
        }
        .into());
    }
    st.quick = Some(o.quick);
    if o.seed.is_some() {
        st.seed = o.seed;
    }
    let pool = thread_pool(o.threads)?;
    let mut study = Study {
        o,
        out: out.clone(),
        pool,
        cancel,
        on_event,
        seed: st.seed,
    };
    let t_all = Instant::now();
    for ctrl in &o.controllers {
        for stage in &o.stages {
            let name = stage.name();
            if st.is_done(ctrl, name) {
                (study.on_event)(StudyEvent::Skipped {
                    controller: ctrl,
                    stage: name,
                });
                continue;
            }
            (study.on_event)(StudyEvent::Started {
                controller: ctrl,
                stage: name,
            });
            let t0 = Instant::now();
            let result = study.stage(ctrl, *stage);
            let partial = st.stage(ctrl, name).partial_wall_time_s.unwrap_or(0.0);
            let wall = partial + t0.elapsed().as_secs_f64();
            match result {
                Ok(mut rec) => {
                    rec.done = true;
                    rec.wall_time_s = Some(wall);
                    *st.stage(ctrl, name) = rec;
                    st.save(&state_path)?;
                    (study.on_event)(StudyEvent::Finished {
                        controller: ctrl,
                        stage: name,
                        wall_time_s: wall,
                    });
                }
                Err(e) => {
                    st.stage(ctrl, name).partial_wall_time_s = Some(wall);
                    st.save(&state_path)?;
                    return Err(e);
                }
            }
        }
    }
    let total = st.total_wall_time();
    st.total_wall_time_s = Some(total);
    st.save(&state_path)?;
    (study.on_event)(StudyEvent::AllDone {
        session_s: t_all.elapsed().as_secs_f64(),
        total_s: total,
    });
    let on_event = &mut study.on_event;
    let report = write_report(&out, None, |par, scenario| {
        on_event(StudyEvent::Tracing { par, scenario })
    });
    match &report {
        Ok(_) => st.report = Some(out.join("report").display().to_string()),
        Err(e) => st.report_error = Some(e.to_string()),
    }
    st.save(&state_path)?;
    Ok(StudyOutcome { state: st, report })
}

/// Runs stage `stage` of controller `ctrl` alone, as an executor's task does (the stages
/// it needs must have finished): the stage's record, which it does not write to
/// `study.json` (the executor keeps one record per task and assembles `study.json` from
/// them, see [`crate::tasks`]). `wall_time_s` and `done` are left to the caller.
pub fn run_stage(
    o: &StudyOptions,
    ctrl: &str,
    stage: &str,
    cancel: &AtomicBool,
    on_event: impl FnMut(StudyEvent),
) -> Result<StageRecord> {
    let st = o
        .stages
        .iter()
        .copied()
        .find(|s| s.name() == stage)
        .ok_or_else(|| Error::input(format!("study: no stage `{stage}`")))?;
    std::fs::create_dir_all(&o.out).map_err(Error::io(&o.out))?;
    let out = std::fs::canonicalize(&o.out).map_err(Error::io(&o.out))?;
    let pool = thread_pool(o.threads)?;
    let mut study = Study {
        o,
        out,
        pool,
        cancel,
        on_event,
        seed: o.seed,
    };
    study.stage(ctrl, st)
}

/// The study's own pool of `threads` workers.
fn thread_pool(threads: usize) -> Result<rayon::ThreadPool> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::runtime(format!("thread pool: {e}")))
}

impl<F: FnMut(StudyEvent)> Study<'_, F> {
    /// Runs `stage` of controller `ctrl`: the one dispatch of [`run`] and [`run_stage`].
    fn stage(&mut self, ctrl: &str, stage: Stage) -> Result<StageRecord> {
        match stage {
            Stage::Robustness { of, publish_as, .. } => self.robustness(ctrl, of, publish_as),
            Stage::Optimize {
                name,
                publish,
                nested_in,
            } => self.optimize(ctrl, name, publish, nested_in),
        }
    }

    /// The study copy of stage `name`'s scenario and the overrides it runs with.
    fn scenario(&self, ctrl: &str, name: &str) -> Result<(PathBuf, Vec<Override>)> {
        let scn = self
            .out
            .join("scenarios")
            .join(format!("{}.scone", stem(ctrl, name)));
        let overrides = if self.o.quick {
            quick_overrides(&zml::parse_file(&scn)?)
        } else {
            Vec::new()
        };
        Ok((scn, overrides))
    }

    /// Runs (or resumes) one optimization of stage `stage` in `run_dir`: the first attempt
    /// creates the study copy of the scenario; a restart adds its λ and generation cap.
    fn attempt(
        &mut self,
        ctrl: &str,
        name: &str,
        run_dir: &Path,
        seed: Option<u64>,
        restart: Option<(usize, u64)>,
    ) -> Result<(OptimizationRun, RunOutcome)> {
        let stage = stem(ctrl, name);
        let src = self.o.scenarios.join(format!("{stage}.scone"));
        let scn = self.out.join("scenarios").join(format!("{stage}.scone"));
        let results = ResultsDir::new(run_dir);
        let settings = RunSettings {
            threads: self.o.threads,
            seed,
            max_generations: None,
            init: None,
            start_over: false,
        };
        let mut run = if results.has_run() {
            OptimizationRun::resume(run_dir, &settings)?
        } else {
            if restart.is_none() {
                // The variant's and the preset's settings (issue 26), in the header.
                let settings = self.o.settings()?;
                let o = spec::stage_overrides(&zml::parse_file(&src)?, name, &settings)?;
                prepare_scenario(&src, &scn, &self.out, &self.o.controllers, &o)?;
            }
            let (_, mut overrides) = self.scenario(ctrl, name)?;
            if let Some((lambda, gens)) = restart {
                let key = Scenario::load_with(&scn, &overrides)?.optimizer_key;
                overrides.push(Override::new(&format!("{key}.lambda"), lambda.to_string()));
                overrides.push(Override::new(
                    &format!("{key}.max_generations"),
                    gens.to_string(),
                ));
            }
            OptimizationRun::create(&scn, &overrides, run_dir, &settings)?
        };
        for w in run.warnings() {
            (self.on_event)(StudyEvent::Run(RunEvent::Warning(w.clone())));
        }
        let on_event = &mut self.on_event;
        let outcome = run.run(self.cancel, |e| on_event(StudyEvent::Run(e)))?;
        (self.on_event)(StudyEvent::RunFinished(&outcome));
        let outcome = outcome.into_result()?;
        Ok((run, outcome))
    }

    /// The published result of stage `name` of `ctrl` (`OUT/<ctrl>-<name>.par` with its
    /// scenario beside it) and its replay ([`robustness::replay_robust`]).
    fn published_replay(
        &self,
        ctrl: &str,
        name: &str,
        rule: Option<&neuro::ValidityRule>,
    ) -> Result<(PathBuf, Replayed)> {
        let par = self.out.join(format!("{}.par", stem(ctrl, name)));
        if !par.is_file() {
            return Err(Error::input_in(
                &par,
                format!("stage `{name}` has not published its result (it runs first)"),
            ));
        }
        let r =
            robustness::replay_robust(&par.with_extension("scone"), &[], &par, rule, &self.pool)?;
        Ok((par, r))
    }

    fn optimize(
        &mut self,
        ctrl: &str,
        name: &str,
        publish: Publish,
        nested_in: Option<&str>,
    ) -> Result<StageRecord> {
        // Issue 18: every selection applies the CPG validity rule (data, `cpg-validity.zml`).
        let rule = self.o.validity_rule(&self.out)?;
        let stage = stem(ctrl, name);
        let run_dir = self.out.join("runs").join(&stage);
        let (run, _) = self.attempt(ctrl, name, &run_dir, self.seed, None)?;
        let (scn, overrides) = self.scenario(ctrl, name)?;
        let results = ResultsDir::new(&run_dir);
        let best = results.best_par()?;
        let free = run.cma().free_indices().len();
        let mut rec = StageRecord {
            scenario: Some(scn.display().to_string()),
            run: Some(run_dir.display().to_string()),
            best: Some(best.display().to_string()),
            free_parameters: Some(free),
            ..Default::default()
        };
        set_best(&mut rec, &best);
        match publish {
            Publish::MimicBest => {
                let dst = self.out.join(format!("{stage}.par"));
                copy(&best, &dst)?;
                let scenario = Scenario::load_with(&scn, &overrides)?;
                let m = match &scenario.objective {
                    sim::ObjectiveConfig::Mimic(c) => MimicObjective::new(c)?,
                    _ => {
                        return Err(Error::input_in(
                            &scn,
                            "expected a `MimicObjective` scenario",
                        ))
                    }
                };
                let fit = m.fit(&read_par(&best)?.values_for(&m.space))?;
                rec.par = Some(dst.display().to_string());
                rec.rmse = Some(fit.rmse);
                rec.cpg_frequency_hz = Some(fit.frequency);
                rec.cpg_free_frequency_hz = Some(fit.free_frequency);
                rec.reference_frequency_hz = Some(m.settings.reference_frequency);
                rec.cost = Some(fit.cost);
                rec.weights = Some(fit.weights.len());
            }
            Publish::NewestWalking => {
                // Issue 13: the nested smaller step's result, which this one must reach.
                let nested = match nested_in {
                    Some(n) => Some(self.published_replay(ctrl, n, rule.as_ref())?),
                    None => None,
                };
                let nested_st = nested.as_ref().map(|(_, r)| r.standing());
                let margin = self.o.nested_margin_mps;
                let lambda0 = run.cma().lambda();
                let gens0 = run.max_generations();
                let base_seed = match self.seed {
                    Some(s) => s,
                    None => Scenario::load_with(&scn, &overrides)?.optimizer.seed,
                };
                let mut attempts: Vec<(Attempt, robustness::StepChoice)> = Vec::new();
                let mut k = 0u32;
                loop {
                    let dir = self
                        .out
                        .join("runs")
                        .join(restarts::restart_folder(&stage, k));
                    let (lambda, gens, seed, generations) = if k == 0 {
                        (lambda0, gens0, base_seed, run.cma().generation())
                    } else {
                        let l = restarts::restart_lambda(lambda0, k);
                        let g = restarts::restart_generations(gens0, k);
                        let s = restarts::restart_seed(base_seed, k);
                        let (_, out) = self.attempt(ctrl, name, &dir, Some(s), Some((l, g)))?;
                        (l, g, s, out.generations)
                    };
                    let best_k = ResultsDir::new(&dir).best_par()?;
                    let c = robustness::walking_best(
                        &scn,
                        &overrides,
                        &dir,
                        &best_k,
                        MAX_CANDIDATES,
                        rule.as_ref(),
                        &self.pool,
                        nested_st.as_ref().map(|n| (n, margin)),
                    )?;
                    let st = c.replay.standing();
                    attempts.push((
                        Attempt {
                            folder: dir.display().to_string(),
                            restart: k,
                            lambda,
                            seed,
                            max_generations: gens,
                            generations,
                            best: best_k.display().to_string(),
                            selected: c.par.display().to_string(),
                            chosen_generation: robustness::generation_of(&c.par),
                            choice: c.why.clone(),
                            velocity_mps: st.velocity_mps,
                            walks: st.walks,
                            valid: st.valid,
                            robust: st.robust,
                            reaches_nested: nested.is_some().then_some(c.reaches),
                            candidates: nested.is_some().then_some(c.counts),
                        },
                        c,
                    ));
                    let standings: Vec<Standing> =
                        attempts.iter().map(|(_, c)| c.replay.standing()).collect();
                    match &nested_st {
                        Some(n) if restarts::needs_restart(&standings, n, margin) => {
                            k += 1;
                            (self.on_event)(StudyEvent::Restart {
                                controller: ctrl,
                                stage: name,
                                restart: k,
                                best: st,
                                nested: *n,
                            });
                        }
                        _ => break,
                    }
                }
                let standings: Vec<Standing> =
                    attempts.iter().map(|(_, c)| c.replay.standing()).collect();
                let dst = self.out.join(format!("{stage}.par"));
                let n_att = attempts.len();
                match restarts::published(&standings, nested_st.as_ref(), margin) {
                    restarts::Published::Attempt(i) => {
                        let (a, c) = attempts[i].clone();
                        copy(&c.par, &dst)?;
                        rec.run = Some(a.folder.clone());
                        rec.best = Some(a.best.clone());
                        set_best(&mut rec, Path::new(&a.best));
                        rec.selected = Some(c.par.display().to_string());
                        rec.selected_is_best = Some(a.selected == a.best);
                        rec.chosen_generation = a.chosen_generation;
                        rec.choice = Some(if n_att > 1 {
                            format!("attempt {} of {n_att}: {}", i + 1, a.choice)
                        } else {
                            a.choice.clone()
                        });
                        rec.replay = Some(c.replay);
                        rec.published_attempt = Some(i);
                        if nested.is_some() {
                            rec.no_improvement = Some(false);
                        }
                    }
                    restarts::Published::NoImprovement => {
                        // Issue 26: the nested step's parameters, a point of this step's
                        // space (its warm start); checked to replay to the same bits here.
                        let (npar, nrep) = nested.clone().expect("only with a nested step");
                        copy(&npar, &dst)?;
                        let here = robustness::replay_of(&scn, &overrides, &dst, rule.as_ref())?;
                        if here.fitness.to_bits() != nrep.fitness.to_bits()
                            || here.summary != nrep.summary
                        {
                            return Err(Error::runtime(format!(
                                "{}: the nested step's result {} replays differently in this \
                                 step's scenario (fitness {} against {}): this step does not \
                                 contain it",
                                scn.display(),
                                npar.display(),
                                here.fitness,
                                nrep.fitness
                            )));
                        }
                        rec.selected = Some(npar.display().to_string());
                        rec.selected_is_best = Some(false);
                        rec.choice = Some(format!(
                            "no improvement over {}: none of {n_att} attempts found a candidate \
                             that reaches its result ({}); its parameters are published",
                            nested_in.unwrap_or_default(),
                            nrep.standing().describe()
                        ));
                        rec.replay = Some(nrep);
                        rec.no_improvement = Some(true);
                    }
                }
                write_scenario(&scn, &overrides, &dst.with_extension("scone"))?;
                rec.par = Some(dst.display().to_string());
                if let (Some(n), Some(r)) = (nested_st, rec.replay.as_ref()) {
                    rec.nested_ok = Some(r.standing().reaches(&n, margin));
                    rec.nested = Some(n);
                    rec.nested_in = nested_in.map(String::from);
                }
                rec.attempts = Some(attempts.into_iter().map(|(a, _)| a).collect());
            }
            Publish::Nothing => {
                rec.replay = Some(robustness::replay_of(
                    &scn,
                    &overrides,
                    &best,
                    rule.as_ref(),
                )?);
            }
        }
        Ok(rec)
    }

    fn robustness(&mut self, ctrl: &str, of: &str, publish_as: &str) -> Result<StageRecord> {
        let (scn, overrides) = self.scenario(ctrl, of)?;
        let run_dir = self.out.join("runs").join(stem(ctrl, of));
        let results = ResultsDir::new(&run_dir);
        let plan = robustness::switch_plan(&scn, &overrides)?;
        let best = results.best_par()?;
        let max_c = if self.o.quick {
            QUICK_CANDIDATES
        } else {
            MAX_CANDIDATES
        };
        let mut cands = vec![best.clone()];
        cands.extend(
            results
                .generation_pars()?
                .into_iter()
                .map(|g| g.path)
                .filter(|p| *p != best)
                .take(max_c),
        );
        let rule = self.o.validity_rule(&self.out)?;
        let mut tried = Vec::new();
        for c in &cands {
            let replay = robustness::replay_of(&scn, &overrides, c, rule.as_ref())?;
            let mut r = robustness::robustness(&plan, c, &replay, &self.pool)?;
            if r.walking >= MIN_ROBUST && r.valid != Some(false) {
                // Issue 26: a published result walks twice its horizon.
                r.survives = Some(robustness::survival_with(&scn, &overrides, c)?.survives());
            }
            (self.on_event)(StudyEvent::Robustness {
                controller: ctrl,
                par: c,
                walking: r.walking,
            });
            let ok = r.walking >= MIN_ROBUST && r.valid != Some(false) && r.survives == Some(true);
            tried.push(r);
            if ok {
                break;
            }
        }
        let (i, robust) = robustness::choose(&tried).expect("the best is always tried");
        let sel = PathBuf::from(&tried[i].par);
        let dst = self.out.join(format!("{}.par", stem(ctrl, publish_as)));
        copy(&sel, &dst)?;
        write_scenario(&scn, &overrides, &dst.with_extension("scone"))?;
        let times = match &plan {
            robustness::SwitchPlan::Fixed { times, .. } => times.clone(),
            robustness::SwitchPlan::Periodic { .. } => {
                tried[i].switch_times_s.clone().unwrap_or_default()
            }
        };
        debug_assert_eq!(times.len(), N_SWITCH);
        let choice = robustness::robustness_reason(&tried, i, robust);
        Ok(StageRecord {
            chosen_generation: robustness::generation_of(&sel),
            choice: Some(choice),
            switch_times_s: Some(times),
            min_walking: Some(MIN_ROBUST),
            walking: Some(tried[i].walking),
            candidates: Some(tried),
            selected: Some(sel.display().to_string()),
            selected_is_best: Some(sel == best),
            robust: Some(robust),
            par: Some(dst.display().to_string()),
            replay: Some({
                let mut r = robustness::replay_of(&scn, &overrides, &dst, rule.as_ref())?;
                robustness::add_survival(&scn, &overrides, &dst, &mut r)?;
                // Issue 26: the perturbed copies of every published result, recorded (the
                // two-step choice is the switch-time rule's, §3.7.4).
                r.perturbed = Some(
                    self.pool
                        .install(|| robustness::perturbed(&scn, &overrides, &dst))?,
                );
                r
            }),
            ..Default::default()
        })
    }
}
