"""Tests of folding programs (`origami.Program`), their FOLD diagrams export, the Fig. 13 plot, and the
`origami segment` and `origami program` commands on recordings written by `origami.recording.Recorder`."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import origami
from origami import Program, ProgramError
from origami.cli import main
from origami.demonstration import TETRAHEDRON_CLOSED_RAD, TETRAHEDRON_SCENARIO, human_demonstration
from origami.program import hinge_checksum
from origami.recording import Recorder

DOC = Path(__file__).resolve().parents[1] / "docs" / "segmenter.md"
CLOSED_DEG = math.degrees(TETRAHEDRON_CLOSED_RAD)


@pytest.fixture(scope="module")
def tetra() -> origami.Pattern:
    return origami.load_pattern("tetra4")


@pytest.fixture(scope="module")
def demo() -> origami.demonstration.Demonstration:
    return human_demonstration(TETRAHEDRON_SCENARIO, 3, rate_hz=30.0, seed=4)


@pytest.fixture
def program(tetra: origami.Pattern, demo: origami.demonstration.Demonstration) -> Program:
    seg = origami.Segmenter(3)
    steps = seg.push_batch(demo.t_s, demo.angles_rad)
    return Program.from_steps(steps, tetra, pattern_name="tetra4", start_rad=seg.initial)


def write_recording(
    path: Path, demo: origami.demonstration.Demonstration, pattern_name: str = "tetra4"
) -> Path:
    pat = origami.load_pattern("tetra4")
    with Recorder.for_pattern(path, pat, pattern_name) as rec:
        for t, a in zip(demo.t_s, demo.angles_rad, strict=True):
            rec.write(float(t), raw_ohm=np.zeros(3), angles_rad=a)
    return path


# ----------------------------------------------------------------------------------------------------------
# The program and its file
# ----------------------------------------------------------------------------------------------------------


def test_from_steps_round_trips_through_the_file(program: Program, tmp_path: Path) -> None:
    assert [s.moved for s in program.steps] == [[2], [0, 1], [0], [1], [2]]
    assert program.steps[-1].targets_deg == pytest.approx([CLOSED_DEG] * 3, abs=1.0)
    path = program.save(tmp_path / "p.json")
    d = json.loads(path.read_text())
    assert (d["format"], d["version"], d["units"]) == ("origami-program", 1, {"angles": "deg", "times": "s"})
    assert d["pattern"]["name"] == "tetra4" and d["pattern"]["n_hinges"] == 3
    assert d["segmenter"] == {"preset": "expert", "trigger_deg": 5.0, "band_deg": 1.5, "settle_s": 0.5}
    step = d["steps"][1]
    assert set(step) == {"targets_deg", "moved", "tolerance_deg", "settle_s", "timeout_s", "demonstrated"}
    assert (step["tolerance_deg"], step["settle_s"], step["timeout_s"]) == (1.5, 0.5, 30.0)
    # Readable: degrees to 0.001, one line per short array.
    assert all(round(x, 3) == x for x in step["targets_deg"])
    assert re.search(r'^      "targets_deg": \[[-\d., ]+\],$', path.read_text(), flags=re.M)
    back = Program.load(path)
    assert back == program
    assert back.dumps() == path.read_text()


def test_hinge_checksum_is_the_documented_sha256(tetra: origami.Pattern) -> None:
    import hashlib

    edges = tetra.edges
    text = "origami-hinges/1\n3\n" + "".join(f"{e} {edges[e][0]} {edges[e][1]}\n" for e in tetra.hinge_edges)
    assert hinge_checksum(tetra) == "sha256:" + hashlib.sha256(text.encode()).hexdigest()
    assert hinge_checksum(origami.load_pattern("cube")) != hinge_checksum(tetra)


@pytest.mark.parametrize(
    ("edit", "path", "message"),
    [
        (lambda d: d.update(format="x"), "format", "must be 'origami-program'"),
        (lambda d: d.update(version=2), "version", "unsupported program version 2"),
        (lambda d: d["pattern"].pop("hinge_checksum"), "pattern.hinge_checksum", "is missing"),
        (
            lambda d: d["steps"][2]["targets_deg"].__setitem__(1, "90"),
            "steps[2].targets_deg[1]",
            "must be a number",
        ),
        (
            lambda d: d["steps"][2]["targets_deg"].pop(),
            "steps[2].targets_deg",
            "has 2 values; the pattern has 3",
        ),
        (lambda d: d["steps"][0]["targets_deg"].__setitem__(0, 270.0), "steps[0].targets_deg[0]", "outside"),
        (lambda d: d["steps"][3].update(settle_s=-1), "steps[3].settle_s", "must be > 0"),
        (lambda d: d["steps"][3].update(timeout_s=True), "steps[3].timeout_s", "must be a number"),
        (lambda d: d["steps"][1]["moved"].append(7), "steps[1].moved[2]", "hinge index in 0..2"),
        (lambda d: d["segmenter"].update(band_deg=0), "segmenter.band_deg", "must be > 0"),
        (lambda d: d["steps"].__setitem__(4, []), "steps[4]", "a step must be an object"),
        (lambda d: d.update(start_deg=[0, 0]), "start_deg", "has 2 values"),
    ],
)
def test_loading_names_the_bad_field(program: Program, tmp_path: Path, edit, path: str, message: str) -> None:
    d = program.to_dict()
    edit(d)
    f = tmp_path / "bad.json"
    f.write_text(json.dumps(d))
    with pytest.raises(ProgramError, match=re.escape(message)) as e:
        Program.load(f)
    assert e.value.path == path
    assert str(e.value).startswith(f"{f}: {path}: ")
    assert isinstance(e.value, origami.OrigamiError) and isinstance(e.value, ValueError)


def test_invalid_json_names_line_and_column(tmp_path: Path) -> None:
    f = tmp_path / "broken.json"
    f.write_text('{"format": "origami-program",\n "version": 1,,}')
    with pytest.raises(ProgramError, match=r"broken.json: invalid JSON at line 2, column 15"):
        Program.load(f)


def test_validate_against_the_pattern(program: Program, tetra: origami.Pattern) -> None:
    program.validate(tetra)
    program.steps[1].targets_deg[0] = -10.0  # tetra4's hinges are limited to [0, 180] deg
    with pytest.raises(ProgramError, match=r"-10 deg is outside hinge 0's limits \[0, 180\] deg") as e:
        program.validate(tetra)
    assert e.value.path == "steps[1].targets_deg[0]"
    with pytest.raises(ProgramError, match="for 3 hinges, the pattern has 5"):
        program.validate(origami.load_pattern("cube"))
    other = Program.from_dict(
        {**program.to_dict(), "pattern": {**program.to_dict()["pattern"], "hinge_checksum": "sha256:0"}}
    )
    with pytest.raises(ProgramError, match="another hinge numbering") as e:
        other.validate(tetra)
    assert e.value.path == "pattern.hinge_checksum"


def test_set_points_within_the_band_of_a_limit_go_onto_it(tetra: origami.Pattern) -> None:
    t = np.arange(0, 4, 0.01)
    a = np.zeros((len(t), 3))
    a[:, 0] = -0.01  # resting just below hinge 0's lower limit of 0 (0.57 deg under it)
    a[t > 2, 1] = 1.0
    seg = origami.Segmenter(3)
    steps = seg.push_batch(t, a)
    p = Program.from_steps(steps, tetra, pattern_name="tetra4", start_rad=seg.initial)
    assert p.start_deg == [0.0, 0.0, 0.0] and p.steps[0].targets_deg[0] == 0.0
    p.validate(tetra)
    a[:, 0] = -0.1  # 5.7 deg under: not noise
    steps = origami.segment(t, a)
    with pytest.raises(ProgramError, match="outside hinge 0's limits"):
        Program.from_steps(steps, tetra, pattern_name="tetra4").validate(tetra)


def test_editing(program: Program, tetra: origami.Pattern) -> None:
    first = [s.targets_deg for s in program.steps]
    step = program.insert(5, [CLOSED_DEG, CLOSED_DEG, None], timeout_s=60.0)
    assert step.moved == [] and step.timeout_s == 60.0 and step.tolerance_deg == 1.5
    program.insert(0, [30.0, None, None])
    assert program.steps[0].moved == [0]
    assert len(program.steps) == 7
    assert program.delete(0).targets_deg == [30.0, None, None]
    program.delete(5)
    assert [s.targets_deg for s in program.steps] == first
    program.move(4, 0)  # the closed pose first: every hinge moves in it, and in the next step again
    assert program.steps[0].moved == [0, 1, 2] and program.steps[1].moved == [0, 1, 2]
    program.move(0, 4)
    assert [s.moved for s in program.steps] == [[2], [0, 1], [0], [1], [2]]
    program.retime(2, settle_s=2.0)
    program.retime(timeout_s=45.0, tolerance_deg=3.0)
    assert [s.settle_s for s in program.steps] == [0.5, 0.5, 2.0, 0.5, 0.5]
    assert {(s.timeout_s, s.tolerance_deg) for s in program.steps} == {(45.0, 3.0)}
    program.validate(tetra)
    with pytest.raises(ProgramError, match=r"step index 5 is out of range: valid indices are 0..4"):
        program.delete(5)
    with pytest.raises(ProgramError, match=r"steps\[0\].targets_deg: has 2 values"):
        program.insert(0, [1.0, 2.0])
    with pytest.raises(ProgramError, match=r"steps\[2\].settle_s: must be > 0"):
        program.retime(2, settle_s=0.0)


def test_poses_carry_null_targets(program: Program) -> None:
    program.insert(0, [None, 20.0, None])
    poses = np.degrees(program.poses_rad())
    np.testing.assert_allclose(poses[0], [program.start_deg[0], 20.0, program.start_deg[2]])
    np.testing.assert_allclose(poses[-1], [CLOSED_DEG] * 3, atol=1.0)


def test_fold_diagrams_one_frame_per_step(program: Program, tetra: origami.Pattern) -> None:
    fold = program.to_fold_diagrams(tetra)
    assert fold["file_classes"] == ["diagrams"]
    assert len(fold["file_frames"]) == 5
    for k, (frame, step) in enumerate(zip(fold["file_frames"], program.steps, strict=True)):
        assert frame["frame_classes"] == ["foldedForm"] and frame["frame_origami:step"] == k
        assert frame["frame_origami:moved"] == step.moved
        folded = origami.Pattern.from_fold(fold, frame=k + 1)
        # The frame's own geometry measures the step's targets (each state is a consistent tree fold).
        np.testing.assert_allclose(np.degrees(folded.measured_fold_angles()), step.targets_deg, atol=1e-6)
        hinge_deg = [frame["edges_foldAngle"][e] for e in tetra.hinge_edges]
        np.testing.assert_allclose(hinge_deg, step.targets_deg, atol=1e-9)


def test_table(program: Program) -> None:
    text = program.table()
    lines = text.splitlines()
    assert lines[0] == "program   for 'tetra4' (3 hinges), 5 step(s)"
    assert lines[1] == "segmenter preset expert, trigger 5 deg, band +-1.5 deg, settle 0.5 s"
    assert re.match(r"\s+0  2\s+[\d.]+\s+[\d.]+\s+60\.\d\s+1\.50\s+0\.50\s+30\.0  [\d.]+-[\d.]+ s$", lines[4])
    assert re.match(r"\s+1  0,1\s+4[45]\.\d\s+4[45]\.\d\s+60\.\d", lines[5])


def test_docs_example_runs() -> None:
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), flags=re.S)
    assert blocks
    for block in blocks:
        exec(compile(block, f"{DOC.name} python block", "exec"), {})


# ----------------------------------------------------------------------------------------------------------
# The plot
# ----------------------------------------------------------------------------------------------------------


def test_plot_in_the_style_of_fig_13(demo: origami.demonstration.Demonstration, tmp_path: Path) -> None:
    from matplotlib.collections import PolyCollection
    from matplotlib.patches import Polygon, Rectangle

    from origami.plot import plot_segmentation, set_point_curves

    steps = origami.segment(demo.t_s, demo.angles_rad)
    fig = plot_segmentation(demo.t_s, demo.angles_rad, steps, path=tmp_path / "fig.png", title="tetra4")
    assert (tmp_path / "fig.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    (ax,) = fig.axes
    spans = [p for p in ax.patches if isinstance(p, Polygon | Rectangle)] + [
        c for c in ax.collections if isinstance(c, PolyCollection)
    ]
    assert len(spans) == 2 * len(steps)  # a transient and a stable window per step
    dashed = [line for line in ax.lines if line.get_linestyle() == "--" and len(line.get_xdata()) > 0]
    assert len(dashed) == 3  # one set-point staircase per hinge
    assert [t.get_text() for t in ax.texts] == ["0: h2", "1: h0+h1", "2: h0", "3: h1", "4: h2"]
    times, values = set_point_curves(steps, np.zeros(3), 0.0, 20.0)
    assert times.tolist() == [0.0, *[s.t_start for s in steps], 20.0]
    np.testing.assert_array_equal(values[-1], steps[-1].targets)


# ----------------------------------------------------------------------------------------------------------
# The command line
# ----------------------------------------------------------------------------------------------------------


def test_cli_segment_show_edit_and_export(
    demo: origami.demonstration.Demonstration, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rec = write_recording(tmp_path / "run.jsonl", demo)
    out = tmp_path / "program.json"
    png = tmp_path / "run.png"
    assert main(["segment", str(rec), "-o", str(out), "--plot", str(png)]) == 0
    printed = capsys.readouterr().out
    assert f"recording {rec}: {len(demo.t_s)} samples" in printed and "5 step(s)" in printed
    assert png.is_file() and out.is_file()
    program = Program.load(out)
    assert [s.moved for s in program.steps] == [[2], [0, 1], [0], [1], [2]]
    assert program.source["recording"] == str(rec) and program.source["samples"] == len(demo.t_s)

    assert main(["program", "show", str(out)]) == 0
    assert capsys.readouterr().out.strip() == program.table()

    assert main(["program", "insert", str(out), "end", "--targets-deg", "100", "null", "null"]) == 0
    assert "inserted step 5 (moves hinge(s) [0])" in capsys.readouterr().out
    assert main(["program", "move", str(out), "5", "0"]) == 0
    assert main(["program", "retime", str(out), "all", "--timeout-s", "90", "--settle-s", "1"]) == 0
    assert main(["program", "delete", str(out), "0", "-o", str(tmp_path / "edited.json")]) == 0
    capsys.readouterr()
    edited = Program.load(tmp_path / "edited.json")
    assert [s.moved for s in edited.steps] == [s.moved for s in program.steps]
    assert {(s.timeout_s, s.settle_s) for s in edited.steps} == {(90.0, 1.0)}
    assert len(Program.load(out).steps) == 6

    assert main(["program", "validate", str(out), "--pattern", "tetra4"]) == 0
    assert "6 step(s), valid for 'tetra4'" in capsys.readouterr().out
    fold = tmp_path / "program.fold"
    assert main(["program", "export-fold", str(out), "-o", str(fold)]) == 0
    assert "6 frame(s), one per step" in capsys.readouterr().out
    assert len(json.loads(fold.read_text())["file_frames"]) == 6


def test_cli_errors(
    demo: origami.demonstration.Demonstration, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "program.json"
    rec = write_recording(tmp_path / "run.jsonl", demo, pattern_name="lost/tetra.fold")
    assert main(["segment", str(rec), "-o", str(out)]) == 2
    assert "cannot load the pattern the recording ('lost/tetra.fold') names" in capsys.readouterr().err
    assert main(["segment", str(rec), "-o", str(out), "--pattern", "cube"]) == 2
    assert "the recording has 3 hinges, the pattern 'cube' has 5" in capsys.readouterr().err
    assert main(["segment", str(rec), "-o", str(out), "--pattern", "tetra4", "--band-deg", "-1"]) == 2
    assert "band = -0.0174" in capsys.readouterr().err
    assert main(["segment", str(rec), "-o", str(out), "--pattern", "tetra4", "--settle-s", "1.0"]) == 0
    assert Program.load(out).segmenter == {
        "preset": None,
        "trigger_deg": 5.0,
        "band_deg": 1.5,
        "settle_s": 1.0,
    }
    capsys.readouterr()
    # The program names a pattern that does not load: editing checks the file but says limits were not.
    moved = Program.load(out)
    moved.pattern_name = "lost/tetra.fold"
    moved.save(out)
    assert main(["program", "delete", str(out), "0"]) == 0
    assert "limits not checked; pass --pattern" in capsys.readouterr().out
    assert (
        main(["program", "insert", str(out), "0", "--targets-deg", "-20", "0", "0", "--pattern", "tetra4"])
        == 2
    )
    assert (
        "steps[0].targets_deg[0]: -20 deg is outside hinge 0's limits [0, 180] deg" in capsys.readouterr().err
    )
    assert len(Program.load(out).steps) == 4  # a rejected edit writes nothing
    assert main(["program", "retime", str(out), "1"]) == 2
    assert "nothing to change" in capsys.readouterr().err
    assert main(["program", "validate", str(out)]) == 2
    assert "pass --pattern" in capsys.readouterr().err


def test_cli_runs_as_a_subprocess(demo: origami.demonstration.Demonstration, tmp_path: Path) -> None:
    rec = write_recording(tmp_path / "run.jsonl", demo)
    cmd = [sys.executable, "-m", "origami", "segment", str(rec), "-o", "p.json", "--preset", "novice"]
    result = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert "preset novice, trigger 10 deg, band +-4 deg, settle 1.5 s" in result.stdout
    helptext = subprocess.run(
        [sys.executable, "-m", "origami", "program", "--help"], capture_output=True, text=True, timeout=60
    ).stdout
    for command in ("show", "validate", "insert", "delete", "move", "retime", "export-fold"):
        assert command in helptext
