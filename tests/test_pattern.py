"""Tests of `origami.Pattern`: FOLD loading, units, frames, validation errors, round trip, hardware fields,
tiles and hinges.

Expectations are derived independently of the library: from the raw JSON of the files, from geometry
computed here with numpy, or from hand-built patterns whose tiles and hinges are known by construction.
"""

from __future__ import annotations

import copy
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import origami
from origami import Pattern, PatternError, PatternWarning

BUNDLED = ["cube", "dual_tetra", "miura_8x8", "sheet16", "tetra4"]
FIXTURE_FILES = [
    "BoxPleatPyramid.fold",
    "diagonal-cp.fold",
    "diagonal-folded.fold",
    "squaretwist.fold",
    "simple.fold",
    "box.fold",
]
# Folded forms among the fixtures whose vertices leave a plane (the others are flat, or folded flat).
FIXTURES_3D = {"squaretwist.fold", "simple.fold", "box.fold"}
TETRA_FOLD_DEG = 180.0 - math.degrees(math.acos(1.0 / 3.0))

# ----------------------------------------------------------------------------------------------------------
# Hand-built patterns
# ----------------------------------------------------------------------------------------------------------


def square(**extra: Any) -> dict[str, Any]:
    """Unit square cut along its diagonal 0-2 into faces [0, 1, 2] and [0, 2, 3]; edge 4 is the V hinge."""
    d: dict[str, Any] = {
        "vertices_coords": [[0, 0], [1, 0], [1, 1], [0, 1]],
        "faces_vertices": [[0, 1, 2], [0, 2, 3]],
        "edges_vertices": [[0, 1], [1, 2], [2, 3], [3, 0], [0, 2]],
        "edges_assignment": ["B", "B", "B", "B", "V"],
        "edges_foldAngle": [None, None, None, None, 90],
    }
    d.update(extra)
    return d


def bare_square(**extra: Any) -> dict[str, Any]:
    """The same square with only vertices and faces (edges derived)."""
    d: dict[str, Any] = {
        "vertices_coords": [[0, 0], [1, 0], [1, 1], [0, 1]],
        "faces_vertices": [[0, 1, 2], [0, 2, 3]],
    }
    d.update(extra)
    return d


def fan(assignments: list[str], angles: list[float | None] | None = None, **extra: Any) -> dict[str, Any]:
    """Unit square cut into four triangles around its centre 4: face k = [k, k+1, 4] (counter-clockwise).

    Edges 0-3 are the spokes 0-4, 1-4, 2-4, 3-4 (spoke k lies between faces k-1 and k, so spoke 0 joins
    faces 3 and 0) with the given assignments; edges 4-7 are the boundary.
    """
    d: dict[str, Any] = {
        "vertices_coords": [[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]],
        "faces_vertices": [[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]],
        "edges_vertices": [[0, 4], [1, 4], [2, 4], [3, 4], [0, 1], [1, 2], [2, 3], [3, 0]],
        "edges_assignment": [*assignments, "B", "B", "B", "B"],
    }
    if angles is not None:
        d["edges_foldAngle"] = [*angles, None, None, None, None]
    d.update(extra)
    return d


def two_squares(gap: float = 2.0) -> dict[str, Any]:
    """Two separate two-triangle squares, `gap` apart along x: two connected components."""
    coords = [[0, 0], [1, 0], [1, 1], [0, 1]]
    coords += [[x + 1 + gap, y] for x, y in coords]
    return {
        "vertices_coords": coords,
        "faces_vertices": [[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]],
    }


def raw_fold(path: Path) -> dict[str, Any]:
    with path.open(encoding="utf-8") as f:
        return json.load(f)


def flat_coords(coords: list[list[float]], scale: float) -> np.ndarray:
    """(V, 3) metres from FOLD `vertices_coords` (2D padded with z = 0) and metres per unit."""
    a = np.array(coords, dtype=np.float64)
    if a.shape[1] == 2:
        a = np.column_stack([a, np.zeros(len(a))])
    return a * scale


def undirected_face_sides(faces: list[list[int]]) -> dict[frozenset[int], list[int]]:
    """Undirected side -> the faces that have it."""
    sides: dict[frozenset[int], list[int]] = {}
    for f, face in enumerate(faces):
        for u, v in zip(face, face[1:] + face[:1], strict=True):
            sides.setdefault(frozenset((u, v)), []).append(f)
    return sides


def same_json(a: Any, b: Any) -> bool:
    """Deep equality of JSON-like values where NaN equals NaN and types (int, float, bool) must match."""
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or a == b
    if type(a) is not type(b):
        return False
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(same_json(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(same_json(x, y) for x, y in zip(a, b, strict=True))
    return a == b


def expect_error(d: dict[str, Any], element: str | None, index: int | None, match: str, **kw: Any) -> None:
    """Loading `d` raises PatternError naming `element` `index`, in the attributes and in the message."""
    with pytest.raises(PatternError, match=match) as info:
        Pattern.from_fold(d, **kw)
    err = info.value
    assert err.element == element
    assert err.index == index
    if element is not None:
        assert str(err).startswith(f"{element} {index}:"), str(err)


# ----------------------------------------------------------------------------------------------------------
# Loading, counts, units
# ----------------------------------------------------------------------------------------------------------


def test_bundled_names() -> None:
    assert origami.bundled_patterns() == BUNDLED


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_by_name_and_by_path(name: str) -> None:
    path = origami.pattern_path(name)
    assert path.name == f"{name}.fold"
    raw = raw_fold(path)
    by_name = origami.load_pattern(name)
    by_str = origami.load_pattern(str(path))
    by_path = origami.load_pattern(path)
    by_dict = Pattern.from_fold(raw)
    for p in (by_name, by_str, by_path, by_dict):
        assert p.to_fold() == raw
        assert p.unit == "mm" and p.unit_scale_m == 1e-3 and not p.unit_assumed
        np.testing.assert_allclose(p.vertices, flat_coords(raw["vertices_coords"], 1e-3), rtol=0, atol=1e-15)
        assert p.n_vertices == len(raw["vertices_coords"])
        assert p.n_faces == len(raw["faces_vertices"])
        assert p.n_edges == len(raw["edges_vertices"])
        assert p.faces == raw["faces_vertices"]
        assert p.edges.tolist() == raw["edges_vertices"]
        assert p.edges_assignment == raw["edges_assignment"]
        assert p.is_flat
        assert p.frame == 0
        assert p.warnings == []


def test_sheet16_counts() -> None:
    p = origami.load_pattern("sheet16")
    assert (p.n_vertices, p.n_tiles, p.n_hinges) == (13, 16, 20)
    assert p.hinge_sensor.tolist() == list(range(20))
    assert p.hinge_actuator.tolist() == [-1] * 20
    assert p.hinge_kind == ["spring"] * 20
    # A 40 mm square.
    np.testing.assert_allclose(np.ptp(p.vertices, axis=0), [0.04, 0.04, 0.0], atol=1e-15)


def test_tetra4_counts() -> None:
    p = origami.load_pattern("tetra4")
    assert (p.n_tiles, p.n_hinges) == (4, 3)
    assert p.hinge_kind == ["actuated"] * 3
    assert p.hinge_actuator.tolist() == [0, 1, 2]
    assert p.hinge_sensor.tolist() == [0, 1, 2]
    assert p.hinge_assignment == ["V", "V", "V"]
    np.testing.assert_allclose(np.degrees(p.hinge_fold_angles), TETRA_FOLD_DEG, atol=1e-9)


def test_cube_counts() -> None:
    p = origami.load_pattern("cube")
    assert (p.n_tiles, p.n_hinges) == (6, 5)
    np.testing.assert_allclose(p.hinge_fold_angles, math.pi / 2, atol=1e-15)


def test_missing_unit_is_assumed_metres() -> None:
    p = Pattern.from_fold(square())
    assert p.unit == "unit"
    assert p.unit_scale_m == 1.0
    assert p.unit_assumed
    np.testing.assert_array_equal(p.vertices, flat_coords(square()["vertices_coords"], 1.0))


def test_explicit_unit_unit_is_assumed_metres() -> None:
    p = Pattern.from_fold(square(frame_unit="unit"))
    assert (p.unit, p.unit_scale_m, p.unit_assumed) == ("unit", 1.0, True)


@pytest.mark.parametrize(
    ("unit", "metres"), [("m", 1.0), ("cm", 0.01), ("mm", 0.001), ("in", 0.0254), ("pt", 0.0254 / 72)]
)
def test_units_convert_to_metres(unit: str, metres: float) -> None:
    d = square(frame_unit=unit)
    d["vertices_coords"] = [[0, 0], [2.5, 0], [2.5, 2.5], [0, 2.5]]
    p = Pattern.from_fold(d)
    assert p.unit == unit
    assert p.unit_scale_m == pytest.approx(metres, rel=1e-15)
    assert not p.unit_assumed
    np.testing.assert_allclose(p.vertices, flat_coords(d["vertices_coords"], metres), rtol=1e-15)
    assert p.to_fold() == d  # the file keeps its own unit


def test_unknown_unit_is_an_error() -> None:
    with pytest.raises(PatternError, match="furlong"):
        Pattern.from_fold(square(frame_unit="furlong"))


def test_3d_input_keeps_z() -> None:
    d = square()
    d["vertices_coords"] = [[0, 0, 5], [1, 0, 5], [1, 1, 5], [0, 1, 5]]
    p = Pattern.from_fold(d)
    np.testing.assert_array_equal(p.vertices[:, 2], 5.0)
    assert p.is_flat


# ----------------------------------------------------------------------------------------------------------
# FOLD round trip
# ----------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", BUNDLED)
def test_round_trip_bundled(name: str) -> None:
    raw = raw_fold(origami.pattern_path(name))
    out = Pattern.from_fold(copy.deepcopy(raw)).to_fold()
    assert same_json(out, raw)


@pytest.mark.parametrize("name", FIXTURE_FILES)
def test_round_trip_fixtures(name: str, fold_fixture: Callable[[str], Path]) -> None:
    path = fold_fixture(name)
    raw = raw_fold(path)
    p = origami.load_pattern(path)
    assert same_json(p.to_fold(), raw)
    assert same_json(Pattern.from_fold(raw).to_fold(), raw)
    assert p.n_vertices == len(raw["vertices_coords"])
    assert p.n_faces == len(raw["faces_vertices"])
    assert p.is_flat == (name not in FIXTURES_3D)


def test_folded_form_fixture_may_stack_vertices(fold_fixture: Callable[[str], Path]) -> None:
    """diagonal-folded puts vertex 2 on vertex 0; as a foldedForm it loads."""
    raw = raw_fold(fold_fixture("diagonal-folded.fold"))
    assert raw["vertices_coords"][0] == raw["vertices_coords"][2]
    p = Pattern.from_fold(raw)
    np.testing.assert_array_equal(p.vertices[0], p.vertices[2])
    # The same coordinates declared a crease pattern are duplicate vertices.
    cp = copy.deepcopy(raw)
    cp["frame_classes"] = ["creasePattern"]
    expect_error(cp, "vertex", 2, "duplicates vertex 0")


def test_unknown_keys_survive() -> None:
    d = square(
        file_spec=1.2,
        file_creator="test",
        **{
            "cpedit:page": {"xMin": 0, "yMin": 0, "nested": {"deep": [1, 2.5, None, True, "s", {"k": []}]}},
            "myapp:flags": [True, False, None],
            "frame_title": "t",
            "faces_myapp:colour": ["red", "blue"],
            "vertices_myapp:label": ["a", "b", "c", "d"],
            "edges_myapp:weight": [1, 2, 3, 4, 5.5],
            "faceOrders": [[0, 1, 1]],
        },
    )
    original = copy.deepcopy(d)
    out = Pattern.from_fold(d).to_fold()
    assert same_json(out, original)
    assert list(out) == list(original)  # key order kept
    assert d == original  # the input was not modified


def test_nan_and_inf_in_unknown_key_round_trip() -> None:
    d = square(**{"myapp:values": [float("nan"), 1.0, float("inf"), {"x": float("-inf")}]})
    out = Pattern.from_fold(d).to_fold()
    values = out["myapp:values"]
    assert isinstance(values[0], float) and math.isnan(values[0])
    assert values[1:3] == [1.0, math.inf]
    assert values[3] == {"x": -math.inf}


def test_big_integer_in_unknown_key_is_refused_not_rounded() -> None:
    # JSON numbers are read as 64-bit; rounding to a float would silently change the value.
    for big in (2**70 + 1, -(2**63) - 1):
        with pytest.raises(ValueError, match=r"fold\.myapp:ids\[0\]: integer .* does not fit in 64 bits"):
            Pattern.from_fold(square(**{"myapp:ids": [big]}))
    out = Pattern.from_fold(square(**{"myapp:ids": [2**64 - 1, -(2**63)]})).to_fold()
    assert out["myapp:ids"] == [2**64 - 1, -(2**63)]


def test_numpy_values_are_accepted() -> None:
    d = square()
    d["vertices_coords"] = np.array(d["vertices_coords"], dtype=np.float64)
    d["edges_foldAngle"] = [None, None, None, None, np.float64(45.0)]
    p = Pattern.from_fold(d)
    np.testing.assert_array_equal(p.vertices[:, :2], [[0, 0], [1, 0], [1, 1], [0, 1]])
    assert p.hinge_fold_angles[0] == pytest.approx(math.pi / 4, rel=1e-15)


def test_edges_derived_from_faces() -> None:
    d = bare_square()
    p = Pattern.from_fold(d)
    sides = undirected_face_sides(d["faces_vertices"])
    assert p.n_edges == len(sides) == 5
    edges = p.edges.tolist()
    assert {frozenset(e) for e in edges} == set(sides)
    expected_assign = ["U" if len(sides[frozenset(e)]) == 2 else "B" for e in edges]
    assert p.edges_assignment == expected_assign
    assert expected_assign.count("B") == 4 and expected_assign.count("U") == 1
    assert p.n_hinges == 1
    assert set(p.edges[p.hinge_edges[0]].tolist()) == {0, 2}
    out = p.to_fold()
    assert out["edges_vertices"] == edges
    assert out["edges_assignment"] == expected_assign
    assert {k: v for k, v in out.items() if k not in ("edges_vertices", "edges_assignment")} == d
    # What it writes reads back to the same pattern, unchanged.
    again = Pattern.from_fold(out)
    assert again.to_fold() == out
    assert again.edges.tolist() == edges


def test_assignment_derived_when_missing() -> None:
    d = square()
    del d["edges_assignment"]
    p = Pattern.from_fold(d)
    assert p.edges_assignment == ["B", "B", "B", "B", "U"]
    assert p.hinge_assignment == ["U"]
    out = p.to_fold()
    assert out["edges_assignment"] == ["B", "B", "B", "B", "U"]
    assert out == {**d, "edges_assignment": ["B", "B", "B", "B", "U"]}


def test_legacy_fold_angles_key() -> None:
    d = square()
    d["edges_foldAngles"] = d.pop("edges_foldAngle")
    d["edges_foldAngles"][4] = -60
    d["edges_assignment"][4] = "M"
    p = Pattern.from_fold(d)
    np.testing.assert_allclose(p.hinge_fold_angles, [math.radians(-60)], rtol=1e-15)
    assert p.edges_fold_angle[4] == pytest.approx(math.radians(-60), rel=1e-15)
    out = p.to_fold()
    assert "edges_foldAngles" not in out
    assert out["edges_foldAngle"] == [None, None, None, None, -60]
    expected = square()
    expected["edges_assignment"][4] = "M"
    expected["edges_foldAngle"][4] = -60
    assert out == expected


def test_both_fold_angle_spellings_is_an_error() -> None:
    d = square()
    d["edges_foldAngles"] = list(d["edges_foldAngle"])
    with pytest.raises(PatternError, match="edges_foldAngles") as info:
        Pattern.from_fold(d)
    assert "edges_foldAngle" in str(info.value)


def test_legacy_key_in_parent_frame_round_trips() -> None:
    d = square()
    d["edges_foldAngles"] = d.pop("edges_foldAngle")
    d["file_frames"] = [
        {
            "frame_parent": 0,
            "frame_inherit": True,
            "frame_classes": ["foldedForm"],
            "vertices_coords": [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0.5, 0.5, math.sqrt(0.5)]],
        }
    ]
    out = Pattern.from_fold(d, frame=1).to_fold()
    again = Pattern.from_fold(out, frame=1)
    np.testing.assert_allclose(again.hinge_fold_angles, [math.pi / 2], rtol=1e-15)


# ----------------------------------------------------------------------------------------------------------
# file_frames
# ----------------------------------------------------------------------------------------------------------


def folded_square_doc() -> dict[str, Any]:
    """The square with a folded frame 1: face [0, 2, 3] turned 90 deg about the diagonal (valley)."""
    d = square(frame_unit="cm")
    d["file_frames"] = [
        {
            "frame_title": "folded",
            "frame_parent": 0,
            "frame_inherit": True,
            "frame_classes": ["foldedForm"],
            "vertices_coords": [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0.5, 0.5, math.sqrt(0.5)]],
        }
    ]
    return d


def test_frame_inherits_faces_and_edges() -> None:
    d = folded_square_doc()
    p = Pattern.from_fold(d, frame=1)
    assert p.frame == 1
    assert p.unit == "cm"  # inherited
    np.testing.assert_allclose(
        p.vertices, flat_coords(d["file_frames"][0]["vertices_coords"], 0.01), atol=1e-17
    )
    assert p.faces == d["faces_vertices"]
    assert p.edges.tolist() == d["edges_vertices"]
    assert p.edges_assignment == d["edges_assignment"]
    assert not p.is_flat
    # Vertex 3 is sqrt(1/2) from the diagonal, straight above its midpoint: a right angle.
    np.testing.assert_allclose(p.measured_fold_angles(), [math.pi / 2], atol=1e-12)
    assert same_json(p.to_fold(), d)
    top = Pattern.from_fold(d)
    assert top.frame == 0 and top.is_flat


def test_bundled_tetra_folded_frame() -> None:
    raw = raw_fold(origami.pattern_path("tetra4"))
    p = origami.load_pattern("tetra4", frame=1)
    np.testing.assert_allclose(
        p.vertices, flat_coords(raw["file_frames"][0]["vertices_coords"], 1e-3), atol=1e-15
    )
    assert not p.is_flat
    assert p.hinge_kind == ["actuated"] * 3  # hardware fields inherited
    np.testing.assert_allclose(np.degrees(p.measured_fold_angles()), TETRA_FOLD_DEG, atol=1e-6)


def test_frame_without_inherit_needs_faces() -> None:
    d = folded_square_doc()
    d["file_frames"][0]["frame_inherit"] = False
    with pytest.raises(PatternError, match="faces_vertices"):
        Pattern.from_fold(d, frame=1)


def test_frame_out_of_range() -> None:
    d = folded_square_doc()
    expect_error(d, "frame", 2, "does not exist", frame=2)


def test_frame_parent_loop() -> None:
    d = square()
    d["file_frames"] = [
        {"frame_parent": 2, "frame_inherit": True, "vertices_coords": d["vertices_coords"]},
        {"frame_parent": 1, "frame_inherit": True},
    ]
    with pytest.raises(PatternError, match="loop") as info:
        Pattern.from_fold(d, frame=1)
    assert info.value.element == "frame"
    assert info.value.index in (1, 2)
    assert str(info.value).startswith(f"frame {info.value.index}:")


def test_frame_inherit_without_parent() -> None:
    d = square()
    d["file_frames"] = [{"frame_inherit": True}]
    expect_error(d, "frame", 1, "frame_parent", frame=1)


# ----------------------------------------------------------------------------------------------------------
# PatternError cases
# ----------------------------------------------------------------------------------------------------------


def _set(d: dict[str, Any], key: str, index: int, value: Any) -> dict[str, Any]:
    d[key][index] = value
    return d


ERROR_CASES: dict[str, tuple[Callable[[], dict[str, Any]], str | None, int | None, str]] = {
    "face vertex out of range": (
        lambda: _set(bare_square(), "faces_vertices", 1, [0, 2, 7]),
        "face",
        1,
        r"vertex index 7 is out of range \(4 vertices\)",
    ),
    "edge vertex out of range": (
        lambda: _set(square(), "edges_vertices", 2, [2, 9]),
        "edge",
        2,
        r"vertex index 9 is out of range",
    ),
    "negative vertex index": (
        lambda: _set(bare_square(), "faces_vertices", 0, [0, -1, 2]),
        "face",
        0,
        r"non-negative integer",
    ),
    "face repeats a vertex": (
        lambda: _set(bare_square(), "faces_vertices", 1, [0, 2, 2]),
        "face",
        1,
        "twice",
    ),
    "face with two vertices": (
        lambda: _set(bare_square(), "faces_vertices", 1, [0, 2]),
        "face",
        1,
        "at least 3",
    ),
    "NaN coordinate": (
        lambda: _set(bare_square(), "vertices_coords", 1, [float("nan"), 0]),
        "vertex",
        1,
        r"NaN",
    ),
    "infinite coordinate": (
        lambda: _set(bare_square(), "vertices_coords", 2, [1, float("inf")]),
        "vertex",
        2,
        r"inf.*not finite",
    ),
    "negative infinite coordinate": (
        lambda: _set(bare_square(), "vertices_coords", 3, [float("-inf"), 1]),
        "vertex",
        3,
        r"not finite",
    ),
    "string coordinate": (
        lambda: _set(bare_square(), "vertices_coords", 1, [1, "0"]),
        "vertex",
        1,
        "a string",
    ),
    "mixed 2D and 3D": (
        lambda: _set(bare_square(), "vertices_coords", 2, [1, 1, 0]),
        "vertex",
        2,
        "coordinates",
    ),
    "edge shared by three faces": (
        lambda: {
            "vertices_coords": [[0, 0], [1, 0], [0.5, 1], [0.5, -1], [2, 0.5]],
            "faces_vertices": [[0, 1, 2], [1, 0, 3], [0, 1, 4]],
        },
        "edge",
        0,
        r"three or more faces \(0, 1 and 2\)",
    ),
    "zero-area face": (
        lambda: bare_square(
            vertices_coords=[[0, 0], [1, 0], [1, 1], [0, 1], [2, 2]],
            faces_vertices=[[0, 1, 2], [0, 2, 3], [0, 2, 4]],
        ),
        "face",
        2,
        "zero area",
    ),
    "self-intersecting face (bow-tie)": (
        # Sides 1-2 and 3-0 cross at (1.2, 1.2); the signed area (1.0) is not zero.
        lambda: {"vertices_coords": [[0, 0], [3, 0], [0, 2], [2, 2]], "faces_vertices": [[0, 1, 2, 3]]},
        "face",
        0,
        "self-intersecting",
    ),
    "non-planar face in 3D": (
        lambda: {
            "vertices_coords": [[0, 0, 0], [1, 0, 0], [1, 1, 0.3], [0, 1, 0]],
            "faces_vertices": [[0, 1, 2, 3]],
        },
        "face",
        0,
        "not planar",
    ),
    "duplicate vertices in a crease pattern": (
        lambda: bare_square(vertices_coords=[[0, 0], [1, 0], [1, 1], [0, 1], [1, 1]]),
        "vertex",
        4,
        "duplicates vertex 2",
    ),
    "duplicate edge": (
        lambda: square(
            edges_vertices=[[0, 1], [1, 2], [2, 3], [3, 0], [2, 0], [0, 2]],
            edges_assignment=["B", "B", "B", "B", "V", "V"],
            edges_foldAngle=[None] * 6,
        ),
        "edge",
        5,
        "duplicates edge 4",
    ),
    "fold angle above 180": (
        lambda: _set(square(), "edges_foldAngle", 4, 190),
        "edge",
        4,
        r"190 deg.*\[-180, 180\]",
    ),
    "fold angle below -180": (
        lambda: _set(_set(square(), "edges_foldAngle", 4, -180.5), "edges_assignment", 4, "M"),
        "edge",
        4,
        r"-180.5 deg",
    ),
    "legacy fold angle out of range": (
        lambda: (
            {k: v for k, v in square().items() if k != "edges_foldAngle"}
            | {"edges_foldAngles": [None] * 4 + [200]}
        ),
        "edge",
        4,
        "edges_foldAngles is 200",
    ),
    "NaN fold angle": (lambda: _set(square(), "edges_foldAngle", 4, float("nan")), "edge", 4, "NaN"),
    "invalid assignment letter": (
        lambda: _set(square(), "edges_assignment", 4, "X"),
        "edge",
        4,
        r'"X".*B, M, V',
    ),
    "hinge with one face": (
        lambda: _set(square(), "edges_assignment", 0, "M"),
        "edge",
        0,
        "only face 0",
    ),
    "join with one face": (lambda: _set(square(), "edges_assignment", 1, "J"), "edge", 1, "only face 0"),
    "inconsistent winding": (
        lambda: _set(square(), "faces_vertices", 1, [0, 3, 2]),
        "edge",
        4,
        "windings disagree",
    ),
    "face side missing from edges": (
        lambda: square(
            edges_vertices=[[0, 1], [1, 2], [2, 3], [3, 0]],
            edges_assignment=["B"] * 4,
            edges_foldAngle=[None] * 4,
        ),
        "face",
        0,
        "not an edge",
    ),
}


@pytest.mark.parametrize("case", list(ERROR_CASES))
def test_pattern_errors(case: str) -> None:
    build, element, index, match = ERROR_CASES[case]
    expect_error(build(), element, index, match)


LENGTH_CASES = {
    "edges_assignment": lambda d: d.update(edges_assignment=d["edges_assignment"][:4]),
    "edges_foldAngle": lambda d: d.update(edges_foldAngle=[*d["edges_foldAngle"], 0]),
    "faces_origami:mass": lambda d: d.update({"faces_origami:mass": [1.0]}),
    "vertices_myapp:label": lambda d: d.update({"vertices_myapp:label": ["a"]}),
}


@pytest.mark.parametrize("key", list(LENGTH_CASES))
def test_mismatched_array_lengths(key: str) -> None:
    d = square()
    LENGTH_CASES[key](d)
    reference = {"e": "edges_vertices", "f": "faces_vertices", "v": "vertices_coords"}[key[0]]
    expect_error(d, None, None, rf"{key} has {len(d[key])} entries but {reference} has")


def test_not_a_fold_object() -> None:
    with pytest.raises(PatternError, match="JSON object"):
        Pattern.from_fold([1, 2, 3])


def test_missing_faces_is_an_error() -> None:
    with pytest.raises(PatternError, match="faces_vertices"):
        Pattern.from_fold({"vertices_coords": [[0, 0], [1, 0], [0, 1]]})


def test_bad_json_file(tmp_path: Path) -> None:
    path = tmp_path / "broken.fold"
    path.write_text('{\n  "vertices_coords": [[0, 0]],\n  "faces_vertices": ]\n}\n', encoding="utf-8")
    with pytest.raises(PatternError) as info:
        origami.load_pattern(path)
    message = str(info.value)
    assert str(path) in message
    assert "line 3" in message


def test_invalid_file_error_names_path_and_element(tmp_path: Path) -> None:
    path = tmp_path / "bad.fold"
    path.write_text(json.dumps(_set(square(), "edges_assignment", 4, "Q")), encoding="utf-8")
    with pytest.raises(PatternError, match="edge 4") as info:
        origami.load_pattern(path)
    assert str(info.value).startswith(str(path))
    assert (info.value.element, info.value.index) == ("edge", 4)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError):
        origami.load_pattern(tmp_path / "nothing.fold")
    with pytest.raises(FileNotFoundError, match="no_such_pattern"):
        origami.load_pattern("no_such_pattern")


def test_pattern_error_is_an_origami_error() -> None:
    assert issubclass(PatternError, origami.OrigamiError)
    assert issubclass(PatternWarning, origami.OrigamiWarning)
    assert issubclass(PatternWarning, UserWarning)


# ----------------------------------------------------------------------------------------------------------
# Sign contradictions
# ----------------------------------------------------------------------------------------------------------


def test_mountain_with_positive_angle_warns() -> None:
    d = _set(square(), "edges_assignment", 4, "M")
    with pytest.warns(PatternWarning, match=r"edges 4 \(edge 4: M with \+90 deg\)"):
        p = Pattern.from_fold(d)
    assert len(p.warnings) == 1 and "edges 4" in p.warnings[0]
    assert p.hinge_fold_angles[0] == pytest.approx(math.pi / 2)  # not silently "fixed"


def test_valley_with_negative_angle_warns() -> None:
    d = _set(square(), "edges_foldAngle", 4, -30)
    with pytest.warns(PatternWarning, match=r"V with -30 deg"):
        Pattern.from_fold(d)


def test_sign_warning_lists_every_contradicting_edge() -> None:
    d = fan(["M", "V", "V", "M"], [30, -20, 10, -10])
    with pytest.warns(PatternWarning, match=r"on edges 0, 1 \(edge 0: M with \+30 deg\)"):
        Pattern.from_fold(d)


def test_flat_crease_with_angle_warns() -> None:
    d = fan(["F", "U", "U", "U"], [5, -20, 10, 170])
    with pytest.warns(PatternWarning, match=r"edges 0 \(edge 0: F with \+5 deg\)"):
        Pattern.from_fold(d)


def test_consistent_signs_do_not_warn() -> None:
    # filterwarnings = error: any warning would fail this test.
    p = Pattern.from_fold(fan(["M", "V", "F", "U"], [-30, 20, 0, -170]))
    assert p.warnings == []


@pytest.mark.parametrize(("letter", "angle", "index"), [("M", 45, 4), ("V", -45, 4)])
def test_sign_contradiction_strict(letter: str, angle: float, index: int) -> None:
    d = _set(_set(square(), "edges_assignment", 4, letter), "edges_foldAngle", 4, angle)
    expect_error(d, "edge", index, "contradicts", strict=True)


def test_strict_through_load_pattern(tmp_path: Path) -> None:
    path = tmp_path / "m.fold"
    path.write_text(json.dumps(_set(square(), "edges_assignment", 4, "M")), encoding="utf-8")
    with pytest.raises(PatternError, match="contradicts"):
        origami.load_pattern(path, strict=True)


# ----------------------------------------------------------------------------------------------------------
# origami: hardware fields
# ----------------------------------------------------------------------------------------------------------

NONE4 = [None] * 4


def hw(**fields: Any) -> dict[str, Any]:
    """The square (in mm) with `origami:` fields; hinge fields go on edge 4, the diagonal."""
    d = square(frame_unit="mm")
    d["vertices_coords"] = [[0, 0], [10, 0], [10, 10], [0, 10]]
    d.update({k.replace("__", ":"): v for k, v in fields.items()})
    return d


def test_hardware_fields_read_back() -> None:
    d = hw(
        **{
            "edges_origami:sensor": [*NONE4, 3],
            "edges_origami:actuator": [*NONE4, 5],
            "edges_origami:hinge": [*NONE4, "actuated"],
            "edges_origami:stiffness": [*NONE4, 0.002],
            "edges_origami:damping": [*NONE4, 1e-5],
            "edges_origami:restAngle": [*NONE4, 45],
            "edges_origami:limits": [*NONE4, [-10, 120]],
            "faces_origami:thickness": [1.5, 2],
            "faces_origami:mass": [0.01, 0.02],
        }
    )
    p = Pattern.from_fold(d)
    assert p.hinge_sensor.tolist() == [3]
    assert p.hinge_actuator.tolist() == [5]
    assert p.hinge_kind == ["actuated"]
    assert p.hinge_stiffness.tolist() == [0.002]
    assert p.hinge_damping.tolist() == [1e-5]
    np.testing.assert_allclose(p.hinge_rest_angle, [math.pi / 4], rtol=1e-15)
    np.testing.assert_allclose(p.hinge_limits, [[-math.pi / 18, 2 * math.pi / 3]], rtol=1e-15)
    np.testing.assert_allclose(p.face_thickness, [0.0015, 0.002], rtol=1e-15)  # mm -> m
    np.testing.assert_array_equal(p.face_mass, [0.01, 0.02])  # kg, not scaled
    assert p.to_fold() == d


def test_thickness_follows_the_unit() -> None:
    d = hw(**{"faces_origami:thickness": [0.5, None]})
    d["frame_unit"] = "in"
    p = Pattern.from_fold(d)
    assert p.face_thickness[0] == pytest.approx(0.0127, rel=1e-15)
    assert math.isnan(p.face_thickness[1])


def test_hardware_defaults() -> None:
    p = Pattern.from_fold(hw())
    assert p.hinge_sensor.tolist() == [-1]
    assert p.hinge_actuator.tolist() == [-1]
    assert p.hinge_kind == ["free"]
    for arr in (
        p.hinge_stiffness,
        p.hinge_damping,
        p.hinge_rest_angle,
        p.hinge_limits,
        p.face_thickness,
        p.face_mass,
    ):
        assert np.isnan(arr).all()
    assert p.hinge_limits.shape == (1, 2)


def test_actuator_implies_actuated() -> None:
    p = Pattern.from_fold(hw(**{"edges_origami:actuator": [*NONE4, 2]}))
    assert p.hinge_kind == ["actuated"]
    assert p.hinge_actuator.tolist() == [2]


def test_bundled_tetra_hardware() -> None:
    raw = raw_fold(origami.pattern_path("tetra4"))
    p = origami.load_pattern("tetra4")
    h = p.hinge_edges
    np.testing.assert_array_equal(p.hinge_stiffness, np.array(raw["edges_origami:stiffness"], dtype=float)[h])
    np.testing.assert_array_equal(p.hinge_damping, np.array(raw["edges_origami:damping"], dtype=float)[h])
    np.testing.assert_allclose(
        p.hinge_limits, np.radians([raw["edges_origami:limits"][k] for k in h]), rtol=1e-15
    )
    np.testing.assert_allclose(p.hinge_limits[0], [0.0, math.pi], rtol=1e-15)
    np.testing.assert_allclose(p.face_thickness, 0.0015, rtol=1e-15)
    np.testing.assert_array_equal(p.face_mass, raw["faces_origami:mass"])


HW_ERRORS: dict[str, tuple[Callable[[], dict[str, Any]], str | None, int | None, str]] = {
    "unknown kind": (lambda: hw(**{"edges_origami:hinge": [*NONE4, "motor"]}), "edge", 4, r'"motor"'),
    "actuated without actuator": (
        lambda: hw(**{"edges_origami:hinge": [*NONE4, "actuated"]}),
        "edge",
        4,
        "actuated hinge without edges_origami:actuator",
    ),
    "actuator on a spring hinge": (
        lambda: hw(**{"edges_origami:hinge": [*NONE4, "spring"], "edges_origami:actuator": [*NONE4, 1]}),
        "edge",
        4,
        "spring hinge but has actuator channel 1",
    ),
    "actuator on a free hinge": (
        lambda: hw(**{"edges_origami:hinge": [*NONE4, "free"], "edges_origami:actuator": [*NONE4, 1]}),
        "edge",
        4,
        "free hinge",
    ),
    "duplicate sensor channel": (
        lambda: fan(["U"] * 4, **{"edges_origami:sensor": [None, 3, 3, None, *NONE4]}),
        "edge",
        2,
        "sensor channel 3 is also used by edge 1",
    ),
    "duplicate actuator channel": (
        lambda: fan(["U"] * 4, **{"edges_origami:actuator": [7, None, None, 7, *NONE4]}),
        "edge",
        3,
        "actuator channel 7 is also used by edge 0",
    ),
    "negative sensor channel": (
        lambda: hw(**{"edges_origami:sensor": [*NONE4, -1]}),
        "edge",
        4,
        "non-negative",
    ),
    "fractional sensor channel": (lambda: hw(**{"edges_origami:sensor": [*NONE4, 1.5]}), "edge", 4, "1.5"),
    "negative stiffness": (lambda: hw(**{"edges_origami:stiffness": [*NONE4, -1e-3]}), "edge", 4, ">= 0"),
    "negative damping": (lambda: hw(**{"edges_origami:damping": [*NONE4, -1]}), "edge", 4, ">= 0"),
    "limits min > max": (
        lambda: hw(**{"edges_origami:limits": [*NONE4, [100, 10]]}),
        "edge",
        4,
        "min 100 deg exceeds max 10 deg",
    ),
    "limits not a pair": (lambda: hw(**{"edges_origami:limits": [*NONE4, [10]]}), "edge", 4, r"\[min, max\]"),
    "fold angle outside limits": (
        lambda: hw(**{"edges_origami:limits": [*NONE4, [0, 45]]}),
        "edge",
        4,
        r"edges_foldAngle \+90 deg is outside its limits \[\+0 deg, \+45 deg\]",
    ),
    "rest angle outside limits": (
        lambda: hw(**{"edges_origami:limits": [*NONE4, [0, 120]], "edges_origami:restAngle": [*NONE4, -5]}),
        "edge",
        4,
        "restAngle -5 deg is outside",
    ),
    "rest angle out of range": (lambda: hw(**{"edges_origami:restAngle": [*NONE4, 270]}), "edge", 4, "270"),
    "field on a boundary edge": (
        lambda: hw(**{"edges_origami:sensor": [None, 4, None, None, None]}),
        "edge",
        1,
        r"edges_origami:sensor is set but the edge is not a hinge \(assignment B\)",
    ),
    "stiffness on a boundary edge": (
        lambda: hw(**{"edges_origami:stiffness": [1.0, None, None, None, None]}),
        "edge",
        0,
        "not a hinge",
    ),
    "field on a join edge": (
        lambda: fan(["J", "U", "U", "U"], **{"edges_origami:sensor": [0, None, None, None, *NONE4]}),
        "edge",
        0,
        r"not a hinge \(assignment J\)",
    ),
    "zero thickness": (lambda: hw(**{"faces_origami:thickness": [1.0, 0]}), "face", 1, "> 0"),
    "negative mass": (lambda: hw(**{"faces_origami:mass": [-1.0, 1.0]}), "face", 0, "> 0"),
}


@pytest.mark.parametrize("case", list(HW_ERRORS))
def test_hardware_errors(case: str) -> None:
    build, element, index, match = HW_ERRORS[case]
    expect_error(build(), element, index, match)


@pytest.mark.parametrize("key", ["edges_origami:xyz", "faces_origami:colour"])
def test_unknown_origami_field(key: str) -> None:
    n = 5 if key.startswith("edges") else 2
    d = hw(**{key: [None] * n})
    with pytest.raises(PatternError, match=rf"{key}: is not an origami field") as info:
        Pattern.from_fold(d)
    assert info.value.element is None
    assert "edges_origami:sensor" in str(info.value)  # lists the known ones


# ----------------------------------------------------------------------------------------------------------
# Tiles and hinges
# ----------------------------------------------------------------------------------------------------------


def test_join_edge_welds_faces_into_a_tile() -> None:
    # Spoke 0 joins faces 3 and 0: tile 0 = faces {0, 3}; faces 1 and 2 are tiles 1 and 2.
    p = Pattern.from_fold(fan(["J", "U", "U", "U"]))
    assert p.n_faces == 4
    assert p.n_tiles == 3
    assert p.tile_faces == [[0, 3], [1], [2]]
    assert p.face_tiles.tolist() == [0, 1, 2, 0]
    assert p.hinge_edges.tolist() == [1, 2, 3]
    # Spoke 3 lies between faces 2 and 3: tile of the lower face (2) first.
    assert p.hinge_tiles.tolist() == [[0, 1], [1, 2], [2, 0]]
    assert p.hinge_faces.tolist() == [[0, 1], [1, 2], [2, 3]]


def test_join_chain_numbers_tiles_by_lowest_face() -> None:
    # Spokes 1 and 3 weld faces {0, 1} and {2, 3}.
    p = Pattern.from_fold(fan(["U", "J", "U", "J"]))
    assert p.tile_faces == [[0, 1], [2, 3]]
    assert p.face_tiles.tolist() == [0, 0, 1, 1]
    assert p.hinge_edges.tolist() == [0, 2]
    assert p.hinge_tiles.tolist() == [[0, 1], [0, 1]]  # spoke 0: faces 0 and 3; spoke 2: faces 1 and 2


def test_hinge_inside_a_welded_tile_is_an_error() -> None:
    # Spokes 1-3 weld all four faces; spoke 0 would hinge tile 0 to itself.
    expect_error(fan(["M", "J", "J", "J"], [-10, None, None, None]), "edge", 0, r"weld.*tile 0")


def test_hinge_edges_follow_file_order() -> None:
    """Hinge k is the k-th edge (in file order) that is shared by two faces and is not B or C."""
    d = {
        "vertices_coords": [[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]],
        "faces_vertices": [[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]],
        "edges_vertices": [[0, 1], [4, 1], [1, 2], [2, 4], [3, 4], [2, 3], [0, 4], [3, 0]],
        "edges_assignment": ["B", "U", "B", "C", "F", "B", "V", "B"],
        "edges_foldAngle": [None, 12, None, None, 0, None, 33, None],
    }
    p = Pattern.from_fold(d)
    sides = undirected_face_sides(d["faces_vertices"])
    expected = [
        e
        for e, (uv, a) in enumerate(zip(d["edges_vertices"], d["edges_assignment"], strict=True))
        if len(sides[frozenset(uv)]) == 2 and a not in ("B", "C")
    ]
    assert expected == [1, 4, 6]
    assert p.hinge_edges.tolist() == expected
    assert p.hinge_assignment == ["U", "F", "V"]
    np.testing.assert_allclose(np.degrees(p.hinge_fold_angles), [12, 0, 33], rtol=1e-15)
    assert p.hinge_tiles.tolist() == [[0, 1], [2, 3], [0, 3]]
    assert p.hinge_tiles.shape == (3, 2)
    # Each hinge axis is its edge, ordered as its first (lower) face runs along it.
    for k, e in enumerate(p.hinge_edges):
        u, v = p.hinge_axis_vertices[k]
        assert {int(u), int(v)} == set(d["edges_vertices"][e])
        face = d["faces_vertices"][p.hinge_faces[k][0]]
        i = face.index(u)
        assert face[(i + 1) % len(face)] == v
    # A missing fold angle (edge 3, cut) is NaN in edges_fold_angle.
    assert math.isnan(p.edges_fold_angle[3])


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_hinge_edges(name: str) -> None:
    raw = raw_fold(origami.pattern_path(name))
    p = origami.load_pattern(name)
    sides = undirected_face_sides(raw["faces_vertices"])
    expected = [
        e
        for e, (uv, a) in enumerate(zip(raw["edges_vertices"], raw["edges_assignment"], strict=True))
        if len(sides[frozenset(uv)]) == 2 and a not in ("B", "C", "J")
    ]
    assert p.hinge_edges.tolist() == expected
    assert p.hinge_tiles.shape == (p.n_hinges, 2)
    for k, e in enumerate(expected):
        assert sorted(p.hinge_tiles[k].tolist()) == sorted(sides[frozenset(raw["edges_vertices"][e])])
    angles = [raw["edges_foldAngle"][e] or 0.0 for e in expected]
    np.testing.assert_allclose(p.hinge_fold_angles, np.radians(angles), rtol=1e-15)


def test_disconnected_components_load() -> None:
    p = Pattern.from_fold(two_squares())
    assert (p.n_vertices, p.n_faces, p.n_tiles, p.n_hinges) == (8, 4, 4, 2)
    assert p.hinge_tiles.tolist() == [[0, 1], [2, 3]]
    assert p.is_flat


def test_getters_return_fresh_arrays() -> None:
    p = origami.load_pattern("sheet16")
    v = p.vertices
    v[:] = 123.0
    assert not np.any(p.vertices == 123.0)
    h = p.hinge_edges
    h[:] = -5
    assert p.hinge_edges.tolist() == list(range(20))
    assert p.vertices.dtype == np.float64 and p.vertices.flags.c_contiguous
    assert p.hinge_tiles.dtype == np.int64 and p.hinge_tiles.flags.c_contiguous


# ----------------------------------------------------------------------------------------------------------
# Measured fold angles of a folded form (independent check of the sign convention)
# ----------------------------------------------------------------------------------------------------------


def test_squaretwist_measured_fold_angles(fold_fixture: Callable[[str], Path]) -> None:
    path = fold_fixture("squaretwist.fold")
    raw = raw_fold(path)
    p = origami.load_pattern(path)
    assert not p.is_flat
    measured = np.degrees(p.measured_fold_angles())
    assert measured.shape == (p.n_hinges,) == (12,)
    # Magnitudes straight from the face normals, with numpy.
    xyz = np.array(raw["vertices_coords"], dtype=float)

    def normal(face: list[int]) -> np.ndarray:
        # Newell's normal: the file's 6-digit coordinates leave the quads very slightly non-planar.
        pts = xyz[face]
        n = np.cross(pts, np.roll(pts, -1, axis=0)).sum(axis=0)
        return n / np.linalg.norm(n)

    for k, faces in enumerate(p.hinge_faces):
        na, nb = (normal(raw["faces_vertices"][f]) for f in faces)
        magnitude = math.degrees(math.acos(np.clip(na @ nb, -1, 1)))
        assert abs(measured[k]) == pytest.approx(magnitude, abs=1e-6)
    magnitudes = np.sort(np.abs(measured))
    np.testing.assert_allclose(magnitudes[:6], 29.8, atol=0.1)
    np.testing.assert_allclose(magnitudes[6:], 65.4, atol=0.1)
    # The file's assignments (Hull's) give the signs: mountain negative, valley positive.
    for k, letter in enumerate(p.hinge_assignment):
        assert letter in ("M", "V")
        assert (measured[k] < 0) == (letter == "M"), (k, letter, measured[k])
        assert raw["edges_assignment"][p.hinge_edges[k]] == letter


def test_diagonal_folded_measures_plus_pi(fold_fixture: Callable[[str], Path]) -> None:
    """A flat-folded valley measures +pi: at +/-pi the sign comes from the assignment."""
    p = origami.load_pattern(fold_fixture("diagonal-folded.fold"))
    assert p.hinge_assignment == ["V"]
    assert p.measured_fold_angles().tolist() == [math.pi]


# ----------------------------------------------------------------------------------------------------------
# Property: random valid patterns round-trip
# ----------------------------------------------------------------------------------------------------------


@st.composite
def jittered_grids(draw: st.DrawFn) -> dict[str, Any]:
    """A rows x cols grid of cells with jittered interior vertices, each cell a quad or two triangles,
    with random assignments, sign-consistent fold angles, units and (sometimes) explicit edges."""
    rows = draw(st.integers(1, 3))
    cols = draw(st.integers(1, 3))
    size = draw(st.sampled_from([1.0, 7.5, 30.0]))
    jitter = st.floats(-0.25, 0.25, allow_nan=False)

    def vid(i: int, j: int) -> int:
        return j * (cols + 1) + i

    coords = []
    for j in range(rows + 1):
        for i in range(cols + 1):
            interior = 0 < i < cols and 0 < j < rows
            dx, dy = (draw(jitter), draw(jitter)) if interior else (0.0, 0.0)
            coords.append([(i + dx) * size, (j + dy) * size])
    faces = []
    for j in range(rows):
        for i in range(cols):
            a, b, c, d = vid(i, j), vid(i + 1, j), vid(i + 1, j + 1), vid(i, j + 1)
            split = draw(st.sampled_from(["quad", "ac", "bd"]))
            if split == "quad":
                faces.append([a, b, c, d])
            elif split == "ac":
                faces += [[a, b, c], [a, c, d]]
            else:
                faces += [[a, b, d], [b, c, d]]
    fold: dict[str, Any] = {"vertices_coords": coords, "faces_vertices": faces}
    unit = draw(st.sampled_from([None, "unit", "mm", "cm", "in", "m"]))
    if unit is not None:
        fold["frame_unit"] = unit
    if draw(st.booleans()):
        sides = undirected_face_sides(faces)
        edges, assign, angles = [], [], []
        for side, on in sides.items():
            u, v = sorted(side)
            edges.append([u, v] if draw(st.booleans()) else [v, u])
            if len(on) == 1:
                assign.append("B")
                angles.append(None)
                continue
            letter = draw(st.sampled_from(["M", "V", "F", "U"]))
            assign.append(letter)
            magnitude = draw(st.floats(0, 180, allow_nan=False))
            angles.append(
                {"M": -magnitude, "V": magnitude, "F": 0.0, "U": draw(st.sampled_from([-1, 1])) * magnitude}[
                    letter
                ]
            )
        order = draw(st.permutations(range(len(edges))))
        fold["edges_vertices"] = [edges[k] for k in order]
        fold["edges_assignment"] = [assign[k] for k in order]
        fold["edges_foldAngle"] = [angles[k] for k in order]
    if draw(st.booleans()):
        fold["myapp:note"] = {"seed": draw(st.integers(0, 2**40)), "nested": [draw(st.text(max_size=5))]}
    return fold


ARRAY_GETTERS = [
    "vertices",
    "edges",
    "edges_fold_angle",
    "face_tiles",
    "hinge_edges",
    "hinge_tiles",
    "hinge_faces",
    "hinge_axis_vertices",
    "hinge_fold_angles",
    "hinge_sensor",
    "hinge_actuator",
    "hinge_stiffness",
    "hinge_limits",
    "face_thickness",
]
LIST_GETTERS = [
    "faces",
    "edges_assignment",
    "tile_faces",
    "hinge_assignment",
    "hinge_kind",
    "unit",
    "n_tiles",
]


@settings(max_examples=100, deadline=None)
@given(fold=jittered_grids())
def test_random_patterns_round_trip(fold: dict[str, Any]) -> None:
    original = copy.deepcopy(fold)
    p = Pattern.from_fold(fold)
    out = p.to_fold()
    if "edges_vertices" in original:
        assert same_json(out, original)
    else:
        assert same_json(
            {k: v for k, v in out.items() if k not in ("edges_vertices", "edges_assignment")}, original
        )
    q = Pattern.from_fold(out)
    assert same_json(q.to_fold(), out)
    for name in ARRAY_GETTERS:
        np.testing.assert_array_equal(getattr(q, name), getattr(p, name), err_msg=name)
    for name in LIST_GETTERS:
        assert getattr(q, name) == getattr(p, name), name
    # Independent expectations: metres, counts, tiles (no J edges: tile i is face i).
    scale = {None: 1.0, "unit": 1.0, "m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254}[
        original.get("frame_unit")
    ]
    np.testing.assert_allclose(
        p.vertices, flat_coords(original["vertices_coords"], scale), rtol=1e-15, atol=0
    )
    sides = undirected_face_sides(original["faces_vertices"])
    assert p.n_edges == len(sides)
    assert p.n_hinges == sum(len(on) == 2 for on in sides.values())
    assert p.tile_faces == [[f] for f in range(len(original["faces_vertices"]))]
    assert p.unit_assumed == (original.get("frame_unit") in (None, "unit"))
    assert p.is_flat
