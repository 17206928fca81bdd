//! Speed benchmark (issue 2 "Speed"): the full model with constant excitation and contact,
//! timed on one core; plus the cost of each step stage.

use crate::model::*;
use crate::step::{self, Data, State, StepError};
use std::time::Instant;

/// Result of [`simulate_constant_excitation`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BenchResult {
    /// Wall time per physics substep [µs].
    pub us_per_step: f64,
    /// Simulated seconds per wall second [-].
    pub realtime_factor: f64,
    /// Physics substeps taken.
    pub steps: u64,
    /// Physics substep [s].
    pub substep_s: f64,
    /// Simulated time [s] (less than asked if the simulation became non-finite).
    pub simulated_s: f64,
    /// Wall time [s].
    pub wall_s: f64,
    /// Whether the simulation became non-finite (a "fall" for scoring).
    pub non_finite: bool,
}

/// Simulates `seconds` [s] from `init` with every excitation fixed at `excitation` [-], in
/// control steps of `dt_control` [s] (SCONE: 0.005), and times it.
pub fn simulate_constant_excitation(
    model: &Model,
    init: &State,
    seconds: f64,
    excitation: f64,
    dt_control: f64,
) -> BenchResult {
    let u = vec![excitation; model.num_muscles()];
    let mut s = *init;
    let mut d = Data::new(model);
    let n_ctrl = (seconds / dt_control).round().max(0.0) as u64;
    let sub = (dt_control / model.settings.substep).round().max(1.0) as u64;
    let start = Instant::now();
    let mut done = 0;
    let mut non_finite = false;
    for _ in 0..n_ctrl {
        match step::step(model, &mut s, &mut d, &u, dt_control) {
            Ok(()) => done += 1,
            Err(StepError::NonFinite { .. }) | Err(StepError::BadInput(_)) => {
                non_finite = true;
                break;
            }
        }
    }
    let wall = start.elapsed().as_secs_f64();
    let steps = done * sub;
    let simulated = done as f64 * dt_control;
    BenchResult {
        us_per_step: if steps > 0 {
            wall * 1e6 / steps as f64
        } else {
            f64::NAN
        },
        realtime_factor: if wall > 0.0 {
            simulated / wall
        } else {
            f64::INFINITY
        },
        steps,
        substep_s: dt_control / sub as f64,
        simulated_s: simulated,
        wall_s: wall,
        non_finite,
    }
}

/// Cost per step stage [µs per call], measured by repeating each stage at one state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StageCosts {
    /// Kinematics (link poses, velocities, pivots).
    pub kinematics_us: f64,
    /// Gravity/bias, limits, contact and the implicit damping matrix.
    pub passive_forces_us: f64,
    /// Muscle paths, moment arms and muscle model evaluation.
    pub muscles_us: f64,
    /// Mass matrix and Cholesky solve.
    pub dynamics_us: f64,
    /// State update.
    pub integration_us: f64,
}

/// Times each stage `reps` times at `state` with excitation `excitation`, in 5 batches, and
/// keeps the fastest batch per stage (robust against a shared, loaded machine).
pub fn stage_costs(model: &Model, state: &State, excitation: f64, reps: u32) -> StageCosts {
    let u = vec![excitation; model.num_muscles()];
    let mut d = Data::new(model);
    let h = model.settings.substep;
    let _ = step::forward(model, state, &mut d, &u, &VecN::zeros(), h);
    let time = |f: &mut dyn FnMut()| {
        let mut best = f64::INFINITY;
        for _ in 0..5 {
            let t = Instant::now();
            for _ in 0..reps {
                f();
            }
            best = best.min(t.elapsed().as_secs_f64() * 1e6 / reps as f64);
        }
        best
    };
    let kinematics_us =
        time(&mut || step::stage_kinematics(model, std::hint::black_box(state), &mut d));
    let mut qf = VecN::zeros();
    let passive_forces_us = time(&mut || {
        step::stage_passive_forces(model, std::hint::black_box(state), &mut d, &mut qf)
    });
    let muscles_us =
        time(&mut || step::stage_muscles(model, std::hint::black_box(state), &mut d, &u, &mut qf));
    let dynamics_us = time(&mut || {
        let _ = step::stage_dynamics(model, std::hint::black_box(state), &mut d, h);
    });
    let mut s2 = *state;
    let integration_us = time(&mut || {
        step::integrate(&mut s2, &d, 1e-9);
    });
    StageCosts {
        kinematics_us,
        passive_forces_us,
        muscles_us,
        dynamics_us,
        integration_us,
    }
}
