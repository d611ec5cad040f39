"""The controller against the simulated robot over a real pty: the sequencer's rule checked from the
recording, and the faults (pty closed, sensor stuck or saturated, unreachable target, controller killed)."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import origami
from origami import protocol
from origami.controller import ControlAbort, Controller, SafetyLimits
from origami.program import Program, ProgramStep, hinge_checksum
from origami.reader import SerialReader
from origami.recording import Recorder, read_recording
from origami.simrobot import SimulatedRobot

PAT = origami.load_pattern("tetra4")


def program(*targets: list[float | None], timeout_s: float = 25.0) -> Program:
    steps = [ProgramStep(list(t), [i for i, v in enumerate(t) if v], 5.0, 0.5, timeout_s) for t in targets]
    return Program("tetra4", 3, hinge_checksum(PAT), steps)


class Rig:
    """A simulated robot, a reader on its link, a controller and a recording."""

    def __init__(self, tmp: Path, **robot: object) -> None:
        self.robot = SimulatedRobot("tetra4", seed=3, **robot)  # type: ignore[arg-type]
        self.reader = SerialReader(self.robot.link_path, reconnect=False)
        assert self.reader.wait_connected(2.0)
        self.reader.info()
        self.path = tmp / "run.jsonl"
        self.recorder = Recorder.for_pattern(self.path, PAT, "tetra4")
        # The robot shares this process (and its GIL) with the controller; on a loaded CI machine a frame can
        # be late by more than the default 0.25 s, which is a sensor loss for a real board but not here.
        self.ctl = Controller(
            self.reader,
            PAT,
            self.robot.true_calibration(),
            "sim",
            recorder=self.recorder,
            limits=SafetyLimits(sensor_timeout_s=1.0),
        )

    def run(self, prog: Program) -> origami.controller.RunResult:
        try:
            return self.ctl.run(prog)
        finally:
            self.recorder.close()

    def off_within(self, t_fault: float) -> float:
        """Seconds from ``t_fault`` until the board's heaters were all 0 (waiting up to 1 s for it)."""
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline:
            for change in list(self.robot.duty_log):
                if change.time_s >= t_fault - 0.5 and not any(change.duty_permille):
                    return max(0.0, change.time_s - t_fault)
            time.sleep(0.01)
        return math.inf

    def close(self) -> None:
        self.reader.close()
        self.robot.close()


@pytest.fixture
def rig(tmp_path):
    made: list[Rig] = []

    def make(**robot: object) -> Rig:
        r = Rig(tmp_path, **robot)
        made.append(r)
        return r

    yield make
    for r in made:
        r.close()


def test_sequencer_waits_for_every_hinge_to_settle(rig):
    r = rig()
    result = r.run(program([60.0, 0.0, 0.0], [60.0, 40.0, 0.0]))
    assert result.ok, result.message
    assert all(s.error_deg < 5.0 for s in result.steps)
    rec = read_recording(r.path)
    assert not rec.truncated
    steps = np.array([-1 if c is None or c["step"] is None else c["step"] for c in rec.control])
    sp = np.array([[np.nan if v is None else v for v in c["setpoint_rad"]] for c in rec.control], dtype=float)
    ang = rec.angles_rad
    for k in (1,):
        first = np.flatnonzero(steps == k)[0]
        t_switch = rec.t_s[first]
        window = (rec.t_s >= t_switch - 0.5) & (rec.t_s < t_switch)
        targets = sp[first - 1]
        err = np.abs(ang[window] - targets)[:, ~np.isnan(targets)]
        assert np.degrees(err).max() <= 5.0  # every targeted hinge within tolerance for the whole settle time
    lat = result.latency_s
    assert lat.size > 100


def test_pause_holds_the_step(rig):
    r = rig()
    timer = threading.Timer(0.3, r.ctl.pause)
    timer.start()
    resumer = threading.Timer(3.5, r.ctl.resume)
    resumer.start()
    result = r.run(program([40.0, 0.0, 0.0]))
    assert result.ok
    rec = read_recording(r.path)
    paused = np.array([bool(c and c.get("paused")) for c in rec.control])
    settled = np.array([bool(c and c.get("event") and "settled" in c["event"]) for c in rec.control])
    assert paused.any() and settled.any()
    assert np.flatnonzero(settled)[0] > np.flatnonzero(paused)[-1]  # never moved on while paused


def test_pty_closed_mid_run(rig):
    r = rig()
    t_fault = {}

    def unplug() -> None:
        r.robot.unplug()
        t_fault["t"] = time.monotonic()  # the pty is closed from here

    threading.Timer(1.5, unplug).start()
    result = r.run(program([90.0, 90.0, 0.0]))
    assert result.status == "aborted" and result.reason in ("serial", "sensor"), result.message
    assert "serial" in result.message or "sensor" in result.message
    assert r.off_within(t_fault["t"]) <= 0.1
    rec = read_recording(r.path)
    assert len(rec) > 100 and "aborted" in (rec.control[-1] or {}).get("event", "")


@pytest.mark.parametrize("fault", ["stuck", "HI", "LO"])
def test_sensor_fault_aborts_with_heaters_off(rig, fault):
    r = rig()
    t_fault = {}

    def inject() -> None:
        if fault == "stuck":
            r.robot.stick_channel(1)
        else:
            r.robot.saturate_channel(1, fault)
        t_fault["t"] = time.monotonic()

    # Mid-fold: the fold to 80 deg settled in 1.27 s once on a fresh CI run, before a fault at 1.5 s.
    threading.Timer(0.8, inject).start()
    result = r.run(program([80.0, 80.0, 0.0]))
    assert result.reason == "sensor", result.message
    assert "channel 1 (hinge 1)" in result.message
    assert ("stuck" if fault == "stuck" else fault) in result.message
    delay = 0.5 if fault == "stuck" else 0.0  # a stuck channel is only recognised after stuck_s
    assert r.off_within(t_fault["t"] + delay) <= 0.1
    assert not read_recording(r.path).truncated


def test_hinge_that_cannot_reach_its_target(rig):
    r = rig(strength=[1.0, 0.15, 1.0])  # a failing actuator on hinge 1
    result = r.run(program([0.0, 120.0, 0.0], timeout_s=20.0))
    assert result.reason in ("unreachable", "timeout"), result.message
    assert "hinge 1" in result.message and "limit" in result.message
    assert r.robot.duty_permille == (0, 0, 0)


def test_target_below_the_spring_is_refused_before_heating(rig):
    r = rig()
    with pytest.raises(ControlAbort, match="unreachable one way"):
        r.run(program([-30.0, 0.0, 0.0]))
    assert not any(c.duty_permille for c in r.robot.duty_log if any(c.duty_permille))


def test_board_watchdog_stops_a_killed_controller(tmp_path):
    with SimulatedRobot("tetra4", seed=5) as robot:
        cal = tmp_path / "cal.json"
        robot.true_calibration().save(cal)
        prog = tmp_path / "prog.json"
        held = program([100.0, 100.0, 100.0])
        held.steps[0].settle_s = 20.0  # still holding when it is killed
        held.save(prog)
        env = {**os.environ}
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "origami",
                "run",
                str(prog),
                "--port",
                robot.link_path,
                "--calibration",
                str(cal),
                "--headless",
                "--out",
                str(tmp_path),
            ],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        try:
            deadline = time.monotonic() + 20
            while not any(robot.duty_permille) and time.monotonic() < deadline:
                time.sleep(0.01)
            assert any(robot.duty_permille), "the controller never heated"
            time.sleep(1.5)  # holding the fold: every heater steadily on
            while not all(robot.duty_permille) and time.monotonic() < deadline:
                time.sleep(0.001)
            t_kill = time.monotonic()
            proc.send_signal(signal.SIGKILL)
            proc.wait(5)
            while any(robot.duty_permille) and time.monotonic() < t_kill + 2:
                time.sleep(0.002)
            off = [c for c in robot.duty_log if c.time_s >= t_kill and not any(c.duty_permille)]
            assert off and off[0].cause == "watchdog"
            assert off[0].time_s - t_kill <= 0.1
            assert robot.stats.watchdog_trips >= 1
        finally:
            if proc.poll() is None:
                proc.kill()
        rec = read_recording(tmp_path / "prog.jsonl")
        assert len(rec) > 50  # the recording up to the kill is intact (at most a cut last line)


def test_board_rejects_over_range_duty_and_errors_are_clear():
    with SimulatedRobot("tetra4") as robot, SerialReader(robot.link_path) as reader:
        assert reader.wait_connected(2.0)
        with pytest.raises(protocol.CommandError, match="channel"):
            reader.set_duty(5, 0.5)
        with pytest.raises(ValueError):
            protocol.cmd_set_duty(0, 1.5)
