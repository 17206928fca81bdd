//! One run of `seconds` (default 2) of the constant-excitation benchmark, for instruction-count
//! profiles: `valgrind --tool=callgrind target/release/examples/profile 2`; with a repeat count
//! (`profile 10 20`) it prints the best on-CPU time per physics step (thread CPU clock).
use plant::*;
fn main() {
    let secs: f64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(2.0);
    let m = Model::from_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/H0918v3.hfd"
    ))
    .unwrap();
    let init = read_init_state(
        &m,
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../models/init/InitStateH0918Gait10ActA.zml"
        ),
    )
    .unwrap();
    // On-CPU time of this thread (ns), robust to a loaded machine's waits for the CPU.
    let t0 = cpu_time::ThreadTime::now();
    let cpu = || -> f64 { t0.elapsed().as_secs_f64() * 1e9 };
    let reps: usize = std::env::args()
        .nth(2)
        .and_then(|s| s.parse().ok())
        .unwrap_or(1);
    let mut best = f64::INFINITY;
    for _ in 0..reps {
        let c0 = cpu();
        let r = bench::simulate_constant_excitation(&m, &init, secs, 0.05, 0.005);
        let c1 = cpu();
        best = best.min((c1 - c0) / 1e3 / r.steps as f64);
        if reps == 1 {
            println!("{r:?}");
        }
    }
    if reps > 1 {
        println!("best on-CPU {best:.3} µs per physics step over {reps} runs of {secs} s");
        let c = bench::stage_costs_with(&m, &init, 0.05, 2000, &|| cpu() * 1e-9);
        println!(
            "{c:?}\nstage sum per physics step {:.3} µs",
            c.per_step_us(5.0)
        );
    }
}
