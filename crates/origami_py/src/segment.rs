//! Bindings of the segmenter domain: `segment`, `Segmenter`, `Step` and `SEGMENT_PRESETS`.
//!
//! `Segmenter` holds its core state machine in a `Mutex`, so one object can be shared between threads;
//! the lock is taken with the GIL released.

use std::sync::{Mutex, PoisonError};

use numpy::{PyArray1, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use origami_core::segment::{
    SegmentError as CoreSegmentError, SegmentSettings, Segmenter as CoreSegmenter, Step as CoreStep, PRESETS,
};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::{segment_error, ToPyErr};
use crate::utils::{f64_array, shape_text, without_gil};

/// The settings: each given value overrides the preset's (`preset=None` needs all three).
fn settings(
    preset: Option<&str>,
    trigger: Option<f64>,
    band: Option<f64>,
    settle: Option<f64>,
) -> PyResult<SegmentSettings> {
    let base = match preset {
        Some(name) => Some(SegmentSettings::preset(name).map_err(ToPyErr::to_py)?),
        None => None,
    };
    let pick = |given: Option<f64>, from: Option<f64>, name: &str| {
        given.or(from).ok_or_else(|| {
            segment_error(
                format!("{name} is not set: give {name}=..., or a preset (preset='expert' or 'novice')"),
                Some(name),
                None,
                None,
            )
        })
    };
    SegmentSettings::new(
        pick(trigger, base.map(|s| s.trigger), "trigger")?,
        pick(band, base.map(|s| s.band), "band")?,
        pick(settle, base.map(|s| s.settle_s), "settle")?,
    )
    .map_err(ToPyErr::to_py)
}

/// A wrong shape is a `ValueError`, as in every other domain: it is a caller's mistake, not a segmenter state.
fn shape_error(message: String) -> PyErr {
    PyValueError::new_err(message)
}

/// `times` (T,) and `angles` (T, H) as float64 views, checked against each other (and `n_hinges`).
fn inputs<'py>(
    times: &Bound<'py, PyAny>,
    angles: &Bound<'py, PyAny>,
    n_hinges: Option<usize>,
) -> PyResult<(PyReadonlyArrayDyn<'py, f64>, PyReadonlyArrayDyn<'py, f64>, usize)> {
    let t = f64_array(times, "times")?;
    let a = f64_array(angles, "angles")?;
    let (ts, ash) = (t.shape().to_vec(), a.shape().to_vec());
    let h = match (ts.as_slice(), ash.as_slice()) {
        ([n], [m, h]) if n == m && n_hinges.is_none_or(|want| want == *h) && *h > 0 => *h,
        _ => {
            let want = n_hinges.map_or("H".to_string(), |h| h.to_string());
            return Err(shape_error(format!(
                "times has shape {}, angles {}; expected (T,) and (T, {want}): one row of hinge angles per time",
                shape_text(&ts),
                shape_text(&ash)
            )));
        }
    };
    Ok((t, a, h))
}

/// The slices behind two checked views.
fn slices<'a>(
    t: &'a PyReadonlyArrayDyn<'_, f64>,
    a: &'a PyReadonlyArrayDyn<'_, f64>,
) -> PyResult<(&'a [f64], &'a [f64])> {
    let err = |e: numpy::AsSliceError| shape_error(e.to_string());
    Ok((t.as_slice().map_err(err)?, a.as_slice().map_err(err)?))
}

/// One folding step found by the segmenter: a transient followed by a stable state in which at least one
/// hinge moved.
///
/// Attributes
/// ----------
/// t_start : float
///     When the transient started (the first hinge passed ``trigger``), s.
/// t_stable : float
///     When the stable window started, s.
/// t_end : float
///     When the step became stable and was emitted (the window's last sample), s;
///     ``t_end - t_stable >= settle``.
/// i_start, i_stable, i_end : int
///     The same three moments as sample indices in the stream (the rows of a batch).
/// targets : (H,) float64, rad
///     Set point of every hinge: its mean over the stable window, as in the paper (the previous set point
///     for a hinge without a reading in the window).
/// moved : (H,) bool
///     Which hinges moved: their set point changed by more than ``trigger``. At least one is True.
/// spread : (H,) float64, rad
///     max - min of each hinge's readings in the stable window (<= 2 band; NaN without a reading).
/// moved_hinges : list of int
///     The indices where ``moved`` is True, ascending.
#[pyclass(module = "origami._core", frozen)]
pub struct Step {
    inner: CoreStep,
}

#[pymethods]
impl Step {
    /// float: transient start, s.
    #[getter]
    fn t_start(&self) -> f64 {
        self.inner.t_start
    }
    /// float: stable window start, s.
    #[getter]
    fn t_stable(&self) -> f64 {
        self.inner.t_stable
    }
    /// float: stable window end, when the step was emitted, s.
    #[getter]
    fn t_end(&self) -> f64 {
        self.inner.t_end
    }
    /// int: sample index of the transient's start.
    #[getter]
    fn i_start(&self) -> usize {
        self.inner.i_start
    }
    /// int: sample index of the stable window's first sample.
    #[getter]
    fn i_stable(&self) -> usize {
        self.inner.i_stable
    }
    /// int: sample index of the stable window's last sample, where the step was emitted.
    #[getter]
    fn i_end(&self) -> usize {
        self.inner.i_end
    }
    /// (H,) float64, rad: the set point of every hinge (a new array on each access).
    #[getter]
    fn targets<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.targets)
    }
    /// (H,) bool: which hinges moved.
    #[getter]
    fn moved<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        PyArray1::from_slice(py, &self.inner.moved)
    }
    /// (H,) float64, rad: max - min of each hinge's readings in the stable window.
    #[getter]
    fn spread<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.spread)
    }
    /// list of int: the hinges that moved, ascending.
    #[getter]
    fn moved_hinges(&self) -> Vec<usize> {
        (0..self.inner.moved.len())
            .filter(|&j| self.inner.moved[j])
            .collect()
    }
    /// int: number of hinges H.
    #[getter]
    fn n_hinges(&self) -> usize {
        self.inner.targets.len()
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<Step>()
            .is_ok_and(|o| same_bits(&self.inner, &o.get().inner))
    }

    fn __repr__(&self) -> String {
        let s = &self.inner;
        let deg: Vec<String> = s
            .targets
            .iter()
            .map(|x| format!("{:.1}", x.to_degrees()))
            .collect();
        format!(
            "Step(t {:.3}-{:.3} s, moved {:?}, targets [{}] deg)",
            s.t_start,
            s.t_end,
            self.moved_hinges(),
            deg.join(", ")
        )
    }
}

/// Equality bit for bit, so NaN targets of unread hinges compare equal to themselves.
fn same_bits(a: &CoreStep, b: &CoreStep) -> bool {
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    (a.i_start, a.i_stable, a.i_end) == (b.i_start, b.i_stable, b.i_end)
        && [a.t_start, a.t_stable, a.t_end].map(f64::to_bits)
            == [b.t_start, b.t_stable, b.t_end].map(f64::to_bits)
        && bits(&a.targets) == bits(&b.targets)
        && bits(&a.spread) == bits(&b.spread)
        && a.moved == b.moved
}

fn to_py_steps(py: Python<'_>, steps: Vec<CoreStep>) -> PyResult<Vec<Py<Step>>> {
    steps
        .into_iter()
        .map(|inner| Py::new(py, Step { inner }))
        .collect()
}

/// Segments a folding demonstration into folding steps (paper section 3.2.2, Fig. 7 and 13).
///
/// A transient starts when any hinge leaves its held angle by more than ``trigger``; the state is stable
/// again once every hinge has stayed within ``+- band`` for ``settle`` seconds. A transient followed by a
/// stable state in which a hinge moved (its mean changed by more than ``trigger``) is one step. The first
/// stable state is the starting pose, not a step. Exactly ``Segmenter(H, ...).push_batch(times, angles)``;
/// see ``docs/segmenter.md``. The GIL is released while segmenting.
///
/// Parameters
/// ----------
/// times : (T,) float64, s
///     Sample times, non-decreasing, possibly irregular. A gap longer than ``settle`` is never stable time.
/// angles : (T, H) float64, rad
///     Hinge angles; NaN marks a dropped reading, which is ignored.
/// trigger : float, optional
///     rad, > 0. Default: the preset's.
/// band : float, optional
///     Half-width of the error band, rad, > 0. Default: the preset's.
/// settle : float, optional
///     Settling time, s, > 0. Default: the preset's.
/// preset : str or None, default "expert"
///     ``"expert"`` or ``"novice"`` (see ``SEGMENT_PRESETS``); None requires all three settings.
///
/// Returns
/// -------
/// list of Step, in time order.
///
/// Raises
/// ------
/// SegmentError
///     For a bad setting (``setting`` names it), shapes that do not match, a NaN or decreasing time, or an
///     infinite angle (``sample`` and ``hinge`` name it).
#[pyfunction]
#[pyo3(
    signature = (times, angles, *, trigger=None, band=None, settle=None, preset=Some("expert")),
    text_signature = "(times, angles, *, trigger=None, band=None, settle=None, preset='expert')"
)]
fn segment<'py>(
    py: Python<'py>,
    times: &Bound<'py, PyAny>,
    angles: &Bound<'py, PyAny>,
    trigger: Option<f64>,
    band: Option<f64>,
    settle: Option<f64>,
    preset: Option<&str>,
) -> PyResult<Vec<Py<Step>>> {
    let s = settings(preset, trigger, band, settle)?;
    let (t, a, h) = inputs(times, angles, None)?;
    let (ts, as_) = slices(&t, &a)?;
    let steps =
        without_gil(py, false, || origami_core::segment::segment(ts, as_, h, s)).map_err(ToPyErr::to_py)?;
    to_py_steps(py, steps)
}

/// The streaming segmenter: push samples as they arrive, get each step the moment it is stable.
///
/// ``push_batch`` is exactly ``push`` on each sample in turn, so batch and streaming give identical steps.
/// One object may be shared between threads.
///
/// Parameters
/// ----------
/// n_hinges : int
///     Number of hinges H, >= 1.
/// trigger : float, optional
///     rad, > 0: a hinge leaving its held angle by more than this starts a transient; a set point that
///     changes by more than this is a moved hinge. Default: the preset's.
/// band : float, optional
///     rad, > 0: the error band's half-width; a window is stable when every hinge spans at most
///     ``2 band``. Default: the preset's.
/// settle : float, optional
///     s, > 0: how long every hinge must stay in the band. Default: the preset's.
/// preset : str or None, default "expert"
///     ``"expert"`` or ``"novice"`` (see ``SEGMENT_PRESETS``); None requires all three settings.
///
/// Raises
/// ------
/// SegmentError
///     If a setting is out of range; ``setting`` names it.
#[pyclass(module = "origami._core", frozen)]
pub struct Segmenter {
    inner: Mutex<CoreSegmenter>,
    n_hinges: usize,
    settings: SegmentSettings,
}

fn poisoned() -> PyErr {
    PyRuntimeError::new_err("the segmenter's state is unusable: an earlier call panicked; call reset()")
}

impl Segmenter {
    /// Runs `f` on the core segmenter with the GIL released.
    fn with<T: Send>(&self, py: Python<'_>, f: impl FnOnce(&mut CoreSegmenter) -> T + Send) -> PyResult<T> {
        without_gil(py, false, || self.inner.lock().ok().map(|mut s| f(&mut s))).ok_or_else(poisoned)
    }
}

#[pymethods]
impl Segmenter {
    #[new]
    #[pyo3(
        signature = (n_hinges, *, trigger=None, band=None, settle=None, preset=Some("expert")),
        text_signature = "(n_hinges, *, trigger=None, band=None, settle=None, preset='expert')"
    )]
    fn new(
        n_hinges: i64,
        trigger: Option<f64>,
        band: Option<f64>,
        settle: Option<f64>,
        preset: Option<&str>,
    ) -> PyResult<Self> {
        let s = settings(preset, trigger, band, settle)?;
        let h = usize::try_from(n_hinges).map_err(|_| {
            CoreSegmentError::InvalidSetting {
                setting: "n_hinges",
                value: n_hinges as f64,
                reason: "a segmenter needs at least 1 hinge",
            }
            .to_py()
        })?;
        let core = CoreSegmenter::new(h, s).map_err(ToPyErr::to_py)?;
        Ok(Segmenter {
            inner: Mutex::new(core),
            n_hinges: h,
            settings: s,
        })
    }

    /// int: number of hinges H.
    #[getter]
    fn n_hinges(&self) -> usize {
        self.n_hinges
    }
    /// float: trigger angle, rad.
    #[getter]
    fn trigger(&self) -> f64 {
        self.settings.trigger
    }
    /// float: error band half-width, rad.
    #[getter]
    fn band(&self) -> f64 {
        self.settings.band
    }
    /// float: settling time, s.
    #[getter]
    fn settle(&self) -> f64 {
        self.settings.settle_s
    }
    /// str: ``"start"`` (waiting for the starting pose), ``"stable"`` or ``"transient"``.
    #[getter]
    fn phase(&self, py: Python<'_>) -> PyResult<&'static str> {
        self.with(py, |s| s.phase().name())
    }
    /// int: samples pushed since construction or ``reset``.
    #[getter]
    fn samples(&self, py: Python<'_>) -> PyResult<usize> {
        self.with(py, |s| s.samples())
    }
    /// (H,) float64, rad: current set points, the last step's targets (the starting pose before any step;
    /// NaN before that).
    #[getter]
    fn set_point<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let v = self.with(py, |s| s.set_point().to_vec())?;
        Ok(PyArray1::from_vec(py, v))
    }
    /// (H,) float64 or None, rad: the starting pose (mean of the first stable window), once known.
    #[getter]
    fn initial<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray1<f64>>>> {
        let v = self.with(py, |s| s.initial().map(<[f64]>::to_vec))?;
        Ok(v.map(|v| PyArray1::from_vec(py, v)))
    }

    /// Processes one sample and returns the step that became stable at it, if any.
    ///
    /// Parameters
    /// ----------
    /// t : float
    ///     Its time, s: finite and not before the previous sample's.
    /// angles : (H,) float64, rad
    ///     NaN for a dropped reading.
    ///
    /// Returns
    /// -------
    /// Step or None
    ///
    /// Raises
    /// ------
    /// SegmentError
    ///     For a wrong shape, a bad time or an infinite angle (``sample`` is the stream index); the
    ///     segmenter is then unchanged.
    fn push<'py>(&self, py: Python<'py>, t: f64, angles: &Bound<'py, PyAny>) -> PyResult<Option<Py<Step>>> {
        let a = f64_array(angles, "angles")?;
        if a.shape() != [self.n_hinges] {
            return Err(shape_error(format!(
                "angles has shape {}; expected ({},): one angle per hinge",
                shape_text(a.shape()),
                self.n_hinges
            )));
        }
        let row = a.as_slice().map_err(|e| shape_error(e.to_string()))?;
        let step = self.with(py, |s| s.push(t, row))?.map_err(ToPyErr::to_py)?;
        step.map(|inner| Py::new(py, Step { inner })).transpose()
    }

    /// Processes T samples, continuing the stream: exactly ``push`` on each in turn. The GIL is released.
    ///
    /// Parameters
    /// ----------
    /// times : (T,) float64, s
    /// angles : (T, H) float64, rad
    ///
    /// Returns
    /// -------
    /// list of Step, those that became stable in this batch, in order.
    ///
    /// Raises
    /// ------
    /// SegmentError
    ///     As ``push``; every sample is checked first, so on error the segmenter is unchanged and
    ///     ``sample`` is the row index in this batch.
    fn push_batch<'py>(
        &self,
        py: Python<'py>,
        times: &Bound<'py, PyAny>,
        angles: &Bound<'py, PyAny>,
    ) -> PyResult<Vec<Py<Step>>> {
        let (t, a, _) = inputs(times, angles, Some(self.n_hinges))?;
        let (ts, as_) = slices(&t, &a)?;
        let steps = self
            .with(py, |s| s.push_batch(ts, as_))?
            .map_err(ToPyErr::to_py)?;
        to_py_steps(py, steps)
    }

    /// Forgets everything: the next sample starts a new demonstration (and a new starting pose).
    fn reset(&self, py: Python<'_>) {
        without_gil(py, false, || {
            self.inner.lock().unwrap_or_else(PoisonError::into_inner).reset();
            self.inner.clear_poison();
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "Segmenter(n_hinges={}, trigger={:.4} rad ({:.2} deg), band={:.4} rad ({:.2} deg), settle={} s)",
            self.n_hinges,
            self.settings.trigger,
            self.settings.trigger.to_degrees(),
            self.settings.band,
            self.settings.band.to_degrees(),
            self.settings.settle_s
        )
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Step>()?;
    m.add_class::<Segmenter>()?;
    m.add_function(wrap_pyfunction!(segment, m)?)?;
    let presets = PyDict::new(m.py());
    for p in PRESETS {
        let d = PyDict::new(m.py());
        d.set_item("trigger", p.settings.trigger)?;
        d.set_item("band", p.settings.band)?;
        d.set_item("settle", p.settings.settle_s)?;
        presets.set_item(p.name, d)?;
    }
    m.add("SEGMENT_PRESETS", presets)?;
    Ok(())
}
