//! Is the CPG the rhythm? (issue 18). Diagnostics of a CPG controller in a gait and in a
//! feedback-free run, and the validity rule a CPG solution must meet to count as one.
//!
//! - [`CpgRecord`]: what a simulation records of the CPG while it drives the muscles
//!   (membrane states, stance per leg, the integral of each muscle's CPG / reflex /
//!   vestibular excitation), one [`CpgRecord::push`] per control step.
//! - [`diagnose`]: per neuron the amplitude and dominant frequency of u and of the output
//!   y = max(0, u) ([`crate::periodicity::analyse`]) in the gait and in a free run;
//!   flexor/extensor and left/right phase lags; free against entrained frequency; every
//!   half-centre's Matsuoka condition ([`half_centres`]); each muscle's excitation share
//!   per path; and the periodicity measure of the free run (§3.7.1).
//! - [`ValidityRule`] / [`validity`]: a solution counts only if it walks the full
//!   duration, meets the Gait minimum velocity and the periodicity measure, and every
//!   rhythm-generating neuron oscillates in the gait with an output amplitude of at least
//!   `min_amplitude_fraction` of its free-run amplitude (and at least `min_amplitude`).
//!   The thresholds are data: a `CpgValidity { … }` block ([`ValidityRule::from_node`]).
//!
//! **Half-centres.** A pair of neurons with inhibition both ways is a half-centre:
//! *direct* (w_ij < 0 and w_ji < 0: UBG HF↔HE, KF↔KE, AF↔AE, HF↔HF_o, HE↔HE_o; TLU
//! RGF↔RGF_o, RGE↔RGE_o) or *mediated* by interneurons (i excites k, k inhibits j, and
//! j excites l, l inhibits i: TLU RGF → InF ⊣ RGE, RGE → InE ⊣ RGF). Matsuoka's condition
//! for a symmetric pair with mutual inhibition a (equations.md §6.2; Matsuoka 1985):
//! 1 + τ_r/τ_a < a < 1 + b. For a pair of unequal neurons the means of τ_r, τ_a, b and the
//! geometric mean of the two inhibitions are used (`exact = false`). A mediated
//! inhibition acts only while the interneuron fires, above its threshold y_i >
//! −s0_k / w_ki (`recruitment`); above it the interneuron at rest follows its input with
//! gain w_ki / (1 + b_k) (Eqs. 1–2 with f = y), so the effective inhibition is
//! |w_jk| · w_ki / (1 + b_k). The rhythm-generating neurons are the members of the
//! half-centres (UBG: all 12; TLU: RG-F and RG-E of both legs).

use crate::cpg::CpgController;
use crate::excitation::Excitations;
use crate::matsuoka::{half_centre_frequency, half_centre_oscillates, output};
use crate::par::check_keys;
use crate::periodicity::{
    amplitude_of, analyse, periodicity, Periodicity, PeriodicitySettings, SignalAnalysis,
};
use zml::Node;

/// What a simulation records of a CPG while it drives the muscles.
#[derive(Clone, Debug, PartialEq)]
pub struct CpgRecord {
    /// Control step [s].
    pub dt: f64,
    /// Time of each recorded step [s].
    pub t: Vec<f64>,
    /// Membrane state u per neuron (network order), per step [-].
    pub u: Vec<Vec<f64>>,
    /// Stance per leg (0 = right, 1 = left), per step.
    pub stance: Vec<[bool; 2]>,
    /// Muscle names (the excitation index order).
    pub muscle_names: Vec<String>,
    /// Per muscle: ∫|motor|, ∫|reflex|, ∫|vestibular| excitation dt [s].
    pub motor: Vec<f64>,
    pub reflex: Vec<f64>,
    pub vestibular: Vec<f64>,
}

impl CpgRecord {
    /// An empty record for `cpg`'s network and the model's muscles.
    pub fn new(cpg: &CpgController, muscle_names: Vec<String>) -> Self {
        let m = muscle_names.len();
        CpgRecord {
            dt: cpg.dt,
            t: Vec::new(),
            u: vec![Vec::new(); cpg.network.len()],
            stance: Vec::new(),
            muscle_names,
            motor: vec![0.0; m],
            reflex: vec![0.0; m],
            vestibular: vec![0.0; m],
        }
    }

    /// Records one control step at time `t` [s]: `cpg`'s state and phase after its update,
    /// and (if given) the excitation contributions it produced.
    pub fn push(&mut self, t: f64, cpg: &CpgController, excitations: Option<&Excitations>) {
        self.t.push(t);
        for (v, u) in self.u.iter_mut().zip(&cpg.state.u) {
            v.push(*u);
        }
        self.stance.push(cpg.stance);
        if let Some(e) = excitations {
            for m in 0..self.motor.len().min(e.len()) {
                self.motor[m] += e.motor[m].abs() * self.dt;
                self.reflex[m] += e.reflex[m].abs() * self.dt;
                self.vestibular[m] += e.vestibular[m].abs() * self.dt;
            }
        }
    }

    pub fn len(&self) -> usize {
        self.t.len()
    }

    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Stride frequency [Hz]: 1 / the median interval of the right leg's stance onsets (0
    /// with fewer than two).
    /// An onset counts after at least [`MIN_SWING`] s of swing, so that the vertical GRF
    /// flickering around the stance threshold does not split a stance.
    pub fn stride_frequency(&self) -> f64 {
        let mut onsets: Vec<f64> = Vec::new();
        let mut swing_from: Option<f64> = None;
        for k in 0..self.len() {
            match (self.stance[k][0], swing_from) {
                (false, None) => swing_from = Some(self.t[k]),
                (true, Some(t0)) => {
                    if self.t[k] - t0 >= MIN_SWING && k > 0 {
                        onsets.push(self.t[k]);
                    }
                    swing_from = None;
                }
                _ => {}
            }
        }
        // 1 / the median stride: an occasional extra onset splits one stride, not the median.
        let strides: Vec<f64> = onsets.windows(2).map(|w| w[1] - w[0]).collect();
        let m = crate::periodicity::median(strides);
        if m > 0.0 {
            1.0 / m
        } else {
            0.0
        }
    }
}

/// Shortest swing before a stance onset counts as a new stride [s].
pub const MIN_SWING: f64 = 0.1;

/// How a half-centre's neurons inhibit each other.
#[derive(Clone, Debug, PartialEq)]
pub enum Coupling {
    /// Direct synapses both ways.
    Direct,
    /// Through interneurons: `via[0]` carries the inhibition from `neurons[0]` to
    /// `neurons[1]`, `via[1]` the reverse.
    Mediated { via: [String; 2] },
}

impl Coupling {
    /// The interneurons (None: direct).
    pub fn via(&self) -> Option<&[String; 2]> {
        match self {
            Coupling::Direct => None,
            Coupling::Mediated { via } => Some(via),
        }
    }
}

/// A coupling as JSON's `via`: null when direct, else the two interneurons.
fn serialize_via<S: serde::Serializer>(c: &Coupling, s: S) -> Result<S::Ok, S::Error> {
    serde::Serialize::serialize(&c.via(), s)
}

/// A half-centre of the network and Matsuoka's oscillation condition for it. Serialized
/// (serde, `replay --json`'s `cpg.half_centres`) without the pair means τ_r, τ_a, b.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct HalfCentre {
    /// The two neurons (expanded names, e.g. `HF_r`, `HE_r`).
    pub neurons: [String; 2],
    #[serde(rename = "via", serialize_with = "serialize_via")]
    pub coupling: Coupling,
    /// The two neurons are of different legs.
    pub interlimb: bool,
    /// Effective mutual inhibition a [-] (module doc).
    pub a: f64,
    /// Pair means of τ_r [s], τ_a [s] and b [-].
    #[serde(skip)]
    pub tau_r: f64,
    #[serde(skip)]
    pub tau_a: f64,
    #[serde(skip)]
    pub b: f64,
    /// Matsuoka's bounds 1 + τ_r/τ_a and 1 + b [-].
    pub lower: f64,
    pub upper: f64,
    /// lower < a < upper.
    pub oscillates: bool,
    /// Identical neurons, symmetric direct inhibition: the condition is exact.
    pub exact: bool,
    /// Describing-function frequency estimate [Hz] (equations.md §6.2), if defined.
    pub estimate_hz: Option<f64>,
    /// Mediated only: the output y of `neurons[0]` / `neurons[1]` above which its
    /// interneuron fires [-] (0 for an interneuron with s0 ≥ 0).
    pub recruitment: Option<[f64; 2]>,
}

/// Dense weight matrix w[target][source] of `cpg`'s network (synapses summed).
fn weights(cpg: &CpgController) -> Vec<Vec<f64>> {
    let n = cpg.network.len();
    let mut w = vec![vec![0.0; n]; n];
    for s in &cpg.network.synapses {
        w[s.target][s.source] += s.weight;
    }
    w
}

/// The index of the same neuron in the other leg.
fn mirror(cpg: &CpgController, i: usize) -> usize {
    let m = cpg.neurons_per_leg;
    (i + m) % (2 * m)
}

/// Every half-centre of `cpg`'s network (module doc), a left-leg pair omitted when the
/// mirrored right-leg pair is listed.
pub fn half_centres(cpg: &CpgController) -> Vec<HalfCentre> {
    let n = cpg.network.len();
    let w = weights(cpg);
    let names = &cpg.network.names;
    let p = &cpg.network.neurons;
    let mut seen: Vec<(usize, usize)> = Vec::new();
    let mut out = Vec::new();
    for i in 0..n {
        for j in (i + 1)..n {
            let key = |a: usize, b: usize| (a.min(b), a.max(b));
            if seen.contains(&key(mirror(cpg, i), mirror(cpg, j))) {
                continue;
            }
            // Direct: w_ji < 0 and w_ij < 0.
            let (coupling, a_ij, a_ji, recruitment) = if w[j][i] < 0.0 && w[i][j] < 0.0 {
                (Coupling::Direct, -w[j][i], -w[i][j], None)
            } else {
                // Mediated: i → k ⊣ j and j → l ⊣ i.
                let via = |from: usize, to: usize| {
                    (0..n).find(|&k| k != from && k != to && w[k][from] > 0.0 && w[to][k] < 0.0)
                };
                let (Some(k), Some(l)) = (via(i, j), via(j, i)) else {
                    continue;
                };
                let gain =
                    |from: usize, k: usize, to: usize| -w[to][k] * w[k][from] / (1.0 + p[k].b);
                let threshold = |from: usize, k: usize| (-p[k].s0).max(0.0) / w[k][from];
                (
                    Coupling::Mediated {
                        via: [names[k].clone(), names[l].clone()],
                    },
                    gain(i, k, j),
                    gain(j, l, i),
                    Some([threshold(i, k), threshold(j, l)]),
                )
            };
            seen.push(key(i, j));
            let (pi, pj) = (p[i], p[j]);
            let tau_r = 0.5 * (pi.tau_r + pj.tau_r);
            let tau_a = 0.5 * (pi.tau_a + pj.tau_a);
            let b = 0.5 * (pi.b + pj.b);
            let a = (a_ij * a_ji).sqrt();
            let m = cpg.neurons_per_leg;
            out.push(HalfCentre {
                neurons: [names[i].clone(), names[j].clone()],
                exact: coupling == Coupling::Direct && pi == pj && a_ij == a_ji,
                coupling,
                interlimb: (i < m) != (j < m),
                a,
                tau_r,
                tau_a,
                b,
                lower: 1.0 + tau_r / tau_a,
                upper: 1.0 + b,
                oscillates: half_centre_oscillates(tau_r, tau_a, a, b),
                estimate_hz: half_centre_frequency(tau_r, tau_a, a, b),
                recruitment,
            });
        }
    }
    out
}

/// Indices of the rhythm-generating neurons: the members of the half-centres, both legs.
pub fn rhythm_neurons(cpg: &CpgController) -> Vec<usize> {
    let mut v: Vec<usize> = Vec::new();
    for h in half_centres(cpg) {
        for name in &h.neurons {
            if let Some(i) = cpg.network.index(name) {
                v.extend([i, mirror(cpg, i)]);
            }
        }
    }
    v.sort_unstable();
    v.dedup();
    v
}

/// One neuron in the gait and in the free run (serde: `replay --json`'s `cpg.neurons`,
/// without `interneuron`).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct NeuronDiagnostics {
    /// Expanded name, e.g. `RGE_r`.
    pub name: String,
    /// A member of a half-centre ([`rhythm_neurons`]).
    pub rhythm: bool,
    /// Neither a half-centre member nor a motor neuron (TLU In-F, In-E): the relay of a
    /// mediated half-centre (issue 26: checked by the rule with `interneurons = 1`).
    #[serde(skip)]
    pub interneuron: bool,
    /// u and y = max(0, u) in the gait record (after `gait_settle`).
    pub gait: SignalAnalysis,
    pub gait_output: SignalAnalysis,
    /// u and y in the feedback-free run (after the periodicity transient).
    pub free: SignalAnalysis,
    pub free_output: SignalAnalysis,
}

/// Which two neurons a phase lag relates (serde: `flexor_extensor`, `left_right`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LagKind {
    /// `<X>F` and `<X>E` of one leg.
    FlexorExtensor,
    /// `<N>_r` and `<N>_l`.
    LeftRight,
}

/// Phase of neuron `b` behind neuron `a` in cycles [0, 1) ([`phase_lag`]).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct PhaseLag {
    pub kind: LagKind,
    pub a: String,
    pub b: String,
    /// In the gait record and in the free run (None unless both oscillate).
    #[serde(rename = "gait_cycles")]
    pub gait: Option<f64>,
    #[serde(rename = "free_cycles")]
    pub free: Option<f64>,
}

/// Share of each path in a muscle's excitation over the record: ∫|path| / ∫(|motor| +
/// |reflex| + |vestibular|) [-] (0 each for a muscle without excitation). Serialized as
/// `replay --json` writes it; `report` reads it back.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ExcitationShare {
    pub muscle: String,
    pub cpg: f64,
    pub reflex: f64,
    pub vestibular: f64,
}

/// Settings of [`diagnose`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DiagnosticsSettings {
    /// How signals are analysed (tolerance, floor, sustain window) and the free run's
    /// transient: the periodicity measure's (§3.7.1).
    pub periodicity: PeriodicitySettings,
    /// Length of the feedback-free run [s]; 20.
    pub free_run_duration: f64,
    /// Start of the analysed part of the gait record, from its first step [s]; 2 (the
    /// CPG settles on the stride after the switch).
    pub gait_settle: f64,
}

impl Default for DiagnosticsSettings {
    fn default() -> Self {
        DiagnosticsSettings {
            periodicity: PeriodicitySettings::default(),
            free_run_duration: 20.0,
            gait_settle: 2.0,
        }
    }
}

/// Everything [`diagnose`] finds. Serialized (serde) as the fields of `replay --json`'s
/// `cpg`, without the free run itself.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct CpgDiagnostics {
    pub neurons: Vec<NeuronDiagnostics>,
    pub half_centres: Vec<HalfCentre>,
    pub phase_lags: Vec<PhaseLag>,
    /// The entrained neuron's (H-F / RG-F) frequency in the free run, mean of both legs,
    /// 0 for a leg whose oscillation is not sustained [Hz].
    #[serde(rename = "free_frequency_hz")]
    pub free_frequency: f64,
    /// The same in the gait record, 0 for a leg without a rhythm [Hz].
    #[serde(rename = "entrained_frequency_hz")]
    pub entrained_frequency: f64,
    /// Stride frequency of the record (right-leg stance onsets) [Hz].
    #[serde(rename = "stride_frequency_hz")]
    pub stride_frequency: f64,
    #[serde(rename = "excitation_shares")]
    pub shares: Vec<ExcitationShare>,
    /// The periodicity measure (§3.7.1) of the free run.
    pub periodicity: Periodicity,
    /// The free run itself: u per neuron per control step.
    #[serde(skip)]
    pub free_run: Vec<Vec<f64>>,
}

impl CpgDiagnostics {
    /// The neuron called `name`.
    pub fn neuron(&self, name: &str) -> Option<&NeuronDiagnostics> {
        self.neurons.iter().find(|n| n.name == name)
    }
}

/// Phase of `b` behind `a` in cycles [0, 1): the lag in [0, `period`) [s] that maximizes
/// their normalized cross-correlation (means removed), divided by `period`. Both sampled
/// every `dt` [s]. None for a period ≤ 0, unequal lengths or too short a record.
pub fn phase_lag(a: &[f64], b: &[f64], dt: f64, period: f64) -> Option<f64> {
    if !(period > 0.0) || !(dt > 0.0) || a.len() != b.len() {
        return None;
    }
    let p = period / dt;
    let k_max = p.ceil() as usize;
    if a.len() < 2 * k_max + 2 {
        return None;
    }
    let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len() as f64;
    let (ma, mb) = (mean(a), mean(b));
    // Lag k ≥ 0: `b` k samples behind `a`.
    let c = |k: usize| xcorr(&a[..a.len() - k], &b[k..], ma, mb);
    let r: Vec<f64> = (0..=k_max + 1).map(c).collect();
    let k = (0..=k_max).max_by(|&i, &j| r[i].total_cmp(&r[j]))?;
    // Parabola through the neighbours (at k = 0 the left neighbour is lag −1 ≡ p − 1).
    let left = if k > 0 {
        r[k - 1]
    } else {
        xcorr(&a[1..], &b[..b.len() - 1], ma, mb)
    };
    let den = left - 2.0 * r[k] + r[k + 1];
    let off = if den < 0.0 {
        (0.5 * (left - r[k + 1]) / den).clamp(-0.5, 0.5)
    } else {
        0.0
    };
    Some(((k as f64 + off) / p).rem_euclid(1.0))
}

/// Normalized cross-correlation of equal-length `x` and `y` about the means `mx`, `my`
/// (0 where either is constant): one lag of [`phase_lag`].
fn xcorr(x: &[f64], y: &[f64], mx: f64, my: f64) -> f64 {
    let (mut s, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for (&xi, &yi) in x.iter().zip(y) {
        let (u, v) = (xi - mx, yi - my);
        s += u * v;
        sx += u * u;
        sy += v * v;
    }
    let d = (sx * sy).sqrt();
    if d > 0.0 {
        s / d
    } else {
        0.0
    }
}

/// Diagnoses `cpg` from a gait `record` and a feedback-free run (module doc).
pub fn diagnose(
    cpg: &CpgController,
    record: &CpgRecord,
    s: &DiagnosticsSettings,
) -> CpgDiagnostics {
    let net = &cpg.network;
    let n = net.len();
    let free_run = cpg.free_run(s.free_run_duration);
    let gait_settings = PeriodicitySettings {
        transient: s.gait_settle,
        ..s.periodicity
    };
    let rhythm = rhythm_neurons(cpg);
    let motor: Vec<usize> = cpg
        .terms
        .iter()
        .filter_map(|t| match t.basis {
            crate::cpg::Basis::Neuron(i) => Some(i),
            _ => None,
        })
        .collect();
    let y = |x: &[f64]| x.iter().map(|v| output(*v)).collect::<Vec<f64>>();
    let empty: Vec<f64> = Vec::new();
    let gait_u = |i: usize| record.u.get(i).unwrap_or(&empty);
    let neurons: Vec<NeuronDiagnostics> = (0..n)
        .map(|i| NeuronDiagnostics {
            name: net.names[i].clone(),
            rhythm: rhythm.contains(&i),
            interneuron: !rhythm.contains(&i) && !motor.contains(&i),
            gait: analyse(gait_u(i), record.dt, &gait_settings),
            gait_output: analyse(&y(gait_u(i)), record.dt, &gait_settings),
            free: analyse(&free_run[i], cpg.dt, &s.periodicity),
            free_output: analyse(&y(&free_run[i]), cpg.dt, &s.periodicity),
        })
        .collect();
    // Phase lags: <X>F / <X>E per leg, N_r / N_l.
    let skip = |dt: f64, t: f64, len: usize| ((t / dt).ceil() as usize).min(len);
    let gs = skip(record.dt, s.gait_settle, record.len());
    let fs = skip(
        cpg.dt,
        s.periodicity.transient,
        free_run.first().map_or(0, Vec::len),
    );
    // A lag needs both neurons to oscillate; the period is `a`'s.
    let period = |a: &SignalAnalysis, b: &SignalAnalysis| {
        if a.oscillates() && b.oscillates() {
            a.period
        } else {
            0.0
        }
    };
    let lag = |i: usize, j: usize, kind: LagKind| PhaseLag {
        kind,
        a: net.names[i].clone(),
        b: net.names[j].clone(),
        gait: phase_lag(
            &gait_u(i)[gs.min(gait_u(i).len())..],
            &gait_u(j)[gs.min(gait_u(j).len())..],
            record.dt,
            period(&neurons[i].gait, &neurons[j].gait),
        ),
        free: phase_lag(
            &free_run[i][fs..],
            &free_run[j][fs..],
            cpg.dt,
            period(&neurons[i].free, &neurons[j].free),
        ),
    };
    let mut phase_lags = Vec::new();
    let m = cpg.neurons_per_leg;
    for i in 0..n {
        let name = &net.names[i];
        let (base, side) = name.split_at(name.len().saturating_sub(2));
        if let Some(stem) = base.strip_suffix('F') {
            if let Some(j) = net.index(&format!("{stem}E{side}")) {
                phase_lags.push(lag(i, j, LagKind::FlexorExtensor));
            }
        }
    }
    for i in 0..m.min(n) {
        phase_lags.push(lag(i, mirror(cpg, i), LagKind::LeftRight));
    }
    let leg_mean = |f: &dyn Fn(usize) -> f64| {
        let e = cpg.entrained_neurons();
        0.5 * (f(e[0]) + f(e[1]))
    };
    // Free: only a sustained oscillation has a frequency of its own (a damped focus has
    // none); entrained: any rhythm the gait imposes, settled or not.
    let free_frequency = leg_mean(&|i| {
        let a = &neurons[i].free;
        if a.sustained() {
            a.frequency
        } else {
            0.0
        }
    });
    let entrained_frequency = leg_mean(&|i| {
        let a = &neurons[i].gait;
        if a.oscillates() {
            a.frequency
        } else {
            0.0
        }
    });
    let shares = record
        .muscle_names
        .iter()
        .enumerate()
        .map(|(k, name)| {
            let total = record.motor[k] + record.reflex[k] + record.vestibular[k];
            let f = |x: f64| if total > 0.0 { x / total } else { 0.0 };
            ExcitationShare {
                muscle: name.clone(),
                cpg: f(record.motor[k]),
                reflex: f(record.reflex[k]),
                vestibular: f(record.vestibular[k]),
            }
        })
        .collect();
    CpgDiagnostics {
        periodicity: periodicity(&free_run, cpg.dt, &s.periodicity),
        neurons,
        half_centres: half_centres(cpg),
        phase_lags,
        free_frequency,
        entrained_frequency,
        stride_frequency: record.stride_frequency(),
        shares,
        free_run,
    }
}

/// The validity rule for CPG solutions (issue 18); thresholds are data
/// ([`ValidityRule::from_node`]).
///
/// ```text
/// CpgValidity {
///     min_velocity = 1.0             # [m/s] the Gait measure's minimum (§3.7.1)
///     full_duration = 1              # must walk the whole simulation without falling
///     max_periodicity = 0            # largest periodicity penalty (§3.7.1) allowed [-]
///     min_amplitude_fraction = 0.25  # rhythm neuron: gait / free-run output amplitude [-]
///     min_amplitude = 0.001          # rhythm neuron: smallest gait output amplitude [-]
///     rhythm_neurons = "RGF RGE"     # optional; default: the half-centre members
///     periodic_at_switch = 1         # a SwitchController's entrained CPG must have been
///                                    # periodic when it took over (§3.7.3); default 1
///     interneurons = 1               # interneurons (TLU In-F, In-E) are checked as the
///                                    # rhythm neurons are (issue 26); default 0
///     Decoupling {                   # optional (issue 26; crate::mechanism)
///         required = 1               # 0: measured and reported, not part of the verdict
///         min_frequency_elasticity = 0.1
///         min_amplitude_elasticity = 0.1
///         frequency_tolerance = 0.05
///     }
/// }
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct ValidityRule {
    /// [m/s]
    pub min_velocity: f64,
    pub full_duration: bool,
    /// [-]
    pub max_periodicity: f64,
    /// [-]
    pub min_amplitude_fraction: f64,
    /// [-] (unit of y)
    pub min_amplitude: f64,
    /// Neuron names without side suffix; None: [`rhythm_neurons`].
    pub rhythm_neurons: Option<Vec<String>>,
    /// Whether a SwitchController's entrained CPG must have converged on its Poincaré
    /// section when it took over (§3.7.3: "once stable periodic behavior is achieved";
    /// `crate::switch::PoincareSection`). No check without a SwitchController.
    pub periodic_at_switch: bool,
    /// Whether interneurons ([`NeuronDiagnostics::interneuron`]) are checked like the
    /// rhythm neurons (issue 26).
    pub interneurons: bool,
    /// The decoupling requirement (issue 26), evaluated by
    /// [`crate::mechanism::decoupling_checks`]; None: not measured by the rule.
    pub decoupling: Option<DecouplingRule>,
}

/// The decoupling requirement of a two-layer CPG (issue 26; study §3.2.2: the RG layer
/// sets the frequency, the PF layer the amplitude), on the feedback-free network
/// ([`crate::mechanism`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DecouplingRule {
    /// Part of the verdict (else measured and reported only).
    pub required: bool,
    /// Smallest (f₊ − f₋)/(2δ·f₀) for the RG layer's tonic inputs [-].
    pub min_frequency_elasticity: f64,
    /// Smallest (A₊ − A₋)/(2δ·A₀) for the PF layer's tonic inputs [-].
    pub min_amplitude_elasticity: f64,
    /// Largest |f± − f₀|/f₀ for the PF layer's tonic inputs [-]; also the relative change
    /// of f that counts as moving it.
    pub frequency_tolerance: f64,
}

impl Default for DecouplingRule {
    fn default() -> Self {
        DecouplingRule {
            required: true,
            min_frequency_elasticity: 0.1,
            min_amplitude_elasticity: 0.1,
            frequency_tolerance: 0.05,
        }
    }
}

impl DecouplingRule {
    /// Reads a `Decoupling { … }` block (absent keys keep the defaults).
    pub fn from_node(node: &Node) -> zml::Result<Self> {
        check_keys(
            node,
            &[
                "required",
                "min_frequency_elasticity",
                "min_amplitude_elasticity",
                "frequency_tolerance",
            ],
        )?;
        let d = DecouplingRule::default();
        let num = |key: &str, default: f64, pos: bool| -> zml::Result<f64> {
            match node.opt_f64(key)? {
                None => Ok(default),
                Some(v) if v.is_finite() && (v > 0.0 || (!pos && v >= 0.0)) => Ok(v),
                Some(_) => Err(node.req(key)?.error(if pos {
                    "must be a finite number > 0"
                } else {
                    "must be a finite number ≥ 0"
                })),
            }
        };
        Ok(DecouplingRule {
            required: node.opt_bool("required")?.unwrap_or(d.required),
            min_frequency_elasticity: num(
                "min_frequency_elasticity",
                d.min_frequency_elasticity,
                false,
            )?,
            min_amplitude_elasticity: num(
                "min_amplitude_elasticity",
                d.min_amplitude_elasticity,
                false,
            )?,
            frequency_tolerance: num("frequency_tolerance", d.frequency_tolerance, true)?,
        })
    }
}

impl Default for ValidityRule {
    fn default() -> Self {
        ValidityRule {
            min_velocity: 1.0,
            full_duration: true,
            max_periodicity: 0.0,
            min_amplitude_fraction: 0.25,
            min_amplitude: 1e-3,
            rhythm_neurons: None,
            periodic_at_switch: true,
            interneurons: false,
            decoupling: None,
        }
    }
}

impl ValidityRule {
    /// Reads a `CpgValidity { … }` block (keys as in the type doc; absent keys keep the
    /// defaults). Unknown keys and out-of-range values are errors at their line.
    pub fn from_node(node: &Node) -> zml::Result<Self> {
        check_keys(
            node,
            &[
                "min_velocity",
                "full_duration",
                "max_periodicity",
                "min_amplitude_fraction",
                "min_amplitude",
                "rhythm_neurons",
                "periodic_at_switch",
                "interneurons",
                "Decoupling",
            ],
        )?;
        let d = ValidityRule::default();
        let nonneg = |key: &str, default: f64| -> zml::Result<f64> {
            match node.opt_f64(key)? {
                None => Ok(default),
                Some(v) if v.is_finite() && v >= 0.0 => Ok(v),
                Some(_) => Err(node.req(key)?.error("must be a finite number ≥ 0")),
            }
        };
        Ok(ValidityRule {
            min_velocity: nonneg("min_velocity", d.min_velocity)?,
            full_duration: node.opt_bool("full_duration")?.unwrap_or(d.full_duration),
            max_periodicity: nonneg("max_periodicity", d.max_periodicity)?,
            min_amplitude_fraction: nonneg("min_amplitude_fraction", d.min_amplitude_fraction)?,
            min_amplitude: nonneg("min_amplitude", d.min_amplitude)?,
            rhythm_neurons: node
                .opt_str("rhythm_neurons")?
                .map(|s| s.split_whitespace().map(String::from).collect()),
            periodic_at_switch: node
                .opt_bool("periodic_at_switch")?
                .unwrap_or(d.periodic_at_switch),
            interneurons: node.opt_bool("interneurons")?.unwrap_or(d.interneurons),
            decoupling: node
                .get("Decoupling")
                .map(DecouplingRule::from_node)
                .transpose()?,
        })
    }
}

/// The gait facts the rule needs (from the simulation's summary).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GaitOutcome {
    /// Simulated time [s] and the scenario's duration [s].
    pub duration: f64,
    pub max_duration: f64,
    pub fell: bool,
    /// Mean forward velocity [m/s].
    pub velocity: f64,
    /// The hand-over of a SwitchController (None without one, or when the CPG never
    /// took over).
    pub switch: Option<SwitchOutcome>,
}

/// When a SwitchController's CPG took over, and whether it was periodic then.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SwitchOutcome {
    /// Time of the first control step the CPG drove [s].
    pub time: f64,
    /// Whether the entrained CPG had converged on its Poincaré section (§3.7.3).
    pub periodic: bool,
}

/// One test of the rule (serialized as `replay --json` writes it; `report` reads it back).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Check {
    /// `full_duration`, `min_velocity`, `periodicity`, or `rhythm:<neuron>`.
    pub name: String,
    pub passed: bool,
    /// The measured value against the threshold, in words.
    pub detail: String,
}

/// The rule's verdict (serde: `replay --json`'s `cpg.valid` and `cpg.checks`).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Validity {
    pub valid: bool,
    pub checks: Vec<Check>,
}

impl Validity {
    /// The checks that failed.
    pub fn failures(&self) -> impl Iterator<Item = &Check> {
        self.checks.iter().filter(|c| !c.passed)
    }

    /// The check called `name`.
    pub fn check(&self, name: &str) -> Option<&Check> {
        self.checks.iter().find(|c| c.name == name)
    }
}

/// Applies `rule` to a solution's gait outcome and CPG diagnostics.
pub fn validity(rule: &ValidityRule, gait: &GaitOutcome, diag: &CpgDiagnostics) -> Validity {
    let mut checks = Vec::new();
    if rule.full_duration {
        let ok = !gait.fell && gait.duration >= gait.max_duration - 1e-9;
        checks.push(Check {
            name: "full_duration".into(),
            passed: ok,
            detail: format!(
                "{} {:.2} of {:.2} s",
                if gait.fell { "fell after" } else { "walked" },
                gait.duration,
                gait.max_duration
            ),
        });
    }
    checks.push(Check {
        name: "min_velocity".into(),
        passed: gait.velocity >= rule.min_velocity,
        detail: format!(
            "{:.3} m/s (minimum {:.3})",
            gait.velocity, rule.min_velocity
        ),
    });
    if rule.periodic_at_switch {
        if let Some(sw) = &gait.switch {
            checks.push(Check {
                name: "periodic_at_switch".into(),
                passed: sw.periodic,
                detail: format!(
                    "the entrained CPG was {}periodic when it took over at {:.3} s",
                    if sw.periodic { "" } else { "not " },
                    sw.time
                ),
            });
        }
    }
    let p = &diag.periodicity;
    checks.push(Check {
        name: "periodicity".into(),
        passed: p.penalty <= rule.max_periodicity,
        detail: format!(
            "penalty {:.3} (≤ {}): {} of {} neurons not periodic, {:.3} Hz",
            p.penalty,
            rule.max_periodicity,
            p.non_periodic,
            p.periodic.len(),
            p.frequency
        ),
    });
    for n in &diag.neurons {
        let listed = match &rule.rhythm_neurons {
            Some(list) => {
                let base = &n.name[..n.name.len().saturating_sub(2)];
                list.iter().any(|l| l == base)
            }
            None => n.rhythm,
        };
        let inter = rule.interneurons && n.interneuron;
        if !listed && !inter {
            continue;
        }
        let (g, f) = (amplitude_of(&n.gait_output), amplitude_of(&n.free_output));
        let need = rule.min_amplitude.max(rule.min_amplitude_fraction * f);
        checks.push(Check {
            name: format!(
                "{}:{}",
                if listed { "rhythm" } else { "interneuron" },
                n.name
            ),
            passed: g >= need && n.gait_output.oscillates(),
            detail: format!(
                "gait output amplitude {g:.4} ({}), free {f:.4}: needs ≥ {need:.4}",
                n.gait_output.verdict.as_str()
            ),
        });
    }
    Validity {
        valid: checks.iter().all(|c| c.passed),
        checks,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::Controller;
    use crate::sensors::SensorHistory;
    use crate::tests::{build_cpg, committed_cpg, h0918_info, parse, synthetic_gait};

    /// Drives `cpg` with the synthetic gait (IP feed in stance) for `duration` s and
    /// records it, as a simulation would while the CPG drives.
    fn drive(cpg: &mut CpgController, duration: f64) -> CpgRecord {
        let info = h0918_info();
        let frames = synthetic_gait(&info, duration, cpg.dt, 0.79, -0.105);
        let mut h = SensorHistory::new(&info, cpg.max_delay(), cpg.dt);
        let mut e = Excitations::new(info.muscle_names.len());
        let mut rec = CpgRecord::new(cpg, info.muscle_names.clone());
        cpg.reset();
        for f in &frames {
            h.push(f).unwrap();
            e.clear();
            cpg.update(f.t, &h, &mut e);
            rec.push(f.t, cpg, Some(&e));
        }
        rec
    }

    const WALKS: GaitOutcome = GaitOutcome {
        duration: 20.0,
        max_duration: 20.0,
        fell: false,
        velocity: 1.1,
        switch: None,
    };

    #[test]
    fn half_centres_of_ubg_and_tlu_and_their_matsuoka_condition() {
        let (ubg, _) = build_cpg("networks/ubg.zml", "");
        let h = half_centres(&ubg);
        let pairs: Vec<String> = h.iter().map(|h| h.neurons.join("-")).collect();
        assert_eq!(
            pairs,
            [
                "HF_r-HE_r",
                "HF_r-HF_l",
                "HE_r-HE_l",
                "KF_r-KE_r",
                "AF_r-AE_r"
            ],
            "three joint half-centres per leg (the left mirrored) and the two hip pairs"
        );
        // Sample means: τr 0.025/0.05, τa 0.3/0.6, a = 2, b = 2.5 → 1.083 < 2 < 3.5.
        let hf = &h[0];
        assert!(hf.exact && hf.oscillates && !hf.interlimb);
        assert!((hf.a - 2.0).abs() < 1e-12 && (hf.lower - (1.0 + 0.025 / 0.3)).abs() < 1e-12);
        assert!(h[1].interlimb && (h[1].a - 1.0).abs() < 1e-12 && !h[1].oscillates);
        assert_eq!(rhythm_neurons(&ubg).len(), 12);

        // TLU: the RG pair is mediated by the interneurons; the interlimb RG pairs direct.
        let tlu = committed_cpg("networks/tlu.zml", "tlu-two-step.par");
        let h = half_centres(&tlu);
        let pairs: Vec<String> = h.iter().map(|h| h.neurons.join("-")).collect();
        assert_eq!(pairs, ["RGF_r-RGE_r", "RGF_r-RGF_l", "RGE_r-RGE_l"]);
        assert_eq!(
            h[0].coupling,
            Coupling::Mediated {
                via: ["InF_r".into(), "InE_r".into()]
            }
        );
        // The audit: In-F fires only above y_RGF = 0.314 / 0.87 = 0.36.
        let rec = h[0].recruitment.unwrap();
        assert!((rec[0] - 0.31409771 / 0.8716692).abs() < 1e-6, "{rec:?}");
        // RG-E ↔ RG-E_o: 1 + τr/τa = 1.428 > a = 1.259: no oscillation (two-step) …
        let e = &h[2];
        assert!(e.exact && !e.oscillates);
        assert!((e.a - 1.2594368).abs() < 1e-6 && (e.lower - 1.428).abs() < 1e-3);
        // … while the mimic solution's pair (a = 1.616) meets the condition.
        let mimic = committed_cpg("networks/tlu.zml", "tlu-mimic.par");
        let e = &half_centres(&mimic)[2];
        assert!(e.oscillates && (e.a - 1.6163654).abs() < 1e-6, "{e:?}");
        let names: Vec<&str> = rhythm_neurons(&tlu)
            .iter()
            .map(|&i| tlu.network.names[i].as_str())
            .collect();
        assert_eq!(names, ["RGF_r", "RGE_r", "RGF_l", "RGE_l"]);
    }

    #[test]
    fn phase_lag_of_shifted_waves() {
        let dt = 0.005;
        let wave = |shift: f64| -> Vec<f64> {
            (0..3000)
                .map(|k| (std::f64::consts::TAU * (0.8 * k as f64 * dt - shift)).sin())
                .collect()
        };
        let a = wave(0.0);
        for shift in [0.0, 0.1, 0.5, 0.73, 0.999] {
            let l = phase_lag(&a, &wave(shift), dt, 1.25).unwrap();
            let d = (l - shift).rem_euclid(1.0);
            assert!(d.min(1.0 - d) < 2e-3, "{shift}: {l}");
        }
        assert!(phase_lag(&a, &a, dt, 0.0).is_none());
        assert!(phase_lag(&a[..10], &a[..10], dt, 1.25).is_none());
    }

    /// Issue 18's validity rule on committed solutions driven by the synthetic gait: the
    /// TLU two-step CPG fails (damped free run, RG-E flat in the gait); a flat
    /// rhythm neuron fails; the TLU mimic and UBG two-step CPGs pass the CPG checks.
    #[test]
    fn validity_rule_rejects_a_degenerate_cpg_and_a_flat_neuron() {
        let rule = ValidityRule::default();
        let s = DiagnosticsSettings::default();
        let mut two = committed_cpg("networks/tlu.zml", "tlu-two-step.par");
        let rec = drive(&mut two, 15.0);
        let d = diagnose(&two, &rec, &s);
        let v = validity(&rule, &WALKS, &d);
        for c in &v.checks {
            println!("tlu-two-step {} {}: {}", c.name, c.passed, c.detail);
        }
        assert!(!v.valid);
        assert!(!v.check("periodicity").unwrap().passed);
        // RG-E relays nothing in the gait: In-F never fires (RG-F stays below 0.36).
        assert!(!v.check("rhythm:RGE_r").unwrap().passed);
        let inf = d.neuron("InF_r").unwrap();
        assert!(amplitude_of(&inf.gait_output) < 1e-3, "{inf:?}");
        assert_eq!(d.free_frequency, 0.0);
        assert!(
            (d.entrained_frequency - 0.79).abs() < 0.02,
            "{}",
            d.entrained_frequency
        );

        for (net, par) in [
            ("networks/tlu.zml", "tlu-mimic.par"),
            ("networks/ubg.zml", "ubg-two-step.par"),
        ] {
            let mut c = committed_cpg(net, par);
            let rec = drive(&mut c, 15.0);
            let d = diagnose(&c, &rec, &s);
            let v = validity(&rule, &WALKS, &d);
            for c in &v.checks {
                println!("{par} {} {}: {}", c.name, c.passed, c.detail);
            }
            assert!(v.check("periodicity").unwrap().passed, "{par}");
            assert!(d.free_frequency > 1.0, "{par}: {}", d.free_frequency);
            // The same solution with a slow walk fails the Gait minimum only.
            let slow = GaitOutcome {
                velocity: 0.86,
                ..WALKS
            };
            let vs = validity(&rule, &slow, &d);
            assert!(!vs.valid && !vs.check("min_velocity").unwrap().passed);
            // §3.7.3: a CPG that took over before it was periodic fails, when the rule asks.
            let late = GaitOutcome {
                switch: Some(SwitchOutcome {
                    time: 10.0,
                    periodic: false,
                }),
                ..WALKS
            };
            let strict = rule.clone();
            let lax = ValidityRule {
                periodic_at_switch: false,
                ..rule.clone()
            };
            let vl = validity(&strict, &late, &d);
            let ck = vl.check("periodic_at_switch").unwrap();
            assert!(!vl.valid && !ck.passed, "{ck:?}");
            assert!(ck.detail.contains("not periodic") && ck.detail.contains("10.000 s"));
            assert!(validity(&lax, &late, &d)
                .check("periodic_at_switch")
                .is_none());
            let on_time = GaitOutcome {
                switch: Some(SwitchOutcome {
                    time: 6.1,
                    periodic: true,
                }),
                ..WALKS
            };
            let vt = validity(&strict, &on_time, &d);
            assert!(vt.check("periodic_at_switch").unwrap().passed);
            assert_eq!(vt.valid, validity(&rule, &WALKS, &d).valid);
            let fell = GaitOutcome {
                fell: true,
                duration: 7.2,
                ..WALKS
            };
            assert!(
                !validity(&rule, &fell, &d)
                    .check("full_duration")
                    .unwrap()
                    .passed
            );
            // A flat rhythm neuron (its gait record held at its mean) fails.
            let mut flat = rec.clone();
            let i = c.entrained_neurons()[0];
            let m = flat.u[i].iter().sum::<f64>() / flat.u[i].len() as f64;
            flat.u[i].iter_mut().for_each(|u| *u = m.max(0.1));
            let df = diagnose(&c, &flat, &s);
            let name = format!("rhythm:{}", c.network.names[i]);
            assert!(
                !validity(&rule, &WALKS, &df).check(&name).unwrap().passed,
                "{par}"
            );
        }
    }

    #[test]
    fn diagnostics_report_lags_frequencies_and_shares() {
        let mut c = committed_cpg("networks/ubg.zml", "ubg-two-step.par");
        let rec = drive(&mut c, 15.0);
        let d = diagnose(&c, &rec, &DiagnosticsSettings::default());
        assert!(
            (d.stride_frequency - 0.79).abs() < 0.01,
            "{}",
            d.stride_frequency
        );
        assert!(
            (d.free_frequency - 1.435).abs() < 0.01,
            "{}",
            d.free_frequency
        );
        // Legs in anti-phase in the free run.
        let lr = d
            .phase_lags
            .iter()
            .find(|l| l.kind == LagKind::LeftRight && l.a == "HF_r")
            .unwrap();
        assert!((lr.free.unwrap() - 0.5).abs() < 0.05, "{lr:?}");
        let fe: Vec<&str> = d
            .phase_lags
            .iter()
            .filter(|l| l.kind == LagKind::FlexorExtensor)
            .map(|l| l.a.as_str())
            .collect();
        assert_eq!(fe, ["HF_r", "KF_r", "AF_r", "HF_l", "KF_l", "AF_l"]);
        // Shares add up to 1 for every excited muscle.
        for sh in &d.shares {
            let sum = sh.cpg + sh.reflex + sh.vestibular;
            assert!((sum - 1.0).abs() < 1e-12, "{sh:?}");
        }
        let bifemsh = d.shares.iter().find(|s| s.muscle == "bifemsh_r").unwrap();
        assert_eq!(
            (bifemsh.cpg, bifemsh.reflex),
            (1.0, 0.0),
            "BFSH: motor only (Table I)"
        );
    }

    #[test]
    fn validity_rule_block_is_data() {
        let n = parse(
            "CpgValidity { min_velocity = 1.2 min_amplitude_fraction = 0.5 rhythm_neurons = \"RGF RGE\" }",
        );
        let r = ValidityRule::from_node(&n.children[0]).unwrap();
        assert_eq!(r.min_velocity, 1.2);
        assert_eq!(r.min_amplitude_fraction, 0.5);
        assert_eq!(r.rhythm_neurons, Some(vec!["RGF".into(), "RGE".into()]));
        assert!(r.full_duration && r.max_periodicity == 0.0);
        assert!(r.periodic_at_switch);
        let r =
            ValidityRule::from_node(&parse("CpgValidity { periodic_at_switch = 0 }").children[0]);
        assert!(!r.unwrap().periodic_at_switch);
        // The study's rule file is the default rule with issue 26's floor, interneuron
        // check and the decoupling requirement measured but not required (the study as
        // written; `--variant decoupled` requires it).
        let file =
            zml::parse_file(crate::tests::repo().join("models/study/cpg-validity.zml")).unwrap();
        let r = ValidityRule::from_node(file.req("CpgValidity").unwrap()).unwrap();
        assert_eq!(
            r,
            ValidityRule {
                min_amplitude: 0.01,
                interneurons: true,
                decoupling: Some(DecouplingRule {
                    required: false,
                    ..DecouplingRule::default()
                }),
                ..ValidityRule::default()
            }
        );
        let r = ValidityRule::from_node(
            &parse("CpgValidity { Decoupling { required = 0 frequency_tolerance = 0.1 } }")
                .children[0],
        )
        .unwrap();
        let d = r.decoupling.unwrap();
        assert!(!d.required && d.frequency_tolerance == 0.1);
        let e = ValidityRule::from_node(
            &parse("CpgValidity {\n Decoupling {\n frequency_tolerance = 0 } }").children[0],
        );
        let e = e.unwrap_err().to_string();
        assert!(e.contains("inline.scone:3") && e.contains("> 0"), "{e}");
        let e = ValidityRule::from_node(&parse("CpgValidity { min_velocit = 1 }").children[0]);
        assert!(e.unwrap_err().to_string().contains("unknown key"));
        let e = ValidityRule::from_node(&parse("CpgValidity {\n min_amplitude = -1 }").children[0]);
        let e = e.unwrap_err().to_string();
        assert!(e.contains("inline.scone:2") && e.contains("≥ 0"), "{e}");
    }
}
