//! The simulation and optimizer benchmarks of `cpg-walk bench`, as data.
//!
//! - `plant/constant_excitation`: plant's own benchmark ([`plant::bench::simulate_constant_excitation`]),
//!   with the cost of each step stage along its trajectory ([`plant::bench::stage_costs`]).
//! - `objective/<scenario>`: the full control loop (controller + plant + measures) of a
//!   scenario at the point given (the bundled scenario: its committed walking gait).
//! - `optim/update`: ask + tell cost of a CMA generation ([`optim::bench::update_cost`]) at
//!   the scenario's size and at the study's largest (TLU, n = 105), λ = 10.
//! - `optim/ellipsoid10`: evaluations per second of a whole 10-D ellipsoid run.
//! - `plant/osim_constant_excitation` and `objective/<OpenSim scenario>` ([`opensim`], issue
//!   30): the same two for a `ModelOpenSim4` scenario (`.osim` model, SemiExplicitEuler2).
//! - `optim/throughput` ([`optimization_throughput`], issue 15): evaluations per second of
//!   the scenario's own optimization (its `init`, seed and λ), the same generations on 1 and
//!   on 2 threads, with the parallel efficiency and where it goes: the serial CMA-ES
//!   update, and load imbalance (a generation waits for its longest evaluation: an early
//!   fall is short, a walker long).

use crate::error::{Error, Refusal, Result};
use crate::objective::SimulationObjective;
use crate::scenario::Scenario;
use std::path::Path;
use std::time::Instant;

/// The full-objective benchmark's figures.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ObjectiveBench {
    /// Wall time per `Settings::substep` of simulated time (1 ms: per simulated ms with the
    /// error-controlled integrator, whose steps vary) [µs].
    pub us_per_step: f64,
    /// As `us_per_step`, on-CPU time of the thread (not counting waits for a shared CPU) [µs].
    pub cpu_us_per_step: f64,
    /// Wall time per control step [µs].
    pub us_per_control_step: f64,
    /// Simulated / wall time [-].
    pub realtime_factor: f64,
    /// Simulated time [s] (less than asked for when the gait fell).
    pub simulated_s: f64,
    pub fell: bool,
    pub fitness: f64,
}

/// Every figure of one benchmark run.
#[derive(Clone, Debug)]
pub struct BenchReport {
    /// The scenario's file stem.
    pub name: String,
    pub plant: plant::bench::BenchResult,
    /// The plant benchmark's on-CPU time per `Settings::substep` of simulated time [µs].
    pub plant_cpu_us_per_step: f64,
    /// The scenario's integrator: `fixed_step` or `error_control`.
    pub integrator: &'static str,
    /// Cost per call of each plant stage [µs] along the plant benchmark's trajectory.
    pub stages: plant::bench::StageCosts,
    /// The SIMD instruction set of the muscle batch (`lanes::best_arch`).
    pub simd: String,
    /// Physics substeps per control step [-].
    pub substeps: f64,
    pub objective: ObjectiveBench,
    /// At the scenario's number of free parameters, then at n = 105.
    pub cma_update: [optim::bench::UpdateBench; 2],
    pub ellipsoid: optim::bench::Throughput,
}

/// `scenario`'s objective cut to `seconds` of simulated time, once the benchmark's
/// settings are checked (both benchmark sets start here).
fn objective_for(scenario: &Path, seconds: f64, repeats: usize) -> Result<SimulationObjective> {
    if !seconds.is_finite() || seconds <= 0.0 {
        return Err(Refusal::BenchDuration { seconds }.into());
    }
    if repeats == 0 {
        return Err(Refusal::BenchRepeats.into());
    }
    let mut scn = Scenario::load(scenario)?;
    scn.simulation_mut()?.max_duration = seconds;
    SimulationObjective::new(scn)
}

/// Runs the benchmarks for `seconds` of simulated time on `scenario`, at the point of
/// `par` (the parameter means without one). The plant and control-loop benchmarks run
/// `repeats` times and keep their fastest run (wall and on-CPU time each their own minimum):
/// the first run of a process is slower (measured: up to 50 % on this machine, while the CPU
/// and caches warm up), and a shared machine only ever adds time.
pub fn run(
    scenario: &Path,
    par: Option<&Path>,
    seconds: f64,
    repeats: usize,
) -> Result<BenchReport> {
    let obj = objective_for(scenario, seconds, repeats)?;
    let model = &obj.model;

    // Plant alone, constant excitation, from the scenario's initial state.
    let (p, _, plant_cpu) = fastest(repeats, || {
        Ok(plant::bench::simulate_constant_excitation(
            model,
            &obj.base_state,
            seconds,
            0.05,
            obj.dt,
        ))
    })?;
    let plant_cpu_us_per_step = if p.steps > 0 {
        plant_cpu * 1e6 / p.steps as f64
    } else {
        f64::NAN
    };
    let stages = plant::bench::stage_costs(model, &obj.base_state, 0.05, 500);
    let simd = format!("{:?}", lanes::best_arch());
    let simd = match simd.split('(').next().unwrap_or("") {
        "V4" => "avx512",
        "V3" => "avx2",
        _ => "scalar",
    }
    .to_string();

    // The full objective: controller + plant + measures (a falling gait would time only the
    // steps before the fall, hence a walking gait's parameters).
    let point = match par {
        Some(f) => obj.point_from_par(f)?.0,
        None => obj.means(),
    };
    let (ev, wall, cpu) = fastest(repeats, || obj.evaluate(&point))?;
    let ctrl_steps = (ev.summary.duration_s / obj.dt).round().max(1.0);
    let sub = (obj.dt / model.settings.substep).round().max(1.0);
    let objective = ObjectiveBench {
        us_per_step: wall * 1e6 / (ctrl_steps * sub),
        cpu_us_per_step: cpu * 1e6 / (ctrl_steps * sub),
        us_per_control_step: wall * 1e6 / ctrl_steps,
        realtime_factor: if wall > 0.0 {
            ev.summary.duration_s / wall
        } else {
            0.0
        },
        simulated_s: ev.summary.duration_s,
        fell: ev.summary.fell,
        fitness: ev.fitness,
    };
    let n_free = obj.space.iter().filter(|p| p.std > 0.0).count().max(1);
    let cma_update = [
        optim::bench::update_cost(n_free, 10, 200).map_err(Error::Optimizer)?,
        optim::bench::update_cost(105, 10, 200).map_err(Error::Optimizer)?,
    ];
    let ellipsoid = optim::bench::ellipsoid_throughput(10, 5).map_err(Error::Optimizer)?;
    Ok(BenchReport {
        name: scenario
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default(),
        plant: p,
        plant_cpu_us_per_step,
        integrator: match model.settings.integrator {
            plant::Integrator::FixedStep => "fixed_step",
            plant::Integrator::ErrorControl { .. } => "error_control",
            plant::Integrator::SemiExplicitEuler2 { .. } => "semi_explicit_euler2",
        },
        stages,
        simd,
        substeps: sub,
        objective,
        cma_update,
        ellipsoid,
    })
}

/// [`opensim`]'s figures: the plant alone under constant excitation, and the control loop.
#[derive(Clone, Debug, serde::Serialize)]
pub struct OpenSimBench {
    /// Wall time per simulated ms of the plant benchmark [µs].
    pub us_per_simulated_ms: f64,
    /// As `us_per_simulated_ms`, on-CPU time of the thread [µs].
    pub cpu_us_per_simulated_ms: f64,
    /// Simulated / wall time of the plant benchmark [-].
    pub realtime_factor: f64,
    /// Simulated time of the plant benchmark [s] (less than asked when non-finite).
    pub simulated_s: f64,
    pub non_finite: bool,
    /// Integration steps of the plant benchmark: accepted, rejected, dynamics evaluations.
    pub accepted_steps: u64,
    pub rejected_steps: u64,
    pub evaluations: u64,
    /// The control loop at the given point (controller + plant + measures).
    pub objective: ObjectiveBench,
}

/// The OpenSim mode's rows (issue 30): `scenario` (a `ModelOpenSim4` scenario) for
/// `seconds`, the plant from its initial state with every excitation 0.05 (as
/// `plant/constant_excitation`), then the control loop at `par` (the means without one);
/// each the fastest of `repeats` runs.
pub fn opensim(
    scenario: &Path,
    par: Option<&Path>,
    seconds: f64,
    repeats: usize,
) -> Result<OpenSimBench> {
    let obj = objective_for(scenario, seconds, repeats)?;
    let (p, wall, cpu) = fastest(repeats, || {
        Ok(plant::bench::simulate_constant_excitation(
            &obj.model,
            &obj.base_state,
            seconds,
            0.05,
            obj.dt,
        ))
    })?;
    let ms = (p.simulated_s * 1e3).max(f64::MIN_POSITIVE);
    let point = match par {
        Some(f) => obj.point_from_par(f)?.0,
        None => obj.means(),
    };
    let (ev, owall, ocpu) = fastest(repeats, || obj.evaluate(&point))?;
    let oms = (ev.summary.duration_s * 1e3).max(f64::MIN_POSITIVE);
    let ctrl_steps = (ev.summary.duration_s / obj.dt).round().max(1.0);
    Ok(OpenSimBench {
        us_per_simulated_ms: wall * 1e6 / ms,
        cpu_us_per_simulated_ms: cpu * 1e6 / ms,
        realtime_factor: if wall > 0.0 {
            p.simulated_s / wall
        } else {
            0.0
        },
        simulated_s: p.simulated_s,
        non_finite: p.non_finite,
        accepted_steps: p.accepted_steps,
        rejected_steps: p.rejected_steps,
        evaluations: p.evaluations,
        objective: ObjectiveBench {
            us_per_step: owall * 1e6 / oms,
            cpu_us_per_step: ocpu * 1e6 / oms,
            us_per_control_step: owall * 1e6 / ctrl_steps,
            realtime_factor: if owall > 0.0 {
                ev.summary.duration_s / owall
            } else {
                0.0
            },
            simulated_s: ev.summary.duration_s,
            fell: ev.summary.fell,
            fitness: ev.fitness,
        },
    })
}

/// Runs `f` `repeats` (≥ 1) times: the fastest run's result and wall time, and the shortest
/// on-CPU time of the thread [s] (its own minimum; NaN where the thread clock is unavailable).
fn fastest<T>(repeats: usize, mut f: impl FnMut() -> Result<T>) -> Result<(T, f64, f64)> {
    let (mut best, mut cpu) = (None::<(T, f64)>, f64::NAN);
    for _ in 0..repeats.max(1) {
        let (t0, c0) = (Instant::now(), cpu_time::ThreadTime::try_now().ok());
        let r = f()?;
        let wall = t0.elapsed().as_secs_f64();
        if let Some(c) = c0.and_then(|c| c.try_elapsed().ok()) {
            cpu = cpu.min(c.as_secs_f64());
        }
        if best.as_ref().is_none_or(|b| wall < b.1) {
            best = Some((r, wall));
        }
    }
    let (r, wall) = best.expect("at least one run");
    Ok((r, wall, cpu))
}

/// One thread count of [`optimization_throughput`].
#[derive(Clone, Debug, serde::Serialize)]
pub struct ThroughputRun {
    pub threads: usize,
    pub generations: u64,
    pub evaluations: u64,
    /// Wall time of the whole run [s].
    pub wall_s: f64,
    pub evaluations_per_s: f64,
    /// Sum of the evaluations' own wall times [s] (the work).
    pub evaluation_sum_s: f64,
    /// Wall time spent evaluating populations [s].
    pub evaluating_s: f64,
    /// Σ over generations of the shortest possible evaluating time on `threads`,
    /// max(Σ evaluations / threads, longest evaluation) [s].
    pub ideal_evaluating_s: f64,
    /// Wall time outside the evaluations: sampling and the CMA-ES update [s].
    pub serial_s: f64,
    /// Simulated seconds over all evaluations [s].
    pub simulated_s: f64,
    /// The best fitness at the end (the same bits for every thread count).
    pub best_fitness: f64,
}

/// [`optimization_throughput`]'s result: one run per thread count, the first the baseline.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Throughput {
    pub runs: Vec<ThroughputRun>,
}

impl Throughput {
    /// Parallel efficiency of run `i` against the first: (evaluations/s ratio) / (thread
    /// ratio) [-].
    pub fn efficiency(&self, i: usize) -> f64 {
        let (a, b) = (&self.runs[0], &self.runs[i]);
        (b.evaluations_per_s / a.evaluations_per_s) / (b.threads as f64 / a.threads as f64)
    }
}

/// Runs `generations` generations of the scenario's own optimization (its `init` blocks or
/// the `.par` `init`, seed and λ, as `cpg-walk optimize [--init PAR]` starts it, without
/// writing files) once per entry of
/// `threads`, timing each evaluation. Every run gives the same bits (checked: an error if
/// the best fitness differs).
pub fn optimization_throughput(
    scenario: &Path,
    init: Option<&Path>,
    generations: u64,
    threads: &[usize],
) -> Result<Throughput> {
    if generations == 0 || threads.is_empty() || threads.contains(&0) {
        return Err(Error::input(
            "throughput: at least one generation and thread counts ≥ 1",
        ));
    }
    let (scn, obj) = crate::open::load(scenario, &[])?;
    let (infos, _) = crate::run::initial_space(&scn, obj.as_ref(), init)?;
    let settings = crate::run::cma_settings(&scn, scn.optimizer.seed);
    let mut runs = Vec::new();
    for &n in threads {
        crate::run::validate_threads(n)?;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map_err(|e| Error::runtime(format!("thread pool: {e}")))?;
        let mut cma = optim::Cma::new(&infos, settings.clone()).map_err(Error::Optimizer)?;
        let (mut evaluating, mut ideal, mut sum, mut sim_s) = (0.0, 0.0, 0.0, 0.0);
        let mut evaluations = 0u64;
        let start = Instant::now();
        for _ in 0..generations {
            let pop = cma.ask();
            let t0 = Instant::now();
            let results: Vec<(f64, f64, f64)> = pool.install(|| {
                use rayon::prelude::*;
                pop.par_iter()
                    .map(|c| {
                        let t = Instant::now();
                        let (f, s) = match obj.fitness_and_gait(&c.evaluated) {
                            Ok((f, g)) => (f, g.map_or(0.0, |g| g.duration_s)),
                            Err(_) => (f64::NAN, 0.0),
                        };
                        (f, s, t.elapsed().as_secs_f64())
                    })
                    .collect()
            });
            evaluating += t0.elapsed().as_secs_f64();
            let (gen_sum, longest) = results
                .iter()
                .fold((0.0, 0.0f64), |(a, m), r| (a + r.2, m.max(r.2)));
            sum += gen_sum;
            ideal += (gen_sum / n as f64).max(longest);
            sim_s += results.iter().map(|r| r.1).sum::<f64>();
            evaluations += results.len() as u64;
            let fit: Vec<f64> = results.iter().map(|r| r.0).collect();
            cma.tell(&fit).map_err(Error::Optimizer)?;
        }
        let wall = start.elapsed().as_secs_f64();
        let best = cma.best().map_or(f64::NAN, |b| b.fitness);
        if let Some(first) = runs.first().map(|r: &ThroughputRun| r.best_fitness) {
            if first.to_bits() != best.to_bits() {
                return Err(Error::runtime(format!(
                    "throughput: {n} threads ended at best {best}, {} threads at {first}",
                    threads[0]
                )));
            }
        }
        runs.push(ThroughputRun {
            threads: n,
            generations,
            evaluations,
            wall_s: wall,
            evaluations_per_s: evaluations as f64 / wall,
            evaluation_sum_s: sum,
            evaluating_s: evaluating,
            ideal_evaluating_s: ideal,
            serial_s: wall - evaluating,
            simulated_s: sim_s,
            best_fitness: best,
        });
    }
    Ok(Throughput { runs })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn throughput_runs_the_same_generations_on_every_thread_count() {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/tiny-gh2010.scone");
        let t = optimization_throughput(&p, None, 2, &[1, 2]).unwrap();
        assert_eq!(t.runs.len(), 2);
        for r in &t.runs {
            assert!(r.evaluations >= 8 && r.evaluations % 2 == 0, "{r:?}");
            assert_eq!(r.evaluations, t.runs[0].evaluations);
            assert!(r.simulated_s > 0.0 && r.evaluation_sum_s > 0.0);
            // The ideal never exceeds the time actually spent evaluating.
            assert!(r.ideal_evaluating_s <= r.evaluating_s + 1e-9, "{r:?}");
        }
        assert_eq!(
            t.runs[0].best_fitness.to_bits(),
            t.runs[1].best_fitness.to_bits()
        );
        assert_eq!(t.efficiency(0), 1.0);
        assert!(optimization_throughput(&p, None, 0, &[1]).is_err());
        assert!(optimization_throughput(&p, None, 1, &[0]).is_err());
    }
}
