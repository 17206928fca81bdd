//! Plain gait traces: what a simulation hands to the report (serde, so it can be saved as JSON).
//!
//! Naming (the H0918 model's own names, `models/H0918v3.hfd`; side 0 = right `_r`, 1 = left `_l`):
//! - `dofs`: coordinates `pelvis_tilt`, `pelvis_tx`, `pelvis_ty`, `hip_flexion_r`, `knee_angle_r`,
//!   `ankle_angle_r`, … in rad or m, with the model's signs (knee flexion negative).
//! - `moments`: net joint moment per kg body mass of the joint's coordinate, `hip_r`, `knee_r`,
//!   `ankle_r`, … in N·m/kg (positive in the direction of the coordinate).
//! - `grf`: ground reaction force on each foot in body weights, `r.grf_y` (vertical, + up) and
//!   `r.grf_x` (anterior, + forward), `l.grf_y`, `l.grf_x`.
//! - `excitations`: H0918 muscle names, `glut_max_r`, `hamstrings_r`, `iliopsoas_r`, `rect_fem_r`,
//!   `vasti_r`, `bifemsh_r`, `gastroc_r`, `soleus_r`, `tib_ant_r`, … .
//!
//! A run folder holds one `<controller>-<stage>.trace.json` per simulation ([`GaitTrace::load_dir`]).
//! Minimal JSON (every list but `time` may be omitted):
//!
//! ```
//! let t: report::GaitTrace = serde_json::from_str(r#"{
//!   "label": "UBG two-step", "controller": "UBG", "stage": "two-step",
//!   "time": [0.0, 0.01],
//!   "dofs": [{ "name": "hip_flexion_r", "values": [0.1, 0.2] }],
//!   "heel_strikes": [{ "side": 0, "t": 0.0 }]
//! }"#).unwrap();
//! assert_eq!(t.series("hip_flexion_r"), Some(&[0.1, 0.2][..]));
//! assert!(!t.summary.fell);
//! ```

use crate::error::{io_err, ReportError, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Right leg index (`_r`), as everywhere in cpg-walk.
pub const RIGHT: usize = 0;
/// Left leg index (`_l`).
pub const LEFT: usize = 1;

/// Name suffix of a leg's series: `"r"` or `"l"`.
pub fn side_suffix(side: usize) -> &'static str {
    if side == LEFT {
        "l"
    } else {
        "r"
    }
}

/// Human name of a leg: `"right"` or `"left"`.
pub fn side_name(side: usize) -> &'static str {
    if side == LEFT {
        "left"
    } else {
        "right"
    }
}

/// One named signal sampled at the trace's `time` points.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Series {
    /// Channel name, e.g. `hip_flexion_r` (see the module doc for the naming).
    pub name: String,
    /// One value per `GaitTrace::time` sample, in the unit of the channel group (rad, m, N·m/kg or BW).
    pub values: Vec<f64>,
}

impl Series {
    /// A series from a name and values.
    pub fn new(name: impl Into<String>, values: Vec<f64>) -> Self {
        Self {
            name: name.into(),
            values,
        }
    }
}

/// One muscle's excitation and its sources (study Fig. 5), sampled at the trace's `time` points.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MuscleTrace {
    /// Muscle name, e.g. `glut_max_r`.
    pub name: String,
    /// Total (clamped) excitation sent to the muscle, dimensionless 0..1.
    pub total: Vec<f64>,
    /// Contribution of the CPG (motor-neuron) pathway, dimensionless.
    #[serde(default)]
    pub cpg: Vec<f64>,
    /// Contribution of the muscle reflexes, dimensionless.
    #[serde(default)]
    pub reflex: Vec<f64>,
    /// Contribution of the vestibular feedback, dimensionless.
    #[serde(default)]
    pub vestibular: Vec<f64>,
}

/// A gait event (heel strike or toe-off) of one leg.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GaitEvent {
    /// Leg: 0 = right, 1 = left.
    pub side: usize,
    /// Event time, s.
    pub t: f64,
}

/// Whole-simulation summary values as measured by the simulator.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct GaitSummary {
    /// Mean forward velocity over the simulation, m/s.
    pub velocity_mps: f64,
    /// Steps (heel strikes of either leg) per second, Hz.
    pub step_frequency_hz: f64,
    /// Mean step length, m.
    pub step_length_m: f64,
    /// Simulated duration, s.
    pub duration_s: f64,
    /// Whether the model fell before the end of the simulation.
    pub fell: bool,
}

/// A simulated gait of one controller at one stage of the study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GaitTrace {
    /// Legend label, e.g. `"UBG two-step"`.
    pub label: String,
    /// Controller name, `"UBG"` or `"TLU"` for the study's rows (any other string is reported too).
    pub controller: String,
    /// Stage, one of `two-step`, `step1`, `step2`, `step3` for the study's rows (the stage names of the
    /// caller's [`crate::Paper`]; `study` hands over `models/study/paper.json`).
    pub stage: String,
    /// Sample times, s, strictly increasing.
    pub time: Vec<f64>,
    /// Generalized coordinates, rad or m (model signs).
    #[serde(default)]
    pub dofs: Vec<Series>,
    /// Joint moments per kg body mass, N·m/kg.
    #[serde(default)]
    pub moments: Vec<Series>,
    /// Ground reaction forces per leg, in body weights.
    #[serde(default)]
    pub grf: Vec<Series>,
    /// Muscle excitations with their CPG / reflex / vestibular contributions.
    #[serde(default)]
    pub excitations: Vec<MuscleTrace>,
    /// Heel strikes (initial contacts) of both legs, any order.
    #[serde(default)]
    pub heel_strikes: Vec<GaitEvent>,
    /// Toe-offs of both legs, any order.
    #[serde(default)]
    pub toe_offs: Vec<GaitEvent>,
    /// The simulator's own summary of the whole run.
    #[serde(default)]
    pub summary: GaitSummary,
    /// When a SwitchController handed the muscles to the CPG [s] (issue 26: Table III's
    /// CPG window starts [`crate::StrideOptions::after_switch_s`] later); None without one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cpg_from_s: Option<f64>,
}

impl GaitTrace {
    /// Reads a trace saved with [`GaitTrace::save_json`].
    pub fn load_json(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(io_err(path))?;
        serde_json::from_str(&text).map_err(|e| ReportError::Json {
            path: path.to_path_buf(),
            msg: e.to_string(),
        })
    }

    /// Writes the trace as JSON (pretty-printed).
    pub fn save_json(&self, path: &Path) -> Result<()> {
        let text = serde_json::to_string_pretty(self).map_err(|e| ReportError::Json {
            path: path.to_path_buf(),
            msg: e.to_string(),
        })?;
        crate::error::write_atomic(path, text.as_bytes())
    }

    /// Reads every `*.trace.json` file in `dir`, sorted by file name (the convention for a run
    /// folder, e.g. `ubg-two-step.trace.json`).
    pub fn load_dir(dir: &Path) -> Result<Vec<Self>> {
        let mut paths: Vec<std::path::PathBuf> = std::fs::read_dir(dir)
            .map_err(io_err(dir))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.to_string_lossy().ends_with(".trace.json"))
            .collect();
        paths.sort();
        paths.iter().map(|p| Self::load_json(p)).collect()
    }

    /// The dof, moment or GRF series called `name`, if any (searched in that order).
    pub fn series(&self, name: &str) -> Option<&[f64]> {
        self.dofs
            .iter()
            .chain(&self.moments)
            .chain(&self.grf)
            .find(|s| s.name == name)
            .map(|s| s.values.as_slice())
    }

    /// Like [`GaitTrace::series`] but a missing series is an error naming what exists.
    pub fn require(&self, name: &str) -> Result<&[f64]> {
        self.series(name).ok_or_else(|| ReportError::MissingSeries {
            label: self.label.clone(),
            name: name.to_string(),
            have: self
                .dofs
                .iter()
                .chain(&self.moments)
                .chain(&self.grf)
                .map(|s| s.name.as_str())
                .collect::<Vec<_>>()
                .join(", "),
        })
    }

    /// Sorted heel-strike times of one leg, s.
    pub fn heel_strike_times(&self, side: usize) -> Vec<f64> {
        event_times(&self.heel_strikes, side)
    }

    /// Sorted toe-off times of one leg, s.
    pub fn toe_off_times(&self, side: usize) -> Vec<f64> {
        event_times(&self.toe_offs, side)
    }

    /// Checks that time is finite and strictly increasing and every series has one value per sample.
    pub fn validate(&self) -> Result<()> {
        let bad = |msg: String| ReportError::BadTrace {
            label: self.label.clone(),
            msg,
        };
        if self.time.len() < 2 {
            return Err(bad(format!(
                "{} time sample(s), at least 2 needed",
                self.time.len()
            )));
        }
        if let Some(i) = self
            .time
            .windows(2)
            .position(|w| !(w[0].is_finite() && w[1].is_finite() && w[1] > w[0]))
        {
            return Err(bad(format!(
                "time is not finite and strictly increasing at sample {} ({} then {})",
                i,
                self.time[i],
                self.time[i + 1]
            )));
        }
        let n = self.time.len();
        for s in self.dofs.iter().chain(&self.moments).chain(&self.grf) {
            if s.values.len() != n {
                return Err(bad(format!(
                    "series `{}` has {} values for {} time samples",
                    s.name,
                    s.values.len(),
                    n
                )));
            }
        }
        for m in &self.excitations {
            for (part, v) in [
                ("total", &m.total),
                ("cpg", &m.cpg),
                ("reflex", &m.reflex),
                ("vestibular", &m.vestibular),
            ] {
                // Contributions may be left empty when a controller has no such pathway.
                if !(v.len() == n || (part != "total" && v.is_empty())) {
                    return Err(bad(format!(
                        "muscle `{}` {part} has {} values for {} time samples",
                        m.name,
                        v.len(),
                        n
                    )));
                }
            }
        }
        for e in self.heel_strikes.iter().chain(&self.toe_offs) {
            if e.side > LEFT || !e.t.is_finite() {
                return Err(bad(format!(
                    "gait event with side {} at t = {} (side must be 0 or 1, t finite)",
                    e.side, e.t
                )));
            }
        }
        Ok(())
    }
}

fn event_times(events: &[GaitEvent], side: usize) -> Vec<f64> {
    let mut t: Vec<f64> = events
        .iter()
        .filter(|e| e.side == side)
        .map(|e| e.t)
        .collect();
    t.sort_by(f64::total_cmp);
    t
}
