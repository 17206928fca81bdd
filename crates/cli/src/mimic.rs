//! The mimic objective of the study's first optimization step (§3.7.2, Fig. 3): the CPG
//! is fitted to the excitations a reflex controller produces over a reflex gait.
//!
//! Scenario syntax (inside `CmaOptimizer`, instead of a `SimulationObjective`):
//! ```text
//! MimicObjective {
//!     reference_scenario = ../gh2010-h0918v3.scone   # reflex gait scenario (SimulationObjective)
//!     reference_par = ../gh2010-h0918v3.par          # its parameters (value column)
//!     duration = 10              # [s] of reference gait recorded (replaces its max_duration)
//!     fit_from = 2               # [s] frames before this entrain the CPG but are not fitted
//!     reference_frequency = 0.79 # [Hz] stride frequency f_ref; default: half the reference
//!                                #      gait's measured step frequency
//!     frequency_weight = 1       # [1/Hz] weight of |f − f_ref| in the cost
//!     initial_contact_weight = 100     # [-] HAM/VAS squared-error factor at initial contact
//!     initial_contact_duration = 0.1   # [s] length of the initial-contact window
//!     bounded = 1                # keep the fitted weights inside their specs' bounds
//!     CpgController { network = ../networks/ubg.zml  free = mimic }
//! }
//! ```
//!
//! The reference gait is simulated **once** when the objective is built: per control step
//! k the sensor snapshot `neuro::Sensors` at t_k and the reflex controller's (clamped)
//! excitations computed from it are recorded. Each CMA-ES candidate then only builds the
//! CPG controller from its parameters (the `free` set of the block, e.g. 37 for UBG and 59
//! for TLU with `free = mimic`) and calls [`neuro::mimic::fit`] on the recording: the
//! fitness is the fit's cost (weighted RMSE + frequency penalty). No plant simulation per
//! candidate, so an evaluation is deterministic and cheap.
//!
//! [`MimicObjective::weight_entries`] gives the least-squares weights of a point as `.par`
//! entries (value = mean = weight, std = the weight's std in the same block built with
//! `free = full`), which `optimize` appends to every best `.par` it writes: the full step
//! starts from such a file with `init { file = ubg-mimic.par use_best_as_mean = 1 }`.

use crate::error::CliError;
use crate::objective::{fill_sensors, Frame, Objective, Observer, Summary};
use crate::scenario::{without, OptimizerConfig, Scenario};
use optim::{ParEntry, ParInfo, SearchPoint};
use serde::Deserialize;
use std::path::{Path, PathBuf};
use zml::Node;

/// The objective block's key.
pub const KEY: &str = "MimicObjective";

/// The block's scalar settings (the `CpgController` child is kept as a node).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct MimicConfig {
    reference_scenario: String,
    reference_par: String,
    /// [s]
    duration: f64,
    /// [s]
    #[serde(default)]
    fit_from: f64,
    /// [Hz]
    reference_frequency: Option<f64>,
    /// [1/Hz]
    frequency_weight: Option<f64>,
    /// [-]
    initial_contact_weight: Option<f64>,
    /// [s]
    initial_contact_duration: Option<f64>,
    bounded: Option<bool>,
    name: Option<String>,
}

/// A mimic objective ready to score points of its parameter space.
pub struct MimicObjective {
    /// The `CpgController` block.
    pub cpg_node: Node,
    /// Model facts the CPG is built against (from the reference scenario's model).
    pub info: neuro::ModelInfo,
    /// The optimized parameters (the block's `free` set), in creation order.
    pub space: Vec<ParInfo>,
    /// Every parameter of the block as `free = full` registers it (for the weights' stds).
    pub full_space: Vec<ParInfo>,
    /// Sensor snapshot of each recorded control step (times strictly increasing).
    pub frames: Vec<neuro::Sensors>,
    /// The reference excitation of each muscle at each recorded step [-].
    pub targets: Vec<Vec<f64>>,
    /// Fit settings (reference frequency resolved).
    pub settings: neuro::MimicSettings,
    /// Gait summary of the recorded reference simulation.
    pub reference: Summary,
}

/// Whether a scenario tree's optimizer holds a [`KEY`] block.
pub fn is_mimic(root: &Node) -> bool {
    root.children
        .iter()
        .filter(|c| c.key.ends_with("Optimizer"))
        .any(|o| o.children.iter().any(|c| c.key == KEY))
}

fn bad(e: impl std::fmt::Display) -> CliError {
    CliError::bad_input(e.to_string())
}

/// `rel` written in `node`'s file, as an absolute path (resolved against that file's
/// folder, else `dir`). The file must exist.
fn absolute(node: &Node, rel: &str, dir: &Path) -> Result<PathBuf, CliError> {
    let p = Path::new(rel);
    let cands: Vec<PathBuf> = if p.is_absolute() {
        vec![p.to_path_buf()]
    } else {
        let own = node.loc.file.parent().map(|d| d.join(p));
        own.into_iter().chain([dir.join(p)]).collect()
    };
    cands
        .iter()
        .find(|c| c.is_file())
        .and_then(|c| std::fs::canonicalize(c).ok())
        .ok_or_else(|| bad(node.error(format!("`{rel}`: no such file"))))
}

/// Loads a mimic scenario from its file.
pub fn load(path: &Path) -> Result<(Scenario, MimicObjective), CliError> {
    let root = zml::parse_file(path).map_err(bad)?;
    from_root(path, root)
}

/// Builds the mimic scenario from its parsed tree: the returned [`Scenario`] carries the
/// optimizer settings and the tree (with the reference paths made absolute, so that the
/// copy `optimize` writes to its results folder resumes anywhere); its `objective` is the
/// reference scenario's (the model the CPG is built against).
pub fn from_root(path: &Path, mut root: Node) -> Result<(Scenario, MimicObjective), CliError> {
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let opt_i = root
        .children
        .iter()
        .position(|c| c.key == "CmaOptimizer")
        .ok_or_else(|| bad(root.error("no `CmaOptimizer { … }` block")))?;
    if let Some(other) = root.children.iter().find(|c| c.key != "CmaOptimizer") {
        return Err(bad(
            other.error("unknown top-level key (expected `CmaOptimizer`)")
        ));
    }
    let opt = &mut root.children[opt_i];
    let mimics: Vec<usize> = (0..opt.children.len())
        .filter(|&i| opt.children[i].key.ends_with("Objective"))
        .collect();
    let mi = match mimics.as_slice() {
        [one] if opt.children[*one].key == KEY => *one,
        [one] => return Err(bad(opt.children[*one].error(format!("expected `{KEY}`")))),
        [] => return Err(bad(opt.error(format!("no `{KEY} {{ … }}` block")))),
        [_, second, ..] => {
            return Err(bad(
                opt.children[*second].error("more than one objective block")
            ))
        }
    };
    // Reference paths → absolute, in the tree itself.
    for key in ["reference_scenario", "reference_par"] {
        let node = opt.children[mi].req(key).map_err(bad)?.clone();
        let abs = absolute(&node, node.text().map_err(bad)?, &dir)?;
        let n = opt.children[mi]
            .children
            .iter_mut()
            .find(|c| c.key == key)
            .expect("checked above");
        n.value = Some(abs.display().to_string());
    }
    let opt = &root.children[opt_i];
    let mnode = &opt.children[mi];
    let optimizer: OptimizerConfig =
        zml::from_node(&without(opt, |k| k.ends_with("Objective"))).map_err(bad)?;
    let cfg: MimicConfig =
        zml::from_node(&without(mnode, |k| k == "CpgController")).map_err(bad)?;
    let _ = &cfg.name;
    let cpgs: Vec<&Node> = mnode
        .children
        .iter()
        .filter(|c| c.key == "CpgController")
        .collect();
    let cpg_node = match cpgs.as_slice() {
        [one] => (*one).clone(),
        [] => return Err(bad(mnode.error("needs a `CpgController { … }` block"))),
        [_, second, ..] => return Err(bad(second.error("more than one CpgController"))),
    };
    let field_err = |k: &str, m: &str| bad(zml::Error::at(&mnode.loc, Some(k), m));
    if !(cfg.duration.is_finite() && cfg.duration > 0.0) {
        return Err(field_err("duration", "must be > 0 [s]"));
    }
    if !(cfg.fit_from.is_finite() && cfg.fit_from >= 0.0 && cfg.fit_from < cfg.duration) {
        return Err(field_err("fit_from", "must be in [0, duration) [s]"));
    }
    let ref_path = PathBuf::from(&cfg.reference_scenario);
    let mut ref_scn = Scenario::load(&ref_path)?;
    if matches!(
        ref_scn.objective.controller.key.as_str(),
        "CpgController" | "SwitchController"
    ) {
        return Err(field_err(
            "reference_scenario",
            "the reference must be driven by a reflex controller",
        ));
    }
    ref_scn.objective.max_duration = cfg.duration;
    let ref_obj = Objective::new(ref_scn.clone())?;
    let par = crate::optimize::read_par(Path::new(&cfg.reference_par))?;
    let values = par.values_for(&ref_obj.space);
    let mut rec = Recorder {
        model: &ref_obj.model,
        leg_length: ref_obj.leg_length,
        sensors: neuro::Sensors::new(&ref_obj.info),
        frames: Vec::new(),
        excitations: Vec::new(),
    };
    let ev = ref_obj.simulate(&values, Some(&mut rec))?;
    if ev.summary.fell || ev.summary.duration_s < cfg.duration - 1e-9 {
        return Err(field_err(
            "reference_scenario",
            &format!(
                "the reference gait falls at {:.2} s, before duration = {} s",
                ev.summary.duration_s, cfg.duration
            ),
        ));
    }
    // Observer frame j: sensors at t_{j+1}, excitations computed at t_j. Pair the sensors
    // of step k with the excitations computed from them (in frame k + 1).
    let n = rec.frames.len();
    let frames: Vec<neuro::Sensors> = rec.frames.drain(..n.saturating_sub(1)).collect();
    let targets: Vec<Vec<f64>> = rec.excitations.drain(1..).collect();
    let defaults = neuro::MimicSettings::default();
    let reference_frequency = match cfg.reference_frequency {
        Some(f) if f.is_finite() && f > 0.0 => f,
        Some(_) => return Err(field_err("reference_frequency", "must be > 0 [Hz]")),
        None if ev.summary.step_frequency_hz > 0.0 => 0.5 * ev.summary.step_frequency_hz,
        None => {
            return Err(field_err(
                "reference_frequency",
                "the reference gait has no steps to measure it from; give it",
            ))
        }
    };
    let settings = neuro::MimicSettings {
        reference_frequency,
        frequency_weight: cfg.frequency_weight.unwrap_or(defaults.frequency_weight),
        initial_contact_weight: cfg
            .initial_contact_weight
            .unwrap_or(defaults.initial_contact_weight),
        initial_contact_duration: cfg
            .initial_contact_duration
            .unwrap_or(defaults.initial_contact_duration),
        fit_from: cfg.fit_from,
        bounded: cfg.bounded.unwrap_or(defaults.bounded),
        ..defaults
    };
    let mut sp = SearchPoint::new();
    neuro::CpgController::build(&cpg_node, &ref_obj.info, &mut sp).map_err(bad)?;
    let space = sp.infos;
    let mut full = cpg_node.clone();
    full.children.retain(|c| c.key != "free");
    let mut sp = SearchPoint::new();
    neuro::CpgController::build(&full, &ref_obj.info, &mut sp).map_err(bad)?;
    let obj = MimicObjective {
        cpg_node,
        info: ref_obj.info.clone(),
        space,
        full_space: sp.infos,
        frames,
        targets,
        settings,
        reference: ev.summary,
    };
    // A structural problem (e.g. a target/muscle mismatch) shows at the means already.
    obj.fit(&obj.means())?;
    let scn = Scenario {
        path: path.to_path_buf(),
        dir,
        root: root.clone(),
        optimizer_key: "CmaOptimizer".into(),
        optimizer,
        objective: ref_scn.objective,
        warnings: ref_scn.warnings,
    };
    Ok((scn, obj))
}

struct Recorder<'a> {
    model: &'a plant::Model,
    leg_length: [f64; 2],
    sensors: neuro::Sensors,
    frames: Vec<neuro::Sensors>,
    excitations: Vec<Vec<f64>>,
}

impl Observer for Recorder<'_> {
    fn frame(&mut self, f: &Frame) -> Result<(), CliError> {
        fill_sensors(
            self.model,
            &self.leg_length,
            f.state,
            f.data,
            &mut self.sensors,
        );
        self.frames.push(self.sensors.clone());
        self.excitations.push(f.excitations.total.clone());
        Ok(())
    }
}

impl MimicObjective {
    /// The space's means.
    pub fn means(&self) -> Vec<f64> {
        self.space.iter().map(|p| p.mean).collect()
    }

    /// The CPG controller of a point (one value per [`MimicObjective::space`] entry).
    pub fn controller(&self, values: &[f64]) -> Result<neuro::CpgController, CliError> {
        if values.len() != self.space.len() {
            return Err(CliError::bad_input(format!(
                "mimic: {} values for {} parameters",
                values.len(),
                self.space.len()
            )));
        }
        let mut sp = SearchPoint::with_values(self.space.clone(), values.to_vec());
        neuro::CpgController::build(&self.cpg_node, &self.info, &mut sp).map_err(bad)
    }

    /// The least-squares fit of a point (§3.7.2).
    pub fn fit(&self, values: &[f64]) -> Result<neuro::MimicFit, CliError> {
        let mut cpg = self.controller(values)?;
        neuro::mimic::fit(&mut cpg, &self.frames, &self.targets, &self.settings)
            .map_err(CliError::runtime)
    }

    /// The fitness of a point: the fit's cost (f64::MAX when not finite).
    pub fn evaluate(&self, values: &[f64]) -> Result<f64, CliError> {
        let c = self.fit(values)?.cost;
        Ok(if c.is_finite() { c } else { f64::MAX })
    }

    /// The fitted weights of a point as `.par` entries: value = mean = weight, std = the
    /// weight's std when the block is built with `free = full` (so that a full-step `init`
    /// leaves them free; a weight without such a std gets 0.1·max(|w|, 0.1)).
    pub fn weight_entries(&self, values: &[f64]) -> Result<Vec<ParEntry>, CliError> {
        let fit = self.fit(values)?;
        Ok(fit
            .weights
            .iter()
            .filter(|(n, _)| !self.space.iter().any(|p| &p.name == n))
            .map(|(n, w)| {
                let std = self
                    .full_space
                    .iter()
                    .find(|p| &p.name == n)
                    .map(|p| p.std)
                    .filter(|s| *s > 0.0)
                    .unwrap_or(0.1 * w.abs().max(0.1));
                ParEntry {
                    name: n.clone(),
                    value: *w,
                    mean: *w,
                    std,
                }
            })
            .collect())
    }
}
