//! What an optimization minimizes: the [`Objective`] trait, the simulation objective (SCONE's
//! `SimulationObjective`, `docs/scone-semantics.md` §1) and [`load`], which picks the
//! objective a scenario names (a simulation, or the study's [`MimicObjective`]).
//!
//! The simulation objective is compiled once: model and state files loaded, a CPG network
//! file inlined into the controller block, the measure tree parsed and validated, the
//! parameter space registered. Each evaluation then builds the initial state (+ optimizable
//! offsets, `initial_load`), the controller from its parameters, and runs the closed loop
//! ([`Simulation`]) until `max_duration` or a fall:
//!
//! 1. excitations ← controller(t, sensor history)             (neuro)
//! 2. state ← plant step over Δt with those excitations         (plant)
//! 3. sensor frame at t + Δt; measures, gait events, energy     (this crate)
//! 4. observer, stop on a termination request or t ≥ max_duration.
//!
//! Parameters are created in SCONE's order: initial-state offsets, then the controller's.

use crate::error::{Error, InputError, Result, Warning};
use crate::gait::Summary;
use crate::measures::{self, MeasureModel, MeasureSpec, Term};
use crate::overrides::Override;
use crate::paths;
use crate::scenario::{matches_any, Scenario, SimulationConfig};
use optim::{ParEntry, ParInfo, Params, SearchPoint};
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use zml::{Node, Side};

/// A simulation objective with a `.par` applied ([`SimulationObjective::with_par`]).
pub struct ParPoint {
    pub objective: SimulationObjective,
    /// One value per parameter of the objective's space.
    pub values: Vec<f64>,
    /// Scenario and objective warnings, and the `.par` names the scenario does not have.
    pub warnings: Vec<Warning>,
}

/// Something an optimizer can minimize over a named parameter space.
pub trait Objective: Send + Sync {
    /// The parameter space, in SCONE's creation order.
    fn space(&self) -> &[ParInfo];

    /// The fitness of one point (one value per [`Objective::space`] entry; lower is better).
    /// An error is a failed evaluation (the optimizer scores it as the worst fitness).
    fn fitness(&self, x: &[f64]) -> Result<f64>;

    /// Entries a best `.par` gets beyond the space (the mimic's least-squares weights).
    fn extra_par_entries(&self, _x: &[f64]) -> Result<Vec<ParEntry>> {
        Ok(Vec::new())
    }

    /// What building the objective found worth telling.
    fn warnings(&self) -> &[Warning];

    /// The fitness of one point and, for an objective that simulates a gait, its summary
    /// (progress displays show whether the best walks, and how fast). Same fitness as
    /// [`Objective::fitness`].
    fn fitness_and_gait(&self, x: &[f64]) -> Result<(f64, Option<Summary>)> {
        self.fitness(x).map(|f| (f, None))
    }

    /// [`Objective::fitness_and_gait`], stopping with [`Error::Interrupted`] soon after
    /// `cancel` is set (a simulating objective reads it between integration steps).
    fn fitness_and_gait_watching(
        &self,
        x: &[f64],
        _cancel: &AtomicBool,
    ) -> Result<(f64, Option<Summary>)> {
        self.fitness_and_gait(x)
    }

    /// The simulated time an evaluation runs when nothing falls [s] (none for objectives
    /// that do not simulate).
    fn full_duration(&self) -> Option<f64> {
        None
    }

    /// The fitness (and gait) of generation `generation`'s population of a run seeded
    /// `seed`, in population order (`None` where an evaluation panicked), on the current
    /// rayon pool. The seed and generation are for objectives whose conditions are drawn
    /// per generation ([`crate::robust`]); by default each candidate is one
    /// [`Objective::fitness_and_gait_watching`].
    fn evaluate_generation(
        &self,
        pop: &[optim::Candidate],
        _seed: u64,
        _generation: u64,
        cancel: &AtomicBool,
    ) -> Vec<Option<Result<(f64, Option<Summary>)>>> {
        optim::evaluate_population_with(pop, &|x: &[f64]| self.fitness_and_gait_watching(x, cancel))
    }

    /// The space's means (the point a scenario evaluates by default).
    fn means(&self) -> Vec<f64> {
        self.space().iter().map(|p| p.mean).collect()
    }
}

/// Seeds the parameter means and stds of `infos` from `.par` imports, in order (SCONE §4.1).
/// A missing file is an error at the scenario line that names it; a file none of whose
/// names is a parameter is an error; unknown names and clamped means are returned as
/// warnings with their `.par` lines.
pub fn apply_inits(
    infos: &mut [ParInfo],
    inits: &[crate::scenario::ParImport],
) -> Result<Vec<Warning>> {
    let mut warnings = Vec::new();
    for i in inits {
        if !i.file.is_file() {
            let msg = format!("init file `{}` not found", i.file.display());
            return Err(match &i.at {
                Some(loc) => InputError::at(loc, Some("file"), msg).into(),
                None => Error::input_in(&i.file, "no such file"),
            });
        }
        let par = crate::par::read_par(&i.file)?;
        let applied = optim::apply_par(infos, &par, &i.init).map_err(|e| {
            let e = crate::error::par_input(e);
            match &i.at {
                Some(loc) => Error::input(format!("{e} (the init file of {loc})")),
                None => e,
            }
        })?;
        warnings.extend(
            applied
                .warnings
                .iter()
                .map(|w| Warning::new(format!("init: {w}"))),
        );
    }
    Ok(warnings)
}

/// The parameter space a scenario's optimization starts from: registered by the objective,
/// then seeded by the scenario's `init` blocks.
pub fn initial_space(scn: &Scenario, obj: &dyn Objective) -> Result<Vec<ParInfo>> {
    let mut infos = obj.space().to_vec();
    apply_inits(&mut infos, &scn.optimizer.inits)?;
    Ok(infos)
}

/// Result of one simulation.
#[derive(Clone, Debug, PartialEq)]
pub struct Evaluation {
    /// The top-level measure's weighted result (lower is better; `f64::MAX` when not finite).
    pub fitness: f64,
    /// Every leaf measure term.
    pub terms: Vec<Term>,
    pub summary: Summary,
    /// Set when the simulation became non-finite (scored as a fall) or stalled (`failed`).
    pub error: Option<String>,
    /// The integrator hit a bound (`error` names it, "integration stalled at t = … s: step
    /// below …"): a failed evaluation, which the optimizer scores as the worst fitness and
    /// `replay` reports with exit 1. The terms and summary are those up to the stall.
    pub failed: bool,
}

impl Evaluation {
    /// The evaluation as the JSON object scripts read (`replay --json`): fitness, every
    /// measure term, and the gait summary's fields.
    pub fn summary_json(&self) -> serde_json::Value {
        let mut measures = serde_json::Map::new();
        for t in &self.terms {
            measures.insert(
                t.name.clone(),
                serde_json::json!({ "value": t.value, "weight": t.weight, "weighted": t.weighted }),
            );
        }
        let s = &self.summary;
        let mut j = serde_json::json!({
            "fitness": self.fitness,
            "measures": measures,
            "duration_s": s.duration_s,
            "fell": s.fell,
            "velocity_mps": s.velocity_mps,
            "step_frequency_hz": s.step_frequency_hz,
            "step_length_m": s.step_length_m,
            "cost_of_transport": s.cost_of_transport,
        });
        // Only where there is one, so that the summary of a simulation that ran through
        // keeps its fields.
        if let Some(e) = &self.error {
            j["error"] = e.as_str().into();
            j["failed"] = self.failed.into();
        }
        j
    }
}

/// A simulation scenario ready to evaluate points of its parameter space.
pub struct SimulationObjective {
    pub scenario: Scenario,
    /// The scenario's objective settings.
    pub config: SimulationConfig,
    pub model: plant::Model,
    pub info: neuro::ModelInfo,
    /// The state file's state (before offsets, load fit and equilibration).
    pub base_state: plant::State,
    /// The parameter space, in SCONE's creation order.
    pub space: Vec<ParInfo>,
    /// Model facts the measures read.
    pub measure_model: MeasureModel,
    /// The measure tree, parsed once.
    pub measure: MeasureSpec,
    /// The controller block, with a `network = path` replaced by the file's `Network` block.
    pub controller: Node,
    /// Control step [s].
    pub dt: f64,
    /// SCONE `PerturbationController`s of a `CompositeController` (and those a battery
    /// adds), run beside [`SimulationObjective::controller`].
    pub perturbations: Vec<crate::perturbation::PerturbationSpec>,
    pub(crate) warnings: Vec<Warning>,
    /// The controller's (and the initial state's) parameter requests, each name resolved
    /// to an index of [`SimulationObjective::space`] once, at load: what every evaluation's
    /// build reads its values from.
    compiled: optim::Compiled,
    /// The last point [`SimulationObjective::check_point`] built, for the evaluation of the
    /// same values that follows it (a replay checks its point, then simulates it).
    checked: Mutex<Option<(Vec<f64>, Built)>>,
    /// Controllers built so far ([`SimulationObjective::controller_builds`]).
    builds: AtomicUsize,
}

/// What a build at a point makes: the initial state, the controller and the excitation
/// bounds.
pub(crate) type Built = (plant::State, Box<dyn neuro::Controller>, Option<(f64, f64)>);

/// The `.osim` loader's warnings (unknown elements, disabled forces, locks).
pub(crate) fn osim_warnings(model: &plant::Model) -> Vec<Warning> {
    match &model.opensim {
        Some(os) => os
            .warnings
            .iter()
            .map(|(loc, msg)| Warning::at(loc, None, msg.clone()))
            .collect(),
        None => Vec::new(),
    }
}

/// SCONE `ModelOpenSim4`'s Simbody integrators: `SemiExplicitEuler2` (SCONE's default) →
/// [`plant::Integrator::SemiExplicitEuler2`] (Simbody's algorithm, error norm and step
/// control; the longest step = the control step, SCONE's `max_integration_step_size`);
/// `SemiExplicitEuler` (fixed step) → fixed steps of the control step. Runge–Kutta methods are
/// not available.
fn set_opensim_integrator(
    model: &mut plant::Model,
    oi: &crate::scenario::OpenSimIntegrator,
    control_step: f64,
) -> Result<()> {
    match oi.method.as_str() {
        "SemiExplicitEuler2" => {
            model.settings.integrator = plant::Integrator::SemiExplicitEuler2 {
                accuracy: oi.accuracy,
            };
            Ok(())
        }
        "SemiExplicitEuler" => {
            model.settings.integrator = plant::Integrator::FixedStep;
            model.settings.substep = control_step;
            Ok(())
        }
        m => Err(InputError::at(
            &oi.loc,
            Some("integration_method"),
            format!("`{m}` cannot be simulated: cpg-walk integrates with semi-explicit Euler (SemiExplicitEuler, SemiExplicitEuler2)"),
        )
        .into()),
    }
}

impl SimulationObjective {
    /// Loads the model and state files, parses the measures and registers the space.
    pub fn new(scenario: Scenario) -> Result<SimulationObjective> {
        let config = scenario.simulation()?.clone();
        let mcfg = &config.model;
        let mut model = plant::Model::from_file(&mcfg.model_file)?;
        // A Hyfydy model integrates with error control unless its scenario names an
        // integrator: SCONE's every Hyfydy configuration uses `error_control_integrator_psem
        // { accuracy = 0.01 }`, and the fixed 1 ms step's error (17.7 mm pelvis RMS over 1 s,
        // models/SOURCE.md) is large enough that gaits optimized with it walk by it.
        if config.model_key == "ModelHyfydy" {
            model.settings.integrator = plant::ERROR_CONTROL_DEFAULT;
        }
        model.apply_hfd_config(&config.engine)?;
        if let Some(oi) = &mcfg.opensim_integrator {
            set_opensim_integrator(&mut model, oi, mcfg.control_step)?;
        }
        let model_warnings: Vec<Warning> = osim_warnings(&model);
        // SCONE ignores state-file entries the model lacks (H0918 states on H0914), warning.
        let mut state_warnings = Vec::new();
        let base_state = match &mcfg.state_init_file {
            Some(f) => {
                let (s, w) = plant::read_init_state_lenient(&model, f)?;
                state_warnings = w;
                s
            }
            None => {
                let mut s = plant::State::zeros();
                for (i, d) in model.dofs.iter().enumerate() {
                    s.q[i] = d.default.unwrap_or(0.0);
                }
                for m in 0..model.num_muscles() {
                    s.muscles[m].activation = plant::init::DEFAULT_INITIAL_ACTIVATION;
                }
                s
            }
        };
        if let Some(d) = &mcfg.initial_load_dof {
            if model.dof_index(d).is_none() {
                return Err(InputError::at(
                    &config.loc,
                    Some("initial_load_dof"),
                    format!(
                        "unknown DOF `{d}` (model DOFs: {})",
                        model.dof_names().join(", ")
                    ),
                )
                .into());
            }
        }
        let info = neuro::ModelInfo {
            muscle_names: model.muscle_names(),
            dof_names: model.dof_names(),
            body_weight: model.body_weight(),
        };
        let measure_model = MeasureModel::from_plant(&model, config.max_duration);
        let measure = measures::parse(&config.measure, &measure_model)?;
        let (controller, perturbations) =
            crate::perturbation::split_composite(&config.controller, &model)?;
        let controller = inline_networks(&controller, &scenario.dir)?;
        let dt = mcfg.control_step;
        let mut obj = SimulationObjective {
            scenario,
            config,
            model,
            info,
            base_state,
            space: Vec::new(),
            measure_model,
            measure,
            controller,
            dt,
            perturbations,
            warnings: state_warnings.into_iter().map(Warning::new).collect(),
            compiled: optim::Compiled::default(),
            checked: Mutex::new(None),
            builds: AtomicUsize::new(0),
        };
        obj.warnings.extend(model_warnings);
        // Register the space: build everything once with an empty search point, recording
        // the requests so that every later build reads them by index.
        let mut sp = SearchPoint::new();
        let mut compiler = optim::Compiler::new(&mut sp);
        let (state, ctrl, _) = obj.build(&mut compiler)?;
        obj.compiled = compiler.finish();
        neuro::validate_delays(ctrl.as_ref(), obj.config.max_duration, obj.dt)?;
        obj.measure
            .check_cpg(neuro::cpg_of(ctrl.as_ref()).is_some())?;
        obj.warnings.extend(obj.load_fit_warning(&state));
        obj.space = sp.infos;
        Ok(obj)
    }

    /// Loads `path` (with `overrides`) as a simulation scenario.
    pub fn load(path: &Path, overrides: &[Override]) -> Result<SimulationObjective> {
        Self::new(Scenario::load_with(path, overrides)?)
    }

    /// Initial state, controller and excitation bounds for the search point `sp`.
    pub(crate) fn build(&self, sp: &mut dyn Params) -> Result<Built> {
        let mcfg = &self.config.model;
        let model = &self.model;
        let mut state = self.base_state;
        // ModelOpenSim4 reads no activations from the state file; its first equilibrium is
        // at `initial_equilibration_activation` (ModelOpenSim4::InitializeController).
        if let Some(a) = mcfg.opensim_startup_activation {
            for m in state.muscles.iter_mut().take(model.num_muscles()) {
                m.activation = a;
            }
        }
        // 1. Initial-state offsets (SCONE: `<state>.offset`, positions then velocities).
        if let Some(spec) = &mcfg.initial_state_offset {
            for name in plant::state_names(model) {
                if !matches_any(&mcfg.initial_state_offset_include, &name)
                    || matches_any(&mcfg.initial_state_offset_exclude, &name)
                {
                    continue;
                }
                let pname = if mcfg.initial_state_offset_symmetric {
                    symmetric_state_name(&name)
                } else {
                    name.clone()
                };
                let off = sp.get(&format!("{pname}.offset"), spec).map_err(|e| {
                    InputError::at(&self.config.loc, Some("initial_state_offset"), e)
                })?;
                plant::add_state_offset(model, &mut state, &name, off).map_err(Error::input)?;
            }
        }
        let bounds = match &mcfg.min_muscle_activation {
            Some(s) => Some((
                sp.get("min_muscle_activation", s).map_err(Error::input)?,
                mcfg.max_muscle_activation,
            )),
            None => None,
        };
        // 2. Controller parameters.
        self.builds.fetch_add(1, Ordering::Relaxed);
        let ctrl = neuro::build_controller(&self.controller, &self.info, sp)?;
        // 3. Initial load (height fit), then muscle equilibrium at the final pose.
        if mcfg.initial_load > 0.0 {
            let dof = model
                .dof_index(mcfg.initial_load_dof.as_deref().unwrap_or("pelvis_ty"))
                .unwrap_or(model.root_dofs.ty);
            let _fit = plant::fit_initial_load(
                model,
                &mut state,
                dof,
                mcfg.initial_load,
                mcfg.initial_load_accuracy,
            );
        }
        plant::equilibrate_muscles(model, &mut state);
        Ok((state, ctrl, bounds))
    }

    /// A warning when the initial-load fit at the parameter means did not converge (SCONE
    /// then keeps the original height and warns).
    fn load_fit_warning(&self, state: &plant::State) -> Option<Warning> {
        let load = self.config.model.initial_load;
        if load <= 0.0 || self.model.contacts.is_empty() {
            return None;
        }
        let f = plant::init::total_contact_force(&self.model, state).norm();
        let target = load * self.model.body_weight();
        ((f - target).abs() > self.config.model.initial_load_accuracy * target).then(|| {
            Warning::at(
                &self.config.loc,
                None,
                format!(
                    "initial_load = {load}: contact force {f:.1} N instead of {target:.1} N (fit did not converge)"
                ),
            )
        })
    }

    /// The search point with `values` (one per [`SimulationObjective::space`] entry).
    pub fn point(&self, values: &[f64]) -> SearchPoint {
        SearchPoint::with_values(self.space.clone(), values.to_vec())
    }

    /// The space's means (the point SCONE's scenario evaluates by default).
    pub fn means(&self) -> Vec<f64> {
        self.space.iter().map(|p| p.mean).collect()
    }

    /// The point of a `.par`'s value column (names missing from the file keep the scenario
    /// mean, SCONE §5.2), and the file's names that the space does not have.
    /// The point a `.par` evaluates, by SCONE's matching rules made loud
    /// ([`optim::ParFile::match_space`]): no matching name is an error, unknown names and
    /// out-of-bounds values are warnings with their `.par` lines. When the point cannot be
    /// built (a value the controller rejects, a delay longer than the run) the error names
    /// the `.par` line of the value that causes it.
    pub fn point_from_par_checked(&self, par: &Path) -> Result<(Vec<f64>, Vec<Warning>)> {
        let pf = crate::par::read_par(par)?;
        let m = pf
            .match_space(&self.space)
            .map_err(crate::error::par_input)?;
        let warnings = m
            .warnings
            .iter()
            .map(|w| Warning::new(w.to_string()))
            .collect();
        if let Err(e) = self.check_point(&m.values) {
            // Which value does it? Each one alone on top of the means.
            let means = self.means();
            for (i, line) in m.lines.iter().enumerate() {
                let Some(line) = line else { continue };
                if m.values[i] == means[i] {
                    continue;
                }
                let mut x = means.clone();
                x[i] = m.values[i];
                if self.check_point(&x).is_err() {
                    return Err(Error::input(format!(
                        "{}:{line}: `{}` = {}: {e}",
                        pf.file(),
                        self.space[i].name,
                        m.values[i]
                    )));
                }
            }
            return Err(Error::input(format!("{}: {e}", pf.file())));
        }
        Ok((m.values, warnings))
    }

    /// Builds the initial state and controller at `values` and checks their delays
    /// against the run, without simulating. The build is kept for the next evaluation of
    /// the same values ([`SimulationObjective::build_for_run`]).
    pub fn check_point(&self, values: &[f64]) -> Result<()> {
        let built = self.build_at(values)?;
        neuro::validate_delays(built.1.as_ref(), self.config.max_duration, self.dt)?;
        *self.checked.lock().unwrap_or_else(|e| e.into_inner()) = Some((values.to_vec(), built));
        Ok(())
    }

    /// The build at `values` (one per [`SimulationObjective::space`] entry), from the
    /// requests compiled at load.
    pub(crate) fn build_at(&self, values: &[f64]) -> Result<Built> {
        if self.compiled.space().len() == self.space.len() {
            self.build(&mut self.compiled.at(values))
        } else {
            // The public space was changed after load: by name, as before.
            self.build(&mut self.point(values))
        }
    }

    /// The build an evaluation of `values` runs: the one [`SimulationObjective::check_point`]
    /// just made for the same values (bit for bit), else a new one.
    pub(crate) fn build_for_run(&self, values: &[f64]) -> Result<Built> {
        let same = |v: &[f64]| {
            v.len() == values.len()
                && v.iter()
                    .zip(values)
                    .all(|(a, b)| a.to_bits() == b.to_bits())
        };
        let kept = {
            let mut c = self.checked.lock().unwrap_or_else(|e| e.into_inner());
            match c.as_ref() {
                Some((v, _)) if same(v) => c.take().map(|(_, b)| b),
                _ => None,
            }
        };
        match kept {
            Some(b) => Ok(b),
            None => self.build_at(values),
        }
    }

    pub fn point_from_par(&self, par: &Path) -> Result<(Vec<f64>, Vec<String>)> {
        let pf = crate::par::read_par(par)?;
        let unknown = pf
            .entries
            .iter()
            .filter(|e| !self.space.iter().any(|p| p.name == e.name))
            .map(|e| e.name.clone())
            .collect();
        Ok((pf.values_for(&self.space), unknown))
    }

    /// The objective of `scenario` at the values of `par`: what replay, trace and render
    /// re-simulate. The warnings are the scenario's, the objective's and one per `.par` name
    /// the scenario does not have (those are skipped).
    pub fn with_par(scenario: Scenario, par: &Path) -> Result<ParPoint> {
        let mut warnings = scenario.warnings.clone();
        let objective = SimulationObjective::new(scenario)?;
        warnings.extend(objective.warnings.iter().cloned());
        // The matching rules: no matching name is an error, unknown names and
        // out-of-bounds values are warnings with their lines, an unusable value is an error
        // at its `.par` line.
        let (values, par_warnings) = objective.point_from_par_checked(par)?;
        warnings.extend(par_warnings);
        Ok(ParPoint {
            objective,
            values,
            warnings,
        })
    }

    /// The objective of `scenario` at its initial point: what SCONE evaluates for a
    /// scenario without a `.par` (scone-core `opt_tools.cpp` `EvaluateScenario`:
    /// `SearchPoint( mo->info() )` after the optimizer's constructor imported `init_file`
    /// and every `init { file … }`, `Optimizer.cpp`). Each parameter is its mean after
    /// [`apply_inits`]: an init file's **mean** column unless `use_init_file_best_as_mean = 1`
    /// / `init { use_best_as_mean = 1 }` (then its value column); a `locked` init or a std-0
    /// line gives the value column; names in no file keep the scenario's own mean.
    pub fn at_initial_point(scenario: Scenario) -> Result<ParPoint> {
        let mut warnings = scenario.warnings.clone();
        let objective = SimulationObjective::new(scenario)?;
        warnings.extend(objective.warnings.iter().cloned());
        let mut space = objective.space.clone();
        warnings.extend(apply_inits(
            &mut space,
            &objective.scenario.optimizer.inits,
        )?);
        let values: Vec<f64> = space.iter().map(|p| p.mean).collect();
        objective.check_point(&values)?;
        Ok(ParPoint {
            objective,
            values,
            warnings,
        })
    }

    /// Simulated time limit [s].
    pub fn max_duration(&self) -> f64 {
        self.config.max_duration
    }

    /// How many controllers this objective has built (at load and for its evaluations).
    pub fn controller_builds(&self) -> usize {
        self.builds.load(Ordering::Relaxed)
    }
}

/// The parameter name of a state shared between sides (`initial_state_offset_symmetric`):
/// the side suffix dropped, before the velocity suffix `_u` (`hip_flexion_r_u` → `hip_flexion_u`).
fn symmetric_state_name(s: &str) -> String {
    match s.strip_suffix("_u") {
        Some(b) if Side::of_suffix(b).is_some() => format!("{}_u", Side::strip(b)),
        _ => Side::strip(s).to_string(),
    }
}

/// Replaces every `network = path` of a `CpgController` in `node` by the file's `Network`
/// block, so that the file is read once, not per evaluation. A file that cannot be found
/// is left to the CPG builder (which names it in its error).
pub(crate) fn inline_networks(node: &Node, scenario_dir: &Path) -> Result<Node> {
    let mut out = node.clone();
    inline_in(&mut out, scenario_dir)?;
    Ok(out)
}

fn inline_in(node: &mut Node, dir: &Path) -> Result<()> {
    if node.key == "CpgController" && node.get("Network").is_none() {
        if let Some(i) = node.children.iter().position(|c| c.key == "network") {
            let p = &node.children[i];
            let text = p.text()?;
            if let Some(path) = paths::find(p, text, dir) {
                let root = zml::parse_file(&path)?;
                let net = root.get("Network").cloned().ok_or_else(|| {
                    root.error(format!(
                        "`{}` holds no `Network {{ … }}` block",
                        path.display()
                    ))
                })?;
                node.children[i] = net;
            }
        }
    }
    for c in node.children.iter_mut() {
        inline_in(c, dir)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny() -> SimulationObjective {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/tiny-gh2010.scone");
        SimulationObjective::load(&p, &[]).unwrap()
    }

    #[test]
    fn parameter_space_in_scone_order() {
        let o = tiny();
        let names: Vec<&str> = o.space.iter().map(|p| p.name.as_str()).collect();
        // §5.5: 7 state offsets in DOF order, then the controller (GH2010M18: 32).
        assert_eq!(
            &names[..8],
            [
                "pelvis_tilt.offset",
                "hip_flexion_r.offset",
                "knee_angle_r.offset",
                "ankle_angle_r.offset",
                "hip_flexion_l.offset",
                "knee_angle_l.offset",
                "ankle_angle_l.offset",
                "stance_load_threshold",
            ]
        );
        assert_eq!(o.space.len(), 39);
        let off = &o.space[0];
        assert_eq!(
            (off.mean, off.std, off.min, off.max),
            (0.0, 0.01, -0.5, 0.5)
        );
        let legs = [0, 1].map(|l| o.model.leg_length(l));
        assert!(legs.iter().all(|&l| l > 0.7 && l < 1.0), "{legs:?}");
    }

    #[test]
    fn evaluation_is_deterministic_and_terms_add_up() {
        let o = tiny();
        let m = o.means();
        let a = o.evaluate(&m).unwrap();
        let b = o.evaluate(&m).unwrap();
        assert_eq!(a, b);
        let sum: f64 = a.terms.iter().map(|t| t.weighted).sum();
        assert!((sum - a.fitness).abs() < 1e-12);
        assert!(a.summary.duration_s > 0.0 && a.summary.duration_s <= 0.3 + 1e-9);
        // An offset changes the initial pose and so the result.
        let mut m2 = m.clone();
        m2[0] = 0.05;
        assert_ne!(o.evaluate(&m2).unwrap().fitness, a.fitness);
    }

    #[test]
    fn symmetric_offsets_share_one_name_per_state() {
        assert_eq!(symmetric_state_name("hip_flexion_r"), "hip_flexion");
        assert_eq!(symmetric_state_name("hip_flexion_l_u"), "hip_flexion_u");
        assert_eq!(symmetric_state_name("pelvis_tilt_u"), "pelvis_tilt_u");
        assert_eq!(symmetric_state_name("pelvis_tx"), "pelvis_tx");
    }

    /// What `replay` does (the objective at a `.par` or at its initial point, then the
    /// simulation with the CPG report): the controller is built once at load and once for
    /// the evaluation.
    #[test]
    fn a_replay_builds_its_controller_once() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let short = [Override::parse("CmaOptimizer.SimulationObjective.max_duration=0.2").unwrap()];
        let rule = neuro::ValidityRule::default();
        let cpg = Scenario::load_with(&root.join("models/cpg-ubg-h0918v3.scone"), &short).unwrap();
        let p = SimulationObjective::at_initial_point(cpg).unwrap();
        assert_eq!(
            p.objective.controller_builds(),
            2,
            "load and the point's check"
        );
        let (_, report) = p.objective.cpg_report(&p.values, &rule, None).unwrap();
        assert!(report.is_some(), "a CPG controller");
        assert_eq!(p.objective.controller_builds(), 2, "builds per replay");
        // Every request of a build is answered from the table compiled at load.
        let o = &p.objective;
        let mut point = o.compiled.at(&p.values);
        o.build(&mut point).unwrap();
        assert!(point.on_table(), "no request left the compiled table");
        assert_eq!(point.answered(), o.compiled.len());
        assert!(o.compiled.len() >= o.space.len() && !o.space.is_empty());
        let gh = Scenario::load_with(&root.join("models/gh2010-h0918v3.scone"), &short).unwrap();
        let p = SimulationObjective::with_par(gh, &root.join("models/gh2010-h0918v3.par")).unwrap();
        p.objective.cpg_report(&p.values, &rule, None).unwrap();
        assert_eq!(p.objective.controller_builds(), 2, "builds per replay");
    }

    #[test]
    fn network_file_is_inlined_once() {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/cpg-ubg-h0918v3.scone");
        let o = SimulationObjective::load(&p, &[]).unwrap();
        let mut found = false;
        fn walk(n: &Node, found: &mut bool) {
            if n.key == "CpgController" {
                assert!(n.get("network").is_none() && n.get("Network").is_some());
                *found = true;
            }
            n.children.iter().for_each(|c| walk(c, found));
        }
        walk(&o.controller, &mut found);
        assert!(found);
        assert!(o.space.iter().any(|p| p.name.ends_with(".s0")));
    }
}
