"""Closed-loop control of an SMA robot over the board protocol (paper sections 4.4 and 4.5).

:class:`Controller` plays a :class:`origami.Program` on a board (real, or
:class:`origami.simrobot.SimulatedRobot`) through a :class:`origami.reader.SerialReader`.
Each sensor frame runs one pass of the
loop:

1. calibrated, filtered hinge angles (:class:`origami.live.SensorPipeline`);
2. sensor checks: a controlled hinge's channel out of range (``HI``/``LO``) or frozen aborts the run;
3. the sequencer: the current step is done once every target is within its tolerance and has stayed there
   for the step's settle time (the paper's rule); a step that times out, or a hinge stalled against its
   limit (:data:`STALL_S`), aborts the run with a report;
4. one :class:`origami.PidBank` PID per actuated hinge gives a duty, one way (an SMA only folds, so above
   its target a heater is off and the spring returns the hinge);
5. safety: the duty limit, a thermal estimate per heater that cuts it off above ``thermal_limit_c``, and
   the maximum continuous on-time; then one write with every heater's ``DUTY`` command.

Every heater goes to 0 when the run ends for any reason (done, abort, exception, Ctrl-C, serial or sensor
loss); the board's watchdog, set to ``SafetyLimits.watchdog_s``, covers a controller that dies. Every frame
is recorded as it arrives with the loop's state (:class:`origami.recording.Recorder`, ``"control"`` objects).
"""

from __future__ import annotations

import json
import math
import os
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from origami import protocol
from origami._core import OrigamiError, Pattern, PidBank
from origami.calibration import CalibrationDB
from origami.live import FLAG_NO_READING, SensorPipeline
from origami.program import Program

__all__ = [
    "DEFAULT_GAINS",
    "ControlAbort",
    "Controller",
    "Gains",
    "RunResult",
    "SafetyLimits",
    "StepResult",
    "gains_for",
]


@dataclass(frozen=True)
class Gains:
    """One hinge's PID gains on the error in rad: ``kp`` duty/rad, ``ki`` duty/(rad s), ``kd`` duty s/rad,
    ``derivative_tau_s`` the derivative filter's time constant (s), ``max_duty`` its output limit."""

    kp: float = 0.5
    ki: float = 0.5
    kd: float = 0.05
    derivative_tau_s: float = 0.05
    max_duty: float = 0.6


DEFAULT_GAINS = Gains()
"""Gains that settle the simulated tetra4 in about 3 s (``origami tune`` proposes them per hinge)."""

STALL_S = 6.0
"""A hinge pinned at full duty below its target, or off above it, that moved less than 3 deg in this long
cannot reach its target: the run aborts rather than wait for the step's timeout."""


MAX_WATCHDOG_TRIPS = 3
"""The board's watchdog firing this often in one run aborts it."""


@dataclass(frozen=True)
class SafetyLimits:
    """The always-on safety limits.

    Attributes
    ----------
    max_duty : float
        No heater is ever commanded above this duty.
    max_on_s : float
        Longest a heater may stay on without a break, s; beyond it the run aborts.
    thermal_limit_c, thermal_resume_c : float
        The thermal estimate cuts a heater off above ``thermal_limit_c`` and lets it on again below
        ``thermal_resume_c``, deg C.
    ambient_c, heater_rise_k, thermal_tau_s : float
        The estimate's first-order model: ambient temperature, rise at full duty (K), time constant (s).
    sensor_timeout_s : float
        No frame for this long is a sensor loss, s.
    stuck_s : float
        A controlled hinge's channel reading exactly the same value for this long is stuck, s.
    watchdog_s : float
        The board's heater watchdog timeout set at the start, s (a killed controller's heaters go off
        within it).
    """

    max_duty: float = 0.6
    max_on_s: float = 120.0
    thermal_limit_c: float = 130.0
    thermal_resume_c: float = 110.0
    ambient_c: float = 25.0
    heater_rise_k: float = 100.0
    thermal_tau_s: float = 0.8
    sensor_timeout_s: float = 0.25
    stuck_s: float = 0.5
    watchdog_s: float = 0.08


class ControlAbort(OrigamiError):
    """A run was aborted: ``reason`` is a short code (``"timeout"``, ``"unreachable"``, ``"sensor"``,
    ``"serial"``, ``"thermal"``, ``"stopped"``, ``"board"``), ``step`` and ``hinge`` where it applies."""

    def __init__(self, reason: str, message: str, step: int | None = None, hinge: int | None = None) -> None:
        super().__init__(message)
        self.reason = reason
        self.step = step
        self.hinge = hinge


@dataclass
class StepResult:
    """One program step as played.

    Attributes
    ----------
    index : int
    targets_deg : list of float or None, deg
    reached_deg : list of float or None, deg
        Mean measured angle of each targeted hinge over the settle window (the last readings when not
        settled).
    error_deg : float
        Largest ``|reached - target|`` over the targeted hinges, deg.
    settle_s : float or None
        From the step's start to the moment it was settled (the end of its settle window), s.
    status : str
        ``"ok"``, ``"missed"`` (aborted during it) or ``"skipped"`` (never started).
    swing_deg : float
        The paper's "mechanical noise", the oscillation about where the hinges settled: for each targeted
        hinge, the peak-to-peak of its measured angle from the first time it came within tolerance and then
        reached its settled angle (``reached_deg``) to the step's end, so that an overshoot and what
        follows count but the approach does not; the largest over the hinges, deg. NaN if none got there.
    """

    index: int
    targets_deg: list[float | None]
    reached_deg: list[float | None]
    error_deg: float
    settle_s: float | None
    status: str
    swing_deg: float = math.nan


@dataclass
class RunResult:
    """The outcome of :meth:`Controller.run`."""

    status: str
    """``"done"`` or ``"aborted"``."""
    message: str
    steps: list[StepResult]
    frames: int
    duration_s: float
    latency_s: np.ndarray = field(repr=False)
    """(frames,) float64, s: each frame's arrival off the wire to its duty commands written."""
    reason: str | None = None
    events: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """Every step reached."""
        return self.status == "done" and all(s.status == "ok" for s in self.steps)

    def table(self) -> str:
        """One row a step: target, reached angle, error, settle time."""
        rows = [
            "step  status   targets (deg)              reached (deg)              error   settle    swing"
        ]
        for s in self.steps:
            tg = " ".join("   -  " if t is None else f"{t:6.1f}" for t in s.targets_deg)
            rc = " ".join("   -  " if r is None else f"{r:6.1f}" for r in s.reached_deg)
            err = "   -  " if math.isnan(s.error_deg) else f"{s.error_deg:5.1f}"
            settle = "   -   " if s.settle_s is None else f"{s.settle_s:5.2f} s"
            swing = "  -  " if math.isnan(s.swing_deg) else f"{s.swing_deg:5.1f}"
            rows.append(f"{s.index:>4}  {s.status:<7}  {tg:<25}  {rc:<25}  {err}   {settle}  {swing}")
        return "\n".join(rows)


def gains_for(
    pattern: Pattern,
    program: Program | None = None,
    default: Gains = DEFAULT_GAINS,
    *,
    controller: dict[str, Any] | None = None,
) -> list[Gains]:
    """Per-hinge gains: ``controller["gains"]`` (a controller object, as ``origami tune --write`` writes),
    else the program's ``controller.gains``, else the pattern's ``edges_origami:pid`` (``[kp, ki, kd]`` per
    edge), else ``default``. Hinges a source leaves ``null`` come from the next one."""
    out = [default] * pattern.n_hinges
    fold = pattern.to_fold()
    pid = fold.get("edges_origami:pid")
    if isinstance(pid, list):
        for h, e in enumerate(np.asarray(pattern.hinge_edges).tolist()):
            g = pid[e] if e < len(pid) else None
            if g is not None:
                if not (isinstance(g, list) and len(g) == 3):
                    raise ValueError(f"edges_origami:pid[{e}] must be [kp, ki, kd] or null, got {g!r}")
                out[h] = Gains(
                    float(g[0]), float(g[1]), float(g[2]), default.derivative_tau_s, default.max_duty
                )
    sources = [
        ("the program's controller", program.controller if program is not None else None),
        ("the controller object", controller),
    ]
    for where, source in sources:
        if not source or source.get("gains") is None:
            continue
        entries = source["gains"]
        if not isinstance(entries, list) or len(entries) != pattern.n_hinges:
            raise ValueError(
                f"{where}: gains must be a list of {pattern.n_hinges} entries (one per hinge, null to "
                f"keep), got {entries!r}"
            )
        for h, g in enumerate(entries):
            if g is None:
                continue
            try:
                out[h] = Gains(
                    float(g["kp"]),
                    float(g["ki"]),
                    float(g["kd"]),
                    float(g.get("derivative_tau_s", default.derivative_tau_s)),
                    float(g.get("max_duty", default.max_duty)),
                )
            except (TypeError, KeyError, ValueError) as e:
                raise ValueError(f"{where}: gains[{h}] must have numbers kp, ki, kd, got {g!r}") from e
    return out


def swing_deg(
    trace: np.ndarray, settled: np.ndarray, target: np.ndarray, mask: np.ndarray, tol: float
) -> float:
    """A step's oscillation (:attr:`StepResult.swing_deg`) from its measured angles ``trace`` (N, A) rad,
    the settled angles (A,), the targets (A,) and which hinges are targeted (A,) bool; deg."""
    out = math.nan
    for i in np.flatnonzero(mask):
        y = trace[:, i] if trace.size else np.empty(0)
        near = np.flatnonzero(np.abs(y - target[i]) <= tol)
        if near.size == 0:
            continue
        side = np.sign(y - settled[i])
        # From entering the band, on to the first sample at or past the settled angle.
        after = np.flatnonzero((np.arange(y.size) >= near[0]) & (side != side[near[0]]))
        seg = y[after[0] :] if after.size else y[near[0] :]
        out = max(0.0 if math.isnan(out) else out, math.degrees(float(np.ptp(seg))))
    return out


def read_controller(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Reads a controller object file (``{"gains": [...]}``, one entry or null per hinge), as
    ``origami tune --write`` writes it."""
    text = Path(path).read_text()
    try:
        obj = json.loads(text)
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: not JSON ({e})") from None
    if not isinstance(obj, dict) or not isinstance(obj.get("gains"), list):
        raise ValueError(f'{path}: a controller object must be {{"gains": [...]}}, got {text[:80]!r}')
    return obj


def write_controller_gains(path: str | os.PathLike[str], n_hinges: int, hinge: int, gains: Gains) -> None:
    """Sets ``hinge``'s gains in the controller object at ``path``, keeping the other hinges' entries if
    the file exists, so that tuning each hinge in turn builds up one file."""
    p = Path(path)
    entries: list[Any] = [None] * n_hinges
    if p.exists():
        old = read_controller(p)["gains"]
        if len(old) != n_hinges:
            raise ValueError(f"{path}: holds gains for {len(old)} hinges, the pattern has {n_hinges}")
        entries = list(old)
    entries[hinge] = asdict(gains)
    p.write_text(json.dumps({"gains": entries}, indent=1) + "\n")


class Controller:
    """Plays programs on a board, one PID per actuated hinge, the paper's sequencer and the safety limits.

    Parameters
    ----------
    reader : SerialReader
        Connected to the board (:meth:`run` sets its watchdog and starts streaming).
    pattern : Pattern
        The robot's pattern: actuated hinges (``edges_origami:actuator``) and sensors.
    calibration : CalibrationDB
    device : str
        The calibration's device name.
    gains : list of Gains, optional
        One per hinge (default :func:`gains_for`, from the pattern).
    limits : SafetyLimits
    window : int
        Moving-average window of the sensor pipeline, frames (default 20: 0.1 s at 200 Hz).
    rate_hz : int
        Stream rate asked of the board (default 200).
    recorder : Recorder, optional
        Every frame is appended as it arrives, with the loop's state.
    on_frame : callable, optional
        ``on_frame(controller, angles_rad)`` after each frame (viewers, progress displays); exceptions
        propagate and abort the run.
    """

    def __init__(
        self,
        reader: Any,
        pattern: Pattern,
        calibration: CalibrationDB,
        device: str,
        *,
        gains: list[Gains] | None = None,
        limits: SafetyLimits = SafetyLimits(),
        window: int = 20,
        rate_hz: int = 200,
        recorder: Any | None = None,
        on_frame: Callable[[Controller, np.ndarray], None] | None = None,
    ) -> None:
        self.reader = reader
        self.pattern = pattern
        self.limits = limits
        self.rate_hz = int(rate_hz)
        self.recorder = recorder
        self.on_frame = on_frame
        self.pipeline = SensorPipeline(pattern, calibration, device, window=window, consistent=False)
        actuator = np.asarray(pattern.hinge_actuator, dtype=np.int64)
        kinds = pattern.hinge_kind
        self.hinges = np.array(
            [h for h in range(pattern.n_hinges) if kinds[h] == "actuated" and actuator[h] >= 0],
            dtype=np.int64,
        )
        if self.hinges.size == 0:
            raise ValueError(
                "the pattern has no actuated hinges with a heater channel (edges_origami:actuator)"
            )
        self.heaters = actuator[self.hinges]
        g = gains if gains is not None else gains_for(pattern)
        if len(g) != pattern.n_hinges:
            raise ValueError(f"gains must have one entry per hinge ({pattern.n_hinges}), got {len(g)}")
        self.gains = [g[int(h)] for h in self.hinges]
        self.pid = PidBank(
            [x.kp for x in self.gains],
            [x.ki for x in self.gains],
            [x.kd for x in self.gains],
            derivative_tau_s=[x.derivative_tau_s for x in self.gains],
            max_duty=[min(x.max_duty, limits.max_duty) for x in self.gains],
        )
        sensor = np.asarray(pattern.hinge_sensor)
        self._column = {int(h): int(np.flatnonzero(self.pipeline.hinges == h)[0]) for h in self.hinges}
        self._channel = {int(h): int(sensor[h]) for h in self.hinges}
        self._paused = threading.Event()
        self._stop = threading.Event()
        self.angles_rad = np.zeros(pattern.n_hinges)
        self.setpoint_rad = np.full(self.hinges.size, np.nan)
        self.duty = np.zeros(self.hinges.size)
        self.temperature_c = np.full(self.hinges.size, limits.ambient_c)
        self.step_index: int | None = None

    # -- operator controls (any thread) -----------------------------------------------------------------

    def pause(self) -> None:
        """Holds the current set points; the step's clock stops and the sequencer does not move on."""
        self._paused.set()

    def resume(self) -> None:
        """Undoes :meth:`pause`."""
        self._paused.clear()

    def stop(self) -> None:
        """Ends the run at the next frame: heaters off, the run aborted with reason ``"stopped"``."""
        self._stop.set()

    @property
    def paused(self) -> bool:
        return self._paused.is_set()

    # -- checks -----------------------------------------------------------------------------------------

    def check_program(self, program: Program) -> None:
        """Rejects what a one-way actuator cannot do, before anything is heated.

        Raises
        ------
        ControlAbort
            ``reason="unreachable"``: a target below the hinge's spring rest angle (the spring is the only way
            back, so it cannot go further), or a target on a hinge without an actuator that differs from its
            rest angle.
        """
        if program.n_hinges != self.pattern.n_hinges:
            program.validate(self.pattern)  # names the mismatch
        rest = np.degrees(self.pattern.hinge_rest_angle)
        rest = np.where(np.isnan(rest), 0.0, rest)
        actuated = set(self.hinges.tolist())
        for k, step in enumerate(program.steps):
            for h, t in enumerate(step.targets_deg):
                if t is None:
                    continue
                if h not in actuated:
                    if abs(t - rest[h]) > step.tolerance_deg:
                        raise ControlAbort(
                            "unreachable",
                            f"step {k}: hinge {h} has no actuator, so nothing can take it to {t:.1f} deg "
                            f"(it rests at {rest[h]:.1f} deg)",
                            k,
                            h,
                        )
                    continue
                if t < rest[h] - step.tolerance_deg:
                    raise ControlAbort(
                        "unreachable",
                        f"step {k}: hinge {h} target {t:.1f} deg is below its spring's rest angle "
                        f"{rest[h]:.1f} deg; the SMA heater only folds it further, and the spring returns it "
                        f"no lower than {rest[h]:.1f} deg, so the target is unreachable one way",
                        k,
                        h,
                    )
        program.validate(self.pattern)

    # -- the loop ---------------------------------------------------------------------------------------

    def run(self, program: Program) -> RunResult:
        """Plays ``program``; returns when it is done or aborted, every heater at 0 either way.

        Exceptions other than a :class:`ControlAbort` (a bug, ``KeyboardInterrupt``) propagate, after the
        heaters are off and the final state is recorded.
        """
        self.check_program(program)
        self._stop.clear()
        run = _Run(self, program)
        try:
            self._start_board()
            run.loop()
        except ControlAbort as e:
            run.abort(e)
        except BaseException as e:
            run.abort(ControlAbort("error", f"{type(e).__name__}: {e}", self.step_index))
            raise
        finally:
            self.all_off()
        return run.result()

    def _start_board(self) -> None:
        try:
            self.reader.send_command(protocol.cmd_all_off(), 1.0)
            self.reader.set_watchdog(self.limits.watchdog_s)
            self.reader.stream(self.rate_hz)
        except (OrigamiError, OSError) as e:
            raise ControlAbort("serial", f"cannot set up the board: {e}") from None

    def all_off(self) -> bool:
        """Sends ``OFF`` and waits briefly for its reply; returns whether the board confirmed it (if not,
        its watchdog turns the heaters off)."""
        self.duty[:] = 0.0
        try:
            self.reader.send_command(protocol.cmd_all_off(), 0.2)
            return True
        except (OrigamiError, OSError):
            return False

    def write_duty(self, duty: np.ndarray) -> None:
        """Writes every heater's ``DUTY`` command in one write (replies are checked as they come)."""
        lines = b"".join(
            protocol.cmd_set_duty(int(c), float(d)) for c, d in zip(self.heaters, duty, strict=True)
        )
        try:
            self.reader.write(lines)
        except (OrigamiError, OSError) as e:
            raise ControlAbort("serial", f"serial link lost: {e}", self.step_index) from None


class _Run:
    """The state of one :meth:`Controller.run`: the sequencer, the safety state and the results."""

    def __init__(self, ctl: Controller, program: Program) -> None:
        self.ctl = ctl
        self.program = program
        n = ctl.hinges.size
        self.results: list[StepResult] = [
            StepResult(k, list(s.targets_deg), [None] * len(s.targets_deg), math.nan, None, "skipped")
            for k, s in enumerate(program.steps)
        ]
        self.latency: list[float] = []
        self.events: list[str] = []
        self.frames = 0
        self.t_start = time.monotonic()
        self.status = "running"
        self.message = ""
        self.reason: str | None = None
        self.board_t: float | None = None
        self.last_t_us: int | None = None
        self.step = -1
        self.step_t0 = 0.0
        self.in_tol_since: float | None = None
        self.window: list[np.ndarray] = []
        self.on_s = np.zeros(n)
        self.cut = np.zeros(n, dtype=bool)
        self.last_raw = np.full(n, np.nan)
        self.raw_same_s = np.zeros(n)
        self.pinned_s = np.zeros(n)
        self.trace: list[np.ndarray] = []
        self.pinned_from = np.zeros(n)
        self.event: str | None = None
        self.initial_errors = ctl.reader.error_replies
        rest = ctl.pattern.hinge_rest_angle[ctl.hinges]
        self.rest = np.where(np.isnan(rest), 0.0, rest)
        self.target_rad = np.full(n, np.nan)
        self.last_event_s = self.t_start
        self.watchdog_trips = 0

    # -- helpers ---------------------------------------------------------------------------------------

    def note(self, text: str) -> None:
        self.events.append(text)
        self.event = text if self.event is None else f"{self.event}; {text}"

    def targets(self) -> tuple[np.ndarray, np.ndarray, float, float, float]:
        """(targets of the actuated hinges, rad, NaN for none; mask of targeted), tol, settle, timeout."""
        s = self.program.steps[self.step]
        t = np.array([s.targets_deg[h] for h in self.ctl.hinges], dtype=object)
        mask = np.array([v is not None for v in t])
        rad = np.radians(np.array([np.nan if v is None else v for v in t], dtype=np.float64))
        return rad, mask, math.radians(s.tolerance_deg), s.settle_s, s.timeout_s

    def begin_step(self, k: int, now: float) -> None:
        ctl = self.ctl
        self.step = k
        ctl.step_index = k
        self.step_t0 = now
        self.in_tol_since = None
        self.window = []
        self.pinned_s[:] = 0.0
        self.trace = []
        if k < len(self.program.steps):
            rad, mask, tol, *_ = self.targets()
            # A target at the spring's rest angle is reached by switching the heater off: the spring alone
            # returns the hinge, so its PID is idle rather than fighting its own integral down.
            spring = mask & (rad <= self.rest + tol)
            self.target_rad = np.where(mask, rad, self.target_rad)
            setpoint = np.where(spring, np.nan, np.where(mask, rad, ctl.setpoint_rad))
            for i in np.flatnonzero(~np.isnan(setpoint) & np.isnan(ctl.setpoint_rad)):
                ctl.pid.start_from(int(i), float(ctl.duty[i]))  # bumpless: from what is applied now
            ctl.setpoint_rad = setpoint
            self.note(f"step {k} start")

    # -- the loop --------------------------------------------------------------------------------------

    def loop(self) -> None:
        ctl = self.ctl
        reader = ctl.reader
        limits = ctl.limits
        while True:
            frame = reader.read_frame(limits.sensor_timeout_s)
            if ctl._stop.is_set():
                raise ControlAbort("stopped", "stopped by the operator", ctl.step_index)
            if frame is None:
                if not reader.connected:
                    raise ControlAbort("serial", f"serial link lost ({reader.port})", ctl.step_index)
                raise ControlAbort(
                    "sensor",
                    f"no sensor frame for {limits.sensor_timeout_s:g} s: sensor loss",
                    ctl.step_index,
                )
            if self.process(frame):
                return

    def process(self, frame: protocol.Frame) -> bool:
        """One pass of the loop; True when the program is done."""
        ctl = self.ctl
        self.event = None
        dt = self.clock(frame.t_us)
        if self.step < 0:
            self.begin_step(0, self.board_t or 0.0)
        now = self.board_t or 0.0
        result = ctl.pipeline.process(frame.resistances_ohm())
        ctl.angles_rad = result.measured_rad
        y = result.measured_rad[ctl.hinges]
        self.check_sensors(result, frame, dt)
        self.check_board()
        done = self.sequence(y, now, dt)
        if done:
            ctl.setpoint_rad[:] = np.nan
        duty = ctl.pid.step(ctl.setpoint_rad, y, dt)
        duty = self.safety(duty, dt)
        ctl.duty = duty
        ctl.write_duty(duty)
        self.latency.append(time.monotonic() - (frame.received_s or time.monotonic()))
        self.frames += 1
        self.record(frame, result, now)
        if ctl.on_frame is not None:
            ctl.on_frame(ctl, ctl.angles_rad)
        if done:
            self.status = "done"
            self.message = f"all {len(self.program.steps)} steps reached"
        return done

    def clock(self, t_us: int) -> float:
        """Advances the board clock (unwrapping ``t_us``); returns the time since the last frame, s."""
        nominal = 1.0 / self.ctl.rate_hz
        if self.last_t_us is None:
            self.board_t = 0.0
            self.last_t_us = t_us
            return nominal
        dt = ((t_us - self.last_t_us) % protocol.TIME_MODULUS) / 1e6
        self.last_t_us = t_us
        if not 0 < dt < 1.0:
            dt = nominal
        self.board_t = (self.board_t or 0.0) + dt
        return dt

    def check_sensors(self, result: Any, frame: protocol.Frame, dt: float) -> None:
        ctl = self.ctl
        for i, h in enumerate(ctl.hinges):
            h = int(h)
            if result.flags[h] & FLAG_NO_READING:
                ch = ctl._channel[h]
                v = int(frame.values[ch])
                token = "HI (open or over range)" if v == protocol.OVER_RANGE else "LO (short or under range)"
                raise ControlAbort("sensor", f"sensor channel {ch} (hinge {h}) reads {token}", self.step, h)
            raw = result.raw_ohm[ctl._column[h]]
            if raw == self.last_raw[i]:
                self.raw_same_s[i] += dt
                if self.raw_same_s[i] >= ctl.limits.stuck_s:
                    ch = ctl._channel[h]
                    raise ControlAbort(
                        "sensor",
                        f"sensor channel {ch} (hinge {h}) stuck at {raw:.3f} ohm "
                        f"for {self.raw_same_s[i]:.2f} s",
                        self.step,
                        h,
                    )
            else:
                self.raw_same_s[i] = 0.0
            self.last_raw[i] = raw

    def check_board(self) -> None:
        reader = self.ctl.reader
        if reader.error_replies > self.initial_errors:
            reply = reader.last_error_reply
            raise ControlAbort("board", f"the board rejected a command: {reply}", self.step)
        for ev in list(reader.events)[-4:]:
            if ev.time_s <= self.last_event_s:
                continue
            self.last_event_s = ev.time_s
            be = ev.board_event
            if ev.kind == "board" and be is not None and be.name == "WATCHDOG":
                # The board turned the heaters off because commands stopped for a moment (a stalled host);
                # the next DUTY turns them on again. Repeated trips mean the loop cannot keep up.
                self.watchdog_trips += 1
                self.note(f"board watchdog fired ({self.watchdog_trips})")
                if self.watchdog_trips >= MAX_WATCHDOG_TRIPS:
                    raise ControlAbort(
                        "board",
                        f"the board's heater watchdog fired {self.watchdog_trips} times: "
                        "the loop cannot keep up",
                        self.step,
                    )
            if ev.kind == "disconnect":
                raise ControlAbort("serial", f"serial link lost: {ev.detail}", self.step)

    def sequence(self, y: np.ndarray, now: float, dt: float) -> bool:
        """The paper's rule; True once the last step is settled."""
        ctl = self.ctl
        if self.step >= len(self.program.steps):
            return True
        if ctl.paused:
            self.step_t0 += dt  # the step's clock stops while paused
            self.in_tol_since = None
            self.window = []
            return False
        rad, mask, tol, settle, timeout = self.targets()
        err = np.where(mask, y - rad, 0.0)
        self.trace.append(y.copy())
        within = bool(np.all(np.abs(err) <= tol))
        if within:
            if self.in_tol_since is None:
                self.in_tol_since = now
                self.window = []
            self.window.append(y.copy())
            if now - self.in_tol_since >= settle:
                self.finish_step(mask, rad, now)
                if self.step + 1 >= len(self.program.steps):
                    self.step += 1
                    ctl.step_index = None
                    return True
                self.begin_step(self.step + 1, now)
                return False
        else:
            self.in_tol_since = None
            self.window = []
        self.check_stall(err, mask, tol, dt)
        if now - self.step_t0 > timeout:
            raise ControlAbort("timeout", self.timeout_message(y, rad, mask, tol, timeout), self.step)
        return False

    def finish_step(self, mask: np.ndarray, rad: np.ndarray, now: float) -> None:
        mean = np.mean(self.window, axis=0)
        self.fill_result(mean, mask, rad, "ok", now - self.step_t0)
        self.note(f"step {self.step} settled")

    def fill_result(
        self, y: np.ndarray, mask: np.ndarray, rad: np.ndarray, status: str, settle: float | None
    ) -> None:
        res = self.results[self.step]
        reached: list[float | None] = [None] * self.program.n_hinges
        for i, h in enumerate(self.ctl.hinges):
            if mask[i]:
                reached[int(h)] = float(np.degrees(y[i]))
        res.reached_deg = reached
        errs = np.abs(np.degrees(y - rad))[mask]
        res.error_deg = float(errs.max()) if errs.size else 0.0
        res.settle_s = settle
        res.status = status
        res.swing_deg = swing_deg(np.array(self.trace), y, rad, mask, self.targets()[2])

    def check_stall(self, err: np.ndarray, mask: np.ndarray, tol: float, dt: float) -> None:
        ctl = self.ctl
        sat = ctl.pid.saturation
        y = ctl.angles_rad[ctl.hinges]
        for i in range(ctl.hinges.size):
            pinned = (
                mask[i]
                and abs(err[i]) > tol
                and ((sat[i] == 1 and err[i] < 0) or (sat[i] in (-1, 2) and err[i] > 0))
            )
            if not pinned:
                self.pinned_s[i] = 0.0
                continue
            if self.pinned_s[i] == 0.0:
                self.pinned_from[i] = y[i]
            self.pinned_s[i] += dt
            if abs(y[i] - self.pinned_from[i]) > math.radians(3.0):  # beyond the filtered noise
                self.pinned_s[i] = 0.0
            elif self.pinned_s[i] >= STALL_S:
                h = int(ctl.hinges[i])
                e = math.degrees(err[i])
                if sat[i] == 1:
                    why = (
                        f"hinge {h} is {-e:.1f} deg short of its target with its heater at the duty limit "
                        f"{ctl.pid.gains()['max_duty'][i]:.2f} for {self.pinned_s[i]:.1f} s and has stopped "
                        "moving: "
                        "the actuator cannot reach the target"
                    )
                else:
                    why = (
                        f"hinge {h} is {e:.1f} deg above its target with its heater off for "
                        f"{self.pinned_s[i]:.1f} s: only its spring can bring it back, and it has stopped, "
                        "so the target is unreachable one way"
                    )
                raise ControlAbort("unreachable", f"step {self.step}: {why}", self.step, h)

    def timeout_message(
        self, y: np.ndarray, rad: np.ndarray, mask: np.ndarray, tol: float, timeout: float
    ) -> str:
        parts = []
        sat = self.ctl.pid.saturation
        for i, h in enumerate(self.ctl.hinges):
            if not mask[i]:
                continue
            e = math.degrees(y[i] - rad[i])
            state = {1: "heater at its limit", -1: "heater off, spring returning", 0: "in control"}.get(
                int(sat[i]), ""
            )
            mark = "" if abs(y[i] - rad[i]) <= tol else " (out of tolerance)"
            parts.append(
                f"hinge {int(h)} at {math.degrees(y[i]):.1f} deg for {math.degrees(rad[i]):.1f} "
                f"({e:+.1f}, {state}){mark}"
            )
        return (
            f"step {self.step} not settled within its timeout of {timeout:g} s "
            f"(tolerance {math.degrees(tol):.1f} deg): " + "; ".join(parts)
        )

    def safety(self, duty: np.ndarray, dt: float) -> np.ndarray:
        ctl = self.ctl
        lim = ctl.limits
        duty = np.minimum(duty, lim.max_duty)
        duty = np.where(self.cut, 0.0, duty)
        steady = lim.ambient_c + duty * lim.heater_rise_k
        ctl.temperature_c = ctl.temperature_c + (steady - ctl.temperature_c) * (
            1.0 - math.exp(-dt / lim.thermal_tau_s)
        )
        over = ctl.temperature_c > lim.thermal_limit_c
        for i in np.flatnonzero(over & ~self.cut):
            self.note(
                f"thermal cut-off: heater {int(ctl.heaters[i])} estimated at {ctl.temperature_c[i]:.0f} C"
            )
        self.cut = (self.cut | over) & (ctl.temperature_c > lim.thermal_resume_c)
        duty = np.where(self.cut, 0.0, duty)
        self.on_s = np.where(duty > 0, self.on_s + dt, 0.0)
        if np.any(self.on_s > lim.max_on_s):
            i = int(np.argmax(self.on_s))
            raise ControlAbort(
                "thermal",
                f"heater {int(ctl.heaters[i])} has been on for {self.on_s[i]:.1f} s without a break "
                f"(max_on_s {lim.max_on_s:g} s)",
                self.step,
                int(ctl.hinges[i]),
            )
        return duty

    def record(self, frame: protocol.Frame, result: Any, now: float) -> None:
        rec = self.ctl.recorder
        if rec is None:
            return
        ctl = self.ctl
        h = self.program.n_hinges
        setpoint = np.full(h, np.nan)
        setpoint[ctl.hinges] = self.target_rad
        duty = np.zeros(h)
        duty[ctl.hinges] = ctl.duty
        temp = np.full(h, np.nan)
        temp[ctl.hinges] = ctl.temperature_c
        rec.write(
            now,
            raw_ohm=result.raw_ohm,
            filtered_ohm=result.filtered_ohm,
            angles_rad=result.measured_rad,
            flags=result.flags,
            seq=frame.seq,
            control={
                "step": ctl.step_index,
                "setpoint_rad": setpoint,
                "duty": duty,
                "temp_est_c": temp,
                "settled_s": 0.0 if self.in_tol_since is None else now - self.in_tol_since,
                "paused": ctl.paused,
                "event": self.event,
            },
        )

    def abort(self, e: ControlAbort) -> None:
        self.status = "aborted"
        self.reason = e.reason
        self.message = str(e)
        if 0 <= self.step < len(self.results) and self.results[self.step].status != "ok":
            try:
                rad, mask, *_ = self.targets()
                y = self.ctl.angles_rad[self.ctl.hinges]
                self.fill_result(y, mask, rad, "missed", None)
            except (IndexError, ValueError):
                self.results[self.step].status = "missed"
        self.note(f"aborted: {e}")
        rec = self.ctl.recorder
        if rec is not None:
            try:
                h = self.program.n_hinges
                rec.write(
                    self.board_t or 0.0,
                    raw_ohm=np.full(len(rec.channels), np.nan),
                    angles_rad=np.full(h, np.nan),
                    control={"step": self.ctl.step_index, "duty": np.zeros(h), "event": f"aborted: {e}"},
                )
            except (OSError, ValueError):
                pass

    def result(self) -> RunResult:
        return RunResult(
            status=self.status if self.status != "running" else "aborted",
            message=self.message,
            steps=self.results,
            frames=self.frames,
            duration_s=time.monotonic() - self.t_start,
            latency_s=np.array(self.latency),
            reason=self.reason,
            events=self.events,
        )


def limits_dict(limits: SafetyLimits) -> dict[str, float]:
    """The limits as a plain dict (for recording metadata)."""
    return asdict(limits)
