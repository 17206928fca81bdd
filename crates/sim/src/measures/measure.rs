//! What every measure type shares (below the types, which [`super::REGISTRY`] lists): the
//! model facts they read ([`MeasureModel`]), the two traits a type implements
//! ([`MeasureType`] for its parsed block, [`Running`] for one evaluation's state), and the
//! trees built of them ([`MeasureSpec`], [`Measure`]) with the common keys (§3.1) applied.

use super::common::{self, Common};
use crate::view::StepView;
use std::any::Any;
use std::fmt::Debug;
use zml::{Node, Side};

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

    /// Body weight [N].
    pub fn body_weight(&self) -> f64 {
        self.total_mass * self.gravity
    }
}

/// How a simulation ended, for the final results.
#[derive(Clone, Copy, Debug)]
pub struct EndInfo {
    /// Simulated time at the end [s].
    pub t_end: f64,
    /// Whether the run stopped early because of a fall or a non-finite state.
    pub fell: bool,
    /// A `switch = periodic` SwitchController's hand-over: Some(true) after convergence,
    /// Some(false) at `max_switch_time` without it (`SwitchMeasure`); None otherwise.
    pub periodic_switch: Option<bool>,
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

/// What a measure type's parser sees besides its block.
pub struct ParseCtx<'a> {
    pub model: &'a MeasureModel,
    /// The side of a dual-sided composite's copy, if any.
    pub side: Option<Side>,
    /// The measure types a child block may name (a composite's children).
    pub registry: &'a [Row],
}

impl ParseCtx<'_> {
    /// Parses a child measure block (of a composite) on `side`, or on this context's.
    pub fn child(&self, node: &Node, side: Option<Side>) -> zml::Result<MeasureSpec> {
        parse_sided(
            node,
            &ParseCtx {
                model: self.model,
                side: side.or(self.side),
                registry: self.registry,
            },
        )
    }
}

/// A measure type's parser: (block, block without the common keys, context) ⇒ the parsed
/// type and its default name.
pub type ParseFn = fn(&Node, &Node, &ParseCtx) -> zml::Result<(Box<dyn MeasureType>, String)>;

/// One measure type of the registry: its block key and its parser.
#[derive(Clone, Copy)]
pub struct Row {
    pub key: &'static str,
    pub parse: ParseFn,
}

/// A measure type's block, parsed and validated against the model once per objective.
pub trait MeasureType: Debug + Send + Sync + SpecBase {
    /// A fresh running measure for one evaluation. `init` is the state at t = 0; `cpg` is
    /// the evaluation's CPG (alone or inside a `SwitchController`).
    fn instantiate(
        &self,
        model: &MeasureModel,
        init: &StepView,
        cpg: Option<&neuro::CpgController>,
    ) -> zml::Result<Box<dyn Running>>;

    /// Whether the type needs the scenario's CPG (`PeriodicityMeasure`).
    fn needs_cpg(&self) -> bool {
        false
    }

    /// An error when the type needs a CPG and `has_cpg` is false.
    fn check_cpg(&self, _has_cpg: bool) -> zml::Result<()> {
        Ok(())
    }

    /// Whether the default name already carries the side (a DOF's name), so that a
    /// dual-sided copy adds no suffix.
    fn name_has_side(&self) -> bool {
        false
    }
}

/// A measure type resolved against the model when parsed, which is its own fresh state
/// (`DofMeasure`, `ReactionForceMeasure`, `StepMeasure`, `SwitchMeasure`): its [`MeasureType`]
/// is a copy.
pub trait Resolved: Running + Clone + Sync + 'static {
    /// As [`MeasureType::name_has_side`].
    fn name_has_side(&self) -> bool {
        false
    }
}

impl<T: Resolved> MeasureType for T {
    fn instantiate(
        &self,
        _: &MeasureModel,
        _: &StepView,
        _: Option<&neuro::CpgController>,
    ) -> zml::Result<Box<dyn Running>> {
        Ok(Box::new(self.clone()))
    }
    fn name_has_side(&self) -> bool {
        Resolved::name_has_side(self)
    }
}

/// A measure type's state over one evaluation.
pub trait Running: Debug + Send + RunningBase {
    /// Sees every control step, also outside the active window (`EffortMeasure`'s distance).
    fn track(&mut self, _inp: &StepView) {}

    /// Feeds one control step inside the active window; true requests termination.
    fn update(&mut self, inp: &StepView) -> bool;

    /// Raw result (before offset, threshold and weight).
    fn result(&self, end: &EndInfo) -> f64;

    /// Whether the measure detected a fall.
    fn fell(&self) -> bool {
        false
    }

    /// One control step: [`Running::track`], then [`Running::update`] when the measure is
    /// `active`. One dynamic call per measure and step (the two inside are static).
    #[inline]
    fn step(&mut self, inp: &StepView, active: bool) -> bool {
        self.track(inp);
        active && self.update(inp)
    }

    /// A composite's children (their terms are reported, not the composite's).
    fn children(&self) -> Option<&[Measure]> {
        None
    }
}

/// Cloning and downcasting for every [`MeasureType`] (implemented for all `Clone` types).
pub trait SpecBase {
    fn clone_spec(&self) -> Box<dyn MeasureType>;
    fn as_any(&self) -> &dyn Any;
}

impl<T: MeasureType + Clone + 'static> SpecBase for T {
    fn clone_spec(&self) -> Box<dyn MeasureType> {
        Box::new(self.clone())
    }
    fn as_any(&self) -> &dyn Any {
        self
    }
}

/// Cloning for every [`Running`] (implemented for all `Clone` types).
pub trait RunningBase {
    fn clone_running(&self) -> Box<dyn Running>;
}

impl<T: Running + Clone + 'static> RunningBase for T {
    fn clone_running(&self) -> Box<dyn Running> {
        Box::new(self.clone())
    }
}

impl Clone for Box<dyn MeasureType> {
    fn clone(&self) -> Self {
        self.clone_spec()
    }
}

impl Clone for Box<dyn Running> {
    fn clone(&self) -> Self {
        self.clone_running()
    }
}

/// A measure tree as written, validated against the model; instantiate it per evaluation.
#[derive(Clone, Debug)]
pub struct MeasureSpec {
    /// Unique among its siblings (`name`, or the type's default, plus the side suffix).
    pub name: String,
    pub common: Common,
    pub(super) kind: Box<dyn MeasureType>,
}

/// Parses a measure block of one of `ctx.registry`'s types (errors name file, line and
/// field).
pub fn parse_sided(node: &Node, ctx: &ParseCtx) -> zml::Result<MeasureSpec> {
    let (cnode, rest) = common::split(node);
    let (common, name) = common::parse(node, &cnode)?;
    let key = node.key.as_str();
    let parse = match ctx.registry.iter().find(|r| r.key == key) {
        Some(r) => r.parse,
        None if key == "RangePenalty" => return Err(node.error("RangePenalty is not a measure")),
        None => {
            return Err(node.error(format!(
                "unknown measure type `{key}` ({})",
                ctx.registry
                    .iter()
                    .map(|r| r.key)
                    .collect::<Vec<_>>()
                    .join(", ")
            )))
        }
    };
    let (kind, default_name) = parse(node, &rest, ctx)?;
    let suffix = ctx.side.map_or("", Side::suffix);
    let name = match name {
        Some(n) => format!("{n}{suffix}"),
        // A DOF's own name already carries its side.
        None if kind.name_has_side() => default_name,
        None => format!("{default_name}{suffix}"),
    };
    Ok(MeasureSpec { name, common, kind })
}

impl MeasureSpec {
    /// Whether the tree holds a `PeriodicityMeasure` (it needs the scenario's CPG).
    pub fn needs_cpg(&self) -> bool {
        self.kind.needs_cpg()
    }

    /// An error when the tree holds a `PeriodicityMeasure` but the scenario has no CPG.
    pub fn check_cpg(&self, has_cpg: bool) -> zml::Result<()> {
        self.kind.check_cpg(has_cpg)
    }

    /// A fresh measure for one simulation. `init` is the state at t = 0 (GaitMeasure stores
    /// the initial COM height, EffortMeasure the initial COM position); `cpg` is the
    /// evaluation's CPG (alone or inside a `SwitchController`), for `PeriodicityMeasure`.
    pub fn instantiate(
        &self,
        model: &MeasureModel,
        init: &StepView,
        cpg: Option<&neuro::CpgController>,
    ) -> zml::Result<Measure> {
        Ok(Measure {
            name: self.name.clone(),
            common: self.common.clone(),
            kind: self.kind.instantiate(model, init, cpg)?,
        })
    }
}

/// A running measure (tree).
#[derive(Clone, Debug)]
pub struct Measure {
    pub name: String,
    pub common: Common,
    kind: Box<dyn Running>,
}

impl Measure {
    /// Feeds one control step; returns true if the measure requests termination.
    pub fn update(&mut self, inp: &StepView) -> bool {
        let active = self.common.active(inp.t);
        self.kind.step(inp, active)
    }

    /// Raw result (before offset, threshold and weight).
    pub fn result(&self, end: &EndInfo) -> f64 {
        self.kind.result(end)
    }

    /// Weighted result: the fitness contribution.
    pub fn weighted(&self, end: &EndInfo) -> f64 {
        self.common.weighted(self.result(end))
    }

    /// Leaf terms, named `parent.child` below the top level.
    pub fn terms(&self, end: &EndInfo) -> Vec<Term> {
        let mut out = Vec::new();
        match self.kind.children() {
            Some(kids) => {
                for k in kids {
                    k.collect(end, "", &mut out);
                }
            }
            None => self.collect(end, "", &mut out),
        }
        out
    }

    fn collect(&self, end: &EndInfo, prefix: &str, out: &mut Vec<Term>) {
        let name = format!("{prefix}{}", self.name);
        match self.kind.children() {
            Some(kids) => {
                for k in kids {
                    k.collect(end, &format!("{name}."), out);
                }
            }
            None => {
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
        self.kind.fell()
    }
}
