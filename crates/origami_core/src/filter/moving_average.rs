//! The boxcar moving average, with a running sum that cannot drift.

use super::{check_channels, check_window, sealed::Step, Filter, FilterError};

/// Per-channel mean of the last `window` samples (a boxcar, or simple moving average).
///
/// `y[n] = (x[n] + x[n-1] + ... + x[n-W+1]) / W`. Until `window` frames have arrived since construction or
/// [`Filter::reset`], it is the mean of the `n` frames seen so far, so the first output is the first
/// sample. Its group delay is `(W - 1) / 2` samples, and its frequency response has zeros at multiples of
/// `fs / W`. On white noise it divides the standard deviation by `sqrt(W)`.
///
/// Each sample costs O(1): a running sum of deviations from the channel's first sample is updated with
/// the new deviation minus the one leaving the window. Working in deviations makes a constant input come
/// out exactly and keeps a large offset (a sensor's R0) out of the rounding. Every `W` frames the sums are
/// recomputed from the window itself, so rounding error cannot accumulate, however long the stream.
#[derive(Debug, Clone)]
pub struct MovingAverage {
    channels: usize,
    window: usize,
    /// Deviations from `reference`, `window` rows of `channels`, written cyclically at `pos`.
    ring: Vec<f64>,
    /// Per channel, the sum of its deviations in `ring`.
    sum: Vec<f64>,
    /// Per channel, its first sample since the last reset.
    reference: Vec<f64>,
    /// The ring row the next frame goes to.
    pos: usize,
    /// Frames seen since the last reset, capped at `window`.
    seen: usize,
}

impl MovingAverage {
    /// A moving average of `window` samples over `channels` channels.
    pub fn new(channels: usize, window: usize) -> Result<Self, FilterError> {
        check_channels(channels)?;
        check_window(window, false)?;
        let ring_len = channels.checked_mul(window).ok_or_else(|| {
            FilterError::invalid(
                "window",
                window,
                format!("{channels} channels x {window} is too large"),
            )
        })?;
        Ok(MovingAverage {
            channels,
            window,
            ring: vec![0.0; ring_len],
            sum: vec![0.0; channels],
            reference: vec![0.0; channels],
            pos: 0,
            seen: 0,
        })
    }

    /// Window length W, in samples.
    pub fn window(&self) -> usize {
        self.window
    }

    /// Recomputes each channel's sum from the deviations in the window.
    fn resum(&mut self) {
        self.sum.fill(0.0);
        for row in self.ring.chunks_exact(self.channels) {
            for (s, &d) in self.sum.iter_mut().zip(row) {
                *s += d;
            }
        }
    }
}

impl Step for MovingAverage {
    fn width(&self) -> usize {
        self.channels
    }

    fn step(&mut self, frame: &[f64], out: &mut [f64]) {
        let c = self.channels;
        if self.seen == 0 {
            self.reference.copy_from_slice(frame);
        }
        self.seen = (self.seen + 1).min(self.window);
        // Exact for every count a window can have, and a division (not a reciprocal) keeps exact means exact.
        let n = self.seen as f64;
        let row = &mut self.ring[self.pos * c..(self.pos + 1) * c];
        let lanes = row.iter_mut().zip(&mut self.sum).zip(&self.reference);
        for (((slot, s), &r), (&x, y)) in lanes.zip(frame.iter().zip(out.iter_mut())) {
            let d = x - r;
            *s += d - *slot;
            *slot = d;
            *y = r + *s / n;
        }
        self.pos += 1;
        if self.pos == self.window {
            self.pos = 0;
            self.resum();
        }
    }
}

impl Filter for MovingAverage {
    fn delay_samples(&self) -> f64 {
        (self.window - 1) as f64 / 2.0
    }

    fn reset(&mut self) {
        self.ring.fill(0.0);
        self.sum.fill(0.0);
        self.pos = 0;
        self.seen = 0;
    }
}
