//! Bindings of the kinematics domain: `Kinematics`.

use std::sync::{Arc, Mutex};

use numpy::{PyArray1, PyArray2, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use origami_core::kinematics::{
    Kinematics as CoreKinematics, KinematicsError, ReconstructOptions, ReconstructReport, Scratch,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::errors::ToPyErr;
use crate::pattern::Pattern;
use crate::utils::{check_out, f64_array, without_gil};

type Single = fn(&CoreKinematics, &[f64], &mut [f64], &mut Scratch) -> Result<(), KinematicsError>;
type Batch = fn(&CoreKinematics, usize, &[f64], &mut [f64]) -> Result<(), KinematicsError>;

/// Tile-chain kinematics of a flat pattern (paper section 3.1), over a BFS spanning tree of its tiles.
///
/// The root tile stays where the flat pattern has it; each other tile is placed by the chain of hinge
/// rotations from it. Every other connected component is rooted at its lowest tile. All batch calls
/// release the GIL and run on all cores (see ``origami.set_num_threads``).
///
/// Parameters
/// ----------
/// pattern : Pattern
///     A flat crease pattern.
/// root : int, default 0
///     The reference tile.
#[pyclass(module = "origami._core", frozen)]
pub struct Kinematics {
    inner: Arc<CoreKinematics>,
    pattern: Py<Pattern>,
    root: usize,
    scratch: Mutex<Scratch>,
}

impl Kinematics {
    /// Runs one frame or a batch. `row` is the shape of one input frame, `out_row` of one output frame.
    #[allow(clippy::too_many_arguments)]
    fn run<'py>(
        &self,
        py: Python<'py>,
        input: &Bound<'py, PyAny>,
        name: &str,
        row: &[usize],
        out_row: &[usize],
        out: Option<&Bound<'py, PyAny>>,
        single: Single,
        batch: Batch,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let arr = f64_array(input, name)?;
        let shape = arr.shape().to_vec();
        let frames = if shape == row {
            None
        } else if shape.len() == row.len() + 1 && shape[1..] == *row {
            Some(shape[0])
        } else {
            let want: Vec<String> = row.iter().map(usize::to_string).collect();
            return Err(PyValueError::new_err(format!(
                "{name} has shape {shape:?}; expected ({0}) or (T, {0})",
                want.join(", ")
            )));
        };
        let out_shape: Vec<usize> = frames.into_iter().chain(out_row.iter().copied()).collect();
        let result = match out {
            Some(o) => check_out(o, &out_shape)?,
            None => PyArrayDyn::<f64>::zeros(py, out_shape, false),
        };
        {
            let src = arr
                .as_slice()
                .map_err(|e| PyValueError::new_err(format!("{name}: {e}")))?;
            let mut rw = result.try_readwrite().map_err(|e| {
                PyValueError::new_err(format!("out cannot be written (is it the input?): {e}"))
            })?;
            let dst = rw
                .as_slice_mut()
                .map_err(|e| PyValueError::new_err(format!("out: {e}")))?;
            let kin = &*self.inner;
            let scratch = &self.scratch;
            without_gil(py, frames.is_some(), move || match frames {
                None => match scratch.try_lock() {
                    Ok(mut s) => single(kin, src, dst, &mut s),
                    // Another thread is using the cached buffers: use fresh ones.
                    Err(_) => single(kin, src, dst, &mut kin.scratch()),
                },
                Some(t) => batch(kin, t, src, dst),
            })
            .map_err(ToPyErr::to_py)?;
        }
        Ok(result)
    }
}

fn ints<'py>(py: Python<'py>, values: impl Iterator<Item = i64>) -> Bound<'py, PyArray1<i64>> {
    PyArray1::from_vec(py, values.collect())
}

fn opt(x: Option<usize>) -> i64 {
    x.map_or(-1, |v| v as i64)
}

#[pymethods]
impl Kinematics {
    #[new]
    #[pyo3(signature = (pattern, root=0))]
    fn new(py: Python<'_>, pattern: Bound<'_, Pattern>, root: i64) -> PyResult<Self> {
        let core = pattern.get().inner.clone();
        let root = usize::try_from(root).map_err(|_| {
            PyValueError::new_err(format!(
                "root tile {root} is out of range (the pattern has {} tiles)",
                core.n_tiles()
            ))
        })?;
        let inner = py
            .detach(|| CoreKinematics::new(&core, root))
            .map_err(ToPyErr::to_py)?;
        let scratch = Mutex::new(inner.scratch());
        Ok(Kinematics {
            inner: Arc::new(inner),
            pattern: pattern.unbind(),
            root,
            scratch,
        })
    }

    /// Pattern: the pattern this was built from.
    #[getter]
    fn pattern(&self, py: Python<'_>) -> Py<Pattern> {
        self.pattern.clone_ref(py)
    }
    /// int: the reference tile.
    #[getter]
    fn root(&self) -> usize {
        self.root
    }
    /// (C,) int64: one root tile per connected component, the reference tile first.
    #[getter]
    fn roots<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        ints(py, self.inner.roots().iter().map(|&r| r as i64))
    }
    /// (n_tiles - C, 3) int64: the spanning tree's steps (parent, child, hinge) in BFS order.
    #[getter]
    fn tree<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<i64>>> {
        let steps = self.inner.tree();
        let flat: Vec<i64> = steps
            .iter()
            .flat_map(|s| [s.parent as i64, s.child as i64, s.hinge as i64])
            .collect();
        PyArray1::from_vec(py, flat).reshape([steps.len(), 3])
    }
    /// (n_tiles,) int64: the tiles in the order the BFS placed them.
    #[getter]
    fn tile_order<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        ints(py, self.inner.tile_order().iter().map(|&t| t as i64))
    }
    /// (n_tiles,) int64: each tile's parent in the tree, -1 for roots.
    #[getter]
    fn tile_parent<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        ints(py, self.inner.tile_parent().iter().map(|&p| opt(p)))
    }
    /// (n_tiles,) int64: the hinge that places each tile, -1 for roots.
    #[getter]
    fn tile_hinge<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        ints(py, self.inner.tile_hinge().iter().map(|&p| opt(p)))
    }
    /// (L,) int64: the hinges outside the tree, ascending; each closes a loop.
    #[getter]
    fn loop_hinges<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        ints(py, self.inner.loop_hinges().iter().map(|&h| h as i64))
    }
    /// (V,) int64: the tile each vertex's folded position is taken from (nearest the root in BFS order).
    #[getter]
    fn vertex_tiles<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        ints(py, self.inner.vertex_tiles().iter().map(|&t| t as i64))
    }
    /// int: number of hinges, H.
    #[getter]
    fn n_hinges(&self) -> usize {
        self.inner.n_hinges()
    }
    /// int: number of tiles.
    #[getter]
    fn n_tiles(&self) -> usize {
        self.inner.n_tiles()
    }
    /// int: number of vertices, V.
    #[getter]
    fn n_vertices(&self) -> usize {
        self.inner.n_vertices()
    }

    /// Vertex coordinates of the folded pattern.
    ///
    /// Parameters
    /// ----------
    /// angles : (H,) or (T, H) float64, rad
    ///     Fold angles, positive valley.
    /// out : (V, 3) or (T, V, 3) float64 array, optional
    ///     Written in place and returned.
    ///
    /// Returns
    /// -------
    /// (V, 3) or (T, V, 3) float64, metres, in the root tile's (world) frame.
    #[pyo3(signature = (angles, *, out=None))]
    fn fold<'py>(
        &self,
        py: Python<'py>,
        angles: &Bound<'py, PyAny>,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let (h, v) = (self.inner.n_hinges(), self.inner.n_vertices());
        self.run(
            py,
            angles,
            "angles",
            &[h],
            &[v, 3],
            out,
            CoreKinematics::fold_into,
            CoreKinematics::fold_batch,
        )
    }

    /// ``world_from_tile`` poses of the folded pattern.
    ///
    /// Parameters
    /// ----------
    /// angles : (H,) or (T, H) float64, rad
    /// out : (n_tiles, 4, 4) or (T, n_tiles, 4, 4) float64 array, optional
    ///
    /// Returns
    /// -------
    /// (n_tiles, 4, 4) or (T, n_tiles, 4, 4) float64 homogeneous transforms, metres.
    #[pyo3(signature = (angles, *, out=None))]
    fn tile_poses<'py>(
        &self,
        py: Python<'py>,
        angles: &Bound<'py, PyAny>,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        fn single(
            k: &CoreKinematics,
            a: &[f64],
            o: &mut [f64],
            s: &mut Scratch,
        ) -> Result<(), KinematicsError> {
            let _ = s;
            k.tile_poses_batch(1, a, o)
        }
        let (h, n) = (self.inner.n_hinges(), self.inner.n_tiles());
        self.run(
            py,
            angles,
            "angles",
            &[h],
            &[n, 4, 4],
            out,
            single,
            CoreKinematics::tile_poses_batch,
        )
    }

    /// Signed fold angles measured from folded coordinates (the inverse of ``fold``).
    ///
    /// Parameters
    /// ----------
    /// coords : (V, 3) or (T, V, 3) float64, metres
    /// out : (H,) or (T, H) float64 array, optional
    ///
    /// Returns
    /// -------
    /// (H,) or (T, H) float64, rad in [-pi, pi]; at exactly +/-pi the sign follows the assignment.
    #[pyo3(signature = (coords, *, out=None))]
    fn fold_angles<'py>(
        &self,
        py: Python<'py>,
        coords: &Bound<'py, PyAny>,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        fn single(
            k: &CoreKinematics,
            c: &[f64],
            o: &mut [f64],
            _: &mut Scratch,
        ) -> Result<(), KinematicsError> {
            k.fold_angles_into(c, o)
        }
        let (h, v) = (self.inner.n_hinges(), self.inner.n_vertices());
        self.run(
            py,
            coords,
            "coords",
            &[v, 3],
            &[h],
            out,
            single,
            CoreKinematics::fold_angles_batch,
        )
    }

    /// How far fold angles are from a consistent rigid state, for every hinge outside the tree.
    ///
    /// Row l belongs to hinge ``loop_hinges[l]``, joining tiles a and b: the tree places b, and so does
    /// a's pose rotated by the hinge's own angle. Columns 0-2 are the rotation vector (rad, world frame)
    /// between the two placements; columns 3-5 the displacement (m) of the hinge's midpoint between them.
    ///
    /// Parameters
    /// ----------
    /// angles : (H,) or (T, H) float64, rad
    /// out : (L, 6) or (T, L, 6) float64 array, optional
    ///
    /// Returns
    /// -------
    /// (L, 6) or (T, L, 6) float64. Zero on consistent states; L = 0 on tree patterns.
    #[pyo3(signature = (angles, *, out=None))]
    fn closure_residual<'py>(
        &self,
        py: Python<'py>,
        angles: &Bound<'py, PyAny>,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let (h, l) = (self.inner.n_hinges(), self.inner.loop_hinges().len());
        self.run(
            py,
            angles,
            "angles",
            &[h],
            &[l, 6],
            out,
            CoreKinematics::closure_residual_into,
            CoreKinematics::closure_residual_batch,
        )
    }

    /// The consistent fold angles nearest the measured ones: a weighted least-squares projection onto the
    /// loop-closure constraints (Gauss-Newton on ``closure_residual``), which uses the sensors on the
    /// hinges outside the tree instead of ignoring them.
    ///
    /// Parameters
    /// ----------
    /// measured : (H,) or (T, H) float64, rad
    /// weights : (H,) or (T, H) float64, optional
    ///     Trust in each hinge's reading (inverse variance, any scale); 0 leaves a hinge free. Default 1.
    /// initial : (H,) float64, rad, optional
    ///     Warm start for the first frame (default: its measurement). Each later frame of a batch starts
    ///     from the previous frame's result, so streaming frames converge in a couple of iterations.
    /// out : (H,) or (T, H) float64 array, optional
    /// full_output : bool, default False
    ///     Also return a dict with ``residual_before`` and ``residual_after`` (closure residual norms:
    ///     rad, displacements divided by the sheet's size) and ``iterations``, each a float/int or (T,).
    ///
    /// Returns
    /// -------
    /// (H,) or (T, H) float64, rad; or ``(angles, info)`` with ``full_output``.
    #[pyo3(signature = (measured, *, weights=None, initial=None, out=None, full_output=false))]
    fn reconstruct<'py>(
        &self,
        py: Python<'py>,
        measured: &Bound<'py, PyAny>,
        weights: Option<&Bound<'py, PyAny>>,
        initial: Option<&Bound<'py, PyAny>>,
        out: Option<&Bound<'py, PyAny>>,
        full_output: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let h = self.inner.n_hinges();
        let m = f64_array(measured, "measured")?;
        let shape = m.shape().to_vec();
        let frames = match shape.as_slice() {
            [n] if *n == h => None,
            [t, n] if *n == h => Some(*t),
            _ => {
                return Err(PyValueError::new_err(format!(
                    "measured has shape {shape:?}; expected ({h},) or (T, {h})"
                )))
            }
        };
        let w = weights.map(|w| f64_array(w, "weights")).transpose()?;
        if let Some(w) = &w {
            if w.shape() != [h] && w.shape() != shape.as_slice() {
                return Err(PyValueError::new_err(format!(
                    "weights has shape {:?}; expected ({h},) or the shape of measured {shape:?}",
                    w.shape()
                )));
            }
        }
        let init = initial.map(|x| f64_array(x, "initial")).transpose()?;
        if let Some(x) = &init {
            if x.shape() != [h] {
                return Err(PyValueError::new_err(format!(
                    "initial has shape {:?}; expected ({h},)",
                    x.shape()
                )));
            }
        }
        let result = match out {
            Some(o) => check_out(o, &shape)?,
            None => PyArrayDyn::<f64>::zeros(py, shape.clone(), false),
        };
        let reports = {
            let src = m.as_slice()?;
            let w_all = w.as_ref().map(|w| w.as_slice()).transpose()?;
            let init = init.as_ref().map(|x| x.as_slice()).transpose()?;
            let mut rw = result.try_readwrite().map_err(|e| {
                PyValueError::new_err(format!("out cannot be written (is it an input?): {e}"))
            })?;
            let dst = rw.as_slice_mut()?;
            let kin = &*self.inner;
            let per_frame_weights = w_all.is_some_and(|w| w.len() != h);
            without_gil(py, false, move || {
                let options = ReconstructOptions::default();
                let mut reports = Vec::new();
                for t in 0..frames.unwrap_or(1) {
                    let (done, rest) = dst.split_at_mut(t * h);
                    let start = if t == 0 { init } else { Some(&done[(t - 1) * h..]) };
                    let weights = w_all.map(|w| {
                        if per_frame_weights {
                            &w[t * h..(t + 1) * h]
                        } else {
                            w
                        }
                    });
                    let report = kin.reconstruct_into(
                        &src[t * h..(t + 1) * h],
                        weights,
                        start,
                        &mut rest[..h],
                        &options,
                    )?;
                    reports.push(report);
                }
                Ok::<_, KinematicsError>(reports)
            })
            .map_err(ToPyErr::to_py)?
        };
        if !full_output {
            return Ok(result.into_any());
        }
        let info = pyo3::types::PyDict::new(py);
        let column = |f: fn(&ReconstructReport) -> f64| reports.iter().map(f).collect::<Vec<f64>>();
        let before = column(|r| r.residual_before);
        let after = column(|r| r.residual_after);
        let iters: Vec<i64> = reports.iter().map(|r| r.iterations as i64).collect();
        if frames.is_some() {
            info.set_item("residual_before", PyArray1::from_vec(py, before))?;
            info.set_item("residual_after", PyArray1::from_vec(py, after))?;
            info.set_item("iterations", PyArray1::from_vec(py, iters))?;
        } else {
            info.set_item("residual_before", before[0])?;
            info.set_item("residual_after", after[0])?;
            info.set_item("iterations", iters[0])?;
        }
        Ok((result, info).into_pyobject(py)?.into_any())
    }

    fn __repr__(&self) -> String {
        format!(
            "Kinematics(root={}, {} tiles, {} hinges, {} loop hinges)",
            self.root,
            self.inner.n_tiles(),
            self.inner.n_hinges(),
            self.inner.loop_hinges().len()
        )
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Kinematics>()
}
