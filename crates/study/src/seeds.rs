//! `cpg-walk report DIR` of a multi-seed study folder (`cpg-walk study --seeds A..B --out
//! DIR`: one study folder `DIR/seed-S/` per seed): each seed's own report where it has none
//! yet, then the aggregate over seeds ([`report::aggregate`]) in DIR.
//!
//! Per-seed values: from the seed's gait traces (`<ctrl>-<stage>.trace.json`, the stride
//! analysis of its own Table III, so the numbers match), else from `study.json`'s replay
//! summary of the stage (the two-step solution: the robustness stage's choice). Each cell
//! says which. `study.json` is read leniently (unknown fields ignored, new ones defaulted),
//! so files with or without the velocity-step restarts' `attempts` / `nested_ok` and the
//! `chosen_generation` / `choice` of issue 18 parse (older files: the generation from the
//! chosen file's name).

use crate::pipeline::STUDY_JSON;
use crate::report::{write_report, ReportOutcome};
use crate::state::Replayed;
use crate::trace::{report_err, TRACE_EXT};
use report::aggregate::{
    write_aggregate, AggregateFiles, AggregateOptions, SeedController, SeedResult, SeedRobustness,
    SeedStage, Source,
};
use report::{GaitTrace, StrideOptions};
use serde::Deserialize;
use sim::{Error, Result};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The prefix of a seed's study folder.
pub const SEED_PREFIX: &str = "seed-";

/// The per-seed study folders of `dir` (`seed-S/` holding a `study.json`), by seed.
pub fn seed_folders(dir: &Path) -> Vec<(u64, PathBuf)> {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut v: Vec<(u64, PathBuf)> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join(STUDY_JSON).is_file())
        .filter_map(|p| {
            let n = p
                .file_name()?
                .to_str()?
                .strip_prefix(SEED_PREFIX)?
                .parse()
                .ok()?;
            Some((n, p))
        })
        .collect();
    v.sort();
    v
}

/// Whether `dir` is a multi-seed study folder: no `study.json` of its own, and at least one
/// `seed-S/` study folder.
pub fn is_multi_seed(dir: &Path) -> bool {
    !dir.join(STUDY_JSON).is_file() && !seed_folders(dir).is_empty()
}

/// What `study.json` holds that the aggregate reads (lenient: see the module docs).
#[derive(Debug, Default, Deserialize)]
struct SeedState {
    #[serde(default)]
    controllers: BTreeMap<String, BTreeMap<String, StageView>>,
}

#[derive(Debug, Default, Deserialize)]
struct StageView {
    #[serde(default)]
    done: bool,
    #[serde(default)]
    replay: Option<Replayed>,
    #[serde(default)]
    walking: Option<usize>,
    #[serde(default)]
    switch_times_s: Option<Vec<f64>>,
    #[serde(default)]
    robust: Option<bool>,
    #[serde(default)]
    selected: Option<String>,
    #[serde(default)]
    best_generation: Option<u64>,
    #[serde(default)]
    selected_is_best: Option<bool>,
    /// Velocity-step restarts: a count or a list of attempts.
    #[serde(default)]
    attempts: Option<serde_json::Value>,
    #[serde(default)]
    nested_ok: Option<bool>,
    /// Published the nested step's parameters (issue 26).
    #[serde(default)]
    no_improvement: Option<bool>,
    /// The generation of the chosen `.par`, where recorded (issue 18).
    #[serde(default)]
    chosen_generation: Option<u64>,
    /// Why it was chosen (`choice`, e.g. `best: 9/10 switch times walk and valid`).
    #[serde(default)]
    choice: Option<serde_json::Value>,
}

impl StageView {
    fn attempts(&self) -> Option<u32> {
        match self.attempts.as_ref()? {
            serde_json::Value::Number(n) => n.as_u64().map(|n| n.min(u32::MAX as u64) as u32),
            serde_json::Value::Array(a) => Some(a.len() as u32),
            _ => None,
        }
    }

    fn chosen_generation(&self) -> Option<u64> {
        if self.chosen_generation.is_some() {
            return self.chosen_generation;
        }
        // Older files: from the chosen file's name.
        self.selected
            .as_deref()
            .and_then(|p| Path::new(p).file_stem()?.to_str().map(str::to_string))
            .and_then(|s| sim::results::parse_generation_stem(&s).map(|(g, _)| g))
            .or(if self.selected_is_best == Some(true) {
                self.best_generation
            } else {
                None
            })
    }

    fn reason(&self) -> Option<String> {
        match self.choice.as_ref()? {
            serde_json::Value::String(s) => Some(s.clone()),
            serde_json::Value::Null => None,
            v => Some(v.to_string()),
        }
    }
}

/// One seed's [`SeedResult`] from its folder: trace rows where they exist, else replays.
/// Lines of what was left out go to `notes`.
pub fn seed_result(seed: u64, folder: &Path, notes: &mut Vec<String>) -> Result<SeedResult> {
    seed_result_in(seed, folder, notes, &StrideOptions::default())
}

/// [`seed_result`] with the trace rows' strides chosen by `strides` (the CPG window or the
/// whole run, issue 26).
pub fn seed_result_in(
    seed: u64,
    folder: &Path,
    notes: &mut Vec<String>,
    strides: &StrideOptions,
) -> Result<SeedResult> {
    let path = folder.join(STUDY_JSON);
    let bytes = std::fs::read(&path).map_err(Error::io(&path))?;
    let state: SeedState = serde_json::from_slice(&bytes)
        .map_err(|e| Error::input_in(&path, format!("not a study state ({e})")))?;
    // Trace rows, keyed by (controller, stage).
    let mut traces = Vec::new();
    let mut names: Vec<PathBuf> = std::fs::read_dir(folder)
        .map_err(Error::io(folder))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && p.to_string_lossy().ends_with(TRACE_EXT))
        .collect();
    names.sort();
    for p in &names {
        traces.push(GaitTrace::load_json(p).map_err(report_err)?);
    }
    let paper = crate::spec::paper();
    let (rows, left_out) = report::table3_rows(&traces, strides, paper);
    for l in left_out {
        notes.push(format!("seed {seed}: {l}; its replay summary is used"));
    }
    let mut out = SeedResult {
        seed,
        controllers: BTreeMap::new(),
    };
    for (ctrl, stages) in &state.controllers {
        let key = ctrl.to_ascii_uppercase();
        let mut sc = SeedController::default();
        for st in paper.table3_stages() {
            let Some(rec) = crate::spec::record_of(&st.name).and_then(|r| stages.get(r)) else {
                continue;
            };
            let trace = rows.iter().find(|r| {
                r.controller.eq_ignore_ascii_case(ctrl)
                    && paper.stage(&r.stage).is_some_and(|s| s.name == st.name)
            });
            let replay = rec.replay.as_ref().filter(|_| rec.done);
            let (v, f, l, fell, source) = match (trace, replay) {
                (Some(t), _) if rec.done => (
                    t.ours.velocity_mps,
                    t.ours.step_frequency_hz,
                    t.ours.step_length_m,
                    t.fell,
                    Source::Trace,
                ),
                (_, Some(r)) => (
                    r.summary.velocity_mps,
                    r.summary.step_frequency_hz,
                    r.summary.step_length_m,
                    r.summary.fell,
                    Source::Replay,
                ),
                _ => continue,
            };
            sc.stages.insert(
                st.name.clone(),
                SeedStage {
                    velocity_mps: v,
                    step_frequency_hz: f,
                    step_length_m: l,
                    source,
                    fell,
                    valid: rec.replay.as_ref().and_then(|r| r.valid),
                    nested_ok: rec.nested_ok,
                    attempts: rec.attempts(),
                    survival: None,
                    perturbed: replay
                        .and_then(|r| r.perturbed)
                        .map(|p| [p.walking, p.copies]),
                    replay_velocity_mps: replay.map(|r| r.summary.velocity_mps),
                    no_improvement: rec.no_improvement,
                },
            );
        }
        if let Some(r) = stages.get("robustness").filter(|r| r.done) {
            sc.robustness = Some(SeedRobustness {
                walking: r.walking,
                of: r
                    .switch_times_s
                    .as_ref()
                    .map_or(crate::robustness::N_SWITCH, Vec::len),
                robust: r.robust,
                chosen_generation: r.chosen_generation(),
                reason: r.reason(),
            });
        }
        if !sc.stages.is_empty() || sc.robustness.is_some() {
            out.controllers.insert(key, sc);
        }
    }
    Ok(out)
}

/// The mechanism table over seeds (issue 26), written beside the aggregate.
pub const MECHANISM_MD: &str = "mechanism-seeds.md";

/// Each seed's CPG results re-simulated and their mechanism measured, under the study's
/// validity rule (the nearest `cpg-validity.zml`), in parallel.
fn mechanism_rows(
    seeds: &[(u64, PathBuf)],
    notes: &mut Vec<String>,
) -> Result<Vec<report::cpg_table::MechanismSeedRow>> {
    use rayon::prelude::*;
    let paper = crate::spec::paper();
    // The study's controllers by file name (`tlu`, `ubg`).
    let mut ctrls: Vec<String> = paper
        .controllers
        .iter()
        .map(|c| c.to_ascii_lowercase())
        .collect();
    ctrls.sort();
    let mut jobs = Vec::new();
    for (seed, folder) in seeds {
        let rule = crate::robustness::validity_rule_above(folder)?.unwrap_or_default();
        for ctrl in &ctrls {
            for name in paper.table3_stages().map(|s| s.name.as_str()) {
                let par = folder.join(format!("{ctrl}-{name}.par"));
                if par.is_file() && par.with_extension("scone").is_file() {
                    jobs.push((*seed, ctrl, name, par, rule.clone()));
                }
            }
        }
    }
    let got: Vec<_> = jobs
        .par_iter()
        .map(|(seed, ctrl, name, par, rule)| {
            let r = crate::cpg_figure::cpg_result_of(par, &par.with_extension("scone"), &[], rule);
            (*seed, ctrl.as_str(), *name, par, r)
        })
        .collect();
    let mut rows = Vec::new();
    for (seed, ctrl, name, par, r) in got {
        match r {
            Ok(Some(r)) => rows.push(report::cpg_table::MechanismSeedRow {
                controller: ctrl.to_ascii_uppercase(),
                stage: name.to_string(),
                seed,
                mechanism: crate::cpg_figure::mechanism_table(&r.report.mechanism),
                valid: r.report.validity.valid,
                failed: r
                    .report
                    .validity
                    .failures()
                    .map(|c| c.name.clone())
                    .collect(),
            }),
            Ok(None) => {}
            Err(e) => notes.push(format!("seed {seed}: {}: {e}", par.display())),
        }
    }
    rows.sort_by(|a, b| {
        (&a.controller, stage_rank(&a.stage), a.seed).cmp(&(
            &b.controller,
            stage_rank(&b.stage),
            b.seed,
        ))
    });
    Ok(rows)
}

/// A stage's place among Table III's stages (others last).
fn stage_rank(s: &str) -> usize {
    crate::spec::paper()
        .table3_stages()
        .position(|x| x.name == s)
        .unwrap_or(usize::MAX)
}

/// The folder of the aggregate in the old whole-run window (issue 26).
pub const WHOLE_RUN_DIR: &str = "whole-run";

/// Replays every published stage result of `folder` (`<ctrl>-<stage>.par` with its
/// scenario beside it) to twice its horizon (issue 26), in parallel; a result without a
/// scenario beside it is left out with a note.
fn attach_survival(r: &mut SeedResult, folder: &Path, notes: &mut Vec<String>) {
    use rayon::prelude::*;
    let mut jobs = Vec::new();
    for (c, sc) in &r.controllers {
        for st in crate::spec::paper().table3_stages() {
            if sc.stages.contains_key(&st.name) {
                let par = folder.join(format!("{}-{}.par", c.to_ascii_lowercase(), st.name));
                jobs.push((c.clone(), st.name.clone(), par));
            }
        }
    }
    let got: Vec<_> = jobs
        .par_iter()
        .map(|(c, st, par)| {
            let scn = par.with_extension("scone");
            let s = if par.is_file() && scn.is_file() {
                let recorded = r.controllers[c].stages[st.as_str()].perturbed;
                crate::robustness::survival_of(par, &scn).and_then(|s| {
                    // Issue 26: every published result's perturbed copies (as recorded by
                    // the study where it replayed them, else replayed now).
                    let p = match recorded {
                        Some(p) => p,
                        None => {
                            let p = crate::robustness::perturbed(&scn, &[], par)?;
                            [p.walking, p.copies]
                        }
                    };
                    Ok(Some((s, p)))
                })
            } else {
                Ok(None)
            };
            (c.clone(), st.clone(), par.clone(), s)
        })
        .collect();
    for (c, st, par, s) in got {
        match s {
            Ok(Some((x, p))) => {
                if let Some(stage) = r
                    .controllers
                    .get_mut(&c)
                    .and_then(|sc| sc.stages.get_mut(st.as_str()))
                {
                    stage.survival = Some(x);
                    stage.perturbed = Some(p);
                }
            }
            Ok(None) => notes.push(format!(
                "seed {}: {} has no scenario beside it: not replayed to twice its horizon",
                r.seed,
                par.display()
            )),
            Err(e) => notes.push(format!("seed {}: {}: {e}", r.seed, par.display())),
        }
    }
}

/// What the multi-seed report wrote.
#[derive(Debug)]
pub struct SeedsOutcome {
    /// Seeds and their folders.
    pub seeds: Vec<(u64, PathBuf)>,
    /// Per-seed reports written now (seeds that had none).
    pub per_seed: Vec<(u64, ReportOutcome)>,
    /// The aggregate's files.
    pub files: AggregateFiles,
    /// Seeds whose own report failed, traces left out: one line each.
    pub notes: Vec<String>,
}

/// The multi-seed report of `dir` into `out` (default `dir`): each seed's report where its
/// `report/table3.md` is missing (`on_trace` as for [`write_report`]), then the aggregate.
pub fn write_seeds_report(
    dir: &Path,
    out: Option<&Path>,
    mut on_trace: impl FnMut(&Path, &Path),
) -> Result<SeedsOutcome> {
    let seeds = seed_folders(dir);
    if seeds.is_empty() {
        return Err(Error::input_in(
            dir,
            format!("no {SEED_PREFIX}S/{STUDY_JSON} study folders"),
        ));
    }
    let mut per_seed = Vec::new();
    let mut notes = Vec::new();
    let mut results = Vec::new();
    let mut whole = Vec::new();
    for (seed, folder) in &seeds {
        if !folder.join("report").join("table3.md").is_file() {
            // A seed without an analysable trace still has its replays: a note, not a stop.
            match write_report(folder, None, &mut on_trace) {
                Ok(r) => per_seed.push((*seed, r)),
                Err(e) => notes.push(format!("seed {seed}: its own report: {e}")),
            }
        }
        let mut r = seed_result(*seed, folder, &mut notes)?;
        let mut w = seed_result_in(*seed, folder, &mut Vec::new(), &StrideOptions::whole_run())?;
        attach_survival(&mut r, folder, &mut notes);
        for (c, sc) in w.controllers.iter_mut() {
            for (st, x) in sc.stages.iter_mut() {
                x.survival = r.controllers[c].stages[st].survival;
                x.perturbed = r.controllers[c].stages[st].perturbed;
            }
        }
        results.push(r);
        whole.push(w);
    }
    let out = out.unwrap_or(dir);
    // `out` may be a folder that does not exist yet (the aggregate creates its own, but the
    // mechanism table comes first).
    std::fs::create_dir_all(out).map_err(Error::io(out))?;
    // Issue 26: the mechanism of every CPG result.
    let mech = out.join(MECHANISM_MD);
    let rows = mechanism_rows(&seeds, &mut notes)?;
    if !rows.is_empty() {
        sim::results::write_atomic(
            &mech,
            report::cpg_table::mechanism_seeds_markdown(&rows).as_bytes(),
        )?;
    }
    // Issue 26: Table III in the CPG window, and the old whole-run window beside it.
    let whole_dir = out.join(WHOLE_RUN_DIR);
    let paper = crate::spec::paper();
    let files = write_aggregate(
        &results,
        out,
        &AggregateOptions {
            window: Some(format!(
                "CPG-driven strides only: from {} s after the hand-over to the CPG, the last \
                 stride skipped (issue 26). The old window (SCONE Studio's: from the third \
                 stride of the run, the reference reflex gait before the hand-over included) \
                 is in `{WHOLE_RUN_DIR}/table3-seeds.md`, for comparison.",
                report::CPG_WINDOW_AFTER_SWITCH_S
            )),
            ..Default::default()
        },
        paper,
    )
    .map_err(report_err)?;
    write_aggregate(
        &whole,
        &whole_dir,
        &AggregateOptions {
            window: Some(
                "**the old whole-run window, for comparison only** (before issue 26): from \
                 the third stride of the run, the reference reflex gait before the hand-over \
                 included. Table III is `../table3-seeds.md` (CPG-driven strides)."
                    .into(),
            ),
            ..Default::default()
        },
        paper,
    )
    .map_err(report_err)?;
    Ok(SeedsOutcome {
        seeds,
        per_seed,
        files,
        notes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn summary(v: f64, fell: bool) -> sim::Summary {
        sim::Summary {
            duration_s: 20.0,
            fell,
            velocity_mps: v,
            step_frequency_hz: 1.6,
            step_length_m: v / 1.6,
            cost_of_transport: 3.0,
        }
    }

    #[test]
    fn study_json_old_and_new_fields_parse_and_replays_fill_in() {
        let d = tempfile::tempdir().unwrap();
        let s1 = d.path().join("seed-1");
        std::fs::create_dir_all(&s1).unwrap();
        let replay = |v: f64, valid: Option<bool>| {
            serde_json::to_value(Replayed {
                fitness: 1.0,
                summary: summary(v, false),
                valid,
                failed_checks: vec![],
                switched_at_s: None,
                periodic_at_switch: None,
                survival: None,
                perturbed: None,
            })
            .unwrap()
        };
        // Old fields only for UBG; the new ones (attempts as a list, nested_ok, a reason)
        // and an unknown field for TLU; TLU step 2 not done (missing).
        let j = serde_json::json!({
            "quick": true,
            "controllers": {
                "ubg": {
                    "robustness": {"done": true, "replay": replay(1.0, None), "walking": 8,
                        "switch_times_s": [0.5,1.0,1.5,2.0,2.5,3.0,3.5,4.0,4.5,5.0],
                        "robust": true, "selected": "/x/runs/ubg-full/0136_12.345.par"},
                    "step3": {"done": true, "replay": replay(1.2, Some(true))}
                },
                "tlu": {
                    "robustness": {"done": true, "replay": replay(0.9, Some(false)), "walking": 3,
                        "robust": false, "selected": "/x/runs/tlu-full/best.par",
                        "selected_is_best": true, "best_generation": 7,
                        "chosen_generation": 19, "choice": "newest valid walking"},
                    "step1": {"done": true, "replay": replay(1.3, Some(true)), "attempts": [{}, {}],
                        "nested_ok": true, "future_field": 1},
                    "step2": {"done": false, "replay": replay(1.4, None)},
                    "step3": {"done": true, "replay": replay(1.1, Some(true)), "attempts": 3,
                        "nested_ok": false}
                }
            }
        });
        std::fs::write(s1.join(STUDY_JSON), j.to_string()).unwrap();
        assert!(is_multi_seed(d.path()));
        assert!(!is_multi_seed(&s1), "a seed folder is a study folder");
        let mut notes = vec![];
        let r = seed_result(1, &s1, &mut notes).unwrap();
        let u = &r.controllers["UBG"];
        assert_eq!(u.stages.len(), 2);
        assert_eq!(u.stages["two-step"].source, Source::Replay);
        let ur = u.robustness.as_ref().unwrap();
        assert_eq!(
            (ur.walking, ur.of, ur.chosen_generation),
            (Some(8), 10, Some(136))
        );
        let t = &r.controllers["TLU"];
        assert!(!t.stages.contains_key("step2"), "not done: missing");
        assert_eq!(t.stages["step1"].attempts, Some(2));
        assert_eq!(t.stages["step3"].attempts, Some(3));
        assert_eq!(t.stages["step3"].nested_ok, Some(false));
        assert_eq!(t.stages["two-step"].valid, Some(false));
        let tr = t.robustness.as_ref().unwrap();
        assert_eq!(tr.chosen_generation, Some(19));
        assert_eq!(tr.reason.as_deref(), Some("newest valid walking"));
        // The aggregate over it: written in DIR.
        std::fs::create_dir_all(s1.join("report")).unwrap();
        std::fs::write(s1.join("report").join("table3.md"), "").unwrap();
        let o = write_seeds_report(d.path(), None, |_, _| {}).unwrap();
        assert!(d.path().join("table3-seeds.md").is_file());
        assert!(o.files.figure.is_file());
        let md = std::fs::read_to_string(&o.files.table_md).unwrap();
        assert!(md.contains("NESTED FAIL, 3 attempts"), "{md}");
        // A broken study.json is an input error naming the file.
        std::fs::write(s1.join(STUDY_JSON), "{\"controllers\": 3}").unwrap();
        let e = write_seeds_report(d.path(), None, |_, _| {}).unwrap_err();
        assert!(e.is_input() && e.to_string().contains("study.json"), "{e}");
    }
}
