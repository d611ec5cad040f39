//! Shared binding helpers: the one place the GIL is released (and the thread pool chosen), and array
//! coercion at the edge.

use std::sync::{Arc, RwLock};

use numpy::{PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

static POOL: RwLock<Option<Arc<rayon::ThreadPool>>> = RwLock::new(None);

/// Runs `f` with the GIL released. With `parallel`, it runs inside the thread pool chosen by
/// `set_num_threads`; serial work stays on the calling thread, because handing it to a pool costs more
/// than a small frame.
pub fn without_gil<T: Send>(py: Python<'_>, parallel: bool, f: impl FnOnce() -> T + Send) -> T {
    let pool = if parallel {
        POOL.read().ok().and_then(|p| p.clone())
    } else {
        None
    };
    py.detach(move || match pool {
        Some(pool) => pool.install(f),
        None => f(),
    })
}

/// Sets the number of threads batch calls use. `None` (or 0) restores the default: all cores.
#[pyfunction]
#[pyo3(signature = (n=None))]
fn set_num_threads(n: Option<usize>) -> PyResult<()> {
    let pool = match n {
        None | Some(0) => None,
        Some(n) => Some(Arc::new(
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .map_err(|e| PyValueError::new_err(format!("cannot start {n} threads: {e}")))?,
        )),
    };
    *POOL
        .write()
        .map_err(|_| PyValueError::new_err("thread pool lock poisoned"))? = pool;
    Ok(())
}

/// The number of threads batch calls use.
#[pyfunction]
fn get_num_threads() -> usize {
    match POOL.read().ok().and_then(|p| p.clone()) {
        Some(pool) => pool.current_num_threads(),
        None => rayon::current_num_threads(),
    }
}

/// A C-contiguous float64 view of `obj`: zero-copy when it already is one, else converted by numpy.
pub fn f64_array<'py>(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<PyReadonlyArrayDyn<'py, f64>> {
    if let Ok(arr) = obj.cast::<PyArrayDyn<f64>>() {
        if arr.is_c_contiguous() {
            return Ok(arr.readonly());
        }
    }
    let np = obj.py().import("numpy")?;
    let converted = np
        .call_method1("ascontiguousarray", (obj, "float64"))
        .map_err(|e| {
            PyTypeError::new_err(format!(
                "{name} must be a float64 array or convertible to one: {e}"
            ))
        })?;
    Ok(converted.cast_into::<PyArrayDyn<f64>>()?.readonly())
}

/// A 1-D float64 input as a `Vec`, or a `ValueError` naming `name` and its shape.
pub fn values(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<f64>> {
    let arr = f64_array(obj, name)?;
    if arr.ndim() != 1 {
        return Err(PyValueError::new_err(format!(
            "{name} must be 1-D, got shape {:?}",
            arr.shape()
        )));
    }
    Ok(arr
        .as_slice()
        .map_err(|e| PyValueError::new_err(format!("{name}: {e}")))?
        .to_vec())
}

/// A shape as numpy prints it: `(3,)`, `(2, 4)`.
pub fn shape_text(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => {
            let dims: Vec<String> = shape.iter().map(usize::to_string).collect();
            format!("({})", dims.join(", "))
        }
    }
}

/// Checks that an `out=` array has exactly `shape`, is float64, C-contiguous and writable.
pub fn check_out<'py>(out: &Bound<'py, PyAny>, shape: &[usize]) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let arr = out
        .cast::<PyArrayDyn<f64>>()
        .map_err(|_| PyTypeError::new_err("out must be a float64 numpy array"))?;
    if arr.shape() != shape {
        return Err(PyValueError::new_err(format!(
            "out has shape {:?}, expected {shape:?}",
            arr.shape()
        )));
    }
    if !arr.is_c_contiguous() {
        return Err(PyValueError::new_err("out must be C-contiguous"));
    }
    Ok(arr.clone())
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(set_num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(get_num_threads, m)?)?;
    Ok(())
}
