//! Bindings of the control domain: `PidBank` and `SmaActuators`.
//!
//! Both are called once per sample with a handful of hinges, so they hold the GIL: releasing it would
//! cost more than the step.

use std::sync::Mutex;

use numpy::PyArray1;
use origami_core::control::{PidBank as CorePidBank, PidGains, SmaBank, SmaParams, Supply};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::ToPyErr;
use crate::utils::values;

fn poisoned() -> PyErr {
    PyRuntimeError::new_err("the controller's state is unusable: an earlier call panicked")
}

/// One PID per hinge, each output a heater PWM duty in ``[0, max_duty]`` (paper section 4.4).
///
/// Derivative on the measurement through a first-order filter (so a set-point change gives no kick),
/// conditional-integration anti-windup (the integral never grows while the output is pinned at 0 or
/// ``max_duty`` in the error's direction, and stays in ``[0, max_duty]``), and a one-way output: an SMA
/// heater only folds, so above its target a hinge's heater goes to 0 and its spring returns it
/// (``saturation`` -1). A NaN set point leaves a hinge idle (duty 0); its next set point starts it
/// bumplessly from the duty given to ``start_from`` (default 0).
///
/// Parameters
/// ----------
/// kp, ki, kd : (H,) float64
///     Gains per hinge on the error in rad: duty/rad, duty/(rad s), duty s/rad; each >= 0.
/// derivative_tau_s : (H,) float64, s
///     Time constant of the derivative filter (0: unfiltered).
/// max_duty : (H,) float64
///     Largest duty asked for, in (0, 1].
///
/// Raises
/// ------
/// ControlError
///     A gain or limit out of range (``setting`` names it).
#[pyclass(module = "origami._core", frozen)]
pub struct PidBank {
    inner: Mutex<CorePidBank>,
}

fn gains_from(kp: &[f64], ki: &[f64], kd: &[f64], tau: &[f64], max_duty: &[f64]) -> PyResult<Vec<PidGains>> {
    let n = kp.len();
    for (name, a) in [
        ("ki", ki),
        ("kd", kd),
        ("derivative_tau_s", tau),
        ("max_duty", max_duty),
    ] {
        if a.len() != n {
            return Err(PyValueError::new_err(format!(
                "{name} has {} values, kp has {n}: give one per hinge",
                a.len()
            )));
        }
    }
    (0..n)
        .map(|h| PidGains::new(kp[h], ki[h], kd[h], tau[h], max_duty[h]).map_err(ToPyErr::to_py))
        .collect()
}

#[pymethods]
impl PidBank {
    #[new]
    #[pyo3(signature = (kp, ki, kd, *, derivative_tau_s, max_duty))]
    fn new(
        kp: &Bound<'_, PyAny>,
        ki: &Bound<'_, PyAny>,
        kd: &Bound<'_, PyAny>,
        derivative_tau_s: &Bound<'_, PyAny>,
        max_duty: &Bound<'_, PyAny>,
    ) -> PyResult<Self> {
        let gains = gains_from(
            &values(kp, "kp")?,
            &values(ki, "ki")?,
            &values(kd, "kd")?,
            &values(derivative_tau_s, "derivative_tau_s")?,
            &values(max_duty, "max_duty")?,
        )?;
        let inner = CorePidBank::new(gains).map_err(ToPyErr::to_py)?;
        Ok(Self {
            inner: Mutex::new(inner),
        })
    }

    /// Number of hinges.
    #[getter]
    fn n_hinges(&self) -> PyResult<usize> {
        Ok(self.inner.lock().map_err(|_| poisoned())?.len())
    }

    /// One control step.
    ///
    /// Parameters
    /// ----------
    /// setpoint : (H,) float64, rad
    ///     NaN leaves a hinge idle (duty 0).
    /// measured : (H,) float64, rad
    ///     Must be finite for every hinge with a set point.
    /// dt_s : float, s
    ///     Time since the last step, > 0.
    ///
    /// Returns
    /// -------
    /// (H,) float64
    ///     Duties in ``[0, max_duty]``.
    fn step<'py>(
        &self,
        py: Python<'py>,
        setpoint: &Bound<'py, PyAny>,
        measured: &Bound<'py, PyAny>,
        dt_s: f64,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let sp = values(setpoint, "setpoint")?;
        let y = values(measured, "measured")?;
        let mut pid = self.inner.lock().map_err(|_| poisoned())?;
        let mut out = vec![0.0; pid.len()];
        pid.step(&sp, &y, dt_s, &mut out).map_err(ToPyErr::to_py)?;
        Ok(PyArray1::from_vec(py, out))
    }

    /// Sets the duty (in [0, 1]) an idle hinge starts from, for a bumpless start.
    fn start_from(&self, hinge: usize, duty: f64) -> PyResult<()> {
        let mut pid = self.inner.lock().map_err(|_| poisoned())?;
        pid.start_from(hinge, duty).map_err(ToPyErr::to_py)
    }

    /// Makes every hinge idle; the next set point starts it afresh.
    fn reset(&self) -> PyResult<()> {
        self.inner.lock().map_err(|_| poisoned())?.reset();
        Ok(())
    }

    /// Replaces one hinge's gains, keeping its state.
    #[pyo3(signature = (hinge, *, kp, ki, kd, derivative_tau_s, max_duty))]
    fn set_gains(
        &self,
        hinge: usize,
        kp: f64,
        ki: f64,
        kd: f64,
        derivative_tau_s: f64,
        max_duty: f64,
    ) -> PyResult<()> {
        let g = PidGains::new(kp, ki, kd, derivative_tau_s, max_duty).map_err(ToPyErr::to_py)?;
        let mut pid = self.inner.lock().map_err(|_| poisoned())?;
        pid.set_gains(hinge, g).map_err(ToPyErr::to_py)
    }

    /// ``{"kp", "ki", "kd", "derivative_tau_s", "max_duty"}``, each (H,) float64.
    fn gains<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let pid = self.inner.lock().map_err(|_| poisoned())?;
        let g = pid.gains();
        let d = PyDict::new(py);
        d.set_item("kp", PyArray1::from_iter(py, g.iter().map(|g| g.kp)))?;
        d.set_item("ki", PyArray1::from_iter(py, g.iter().map(|g| g.ki)))?;
        d.set_item("kd", PyArray1::from_iter(py, g.iter().map(|g| g.kd)))?;
        d.set_item(
            "derivative_tau_s",
            PyArray1::from_iter(py, g.iter().map(|g| g.derivative_tau_s)),
        )?;
        d.set_item("max_duty", PyArray1::from_iter(py, g.iter().map(|g| g.max_duty)))?;
        Ok(d)
    }

    /// (H,) float64, duty: each hinge's integral term.
    #[getter]
    fn integral<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let pid = self.inner.lock().map_err(|_| poisoned())?;
        Ok(PyArray1::from_slice(py, pid.integral()))
    }

    /// (H,) int64 after the last step: 0 linear, 1 at ``max_duty`` below target, -1 off above target
    /// (the spring returns the hinge), 2 idle.
    #[getter]
    fn saturation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let pid = self.inner.lock().map_err(|_| poisoned())?;
        Ok(PyArray1::from_iter(py, pid.saturation().iter().map(|s| s.code())))
    }
}

/// The simulated robot's SMA torsional actuators, one per actuated hinge, on one heater supply.
///
/// Each step: the supply gives each heater its duty, or less when the total demand is over
/// ``supply_limit_w``: it sags, every heater by the same fraction, as a current-limited supply does. With a
/// finite ``supply_trip_s``, an overload that long cuts the output for ``supply_retry_s``, then it retries
/// (hiccup mode); the default ``inf`` never trips. The heater's power warms the actuator toward
/// ``ambient_c + duty * heater_power_w * thermal_resistance_k_per_w`` with time constant ``thermal_tau_s``.
/// The austenite fraction follows the temperature with hysteresis: it rises along the heating branch
/// (``austenite_start_c`` to ``austenite_finish_c``) and falls along the cooling branch
/// (``martensite_start_c`` to ``martensite_finish_c``, lower). The torque is
/// ``fraction * stiffness * strength * (memory_angle_rad - angle)``, never negative (one way).
///
/// Parameters
/// ----------
/// n : int
///     Number of actuators.
/// strength : (n,) float64, optional
///     Per-actuator multiplier of ``stiffness_n_m_per_rad`` (fabrication spread), default all 1.
/// supply_limit_w : float, W
///     Total heater power the shared supply gives; ``inf`` (default) means a supply per heater.
/// supply_trip_s, supply_retry_s : float, s
///     How long an overload lasts before the supply trips (``inf``, the default: never), and how long it
///     then stays off.
///
/// The other keywords are the model's parameters (SI, deg C), defaults as in ``docs/control.md``.
#[pyclass(module = "origami._core", frozen)]
pub struct SmaActuators {
    inner: Mutex<SmaBank>,
}

#[pymethods]
impl SmaActuators {
    #[new]
    #[pyo3(signature = (
        n, *, ambient_c=25.0, heater_power_w=1.0, thermal_resistance_k_per_w=100.0, thermal_tau_s=0.8,
        austenite_start_c=45.0, austenite_finish_c=75.0, martensite_start_c=55.0, martensite_finish_c=35.0,
        stiffness_n_m_per_rad=2.5e-3, memory_angle_rad=std::f64::consts::PI, strength=None,
        supply_limit_w=f64::INFINITY, supply_trip_s=f64::INFINITY, supply_retry_s=0.3
    ))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        n: usize,
        ambient_c: f64,
        heater_power_w: f64,
        thermal_resistance_k_per_w: f64,
        thermal_tau_s: f64,
        austenite_start_c: f64,
        austenite_finish_c: f64,
        martensite_start_c: f64,
        martensite_finish_c: f64,
        stiffness_n_m_per_rad: f64,
        memory_angle_rad: f64,
        strength: Option<&Bound<'_, PyAny>>,
        supply_limit_w: f64,
        supply_trip_s: f64,
        supply_retry_s: f64,
    ) -> PyResult<Self> {
        let strength = match strength {
            Some(s) => values(s, "strength")?,
            None => vec![1.0; n],
        };
        if strength.len() != n {
            return Err(PyValueError::new_err(format!(
                "strength has {} values, expected {n} (one per actuator)",
                strength.len()
            )));
        }
        let base = SmaParams {
            ambient_c,
            heater_power_w,
            thermal_resistance_k_per_w,
            thermal_tau_s,
            austenite_start_c,
            austenite_finish_c,
            martensite_start_c,
            martensite_finish_c,
            stiffness_n_m_per_rad,
            memory_angle_rad,
        };
        let params = strength
            .iter()
            .map(|s| SmaParams {
                stiffness_n_m_per_rad: stiffness_n_m_per_rad * s,
                ..base
            })
            .collect();
        let supply = Supply {
            limit_w: supply_limit_w,
            trip_s: supply_trip_s,
            retry_s: supply_retry_s,
        };
        let inner = SmaBank::new(params, supply).map_err(ToPyErr::to_py)?;
        Ok(Self {
            inner: Mutex::new(inner),
        })
    }

    /// Number of actuators.
    #[getter]
    fn n(&self) -> PyResult<usize> {
        Ok(self.inner.lock().map_err(|_| poisoned())?.len())
    }

    /// Advances ``dt_s`` (s, > 0) with heater duties (n,) in [0, 1] at hinge angles (n,) rad.
    ///
    /// Returns
    /// -------
    /// (n,) float64, N m
    ///     Actuation torques, each >= 0 (folding toward ``memory_angle_rad``).
    fn step<'py>(
        &self,
        py: Python<'py>,
        duty: &Bound<'py, PyAny>,
        angles: &Bound<'py, PyAny>,
        dt_s: f64,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let d = values(duty, "duty")?;
        let a = values(angles, "angles")?;
        let mut bank = self.inner.lock().map_err(|_| poisoned())?;
        let mut out = vec![0.0; bank.len()];
        bank.step(&d, &a, dt_s, &mut out).map_err(ToPyErr::to_py)?;
        Ok(PyArray1::from_vec(py, out))
    }

    /// (n,) float64, deg C.
    #[getter]
    fn temperature_c<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let bank = self.inner.lock().map_err(|_| poisoned())?;
        Ok(PyArray1::from_slice(py, bank.temperature_c()))
    }

    /// (n,) float64 in [0, 1]: austenite fractions.
    #[getter]
    fn austenite<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let bank = self.inner.lock().map_err(|_| poisoned())?;
        Ok(PyArray1::from_slice(py, bank.austenite()))
    }

    /// (n,) float64: the duty each heater got in the last step, after the supply's sag or trip.
    #[getter]
    fn delivered<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let bank = self.inner.lock().map_err(|_| poisoned())?;
        Ok(PyArray1::from_slice(py, bank.delivered()))
    }

    /// Whether the shared supply's output is on (not tripped).
    #[getter]
    fn supply_on(&self) -> PyResult<bool> {
        Ok(self.inner.lock().map_err(|_| poisoned())?.supply_on())
    }

    /// Times the shared supply has tripped.
    #[getter]
    fn supply_trips(&self) -> PyResult<u64> {
        Ok(self.inner.lock().map_err(|_| poisoned())?.supply_trips())
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PidBank>()?;
    m.add_class::<SmaActuators>()?;
    Ok(())
}
