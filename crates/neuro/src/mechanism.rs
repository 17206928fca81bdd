//! The TLU's mechanism, measured (issue 26): does the network separate frequency (the
//! rhythm-generator layer) from amplitude (the pattern-formation layer), as the study's
//! Fig. 2 and §3.2.2 say (after Rybak et al. 2006)? Everything here runs the network
//! feedback-free from its `Initial` state ([`CpgController::free_run_of`]), with:
//!
//! - **the interlimb weights zeroed** (every synapse between the legs): does each leg's
//!   half-centre (TLU: RG-F/RG-E through In-F/In-E; UBG: H-F/H-E) oscillate on its own?
//! - **a layer's tonic inputs scaled** by 1 ± δ (δ = 0.2): the central differences
//!   ∂f/∂s0 = (f₊ − f₋) / (2δ·s̄0) and ∂A/∂s0 likewise, s̄0 the layer's mean tonic input,
//!   for the RG layer (half-centre members that drive no muscle: TLU RG-F, RG-E) and the
//!   PF layer (the motor neurons, those with a `Motor` term). The UBG has one layer: its
//!   half-centre members are its motor neurons, and both rows are the same perturbation.
//! - **one neuron silenced** (its outgoing synapses cut, both legs): does the rhythm
//!   survive without it?
//!
//! f is the free rhythm's frequency: the median frequency of the motor neurons whose output
//! y = max(0, u) oscillates sustained with a peak-to-trough of at least `min_amplitude`
//! (0 when none does); A is the motor neurons' mean output peak-to-trough
//! ([`amplitude_of`]). Both after the periodicity measure's transient (§3.7.1 settings).

use crate::cpg::{Basis, CpgController};
use crate::diagnostics::{half_centres, rhythm_neurons, Check, DecouplingRule};
use crate::matsuoka::{output, Network};
use crate::periodicity::{amplitude_of, analyse, PeriodicitySettings, SignalAnalysis};

/// Settings of [`measure`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MechanismSettings {
    /// Signal analysis (transient, tolerance, sustain window): the periodicity measure's.
    pub periodicity: PeriodicitySettings,
    /// Length of each feedback-free run [s]; 20.
    pub duration: f64,
    /// Relative change of a layer's tonic inputs δ [-]; 0.2 (±20 %).
    pub drive_step: f64,
    /// Smallest output peak-to-trough that counts as oscillating [-] (unit of y); the
    /// validity rule's `min_amplitude`.
    pub min_amplitude: f64,
    /// Measure each neuron silenced ([`Mechanism::neurons`]); false leaves it empty: the
    /// decoupling penalty needs only the legs and the two layers (6 free runs instead of
    /// 6 + one per neuron, inside every cost evaluation).
    pub per_neuron: bool,
}

impl Default for MechanismSettings {
    fn default() -> Self {
        MechanismSettings {
            periodicity: PeriodicitySettings::default(),
            duration: 20.0,
            drive_step: 0.2,
            min_amplitude: crate::diagnostics::ValidityRule::default().min_amplitude,
            per_neuron: true,
        }
    }
}

/// The free rhythm of one network variant.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct FreeRhythm {
    /// f: median frequency of the sustained motor neurons [Hz]; 0 when none oscillates.
    pub frequency_hz: f64,
    /// A: mean output peak-to-trough of the motor neurons [-].
    pub motor_amplitude: f64,
    /// Motor neurons whose output oscillates sustained above the floor, of `motor_neurons`.
    pub oscillating_motor: usize,
    pub motor_neurons: usize,
}

/// A layer's tonic-input sensitivity (central differences at ±δ). Serialized (serde) with
/// ∂f/∂s̄0 as `df_ds0_hz`; an infinite `f_change` is written null (JSON has no ∞).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Sensitivity {
    /// Neuron names without side (`RGF RGE`).
    pub neurons: Vec<String>,
    /// Mean tonic input s̄0 of the layer [-].
    pub mean_s0: f64,
    /// The rhythm at s0·(1 − δ) and s0·(1 + δ).
    pub minus: FreeRhythm,
    pub plus: FreeRhythm,
    /// ∂f/∂s̄0 [Hz per unit s0] and ∂A/∂s̄0 [-].
    #[serde(rename = "df_ds0_hz")]
    pub df_ds0: f64,
    pub da_ds0: f64,
    /// Elasticities: (f₊ − f₋) / (2δ·f₀) and (A₊ − A₋) / (2δ·A₀) [-] (0 when f₀ or A₀ is 0).
    pub f_elasticity: f64,
    pub a_elasticity: f64,
    /// Largest |f± − f₀| / f₀ [-] (∞ when f₀ = 0 and a perturbed f is not).
    pub f_change: f64,
}

/// One leg's own half-centre with the interlimb weights zeroed.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct LegRhythm {
    /// The half-centre's neurons (`RGF_r`, `RGE_r`), and how they are coupled
    /// (`via In-F/In-E` or `direct`).
    pub neurons: [String; 2],
    pub coupling: String,
    /// Output peak-to-trough of each [-] and the first one's frequency [Hz].
    pub amplitudes: [f64; 2],
    pub frequency_hz: f64,
    /// Both outputs oscillate sustained above the floor.
    pub oscillates: bool,
}

/// One neuron (both legs) in the free runs.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct NeuronRole {
    /// Name without side (`RGF`).
    pub name: String,
    /// `RG`, `PF` or `In` (neither: an interneuron), `RG+PF` for a one-layer network.
    pub layer: &'static str,
    /// Output peak-to-trough, right and left leg, intact network [-].
    pub amplitude: [f64; 2],
    /// Both legs' outputs oscillate sustained above the floor, intact.
    pub oscillates: bool,
    /// Both legs' outputs oscillate sustained above the floor, interlimb weights zeroed.
    pub oscillates_decoupled: bool,
    /// The rhythm with this neuron's outgoing synapses cut (both legs).
    pub silenced: FreeRhythm,
    /// It oscillates, and silencing it stops the rhythm or moves f by more than the
    /// frequency tolerance: the rhythm goes through it.
    pub carries_rhythm: bool,
}

/// Everything [`measure`] finds (serde: `replay --json`'s `cpg.mechanism`, field by field).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Mechanism {
    /// The intact network's rhythm (f₀, A₀).
    pub intact: FreeRhythm,
    /// With every interlimb synapse zeroed.
    pub decoupled: FreeRhythm,
    /// Per leg (right, left): its own half-centre, interlimb weights zeroed. Empty when the
    /// network has no intra-leg half-centre with the entrained neuron.
    pub legs: Vec<LegRhythm>,
    /// Each leg's half-centre oscillates without the interlimb weights (`legs` not empty,
    /// each `oscillates`).
    pub legs_oscillate: bool,
    /// RG and PF layers (the same neurons for a one-layer network).
    pub rg: Sensitivity,
    pub pf: Sensitivity,
    /// RG and PF are the same neurons (UBG).
    pub one_layer: bool,
    pub neurons: Vec<NeuronRole>,
    /// The frequency tolerance `carries_rhythm` uses [-] (relative).
    pub frequency_tolerance: f64,
}

/// Name without the `_r`/`_l` suffix.
fn base(name: &str) -> &str {
    name.strip_suffix("_r")
        .or_else(|| name.strip_suffix("_l"))
        .unwrap_or(name)
}

struct Runner<'a> {
    cpg: &'a CpgController,
    s: MechanismSettings,
    motor: Vec<usize>,
}

impl Runner<'_> {
    fn outputs(&self, net: &Network) -> Vec<SignalAnalysis> {
        self.cpg
            .free_run_of(net, self.s.duration)
            .iter()
            .map(|u| {
                let y: Vec<f64> = u.iter().map(|v| output(*v)).collect();
                analyse(&y, self.cpg.dt, &self.s.periodicity)
            })
            .collect()
    }

    fn oscillates(&self, a: &SignalAnalysis) -> bool {
        a.sustained() && amplitude_of(a) >= self.s.min_amplitude
    }

    fn rhythm_of(&self, a: &[SignalAnalysis]) -> FreeRhythm {
        let mut f: Vec<f64> = self
            .motor
            .iter()
            .map(|&i| &a[i])
            .filter(|x| self.oscillates(x))
            .map(|x| x.frequency)
            .collect();
        f.sort_by(f64::total_cmp);
        let median = match f.len() {
            0 => 0.0,
            n if n % 2 == 1 => f[n / 2],
            n => 0.5 * (f[n / 2 - 1] + f[n / 2]),
        };
        let amp = if self.motor.is_empty() {
            0.0
        } else {
            self.motor.iter().map(|&i| amplitude_of(&a[i])).sum::<f64>() / self.motor.len() as f64
        };
        FreeRhythm {
            frequency_hz: median,
            motor_amplitude: amp,
            oscillating_motor: f.len(),
            motor_neurons: self.motor.len(),
        }
    }

    fn sensitivity(&self, layer: &[usize], f0: &FreeRhythm) -> Sensitivity {
        let d = self.s.drive_step;
        let scaled = |k: f64| {
            let mut net = self.cpg.network.clone();
            for &i in layer {
                net.neurons[i].s0 *= k;
            }
            self.rhythm_of(&self.outputs(&net))
        };
        let (minus, plus) = (scaled(1.0 - d), scaled(1.0 + d));
        let mean_s0 = if layer.is_empty() {
            0.0
        } else {
            layer
                .iter()
                .map(|&i| self.cpg.network.neurons[i].s0)
                .sum::<f64>()
                / layer.len() as f64
        };
        let per = |x: f64| {
            if mean_s0 != 0.0 {
                x / (2.0 * d * mean_s0)
            } else {
                0.0
            }
        };
        let rel = |x: f64, x0: f64| if x0 > 0.0 { x / (2.0 * d * x0) } else { 0.0 };
        let df = plus.frequency_hz - minus.frequency_hz;
        let da = plus.motor_amplitude - minus.motor_amplitude;
        let change = |f: f64| {
            if f0.frequency_hz > 0.0 {
                (f - f0.frequency_hz).abs() / f0.frequency_hz
            } else if f > 0.0 {
                f64::INFINITY
            } else {
                0.0
            }
        };
        let mut names: Vec<String> = Vec::new();
        for &i in layer {
            let b = base(&self.cpg.network.names[i]).to_string();
            if !names.contains(&b) {
                names.push(b);
            }
        }
        Sensitivity {
            neurons: names,
            mean_s0,
            minus,
            plus,
            df_ds0: per(df),
            da_ds0: per(da),
            f_elasticity: rel(df, f0.frequency_hz),
            a_elasticity: rel(da, f0.motor_amplitude),
            f_change: change(minus.frequency_hz).max(change(plus.frequency_hz)),
        }
    }
}

/// `net` without the synapses between the legs.
fn decoupled(cpg: &CpgController) -> Network {
    let m = cpg.neurons_per_leg;
    let mut net = cpg.network.clone();
    for s in net.synapses.iter_mut() {
        if (s.source < m) != (s.target < m) {
            s.weight = 0.0;
        }
    }
    net
}

/// Measures the mechanism of `cpg`'s network (module doc); `frequency_tolerance` [-] is
/// the relative change of f that counts as moving it.
pub fn measure(cpg: &CpgController, s: &MechanismSettings, frequency_tolerance: f64) -> Mechanism {
    let n = cpg.network.len();
    let m = cpg.neurons_per_leg;
    let mut motor: Vec<usize> = cpg
        .terms
        .iter()
        .filter_map(|t| match t.basis {
            Basis::Neuron(i) => Some(i),
            _ => None,
        })
        .collect();
    motor.sort_unstable();
    motor.dedup();
    let rhythm = rhythm_neurons(cpg);
    let rg: Vec<usize> = rhythm
        .iter()
        .copied()
        .filter(|i| !motor.contains(i))
        .collect();
    let one_layer = rg.is_empty();
    let rg = if one_layer { motor.clone() } else { rg };
    let r = Runner { cpg, s: *s, motor };
    let intact_a = r.outputs(&cpg.network);
    let intact = r.rhythm_of(&intact_a);
    let dec_net = decoupled(cpg);
    let dec_a = r.outputs(&dec_net);
    let dec = r.rhythm_of(&dec_a);
    // Each leg's own half-centre with the entrained neuron (TLU RG-F/RG-E, UBG H-F/H-E).
    let entrained = cpg.entrained_neurons();
    let names = &cpg.network.names;
    let mut legs = Vec::new();
    if let Some(h) = half_centres(cpg).into_iter().find(|h| {
        !h.interlimb
            && h.neurons
                .iter()
                .any(|x| base(x) == base(&names[entrained[0]]))
    }) {
        let coupling = match &h.coupling {
            crate::diagnostics::Coupling::Direct => "direct".to_string(),
            crate::diagnostics::Coupling::Mediated { via } => {
                format!("via {}/{}", base(&via[0]), base(&via[1]))
            }
        };
        for leg in 0..2 {
            let idx = |x: &str| {
                cpg.network
                    .index(&format!("{}_{}", base(x), ["r", "l"][leg]))
            };
            let (Some(i), Some(j)) = (idx(&h.neurons[0]), idx(&h.neurons[1])) else {
                continue;
            };
            legs.push(LegRhythm {
                neurons: [names[i].clone(), names[j].clone()],
                coupling: coupling.clone(),
                amplitudes: [amplitude_of(&dec_a[i]), amplitude_of(&dec_a[j])],
                frequency_hz: if r.oscillates(&dec_a[i]) {
                    dec_a[i].frequency
                } else {
                    0.0
                },
                oscillates: r.oscillates(&dec_a[i]) && r.oscillates(&dec_a[j]),
            });
        }
    }
    let pf = r.sensitivity(&r.motor, &intact);
    let rg_s = if one_layer {
        pf.clone()
    } else {
        r.sensitivity(&rg, &intact)
    };
    // Per neuron: both legs together.
    let mut neurons = Vec::new();
    for i in 0..if s.per_neuron { m.min(n) } else { 0 } {
        let j = i + m;
        let mut net = cpg.network.clone();
        for syn in net.synapses.iter_mut() {
            if syn.source == i || syn.source == j {
                syn.weight = 0.0;
            }
        }
        let silenced = r.rhythm_of(&r.outputs(&net));
        let layer = match (r.motor.contains(&i), rg.contains(&i)) {
            (true, true) => "RG+PF",
            (true, false) => "PF",
            (false, true) => "RG",
            (false, false) => "In",
        };
        let oscillates = r.oscillates(&intact_a[i]) && j < n && r.oscillates(&intact_a[j]);
        let moved = if intact.frequency_hz > 0.0 {
            silenced.frequency_hz == 0.0
                || (silenced.frequency_hz - intact.frequency_hz).abs() / intact.frequency_hz
                    > frequency_tolerance
        } else {
            false
        };
        neurons.push(NeuronRole {
            name: base(&names[i]).to_string(),
            layer,
            amplitude: [
                amplitude_of(&intact_a[i]),
                intact_a.get(j).map_or(0.0, amplitude_of),
            ],
            oscillates,
            oscillates_decoupled: r.oscillates(&dec_a[i]) && j < n && r.oscillates(&dec_a[j]),
            silenced,
            carries_rhythm: oscillates && moved,
        });
    }
    Mechanism {
        intact,
        decoupled: dec,
        legs_oscillate: !legs.is_empty() && legs.iter().all(|l| l.oscillates),
        legs,
        rg: rg_s,
        pf,
        one_layer,
        neurons,
        frequency_tolerance,
    }
}

/// The decoupling requirement (issue 26; `CpgValidity { Decoupling { … } }`) applied to a
/// measured mechanism: each leg's half-centre oscillates without the interlimb weights; f
/// moves with the RG drive (f elasticity ≥ `min_frequency_elasticity`); A moves with the
/// PF drive (A elasticity ≥ `min_amplitude_elasticity`) while f stays within
/// `frequency_tolerance`. A one-layer network (UBG) has no layers to separate: no checks.
pub fn decoupling_checks(rule: &DecouplingRule, m: &Mechanism) -> Vec<Check> {
    if m.one_layer {
        return Vec::new();
    }
    let legs: Vec<String> = m
        .legs
        .iter()
        .map(|l| {
            format!(
                "{}/{} {} {:.4}/{:.4}",
                l.neurons[0], l.neurons[1], l.coupling, l.amplitudes[0], l.amplitudes[1]
            )
        })
        .collect();
    vec![
        Check {
            name: "decoupling:legs".into(),
            passed: m.legs_oscillate,
            detail: format!(
                "interlimb weights zeroed: {} (output peak-to-trough; each must oscillate)",
                if legs.is_empty() {
                    "no intra-leg half-centre".to_string()
                } else {
                    legs.join(", ")
                }
            ),
        },
        Check {
            name: "decoupling:rg_frequency".into(),
            passed: m.rg.f_elasticity >= rule.min_frequency_elasticity
                && m.rg.minus.frequency_hz > 0.0
                && m.rg.plus.frequency_hz > 0.0,
            detail: format!(
                "RG s0 ×(1∓δ): f {:.3} / {:.3} / {:.3} Hz, elasticity {:.3} (≥ {})",
                m.rg.minus.frequency_hz,
                m.intact.frequency_hz,
                m.rg.plus.frequency_hz,
                m.rg.f_elasticity,
                rule.min_frequency_elasticity
            ),
        },
        Check {
            name: "decoupling:pf_amplitude".into(),
            passed: m.pf.a_elasticity >= rule.min_amplitude_elasticity
                && m.pf.f_change <= rule.frequency_tolerance,
            detail: format!(
                "PF s0 ×(1∓δ): A {:.4} / {:.4} / {:.4}, elasticity {:.3} (≥ {}); f moves {:.1} % (≤ {:.1} %)",
                m.pf.minus.motor_amplitude,
                m.intact.motor_amplitude,
                m.pf.plus.motor_amplitude,
                m.pf.a_elasticity,
                rule.min_amplitude_elasticity,
                100.0 * m.pf.f_change,
                100.0 * rule.frequency_tolerance
            ),
        },
    ]
}

/// The decoupling penalty (issue 26, an option of the periodicity measure for the mimic
/// and full stages): 1 per leg whose half-centre does not oscillate without the interlimb
/// weights, plus the shortfalls max(0, e_min − e) of the RG frequency elasticity and of
/// the PF amplitude elasticity, plus max(0, Δf_PF − tolerance) / tolerance. 0 for a
/// network that meets [`decoupling_checks`] (and for a one-layer network).
pub fn decoupling_penalty(rule: &DecouplingRule, m: &Mechanism) -> f64 {
    if m.one_layer {
        return 0.0;
    }
    let legs = if m.legs.is_empty() {
        2.0
    } else {
        m.legs.iter().filter(|l| !l.oscillates).count() as f64
    };
    let short = |need: f64, have: f64| (need - have).max(0.0);
    let f_change = if m.pf.f_change.is_finite() {
        m.pf.f_change
    } else {
        1.0
    };
    legs + short(rule.min_frequency_elasticity, m.rg.f_elasticity)
        + short(rule.min_amplitude_elasticity, m.pf.a_elasticity)
        + (f_change - rule.frequency_tolerance).max(0.0) / rule.frequency_tolerance.max(1e-9)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tests::committed_cpg;

    // The pre-re-run results these cases are about (tests/data/issue26/README.md).
    const SEEDS: &str = "tests/data/issue26";

    /// The UBG is a homogeneous network (no thresholds): scaling every tonic input scales
    /// u and f and leaves the frequency (Matsuoka 1985): f elasticity 0, A elasticity 1.
    /// Seed 3's two-step UBG: each leg's hip half-centre oscillates on its own.
    #[test]
    fn a_homogeneous_network_scales_its_amplitude_and_keeps_its_frequency() {
        let cpg = committed_cpg(
            "networks/ubg.zml",
            &format!("{SEEDS}/seed-3/ubg-two-step.par"),
        );
        let m = measure(&cpg, &MechanismSettings::default(), 0.05);
        assert!(m.one_layer && m.rg == m.pf);
        assert!(m.intact.frequency_hz > 0.5, "{:?}", m.intact);
        assert!(m.pf.f_elasticity.abs() < 1e-3, "{:?}", m.pf);
        assert!((m.pf.a_elasticity - 1.0).abs() < 0.01, "{:?}", m.pf);
        assert_eq!(m.legs.len(), 2);
        assert!(m.legs_oscillate, "{:?}", m.legs);
        assert_eq!(m.legs[0].neurons, ["HF_r", "HE_r"]);
        // A one-layer network has nothing to decouple.
        assert!(decoupling_checks(&DecouplingRule::default(), &m).is_empty());
    }

    /// Seed 1's two-step TLU (issue 26): with the interlimb weights zeroed it falls silent
    /// (the rhythm is the interlimb RG-F pair's), the RG drive leaves f unchanged, and of
    /// the neurons only RG-F carries the rhythm: silencing In-F or In-E leaves it.
    #[test]
    fn seed_1_tlu_rhythm_is_interlimb_and_fails_the_decoupling_requirement() {
        let cpg = committed_cpg(
            "networks/tlu.zml",
            &format!("{SEEDS}/seed-1/tlu-two-step.par"),
        );
        let m = measure(&cpg, &MechanismSettings::default(), 0.05);
        assert!(!m.one_layer);
        assert_eq!(m.rg.neurons, ["RGF", "RGE"]);
        assert_eq!(m.pf.neurons, ["HF", "HE", "KF", "KE", "AF", "AE"]);
        assert!(
            (m.intact.frequency_hz - 0.954).abs() < 0.005,
            "{:?}",
            m.intact
        );
        assert_eq!(m.decoupled.oscillating_motor, 0, "{:?}", m.decoupled);
        assert!(!m.legs_oscillate);
        assert_eq!(m.legs[0].coupling, "via InF/InE");
        assert!(m.rg.f_elasticity.abs() < 0.02, "{:?}", m.rg);
        let carriers: Vec<&str> = m
            .neurons
            .iter()
            .filter(|n| n.carries_rhythm)
            .map(|n| n.name.as_str())
            .collect();
        assert_eq!(carriers, ["RGF"]);
        let checks = decoupling_checks(&DecouplingRule::default(), &m);
        let failed: Vec<&str> = checks
            .iter()
            .filter(|c| !c.passed)
            .map(|c| c.name.as_str())
            .collect();
        assert_eq!(failed, ["decoupling:legs", "decoupling:rg_frequency"]);
        assert!(decoupling_penalty(&DecouplingRule::default(), &m) >= 2.0);
    }

    /// Seed 3's two-step TLU: each leg's RG half-centre oscillates without the interlimb
    /// weights and the PF drive moves A but not f; the RG drive moves f the wrong way (a
    /// higher drive, a lower frequency), so only that check fails.
    #[test]
    fn seed_3_tlu_half_centres_oscillate_alone_but_f_falls_with_the_rg_drive() {
        let cpg = committed_cpg(
            "networks/tlu.zml",
            &format!("{SEEDS}/seed-3/tlu-two-step.par"),
        );
        let m = measure(&cpg, &MechanismSettings::default(), 0.05);
        assert!(m.legs_oscillate, "{:?}", m.legs);
        assert!(m.rg.f_elasticity < -0.1, "{:?}", m.rg);
        assert!(
            m.pf.f_change < 1e-3 && m.pf.a_elasticity > 0.1,
            "{:?}",
            m.pf
        );
        let checks = decoupling_checks(&DecouplingRule::default(), &m);
        let failed: Vec<&str> = checks
            .iter()
            .filter(|c| !c.passed)
            .map(|c| c.name.as_str())
            .collect();
        assert_eq!(failed, ["decoupling:rg_frequency"]);
        // A rule that asks for no frequency control passes it, and its penalty is 0.
        let lax = DecouplingRule {
            min_frequency_elasticity: -1.0,
            ..Default::default()
        };
        assert!(decoupling_checks(&lax, &m).iter().all(|c| c.passed));
        assert_eq!(decoupling_penalty(&lax, &m), 0.0);
    }
}
