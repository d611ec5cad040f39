//! The running median, for spike removal.

use super::{check_channels, check_window, sealed::Step, Filter, FilterError};

/// Per-channel median of the last `window` samples (`window` odd).
///
/// A run of up to `(W - 1) / 2` outliers on an otherwise steady signal never reaches the output, and
/// edges pass without being smeared: the filter for spikes, such as a multiplexer glitch. Until `window`
/// frames have arrived since construction or [`Filter::reset`], it is the median of the `n` seen so far
/// (the mean of the two middle ones when `n` is even). Its group delay is `(W - 1) / 2` samples. On white
/// Gaussian noise it divides the standard deviation by about `sqrt(2 W / pi)`, less than a moving average
/// of the same window does.
///
/// Each channel keeps its window sorted. A sample costs two branch-free rank counts (of the value leaving
/// the window and of the new one) and one block move of the entries between them: O(W), fine for windows
/// up to ~31.
#[derive(Debug, Clone)]
pub struct Median {
    channels: usize,
    window: usize,
    /// Samples in arrival order, `window` rows of `channels`, written cyclically at `pos`.
    ring: Vec<f64>,
    /// Per channel, the same samples in ascending order (channel c owns `c * window..(c + 1) * window`).
    sorted: Vec<f64>,
    pos: usize,
    seen: usize,
}

impl Median {
    /// A running median of `window` (odd) samples over `channels` channels.
    pub fn new(channels: usize, window: usize) -> Result<Self, FilterError> {
        check_channels(channels)?;
        check_window(window, true)?;
        let len = channels.checked_mul(window).ok_or_else(|| {
            FilterError::invalid(
                "window",
                window,
                format!("{channels} channels x {window} is too large"),
            )
        })?;
        Ok(Median {
            channels,
            window,
            ring: vec![0.0; len],
            sorted: vec![0.0; len],
            pos: 0,
            seen: 0,
        })
    }

    /// Window length W (odd), in samples.
    pub fn window(&self) -> usize {
        self.window
    }
}

/// Inserts `x` into the ascending `sorted[..n]`, which has room at `sorted[n]`.
fn insert(sorted: &mut [f64], n: usize, x: f64) {
    let mut i = n;
    while i > 0 && sorted[i - 1] > x {
        sorted[i] = sorted[i - 1];
        i -= 1;
    }
    sorted[i] = x;
}

/// Replaces one entry equal to `old` in the ascending `sorted` by `x`, keeping it ascending.
///
/// Both ranks are counted without branches, and the entries between them move in one block: on noisy
/// data a binary search and an element-by-element shift mispredict most of their branches.
fn replace(sorted: &mut [f64], old: f64, x: f64) {
    let below = |v: f64| sorted.iter().map(|&s| usize::from(s < v)).sum::<usize>();
    // `old` is in `sorted` (bit for bit), so the first entry not below it, at its rank, equals it.
    let i = below(old);
    let below_x = below(x);
    if x > old {
        // Everything below x but old itself stays left of it: x goes to below_x - 1 >= i.
        let j = below_x - 1;
        sorted.copy_within(i + 1..=j, i);
        sorted[j] = x;
    } else {
        let j = below_x;
        sorted.copy_within(j..i, j + 1);
        sorted[j] = x;
    }
}

/// The median of the ascending `sorted` (not empty).
fn middle(sorted: &[f64]) -> f64 {
    let n = sorted.len();
    if n % 2 == 1 {
        sorted[n / 2]
    } else {
        // Exact when the two are equal, and the same rounding as numpy's median.
        0.5 * (sorted[n / 2 - 1] + sorted[n / 2])
    }
}

impl Step for Median {
    fn width(&self) -> usize {
        self.channels
    }

    fn step(&mut self, frame: &[f64], out: &mut [f64]) {
        let (c, w) = (self.channels, self.window);
        let n = (self.seen + 1).min(w);
        let row = &mut self.ring[self.pos * c..(self.pos + 1) * c];
        let lanes = row.iter_mut().zip(self.sorted.chunks_exact_mut(w));
        for ((slot, sorted), (&x, y)) in lanes.zip(frame.iter().zip(out.iter_mut())) {
            // Adding +0 turns -0 into +0: the two compare equal, and one sign of zero keeps the sorted
            // entries bit-identical to the ring's, so the search for the leaving value finds it exactly.
            let x = x + 0.0;
            if self.seen < w {
                insert(sorted, self.seen, x);
            } else {
                replace(sorted, *slot, x);
            }
            *slot = x;
            *y = middle(&sorted[..n]);
        }
        self.seen = n;
        self.pos = (self.pos + 1) % w;
    }
}

impl Filter for Median {
    fn delay_samples(&self) -> f64 {
        (self.window - 1) as f64 / 2.0
    }

    fn reset(&mut self) {
        self.ring.fill(0.0);
        self.sorted.fill(0.0);
        self.pos = 0;
        self.seen = 0;
    }
}
