//! Constant-height pennation, the fiber-length clamps and the per-MTU constants of one
//! evaluation (equations.md §4.3, Millard 2013).

use crate::params::{Derived, MuscleParams};

/// 1/sin([`crate::MAX_PENNATION`]) = 1/√0.99 [-].
const INV_SIN_MAX_PENNATION: f64 = 1.005_037_815_259_212_3;
/// Upper fiber-length clamp \[l_opt\]: keeps every force finite for a runaway state.
pub(crate) const MAX_FIBER_NORM: f64 = 10.0;

/// Constants of one MTU derived from its parameters, computed once per evaluation.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Consts {
    /// l_opt \[m\].
    pub l_opt: f64,
    /// 1/l_opt [1/m].
    pub inv_l_opt: f64,
    /// Fiber height h = l_opt sin α₀ \[m\] (constant-width pennation).
    pub height: f64,
    /// Fiber-length floor \[m\].
    pub l_min: f64,
    /// Fiber-length ceiling \[m\].
    pub l_max: f64,
    /// Tendon slack length l_s \[m\].
    pub l_slack: f64,
    /// Multiplies l_T − l_s into the curve's strain variable [1/m].
    pub strain_scale: f64,
}

impl Consts {
    /// `floor_norm` is the model's lower fiber length \[l_opt\]; `strain_ref_ratio` rescales the
    /// tendon strain axis (1 = the curve as published).
    #[inline]
    pub fn new(p: &MuscleParams, d: &Derived, floor_norm: f64, strain_ref_ratio: f64) -> Self {
        let l_opt = p.optimal_fiber_length;
        let height = l_opt * d.sin_alpha0;
        Consts {
            l_opt,
            inv_l_opt: d.inv_l_opt,
            height,
            // The larger of the pennation bound h/sin α_max and the model's floor.
            l_min: (height * INV_SIN_MAX_PENNATION).max(floor_norm * l_opt),
            l_max: MAX_FIBER_NORM * l_opt,
            l_slack: p.tendon_slack_length,
            strain_scale: strain_ref_ratio * d.inv_l_slack,
        }
    }

    /// Clamps the fiber length to [l_min, l_max] and evaluates the pennation (NaN → floor),
    /// then the tendon length l_T = l_MTU − l_M cos α and its curve strain.
    #[inline]
    pub fn fiber(&self, l_m: f64, l_mtu: f64) -> Fiber {
        let at_floor = l_m.is_nan() || l_m <= self.l_min;
        let length = if at_floor {
            self.l_min
        } else {
            l_m.min(self.l_max)
        };
        // Projection l_M cos α = √(l_M² − h²) needs no division; l_min keeps cos α ≥ 0.1, the
        // max only guards rounding.
        let h = self.height;
        let along = (length * length - h * h).max(0.01 * length * length).sqrt();
        let tendon_length = l_mtu - along;
        Fiber {
            length,
            norm: length * self.inv_l_opt,
            at_floor,
            along,
            height: h,
            tendon_length,
            strain: (tendon_length - self.l_slack) * self.strain_scale,
        }
    }
}

/// Fiber and tendon geometry at one fiber length.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Fiber {
    /// Fiber length used for the forces, within the clamps \[m\].
    pub length: f64,
    /// length / l_opt [-].
    pub norm: f64,
    /// True when the state's fiber length was at or below the floor.
    pub at_floor: bool,
    /// Fiber length projected on the tendon, l_M cos α \[m\].
    pub along: f64,
    /// Fiber height h = l_M sin α \[m\].
    pub height: f64,
    /// Tendon length \[m\].
    pub tendon_length: f64,
    /// Tendon strain in the curve's variable [-].
    pub strain: f64,
}

impl Fiber {
    /// Pennation angle α \[rad\].
    #[inline]
    pub fn alpha(&self) -> f64 {
        // `along` ≥ 0.1 l_M > 0, so atan of the ratio is the angle (cheaper than atan2); the
        // lanes' atan, so that the muscle batch's SIMD pennation has the same bits.
        lanes::atan1(self.height / self.along)
    }

    /// cos α [-].
    #[inline]
    pub fn cos_alpha(&self) -> f64 {
        self.along / self.length
    }

    /// 1/cos α [-].
    #[inline]
    pub fn inv_cos_alpha(&self) -> f64 {
        self.length / self.along
    }
}
