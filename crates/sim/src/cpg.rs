//! Is the CPG the rhythm? (issue 18): records a simulation's CPG while it drives the
//! muscles ([`CpgObserver`]), diagnoses it against a feedback-free run and applies the
//! validity rule ([`SimulationObjective::cpg_report`], `neuro::diagnostics`), and writes
//! the result as the JSON of `replay --json` and `study.json` ([`cpg_json`]).

use crate::error::Result;
use crate::objective::{Evaluation, SimulationObjective};
use crate::observer::{Frame, Observer};
use neuro::{
    CpgDiagnostics, CpgRecord, DiagnosticsSettings, GaitOutcome, Mechanism, MechanismSettings,
    Validity, ValidityRule,
};
use serde_json::Value;

/// Was the entrained CPG periodic at the switch (§3.7.3, issue 18)? The criterion of
/// `switch = periodic` (`neuro::PoincareSection`: the state at successive right-leg stance
/// onsets within `tolerance` of each neuron's per-stride range, and the stride period within
/// `tolerance`, for `strides` strides in a row), applied to the CPG entrained before a
/// switch, whatever the switch rule. A diagnostic: the switch itself is unchanged.
/// Serialized (serde) as `replay --json`'s and `study.json`'s `cpg.switch`, field by field;
/// `report::cpg_table::SwitchRow` reads it back.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SwitchCheck {
    /// Time of the first control step the CPG drove [s].
    pub time_s: f64,
    /// Whether the last `strides` strides before the switch all converged.
    pub periodic_at_switch: bool,
    /// Consecutive converged strides required, and the relative tolerance [-]
    /// (`switch = periodic`'s settings when the scenario uses it, else its defaults).
    pub strides: usize,
    pub tolerance: f64,
    /// Strides compared before the switch (every stride after the first onset).
    pub strides_checked: usize,
    /// Converged strides in a row at the switch.
    pub converged_in_a_row: usize,
    /// Over the last `strides` strides compared before the switch: the neuron whose state
    /// changed most relative to its per-stride range, and that change [-] (None when no
    /// stride was compared).
    pub worst_neuron: Option<String>,
    pub worst_deviation: Option<f64>,
    /// The largest relative change of the stride period over those strides [-].
    pub worst_period_change: Option<f64>,
}

/// What the report keeps of the switch controller's own convergence test
/// (`neuro::SwitchController::convergence`) until the switch: its state comparisons, with
/// the strides timed by the frames. The test runs at the controller's update time k·Δt;
/// the frame after it comes at (k+1)·Δt, and the report has always timed onsets by frames:
/// a period (k_j+1)·Δt − (k_i+1)·Δt is not k_j·Δt − k_i·Δt to the bit, and the relative
/// period change of two near-equal periods magnifies that rounding (docs/ARCHITECTURE.md,
/// "The observer and the switch's test"). So the periods, their changes and the period
/// half of "converged" are the frames', the rest the controller's.
struct SwitchWatch {
    strides: usize,
    tolerance: f64,
    /// Onsets of the controller's test seen so far, the last one's frame time [s] and the
    /// last stride period by frames [s].
    onsets: usize,
    onset: Option<f64>,
    period: Option<f64>,
    /// Converged strides in a row (states by the controller's test, periods by frames).
    converged: usize,
    /// Every stride compared so far.
    compared: Vec<neuro::StrideComparison>,
}

impl SwitchWatch {
    /// After the frame at `t`: takes the stride the controller's test compared in the
    /// update before it, if one ended there.
    fn follow(&mut self, t: f64, section: &neuro::PoincareSection) {
        if section.onsets() == self.onsets {
            return;
        }
        self.onsets = section.onsets();
        if let (Some(t0), Some(c)) = (self.onset, section.last()) {
            let period = t - t0;
            let period_ok = self
                .period
                .is_some_and(|p| neuro::switch::period_within(p, period, self.tolerance));
            let converged = c.state_converged && period_ok;
            self.converged = if converged { self.converged + 1 } else { 0 };
            self.compared.push(neuro::StrideComparison {
                t,
                period,
                period_change: self.period.map(|p| neuro::switch::period_change(p, period)),
                converged,
                ..*c
            });
            self.period = Some(period);
        }
        self.onset = Some(t);
    }
}

/// Records the CPG of a simulation while it drives the muscles (from the switch on, for a
/// `SwitchController`; throughout for a `CpgController` alone), and for a
/// `SwitchController` whether the entrained CPG was periodic at the switch.
pub struct CpgObserver {
    muscle_names: Vec<String>,
    /// The record (None until the CPG first drives).
    pub record: Option<CpgRecord>,
    watch: Option<SwitchWatch>,
    /// Set at the switch (None for a CPG alone, or before the switch).
    pub switch: Option<SwitchCheck>,
}

impl CpgObserver {
    pub fn new(info: &neuro::ModelInfo) -> Self {
        CpgObserver {
            muscle_names: info.muscle_names.clone(),
            record: None,
            watch: None,
            switch: None,
        }
    }

    fn watch_switch(&mut self, f: &Frame, sw: &neuro::SwitchController) {
        if self.switch.is_some() {
            return;
        }
        let cpg = sw.cpg();
        let w = self.watch.get_or_insert_with(|| {
            let (strides, tolerance) = sw.section_settings();
            SwitchWatch {
                strides,
                tolerance,
                onsets: 0,
                onset: None,
                period: None,
                converged: 0,
                compared: Vec::new(),
            }
        });
        if !sw.cpg_active() {
            w.follow(f.t, sw.convergence());
            return;
        }
        let window = &w.compared[w.compared.len().saturating_sub(w.strides)..];
        let worst = window
            .iter()
            .max_by(|a, b| a.worst_deviation.total_cmp(&b.worst_deviation));
        self.switch = Some(SwitchCheck {
            time_s: sw.switched_at().unwrap_or(f.t),
            periodic_at_switch: w.converged >= w.strides,
            strides: w.strides,
            tolerance: w.tolerance,
            strides_checked: w.compared.len(),
            converged_in_a_row: w.converged,
            worst_neuron: worst.map(|c| cpg.network.names[c.worst_neuron].clone()),
            worst_deviation: worst.map(|c| c.worst_deviation),
            worst_period_change: window
                .iter()
                .filter_map(|c| c.period_change)
                .max_by(f64::total_cmp),
        });
    }
}

impl Observer for CpgObserver {
    fn frame(&mut self, f: &Frame) -> Result<()> {
        let Some(cpg) = neuro::cpg_of(f.controller) else {
            return Ok(());
        };
        let sw = neuro::SwitchController::of(f.controller);
        if let Some(sw) = sw {
            self.watch_switch(f, sw);
        }
        let active = sw.is_none_or(|s| s.cpg_active());
        if active {
            let names = &self.muscle_names;
            self.record
                .get_or_insert_with(|| CpgRecord::new(cpg, names.clone()))
                .push(f.t, cpg, Some(f.excitations));
        }
        Ok(())
    }
}

/// Two observers in turn.
pub struct Tee<'a>(pub &'a mut dyn Observer, pub &'a mut dyn Observer);

impl Observer for Tee<'_> {
    fn frame(&mut self, f: &Frame) -> Result<()> {
        self.0.frame(f)?;
        self.1.frame(f)
    }
    fn start(&mut self, f: &Frame) -> Result<()> {
        self.0.start(f)?;
        self.1.start(f)
    }
    fn cancel_flag(&self) -> Option<std::sync::Arc<std::sync::atomic::AtomicBool>> {
        self.0.cancel_flag().or_else(|| self.1.cancel_flag())
    }
}

/// A CPG solution's diagnostics and verdict. Serialized (serde, [`cpg_json`]) as one
/// object: `valid` and `checks` (the verdict), `cpg_drives_from_s` (the record's first
/// time [s], null for an empty record), the diagnostics' fields (`neuro::CpgDiagnostics`),
/// `switch` and `mechanism`; the record itself and the rule stay out.
#[derive(Clone, Debug, serde::Serialize)]
pub struct CpgReport {
    #[serde(rename = "cpg_drives_from_s", serialize_with = "serialize_start")]
    pub record: CpgRecord,
    #[serde(flatten)]
    pub diagnostics: CpgDiagnostics,
    #[serde(flatten)]
    pub validity: Validity,
    /// The rule applied.
    #[serde(skip)]
    pub rule: ValidityRule,
    /// Whether the entrained CPG was periodic at the switch (None without a switch).
    pub switch: Option<SwitchCheck>,
    /// The network's mechanism, feedback-free (issue 26; `neuro::mechanism`).
    pub mechanism: Mechanism,
}

/// A record as the time the CPG first drove [s] (None when empty).
fn serialize_start<S: serde::Serializer>(
    r: &CpgRecord,
    s: S,
) -> std::result::Result<S::Ok, S::Error> {
    serde::Serialize::serialize(&r.t.first(), s)
}

impl CpgReport {
    /// Diagnoses a record of the objective's CPG `cpg` (the one that ran: the diagnostics
    /// read its network and initial state, which a run does not change) and applies `rule`.
    pub fn new(
        obj: &SimulationObjective,
        cpg: &neuro::CpgController,
        record: CpgRecord,
        switch: Option<SwitchCheck>,
        ev: &Evaluation,
        rule: &ValidityRule,
    ) -> CpgReport {
        let diagnostics = neuro::diagnose(cpg, &record, &DiagnosticsSettings::default());
        let gait = GaitOutcome {
            duration: ev.summary.duration_s,
            max_duration: obj.max_duration(),
            fell: ev.summary.fell,
            velocity: ev.summary.velocity_mps,
            switch: switch.as_ref().map(|s| neuro::SwitchOutcome {
                time: s.time_s,
                periodic: s.periodic_at_switch,
            }),
        };
        let mut validity = neuro::validity(rule, &gait, &diagnostics);
        let dec = rule.decoupling.unwrap_or_default();
        let mechanism = neuro::mechanism::measure(
            cpg,
            &MechanismSettings {
                min_amplitude: rule.min_amplitude,
                ..Default::default()
            },
            dec.frequency_tolerance,
        );
        if let Some(d) = rule.decoupling.filter(|d| d.required) {
            validity
                .checks
                .extend(neuro::mechanism::decoupling_checks(&d, &mechanism));
            validity.valid = validity.checks.iter().all(|c| c.passed);
        }
        CpgReport {
            record,
            diagnostics,
            validity,
            rule: rule.clone(),
            switch,
            mechanism,
        }
    }
}

impl SimulationObjective {
    /// Simulates `values` (calling `observer` too) and, if the controller has a CPG,
    /// diagnoses it and applies `rule` (issue 18).
    pub fn cpg_report(
        &self,
        values: &[f64],
        rule: &ValidityRule,
        observer: Option<&mut dyn Observer>,
    ) -> Result<(Evaluation, Option<CpgReport>)> {
        let mut rec = CpgObserver::new(&self.info);
        let keep = |ep: crate::episode::Episode<'_>| ep.into_controller();
        let (ev, ctrl) = match observer {
            Some(o) => self.simulate_then(values, Some(&mut Tee(o, &mut rec)), keep)?,
            None => self.simulate_then(values, Some(&mut rec), keep)?,
        };
        let report = match (rec.record, neuro::cpg_of(ctrl.as_ref())) {
            (Some(r), Some(cpg)) => Some(CpgReport::new(self, cpg, r, rec.switch, &ev, rule)),
            _ => None,
        };
        Ok((ev, report))
    }
}

/// The report as the JSON of `replay --json`'s `cpg` and `study.json`: its serde form
/// ([`CpgReport`]: `valid`, `checks`, `cpg_drives_from_s`, `free_frequency_hz`,
/// `entrained_frequency_hz`, `stride_frequency_hz`, `periodicity`, per neuron its `gait` /
/// `free` analyses of u and of the output y, `phase_lags`, `half_centres`,
/// `excitation_shares`, `switch` (null without a SwitchController) and `mechanism`).
pub fn cpg_json(r: &CpgReport) -> Value {
    serde_json::to_value(r).expect("plain data")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Override, Scenario};
    use neuro::periodicity::amplitude_of;
    use serde_json::json;
    use std::path::{Path, PathBuf};

    fn study() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/study")
    }

    /// The switch check of the committed TLU two-step solution, handed over at `t` s
    /// (`min_switch_time = max_switch_time = t`, as the robustness stage forces a switch
    /// time), or where its `switch = periodic` scenario hands over (`None`).
    fn switch_at(t: Option<&str>) -> SwitchCheck {
        switch_watched(t, None)
    }

    /// [`switch_at`] with `observer` watching the replay too.
    fn switch_watched(t: Option<&str>, observer: Option<&mut dyn Observer>) -> SwitchCheck {
        let s = study();
        let key = |k: &str| format!("CmaOptimizer.SimulationObjective.SwitchController.{k}");
        let ov: Vec<Override> = t
            .map(|t| {
                vec![
                    Override::new(&key("min_switch_time"), t),
                    Override::new(&key("max_switch_time"), t),
                ]
            })
            .unwrap_or_default();
        let o =
            SimulationObjective::new(Scenario::load_with(&s.join("tlu-full.scone"), &ov).unwrap())
                .unwrap();
        let v = crate::par::read_par(&s.join("tlu-two-step.par"))
            .unwrap()
            .values_for(&o.space);
        let (_, r) = o
            .cpg_report(&v, &ValidityRule::default(), observer)
            .unwrap();
        let r = r.expect("the TLU drives from the switch on");
        assert_json_form(&r);
        let s = r.switch.as_ref().unwrap();
        assert_eq!(
            cpg_json(&r)["switch"],
            json!({
                "time_s": s.time_s,
                "periodic_at_switch": s.periodic_at_switch,
                "strides": s.strides,
                "tolerance": s.tolerance,
                "strides_checked": s.strides_checked,
                "converged_in_a_row": s.converged_in_a_row,
                "worst_neuron": s.worst_neuron,
                "worst_deviation": s.worst_deviation,
                "worst_period_change": s.worst_period_change,
            })
        );
        let c = &r.validity.checks[0];
        assert_eq!(
            cpg_json(&r)["checks"][0],
            json!({ "name": c.name, "passed": c.passed, "detail": c.detail })
        );
        let m = &r.diagnostics.shares[0];
        assert_eq!(
            cpg_json(&r)["excitation_shares"][0],
            json!({ "muscle": m.muscle, "cpg": m.cpg, "reflex": m.reflex, "vestibular": m.vestibular })
        );
        r.switch.unwrap()
    }

    /// The sorted keys of a JSON object.
    fn keys(v: &Value) -> Vec<&str> {
        let mut k: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
        k.sort_unstable();
        k
    }

    /// The serde form is the JSON that `replay --json` wrote by hand before (issue 29): the
    /// same keys, and the renamed, computed and mapped values.
    fn assert_json_form(r: &CpgReport) {
        let (j, d, m) = (cpg_json(r), &r.diagnostics, &r.mechanism);
        let mut top = vec![
            "valid",
            "checks",
            "cpg_drives_from_s",
            "free_frequency_hz",
            "entrained_frequency_hz",
            "stride_frequency_hz",
            "periodicity",
            "neurons",
            "phase_lags",
            "half_centres",
            "excitation_shares",
            "switch",
            "mechanism",
        ];
        top.sort_unstable();
        assert_eq!(keys(&j), top);
        assert_eq!(j["cpg_drives_from_s"], json!(r.record.t.first()));
        assert_eq!(j["stride_frequency_hz"], json!(d.stride_frequency));
        assert_eq!(
            j["periodicity"],
            json!({ "penalty": d.periodicity.penalty, "non_periodic": d.periodicity.non_periodic,
                    "frequency_hz": d.periodicity.frequency })
        );
        let analysis = |a: &neuro::SignalAnalysis| {
            json!({
                "verdict": a.verdict.as_str(), "amplitude": amplitude_of(a),
                "frequency_hz": a.frequency, "period_s": a.period, "cycles": a.cycles,
                "amplitude_first": a.amplitude_first, "amplitude_last": a.amplitude_last,
                "tail_range": a.tail_range, "mean": a.mean,
            })
        };
        assert_eq!(j["neurons"].as_array().unwrap().len(), d.neurons.len());
        for (n, v) in d.neurons.iter().zip(j["neurons"].as_array().unwrap()) {
            assert_eq!(
                keys(v),
                [
                    "free",
                    "free_output",
                    "gait",
                    "gait_output",
                    "name",
                    "rhythm"
                ]
            );
            assert_eq!(
                (&v["name"], &v["rhythm"]),
                (&json!(n.name), &json!(n.rhythm))
            );
            assert_eq!(v["gait"], analysis(&n.gait));
            assert_eq!(v["free_output"], analysis(&n.free_output));
        }
        for (l, v) in d.phase_lags.iter().zip(j["phase_lags"].as_array().unwrap()) {
            let kind = match l.kind {
                neuro::diagnostics::LagKind::FlexorExtensor => "flexor_extensor",
                neuro::diagnostics::LagKind::LeftRight => "left_right",
            };
            assert_eq!(
                *v,
                json!({ "kind": kind, "a": l.a, "b": l.b, "gait_cycles": l.gait, "free_cycles": l.free })
            );
        }
        let hcs = j["half_centres"].as_array().unwrap();
        assert!(
            hcs.iter().any(|h| h["via"].is_array()),
            "the TLU's mediated half-centres"
        );
        for (h, v) in d.half_centres.iter().zip(hcs) {
            let via = match &h.coupling {
                neuro::diagnostics::Coupling::Direct => Value::Null,
                neuro::diagnostics::Coupling::Mediated { via } => json!(via),
            };
            assert_eq!(
                *v,
                json!({
                    "neurons": h.neurons, "via": via, "interlimb": h.interlimb, "a": h.a,
                    "lower": h.lower, "upper": h.upper, "oscillates": h.oscillates,
                    "exact": h.exact, "estimate_hz": h.estimate_hz, "recruitment": h.recruitment,
                })
            );
        }
        let mj = &j["mechanism"];
        assert_eq!(
            keys(mj),
            [
                "decoupled",
                "frequency_tolerance",
                "intact",
                "legs",
                "legs_oscillate",
                "neurons",
                "one_layer",
                "pf",
                "rg"
            ]
        );
        assert_eq!(
            mj["legs_oscillate"],
            json!(!m.legs.is_empty() && m.legs.iter().all(|l| l.oscillates))
        );
        let rhythm = |f: &neuro::mechanism::FreeRhythm| {
            json!({ "frequency_hz": f.frequency_hz, "motor_amplitude": f.motor_amplitude,
                    "oscillating_motor": f.oscillating_motor, "motor_neurons": f.motor_neurons })
        };
        assert_eq!(mj["intact"], rhythm(&m.intact));
        let s = &m.pf;
        assert_eq!(
            mj["pf"],
            json!({
                "neurons": s.neurons, "mean_s0": s.mean_s0, "minus": rhythm(&s.minus),
                "plus": rhythm(&s.plus), "df_ds0_hz": s.df_ds0, "da_ds0": s.da_ds0,
                "f_elasticity": s.f_elasticity, "a_elasticity": s.a_elasticity,
                "f_change": s.f_change,
            })
        );
        let (l, n) = (&m.legs[0], &m.neurons[0]);
        assert_eq!(
            mj["legs"][0],
            json!({ "neurons": l.neurons, "coupling": l.coupling, "amplitudes": l.amplitudes,
                    "frequency_hz": l.frequency_hz, "oscillates": l.oscillates })
        );
        assert_eq!(
            mj["neurons"][0],
            json!({ "name": n.name, "layer": n.layer, "amplitude": n.amplitude,
                    "oscillates": n.oscillates, "oscillates_decoupled": n.oscillates_decoupled,
                    "silenced": rhythm(&n.silenced), "carries_rhythm": n.carries_rhythm })
        );
        // JSON has no ∞: a rhythm that starts from f₀ = 0 has its change written null.
        let mut inf = r.clone();
        inf.mechanism.rg.f_change = f64::INFINITY;
        assert_eq!(cpg_json(&inf)["mechanism"]["rg"]["f_change"], Value::Null);
    }

    #[test]
    fn periodic_at_switch_rejects_an_early_switch_and_the_old_5_s_switch() {
        // At 0.5 s the reflex gait has made no complete stride: nothing was compared, so
        // the CPG cannot be called periodic.
        let early = switch_at(Some("0.5"));
        assert!(!early.periodic_at_switch, "{early:?}");
        assert_eq!((early.strides_checked, early.converged_in_a_row), (0, 0));
        assert!(early.worst_deviation.is_none() && (early.time_s - 0.5).abs() < 1e-9);
        // At the old fixed 5 s: the locked reference reflex gait's start-up stride
        // (0.405 s → 1.135 s, period change 0.64) is within the last three strides.
        let at5 = switch_at(Some("5"));
        assert!(!at5.periodic_at_switch, "{at5:?}");
        assert_eq!((at5.strides, at5.tolerance), (3, 0.04));
        assert_eq!(at5.strides_checked, 5, "{at5:?}");
        assert!(at5.converged_in_a_row < 3, "{at5:?}");
        assert!(at5.worst_period_change.unwrap() > 0.5, "{at5:?}");
        // The scenario's own hand-over (`switch = periodic`): at the first stance onset
        // after three converged strides, 6.665 s for this network.
        let own = switch_at(None);
        assert!(own.periodic_at_switch, "{own:?}");
        assert!(own.time_s > 5.0 && own.time_s < 10.0, "{own:?}");
        assert!(own.converged_in_a_row >= 3, "{own:?}");
        assert!(own.worst_deviation.unwrap() < 0.04 && own.worst_period_change.unwrap() < 0.04);
    }

    /// The observer's algorithm before issue 29 (a Poincaré section of its own, fed by the
    /// frames), and the controller's own test as it ran, stride by stride, until the switch.
    #[derive(Default)]
    struct Reference {
        section: Option<neuro::PoincareSection>,
        by_frames: Vec<neuro::StrideComparison>,
        by_controller: Vec<neuro::StrideComparison>,
        done: bool,
    }

    impl Observer for Reference {
        fn frame(&mut self, f: &Frame) -> Result<()> {
            let Some(sw) = neuro::SwitchController::of(f.controller) else {
                return Ok(());
            };
            self.done |= sw.cpg_active();
            if self.done {
                return Ok(());
            }
            let cpg = sw.cpg();
            let (strides, tol) = sw.section_settings();
            let sec = self
                .section
                .get_or_insert_with(|| neuro::PoincareSection::new(cpg.network.len()));
            let before = sec.compared();
            sec.observe(f.t, &cpg.state.u, cpg.stance[0], strides, tol);
            if sec.compared() > before {
                self.by_frames.extend(sec.last().copied());
            }
            let c = sw.convergence();
            if c.compared() > self.by_controller.len() {
                self.by_controller.extend(c.last().copied());
            }
            Ok(())
        }
    }

    fn ulps(a: f64, b: f64) -> u64 {
        (a.to_bits() as i64).abs_diff(b.to_bits() as i64)
    }

    #[test]
    fn the_switch_check_is_the_controllers_test_timed_by_frames() {
        for t in [Some("5"), None, Some("0.5")] {
            let mut r = Reference::default();
            let check = switch_watched(t, Some(&mut r));
            // The old algorithm's record, bit for bit.
            let fr = &r.by_frames;
            let in_a_row = fr.iter().rev().take_while(|c| c.converged).count();
            let window = &fr[fr.len().saturating_sub(check.strides)..];
            let worst = window
                .iter()
                .max_by(|a, b| a.worst_deviation.total_cmp(&b.worst_deviation));
            let worst_change = |w: &[neuro::StrideComparison]| {
                w.iter()
                    .filter_map(|c| c.period_change)
                    .max_by(f64::total_cmp)
            };
            assert_eq!(check.strides_checked, fr.len(), "{t:?}");
            assert_eq!(check.converged_in_a_row, in_a_row, "{t:?}");
            assert_eq!(check.periodic_at_switch, in_a_row >= check.strides, "{t:?}");
            assert_eq!(
                check.worst_deviation.map(f64::to_bits),
                worst.map(|c| c.worst_deviation.to_bits()),
                "{t:?}"
            );
            assert_eq!(
                check.worst_period_change.map(f64::to_bits),
                worst_change(window).map(f64::to_bits),
                "{t:?}"
            );
            // The controller compared the same strides and states; only its times differ.
            let ct = &r.by_controller;
            assert_eq!(ct.len(), fr.len(), "{t:?}");
            for (c, f) in ct.iter().zip(fr) {
                assert_eq!(
                    (c.worst_neuron, c.worst_deviation.to_bits()),
                    (f.worst_neuron, f.worst_deviation.to_bits())
                );
                // The frame follows the update by one control step.
                assert!(f.t > c.t && f.t - c.t < 0.02, "{c:?} {f:?}");
                eprintln!(
                    "switch {t:?}: onset {:.3} s (frame {:.17}, controller {:.17}): period {:.17} vs {:.17} ({} ulp), change {:?} vs {:?} ({} ulp)",
                    f.t,
                    f.t,
                    c.t,
                    f.period,
                    c.period,
                    ulps(f.period, c.period),
                    f.period_change,
                    c.period_change,
                    match (f.period_change, c.period_change) {
                        (Some(a), Some(b)) => ulps(a, b),
                        _ => 0,
                    },
                );
            }
            let cw = &ct[ct.len().saturating_sub(check.strides)..];
            eprintln!(
                "switch {t:?}: worst_period_change by frames {:?}, by the controller's times {:?}",
                worst_change(window),
                worst_change(cw)
            );
        }
    }
}
