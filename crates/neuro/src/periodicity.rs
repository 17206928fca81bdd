//! Periodicity of feedback-free CPG signals (study §3.7.1): a neuron is periodic when
//! successive peaks differ by < 4 % in amplitude and in interval; the penalty counts
//! non-periodic neurons and adds the frequency shortfall below 0.83 Hz.

/// A local maximum of a sampled signal, refined by a parabola through three samples.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Peak {
    /// Time [s].
    pub t: f64,
    /// Value at the peak (unit of the signal).
    pub value: f64,
}

/// Local maxima of `signal` sampled every `dt` [s] from `t0` [s] (s[k−1] < s[k] ≥ s[k+1]).
pub fn find_peaks(signal: &[f64], t0: f64, dt: f64) -> Vec<Peak> {
    let mut out = Vec::new();
    for k in 1..signal.len().saturating_sub(1) {
        let (a, b, c) = (signal[k - 1], signal[k], signal[k + 1]);
        if a < b && b >= c {
            let den = a - 2.0 * b + c;
            let x = if den < 0.0 {
                (0.5 * (a - c) / den).clamp(-0.5, 0.5)
            } else {
                0.0
            };
            out.push(Peak {
                t: t0 + (k as f64 + x) * dt,
                value: b - 0.25 * (a - c) * x,
            });
        }
    }
    out
}

/// Settings of the periodicity measure; defaults follow §3.7.1 where it gives numbers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PeriodicitySettings {
    /// Largest relative difference of successive peak amplitudes and intervals [-], 0.04.
    pub tolerance: f64,
    /// Frequency below which the shortfall is penalized [Hz], 0.83.
    pub min_frequency: f64,
    /// Start of the analysed window [s], 5 (lets the network settle onto its limit cycle).
    pub transient: f64,
    /// Fewest peaks in the window for a neuron to count as periodic, 4.
    pub min_peaks: usize,
    /// Smallest peak-to-trough range in the window [signal unit], 1e-3 (below: silent).
    pub min_range: f64,
    /// Penalty per non-periodic neuron [-], 1.
    pub neuron_penalty: f64,
    /// Penalty per Hz of frequency shortfall [1/Hz], 1.
    pub frequency_penalty: f64,
}

impl Default for PeriodicitySettings {
    fn default() -> Self {
        PeriodicitySettings {
            tolerance: 0.04,
            min_frequency: 0.83,
            transient: 5.0,
            min_peaks: 4,
            min_range: 1e-3,
            neuron_penalty: 1.0,
            frequency_penalty: 1.0,
        }
    }
}

/// Result of [`periodicity`].
#[derive(Clone, Debug, PartialEq)]
pub struct Periodicity {
    /// neuron_penalty · non_periodic + frequency_penalty · max(0, min_frequency − frequency) [-]; 0 = pass.
    pub penalty: f64,
    /// Number of non-periodic signals.
    pub non_periodic: usize,
    /// Median frequency of the periodic signals [Hz] (0 when none is periodic).
    pub frequency: f64,
    /// Per signal: periodic?
    pub periodic: Vec<bool>,
    /// Per signal: frequency [Hz] from the mean peak interval (0 without two peaks).
    pub frequencies: Vec<f64>,
}

/// Whether one signal is periodic, and its frequency [Hz].
pub fn signal_periodicity(signal: &[f64], dt: f64, s: &PeriodicitySettings) -> (bool, f64) {
    let skip = ((s.transient / dt).ceil() as usize).min(signal.len());
    let w = &signal[skip..];
    let peaks = find_peaks(w, 0.0, dt);
    let freq = if peaks.len() >= 2 {
        let span = peaks[peaks.len() - 1].t - peaks[0].t;
        if span > 0.0 {
            (peaks.len() - 1) as f64 / span
        } else {
            0.0
        }
    } else {
        0.0
    };
    let (lo, hi) = w
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
            (l.min(v), h.max(v))
        });
    let oscillates = hi - lo >= s.min_range;
    if !oscillates || peaks.len() < s.min_peaks || w.iter().any(|v| !v.is_finite()) {
        return (false, freq);
    }
    let rel = |a: f64, b: f64| (a - b).abs() / a.abs().max(b.abs()).max(f64::MIN_POSITIVE);
    let amp_ok = peaks
        .windows(2)
        .all(|p| rel(p[0].value, p[1].value) < s.tolerance);
    let iv: Vec<f64> = peaks.windows(2).map(|p| p[1].t - p[0].t).collect();
    let iv_ok = iv.windows(2).all(|d| rel(d[0], d[1]) < s.tolerance);
    (amp_ok && iv_ok, freq)
}

/// The periodicity measure over `signals` (e.g. neuron states of a feedback-free run), each
/// sampled every `dt` [s].
pub fn periodicity(signals: &[Vec<f64>], dt: f64, s: &PeriodicitySettings) -> Periodicity {
    let (periodic, frequencies): (Vec<bool>, Vec<f64>) =
        signals.iter().map(|x| signal_periodicity(x, dt, s)).unzip();
    let non_periodic = periodic.iter().filter(|p| !**p).count();
    let mut f: Vec<f64> = periodic
        .iter()
        .zip(&frequencies)
        .filter(|(p, _)| **p)
        .map(|(_, f)| *f)
        .collect();
    f.sort_by(f64::total_cmp);
    let frequency = match f.len() {
        0 => 0.0,
        n if n % 2 == 1 => f[n / 2],
        n => 0.5 * (f[n / 2 - 1] + f[n / 2]),
    };
    let penalty = s.neuron_penalty * non_periodic as f64
        + s.frequency_penalty * (s.min_frequency - frequency).max(0.0);
    Periodicity {
        penalty,
        non_periodic,
        frequency,
        periodic,
        frequencies,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn sample(f: impl Fn(f64) -> f64, dur: f64, dt: f64) -> Vec<f64> {
        (0..(dur / dt) as usize).map(|k| f(k as f64 * dt)).collect()
    }

    #[test]
    fn separates_periodic_drifting_and_aperiodic() {
        let dt = 0.005;
        let s = PeriodicitySettings::default();
        let periodic = sample(|t| 0.5 + (2.0 * PI * 1.1 * t).sin(), 20.0, dt);
        let growing = sample(|t| (1.0 + 0.1 * t) * (2.0 * PI * 1.1 * t).sin(), 20.0, dt);
        let chirp = sample(|t| (2.0 * PI * (1.5 * t - 0.02 * t * t)).sin(), 20.0, dt);
        let aperiodic = sample(
            |t| (2.0 * PI * 1.0 * t).sin() + 0.8 * (2.0 * PI * 1.618_034 * t).sin(),
            20.0,
            dt,
        );
        let silent = sample(|t| 0.3 + 1e-5 * (2.0 * PI * t).sin(), 20.0, dt);
        let slow = sample(|t| (2.0 * PI * 0.6 * t).sin(), 20.0, dt);
        let r = periodicity(
            &[periodic.clone(), growing, chirp, aperiodic, silent],
            dt,
            &s,
        );
        assert_eq!(r.periodic, vec![true, false, false, false, false]);
        assert_eq!(r.non_periodic, 4);
        assert!((r.frequency - 1.1).abs() < 0.01, "{}", r.frequency);
        assert!((r.penalty - 4.0).abs() < 1e-12);
        let ok = periodicity(&[periodic.clone(), periodic], dt, &s);
        assert_eq!(ok.penalty, 0.0);
        let low = periodicity(&[slow], dt, &s);
        assert_eq!(low.non_periodic, 0);
        assert!((low.penalty - (0.83 - 0.6)).abs() < 0.01, "{}", low.penalty);
    }
}
