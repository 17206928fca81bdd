//! All muscle paths at once, in joint-local coordinates (equations.md §4.1).
//!
//! A segment between two points on one link has a constant length and no moment arm. A segment
//! that crosses joints depends only on the angles of the joints between its two links: both ends
//! are carried up to their lowest common link with one rotation per joint, x_P = a + R(q)(x_C − b)
//! (a, b the joint in parent and child), and every joint passed leaves its pivot-to-point vector w.
//! With Δ the segment in that common frame and L = √(|Δ|² + Δz²):
//! - moment arm r_d = −∂L/∂q_d = (Δ × w_d)/L for a joint on the far end's side, −(Δ × w_d)/L on
//!   the near end's (cross products are the same in any common frame), and 0 for the joints the
//!   two ends share (root, and e.g. the hip for a knee-only muscle: exactly, not up to rounding);
//! - lengthening velocity L̇ = −Σ_d r_d q̇_d.
//!
//! This needs cos and sin of the joint angles (from the link angles) and no world positions,
//! velocities or chain walks. The two shapes of H0918 (the far end one or two joints below the
//! near end's link) have straight-line code on precomputed constants; any other shape takes the
//! general walk. [`crate::forces::path_state`] stays the reference (same values to rounding,
//! `tests::matches_path_state`).

#[cfg(test)]
use crate::forces::PathState;
use crate::kinematics::{cross, Kinematics};
use crate::model::*;

/// Most joints between a segment end and the common link.
const MAX_SIDE: usize = MAX_CHAIN;

/// A crossing whose far end is one joint below the near end's link (`link` is the far link):
/// w = R(q) c1, Δ = c0 + w, r = (c0 × w)/L (Δ × w = c0 × w).
#[derive(Clone, Copy, Debug)]
struct One {
    link: usize,
    /// p_far − b \[m\] (far link frame).
    c1: V2,
    /// a − p_near \[m\] (near link frame).
    c0: V2,
    dz2: f64,
}

/// A crossing whose far end is two joints below (far link `l2`, its parent `l1`):
/// w₂' = R(q₂)c₂, w₁ = R(q₁)(c₁₂ + w₂'), w₂ = R(q₁)w₂', Δ = c0 + w₁.
#[derive(Clone, Copy, Debug)]
struct Two {
    l1: usize,
    l2: usize,
    /// p_far − b₂ \[m\].
    c2: V2,
    /// a₂ − b₁ \[m\].
    c12: V2,
    /// a₁ − p_near \[m\].
    c0: V2,
    dz2: f64,
}

/// Any other crossing: both ends walked up to the common link.
#[derive(Clone, Copy, Debug, Default)]
struct Walk {
    near: Side,
    far: Side,
    dz2: f64,
}

/// One end of a general crossing: its point and the links (joints) up to the common link.
#[derive(Clone, Copy, Debug, Default)]
struct Side {
    p: V2,
    links: [usize; MAX_SIDE],
    n: usize,
}

/// Where a crossing's length and moment arms go.
#[derive(Clone, Copy, Debug)]
struct Dest {
    muscle: usize,
    /// First of its moment-arm terms in `PathGeometry::terms` (far joints first, bottom up).
    term: usize,
}

/// Compiled path tables and the results of the last evaluation.
#[derive(Clone, Debug, Default)]
pub(crate) struct PathGeometry {
    ones: Vec<(One, Dest)>,
    twos: Vec<(Two, Dest)>,
    walks: Vec<(Walk, Dest)>,
    /// Per muscle: summed length of its one-link segments \[m\].
    fixed: Vec<f64>,
    /// Per moment-arm term: (muscle, DOF).
    pub terms: Vec<(usize, usize)>,
    /// Per link: hinge point in the parent and in the link frame \[m\], and the hinge DOF.
    joint_in_parent: [V2; NLINK],
    joint_in_child: [V2; NLINK],
    dof: [usize; NLINK],
    // ---- results ----
    /// Per muscle: MTU length \[m\] and lengthening velocity [m/s].
    pub length: Vec<f64>,
    pub velocity: Vec<f64>,
    /// Per term: the moment arm r [m] of `terms[i]`.
    pub moment_arm: Vec<f64>,
}

/// The links from `l` up to (excluding) its ancestor `top`, bottom first.
fn side(model: &Model, l: usize, top: usize, p: V2) -> Side {
    let mut s = Side {
        p,
        ..Default::default()
    };
    let mut c = l;
    while c != top {
        s.links[s.n] = c;
        s.n += 1;
        c = model.links[c].parent.expect("top is an ancestor");
    }
    s
}

/// Lowest common ancestor of links `a` and `b` (the root at worst).
fn common_link(model: &Model, a: usize, b: usize) -> usize {
    let depth = |mut l: usize| {
        let mut d = 0;
        while let Some(p) = model.links[l].parent {
            l = p;
            d += 1;
        }
        d
    };
    let (mut a, mut b) = (a, b);
    let (mut da, mut db) = (depth(a), depth(b));
    while da > db {
        a = model.links[a].parent.unwrap();
        da -= 1;
    }
    while db > da {
        b = model.links[b].parent.unwrap();
        db -= 1;
    }
    while a != b {
        a = model.links[a].parent.unwrap();
        b = model.links[b].parent.unwrap();
    }
    a
}

impl PathGeometry {
    /// Tables for `model.paths`.
    pub fn new(model: &Model) -> Self {
        let mut g = PathGeometry::default();
        g.update(model);
        g
    }

    /// Rebuilds the tables (after the model's paths changed); reuses the allocations.
    pub fn update(&mut self, model: &Model) {
        self.ones.clear();
        self.twos.clear();
        self.walks.clear();
        self.fixed.clear();
        self.terms.clear();
        for (l, link) in model.links.iter().enumerate() {
            self.joint_in_parent[l] = link.joint_in_parent;
            self.joint_in_child[l] = link.joint_in_child;
            self.dof[l] = link.dof;
        }
        for (m, path) in model.paths.iter().enumerate() {
            let mut fixed = 0.0;
            for w in path.points[..path.len].windows(2) {
                let (a, b) = (&w[0], &w[1]);
                let dz = b.z - a.z;
                if a.link == b.link {
                    fixed += ((b.pos - a.pos).norm_squared() + dz * dz).sqrt();
                    continue;
                }
                let top = common_link(model, a.link, b.link);
                let (near, far) = (
                    side(model, a.link, top, a.pos),
                    side(model, b.link, top, b.pos),
                );
                let dest = Dest {
                    muscle: m,
                    term: self.terms.len(),
                };
                for &l in far.links[..far.n].iter().chain(&near.links[..near.n]) {
                    self.terms.push((m, self.dof[l]));
                }
                let (jp, jc) = (&self.joint_in_parent, &self.joint_in_child);
                match (near.n, far.n) {
                    (0, 1) => {
                        let l = far.links[0];
                        let one = One {
                            link: l,
                            c1: b.pos - jc[l],
                            c0: jp[l] - a.pos,
                            dz2: dz * dz,
                        };
                        self.ones.push((one, dest));
                    }
                    (0, 2) => {
                        let (l2, l1) = (far.links[0], far.links[1]);
                        let two = Two {
                            l1,
                            l2,
                            c2: b.pos - jc[l2],
                            c12: jp[l2] - jc[l1],
                            c0: jp[l1] - a.pos,
                            dz2: dz * dz,
                        };
                        self.twos.push((two, dest));
                    }
                    _ => self.walks.push((
                        Walk {
                            near,
                            far,
                            dz2: dz * dz,
                        },
                        dest,
                    )),
                }
            }
            self.fixed.push(fixed);
        }
        let nm = model.paths.len();
        self.length.resize(nm, 0.0);
        self.velocity.resize(nm, 0.0);
        self.moment_arm.resize(self.terms.len(), 0.0);
    }

    /// Lengths, velocities and moment arms of every muscle at kinematics `k` and joint
    /// velocities `qd` (into `length`, `velocity`, `moment_arm`).
    #[inline(always)]
    pub fn eval(&mut self, model: &Model, k: &Kinematics, qd: &VecN) {
        // cos, sin of each hinge angle q = θ_child − θ_parent from the link angles.
        let mut cs = [(1.0, 0.0); NLINK];
        for (l, link) in model.links.iter().enumerate() {
            if let Some(p) = link.parent {
                let ((c1, s1), (c0, s0)) = (k.cs[l], k.cs[p]);
                cs[l] = (c1 * c0 + s1 * s0, s1 * c0 - c1 * s0);
            }
        }
        self.length.copy_from_slice(&self.fixed);
        self.velocity.fill(0.0);
        let (len, r) = (&mut self.length, &mut self.moment_arm);
        for (c, dst) in &self.ones {
            let w = rot(cs[c.link], c.c1);
            let d = c.c0 + w;
            let l = (d.norm_squared() + c.dz2).sqrt();
            len[dst.muscle] += l;
            r[dst.term] = cross(c.c0, w) / l;
        }
        for (c, dst) in &self.twos {
            let w2p = rot(cs[c.l2], c.c2);
            let (w1, w2) = (rot(cs[c.l1], c.c12 + w2p), rot(cs[c.l1], w2p));
            let d = c.c0 + w1;
            let l = (d.norm_squared() + c.dz2).sqrt();
            len[dst.muscle] += l;
            let inv = 1.0 / l;
            r[dst.term] = cross(d, w2) * inv;
            r[dst.term + 1] = cross(c.c0, w1) * inv;
        }
        let (mut wa, mut wb) = ([V2::zeros(); MAX_SIDE], [V2::zeros(); MAX_SIDE]);
        for (c, dst) in &self.walks {
            let joints = (&self.joint_in_parent, &self.joint_in_child);
            let xa = lift(joints, &c.near, &cs, &mut wa);
            let xb = lift(joints, &c.far, &cs, &mut wb);
            let d = xb - xa;
            let l = (d.norm_squared() + c.dz2).sqrt();
            len[dst.muscle] += l;
            let inv = 1.0 / l;
            let ws = wb[..c.far.n].iter().map(|w| cross(d, *w) * inv);
            let ws = ws.chain(wa[..c.near.n].iter().map(|w| -cross(d, *w) * inv));
            for (t, v) in ws.enumerate() {
                r[dst.term + t] = v;
            }
        }
        for (&(m, dof), &rt) in self.terms.iter().zip(r.iter()) {
            self.velocity[m] -= rt * qd[dof];
        }
    }

    /// Muscle `m`'s path state from the last evaluation (dense moment-arm vector).
    #[cfg(test)]
    pub fn state(&self, m: usize) -> PathState {
        let mut ps = PathState {
            length: self.length[m],
            velocity: self.velocity[m],
            moment_arm: VecN::zeros(),
        };
        for (&(mm, dof), &rt) in self.terms.iter().zip(&self.moment_arm) {
            if mm == m {
                ps.moment_arm[dof] += rt;
            }
        }
        ps
    }
}

/// Carries `s`'s point up to the common link (joint points `jp`, `jc` per link): returns its
/// position there and leaves in `w[i]` the pivot-to-point vector of joint `s.links[i]`, in the
/// common frame.
#[inline]
fn lift(
    (jp, jc): (&[V2; NLINK], &[V2; NLINK]),
    s: &Side,
    cs: &[(f64, f64); NLINK],
    w: &mut [V2; MAX_SIDE],
) -> V2 {
    let mut x = s.p;
    for i in 0..s.n {
        let l = s.links[i];
        for wj in &mut w[..i] {
            *wj = rot(cs[l], *wj);
        }
        w[i] = rot(cs[l], x - jc[l]);
        x = jp[l] + w[i];
    }
    x
}

/// R(q)v for a stored (cos q, sin q).
#[inline(always)]
fn rot((c, s): (f64, f64), v: V2) -> V2 {
    V2::new(c * v.x - s * v.y, s * v.x + c * v.y)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::forces::path_state;
    use crate::kinematics::kinematics;

    fn check(m: &Model, label: &str) {
        let mut g = PathGeometry::new(m);
        let mut st = 0x853c_49e6_748f_ea9bu64;
        let mut rnd = || {
            st ^= st << 13;
            st ^= st >> 7;
            st ^= st << 17;
            (st >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        };
        let mut k = Kinematics::default();
        let mut worst = [0.0f64; 3];
        for _ in 0..2000 {
            let mut q = VecN::from_fn(|_, _| 1.5 * rnd());
            q[m.root_dofs.tx] = 30.0 * rnd(); // far from the origin
            let qd = VecN::from_fn(|_, _| 8.0 * rnd());
            kinematics(m, &q, &qd, &mut k);
            g.eval(m, &k, &qd);
            for (i, p) in m.paths.iter().enumerate() {
                let want = path_state(m, p, &k);
                let got = g.state(i);
                let dr = (got.moment_arm - want.moment_arm).abs().max();
                worst[0] = worst[0].max((got.length - want.length).abs());
                worst[1] = worst[1].max((got.velocity - want.velocity).abs());
                worst[2] = worst[2].max(dr);
                // The reference works in world coordinates up to 30 m out: ~1e-14 of rounding.
                assert!(
                    (got.length - want.length).abs() < 1e-13,
                    "{label} {i} length"
                );
                assert!(
                    (got.velocity - want.velocity).abs() < 1e-12,
                    "{label} {i} velocity"
                );
                assert!(dr < 1e-13, "{label} {i} moment arms {dr}");
                // Joints the path does not cross have no moment arm, exactly.
                for d in 0..NDOF {
                    if want.moment_arm[d].abs() < 1e-12 {
                        assert_eq!(got.moment_arm[d], 0.0, "{label} {i} dof {d}");
                    }
                }
            }
        }
        println!(
            "{label}: worst |Δ| length {:e} m, velocity {:e} m/s, moment arm {:e} m",
            worst[0], worst[1], worst[2]
        );
    }

    #[test]
    fn matches_path_state() {
        let m = Model::from_file(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../models/H0918v3.hfd"
        ))
        .unwrap();
        let g = PathGeometry::new(&m);
        assert_eq!((g.ones.len(), g.twos.len(), g.walks.len()), (16, 4, 0));
        check(&m, "H0918");
        // Reversed paths (distal origin) and paths across both legs take the general walk.
        let mut r = m.clone();
        for p in &mut r.paths {
            p.points[..p.len].reverse();
        }
        let (tib_r, tib_l) = (r.paths[1].points[2], r.paths[10].points[2]);
        let p = &mut r.paths[0];
        p.points[p.len] = tib_l;
        p.points[p.len + 1] = tib_r;
        p.len += 2;
        let g = PathGeometry::new(&r);
        assert!(g.walks.len() >= 20, "{}", g.walks.len());
        check(&r, "reversed");
    }
}
