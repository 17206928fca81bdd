//! The study pipeline as stages of independent tasks, for an executor (`cpg-walk study
//! --executor slurm`): one stage per [`Stage`] of the spec, one task per (seed ×
//! controller), and a last stage `report` with one task per seed.
//!
//! Which stage waits for which comes from the data: a robustness stage waits for the run it
//! checks (`of`); an optimization stage waits for every earlier stage whose published
//! `.par` (`<ctrl>-<name>.par`) its scenario imports, and for the stage it is `nested_in`;
//! `report` waits for the stages nothing else waits for. For the paper's pipeline: mimic →
//! full → robustness → step1 → step2 → step3 → report.
//!
//! A task runs [`crate::pipeline::run_stage`] in the study folder, exactly what the local
//! pipeline runs for that stage; its record goes to the task folder's `done.json`
//! (`<study>/runs/<ctrl>-<stage>/`; the robustness task's folder only holds that), and the
//! report task assembles `study.json` from those records. Task index i of a per-controller
//! stage is seed ⌊i / C⌋, controller i mod C (C controllers). With several seeds each seed
//! S has its own study folder `<out>/seed-S`.

use crate::pipeline::{run_stage, stem, StudyEvent, StudyOptions, STUDY_JSON};
use crate::spec::{Publish, Stage, PAPER};
use crate::state::{StageRecord, StudyState};
use serde::{Deserialize, Serialize};
use sim::{Error, Result};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

/// Name of the last stage.
pub const REPORT: &str = "report";

/// What the study's tasks need (stored in `plan.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StudyPlan {
    /// Folder of the `<ctrl>-<stage>.scone` files (absolute).
    pub scenarios: PathBuf,
    pub controllers: Vec<String>,
    /// Stage names, in order (of [`PAPER`]).
    pub stages: Vec<String>,
    pub quick: bool,
    /// [`StudyOptions::nested_margin_mps`] [m/s] (absent: 0).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub nested_margin_mps: f64,
    /// Per seed: the seed (`None`: each scenario's own) and its study folder.
    pub replicates: Vec<(Option<u64>, PathBuf)>,
    /// [`StudyOptions::variant`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub variant: Option<String>,
    /// [`StudyOptions::preset`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub preset: Option<String>,
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

fn published(s: &Stage) -> Option<&'static str> {
    match *s {
        Stage::Optimize {
            name,
            publish: Publish::MimicBest | Publish::NewestWalking,
            ..
        } => Some(name),
        Stage::Optimize { .. } => None,
        Stage::Robustness { publish_as, .. } => Some(publish_as),
    }
}

impl StudyPlan {
    /// The paper's stages for `controllers`.
    pub fn paper(
        scenarios: PathBuf,
        controllers: Vec<String>,
        quick: bool,
        replicates: Vec<(Option<u64>, PathBuf)>,
    ) -> StudyPlan {
        StudyPlan {
            scenarios,
            controllers,
            stages: PAPER.iter().map(|s| s.name().to_string()).collect(),
            quick,
            nested_margin_mps: -crate::restarts::NESTED_TOLERANCE_MPS,
            replicates,
            variant: None,
            preset: None,
        }
    }

    fn spec(&self) -> Result<Vec<Stage>> {
        self.stages
            .iter()
            .map(|n| {
                PAPER
                    .iter()
                    .copied()
                    .find(|s| s.name() == n)
                    .ok_or_else(|| Error::input(format!("study: no stage `{n}`")))
            })
            .collect()
    }

    /// Which earlier stages each stage waits for (see the module docs).
    pub fn dependencies(&self) -> Result<Vec<(String, Vec<String>)>> {
        let spec = self.spec()?;
        let mut out: Vec<(String, Vec<String>)> = Vec::new();
        for (i, s) in spec.iter().enumerate() {
            let after = match *s {
                Stage::Robustness { of, .. } => vec![of.to_string()],
                Stage::Optimize {
                    name, nested_in, ..
                } => {
                    let mut texts = String::new();
                    for c in &self.controllers {
                        let p = self.scenarios.join(format!("{}.scone", stem(c, name)));
                        texts.push_str(&std::fs::read_to_string(&p).map_err(Error::io(&p))?);
                    }
                    // A nested step compares with the smaller step's published result
                    // (issue 13), so it runs after it.
                    spec[..i]
                        .iter()
                        .filter(|e| {
                            nested_in == Some(e.name())
                                || published(e).is_some_and(|n| {
                                    self.controllers
                                        .iter()
                                        .any(|c| texts.contains(&format!("{}.par", stem(c, n))))
                                })
                        })
                        .map(|e| e.name().to_string())
                        .collect()
                }
            };
            out.push((s.name().to_string(), after));
        }
        let sinks: Vec<String> = out
            .iter()
            .filter(|(n, _)| !out.iter().any(|(_, a)| a.contains(n)))
            .map(|(n, _)| n.clone())
            .collect();
        out.push((REPORT.to_string(), sinks));
        Ok(out)
    }

    /// The stages and their task folders.
    pub fn plan(&self, dir: &Path) -> Result<exec::Plan> {
        let stages = self
            .dependencies()?
            .into_iter()
            .map(|(name, after)| {
                let tasks = if name == REPORT {
                    self.replicates
                        .iter()
                        .map(|(_, d)| d.join("runs").join(REPORT))
                        .collect()
                } else {
                    self.replicates
                        .iter()
                        .flat_map(|(_, d)| {
                            self.controllers
                                .iter()
                                .map(|c| d.join("runs").join(stem(c, &name)))
                                .collect::<Vec<_>>()
                        })
                        .collect()
                };
                exec::Stage { name, tasks, after }
            })
            .collect();
        Ok(exec::Plan {
            dir: dir.to_path_buf(),
            stages,
        })
    }

    /// Runs task `index` of `stage`: its record for `done.json` (as JSON).
    pub fn run_task(
        &self,
        stage: &str,
        index: usize,
        threads: usize,
        cancel: &AtomicBool,
        on_event: impl FnMut(StudyEvent),
    ) -> Result<serde_json::Value> {
        let nc = self.controllers.len().max(1);
        if stage == REPORT {
            let (seed, out) = self
                .replicates
                .get(index)
                .ok_or_else(|| Error::input(format!("study: no report task {index}")))?;
            return self.report(*seed, out, on_event);
        }
        let (seed, out) = self
            .replicates
            .get(index / nc)
            .ok_or_else(|| Error::input(format!("study: no task {stage} {index}")))?;
        let ctrl = &self.controllers[index % nc];
        let o = StudyOptions {
            out: out.clone(),
            scenarios: self.scenarios.clone(),
            controllers: self.controllers.clone(),
            stages: self.spec()?,
            threads,
            seed: *seed,
            quick: self.quick,
            nested_margin_mps: self.nested_margin_mps,
            variant: self.variant.clone(),
            preset: self.preset.clone(),
        };
        let mut rec = run_stage(&o, ctrl, stage, cancel, on_event)?;
        rec.done = true;
        Ok(serde_json::to_value(rec).expect("plain data"))
    }

    /// The report task: `study.json` from the finished tasks' records, then the report.
    fn report(
        &self,
        seed: Option<u64>,
        out: &Path,
        mut on_event: impl FnMut(StudyEvent),
    ) -> Result<serde_json::Value> {
        let mut st = StudyState {
            quick: Some(self.quick),
            seed,
            ..Default::default()
        };
        for c in &self.controllers {
            for s in &self.stages {
                let d = out.join("runs").join(stem(c, s));
                let done = exec::task::done(&d).map_err(|e| Error::runtime(e.to_string()))?;
                if let Some(v) = done {
                    let rec: StageRecord = serde_json::from_value(v).map_err(|e| {
                        Error::input_in(
                            &d.join(exec::task::DONE),
                            format!("not a stage record ({e})"),
                        )
                    })?;
                    *st.stage(c, s) = rec;
                }
            }
        }
        st.total_wall_time_s = Some(st.total_wall_time());
        let path = out.join(STUDY_JSON);
        st.save(&path)?;
        let report = crate::write_report(out, None, |par, scenario| {
            on_event(StudyEvent::Tracing { par, scenario })
        });
        match &report {
            Ok(_) => st.report = Some(out.join("report").display().to_string()),
            Err(e) => st.report_error = Some(e.to_string()),
        }
        st.save(&path)?;
        Ok(serde_json::json!({ "study": path.display().to_string() }))
    }
}

/// Checks that every optimization stage's scenario exists (bad input naming the missing one).
pub fn check_scenarios(scenarios: &Path, controllers: &[String]) -> Result<()> {
    if controllers.is_empty() {
        return Err(Error::input("study: no controller given"));
    }
    for c in controllers {
        for s in PAPER {
            let Stage::Optimize { name, .. } = s else {
                continue;
            };
            let p = scenarios.join(format!("{}.scone", stem(c, name)));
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
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_papers_stages_chain_as_the_study_does() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/study");
        let p = StudyPlan::paper(
            dir,
            vec!["ubg".into(), "tlu".into()],
            true,
            vec![(Some(1), "/s1".into()), (Some(2), "/s2".into())],
        );
        let deps = p.dependencies().unwrap();
        let get = |n: &str| deps.iter().find(|(s, _)| s == n).unwrap().1.clone();
        assert!(get("mimic").is_empty());
        assert_eq!(get("full"), ["mimic"]);
        assert_eq!(get("robustness"), ["full"]);
        // Every step starts from the two-step solution; step 2 is nested in step 1's
        // search space and step 3 in step 2's, so each waits for the smaller one (issue 13).
        assert_eq!(get("step1"), ["robustness"]);
        assert_eq!(get("step2"), ["robustness", "step1"]);
        assert_eq!(get("step3"), ["robustness", "step2"]);
        assert_eq!(get(REPORT), ["step3"]);
        let plan = p.plan(Path::new("/out")).unwrap();
        plan.validate().unwrap();
        let full = plan.stage("full").unwrap();
        assert_eq!(full.tasks.len(), 4, "2 seeds × 2 controllers");
        assert_eq!(full.tasks[3], Path::new("/s2/runs/tlu-full"));
        assert_eq!(plan.stage(REPORT).unwrap().tasks.len(), 2);
    }
}
