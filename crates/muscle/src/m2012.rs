//! Hyfydy `muscle_force_m2012fast`: Millard 2012 damped equilibrium model with polynomial
//! curves, velocity solved in closed form (equations.md §4.3).

use crate::curves::hyfydy;
use crate::geometry::{Consts, Fiber};
use crate::params::MuscleParams;

/// Kinematics and forces of one m2012fast MTU (normalized by l_opt, F_max, v_max).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Solution {
    pub fiber: Fiber,
    /// Normalized tendon force f_T [-].
    pub f_t: f64,
    /// Active force–length f_L [-].
    pub f_l: f64,
    /// Passive elastic force f_P [-].
    pub f_p: f64,
    /// Active force a f_L f_V [-].
    pub active: f64,
    /// Normalized fiber velocity v = v_M/(v_max l_opt) [-].
    pub v: f64,
}

/// Constants: the floor is the pennation bound or the active range's lower end (f_L = 0 below
/// it, so a deactivated fiber comes to rest there on its own); the tendon polynomial reaches 1 at
/// TENDON_STRAIN_AT_ONE, so another strain at F_max rescales the strain axis (identity for the
/// default).
#[inline]
pub(crate) fn consts(p: &MuscleParams) -> Consts {
    let d = p.derived();
    Consts::new(p, &d, hyfydy::FL_MIN, d.m2012_strain_ratio)
}

/// Geometry and the f_L, f_P, f_T curves at fiber length `l_m` (no velocity yet).
#[inline]
fn statics(c: &Consts, l_m: f64, l_mtu: f64) -> Solution {
    let fiber = c.fiber(l_m, l_mtu);
    Solution {
        fiber,
        f_t: hyfydy::tendon_force(fiber.strain),
        f_l: hyfydy::active_force_length(fiber.norm),
        f_p: hyfydy::passive_force_length(fiber.norm),
        active: 0.0,
        v: 0.0,
    }
}

/// Full solve: F_T = F_max(a f_L f_V(v) + f_P + βv) cos α for v, in closed form.
#[inline]
pub(crate) fn solve(c: &Consts, beta: f64, a: f64, l_m: f64, l_mtu: f64) -> Solution {
    let mut s = statics(c, l_m, l_mtu);
    let r = s.f_t * s.fiber.inv_cos_alpha() - s.f_p;
    let a_fl = a * s.f_l;
    let v = hyfydy::solve_velocity(a_fl, r, beta);
    if s.fiber.at_floor && v < 0.0 {
        // At the floor the fiber may only lengthen (OpenSim clamps the same way): isometric.
        s.v = 0.0;
        s.active = a_fl;
    } else {
        // a f_L f_V(v) = R − βv by the equilibrium just solved, without another division.
        s.v = v;
        s.active = r - beta * v;
    }
    s
}

/// Static residual (a f_L + f_P) cos α − f_T [-] at v = 0, for the equilibrium search.
#[inline]
pub(crate) fn static_residual(c: &Consts, a: f64, l_m: f64, l_mtu: f64) -> f64 {
    let s = statics(c, l_m, l_mtu);
    (a * s.f_l + s.f_p) * s.fiber.cos_alpha() - s.f_t
}
