"""``origami tune`` against the simulated robot over a real pty: the relay test identifies the hinge at its
operating point, the proposed gains reach the check's target and settle, and the gains file is written."""

from __future__ import annotations

import json
import math
import re

import pytest

from origami.cli import main
from origami.simrobot import SimulatedRobot
from origami.tune import relay_gains


def test_relay_gains_rule():
    g = relay_gains(0.5, 1.5, max_duty=0.5)
    assert (g.kp, g.ki, g.kd, g.max_duty) == (0.225, 0.18, 0.0, 0.5)
    with pytest.raises(ValueError):
        relay_gains(0.0, 1.5)


def test_tune_proposes_gains_that_reach_their_target(tmp_path, capsys):
    robot = SimulatedRobot("tetra4", seed=3)
    try:
        cal = tmp_path / "cal.json"
        robot.true_calibration().save(cal)
        out = tmp_path / "gains.json"
        argv = ["tune", "--port", str(robot.link_path), "--pattern", "tetra4", "--calibration", str(cal)]
        status = main([*argv, "--hinge", "0", "--check-deg", "60", "--cool-s", "4", "--write", str(out)])
    finally:
        robot.close()
    text = capsys.readouterr().out
    assert status == 0, text

    relay = re.search(r"cycles, amplitude ([\d.]+) deg, period Pu ([\d.]+) s, Ku ([\d.]+) duty/rad", text)
    assert relay, text
    amplitude, period, ku = map(float, relay.groups())
    assert 2.0 < amplitude < 45.0 and 0.3 < period < 10.0 and ku > 0

    check = re.search(
        r"check     ok: (-?[\d.]+) -> 60 deg: overshoot ([\d.]+) deg, settling time ([\d.]+) s "
        r"\(within 3 deg\), steady error ([-+][\d.]+) deg",
        text,
    )
    assert check, text
    start, overshoot, settle, steady = map(float, check.groups())
    assert start < 30.0, "the check starts from the cooled hinge, well below its target"
    assert abs(steady) <= 5.0
    assert overshoot < 15.0 and math.isfinite(settle)

    gains = json.loads(out.read_text())["gains"]
    assert gains[1:] == [None] * (len(gains) - 1)
    assert gains[0]["kp"] == pytest.approx(0.45 * ku, rel=0.02) and gains[0]["kd"] == 0.0
    assert gains[0]["ki"] == pytest.approx(gains[0]["kp"] * 1.2 / period, rel=0.02)


def test_tuned_gains_bring_the_mechanical_noise_below_5_deg(tmp_path, capsys):
    """The paper (sec. 4.4): the module-to-module "mechanical noise" can be brought under 5 deg by tuning.
    The demo program with the default gains swings by well over 10 deg where a hinge folds to 60 deg from
    flat; with the gains ``origami tune`` proposes for each hinge, every step's swing is under 5 deg."""
    from origami.controller import read_controller
    from origami.demo import demo

    gains = tmp_path / "gains.json"
    robot = SimulatedRobot("tetra4", seed=0)  # the robot `origami demo` starts
    try:
        cal = tmp_path / "cal.json"
        robot.true_calibration().save(cal)
        argv = ["tune", "--port", str(robot.link_path), "--pattern", "tetra4", "--calibration", str(cal)]
        for hinge in range(3):
            status = main(
                [*argv, "--hinge", str(hinge), "--check-deg", "60", "--cool-s", "4", "--write", str(gains)]
            )
            assert status == 0, capsys.readouterr().out
    finally:
        robot.close()
    entries = json.loads(gains.read_text())["gains"]
    assert all(e is not None and e["kd"] == 0.0 for e in entries)  # one file, built up hinge by hinge

    untuned, _, _ = demo(headless=True, out_dir=tmp_path / "untuned", progress=None)
    tuned, _, _ = demo(
        headless=True, out_dir=tmp_path / "tuned", progress=None, controller=read_controller(gains)
    )
    assert untuned.ok and tuned.ok, (untuned.table(), tuned.table())
    assert max(s.swing_deg for s in untuned.steps) > 10.0, untuned.table()
    assert max(s.swing_deg for s in tuned.steps) < 5.0, tuned.table()
