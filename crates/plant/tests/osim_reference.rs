//! cpg-walk's `.osim` physics against OpenSim 4.6 itself, layer by layer (issue 30). The
//! references under `tests/data/opensim-reference/` are written by
//! `scripts/opensim-reference.py` (OpenSim's Python API); `references_regenerate_identically`
//! reruns that script and checks the committed files are exactly what OpenSim writes.

#[path = "common/openloop.rs"]
mod openloop;
use openloop::{read_sto, start_state};
use plant::*;
use std::path::{Path, PathBuf};
use std::process::Command;

const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");

/// Curves: OpenSim's own Newton tolerance is 100 ε in x; values agree to rounding.
const CURVE_TOL: f64 = 1e-9;
/// Contact force, relative to the force (plus 1e-12 N).
const CONTACT_REL_TOL: f64 = 1e-9;
/// CoordinateLimitForce torque, relative (plus 1e-12 N·m).
const LIMIT_REL_TOL: f64 = 1e-9;

fn refdir() -> PathBuf {
    Path::new(ROOT).join("tests/data/opensim-reference")
}

fn model() -> Model {
    Model::from_file(Path::new(ROOT).join("models/opensim/models/H0918v3.osim")).unwrap()
}

/// Rows of a reference CSV (comments and the header skipped).
fn rows(name: &str) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(refdir().join(name)).unwrap();
    assert!(
        text.starts_with("# opensim 4.6"),
        "{name}: no OpenSim version line"
    );
    text.lines()
        .filter(|l| !l.starts_with('#'))
        .skip(1)
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}

fn f(s: &str) -> f64 {
    s.parse().unwrap()
}

#[test]
fn curves_match_opensim() {
    let m = model();
    let c = &m.opensim.as_ref().unwrap().muscles[0].curves;
    let mut worst = [0.0f64; 4];
    let mut n = 0;
    for r in rows("curves.csv") {
        let (x, y) = (f(&r[1]), f(&r[2]));
        let (k, curve) = match r[0].as_str() {
            "active_force_length" => (0, &c.active_force_length),
            "force_velocity" => (1, &c.force_velocity),
            "fiber_force_length" => (2, &c.fiber_force_length),
            "tendon_force_length" => (3, &c.tendon_force_length),
            other => panic!("unknown curve {other}"),
        };
        worst[k] = worst[k].max((curve.value(x) - y).abs());
        n += 1;
    }
    assert_eq!(n, 4 * 401);
    eprintln!("curves: largest |Δy| (fl, fv, fpe, ft) = {worst:?}");
    assert!(worst.iter().all(|&e| e <= CURVE_TOL), "{worst:?}");
}

#[test]
fn contact_force_matches_opensim() {
    let m = model();
    let mut d = Data::new(&m);
    let u = vec![0.01; m.num_muscles()];
    let mut worst = 0.0f64;
    let rs = rows("contact.csv");
    assert!(rs.len() >= 60);
    for r in rs {
        let (depth, slip, approach, fx, fy) = (f(&r[0]), f(&r[1]), f(&r[2]), f(&r[3]), f(&r[4]));
        let mut s = State::zeros();
        s.q[m.root_dofs.ty] = 0.94905 - depth;
        s.qd[m.root_dofs.tx] = slip;
        s.qd[m.root_dofs.ty] = -approach;
        forward(&m, &s, &mut d, &u, &VecN::zeros(), 0.0).unwrap();
        let g = d.grf[0];
        for (ours, theirs) in [(g.x, fx), (g.y, fy)] {
            let err = (ours - theirs).abs() / (theirs.abs().max(fy.abs()) + 1e-12);
            worst = worst.max(err);
            assert!(
                (ours - theirs).abs() <= CONTACT_REL_TOL * fy.abs() + 1e-12,
                "depth {depth} slip {slip} approach {approach}: ours ({}, {}) OpenSim ({fx}, {fy})",
                g.x,
                g.y
            );
        }
    }
    eprintln!("contact: largest relative error {worst:e}");
}

#[test]
fn limit_force_matches_opensim() {
    let m = model();
    let lim = m.opensim.as_ref().unwrap().limit_forces[0];
    assert_eq!(lim.dof, m.dof_index("knee_angle_r").unwrap());
    for r in rows("limits.csv") {
        let (q, qd, tau) = (f(&r[0]), f(&r[1]), f(&r[2]));
        let ours = lim.force(q, qd);
        assert!(
            (ours - tau).abs() <= LIMIT_REL_TOL * tau.abs() + 1e-12,
            "q {q} q̇ {qd}: ours {ours}, OpenSim {tau}"
        );
    }
}

/// MTU force, as a fraction of F_max.
const MTU_FORCE_TOL: f64 = 1e-4;

#[test]
fn mtu_matches_opensim() {
    let m = model();
    let mut worst = (0.0f64, 0.0f64);
    for r in rows("mtu.csv") {
        let i = m.muscle_index(&r[0]).unwrap();
        let (l_mtu, l_m, a, v, f_t, f_max) =
            (f(&r[1]), f(&r[2]), f(&r[3]), f(&r[4]), f(&r[5]), f(&r[6]));
        let p = &m.muscles[i];
        assert_eq!(p.max_isometric_force, f_max);
        let st = muscle::MuscleState {
            activation: a,
            fiber_length: l_m,
            fiber_velocity: 0.0,
        };
        let o = p.eval(&m.muscle_config, &st, a, l_mtu, 0.0);
        let ef = (o.tendon_force - f_t).abs() / f_max;
        let ev =
            (o.fiber_velocity - v).abs() / (p.max_contraction_velocity * p.optimal_fiber_length);
        worst = (worst.0.max(ef), worst.1.max(ev));
        assert!(
            ef <= MTU_FORCE_TOL,
            "{} l_mtu {l_mtu} l_m {l_m} a {a}: tendon force {} vs OpenSim {f_t}",
            r[0],
            o.tendon_force
        );
    }
    eprintln!(
        "mtu: largest |ΔF_T|/F_max {:e}, |Δv|/v_max {:e}",
        worst.0, worst.1
    );
}

/// A Python with OpenSim: `$OPENSIM_PYTHON`, a `python3` that imports it, or a fresh venv
/// under the temp folder with `pip install opensim==4.6`. Err says why there is none.
fn opensim_python() -> Result<PathBuf, String> {
    let works = |py: &Path| {
        Command::new(py)
            .args(["-c", "import opensim"])
            .output()
            .map(|o| o.status.success())
            .unwrap_or(false)
    };
    if let Ok(p) = std::env::var("OPENSIM_PYTHON") {
        let p = PathBuf::from(p);
        return if works(&p) {
            Ok(p)
        } else {
            Err(format!(
                "OPENSIM_PYTHON={} cannot import opensim",
                p.display()
            ))
        };
    }
    if works(Path::new("python3")) {
        return Ok("python3".into());
    }
    let venv = std::env::temp_dir().join("cpg-walk-opensim-venv");
    let py = venv.join("bin/python");
    if works(&py) {
        return Ok(py);
    }
    let run = |cmd: &mut Command| -> Result<(), String> {
        let o = cmd.output().map_err(|e| format!("{cmd:?}: {e}"))?;
        if o.status.success() {
            Ok(())
        } else {
            let err = String::from_utf8_lossy(&o.stderr);
            let tail: String = err.lines().rev().take(3).collect::<Vec<_>>().join(" | ");
            Err(format!("{cmd:?} failed: {tail}"))
        }
    };
    run(Command::new("python3").args(["-m", "venv"]).arg(&venv))?;
    run(Command::new(&py).args(["-m", "pip", "install", "-q", "opensim==4.6"]))?;
    if works(&py) {
        Ok(py)
    } else {
        Err("opensim installed from PyPI but does not import".into())
    }
}

#[test]
fn references_regenerate_identically() {
    let py = match opensim_python() {
        Ok(p) => p,
        Err(why) => {
            eprintln!("skipped: no OpenSim for Python ({why})");
            return;
        }
    };
    let out = std::env::temp_dir().join(format!("cpg-walk-osimref-{}", std::process::id()));
    let o = Command::new(&py)
        .arg(Path::new(ROOT).join("scripts/opensim-reference.py"))
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for name in [
        "curves.csv",
        "contact.csv",
        "limits.csv",
        "mtu.csv",
        "init.csv",
        "openloop.csv",
        "openloop-1e-5.csv",
    ] {
        let fresh = std::fs::read_to_string(out.join(name)).unwrap();
        let committed = std::fs::read_to_string(refdir().join(name)).unwrap();
        assert!(
            fresh == committed,
            "{name}: OpenSim now writes something else than the committed reference"
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}

/// The whole model open loop (issue 30): joint angles within this RMS over 0.5 s [deg].
const OPENLOOP_RMS_TOL_DEG: f64 = 0.5;

/// The integrator against Simbody's at a tight accuracy (1e-5), where both take the same
/// steps: joint angles within this RMS over 0.5 s [deg] (measured 3e-8).
const OPENLOOP_TIGHT_RMS_TOL_DEG: f64 = 1e-6;

/// cpg-walk from `openloop-input.sto`'s t = 0 state with its excitations (row k + 1 holds
/// the excitation of step k) against OpenSim's run of it (`reference`, a CSV of this
/// folder), with `integrator`: per rotational DOF, the RMS over the rows of
/// (ours − OpenSim) [deg], and the first time any differs by more than
/// `OPENLOOP_RMS_TOL_DEG` (None: never).
fn openloop_errors(integrator: Integrator, reference: &str) -> (Vec<(String, f64)>, Option<f64>) {
    let mut m = model();
    m.settings.integrator = integrator;
    let (labels, input) = read_sto(&refdir().join("openloop-input.sto"));
    let col = |name: &str| labels.iter().position(|l| l == name).unwrap();
    let mut s = start_state(&m, &labels, &input[0]);
    let names = m.muscle_names();
    let exc: Vec<usize> = names
        .iter()
        .map(|n| col(&format!("{n}.excitation")))
        .collect();
    let text = std::fs::read_to_string(refdir().join(reference)).unwrap();
    let header: Vec<&str> = text
        .lines()
        .find(|l| l.starts_with("t,"))
        .unwrap()
        .split(',')
        .collect();
    let reference = rows(reference);
    let rot: Vec<(usize, usize)> = m
        .dofs
        .iter()
        .enumerate()
        .filter(|(_, d)| d.is_rotation())
        .map(|(i, d)| (i, header.iter().position(|h| *h == d.name).unwrap()))
        .collect();
    let mut d = Data::new(&m);
    let mut sq = vec![0.0; rot.len()];
    let mut first = None;
    let dt = input[1][0] - input[0][0];
    for (k, r) in reference.iter().enumerate() {
        if k > 0 {
            let u: Vec<f64> = exc.iter().map(|&c| input[k][c]).collect();
            step(&m, &mut s, &mut d, &u, dt).unwrap();
        }
        let t = f(&r[0]);
        assert!((t - k as f64 * dt).abs() < 1e-9, "row {k}: t = {t}");
        for (j, &(i, c)) in rot.iter().enumerate() {
            let e = (s.q[i] - f(&r[c])).to_degrees();
            sq[j] += e * e;
            if first.is_none() && e.abs() > OPENLOOP_RMS_TOL_DEG {
                first = Some(t);
            }
        }
    }
    let n = reference.len() as f64;
    let rms = rot
        .iter()
        .zip(&sq)
        .map(|(&(i, _), s)| (m.dofs[i].name.clone(), (s / n).sqrt()))
        .collect();
    (rms, first)
}

/// The worst joint's RMS [deg] of [`openloop_errors`], printed with the rest.
fn openloop_worst(accuracy: f64, reference: &str) -> f64 {
    let integrator = plant::Integrator::SemiExplicitEuler2 { accuracy };
    let (rms, first) = openloop_errors(integrator, reference);
    eprintln!(
        "open loop vs OpenSim ({reference}, {integrator:?}), RMS over 0.5 s [deg]: {rms:?}; \
         first |Δ| > {OPENLOOP_RMS_TOL_DEG}° at {first:?} s"
    );
    rms.iter().map(|r| r.1).fold(0.0, f64::max)
}

/// Issue 30's acceptance: every joint angle within 0.5° RMS of OpenSim over 0.5 s, at
/// SCONE ModelOpenSim4's integrator settings (SemiExplicitEuler2, accuracy 0.001).
#[test]
fn openloop_joint_angles_match_opensim() {
    let worst = openloop_worst(0.001, "openloop.csv");
    assert!(worst <= OPENLOOP_RMS_TOL_DEG, "worst joint RMS {worst}°");
}

/// The integrator is Simbody's: at accuracy 1e-5 both take the same steps.
#[test]
fn openloop_matches_opensim_step_for_step_at_tight_accuracy() {
    let worst = openloop_worst(1e-5, "openloop-1e-5.csv");
    assert!(
        worst <= OPENLOOP_TIGHT_RMS_TOL_DEG,
        "worst joint RMS {worst}°"
    );
}

/// Start-up fibre lengths against OpenSim's `equilibrateMuscles` [m].
const EQUILIBRIUM_TOL_M: f64 = 1e-8;

/// The start-up layer (init.csv): SCONE's initial_load fit with OpenSim's contact reaches
/// cpg-walk's pelvis height, and OpenSim's equilibrateMuscles the same fibre lengths (static
/// equilibrium, as ours) at openloop-input.sto's t = 0 state.
#[test]
fn startup_matches_opensim() {
    let mut n = 0;
    for r in rows("init.csv") {
        let (ours, theirs) = (f(&r[2]), f(&r[3]));
        match (r[0].as_str(), r[1].as_str()) {
            ("initial_load", "pelvis_ty") => {
                assert!(
                    (ours - theirs).abs() <= 1e-9,
                    "pelvis_ty {ours} vs {theirs}"
                )
            }
            ("initial_load", _) => {
                assert!(
                    (ours - theirs).abs() <= 0.1 * ours,
                    "load {ours} N vs {theirs} N"
                )
            }
            ("fiber_length", m) => assert!(
                (ours - theirs).abs() <= EQUILIBRIUM_TOL_M,
                "{m}: l_M {ours} vs OpenSim {theirs}"
            ),
            (q, _) => panic!("unknown quantity {q}"),
        }
        n += 1;
    }
    assert_eq!(n, 2 + 18);
}
