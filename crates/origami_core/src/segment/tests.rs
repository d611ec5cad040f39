//! Tests of the segmenter: clean steps, hinges moving together, what must not be a step (spikes, tremor,
//! drift, a move that comes back), dropped readings and time gaps, errors that leave the state alone, and
//! streaming == batch in any split.

use proptest::prelude::*;

use crate::testing::Rng;

use super::{segment, Phase, SegmentError, SegmentSettings, Segmenter, Step, DEG, PRESETS};

/// trigger 5 deg, band 1 deg, settle 0.5 s.
fn settings() -> SegmentSettings {
    SegmentSettings::new(5.0 * DEG, 1.0 * DEG, 0.5).expect("valid")
}

/// A demonstration at `rate_hz`: `levels[k]` (H angles, deg) is held from `k * hold_s` on, with a linear
/// move of `move_s` into it, and uniform noise of `noise_deg` amplitude.
fn staircase(
    levels: &[Vec<f64>],
    hold_s: f64,
    move_s: f64,
    rate_hz: f64,
    noise_deg: f64,
) -> (Vec<f64>, Vec<f64>) {
    let n = (levels.len() as f64 * hold_s * rate_hz) as usize;
    let mut rng = Rng(7);
    let mut times = Vec::with_capacity(n);
    let mut angles = Vec::with_capacity(n * levels[0].len());
    for i in 0..n {
        let t = i as f64 / rate_hz;
        let k = ((t / hold_s) as usize).min(levels.len() - 1);
        let into = t - k as f64 * hold_s;
        let frac = if k == 0 { 1.0 } else { (into / move_s).min(1.0) };
        times.push(t);
        let from = if k == 0 { &levels[0] } else { &levels[k - 1] };
        for (&a, &b) in from.iter().zip(&levels[k]) {
            let x = a + frac * (b - a) + noise_deg * rng.next();
            angles.push(x * DEG);
        }
    }
    (times, angles)
}

fn moved(step: &Step) -> Vec<usize> {
    (0..step.moved.len()).filter(|&j| step.moved[j]).collect()
}

#[test]
fn clean_steps_one_and_two_hinges() {
    let levels = vec![
        vec![0.0, 0.0, 0.0],
        vec![0.0, 0.0, 60.0],
        vec![40.0, 40.0, 60.0],
        vec![109.0, 40.0, 60.0],
    ];
    let (times, angles) = staircase(&levels, 2.0, 0.4, 100.0, 0.3);
    let steps = segment(&times, &angles, 3, settings()).expect("valid");
    assert_eq!(steps.len(), 3, "{steps:#?}");
    assert_eq!(moved(&steps[0]), vec![2]);
    assert_eq!(moved(&steps[1]), vec![0, 1]);
    assert_eq!(moved(&steps[2]), vec![0]);
    for (step, level) in steps.iter().zip(&levels[1..]) {
        for (x, want) in step.targets.iter().zip(level) {
            assert!((x / DEG - want).abs() < 0.2, "{x} vs {want}");
        }
        assert!(step.i_start <= step.i_stable && step.i_stable <= step.i_end);
        assert!(step.t_end - step.t_stable >= 0.5);
        assert!(step.spread.iter().all(|&s| s <= 2.0 * DEG + 1e-12));
    }
}

#[test]
fn first_stable_state_is_the_start_not_a_step() {
    let (times, angles) = staircase(&[vec![30.0, -20.0]], 3.0, 0.5, 50.0, 0.2);
    let mut seg = Segmenter::new(2, settings()).expect("valid");
    assert_eq!(seg.phase(), Phase::Start);
    assert!(seg.push_batch(&times, &angles).expect("valid").is_empty());
    assert_eq!(seg.phase(), Phase::Stable);
    let start = seg.initial().expect("known");
    assert!((start[0] / DEG - 30.0).abs() < 0.1 && (start[1] / DEG + 20.0).abs() < 0.1);
    assert_eq!(seg.set_point(), start);
}

#[test]
fn spikes_tremor_drift_and_come_back_are_no_steps() {
    let rate = 200.0;
    let n = 4000;
    let mut rng = Rng(3);
    let times: Vec<f64> = (0..n).map(|i| i as f64 / rate).collect();
    let mut angles = Vec::new();
    for (i, &t) in times.iter().enumerate() {
        // Tremor of 0.5 deg at 9 Hz, noise, a drift of 4 deg over the run (below the 5 deg trigger).
        let tremor = 0.5 * (2.0 * std::f64::consts::PI * 9.0 * t).sin();
        let mut a = tremor + 0.2 * rng.next() + 4.0 * t / 20.0;
        if i % 700 == 350 {
            a += 30.0; // a one-sample noise spike
        }
        // Hinge 1 folds by 40 deg and comes back within one transient.
        let b = if (8.0..8.6).contains(&t) {
            40.0 * ((t - 8.0) / 0.6 * std::f64::consts::PI).sin()
        } else {
            0.0
        };
        angles.push(a * DEG);
        angles.push((b + 0.2 * rng.next()) * DEG);
    }
    let steps = segment(&times, &angles, 2, settings()).expect("valid");
    assert!(steps.is_empty(), "{steps:#?}");
}

#[test]
fn drift_past_trigger_is_a_step() {
    let times: Vec<f64> = (0..3000).map(|i| i as f64 / 100.0).collect();
    // 12 deg over 30 s: 0.4 deg/s, far slower than 2 band / settle, so it is one drift, found once past 5 deg.
    let angles: Vec<f64> = times.iter().map(|t| 12.0 * t / 30.0 * DEG).collect();
    let steps = segment(&times, &angles, 1, settings()).expect("valid");
    assert!(!steps.is_empty());
    assert!(steps.iter().all(|s| s.moved == vec![true]));
}

#[test]
fn dropped_readings_are_ignored_and_gaps_do_not_count_as_still() {
    let levels = vec![vec![0.0, 0.0], vec![50.0, 0.0]];
    let (times, mut angles) = staircase(&levels, 2.0, 0.3, 100.0, 0.2);
    let clean = segment(&times, &angles, 2, settings()).expect("valid");
    // Every third reading of hinge 1 and a few of hinge 0 dropped: the same step, about the same targets.
    for (k, v) in angles.iter_mut().enumerate() {
        if (k % 2 == 1 && k % 3 == 0) || k % 37 == 0 {
            *v = f64::NAN;
        }
    }
    let dropped = segment(&times, &angles, 2, settings()).expect("valid");
    assert_eq!(dropped.len(), 1);
    assert_eq!(dropped[0].moved, clean[0].moved);
    assert!((dropped[0].targets[0] - clean[0].targets[0]).abs() < 0.1 * DEG);

    // A hinge never read keeps a NaN set point and never moves.
    let nan_hinge: Vec<f64> = angles
        .iter()
        .enumerate()
        .map(|(k, &v)| if k % 2 == 1 { f64::NAN } else { v })
        .collect();
    let steps = segment(&times, &nan_hinge, 2, settings()).expect("valid");
    assert_eq!(steps.len(), 1);
    assert_eq!(steps[0].moved, vec![true, false]);
    assert!(steps[0].targets[1].is_nan() && steps[0].spread[1].is_nan());

    // Two samples 1 s apart (settle 0.5 s) are not a stable window by themselves.
    let mut seg = Segmenter::new(1, settings()).expect("valid");
    seg.push(0.0, &[0.0]).expect("valid");
    seg.push(1.0, &[0.0]).expect("valid");
    assert_eq!(seg.phase(), Phase::Start);
    seg.push(1.3, &[0.0]).expect("valid");
    assert_eq!(seg.phase(), Phase::Start);
    seg.push(1.5, &[0.0]).expect("valid");
    assert_eq!(seg.phase(), Phase::Stable);
}

#[test]
fn settle_is_time_not_samples() {
    let settings = settings();
    // Irregular times: 1 ms steps, then 100 ms steps. Stable exactly once 0.5 s have passed.
    let mut seg = Segmenter::new(1, settings).expect("valid");
    let mut t = 0.0;
    for _ in 0..100 {
        seg.push(t, &[0.0]).expect("valid");
        t += 0.001;
    }
    while t < 0.45 {
        seg.push(t, &[0.0]).expect("valid");
        t += 0.1;
    }
    assert_eq!(seg.phase(), Phase::Start);
    seg.push(0.5, &[0.0]).expect("valid");
    assert_eq!(seg.phase(), Phase::Stable);
}

#[test]
fn errors_name_the_sample_and_leave_the_state_alone() {
    assert!(matches!(
        SegmentSettings::new(-1.0, 0.1, 0.5),
        Err(SegmentError::InvalidSetting {
            setting: "trigger",
            ..
        })
    ));
    assert!(matches!(
        SegmentSettings::new(0.1, 0.1, f64::NAN),
        Err(SegmentError::InvalidSetting {
            setting: "settle_s",
            ..
        })
    ));
    assert!(matches!(
        Segmenter::new(0, settings()),
        Err(SegmentError::InvalidSetting {
            setting: "n_hinges",
            ..
        })
    ));
    let err = SegmentSettings::preset("master").expect_err("unknown");
    assert_eq!(
        err.to_string(),
        "no segmenter preset \"master\": the presets are novice, expert"
    );
    for p in PRESETS {
        assert_eq!(SegmentSettings::preset(p.name).expect("known"), p.settings);
    }

    let mut seg = Segmenter::new(2, settings()).expect("valid");
    seg.push_batch(&[0.0, 0.1], &[0.0; 4]).expect("valid");
    let before = format!("{seg:?}");
    let e = seg
        .push_batch(&[0.2, 0.3, 0.25], &[0.0; 6])
        .expect_err("backwards");
    assert_eq!(
        e,
        SegmentError::TimeBackwards {
            sample: 2,
            t: 0.25,
            previous: 0.3
        }
    );
    assert_eq!(
        e.to_string(),
        "sample 2: time 0.25 s is earlier than the previous sample's 0.3 s; times must not decrease"
    );
    let e = seg
        .push_batch(&[0.05], &[0.0; 2])
        .expect_err("before the last sample");
    assert!(matches!(e, SegmentError::TimeBackwards { sample: 0, .. }));
    let e = seg.push_batch(&[0.2, f64::NAN], &[0.0; 4]).expect_err("NaN time");
    assert!(matches!(e, SegmentError::TimeNotFinite { sample: 1, .. }));
    let e = seg
        .push_batch(&[0.2, 0.3], &[0.0, 0.0, 0.0, f64::INFINITY])
        .expect_err("inf");
    assert_eq!(
        e,
        SegmentError::AngleInfinite {
            sample: 1,
            hinge: 1,
            value: f64::INFINITY
        }
    );
    let e = seg.push(0.2, &[0.0]).expect_err("length");
    assert!(matches!(
        e,
        SegmentError::Length {
            expected: 2,
            found: 1,
            ..
        }
    ));
    let e = seg.push(f64::INFINITY, &[0.0, 0.0]).expect_err("inf time");
    assert_eq!(
        e,
        SegmentError::TimeNotFinite {
            sample: 2,
            value: f64::INFINITY
        }
    );
    assert_eq!(format!("{seg:?}"), before);
    // Equal times are allowed.
    seg.push(0.1, &[0.0, f64::NAN]).expect("equal time");
}

#[test]
fn reset_starts_a_new_demonstration() {
    let levels = vec![vec![0.0], vec![40.0]];
    let (times, angles) = staircase(&levels, 2.0, 0.3, 100.0, 0.2);
    let mut seg = Segmenter::new(1, settings()).expect("valid");
    let first = seg.push_batch(&times, &angles).expect("valid");
    seg.reset();
    assert_eq!(
        (seg.samples(), seg.phase(), seg.initial()),
        (0, Phase::Start, None)
    );
    assert_eq!(seg.push_batch(&times, &angles).expect("valid"), first);
}

/// A random walk of steps, holds and noise: anything may happen, which is the point.
fn signal() -> impl Strategy<Value = (usize, Vec<f64>, Vec<f64>)> {
    (1usize..5, 1usize..600, any::<u64>()).prop_map(|(h, n, seed)| {
        let mut rng = Rng(seed);
        let mut t = 0.0;
        let mut level = vec![0.0; h];
        let mut times = Vec::with_capacity(n);
        let mut angles = Vec::with_capacity(n * h);
        for _ in 0..n {
            t += 0.02 * (1.0 + rng.next()); // irregular, sometimes repeated (0 step)
            times.push(t);
            for l in &mut level {
                if rng.next() > 0.97 {
                    *l += 0.5 * rng.next();
                }
                let x = *l + 0.01 * rng.next();
                angles.push(if rng.next() > 0.95 { f64::NAN } else { x });
            }
        }
        (h, times, angles)
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn streaming_equals_batch_in_any_split(
        (h, times, angles) in signal(),
        cuts in proptest::collection::vec(0usize..600, 0..5),
    ) {
        let s = SegmentSettings::new(0.1, 0.02, 0.3).expect("valid");
        let batch = segment(&times, &angles, h, s).expect("valid");

        let mut one = Segmenter::new(h, s).expect("valid");
        let mut streamed = Vec::new();
        for (k, &t) in times.iter().enumerate() {
            if let Some(step) = one.push(t, &angles[k * h..(k + 1) * h]).expect("valid") {
                prop_assert_eq!(step.i_end, k);
                streamed.push(step);
            }
        }
        prop_assert_eq!(&streamed, &batch);

        let mut cuts: Vec<usize> = cuts.into_iter().map(|c| c.min(times.len())).collect();
        cuts.sort_unstable();
        let mut split = Segmenter::new(h, s).expect("valid");
        let mut pieces = Vec::new();
        let mut from = 0;
        for c in cuts.into_iter().chain([times.len()]) {
            pieces.extend(split.push_batch(&times[from..c], &angles[from * h..c * h]).expect("valid"));
            from = c;
        }
        prop_assert_eq!(&pieces, &batch);
    }

    #[test]
    fn steps_satisfy_the_definition((h, times, angles) in signal()) {
        let s = SegmentSettings::new(0.1, 0.02, 0.3).expect("valid");
        let steps = segment(&times, &angles, h, s).expect("valid");
        let mut last_end = None;
        for step in &steps {
            prop_assert!(step.moved.contains(&true));
            prop_assert!(step.i_start <= step.i_stable && step.i_stable <= step.i_end);
            prop_assert!(last_end.is_none_or(|e| e < step.i_start));
            prop_assert_eq!(step.t_start, times[step.i_start]);
            prop_assert_eq!(step.t_end, times[step.i_end]);
            prop_assert!(step.t_end - step.t_stable >= s.settle_s);
            for j in 0..h {
                let window: Vec<f64> = (step.i_stable..=step.i_end)
                    .map(|k| angles[k * h + j])
                    .filter(|x| !x.is_nan())
                    .collect();
                if window.is_empty() {
                    prop_assert!(step.spread[j].is_nan());
                    continue;
                }
                let lo = window.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = window.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                prop_assert!(hi - lo <= 2.0 * s.band);
                prop_assert_eq!(step.spread[j], hi - lo);
                let mean = window.iter().sum::<f64>() / window.len() as f64;
                prop_assert!((step.targets[j] - mean).abs() <= 1e-12);
            }
            last_end = Some(step.i_end);
        }
    }
}
