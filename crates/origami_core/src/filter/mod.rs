//! Streaming per-channel filters for sensor frames (paper section 3.1: the bend-sensor readings are
//! filtered before calibration).
//!
//! A frame holds one sample of each of C channels; a batch is `frames` frames in (T, C) row-major order.
//! Every filter implements [`Filter`]:
//!
//! - [`Filter::process`] filters one frame, [`Filter::process_batch`] many. A batch is exactly the same
//!   computation as calling `process` on its frames in turn, so splitting a stream into batches never
//!   changes a single bit of the output.
//! - [`Filter::reset`] forgets the past: the next frame is treated as the first.
//! - [`Filter::delay_samples`] is the group delay, the latency the filter adds, in samples.
//!
//! The filters:
//!
//! - [`MovingAverage`]: the boxcar mean of the last `window` samples, the paper's filter. O(1) per sample.
//! - [`OnePole`]: the exponential low-pass `y += alpha (x - y)`, `alpha = 1 - exp(-2 pi fc / fs)`.
//! - [`Median`]: the running median of the last `window` (odd) samples, which removes spikes.
//!
//! Input must be finite: a NaN or infinite sample is rejected with [`FilterError::NonFinite`], which names
//! its channel (and frame), and the filter is left exactly as it was before the call, with nothing written.
//! The sensor reader drops bad frames before they get here; a NaN let through would otherwise poison a
//! running sum for good. Magnitudes are supported up to about 1e300.
//!
//! ```
//! use origami_core::filter::{Filter, MovingAverage};
//! let mut ma = MovingAverage::new(2, 3).unwrap();
//! let mut out = [0.0; 2];
//! for (t, expected) in [(0.0, 0.0), (1.0, 0.5), (2.0, 1.0), (3.0, 2.0)] {
//!     ma.process(&[t, 10.0], &mut out).unwrap();
//!     assert_eq!(out, [expected, 10.0]);
//! }
//! ```

mod median;
mod moving_average;
mod one_pole;

pub use median::Median;
pub use moving_average::MovingAverage;
pub use one_pole::OnePole;

/// Errors of the filter domain.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FilterError {
    /// A construction parameter is out of its range.
    #[error("{parameter} = {value}: {reason}")]
    InvalidParameter {
        /// The parameter's name, as in the constructor (`"window"`, `"cutoff_hz"`).
        parameter: &'static str,
        /// The value given, as text.
        value: String,
        /// What it must be.
        reason: String,
    },
    /// An input or output slice has the wrong length.
    #[error("{what}: expected {expected} values ({frames} frame(s) of {channels} channels), found {found}")]
    Length {
        /// Which slice (`"input"` or `"output"`).
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Frames in the call.
        frames: usize,
        /// Channels of the filter.
        channels: usize,
        /// Actual length.
        found: usize,
    },
    /// An input sample is NaN or infinite.
    #[error("sample of channel {channel}{} is not finite ({value})", frame.map(|f| format!(" in frame {f}")).unwrap_or_default())]
    NonFinite {
        /// The channel.
        channel: usize,
        /// The frame of a batch, if any.
        frame: Option<usize>,
        /// The value.
        value: f64,
    },
}

impl FilterError {
    /// An [`FilterError::InvalidParameter`].
    pub fn invalid(parameter: &'static str, value: impl ToString, reason: impl Into<String>) -> Self {
        FilterError::InvalidParameter {
            parameter,
            value: value.to_string(),
            reason: reason.into(),
        }
    }
}

mod sealed {
    /// The unchecked per-frame update, hidden so that every public call goes through the checks.
    pub trait Step {
        /// Number of channels C.
        fn width(&self) -> usize;
        /// Filters one finite frame of exactly C values into `out` (C values).
        fn step(&mut self, frame: &[f64], out: &mut [f64]);
    }
}

/// A streaming filter of C independent channels.
pub trait Filter: sealed::Step + Send {
    /// Number of channels C.
    fn channels(&self) -> usize {
        self.width()
    }

    /// Group delay in samples: how far the output lags a slowly varying input, once warmed up. Divide by
    /// the sample rate for seconds.
    fn delay_samples(&self) -> f64;

    /// Forgets every past sample: the next frame is treated as the first.
    fn reset(&mut self);

    /// Filters one frame: `frame` and `out` hold C values each, one per channel.
    ///
    /// On error the filter is unchanged and `out` is not written.
    fn process(&mut self, frame: &[f64], out: &mut [f64]) -> Result<(), FilterError> {
        check(self.width(), None, frame, out)?;
        self.step(frame, out);
        Ok(())
    }

    /// Filters `frames` frames, (T, C) row-major in `x` and `out`: exactly `process` on each frame in turn.
    ///
    /// Every sample is checked before any is filtered, so on error the filter is unchanged and `out` is
    /// not written.
    fn process_batch(&mut self, frames: usize, x: &[f64], out: &mut [f64]) -> Result<(), FilterError> {
        let c = self.width();
        check(c, Some(frames), x, out)?;
        for (row, dst) in x.chunks_exact(c).zip(out.chunks_exact_mut(c)) {
            self.step(row, dst);
        }
        Ok(())
    }
}

/// Checks that `x` and `out` hold `frames` (1 if `None`) frames of `channels` values and that `x` is finite.
fn check(channels: usize, frames: Option<usize>, x: &[f64], out: &[f64]) -> Result<(), FilterError> {
    let t = frames.unwrap_or(1);
    let expected = channels.saturating_mul(t);
    for (what, found) in [("input", x.len()), ("output", out.len())] {
        if found != expected {
            return Err(FilterError::Length {
                what,
                expected,
                frames: t,
                channels,
                found,
            });
        }
    }
    if all_finite(x) {
        return Ok(());
    }
    match x.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(FilterError::NonFinite {
            channel: i % channels,
            frame: frames.map(|_| i / channels),
            value: x[i],
        }),
        None => Ok(()),
    }
}

/// Whether no value is NaN or infinite: a branch-free test on the exponent bits, in chunks the compiler
/// vectorises, since it runs on every frame.
fn all_finite(values: &[f64]) -> bool {
    const EXPONENT: u64 = 0x7ff0_0000_0000_0000;
    values.chunks(16).all(|c| {
        c.iter()
            .fold(0u64, |acc, v| acc | u64::from(v.to_bits() & EXPONENT == EXPONENT))
            == 0
    })
}

/// Checks the channel count every filter takes.
fn check_channels(channels: usize) -> Result<(), FilterError> {
    if channels == 0 {
        return Err(FilterError::invalid(
            "channels",
            0,
            "a filter needs at least 1 channel",
        ));
    }
    Ok(())
}

/// Checks a window length (samples); `odd` for the median.
fn check_window(window: usize, odd: bool) -> Result<(), FilterError> {
    if window == 0 {
        return Err(FilterError::invalid(
            "window",
            0,
            "the window must hold at least 1 sample",
        ));
    }
    if odd && window % 2 == 0 {
        return Err(FilterError::invalid(
            "window",
            window,
            "a median window must be odd, so that it has a middle sample",
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests;
