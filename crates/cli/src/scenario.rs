//! SCONE scenario files (`.scone`): `CmaOptimizer { … SimulationObjective { Model… { … }
//! <Controller> <Measure> } }` (`docs/scone-semantics.md` §1, §4, §5.1).
//!
//! Config structs are plain serde types read with [`zml::from_node`] and
//! `deny_unknown_fields`; component blocks (model, controller, measure) are picked out by
//! their key first. Hyfydy-only keys give one warning each and are otherwise ignored.
//! Paths are relative to the scenario file.

use crate::error::CliError;
use serde::Deserialize;
use std::path::{Path, PathBuf};
use zml::Node;

/// `init { file std_factor … }` in a CmaOptimizer (SCONE core; §4.1).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct InitConfig {
    /// `.par` file, relative to the scenario.
    pub file: String,
    /// Factor on the file's std column (or on |mean| when `use_std` is off) [-].
    #[serde(default = "one")]
    pub std_factor: f64,
    /// Offset added to the std [parameter unit].
    #[serde(default)]
    pub std_offset: f64,
    /// Use the file's std column.
    #[serde(default = "yes")]
    pub use_std: bool,
    /// Factor on the imported mean [-].
    #[serde(default = "one")]
    pub value_factor: f64,
    /// Offset on the imported mean [parameter unit].
    #[serde(default)]
    pub value_offset: f64,
    /// Take the value column (best of its generation) as the new mean.
    #[serde(default)]
    pub use_best_as_mean: bool,
    /// Lock every imported parameter at its value column.
    #[serde(default)]
    pub locked: bool,
    /// Only names matching these `;`-separated wildcards (default `*`).
    #[serde(default)]
    pub include: Option<String>,
    /// Skip names matching these `;`-separated wildcards.
    #[serde(default)]
    pub exclude: Option<String>,
}

fn one() -> f64 {
    1.0
}
fn yes() -> bool {
    true
}

/// The `CmaOptimizer` block's own settings (§4.2–4.4).
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OptimizerConfig {
    /// Population size; < 2 or absent means 4 + ⌊3 ln N⌋.
    pub lambda: Option<usize>,
    /// Read by SCONE and ignored (μ = ⌊λ/2⌋).
    pub mu: Option<f64>,
    /// Read by SCONE and overwritten by the RMS of the parameter stds.
    pub sigma: Option<f64>,
    /// Random seed (SCONE `random_seed`, default 123).
    pub random_seed: Option<u64>,
    /// Alias of `random_seed`.
    pub seed: Option<u64>,
    /// Stop after this many generations (default 100000).
    pub max_generations: Option<u64>,
    /// Stop when the relative progress over the window drops below this (default 1e-5).
    pub min_progress: Option<f64>,
    /// Generations before `min_progress` is tested (default = window_size).
    pub min_progress_samples: Option<u64>,
    /// Progress window [generations] (default 500).
    pub window_size: Option<u64>,
    /// Stop when a generation's fitness spread is below this (default 1e-6).
    pub flat_fitness_epsilon: Option<f64>,
    /// Stop when the best fitness reaches this.
    pub target_fitness: Option<f64>,
    /// Failed evaluations tolerated per run (default 0).
    pub max_errors: Option<i64>,
    /// Repeatable init blocks.
    #[serde(default)]
    pub init: Vec<InitConfig>,
    /// Old-style init file.
    pub init_file: Option<String>,
    pub use_init_file: Option<bool>,
    pub use_init_file_std: Option<bool>,
    pub init_file_std_factor: Option<f64>,
    pub init_file_std_offset: Option<f64>,
    pub use_init_file_best_as_mean: Option<bool>,
    /// Output-folder naming (accepted; the folder is given by `--out`).
    pub signature_prefix: Option<String>,
    pub signature_postfix: Option<String>,
    /// Deprecated per-optimizer thread count (use `--threads`).
    pub max_threads: Option<i64>,
    /// Std factor for `~x` parameters.
    pub auto_std_factor: Option<f64>,
    pub auto_std_offset: Option<f64>,
    pub auto_std_minimum: Option<f64>,
}

/// The model block (`ModelHyfydy`, `ModelOpenSim4`, `Model`, …).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// `.hfd` model file, relative to the scenario.
    pub model_file: String,
    /// SCONE `.zml` state file (`values`, `velocities`, `activations`).
    pub state_init_file: Option<String>,
    /// Offset parameter spec for every included initial state, e.g. `0~0.01<-0.5,0.5>`.
    pub initial_state_offset: Option<String>,
    /// `;`-separated wildcard patterns of states that get no offset.
    pub initial_state_offset_exclude: Option<String>,
    /// `;`-separated wildcard patterns of states that get an offset (default `*`).
    pub initial_state_offset_include: Option<String>,
    /// Share one offset between sides.
    #[serde(default)]
    pub initial_state_offset_symmetric: bool,
    /// Contact force to fit at the start, as a fraction of body weight [-] (default 0.2).
    pub initial_load: Option<f64>,
    /// DOF moved for `initial_load` (default `pelvis_ty`).
    pub initial_load_dof: Option<String>,
    /// Controller/measure step [s] (default 0.001).
    pub fixed_control_step_size: Option<f64>,
    /// Max integration step [s] (accepted; plant uses its own fixed substeps).
    pub max_integration_step_size: Option<f64>,
    /// Excitation bounds [-] (defaults 0.01 / 1).
    pub min_muscle_activation: Option<String>,
    pub max_muscle_activation: Option<f64>,
    /// Sensor delay scaling (default 1).
    pub sensor_delay_scaling_factor: Option<String>,
    pub signature_postfix: Option<String>,
    pub signature_prefix: Option<String>,
}

/// Hyfydy model keys that set our engine too: passed to `plant::Model::apply_hfd_config`
/// (activation dynamics, muscle force model, friction law, activation rates).
pub const ENGINE_MAPPED_MODEL_KEYS: &[&str] = &[
    "use_opensim_activation_dynamics",
    "composite_force",
    "muscle_force_m2012fast",
    "muscle_force_gh2010",
    "contact_force_hunt_crossley",
    "contact_force_hunt_crossley_sb",
    "muscle_activation",
];

/// Model keys that only mean something to Hyfydy/OpenSim; warned about once and ignored.
/// (`zero_velocity_equilibration`: our fiber equilibration always assumes zero velocity.)
pub const ENGINE_ONLY_MODEL_KEYS: &[&str] = &[
    "zero_velocity_equilibration",
    "initialize_activations_from_controller",
    "error_control_integrator_pse",
    "error_control_integrator_psem",
    "planar_joint_force_pnld",
    "simple_collision_detection",
    "integration_accuracy",
    "integration_method",
    "enable_external_forces",
    "use_fixed_control_step_size",
    "initial_equilibration_activation",
    "leg_upper_body",
    "leg_lower_body",
];

/// `SimulationObjective { max_duration … }` plus its component blocks.
#[derive(Clone, Debug)]
pub struct ObjectiveConfig {
    /// Simulated time limit [s] (default 1e12 in SCONE; we require it).
    pub max_duration: f64,
    pub model_key: String,
    pub model: ModelConfig,
    /// The model block's Hyfydy engine settings ([`ENGINE_MAPPED_MODEL_KEYS`]), applied to
    /// the loaded model with `plant::Model::apply_hfd_config`.
    pub engine: Node,
    /// The controller block, passed unchanged to `neuro`.
    pub controller: Node,
    /// The measure block.
    pub measure: Node,
    pub loc: zml::Loc,
}

#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct ObjectiveScalars {
    max_duration: Option<f64>,
    signature_postfix: Option<String>,
    signature_prefix: Option<String>,
    /// SCONE's objective-level auto std settings.
    auto_std_factor: Option<f64>,
    auto_std_offset: Option<f64>,
    auto_std_minimum: Option<f64>,
}

/// A parsed scenario.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// The scenario file.
    pub path: PathBuf,
    /// Its folder (base of relative paths).
    pub dir: PathBuf,
    /// The whole tree with includes inlined (written to results as `config.scone`).
    pub root: Node,
    pub optimizer_key: String,
    pub optimizer: OptimizerConfig,
    pub objective: ObjectiveConfig,
    /// One line per ignored engine-only key.
    pub warnings: Vec<String>,
}

fn is_model_key(k: &str) -> bool {
    k == "Model" || k.starts_with("Model")
}
fn is_controller_key(k: &str) -> bool {
    k.ends_with("Controller") || k == "Controllers"
}
fn is_measure_key(k: &str) -> bool {
    k.ends_with("Measure")
}

/// A copy of `node` without the children whose keys satisfy `drop`.
pub fn without(node: &Node, drop: impl Fn(&str) -> bool) -> Node {
    let mut n = node.clone();
    n.children.retain(|c| !drop(&c.key));
    n
}

fn bad(e: zml::Error) -> CliError {
    CliError::bad_input(e.to_string())
}

impl Scenario {
    /// Parses a scenario file.
    pub fn load(path: &Path) -> Result<Scenario, CliError> {
        let root = zml::parse_file(path).map_err(bad)?;
        Self::from_root(path, root)
    }

    /// Builds a scenario from an already parsed tree.
    pub fn from_root(path: &Path, root: Node) -> Result<Scenario, CliError> {
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let mut warnings = Vec::new();
        let opt_nodes: Vec<&Node> = root
            .children
            .iter()
            .filter(|c| c.key.ends_with("Optimizer"))
            .collect();
        let opt = match opt_nodes.as_slice() {
            [one] => *one,
            [] => {
                return Err(bad(
                    root.error("no optimizer block (`CmaOptimizer { … }`) in scenario")
                ))
            }
            [_, second, ..] => return Err(bad(second.error("more than one optimizer block"))),
        };
        if let Some(other) = root.children.iter().find(|c| !c.key.ends_with("Optimizer")) {
            return Err(bad(
                other.error("unknown top-level key (expected `CmaOptimizer`)")
            ));
        }
        if opt.key != "CmaOptimizer" {
            return Err(bad(opt.error("only `CmaOptimizer` is supported")));
        }
        let objective_node = opt
            .children
            .iter()
            .find(|c| c.key.ends_with("Objective"))
            .ok_or_else(|| bad(opt.error("no `SimulationObjective { … }` block")))?;
        if objective_node.key != "SimulationObjective" {
            return Err(bad(
                objective_node.error("only `SimulationObjective` is supported")
            ));
        }
        let optimizer: OptimizerConfig =
            zml::from_node(&without(opt, |k| k.ends_with("Objective"))).map_err(bad)?;
        if optimizer.max_threads.is_some() {
            warnings.push(format!(
                "{}: `max_threads` is deprecated and ignored (use --threads)",
                opt.get("max_threads")
                    .map(|n| n.loc.to_string())
                    .unwrap_or_default()
            ));
        }
        let objective = parse_objective(objective_node, &mut warnings)?;
        Ok(Scenario {
            path: path.to_path_buf(),
            dir,
            root: root.clone(),
            optimizer_key: opt.key.clone(),
            optimizer,
            objective,
            warnings,
        })
    }

    /// A path written in the scenario, resolved against the scenario's folder.
    pub fn resolve(&self, rel: &str) -> PathBuf {
        let p = Path::new(rel);
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.dir.join(p)
        }
    }

    /// The model file's path.
    pub fn model_path(&self) -> PathBuf {
        self.resolve(&self.objective.model.model_file)
    }

    /// Random seed: SCONE's `random_seed`, default 123.
    pub fn seed(&self) -> u64 {
        self.optimizer
            .random_seed
            .or(self.optimizer.seed)
            .unwrap_or(123)
    }

    /// The scenario with all includes inlined, as ZML text.
    pub fn to_zml(&self) -> String {
        self.root.to_zml()
    }

    /// The control step [s].
    pub fn control_step(&self) -> f64 {
        self.objective
            .model
            .fixed_control_step_size
            .unwrap_or(0.001)
    }
}

fn parse_objective(node: &Node, warnings: &mut Vec<String>) -> Result<ObjectiveConfig, CliError> {
    let models: Vec<&Node> = node
        .children
        .iter()
        .filter(|c| is_model_key(&c.key))
        .collect();
    let controllers: Vec<&Node> = node
        .children
        .iter()
        .filter(|c| is_controller_key(&c.key))
        .collect();
    let measures: Vec<&Node> = node
        .children
        .iter()
        .filter(|c| is_measure_key(&c.key))
        .collect();
    let one = |v: Vec<&Node>, what: &str| -> Result<Node, CliError> {
        match v.as_slice() {
            [one] => Ok((*one).clone()),
            [] => Err(bad(
                node.error(format!("no {what} block in `SimulationObjective`"))
            )),
            [_, second, ..] => Err(bad(second.error(format!("more than one {what} block")))),
        }
    };
    let model_node = one(models, "model (`ModelHyfydy { … }`)")?;
    let controller = one(controllers, "controller")?;
    let measure = one(measures, "measure")?;
    let scalars: ObjectiveScalars = zml::from_node(&without(node, |k| {
        is_model_key(k) || is_controller_key(k) || is_measure_key(k)
    }))
    .map_err(bad)?;
    let _ = (&scalars.signature_postfix, &scalars.signature_prefix);
    if scalars.auto_std_factor.is_some()
        || scalars.auto_std_offset.is_some()
        || scalars.auto_std_minimum.is_some()
    {
        warnings.push(format!(
            "{}: objective-level auto_std_* settings are not supported; defaults are used",
            node.loc
        ));
    }
    let max_duration = scalars.max_duration.ok_or_else(|| {
        bad(zml::Error::at(
            &node.loc,
            Some("max_duration"),
            "missing field in `SimulationObjective` block",
        ))
    })?;
    if max_duration <= 0.0 {
        return Err(bad(node
            .req("max_duration")
            .map_err(bad)?
            .error("must be > 0 [s]")));
    }
    if !matches!(
        model_node.key.as_str(),
        "ModelHyfydy" | "Model" | "ModelHfd"
    ) {
        warnings.push(format!(
            "{}: `{}` is simulated with the cpg-walk engine (as ModelHyfydy)",
            model_node.loc, model_node.key
        ));
    }
    for c in &model_node.children {
        if ENGINE_ONLY_MODEL_KEYS.contains(&c.key.as_str()) {
            warnings.push(format!(
                "{}: field `{}`: Hyfydy/OpenSim-only setting, ignored",
                c.loc, c.key
            ));
        }
    }
    let model: ModelConfig = zml::from_node(&without(&model_node, |k| {
        ENGINE_ONLY_MODEL_KEYS.contains(&k) || ENGINE_MAPPED_MODEL_KEYS.contains(&k)
    }))
    .map_err(bad)?;
    let engine = without(&model_node, |k| !ENGINE_MAPPED_MODEL_KEYS.contains(&k));
    if let Some(h) = model.fixed_control_step_size {
        if h <= 0.0 {
            return Err(bad(model_node
                .req("fixed_control_step_size")
                .map_err(bad)?
                .error("must be > 0 [s]")));
        }
    }
    Ok(ObjectiveConfig {
        max_duration,
        model_key: model_node.key.clone(),
        model,
        engine,
        controller,
        measure,
        loc: node.loc.clone(),
    })
}

/// The patterns of a `;`-separated wildcard list (blanks dropped).
pub fn patterns(list: &str) -> Vec<String> {
    list.split(';')
        .map(str::trim)
        .filter(|p| !p.is_empty())
        .map(String::from)
        .collect()
}

/// SCONE wildcard match (`*` any run, `?` one char) against any `;`-separated pattern.
pub fn matches_any(patterns: &str, name: &str) -> bool {
    self::patterns(patterns)
        .iter()
        .any(|p| optim::matches_pattern(p, name))
}

impl InitConfig {
    /// The import settings for [`optim::apply_par`].
    pub fn par_init(&self) -> optim::ParInit {
        let mut exclude = self.exclude.as_deref().map(patterns).unwrap_or_default();
        let include = self.include.as_deref().map(patterns).unwrap_or_default();
        if self.include.is_some() && include.is_empty() {
            // An include list without patterns matches no name (optim reads an empty
            // `include` as "all names").
            exclude = vec!["*".into()];
        }
        optim::ParInit {
            use_best_as_mean: self.use_best_as_mean,
            use_std: self.use_std,
            std_factor: self.std_factor,
            std_offset: self.std_offset,
            value_factor: self.value_factor,
            value_offset: self.value_offset,
            locked: self.locked,
            include,
            exclude,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn models_dir() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models")
    }

    #[test]
    fn wildcards() {
        assert!(matches_any("*_tx;*_ty;*_u", "pelvis_tx"));
        assert!(matches_any("*_tx;*_ty;*_u", "hip_flexion_r_u"));
        assert!(!matches_any("*_tx;*_ty;*_u", "hip_flexion_r"));
        assert!(matches_any("*", "x"));
        assert!(matches_any("h?p*", "hip_r"));
        assert!(!matches_any("", "x"));
        assert!(!matches_any(" ; ", "x"));
    }

    #[test]
    fn init_config_to_par_init() {
        let mut c = InitConfig {
            file: "x.par".into(),
            std_factor: 2.0,
            std_offset: 0.5,
            use_std: false,
            value_factor: 3.0,
            value_offset: 4.0,
            use_best_as_mean: true,
            locked: true,
            include: Some("a*; b".into()),
            exclude: None,
        };
        let i = c.par_init();
        assert_eq!(
            (
                i.std_factor,
                i.std_offset,
                i.use_std,
                i.value_factor,
                i.value_offset
            ),
            (2.0, 0.5, false, 3.0, 4.0)
        );
        assert!(i.use_best_as_mean && i.locked);
        assert_eq!(i.include, vec!["a*", "b"]);
        assert!(i.exclude.is_empty());
        c.include = Some(";".into());
        c.exclude = Some("q".into());
        let i = c.par_init();
        assert!(i.include.is_empty());
        assert_eq!(
            i.exclude,
            vec!["*"],
            "an empty include list imports nothing"
        );
    }

    #[test]
    fn examples3_scenario_parses_with_warnings() {
        let p = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../../shared/scone/examples3/Gait2D - H0918 - Hyfydy.scone");
        if !p.exists() {
            println!(
                "skipped: {} is absent (../shared is not part of a fresh clone)",
                p.display()
            );
            return;
        }
        let s = Scenario::load(&p).unwrap();
        assert_eq!(s.objective.max_duration, 20.0);
        assert_eq!(s.objective.model.initial_load, Some(1.0));
        assert_eq!(s.control_step(), 0.005);
        assert_eq!(s.optimizer.init.len(), 1);
        assert_eq!(s.optimizer.init[0].std_factor, 2.0);
        assert!(s.optimizer.init[0].use_best_as_mean);
        // `zero_velocity_equilibration` warns; `use_opensim_activation_dynamics` is mapped.
        assert_eq!(s.warnings.len(), 1, "{:?}", s.warnings);
        assert!(s.warnings[0].contains("zero_velocity_equilibration"));
        assert!(s
            .objective
            .engine
            .get("use_opensim_activation_dynamics")
            .is_some());
        assert_eq!(s.objective.measure.key, "CompositeMeasure");
        assert_eq!(s.objective.controller.key, "GaitStateController");
        assert_eq!(s.seed(), 123);
    }

    #[test]
    fn hyfydy_keys_set_the_engine() {
        // The bundled copy of SCONE's scenario asks for OpenSim activation dynamics.
        let s = Scenario::load(&models_dir().join("rs2-h0918v3.scone")).unwrap();
        let mut m = plant::Model::from_file(s.model_path()).unwrap();
        assert_eq!(m.muscle_config.activation, muscle::ActivationModel::Hyfydy);
        m.apply_hfd_config(&s.objective.engine).unwrap();
        assert_eq!(m.muscle_config.activation, muscle::ActivationModel::OpenSim);
    }

    #[test]
    fn bundled_scenario_parses() {
        let s = Scenario::load(&models_dir().join("gh2010-h0918v3.scone")).unwrap();
        assert!(s.model_path().exists());
        assert_eq!(s.optimizer.lambda, Some(10));
    }

    #[test]
    fn unknown_key_names_file_line_field() {
        let text = "CmaOptimizer {\n SimulationObjective {\n max_duration = 1\n ModelHyfydy { model_file = a.hfd\n bogus_key = 3 }\n GaitStateController {}\n GaitMeasure {}\n }\n}\n";
        let root = zml::parse_str(text, Path::new("x.scone")).unwrap();
        let e = Scenario::from_root(Path::new("x.scone"), root).unwrap_err();
        let m = e.to_string();
        assert!(m.contains("x.scone:5") && m.contains("bogus_key"), "{m}");
        assert_eq!(e.exit_code(), 2);
    }
}
