"""Tests of `origami.Kinematics`: tile-chain forward kinematics, measured fold angles, loop closure.

Expectations come from geometry derived here by hand or with numpy: the tetrahedron's apex, the cube's
corners, a straight fold line across the sensing sheet, Rodrigues rotations about hinge axes, and a BFS
written independently from the documented rule.
"""

from __future__ import annotations

import json
import math
from collections import deque
from collections.abc import Callable
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import origami
from origami import Kinematics, KinematicsError, Pattern

TETRA_FOLD_DEG = 180.0 - math.degrees(math.acos(1.0 / 3.0))  # 109.47 deg: the paper's 180 - 70.53
TREE_PATTERNS = ["tetra4", "cube", "dual_tetra"]
ALL_BUNDLED = ["cube", "dual_tetra", "miura_8x8", "sheet16", "tetra4"]

# ----------------------------------------------------------------------------------------------------------
# Helpers
# ----------------------------------------------------------------------------------------------------------


@cache
def bundled(name: str) -> Pattern:
    return origami.load_pattern(name)


@cache
def kin(name: str, root: int = 0) -> Kinematics:
    return Kinematics(bundled(name), root=root)


def square(assignment: str = "V", angle: float | None = None) -> Pattern:
    """Unit square, faces [0, 1, 2] and [0, 2, 3], one hinge along the diagonal 0-2 (edge 4)."""
    return Pattern.from_fold(
        {
            "vertices_coords": [[0, 0], [1, 0], [1, 1], [0, 1]],
            "faces_vertices": [[0, 1, 2], [0, 2, 3]],
            "edges_vertices": [[0, 1], [1, 2], [2, 3], [3, 0], [0, 2]],
            "edges_assignment": ["B", "B", "B", "B", assignment],
            "edges_foldAngle": [None, None, None, None, angle],
        }
    )


def fan() -> Pattern:
    """Unit square cut into four triangles around its centre: face k = [k, k+1, 4]; spoke k (edge k, hinge
    k) runs from corner k to the centre, so hinge 0 joins tiles 0 and 3, hinge 1 tiles 0 and 1, hinge 2
    tiles 1 and 2, hinge 3 tiles 2 and 3. One loop, around the centre."""
    return Pattern.from_fold(
        {
            "vertices_coords": [[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]],
            "faces_vertices": [[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]],
            "edges_vertices": [[0, 4], [1, 4], [2, 4], [3, 4], [0, 1], [1, 2], [2, 3], [3, 0]],
            "edges_assignment": ["U", "U", "U", "U", "B", "B", "B", "B"],
        }
    )


def squares(n: int) -> Pattern:
    """`n` separate two-triangle unit squares along x, 1 apart: n components, tiles 2i and 2i + 1."""
    coords, faces = [], []
    for i in range(n):
        x0 = 2.0 * i
        base = len(coords)
        coords += [[x0, 0], [x0 + 1, 0], [x0 + 1, 1], [x0, 1]]
        faces += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
    return Pattern.from_fold({"vertices_coords": coords, "faces_vertices": faces})


def tile_vertices(p: Pattern) -> list[list[int]]:
    faces = p.faces
    return [sorted({v for f in tile for v in faces[f]}) for tile in p.tile_faces]


def apply(pose: np.ndarray, pts: np.ndarray) -> np.ndarray:
    return pts @ pose[:3, :3].T + pose[:3, 3]


def newell_normal(pts: np.ndarray) -> np.ndarray:
    n = np.cross(pts, np.roll(pts, -1, axis=0)).sum(axis=0)
    return n / np.linalg.norm(n)


def angle_arrays(n: int, bound: float = math.pi) -> st.SearchStrategy[np.ndarray]:
    return hnp.arrays(np.float64, n, elements=st.floats(-bound, bound, allow_nan=False))


def reference_tree(
    n_tiles: int, hinge_tiles: np.ndarray, root: int
) -> tuple[list[int], list[tuple[int, int, int]]]:
    """BFS over the tile graph from `root`, each tile's hinges in increasing index; then every other
    component from its lowest tile. Returns (roots, [(parent, child, hinge)] in BFS order)."""
    adjacency: list[list[tuple[int, int]]] = [[] for _ in range(n_tiles)]
    for k, (a, b) in enumerate(hinge_tiles.tolist()):
        adjacency[a].append((k, b))
        adjacency[b].append((k, a))
    for row in adjacency:
        row.sort()
    seen = [False] * n_tiles
    roots, steps = [], []
    for start in [root, *[t for t in range(n_tiles) if t != root]]:
        if seen[start]:
            continue
        seen[start] = True
        roots.append(start)
        queue = deque([start])
        while queue:
            t = queue.popleft()
            for k, n in adjacency[t]:
                if not seen[n]:
                    seen[n] = True
                    steps.append((t, n, k))
                    queue.append(n)
    return roots, steps


def graph_distances(n_tiles: int, hinge_tiles: np.ndarray, source: int) -> list[float]:
    dist = [math.inf] * n_tiles
    dist[source] = 0
    frontier = [source]
    while frontier:
        nxt = []
        for t in frontier:
            for a, b in hinge_tiles.tolist():
                for x, y in ((a, b), (b, a)):
                    if x == t and dist[y] == math.inf:
                        dist[y] = dist[t] + 1
                        nxt.append(y)
        frontier = nxt
    return dist


def check_rigid_tiles(p: Pattern, poses: np.ndarray) -> None:
    """Every pose is a proper rigid motion and every tile keeps its flat shape."""
    flat = p.vertices
    assert poses.shape == (p.n_tiles, 4, 4)
    np.testing.assert_array_equal(poses[:, 3, :], np.broadcast_to([0.0, 0.0, 0.0, 1.0], (p.n_tiles, 4)))
    r = poses[:, :3, :3]
    np.testing.assert_allclose(r @ r.transpose(0, 2, 1), np.broadcast_to(np.eye(3), r.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-12)
    for t, vs in enumerate(tile_vertices(p)):
        moved = apply(poses[t], flat[vs])
        d_flat = np.linalg.norm(flat[vs][:, None] - flat[vs][None], axis=-1)
        d_moved = np.linalg.norm(moved[:, None] - moved[None], axis=-1)
        np.testing.assert_allclose(d_moved, d_flat, atol=1e-12)


def check_tree_steps(p: Pattern, k: Kinematics, angles: np.ndarray, poses: np.ndarray) -> None:
    """Each tree child sits where its flat shape, turned about the hinge axis by the hinge angle toward the
    parent's normal (positive, valley) or away from it (negative, mountain), puts it in the parent's frame."""
    flat = p.vertices
    tv = tile_vertices(p)
    faces, tile_faces, axis_vertices = p.faces, p.tile_faces, p.hinge_axis_vertices
    for parent, child, hinge in k.tree.tolist():
        rel = np.linalg.inv(poses[parent]) @ poses[child]
        got = apply(rel, flat[tv[child]])
        u, v = flat[axis_vertices[hinge]]
        axis = (v - u) / np.linalg.norm(v - u)
        normal = newell_normal(flat[faces[tile_faces[parent][0]]])
        w0 = flat[tv[child]] - u
        along = w0 @ axis
        perp = w0 - np.outer(along, axis)
        dist = np.linalg.norm(perp, axis=1)
        e = perp / np.where(dist > 0, dist, 1.0)[:, None]
        th = angles[hinge]
        expected = u + np.outer(along, axis) + dist[:, None] * (math.cos(th) * e + math.sin(th) * normal)
        np.testing.assert_allclose(got, expected, atol=1e-12, err_msg=f"tree step {(parent, child, hinge)}")


def check_fold_uses_vertex_tiles(p: Pattern, k: Kinematics, coords: np.ndarray, poses: np.ndarray) -> None:
    """fold() takes each vertex from the tile containing it that is nearest the root in BFS order."""
    rank = {t: i for i, t in enumerate(k.tile_order.tolist())}
    owner = [-1] * p.n_vertices
    for t, vs in enumerate(tile_vertices(p)):
        for v in vs:
            if owner[v] < 0 or rank[t] < rank[owner[v]]:
                owner[v] = t
    assert k.vertex_tiles.tolist() == owner
    for v in range(p.n_vertices):
        np.testing.assert_allclose(coords[v], apply(poses[owner[v]], p.vertices[v]), atol=1e-15)


# ----------------------------------------------------------------------------------------------------------
# The paper's devices
# ----------------------------------------------------------------------------------------------------------


def test_tetrahedron_closes_at_the_paper_angle() -> None:
    p = bundled("tetra4")
    np.testing.assert_allclose(np.degrees(p.hinge_fold_angles), TETRA_FOLD_DEG, atol=1e-9)
    k = kin("tetra4")
    # The base (tile 0) stays; a regular tetrahedron's apex is above the base's centroid at a sqrt(2/3).
    base = p.vertices[p.faces[0]]
    edge = np.linalg.norm(base[1] - base[0])
    np.testing.assert_allclose(edge, 0.030, rtol=1e-12)
    apex = base.mean(axis=0) + np.array([0.0, 0.0, edge * math.sqrt(2.0 / 3.0)])
    corners = [v for v in range(p.n_vertices) if v not in p.faces[0]]
    assert len(corners) == 3
    coords = k.fold(np.full(3, math.radians(TETRA_FOLD_DEG)))
    np.testing.assert_allclose(coords[corners], np.broadcast_to(apex, (3, 3)), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(coords[p.faces[0]], base)
    for deg in (100.0, 120.0):
        c = k.fold(np.full(3, math.radians(deg)))[corners]
        spread = max(np.linalg.norm(c[i] - c[j]) for i in range(3) for j in range(i))
        assert spread > 1e-3, deg


def test_cube_closes_at_90_degrees() -> None:
    k = kin("cube")
    mm = 1e-3
    # Derived by hand from the cross-shaped net: bottom [30, 60] x [60, 90] stays, the four sides stand up,
    # and face 5 (beyond face 4) becomes the lid at z = 30 mm.
    meet = {
        (60, 60, 30): [4, 11],
        (60, 90, 30): [5, 6, 13],
        (30, 90, 30): [7, 9, 12],
        (30, 60, 30): [8, 10],
    }
    coords = k.fold(np.full(5, math.pi / 2))
    for point, group in meet.items():
        np.testing.assert_allclose(
            coords[group], np.broadcast_to(np.array(point) * mm, (len(group), 3)), atol=1e-12
        )
    corners = {tuple(np.round(c / mm, 9)) for c in coords}
    assert corners == {(x, y, z) for x in (30, 60) for y in (60, 90) for z in (0, 30)}
    at80 = k.fold(np.full(5, math.radians(80)))
    for group in meet.values():
        spread = max(np.linalg.norm(at80[a] - at80[b]) for a in group for b in group)
        assert spread > 1e-3


SHEET_LINES_MM = {
    "y = 20": lambda x, y: y - 20,
    "x = 20": lambda x, y: x - 20,
    "y = x": lambda x, y: y - x,
    "y = 40 - x": lambda x, y: x + y - 40,
}


def sheet_line_hinges(line: str) -> list[int]:
    p = bundled("sheet16")
    on = SHEET_LINES_MM[line]
    xy = p.vertices[:, :2] / 1e-3
    return [
        h
        for h, (a, b) in enumerate(p.hinge_axis_vertices)
        if abs(on(*xy[a])) < 1e-9 and abs(on(*xy[b])) < 1e-9
    ]


def test_sheet16_straight_lines() -> None:
    assert {line: len(sheet_line_hinges(line)) for line in SHEET_LINES_MM} == {
        "y = 20": 2,
        "x = 20": 2,
        "y = x": 4,
        "y = 40 - x": 4,
    }


@settings(max_examples=60, deadline=None)
@given(line=st.sampled_from(list(SHEET_LINES_MM)), angle=st.floats(-math.pi, math.pi, allow_nan=False))
def test_sheet16_straight_fold_line_closes(line: str, angle: float) -> None:
    k = kin("sheet16")
    a = np.zeros(20)
    a[sheet_line_hinges(line)] = angle
    residual = k.closure_residual(a)
    assert residual.shape == (5, 6)
    np.testing.assert_allclose(residual, 0.0, atol=1e-12)
    if abs(angle) < math.pi - 1e-6:
        np.testing.assert_allclose(k.fold_angles(k.fold(a)), a, atol=1e-9)


@pytest.mark.parametrize("angle", [0.7, -1.2, math.pi / 2])
def test_sheet16_fold_along_y20_geometry(angle: float) -> None:
    """Tile 0 lies above y = 20 mm: the half below turns about the line toward +z for a valley."""
    p = bundled("sheet16")
    a = np.zeros(20)
    a[sheet_line_hinges("y = 20")] = angle
    coords = kin("sheet16").fold(a)
    x, y = p.vertices[:, 0], p.vertices[:, 1]
    y0 = 0.020
    d = np.clip(y0 - y, 0, None)
    expected = np.column_stack([x, np.where(y < y0, y0 - d * math.cos(angle), y), d * math.sin(angle)])
    np.testing.assert_allclose(coords, expected, atol=1e-15)


@pytest.mark.parametrize("hinge", range(20))
def test_sheet16_single_hinge_does_not_close(hinge: int) -> None:
    """Every sheet16 hinge touches an interior vertex, so folding it alone breaks that vertex's loop."""
    a = np.zeros(20)
    a[hinge] = 0.5
    residual = kin("sheet16").closure_residual(a)
    assert np.abs(residual).max() > 0.1


def test_sheet16_loop_count_is_interior_vertex_count() -> None:
    p = bundled("sheet16")
    k = kin("sheet16")
    boundary = {
        v for e, letter in zip(p.edges.tolist(), p.edges_assignment, strict=True) if letter == "B" for v in e
    }
    interior = set(range(p.n_vertices)) - boundary
    assert len(interior) == 5
    assert len(k.loop_hinges) == 5 == p.n_hinges - (p.n_tiles - 1)


def test_flat_state_closes() -> None:
    for name in ALL_BUNDLED:
        k = kin(name)
        np.testing.assert_array_equal(k.closure_residual(np.zeros(k.n_hinges)), 0.0)
        np.testing.assert_allclose(k.fold(np.zeros(k.n_hinges)), bundled(name).vertices, atol=0)


# ----------------------------------------------------------------------------------------------------------
# Sign convention
# ----------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("angle", [0.6, -0.6, 2.5, -2.5])
def test_valley_turns_child_toward_parent_normal(angle: float) -> None:
    """Rotation about the diagonal by hand: the off-axis corner is sqrt(1/2) from it, above (0.5, 0.5)."""
    p = square("V" if angle > 0 else "M")
    c, s = math.cos(angle), math.sin(angle)
    h = math.sqrt(0.5)
    root0 = Kinematics(p, root=0).fold(np.array([angle]))  # tile 1 (corner 3) moves
    np.testing.assert_allclose(root0[:3], p.vertices[:3], atol=0)
    np.testing.assert_allclose(root0[3], [0.5 - 0.5 * c, 0.5 + 0.5 * c, h * s], atol=1e-15)
    root1 = Kinematics(p, root=1).fold(np.array([angle]))  # tile 0 (corner 1) moves
    np.testing.assert_allclose(root1[[0, 2, 3]], p.vertices[[0, 2, 3]], atol=0)
    np.testing.assert_allclose(root1[1], [0.5 + 0.5 * c, 0.5 - 0.5 * c, h * s], atol=1e-15)
    assert np.sign(root0[3, 2]) == np.sign(root1[1, 2]) == np.sign(angle)  # valley up, mountain down


def test_tetra_valley_lifts_corners() -> None:
    p = bundled("tetra4")
    height = 0.030 * math.sqrt(3) / 2  # of a corner tile, from its hinge
    for th in (0.3, 1.0, -0.8):
        coords = kin("tetra4").fold(np.full(3, th))
        corners = [v for v in range(p.n_vertices) if v not in p.faces[0]]
        np.testing.assert_allclose(coords[corners, 2], height * math.sin(th), atol=1e-15)


# ----------------------------------------------------------------------------------------------------------
# Root and components
# ----------------------------------------------------------------------------------------------------------


@settings(max_examples=40, deadline=None)
@given(data=st.data(), name=st.sampled_from(ALL_BUNDLED))
def test_root_tile_stays_flat(data: st.DataObject, name: str) -> None:
    p = bundled(name)
    root = data.draw(st.integers(0, p.n_tiles - 1), label="root")
    k = Kinematics(p, root=root)
    assert k.root == root
    assert k.roots.tolist() == [root]
    a = data.draw(angle_arrays(p.n_hinges), label="angles")
    poses = k.tile_poses(a)
    np.testing.assert_allclose(poses[root], np.eye(4), atol=1e-15)
    vs = tile_vertices(p)[root]
    np.testing.assert_allclose(k.fold(a)[vs], p.vertices[vs], atol=1e-15)


def test_components_are_rooted_at_their_lowest_tile() -> None:
    p = squares(3)  # components {0, 1}, {2, 3}, {4, 5}
    a = np.array([0.4, -1.1, 2.0])
    for root, roots in [(0, [0, 2, 4]), (1, [1, 2, 4]), (3, [3, 0, 4]), (5, [5, 0, 2])]:
        k = Kinematics(p, root=root)
        assert k.roots.tolist() == roots
        poses = k.tile_poses(a)
        for r in roots:
            np.testing.assert_allclose(poses[r], np.eye(4), atol=0)
        assert k.tile_parent.tolist().count(-1) == 3
        assert len(k.tree) == p.n_tiles - 3
        check_rigid_tiles(p, poses)
        check_tree_steps(p, k, a, poses)


# ----------------------------------------------------------------------------------------------------------
# Spanning tree
# ----------------------------------------------------------------------------------------------------------


def test_tree_tie_break_by_hinge_index() -> None:
    """From tile 0, hinge 0 (to tile 3) comes before hinge 1 (to tile 1), so tile 3 is dequeued first and
    places tile 2, although tile 1 has the lower index."""
    k = Kinematics(fan(), root=0)
    assert k.tree.tolist() == [[0, 3, 0], [0, 1, 1], [3, 2, 3]]
    assert k.loop_hinges.tolist() == [2]
    assert k.tile_order.tolist() == [0, 3, 1, 2]
    assert k.tile_parent.tolist() == [-1, 0, 3, 0]
    assert k.tile_hinge.tolist() == [-1, 1, 3, 0]
    k2 = Kinematics(fan(), root=2)
    assert k2.tree.tolist() == [[2, 1, 2], [2, 3, 3], [1, 0, 1]]
    assert k2.loop_hinges.tolist() == [0]


CASES = [(name, root) for name in ALL_BUNDLED for root in (0, 1, 3)] + [("miura_8x8", 36), ("sheet16", 11)]


@pytest.mark.parametrize(("name", "root"), CASES)
def test_tree_is_the_documented_bfs(name: str, root: int) -> None:
    p = bundled(name)
    k = Kinematics(p, root=root)
    roots, steps = reference_tree(p.n_tiles, p.hinge_tiles, root)
    assert k.roots.tolist() == roots
    tree = k.tree
    assert tree.dtype == np.int64 and tree.shape == (p.n_tiles - len(roots), 3)
    assert [tuple(r) for r in tree.tolist()] == steps
    assert k.tile_order.tolist() == [root] + [c for _, c, _ in steps]
    # Depth along the tree equals the graph distance from the root.
    dist = graph_distances(p.n_tiles, p.hinge_tiles, root)
    depth = {root: 0}
    for parent, child, hinge in steps:
        depth[child] = depth[parent] + 1
        assert sorted(p.hinge_tiles[hinge].tolist()) == sorted([parent, child])
    assert all(depth[t] == dist[t] for t in range(p.n_tiles))
    in_tree = {h for _, _, h in steps}
    assert k.loop_hinges.tolist() == sorted(set(range(p.n_hinges)) - in_tree)
    parent = [-1] * p.n_tiles
    via = [-1] * p.n_tiles
    for a, c, h in steps:
        parent[c], via[c] = a, h
    assert k.tile_parent.tolist() == parent
    assert k.tile_hinge.tolist() == via


def test_tree_patterns_have_no_loops() -> None:
    for name in TREE_PATTERNS:
        k = kin(name)
        assert k.loop_hinges.tolist() == []
        assert k.closure_residual(np.full(k.n_hinges, 0.3)).shape == (0, 6)
    assert len(kin("sheet16").loop_hinges) == 5
    assert len(kin("miura_8x8").loop_hinges) == 7 * 7


# ----------------------------------------------------------------------------------------------------------
# Properties
# ----------------------------------------------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(data=st.data(), name=st.sampled_from(ALL_BUNDLED))
def test_tiles_stay_congruent(data: st.DataObject, name: str) -> None:
    p = bundled(name)
    k = kin(name)
    a = data.draw(angle_arrays(p.n_hinges), label="angles")
    poses = k.tile_poses(a)
    check_rigid_tiles(p, poses)
    check_tree_steps(p, k, a, poses)
    check_fold_uses_vertex_tiles(p, k, k.fold(a), poses)


@settings(max_examples=100, deadline=None)
@given(data=st.data(), name=st.sampled_from(TREE_PATTERNS))
def test_fold_angles_invert_fold_on_trees(data: st.DataObject, name: str) -> None:
    k = kin(name)
    a = data.draw(angle_arrays(k.n_hinges, bound=math.pi - 1e-6), label="angles")
    np.testing.assert_allclose(k.fold_angles(k.fold(a)), a, rtol=0, atol=1e-9)


@settings(max_examples=30, deadline=None)
@given(data=st.data(), name=st.sampled_from(["sheet16", "tetra4", "miura_8x8"]), frames=st.integers(0, 6))
def test_batch_equals_per_frame(data: st.DataObject, name: str, frames: int) -> None:
    k = kin(name)
    h = k.n_hinges
    a = data.draw(hnp.arrays(np.float64, (frames, h), elements=st.floats(-math.pi, math.pi)), label="angles")
    coords = k.fold(a)
    poses = k.tile_poses(a)
    measured = k.fold_angles(coords)
    residual = k.closure_residual(a)
    assert coords.shape == (frames, k.n_vertices, 3)
    assert poses.shape == (frames, k.n_tiles, 4, 4)
    assert measured.shape == (frames, h)
    assert residual.shape == (frames, len(k.loop_hinges), 6)
    for t in range(frames):
        np.testing.assert_allclose(coords[t], k.fold(a[t]), rtol=0, atol=1e-15)
        np.testing.assert_allclose(poses[t], k.tile_poses(a[t]), rtol=0, atol=1e-15)
        np.testing.assert_allclose(measured[t], k.fold_angles(coords[t]), rtol=0, atol=1e-15)
        np.testing.assert_allclose(residual[t], k.closure_residual(a[t]), rtol=0, atol=1e-15)


def test_random_miura_states_close() -> None:
    """The generator's Miura-ori are rigid-foldable at any fold: their file angles close; a nudge does not."""
    from origami.generate import miura_ori

    for kw in (
        {"rows": 3, "cols": 5, "fold_deg": 100.0},
        {"rows": 4, "cols": 4, "sector_deg": 50.0, "fold_deg": 30},
    ):
        p = Pattern.from_fold(miura_ori(**kw))
        k = Kinematics(p)
        a = p.hinge_fold_angles
        assert len(k.loop_hinges) == (kw["rows"] - 1) * (kw["cols"] - 1)
        assert np.abs(k.closure_residual(a)).max() < 1e-9
        nudged = a.copy()
        nudged[k.loop_hinges[0]] += 0.1
        assert np.abs(k.closure_residual(nudged)).max() > 1e-3


# ----------------------------------------------------------------------------------------------------------
# out=, input coercion, errors
# ----------------------------------------------------------------------------------------------------------

METHODS: dict[str, Callable[[Kinematics], tuple[int, ...]]] = {
    "fold": lambda k: (k.n_vertices, 3),
    "tile_poses": lambda k: (k.n_tiles, 4, 4),
    "fold_angles": lambda k: (k.n_hinges,),
    "closure_residual": lambda k: (len(k.loop_hinges), 6),
}


def method_input(k: Kinematics, method: str, frames: int | None, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    shape = (k.n_hinges,) if frames is None else (frames, k.n_hinges)
    a = rng.uniform(-2.5, 2.5, shape)
    return k.fold(a) if method == "fold_angles" else a


@pytest.mark.parametrize("method", list(METHODS))
@pytest.mark.parametrize("frames", [None, 3])
def test_out_is_written_in_place(method: str, frames: int | None) -> None:
    k = kin("sheet16")
    x = method_input(k, method, frames)
    shape = METHODS[method](k) if frames is None else (frames, *METHODS[method](k))
    expected = getattr(k, method)(x)
    out = np.full(shape, np.nan)
    result = getattr(k, method)(x, out=out)
    assert result is out
    np.testing.assert_array_equal(out, expected)


@pytest.mark.parametrize("method", list(METHODS))
def test_bad_out_arrays(method: str) -> None:
    k = kin("sheet16")
    x = method_input(k, method, None)
    shape = METHODS[method](k)
    f = getattr(k, method)
    with pytest.raises(ValueError, match="shape"):
        f(x, out=np.zeros((shape[0] + 1, *shape[1:])))
    with pytest.raises(ValueError, match="shape"):
        f(x, out=np.zeros((1, *shape)))
    with pytest.raises(TypeError, match="float64"):
        f(x, out=np.zeros(shape, dtype=np.float32))
    with pytest.raises(TypeError, match="float64"):
        f(x, out=np.zeros(shape, dtype=np.int64))
    with pytest.raises(TypeError):
        f(x, out=np.zeros(shape).tolist())
    if len(shape) > 1:
        with pytest.raises(ValueError, match="C-contiguous"):
            f(x, out=np.zeros(shape[::-1]).T)
    else:
        with pytest.raises(ValueError, match="C-contiguous"):
            f(x, out=np.zeros(2 * shape[0])[::2])
    readonly = np.zeros(shape)
    readonly.flags.writeable = False
    with pytest.raises(ValueError):
        f(x, out=readonly)
    assert not readonly.any()


def test_input_coercion() -> None:
    k = kin("sheet16")
    rng = np.random.default_rng(1)
    a = rng.uniform(-2, 2, (4, 20))
    expected = k.fold(a)
    wide = np.zeros((4, 40))
    wide[:, ::2] = a
    assert not wide[:, ::2].flags.c_contiguous
    np.testing.assert_array_equal(k.fold(wide[:, ::2]), expected)
    np.testing.assert_array_equal(k.fold(np.asfortranarray(a)), expected)
    np.testing.assert_array_equal(k.fold(a.tolist()), expected)
    np.testing.assert_array_equal(k.fold(a[1].tolist()), expected[1])
    np.testing.assert_array_equal(k.fold(tuple(a[2])), expected[2])
    np.testing.assert_array_equal(k.fold(a[::-1])[::-1], expected)
    ints = np.arange(20) % 3 - 1
    np.testing.assert_array_equal(k.fold(ints), k.fold(ints.astype(np.float64)))
    coords = expected.copy()
    np.testing.assert_array_equal(k.fold_angles(coords.tolist()), k.fold_angles(coords))
    np.testing.assert_array_equal(k.fold_angles(np.asfortranarray(coords[0])), k.fold_angles(coords[0]))
    before = a.copy()
    k.fold(a)
    k.tile_poses(a)
    k.closure_residual(a)
    np.testing.assert_array_equal(a, before)  # inputs are not modified


def test_wrong_input_shape() -> None:
    k = kin("sheet16")  # 20 hinges, 13 vertices
    for bad in (np.zeros(19), np.zeros((2, 21)), np.zeros((2, 3, 20)), np.zeros(())):
        for method in ("fold", "tile_poses", "closure_residual"):
            with pytest.raises(ValueError, match=r"expected \(20\) or \(T, 20\)"):
                getattr(k, method)(bad)
    for bad in (np.zeros((13, 2)), np.zeros((12, 3)), np.zeros(39), np.zeros((2, 2, 13, 3))):
        with pytest.raises(ValueError, match=r"expected \(13, 3\) or \(T, 13, 3\)"):
            k.fold_angles(bad)
    with pytest.raises(TypeError):
        k.fold(["a"] * 20)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_angle_names_the_hinge(bad: float) -> None:
    k = kin("sheet16")
    a = np.zeros(20)
    a[7] = bad
    for method in ("fold", "tile_poses", "closure_residual"):
        # (A single-frame tile_poses call says "in frame 0"; the hinge is what matters.)
        with pytest.raises(ValueError, match=r"angle of hinge 7( in frame 0)? is not finite"):
            getattr(k, method)(a)
    batch = np.zeros((3, 20))
    batch[2, 11] = bad
    with pytest.raises(ValueError, match=r"angle of hinge 11 in frame 2 is not finite"):
        k.fold(batch)


def test_non_finite_coordinate_names_the_vertex() -> None:
    k = kin("sheet16")
    coords = k.fold(np.zeros(20))
    coords[5, 1] = math.nan
    with pytest.raises(ValueError, match=r"vertex 5 is not finite"):
        k.fold_angles(coords)


def test_out_shares_no_memory_with_inputs_or_earlier_results() -> None:
    k = kin("sheet16")
    a = np.full(20, 0.1)
    r1, r2 = k.fold(a), k.fold(a)
    assert not np.shares_memory(r1, r2)
    r1[:] = 0.0
    assert r2.any()
    assert not np.shares_memory(k.tile_poses(a), a)


@pytest.mark.parametrize("frames", [None, 2])
def test_results_are_owned_float64_arrays(frames: int | None) -> None:
    k = kin("miura_8x8")
    a = method_input(k, "fold", frames)
    lead = () if frames is None else (frames,)
    results = {
        "fold": (k.fold(a), (*lead, 81, 3)),
        "tile_poses": (k.tile_poses(a), (*lead, 64, 4, 4)),
        "fold_angles": (k.fold_angles(k.fold(a)), (*lead, 112)),
        "closure_residual": (k.closure_residual(a), (*lead, 49, 6)),
    }
    for name, (r, shape) in results.items():
        assert type(r) is np.ndarray, name
        assert r.dtype == np.float64, name
        assert r.shape == shape, name
        assert r.flags.c_contiguous and r.flags.owndata and r.flags.writeable, name
        assert r.base is None, name
    for name in ("roots", "tree", "tile_order", "tile_parent", "tile_hinge", "loop_hinges", "vertex_tiles"):
        r = getattr(k, name)
        assert r.dtype == np.int64 and r.flags.c_contiguous, name
    assert k.vertex_tiles.shape == (81,)
    assert k.tile_order.shape == (64,)


def test_kinematics_keeps_its_pattern() -> None:
    p = bundled("cube")
    k = Kinematics(p, root=2)
    assert k.pattern is p
    assert (k.n_tiles, k.n_hinges, k.n_vertices) == (p.n_tiles, p.n_hinges, p.n_vertices)
    assert "root=2" in repr(k)


# ----------------------------------------------------------------------------------------------------------
# Fold angles at +/-pi
# ----------------------------------------------------------------------------------------------------------


def test_sign_at_pi_follows_assignment() -> None:
    for letter, sign in (("V", 1.0), ("M", -1.0)):
        p = square(letter)
        k = Kinematics(p)
        for angle in (math.pi, -math.pi):
            coords = k.fold(np.array([angle]))
            # Folded flat onto the other half: corner 3 lands on corner 1.
            np.testing.assert_allclose(coords[3], p.vertices[1], atol=1e-15)
            assert k.fold_angles(coords).tolist() == [sign * math.pi], (letter, angle)
    # Unassigned creases take the sign of the file's angle.
    for file_angle, sign in ((-170.0, -1.0), (170.0, 1.0), (None, 1.0)):
        k = Kinematics(square("U", file_angle))
        assert k.fold_angles(k.fold(np.array([math.pi]))).tolist() == [sign * math.pi]


def test_sign_near_pi_follows_geometry() -> None:
    k = Kinematics(square("M", -90.0))
    for angle in (math.pi - 1e-3, -(math.pi - 1e-3)):
        np.testing.assert_allclose(k.fold_angles(k.fold(np.array([angle]))), [angle], atol=1e-9)


# ----------------------------------------------------------------------------------------------------------
# The Miura-ori's stored folded form
# ----------------------------------------------------------------------------------------------------------


def kabsch(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The proper rigid motion (R, t) taking `src` closest to `dst` (least squares)."""
    cs, cd = src.mean(axis=0), dst.mean(axis=0)
    u, _, vt = np.linalg.svd((src - cs).T @ (dst - cd))
    d = np.sign(np.linalg.det(vt.T @ u.T))
    r = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    return r, cd - r @ cs


def test_miura_file_angles_are_a_rigid_state() -> None:
    p = bundled("miura_8x8")
    k = kin("miura_8x8")
    a = p.hinge_fold_angles
    assert np.abs(a).min() > 0.5  # really folded
    residual = k.closure_residual(a)
    assert residual.shape == (49, 6)
    assert np.abs(residual).max() < 1e-9


def test_miura_fold_reproduces_the_folded_form() -> None:
    p = bundled("miura_8x8")
    with origami.pattern_path("miura_8x8").open(encoding="utf-8") as f:
        raw: dict[str, Any] = json.load(f)
    frame = raw["file_frames"][0]
    assert "foldedForm" in frame["frame_classes"]
    stored = np.array(frame["vertices_coords"], dtype=np.float64) * 1e-3  # mm -> m
    coords = kin("miura_8x8").fold(p.hinge_fold_angles)
    r, t = kabsch(coords, stored)
    np.testing.assert_allclose(coords @ r.T + t, stored, atol=1e-9)
    assert np.linalg.det(r) == pytest.approx(1.0)
    # The generator left tile 0 where the flat pattern has it, so the match is exact, not just rigid.
    tile0 = p.faces[0]
    np.testing.assert_allclose(stored[tile0], p.vertices[tile0], atol=1e-12)
    np.testing.assert_allclose(coords, stored, atol=1e-12)
    np.testing.assert_allclose(kin("miura_8x8").fold_angles(stored), p.hinge_fold_angles, atol=1e-9)


# ----------------------------------------------------------------------------------------------------------
# Errors at construction
# ----------------------------------------------------------------------------------------------------------


def test_non_flat_pattern_is_a_kinematics_error(fold_fixture: Callable[[str], Path]) -> None:
    twist = origami.load_pattern(fold_fixture("squaretwist.fold"))
    with pytest.raises(KinematicsError, match="not flat"):
        Kinematics(twist)
    with pytest.raises(KinematicsError, match="not flat"):
        Kinematics(origami.load_pattern("tetra4", frame=1))
    assert issubclass(KinematicsError, origami.OrigamiError)


def test_root_out_of_range() -> None:
    p = bundled("cube")
    with pytest.raises(ValueError, match=r"root tile 6 is out of range \(the pattern has 6 tiles\)"):
        Kinematics(p, root=6)


def test_negative_root_is_a_value_error() -> None:
    with pytest.raises(ValueError):
        Kinematics(bundled("cube"), root=-1)


# ----------------------------------------------------------------------------------------------------------
# BoxPleatPyramid: a large flat sheet in Origami Simulator's x-z plane
# ----------------------------------------------------------------------------------------------------------


def test_box_pleat_pyramid_in_xz_plane(fold_fixture: Callable[[str], Path]) -> None:
    p = origami.load_pattern(fold_fixture("BoxPleatPyramid.fold"))
    assert p.is_flat
    np.testing.assert_array_equal(p.vertices[:, 1], 0.0)  # the x-z plane
    k = Kinematics(p)
    np.testing.assert_array_equal(k.fold(np.zeros(p.n_hinges)), p.vertices)
    rng = np.random.default_rng(7)
    a = np.zeros(p.n_hinges)
    chosen = k.tree[:: max(1, len(k.tree) // 5), 2][:5]
    a[chosen] = rng.uniform(-2.5, 2.5, len(chosen))
    poses = k.tile_poses(a)
    np.testing.assert_allclose(poses[0], np.eye(4), atol=0)
    check_rigid_tiles(p, poses)
    check_tree_steps(p, k, a, poses)
    coords = k.fold(a)
    assert np.abs(coords[:, 1]).max() > 1e-3  # it really left the plane
    # Every crease of the pleated grid meets an interior vertex: folding a few alone cannot close.
    np.testing.assert_array_equal(k.closure_residual(np.zeros(p.n_hinges)), 0.0)
    assert np.abs(k.closure_residual(a)).max() > 1e-6


# ----------------------------------------------------------------------------------------------------------
# Consistent reconstruction
# ----------------------------------------------------------------------------------------------------------


def _line_fold(p: Pattern, line: str, angle: float) -> np.ndarray:
    truth = np.zeros(p.n_hinges)
    truth[sheet_line_hinges(line)] = angle
    return truth


def test_reconstruct_keeps_consistent_states_and_tree_patterns() -> None:
    p, k = bundled("sheet16"), kin("sheet16")
    truth = _line_fold(p, "y = x", 1.2)
    np.testing.assert_allclose(k.reconstruct(truth), truth, atol=1e-12)
    # Without loops there is nothing to reconcile: the measurement comes back unchanged.
    tetra = kin("tetra4")
    measured = np.array([0.3, -1.0, 2.0])
    np.testing.assert_array_equal(tetra.reconstruct(measured), measured)


def test_reconstruct_beats_the_plain_tree_on_the_papers_noise() -> None:
    # The paper's raw sensor noise: 12 mOhm std at 6 mOhm/deg, i.e. 2 deg std on every hinge.
    p, k = bundled("sheet16"), kin("sheet16")
    rng = np.random.default_rng(7)
    lines = list(SHEET_LINES_MM)
    truths = np.array([_line_fold(p, lines[i % 4], rng.uniform(-2.5, 2.5)) for i in range(200)])
    measured = truths + rng.normal(0.0, np.radians(2.0), truths.shape)
    consistent, info = k.reconstruct(measured, full_output=True)
    assert consistent.shape == measured.shape
    assert np.all(info["residual_before"] > 1e-4)
    assert np.all(info["residual_after"] < 1e-6)
    np.testing.assert_allclose(k.closure_residual(consistent), 0.0, atol=1e-6)

    def angle_rms(a: np.ndarray) -> float:
        return float(np.sqrt(np.mean((a - truths) ** 2)))

    def vertex_rms(a: np.ndarray) -> float:
        return float(np.sqrt(np.mean(np.sum((k.fold(a) - k.fold(truths)) ** 2, axis=-1))))

    assert angle_rms(consistent) < 0.8 * angle_rms(measured)
    assert vertex_rms(consistent) < 0.8 * vertex_rms(measured)


def test_reconstruct_batch_warm_starts_and_matches_single_frames() -> None:
    p, k = bundled("sheet16"), kin("sheet16")
    rng = np.random.default_rng(3)
    truth = _line_fold(p, "x = 20", 0.8)
    frames = truth + rng.normal(0.0, 0.03, (5, p.n_hinges))
    batch, info = k.reconstruct(frames, full_output=True)
    for t in range(5):
        single = k.reconstruct(frames[t], initial=batch[t - 1] if t else None)
        np.testing.assert_allclose(single, batch[t], atol=1e-9)
    assert info["iterations"].shape == (5,)


def test_reconstruct_weights_pin_trusted_sensors() -> None:
    p, k = bundled("sheet16"), kin("sheet16")
    rng = np.random.default_rng(11)
    measured = _line_fold(p, "y = 20", 0.5) + rng.normal(0.0, 0.05, p.n_hinges)
    w = np.ones(p.n_hinges)
    trusted = k.loop_hinges[:2]
    w[trusted] = 1e6
    out = k.reconstruct(measured, weights=w)
    plain = k.reconstruct(measured)
    assert np.abs(out[trusted] - measured[trusted]).max() < np.abs(plain[trusted] - measured[trusted]).max()
    with pytest.raises(ValueError, match="weights has shape"):
        k.reconstruct(measured, weights=np.ones(3))
    with pytest.raises(ValueError, match="weight"):
        k.reconstruct(measured, weights=-w)
    with pytest.raises(ValueError, match="measured has shape"):
        k.reconstruct(np.zeros(3))
