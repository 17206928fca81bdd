//! cpg-walk's half of `scripts/opensim-speed.sh` (issue 30, speed side by side): H0918v3.osim
//! open loop from the t = 0 state of `tests/data/opensim-reference/openloop-input.sto`
//! (cpg-walk's replay of H0918GaitRS2Osim4.par) with its excitations held over each 5 ms
//! control step (row k + 1 holds step k's), as the conformance test `openloop_*` and
//! `scripts/opensim-speed.py`; SCONE `ModelOpenSim4`'s default integrator
//! (`SemiExplicitEuler2`, accuracy 0.001, max step = the control step). Prints one JSON line:
//! the fastest of REPEATS runs.
//! `cargo run -p plant --release --example osim_speed -- [REPEATS [ACCURACY]]`
use plant::*;

#[path = "../tests/common/openloop.rs"]
mod openloop;
use openloop::{read_sto, start_state};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let repeats: usize = args.first().map_or(3, |a| a.parse().unwrap());
    let accuracy: f64 = args.get(1).map_or(0.001, |a| a.parse().unwrap());
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    let mut m = Model::from_file(format!("{root}/models/opensim/models/H0918v3.osim")).unwrap();
    m.settings.integrator = plant::Integrator::SemiExplicitEuler2 { accuracy };
    let (labels, rows) = read_sto(std::path::Path::new(&format!(
        "{root}/tests/data/opensim-reference/openloop-input.sto"
    )));
    let col = |name: &str| labels.iter().position(|l| l == name).unwrap();
    let s = start_state(&m, &labels, &rows[0]);
    let names = m.muscle_names();
    let exc: Vec<Vec<f64>> = rows[1..]
        .iter()
        .map(|r| {
            names
                .iter()
                .map(|n| r[col(&format!("{n}.excitation"))])
                .collect()
        })
        .collect();
    let dt = rows[1][0] - rows[0][0];
    // Wall and on-CPU time of the thread, each its own minimum over the runs (a shared
    // machine only ever adds time; on-CPU time does not count waits for a core).
    let (mut best, mut cpu) = (None::<bench::BenchResult>, f64::INFINITY);
    for _ in 0..repeats.max(1) {
        let c0 = cpu_time::ThreadTime::now();
        let r = bench::simulate_open_loop(&m, &s, &exc, dt);
        cpu = cpu.min(c0.elapsed().as_secs_f64());
        if best.is_none_or(|b| r.wall_s < b.wall_s) {
            best = Some(r);
        }
    }
    let b = best.unwrap();
    let knee = m
        .dofs
        .iter()
        .position(|d| d.name == "knee_angle_l")
        .unwrap();
    println!(
        "{{\"engine\": \"cpg-walk\", \"simulated_s\": {}, \"wall_s\": {:.6}, \"cpu_s\": {:.6}, \"realtime_factor\": {:.3}, \"steps_taken\": {}, \"steps_attempted\": {}, \"evaluations\": {}, \"non_finite\": {}, \"knee_angle_l_end\": {:?}}}",
        b.simulated_s,
        b.wall_s,
        cpu,
        b.realtime_factor,
        b.accepted_steps,
        b.accepted_steps + b.rejected_steps,
        b.evaluations,
        b.non_finite,
        b.final_state.q[knee]
    );
}
