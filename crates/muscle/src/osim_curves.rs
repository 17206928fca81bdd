//! OpenSim's muscle curves: `SmoothSegmentedFunction`s of quintic Bézier segments, built from
//! each curve object's properties as OpenSim builds them.
//!
//! Sources (opensim-core 4.6): `OpenSim/Common/SmoothSegmentedFunctionFactory.cpp`
//! (`createFiberActiveForceLengthCurve`, `createFiberForceVelocityCurve`,
//! `createFiberForceLengthCurve`, `createTendonForceLengthCurve`, `scaleCurviness`),
//! `SegmentedQuinticBezierToolkit.cpp` (`calcQuinticBezierCornerControlPoints`, `calcU`,
//! `calcIndex`, the Bernstein polynomials), `SmoothSegmentedFunction.cpp`
//! (`calcSelectedDerivatives`: linear extrapolation outside [x0, x1]), and the defaults in
//! `ActiveForceLengthCurve.cpp`, `ForceVelocityCurve.cpp`, `FiberForceLengthCurve.cpp`
//! (absent stiffness/curviness: k_iso = 2/(e1−e0), k_low = 0.2, curviness 0.75) and
//! `TendonForceLengthCurve.cpp` (absent: k_iso = 1.375/e0, f_toe = 2/3, curviness 0.5).
//!
//! OpenSim inverts x(u) by Newton iteration from a spline guess to |x(u) − x| ≤ 100 ε;
//! here a bracketed Newton iteration (bisection where Newton leaves the bracket) reaches the
//! same tolerance, so values agree to rounding.

use std::ops::{Add, Mul};

/// Most Bézier segments of one curve (the active force–length curve has 5).
pub const MAX_SEGMENTS: usize = 5;

/// OpenSim's `UTOL`: the x tolerance of the u(x) inversion.
const UTOL: f64 = f64::EPSILON * 1e2;

/// Intervals of each segment's table of u(x) (the inversion's first guess).
const GUESS_INTERVALS: usize = 32;

/// A curve parameter that OpenSim rejects: the property's name and why.
#[derive(Clone, Debug, PartialEq)]
pub struct CurveError {
    /// Property name as written in the `.osim` file.
    pub field: &'static str,
    pub msg: String,
}

fn bad(field: &'static str, msg: impl Into<String>) -> CurveError {
    CurveError {
        field,
        msg: msg.into(),
    }
}

/// A smooth segmented function y(x): quintic Bézier segments on [x0, x1], straight lines
/// outside.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SmoothSegmented {
    /// Control points' x per segment [-].
    pub px: [[f64; 6]; MAX_SEGMENTS],
    /// Control points' y per segment [-].
    pub py: [[f64; 6]; MAX_SEGMENTS],
    /// Number of segments in use.
    pub n: usize,
    /// Domain start and end [-].
    pub x0: f64,
    pub x1: f64,
    /// Values and slopes at the ends (for extrapolation).
    pub y0: f64,
    pub y1: f64,
    pub dydx0: f64,
    pub dydx1: f64,
    /// Per segment, u and du/dx [1/-] at `GUESS_INTERVALS` + 1 evenly spaced x from the
    /// segment's start to its end: a cubic Hermite guess of u(x) for the Newton inversion, as
    /// OpenSim's `SmoothSegmentedFunction` guesses u with its spline `_arraySplineUX`
    /// (`SegmentedQuinticBezierToolkit::calcU`); Newton then ends at the same tolerance.
    guess: [[[f64; 2]; GUESS_INTERVALS + 1]; MAX_SEGMENTS],
    /// Per segment, x(u) and y(u) in the power basis (Horner's rule: 10 operations, where
    /// the Bernstein form costs 25): coefficients of u⁰ … u⁵.
    cx: [[f64; 6]; MAX_SEGMENTS],
    cy: [[f64; 6]; MAX_SEGMENTS],
}

/// Power-basis coefficients of the quintic Bézier polynomial with control values `p`:
/// c_j = C(5, j) Σ_k C(j, k) (−1)^(j−k) p_k.
fn power_basis(p: &[f64; 6]) -> [f64; 6] {
    [
        p[0],
        5.0 * (p[1] - p[0]),
        10.0 * (p[0] - 2.0 * p[1] + p[2]),
        10.0 * (3.0 * (p[1] - p[2]) + p[3] - p[0]),
        5.0 * (p[0] - 4.0 * p[1] + 6.0 * p[2] - 4.0 * p[3] + p[4]),
        p[5] - p[0] + 5.0 * (p[1] - p[4]) + 10.0 * (p[3] - p[2]),
    ]
}

/// The polynomial with power-basis coefficients `c` at u (Horner's rule), for f64 and for
/// SIMD lanes alike (the same operations, so the lanes' solves keep the scalar bits).
#[inline(always)]
fn horner<T: Copy + Add<Output = T> + Mul<Output = T>>(u: T, c: &[T; 6]) -> T {
    c[0] + u * (c[1] + u * (c[2] + u * (c[3] + u * (c[4] + u * c[5]))))
}

/// Its derivative d/du.
#[inline(always)]
fn horner_du<T: Copy + Add<Output = T> + Mul<Output = T>>(u: T, c: &[T; 6]) -> T
where
    f64: Mul<T, Output = T>,
{
    c[1] + u * (2.0 * c[2] + u * (3.0 * c[3] + u * (4.0 * c[4] + u * (5.0 * c[5]))))
}

/// Most Newton iterations of one solve (u(x) inversion or damped equilibrium).
const MAX_ITERATIONS: usize = 100;

/// An iterative solve, one iteration per [`Iterate::step`]: false once it has converged.
pub(crate) trait Iterate {
    fn step(&mut self) -> bool;

    /// Iterates to the end, alone (as the lanes' solves do, with the same bits).
    #[inline]
    fn finish(&mut self) {
        for _ in 0..MAX_ITERATIONS {
            if !self.step() {
                break;
            }
        }
    }
}

/// Damped equilibria per pass of [`DampedLanes::run`] (one muscle chunk).
pub(crate) const DAMPED_BATCH: usize = 32;

/// Inversions per pass of [`InversionLanes::run`]: f_L, f_PE and f_SE of a muscle chunk.
const INVERSIONS: usize = 3 * DAMPED_BATCH;

/// u(x) inversions run together in SIMD lanes (`lanes`: the same IEEE operations per lane,
/// each branch a lane select, a lane that has stopped kept as it is), bit for bit as
/// [`Iterate::finish`] would: the inversions of all muscles are independent, the lanes do up
/// to 8 at the cost of one. Structure of arrays, kept between evaluations: a stack array per
/// call had to be zeroed on every call (5 % of an evaluation).
#[derive(Clone, Debug)]
pub(crate) struct InversionLanes {
    n: usize,
    /// 1 where live [-], x, the iterate u, x(u)'s power-basis coefficients.
    live: [f64; INVERSIONS],
    x: [f64; INVERSIONS],
    u: [f64; INVERSIONS],
    c: [[f64; INVERSIONS]; 6],
}

impl Default for InversionLanes {
    fn default() -> Self {
        let z = [0.0; INVERSIONS];
        InversionLanes {
            n: 0,
            live: z,
            x: z,
            u: z,
            c: [z; 6],
        }
    }
}

impl InversionLanes {
    /// Starts a new list of inversions.
    #[inline]
    pub(crate) fn clear(&mut self) {
        self.n = 0;
    }

    /// Adds `q`; returns its index.
    #[inline]
    pub(crate) fn push(&mut self, q: &Inversion) -> usize {
        let k = self.n;
        assert!(k < INVERSIONS, "more than {INVERSIONS} inversions");
        let p = &q.c.cx[q.i];
        (self.live[k], self.x[k], self.u[k]) = (1.0, q.x, q.u);
        for (j, c) in self.c.iter_mut().enumerate() {
            c[k] = p[j];
        }
        self.n = k + 1;
        k
    }

    /// Runs every inversion to its end; the padding lanes start stopped.
    pub(crate) fn run(&mut self, arch: pulp::Arch) {
        let (n, np) = (self.n, lanes::padded(self.n));
        for k in n..np {
            (self.live[k], self.x[k], self.u[k]) = (0.0, 0.0, 0.0);
        }
        arch.dispatch(&mut *self);
    }

    /// The final iterate u of inversion `k` [-].
    #[inline]
    pub(crate) fn u(&self, k: usize) -> f64 {
        self.u[k]
    }
}

impl pulp::WithSimd for &mut InversionLanes {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, s: S) {
        use lanes::F;
        let np = lanes::padded(self.n);
        let us = lanes::chunks_mut::<S>(&mut self.u[..np]);
        let (zero, tol) = (F::splat(s, 0.0), F::splat(s, UTOL));
        for (k, uk) in us.iter_mut().enumerate() {
            let p = ld6(s, &self.c, k);
            let x = ld_lanes(s, &self.x, k);
            let mut live = ld_lanes(s, &self.live, k).gt(zero);
            let mut u = F::new(s, *uk);
            let (mut lo, mut hi) = (zero, F::splat(s, 1.0));
            for _ in 0..MAX_ITERATIONS {
                if !live.any() {
                    break;
                }
                // `Inversion::step`, lane by lane.
                let r = horner(u, &p) - x;
                // |r| ≤ UTOL (false for NaN, as `abs() <=`).
                let on = live & !(r.le(tol) & r.ge(-tol));
                let up = r.gt(zero);
                hi = F::select(on & up, u, hi);
                lo = F::select(on & !up, u, lo);
                let df = horner_du(u, &p);
                let next = F::select(df.eq(zero), F::splat(s, f64::NAN), u - r / df);
                let next = F::select(next.gt(lo) & next.lt(hi), next, 0.5 * (lo + hi));
                live = on & !next.eq(u);
                u = F::select(live, next, u);
            }
            *uk = u.get();
        }
    }
}

/// Lanes k of `x` (`lanes::chunks`).
#[inline(always)]
fn ld_lanes<S: pulp::Simd>(s: S, x: &[f64], k: usize) -> lanes::F<S> {
    lanes::F::new(s, lanes::chunks::<S>(x)[k])
}

/// Lanes k of six arrays (a polynomial's coefficients).
#[inline(always)]
fn ld6<S: pulp::Simd, const N: usize>(s: S, c: &[[f64; N]; 6], k: usize) -> [lanes::F<S>; 6] {
    [
        ld_lanes(s, &c[0], k),
        ld_lanes(s, &c[1], k),
        ld_lanes(s, &c[2], k),
        ld_lanes(s, &c[3], k),
        ld_lanes(s, &c[4], k),
        ld_lanes(s, &c[5], k),
    ]
}

/// Stores lanes k of `x`.
#[inline(always)]
fn st_lanes<S: pulp::Simd>(x: &mut [f64], k: usize, v: lanes::F<S>) {
    lanes::chunks_mut::<S>(x)[k] = v.get();
}

/// Damped solves run together, bit for bit as [`Iterate::finish`] would: Newton's step in u
/// in SIMD lanes (as [`InversionLanes`]), the rare step in v (Newton leaving the segment or
/// the bracket, which needs a new segment and an inversion) lane by lane in scalar code,
/// completing the same iteration. [`Damped`]'s fields as arrays, kept between evaluations;
/// the current segment's x(u), y(u) coefficients; the step's g, dx/du, dy/du where the lane
/// takes the step in v (`other`). At most [`DAMPED_BATCH`] solves.
#[derive(Clone, Debug, Default)]
pub(crate) struct DampedLanes {
    n: usize,
    live: [f64; DAMPED_BATCH],
    a: [f64; DAMPED_BATCH],
    b: [f64; DAMPED_BATCH],
    target: [f64; DAMPED_BATCH],
    tol: [f64; DAMPED_BATCH],
    u: [f64; DAMPED_BATCH],
    lo: [f64; DAMPED_BATCH],
    hi: [f64; DAMPED_BATCH],
    x: [f64; DAMPED_BATCH],
    y: [f64; DAMPED_BATCH],
    g: [f64; DAMPED_BATCH],
    dx: [f64; DAMPED_BATCH],
    dy: [f64; DAMPED_BATCH],
    other: [f64; DAMPED_BATCH],
    cx: [[f64; DAMPED_BATCH]; 6],
    cy: [[f64; DAMPED_BATCH]; 6],
}

/// [`DampedLanes`] with each solve's curve, for one pass.
struct DampedPass<'a, 'c> {
    l: &'a mut DampedLanes,
    curve: &'a [&'c SmoothSegmented; DAMPED_BATCH],
}

impl DampedLanes {
    /// Starts a new list of solves.
    #[inline]
    pub(crate) fn clear(&mut self) {
        self.n = 0;
    }

    /// Adds `d` (its `u` from the start's inversion); returns its index.
    #[inline]
    pub(crate) fn push(&mut self, d: &Damped) -> usize {
        let k = self.n;
        assert!(k < DAMPED_BATCH, "more than {DAMPED_BATCH} damped solves");
        (
            self.live[k],
            self.a[k],
            self.b[k],
            self.target[k],
            self.tol[k],
        ) = (1.0, d.a, d.b, d.target, d.tol);
        (self.u[k], self.lo[k], self.hi[k], self.x[k], self.y[k]) = (d.u, d.lo, d.hi, d.x, d.y);
        self.other[k] = 0.0;
        self.load_segment(k, d.c, d.i);
        self.n = k + 1;
        k
    }

    /// Sets the first iterate u of solve `k` [-].
    #[inline]
    pub(crate) fn set_u(&mut self, k: usize, u: f64) {
        self.u[k] = u;
    }

    /// (v, y(v)) of solve `k`'s last iterate [-].
    #[inline]
    pub(crate) fn root(&self, k: usize) -> (f64, f64) {
        (self.x[k], self.y[k])
    }

    /// Runs every solve to its end; `curve[k]` is solve k's curve. The padding lanes start
    /// stopped.
    pub(crate) fn run(&mut self, arch: pulp::Arch, curve: &[&SmoothSegmented; DAMPED_BATCH]) {
        let (n, np) = (self.n, lanes::padded(self.n));
        if n == 0 {
            return;
        }
        for k in n..np {
            (self.live[k], self.other[k]) = (0.0, 0.0);
        }
        arch.dispatch(DampedPass { l: self, curve });
    }

    fn load_segment(&mut self, k: usize, c: &SmoothSegmented, i: usize) {
        for j in 0..6 {
            (self.cx[j][k], self.cy[j][k]) = (c.cx[i][j], c.cy[i][j]);
        }
    }
}

impl DampedPass<'_, '_> {
    /// The rest of lane k's iteration (`Damped::step` after Newton's step in u failed): the
    /// step in v, bisecting if need be, then the new segment and u.
    fn step_in_v(&mut self, k: usize) {
        let l = &mut *self.l;
        let (x, g, dx, dy) = (l.x[k], l.g[k], l.dx[k], l.dy[k]);
        let (a, b, lo, hi) = (l.a[k], l.b[k], l.lo[k], l.hi[k]);
        let mut vn = x - g / (a * dy / dx + b);
        if !(vn > lo && vn < hi) || vn == x {
            vn = 0.5 * (lo + hi);
        }
        if vn == x {
            l.live[k] = 0.0;
            return;
        }
        let c = self.curve[k];
        let i = c.index(vn);
        l.u[k] = c.solve_u(i, vn);
        l.load_segment(k, c, i);
        l.live[k] = 1.0;
    }
}

impl pulp::WithSimd for DampedPass<'_, '_> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(mut self, s: S) {
        use lanes::F;
        let (zero, one) = (F::splat(s, 0.0), F::splat(s, 1.0));
        let np = lanes::padded(self.l.n);
        for _ in 0..MAX_ITERATIONS {
            let mut any = false;
            let l = &mut *self.l;
            for k in 0..np / S::F64_LANES {
                let live = ld_lanes(s, &l.live, k).gt(zero);
                if !live.any() {
                    continue;
                }
                any = true;
                // `Damped::step`, lane by lane, up to Newton's step in u.
                let (px, py) = (ld6(s, &l.cx, k), ld6(s, &l.cy, k));
                let (a, b) = (ld_lanes(s, &l.a, k), ld_lanes(s, &l.b, k));
                let (u, tol) = (ld_lanes(s, &l.u, k), ld_lanes(s, &l.tol, k));
                let (x, y) = (horner(u, &px), horner(u, &py));
                let (x_was, y_was) = (ld_lanes(s, &l.x, k), ld_lanes(s, &l.y, k));
                st_lanes(&mut l.x, k, F::select(live, x, x_was));
                st_lanes(&mut l.y, k, F::select(live, y, y_was));
                let g = a * y + b * x - ld_lanes(s, &l.target, k);
                let on = live & !(g.le(tol) & g.ge(-tol));
                let up = g.gt(zero);
                let (lo, hi) = (ld_lanes(s, &l.lo, k), ld_lanes(s, &l.hi, k));
                let hi = F::select(on & up, hi.min(x), hi);
                let lo = F::select(on & !up, lo.max(x), lo);
                let (dx, dy) = (horner_du(u, &px), horner_du(u, &py));
                let next = u - g / (a * dy + b * dx);
                let unit = on & next.ge(zero) & next.le(one);
                let moved = unit & !next.eq(u);
                let xn = horner(next, &px);
                let cont = moved & xn.gt(lo) & xn.lt(hi);
                let other = on & !(unit & next.eq(u)) & !cont;
                st_lanes(&mut l.u, k, F::select(moved, next, u));
                st_lanes(&mut l.lo, k, lo);
                st_lanes(&mut l.hi, k, hi);
                st_lanes(&mut l.live, k, F::select(cont, one, zero));
                st_lanes(&mut l.other, k, F::select(other, one, zero));
                st_lanes(&mut l.g, k, g);
                st_lanes(&mut l.dx, k, dx);
                st_lanes(&mut l.dy, k, dy);
            }
            if !any {
                break;
            }
            for k in 0..np {
                if self.l.other[k] != 0.0 {
                    self.l.other[k] = 0.0;
                    self.step_in_v(k);
                }
            }
        }
    }
}

/// The inversion x(u) = x on one segment of a curve: Newton's method from a guess of u, kept
/// inside the bracket that the iterates establish (bisection where Newton leaves it), to
/// |x(u) − x| ≤ `UTOL`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Inversion<'a> {
    c: &'a SmoothSegmented,
    i: usize,
    x: f64,
    /// The iterate [-].
    pub u: f64,
    lo: f64,
    hi: f64,
}

impl<'a> Inversion<'a> {
    #[inline]
    pub(crate) fn new(c: &'a SmoothSegmented, i: usize, x: f64, u: f64) -> Self {
        Inversion {
            c,
            i,
            x,
            u,
            lo: 0.0,
            hi: 1.0,
        }
    }

    /// y(u) of the curve [-].
    #[inline]
    pub fn value(&self) -> f64 {
        self.c.segment_value(self.i, self.u)
    }

    /// The segment it inverts on.
    #[inline]
    pub(crate) fn segment(&self) -> usize {
        self.i
    }
}

impl Iterate for Inversion<'_> {
    #[inline(always)]
    fn step(&mut self) -> bool {
        let (p, u) = (&self.c.cx[self.i], self.u);
        let f = horner(u, p) - self.x;
        if f.abs() <= UTOL {
            return false;
        }
        // x(u) increases along every segment of these curves.
        if f > 0.0 {
            self.hi = u;
        } else {
            self.lo = u;
        }
        let df = horner_du(u, p);
        let mut next = if df != 0.0 { u - f / df } else { f64::NAN };
        if !(next > self.lo && next < self.hi) {
            next = 0.5 * (self.lo + self.hi);
        }
        if next == u {
            return false;
        }
        self.u = next;
        true
    }
}

/// [`SmoothSegmented::start`]: y is known, or the inversion that finds it.
pub(crate) enum Start<'a> {
    Done(f64),
    Invert(Inversion<'a>),
}

/// [`SmoothSegmented::damped_start`]: (v, y) on an extrapolated line, or the inversion of the
/// first guess and the solve that follows it (its `u` set from the inversion).
pub(crate) enum DampedStart<'a> {
    Done(f64, f64),
    Solve(Inversion<'a>, Damped<'a>),
}

/// Newton's method in the force–velocity curve's Bézier parameter for a·y(v) + b·v = target
/// ([`SmoothSegmented::solve_damped`]); (x, y) is the last iterate's curve point.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Damped<'a> {
    c: &'a SmoothSegmented,
    a: f64,
    b: f64,
    target: f64,
    tol: f64,
    i: usize,
    /// The iterate [-] (set from the start's inversion before the first step).
    pub u: f64,
    lo: f64,
    hi: f64,
    /// v and y(v) of the last iterate [-].
    pub x: f64,
    pub y: f64,
}

impl Iterate for Damped<'_> {
    #[inline(always)]
    fn step(&mut self) -> bool {
        let c = self.c;
        let (a, b) = (self.a, self.b);
        let (px, py) = (&c.cx[self.i], &c.cy[self.i]);
        let u = self.u;
        let (x, y) = (horner(u, px), horner(u, py));
        (self.x, self.y) = (x, y);
        let g = a * y + b * x - self.target;
        if g.abs() <= self.tol {
            return false;
        }
        if g > 0.0 {
            self.hi = self.hi.min(x);
        } else {
            self.lo = self.lo.max(x);
        }
        let (dx, dy) = (horner_du(u, px), horner_du(u, py));
        let next = u - g / (a * dy + b * dx);
        if (0.0..=1.0).contains(&next) {
            // x(next) stays inside the bracket or the next pass bisects.
            if next == u {
                return false;
            }
            self.u = next;
            let xn = horner(next, px);
            if xn > self.lo && xn < self.hi {
                return true;
            }
        }
        // Newton leaves the segment or the bracket: step in v, bisecting if need be.
        let mut vn = x - g / (a * dy / dx + b);
        if !(vn > self.lo && vn < self.hi) || vn == x {
            vn = 0.5 * (self.lo + self.hi);
        }
        if vn == x {
            return false;
        }
        self.i = c.index(vn);
        self.u = c.solve_u(self.i, vn);
        true
    }
}

/// `SegmentedQuinticBezierToolkit::calcQuinticBezierCornerControlPoints`: a segment from
/// (x0, y0) with slope dydx0 to (x1, y1) with slope dydx1, bent towards the tangents'
/// intersection by `c` (already scaled, 0.1 … 0.9).
pub fn corner(
    x0: f64,
    y0: f64,
    dydx0: f64,
    x1: f64,
    y1: f64,
    dydx1: f64,
    c: f64,
) -> ([f64; 6], [f64; 6]) {
    let root_eps = f64::EPSILON.sqrt();
    let xc = if (dydx0 - dydx1).abs() > root_eps {
        (y1 - y0 - x1 * dydx1 + x0 * dydx0) / (dydx0 - dydx1)
    } else {
        (x1 + x0) / 2.0
    };
    let yc = (xc - x1) * dydx1 + y1;
    let x0m = x0 + c * (xc - x0);
    let y0m = y0 + c * (yc - y0);
    let x1m = x1 + c * (xc - x1);
    let y1m = y1 + c * (yc - y1);
    ([x0, x0m, x0m, x1m, x1m, x1], [y0, y0m, y0m, y1m, y1m, y1])
}

/// `SmoothSegmentedFunctionFactory::scaleCurviness`.
fn scale_curviness(c: f64) -> f64 {
    0.1 + 0.8 * c
}

/// Quintic Bézier value at u (`calcQuinticBezierCurveDerivU`, order 0, same operation order):
/// OpenSim's form, against which the tests check [`horner`].
#[cfg(test)]
fn bez(u: f64, p: &[f64; 6]) -> f64 {
    let u5 = 1.0;
    let u4 = u;
    let u3 = u4 * u;
    let u2 = u3 * u;
    let u1 = u2 * u;
    let u0 = u1 * u;
    let t2 = u1 * 5.0;
    let t3 = u2 * 10.0;
    let t4 = u3 * 10.0;
    let t5 = u4 * 5.0;
    let t9 = u0 * 5.0;
    let t10 = u1 * 20.0;
    let t11 = u2 * 30.0;
    let t15 = u0 * 10.0;
    p[0] * (u0 * (-1.0) + t2 - t3 + t4 - t5 + u5 * 1.0)
        + p[1] * (t9 - t10 + t11 + u3 * (-20.0) + t5)
        + p[2] * (-t15 + u1 * 30.0 - t11 + t4)
        + p[3] * (t15 - t10 + t3)
        + p[4] * (-t9 + t2)
        + p[5] * u0 * 1.0
}

/// dB/du (`calcQuinticBezierCurveDerivU`, order 1).
#[cfg(test)]
fn bez_du(u: f64, p: &[f64; 6]) -> f64 {
    let t1 = u * u;
    let t2 = t1 * t1;
    let t4 = t1 * u;
    let t5 = t4 * 20.0;
    let t6 = t1 * 30.0;
    let t7 = u * 20.0;
    let t10 = t2 * 25.0;
    let t11 = t4 * 80.0;
    let t12 = t1 * 90.0;
    let t16 = t2 * 50.0;
    p[0] * (t2 * (-5.0) + t5 - t6 + t7 - 5.0)
        + p[1] * (t10 - t11 + t12 + u * (-40.0) + 5.0)
        + p[2] * (-t16 + t4 * 120.0 - t12 + t7)
        + p[3] * (t16 - t11 + t6)
        + p[4] * (-t10 + t5)
        + p[5] * t2 * 5.0
}

impl SmoothSegmented {
    fn new(
        segs: &[([f64; 6], [f64; 6])],
        x0: f64,
        x1: f64,
        y0: f64,
        y1: f64,
        dydx0: f64,
        dydx1: f64,
    ) -> Self {
        let mut px = [[0.0; 6]; MAX_SEGMENTS];
        let mut py = [[0.0; 6]; MAX_SEGMENTS];
        for (i, (x, y)) in segs.iter().enumerate() {
            px[i] = *x;
            py[i] = *y;
        }
        let mut f = SmoothSegmented {
            px,
            py,
            n: segs.len(),
            x0,
            x1,
            y0,
            y1,
            dydx0,
            dydx1,
            guess: [[[0.0; 2]; GUESS_INTERVALS + 1]; MAX_SEGMENTS],
            cx: [[0.0; 6]; MAX_SEGMENTS],
            cy: [[0.0; 6]; MAX_SEGMENTS],
        };
        for i in 0..f.n {
            f.cx[i] = power_basis(&f.px[i]);
            f.cy[i] = power_basis(&f.py[i]);
        }
        for i in 0..f.n {
            let p = f.px[i];
            for j in 0..=GUESS_INTERVALS {
                let x = p[0] + (p[5] - p[0]) * (j as f64 / GUESS_INTERVALS as f64);
                let u = f.newton_u(i, x, f.linear_u(i, x));
                let dxdu = horner_du(u, &f.cx[i]);
                f.guess[i][j] = [u, if dxdu > 0.0 { 1.0 / dxdu } else { 0.0 }];
            }
        }
        f
    }

    /// y(u) on segment `i` [-].
    #[inline]
    pub(crate) fn segment_value(&self, i: usize, u: f64) -> f64 {
        horner(u, &self.cy[i])
    }

    /// `calcIndex`: the first segment with x in [start, end), else the last.
    #[inline]
    fn index(&self, x: f64) -> usize {
        for i in 0..self.n {
            if x >= self.px[i][0] && x < self.px[i][5] {
                return i;
            }
        }
        if x == self.px[self.n - 1][5] {
            return self.n - 1;
        }
        0
    }

    /// The linear guess of u(x) on segment `i`.
    #[inline]
    fn linear_u(&self, i: usize, x: f64) -> f64 {
        let p = &self.px[i];
        let span = p[5] - p[0];
        if span != 0.0 {
            ((x - p[0]) / span).clamp(0.0, 1.0)
        } else {
            0.5
        }
    }

    /// The table's cubic Hermite guess of u(x) on segment `i` (`guess`), in [0, 1].
    #[inline]
    fn table_u(&self, i: usize, x: f64) -> f64 {
        let p = &self.px[i];
        let span = p[5] - p[0];
        if span.is_nan() || span <= 0.0 {
            return self.linear_u(i, x);
        }
        let n = GUESS_INTERVALS as f64;
        let t = ((x - p[0]) / span * n).clamp(0.0, n);
        let j = (t as usize).min(GUESS_INTERVALS - 1);
        let (a, b) = (self.guess[i][j], self.guess[i][j + 1]);
        let (s, h) = (t - j as f64, span / n);
        let (s2, s3) = (s * s, s * s * s);
        let u = (2.0 * s3 - 3.0 * s2 + 1.0) * a[0]
            + (s3 - 2.0 * s2 + s) * h * a[1]
            + (3.0 * s2 - 2.0 * s3) * b[0]
            + (s3 - s2) * h * b[1];
        if u.is_finite() {
            u.clamp(0.0, 1.0)
        } else {
            self.linear_u(i, x)
        }
    }

    /// u with x(u) = x on segment `i`, to |x(u) − x| ≤ `UTOL`.
    #[inline]
    fn solve_u(&self, i: usize, x: f64) -> f64 {
        self.newton_u(i, x, self.table_u(i, x))
    }

    /// Newton's method from `u` for x(u) = x on segment `i`, kept inside the bracket that
    /// the iterates establish (bisection where Newton leaves it).
    #[inline]
    fn newton_u(&self, i: usize, x: f64, u: f64) -> f64 {
        let mut inv = Inversion::new(self, i, x, u);
        for _ in 0..MAX_ITERATIONS {
            if !inv.step() {
                break;
            }
        }
        inv.u
    }

    /// The first part of [`SmoothSegmented::value`]: y outside the Bézier segments, else the
    /// segment and the guess of u for the inversion.
    #[inline]
    pub(crate) fn start(&self, x: f64) -> Start<'_> {
        if x < self.x0 {
            return Start::Done(self.y0 + self.dydx0 * (x - self.x0));
        }
        if x > self.x1 {
            return Start::Done(self.y1 + self.dydx1 * (x - self.x1));
        }
        if x.is_nan() {
            return Start::Done(f64::NAN);
        }
        let i = self.index(x);
        Start::Invert(Inversion::new(self, i, x, self.table_u(i, x)))
    }

    /// The first part of [`SmoothSegmented::solve_damped`]: the root where it lies on an
    /// extrapolated line, else the solve's start (its iterations from the inversion's u).
    #[inline]
    pub(crate) fn damped_start(
        &self,
        a: f64,
        b: f64,
        target: f64,
        tol: f64,
        guess: f64,
    ) -> DampedStart<'_> {
        let g0 = a * self.y0 + b * self.x0 - target;
        if g0 >= 0.0 {
            let v = self.x0 - g0 / (a * self.dydx0 + b);
            return DampedStart::Done(v, self.y0 + self.dydx0 * (v - self.x0));
        }
        let g1 = a * self.y1 + b * self.x1 - target;
        if g1 <= 0.0 {
            let v = self.x1 - g1 / (a * self.dydx1 + b);
            return DampedStart::Done(v, self.y1 + self.dydx1 * (v - self.x1));
        }
        // The root is inside (x0, x1): a bracket in v that the iterates shrink.
        let (lo, hi) = (self.x0, self.x1);
        let v = if guess > lo && guess < hi {
            guess
        } else {
            0.5 * (lo + hi)
        };
        let i = self.index(v);
        DampedStart::Solve(
            Inversion::new(self, i, v, self.table_u(i, v)),
            Damped {
                c: self,
                a,
                b,
                target,
                tol,
                i,
                u: 0.0,
                lo,
                hi,
                x: v,
                y: 0.0,
            },
        )
    }

    /// The root v of a·y(v) + b·v = target (a ≥ 0, b > 0: strictly increasing in v) and
    /// y(v), to |a·y + b·v − target| ≤ `tol`, from the first guess `guess`. Newton's method in
    /// the Bézier parameter u, not in v: each iterate is a point (x(u), y(u)) of the curve, so
    /// no iterate needs the inversion u(x) (Millard's damped force–velocity equilibrium calls
    /// y(v) once per Newton step in v otherwise). Outside [x0, x1] the curve is a line and the
    /// root is exact.
    #[inline]
    pub fn solve_damped(&self, a: f64, b: f64, target: f64, tol: f64, guess: f64) -> (f64, f64) {
        match self.damped_start(a, b, target, tol, guess) {
            DampedStart::Done(v, y) => (v, y),
            DampedStart::Solve(mut inv, mut d) => {
                inv.finish();
                d.u = inv.u;
                d.finish();
                (d.x, d.y)
            }
        }
    }

    /// y(x) [-].
    #[inline]
    pub fn value(&self, x: f64) -> f64 {
        match self.start(x) {
            Start::Done(y) => y,
            Start::Invert(mut inv) => {
                inv.finish();
                inv.value()
            }
        }
    }

    /// (y, dy/dx) at x.
    #[inline]
    pub fn value_and_slope(&self, x: f64) -> (f64, f64) {
        if x < self.x0 {
            return (self.y0 + self.dydx0 * (x - self.x0), self.dydx0);
        }
        if x > self.x1 {
            return (self.y1 + self.dydx1 * (x - self.x1), self.dydx1);
        }
        if x.is_nan() {
            return (f64::NAN, f64::NAN);
        }
        let i = self.index(x);
        let u = self.solve_u(i, x);
        (
            horner(u, &self.cy[i]),
            horner_du(u, &self.cy[i]) / horner_du(u, &self.cx[i]),
        )
    }
}

/// `ActiveForceLengthCurve` properties (OpenSim defaults in `Default`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActiveForceLength {
    /// Normalized fibre length where the curve starts rising [l_opt].
    pub min_norm_active_fiber_length: f64,
    /// End of the shallow ascending limb [l_opt].
    pub transition_norm_fiber_length: f64,
    /// Where the descending limb reaches the minimum [l_opt].
    pub max_norm_active_fiber_length: f64,
    /// Slope of the shallow ascending limb [1/l_opt].
    pub shallow_ascending_slope: f64,
    /// Value outside the active range [-].
    pub minimum_value: f64,
}

impl Default for ActiveForceLength {
    fn default() -> Self {
        ActiveForceLength {
            min_norm_active_fiber_length: 0.47 - 0.0259,
            transition_norm_fiber_length: 0.73,
            max_norm_active_fiber_length: 1.8123,
            shallow_ascending_slope: 0.8616,
            minimum_value: 0.1,
        }
    }
}

impl ActiveForceLength {
    /// `createFiberActiveForceLengthCurve(x0, x1, 1, x3, ylow, dydx, curviness = 1)`.
    pub fn curve(&self) -> Result<SmoothSegmented, CurveError> {
        let (x0, x1, x2, x3) = (
            self.min_norm_active_fiber_length,
            self.transition_norm_fiber_length,
            1.0,
            self.max_norm_active_fiber_length,
        );
        let (ylow, dydx) = (self.minimum_value, self.shallow_ascending_slope);
        let re = f64::EPSILON.sqrt();
        if !(x0 >= 0.0) {
            return Err(bad(
                "min_norm_active_fiber_length",
                format!("must be >= 0, got {x0}"),
            ));
        }
        if !(x1 > x0 + re) {
            return Err(bad("transition_norm_fiber_length", format!("control points must increase: min_norm_active_fiber_length {x0} < transition_norm_fiber_length {x1} < 1")));
        }
        if !(x2 > x1 + re) {
            return Err(bad(
                "transition_norm_fiber_length",
                format!("control points must increase: transition_norm_fiber_length {x1} < 1"),
            ));
        }
        if !(x3 > x2 + re) {
            return Err(bad(
                "max_norm_active_fiber_length",
                format!("control points must increase: 1 < max_norm_active_fiber_length {x3}"),
            ));
        }
        if !(ylow >= 0.0) {
            return Err(bad("minimum_value", format!("must be >= 0, got {ylow}")));
        }
        let ub = (1.0 - ylow) / (x2 - x1);
        if !(dydx >= 0.0 && dydx < ub) {
            return Err(bad(
                "shallow_ascending_slope",
                format!("must be in [0, {ub}), got {dydx}"),
            ));
        }
        let c = scale_curviness(1.0);
        let x_delta = 0.05 * x2;
        let xs = x2 - x_delta;
        let y0 = 0.0;
        let dydx0 = 0.0;
        let y1 = 1.0 - dydx * (xs - x1);
        let dydx01 = 1.25 * (y1 - y0) / (x1 - x0);
        let x01 = x0 + 0.5 * (x1 - x0);
        let y01 = y0 + 0.5 * (y1 - y0);
        let x1s = x1 + 0.5 * (xs - x1);
        let y1s = y1 + 0.5 * (1.0 - y1);
        let dydx1s = dydx;
        let y2 = 1.0;
        let dydx2 = 0.0;
        let y3 = 0.0;
        let dydx3 = 0.0;
        let x23 = (x2 + x_delta) + 0.5 * (x3 - (x2 + x_delta));
        let y23 = y2 + 0.5 * (y3 - y2);
        let dydx23 = (y3 - y2) / ((x3 - x_delta) - (x2 + x_delta));
        let segs = [
            corner(x0, ylow, dydx0, x01, y01, dydx01, c),
            corner(x01, y01, dydx01, x1s, y1s, dydx1s, c),
            corner(x1s, y1s, dydx1s, x2, y2, dydx2, c),
            corner(x2, y2, dydx2, x23, y23, dydx23, c),
            corner(x23, y23, dydx23, x3, ylow, dydx3, c),
        ];
        Ok(SmoothSegmented::new(&segs, x0, x3, ylow, ylow, 0.0, 0.0))
    }
}

/// `ForceVelocityCurve` properties (normalized velocity: −1 = v_max shortening).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForceVelocity {
    pub concentric_slope_at_vmax: f64,
    pub concentric_slope_near_vmax: f64,
    pub isometric_slope: f64,
    pub eccentric_slope_at_vmax: f64,
    pub eccentric_slope_near_vmax: f64,
    pub max_eccentric_velocity_force_multiplier: f64,
    pub concentric_curviness: f64,
    pub eccentric_curviness: f64,
}

impl Default for ForceVelocity {
    fn default() -> Self {
        ForceVelocity {
            concentric_slope_at_vmax: 0.0,
            concentric_slope_near_vmax: 0.25,
            isometric_slope: 5.0,
            eccentric_slope_at_vmax: 0.0,
            eccentric_slope_near_vmax: 0.15,
            max_eccentric_velocity_force_multiplier: 1.4,
            concentric_curviness: 0.6,
            eccentric_curviness: 0.9,
        }
    }
}

impl ForceVelocity {
    /// `createFiberForceVelocityCurve`.
    pub fn curve(&self) -> Result<SmoothSegmented, CurveError> {
        let fmax_e = self.max_eccentric_velocity_force_multiplier;
        let (dc, dnc, diso, de, dne) = (
            self.concentric_slope_at_vmax,
            self.concentric_slope_near_vmax,
            self.isometric_slope,
            self.eccentric_slope_at_vmax,
            self.eccentric_slope_near_vmax,
        );
        if !(fmax_e > 1.0) {
            return Err(bad(
                "max_eccentric_velocity_force_multiplier",
                format!("must be > 1, got {fmax_e}"),
            ));
        }
        if !(dc >= 0.0 && dc < 1.0) {
            return Err(bad(
                "concentric_slope_at_vmax",
                format!("must be in [0, 1), got {dc}"),
            ));
        }
        if !(dnc > dc && dnc <= 1.0) {
            return Err(bad(
                "concentric_slope_near_vmax",
                format!("must be in (concentric_slope_at_vmax, 1], got {dnc}"),
            ));
        }
        if !(diso > 1.0) {
            return Err(bad("isometric_slope", format!("must be > 1, got {diso}")));
        }
        if !(de >= 0.0 && de < fmax_e - 1.0) {
            return Err(bad(
                "eccentric_slope_at_vmax",
                format!("must be in [0, {}), got {de}", fmax_e - 1.0),
            ));
        }
        if !(dne >= de && dne < fmax_e - 1.0) {
            return Err(bad(
                "eccentric_slope_near_vmax",
                format!(
                    "must be in [eccentric_slope_at_vmax, {}), got {dne}",
                    fmax_e - 1.0
                ),
            ));
        }
        for (f, v) in [
            ("concentric_curviness", self.concentric_curviness),
            ("eccentric_curviness", self.eccentric_curviness),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(bad(f, format!("must be in [0, 1], got {v}")));
            }
        }
        let cc = scale_curviness(self.concentric_curviness);
        let ce = scale_curviness(self.eccentric_curviness);
        let (xc, yc) = (-1.0, 0.0);
        let x_near_c = -0.9;
        let y_near_c = yc + 0.5 * dnc * (x_near_c - xc) + 0.5 * dc * (x_near_c - xc);
        let (xiso, yiso) = (0.0, 1.0);
        let (xe, ye) = (1.0, fmax_e);
        let x_near_e = 0.9;
        let y_near_e = ye + 0.5 * dne * (x_near_e - xe) + 0.5 * de * (x_near_e - xe);
        let segs = [
            corner(xc, yc, dc, x_near_c, y_near_c, dnc, cc),
            corner(x_near_c, y_near_c, dnc, xiso, yiso, diso, cc),
            corner(xiso, yiso, diso, x_near_e, y_near_e, dne, ce),
            corner(x_near_e, y_near_e, dne, xe, ye, de, ce),
        ];
        Ok(SmoothSegmented::new(&segs, xc, xe, yc, ye, dc, de))
    }
}

/// `FiberForceLengthCurve` properties (passive fibre force; strains relative to l_opt).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct FiberForceLength {
    pub strain_at_zero_force: f64,
    pub strain_at_one_norm_force: f64,
    /// Where absent OpenSim uses 0.2 (with the two below).
    pub stiffness_at_low_force: Option<f64>,
    /// Where absent 2/(e1 − e0).
    pub stiffness_at_one_norm_force: Option<f64>,
    /// Where absent 0.75.
    pub curviness: Option<f64>,
}

impl FiberForceLength {
    /// OpenSim's defaults (strain 0 at zero force, 0.7 at F_max).
    pub fn opensim_default() -> Self {
        FiberForceLength {
            strain_at_zero_force: 0.0,
            strain_at_one_norm_force: 0.7,
            ..Default::default()
        }
    }

    /// `createFiberForceLengthCurve` with `FiberForceLengthCurve::ensureCurveUpToDate`'s
    /// defaults (all three optional properties absent → fitted values; some absent → error,
    /// as OpenSim).
    pub fn curve(&self) -> Result<SmoothSegmented, CurveError> {
        let (e0, e1) = (self.strain_at_zero_force, self.strain_at_one_norm_force);
        let (klow, kiso, curv) = match (self.stiffness_at_low_force, self.stiffness_at_one_norm_force, self.curviness) {
            (Some(a), Some(b), Some(c)) => (a, b, c),
            (None, None, None) => (0.2, 2.0 / (e1 - e0), 0.75),
            _ => return Err(bad("stiffness_at_low_force", "give stiffness_at_low_force, stiffness_at_one_norm_force and curviness together, or none")),
        };
        if !(e1 > e0) {
            return Err(bad(
                "strain_at_one_norm_force",
                format!("must exceed strain_at_zero_force {e0}, got {e1}"),
            ));
        }
        if !(kiso > 1.0 / (e1 - e0)) {
            return Err(bad(
                "stiffness_at_one_norm_force",
                format!("must be > 1/(e1 − e0) = {}, got {kiso}", 1.0 / (e1 - e0)),
            ));
        }
        if !(klow > 0.0 && klow < 1.0 / (e1 - e0)) {
            return Err(bad(
                "stiffness_at_low_force",
                format!("must be in (0, {}), got {klow}", 1.0 / (e1 - e0)),
            ));
        }
        if !(0.0..=1.0).contains(&curv) {
            return Err(bad("curviness", format!("must be in [0, 1], got {curv}")));
        }
        let c = scale_curviness(curv);
        let x_zero = 1.0 + e0;
        let y_zero = 0.0;
        let x_iso = 1.0 + e1;
        let y_iso = 1.0;
        let delta_x = (0.1 * (1.0 / kiso)).min(0.1 * (x_iso - x_zero));
        let x_low = x_zero + delta_x;
        let xfoot = x_zero + 0.5 * (x_low - x_zero);
        let yfoot = 0.0;
        let y_low = yfoot + klow * (x_low - xfoot);
        let segs = [
            corner(x_zero, y_zero, 0.0, x_low, y_low, klow, c),
            corner(x_low, y_low, klow, x_iso, y_iso, kiso, c),
        ];
        Ok(SmoothSegmented::new(
            &segs, x_zero, x_iso, y_zero, y_iso, 0.0, kiso,
        ))
    }
}

/// `TendonForceLengthCurve` properties (x = tendon length / slack length).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct TendonForceLength {
    pub strain_at_one_norm_force: f64,
    /// Where absent 1.375/e0.
    pub stiffness_at_one_norm_force: Option<f64>,
    /// Where absent 2/3.
    pub norm_force_at_toe_end: Option<f64>,
    /// Where absent 0.5.
    pub curviness: Option<f64>,
}

impl TendonForceLength {
    /// OpenSim's default (strain 0.049 at F_max).
    pub fn opensim_default() -> Self {
        TendonForceLength {
            strain_at_one_norm_force: 0.049,
            ..Default::default()
        }
    }

    /// `createTendonForceLengthCurve` with `TendonForceLengthCurve::ensureCurveUpToDate`'s
    /// defaults.
    pub fn curve(&self) -> Result<SmoothSegmented, CurveError> {
        let e_iso = self.strain_at_one_norm_force;
        let (kiso, ftoe, curv) = match (self.stiffness_at_one_norm_force, self.norm_force_at_toe_end, self.curviness) {
            (Some(a), Some(b), Some(c)) => (a, b, c),
            (None, None, None) => (1.375 / e_iso, 2.0 / 3.0, 0.5),
            _ => return Err(bad("stiffness_at_one_norm_force", "give stiffness_at_one_norm_force, norm_force_at_toe_end and curviness together, or none")),
        };
        if !(e_iso > 0.0) {
            return Err(bad(
                "strain_at_one_norm_force",
                format!("must be > 0, got {e_iso}"),
            ));
        }
        if !(ftoe > 0.0 && ftoe < 1.0) {
            return Err(bad(
                "norm_force_at_toe_end",
                format!("must be in (0, 1), got {ftoe}"),
            ));
        }
        if !(kiso > 1.0 / e_iso) {
            return Err(bad(
                "stiffness_at_one_norm_force",
                format!(
                    "must be > 1/strain_at_one_norm_force = {}, got {kiso}",
                    1.0 / e_iso
                ),
            ));
        }
        if !(0.0..=1.0).contains(&curv) {
            return Err(bad("curviness", format!("must be in [0, 1], got {curv}")));
        }
        let c = scale_curviness(curv);
        let (x0, y0, dydx0) = (1.0, 0.0, 0.0);
        let x_iso = 1.0 + e_iso;
        let y_iso = 1.0;
        let y_toe = ftoe;
        let x_toe = (y_toe - 1.0) / kiso + x_iso;
        let x_foot = 1.0 + (x_toe - 1.0) / 10.0;
        let y_foot = 0.0;
        let y_toe_mid = y_toe * 0.5;
        let x_toe_mid = (y_toe_mid - y_iso) / kiso + x_iso;
        let dydx_toe_mid = (y_toe_mid - y_foot) / (x_toe_mid - x_foot);
        let x_toe_ctrl = x_foot + 0.5 * (x_toe_mid - x_foot);
        let y_toe_ctrl = y_foot + dydx_toe_mid * (x_toe_ctrl - x_foot);
        let segs = [
            corner(x0, y0, dydx0, x_toe_ctrl, y_toe_ctrl, dydx_toe_mid, c),
            corner(x_toe_ctrl, y_toe_ctrl, dydx_toe_mid, x_toe, y_toe, kiso, c),
        ];
        Ok(SmoothSegmented::new(
            &segs, x0, x_toe, y0, y_toe, dydx0, kiso,
        ))
    }
}

/// The four curves of one `Millard2012EquilibriumMuscle`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MillardCurves {
    pub active_force_length: SmoothSegmented,
    pub force_velocity: SmoothSegmented,
    pub fiber_force_length: SmoothSegmented,
    pub tendon_force_length: SmoothSegmented,
}

impl MillardCurves {
    /// Where the active force–length curve starts [l_opt] (`getMinActiveFiberLength`).
    pub fn min_active_norm_length(&self) -> f64 {
        self.active_force_length.x0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_curves_pass_their_anchor_points() {
        let fl = ActiveForceLength::default().curve().unwrap();
        assert!((fl.value(1.0) - 1.0).abs() < 1e-12);
        assert_eq!(fl.value(0.2), 0.1);
        assert_eq!(fl.value(2.5), 0.1);
        let fv = ForceVelocity::default().curve().unwrap();
        assert!((fv.value(0.0) - 1.0).abs() < 1e-12);
        assert!((fv.value_and_slope(0.0).1 - 5.0).abs() < 1e-9);
        assert!((fv.value(1.0) - 1.4).abs() < 1e-12);
        assert!(fv.value(-1.0).abs() < 1e-12);
        let fp = FiberForceLength::opensim_default().curve().unwrap();
        assert_eq!(fp.value(0.9), 0.0);
        assert!((fp.value(1.7) - 1.0).abs() < 1e-12);
        let ft = TendonForceLength::opensim_default().curve().unwrap();
        assert_eq!(ft.value(1.0), 0.0);
        // Beyond the toe: the straight line of slope 1.375/0.049 through (1.049, 1).
        let k = 1.375 / 0.049;
        assert!((ft.value(1.049) - 1.0).abs() < 1e-12, "{}", ft.value(1.049));
        assert!((ft.value(1.06) - (1.0 + k * 0.011)).abs() < 1e-9);
    }

    fn all_default_curves() -> [SmoothSegmented; 4] {
        [
            ActiveForceLength::default().curve().unwrap(),
            ForceVelocity::default().curve().unwrap(),
            FiberForceLength::opensim_default().curve().unwrap(),
            TendonForceLength::opensim_default().curve().unwrap(),
        ]
    }

    /// The power basis is OpenSim's Bernstein form to rounding, and the table's u(x) guess
    /// is close enough for Newton to finish in about one step.
    #[test]
    fn power_basis_and_u_guess_match_the_bezier_form() {
        for (n, c) in all_default_curves().iter().enumerate() {
            for i in 0..c.n {
                let mut worst = 0.0f64;
                let scale = c.px[i]
                    .iter()
                    .chain(&c.py[i])
                    .fold(1.0f64, |m, v| m.max(v.abs()));
                for k in 0..=200 {
                    let u = k as f64 / 200.0;
                    for (p, q) in [(&c.px[i], &c.cx[i]), (&c.py[i], &c.cy[i])] {
                        assert!((horner(u, q) - bez(u, p)).abs() <= 1e-14 * scale);
                        assert!((horner_du(u, q) - bez_du(u, p)).abs() <= 1e-13 * scale);
                    }
                    let x = bez(u, &c.px[i]);
                    worst = worst.max((c.table_u(i, x) - u).abs());
                    let v = c.solve_u(i, x);
                    assert!((horner(v, &c.cx[i]) - x).abs() <= UTOL);
                }
                // Measured 3e-7 … 1.5e-4 for these curves.
                assert!(
                    worst < 1e-3,
                    "curve {n} segment {i}: u guess off by {worst:e}"
                );
            }
        }
    }

    /// `solve_damped` finds the root of a·f_V(v) + b·v = target from any guess, inside and
    /// outside the curve's domain (against bisection on `value`).
    #[test]
    fn damped_solve_finds_the_root() {
        let fv = ForceVelocity::default().curve().unwrap();
        for &a in &[0.001, 0.05, 0.3, 1.0] {
            for &b in &[0.01, 0.1] {
                for k in 0..=60 {
                    let target = -0.2 + 1.8 * k as f64 / 60.0;
                    let g = |v: f64| a * fv.value(v) + b * v - target;
                    let (mut lo, mut hi) = (-1e4f64, 1e4f64);
                    for _ in 0..200 {
                        let m = 0.5 * (lo + hi);
                        if g(m) > 0.0 {
                            hi = m
                        } else {
                            lo = m
                        }
                    }
                    for &guess in &[0.0, -0.9, 0.7, 5.0, f64::NAN] {
                        let (v, y) = fv.solve_damped(a, b, target, 1e-13, guess);
                        assert!(
                            (v - lo).abs() < 1e-9,
                            "a {a} b {b} target {target}: {v} vs {lo}"
                        );
                        assert!((y - fv.value(v)).abs() < 1e-12);
                        assert!((a * y + b * v - target).abs() <= 1e-12);
                    }
                }
            }
        }
    }

    #[test]
    fn curves_are_monotonic_where_opensim_says() {
        let ft = TendonForceLength::opensim_default().curve().unwrap();
        let mut prev = -1.0;
        for i in 0..1000 {
            let y = ft.value(1.0 + 0.06 * i as f64 / 1000.0);
            assert!(y >= prev);
            prev = y;
        }
    }

    #[test]
    fn bad_parameters_name_their_field() {
        let mut a = ActiveForceLength::default();
        a.transition_norm_fiber_length = 0.3; // below min_norm_active_fiber_length
        assert_eq!(a.curve().unwrap_err().field, "transition_norm_fiber_length");
        let mut f = ForceVelocity::default();
        f.max_eccentric_velocity_force_multiplier = 1.0;
        assert_eq!(
            f.curve().unwrap_err().field,
            "max_eccentric_velocity_force_multiplier"
        );
        let mut t = TendonForceLength::opensim_default();
        t.strain_at_one_norm_force = 0.0;
        assert!(t.curve().is_err());
    }
}
