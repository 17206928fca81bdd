//! One step of all 18 H0918v3 muscles: `eval` (+ Wang 2012 rate) for both contraction models,
//! and the SIMD batch (`MuscleBatch::eval`) on each instruction set of this CPU.
//! Report: time per iteration / 18 = ns per muscle.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use lanes::available_archs;
use muscle::{
    ActivationModel, BatchInput, BatchOutput, FiberRatios, MuscleBatch, MuscleConfig, MuscleModel,
    MuscleOutput, MuscleParams, MuscleState, Wang2012Muscle,
};

const MODEL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/H0918v3.hfd");

fn muscles() -> Vec<MuscleParams> {
    let root = zml::parse_file(MODEL).expect("models/H0918v3.hfd is needed for the benchmark");
    let model = root.get("model").unwrap_or(&root);
    model
        .all("point_path_muscle")
        .map(|n| {
            MuscleParams::new(
                n.str("name").unwrap(),
                n.f64("max_isometric_force").unwrap(),
                n.f64("optimal_fiber_length").unwrap(),
                n.f64("tendon_slack_length").unwrap(),
                n.f64("pennation_angle").unwrap(),
            )
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let ms = muscles();
    assert_eq!(ms.len(), 18);
    let wang: Vec<Wang2012Muscle> = ms
        .iter()
        .map(|p| Wang2012Muscle::new(p, &FiberRatios::default(), 0.25e6, 1059.7).unwrap())
        .collect();
    // Slightly stretched MTUs around the optimal length, half-active fibers near equilibrium.
    let l_mtu: Vec<f64> = ms
        .iter()
        .enumerate()
        .map(|(i, p)| {
            (p.tendon_slack_length + p.optimal_fiber_length * p.pennation_angle.cos())
                * (1.0 + 0.004 * (i % 5) as f64)
        })
        .collect();
    let excitation: Vec<f64> = (0..18).map(|i| 0.05 + 0.05 * i as f64).collect();
    for (label, cfg) in [
        ("m2012fast+hyfydy", MuscleConfig::default()),
        (
            "m2012fast+opensim",
            MuscleConfig {
                activation: ActivationModel::OpenSim,
                ..Default::default()
            },
        ),
        (
            "gh2010+hyfydy",
            MuscleConfig {
                model: MuscleModel::GH2010,
                ..Default::default()
            },
        ),
        // OpenSim's Millard2012EquilibriumMuscle with its default curves and H0918v3.osim's
        // fibre damping (issue 30: the `.osim` engine's muscle stage).
        (
            "opensim-millard+opensim",
            MuscleConfig {
                model: MuscleModel::OpenSimMillard { beta: 0.1 },
                activation: ActivationModel::OpenSim,
                ..Default::default()
            },
        ),
    ] {
        let states: Vec<MuscleState> = ms
            .iter()
            .zip(&l_mtu)
            .map(|(p, &l)| p.equilibrium_state(&cfg, l, 0.5))
            .collect();
        let mut out = [MuscleOutput::default(); 18];
        c.bench_function(&format!("eval_18_muscles/{label}"), |b| {
            b.iter(|| {
                for i in 0..18 {
                    out[i] = ms[i].eval(
                        black_box(&cfg),
                        black_box(&states[i]),
                        black_box(excitation[i]),
                        black_box(l_mtu[i]),
                        0.0,
                    );
                }
                black_box(&out);
            })
        });
        let mut inp = BatchInput::new(ms.len());
        for i in 0..ms.len() {
            inp.set_state(i, &states[i]);
            inp.excitation[i] = excitation[i];
            inp.l_mtu[i] = l_mtu[i];
        }
        let mut bout = BatchOutput::new(ms.len());
        for arch in available_archs() {
            let batch = MuscleBatch::with_arch(&ms, &cfg, arch);
            let name = format!("{arch:?}");
            let name = name.split('(').next().unwrap_or("");
            c.bench_function(&format!("batch_18_muscles/{label}/{name}"), |b| {
                b.iter(|| {
                    batch.eval(&ms, black_box(&inp), &mut bout);
                    black_box(&bout);
                })
            });
        }
        c.bench_function(&format!("eval_and_wang2012_18_muscles/{label}"), |b| {
            b.iter(|| {
                let mut e = 0.0;
                for i in 0..18 {
                    let o = ms[i].eval(
                        black_box(&cfg),
                        black_box(&states[i]),
                        black_box(excitation[i]),
                        black_box(l_mtu[i]),
                        0.0,
                    );
                    e += wang[i].rate(&o).total;
                }
                black_box(e)
            })
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(2));
    targets = bench
}
criterion_main!(benches);
