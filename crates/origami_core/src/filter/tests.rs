//! Tests of the filters: streaming == batch bit for bit, constants pass unchanged, exact means of ramps,
//! no drift over long streams, the median against a sort, spike removal, the one-pole step response, and
//! the errors.

use proptest::prelude::*;

use crate::testing::Rng;

use super::{Filter, FilterError, Median, MovingAverage, OnePole};

/// A filter of each kind, chosen by `kind` (0 moving average, 1 one-pole, 2 median).
fn make(kind: u8, channels: usize, window: usize) -> Box<dyn Filter> {
    match kind % 3 {
        0 => Box::new(MovingAverage::new(channels, window).expect("valid")),
        1 => Box::new(OnePole::new(channels, 1.0 + window as f64, 100.0).expect("valid")),
        _ => Box::new(Median::new(channels, 2 * (window / 2) + 1).expect("valid")),
    }
}

fn run_frames(f: &mut dyn Filter, x: &[f64]) -> Vec<f64> {
    let c = f.channels();
    let mut out = vec![0.0; x.len()];
    for (row, dst) in x.chunks_exact(c).zip(out.chunks_exact_mut(c)) {
        f.process(row, dst).expect("finite");
    }
    out
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// The mean of the last `window` samples of channel `c` up to frame `t` (fewer at the start), summed
/// directly.
fn direct_mean(x: &[f64], channels: usize, window: usize, t: usize, c: usize) -> f64 {
    let first = (t + 1).saturating_sub(window);
    let vals: Vec<f64> = (first..=t).map(|k| x[k * channels + c]).collect();
    vals.iter().sum::<f64>() / vals.len() as f64
}

/// The median of the last `window` samples of channel `c` up to frame `t`, by sorting.
fn sorted_median(x: &[f64], channels: usize, window: usize, t: usize, c: usize) -> f64 {
    let first = (t + 1).saturating_sub(window);
    let mut vals: Vec<f64> = (first..=t).map(|k| x[k * channels + c] + 0.0).collect();
    vals.sort_by(f64::total_cmp);
    let n = vals.len();
    if n % 2 == 1 {
        vals[n / 2]
    } else {
        0.5 * (vals[n / 2 - 1] + vals[n / 2])
    }
}

fn signal(channels: usize, max_frames: usize) -> impl Strategy<Value = Vec<f64>> {
    (1..=max_frames).prop_flat_map(move |t| proptest::collection::vec(-1e3f64..1e3, t * channels))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn streaming_equals_batch_in_any_split(
        kind in 0u8..3,
        channels in 1usize..6,
        window in 1usize..12,
        raw in proptest::collection::vec(-1e3f64..1e3, 0..400),
        cuts in proptest::collection::vec(0usize..80, 0..6),
    ) {
        let t = raw.len() / channels;
        let x = &raw[..t * channels];
        let streamed = run_frames(&mut *make(kind, channels, window), x);
        let mut whole = vec![0.0; x.len()];
        make(kind, channels, window).process_batch(t, x, &mut whole).expect("finite");
        prop_assert_eq!(bits(&streamed), bits(&whole));
        // The same stream cut into batches at arbitrary frames.
        let mut f = make(kind, channels, window);
        let mut pieces = vec![0.0; x.len()];
        let mut start = 0;
        for cut in cuts.iter().chain(std::iter::once(&t)) {
            let end = (start + cut).min(t);
            let (a, b) = (start * channels, end * channels);
            f.process_batch(end - start, &x[a..b], &mut pieces[a..b]).expect("finite");
            start = end;
        }
        let (a, _) = (start * channels, ());
        f.process_batch(t - start, &x[a..], &mut pieces[a..]).expect("finite");
        prop_assert_eq!(bits(&streamed), bits(&pieces));
    }

    #[test]
    fn constant_passes_unchanged(
        kind in 0u8..3,
        window in 1usize..16,
        levels in proptest::collection::vec(-1e6f64..1e6, 1..5),
        frames in 1usize..60,
    ) {
        let c = levels.len();
        let x: Vec<f64> = (0..frames).flat_map(|_| levels.iter().copied()).collect();
        let y = run_frames(&mut *make(kind, c, window), &x);
        prop_assert_eq!(bits(&y), bits(&x));
    }

    #[test]
    fn moving_average_of_an_integer_ramp_is_exact(
        window in 1usize..40,
        start in -1_000_000i64..1_000_000,
        slope in -1000i64..1000,
        frames in 1usize..200,
    ) {
        let x: Vec<f64> = (0..frames as i64).map(|n| (start + slope * n) as f64).collect();
        let y = run_frames(&mut MovingAverage::new(1, window).expect("valid"), &x);
        for (n, (&xn, &yn)) in x.iter().zip(&y).enumerate() {
            // The mean of the last k points of a ramp is its middle: x[n] - slope (k - 1) / 2.
            let k = (n + 1).min(window) as f64;
            prop_assert_eq!(yn, xn - slope as f64 * (k - 1.0) / 2.0, "frame {}", n);
        }
    }

    #[test]
    fn moving_average_matches_the_direct_mean(window in 1usize..20, x in signal(3, 120)) {
        let y = run_frames(&mut MovingAverage::new(3, window).expect("valid"), &x);
        for t in 0..x.len() / 3 {
            for c in 0..3 {
                let want = direct_mean(&x, 3, window, t, c);
                prop_assert!((y[t * 3 + c] - want).abs() <= 1e-12 * 1e3, "frame {} channel {}", t, c);
            }
        }
    }

    #[test]
    fn median_matches_a_sort(half in 0usize..8, x in signal(2, 150), ties in any::<bool>()) {
        let window = 2 * half + 1;
        // Rounded values give many ties, which exercise the search for the leaving sample.
        let x: Vec<f64> = if ties { x.iter().map(|v| (v / 300.0).round()).collect() } else { x };
        let y = run_frames(&mut Median::new(2, window).expect("valid"), &x);
        for t in 0..x.len() / 2 {
            for c in 0..2 {
                prop_assert_eq!(y[t * 2 + c], sorted_median(&x, 2, window, t, c), "frame {} channel {}", t, c);
            }
        }
    }

    #[test]
    fn median_removes_single_spikes(
        half in 1usize..8,
        level in -10.0f64..10.0,
        spikes in proptest::collection::vec((0usize..40, -1e6f64..1e6), 1..8),
    ) {
        let window = 2 * half + 1;
        // Spikes at least a window apart, after the first window.
        let mut x = Vec::new();
        for &(gap, spike) in &spikes {
            x.extend(std::iter::repeat_n(level, window + gap));
            x.push(spike);
        }
        x.extend(std::iter::repeat_n(level, window));
        let y = run_frames(&mut Median::new(1, window).expect("valid"), &x);
        prop_assert!(y.iter().all(|&v| v == level), "{:?}", y);
    }

    #[test]
    fn reset_starts_afresh(kind in 0u8..3, window in 1usize..10, before in signal(2, 50), after in signal(2, 50)) {
        let mut f = make(kind, 2, window);
        run_frames(&mut *f, &before);
        f.reset();
        prop_assert_eq!(bits(&run_frames(&mut *f, &after)), bits(&run_frames(&mut *make(kind, 2, window), &after)));
    }
}

#[test]
fn one_pole_step_response() {
    let f = OnePole::new(1, 2.0, 100.0).expect("valid");
    let alpha = f.alpha();
    assert!((alpha - (1.0 - (-2.0 * std::f64::consts::PI * 2.0 / 100.0).exp())).abs() < 1e-16);
    let mut x = vec![0.0];
    x.extend(std::iter::repeat_n(1.0, 500));
    let y = run_frames(&mut f.clone(), &x);
    assert_eq!(y[0], 0.0);
    for (n, &yn) in y.iter().enumerate() {
        let want = 1.0 - (1.0 - alpha).powi(n as i32);
        assert!((yn - want).abs() < 1e-14, "sample {n}: {yn} vs {want}");
    }
    assert!((f.delay_samples() - (1.0 - alpha) / alpha).abs() < 1e-12);
}

#[test]
fn one_pole_first_sample_initialises_the_state() {
    let mut f = OnePole::new(2, 5.0, 100.0).expect("valid");
    let mut out = [0.0; 2];
    f.process(&[3.0, -7.5], &mut out).expect("finite");
    assert_eq!(out, [3.0, -7.5]);
    f.process(&[3.0, -7.5], &mut out).expect("finite");
    assert_eq!(out, [3.0, -7.5]);
}

#[test]
fn moving_average_does_not_drift_over_hours() {
    // Three hours at 100 Hz of a noisy reading on a large offset, on two windows.
    for window in [20, 7] {
        let channels = 2;
        let frames = 3 * 3600 * 100;
        let mut rng = Rng(7);
        let x: Vec<f64> = (0..frames * channels)
            .map(|i| 350.0 * (1 + i % channels) as f64 + 0.05 * rng.next() + 1e-3 * (i / 997) as f64)
            .collect();
        let mut y = vec![0.0; x.len()];
        MovingAverage::new(channels, window)
            .expect("valid")
            .process_batch(frames, &x, &mut y)
            .expect("finite");
        // A plain running sum is off by ~3e-11 after a million frames of this, and the error grows.
        for t in (0..frames).step_by(frames / 50).chain([frames - 1]) {
            for c in 0..channels {
                let want = direct_mean(&x, channels, window, t, c);
                let err = (y[t * channels + c] - want).abs();
                assert!(
                    err < 1e-12,
                    "window {window} frame {t} channel {c}: error {err:e}"
                );
            }
        }
    }
}

#[test]
fn median_window_one_passes_through() {
    let x = [1.0, -2.0, 3.5, 0.25];
    assert_eq!(run_frames(&mut Median::new(1, 1).expect("valid"), &x), x);
}

#[test]
fn delays() {
    assert_eq!(MovingAverage::new(1, 20).expect("valid").delay_samples(), 9.5);
    assert_eq!(Median::new(1, 21).expect("valid").delay_samples(), 10.0);
    // alpha = 2 / (W + 1) has the moving average's delay: (1 - alpha) / alpha = (W - 1) / 2.
    let fc = -(1.0 - 2.0 / 21.0f64).ln() * 100.0 / (2.0 * std::f64::consts::PI);
    let f = OnePole::new(1, fc, 100.0).expect("valid");
    assert!((f.delay_samples() - 9.5).abs() < 1e-12);
}

fn parameter_of(e: FilterError) -> &'static str {
    match e {
        FilterError::InvalidParameter { parameter, .. } => parameter,
        other => panic!("not a parameter error: {other}"),
    }
}

#[test]
fn bad_construction_names_the_parameter() {
    assert_eq!(
        parameter_of(MovingAverage::new(0, 3).expect_err("must fail")),
        "channels"
    );
    assert_eq!(
        parameter_of(MovingAverage::new(3, 0).expect_err("must fail")),
        "window"
    );
    assert_eq!(parameter_of(Median::new(3, 0).expect_err("must fail")), "window");
    let even = Median::new(3, 4).expect_err("must fail");
    assert!(even.to_string().contains("odd"), "{even}");
    assert_eq!(parameter_of(even), "window");
    assert_eq!(
        parameter_of(Median::new(0, 3).expect_err("must fail")),
        "channels"
    );
    assert_eq!(
        parameter_of(OnePole::new(0, 1.0, 100.0).expect_err("must fail")),
        "channels"
    );
    let nyquist = OnePole::new(1, 50.0, 100.0).expect_err("must fail");
    assert!(nyquist.to_string().contains("Nyquist"), "{nyquist}");
    assert_eq!(parameter_of(nyquist), "cutoff_hz");
    for fc in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert_eq!(
            parameter_of(OnePole::new(1, fc, 100.0).expect_err("must fail")),
            "cutoff_hz"
        );
    }
    for fs in [0.0, -100.0, f64::NAN, f64::INFINITY] {
        assert_eq!(
            parameter_of(OnePole::new(1, 1.0, fs).expect_err("must fail")),
            "rate_hz"
        );
    }
    assert!(OnePole::new(1, 49.999, 100.0).is_ok());
}

#[test]
fn non_finite_input_is_rejected_and_leaves_the_state_unchanged() {
    for kind in 0..3 {
        let mut f = make(kind, 3, 5);
        let mut g = make(kind, 3, 5);
        let good = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let mut out = [0.0; 6];
        f.process_batch(2, &good, &mut out).expect("finite");
        g.process_batch(2, &good, &mut out).expect("finite");

        let mut bad = [7.0, 8.0, 9.0, 1.0, f64::NAN, 2.0];
        let mut untouched = [-1.0; 6];
        let e = f.process_batch(2, &bad, &mut untouched).expect_err("must fail");
        assert!(
            matches!(e, FilterError::NonFinite { channel: 1, frame: Some(1), value } if value.is_nan()),
            "{e:?}"
        );
        assert_eq!(
            e.to_string(),
            "sample of channel 1 in frame 1 is not finite (NaN)"
        );
        assert_eq!(untouched, [-1.0; 6]);
        bad[4] = f64::NEG_INFINITY;
        let e = f.process(&bad[3..], &mut untouched[..3]).expect_err("must fail");
        assert_eq!(e.to_string(), "sample of channel 1 is not finite (-inf)");

        let next = [0.5, 0.25, 0.125];
        let (mut a, mut b) = ([0.0; 3], [0.0; 3]);
        f.process(&next, &mut a).expect("finite");
        g.process(&next, &mut b).expect("finite");
        assert_eq!(a, b, "filter {kind}");
    }
}

#[test]
fn wrong_lengths_are_errors() {
    let mut f = MovingAverage::new(3, 2).expect("valid");
    let mut out = [0.0; 3];
    let e = f.process(&[1.0, 2.0], &mut out).expect_err("must fail");
    assert_eq!(
        e.to_string(),
        "input: expected 3 values (1 frame(s) of 3 channels), found 2"
    );
    let e = f.process_batch(2, &[0.0; 6], &mut out).expect_err("must fail");
    assert!(matches!(
        e,
        FilterError::Length {
            what: "output",
            expected: 6,
            found: 3,
            ..
        }
    ));
    // Zero frames is a valid, empty batch.
    f.process_batch(0, &[], &mut []).expect("empty");
}
