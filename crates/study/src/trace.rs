//! Gait traces: re-simulate results into plain gait traces ([`report::GaitTrace`]), the
//! input of the study's Table III and Figs. 4–5 ([`crate::report`]).
//!
//! A trace holds, at every control step of the replay (the same simulation as `cpg-walk
//! replay`, path resolution included):
//! - `dofs`: every model coordinate [rad | m], model signs (`hip_flexion_r` + flexion,
//!   `knee_angle_r` + extension, `ankle_angle_r` + dorsiflexion, `pelvis_tilt`, `pelvis_tx` …);
//! - `moments`: net joint moment per kg body mass of each leg coordinate, `hip_r`, `knee_r`,
//!   `ankle_r`, `hip_l`, … [N·m/kg] = (Σ_muscles tendon force × moment arm + joint-limit
//!   torque) / total mass, positive in the direction of the coordinate (hip + flexor, knee +
//!   extensor, ankle + dorsiflexor). The moment arm is plant's `r = −∂L/∂q`, the generalized
//!   force of unit tension, so the sign needs no further convention;
//! - `grf`: contact force on each foot in body weights, `r.grf_y` (+ up), `r.grf_x` (+ forward),
//!   `l.grf_y`, `l.grf_x`;
//! - `excitations`: per muscle the total excitation and its CPG (motor-neuron), reflex and
//!   vestibular contributions (a contribution is left empty when the controller has no such
//!   pathway, i.e. it is zero for every muscle over the whole run);
//! - `heel_strikes`, `toe_offs`: the simulation's gait events ([`sim::gait`]: load |GRF|/BW
//!   rising through 0.1 after at least 0.15 s unloaded; the first lasting unload after a heel
//!   strike), one toe-off per stride;
//! - `summary`: the objective's gait summary.

use report::{GaitEvent, GaitSummary, GaitTrace, MuscleTrace, ReportError, Series};
use serde_json::{json, Value};
use sim::{Error, Evaluation, Frame, Observer, Result, Scenario, SimulationObjective, Warning};
use std::path::{Path, PathBuf};

/// Ending of trace files.
pub const TRACE_EXT: &str = ".trace.json";

/// Label, controller and stage given on the command line (each one optional).
#[derive(Clone, Debug, Default)]
pub struct LabelOverrides {
    pub label: Option<String>,
    pub controller: Option<String>,
    pub stage: Option<String>,
}

/// Legend label, controller and stage of a trace.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Labels {
    pub label: String,
    pub controller: String,
    pub stage: String,
}

/// Controller and stage read off a name such as `ubg-two-step` (→ `UBG`, `two-step`),
/// `tlu-step1` (→ `TLU`, `step1`) or `gh2010-h0918v3` (→ `GH2010`, `reflex`): the first
/// `-`/`_`-separated word is the controller (upper case); the stage is the name of the
/// reported stage the rest names ([`crate::spec::paper`]: `two-step`, `step1`–`step3`), a
/// single-controller stage the controller word names (`gh2010`, `reflex` → `reflex`), else
/// the rest as written (`run` when there is none).
pub fn labels_from_name(name: &str) -> (String, String) {
    let paper = crate::spec::paper();
    let name = name.trim();
    let (first, rest) = match name.find(['-', '_', ' ']) {
        Some(i) => (&name[..i], &name[i + 1..]),
        None => (name, ""),
    };
    let controller = if first.is_empty() {
        "unknown".to_string()
    } else {
        first.to_ascii_uppercase()
    };
    let stage = match paper.stage(rest).or_else(|| {
        // Only the controller word may name a single-controller stage (`gh2010`, `reflex`).
        paper.stage(first).filter(|s| s.controller.is_some())
    }) {
        Some(s) => s.name.clone(),
        None if rest.is_empty() => "run".to_string(),
        None => rest.to_string(),
    };
    (controller, stage)
}

/// Labels of the trace of `par`: the overrides, else read off the file name (for a generation
/// file `NNNN_<fitness>.par` of a results folder: off the folder's name).
pub fn labels_for(par: &Path, o: &LabelOverrides) -> Labels {
    let stem = par
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default();
    let name = if sim::results::parse_generation_stem(&stem).is_some() {
        par.canonicalize()
            .ok()
            .and_then(|p| {
                p.parent()
                    .and_then(|d| d.file_name())
                    .map(|n| n.to_os_string())
            })
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or(stem)
    } else {
        stem
    };
    let (c, s) = labels_from_name(&name);
    let controller = o.controller.clone().unwrap_or(c);
    let stage = o.stage.clone().unwrap_or(s);
    let label = o
        .label
        .clone()
        .unwrap_or_else(|| format!("{controller} {stage}"));
    Labels {
        label,
        controller,
        stage,
    }
}

/// Moment series name of a leg coordinate: the joint word plus the side (`hip_flexion_r` →
/// `hip_r`, `knee_angle_l` → `knee_l`); `None` for coordinates without a side.
fn moment_name(dof: &str) -> Option<String> {
    let side = if dof.ends_with("_r") {
        "r"
    } else if dof.ends_with("_l") {
        "l"
    } else {
        return None;
    };
    let joint = dof.split('_').next().filter(|j| !j.is_empty())?;
    Some(format!("{joint}_{side}"))
}

/// Net joint moment about model coordinate `dof` [N·m]: the sum over muscles of tendon force ×
/// moment arm, plus the joint-limit torque; positive in the direction of the coordinate (the
/// generalized force of the leg's own actuators; contact forces are not included).
pub fn joint_moment(d: &plant::Data, dof: usize) -> f64 {
    let muscles: f64 = d
        .muscles
        .iter()
        .zip(&d.paths)
        .map(|(m, p)| m.tendon_force * p.moment_arm[dof])
        .sum();
    muscles + d.limit_torque[dof]
}

/// Collects a [`GaitTrace`] from the objective's frames.
pub struct TraceObserver {
    /// Model DOF indices that get a moment series, with the series name.
    moment_dofs: Vec<(usize, String)>,
    total_mass: f64,
    body_weight: f64,
    time: Vec<f64>,
    dofs: Vec<Vec<f64>>,
    moments: Vec<Vec<f64>>,
    /// r.grf_y, r.grf_x, l.grf_y, l.grf_x [BW].
    grf: [Vec<f64>; 4],
    total: Vec<Vec<f64>>,
    motor: Vec<Vec<f64>>,
    reflex: Vec<Vec<f64>>,
    vestibular: Vec<Vec<f64>>,
    heel_strikes: Vec<GaitEvent>,
    toe_offs: Vec<GaitEvent>,
    /// When a SwitchController handed over to the CPG [s].
    cpg_from_s: Option<f64>,
}

impl TraceObserver {
    /// An empty trace for `model`.
    pub fn new(model: &plant::Model) -> Self {
        let nd = model.dofs.len();
        let nm = model.num_muscles();
        let root = model.root_dofs.all();
        let moment_dofs: Vec<(usize, String)> = model
            .dof_names()
            .iter()
            .enumerate()
            .filter(|(i, _)| !root.contains(i))
            .filter_map(|(i, n)| moment_name(n).map(|m| (i, m)))
            .collect();
        TraceObserver {
            moments: vec![Vec::new(); moment_dofs.len()],
            moment_dofs,
            total_mass: model.total_mass(),
            body_weight: model.body_weight(),
            time: Vec::new(),
            dofs: vec![Vec::new(); nd],
            grf: Default::default(),
            total: vec![Vec::new(); nm],
            motor: vec![Vec::new(); nm],
            reflex: vec![Vec::new(); nm],
            vestibular: vec![Vec::new(); nm],
            heel_strikes: Vec::new(),
            toe_offs: Vec::new(),
            cpg_from_s: None,
        }
    }

    /// The trace of what was observed, named after `model`.
    pub fn finish(
        self,
        model: &plant::Model,
        labels: &Labels,
        summary: GaitSummary,
    ) -> Result<GaitTrace> {
        let any = |v: &[Vec<f64>]| v.iter().flatten().any(|x| *x != 0.0);
        let (has_motor, has_reflex, has_vest) =
            (any(&self.motor), any(&self.reflex), any(&self.vestibular));
        let keep = |v: Vec<f64>, has: bool| if has { v } else { Vec::new() };
        let excitations = model
            .muscle_names()
            .into_iter()
            .zip(self.total)
            .zip(self.motor)
            .zip(self.reflex)
            .zip(self.vestibular)
            .map(|((((name, total), m), r), v)| MuscleTrace {
                name,
                total,
                cpg: keep(m, has_motor),
                reflex: keep(r, has_reflex),
                vestibular: keep(v, has_vest),
            })
            .collect();
        let [ry, rx, ly, lx] = self.grf;
        let trace = GaitTrace {
            label: labels.label.clone(),
            controller: labels.controller.clone(),
            stage: labels.stage.clone(),
            time: self.time,
            dofs: model
                .dof_names()
                .into_iter()
                .zip(self.dofs)
                .map(|(n, v)| Series::new(n, v))
                .collect(),
            moments: self
                .moment_dofs
                .into_iter()
                .zip(self.moments)
                .map(|((_, n), v)| Series::new(n, v))
                .collect(),
            grf: vec![
                Series::new("r.grf_y", ry),
                Series::new("r.grf_x", rx),
                Series::new("l.grf_y", ly),
                Series::new("l.grf_x", lx),
            ],
            excitations,
            heel_strikes: self.heel_strikes,
            toe_offs: self.toe_offs,
            summary,
            cpg_from_s: self.cpg_from_s,
        };
        trace
            .validate()
            .map_err(|e| Error::runtime(format!("trace `{}`: {e}", labels.label)))?;
        Ok(trace)
    }
}

impl Observer for TraceObserver {
    fn frame(&mut self, f: &Frame) -> Result<()> {
        let d = f.data;
        let t = f.t;
        if self.cpg_from_s.is_none() {
            self.cpg_from_s =
                neuro::SwitchController::of(f.controller).and_then(|s| s.switched_at());
        }
        self.time.push(t);
        for (i, v) in self.dofs.iter_mut().enumerate() {
            v.push(f.state.q[i]);
        }
        for ((dof, _), v) in self.moment_dofs.iter().zip(&mut self.moments) {
            v.push(joint_moment(d, *dof) / self.total_mass);
        }
        let bw = self.body_weight;
        for leg in 0..2 {
            self.grf[2 * leg].push(d.grf[leg].y / bw);
            self.grf[2 * leg + 1].push(d.grf[leg].x / bw);
        }
        let ex = f.excitations;
        for (i, v) in self.total.iter_mut().enumerate() {
            v.push(ex.total[i]);
            self.motor[i].push(ex.motor[i]);
            self.reflex[i].push(ex.reflex[i]);
            self.vestibular[i].push(ex.vestibular[i]);
        }
        for leg in 0..2 {
            if f.events.heel_strike[leg] {
                self.heel_strikes.push(GaitEvent { side: leg, t });
            }
            if let Some(t0) = f.events.toe_off[leg] {
                self.toe_offs.push(GaitEvent { side: leg, t: t0 });
            }
        }
        Ok(())
    }
}

/// The report's summary from the objective's.
fn gait_summary(e: &Evaluation) -> GaitSummary {
    let s = &e.summary;
    GaitSummary {
        velocity_mps: s.velocity_mps,
        step_frequency_hz: s.step_frequency_hz,
        step_length_m: s.step_length_m,
        duration_s: s.duration_s,
        fell: s.fell,
    }
}

/// Re-simulates `values` of `obj` and returns the trace with its evaluation.
pub fn simulate_trace(
    obj: &SimulationObjective,
    values: &[f64],
    labels: &Labels,
) -> Result<(GaitTrace, Evaluation)> {
    let mut obs = TraceObserver::new(&obj.model);
    let ev = obj.simulate(values, Some(&mut obs))?;
    let trace = obs.finish(&obj.model, labels, gait_summary(&ev))?;
    Ok((trace, ev))
}

/// A traced result: the trace, its evaluation, and what is worth telling.
#[derive(Clone, Debug)]
pub struct Traced {
    pub trace: GaitTrace,
    pub evaluation: Evaluation,
    /// Scenario and objective warnings, unknown parameters, an unstable simulation.
    pub warnings: Vec<Warning>,
}

/// Loads `scenario` (with `max_duration` overridden if given), applies `par` and re-simulates it.
pub fn trace_par(
    par: &Path,
    scenario: &Path,
    labels: &Labels,
    max_duration: Option<f64>,
) -> Result<Traced> {
    let mut scn = Scenario::load(scenario)?;
    if let Some(d) = max_duration {
        if !(d.is_finite() && d > 0.0) {
            return Err(sim::Refusal::TraceDuration { seconds: d }.into());
        }
        scn.simulation_mut()?.max_duration = d;
    }
    let sim::ParPoint {
        objective: obj,
        values,
        warnings,
    } = SimulationObjective::with_par(scn, par)?;
    let mut warnings = warnings;
    let (trace, ev) = simulate_trace(&obj, &values, labels)?;
    if let Some(e) = &ev.error {
        warnings.push(Warning::in_file(par, format!("{e} (scored as a fall)")));
    }
    Ok(Traced {
        trace,
        evaluation: ev,
        warnings,
    })
}

/// `<par without .par>.trace.json`.
pub fn default_trace_path(par: &Path) -> PathBuf {
    let stem = par
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "trace".into());
    par.with_file_name(format!("{stem}{TRACE_EXT}"))
}

/// A report-crate error as the library's: unreadable or malformed traces are bad input,
/// failing I/O and figures are failures while running.
pub fn report_err(e: ReportError) -> Error {
    match e {
        ReportError::Io { .. } | ReportError::Plot { .. } | ReportError::TooFewStrides { .. } => {
            Error::runtime(e.to_string())
        }
        _ => Error::input(e.to_string()),
    }
}

/// Writes a trace (creating its folder).
pub fn save(trace: &GaitTrace, path: &Path) -> Result<()> {
    if let Some(d) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(d).map_err(Error::io(d))?;
    }
    trace.save_json(path).map_err(report_err)
}

/// The `trace --json` summary of a written trace.
pub fn trace_json(path: &Path, t: &GaitTrace, ev: &Evaluation) -> Value {
    json!({
        "trace": path.display().to_string(),
        "label": t.label,
        "controller": t.controller,
        "stage": t.stage,
        "samples": t.time.len(),
        "heel_strikes": t.heel_strikes.len(),
        "toe_offs": t.toe_offs.len(),
        "fitness": ev.fitness,
        "summary": ev.summary_json(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_are_read_off_file_names() {
        let l = |n: &str| labels_from_name(n);
        assert_eq!(l("ubg-two-step"), ("UBG".into(), "two-step".into()));
        assert_eq!(l("tlu-step1"), ("TLU".into(), "step1".into()));
        assert_eq!(l("tlu_step3"), ("TLU".into(), "step3".into()));
        assert_eq!(l("gh2010-h0918v3"), ("GH2010".into(), "reflex".into()));
        assert_eq!(l("ubg-mimic"), ("UBG".into(), "mimic".into()));
        assert_eq!(l("ubg"), ("UBG".into(), "run".into()));
        let o = LabelOverrides {
            stage: Some("step2".into()),
            ..Default::default()
        };
        let x = labels_for(Path::new("models/study/ubg-two-step.par"), &o);
        assert_eq!(
            x,
            Labels {
                label: "UBG step2".into(),
                controller: "UBG".into(),
                stage: "step2".into()
            }
        );
    }

    #[test]
    fn moment_names_follow_the_report() {
        assert_eq!(moment_name("hip_flexion_r").as_deref(), Some("hip_r"));
        assert_eq!(moment_name("knee_angle_l").as_deref(), Some("knee_l"));
        assert_eq!(moment_name("ankle_angle_r").as_deref(), Some("ankle_r"));
        assert_eq!(moment_name("pelvis_tilt"), None);
    }

    /// For a leg without ground contact, the applied generalized force on its coordinates is
    /// exactly muscles + limits: the moments must equal plant's `qfrc_applied` there.
    struct SwingCheck {
        dofs: Vec<(usize, usize)>,
        checked: usize,
        worst: f64,
    }
    impl Observer for SwingCheck {
        fn frame(&mut self, f: &Frame) -> Result<()> {
            for &(leg, dof) in &self.dofs {
                if f.data.grf[leg].norm() == 0.0 {
                    let m = joint_moment(f.data, dof);
                    let q = f.data.qfrc_applied[dof];
                    self.worst = self.worst.max((m - q).abs() / (1.0 + q.abs()));
                    self.checked += 1;
                }
            }
            Ok(())
        }
    }

    #[test]
    fn moments_are_the_generalized_forces_of_a_swinging_leg() {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/tiny-gh2010.scone");
        let mut scn = Scenario::load(&p).unwrap();
        scn.simulation_mut().unwrap().max_duration = 1.5;
        let obj = SimulationObjective::new(scn).unwrap();
        let names = obj.model.dof_names();
        let dofs: Vec<(usize, usize)> = names
            .iter()
            .enumerate()
            .filter_map(|(i, n)| moment_name(n).map(|m| (if m.ends_with("_l") { 1 } else { 0 }, i)))
            .collect();
        assert_eq!(dofs.len(), 6);
        let mut chk = SwingCheck {
            dofs,
            checked: 0,
            worst: 0.0,
        };
        obj.simulate(&obj.means(), Some(&mut chk)).unwrap();
        assert!(chk.checked > 50, "only {} swing samples", chk.checked);
        assert!(chk.worst < 1e-9, "moment vs qfrc_applied: {}", chk.worst);
    }

    #[test]
    fn trace_of_the_tiny_scenario_is_consistent() {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/tiny-gh2010.scone");
        let obj = SimulationObjective::load(&p, &[]).unwrap();
        let labels = labels_for(Path::new("gh2010-tiny.par"), &LabelOverrides::default());
        let (t, ev) = simulate_trace(&obj, &obj.means(), &labels).unwrap();
        assert_eq!(
            (t.controller.as_str(), t.stage.as_str()),
            ("GH2010", "reflex")
        );
        // One sample per control step, ending at the summary's duration.
        let n = (ev.summary.duration_s / obj.dt).round() as usize;
        assert_eq!(t.time.len(), n);
        assert!((t.time[0] - obj.dt).abs() < 1e-12);
        assert_eq!(t.dofs.len(), 9);
        let names: Vec<&str> = t.moments.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(
            names,
            ["hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l"]
        );
        assert_eq!(t.excitations.len(), 18);
        // GH2010 is a pure reflex controller: no CPG or vestibular pathway.
        assert!(t
            .excitations
            .iter()
            .all(|m| m.cpg.is_empty() && !m.reflex.is_empty()));
        // Body weight is carried: initial_load = 1 and a gait pose, so the summed vertical
        // GRF averages near 1 BW over 0.3 s (the COM neither falls nor flies).
        let ry = t.series("r.grf_y").unwrap();
        let ly = t.series("l.grf_y").unwrap();
        let mean: f64 = ry.iter().zip(ly).map(|(a, b)| a + b).sum::<f64>() / ry.len() as f64;
        assert!((0.6..1.4).contains(&mean), "mean vertical GRF {mean} BW");
        // Moments are finite and of human size.
        for s in &t.moments {
            assert!(
                s.values.iter().all(|v| v.is_finite() && v.abs() < 5.0),
                "{}: {:?}",
                s.name,
                s.values
            );
        }
    }
}
