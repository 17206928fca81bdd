//! Tests of the report crate on synthetic traces with known answers.

use ::report::*;
use std::f64::consts::PI;
use std::path::Path;

const DT: f64 = 0.001;

/// A synthetic walking trace: stride period `period` (s), `strides` complete right strides,
/// forward speed `v` (m/s). Hip flexion of stride k is `amp(k) · sin(2π·phase)`; right stance
/// lasts 60 % of the stride (vertical GRF a half-sine); left events are shifted half a period.
fn synthetic(
    label: &str,
    controller: &str,
    stage: &str,
    period: f64,
    strides: usize,
    v: f64,
    amp: impl Fn(usize) -> f64,
) -> GaitTrace {
    let t_end = period * strides as f64 + 0.3 * period;
    let n = (t_end / DT).round() as usize + 1;
    let time: Vec<f64> = (0..n).map(|i| i as f64 * DT).collect();
    let phase = |t: f64, shift: f64| {
        let x = (t / period - shift).rem_euclid(1.0);
        (x, ((t / period - shift).floor()) as usize)
    };
    let stance = |x: f64| if x < 0.6 { (PI * x / 0.6).sin() } else { 0.0 };
    let hip: Vec<f64> = time
        .iter()
        .map(|&t| {
            let (x, k) = phase(t, 0.0);
            amp(k) * (2.0 * PI * x).sin()
        })
        .collect();
    let wave = |f: &dyn Fn(f64) -> f64, shift: f64| -> Vec<f64> {
        time.iter().map(|&t| f(phase(t, shift).0)).collect()
    };
    let dofs = vec![
        Series::new("pelvis_tilt", wave(&|x| 0.05 * (4.0 * PI * x).sin(), 0.0)),
        Series::new("pelvis_tx", time.iter().map(|t| v * t).collect()),
        Series::new("hip_flexion_r", hip),
        Series::new(
            "knee_angle_r",
            wave(&|x| -0.5 * (1.0 - (2.0 * PI * x).cos()), 0.0),
        ),
        Series::new("ankle_angle_r", wave(&|x| 0.2 * (2.0 * PI * x).cos(), 0.0)),
    ];
    let moments = vec![
        Series::new("hip_r", wave(&|x| 0.5 * (2.0 * PI * x).cos(), 0.0)),
        Series::new("knee_r", wave(&|x| 0.3 * (2.0 * PI * x).sin(), 0.0)),
        Series::new("ankle_r", wave(&|x| -1.4 * stance(x), 0.0)),
    ];
    let grf = vec![
        Series::new("r.grf_y", wave(&|x| stance(x), 0.0)),
        Series::new(
            "r.grf_x",
            wave(&|x| 0.2 * (2.0 * PI * x / 0.6).sin() * stance(x), 0.0),
        ),
        Series::new("l.grf_y", wave(&|x| stance(x), 0.5)),
    ];
    let excitations = FIG5_MUSCLES
        .iter()
        .enumerate()
        .map(|(i, (m, _))| {
            let cpg = wave(&|x| 0.2 * (1.0 + (2.0 * PI * x + i as f64).sin()), 0.0);
            let reflex = wave(&|x| 0.3 * stance(x), 0.0);
            let vest = wave(&|x| 0.05 * (6.0 * PI * x).sin(), 0.0);
            let total = (0..n)
                .map(|j| (cpg[j] + reflex[j] + vest[j]).clamp(0.0, 1.0))
                .collect();
            MuscleTrace {
                name: format!("{m}_r"),
                total,
                cpg,
                reflex,
                vestibular: vest,
            }
        })
        .collect();
    let mut heel_strikes = Vec::new();
    let mut toe_offs = Vec::new();
    for k in 0..=strides {
        let t = k as f64 * period;
        heel_strikes.push(GaitEvent { side: RIGHT, t });
        toe_offs.push(GaitEvent {
            side: RIGHT,
            t: t + 0.6 * period,
        });
        heel_strikes.push(GaitEvent {
            side: LEFT,
            t: t + 0.5 * period,
        });
    }
    heel_strikes.retain(|e| e.t <= t_end);
    toe_offs.retain(|e| e.t <= t_end);
    GaitTrace {
        label: label.into(),
        controller: controller.into(),
        stage: stage.into(),
        time,
        dofs,
        moments,
        grf,
        excitations,
        heel_strikes,
        toe_offs,
        summary: GaitSummary {
            velocity_mps: v,
            step_frequency_hz: 2.0 / period,
            step_length_m: v * period / 2.0,
            duration_s: t_end,
            fell: false,
        },
        cpg_from_s: None,
    }
}

/// Stride k alternates between 1.1 and 0.9 rad amplitude, so skipping changes the mean.
fn alternating(k: usize) -> f64 {
    if k.is_multiple_of(2) {
        1.1
    } else {
        0.9
    }
}

#[test]
fn stride_mean_of_sinusoid_matches_known_curve() {
    let period = 1.1;
    let mut tr = synthetic(
        "UBG two-step",
        "UBG",
        "two-step",
        period,
        8,
        1.2,
        alternating,
    );
    // Velocity must come from pelvis_tx over the strides, not from the summary.
    tr.summary.velocity_mps = 99.0;
    let s = analyze_strides(&tr, &StrideOptions::default()).unwrap();
    assert_eq!(s.total_strides, 8);
    assert!(s.skipped);
    // Strides 2..=6 are used (first 2 and last 1 skipped).
    assert_eq!(s.strides.len(), 5);
    assert!((s.strides[0].0 - 2.0 * period).abs() < 1e-12);
    assert!((s.strides[4].1 - 7.0 * period).abs() < 1e-12);
    let amps: Vec<f64> = (2..=6).map(alternating).collect();
    let mean_amp = amps.iter().sum::<f64>() / 5.0;
    let sd_amp = (amps.iter().map(|a| (a - mean_amp).powi(2)).sum::<f64>() / 4.0).sqrt();
    let c = s
        .mean_curve(&tr.time, tr.series("hip_flexion_r").unwrap())
        .unwrap();
    assert_eq!(c.percent.len(), 101);
    assert_eq!(c.n_strides, 5);
    for (i, p) in c.percent.iter().enumerate() {
        let w = (2.0 * PI * p / 100.0).sin();
        assert!(
            (c.mean[i] - mean_amp * w).abs() < 1e-4,
            "mean at {p}%: {}",
            c.mean[i]
        );
        assert!(
            (c.sd[i] - sd_amp * w.abs()).abs() < 1e-4,
            "sd at {p}%: {}",
            c.sd[i]
        );
    }
    // Toe-off at 60 % of every stride.
    assert!(s
        .toe_off_percent
        .iter()
        .all(|t| (t.unwrap() - 60.0).abs() < 1e-9));
    // Spatiotemporal: v, two steps per period, step length v·T/2.
    let st = spatiotemporal(&tr, &s);
    assert!((st.velocity_mps - 1.2).abs() < 1e-9);
    assert_eq!(st.steps, 10);
    assert!((st.step_frequency_hz - 2.0 / period).abs() < 1e-9);
    assert!((st.step_length_m - 1.2 * period / 2.0).abs() < 1e-9);
    assert!((st.walk_ratio_m_s - (1.2 * period / 2.0) / (2.0 / period)).abs() < 1e-9);
    // Without pelvis_tx the summary velocity is used.
    tr.dofs.retain(|d| d.name != "pelvis_tx");
    assert_eq!(spatiotemporal(&tr, &s).velocity_mps, 99.0);
}

#[test]
fn events_detected_from_grf_when_trace_has_none() {
    let period = 1.0;
    let mut tr = synthetic("x", "TLU", "step1", period, 7, 1.0, |_| 1.0);
    tr.heel_strikes.clear();
    tr.toe_offs.clear();
    let s = analyze_strides(&tr, &StrideOptions::default()).unwrap();
    // Contact rises above 0.001 BW one sample after each heel strike at k·T.
    assert_eq!(s.total_strides, 7);
    for (k, &(a, b)) in s.strides.iter().enumerate() {
        assert!(
            (a - (k as f64 + 2.0) * period).abs() < 2.0 * DT,
            "stride {k} starts at {a}"
        );
        assert!((b - a - period).abs() < 2.0 * DT);
    }
    let to = s.mean_toe_off_percent().unwrap();
    assert!((to - 60.0).abs() < 0.5, "toe-off {to}%");
    let st = spatiotemporal(&tr, &s);
    assert!(
        (st.step_frequency_hz - 2.0).abs() < 0.01,
        "{}",
        st.step_frequency_hz
    );
}

#[test]
fn few_strides_use_all_without_skipping() {
    let tr = synthetic("x", "UBG", "two-step", 1.0, 3, 1.0, |_| 1.0);
    let s = analyze_strides(&tr, &StrideOptions::default()).unwrap();
    assert!(!s.skipped);
    assert_eq!(s.strides.len(), 3);
}

/// Issue 26: Table III's CPG window. A trace handed over to the CPG at 5.3 s: only the
/// strides from 7.3 s on (the last skipped) count, and the whole-run window (from the
/// third stride) is the old one; a trace without a hand-over keeps the old window.
#[test]
fn cpg_window_starts_two_seconds_after_the_hand_over() {
    let mut tr = synthetic("x", "TLU", "step1", 1.0, 12, 1.0, |_| 1.0);
    let whole = analyze_strides(&tr, &StrideOptions::whole_run()).unwrap();
    let old = analyze_strides(&tr, &StrideOptions::default()).unwrap();
    assert_eq!(whole, old, "no hand-over: the whole-run window");
    assert!(
        (whole.strides[0].0 - 2.0).abs() < 1e-9,
        "{:?}",
        whole.strides
    );
    tr.cpg_from_s = Some(5.3);
    let cpg = analyze_strides(&tr, &StrideOptions::default()).unwrap();
    assert_eq!(cpg.window_from_s, Some(7.3));
    assert!((cpg.strides[0].0 - 8.0).abs() < 1e-9, "{:?}", cpg.strides);
    assert_eq!(cpg.strides.len(), whole.strides.len() - 6);
    assert_eq!(cpg.strides.last(), whole.strides.last());
    assert_eq!(
        analyze_strides(&tr, &StrideOptions::whole_run()).unwrap(),
        whole
    );
    // Too few CPG-driven strides is the usual error.
    tr.cpg_from_s = Some(10.0);
    assert!(analyze_strides(&tr, &StrideOptions::default()).is_err());
}

#[test]
fn too_few_strides_is_a_clear_error() {
    let tr = synthetic("UBG fell", "UBG", "two-step", 1.0, 1, 1.0, |_| 1.0);
    let err = analyze_strides(&tr, &StrideOptions::default()).unwrap_err();
    assert!(
        matches!(
            err,
            ReportError::TooFewStrides {
                found: 1,
                needed: 2,
                ..
            }
        ),
        "{err}"
    );
    let msg = err.to_string();
    assert!(
        msg.contains("UBG fell") && msg.contains("1 complete stride"),
        "{msg}"
    );

    let dir = tempfile::tempdir().unwrap();
    assert!(matches!(
        write_report(std::slice::from_ref(&tr), dir.path()),
        Err(ReportError::TooFewStrides { .. })
    ));
    // With skip_unanalysable, the good trace is reported and the bad one is a warning.
    let good = synthetic("TLU ok", "TLU", "two-step", 1.0, 6, 1.0, |_| 1.0);
    let opts = ReportOptions {
        skip_unanalysable: true,
        ..Default::default()
    };
    let files = write_report_with(&[tr, good], dir.path(), &opts).unwrap();
    assert_eq!(files.rows.len(), 1);
    assert!(files.warnings.iter().any(|w| w.contains("UBG fell")));
}

#[test]
fn inconsistent_trace_is_an_error_not_a_panic() {
    let mut tr = synthetic("bad", "UBG", "two-step", 1.0, 5, 1.0, |_| 1.0);
    tr.dofs[2].values.pop();
    let err = analyze_strides(&tr, &StrideOptions::default()).unwrap_err();
    assert!(err.to_string().contains("hip_flexion_r"), "{err}");
    let mut tr2 = synthetic("bad2", "UBG", "two-step", 1.0, 5, 1.0, |_| 1.0);
    tr2.time[10] = tr2.time[9];
    assert!(matches!(
        analyze_strides(&tr2, &StrideOptions::default()),
        Err(ReportError::BadTrace { .. })
    ));
    assert!(normalize_stride(&[0.0, 1.0], &[0.0, 1.0], 0.5, 2.0, 11).is_err());
}

#[test]
fn trace_json_round_trip() {
    let tr = synthetic("UBG two-step", "UBG", "two-step", 1.0, 3, 1.0, |_| 1.0);
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("t.json");
    tr.save_json(&p).unwrap();
    let back = GaitTrace::load_json(&p).unwrap();
    // serde_json parses floats to within 1 ulp (no `float_roundtrip` feature): compare with a tolerance.
    assert_eq!(
        (&back.label, &back.stage, back.heel_strikes.len()),
        (&tr.label, &tr.stage, tr.heel_strikes.len())
    );
    assert_eq!(back.summary, tr.summary);
    assert_eq!(back.excitations.len(), 9);
    let close = |a: &[f64], b: &[f64]| {
        a.len() == b.len()
            && a.iter()
                .zip(b)
                .all(|(x, y)| (x - y).abs() <= 1e-12 * (1.0 + y.abs()))
    };
    assert!(close(&back.time, &tr.time));
    for (a, b) in back.dofs.iter().zip(&tr.dofs) {
        assert_eq!(a.name, b.name);
        assert!(close(&a.values, &b.values), "{}", a.name);
    }
    assert!(close(
        &back.excitations[3].reflex,
        &tr.excitations[3].reflex
    ));
    tr.save_json(&dir.path().join("b.trace.json")).unwrap();
    tr.save_json(&dir.path().join("a.trace.json")).unwrap();
    assert_eq!(GaitTrace::load_dir(dir.path()).unwrap().len(), 2);
    std::fs::write(&p, "{ not json").unwrap();
    assert!(matches!(
        GaitTrace::load_json(&p),
        Err(ReportError::Json { .. })
    ));
}

fn normative_dir() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/normative")
}

#[test]
fn normative_loaders_read_the_copied_files() {
    let n = Normative::bundled().unwrap();
    let d = Normative::load_dir(&normative_dir()).unwrap();
    assert!(d
        .knee_angle
        .file
        .ends_with("falisse2019_adult/knee_angle_deg.csv"));
    let same =
        |a: &NormCurve, b: &NormCurve| a.percent == b.percent && a.mean == b.mean && a.sd == b.sd;
    assert!(same(&n.pelvis_tilt, &d.pelvis_tilt) && same(&n.grf_anterior, &d.grf_anterior));
    assert!(same(&n.knee_moment, &d.knee_moment));
    assert!(n.emg_onoff == d.emg_onoff && n.ranges == d.ranges);
    assert_eq!(n.emg_onoff.len(), 51);
    assert_eq!(n.knee_angle.percent.len(), 100);
    // Falisse 2019: peak swing knee flexion about −66° at about 76 % (normative README).
    let (i, min) = n
        .knee_angle
        .mean
        .iter()
        .enumerate()
        .fold(
            (0, f64::INFINITY),
            |b, (i, &v)| if v < b.1 { (i, v) } else { b },
        );
    assert!((min + 66.0).abs() < 1.5, "{min}");
    assert!((n.knee_angle.percent[i] - 76.0).abs() < 3.0);
    assert!(n.grf_vertical.sd.is_some());
    let (lo, _) = n
        .ankle_moment
        .mean
        .iter()
        .fold((f64::INFINITY, 0), |b, &v| if v < b.0 { (v, 0) } else { b });
    assert!((lo + 1.46).abs() < 0.05, "{lo}");
    // Perry 1992 on intervals; HAM uses the biceps femoris long head only.
    assert_eq!(
        n.emg_on_intervals("hamstrings_r"),
        vec![(0.0, 5.0), (79.0, 100.0)]
    );
    assert_eq!(
        n.emg_on_intervals("glut_max"),
        vec![(0.0, 24.0), (94.0, 100.0)]
    );
    assert_eq!(
        n.emg_on_intervals("vasti_l"),
        vec![(0.0, 20.0), (87.0, 100.0)]
    );
    assert_eq!(n.emg_on_intervals("soleus"), vec![(3.0, 52.0)]);
    assert!(n.emg_on_intervals("no_such_muscle").is_empty());
    let speed = n.range("walking_speed").unwrap();
    assert_eq!(
        (speed.min, speed.max, speed.unit.as_str()),
        (0.92, 1.82, "m/s")
    );
    assert_eq!(
        n.range("step_frequency").map(|r| (r.min, r.max)),
        Some((1.5, 2.19))
    );
    assert_eq!(
        n.range("step_length").map(|r| (r.min, r.max)),
        Some((0.56, 0.92))
    );
}

#[test]
fn malformed_csv_gives_an_error_with_its_line() {
    let err =
        NormCurve::parse("percent_gait_cycle,mean,sd\n0,1,0.1\n1,abc,0.1\n", "x.csv").unwrap_err();
    assert!(matches!(err, ReportError::Csv { line: 3, .. }), "{err}");
    assert!(err.to_string().starts_with("x.csv:3:"), "{err}");
    assert!(
        err.to_string()
            .ends_with("column `mean`: `abc` is not a finite number"),
        "{err}"
    );
    let err = NormCurve::parse("percent_gait_cycle,mean,sd\n0,1\n", "y.csv").unwrap_err();
    assert!(matches!(err, ReportError::Csv { line: 2, .. }), "{err}");
    let err = NormCurve::parse("pct,mean\n0,1\n", "z.csv").unwrap_err();
    assert!(err.to_string().contains("percent_gait_cycle"), "{err}");
    let err = normative::parse_emg_onoff(
        "muscle,muscle_name,h0918_muscle,variant,burst,on_percent_gait_cycle,off_percent_gait_cycle\n\
         TA,\"tibialis, anterior\",tib_ant,primary,1,54,100\nTA,x,tib_ant,primary,1,60,20\n",
        "p.csv",
    )
    .unwrap_err();
    assert!(matches!(err, ReportError::Csv { line: 3, .. }), "{err}");
    // A quoted field may hold a line break (RFC 4180): the next record starts a line later.
    let err = normative::parse_emg_onoff(
        "muscle,muscle_name,h0918_muscle,variant,burst,on_percent_gait_cycle,off_percent_gait_cycle\n\
         TA,\"tibialis\nanterior\",tib_ant,primary,1,54,100\nTA,x,tib_ant,primary,1,60,20\n",
        "q.csv",
    )
    .unwrap_err();
    assert!(
        err.to_string().starts_with("q.csv:4: burst 60..20"),
        "{err}"
    );

    // A corrupted copy of the normative folder: the error names the file and line.
    let dir = tempfile::tempdir().unwrap();
    for f in normative::FILES {
        let dst = dir.path().join(f);
        std::fs::create_dir_all(dst.parent().unwrap()).unwrap();
        std::fs::copy(normative_dir().join(f), &dst).unwrap();
    }
    let bad = dir.path().join("falisse2019_adult/knee_angle_deg.csv");
    let mut text = std::fs::read_to_string(&bad).unwrap();
    text = text.replacen("\n1.0101,", "\n1.0101,oops", 1);
    std::fs::write(&bad, text).unwrap();
    let err = Normative::load_dir(dir.path()).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("knee_angle_deg.csv:3:"), "{msg}");
    std::fs::remove_file(&bad).unwrap();
    assert!(matches!(
        Normative::load_dir(dir.path()),
        Err(ReportError::Io { .. })
    ));
}

/// The study's stages and published values (`models/study/paper.json`, as `study` hands
/// them over).
fn paper() -> Paper {
    Paper::from_json(
        include_str!("../../../models/study/paper.json"),
        "paper.json",
    )
    .unwrap()
}

/// Default options with the study's paper.
fn with_paper() -> ReportOptions {
    ReportOptions {
        paper: paper(),
        ..Default::default()
    }
}

fn study_pair() -> Vec<GaitTrace> {
    vec![
        synthetic("UBG two-step", "UBG", "two-step", 1.1, 8, 1.2, alternating),
        synthetic("TLU two-step", "TLU", "two-step", 1.0, 8, 0.5, |_| 1.0),
        synthetic("TLU step 1", "TLU", "step1", 1.0, 8, 1.4, |_| 1.0),
    ]
}

#[test]
fn svg_figures_are_written_with_series_names() {
    let dir = tempfile::tempdir().unwrap();
    let files = write_report_with(&study_pair(), dir.path(), &with_paper()).unwrap();
    // To look at the figures: REPORT_DUMP=/some/dir cargo test -p report.
    if let Some(d) = std::env::var_os("REPORT_DUMP") {
        write_report_with(&study_pair(), Path::new(&d), &with_paper()).unwrap();
    }
    let names: Vec<String> = files
        .fig4
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        ["fig4_two-step.svg", "fig4_step1.svg", "fig4_tlu-stages.svg"]
    );
    let svg = std::fs::read_to_string(&files.fig4[0]).unwrap();
    assert!(svg.starts_with("<svg"));
    for s in [
        "UBG two-step",
        "TLU two-step",
        "A1 Hip flexion",
        "A2 Knee flexion",
        "B3 Ankle moment",
        "C2 Anterior-posterior GRF",
        "toe-off",
        "Falisse",
    ] {
        assert!(svg.contains(s), "fig4 lacks `{s}`");
    }
    assert!(!svg.contains("TLU step 1"));
    // 9 panels × 2 traces mean lines at least.
    assert!(svg.matches("<polyline").count() >= 18);
    let svg5 = std::fs::read_to_string(dir.path().join("fig5_ubg-two-step.svg")).unwrap();
    for s in [
        "GMAX (glut_max_r)",
        "TA (tib_ant_r)",
        "reflex",
        "CPG",
        "vestibular",
        "Perry",
    ] {
        assert!(svg5.contains(s), "fig5 lacks `{s}`");
    }
    assert_eq!(files.fig5.len(), 3);
    assert!(files.warnings.is_empty(), "{:?}", files.warnings);
    // Curves CSV: 101 rows + header, hip mean at 25 % = mean amplitude of strides 2..=6.
    let csv = std::fs::read_to_string(&files.curves[0]).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 102);
    let col = lines[0]
        .split(',')
        .position(|c| c == "hip_flexion_r.mean")
        .unwrap();
    let v: f64 = lines[26].split(',').nth(col).unwrap().parse().unwrap();
    assert!((v - (1.1 * 3.0 + 0.9 * 2.0) / 5.0).abs() < 1e-4, "{v}");
}

#[test]
fn missing_series_are_warned_not_fatal() {
    let mut tr = synthetic("UBG two-step", "UBG", "two-step", 1.0, 6, 1.0, |_| 1.0);
    tr.moments.clear();
    tr.excitations.retain(|m| m.name != "soleus_r");
    let dir = tempfile::tempdir().unwrap();
    let files = write_report(&[tr], dir.path()).unwrap();
    assert!(files.warnings.iter().any(|w| w.contains("ankle_r")));
    assert!(files.warnings.iter().any(|w| w.contains("soleus_r")));
    let svg5 = std::fs::read_to_string(&files.fig5[0]).unwrap();
    assert!(svg5.contains("SOL (soleus_r) (no data)"));
}

#[test]
fn table3_has_our_values_the_study_values_and_ranges() {
    let dir = tempfile::tempdir().unwrap();
    let files = write_report_with(&study_pair(), dir.path(), &with_paper()).unwrap();
    let md = std::fs::read_to_string(&files.table3_md).unwrap();
    assert!(
        md.contains("| Normal ranges | | 0.92–1.82 | | 1.50–2.19 | | 0.56–0.92 |"),
        "{md}"
    );
    // UBG: v 1.2, f = 2/1.1 = 1.818, L = 0.66, walk ratio 0.363; study 1.04, 1.67, 0.62, 0.62/1.67 = 0.371.
    assert!(
        md.contains("| UBG | Two-step optimization | 1.20 | 1.04 | 1.82 | 1.67 | 0.66 | 0.62 | 0.36 | 0.37 | 5 | no |"),
        "{md}"
    );
    // TLU two-step: v 0.5 (low), f 2.00, L 0.25 (low); study 0.97, 1.78, 0.54.
    assert!(
        md.contains(
            "| TLU | Two-step optimization | 0.50 (low) | 0.97 | 2.00 | 1.78 | 0.25 (low) | 0.54 |"
        ),
        "{md}"
    );
    assert!(
        md.contains("| TLU | Velocity control step 1 | 1.40 | 1.35 | 2.00 | 1.77 | 0.70 | 0.76 |"),
        "{md}"
    );
    // Study order: UBG, then TLU (two-step, step1).
    let order: Vec<&str> = files.rows.iter().map(|r| r.label.as_str()).collect();
    assert_eq!(order, ["UBG two-step", "TLU two-step", "TLU step 1"]);
    let csv = std::fs::read_to_string(&files.table3_csv).unwrap();
    assert!(
        csv.contains(
            "UBG,two-step,UBG two-step,walking_speed,m/s,1.2000,1.0400,0.9200,1.8200,true,5,false"
        ),
        "{csv}"
    );
    assert!(
        csv.contains(
            "TLU,two-step,TLU two-step,step_length,m,0.2500,0.5400,0.5600,0.9200,false,5,false"
        ),
        "{csv}"
    );
    assert!(
        csv.contains("UBG,two-step,UBG two-step,walk_ratio,m*s,0.3630,0.3713,,,,5,false"),
        "{csv}"
    );
    // Without the paper: no study values, the stage as given, rows by controller name.
    let bare = write_report(&study_pair(), dir.path()).unwrap();
    let md = std::fs::read_to_string(&bare.table3_md).unwrap();
    assert!(
        md.contains("| TLU | step1 | 1.40 | — | 2.00 | — | 0.70 | — |"),
        "{md}"
    );
    let order: Vec<&str> = bare.rows.iter().map(|r| r.label.as_str()).collect();
    assert_eq!(order, ["TLU step 1", "TLU two-step", "UBG two-step"]);
}

#[test]
fn study_reference_rows_and_stage_names() {
    let p = paper();
    let name = |s: &str| p.stage(s).map(|x| x.name.as_str());
    assert_eq!(name("two-step"), Some("two-step"));
    assert_eq!(name("Two-step optimization"), Some("two-step"));
    assert_eq!(name("two_step"), Some("two-step"));
    assert_eq!(name("velocity control step 3"), Some("step3"));
    assert_eq!(name("tlu-step2"), Some("step2"));
    assert_eq!(name("step-1"), Some("step1"));
    assert_eq!(name("mimic"), None);
    assert_eq!(name("step12"), None);
    assert_eq!(name("step1-seed2"), None);
    assert_eq!(name("reflex"), Some("reflex"));
    assert_eq!(name("gh2010-h0918v3"), Some("reflex"));
    assert_eq!(p.title("step2"), "Velocity control step 2");
    assert_eq!(p.title("mimic"), "mimic");
    let r = p.published("tlu", "step1").unwrap();
    assert_eq!(
        (r.velocity_mps, r.step_frequency_hz, r.step_length_m),
        (1.35, 1.77, 0.76)
    );
    assert_eq!(p.published("UBG", "step3").unwrap().velocity_mps, 1.25);
    let gh = p.published("GH2010", "reflex").unwrap();
    assert_eq!(
        (gh.velocity_mps, gh.step_frequency_hz, gh.step_length_m),
        (1.07, 1.79, 0.60)
    );
    // The reflex gait's values serve its controller at any stage, any controller at its stage.
    assert_eq!(p.published("gh2010", "run"), Some(gh));
    assert_eq!(p.published("UBG", "Reflex gait"), Some(gh));
    assert!(p.published("SomethingElse", "two-step").is_none());
    assert!(p.published("UBG", "mimic").is_none());
    // The study's order: the reflex gait's controller, UBG, TLU, then the others.
    let rank: Vec<usize> = ["GH2010", "ubg", "TLU", "X"]
        .iter()
        .map(|c| p.controller_rank(c))
        .collect();
    assert!(rank.windows(2).all(|w| w[0] < w[1]), "{rank:?}");
    // A data file that is not one is an error naming it.
    let e = Paper::from_json("{\"controllers\": 1}", "bad.json").unwrap_err();
    assert!(
        e.to_string()
            .starts_with("bad.json: not a paper description")
            && e.to_string().contains("line 1"),
        "{e}"
    );
}

#[path = "support/chromium.rs"]
mod chromium;

/// A made-up 3 s walk of the bundled model (pelvis forward at 1 m/s, hips swinging at 1 Hz,
/// activations ramping), rendered as GIF and SVG: real animation files for the page.
fn animations() -> Vec<Media> {
    let m = plant::Model::from_file(chromium::root().join("models/H0918v3.hfd")).unwrap();
    let mut r = render::Recording::new("synthetic walk");
    let idx = |n: &str| m.dof_index(n).unwrap();
    for k in 0..=300 {
        let t = k as f64 * 0.01;
        let mut q = [0.0; plant::NDOF];
        q[idx("pelvis_tx")] = t;
        q[idx("pelvis_ty")] = 0.95;
        q[idx("hip_flexion_r")] = 0.4 * (2.0 * PI * t).sin();
        q[idx("hip_flexion_l")] = -0.4 * (2.0 * PI * t).sin();
        r.samples.push(render::Sample {
            t,
            q,
            activation: (0..m.num_muscles())
                .map(|i| (t / 3.0 + i as f64 / 18.0) % 1.0)
                .collect(),
            grf: [[0.0, m.body_weight()], [0.0, 0.0]],
            cop: [[t, 0.0], [t, 0.0]],
        });
    }
    let clips = [render::Clip {
        model: &m,
        recording: &r,
    }];
    let o = render::Options {
        width: 320,
        height: 240,
        ..Default::default()
    };
    [render::Format::Gif, render::Format::Svg]
        .into_iter()
        .map(|f| Media {
            caption: format!("synthetic walk ({f:?})"),
            mime: f.mime().into(),
            bytes: render::render(&clips, &o, f).unwrap(),
        })
        .collect()
}

/// The page of the study pair with animations and provenance, written to `dir/report.html`.
fn html_page(dir: &Path) -> (std::path::PathBuf, HtmlReport) {
    let files = write_report_with(&study_pair(), dir, &with_paper()).unwrap();
    let mut page = HtmlReport::from_files("cpg-walk test report", &files).unwrap();
    page.animations = animations();
    page.provenance = vec![ProvenanceRow {
        what: "UBG two-step".into(),
        command: "cpg-walk study --out results/study --threads 2".into(),
        seed: Some(123),
        budget: "λ = 10, 400 generations".into(),
        wall_time_s: Some(115.3),
        notes: "selected 0019_38.406.par <robust 9/10>".into(),
    }];
    let path = dir.join("report.html");
    page.write(&path, &Normative::bundled().unwrap(), &paper())
        .unwrap();
    (path, page)
}

#[test]
fn html_page_is_one_self_contained_file() {
    let dir = tempfile::tempdir().unwrap();
    let (path, page) = html_page(dir.path());
    let html = std::fs::read_to_string(&path).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>") && html.trim_end().ends_with("</html>"));
    // Every image inline; nothing fetched from anywhere; no script.
    let n_media = page.animations.len() + page.fig4.len() + page.fig5.len();
    assert_eq!(html.matches("<img src=\"data:image/").count(), n_media);
    assert_eq!(html.matches("<img").count(), n_media);
    for bad in ["src=\"http", "href=\"http", "<script", "<link", "url(http"] {
        assert!(!html.contains(bad), "page contains `{bad}`");
    }
    // Table III with ours and the study's published numbers, the out-of-range flag.
    assert!(html.contains("<table id=\"table3\">"));
    assert_eq!(html.matches("<tr><td>UBG</td>").count(), 1);
    assert_eq!(html.matches("<tr><td>TLU</td>").count(), 2);
    assert!(
        html.contains("<td class=\"study\">1.04</td>"),
        "UBG two-step study velocity"
    );
    assert!(
        html.contains("class=\"out\">0.50 <small>low</small>"),
        "TLU 0.5 m/s is low"
    );
    // Provenance, escaped.
    assert!(html.contains("selected 0019_38.406.par &lt;robust 9/10&gt;"));
    assert!(html.contains("1.9 min (115 s)"));
    // Written atomically: no temporary file left beside it.
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().to_string())
        .filter(|n| n.starts_with(".tmp"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

/// The page opened from disk in a real headless Chromium (Debian's package, installed by
/// `scripts/ensure-chromium.sh` when missing): the table is there, every image decodes, no
/// console error; a full-page screenshot shows ink. The same checker must catch a broken
/// page (a corrupt image and a console error), or it could never fail.
#[test]
fn html_page_renders_in_headless_chromium() {
    let chrome = match chromium::ensure() {
        Ok(p) => p,
        Err(why) => {
            eprintln!("skipped: no headless Chromium: {why}");
            return;
        }
    };
    let dir = tempfile::tempdir().unwrap();
    let (path, page) = html_page(dir.path());
    let probe = "({ rows: document.querySelectorAll('#table3 tbody tr').length, \
                  cells: [...document.querySelectorAll('#table3 td')].map(c => c.textContent), \
                  sections: [...document.querySelectorAll('section')].map(s => s.id) })";
    let c = chromium::check_page(&chrome, &path, 1280, probe).unwrap();
    assert!(c.errors.is_empty(), "browser errors: {:#?}", c.errors);
    let n_media = page.animations.len() + page.fig4.len() + page.fig5.len();
    assert_eq!(c.images.len(), n_media, "{:?}", c.images);
    for i in &c.images {
        assert_eq!(i["ok"], true, "image did not decode: {i}");
    }
    // The 320×240 animations keep their size.
    assert!(c
        .images
        .iter()
        .any(|i| i["width"] == 320 && i["height"] == 240));
    assert_eq!(
        c.probe["rows"],
        1 + 3,
        "normal ranges + 3 rows: {}",
        c.probe
    );
    let cells: Vec<&str> = c.probe["cells"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert!(
        cells.contains(&"1.04") && cells.contains(&"UBG"),
        "{cells:?}"
    );
    assert_eq!(
        c.probe["sections"],
        serde_json::json!(["table", "animations", "fig4", "fig5", "provenance"])
    );
    let (w, h, ink) = chromium::png_coverage(&c.screenshot);
    let shot = Path::new(env!("CARGO_TARGET_TMPDIR")).join("report-html-screenshot.png");
    std::fs::write(&shot, &c.screenshot).unwrap();
    eprintln!(
        "report.html: {} bytes, {n_media} images decoded, loaded in {:.2} s; screenshot {w}×{h} px, {:.1} % inked → {}",
        std::fs::metadata(&path).unwrap().len(),
        c.load_s,
        100.0 * ink,
        shot.display()
    );
    // The page's width less a scroll bar.
    assert!((1250..=1280).contains(&w), "{w}×{h}");
    assert!(
        h as f64 >= c.page_size.1.min(16000.0) - 1.0 && h > 2000,
        "{w}×{h}"
    );
    assert!(ink > 0.05, "screenshot nearly blank: {:.3} inked", ink);

    // The checker itself: a corrupt image and a console error must be reported.
    let bad = dir.path().join("broken.html");
    std::fs::write(
        &bad,
        "<!DOCTYPE html><html><body><table id=\"table3\"></table>\
         <img alt=\"corrupt\" src=\"data:image/gif;base64,R0lGODlhAQABAIAAAP8AAP8AACH5BAAAAAAALAAAAAABAAEAAAICRAEAOw==xx\">\
         <img alt=\"truncated\" src=\"data:image/png;base64,iVBORw0KGgo=\">\
         <script>console.error('deliberate')</script></body></html>",
    )
    .unwrap();
    let c = chromium::check_page(&chrome, &bad, 400, "1").unwrap();
    assert!(
        c.errors.iter().any(|e| e.contains("deliberate")),
        "{:?}",
        c.errors
    );
    let broken: Vec<&serde_json::Value> = c.images.iter().filter(|i| i["ok"] != true).collect();
    assert!(
        broken.iter().any(|i| i["alt"] == "truncated"),
        "a truncated PNG must fail to decode: {:?}",
        c.images
    );
}
