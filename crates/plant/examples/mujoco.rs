//! MuJoCo side by side (issue 15): the same planar H0918v3 (9 DOF, 18 muscles on spatial
//! tendons, the four foot spheres on the floor, joint limits) written as MJCF from our loaded
//! model, stepped by MuJoCo's C library (Euler and implicitfast at dt = 1 ms, constant
//! excitation 0.05 from our initial state), interleaved with our plant's fixed 1 ms step on the
//! same start, on-CPU time per physics step. MuJoCo's muscles have rigid tendons (no SEE, no
//! pennation), so this compares engines on the same bodies and paths, not the same muscle law.
//!
//! `scripts/fetch-mujoco.sh` puts MuJoCo's library (from PyPI's `mujoco-core` wheel, fetched
//! with curl; no Python) in `target/mujoco/`; then
//! `cargo run --release -p plant --example mujoco -- target/mujoco/libmujoco.so.4.0.0 [ROUNDS]`.
use plant::model::{Body, Shape};
use plant::*;
use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::fmt::Write as _;

/// MJCF of `m` (bodies at their COM frames, as in the `.hfd`), with a keyframe holding the
/// state `s` (qpos, qvel) and every control at `u`.
/// Also the qpos index of `pelvis_ty`.
fn mjcf(m: &Model, s: &State, u: f64, integrator: &str) -> (String, usize) {
    let f = |v: f64| format!("{v:.9}");
    let v3 = |p: [f64; 3]| format!("{} {} {}", f(p[0]), f(p[1]), f(p[2]));
    let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let mut x = String::new();
    let _ = writeln!(
        x,
        "<mujoco model=\"H0918v3\">\n<compiler angle=\"radian\"/>\n\
         <option timestep=\"0.001\" integrator=\"{integrator}\" gravity=\"0 {} 0\"/>\n<worldbody>",
        f(-m.settings.gravity)
    );
    // The floor: MuJoCo's plane normal is +z; turned to +y (our up).
    let _ = writeln!(
        x,
        "<geom name=\"floor\" type=\"plane\" size=\"50 50 0.1\" zaxis=\"0 1 0\"/>"
    );
    // A hinged body's DOF: its link's, from the compiled model (`body_link`).
    let body_dof = |b: &Body| {
        let bi = m
            .bodies
            .iter()
            .position(|x| x.name == b.name)
            .expect("a file body");
        m.links[m.body_link[bi].0].dof
    };
    let mut qpos_order: Vec<usize> = Vec::new();
    // Depth-first over the file's bodies; `open` closes a body before its next sibling.
    fn children<'a>(m: &'a Model, parent: &str) -> Vec<&'a Body> {
        m.bodies
            .iter()
            .filter(|b| b.joint.as_ref().is_some_and(|j| j.parent == parent))
            .collect()
    }
    let root = m
        .bodies
        .iter()
        .find(|b| b.joint.is_none() && b.mass > 0.0)
        .expect("a root body");
    let mut stack: Vec<(&Body, bool)> = vec![(root, false)];
    while let Some((b, closing)) = stack.pop() {
        if closing {
            x.push_str("</body>\n");
            continue;
        }
        let inertial = format!(
            "<inertial pos=\"0 0 0\" mass=\"{}\" diaginertia=\"{}\"/>",
            f(b.mass),
            v3(b.inertia)
        );
        match &b.joint {
            None => {
                let _ = writeln!(x, "<body name=\"{}\" pos=\"0 0 0\">{inertial}", b.name);
                // The root's three DOFs: slides along x and y, the hinge about z.
                let r = m.root_dofs;
                for (kind, axis, d) in [
                    ("slide", "1 0 0", r.tx),
                    ("slide", "0 1 0", r.ty),
                    ("hinge", "0 0 1", r.tilt),
                ] {
                    let _ = writeln!(
                        x,
                        "<joint name=\"{}\" type=\"{kind}\" axis=\"{axis}\"/>",
                        m.dofs[d].name
                    );
                    qpos_order.push(d);
                }
            }
            Some(j) => {
                let _ = writeln!(
                    x,
                    "<body name=\"{}\" pos=\"{}\">{inertial}",
                    b.name,
                    v3(sub(j.pos_in_parent, j.pos_in_child))
                );
                if !j.is_welded() {
                    let k = body_dof(b);
                    let _ = writeln!(
                        x,
                        "<joint name=\"{}\" type=\"hinge\" axis=\"0 0 1\" pos=\"{}\" limited=\"true\" range=\"{} {}\"/>",
                        m.dofs[k].name,
                        v3(j.pos_in_child),
                        f(j.limits.0),
                        f(j.limits.1)
                    );
                    qpos_order.push(k);
                }
            }
        }
        for g in m.geometries.iter().filter(|g| g.body == b.name) {
            if let Shape::Sphere { radius } = g.shape {
                let _ = writeln!(
                    x,
                    "<geom name=\"{}\" type=\"sphere\" size=\"{}\" pos=\"{}\" friction=\"0.9 0.005 0.0001\"/>",
                    g.name,
                    f(radius),
                    v3(g.pos)
                );
            }
        }
        for (mi, md) in m.muscles_desc.iter().enumerate() {
            for (pi, p) in md.path.iter().enumerate().filter(|(_, p)| p.body == b.name) {
                let _ = writeln!(x, "<site name=\"m{mi}p{pi}\" pos=\"{}\"/>", v3(p.pos));
            }
        }
        stack.push((b, true));
        for c in children(m, &b.name).into_iter().rev() {
            stack.push((c, false));
        }
    }
    x.push_str("</worldbody>\n<tendon>\n");
    for (mi, md) in m.muscles_desc.iter().enumerate() {
        let _ = writeln!(x, "<spatial name=\"{}\">", md.name);
        for pi in 0..md.path.len() {
            let _ = writeln!(x, "<site site=\"m{mi}p{pi}\"/>");
        }
        x.push_str("</spatial>\n");
    }
    x.push_str("</tendon>\n<actuator>\n");
    for md in &m.muscles_desc {
        // MuJoCo's muscle: rigid tendon, optimal length from its length range (here the
        // tendon slack length plus 0.5–1.6 optimal fibre lengths, the curves' range).
        let (ls, lo) = (md.tendon_slack_length, md.optimal_fiber_length);
        let _ = writeln!(
            x,
            "<muscle name=\"{0}\" tendon=\"{0}\" force=\"{1}\" lengthrange=\"{2} {3}\" ctrllimited=\"true\" ctrlrange=\"0 1\"/>",
            md.name,
            f(md.max_isometric_force),
            f(ls + 0.5 * lo),
            f(ls + 1.6 * lo)
        );
    }
    x.push_str("</actuator>\n<keyframe>\n");
    let list = |v: &[f64]| v.iter().map(|&a| f(a)).collect::<Vec<_>>().join(" ");
    let qpos: Vec<f64> = qpos_order.iter().map(|&d| s.q[d]).collect();
    let qvel: Vec<f64> = qpos_order.iter().map(|&d| s.qd[d]).collect();
    let ctrl = vec![u; m.muscles_desc.len()];
    let _ = writeln!(
        x,
        "<key qpos=\"{}\" qvel=\"{}\" ctrl=\"{}\" act=\"{}\"/>",
        list(&qpos),
        list(&qvel),
        list(&ctrl),
        list(&ctrl)
    );
    x.push_str("</keyframe>\n</mujoco>\n");
    let ty = m.dof_index("pelvis_ty").expect("pelvis_ty");
    (
        x,
        qpos_order
            .iter()
            .position(|&d| d == ty)
            .expect("pelvis_ty in qpos"),
    )
}

type LoadXml =
    unsafe extern "C" fn(*const c_char, *const c_void, *mut c_char, c_int) -> *mut c_void;
type MakeData = unsafe extern "C" fn(*const c_void) -> *mut c_void;
type Step = unsafe extern "C" fn(*const c_void, *mut c_void);
type ResetKey = unsafe extern "C" fn(*const c_void, *mut c_void, c_int);
type StateSize = unsafe extern "C" fn(*const c_void, u32) -> c_int;
type GetState = unsafe extern "C" fn(*const c_void, *const c_void, *mut f64, u32);
type Delete = unsafe extern "C" fn(*mut c_void);
type Version = unsafe extern "C" fn() -> *const c_char;

/// mjtState's mjSTATE_QPOS (MuJoCo ≥ 3.0).
const MJSTATE_QPOS: u32 = 1 << 1;

fn main() {
    let mut args = std::env::args().skip(1);
    let lib_path = args.next().unwrap_or_else(|| {
        eprintln!("usage: mujoco PATH/TO/libmujoco.so [ROUNDS] (scripts/fetch-mujoco.sh)");
        std::process::exit(2);
    });
    let rounds: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(5);
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models");
    let m = Model::from_file(format!("{dir}/H0918v3.hfd")).unwrap();
    let init = read_init_state(&m, format!("{dir}/init/InitStateH0918Gait10ActA.zml")).unwrap();
    let (u, seconds) = (0.05, 10.0);

    // SAFETY: loading MuJoCo's own library and calling its C API with the signatures of its
    // mujoco.h (4.0.0); the model and data pointers are MuJoCo's and freed by it.
    let lib = unsafe { libloading::Library::new(&lib_path) }.unwrap_or_else(|e| {
        eprintln!("{lib_path}: {e}");
        std::process::exit(2);
    });
    macro_rules! api {
        ($name:literal, $ty:ty) => {
            // SAFETY: the symbol has this C signature in mujoco.h.
            *unsafe { lib.get::<$ty>($name) }.expect("a MuJoCo 4 symbol")
        };
    }
    let load_xml: LoadXml = api!(b"mj_loadXML\0", LoadXml);
    let make_data: MakeData = api!(b"mj_makeData\0", MakeData);
    let step_fn: Step = api!(b"mj_step\0", Step);
    let reset_key: ResetKey = api!(b"mj_resetDataKeyframe\0", ResetKey);
    let state_size: StateSize = api!(b"mj_stateSize\0", StateSize);
    let get_state: GetState = api!(b"mj_getState\0", GetState);
    let delete_data: Delete = api!(b"mj_deleteData\0", Delete);
    let delete_model: Delete = api!(b"mj_deleteModel\0", Delete);
    let version: Version = api!(b"mj_versionString\0", Version);
    // SAFETY: a static NUL-terminated string.
    let ver = unsafe { CStr::from_ptr(version()) }
        .to_string_lossy()
        .to_string();

    let cpu = || cpu_time::ThreadTime::now();
    // Both MuJoCo models compiled first, so that every round runs all three engines in turn.
    let mut engines = Vec::new();
    for integrator in ["Euler", "implicitfast"] {
        let (xml, qpos_ty) = mjcf(&m, &init, u, integrator);
        let path = std::env::temp_dir().join(format!("cpg-walk-h0918v3-{integrator}.xml"));
        std::fs::write(&path, &xml).unwrap();
        let cpath = CString::new(path.to_string_lossy().as_bytes()).unwrap();
        let mut err = vec![0 as c_char; 1000];
        // SAFETY: see above; `err` has room for the message MuJoCo writes.
        let mm = unsafe { load_xml(cpath.as_ptr(), std::ptr::null(), err.as_mut_ptr(), 1000) };
        if mm.is_null() {
            // SAFETY: MuJoCo wrote a NUL-terminated message.
            let e = unsafe { CStr::from_ptr(err.as_ptr()) }
                .to_string_lossy()
                .to_string();
            eprintln!("MuJoCo rejected {}: {e}", path.display());
            std::process::exit(1);
        }
        // SAFETY: a model MuJoCo compiled.
        let md = unsafe { make_data(mm) };
        engines.push((integrator, mm, md, qpos_ty, f64::INFINITY));
    }
    let steps = (seconds * 1000.0) as usize;
    let ex = vec![u; m.num_muscles()];
    let (mut ours, mut s) = (f64::INFINITY, init);
    for _ in 0..rounds {
        for (_, mm, md, _, best) in engines.iter_mut() {
            // SAFETY: model and data from MuJoCo; keyframe 0 exists.
            unsafe { reset_key(*mm, *md, 0) };
            let t0 = cpu();
            for _ in 0..steps {
                unsafe { step_fn(*mm, *md) };
            }
            *best = best.min(t0.elapsed().as_secs_f64() * 1e6 / steps as f64);
        }
        // Ours: the same start and excitation, fixed 1 ms steps (5 per 5 ms control step, as
        // `plant::bench::simulate_constant_excitation`).
        let (mut d, t0) = (Data::new(&m), cpu());
        s = init;
        for _ in 0..steps / 5 {
            step(&m, &mut s, &mut d, &ex, 0.005).expect("a finite simulation");
        }
        ours = ours.min(t0.elapsed().as_secs_f64() * 1e6 / steps as f64);
    }
    for &(integrator, mm, md, qpos_ty, best) in &engines {
        // SAFETY: `q` has mj_stateSize(QPOS) entries.
        let nq = unsafe { state_size(mm, MJSTATE_QPOS) } as usize;
        let mut q = vec![0.0; nq];
        unsafe { get_state(mm, md, q.as_mut_ptr(), MJSTATE_QPOS) };
        println!(
            "MuJoCo {ver} {integrator}, dt = 1 ms: best on-CPU {best:.3} µs per step over {rounds} runs of {seconds} s (final pelvis_ty {:.3} m, finite {}); ratio to cpg-walk {:.1}×",
            q[qpos_ty],
            q.iter().all(|v| v.is_finite()),
            best / ours
        );
        // SAFETY: freed once, by MuJoCo.
        unsafe {
            delete_data(md);
            delete_model(mm);
        }
    }
    let ty = m.dof_index("pelvis_ty").expect("pelvis_ty");
    println!(
        "cpg-walk plant, fixed 1 ms step: best on-CPU {ours:.3} µs per step over {rounds} runs of {seconds} s (final pelvis_ty {:.3} m)",
        s.q[ty]
    );
}
