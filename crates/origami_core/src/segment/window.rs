//! The stable-window search: the latest start from which every hinge spans at most `2 band`, kept up to
//! date in amortised O(1) per reading by a monotonic deque of maxima and one of minima per hinge.

use std::collections::VecDeque;

/// The samples since a window's first one, and where the stable window starts.
#[derive(Debug, Clone)]
pub(super) struct Window {
    n_hinges: usize,
    /// The largest span (max - min) a hinge may have in a stable window, rad.
    width: f64,
    /// Rows of H angles, from stream index `base` on.
    rows: Vec<f64>,
    /// Their times, s.
    times: Vec<f64>,
    /// Stream index of `rows[0]`.
    base: usize,
    /// Stream index of the stable window's first sample: every hinge spans at most `width` from it on.
    start: usize,
    /// Per hinge, (index, value) of decreasing values: the front is the maximum since `start`.
    maxima: Vec<VecDeque<(usize, f64)>>,
    /// Per hinge, (index, value) of increasing values: the front is the minimum since `start`.
    minima: Vec<VecDeque<(usize, f64)>>,
}

impl Window {
    pub(super) fn new(n_hinges: usize, width: f64) -> Self {
        Window {
            n_hinges,
            width,
            rows: Vec::new(),
            times: Vec::new(),
            base: 0,
            start: 0,
            maxima: vec![VecDeque::new(); n_hinges],
            minima: vec![VecDeque::new(); n_hinges],
        }
    }

    /// Empties the window; the next sample pushed is its first.
    pub(super) fn clear(&mut self) {
        self.rows.clear();
        self.times.clear();
        self.maxima.iter_mut().for_each(VecDeque::clear);
        self.minima.iter_mut().for_each(VecDeque::clear);
    }

    /// Stream index of the stable window's first sample.
    pub(super) fn start(&self) -> usize {
        self.start
    }

    /// Time of the stable window's first sample, s (NaN when empty).
    pub(super) fn start_time(&self) -> f64 {
        self.times
            .get(self.start - self.base)
            .copied()
            .unwrap_or(f64::NAN)
    }

    /// Appends sample `i` (time `t`, H angles with NaN for dropped readings) and moves the start forward
    /// past every reading that no longer fits in the band with the newer ones.
    pub(super) fn push(&mut self, i: usize, t: f64, row: &[f64]) {
        if self.times.is_empty() {
            self.base = i;
            self.start = i;
        }
        self.rows.extend_from_slice(row);
        self.times.push(t);
        let mut start = self.start;
        for ((&x, maxima), minima) in row.iter().zip(&mut self.maxima).zip(&mut self.minima) {
            if x.is_nan() {
                continue;
            }
            while maxima.back().is_some_and(|&(_, v)| v <= x) {
                maxima.pop_back();
            }
            maxima.push_back((i, x));
            while minima.back().is_some_and(|&(_, v)| v >= x) {
                minima.pop_back();
            }
            minima.push_back((i, x));
            // Both deques hold (i, x) now, so neither empties below.
            while let (Some(&(hi_i, hi)), Some(&(lo_i, lo))) = (maxima.front(), minima.front()) {
                if hi - lo <= self.width {
                    break;
                }
                // The older extreme leaves: the window must start after it.
                if hi_i < lo_i {
                    start = start.max(hi_i + 1);
                    maxima.pop_front();
                } else {
                    start = start.max(lo_i + 1);
                    minima.pop_front();
                }
            }
        }
        self.start = start;
        self.compact();
    }

    /// Drops the rows before the start once they are at least half the buffer, so memory stays
    /// proportional to the window and the copying amortises to O(1) per sample.
    fn compact(&mut self) {
        let dead = self.start - self.base;
        if dead >= 256 && 2 * dead >= self.times.len() {
            self.rows.drain(..dead * self.n_hinges);
            self.times.drain(..dead);
            self.base = self.start;
        }
    }

    /// Per hinge, the mean and the span (max - min) of its readings in the stable window; NaN for a hinge
    /// without any.
    pub(super) fn stats(&self) -> (Vec<f64>, Vec<f64>) {
        let h = self.n_hinges;
        let mut sum = vec![0.0; h];
        let mut count = vec![0usize; h];
        let mut lo = vec![f64::INFINITY; h];
        let mut hi = vec![f64::NEG_INFINITY; h];
        for row in self.rows[(self.start - self.base) * h..].chunks_exact(h) {
            for (j, &x) in row.iter().enumerate() {
                if !x.is_nan() {
                    sum[j] += x;
                    count[j] += 1;
                    lo[j] = lo[j].min(x);
                    hi[j] = hi[j].max(x);
                }
            }
        }
        let mean = (0..h)
            .map(|j| match count[j] {
                0 => f64::NAN,
                n => sum[j] / n as f64,
            })
            .collect();
        let spread = (0..h)
            .map(|j| if count[j] == 0 { f64::NAN } else { hi[j] - lo[j] })
            .collect();
        (mean, spread)
    }
}
