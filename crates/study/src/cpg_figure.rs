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

/// The figure's data for `par` under `scenario`; None when the controller has no CPG or
/// the CPG never drove (a fall before the switch).
pub fn cpg_figure_of(par: &Path, scenario: &Path) -> Result<Option<CpgFigure>> {
    let o = SimulationObjective::new(Scenario::load(scenario)?)?;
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
