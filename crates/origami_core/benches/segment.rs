//! Criterion benches of the segmenter: throughput in samples per second for 20 hinges (the sensing sheet),
//! over a demonstration at 1 kHz with a step every few seconds, in one batch and one sample per call. Run
//! with `cargo bench -p origami_core --bench segment`.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use origami_core::segment::{SegmentSettings, Segmenter};

const HINGES: usize = 20;
const RATE_HZ: f64 = 1000.0;
const SECONDS: f64 = 60.0;

/// A minute of demonstration: every 3 s one or two hinges fold by 20-60 deg over 0.6 s (a smooth cosine
/// ease), on top of 0.2 deg of uniform noise. Deterministic (xorshift64*).
fn demonstration() -> (Vec<f64>, Vec<f64>) {
    let n = (SECONDS * RATE_HZ) as usize;
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut uniform = move || {
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        (state.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    };
    let deg = std::f64::consts::PI / 180.0;
    let mut from = [0.0; HINGES];
    let mut to = [0.0; HINGES];
    let mut times = Vec::with_capacity(n);
    let mut angles = Vec::with_capacity(n * HINGES);
    let period = (3.0 * RATE_HZ) as usize;
    let ramp = 0.6 * RATE_HZ;
    for i in 0..n {
        if i % period == period / 2 {
            from.copy_from_slice(&to);
            for _ in 0..1 + (uniform() < 0.3) as usize {
                let j = (uniform() * HINGES as f64) as usize % HINGES;
                let sign = if to[j] > 90.0 * deg { -1.0 } else { 1.0 };
                to[j] += sign * (20.0 + 40.0 * uniform()) * deg;
            }
        }
        let s = ((i % period) as f64 - (period / 2) as f64) / ramp;
        let ease = if s <= 0.0 {
            0.0
        } else if s >= 1.0 {
            1.0
        } else {
            0.5 - 0.5 * (std::f64::consts::PI * s).cos()
        };
        times.push(i as f64 / RATE_HZ);
        for j in 0..HINGES {
            let x = if i % period >= period / 2 {
                from[j] + ease * (to[j] - from[j])
            } else {
                to[j]
            };
            angles.push(x + 0.2 * deg * (2.0 * uniform() - 1.0));
        }
    }
    (times, angles)
}

fn segment(c: &mut Criterion) {
    let (times, angles) = demonstration();
    let n = times.len();
    let settings = SegmentSettings::preset("expert").expect("shipped");
    let steps = Segmenter::new(HINGES, settings)
        .expect("valid")
        .push_batch(&times, &angles)
        .expect("valid");
    assert!(
        steps.len() >= 15,
        "the demonstration should have ~20 steps, found {}",
        steps.len()
    );

    let mut group = c.benchmark_group(format!("segment_{HINGES}_hinges_1khz"));
    group.throughput(Throughput::Elements(n as u64));
    group.sample_size(20);
    group.bench_function(BenchmarkId::from_parameter("batch_60s"), |b| {
        b.iter(|| {
            let mut seg = Segmenter::new(HINGES, settings).expect("valid");
            black_box(
                seg.push_batch(black_box(&times), black_box(&angles))
                    .expect("valid"),
            )
        })
    });
    group.bench_function(BenchmarkId::from_parameter("push_60s"), |b| {
        b.iter(|| {
            let mut seg = Segmenter::new(HINGES, settings).expect("valid");
            let mut found = 0;
            for (k, &t) in times.iter().enumerate() {
                if seg
                    .push(t, black_box(&angles[k * HINGES..(k + 1) * HINGES]))
                    .expect("valid")
                    .is_some()
                {
                    found += 1;
                }
            }
            black_box(found)
        })
    });
    group.finish();
}

criterion_group!(benches, segment);
criterion_main!(benches);
