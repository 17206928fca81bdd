//! SIMD lanes of f64 with arithmetic operators, over a `pulp` instruction set chosen at run
//! time (AVX-512 8 lanes, AVX2 4 lanes, or the 1-lane scalar fallback).
//!
//! Every operation is one IEEE-754 operation per lane (add, sub, mul, div, sqrt; no fused
//! multiply-add, no reassociation), so a kernel written with these types gives, lane by lane,
//! the bits of the same expression evaluated in scalar `f64`. Branches become [`F::select`];
//! `min`/`max` reproduce what `f64::min`/`f64::max` compile to on x86-64 (the non-NaN operand
//! wins; see [`F::max`] for ties between +0 and −0).

use pulp::Simd;
use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

/// Most lanes any instruction set here uses (AVX-512: 8 × f64). Batch arrays are padded to a
/// multiple of it so every chunk is full.
pub const MAX_LANES: usize = 8;

/// Rounds `n` up to a multiple of [`MAX_LANES`].
#[inline]
pub const fn padded(n: usize) -> usize {
    n.div_ceil(MAX_LANES) * MAX_LANES
}

/// One SIMD register of f64 lanes (the `pulp` token is zero-sized).
#[derive(Clone, Copy, Debug)]
pub struct F<S: Simd> {
    s: S,
    v: S::f64s,
}

/// A lane mask.
#[derive(Clone, Copy, Debug)]
pub struct M<S: Simd> {
    s: S,
    m: S::m64s,
}

impl<S: Simd> F<S> {
    /// All lanes equal to `x`.
    #[inline(always)]
    pub fn splat(s: S, x: f64) -> Self {
        F {
            s,
            v: s.splat_f64s(x),
        }
    }
    /// Wraps a register.
    #[inline(always)]
    pub fn new(s: S, v: S::f64s) -> Self {
        F { s, v }
    }
    /// The register.
    #[inline(always)]
    pub fn get(self) -> S::f64s {
        self.v
    }
    /// The instruction-set token.
    #[inline(always)]
    pub fn s(self) -> S {
        self.s
    }
    /// √x per lane (correctly rounded, as `f64::sqrt`).
    #[inline(always)]
    pub fn sqrt(self) -> Self {
        F {
            s: self.s,
            v: self.s.sqrt_f64s(self.v),
        }
    }
    /// `if m { a } else { b }` per lane.
    #[inline(always)]
    pub fn select(m: M<S>, a: Self, b: Self) -> Self {
        F {
            s: a.s,
            v: a.s.select_f64s(m.m, a.v, b.v),
        }
    }
    /// `self < o` (false where either is NaN).
    #[inline(always)]
    pub fn lt(self, o: Self) -> M<S> {
        M {
            s: self.s,
            m: self.s.less_than_f64s(self.v, o.v),
        }
    }
    /// `self <= o`.
    #[inline(always)]
    pub fn le(self, o: Self) -> M<S> {
        M {
            s: self.s,
            m: self.s.less_than_or_equal_f64s(self.v, o.v),
        }
    }
    /// `self > o`.
    #[inline(always)]
    pub fn gt(self, o: Self) -> M<S> {
        o.lt(self)
    }
    /// `self >= o`.
    #[inline(always)]
    pub fn ge(self, o: Self) -> M<S> {
        o.le(self)
    }
    /// `self == o` (false for NaN).
    #[inline(always)]
    pub fn eq(self, o: Self) -> M<S> {
        M {
            s: self.s,
            m: self.s.equal_f64s(self.v, o.v),
        }
    }
    /// Lanes that are NaN.
    #[inline(always)]
    pub fn is_nan(self) -> M<S> {
        !self.eq(self)
    }
    /// `f64::max(self, o)` for a general `o`: NaN loses; on a tie (+0 vs −0) `self` is kept,
    /// as LLVM lowers `maxnum` on x86-64 when neither operand is known to be a number.
    #[inline(always)]
    pub fn max(self, o: Self) -> Self {
        F::select(self.is_nan(), o, F::select(o.gt(self), o, self))
    }
    /// `f64::min(self, o)` for a general `o` (see [`F::max`]).
    #[inline(always)]
    pub fn min(self, o: Self) -> Self {
        F::select(self.is_nan(), o, F::select(o.lt(self), o, self))
    }
    /// `f64::max(self, c)` for a constant `c` that is not NaN: on a tie `c` is returned, as LLVM
    /// lowers `maxnum` against a known number.
    #[inline(always)]
    pub fn max_c(self, c: f64) -> Self {
        let c = F::splat(self.s, c);
        F::select(self.gt(c), self, c)
    }
    /// `f64::min(self, c)` for a constant `c` that is not NaN (see [`F::max_c`]).
    #[inline(always)]
    pub fn min_c(self, c: f64) -> Self {
        let c = F::splat(self.s, c);
        F::select(self.lt(c), self, c)
    }
}

macro_rules! binop {
    ($tr:ident, $f:ident, $simd:ident) => {
        impl<S: Simd> $tr for F<S> {
            type Output = F<S>;
            #[inline(always)]
            fn $f(self, o: F<S>) -> F<S> {
                F {
                    s: self.s,
                    v: self.s.$simd(self.v, o.v),
                }
            }
        }
        impl<S: Simd> $tr<f64> for F<S> {
            type Output = F<S>;
            #[inline(always)]
            fn $f(self, o: f64) -> F<S> {
                F {
                    s: self.s,
                    v: self.s.$simd(self.v, self.s.splat_f64s(o)),
                }
            }
        }
        impl<S: Simd> $tr<F<S>> for f64 {
            type Output = F<S>;
            #[inline(always)]
            fn $f(self, o: F<S>) -> F<S> {
                F {
                    s: o.s,
                    v: o.s.$simd(o.s.splat_f64s(self), o.v),
                }
            }
        }
    };
}
binop!(Add, add, add_f64s);
binop!(Sub, sub, sub_f64s);
binop!(Mul, mul, mul_f64s);
binop!(Div, div, div_f64s);

impl<S: Simd> Neg for F<S> {
    type Output = F<S>;
    #[inline(always)]
    fn neg(self) -> F<S> {
        F {
            s: self.s,
            v: self.s.neg_f64s(self.v),
        }
    }
}

impl<S: Simd> BitAnd for M<S> {
    type Output = M<S>;
    #[inline(always)]
    fn bitand(self, o: M<S>) -> M<S> {
        M {
            s: self.s,
            m: self.s.and_m64s(self.m, o.m),
        }
    }
}

impl<S: Simd> BitOr for M<S> {
    type Output = M<S>;
    #[inline(always)]
    fn bitor(self, o: M<S>) -> M<S> {
        M {
            s: self.s,
            m: self.s.or_m64s(self.m, o.m),
        }
    }
}

impl<S: Simd> M<S> {
    /// Whether any lane is true.
    #[inline(always)]
    pub fn any(self) -> bool {
        self.s.first_true_m64s(self.m) < S::F64_LANES
    }
}

impl<S: Simd> Not for M<S> {
    type Output = M<S>;
    #[inline(always)]
    fn not(self) -> M<S> {
        M {
            s: self.s,
            m: self.s.not_m64s(self.m),
        }
    }
}

/// (sin x, cos x) per lane, within 1 ulp of the correctly rounded result for |x| ≤ 2^19·π/2
/// (larger or non-finite lanes: see [`sincos`], which routes such calls to libm).
///
/// fdlibm's method (Sun Microsystems, 1993: "Permission to use, copy, modify, and distribute
/// this software is freely granted, provided that this notice is preserved"): x − kπ/2 with
/// π/2 in three pieces (k·pio2_1 exact for |k| < 2^20), then the minimax kernels
/// `__kernel_sin`/`__kernel_cos` on [−π/4, π/4] with the reduction's tail, and the quadrant k mod 4.
#[inline(always)]
#[allow(clippy::excessive_precision)] // fdlibm's constants, digit for digit as published
pub fn sincos_reduced<S: Simd>(x: F<S>) -> (F<S>, F<S>) {
    // fdlibm's invpio2 (6.36619772367581382433e-01) is this constant to the bit.
    const INVPIO2: f64 = std::f64::consts::FRAC_2_PI;
    const PIO2_1: f64 = 1.570_796_326_734_125_614_17e+00;
    const PIO2_2: f64 = 6.077_100_506_303_965_976_60e-11;
    const PIO2_2T: f64 = 2.022_266_248_795_950_631_54e-21;
    // 1.5·2^52: adding it rounds to an integer and leaves k mod 2^51 in the low mantissa bits.
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    const S1: f64 = -1.666_666_666_666_663_243_48e-01;
    const S2: f64 = 8.333_333_333_322_489_461_24e-03;
    const S3: f64 = -1.984_126_982_985_794_931_34e-04;
    const S4: f64 = 2.755_731_370_707_006_767_89e-06;
    const S5: f64 = -2.505_076_025_340_686_341_95e-08;
    const S6: f64 = 1.589_690_995_211_550_102_21e-10;
    const C1: f64 = 4.166_666_666_666_660_190_37e-02;
    const C2: f64 = -1.388_888_888_887_410_957_49e-03;
    const C3: f64 = 2.480_158_728_947_672_941_78e-05;
    const C4: f64 = -2.755_731_435_139_066_330_35e-07;
    const C5: f64 = 2.087_572_321_298_174_827_90e-09;
    const C6: f64 = -1.135_964_755_778_819_482_65e-11;
    let s = x.s();
    let t = x * INVPIO2 + MAGIC;
    let k = t - MAGIC;
    let quadrant = s.and_u64s(s.transmute_u64s_f64s(t.get()), s.splat_u64s(3));
    // r + y = x − kπ/2 (e_rem_pio2.c, medium case).
    let r0 = x - k * PIO2_1;
    let w0 = k * PIO2_2;
    let r = r0 - w0;
    let w = k * PIO2_2T - ((r0 - r) - w0);
    let hi = r - w;
    let y = (r - hi) - w;
    // __kernel_sin(hi, y, 1) and __kernel_cos(hi, y).
    let z = hi * hi;
    let v = z * hi;
    let rs = S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)));
    let sin = hi - ((z * (0.5 * y - v * rs) - y) - v * S1);
    let rc = z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))));
    let hz = 0.5 * z;
    let one_m = 1.0 - hz;
    let cos = one_m + (((1.0 - one_m) - hz) + (z * rc - hi * y));
    // Quadrant: 1 → (c, −s), 2 → (−s, −c), 3 → (−c, s).
    let is = |q: u64| M {
        s,
        m: s.equal_u64s(quadrant, s.splat_u64s(q)),
    };
    let odd = is(1) | is(3);
    let (sn, cs) = (F::select(odd, cos, sin), F::select(odd, sin, cos));
    let sn = F::select(is(2) | is(3), -sn, sn);
    let cs = F::select(is(1) | is(2), -cs, cs);
    (sn, cs)
}

/// atan x per lane, within 1 ulp of the correctly rounded result, for every x (±0, ±∞ and NaN
/// as libm). fdlibm's `s_atan.c` (Sun Microsystems, 1993, the notice above) with its branches
/// as lane selects: the argument reduced to |t| < 0.4375 about atan(0), atan(1/2), atan(1),
/// atan(3/2) or π/2 (one division for all lanes), then the odd minimax polynomial of degree 23.
#[inline(always)]
#[allow(clippy::excessive_precision)] // fdlibm's constants, digit for digit as published
pub fn atan_lanes<S: Simd>(x: F<S>) -> F<S> {
    const ATANHI: [f64; 4] = [
        4.63647609000806093515e-01,  // atan(0.5)hi
        std::f64::consts::FRAC_PI_4, // atan(1.0)hi: fdlibm's 7.85398163397448278999e-01
        9.82793723247329054082e-01,  // atan(1.5)hi
        std::f64::consts::FRAC_PI_2, // atan(inf)hi: fdlibm's 1.57079632679489655800e+00
    ];
    const ATANLO: [f64; 4] = [
        2.26987774529616870924e-17,
        3.06161699786838301793e-17,
        1.39033110312309984516e-17,
        6.12323399573676603587e-17,
    ];
    const AT: [f64; 11] = [
        3.33333333333329318027e-01,
        -1.99999999998764832476e-01,
        1.42857142725034663711e-01,
        -1.11111104054623557880e-01,
        9.09088713343650656196e-02,
        -7.69187620504482999495e-02,
        6.66107313738753120669e-02,
        -5.83357013379057348645e-02,
        4.97687799461593236017e-02,
        -3.65315727442169155270e-02,
        1.62858201153657823623e-02,
    ];
    let s = x.s();
    let c = |v: f64| F::splat(s, v);
    let sel = F::select;
    let neg = x.lt(c(0.0));
    let ax = sel(neg, -x, x);
    // fdlibm's high-word thresholds (their low words are 0, so `<` on |x| is the same test).
    let (m0, m1, m2, m3) = (
        ax.lt(c(0.4375)),
        ax.lt(c(0.6875)),
        ax.lt(c(1.1875)),
        ax.lt(c(2.4375)),
    );
    let num = sel(
        m0,
        x,
        sel(
            m1,
            2.0 * ax - 1.0,
            sel(m2, ax - 1.0, sel(m3, ax - 1.5, c(-1.0))),
        ),
    );
    let den = sel(
        m0,
        c(1.0),
        sel(m1, 2.0 + ax, sel(m2, ax + 1.0, sel(m3, 1.0 + 1.5 * ax, ax))),
    );
    let t = num / den;
    let z = t * t;
    let w = z * z;
    let s1 = z * (AT[0] + w * (AT[2] + w * (AT[4] + w * (AT[6] + w * (AT[8] + w * AT[10])))));
    let s2 = w * (AT[1] + w * (AT[3] + w * (AT[5] + w * (AT[7] + w * AT[9]))));
    let small = t - t * (s1 + s2);
    let pick = |v: [f64; 4]| sel(m1, c(v[0]), sel(m2, c(v[1]), sel(m3, c(v[2]), c(v[3]))));
    let r = pick(ATANHI) - ((t * (s1 + s2) - pick(ATANLO)) - t);
    let r = sel(m0, small, sel(neg, -r, r));
    // |x| < 2^-29: x itself; |x| ≥ 2^66 (or ∞): ±(atanhi[3] + atanlo[3]); NaN: x + x.
    let r = sel(ax.lt(c(1.862645149230957e-9)), x, r);
    let inf = c(ATANHI[3] + ATANLO[3]);
    let r = sel(ax.ge(c(7.378697629483821e19)), sel(neg, -inf, inf), r);
    sel(x.is_nan(), x + x, r)
}

/// atan of one value by [`atan_lanes`] on one scalar lane (the same bits as its SIMD lanes).
#[inline]
pub fn atan1(x: f64) -> f64 {
    atan_lanes(F::splat(pulp::Scalar, x)).get()
}

/// Largest |x| [`sincos_reduced`] takes (k·pio2_1 exact).
pub const SINCOS_MAX: f64 = 823_549.656_254_7; // 2^19·π/2

/// sin and cos of every `x` into `sin`, `cos` (equal lengths, a multiple of [`MAX_LANES`]) on
/// `arch`; within 1 ulp (see [`sincos_reduced`]); calls holding a lane beyond ±[`SINCOS_MAX`] or
/// non-finite use libm for all lanes.
pub fn sincos(arch: pulp::Arch, x: &[f64], sin: &mut [f64], cos: &mut [f64]) {
    if !x.iter().all(|v| v.abs() <= SINCOS_MAX) {
        for ((x, s), c) in x.iter().zip(sin.iter_mut()).zip(cos.iter_mut()) {
            (*s, *c) = x.sin_cos();
        }
        return;
    }
    struct Op<'a>(&'a [f64], &'a mut [f64], &'a mut [f64]);
    impl pulp::WithSimd for Op<'_> {
        type Output = ();
        #[inline(always)]
        fn with_simd<S: Simd>(self, s: S) {
            let (x, sn, cs) = (
                chunks::<S>(self.0),
                chunks_mut::<S>(self.1),
                chunks_mut::<S>(self.2),
            );
            for ((x, sn), cs) in x.iter().zip(sn.iter_mut()).zip(cs.iter_mut()) {
                let (a, b) = sincos_reduced(F::new(s, *x));
                (*sn, *cs) = (a.get(), b.get());
            }
        }
    }
    arch.dispatch(Op(x, sin, cos));
}

/// (sin x, cos x) of one value: [`sincos_reduced`] on one scalar lane, the same bits as each
/// lane of [`sincos`] (libm beyond ±[`SINCOS_MAX`] or non-finite, as there). Deterministic on
/// every machine (libm's last bit may differ between libm versions), and without the
/// rounding-mode save and restore glibc's `sincos` does on every call (issue 15: 6 % of the
/// control loop's time went to it, in the Wang 2012 rate).
#[inline]
pub fn sincos1(x: f64) -> (f64, f64) {
    if x.abs() <= SINCOS_MAX {
        let (s, c) = sincos_reduced(F::splat(pulp::Scalar, x));
        (s.get(), c.get())
    } else {
        x.sin_cos()
    }
}

/// `x` as lane chunks (`x.len()` a multiple of the lane count; a remainder is left out).
#[inline(always)]
pub fn chunks<S: Simd>(x: &[f64]) -> &[S::f64s] {
    S::as_simd_f64s(x).0
}

/// `x` as mutable lane chunks.
#[inline(always)]
pub fn chunks_mut<S: Simd>(x: &mut [f64]) -> &mut [S::f64s] {
    S::as_mut_simd_f64s(x).0
}

/// The instruction set batch code uses: the best this CPU has, or the one named by the
/// environment variable `CPG_WALK_SIMD` (`avx512`, `avx2` or `scalar`; for benchmarks), decided
/// once per process. Results are bit-identical on all of them.
pub fn best_arch() -> pulp::Arch {
    static ARCH: std::sync::OnceLock<pulp::Arch> = std::sync::OnceLock::new();
    *ARCH.get_or_init(|| {
        let all = available_archs();
        let want = std::env::var("CPG_WALK_SIMD").unwrap_or_default();
        let pick = |name: &str| {
            all.iter()
                .find(|a| format!("{a:?}").starts_with(name))
                .copied()
        };
        match want.as_str() {
            "scalar" => pick("Scalar"),
            "avx2" => pick("V3"),
            "avx512" => pick("V4"),
            _ => None,
        }
        .unwrap_or_else(pulp::Arch::new)
    })
}

/// The instruction set for short, latency-bound work (a handful of values on a dependency
/// chain, such as the seven link angles): AVX2 where [`best_arch`] is AVX-512 (measured faster
/// there: shorter latencies of the 256-bit divide, square root and compare-to-mask), else
/// [`best_arch`].
pub fn short_arch() -> pulp::Arch {
    match best_arch() {
        #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
        pulp::Arch::V4(_) => pulp::x86::V3::try_new().map_or_else(best_arch, pulp::Arch::V3),
        a => a,
    }
}

/// Every instruction set this CPU runs: the scalar fallback, AVX2 and AVX-512 where present.
pub fn available_archs() -> Vec<pulp::Arch> {
    let mut v = vec![pulp::Arch::Scalar];
    #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
    {
        if let Some(s) = pulp::x86::V3::try_new() {
            v.push(pulp::Arch::V3(s));
        }
        if let Some(s) = pulp::x86::V4::try_new() {
            v.push(pulp::Arch::V4(s));
        }
    }
    #[cfg(not(any(target_arch = "x86", target_arch = "x86_64")))]
    v.push(pulp::Arch::new());
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs `f` on every instruction set this machine has, plus the scalar fallback.
    fn each_arch(f: impl Fn(pulp::Arch)) {
        for a in available_archs() {
            f(a);
        }
    }

    struct MinMax<'a>(&'a [f64], &'a [f64], &'a mut [f64]);
    impl pulp::WithSimd for MinMax<'_> {
        type Output = ();
        #[inline(always)]
        fn with_simd<S: Simd>(self, s: S) {
            let n = self.0.len() / S::F64_LANES;
            let (a, b) = (chunks::<S>(self.0), chunks::<S>(self.1));
            let out = chunks_mut::<S>(self.2);
            for i in 0..n {
                let (a, b) = (F::new(s, a[i]), F::new(s, b[i]));
                out[i] = a.max(b).get();
                out[n + i] = a.min(b).get();
                out[2 * n + i] = a.max_c(0.5).get();
                out[3 * n + i] = a.min_c(0.5).get();
            }
        }
    }

    #[test]
    fn atan_within_an_ulp_of_libm_and_the_same_on_every_arch() {
        struct Op<'a>(&'a [f64], &'a mut [f64]);
        impl pulp::WithSimd for Op<'_> {
            type Output = ();
            #[inline(always)]
            fn with_simd<S: Simd>(self, s: S) {
                for (x, y) in chunks::<S>(self.0).iter().zip(chunks_mut::<S>(self.1)) {
                    *y = atan_lanes(F::new(s, *x)).get();
                }
            }
        }
        let mut x = vec![
            0.0, -0.0, 1e-300, -3e-10, 0.4375, 0.6875, 1.1875, 2.4375, 1.0, -1.0,
        ];
        x.extend([
            7.378697629483821e19,
            -1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ]);
        let mut st = 0x9e37_79b9_7f4a_7c15u64;
        for i in 0..40_000 {
            st ^= st << 13;
            st ^= st >> 7;
            st ^= st << 17;
            let u = (st >> 11) as f64 / (1u64 << 53) as f64;
            let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
            x.push(
                sign * match i % 4 {
                    0 => 3.0 * u, // the reductions' ranges
                    1 => 10f64.powf(12.0 * u - 6.0),
                    2 => 0.4375 * (1.0 + 1e-12 * (u - 0.5)), // at the thresholds
                    _ => 2.4375 * (1.0 + 1e-12 * (u - 0.5)),
                },
            );
        }
        x.truncate(x.len() / MAX_LANES * MAX_LANES);
        let scalar: Vec<f64> = x.iter().map(|&v| atan1(v)).collect();
        for (&v, &got) in x.iter().zip(&scalar) {
            let want = v.atan();
            let ulp = f64::EPSILON * want.abs().max(f64::MIN_POSITIVE);
            assert!(
                (got - want).abs() <= ulp,
                "atan({v:e}) = {got:e}, libm {want:e}"
            );
            assert_eq!(
                got.is_sign_negative(),
                want.is_sign_negative(),
                "atan({v:e})"
            );
        }
        assert!(atan1(f64::NAN).is_nan());
        // fdlibm's atanhi[1] and atanhi[3], digit for digit, are these constants to the bit.
        #[allow(clippy::excessive_precision, clippy::approx_constant)]
        let (pi4, pi2) = (7.85398163397448278999e-01f64, 1.57079632679489655800e+00f64);
        assert_eq!(pi4.to_bits(), std::f64::consts::FRAC_PI_4.to_bits());
        assert_eq!(pi2.to_bits(), std::f64::consts::FRAC_PI_2.to_bits());
        each_arch(|arch| {
            let mut y = vec![0.0; x.len()];
            arch.dispatch(Op(&x, &mut y));
            for i in 0..x.len() {
                assert_eq!(
                    y[i].to_bits(),
                    scalar[i].to_bits(),
                    "{arch:?} atan({:e})",
                    x[i]
                );
            }
        });
    }

    #[test]
    fn sincos1_is_every_lane_of_sincos() {
        let x: Vec<f64> = (0..64).map(|i| (i as f64 - 20.0) * 0.3711).collect();
        for arch in available_archs() {
            let (mut sn, mut cs) = (vec![0.0; x.len()], vec![0.0; x.len()]);
            sincos(arch, &x, &mut sn, &mut cs);
            for i in 0..x.len() {
                let (s1, c1) = sincos1(x[i]);
                assert_eq!(
                    (s1.to_bits(), c1.to_bits()),
                    (sn[i].to_bits(), cs[i].to_bits())
                );
            }
        }
        // Beyond the reduction's range and non-finite: libm, as `sincos`.
        assert_eq!(sincos1(1e7).0.to_bits(), 1e7f64.sin().to_bits());
        assert!(sincos1(f64::NAN).0.is_nan() && sincos1(f64::INFINITY).1.is_nan());
    }

    #[test]
    fn sincos_within_an_ulp_of_libm() {
        let mut x = Vec::new();
        let mut st = 0x2545_f491_4f6c_dd1du64;
        for i in 0..40_000 {
            st ^= st << 13;
            st ^= st >> 7;
            st ^= st << 17;
            let u = (st >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
            x.push(match i % 4 {
                0 => 8.0 * u,
                1 => 2e3 * u,
                2 => 1.6e6 * u, // up to SINCOS_MAX
                // Near multiples of π/2, where the reduction cancels.
                _ => (i / 4 % 2000) as f64 * std::f64::consts::FRAC_PI_2 * (1.0 + 1e-15 * u),
            });
        }
        x.truncate(x.len() / MAX_LANES * MAX_LANES);
        for arch in available_archs() {
            let (mut sn, mut cs) = (vec![0.0; x.len()], vec![0.0; x.len()]);
            sincos(arch, &x, &mut sn, &mut cs);
            let mut worst = 0.0f64;
            for i in 0..x.len() {
                let (ws, wc) = x[i].sin_cos();
                for (got, want) in [(sn[i], ws), (cs[i], wc)] {
                    // Error in units of the last place of the larger of |want| and 2^-20.
                    let ulp = f64::EPSILON * want.abs().max(1.0 / 1048576.0);
                    let e = (got - want).abs() / ulp;
                    worst = worst.max(e);
                    assert!(
                        e <= 1.0,
                        "{arch:?}: x = {:e}: {got:e} vs libm {want:e} ({e} ulp)",
                        x[i]
                    );
                }
            }
            println!("{arch:?}: worst {worst:.3} ulp against libm");
        }
        // Beyond the range and non-finite: libm's values.
        let mut big = vec![1e7; MAX_LANES];
        big[3] = f64::NAN;
        let (mut sn, mut cs) = (vec![0.0; MAX_LANES], vec![0.0; MAX_LANES]);
        sincos(pulp::Arch::new(), &big, &mut sn, &mut cs);
        assert_eq!(sn[0], 1e7f64.sin());
        assert!(sn[3].is_nan() && cs[3].is_nan());
    }

    #[test]
    fn min_max_follow_f64_for_numbers_and_nan() {
        let vals = [
            -1.0,
            0.5,
            2.0,
            f64::NAN,
            f64::INFINITY,
            -3.0,
            0.25,
            f64::NAN,
        ];
        let mut a = Vec::new();
        let mut b = Vec::new();
        for &x in &vals {
            for &y in &vals {
                a.push(x);
                b.push(y);
            }
        }
        let n = a.len();
        each_arch(|arch| {
            let mut out = vec![0.0; 4 * n];
            arch.dispatch(MinMax(&a, &b, &mut out));
            for i in 0..n {
                let want = [a[i].max(b[i]), a[i].min(b[i]), a[i].max(0.5), a[i].min(0.5)];
                for (k, w) in want.iter().enumerate() {
                    let got = out[k * n + i];
                    assert!(
                        got.to_bits() == w.to_bits() || (got.is_nan() && w.is_nan()),
                        "{arch:?} op {k}: {} {} → {got}, want {w}",
                        a[i],
                        b[i]
                    );
                }
            }
        });
    }
}
