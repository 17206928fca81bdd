//! The CPG diagnostics table of issue 18 (`cpg_<ctrl>-<stage>.md`): per neuron the
//! amplitude and dominant frequency in the gait and in a free run, the phase lags, the free
//! against the entrained frequency, Matsuoka's oscillation condition per half-centre, each
//! muscle's excitation shares, whether the entrained CPG was periodic at the switch
//! (§3.7.3), and the validity rule's verdict. Plain data read (serde) from `replay
//! --json`'s `cpg`, the serde form of `sim::cpg::CpgReport`, under its field names; this
//! module knows no physics.

use crate::error::Result;
use serde::{Deserialize, Deserializer};
use std::fmt::Write;
use std::path::Path;

/// JSON has no NaN (serde_json writes a non-finite number as null): read null back as NaN.
fn nan_if_null<'de, D: Deserializer<'de>>(d: D) -> std::result::Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// [`nan_if_null`] for a right / left pair.
fn nans_if_null<'de, D: Deserializer<'de>>(d: D) -> std::result::Result<[f64; 2], D::Error> {
    Ok(<[Option<f64>; 2]>::deserialize(d)?.map(|x| x.unwrap_or(f64::NAN)))
}

/// One signal's analysis (`neuro::SignalAnalysis` as `replay --json` writes it): its
/// verdict (`periodic`, `silent`, …), amplitude [-] and dominant frequency [Hz].
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct AnalysisCells {
    pub verdict: String,
    #[serde(deserialize_with = "nan_if_null")]
    pub amplitude: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub frequency_hz: f64,
}

/// One neuron in the gait and in the feedback-free run (membrane state u).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct NeuronRow {
    /// Expanded name, e.g. `RGE_r`.
    pub name: String,
    /// A member of a half-centre.
    pub rhythm: bool,
    pub gait: AnalysisCells,
    pub free: AnalysisCells,
}

/// Phase of `b` behind `a` [cycles], in the gait and in the free run (None unless both
/// oscillate).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct LagRow {
    /// `flexor_extensor` or `left_right`.
    pub kind: String,
    pub a: String,
    pub b: String,
    pub gait_cycles: Option<f64>,
    pub free_cycles: Option<f64>,
}

/// A half-centre and Matsuoka's condition lower < a < upper.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct HalfCentreRow {
    pub neurons: [String; 2],
    /// The interneurons mediating the inhibition (None: direct).
    pub via: Option<[String; 2]>,
    pub interlimb: bool,
    /// Effective mutual inhibition and the bounds 1 + τ_r/τ_a and 1 + b [-].
    #[serde(deserialize_with = "nan_if_null")]
    pub a: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub lower: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub upper: f64,
    pub oscillates: bool,
    /// Describing-function frequency estimate [Hz].
    pub estimate_hz: Option<f64>,
}

/// Share of each path in a muscle's excitation [-]: `neuro::diagnostics::ExcitationShare`
/// as `replay --json` writes it (serde).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct ShareRow {
    pub muscle: String,
    #[serde(deserialize_with = "nan_if_null")]
    pub cpg: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub reflex: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub vestibular: f64,
}

/// One check of the validity rule: `neuro::diagnostics::Check` as `replay --json` writes
/// it (serde).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct CheckRow {
    pub name: String,
    pub passed: bool,
    pub detail: String,
}

/// Was the entrained CPG periodic at the switch (the `switch = periodic` criterion)?
/// `sim::cpg::SwitchCheck` as `replay --json` writes it (serde).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct SwitchRow {
    /// Switch time [s].
    #[serde(deserialize_with = "nan_if_null")]
    pub time_s: f64,
    pub periodic_at_switch: bool,
    /// Converged strides required and the relative tolerance [-].
    pub strides: usize,
    #[serde(deserialize_with = "nan_if_null")]
    pub tolerance: f64,
    pub strides_checked: usize,
    pub converged_in_a_row: usize,
    /// The largest relative state change over the deciding strides, its neuron, and the
    /// largest relative period change [-].
    pub worst_neuron: Option<String>,
    pub worst_deviation: Option<f64>,
    pub worst_period_change: Option<f64>,
}

/// The periodicity measure (§3.7.1) of the free run: penalty [-], non-periodic signals.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct PeriodicityCells {
    #[serde(deserialize_with = "nan_if_null")]
    pub penalty: f64,
    pub non_periodic: usize,
}

/// Everything the table shows: `replay --json`'s `cpg` (serde) and a title.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct CpgTable {
    /// Not in the JSON: the reader names the table.
    #[serde(skip)]
    pub title: String,
    pub valid: bool,
    pub checks: Vec<CheckRow>,
    /// Free-run, entrained and stride frequency [Hz].
    #[serde(deserialize_with = "nan_if_null")]
    pub free_frequency_hz: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub entrained_frequency_hz: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub stride_frequency_hz: f64,
    pub periodicity: PeriodicityCells,
    pub neurons: Vec<NeuronRow>,
    pub phase_lags: Vec<LagRow>,
    pub half_centres: Vec<HalfCentreRow>,
    pub excitation_shares: Vec<ShareRow>,
    /// None without a reflex-to-CPG switch.
    pub switch: Option<SwitchRow>,
    /// The network's mechanism, feedback-free (issue 26); None: not measured.
    pub mechanism: Option<MechanismTable>,
}

/// The free rhythm of one network variant (`neuro::mechanism::FreeRhythm`): f [Hz], A
/// (motor neurons' mean output peak-to-trough) [-], motor neurons oscillating of all.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
pub struct RhythmCells {
    #[serde(deserialize_with = "nan_if_null")]
    pub frequency_hz: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub motor_amplitude: f64,
    pub oscillating_motor: usize,
    pub motor_neurons: usize,
}

/// One layer's tonic-input sensitivity at ±δ (`neuro::mechanism::Sensitivity`).
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct SensitivityRow {
    /// Neuron names without side.
    pub neurons: Vec<String>,
    #[serde(deserialize_with = "nan_if_null")]
    pub mean_s0: f64,
    pub minus: RhythmCells,
    pub plus: RhythmCells,
    /// ∂f/∂s0 [Hz], ∂A/∂s0 [-], and the elasticities of f and A [-].
    #[serde(deserialize_with = "nan_if_null")]
    pub df_ds0_hz: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub da_ds0: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub f_elasticity: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub a_elasticity: f64,
}

/// One leg's half-centre with the interlimb weights zeroed (`neuro::mechanism::LegRhythm`).
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct LegRow {
    pub neurons: [String; 2],
    pub coupling: String,
    /// Output peak-to-trough of each [-] and the first one's frequency [Hz].
    #[serde(deserialize_with = "nans_if_null")]
    pub amplitudes: [f64; 2],
    #[serde(deserialize_with = "nan_if_null")]
    pub frequency_hz: f64,
    pub oscillates: bool,
}

/// One neuron (both legs): does it carry the rhythm? (`neuro::mechanism::NeuronRole`)
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct RoleRow {
    pub name: String,
    pub layer: String,
    /// Output peak-to-trough, right / left [-].
    #[serde(deserialize_with = "nans_if_null")]
    pub amplitude: [f64; 2],
    pub oscillates: bool,
    pub oscillates_decoupled: bool,
    /// The rhythm with its outgoing synapses cut.
    pub silenced: RhythmCells,
    pub carries_rhythm: bool,
}

/// The mechanism section (issue 26; `neuro::Mechanism` as `replay --json` writes it).
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct MechanismTable {
    pub intact: RhythmCells,
    pub decoupled: RhythmCells,
    pub legs: Vec<LegRow>,
    /// Each leg's half-centre oscillates alone (`legs` not empty).
    pub legs_oscillate: bool,
    pub one_layer: bool,
    /// Relative tonic-input step δ [-]; not in the JSON: the reader sets it.
    #[serde(skip)]
    pub drive_step: f64,
    /// The RG and PF layers (the same neurons for a one-layer network).
    pub rg: SensitivityRow,
    pub pf: SensitivityRow,
    pub neurons: Vec<RoleRow>,
    /// Relative change of f that counts as moving it [-].
    #[serde(deserialize_with = "nan_if_null")]
    pub frequency_tolerance: f64,
}

fn rhythm_cell(r: &RhythmCells) -> String {
    format!(
        "{} Hz, A {} ({}/{})",
        num(r.frequency_hz),
        num(r.motor_amplitude),
        r.oscillating_motor,
        r.motor_neurons
    )
}

/// One seed-stage's mechanism, for the table over seeds (issue 26).
#[derive(Clone, Debug, PartialEq)]
pub struct MechanismSeedRow {
    pub controller: String,
    pub stage: String,
    pub seed: u64,
    pub mechanism: MechanismTable,
    /// The validity rule's verdict (the study's `cpg-validity.zml`) and its failed checks.
    pub valid: bool,
    pub failed: Vec<String>,
}

/// The mechanism of every CPG result over seeds as Markdown (issue 26): per result the
/// free rhythm, each leg's half-centre without the interlimb weights, the four
/// sensitivities, the neurons that carry the rhythm and the rule's verdict.
pub fn mechanism_seeds_markdown(rows: &[MechanismSeedRow]) -> String {
    let mut m = String::new();
    m.push_str("# The CPG's mechanism over seeds (issue 26)\n\n");
    m.push_str(
        "Every committed CPG result's feedback-free network (`neuro::mechanism`). f: median \
         frequency of the motor neurons whose output oscillates sustained (0: none does); A: \
         their mean output peak-to-trough. *Legs alone*: each leg's own half-centre (TLU RG-F/RG-E \
         through In-F/In-E, UBG H-F/H-E) with the interlimb weights zeroed, right / left. \
         Sensitivities: the layer's tonic inputs s0 × (1 ∓ 0.2), central differences, per unit of \
         the layer's mean s0 (RG: RG-F, RG-E; PF: the motor neurons; the UBG has one layer, so \
         its RG and PF rows are the same perturbation). *Carries the rhythm*: oscillates, and \
         cutting its outgoing synapses (both legs) stops the rhythm or moves f by more than 5 %. \
         *Rule*: the study's `cpg-validity.zml` (issue 26: amplitude floor 0.01, interneurons, \
         decoupling).\n\n",
    );
    let legs_alone = |t: &MechanismTable| {
        if t.legs.is_empty() {
            "—".to_string()
        } else {
            t.legs
                .iter()
                .map(|l| yes(l.oscillates))
                .collect::<Vec<_>>()
                .join(" / ")
        }
    };
    // One section per controller of the rows, in name order (the study's TLU, UBG).
    let mut ctrls: Vec<&str> = rows.iter().map(|r| r.controller.as_str()).collect();
    ctrls.sort_unstable();
    ctrls.dedup();
    for ctrl in ctrls {
        let v: Vec<&MechanismSeedRow> = rows.iter().filter(|r| r.controller == ctrl).collect();
        let alone = v.iter().filter(|r| r.mechanism.legs_oscillate).count();
        let silent = v
            .iter()
            .filter(|r| r.mechanism.decoupled.oscillating_motor == 0)
            .count();
        let rg_up = v
            .iter()
            .filter(|r| r.mechanism.rg.f_elasticity >= 0.1)
            .count();
        let valid = v.iter().filter(|r| r.valid).count();
        let _ = writeln!(
            m,
            "## {ctrl}\n\n{} results: each leg's half-centre oscillates alone in **{alone}**; \
             zeroing the interlimb weights silences the motor layer in **{silent}**; f rises with \
             the RG drive (elasticity ≥ 0.1) in **{rg_up}**; valid under the rule: **{valid}**.\n",
            v.len()
        );
        table(
            &mut m,
            &[
                "Stage",
                "Seed",
                "f [Hz]",
                "A",
                "Legs alone",
                "Decoupled f [Hz]",
                "RG ∂f/∂s0 [Hz]",
                "RG ∂A/∂s0",
                "PF ∂f/∂s0 [Hz]",
                "PF ∂A/∂s0",
                "Carries the rhythm",
                "Rule",
            ],
            v.iter().map(|r| {
                let t = &r.mechanism;
                let carriers: Vec<&str> = t
                    .neurons
                    .iter()
                    .filter(|n| n.carries_rhythm)
                    .map(|n| n.name.as_str())
                    .collect();
                vec![
                    cell(&r.stage),
                    r.seed.to_string(),
                    num(t.intact.frequency_hz),
                    num(t.intact.motor_amplitude),
                    legs_alone(t),
                    num(t.decoupled.frequency_hz),
                    num(t.rg.df_ds0_hz),
                    num(t.rg.da_ds0),
                    num(t.pf.df_ds0_hz),
                    num(t.pf.da_ds0),
                    if carriers.is_empty() {
                        "none".into()
                    } else {
                        carriers.join(" ")
                    },
                    if r.valid {
                        "valid".into()
                    } else {
                        cell(&format!("INVALID: {}", r.failed.join(", ")))
                    },
                ]
            }),
        );
        m.push('\n');
    }
    m
}

/// The mechanism section as Markdown.
fn mechanism_markdown(m: &mut String, t: &MechanismTable) {
    let _ = writeln!(
        m,
        "\n## Mechanism, feedback-free (issue 26)\n\nf: median frequency of the motor neurons \
         whose output oscillates sustained; A: their mean output peak-to-trough; (k/n): motor \
         neurons oscillating. Intact: {}. Interlimb weights zeroed: {}.{}\n",
        rhythm_cell(&t.intact),
        rhythm_cell(&t.decoupled),
        if t.one_layer {
            " One layer: the half-centre members are the motor neurons, so the RG and PF rows \
             are the same perturbation."
        } else {
            ""
        }
    );
    m.push_str("\n### Each leg's half-centre, interlimb weights zeroed\n\n");
    table(
        m,
        &[
            "Neurons",
            "Coupling",
            "Peak-to-trough",
            "Frequency [Hz]",
            "Oscillates",
        ],
        t.legs.iter().map(|l| {
            vec![
                cell(&l.neurons.join(" / ")),
                cell(&l.coupling),
                format!("{} / {}", num(l.amplitudes[0]), num(l.amplitudes[1])),
                num(l.frequency_hz),
                yes(l.oscillates).into(),
            ]
        }),
    );
    let _ = writeln!(
        m,
        "\n### Tonic-input sensitivities (s0 × (1 ∓ {}), central differences)\n",
        t.drive_step
    );
    table(
        m,
        &[
            "Layer",
            "Neurons",
            "mean s0",
            "at 1 − δ",
            "at 1 + δ",
            "∂f/∂s0 [Hz]",
            "∂A/∂s0",
            "f elasticity",
            "A elasticity",
        ],
        [("RG", &t.rg), ("PF", &t.pf)].map(|(layer, s)| {
            vec![
                layer.into(),
                cell(&s.neurons.join(" ")),
                num(s.mean_s0),
                rhythm_cell(&s.minus),
                rhythm_cell(&s.plus),
                num(s.df_ds0_hz),
                num(s.da_ds0),
                num(s.f_elasticity),
                num(s.a_elasticity),
            ]
        }),
    );
    let _ = writeln!(
        m,
        "\n### Which neurons carry the rhythm\n\nSilenced: the neuron's outgoing synapses cut \
         in both legs. It carries the rhythm when it oscillates and silencing it stops the \
         rhythm or moves f by more than {} %.\n",
        100.0 * t.frequency_tolerance
    );
    table(
        m,
        &[
            "Neuron",
            "Layer",
            "Peak-to-trough r / l",
            "Oscillates",
            "Without interlimb",
            "Silenced",
            "Carries the rhythm",
        ],
        t.neurons.iter().map(|n| {
            vec![
                cell(&n.name),
                cell(&n.layer),
                format!("{} / {}", num(n.amplitude[0]), num(n.amplitude[1])),
                yes(n.oscillates).into(),
                yes(n.oscillates_decoupled).into(),
                rhythm_cell(&n.silenced),
                yes(n.carries_rhythm).into(),
            ]
        }),
    );
}

/// A number as the table writes it: 4 decimals, or 3 significant digits in scientific
/// notation outside [0.01, 10⁴) (a flat neuron's 1e-6 stays visible); `0` for zero.
pub fn num(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if !x.is_finite() {
        format!("{x}")
    } else if (0.01..1e4).contains(&x.abs()) {
        format!("{x:.4}")
    } else {
        format!("{x:.3e}")
    }
}

fn opt(x: Option<f64>) -> String {
    x.map_or("—".into(), num)
}

fn yes(b: bool) -> &'static str {
    if b {
        "yes"
    } else {
        "no"
    }
}

/// Markdown cells may not hold `|` or a line break.
fn cell(s: &str) -> String {
    s.replace('|', "\\|").replace(['\n', '\r'], " ")
}

/// A Markdown table: the header, then one row per entry of `rows` (cells already escaped).
fn table(m: &mut String, header: &[&str], rows: impl IntoIterator<Item = Vec<String>>) {
    let _ = writeln!(m, "| {} |", header.join(" | "));
    let _ = writeln!(m, "|{}", "---|".repeat(header.len()));
    for r in rows {
        let _ = writeln!(m, "| {} |", r.join(" | "));
    }
}

/// The table as Markdown.
pub fn cpg_markdown(t: &CpgTable) -> String {
    let mut m = String::new();
    let _ = writeln!(m, "# {}\n", cell(&t.title));
    let failed: Vec<String> = t
        .checks
        .iter()
        .filter(|c| !c.passed)
        .map(|c| cell(&c.name))
        .collect();
    let _ = writeln!(
        m,
        "**Validity rule: {}**{}\n",
        if t.valid { "valid" } else { "INVALID" },
        if failed.is_empty() {
            String::new()
        } else {
            format!(" (failed: {})", failed.join(", "))
        }
    );
    table(
        &mut m,
        &["Check", "Passed", "Detail"],
        t.checks
            .iter()
            .map(|c| vec![cell(&c.name), yes(c.passed).into(), cell(&c.detail)]),
    );
    m.push_str("\n## Frequencies\n\n");
    table(
        &mut m,
        &[
            "Free run [Hz]",
            "Entrained [Hz]",
            "Stride [Hz]",
            "Free-run periodicity penalty",
            "Non-periodic signals",
        ],
        [vec![
            num(t.free_frequency_hz),
            num(t.entrained_frequency_hz),
            num(t.stride_frequency_hz),
            num(t.periodicity.penalty),
            t.periodicity.non_periodic.to_string(),
        ]],
    );
    m.push_str("\n## Switch (§3.7.3)\n\n");
    match &t.switch {
        None => m.push_str("No reflex-to-CPG switch: the CPG drives throughout.\n"),
        Some(s) => {
            let _ = writeln!(
                m,
                "Criterion of `switch = periodic`: the state at successive right-leg stance onsets \
                 within {} of each neuron's per-stride range and the stride period within {}, for \
                 {} strides in a row.\n",
                num(s.tolerance),
                num(s.tolerance),
                s.strides
            );
            table(
                &mut m,
                &[
                    "Switch [s]",
                    "Periodic at switch",
                    "Strides checked",
                    "Converged in a row",
                    "Worst neuron",
                    "Worst deviation",
                    "Worst period change",
                ],
                [vec![
                    num(s.time_s),
                    yes(s.periodic_at_switch).into(),
                    s.strides_checked.to_string(),
                    s.converged_in_a_row.to_string(),
                    s.worst_neuron.as_deref().map_or("—".into(), cell),
                    opt(s.worst_deviation),
                    opt(s.worst_period_change),
                ]],
            );
        }
    }
    m.push_str("\n## Neurons (membrane state u)\n\n");
    table(
        &mut m,
        &[
            "Neuron",
            "Rhythm",
            "Gait",
            "Gait amplitude",
            "Gait frequency [Hz]",
            "Free run",
            "Free amplitude",
            "Free frequency [Hz]",
        ],
        t.neurons.iter().map(|n| {
            vec![
                cell(&n.name),
                yes(n.rhythm).into(),
                cell(&n.gait.verdict),
                num(n.gait.amplitude),
                num(n.gait.frequency_hz),
                cell(&n.free.verdict),
                num(n.free.amplitude),
                num(n.free.frequency_hz),
            ]
        }),
    );
    m.push_str("\n## Phase lags (b behind a) [cycles]\n\n");
    table(
        &mut m,
        &["Kind", "a", "b", "Gait", "Free run"],
        t.phase_lags.iter().map(|l| {
            vec![
                cell(&l.kind),
                cell(&l.a),
                cell(&l.b),
                opt(l.gait_cycles),
                opt(l.free_cycles),
            ]
        }),
    );
    m.push_str("\n## Half-centres: Matsuoka's condition 1 + τr/τa < a < 1 + b\n\n");
    table(
        &mut m,
        &[
            "Neurons",
            "Via",
            "Interlimb",
            "a",
            "Lower",
            "Upper",
            "Oscillates",
            "Estimate [Hz]",
        ],
        t.half_centres.iter().map(|h| {
            vec![
                format!("{} ↔ {}", cell(&h.neurons[0]), cell(&h.neurons[1])),
                h.via
                    .as_ref()
                    .map_or("direct".into(), |v| cell(&v.join(", "))),
                yes(h.interlimb).into(),
                num(h.a),
                num(h.lower),
                num(h.upper),
                yes(h.oscillates).into(),
                opt(h.estimate_hz),
            ]
        }),
    );
    m.push_str("\n## Excitation shares\n\n");
    table(
        &mut m,
        &["Muscle", "CPG", "Reflex", "Vestibular"],
        t.excitation_shares.iter().map(|s| {
            vec![
                cell(&s.muscle),
                num(s.cpg),
                num(s.reflex),
                num(s.vestibular),
            ]
        }),
    );
    if let Some(x) = &t.mechanism {
        mechanism_markdown(&mut m, x);
    }
    m
}

/// Writes the table as Markdown, atomically.
pub fn write_cpg_table(path: &Path, t: &CpgTable) -> Result<()> {
    crate::error::write_atomic(path, cpg_markdown(t).as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mechanism_over_seeds_has_a_section_per_controller_in_name_order() {
        let cells = RhythmCells {
            frequency_hz: 0.9,
            motor_amplitude: 0.3,
            oscillating_motor: 4,
            motor_neurons: 4,
        };
        let layer = SensitivityRow {
            neurons: Vec::new(),
            mean_s0: 1.0,
            minus: cells,
            plus: cells,
            df_ds0_hz: 0.0,
            da_ds0: 0.0,
            f_elasticity: 0.0,
            a_elasticity: 0.0,
        };
        let row = |controller: &str, seed| MechanismSeedRow {
            controller: controller.into(),
            stage: "two-step".into(),
            seed,
            mechanism: MechanismTable {
                intact: cells,
                decoupled: cells,
                legs: Vec::new(),
                legs_oscillate: false,
                one_layer: true,
                drive_step: 0.2,
                rg: layer.clone(),
                pf: layer.clone(),
                neurons: Vec::new(),
                frequency_tolerance: 0.05,
            },
            valid: true,
            failed: Vec::new(),
        };
        let md = mechanism_seeds_markdown(&[row("UBG", 1), row("XYZ", 1), row("TLU", 2)]);
        let at = |h: &str| md.find(h).unwrap_or_else(|| panic!("no `{h}` in\n{md}"));
        assert!(at("## TLU\n") < at("## UBG\n") && at("## UBG\n") < at("## XYZ\n"));
    }

    fn table(periodic: bool) -> CpgTable {
        CpgTable {
            title: "CPG: TLU | two-step".into(),
            valid: false,
            checks: vec![
                CheckRow {
                    name: "full_duration".into(),
                    passed: true,
                    detail: "20 s of 20 s".into(),
                },
                CheckRow {
                    name: "rhythm:RGE_r".into(),
                    passed: false,
                    detail: "amplitude 1e-6 < 0.1 × free".into(),
                },
            ],
            free_frequency_hz: 2.3,
            entrained_frequency_hz: 0.7869,
            stride_frequency_hz: 0.7866,
            periodicity: PeriodicityCells {
                penalty: 0.0,
                non_periodic: 0,
            },
            neurons: vec![NeuronRow {
                name: "RGE_r".into(),
                rhythm: true,
                gait: AnalysisCells {
                    verdict: "flat".into(),
                    amplitude: 1.2e-6,
                    frequency_hz: 0.0,
                },
                free: AnalysisCells {
                    verdict: "damped".into(),
                    amplitude: 5.5e-3,
                    frequency_hz: 2.3,
                },
            }],
            phase_lags: vec![LagRow {
                kind: "left_right".into(),
                a: "RGF_r".into(),
                b: "RGF_l".into(),
                gait_cycles: Some(0.5),
                free_cycles: None,
            }],
            half_centres: vec![HalfCentreRow {
                neurons: ["RGE_r".into(), "RGE_l".into()],
                via: None,
                interlimb: true,
                a: 1.259,
                lower: 1.428,
                upper: 3.5,
                oscillates: false,
                estimate_hz: None,
            }],
            excitation_shares: vec![ShareRow {
                muscle: "soleus_r".into(),
                cpg: 0.25,
                reflex: 0.7,
                vestibular: 0.05,
            }],
            switch: Some(SwitchRow {
                time_s: 0.5,
                periodic_at_switch: periodic,
                strides: 3,
                tolerance: 0.04,
                strides_checked: 0,
                converged_in_a_row: 0,
                worst_neuron: None,
                worst_deviation: None,
                worst_period_change: None,
            }),
            mechanism: None,
        }
    }

    #[test]
    fn the_table_shows_the_verdict_the_failed_checks_and_the_numbers() {
        let m = cpg_markdown(&table(false));
        assert!(m.starts_with("# CPG: TLU \\| two-step\n"), "{m}");
        assert!(m.contains("**Validity rule: INVALID** (failed: rhythm:RGE_r)"));
        assert!(m.contains("| rhythm:RGE_r | no | amplitude 1e-6 < 0.1 × free |"));
        // A flat neuron's amplitude stays visible.
        assert!(
            m.contains("| RGE_r | yes | flat | 1.200e-6 | 0 | damped | 5.500e-3 | 2.3000 |"),
            "{m}"
        );
        assert!(m.contains("| left_right | RGF_r | RGF_l | 0.5000 | — |"));
        assert!(m.contains("| RGE_r ↔ RGE_l | direct | yes | 1.2590 | 1.4280 | 3.5000 | no | — |"));
        assert!(m.contains("| soleus_r | 0.2500 | 0.7000 | 0.0500 |"));
        assert!(m.contains("| 0.5000 | no | 0 | 0 | — | — | — |"), "{m}");
        assert!(cpg_markdown(&table(true)).contains("| 0.5000 | yes |"));
        let mut none = table(true);
        none.switch = None;
        assert!(cpg_markdown(&none).contains("No reflex-to-CPG switch"));
    }

    #[test]
    fn the_table_is_written_atomically_and_a_non_file_is_not_replaced() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("cpg_tlu-two-step.md");
        write_cpg_table(&p, &table(false)).unwrap();
        assert_eq!(
            std::fs::read_to_string(&p).unwrap(),
            cpg_markdown(&table(false))
        );
        // A folder in the way is an error, and stays a folder.
        let q = d.path().join("dir.md");
        std::fs::create_dir(&q).unwrap();
        assert!(write_cpg_table(&q, &table(false)).is_err());
        assert!(q.is_dir());
    }
}
