//! Bit fingerprint of whole simulations: FNV-1a over every state and output bit of several
//! runs (walking-like excitations with contact and limits, both activation laws, GH2010,
//! locked DOFs, explicit damping, a drop-and-land). Two builds print the same lines exactly
//! when they simulate the same bits. The pennation angle (an output only, read by nothing in
//! the simulation) has its own fingerprint, so that a change of its atan shows apart from the
//! simulation's bits. `cargo run -p plant --release --example fingerprint`
use muscle::{ActivationModel, MuscleModel};
use plant::*;

struct Fnv(u64);
impl Fnv {
    fn f(&mut self, v: f64) {
        for b in v.to_bits().to_le_bytes() {
            self.0 = (self.0 ^ b as u64).wrapping_mul(0x100_0000_01b3);
        }
    }
    fn state(&mut self, m: &Model, s: &State) {
        self.f(s.t);
        s.q.iter().chain(s.qd.iter()).for_each(|&v| self.f(v));
        for x in &s.muscles[..m.num_muscles()] {
            self.f(x.activation);
            self.f(x.fiber_length);
        }
    }
    fn data(&mut self, d: &Data) {
        self.f(d.t);
        for v in d
            .qacc
            .iter()
            .chain(d.qfrc_bias.iter())
            .chain(d.qfrc_applied.iter())
        {
            self.f(*v);
        }
        d.mass_matrix.iter().for_each(|&v| self.f(v));
        d.limit_torque.iter().for_each(|&v| self.f(v));
        for c in &d.contacts {
            for v in [
                c.depth, c.point.x, c.point.y, c.force.x, c.force.y, c.normal, c.slip, c.dn, c.dt,
            ] {
                self.f(v);
            }
        }
        for v in d
            .grf
            .iter()
            .chain(&d.cop)
            .chain(&d.foot_pos)
            .chain(&d.hip_pos)
        {
            self.f(v.x);
            self.f(v.y);
        }
        for v in [d.pelvis_pos, d.com_pos, d.com_vel] {
            self.f(v.x);
            self.f(v.y);
        }
        for b in &d.body_poses {
            self.f(b.x);
            self.f(b.y);
            self.f(b.angle);
        }
        for p in &d.paths {
            self.f(p.length);
            self.f(p.velocity);
            p.moment_arm.iter().for_each(|&v| self.f(v));
        }
        for o in &d.muscles {
            for v in [
                o.excitation,
                o.activation,
                o.activation_rate,
                o.fiber_length,
                o.fiber_length_norm,
                o.fiber_velocity,
                o.fiber_velocity_norm,
                o.tendon_length,
                o.tendon_force,
                o.active_fiber_force,
                o.passive_fiber_force,
                o.force_norm,
            ] {
                self.f(v);
            }
        }
        d.excitations.iter().for_each(|&v| self.f(v));
        self.f(d.kinetic_energy);
        self.f(d.potential_energy);
    }
}

/// Runs `seconds` with excitations u_i(t) = 0.3 + 0.3 sin(2π 0.9 t + i) (a crude stepping
/// pattern), hashing state and data after each 5 ms control step.
fn run(name: &str, m: &Model, s0: &State, seconds: f64) {
    let mut s = *s0;
    let mut d = Data::new(m);
    let mut h = Fnv(0xcbf2_9ce4_8422_2325);
    let mut hp = Fnv(0xcbf2_9ce4_8422_2325);
    let nm = m.num_muscles();
    let mut u = vec![0.0; nm];
    let n = (seconds / 0.005).round() as usize;
    let mut done = 0;
    for k in 0..n {
        let t = k as f64 * 0.005;
        for (i, ui) in u.iter_mut().enumerate() {
            *ui = 0.3 + 0.3 * (2.0 * std::f64::consts::PI * 0.9 * t + i as f64).sin();
        }
        match step(m, &mut s, &mut d, &u, 0.005) {
            Ok(()) => done += 1,
            Err(e) => {
                h.f(f64::from(k as u32));
                println!("{name}: stopped: {e}");
                break;
            }
        }
        h.state(m, &s);
        h.data(&d);
        d.muscles.iter().for_each(|o| hp.f(o.pennation));
    }
    println!(
        "{name}: {done} steps, fingerprint {:016x} (pennation {:016x})",
        h.0, hp.0
    );
}

fn main() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models");
    let m = Model::from_file(format!("{dir}/H0918v3.hfd")).unwrap();
    let init = read_init_state(&m, format!("{dir}/init/InitStateH0918Gait10ActA.zml")).unwrap();
    run("default", &m, &init, 3.0);

    let mut mo = m.clone();
    mo.muscle_config.activation = ActivationModel::OpenSim;
    run("opensim-activation", &mo, &init, 2.0);

    let mut mg = m.clone();
    mg.muscle_config.model = MuscleModel::GH2010;
    let mut sg = init;
    equilibrate_muscles(&mg, &mut sg);
    run("gh2010", &mg, &sg, 2.0);

    let mut me = m.clone();
    me.settings.implicit_damping = false;
    me.settings.friction = Friction::RegularizedCoulomb { viscosity: 1e4 };
    run("explicit+coulomb", &me, &init, 2.0);

    let mut ml = m.clone();
    for dof in 0..NDOF {
        ml.settings.locked[dof] = dof != ml.root_dofs.tx && dof != ml.root_dofs.ty;
    }
    run("locked", &ml, &init, 1.0);

    // Drop from 5 cm with flexed legs: impact, limits.
    let mut sd = State::zeros();
    sd.q[m.root_dofs.ty] = 1.0;
    for side in ["r", "l"] {
        sd.q[m.dof_index(&format!("hip_flexion_{side}")).unwrap()] = 0.1;
        sd.q[m.dof_index(&format!("knee_angle_{side}")).unwrap()] = -0.2;
        sd.q[m.dof_index(&format!("ankle_angle_{side}")).unwrap()] = 0.1;
    }
    for i in 0..m.num_muscles() {
        sd.muscles[i].activation = 0.05;
    }
    equilibrate_muscles(&m, &mut sd);
    run("drop", &m, &sd, 1.5);
}
