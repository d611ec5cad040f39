//! Bindings of the pattern domain: `Pattern`.

use std::ffi::CString;
use std::sync::Arc;

use numpy::{PyArray1, PyArray2, PyArrayMethods};
use origami_core::pattern::{ParseOptions, Pattern as CorePattern};
use pyo3::prelude::*;

use crate::errors::{PatternWarning, ToPyErr};
use crate::json::{to_python, to_value};

/// A validated crease pattern read from FOLD: vertices, faces, edges, tiles, hinges and the `origami:`
/// hardware fields. Coordinates are metres (the file's `frame_unit` converted); angles are radians.
///
/// Build one with `origami.load_pattern(path)` or `Pattern.from_fold(dict)`.
#[pyclass(module = "origami._core", frozen)]
pub struct Pattern {
    pub inner: Arc<CorePattern>,
}

fn nan_or(x: Option<f64>) -> f64 {
    x.unwrap_or(f64::NAN)
}

fn channel_or_minus_one(c: Option<u32>) -> i64 {
    c.map_or(-1, i64::from)
}

fn pairs<'py>(py: Python<'py>, rows: impl ExactSizeIterator<Item = [usize; 2]>) -> Bound<'py, PyArray2<i64>> {
    let n = rows.len();
    let flat: Vec<i64> = rows.flat_map(|[a, b]| [a as i64, b as i64]).collect();
    PyArray1::from_vec(py, flat)
        .reshape([n, 2])
        .expect("2 values per row")
}

#[pymethods]
impl Pattern {
    /// Reads a pattern from a FOLD dict (as `json.load` gives it).
    ///
    /// Parameters
    /// ----------
    /// fold : dict
    ///     FOLD 1.1/1.2 data.
    /// frame : int, default 0
    ///     Frame to read: 0 is the top level, k is ``file_frames[k - 1]`` (``frame_inherit`` resolved).
    /// strict : bool, default False
    ///     Raise instead of warning when a fold angle's sign contradicts its M/V/F assignment.
    ///
    /// Raises
    /// ------
    /// PatternError
    ///     Naming the offending vertex, edge, face or frame and the reason.
    #[staticmethod]
    #[pyo3(signature = (fold, *, frame=0, strict=false))]
    fn from_fold(py: Python<'_>, fold: &Bound<'_, PyAny>, frame: usize, strict: bool) -> PyResult<Self> {
        let value = to_value(fold, "fold")?;
        let options = ParseOptions { frame, strict };
        let inner = py
            .detach(|| CorePattern::from_fold_value(value, &options))
            .map_err(ToPyErr::to_py)?;
        for warning in inner.warnings() {
            let message = CString::new(warning.replace('\0', " ")).unwrap_or_default();
            PyErr::warn(py, &py.get_type::<PatternWarning>(), &message, 1)?;
        }
        Ok(Pattern {
            inner: Arc::new(inner),
        })
    }

    /// Fold angles measured from this pattern's own coordinates, for folded forms (no tree, no flatness
    /// needed). At exactly +/-pi the sign follows the assignment.
    ///
    /// Returns
    /// -------
    /// (H,) float64, rad in [-pi, pi]
    fn measured_fold_angles<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, origami_core::kinematics::measured_fold_angles(&self.inner))
    }

    /// The FOLD dict of this pattern, with every key it did not interpret unchanged.
    fn to_fold<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_python(py, &self.inner.to_fold())
    }

    /// Number of vertices, V.
    #[getter]
    fn n_vertices(&self) -> usize {
        self.inner.n_vertices()
    }
    /// Number of faces, F.
    #[getter]
    fn n_faces(&self) -> usize {
        self.inner.n_faces()
    }
    /// Number of edges, E (given, or derived from the faces).
    #[getter]
    fn n_edges(&self) -> usize {
        self.inner.n_edges()
    }
    /// Number of rigid tiles (faces welded by J edges are one tile).
    #[getter]
    fn n_tiles(&self) -> usize {
        self.inner.n_tiles()
    }
    /// Number of hinges, H.
    #[getter]
    fn n_hinges(&self) -> usize {
        self.inner.n_hinges()
    }
    /// (V, 3) float64, metres: the flat coordinates (2D input has z = 0).
    #[getter]
    fn vertices<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let flat: Vec<f64> = self
            .inner
            .vertices()
            .iter()
            .flat_map(|p| [p.x, p.y, p.z])
            .collect();
        PyArray1::from_vec(py, flat)
            .reshape([self.inner.n_vertices(), 3])
            .expect("3 per vertex")
    }
    /// list[list[int]]: each face's vertices in the file's (counter-clockwise) order.
    #[getter]
    fn faces(&self) -> Vec<Vec<usize>> {
        self.inner.faces().to_vec()
    }
    /// (E, 2) int64: each edge's two vertices.
    #[getter]
    fn edges<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<i64>> {
        pairs(py, self.inner.edges().iter().copied())
    }
    /// list[str]: each edge's FOLD assignment letter.
    #[getter]
    fn edges_assignment(&self) -> Vec<&'static str> {
        self.inner.assignments().iter().map(|a| a.letter()).collect()
    }
    /// (E,) float64, rad: ``edges_foldAngle``, NaN where null or missing.
    #[getter]
    fn edges_fold_angle<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(
            py,
            self.inner.edge_fold_angles().iter().map(|a| nan_or(*a)).collect(),
        )
    }
    /// (F,) int64: the tile of each face.
    #[getter]
    fn face_tiles<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        PyArray1::from_vec(py, self.inner.face_tiles().iter().map(|&t| t as i64).collect())
    }
    /// list[list[int]]: the faces of each tile, ascending.
    #[getter]
    fn tile_faces(&self) -> Vec<Vec<usize>> {
        self.inner.tile_faces().to_vec()
    }
    /// (H,) int64: the FOLD edge index of each hinge.
    #[getter]
    fn hinge_edges<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        PyArray1::from_vec(py, self.inner.hinges().iter().map(|h| h.edge as i64).collect())
    }
    /// (H, 2) int64: the two tiles of each hinge (the tile of the lower face first).
    #[getter]
    fn hinge_tiles<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<i64>> {
        pairs(py, self.inner.hinges().iter().map(|h| h.tiles))
    }
    /// (H, 2) int64: the two faces of each hinge, lower index first.
    #[getter]
    fn hinge_faces<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<i64>> {
        pairs(py, self.inner.hinges().iter().map(|h| h.faces))
    }
    /// (H, 2) int64: each hinge's vertices (u, v) as its first face runs along it; the fold axis is u -> v.
    #[getter]
    fn hinge_axis_vertices<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<i64>> {
        pairs(py, self.inner.hinges().iter().map(|h| h.axis_vertices))
    }
    /// list[str]: each hinge's assignment letter (M, V, F or U).
    #[getter]
    fn hinge_assignment(&self) -> Vec<&'static str> {
        self.inner
            .hinges()
            .iter()
            .map(|h| h.assignment.letter())
            .collect()
    }
    /// (H,) float64, rad: each hinge's ``edges_foldAngle`` (0 where missing).
    #[getter]
    fn hinge_fold_angles<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.hinge_fold_angles())
    }
    /// (H,) int64: sensor channel of each hinge, -1 where none (``edges_origami:sensor``).
    #[getter]
    fn hinge_sensor<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        PyArray1::from_vec(
            py,
            self.inner
                .hinges()
                .iter()
                .map(|h| channel_or_minus_one(h.sensor))
                .collect(),
        )
    }
    /// (H,) int64: actuator (PWM) channel of each hinge, -1 where none (``edges_origami:actuator``).
    #[getter]
    fn hinge_actuator<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        PyArray1::from_vec(
            py,
            self.inner
                .hinges()
                .iter()
                .map(|h| channel_or_minus_one(h.actuator))
                .collect(),
        )
    }
    /// list[str]: "free", "spring" or "actuated" for each hinge (``edges_origami:hinge``).
    #[getter]
    fn hinge_kind(&self) -> Vec<&'static str> {
        self.inner.hinges().iter().map(|h| h.kind.name()).collect()
    }
    /// (H,) float64, N m/rad: hinge stiffness, NaN where not set.
    #[getter]
    fn hinge_stiffness<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(
            py,
            self.inner.hinges().iter().map(|h| nan_or(h.stiffness)).collect(),
        )
    }
    /// (H,) float64, N m s/rad: hinge damping, NaN where not set.
    #[getter]
    fn hinge_damping<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(
            py,
            self.inner.hinges().iter().map(|h| nan_or(h.damping)).collect(),
        )
    }
    /// (H,) float64, rad: hinge rest angle, NaN where not set.
    #[getter]
    fn hinge_rest_angle<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(
            py,
            self.inner.hinges().iter().map(|h| nan_or(h.rest_angle)).collect(),
        )
    }
    /// (H, 2) float64, rad: [min, max] fold-angle limits, NaN where not set.
    #[getter]
    fn hinge_limits<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let h = self.inner.n_hinges();
        let flat: Vec<f64> = self
            .inner
            .hinges()
            .iter()
            .flat_map(|h| h.limits.unwrap_or([f64::NAN, f64::NAN]))
            .collect();
        PyArray1::from_vec(py, flat).reshape([h, 2]).expect("2 per hinge")
    }
    /// (F,) float64, metres: ``faces_origami:thickness``, NaN where not set.
    #[getter]
    fn face_thickness<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(
            py,
            self.inner.face_thickness().iter().map(|x| nan_or(*x)).collect(),
        )
    }
    /// (F,) float64, kg: ``faces_origami:mass``, NaN where not set.
    #[getter]
    fn face_mass<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.face_mass().iter().map(|x| nan_or(*x)).collect())
    }
    /// str: the file's ``frame_unit`` ("unit" when missing).
    #[getter]
    fn unit(&self) -> String {
        self.inner.unit().name.clone()
    }
    /// float: metres per file unit.
    #[getter]
    fn unit_scale_m(&self) -> f64 {
        self.inner.unit().metres
    }
    /// bool: True when the file gave no physical unit (missing or "unit"), so metres were assumed.
    #[getter]
    fn unit_assumed(&self) -> bool {
        self.inner.unit().assumed
    }
    /// bool: True when all vertices lie in one plane (a flat crease pattern, usable by Kinematics).
    #[getter]
    fn is_flat(&self) -> bool {
        self.inner.flat_normal().is_some()
    }
    /// int: the frame this pattern was read from.
    #[getter]
    fn frame(&self) -> usize {
        self.inner.frame()
    }
    /// list[str]: the warnings issued while loading.
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.inner.warnings().to_vec()
    }

    fn __repr__(&self) -> String {
        format!(
            "Pattern({} vertices, {} faces, {} tiles, {} hinges, unit {:?})",
            self.inner.n_vertices(),
            self.inner.n_faces(),
            self.inner.n_tiles(),
            self.inner.n_hinges(),
            self.inner.unit().name
        )
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Pattern>()
}
