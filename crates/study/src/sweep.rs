//! Sweeps: a grid of independent optimizations over seeds and scenario overrides
//! (`cpg-walk sweep SCENARIO --seeds A..B [key.path=v1,v2,…]`), one results folder each.
//!
//! Tasks and seeds. With G grid points (the product of the value counts, the last
//! override varying fastest) and seeds A..B (inclusive), task i is grid point i mod G with
//! seed A + ⌊i / G⌋. So a task's seed is a function of the sweep's first seed and the task
//! index only (never of the clock, the host or the order tasks start in: SCONE users who
//! loop `sconecmd` hit clock-seed collisions, opensim-org/SCONE#24); every replicate has
//! its own seed, and the grid points of one replicate share it (common random numbers: a
//! difference between grid points is not a difference of seeds). A task runs exactly
//! `cpg-walk optimize SCENARIO <its overrides> --seed <its seed>`; ChaCha20's
//! `seed_from_u64` expands neighbouring seeds into unrelated streams. Without `--seeds`,
//! the only replicate uses the scenario's `random_seed`.
//!
//! A sweep folder holds `sweep.json` (the request: a rerun must ask for the same sweep),
//! `plan.json` (see [`crate::executor`]) and `tasks/NNNN-s<seed>[-<key>=<value>…]/`, each an
//! ordinary results folder with the task's `done.json`.

pub use crate::reference::ReportRow;
use serde::{Deserialize, Serialize};
use sim::results::ResultsDir;
use sim::{Error, OptimizationRun, Override, Refusal, Result, RunEvent, RunSettings, SeedsProblem};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

/// Most tasks one sweep may have.
pub const MAX_TASKS: usize = 100_000;
/// The sweep's request in its folder.
pub const SWEEP_JSON: &str = "sweep.json";

/// One override dimension: `key.path=v1,v2,…`.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Dimension {
    /// Keys from the scenario's top level, dot-separated, e.g. `CmaOptimizer.lambda`.
    pub key: String,
    pub values: Vec<String>,
}

impl Dimension {
    /// Parses `key.path=v1,v2,…` (each value checked as an override).
    pub fn parse(s: &str) -> Result<Dimension> {
        let (k, v) = s
            .split_once('=')
            .ok_or_else(|| Error::input(format!("`{s}`: expected key.path=value[,value…]")))?;
        let values: Vec<String> = v.split(',').map(|x| x.trim().to_string()).collect();
        for x in &values {
            Override::parse(&format!("{k}={x}"))
                .map_err(|e| Error::input(format!("`{s}`: {}", e.msg)))?;
        }
        Ok(Dimension {
            key: k.trim().to_string(),
            values,
        })
    }
}

/// `A..B` (inclusive) or `S`.
pub fn parse_seeds(s: &str) -> Result<Vec<u64>> {
    let refuse = |why| {
        Error::from(Refusal::Seeds {
            text: s.to_string(),
            why,
        })
    };
    let bad = || refuse(SeedsProblem::Syntax);
    let (a, b) = match s.split_once("..") {
        Some((a, b)) => (
            a.trim().parse::<u64>().map_err(|_| bad())?,
            b.trim()
                .trim_start_matches('=')
                .parse::<u64>()
                .map_err(|_| bad())?,
        ),
        None => {
            let x = s.trim().parse::<u64>().map_err(|_| bad())?;
            (x, x)
        }
    };
    if b < a {
        return Err(refuse(SeedsProblem::Reversed { first: a, last: b }));
    }
    if b - a >= MAX_TASKS as u64 {
        return Err(refuse(SeedsProblem::TooMany { max: MAX_TASKS }));
    }
    Ok((a..=b).collect())
}

/// The seed and grid point of task `i` (the rule in the module docs).
pub fn task_seed_and_point(seeds: &[u64], grid_points: usize, i: usize) -> (u64, usize) {
    (seeds[i / grid_points], i % grid_points)
}

/// The value index per dimension of grid point `g` (last dimension fastest).
pub fn grid_point(dims: &[Dimension], mut g: usize) -> Vec<usize> {
    let mut idx = vec![0; dims.len()];
    for (k, d) in dims.iter().enumerate().rev() {
        idx[k] = g % d.values.len();
        g /= d.values.len();
    }
    idx
}

/// One task of a sweep.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepTask {
    pub index: usize,
    /// Folder name under `tasks/`.
    pub name: String,
    pub seed: u64,
    /// `key.path=value` of this grid point.
    pub overrides: Vec<String>,
    pub max_generations: Option<u64>,
}

/// The request, as stored in `sweep.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepSpec {
    /// The scenario (absolute).
    pub scenario: PathBuf,
    pub seeds: Vec<u64>,
    pub dimensions: Vec<Dimension>,
    pub max_generations: Option<u64>,
}

fn sanitize(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "._=+".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// Plans a sweep in `out`: checks each grid point's scenario (by loading it with its
/// overrides: a bad name or value fails here, before anything runs), writes `sweep.json`,
/// and returns the tasks. A folder that holds another sweep is refused.
pub fn plan(spec: &SweepSpec, out: &Path) -> Result<Vec<SweepTask>> {
    let grid = spec
        .dimensions
        .iter()
        .try_fold(1usize, |n, d| n.checked_mul(d.values.len()))
        .filter(|&n| n > 0 && n <= MAX_TASKS)
        .ok_or_else(|| Error::input(format!("sweep: more than {MAX_TASKS} grid points")))?;
    let seeds = if spec.seeds.is_empty() {
        vec![sim::Scenario::load(&spec.scenario)?.optimizer.seed]
    } else {
        spec.seeds.clone()
    };
    let n = grid
        .checked_mul(seeds.len())
        .filter(|&n| n <= MAX_TASKS)
        .ok_or_else(|| {
            Error::input(format!("sweep: more than {MAX_TASKS} tasks (seeds × grid)"))
        })?;
    let stored = SweepSpec {
        seeds: seeds.clone(),
        ..spec.clone()
    };
    let spec_path = out.join(SWEEP_JSON);
    if let Ok(b) = std::fs::read(&spec_path) {
        let prev: SweepSpec = serde_json::from_slice(&b)
            .map_err(|e| Error::input_in(&spec_path, format!("not a sweep ({e})")))?;
        if prev != stored {
            return Err(Refusal::HoldsOther {
                path: spec_path,
                what: format!(
                    "another sweep ({} seeds, {} override dimensions)",
                    prev.seeds.len(),
                    prev.dimensions.len()
                ),
            }
            .into());
        }
    }
    let mut points = Vec::with_capacity(grid);
    for g in 0..grid {
        let idx = grid_point(&spec.dimensions, g);
        let ov: Vec<(String, String)> = spec
            .dimensions
            .iter()
            .zip(&idx)
            .map(|(d, &k)| (d.key.clone(), d.values[k].clone()))
            .collect();
        let words: Vec<String> = ov.iter().map(|(k, v)| format!("{k}={v}")).collect();
        sim::load(&spec.scenario, &parse_overrides(&words)?)?;
        let suffix: String = ov
            .iter()
            .map(|(k, v)| {
                format!(
                    "-{}={}",
                    sanitize(k.rsplit('.').next().unwrap_or(k)),
                    sanitize(v)
                )
            })
            .collect::<String>()
            .chars()
            .take(80)
            .collect();
        points.push((words, suffix));
    }
    let tasks = (0..n)
        .map(|i| {
            let (seed, g) = task_seed_and_point(&seeds, grid, i);
            let (words, suffix) = &points[g];
            SweepTask {
                index: i,
                name: format!("{i:04}-s{seed}{suffix}"),
                seed,
                overrides: words.clone(),
                max_generations: spec.max_generations,
            }
        })
        .collect();
    let b = serde_json::to_vec_pretty(&stored).expect("plain data");
    sim::results::write_atomic(&spec_path, &b)?;
    Ok(tasks)
}

fn parse_overrides(words: &[String]) -> Result<Vec<Override>> {
    words
        .iter()
        .map(|w| Override::parse(w).map_err(Error::from))
        .collect()
}

/// What a finished sweep task records in its `done.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TaskSummary {
    pub name: String,
    pub seed: u64,
    pub overrides: Vec<String>,
    pub generations: u64,
    pub evaluations: u64,
    pub best_fitness: Option<f64>,
    /// File name of the best `.par` in the task folder.
    pub best_par: Option<String>,
    pub stop: String,
}

/// Runs one sweep task in its results folder `dir` (resuming from its checkpoint when
/// there is one); `cancel` finishes the generation, checkpoints and returns
/// [`Error::Interrupted`].
pub fn run_task(
    spec: &SweepSpec,
    t: &SweepTask,
    dir: &Path,
    threads: usize,
    cancel: &AtomicBool,
    on_event: impl FnMut(RunEvent),
) -> Result<TaskSummary> {
    let settings = RunSettings {
        threads,
        seed: Some(t.seed),
        max_generations: t.max_generations,
        init: None,
        start_over: false,
    };
    let mut run = if ResultsDir::new(dir).has_run() {
        OptimizationRun::resume(dir, &settings)?
    } else {
        OptimizationRun::create(
            &spec.scenario,
            &parse_overrides(&t.overrides)?,
            dir,
            &settings,
        )?
    };
    let outcome = run.run(cancel, on_event)?.into_result()?;
    let best_par = ResultsDir::new(dir)
        .best_par()
        .ok()
        .and_then(|p| p.file_name().map(|n| n.to_string_lossy().to_string()));
    Ok(TaskSummary {
        name: t.name.clone(),
        seed: t.seed,
        overrides: t.overrides.clone(),
        generations: outcome.generations,
        evaluations: outcome.evaluations,
        best_fitness: outcome.best.map(|b| b.fitness),
        best_par,
        stop: outcome.stop.to_string(),
    })
}

/// Per grid point, over the seeds that finished.
#[derive(Clone, Debug, Serialize)]
pub struct PointRow {
    pub overrides: Vec<String>,
    pub done: usize,
    pub tasks: usize,
    /// How many finished seeds walk the whole duration without falling.
    pub walking: usize,
    pub best_fitness_min: Option<f64>,
    pub best_fitness_mean: Option<f64>,
    /// Sample standard deviation (n − 1), with 2 or more finished seeds.
    pub best_fitness_sd: Option<f64>,
}

/// The sweep report: every task (finished ones re-simulated from their best `.par`) and
/// per grid point the best fitness over the finished seeds, written to `out/sweep.md` and
/// `out/sweep.csv`. `states[i]` is task i's (state, generations, best fitness so far).
pub fn report(
    dir: &Path,
    tasks: &[SweepTask],
    states: &[(String, Option<u64>, Option<f64>)],
    out: &Path,
) -> Result<(Vec<ReportRow>, Vec<PointRow>, Vec<PathBuf>)> {
    let mut rows = Vec::new();
    for (t, (state, gens, best)) in tasks.iter().zip(states) {
        let res = ResultsDir::new(dir.join("tasks").join(&t.name));
        // A mimic scenario has no gait to re-simulate: no replay then.
        let replay = (state == "done")
            .then(|| res.best_par().ok())
            .flatten()
            .and_then(|par| crate::robustness::replay_of(&res.config(), &[], &par, None).ok())
            .map(|r| r.summary);
        rows.push(ReportRow {
            task: t.name.clone(),
            seed: t.seed,
            overrides: t.overrides.clone(),
            state: state.clone(),
            generations: *gens,
            best_fitness: *best,
            replay,
        });
    }
    let mut points: Vec<PointRow> = Vec::new();
    for r in &rows {
        let p = match points.iter().position(|p| p.overrides == r.overrides) {
            Some(i) => &mut points[i],
            None => {
                points.push(PointRow {
                    overrides: r.overrides.clone(),
                    done: 0,
                    tasks: 0,
                    walking: 0,
                    best_fitness_min: None,
                    best_fitness_mean: None,
                    best_fitness_sd: None,
                });
                points.last_mut().expect("pushed")
            }
        };
        p.tasks += 1;
        if r.state == "done" {
            p.done += 1;
            p.walking += usize::from(r.replay.as_ref().is_some_and(|s| !s.fell));
        }
    }
    for p in points.iter_mut() {
        let f: Vec<f64> = rows
            .iter()
            .filter(|r| r.overrides == p.overrides && r.state == "done")
            .filter_map(|r| r.best_fitness)
            .collect();
        if !f.is_empty() {
            let n = f.len() as f64;
            let mean = f.iter().sum::<f64>() / n;
            p.best_fitness_min = f.iter().copied().reduce(f64::min);
            p.best_fitness_mean = Some(mean);
            p.best_fitness_sd = (f.len() >= 2)
                .then(|| (f.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt());
        }
    }
    let files = write_report_files(dir, &rows, &points, out)?;
    Ok((rows, points, files))
}

fn write_report_files(
    dir: &Path,
    rows: &[ReportRow],
    points: &[PointRow],
    out: &Path,
) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out).map_err(Error::io(out))?;
    let ov = |o: &[String]| {
        if o.is_empty() {
            "(none)".to_string()
        } else {
            o.join(" ")
        }
    };
    let num =
        |x: Option<f64>, d: usize| x.map(|x| format!("{x:.d$}")).unwrap_or_else(|| "–".into());
    let mut md = format!(
        "# Sweep {}\n\n{} tasks, {} finished. Fitness: lower is better; the gait is the best `.par` re-simulated.\n\n\
         ## Grid points (over the finished seeds)\n\n\
         | overrides | finished | walking | best fitness: min | mean | sd |\n|---|---|---|---|---|---|\n",
        dir.display(),
        rows.len(),
        rows.iter().filter(|r| r.state == "done").count()
    );
    for p in points {
        md.push_str(&format!(
            "| {} | {}/{} | {} | {} | {} | {} |\n",
            ov(&p.overrides),
            p.done,
            p.tasks,
            p.walking,
            num(p.best_fitness_min, 4),
            num(p.best_fitness_mean, 4),
            num(p.best_fitness_sd, 4)
        ));
    }
    md.push_str(
        "\n## Tasks\n\n| task | seed | state | generations | best fitness | walks [s] | fell | v [m/s] | f [Hz] | L [m] |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut csv = String::from(
        "task,seed,overrides,state,generations,best_fitness,duration_s,fell,velocity_mps,step_frequency_hz,step_length_m,cost_of_transport\n",
    );
    for r in rows {
        let s = r.replay.as_ref();
        md.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.task,
            r.seed,
            r.state,
            r.generations
                .map(|g| g.to_string())
                .unwrap_or_else(|| "–".into()),
            num(r.best_fitness, 4),
            num(s.map(|s| s.duration_s), 2),
            s.map(|s| if s.fell { "yes" } else { "no" }).unwrap_or("–"),
            num(s.map(|s| s.velocity_mps), 3),
            num(s.map(|s| s.step_frequency_hz), 3),
            num(s.map(|s| s.step_length_m), 3),
        ));
        let opt = |x: Option<f64>| x.map(|x| x.to_string()).unwrap_or_default();
        csv.push_str(&format!(
            "{},{},\"{}\",{},{},{},{},{},{},{},{},{}\n",
            r.task,
            r.seed,
            ov(&r.overrides).replace('"', "\"\""),
            r.state,
            r.generations.map(|g| g.to_string()).unwrap_or_default(),
            opt(r.best_fitness),
            opt(s.map(|s| s.duration_s)),
            s.map(|s| s.fell.to_string()).unwrap_or_default(),
            opt(s.map(|s| s.velocity_mps)),
            opt(s.map(|s| s.step_frequency_hz)),
            opt(s.map(|s| s.step_length_m)),
            opt(s.map(|s| s.cost_of_transport)),
        ));
    }
    md.push('\n');
    md.push_str(&crate::reference::markdown(
        rows,
        crate::reference::target(),
    ));
    let (pmd, pcsv) = (out.join("sweep.md"), out.join("sweep.csv"));
    sim::results::write_atomic(&pmd, md.as_bytes())?;
    sim::results::write_atomic(&pcsv, csv.as_bytes())?;
    Ok(vec![pmd, pcsv])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_rule_is_first_seed_plus_replicate() {
        let seeds = parse_seeds("5..7").unwrap();
        assert_eq!(seeds, [5, 6, 7]);
        // 2 grid points: tasks 0,1 seed 5; 2,3 seed 6; 4,5 seed 7.
        let got: Vec<(u64, usize)> = (0..6).map(|i| task_seed_and_point(&seeds, 2, i)).collect();
        assert_eq!(got, [(5, 0), (5, 1), (6, 0), (6, 1), (7, 0), (7, 1)]);
        assert_eq!(parse_seeds("3").unwrap(), [3]);
        assert_eq!(parse_seeds("1..=2").unwrap(), [1, 2]);
        for bad in ["2..1", "a..b", "", "1..", "-1..2", "0..100000000"] {
            let e = parse_seeds(bad).unwrap_err();
            assert!(
                e.is_input() && matches!(e, Error::Refused(Refusal::Seeds { .. })),
                "{bad}: {e}"
            );
            assert!(!e.to_string().contains("--"), "{e}");
        }
    }

    #[test]
    fn grid_points_vary_the_last_dimension_fastest() {
        let d = vec![
            Dimension::parse("a.x=1,2").unwrap(),
            Dimension::parse("b=p,q,r").unwrap(),
        ];
        let g: Vec<Vec<usize>> = (0..6).map(|i| grid_point(&d, i)).collect();
        assert_eq!(g, [[0, 0], [0, 1], [0, 2], [1, 0], [1, 1], [1, 2]]);
        for bad in ["novalue", "=1", "a..b=1", "a=1,,2", "a="] {
            assert!(
                matches!(Dimension::parse(bad), Err(Error::Input(_))),
                "{bad}"
            );
        }
    }
}
