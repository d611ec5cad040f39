"""Build FOLD 1.2 crease patterns for the paper's devices and for Miura-ori sheets.

This module is pure Python (stdlib and numpy only) and never imports the compiled core, so the bundled pattern
files can be regenerated, and checked, before the extension is built.

Entry points:

- `sheet16`, `tetra4`, `dual_tetra`, `cube`: the paper's devices, each as a FOLD dict ready for `json.dump`.
- `miura_ori`: a rows x cols Miura-ori of parallelogram tiles, with a consistent rigid folded state.
- `BUNDLED` and `write_bundled`: the pattern files shipped in `origami/patterns/`.
- `main`: the command line, ``python -m origami.generate miura --rows 100 --cols 100 -o out.fold`` or
  ``python -m origami.generate bundled DIR``.

Conventions shared by every builder:

- Flat coordinates are 2D, in mm, in the plane z = 0, and `faces_vertices` runs counter-clockwise seen from
  +z.
- Edge order: hinges first, in the order documented for each builder (hinge k is edge k, and sensor channels
  follow that order), then the boundary (``B``) edges. A hinge's `edges_vertices` runs as in the
  counter-clockwise order of its lower-numbered face; a boundary edge runs as in its face, so the boundary is
  traversed counter-clockwise around the sheet.
- `edges_foldAngle` is in degrees: positive valley, negative mountain, null on boundary edges. The sign rule:
  with the shared edge running u -> v in face A's counter-clockwise order, face B's folded position is its
  flat position rotated by -foldAngle about the axis from u to v, with A held fixed.
- Hardware fields (`edges_origami:*`, `faces_origami:*`) are arrays parallel to the edges or faces, with null
  where a value is not set (always null on boundary edges). An ``"actuated"`` hinge has an actuator channel, a
  ``"spring"`` or ``"free"`` hinge has none.
- Tiles are 1.5 mm glass-fibre/Kapton laminates (the paper's prototypes). `faces_origami:mass` is
  area * thickness * 1850 kg/m^3 (a typical glass-fibre laminate density), rounded to 12 significant digits.
- Passive Kapton ("spring") hinges: stiffness 1e-4 N m/rad, damping 1e-6 N m s/rad. The stiffness is the order
  of E*I/L for a 25 um Kapton film (E ~ 2.5 GPa), 20 mm wide, bending over a 0.5 mm gap; the damping gives a
  10 ms time constant. SMA-actuated hinges, unheated: stiffness 3e-4 N m/rad (the cold SMA stiffens the
  Kapton), damping 5e-6 N m s/rad. Both are estimates, not measurements from the paper.
- Devices that fold to a target state (`tetra4`, `dual_tetra`, `cube`, `miura_ori`) also carry that state as
  ``file_frames[0]``: a ``foldedForm`` frame with 3D `vertices_coords` in mm, in which face 0 stays where the
  flat pattern has it.
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib
import sys
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import numpy as np

__all__ = [
    "BUNDLED",
    "cube",
    "dual_tetra",
    "main",
    "miura_ori",
    "sheet16",
    "tetra4",
    "write_bundled",
]

_THICKNESS_MM = 1.5
_DENSITY_KG_PER_M3 = 1850.0
_KAPTON_STIFFNESS_NM_PER_RAD = 1.0e-4
_KAPTON_DAMPING_NMS_PER_RAD = 1.0e-6
_SMA_STIFFNESS_NM_PER_RAD = 3.0e-4
_SMA_DAMPING_NMS_PER_RAD = 5.0e-6
_TWO_WAY_LIMITS_DEG = (-180.0, 180.0)
_SMA_LIMITS_DEG = (0.0, 180.0)
# Closing fold angle of the regular tetrahedron: 180 deg minus its dihedral angle arccos(1/3).
_TETRA_FOLD_DEG = 180.0 - math.degrees(math.acos(1.0 / 3.0))
# Coordinates are written rounded to 1e-12 mm: this removes float noise (1e-15, -0.0) and keeps files short.
_COORD_DECIMALS = 12
_MERGE_TOL_MM = 1e-6
_PATTERNS_DIR = pathlib.Path(__file__).resolve().parent / "patterns"

_HARDWARE_SOURCE = (
    "Tiles: 1.5 mm glass-fibre/Kapton laminate as in the paper, mass from 1850 kg/m^3. "
    "Hinge stiffness and damping are estimates, not measured: "
)


class _Hinge(NamedTuple):
    """One hinge of a hand-built net: the two faces it joins and its FOLD and hardware values."""

    faces: tuple[int, int]
    assignment: str
    fold_deg: float
    kind: str
    sensor: int | None
    actuator: int | None
    stiffness: float
    damping: float
    limits: tuple[float, float]


def _spring(faces: tuple[int, int], sensor: int | None) -> _Hinge:
    """A passive, two-way Kapton hinge, flat, with an optional sensor channel."""
    return _Hinge(
        faces,
        "U",
        0.0,
        "spring",
        sensor,
        None,
        _KAPTON_STIFFNESS_NM_PER_RAD,
        _KAPTON_DAMPING_NMS_PER_RAD,
        _TWO_WAY_LIMITS_DEG,
    )


def _sma(faces: tuple[int, int], channel: int, fold_deg: float) -> _Hinge:
    """An SMA-actuated valley hinge whose sensor and actuator share `channel`."""
    return _Hinge(
        faces,
        "V",
        fold_deg,
        "actuated",
        channel,
        channel,
        _SMA_STIFFNESS_NM_PER_RAD,
        _SMA_DAMPING_NMS_PER_RAD,
        _SMA_LIMITS_DEG,
    )


def _check_length(name: str, value: float) -> float:
    """Return `value` as a float, or raise ValueError unless it is finite and positive."""
    value = float(value)
    if not math.isfinite(value) or value <= 0.0:
        raise ValueError(f"{name} must be a finite positive length in mm, got {value!r}")
    return value


# ----------------------------------------------------------------------------------------------------------
# Devices
# ----------------------------------------------------------------------------------------------------------


def sheet16() -> dict[str, Any]:
    """Build the paper's tangible sensing sheet: 16 triangular tiles, 20 sensed Kapton hinges.

    A 40 mm x 40 mm square whose four 20 mm cells are each cut by both diagonals into four isosceles triangles
    of 20 mm base and 10 mm height.

    Returns
    -------
    dict
        FOLD 1.2 crease pattern with 13 vertices, 28 edges (20 hinges, then 8 boundary edges) and 16 faces.

    Notes
    -----
    Numbering follows the paper's Fig. 3, where link A is a tile at the central vertex 1:

    - Vertex 0 is the sheet centre (20, 20). Vertices 1-8 are the ring around it, counter-clockwise from (40,
      20): the side midpoints and the cell centres alternate. Vertices 9-12 are the sheet corners,
      counter-clockwise from (40, 40).
    - Faces 0-7 are the tiles at the centre, counter-clockwise from the one between (40, 20) and (30, 30).
      Face 8 + i is the outer tile beyond face i. Face 0 is the reference tile.
    - Hinges 0-7 are the spokes from the centre to ring vertex k (between faces k - 1 and k). Hinges 8-15 are
      the ring edges between face i and face 8 + i. Hinges 16-19 join the outer tiles at each corner. Sensor
      channel k is hinge k. Boundary edges 20-27 run counter-clockwise from (40, 20).
    - Hinges are assignment ``U`` (the sheet folds both ways), flat, ``"spring"`` (passive Kapton, 1e-4 N
      m/rad, 1e-6 N m s/rad), limits [-180, 180] deg, no actuators.
    """
    centre = (20.0, 20.0)
    # Side midpoints (even k) and cell centres (odd k) at 45 deg steps around the centre.
    ring = [(40.0, 20.0), (30.0, 30.0), (20.0, 40.0), (10.0, 30.0)]
    ring += [(0.0, 20.0), (10.0, 10.0), (20.0, 0.0), (30.0, 10.0)]
    corners = [(40.0, 40.0), (0.0, 40.0), (0.0, 0.0), (40.0, 0.0)]
    inner = [[centre, ring[i], ring[(i + 1) % 8]] for i in range(8)]
    outer = [[ring[i], corners[i // 2], ring[(i + 1) % 8]] for i in range(8)]
    spokes = [_spring(((k - 1) % 8, k), None) for k in range(8)]
    ring_edges = [_spring((i, 8 + i), None) for i in range(8)]
    corner_edges = [_spring((8 + 2 * j, 9 + 2 * j), None) for j in range(4)]
    hinges = [h._replace(sensor=k) for k, h in enumerate(spokes + ring_edges + corner_edges)]
    description = (
        "Tangible sensing sheet of the paper (sec. 2.1, Fig. 2a and 3): a 40 mm square cut into 16 "
        "isosceles triangles (20 mm base, 10 mm height), joined by 20 passive Kapton hinges, each with a "
        "strain-gauge bend sensor (channels 0-19 in hinge order) and no actuators. "
        + _HARDWARE_SOURCE
        + "Kapton 1e-4 N m/rad, 1e-6 N m s/rad."
    )
    return _net("sheet16", description, inner + outer, hinges)


def _tetra_net(edge_mm: float) -> list[list[tuple[float, float]]]:
    """Faces of the four-tile tetrahedron net: the central tile, then the corner tiles beyond edges 0-2."""
    e = edge_mm
    h = e * math.sqrt(3.0) / 2.0
    mid = [(e, 0.0), (1.5 * e, h), (0.5 * e, h)]
    corner = [(2.0 * e, 0.0), (e, 2.0 * h), (0.0, 0.0)]
    return [list(mid)] + [[mid[k], corner[k], mid[(k + 1) % 3]] for k in range(3)]


def tetra4(edge_mm: float = 30.0) -> dict[str, Any]:
    """Build the four-tile SMA-actuated tetrahedron of the paper.

    An equilateral triangle of side ``2 * edge_mm`` split into four equilateral tiles of side `edge_mm`.
    Folding all three hinges to the closing angle 180 - arccos(1/3) = 109.47 deg makes a regular tetrahedron
    whose three outer corners (separate vertices in the net) meet at the apex above the central tile.

    Parameters
    ----------
    edge_mm : float
        Tile edge length, mm.

    Returns
    -------
    dict
        FOLD 1.2 crease pattern with 6 vertices, 9 edges (3 hinges, then 6 boundary edges) and 4 faces, and
        the closed tetrahedron as ``file_frames[0]``.

    Notes ----- Vertices 0-2 are the central tile's corners (the big triangle's side midpoints),
    counter-clockwise from the bottom one at (edge, 0); vertices 3-5 are the outer corners. Face 0 is the
    central tile and face k + 1 the corner tile beyond hinge k, the central tile's edge from vertex k to
    vertex k + 1. Hinges are assignment ``V`` at the closing angle, ``"actuated"`` (SMA, 3e-4 N m/rad, 5e-6 N
    m s/rad unheated), sensor and actuator channel k, limits [0, 180] deg (the SMA folds one way), rest angle
    0.
    """
    edge_mm = _check_length("edge_mm", edge_mm)
    hinges = [_sma((0, k + 1), k, _TETRA_FOLD_DEG) for k in range(3)]
    description = (
        f"Four-tile self-folding tetrahedron of the paper (sec. 2.2, Fig. 2b and 8b): equilateral tiles of "
        f"{edge_mm:g} mm, three SMA torsional hinges (sensor and actuator channels 0-2) that fold to "
        f"180 - arccos(1/3) = {_TETRA_FOLD_DEG:.4f} deg. " + _HARDWARE_SOURCE + "SMA hinges, unheated, "
        "3e-4 N m/rad, 5e-6 N m s/rad."
    )
    return _net("tetra4", description, _tetra_net(edge_mm), hinges, folded_title="closed tetrahedron")


def dual_tetra(edge_mm: float = 30.0) -> dict[str, Any]:
    """Build the paper's dual module: two four-tile tetrahedron modules joined by one passive Kapton hinge.

    Module A is the `tetra4` net. Module B is module A turned by 180 deg about the midpoint of the outer edge
    of A's corner tile 1 that runs from A's corner (2 * edge, 0) to A's vertex 1. The two nets then lie on
    either side of one line and share exactly that edge, which becomes the connecting hinge between A's corner
    tile and B's corresponding corner tile.

    Parameters
    ----------
    edge_mm : float
        Tile edge length, mm.

    Returns
    -------
    dict
        FOLD 1.2 crease pattern with 10 vertices, 17 edges (7 hinges, then 10 boundary edges) and 8 faces, and
        both tetrahedra closed as ``file_frames[0]``.

    Notes ----- Faces 0-3 are module A (central tile, then corner tiles) and faces 4-7 module B, in the same
    order. Hinges 0-2 are A's, 3-5 are B's (``V``, ``"actuated"`` SMA at the tetrahedron's closing angle,
    sensor and actuator channels 0-5), and hinge 6 joins face 1 to face 5 (``U``, flat, ``"spring"`` Kapton,
    sensor 6, no actuator, limits [-180, 180] deg).
    """
    edge_mm = _check_length("edge_mm", edge_mm)
    net_a = _tetra_net(edge_mm)
    pivot = np.add(net_a[1][1], net_a[1][2]) / 2.0
    # A point reflection is a rotation by 180 deg, so module B's faces stay counter-clockwise.
    net_b = [[(2.0 * pivot[0] - x, 2.0 * pivot[1] - y) for x, y in face] for face in net_a]
    hinges = [_sma((0, k + 1), k, _TETRA_FOLD_DEG) for k in range(3)]
    hinges += [_sma((4, k + 5), k + 3, _TETRA_FOLD_DEG) for k in range(3)]
    hinges.append(_spring((1, 5), 6))
    description = (
        f"Dual module of the paper (sec. 4.5, Fig. 14): two four-tile SMA tetrahedron modules with "
        f"{edge_mm:g} mm tiles (actuated hinges 0-5, sensor and actuator channels 0-5, closing angle "
        "180 - arccos(1/3)), joined corner tile to corner tile by one passive Kapton hinge "
        "(sensor 6, no actuator). "
        + _HARDWARE_SOURCE
        + "SMA hinges, unheated, 3e-4 N m/rad, 5e-6 N m s/rad; Kapton 1e-4 N m/rad, 1e-6 N m s/rad."
    )
    return _net("dual_tetra", description, net_a + net_b, hinges, folded_title="two closed tetrahedra")


def cube(edge_mm: float = 30.0) -> dict[str, Any]:
    """Build the SMA-folded cube box: the cross-shaped net of six squares.

    A column of four squares with one square on each side of the second from the top. All five hinges fold
    +90 deg (valley), closing the cube over face 0.

    Parameters
    ----------
    edge_mm : float
        Square edge length, mm.

    Returns
    -------
    dict
        FOLD 1.2 crease pattern with 14 vertices, 19 edges (5 hinges, then 14 boundary edges) and 6 faces, and
        the closed cube as ``file_frames[0]``.

    Notes ----- Face 0 is the cross centre, the square with four neighbours, at [edge, 2 edge] x [2 edge, 3
    edge]; it becomes the bottom. Faces 1-4 are its neighbours counter-clockwise from +x (right, top, left,
    bottom in the net) and face 5 is the lid below face 4. Hinge k joins face 0 to face k + 1 for k = 0..3 and
    hinge 4 joins faces 4 and 5. Hinges are ``V`` at +90 deg, ``"actuated"`` (SMA, 3e-4 N m/rad, 5e-6 N m
    s/rad unheated), sensor and actuator channels 0-4, limits [0, 180] deg. Net corners that meet when folded
    are separate vertices.
    """
    e = _check_length("edge_mm", edge_mm)
    lower_left = [(e, 2 * e), (2 * e, 2 * e), (e, 3 * e), (0.0, 2 * e), (e, e), (e, 0.0)]
    squares = [[(x, y), (x + e, y), (x + e, y + e), (x, y + e)] for x, y in lower_left]
    hinges = [_sma((0, k + 1), k, 90.0) for k in range(4)] + [_sma((4, 5), 4, 90.0)]
    description = (
        f"Cube box (project device list; SMA hinges as in the paper's tetrahedron): cross-shaped net of six "
        f"{e:g} mm squares, five actuated valley hinges (sensor and actuator channels 0-4) at +90 deg, "
        "face 0 the bottom. " + _HARDWARE_SOURCE + "SMA hinges, unheated, 3e-4 N m/rad, 5e-6 N m s/rad."
    )
    return _net("cube", description, squares, hinges, folded_title="closed cube")


def miura_ori(
    rows: int,
    cols: int,
    *,
    a_mm: float = 10.0,
    b_mm: float = 10.0,
    sector_deg: float = 60.0,
    fold_deg: float = 60.0,
) -> dict[str, Any]:
    """Build a Miura-ori of rows x cols parallelogram tiles, with a consistent rigid folded state.

    Straight creases run along x (segments of length `b_mm`); zigzag creases run along y (segments of length
    `a_mm`) at `sector_deg` to the straight ones. Vertex (i, j), i = 0..cols, j = 0..rows, is vertex
    ``j * (cols + 1) + i`` at flat position ``(i * b + (j odd) * a cos(sector), j * a sin(sector))``.

    Parameters
    ----------
    rows : int
        Tiles along the zigzag direction (y), >= 1.
    cols : int
        Tiles along the straight direction (x), >= 1.
    a_mm : float
        Tile edge length along the zigzag creases, mm.
    b_mm : float
        Tile edge length along the straight creases, mm.
    sector_deg : float
        Sector angle between zigzag and straight creases, deg, in (0, 90).
    fold_deg : float
        Folding parameter: the fold-angle magnitude of every zigzag crease, deg, in [0, 180).

    Returns
    -------
    dict
        FOLD 1.2 crease pattern, with the folded state as ``file_frames[0]`` (``foldedForm``, 3D
        `vertices_coords` in mm, face 0 held where the flat pattern has it).

    Raises
    ------
    ValueError
        If a count, length or angle is out of range.

    Notes ----- Face ``r * cols + c`` is tile (row r, column c), vertices (c, r), (c+1, r), (c+1, r+1), (c,
    r+1). Edge order: the zigzag-crease hinges, line by line (line c = 1..cols-1, segments r = 0..rows-1),
    then the straight-crease hinges (line r = 1..rows-1, segments c = 0..cols-1), then the boundary
    counter-clockwise from vertex 0. Zigzag line c is mountain for odd c and valley for even c; straight
    segment (r, c) is mountain for even r + c and valley for odd r + c. Hinges are ``"free"``, with no sensor
    or actuator, stiffness and damping 0, limits [-180, 180] deg, rest angle 0.

    The folded state is the symmetric rigid folding: every zigzag line stays in a horizontal plane and every
    straight line in a vertical plane, so vertex (i, j) is at ``(i W + (j odd) S, j V, (i odd) H)`` with ``S^2
    + V^2 = a^2``, ``W^2 + H^2 = b^2`` and ``W S = a b cos(sector)`` (each tile keeps its shape). With ``h =
    fold / 2``, ``H = b sin(sector) sin(h)`` makes the zigzag fold angle equal to `fold_deg`. The stored
    `edges_foldAngle` is measured back from the stored folded coordinates with the sign rule in the module
    notes.
    """
    rows, cols = _check_count("rows", rows), _check_count("cols", cols)
    a, b = _check_length("a_mm", a_mm), _check_length("b_mm", b_mm)
    sector_deg, fold_deg = float(sector_deg), float(fold_deg)
    if not 0.0 < sector_deg < 90.0:
        raise ValueError(f"sector_deg must be in (0, 90), got {sector_deg!r}")
    if not 0.0 <= fold_deg < 180.0:
        raise ValueError(f"fold_deg must be in [0, 180), got {fold_deg!r}")

    flat, folded = _miura_coords(rows, cols, a, b, math.radians(sector_deg), math.radians(fold_deg))
    faces = _miura_faces(rows, cols)
    hinge_uv, hinge_faces, is_zigzag, line = _miura_hinges(rows, cols)
    edges = np.concatenate([hinge_uv, _grid_boundary(rows, cols)])

    folded = _rigid_align(folded, flat, faces[0])
    flat, folded = _round_coords(flat), _round_coords(folded)
    fold_angles = _measure_fold_deg(folded, faces, hinge_faces[:, 0], hinge_faces[:, 1], hinge_uv)

    # Zigzag lines alternate line by line; straight creases alternate segment by segment along each line.
    seg = np.where(is_zigzag, 0, hinge_faces[:, 0] % cols)
    mountain = (line + seg) % 2 == np.where(is_zigzag, 1, 0)
    n_hinges = len(hinge_uv)
    columns: dict[str, list[Any]] = {
        "assignment": np.where(mountain, "M", "V").tolist(),
        "foldAngle": fold_angles.tolist(),
        "sensor": [None] * n_hinges,
        "actuator": [None] * n_hinges,
        "hinge": ["free"] * n_hinges,
        "stiffness": [0.0] * n_hinges,
        "damping": [0.0] * n_hinges,
        "restAngle": [0.0] * n_hinges,
        "limits": [list(_TWO_WAY_LIMITS_DEG) for _ in range(n_hinges)],
    }
    description = (
        f"Miura-ori test pattern: {rows} x {cols} parallelogram tiles, a = {a:g} mm (zigzag), b = {b:g} mm "
        f"(straight), sector angle {sector_deg:g} deg, zigzag creases folded to {fold_deg:g} deg "
        "(file_frames[0] holds the rigid folded state). Free hinges (no stiffness, no damping) without "
        "sensors or actuators. "
        "Tiles: 1.5 mm glass-fibre/Kapton laminate, mass from 1850 kg/m^3."
    )
    return _assemble(
        f"miura_{rows}x{cols}",
        description,
        flat,
        faces.tolist(),
        edges.tolist(),
        columns,
        _polygon_areas(flat, faces),
        folded,
        "rigidly folded Miura-ori",
    )


def _check_count(name: str, value: int) -> int:
    """Return `value` as an int, or raise ValueError unless it is an integer >= 1."""
    if isinstance(value, bool) or int(value) != value or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


def _miura_coords(
    rows: int, cols: int, a: float, b: float, sector: float, fold: float
) -> tuple[np.ndarray, np.ndarray]:
    """Flat (V, 2) and folded (V, 3) Miura-ori vertex coordinates, mm, before alignment and rounding."""
    cos_g, sin_g = math.cos(sector), math.sin(sector)
    sin_h, cos_h = math.sin(fold / 2.0), math.cos(fold / 2.0)
    root = math.sqrt(cos_h**2 + (sin_h * cos_g) ** 2)
    shift, pitch = a * cos_g / root, a * sin_g * cos_h / root  # S and V: zigzag segment in the xy-plane
    height = b * sin_g * sin_h  # H: rise of a straight segment
    width = math.sqrt(b * b - height * height)  # W: run of a straight segment
    i, j = np.meshgrid(np.arange(cols + 1, dtype=np.float64), np.arange(rows + 1, dtype=np.float64))
    odd_i, odd_j = i % 2.0, j % 2.0
    flat = np.stack([i * b + odd_j * a * cos_g, j * a * sin_g], axis=-1).reshape(-1, 2)
    folded = np.stack([i * width + odd_j * shift, j * pitch, odd_i * height], axis=-1).reshape(-1, 3)
    return flat, folded


def _miura_faces(rows: int, cols: int) -> np.ndarray:
    """(F, 4) int vertex indices of the Miura-ori tiles, counter-clockwise, row-major."""
    r, c = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    v00 = (r * (cols + 1) + c).ravel()
    return np.stack([v00, v00 + 1, v00 + cols + 2, v00 + cols + 1], axis=-1)


def _miura_hinges(rows: int, cols: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Hinges of the Miura-ori grid in edge order.

    Returns
    -------
    uv : (H, 2) int
        Edge vertices, running as in the lower-numbered face's counter-clockwise order.
    faces : (H, 2) int
        Lower-numbered face, then the other face.
    is_zigzag : (H,) bool
        Whether the hinge lies on a zigzag crease line.
    line : (H,) int
        Index of its crease line: c for zigzag line c, r for straight line r.
    """
    zc, zr = (g.ravel() for g in np.meshgrid(np.arange(1, cols), np.arange(rows), indexing="ij"))
    z_face = zr * cols + zc - 1
    z_u = zr * (cols + 1) + zc
    sr, sc = (g.ravel() for g in np.meshgrid(np.arange(1, rows), np.arange(cols), indexing="ij"))
    s_face = (sr - 1) * cols + sc
    s_u = sr * (cols + 1) + sc + 1
    uv = np.concatenate([np.stack([z_u, z_u + cols + 1], -1), np.stack([s_u, s_u - 1], -1)]).reshape(-1, 2)
    faces = np.concatenate([np.stack([z_face, z_face + 1], -1), np.stack([s_face, s_face + cols], -1)])
    is_zigzag = np.concatenate([np.ones(len(zc), bool), np.zeros(len(sc), bool)])
    line = np.concatenate([zc, sr])
    return uv, faces.reshape(-1, 2), is_zigzag, line


def _grid_boundary(rows: int, cols: int) -> np.ndarray:
    """(2 (rows + cols), 2) int boundary edges of a vertex grid, counter-clockwise from vertex 0."""
    n = cols + 1
    c, r = np.arange(cols), np.arange(rows)
    bottom = np.stack([c, c + 1], -1)
    right = np.stack([r * n + cols, (r + 1) * n + cols], -1)
    top = np.stack([rows * n + c + 1, rows * n + c], -1)[::-1]
    left = np.stack([(r + 1) * n, r * n], -1)[::-1]
    return np.concatenate([bottom, right, top, left])


# ----------------------------------------------------------------------------------------------------------
# Geometry
# ----------------------------------------------------------------------------------------------------------


def _round_coords(coords: np.ndarray) -> np.ndarray:
    """Coordinates rounded to `_COORD_DECIMALS` places, with -0.0 turned into 0.0."""
    return np.round(coords, _COORD_DECIMALS) + 0.0


def _polygon_areas(flat: np.ndarray, faces: np.ndarray | list[list[int]]) -> list[float]:
    """Signed areas (shoelace) of the faces of a flat pattern, mm^2."""
    if isinstance(faces, np.ndarray):
        p = flat[faces]
        q = np.roll(p, -1, axis=1)
        return (0.5 * (p[..., 0] * q[..., 1] - p[..., 1] * q[..., 0]).sum(axis=1)).tolist()
    areas = []
    for face in faces:
        p = flat[face]
        q = np.roll(p, -1, axis=0)
        areas.append(float(0.5 * (p[:, 0] * q[:, 1] - p[:, 1] * q[:, 0]).sum()))
    return areas


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """(3, 3) rotation by `angle` rad about the unit vector `axis`, right-hand rule (Rodrigues)."""
    x, y, z = axis
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


def _frame(p0: np.ndarray, p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
    """(3, 3) orthonormal frame (columns) of a face from three of its vertices in counter-clockwise order."""
    e1 = (p1 - p0) / np.linalg.norm(p1 - p0)
    e3 = np.cross(p1 - p0, p2 - p0)
    e3 /= np.linalg.norm(e3)
    return np.stack([e1, np.cross(e3, e1), e3], axis=-1)


def _rigid_align(folded: np.ndarray, flat: np.ndarray, face: np.ndarray) -> np.ndarray:
    """Move `folded` (V, 3) rigidly so that the given face lands on its flat position in z = 0."""
    flat3 = np.column_stack([flat, np.zeros(len(flat))])
    i0, i1, i2 = int(face[0]), int(face[1]), int(face[-1])
    flat_from_folded = _frame(flat3[i0], flat3[i1], flat3[i2]) @ _frame(folded[i0], folded[i1], folded[i2]).T
    return (folded - folded[i0]) @ flat_from_folded.T + flat3[i0]


def _measure_fold_deg(
    coords: np.ndarray, faces: np.ndarray, face_a: np.ndarray, face_b: np.ndarray, uv: np.ndarray
) -> np.ndarray:
    """(H,) signed fold angles, deg, of quad-face hinges measured from folded (V, 3) coordinates.

    `uv` must run as in face A's counter-clockwise order; the result is
    ``-atan2(dot(cross(nA, nB), e), dot(nA, nB))`` with e the unit axis from u to v.
    """
    p = coords[faces]
    normals = np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 1])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    n_a, n_b = normals[face_a], normals[face_b]
    axis = coords[uv[:, 1]] - coords[uv[:, 0]]
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    sine = np.einsum("ij,ij->i", np.cross(n_a, n_b), axis)
    cosine = np.einsum("ij,ij->i", n_a, n_b)
    return -np.degrees(np.arctan2(sine, cosine)) + 0.0


def _fold_tree(
    flat: np.ndarray,
    faces: list[list[int]],
    hinge_faces: list[tuple[int, int]],
    hinge_uv: list[list[int]],
    fold_deg: list[float],
) -> np.ndarray:
    """Fold a net along its hinges over a BFS tree from face 0, which stays in place.

    Returns (V, 3) coordinates in mm. A vertex takes its position from the first face in BFS order that holds
    it. `hinge_uv` runs as in the counter-clockwise order of ``hinge_faces[k][0]``.
    """
    flat3 = np.column_stack([flat, np.zeros(len(flat))])
    neighbours: list[list[tuple[int, int]]] = [[] for _ in faces]
    for k, (fa, fb) in enumerate(hinge_faces):
        neighbours[fa].append((k, fb))
        neighbours[fb].append((k, fa))
    rot: dict[int, np.ndarray] = {0: np.eye(3)}
    shift: dict[int, np.ndarray] = {0: np.zeros(3)}
    order, queue = [], deque([0])
    while queue:
        parent = queue.popleft()
        order.append(parent)
        for k, child in neighbours[parent]:
            if child in rot:
                continue
            u, v = hinge_uv[k] if hinge_faces[k][0] == parent else hinge_uv[k][::-1]
            axis = (flat3[v] - flat3[u]) / np.linalg.norm(flat3[v] - flat3[u])
            turn = _rotation(axis, -math.radians(fold_deg[k]))
            rot[child] = rot[parent] @ turn
            shift[child] = rot[parent] @ (flat3[u] - turn @ flat3[u]) + shift[parent]
            queue.append(child)
    if len(order) != len(faces):
        raise ValueError("the hinges do not connect every face to face 0")
    folded = np.full_like(flat3, np.nan)
    for f in order:
        todo = [v for v in faces[f] if np.isnan(folded[v, 0])]
        folded[todo] = flat3[todo] @ rot[f].T + shift[f]
    return folded


# ----------------------------------------------------------------------------------------------------------
# Assembly
# ----------------------------------------------------------------------------------------------------------


def _merge_vertices(polygons: list[list[tuple[float, float]]]) -> tuple[np.ndarray, list[list[int]]]:
    """Number the distinct corner points of the polygons in order of first appearance."""
    points: list[tuple[float, float]] = []
    faces = []
    for polygon in polygons:
        face = []
        for x, y in polygon:
            near = [k for k, (px, py) in enumerate(points) if math.hypot(x - px, y - py) < _MERGE_TOL_MM]
            if not near:
                near.append(len(points))
                points.append((float(x), float(y)))
            face.append(near[0])
        faces.append(face)
    return np.array(points, dtype=np.float64), faces


def _net_edges(faces: list[list[int]], hinges: list[_Hinge]) -> tuple[list[list[int]], list[tuple[int, int]]]:
    """Edges of a hand-built net: the hinges in the given order, then the boundary edges in face order.

    Returns the edges' vertex pairs and each hinge's (lower face, other face). Raises ValueError if an edge is
    shared by more than two faces, a hinge's faces do not share exactly one edge, or two faces share an edge
    that is not a declared hinge.
    """
    incidence: dict[tuple[int, int], list[tuple[int, int, int]]] = {}
    for f, face in enumerate(faces):
        for u, v in zip(face, face[1:] + face[:1], strict=True):
            incidence.setdefault((min(u, v), max(u, v)), []).append((f, u, v))
    for key, occurrences in incidence.items():
        if len(occurrences) > 2:
            raise ValueError(f"edge {key} is shared by {len(occurrences)} faces")
    edges: list[list[int]] = []
    hinge_faces: list[tuple[int, int]] = []
    used: set[tuple[int, int]] = set()
    for k, hinge in enumerate(hinges):
        fa, fb = sorted(hinge.faces)
        shared = [key for key, occ in incidence.items() if {o[0] for o in occ} == {fa, fb}]
        if len(shared) != 1:
            raise ValueError(f"hinge {k}: faces {fa} and {fb} share {len(shared)} edges, expected 1")
        _, u, v = next(o for o in incidence[shared[0]] if o[0] == fa)
        edges.append([u, v])
        hinge_faces.append((fa, fb))
        used.add(shared[0])
    for face in faces:
        for u, v in zip(face, face[1:] + face[:1], strict=True):
            key = (min(u, v), max(u, v))
            if key in used:
                continue
            if len(incidence[key]) != 1:
                raise ValueError(f"edge {key} between faces {[o[0] for o in incidence[key]]} is not a hinge")
            edges.append([u, v])
    return edges, hinge_faces


def _net(
    title: str,
    description: str,
    polygons: list[list[tuple[float, float]]],
    hinges: list[_Hinge],
    folded_title: str | None = None,
) -> dict[str, Any]:
    """FOLD dict of a hand-built net; with `folded_title`, also its folded state as ``file_frames[0]``."""
    flat, faces = _merge_vertices(polygons)
    edges, hinge_faces = _net_edges(faces, hinges)
    columns: dict[str, list[Any]] = {
        "assignment": [h.assignment for h in hinges],
        "foldAngle": [h.fold_deg for h in hinges],
        "sensor": [h.sensor for h in hinges],
        "actuator": [h.actuator for h in hinges],
        "hinge": [h.kind for h in hinges],
        "stiffness": [h.stiffness for h in hinges],
        "damping": [h.damping for h in hinges],
        "restAngle": [0.0 for _ in hinges],
        "limits": [list(h.limits) for h in hinges],
    }
    folded = None
    if folded_title is not None:
        folded = _fold_tree(flat, faces, hinge_faces, edges[: len(hinges)], columns["foldAngle"])
        folded = _round_coords(folded)
    areas = _polygon_areas(flat, faces)
    return _assemble(
        title, description, _round_coords(flat), faces, edges, columns, areas, folded, folded_title
    )


def _assemble(
    title: str,
    description: str,
    flat: np.ndarray,
    faces: list[list[int]],
    edges: list[list[int]],
    hinge_columns: dict[str, list[Any]],
    areas_mm2: list[float],
    folded: np.ndarray | None,
    folded_title: str | None,
) -> dict[str, Any]:
    """The FOLD dict: hinge columns (length H) are padded with the boundary edges' values (B, null)."""
    n_boundary = len(edges) - len(hinge_columns["assignment"])
    none = [None] * n_boundary
    scale_kg = _THICKNESS_MM * 1e-3 * _DENSITY_KG_PER_M3 * 1e-6  # kg per mm^2 of tile
    fold: dict[str, Any] = {
        "file_spec": 1.2,
        "file_creator": "origami.generate",
        "file_title": title,
        "file_description": description,
        "file_classes": ["singleModel"],
        "frame_classes": ["creasePattern"],
        "frame_attributes": ["2D"],
        "frame_unit": "mm",
        "vertices_coords": flat.tolist(),
        "edges_vertices": edges,
        "edges_assignment": hinge_columns["assignment"] + ["B"] * n_boundary,
        "edges_foldAngle": hinge_columns["foldAngle"] + none,
        "faces_vertices": faces,
    }
    for name in ("sensor", "actuator", "hinge", "stiffness", "damping", "restAngle", "limits"):
        fold[f"edges_origami:{name}"] = hinge_columns[name] + none
    fold["faces_origami:thickness"] = [_THICKNESS_MM] * len(faces)
    fold["faces_origami:mass"] = [float(f"{area * scale_kg:.12g}") for area in areas_mm2]
    if folded is not None:
        frame = {
            "frame_title": folded_title,
            "frame_classes": ["foldedForm"],
            "frame_attributes": ["3D"],
            "frame_parent": 0,
            "frame_inherit": True,
            "vertices_coords": folded.tolist(),
        }
        fold["file_frames"] = [frame]
    return fold


# ----------------------------------------------------------------------------------------------------------
# Files and command line
# ----------------------------------------------------------------------------------------------------------

BUNDLED: dict[str, Callable[[], dict[str, Any]]] = {
    "sheet16": sheet16,
    "tetra4": tetra4,
    "dual_tetra": dual_tetra,
    "cube": cube,
    "miura_8x8": lambda: miura_ori(8, 8),
}
"""Zero-argument builders of the pattern files shipped in ``origami/patterns/``, by file stem."""


def _to_text(value: Any, level: int = 0) -> str:
    """JSON text: objects one key per line, arrays of arrays one row per line, flat arrays on one line."""
    pad = " " * (level + 1)
    if isinstance(value, dict):
        items = [f"{pad}{json.dumps(key)}: {_to_text(item, level + 1)}" for key, item in value.items()]
        return "{\n" + ",\n".join(items) + "\n" + " " * level + "}"
    if isinstance(value, list) and any(isinstance(item, (list, dict)) for item in value):
        rows = [pad + _to_text(item, level + 1) for item in value]
        return "[\n" + ",\n".join(rows) + "\n" + " " * level + "]"
    return json.dumps(value, separators=(", ", ": "), allow_nan=False)


def _write(fold: dict[str, Any], path: pathlib.Path) -> None:
    """Write a FOLD dict as deterministic UTF-8 JSON text ending in a newline."""
    path.write_text(_to_text(fold) + "\n", encoding="utf-8", newline="\n")


def write_bundled(directory: pathlib.Path) -> list[pathlib.Path]:
    """Write ``<name>.fold`` for every pattern in `BUNDLED`.

    Parameters
    ----------
    directory : pathlib.Path
        Output directory; created if missing.

    Returns
    -------
    list of pathlib.Path
        The files written, in `BUNDLED` order.
    """
    directory = pathlib.Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, build in BUNDLED.items():
        path = directory / f"{name}.fold"
        _write(build(), path)
        paths.append(path)
    return paths


def _parser() -> argparse.ArgumentParser:
    """The command-line parser of `main`."""
    parser = argparse.ArgumentParser(
        prog="python -m origami.generate", description="Write FOLD crease patterns of origami devices."
    )
    commands = parser.add_subparsers(dest="command", required=True)
    out_help = "output .fold file (default: standard output)"
    miura = commands.add_parser("miura", help="a rows x cols Miura-ori with its rigid folded state")
    miura.add_argument("--rows", type=int, default=8, help="tiles along the zigzag direction (default 8)")
    miura.add_argument("--cols", type=int, default=8, help="tiles along the straight direction (default 8)")
    miura.add_argument("--a-mm", type=float, default=10.0, help="edge along the zigzag creases, mm")
    miura.add_argument("--b-mm", type=float, default=10.0, help="edge along the straight creases, mm")
    miura.add_argument("--sector-deg", type=float, default=60.0, help="sector angle, deg, in (0, 90)")
    miura.add_argument("--fold-deg", type=float, default=60.0, help="zigzag fold angle, deg, in [0, 180)")
    miura.add_argument("-o", "--output", type=pathlib.Path, help=out_help)
    sheet = commands.add_parser("sheet16", help="the 16-triangle sensing sheet")
    sheet.add_argument("-o", "--output", type=pathlib.Path, help=out_help)
    for name in ("tetra4", "dual_tetra", "cube"):
        device = commands.add_parser(name, help=f"the {name} device")
        device.add_argument("--edge-mm", type=float, default=30.0, help="tile edge, mm (default 30)")
        device.add_argument("-o", "--output", type=pathlib.Path, help=out_help)
    bundled = commands.add_parser("bundled", help="rewrite the bundled pattern files")
    bundled.add_argument(
        "directory",
        nargs="?",
        type=pathlib.Path,
        default=_PATTERNS_DIR,
        help="output directory (default: the package's patterns/ directory)",
    )
    return parser


def main(argv: Sequence[str] | None = None) -> None:
    """Run the command line: write one pattern, or rewrite the bundled pattern files.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments without the program name; default ``sys.argv[1:]``.
    """
    parser = _parser()
    args = parser.parse_args(argv)
    if args.command == "bundled":
        for path in write_bundled(args.directory):
            print(path)
        return
    try:
        if args.command == "miura":
            fold = miura_ori(
                args.rows,
                args.cols,
                a_mm=args.a_mm,
                b_mm=args.b_mm,
                sector_deg=args.sector_deg,
                fold_deg=args.fold_deg,
            )
        elif args.command == "sheet16":
            fold = sheet16()
        else:
            fold = {"tetra4": tetra4, "dual_tetra": dual_tetra, "cube": cube}[args.command](args.edge_mm)
    except ValueError as exc:
        parser.error(str(exc))
    if args.output is None:
        sys.stdout.write(_to_text(fold) + "\n")
    else:
        _write(fold, args.output)


if __name__ == "__main__":
    main()
