//! `cpg-walk study`: the study's pipeline (§3.7–3.8) for each controller (UBG, then TLU):
//!
//! 1. `mimic`  — `<ctrl>-mimic.scone` (§3.7.2) → `<ctrl>-mimic.par` (with the fitted weights);
//! 2. `full`   — `<ctrl>-full.scone` (§3.7.1, starts from `<ctrl>-mimic.par`);
//! 3. `robustness` (§3.7.4) — the full step's best is re-simulated with [`N_SWITCH`] switch
//!    times t_i = T·(0.6 + 0.1·i), i = 0…9 (T the scenario's `switch_time`: 3.0 … 7.5 s for
//!    T = 5 s); it is robust when at least [`MIN_ROBUST`] of them walk the whole duration
//!    (no fall). If not, the earlier generations' bests of the full run (`NNNN_*.par`,
//!    newest first, at most [`MAX_CANDIDATES`]) are tried and the first robust one is taken;
//!    when none is, the one that walks with the most switch times (the newest on ties).
//!    The choice is `<ctrl>-two-step.par`;
//! 4. `step1`, `step2`, `step3` — `<ctrl>-stepN.scone` (§3.8, start from `<ctrl>-two-step.par`)
//!    → `<ctrl>-stepN.par`.
//!
//! Scenario files are read from `--scenarios DIR` (default `models/study`) and written,
//! with every file path made absolute and the study's own `.par` files (`<ctrl>-….par`)
//! pointing into the study folder, to `OUT/scenarios/`; each optimization runs in
//! `OUT/runs/<ctrl>-<stage>/` (a normal `optimize` results folder). The final `.par` of
//! each stage is copied to `OUT/<ctrl>-<stage>.par`, the two-step and velocity-step ones
//! with their scenario beside them (`OUT/<ctrl>-two-step.scone`, …) for `report`.
//! `OUT/study.json` records per stage: done, wall time [s], free parameters, best fitness,
//! the gait summary of the final `.par`, and the robustness counts.
//!
//! Resumable: a stage marked done in `study.json` is skipped; an interrupted optimization
//! resumes from its checkpoint. `--quick` (tests) cuts every stage to 2 generations of
//! λ = 4, simulations to 1.5 s (switch at 0.5 s) and the mimic's reference to 2 s.

use crate::error::{io, CliError};
use crate::objective::Objective;
use crate::optimize;
use crate::scenario::Scenario;
use rayon::prelude::*;
use serde_json::{json, Map, Value};
use std::path::{Path, PathBuf};
use std::time::Instant;
use zml::Node;

/// Switch times tried in the robustness check.
pub const N_SWITCH: usize = 10;
/// Switch times that must walk for a solution to count as robust.
pub const MIN_ROBUST: usize = 8;
/// Earlier-generation `.par` files tried at most (after the best).
pub const MAX_CANDIDATES: usize = 30;
/// The study's state file.
pub const STUDY_JSON: &str = "study.json";
/// Stages in order.
pub const STAGES: [&str; 6] = ["mimic", "full", "robustness", "step1", "step2", "step3"];

/// Options of `cpg-walk study`.
#[derive(Clone, Debug)]
pub struct Options {
    /// Study folder.
    pub out: PathBuf,
    /// Folder with the `<ctrl>-<stage>.scone` files.
    pub scenarios: PathBuf,
    /// Controllers in order (default ubg, tlu).
    pub controllers: Vec<String>,
    pub threads: Option<usize>,
    pub seed: Option<u64>,
    pub quick: bool,
}

/// Quick-mode settings.
const QUICK_GENERATIONS: u64 = 2;
const QUICK_LAMBDA: u64 = 4;
/// [s]
const QUICK_DURATION: f64 = 1.5;
/// [s]
const QUICK_SWITCH: f64 = 0.5;
/// Feedback-free CPG run of the periodicity measure [s] (it must exceed its transient).
const QUICK_PERIODICITY: f64 = 6.0;
/// [s]
const QUICK_MIMIC_DURATION: f64 = 2.0;
/// [s]
const QUICK_MIMIC_FIT_FROM: f64 = 0.5;
const QUICK_CANDIDATES: usize = 2;

/// Keys whose values are file paths.
const PATH_KEYS: &[&str] = &[
    "model_file",
    "state_init_file",
    "init_file",
    "file",
    "network",
    "reference_scenario",
    "reference_par",
];

fn bad(e: impl std::fmt::Display) -> CliError {
    CliError::bad_input(e.to_string())
}

/// Sets (or adds) the child `key = value` of `node`.
fn set_child(node: &mut Node, key: &str, value: String) {
    match node.children.iter_mut().find(|c| c.key == key) {
        Some(c) => c.value = Some(value),
        None => node.children.push(Node {
            key: key.into(),
            value: Some(value),
            children: Vec::new(),
            is_array: false,
            loc: node.loc.clone(),
        }),
    }
}

/// Applies `f` to every node with `key` in the tree.
fn for_each_key(node: &mut Node, key: &str, f: &mut dyn FnMut(&mut Node)) {
    if node.key == key {
        f(node);
    }
    for c in node.children.iter_mut() {
        for_each_key(c, key, f);
    }
}

/// Makes every path in the tree absolute; an `init` file whose name starts with one of
/// `prefixes` (a study stage's own `.par`) points into `out`.
fn absolutize(node: &mut Node, dir: &Path, out: &Path, prefixes: &[String]) {
    if let (true, Some(v)) = (PATH_KEYS.contains(&node.key.as_str()), node.value.clone()) {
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
            let own = node.loc.file.parent().map(|d| d.join(p));
            if let Some(f) = own
                .into_iter()
                .chain([dir.join(p)])
                .find(|c| c.is_file())
                .and_then(|c| std::fs::canonicalize(c).ok())
            {
                node.value = Some(f.display().to_string());
            }
        }
    }
    for c in node.children.iter_mut() {
        absolutize(c, dir, out, prefixes);
    }
}

/// Writes the study copy of scenario `src` to `dst`: absolute paths, study `.par` files
/// in `out`, and the quick-mode cuts.
pub fn prepare_scenario(
    src: &Path,
    dst: &Path,
    out: &Path,
    prefixes: &[String],
    quick: bool,
) -> Result<(), CliError> {
    let mut root = zml::parse_file(src).map_err(bad)?;
    let dir = src.parent().map(Path::to_path_buf).unwrap_or_default();
    absolutize(&mut root, &dir, out, prefixes);
    if quick {
        for_each_key(&mut root, "CmaOptimizer", &mut |n| {
            set_child(n, "max_generations", QUICK_GENERATIONS.to_string());
            set_child(n, "lambda", QUICK_LAMBDA.to_string());
        });
        for_each_key(&mut root, "SimulationObjective", &mut |n| {
            set_child(n, "max_duration", QUICK_DURATION.to_string())
        });
        for_each_key(&mut root, "SwitchController", &mut |n| {
            set_child(n, "switch_time", QUICK_SWITCH.to_string())
        });
        for_each_key(&mut root, "PeriodicityMeasure", &mut |n| {
            set_child(n, "duration", QUICK_PERIODICITY.to_string())
        });
        for_each_key(&mut root, crate::mimic::KEY, &mut |n| {
            set_child(n, "duration", QUICK_MIMIC_DURATION.to_string());
            set_child(n, "fit_from", QUICK_MIMIC_FIT_FROM.to_string());
        });
    }
    if let Some(d) = dst.parent() {
        std::fs::create_dir_all(d).map_err(|e| io(d, e))?;
    }
    let text = format!(
        "# Generated by `cpg-walk study` from {}\n{}",
        src.display(),
        root.to_zml()
    );
    std::fs::write(dst, text).map_err(|e| io(dst, e))
}

/// Number of free (std > 0) parameters of a scenario after its `init` blocks.
pub fn free_parameter_count(scenario: &Path) -> Result<usize, CliError> {
    Ok(optimize::initial_space(scenario)?
        .iter()
        .filter(|p| p.std > 0.0)
        .count())
}

/// Switch times of the robustness check [s] for a scenario switch time `t` [s].
pub fn switch_times(t: f64) -> Vec<f64> {
    (0..N_SWITCH).map(|i| t * (0.6 + 0.1 * i as f64)).collect()
}

/// The `switch_time` of a SwitchController block [s] (5 when absent).
fn switch_time_of(ctrl: &Node) -> Result<f64, CliError> {
    if ctrl.key != "SwitchController" {
        return Err(bad(
            ctrl.error("the robustness check needs a SwitchController")
        ));
    }
    match ctrl.get("switch_time") {
        None => Ok(neuro::switch::DEFAULT_SWITCH_TIME),
        Some(n) => {
            let t = n.text().map_err(bad)?;
            match optim::parse_spec(t, optim::AutoStd::default()) {
                Ok(optim::Spec::Const(v)) | Ok(optim::Spec::Free { mean: v, .. }) => Ok(v),
                Ok(optim::Spec::Ref(r)) => Err(bad(n.error(format!("`{r}`: expected a number")))),
                Err(e) => Err(bad(n.error(format!("`{t}`: {e}")))),
            }
        }
    }
}

/// Result of re-simulating one `.par` with every switch time.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Robustness {
    pub par: String,
    /// Per switch time: whether it walked the whole duration.
    pub walks: Vec<bool>,
    /// How many walked.
    pub walking: usize,
}

/// One objective per switch time for the scenario `scenario`.
pub fn switch_objectives(scenario: &Path) -> Result<(Vec<f64>, Vec<Objective>), CliError> {
    let scn = Scenario::load(scenario)?;
    let times = switch_times(switch_time_of(&scn.objective.controller)?);
    let objs = times
        .iter()
        .map(|t| {
            let mut s = scn.clone();
            set_child(&mut s.objective.controller, "switch_time", t.to_string());
            Objective::new(s)
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok((times, objs))
}

/// Re-simulates `par` with each objective of [`switch_objectives`] (on `pool`).
pub fn robustness(
    objs: &[Objective],
    par: &Path,
    pool: &rayon::ThreadPool,
) -> Result<Robustness, CliError> {
    let pf = optimize::read_par(par)?;
    let walks: Vec<Result<bool, CliError>> = pool.install(|| {
        objs.par_iter()
            .map(|o| {
                let v = pf.values_for(&o.space);
                let e = o.evaluate(&v)?;
                let max_t = o.scenario.objective.max_duration;
                Ok(!e.summary.fell && e.summary.duration_s >= max_t - 1e-6)
            })
            .collect()
    });
    let walks = walks.into_iter().collect::<Result<Vec<_>, _>>()?;
    Ok(Robustness {
        par: par.display().to_string(),
        walking: walks.iter().filter(|w| **w).count(),
        walks,
    })
}

/// The generation files `NNNN_<fitness>.par` of a results folder, newest first.
fn generation_pars(dir: &Path) -> Result<Vec<PathBuf>, CliError> {
    let mut v: Vec<(u64, PathBuf)> = std::fs::read_dir(dir)
        .map_err(|e| io(dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter_map(|p| {
            let stem = p.file_stem()?.to_str()?.to_string();
            let (g, f) = stem.split_once('_')?;
            (p.extension()? == "par" && f.parse::<f64>().is_ok())
                .then_some((g.parse().ok()?, p.clone()))
        })
        .collect();
    v.sort_by_key(|e| std::cmp::Reverse(e.0));
    Ok(v.into_iter().map(|(_, p)| p).collect())
}

fn load_state(path: &Path) -> Result<Map<String, Value>, CliError> {
    match std::fs::read(path) {
        Ok(b) => match serde_json::from_slice::<Value>(&b) {
            Ok(Value::Object(m)) => Ok(m),
            _ => Err(CliError::bad_input(format!(
                "{}: not a study state (JSON object)",
                path.display()
            ))),
        },
        Err(_) => Ok(Map::new()),
    }
}

fn save_state(path: &Path, m: &Map<String, Value>) -> Result<(), CliError> {
    let tmp = path.with_extension("json.tmp");
    std::fs::write(
        &tmp,
        serde_json::to_vec_pretty(&Value::Object(m.clone())).expect("plain data"),
    )
    .map_err(|e| io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| io(path, e))
}

fn stage_entry<'a>(m: &'a mut Map<String, Value>, ctrl: &str, stage: &str) -> &'a mut Value {
    let c = m
        .entry("controllers")
        .or_insert_with(|| json!({}))
        .as_object_mut()
        .expect("object");
    let c = c.entry(ctrl).or_insert_with(|| json!({}));
    if !c.is_object() {
        *c = json!({});
    }
    let c = c.as_object_mut().expect("object");
    let e = c.entry(stage).or_insert_with(|| json!({}));
    if !e.is_object() {
        *e = json!({});
    }
    e
}

fn is_done(m: &mut Map<String, Value>, ctrl: &str, stage: &str) -> bool {
    stage_entry(m, ctrl, stage)["done"].as_bool() == Some(true)
}

fn copy(src: &Path, dst: &Path) -> Result<(), CliError> {
    let b = std::fs::read(src).map_err(|e| io(src, e))?;
    std::fs::write(dst, b).map_err(|e| io(dst, e))
}

/// The gait summary of `par` in `scenario` as JSON.
fn summary_of(scenario: &Path, par: &Path) -> Result<Value, CliError> {
    let o = Objective::new(Scenario::load(scenario)?)?;
    let v = optimize::read_par(par)?.values_for(&o.space);
    let e = o.evaluate(&v)?;
    Ok(json!({ "fitness": e.fitness, "summary": e.summary }))
}

/// The newest generation best of `run_dir` (starting with `best`) that walks the scenario's
/// whole duration without falling, with its replay; `best` itself if none does.
fn walking_best(
    scenario: &Path,
    run_dir: &Path,
    best: &Path,
) -> Result<(PathBuf, Value), CliError> {
    let first = summary_of(scenario, best)?;
    let mut cands = generation_pars(run_dir)?;
    cands.retain(|p| p != best);
    if first["summary"]["fell"] == json!(false) {
        return Ok((best.to_path_buf(), first));
    }
    for p in cands.into_iter().take(MAX_CANDIDATES) {
        let r = summary_of(scenario, &p)?;
        if r["summary"]["fell"] == json!(false) {
            return Ok((p, r));
        }
    }
    Ok((best.to_path_buf(), first))
}

/// Runs `cpg-walk study`.
pub fn run(o: &Options) -> Result<(), CliError> {
    if o.controllers.is_empty() {
        return Err(CliError::bad_input("study: no controller given"));
    }
    for c in &o.controllers {
        for s in ["mimic", "full", "step1", "step2", "step3"] {
            let p = o.scenarios.join(format!("{c}-{s}.scone"));
            if !p.is_file() {
                return Err(CliError::bad_input(format!(
                    "{}: no such scenario (controller `{c}`, stage `{s}`; see --scenarios)",
                    p.display()
                )));
            }
        }
    }
    // Ctrl-C from now on finishes the current generation of the running stage.
    let _ = optimize::interrupt_flag();
    std::fs::create_dir_all(&o.out).map_err(|e| io(&o.out, e))?;
    let out = std::fs::canonicalize(&o.out).map_err(|e| io(&o.out, e))?;
    let state_path = out.join(STUDY_JSON);
    let mut st = load_state(&state_path)?;
    match st.get("quick").and_then(Value::as_bool) {
        Some(q) if q != o.quick => {
            return Err(CliError::bad_input(format!(
                "{}: holds a study run with quick = {q}; use another --out",
                state_path.display()
            )))
        }
        _ => {}
    }
    st.insert("quick".into(), json!(o.quick));
    if let Some(s) = o.seed {
        st.insert("seed".into(), json!(s));
    }
    let seed = st.get("seed").and_then(Value::as_u64);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(o.threads.unwrap_or(0))
        .build()
        .map_err(|e| CliError::runtime(format!("thread pool: {e}")))?;
    let t_all = Instant::now();
    for ctrl in &o.controllers {
        for stage in STAGES {
            if is_done(&mut st, ctrl, stage) {
                eprintln!("study: {ctrl} {stage}: done, skipped");
                continue;
            }
            eprintln!("study: {ctrl} {stage} …");
            let t0 = Instant::now();
            let result = if stage == "robustness" {
                robustness_stage(&out, ctrl, o.quick, &pool)
            } else {
                optimize_stage(o, &out, ctrl, stage, seed)
            };
            let partial = stage_entry(&mut st, ctrl, stage)["partial_wall_time_s"]
                .as_f64()
                .unwrap_or(0.0);
            let wall = partial + t0.elapsed().as_secs_f64();
            match result {
                Ok(mut info) => {
                    info["done"] = json!(true);
                    info["wall_time_s"] = json!(wall);
                    *stage_entry(&mut st, ctrl, stage) = info;
                    save_state(&state_path, &st)?;
                    eprintln!("study: {ctrl} {stage}: {wall:.1} s");
                }
                Err(e) => {
                    stage_entry(&mut st, ctrl, stage)["partial_wall_time_s"] = json!(wall);
                    save_state(&state_path, &st)?;
                    return Err(e);
                }
            }
        }
    }
    let total: f64 = st
        .get("controllers")
        .and_then(Value::as_object)
        .map(|c| {
            c.values()
                .filter_map(Value::as_object)
                .flat_map(|s| s.values())
                .filter_map(|s| s["wall_time_s"].as_f64())
                .sum()
        })
        .unwrap_or(0.0);
    st.insert("total_wall_time_s".into(), json!(total));
    save_state(&state_path, &st)?;
    eprintln!(
        "study: all stages done ({:.1} s this session, {total:.1} s in all); report …",
        t_all.elapsed().as_secs_f64()
    );
    let rep = crate::report_cmd::run_report(&crate::report_cmd::ReportOptions {
        dir: out.clone(),
        out: None,
        json: false,
    });
    match rep {
        Ok(()) => {
            st.insert(
                "report".into(),
                json!(out.join("report").display().to_string()),
            );
        }
        Err(e) => {
            eprintln!("warning: report: {e}");
            st.insert("report_error".into(), json!(e.to_string()));
        }
    }
    save_state(&state_path, &st)
}

/// Stage file name stem: `<ctrl>-<stage>`.
fn stem(ctrl: &str, stage: &str) -> String {
    format!("{ctrl}-{stage}")
}

fn optimize_stage(
    o: &Options,
    out: &Path,
    ctrl: &str,
    stage: &str,
    seed: Option<u64>,
) -> Result<Value, CliError> {
    let name = stem(ctrl, stage);
    let src = o.scenarios.join(format!("{name}.scone"));
    let scn = out.join("scenarios").join(format!("{name}.scone"));
    let run_dir = out.join("runs").join(&name);
    let resume = run_dir.join(optimize::CHECKPOINT).exists();
    if !resume {
        prepare_scenario(&src, &scn, out, &o.controllers, o.quick)?;
    }
    optimize::run(&optimize::Options {
        scenario: (!resume).then(|| scn.clone()),
        out: Some(run_dir.clone()),
        threads: o.threads,
        seed,
        max_generations: None,
        resume: resume.then(|| run_dir.clone()),
        init: None,
        json: false,
    })?;
    let best = optimize::best_par(&run_dir)?;
    let free = optim::Cma::load_checkpoint(run_dir.join(optimize::CHECKPOINT))
        .map_err(|e| CliError::runtime(e.to_string()))?
        .free_indices()
        .len();
    let mut info = json!({
        "scenario": scn.display().to_string(),
        "run": run_dir.display().to_string(),
        "best": best.display().to_string(),
        "free_parameters": free,
    });
    if let Some(g) = best
        .file_stem()
        .and_then(|s| s.to_str())
        .and_then(|s| s.split_once('_'))
    {
        info["best_generation"] = json!(g.0.parse::<u64>().ok());
        info["best_fitness"] = json!(g.1.parse::<f64>().ok());
    }
    if stage == "mimic" {
        let dst = out.join(format!("{name}.par"));
        copy(&best, &dst)?;
        let (_, m) = crate::mimic::load(&scn)?;
        let pf = optimize::read_par(&best)?;
        let fit = m.fit(&pf.values_for(&m.space))?;
        info["par"] = json!(dst.display().to_string());
        info["rmse"] = json!(fit.rmse);
        info["cpg_frequency_hz"] = json!(fit.frequency);
        info["reference_frequency_hz"] = json!(m.settings.reference_frequency);
        info["cost"] = json!(fit.cost);
        info["weights"] = json!(fit.weights.len());
    } else if stage.starts_with("step") {
        // The Gait term (min 2 m/s) can score a fast gait that falls late below a slower one
        // that walks: the stage's result is its newest best that walks the whole duration.
        let (chosen, replay) = walking_best(&scn, &run_dir, &best)?;
        let dst = out.join(format!("{name}.par"));
        copy(&chosen, &dst)?;
        copy(&scn, &dst.with_extension("scone"))?;
        info["par"] = json!(dst.display().to_string());
        info["selected"] = json!(chosen.display().to_string());
        info["selected_is_best"] = json!(chosen == best);
        info["replay"] = replay;
    } else {
        info["replay"] = summary_of(&scn, &best)?;
    }
    Ok(info)
}

fn robustness_stage(
    out: &Path,
    ctrl: &str,
    quick: bool,
    pool: &rayon::ThreadPool,
) -> Result<Value, CliError> {
    let name = stem(ctrl, "full");
    let scn = out.join("scenarios").join(format!("{name}.scone"));
    let run_dir = out.join("runs").join(&name);
    let (times, objs) = switch_objectives(&scn)?;
    let best = optimize::best_par(&run_dir)?;
    let max_c = if quick {
        QUICK_CANDIDATES
    } else {
        MAX_CANDIDATES
    };
    let mut cands = vec![best.clone()];
    cands.extend(
        generation_pars(&run_dir)?
            .into_iter()
            .filter(|p| *p != best)
            .take(max_c),
    );
    let mut tried: Vec<Robustness> = Vec::new();
    let mut chosen = None;
    for c in &cands {
        let r = robustness(&objs, c, pool)?;
        eprintln!(
            "study: {ctrl} robustness: {} walks with {}/{N_SWITCH} switch times",
            c.file_name().unwrap_or_default().to_string_lossy(),
            r.walking
        );
        let ok = r.walking >= MIN_ROBUST;
        tried.push(r);
        if ok {
            chosen = Some(tried.len() - 1);
            break;
        }
    }
    let robust = chosen.is_some();
    // None robust: the most robust (the first tried, i.e. newest, on ties).
    let i = chosen.unwrap_or_else(|| {
        let max = tried.iter().map(|r| r.walking).max().unwrap_or(0);
        tried.iter().position(|r| r.walking == max).unwrap_or(0)
    });
    let sel = PathBuf::from(&tried[i].par);
    let dst = out.join(format!("{}.par", stem(ctrl, "two-step")));
    copy(&sel, &dst)?;
    copy(&scn, &dst.with_extension("scone"))?;
    Ok(json!({
        "switch_times_s": times,
        "min_walking": MIN_ROBUST,
        "candidates": tried,
        "selected": sel.display().to_string(),
        "selected_is_best": sel == best,
        "walking": tried[i].walking,
        "robust": robust,
        "par": dst.display().to_string(),
        "replay": summary_of(&scn, &dst)?,
    }))
}
