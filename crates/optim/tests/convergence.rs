//! Convergence against the reference medians of `docs/peers-and-crates.md` §3.4
//! (pycma 4.5.0 and Rust `cmaes` 0.2.2, default λ, target 1e-8, 11 seeds).

use optim::bench::{median_evaluations, run_to_target};
use optim::testfns::{ellipsoid, rosenbrock, sphere};

fn check(name: &str, f: fn(&[f64]) -> f64, n: usize, x0: f64, sigma0: f64, reference: f64) {
    let runs: Vec<_> = (1..=11)
        .map(|seed| run_to_target(f, n, x0, sigma0, seed, 1e-8, 200_000).unwrap())
        .collect();
    let median = median_evaluations(&runs) as f64;
    let hits = runs.iter().filter(|r| r.hit).count();
    let evals: Vec<u64> = runs.iter().map(|r| r.evaluations).collect();
    println!("{name}: median {median} (reference {reference}), hits {hits}/11, {evals:?}");
    assert!(
        (median / reference - 1.0).abs() <= 0.15,
        "{name}: median {median} vs reference {reference} ({evals:?})"
    );
}

#[test]
fn sphere_10d_median_evaluations() {
    check("sphere 10-D", sphere, 10, 1.0, 1.0, 1370.0);
}

#[test]
fn ellipsoid_10d_median_evaluations() {
    check("ellipsoid 10-D", ellipsoid, 10, 1.0, 1.0, 4060.0);
}

#[test]
fn rosenbrock_10d_median_evaluations() {
    check("rosenbrock 10-D", rosenbrock, 10, 0.0, 0.5, 5190.0);
}

/// About 11 × 62k evaluations at n = 40 (a few seconds in release): run with
/// `cargo test -p optim --release -- --ignored`.
#[test]
#[ignore = "slow: 11 runs of ~62k evaluations; run with --ignored"]
fn rosenbrock_40d_median_evaluations() {
    check("rosenbrock 40-D", rosenbrock, 40, 0.0, 0.5, 61650.0);
}
