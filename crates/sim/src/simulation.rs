//! The closed loop, in the spirit of MuJoCo's `mj_step1`/`mj_step2`: per control step
//! (t → t + Δt)
//!
//! 1. [`Simulation::control`]: (t, sensor history) ⇒ excitations                 [neuro]
//! 2. [`Simulation::advance`]: (state, excitations) ⇒ state and data at t + Δt,
//!    sensor frame at t + Δt pushed into the history                             [plant → neuro]
//!
//! What measures, observers and the gait summary read after a step is a
//! [`StepView`](crate::view::StepView); observers see a [`Frame`](crate::observer::Frame).
//! The plant → neuro sensor adapter ([`fill_sensors`]) lives here, between the two crates.

use crate::error::{Error, Result};
use crate::view::StepView;

/// neuro's sensor snapshot from plant state and data; `leg_length` per leg [m].
pub fn fill_sensors(
    model: &plant::Model,
    leg_length: &[f64; 2],
    s: &plant::State,
    d: &plant::Data,
    out: &mut neuro::Sensors,
) {
    out.t = s.t;
    for (o, m) in out.muscles.iter_mut().zip(&d.muscles) {
        o.fiber_length_norm = m.fiber_length_norm;
        o.fiber_velocity_norm = m.fiber_velocity_norm;
        o.force_norm = m.force_norm;
        o.activation = m.activation;
    }
    for (i, o) in out.dofs.iter_mut().enumerate() {
        o.pos = s.q[i];
        o.vel = s.qd[i];
    }
    let bw = model.body_weight();
    for (leg, l) in out.legs.iter_mut().enumerate() {
        l.load = d.grf[leg].norm() / bw;
        l.grf_y_norm = d.grf_normal(model, leg) / bw;
        l.sag_pos = d.foot_pos[leg].x - d.pelvis_pos.x;
        l.length = leg_length[leg];
    }
    let tilt = model.root_dofs.tilt;
    out.torso_angle = s.q[tilt];
    out.torso_angular_velocity = s.qd[tilt];
}

/// Why [`Simulation::advance`] did not complete a step.
#[derive(Debug)]
pub enum StepFailure {
    /// The plant state became non-finite (scored as a fall by objectives), the integrator
    /// hit a bound (`plant::StepError::Stalled`: a failed evaluation) or the cancellation
    /// flag was set (`plant::StepError::Cancelled`).
    Unstable(plant::StepError),
    /// The sensor history rejected the frame (a bug, not a fall).
    History(neuro::HistoryError),
}

impl std::fmt::Display for StepFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StepFailure::Unstable(e) => e.fmt(f),
            StepFailure::History(e) => e.fmt(f),
        }
    }
}

/// Model + controller in closed loop, from an initial state.
pub struct Simulation<'m> {
    model: &'m plant::Model,
    state: plant::State,
    data: plant::Data,
    controller: Box<dyn neuro::Controller>,
    history: neuro::SensorHistory,
    sensors: neuro::Sensors,
    excitations: neuro::Excitations,
    leg_length: [f64; 2],
    /// Control step [s].
    dt: f64,
    steps: u64,
    /// External perturbations (SCONE `PerturbationController`s); empty for a plain run.
    perturbations: Vec<crate::perturbation::Perturbation>,
    /// Their generalized force over the current control step [N | N·m].
    tau_ext: plant::VecN,
    /// Read between integration steps ([`Simulation::watch`]).
    cancel: Option<&'m std::sync::atomic::AtomicBool>,
}

impl<'m> Simulation<'m> {
    /// Starts at `state` (its muscles equilibrated): the plant's outputs at t = 0 with the
    /// activations as excitations, and the first sensor frame. `bounds` replace the
    /// excitation clamp (min, max) [-]. `dt` is the control step [s].
    pub fn new(
        model: &'m plant::Model,
        info: &neuro::ModelInfo,
        state: plant::State,
        controller: Box<dyn neuro::Controller>,
        dt: f64,
        bounds: Option<(f64, f64)>,
    ) -> Result<Self> {
        let nm = model.num_muscles();
        let mut data = plant::Data::new(model);
        let mut excitations = neuro::Excitations::new(nm);
        if let Some((lo, hi)) = bounds {
            excitations.set_bounds(lo, hi);
        }
        // Sized from the delays the controller reads with (neuro::timing); the scenario
        // validated them against its duration and control step.
        let history = neuro::SensorHistory::with_frames(
            info,
            neuro::history_frames(controller.max_delay(), f64::INFINITY, dt),
        );
        let sensors = neuro::Sensors::new(info);
        let a0: Vec<f64> = (0..nm).map(|i| state.muscles[i].activation).collect();
        plant::forward(model, &state, &mut data, &a0, &plant::VecN::zeros(), 0.0)
            .map_err(|e| Error::input(format!("initial state: {e}")))?;
        let mut sim = Simulation {
            model,
            state,
            data,
            controller,
            history,
            sensors,
            excitations,
            leg_length: [0, 1].map(|leg| model.leg_length(leg)),
            dt,
            steps: 0,
            perturbations: Vec::new(),
            tau_ext: plant::VecN::zeros(),
            cancel: None,
        };
        sim.sense().map_err(|e| Error::runtime(e.to_string()))?;
        Ok(sim)
    }

    /// SCONE's `initialize_activations_from_controller` (scone-core `Model.h`; the sequence
    /// of `ModelOpenSim4::InitializeController`): the controller's output at t = 0, read
    /// from the first sensor frame (taken at the state's activations, SCONE's
    /// `initial_equilibration_activation`), becomes every muscle's activation, and the fibres
    /// are equilibrated again at it. The t = 0 sensor frame is kept (delayed reads before
    /// t = delay see the state before this; `ModelOpenSim4` resets no sensor frame either,
    /// and the recorded Hyfydy trace's t = 0 sensors are those of the first equilibrium).
    /// Call before the first [`Simulation::control`]; the controller is updated at t = 0
    /// again by it, as SCONE's `UpdateControlValues` runs in `InitializeController` and in
    /// the first step.
    pub fn initialize_activations_from_controller(&mut self) -> Result<()> {
        debug_assert_eq!(self.steps, 0);
        self.control();
        for (m, &u) in self.excitations.total.iter().enumerate() {
            self.state.muscles[m].activation = u;
        }
        plant::equilibrate_muscles(self.model, &mut self.state);
        let a0: Vec<f64> = self.excitations.total.clone();
        plant::forward(
            self.model,
            &self.state,
            &mut self.data,
            &a0,
            &plant::VecN::zeros(),
            0.0,
        )
        .map_err(|e| Error::input(format!("initial state: {e}")))?;
        Ok(())
    }

    fn sense(&mut self) -> std::result::Result<(), neuro::HistoryError> {
        fill_sensors(
            self.model,
            &self.leg_length,
            &self.state,
            &self.data,
            &mut self.sensors,
        );
        self.history.push(&self.sensors)
    }

    /// (t, sensor history) ⇒ excitations for the step starting at [`Simulation::time`].
    pub fn control(&mut self) {
        let t = self.time();
        self.excitations.clear();
        self.controller
            .update(t, &self.history, &mut self.excitations);
        self.excitations.finish();
        if !self.perturbations.is_empty() {
            self.tau_ext = plant::VecN::zeros();
            for p in self.perturbations.iter_mut() {
                if p.update(t) {
                    p.add_to(self.model, &self.data.kin, &mut self.tau_ext);
                }
            }
        }
    }

    /// Runs `specs` beside the controller (before the first step).
    pub fn set_perturbations(&mut self, specs: &[crate::perturbation::PerturbationSpec]) {
        self.perturbations = specs
            .iter()
            .map(crate::perturbation::Perturbation::new)
            .collect();
    }

    /// The running perturbations.
    pub fn perturbations(&self) -> &[crate::perturbation::Perturbation] {
        &self.perturbations
    }

    /// [`Simulation::control`] with `inputs` (one per muscle [-]) added to the controller's
    /// contributions before the clamp; with `controller` false the controller is not updated
    /// and the inputs alone are clamped (SCONE's actuator inputs set from sconepy).
    pub fn control_with(&mut self, inputs: Option<&[f64]>, controller: bool) {
        let t = self.time();
        self.excitations.clear();
        if controller {
            self.controller
                .update(t, &self.history, &mut self.excitations);
        }
        match inputs {
            Some(u) => self.excitations.finish_with(u),
            None => self.excitations.finish(),
        }
    }

    /// From now on [`Simulation::advance`] reads `cancel` between integration steps and
    /// fails with `plant::StepError::Cancelled` once it is set (the same bits while clear).
    pub fn watch(&mut self, cancel: &'m std::sync::atomic::AtomicBool) {
        self.cancel = Some(cancel);
    }

    /// (state, excitations) ⇒ state at t + Δt (zero-order hold), then the sensor frame.
    pub fn advance(&mut self) -> std::result::Result<(), StepFailure> {
        // With no perturbation acting τ_ext = 0: the same call as `plant::step` (and
        // `plant::step_watching` while a watched flag is clear).
        plant::step_with_torques_watching(
            self.model,
            &mut self.state,
            &mut self.data,
            &self.excitations.total,
            &self.tau_ext,
            self.dt,
            self.cancel,
        )
        .map_err(StepFailure::Unstable)?;
        self.steps += 1;
        self.sense().map_err(StepFailure::History)
    }

    /// [`Simulation::control`] then [`Simulation::advance`].
    pub fn step(&mut self) -> std::result::Result<(), StepFailure> {
        self.control();
        self.advance()
    }

    /// Time of the current state [s]: control steps × Δt.
    pub fn time(&self) -> f64 {
        self.steps as f64 * self.dt
    }

    /// Completed control steps.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Control step Δt [s].
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// What the measures read now (time = [`Simulation::time`]).
    pub fn view(&self) -> StepView<'_> {
        StepView::of(self.time(), &self.state, &self.data)
    }

    pub fn model(&self) -> &plant::Model {
        self.model
    }
    pub fn state(&self) -> &plant::State {
        &self.state
    }
    pub fn data(&self) -> &plant::Data {
        &self.data
    }
    /// The excitations of the last [`Simulation::control`].
    pub fn excitations(&self) -> &neuro::Excitations {
        &self.excitations
    }
    /// The sensor frame of the current state.
    pub fn sensors(&self) -> &neuro::Sensors {
        &self.sensors
    }
    pub fn controller(&self) -> &dyn neuro::Controller {
        self.controller.as_ref()
    }

    /// The controller, after the run (e.g. the CPG whose record is diagnosed).
    pub fn into_controller(self) -> Box<dyn neuro::Controller> {
        self.controller
    }
}
