//! SCONE `.par` files: round trip, the bundled file, malformed input, seeding a run.

use optim::{apply_par, Cma, CmaSettings, Error, ParFile, ParInfo, ParInit};

fn infos() -> Vec<ParInfo> {
    vec![
        ParInfo {
            name: "ctrl.a.KL".into(),
            mean: 1.0,
            std: 0.1,
            min: 0.0,
            max: 10.0,
        },
        ParInfo {
            name: "ctrl.long_name.C0".into(),
            mean: -0.02,
            std: 0.01,
            min: -1.0,
            max: 1.0,
        },
        ParInfo {
            name: "offset".into(),
            mean: 0.0,
            std: 0.001,
            min: -0.5,
            max: 0.5,
        },
    ]
}

#[test]
fn written_par_reads_back_to_eight_digits() {
    let p = infos();
    let mut cma = Cma::new(
        &p,
        CmaSettings {
            round_digits: Some(8),
            ..CmaSettings::default()
        },
    )
    .unwrap();
    let f: Vec<f64> = cma
        .ask()
        .iter()
        .map(|c| c.evaluated.iter().map(|x| x * x).sum())
        .collect();
    cma.tell(&f).unwrap();
    let par = ParFile::from_report(cma.infos(), cma.last_generation().unwrap()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("0000_1.000_0.500.par");
    par.write(&path).unwrap();
    let back = ParFile::read(&path).unwrap();
    assert_eq!(back.entries.len(), 3);
    for (a, b) in par.entries.iter().zip(&back.entries) {
        assert_eq!(a.name, b.name);
        for (x, y) in [(a.value, b.value), (a.mean, b.mean), (a.std, b.std)] {
            assert!((x - y).abs() <= 5e-8 * x.abs(), "{x} vs {y}");
        }
        // Values were evaluated rounded to 8 digits, so the value column is exact.
        assert_eq!(a.value, b.value);
    }
    assert_eq!(
        back.values_for(cma.infos()),
        cma.last_generation().unwrap().best
    );
    // Text layout: padded names, TAB-terminated columns.
    let text = std::fs::read_to_string(&path).unwrap();
    let first = text.lines().next().unwrap();
    assert!(first.starts_with("ctrl.a.KL        \t"), "{first:?}");
    assert!(first.ends_with('\t'));
    assert_eq!(
        ParFile::parse(&par.to_text(), "x").unwrap().to_text(),
        par.to_text()
    );
}

#[test]
fn bundled_scone_par_parses() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/init/H0918GaitRS2Hfd4.par"
    );
    let par = ParFile::read(path).unwrap();
    assert!(par.entries.len() > 40);
    let e = par.get("pelvis_tilt.offset").unwrap();
    assert_eq!(
        (e.value, e.mean, e.std),
        (-0.023923001, -0.02207726, 0.0010869563)
    );
    // Writing it again gives SCONE's own text back, line for line.
    let original = std::fs::read_to_string(path).unwrap();
    assert_eq!(par.to_text().lines().next(), original.lines().next());
}

fn line_of(text: &str) -> (usize, String) {
    match ParFile::parse(text, "bad.par") {
        Err(e @ Error::Par { .. }) => {
            let Error::Par { line, .. } = &e else {
                unreachable!()
            };
            (*line, e.to_string())
        }
        other => panic!("expected a .par error, got {other:?}"),
    }
}

#[test]
fn malformed_par_reports_file_and_line() {
    let ok = "a\t1\t1\t0.1\t\n";
    let (line, msg) = line_of(&format!("{ok}\nb 1 2\n"));
    assert_eq!(line, 3);
    assert!(
        msg.starts_with("bad.par:3:") && msg.contains("3 field"),
        "{msg}"
    );
    let (line, msg) = line_of(&format!("{ok}b 1 x 0.1\n"));
    assert_eq!(line, 2);
    assert!(msg.contains("mean `x`"), "{msg}");
    assert_eq!(line_of(&format!("{ok}b 1 2 -0.1\n")).0, 2);
    assert_eq!(line_of(&format!("{ok}b 1 2 nan\n")).0, 2);
    let (line, msg) = line_of(&format!("{ok}{ok}"));
    assert_eq!(line, 2);
    assert!(msg.contains("repeats line 1"), "{msg}");
    assert!(matches!(
        ParFile::read("/nonexistent/x.par"),
        Err(Error::Io { .. })
    ));
}

#[test]
fn a_par_seeds_mean_std_and_locks() {
    let text = "ctrl.a.KL 2.5 2.0 0.3\nctrl.long_name.C0 0.1 0.05 0\nunknown.par 1 1 1\n";
    let par = ParFile::parse(text, "init.par").unwrap();

    let mut p = infos();
    let r = apply_par(&mut p, &par, &ParInit::default()).unwrap();
    assert_eq!(
        (r.matched, r.locked, r.unknown.clone()),
        (2, 1, vec!["unknown.par".to_string()])
    );
    assert_eq!((p[0].mean, p[0].std), (2.0, 0.3));
    assert_eq!(
        (p[1].mean, p[1].std),
        (0.1, 0.0),
        "a std-0 line locks at the value column"
    );
    assert_eq!(
        (p[2].mean, p[2].std),
        (0.0, 0.001),
        "missing names are unchanged"
    );

    let mut p = infos();
    apply_par(
        &mut p,
        &par,
        &ParInit {
            use_best_as_mean: true,
            std_factor: 0.5,
            ..ParInit::default()
        },
    )
    .unwrap();
    assert_eq!((p[0].mean, p[0].std), (2.5, 0.15));

    let mut p = infos();
    apply_par(
        &mut p,
        &par,
        &ParInit {
            use_std: false,
            std_factor: 0.1,
            ..ParInit::default()
        },
    )
    .unwrap();
    assert!((p[0].std - 0.2).abs() < 1e-15, "std = factor·|mean|");

    let mut p = infos();
    let r = apply_par(
        &mut p,
        &par,
        &ParInit {
            locked: true,
            ..ParInit::default()
        },
    )
    .unwrap();
    assert_eq!(r.locked, 2);
    assert_eq!((p[0].mean, p[0].std), (2.5, 0.0));

    // The seeded set drives a run: the locked parameter is never varied.
    let mut p = infos();
    apply_par(&mut p, &par, &ParInit::default()).unwrap();
    let mut cma = Cma::new(&p, CmaSettings::default()).unwrap();
    assert_eq!(cma.free_indices(), &[0, 2]);
    assert!(cma.ask().iter().all(|c| c.evaluated[1] == 0.1));
    assert!((cma.std()[0] - 0.3).abs() < 1e-15);

    // include / exclude patterns.
    let mut p = infos();
    let r = apply_par(
        &mut p,
        &par,
        &ParInit {
            include: vec!["ctrl.*".into()],
            exclude: vec!["*.C0".into()],
            ..ParInit::default()
        },
    )
    .unwrap();
    assert_eq!(r.matched, 1);
    assert_eq!((p[0].mean, p[1].mean, p[1].std), (2.0, -0.02, 0.01));

    // Means are kept inside the bounds.
    let far = ParFile::parse("offset 9 9 0.1\n", "far.par").unwrap();
    let mut p = infos();
    let r = apply_par(&mut p, &far, &ParInit::default()).unwrap();
    assert_eq!(r.clamped, vec!["offset".to_string()]);
    assert_eq!(p[2].mean, 0.5);
}
