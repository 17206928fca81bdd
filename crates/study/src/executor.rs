//! Executors for the work that runs many optimizations: a sweep ([`crate::sweep`]) or the
//! study's pipeline as stages of tasks ([`crate::tasks`]), on this machine or as SLURM job
//! arrays (the `exec` crate). A run folder's `plan.json` ([`RunPlan`]) names every task and
//! its folder; `cpg-walk task DIR STAGE INDEX` runs one ([`RunPlan::run_task`]), which is
//! what the batch scripts call, and what the local executor does for each task in turn.
//! Every task follows `exec`'s folder protocol (`done.json`, `failed.json`, a lock), so a
//! finished task is skipped by every later run, local or SLURM.

use crate::pipeline::StudyEvent;
use crate::sweep::{self, SweepSpec, SweepTask};
use crate::tasks::StudyPlan;
use exec::slurm::{self as sl, INDEX, THREADS};
use exec::status::State;
use exec::task::{self, Outcome};
use serde::{Deserialize, Serialize};
use sim::results::ResultsDir;
use sim::{Error, Result, RunEvent};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

/// The plan of a run folder.
pub const PLAN: &str = "plan.json";
const PLAN_FORMAT: u32 = 1;

/// `exec`'s errors as `sim`'s (bad input stays bad input).
pub fn exec_error(e: exec::Error) -> Error {
    match e {
        exec::Error::BadInput(m) => Error::input(m),
        exec::Error::Io { path, err } => Error::Io { path, source: err },
        other => Error::runtime(other.to_string()),
    }
}

/// What the tasks of a run are.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Work {
    /// One stage, `optimize`: one optimization per task.
    Sweep {
        spec: SweepSpec,
        tasks: Vec<SweepTask>,
    },
    /// The study's pipeline.
    Study(StudyPlan),
    /// A robustness battery, one stage `battery` of one task per job (issue 27).
    Battery(crate::battery::BatteryPlan),
}

/// `DIR/plan.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunPlan {
    pub format: u32,
    pub plan: exec::Plan,
    pub work: Work,
}

/// What a task tells its caller while it runs.
#[derive(Debug)]
pub enum TaskEvent<'a> {
    Started {
        stage: &'a str,
        index: usize,
        dir: &'a Path,
    },
    /// Finished before: not run again.
    Skipped { stage: &'a str, index: usize },
    /// An event of a sweep task's optimization.
    Run(RunEvent<'a>),
    /// An event of a study task.
    Study(StudyEvent<'a>),
}

impl RunPlan {
    /// Plans the sweep `spec` in the folder `out` (absolute) and saves the plan.
    pub fn sweep(spec: &SweepSpec, out: &Path) -> Result<RunPlan> {
        let tasks = sweep::plan(spec, out)?;
        let plan = exec::Plan {
            dir: out.to_path_buf(),
            stages: vec![exec::Stage {
                name: "optimize".into(),
                tasks: tasks
                    .iter()
                    .map(|t| out.join("tasks").join(&t.name))
                    .collect(),
                after: vec![],
            }],
        };
        let rp = RunPlan {
            format: PLAN_FORMAT,
            plan,
            work: Work::Sweep {
                spec: spec.clone(),
                tasks,
            },
        };
        rp.save()?;
        Ok(rp)
    }

    /// Plans the study `sp` in the folder `out` (absolute) and saves the plan.
    pub fn study(sp: StudyPlan, out: &Path) -> Result<RunPlan> {
        let rp = RunPlan {
            format: PLAN_FORMAT,
            plan: sp.plan(out)?,
            work: Work::Study(sp),
        };
        rp.save()?;
        Ok(rp)
    }

    /// Plans the battery `bp` in the folder `out` (absolute): tasks `out/tasks/job-NNNN`.
    pub fn battery(bp: crate::battery::BatteryPlan, out: &Path) -> Result<RunPlan> {
        let plan = exec::Plan {
            dir: out.to_path_buf(),
            stages: vec![exec::Stage {
                name: "battery".into(),
                tasks: (0..bp.jobs)
                    .map(|i| out.join("tasks").join(format!("job-{i:04}")))
                    .collect(),
                after: vec![],
            }],
        };
        let rp = RunPlan {
            format: PLAN_FORMAT,
            plan,
            work: Work::Battery(bp),
        };
        rp.save()?;
        Ok(rp)
    }

    /// Waits until every task has finished (`done.json`), polling every `poll`; an error
    /// names the first failed task, or says that SLURM holds none of the unfinished ones
    /// any more. Returns the summaries in task order.
    pub fn wait_done(
        &self,
        poll: std::time::Duration,
        cancel: &AtomicBool,
    ) -> Result<Vec<serde_json::Value>> {
        let dirs: Vec<&Path> = self.plan.tasks().map(|t| t.dir).collect();
        let mut idle_polls = 0;
        loop {
            let mut done = Vec::new();
            for d in &dirs {
                if let Some(f) = task::failure(d).map_err(exec_error)? {
                    return Err(Error::runtime(format!("{}: failed: {f}", d.display())));
                }
                if let Some(v) = task::done(d).map_err(exec_error)? {
                    done.push(v);
                }
            }
            if done.len() == dirs.len() {
                return Ok(done);
            }
            if cancel.load(std::sync::atomic::Ordering::SeqCst) {
                return Err(Error::Interrupted);
            }
            // A task between its job's end and its done.json is not lost: only several
            // polls in a row with nothing queued or running are.
            let active = sl::query(&self.plan.dir)
                .map_err(exec_error)?
                .values()
                .any(|j| j.is_active());
            idle_polls = if active { 0 } else { idle_polls + 1 };
            if idle_polls > 10 {
                return Err(Error::runtime(format!(
                    "{}: {} of {} tasks unfinished and none queued or running",
                    self.plan.dir.display(),
                    dirs.len() - done.len(),
                    dirs.len()
                )));
            }
            std::thread::sleep(poll);
        }
    }

    /// Reads `DIR/plan.json`.
    pub fn load(dir: &Path) -> Result<RunPlan> {
        let p = dir.join(PLAN);
        let rp: RunPlan = exec::read_json(&p).map_err(exec_error)?.ok_or_else(|| {
            Error::input_in(
                dir,
                format!("no {PLAN}: not a sweep or study folder of an executor"),
            )
        })?;
        if rp.format != PLAN_FORMAT {
            return Err(Error::input_in(
                &p,
                format!("plan format {} (this build reads {PLAN_FORMAT})", rp.format),
            ));
        }
        Ok(rp)
    }

    /// Writes `DIR/plan.json`; a folder that holds another plan is refused.
    fn save(&self) -> Result<()> {
        self.plan.validate().map_err(exec_error)?;
        let p = self.plan.dir.join(PLAN);
        if let Some(prev) = exec::read_json::<RunPlan>(&p).ok().flatten() {
            if &prev != self {
                return Err(sim::Refusal::HoldsOther {
                    path: self.plan.dir.clone(),
                    what: "another run".into(),
                }
                .into());
            }
        }
        exec::write_json(&p, self).map_err(exec_error)
    }

    /// Runs one task without the folder protocol; its `done.json` summary.
    fn body(
        &self,
        stage: &str,
        index: usize,
        dir: &Path,
        threads: usize,
        cancel: &AtomicBool,
        on_event: &mut dyn FnMut(TaskEvent),
    ) -> Result<serde_json::Value> {
        on_event(TaskEvent::Started { stage, index, dir });
        let t0 = std::time::Instant::now();
        let mut v = match &self.work {
            Work::Sweep { spec, tasks } => {
                let t = tasks
                    .get(index)
                    .ok_or_else(|| Error::input(format!("no sweep task {index}")))?;
                let s = sweep::run_task(spec, t, dir, threads, cancel, |e| {
                    on_event(TaskEvent::Run(e))
                })?;
                serde_json::to_value(s).expect("plain data")
            }
            Work::Study(sp) => sp.run_task(stage, index, threads, cancel, |e| {
                on_event(TaskEvent::Study(e))
            })?,
            Work::Battery(bp) => bp.run_job(index)?,
        };
        // The one field that differs between two runs of a task: its own wall time.
        v["wall_time_s"] = serde_json::json!(t0.elapsed().as_secs_f64());
        Ok(v)
    }

    /// Records a failure in the task's folder (not an interruption: that one resumes).
    fn note_failure(dir: &Path, e: &Error) -> Result<()> {
        if !matches!(e, Error::Interrupted) {
            let code = if e.is_input() { 2 } else { 1 };
            task::mark_failed(dir, &e.to_string(), code).map_err(exec_error)?;
        }
        Ok(())
    }

    /// Runs task `index` of `stage` under the folder protocol: skipped when done, refused
    /// while another process runs it, `failed.json` on failure. `cancel` finishes the
    /// generation, checkpoints and returns [`Error::Interrupted`].
    pub fn run_task(
        &self,
        stage: &str,
        index: usize,
        threads: usize,
        cancel: &AtomicBool,
        mut on_event: impl FnMut(TaskEvent),
    ) -> Result<serde_json::Value> {
        let t = self.plan.task(stage, index).map_err(exec_error)?;
        let outcome = task::run_one(t.dir, || {
            self.body(stage, index, t.dir, threads, cancel, &mut on_event)
        })
        .map_err(exec_error)?;
        match outcome {
            Outcome::Skipped(v) => {
                on_event(TaskEvent::Skipped { stage, index });
                Ok(v)
            }
            Outcome::Done(v) => Ok(v),
            Outcome::Busy => Err(Error::runtime(format!(
                "{}: another process is running this task",
                t.dir.display()
            ))),
            Outcome::Error(e) => {
                Self::note_failure(t.dir, &e)?;
                Err(e)
            }
        }
    }

    /// Runs every unfinished task here, stage after stage; the number of tasks that had
    /// finished before. Refuses while SLURM has tasks of this folder queued or running.
    pub fn run_local(
        &self,
        threads: usize,
        cancel: &AtomicBool,
        mut on_event: impl FnMut(TaskEvent),
    ) -> Result<usize> {
        self.refuse_if_queued()?;
        let r = exec::local::run(&self.plan, |t| {
            let r = self.body(t.stage, t.index, t.dir, threads, cancel, &mut on_event);
            if let Err(e) = &r {
                Self::note_failure(t.dir, e)?;
            }
            r
        });
        match r {
            Ok(ran) => Ok(ran.iter().filter(|r| r.skipped).count()),
            Err(exec::local::Stopped::Task { error, .. }) => Err(error),
            Err(exec::local::Stopped::Busy { stage, index }) => Err(Error::runtime(format!(
                "task {stage} {index} is running in another process"
            ))),
            Err(exec::local::Stopped::Exec(e)) => Err(exec_error(e)),
        }
    }

    /// Tasks of this folder that SLURM has queued or running: running them again now would
    /// run them twice.
    fn refuse_if_queued(&self) -> Result<()> {
        let active: Vec<String> = sl::query(&self.plan.dir)
            .map_err(exec_error)?
            .into_iter()
            .filter(|(_, j)| j.is_active())
            .map(|((s, i), j)| format!("{s} {i} ({} {})", j.job, j.state))
            .collect();
        if active.is_empty() {
            return Ok(());
        }
        Err(Error::runtime(format!(
            "{}: {} tasks are still queued or running on SLURM: {}{}; wait for them or scancel them",
            self.plan.dir.display(),
            active.len(),
            active.iter().take(5).cloned().collect::<Vec<_>>().join(", "),
            if active.len() > 5 { ", …" } else { "" }
        )))
    }

    /// Writes the batch scripts of the unfinished tasks (each runs `exe task DIR STAGE
    /// INDEX`) and, unless `dry_run`, submits them.
    pub fn submit(&self, o: &sl::Options, exe: &Path, dry_run: bool) -> Result<Submission> {
        if !dry_run {
            sl::available().map_err(|why| Error::ExecutorUnavailable {
                executor: "slurm".into(),
                why,
            })?;
            self.refuse_if_queued()?;
        }
        let dir = self.plan.dir.display().to_string();
        let argv = |s: &exec::Stage| {
            vec![
                exe.display().to_string(),
                "task".into(),
                dir.clone(),
                s.name.clone(),
                INDEX.into(),
                "--threads".into(),
                THREADS.into(),
            ]
        };
        let scripts = sl::write_scripts(&self.plan, o, &argv, &|s, i| {
            !s.tasks[i].join(task::DONE).exists()
        })
        .map_err(exec_error)?;
        if scripts.is_empty() {
            return Ok(Submission::NothingToDo);
        }
        let commands = sl::submit_script(&self.plan, &scripts).map_err(exec_error)?;
        let submit_sh = self.plan.dir.join(sl::SLURM_DIR).join(sl::SUBMIT);
        exec::write_atomic(&submit_sh, commands.as_bytes()).map_err(exec_error)?;
        if dry_run {
            return Ok(Submission::DryRun {
                scripts,
                commands,
                submit_sh,
            });
        }
        let t0 = std::time::Instant::now();
        let arrays = sl::submit(&self.plan, &scripts).map_err(exec_error)?;
        Ok(Submission::Submitted {
            arrays,
            seconds: t0.elapsed().as_secs_f64(),
        })
    }
}

/// What [`RunPlan::submit`] did.
#[derive(Debug)]
pub enum Submission {
    /// Every task has finished.
    NothingToDo,
    /// The scripts and the `sbatch` commands (also in `submit_sh`); nothing submitted.
    DryRun {
        scripts: Vec<sl::Script>,
        commands: String,
        submit_sh: PathBuf,
    },
    Submitted {
        arrays: Vec<sl::Submitted>,
        /// [s] the `sbatch` calls took.
        seconds: f64,
    },
}

/// One task's status.
#[derive(Clone, Debug, Serialize)]
pub struct StatusRow {
    pub stage: String,
    pub index: usize,
    /// The task folder, relative to the run folder.
    pub task: String,
    pub state: State,
    /// Generations written (optimizations).
    pub generations: Option<u64>,
    /// Best fitness so far (exact, from `run.json`).
    pub best_fitness: Option<f64>,
    /// SLURM's state and reason, exit code, requeues; or why it failed.
    pub detail: String,
    /// The SLURM array element, where it was submitted.
    pub job: Option<String>,
}

/// The progress of a results folder: (generations in `history.txt`, best fitness in
/// `run.json`); `None` before the first generation.
pub fn progress(dir: &Path) -> Option<(u64, Option<f64>)> {
    let r = ResultsDir::new(dir);
    let h = std::fs::read_to_string(r.history()).ok()?;
    let gens = h
        .lines()
        .filter_map(|l| l.split('\t').next()?.parse::<u64>().ok())
        .max()?
        + 1;
    Some((
        gens,
        r.read_run_info()
            .ok()
            .flatten()
            .and_then(|i| i.best_fitness),
    ))
}

/// The status of every task of the run in `dir`, from the task folders and, where it was
/// submitted, SLURM.
pub fn status(dir: &Path) -> Result<Vec<StatusRow>> {
    if !dir.join(PLAN).exists() && dir.join(crate::STUDY_JSON).exists() {
        return study_status(dir);
    }
    let rp = RunPlan::load(dir)?;
    let st =
        exec::status::status(&rp.plan, &|d| ResultsDir::new(d).has_run()).map_err(exec_error)?;
    Ok(st
        .into_iter()
        .map(|s| {
            let (generations, best) = progress(&s.dir).unzip();
            StatusRow {
                task: s
                    .dir
                    .strip_prefix(dir)
                    .unwrap_or(&s.dir)
                    .display()
                    .to_string(),
                stage: s.stage,
                index: s.index,
                state: s.state,
                generations,
                best_fitness: best.flatten(),
                detail: s.detail,
                job: s.job.map(|j| j.job),
            }
        })
        .collect())
}

/// The status of a study folder run by the local pipeline (no `plan.json`): its stages from
/// `study.json`, the progress of their runs from `runs/<ctrl>-<stage>/`.
fn study_status(dir: &Path) -> Result<Vec<StatusRow>> {
    let st = crate::StudyState::load(&dir.join(crate::STUDY_JSON))?;
    let mut rows = Vec::new();
    for (ci, (ctrl, stages)) in st.controllers.iter().enumerate() {
        for stage in crate::PAPER.iter().map(|s| s.name()) {
            let run = dir.join("runs").join(crate::pipeline::stem(ctrl, stage));
            let (generations, best) = progress(&run).unzip();
            let done = stages.get(stage).is_some_and(|r| r.done);
            let started = ResultsDir::new(&run).has_run();
            rows.push(StatusRow {
                stage: stage.to_string(),
                index: ci,
                task: format!("{ctrl}-{stage}"),
                state: if done { State::Done } else { State::Pending },
                generations,
                best_fitness: best.flatten(),
                detail: if !done && started {
                    "interrupted or running; resumes from its checkpoint".into()
                } else {
                    String::new()
                },
                job: None,
            });
        }
    }
    Ok(rows)
}

/// Whether `dir` holds a sweep's plan.
pub fn is_sweep(dir: &Path) -> bool {
    matches!(
        RunPlan::load(dir),
        Ok(RunPlan {
            work: Work::Sweep { .. },
            ..
        })
    )
}

/// The sweep report of the sweep folder `dir` (see [`sweep::report`]) into `out`
/// (default `dir/report`).
pub fn sweep_report(
    dir: &Path,
    out: Option<&Path>,
) -> Result<(Vec<sweep::ReportRow>, Vec<sweep::PointRow>, Vec<PathBuf>)> {
    let rp = RunPlan::load(dir)?;
    let Work::Sweep { tasks, .. } = &rp.work else {
        return Err(Error::input_in(dir, "not a sweep folder"));
    };
    let states: Vec<(String, Option<u64>, Option<f64>)> = status(dir)?
        .into_iter()
        .map(|r| (r.state.to_string(), r.generations, r.best_fitness))
        .collect();
    let out = out
        .map(Path::to_path_buf)
        .unwrap_or_else(|| dir.join("report"));
    sweep::report(dir, tasks, &states, &out)
}
