//! Criterion benches of forward kinematics: one frame (sheet16, Miura 8x8, Miura of 10,000 tiles) and
//! batch throughput on one thread and on all threads. Run with `cargo bench -p origami_core`.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use origami_core::kinematics::Kinematics;
use origami_core::pattern::{ParseOptions, Pattern};

mod common;
use common::{bundled, miura_fold};

fn patterns() -> Vec<(String, Pattern)> {
    let opts = ParseOptions::default();
    let load = |t: &str| Pattern::from_fold_str(t, &opts).expect("valid pattern");
    vec![
        ("sheet16".into(), load(&bundled("sheet16"))),
        ("miura_8x8".into(), load(&bundled("miura_8x8"))),
        ("miura_100x100".into(), load(&miura_fold(100, 100))),
    ]
}

fn angles(n_hinges: usize, frames: usize) -> Vec<f64> {
    (0..n_hinges * frames)
        .map(|i| ((i * 7919) % 1000) as f64 * 1e-3 - 0.5)
        .collect()
}

fn single_frame(c: &mut Criterion) {
    let mut group = c.benchmark_group("fold_one_frame");
    for (name, pat) in patterns() {
        let kin = Kinematics::new(&pat, 0).expect("flat");
        let a = angles(kin.n_hinges(), 1);
        let mut out = vec![0.0; 3 * kin.n_vertices()];
        let mut scratch = kin.scratch();
        group.throughput(Throughput::Elements(kin.n_tiles() as u64));
        group.bench_function(BenchmarkId::from_parameter(&name), |b| {
            b.iter(|| kin.fold_into(black_box(&a), &mut out, &mut scratch).expect("ok"))
        });
    }
    group.finish();
}

fn batch(c: &mut Criterion) {
    let mut group = c.benchmark_group("fold_batch_miura_100x100");
    group.sample_size(10);
    let pat = Pattern::from_fold_str(&miura_fold(100, 100), &ParseOptions::default()).expect("valid");
    let kin = Kinematics::new(&pat, 0).expect("flat");
    let frames = 64;
    let a = angles(kin.n_hinges(), frames);
    let mut out = vec![0.0; frames * 3 * kin.n_vertices()];
    let all = std::thread::available_parallelism().map_or(1, |n| n.get());
    for threads in [1, all] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        group.throughput(Throughput::Elements(frames as u64));
        group.bench_function(BenchmarkId::new("threads", threads), |b| {
            b.iter(|| pool.install(|| kin.fold_batch(frames, black_box(&a), &mut out).expect("ok")))
        });
    }
    group.finish();
}

criterion_group!(benches, single_frame, batch);
criterion_main!(benches);
