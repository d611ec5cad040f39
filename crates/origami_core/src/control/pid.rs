//! The PID bank: one one-way PID per hinge, output a heater duty.

use super::{check_setting, check_step, ControlError};

/// Gains and limits of one hinge's PID. The error is in radians and the output a duty fraction, so `kp` is
/// duty per rad, `ki` duty per rad s and `kd` duty s per rad.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PidGains {
    /// Proportional gain, 1/rad.
    pub kp: f64,
    /// Integral gain, 1/(rad s).
    pub ki: f64,
    /// Derivative gain (on the measurement), s/rad.
    pub kd: f64,
    /// Time constant of the derivative's first-order filter, s (0: unfiltered).
    pub derivative_tau_s: f64,
    /// Largest duty the PID asks for, in (0, 1].
    pub max_duty: f64,
}

impl PidGains {
    /// Checked gains: every gain finite and >= 0, `derivative_tau_s` >= 0 and `max_duty` in (0, 1].
    pub fn new(
        kp: f64,
        ki: f64,
        kd: f64,
        derivative_tau_s: f64,
        max_duty: f64,
    ) -> Result<Self, ControlError> {
        for (name, v) in [
            ("kp", kp),
            ("ki", ki),
            ("kd", kd),
            ("derivative_tau_s", derivative_tau_s),
        ] {
            check_setting(name, v, v.is_finite() && v >= 0.0, "must be finite and >= 0")?;
        }
        check_setting(
            "max_duty",
            max_duty,
            max_duty > 0.0 && max_duty <= 1.0,
            "must be in (0, 1]",
        )?;
        Ok(Self {
            kp,
            ki,
            kd,
            derivative_tau_s,
            max_duty,
        })
    }
}

/// Where a hinge's output is after a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Saturation {
    /// Between the limits.
    Linear,
    /// At `max_duty` and still below target: heating as hard as allowed.
    High,
    /// At 0 and above target: the heater is off and only the spring can bring the hinge back.
    SpringReturn,
    /// No set point: the hinge is not controlled and its heater is off.
    Idle,
}

impl Saturation {
    /// The code Python sees: 0 linear, 1 high, -1 spring return, 2 idle.
    pub fn code(self) -> i64 {
        match self {
            Saturation::Linear => 0,
            Saturation::High => 1,
            Saturation::SpringReturn => -1,
            Saturation::Idle => 2,
        }
    }
}

/// One PID per hinge. A NaN set point leaves a hinge idle (duty 0); the first step with a set point after
/// idling is a bumpless start from the output given to [`PidBank::start_from`] (default 0).
#[derive(Debug, Clone)]
pub struct PidBank {
    gains: Vec<PidGains>,
    integral: Vec<f64>,
    derivative: Vec<f64>,
    previous: Vec<f64>,
    running: Vec<bool>,
    start_output: Vec<f64>,
    saturation: Vec<Saturation>,
}

impl PidBank {
    /// A bank of `gains.len()` idle PIDs.
    pub fn new(gains: Vec<PidGains>) -> Result<Self, ControlError> {
        for g in &gains {
            PidGains::new(g.kp, g.ki, g.kd, g.derivative_tau_s, g.max_duty)?;
        }
        let n = gains.len();
        Ok(Self {
            gains,
            integral: vec![0.0; n],
            derivative: vec![0.0; n],
            previous: vec![0.0; n],
            running: vec![false; n],
            start_output: vec![0.0; n],
            saturation: vec![Saturation::Idle; n],
        })
    }

    /// Number of hinges.
    pub fn len(&self) -> usize {
        self.gains.len()
    }

    /// True for a bank of no hinges.
    pub fn is_empty(&self) -> bool {
        self.gains.is_empty()
    }

    /// The gains of each hinge.
    pub fn gains(&self) -> &[PidGains] {
        &self.gains
    }

    /// Replaces hinge `hinge`'s gains, keeping its state (its integral is clipped to the new `max_duty`).
    pub fn set_gains(&mut self, hinge: usize, gains: PidGains) -> Result<(), ControlError> {
        let g = PidGains::new(
            gains.kp,
            gains.ki,
            gains.kd,
            gains.derivative_tau_s,
            gains.max_duty,
        )?;
        check_setting("hinge", hinge as f64, hinge < self.len(), "no such hinge")?;
        self.gains[hinge] = g;
        self.integral[hinge] = self.integral[hinge].clamp(0.0, g.max_duty);
        Ok(())
    }

    /// The integral term of each hinge, duty.
    pub fn integral(&self) -> &[f64] {
        &self.integral
    }

    /// Each hinge's saturation after the last step.
    pub fn saturation(&self) -> &[Saturation] {
        &self.saturation
    }

    /// Makes every hinge idle: the next step with a set point starts it afresh (bumplessly, from 0).
    pub fn reset(&mut self) {
        self.running.iter_mut().for_each(|r| *r = false);
        self.start_output.iter_mut().for_each(|o| *o = 0.0);
        self.integral.iter_mut().for_each(|i| *i = 0.0);
        self.derivative.iter_mut().for_each(|d| *d = 0.0);
        self.saturation.iter_mut().for_each(|s| *s = Saturation::Idle);
    }

    /// Sets the output an idle hinge starts from (the duty already applied), for a bumpless start.
    pub fn start_from(&mut self, hinge: usize, duty: f64) -> Result<(), ControlError> {
        check_setting("hinge", hinge as f64, hinge < self.len(), "no such hinge")?;
        check_setting("duty", duty, (0.0..=1.0).contains(&duty), "must be in [0, 1]")?;
        self.start_output[hinge] = duty;
        Ok(())
    }

    /// One control step: set points and measurements (H,) rad, the time since the last step `dt_s` (s, > 0),
    /// duties (H,) out. A NaN set point makes that hinge idle (duty 0); a controlled hinge needs a finite
    /// measurement. On error nothing changes.
    pub fn step(
        &mut self,
        setpoint: &[f64],
        measured: &[f64],
        dt_s: f64,
        out: &mut [f64],
    ) -> Result<(), ControlError> {
        let n = self.len();
        check_step(
            n,
            &[
                ("setpoint", setpoint.len()),
                ("measured", measured.len()),
                ("out", out.len()),
            ],
            dt_s,
        )?;
        for h in 0..n {
            if setpoint[h].is_infinite() {
                return Err(ControlError::NonFinite {
                    what: "setpoint",
                    hinge: h,
                    value: setpoint[h],
                });
            }
            if !setpoint[h].is_nan() && !measured[h].is_finite() {
                return Err(ControlError::NonFinite {
                    what: "measured",
                    hinge: h,
                    value: measured[h],
                });
            }
        }
        for h in 0..n {
            out[h] = self.step_one(h, setpoint[h], measured[h], dt_s);
        }
        Ok(())
    }

    fn step_one(&mut self, h: usize, setpoint: f64, y: f64, dt: f64) -> f64 {
        let g = self.gains[h];
        if setpoint.is_nan() {
            self.running[h] = false;
            self.integral[h] = 0.0;
            self.derivative[h] = 0.0;
            self.saturation[h] = Saturation::Idle;
            return 0.0;
        }
        let e = setpoint - y;
        let p = g.kp * e;
        if !self.running[h] {
            // Bumpless: no derivative kick from a stale measurement, and the integral takes up whatever the
            // proportional term leaves of the output already applied.
            self.running[h] = true;
            self.previous[h] = y;
            self.derivative[h] = 0.0;
            self.integral[h] = (self.start_output[h] - p).clamp(0.0, g.max_duty);
            self.start_output[h] = 0.0;
        }
        let rate = (y - self.previous[h]) / dt;
        self.previous[h] = y;
        let alpha = dt / (g.derivative_tau_s + dt);
        self.derivative[h] += alpha * (rate - self.derivative[h]);
        let d = -g.kd * self.derivative[h];
        let unclamped = p + self.integral[h] + d;
        // Conditional integration: the integral does not grow while the output is pinned in the direction the
        // error would push it, so it never winds up against max_duty or against zero (the spring's side).
        let pinned_high = unclamped >= g.max_duty && e > 0.0;
        let pinned_low = unclamped <= 0.0 && e < 0.0;
        if !pinned_high && !pinned_low {
            self.integral[h] = (self.integral[h] + g.ki * e * dt).clamp(0.0, g.max_duty);
        }
        let u = (p + self.integral[h] + d).clamp(0.0, g.max_duty);
        self.saturation[h] = if u >= g.max_duty && e > 0.0 {
            Saturation::High
        } else if u <= 0.0 && e < 0.0 {
            Saturation::SpringReturn
        } else {
            Saturation::Linear
        };
        u
    }
}
