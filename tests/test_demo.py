"""``origami demo --headless``: the paper's experiments on the simulated robot, end to end."""

from __future__ import annotations

import subprocess
import sys

import numpy as np

from origami.recording import read_recording


def test_demo_headless_reaches_every_paper_target(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "origami", "demo", "--headless", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    out = proc.stdout
    assert "Fig. 12a" in out and "Fig. 13 step 5" in out and "result    done" in out
    rows = [line.split() for line in out.splitlines() if line[:4].strip().isdigit() and " ok " in line]
    assert len(rows) == 9
    assert (tmp_path / "demo.png").stat().st_size > 10_000
    rec = read_recording(tmp_path / "demo.jsonl")
    assert not rec.truncated
    # Every paper step (not the return-to-flat ones) within 5 deg over its settle window, from the recording.
    steps = np.array([-1 if c is None or c.get("step") is None else c["step"] for c in rec.control])
    for k in (0, 2, 4, 5, 6, 7, 8):
        idx = np.flatnonzero(steps == k)
        targets = rec.header["metadata"]["program"]["steps"][k]["targets_deg"]  # this step's own targets
        sp = np.radians([np.nan if v is None else v for v in targets])
        held = rec.control[idx[-1]]["settled_s"]  # the settle window the sequencer counted
        assert held >= 0.95
        tail = rec.t_s[idx] >= rec.t_s[idx[-1]] - held
        err = np.degrees(np.abs(rec.angles_rad[idx][tail] - sp))
        assert np.nanmax(err) <= 5.0, (k, np.nanmax(err))


def test_demo_headless_dual_tetra_closes_both_tetrahedra(tmp_path):
    """Fig. 14 on the simulated robot: each module folds its free flaps, then the two joined flaps close
    both tetrahedra together; every step within 5 deg of its own targets over its settle window."""
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "origami",
            "demo",
            "--headless",
            "--pattern",
            "dual_tetra",
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    out = proc.stdout
    assert "Fig. 14: the joined flaps close both tetrahedra" in out and "result    done" in out
    rows = [line.split() for line in out.splitlines() if line[:4].strip().isdigit() and " ok " in line]
    assert len(rows) == 3
    rec = read_recording(tmp_path / "demo.jsonl")
    assert not rec.truncated
    program = rec.header["metadata"]["program"]
    final = program["steps"][-1]["targets_deg"]
    assert final[:6] == [109.5] * 6 and final[6] is None  # both tetrahedra; the joining hinge is passive
    steps = np.array([-1 if c is None or c.get("step") is None else c["step"] for c in rec.control])
    for k, step in enumerate(program["steps"]):
        idx = np.flatnonzero(steps == k)
        sp = np.radians([np.nan if v is None else v for v in step["targets_deg"]])
        held = rec.control[idx[-1]]["settled_s"]
        assert held >= 0.95
        tail = rec.t_s[idx] >= rec.t_s[idx[-1]] - held
        err = np.degrees(np.abs(rec.angles_rad[idx][tail] - sp))
        assert np.nanmax(err) <= 5.0, (k, np.nanmax(err))
    assert np.all(np.isfinite(rec.angles_rad[:, 6]))  # the passive joining hinge is read throughout
