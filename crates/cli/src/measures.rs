//! SCONE measures (`docs/scone-semantics.md` §3) as accumulators over one
//! [`StepInput`] per control step.
//!
//! - [`GaitMeasure`](Kind::Gait): min velocity, fall termination, step detection (§3.2).
//! - [`EffortMeasure`](Kind::Effort): Wang2012, (Squared|Cubed)MuscleActivation, optionally
//!   per unit distance (§3.3).
//! - [`DofMeasure`](Kind::Dof): range penalties on position / velocity / acceleration /
//!   limit torque (§3.4).
//! - [`ReactionForceMeasure`](Kind::ReactionForce): range penalty on the GRF in BW (§3.5).
//! - [`CompositeMeasure`](Kind::Composite): weighted sum, optionally one copy per side.
//!
//! Every leaf measure is a [`Term`] reported next to the total.

use serde::Deserialize;
use zml::Node;

/// Static facts the measures need about the model and run.
#[derive(Clone, Debug)]
pub struct MeasureModel {
    /// Total mass [kg].
    pub total_mass: f64,
    /// |g| [m/s²].
    pub gravity: f64,
    /// DOF names in state order.
    pub dof_names: Vec<String>,
    /// Whether each DOF is rotational (rad) rather than translational (m).
    pub dof_rotational: Vec<bool>,
    /// Per muscle: its parameters (maximal isometric force, optimal fiber length, …).
    pub muscles: Vec<muscle::MuscleParams>,
    /// Simulation time limit [s].
    pub max_duration: f64,
}

impl MeasureModel {
    /// Body weight [N].
    pub fn body_weight(&self) -> f64 {
        self.total_mass * self.gravity
    }
}

impl MeasureModel {
    /// The measure view of a plant model, for runs of at most `max_duration` [s].
    pub fn from_plant(model: &plant::Model, max_duration: f64) -> Self {
        MeasureModel {
            total_mass: model.total_mass(),
            gravity: model.gravity(),
            dof_names: model.dof_names(),
            dof_rotational: model.dofs.iter().map(|d| d.is_rotation()).collect(),
            muscles: model.muscles.clone(),
            max_duration,
        }
    }
}

/// One muscle's state after a control step: the muscle crate's own output.
pub use muscle::MuscleOutput as MuscleSample;

/// Everything a measure reads after one control step. Legs: 0 = right, 1 = left.
#[derive(Clone, Copy, Debug)]
pub struct StepInput<'a> {
    /// Time at the end of the step [s].
    pub t: f64,
    /// Whole-body COM position (x forward, y up) [m].
    pub com_pos: [f64; 2],
    /// Whole-body COM velocity [m/s].
    pub com_vel: [f64; 2],
    /// Foot (calcn) COM position per leg [m].
    pub foot_pos: [[f64; 2]; 2],
    /// Ground reaction force per leg (x, y) [N].
    pub grf: [[f64; 2]; 2],
    /// DOF positions [rad | m].
    pub dof_pos: &'a [f64],
    /// DOF velocities [rad/s | m/s].
    pub dof_vel: &'a [f64],
    /// Joint-limit torque per DOF [N·m] (signed).
    pub limit_torque: &'a [f64],
    /// Per muscle, in model order.
    pub muscles: &'a [MuscleSample],
}

impl StepInput<'_> {
    /// |GRF| / BW per leg [-].
    pub fn leg_load(&self, bw: f64) -> [f64; 2] {
        [0, 1].map(|i| self.grf[i][0].hypot(self.grf[i][1]) / bw)
    }
}

/// How a measure ended, for the final results.
#[derive(Clone, Copy, Debug)]
pub struct EndInfo {
    /// Simulated time at the end [s].
    pub t_end: f64,
    /// Whether the run stopped early because of a fall or a non-finite state.
    pub fell: bool,
}

/// A reported measure term.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Term {
    pub name: String,
    /// Result + result_offset, before threshold and weight.
    pub value: f64,
    pub weight: f64,
    /// After threshold and weight.
    pub weighted: f64,
}

fn err(node: &Node, msg: impl Into<String>) -> String {
    node.error(msg).to_string()
}

// --- configuration -------------------------------------------------------------------

const COMMON_KEYS: &[&str] = &[
    "name",
    "weight",
    "threshold",
    "threshold_transition",
    "result_offset",
    "minimize",
    "start_time",
    "stop_time",
    "signature",
    "signature_prefix",
    "signature_postfix",
];

#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct CommonCfg {
    name: Option<String>,
    weight: Option<f64>,
    threshold: Option<f64>,
    threshold_transition: Option<f64>,
    result_offset: Option<f64>,
    minimize: Option<bool>,
    start_time: Option<f64>,
    stop_time: Option<f64>,
    #[allow(dead_code)]
    signature: Option<String>,
    #[allow(dead_code)]
    signature_prefix: Option<String>,
    #[allow(dead_code)]
    signature_postfix: Option<String>,
}

/// Base properties of every measure (§3.1).
#[derive(Clone, Debug, PartialEq)]
pub struct Common {
    pub weight: f64,
    pub threshold: Option<f64>,
    pub threshold_transition: f64,
    pub result_offset: f64,
    /// [s]
    pub start_time: f64,
    /// [s]; 0 = never.
    pub stop_time: f64,
}

impl Common {
    fn active(&self, t: f64) -> bool {
        t >= self.start_time && (self.stop_time == 0.0 || t < self.stop_time)
    }

    /// Weighted result of a raw result (§3.1).
    pub fn weighted(&self, result: f64) -> f64 {
        let mut m = result + self.result_offset;
        if let Some(th) = self.threshold {
            if m < th {
                m = 0.0;
            } else if m < th + self.threshold_transition {
                m *= (m - th) / self.threshold_transition;
            }
        }
        self.weight * m
    }
}

#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq)]
#[serde(rename_all = "lowercase")]
enum Mode {
    #[default]
    Average,
    Sum,
    Highest,
    Lowest,
}

#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RangeCfg {
    min: Option<f64>,
    max: Option<f64>,
    abs_penalty: Option<f64>,
    squared_penalty: Option<f64>,
    abs_range_penalty: Option<f64>,
    squared_range_penalty: Option<f64>,
    mode: Option<Mode>,
}

/// Trapezoidal time statistic (SCONE `Statistic`).
#[derive(Clone, Debug, Default)]
struct Stat {
    mode: Mode,
    total: f64,
    prev: Option<(f64, f64)>,
    first_t: f64,
    n: usize,
    highest: f64,
    lowest: f64,
}

impl Stat {
    fn new(mode: Mode) -> Self {
        Stat {
            mode,
            highest: f64::NEG_INFINITY,
            lowest: f64::INFINITY,
            ..Default::default()
        }
    }
    fn add(&mut self, t: f64, v: f64) {
        match self.prev {
            None => self.first_t = t,
            Some((tp, vp)) => self.total += (t - tp) * 0.5 * (vp + v),
        }
        self.prev = Some((t, v));
        self.n += 1;
        self.highest = self.highest.max(v);
        self.lowest = self.lowest.min(v);
    }
    fn average(&self) -> f64 {
        match (self.n, self.prev) {
            (0, _) | (_, None) => 0.0,
            (1, Some((_, v))) => v,
            (_, Some((t, _))) if t > self.first_t => self.total / (t - self.first_t),
            (_, Some((_, v))) => v,
        }
    }
    fn value(&self) -> f64 {
        if self.n == 0 {
            return 0.0;
        }
        match self.mode {
            Mode::Average => self.average(),
            Mode::Sum => self.total,
            Mode::Highest => self.highest,
            Mode::Lowest => self.lowest,
        }
    }
}

/// SCONE `RangePenalty`: a per-sample penalty outside [min, max], aggregated over time.
#[derive(Clone, Debug)]
struct RangePenalty {
    min: f64,
    max: f64,
    abs: f64,
    squared: f64,
    stat: Stat,
}

impl RangePenalty {
    fn from_cfg(c: RangeCfg) -> Self {
        RangePenalty {
            min: c.min.unwrap_or(f64::NEG_INFINITY),
            max: c.max.unwrap_or(f64::INFINITY),
            abs: c.abs_penalty.or(c.abs_range_penalty).unwrap_or(0.0),
            squared: c.squared_penalty.or(c.squared_range_penalty).unwrap_or(0.0),
            stat: Stat::new(c.mode.unwrap_or_default()),
        }
    }
    fn penalty(&self, v: f64) -> f64 {
        let e = if v > self.max {
            v - self.max
        } else if v < self.min {
            v - self.min
        } else {
            0.0
        };
        self.abs * e.abs() + self.squared * e * e
    }
    fn add(&mut self, t: f64, v: f64) {
        let p = self.penalty(v);
        self.stat.add(t, p);
    }
    fn result(&self) -> f64 {
        self.stat.value()
    }
}

#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct GaitCfg {
    termination_height: Option<f64>,
    min_velocity: Option<f64>,
    max_velocity: Option<f64>,
    load_threshold: Option<f64>,
    min_step_duration: Option<f64>,
    initiation_steps: Option<usize>,
    base_bodies: Option<String>,
    min_norm_velocity: Option<f64>,
    continue_after_fall: Option<f64>,
    always_apply_early_termination_penalty: Option<bool>,
    use_height_wrt_feet: Option<bool>,
}

#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct EffortCfg {
    measure_type: String,
    use_cost_of_transport: Option<bool>,
    specific_tension: Option<f64>,
    muscle_density: Option<f64>,
    default_muscle_slow_twitch_ratio: Option<f64>,
    min_distance: Option<f64>,
    use_average_per_muscle: Option<bool>,
    use_muscle_volume_weighting: Option<bool>,
}

#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct DofCfg {
    dof: String,
    parent: Option<String>,
    in_degrees: Option<bool>,
    position: Option<RangeCfg>,
    velocity: Option<RangeCfg>,
    acceleration: Option<RangeCfg>,
    limit_torque: Option<RangeCfg>,
    force: Option<RangeCfg>,
}

#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct GrfCfg {
    min: Option<f64>,
    max: Option<f64>,
    abs_penalty: Option<f64>,
    squared_penalty: Option<f64>,
    abs_range_penalty: Option<f64>,
    squared_range_penalty: Option<f64>,
    mode: Option<Mode>,
    use_force_per_leg: Option<bool>,
}

/// `PeriodicityMeasure` (study §3.7.1): periodicity of the feedback-free CPG.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct PeriodicityCfg {
    /// Length of the feedback-free run [s] (default 20).
    duration: Option<f64>,
    tolerance: Option<f64>,
    min_frequency: Option<f64>,
    transient: Option<f64>,
    min_peaks: Option<usize>,
    min_range: Option<f64>,
    neuron_penalty: Option<f64>,
    frequency_penalty: Option<f64>,
}

/// Evaluates the periodicity penalty of the scenario's CPG: (run length [s], settings) → penalty.
pub type CpgPeriodicity<'a> = &'a dyn Fn(f64, &neuro::PeriodicitySettings) -> f64;

#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct CompositeCfg {
    symmetric: Option<bool>,
    dual_sided: Option<bool>,
}

// --- runtime -------------------------------------------------------------------------

/// A measure (tree).
#[derive(Clone, Debug)]
pub struct Measure {
    pub name: String,
    pub common: Common,
    kind: Kind,
}

#[derive(Clone, Debug)]
enum Kind {
    Gait(Gait),
    Effort(Effort),
    Dof(Box<Dof>),
    ReactionForce(Grf),
    /// A value fixed when the measure is built (PeriodicityMeasure).
    Fixed(f64),
    Composite(Vec<Measure>),
}

#[derive(Clone, Debug)]
struct Gait {
    termination_height: f64,
    min_velocity: f64,
    max_velocity: f64,
    load_threshold: f64,
    min_step_duration: f64,
    initiation_steps: usize,
    min_norm_velocity: f64,
    continue_after_fall: f64,
    always_penalty: bool,
    bw: f64,
    max_duration: f64,
    init_com_height: f64,
    prev_contact: [bool; 2],
    /// (t, D) of each recorded step, starting with (t0, D0).
    steps: Vec<(f64, f64)>,
    fall_time: Option<f64>,
    last: Option<(f64, f64)>,
}

/// Gait distance: mean of the two rearmost of COM x and foot x [m].
fn gait_distance(inp: &StepInput) -> f64 {
    let mut v = [inp.com_pos[0], inp.foot_pos[0][0], inp.foot_pos[1][0]];
    v.sort_by(f64::total_cmp);
    0.5 * (v[0] + v[1])
}

impl Gait {
    fn update(&mut self, inp: &StepInput) -> bool {
        let d = gait_distance(inp);
        self.last = Some((inp.t, d));
        let load = inp.leg_load(self.bw);
        let contact = load.map(|l| l >= self.load_threshold);
        let new_contact = (0..2).any(|i| contact[i] && !self.prev_contact[i]);
        self.prev_contact = contact;
        let t_prev = self.steps.last().map_or(0.0, |s| s.0);
        if new_contact && inp.t - t_prev > self.min_step_duration {
            self.steps.push((inp.t, d));
        }
        if inp.com_pos[1] < self.termination_height * self.init_com_height {
            let tf = *self.fall_time.get_or_insert(inp.t);
            return inp.t - tf >= self.continue_after_fall;
        }
        false
    }

    fn result(&self, end: &EndInfo) -> f64 {
        let mut steps = self.steps.clone();
        if let Some((t, d)) = self.last {
            if steps.last().is_none_or(|s| s.0 < t) {
                steps.push((t, d));
            }
        }
        // steps[0] is the start; steps[k] for k ≥ 1 are the recorded steps.
        let n = steps.len().saturating_sub(1);
        let start = n
            .saturating_sub(self.initiation_steps)
            .min(self.initiation_steps);
        let norm = self
            .min_velocity
            .abs()
            .min(self.max_velocity.abs())
            .max(self.min_norm_velocity);
        let (mut s, mut tt) = (0.0, 0.0);
        for k in (start + 1)..=n {
            let dt = steps[k].0 - steps[k - 1].0;
            if dt <= 0.0 {
                continue;
            }
            let v = (steps[k].1 - steps[k - 1].1) / dt;
            let e = if v < self.min_velocity {
                v - self.min_velocity
            } else if v > self.max_velocity {
                v - self.max_velocity
            } else {
                0.0
            };
            let nk = (1.0 - e.abs() / norm).clamp(-1.0, 1.0);
            s += dt * nk;
            tt += dt;
        }
        if end.t_end < self.max_duration
            && (self.fall_time.is_some() || end.fell || self.always_penalty)
        {
            tt += self.max_duration - end.t_end;
        }
        if tt <= 0.0 {
            1.0
        } else {
            1.0 - s / tt
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum EffortType {
    Wang2012,
    MuscleActivation,
    SquaredMuscleActivation,
    CubedMuscleActivation,
    TotalForce,
    Constant,
}

#[derive(Clone, Debug)]
struct Effort {
    ty: EffortType,
    cot: bool,
    average_per_muscle: bool,
    min_distance: f64,
    /// Per-muscle Wang 2012 mass and fiber ratio.
    wang: Vec<muscle::Wang2012Muscle>,
    weights: Option<Vec<f64>>,
    total_mass: f64,
    init_com_x: f64,
    last_com_x: f64,
    stat: Stat,
}

impl Effort {
    fn rate(&self, inp: &StepInput) -> f64 {
        let n = inp.muscles.len().max(1) as f64;
        let v = match self.ty {
            EffortType::Wang2012 => {
                muscle::wang2012_model_rate(self.total_mass, &self.wang, inp.muscles)
            }
            EffortType::TotalForce => inp.muscles.iter().map(|m| m.tendon_force).sum(),
            EffortType::Constant => 1.0,
            EffortType::MuscleActivation
            | EffortType::SquaredMuscleActivation
            | EffortType::CubedMuscleActivation => {
                let p = match self.ty {
                    EffortType::MuscleActivation => 1,
                    EffortType::SquaredMuscleActivation => 2,
                    _ => 3,
                };
                match &self.weights {
                    Some(w) => {
                        let tw: f64 = w.iter().sum();
                        let s: f64 = inp
                            .muscles
                            .iter()
                            .zip(w)
                            .map(|(m, wi)| wi * m.activation.powi(p))
                            .sum();
                        return s / tw;
                    }
                    None => inp.muscles.iter().map(|m| m.activation.powi(p)).sum(),
                }
            }
        };
        if self.average_per_muscle {
            v / n
        } else {
            v
        }
    }
    fn distance(&self) -> f64 {
        (self.last_com_x - self.init_com_x)
            .abs()
            .max(self.min_distance)
    }
    fn result(&self) -> f64 {
        if self.cot {
            self.stat.total / (self.total_mass * self.distance())
        } else {
            self.stat.average()
        }
    }
}

#[derive(Clone, Debug)]
struct Dof {
    index: usize,
    parent: Option<usize>,
    scale: f64,
    position: Option<RangePenalty>,
    velocity: Option<RangePenalty>,
    acceleration: Option<RangePenalty>,
    limit_torque: Option<RangePenalty>,
    prev_vel: Option<(f64, f64)>,
}

impl Dof {
    fn update(&mut self, inp: &StepInput) {
        let get = |v: &[f64], i: usize, p: Option<usize>| v[i] + p.map_or(0.0, |p| v[p]);
        let pos = get(inp.dof_pos, self.index, self.parent) * self.scale;
        let vel = get(inp.dof_vel, self.index, self.parent) * self.scale;
        if let Some(r) = &mut self.position {
            r.add(inp.t, pos);
        }
        if let Some(r) = &mut self.velocity {
            r.add(inp.t, vel);
        }
        if let Some(r) = &mut self.acceleration {
            if let Some((tp, vp)) = self.prev_vel {
                if inp.t > tp {
                    r.add(inp.t, (vel - vp) / (inp.t - tp));
                }
            }
        }
        self.prev_vel = Some((inp.t, vel));
        if let Some(r) = &mut self.limit_torque {
            r.add(inp.t, inp.limit_torque[self.index]);
        }
    }
    fn result(&self) -> f64 {
        [
            &self.position,
            &self.velocity,
            &self.acceleration,
            &self.limit_torque,
        ]
        .iter()
        .filter_map(|r| r.as_ref().map(RangePenalty::result))
        .sum()
    }
}

#[derive(Clone, Debug)]
struct Grf {
    range: RangePenalty,
    per_leg: bool,
    bw: f64,
}

/// Which side a measure copy is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    Left,
    Right,
}

impl Side {
    fn suffix(self) -> &'static str {
        match self {
            Side::Left => "_l",
            Side::Right => "_r",
        }
    }
}

/// Builds a measure tree from its scenario block.
///
/// `init` is the state at t = 0 (GaitMeasure stores the initial COM height, EffortMeasure the
/// initial COM position). Errors name file, line and field.
pub fn build(node: &Node, model: &MeasureModel, init: &StepInput) -> Result<Measure, String> {
    build_sided(node, model, init, None, None)
}

/// As [`build`], with the scenario's CPG for `PeriodicityMeasure`.
pub fn build_with_cpg(
    node: &Node,
    model: &MeasureModel,
    init: &StepInput,
    cpg: Option<CpgPeriodicity>,
) -> Result<Measure, String> {
    build_sided(node, model, init, None, cpg)
}

fn split(node: &Node) -> (Node, Node) {
    let mut common = node.clone();
    common
        .children
        .retain(|c| COMMON_KEYS.contains(&c.key.as_str()));
    let mut rest = node.clone();
    rest.children
        .retain(|c| !COMMON_KEYS.contains(&c.key.as_str()));
    (common, rest)
}

fn build_sided(
    node: &Node,
    model: &MeasureModel,
    init: &StepInput,
    side: Option<Side>,
    cpg: Option<CpgPeriodicity>,
) -> Result<Measure, String> {
    let (cnode, rest) = split(node);
    let c: CommonCfg = zml::from_node(&cnode).map_err(|e| e.to_string())?;
    if c.minimize == Some(false) {
        return Err(err(
            cnode.get("minimize").unwrap_or(node),
            "maximizing measures are not supported",
        ));
    }
    let common = Common {
        weight: c.weight.unwrap_or(1.0),
        threshold: c.threshold,
        threshold_transition: c.threshold_transition.unwrap_or(0.0),
        result_offset: c.result_offset.unwrap_or(0.0),
        start_time: c.start_time.unwrap_or(0.0),
        stop_time: c.stop_time.unwrap_or(0.0),
    };
    if common.threshold_transition < 0.0 {
        return Err(err(node, "threshold_transition must be >= 0"));
    }
    let bw = model.body_weight();
    let (kind, default_name) = match node.key.as_str() {
        "GaitMeasure" => {
            let g: GaitCfg = zml::from_node(&rest).map_err(|e| e.to_string())?;
            if g.use_height_wrt_feet == Some(true) {
                return Err(err(node, "use_height_wrt_feet = 1 is not supported"));
            }
            if let Some(b) = &g.base_bodies {
                let _ = b; // the two foot bodies are always used
            }
            let gait = Gait {
                termination_height: g.termination_height.unwrap_or(0.5),
                min_velocity: g.min_velocity.unwrap_or(0.0),
                max_velocity: g.max_velocity.unwrap_or(299_792_458.0),
                load_threshold: g.load_threshold.unwrap_or(0.1),
                min_step_duration: g.min_step_duration.unwrap_or(0.1),
                initiation_steps: g.initiation_steps.unwrap_or(2),
                min_norm_velocity: g.min_norm_velocity.unwrap_or(0.1),
                continue_after_fall: g.continue_after_fall.unwrap_or(0.0),
                always_penalty: g.always_apply_early_termination_penalty.unwrap_or(false),
                bw,
                max_duration: model.max_duration,
                init_com_height: init.com_pos[1],
                prev_contact: init.leg_load(bw).map(|l| l >= g.load_threshold.unwrap_or(0.1)),
                steps: vec![(init.t, gait_distance(init))],
                fall_time: None,
                last: None,
            };
            (Kind::Gait(gait), "Gait".to_string())
        }
        "EffortMeasure" => {
            let e: EffortCfg = zml::from_node(&rest).map_err(|e| e.to_string())?;
            let ty = match e.measure_type.as_str() {
                "Wang2012" => EffortType::Wang2012,
                "MuscleActivation" => EffortType::MuscleActivation,
                "SquaredMuscleActivation" => EffortType::SquaredMuscleActivation,
                "CubedMuscleActivation" => EffortType::CubedMuscleActivation,
                "TotalForce" => EffortType::TotalForce,
                "Constant" => EffortType::Constant,
                t => {
                    return Err(err(
                        rest.get("measure_type").unwrap_or(node),
                        format!("unsupported measure_type `{t}` (Wang2012, MuscleActivation, SquaredMuscleActivation, CubedMuscleActivation, TotalForce, Constant)"),
                    ))
                }
            };
            let sigma = e.specific_tension.unwrap_or(0.25e6);
            let rho = e.muscle_density.unwrap_or(1059.7);
            let ratios = muscle::FiberRatios {
                default: e.default_muscle_slow_twitch_ratio.unwrap_or(0.5),
                ..Default::default()
            };
            let wang = model
                .muscles
                .iter()
                .map(|m| muscle::Wang2012Muscle::new(m, &ratios, sigma, rho))
                .collect::<Result<Vec<_>, _>>()
                .map_err(|msg| err(node, msg))?;
            let weights = e.use_muscle_volume_weighting.unwrap_or(false).then(|| {
                model.muscles.iter().map(|m| m.max_isometric_force / sigma * m.optimal_fiber_length).collect()
            });
            let eff = Effort {
                ty,
                cot: e.use_cost_of_transport.unwrap_or(false),
                average_per_muscle: e.use_average_per_muscle.unwrap_or(false),
                min_distance: e.min_distance.unwrap_or(1.0),
                wang,
                weights,
                total_mass: model.total_mass,
                init_com_x: init.com_pos[0],
                last_com_x: init.com_pos[0],
                stat: Stat::new(Mode::Average),
            };
            (Kind::Effort(eff), "Effort".to_string())
        }
        "DofMeasure" => {
            let d: DofCfg = zml::from_node(&rest).map_err(|e| e.to_string())?;
            let dof_node = rest.get("dof").unwrap_or(node);
            let resolve = |name: &str, n: &Node| -> Result<usize, String> {
                let sided = match side {
                    Some(s) => format!("{name}{}", s.suffix()),
                    None => name.to_string(),
                };
                model.dof_names.iter().position(|d| *d == sided).ok_or_else(|| {
                    err(n, format!("unknown DOF `{sided}` (model DOFs: {})", model.dof_names.join(", ")))
                })
            };
            let index = resolve(&d.dof, dof_node)?;
            let parent = match &d.parent {
                Some(p) => Some(
                    model
                        .dof_names
                        .iter()
                        .position(|x| x == p)
                        .map_or_else(|| resolve(p, rest.get("parent").unwrap_or(node)), Ok)?,
                ),
                None => None,
            };
            let deg = d.in_degrees.unwrap_or(model.dof_rotational[index]);
            if d.force.is_some() && d.limit_torque.is_some() {
                return Err(err(node, "give either `force` or `limit_torque`, not both"));
            }
            for (k, r) in [("position", &d.position), ("velocity", &d.velocity), ("acceleration", &d.acceleration)] {
                if let (Some(r), Some(n)) = (r, rest.get(k)) {
                    if r.min.unwrap_or(f64::NEG_INFINITY) > r.max.unwrap_or(f64::INFINITY) {
                        return Err(err(n, "min > max"));
                    }
                }
            }
            let dof = Dof {
                index,
                parent,
                scale: if deg { 180.0 / std::f64::consts::PI } else { 1.0 },
                position: d.position.map(RangePenalty::from_cfg),
                velocity: d.velocity.map(RangePenalty::from_cfg),
                acceleration: d.acceleration.map(RangePenalty::from_cfg),
                limit_torque: d.force.or(d.limit_torque).map(RangePenalty::from_cfg),
                prev_vel: None,
            };
            (Kind::Dof(Box::new(dof)), model.dof_names[index].clone())
        }
        "ReactionForceMeasure" => {
            let g: GrfCfg = zml::from_node(&rest).map_err(|e| e.to_string())?;
            let range = RangePenalty::from_cfg(RangeCfg {
                min: g.min,
                max: g.max,
                abs_penalty: g.abs_penalty,
                squared_penalty: g.squared_penalty,
                abs_range_penalty: g.abs_range_penalty,
                squared_range_penalty: g.squared_range_penalty,
                mode: g.mode,
            });
            if range.min > range.max {
                return Err(err(node, "min > max"));
            }
            (Kind::ReactionForce(Grf { range, per_leg: g.use_force_per_leg.unwrap_or(false), bw }), "GRF".to_string())
        }
        "CompositeMeasure" => {
            let (own, children): (Vec<&Node>, Vec<&Node>) = rest.children.iter().partition(|c| !c.key.ends_with("Measure"));
            let mut own_node = rest.clone();
            own_node.children = own.into_iter().cloned().collect();
            let cc: CompositeCfg = zml::from_node(&own_node).map_err(|e| e.to_string())?;
            let dual = cc.symmetric.unwrap_or(false) || cc.dual_sided.unwrap_or(false);
            let mut kids = Vec::new();
            for ch in children {
                if dual {
                    kids.push(build_sided(ch, model, init, Some(Side::Left), cpg)?);
                    kids.push(build_sided(ch, model, init, Some(Side::Right), cpg)?);
                } else {
                    kids.push(build_sided(ch, model, init, side, cpg)?);
                }
            }
            if kids.is_empty() {
                return Err(err(node, "CompositeMeasure has no measures"));
            }
            // Unique child names, so each term can be reported.
            for i in 0..kids.len() {
                if kids[..i].iter().any(|k| k.name == kids[i].name) {
                    let mut j = 2;
                    while kids.iter().any(|k| k.name == format!("{}.{j}", kids[i].name)) {
                        j += 1;
                    }
                    kids[i].name = format!("{}.{j}", kids[i].name);
                }
            }
            (Kind::Composite(kids), "Composite".to_string())
        }
        "PeriodicityMeasure" => {
            let p: PeriodicityCfg = zml::from_node(&rest).map_err(|e| e.to_string())?;
            let d = neuro::PeriodicitySettings::default();
            let settings = neuro::PeriodicitySettings {
                tolerance: p.tolerance.unwrap_or(d.tolerance),
                min_frequency: p.min_frequency.unwrap_or(d.min_frequency),
                transient: p.transient.unwrap_or(d.transient),
                min_peaks: p.min_peaks.unwrap_or(d.min_peaks),
                min_range: p.min_range.unwrap_or(d.min_range),
                neuron_penalty: p.neuron_penalty.unwrap_or(d.neuron_penalty),
                frequency_penalty: p.frequency_penalty.unwrap_or(d.frequency_penalty),
            };
            let duration = p.duration.unwrap_or(20.0);
            if duration.is_nan() || duration <= settings.transient {
                return Err(err(rest.get("duration").unwrap_or(node), "duration must exceed transient [s]"));
            }
            let f = cpg.ok_or_else(|| err(node, "PeriodicityMeasure needs a CpgController in the scenario"))?;
            (Kind::Fixed(f(duration, &settings)), "Periodicity".to_string())
        }
        "RangePenalty" => return Err(err(node, "RangePenalty is not a measure")),
        k => {
            return Err(err(
                node,
                format!("unknown measure type `{k}` (GaitMeasure, EffortMeasure, DofMeasure, ReactionForceMeasure, PeriodicityMeasure, CompositeMeasure)"),
            ))
        }
    };
    let suffix = side.map_or("", Side::suffix);
    let name = match c.name {
        Some(n) => format!("{n}{suffix}"),
        None if matches!(kind, Kind::Dof(_)) => default_name,
        None => format!("{default_name}{suffix}"),
    };
    Ok(Measure { name, common, kind })
}

impl Measure {
    /// Feeds one control step; returns true if the measure requests termination.
    pub fn update(&mut self, inp: &StepInput) -> bool {
        if let Kind::Effort(e) = &mut self.kind {
            e.last_com_x = inp.com_pos[0];
        }
        if !self.common.active(inp.t) {
            return false;
        }
        match &mut self.kind {
            Kind::Gait(g) => g.update(inp),
            Kind::Effort(e) => {
                let r = e.rate(inp);
                e.stat.add(inp.t, r);
                false
            }
            Kind::Dof(d) => {
                d.update(inp);
                false
            }
            Kind::ReactionForce(g) => {
                let l = inp.leg_load(g.bw);
                let v = if g.per_leg {
                    l[0].max(l[1])
                } else {
                    l[0] + l[1]
                };
                g.range.add(inp.t, v);
                false
            }
            Kind::Fixed(_) => false,
            Kind::Composite(kids) => {
                let mut stop = false;
                for k in kids {
                    stop |= k.update(inp);
                }
                stop
            }
        }
    }

    /// Raw result (before offset, threshold and weight).
    pub fn result(&self, end: &EndInfo) -> f64 {
        match &self.kind {
            Kind::Gait(g) => g.result(end),
            Kind::Effort(e) => e.result(),
            Kind::Dof(d) => d.result(),
            Kind::ReactionForce(g) => g.range.result(),
            Kind::Fixed(v) => *v,
            Kind::Composite(kids) => kids.iter().map(|k| k.weighted(end)).sum(),
        }
    }

    /// Weighted result: the fitness contribution.
    pub fn weighted(&self, end: &EndInfo) -> f64 {
        self.common.weighted(self.result(end))
    }

    /// Leaf terms, named `parent.child` below the top level.
    pub fn terms(&self, end: &EndInfo) -> Vec<Term> {
        let mut out = Vec::new();
        match &self.kind {
            Kind::Composite(kids) => {
                for k in kids {
                    k.collect(end, "", &mut out);
                }
            }
            _ => self.collect(end, "", &mut out),
        }
        out
    }

    fn collect(&self, end: &EndInfo, prefix: &str, out: &mut Vec<Term>) {
        let name = format!("{prefix}{}", self.name);
        match &self.kind {
            Kind::Composite(kids) => {
                for k in kids {
                    k.collect(end, &format!("{name}."), out);
                }
            }
            _ => {
                let r = self.result(end);
                out.push(Term {
                    name,
                    value: r + self.common.result_offset,
                    weight: self.common.weight,
                    weighted: self.common.weighted(r),
                });
            }
        }
    }

    /// Whether any GaitMeasure in the tree detected a fall.
    pub fn fell(&self) -> bool {
        match &self.kind {
            Kind::Gait(g) => g.fall_time.is_some(),
            Kind::Composite(k) => k.iter().any(Measure::fell),
            _ => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn model() -> MeasureModel {
        MeasureModel {
            total_mass: 75.0,
            gravity: 9.81,
            dof_names: [
                "pelvis_tilt",
                "pelvis_tx",
                "pelvis_ty",
                "knee_angle_r",
                "knee_angle_l",
            ]
            .map(String::from)
            .to_vec(),
            dof_rotational: vec![true, false, false, true, true],
            muscles: vec![
                muscle::MuscleParams::new("a", 2500.0, 0.1, 0.2, 0.0),
                muscle::MuscleParams::new("b", 1000.0, 0.2, 0.2, 0.0),
            ],
            max_duration: 10.0,
        }
    }

    struct Sample {
        t: f64,
        com: [f64; 2],
        feet: [[f64; 2]; 2],
        grf: [[f64; 2]; 2],
        q: Vec<f64>,
        qd: Vec<f64>,
        lim: Vec<f64>,
        mus: Vec<MuscleSample>,
    }

    impl Sample {
        fn new(t: f64) -> Self {
            Sample {
                t,
                com: [0.0, 1.0],
                feet: [[0.0, 0.05]; 2],
                grf: [[0.0; 2]; 2],
                q: vec![0.0; 5],
                qd: vec![0.0; 5],
                lim: vec![0.0; 5],
                mus: vec![MuscleSample::default(); 2],
            }
        }
        fn input(&self) -> StepInput<'_> {
            StepInput {
                t: self.t,
                com_pos: self.com,
                com_vel: [0.0; 2],
                foot_pos: self.feet,
                grf: self.grf,
                dof_pos: &self.q,
                dof_vel: &self.qd,
                limit_torque: &self.lim,
                muscles: &self.mus,
            }
        }
    }

    fn node(text: &str) -> Node {
        zml::parse_str(text, Path::new("m.scone"))
            .unwrap()
            .children
            .remove(0)
    }

    #[test]
    fn threshold_and_transition() {
        let c = Common {
            weight: 2.0,
            threshold: Some(1.0),
            threshold_transition: 0.5,
            result_offset: 0.0,
            start_time: 0.0,
            stop_time: 0.0,
        };
        assert_eq!(c.weighted(0.9), 0.0);
        assert_eq!(c.weighted(1.25), 2.0 * 1.25 * 0.5);
        assert_eq!(c.weighted(2.0), 4.0);
        let hard = Common {
            threshold_transition: 0.0,
            ..c
        };
        assert_eq!(hard.weighted(1.0), 2.0);
    }

    #[test]
    fn trapezoid_average() {
        let mut s = Stat::new(Mode::Average);
        s.add(0.0, 0.0);
        s.add(1.0, 2.0);
        s.add(2.0, 2.0);
        assert_eq!(s.total, 3.0);
        assert_eq!(s.average(), 1.5);
        let mut one = Stat::new(Mode::Average);
        one.add(0.3, 7.0);
        assert_eq!(one.value(), 7.0);
    }

    /// A walker at constant speed v with alternating heel strikes every 0.5 s.
    fn walk(v: f64, t_end: f64, m: &mut Measure, fall_at: Option<f64>) -> EndInfo {
        let dt = 0.01;
        let bw = 75.0 * 9.81;
        let mut t = 0.0;
        while t < t_end - 1e-9 {
            t += dt;
            let mut s = Sample::new(t);
            s.com[0] = v * t;
            let phase = (t / 0.5).floor() as usize % 2;
            s.feet = [[v * t - 0.2, 0.05], [v * t - 0.2, 0.05]];
            s.grf[phase] = [0.0, bw];
            if let Some(tf) = fall_at {
                if t >= tf {
                    s.com[1] = 0.5;
                }
            }
            if m.update(&s.input()) {
                return EndInfo {
                    t_end: t,
                    fell: true,
                };
            }
        }
        EndInfo {
            t_end: t,
            fell: false,
        }
    }

    fn gait(min_v: f64) -> Measure {
        let n = node(&format!("GaitMeasure {{ name = Gait weight = 100 threshold = 0.05 termination_height = 0.85 min_velocity = {min_v} }}"));
        build(&n, &model(), &Sample::new(0.0).input()).unwrap()
    }

    #[test]
    fn gait_measure_fast_enough_is_zero_slow_is_penalized() {
        let mut m = gait(1.0);
        let end = walk(1.2, 10.0, &mut m, None);
        assert!(m.result(&end).abs() < 1e-9, "{}", m.result(&end));
        let mut slow = gait(1.0);
        let end = walk(0.5, 10.0, &mut slow, None);
        let r = slow.result(&end);
        assert!((r - 0.5).abs() < 0.02, "half speed gives ≈ 0.5, got {r}");
        assert!((slow.weighted(&end) - 100.0 * r).abs() < 1e-9);
    }

    #[test]
    fn gait_measure_fall_terminates_and_penalizes_lost_time() {
        let mut m = gait(1.0);
        let end = walk(1.2, 10.0, &mut m, Some(2.0));
        assert!(end.fell && (end.t_end - 2.0).abs() < 0.011);
        assert!(m.fell());
        let r = m.result(&end);
        // About 2 s of good gait out of 10 s (minus the discarded initiation steps).
        assert!(r > 0.75 && r < 0.95, "{r}");
    }

    #[test]
    fn wang2012_terms() {
        let m = MuscleSample {
            excitation: 1.0,
            activation: 1.0,
            fiber_length_norm: 1.0,
            fiber_velocity: -0.1,
            tendon_force: 1000.0,
            active_fiber_force: 900.0,
            ..Default::default()
        };
        let mass = 1.0;
        let wang = |m: &MuscleSample| muscle::metabolics::wang2012_rate_with(mass, 0.5, m).total;
        let e = wang(&m);
        let expect = (40.0 * 0.5 + 133.0 * 0.5)
            + 1.0 * (74.0 * 0.5 + 111.0 * 0.5)
            + 0.25 * 1000.0 * 0.1
            + 900.0 * 0.1;
        assert!((e - expect).abs() < 1e-9, "{e} vs {expect}");
        let lengthening = MuscleSample {
            fiber_velocity: 0.1,
            ..m
        };
        assert!(
            wang(&lengthening) < e - 100.0,
            "no heat or work while lengthening"
        );
    }

    #[test]
    fn effort_cot_and_cubed_activation() {
        let mdl = model();
        let wang = node("EffortMeasure { measure_type = Wang2012 use_cost_of_transport = 1 }");
        let cubed = node("EffortMeasure { name = A measure_type = CubedMuscleActivation use_average_per_muscle = 1 use_cost_of_transport = 1 }");
        let mut w = build(&wang, &mdl, &Sample::new(0.0).input()).unwrap();
        let mut c = build(&cubed, &mdl, &Sample::new(0.0).input()).unwrap();
        for i in 1..=100 {
            let mut s = Sample::new(i as f64 * 0.02);
            s.com[0] = 2.0 * s.t; // 4 m in 2 s
            s.mus = vec![
                MuscleSample {
                    activation: 0.5,
                    ..Default::default()
                };
                2
            ];
            w.update(&s.input());
            c.update(&s.input());
        }
        let end = EndInfo {
            t_end: 2.0,
            fell: false,
        };
        // At rest (u = 0, l̃ = 0 → g = 0.5, a = 0.5): basal + maintenance only.
        let masses: Vec<f64> = mdl
            .muscles
            .iter()
            .map(|m| m.max_isometric_force / 0.25e6 * 1059.7 * m.optimal_fiber_length)
            .collect();
        let per_muscle = |mm: f64| {
            let a: f64 = 0.5;
            mm * 0.5
                * (74.0 * 0.5 * (std::f64::consts::FRAC_PI_2 * a).sin()
                    + 111.0 * 0.5 * (1.0 - (std::f64::consts::FRAC_PI_2 * a).cos()))
        };
        let rate = 1.51 * 75.0 + masses.iter().map(|&m| per_muscle(m)).sum::<f64>();
        let expect = rate * (2.0 - 0.02) / (75.0 * 4.0); // 1.98 s sampled, 4 m from the start
        assert!(
            (w.result(&end) - expect).abs() < 1e-9,
            "{} vs {expect}",
            w.result(&end)
        );
        let expect_c = 0.125 * 1.98 / (75.0 * 4.0);
        assert!((c.result(&end) - expect_c).abs() < 1e-12);
        assert_eq!(c.name, "A");
    }

    #[test]
    fn dof_measures_symmetric_composite_and_terms() {
        let text = "CompositeMeasure { GaitMeasure { name = Gait weight = 100 min_velocity = 0 }\n CompositeMeasure { name = DofLimits symmetric = 1\n DofMeasure { weight = 0.1 dof = knee_angle position { min = -60 max = 60 squared_penalty = 1 } }\n DofMeasure { weight = 0.02 threshold = 1 threshold_transition = 0.5 dof = knee_angle force { min = 0 max = 0 abs_penalty = 1 } } } }";
        let mut m = build(&node(text), &model(), &Sample::new(0.0).input()).unwrap();
        for i in 1..=10 {
            let mut s = Sample::new(i as f64 * 0.1);
            s.q[4] = 70f64.to_radians(); // knee_l 10° beyond the range
            s.lim[3] = -3.0; // knee_r limit torque
            s.com[0] = s.t;
            m.update(&s.input());
        }
        let end = EndInfo {
            t_end: 1.0,
            fell: false,
        };
        let terms = m.terms(&end);
        let names: Vec<&str> = terms.iter().map(|t| t.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "Gait",
                "DofLimits.knee_angle_l",
                "DofLimits.knee_angle_r",
                "DofLimits.knee_angle_l.2",
                "DofLimits.knee_angle_r.2"
            ]
        );
        assert!((terms[1].value - 100.0).abs() < 1e-6, "{}", terms[1].value);
        assert!((terms[1].weighted - 10.0).abs() < 1e-6);
        assert_eq!(terms[2].value, 0.0);
        assert!((terms[4].value - 3.0).abs() < 1e-12);
        assert!((terms[4].weighted - 0.06).abs() < 1e-12);
        let total: f64 = terms.iter().map(|t| t.weighted).sum();
        assert!((m.weighted(&end) - total).abs() < 1e-9);
    }

    #[test]
    fn reaction_force_measure_start_time() {
        let n = node("ReactionForceMeasure { name = GRF start_time = 1 weight = 10 max = 1.4 abs_penalty = 1 }");
        let mut m = build(&n, &model(), &Sample::new(0.0).input()).unwrap();
        let bw = 75.0 * 9.81;
        for i in 1..=20 {
            let mut s = Sample::new(i as f64 * 0.1);
            s.grf[0] = [0.0, 2.0 * bw]; // 2 BW, 0.6 above the limit
            if s.t < 1.0 - 1e-9 {
                s.grf[0][1] = 10.0 * bw; // ignored before start_time
            }
            m.update(&s.input());
        }
        let r = m.result(&EndInfo {
            t_end: 2.0,
            fell: false,
        });
        assert!((r - 0.6).abs() < 1e-9, "{r}");
    }

    #[test]
    fn periodicity_measure_uses_the_cpg_hook() {
        let n = node("CompositeMeasure { PeriodicityMeasure { weight = 5 duration = 12 min_frequency = 0.9 } }");
        let seen = std::cell::Cell::new((0.0, 0.0));
        let f = |d: f64, s: &neuro::PeriodicitySettings| {
            seen.set((d, s.min_frequency));
            1.5
        };
        let m = build_with_cpg(&n, &model(), &Sample::new(0.0).input(), Some(&f)).unwrap();
        assert_eq!(seen.get(), (12.0, 0.9));
        let t = m.terms(&EndInfo {
            t_end: 1.0,
            fell: false,
        });
        assert_eq!(
            (t[0].name.as_str(), t[0].value, t[0].weighted),
            ("Periodicity", 1.5, 7.5)
        );
        assert!(build(&n, &model(), &Sample::new(0.0).input())
            .unwrap_err()
            .contains("CpgController"));
    }

    #[test]
    fn bad_measures_name_file_line_field() {
        let e = build(
            &node("DofMeasure {\n dof = elbow\n }"),
            &model(),
            &Sample::new(0.0).input(),
        )
        .unwrap_err();
        assert!(e.contains("m.scone:2") && e.contains("elbow"), "{e}");
        let e = build(
            &node("GaitMeasure {\n min_velocty = 1\n }"),
            &model(),
            &Sample::new(0.0).input(),
        )
        .unwrap_err();
        assert!(e.contains("m.scone:2") && e.contains("min_velocty"), "{e}");
        let e = build(&node("FooMeasure { }"), &model(), &Sample::new(0.0).input()).unwrap_err();
        assert!(e.contains("FooMeasure"), "{e}");
        let e = build(
            &node("EffortMeasure {\n measure_type = Umberger\n }"),
            &model(),
            &Sample::new(0.0).input(),
        )
        .unwrap_err();
        assert!(e.contains("m.scone:2") && e.contains("Umberger"), "{e}");
    }
}
