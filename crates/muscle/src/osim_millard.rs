//! OpenSim's `Millard2012EquilibriumMuscle` (elastic tendon, fibre damping β > 0) with its
//! own curves (`osim_curves`): the fibre velocity solves
//! F_max(a f_L f_V(v) + f_PE + βv) cos φ = F_max f_SE (opensim-core
//! `Millard2012EquilibriumMuscle.cpp`, `calcDampedNormFiberVelocity`), activation clamped to
//! [a_min, 1]; the fibre length floor is the larger of the active curve's start and the
//! pennation bound (`extendFinalizeFromProperties`), where a shortening fibre is held
//! (`isFiberStateClamped`).

use crate::geometry::{Consts, Fiber};
use crate::osim_curves::MillardCurves;
use crate::params::MuscleParams;

/// Kinematics and normalized forces of one MTU.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Solution {
    pub fiber: Fiber,
    pub f_t: f64,
    /// a f_L f_V [-].
    pub active: f64,
    /// f_PE + βv [-].
    pub passive: f64,
    /// Normalized fibre velocity [v_max l_opt].
    pub v: f64,
}

#[inline]
pub(crate) fn consts(p: &MuscleParams, curves: &MillardCurves) -> Consts {
    let d = p.derived();
    Consts::new(p, &d, curves.min_active_norm_length(), 1.0)
}

/// f_L, f_PE, f_SE at fibre length `l_m` (tendon curve variable l_T/l_s = 1 + strain).
#[inline]
fn statics(c: &Consts, k: &MillardCurves, l_m: f64, l_mtu: f64) -> (Fiber, f64, f64, f64) {
    let fiber = c.fiber(l_m, l_mtu);
    let fl = k.active_force_length.value(fiber.norm);
    let fpe = k.fiber_force_length.value(fiber.norm);
    let fse = k.tendon_force_length.value(1.0 + fiber.strain);
    (fiber, fl, fpe, fse)
}

/// The damped equilibrium a f_L f_V(v) + β v = f_SE/cos φ − f_PE for v (the residual is
/// strictly increasing: f_V′ ≥ 0, β > 0), by Newton's method on the force–velocity curve's
/// Bézier parameter (`SmoothSegmented::solve_damped`) from `v_guess` [v_max l_opt/s] (the
/// previous evaluation's velocity), to OpenSim's tolerance.
#[inline]
pub(crate) fn solve(
    c: &Consts,
    k: &MillardCurves,
    beta: f64,
    a: f64,
    l_m: f64,
    l_mtu: f64,
    v_guess: f64,
) -> Solution {
    let (fiber, fl, fpe, fse) = statics(c, k, l_m, l_mtu);
    let target = fse * fiber.inv_cos_alpha() - fpe;
    let afl = a * fl;
    let (mut v, mut fv) = k
        .force_velocity
        .solve_damped(afl, beta, target, 1e-13, v_guess);
    if fiber.at_floor && v < 0.0 {
        v = 0.0;
        fv = k.force_velocity.value(0.0);
    }
    Solution {
        fiber,
        f_t: fse,
        active: afl * fv,
        passive: fpe + beta * v,
        v,
    }
}

/// Static residual a f_L + f_PE − f_SE/cos φ at v = 0 (for the initial equilibrium).
#[inline]
pub(crate) fn static_residual(c: &Consts, k: &MillardCurves, a: f64, l_m: f64, l_mtu: f64) -> f64 {
    let (fiber, fl, fpe, fse) = statics(c, k, l_m, l_mtu);
    (a * fl + fpe) * fiber.cos_alpha() - fse
}
