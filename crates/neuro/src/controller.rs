//! The `Controller` trait and the builder that dispatches on a `.scone` block key.

use std::any::Any;

use crate::excitation::Excitations;
use crate::par::ParCtx;
use crate::sensors::{ModelInfo, SensorHistory, Side};
use zml::Node;

/// A controller: reads the sensor history, adds excitation contributions.
///
/// Per control step (SCONE §1): push the snapshot at `t` into the [`SensorHistory`],
/// [`Excitations::clear`], call `update(t, …)` on each controller, [`Excitations::finish`],
/// then hold `total` for the step. Several controllers may add into one `Excitations`.
pub trait Controller: Send {
    /// Adds this controller's contributions for the control step starting at `t` [s].
    /// `history` holds the frame at `t` as its newest frame. Allocation-free.
    fn update(&mut self, t: f64, history: &SensorHistory, out: &mut Excitations);

    /// Longest sensor look-back [s]; size the [`SensorHistory`] to cover it.
    fn max_delay(&self) -> f64;

    /// Names of the values [`Controller::channel_values`] writes (for logs).
    fn channel_names(&self) -> Vec<String> {
        Vec::new()
    }

    /// Current internal values (gait states, neuron outputs, …), one per channel name.
    fn channel_values(&self, _out: &mut [f64]) {}

    /// Back to the state right after building (new simulation).
    fn reset(&mut self);

    /// For downcasting to the concrete type (e.g. [`crate::CpgController`]).
    fn as_any(&self) -> &dyn Any;

    /// Mutable downcasting (e.g. [`crate::SwitchController::set_switch_time`]); every
    /// controller of this crate returns `Some`.
    fn as_any_mut(&mut self) -> Option<&mut dyn Any> {
        None
    }
}

/// The side and naming context a controller is created in (SCONE `Location`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Location {
    pub side: Option<Side>,
    pub symmetric: bool,
}

/// The block keys [`build_controller`] knows.
pub const CONTROLLER_KEYS: [&str; 4] = [
    "GaitStateController",
    "ReflexController",
    "CpgController",
    "SwitchController",
];

/// Builds the controller written in `node`: a `GaitStateController { … }`,
/// `ReflexController { … }`, `CpgController { … }` or `SwitchController { … }` block
/// (see [`crate::switch`]), or a file root holding
/// exactly one of them. Free parameters (`~mean~std<min,max>`) are requested from
/// `params` in SCONE's creation order.
pub fn build_controller(
    node: &Node,
    info: &ModelInfo,
    params: &mut dyn optim::Params,
) -> zml::Result<Box<dyn Controller>> {
    let node = controller_block(node)?;
    let mut ctx = ParCtx::new(params);
    build_in(
        node,
        info,
        &mut ctx,
        Location {
            side: None,
            symmetric: true,
        },
    )
}

/// The controller block itself, or the single controller block of a file root.
pub(crate) fn controller_block(node: &Node) -> zml::Result<&Node> {
    if !node.key.is_empty() {
        return Ok(node);
    }
    let mut found = node
        .children
        .iter()
        .filter(|c| CONTROLLER_KEYS.contains(&c.key.as_str()));
    match (found.next(), found.next()) {
        (Some(c), None) => Ok(c),
        (None, _) if node.children.len() == 1 => Ok(&node.children[0]),
        (None, _) => Err(node.error(format!(
            "no controller block ({})",
            CONTROLLER_KEYS.join(", ")
        ))),
        (Some(_), Some(c)) => Err(c.error("more than one controller block")),
    }
}

pub(crate) fn build_in(
    node: &Node,
    info: &ModelInfo,
    ctx: &mut ParCtx,
    loc: Location,
) -> zml::Result<Box<dyn Controller>> {
    match node.key.as_str() {
        "GaitStateController" => Ok(Box::new(crate::gait_state::GaitStateController::build(
            node, info, ctx,
        )?)),
        "ReflexController" => Ok(Box::new(crate::reflex::ReflexController::build(
            node, info, ctx, loc,
        )?)),
        "CpgController" => Ok(Box::new(crate::cpg::CpgController::build_ctx(
            node, info, ctx,
        )?)),
        "SwitchController" => Ok(Box::new(crate::switch::SwitchController::build_ctx(
            node, info, ctx,
        )?)),
        k => Err(node.error(format!(
            "unknown controller `{k}` (known: {})",
            CONTROLLER_KEYS.join(", ")
        ))),
    }
}
