//! Bindings of the physics domain: `Simulation`.

use std::sync::Mutex;

use numpy::{PyArray1, PyArray2, PyArray3, PyArrayMethods};
use origami_core::physics::{JointMode, Settings, Simulation as CoreSimulation};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::ToPyErr;
use crate::pattern::Pattern;
use crate::utils::{f64_array, values, without_gil};

/// The physics-based virtual robot (paper section 3.2.1) on rapier3d: rigid tiles, revolute hinges,
/// Kapton springs, actuators, air drag, collisions and virtual fingertips, stepped in 1/30 s frames.
///
/// Each tile is a dynamic body whose collider is its polygon extruded by its thickness. The BFS tree of
/// hinges is a reduced-coordinate multibody (it cannot drift) and each loop hinge a velocity-only impulse
/// joint, whose gaps a projection in joint coordinates closes after every substep (sheet16's loops within
/// 0.002 mm at 2 substeps, about 100x real time). With
/// ``joint_mode="auto"`` patterns over 64 tiles use ``"projected"`` joints: after every substep one
/// sparse direct solve applies gravity and the hinge springs and motors, removes the velocity that would
/// open a hinge, holds each fingertip's contact (so a pressed hinge folds and no other), and moves the
/// tiles back onto every hinge constraint. It keeps a 256-tile Miura sheet's
/// loops within about 0.02 mm where plain impulse joints (``"impulse"``) open by millimetres, and runs
/// sheet16 at 150-290x real time (see ``docs/physics.md``). A multibody with no loops in a world where
/// nothing can touch (``tile_contacts=False``, no ground, no fingertip yet) is stepped in its own joint
/// coordinates instead of through rapier, the same model at the same step count, about 4x faster (dual_tetra
/// 38 us a frame); adding a fingertip hands it to rapier from the same state. Hinged tile pairs
/// never collide; every other pair does (``tile_contacts``). By default the root tile is anchored where
/// the flat pattern has it, gravity is on (-z, 9.81 m/s^2), there is no ground, and every hinge starts at
/// the pattern's ``edges_foldAngle``.
///
/// Every setting is keyword-only, SI, angles in rad:
///
/// - ``root`` (0), ``anchors`` (``[root]``): the tree root and the tiles welded to the world;
/// - ``gravity`` ((3,) m/s^2, default ``(0, 0, -9.81)``), ``ground_z_m`` (None: no ground plane);
/// - ``frame_dt_s`` (1/30), ``substeps`` and ``solver_iterations`` (None: 1 and 4 with projected joints,
///   2 and 2 for a multibody with loops, 2 and 8 for one without, 8 and 8 for impulse joints; hard
///   fingertip pokes want 12 iterations), ``joint_mode``
///   (``"auto"``, ``"multibody"``, ``"impulse"`` or ``"projected"``), ``contact_frequency_hz`` (120:
///   stiff contacts, so a fingertip pressing a thin tile does not sink into it);
/// - ``thickness_m`` (1.5e-3) and ``density_kg_m3`` (1900) where the pattern gives no thickness or mass;
///   ``contact_inset_m`` (1.5e-3): colliders are inset from hinge edges by this hinge gap;
///   ``seam_angle_rad`` (pi/3): unhinged edges are knife-edged so that seams down to this interior dihedral
///   angle close, and a closed seam stops a tile folding past it;
///   ``tile_contacts`` (True), ``tile_friction`` (0.3);
/// - air drag ``drag_n_s2_per_m2`` (0.05, ``F = -D |v| v``), ``angular_drag_n_m_s2`` (2e-7); the paper's
///   stop-on-release drag: ``stop_on_release`` (False), ``release_delay_s`` (0.05),
///   ``release_rate_per_s`` (40);
/// - actuated hinges' motors: ``actuator_stiffness_n_m_per_rad`` (0.05), ``actuator_damping_n_m_s_per_rad``
///   (5e-4), ``actuator_max_torque_n_m`` (0.05); hinges without pattern values:
///   ``spring_stiffness_n_m_per_rad`` (1e-4, spring hinges), ``hinge_damping_n_m_s_per_rad`` (1e-6);
/// - fingertips: ``fingertip_friction`` (0.8), ``fingertip_mass_kg`` (0.005, the ``M`` of the paper's
///   ``F_c = M V_h / dt``), ``fingertip_max_speed_m_s`` (1, the hand's top speed);
/// - ``max_speed_m_s`` (50): a tile faster than this counts as a blow-up;
/// - ``initial_angles`` ((H,) rad, default the pattern's fold angles);
/// - ``project_loops`` (False): after every frame, project the hinge angles onto the loop-closure
///   constraints and move the tiles there (post-stabilisation), so impulse-joint error cannot accumulate;
///   ``projection()`` reports what the last one corrected.
///
/// The same inputs give bit-identical outputs. A NaN or a blow-up raises ``PhysicsError`` naming the time
/// and tile; the world is unusable afterwards.
///
/// Parameters
/// ----------
/// pattern : Pattern
///     A flat crease pattern.
#[pyclass(module = "origami._core", frozen)]
pub struct Simulation {
    inner: Mutex<CoreSimulation>,
    /// Set once a step has diverged.
    broken: Mutex<Option<String>>,
}

impl Simulation {
    /// Marks the world as diverged (every later call refuses) and converts the error.
    fn diverged(&self, e: origami_core::physics::PhysicsError) -> PyErr {
        if let Ok(mut b) = self.broken.lock() {
            *b = Some(e.to_string());
        }
        e.to_py()
    }

    fn with<T>(&self, f: impl FnOnce(&mut CoreSimulation) -> PyResult<T>) -> PyResult<T> {
        if let Some(why) = self
            .broken
            .lock()
            .map_err(|_| PyRuntimeError::new_err("poisoned"))?
            .as_ref()
        {
            return Err(PyRuntimeError::new_err(format!(
                "the simulation diverged earlier: {why}"
            )));
        }
        let mut sim = self
            .inner
            .lock()
            .map_err(|_| PyRuntimeError::new_err("simulation lock poisoned"))?;
        f(&mut sim)
    }
}

fn vector<const N: usize>(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<[f64; N]> {
    let arr = f64_array(obj, name)?;
    let s = arr
        .as_slice()
        .map_err(|e| PyValueError::new_err(format!("{name}: {e}")))?;
    s.try_into()
        .map_err(|_| PyValueError::new_err(format!("{name} has {} values, expected {N}", s.len())))
}

/// Times (n,) and hinge angles (n, H) of a run.
type Trajectory<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>);

#[pymethods]
impl Simulation {
    #[new]
    #[pyo3(signature = (
        pattern, *, root=0, anchors=None, gravity=None, ground_z_m=None, frame_dt_s=1.0/30.0, substeps=None,
        thickness_m=1.5e-3, density_kg_m3=1900.0, contact_inset_m=1.5e-3, seam_angle_rad=std::f64::consts::FRAC_PI_3, tile_contacts=true,
        joint_mode="auto", solver_iterations=None, contact_frequency_hz=120.0, drag_n_s2_per_m2=0.05, angular_drag_n_m_s2=2.0e-7,
        stop_on_release=false, release_delay_s=0.05, release_rate_per_s=40.0,
        actuator_stiffness_n_m_per_rad=0.05, actuator_damping_n_m_s_per_rad=5.0e-4,
        actuator_max_torque_n_m=0.05, spring_stiffness_n_m_per_rad=1.0e-4,
        hinge_damping_n_m_s_per_rad=1.0e-6, fingertip_friction=0.8, fingertip_mass_kg=0.005,
        fingertip_max_speed_m_s=1.0, tile_friction=0.3, max_speed_m_s=50.0, initial_angles=None, project_loops=false
    ))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        pattern: &Pattern,
        root: usize,
        anchors: Option<Vec<usize>>,
        gravity: Option<&Bound<'_, PyAny>>,
        ground_z_m: Option<f64>,
        frame_dt_s: f64,
        substeps: Option<usize>,
        thickness_m: f64,
        density_kg_m3: f64,
        contact_inset_m: f64,
        seam_angle_rad: f64,
        tile_contacts: bool,
        joint_mode: &str,
        solver_iterations: Option<usize>,
        contact_frequency_hz: f64,
        drag_n_s2_per_m2: f64,
        angular_drag_n_m_s2: f64,
        stop_on_release: bool,
        release_delay_s: f64,
        release_rate_per_s: f64,
        actuator_stiffness_n_m_per_rad: f64,
        actuator_damping_n_m_s_per_rad: f64,
        actuator_max_torque_n_m: f64,
        spring_stiffness_n_m_per_rad: f64,
        hinge_damping_n_m_s_per_rad: f64,
        fingertip_friction: f64,
        fingertip_mass_kg: f64,
        fingertip_max_speed_m_s: f64,
        tile_friction: f64,
        max_speed_m_s: f64,
        initial_angles: Option<&Bound<'_, PyAny>>,
        project_loops: bool,
    ) -> PyResult<Self> {
        let joint_mode = JointMode::from_name(joint_mode).ok_or_else(|| {
            PyValueError::new_err(format!(
                "joint_mode must be 'auto', 'multibody', 'impulse' or 'projected', got {joint_mode:?}"
            ))
        })?;
        let steps = joint_mode.resolve(&pattern.inner).default_steps(&pattern.inner);
        let (substeps, solver_iterations) =
            (substeps.unwrap_or(steps.0), solver_iterations.unwrap_or(steps.1));
        let settings = Settings {
            root,
            anchors: anchors.unwrap_or_else(|| vec![root]),
            gravity: match gravity {
                Some(g) => vector::<3>(g, "gravity")?,
                None => [0.0, 0.0, -9.81],
            },
            ground_z_m,
            frame_dt_s,
            substeps,
            thickness_m,
            density_kg_m3,
            contact_inset_m,
            seam_angle_rad,
            tile_contacts,
            joint_mode,
            solver_iterations,
            contact_frequency_hz,
            drag_n_s2_per_m2,
            angular_drag_n_m_s2,
            stop_on_release,
            release_delay_s,
            release_rate_per_s,
            actuator_stiffness_n_m_per_rad,
            actuator_damping_n_m_s_per_rad,
            actuator_max_torque_n_m,
            spring_stiffness_n_m_per_rad,
            hinge_damping_n_m_s_per_rad,
            fingertip_friction,
            fingertip_mass_kg,
            fingertip_max_speed_m_s,
            tile_friction,
            max_speed_m_s,
            initial_angles: initial_angles.map(|a| values(a, "initial_angles")).transpose()?,
            project_loops,
        };
        let pat = pattern.inner.clone();
        let sim =
            without_gil(py, false, move || CoreSimulation::new(&pat, settings)).map_err(ToPyErr::to_py)?;
        Ok(Self {
            inner: Mutex::new(sim),
            broken: Mutex::new(None),
        })
    }

    /// Runs ``n`` frames of ``frame_dt_s`` with the GIL released.
    ///
    /// Raises
    /// ------
    /// PhysicsError
    ///     If the state became NaN or blew up (the message names the time and tile).
    #[pyo3(signature = (n=1))]
    fn step(&self, py: Python<'_>, n: usize) -> PyResult<()> {
        let result = self.with(|sim| Ok(without_gil(py, false, || sim.step(n))))?;
        result.map_err(|e| self.diverged(e))
    }

    /// Runs ``n`` frames with the GIL released and returns the time (n,) s and hinge angles (n, H) rad after
    /// each frame.
    fn run<'py>(&self, py: Python<'py>, n: usize) -> PyResult<Trajectory<'py>> {
        let mut h = 0;
        let result = self.with(|sim| {
            h = sim.n_hinges();
            Ok(without_gil(py, false, || {
                let mut times = Vec::with_capacity(n);
                let mut angles = Vec::with_capacity(n * h);
                for _ in 0..n {
                    sim.step(1)?;
                    times.push(sim.time_s());
                    angles.extend(sim.hinge_angles());
                }
                Ok((times, angles))
            }))
        })?;
        let (times, angles) = result.map_err(|e| self.diverged(e))?;
        let angles = PyArray1::from_vec(py, angles).reshape([n, h])?;
        Ok((PyArray1::from_vec(py, times), angles))
    }

    /// Simulated time, s.
    #[getter]
    fn time(&self) -> PyResult<f64> {
        self.with(|sim| Ok(sim.time_s()))
    }

    /// Frames stepped so far.
    #[getter]
    fn frame(&self) -> PyResult<u64> {
        self.with(|sim| Ok(sim.frame()))
    }

    /// Number of tiles.
    #[getter]
    fn n_tiles(&self) -> PyResult<usize> {
        self.with(|sim| Ok(sim.n_tiles()))
    }

    /// Number of hinges.
    #[getter]
    fn n_hinges(&self) -> PyResult<usize> {
        self.with(|sim| Ok(sim.n_hinges()))
    }

    /// The joint formulation in use: ``"multibody"`` or ``"impulse"``.
    #[getter]
    fn joint_mode(&self) -> PyResult<&'static str> {
        self.with(|sim| Ok(sim.joint_mode().name()))
    }

    /// The hinges held by impulse joints, which can drift (D,) int, in the order of ``closure_errors``: the
    /// loop hinges in multibody mode, every hinge in impulse mode.
    #[getter]
    fn drift_hinges<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<i64>>> {
        self.with(|sim| {
            Ok(PyArray1::from_iter(
                py,
                sim.drift_hinges().iter().map(|&h| h as i64),
            ))
        })
    }

    /// The hinges that close loops of the BFS tree (L,) int.
    #[getter]
    fn loop_hinges<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<i64>>> {
        self.with(|sim| {
            Ok(PyArray1::from_iter(
                py,
                sim.loop_hinges().iter().map(|&h| h as i64),
            ))
        })
    }

    /// Hinge angles (H,) float64, rad, unwrapped since the start.
    fn hinge_angles<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        self.with(|sim| Ok(PyArray1::from_vec(py, sim.hinge_angles())))
    }

    /// Hinge angular velocities (H,) float64, rad/s.
    fn hinge_velocities<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        self.with(|sim| Ok(PyArray1::from_vec(py, sim.hinge_velocities())))
    }

    /// Tile poses (n_tiles, 4, 4) float64, ``world_from_tile``: maps flat pattern coordinates (m) to the world.
    fn tile_poses<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f64>>> {
        self.with(|sim| {
            let poses = sim.tile_poses();
            let flat: Vec<f64> = poses.iter().flat_map(|p| p.to_homogeneous()).collect();
            PyArray1::from_vec(py, flat).reshape([poses.len(), 4, 4])
        })
    }

    /// Closure error of each drift hinge (D, 2) float64: the largest gap between the hinge axis end
    /// points as the two tiles place them (m), and the angle between the axis as each carries it (rad).
    fn closure_errors<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.with(|sim| {
            let e = sim.closure_errors();
            let flat: Vec<f64> = e.iter().flat_map(|(d, a)| [*d, *a]).collect();
            PyArray1::from_vec(py, flat).reshape([e.len(), 2])
        })
    }

    /// Energy, J: a dict with ``kinetic``, ``gravity`` (zero at z = 0), ``spring`` (hinge springs and
    /// actuator motors) and ``total``.
    fn energy<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let e = self.with(|sim| Ok(sim.energy()))?;
        let d = PyDict::new(py);
        d.set_item("kinetic", e.kinetic_j)?;
        d.set_item("gravity", e.gravity_j)?;
        d.set_item("spring", e.spring_j)?;
        d.set_item("total", e.total_j())?;
        Ok(d)
    }

    /// Sets position targets (H,) rad for actuated hinges; NaN leaves a hinge as it is.
    ///
    /// Raises
    /// ------
    /// ValueError
    ///     If the length is wrong, or a finite target is given to a hinge that is not actuated.
    fn set_hinge_targets(&self, targets: &Bound<'_, PyAny>) -> PyResult<()> {
        let t = values(targets, "targets")?;
        self.with(|sim| sim.set_hinge_targets(&t).map_err(ToPyErr::to_py))
    }

    /// Commands torques (H,) N m on actuated hinges (positive folds toward positive angles), clipped to
    /// ``actuator_max_torque_n_m``; NaN leaves a hinge as it is. A torque replaces a position target.
    fn set_hinge_torques(&self, torques: &Bound<'_, PyAny>) -> PyResult<()> {
        let t = values(torques, "torques")?;
        self.with(|sim| sim.set_hinge_torques(&t).map_err(ToPyErr::to_py))
    }

    /// Sets hinges' passive springs, ``-stiffness (theta - rest) - damping omega``: ``stiffness`` (H,)
    /// N m/rad, ``rest`` (H,) rad and ``damping`` (H,) N m s/rad, NaN (or None for the whole array) leaving
    /// a value as it is.
    #[pyo3(signature = (*, stiffness=None, rest=None, damping=None))]
    fn set_hinge_springs(
        &self,
        stiffness: Option<&Bound<'_, PyAny>>,
        rest: Option<&Bound<'_, PyAny>>,
        damping: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let n = self.with(|sim| Ok(sim.n_hinges()))?;
        let k = stiffness
            .map(|a| values(a, "stiffness"))
            .transpose()?
            .unwrap_or_else(|| vec![f64::NAN; n]);
        let r = rest
            .map(|a| values(a, "rest"))
            .transpose()?
            .unwrap_or_else(|| vec![f64::NAN; n]);
        let c = damping.map(|a| values(a, "damping")).transpose()?;
        self.with(|sim| {
            sim.set_hinge_springs(&k, &r).map_err(ToPyErr::to_py)?;
            match &c {
                Some(c) => sim.set_hinge_damping(c).map_err(ToPyErr::to_py),
                None => Ok(()),
            }
        })
    }

    /// Releases every actuated hinge: no target and no torque, only its passive spring.
    fn release_actuators(&self) -> PyResult<()> {
        self.with(|sim| {
            sim.release_actuators();
            Ok(())
        })
    }

    /// Adds a fingertip sphere at ``position`` (3,) m of ``radius`` m; returns its handle. It is driven by
    /// position (``move_fingertip``), not by forces, but a tile stops it rather than let it pass through.
    fn add_fingertip(&self, position: &Bound<'_, PyAny>, radius: f64) -> PyResult<usize> {
        let p = vector::<3>(position, "position")?;
        self.with(|sim| sim.add_fingertip(p, radius).map_err(ToPyErr::to_py))
    }

    /// Sets where fingertip ``f`` should be at the end of the next frame, (3,) m. It slides along and stops
    /// at tiles on the way.
    fn move_fingertip(&self, f: usize, position: &Bound<'_, PyAny>) -> PyResult<()> {
        let p = vector::<3>(position, "position")?;
        self.with(|sim| sim.move_fingertip(f, p).map_err(ToPyErr::to_py))
    }

    /// Where fingertip ``f`` is, (3,) float64, m.
    fn fingertip_position<'py>(&self, py: Python<'py>, f: usize) -> PyResult<Bound<'py, PyArray1<f64>>> {
        self.with(|sim| {
            Ok(PyArray1::from_slice(
                py,
                &sim.fingertip_position(f).map_err(ToPyErr::to_py)?,
            ))
        })
    }

    /// Fingertip ``f``'s contacts in the last substep: a dict of ``tile`` (K,) int, ``force`` (K, 3) N on
    /// the tile and ``point`` (K, 3) m. With projected joints the projection's hold of a contact is a row
    /// of its own beside rapier's (its normal force and friction, averaged over the substep).
    fn fingertip_contacts<'py>(&self, py: Python<'py>, f: usize) -> PyResult<Bound<'py, PyDict>> {
        self.with(|sim| {
            let c = sim.fingertip_contacts(f).map_err(ToPyErr::to_py)?;
            let d = PyDict::new(py);
            d.set_item("tile", PyArray1::from_iter(py, c.iter().map(|c| c.tile as i64)))?;
            let force: Vec<f64> = c.iter().flat_map(|c| c.force_n).collect();
            let point: Vec<f64> = c.iter().flat_map(|c| c.point_m).collect();
            d.set_item("force", PyArray1::from_vec(py, force).reshape([c.len(), 3])?)?;
            d.set_item("point", PyArray1::from_vec(py, point).reshape([c.len(), 3])?)?;
            Ok(d)
        })
    }

    /// The last frame's loop projection: ``(gap_before_m, largest_angle_change_rad)``: the worst closure gap
    /// the frame had accumulated before it was projected away, and the largest hinge-angle correction.
    fn projection(&self) -> PyResult<(f64, f64)> {
        self.with(|sim| Ok(sim.projection()))
    }

    /// The deepest interpenetration (m) between two tiles that share no hinge, in the last substep.
    fn max_tile_penetration(&self) -> PyResult<f64> {
        self.with(|sim| Ok(sim.max_tile_penetration_m()))
    }

    fn __repr__(&self) -> PyResult<String> {
        self.with(|sim| {
            Ok(format!(
                "Simulation(n_tiles={}, n_hinges={}, joint_mode={:?}, time={:.4})",
                sim.n_tiles(),
                sim.n_hinges(),
                sim.joint_mode().name(),
                sim.time_s()
            ))
        })
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Simulation>()?;
    Ok(())
}
