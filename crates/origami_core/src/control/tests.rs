use proptest::prelude::*;

use super::*;

fn bank(kp: f64, ki: f64, kd: f64) -> PidBank {
    PidBank::new(vec![PidGains::new(kp, ki, kd, 0.02, 0.5).expect("valid")]).expect("valid")
}

#[test]
fn output_is_one_way_and_limited() {
    let mut pid = bank(2.0, 1.0, 0.0);
    let mut u = [0.0];
    pid.step(&[2.0], &[0.0], 0.01, &mut u).expect("valid");
    assert_eq!(u[0], 0.5);
    assert_eq!(pid.saturation()[0], Saturation::High);
    pid.step(&[0.0], &[2.0], 0.01, &mut u).expect("valid");
    assert_eq!(u[0], 0.0);
    assert_eq!(pid.saturation()[0], Saturation::SpringReturn);
}

#[test]
fn anti_windup_keeps_the_integral_within_the_output_range() {
    let mut pid = bank(0.1, 5.0, 0.0);
    let mut u = [0.0];
    for _ in 0..10_000 {
        pid.step(&[3.0], &[0.0], 0.01, &mut u).expect("valid");
    }
    assert!(pid.integral()[0] <= 0.5);
    // Reaching the target, the output comes off the limit at once rather than after unwinding.
    pid.step(&[3.0], &[3.1], 0.01, &mut u).expect("valid");
    assert!(u[0] < 0.5);
}

#[test]
fn idle_hinges_are_off_and_start_bumplessly() {
    let mut pid = bank(0.5, 1.0, 0.1);
    let mut u = [1.0];
    pid.step(&[f64::NAN], &[f64::NAN], 0.01, &mut u).expect("valid");
    assert_eq!(u[0], 0.0);
    assert_eq!(pid.saturation()[0], Saturation::Idle);
    pid.start_from(0, 0.3).expect("valid");
    pid.step(&[1.0], &[0.8], 0.01, &mut u).expect("valid");
    // The first output is the one already applied plus this step's integral, with no derivative kick.
    assert!((u[0] - (0.3 + 1.0 * 0.2 * 0.01)).abs() < 1e-12, "{}", u[0]);
}

#[test]
fn derivative_acts_on_the_measurement_not_the_set_point() {
    let mut pid = bank(0.0, 0.0, 1.0);
    let mut u = [0.0];
    pid.step(&[0.5], &[0.0], 0.01, &mut u).expect("valid");
    pid.step(&[1.5], &[0.0], 0.01, &mut u).expect("valid");
    assert_eq!(u[0], 0.0); // a set-point jump gives no kick
    pid.step(&[1.5], &[-0.01], 0.01, &mut u).expect("valid");
    assert!(u[0] > 0.0); // a falling measurement does
}

#[test]
fn bad_input_is_rejected_and_changes_nothing() {
    assert!(matches!(
        PidGains::new(-1.0, 0.0, 0.0, 0.0, 0.5),
        Err(ControlError::InvalidSetting { setting: "kp", .. })
    ));
    assert!(PidGains::new(1.0, 0.0, 0.0, 0.0, 1.5).is_err());
    let mut pid = bank(1.0, 1.0, 0.0);
    let mut u = [0.0];
    let err = pid.step(&[1.0], &[f64::NAN], 0.01, &mut u).expect_err("rejected");
    assert_eq!(err.to_string(), "measured[0] is NaN: a finite number is needed");
    assert!(matches!(
        pid.step(&[1.0, 2.0], &[0.0], 0.01, &mut u),
        Err(ControlError::Length { .. })
    ));
    assert!(pid.step(&[1.0], &[0.0], 0.0, &mut u).is_err());
    assert_eq!(pid.saturation()[0], Saturation::Idle);
}

fn sma(supply: Supply, n: usize) -> SmaBank {
    SmaBank::new(vec![SmaParams::default(); n], supply).expect("valid")
}

#[test]
fn heater_settles_at_the_thermal_steady_state() {
    let mut s = sma(Supply::unlimited(), 1);
    let mut t = [0.0];
    for _ in 0..4000 {
        s.step(&[0.6], &[0.0], 0.005, &mut t).expect("valid");
    }
    assert!((s.temperature_c()[0] - 85.0).abs() < 1e-6);
    assert!((s.austenite()[0] - 1.0).abs() < 1e-12);
    assert!((t[0] - 2.5e-3 * std::f64::consts::PI).abs() < 1e-9);
}

#[test]
fn transformation_has_hysteresis() {
    let p = SmaParams::default();
    let mut s = sma(Supply::unlimited(), 1);
    let mut t = [0.0];
    // Heat to 60 C and hold: on the heating branch.
    let duty = (60.0 - p.ambient_c) / (p.heater_power_w * p.thermal_resistance_k_per_w);
    for _ in 0..4000 {
        s.step(&[duty], &[0.0], 0.005, &mut t).expect("valid");
    }
    let heating = s.austenite()[0];
    // Heat fully, then come back to 60 C: the cooling branch keeps more austenite.
    for _ in 0..4000 {
        s.step(&[1.0], &[0.0], 0.005, &mut t).expect("valid");
    }
    for _ in 0..4000 {
        s.step(&[duty], &[0.0], 0.005, &mut t).expect("valid");
    }
    assert!((s.temperature_c()[0] - 60.0).abs() < 1e-6);
    assert!(
        s.austenite()[0] > heating + 0.3,
        "{} vs {heating}",
        s.austenite()[0]
    );
}

#[test]
fn current_limited_supply_sags_and_never_trips() {
    let supply = Supply {
        limit_w: 1.0,
        ..Supply::unlimited()
    };
    let mut s = sma(supply, 3);
    let mut t = [0.0; 3];
    for _ in 0..1000 {
        s.step(&[0.6; 3], &[0.0; 3], 0.01, &mut t).expect("valid");
    }
    assert_eq!(s.supply_trips(), 0);
    assert!(s.supply_on());
    for d in s.delivered() {
        assert!((d - 1.0 / 3.0).abs() < 1e-12, "{d}");
    }
    // Demand within the limit is delivered in full.
    s.step(&[0.3, 0.2, 0.1], &[0.0; 3], 0.01, &mut t).expect("valid");
    assert_eq!(s.delivered(), &[0.3, 0.2, 0.1]);
}

#[test]
fn shared_supply_sags_then_trips_and_retries() {
    let supply = Supply {
        limit_w: 1.0,
        trip_s: 0.05,
        retry_s: 0.2,
    };
    let mut s = sma(supply, 3);
    let mut t = [0.0; 3];
    s.step(&[0.6; 3], &[0.0; 3], 0.01, &mut t).expect("valid");
    assert!((s.delivered()[0] - 0.6 / 1.8).abs() < 1e-12);
    for _ in 0..5 {
        s.step(&[0.6; 3], &[0.0; 3], 0.01, &mut t).expect("valid");
    }
    assert_eq!(s.supply_trips(), 1);
    assert!(!s.supply_on());
    assert_eq!(s.delivered(), &[0.0; 3]);
    for _ in 0..20 {
        s.step(&[0.3; 3], &[0.0; 3], 0.01, &mut t).expect("valid");
    }
    assert!(s.supply_on());
    assert_eq!(s.delivered(), &[0.3; 3]);
}

#[test]
fn sma_rejects_bad_settings() {
    let p = SmaParams {
        martensite_finish_c: 50.0,
        ..SmaParams::default()
    };
    assert!(matches!(
        SmaBank::new(vec![p], Supply::unlimited()),
        Err(ControlError::InvalidSetting {
            setting: "martensite_finish_c",
            ..
        })
    ));
    let mut s = sma(Supply::unlimited(), 1);
    let mut t = [0.0];
    assert!(s.step(&[1.5], &[0.0], 0.01, &mut t).is_err());
}

proptest! {
    #[test]
    fn pid_output_stays_in_range(
        samples in prop::collection::vec((-3.0f64..3.0, -3.0f64..3.0, 1e-4f64..0.1), 1..200),
        kp in 0.0f64..10.0, ki in 0.0f64..10.0, kd in 0.0f64..1.0,
    ) {
        let mut pid = PidBank::new(vec![PidGains::new(kp, ki, kd, 0.01, 0.7).expect("valid")]).expect("valid");
        let mut u = [0.0];
        for (sp, y, dt) in samples {
            pid.step(&[sp], &[y], dt, &mut u).expect("valid");
            prop_assert!((0.0..=0.7).contains(&u[0]));
            prop_assert!((0.0..=0.7).contains(&pid.integral()[0]));
        }
    }

    #[test]
    fn austenite_stays_between_the_branches(duties in prop::collection::vec(0.0f64..1.0, 1..300)) {
        let p = SmaParams::default();
        let mut s = SmaBank::new(vec![p], Supply::unlimited()).expect("valid");
        let mut t = [0.0];
        for d in duties {
            s.step(&[d], &[0.5], 0.02, &mut t).expect("valid");
            let temp = s.temperature_c()[0];
            let xi = s.austenite()[0];
            prop_assert!(xi >= p.heating_branch(temp) - 1e-12 && xi <= p.cooling_branch(temp) + 1e-12);
            prop_assert!(t[0] >= 0.0);
        }
    }
}
