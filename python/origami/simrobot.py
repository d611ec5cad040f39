"""The simulated robot (hardware in the loop): physics, SMA actuators and bend sensors behind the board
protocol.

:class:`RobotModel` is the robot itself, with no serial port: the physics world of :class:`origami.Simulation`
(tiles, hinges, the pattern's Kapton springs), one :class:`origami.SmaActuators` actuator per actuated hinge
driven by its heater channel's duty through ``set_hinge_torques``, and the strain-gauge model
:class:`origami.simdevice.SensorModel` on the true hinge angles. :meth:`RobotModel.advance` steps it in
fixed physics frames (default 1/200 s, two substeps), so it can also run faster than real time (tuning
studies, tests of the model).

:class:`SimulatedRobot` serves a :class:`RobotModel` on a pseudo-terminal as the board of
``docs/protocol.md`` (the :class:`origami.simdevice.SimulatedSheet` board: every command, streaming, the
heater watchdog). Its physics follows the wall clock, also while the pty is closed (a robot keeps moving
when its USB cable is pulled, and its watchdog still turns the heaters off). Faults for tests:
:meth:`SimulatedRobot.stick_channel` (a channel frozen at its value) and
:meth:`SimulatedRobot.saturate_channel` (a channel at ``HI`` or ``LO``);
a weak actuator is ``strength`` below 1;
:meth:`unplug` closes the pty.

``origami sim-robot`` is its command line. See ``docs/control.md`` for the model and its parameters.
"""

from __future__ import annotations

import collections
import math
import os
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from origami import protocol
from origami._core import Pattern, Simulation, SmaActuators
from origami.simdevice import SensorModel, SimulatedSheet

__all__ = ["DEFAULT_SMA", "DutyChange", "RobotModel", "SimulatedRobot"]

DEFAULT_SMA: dict[str, float] = {
    "ambient_c": 25.0,
    "heater_power_w": 1.0,
    "thermal_resistance_k_per_w": 100.0,
    "thermal_tau_s": 0.8,
    "austenite_start_c": 45.0,
    "austenite_finish_c": 75.0,
    "martensite_start_c": 55.0,
    "martensite_finish_c": 35.0,
    "stiffness_n_m_per_rad": 2.5e-3,
    "memory_angle_rad": math.pi,
}
"""The SMA actuator model's defaults (see ``docs/control.md``): a 1 W heater that settles 100 K above
ambient at full duty with a 0.8 s time constant, transformation temperatures of a NiTi wire with 20 K of
hysteresis, and an austenite torsional stiffness of 2.5e-3 N m/rad toward a memorised 180 deg."""


TABLE_CLEARANCE_M = 1e-5
"""Gap between the flat sheet's underside and the table, m."""


class RobotModel:
    """A robot of ``pattern``: physics, SMA actuators and bend sensors, stepped in fixed frames.

    Parameters
    ----------
    pattern : Pattern
        Its actuated hinges (``hinge_kind == "actuated"`` with an ``edges_origami:actuator`` channel) get
        an SMA actuator each; ``hinge_sensor`` says which channel reads each hinge.
    physics_hz : float
        Physics frames per second (default 200).
    substeps : int
        Substeps per physics frame (default 2).
    strength : (A,) float64, optional
        Per-actuator strength (1 is nominal; a weak or failing actuator is below 1), in the order of
        :attr:`actuated_hinges`. Default: a fabrication spread of +-8 % from ``seed``.
    supply_limit_w : float
        Total heater power of the shared supply, W (``inf``, the default, gives each heater its own).
    supply_trip_s, supply_retry_s : float
        The shared supply's overload trip time (``inf``, the default: a current-limited supply that only
        sags) and its retry wait, s.
    seed : int
        Seed of the sensor noise and the fabrication spread.
    sma : dict, optional
        Overrides of :data:`DEFAULT_SMA`.
    sensor : dict, optional
        Keyword arguments of :class:`SensorModel`.
    initial_angles : (H,) float64, rad, optional
        Default flat.
    """

    def __init__(
        self,
        pattern: Pattern,
        *,
        physics_hz: float = 200.0,
        substeps: int = 2,
        strength: npt.ArrayLike | None = None,
        supply_limit_w: float = math.inf,
        supply_trip_s: float = math.inf,
        supply_retry_s: float = 0.3,
        seed: int = 0,
        sma: dict[str, float] | None = None,
        sensor: dict[str, Any] | None = None,
        initial_angles: npt.ArrayLike | None = None,
    ) -> None:
        if not (physics_hz > 0 and math.isfinite(physics_hz)):
            raise ValueError(f"physics_hz must be a positive number, got {physics_hz!r}")
        self.pattern = pattern
        kinds = pattern.hinge_kind
        actuator = np.asarray(pattern.hinge_actuator, dtype=np.int64)
        self.actuated_hinges = np.array(
            [h for h in range(pattern.n_hinges) if kinds[h] == "actuated" and actuator[h] >= 0],
            dtype=np.int64,
        )
        self.heater_channels = actuator[self.actuated_hinges]
        if len(set(self.heater_channels.tolist())) != self.heater_channels.size:
            raise ValueError(f"two actuated hinges share a heater channel: {self.heater_channels.tolist()}")
        n = self.actuated_hinges.size
        rng = np.random.default_rng(seed + 1)
        if strength is None:
            strength = 1.0 + rng.uniform(-0.08, 0.08, n)
        self.strength = np.asarray(strength, dtype=np.float64)
        if self.strength.shape != (n,):
            raise ValueError(
                f"strength must have one value per actuated hinge ({n}), got {self.strength.shape}"
            )
        params = {**DEFAULT_SMA, **(sma or {})}
        self.sma = SmaActuators(
            n,
            strength=self.strength,
            supply_limit_w=supply_limit_w,
            supply_trip_s=supply_trip_s,
            supply_retry_s=supply_retry_s,
            **params,
        )
        self.sma_params = params
        self.supply_limit_w = float(supply_limit_w)
        self.dt_s = 1.0 / physics_hz
        start = np.zeros(pattern.n_hinges) if initial_angles is None else np.asarray(initial_angles, float)
        # The robot lies on a table (a ground plane just under its tiles), as in the paper's experiments: a
        # module that waits is carried by the table instead of hanging from its neighbour.
        self.sim = Simulation(
            pattern,
            frame_dt_s=self.dt_s,
            substeps=substeps,
            initial_angles=start,
            ground_z_m=-(TABLE_CLEARANCE_M + 0.5 * float(np.nanmax(pattern.face_thickness, initial=1.5e-3))),
        )
        self.sensors = SensorModel(pattern.hinge_sensor, seed=seed, **(sensor or {}))
        self.n_heater_channels = int(self.heater_channels.max(initial=-1)) + 1
        self.duty = np.zeros(self.n_heater_channels)
        self._torques = np.full(pattern.n_hinges, np.nan)
        self.angles = self.sim.hinge_angles()

    @property
    def time_s(self) -> float:
        """Simulated time, s."""
        return self.sim.time

    def set_duty(self, duty_frac: npt.ArrayLike) -> None:
        """Heater duties per heater channel, ``(n_heater_channels,)`` in [0, 1]."""
        d = np.asarray(duty_frac, dtype=np.float64)
        if d.shape != self.duty.shape or not np.all((d >= 0) & (d <= 1)):
            raise ValueError(f"duty must be {self.duty.shape} values in [0, 1], got {d!r}")
        self.duty = d.copy()

    def advance(self, frames: int = 1) -> None:
        """Steps ``frames`` physics frames at the current duties."""
        for _ in range(frames):
            actuated = self.angles[self.actuated_hinges]
            torque = self.sma.step(self.duty[self.heater_channels], actuated, self.dt_s)
            self._torques[self.actuated_hinges] = torque
            self.sim.set_hinge_torques(self._torques)
            self.sim.step(1)
            self.angles = self.sim.hinge_angles()

    def scan(self) -> np.ndarray:
        """One sensor frame at the current angles, ``(n_channels,)`` int64 milliohms (protocol values)."""
        return self.sensors.scan(self.angles)


@dataclass(frozen=True)
class DutyChange:
    """The board's heater duties changed: at ``time_s`` (``time.monotonic()``) they became ``duty_permille``,
    because of ``cause`` (``"DUTY"``, ``"OFF"``, ``"watchdog"``, ``"reset"``)."""

    time_s: float
    duty_permille: tuple[int, ...]
    cause: str


class SimulatedRobot(SimulatedSheet):
    """A :class:`RobotModel` served on a pseudo-terminal as the board of ``docs/protocol.md``.

    Parameters
    ----------
    pattern : str
        Pattern name or path (default ``"tetra4"``).
    link_path, seed, watchdog_s, start
        As for :class:`origami.simdevice.SimulatedSheet`.
    max_rate_hz : int
        Highest ``STREAM`` rate (default 500; the simulated front end scans faster than the reference board).
    n_heaters : int, optional
        Heater channels reported (default: the pattern's highest actuator channel + 1, at least 1).
    **robot
        Keyword arguments of :class:`RobotModel` (``physics_hz``, ``strength``, ``supply_limit_w``, ...).

    Attributes
    ----------
    robot : RobotModel
    duty_log : collections.deque of DutyChange
        Every change of the heater duties (the last 100 000).
    history : collections.deque of tuple
        ``(monotonic_s, sim_time_s, angles (H,), duty (n_heaters,), temperature_c (A,), supply_on)`` every
        physics frame (the last 100 000).
    """

    def __init__(
        self,
        pattern: str = "tetra4",
        *,
        link_path: str | os.PathLike[str] | None = None,
        seed: int = 0,
        max_rate_hz: int = 500,
        n_heaters: int | None = None,
        watchdog_s: float = protocol.WATCHDOG_DEFAULT_S,
        start: bool = True,
        **robot: Any,
    ) -> None:
        from origami.io import load_pattern

        pat = load_pattern(pattern)
        self.robot = RobotModel(pat, seed=seed, **robot)
        self.duty_log: collections.deque[DutyChange] = collections.deque(maxlen=100_000)
        self.history: collections.deque[tuple[Any, ...]] = collections.deque(maxlen=100_000)
        self._stuck: dict[int, int] = {}
        self._last_values: np.ndarray | None = None
        self._physics_t0 = time.monotonic()
        self._physics_frames = 0
        self.lagged_frames = 0
        heaters = n_heaters if n_heaters is not None else max(1, self.robot.n_heater_channels)
        super().__init__(
            pattern,
            motion=_still(pat.n_hinges),
            seed=seed,
            link_path=link_path,
            n_heaters=heaters,
            max_rate_hz=max_rate_hz,
            watchdog_s=watchdog_s,
            start=False,
        )
        self.model = self.robot.sensors
        self.pattern = pat
        self._logged_duty = tuple(self._duty)
        if start:
            self.start()

    # -- faults ----------------------------------------------------------------------------------------

    def stick_channel(self, channel: int) -> None:
        """Freezes sensor ``channel`` at its last value (a stuck front end)."""
        with self._lock:
            last = self._last_values
            self._stuck[channel] = int(last[channel]) if last is not None else protocol.OVER_RANGE

    def saturate_channel(self, channel: int, token: str = "HI") -> None:
        """Puts sensor ``channel`` at a rail: ``"HI"`` (open gauge) or ``"LO"`` (short)."""
        if token not in ("HI", "LO"):
            raise ValueError(f"token must be 'HI' or 'LO', got {token!r}")
        with self._lock:
            self._stuck[channel] = protocol.OVER_RANGE if token == "HI" else protocol.UNDER_RANGE

    def clear_faults(self) -> None:
        """Sensor channels read normally again."""
        with self._lock:
            self._stuck.clear()

    # -- hooks of the board loop -------------------------------------------------------------------------

    def _reset_board(self) -> None:
        super()._reset_board()
        if hasattr(self, "_logged_duty"):
            self._log_duty("reset")

    def _log_duty(self, cause: str) -> None:
        duty = tuple(self._duty)
        if duty != self._logged_duty:
            self._logged_duty = duty
            self.duty_log.append(DutyChange(time.monotonic(), duty, cause))

    def _handle_line(self, line: bytes) -> None:
        super()._handle_line(line)
        self._log_duty("OFF" if line.startswith(b"OFF") else "DUTY")

    def _check_watchdog(self, now: float) -> None:
        super()._check_watchdog(now)
        self._log_duty("watchdog")

    def _unplugged(self) -> None:
        now = time.monotonic()
        self._check_watchdog(now)
        self._advance(now)

    def _advance(self, now: float) -> None:
        due = int((now - self._physics_t0) / self.robot.dt_s) - self._physics_frames
        if due <= 0:
            return
        if due > 20:  # the host stalled us: skip ahead rather than run a burst, and count it
            self.lagged_frames += due - 20
            self._physics_frames += due - 20
            due = 20
        robot = self.robot
        duty = np.zeros(robot.n_heater_channels)
        n = min(robot.n_heater_channels, self.n_heaters)
        duty[:n] = np.asarray(self._duty[:n], dtype=np.float64) / 1000.0
        robot.duty = duty
        for _ in range(due):
            robot.advance(1)
            self.history.append(
                (
                    now,
                    robot.time_s,
                    robot.angles,
                    tuple(self._duty),
                    robot.sma.temperature_c,
                    robot.sma.supply_on,
                )
            )
        self._physics_frames += due

    def _frame_angles(self) -> np.ndarray:
        return self.robot.angles

    def _scan(self, angles: np.ndarray) -> np.ndarray:
        values = self.robot.sensors.scan(angles)
        for channel, value in self._stuck.items():
            if channel < values.size:
                values[channel] = value
        self._last_values = values
        return values


def _still(n_hinges: int) -> Any:
    from origami.motions import Motion

    return Motion(
        "still",
        "no scripted motion: the physics moves the robot",
        np.zeros(n_hinges),
        [(0.0, 0.0), (1.0, 0.0)],
    )
