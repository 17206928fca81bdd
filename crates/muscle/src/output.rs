//! What every contraction model's step shares (below `mtu` and `osim_millard`, which both use
//! it): the record one MTU produces, the activation terms, the output built from a solution,
//! and the muscle's OpenSim curves.

use crate::activation::{activation_derivative, effective_activation};
use crate::geometry::{Consts, Fiber};
use crate::params::{MuscleConfig, MuscleParams, MuscleState};

/// Everything one MTU produces in a step. Forces along the fiber are *not* multiplied by cos α;
/// `tendon_force ≈ (active_fiber_force + passive_fiber_force)·cos α` at equilibrium.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MuscleOutput {
    /// Excitation u after clamping to [min_excitation, max_excitation] [-].
    pub excitation: f64,
    /// Activation a used for the force (clamped state activation) [-].
    pub activation: f64,
    /// da/dt [1/s].
    pub activation_rate: f64,
    /// Fiber length l_M (after the internal floor/ceiling clamp) \[m\].
    pub fiber_length: f64,
    /// Normalized fiber length l_M/l_opt [-] (SCONE sensor L).
    pub fiber_length_norm: f64,
    /// Fiber velocity dl_M/dt [m/s], positive = lengthening; the plant integrates it.
    pub fiber_velocity: f64,
    /// Fiber velocity over l_opt [l_opt/s], positive = lengthening (SCONE sensor V; not divided
    /// by v_max).
    pub fiber_velocity_norm: f64,
    /// Pennation angle α \[rad\].
    pub pennation: f64,
    /// Tendon length l_T \[m\] (below l_s when slack).
    pub tendon_length: f64,
    /// Tendon force = MTU force \[N\].
    pub tendon_force: f64,
    /// Active (contractile) fiber force F_max a f_L f_V along the fiber \[N\].
    pub active_fiber_force: f64,
    /// Passive fiber force along the fiber \[N\]: parallel elastic + damping (M2012, OpenSim's
    /// convention) or parallel elastic − buffer (GH2010).
    pub passive_fiber_force: f64,
    /// tendon_force / F_max [-] (SCONE sensor F).
    pub force_norm: f64,
}

impl MuscleParams {
    /// Excitation u after the clamp, effective activation a [-] and da/dt [1/s]: the
    /// activation part of [`MuscleParams::eval`].
    #[inline]
    pub(crate) fn activation_terms(
        &self,
        cfg: &MuscleConfig,
        state: &MuscleState,
        excitation: f64,
    ) -> (f64, f64, f64) {
        let u = excitation.max(cfg.min_excitation).min(cfg.max_excitation);
        let a = effective_activation(cfg.activation, state.activation, cfg.min_excitation);
        let da = activation_derivative(
            cfg.activation,
            self.activation_rate,
            self.deactivation_rate,
            u,
            a,
        );
        (u, a, da)
    }

    /// The muscle's own OpenSim curves, or OpenSim's defaults.
    #[inline]
    pub(crate) fn millard_curves(&self) -> &crate::osim_curves::MillardCurves {
        match &self.opensim_curves {
            Some(k) => k,
            None => default_curves(),
        }
    }

    /// [`MuscleOutput`] from the activation terms and the contraction model's solution
    /// (normalized forces [-], v [v_max l_opt/s]), without the pennation (NaN): `eval` sets
    /// it, and the muscle batch leaves its `atan` to `BatchOutput`.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub(crate) fn output_unpennated(
        &self,
        (u, a, da): (f64, f64, f64),
        c: &Consts,
        fiber: &Fiber,
        f_t: f64,
        active: f64,
        passive: f64,
        v: f64,
    ) -> MuscleOutput {
        let f_max = self.max_isometric_force;
        // v is in v_max l_opt per second; the SCONE sensor wants l_opt per second.
        let fiber_velocity_norm = v * self.max_contraction_velocity;
        MuscleOutput {
            excitation: u,
            activation: a,
            activation_rate: da,
            fiber_length: fiber.length,
            fiber_length_norm: fiber.norm,
            fiber_velocity: fiber_velocity_norm * c.l_opt,
            fiber_velocity_norm,
            pennation: f64::NAN,
            tendon_length: fiber.tendon_length,
            tendon_force: f_t * f_max,
            active_fiber_force: active * f_max,
            passive_fiber_force: passive * f_max,
            force_norm: f_t,
        }
    }
}

/// OpenSim's default Millard curves (for a muscle without its own).
fn default_curves() -> &'static crate::osim_curves::MillardCurves {
    use crate::osim_curves::*;
    // Built once: a curve's build inverts its u(x) table.
    static CURVES: std::sync::OnceLock<MillardCurves> = std::sync::OnceLock::new();
    CURVES.get_or_init(|| MillardCurves {
        active_force_length: ActiveForceLength::default()
            .curve()
            .expect("defaults are valid"),
        force_velocity: ForceVelocity::default()
            .curve()
            .expect("defaults are valid"),
        fiber_force_length: FiberForceLength::opensim_default()
            .curve()
            .expect("defaults are valid"),
        tendon_force_length: TendonForceLength::opensim_default()
            .curve()
            .expect("defaults are valid"),
    })
}
