//! The CPG figure of a result (issue 18, [`report::cpg_figure`]): its `.par` re-simulated
//! with the CPG recorded while it drives the muscles (from the switch on), beside a
//! feedback-free run of the same network from its initial state; and its diagnostics
//! table ([`cpg_table_of`], the numbers of `replay --json`'s `cpg`).

use neuro::ValidityRule;
use report::{CpgFigure, CpgTable};
use sim::cpg::CpgReport;
use sim::results::read_par;
use sim::{Frame, Observer, Result, Scenario, SimulationObjective};
use std::path::Path;

/// Length of the feedback-free run [s]: the diagnostics' (`neuro::DiagnosticsSettings`),
/// so the figure shows the run the validity rule judged.
pub fn free_run_duration() -> f64 {
    neuro::DiagnosticsSettings::default().free_run_duration
}

/// Runs the network of the first frame's CPG alone (its initial state, no feedback).
struct FreeRun {
    duration: f64,
    /// Neuron names (both legs, right first), control step [s], u per neuron per step.
    run: Option<(Vec<String>, f64, Vec<Vec<f64>>)>,
}

impl Observer for FreeRun {
    fn frame(&mut self, f: &Frame) -> sim::Result<()> {
        if self.run.is_none() {
            if let Some(cpg) = neuro::cpg_of(f.controller) {
                self.run = Some((
                    cpg.network.names.clone(),
                    cpg.dt,
                    cpg.free_run(self.duration),
                ));
            }
        }
        Ok(())
    }
}

/// The figure's data for `par` under `scenario` (with `overrides`); None when the
/// controller has no CPG or the CPG never drove (a fall before the switch).
pub fn cpg_figure_of(
    par: &Path,
    scenario: &Path,
    overrides: &[sim::Override],
) -> Result<Option<CpgFigure>> {
    Ok(cpg_result_of(par, scenario, overrides, &ValidityRule::default())?.and_then(|r| r.figure))
}

/// A CPG result's figure and diagnostics ([`cpg_result_of`]).
pub struct CpgResult {
    /// None when the record is too short to draw.
    pub figure: Option<CpgFigure>,
    /// The diagnostics and the verdict of the rule, as `replay --json` gives them.
    pub report: CpgReport,
}

/// Re-simulates `par` under `scenario` (with `overrides`) once, recording the CPG, and
/// diagnoses it under `rule`; None when the controller has no CPG or the CPG never drove.
pub fn cpg_result_of(
    par: &Path,
    scenario: &Path,
    overrides: &[sim::Override],
    rule: &ValidityRule,
) -> Result<Option<CpgResult>> {
    let o = SimulationObjective::new(Scenario::load_with(scenario, overrides)?)?;
    let v = read_par(par)?.values_for(&o.space);
    let mut free = FreeRun {
        duration: free_run_duration(),
        run: None,
    };
    let (_, report) = o.cpg_report(&v, rule, Some(&mut free))?;
    let Some(report) = report else {
        return Ok(None);
    };
    let figure = free
        .run
        .and_then(|(names, dt, free_u)| figure_of(&report.record, names, dt, free_u));
    Ok(Some(CpgResult { figure, report }))
}

fn figure_of(
    record: &neuro::CpgRecord,
    names: Vec<String>,
    dt: f64,
    free_u: Vec<Vec<f64>>,
) -> Option<CpgFigure> {
    if record.len() < 2 {
        return None;
    }
    // The network lists the right leg's neurons, then the left leg's (neuro::cpg).
    if !names.len().is_multiple_of(2) || names.is_empty() {
        return None;
    }
    let m = names.len() / 2;
    let neurons = names[..m]
        .iter()
        .map(|n| n.strip_suffix("_r").unwrap_or(n).to_string())
        .collect();
    let split = |u: &[Vec<f64>]| -> [Vec<Vec<f64>>; 2] { [u[..m].to_vec(), u[m..2 * m].to_vec()] };
    Some(CpgFigure {
        neurons,
        gait_t: record.t.clone(),
        gait: split(&record.u),
        stance: [
            record.stance.iter().map(|s| s[0]).collect(),
            record.stance.iter().map(|s| s[1]).collect(),
        ],
        free_dt: dt,
        free: split(&free_u),
    })
}

/// The diagnostics table of a CPG result ([`report::cpg_table`]): `replay --json`'s
/// `cpg` ([`sim::cpg::cpg_json`]) read back, and the table's title.
pub fn cpg_table_of(r: &CpgReport, title: &str) -> CpgTable {
    CpgTable {
        title: title.to_string(),
        mechanism: Some(mechanism_table(&r.mechanism)),
        ..read_back(r)
    }
}

/// A record of `sim`/`neuro` as `report` reads it: through its serde form, the JSON of
/// `replay --json` (issue 29: one record per concept, no field-by-field copy). The two
/// sides are one set of field names (`tests::the_diagnostics_table_holds_the_numbers_of_
/// replay_json` compares them), so reading back cannot fail but by a programming error.
fn read_back<T: serde::de::DeserializeOwned>(record: &impl serde::Serialize) -> T {
    serde_json::to_value(record)
        .and_then(serde_json::from_value)
        .expect("report reads the record sim and neuro serialize")
}

/// The report's mechanism section of a measured mechanism (issue 26), with the tonic-input
/// step the mechanism was measured at (`neuro::MechanismSettings`, not in the record).
pub fn mechanism_table(m: &neuro::Mechanism) -> report::cpg_table::MechanismTable {
    report::cpg_table::MechanismTable {
        drive_step: neuro::MechanismSettings::default().drive_step,
        ..read_back(m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn models() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models")
    }

    #[test]
    fn a_cpg_result_has_its_figure_and_a_reflex_gait_has_none() {
        let m = models();
        // Quick mode's switch at 0.5 s: the CPG drives even if the gait falls soon after.
        let scn = m.join("study/ubg-full.scone");
        let quick = crate::spec::quick_overrides(&zml::parse_file(&scn).unwrap());
        let f = cpg_figure_of(&m.join("study/ubg-two-step.par"), &scn, &quick)
            .unwrap()
            .expect("the UBG drives from the switch on");
        assert_eq!(f.neurons, ["HF", "HE", "KF", "KE", "AF", "AE"]);
        let n = f.gait_t.len();
        assert!(n >= 2 && f.gait[1][5].len() == n && f.stance[1].len() == n);
        assert_eq!(
            f.free[0][0].len(),
            (free_run_duration() / f.free_dt).round() as usize
        );
        let d = tempfile::tempdir().unwrap();
        report::write_cpg_figure(&d.path().join("c.svg"), "UBG two-step", &f).unwrap();
        // The reflex controller has no CPG: no figure.
        let r = cpg_figure_of(
            &m.join("gh2010-h0918v3.par"),
            &m.join("gh2010-h0918v3.scone"),
            &[],
        )
        .unwrap();
        assert!(r.is_none());
    }

    #[test]
    fn the_diagnostics_table_holds_the_numbers_of_replay_json() {
        let m = models();
        let scn = m.join("study/tlu-step1.scone");
        let rule = ValidityRule::default();
        let r = cpg_result_of(&m.join("study/tlu-step1.par"), &scn, &[], &rule)
            .unwrap()
            .expect("a CPG result");
        assert!(r.figure.is_some());
        let j = sim::cpg::cpg_json(&r.report);
        let t = cpg_table_of(&r.report, "TLU step 1");
        let md = report::cpg_markdown(&t);
        let num = |v: &serde_json::Value| report::cpg_table::num(v.as_f64().unwrap());
        let yes = |v: &serde_json::Value| if v.as_bool().unwrap() { "yes" } else { "no" };
        assert!(md.contains(if j["valid"] == true {
            "**Validity rule: valid**"
        } else {
            "**Validity rule: INVALID** (failed: "
        }));
        for c in j["checks"].as_array().unwrap() {
            let row = format!(
                "| {} | {} | {} |",
                c["name"].as_str().unwrap(),
                yes(&c["passed"]),
                c["detail"].as_str().unwrap().replace('|', "\\|")
            );
            assert!(md.contains(&row), "{row} not in\n{md}");
        }
        let freq = format!(
            "| {} | {} | {} | {} |",
            num(&j["free_frequency_hz"]),
            num(&j["entrained_frequency_hz"]),
            num(&j["stride_frequency_hz"]),
            num(&j["periodicity"]["penalty"])
        );
        assert!(md.contains(&freq), "{freq}");
        let neurons = j["neurons"].as_array().unwrap();
        assert_eq!(neurons.len(), 20, "the TLU's 20 neurons");
        for n in neurons {
            let row = format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} |",
                n["name"].as_str().unwrap(),
                yes(&n["rhythm"]),
                n["gait"]["verdict"].as_str().unwrap(),
                num(&n["gait"]["amplitude"]),
                num(&n["gait"]["frequency_hz"]),
                n["free"]["verdict"].as_str().unwrap(),
                num(&n["free"]["amplitude"]),
                num(&n["free"]["frequency_hz"])
            );
            assert!(md.contains(&row), "{row} not in\n{md}");
        }
        for h in j["half_centres"].as_array().unwrap() {
            let row = format!(
                "| {} | {} | {} | {} |",
                num(&h["a"]),
                num(&h["lower"]),
                num(&h["upper"]),
                yes(&h["oscillates"])
            );
            assert!(md.contains(&row), "{row}");
        }
        for l in j["phase_lags"].as_array().unwrap() {
            let c = |v: &serde_json::Value| v.as_f64().map_or("—".into(), report::cpg_table::num);
            let row = format!(
                "| {} | {} | {} | {} | {} |",
                l["kind"].as_str().unwrap(),
                l["a"].as_str().unwrap(),
                l["b"].as_str().unwrap(),
                c(&l["gait_cycles"]),
                c(&l["free_cycles"])
            );
            assert!(md.contains(&row), "{row}");
        }
        let shares = j["excitation_shares"].as_array().unwrap();
        assert_eq!(shares.len(), 18);
        for s in shares {
            let row = format!(
                "| {} | {} | {} | {} |",
                s["muscle"].as_str().unwrap(),
                num(&s["cpg"]),
                num(&s["reflex"]),
                num(&s["vestibular"])
            );
            assert!(md.contains(&row), "{row}");
        }
        // The committed scenario switches once periodic (§3.7.3): after ≥ 3 converged strides.
        let sw = &j["switch"];
        assert_eq!(sw["periodic_at_switch"], true);
        assert!(sw["converged_in_a_row"].as_u64().unwrap() >= 3);
        let row = format!(
            "| {} | yes | {} | {} | {} | {} | {} |",
            num(&sw["time_s"]),
            sw["strides_checked"],
            sw["converged_in_a_row"],
            sw["worst_neuron"].as_str().unwrap(),
            num(&sw["worst_deviation"]),
            num(&sw["worst_period_change"])
        );
        assert!(md.contains(&row), "{row} not in\n{md}");
        // The mechanism section: both layers' sensitivities and each leg alone.
        let mech = &j["mechanism"];
        let names = |v: &serde_json::Value, sep: &str| {
            let v: Vec<&str> = v
                .as_array()
                .unwrap()
                .iter()
                .map(|n| n.as_str().unwrap())
                .collect();
            v.join(sep)
        };
        for layer in ["RG", "PF"] {
            let s = &mech[layer.to_ascii_lowercase()];
            let row = format!(
                "| {layer} | {} | {} |",
                names(&s["neurons"], " "),
                num(&s["mean_s0"])
            );
            assert!(md.contains(&row), "{row} not in\n{md}");
            let row = format!(
                "| {} | {} | {} | {} |",
                num(&s["df_ds0_hz"]),
                num(&s["da_ds0"]),
                num(&s["f_elasticity"]),
                num(&s["a_elasticity"])
            );
            assert!(md.contains(&row), "{row} not in\n{md}");
        }
        let legs = mech["legs"].as_array().unwrap();
        assert_eq!(legs.len(), 2, "the TLU's two legs");
        for l in legs {
            let row = format!(
                "| {} | {} | {} / {} | {} | {} |",
                names(&l["neurons"], " / "),
                l["coupling"].as_str().unwrap(),
                num(&l["amplitudes"][0]),
                num(&l["amplitudes"][1]),
                num(&l["frequency_hz"]),
                yes(&l["oscillates"])
            );
            assert!(md.contains(&row), "{row} not in\n{md}");
        }
    }
}
