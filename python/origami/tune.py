"""``origami tune``: identify a hinge's response on the device with a step test and propose PID gains.

:func:`step_test` holds one heater at a constant duty (every other heater off) and records the hinge's
measured angle; :func:`fit_fopdt` fits a first-order-plus-dead-time model (gain ``K`` rad per unit duty, time
constant ``tau``, dead time ``L``) to it; :func:`propose_gains` turns that into gains with the SIMC rule
(Skogestad 2003: ``kp = tau / (K (tc + L))``, ``ki = kp / min(tau, 4 (tc + L))``, closed-loop time constant
``tc``), and a little derivative on the measurement. ``origami tune`` then plays a one-step program with the
proposed gains to show they work.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from origami import protocol
from origami._core import Pattern
from origami.calibration import CalibrationDB
from origami.controller import ControlAbort, Gains
from origami.live import SensorPipeline

__all__ = ["StepResponse", "fit_fopdt", "propose_gains", "step_test"]


@dataclass
class StepResponse:
    """A step test: times (N,) s, measured angles (N,) rad, the duty step, and the FOPDT fit."""

    t_s: np.ndarray
    angle_rad: np.ndarray
    duty: float
    gain_rad: float
    tau_s: float
    dead_s: float


def step_test(
    reader: object,
    pattern: Pattern,
    calibration: CalibrationDB,
    device: str,
    hinge: int,
    *,
    duty: float = 0.3,
    duration_s: float = 8.0,
    rate_hz: int = 200,
) -> StepResponse:
    """Heats ``hinge`` at ``duty`` for ``duration_s`` and records it; every heater is 0 afterwards."""
    channel = int(pattern.hinge_actuator[hinge])
    if channel < 0:
        raise ValueError(f"hinge {hinge} has no heater (edges_origami:actuator)")
    pipe = SensorPipeline(pattern, calibration, device, window=20, consistent=False)
    r = reader
    ts, ys = [], []
    try:
        r.send_command(protocol.cmd_all_off())  # type: ignore[attr-defined]
        r.set_watchdog(0.25)  # type: ignore[attr-defined]
        r.stream(rate_hz)  # type: ignore[attr-defined]
        r.drain()  # type: ignore[attr-defined]
        t0 = time.monotonic()
        last_cmd = 0.0
        while time.monotonic() - t0 < duration_s:
            frame = r.read_frame(0.25)  # type: ignore[attr-defined]
            if frame is None:
                raise ControlAbort("sensor", "no sensor frame for 0.25 s during the step test")
            now = time.monotonic()
            if now - last_cmd > 0.05:
                r.write(protocol.cmd_set_duty(channel, duty))  # type: ignore[attr-defined]
                last_cmd = now
            res = pipe.process(frame.resistances_ohm())
            ts.append(now - t0)
            ys.append(res.measured_rad[hinge])
    finally:
        try:
            r.send_command(protocol.cmd_all_off(), 0.3)  # type: ignore[attr-defined]
        except Exception:
            pass
    t = np.array(ts)
    y = np.array(ys)
    k, tau, dead = fit_fopdt(t, y - y[:10].mean(), duty)
    return StepResponse(t, y, duty, k, tau, dead)


def fit_fopdt(t: np.ndarray, y: np.ndarray, duty: float) -> tuple[float, float, float]:
    """Gain (rad per unit duty), time constant (s) and dead time (s) of a step response ``y(t)`` (rad, from
    0) to a duty step at t = 0, by the two-point method (28 % and 63 % of the final value)."""
    final = float(np.mean(y[-max(1, len(y) // 10) :]))
    if not final > 0:
        raise ValueError(
            f"the hinge did not move in the step test (final change {math.degrees(final):.2f} deg)"
        )
    t28 = float(t[np.argmax(y >= 0.283 * final)])
    t63 = float(t[np.argmax(y >= 0.632 * final)])
    tau = max(1.5 * (t63 - t28), 1e-3)
    dead = max(t63 - tau, 0.0)
    return final / duty, tau, dead


def propose_gains(
    gain_rad: float, tau_s: float, dead_s: float, *, tc_s: float | None = None, max_duty: float = 0.6
) -> Gains:
    """SIMC PI gains plus a small filtered derivative, for a closed-loop time constant ``tc_s`` (default
    the larger of the dead time and half the time constant)."""
    tc = tc_s if tc_s is not None else max(dead_s, 0.5 * tau_s)
    kp = tau_s / (gain_rad * (tc + dead_s))
    ki = kp / min(tau_s, 4.0 * (tc + dead_s))
    kd = 0.1 * kp * min(dead_s, 0.5 * tau_s)
    return Gains(kp=round(kp, 4), ki=round(ki, 4), kd=round(kd, 4), derivative_tau_s=0.05, max_duty=max_duty)
