//! The one-pole (exponential) low-pass.

use std::f64::consts::PI;

use super::{check_channels, sealed::Step, Filter, FilterError};

/// Per-channel exponential low-pass: `y[n] = y[n-1] + alpha (x[n] - y[n-1])`.
///
/// `alpha = 1 - exp(-2 pi fc / fs)`, for cutoff `fc` and sample rate `fs`: the sampled response of an RC
/// low-pass of time constant `tau = 1 / (2 pi fc)` (impulse invariance), so a step reaches
/// `1 - (1 - alpha)^n` after `n` samples. Its -3 dB frequency is close to `fc` when `fc << fs`. The first
/// frame after construction or [`Filter::reset`] initialises the state (`y[0] = x[0]`), so there is no
/// start-up transient from zero. Its group delay at low frequency is `(1 - alpha) / alpha` samples, and on
/// white noise it divides the standard deviation by `sqrt((2 - alpha) / alpha)`.
#[derive(Debug, Clone)]
pub struct OnePole {
    channels: usize,
    cutoff_hz: f64,
    rate_hz: f64,
    alpha: f64,
    state: Vec<f64>,
    started: bool,
}

impl OnePole {
    /// A low-pass of cutoff `cutoff_hz` for samples arriving at `rate_hz`, over `channels` channels.
    ///
    /// Needs `0 < cutoff_hz < rate_hz / 2` (the Nyquist frequency), both finite.
    pub fn new(channels: usize, cutoff_hz: f64, rate_hz: f64) -> Result<Self, FilterError> {
        check_channels(channels)?;
        if !(rate_hz.is_finite() && rate_hz > 0.0) {
            return Err(FilterError::invalid(
                "rate_hz",
                rate_hz,
                "the sample rate must be finite and > 0",
            ));
        }
        if !(cutoff_hz.is_finite() && cutoff_hz > 0.0) {
            return Err(FilterError::invalid(
                "cutoff_hz",
                cutoff_hz,
                "the cutoff must be finite and > 0",
            ));
        }
        let nyquist_hz = rate_hz / 2.0;
        if cutoff_hz >= nyquist_hz {
            return Err(FilterError::invalid(
                "cutoff_hz",
                cutoff_hz,
                format!("the cutoff must be below the Nyquist frequency rate_hz / 2 = {nyquist_hz} Hz"),
            ));
        }
        Ok(OnePole {
            channels,
            cutoff_hz,
            rate_hz,
            alpha: -(-2.0 * PI * cutoff_hz / rate_hz).exp_m1(),
            state: vec![0.0; channels],
            started: false,
        })
    }

    /// Cutoff frequency fc, Hz.
    pub fn cutoff_hz(&self) -> f64 {
        self.cutoff_hz
    }

    /// Sample rate fs, Hz.
    pub fn rate_hz(&self) -> f64 {
        self.rate_hz
    }

    /// The smoothing factor `alpha = 1 - exp(-2 pi fc / fs)`, in (0, 1).
    pub fn alpha(&self) -> f64 {
        self.alpha
    }
}

impl Step for OnePole {
    fn width(&self) -> usize {
        self.channels
    }

    fn step(&mut self, frame: &[f64], out: &mut [f64]) {
        if !self.started {
            self.started = true;
            self.state.copy_from_slice(frame);
            out.copy_from_slice(frame);
            return;
        }
        let a = self.alpha;
        for ((s, &x), y) in self.state.iter_mut().zip(frame).zip(out.iter_mut()) {
            *s += a * (x - *s);
            *y = *s;
        }
    }
}

impl Filter for OnePole {
    fn delay_samples(&self) -> f64 {
        (1.0 - self.alpha) / self.alpha
    }

    fn reset(&mut self) {
        self.state.fill(0.0);
        self.started = false;
    }
}
