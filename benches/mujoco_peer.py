"""MuJoCo peer of the rapier3d origami simulation: the same sheets, the same "fold and release", timed.

Run as ``python benches/mujoco_peer.py [--models NAME ...] [--duration S] [--equal-drift MM] [--json PATH]``.
Needs ``pip install mujoco`` (the ``bench`` extra). The functions are meant to be imported by a script that
runs our engine beside this one and prints the ratios ours / MuJoCo from one run on one machine.

The build (`build_model`), for a pattern and the BFS tile tree of ``origami.Kinematics(pattern, root=0)``:

- One MuJoCo body per tile, nested along ``kin.tree``. Every body frame is the world frame of the flat
  sheet (body ``pos`` 0, no rotation), so a body pose is exactly ``kin.tile_poses(angles)[tile]``. The root
  tile 0 is a child of the world body with no joint: it is welded at its flat pose.
- One geom per face of the tile: the face polygon (flat coordinates, metres) extruded by 1.5 mm, centred on
  the sheet plane (+-0.75 mm along the face normal), given to MuJoCo as the 2n corners of the prism, so a
  convex mesh, with density 1900 kg/m^3 (the compiler computes mass and inertia from it).
- Each tree hinge is a ``hinge`` joint in the child body, through the hinge edge's first axis vertex, along
  the hinge line. Its axis is ``-(v - u)`` when the parent is the hinge's first tile and ``v - u``
  otherwise, with ``(u, v) = pattern.hinge_axis_vertices[h]``; then the joint angle is the project's fold
  angle (positive valley). Joint spring stiffness 0.01 N m/rad, damping 1e-4 N m s/rad, no limits, no
  armature, no friction loss.
- Each loop hinge (``kin.loop_hinges``) is two ``connect`` equality constraints between the bodies of its
  two tiles, anchored at the hinge edge's two endpoints (default ``solref``/``solimp``). An equality
  constraint carries no spring or damper, so loop hinges have neither in this build; the folded equilibrium
  is the same, since q* is consistent, but the loops feel only the tree springs.
- Contacts, two variants. ``contacts=True``: every tile geom collides (contype = conaffinity = 1, default
  friction, margin 0) except pairs joined by a hinge; MuJoCo already filters parent-child pairs, and an
  ``<exclude>`` is added for the two tiles of every loop hinge. ``contacts=False``: contype = conaffinity = 0.
- Options: gravity (0, 0, -9.81) m/s^2, timestep = (1/30 s) / substeps (8 substeps per frame by default),
  otherwise MuJoCo's defaults (Euler integrator, which is implicit in joint damping, Newton solver, 100
  iterations, tolerance 1e-8, pyramidal cones, impratio 1). `configure` changes substeps and solver options
  of a compiled model in place.

The scenario (`run_fold_release`), which the rapier side runs identically: start flat (all angles 0, at
rest); during the first half of ``duration_s`` the joint springs' reference angles (``model.qpos_spring``)
are a consistent folded state q* (zero closure residual), during the second half they are 0 (release). A
frame is 1/30 s, simulated as ``mj_step(model, data, nstep=substeps)``; only those calls are timed
(`time.perf_counter`). After every frame the loop drift is sampled: for every connect anchor p (flat
coordinates, which are also the anchor's coordinates in both bodies' frames), the distance between
``xpos1 + xmat1 p`` and ``xpos2 + xmat2 p``. The targets q* (`fold_targets`): the stored fold angles of
``miura_ori(n, n, fold_deg=60)``; the stored fold angles of dual_tetra (a tree pattern, no loops); for
sheet16, 90 deg on every hinge of one straight crease line that runs across the sheet and cuts it in two
(found from the geometry: the line with most hinges, a diagonal).

Self-checks, run by `build_model` unless ``check=False``: with qpos set to q*, every body pose equals
``kin.tile_poses(q*)`` (to 1e-9) and the loop-hinge angles measured from the bodies equal q*; the total tile
mass equals density x thickness x total face area (to 1e-6 relative: MuJoCo keeps mesh vertices in float32).

What to expect. The scenario is stiff for an explicit-spring, soft-constraint engine: a tile weighs about
0.25 g with about 1e-8 kg m^2 about its hinge, so a 0.01 N m/rad spring with 1e-4 N m s/rad damping swings a
hinge at up to about 150 rad/s (the damping-limited speed at a 90 deg error), tens of degrees per 1/240 s
substep. At the default build (8 substeps) the connects cannot follow: sheet16 and the Miura sheets tear
their loops open (tens to hundreds of mm of drift) and MuJoCo resets the state after bad accelerations
(``unstable`` in the results), again and again during the fold. Measured on a shared 2-vCPU machine
(December 2026, mujoco 4.0.1), the cheapest settings with drift below 1 mm: sheet16 32 (with contacts) or
64 (without) substeps with the connects' ``solref`` time constant at 2 timesteps; miura_16x16 64 (without)
or 128 (with) substeps; miura_32x32 64 substeps without contacts (with contacts, 64 gives 1.5 mm).
`equal_drift` finds such settings.

Equal error (`equal_drift`): the issue asks for both engines held to the same loop-closure error. MuJoCo's
loops are soft constraints, so their drift is set by the constraint softness (solref/solimp) and the
timestep, not by solver convergence. `equal_drift` walks a ladder of settings, cheapest first, and returns
the cheapest whose drift is within a target; see its docstring.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import pathlib
import platform
import sys
import time
from collections import deque
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import mujoco
import numpy as np

import origami
from origami.generate import miura_ori

__all__ = [
    "DAMPING_NMS_PER_RAD",
    "DENSITY_KG_PER_M3",
    "FRAME_S",
    "LADDER_SUBSTEPS",
    "LADDER_VARIANTS",
    "MODELS",
    "REFERENCE_SUBSTEPS",
    "STIFFNESS_NM_PER_RAD",
    "SUBSTEPS",
    "THICKNESS_M",
    "Peer",
    "build_model",
    "closure_error_mm",
    "configure",
    "equal_drift",
    "equal_trajectory_error",
    "fold_targets",
    "machine",
    "main",
    "mjcf",
    "print_table",
    "reference_table",
    "run_fold_release",
    "scenario",
    "trajectory_error_deg",
]

FRAME_S = 1.0 / 30.0
SUBSTEPS = 8
THICKNESS_M = 1.5e-3
DENSITY_KG_PER_M3 = 1900.0
STIFFNESS_NM_PER_RAD = 0.01
DAMPING_NMS_PER_RAD = 1.0e-4
GRAVITY = (0.0, 0.0, -9.81)
SHEET16_FOLD_RAD = math.pi / 2.0
MIURA_FOLD_DEG = 60.0
MODELS = ("sheet16", "dual_tetra", "miura_16x16", "miura_32x32")
POSE_ATOL = 1e-9
# MuJoCo stores mesh vertices as float32, so the mesh volumes are good to about 1e-7 relative.
MASS_RTOL = 1e-6
LINE_TOL_M = 1e-9
#: Warnings after which MuJoCo resets the state (mj_resetData), which makes a run invalid.
UNSTABLE_WARNINGS = ("mjWARN_BADQPOS", "mjWARN_BADQVEL", "mjWARN_BADQACC")
#: Solver options `configure` accepts (MjOption fields), besides the equality-constraint softness.
SOLVER_OPTIONS = ("iterations", "ls_iterations", "tolerance", "impratio", "solver", "integrator", "cone")


# ----------------------------------------------------------------------------------------------------------
# Targets
# ----------------------------------------------------------------------------------------------------------


def _crease_line_hinges(pattern: origami.Pattern) -> list[int]:
    """The hinges of one straight crease line that cuts the sheet in two: the line with most hinges.

    Hinges are grouped by the line through their two axis vertices. A group qualifies when removing its hinges
    from the tile adjacency graph (tiles joined by hinges) leaves two or more components, so that folding all
    of them by one angle is a rigid, consistent motion. Ties go to the group with the lowest hinge index.
    """
    verts = np.asarray(pattern.vertices)
    uv = np.asarray(pattern.hinge_axis_vertices)
    hinge_tiles = np.asarray(pattern.hinge_tiles)
    groups: list[list[int]] = []
    for h in range(pattern.n_hinges):
        p, q = verts[uv[h, 0]], verts[uv[h, 1]]
        for g in groups:
            a, b = verts[uv[g[0], 0]], verts[uv[g[0], 1]]
            e = (b - a) / np.linalg.norm(b - a)
            if all(np.linalg.norm(np.cross(x - a, e)) < LINE_TOL_M for x in (p, q)):
                g.append(h)
                break
        else:
            groups.append([h])

    def splits(cut: set[int]) -> bool:
        adj: list[list[int]] = [[] for _ in range(pattern.n_tiles)]
        for h, (a, b) in enumerate(hinge_tiles.tolist()):
            if h not in cut:
                adj[a].append(b)
                adj[b].append(a)
        seen = {0}
        todo = deque([0])
        while todo:
            for nb in adj[todo.popleft()]:
                if nb not in seen:
                    seen.add(nb)
                    todo.append(nb)
        return len(seen) < pattern.n_tiles

    cutting = [g for g in groups if splits(set(g))]
    if not cutting:
        raise ValueError("no straight crease line cuts this pattern in two")
    return max(cutting, key=lambda g: (len(g), -min(g)))


def fold_targets(name: str) -> tuple[origami.Pattern, np.ndarray]:
    """The pattern called `name` (one of `MODELS`) and its consistent folded state q*, (H,) rad.

    ``miura_NxM`` is ``miura_ori(N, M, fold_deg=60)`` and its stored fold angles; ``dual_tetra`` its stored
    fold angles; ``sheet16`` 90 deg on the hinges of the longest straight crease line across the sheet (a
    diagonal). Raises ValueError if q* has a closure residual above 1e-9.
    """
    if name.startswith("miura_"):
        rows, cols = (int(s) for s in name.removeprefix("miura_").split("x"))
        pattern = origami.Pattern.from_fold(miura_ori(rows, cols, fold_deg=MIURA_FOLD_DEG))
        q_star = np.array(pattern.hinge_fold_angles, dtype=np.float64)
    elif name == "sheet16":
        pattern = origami.load_pattern("sheet16")
        q_star = np.zeros(pattern.n_hinges)
        q_star[_crease_line_hinges(pattern)] = SHEET16_FOLD_RAD
    else:
        pattern = origami.load_pattern(name)
        q_star = np.array(pattern.hinge_fold_angles, dtype=np.float64)
    kin = origami.Kinematics(pattern, root=0)
    res = np.asarray(kin.closure_residual(q_star))
    if res.size and float(np.abs(res).max()) > 1e-9:
        raise ValueError(f"{name}: q* is not consistent, closure residual {np.abs(res).max():.3g}")
    return pattern, q_star


def scenario(name: str) -> tuple[origami.Pattern, np.ndarray]:
    """Alias of `fold_targets`: the pattern and q* of one benchmark model by name."""
    return fold_targets(name)


# ----------------------------------------------------------------------------------------------------------
# Build
# ----------------------------------------------------------------------------------------------------------


def _f(x: float) -> str:
    return f"{float(x):.17g}"


def _vec(v: np.ndarray) -> str:
    return " ".join(_f(x) for x in v)


def _face_normal(pts: np.ndarray) -> np.ndarray:
    """Unit normal of a planar polygon (Newell's method), counter-clockwise positive."""
    n = np.zeros(3)
    for a, b in zip(pts, np.roll(pts, -1, axis=0), strict=True):
        n += np.cross(a, b)
    return n / np.linalg.norm(n)


def _face_area(pts: np.ndarray) -> float:
    n = np.zeros(3)
    for a, b in zip(pts, np.roll(pts, -1, axis=0), strict=True):
        n += np.cross(a, b)
    return 0.5 * float(np.linalg.norm(n))


def _loop_anchors(pattern: origami.Pattern, kin: origami.Kinematics) -> tuple[np.ndarray, np.ndarray]:
    """For every loop hinge, its tiles (a, b) and the flat positions of its edge's two endpoints.

    Returns (L, 2) int64 tiles and (L, 2, 3) float64 anchors, metres.
    """
    loops = np.asarray(kin.loop_hinges, dtype=np.int64)
    tiles = np.asarray(pattern.hinge_tiles, dtype=np.int64)[loops].reshape(-1, 2)
    verts = np.asarray(pattern.vertices)
    uv = np.asarray(pattern.hinge_axis_vertices, dtype=np.int64)[loops].reshape(-1, 2)
    return tiles, verts[uv]


def mjcf(pattern: origami.Pattern, *, contacts: bool, substeps: int = SUBSTEPS) -> str:
    """The MJCF text of the build described in the module docstring."""
    kin = origami.Kinematics(pattern, root=0)
    verts = np.asarray(pattern.vertices, dtype=np.float64)
    uv = np.asarray(pattern.hinge_axis_vertices, dtype=np.int64)
    hinge_tiles = np.asarray(pattern.hinge_tiles, dtype=np.int64)
    faces = pattern.faces
    half = 0.5 * THICKNESS_M
    col = 1 if contacts else 0
    out = [
        '<mujoco model="origami_peer">',
        '  <compiler angle="radian" autolimits="true"/>',
        f'  <option timestep="{_f(FRAME_S / substeps)}" gravity="{_vec(np.array(GRAVITY))}"/>',
        "  <default>",
        f'    <geom type="mesh" density="{_f(DENSITY_KG_PER_M3)}" contype="{col}" conaffinity="{col}"/>',
        f'    <joint type="hinge" stiffness="{_f(STIFFNESS_NM_PER_RAD)}" '
        f'damping="{_f(DAMPING_NMS_PER_RAD)}"/>',
        "  </default>",
        "  <asset>",
    ]
    for f, face in enumerate(faces):
        pts = verts[face]
        n = _face_normal(pts) * half
        prism = np.vstack([pts - n, pts + n])
        out.append(f'    <mesh name="f{f}" vertex="{_vec(prism.ravel())}"/>')
    out += ["  </asset>", "  <worldbody>"]
    children: dict[int, list[tuple[int, int]]] = {}
    for par, chi, h in np.asarray(kin.tree).tolist():
        children.setdefault(par, []).append((chi, h))
    # Iterative depth-first writer: the tree is as deep as the sheet is wide.
    stack: list[tuple[int, int, int, bool]] = [(0, -1, -1, False)]
    while stack:
        tile, parent, h, closing = stack.pop()
        if closing:
            out.append("</body>")
            continue
        out.append(f'<body name="t{tile}">')
        if h >= 0:
            u, v = uv[h]
            axis = verts[v] - verts[u]
            if hinge_tiles[h, 0] == parent:
                axis = -axis
            out.append(f'<joint name="h{h}" pos="{_vec(verts[u])}" axis="{_vec(axis)}"/>')
        for f in pattern.tile_faces[tile]:
            out.append(f'<geom name="g{f}" mesh="f{f}"/>')
        stack.append((tile, parent, h, True))
        for chi, hc in reversed(children.get(tile, [])):
            stack.append((chi, tile, hc, False))
    out.append("  </worldbody>")
    loop_tiles, anchors = _loop_anchors(pattern, kin)
    if contacts and len(loop_tiles):
        out.append("  <contact>")
        out += [f'    <exclude body1="t{a}" body2="t{b}"/>' for a, b in loop_tiles.tolist()]
        out.append("  </contact>")
    if len(loop_tiles):
        out.append("  <equality>")
        for (a, b), pts in zip(loop_tiles.tolist(), anchors, strict=True):
            out += [f'    <connect body1="t{a}" body2="t{b}" anchor="{_vec(p)}"/>' for p in pts]
        out.append("  </equality>")
    out.append("</mujoco>")
    return "\n".join(out)


class Peer:
    """A compiled model with the index maps between MuJoCo and the pattern's tiles and hinges."""

    def __init__(self, pattern: origami.Pattern, model: mujoco.MjModel) -> None:
        self.pattern = pattern
        self.kin = origami.Kinematics(pattern, root=0)
        self.model = model
        tree = np.asarray(self.kin.tree, dtype=np.int64)
        self.tree_hinges = tree[:, 2]
        self.tile_body = np.array([model.body(f"t{k}").id for k in range(pattern.n_tiles)], dtype=np.int64)
        self.qpos_adr = np.array(
            [model.jnt_qposadr[model.joint(f"h{h}").id] for h in self.tree_hinges.tolist()], dtype=np.int64
        )
        self.dof_adr = np.array(
            [model.jnt_dofadr[model.joint(f"h{h}").id] for h in self.tree_hinges.tolist()], dtype=np.int64
        )
        self.loop_hinges = np.asarray(self.kin.loop_hinges, dtype=np.int64)
        loop_tiles, anchors = _loop_anchors(pattern, self.kin)
        self.loop_tiles = loop_tiles
        # Flattened anchors: connect k is anchor k % 2 of loop hinge k // 2, as in the MJCF.
        self.anchor_b1 = (
            self.tile_body[np.repeat(loop_tiles[:, 0], 2)] if len(loop_tiles) else np.zeros(0, int)
        )
        self.anchor_b2 = (
            self.tile_body[np.repeat(loop_tiles[:, 1], 2)] if len(loop_tiles) else np.zeros(0, int)
        )
        self.anchor_p = anchors.reshape(-1, 3)
        verts = np.asarray(pattern.vertices)
        uv = np.asarray(pattern.hinge_axis_vertices, dtype=np.int64)[self.loop_hinges].reshape(-1, 2)
        axis = verts[uv[:, 1]] - verts[uv[:, 0]]
        self.loop_axis = axis / np.linalg.norm(axis, axis=1, keepdims=True) if len(axis) else axis
        self.substeps = round(FRAME_S / model.opt.timestep)

    def qpos_of(self, angles: np.ndarray) -> np.ndarray:
        """(H,) fold angles -> (nq,) qpos."""
        q = np.zeros(self.model.nq)
        q[self.qpos_adr] = np.asarray(angles)[self.tree_hinges]
        return q

    def tile_poses(self, data: mujoco.MjData) -> np.ndarray:
        """(T, 4, 4) world_from_tile poses of the bodies in `data` (after kinematics)."""
        poses = np.zeros((len(self.tile_body), 4, 4))
        poses[:, :3, :3] = data.xmat[self.tile_body].reshape(-1, 3, 3)
        poses[:, :3, 3] = data.xpos[self.tile_body]
        poses[:, 3, 3] = 1.0
        return poses

    def drift_m(self, data: mujoco.MjData) -> np.ndarray:
        """(2L,) distance between the two bodies' copies of every connect anchor, metres."""
        if not len(self.anchor_p):
            return np.zeros(0)
        p = self.anchor_p
        r1 = data.xmat[self.anchor_b1].reshape(-1, 3, 3)
        r2 = data.xmat[self.anchor_b2].reshape(-1, 3, 3)
        x1 = data.xpos[self.anchor_b1] + np.einsum("nij,nj->ni", r1, p)
        x2 = data.xpos[self.anchor_b2] + np.einsum("nij,nj->ni", r2, p)
        return np.linalg.norm(x1 - x2, axis=1)

    def angles(self, data: mujoco.MjData) -> np.ndarray:
        """(H,) fold angles of the state in `data`: tree hinges from qpos, loop hinges from the two bodies.

        A loop hinge joining tiles (a, b) with axis e = u -> v (flat frame) has b rotated by -angle about e
        relative to a, so the angle is minus the rotation angle of ``R_a^T R_b`` about e.
        """
        ang = np.zeros(self.pattern.n_hinges)
        ang[self.tree_hinges] = data.qpos[self.qpos_adr]
        if len(self.loop_hinges):
            ra = data.xmat[self.tile_body[self.loop_tiles[:, 0]]].reshape(-1, 3, 3)
            rb = data.xmat[self.tile_body[self.loop_tiles[:, 1]]].reshape(-1, 3, 3)
            rel = np.einsum("nji,njk->nik", ra, rb)
            w = np.stack(
                [rel[:, 2, 1] - rel[:, 1, 2], rel[:, 0, 2] - rel[:, 2, 0], rel[:, 1, 0] - rel[:, 0, 1]],
                axis=1,
            )
            sin = 0.5 * np.einsum("ni,ni->n", w, self.loop_axis)
            cos = 0.5 * (np.trace(rel, axis1=1, axis2=2) - 1.0)
            ang[self.loop_hinges] = -np.arctan2(sin, cos)
        return ang

    def self_check(self, q_star: np.ndarray) -> dict[str, float]:
        """Check poses at q* against ``kin.tile_poses`` and the total mass; AssertionError on failure."""
        m = self.model
        data = mujoco.MjData(m)
        data.qpos[:] = self.qpos_of(q_star)
        mujoco.mj_kinematics(m, data)
        ref = np.asarray(self.kin.tile_poses(q_star))
        err_pose = float(np.abs(self.tile_poses(data) - ref).max())
        if err_pose > POSE_ATOL:
            raise AssertionError(f"MuJoCo body poses differ from kin.tile_poses(q*) by {err_pose:.3g}")
        err_loop = float(np.abs(self.angles(data) - q_star).max()) if len(q_star) else 0.0
        if err_loop > POSE_ATOL:
            raise AssertionError(f"loop-hinge angles measured at q* differ from q* by {err_loop:.3g} rad")
        verts = np.asarray(self.pattern.vertices)
        area = sum(_face_area(verts[f]) for f in self.pattern.faces)
        want = DENSITY_KG_PER_M3 * THICKNESS_M * area
        got = float(m.body_mass[self.tile_body].sum())
        if abs(got - want) > MASS_RTOL * want:
            raise AssertionError(f"total mass {got:.12g} kg, expected density x volume {want:.12g} kg")
        return {"pose_err": err_pose, "loop_angle_err": err_loop, "mass_kg": got, "mass_expected_kg": want}


def configure(
    model: mujoco.MjModel,
    *,
    substeps: int = SUBSTEPS,
    eq_solref: tuple[float, float] | None = None,
    eq_solimp: tuple[float, float, float, float, float] | None = None,
    **solver: Any,
) -> mujoco.MjModel:
    """Set the timestep for `substeps` per frame, equality softness and MjOption solver fields, in place.

    `solver` keys are `SOLVER_OPTIONS` (``iterations``, ``ls_iterations``, ``tolerance``, ``impratio``,
    ``solver``, ``integrator``, ``cone``). `eq_solref` / `eq_solimp` replace every connect constraint's
    ``solref`` / ``solimp``; None leaves them as they are. Returns `model`.
    """
    model.opt.timestep = FRAME_S / substeps
    for key, value in solver.items():
        if key not in SOLVER_OPTIONS:
            raise TypeError(f"unknown solver option {key!r}; known: {', '.join(SOLVER_OPTIONS)}")
        setattr(model.opt, key, value)
    if eq_solref is not None:
        model.eq_solref[:] = eq_solref
    if eq_solimp is not None:
        model.eq_solimp[:] = eq_solimp
    return model


def build_model(
    pattern: origami.Pattern,
    *,
    contacts: bool,
    substeps: int = SUBSTEPS,
    q_star: np.ndarray | None = None,
    check: bool = True,
    **solver: Any,
) -> mujoco.MjModel:
    """Compile the MJCF build of `pattern` (module docstring) and apply `configure` options.

    With `check` (the default), runs `Peer.self_check` at `q_star` (the pattern's stored fold angles when
    None) and raises AssertionError if a body pose or the total mass is off.
    """
    model = mujoco.MjModel.from_xml_string(mjcf(pattern, contacts=contacts, substeps=substeps))
    configure(model, substeps=substeps, **solver)
    if check:
        q = np.asarray(pattern.hinge_fold_angles if q_star is None else q_star, dtype=np.float64)
        Peer(pattern, model).self_check(q)
    return model


def closure_error_mm(peer: Peer, data: mujoco.MjData) -> float:
    """Largest hinge-midpoint displacement of ``kin.closure_residual`` at the angles in `data`, mm."""
    if not len(peer.loop_hinges):
        return 0.0
    res = np.asarray(peer.kin.closure_residual(peer.angles(data)))
    return 1e3 * float(np.linalg.norm(res[:, 3:], axis=1).max())


# ----------------------------------------------------------------------------------------------------------
# Scenario
# ----------------------------------------------------------------------------------------------------------


@contextmanager
def _captured_warnings() -> Iterator[list[str]]:
    """Collect MuJoCo's warning messages in a list for the duration, instead of stderr and MUJOCO_LOG.TXT.

    MuJoCo's default handler appends every warning to ``MUJOCO_LOG.TXT`` in the working directory, which would
    litter the repository; the previous handler is restored on exit.
    """
    messages: list[str] = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(messages.append)
    try:
        yield messages
    finally:
        mujoco.set_mju_user_warning(previous)


def _warnings(data: mujoco.MjData) -> dict[str, int]:
    out = {}
    for w in range(mujoco.mjtWarning.mjNWARNING):
        n = int(data.warning[w].number)
        if n:
            out[mujoco.mjtWarning(w).name] = n
    return out


def run_fold_release(
    pattern: origami.Pattern,
    q_star: np.ndarray,
    *,
    duration_s: float,
    contacts: bool,
    substeps: int = SUBSTEPS,
    model: mujoco.MjModel | None = None,
    eq_solref: tuple[float, float] | None = None,
    eq_solimp: tuple[float, float, float, float, float] | None = None,
    ramp_s: float = 0.0,
    record_angles: bool = False,
    **solver: Any,
) -> dict[str, Any]:
    """Fold toward q* for ``duration_s / 2``, then release toward flat; time the steps and sample drift.

    Builds the model unless `model` (compiled by `build_model` for this pattern) is given; then `substeps`,
    `eq_solref`, `eq_solimp` and `solver` are applied to it with `configure` first. The frame count is
    ``round(duration_s / FRAME_S)``; the release happens at frame ``n_frames // 2``. `ramp_s` > 0 is a
    gentler variant, not the benchmark scenario: the spring reference moves to q* (and back to 0) linearly
    over that time, in equal steps once per frame, instead of jumping.

    Returns a dict: ``wall_s`` (time inside ``mj_step`` only), ``sim_s``, ``rtf`` (sim_s / wall_s),
    ``ms_per_frame``, ``drift_mm_max`` (over frames and connect anchors), ``drift_mm_fold`` /
    ``drift_mm_release`` (the same over each phase), ``drift_mm_final``, ``closure_mm_final`` (hinge-midpoint
    closure residual at the final angles), ``n_frames``, ``substeps``, ``warnings`` (mjWARN name -> count),
    ``n_warnings`` (MuJoCo clears its counters when it resets the state, so these are lower bounds),
    ``warning_messages`` (the first 20 texts; MuJoCo's handler is replaced during the run, so nothing goes
    to stderr or ``MUJOCO_LOG.TXT``),
    ``n_resets`` (frames in which MuJoCo reset the state, seen as the clock going back) and
    ``first_reset_s`` (end of the first such frame, or None), ``build_s``, ``ncon_mean`` / ``ncon_max``
    (active contacts per frame), ``nefc_mean``, ``final_angle_max_rad`` (largest |fold angle| at the end:
    how far from flat the release left it),
    ``unstable`` (MuJoCo reset the state after a bad qpos/qvel/qacc: the run is not valid), ``solver``,
    and with `record_angles` ``angles`` (n_frames, H) rad, every hinge's fold angle after each frame.
    """
    t0 = time.perf_counter()
    if model is None:
        model = build_model(pattern, contacts=contacts, substeps=substeps, q_star=q_star, check=True)
    build_s = time.perf_counter() - t0
    configure(model, substeps=substeps, eq_solref=eq_solref, eq_solimp=eq_solimp, **solver)
    peer = Peer(pattern, model)
    data = mujoco.MjData(model)
    n_frames = round(duration_s / FRAME_S)
    release = n_frames // 2
    ramp = max(1, round(ramp_s / FRAME_S))
    frames = np.arange(n_frames)
    scale = np.where(
        frames < release,
        np.minimum(1.0, (frames + 1) / ramp),
        np.maximum(0.0, 1.0 - (frames - release + 1) / ramp),
    )
    spring_adr = peer.qpos_adr
    q_tree = np.asarray(q_star, dtype=np.float64)[peer.tree_hinges]
    model.qpos_spring[:] = 0.0
    drift = np.zeros(n_frames)
    angles = np.zeros((n_frames, pattern.n_hinges)) if record_angles else None
    ncon = np.zeros(n_frames, dtype=np.int64)
    nefc = np.zeros(n_frames, dtype=np.int64)
    step, perf = mujoco.mj_step, time.perf_counter
    wall = 0.0
    resets, first_reset = 0, -1.0
    with _captured_warnings() as messages:
        for frame in range(n_frames):
            if frame == 0 or scale[frame] != scale[frame - 1]:
                model.qpos_spring[spring_adr] = scale[frame] * q_tree
            before = data.time
            t = perf()
            step(model, data, substeps)
            wall += perf() - t
            # mj_resetData (after a bad qpos/qvel/qacc) sets the time back to 0 and clears the warning
            # counters, so the clock, not the counters, tells how often the state was reset.
            if data.time < before + 0.5 * FRAME_S:
                resets += 1
                if first_reset < 0:
                    first_reset = (frame + 1) * FRAME_S
            d = peer.drift_m(data)
            drift[frame] = float(d.max()) if d.size else 0.0
            if angles is not None:
                angles[frame] = peer.angles(data)
            ncon[frame] = data.ncon
            nefc[frame] = data.nefc
    model.qpos_spring[:] = 0.0
    sim_s = n_frames * FRAME_S
    warns = _warnings(data)
    final_d = peer.drift_m(data)
    return {
        "wall_s": wall,
        "sim_s": sim_s,
        "rtf": sim_s / wall if wall > 0 else math.inf,
        "ms_per_frame": 1e3 * wall / max(n_frames, 1),
        "drift_mm_max": 1e3 * float(drift.max()) if n_frames else 0.0,
        "drift_mm_fold": 1e3 * float(drift[:release].max()) if release else 0.0,
        "drift_mm_release": 1e3 * float(drift[release:].max()) if n_frames > release else 0.0,
        "drift_mm_final": 1e3 * float(final_d.max()) if final_d.size else 0.0,
        "closure_mm_final": closure_error_mm(peer, data),
        "final_angle_max_rad": float(np.abs(peer.angles(data)).max()) if pattern.n_hinges else 0.0,
        "n_frames": n_frames,
        "substeps": substeps,
        "warnings": warns,
        "n_warnings": sum(warns.values()),
        "warning_messages": messages[:20],
        "n_resets": resets,
        "first_reset_s": first_reset if resets else None,
        "unstable": resets > 0 or any(k in warns for k in UNSTABLE_WARNINGS),
        "build_s": build_s,
        "ncon_mean": float(ncon.mean()) if n_frames else 0.0,
        "ncon_max": int(ncon.max()) if n_frames else 0,
        "nefc_mean": float(nefc.mean()) if n_frames else 0.0,
        **({"angles": angles} if angles is not None else {}),
        "solver": {
            "timestep": float(model.opt.timestep),
            "iterations": int(model.opt.iterations),
            "eq_solref": model.eq_solref[0].tolist() if model.neq else None,
            "eq_solimp": model.eq_solimp[0].tolist() if model.neq else None,
        },
    }


# ----------------------------------------------------------------------------------------------------------
# Equal loop-closure error
# ----------------------------------------------------------------------------------------------------------


#: Substep counts `equal_drift` tries, cheapest first.
LADDER_SUBSTEPS = (8, 16, 32, 64, 128)
#: Equality softness variants tried at each substep count: (label, solref time constant in timesteps or None
#: for MuJoCo's default 0.02 s, solimp or None for the default (0.9, 0.95, 0.001, 0.5, 2)).
LADDER_VARIANTS: tuple[tuple[str, float | None, tuple[float, float, float, float, float] | None], ...] = (
    ("default", None, None),
    ("solref 2dt", 2.0, None),
    ("solref 2dt, solimp .99/.999", 2.0, (0.99, 0.999, 0.001, 0.5, 2.0)),
)


def equal_drift(
    pattern: origami.Pattern,
    q_star: np.ndarray,
    target_drift_mm: float,
    *,
    duration_s: float,
    contacts: bool,
    substeps: tuple[int, ...] = LADDER_SUBSTEPS,
    variants: tuple[
        tuple[str, float | None, tuple[float, float, float, float, float] | None], ...
    ] = LADDER_VARIANTS,
    verbose: bool = False,
) -> dict[str, Any]:
    """The cheapest MuJoCo setting whose fold-and-release loop drift is at most `target_drift_mm`.

    The ladder: substeps per frame 8, 16, 32, ... (the cost grows about linearly with them); at each count,
    the equality-constraint softness variants of `LADDER_VARIANTS`: MuJoCo's default ``solref`` (time
    constant 0.02 s), then the time constant 2 timesteps (the smallest MuJoCo accepts while its ``refsafe``
    flag is on), then that plus a harder ``solimp`` (impedance 0.99 to 0.999). A setting passes when its
    ``drift_mm_max`` is within the target and MuJoCo reported no instability. The first passing setting in
    that order is returned and the rest are not tried: the variants at one substep count cost the same
    within timing noise (they change no array size), so the order by substeps is the order by cost. A
    pattern without loops has no connects to soften, so only MuJoCo's defaults are tried at each count.

    Not on the ladder, on purpose: solver iterations (Newton converges in 1 to 4 iterations per step on
    these models, far below the default cap of 100), ``impratio`` (it only scales friction impedance, not
    the connects) and ``tolerance``. Softness, not solver convergence, is what lets MuJoCo's loops drift.

    Returns a dict: ``found`` (bool), ``best`` (the run dict of `run_fold_release` plus ``label``, or None),
    ``target_drift_mm``, and ``trials`` (every run tried, in order, each with its ``label``).
    """
    model = build_model(pattern, contacts=contacts, q_star=q_star, check=True)
    if model.neq == 0:
        variants = variants[:1]
    trials: list[dict[str, Any]] = []
    for n_sub in substeps:
        for label, tc_steps, solimp in variants:
            dt = FRAME_S / n_sub
            ref = (0.02, 1.0) if tc_steps is None else (tc_steps * dt, 1.0)
            imp = (0.9, 0.95, 0.001, 0.5, 2.0) if solimp is None else solimp
            res = run_fold_release(
                pattern,
                q_star,
                duration_s=duration_s,
                contacts=contacts,
                substeps=n_sub,
                model=model,
                eq_solref=ref,
                eq_solimp=imp,
            )
            res["label"] = f"{n_sub} substeps, {label}"
            trials.append(res)
            ok = not res["unstable"] and res["drift_mm_max"] <= target_drift_mm
            if verbose:
                print(
                    f"    {res['label']:<40} drift {res['drift_mm_max']:9.4f} mm  "
                    f"{res['ms_per_frame']:9.3f} ms/frame"
                    f"{'  unstable' if res['unstable'] else ''}{'  PASS' if ok else ''}",
                    file=sys.stderr,
                    flush=True,
                )
            if ok:
                return {"found": True, "best": res, "target_drift_mm": target_drift_mm, "trials": trials}
    return {"found": False, "best": None, "target_drift_mm": target_drift_mm, "trials": trials}


#: MuJoCo's reference for `equal_trajectory_error`: substeps per frame, well past the ladder's top.
REFERENCE_SUBSTEPS = 512


def trajectory_error_deg(angles: np.ndarray, reference: np.ndarray) -> tuple[float, float]:
    """Mean and worst ``|angles - reference|`` over frames and hinges, deg (both (n_frames, H) rad)."""
    e = np.degrees(np.abs(np.asarray(angles) - np.asarray(reference)))
    return float(e.mean()), float(e.max())


def equal_trajectory_error(
    pattern: origami.Pattern,
    q_star: np.ndarray,
    target_mean_deg: float,
    *,
    duration_s: float,
    contacts: bool,
    substeps: tuple[int, ...] = LADDER_SUBSTEPS,
) -> dict[str, Any]:
    """For a pattern without loops, where every setting's loop drift is zero: the cheapest MuJoCo substep
    count whose hinge-angle trajectory is as near MuJoCo's own converged one (`REFERENCE_SUBSTEPS`) as
    ``target_mean_deg`` (the caller's engine against its own converged run), by the mean of
    `trajectory_error_deg`. Each engine is measured against itself, so the differences between the two
    builds (masses, see the module docs) do not count.

    Returns a dict: ``found``, ``best`` (the run of `run_fold_release` plus ``label``, ``error_mean_deg``,
    ``error_worst_deg``; or None), ``target_mean_deg``, ``trials``.
    """
    model = build_model(pattern, contacts=contacts, q_star=q_star, check=True)

    def run(n_sub: int) -> dict[str, Any]:
        return run_fold_release(
            pattern,
            q_star,
            duration_s=duration_s,
            contacts=contacts,
            substeps=n_sub,
            model=model,
            record_angles=True,
        )

    ref = run(REFERENCE_SUBSTEPS)
    trials: list[dict[str, Any]] = []
    for n_sub in substeps:
        res = run(n_sub)
        res["error_mean_deg"], res["error_worst_deg"] = trajectory_error_deg(res["angles"], ref["angles"])
        res["label"] = f"{n_sub} substeps, trajectory"
        trials.append(res)
        if not res["unstable"] and res["error_mean_deg"] <= target_mean_deg:
            return {"found": True, "best": res, "target_mean_deg": target_mean_deg, "trials": trials}
    return {"found": False, "best": None, "target_mean_deg": target_mean_deg, "trials": trials}


# ----------------------------------------------------------------------------------------------------------
# Reference table and command line
# ----------------------------------------------------------------------------------------------------------


def reference_table(
    models: tuple[str, ...] = MODELS,
    *,
    duration_s: float = 10.0,
    durations: dict[str, float] | None = None,
    verbose: bool = True,
) -> list[dict[str, Any]]:
    """Run fold and release at the default build for each model, with and without contacts.

    `durations` overrides `duration_s` per model name. Returns one row per model and variant: the run dict
    of `run_fold_release` plus ``model``, ``tiles``, ``tree_hinges``, ``loop_hinges``, ``contacts``,
    ``check`` (the `Peer.self_check` figures).
    """
    rows = []
    for name in models:
        pattern, q_star = fold_targets(name)
        dur = (durations or {}).get(name, duration_s)
        for contacts in (True, False):
            if verbose:
                print(f"... {name}, contacts={contacts}, {dur:g} s", file=sys.stderr, flush=True)
            t0 = time.perf_counter()
            model = build_model(pattern, contacts=contacts, q_star=q_star, check=False)
            build_s = time.perf_counter() - t0
            check = Peer(pattern, model).self_check(q_star)
            res = run_fold_release(pattern, q_star, duration_s=dur, contacts=contacts, model=model)
            kin = origami.Kinematics(pattern, root=0)
            res.update(
                model=name,
                tiles=pattern.n_tiles,
                tree_hinges=len(kin.tree),
                loop_hinges=len(kin.loop_hinges),
                contacts=contacts,
                build_s=build_s,
                check=check,
            )
            rows.append(res)
    return rows


def machine() -> dict[str, Any]:
    """Machine and library versions for the report."""
    cpu = ""
    try:
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "load_average_1_5_15min": list(os.getloadavg()),
        "cpu_model": cpu,
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "mujoco": mujoco.__version__,
        "origami": origami.__version__,
        "date_utc": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC"),
    }


def _flag(r: dict[str, Any]) -> str:
    if not r["unstable"]:
        return "ok"
    return f"UNSTABLE: {r['n_resets']} resets, first by {r['first_reset_s']:.2f} s"


def print_table(rows: list[dict[str, Any]]) -> None:
    """Print the reference rows as a markdown table, one line per model with both contact variants."""
    print(
        "| model | tiles | loops | sim s | with contacts: RTF | ms/frame | drift mm | state "
        "| without: RTF | ms/frame | drift mm | state |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|---|")
    by: dict[str, dict[bool, dict[str, Any]]] = {}
    for r in rows:
        by.setdefault(r["model"], {})[r["contacts"]] = r
    for name, pair in by.items():
        w, wo = pair[True], pair[False]
        print(
            f"| {name} | {w['tiles']} | {w['loop_hinges']} | {w['sim_s']:.1f} "
            f"| {w['rtf']:.3g}x | {w['ms_per_frame']:.3g} | {w['drift_mm_max']:.3g} | {_flag(w)} "
            f"| {wo['rtf']:.3g}x | {wo['ms_per_frame']:.3g} | {wo['drift_mm_max']:.3g} | {_flag(wo)} |"
        )
    print()
    for r in rows:
        print(
            f"- {r['model']}, contacts={r['contacts']}: drift fold/release {r['drift_mm_fold']:.3g}/"
            f"{r['drift_mm_release']:.3g} mm, final {r['drift_mm_final']:.3g} mm, closure at final angles "
            f"{r['closure_mm_final']:.3g} mm, final max |angle| {r['final_angle_max_rad']:.3g} rad, contacts "
            f"mean/max {r['ncon_mean']:.0f}/{r['ncon_max']}, warnings {r['warnings'] or 'none'}, "
            f"build {r['build_s']:.2f} s, mass {1e3 * r['check']['mass_kg']:.4g} g"
        )


def main(argv: list[str] | None = None) -> int:
    """Command line: the default-build table, optionally the equal-drift ladder."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", nargs="+", choices=MODELS, default=list(MODELS), metavar="NAME")
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds per run (default 10)")
    ap.add_argument(
        "--duration-32", type=float, default=2.0, help="simulated seconds for miura_32x32 (default 2)"
    )
    ap.add_argument(
        "--equal-drift",
        type=float,
        metavar="MM",
        help="also run the equal_drift ladder with this target loop drift, mm",
    )
    ap.add_argument("--json", type=pathlib.Path, metavar="PATH", help="write the raw numbers to PATH")
    args = ap.parse_args(argv)
    models = tuple(args.models)
    durations = {"miura_32x32": args.duration_32}
    info = machine()
    print(
        f"machine: {info['cpu_model']!r}, os.cpu_count()={info['cpu_count']}; python {info['python']}, "
        f"numpy {info['numpy']}, mujoco {info['mujoco']}, origami {info['origami']}; {info['date_utc']}; "
        f"load average at start {info['load_average_1_5_15min'][0]:.2f}"
    )
    print(
        f"default build: {SUBSTEPS} substeps per 1/30 s frame, default solver; fold to q* for the first "
        "half, release for the second; RTF = simulated s / wall s inside mj_step"
    )
    print()
    rows = reference_table(models, duration_s=args.duration, durations=durations)
    print_table(rows)
    payload: dict[str, Any] = {"machine": info, "rows": rows}
    if args.equal_drift is not None:
        print()
        print(f"Equal drift, target {args.equal_drift:g} mm (cheapest passing setting on the ladder):")
        found = []
        for name in models:
            pattern, q_star = fold_targets(name)
            dur = durations.get(name, args.duration)
            for contacts in (True, False):
                print(f"... {name}, contacts={contacts}", file=sys.stderr, flush=True)
                res = equal_drift(
                    pattern, q_star, args.equal_drift, duration_s=dur, contacts=contacts, verbose=True
                )
                res.update(model=name, contacts=contacts)
                found.append(res)
                b = res["best"]
                if b is None:
                    print(f"- {name}, contacts={contacts}: none of the ladder reached the target")
                else:
                    print(
                        f"- {name}, contacts={contacts}: {b['label']}: {b['rtf']:.3g}x real time, "
                        f"{b['ms_per_frame']:.3g} ms/frame, drift {b['drift_mm_max']:.3g} mm"
                    )
        payload["equal_drift"] = found
    if args.json is not None:
        args.json.write_text(json.dumps(payload, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
