//! The reflex-to-CPG hand-over of the study's initial conditions (§3.7.3): a reflex
//! controller drives the model while the CPG runs in parallel, entrained through the IP
//! type II feed (§3.4), and converges to its limit cycle; from `switch_time` on, the CPG
//! controller drives the muscles.
//!
//! Block syntax:
//! ```text
//! SwitchController {
//!     switch_time = 5              # [s]; a constant or a parameter spec (`~5<2,10>`); default 5
//!     << controllers/ControllerGH2010M18.scone >>   # the reflex controller (GaitStateController
//!                                                   # or ReflexController block)
//!     CpgController { network = networks/ubg.zml … }
//! }
//! ```
//! Parameters are requested in this order, without a prefix (so SCONE's `.par` names of
//! the reflex controller apply unchanged, e.g. a locked `gh2010.par`): the reflex
//! controller's, then the CPG's, then `switch_time` (only if written as a free spec).
//!
//! Both children are updated every control step with the same `t` and history; only the
//! active one writes into the caller's [`Excitations`] (the other into a scratch buffer),
//! so the CPG state at the switch is exactly that of a CPG run alone on the same sensor
//! sequence. The switch time can be overridden after building
//! ([`SwitchController::set_switch_time`]) for the robustness check of §3.7.4.
//!
//! **Switch once periodic (§3.7.3: "once stable periodic behavior is achieved, control is
//! switched").** `switch = periodic` replaces the fixed time by a convergence test of the
//! entrained CPG on a Poincaré section: at every stance onset of the right leg (vertical
//! GRF rising above the CPG's stance threshold, §3.5) the network state u is compared
//! with the previous onset's. The stride has converged when every neuron's change is
//! below `convergence_tolerance` × its range over the stride (floored at 1e-3) and the
//! stride period changed by less than `convergence_tolerance`. The CPG takes over at the
//! control step after the onset that completes `converged_strides` converged strides in a
//! row, not before `min_switch_time`. At `max_switch_time` without convergence it takes
//! over regardless (`if_not_periodic = switch`), or the simulation ends there as a fall
//! (`if_not_periodic = fall`, [`SwitchController::gave_up`]): the study's condition is not
//! met, and a candidate must not gain a later hand-over (fewer CPG-driven seconds to fall
//! in, more of the reference reflex gait in the cost) by never converging.
//! ```text
//! SwitchController {
//!     switch = periodic            # fixed (default: at switch_time) | periodic
//!     min_switch_time = 2          # [s] earliest switch; default 2
//!     max_switch_time = 10         # [s] latest switch; default 10
//!     converged_strides = 3        # consecutive converged strides; default 3
//!     convergence_tolerance = 0.04 # [-] default 0.04 (the periodicity tolerance, §3.7.1)
//!     if_not_periodic = switch     # at max_switch_time: switch (default) | fall
//!     …
//! }
//! ```
//! [`SwitchController::switched_at`] tells when it switched. `set_switch_time` returns a
//! periodic switch to a fixed one (the robustness check varies the switch time itself).
//!
//! **Cost window.** The controller only decides who drives; the measures of a
//! `SimulationObjective` run over the whole simulation, so the reflex-driven seconds before
//! the switch count towards the cost (cost of transport, activation, velocity), as SCONE
//! evaluates a whole simulation. Those seconds are the locked reference reflex gait, the
//! same for every candidate up to its switch; with `switch = periodic` their number
//! differs between candidates (documented in `models/study/README.md`).

use std::any::Any;

use crate::build::build_in;
use crate::controller::{Controller, Location};
use crate::cpg::CpgController;
use crate::excitation::Excitations;
use crate::par::ParCtx;
use crate::sensors::{ModelInfo, SensorHistory};
use zml::Node;

/// Switch time when the block gives none [s].
pub const DEFAULT_SWITCH_TIME: f64 = 5.0;

/// When the CPG takes over (module doc).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SwitchRule {
    /// At `switch_time`.
    Fixed,
    /// Once the entrained CPG is periodic (Poincaré section at right-leg stance onset).
    Periodic {
        /// Earliest and latest switch [s].
        min_time: f64,
        max_time: f64,
        /// Consecutive converged strides required.
        strides: usize,
        /// Relative change allowed per stride [-].
        tolerance: f64,
        /// At `max_time` without convergence: end the simulation as a fall (else switch).
        fall_if_not_periodic: bool,
    },
}

/// The switch settings of a `SwitchController` block, read without building its
/// controllers: the one reading of the block for the controller and for the study's
/// robustness check (module doc for the keys and their defaults).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SwitchSettings {
    /// When the CPG takes over.
    pub rule: SwitchRule,
    /// `switch_time` as written [s]: the constant, or the mean of a parameter spec (the
    /// controller takes the evaluated point's value); [`DEFAULT_SWITCH_TIME`] when absent;
    /// `None` when it is neither (a reference to another parameter, or malformed: the
    /// controller's parameter reading names the error).
    pub switch_time: Option<f64>,
}

impl SwitchSettings {
    /// Reads the switch keys of `node` (a `SwitchController` block); errors name the key.
    pub fn from_node(node: &Node) -> zml::Result<SwitchSettings> {
        let periodic_keys = [
            "min_switch_time",
            "max_switch_time",
            "converged_strides",
            "convergence_tolerance",
            "if_not_periodic",
        ];
        let rule = match node.opt_str("switch")? {
            None | Some("fixed") => {
                if let Some(k) = periodic_keys.iter().find_map(|k| node.get(k)) {
                    return Err(k.error("applies to `switch = periodic` only"));
                }
                SwitchRule::Fixed
            }
            Some("periodic") => {
                if let Some(k) = node.get("switch_time") {
                    return Err(k.error(
                        "`switch = periodic` switches on convergence (use min_switch_time / max_switch_time)",
                    ));
                }
                let min_time = node
                    .opt_f64("min_switch_time")?
                    .unwrap_or(DEFAULT_MIN_SWITCH_TIME);
                let max_time = node
                    .opt_f64("max_switch_time")?
                    .unwrap_or(DEFAULT_MAX_SWITCH_TIME);
                if !(min_time.is_finite() && min_time >= 0.0) {
                    return Err(node
                        .req("min_switch_time")?
                        .error("must be a finite time ≥ 0 [s]"));
                }
                if !(max_time.is_finite() && max_time >= min_time) {
                    let at = node.get("max_switch_time").unwrap_or(node);
                    return Err(at.error(format!(
                        "must be finite and ≥ min_switch_time ({min_time} s)"
                    )));
                }
                let strides = match node.opt_f64("converged_strides")? {
                    None => DEFAULT_CONVERGED_STRIDES,
                    Some(v) if v >= 1.0 && v <= 1000.0 && v.fract() == 0.0 => v as usize,
                    Some(_) => {
                        return Err(node
                            .req("converged_strides")?
                            .error("must be a whole number in 1..=1000"))
                    }
                };
                let tolerance = node
                    .opt_f64("convergence_tolerance")?
                    .unwrap_or(DEFAULT_CONVERGENCE_TOLERANCE);
                if !(tolerance.is_finite() && tolerance > 0.0) {
                    return Err(node.req("convergence_tolerance")?.error("must be > 0"));
                }
                let fall_if_not_periodic = match node.opt_str("if_not_periodic")? {
                    None | Some("switch") => false,
                    Some("fall") => true,
                    Some(other) => {
                        return Err(node
                            .req("if_not_periodic")?
                            .error(format!("`{other}`: expected switch or fall")))
                    }
                };
                SwitchRule::Periodic {
                    min_time,
                    max_time,
                    strides,
                    tolerance,
                    fall_if_not_periodic,
                }
            }
            Some(other) => {
                return Err(node
                    .req("switch")?
                    .error(format!("`{other}`: expected fixed or periodic")))
            }
        };
        let switch_time = match node.get("switch_time") {
            None => Some(DEFAULT_SWITCH_TIME),
            Some(n) => match optim::parse_spec(n.text()?, optim::AutoStd::default()) {
                Ok(optim::Spec::Const(v)) | Ok(optim::Spec::Free { mean: v, .. }) => Some(v),
                _ => None,
            },
        };
        Ok(SwitchSettings { rule, switch_time })
    }
}

/// Default convergence settings of `switch = periodic`.
pub const DEFAULT_MIN_SWITCH_TIME: f64 = 2.0;
pub const DEFAULT_MAX_SWITCH_TIME: f64 = 10.0;
pub const DEFAULT_CONVERGED_STRIDES: usize = 3;
pub const DEFAULT_CONVERGENCE_TOLERANCE: f64 = 0.04;
/// Floor of a neuron's per-stride range in the convergence test [-].
const RANGE_FLOOR: f64 = 1e-3;

/// One stride's comparison on the Poincaré section ([`PoincareSection::last`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StrideComparison {
    /// Time of the stance onset that ended the stride [s].
    pub t: f64,
    /// Stride period [s].
    pub period: f64,
    /// Relative change of the period against the previous stride's [-] (None for the
    /// first stride, which has no previous period).
    pub period_change: Option<f64>,
    /// The neuron whose state changed most, relative to its range over the stride (floored
    /// at 1e-3), and that relative change [-].
    pub worst_neuron: usize,
    pub worst_deviation: f64,
    /// Whether the stride converged (every neuron and the period within the tolerance).
    pub converged: bool,
    /// Whether every neuron's state was within the tolerance (the period aside).
    pub state_converged: bool,
}

/// Whether stride period `period` [s] is within `tol` (relative) of the previous `prev` [s]:
/// the period half of the convergence test (module doc).
pub fn period_within(prev: f64, period: f64, tol: f64) -> bool {
    (period - prev).abs() < tol * prev.max(period)
}

/// The relative change of the stride period from `prev` to `period` [-].
pub fn period_change(prev: f64, period: f64) -> f64 {
    (period - prev).abs() / prev.max(period)
}

/// The convergence test of `switch = periodic` (module doc): the network state at
/// successive right-leg stance onsets. Public so that a diagnostic can ask, of a fixed
/// switch, whether the same criterion held at the switch time (issue 18). Preallocated;
/// [`PoincareSection::observe`] does not allocate.
#[derive(Clone, Debug)]
pub struct PoincareSection {
    /// u at the last right-leg stance onset, and its time [s].
    section: Vec<f64>,
    onset: Option<f64>,
    /// Previous stride period [s].
    period: Option<f64>,
    /// Per-neuron min and max of u since the last onset.
    lo: Vec<f64>,
    hi: Vec<f64>,
    was_stance: bool,
    converged: usize,
    compared: usize,
    onsets: usize,
    last: Option<StrideComparison>,
    pending: bool,
}

impl PoincareSection {
    /// A section for a network of `n` neurons.
    pub fn new(n: usize) -> Self {
        PoincareSection {
            section: vec![0.0; n],
            onset: None,
            period: None,
            lo: vec![f64::INFINITY; n],
            hi: vec![f64::NEG_INFINITY; n],
            was_stance: false,
            converged: 0,
            compared: 0,
            onsets: 0,
            last: None,
            pending: false,
        }
    }

    /// Back to the state before the first onset.
    pub fn reset(&mut self) {
        let n = self.section.len();
        *self = PoincareSection::new(n);
    }

    /// Consecutive converged strides up to now.
    pub fn converged(&self) -> usize {
        self.converged
    }

    /// Strides compared so far (every stride after the first onset).
    pub fn compared(&self) -> usize {
        self.compared
    }

    /// Right-leg stance onsets seen so far.
    pub fn onsets(&self) -> usize {
        self.onsets
    }

    /// The last stride's comparison (None before the second onset).
    pub fn last(&self) -> Option<&StrideComparison> {
        self.last.as_ref()
    }

    /// After the CPG's update at `t` with state `u` and right-leg stance `stance`: true
    /// when the stride that ended now completes `strides` converged strides in a row
    /// (tolerance `tol`, relative).
    pub fn observe(&mut self, t: f64, u: &[f64], stance: bool, strides: usize, tol: f64) -> bool {
        for ((lo, hi), &ui) in self.lo.iter_mut().zip(&mut self.hi).zip(u) {
            *lo = lo.min(ui);
            *hi = hi.max(ui);
        }
        let onset = stance && !self.was_stance;
        self.was_stance = stance;
        if !onset {
            return false;
        }
        self.onsets += 1;
        if let Some(t0) = self.onset {
            let period = t - t0;
            let mut state_ok = true;
            let (mut worst_neuron, mut worst_deviation) = (0, f64::NEG_INFINITY);
            for (i, &ui) in u.iter().enumerate() {
                let range = (self.hi[i] - self.lo[i]).max(RANGE_FLOOR);
                let du = (ui - self.section[i]).abs();
                state_ok &= du < tol * range;
                if du / range > worst_deviation {
                    (worst_neuron, worst_deviation) = (i, du / range);
                }
            }
            let period_ok = self.period.is_some_and(|p| period_within(p, period, tol));
            let converged = state_ok && period_ok;
            self.converged = if converged { self.converged + 1 } else { 0 };
            self.compared += 1;
            self.last = Some(StrideComparison {
                t,
                period,
                period_change: self.period.map(|p| period_change(p, period)),
                worst_neuron,
                worst_deviation,
                converged,
                state_converged: state_ok,
            });
            self.period = Some(period);
        }
        self.onset = Some(t);
        self.section.copy_from_slice(u);
        self.lo.iter_mut().for_each(|v| *v = f64::INFINITY);
        self.hi.iter_mut().for_each(|v| *v = f64::NEG_INFINITY);
        self.converged >= strides
    }
}

/// Reflex controller before the switch, CPG controller from then on (§3.7.3).
pub struct SwitchController {
    reflex: Box<dyn Controller>,
    cpg: CpgController,
    /// Time from which the CPG drives the muscles [s] (`SwitchRule::Fixed`).
    switch_time: f64,
    rule: SwitchRule,
    convergence: PoincareSection,
    switched_at: Option<f64>,
    /// Where the inactive child writes.
    scratch: Excitations,
    cpg_active: bool,
    /// `if_not_periodic = fall` reached `max_switch_time` unconverged.
    gave_up: bool,
    /// `switch = periodic`: whether the hand-over came after convergence (true) or at
    /// `max_switch_time` without it (false); None before the switch and for a fixed switch.
    handover_periodic: Option<bool>,
    n_reflex_channels: usize,
    n_cpg_channels: usize,
}

const OWN_KEYS: [&str; 11] = [
    "name",
    "switch_time",
    "switch",
    "min_switch_time",
    "max_switch_time",
    "converged_strides",
    "convergence_tolerance",
    "if_not_periodic",
    "auto_std_factor",
    "auto_std_offset",
    "auto_std_minimum",
];

impl SwitchController {
    /// Builds a `SwitchController { … }` block; see the module doc.
    pub fn build(
        node: &Node,
        info: &ModelInfo,
        params: &mut dyn optim::Params,
    ) -> zml::Result<Self> {
        let mut ctx = ParCtx::new(params);
        Self::build_ctx(node, info, &mut ctx)
    }

    pub(crate) fn build_ctx(node: &Node, info: &ModelInfo, ctx: &mut ParCtx) -> zml::Result<Self> {
        ctx.with_auto_std(node, |ctx| Self::build_inner(node, info, ctx))
    }

    fn build_inner(node: &Node, info: &ModelInfo, ctx: &mut ParCtx) -> zml::Result<Self> {
        let mut reflex_node = None;
        let mut cpg_node = None;
        for c in &node.children {
            match c.key.as_str() {
                k if OWN_KEYS.contains(&k) => {}
                "CpgController" if cpg_node.is_none() => cpg_node = Some(c),
                "CpgController" => {
                    return Err(c.error("a SwitchController holds one CpgController"))
                }
                "GaitStateController" | "ReflexController" if reflex_node.is_none() => {
                    reflex_node = Some(c)
                }
                "GaitStateController" | "ReflexController" => {
                    return Err(c.error("a SwitchController holds one reflex controller"))
                }
                k => {
                    return Err(c.error(format!(
                        "unknown key `{k}` in `SwitchController` (known: {}, GaitStateController, \
                         ReflexController, CpgController)",
                        OWN_KEYS.join(", ")
                    )))
                }
            }
        }
        let reflex_node = reflex_node.ok_or_else(|| {
            node.error("SwitchController needs a reflex controller (GaitStateController or ReflexController)")
        })?;
        let cpg_node =
            cpg_node.ok_or_else(|| node.error("SwitchController needs a CpgController"))?;
        // SCONE order: the reflex controller's parameters first, then the CPG's.
        let top = Location {
            side: None,
            symmetric: true,
        };
        let reflex = build_in(reflex_node, info, ctx, top)?;
        let cpg = CpgController::build_ctx(cpg_node, info, ctx)?;
        let switch_time = ctx.get_opt(node, "switch_time", "switch_time", DEFAULT_SWITCH_TIME)?;
        if switch_time.is_nan() {
            return Err(node.req("switch_time")?.error("not a number"));
        }
        let SwitchSettings { rule, .. } = SwitchSettings::from_node(node)?;
        Ok(SwitchController {
            rule,
            convergence: PoincareSection::new(cpg.network.len()),
            switched_at: None,
            n_reflex_channels: reflex.channel_names().len(),
            n_cpg_channels: cpg.channel_names().len(),
            reflex,
            cpg,
            switch_time,
            scratch: Excitations::new(info.muscle_names.len()),
            cpg_active: false,
            gave_up: false,
            handover_periodic: None,
        })
    }

    /// Time from which the CPG drives the muscles [s] (`switch = fixed`; with `switch =
    /// periodic` see [`SwitchController::switched_at`]).
    pub fn switch_time(&self) -> f64 {
        self.switch_time
    }

    /// The switch rule.
    pub fn rule(&self) -> SwitchRule {
        self.rule
    }

    /// The converged strides in a row and the relative tolerance [-] of the convergence
    /// test: `switch = periodic`'s, or for a fixed switch the defaults.
    pub fn section_settings(&self) -> (usize, f64) {
        match self.rule {
            SwitchRule::Periodic {
                strides, tolerance, ..
            } => (strides, tolerance),
            SwitchRule::Fixed => (DEFAULT_CONVERGED_STRIDES, DEFAULT_CONVERGENCE_TOLERANCE),
        }
    }

    /// The convergence test on the entrained CPG before the switch, as the controller ran
    /// it: at its update times, with [`Self::section_settings`] (for a fixed switch too, as
    /// a diagnostic that decides nothing).
    pub fn convergence(&self) -> &PoincareSection {
        &self.convergence
    }

    /// Time of the first control step the CPG drove [s] (None before the switch).
    pub fn switched_at(&self) -> Option<f64> {
        self.switched_at
    }

    /// Overrides the switch time [s] (§3.7.4: re-simulate with several switch times).
    /// `f64::INFINITY` keeps the reflex controller in charge (e.g. to record the reference
    /// gait of the mimic step); NaN is refused.
    pub fn set_switch_time(&mut self, t: f64) -> Result<(), String> {
        if t.is_nan() {
            return Err("switch time is NaN".into());
        }
        self.switch_time = t;
        self.rule = SwitchRule::Fixed;
        Ok(())
    }

    /// Whether `if_not_periodic = fall` reached `max_switch_time` without convergence: the
    /// simulation must end as a fall (the reflex controller still drove this step).
    pub fn gave_up(&self) -> bool {
        self.gave_up
    }

    /// `switch = periodic`: Some(true) once the CPG took over after converging, Some(false)
    /// when it took over (or was refused, `if_not_periodic = fall`) at `max_switch_time`
    /// without converging; None before that and for a fixed switch (`SwitchMeasure`).
    pub fn handover_periodic(&self) -> Option<bool> {
        self.handover_periodic
    }

    /// Whether the CPG drove the muscles in the last update.
    pub fn cpg_active(&self) -> bool {
        self.cpg_active
    }

    /// The CPG child (runs in parallel before the switch).
    pub fn cpg(&self) -> &CpgController {
        &self.cpg
    }

    pub fn cpg_mut(&mut self) -> &mut CpgController {
        &mut self.cpg
    }

    /// The reflex child.
    pub fn reflex(&self) -> &dyn Controller {
        self.reflex.as_ref()
    }

    /// `c` as a `SwitchController`, if it is one.
    pub fn of(c: &dyn Controller) -> Option<&SwitchController> {
        c.as_any().downcast_ref()
    }

    pub fn of_mut(c: &mut dyn Controller) -> Option<&mut SwitchController> {
        c.as_any_mut()?.downcast_mut()
    }
}

/// The CPG of a controller: the controller itself if it is a [`CpgController`], or the
/// CPG child of a [`SwitchController`] (e.g. for the periodicity measure, §3.7.1).
pub fn cpg_of(c: &dyn Controller) -> Option<&CpgController> {
    match c.as_any().downcast_ref::<CpgController>() {
        Some(cpg) => Some(cpg),
        None => SwitchController::of(c).map(SwitchController::cpg),
    }
}

/// Mutable [`cpg_of`] (e.g. to write mimic-fit weights, [`crate::mimic::MimicFit::apply`]).
pub fn cpg_of_mut(c: &mut dyn Controller) -> Option<&mut CpgController> {
    let any = c.as_any_mut()?;
    if any.is::<CpgController>() {
        return any.downcast_mut::<CpgController>();
    }
    any.downcast_mut::<SwitchController>()
        .map(SwitchController::cpg_mut)
}

impl Controller for SwitchController {
    fn update(&mut self, t: f64, history: &SensorHistory, out: &mut Excitations) {
        self.cpg_active = match self.rule {
            SwitchRule::Fixed => t >= self.switch_time,
            SwitchRule::Periodic {
                max_time,
                fall_if_not_periodic,
                ..
            } => {
                let converged = self.cpg_active || self.convergence.pending;
                if !converged && t >= max_time && fall_if_not_periodic {
                    self.gave_up = true;
                    self.handover_periodic = Some(false);
                }
                let active = converged || (t >= max_time && !fall_if_not_periodic);
                if active && !self.cpg_active {
                    self.handover_periodic = Some(converged);
                }
                active
            }
        };
        if self.cpg_active && self.switched_at.is_none() {
            self.switched_at = Some(t);
        }
        self.scratch.clear();
        // Both children see every step (the CPG entrains before the switch, §3.7.3);
        // only the active one drives the muscles.
        if self.cpg_active {
            self.reflex.update(t, history, &mut self.scratch);
            self.cpg.update(t, history, out);
        } else {
            self.reflex.update(t, history, out);
            self.cpg.update(t, history, &mut self.scratch);
            // The test runs for a fixed switch too: not to switch, but so that a report can
            // say whether the CPG was periodic at the switch (`sim::cpg::CpgObserver`).
            let (strides, tolerance) = self.section_settings();
            let done = self.convergence.observe(
                t,
                &self.cpg.state.u,
                self.cpg.stance[0],
                strides,
                tolerance,
            );
            if let SwitchRule::Periodic { min_time, .. } = self.rule {
                self.convergence.pending = done && t >= min_time;
            }
        }
    }

    fn max_delay(&self) -> f64 {
        self.reflex.max_delay().max(self.cpg.max_delay())
    }

    fn delay_uses(&self, out: &mut Vec<crate::controller::DelayUse>) {
        self.reflex.delay_uses(out);
        self.cpg.delay_uses(out);
    }

    /// `switch.cpg_active` (1 = CPG drives the muscles), then the reflex controller's
    /// channels, then the CPG's (both live throughout).
    fn channel_names(&self) -> Vec<String> {
        let mut v = vec!["switch.cpg_active".to_string()];
        v.extend(self.reflex.channel_names());
        v.extend(self.cpg.channel_names());
        v
    }

    fn channel_values(&self, out: &mut [f64]) {
        let Some((first, rest)) = out.split_first_mut() else {
            return;
        };
        *first = if self.cpg_active { 1.0 } else { 0.0 };
        let nr = self.n_reflex_channels.min(rest.len());
        let (r, c) = rest.split_at_mut(nr);
        self.reflex.channel_values(r);
        let nc = self.n_cpg_channels.min(c.len());
        self.cpg.channel_values(&mut c[..nc]);
    }

    fn reset(&mut self) {
        self.reflex.reset();
        self.cpg.reset();
        self.cpg_active = false;
        self.gave_up = false;
        self.handover_periodic = None;
        self.switched_at = None;
        self.convergence.reset();
    }

    fn run_status(&self) -> crate::controller::RunStatus {
        crate::controller::RunStatus {
            gave_up: self.gave_up,
            handover_periodic: self.handover_periodic,
        }
    }

    fn as_any(&self) -> &dyn Any {
        self
    }

    fn as_any_mut(&mut self) -> Option<&mut dyn Any> {
        Some(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tests::{build_cpg, h0918_info, load_controller, parse, synthetic_gait};
    use crate::{build_controller, Sensors};

    const GH2010: &str = "models/controllers/ControllerGH2010M18.scone";

    fn switch_block(switch_time: &str) -> zml::Node {
        parse(&format!(
            "SwitchController {{ switch_time = {switch_time} << controllers/ControllerGH2010M18.scone >> \
             CpgController {{ network = networks/ubg.zml }} }}"
        ))
    }

    fn names(sp: &optim::SearchPoint) -> Vec<String> {
        sp.infos.iter().map(|p| p.name.clone()).collect()
    }

    fn frames() -> Vec<Sensors> {
        synthetic_gait(&h0918_info(), 3.0, 0.005, 0.89, -0.105)
    }

    #[test]
    fn reflex_drives_before_the_switch_and_the_cpg_after() {
        let info = h0918_info();
        let mut sp = optim::SearchPoint::new();
        let mut sw = build_controller(&switch_block("1.5"), &info, &mut sp).unwrap();
        // The same two controllers, each alone.
        let mut sp_r = optim::SearchPoint::new();
        let mut reflex = load_controller(GH2010, &mut sp_r);
        let (mut cpg, sp_c) = build_cpg("networks/ubg.zml", "");
        // Parameters: reflex first (SCONE order, unprefixed), then the CPG's.
        assert_eq!(names(&sp), [names(&sp_r), names(&sp_c)].concat());
        assert!((sw.max_delay() - reflex.max_delay().max(cpg.max_delay())).abs() < 1e-15);

        let ch_names = sw.channel_names();
        assert_eq!(ch_names[0], "switch.cpg_active");
        assert_eq!(
            ch_names.len(),
            1 + reflex.channel_names().len() + cpg.channel_names().len()
        );
        let mut ch = vec![f64::NAN; ch_names.len()];
        let mut h = SensorHistory::new(&info, sw.max_delay(), 0.005);
        let n = info.muscle_names.len();
        let (mut e_sw, mut e_r, mut e_c) = (
            Excitations::new(n),
            Excitations::new(n),
            Excitations::new(n),
        );
        let (mut before, mut after, mut differ, mut checked_state) = (0, 0, 0, false);
        for f in frames() {
            h.push(&f).unwrap();
            for (c, e) in [(&mut sw, &mut e_sw), (&mut reflex, &mut e_r)] {
                e.clear();
                c.update(f.t, &h, e);
                e.finish();
            }
            e_c.clear();
            cpg.update(f.t, &h, &mut e_c);
            e_c.finish();
            sw.channel_values(&mut ch);
            let s = SwitchController::of(sw.as_ref()).unwrap();
            // The CPG child integrates exactly like a CPG run alone (§3.7.3).
            assert_eq!(s.cpg().state, cpg.state, "t = {}", f.t);
            if f.t < 1.5 {
                assert_eq!(e_sw, e_r, "t = {}: reflex output", f.t);
                assert_eq!(ch[0], 0.0);
                before += 1;
            } else {
                if !checked_state {
                    // At the switch: same neuron state as the lone CPG, and oscillating.
                    assert!(cpg.state.u.iter().any(|u| u.abs() > 1e-3));
                    checked_state = true;
                }
                assert_eq!(e_sw, e_c, "t = {}: CPG output", f.t);
                assert_eq!(ch[0], 1.0);
                assert!(s.cpg_active());
                after += 1;
            }
            if e_r.total != e_c.total {
                differ += 1;
            }
            // Channels: reflex's then the CPG's, both live.
            let mut ch_c = vec![0.0; cpg.channel_names().len()];
            cpg.channel_values(&mut ch_c);
            assert_eq!(&ch[ch.len() - ch_c.len()..], &ch_c[..]);
            let mut ch_r = vec![0.0; reflex.channel_names().len()];
            reflex.channel_values(&mut ch_r);
            assert_eq!(&ch[1..1 + ch_r.len()], &ch_r[..]);
        }
        assert!(before == 300 && after == 300 && checked_state);
        assert!(
            differ > 500,
            "the two children must differ for the test to mean anything"
        );
        // reset: back to the initial CPG state and reflex control.
        sw.reset();
        let (fresh, _) = build_cpg("networks/ubg.zml", "");
        let s = SwitchController::of(sw.as_ref()).unwrap();
        assert_eq!(s.cpg().state, fresh.state);
        assert!(!s.cpg_active());
    }

    #[test]
    fn switch_time_spec_override_and_lookups() {
        let info = h0918_info();
        // A free switch time is registered after the children's parameters.
        let mut sp = optim::SearchPoint::new();
        let mut sw = build_controller(&switch_block("~2<1,10>"), &info, &mut sp).unwrap();
        assert_eq!(sp.infos.last().unwrap().name, "switch_time");
        assert_eq!(
            SwitchController::of(sw.as_ref()).unwrap().switch_time(),
            2.0
        );
        // A sampled value is used.
        let mut vals = sp.values.clone();
        *vals.last_mut().unwrap() = 3.25;
        let mut point = optim::SearchPoint::with_values(sp.infos.clone(), vals);
        let sw2 = build_controller(&switch_block("~2<1,10>"), &info, &mut point).unwrap();
        assert_eq!(
            SwitchController::of(sw2.as_ref()).unwrap().switch_time(),
            3.25
        );
        // Default when absent; constants register nothing.
        let node = parse(
            "SwitchController { << controllers/ControllerGH2010M18.scone >> \
             CpgController { network = networks/ubg.zml } }",
        );
        let mut sp3 = optim::SearchPoint::new();
        let sw3 = build_controller(&node, &info, &mut sp3).unwrap();
        assert_eq!(
            SwitchController::of(sw3.as_ref()).unwrap().switch_time(),
            DEFAULT_SWITCH_TIME
        );
        assert!(!names(&sp3).contains(&"switch_time".to_string()));

        // Override (§3.7.4): the hand-over moves with it.
        let s = SwitchController::of_mut(sw.as_mut()).unwrap();
        assert!(s.set_switch_time(f64::NAN).is_err());
        s.set_switch_time(0.5).unwrap();
        assert!(cpg_of(sw.as_ref()).is_some());
        let mut h = SensorHistory::new(&info, sw.max_delay(), 0.005);
        let mut e = Excitations::new(info.muscle_names.len());
        let mut first_cpg = None;
        for f in frames().iter().take(200) {
            h.push(f).unwrap();
            e.clear();
            sw.update(f.t, &h, &mut e);
            if first_cpg.is_none() && SwitchController::of(sw.as_ref()).unwrap().cpg_active() {
                first_cpg = Some(f.t);
            }
        }
        assert!((first_cpg.unwrap() - 0.5).abs() < 1e-9);
        // Never switch.
        sw.reset();
        SwitchController::of_mut(sw.as_mut())
            .unwrap()
            .set_switch_time(f64::INFINITY)
            .unwrap();
        h.clear();
        for f in frames().iter().take(200) {
            h.push(f).unwrap();
            e.clear();
            sw.update(f.t, &h, &mut e);
            assert!(!SwitchController::of(sw.as_ref()).unwrap().cpg_active());
        }
        // cpg_of / cpg_of_mut find a CPG alone or inside a switch, not in a reflex controller.
        let mut c = build_controller(
            &parse("CpgController { network = networks/ubg.zml }"),
            &info,
            &mut optim::SearchPoint::new(),
        )
        .unwrap();
        assert!(cpg_of(c.as_ref()).is_some() && cpg_of_mut(c.as_mut()).is_some());
        assert!(cpg_of_mut(sw.as_mut()).is_some());
        let r = load_controller(GH2010, &mut optim::SearchPoint::new());
        assert!(cpg_of(r.as_ref()).is_none());
    }

    #[test]
    fn malformed_switch_blocks_are_errors() {
        let info = h0918_info();
        let err = |text: &str| match build_controller(
            &parse(text),
            &info,
            &mut optim::SearchPoint::new(),
        ) {
            Ok(_) => panic!("accepted: {text}"),
            Err(e) => e.to_string(),
        };
        let cpg = "CpgController { network = networks/ubg.zml }";
        let refl = "ReflexController { MuscleReflex { target = soleus KF = 1 } }";
        assert!(err(&format!("SwitchController {{ {refl} }}")).contains("needs a CpgController"));
        assert!(err(&format!("SwitchController {{ {cpg} }}")).contains("needs a reflex controller"));
        assert!(err(&format!("SwitchController {{ {refl} {refl} {cpg} }}")).contains("one reflex"));
        assert!(err(&format!("SwitchController {{ {refl} {cpg} {cpg} }}"))
            .contains("one CpgController"));
        assert!(err(&format!("SwitchController {{ foo = 1 {refl} {cpg} }}")).contains("`foo`"));
        assert!(err(&format!(
            "SwitchController {{ switch_time = ~1<3,2> {refl} {cpg} }}"
        ))
        .contains("switch_time"));
        // A ReflexController child works too.
        let ok = build_controller(
            &parse(&format!(
                "SwitchController {{ switch_time = 0 {refl} {cpg} }}"
            )),
            &info,
            &mut optim::SearchPoint::new(),
        );
        assert!(ok.is_ok());
    }

    fn periodic_block(extra: &str) -> zml::Node {
        parse(&format!(
            "SwitchController {{ switch = periodic {extra} << controllers/ControllerGH2010M18.scone >> \
             CpgController {{ network = networks/ubg.zml }} }}"
        ))
    }

    /// Runs `sw` over the synthetic gait; the time of the first CPG-driven step and the
    /// right-leg stance onsets.
    fn run_until_switch(sw: &mut Box<dyn Controller>, duration: f64) -> (Option<f64>, Vec<f64>) {
        let info = h0918_info();
        let mut h = SensorHistory::new(&info, sw.max_delay(), 0.005);
        let mut e = Excitations::new(info.muscle_names.len());
        let mut onsets = Vec::new();
        let mut was = false;
        for f in synthetic_gait(&info, duration, 0.005, 0.89, -0.105) {
            h.push(&f).unwrap();
            e.clear();
            sw.update(f.t, &h, &mut e);
            let s = SwitchController::of(sw.as_ref()).unwrap();
            let st = s.cpg().stance[0];
            if st && !was {
                onsets.push(f.t);
            }
            was = st;
        }
        let s = SwitchController::of(sw.as_ref()).unwrap();
        (s.switched_at(), onsets)
    }

    #[test]
    fn periodic_switch_waits_for_the_entrained_cpg_to_converge() {
        let info = h0918_info();
        let mut sp = optim::SearchPoint::new();
        let mut sw =
            build_controller(&periodic_block("min_switch_time = 2"), &info, &mut sp).unwrap();
        assert!(matches!(
            SwitchController::of(sw.as_ref()).unwrap().rule(),
            SwitchRule::Periodic { strides: 3, .. }
        ));
        let (at, onsets) = run_until_switch(&mut sw, 12.0);
        let at = at.expect("switched");
        // One control step after a right-leg stance onset, after ≥ 4 onsets (3 strides
        // compared), not before min_switch_time, before max_switch_time (10 s).
        let k = onsets
            .iter()
            .position(|&o| (at - o - 0.005).abs() < 1e-9)
            .unwrap_or_else(|| panic!("{at} not right after an onset {onsets:?}"));
        assert!(k >= 4 && at >= 2.0 && at < 10.0, "{at} (onset {k})");
        println!("UBG entrained on the 0.89 Hz synthetic gait: switched at {at} s");
        // The CPG state at successive onsets before the switch agreed to 4 % of its range.
        sw.reset();
        assert_eq!(
            SwitchController::of(sw.as_ref()).unwrap().switched_at(),
            None
        );
        let (again, _) = run_until_switch(&mut sw, 12.0);
        assert_eq!(again, Some(at), "deterministic after reset");

        // A tolerance nothing meets: the switch falls back to max_switch_time.
        let mut sw = build_controller(
            &periodic_block("convergence_tolerance = 1e-12 max_switch_time = 6"),
            &info,
            &mut optim::SearchPoint::new(),
        )
        .unwrap();
        let (at, _) = run_until_switch(&mut sw, 8.0);
        assert!((at.unwrap() - 6.0).abs() < 1e-9, "{at:?}");
        let s = SwitchController::of(sw.as_ref()).unwrap();
        assert!(!s.gave_up());
        assert_eq!(s.handover_periodic(), Some(false));
        // `if_not_periodic = fall`: no hand-over; the controller gives up at 6 s and the
        // reflex controller keeps the muscles (the simulation ends there as a fall).
        let mut fall = build_controller(
            &periodic_block(
                "convergence_tolerance = 1e-12 max_switch_time = 6 if_not_periodic = fall",
            ),
            &info,
            &mut optim::SearchPoint::new(),
        )
        .unwrap();
        let (at_fall, _) = run_until_switch(&mut fall, 8.0);
        let f = SwitchController::of(fall.as_ref()).unwrap();
        assert_eq!(at_fall, None);
        assert!(f.gave_up() && !f.cpg_active());
        assert_eq!(f.handover_periodic(), Some(false));
        fall.reset();
        assert!(!SwitchController::of(fall.as_ref()).unwrap().gave_up());
        // A CPG that converges is handed over as with `switch`.
        let mut ok = build_controller(
            &periodic_block("min_switch_time = 2 if_not_periodic = fall"),
            &info,
            &mut optim::SearchPoint::new(),
        )
        .unwrap();
        let mut plain = build_controller(
            &periodic_block("min_switch_time = 2"),
            &info,
            &mut optim::SearchPoint::new(),
        )
        .unwrap();
        let (a, _) = run_until_switch(&mut ok, 12.0);
        let (b, _) = run_until_switch(&mut plain, 12.0);
        assert!(a.is_some() && a == b, "{a:?} {b:?}");
        assert_eq!(
            SwitchController::of(ok.as_ref())
                .unwrap()
                .handover_periodic(),
            Some(true)
        );
        // set_switch_time (§3.7.4) makes it fixed.
        let s = SwitchController::of_mut(sw.as_mut()).unwrap();
        s.set_switch_time(1.0).unwrap();
        assert_eq!(s.rule(), SwitchRule::Fixed);
        sw.reset();
        let (at, _) = run_until_switch(&mut sw, 2.0);
        assert!((at.unwrap() - 1.0).abs() < 1e-9);
    }

    #[test]
    fn malformed_periodic_switch_blocks_are_errors() {
        let info = h0918_info();
        let err = |extra: &str, fixed: bool| {
            let node = if fixed {
                switch_block(&format!("5 {extra}"))
            } else {
                periodic_block(extra)
            };
            match build_controller(&node, &info, &mut optim::SearchPoint::new()) {
                Ok(_) => panic!("accepted: {extra}"),
                Err(e) => e.to_string(),
            }
        };
        assert!(err("switch_time = 5", false).contains("switches on convergence"));
        assert!(err("max_switch_time = 1 min_switch_time = 2", false).contains("min_switch_time"));
        assert!(err("converged_strides = 0", false).contains("whole number"));
        assert!(err("converged_strides = 2.5", false).contains("whole number"));
        assert!(err("convergence_tolerance = 0", false).contains("> 0"));
        assert!(err("min_switch_time = -1", false).contains("≥ 0"));
        assert!(err("max_switch_time = 6", true).contains("`switch = periodic` only"));
        assert!(err("if_not_periodic = fall", true).contains("`switch = periodic` only"));
        assert!(err("if_not_periodic = stop", false).contains("switch or fall"));
        let node = parse(
            "SwitchController { switch = sometimes << controllers/ControllerGH2010M18.scone >> \
             CpgController { network = networks/ubg.zml } }",
        );
        let e = build_controller(&node, &info, &mut optim::SearchPoint::new())
            .err()
            .unwrap();
        assert!(e.to_string().contains("fixed or periodic"), "{e}");
    }

    /// Feeds `strides` strides of period `period(k)` [s] at dt 5 ms: two neurons tracing
    /// sin(2πφ) scaled by `amp(k)`, stance in the first 60 % of each stride.
    fn feed(
        sec: &mut PoincareSection,
        n: usize,
        period: impl Fn(usize) -> f64,
        amp: impl Fn(usize) -> f64,
    ) -> Vec<bool> {
        let dt = 0.005;
        let mut t = 0.0;
        let mut done = Vec::new();
        for k in 0..n {
            let p = period(k);
            let steps = (p / dt).round() as usize;
            for j in 0..steps {
                let phase = j as f64 / steps as f64;
                let a = amp(k);
                let u = [
                    a * (std::f64::consts::TAU * phase).sin(),
                    a * (std::f64::consts::TAU * phase).cos(),
                ];
                if sec.observe(t, &u, phase < 0.6, 3, DEFAULT_CONVERGENCE_TOLERANCE) {
                    done.push(true);
                }
                t += dt;
            }
        }
        done
    }

    #[test]
    fn the_poincare_section_accepts_a_limit_cycle_and_rejects_a_decay_and_a_drifting_period() {
        // A limit cycle: the first stride has no previous period, the second is the first
        // converged one; three in a row at the fourth onset after the first.
        let mut sec = PoincareSection::new(2);
        let done = feed(&mut sec, 6, |_| 1.0, |_| 1.0);
        assert!(!done.is_empty());
        assert_eq!(sec.compared(), 5);
        assert_eq!(sec.converged(), 4);
        let last = sec.last().unwrap();
        assert!(last.converged && last.worst_deviation < 1e-9, "{last:?}");
        // A decay by 10 % per stride: the state at the onset moves by 10 % of the range.
        let mut sec = PoincareSection::new(2);
        assert!(feed(&mut sec, 8, |_| 1.0, |k| 0.9f64.powi(k as i32)).is_empty());
        assert_eq!(sec.converged(), 0);
        let last = sec.last().unwrap();
        assert!(!last.converged && last.worst_deviation > 0.04, "{last:?}");
        // A period that grows by 10 % per stride, with an identical shape.
        let mut sec = PoincareSection::new(2);
        assert!(feed(&mut sec, 8, |k| 1.1f64.powi(k as i32), |_| 1.0).is_empty());
        let last = sec.last().unwrap();
        assert!(
            last.period_change.unwrap() > 0.04 && !last.converged,
            "{last:?}"
        );
        // reset() forgets everything.
        sec.reset();
        assert_eq!((sec.compared(), sec.converged()), (0, 0));
        assert!(sec.last().is_none());
    }

    /// The block read without its controllers, as the study's robustness check reads it.
    #[test]
    fn switch_settings_from_the_block_alone() {
        let block = |text: &str| parse(text).children.remove(0);
        let s = SwitchSettings::from_node(&block("SwitchController { switch_time = ~4<2,10> }"))
            .unwrap();
        assert_eq!((s.rule, s.switch_time), (SwitchRule::Fixed, Some(4.0)));
        let s = SwitchSettings::from_node(&block("SwitchController { }")).unwrap();
        assert_eq!(s.switch_time, Some(DEFAULT_SWITCH_TIME));
        let s = SwitchSettings::from_node(&block(
            "SwitchController { switch = periodic min_switch_time = 3 }",
        ))
        .unwrap();
        assert!(matches!(
            s.rule,
            SwitchRule::Periodic {
                min_time: 3.0,
                max_time: DEFAULT_MAX_SWITCH_TIME,
                ..
            }
        ));
        let e = SwitchSettings::from_node(&block(
            "SwitchController { switch = periodic switch_time = 5 }",
        ))
        .unwrap_err();
        assert!(e.to_string().contains("switches on convergence"), "{e}");
    }
}
