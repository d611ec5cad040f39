//! Closed-loop SMA control (paper sections 4.4 and 4.5): the per-sample maths of the controller and of the
//! simulated robot's actuators.
//!
//! - [`PidBank`]: one PID per hinge whose output is a heater PWM duty in `[0, max_duty]`. Derivative on
//!   measurement through a first-order filter, conditional-integration anti-windup, a bumpless start, and a
//!   one-way output: an SMA heater only adds folding torque, so the controller never pushes back and
//!   lets the hinge's spring return it instead ([`Saturation::SpringReturn`]).
//! - [`SmaBank`]: the SMA torsional actuator model of the simulated robot. Heater duty becomes a temperature
//!   (first-order thermal: heating power, loss to ambient), the temperature an austenite fraction with
//!   transformation hysteresis, and the fraction a torque toward the actuator's memorised angle. An
//!   optional shared supply ([`Supply`]) limits the total heater power and trips (hiccup mode) when it is
//!   overloaded for too long, which is what makes all heaters on at once oscillate.
//!
//! Angles are radians, times seconds, temperatures degrees Celsius, duties fractions in `[0, 1]`.
//!
//! ```
//! use origami_core::control::{PidBank, PidGains};
//! let mut pid = PidBank::new(vec![PidGains::new(1.0, 0.5, 0.0, 0.02, 0.6).unwrap()]).unwrap();
//! let mut duty = [0.0];
//! pid.step(&[1.0], &[0.0], 0.005, &mut duty).unwrap();
//! assert_eq!(duty[0], 0.6); // far below target: saturated at max_duty
//! pid.step(&[0.0], &[1.0], 0.005, &mut duty).unwrap();
//! assert_eq!(duty[0], 0.0); // above target: the heater is off and the spring returns the hinge
//! ```

mod pid;
mod sma;

#[cfg(test)]
mod tests;

pub use pid::{PidBank, PidGains, Saturation};
pub use sma::{SmaBank, SmaParams, Supply};

/// Errors of the control domain.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControlError {
    /// A setting is out of its range.
    #[error("{setting} = {value}: {reason}")]
    InvalidSetting {
        /// The setting's name.
        setting: &'static str,
        /// Its value.
        value: f64,
        /// Why it is rejected.
        reason: &'static str,
    },
    /// An array has the wrong length.
    #[error("{what} has {got} values, expected {expected} (one per hinge)")]
    Length {
        /// The array's name.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Actual length.
        got: usize,
    },
    /// A sample is NaN or infinite where a number is needed.
    #[error("{what}[{hinge}] is {value}: a finite number is needed")]
    NonFinite {
        /// The array's name.
        what: &'static str,
        /// The hinge (actuator) index.
        hinge: usize,
        /// The value.
        value: f64,
    },
}

pub(crate) fn check_len(what: &'static str, expected: usize, got: usize) -> Result<(), ControlError> {
    if expected == got {
        Ok(())
    } else {
        Err(ControlError::Length { what, expected, got })
    }
}

/// The checks every bank's `step` starts with: each `(name, length)` input has `n` values, and `dt_s` is a
/// finite time step > 0.
pub(crate) fn check_step(n: usize, inputs: &[(&'static str, usize)], dt_s: f64) -> Result<(), ControlError> {
    for &(what, got) in inputs {
        check_len(what, n, got)?;
    }
    check_setting(
        "dt_s",
        dt_s,
        dt_s.is_finite() && dt_s > 0.0,
        "must be finite and > 0",
    )
}

pub(crate) fn check_setting(
    setting: &'static str,
    value: f64,
    ok: bool,
    reason: &'static str,
) -> Result<(), ControlError> {
    if ok && !value.is_nan() {
        Ok(())
    } else {
        Err(ControlError::InvalidSetting {
            setting,
            value,
            reason,
        })
    }
}
