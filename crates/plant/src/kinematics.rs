//! Planar forward kinematics of the link tree (equations.md §1.2): link angles, frame origins,
//! COMs, their velocities and velocity-product (centripetal) accelerations, DOF pivots; and the
//! mapping of world point forces to generalized forces, Q = Jᵀf.

use crate::model::*;

/// Kinematic quantities of all links for one (q, q̇). Plain data, `Copy`.
#[derive(Clone, Copy, Debug, Default)]
pub struct Kinematics {
    /// Absolute link angle θ [rad].
    pub theta: [f64; NLINK],
    /// Absolute angular velocity θ̇ [rad/s].
    pub omega: [f64; NLINK],
    /// cos θ, sin θ [-].
    pub cs: [(f64, f64); NLINK],
    /// Link frame origin in world [m].
    pub origin: [V2; NLINK],
    /// Link frame origin velocity [m/s].
    pub origin_vel: [V2; NLINK],
    /// Origin acceleration at q̈ = 0 (velocity products only) [m/s²].
    pub origin_acc0: [V2; NLINK],
    /// Link COM in world [m].
    pub com: [V2; NLINK],
    /// Link COM velocity [m/s].
    pub com_vel: [V2; NLINK],
    /// COM acceleration at q̈ = 0 [m/s²].
    pub com_acc0: [V2; NLINK],
    /// World pivot of each rotational DOF (the joint point; the root origin for the tilt) [m].
    pub pivot: [V2; NDOF],
}

/// R(θ)·v for a stored (cos θ, sin θ).
#[inline]
pub fn rot((c, s): (f64, f64), v: V2) -> V2 {
    V2::new(c * v.x - s * v.y, s * v.x + c * v.y)
}

/// Perpendicular s⊥ = (−s_y, s_x).
#[inline]
pub fn perp(v: V2) -> V2 {
    V2::new(-v.y, v.x)
}

/// z-component of the 2-D cross product a × b.
#[inline]
pub fn cross(a: V2, b: V2) -> f64 {
    a.x * b.y - a.y * b.x
}

/// The links of a model that is a root (link 0) and exactly two chains of three links below it
/// (H0918: thigh, shank, foot), each chain top down, in the order of their tops.
pub type LegLinks = [[usize; 3]; 2];

/// The model's [`LegLinks`], or None for a tree of another shape.
pub fn leg_links(model: &Model) -> Option<LegLinks> {
    let mut legs = [[0usize; 3]; 2];
    let mut n = 0;
    let child = |p: usize| {
        let mut it = (0..NLINK).filter(move |&l| model.links[l].parent == Some(p));
        match (it.next(), it.next()) {
            (Some(c), None) => Some(Some(c)),
            (None, _) => Some(None),
            _ => None, // branches
        }
    };
    if model.links[0].parent.is_some() {
        return None;
    }
    for top in (1..NLINK).filter(|&l| model.links[l].parent == Some(0)) {
        if n == 2 {
            return None;
        }
        let mid = child(top)??;
        let low = child(mid)??;
        if child(low)?.is_some() {
            return None;
        }
        legs[n] = [top, mid, low];
        n += 1;
    }
    (n == 2).then_some(legs)
}

/// The [`LegLinks`] of H0918 (`.hfd` and `.osim`): pelvis, then each leg's thigh, shank and
/// foot in turn; [`subtree_sums`] has straight-line code for it.
pub const H0918_LEGS: LegLinks = [[1, 2, 3], [4, 5, 6]];

/// Sums over each link's subtree of `own` (per link), gathered children first: from the last
/// link down (parents precede children, so each subtree is complete when it is added to its
/// parent), x[parent] += x[l]. With `zero` the sums start from it and each link's own term is
/// added after its children's (0 + children + own), else they start from the own term (own +
/// children). The order of the additions, so the bits, is fixed by the link order. `h0918`:
/// the links are [`H0918_LEGS`] (the caller's cached `leg_links(model) == Some(H0918_LEGS)`):
/// the same additions on constant indices, in registers, without the generic pass's chain of
/// stores and reloads through the array (the gathers of the bias forces and the mass matrix).
#[inline(always)]
pub fn subtree_sums<T: Copy + std::ops::Add<Output = T>>(
    model: &Model,
    h0918: bool,
    own: &[T; NLINK],
    zero: Option<T>,
) -> [T; NLINK] {
    let o = own;
    match (h0918, zero) {
        (true, Some(z)) => {
            let (x3, x6) = (z + o[3], z + o[6]);
            let (x2, x5) = ((z + x3) + o[2], (z + x6) + o[5]);
            let (x1, x4) = ((z + x2) + o[1], (z + x5) + o[4]);
            // The root gathers the later top (4) first.
            [((z + x4) + x1) + o[0], x1, x2, x3, x4, x5, x6]
        }
        (true, None) => {
            let (x2, x5) = (o[2] + o[3], o[5] + o[6]);
            let (x1, x4) = (o[1] + x2, o[4] + x5);
            [(o[0] + x4) + x1, x1, x2, o[3], x4, x5, o[6]]
        }
        (false, _) => {
            let mut x = match zero {
                Some(z) => [z; NLINK],
                None => *own,
            };
            for l in (0..NLINK).rev() {
                if zero.is_some() {
                    x[l] = x[l] + own[l];
                }
                if let Some(p) = model.links[l].parent {
                    x[p] = x[p] + x[l];
                }
            }
            x
        }
    }
}

/// (q, q̇) ⇒ link angles, origins, COMs, velocities, centripetal accelerations, DOF pivots.
/// The link angles' sines and cosines come from one SIMD call (`lanes::sincos`, within
/// 1 ulp of libm).
#[inline(always)]
pub fn kinematics(model: &Model, q: &VecN, qd: &VecN, k: &mut Kinematics) {
    let RootDofs { tx, ty, tilt } = model.root_dofs;
    // θ_T = φ, θ_i = θ_p + q_i (equations.md §1.1–1.2), then all (cos θ, sin θ) at once.
    let mut th = [0.0; 8];
    for (l, link) in model.links.iter().enumerate() {
        th[l] = match link.parent {
            None => q[tilt],
            Some(p) => th[p] + q[link.dof],
        };
    }
    let (mut sn, mut cs) = ([0.0; 8], [0.0; 8]);
    lanes::sincos(lanes::short_arch(), &th, &mut sn, &mut cs);
    for (l, link) in model.links.iter().enumerate() {
        k.theta[l] = th[l];
        k.cs[l] = (cs[l], sn[l]);
        match link.parent {
            None => {
                // The root origin is (pelvis_tx, pelvis_ty) (equations.md §1.1).
                k.omega[l] = qd[tilt];
                k.origin[l] = V2::new(q[tx], q[ty]);
                k.origin_vel[l] = V2::new(qd[tx], qd[ty]);
                k.origin_acc0[l] = V2::zeros();
                k.pivot[tilt] = k.origin[l];
            }
            Some(p) => {
                // o_i = o_p + R(θ_p)a_i − R(θ_i)b_i; a⁽⁰⁾ = −Σ θ̇²ℓ (§1.2).
                k.omega[l] = k.omega[p] + qd[link.dof];
                let ra = rot(k.cs[p], link.joint_in_parent);
                let rb = rot(k.cs[l], link.joint_in_child);
                let joint = k.origin[p] + ra;
                k.pivot[link.dof] = joint;
                k.origin[l] = joint - rb;
                k.origin_vel[l] = k.origin_vel[p] + k.omega[p] * perp(ra) - k.omega[l] * perp(rb);
                k.origin_acc0[l] =
                    k.origin_acc0[p] - k.omega[p] * k.omega[p] * ra + k.omega[l] * k.omega[l] * rb;
            }
        }
        let rc = rot(k.cs[l], link.com);
        k.com[l] = k.origin[l] + rc;
        k.com_vel[l] = k.origin_vel[l] + k.omega[l] * perp(rc);
        k.com_acc0[l] = k.origin_acc0[l] - k.omega[l] * k.omega[l] * rc;
    }
}

impl Kinematics {
    /// Link angular velocities and COM velocities (ω, v) for each of the generalized
    /// velocities `qd` at this pose: [`kinematics`]'s velocity part, operation for operation,
    /// without the pose, the sines and cosines or the accelerations, and with each lever arm
    /// rotated once for all of `qd` (the integrator's error maps q-space errors to the links
    /// this way, `step::body_error`).
    #[inline(always)]
    pub fn link_velocities<const N: usize>(
        &self,
        model: &Model,
        qd: [&VecN; N],
    ) -> [([f64; NLINK], [V2; NLINK]); N] {
        let RootDofs { tx, ty, tilt } = model.root_dofs;
        let mut out = [([0.0; NLINK], [V2::zeros(); NLINK]); N];
        let mut origin_vel = [[V2::zeros(); NLINK]; N];
        for (l, link) in model.links.iter().enumerate() {
            match link.parent {
                None => {
                    for i in 0..N {
                        out[i].0[l] = qd[i][tilt];
                        origin_vel[i][l] = V2::new(qd[i][tx], qd[i][ty]);
                    }
                }
                Some(p) => {
                    let ra = rot(self.cs[p], link.joint_in_parent);
                    let rb = rot(self.cs[l], link.joint_in_child);
                    for i in 0..N {
                        let omega = &mut out[i].0;
                        omega[l] = omega[p] + qd[i][link.dof];
                        let ov = &mut origin_vel[i];
                        ov[l] = ov[p] + omega[p] * perp(ra) - omega[l] * perp(rb);
                    }
                }
            }
            let rc = rot(self.cs[l], link.com);
            for i in 0..N {
                let (omega, com_vel) = &mut out[i];
                com_vel[l] = origin_vel[i][l] + omega[l] * perp(rc);
            }
        }
        out
    }

    /// World position of a point fixed in link `l` at `local` [m].
    #[inline]
    pub fn point(&self, l: usize, local: V2) -> V2 {
        self.origin[l] + rot(self.cs[l], local)
    }

    /// World velocity of the link-`l` material point currently at world `x` [m/s].
    #[inline]
    pub fn velocity_at(&self, l: usize, x: V2) -> V2 {
        self.origin_vel[l] + self.omega[l] * perp(x - self.origin[l])
    }

    /// Adds the generalized force of a world force `f` [N] applied at world point `x` on link
    /// `l`: Q_tx += f_x, Q_ty += f_y, Q_d += (x − pivot_d) × f for each rotational DOF d on
    /// the chain (Q = Jᵀf, equations.md §1.3).
    #[inline]
    pub fn add_point_force(&self, model: &Model, l: usize, x: V2, f: V2, qf: &mut VecN) {
        let RootDofs { tx, ty, .. } = model.root_dofs;
        qf[tx] += f.x;
        qf[ty] += f.y;
        let link = &model.links[l];
        for &d in &link.chain[..link.chain_len] {
            qf[d] += cross(x - self.pivot[d], f);
        }
    }

    /// As [`Kinematics::add_point_force`] on the hinge DOFs only (chain[0] is the root tilt):
    /// for internal force pairs (muscles) the root terms cancel exactly, Σf = 0 and
    /// Σ(x − o)×f = (x_a − x_b)×ê = 0.
    #[inline]
    pub fn add_point_force_hinges(&self, model: &Model, l: usize, x: V2, f: V2, qf: &mut VecN) {
        let link = &model.links[l];
        for &d in &link.chain[1..link.chain_len] {
            qf[d] += cross(x - self.pivot[d], f);
        }
    }

    /// Q = Σ_l J_lᵀ(f_l, n_l) of per-link resultant forces `f` [N] and moments `n` about the root
    /// origin [N·m] (n = Σ (x − o) × f over the link's point forces): Q_tx, Q_ty = Σ f, and for
    /// the hinge d of link e, Q_d = N_e − (p_d − o) × F_e with (F_e, N_e) summed over e's subtree.
    /// One pass over the links instead of one chain walk per force (equations.md §1.3).
    /// `h0918`: the links are [`H0918_LEGS`] (the same bits; see [`subtree_sums`]).
    #[inline(always)]
    pub fn link_wrenches_to_generalized(
        &self,
        model: &Model,
        h0918: bool,
        f: [V2; NLINK],
        n: [f64; NLINK],
        q: &mut VecN,
    ) {
        // Each link's own force and moment, then its children's (own + children).
        let f = subtree_sums(model, h0918, &f, None);
        let n = subtree_sums(model, h0918, &n, None);
        let o = self.origin[0];
        let RootDofs { tx, ty, .. } = model.root_dofs;
        q[tx] = f[0].x;
        q[ty] = f[0].y;
        for (l, link) in model.links.iter().enumerate() {
            q[link.dof] = n[l] - cross(self.pivot[link.dof] - o, f[l]);
        }
    }

    /// Adds the generalized force of a pure torque τ [N·m] on link `l`: Q_d += τ on its chain.
    #[inline]
    pub fn add_torque(&self, model: &Model, l: usize, tau: f64, qf: &mut VecN) {
        let link = &model.links[l];
        for &d in &link.chain[..link.chain_len] {
            qf[d] += tau;
        }
    }
}
