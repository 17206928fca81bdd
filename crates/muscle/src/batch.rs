//! All muscles of a model evaluated together: structure-of-arrays constants and SIMD lanes
//! (AVX-512, AVX2 or scalar, chosen at run time by `pulp`), bit-identical to
//! [`MuscleParams::eval`] muscle by muscle.
//!
//! [`MuscleBatch::eval`] is the same computation as `eval` in the same operation order; each
//! `if` becomes a lane select and the branches of the velocity solve share one division and one
//! square root (the selected operands are the scalar branch's, so the result is the same IEEE
//! operation on the same values). The pennation angle, needed only for reporting, is left to
//! [`BatchOutput::pennation`] (one `atan` per muscle on demand).
//!
//! Exactness: every output equals the scalar `eval` bit for bit, except the sign of a zero where
//! an input is −0.0 and ties a clamp bound (`maxNum` leaves it unspecified; both are zero), and
//! NaN payloads. Tested in `tests::batch_matches_scalar_eval_bit_for_bit`.
//!
//! Contraction models: m2012fast runs in lanes; GH2010 (an `exp` per muscle) falls back to the
//! scalar `eval` per muscle. A different fibre-damping scheme is a new force-balance function
//! beside [`m2012_lanes`] (statics → force balance → outputs are separate steps).

use crate::curves::hyfydy::{self, CL1, CL2, CP1, CP2, CT1, CT2, CV1, CV2, FV_MAX};
use crate::m2012;
use crate::params::{
    ActivationModel, FiberDamping, MuscleConfig, MuscleModel, MuscleParams, MuscleState,
};
use crate::MuscleOutput;
use lanes::{chunks, chunks_mut, padded, F};
use pulp::Simd;

/// Smallest fibre damping (as `mtu::MIN_XI`: the velocity solve divides by it).
const MIN_XI: f64 = 1e-6;

/// Per-muscle constants as arrays (padded to a lane multiple; padding lanes hold harmless values).
#[derive(Clone, Debug, Default)]
struct Consts {
    l_opt: Vec<f64>,
    inv_l_opt: Vec<f64>,
    height: Vec<f64>,
    l_min: Vec<f64>,
    l_max: Vec<f64>,
    l_slack: Vec<f64>,
    strain_scale: Vec<f64>,
    f_max: Vec<f64>,
    v_max: Vec<f64>,
    act_rate: Vec<f64>,
    deact_rate: Vec<f64>,
    /// activation − deactivation rate (Hyfydy's c₁) [1/s].
    act_c1: Vec<f64>,
}

/// The muscles of a model, ready for [`MuscleBatch::eval`].
#[derive(Clone, Debug)]
pub struct MuscleBatch {
    n: usize,
    cfg: MuscleConfig,
    arch: pulp::Arch,
    c: Consts,
    /// The OpenSim Millard muscles' curves and constants (`MuscleModel::OpenSimMillard`).
    osim: crate::osim_millard::Tables,
}

/// Inputs per muscle (structure of arrays, length [`MuscleBatch::padded_len`]).
#[derive(Clone, Debug, Default)]
pub struct BatchInput {
    /// State activation a [-].
    pub activation: Vec<f64>,
    /// State fibre length l_M \[m\].
    pub fiber_length: Vec<f64>,
    /// Excitation before clamping [-].
    pub excitation: Vec<f64>,
    /// MTU length \[m\].
    pub l_mtu: Vec<f64>,
    /// State fibre velocity of the previous evaluation [m/s] (read only by the explicit
    /// damping schemes, which run in the scalar fallback).
    pub fiber_velocity: Vec<f64>,
}

/// Outputs per muscle (structure of arrays): the fields of [`MuscleOutput`], same units.
#[derive(Clone, Debug, Default)]
pub struct BatchOutput {
    pub excitation: Vec<f64>,
    pub activation: Vec<f64>,
    pub activation_rate: Vec<f64>,
    pub fiber_length: Vec<f64>,
    pub fiber_length_norm: Vec<f64>,
    pub fiber_velocity: Vec<f64>,
    pub fiber_velocity_norm: Vec<f64>,
    pub tendon_length: Vec<f64>,
    pub tendon_force: Vec<f64>,
    pub active_fiber_force: Vec<f64>,
    pub passive_fiber_force: Vec<f64>,
    pub force_norm: Vec<f64>,
    /// Fibre height h and projection l_M cos α \[m\] (pennation α = atan(h / along)).
    height: Vec<f64>,
    along: Vec<f64>,
    /// Pennation from the scalar fallback, where it ran.
    pennation: Option<Vec<f64>>,
    /// Scratch of `MuscleBatch::write_outputs`: the lanes' pennation angles \[rad\].
    angle: Vec<f64>,
    /// Scratch of the OpenSim Millard muscles' solves (boxed: taken out and put back around
    /// each evaluation, a pointer's move).
    osim: Option<Box<crate::osim_millard::Scratch>>,
}

fn zeros(n: usize) -> Vec<f64> {
    vec![0.0; padded(n)]
}

impl BatchInput {
    /// Zeroed inputs for `n` muscles.
    pub fn new(n: usize) -> Self {
        BatchInput {
            activation: zeros(n),
            fiber_length: zeros(n),
            excitation: zeros(n),
            l_mtu: zeros(n),
            fiber_velocity: zeros(n),
        }
    }

    /// Copies muscle `i`'s state in.
    #[inline]
    pub fn set_state(&mut self, i: usize, s: &MuscleState) {
        self.activation[i] = s.activation;
        self.fiber_length[i] = s.fiber_length;
        self.fiber_velocity[i] = s.fiber_velocity;
    }

    /// Muscle `i`'s state.
    #[inline]
    fn state(&self, i: usize) -> MuscleState {
        MuscleState {
            activation: self.activation[i],
            fiber_length: self.fiber_length[i],
            fiber_velocity: self.fiber_velocity[i],
        }
    }
}

impl BatchOutput {
    /// Zeroed outputs for `n` muscles.
    pub fn new(n: usize) -> Self {
        BatchOutput {
            excitation: zeros(n),
            activation: zeros(n),
            activation_rate: zeros(n),
            fiber_length: zeros(n),
            fiber_length_norm: zeros(n),
            fiber_velocity: zeros(n),
            fiber_velocity_norm: zeros(n),
            tendon_length: zeros(n),
            tendon_force: zeros(n),
            active_fiber_force: zeros(n),
            passive_fiber_force: zeros(n),
            force_norm: zeros(n),
            height: zeros(n),
            along: zeros(n),
            pennation: None,
            angle: zeros(n),
            osim: None,
        }
    }

    /// Pennation angle α of muscle `i` \[rad\], as `MuscleOutput::pennation`.
    #[inline]
    pub fn pennation(&self, i: usize) -> f64 {
        match &self.pennation {
            Some(p) => p[i],
            None => lanes::atan1(self.height[i] / self.along[i]),
        }
    }

    /// Muscle `i` as a [`MuscleOutput`] (one `atan` for the pennation).
    #[inline]
    pub fn output(&self, i: usize) -> MuscleOutput {
        MuscleOutput {
            pennation: self.pennation(i),
            ..self.output_without_pennation(i)
        }
    }

    /// [`BatchOutput::output`] with the pennation NaN (not evaluated).
    #[inline]
    fn output_without_pennation(&self, i: usize) -> MuscleOutput {
        MuscleOutput {
            excitation: self.excitation[i],
            activation: self.activation[i],
            activation_rate: self.activation_rate[i],
            fiber_length: self.fiber_length[i],
            fiber_length_norm: self.fiber_length_norm[i],
            fiber_velocity: self.fiber_velocity[i],
            fiber_velocity_norm: self.fiber_velocity_norm[i],
            pennation: f64::NAN,
            tendon_length: self.tendon_length[i],
            tendon_force: self.tendon_force[i],
            active_fiber_force: self.active_fiber_force[i],
            passive_fiber_force: self.passive_fiber_force[i],
            force_norm: self.force_norm[i],
        }
    }

    fn set(&mut self, i: usize, o: &MuscleOutput) {
        self.excitation[i] = o.excitation;
        self.activation[i] = o.activation;
        self.activation_rate[i] = o.activation_rate;
        self.fiber_length[i] = o.fiber_length;
        self.fiber_length_norm[i] = o.fiber_length_norm;
        self.fiber_velocity[i] = o.fiber_velocity;
        self.fiber_velocity_norm[i] = o.fiber_velocity_norm;
        self.tendon_length[i] = o.tendon_length;
        self.tendon_force[i] = o.tendon_force;
        self.active_fiber_force[i] = o.active_fiber_force;
        self.passive_fiber_force[i] = o.passive_fiber_force;
        self.force_norm[i] = o.force_norm;
        if let Some(p) = &mut self.pennation {
            p[i] = o.pennation;
        }
    }
}

impl MuscleBatch {
    /// The batch of `params` under `cfg`, on [`lanes::best_arch`].
    pub fn new(params: &[MuscleParams], cfg: &MuscleConfig) -> Self {
        Self::with_arch(params, cfg, lanes::best_arch())
    }

    /// As [`MuscleBatch::new`] on a given instruction set (`pulp::Arch::Scalar` for the fallback).
    pub fn with_arch(params: &[MuscleParams], cfg: &MuscleConfig, arch: pulp::Arch) -> Self {
        let mut b = MuscleBatch {
            n: 0,
            cfg: *cfg,
            arch,
            c: Consts::default(),
            osim: Default::default(),
        };
        b.update(params, cfg);
        b
    }

    /// Number of muscles.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Every muscle of `out` as a [`MuscleOutput`] into `dst` (as [`BatchOutput::output`],
    /// with the pennation angles in SIMD lanes: the same bits).
    pub fn write_outputs(&self, out: &mut BatchOutput, dst: &mut [MuscleOutput]) {
        struct Op<'a>(&'a [f64], &'a [f64], &'a mut [f64]);
        impl pulp::WithSimd for Op<'_> {
            type Output = ();
            #[inline(always)]
            fn with_simd<S: Simd>(self, s: S) {
                let (h, a) = (chunks::<S>(self.0), chunks::<S>(self.1));
                for ((h, a), y) in h.iter().zip(a).zip(chunks_mut::<S>(self.2)) {
                    *y = lanes::atan_lanes(F::new(s, *h) / F::new(s, *a)).get();
                }
            }
        }
        if out.pennation.is_none() {
            let np = self.padded_len();
            self.arch.dispatch(Op(
                &out.height[..np],
                &out.along[..np],
                &mut out.angle[..np],
            ));
        }
        let angle = out.pennation.as_deref().unwrap_or(&out.angle);
        for (i, o) in dst.iter_mut().enumerate().take(self.n) {
            *o = MuscleOutput {
                pennation: angle[i],
                ..out.output_without_pennation(i)
            };
        }
    }

    /// True without muscles.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Array length of inputs and outputs (muscle count rounded up to the lane multiple).
    pub fn padded_len(&self) -> usize {
        padded(self.n)
    }

    /// Recomputes the constants from `params` and `cfg` (after either changed); allocates only
    /// when the muscle count grows.
    pub fn update(&mut self, params: &[MuscleParams], cfg: &MuscleConfig) {
        let n = params.len();
        let np = padded(n);
        self.n = n;
        self.cfg = *cfg;
        self.osim = match cfg.model {
            MuscleModel::OpenSimMillard { .. } => crate::osim_millard::Tables::new(params),
            _ => Default::default(),
        };
        let c = &mut self.c;
        for v in [
            &mut c.l_opt,
            &mut c.inv_l_opt,
            &mut c.height,
            &mut c.l_min,
            &mut c.l_max,
            &mut c.l_slack,
            &mut c.strain_scale,
            &mut c.f_max,
            &mut c.v_max,
            &mut c.act_rate,
            &mut c.deact_rate,
            &mut c.act_c1,
        ] {
            // Padding lanes: unit constants keep them finite (their results are never read).
            v.clear();
            v.resize(np, 1.0);
        }
        for (i, p) in params.iter().enumerate() {
            let k = m2012::consts(p);
            c.l_opt[i] = k.l_opt;
            c.inv_l_opt[i] = k.inv_l_opt;
            c.height[i] = k.height;
            c.l_min[i] = k.l_min;
            c.l_max[i] = k.l_max;
            c.l_slack[i] = k.l_slack;
            c.strain_scale[i] = k.strain_scale;
            c.f_max[i] = p.max_isometric_force;
            c.v_max[i] = p.max_contraction_velocity;
            c.act_rate[i] = p.activation_rate;
            c.deact_rate[i] = p.deactivation_rate;
            c.act_c1[i] = p.activation_rate - p.deactivation_rate;
        }
    }

    /// Evaluates every muscle: `out` gets what `MuscleParams::eval` returns for
    /// (state, excitation, l_mtu) of each muscle. `params` are the muscles the batch was built
    /// (or last updated) from; only the scalar fallback reads them. Inputs and outputs are
    /// [`BatchInput::new`] / [`BatchOutput::new`] sized for this batch.
    pub fn eval(&self, params: &[MuscleParams], inp: &BatchInput, out: &mut BatchOutput) {
        let np = self.padded_len();
        assert!(
            params.len() == self.n && inp.l_mtu.len() >= np && out.tendon_force.len() >= np,
            "batch arrays sized for {} muscles",
            self.n
        );
        match self.cfg.model {
            // The lanes implement the exact (implicit) damping solve; the explicit schemes
            // (`FiberDamping`) read the previous fibre velocity and run muscle by muscle.
            MuscleModel::M2012Fast { xi } if self.cfg.damping == FiberDamping::Implicit => {
                out.pennation = None;
                self.arch.dispatch(M2012Kernel {
                    b: self,
                    xi: xi.max(MIN_XI),
                    inp,
                    out,
                })
            }
            MuscleModel::OpenSimMillard { beta } => {
                // The pennation in lanes on demand, as m2012fast's.
                out.pennation = None;
                let mut scratch = out.osim.take().unwrap_or_default();
                crate::osim_millard::eval_all(
                    self.arch,
                    &mut scratch,
                    &self.osim,
                    params,
                    &self.cfg,
                    beta,
                    |i| (inp.state(i), inp.excitation[i], inp.l_mtu[i]),
                    |i, o, fiber| {
                        out.set(i, o);
                        (out.height[i], out.along[i]) = (fiber.height, fiber.along);
                    },
                );
                out.osim = Some(scratch);
            }
            MuscleModel::M2012Fast { .. } | MuscleModel::GH2010 => {
                out.pennation.get_or_insert_with(|| vec![0.0; np]);
                for (i, p) in params.iter().enumerate() {
                    let o = p.eval(
                        &self.cfg,
                        &inp.state(i),
                        inp.excitation[i],
                        inp.l_mtu[i],
                        0.0,
                    );
                    out.set(i, &o);
                }
            }
        }
    }
}

struct M2012Kernel<'a> {
    b: &'a MuscleBatch,
    xi: f64,
    inp: &'a BatchInput,
    out: &'a mut BatchOutput,
}

impl pulp::WithSimd for M2012Kernel<'_> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: Simd>(self, s: S) {
        let (b, c, inp) = (self.b, &self.b.c, self.inp);
        let cfg = &b.cfg;
        let np = b.padded_len();
        let n = np / S::F64_LANES;
        // Every array as lane chunks once, outside the loop.
        fn r<S: Simd>(x: &[f64], np: usize) -> &[S::f64s] {
            chunks::<S>(&x[..np])
        }
        let r = |x| r::<S>(x, np);
        let (exc, act, fib, lmtu) = (
            r(&inp.excitation),
            r(&inp.activation),
            r(&inp.fiber_length),
            r(&inp.l_mtu),
        );
        let (act_rate, deact_rate, act_c1) = (r(&c.act_rate), r(&c.deact_rate), r(&c.act_c1));
        let (inv_l_opt, height, l_min, l_max, l_slack, strain_scale) = (
            r(&c.inv_l_opt),
            r(&c.height),
            r(&c.l_min),
            r(&c.l_max),
            r(&c.l_slack),
            r(&c.strain_scale),
        );
        let (l_opt, v_max, f_max) = (r(&c.l_opt), r(&c.v_max), r(&c.f_max));
        let out = self.out;
        fn w<S: Simd>(x: &mut [f64], np: usize) -> &mut [S::f64s] {
            chunks_mut::<S>(&mut x[..np])
        }
        #[allow(clippy::redundant_closure)]
        let w = |x| w::<S>(x, np);
        let o_exc = w(&mut out.excitation);
        let o_act = w(&mut out.activation);
        let o_rate = w(&mut out.activation_rate);
        let o_len = w(&mut out.fiber_length);
        let o_norm = w(&mut out.fiber_length_norm);
        let o_vel = w(&mut out.fiber_velocity);
        let o_veln = w(&mut out.fiber_velocity_norm);
        let o_tlen = w(&mut out.tendon_length);
        let o_ft = w(&mut out.tendon_force);
        let o_fa = w(&mut out.active_fiber_force);
        let o_fp = w(&mut out.passive_fiber_force);
        let o_fn = w(&mut out.force_norm);
        let o_h = w(&mut out.height);
        let o_along = w(&mut out.along);
        let f = |x: S::f64s| F::new(s, x);
        for i in 0..n {
            // Excitation clamp and activation dynamics (activation.rs).
            let u = f(exc[i])
                .max(F::splat(s, cfg.min_excitation))
                .min(F::splat(s, cfg.max_excitation));
            let rates = (f(act_rate[i]), f(deact_rate[i]), f(act_c1[i]));
            let (a, da) = activation_lanes(cfg, f(act[i]), u, rates);
            let st = statics_lanes(
                FiberConsts {
                    inv_l_opt: f(inv_l_opt[i]),
                    height: f(height[i]),
                    l_min: f(l_min[i]),
                    l_max: f(l_max[i]),
                    l_slack: f(l_slack[i]),
                    strain_scale: f(strain_scale[i]),
                },
                f(fib[i]),
                f(lmtu[i]),
            );
            let (v, active, passive) = m2012_lanes(&st, self.xi, a);
            // Outputs as mtu.rs: v is in v_max l_opt/s; forces times F_max.
            let fvn = v * f(v_max[i]);
            let fm = f(f_max[i]);
            o_exc[i] = u.get();
            o_act[i] = a.get();
            o_rate[i] = da.get();
            o_len[i] = st.length.get();
            o_norm[i] = st.norm.get();
            o_vel[i] = (fvn * f(l_opt[i])).get();
            o_veln[i] = fvn.get();
            o_tlen[i] = st.tendon_length.get();
            o_ft[i] = (st.f_t * fm).get();
            o_fa[i] = (active * fm).get();
            o_fp[i] = (passive * fm).get();
            o_fn[i] = st.f_t.get();
            o_h[i] = st.height.get();
            o_along[i] = st.along.get();
        }
    }
}

/// (effective activation, da/dt) in lanes: `effective_activation` and `activation_derivative`.
#[inline(always)]
fn activation_lanes<S: Simd>(
    cfg: &MuscleConfig,
    a_state: F<S>,
    u: F<S>,
    (act, deact, c1): (F<S>, F<S>, F<S>),
) -> (F<S>, F<S>) {
    match cfg.activation {
        ActivationModel::Hyfydy => {
            let a = a_state.max(F::splat(u.s(), 0.0)).min_c(1.0);
            (a, (u - a) * (c1 * u + deact))
        }
        ActivationModel::OpenSim => {
            let a = a_state.max(F::splat(u.s(), cfg.min_excitation)).min_c(1.0);
            let sc = 0.5 + 1.5 * a;
            let up = (u - a) * act / sc;
            let down = (u - a) * deact * sc;
            (a, F::select(u.gt(a), up, down))
        }
    }
}

/// Per-lane fibre constants (geometry.rs `Consts`).
struct FiberConsts<S: Simd> {
    inv_l_opt: F<S>,
    height: F<S>,
    l_min: F<S>,
    l_max: F<S>,
    l_slack: F<S>,
    strain_scale: F<S>,
}

/// Fibre geometry and the length-dependent curves (geometry.rs `fiber`, m2012.rs `statics`).
struct Statics<S: Simd> {
    at_floor: lanes::M<S>,
    length: F<S>,
    norm: F<S>,
    height: F<S>,
    along: F<S>,
    tendon_length: F<S>,
    f_t: F<S>,
    f_l: F<S>,
    f_p: F<S>,
}

#[inline(always)]
fn statics_lanes<S: Simd>(c: FiberConsts<S>, l_m: F<S>, l_mtu: F<S>) -> Statics<S> {
    let at_floor = l_m.is_nan() | l_m.le(c.l_min);
    let length = F::select(at_floor, c.l_min, l_m.min(c.l_max));
    let h = c.height;
    let along = (length * length - h * h).max(0.01 * length * length).sqrt();
    let tendon_length = l_mtu - along;
    let norm = length * c.inv_l_opt;
    let strain = (tendon_length - c.l_slack) * c.strain_scale;
    let zero = F::splat(l_m.s(), 0.0);
    // hyfydy::tendon_force, active_force_length, passive_force_length.
    let f_t = F::select(strain.gt(zero), strain * (CT1 * strain + CT2), zero);
    let x = norm - 1.0;
    let in_fl =
        norm.gt(F::splat(l_m.s(), hyfydy::FL_MIN)) & norm.lt(F::splat(l_m.s(), hyfydy::FL_MAX));
    let f_l = F::select(in_fl, x * x * (CL1 * x + CL2) + 1.0, zero);
    let f_p = F::select(
        norm.gt(F::splat(l_m.s(), 1.0)),
        x * x * (CP1 * x + CP2),
        zero,
    );
    Statics {
        at_floor,
        length,
        norm,
        height: h,
        along,
        tendon_length,
        f_t,
        f_l,
        f_p,
    }
}

/// m2012fast force balance F_T = F_max(a f_L f_V(v) + f_P + βv) cos α solved for v
/// (m2012.rs `solve`, curves.rs `solve_velocity`). Returns (v, active, passive) normalized.
#[inline(always)]
fn m2012_lanes<S: Simd>(st: &Statics<S>, beta: f64, a: F<S>) -> (F<S>, F<S>, F<S>) {
    let s = a.s();
    let zero = F::splat(s, 0.0);
    let r = st.f_t * (st.length / st.along) - st.f_p;
    let a_fl = a * st.f_l;
    // solve_velocity: three branches, one division and one square root between them.
    let am = a_fl.max_c(0.0);
    let c1 = r.le(F::splat(s, -beta));
    let c2 = !c1 & r.lt(am);
    // −1 < v < 0.
    let b = am * CV1 + beta * CV1 + r;
    let q = 4.0 * beta * CV1 * (am - r);
    // v ≥ 0.
    let d = r - am;
    let bb = am * FV_MAX + beta * CV2 - r;
    let root = F::select(c2, b * b + q, bb * bb + 4.0 * beta * CV2 * d).sqrt();
    let two_beta = F::splat(s, 2.0 * beta);
    let b_pos = b.ge(zero);
    let bb_pos = bb.gt(zero);
    let num2 = F::select(b_pos, -2.0 * CV1 * (am - r), b - root);
    let den2 = F::select(b_pos, b + root, two_beta);
    let num3 = F::select(bb_pos, 2.0 * CV2 * d, root - bb);
    let den3 = F::select(bb_pos, bb + root, two_beta);
    let num = F::select(c1, r, F::select(c2, num2, num3));
    let den = F::select(c1, F::splat(s, beta), F::select(c2, den2, den3));
    let v = num / den;
    let v = F::select(!c1 & !c2 & d.eq(zero), zero, v);
    // At the floor the fibre may only lengthen (m2012.rs).
    let clamp = st.at_floor & v.lt(zero);
    let v = F::select(clamp, zero, v);
    let active = F::select(clamp, a_fl, r - beta * v);
    (v, active, st.f_p + beta * v)
}

/// The scalar path, muscle by muscle, for tests and for benches against [`MuscleBatch::eval`].
pub fn eval_scalar(
    params: &[MuscleParams],
    cfg: &MuscleConfig,
    inp: &BatchInput,
    out: &mut [MuscleOutput],
) {
    for (i, p) in params.iter().enumerate() {
        out[i] = p.eval(cfg, &inp.state(i), inp.excitation[i], inp.l_mtu[i], 0.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Deterministic xorshift in [0, 1).
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
        fn range(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * self.next()
        }
    }

    /// 21 muscles (not a lane multiple): H0918's nine with varied rates and pennations.
    fn muscles() -> Vec<MuscleParams> {
        let base = [
            ("hamstrings", 2594.0, 0.0976, 0.319, 0.2025),
            ("bifemsh", 804.0, 0.1103, 0.095, 0.2147),
            ("glut_max", 1944.0, 0.1569, 0.111, 0.3822),
            ("iliopsoas", 2186.0, 0.1066, 0.152, 0.2496),
            ("rect_fem", 1169.0, 0.0759, 0.3449, 0.2426),
            ("vasti", 4530.0, 0.0993, 0.1231, 0.0785),
            ("gastroc", 2241.0, 0.051, 0.384, 0.1728),
            ("soleus", 3549.0, 0.044, 0.248, 0.4939),
            ("tib_ant", 1579.0, 0.0683, 0.243, 0.1676),
        ];
        let mut v = Vec::new();
        for k in 0..21 {
            let (name, f, lo, ls, pa) = base[k % 9];
            let mut p = MuscleParams::new(format!("{name}_{k}"), f, lo, ls, pa * (k % 3) as f64);
            p.activation_rate = 100.0 + 10.0 * k as f64;
            p.deactivation_rate = 25.0 + k as f64;
            p.max_contraction_velocity = 10.0 + (k % 4) as f64;
            if k % 5 == 4 {
                p.tendon_strain_at_fmax = 0.04;
            }
            if k % 3 == 1 {
                // Own OpenSim curves (the others take OpenSim's defaults).
                use crate::osim_curves::*;
                let fv = ForceVelocity {
                    concentric_curviness: 0.5,
                    max_eccentric_velocity_force_multiplier: 1.8,
                    ..ForceVelocity::default()
                };
                let fl = ActiveForceLength {
                    max_norm_active_fiber_length: 1.7,
                    ..ActiveForceLength::default()
                };
                p.opensim_curves = Some(Box::new(MillardCurves {
                    active_force_length: fl.curve().unwrap(),
                    force_velocity: fv.curve().unwrap(),
                    fiber_force_length: FiberForceLength::opensim_default().curve().unwrap(),
                    tendon_force_length: TendonForceLength::opensim_default().curve().unwrap(),
                }));
            }
            v.push(p);
        }
        v
    }

    fn same(a: f64, b: f64) -> bool {
        a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
    }

    /// Inputs over and beyond the physical ranges: slack and stretched tendons, fibres below
    /// the floor, above the ceiling and NaN, activations and excitations outside [0, 1].
    fn inputs(ms: &[MuscleParams], rng: &mut Rng) -> BatchInput {
        let mut inp = BatchInput::new(ms.len());
        for (i, p) in ms.iter().enumerate() {
            let lo = p.optimal_fiber_length;
            let l_mtu = p.tendon_slack_length + lo * rng.range(0.2, 1.6);
            inp.l_mtu[i] = l_mtu;
            inp.fiber_length[i] = match (rng.next() * 20.0) as u32 {
                0 => f64::NAN,
                1 => 0.1 * lo,
                2 => 12.0 * lo,
                _ => lo * rng.range(0.3, 1.9),
            };
            inp.activation[i] = match (rng.next() * 20.0) as u32 {
                0 => -0.2,
                1 => 1.3,
                2 => f64::NAN,
                _ => rng.range(0.001, 1.0),
            };
            inp.excitation[i] = rng.range(-0.5, 1.5);
            // The previous velocity: OpenSim Millard's first guess (inside and outside the
            // force–velocity curve's domain, and NaN).
            let v_max = p.max_contraction_velocity * lo;
            inp.fiber_velocity[i] = match (rng.next() * 20.0) as u32 {
                0 => f64::NAN,
                1 => 2.0 * v_max,
                _ => v_max * rng.range(-1.1, 1.1),
            };
        }
        inp
    }

    #[test]
    fn batch_matches_scalar_eval_bit_for_bit() {
        let ms = muscles();
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        let mut configs = Vec::new();
        for activation in [ActivationModel::Hyfydy, ActivationModel::OpenSim] {
            for model in [
                MuscleModel::M2012Fast { xi: 0.1 },
                MuscleModel::M2012Fast { xi: 1e-3 },
                MuscleModel::M2012Fast { xi: 1e-8 },
                MuscleModel::GH2010,
                MuscleModel::OpenSimMillard { beta: 0.1 },
                MuscleModel::OpenSimMillard { beta: 1e-3 },
            ] {
                for (min_excitation, max_excitation) in [(0.01, 1.0), (0.0, 0.8)] {
                    configs.push(MuscleConfig {
                        model,
                        activation,
                        min_excitation,
                        max_excitation,
                        ..MuscleConfig::default()
                    });
                }
            }
        }
        let mut branches = [0usize; 4];
        let archs = lanes::available_archs();
        println!("instruction sets: {archs:?}");
        for arch in archs {
            for cfg in &configs {
                let batch = MuscleBatch::with_arch(&ms, cfg, arch);
                let mut out = BatchOutput::new(ms.len());
                let mut want = vec![MuscleOutput::default(); ms.len()];
                let mut got = vec![MuscleOutput::default(); ms.len()];
                for _ in 0..300 {
                    let inp = inputs(&ms, &mut rng);
                    batch.eval(&ms, &inp, &mut out);
                    eval_scalar(&ms, cfg, &inp, &mut want);
                    // All at once (SIMD pennation), against one by one and the scalar model.
                    batch.write_outputs(&mut out, &mut got);
                    for (i, w) in want.iter().enumerate() {
                        let g = got[i];
                        assert!(same(g.pennation, out.output(i).pennation), "{arch:?} {i}");
                        let pairs = [
                            ("excitation", g.excitation, w.excitation),
                            ("activation", g.activation, w.activation),
                            ("activation_rate", g.activation_rate, w.activation_rate),
                            ("fiber_length", g.fiber_length, w.fiber_length),
                            (
                                "fiber_length_norm",
                                g.fiber_length_norm,
                                w.fiber_length_norm,
                            ),
                            ("fiber_velocity", g.fiber_velocity, w.fiber_velocity),
                            (
                                "fiber_velocity_norm",
                                g.fiber_velocity_norm,
                                w.fiber_velocity_norm,
                            ),
                            ("pennation", g.pennation, w.pennation),
                            ("tendon_length", g.tendon_length, w.tendon_length),
                            ("tendon_force", g.tendon_force, w.tendon_force),
                            (
                                "active_fiber_force",
                                g.active_fiber_force,
                                w.active_fiber_force,
                            ),
                            (
                                "passive_fiber_force",
                                g.passive_fiber_force,
                                w.passive_fiber_force,
                            ),
                            ("force_norm", g.force_norm, w.force_norm),
                        ];
                        for (k, a, b) in pairs {
                            assert!(
                                same(a, b),
                                "{arch:?} {cfg:?} muscle {i} {k}: batch {a:e} scalar {b:e} \
                                 (a {}, l_M {}, u {}, l_MTU {})",
                                inp.activation[i],
                                inp.fiber_length[i],
                                inp.excitation[i],
                                inp.l_mtu[i]
                            );
                        }
                        // Which velocity branch ran (all must be exercised).
                        let v = w.fiber_velocity_norm / ms[i].max_contraction_velocity;
                        let k = if v == 0.0 {
                            0
                        } else if v <= -1.0 {
                            1
                        } else if v < 0.0 {
                            2
                        } else {
                            3
                        };
                        branches[k] += 1;
                    }
                }
            }
        }
        println!("velocity branches (v = 0, v ≤ −1, −1 < v < 0, v > 0): {branches:?}");
        assert!(branches.iter().all(|&n| n > 100), "{branches:?}");
    }

    #[test]
    fn update_follows_parameter_changes() {
        // The OpenSim muscles' per-batch tables (shared curves, constants) too: muscle 3 takes
        // muscle 1's own curves and muscle 1 the defaults, so the shared sets are rebuilt.
        let opensim = MuscleConfig {
            model: MuscleModel::OpenSimMillard { beta: 0.1 },
            activation: ActivationModel::OpenSim,
            ..Default::default()
        };
        for cfg in [MuscleConfig::default(), opensim] {
            let mut ms = muscles();
            let mut batch = MuscleBatch::new(&ms, &cfg);
            ms[3].max_isometric_force *= 2.0;
            ms[3].pennation_angle = 0.3;
            ms[3].optimal_fiber_length *= 1.1;
            assert!(ms[1].opensim_curves.is_some() && ms[3].opensim_curves.is_none());
            ms[3].opensim_curves = ms[1].opensim_curves.take();
            batch.update(&ms, &cfg);
            let inp = inputs(&ms, &mut Rng(7));
            let mut out = BatchOutput::new(ms.len());
            let mut want = vec![MuscleOutput::default(); ms.len()];
            batch.eval(&ms, &inp, &mut out);
            eval_scalar(&ms, &cfg, &inp, &mut want);
            for i in 0..ms.len() {
                assert!(same(out.tendon_force[i], want[i].tendon_force), "{i}");
                assert!(same(out.pennation(i), want[i].pennation), "{i}");
            }
        }
    }
}
