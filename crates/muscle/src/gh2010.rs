//! Hyfydy `muscle_force_gh2010`: Geyer & Herr 2010 contractile, parallel, buffer and series
//! elements, velocity from the inverted force–velocity curve (equations.md §4.5).
//!
//! Pennation uses the same constant-height model as m2012fast (α₀ = 0 gives the paper's
//! unpennated model); Hyfydy's choice here is unpublished.

use crate::curves::geyer;
use crate::geometry::{Consts, Fiber};
use crate::params::MuscleParams;

/// Fiber floor \[l_opt\] below the buffer element's onset (1 − w = 0.44); the buffer force reaches
/// F_max at 0.16, so the floor is reached only by a runaway state.
const MIN_FIBER_NORM: f64 = 0.1;
/// The inversion is ill-posed as a f_L + F_PE → 0 (Hyfydy manual); this bounds the divisor [-].
const MIN_DENOMINATOR: f64 = 1e-9;
/// Largest eccentric normalized velocity [-]: f_V is capped there, below its asymptote, where
/// the inverse curve diverges.
const MAX_ECCENTRIC_VELOCITY: f64 = 10.0;

/// Kinematics and forces of one GH2010 MTU (normalized by l_opt, F_max, v_max).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Solution {
    pub fiber: Fiber,
    /// Series element force [-].
    pub f_se: f64,
    /// Active force–length [-].
    pub f_l: f64,
    /// Parallel element force [-].
    pub f_pe: f64,
    /// Buffer element force [-] (compressive).
    pub f_be: f64,
    /// Force–velocity multiplier [-].
    pub f_v: f64,
    /// Normalized fiber velocity [-].
    pub v: f64,
}

/// Constants: GH2010's own reference strain ε_ref = 0.04, so the tendon field is not used.
#[inline]
pub(crate) fn consts(p: &MuscleParams) -> Consts {
    Consts::new(p, &p.derived(), MIN_FIBER_NORM, 1.0)
}

#[inline]
fn statics(c: &Consts, l_m: f64, l_mtu: f64) -> Solution {
    let fiber = c.fiber(l_m, l_mtu);
    let l = fiber.norm;
    Solution {
        fiber,
        f_se: geyer::tendon_force(fiber.strain),
        f_l: geyer::active_force_length(l),
        f_pe: geyer::passive_force_length(l),
        f_be: geyer::buffer_force(l),
        f_v: 1.0,
        v: 0.0,
    }
}

/// Full solve: f_V = (F_SE/cos α + F_BE)/(a f_L + F_PE), then v = f_V⁻¹.
#[inline]
pub(crate) fn solve(c: &Consts, a: f64, l_m: f64, l_mtu: f64) -> Solution {
    let mut s = statics(c, l_m, l_mtu);
    let num = s.f_se * s.fiber.inv_cos_alpha() + s.f_be;
    let den = (a * s.f_l + s.f_pe).max(MIN_DENOMINATOR);
    let fv_cap = geyer::force_velocity(MAX_ECCENTRIC_VELOCITY);
    let f_v = (num / den).min(fv_cap);
    let v = geyer::inverse_force_velocity(f_v);
    if s.fiber.at_floor && v < 0.0 {
        // At the floor the fiber may only lengthen: isometric there.
        s.v = 0.0;
        s.f_v = 1.0;
    } else {
        s.v = v;
        s.f_v = f_v;
    }
    s
}

/// Static residual (a f_L + F_PE − F_BE) cos α − F_SE [-] at v = 0.
#[inline]
pub(crate) fn static_residual(c: &Consts, a: f64, l_m: f64, l_mtu: f64) -> f64 {
    let s = statics(c, l_m, l_mtu);
    (a * s.f_l + s.f_pe - s.f_be) * s.fiber.cos_alpha() - s.f_se
}
