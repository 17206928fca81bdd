//! Excitation → activation dynamics (equations.md §4.2).

use crate::params::ActivationModel;

/// Activation actually used for force and reported: Hyfydy clamps to [0, 1], OpenSim to
/// [a_min, 1] with a_min = the minimum excitation (OS-M2012).
#[inline]
pub fn effective_activation(model: ActivationModel, a: f64, min_excitation: f64) -> f64 {
    let lo = match model {
        ActivationModel::Hyfydy => 0.0,
        ActivationModel::OpenSim => min_excitation,
    };
    // `max` first so that NaN maps to the lower bound.
    a.max(lo).min(1.0)
}

/// da/dt [1/s] for (clamped) excitation `u` and effective activation `a`.
///
/// - Hyfydy: (u − a)(c₁u + c₂), c₂ = deactivation rate, c₁ = activation − deactivation rate, so
///   the rate is `activation_rate` at u = 1 and `deactivation_rate` at u = 0.
/// - OpenSim: (u − a)/τ, τ = τ_a(0.5 + 1.5a) if u > a else τ_d/(0.5 + 1.5a), τ_a = 1/activation
///   rate, τ_d = 1/deactivation rate (Millard defaults 10 / 40 ms = 1/100, 1/25).
#[inline]
pub fn activation_derivative(
    model: ActivationModel,
    activation_rate: f64,
    deactivation_rate: f64,
    u: f64,
    a: f64,
) -> f64 {
    match model {
        ActivationModel::Hyfydy => {
            let c2 = deactivation_rate;
            let c1 = activation_rate - deactivation_rate;
            (u - a) * (c1 * u + c2)
        }
        ActivationModel::OpenSim => {
            let s = 0.5 + 1.5 * a;
            if u > a {
                (u - a) * activation_rate / s
            } else {
                (u - a) * deactivation_rate * s
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Integrates da/dt with a small explicit step and returns a(t).
    fn run(model: ActivationModel, u: f64, a0: f64, t_end: f64) -> f64 {
        let dt = 1e-6;
        let mut a = a0;
        let n = (t_end / dt).round() as usize;
        for _ in 0..n {
            let ae = effective_activation(model, a, 0.01);
            a += dt * activation_derivative(model, 100.0, 25.0, u, ae);
        }
        a
    }

    #[test]
    fn hyfydy_rise_and_fall_time_constants() {
        // Full step up from 0: da/dt = 100 (1 − a) → a(t) = 1 − e^{−100 t}; at t = 10 ms 1 − 1/e.
        let a = run(ActivationModel::Hyfydy, 1.0, 0.0, 0.01);
        assert!((a - (1.0 - (-1.0f64).exp())).abs() < 1e-4, "{a}");
        // Step down to 0 from 1: da/dt = −25 a → a(40 ms) = 1/e.
        let a = run(ActivationModel::Hyfydy, 0.0, 1.0, 0.04);
        assert!((a - (-1.0f64).exp()).abs() < 1e-4, "{a}");
        // Intermediate u = 0.5: rate c₁u + c₂ = 62.5 s⁻¹.
        let a = run(ActivationModel::Hyfydy, 0.5, 0.0, 1.0 / 62.5);
        assert!((a - 0.5 * (1.0 - (-1.0f64).exp())).abs() < 1e-4, "{a}");
    }

    #[test]
    fn opensim_rise_and_fall_rates() {
        // At a = 0.01 rising to 1: τ = 0.01·(0.5 + 0.015) s.
        let d = activation_derivative(ActivationModel::OpenSim, 100.0, 25.0, 1.0, 0.01);
        assert!((d - 0.99 / (0.01 * 0.515)).abs() < 1e-9);
        // Falling from a = 1 to 0.01: τ = 0.04/(0.5 + 1.5) = 0.02 s.
        let d = activation_derivative(ActivationModel::OpenSim, 100.0, 25.0, 0.01, 1.0);
        assert!((d - (-0.99 / 0.02)).abs() < 1e-9);
        // Activation rises monotonically to u and never overshoots.
        let a = run(ActivationModel::OpenSim, 1.0, 0.01, 0.2);
        assert!(a > 0.999 && a <= 1.0 + 1e-12, "{a}");
        // Falls towards but not below a_min.
        let a = run(ActivationModel::OpenSim, 0.01, 1.0, 1.0);
        assert!((a - 0.01).abs() < 1e-6, "{a}");
        // The OpenSim fall from 1 is faster at first than the Hyfydy one (τ_d/2 at a = 1).
        let a_os = run(ActivationModel::OpenSim, 0.01, 1.0, 0.02);
        let a_hf = run(ActivationModel::Hyfydy, 0.01, 1.0, 0.02);
        assert!(a_os < a_hf, "{a_os} {a_hf}");
    }

    #[test]
    fn effective_activation_clamps() {
        assert_eq!(
            effective_activation(ActivationModel::Hyfydy, -0.5, 0.01),
            0.0
        );
        assert_eq!(
            effective_activation(ActivationModel::OpenSim, 0.0, 0.01),
            0.01
        );
        assert_eq!(
            effective_activation(ActivationModel::Hyfydy, 1.5, 0.01),
            1.0
        );
        assert_eq!(
            effective_activation(ActivationModel::Hyfydy, f64::NAN, 0.01),
            0.0
        );
    }
}
