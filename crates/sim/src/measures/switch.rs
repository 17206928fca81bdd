//! `SwitchMeasure` (issue 18, a named addition to the study's cost, §3.7.3): 1 when a
//! `switch = periodic` SwitchController handed the muscles to a CPG that had not become
//! periodic on the reflex gait (at `max_switch_time`, or refused with `if_not_periodic =
//! fall`), else 0.
//!
//! Why: with a periodic hand-over, a CPG that never converges is handed over at
//! `max_switch_time`, so it has fewer CPG-driven seconds in which to fall and more of the
//! locked reference reflex gait in the cost; the first periodic study run's optimizer took
//! that way out (11 of its 40 published results were handed over at 10 s unconverged).
//! Ending such a run as a fall (`if_not_periodic = fall`) removes the way out but leaves a
//! flat landscape (9 of 10 full runs' bests fell). A fixed penalty keeps the walking
//! gradient and ranks a converged walker above an unconverged one.

use super::measure::{EndInfo, MeasureType, ParseCtx, Resolved, Running};
use crate::view::StepView;
use serde::Deserialize;
use zml::Node;

#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct SwitchCfg {}

/// `SwitchMeasure` has no settings of its own (name, weight and the common keys only).
pub(crate) fn parse(rest: &Node) -> zml::Result<()> {
    let _: SwitchCfg = zml::from_node(rest)?;
    Ok(())
}

/// The penalty of a hand-over: 1 when it was not periodic.
pub(crate) fn result(periodic_switch: Option<bool>) -> f64 {
    if periodic_switch == Some(false) {
        1.0
    } else {
        0.0
    }
}

/// `SwitchMeasure`'s row of the registry.
pub(super) fn spec(
    _: &Node,
    r: &Node,
    _: &ParseCtx,
) -> zml::Result<(Box<dyn MeasureType>, String)> {
    parse(r)?;
    Ok((Box::new(Switch), "Switch".into()))
}

/// A `SwitchMeasure`: its result is read from the end of the run.
#[derive(Clone, Debug)]
struct Switch;

impl Resolved for Switch {}

impl Running for Switch {
    fn update(&mut self, _: &StepView) -> bool {
        false
    }
    fn result(&self, end: &EndInfo) -> f64 {
        result(end.periodic_switch)
    }
}
