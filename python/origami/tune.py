"""``origami tune``: identify a hinge's response on the device with a relay test, propose PID gains, and show
on the device that they work.

**Identification** (:func:`relay_test`, Astrom and Hagglund's relay feedback). An SMA heater only folds, so
the relay switches between two *positive* duties, ``high_duty`` while the measured angle is below the set
point (minus a small hysteresis ``eps``) and ``low_duty`` above it (plus ``eps``). The hinge heats up to the
set point and then oscillates about it in a limit cycle, so it is identified at its operating point, with the
wire inside its transformation band, rather than from cold. (A step from cold is dominated by the time the
wire takes to reach its transformation temperature, and its fit gave gains that missed by 6 deg.) From the
last ``cycles`` periods: the period ``Pu`` (between upward crossings of the set point, on the board's clock)
and the amplitude ``a`` (half the mean peak-to-peak of the measured angle). The describing function of a
relay of amplitude ``d = (high - low) / 2`` with hysteresis ``eps`` gives the ultimate gain
``Ku = 4 d / (pi sqrt(a^2 - eps^2))``, duty per rad.

**Gains** (:func:`relay_gains`): the Ziegler-Nichols ultimate-cycle PI rule, ``kp = 0.45 Ku``,
``Ti = Pu / 1.2`` (``ki = kp / Ti``), and no derivative (the measured angle's noise, through a derivative,
only moves the heater). On the simulated tetra4 the more conservative Tyreus-Luyben rule (``kp = 0.31 Ku``,
``Ti = 2.2 Pu``) gives no overshoot but takes over 12 s to settle within 3 deg: the wire's hysteresis needs
the integral to cross its play, and that rule's integral is too slow for it.

**Verification** (:func:`verify_gains`): the hinge cools with its heater off, the frames streamed meanwhile
are dropped, then :class:`origami.controller.Controller` plays
a two-step program with the proposed gains: a target step from where the hinge is, then a hold at the same
target. The measured angle is recorded every frame, and :class:`Verification` reports the overshoot, the
settling time (the last time the error was outside the tolerance) and the steady error (the mean over the
hold's last second).
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field

import numpy as np

from origami import protocol
from origami._core import Pattern
from origami.calibration import CalibrationDB
from origami.controller import ControlAbort, Controller, Gains, RunResult
from origami.live import SensorPipeline
from origami.program import Program, ProgramStep, hinge_checksum

__all__ = ["RelayResponse", "Verification", "relay_gains", "relay_test", "verify_gains"]


@dataclass
class RelayResponse:
    """A relay test: times (N,) s (board clock, from the first frame), measured angles (N,) rad and duties
    (N,), the relay's set point, duties and hysteresis, and what was identified from it."""

    t_s: np.ndarray = field(repr=False)
    angle_rad: np.ndarray = field(repr=False)
    duty: np.ndarray = field(repr=False)
    setpoint_rad: float
    low_duty: float
    high_duty: float
    hysteresis_rad: float
    amplitude_rad: float
    """Half the mean peak-to-peak of the measured angle over the analysed cycles, rad."""
    period_s: float
    """The limit cycle's period ``Pu``, s."""
    ultimate_gain: float
    """``Ku``, duty per rad."""
    cycles: int
    """Periods analysed."""


def relay_test(
    reader: object,
    pattern: Pattern,
    calibration: CalibrationDB,
    device: str,
    hinge: int,
    *,
    setpoint_rad: float,
    low_duty: float = 0.05,
    high_duty: float = 0.35,
    hysteresis_rad: float = math.radians(1.0),
    cycles: int = 4,
    skip_cycles: int = 1,
    timeout_s: float = 30.0,
    rate_hz: int = 200,
) -> RelayResponse:
    """Runs the relay on ``hinge`` until ``skip_cycles + cycles`` periods are complete (the first
    ``skip_cycles`` are the approach and are not analysed); every heater is 0 afterwards. Raises
    ``ControlAbort`` when the hinge does not oscillate about the set point within ``timeout_s``."""
    if not 0.0 <= low_duty < high_duty <= 1.0:
        raise ValueError(f"the relay needs 0 <= low_duty < high_duty <= 1, got {low_duty}, {high_duty}")
    if cycles < 1 or skip_cycles < 0:
        raise ValueError("cycles must be at least 1 and skip_cycles at least 0")
    channel = int(pattern.hinge_actuator[hinge])
    if channel < 0:
        raise ValueError(f"hinge {hinge} has no heater (edges_origami:actuator)")
    pipe = SensorPipeline(pattern, calibration, device, window=20, consistent=False)
    r = reader
    ts: list[float] = []
    ys: list[float] = []
    us: list[float] = []
    crossings: list[float] = []
    duty = high_duty
    try:
        r.send_command(protocol.cmd_all_off())  # type: ignore[attr-defined]
        r.set_watchdog(0.25)  # type: ignore[attr-defined]
        r.stream(rate_hz)  # type: ignore[attr-defined]
        r.drain()  # type: ignore[attr-defined]
        start = time.monotonic()
        last_cmd = -math.inf
        sent = math.nan
        t0_us: int | None = None
        while len(crossings) < skip_cycles + cycles + 1:
            if time.monotonic() - start > timeout_s:
                raise ControlAbort(
                    "timeout",
                    f"the relay test on hinge {hinge} made {max(0, len(crossings) - 1)} of "
                    f"{skip_cycles + cycles} cycles about {math.degrees(setpoint_rad):.1f} deg in "
                    f"{timeout_s:g} s (last angle {math.degrees(ys[-1]) if ys else math.nan:.1f} deg)",
                    hinge=hinge,
                )
            frame = r.read_frame(0.25)  # type: ignore[attr-defined]
            if frame is None:
                raise ControlAbort("sensor", "no sensor frame for 0.25 s during the relay test")
            if t0_us is None:
                t0_us = frame.t_us
            t = ((frame.t_us - t0_us) % 2**32) / 1e6
            y = float(pipe.process(frame.resistances_ohm()).measured_rad[hinge])
            if not math.isfinite(y):
                raise ControlAbort("sensor", f"hinge {hinge} has no reading during the relay test")
            if y > setpoint_rad + hysteresis_rad:
                duty = low_duty
            elif y < setpoint_rad - hysteresis_rad:
                duty = high_duty
            if ys and ys[-1] < setpoint_rad <= y:
                crossings.append(t)
            now = time.monotonic()
            if duty != sent or now - last_cmd > 0.05:
                r.write(protocol.cmd_set_duty(channel, duty))  # type: ignore[attr-defined]
                sent, last_cmd = duty, now
            ts.append(t)
            ys.append(y)
            us.append(duty)
    finally:
        try:
            r.send_command(protocol.cmd_all_off(), 0.3)  # type: ignore[attr-defined]
        except Exception:
            pass
    t_arr, y_arr = np.array(ts), np.array(ys)
    edges = crossings[skip_cycles:]
    amplitudes = []
    for a, b in itertools.pairwise(edges):
        seg = y_arr[(t_arr >= a) & (t_arr < b)]
        amplitudes.append(0.5 * float(seg.max() - seg.min()))
    amplitude = float(np.mean(amplitudes))
    period = float(np.mean(np.diff(edges)))
    d = 0.5 * (high_duty - low_duty)
    ku = 4.0 * d / (math.pi * math.sqrt(max(amplitude**2 - hysteresis_rad**2, 1e-12)))
    return RelayResponse(
        t_arr,
        y_arr,
        np.array(us),
        setpoint_rad,
        low_duty,
        high_duty,
        hysteresis_rad,
        amplitude,
        period,
        ku,
        len(edges) - 1,
    )


def relay_gains(ultimate_gain: float, period_s: float, *, max_duty: float = 0.6) -> Gains:
    """PI gains from the ultimate gain (duty per rad) and period (s) by the Ziegler-Nichols ultimate-cycle
    PI rule: ``kp = 0.45 Ku``, ``ki = kp / (Pu / 1.2)``, ``kd = 0``."""
    if not (ultimate_gain > 0 and period_s > 0):
        raise ValueError(f"need a positive ultimate gain and period, got {ultimate_gain}, {period_s}")
    kp = 0.45 * ultimate_gain
    ki = kp / (period_s / 1.2)
    return Gains(kp=round(kp, 4), ki=round(ki, 4), kd=0.0, derivative_tau_s=0.05, max_duty=max_duty)


@dataclass
class Verification:
    """A closed-loop target step with the proposed gains, from the measured angle every frame."""

    target_deg: float
    start_deg: float
    tolerance_deg: float
    overshoot_deg: float
    """Largest measured angle past the target, in the step's direction, deg (0 if none)."""
    settle_s: float | None
    """From the step's start to the last time the error was outside the tolerance, s; None if the error
    was outside it at the end."""
    steady_error_deg: float
    """Mean measured angle over the last second minus the target, deg."""
    result: RunResult
    t_s: np.ndarray = field(repr=False)
    angle_deg: np.ndarray = field(repr=False)

    @property
    def ok(self) -> bool:
        """The controller reached and held the target, and it ended within the tolerance."""
        return (
            self.result.ok and self.settle_s is not None and abs(self.steady_error_deg) <= self.tolerance_deg
        )

    def summary(self) -> str:
        settle = "not settled" if self.settle_s is None else f"{self.settle_s:.2f} s"
        return (
            f"{self.start_deg:.1f} -> {self.target_deg:g} deg: overshoot {self.overshoot_deg:.1f} deg, "
            f"settling time {settle} (within {self.tolerance_deg:g} deg), "
            f"steady error {self.steady_error_deg:+.1f} deg"
        )


def verify_gains(
    reader: object,
    pattern: Pattern,
    calibration: CalibrationDB,
    device: str,
    hinge: int,
    gains: Gains,
    *,
    target_deg: float,
    tolerance_deg: float = 3.0,
    cool_s: float = 5.0,
    hold_s: float = 3.0,
    timeout_s: float = 20.0,
    name: str = "tune",
) -> Verification:
    """Waits ``cool_s`` with every heater off, then plays a target step on ``hinge`` with ``gains`` (every
    other hinge has no target) and a hold of ``hold_s`` at the same target, and measures the response."""
    targets: list[float | None] = [None] * pattern.n_hinges
    targets[hinge] = target_deg
    program = Program(
        name,
        pattern.n_hinges,
        hinge_checksum(pattern),
        [
            ProgramStep(targets, [hinge], tolerance_deg, 1.0, timeout_s),
            ProgramStep(list(targets), [hinge], tolerance_deg, hold_s, timeout_s),
        ],
    )
    ts: list[float] = []
    ys: list[float] = []

    def on_frame(_ctl: Controller, angles: np.ndarray) -> None:
        ts.append(time.monotonic())
        ys.append(math.degrees(float(angles[hinge])))

    ctl = Controller(
        reader, pattern, calibration, device, gains=[gains] * pattern.n_hinges, on_frame=on_frame
    )
    reader.send_command(protocol.cmd_all_off())  # type: ignore[attr-defined]
    time.sleep(cool_s)
    # The board streams on meanwhile: the controller must start from fresh frames, not from cool_s old ones.
    reader.drain()  # type: ignore[attr-defined]
    result = ctl.run(program)
    t = np.array(ts) - (ts[0] if ts else 0.0)
    y = np.array(ys)
    if y.size == 0:
        return Verification(target_deg, math.nan, tolerance_deg, math.nan, None, math.nan, result, t, y)
    start = float(y[: min(10, y.size)].mean())
    direction = 1.0 if target_deg >= start else -1.0
    overshoot = max(0.0, float(np.max(direction * (y - target_deg))))
    outside = np.flatnonzero(np.abs(y - target_deg) > tolerance_deg)
    if outside.size == 0:
        settle: float | None = 0.0
    elif outside[-1] == y.size - 1:
        settle = None
    else:
        settle = float(t[outside[-1] + 1])
    steady = float(y[t >= t[-1] - 1.0].mean()) - target_deg
    return Verification(target_deg, start, tolerance_deg, overshoot, settle, steady, result, t, y)
