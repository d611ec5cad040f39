//! The demonstration segmenter (paper section 3.2.2, Fig. 7 and 13): a continuous folding demonstration,
//! timestamps and hinge angles, becomes the discrete folding steps a controller plays.
//!
//! - [`SegmentSettings`] holds the paper's three settings: `trigger` (rad), `band` (rad) and `settle_s`
//!   (s). [`SegmentSettings::preset`] gives the [`PRESETS`] (`"novice"`, `"expert"`).
//! - [`Segmenter`] is the streaming state machine: [`Segmenter::push`] takes one sample and returns a
//!   [`Step`] the moment it is stable; [`Segmenter::push_batch`] is exactly `push` on each sample in turn.
//! - [`segment`] runs a fresh segmenter over a whole recording.
//!
//! # The state machine
//!
//! There are three phases ([`Phase`]):
//!
//! - **Start**: waiting for the first stable state. Its mean is the starting pose
//!   ([`Segmenter::initial`]) and the first set point. It is not a step (no transient came before it), so a
//!   demonstration should start at rest for `settle_s`.
//! - **Stable**: every sample is compared with the mean of the latest stable window (the *hold*). When any
//!   hinge differs from it by more than `trigger`, a transient starts at that sample.
//! - **Transient**: a stable window is searched for: the latest start such that every hinge's samples since
//!   then span at most `2 band` (each stays within `+- band` of the window's centre, the control engineer's
//!   error band) and that start lies at least `settle_s` before the current sample. When one is found, the
//!   state is stable again. Its mean per hinge is the new set point, as in the paper; a hinge *moved* when its
//!   new mean differs from its previous set point (the last step's targets) by more than `trigger`. If any
//!   hinge moved, a [`Step`] is emitted. If none did (tremor, a noise spike, a hinge that went and came
//!   back), no step is emitted and the set points stay as they were.
//!
//! Several hinges that move before the sheet is still again make one step (the paper's "bent hinge 1 and 2
//! together"). Tremor and noise within the band keep a window stable, so they start no transient; a spike or
//! a slow drift may start one, but it ends at the old set points and so is no step. A drift that takes a
//! hinge more than `trigger` from its set point is a step: the hinge is then really somewhere else.
//!
//! A move slower than `2 band / settle_s` (rad/s) all the way through looks still to the segmenter, and may
//! be cut into several steps; the [`PRESETS`] state what each expects.
//!
//! # Time and dropped samples
//!
//! Times are seconds, non-decreasing (equal times are allowed), and may be irregular: `settle_s` is measured
//! in time, not samples. A gap between consecutive samples longer than `settle_s` restarts the stable
//! window at the sample after it, so time without samples never counts as stable by itself. A NaN angle is
//! a dropped reading of that hinge: it is ignored (it neither triggers nor breaks a window, and is left out
//! of means). A hinge with no reading in a stable window keeps its previous set point (NaN before its
//! first reading), and does not count as moved. Infinite angles and non-finite or decreasing times are
//! errors, and a rejected call leaves the segmenter unchanged.
//!
//! ```
//! use origami_core::segment::{segment, SegmentSettings};
//! let settings = SegmentSettings::new(0.1, 0.02, 0.5).unwrap();
//! // One hinge at 100 Hz: still at 0, a quick move to 0.5 rad at t = 1 s, still again.
//! let times: Vec<f64> = (0..300).map(|i| i as f64 / 100.0).collect();
//! let angles: Vec<f64> = times.iter().map(|&t| if t < 1.0 { 0.0 } else { 0.5 }).collect();
//! let steps = segment(&times, &angles, 1, settings).unwrap();
//! assert_eq!(steps.len(), 1);
//! assert_eq!(steps[0].moved, vec![true]);
//! assert!((steps[0].targets[0] - 0.5).abs() < 1e-12);
//! assert!((steps[0].t_start - 1.0).abs() < 1e-12 && steps[0].t_end >= 1.5);
//! ```

mod window;

use window::Window;

const DEG: f64 = std::f64::consts::PI / 180.0;

/// Errors of the segmenter domain.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SegmentError {
    /// A setting is out of its range.
    #[error("{setting} = {value}: {reason}")]
    InvalidSetting {
        /// The setting's name (`"trigger"`, `"band"`, `"settle_s"`, `"n_hinges"`).
        setting: &'static str,
        /// The value given.
        value: f64,
        /// What it must be.
        reason: &'static str,
    },
    /// No preset has this name.
    #[error("no segmenter preset {name:?}: the presets are {known}")]
    UnknownPreset {
        /// The name asked for.
        name: String,
        /// The preset names, comma separated.
        known: String,
    },
    /// The angles do not hold one value per hinge for each time.
    #[error("angles: expected {expected} values ({samples} sample(s) of {n_hinges} hinges), found {found}")]
    Length {
        /// Samples (times) in the call.
        samples: usize,
        /// Hinges of the segmenter.
        n_hinges: usize,
        /// Expected number of angles.
        expected: usize,
        /// Actual number.
        found: usize,
    },
    /// A time is NaN or infinite.
    #[error("sample {sample}: time {value} is not finite")]
    TimeNotFinite {
        /// Index of the sample in the call's input (for `push`, in the stream).
        sample: usize,
        /// The time.
        value: f64,
    },
    /// A time is earlier than the one before it.
    #[error("sample {sample}: time {t} s is earlier than the previous sample's {previous} s; times must not decrease")]
    TimeBackwards {
        /// Index of the sample in the call's input (for `push`, in the stream).
        sample: usize,
        /// Its time, s.
        t: f64,
        /// The previous sample's time, s.
        previous: f64,
    },
    /// An angle is infinite (NaN is a dropped reading and allowed).
    #[error("sample {sample}, hinge {hinge}: angle {value} is infinite (NaN marks a dropped reading)")]
    AngleInfinite {
        /// Index of the sample in the call's input (for `push`, in the stream).
        sample: usize,
        /// The hinge.
        hinge: usize,
        /// The value.
        value: f64,
    },
}

/// The segmenter's settings, the paper's trigger angle, error band and settling time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentSettings {
    /// A hinge that leaves its held angle by more than this starts a transient, and a hinge whose new set
    /// point differs from its previous one by more than this has moved. rad, > 0.
    pub trigger: f64,
    /// The error band: a window is still when every hinge stays within `+- band` of its centre (spans at
    /// most `2 band`). rad, > 0.
    pub band: f64,
    /// How long every hinge must stay within the band for the state to be stable. s, > 0.
    pub settle_s: f64,
}

/// A named set of settings, tuned to a user's proficiency as the paper suggests.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Preset {
    /// Its name.
    pub name: &'static str,
    /// Its settings.
    pub settings: SegmentSettings,
    /// What demonstration it is for and what it tolerates.
    pub description: &'static str,
}

/// The shipped presets. Their tolerances are what the test suite checks on generated human-like
/// demonstrations (`origami.demonstration`, at 30 Hz to 1 kHz, irregular times, 2 % dropped readings):
/// a demonstration within them is segmented exactly, every step found with the right hinges.
///
/// - `expert`: trigger 5 deg, band +-1.5 deg, settle 0.5 s. For a practised user in the virtual
///   environment. Tolerates sensor noise up to 0.25 deg standard deviation plus tremor up to 0.4 deg
///   amplitude, drift up to 1 deg/min, and isolated noise spikes of any size (a couple per minute).
///   Needs moves of at least 10 deg taking at most 1.5 s, pauses of at least 1 s between them and at rest
///   before the first. Set points come out within about 1 deg.
/// - `novice`: trigger 10 deg, band +-4 deg, settle 1.5 s. For a beginner (shaky, hesitant hands), or the
///   physical sheet's filtered sensors. Tolerates noise up to 0.6 deg standard deviation plus tremor up to
///   1.5 deg amplitude, and drift up to 2 deg/min. Needs moves of at least 20 deg taking at most 3 s, and
///   pauses of at least 3 s. Set points come out within about 2 deg: the wide band lets a window start
///   while the overshoot is still dying down.
///
/// Why these numbers: noise and tremor must fit in the band. A window of Gaussian noise of standard
/// deviation `s` spans about `7 s` at 1 kHz and tremor of amplitude `A` spans `2 A`; together they must
/// stay under `2 band`, so `band >= 3.5 s + A`, with a margin. The trigger sits far above the band, so a
/// still hinge never reaches it, and moves need twice the trigger, so no set point lies near the
/// moved/unmoved threshold. A move must average more than `2 band / settle_s` (6 and 5.3 deg/s) or part
/// of it looks still. The pauses are twice `settle_s`, so a spike that restarts a window does not cut the
/// pause short.
pub const PRESETS: [Preset; 2] = [
    Preset {
        name: "novice",
        settings: SegmentSettings {
            trigger: 10.0 * DEG,
            band: 4.0 * DEG,
            settle_s: 1.5,
        },
        description: "beginners or the physical sheet's sensors: noise <= 0.6 deg std + tremor <= 1.5 deg, \
                      moves >= 20 deg within 3 s, pauses >= 3 s",
    },
    Preset {
        name: "expert",
        settings: SegmentSettings {
            trigger: 5.0 * DEG,
            band: 1.5 * DEG,
            settle_s: 0.5,
        },
        description:
            "practised users in the virtual environment: noise <= 0.25 deg std + tremor <= 0.4 deg, \
                      moves >= 10 deg within 1.5 s, pauses >= 1 s",
    },
];

impl SegmentSettings {
    /// Checked settings: each must be finite and > 0.
    pub fn new(trigger: f64, band: f64, settle_s: f64) -> Result<Self, SegmentError> {
        let s = SegmentSettings {
            trigger,
            band,
            settle_s,
        };
        s.validate()?;
        Ok(s)
    }

    /// The preset called `name` (see [`PRESETS`]).
    pub fn preset(name: &str) -> Result<Self, SegmentError> {
        PRESETS
            .iter()
            .find(|p| p.name == name)
            .map(|p| p.settings)
            .ok_or_else(|| SegmentError::UnknownPreset {
                name: name.to_string(),
                known: PRESETS.map(|p| p.name).join(", "),
            })
    }

    /// Checks that every setting is finite and > 0.
    pub fn validate(&self) -> Result<(), SegmentError> {
        for (setting, value) in [
            ("trigger", self.trigger),
            ("band", self.band),
            ("settle_s", self.settle_s),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(SegmentError::InvalidSetting {
                    setting,
                    value,
                    reason: "must be finite and > 0",
                });
            }
        }
        Ok(())
    }
}

/// One folding step: a transient followed by a stable state in which at least one hinge moved.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// Sample index (in the stream) where the transient started: the first hinge passed `trigger`.
    pub i_start: usize,
    /// Sample index of the stable window's first sample.
    pub i_stable: usize,
    /// Sample index of the stable window's last sample, where the step was emitted.
    pub i_end: usize,
    /// Time of `i_start`, s.
    pub t_start: f64,
    /// Time of `i_stable`, s.
    pub t_stable: f64,
    /// Time of `i_end`, s; `t_end - t_stable >= settle_s`.
    pub t_end: f64,
    /// Set point of every hinge, rad: its mean over the stable window (the previous set point for a hinge
    /// without a reading in it). H values.
    pub targets: Vec<f64>,
    /// Which hinges moved: their set point changed by more than `trigger`. H values, at least one true.
    pub moved: Vec<bool>,
    /// Per hinge, max - min of its readings in the stable window, rad (<= 2 band; NaN without a reading).
    pub spread: Vec<f64>,
}

/// The segmenter's phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Waiting for the first stable state, the starting pose.
    Start,
    /// Still: holding the last stable state.
    Stable,
    /// Moving: waiting for a stable window.
    Transient,
}

impl Phase {
    /// The phase's name: `"start"`, `"stable"` or `"transient"`.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Start => "start",
            Phase::Stable => "stable",
            Phase::Transient => "transient",
        }
    }
}

/// The streaming segmenter of H hinges. See the [module docs](self) for the state machine.
#[derive(Debug, Clone)]
pub struct Segmenter {
    n_hinges: usize,
    settings: SegmentSettings,
    phase: Phase,
    /// Samples pushed since construction or reset: the next sample's index.
    samples: usize,
    /// The last sample's time, s (NaN before the first).
    t_last: f64,
    /// The transient's first sample and its time.
    transient_start: (usize, f64),
    /// Mean of the latest stable window per hinge: what `trigger` is measured from. rad.
    hold: Vec<f64>,
    /// Set points per hinge: the last step's targets (the starting pose before any). rad, NaN if unknown.
    set_point: Vec<f64>,
    /// The starting pose, once known.
    initial: Option<Vec<f64>>,
    window: Window,
}

impl Segmenter {
    /// A segmenter of `n_hinges` (>= 1) hinges.
    pub fn new(n_hinges: usize, settings: SegmentSettings) -> Result<Self, SegmentError> {
        settings.validate()?;
        if n_hinges == 0 {
            return Err(SegmentError::InvalidSetting {
                setting: "n_hinges",
                value: 0.0,
                reason: "a segmenter needs at least 1 hinge",
            });
        }
        Ok(Segmenter {
            n_hinges,
            settings,
            phase: Phase::Start,
            samples: 0,
            t_last: f64::NAN,
            transient_start: (0, f64::NAN),
            hold: vec![f64::NAN; n_hinges],
            set_point: vec![f64::NAN; n_hinges],
            initial: None,
            window: Window::new(n_hinges, 2.0 * settings.band),
        })
    }

    /// Number of hinges H.
    pub fn n_hinges(&self) -> usize {
        self.n_hinges
    }

    /// The settings.
    pub fn settings(&self) -> SegmentSettings {
        self.settings
    }

    /// The current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Samples pushed since construction or [`Segmenter::reset`].
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// The current set point of each hinge, rad: the last step's targets, the starting pose before any
    /// step, NaN before that.
    pub fn set_point(&self) -> &[f64] {
        &self.set_point
    }

    /// The starting pose (mean of the first stable window), rad, once it is known.
    pub fn initial(&self) -> Option<&[f64]> {
        self.initial.as_deref()
    }

    /// Forgets everything: the next sample is the first of a new demonstration.
    pub fn reset(&mut self) {
        self.phase = Phase::Start;
        self.samples = 0;
        self.t_last = f64::NAN;
        self.transient_start = (0, f64::NAN);
        self.hold.fill(f64::NAN);
        self.set_point.fill(f64::NAN);
        self.initial = None;
        self.window.clear();
    }

    /// Processes one sample: time `t` (s) and `angles` (H values, rad; NaN for a dropped reading).
    /// Returns the step that became stable at this sample, if any.
    ///
    /// On error the segmenter is unchanged; the error's sample index is the stream index.
    pub fn push(&mut self, t: f64, angles: &[f64]) -> Result<Option<Step>, SegmentError> {
        self.check(&[t], angles, self.samples)?;
        Ok(self.step(t, angles))
    }

    /// Processes `times.len()` samples: `times` (T,) s and `angles` (T, H) row-major, rad. Exactly
    /// [`Segmenter::push`] on each sample in turn; returns the steps in order.
    ///
    /// Every sample is checked before any is processed, so on error the segmenter is unchanged; the
    /// error's sample index is the index in `times`.
    pub fn push_batch(&mut self, times: &[f64], angles: &[f64]) -> Result<Vec<Step>, SegmentError> {
        self.check(times, angles, 0)?;
        let mut steps = Vec::new();
        for (&t, row) in times.iter().zip(angles.chunks_exact(self.n_hinges)) {
            if let Some(step) = self.step(t, row) {
                steps.push(step);
            }
        }
        Ok(steps)
    }

    /// Checks a call's input; `first` is the index reported for its first sample.
    fn check(&self, times: &[f64], angles: &[f64], first: usize) -> Result<(), SegmentError> {
        let h = self.n_hinges;
        let expected = times.len().saturating_mul(h);
        if angles.len() != expected {
            return Err(SegmentError::Length {
                samples: times.len(),
                n_hinges: h,
                expected,
                found: angles.len(),
            });
        }
        let mut previous = self.t_last;
        for (k, &t) in times.iter().enumerate() {
            if !t.is_finite() {
                return Err(SegmentError::TimeNotFinite {
                    sample: first + k,
                    value: t,
                });
            }
            // NaN `previous` (no sample yet) compares false.
            if t < previous {
                return Err(SegmentError::TimeBackwards {
                    sample: first + k,
                    t,
                    previous,
                });
            }
            previous = t;
        }
        if angles.iter().any(|v| v.is_infinite()) {
            if let Some(i) = angles.iter().position(|v| v.is_infinite()) {
                return Err(SegmentError::AngleInfinite {
                    sample: first + i / h,
                    hinge: i % h,
                    value: angles[i],
                });
            }
        }
        Ok(())
    }

    /// The state machine on one checked sample.
    fn step(&mut self, t: f64, row: &[f64]) -> Option<Step> {
        let i = self.samples;
        let gap = t - self.t_last > self.settings.settle_s;
        self.samples += 1;
        self.t_last = t;
        match self.phase {
            Phase::Stable => {
                let trigger = self.settings.trigger;
                // NaN (a dropped reading, or a hinge never read) compares false, so it never triggers.
                let moving = row.iter().zip(&self.hold).any(|(&x, &r)| (x - r).abs() > trigger);
                if moving {
                    self.phase = Phase::Transient;
                    self.transient_start = (i, t);
                    self.window.clear();
                    self.window.push(i, t, row);
                }
                None
            }
            Phase::Start | Phase::Transient => {
                if gap {
                    self.window.clear();
                }
                self.window.push(i, t, row);
                if t - self.window.start_time() >= self.settings.settle_s {
                    self.settle(i, t)
                } else {
                    None
                }
            }
        }
    }

    /// The window ending at sample `i` (time `t`) is stable: the state becomes stable, and a step is
    /// returned if a hinge moved.
    fn settle(&mut self, i: usize, t: f64) -> Option<Step> {
        let (mean, spread) = self.window.stats();
        let (i_stable, t_stable) = (self.window.start(), self.window.start_time());
        let previous = self.phase;
        self.phase = Phase::Stable;
        for (hold, &m) in self.hold.iter_mut().zip(&mean) {
            if !m.is_nan() {
                *hold = m;
            }
        }
        if previous == Phase::Start {
            self.set_point.copy_from_slice(&mean);
            self.initial = Some(mean);
            return None;
        }
        let trigger = self.settings.trigger;
        let moved: Vec<bool> = mean
            .iter()
            .zip(&self.set_point)
            .map(|(&m, &p)| (m - p).abs() > trigger)
            .collect();
        let targets: Vec<f64> = mean
            .iter()
            .zip(&self.set_point)
            .map(|(&m, &p)| if m.is_nan() { p } else { m })
            .collect();
        if !moved.contains(&true) {
            // No step: keep the set points, but learn those of hinges read for the first time.
            for (p, &m) in self.set_point.iter_mut().zip(&mean) {
                if p.is_nan() {
                    *p = m;
                }
            }
            return None;
        }
        self.set_point.copy_from_slice(&targets);
        let (i_start, t_start) = self.transient_start;
        Some(Step {
            i_start,
            i_stable,
            i_end: i,
            t_start,
            t_stable,
            t_end: t,
            targets,
            moved,
            spread,
        })
    }
}

/// Segments a whole recording with a fresh [`Segmenter`]: `times` (T,) s, `angles` (T, H) row-major, rad.
pub fn segment(
    times: &[f64],
    angles: &[f64],
    n_hinges: usize,
    settings: SegmentSettings,
) -> Result<Vec<Step>, SegmentError> {
    Segmenter::new(n_hinges, settings)?.push_batch(times, angles)
}

#[cfg(test)]
mod tests;
