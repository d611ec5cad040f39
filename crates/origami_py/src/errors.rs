//! The exception tree under `OrigamiError`, and the one exhaustive mapping from core errors to it.

use origami_core::control::ControlError as CoreControlError;
use origami_core::filter::FilterError as CoreFilterError;
use origami_core::kinematics::KinematicsError as CoreKinematicsError;
use origami_core::pattern::PatternError as CorePatternError;
use origami_core::physics::PhysicsError as CorePhysicsError;
use origami_core::segment::SegmentError as CoreSegmentError;
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyUserWarning, PyValueError};
use pyo3::prelude::*;

create_exception!(
    origami,
    OrigamiError,
    PyException,
    "Base class of every error raised by origami."
);
create_exception!(
    origami,
    PatternError,
    OrigamiError,
    "A pattern (FOLD data) is invalid. `element` ('vertex', 'edge', 'face', 'frame' or None) and `index` name the offending element."
);
create_exception!(
    origami,
    KinematicsError,
    OrigamiError,
    "A pattern cannot be used for kinematics (for example, it is not flat)."
);
create_exception!(
    origami,
    FilterError,
    OrigamiError,
    "A filter cannot be built with these parameters, or was given a NaN or infinite sample. `parameter` names the bad constructor argument; `channel` and `frame` the bad sample (each None when it does not apply)."
);
create_exception!(
    origami,
    PhysicsError,
    OrigamiError,
    "A simulation diverged (NaN or blow-up; the message names the time and tile), or a pattern's tiles cannot be made into colliders."
);
create_exception!(
    origami,
    SegmentError,
    OrigamiError,
    "The segmenter was given bad settings or bad input. `setting` names the bad setting; `sample` (the row, or the stream index for `push`) and `hinge` the bad input (each None when it does not apply)."
);
create_exception!(
    origami,
    ControlError,
    OrigamiError,
    "A controller or actuator model was given a bad setting or a non-finite sample. `setting` names the bad setting and `hinge` the bad sample's hinge (each None when it does not apply)."
);
create_exception!(
    origami,
    OrigamiWarning,
    PyUserWarning,
    "Base class of every warning issued by origami."
);
create_exception!(
    origami,
    PatternWarning,
    OrigamiWarning,
    "A pattern loads, but something in it looks wrong (for example fold-angle signs that contradict M/V)."
);

/// Converts a core error into the Python exception that represents it.
pub trait ToPyErr {
    /// The Python exception.
    fn to_py(self) -> PyErr;
}

impl ToPyErr for CorePatternError {
    fn to_py(self) -> PyErr {
        let element = self.element();
        let err = PatternError::new_err(self.to_string());
        Python::attach(|py| {
            let value = err.value(py);
            // Attributes are a convenience: failing to set them must not hide the error itself.
            let _ = value.setattr("element", element.map(|e| e.0));
            let _ = value.setattr("index", element.map(|e| e.1));
        });
        err
    }
}

impl ToPyErr for CoreKinematicsError {
    fn to_py(self) -> PyErr {
        match self {
            CoreKinematicsError::NotFlat { .. } => KinematicsError::new_err(self.to_string()),
            CoreKinematicsError::RootOutOfRange { .. }
            | CoreKinematicsError::Length { .. }
            | CoreKinematicsError::NonFinite { .. } => PyValueError::new_err(self.to_string()),
        }
    }
}

impl ToPyErr for CoreFilterError {
    fn to_py(self) -> PyErr {
        let (parameter, channel, frame) = match &self {
            CoreFilterError::InvalidParameter { parameter, .. } => (Some(*parameter), None, None),
            CoreFilterError::NonFinite { channel, frame, .. } => (None, Some(*channel), *frame),
            CoreFilterError::Length { .. } => return PyValueError::new_err(self.to_string()),
        };
        let err = FilterError::new_err(self.to_string());
        Python::attach(|py| {
            let value = err.value(py);
            // Attributes are a convenience: failing to set them must not hide the error itself.
            let _ = value.setattr("parameter", parameter);
            let _ = value.setattr("channel", channel);
            let _ = value.setattr("frame", frame);
        });
        err
    }
}

impl ToPyErr for CorePhysicsError {
    fn to_py(self) -> PyErr {
        match self {
            CorePhysicsError::Kinematics(e) => e.to_py(),
            CorePhysicsError::Diverged { .. } | CorePhysicsError::Geometry { .. } => {
                PhysicsError::new_err(self.to_string())
            }
            CorePhysicsError::Setting { .. }
            | CorePhysicsError::Length { .. }
            | CorePhysicsError::NonFinite { .. }
            | CorePhysicsError::Tile { .. }
            | CorePhysicsError::Fingertip(_) => PyValueError::new_err(self.to_string()),
        }
    }
}

impl ToPyErr for CoreSegmentError {
    fn to_py(self) -> PyErr {
        let (setting, sample, hinge) = match &self {
            CoreSegmentError::InvalidSetting { setting, .. } => (Some(*setting), None, None),
            CoreSegmentError::UnknownPreset { .. } => (Some("preset"), None, None),
            CoreSegmentError::Length { .. } => return PyValueError::new_err(self.to_string()),
            CoreSegmentError::TimeNotFinite { sample, .. }
            | CoreSegmentError::TimeBackwards { sample, .. } => (None, Some(*sample), None),
            CoreSegmentError::AngleInfinite { sample, hinge, .. } => (None, Some(*sample), Some(*hinge)),
        };
        segment_error(self.to_string(), setting, sample, hinge)
    }
}

impl ToPyErr for CoreControlError {
    fn to_py(self) -> PyErr {
        let (setting, hinge) = match &self {
            CoreControlError::InvalidSetting { setting, .. } => (Some(*setting), None),
            CoreControlError::NonFinite { hinge, .. } => (None, Some(*hinge)),
            CoreControlError::Length { .. } => return PyValueError::new_err(self.to_string()),
        };
        let err = ControlError::new_err(self.to_string());
        Python::attach(|py| {
            let value = err.value(py);
            // Attributes are a convenience: failing to set them must not hide the error itself.
            let _ = value.setattr("setting", setting);
            let _ = value.setattr("hinge", hinge);
        });
        err
    }
}

/// A `SegmentError` with its `setting`, `sample` and `hinge` attributes (None where they do not apply).
pub fn segment_error(
    message: String,
    setting: Option<&str>,
    sample: Option<usize>,
    hinge: Option<usize>,
) -> PyErr {
    let err = SegmentError::new_err(message);
    Python::attach(|py| {
        let value = err.value(py);
        // Attributes are a convenience: failing to set them must not hide the error itself.
        let _ = value.setattr("setting", setting);
        let _ = value.setattr("sample", sample);
        let _ = value.setattr("hinge", hinge);
    });
    err
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("OrigamiError", py.get_type::<OrigamiError>())?;
    m.add("PatternError", py.get_type::<PatternError>())?;
    m.add("KinematicsError", py.get_type::<KinematicsError>())?;
    m.add("FilterError", py.get_type::<FilterError>())?;
    m.add("PhysicsError", py.get_type::<PhysicsError>())?;
    m.add("SegmentError", py.get_type::<SegmentError>())?;
    m.add("ControlError", py.get_type::<ControlError>())?;
    m.add("OrigamiWarning", py.get_type::<OrigamiWarning>())?;
    m.add("PatternWarning", py.get_type::<PatternWarning>())?;
    Ok(())
}
