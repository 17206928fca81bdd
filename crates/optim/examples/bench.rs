//! Prints the update cost and ellipsoid throughput:
//! `cargo run -p optim --release --example bench [generations]`.

fn main() -> Result<(), optim::Error> {
    let generations = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(2000);
    for (n, lambda, factor) in [
        (10, 10, 1.0),
        (40, 15, 1.0),
        (105, 10, 1.0),
        (105, 10, 4.0),
        (105, 10, 1e9),
        (105, 17, 1.0),
    ] {
        let b = optim::bench::update_cost_with(n, lambda, generations, factor)?;
        println!(
            "n = {n:3}, lambda = {lambda:2}, eigen gap x{factor:e}: {:7.1} us/generation ({} eigendecompositions in {generations} generations, {:.0} us each)",
            b.us_per_generation, b.eigendecompositions, b.us_per_eigendecomposition
        );
    }
    let t = optim::bench::ellipsoid_throughput(10, 11)?;
    println!(
        "10-D ellipsoid to 1e-8, 11 seeds: median {} evaluations ({}/11 hits), {:.2} ms/run, {:.3e} evaluations/s",
        t.median_evaluations, t.hits, t.ms_per_run, t.evaluations_per_second
    );
    Ok(())
}
