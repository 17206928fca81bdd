//! Applied forces: joint limits (Hyfydy `planar_joint_force_pnld`, equations.md §2.1),
//! Hunt–Crossley sphere–plane and sphere–box contact with Hollars or regularized-Coulomb
//! friction (§3), and
//! 3-D point-path muscle geometry (length, lengthening velocity, moment arms, §4.1).
//! Each force also reports its velocity derivative for the linearly-implicit damping matrix D.

use crate::kinematics::{cross, Kinematics};
use crate::model::*;

/// Limit torque and its damping slope for one hinge.
///
/// θ = penetration beyond [min, max]; τ = −k_α θ (1 + k_ω θ̇_pen)₊ with θ̇_pen = q̇·sign θ, the
/// sign-consistent reading of the manual's τ = −k_α θ(1 + k_ω ω) (equations.md §2.1).
/// Returns (τ [N·m], −∂τ/∂q̇ [N·m·s/rad] ≥ 0).
#[inline(always)]
pub fn limit_torque(lim: &Limit, q: f64, qd: f64) -> (f64, f64) {
    let theta = if q < lim.min {
        q - lim.min
    } else if q > lim.max {
        q - lim.max
    } else {
        return (0.0, 0.0);
    };
    let pen_rate = qd * theta.signum();
    let factor = 1.0 + lim.damping * pen_rate;
    if factor <= 0.0 {
        return (0.0, 0.0);
    }
    let tau = -lim.stiffness * theta * factor;
    (tau, lim.stiffness * theta.abs() * lim.damping)
}

/// Contact result for one sphere.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactForce {
    /// Penetration depth d [m] (≤ 0: no contact).
    pub depth: f64,
    /// Contact point in world [m] (mid-penetration, Simbody convention).
    pub point: V2,
    /// Unit contact normal, from the surface towards the sphere [-].
    pub n: V2,
    /// Force on the foot, world frame [N].
    pub force: V2,
    /// Normal force F_n ≥ 0 [N].
    pub normal: f64,
    /// Tangential slip velocity v_t [m/s].
    pub slip: f64,
    /// −∂F_n/∂v_n [N·s/m] (normal damping slope, ≥ 0).
    pub dn: f64,
    /// −∂F_t/∂v_t [N·s/m] (friction slope, clamped ≥ 0).
    pub dt: f64,
}

/// Hunt–Crossley sphere–plane force (equations.md §3.2): F_n = (k_eff d)^{3/2}(1 + 1.5 c ḋ),
/// ḋ = −v_n, clamped ≥ 0; friction per `friction` (§3.3).
#[inline(always)]
pub fn contact_force(
    c: &ContactSphere,
    g: &Ground,
    friction: &Friction,
    k: &Kinematics,
) -> ContactForce {
    let center = k.point(c.link, c.center);
    let n = g.normal;
    let depth = c.radius - n.dot(&(center - g.point));
    surface_force(c, &c.law(), center, n, depth, friction, k)
}

/// Sphere–box contact (`GroundBox`, planar): the same law as [`contact_force`] with the normal
/// and depth of the closest feature. With d_i = n_i·(x − p_i) the signed distances of the
/// sphere centre x from the four face planes: outside two adjacent faces (a corner region) the
/// normal points from the corner to x and the depth is r − |x − corner|; otherwise the face
/// with the largest d_i gives n = n_i and depth r − d_i (also for a centre inside the box). A
/// face is evaluated exactly as a plane through its point, so the flat terrain piece
/// ([`GroundBox::on_plane`]) gives the plane's bits.
#[inline(always)]
pub fn box_contact(
    c: &ContactSphere,
    law: &ContactLaw,
    b: &GroundBox,
    friction: &Friction,
    k: &Kinematics,
) -> ContactForce {
    let center = k.point(c.link, c.center);
    let d: [f64; 4] = std::array::from_fn(|i| b.normal[i].dot(&(center - b.face[i])));
    let (fy, fx) = (
        if d[0] >= d[2] { 0 } else { 2 },
        if d[1] >= d[3] { 1 } else { 3 },
    );
    let face = if d[fy] >= d[fx] { fy } else { fx };
    if d[face] >= c.radius {
        // Beyond one face plane by a radius or more: no contact (the common case).
        return ContactForce {
            depth: c.radius - d[face],
            point: center - b.normal[face] * c.radius,
            n: b.normal[face],
            ..Default::default()
        };
    }
    let (n, depth) = if d[fy] > 0.0 && d[fx] > 0.0 {
        let corner = b.corner_of(fy, fx);
        let v = center - corner;
        let dist = v.norm();
        if dist >= c.radius || dist == 0.0 {
            return ContactForce {
                depth: c.radius - dist,
                point: center - b.normal[face] * c.radius,
                n: b.normal[face],
                ..Default::default()
            };
        }
        (v / dist, c.radius - dist)
    } else {
        (b.normal[face], c.radius - d[face])
    };
    surface_force(c, law, center, n, depth, friction, k)
}

/// Every contact of sphere `i`, each passed to `each`: first the ground's, then one per `.hfd`
/// box (with [`Settings::collide_objects`], as Hyfydy sums every colliding pair). The ground
/// is the plane (where it is a surface) and the terrain pieces together, one surface: the
/// deepest of their contacts counts, so that a sphere across a kink or a step edge is not
/// pushed twice (the max of the depths is continuous, and so is its normal). Returns the
/// deepest contact, the sphere's record in `Data::contacts`.
#[inline(always)]
pub fn sphere_contacts(
    model: &Model,
    i: usize,
    k: &Kinematics,
    mut each: impl FnMut(&ContactForce),
) -> ContactForce {
    let c = &model.contacts[i];
    let set = &model.settings;
    let deeper = |a: &Option<ContactForce>, b: &ContactForce| a.is_none_or(|a| b.depth > a.depth);
    let mut rec = model
        .terrain
        .plane_contact
        .then(|| contact_force(c, &model.ground, &set.friction, k));
    for b in model.terrain.boxes.iter().filter(|b| b.ground) {
        if let Some(law) = &b.law[i] {
            let cf = box_contact(c, law, b, &set.friction, k);
            if deeper(&rec, &cf) {
                rec = Some(cf);
            }
        }
    }
    if let Some(g) = &rec {
        each(g);
    }
    if set.collide_objects {
        for b in model.terrain.boxes.iter().filter(|b| !b.ground) {
            if let Some(law) = &b.law[i] {
                let cf = box_contact(c, law, b, &set.friction, k);
                each(&cf);
                if deeper(&rec, &cf) {
                    rec = Some(cf);
                }
            }
        }
    }
    rec.unwrap_or_default()
}

/// The Hunt–Crossley force on sphere `c` against a surface of unit normal `n` (towards the
/// sphere) at penetration `depth` [m], for the sphere centre `center` [m].
#[inline(always)]
fn surface_force(
    c: &ContactSphere,
    law: &ContactLaw,
    center: V2,
    n: V2,
    depth: f64,
    friction: &Friction,
    k: &Kinematics,
) -> ContactForce {
    if depth <= 0.0 {
        return ContactForce {
            depth,
            point: center - n * c.radius,
            n,
            ..Default::default()
        };
    }
    let point = center - n * (c.radius - 0.5 * depth);
    let v = k.velocity_at(c.link, point);
    let t = V2::new(n.y, -n.x);
    let (vn, vt) = (n.dot(&v), t.dot(&v));
    let kd = law.k_eff * depth;
    let elastic = kd * kd.sqrt(); // (k d)^{3/2}
    let fn_raw = elastic * (1.0 - 1.5 * law.damping * vn);
    if fn_raw <= 0.0 {
        return ContactForce {
            depth,
            point,
            n,
            slip: vt,
            ..Default::default()
        };
    }
    let dn = 1.5 * law.damping * elastic;
    let speed = vt.abs();
    let (mag, slope) = match *friction {
        Friction::Hollars {
            transition_velocity: vtr,
            viscous,
        } => {
            // F_t = F_n[min(s,1)(μ_d + 2(μ_s−μ_d)/(1+s²)) + μ_v v], s = v/v_tr.
            let s = speed / vtr;
            let dmu = law.mu_static - law.mu_dynamic;
            let q = 1.0 / (1.0 + s * s);
            let (m, dm) = if s < 1.0 {
                (
                    s * (law.mu_dynamic + 2.0 * dmu * q),
                    (law.mu_dynamic + 2.0 * dmu * (1.0 - s * s) * q * q) / vtr,
                )
            } else {
                (law.mu_dynamic + 2.0 * dmu * q, -4.0 * dmu * s * q * q / vtr)
            };
            (fn_raw * (m + viscous * speed), fn_raw * (dm + viscous))
        }
        Friction::RegularizedCoulomb { viscosity } => {
            let cap = law.mu_static * fn_raw;
            if viscosity * speed < cap {
                (viscosity * speed, viscosity)
            } else {
                (cap, 0.0)
            }
        }
    };
    let ft = -vt.signum() * mag;
    ContactForce {
        depth,
        point,
        n,
        force: n * fn_raw + t * ft,
        normal: fn_raw,
        slip: vt,
        dn,
        dt: slope.max(0.0),
    }
}

/// Geometry of one muscle path at (q, q̇).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PathState {
    /// MTU length L = Σ|Δ_k| in 3-D [m].
    pub length: f64,
    /// Lengthening velocity L̇ [m/s].
    pub velocity: f64,
    /// Moment arms r = −∂L/∂q [m | -] (the generalized force of unit tension).
    pub moment_arm: VecN,
}

/// L = Σ_k √(Δx² + Δy² + Δz²) with constant Δz; L̇ = Σ ê_k^{xy}·(v_{k+1} − v_k);
/// r_j = −∂L/∂q_j from unit forces ±ê_k at consecutive points on different links (§4.1).
pub fn path_state(model: &Model, path: &MusclePath, k: &Kinematics) -> PathState {
    let mut out = PathState::default();
    let p0 = &path.points[0];
    let mut x_prev = k.point(p0.link, p0.pos);
    let mut v_prev = k.velocity_at(p0.link, x_prev);
    for i in 1..path.len {
        let (a, b) = (&path.points[i - 1], &path.points[i]);
        let x = k.point(b.link, b.pos);
        let v = k.velocity_at(b.link, x);
        let dxy = x - x_prev;
        let dz = b.z - a.z;
        let len = (dxy.norm_squared() + dz * dz).sqrt();
        out.length += len;
        if len > 0.0 {
            let e = dxy / len;
            out.velocity += e.dot(&(v - v_prev));
            if a.link != b.link {
                // Tension pulls point i−1 along +ê and point i along −ê (root terms cancel).
                k.add_point_force_hinges(model, a.link, x_prev, e, &mut out.moment_arm);
                k.add_point_force_hinges(model, b.link, x, -e, &mut out.moment_arm);
            }
        }
        x_prev = x;
        v_prev = v;
    }
    out
}

/// Centre of pressure on the ground plane of forces `f_i` at points `p_i`: the point on the
/// plane about which the forces have no moment, x = Σ(p×f)/Σf_n along the plane (for y = 0:
/// x = Σ(p_x f_y − p_y f_x)/Σ f_y). Returns None when the total normal force is ≤ 0.
pub fn centre_of_pressure(g: &Ground, forces: &[(V2, V2)]) -> Option<V2> {
    let n = g.normal;
    let t = V2::new(n.y, -n.x);
    let mut fnorm = 0.0;
    let mut moment = 0.0;
    for &(p, f) in forces {
        fnorm += n.dot(&f);
        moment += cross(p - g.point, f);
    }
    if fnorm <= 0.0 {
        return None;
    }
    // A force F at g.point + s·t has moment s·(t × F) = s·(n·F) about g.point.
    let s = moment / fnorm;
    Some(g.point + t * s)
}

/// Generalized force of an external wrench on a body (SCONE `Body::AddExternalForce`,
/// `AddExternalMoment`, at `SetExternalForceAtPoint`'s point): world force `f` [N] at the
/// point `offset` [m] of body `body`'s frame (index into `model.bodies`, frame at its COM),
/// and moment `moment` about z [N·m], added into `qf` for the configuration `k` (Q = Jᵀf,
/// equations.md §1.3). Allocation-free; Q_tx, Q_ty = f whatever the configuration, so the
/// whole-body linear momentum gains exactly ∫f dt.
pub fn add_body_wrench(
    model: &Model,
    k: &Kinematics,
    body: usize,
    offset: V2,
    f: V2,
    moment: f64,
    qf: &mut VecN,
) {
    let (l, origin) = (model.body_link[body].0, model.body_link[body].1);
    let x = k.point(l, origin + offset);
    k.add_point_force(model, l, x, f, qf);
    k.add_torque(model, l, moment, qf);
}

/// Simbody's `HuntCrossleyForceImpl::calcForce` `return`s from its loop over a force's
/// contacts at the first contact whose Hunt–Crossley force f = f_H(1 + 1.5 c v) is ≤ 0: the
/// force's later contacts exert nothing that evaluation. The contacts come in the order of
/// `GeneralContactSubsystem`'s sweep and prune: the half-space first (unbounded), then the
/// spheres by the start (centre − radius) of their extent along the axis of most variation
/// of the centres, which for a walking foot is x (heel before toe). `contacts` are the
/// spheres' forces (model order; a sphere in contact with f ≤ 0 has depth > 0 and normal 0);
/// the skipped ones are zeroed. `center_x` gives a sphere's centre x [m].
pub(crate) fn skip_after_nonpositive(
    os: &crate::osim_forces::OpenSimExtras,
    radius: impl Fn(usize) -> f64,
    center_x: impl Fn(usize) -> f64,
    contacts: &mut [ContactForce],
) {
    let n = contacts.len().min(os.contact_force_index.len());
    // Only a sphere in contact whose force is ≤ 0 stops its force's loop; without one (nearly
    // every evaluation) nothing is skipped, and the sorts below are not needed.
    if !contacts[..n]
        .iter()
        .any(|c| c.depth > 0.0 && c.normal <= 0.0)
    {
        return;
    }
    for force in 0..os.contact_forces.len() {
        // The spheres of this force in contact, sorted by their extent's start along x.
        let mut order: [(f64, usize); MAX_CONTACTS] = [(0.0, 0); MAX_CONTACTS];
        let mut m = 0;
        for i in (0..n).filter(|&i| os.contact_force_index[i] == force) {
            if contacts[i].depth > 0.0 && m < order.len() {
                order[m] = (center_x(i) - radius(i), i);
                m += 1;
            }
        }
        order[..m].sort_by(|a, b| a.0.total_cmp(&b.0));
        if let Some(stop) = order[..m]
            .iter()
            .position(|&(_, i)| contacts[i].normal <= 0.0)
        {
            for &(_, i) in &order[stop + 1..m] {
                let c = &mut contacts[i];
                *c = ContactForce {
                    depth: c.depth,
                    point: c.point,
                    n: c.n,
                    slip: c.slip,
                    ..Default::default()
                };
            }
        }
    }
}
