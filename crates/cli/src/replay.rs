//! `cpg-walk replay`: re-simulate a `.par` (or a results folder's best) and write a
//! full-state MCAP log plus a summary.
//!
//! Channels (all JSON with JSON schemas; `timestamp` = log time = simulated time):
//! - `/dofs/position`, `/dofs/velocity`: one field per DOF [rad | m, rad/s | m/s];
//! - `/tf` (`foxglove.FrameTransforms`), `/scene` (`foxglove.SceneUpdate`): body frames,
//!   segments and contact spheres for the 3-D panel (sagittal plane mapped to x–z);
//! - `/muscles/{excitation,activation,force,fiber_length_norm}` and
//!   `/muscles/{cpg,reflex,vestibular}` (the contribution of each source);
//! - `/grf`: GRF [N] and centre of pressure [m] per foot;
//! - `/controller`: the controller's own channels (gait phase per leg, neuron u, f, y, …);
//! - `/gait/phase`: stance per leg (vertical GRF > 20 % body weight, study §3.5) and leg
//!   load |GRF|/BW (SCONE's leg load);
//! - `/gait/heel_strike`: one message per heel strike;
//! - `/measures`: every measure term's value so far.

use crate::error::CliError;
use crate::log::{self, FieldsChannel, McapLog};
use crate::objective::{Evaluation, Frame, Objective, Observer};
use crate::optimize;
use crate::scenario::Scenario;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

/// Options of `replay` (the CLI flags).
#[derive(Clone, Debug, Default)]
pub struct Options {
    pub par_or_dir: PathBuf,
    pub scenario: Option<PathBuf>,
    pub out: Option<PathBuf>,
    pub json: bool,
}

/// Scene and transform messages at most at this rate [Hz].
const SCENE_HZ: f64 = 100.0;

/// Stance threshold on the vertical GRF [BW] (study §3.5).
const STANCE_LOAD: f64 = 0.2;

struct McapObserver<'a> {
    log: McapLog,
    model: &'a plant::Model,
    dof_pos: FieldsChannel,
    dof_vel: FieldsChannel,
    mus: [FieldsChannel; 7],
    grf: FieldsChannel,
    phase: FieldsChannel,
    ctrl: Option<FieldsChannel>,
    measures: Option<FieldsChannel>,
    tf: log::Channel,
    scene: log::Channel,
    strike: log::Channel,
    body_names: Vec<String>,
    ctrl_buf: Vec<f64>,
    next_scene: f64,
    frames: u64,
}

impl<'a> McapObserver<'a> {
    fn new(path: &Path, obj: &'a Objective) -> Result<Self, CliError> {
        let mut log = McapLog::create(path)?;
        let m = &obj.model;
        let dofs = m.dof_names();
        let muscles = m.muscle_names();
        let dof_pos = FieldsChannel::new(
            &mut log,
            "/dofs/position",
            "cpg_walk.DofPositions",
            dofs.clone(),
            "rad (rotational) or m",
        )?;
        let dof_vel = FieldsChannel::new(
            &mut log,
            "/dofs/velocity",
            "cpg_walk.DofVelocities",
            dofs,
            "rad/s (rotational) or m/s",
        )?;
        let mk = |log: &mut McapLog, t: &str, s: &str, u: &str| {
            FieldsChannel::new(log, t, s, muscles.clone(), u)
        };
        let mus = [
            mk(
                &mut log,
                "/muscles/excitation",
                "cpg_walk.MuscleExcitation",
                "excitation [-]",
            )?,
            mk(
                &mut log,
                "/muscles/activation",
                "cpg_walk.MuscleActivation",
                "activation [-]",
            )?,
            mk(
                &mut log,
                "/muscles/force",
                "cpg_walk.MuscleForce",
                "tendon force [N]",
            )?,
            mk(
                &mut log,
                "/muscles/fiber_length_norm",
                "cpg_walk.MuscleFiberLength",
                "fiber length / optimal [-]",
            )?,
            mk(
                &mut log,
                "/muscles/cpg",
                "cpg_walk.MuscleCpg",
                "CPG motor-neuron contribution [-]",
            )?,
            mk(
                &mut log,
                "/muscles/reflex",
                "cpg_walk.MuscleReflex",
                "reflex contribution [-]",
            )?,
            mk(
                &mut log,
                "/muscles/vestibular",
                "cpg_walk.MuscleVestibular",
                "vestibular contribution [-]",
            )?,
        ];
        let grf_fields: Vec<String> = [
            "grf_x_r", "grf_y_r", "cop_x_r", "cop_y_r", "grf_x_l", "grf_y_l", "cop_x_l", "cop_y_l",
        ]
        .map(String::from)
        .to_vec();
        let grf = FieldsChannel::new(
            &mut log,
            "/grf",
            "cpg_walk.Grf",
            grf_fields,
            "force [N], centre of pressure [m]",
        )?;
        let phase = FieldsChannel::new(
            &mut log,
            "/gait/phase",
            "cpg_walk.GaitPhase",
            ["stance_r", "stance_l", "load_r", "load_l"]
                .map(String::from)
                .to_vec(),
            "stance (1) or swing (0) by vertical GRF > 0.2 BW; leg load |GRF|/BW [-]",
        )?;
        let tf = log.channel(
            "/tf",
            "foxglove.FrameTransforms",
            log::FRAME_TRANSFORMS_SCHEMA,
        )?;
        let scene = log.channel("/scene", "foxglove.SceneUpdate", log::SCENE_UPDATE_SCHEMA)?;
        let strike_schema = json!({
            "title": "cpg_walk.HeelStrike", "type": "object",
            "properties": {
                "timestamp": { "type": "object", "properties": { "sec": { "type": "integer" }, "nsec": { "type": "integer" } } },
                "leg": { "type": "string", "description": "r or l" },
                "foot_x": { "type": "number", "description": "foot COM x [m]" }
            }
        })
        .to_string();
        let strike = log.channel("/gait/heel_strike", "cpg_walk.HeelStrike", &strike_schema)?;
        Ok(McapObserver {
            log,
            model: m,
            dof_pos,
            dof_vel,
            mus,
            grf,
            phase,
            ctrl: None,
            measures: None,
            tf,
            scene,
            strike,
            body_names: m.body_names(),
            ctrl_buf: Vec::new(),
            next_scene: 0.0,
            frames: 0,
        })
    }

    fn scene(&mut self, t_ns: u64, d: &plant::Data) -> Result<(), CliError> {
        let m = self.model;
        let mut transforms = vec![json!({
            "timestamp": log::stamp(t_ns),
            "parent_frame_id": "world",
            "child_frame_id": "sagittal",
            "translation": { "x": 0.0, "y": 0.0, "z": 0.0 },
            // +90° about x: the model's y (up) becomes Foxglove's z (up).
            "rotation": { "x": std::f64::consts::FRAC_1_SQRT_2, "y": 0.0, "z": 0.0, "w": std::f64::consts::FRAC_1_SQRT_2 },
        })];
        for (name, p) in self.body_names.iter().zip(&d.body_poses) {
            transforms.push(log::frame_transform(
                t_ns, "sagittal", name, p.x, p.y, p.angle,
            ));
        }
        self.log
            .write(&self.tf, t_ns, &json!({ "transforms": transforms }))?;
        // Segments: each link from its joint to its COM and on to its children's joints.
        let mut lines = Vec::new();
        for (l, link) in m.links.iter().enumerate() {
            let own = d.kin.point(l, link.joint_in_child);
            let com = d.kin.point(l, link.com);
            let mut pts = vec![[own.x, own.y], [com.x, com.y]];
            for (c, child) in m.links.iter().enumerate() {
                if child.parent == Some(l) && c != l {
                    let j = d.kin.point(l, child.joint_in_parent);
                    pts.push([com.x, com.y]);
                    pts.push([j.x, j.y]);
                }
            }
            let col = match link.side {
                Some(0) => log::color(0.9, 0.3, 0.2, 1.0),
                Some(_) => log::color(0.2, 0.4, 0.9, 1.0),
                None => log::color(0.8, 0.8, 0.8, 1.0),
            };
            let mut ls = log::line_strip(&pts, 0.03, col);
            ls["type"] = json!(2); // LINE_LIST: pairs of points
            lines.push(ls);
        }
        let mut spheres = Vec::new();
        for c in &m.contacts {
            let p = d.kin.point(c.link, c.center);
            spheres.push(log::sphere(
                [p.x, p.y],
                c.radius,
                log::color(0.2, 0.8, 0.3, 0.8),
            ));
        }
        spheres.push(log::sphere(
            [d.com_pos.x, d.com_pos.y],
            0.04,
            log::color(1.0, 0.9, 0.1, 1.0),
        ));
        let ground = log::line_strip(
            &[[d.com_pos.x - 3.0, 0.0], [d.com_pos.x + 3.0, 0.0]],
            0.01,
            log::color(0.5, 0.5, 0.5, 1.0),
        );
        lines.push(ground);
        let entity = log::scene_entity(t_ns, "sagittal", "walker", lines, spheres);
        self.log.write(
            &self.scene,
            t_ns,
            &json!({ "deletions": [], "entities": [entity] }),
        )?;
        Ok(())
    }
}

impl Observer for McapObserver<'_> {
    fn frame(&mut self, f: &Frame) -> Result<(), CliError> {
        let t_ns = log::secs_to_ns(f.t);
        let d = f.data;
        if self.frames == 0 {
            // The controller and measure channels are known once the simulation has started.
            let names = f.controller.channel_names();
            self.ctrl_buf = vec![0.0; names.len()];
            self.ctrl = Some(FieldsChannel::new(
                &mut self.log,
                "/controller",
                "cpg_walk.Controller",
                names,
                "controller values (gait state, neuron u, f, y, …)",
            )?);
            let terms: Vec<String> = f
                .measure
                .terms(&crate::measures::EndInfo {
                    t_end: f.t,
                    fell: false,
                })
                .into_iter()
                .map(|t| t.name)
                .collect();
            self.measures = Some(FieldsChannel::new(
                &mut self.log,
                "/measures",
                "cpg_walk.Measures",
                terms,
                "measure term values so far",
            )?);
        }
        self.frames += 1;
        self.dof_pos
            .write(&mut self.log, t_ns, f.state.q.as_slice())?;
        self.dof_vel
            .write(&mut self.log, t_ns, f.state.qd.as_slice())?;
        let ex = f.excitations;
        let act: Vec<f64> = d.muscles.iter().map(|m| m.activation).collect();
        let force: Vec<f64> = d.muscles.iter().map(|m| m.tendon_force).collect();
        let fl: Vec<f64> = d.muscles.iter().map(|m| m.fiber_length_norm).collect();
        let vals: [&[f64]; 7] = [
            &ex.total,
            &act,
            &force,
            &fl,
            &ex.motor,
            &ex.reflex,
            &ex.vestibular,
        ];
        for (ch, v) in self.mus.iter().zip(vals) {
            ch.write(&mut self.log, t_ns, v)?;
        }
        let g = [
            d.grf[0].x, d.grf[0].y, d.cop[0].x, d.cop[0].y, d.grf[1].x, d.grf[1].y, d.cop[1].x,
            d.cop[1].y,
        ];
        self.grf.write(&mut self.log, t_ns, &g)?;
        let bw = self.model.body_weight();
        let stance =
            |leg: usize| f64::from(u8::from(d.grf_normal(self.model, leg) > STANCE_LOAD * bw));
        let p = [
            stance(0),
            stance(1),
            d.grf[0].norm() / bw,
            d.grf[1].norm() / bw,
        ];
        self.phase.write(&mut self.log, t_ns, &p)?;
        if let Some(ch) = &self.ctrl {
            f.controller.channel_values(&mut self.ctrl_buf);
            ch.write(&mut self.log, t_ns, &self.ctrl_buf)?;
        }
        for (leg, &hs) in f.heel_strike.iter().enumerate() {
            if hs {
                let msg = json!({ "timestamp": log::stamp(t_ns), "leg": if leg == 0 { "r" } else { "l" }, "foot_x": d.foot_pos[leg].x });
                self.log.write(&self.strike, t_ns, &msg)?;
            }
        }
        if f.t + 1e-12 >= self.next_scene {
            self.next_scene = f.t + 1.0 / SCENE_HZ;
            self.scene(t_ns, d)?;
            if let Some(ch) = &self.measures {
                let terms = f.measure.terms(&crate::measures::EndInfo {
                    t_end: f.t,
                    fell: false,
                });
                let v: Vec<f64> = terms.iter().map(|t| t.value).collect();
                if v.len() == ch.fields.len() {
                    ch.write(&mut self.log, t_ns, &v)?;
                }
            }
        }
        Ok(())
    }
}

/// Resolves `PAR_OR_DIR` and the scenario (the `.par`, the scenario file).
pub fn locate(o: &Options) -> Result<(PathBuf, PathBuf), CliError> {
    let p = &o.par_or_dir;
    if !p.exists() {
        return Err(CliError::bad_input(format!(
            "{}: no such file or folder",
            p.display()
        )));
    }
    let par = if p.is_dir() {
        optimize::best_par(p)?
    } else {
        p.clone()
    };
    let scn = match &o.scenario {
        Some(s) => s.clone(),
        None => {
            let dir = par.parent().map(Path::to_path_buf).unwrap_or_default();
            let c = dir.join(optimize::CONFIG);
            if !c.exists() {
                return Err(CliError::bad_input(format!(
                    "{}: no {} beside the .par; give --scenario FILE",
                    par.display(),
                    optimize::CONFIG
                )));
            }
            c
        }
    };
    Ok((par, scn))
}

/// The values of `obj`'s space with a `.par`'s value column applied (unknown names are
/// reported and skipped, missing ones keep the scenario mean, as in SCONE §5.2).
pub fn point_from_par(obj: &Objective, par: &Path) -> Result<(Vec<f64>, Vec<String>), CliError> {
    let par = optimize::read_par(par)?;
    let unknown = par
        .entries
        .iter()
        .filter(|e| !obj.space.iter().any(|p| p.name == e.name))
        .map(|e| e.name.clone())
        .collect();
    Ok((par.values_for(&obj.space), unknown))
}

/// The replay result as the JSON object scripts read.
pub fn summary_json(e: &Evaluation) -> Value {
    let mut measures = serde_json::Map::new();
    for t in &e.terms {
        measures.insert(
            t.name.clone(),
            json!({ "value": t.value, "weight": t.weight, "weighted": t.weighted }),
        );
    }
    let s = &e.summary;
    json!({
        "fitness": e.fitness,
        "measures": measures,
        "duration_s": s.duration_s,
        "fell": s.fell,
        "velocity_mps": s.velocity_mps,
        "step_frequency_hz": s.step_frequency_hz,
        "step_length_m": s.step_length_m,
        "cost_of_transport": s.cost_of_transport,
    })
}

pub fn run(o: &Options) -> Result<(), CliError> {
    let (par, scn_path) = locate(o)?;
    let scn = Scenario::load(&scn_path)?;
    for w in &scn.warnings {
        eprintln!("warning: {w}");
    }
    let obj = Objective::new(scn)?;
    let (values, unknown) = point_from_par(&obj, &par)?;
    for u in &unknown {
        eprintln!(
            "warning: {}: parameter `{u}` is not in the scenario; skipped",
            par.display()
        );
    }
    let out = o
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("{}.mcap", par.display())));
    let mut obs = McapObserver::new(&out, &obj)?;
    obs.log.metadata(
        "replay",
        [
            ("scenario".to_string(), scn_path.display().to_string()),
            ("parameters".to_string(), par.display().to_string()),
            (
                "model".to_string(),
                obj.scenario.model_path().display().to_string(),
            ),
            (
                "time".to_string(),
                "log time = simulated time [ns] from 0".to_string(),
            ),
            ("control_step_s".to_string(), obj.dt.to_string()),
        ]
        .into_iter()
        .collect(),
    )?;
    obs.log.attach(
        "scenario.scone",
        "text/plain",
        obj.scenario.to_zml().as_bytes(),
    )?;
    let par_text =
        std::fs::read(&par).map_err(|e| CliError::bad_input(format!("{}: {e}", par.display())))?;
    obs.log.attach("parameters.par", "text/plain", &par_text)?;
    if let Ok(m) = std::fs::read(obj.scenario.model_path()) {
        obs.log.attach("model.hfd", "text/plain", &m)?;
    }
    let ev = obj.simulate(&values, Some(&mut obs))?;
    let j = summary_json(&ev);
    obs.log.metadata(
        "summary",
        [("json".to_string(), j.to_string())].into_iter().collect(),
    )?;
    obs.log.finish()?;
    if let Some(e) = &ev.error {
        eprintln!("warning: {e} (scored as a fall)");
    }
    if o.json {
        println!("{j}");
    } else {
        let s = &ev.summary;
        println!(
            "fitness {:.6}  ({} → {})",
            ev.fitness,
            par.display(),
            out.display()
        );
        for t in &ev.terms {
            println!(
                "  {:<32} value {:>12.6}  weight {:>8}  weighted {:>12.6}",
                t.name, t.value, t.weight, t.weighted
            );
        }
        println!(
            "  duration {:.3} s{}  velocity {:.3} m/s  step frequency {:.3} Hz  step length {:.3} m  CoT {:.3} J/(kg·m)",
            s.duration_s,
            if s.fell { " (fell)" } else { "" },
            s.velocity_mps,
            s.step_frequency_hz,
            s.step_length_m,
            s.cost_of_transport
        );
    }
    Ok(())
}
