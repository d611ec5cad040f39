"""Tests of `origami.generate`, the FOLD pattern generator, and of the bundled pattern files.

They need only numpy: the generator is loaded from its source file, so they run before the extension is built.
"""

from __future__ import annotations

import ast
import importlib.util
import itertools
import json
import math
import pathlib
import sys
import time
from types import ModuleType
from typing import Any

import numpy as np
import pytest

PACKAGE_DIR = pathlib.Path(__file__).resolve().parents[1] / "python" / "origami"
PATTERNS_DIR = PACKAGE_DIR / "patterns"
DENSITY_KG_PER_M3 = 1850.0
TETRA_FOLD_DEG = 180.0 - math.degrees(math.acos(1.0 / 3.0))


def _load_generate() -> ModuleType:
    """Import generate.py from its path, under a private name, without importing the `origami` package."""
    name = "_origami_generate_under_test"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, PACKAGE_DIR / "generate.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


gen = _load_generate()

MIURA_CASES: dict[str, dict[str, Any]] = {
    "default_8x8": {"rows": 8, "cols": 8},
    "odd_params": {"rows": 3, "cols": 5, "a_mm": 7.0, "b_mm": 12.5, "sector_deg": 50.0, "fold_deg": 100.0},
    "one_row": {"rows": 1, "cols": 4, "fold_deg": 30.0},
    "one_col": {"rows": 4, "cols": 1, "sector_deg": 75.0},
    "nearly_flat_folded": {"rows": 4, "cols": 6, "sector_deg": 45.0, "fold_deg": 170.0},
}


# ----------------------------------------------------------------------------------------------------------
# Helpers (numpy only)
# ----------------------------------------------------------------------------------------------------------


def _all_patterns() -> dict[str, dict[str, Any]]:
    patterns = {name: build() for name, build in gen.BUNDLED.items()}
    patterns.update({f"miura_{key}": gen.miura_ori(**kw) for key, kw in MIURA_CASES.items()})
    patterns["tetra4_12mm"] = gen.tetra4(12.0)
    patterns["dual_tetra_7mm"] = gen.dual_tetra(7.0)
    patterns["cube_55mm"] = gen.cube(55.0)
    return patterns


PATTERNS = _all_patterns()
FOLDED = {name: fold for name, fold in PATTERNS.items() if "file_frames" in fold}


def _face_edges(face: list[int]) -> list[tuple[int, int]]:
    return list(zip(face, face[1:] + face[:1], strict=True))


def _incidence(fold: dict[str, Any]) -> dict[frozenset[int], list[tuple[int, int, int]]]:
    """Undirected edge -> [(face, u, v)] with u -> v as in that face's order."""
    table: dict[frozenset[int], list[tuple[int, int, int]]] = {}
    for f, face in enumerate(fold["faces_vertices"]):
        for u, v in _face_edges(face):
            table.setdefault(frozenset((u, v)), []).append((f, u, v))
    return table


def _hinges(fold: dict[str, Any]) -> list[int]:
    """Edge indices of the hinges: shared by exactly two faces, assignment not B or C, in edge order."""
    table = _incidence(fold)
    return [
        e
        for e, (u, v) in enumerate(fold["edges_vertices"])
        if len(table.get(frozenset((u, v)), [])) == 2 and fold["edges_assignment"][e] not in ("B", "C")
    ]


def _signed_area(points: np.ndarray) -> float:
    q = np.roll(points, -1, axis=0)
    return 0.5 * float(np.sum(points[:, 0] * q[:, 1] - points[:, 1] * q[:, 0]))


def _newell_normal(points: np.ndarray) -> np.ndarray:
    n = np.cross(points, np.roll(points, -1, axis=0)).sum(axis=0)
    return n / np.linalg.norm(n)


def _measure_fold_deg(
    fold: dict[str, Any], coords: np.ndarray, edge: int, face_a_first: bool = True
) -> float:
    """Signed fold angle of a hinge measured from folded coordinates, deg, with either face taken as A."""
    (fa, u, v), (fb, _, _) = _incidence(fold)[frozenset(fold["edges_vertices"][edge])]
    if not face_a_first:
        (fa, u, v), (fb, _, _) = (fb, v, u), (fa, u, v)
    faces = fold["faces_vertices"]
    n_a, n_b = _newell_normal(coords[faces[fa]]), _newell_normal(coords[faces[fb]])
    axis = (coords[v] - coords[u]) / np.linalg.norm(coords[v] - coords[u])
    return -math.degrees(math.atan2(float(np.dot(np.cross(n_a, n_b), axis)), float(np.dot(n_a, n_b))))


def _flat3(fold: dict[str, Any]) -> np.ndarray:
    flat = np.array(fold["vertices_coords"], dtype=np.float64)
    return np.column_stack([flat, np.zeros(len(flat))])


def _folded3(fold: dict[str, Any]) -> np.ndarray:
    (frame,) = fold["file_frames"]
    return np.array(frame["vertices_coords"], dtype=np.float64)


def _convex_overlap(p: np.ndarray, q: np.ndarray, tol: float = 1e-9) -> bool:
    """Whether two convex polygons overlap with positive area (separating-axis test)."""
    for poly in (p, q):
        for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True):
            normal = np.array([a[1] - b[1], b[0] - a[0]])
            sp, sq = p @ normal, q @ normal
            if sp.max() <= sq.min() + tol or sq.max() <= sp.min() + tol:
                return False
    return True


# ----------------------------------------------------------------------------------------------------------
# The module itself and the bundled files
# ----------------------------------------------------------------------------------------------------------


def test_generator_imports_only_stdlib_and_numpy() -> None:
    tree = ast.parse((PACKAGE_DIR / "generate.py").read_text(encoding="utf-8"))
    roots: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            roots.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, "relative imports would pull in the origami package"
            roots.add((node.module or "").split(".")[0])
    third_party = {root for root in roots if root not in sys.stdlib_module_names and root != "__future__"}
    assert third_party == {"numpy"}


def test_public_names() -> None:
    assert set(gen.__all__) == {
        "BUNDLED",
        "cube",
        "dual_tetra",
        "main",
        "miura_ori",
        "sheet16",
        "tetra4",
        "write_bundled",
    }
    assert list(gen.BUNDLED) == ["sheet16", "tetra4", "dual_tetra", "cube", "miura_8x8"]
    assert gen.BUNDLED["miura_8x8"]() == gen.miura_ori(8, 8)


def _same_json(a: Any, b: Any, where: str = "") -> str | None:
    """Where two parsed JSON values differ (None if they do not), floats to 1e-12 relative: numpy's SIMD
    trigonometry differs in the last bit between CPUs, so a file generated on one machine and regenerated
    on another may differ there and nowhere else."""
    if isinstance(a, float) or isinstance(b, float):
        ok = isinstance(a, (int, float)) and isinstance(b, (int, float))
        return None if ok and math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-15) else f"{where}: {a!r} != {b!r}"
    if isinstance(a, dict) and isinstance(b, dict):
        if a.keys() != b.keys():
            return f"{where}: keys {sorted(a.keys() ^ b.keys())} differ"
        return next((d for k in a if (d := _same_json(a[k], b[k], f"{where}.{k}"))), None)
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return f"{where}: length {len(a)} != {len(b)}"
        pairs = enumerate(zip(a, b, strict=True))
        return next((d for i, (x, y) in pairs if (d := _same_json(x, y, f"{where}[{i}]"))), None)
    return None if a == b else f"{where}: {a!r} != {b!r}"


def test_same_json_sees_a_real_change_but_not_the_last_bit() -> None:
    assert _same_json({"x": [32.20422750397001]}, {"x": [32.20422750397]}) is None
    assert _same_json({"x": [1.0, 2.0]}, {"x": [1.0, 2.001]}) == ".x[1]: 2.0 != 2.001"
    assert _same_json({"x": 1}, {"y": 1}) == ": keys ['x', 'y'] differ"
    assert _same_json({"x": "a"}, {"x": "b"}) == ".x: 'a' != 'b'"


def test_bundled_files_match_generator(tmp_path: pathlib.Path) -> None:
    written = gen.write_bundled(tmp_path / "new")
    assert [p.name for p in written] == [f"{name}.fold" for name in gen.BUNDLED]
    assert sorted(p.name for p in PATTERNS_DIR.glob("*.fold")) == sorted(p.name for p in written)
    for path in written:
        shipped = PATTERNS_DIR / path.name
        diff = _same_json(
            json.loads(shipped.read_text(encoding="utf-8")), json.loads(path.read_text(encoding="utf-8"))
        )
        assert diff is None, f"{shipped} is stale ({diff}): run `python -m origami.generate bundled`"


def test_written_files_are_deterministic_json_with_trailing_newline(tmp_path: pathlib.Path) -> None:
    first = gen.write_bundled(tmp_path / "a")
    second = gen.write_bundled(tmp_path / "b")
    for p, q in zip(first, second, strict=True):
        text = p.read_text(encoding="utf-8")
        assert text == q.read_text(encoding="utf-8")
        assert text.endswith("}\n") and not text.endswith("\n\n")
        assert json.loads(text) == gen.BUNDLED[p.stem]()


# ----------------------------------------------------------------------------------------------------------
# Invariants of every pattern
# ----------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", PATTERNS)
def test_fold_header(name: str) -> None:
    fold = PATTERNS[name]
    assert fold["file_spec"] == 1.2
    assert fold["file_creator"] == "origami.generate"
    assert fold["file_classes"] == ["singleModel"]
    assert fold["frame_classes"] == ["creasePattern"]
    assert fold["frame_attributes"] == ["2D"]
    assert fold["frame_unit"] == "mm"
    assert isinstance(fold["file_description"], str) and len(fold["file_description"]) > 40
    json.dumps(fold, allow_nan=False)


@pytest.mark.parametrize("name", PATTERNS)
def test_arrays_are_parallel(name: str) -> None:
    fold = PATTERNS[name]
    n_v, n_e, n_f = len(fold["vertices_coords"]), len(fold["edges_vertices"]), len(fold["faces_vertices"])
    assert all(len(xy) == 2 for xy in fold["vertices_coords"])
    assert all(len(uv) == 2 for uv in fold["edges_vertices"])
    for key, value in fold.items():
        if key.startswith("edges_"):
            assert len(value) == n_e, key
        elif key.startswith("faces_"):
            assert len(value) == n_f, key
        elif key.startswith("vertices_"):
            assert len(value) == n_v, key
    indices = [v for uv in fold["edges_vertices"] for v in uv] + [
        v for f in fold["faces_vertices"] for v in f
    ]
    assert set(indices) == set(range(n_v))
    for frame in fold.get("file_frames", []):
        assert frame["frame_parent"] == 0 and frame["frame_inherit"] is True
        assert frame["frame_classes"] == ["foldedForm"]
        assert len(frame["vertices_coords"]) == n_v and all(len(p) == 3 for p in frame["vertices_coords"])


@pytest.mark.parametrize("name", PATTERNS)
def test_faces_are_counter_clockwise(name: str) -> None:
    fold = PATTERNS[name]
    flat = np.array(fold["vertices_coords"])
    for f, face in enumerate(fold["faces_vertices"]):
        assert len(set(face)) == len(face) >= 3
        assert _signed_area(flat[face]) > 1e-6, f"face {f} is not counter-clockwise"


@pytest.mark.parametrize("name", PATTERNS)
def test_no_duplicate_vertices_and_no_t_junctions(name: str) -> None:
    fold = PATTERNS[name]
    flat = np.array(fold["vertices_coords"])
    if len(flat) > 2000:
        pytest.skip("quadratic check")
    distance = np.linalg.norm(flat[:, None] - flat[None], axis=-1)
    np.fill_diagonal(distance, np.inf)
    assert distance.min() > 1e-3
    for u, v in fold["edges_vertices"]:
        a, b = flat[u], flat[v]
        t = np.clip((flat - a) @ (b - a) / np.dot(b - a, b - a), 0.0, 1.0)
        gap = np.linalg.norm(flat - (a + t[:, None] * (b - a)), axis=1)
        gap[[u, v]] = np.inf
        assert gap.min() > 1e-6, f"a vertex lies on edge {u}-{v}"


@pytest.mark.parametrize("name", PATTERNS)
def test_faces_do_not_overlap(name: str) -> None:
    fold = PATTERNS[name]
    flat = np.array(fold["vertices_coords"])
    faces = [flat[f] for f in fold["faces_vertices"]]
    if len(faces) > 100:
        pytest.skip("quadratic check")
    for i, j in itertools.combinations(range(len(faces)), 2):
        assert not _convex_overlap(faces[i], faces[j]), f"faces {i} and {j} overlap"


@pytest.mark.parametrize("name", PATTERNS)
def test_edges_match_faces_and_hinges_come_first(name: str) -> None:
    fold = PATTERNS[name]
    table = _incidence(fold)
    keys = [frozenset(uv) for uv in fold["edges_vertices"]]
    assert len(set(keys)) == len(keys), "duplicate edge"
    assert set(keys) == set(table), "edges_vertices must be exactly the faces' sides"
    hinges = _hinges(fold)
    assert hinges == list(range(len(hinges)))
    for e, key in enumerate(keys):
        sides = table[key]
        if fold["edges_assignment"][e] == "B":
            assert len(sides) == 1
            (_, u, v) = sides[0]
            assert fold["edges_vertices"][e] == [u, v], "boundary edges run as in their face"
        else:
            assert len(sides) == 2
            (_, u, v), _ = sorted(sides)
            assert fold["edges_vertices"][e] == [u, v], "hinges run as in their lower-numbered face"


@pytest.mark.parametrize("name", PATTERNS)
def test_edge_values(name: str) -> None:
    fold = PATTERNS[name]
    hinges = set(_hinges(fold))
    sensors = [s for s in fold["edges_origami:sensor"] if s is not None]
    actuators = [a for a in fold["edges_origami:actuator"] if a is not None]
    assert sensors == list(range(len(sensors))), "sensor channels 0.. in hinge order"
    assert actuators == list(range(len(actuators))), "actuator channels 0.. in hinge order"
    for e, assignment in enumerate(fold["edges_assignment"]):
        values = {key: fold[key][e] for key in fold if key.startswith("edges_") and key != "edges_vertices"}
        if e not in hinges:
            assert assignment == "B"
            assert all(value is None for key, value in values.items() if key != "edges_assignment")
            continue
        angle = values["edges_foldAngle"]
        kind = values["edges_origami:hinge"]
        assert assignment in ("M", "V", "U", "F")
        assert -180.0 <= angle <= 180.0
        assert {"M": angle < 0, "V": angle > 0, "F": angle == 0, "U": True}[assignment]
        assert kind in ("free", "spring", "actuated")
        assert (values["edges_origami:actuator"] is not None) == (kind == "actuated")
        assert values["edges_origami:stiffness"] >= 0 and values["edges_origami:damping"] >= 0
        lo, hi = values["edges_origami:limits"]
        assert -180.0 <= lo <= values["edges_origami:restAngle"] <= hi <= 180.0
        assert lo <= angle <= hi


@pytest.mark.parametrize("name", PATTERNS)
def test_face_thickness_and_mass(name: str) -> None:
    fold = PATTERNS[name]
    flat = np.array(fold["vertices_coords"])
    for f, face in enumerate(fold["faces_vertices"]):
        thickness_mm = fold["faces_origami:thickness"][f]
        assert thickness_mm == 1.5
        expected_kg = _signed_area(flat[face]) * 1e-6 * thickness_mm * 1e-3 * DENSITY_KG_PER_M3
        assert fold["faces_origami:mass"][f] == pytest.approx(expected_kg, rel=1e-9)


# ----------------------------------------------------------------------------------------------------------
# Folded frames: rigid tiles, and angles that re-measure to edges_foldAngle
# ----------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", FOLDED)
def test_folded_tiles_are_congruent_to_flat_tiles(name: str) -> None:
    fold = FOLDED[name]
    flat, folded = _flat3(fold), _folded3(fold)
    for f, face in enumerate(fold["faces_vertices"]):
        d_flat = np.linalg.norm(flat[face][:, None] - flat[face][None], axis=-1)
        d_folded = np.linalg.norm(folded[face][:, None] - folded[face][None], axis=-1)
        np.testing.assert_allclose(d_folded, d_flat, rtol=1e-9, atol=1e-9, err_msg=f"face {f}")
        # Rigid, not mirrored: the folded normal agrees with the corners' handedness.
        p = folded[face]
        assert np.dot(np.cross(p[1] - p[0], p[2] - p[0]), _newell_normal(p)) > 0


@pytest.mark.parametrize("name", FOLDED)
def test_folded_frame_reproduces_fold_angles(name: str) -> None:
    fold = FOLDED[name]
    folded = _folded3(fold)
    for e in _hinges(fold):
        expected = fold["edges_foldAngle"][e]
        assert _measure_fold_deg(fold, folded, e) == pytest.approx(expected, abs=1e-7), f"edge {e}"
        assert _measure_fold_deg(fold, folded, e, face_a_first=False) == pytest.approx(expected, abs=1e-7)


@pytest.mark.parametrize("name", FOLDED)
def test_folded_frame_keeps_face_zero_in_place(name: str) -> None:
    fold = FOLDED[name]
    face = fold["faces_vertices"][0]
    np.testing.assert_allclose(_folded3(fold)[face], _flat3(fold)[face], atol=1e-9)


# ----------------------------------------------------------------------------------------------------------
# The devices
# ----------------------------------------------------------------------------------------------------------


def test_sheet16() -> None:
    fold = gen.sheet16()
    flat = np.array(fold["vertices_coords"])
    expected = {(x, y) for x in (0.0, 20.0, 40.0) for y in (0.0, 20.0, 40.0)}
    expected |= {(10.0, 10.0), (30.0, 10.0), (10.0, 30.0), (30.0, 30.0)}
    assert {tuple(p) for p in fold["vertices_coords"]} == expected
    assert len(fold["vertices_coords"]) == 13
    assert len(fold["faces_vertices"]) == 16
    assert len(fold["edges_vertices"]) == 28
    assert fold["edges_assignment"] == ["U"] * 20 + ["B"] * 8
    hinges = _hinges(fold)
    assert hinges == list(range(20))
    assert [fold["edges_origami:sensor"][e] for e in hinges] == list(range(20))
    assert fold["edges_origami:actuator"] == [None] * 28
    assert fold["edges_origami:hinge"] == ["spring"] * 20 + [None] * 8
    assert fold["edges_foldAngle"] == [0.0] * 20 + [None] * 8
    assert fold["edges_origami:limits"] == [[-180.0, 180.0]] * 20 + [None] * 8
    assert fold["edges_origami:restAngle"] == [0.0] * 20 + [None] * 8
    assert all(1e-5 <= k <= 1e-3 for k in fold["edges_origami:stiffness"][:20])
    assert all(1e-7 <= c <= 1e-5 for c in fold["edges_origami:damping"][:20])
    centre = [v for v, p in enumerate(fold["vertices_coords"]) if p == [20.0, 20.0]]
    assert centre and centre[0] in fold["faces_vertices"][0], "the reference tile touches the centre vertex"
    # 16 isosceles triangles: a 20 mm base and two equal sides, 10 mm high.
    for face in fold["faces_vertices"]:
        sides = sorted(np.linalg.norm(flat[face] - np.roll(flat[face], -1, axis=0), axis=1))
        assert sides == pytest.approx([math.sqrt(200.0), math.sqrt(200.0), 20.0])
        assert _signed_area(flat[face]) == pytest.approx(100.0)
    boundary_vertices = {v for e, uv in enumerate(fold["edges_vertices"]) if e >= 20 for v in uv}
    interior = [tuple(fold["vertices_coords"][v]) for v in range(13) if v not in boundary_vertices]
    assert sorted(interior) == [(10.0, 10.0), (10.0, 30.0), (20.0, 20.0), (30.0, 10.0), (30.0, 30.0)]


@pytest.mark.parametrize("edge_mm", [30.0, 12.0])
def test_tetra4(edge_mm: float) -> None:
    fold = gen.tetra4(edge_mm)
    assert (len(fold["vertices_coords"]), len(fold["edges_vertices"]), len(fold["faces_vertices"])) == (
        6,
        9,
        4,
    )
    assert _hinges(fold) == [0, 1, 2]
    assert fold["edges_assignment"][:3] == ["V"] * 3
    assert fold["edges_foldAngle"][:3] == [TETRA_FOLD_DEG] * 3
    assert TETRA_FOLD_DEG == pytest.approx(109.47122063449069, abs=1e-12)
    assert fold["edges_origami:hinge"][:3] == ["actuated"] * 3
    assert fold["edges_origami:sensor"][:3] == fold["edges_origami:actuator"][:3] == [0, 1, 2]
    flat = np.array(fold["vertices_coords"])
    for face in fold["faces_vertices"]:
        sides = np.linalg.norm(flat[face] - np.roll(flat[face], -1, axis=0), axis=1)
        np.testing.assert_allclose(sides, edge_mm, rtol=1e-12)
    # Face 0 is the central tile: it shares an edge with every other face.
    table = _incidence(fold)
    assert all({s[0] for s in table[frozenset(fold["edges_vertices"][e])]} == {0, e + 1} for e in range(3))
    # Closed: the three outer corners meet at the apex, above the central tile.
    folded = _folded3(fold)
    outer = sorted({v for f in fold["faces_vertices"][1:] for v in f} - set(fold["faces_vertices"][0]))
    assert len(outer) == 3
    np.testing.assert_allclose(folded[outer], folded[outer[:1]].repeat(3, axis=0), atol=1e-8)
    centroid = folded[fold["faces_vertices"][0]].mean(axis=0)
    np.testing.assert_allclose(folded[outer[0]] - centroid, [0, 0, edge_mm * math.sqrt(2.0 / 3.0)], atol=1e-8)


def test_dual_tetra() -> None:
    edge_mm = 30.0
    fold = gen.dual_tetra(edge_mm)
    assert (len(fold["vertices_coords"]), len(fold["edges_vertices"]), len(fold["faces_vertices"])) == (
        10,
        17,
        8,
    )
    assert _hinges(fold) == list(range(7))
    assert fold["edges_origami:sensor"][:7] == list(range(7))
    assert fold["edges_origami:actuator"][:7] == [0, 1, 2, 3, 4, 5, None]
    assert fold["edges_origami:hinge"][:7] == ["actuated"] * 6 + ["spring"]
    assert fold["edges_foldAngle"][:7] == [TETRA_FOLD_DEG] * 6 + [0.0]
    table = _incidence(fold)
    sides = [sorted(s[0] for s in table[frozenset(fold["edges_vertices"][e])]) for e in range(7)]
    assert sides == [[0, 1], [0, 2], [0, 3], [4, 5], [4, 6], [4, 7], [1, 5]]
    # Exactly one edge is shared between the two modules, and it is the connecting hinge.
    crossing = [key for key, s in table.items() if len(s) == 2 and (s[0][0] < 4) != (s[1][0] < 4)]
    assert crossing == [frozenset(fold["edges_vertices"][6])]
    # Each module on its own is a tetra4 net of the same size, and each closes.
    folded = _folded3(fold)
    for faces in ([0, 1, 2, 3], [4, 5, 6, 7]):
        corners = [fold["faces_vertices"][f] for f in faces]
        outer = sorted({v for c in corners[1:] for v in c} - set(corners[0]))
        assert len(outer) == 3
        spread = np.ptp(folded[outer], axis=0)
        assert np.all(spread < 1e-8), "the module's corners meet at its apex"


def test_cube() -> None:
    edge_mm = 30.0
    fold = gen.cube(edge_mm)
    assert (len(fold["vertices_coords"]), len(fold["edges_vertices"]), len(fold["faces_vertices"])) == (
        14,
        19,
        6,
    )
    assert _hinges(fold) == list(range(5))
    assert fold["edges_assignment"][:5] == ["V"] * 5
    assert fold["edges_foldAngle"][:5] == [90.0] * 5
    assert fold["edges_origami:hinge"][:5] == ["actuated"] * 5
    assert fold["edges_origami:sensor"][:5] == fold["edges_origami:actuator"][:5] == list(range(5))
    flat = np.array(fold["vertices_coords"])
    for face in fold["faces_vertices"]:
        assert len(face) == 4 and _signed_area(flat[face]) == pytest.approx(edge_mm**2)
    neighbours = [0] * 6
    for s in _incidence(fold).values():
        if len(s) == 2:
            for f, _, _ in s:
                neighbours[f] += 1
    assert neighbours[0] == 4, "face 0 is the cross centre"
    assert sorted(neighbours) == [1, 1, 1, 1, 2, 4], "a cross of six squares"
    # Closed: every folded vertex is a corner of the cube standing on face 0.
    folded = _folded3(fold)
    x0, y0 = flat[fold["faces_vertices"][0]].min(axis=0)
    corners = {
        (x0 + i * edge_mm, y0 + j * edge_mm, k * edge_mm) for i in (0, 1) for j in (0, 1) for k in (0, 1)
    }
    landed = {tuple(np.round(p, 6) + 0.0) for p in folded}
    assert landed == {tuple(np.round(c, 6)) for c in corners}
    normals = {tuple(np.round(_newell_normal(folded[f]), 9) + 0.0) for f in fold["faces_vertices"]}
    assert len(normals) == 6, "six distinct sides"


# ----------------------------------------------------------------------------------------------------------
# Miura-ori
# ----------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("case", MIURA_CASES)
def test_miura_structure(case: str) -> None:
    kw = MIURA_CASES[case]
    rows, cols = kw["rows"], kw["cols"]
    a, b = kw.get("a_mm", 10.0), kw.get("b_mm", 10.0)
    gamma = math.radians(kw.get("sector_deg", 60.0))
    fold = PATTERNS[f"miura_{case}"]
    flat = np.array(fold["vertices_coords"])
    assert len(flat) == (rows + 1) * (cols + 1)
    assert len(fold["faces_vertices"]) == rows * cols
    n_zigzag, n_straight = (cols - 1) * rows, (rows - 1) * cols
    assert _hinges(fold) == list(range(n_zigzag + n_straight))
    assert len(fold["edges_vertices"]) == n_zigzag + n_straight + 2 * (rows + cols)
    for face in fold["faces_vertices"]:
        p = flat[face]
        assert len(face) == 4
        np.testing.assert_allclose(p[0] + p[2], p[1] + p[3], atol=1e-9)  # a parallelogram
        straight, zigzag = p[1] - p[0], p[3] - p[0]
        assert np.linalg.norm(straight) == pytest.approx(b)
        assert np.linalg.norm(zigzag) == pytest.approx(a)
        cos_sector = abs(np.dot(straight, zigzag)) / (a * b)
        assert cos_sector == pytest.approx(math.cos(gamma))
        assert straight[1] == pytest.approx(0.0, abs=1e-12)
    n_h = n_zigzag + n_straight
    assert fold["edges_origami:hinge"] == ["free"] * n_h + [None] * (len(fold["edges_vertices"]) - n_h)
    assert all(s is None for s in fold["edges_origami:sensor"])
    assert all(s is None for s in fold["edges_origami:actuator"])


@pytest.mark.parametrize("case", MIURA_CASES)
def test_miura_assignments_alternate_and_agree_with_signs(case: str) -> None:
    kw = MIURA_CASES[case]
    rows, cols = kw["rows"], kw["cols"]
    fold = PATTERNS[f"miura_{case}"]
    table = _incidence(fold)
    zigzag_lines: dict[int, set[str]] = {}
    straight_lines: dict[int, list[str]] = {}
    for e in _hinges(fold):
        assignment, angle = fold["edges_assignment"][e], fold["edges_foldAngle"][e]
        assert assignment in ("M", "V")
        assert (angle < 0) if assignment == "M" else (angle > 0), f"edge {e}: {assignment} {angle}"
        fa, fb = sorted(s[0] for s in table[frozenset(fold["edges_vertices"][e])])
        if fa // cols == fb // cols:  # same row: a zigzag crease at column line c
            assert fb == fa + 1
            zigzag_lines.setdefault(fb % cols, set()).add(assignment)
        else:  # same column: a straight crease at row line r
            assert fb == fa + cols
            straight_lines.setdefault(fb // cols, []).append(assignment)
    assert len(zigzag_lines) == cols - 1 and len(straight_lines) == rows - 1
    zig = [zigzag_lines[c] for c in sorted(zigzag_lines)]
    assert all(len(s) == 1 for s in zig), "each zigzag line is all M or all V"
    assert all(s != t for s, t in itertools.pairwise(zig)), "zigzag lines alternate line by line"
    for line in straight_lines.values():
        assert all(s != t for s, t in itertools.pairwise(line)), "straight creases alternate along the line"
    # Each interior vertex has three creases of one kind and one of the other (Maekawa).
    for v in range(len(fold["vertices_coords"])):
        kinds = [fold["edges_assignment"][e] for e in _hinges(fold) if v in fold["edges_vertices"][e]]
        if len(kinds) == 4:
            assert abs(kinds.count("M") - kinds.count("V")) == 2


@pytest.mark.parametrize("case", MIURA_CASES)
def test_miura_zigzag_fold_angle_is_the_parameter(case: str) -> None:
    kw = MIURA_CASES[case]
    fold = PATTERNS[f"miura_{case}"]
    n_zigzag = (kw["cols"] - 1) * kw["rows"]
    zigzag = np.abs(fold["edges_foldAngle"][:n_zigzag])
    np.testing.assert_allclose(zigzag, kw.get("fold_deg", 60.0), atol=1e-7)


def test_miura_bundled_file_has_folded_frame() -> None:
    fold = json.loads((PATTERNS_DIR / "miura_8x8.fold").read_text(encoding="utf-8"))
    (frame,) = fold["file_frames"]
    assert frame["frame_classes"] == ["foldedForm"]
    assert frame["frame_parent"] == 0 and frame["frame_inherit"] is True
    folded = np.array(frame["vertices_coords"])
    assert folded.shape == (81, 3) and np.ptp(folded[:, 2]) > 1.0
    for e in _hinges(fold):
        assert _measure_fold_deg(fold, folded, e) == pytest.approx(fold["edges_foldAngle"][e], abs=1e-7)


def test_miura_flat_state() -> None:
    fold = gen.miura_ori(3, 3, fold_deg=0.0)
    hinges = _hinges(fold)
    assert [fold["edges_foldAngle"][e] for e in hinges] == [0.0] * len(hinges)
    np.testing.assert_allclose(_folded3(fold), _flat3(fold), atol=1e-9)
    assert [fold["edges_assignment"][e] for e in hinges] == [
        fold["edges_assignment"][e] for e in _hinges(gen.miura_ori(3, 3))
    ]


def test_miura_100x100_is_fast() -> None:
    start = time.perf_counter()
    fold = gen.miura_ori(100, 100)
    elapsed = time.perf_counter() - start
    assert len(fold["faces_vertices"]) == 10_000
    assert len(_hinges(fold)) == 2 * 99 * 100
    assert elapsed < 5.0, f"miura_ori(100, 100) took {elapsed:.2f} s"


@pytest.mark.parametrize(
    "kw",
    [
        {"rows": 0, "cols": 3},
        {"rows": 3, "cols": -1},
        {"rows": 2.5, "cols": 3},
        {"rows": 3, "cols": 3, "a_mm": 0.0},
        {"rows": 3, "cols": 3, "b_mm": float("nan")},
        {"rows": 3, "cols": 3, "sector_deg": 0.0},
        {"rows": 3, "cols": 3, "sector_deg": 90.0},
        {"rows": 3, "cols": 3, "fold_deg": 180.0},
        {"rows": 3, "cols": 3, "fold_deg": -1.0},
    ],
)
def test_miura_rejects_bad_input(kw: dict[str, Any]) -> None:
    with pytest.raises(ValueError):
        gen.miura_ori(**kw)


@pytest.mark.parametrize("builder", [gen.tetra4, gen.dual_tetra, gen.cube])
def test_nets_reject_bad_edge(builder: Any) -> None:
    for bad in (0.0, -3.0, float("inf")):
        with pytest.raises(ValueError, match="edge_mm"):
            builder(bad)


# ----------------------------------------------------------------------------------------------------------
# Command line
# ----------------------------------------------------------------------------------------------------------


def test_cli_miura(tmp_path: pathlib.Path) -> None:
    out = tmp_path / "out.fold"
    gen.main(
        ["miura", "--rows", "4", "--cols", "6", "--sector-deg", "55", "--fold-deg", "80", "-o", str(out)]
    )
    assert json.loads(out.read_text(encoding="utf-8")) == gen.miura_ori(4, 6, sector_deg=55.0, fold_deg=80.0)


def test_cli_devices(tmp_path: pathlib.Path) -> None:
    out = tmp_path / "cube.fold"
    gen.main(["cube", "--edge-mm", "25", "-o", str(out)])
    assert json.loads(out.read_text(encoding="utf-8")) == gen.cube(25.0)
    out = tmp_path / "sheet.fold"
    gen.main(["sheet16", "-o", str(out)])
    assert json.loads(out.read_text(encoding="utf-8")) == gen.sheet16()


def test_cli_bundled(tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]) -> None:
    gen.main(["bundled", str(tmp_path)])
    printed = capsys.readouterr().out.split()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(f"{name}.fold" for name in gen.BUNDLED)
    assert len(printed) == len(gen.BUNDLED)


def test_cli_rejects_bad_input(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        gen.main(["miura", "--rows", "0", "--cols", "3"])
    assert exit_info.value.code == 2
    assert "rows" in capsys.readouterr().err
