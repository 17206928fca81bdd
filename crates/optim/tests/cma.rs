//! Behaviour of the CMA-ES run: bounds, determinism across threads and seeds,
//! checkpoint/resume, failures, stop rules, IPOP.

use optim::testfns::{rosenbrock, sphere};
use optim::{
    minimize, BoundaryHandling, Cma, CmaSettings, Ipop, ParInfo, StopReason, StopSettings,
};
use std::ops::ControlFlow;
use std::sync::atomic::{AtomicUsize, Ordering};

/// A default-settings CMA-ES over `p` with the stop rules `stop`.
fn with_stop(p: &[ParInfo], stop: StopSettings) -> Cma {
    Cma::new(
        p,
        CmaSettings {
            stop,
            ..CmaSettings::default()
        },
    )
    .unwrap()
}

fn infos(n: usize, mean: f64, std: f64, min: f64, max: f64) -> Vec<ParInfo> {
    (0..n)
        .map(|i| ParInfo {
            name: format!("p{i}"),
            mean,
            std,
            min,
            max,
        })
        .collect()
}

fn state_json(cma: &Cma) -> String {
    serde_json::to_string(cma).unwrap()
}

fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

#[test]
fn initial_sigma_and_covariance_follow_the_stds() {
    let mut p = infos(3, 0.0, 1.0, -5.0, 5.0);
    p[0].std = 0.1;
    p[1].std = 0.2;
    p[2].std = 0.4;
    let cma = Cma::new(&p, CmaSettings::default()).unwrap();
    let rms = ((0.01f64 + 0.04 + 0.16) / 3.0).sqrt();
    assert!((cma.sigma() - rms).abs() < 1e-15);
    for (s, e) in cma.std().iter().zip([0.1, 0.2, 0.4]) {
        assert!((s - e).abs() < 1e-15, "{s} vs {e}");
    }
    assert_eq!(cma.lambda(), 7);
}

#[test]
fn optimum_on_a_bound_is_found_and_no_point_leaves_the_box() {
    // f = Σ (x_i + 0.5)² on [0, 2]ⁿ except x_0 ∈ [−3, 3]: optimum x = (−0.5, 0, …, 0).
    let n = 6;
    let mut p = infos(n, 1.0, 0.5, 0.0, 2.0);
    p[0].min = -3.0;
    p[0].max = 3.0;
    for boundary in [
        BoundaryHandling::Reflect,
        BoundaryHandling::Resample { max_tries: 100 },
        BoundaryHandling::Clamp,
    ] {
        let outside = AtomicUsize::new(0);
        let stop = StopSettings {
            max_evaluations: Some(20_000),
            ..StopSettings::default()
        };
        let mut cma = Cma::new(
            &p,
            CmaSettings {
                seed: 7,
                boundary,
                stop,
                ..CmaSettings::default()
            },
        )
        .unwrap();
        let lo: Vec<f64> = p.iter().map(|q| q.min).collect();
        let hi: Vec<f64> = p.iter().map(|q| q.max).collect();
        let f = |x: &[f64]| {
            if x.iter()
                .zip(lo.iter().zip(&hi))
                .any(|(v, (l, h))| v < l || v > h)
            {
                outside.fetch_add(1, Ordering::Relaxed);
            }
            x.iter().map(|v| (v + 0.5).powi(2)).sum::<f64>()
        };
        let res = minimize(&mut cma, f, |_| ControlFlow::Continue(())).unwrap();
        assert_eq!(outside.load(Ordering::Relaxed), 0, "{boundary:?}");
        let best = res.best.unwrap();
        eprintln!(
            "{boundary:?}: {:?} after {} evaluations, best {:?}",
            res.stop, res.evaluations, best
        );
        assert!(
            (best.point[0] + 0.5).abs() < 1e-4,
            "{boundary:?}: {:?}",
            best.point
        );
        for &v in &best.point[1..] {
            assert!((0.0..1e-6).contains(&v), "{boundary:?}: {:?}", best.point);
        }
        assert!(
            (best.fitness - 0.25 * (n - 1) as f64).abs() < 1e-5,
            "{boundary:?}: {}",
            best.fitness
        );
        let m = cma.mean_in_bounds();
        assert!(m
            .iter()
            .zip(lo.iter().zip(&hi))
            .all(|(v, (l, h))| v >= l && v <= h));
    }
}

fn bounded_rosenbrock_run(seed: u64, threads: usize) -> Cma {
    let p = infos(8, 0.0, 0.5, -0.8, 2.0); // the bounds make reflection happen
    let stop = StopSettings {
        max_generations: Some(250),
        ..StopSettings::default()
    };
    let mut cma = Cma::new(
        &p,
        CmaSettings {
            seed,
            lambda: Some(10),
            stop,
            ..CmaSettings::default()
        },
    )
    .unwrap();
    in_pool(threads, || {
        minimize(&mut cma, rosenbrock, |_| ControlFlow::Continue(())).unwrap()
    });
    cma
}

#[test]
fn one_and_four_threads_give_identical_bits() {
    let a = bounded_rosenbrock_run(11, 1);
    let b = bounded_rosenbrock_run(11, 4);
    assert_eq!(a.generation(), 250);
    assert_eq!(state_json(&a), state_json(&b));
    let (ba, bb) = (a.best().unwrap(), b.best().unwrap());
    assert_eq!(ba.fitness.to_bits(), bb.fitness.to_bits());
    assert!(ba
        .point
        .iter()
        .zip(&bb.point)
        .all(|(x, y)| x.to_bits() == y.to_bits()));
}

#[test]
fn different_seeds_give_different_runs() {
    let a = bounded_rosenbrock_run(1, 2);
    let b = bounded_rosenbrock_run(2, 2);
    assert_ne!(a.best().unwrap().point, b.best().unwrap().point);
    assert_ne!(a.sigma(), b.sigma());
}

#[test]
fn killed_and_resumed_run_equals_the_uninterrupted_one() {
    let dir = tempfile::tempdir().unwrap();
    let ck = dir.path().join("state.json");
    let p = infos(10, 0.0, 0.5, -0.8, 2.0);
    let settings = CmaSettings {
        seed: 5,
        lambda: Some(10),
        stop: StopSettings {
            max_generations: Some(300),
            min_progress: Some(1e-9),
            min_progress_samples: 40,
            ..StopSettings::default()
        },
        ..CmaSettings::default()
    };
    let mut full = Cma::new(&p, settings.clone()).unwrap();
    minimize(&mut full, rosenbrock, |_| ControlFlow::Continue(())).unwrap();

    // Checkpoint after every generation; "kill" at generation 123.
    let mut first = Cma::new(&p, settings).unwrap();
    minimize(&mut first, rosenbrock, |c| {
        c.save_checkpoint(&ck).unwrap();
        if c.generation() == 123 {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    })
    .unwrap();
    assert_eq!(first.stop_reason(), Some(&StopReason::Aborted));
    drop(first);
    let mut resumed = Cma::load_checkpoint(&ck).unwrap();
    assert_eq!(resumed.generation(), 123);
    assert!(!resumed.is_stopped());
    minimize(&mut resumed, rosenbrock, |_| ControlFlow::Continue(())).unwrap();
    assert_eq!(state_json(&resumed), state_json(&full));
    assert_eq!(resumed.best(), full.best());

    // A checkpoint between ask and tell resumes too (the pending population is state).
    let mut a = Cma::new(&infos(4, 1.0, 0.3, -5.0, 5.0), CmaSettings::default()).unwrap();
    let pending: Vec<Vec<f64>> = a.ask().iter().map(|c| c.evaluated.clone()).collect();
    a.save_checkpoint(&ck).unwrap();
    let mut b = Cma::load_checkpoint(&ck).unwrap();
    let again: Vec<Vec<f64>> = b.ask().iter().map(|c| c.evaluated.clone()).collect();
    assert_eq!(pending, again);
    let f: Vec<f64> = pending.iter().map(|x| sphere(x)).collect();
    a.tell(&f).unwrap();
    b.tell(&f).unwrap();
    assert_eq!(state_json(&a), state_json(&b));
}

#[test]
fn corrupt_checkpoints_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let ck = dir.path().join("bad.json");
    std::fs::write(&ck, "{ not json").unwrap();
    let e = Cma::load_checkpoint(&ck).unwrap_err().to_string();
    assert!(e.contains("bad.json"), "{e}");
    assert!(Cma::load_checkpoint(dir.path().join("missing.json")).is_err());
    // Shapes that do not fit together are refused, not a later panic.
    let cma = Cma::new(&infos(3, 0.0, 1.0, -5.0, 5.0), CmaSettings::default()).unwrap();
    let mut v: serde_json::Value = serde_json::to_value(&cma).unwrap();
    v["free"] = serde_json::json!([0, 1]);
    std::fs::write(&ck, v.to_string()).unwrap();
    assert!(Cma::load_checkpoint(&ck)
        .unwrap_err()
        .to_string()
        .contains("inconsistent"));
}

#[test]
fn failed_and_panicking_evaluations_are_bad_fitness() {
    let p = infos(5, 1.0, 0.5, -1e12, 1e12);
    let stop = StopSettings {
        target_fitness: Some(1e-8),
        max_evaluations: Some(50_000),
        ..StopSettings::default()
    };
    let mut cma = Cma::new(
        &p,
        CmaSettings {
            seed: 3,
            stop,
            ..CmaSettings::default()
        },
    )
    .unwrap();
    let calls = AtomicUsize::new(0);
    let f = |x: &[f64]| {
        let k = calls.fetch_add(1, Ordering::Relaxed);
        if x[0] > 1.2 {
            f64::NAN
        } else if x[1] > 1.3 {
            f64::INFINITY
        } else if x[2] > 1.4 {
            panic!("objective failure (expected by this test)")
        } else {
            std::hint::black_box(k);
            sphere(x)
        }
    };
    let res = minimize(&mut cma, f, |_| ControlFlow::Continue(())).unwrap();
    assert!(
        res.stop.contains(&StopReason::TargetFitness),
        "{:?}",
        res.stop
    );
    assert!(res.best.unwrap().fitness <= 1e-8);
    let stop = StopSettings {
        max_failures: Some(0),
        ..StopSettings::default()
    };
    let mut cma = with_stop(&p, stop);
    let res = minimize(&mut cma, |_| f64::NAN, |_| ControlFlow::Continue(())).unwrap();
    assert_eq!(res.generations, 1);
    assert!(
        matches!(res.stop[0], StopReason::TooManyFailures { failures: 8 }),
        "{:?}",
        res.stop
    );
}

#[test]
fn stop_rules_fire_and_are_reported() {
    let p = infos(4, 1.0, 0.5, -10.0, 10.0);
    let run = |stop: StopSettings, f: fn(&[f64]) -> f64| {
        let mut cma = Cma::new(
            &p,
            CmaSettings {
                stop,
                ..CmaSettings::default()
            },
        )
        .unwrap();
        minimize(&mut cma, f, |_| ControlFlow::Continue(())).unwrap()
    };
    let r = run(
        StopSettings {
            max_generations: Some(17),
            ..StopSettings::default()
        },
        sphere,
    );
    assert_eq!(
        (r.generations, r.stop.clone()),
        (17, vec![StopReason::MaxGenerations])
    );
    let r = run(
        StopSettings {
            max_evaluations: Some(100),
            ..StopSettings::default()
        },
        sphere,
    );
    assert_eq!(r.evaluations, 104); // whole generations of λ = 8
    let r = run(StopSettings::default(), |_| 3.0);
    assert!(matches!(r.stop[0], StopReason::FlatFitness { range } if range == 0.0));
    assert_eq!(r.generations, 1);
    // A plateau: the generation best stops improving, SCONE's min_progress fires.
    let stop = StopSettings {
        min_progress: Some(1e-4),
        min_progress_samples: 30,
        flat_fitness_epsilon: None,
        ..StopSettings::default()
    };
    let r = run(stop, |x| sphere(x).max(0.5));
    assert!(
        matches!(r.stop[0], StopReason::MinProgress { .. }),
        "{:?}",
        r.stop
    );
    assert!(
        r.generations >= 30 && r.generations < 2000,
        "{}",
        r.generations
    );
    let r = run(
        StopSettings {
            tol_x: Some(1e-3),
            ..StopSettings::default()
        },
        sphere,
    );
    assert_eq!(r.stop, vec![StopReason::TolX]);
    assert!(r.best.unwrap().fitness < 1e-4);
}

#[test]
fn min_progress_trend_is_reported() {
    let p = infos(4, 1.0, 0.5, -10.0, 10.0);
    let stop = StopSettings {
        min_progress: Some(1e-12),
        min_progress_samples: 20,
        max_generations: Some(40),
        ..StopSettings::default()
    };
    let mut cma = with_stop(&p, stop);
    minimize(&mut cma, sphere, |c| {
        assert_eq!(c.progress().is_some(), c.generation() >= 20);
        ControlFlow::Continue(())
    })
    .unwrap();
    let pr = cma.progress().unwrap();
    assert!(pr.slope < 0.0 && pr.progress > 0.0, "{pr:?}");
}

#[test]
fn ipop_restarts_with_doubled_population() {
    let p = infos(5, 1.0, 0.5, -10.0, 10.0);
    let stop = StopSettings {
        tol_x: Some(1e-3),
        ..StopSettings::default()
    };
    let ipop = Some(Ipop {
        max_restarts: 2,
        increase: 2.0,
    });
    let mut cma = Cma::new(
        &p,
        CmaSettings {
            stop,
            ipop,
            ..CmaSettings::default()
        },
    )
    .unwrap();
    assert_eq!(cma.lambda(), 8);
    let mut lambdas = Vec::new();
    minimize(&mut cma, sphere, |c| {
        lambdas.push(c.lambda());
        ControlFlow::Continue(())
    })
    .unwrap();
    let r = cma.restarts();
    assert_eq!(r.len(), 2);
    assert_eq!((r[0].lambda, r[1].lambda), (16, 32));
    assert_eq!(r[0].reasons, vec![StopReason::TolX]);
    assert_eq!(cma.stop_reasons(), &[StopReason::TolX]);
    assert_eq!(lambdas.last(), Some(&32));
    let gens: u64 = cma.generation();
    assert_eq!(
        cma.evaluations(),
        r[0].generation * 8
            + (r[1].generation - r[0].generation) * 16
            + (gens - r[1].generation) * 32
    );
}

#[test]
fn fixed_parameters_stay_put_and_reports_describe_the_generation() {
    let mut p = infos(4, 0.5, 0.2, -1.0, 1.0);
    p[2].std = 0.0;
    p[2].mean = 0.25;
    let mut cma = Cma::new(
        &p,
        CmaSettings {
            lambda: Some(6),
            ..CmaSettings::default()
        },
    )
    .unwrap();
    assert_eq!(cma.free_indices(), &[0, 1, 3]);
    let mean0 = cma.mean_in_bounds();
    let std0 = cma.std();
    let pop: Vec<Vec<f64>> = cma.ask().iter().map(|c| c.evaluated.clone()).collect();
    assert!(pop.iter().all(|x| x.len() == 4 && x[2] == 0.25));
    let f: Vec<f64> = pop.iter().map(|x| sphere(x)).collect();
    cma.tell(&f).unwrap();
    let rep = cma.last_generation().unwrap();
    assert_eq!(rep.generation, 0);
    assert_eq!((rep.mean.clone(), rep.std.clone()), (mean0, std0));
    let ibest = (0..6).min_by(|&a, &b| f[a].total_cmp(&f[b])).unwrap();
    assert_eq!(rep.best, pop[ibest]);
    assert_eq!(rep.best_fitness, f[ibest]);
    assert_eq!(cma.std()[2], 0.0);
}

#[test]
fn misuse_and_bad_parameters_are_errors() {
    let p = infos(3, 0.0, 1.0, -5.0, 5.0);
    let mut cma = Cma::new(&p, CmaSettings::default()).unwrap();
    assert!(cma.tell(&[1.0; 7]).is_err(), "tell before ask");
    let lambda = cma.ask().len();
    assert!(cma.tell(&vec![1.0; lambda + 1]).is_err());
    assert!(cma.tell(&vec![1.0; lambda]).is_ok());
    let mut bad = p.clone();
    bad[1].mean = 9.0;
    assert!(Cma::new(&bad, CmaSettings::default()).is_err());
    let mut bad = p.clone();
    bad[0].std = f64::NAN;
    assert!(Cma::new(&bad, CmaSettings::default()).is_err());
    let fixed: Vec<ParInfo> = p
        .iter()
        .map(|q| ParInfo {
            std: 0.0,
            ..q.clone()
        })
        .collect();
    assert!(Cma::new(&fixed, CmaSettings::default()).is_err());
    assert!(Cma::new(
        &p,
        CmaSettings {
            lambda: Some(1),
            ..CmaSettings::default()
        }
    )
    .is_err());
    assert!(Cma::new(
        &p,
        CmaSettings {
            mu: Some(20),
            lambda: Some(10),
            ..CmaSettings::default()
        }
    )
    .is_err());
}

#[test]
fn rounding_to_eight_digits_is_applied_to_evaluated_points() {
    let p = infos(3, 0.123456789, 0.01, -1.0, 1.0);
    let mut cma = Cma::new(
        &p,
        CmaSettings {
            round_digits: Some(8),
            ..CmaSettings::default()
        },
    )
    .unwrap();
    for c in cma.ask() {
        for (&e, &x) in c.evaluated.iter().zip(&c.sample) {
            assert_eq!(e, format!("{:.7e}", e).parse::<f64>().unwrap());
            assert!((e - x).abs() <= 1e-8);
        }
    }
}
