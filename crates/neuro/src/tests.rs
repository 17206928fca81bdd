//! Cross-module tests: SCONE controller files, CPG networks, delays, gait states.

use crate::*;
use std::path::PathBuf;

pub(crate) fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

pub(crate) fn h0918_info() -> ModelInfo {
    let base = [
        "hamstrings",
        "bifemsh",
        "glut_max",
        "iliopsoas",
        "rect_fem",
        "vasti",
        "gastroc",
        "soleus",
        "tib_ant",
    ];
    let mut muscle_names = Vec::new();
    for side in ["_r", "_l"] {
        muscle_names.extend(base.iter().map(|m| format!("{m}{side}")));
    }
    let dof_names = [
        "pelvis_tilt",
        "pelvis_tx",
        "pelvis_ty",
        "hip_flexion_r",
        "knee_angle_r",
        "ankle_angle_r",
        "hip_flexion_l",
        "knee_angle_l",
        "ankle_angle_l",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    ModelInfo {
        muscle_names,
        dof_names,
        body_weight: 731.15,
    }
}

fn cpg_block(network: &str, extra: &str) -> zml::Node {
    let text = format!("CpgController {{ network = {network} {extra} }}");
    let path = repo().join("models/inline.scone");
    zml::parse_str(&text, &path).unwrap().children.remove(0)
}

pub(crate) fn build_cpg(network: &str, extra: &str) -> (CpgController, optim::SearchPoint) {
    let mut sp = optim::SearchPoint::new();
    let c = CpgController::build(&cpg_block(network, extra), &h0918_info(), &mut sp)
        .unwrap_or_else(|e| panic!("{e}"));
    (c, sp)
}

/// Mean period [s] of the last peaks of `x` and the time of its last peak.
pub(crate) fn period_and_last_peak(x: &[f64], dt: f64) -> (f64, f64) {
    let p = find_peaks(x, dt, dt);
    let tail = &p[p.len().saturating_sub(6)..];
    assert!(tail.len() >= 3, "no oscillation ({} peaks)", p.len());
    (
        (tail[tail.len() - 1].t - tail[0].t) / (tail.len() - 1) as f64,
        tail[tail.len() - 1].t,
    )
}

/// Phase of `b` relative to `a` in cycles [0, 1).
pub(crate) fn relative_phase(a: &[f64], b: &[f64], dt: f64) -> f64 {
    let (ta, la) = period_and_last_peak(a, dt);
    let (_, lb) = period_and_last_peak(b, dt);
    ((lb - la) / ta).rem_euclid(1.0)
}

fn run_network(net: &Network, init: &NetworkState, h: f64, duration: f64) -> Vec<Vec<f64>> {
    let mut st = init.clone();
    let mut rk = Rk4::new(net.len());
    let feed = vec![0.0; net.len()];
    let mut out = vec![Vec::new(); net.len()];
    for _ in 0..(duration / h).round() as usize {
        rk.step(net, &mut st, &feed, h);
        for (o, u) in out.iter_mut().zip(&st.u) {
            o.push(*u);
        }
    }
    out
}

fn half_centre_run(a: f64, b: f64, h: f64) -> Vec<Vec<f64>> {
    let p = NeuronParams {
        tau_r: 0.05,
        tau_a: 0.6,
        s0: 1.0,
        b,
    };
    let net = matsuoka::half_centre(p, a);
    let init = NetworkState {
        u: vec![0.1, 0.0],
        f: vec![0.0, 0.0],
    };
    run_network(&net, &init, h, 30.0)
}

/// Peak-to-trough range of the last 10 s.
fn late_range(x: &[f64], dt: f64) -> f64 {
    let tail = &x[x.len() - (10.0 / dt) as usize..];
    tail.iter().cloned().fold(f64::MIN, f64::max) - tail.iter().cloned().fold(f64::MAX, f64::min)
}

#[test]
fn half_centre_oscillates_only_inside_matsuoka_condition() {
    let (tr, ta, b) = (0.05, 0.6, 2.5);
    // Inside 1 + τr/τa = 1.083 < a < 1 + b = 3.5: a limit cycle near the estimate. (The
    // describing-function estimate is good away from the upper bound: −5.6 % at a = 1.5,
    // −14 % at a = 2, −26 % at a = 2.5, measured with RK4 at 0.5 ms.)
    assert!(matsuoka::half_centre_oscillates(tr, ta, 1.5, b));
    let x = half_centre_run(1.5, b, 0.005);
    assert!(late_range(&x[0], 0.005) > 0.2);
    let (period, _) = period_and_last_peak(&x[0], 0.005);
    let est = matsuoka::half_centre_frequency(tr, ta, 1.5, b).unwrap();
    let f = 1.0 / period;
    assert!(
        (f / est - 1.0).abs() < 0.10,
        "f = {f} Hz, estimate {est} Hz"
    );
    assert!((relative_phase(&x[0], &x[1], 0.005) - 0.5).abs() < 0.05);
    // Below the lower bound: the symmetric equilibrium is stable.
    assert!(!matsuoka::half_centre_oscillates(tr, ta, 1.0, b));
    let x = half_centre_run(1.0, b, 0.005);
    assert!(late_range(&x[0], 0.005) < 1e-6 && late_range(&x[1], 0.005) < 1e-6);
    // Above the upper bound: winner-take-all, one neuron stays on.
    assert!(!matsuoka::half_centre_oscillates(tr, ta, 4.0, b));
    let x = half_centre_run(4.0, b, 0.005);
    assert!(late_range(&x[0], 0.005) < 1e-6 && late_range(&x[1], 0.005) < 1e-6);
    let last = |v: &Vec<f64>| *v.last().unwrap();
    assert!((last(&x[0]) > 0.0) != (last(&x[1]) > 0.0), "one winner");
}

#[test]
fn rk4_at_5ms_and_0_5ms_agree_on_the_period() {
    let (p5, _) = period_and_last_peak(&half_centre_run(2.0, 2.5, 0.005)[0], 0.005);
    let (p05, _) = period_and_last_peak(&half_centre_run(2.0, 2.5, 0.0005)[0], 0.0005);
    assert!((p5 / p05 - 1.0).abs() < 0.01, "{p5} vs {p05}");
    // The same for the full UBG network.
    let (c, _) = build_cpg("networks/ubg.zml", "");
    let init = c.state.clone();
    let (q5, _) = period_and_last_peak(&run_network(&c.network, &init, 0.005, 20.0)[0], 0.005);
    let (q05, _) = period_and_last_peak(&run_network(&c.network, &init, 0.0005, 20.0)[0], 0.0005);
    assert!((q5 / q05 - 1.0).abs() < 0.01, "{q5} vs {q05}");
}

#[test]
fn ubg_and_tlu_legs_and_flexor_extensor_in_anti_phase() {
    for (net, pairs) in [
        // UBG knee/ankle half-centres are phase-shifted by the hip inhibition (≈ 0.64 cycle).
        ("ubg", &[("HF", "HE")][..]),
        (
            "tlu",
            &[("RGF", "RGE"), ("HF", "HE"), ("KF", "KE"), ("AF", "AE")][..],
        ),
    ] {
        let (c, _) = build_cpg(&format!("networks/{net}.zml"), "");
        let run = c.free_run(30.0);
        let ix = |n: &str| c.network.index(n).unwrap();
        for (f, e) in pairs {
            let fe = relative_phase(
                &run[ix(&format!("{f}_r"))],
                &run[ix(&format!("{e}_r"))],
                c.dt,
            );
            assert!((fe - 0.5).abs() < 0.05, "{net} {f}/{e}: {fe}");
            let lr = relative_phase(
                &run[ix(&format!("{f}_r"))],
                &run[ix(&format!("{f}_l"))],
                c.dt,
            );
            assert!((lr - 0.5).abs() < 0.05, "{net} {f} left/right: {lr}");
        }
        let per = c.periodicity(30.0, &PeriodicitySettings::default());
        assert_eq!(per.penalty, 0.0, "{net}: {per:?}");
        assert!(
            per.frequency > 0.83 && per.frequency < 1.0,
            "{net}: {} Hz",
            per.frequency
        );
    }
}

/// Builds `network` with some parameter values replaced (scaled by `factor`).
fn cpg_with(network: &str, names: &[&str], factor: f64) -> CpgController {
    let (_, sp) = build_cpg(network, "");
    let mut values = sp.values.clone();
    for n in names {
        let i = sp.index_of(n).unwrap_or_else(|| panic!("{n}"));
        values[i] *= factor;
    }
    let mut sp = optim::SearchPoint::with_values(sp.infos.clone(), values);
    let text = format!("CpgController {{ network = {network} }}");
    let node = zml::parse_str(&text, repo().join("models/inline.scone"))
        .unwrap()
        .children
        .remove(0);
    CpgController::build(&node, &h0918_info(), &mut sp).unwrap()
}

#[test]
fn tlu_rhythm_and_pattern_layers_are_decoupled() {
    let net = "networks/tlu.zml";
    let stats = |c: &CpgController| {
        let run = c.free_run(30.0);
        let hf = &run[c.network.index("HF_r").unwrap()];
        let (p, _) = period_and_last_peak(hf, c.dt);
        let tail = &hf[hf.len() - (10.0 / c.dt) as usize..];
        (p, tail.iter().cloned().fold(f64::MIN, f64::max))
    };
    let (p0, a0) = stats(&cpg_with(net, &[], 1.0));
    // RG tonic input: the frequency moves.
    let (p_rg, _) = stats(&cpg_with(net, &["RGF.s0", "RGE.s0"], 1.5));
    assert!(
        (p_rg / p0 - 1.0).abs() > 0.05,
        "RG s0 x1.5: period {p0} -> {p_rg}"
    );
    // PF tonic input: the amplitude moves, the frequency stays (< 2 %).
    let pf = ["HF.s0", "HE.s0", "KF.s0", "KE.s0", "AF.s0", "AE.s0"];
    let (p_pf, a_pf) = stats(&cpg_with(net, &pf, 2.0));
    assert!(
        (p_pf / p0 - 1.0).abs() < 0.02,
        "PF s0 x2: period {p0} -> {p_pf}"
    );
    assert!(
        (a_pf / a0 - 1.0).abs() > 0.1,
        "PF s0 x2: amplitude {a0} -> {a_pf}"
    );
    // In the UBG the same hip tonic change also acts on the rhythm: no layer separation there.
    let (q0, b0) = {
        let c = cpg_with("networks/ubg.zml", &[], 1.0);
        let run = c.free_run(30.0);
        (
            period_and_last_peak(&run[0], c.dt).0,
            late_range(&run[0], c.dt),
        )
    };
    let c = cpg_with("networks/ubg.zml", &["HF.s0", "HE.s0"], 2.0);
    let run = c.free_run(30.0);
    assert!(late_range(&run[0], c.dt) > 1.5 * b0 && q0 > 0.0);
}

#[test]
fn table_ii_parameter_counts() {
    for (net, counts) in [("ubg", [83, 37, 6, 24, 36]), ("tlu", [105, 59, 10, 40, 58])] {
        for (free, n) in ["full", "mimic", "s0", "dynamics", "coupling"]
            .iter()
            .zip(counts)
        {
            let (_, sp) = build_cpg(&format!("networks/{net}.zml"), &format!("free = {free}"));
            assert_eq!(sp.len(), n, "{net} free = {free}");
        }
        // Table I read literally: one more swing reflex.
        let (_, sp) = build_cpg(&format!("networks/{net}.zml"), "swing_reflexes = 6");
        assert_eq!(sp.len(), counts[0] + 1);
        assert!(sp.index_of("SW.vasti.II").is_some());
    }
    let (c, sp) = build_cpg("networks/ubg.zml", "");
    let names: Vec<&str> = sp.infos.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(
        &names[..5],
        &["HF.tau_r", "HF.tau_a", "HF.s0", "HF.b", "HE.tau_r"]
    );
    assert!(
        names.contains(&"HF-HF_o.w")
            && names.contains(&"tib_ant.l_off")
            && names.contains(&"theta_ref")
    );
    assert_eq!(
        names
            .iter()
            .filter(|n| n.starts_with("ST.") && n.ends_with("_ang"))
            .count(),
        4
    );
    let motor = |p: &str| {
        c.terms
            .iter()
            .filter(|t| {
                t.leg == 0 && t.name.starts_with(p) && t.contribution == Contribution::Motor
            })
            .count()
    };
    assert_eq!((motor("ST."), motor("SW.")), (12, 12));
}

pub(crate) fn parse(text: &str) -> zml::Node {
    zml::parse_str(text, repo().join("models/inline.scone")).unwrap()
}

pub(crate) fn load_controller(file: &str, params: &mut dyn optim::Params) -> Box<dyn Controller> {
    let root = zml::parse_file(repo().join(file)).unwrap();
    build_controller(&root, &h0918_info(), params).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn gh2010m18_loads_with_scone_parameter_names() {
    let mut sp = optim::SearchPoint::new();
    let c = load_controller("models/controllers/ControllerGH2010M18.scone", &mut sp);
    let names: Vec<&str> = sp.infos.iter().map(|p| p.name.as_str()).collect();
    let expected = [
        "stance_load_threshold",
        "S11111.rect_fem.KL",
        "S11111.rect_fem.L0",
        "S11111.tib_ant.KL",
        "S11111.tib_ant.L0",
        "S11111.tib_ant-soleus.KF",
        "S00111.soleus.KF",
        "S00111.gastroc.KF",
        "S00011.vasti.KF",
        "S00011.vasti.C0",
        "S00011.vasti-knee_angle.pos_max",
        "S00011.hamstrings-pelvis_tilt.KP",
        "S00011.hamstrings-pelvis_tilt.KV",
        "S00011.hamstrings-pelvis_tilt.C0",
        "S00011.glut_max-pelvis_tilt.KP",
        "S00011.glut_max-pelvis_tilt.KV",
        "S00011.glut_max-pelvis_tilt.C0",
        "S00011.iliopsoas-pelvis_tilt.KP",
        "S00011.iliopsoas-pelvis_tilt.KV",
        "S00011.iliopsoas-pelvis_tilt.C0",
        "S00100.iliopsoas.C0",
        "S00100.glut_max.C0",
        "S11000.iliopsoas.KL",
        "S11000.iliopsoas.L0",
        "S11000.iliopsoas-pelvis_tilt.P0",
        "S11000.iliopsoas-pelvis_tilt.KP",
        "S11000.iliopsoas-pelvis_tilt.KV",
        "S11000.iliopsoas-hamstrings.KL",
        "S11000.iliopsoas-hamstrings.L0",
        "S11000.hamstrings.KF",
        "S11000.glut_max.KF",
        "S11000.bifemsh-hamstrings.KF",
    ];
    assert_eq!(names, expected, "39 minus the 7 state offsets");
    // Default auto std (0.1·|mean|, at least 0.01), explicit std kept.
    let p = |n: &str| sp.infos.iter().find(|p| p.name == n).unwrap().clone();
    assert!((p("S11111.tib_ant.KL").std - 0.11).abs() < 1e-12);
    assert_eq!(
        (
            p("S11111.rect_fem.L0").mean,
            p("S11111.rect_fem.L0").std,
            p("S11111.rect_fem.L0").max
        ),
        (1.0, 0.01, 2.0)
    );
    assert!((p("stance_load_threshold").std - 0.01).abs() < 1e-12);
    assert!((c.max_delay() - 0.02).abs() < 1e-12);
}

#[test]
fn rs2v3_loads_and_matches_scones_own_par_file() {
    let mut sp = optim::SearchPoint::new();
    load_controller("models/controllers/H0918RS2v3.scone", &mut sp);
    let par = std::fs::read_to_string(repo().join("models/init/H0918GaitRS2Hfd4.par")).unwrap();
    let rows: Vec<(String, f64)> = par
        .lines()
        .filter_map(|l| {
            let mut w = l.split_whitespace();
            Some((w.next()?.to_string(), w.next()?.parse().ok()?))
        })
        .filter(|(n, _)| !n.ends_with(".offset"))
        .collect();
    let names: Vec<&str> = sp.infos.iter().map(|p| p.name.as_str()).collect();
    let par_names: Vec<&str> = rows.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(rows.len(), 46);
    assert_eq!(names, par_names);
    // `auto_std_factor = 0.02` applies to this controller.
    let kl = sp
        .infos
        .iter()
        .find(|p| p.name == "S00011.vasti.KL")
        .unwrap();
    assert!((kl.std - 0.02 * 2.0).abs() < 1e-12, "{kl:?}");
    assert!(
        (sp.infos[0].std - 0.01).abs() < 1e-12,
        "auto_std_minimum: {:?}",
        sp.infos[0]
    );

    // Evaluate SCONE's solution and check one excitation by hand.
    let mut point =
        optim::SearchPoint::with_values(sp.infos.clone(), rows.iter().map(|r| r.1).collect());
    let mut c = load_controller("models/controllers/H0918RS2v3.scone", &mut point);
    let info = h0918_info();
    let mut h = SensorHistory::new(&info, c.max_delay(), 0.005);
    let mut s = Sensors::new(&info);
    s.muscles.iter_mut().for_each(|m| {
        *m = MuscleSensors {
            fiber_length_norm: 1.0,
            fiber_velocity_norm: 0.0,
            force_norm: 0.5,
            activation: 0.1,
        }
    });
    s.legs[0] = LegSensors {
        load: 1.0,
        grf_y_norm: 1.0,
        sag_pos: 0.1,
        length: 0.9,
    };
    s.legs[1] = LegSensors {
        load: 0.0,
        grf_y_norm: 0.0,
        sag_pos: -0.2,
        length: 0.9,
    };
    h.push(&s).unwrap();
    let mut e = Excitations::new(info.muscle_names.len());
    c.update(0.0, &h, &mut e);
    e.finish();
    let v = |n: &str| rows.iter().find(|r| r.0 == n).unwrap().1;
    // Right leg EarlyStance: tib_ant gets only the all-state ankle reflexes.
    let ta = v("S11111.tib_ant.KL") * (1.0 - v("S11111.tib_ant.L0"))
        + v("S11111.tib_ant.KF") * 0.5
        + v("S11111.tib_ant-soleus.KF") * 0.5
        + v("S11111.tib_ant-gastroc.KF") * 0.5;
    let ta_r = info.muscle_index("tib_ant_r").unwrap();
    assert!(
        (e.reflex[ta_r] - ta).abs() < 1e-12,
        "{} vs {ta}",
        e.reflex[ta_r]
    );
    // Stance vasti: KL·(L − L0) + KF·F (allow_neg_L = 1 by default).
    let vas = v("S00011.vasti.KL") * (1.0 - v("S00011.vasti.L0")) + v("S00011.vasti.KF") * 0.5;
    assert!((e.reflex[info.muscle_index("vasti_r").unwrap()] - vas).abs() < 1e-12);
    // Left leg in Swing: the Liftoff/Swing/Landing bank has no vasti reflex.
    assert_eq!(e.reflex[info.muscle_index("vasti_l").unwrap()], 0.0);
    let mut ch = vec![0.0; c.channel_names().len()];
    c.channel_values(&mut ch);
    assert_eq!(c.channel_names()[0], "leg0_l.state");
    assert_eq!(
        (ch[0], ch[2]),
        (GaitState::Swing.value(), GaitState::EarlyStance.value())
    );
}

#[test]
fn gait_state_machine_follows_a_scripted_sequence() {
    let mut sp = optim::SearchPoint::new();
    let mut c = load_controller("models/controllers/ControllerGH2010M18.scone", &mut sp);
    let info = h0918_info();
    let mut h = SensorHistory::new(&info, 0.1, 0.005);
    let mut s = Sensors::new(&info);
    let ilio_r = info.muscle_index("iliopsoas_r").unwrap();
    // (right load, right sag, left load, left sag) → expected (right, left) state.
    use GaitState::*;
    let script = [
        ((1.0, 0.2, 0.0, -0.3), (EarlyStance, Swing)),
        ((1.0, -0.05, 0.0, 0.25), (LateStance, Landing)),
        ((0.8, -0.2, 0.5, 0.25), (Liftoff, EarlyStance)),
        ((0.05, -0.25, 1.0, 0.2), (Swing, EarlyStance)),
        ((0.0, 0.3, 1.0, -0.05), (Landing, LateStance)),
        ((0.3, 0.3, 1.0, -0.1), (EarlyStance, Liftoff)),
        ((0.8, 0.1, 0.05, -0.3), (EarlyStance, Swing)),
    ];
    let mut seen = Vec::new();
    for (k, ((rl, rs, ll, ls), (er, el))) in script.into_iter().enumerate() {
        s.t = k as f64 * 0.005;
        s.legs[0] = LegSensors {
            load: rl,
            grf_y_norm: rl,
            sag_pos: rs,
            length: 0.9,
        };
        s.legs[1] = LegSensors {
            load: ll,
            grf_y_norm: ll,
            sag_pos: ls,
            length: 0.9,
        };
        h.push(&s).unwrap();
        let mut e = Excitations::new(info.muscle_names.len());
        c.update(s.t, &h, &mut e);
        let gsc = c.as_any().downcast_ref::<GaitStateController>().unwrap();
        assert_eq!(gsc.states, [er, el], "step {k}");
        seen.push(er);
        if er == Liftoff {
            // Only the Liftoff bank's C0 acts on iliopsoas (S00100.iliopsoas.C0 = 0.25).
            assert!(
                (e.reflex[ilio_r] - 0.25).abs() < 1e-12,
                "{}",
                e.reflex[ilio_r]
            );
        }
    }
    for st in GaitState::ALL {
        assert!(seen.contains(&st), "{st:?} never reached");
    }
}

#[test]
fn delayed_pathway_responds_exactly_delay_later() {
    let node = parse("ReflexController { MuscleReflex { target = soleus delay = 0.035 KF = 2 } }");
    let info = h0918_info();
    let mut c = build_controller(&node, &info, &mut optim::SearchPoint::new()).unwrap();
    let sol_r = info.muscle_index("soleus_r").unwrap();
    let mut h = SensorHistory::new(&info, c.max_delay(), 0.005);
    let mut s = Sensors::new(&info);
    let mut e = Excitations::new(info.muscle_names.len());
    for k in 0..30 {
        s.t = k as f64 * 0.005;
        s.muscles[sol_r].force_norm = if k >= 10 { 1.0 } else { 0.0 };
        h.push(&s).unwrap();
        e.clear();
        c.update(s.t, &h, &mut e);
        let want = if k >= 17 { 2.0 } else { 0.0 };
        assert!(
            (e.reflex[sol_r] - want).abs() < 1e-9,
            "frame {k}: {}",
            e.reflex[sol_r]
        );
        assert_eq!(e.reflex[info.muscle_index("soleus_l").unwrap()], 0.0);
    }
}

#[test]
fn cpg_contributions_follow_phase_and_table_i() {
    let (mut c, sp) = build_cpg("networks/ubg.zml", "");
    let info = h0918_info();
    let v = |n: &str| sp.value(n).unwrap();
    let mut h = SensorHistory::new(&info, c.max_delay(), c.dt);
    let mut s = Sensors::new(&info);
    s.muscles.iter_mut().for_each(|m| {
        *m = MuscleSensors {
            fiber_length_norm: 1.2,
            fiber_velocity_norm: 0.0,
            force_norm: 0.5,
            activation: 0.1,
        }
    });
    s.legs[0].grf_y_norm = 1.0; // right stance
    s.legs[1].grf_y_norm = 0.1; // left swing (< 0.2 BW)
    s.torso_angle = v("theta_ref") + 0.1;
    let mut e = Excitations::new(info.muscle_names.len());
    let mut basis = vec![0.0; c.terms.len()];
    for k in 0..200 {
        s.t = k as f64 * c.dt;
        h.push(&s).unwrap();
        e.clear();
        c.update(s.t, &h, &mut e);
        e.finish();
    }
    assert_eq!(c.stance, [true, false]);
    let m = |n: &str| info.muscle_index(n).unwrap();
    // Eqs. 8–9: leaning back (θ > θ_ref) excites the stance flexors only.
    assert!((e.vestibular[m("iliopsoas_r")] - 0.1 * v("ST.iliopsoas.VES_ang")).abs() < 1e-12);
    assert_eq!(e.vestibular[m("glut_max_r")], 0.0);
    assert_eq!(
        e.vestibular[m("iliopsoas_l")],
        0.0,
        "no vestibular input in swing"
    );
    // Stance soleus: II (l_off 1.0) + Ib; swing soleus: II only.
    let sol_st = v("ST.soleus.II") * 0.2 + v("ST.soleus.Ib") * 0.5;
    assert!((e.reflex[m("soleus_r")] - sol_st).abs() < 1e-12);
    assert!((e.reflex[m("soleus_l")] - v("SW.soleus.II") * 0.2).abs() < 1e-12);
    // TA uses the optimized l_off; HAM has no swing reflex.
    assert!(
        (e.reflex[m("tib_ant_l")] - v("SW.tib_ant.II") * (1.2 - v("tib_ant.l_off"))).abs() < 1e-12
    );
    assert_eq!(e.reflex[m("hamstrings_l")], 0.0);
    // Motor output: GMAX ← H-E.
    let y_he = c.state.u[c.network.index("HE_r").unwrap()].max(0.0);
    assert!((e.motor[m("glut_max_r")] - v("ST.glut_max.HE") * y_he).abs() < 1e-12);
    // The weighted basis signals reproduce every contribution (mimic-step regressors).
    c.basis_values(&h, &mut basis);
    let mut sum = vec![0.0; info.muscle_names.len()];
    for (t, b) in c.terms.iter().zip(&basis) {
        if c.stance[t.leg] == t.stance {
            sum[t.muscle] += t.weight * b;
        }
    }
    for i in 0..sum.len() {
        assert!((sum[i] - (e.motor[i] + e.reflex[i] + e.vestibular[i])).abs() < 1e-12);
    }
    // Entrainment: the stance leg's IP stretch drives H-F; without it the state differs.
    let (mut free, _) = build_cpg("networks/ubg.zml", "");
    s.legs[0].grf_y_norm = 0.0;
    let mut h2 = SensorHistory::new(&info, 0.1, free.dt);
    for k in 0..200 {
        s.t = k as f64 * free.dt;
        h2.push(&s).unwrap();
        free.update(s.t, &h2, &mut e);
    }
    let hf = c.network.index("HF_r").unwrap();
    assert!((free.state.u[hf] - c.state.u[hf]).abs() > 1e-3);
    let names = c.channel_names();
    let mut ch = vec![0.0; names.len()];
    c.channel_values(&mut ch);
    let k = names.iter().position(|n| n == "cpg.HE_r.y").unwrap();
    assert_eq!(ch[k], y_he);
    assert_eq!(
        (names.last().unwrap().as_str(), ch[names.len() - 2]),
        ("cpg.leg0_l.stance", 1.0)
    );
    c.reset();
    let (fresh, _) = build_cpg("networks/ubg.zml", "");
    assert_eq!(c.state, fresh.state, "reset returns to the initial state");
}

#[test]
fn bad_input_gives_located_errors() {
    let info = h0918_info();
    let err = |text: &str| {
        let node = parse(text);
        match build_controller(&node, &info, &mut optim::SearchPoint::new()) {
            Ok(_) => panic!("accepted: {text}"),
            Err(e) => e.to_string(),
        }
    };
    let e = err("ReflexController {\n MuscleReflex { target = foo KF = 1 } }");
    assert!(
        e.contains("inline.scone:2") && e.contains("`target`") && e.contains("foo"),
        "{e}"
    );
    let e = err("ReflexController { MuscleReflex { target = soleus KX = 1 } }");
    assert!(e.contains("`KX`"), "{e}");
    let e = err("ReflexController { MuscleReflex { target = soleus KF = ~1<2,0> } }");
    assert!(e.contains("`KF`"), "{e}");
    let e = err("ReflexController { DofReflex { target = soleus source = knee KP = 1 } }");
    assert!(e.contains("unknown dof `knee`"), "{e}");
    let e = err("FooController { }");
    assert!(e.contains("unknown controller"), "{e}");
    let e = err("GaitStateController { ConditionalControllers { ConditionalController { states = \"Stance\" ReflexController { } } } }");
    assert!(e.contains("unknown gait state `Stance`"), "{e}");
    let e = err("CpgController { network = networks/ubg.zml free = some }");
    assert!(e.contains("`free`"), "{e}");
    let e = err("CpgController { network = networks/none.zml }");
    assert!(e.contains("not found"), "{e}");
    let e = err("CpgController { Network { entrain = HF Neurons { HF { tau_r = 0 tau_a = 1 s0 = 1 b = 1 } } } }");
    assert!(e.contains("time constants"), "{e}");
}

#[test]
fn non_symmetric_gsc_names_carry_sides() {
    let text = std::fs::read_to_string(repo().join("models/controllers/ControllerGH2010M18.scone"))
        .unwrap();
    let root = zml::parse_str(
        &text.replace("symmetric = 1", "symmetric = 0"),
        repo().join("models/x.scone"),
    )
    .unwrap();
    let mut sp = optim::SearchPoint::new();
    build_controller(&root, &h0918_info(), &mut sp).unwrap();
    let names: Vec<&str> = sp.infos.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names.len(), 2 * 32);
    assert_eq!(
        &names[..4],
        &[
            "leg0_l.stance_load_threshold",
            "leg1_r.stance_load_threshold",
            "S11111.rect_fem_l.KL",
            "S11111.rect_fem_l.L0"
        ]
    );
    assert!(names.contains(&"S11111.tib_ant_r-soleus_r.KF"));
    assert!(names.contains(&"S00011.vasti_l-knee_angle_l.pos_max"));
    assert!(names.contains(&"S00011.hamstrings_r-pelvis_tilt.KP"));
}

#[test]
fn periodicity_penalizes_a_silent_network() {
    let s0: Vec<String> = ["HF", "HE", "KF", "KE", "AF", "AE"]
        .iter()
        .map(|n| format!("{n}.s0"))
        .collect();
    let names: Vec<&str> = s0.iter().map(String::as_str).collect();
    let c = cpg_with("networks/ubg.zml", &names, 0.0);
    let p = c.periodicity(30.0, &PeriodicitySettings::default());
    assert_eq!(p.non_periodic, 12);
    assert!((p.penalty - (12.0 + 0.83)).abs() < 1e-12, "{p:?}");
}

/// A synthetic walking-like sensor sequence every `dt` [s] for `duration` [s]: legs in
/// anti-phase at `stride_hz`, stance (vertical GRF 0.3–1.1 BW) for the first 60 % of each
/// stride, swing (0) after; muscle lengths, forces and the torso angle oscillate with
/// muscle-specific phases and harmonics so that the CPG's basis signals are independent.
pub(crate) fn synthetic_gait(
    info: &ModelInfo,
    duration: f64,
    dt: f64,
    stride_hz: f64,
    theta_ref: f64,
) -> Vec<Sensors> {
    use std::f64::consts::TAU;
    let n = (duration / dt).round() as usize;
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as f64 * dt;
        let mut s = Sensors::new(info);
        s.t = t;
        for leg in 0..2 {
            let phi = (stride_hz * t + 0.5 * leg as f64).rem_euclid(1.0);
            let grf = if phi < 0.6 {
                0.3 + 0.8 * (std::f64::consts::PI * phi / 0.6).sin()
            } else {
                0.0
            };
            s.legs[leg] = LegSensors {
                load: grf,
                grf_y_norm: grf,
                sag_pos: 0.3 * (TAU * phi).cos(),
                length: 0.9,
            };
        }
        for (m, ms) in s.muscles.iter_mut().enumerate() {
            let leg = if m < 9 { 0.0 } else { 0.5 };
            let phi = stride_hz * t + leg;
            let c = 0.11 * (m % 9) as f64;
            *ms = MuscleSensors {
                fiber_length_norm: 1.0
                    + 0.15 * (TAU * (phi + c)).sin()
                    + 0.05 * (2.0 * TAU * (phi + 0.07 * m as f64)).sin(),
                fiber_velocity_norm: 0.0,
                force_norm: 0.4
                    + 0.3 * (TAU * (phi + 0.2 + 0.13 * m as f64)).sin()
                    + 0.1 * (3.0 * TAU * (phi + 0.05 * m as f64)).sin(),
                activation: 0.1,
            };
        }
        let w = TAU * 2.0 * stride_hz;
        s.torso_angle = theta_ref + 0.04 * (w * t).sin() + 0.01 * (TAU * 0.3 * t).sin();
        s.torso_angular_velocity =
            0.04 * w * (w * t).cos() + 0.01 * TAU * 0.3 * (TAU * 0.3 * t).cos();
        s.dofs[0].pos = s.torso_angle;
        s.dofs[0].vel = s.torso_angular_velocity;
        out.push(s);
    }
    out
}

/// Where the issue-8 study's solutions are kept as fixtures (`tests/data/issue8-study/`:
/// its TLU two-step and steps are damped foci, its mimic and UBG networks limit cycles).
pub(crate) const FIXTURES: &str = "tests/data/issue8-study";

/// The CPG of a study solution: `network` built with the values of `<par>` in [`FIXTURES`]
/// (or a repository-relative path with a `/`; names the file does not list keep their mean).
pub(crate) fn committed_cpg(network: &str, par: &str) -> CpgController {
    let (_, sp) = build_cpg(network, "");
    let path = if par.contains('/') {
        repo().join(par)
    } else {
        repo().join(FIXTURES).join(par)
    };
    let file = optim::ParFile::read(path).unwrap();
    let values = file.values_for(&sp.infos);
    let mut point = optim::SearchPoint::with_values(sp.infos.clone(), values);
    let text = format!("CpgController {{ network = {network} }}");
    let node = zml::parse_str(&text, repo().join("models/inline.scone"))
        .unwrap()
        .children
        .remove(0);
    CpgController::build(&node, &h0918_info(), &mut point).unwrap()
}

/// The committed study solutions' CPGs under the periodicity measure (issue 18): the TLU
/// two-step and velocity-step networks are damped foci (their free runs decay to a fixed
/// point) and fail; the TLU mimic network and every UBG network are limit cycles and pass,
/// double-humped (TLU mimic RG-E, KE) and period-doubled (UBG knee) neurons included.
#[test]
fn committed_study_cpgs_under_the_periodicity_measure() {
    let s = PeriodicitySettings::default();
    // (network, solution, non-periodic neurons); None: all of them (damped).
    for (net, par, expect) in [
        ("tlu", "tlu-mimic.par", Some(0)),
        ("tlu", "tlu-two-step.par", None),
        ("tlu", "tlu-step1.par", None),
        ("tlu", "tlu-step2.par", None),
        ("tlu", "tlu-step3.par", None),
        // A.F of both legs is still converging at 5 s (cycle amplitudes 0.0717, 0.0762,
        // 0.0725, 0.0699, … 0.0705 from 8 s on): not yet periodic in the window.
        ("ubg", "ubg-mimic.par", Some(2)),
        ("ubg", "ubg-two-step.par", Some(0)),
        ("ubg", "ubg-step1.par", Some(0)),
        ("ubg", "ubg-step2.par", Some(0)),
        // K-F of the right leg still grows at 5 s (cycle amplitude 0.033 → 0.038; the
        // left leg's is 0.038 throughout).
        ("ubg", "ubg-step3.par", Some(1)),
        // The 5-seed study's seed 1 (issue 13, models/study/): every TLU network is a limit
        // cycle; the UBG's ankle half-centre is silent (A-F of both legs: 2 non-periodic).
        ("tlu", "models/study/tlu-two-step.par", Some(0)),
        ("tlu", "models/study/tlu-step3.par", Some(0)),
        ("ubg", "models/study/ubg-two-step.par", Some(2)),
    ] {
        let c = committed_cpg(&format!("networks/{net}.zml"), par);
        let p = c.periodicity(20.0, &s);
        println!(
            "{par}: penalty {:.3}, {} non-periodic, {:.3} Hz",
            p.penalty, p.non_periodic, p.frequency
        );
        for (n, a) in c.network.names.iter().zip(&p.signals) {
            println!(
                "  {n:6} {:16} T {:.3} s  f {:.3} Hz  A {:.2e} (first {:.2e} last {:.2e})  tail {:.1e}",
                a.verdict.as_str(),
                a.period,
                a.frequency,
                a.amplitude,
                a.amplitude_first,
                a.amplitude_last,
                a.tail_range
            );
        }
        match expect {
            Some(n) => {
                assert_eq!(p.non_periodic, n, "{par}");
                assert!(p.frequency > 0.83, "{par}");
            }
            None => {
                // Every neuron decays to the fixed point: none is periodic.
                assert_eq!(p.non_periodic, c.network.len(), "{par}");
                assert!(p.signals.iter().all(|a| !a.sustained()), "{par}");
            }
        }
    }
}
