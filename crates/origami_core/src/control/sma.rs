//! The SMA torsional actuator model of the simulated robot, and the heaters' shared supply.

use super::{check_setting, check_step, ControlError};

/// Parameters of one SMA torsional actuator and its heater (see `docs/control.md` for how they were
/// chosen).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmaParams {
    /// Ambient temperature, deg C.
    pub ambient_c: f64,
    /// Heater power at full duty on a healthy supply, W.
    pub heater_power_w: f64,
    /// Thermal resistance to ambient, K/W: full duty settles at `ambient + power * resistance`.
    pub thermal_resistance_k_per_w: f64,
    /// Thermal time constant (resistance times heat capacity), s.
    pub thermal_tau_s: f64,
    /// Austenite start and finish on heating, deg C.
    pub austenite_start_c: f64,
    /// See `austenite_start_c`.
    pub austenite_finish_c: f64,
    /// Martensite start and finish on cooling, deg C (below the austenite temperatures: hysteresis).
    pub martensite_start_c: f64,
    /// See `martensite_start_c`.
    pub martensite_finish_c: f64,
    /// Torsional stiffness of the fully austenitic actuator toward its memorised angle, N m/rad.
    pub stiffness_n_m_per_rad: f64,
    /// The angle the actuator was trained to recover, rad.
    pub memory_angle_rad: f64,
}

impl Default for SmaParams {
    fn default() -> Self {
        Self {
            ambient_c: 25.0,
            heater_power_w: 1.0,
            thermal_resistance_k_per_w: 100.0,
            thermal_tau_s: 0.8,
            austenite_start_c: 45.0,
            austenite_finish_c: 75.0,
            martensite_start_c: 55.0,
            martensite_finish_c: 35.0,
            stiffness_n_m_per_rad: 2.5e-3,
            memory_angle_rad: std::f64::consts::PI,
        }
    }
}

impl SmaParams {
    /// Checks the parameters: positive power, resistance, time constant and stiffness, and transformation
    /// temperatures ordered so that cooling lags heating (`Mf < As < Af`, `Mf < Ms < Af`, `Ms <= Af`).
    pub fn check(&self) -> Result<(), ControlError> {
        let finite = [
            ("ambient_c", self.ambient_c),
            ("memory_angle_rad", self.memory_angle_rad),
        ];
        for (name, v) in finite {
            check_setting(name, v, v.is_finite(), "must be finite")?;
        }
        let positive = [
            ("heater_power_w", self.heater_power_w),
            ("thermal_resistance_k_per_w", self.thermal_resistance_k_per_w),
            ("thermal_tau_s", self.thermal_tau_s),
            ("stiffness_n_m_per_rad", self.stiffness_n_m_per_rad),
        ];
        for (name, v) in positive {
            check_setting(name, v, v.is_finite() && v > 0.0, "must be finite and > 0")?;
        }
        let (a_s, a_f, m_s, m_f) = (
            self.austenite_start_c,
            self.austenite_finish_c,
            self.martensite_start_c,
            self.martensite_finish_c,
        );
        check_setting(
            "austenite_finish_c",
            a_f,
            a_f.is_finite() && a_f > a_s,
            "must be above austenite_start_c",
        )?;
        check_setting(
            "martensite_start_c",
            m_s,
            m_s.is_finite() && m_s > m_f && m_s <= a_f,
            "must be above martensite_finish_c and at most austenite_finish_c",
        )?;
        check_setting(
            "martensite_finish_c",
            m_f,
            m_f.is_finite() && m_f < a_s,
            "must be below austenite_start_c",
        )?;
        Ok(())
    }

    /// The austenite fraction on the heating branch at `t_c`.
    pub fn heating_branch(&self, t_c: f64) -> f64 {
        smoothstep((t_c - self.austenite_start_c) / (self.austenite_finish_c - self.austenite_start_c))
    }

    /// The austenite fraction on the cooling branch at `t_c` (never below the heating branch).
    pub fn cooling_branch(&self, t_c: f64) -> f64 {
        smoothstep((t_c - self.martensite_finish_c) / (self.martensite_start_c - self.martensite_finish_c))
    }
}

fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// A supply shared by every heater: at most `limit_w` in total. Over the limit it sags (every heater gets
/// the same fraction of its demand, as a current-limited bench supply does). With a finite `trip_s`, an
/// overload that lasts `trip_s` makes its protection cut the output for `retry_s`, and then it retries (a
/// wall adapter's hiccup mode); an infinite `trip_s` never trips.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Supply {
    /// Total power available, W (infinite: one supply per heater).
    pub limit_w: f64,
    /// How long an overload lasts before the output trips, s (infinite: it only sags).
    pub trip_s: f64,
    /// How long the output stays off after a trip, s.
    pub retry_s: f64,
}

impl Supply {
    /// No shared limit.
    pub fn unlimited() -> Self {
        Self {
            limit_w: f64::INFINITY,
            trip_s: f64::INFINITY,
            retry_s: 0.3,
        }
    }

    /// Checks: `limit_w` > 0 and `trip_s` >= 0 (either may be infinite), `retry_s` finite and >= 0.
    pub fn check(&self) -> Result<(), ControlError> {
        check_setting(
            "supply_limit_w",
            self.limit_w,
            self.limit_w > 0.0,
            "must be > 0 (inf: no limit)",
        )?;
        check_setting(
            "supply_trip_s",
            self.trip_s,
            self.trip_s >= 0.0,
            "must be >= 0 (inf: never trips)",
        )?;
        check_setting(
            "supply_retry_s",
            self.retry_s,
            self.retry_s.is_finite() && self.retry_s >= 0.0,
            "must be finite and >= 0",
        )?;
        Ok(())
    }
}

/// The SMA actuators of a robot, one per actuated hinge, on one supply.
#[derive(Debug, Clone)]
pub struct SmaBank {
    params: Vec<SmaParams>,
    supply: Supply,
    temperature_c: Vec<f64>,
    austenite: Vec<f64>,
    delivered: Vec<f64>,
    overload_s: f64,
    off_left_s: f64,
    trips: u64,
}

impl SmaBank {
    /// Actuators at ambient temperature, fully martensitic (no torque).
    pub fn new(params: Vec<SmaParams>, supply: Supply) -> Result<Self, ControlError> {
        for p in &params {
            p.check()?;
        }
        supply.check()?;
        let n = params.len();
        Ok(Self {
            temperature_c: params.iter().map(|p| p.ambient_c).collect(),
            params,
            supply,
            austenite: vec![0.0; n],
            delivered: vec![0.0; n],
            overload_s: 0.0,
            off_left_s: 0.0,
            trips: 0,
        })
    }

    /// Number of actuators.
    pub fn len(&self) -> usize {
        self.params.len()
    }

    /// True for no actuators.
    pub fn is_empty(&self) -> bool {
        self.params.is_empty()
    }

    /// Each actuator's parameters.
    pub fn params(&self) -> &[SmaParams] {
        &self.params
    }

    /// The shared supply.
    pub fn supply(&self) -> Supply {
        self.supply
    }

    /// Temperatures, deg C.
    pub fn temperature_c(&self) -> &[f64] {
        &self.temperature_c
    }

    /// Austenite fractions in [0, 1].
    pub fn austenite(&self) -> &[f64] {
        &self.austenite
    }

    /// The duty each heater actually got in the last step after the supply's sag or trip, [0, 1].
    pub fn delivered(&self) -> &[f64] {
        &self.delivered
    }

    /// Whether the supply's output is on (not tripped).
    pub fn supply_on(&self) -> bool {
        self.off_left_s <= 0.0
    }

    /// Times the supply has tripped.
    pub fn supply_trips(&self) -> u64 {
        self.trips
    }

    /// Advances `dt_s` (s, > 0) with heater duties (N,) in [0, 1] at hinge angles (N,) rad, writing the
    /// actuation torques (N,) N m, each >= 0 (toward the memorised angle only). On error nothing changes.
    pub fn step(
        &mut self,
        duty: &[f64],
        angles: &[f64],
        dt_s: f64,
        torque: &mut [f64],
    ) -> Result<(), ControlError> {
        let n = self.len();
        check_step(
            n,
            &[
                ("duty", duty.len()),
                ("angles", angles.len()),
                ("torque", torque.len()),
            ],
            dt_s,
        )?;
        for (h, (&d, &a)) in duty.iter().zip(angles).enumerate() {
            if !(0.0..=1.0).contains(&d) {
                return Err(ControlError::NonFinite {
                    what: "duty (in [0, 1])",
                    hinge: h,
                    value: d,
                });
            }
            if !a.is_finite() {
                return Err(ControlError::NonFinite {
                    what: "angles",
                    hinge: h,
                    value: a,
                });
            }
        }
        let scale = self.supply_scale(duty, dt_s);
        for h in 0..n {
            let p = self.params[h];
            let d = duty[h] * scale;
            self.delivered[h] = d;
            let steady = p.ambient_c + d * p.heater_power_w * p.thermal_resistance_k_per_w;
            let t = self.temperature_c[h]
                + (steady - self.temperature_c[h]) * (1.0 - (-dt_s / p.thermal_tau_s).exp());
            self.temperature_c[h] = t;
            // Play-type hysteresis between the two branches: heating can only raise the fraction to the
            // heating branch, cooling only lower it to the cooling branch.
            self.austenite[h] = self.austenite[h].clamp(p.heating_branch(t), p.cooling_branch(t));
            torque[h] =
                (self.austenite[h] * p.stiffness_n_m_per_rad * (p.memory_angle_rad - angles[h])).max(0.0);
        }
        Ok(())
    }

    /// The fraction of its demand each heater gets this step, with the supply's state advanced.
    fn supply_scale(&mut self, duty: &[f64], dt_s: f64) -> f64 {
        if self.off_left_s > 0.0 {
            self.off_left_s -= dt_s;
            return 0.0;
        }
        let demand: f64 = duty
            .iter()
            .zip(&self.params)
            .map(|(d, p)| d * p.heater_power_w)
            .sum();
        if demand <= self.supply.limit_w {
            self.overload_s = 0.0;
            return 1.0;
        }
        self.overload_s += dt_s;
        if self.overload_s >= self.supply.trip_s {
            self.overload_s = 0.0;
            self.off_left_s = self.supply.retry_s;
            self.trips += 1;
            return 0.0;
        }
        self.supply.limit_w / demand
    }
}
