//! `cpg-walk bench`: simulation and optimizer benchmarks.
//!
//! - `plant/constant_excitation`: plant's own benchmark ([`plant::bench::simulate_constant_excitation`]).
//! - `objective/<scenario>`: the full control loop (controller + plant + measures) of the
//!   bundled scenario: the committed walking gait `models/gh2010-h0918v3.par` for the default
//!   scenario, the parameter means otherwise.
//! - `optim/update`: ask + tell cost of a CMA generation ([`optim::bench::update_cost`]) at
//!   the scenario's size and at the study's largest (TLU, n = 105), λ = 10.
//! - `optim/ellipsoid10`: evaluations per second of a whole 10-D ellipsoid run.

use crate::error::CliError;
use crate::objective::Objective;
use crate::scenario::Scenario;
use serde_json::json;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// A bundled file under `models/`, from the working folder or the source tree.
fn bundled(name: &str) -> PathBuf {
    let local = Path::new("models").join(name);
    if local.exists() {
        return local;
    }
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../models")
        .join(name)
}

/// The bundled scenario the simulation benchmarks use.
pub fn default_scenario() -> PathBuf {
    bundled("gh2010-h0918v3.scone")
}

pub fn run(json_out: bool, seconds: f64, scenario: Option<&Path>) -> Result<(), CliError> {
    if !seconds.is_finite() || seconds <= 0.0 {
        return Err(CliError::bad_input(format!(
            "--duration {seconds}: must be > 0 [s]"
        )));
    }
    let path = scenario
        .map(Path::to_path_buf)
        .unwrap_or_else(default_scenario);
    let mut scn = Scenario::load(&path)?;
    scn.objective.max_duration = seconds;
    let obj = Objective::new(scn)?;
    let model = &obj.model;

    // Plant alone, constant excitation, from the scenario's initial state.
    let p =
        plant::bench::simulate_constant_excitation(model, &obj.base_state, seconds, 0.05, obj.dt);

    // The full objective: controller + plant + measures, on the committed walking gait
    // (a falling gait would time only the steps before the fall).
    let point = match scenario {
        None => crate::replay::point_from_par(&obj, &bundled("gh2010-h0918v3.par"))?.0,
        Some(_) => obj.means(),
    };
    let t0 = Instant::now();
    let ev = obj.evaluate(&point)?;
    let wall = t0.elapsed().as_secs_f64();
    let ctrl_steps = (ev.summary.duration_s / obj.dt).round().max(1.0);
    let sub = (obj.dt / model.settings.substep).round().max(1.0);
    let obj_us_per_step = wall * 1e6 / (ctrl_steps * sub);
    let obj_rtf = if wall > 0.0 {
        ev.summary.duration_s / wall
    } else {
        0.0
    };

    let runtime = |e: optim::Error| CliError::runtime(e.to_string());
    let n_free = obj.space.iter().filter(|p| p.std > 0.0).count().max(1);
    let cmas = [
        optim::bench::update_cost(n_free, 10, 200).map_err(runtime)?,
        optim::bench::update_cost(105, 10, 200).map_err(runtime)?,
    ];
    let ell = optim::bench::ellipsoid_throughput(10, 5).map_err(runtime)?;

    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default();
    let out = json!({
        "simulation": [
            {
                "name": "plant/constant_excitation",
                "us_per_step": p.us_per_step,
                "realtime_factor": p.realtime_factor,
                "steps": p.steps,
                "substep_s": p.substep_s,
                "simulated_s": p.simulated_s,
                "non_finite": p.non_finite,
            },
            {
                "name": format!("objective/{name}"),
                "us_per_step": obj_us_per_step,
                "us_per_control_step": wall * 1e6 / ctrl_steps,
                "realtime_factor": obj_rtf,
                "simulated_s": ev.summary.duration_s,
                "fell": ev.summary.fell,
                "fitness": ev.fitness,
            }
        ],
        "optimizer": cmas.iter().map(|c| json!({
            "name": "optim/update",
            "n": c.n,
            "lambda": c.lambda,
            "us_per_generation": c.us_per_generation,
            "us_per_eigendecomposition": c.us_per_eigendecomposition,
        })).chain(std::iter::once(json!({
            "name": "optim/ellipsoid10",
            "evaluations_per_second": ell.evaluations_per_second,
            "median_evaluations": ell.median_evaluations,
        }))).collect::<Vec<_>>()
    });
    if json_out {
        println!("{out}");
    } else {
        println!(
            "plant/constant_excitation: {:.2} µs/substep, {:.1}× real time ({:.2} s simulated)",
            p.us_per_step, p.realtime_factor, p.simulated_s
        );
        println!(
            "objective/{name}: {:.2} µs/substep ({:.1} µs/control step), {:.1}× real time ({:.2} s simulated{})",
            obj_us_per_step,
            wall * 1e6 / ctrl_steps,
            obj_rtf,
            ev.summary.duration_s,
            if ev.summary.fell { ", fell" } else { "" }
        );
        for c in &cmas {
            println!(
                "optim/update: n = {}, λ = {}: {:.1} µs/generation",
                c.n, c.lambda, c.us_per_generation
            );
        }
        println!(
            "optim/ellipsoid10: {:.0} evaluations/s (median {} evaluations to 1e-8)",
            ell.evaluations_per_second, ell.median_evaluations
        );
    }
    Ok(())
}
