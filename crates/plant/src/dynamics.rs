//! Equations of motion M(q)q̈ + h(q,q̇) = Q (equations.md §1.3): mass matrix by direct
//! assembly M = Σ mJᵀJ + I jᵀj (what CRBA computes), bias forces from gravity and velocity
//! products (what RNEA computes), and the Cholesky solve.

use crate::kinematics::{leg_links, perp, subtree_sums, Kinematics, H0918_LEGS};
use crate::model::*;

/// Generalized COM Jacobian columns of link `l`, as (DOF index, 2-vector) pairs; returns the count.
#[inline]
fn com_columns(
    model: &Model,
    k: &Kinematics,
    l: usize,
    cols: &mut [(usize, V2); MAX_CHAIN + 2],
) -> usize {
    let RootDofs { tx, ty, .. } = model.root_dofs;
    cols[0] = (tx, V2::new(1.0, 0.0));
    cols[1] = (ty, V2::new(0.0, 1.0));
    let link = &model.links[l];
    for (i, &d) in link.chain[..link.chain_len].iter().enumerate() {
        // ∂c/∂q_d = (c − pivot_d)⊥ for a rotation about pivot_d.
        cols[2 + i] = (d, perp(k.com[l] - k.pivot[d]));
    }
    2 + link.chain_len
}

/// M(q) from composite (subtree) sums, as CRBA: for rotational DOFs d ⪯ e (d on e's chain),
/// M_de = Σ_{i∈sub(e)} m_i (c_i − p_d)·(c_i − p_e) + I_i = (J_e − S_e·p_e) − (S_e − m_e p_e)·p_d,
/// with m_e = Σm, S_e = Σm c, J_e = Σ(m|c|² + I) over e's subtree; M_{tx,e} = −(S_e − m_e p_e)_y,
/// M_{ty,e} = (S_e − m_e p_e)_x; M_{tx,tx} = M_{ty,ty} = total mass. Positions relative to the
/// root origin (no cancellation far from the start).
pub fn mass_matrix(model: &Model, k: &Kinematics, m: &mut MatN) {
    mass_matrix_legs(model, leg_links(model) == Some(H0918_LEGS), k, m);
}

/// [`mass_matrix`], told whether the links are [`H0918_LEGS`] (the caller's cached test): the
/// same bits, its subtree sums then in registers ([`subtree_sums`]).
#[inline(always)]
pub fn mass_matrix_legs(model: &Model, h0918: bool, k: &Kinematics, m: &mut MatN) {
    let o = k.origin[0];
    // Per link its own m, m c and m|c|² + I, then the sums over its subtree, each own term
    // after its children's (0 + children + own).
    let (mut ms, mut ss, mut js) = ([0.0; NLINK], [V2::zeros(); NLINK], [0.0; NLINK]);
    for (l, link) in model.links.iter().enumerate() {
        let c = k.com[l] - o;
        ms[l] = link.mass;
        ss[l] = link.mass * c;
        js[l] = link.mass * c.norm_squared() + link.inertia;
    }
    let ms = subtree_sums(model, h0918, &ms, Some(0.0));
    let ss = subtree_sums(model, h0918, &ss, Some(V2::zeros()));
    let js = subtree_sums(model, h0918, &js, Some(0.0));
    // Pivots relative to the root origin, once per DOF.
    let pv: [V2; NDOF] = std::array::from_fn(|d| k.pivot[d] - o);
    // (A whole-matrix store; `fill` walks nalgebra's element iterator.)
    *m = MatN::zeros();
    let RootDofs { tx, ty, .. } = model.root_dofs;
    let mm = m.as_mut_slice(); // column-major: (i, j) at j·N + i
    let mut set = |i: usize, j: usize, v: f64| {
        mm[j * NDOF + i] = v;
        mm[i * NDOF + j] = v;
    };
    set(tx, tx, ms[0]);
    set(ty, ty, ms[0]);
    for (l, link) in model.links.iter().enumerate() {
        // With r_e = S_e − m_e p_e and A_e = J_e − S_e·p_e: M_de = A_e − r_e·p_d.
        let e = link.dof;
        let pe = pv[e];
        let r = ss[l] - ms[l] * pe;
        let a = js[l] - ss[l].dot(&pe);
        set(tx, e, -r.y);
        set(ty, e, r.x);
        for &d in &link.chain[..link.chain_len] {
            set(d, e, a - r.dot(&pv[d]));
        }
    }
}

/// Reference assembly M = Σ_i m_i J_iᵀJ_i + I_i j_iᵀj_i (j_i = 1 on link i's rotational chain).
pub fn mass_matrix_direct(model: &Model, k: &Kinematics, m: &mut MatN) {
    m.fill(0.0);
    let mut cols = [(0usize, V2::zeros()); MAX_CHAIN + 2];
    for (l, link) in model.links.iter().enumerate() {
        let n = com_columns(model, k, l, &mut cols);
        for a in 0..n {
            let (da, ca) = cols[a];
            for (b, &(db, cb)) in cols[..=a].iter().enumerate() {
                // Rotational pairs (index ≥ 2) also carry the rotational inertia.
                let rot = if a >= 2 && b >= 2 { link.inertia } else { 0.0 };
                let v = link.mass * ca.dot(&cb) + rot;
                m[(da, db)] += v;
                if da != db {
                    m[(db, da)] += v;
                }
            }
        }
    }
}

/// Adds −h(q, q̇) to `qf`: gravity and velocity-product forces, Σ_i m_i J_iᵀ(g − a⁽⁰⁾_i).
pub fn add_bias(model: &Model, k: &Kinematics, gravity: f64, qf: &mut VecN) {
    let g = V2::new(0.0, -gravity);
    for (l, link) in model.links.iter().enumerate() {
        k.add_point_force(model, l, k.com[l], link.mass * (g - k.com_acc0[l]), qf);
    }
}

/// Kinetic energy ½ Σ (m|ċ|² + Iθ̇²) [J].
#[inline(always)]
pub fn kinetic_energy(model: &Model, k: &Kinematics) -> f64 {
    model
        .links
        .iter()
        .enumerate()
        .map(|(l, link)| {
            0.5 * (link.mass * k.com_vel[l].norm_squared() + link.inertia * k.omega[l] * k.omega[l])
        })
        .sum()
}

/// Gravitational potential energy Σ m g y_com [J] (zero at y = 0).
#[inline(always)]
pub fn potential_energy(model: &Model, k: &Kinematics, gravity: f64) -> f64 {
    model
        .links
        .iter()
        .enumerate()
        .map(|(l, link)| link.mass * gravity * k.com[l].y)
        .sum()
}

/// Solves (M + h·D) q̈ = rhs, with locked DOFs held at q̈ = 0. None when not positive definite
/// (non-finite state).
///
/// M + hD of the planar biped is an arrow: the legs do not couple (M_ij = 0 for DOFs of different
/// legs; contact damping stays on one foot's root path; limit damping is diagonal). Eliminating
/// each leg's 3×3 block onto the root's (Schur complement, LDLᵀ of 3×3 blocks, no square roots)
/// takes about half the operations of the dense 9×9 Cholesky, and the two legs are independent
/// work. Models of another shape use the dense Cholesky.
pub fn solve(model: &Model, a: MatN, rhs: &VecN) -> Option<VecN> {
    solve_damped(model, leg_chains(model), &a, None, rhs)
}

/// Solves (M + h·D) q̈ = rhs (D and h from `damping` when given) as [`solve`], with the legs
/// `legs` from [`leg_chains`] (cached by the caller). Forms only the entries it reads when no DOF
/// is locked.
#[inline(always)]
pub fn solve_damped(
    model: &Model,
    legs: Option<[[usize; 3]; 2]>,
    m: &MatN,
    damping: Option<(f64, &MatN)>,
    rhs: &VecN,
) -> Option<VecN> {
    let locked = &model.settings.locked;
    let mut b = *rhs;
    if let (Some(legs), false) = (legs, locked.iter().any(|&l| l)) {
        let ok = match damping {
            Some((h, d)) => arrow_solve(
                model.root_dofs,
                &legs,
                |i, j| m[(i, j)] + h * d[(i, j)],
                &mut b,
            ),
            None => arrow_solve(model.root_dofs, &legs, |i, j| m[(i, j)], &mut b),
        };
        return ok.then_some(b);
    }
    let a = match damping {
        Some((h, d)) => m + h * d,
        None => *m,
    };
    let (mut a, mut b) = apply_locks(a, rhs, locked);
    let ok = match legs {
        Some(legs) => arrow_solve(model.root_dofs, &legs, |i, j| a[(i, j)], &mut b),
        None => cholesky_solve(&mut a, &mut b),
    };
    ok.then_some(b)
}

/// The DOFs of the two legs, top down, when the hinges form exactly two chains of three links
/// below the root (H0918: hip, knee, ankle); else None.
pub fn leg_chains(model: &Model) -> Option<[[usize; 3]; 2]> {
    leg_links(model).map(|legs| legs.map(|leg| leg.map(|l| model.links[l].dof)))
}

/// Symmetric 3×3 as (a11, a21, a22, a31, a32, a33).
type Sym3 = [f64; 6];

/// LDLᵀ of a symmetric 3×3: (l21, l31, l32, 1/d1, 1/d2, 1/d3), or None for a pivot ≤ 0 or NaN.
#[inline(always)]
fn ldl3(a: &Sym3) -> Option<[f64; 6]> {
    let [a11, a21, a22, a31, a32, a33] = *a;
    if !(a11 > 0.0) {
        return None;
    }
    let i1 = 1.0 / a11;
    let (l21, l31) = (a21 * i1, a31 * i1);
    let d2 = a22 - l21 * a21;
    if !(d2 > 0.0) {
        return None;
    }
    let i2 = 1.0 / d2;
    let l32 = (a32 - l31 * a21) * i2;
    let d3 = a33 - l31 * a31 - l32 * l32 * d2;
    if !(d3 > 0.0) {
        return None;
    }
    Some([l21, l31, l32, i1, i2, 1.0 / d3])
}

/// x = A⁻¹ b for A = LDLᵀ from [`ldl3`].
#[inline(always)]
fn ldl3_solve(f: &[f64; 6], b: [f64; 3]) -> [f64; 3] {
    let [l21, l31, l32, i1, i2, i3] = *f;
    let z1 = b[0];
    let z2 = b[1] - l21 * z1;
    let z3 = b[2] - l31 * z1 - l32 * z2;
    let x3 = z3 * i3;
    let x2 = z2 * i2 - l32 * x3;
    let x1 = z1 * i1 - l21 * x2 - l31 * x3;
    [x1, x2, x3]
}

/// [A_ℓ B_ℓ; B_ℓᵀ R] x = b for the legs ℓ: S = R − Σ B_ℓᵀA_ℓ⁻¹B_ℓ, x_r = S⁻¹(b_r − Σ B_ℓᵀA_ℓ⁻¹b_ℓ),
/// x_ℓ = A_ℓ⁻¹(b_ℓ − B_ℓ x_r), with A's entries from `at(row, column)` (only row ≥ column in DOF
/// order of blocks: leg rows, root columns). `b` becomes x.
#[inline(always)]
fn arrow_solve(
    root: RootDofs,
    legs: &[[usize; 3]; 2],
    at: impl Fn(usize, usize) -> f64,
    b: &mut VecN,
) -> bool {
    let r = [root.tx, root.ty, root.tilt];
    let mut s: Sym3 = [
        at(r[0], r[0]),
        at(r[1], r[0]),
        at(r[1], r[1]),
        at(r[2], r[0]),
        at(r[2], r[1]),
        at(r[2], r[2]),
    ];
    let mut br = [b[r[0]], b[r[1]], b[r[2]]];
    // Per leg: its factor, A⁻¹B (columns per root DOF) and A⁻¹b.
    let mut keep = [([0.0; 6], [[0.0; 3]; 3], [0.0; 3]); 2];
    for (leg, k) in legs.iter().zip(keep.iter_mut()) {
        let [p, q, t] = *leg;
        let f = match ldl3(&[at(p, p), at(q, p), at(q, q), at(t, p), at(t, q), at(t, t)]) {
            Some(f) => f,
            None => return false,
        };
        // Columns of B (leg rows, root columns) and their solves.
        // (Written out: `array::map` here compiled to out-of-line closure calls.)
        let col = |c: usize| [at(p, c), at(q, c), at(t, c)];
        let bc = [col(r[0]), col(r[1]), col(r[2])];
        let y = [
            ldl3_solve(&f, bc[0]),
            ldl3_solve(&f, bc[1]),
            ldl3_solve(&f, bc[2]),
        ];
        let yb = ldl3_solve(&f, [b[p], b[q], b[t]]);
        let dot = |u: &[f64; 3], v: &[f64; 3]| u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
        // S −= BᵀY (lower triangle), b_r −= Bᵀy.
        s[0] -= dot(&bc[0], &y[0]);
        s[1] -= dot(&bc[1], &y[0]);
        s[2] -= dot(&bc[1], &y[1]);
        s[3] -= dot(&bc[2], &y[0]);
        s[4] -= dot(&bc[2], &y[1]);
        s[5] -= dot(&bc[2], &y[2]);
        for c in 0..3 {
            br[c] -= dot(&bc[c], &yb);
        }
        *k = (f, y, yb);
    }
    let xr = match ldl3(&s) {
        Some(f) => ldl3_solve(&f, br),
        None => return false,
    };
    for c in 0..3 {
        b[r[c]] = xr[c];
    }
    for (leg, (_, y, yb)) in legs.iter().zip(&keep) {
        for (row, &d) in leg.iter().enumerate() {
            b[d] = yb[row] - (y[0][row] * xr[0] + y[1][row] * xr[1] + y[2][row] * xr[2]);
        }
    }
    true
}

/// `nalgebra::Cholesky::new(a)?.solve(b)` for the fixed 9×9, operation for operation (so the
/// result is bit-identical): right-looking column updates y += (−L_jk)·L_ik, √ of the pivot,
/// division of the column below it; forward substitution with axpy updates; back substitution
/// with nalgebra's dot product (8 partial sums for a length-8 tail, else left to right).
/// Without the generic views, bounds checks and copies it costs a third of the instructions.
/// The fallback of [`solve`] and the reference of its tests. Returns false (as `Cholesky::new` returns None) for a zero, negative or NaN pivot.
pub fn cholesky_solve(a: &mut MatN, b: &mut VecN) -> bool {
    const N: usize = NDOF;
    let l = a.as_mut_slice(); // column-major: (row r, column c) at c·N + r
    for j in 0..N {
        for k in 0..j {
            let factor = -l[k * N + j];
            for i in j..N {
                l[j * N + i] = factor * l[k * N + i] + l[j * N + i];
            }
        }
        let diag = l[j * N + j];
        if diag == 0.0 || !(diag >= 0.0) {
            return false;
        }
        let denom = diag.sqrt();
        l[j * N + j] = denom;
        for i in j + 1..N {
            l[j * N + i] /= denom;
        }
    }
    let x = b.as_mut_slice();
    for i in 0..N {
        let coeff = x[i] / l[i * N + i];
        x[i] = coeff;
        for r in i + 1..N {
            x[r] = -coeff * l[i * N + r] + x[r];
        }
    }
    for i in (0..N).rev() {
        let col = &l[i * N + i + 1..i * N + N];
        let tail = &x[i + 1..N];
        let mut dot = 0.0;
        if col.len() >= 8 {
            // nalgebra's unrolled `dotx`: eight accumulators over the first 8, folded pairwise.
            let mut acc = [0.0f64; 8];
            for q in 0..8 {
                acc[q] += col[q] * tail[q];
            }
            dot += acc[0] + acc[4];
            dot += acc[1] + acc[5];
            dot += acc[2] + acc[6];
            dot += acc[3] + acc[7];
            for q in 8..col.len() {
                dot += col[q] * tail[q];
            }
        } else {
            for q in 0..col.len() {
                dot += col[q] * tail[q];
            }
        }
        x[i] = (x[i] - dot) / l[i * N + i];
    }
    true
}

/// Replaces locked rows/columns by the identity (q̈_d = 0; other rows unaffected).
fn apply_locks(mut a: MatN, rhs: &VecN, locked: &[bool; NDOF]) -> (MatN, VecN) {
    let mut b = *rhs;
    for d in 0..NDOF {
        if locked[d] {
            for j in 0..NDOF {
                a[(d, j)] = 0.0;
                a[(j, d)] = 0.0;
            }
            a[(d, d)] = 1.0;
            b[d] = 0.0;
        }
    }
    (a, b)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Deterministic xorshift in [−1, 1).
    fn rng(state: &mut u64) -> f64 {
        *state ^= *state << 13;
        *state ^= *state >> 7;
        *state ^= *state << 17;
        (*state >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }

    /// The subtree sums on H0918's constant link indices are the generic pass's, bit for bit:
    /// the mass matrix and the generalized link wrenches of both H0918 models at random states.
    #[test]
    fn leg_subtree_sums_are_the_generic_bits() {
        let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
        for file in ["models/H0918v3.hfd", "models/opensim/models/H0918v3.osim"] {
            let m = Model::from_file(format!("{root}/{file}")).unwrap();
            assert_eq!(leg_links(&m), Some(H0918_LEGS), "{file}");
            let mut st = 0x9e37_79b9_7f4a_7c15;
            for case in 0..500 {
                let q = VecN::from_fn(|_, _| 2.0 * rng(&mut st));
                let qd = VecN::from_fn(|_, _| 10.0 * rng(&mut st));
                let mut k = Kinematics::default();
                crate::kinematics::kinematics(&m, &q, &qd, &mut k);
                let (mut a, mut b) = (MatN::zeros(), MatN::zeros());
                mass_matrix_legs(&m, true, &k, &mut a);
                mass_matrix_legs(&m, false, &k, &mut b);
                let f = std::array::from_fn(|_| V2::new(rng(&mut st), rng(&mut st)) * 1e3);
                let n = std::array::from_fn(|_| rng(&mut st) * 1e2);
                let (mut qa, mut qb) = (VecN::zeros(), VecN::zeros());
                k.link_wrenches_to_generalized(&m, true, f, n, &mut qa);
                k.link_wrenches_to_generalized(&m, false, f, n, &mut qb);
                let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(a.as_slice()), bits(b.as_slice()), "{file} case {case}");
                assert_eq!(
                    bits(qa.as_slice()),
                    bits(qb.as_slice()),
                    "{file} case {case}"
                );
            }
        }
    }

    #[test]
    fn arrow_elimination_solves_arrow_systems() {
        let m = Model::from_file(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../models/H0918v3.hfd"
        ))
        .unwrap();
        let legs = leg_chains(&m).expect("H0918 has two legs of three hinges");
        let mut st = 0x9e37_79b9_7f4a_7c15;
        let mut worst: f64 = 0.0;
        for case in 0..4000 {
            // SPD with the arrow pattern: Σ ggᵀ over root + one leg, plus a diagonal.
            let mut a = MatN::identity() * (1e-2 + rng(&mut st).abs());
            for _ in 0..10 {
                let leg = legs[(rng(&mut st) > 0.0) as usize];
                let on = |i: usize| i < 3 || leg.contains(&i);
                let g = VecN::from_fn(|i, _| if on(i) { 10.0 * rng(&mut st) } else { 0.0 });
                a += g * g.transpose();
            }
            if case % 9 == 0 {
                let d = [0, 4, 7][case % 3];
                a[(d, d)] = -1.0;
            }
            let b = VecN::from_fn(|_, _| rng(&mut st) * 100.0);
            let mut x = b;
            let ok = arrow_solve(m.root_dofs, &legs, |i, j| a[(i, j)], &mut x);
            let (mut c, mut y) = (a, b);
            assert_eq!(ok, cholesky_solve(&mut c, &mut y), "case {case}");
            if ok {
                let res = (a * x - b).abs().max() / b.abs().max();
                worst = worst.max(res);
                assert!(res < 1e-11, "case {case}: residual {res:e}");
                assert!((x - y).abs().max() <= 1e-9 * y.abs().max(), "case {case}");
            }
        }
        println!("arrow: worst relative residual {worst:e}");
    }

    #[test]
    fn cholesky_is_nalgebras_bit_for_bit() {
        let mut st = 0x2545_f491_4f6c_dd1d;
        for case in 0..2000 {
            // SPD: GᵀG + εI with an arrow-shaped zero pattern in some cases (as M + hD).
            let g = MatN::from_fn(|_, _| rng(&mut st));
            let mut a = g.transpose() * g + MatN::identity() * (1e-3 + rng(&mut st).abs());
            if case % 2 == 0 {
                for r in 3..6 {
                    for c in 6..9 {
                        a[(r, c)] = 0.0;
                        a[(c, r)] = 0.0;
                    }
                }
            }
            if case % 7 == 0 {
                a[(4, 4)] = -1.0; // not positive definite
            }
            let b = VecN::from_fn(|_, _| rng(&mut st) * 100.0);
            let want = nalgebra::linalg::Cholesky::new(a).map(|c| c.solve(&b));
            let (mut l, mut x) = (a, b);
            let ok = cholesky_solve(&mut l, &mut x);
            match want {
                None => assert!(!ok, "case {case}: nalgebra fails, replica succeeds"),
                Some(w) => {
                    assert!(ok, "case {case}");
                    for i in 0..NDOF {
                        assert_eq!(x[i].to_bits(), w[i].to_bits(), "case {case} row {i}");
                    }
                }
            }
        }
    }
}
