//! The cost of each step stage of H0918v3.osim (issue 30, speed side by side: what an
//! OpenSim-mode evaluation costs outside the muscle batch), on-CPU time of this thread,
//! at 20 states along `osim_speed`'s 0.5 s open-loop run (every 5th control step of
//! `tests/data/opensim-reference/openloop-input.sto`'s excitations; `bench::stage_costs_at`:
//! each stage timed alone, fastest of 5 batches). Prints one JSON line [µs per call];
//! `rest_us` is every stage of one evaluation but the muscle forces.
//! `cargo run -p plant --release --example osim_stages -- [REPS]`
use plant::*;

#[path = "../tests/common/openloop.rs"]
mod openloop;
use openloop::{read_sto, start_state};

fn main() {
    let reps: u32 = std::env::args().nth(1).map_or(2000, |a| a.parse().unwrap());
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    let m = Model::from_file(format!("{root}/models/opensim/models/H0918v3.osim")).unwrap();
    let (labels, rows) = read_sto(std::path::Path::new(&format!(
        "{root}/tests/data/opensim-reference/openloop-input.sto"
    )));
    let mut s = start_state(&m, &labels, &rows[0]);
    let names = m.muscle_names();
    let col = |name: &str| labels.iter().position(|l| l == name).unwrap();
    let dt = rows[1][0] - rows[0][0];
    let (mut d, mut states) = (Data::new(&m), Vec::new());
    for (k, r) in rows[1..].iter().enumerate() {
        if k % 5 == 0 {
            states.push(s);
        }
        let u: Vec<f64> = names
            .iter()
            .map(|n| r[col(&format!("{n}.excitation"))])
            .collect();
        step(&m, &mut s, &mut d, &u, dt).unwrap();
    }
    let t0 = cpu_time::ThreadTime::now();
    let c = bench::stage_costs_at(&m, &states, 0.05, reps, &|| t0.elapsed().as_secs_f64());
    let rest =
        c.kinematics_us + c.passive_forces_us + c.muscle_paths_us + c.mass_matrix_us + c.solve_us;
    println!(
        "{{\"kinematics_us\": {:.4}, \"passive_forces_us\": {:.4}, \"muscle_paths_us\": {:.4}, \"muscle_forces_us\": {:.4}, \"mass_matrix_us\": {:.4}, \"solve_us\": {:.4}, \"integration_us\": {:.4}, \"outputs_us\": {:.4}, \"rest_us\": {:.4}}}",
        c.kinematics_us,
        c.passive_forces_us,
        c.muscle_paths_us,
        c.muscle_forces_us,
        c.mass_matrix_us,
        c.solve_us,
        c.integration_us,
        c.outputs_us,
        rest
    );
}
