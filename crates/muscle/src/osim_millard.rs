//! OpenSim's `Millard2012EquilibriumMuscle` (elastic tendon, fibre damping β > 0) with its
//! own curves (`osim_curves`): the fibre velocity solves
//! F_max(a f_L f_V(v) + f_PE + βv) cos φ = F_max f_SE (opensim-core
//! `Millard2012EquilibriumMuscle.cpp`, `calcDampedNormFiberVelocity`), activation clamped to
//! [a_min, 1]; the fibre length floor is the larger of the active curve's start and the
//! pennation bound (`extendFinalizeFromProperties`), where a shortening fibre is held
//! (`isFiberStateClamped`).

use crate::geometry::{Consts, Fiber};
use crate::osim_curves::{
    DampedLanes, DampedStart, InversionLanes, MillardCurves, SmoothSegmented, Start,
};
use crate::output::MuscleOutput;
use crate::params::{MuscleConfig, MuscleParams, MuscleState};

/// Kinematics and normalized forces of one MTU.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Solution {
    pub fiber: Fiber,
    pub f_t: f64,
    /// a f_L f_V [-].
    pub active: f64,
    /// f_PE + βv [-].
    pub passive: f64,
    /// Normalized fibre velocity [v_max l_opt].
    pub v: f64,
}

#[inline]
pub(crate) fn consts(p: &MuscleParams, curves: &MillardCurves) -> Consts {
    let d = p.derived();
    Consts::new(p, &d, curves.min_active_norm_length(), 1.0)
}

/// The curves of the statics f_L, f_PE, f_SE and where each is read at `fiber`: the normalized
/// fibre length, and the tendon curve's variable l_T/l_s = 1 + strain.
#[inline]
fn statics_curves<'k>(k: &'k MillardCurves, fiber: &Fiber) -> [(&'k SmoothSegmented, f64); 3] {
    [
        (&k.active_force_length, fiber.norm),
        (&k.fiber_force_length, fiber.norm),
        (&k.tendon_force_length, 1.0 + fiber.strain),
    ]
}

/// f_L, f_PE, f_SE at fibre length `l_m`.
#[inline]
fn statics(c: &Consts, k: &MillardCurves, l_m: f64, l_mtu: f64) -> (Fiber, f64, f64, f64) {
    let fiber = c.fiber(l_m, l_mtu);
    let [fl, fpe, fse] = statics_curves(k, &fiber).map(|(curve, x)| curve.value(x));
    (fiber, fl, fpe, fse)
}

/// OpenSim's tolerance of the damped equilibrium (normalized force) [-].
const TOL: f64 = 1e-13;

/// The previous evaluation's fibre velocity in the solve's unit [v_max l_opt/s] (0 where not
/// finite): the first guess of the damped equilibrium.
#[inline]
pub(crate) fn v_guess(p: &MuscleParams, c: &Consts, state: &MuscleState) -> f64 {
    let v_prev = state.fiber_velocity * c.inv_l_opt / p.max_contraction_velocity;
    if v_prev.is_finite() {
        v_prev
    } else {
        0.0
    }
}

/// The damped equilibrium's a f_L and right-hand side f_SE/cos φ − f_PE [-].
#[inline]
fn balance(a: f64, fiber: &Fiber, fl: f64, fpe: f64, fse: f64) -> (f64, f64) {
    (a * fl, fse * fiber.inv_cos_alpha() - fpe)
}

/// The solution from the equilibrium's root (v, f_V(v)): a fibre at its floor is held
/// (`isFiberStateClamped`).
#[inline]
fn finish(
    k: &MillardCurves,
    beta: f64,
    fiber: Fiber,
    afl: f64,
    fpe: f64,
    fse: f64,
    (v, fv): (f64, f64),
) -> Solution {
    let (mut v, mut fv) = (v, fv);
    if fiber.at_floor && v < 0.0 {
        v = 0.0;
        fv = k.force_velocity.value(0.0);
    }
    Solution {
        fiber,
        f_t: fse,
        active: afl * fv,
        passive: fpe + beta * v,
        v,
    }
}

/// The damped equilibrium a f_L f_V(v) + β v = f_SE/cos φ − f_PE for v (the residual is
/// strictly increasing: f_V′ ≥ 0, β > 0), by Newton's method on the force–velocity curve's
/// Bézier parameter (`SmoothSegmented::solve_damped`) from `v_guess` [v_max l_opt/s] (the
/// previous evaluation's velocity), to OpenSim's tolerance.
#[inline]
pub(crate) fn solve(
    c: &Consts,
    k: &MillardCurves,
    beta: f64,
    a: f64,
    l_m: f64,
    l_mtu: f64,
    v_guess: f64,
) -> Solution {
    let (fiber, fl, fpe, fse) = statics(c, k, l_m, l_mtu);
    let (afl, target) = balance(a, &fiber, fl, fpe, fse);
    let root = k
        .force_velocity
        .solve_damped(afl, beta, target, TOL, v_guess);
    finish(k, beta, fiber, afl, fpe, fse, root)
}

/// Muscles per pass of [`eval_all`] (H0918's 18 in one).
const CHUNK: usize = crate::osim_curves::DAMPED_BATCH;

/// Per muscle of [`eval_all`]: what the solves need and the output keeps.
#[derive(Clone, Copy, Debug, Default)]
struct Pending {
    act: (f64, f64, f64),
    fiber: Fiber,
    guess: f64,
    /// f_L, f_PE, f_SE [-].
    f: [f64; 3],
    /// The equilibrium's a f_L and (v, f_V(v)).
    afl: f64,
    root: (f64, f64),
}

/// What [`eval_all`] reads of the muscles that depends only on their parameters, built once
/// per batch: each distinct set of curves once (H0918v3.osim's 18 muscles share one, so the
/// solves read 15 KB of curve tables, not 18 copies that do not fit the L1 cache), and each
/// muscle's constants.
#[derive(Clone, Debug, Default)]
pub(crate) struct Tables {
    curves: Vec<MillardCurves>,
    /// Per muscle: its curves in `curves`, and its constants.
    curve_of: Vec<usize>,
    consts: Vec<Consts>,
}

impl Tables {
    pub(crate) fn new(params: &[MuscleParams]) -> Self {
        let mut t = Tables::default();
        for p in params {
            let k = p.millard_curves();
            let i = match t.curves.iter().position(|c| c == k) {
                Some(i) => i,
                None => {
                    t.curves.push(*k);
                    t.curves.len() - 1
                }
            };
            t.curve_of.push(i);
            t.consts.push(consts(p, k));
        }
        t
    }

    /// Muscle `m`'s curves (equal to its `millard_curves()`) and constants.
    #[inline]
    fn of(&self, m: usize) -> (&MillardCurves, &Consts) {
        (&self.curves[self.curve_of[m]], &self.consts[m])
    }
}

/// [`eval_all`]'s arrays, kept between evaluations (in `BatchOutput`), so that no evaluation
/// zeroes or copies stack arrays of solves.
#[derive(Clone, Debug, Default)]
pub(crate) struct Scratch {
    pending: Vec<Pending>,
    /// Per inversion of the statics: muscle, curve (f_L, f_PE, f_SE) and segment.
    slot: Vec<(u8, u8, u8)>,
    inv: InversionLanes,
    damped: DampedLanes,
    /// Per damped solve: its muscle.
    which: Vec<u8>,
}

/// `MuscleParams::eval` of every muscle (OpenSim Millard, fibre damping `beta`), bit for bit,
/// with the Newton solves of all muscles solved together in SIMD lanes
/// (`osim_curves::{InversionLanes, DampedLanes}`): first the u(x) inversions of f_L, f_PE,
/// f_SE, then those of each equilibrium's first guess, then the equilibria. `input(i)` reads
/// muscle i's state, excitation and MTU length; `emit` takes its output, without the
/// pennation (NaN), and its fibre geometry (for the pennation); `arch` is the instruction set
/// of the solves' lanes; `tables` are those of `params`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn eval_all(
    arch: pulp::Arch,
    scratch: &mut Scratch,
    tables: &Tables,
    params: &[MuscleParams],
    cfg: &MuscleConfig,
    beta: f64,
    input: impl Fn(usize) -> (MuscleState, f64, f64),
    mut emit: impl FnMut(usize, &MuscleOutput, &Fiber),
) {
    let Scratch {
        pending,
        slot,
        inv,
        damped,
        which,
    } = scratch;
    for (ci, ps) in params.chunks(CHUNK).enumerate() {
        let base = ci * CHUNK;
        pending.clear();
        slot.clear();
        inv.clear();
        for (m, p) in ps.iter().enumerate() {
            let (state, excitation, l_mtu) = input(base + m);
            let (k, &c) = tables.of(base + m);
            let fiber = c.fiber(state.fiber_length, l_mtu);
            let mut pm = Pending {
                act: p.activation_terms(cfg, &state, excitation),
                fiber,
                guess: v_guess(p, &c, &state),
                ..Pending::default()
            };
            for (j, (curve, x)) in statics_curves(k, &fiber).into_iter().enumerate() {
                match curve.start(x) {
                    Start::Done(y) => pm.f[j] = y,
                    Start::Invert(q) => {
                        inv.push(&q);
                        slot.push((m as u8, j as u8, q.segment() as u8));
                    }
                }
            }
            pending.push(pm);
        }
        inv.run(arch);
        for (k, &(m, j, i)) in slot.iter().enumerate() {
            let pm = &mut pending[m as usize];
            let (curve, _) = statics_curves(tables.of(base + m as usize).0, &pm.fiber)[j as usize];
            pm.f[j as usize] = curve.segment_value(i as usize, inv.u(k));
        }
        // The equilibria: their first guesses' inversions, then Newton in u.
        let idle = &tables.of(base).0.force_velocity;
        let mut curve = [idle; CHUNK];
        inv.clear();
        damped.clear();
        which.clear();
        for (m, pm) in pending.iter_mut().enumerate() {
            let [fl, fpe, fse] = pm.f;
            let (afl, target) = balance(pm.act.1, &pm.fiber, fl, fpe, fse);
            pm.afl = afl;
            let fv = &tables.of(base + m).0.force_velocity;
            match fv.damped_start(afl, beta, target, TOL, pm.guess) {
                DampedStart::Done(v, y) => pm.root = (v, y),
                DampedStart::Solve(q, d) => {
                    inv.push(&q);
                    curve[damped.push(&d)] = fv;
                    which.push(m as u8);
                }
            }
        }
        inv.run(arch);
        for k in 0..which.len() {
            damped.set_u(k, inv.u(k));
        }
        damped.run(arch, &curve);
        for (k, &m) in which.iter().enumerate() {
            pending[m as usize].root = damped.root(k);
        }
        for (m, p) in ps.iter().enumerate() {
            let pm = &pending[m];
            let [_, fpe, fse] = pm.f;
            let (k, c) = tables.of(base + m);
            let s = finish(k, beta, pm.fiber, pm.afl, fpe, fse, pm.root);
            let o = p.output_unpennated(pm.act, c, &s.fiber, s.f_t, s.active, s.passive, s.v);
            emit(base + m, &o, &s.fiber);
        }
    }
}

/// Static residual a f_L + f_PE − f_SE/cos φ at v = 0 (for the initial equilibrium).
#[inline]
pub(crate) fn static_residual(c: &Consts, k: &MillardCurves, a: f64, l_m: f64, l_mtu: f64) -> f64 {
    let (fiber, fl, fpe, fse) = statics(c, k, l_m, l_mtu);
    (a * fl + fpe) * fiber.cos_alpha() - fse
}
