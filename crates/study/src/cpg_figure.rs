//! The CPG figure of a result (issue 18, [`report::cpg_figure`]): its `.par` re-simulated
//! with the CPG recorded while it drives the muscles (from the switch on), beside a
//! feedback-free run of the same network from its initial state.

use report::CpgFigure;
use sim::cpg::{CpgObserver, Tee};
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
    let o = SimulationObjective::new(Scenario::load_with(scenario, overrides)?)?;
    let v = read_par(par)?.values_for(&o.space);
    let mut rec = CpgObserver::new(&o.info);
    let mut free = FreeRun {
        duration: free_run_duration(),
        run: None,
    };
    o.simulate(&v, Some(&mut Tee(&mut rec, &mut free)))?;
    let (Some(record), Some((names, dt, free_u))) = (rec.record, free.run) else {
        return Ok(None);
    };
    if record.len() < 2 {
        return Ok(None);
    }
    // The network lists the right leg's neurons, then the left leg's (neuro::cpg).
    if names.len() % 2 != 0 || names.is_empty() {
        return Ok(None);
    }
    let m = names.len() / 2;
    let neurons = names[..m]
        .iter()
        .map(|n| n.strip_suffix("_r").unwrap_or(n).to_string())
        .collect();
    let split = |u: &[Vec<f64>]| -> [Vec<Vec<f64>>; 2] { [u[..m].to_vec(), u[m..2 * m].to_vec()] };
    Ok(Some(CpgFigure {
        neurons,
        gait_t: record.t.clone(),
        gait: split(&record.u),
        stance: [
            record.stance.iter().map(|s| s[0]).collect(),
            record.stance.iter().map(|s| s[1]).collect(),
        ],
        free_dt: dt,
        free: split(&free_u),
    }))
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
}
