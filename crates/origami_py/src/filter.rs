//! Bindings of the filter domain: `MovingAverage`, `OnePole`, `Median`.
//!
//! Each class holds its core filter in a `Mutex`, so one filter object can be shared between threads;
//! the lock is taken with the GIL released.

use std::sync::{Mutex, PoisonError};

use numpy::{PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use origami_core::filter::{
    Filter, FilterError as CoreFilterError, Median as CoreMedian, MovingAverage as CoreMovingAverage,
    OnePole as CoreOnePole,
};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

use crate::errors::ToPyErr;
use crate::utils::{check_out, f64_array, shape_text, without_gil};

/// A count parameter from Python: a negative value is that parameter's `FilterError`.
fn count(parameter: &'static str, value: i64) -> PyResult<usize> {
    usize::try_from(value)
        .map_err(|_| CoreFilterError::invalid(parameter, value, "must be a positive integer").to_py())
}

fn poisoned() -> PyErr {
    PyRuntimeError::new_err("the filter's state is unusable: an earlier call panicked; call reset()")
}

/// Filters `x`, (C,) or (T, C), into `out` or a new array of the same shape.
fn process<'py, F: Filter>(
    py: Python<'py>,
    filter: &Mutex<F>,
    channels: usize,
    x: &Bound<'py, PyAny>,
    out: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let arr = f64_array(x, "x")?;
    let shape = arr.shape().to_vec();
    let frames = match *shape.as_slice() {
        [c] if c == channels => None,
        [t, c] if c == channels => Some(t),
        _ => {
            return Err(PyValueError::new_err(format!(
                "x has shape {}; expected ({channels},) or (T, {channels}): one value per channel",
                shape_text(&shape)
            )))
        }
    };
    let result = match out {
        Some(o) => check_out(o, &shape)?,
        None => PyArrayDyn::<f64>::zeros(py, shape, false),
    };
    let copy: Vec<f64>;
    let (src, mut rw) = match result.try_readwrite() {
        Ok(rw) => (
            arr.as_slice()
                .map_err(|e| PyValueError::new_err(format!("x: {e}")))?,
            rw,
        ),
        // `out` is `x` itself, or overlaps it: filter in place from a copy of the input.
        Err(_) => {
            copy = arr
                .as_slice()
                .map_err(|e| PyValueError::new_err(format!("x: {e}")))?
                .to_vec();
            drop(arr);
            let rw = result
                .try_readwrite()
                .map_err(|e| PyValueError::new_err(format!("out cannot be written: {e}")))?;
            (&copy[..], rw)
        }
    };
    let dst = rw
        .as_slice_mut()
        .map_err(|e| PyValueError::new_err(format!("out: {e}")))?;
    without_gil(py, false, move || {
        let mut f = filter.lock().ok()?;
        Some(match frames {
            None => f.process(src, dst),
            Some(t) => f.process_batch(t, src, dst),
        })
    })
    .ok_or_else(poisoned)?
    .map_err(ToPyErr::to_py)?;
    Ok(result)
}

/// Resets `filter`, and makes it usable again after a panic.
fn reset<F: Filter>(py: Python<'_>, filter: &Mutex<F>) {
    without_gil(py, false, || {
        filter.lock().unwrap_or_else(PoisonError::into_inner).reset();
        filter.clear_poison();
    })
}

/// Streaming per-channel moving average: the mean of the last ``window`` samples of each channel.
///
/// ``y[n] = (x[n] + ... + x[n - W + 1]) / W``. Until ``window`` frames have arrived (since construction
/// or ``reset``), the output is the mean of the frames seen so far, so the first output is the first
/// frame. Group delay ``(W - 1) / 2`` samples; zeros of the response at multiples of ``fs / W``; white
/// noise comes out ``sqrt(W)`` times smaller. O(1) per sample, with a running sum that is recomputed
/// exactly every ``W`` frames, so it does not drift over long streams.
///
/// Parameters
/// ----------
/// channels : int
///     Number of channels C (values per frame), >= 1.
/// window : int
///     Window length W, samples, >= 1.
///
/// Raises
/// ------
/// FilterError
///     If a parameter is out of range; ``parameter`` names it.
#[pyclass(module = "origami._core", frozen)]
pub struct MovingAverage {
    inner: Mutex<CoreMovingAverage>,
    channels: usize,
    window: usize,
    delay_samples: f64,
}

#[pymethods]
impl MovingAverage {
    #[new]
    fn new(channels: i64, window: i64) -> PyResult<Self> {
        let core = CoreMovingAverage::new(count("channels", channels)?, count("window", window)?)
            .map_err(ToPyErr::to_py)?;
        Ok(MovingAverage {
            channels: core.channels(),
            window: core.window(),
            delay_samples: core.delay_samples(),
            inner: Mutex::new(core),
        })
    }

    /// int: number of channels C.
    #[getter]
    fn channels(&self) -> usize {
        self.channels
    }
    /// int: window length W, samples.
    #[getter]
    fn window(&self) -> usize {
        self.window
    }
    /// float: group delay, samples: ``(W - 1) / 2``. Divide by the sample rate for seconds.
    #[getter]
    fn delay_samples(&self) -> f64 {
        self.delay_samples
    }

    /// Filters one frame or a batch of frames, continuing the stream.
    ///
    /// The GIL is released while filtering. A batch gives exactly the output of its frames filtered one
    /// at a time. On error nothing is written and the filter state is unchanged.
    ///
    /// Parameters
    /// ----------
    /// x : (C,) or (T, C) float64
    ///     One frame, or T frames in time order. Read in place when it is a C-contiguous float64 array,
    ///     converted otherwise.
    /// out : (C,) or (T, C) float64 array, optional
    ///     Written in place and returned; it may be ``x`` itself.
    ///
    /// Returns
    /// -------
    /// (C,) or (T, C) float64, the shape of ``x``.
    ///
    /// Raises
    /// ------
    /// FilterError
    ///     If a sample is NaN or infinite; ``channel`` and ``frame`` name it.
    /// ValueError
    ///     If ``x`` is not (C,) or (T, C), or ``out`` does not match it.
    #[pyo3(signature = (x, *, out=None))]
    fn process<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        process(py, &self.inner, self.channels, x, out)
    }

    /// Forgets every past sample: the next frame is treated as the first.
    fn reset(&self, py: Python<'_>) {
        reset(py, &self.inner)
    }

    fn __repr__(&self) -> String {
        format!(
            "MovingAverage(channels={}, window={})",
            self.channels, self.window
        )
    }
}

/// Streaming per-channel one-pole (exponential) low-pass: ``y[n] = y[n-1] + alpha (x[n] - y[n-1])``.
///
/// ``alpha = 1 - exp(-2 pi cutoff_hz / rate_hz)``: an RC low-pass of time constant
/// ``1 / (2 pi cutoff_hz)`` sampled at ``rate_hz``, so a unit step reaches ``1 - (1 - alpha)**n`` after
/// ``n`` samples. The first frame (since construction or ``reset``) initialises the state. Group delay at
/// low frequency ``(1 - alpha) / alpha`` samples; white noise comes out ``sqrt((2 - alpha) / alpha)``
/// times smaller. ``alpha = 2 / (W + 1)`` matches a moving average of W in both delay and noise.
///
/// Parameters
/// ----------
/// channels : int
///     Number of channels C (values per frame), >= 1.
/// cutoff_hz : float
///     Cutoff frequency, Hz, in (0, rate_hz / 2).
/// rate_hz : float
///     Sample (frame) rate, Hz, > 0.
///
/// Raises
/// ------
/// FilterError
///     If a parameter is out of range; ``parameter`` names it.
#[pyclass(module = "origami._core", frozen)]
pub struct OnePole {
    inner: Mutex<CoreOnePole>,
    channels: usize,
    cutoff_hz: f64,
    rate_hz: f64,
    alpha: f64,
    delay_samples: f64,
}

#[pymethods]
impl OnePole {
    #[new]
    fn new(channels: i64, cutoff_hz: f64, rate_hz: f64) -> PyResult<Self> {
        let core =
            CoreOnePole::new(count("channels", channels)?, cutoff_hz, rate_hz).map_err(ToPyErr::to_py)?;
        Ok(OnePole {
            channels: core.channels(),
            cutoff_hz: core.cutoff_hz(),
            rate_hz: core.rate_hz(),
            alpha: core.alpha(),
            delay_samples: core.delay_samples(),
            inner: Mutex::new(core),
        })
    }

    /// int: number of channels C.
    #[getter]
    fn channels(&self) -> usize {
        self.channels
    }
    /// float: cutoff frequency, Hz.
    #[getter]
    fn cutoff_hz(&self) -> f64 {
        self.cutoff_hz
    }
    /// float: sample rate, Hz.
    #[getter]
    fn rate_hz(&self) -> f64 {
        self.rate_hz
    }
    /// float: the smoothing factor ``1 - exp(-2 pi cutoff_hz / rate_hz)``, in (0, 1).
    #[getter]
    fn alpha(&self) -> f64 {
        self.alpha
    }
    /// float: group delay at low frequency, samples: ``(1 - alpha) / alpha``.
    #[getter]
    fn delay_samples(&self) -> f64 {
        self.delay_samples
    }

    /// Filters one frame or a batch of frames, continuing the stream.
    ///
    /// The GIL is released while filtering. A batch gives exactly the output of its frames filtered one
    /// at a time. On error nothing is written and the filter state is unchanged.
    ///
    /// Parameters
    /// ----------
    /// x : (C,) or (T, C) float64
    ///     One frame, or T frames in time order. Read in place when it is a C-contiguous float64 array,
    ///     converted otherwise.
    /// out : (C,) or (T, C) float64 array, optional
    ///     Written in place and returned; it may be ``x`` itself.
    ///
    /// Returns
    /// -------
    /// (C,) or (T, C) float64, the shape of ``x``.
    ///
    /// Raises
    /// ------
    /// FilterError
    ///     If a sample is NaN or infinite; ``channel`` and ``frame`` name it.
    /// ValueError
    ///     If ``x`` is not (C,) or (T, C), or ``out`` does not match it.
    #[pyo3(signature = (x, *, out=None))]
    fn process<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        process(py, &self.inner, self.channels, x, out)
    }

    /// Forgets every past sample: the next frame initialises the state.
    fn reset(&self, py: Python<'_>) {
        reset(py, &self.inner)
    }

    fn __repr__(&self) -> String {
        format!(
            "OnePole(channels={}, cutoff_hz={}, rate_hz={})",
            self.channels, self.cutoff_hz, self.rate_hz
        )
    }
}

/// Streaming per-channel running median of the last ``window`` (odd) samples, for spike removal.
///
/// A run of up to ``(W - 1) / 2`` outliers on a steady signal never reaches the output, and steps pass
/// unsmeared. Until ``window`` frames have arrived (since construction or ``reset``), the output is the
/// median of the frames seen so far (the mean of the middle two when their number is even). Group delay
/// ``(W - 1) / 2`` samples. White Gaussian noise comes out about ``sqrt(2 W / pi)`` times smaller. O(W)
/// per sample (a sorted window per channel), meant for windows up to ~31.
///
/// Parameters
/// ----------
/// channels : int
///     Number of channels C (values per frame), >= 1.
/// window : int
///     Window length W, samples, odd and >= 1.
///
/// Raises
/// ------
/// FilterError
///     If a parameter is out of range (an even window, for one); ``parameter`` names it.
#[pyclass(module = "origami._core", frozen)]
pub struct Median {
    inner: Mutex<CoreMedian>,
    channels: usize,
    window: usize,
    delay_samples: f64,
}

#[pymethods]
impl Median {
    #[new]
    fn new(channels: i64, window: i64) -> PyResult<Self> {
        let core = CoreMedian::new(count("channels", channels)?, count("window", window)?)
            .map_err(ToPyErr::to_py)?;
        Ok(Median {
            channels: core.channels(),
            window: core.window(),
            delay_samples: core.delay_samples(),
            inner: Mutex::new(core),
        })
    }

    /// int: number of channels C.
    #[getter]
    fn channels(&self) -> usize {
        self.channels
    }
    /// int: window length W (odd), samples.
    #[getter]
    fn window(&self) -> usize {
        self.window
    }
    /// float: group delay, samples: ``(W - 1) / 2``.
    #[getter]
    fn delay_samples(&self) -> f64 {
        self.delay_samples
    }

    /// Filters one frame or a batch of frames, continuing the stream.
    ///
    /// The GIL is released while filtering. A batch gives exactly the output of its frames filtered one
    /// at a time. On error nothing is written and the filter state is unchanged.
    ///
    /// Parameters
    /// ----------
    /// x : (C,) or (T, C) float64
    ///     One frame, or T frames in time order. Read in place when it is a C-contiguous float64 array,
    ///     converted otherwise.
    /// out : (C,) or (T, C) float64 array, optional
    ///     Written in place and returned; it may be ``x`` itself.
    ///
    /// Returns
    /// -------
    /// (C,) or (T, C) float64, the shape of ``x``.
    ///
    /// Raises
    /// ------
    /// FilterError
    ///     If a sample is NaN or infinite; ``channel`` and ``frame`` name it.
    /// ValueError
    ///     If ``x`` is not (C,) or (T, C), or ``out`` does not match it.
    #[pyo3(signature = (x, *, out=None))]
    fn process<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        process(py, &self.inner, self.channels, x, out)
    }

    /// Forgets every past sample: the next frame is treated as the first.
    fn reset(&self, py: Python<'_>) {
        reset(py, &self.inner)
    }

    fn __repr__(&self) -> String {
        format!("Median(channels={}, window={})", self.channels, self.window)
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<MovingAverage>()?;
    m.add_class::<OnePole>()?;
    m.add_class::<Median>()?;
    Ok(())
}
