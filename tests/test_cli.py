"""The command line, run as a user runs it: the installed `origami` script in a subprocess."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import origami

TETRA_CLOSING_DEG = 180.0 - np.degrees(np.arccos(1.0 / 3.0))


def run(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    exe = shutil.which("origami")
    cmd = [exe, *args] if exe else [sys.executable, "-m", "origami", *args]
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=120)


def test_fold_writes_folded_form_frame_and_obj(tmp_path: Path) -> None:
    result = run("fold", "tetra4", "-o", "out/tetra", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "4 tiles, 3 hinges" in result.stdout
    assert "+109.47" in result.stdout

    fold = json.loads((tmp_path / "out/tetra.fold").read_text())
    frame = fold["file_frames"][-1]
    assert frame["frame_classes"] == ["foldedForm"]
    assert frame["frame_parent"] == 0 and frame["frame_inherit"] is True
    # The written frame is a FOLD folded form that loads back; its own geometry measures the closing angle.
    folded = origami.load_pattern(tmp_path / "out/tetra.fold", frame=len(fold["file_frames"]))
    assert not folded.is_flat
    np.testing.assert_allclose(np.degrees(folded.measured_fold_angles()), TETRA_CLOSING_DEG, atol=1e-9)
    # The three net corners meet at the apex.
    coords = folded.vertices
    corner_spread = [np.linalg.norm(coords[i] - coords[j]) for i in range(6) for j in range(i)]
    assert sum(d < 1e-9 for d in corner_spread) == 3

    obj = (tmp_path / "out/tetra.obj").read_text().splitlines()
    v = np.array([[float(x) for x in line.split()[1:]] for line in obj if line.startswith("v ")])
    f = [line for line in obj if line.startswith("f ")]
    assert v.shape == (6, 3) and len(f) == 4
    np.testing.assert_allclose(v, coords, atol=1e-9)


def test_fold_with_explicit_angles_and_info(tmp_path: Path) -> None:
    result = run("fold", "cube", "--angles-deg", "90", "90", "90", "90", "90", "-o", "cube", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "30.00 x 30.00 x 30.00 mm" in result.stdout
    info = run("info", "sheet16", cwd=tmp_path)
    assert info.returncode == 0, info.stderr
    assert "20 hinges" in info.stdout and "5 loop hinge(s)" in info.stdout


def test_bad_input_is_a_clear_error(tmp_path: Path) -> None:
    bad = tmp_path / "bad.fold"
    bad.write_text('{"vertices_coords": [[0,0],[1,0],[0,1]], "faces_vertices": [[0,1,5]]}')
    result = run("fold", str(bad), cwd=tmp_path)
    assert result.returncode == 2
    assert "bad.fold: face 0: vertex index 5 is out of range (3 vertices)" in result.stderr
    wrong = run("fold", "tetra4", "--angles-deg", "1", "2", cwd=tmp_path)
    assert wrong.returncode != 0 and "3 hinges" in wrong.stderr
    missing = run("info", "no_such_pattern", cwd=tmp_path)
    assert missing.returncode == 2 and "not a file nor a bundled pattern" in missing.stderr


@pytest.mark.parametrize("name", origami.bundled_patterns())
def test_every_bundled_pattern_folds(tmp_path: Path, name: str) -> None:
    result = run("fold", name, "-o", name, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / f"{name}.obj").is_file()
