//! Periodicity of feedback-free CPG signals (study §3.7.1): "periodicity is considered
//! achieved when the peaks in the neuron states differ by less than 4 % in amplitude and
//! the time between peaks differs by less than 4 %"; the penalty counts the neurons that
//! are not periodic and adds the frequency shortfall below 0.83 Hz.
//!
//! Reading of the text (issue 18; `models/study/README.md`):
//! - **One peak per cycle.** A cycle is one period of the signal's *dominant period*, the
//!   first autocorrelation maximum that is as high as the best one ([`dominant_period`]);
//!   "the peaks" are the largest value of each cycle, tracked from cycle to cycle. A limit
//!   cycle with two local maxima per period (a double-humped neuron) therefore has one
//!   peak per cycle, and a period-doubled one (its pattern repeats every second cycle of
//!   the rest of the network) is analysed at its own period.
//! - **Amplitude = peak-to-trough** of each cycle (the peak minus the lowest value before
//!   the next peak), not the value at the peak: a damped oscillation around a resting value
//!   of 0.27 has peaks of 0.2700x that "agree" to 4 % while its amplitude vanishes.
//! - **Sustained.** Successive cycles must agree to 4 % in amplitude and in period, the
//!   *last* cycle's amplitude must agree with the *first* analysed cycle's to 4 % (a decay
//!   of 1 % per cycle passes the successive test but not this one), and the peak-to-trough
//!   range of the last `sustain_window` seconds must reach `min_range` (a signal that was
//!   flat by the end of the run does not oscillate, whatever its first seconds did).
//! - **Floor.** Amplitude differences are relative to max(amplitudes, `min_range`), so a
//!   signal near zero is judged by the absolute floor, not by a raw ratio of tiny numbers.
//! - The analysed signal is the membrane state u of every neuron (the study: "the neuron
//!   states"), over the feedback-free run after `transient` seconds.
//! - The network's frequency is the median of the periodic neurons' frequencies, each
//!   1 / its mean tracked-peak interval (so a double-humped neuron counts once per cycle).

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
            let (x, value) = parabola(a, b, c);
            out.push(Peak {
                t: t0 + (k as f64 + x) * dt,
                value,
            });
        }
    }
    out
}

/// Vertex of the parabola through (−1, a), (0, b), (1, c): (offset in [−0.5, 0.5], value);
/// (0, b) when the three points are not strictly concave / convex.
fn parabola(a: f64, b: f64, c: f64) -> (f64, f64) {
    let den = a - 2.0 * b + c;
    if den == 0.0 || !den.is_finite() {
        return (0.0, b);
    }
    let x = (0.5 * (a - c) / den).clamp(-0.5, 0.5);
    (x, b - 0.25 * (a - c) * x)
}

/// Settings of the periodicity measure; defaults follow §3.7.1 where it gives numbers
/// (tolerance 4 %, 0.83 Hz); the others are this implementation's choices.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PeriodicitySettings {
    /// Largest relative difference of cycle amplitudes and periods [-], 0.04.
    pub tolerance: f64,
    /// Frequency below which the shortfall is penalized [Hz], 0.83.
    pub min_frequency: f64,
    /// Start of the analysed window [s], 5 (lets the network settle onto its limit cycle).
    pub transient: f64,
    /// Fewest complete cycles in the window for a neuron to count as periodic, 4.
    pub min_cycles: usize,
    /// Floor of the amplitude [signal unit], 1e-3: the last `sustain_window` seconds must
    /// span at least this, and amplitude differences below `tolerance`·`min_range` count as 0.
    pub min_range: f64,
    /// Length of the end of the window whose range must reach `min_range` [s], 5.
    pub sustain_window: f64,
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
            min_cycles: 4,
            min_range: 1e-3,
            sustain_window: 5.0,
            neuron_penalty: 1.0,
            frequency_penalty: 1.0,
        }
    }
}

impl PeriodicitySettings {
    /// Err naming the first invalid field.
    pub fn check(&self) -> Result<(), String> {
        let pos = |v: f64| v.is_finite() && v >= 0.0;
        let bad = if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            "tolerance"
        } else if !pos(self.min_frequency) {
            "min_frequency"
        } else if !pos(self.transient) {
            "transient"
        } else if self.min_cycles < 2 {
            "min_cycles"
        } else if !pos(self.min_range) {
            "min_range"
        } else if !(self.sustain_window.is_finite() && self.sustain_window > 0.0) {
            "sustain_window"
        } else if !pos(self.neuron_penalty) {
            "neuron_penalty"
        } else if !pos(self.frequency_penalty) {
            "frequency_penalty"
        } else {
            return Ok(());
        };
        Err(format!("periodicity settings: invalid `{bad}` in {self:?}"))
    }
}

/// Why a signal is or is not periodic, in the order the tests are made.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Passes every test.
    Periodic,
    /// A value is NaN or infinite.
    NotFinite,
    /// The last `sustain_window` seconds span less than `min_range`.
    Silent,
    /// No dominant period, or fewer than `min_cycles` cycles of it in the window.
    NoRhythm,
    /// Successive cycle periods differ by more than the tolerance.
    PeriodVaries,
    /// Successive cycle amplitudes differ by more than the tolerance.
    AmplitudeVaries,
    /// The last cycle's amplitude differs from the first analysed cycle's by more than the
    /// tolerance (a decaying or growing oscillation).
    NotSustained,
}

impl Verdict {
    /// A short name for logs and JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            Verdict::Periodic => "periodic",
            Verdict::NotFinite => "not finite",
            Verdict::Silent => "silent",
            Verdict::NoRhythm => "no rhythm",
            Verdict::PeriodVaries => "period varies",
            Verdict::AmplitudeVaries => "amplitude varies",
            Verdict::NotSustained => "not sustained",
        }
    }
}

/// The analysis of one signal over the window after the transient ([`analyse`]).
/// Serialized (serde, `replay --json`'s per-neuron analyses) as its summary: the verdict's
/// name, `amplitude` the size [`amplitude_of`] (not the field: a signal without cycles has
/// a size), `frequency_hz`, `period_s`, the cycles, the first and last cycle's amplitude,
/// the tail range and the mean; the change ratios and peak times stay out.
#[derive(Clone, Debug, PartialEq)]
pub struct SignalAnalysis {
    pub verdict: Verdict,
    /// Dominant period [s] (0 when none was found).
    pub period: f64,
    /// 1 / mean interval of the tracked peaks [Hz] (0 without two tracked peaks).
    pub frequency: f64,
    /// Complete cycles (peak to peak) analysed.
    pub cycles: usize,
    /// Mean peak-to-trough amplitude of the cycles [signal unit] (0 without cycles).
    pub amplitude: f64,
    /// Peak-to-trough amplitude of the first and of the last analysed cycle [signal unit].
    pub amplitude_first: f64,
    pub amplitude_last: f64,
    /// Largest relative difference of successive cycle amplitudes (floored) [-].
    pub amplitude_change: f64,
    /// Largest relative difference of successive cycle periods [-].
    pub period_change: f64,
    /// |last − first| cycle amplitude relative to the larger (floored) [-].
    pub sustain_change: f64,
    /// Peak-to-trough range of the last `sustain_window` seconds [signal unit].
    pub tail_range: f64,
    /// Mean of the window [signal unit].
    pub mean: f64,
    /// Times of the tracked peaks, one per cycle, from the start of the window [s].
    pub peak_times: Vec<f64>,
}

/// The size of an oscillation: the mean peak-to-trough amplitude of its cycles, or the
/// range of the last seconds when no cycle was found [signal unit].
pub fn amplitude_of(a: &SignalAnalysis) -> f64 {
    if a.cycles > 0 {
        a.amplitude
    } else if a.tail_range.is_finite() {
        a.tail_range
    } else {
        0.0
    }
}

/// By its name ([`Verdict::as_str`]).
impl serde::Serialize for Verdict {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.as_str())
    }
}

/// The summary of the type's doc; by hand, because `amplitude` is computed.
impl serde::Serialize for SignalAnalysis {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut m = s.serialize_struct("SignalAnalysis", 9)?;
        m.serialize_field("verdict", &self.verdict)?;
        m.serialize_field("amplitude", &amplitude_of(self))?;
        m.serialize_field("frequency_hz", &self.frequency)?;
        m.serialize_field("period_s", &self.period)?;
        m.serialize_field("cycles", &self.cycles)?;
        m.serialize_field("amplitude_first", &self.amplitude_first)?;
        m.serialize_field("amplitude_last", &self.amplitude_last)?;
        m.serialize_field("tail_range", &self.tail_range)?;
        m.serialize_field("mean", &self.mean)?;
        m.end()
    }
}

impl SignalAnalysis {
    pub fn periodic(&self) -> bool {
        self.verdict == Verdict::Periodic
    }

    /// An oscillation that neither dies out nor grows (tail range ≥ floor, enough cycles,
    /// first and last amplitudes agree), whether or not its cycles agree to the tolerance.
    pub fn sustained(&self) -> bool {
        matches!(
            self.verdict,
            Verdict::Periodic | Verdict::PeriodVaries | Verdict::AmplitudeVaries
        )
    }

    /// A rhythm of at least `min_cycles` cycles whose end is not flat, sustained or not
    /// (e.g. a neuron driven by the gait while it settles).
    pub fn oscillates(&self) -> bool {
        !matches!(
            self.verdict,
            Verdict::NotFinite | Verdict::Silent | Verdict::NoRhythm
        )
    }

    fn empty(verdict: Verdict, tail_range: f64, mean: f64) -> Self {
        SignalAnalysis {
            verdict,
            period: 0.0,
            frequency: 0.0,
            cycles: 0,
            amplitude: 0.0,
            amplitude_first: 0.0,
            amplitude_last: 0.0,
            amplitude_change: 0.0,
            period_change: 0.0,
            sustain_change: 0.0,
            tail_range,
            mean,
            peak_times: Vec::new(),
        }
    }
}

/// Target length of the block-averaged signal the autocorrelation is searched on.
const COARSE_SAMPLES: usize = 1000;
/// A later autocorrelation maximum counts as "as high as the best" within this margin;
/// the first such is the dominant period. Two cycles that differ by the 4 % tolerance in
/// amplitude still correlate above 0.999, so a period-doubled signal whose alternate cycles
/// differ by more shows its sub-period well below this margin.
const PERIOD_MARGIN: f64 = 0.01;

/// Normalized autocorrelation of `x` (mean removed by the caller) at lag `k` over the
/// overlap: Σ x_i x_{i+k} / √(Σ x_i² · Σ x_{i+k}²).
fn autocorrelation(x: &[f64], k: usize) -> f64 {
    let n = x.len() - k;
    let (mut s, mut a, mut b) = (0.0, 0.0, 0.0);
    for i in 0..n {
        let (p, q) = (x[i], x[i + k]);
        s += p * q;
        a += p * p;
        b += q * q;
    }
    let d = (a * b).sqrt();
    if d > 0.0 {
        s / d
    } else {
        0.0
    }
}

/// The dominant period of `x` (sampled every `dt` [s]) [s]: the first local maximum of its
/// normalized autocorrelation after the autocorrelation first turns negative whose height is
/// within [`PERIOD_MARGIN`] of the highest such maximum, searched on a block-averaged copy
/// (≈ 1000 samples) at lags up to len/`min_cycles`, then refined on the full signal by a
/// parabola through the autocorrelation around it. None for a flat signal or one without
/// such a maximum (no rhythm, or fewer than `min_cycles` periods in the record).
pub fn dominant_period(x: &[f64], dt: f64, min_cycles: usize) -> Option<f64> {
    let n = x.len();
    if n < 8 || x.iter().any(|v| !v.is_finite()) || !(dt > 0.0) {
        return None;
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    let y: Vec<f64> = x.iter().map(|v| v - mean).collect();
    if y.iter().all(|v| *v == 0.0) {
        return None;
    }
    let d = n.div_ceil(COARSE_SAMPLES).max(1);
    let z: Vec<f64> = y
        .chunks_exact(d)
        .map(|c| c.iter().sum::<f64>() / d as f64)
        .collect();
    let m = z.len();
    let k_max = (m / min_cycles.max(1)).min(m.saturating_sub(2));
    if k_max < 3 {
        return None;
    }
    let r: Vec<f64> = (0..=k_max).map(|k| autocorrelation(&z, k)).collect();
    let first_negative = r.iter().position(|v| *v < 0.0)?;
    let candidates: Vec<usize> = (first_negative.max(1)..k_max)
        .filter(|&k| r[k - 1] < r[k] && r[k] >= r[k + 1] && r[k] > 0.0)
        .collect();
    let best = candidates
        .iter()
        .map(|&k| r[k])
        .fold(f64::NEG_INFINITY, f64::max);
    let k = *candidates.iter().find(|&&k| r[k] >= best - PERIOD_MARGIN)?;
    // Refine on the full-rate signal around d·k.
    let lo = (d * k).saturating_sub(d + 1).max(1);
    let hi = (d * k + d + 1).min(n - 2);
    let full: Vec<(usize, f64)> = (lo..=hi).map(|j| (j, autocorrelation(&y, j))).collect();
    let (i, _) = full
        .iter()
        .enumerate()
        .max_by(|a, b| a.1 .1.total_cmp(&b.1 .1))?;
    let j = full[i].0;
    let off = if i > 0 && i + 1 < full.len() {
        parabola(full[i - 1].1, full[i].1, full[i + 1].1).0
    } else {
        0.0
    };
    Some((j as f64 + off) * dt)
}

/// Index and parabola-refined (time offset in samples, value) of the maximum (`sign` = 1)
/// or minimum (`sign` = −1) of `x[lo..hi]`.
fn extremum(x: &[f64], lo: usize, hi: usize, sign: f64) -> (usize, f64, f64) {
    let mut k = lo;
    for j in lo..hi {
        if sign * x[j] > sign * x[k] {
            k = j;
        }
    }
    if k > 0 && k + 1 < x.len() {
        let (o, v) = parabola(sign * x[k - 1], sign * x[k], sign * x[k + 1]);
        (k, o, sign * v)
    } else {
        (k, 0.0, x[k])
    }
}

/// Relative difference of `a` and `b`, relative to the larger magnitude and `floor`.
fn rel(a: f64, b: f64, floor: f64) -> f64 {
    let d = a.abs().max(b.abs()).max(floor);
    if d > 0.0 {
        (a - b).abs() / d
    } else {
        0.0
    }
}

/// Analyses one signal sampled every `dt` [s] (the module doc's tests), over the part
/// after `settings.transient`.
pub fn analyse(signal: &[f64], dt: f64, s: &PeriodicitySettings) -> SignalAnalysis {
    let skip = ((s.transient / dt).ceil() as usize).min(signal.len());
    let w = &signal[skip..];
    if w.iter().any(|v| !v.is_finite()) {
        return SignalAnalysis::empty(Verdict::NotFinite, f64::NAN, f64::NAN);
    }
    if w.len() < 3 {
        return SignalAnalysis::empty(Verdict::NoRhythm, 0.0, w.first().copied().unwrap_or(0.0));
    }
    let mean = w.iter().sum::<f64>() / w.len() as f64;
    let tail_n = ((s.sustain_window / dt).round() as usize).clamp(1, w.len());
    let tail = &w[w.len() - tail_n..];
    let (lo, hi) = tail
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
            (l.min(v), h.max(v))
        });
    let tail_range = hi - lo;
    if tail_range < s.min_range || tail_range == 0.0 {
        return SignalAnalysis::empty(Verdict::Silent, tail_range, mean);
    }
    let Some(period) = dominant_period(w, dt, s.min_cycles) else {
        return SignalAnalysis::empty(Verdict::NoRhythm, tail_range, mean);
    };
    // Track one peak per cycle: the maximum within ±T/4 of the previous peak + T.
    let t_samples = period / dt;
    let quarter = (0.25 * t_samples).max(1.0);
    let first_hi = (t_samples.ceil() as usize + 1).min(w.len());
    let mut peaks: Vec<(usize, f64, f64)> = vec![extremum(w, 0, first_hi, 1.0)];
    loop {
        let (k, o, _) = *peaks.last().unwrap();
        let centre = k as f64 + o + t_samples;
        let a = (centre - quarter).floor().max(0.0) as usize;
        let b = (centre + quarter).ceil() as usize + 1;
        if b > w.len() {
            break;
        }
        let p = extremum(w, a, b, 1.0);
        if p.0 <= k {
            break;
        }
        peaks.push(p);
    }
    let times: Vec<f64> = peaks.iter().map(|(k, o, _)| (*k as f64 + o) * dt).collect();
    let cycles = peaks.len().saturating_sub(1);
    let mut out = SignalAnalysis::empty(Verdict::NoRhythm, tail_range, mean);
    out.period = period;
    out.peak_times = times.clone();
    if cycles == 0 {
        return out;
    }
    out.frequency = cycles as f64 / (times[cycles] - times[0]);
    let amps: Vec<f64> = peaks
        .windows(2)
        .map(|p| p[0].2 - extremum(w, p[0].0, p[1].0 + 1, -1.0).2)
        .collect();
    let intervals: Vec<f64> = times.windows(2).map(|t| t[1] - t[0]).collect();
    out.cycles = cycles;
    out.amplitude = amps.iter().sum::<f64>() / cycles as f64;
    out.amplitude_first = amps[0];
    out.amplitude_last = amps[cycles - 1];
    out.amplitude_change = amps
        .windows(2)
        .map(|a| rel(a[0], a[1], s.min_range))
        .fold(0.0, f64::max);
    out.period_change = intervals
        .windows(2)
        .map(|d| rel(d[0], d[1], 0.0))
        .fold(0.0, f64::max);
    out.sustain_change = rel(out.amplitude_first, out.amplitude_last, s.min_range);
    out.verdict = if cycles < s.min_cycles {
        Verdict::NoRhythm
    } else if out.sustain_change >= s.tolerance {
        Verdict::NotSustained
    } else if out.period_change >= s.tolerance {
        Verdict::PeriodVaries
    } else if out.amplitude_change >= s.tolerance {
        Verdict::AmplitudeVaries
    } else {
        Verdict::Periodic
    };
    out
}

/// Result of [`periodicity`]. Serialized (serde, `replay --json`'s `cpg.periodicity`) as
/// the penalty, the count and the frequency; the per-signal lists stay out.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Periodicity {
    /// neuron_penalty · non_periodic + frequency_penalty · max(0, min_frequency − frequency) [-]; 0 = pass.
    pub penalty: f64,
    /// Number of non-periodic signals.
    pub non_periodic: usize,
    /// Median frequency of the periodic signals [Hz] (0 when none is periodic).
    #[serde(rename = "frequency_hz")]
    pub frequency: f64,
    /// Per signal: periodic?
    #[serde(skip)]
    pub periodic: Vec<bool>,
    /// Per signal: frequency [Hz] of its tracked peaks (0 without two).
    #[serde(skip)]
    pub frequencies: Vec<f64>,
    /// Per signal: the full analysis.
    #[serde(skip)]
    pub signals: Vec<SignalAnalysis>,
}

/// Median of `v` (0 when empty).
pub(crate) fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => 0.0,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// The periodicity measure over `signals` (e.g. neuron states of a feedback-free run), each
/// sampled every `dt` [s].
pub fn periodicity(signals: &[Vec<f64>], dt: f64, s: &PeriodicitySettings) -> Periodicity {
    let analyses: Vec<SignalAnalysis> = signals.iter().map(|x| analyse(x, dt, s)).collect();
    let periodic: Vec<bool> = analyses.iter().map(SignalAnalysis::periodic).collect();
    let frequencies: Vec<f64> = analyses.iter().map(|a| a.frequency).collect();
    let non_periodic = periodic.iter().filter(|p| !**p).count();
    let frequency = median(
        analyses
            .iter()
            .filter(|a| a.periodic())
            .map(|a| a.frequency)
            .collect(),
    );
    let penalty = s.neuron_penalty * non_periodic as f64
        + s.frequency_penalty * (s.min_frequency - frequency).max(0.0);
    Periodicity {
        penalty,
        non_periodic,
        frequency,
        periodic,
        frequencies,
        signals: analyses,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{PI, TAU};

    fn sample(f: impl Fn(f64) -> f64, dur: f64, dt: f64) -> Vec<f64> {
        (0..(dur / dt) as usize).map(|k| f(k as f64 * dt)).collect()
    }

    const DT: f64 = 0.005;

    #[test]
    fn separates_periodic_drifting_and_aperiodic() {
        let s = PeriodicitySettings::default();
        let periodic = sample(|t| 0.5 + (2.0 * PI * 1.1 * t).sin(), 20.0, DT);
        let growing = sample(|t| (1.0 + 0.1 * t) * (2.0 * PI * 1.1 * t).sin(), 20.0, DT);
        let chirp = sample(|t| (2.0 * PI * (1.5 * t - 0.02 * t * t)).sin(), 20.0, DT);
        let aperiodic = sample(
            |t| (2.0 * PI * 1.0 * t).sin() + 0.8 * (2.0 * PI * 1.618_034 * t).sin(),
            20.0,
            DT,
        );
        let silent = sample(|t| 0.3 + 1e-5 * (2.0 * PI * t).sin(), 20.0, DT);
        let slow = sample(|t| (2.0 * PI * 0.6 * t).sin(), 20.0, DT);
        let r = periodicity(
            &[periodic.clone(), growing, chirp, aperiodic, silent],
            DT,
            &s,
        );
        let v: Vec<Verdict> = r.signals.iter().map(|a| a.verdict).collect();
        assert_eq!(r.periodic, vec![true, false, false, false, false], "{v:?}");
        assert_eq!(v[1], Verdict::NotSustained);
        assert_eq!(v[4], Verdict::Silent);
        assert_eq!(r.non_periodic, 4);
        assert!((r.frequency - 1.1).abs() < 0.005, "{}", r.frequency);
        assert!((r.penalty - 4.0).abs() < 1e-12);
        // Peak-to-trough amplitude of a unit sine is 2.
        assert!((r.signals[0].amplitude - 2.0).abs() < 1e-3);
        assert!((r.signals[0].period - 1.0 / 1.1).abs() < 2e-3);
        let ok = periodicity(&[periodic.clone(), periodic], DT, &s);
        assert_eq!(ok.penalty, 0.0);
        let low = periodicity(&[slow], DT, &s);
        assert_eq!(low.non_periodic, 0);
        assert!(
            (low.penalty - (0.83 - 0.6)).abs() < 0.005,
            "{}",
            low.penalty
        );
    }

    /// A damped focus around a resting value, as the TLU two-step network's free run: its
    /// peaks' *values* agree to 4 % (0.27 ± a little), its period is constant, and over
    /// the whole window its range exceeds 1e-3, so the old measure passed it.
    #[test]
    fn a_damped_oscillation_fails_however_slow_the_decay() {
        let s = PeriodicitySettings::default();
        for (decay_per_cycle, verdict) in [
            (0.33, Verdict::Silent),
            (0.05, Verdict::NotSustained),
            (0.01, Verdict::NotSustained),
        ] {
            let f = 2.3;
            let alpha = -(1.0f64 - decay_per_cycle).ln() * f;
            let x = sample(
                |t| 0.27 + 0.01 * (-alpha * t).exp() * (TAU * f * t).sin(),
                20.0,
                DT,
            );
            let a = analyse(&x, DT, &s);
            assert_eq!(a.verdict, verdict, "{decay_per_cycle}: {a:?}");
            // The successive-peak test alone would not see a 1 % decay.
            if decay_per_cycle == 0.01 {
                assert!(a.amplitude_change < s.tolerance);
                assert!(a.sustain_change > s.tolerance);
            }
        }
        // The same slow decay of a large oscillation (tail range well above the floor).
        let x = sample(|t| (-0.05 * t).exp() * (TAU * 1.0 * t).sin(), 20.0, DT);
        assert_eq!(analyse(&x, DT, &s).verdict, Verdict::NotSustained);
    }

    /// A period-1 limit cycle with two local maxima per period (as TLU mimic's RG-E and KE:
    /// maxima 0.05 s and 0.37 s apart) and a period-doubled one (as UBG's knee) both pass.
    #[test]
    fn double_humped_and_period_doubled_limit_cycles_pass() {
        let s = PeriodicitySettings::default();
        let f = 2.38;
        let hump = sample(
            |t| 0.2 + 0.3 * (TAU * f * t).sin() + 0.2 * (2.0 * TAU * f * t + 2.0).sin(),
            20.0,
            DT,
        );
        assert!(
            find_peaks(&hump[1000..1200], 0.0, DT).len() > 3,
            "two local maxima per cycle"
        );
        let a = analyse(&hump, DT, &s);
        assert_eq!(a.verdict, Verdict::Periodic, "{a:?}");
        assert!((a.frequency - f).abs() < 0.01, "{}", a.frequency);
        // Alternating peaks 0.30 and 0.16, one cycle of the pattern every 1.39 s.
        let doubled = sample(
            |t| {
                let ph = (t / 1.39).fract();
                let bump = |c: f64, h: f64| h * (-((ph - c) / 0.08).powi(2)).exp();
                bump(0.25, 0.30) + bump(0.75, 0.16)
            },
            20.0,
            DT,
        );
        let a = analyse(&doubled, DT, &s);
        assert_eq!(a.verdict, Verdict::Periodic, "{a:?}");
        assert!((a.period - 1.39).abs() < 0.01, "{}", a.period);
        // A flat neuron fails.
        let flat = vec![0.27; 4000];
        assert_eq!(analyse(&flat, DT, &s).verdict, Verdict::Silent);
        // Not finite.
        let mut nan = hump.clone();
        nan[3000] = f64::NAN;
        assert_eq!(analyse(&nan, DT, &s).verdict, Verdict::NotFinite);
    }

    #[test]
    fn near_zero_signals_are_judged_by_the_floor() {
        // A small sustained oscillation whose trough sits at −0.002 and peak at 0.035
        // (TLU mimic's In-F): its peak *values* jitter by a few % relative, its
        // peak-to-trough amplitude does not.
        let s = PeriodicitySettings::default();
        let x = sample(
            |t| 0.0165 + 0.0185 * (TAU * 2.37 * t).sin() + 0.0005 * (TAU * 0.31 * t).sin(),
            20.0,
            DT,
        );
        let a = analyse(&x, DT, &s);
        assert_eq!(a.verdict, Verdict::Periodic, "{a:?}");
        // Below the floor: silent.
        let tiny = sample(|t| 4e-4 * (TAU * 2.0 * t).sin(), 20.0, DT);
        assert_eq!(analyse(&tiny, DT, &s).verdict, Verdict::Silent);
    }

    #[test]
    fn settings_are_checked() {
        assert!(PeriodicitySettings::default().check().is_ok());
        let bad = PeriodicitySettings {
            min_cycles: 1,
            ..Default::default()
        };
        assert!(bad.check().unwrap_err().contains("min_cycles"));
        let bad = PeriodicitySettings {
            tolerance: f64::NAN,
            ..Default::default()
        };
        assert!(bad.check().unwrap_err().contains("tolerance"));
    }
}
