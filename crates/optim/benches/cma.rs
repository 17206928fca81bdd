//! `cargo bench -p optim`: one CMA generation (ask + tell, amortized lazy
//! eigendecomposition) at n = 10 and at the study's size n = 105, λ = 10.

use criterion::{criterion_group, criterion_main, Criterion};
use optim::bench::{benchmark_stop_settings, noise_generation};
use optim::{Cma, CmaSettings, ParInfo};

fn generation(c: &mut Criterion) {
    for (n, lambda) in [(10usize, 10usize), (105, 10)] {
        let infos: Vec<ParInfo> = (0..n)
            .map(|i| ParInfo {
                name: format!("p{i}"),
                mean: 1.0,
                std: 0.1,
                min: -10.0,
                max: 10.0,
            })
            .collect();
        let settings = CmaSettings {
            lambda: Some(lambda),
            stop: benchmark_stop_settings(),
            ..Default::default()
        };
        let mut cma = Cma::new(&infos, settings).unwrap();
        let mut fit = vec![0.0; lambda];
        c.bench_function(&format!("ask+tell n={n} lambda={lambda}"), |b| {
            b.iter(|| noise_generation(&mut cma, &mut fit).unwrap())
        });
    }
}

criterion_group!(benches, generation);
criterion_main!(benches);
