"""Interaction mode 1 end to end: the simulated board on a real pty, `origami reconstruct` reading it
through pyserial, a real meshcat server showing it, and the recording it writes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import origami
from origami import cli
from origami.calibration import CalibrationDB, ChannelCalibration
from origami.live import FLAG_CLAMPED, SensorPipeline
from origami.recording import read_recording
from origami.simdevice import SimulatedSheet


def test_reconstruct_command_over_a_pty(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    sim = SimulatedSheet("sheet16", "half_fold", seed=3, autostream_hz=30)
    try:
        db = sim.true_calibration().save(tmp_path / "cal.json")
        rec = tmp_path / "rec.jsonl"
        argv = ["reconstruct", "--pattern", "sheet16", "--port", sim.link_path, "--calibration", str(db)]
        status = cli.main([*argv, "--frames", "150", "--record", str(rec)])
        out = capsys.readouterr().out
        assert status == 0, out
        assert "150 at" in out and "fps" in out and "ms max" in out and "view      http://127.0.0.1" in out
        truth = dict(sim.true_angles)
    finally:
        sim.close()
    recording = read_recording(rec)
    assert len(recording.seq) == 150 and not recording.truncated
    # Where the sheet has held still for longer than the moving average (20 frames), the shape matches
    # the truth within the sensors' hysteresis half-band (4.5 % of 90 deg) and the filtered noise, and
    # the error stays within the paper's 5 deg peak to peak. (While moving, the filter's lag dominates.)
    seqs = [int(s) for s in recording.seq]
    held = [
        i
        for i, s in enumerate(seqs)
        if all(s - k in truth and np.array_equal(truth[s - k], truth[s]) for k in range(25))
    ]
    assert len(held) >= 20
    errors = np.degrees(np.array([recording.angles_rad[i] - truth[seqs[i]] for i in held]))
    assert np.abs(errors).max() < 4.5 + 3.0
    assert np.ptp(errors, axis=0).max() < 5.0
    # Every recorded frame closes its loops: it was reconstructed consistently.
    kin = origami.Kinematics(origami.load_pattern("sheet16"))
    assert np.abs(kin.closure_residual(recording.angles_rad)).max() < 1e-5

    fold_path = tmp_path / "anim.fold"
    assert cli.main(["export-recording", str(rec), "--pattern", "sheet16", "-o", str(fold_path)]) == 0
    anim = json.loads(fold_path.read_text())
    assert len(anim["file_frames"]) == 150


def test_pipeline_clamps_and_flags_beyond_limits() -> None:
    pat = origami.load_pattern("tetra4")  # SMA hinges limited to [0, 180] deg
    db = CalibrationDB()
    for ch in range(3):
        db.set("d", ch, ChannelCalibration(120.0, 0.344, 0.344, 0.344, 0.0, 0.0, 0.0, (0.0, 3.0), 0))
    pipe = SensorPipeline(pat, db, "d", window=1)
    result = pipe.process(np.array([120.0 - 0.344 * 0.5, 120.0 + 0.344 * 1.0, np.nan]))
    assert result.measured_rad[0] == 0.0 and result.flags[0] & FLAG_CLAMPED
    assert result.measured_rad[1] == pytest.approx(1.0)
    assert result.flags[2] & 2  # no reading: the last good value (R0, flat) is used


def test_reconstruct_without_a_calibration_says_how_to_make_one(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    missing = tmp_path / "none.json"
    argv = ["reconstruct", "--pattern", "sheet16", "--port", "/dev/null", "--calibration", str(missing)]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert "no calibration database" in err and "origami calibrate" in err
