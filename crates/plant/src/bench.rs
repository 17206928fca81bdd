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
    /// Physics steps the integrator took, accepted and rejected (`Data::accepted_steps`,
    /// `Data::rejected_steps`): one dynamics evaluation each; with error control not `steps`.
    pub accepted_steps: u64,
    pub rejected_steps: u64,
    /// Dynamics evaluations (`Data::evaluations`; Simbody: realizations) [-].
    pub evaluations: u64,
    /// The state at the end (to check that two builds ran the same trajectory).
    pub final_state: State,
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
    let n_ctrl = (seconds / dt_control).round().max(0.0) as usize;
    simulate(model, init, n_ctrl, dt_control, |_| &u)
}

/// Simulates from `init` open loop, control step k (of `dt_control` [s]) holding
/// `excitations[k]` [-] (one per muscle), and times it.
pub fn simulate_open_loop(
    model: &Model,
    init: &State,
    excitations: &[Vec<f64>],
    dt_control: f64,
) -> BenchResult {
    simulate(model, init, excitations.len(), dt_control, |k| {
        &excitations[k]
    })
}

/// `n_ctrl` control steps of `dt_control` [s] from `init`, step k holding `u(k)`, timed.
fn simulate<'u>(
    model: &Model,
    init: &State,
    n_ctrl: usize,
    dt_control: f64,
    u: impl Fn(usize) -> &'u [f64],
) -> BenchResult {
    let mut s = *init;
    let mut d = Data::new(model);
    let sub = (dt_control / model.settings.substep).round().max(1.0) as u64;
    let start = Instant::now();
    let mut done = 0;
    let mut non_finite = false;
    for k in 0..n_ctrl {
        match step::step(model, &mut s, &mut d, u(k), dt_control) {
            Ok(()) => done += 1,
            Err(
                StepError::NonFinite { .. }
                | StepError::Stalled { .. }
                | StepError::Cancelled { .. }
                | StepError::BadInput(_),
            ) => {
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
        accepted_steps: d.accepted_steps,
        rejected_steps: d.rejected_steps,
        evaluations: d.evaluations,
        final_state: s,
    }
}

/// Cost per step stage [µs per call], averaged over states along the constant-excitation run
/// (the plant benchmark's own trajectory, so contacts and limits come and go as in it).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StageCosts {
    /// Kinematics: link angles (one SIMD sin/cos), poses, velocities, pivots.
    pub kinematics_us: f64,
    /// Gravity and velocity-product forces, joint limits, contact, the implicit damping matrix.
    pub passive_forces_us: f64,
    /// Muscle paths: lengths, velocities and moment arms of all 18 paths.
    pub muscle_paths_us: f64,
    /// Muscle forces: the 18 MTUs in SIMD lanes, Q = Σ F r, muscle outputs.
    pub muscle_forces_us: f64,
    /// Mass matrix M(q).
    pub mass_matrix_us: f64,
    /// Solve (M + hD) q̈ = Q − h.
    pub solve_us: f64,
    /// State update (semi-implicit Euler).
    pub integration_us: f64,
    /// Outputs once per control step (COM, body poses, energies, pennation, path states).
    pub outputs_us: f64,
}

impl StageCosts {
    /// The field of `stage`.
    fn of_mut(&mut self, stage: Stage) -> &mut f64 {
        match stage {
            Stage::Kinematics => &mut self.kinematics_us,
            Stage::PassiveForces => &mut self.passive_forces_us,
            Stage::MusclePaths => &mut self.muscle_paths_us,
            Stage::MuscleForces => &mut self.muscle_forces_us,
            Stage::MassMatrix => &mut self.mass_matrix_us,
            Stage::Solve => &mut self.solve_us,
            Stage::Integration => &mut self.integration_us,
            Stage::Outputs => &mut self.outputs_us,
        }
    }

    /// Sum of the stages a physics step runs (outputs once per control step of `substeps`).
    pub fn per_step_us(&self, substeps: f64) -> f64 {
        self.kinematics_us
            + self.passive_forces_us
            + self.muscle_paths_us
            + self.muscle_forces_us
            + self.mass_matrix_us
            + self.solve_us
            + self.integration_us
            + self.outputs_us / substeps
    }
}

/// One step stage, for timing it alone ([`StageRunner`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    Kinematics,
    PassiveForces,
    MusclePaths,
    MuscleForces,
    MassMatrix,
    Solve,
    Integration,
    Outputs,
}

impl Stage {
    /// All stages in pipeline order.
    pub const ALL: [Stage; 8] = [
        Stage::Kinematics,
        Stage::PassiveForces,
        Stage::MusclePaths,
        Stage::MuscleForces,
        Stage::MassMatrix,
        Stage::Solve,
        Stage::Integration,
        Stage::Outputs,
    ];

    /// Name for benchmark ids (snake case).
    pub fn name(self) -> &'static str {
        match self {
            Stage::Kinematics => "kinematics",
            Stage::PassiveForces => "passive_forces",
            Stage::MusclePaths => "muscle_paths",
            Stage::MuscleForces => "muscle_forces",
            Stage::MassMatrix => "mass_matrix",
            Stage::Solve => "solve",
            Stage::Integration => "integration",
            Stage::Outputs => "outputs",
        }
    }
}

/// Runs single stages at a fixed state (for criterion benches): the state, a `Data` evaluated
/// there, the excitations.
pub struct StageRunner<'a> {
    model: &'a Model,
    state: State,
    data: Data,
    u: Vec<f64>,
    qf: VecN,
    /// What the integration stage advances (by 1 ns a call, so that it times the update
    /// alone, not a state copy).
    next: State,
}

impl<'a> StageRunner<'a> {
    /// At `state` with every excitation `excitation`.
    pub fn new(model: &'a Model, state: &State, excitation: f64) -> Self {
        let u = vec![excitation; model.num_muscles()];
        let mut data = Data::new(model);
        let _ = step::forward(
            model,
            state,
            &mut data,
            &u,
            &VecN::zeros(),
            model.settings.substep,
        );
        StageRunner {
            model,
            state: *state,
            data,
            u,
            qf: VecN::zeros(),
            next: *state,
        }
    }

    /// Runs one stage once.
    #[inline]
    pub fn run(&mut self, stage: Stage) {
        let (m, s, d) = (
            self.model,
            std::hint::black_box(&self.state),
            &mut self.data,
        );
        // Compiled as in the step (`step::on_best_arch`).
        step::on_best_arch(
            #[inline(always)]
            || match stage {
                Stage::Kinematics => step::stage_kinematics(m, s, d),
                Stage::PassiveForces => step::stage_passive_forces(m, s, d, &mut self.qf),
                Stage::MusclePaths => step::stage_muscle_paths(m, s, d),
                Stage::MuscleForces => step::stage_muscle_forces(m, s, d, &self.u, &mut self.qf),
                Stage::MassMatrix => step::stage_mass_matrix(m, d),
                Stage::Solve => {
                    let _ = step::stage_solve(m, s, d, m.settings.substep);
                }
                Stage::Integration => {
                    step::integrate(&mut self.next, d, 1e-9);
                    std::hint::black_box(&self.next);
                }
                Stage::Outputs => step::stage_outputs(m, d),
            },
        )
    }
}

/// Times each stage `reps` times at each of 20 states along 2 s of the constant-excitation
/// run from `init`, in 5 batches, and keeps the fastest batch per stage and state (robust
/// against a shared, loaded machine); the mean over the states.
pub fn stage_costs(model: &Model, init: &State, excitation: f64, reps: u32) -> StageCosts {
    let t0 = Instant::now();
    stage_costs_with(model, init, excitation, reps, &|| {
        t0.elapsed().as_secs_f64()
    })
}

/// As [`stage_costs`] with the clock `now` [s] (e.g. the thread's CPU clock).
pub fn stage_costs_with(
    model: &Model,
    init: &State,
    excitation: f64,
    reps: u32,
    now: &dyn Fn() -> f64,
) -> StageCosts {
    let u = vec![excitation; model.num_muscles()];
    let mut d = Data::new(model);
    let (mut s, mut states) = (*init, Vec::with_capacity(20));
    for _ in 0..20 {
        for _ in 0..20 {
            if step::step(model, &mut s, &mut d, &u, 0.005).is_err() {
                break;
            }
        }
        states.push(s);
    }
    stage_costs_at(model, &states, excitation, reps, now)
}

/// As [`stage_costs_with`] at the given states (e.g. along another run), every excitation
/// `excitation` [-]: the mean over the states of each stage's fastest batch.
pub fn stage_costs_at(
    model: &Model,
    states: &[State],
    excitation: f64,
    reps: u32,
    now: &dyn Fn() -> f64,
) -> StageCosts {
    let time = |f: &mut dyn FnMut()| {
        let mut best = f64::INFINITY;
        for _ in 0..5 {
            let t = now();
            for _ in 0..reps {
                f();
            }
            best = best.min((now() - t) * 1e6 / reps as f64);
        }
        best
    };
    let mut sum = StageCosts::default();
    for s in states {
        let mut runner = StageRunner::new(model, s, excitation);
        for stage in Stage::ALL {
            *sum.of_mut(stage) += time(&mut || runner.run(stage));
        }
    }
    for stage in Stage::ALL {
        *sum.of_mut(stage) /= (states.len() as f64).max(1.0);
    }
    sum
}
