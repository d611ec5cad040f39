"""Recordings: round trip, crash safety (SIGKILL mid-stream), truncated tails, FOLD animation export."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import origami
from origami.recording import Recorder, read_recording, to_fold_animation


@pytest.fixture(scope="module")
def sheet16():
    pat = origami.load_pattern("sheet16")
    return pat, origami.Kinematics(pat)


def _write(path, pat, n, rng, **kwargs):
    frames = []
    with Recorder.for_pattern(path, pat, "sheet16", **kwargs) as rec:
        c = len(rec.channels)
        for k in range(n):
            raw = 350.0 + rng.normal(0, 0.01, c)
            filt = raw.copy()
            angles = rng.uniform(-1.5, 1.5, pat.n_hinges)
            flags = (np.abs(angles) > 1.4).astype(np.int64)
            if k == 1:
                raw[0] = np.nan
                angles[2] = np.nan
            seq = rec.write(0.01 * k, raw_ohm=raw, filtered_ohm=filt, angles_rad=angles, flags=flags)
            assert seq == k
            frames.append((raw, filt, angles, flags))
    return frames


def test_round_trip(tmp_path, sheet16):
    pat, _ = sheet16
    path = tmp_path / "r.jsonl"
    frames = _write(path, pat, 10, np.random.default_rng(1))
    rec = read_recording(path)
    assert not rec.truncated and len(rec) == 10
    assert rec.header["format"] == "origami-recording" and rec.header["version"] == 1
    assert rec.pattern_name == "sheet16" and rec.channels == list(range(20))
    assert rec.header["units"]["raw_ohm"] == "ohm" and rec.header["units"]["angles_rad"] == "rad"
    np.testing.assert_array_equal(rec.seq, np.arange(10))
    np.testing.assert_allclose(rec.t_s, 0.01 * np.arange(10))
    np.testing.assert_array_equal(rec.raw_ohm, np.array([f[0] for f in frames]))  # NaN compares equal here
    np.testing.assert_array_equal(rec.filtered_ohm, np.array([f[1] for f in frames]))
    np.testing.assert_array_equal(rec.angles_rad, np.array([f[2] for f in frames]))
    np.testing.assert_array_equal(rec.flags, np.array([f[3] for f in frames]))
    lines = path.read_text().splitlines()
    assert len(lines) == 11
    frame1 = json.loads(lines[2])
    assert frame1["raw_ohm"][0] is None and frame1["angles_rad"][2] is None
    assert set(frame1) == {"t_s", "seq", "raw_ohm", "filtered_ohm", "angles_rad", "flags"}


def test_every_frame_is_on_disk_before_close(tmp_path, sheet16):
    pat, _ = sheet16
    path = tmp_path / "live.jsonl"
    rec = Recorder.for_pattern(path, pat, "sheet16", fsync_interval_s=None)
    for k in range(3):
        rec.write(k, raw_ohm=np.ones(20))
        assert len(read_recording(path)) == k + 1  # another reader sees it at once
    rec.close()
    rec.close()


SIGKILL_WRITER = textwrap.dedent(
    """
    import sys, time
    import numpy as np
    from origami.recording import Recorder
    rec = Recorder(sys.argv[1], pattern_name="sheet16", channels=range(20), n_hinges=20,
                   fsync_interval_s=0.05)
    rng = np.random.default_rng(0)
    k = 0
    while True:
        rec.write(time.monotonic(), raw_ohm=rng.normal(350, 1, 20), filtered_ohm=rng.normal(350, 1, 20),
                  angles_rad=rng.uniform(-3, 3, 20), flags=np.zeros(20, int))
        print(k, flush=True)
        k += 1
    """
)


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs SIGKILL")
def test_sigkill_mid_stream_loses_at_most_the_last_frame(tmp_path):
    path = tmp_path / "killed.jsonl"
    proc = subprocess.Popen(
        [sys.executable, "-c", SIGKILL_WRITER, str(path)], stdout=subprocess.PIPE, text=True
    )
    try:
        acknowledged = -1
        while acknowledged < 300:
            line = proc.stdout.readline()
            assert line, "the writer died early"
            acknowledged = int(line)
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        proc.stdout.close()
    assert proc.returncode == -signal.SIGKILL
    rec = read_recording(path)
    # Every frame the writer finished is there (it may have finished more after its last print), in order.
    assert len(rec) >= acknowledged + 1
    np.testing.assert_array_equal(rec.seq, np.arange(len(rec)))
    assert np.all(np.isfinite(rec.angles_rad))


def test_truncated_last_line_is_tolerated_and_reported(tmp_path, sheet16):
    pat, _ = sheet16
    path = tmp_path / "t.jsonl"
    _write(path, pat, 5, np.random.default_rng(2))
    data = path.read_bytes()
    path.write_bytes(data[:-40])  # cut into the last frame
    rec = read_recording(path)
    assert rec.truncated and rec.truncated_line == 6 and len(rec) == 4
    np.testing.assert_array_equal(rec.seq, np.arange(4))
    path.write_bytes(data[:-1])  # only the newline is missing: the frame is whole, so kept
    rec = read_recording(path)
    assert not rec.truncated and len(rec) == 5


def test_corruption_before_the_end_raises(tmp_path, sheet16):
    pat, _ = sheet16
    path = tmp_path / "c.jsonl"
    _write(path, pat, 4, np.random.default_rng(3))
    lines = path.read_bytes().split(b"\n")
    lines[2] = lines[2][:30]
    path.write_bytes(b"\n".join(lines))
    with pytest.raises(ValueError, match=r"c\.jsonl:3: not a valid frame line"):
        read_recording(path)
    path.write_text('{"format": "something else"}\n')
    with pytest.raises(ValueError, match="not an origami-recording file"):
        read_recording(path)
    path.write_text("")
    with pytest.raises(ValueError, match="empty file"):
        read_recording(path)


def test_recorder_validates_input(tmp_path, sheet16):
    pat, _ = sheet16
    path = tmp_path / "v.jsonl"
    with Recorder.for_pattern(path, pat, "sheet16") as rec:
        with pytest.raises(ValueError, match=r"raw_ohm must have shape \(20,\)"):
            rec.write(0.0, raw_ohm=np.ones(3))
        with pytest.raises(ValueError, match=r"angles_rad must have shape \(20,\)"):
            rec.write(0.0, raw_ohm=np.ones(20), angles_rad=np.ones(2))
        with pytest.raises(ValueError, match="flags must be integers"):
            rec.write(0.0, raw_ohm=np.ones(20), flags=np.full(20, 0.5))
        with pytest.raises(ValueError, match="t_s must be finite"):
            rec.write(float("nan"), raw_ohm=np.ones(20))
        rec.write(0.0, raw_ohm=np.ones(20), flags=np.ones(20, bool))
    assert read_recording(path).flags.tolist() == [[1] * 20]
    with pytest.raises(FileExistsError):
        Recorder.for_pattern(path, pat, "sheet16")
    with pytest.raises(ValueError, match="channels must be distinct"):
        Recorder(tmp_path / "w.jsonl", pattern_name="x", channels=[0, 0], n_hinges=1)
    with pytest.raises(ValueError, match="fsync_interval_s"):
        Recorder(tmp_path / "w.jsonl", pattern_name="x", channels=[0], n_hinges=1, fsync_interval_s=-1)
    with pytest.raises(ValueError, match="closed"):
        rec.write(0.0, raw_ohm=np.ones(20))


def test_fold_animation_round_trips(tmp_path, sheet16):
    pat, kin = sheet16
    path = tmp_path / "anim.jsonl"
    rng = np.random.default_rng(4)
    # FOLD frames share vertices between tiles, so a frame can only hold a consistent (closing) state:
    # record what the consistent reconstruction gives for noisy readings.
    angles = kin.reconstruct(rng.uniform(-1.0, 1.0, (6, pat.n_hinges)))
    assert np.abs(kin.closure_residual(angles)).max() < 1e-8
    with Recorder.for_pattern(path, pat, "sheet16") as rec:
        for k, a in enumerate(angles):
            rec.write(0.1 * k, raw_ohm=np.full(20, 350.0), filtered_ohm=np.full(20, 350.0), angles_rad=a)
    fold = to_fold_animation(path, pat, kin)
    assert len(fold["file_frames"]) == 6
    out = origami.save_fold(tmp_path / "anim.fold", fold)
    data = json.loads(out.read_text())
    tree = np.setdiff1d(np.arange(pat.n_hinges), kin.loop_hinges)
    assert len(tree) > 0
    for k in (0, 3, 5):
        fr = data["file_frames"][k]
        assert (
            fr["frame_classes"] == ["foldedForm"] and fr["frame_parent"] == 0 and fr["frame_inherit"] is True
        )
        assert fr["frame_origami:seq"] == k
        folded = origami.Pattern.from_fold(data, frame=k + 1)
        measured = folded.measured_fold_angles()
        np.testing.assert_allclose(measured[tree], angles[k][tree], atol=1e-6)
        np.testing.assert_allclose(measured, angles[k], atol=1e-5)  # loop hinges too: the state closes
        # vertices in the pattern's unit (mm for sheet16)
        np.testing.assert_allclose(
            np.array(fr["vertices_coords"]) * pat.unit_scale_m, kin.fold(angles[k]), atol=1e-12
        )


def test_fold_animation_nan_policy(tmp_path, sheet16):
    pat, kin = sheet16
    path = tmp_path / "nan.jsonl"
    a = np.full(pat.n_hinges, 0.3)
    with Recorder.for_pattern(path, pat, "sheet16") as rec:
        rec.write(0.0, raw_ohm=np.ones(20), angles_rad=a)
        b = a.copy()
        b[4] = np.nan
        rec.write(0.1, raw_ohm=np.ones(20), angles_rad=b)
    rec = read_recording(path)
    with pytest.raises(ValueError, match=r"recorded frame 1 \(seq 1\) has no angle for hinge 4"):
        to_fold_animation(rec, pat, kin)
    fold = to_fold_animation(rec, pat, kin, nan="previous")
    edge = int(pat.hinge_edges[4])
    assert fold["file_frames"][1]["edges_foldAngle"][edge] == pytest.approx(np.degrees(0.3))
    fold = to_fold_animation(rec, pat, kin, nan="zero")
    assert fold["file_frames"][1]["edges_foldAngle"][edge] == 0.0
    with pytest.raises(ValueError, match="nan must be"):
        to_fold_animation(rec, pat, kin, nan="skip")
    tetra = origami.load_pattern("tetra4")
    with pytest.raises(ValueError):
        to_fold_animation(rec, tetra, origami.Kinematics(tetra))
