"""Helpers around `origami.Simulation`: where a folded state's vertices should meet, how far apart the
simulation has them, and recording a simulated run for the segmenter.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from origami._core import Kinematics, Pattern, Simulation
from origami.recording import Recorder


def meeting_pairs(pattern: Pattern, angles: np.ndarray | None = None, tol_m: float = 1e-6) -> np.ndarray:
    """Pairs of vertices (P, 2) int that the tile chain folded to `angles` (default the pattern's fold
    angles) puts at the same point, but that belong to no common tile: the tips of a tetrahedron, the
    seams of a closed box. Each pair is placed by different tiles, read from the flat pattern.
    """
    if angles is None:
        angles = pattern.hinge_fold_angles
    folded = Kinematics(pattern).fold(np.asarray(angles, dtype=np.float64))
    tiles_of = [set() for _ in range(pattern.n_vertices)]
    for tile, faces in enumerate(pattern.tile_faces):
        for face in faces:
            for v in pattern.faces[face]:
                tiles_of[v].add(tile)
    pairs = []
    for a in range(pattern.n_vertices):
        d = np.linalg.norm(folded[a + 1 :] - folded[a], axis=1)
        for b in np.flatnonzero(d < tol_m) + a + 1:
            if not tiles_of[a] & tiles_of[int(b)]:
                pairs.append((a, int(b)))
    return np.array(pairs, dtype=np.int64).reshape(-1, 2)


def vertex_positions(sim: Simulation, pattern: Pattern) -> list[dict[int, np.ndarray]]:
    """Per vertex, its world position (3,) m as each tile holding it places it: ``{tile: xyz}``."""
    poses = sim.tile_poses()
    out: list[dict[int, np.ndarray]] = [{} for _ in range(pattern.n_vertices)]
    flat = pattern.vertices
    for tile, faces in enumerate(pattern.tile_faces):
        for face in faces:
            for v in pattern.faces[face]:
                out[v][tile] = poses[tile, :3, :3] @ flat[v] + poses[tile, :3, 3]
    return out


def meeting_gaps(sim: Simulation, pattern: Pattern, pairs: np.ndarray | None = None) -> np.ndarray:
    """For each pair of `meeting_pairs` (P,), the distance (m) the simulation leaves between the two
    vertices: 0 when the folded state is reached exactly.
    """
    if pairs is None:
        pairs = meeting_pairs(pattern)
    where = vertex_positions(sim, pattern)
    gaps = [
        max(np.linalg.norm(pa - pb) for pa in where[a].values() for pb in where[b].values()) for a, b in pairs
    ]
    return np.array(gaps, dtype=np.float64)


def fold_from_flat(pattern: Pattern, seconds: float, **settings: Any) -> Simulation:
    """Starts `pattern` flat, gives every actuated hinge its fold angle as a motor target, and runs
    `seconds`; returns the simulation (further `settings` go to `Simulation`)."""
    sim = Simulation(pattern, initial_angles=np.zeros(pattern.n_hinges), **settings)
    actuated = np.array(pattern.hinge_kind) == "actuated"
    sim.set_hinge_targets(np.where(actuated, pattern.hinge_fold_angles, np.nan))
    sim.step(round(seconds * 30))
    return sim


def record(
    sim: Simulation,
    pattern: Pattern,
    path: str | os.PathLike[str],
    frames: int,
    *,
    pattern_name: str,
    on_frame: Callable[[Simulation, int], None] | None = None,
    overwrite: bool = False,
) -> Path:
    """Runs `frames` frames of `sim` and writes each one to a recording as it happens (the format of
    `origami.recording`, which `origami segment` reads): the simulated time and the hinge angles, with no
    sensor channels. `on_frame(sim, i)` runs before frame ``i`` is stepped, to move fingertips or set
    targets: a demonstration in the virtual environment.
    """
    with Recorder(
        path,
        pattern_name=pattern_name,
        channels=[],
        n_hinges=pattern.n_hinges,
        metadata={"source": "origami.Simulation", "frame_dt_s": 1.0 / 30.0},
        overwrite=overwrite,
    ) as rec:
        for i in range(frames):
            if on_frame is not None:
                on_frame(sim, i)
            sim.step(1)
            rec.write(sim.time, raw_ohm=[], angles_rad=sim.hinge_angles())
    return Path(path)
