//! The executor commands: `sweep`, `study --executor …`, `task`, `status`, and `report` of a
//! sweep folder: flags → `study::executor` → printing.

use crate::commands::study_event;
use crate::progress::Progress;
use crate::{ExecArgs, ExecutorArg, ReportArgs, StatusArgs, StudyArgs, SweepArgs, TaskArgs};
use exec::status::State;
use serde_json::{json, Value};
use sim::{Error, Result};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use study::executor::{RunPlan, Submission, TaskEvent};
use study::sweep::{self, Dimension, SweepSpec};
use study::tasks::StudyPlan;

/// The SLURM settings: the config file, then the flags.
fn slurm_options(a: &ExecArgs, threads: Option<usize>) -> Result<exec::slurm::Options> {
    let mut o = match &a.slurm_config {
        Some(f) => exec::slurm::Options::from_file(f).map_err(study::executor::exec_error)?,
        None => exec::slurm::Options::default(),
    };
    if a.partition.is_some() {
        o.partition = a.partition.clone();
    }
    if a.account.is_some() {
        o.account = a.account.clone();
    }
    if a.time.is_some() {
        o.time = a.time.clone();
    }
    o.sbatch.extend(a.sbatch.iter().cloned());
    if let Some(t) = threads {
        o.cpus_per_task = t;
    }
    o.validate().map_err(study::executor::exec_error)?;
    Ok(o)
}

/// The folder, created and made absolute (batch scripts need absolute paths).
pub(crate) fn absolute_dir(out: &Path) -> Result<PathBuf> {
    std::fs::create_dir_all(out).map_err(Error::io(out))?;
    out.canonicalize().map_err(Error::io(out))
}

/// Runs the plan here, or submits it; false for a dry run (nothing ran or was submitted).
pub(crate) fn execute(
    rp: &RunPlan,
    a: &ExecArgs,
    threads: Option<usize>,
    cancel: &AtomicBool,
) -> Result<bool> {
    let o = slurm_options(a, threads)?;
    if a.executor == ExecutorArg::Local {
        if a.dry_run {
            return Err(Error::input(
                "--dry-run writes SLURM batch scripts: use it with --executor slurm",
            ));
        }
        let n = rp.plan.tasks().count();
        let mut p = Progress::default();
        let skipped = rp.run_local(threads.unwrap_or(0), cancel, |e| task_event(&mut p, e))?;
        eprintln!(
            "{}: all {n} tasks done ({skipped} finished before)",
            rp.plan.dir.display()
        );
        return Ok(true);
    }
    let exe = std::env::current_exe()
        .and_then(|p| p.canonicalize())
        .map_err(|e| Error::runtime(format!("the cpg-walk binary's path: {e}")))?;
    match rp.submit(&o, &exe, a.dry_run)? {
        Submission::NothingToDo => eprintln!(
            "{}: every task has finished; nothing to submit",
            rp.plan.dir.display()
        ),
        Submission::DryRun {
            scripts,
            commands,
            submit_sh,
        } => {
            for s in &scripts {
                eprintln!(
                    "wrote {} (array {}, {} tasks)",
                    s.path.display(),
                    exec::compact_ranges(&s.indices),
                    s.indices.len()
                );
            }
            print!("{commands}");
            eprintln!(
                "dry run: nothing submitted; submit with `bash {}`",
                submit_sh.display()
            );
            return Ok(false);
        }
        Submission::Submitted { arrays, seconds } => {
            for s in &arrays {
                println!(
                    "submitted stage {}: array job {} ({} tasks)",
                    s.stage,
                    s.job_id,
                    s.indices.len()
                );
            }
            eprintln!(
                "{} arrays submitted in {seconds:.2} s; watch with `cpg-walk status {}`",
                arrays.len(),
                rp.plan.dir.display()
            );
        }
    }
    Ok(true)
}

fn task_event(p: &mut Progress, e: TaskEvent) {
    match e {
        TaskEvent::Started { stage, index, dir } => {
            eprintln!("task {stage} {index}: {} …", dir.display())
        }
        TaskEvent::Skipped { stage, index } => {
            eprintln!("task {stage} {index}: finished before, skipped")
        }
        TaskEvent::Run(e) => p.event(e),
        TaskEvent::Study(e) => study_event(p, e),
    }
}

/// `cpg-walk sweep`.
pub fn sweep(a: SweepArgs, cancel: &AtomicBool) -> Result<()> {
    let out = a.out.clone().unwrap_or_else(|| {
        PathBuf::from("results").join(format!(
            "sweep-{}",
            a.scenario
                .file_stem()
                .map(|x| x.to_string_lossy().to_string())
                .unwrap_or_default()
        ))
    });
    let spec = SweepSpec {
        scenario: a
            .scenario
            .canonicalize()
            .map_err(|e| Error::input_in(&a.scenario, e.to_string()))?,
        seeds: match &a.seeds {
            Some(s) => sweep::parse_seeds(s)?,
            None => Vec::new(),
        },
        dimensions: a
            .overrides
            .iter()
            .map(|o| Dimension::parse(o))
            .collect::<Result<_>>()?,
        max_generations: a.max_generations,
    };
    let out = absolute_dir(&out)?;
    let rp = RunPlan::sweep(&spec, &out)?;
    let n = rp.plan.stages[0].tasks.len();
    let seeds = spec.seeds.len().max(1);
    eprintln!(
        "{}: sweep of {n} tasks ({seeds} seeds × {} grid points)",
        out.display(),
        n / seeds
    );
    execute(&rp, &a.exec, a.threads, cancel).map(|_| ())
}

/// `cpg-walk study` with `--executor slurm`, `--dry-run` or `--seeds`.
pub fn study(a: StudyArgs, cancel: &AtomicBool) -> Result<()> {
    let controllers = crate::commands::study_controllers(&a)?;
    study::tasks::check_scenarios(&a.scenarios, &controllers)?;
    let out = absolute_dir(&a.out)?;
    let replicates = match &a.seeds {
        Some(s) => sweep::parse_seeds(s)?
            .into_iter()
            .map(|s| (Some(s), out.join(format!("seed-{s}"))))
            .collect(),
        None => vec![(a.seed, out.clone())],
    };
    let scenarios = a
        .scenarios
        .canonicalize()
        .map_err(|e| Error::input_in(&a.scenarios, e.to_string()))?;
    if !a.nested_margin.is_finite() {
        return Err(Error::input(format!(
            "--nested-margin {}: expected a finite speed [m/s]",
            a.nested_margin
        )));
    }
    let mut sp = StudyPlan::paper(scenarios, controllers, a.quick, replicates);
    sp.nested_margin_mps = a.nested_margin;
    sp.variant = a.variant.clone();
    sp.preset = a.preset.clone();
    let rp = RunPlan::study(sp, &out)?;
    execute(&rp, &a.exec, a.threads, cancel).map(|_| ())
}

/// `cpg-walk task`.
pub fn task(a: TaskArgs, cancel: &AtomicBool) -> Result<()> {
    let rp = RunPlan::load(&a.dir)?;
    let mut p = Progress::default();
    rp.run_task(&a.stage, a.index, a.threads.unwrap_or(0), cancel, |e| {
        task_event(&mut p, e)
    })
    .map(|_| ())
}

/// `cpg-walk status`.
pub fn status(a: StatusArgs) -> Result<()> {
    let dir = a
        .dir
        .canonicalize()
        .map_err(|e| Error::input_in(&a.dir, e.to_string()))?;
    let rows = study::executor::status(&dir)?;
    let count = |s: State| rows.iter().filter(|r| r.state == s).count();
    // Fitness compares within a stage only (a study's stages optimize different things).
    let mut best: std::collections::BTreeMap<&str, (f64, &str)> = Default::default();
    for r in &rows {
        if let Some(f) = r.best_fitness {
            let e = best.entry(r.stage.as_str()).or_insert((f, r.task.as_str()));
            if f < e.0 {
                *e = (f, r.task.as_str());
            }
        }
    }
    if a.json {
        let by_stage: serde_json::Map<String, Value> = best
            .iter()
            .map(|(s, (f, t))| (s.to_string(), json!({ "best_fitness": f, "task": t })))
            .collect();
        println!(
            "{}",
            json!({
                "dir": dir.display().to_string(),
                "tasks": rows,
                "done": count(State::Done),
                "running": count(State::Running),
                "pending": count(State::Pending),
                "failed": count(State::Failed),
                "best_by_stage": by_stage,
            })
        );
        return Ok(());
    }
    println!(
        "{}: {} tasks: {} done, {} running, {} pending, {} failed",
        dir.display(),
        rows.len(),
        count(State::Done),
        count(State::Running),
        count(State::Pending),
        count(State::Failed)
    );
    println!(
        "{:<11} {:>5}  {:<8} {:>5} {:>12}  {:<36} detail",
        "stage", "index", "state", "gens", "best", "task"
    );
    for r in &rows {
        println!(
            "{:<11} {:>5}  {:<8} {:>5} {:>12}  {:<36} {}",
            r.stage,
            r.index,
            r.state.to_string(),
            r.generations
                .map(|g| g.to_string())
                .unwrap_or_else(|| "-".into()),
            r.best_fitness
                .map(|f| format!("{f:.6}"))
                .unwrap_or_else(|| "-".into()),
            r.task,
            r.detail
        );
    }
    for (s, (f, t)) in &best {
        println!("best so far, {s}: {f:.6} ({t})");
    }
    Ok(())
}

/// `cpg-walk report` of a sweep folder.
pub fn sweep_report(a: ReportArgs) -> Result<()> {
    let dir = a
        .dir
        .canonicalize()
        .map_err(|e| Error::input_in(&a.dir, e.to_string()))?;
    let (rows, points, files) = study::executor::sweep_report(&dir, a.out.as_deref())?;
    if a.json {
        println!(
            "{}",
            json!({
                "files": files,
                "tasks": rows,
                "grid_points": points,
                "reference": study::reference::choose_reference(&rows, study::reference::target()),
            })
        );
    } else {
        for f in &files {
            eprintln!("wrote {}", f.display());
        }
        print!("{}", std::fs::read_to_string(&files[0]).unwrap_or_default());
    }
    Ok(())
}
