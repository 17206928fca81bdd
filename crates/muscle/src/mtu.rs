//! One MTU step: clamp excitation, solve the contraction model, and the activation derivative.

use crate::activation::effective_activation;
use crate::params::{MuscleConfig, MuscleModel, MuscleParams, MuscleState};
use crate::{gh2010, m2012};

pub use crate::output::MuscleOutput;

/// Smallest fiber damping used by `eval` [-] (the velocity solve divides by it).
const MIN_XI: f64 = 1e-6;

impl MuscleParams {
    /// Evaluates the MTU at MTU length `l_mtu` \[m\] and velocity `v_mtu` [m/s] for `excitation`.
    ///
    /// Closed form, allocation-free. The fiber length is clamped to a floor (pennation limit
    /// α ≤ acos 0.1, and the model's active-range end) and a ceiling of 10 l_opt; at the floor
    /// the fiber may only lengthen, and `fiber_length` in the output is the clamped value (the
    /// plant may copy it back into the state). Any finite `l_mtu` and any `state.fiber_length`
    /// (NaN → floor) give finite outputs. `v_mtu` is unused: in both models the fiber length is
    /// the state and its velocity follows from the force balance.
    #[inline]
    pub fn eval(
        &self,
        cfg: &MuscleConfig,
        state: &MuscleState,
        excitation: f64,
        l_mtu: f64,
        v_mtu: f64,
    ) -> MuscleOutput {
        let _ = v_mtu;
        let act = self.activation_terms(cfg, state, excitation);
        let a = act.1;
        let (c, fiber, f_t, active, passive, v) = match cfg.model {
            MuscleModel::M2012Fast { xi } => {
                // xi ≤ 0 fails `MuscleConfig::validate`; the floor keeps an unchecked config finite.
                let xi = xi.max(MIN_XI);
                let c = m2012::consts(self);
                // The previous velocity in the solve's unit, v_max l_opt per second.
                let v_prev = state.fiber_velocity * c.inv_l_opt / self.max_contraction_velocity;
                let s = m2012::solve(&c, xi, cfg.damping, v_prev, a, state.fiber_length, l_mtu);
                (c, s.fiber, s.f_t, s.active, s.f_p + xi * s.v, s.v)
            }
            MuscleModel::GH2010 => {
                let c = gh2010::consts(self);
                let s = gh2010::solve(&c, a, state.fiber_length, l_mtu);
                let active = a * s.f_l * s.f_v;
                (c, s.fiber, s.f_se, active, s.f_pe - s.f_be, s.v)
            }
            MuscleModel::OpenSimMillard { beta } => {
                let k = self.millard_curves();
                let c = crate::osim_millard::consts(self, k);
                let v_guess = crate::osim_millard::v_guess(self, &c, state);
                let s =
                    crate::osim_millard::solve(&c, k, beta, a, state.fiber_length, l_mtu, v_guess);
                (c, s.fiber, s.f_t, s.active, s.passive, s.v)
            }
        };
        MuscleOutput {
            pennation: fiber.alpha(),
            ..self.output_unpennated(act, &c, &fiber, f_t, active, passive, v)
        }
    }

    /// Fiber length \[m\] in static equilibrium (v = 0) at MTU length `l_mtu` \[m\] and
    /// `activation`: F_T(l_MTU − l_M cos α) = F_max(a f_L + f_P)cos α (SCONE's
    /// `zero_velocity_equilibration`; GH2010 adds the buffer element).
    ///
    /// Bisection for a root on [floor, ceiling]: the residual (fiber − tendon force)
    /// is ≤ 0 at the floor and ≥ 0 once the tendon is slack and the fiber passive force takes
    /// over, so a root exists. When the MTU is so short that the fiber is force-free with the
    /// tendon just slack, the bisection returns that length (tendon exactly at l_s), the lower
    /// end of the force-free interval. A non-finite `l_mtu` returns the floor.
    pub fn equilibrium_fiber_length(&self, cfg: &MuscleConfig, l_mtu: f64, activation: f64) -> f64 {
        let a = effective_activation(cfg.activation, activation, cfg.min_excitation);
        match cfg.model {
            MuscleModel::M2012Fast { .. } if cfg.pennation_in_equilibration => {
                let c = m2012::consts(self);
                bisect(c.l_min, c.l_max, l_mtu, |l| {
                    m2012::static_residual(&c, a, l, l_mtu)
                })
            }
            MuscleModel::M2012Fast { .. } => {
                let c = m2012::consts(self);
                bisect(c.l_min, c.l_max, l_mtu, |l| {
                    m2012::static_residual_unpennated(&c, a, l, l_mtu)
                })
            }
            MuscleModel::GH2010 => {
                let c = gh2010::consts(self);
                bisect(c.l_min, c.l_max, l_mtu, |l| {
                    gh2010::static_residual(&c, a, l, l_mtu)
                })
            }
            MuscleModel::OpenSimMillard { .. } => {
                let k = self.millard_curves();
                let c = crate::osim_millard::consts(self, k);
                bisect(c.l_min, c.l_max, l_mtu, |l| {
                    crate::osim_millard::static_residual(&c, k, a, l, l_mtu)
                })
            }
        }
    }

    /// Initial state: activation `activation`, the static-equilibrium fiber length, velocity 0.
    pub fn equilibrium_state(
        &self,
        cfg: &MuscleConfig,
        l_mtu: f64,
        activation: f64,
    ) -> MuscleState {
        MuscleState {
            activation,
            fiber_length: self.equilibrium_fiber_length(cfg, l_mtu, activation),
            fiber_velocity: 0.0,
        }
    }
}

/// Shortest sign change of `r` from < 0 to ≥ 0 on [lo, hi], to f64 resolution.
fn bisect(mut lo: f64, mut hi: f64, l_mtu: f64, r: impl Fn(f64) -> f64) -> f64 {
    if !l_mtu.is_finite() || r(lo) >= 0.0 {
        return lo;
    }
    if r(hi) < 0.0 {
        return hi;
    }
    // 200 halvings reach the f64 resolution of any bracket; the loop exits earlier.
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if r(mid) < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}
