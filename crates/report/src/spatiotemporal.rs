//! Spatiotemporal gait parameters from heel strikes (study Table III) and the walk ratio (§5).

use crate::stride::{interpolate, StrideAnalysis};
use crate::trace::GaitTrace;
use serde::{Deserialize, Serialize};

/// Gait velocity, step frequency, step length and walk ratio over the analysed strides.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Spatiotemporal {
    /// Mean forward velocity, m/s: pelvis_tx displacement over the analysed window, or the
    /// simulator's summary velocity when the trace has no `pelvis_tx`.
    pub velocity_mps: f64,
    /// Steps per second, Hz: heel strikes of both legs in the window per second (two per stride
    /// when the other leg has no events).
    pub step_frequency_hz: f64,
    /// Mean forward distance per step, m (= velocity / step frequency).
    pub step_length_m: f64,
    /// Walk ratio = step length / step frequency, m/Hz = m·s (Sekiya & Nagasaki 1998, study §5).
    pub walk_ratio_m_s: f64,
    /// Number of steps counted in the window.
    pub steps: usize,
    /// Length of the analysed window, s.
    pub window_s: f64,
}

/// Computes the spatiotemporal values of `trace` over the strides chosen in `strides`.
pub fn spatiotemporal(trace: &GaitTrace, strides: &StrideAnalysis) -> Spatiotemporal {
    let (t0, t1) = strides.window();
    let window_s = t1 - t0;
    let velocity_mps = match trace.series("pelvis_tx") {
        Some(x) if window_s > 0.0 => {
            (interpolate(&trace.time, x, t1) - interpolate(&trace.time, x, t0)) / window_s
        }
        _ => trace.summary.velocity_mps,
    };
    // A step ends at each heel strike of either leg; count those after t0 up to t1.
    let in_window = |side: usize| {
        strides
            .heel_strikes
            .iter()
            .filter(|e| e.side == side && e.t > t0 + 1e-9 && e.t <= t1 + 1e-9)
            .count()
    };
    let own = in_window(strides.side);
    let other = in_window(1 - strides.side.min(1));
    let steps = if other > 0 { own + other } else { 2 * own };
    let step_frequency_hz = if window_s > 0.0 {
        steps as f64 / window_s
    } else {
        f64::NAN
    };
    let step_length_m = velocity_mps / step_frequency_hz;
    Spatiotemporal {
        velocity_mps,
        step_frequency_hz,
        step_length_m,
        walk_ratio_m_s: step_length_m / step_frequency_hz,
        steps,
        window_s,
    }
}
