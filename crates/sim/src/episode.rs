//! One simulation of a [`SimulationObjective`] stepped from outside, one control step at a
//! time: the loop of [`SimulationObjective::simulate`] (which runs on it), for callers that
//! read the state between steps and may add excitations of their own (bindings,
//! reinforcement-learning environments).
//!
//! Per control step (t → t + Δt), as in `simulate`:
//! 1. excitations ← controller(t, sensor history) [+ external inputs], clamped  (neuro)
//! 2. state ← plant step over Δt                                            (plant)
//! 3. measures, gait events, energy; observer                               (this crate)
//!
//! The simulation objective's evaluations ([`SimulationObjective::evaluate`] and its
//! [`Objective`] impl) run here, above the objective they evaluate.

use crate::error::{Error, Result, Warning};
use crate::gait::{self, GaitEvents, StepEvents, Summary};
use crate::measures::{self, EndInfo, Measure, MeasureModel, Statistic};
use crate::objective::{Evaluation, Objective, SimulationObjective};
use crate::observer::{Frame, Observer};
use crate::simulation::{Simulation, StepFailure};
use optim::ParInfo;
use std::sync::atomic::AtomicBool;

/// Where a step's excitations come from.
#[derive(Clone, Copy, Debug)]
pub enum Inputs<'a> {
    /// The scenario's controller alone (what an evaluation does).
    Controller,
    /// The controller's output plus these, one per muscle, before the clamp (residual control).
    Added(&'a [f64]),
    /// These alone, one per muscle, clamped; the controller is not updated.
    Only(&'a [f64]),
}

/// A running simulation of one point of an objective's space.
pub struct Episode<'o> {
    obj: &'o SimulationObjective,
    sim: Simulation<'o>,
    measure: Measure,
    energy: WangTotal,
    events: GaitEvents,
    last_events: StepEvents,
    com_x0: f64,
    fell: bool,
    ended: bool,
    /// Why the plant stopped (non-finite state, or a stall), when it did.
    error: Option<String>,
    /// The integration stalled (a failed evaluation, not a fall).
    failed: bool,
}

impl<'o> Episode<'o> {
    /// The simulation an evaluation of `values` runs (initial-state offsets, load fit and
    /// muscle equilibrium as the scenario says).
    pub fn new(obj: &'o SimulationObjective, values: &[f64]) -> Result<Self> {
        Self::start(obj, values, None, &[], None)
    }

    /// As [`Episode::new`], with `extra` perturbations beside the scenario's (a robustness
    /// battery's pushes).
    pub fn with_perturbations(
        obj: &'o SimulationObjective,
        values: &[f64],
        extra: &[crate::perturbation::PerturbationSpec],
    ) -> Result<Self> {
        Self::start(obj, values, None, extra, None)
    }

    /// As [`Episode::with_perturbations`], reading `cancel` (when given) between
    /// integration steps: once set, [`Episode::step`] fails with [`Error::Interrupted`].
    pub fn watching(
        obj: &'o SimulationObjective,
        values: &[f64],
        extra: &[crate::perturbation::PerturbationSpec],
        cancel: Option<&'o std::sync::atomic::AtomicBool>,
    ) -> Result<Self> {
        Self::start(obj, values, None, extra, cancel)
    }

    /// As [`Episode::new`], but from `state` (its muscles equilibrated) instead of the
    /// scenario's initial state.
    pub fn with_state(
        obj: &'o SimulationObjective,
        values: &[f64],
        state: plant::State,
    ) -> Result<Self> {
        Self::start(obj, values, Some(state), &[], None)
    }

    fn start(
        obj: &'o SimulationObjective,
        values: &[f64],
        state: Option<plant::State>,
        extra: &[crate::perturbation::PerturbationSpec],
        cancel: Option<&'o std::sync::atomic::AtomicBool>,
    ) -> Result<Self> {
        let model = &obj.model;
        let (built, ctrl, bounds) = obj.build_for_run(values)?;
        // A sample may carry a free delay longer than the run (a failed evaluation).
        neuro::validate_delays(ctrl.as_ref(), obj.config.max_duration, obj.dt)?;
        let mut sim = Simulation::new(
            model,
            &obj.info,
            state.unwrap_or(built),
            ctrl,
            obj.dt,
            bounds,
        )?;
        if let Some(c) = cancel {
            sim.watch(c);
        }
        if extra.is_empty() {
            sim.set_perturbations(&obj.perturbations);
        } else {
            sim.set_perturbations(&[obj.perturbations.as_slice(), extra].concat());
        }
        // The t = 0 sensor frame stays the one at the state's activations: in the recorded
        // Hyfydy trace the sensors at t = 0 (`gastroc_r.F` 0.0773) are not the forces of
        // the re-equilibrated state (`gastroc_r.mtu_force_norm` 0.1952). ModelOpenSim4 too:
        // its InitializeController ends with `m_DelayedSensors.Reset()`, but the reflexes read
        // `AcquireDelayedSensor`'s SensorDelayAdapter storage (scone-core MuscleReflex.cpp,
        // DofReflex.cpp, GaitStateController.cpp), whose t = 0 frame is written once, by
        // `UpdateSensorDelayAdapters` in InitializeController's first step (Model.cpp).
        if obj.config.model.initialize_activations_from_controller {
            sim.initialize_activations_from_controller()?;
        }
        let measure = obj.measure.instantiate(
            &obj.measure_model,
            &sim.view(),
            neuro::cpg_of(sim.controller()),
        )?;
        let events = GaitEvents::new(gait::leg_loads(sim.data(), model.body_weight()));
        let com_x0 = sim.data().com_pos.x;
        Ok(Episode {
            obj,
            energy: WangTotal::new(&obj.measure_model),
            sim,
            measure,
            events,
            last_events: StepEvents::default(),
            com_x0,
            fell: false,
            ended: false,
            error: None,
            failed: false,
        })
    }

    /// One control step; returns whether the simulation has ended (a fall, a measure's
    /// termination, or `max_duration`). A step after the end does nothing.
    pub fn step(
        &mut self,
        inputs: Inputs,
        mut observer: Option<&mut (dyn Observer + '_)>,
    ) -> Result<bool> {
        if self.ended {
            return Ok(true);
        }
        let n = self.obj.model.num_muscles();
        match inputs {
            Inputs::Controller => self.sim.control(),
            Inputs::Added(u) => self.sim.control_with(Some(check_len(u, n)?), true),
            Inputs::Only(u) => self.sim.control_with(Some(check_len(u, n)?), false),
        }
        if self.sim.steps() == 0 {
            if let Some(o) = observer.as_deref_mut() {
                o.start(&Frame {
                    t: 0.0,
                    state: self.sim.state(),
                    data: self.sim.data(),
                    excitations: self.sim.excitations(),
                    sensors: self.sim.sensors(),
                    controller: self.sim.controller(),
                    measure: &self.measure,
                    events: StepEvents::default(),
                })?;
            }
        }
        // §3.7.3: a CPG that never became periodic on the reflex gait is not handed the
        // muscles (`SwitchController { if_not_periodic = fall }`): a fall at that time.
        if self.sim.controller().run_status().gave_up {
            return Ok(self.end(true));
        }
        match self.sim.advance() {
            Ok(()) => {}
            Err(StepFailure::Unstable(plant::StepError::Cancelled { .. })) => {
                return Err(Error::Interrupted)
            }
            Err(StepFailure::Unstable(e)) => {
                // A stall is a failed evaluation (issue 31), a non-finite state a fall.
                self.failed = matches!(e, plant::StepError::Stalled { .. });
                self.error = Some(e.to_string());
                return Ok(self.end(true));
            }
            Err(StepFailure::History(e)) => return Err(Error::runtime(e.to_string())),
        }
        let t1 = self.sim.time();
        let mut inp = self.sim.view();
        // One Wang 2012 rate per step for the summary and the default-constant efforts.
        let wang = self.energy.rate(inp.muscles);
        inp.wang2012_rate = Some(wang);
        let stop = self.measure.update(&inp);
        self.energy.add(t1, wang);
        let d = self.sim.data();
        let bw = self.obj.model.body_weight();
        self.last_events = self.events.update(
            t1,
            gait::leg_loads(d, bw),
            [d.foot_pos[0].x, d.foot_pos[1].x],
        );
        if let Some(o) = observer {
            o.frame(&Frame {
                t: t1,
                state: self.sim.state(),
                data: d,
                excitations: self.sim.excitations(),
                sensors: self.sim.sensors(),
                controller: self.sim.controller(),
                measure: &self.measure,
                events: self.last_events,
            })?;
        }
        if stop {
            return Ok(self.end(true));
        }
        let dt = self.obj.dt;
        Ok(t1 >= self.obj.config.max_duration - 1e-9 * dt && self.end(false))
    }

    fn end(&mut self, fell: bool) -> bool {
        self.fell = fell;
        self.ended = true;
        true
    }

    /// Steps until the simulation ends or reaches `t` [s] (to within a thousandth of a
    /// control step); returns whether it has ended.
    pub fn advance_to(&mut self, t: f64, inputs: Inputs) -> Result<bool> {
        while !self.ended && self.sim.time() < t - 1e-3 * self.obj.dt {
            self.step(inputs, None)?;
        }
        Ok(self.ended)
    }

    /// Whether the simulation has ended.
    pub fn ended(&self) -> bool {
        self.ended
    }

    /// Whether it ended by a fall (a non-finite state, a measure's termination, or a CPG
    /// that never became periodic).
    pub fn fell(&self) -> bool {
        self.fell
    }

    /// The closed loop (state, data, excitations, time).
    pub fn simulation(&self) -> &Simulation<'o> {
        &self.sim
    }

    /// The objective simulated.
    /// The controller, after the episode (it ran every step of it).
    pub fn into_controller(self) -> Box<dyn neuro::Controller> {
        self.sim.into_controller()
    }

    pub fn objective(&self) -> &'o SimulationObjective {
        self.obj
    }

    /// Heel strikes and toe-offs of the last step.
    pub fn last_events(&self) -> StepEvents {
        self.last_events
    }

    fn end_info(&self) -> EndInfo {
        EndInfo {
            t_end: self.sim.time(),
            fell: self.fell,
            periodic_switch: self.sim.controller().run_status().handover_periodic,
        }
    }

    /// The objective's weighted measure as if the simulation ended now (SCONE's
    /// `GetCurrentMeasureResult` reads the same tree mid-run).
    pub fn current_measure(&self) -> f64 {
        self.measure.weighted(&self.end_info())
    }

    /// The evaluation so far: what [`SimulationObjective::evaluate`] returns once the
    /// simulation has ended.
    pub fn evaluation(&self) -> Evaluation {
        let end = self.end_info();
        let fitness = self.measure.weighted(&end);
        let terms = self.measure.terms(&end);
        let dist = self.sim.data().com_pos.x - self.com_x0;
        let summary = self.events.summary(
            end.t_end,
            self.fell,
            dist,
            self.energy.cost_of_transport(dist),
        );
        Evaluation {
            fitness: if fitness.is_finite() {
                fitness
            } else {
                f64::MAX
            },
            terms,
            summary,
            error: self.error.clone(),
            failed: self.failed,
        }
    }
}

/// The simulating objective's evaluations run an [`Episode`] to its end.
impl SimulationObjective {
    /// Simulates one point; an unstable simulation scores as a fall (no error).
    pub fn evaluate(&self, values: &[f64]) -> Result<Evaluation> {
        self.simulate(values, None)
    }

    /// Simulates one point, calling `observer` after every control step (and reading its
    /// cancellation flag between integration steps).
    pub fn simulate(
        &self,
        values: &[f64],
        observer: Option<&mut dyn Observer>,
    ) -> Result<Evaluation> {
        self.simulate_with(values, &[], observer)
    }

    /// [`SimulationObjective::simulate`] with `extra` perturbations beside the scenario's
    /// (a robustness battery's pushes).
    pub fn simulate_with(
        &self,
        values: &[f64],
        extra: &[crate::perturbation::PerturbationSpec],
        observer: Option<&mut dyn Observer>,
    ) -> Result<Evaluation> {
        let cancel = observer.as_ref().and_then(|o| o.cancel_flag());
        self.run_episode(values, extra, observer, cancel.as_deref())
    }

    /// [`SimulationObjective::simulate`], stopping with [`Error::Interrupted`] within one
    /// integration step of `cancel` being set.
    pub fn simulate_watching(
        &self,
        values: &[f64],
        observer: Option<&mut dyn Observer>,
        cancel: Option<&AtomicBool>,
    ) -> Result<Evaluation> {
        self.run_episode(values, &[], observer, cancel)
    }

    fn run_episode(
        &self,
        values: &[f64],
        extra: &[crate::perturbation::PerturbationSpec],
        observer: Option<&mut dyn Observer>,
        cancel: Option<&AtomicBool>,
    ) -> Result<Evaluation> {
        self.run_episode_then(values, extra, observer, cancel, |ep| drop(ep))
            .map(|(e, ())| e)
    }

    /// [`SimulationObjective::simulate`], handing the ended episode to `then` (which may
    /// keep its controller: [`Episode::into_controller`]).
    pub(crate) fn simulate_then<T>(
        &self,
        values: &[f64],
        observer: Option<&mut dyn Observer>,
        then: impl FnOnce(Episode<'_>) -> T,
    ) -> Result<(Evaluation, T)> {
        let cancel = observer.as_ref().and_then(|o| o.cancel_flag());
        self.run_episode_then(values, &[], observer, cancel.as_deref(), then)
    }

    fn run_episode_then<T>(
        &self,
        values: &[f64],
        extra: &[crate::perturbation::PerturbationSpec],
        mut observer: Option<&mut dyn Observer>,
        cancel: Option<&AtomicBool>,
        then: impl FnOnce(Episode<'_>) -> T,
    ) -> Result<(Evaluation, T)> {
        let mut ep = Episode::watching(self, values, extra, cancel)?;
        while !ep.step(Inputs::Controller, observer.as_deref_mut())? {}
        let ev = ep.evaluation();
        Ok((ev, then(ep)))
    }
}

impl Objective for SimulationObjective {
    fn space(&self) -> &[ParInfo] {
        &self.space
    }
    fn fitness(&self, x: &[f64]) -> Result<f64> {
        gait_of(self.evaluate(x)?).map(|g| g.0)
    }
    fn fitness_and_gait(&self, x: &[f64]) -> Result<(f64, Option<Summary>)> {
        gait_of(self.evaluate(x)?)
    }
    fn fitness_and_gait_watching(
        &self,
        x: &[f64],
        cancel: &AtomicBool,
    ) -> Result<(f64, Option<Summary>)> {
        gait_of(self.simulate_watching(x, None, Some(cancel))?)
    }
    fn full_duration(&self) -> Option<f64> {
        Some(self.max_duration())
    }
    fn warnings(&self) -> &[Warning] {
        &self.warnings
    }
}

/// The optimizer's view of an evaluation: a stalled simulation is a failed evaluation (an
/// error, scored as the worst fitness and reported), not a fall.
fn gait_of(e: Evaluation) -> Result<(f64, Option<Summary>)> {
    match (&e.error, e.failed) {
        (Some(msg), true) => Err(Error::runtime(msg.clone())),
        _ => Ok((e.fitness, Some(e.summary))),
    }
}

/// Wang2012 energy over the whole run, for the summary's cost of transport
/// (SCONE's defaults: σ = 0.25 MPa, ρ = 1059.7 kg/m³, slow-twitch ratio 0.5).
pub(crate) struct WangTotal {
    muscles: Vec<muscle::Wang2012Muscle>,
    total_mass: f64,
    /// Trapezoidal integral of the rate over the control steps [J].
    energy: Statistic,
}

impl WangTotal {
    pub(crate) fn new(m: &MeasureModel) -> Self {
        WangTotal {
            muscles: crate::view::wang2012_default_table(&m.muscles)
                .expect("validated model muscles and SCONE's default constants"),
            total_mass: m.total_mass,
            energy: Statistic::new(measures::Mode::Sum),
        }
    }
    /// The rate of one step's muscle outputs [W].
    pub(crate) fn rate(&self, muscles: &[muscle::MuscleOutput]) -> f64 {
        muscle::wang2012_model_rate(self.total_mass, &self.muscles, muscles)
    }
    /// Adds the rate `r` [W] at time `t` [s].
    pub(crate) fn add(&mut self, t: f64, r: f64) {
        self.energy.add(t, r);
    }
    /// [J/(kg·m)]; 0 without forward progress.
    pub(crate) fn cost_of_transport(&self, dist: f64) -> f64 {
        if dist > 1e-6 {
            self.energy.total() / (self.total_mass * dist)
        } else {
            0.0
        }
    }
}

fn check_len(u: &[f64], n: usize) -> Result<&[f64]> {
    if u.len() != n {
        return Err(Error::input(format!(
            "{} actuator inputs given; the model has {n} muscles",
            u.len()
        )));
    }
    Ok(u)
}
