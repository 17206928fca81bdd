//! `State`, `Data` and the step pipeline (MuJoCo-style model/data split):
//! kinematics → forces (gravity, limits, contact, muscles) → dynamics → integration.
//! Semi-implicit (symplectic) Euler for the bodies, explicit Euler for muscle states, fixed or
//! error-controlled physics steps ([`Integrator`]) inside a control step with zero-order-hold
//! excitations.

use crate::dynamics;
use crate::forces::{self, ContactForce, PathState};
use crate::kinematics::{cross, kinematics, leg_links, rot, Kinematics, H0918_LEGS};
use crate::model::*;
use crate::paths::PathGeometry;
use muscle::{BatchInput, BatchOutput, MuscleBatch, MuscleOutput, MuscleState};
use std::fmt;
use std::sync::atomic::{AtomicBool, Ordering};

/// Most integration steps (accepted and rejected) of one control step. An error-controlled
/// control step that needs more has stalled: a mean step below Δt/1000 (5 µs at SCONE's 5 ms
/// control step), where Hyfydy's walking runs at 2–16 kHz (`docs/hyfydy-trace.md`), i.e. 10–80
/// steps per control step. Bounds the cost of one control step, so every simulation ends in
/// bounded time; the Hyfydy manual states no such bound ("Integrator Configuration" is
/// under construction), so it is chosen well above what any committed gait takes.
pub const MAX_STEPS_PER_CONTROL_STEP: u64 = 1000;

/// Most fixed substeps of one control step (a `step_size` below Δt/100000 is a bound hit at
/// the first step, not a simulation that runs for hours).
pub const MAX_FIXED_SUBSTEPS: u64 = 100_000;

/// The small, copyable simulation state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State {
    /// Time [s].
    pub t: f64,
    /// Generalized positions, model DOF order [rad | m].
    pub q: VecN,
    /// Generalized velocities [rad/s | m/s].
    pub qd: VecN,
    /// Muscle states (activation [-], fiber length [m]); the first `model.num_muscles()` are used.
    pub muscles: [MuscleState; MAX_MUSCLES],
}

impl State {
    /// All-zero state (q = q̇ = 0, no activation, zero fiber lengths: call
    /// `init::equilibrate_muscles` before simulating).
    pub fn zeros() -> State {
        State {
            t: 0.0,
            q: VecN::zeros(),
            qd: VecN::zeros(),
            muscles: [MuscleState::default(); MAX_MUSCLES],
        }
    }

    /// True when every used entry is finite.
    pub fn is_finite(&self, model: &Model) -> bool {
        // v·0 is 0 for finite v and NaN otherwise, so the sum is finite iff every entry is:
        // one branch instead of one per entry; four sums, so that the adds are not one chain.
        let mut z = [self.t * 0.0, 0.0, 0.0, 0.0];
        for (q, qd) in self.q.as_slice().iter().zip(self.qd.as_slice()) {
            z[0] += q * 0.0;
            z[1] += qd * 0.0;
        }
        for m in &self.muscles[..model.num_muscles()] {
            z[2] += m.activation * 0.0;
            z[3] += m.fiber_length * 0.0;
        }
        (z[0] + z[1] + z[2] + z[3]).is_finite()
    }
}

/// Pose of one body for visualization.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BodyPose {
    /// COM x in world [m].
    pub x: f64,
    /// COM y in world [m].
    pub y: f64,
    /// Angle about z [rad].
    pub angle: f64,
}

/// Outputs and scratch of the last evaluation (always consistent with the state `step` returned).
#[derive(Clone, Debug)]
pub struct Data {
    /// Time of the evaluation [s].
    pub t: f64,
    /// Link kinematics.
    pub kin: Kinematics,
    /// Mass matrix M(q) [kg | kg·m | kg·m²].
    pub mass_matrix: MatN,
    /// Linearly-implicit damping matrix D = −∂Q/∂q̇ (contact, friction, limit damping).
    pub damping: MatN,
    /// Generalized accelerations q̈ [rad/s² | m/s²].
    pub qacc: VecN,
    /// Gravity and velocity-product forces −h(q, q̇) [N | N·m].
    pub qfrc_bias: VecN,
    /// Applied generalized forces (limits + contact + muscles + external) [N | N·m].
    pub qfrc_applied: VecN,
    /// Joint-limit torque per DOF [N·m] (0 for root DOFs and inside the limits).
    pub limit_torque: VecN,
    /// Per contact sphere (model order; the first `model.contacts.len()` are used).
    pub contacts: [ContactForce; MAX_CONTACTS],
    /// Total contact force per leg (0 right, 1 left), heel + toe [N].
    pub grf: [V2; 2],
    /// Centre of pressure per leg on the ground [m]; the foot COM projected on the ground when
    /// the leg carries no load.
    pub cop: [V2; 2],
    /// Foot (contact link) COM position per leg [m].
    pub foot_pos: [V2; 2],
    /// Hip joint position per leg (the pivot of the leg's first hinge) [m].
    pub hip_pos: [V2; 2],
    /// Pelvis (root body) COM position [m].
    pub pelvis_pos: V2,
    /// Whole-body COM position [m].
    pub com_pos: V2,
    /// Whole-body COM velocity [m/s].
    pub com_vel: V2,
    /// Per body (model `bodies` order): pose for visualization.
    pub body_poses: Vec<BodyPose>,
    /// Per muscle: path length, lengthening velocity, moment arms (complete after [`forward`]
    /// and [`step`]; not refreshed between the substeps of a step).
    pub paths: Vec<PathState>,
    /// Per muscle: the muscle model's output (tendon force, fiber velocity, sensors, …).
    /// Complete after [`forward`] and [`step`]; not refreshed between the substeps of a step
    /// (the substeps use the muscle batch's own arrays).
    pub muscles: Vec<MuscleOutput>,
    /// Per muscle: excitation held over the last step [-] (before the muscle model's clamp).
    pub excitations: Vec<f64>,
    /// Kinetic energy [J].
    pub kinetic_energy: f64,
    /// Gravitational potential energy (zero at y = 0) [J].
    pub potential_energy: f64,
    /// Error-controlled integrator: the step size to try next [s] (0 before the first step);
    /// carried across control steps.
    pub step_size: f64,
    /// Integration steps accepted so far (fixed substeps, or accepted variable steps) [-].
    pub accepted_steps: u64,
    /// Variable steps rejected so far (error above the accuracy) [-].
    pub rejected_steps: u64,
    /// Dynamics evaluations so far (kinematics → forces → q̈; what Simbody counts as
    /// realizations) [-].
    pub evaluations: u64,
    /// The (state, external force, substep) the fields above were evaluated for, so the first
    /// substep of the next control step reuses them and only refreshes activation rates.
    pub(crate) cache: Option<(State, VecN, f64)>,
    /// Compiled muscle tables and scratch (rebuilt by `Data::new` and [`forward`]).
    msc: MuscleScratch,
}

/// The model compiled for the stages (muscle paths and muscles for batch evaluation, the legs
/// for the arrow solve), with the muscles' scratch.
#[derive(Clone, Debug)]
struct MuscleScratch {
    geo: PathGeometry,
    batch: MuscleBatch,
    input: BatchInput,
    output: BatchOutput,
    /// The legs' DOFs for the arrow solve (`dynamics::leg_chains`).
    legs: Option<[[usize; 3]; 2]>,
    /// Whether the links are `kinematics::H0918_LEGS` (straight-line subtree sums).
    h0918: bool,
}

impl MuscleScratch {
    fn new(model: &Model) -> Self {
        let nm = model.muscles.len();
        MuscleScratch {
            geo: PathGeometry::new(model),
            batch: MuscleBatch::new(&model.muscles, &model.muscle_config),
            input: BatchInput::new(nm),
            output: BatchOutput::new(nm),
            legs: dynamics::leg_chains(model),
            h0918: leg_links(model) == Some(H0918_LEGS),
        }
    }

    /// Follows changes of the model's muscles, paths or muscle settings.
    fn update(&mut self, model: &Model) {
        if self.batch.len() != model.muscles.len() {
            *self = MuscleScratch::new(model);
        } else {
            self.geo.update(model);
            self.batch.update(&model.muscles, &model.muscle_config);
            self.legs = dynamics::leg_chains(model);
            self.h0918 = leg_links(model) == Some(H0918_LEGS);
        }
    }
}

impl Data {
    /// Allocates all per-muscle and per-body buffers once.
    pub fn new(model: &Model) -> Data {
        let nm = model.num_muscles();
        Data {
            t: 0.0,
            kin: Kinematics::default(),
            mass_matrix: MatN::zeros(),
            damping: MatN::zeros(),
            qacc: VecN::zeros(),
            qfrc_bias: VecN::zeros(),
            qfrc_applied: VecN::zeros(),
            limit_torque: VecN::zeros(),
            contacts: [ContactForce::default(); MAX_CONTACTS],
            grf: [V2::zeros(); 2],
            cop: [V2::zeros(); 2],
            foot_pos: [V2::zeros(); 2],
            hip_pos: [V2::zeros(); 2],
            pelvis_pos: V2::zeros(),
            com_pos: V2::zeros(),
            com_vel: V2::zeros(),
            body_poses: vec![BodyPose::default(); model.bodies.len()],
            paths: vec![PathState::default(); nm],
            muscles: vec![MuscleOutput::default(); nm],
            excitations: vec![0.0; nm],
            kinetic_energy: 0.0,
            potential_energy: 0.0,
            step_size: 0.0,
            accepted_steps: 0,
            rejected_steps: 0,
            evaluations: 0,
            cache: None,
            msc: MuscleScratch::new(model),
        }
    }

    /// Vertical (ground-normal) GRF of a leg [N].
    pub fn grf_normal(&self, model: &Model, leg: usize) -> f64 {
        model.ground.normal.dot(&self.grf[leg])
    }
}

/// Why a step failed. A non-finite state is a fall for the caller, never a panic.
#[derive(Clone, Debug, PartialEq)]
pub enum StepError {
    /// The state or the accelerations became non-finite (or M lost positive definiteness) at t [s].
    NonFinite { t: f64 },
    /// The integrator hit one of its bounds at t [s]: the simulation cannot go on in bounded
    /// time (a failed evaluation, not a fall).
    Stalled { t: f64, reason: Stall },
    /// The caller's cancellation flag was set; the step stopped at t [s] (state left at the
    /// last accepted step).
    Cancelled { t: f64 },
    /// Bad call arguments (wrong excitation count, non-finite or non-positive step).
    BadInput(String),
}

/// Which integrator bound a stalled step hit.
#[derive(Clone, Debug, PartialEq)]
pub enum Stall {
    /// Error control wanted a step shorter than the minimum step [s]: even a step of
    /// `min_step` has `error` above `accuracy` [m | m/s].
    BelowMinStep {
        min_step: f64,
        error: f64,
        accuracy: f64,
    },
    /// `steps` integration steps (accepted and rejected) did not finish the control step
    /// of `dt` [s].
    TooManySteps { steps: u64, dt: f64 },
}

impl fmt::Display for StepError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StepError::NonFinite { t } => write!(f, "simulation became non-finite at t = {t} s"),
            StepError::Stalled { t, reason } => {
                write!(f, "integration stalled at t = {t:.6} s: ")?;
                match reason {
                    Stall::BelowMinStep {
                        min_step,
                        error,
                        accuracy,
                    } => write!(
                        f,
                        "step below {min_step:e} s needed (error {error:.3e} > accuracy {accuracy:e} at the minimum step)"
                    ),
                    Stall::TooManySteps { steps, dt } => write!(
                        f,
                        "step below {:e} s on average ({steps} steps in one {dt} s control step)",
                        dt / *steps as f64
                    ),
                }
            }
            StepError::Cancelled { t } => write!(f, "simulation cancelled at t = {t} s"),
            StepError::BadInput(m) => write!(f, "bad step input: {m}"),
        }
    }
}

impl std::error::Error for StepError {}

/// Evaluates everything at the current state: stages kinematics, forces and dynamics.
/// `tau_ext` is an extra generalized force [N | N·m] (zero for a plain simulation).
/// `h` is the substep used for the linearly-implicit damping (0 = fully explicit).
/// Also recompiles `Data`'s muscle and path tables from the model (after the model changed).
pub fn forward(
    model: &Model,
    s: &State,
    d: &mut Data,
    excitations: &[f64],
    tau_ext: &VecN,
    h: f64,
) -> Result<(), StepError> {
    check_sizes(model, d, excitations)?;
    d.msc.update(model);
    evaluate(model, s, d, excitations, tau_ext, h)
}

/// [`forward`] without recompiling the tables (the end of a step: the model is the one the
/// step ran with).
#[inline(always)]
fn evaluate(
    model: &Model,
    s: &State,
    d: &mut Data,
    excitations: &[f64],
    tau_ext: &VecN,
    h: f64,
) -> Result<(), StepError> {
    d.cache = None;
    forward_dynamics(model, s, d, excitations, tau_ext, h)?;
    stage_outputs(model, d);
    d.cache = Some((*s, *tau_ext, h));
    Ok(())
}

/// The excitation count and the `Data` buffers must match the model: the caller's inputs,
/// checked per call. The model's own tables (muscles, muscles_desc, paths) are checked once,
/// when it is compiled.
fn check_sizes(model: &Model, d: &Data, excitations: &[f64]) -> Result<(), StepError> {
    let nm = model.num_muscles();
    if excitations.len() != nm {
        return Err(StepError::BadInput(format!(
            "{} excitations for {nm} muscles",
            excitations.len()
        )));
    }
    if d.muscles.len() != nm || d.paths.len() != nm || d.body_poses.len() != model.bodies.len() {
        return Err(StepError::BadInput(
            "`Data` was made for another model (use Data::new(model))".into(),
        ));
    }
    Ok(())
}

/// Excitations only change activation rates (forces depend on the activation state), so a
/// `Data` evaluated at this state needs only ȧ(u, a) refreshed.
#[inline(always)]
pub(crate) fn refresh_excitations(model: &Model, d: &mut Data, excitations: &[f64]) {
    let cfg = &model.muscle_config;
    let out = &mut d.msc.output;
    for (m, p) in model.muscles.iter().enumerate() {
        let u = excitations[m]
            .max(cfg.min_excitation)
            .min(cfg.max_excitation);
        out.excitation[m] = u;
        out.activation_rate[m] = muscle::activation_derivative(
            cfg.activation,
            p.activation_rate,
            p.deactivation_rate,
            u,
            out.activation[m],
        );
        d.excitations[m] = excitations[m];
    }
}

/// The stages a substep needs (no visualization/COM outputs).
#[inline(always)]
pub(crate) fn forward_dynamics(
    model: &Model,
    s: &State,
    d: &mut Data,
    excitations: &[f64],
    tau_ext: &VecN,
    h: f64,
) -> Result<(), StepError> {
    d.t = s.t;
    d.evaluations += 1;
    stage_kinematics(model, s, d);
    let mut qf = *tau_ext;
    stage_passive_forces(model, s, d, &mut qf);
    stage_muscle_paths(model, s, d);
    stage_muscle_forces(model, s, d, excitations, &mut qf);
    d.qfrc_applied = qf;
    stage_mass_matrix(model, d);
    stage_solve(model, s, d, h)
}

/// Kinematics: (q, q̇) ⇒ link poses, velocities, centripetal accelerations, pivots.
#[inline(always)]
pub(crate) fn stage_kinematics(model: &Model, s: &State, d: &mut Data) {
    kinematics(model, &s.q, &s.qd, &mut d.kin);
}

/// Forces without muscles: kin ⇒ qfrc_bias (gravity, velocity products), limit torques,
/// contact forces, per-leg GRF/COP, damping matrix D; adds limits + contact to `qf`.
#[inline(always)]
pub(crate) fn stage_passive_forces(model: &Model, s: &State, d: &mut Data, qf: &mut VecN) {
    let set = &model.settings;
    let k = &d.kin;
    let o = k.origin[0];

    // Gravity and velocity products: −h(q, q̇) = Σ m Jᵀ(g − a⁽⁰⁾) (equations.md §1.3), from the
    // resultant force and moment of each link (`Kinematics::link_wrenches_to_generalized`).
    let g = V2::new(0.0, -set.gravity);
    let (mut f, mut nm) = ([V2::zeros(); NLINK], [0.0; NLINK]);
    for (l, link) in model.links.iter().enumerate() {
        f[l] = link.mass * (g - k.com_acc0[l]);
        nm[l] = cross(k.com[l] - o, f[l]);
    }
    k.link_wrenches_to_generalized(model, d.msc.h0918, f, nm, &mut d.qfrc_bias);
    // (Whole-value store: `fill` walks nalgebra's element iterator.)
    d.damping = MatN::zeros();

    // Joint limits: (q, q̇) ⇒ limit_torque, D diagonal (pnld, equations.md §2.1).
    let dm = d.damping.as_mut_slice(); // column-major
    for dof in 0..NDOF {
        let (tau, slope) = match &model.limits[dof] {
            Some(lim) => forces::limit_torque(lim, s.q[dof], s.qd[dof]),
            None => (0.0, 0.0),
        };
        d.limit_torque[dof] = tau;
        qf[dof] += tau;
        dm[dof * NDOF + dof] = slope;
    }
    // `.osim` models: OpenSim's CoordinateLimitForces instead (explicit, no D term).
    if let Some(os) = &model.opensim {
        for l in &os.limit_forces {
            let tau = l.force(s.q[l.dof], s.qd[l.dof]);
            d.limit_torque[l.dof] += tau;
            qf[l.dof] += tau;
        }
    }

    // Contact: kin ⇒ per-sphere force, per-leg GRF and COP, D += Jᵀ diag(dn, dt) J (§3).
    d.grf = [V2::zeros(); 2];
    let mut moment = [0.0f64; 2];
    let n = model.ground.normal;
    let tan = V2::new(n.y, -n.x);
    let (mut f, mut nm) = ([V2::zeros(); NLINK], [0.0; NLINK]);
    let mut damped = [false; NLINK];
    let mut any = false;
    // One contact's force into the link wrenches, the leg's GRF and COP moment, and D.
    macro_rules! add {
        ($c:expr, $cf:expr) => {{
            let (c, cf): (&ContactSphere, &ContactForce) = ($c, $cf);
            if cf.normal > 0.0 {
                any = true;
                f[c.link] += cf.force;
                nm[c.link] += cross(cf.point - o, cf.force);
                d.grf[c.side] += cf.force;
                moment[c.side] += cross(cf.point - model.ground.point, cf.force);
                if set.implicit_damping {
                    add_contact_damping(model, k, c.link, cf, dm);
                    damped[c.link] = true;
                }
            }
        }};
    }
    if model.terrain.boxes.is_empty() && model.terrain.plane_contact {
        // Flat ground: the plane alone (the hot path, kept free of the terrain's branches).
        if let Some(os) = &model.opensim {
            // Simbody's early `return` in HuntCrossleyForceImpl::calcForce (osim_forces).
            let nc = model.contacts.len();
            for (i, c) in model.contacts.iter().enumerate() {
                d.contacts[i] = forces::contact_force(c, &model.ground, &set.friction, k);
            }
            forces::skip_after_nonpositive(
                os,
                |i| model.contacts[i].radius,
                |i| k.point(model.contacts[i].link, model.contacts[i].center).x,
                &mut d.contacts[..nc],
            );
            for (i, c) in model.contacts.iter().enumerate() {
                let cf = d.contacts[i];
                add!(c, &cf);
            }
        } else {
            for (i, c) in model.contacts.iter().enumerate() {
                let cf = forces::contact_force(c, &model.ground, &set.friction, k);
                d.contacts[i] = cf;
                add!(c, &cf);
            }
        }
    } else {
        // Each sphere against every surface it can touch.
        for (i, c) in model.contacts.iter().enumerate() {
            d.contacts[i] = forces::sphere_contacts(model, i, k, |cf| add!(c, cf));
        }
    }
    if any {
        let mut qc = VecN::zeros();
        k.link_wrenches_to_generalized(model, d.msc.h0918, f, nm, &mut qc);
        *qf += qc;
    }
    // `add_contact_damping` fills the lower triangle of each foot's block (in its DOF list's
    // order, which is the same for the root DOFs of both feet); mirror it.
    for l in (0..NLINK).filter(|&l| damped[l]) {
        let (idx, m) = contact_dofs(model, l);
        for a in 0..m {
            for b in 0..a {
                dm[idx[a] * NDOF + idx[b]] = dm[idx[b] * NDOF + idx[a]];
            }
        }
    }
    for (leg, &foot) in model.foot_link.iter().enumerate() {
        d.foot_pos[leg] = k.com[foot];
        let fnorm = n.dot(&d.grf[leg]);
        d.cop[leg] = if fnorm > 0.0 {
            model.ground.point + tan * (moment[leg] / fnorm)
        } else {
            let p = k.com[foot];
            p - n * n.dot(&(p - model.ground.point))
        };
    }
}

/// The DOFs that move link `l`'s points: the root translations, then its rotation chain.
#[inline]
fn contact_dofs(model: &Model, l: usize) -> ([usize; MAX_CHAIN + 2], usize) {
    let link = &model.links[l];
    let mut idx = [0usize; MAX_CHAIN + 2];
    (idx[0], idx[1]) = (model.root_dofs.tx, model.root_dofs.ty);
    idx[2..2 + link.chain_len].copy_from_slice(&link.chain[..link.chain_len]);
    (idx, 2 + link.chain_len)
}

/// D += dn·j_n j_nᵀ + dt·j_t j_tᵀ for a contact on `link`, with j = Jᵀ(direction) of the contact
/// point: (n_x, n_y) on the root translations, (x − p_d) × n on the chain's rotations (n the
/// contact's own normal); the foot's columns only, lower triangle in [`contact_dofs`] order
/// (the caller mirrors it).
#[inline(always)]
fn add_contact_damping(
    model: &Model,
    k: &Kinematics,
    link: usize,
    cf: &ContactForce,
    dm: &mut [f64],
) {
    let n = cf.n;
    let tan = V2::new(n.y, -n.x);
    let (idx, m) = contact_dofs(model, link);
    let (mut jn, mut jt) = ([0.0; MAX_CHAIN + 2], [0.0; MAX_CHAIN + 2]);
    (jn[0], jt[0], jn[1], jt[1]) = (n.x, tan.x, n.y, tan.y);
    for i in 2..m {
        let r = cf.point - k.pivot[idx[i]];
        (jn[i], jt[i]) = (cross(r, n), cross(r, tan));
    }
    for a in 0..m {
        let (u, v) = (cf.dn * jn[a], cf.dt * jt[a]);
        for b in 0..=a {
            dm[idx[b] * NDOF + idx[a]] += u * jn[b] + v * jt[b];
        }
    }
}

/// Muscle paths: (kin, q̇) ⇒ MTU lengths, lengthening velocities, moment arms (joint-local,
/// `paths.rs`; into `Data`'s tables, copied to `Data::paths` by the outputs stage).
#[inline(always)]
pub(crate) fn stage_muscle_paths(model: &Model, s: &State, d: &mut Data) {
    d.msc.geo.eval(model, &d.kin, &s.qd);
}

/// Muscle forces: (path lengths, muscle states, u) ⇒ muscle outputs (`MuscleBatch`, in its
/// structure-of-arrays output; `Data::muscles` is filled from it by the outputs stage, once per
/// step rather than per substep); adds Q = F_T·r to `qf` (τ = −F ∂L/∂q, equations.md §4.1).
#[inline(always)]
pub(crate) fn stage_muscle_forces(
    model: &Model,
    s: &State,
    d: &mut Data,
    excitations: &[f64],
    qf: &mut VecN,
) {
    let sc = &mut d.msc;
    let nm = d.muscles.len();
    let inp = &mut sc.input;
    inp.l_mtu[..nm].copy_from_slice(&sc.geo.length);
    inp.excitation[..nm].copy_from_slice(excitations);
    for (m, st) in s.muscles[..nm].iter().enumerate() {
        inp.set_state(m, st);
    }
    sc.batch.eval(&model.muscles, inp, &mut sc.output);
    let o = &sc.output;
    // Q = Σ F_T r (moment-arm terms in muscle order).
    let force = &o.tendon_force[..nm];
    for (&(m, dof), &r) in sc.geo.terms.iter().zip(&sc.geo.moment_arm) {
        qf[dof] += force[m] * r;
    }
    d.excitations.copy_from_slice(excitations);
}

/// Mass matrix: kin ⇒ M(q) (composite subtree sums, `dynamics::mass_matrix`).
#[inline(always)]
pub(crate) fn stage_mass_matrix(model: &Model, d: &mut Data) {
    dynamics::mass_matrix_legs(model, d.msc.h0918, &d.kin, &mut d.mass_matrix);
}

/// Solve: (M, D, −h, Q) ⇒ q̈ from (M + hD) q̈ = Q − h (arrow elimination, `dynamics::solve`).
#[inline(always)]
pub(crate) fn stage_solve(model: &Model, s: &State, d: &mut Data, h: f64) -> Result<(), StepError> {
    let set = &model.settings;
    let damping = (set.implicit_damping && h > 0.0).then_some((h, &d.damping));
    let rhs = d.qfrc_bias + d.qfrc_applied;
    d.qacc = dynamics::solve_damped(model, d.msc.legs, &d.mass_matrix, damping, &rhs)
        .ok_or(StepError::NonFinite { t: s.t })?;
    if !d.qacc.iter().all(|v| v.is_finite()) {
        return Err(StepError::NonFinite { t: s.t });
    }
    Ok(())
}

/// Outputs: kin ⇒ whole-body COM position/velocity, pelvis COM, body poses, energies; muscle
/// pennation angles.
#[inline(always)]
pub(crate) fn stage_outputs(model: &Model, d: &mut Data) {
    let sc = &mut d.msc;
    sc.batch.write_outputs(&mut sc.output, &mut d.muscles);
    let geo = &d.msc.geo;
    for (m, ps) in d.paths.iter_mut().enumerate() {
        *ps = PathState {
            length: geo.length[m],
            velocity: geo.velocity[m],
            moment_arm: VecN::zeros(),
        };
    }
    for (&(m, dof), &r) in geo.terms.iter().zip(&geo.moment_arm) {
        d.paths[m].moment_arm[dof] += r;
    }
    let k = &d.kin;
    let (mut mc, mut mv) = (V2::zeros(), V2::zeros());
    for (l, link) in model.links.iter().enumerate() {
        mc += link.mass * k.com[l];
        mv += link.mass * k.com_vel[l];
    }
    d.com_pos = mc / model.total_mass;
    d.com_vel = mv / model.total_mass;
    d.pelvis_pos = k.origin[0];
    for l in model.links.iter().filter(|l| l.parent == Some(0)) {
        if let Some(side) = l.side {
            d.hip_pos[side] = k.pivot[l.dof];
        }
    }
    for (b, &(l, off)) in model.body_link.iter().enumerate() {
        let p = k.origin[l] + rot(k.cs[l], off);
        d.body_poses[b] = BodyPose {
            x: p.x,
            y: p.y,
            angle: k.theta[l],
        };
    }
    d.kinetic_energy = dynamics::kinetic_energy(model, k);
    d.potential_energy = dynamics::potential_energy(model, k, model.settings.gravity);
}

/// Integration: (q̈, ȧ, l̇_M) ⇒ state at t + h. Semi-implicit Euler q̇ += h q̈, q += h q̇;
/// explicit Euler for activation (clamped to [0, 1]) and fiber length; the fiber velocity used
/// is kept for the explicit damping schemes (`muscle::FiberDamping`).
#[inline(always)]
pub(crate) fn integrate(s: &mut State, d: &Data, h: f64) {
    s.qd += h * d.qacc;
    s.q += h * s.qd;
    let (nm, [rate, len, vel]) = muscle_rates(d);
    for (m, st) in s.muscles[..nm].iter_mut().enumerate() {
        muscle_step(st, st.activation, (rate[m], len[m], vel[m]), h);
    }
    s.t += h;
}

/// [`integrate`] of a copy of `s0` into `s`, operation for operation, without the copy: every
/// field the model uses is written; the unused muscle slots of `s` are left as they are (an
/// integrator whose buffers all start as one state keeps them equal).
#[inline(always)]
pub(crate) fn integrate_from(s0: &State, s: &mut State, d: &Data, h: f64) {
    s.qd = s0.qd + h * d.qacc;
    s.q = s0.q + h * s.qd;
    let (nm, [rate, len, vel]) = muscle_rates(d);
    for (m, (st, st0)) in s.muscles[..nm]
        .iter_mut()
        .zip(&s0.muscles[..nm])
        .enumerate()
    {
        muscle_step(st, st0.activation, (rate[m], len[m], vel[m]), h);
    }
    s.t = s0.t + h;
}

/// The number of muscles and the evaluation's activation rates, fibre lengths and fibre
/// velocities, as slices of that length.
#[inline(always)]
fn muscle_rates(d: &Data) -> (usize, [&[f64]; 3]) {
    let (o, nm) = (&d.msc.output, d.muscles.len());
    (
        nm,
        [
            &o.activation_rate[..nm],
            &o.fiber_length[..nm],
            &o.fiber_velocity[..nm],
        ],
    )
}

/// [`integrate`]'s muscle from activation `a0` with (ȧ, l_M, l̇_M): explicit Euler of the
/// activation (clamped to [0, 1]) and the fibre length.
#[inline(always)]
fn muscle_step(st: &mut MuscleState, a0: f64, (rate, len, vel): (f64, f64, f64), h: f64) {
    st.activation = (a0 + h * rate).clamp(0.0, 1.0);
    st.fiber_length = len + h * vel;
    st.fiber_velocity = vel;
}

/// What [`integrate`] reads from an evaluation: q̈ and the muscle states' rates (an error-
/// controlled integrator keeps them for the step's start, so that a rejected step retries
/// from there without evaluating it again).
#[derive(Clone, Copy)]
pub(crate) struct Rates {
    qacc: VecN,
    activation_rate: [f64; MAX_MUSCLES],
    fiber_length: [f64; MAX_MUSCLES],
    fiber_velocity: [f64; MAX_MUSCLES],
}

impl Rates {
    /// No rates yet (all zero), to [`Rates::load`] into.
    #[inline(always)]
    pub(crate) fn new() -> Rates {
        Rates {
            qacc: VecN::zeros(),
            activation_rate: [0.0; MAX_MUSCLES],
            fiber_length: [0.0; MAX_MUSCLES],
            fiber_velocity: [0.0; MAX_MUSCLES],
        }
    }

    /// Becomes `d`'s rates (the model's muscles only; no zeroed temporary per call).
    #[inline(always)]
    pub(crate) fn load(&mut self, d: &Data) {
        let (nm, [rate, len, vel]) = muscle_rates(d);
        self.qacc = d.qacc;
        self.activation_rate[..nm].copy_from_slice(rate);
        self.fiber_length[..nm].copy_from_slice(len);
        self.fiber_velocity[..nm].copy_from_slice(vel);
    }

    /// Puts them back into `d` (its other fields stay those of its last evaluation).
    #[inline(always)]
    pub(crate) fn restore(&self, d: &mut Data) {
        let o = &mut d.msc.output;
        let nm = d.muscles.len();
        d.qacc = self.qacc;
        o.activation_rate[..nm].copy_from_slice(&self.activation_rate[..nm]);
        o.fiber_length[..nm].copy_from_slice(&self.fiber_length[..nm]);
        o.fiber_velocity[..nm].copy_from_slice(&self.fiber_velocity[..nm]);
    }
}

/// Advances one control step `dt_control` [s] with the excitations held (zero-order hold),
/// in fixed substeps of about `model.settings.substep`. On return `data` describes the new state.
/// `data` caches its last evaluation by (state, torques, substep): after changing the model or
/// its settings, call [`forward`] or use a fresh `Data::new(model)`.
pub fn step(
    model: &Model,
    state: &mut State,
    data: &mut Data,
    excitations: &[f64],
    dt_control: f64,
) -> Result<(), StepError> {
    step_with_torques(model, state, data, excitations, &VecN::zeros(), dt_control)
}

/// As [`step`], reading `cancel` between integration steps (not only between control
/// steps): once it is set the step stops with [`StepError::Cancelled`] within one
/// integration step. The results are the same bits as [`step`]'s while it is clear.
pub fn step_watching(
    model: &Model,
    state: &mut State,
    data: &mut Data,
    excitations: &[f64],
    dt_control: f64,
    cancel: &AtomicBool,
) -> Result<(), StepError> {
    let tau = VecN::zeros();
    step_with_torques_watching(
        model,
        state,
        data,
        excitations,
        &tau,
        dt_control,
        Some(cancel),
    )
}

/// As [`step`], with an extra generalized force `tau_ext` [N | N·m] held over the step.
pub fn step_with_torques(
    model: &Model,
    state: &mut State,
    data: &mut Data,
    excitations: &[f64],
    tau_ext: &VecN,
    dt_control: f64,
) -> Result<(), StepError> {
    step_with_torques_watching(model, state, data, excitations, tau_ext, dt_control, None)
}

/// [`step_with_torques`], reading `cancel` (when given) between integration steps as
/// [`step_watching`] does: the same bits while it is clear.
#[inline(always)]
pub fn step_with_torques_watching(
    model: &Model,
    state: &mut State,
    data: &mut Data,
    excitations: &[f64],
    tau_ext: &VecN,
    dt_control: f64,
    cancel: Option<&AtomicBool>,
) -> Result<(), StepError> {
    check_sizes(model, data, excitations)?;
    if !(dt_control.is_finite() && dt_control > 0.0) {
        return Err(StepError::BadInput(format!(
            "control step {dt_control} s must be finite and > 0"
        )));
    }
    if !excitations.iter().all(|u| u.is_finite()) || !tau_ext.iter().all(|v| v.is_finite()) {
        return Err(StepError::BadInput(
            "non-finite excitation or torque".into(),
        ));
    }
    // The whole step, its stages inlined, compiled for this CPU's best arch.
    on_best_arch(
        #[inline(always)]
        || integrate_control_step(model, state, data, excitations, tau_ext, dt_control, cancel),
    )
}

/// Runs `f` compiled for the best instruction set of this CPU (`lanes::best_arch`:
/// AVX-512, AVX2 or none). What `f` inlines gets that arch's registers: on AVX-512 the scalar
/// arithmetic has 32 vector registers instead of 16 (fewer spills; 5-9 % faster steps). The
/// same IEEE operations in the same order, so the same bits on every arch (Rust never
/// contracts a·b + c into an FMA).
#[inline(always)]
pub(crate) fn on_best_arch<R>(f: impl FnOnce() -> R) -> R {
    lanes::best_arch().dispatch(f)
}

/// One control step by the model's integrator (inputs checked by [`step_with_torques`]).
#[inline(always)]
fn integrate_control_step(
    model: &Model,
    state: &mut State,
    data: &mut Data,
    excitations: &[f64],
    tau_ext: &VecN,
    dt_control: f64,
    cancel: Option<&AtomicBool>,
) -> Result<(), StepError> {
    match model.settings.integrator {
        Integrator::FixedStep => {
            fixed_steps(model, state, data, excitations, tau_ext, dt_control, cancel)
        }
        Integrator::ErrorControl {
            accuracy,
            angular_error_weight,
            max_step,
            min_step,
            predictive,
        } => {
            let max_step = if max_step > 0.0 {
                max_step.min(dt_control)
            } else {
                dt_control
            };
            let ctl = StepControl {
                accuracy,
                angular_weight: angular_error_weight,
                max_step,
                min_step: min_step.min(max_step),
                predictive,
            };
            variable_steps(
                model,
                state,
                data,
                excitations,
                tau_ext,
                dt_control,
                &ctl,
                cancel,
            )
        }
        Integrator::SemiExplicitEuler2 { accuracy } => {
            crate::osim_integrator::semi_explicit_euler2_steps(
                model,
                state,
                data,
                excitations,
                tau_ext,
                dt_control,
                accuracy,
                cancel,
            )
        }
    }
}

/// The bounds of an error-controlled control step, checked before each attempt at time
/// `t` [s]: at most [`MAX_STEPS_PER_CONTROL_STEP`] attempts (accepted and rejected), and a
/// cancellation stops it; counts the attempt.
#[inline(always)]
pub(crate) fn next_attempt(
    steps: &mut u64,
    t: f64,
    dt_control: f64,
    cancel: Option<&AtomicBool>,
) -> Result<(), StepError> {
    if *steps >= MAX_STEPS_PER_CONTROL_STEP {
        return Err(StepError::Stalled {
            t,
            reason: Stall::TooManySteps {
                steps: *steps,
                dt: dt_control,
            },
        });
    }
    if cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
        return Err(StepError::Cancelled { t });
    }
    *steps += 1;
    Ok(())
}

/// Fixed substeps of about `settings.substep` over one control step.
#[inline(always)]
fn fixed_steps(
    model: &Model,
    state: &mut State,
    data: &mut Data,
    excitations: &[f64],
    tau_ext: &VecN,
    dt_control: f64,
    cancel: Option<&AtomicBool>,
) -> Result<(), StepError> {
    let sub = model.settings.substep;
    let n = if sub > 0.0 && sub.is_finite() {
        (dt_control / sub).round().max(1.0)
    } else {
        1.0
    };
    if n > MAX_FIXED_SUBSTEPS as f64 {
        return Err(StepError::Stalled {
            t: state.t,
            reason: Stall::TooManySteps {
                steps: n as u64,
                dt: dt_control,
            },
        });
    }
    let n = n as usize;
    let h = dt_control / n as f64;
    let t_end = state.t + dt_control;
    for i in 0..n {
        if cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
            return Err(StepError::Cancelled { t: state.t });
        }
        if i == 0 && data.cache == Some((*state, *tau_ext, h)) {
            refresh_excitations(model, data, excitations);
        } else {
            data.cache = None;
            forward_dynamics(model, state, data, excitations, tau_ext, h)?;
        }
        integrate(state, data, h);
        if !state.is_finite(model) {
            return Err(StepError::NonFinite { t: state.t });
        }
    }
    data.accepted_steps += n as u64;
    state.t = t_end;
    evaluate(model, state, data, excitations, tau_ext, h)
}

/// Settings of one error-controlled control step (see [`Integrator::ErrorControl`]).
struct StepControl {
    accuracy: f64,
    angular_weight: f64,
    max_step: f64,
    min_step: f64,
    predictive: bool,
}

/// The derivatives one evaluation gives the integrator, kept apart from `Data` so that a
/// rejected step needs no re-evaluation: q̈ with what re-solves it for another step (M, D, the
/// force sum), and per muscle (ȧ, clamped l_M, l̇_M).
#[derive(Clone, Copy, Default)]
struct Derivs {
    qacc: VecN,
    mass_matrix: MatN,
    damping: MatN,
    rhs: VecN,
    /// Step the linearly-implicit q̈ was solved for [s].
    h: f64,
    /// The legs' DOFs for the arrow solve (`Data`'s cached `dynamics::leg_chains`).
    legs: Option<[[usize; 3]; 2]>,
    muscles: [(f64, f64, f64); MAX_MUSCLES],
}

impl Derivs {
    #[inline(always)]
    fn of(model: &Model, d: &Data, h: f64) -> Derivs {
        let mut x = Derivs::default();
        x.load(model, d, h);
        x
    }

    /// Becomes [`Derivs::of`] in place (no 2 KB temporary per accepted step).
    #[inline(always)]
    fn load(&mut self, model: &Model, d: &Data, h: f64) {
        self.qacc = d.qacc;
        self.mass_matrix = d.mass_matrix;
        self.damping = d.damping;
        self.rhs = d.qfrc_bias + d.qfrc_applied;
        self.h = h;
        self.legs = d.msc.legs;
        let o = &d.msc.output;
        for (m, x) in self
            .muscles
            .iter_mut()
            .enumerate()
            .take(model.num_muscles())
        {
            *x = (o.activation_rate[m], o.fiber_length[m], o.fiber_velocity[m]);
        }
    }

    /// q̈ for step `h`: the stored one, or re-solved from (M + hD) q̈ = Q − h.
    #[inline(always)]
    fn qacc_for(&self, model: &Model, h: f64) -> Option<VecN> {
        if h == self.h || !model.settings.implicit_damping {
            return Some(self.qacc);
        }
        // M_ij + h·D_ij per entry, as `dynamics::solve` of the summed matrix, without
        // forming it or finding the legs again.
        let damping = Some((h, &self.damping));
        let q = dynamics::solve_damped(model, self.legs, &self.mass_matrix, damping, &self.rhs)?;
        q.iter().all(|v| v.is_finite()).then_some(q)
    }

    /// As [`integrate`], from these derivatives with q̈ `qacc`: `s1` becomes the step from `s`
    /// (every field the model uses; the unused muscle slots are left as they are).
    #[inline(always)]
    fn integrate(&self, model: &Model, s: &State, s1: &mut State, qacc: &VecN, h: f64) {
        s1.qd = s.qd + h * qacc;
        s1.q = s.q + h * s1.qd;
        let nm = model.num_muscles();
        for ((x, st), st1) in self.muscles[..nm]
            .iter()
            .zip(&s.muscles[..nm])
            .zip(&mut s1.muscles[..nm])
        {
            let (rate, l, v) = *x;
            st1.activation = (st.activation + h * rate).clamp(0.0, 1.0);
            st1.fiber_length = l + h * v;
            st1.fiber_velocity = v;
        }
        s1.t = s.t + h;
    }
}

/// Largest per-link error of a step (see [`Integrator::ErrorControl`]): the generalized
/// position and velocity errors `dq`, `dqd` mapped to each link's COM and angle by the
/// kinematics at `q` (velocities are linear in q̇, so J·δ is the link's velocity for q̇ = δ).
/// `kin` is the kinematics at q (the trial state's evaluation): only its pose is read.
#[inline(always)]
fn body_error(model: &Model, kin: &Kinematics, dq: &VecN, dqd: &VecN, w: f64) -> f64 {
    let [(wp, vp), (wv, vv)] = kin.link_velocities(model, [dq, dqd]);
    let mut err: f64 = 0.0;
    for l in 0..model.links.len() {
        let pos = vp[l].norm() + w * wp[l].abs();
        let vel = vv[l].norm() + w * wv[l].abs();
        err = err.max(pos).max(vel);
    }
    if err.is_nan() {
        f64::INFINITY
    } else {
        err
    }
}

/// Error-controlled variable steps over one control step; the last step is shortened to end
/// on the control step. Embedded estimate, no extra evaluation: the step is semi-implicit
/// Euler from q̈₀; its velocity error is that of Euler against the trapezoidal rule,
/// δq̇ = h(q̈₁ − q̈₀)/2, and its position error that against the midpoint rule,
/// δq = h(q̇₁ − q̇₀)/2, with q̈₁ the evaluation at the new state (which the next step reuses).
#[inline(always)]
fn variable_steps(
    model: &Model,
    state: &mut State,
    data: &mut Data,
    excitations: &[f64],
    tau_ext: &VecN,
    dt_control: f64,
    ctl: &StepControl,
    cancel: Option<&AtomicBool>,
) -> Result<(), StepError> {
    let t_end = state.t + dt_control;
    let mut h = if data.step_size > 0.0 {
        data.step_size.clamp(ctl.min_step, ctl.max_step)
    } else {
        ctl.max_step
    };
    // Derivatives at the start: the last control step's final evaluation when it matches.
    let h_cached = data
        .cache
        .as_ref()
        .filter(|c| c.0 == *state && c.1 == *tau_ext)
        .map(|c| c.2);
    let mut d0 = match h_cached {
        Some(hc) => {
            refresh_excitations(model, data, excitations);
            Derivs::of(model, data, hc)
        }
        None => {
            forward_dynamics(model, state, data, excitations, tau_ext, h)?;
            Derivs::of(model, data, h)
        }
    };
    data.cache = None;
    // `data` holds the evaluation at `state` (true after an accepted step).
    let mut data_at_state = true;
    let eps = 1e-9 * dt_control;
    // The accepted state and the trial step in two buffers that trade places on acceptance
    // (no state copies per step); `state` is written back when the control step ends.
    let mut buf = [*state, *state];
    let mut cur = 0;
    // Steps (accepted and rejected) of this control step, against its bound.
    let mut steps: u64 = 0;
    let result = loop {
        let (s0, s1) = match &mut buf {
            [a, b] if cur == 0 => (&*a, b),
            [a, b] => (&*b, a),
        };
        if t_end - s0.t <= eps {
            break Ok(());
        }
        if let Err(e) = next_attempt(&mut steps, s0.t, dt_control, cancel) {
            break Err(e);
        }
        let remaining = t_end - s0.t;
        // Do not leave a sliver shorter than the minimum step after this one.
        let h_try = if remaining <= h || remaining - h < ctl.min_step {
            remaining
        } else {
            h
        };
        let err = match d0.qacc_for(model, h_try) {
            Some(qacc0) => {
                d0.integrate(model, s0, s1, &qacc0, h_try);
                data_at_state = false;
                if s1.is_finite(model)
                    && forward_dynamics(model, s1, data, excitations, tau_ext, h_try).is_ok()
                {
                    let dqd = 0.5 * h_try * (data.qacc - qacc0);
                    let dq = 0.5 * h_try * (s1.qd - s0.qd);
                    body_error(model, &data.kin, &dq, &dqd, ctl.angular_weight)
                } else {
                    f64::INFINITY
                }
            }
            None => f64::INFINITY,
        };
        let factor = if err > 0.0 {
            (0.9 * (ctl.accuracy / err).sqrt()).clamp(0.2, 2.0)
        } else {
            2.0
        };
        let accept = err <= ctl.accuracy || h_try <= ctl.min_step || ctl.predictive;
        if accept {
            if !err.is_finite() {
                break Err(StepError::NonFinite { t: s0.t });
            }
            // A full minimum step (not the control step's last sliver) still too inaccurate:
            // the step would have to go below the minimum.
            if err > ctl.accuracy && !ctl.predictive && h_try >= ctl.min_step && h_try < remaining {
                break Err(StepError::Stalled {
                    t: s0.t,
                    reason: Stall::BelowMinStep {
                        min_step: ctl.min_step,
                        error: err,
                        accuracy: ctl.accuracy,
                    },
                });
            }
            cur = 1 - cur;
            d0.load(model, data, h_try);
            data_at_state = true;
            data.accepted_steps += 1;
            // A step cut short by the control-step end does not shrink the next one.
            if h_try >= h || factor < 1.0 {
                h = (h_try * factor).clamp(ctl.min_step, ctl.max_step);
            }
        } else {
            data.rejected_steps += 1;
            h = (h_try * factor).clamp(ctl.min_step, ctl.max_step);
        }
    };
    *state = buf[cur];
    result?;
    data.step_size = h;
    state.t = t_end;
    if data_at_state {
        // The last accepted step's evaluation is the one at the final state.
        data.t = t_end;
        stage_outputs(model, data);
        data.cache = Some((*state, *tau_ext, d0.h));
        Ok(())
    } else {
        evaluate(model, state, data, excitations, tau_ext, h)
    }
}
