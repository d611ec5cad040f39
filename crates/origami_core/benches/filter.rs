//! Criterion benches of the streaming filters: per-frame throughput for 20 channels (the sensing sheet's
//! hinges) and 1,000 channels, one frame per call and in batches of 1,000 frames. Run with
//! `cargo bench -p origami_core --bench filter`.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use origami_core::filter::{Filter, Median, MovingAverage, OnePole};

const CHANNELS: [usize; 2] = [20, 1000];
const BATCH_FRAMES: usize = 1000;

/// The filters as used on the paper's 100 Hz stream: moving average of 20, the one-pole with the same
/// noise reduction and delay (alpha = 2 / 21), median of 21.
fn filters(channels: usize) -> Vec<(&'static str, Box<dyn Filter>)> {
    let fc_hz = -(1.0 - 2.0 / 21.0f64).ln() * 100.0 / (2.0 * std::f64::consts::PI);
    vec![
        (
            "moving_average_20",
            Box::new(MovingAverage::new(channels, 20).expect("valid")),
        ),
        (
            "one_pole",
            Box::new(OnePole::new(channels, fc_hz, 100.0).expect("valid")),
        ),
        ("median_21", Box::new(Median::new(channels, 21).expect("valid"))),
    ]
}

/// A pseudo-random noisy signal around a sensor's R0, ohm: unpredictable, like sensor noise, so the
/// median's comparisons cost what they cost on real data.
fn signal(channels: usize, frames: usize) -> Vec<f64> {
    let mut state = 0x2545_f491_4f6c_dd1du64;
    (0..channels * frames)
        .map(|_| {
            // xorshift64*, top 53 bits mapped to [-1, 1).
            state ^= state >> 12;
            state ^= state << 25;
            state ^= state >> 27;
            let u = (state.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 52) as f64 - 1.0;
            350.0 + 0.012 * u
        })
        .collect()
}

fn one_frame(c: &mut Criterion) {
    for channels in CHANNELS {
        let mut group = c.benchmark_group(format!("filter_one_frame_{channels}ch"));
        group.throughput(Throughput::Elements(1));
        // Cycle through a long signal so the median sees fresh values, not one frame over and over.
        let frames = 4096;
        let x = signal(channels, frames);
        let mut out = vec![0.0; channels];
        for (name, mut f) in filters(channels) {
            f.process_batch(frames, &x, &mut vec![0.0; x.len()])
                .expect("finite");
            let mut rows = x.chunks_exact(channels).cycle();
            group.bench_function(BenchmarkId::from_parameter(name), |b| {
                b.iter(|| {
                    let row = rows.next().expect("cycle never ends");
                    f.process(black_box(row), &mut out).expect("finite")
                })
            });
        }
        group.finish();
    }
}

fn batch(c: &mut Criterion) {
    for channels in CHANNELS {
        let mut group = c.benchmark_group(format!("filter_batch_{BATCH_FRAMES}_frames_{channels}ch"));
        group.throughput(Throughput::Elements(BATCH_FRAMES as u64));
        if channels > 100 {
            group.sample_size(20);
        }
        let x = signal(channels, BATCH_FRAMES);
        let mut out = vec![0.0; x.len()];
        for (name, mut f) in filters(channels) {
            group.bench_function(BenchmarkId::from_parameter(name), |b| {
                b.iter(|| {
                    f.process_batch(BATCH_FRAMES, black_box(&x), &mut out)
                        .expect("finite")
                })
            });
        }
        group.finish();
    }
}

criterion_group!(benches, one_frame, batch);
criterion_main!(benches);
