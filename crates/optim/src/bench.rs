//! Speed and convergence figures for `cpg-walk bench` (and the tests): the cost of a
//! CMA generation without the objective, and runs to a target on test functions.

use crate::cma::{Cma, CmaSettings};
use crate::error::Result;
use crate::params::ParInfo;
use crate::stop::{StopReason, StopSettings};
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Cost of ask + tell (sampling, update, amortized lazy eigendecomposition).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct UpdateBench {
    /// Free parameters.
    pub n: usize,
    /// Population size.
    pub lambda: usize,
    /// Generations timed.
    pub generations: usize,
    /// Mean wall time of one generation's ask + tell, µs (objective excluded).
    pub us_per_generation: f64,
    /// Eigendecompositions during the timed generations.
    pub eigendecompositions: u64,
    /// Wall time of one eigendecomposition of the final C, µs.
    pub us_per_eigendecomposition: f64,
}

/// Times `generations` generations of an n-D run with population `lambda` under
/// [`noise_fitness`] (stop criteria off, one thread), after 20 warm-up generations, with
/// Hansen's lazy eigendecomposition gap.
pub fn update_cost(n: usize, lambda: usize, generations: usize) -> Result<UpdateBench> {
    update_cost_with(n, lambda, generations, 1.0)
}

/// [`update_cost`] with the eigendecomposition gap multiplied by `eigen_lazy_factor`
/// (see [`CmaSettings::eigen_lazy_factor`]).
pub fn update_cost_with(
    n: usize,
    lambda: usize,
    generations: usize,
    eigen_lazy_factor: f64,
) -> Result<UpdateBench> {
    let infos: Vec<ParInfo> = (0..n)
        .map(|i| ParInfo {
            name: format!("p{i}"),
            mean: 1.0,
            std: 0.1 + 0.01 * (i % 7) as f64,
            min: -10.0,
            max: 10.0,
        })
        .collect();
    let mut cma = Cma::new(
        &infos,
        CmaSettings {
            lambda: Some(lambda),
            seed: 1,
            stop: benchmark_stop_settings(),
            eigen_lazy_factor,
            ..CmaSettings::default()
        },
    )?;
    let mut fitness = vec![0.0; lambda];
    for _ in 0..20 {
        noise_generation(&mut cma, &mut fitness)?;
    }
    let eig0 = cma.eigen_count();
    let t = Instant::now();
    for _ in 0..generations {
        noise_generation(&mut cma, &mut fitness)?;
    }
    let us_per_generation = t.elapsed().as_secs_f64() * 1e6 / generations.max(1) as f64;
    let reps = 5;
    let t = Instant::now();
    let mut sink = 0.0;
    for _ in 0..reps {
        sink += cma.eigen_once();
    }
    let us_per_eigendecomposition = t.elapsed().as_secs_f64() * 1e6 / reps as f64;
    std::hint::black_box(sink);
    Ok(UpdateBench {
        n,
        lambda,
        generations,
        us_per_generation,
        eigendecompositions: cma.eigen_count() - eig0,
        us_per_eigendecomposition,
    })
}

/// Stop settings for timing runs: the generation limit and the flat-fitness, tol_x and
/// condition stops off, so a benchmark runs as many generations as it asks for; the rest
/// as [`StopSettings::default`].
pub fn benchmark_stop_settings() -> StopSettings {
    StopSettings {
        max_generations: None,
        flat_fitness_epsilon: None,
        tol_x: None,
        max_condition: None,
        ..StopSettings::default()
    }
}

/// One generation (ask + tell) of `cma` under [`noise_fitness`]: candidate i of generation
/// g scores `noise_fitness(g, i)`; `fitness` is the buffer, one slot per candidate (λ).
pub fn noise_generation(cma: &mut Cma, fitness: &mut [f64]) -> Result<()> {
    let g = cma.generation();
    cma.ask();
    for (i, f) in fitness.iter_mut().enumerate() {
        *f = noise_fitness(g, i);
    }
    cma.tell(fitness)
}

/// A fixed pseudo-random fitness in [0, 1) for candidate `i` of generation `g`: the
/// selection is random, so σ and C neither converge nor underflow however long a
/// benchmark runs (a converging sphere reaches denormal σ after ~10⁵ generations).
pub fn noise_fitness(g: u64, i: usize) -> f64 {
    let mut x =
        g.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (i as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
    x ^= x >> 31;
    x = x.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x ^= x >> 29;
    (x >> 11) as f64 / (1u64 << 53) as f64
}

/// One run of a test function to a target fitness.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TargetRun {
    /// Evaluations until the best fitness was ≤ target (or until the run stopped).
    pub evaluations: u64,
    /// Whether the target was reached.
    pub hit: bool,
    /// Why the run stopped.
    pub stop: Vec<StopReason>,
}

/// Runs default CMA-ES (λ = 4 + ⌊3 ln n⌋) on `f` from x0 (all coordinates) with σ0
/// (unbounded), sequentially on the calling thread, until f ≤ `target` or
/// `max_evaluations`. The set-up of `docs/peers-and-crates.md` §3.4.
pub fn run_to_target(
    f: fn(&[f64]) -> f64,
    n: usize,
    x0: f64,
    sigma0: f64,
    seed: u64,
    target: f64,
    max_evaluations: u64,
) -> Result<TargetRun> {
    let infos: Vec<ParInfo> = (0..n)
        .map(|i| ParInfo {
            name: format!("x{i}"),
            mean: x0,
            std: sigma0,
            min: -crate::params::DEFAULT_BOUND,
            max: crate::params::DEFAULT_BOUND,
        })
        .collect();
    let stop = StopSettings {
        target_fitness: Some(target),
        max_evaluations: Some(max_evaluations),
        ..StopSettings::default()
    };
    let mut cma = Cma::new(
        &infos,
        CmaSettings {
            seed,
            stop,
            ..CmaSettings::default()
        },
    )?;
    let mut fitness = Vec::new();
    while !cma.is_stopped() {
        fitness.clear();
        fitness.extend(cma.ask().iter().map(|c| f(&c.evaluated)));
        cma.tell(&fitness)?;
    }
    let hit = cma.stop_reasons().contains(&StopReason::TargetFitness);
    Ok(TargetRun {
        evaluations: cma.evaluations(),
        hit,
        stop: cma.stop_reasons().to_vec(),
    })
}

/// Throughput of whole runs on the n-D ellipsoid (x0 = 1, σ0 = 1, target 1e-8).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Throughput {
    /// Runs (seeds 1..=runs).
    pub runs: usize,
    /// Runs that reached the target.
    pub hits: usize,
    /// Median evaluations per run (misses count as +∞ in the ranking).
    pub median_evaluations: u64,
    /// Total evaluations of all runs.
    pub evaluations: u64,
    /// Wall time of all runs, s.
    pub seconds: f64,
    /// Evaluations per second, objective and CMA together, one thread.
    pub evaluations_per_second: f64,
    /// Wall time per run, ms (Rust `cmaes` 0.2.2: 4.4 ms, pycma: 205 ms at n = 10).
    pub ms_per_run: f64,
}

/// Runs the ellipsoid benchmark (`runs` seeds) and times it.
pub fn ellipsoid_throughput(n: usize, runs: usize) -> Result<Throughput> {
    let t = Instant::now();
    let mut results = Vec::with_capacity(runs);
    for seed in 1..=runs as u64 {
        results.push(run_to_target(
            crate::testfns::ellipsoid,
            n,
            1.0,
            1.0,
            seed,
            1e-8,
            1_000_000,
        )?);
    }
    let seconds = t.elapsed().as_secs_f64();
    let evaluations: u64 = results.iter().map(|r| r.evaluations).sum();
    Ok(Throughput {
        runs,
        hits: results.iter().filter(|r| r.hit).count(),
        median_evaluations: median_evaluations(&results),
        evaluations,
        seconds,
        evaluations_per_second: evaluations as f64 / seconds,
        ms_per_run: seconds * 1e3 / runs.max(1) as f64,
    })
}

/// Median evaluations of runs, a miss ranking above every hit (u64::MAX if most missed).
pub fn median_evaluations(runs: &[TargetRun]) -> u64 {
    let mut e: Vec<u64> = runs
        .iter()
        .map(|r| if r.hit { r.evaluations } else { u64::MAX })
        .collect();
    e.sort_unstable();
    e.get(e.len() / 2).copied().unwrap_or(u64::MAX)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn update_cost_counts_lazy_eigendecompositions() {
        // n = 105, λ = 10: Hansen's gap is 1/(10 n (c₁+c_μ)) ≈ 1.99 → every 2nd generation.
        let b = update_cost(105, 10, 40).unwrap();
        assert_eq!(b.eigendecompositions, 20);
        assert!(b.us_per_generation > 0.0 && b.us_per_eigendecomposition > 0.0);
        let lazier = update_cost_with(105, 10, 40, 4.0).unwrap();
        assert_eq!(lazier.eigendecompositions, 5);
    }

    #[test]
    fn throughput_reports_consistent_totals() {
        let t = ellipsoid_throughput(5, 3).unwrap();
        assert_eq!((t.runs, t.hits), (3, 3));
        assert!(t.evaluations >= 3 * t.median_evaluations / 2 && t.evaluations_per_second > 0.0);
    }
}
