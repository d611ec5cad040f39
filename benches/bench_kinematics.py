"""Forward kinematics timed three ways on the same tile trees: origami (Rust), numpy, and MuJoCo.

Run as ``python benches/bench_kinematics.py [--quick] [--json PATH]``. Needs ``pip install mujoco`` (the
``bench`` extra). Every method is checked against ``Kinematics.fold`` / ``Kinematics.tile_poses`` before it is
timed. Times are medians of several repetitions of `time.perf_counter_ns`, after a warm-up.

- ours: ``kin.fold`` on one frame, once with ``set_num_threads(1)`` and once with the default pool (a single
  frame always runs on the calling thread, so the two should agree); on a batch of T frames with 1
  thread and with all threads; always into preallocated ``out=`` arrays. ``kin.tile_poses`` on one frame is
  shown too, since poses (no vertices) are what MuJoCo's ``mj_kinematics`` computes.
- numpy: the same rule vectorised over the T frames and over all tiles of one BFS depth level at a time.
- MuJoCo: one body per tile, nested as in ``kin.tree``, one hinge joint per tree step, written as MJCF
  text and compiled with ``MjModel.from_xml_string`` (about 35 s for the 10,000-body, 198-level Miura
  tree; building through ``MjSpec`` was slower). Checked against ``tile_poses`` (xpos, xmat).
  ``mj_kinematics`` is called once per frame from a Python loop (qpos copied in each frame), and also 200
  times on a fixed qpos for the bare per-call cost. MuJoCo runs single-threaded.

On a shared machine the numbers, thread scaling above all, are noisy.
"""

from __future__ import annotations

import argparse
import datetime
import itertools
import json
import math
import os
import pathlib
import platform
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np

import origami
from origami.generate import miura_ori

SEED = 20240611
ANGLE_RANGE_RAD = 0.5
ATOL_COORDS_M = 1e-12
ATOL_MUJOCO = 1e-9
MJ_PURE_CALLS = 200
ONE_POOL1 = "ours fold, 1 frame, set_num_threads(1)"
ONE_CALLER = "ours fold, 1 frame, caller thread"
POSES_CALLER = "ours tile_poses, 1 frame, caller thread"


# ----------------------------------------------------------------------------------------------------------
# Timing
# ----------------------------------------------------------------------------------------------------------


def measure(fn: Callable[[], object], *, reps: int, min_rep_s: float) -> dict[str, Any]:
    """Median wall time of one call of `fn`, in ns: warm up, pick a call count per repetition, repeat."""
    fn()
    fn()
    t0 = time.perf_counter_ns()
    fn()
    one = max(time.perf_counter_ns() - t0, 1)
    number = max(1, math.ceil(min_rep_s * 1e9 / one))
    samples = []
    for _ in range(reps):
        t0 = time.perf_counter_ns()
        for _ in range(number):
            fn()
        samples.append((time.perf_counter_ns() - t0) / number)
    return {"median_ns": statistics.median(samples), "samples_ns": samples, "calls_per_rep": number}


# ----------------------------------------------------------------------------------------------------------
# numpy reference: level-by-level composition of the tile tree
# ----------------------------------------------------------------------------------------------------------


def _skew(a: np.ndarray) -> np.ndarray:
    """(n, 3) vectors -> (n, 3, 3) cross-product matrices."""
    k = np.zeros((len(a), 3, 3))
    k[:, 0, 1], k[:, 0, 2] = -a[:, 2], a[:, 1]
    k[:, 1, 0], k[:, 1, 2] = a[:, 2], -a[:, 0]
    k[:, 2, 0], k[:, 2, 1] = -a[:, 1], a[:, 0]
    return k


class NumpyKinematics:
    """Forward kinematics of a tile tree in numpy, vectorised over frames and over each BFS depth level.

    A tree step (parent, child, hinge) is the rotation by ``sign * angle`` about the unit hinge axis through
    its first vertex p: ``R = I + sin K + (1 - cos) K^2`` (Rodrigues), ``t = p - R p``; then
    ``world_from_child = world_from_parent @ (R, t)``. Each level is one batch of (n_level, T, 3, 3) matmuls;
    poses are kept tile-major, (n_tiles, T, 3, 3) rotations and (n_tiles, T, 3) translations, because
    gathering whole (T, 3, 3) blocks per parent measured ~1.5x faster than the frame-major (T, n_tiles, ...)
    layout. Work arrays are allocated once per batch size.
    """

    def __init__(self, pat: origami.Pattern, kin: origami.Kinematics) -> None:
        tree = np.asarray(kin.tree)
        verts = np.asarray(pat.vertices, dtype=np.float64)
        axis_uv = np.asarray(pat.hinge_axis_vertices)
        hinge_tiles = np.asarray(pat.hinge_tiles)
        parent, child, hinge = tree[:, 0], tree[:, 1], tree[:, 2]
        u, v = axis_uv[hinge, 0], axis_uv[hinge, 1]
        axis = verts[v] - verts[u]
        axis /= np.linalg.norm(axis, axis=1, keepdims=True)
        self.n_tiles = kin.n_tiles
        self.hinge = hinge
        self.sign = np.where(hinge_tiles[hinge, 0] == parent, -1.0, 1.0)
        self.k = _skew(axis)
        self.k2 = self.k @ self.k
        self.p = verts[u]
        self.parent, self.child = parent, child
        # BFS order: depths never decrease along kin.tree, so each level is a contiguous slice of steps.
        depth = np.zeros(kin.n_tiles, dtype=np.int64)
        for par, chi in zip(parent.tolist(), child.tolist(), strict=True):
            depth[chi] = depth[par] + 1
        step_depth = depth[child]
        if np.any(np.diff(step_depth) < 0):
            raise AssertionError("kin.tree is not in BFS (depth) order")
        bounds = np.flatnonzero(np.diff(step_depth)) + 1
        edges = [0, *bounds.tolist(), len(tree)]
        self.levels = [slice(a, b) for a, b in itertools.pairwise(edges) if b > a]
        self.vertex_tiles = np.asarray(kin.vertex_tiles)
        self.verts = verts
        self._frames = -1
        self._buf: dict[str, np.ndarray] = {}

    def _buffers(self, frames: int) -> dict[str, np.ndarray]:
        """Work arrays for a batch of `frames`, allocated once and reused (as ours reuses ``out=``)."""
        if self._frames != frames:
            n, nv = self.n_tiles, len(self.vertex_tiles)
            self._buf = {
                "rot": np.empty((n, frames, 3, 3)),
                "trans": np.empty((n, frames, 3)),
                "rot_v": np.empty((nv, frames, 3, 3)),
                "trans_v": np.empty((nv, frames, 3)),
                "x_v": np.empty((nv, frames, 3)),
            }
            self._frames = frames
        return self._buf

    def poses(self, angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(T, H) angles -> world_from_tile: (n_tiles, T, 3, 3) rotations, (n_tiles, T, 3) translations."""
        buf = self._buffers(angles.shape[0])
        rot, trans = buf["rot"], buf["trans"]
        theta = (angles[:, self.hinge] * self.sign).T  # (S, T)
        sin, omc = np.sin(theta), 1.0 - np.cos(theta)
        rot[:] = np.eye(3)
        trans[:] = 0.0
        for sl in self.levels:
            k, k2, p = self.k[sl, None], self.k2[sl, None], self.p[sl]  # (n, 1, 3, 3), (n, 1, 3, 3), (n, 3)
            r_loc = np.eye(3) + sin[sl, :, None, None] * k + omc[sl, :, None, None] * k2  # (n, T, 3, 3)
            t_loc = p[:, None] - np.einsum("ntij,nj->nti", r_loc, p)
            r_par = rot[self.parent[sl]]
            rot[self.child[sl]] = r_par @ r_loc
            trans[self.child[sl]] = np.einsum("ntij,ntj->nti", r_par, t_loc) + trans[self.parent[sl]]
        return rot, trans

    def fold(self, angles: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """(T, H) angles -> (T, V, 3) folded vertex coordinates, metres."""
        rot, trans = self.poses(angles)
        buf = self._buffers(angles.shape[0])
        rot_v = np.take(rot, self.vertex_tiles, axis=0, out=buf["rot_v"])
        trans_v = np.take(trans, self.vertex_tiles, axis=0, out=buf["trans_v"])
        x_v = np.einsum("vtij,vj->vti", rot_v, self.verts, out=buf["x_v"])  # (V, T, 3)
        x_v += trans_v
        if out is None:
            out = np.empty((angles.shape[0], len(self.vertex_tiles), 3))
        out[:] = x_v.transpose(1, 0, 2)  # a copy into (T, V, 3) beats einsum writing strided output ~2x
        return out


# ----------------------------------------------------------------------------------------------------------
# MuJoCo model of the same tree
# ----------------------------------------------------------------------------------------------------------


def _f(x: float) -> str:
    return repr(float(x))


def mjcf_of_tree(pat: origami.Pattern, kin: origami.Kinematics) -> str:
    """MJCF with one body per tile nested as in kin.tree, all body frames at the world origin when flat.

    Each non-root body has one hinge joint through p = vertices[u] with axis -(v - u) when the parent holds
    the hinge's orientation face (``hinge_tiles[h, 0] == parent``) and +(v - u) otherwise, so that
    qpos = fold angle reproduces origami's parent_from_child. Bodies carry an explicit tiny inertial (no
    geoms, no sites), so ``mj_kinematics`` does only the body and joint frames.
    """
    verts = np.asarray(pat.vertices, dtype=np.float64)
    axis_uv = np.asarray(pat.hinge_axis_vertices)
    hinge_tiles = np.asarray(pat.hinge_tiles)
    children: dict[int, list[tuple[int, int]]] = {}
    for par, chi, h in np.asarray(kin.tree).tolist():
        children.setdefault(par, []).append((chi, h))
    inertial = '<inertial pos="0 0 0" mass="0.001" diaginertia="1e-9 1e-9 1e-9"/>'
    out = [
        '<mujoco model="origami_tree">',
        '  <compiler angle="radian" autolimits="true"/>',
        '  <option><flag contact="disable" constraint="disable" gravity="disable"/></option>',
        "  <worldbody>",
    ]
    # Iterative depth-first writer (the tree can be hundreds of levels deep).
    stack: list[tuple[int, int, bool]] = [
        (int(r), -1, False) for r in reversed(np.asarray(kin.roots).tolist())
    ]
    parent_of: dict[int, int] = {int(r): -1 for r in np.asarray(kin.roots).tolist()}
    while stack:
        tile, hinge, closing = stack.pop()
        if closing:
            out.append("</body>")
            continue
        out.append(f'<body name="t{tile}" pos="0 0 0">')
        if hinge >= 0:
            u, v = axis_uv[hinge]
            axis = verts[v] - verts[u]
            if hinge_tiles[hinge, 0] == parent_of[tile]:
                axis = -axis
            p = verts[u]
            out.append(
                f'<joint name="h{hinge}" type="hinge" pos="{_f(p[0])} {_f(p[1])} {_f(p[2])}" '
                f'axis="{_f(axis[0])} {_f(axis[1])} {_f(axis[2])}"/>'
            )
        out.append(inertial)
        stack.append((tile, hinge, True))
        for chi, h in reversed(children.get(tile, [])):
            parent_of[chi] = tile
            stack.append((chi, h, False))
    out += ["  </worldbody>", "</mujoco>"]
    return "\n".join(out)


class MujocoTree:
    """The compiled MuJoCo model of a tile tree plus the index maps to origami's tiles and hinges."""

    def __init__(self, pat: origami.Pattern, kin: origami.Kinematics) -> None:
        import mujoco

        self.mujoco = mujoco
        t0 = time.perf_counter()
        self.xml = mjcf_of_tree(pat, kin)
        t1 = time.perf_counter()
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        t2 = time.perf_counter()
        self.build_s = {"xml_write": t1 - t0, "parse_compile": t2 - t1}
        self.data = mujoco.MjData(self.model)
        m = self.model
        tree = np.asarray(kin.tree)
        self.body_of_tile = np.array([m.body(f"t{k}").id for k in range(kin.n_tiles)])
        tree_hinges = tree[:, 2]
        self.qpos_adr = np.array([m.jnt_qposadr[m.joint(f"h{h}").id] for h in tree_hinges.tolist()])
        self.tree_hinges = tree_hinges
        if m.nq != len(tree_hinges) or m.nbody != kin.n_tiles + 1:
            raise AssertionError(f"MuJoCo model has nq={m.nq}, nbody={m.nbody}")

    def qpos_of(self, angles: np.ndarray) -> np.ndarray:
        """(..., H) fold angles -> (..., nq) qpos in the model's joint order."""
        q = np.zeros((*angles.shape[:-1], self.model.nq))
        q[..., self.qpos_adr] = angles[..., self.tree_hinges]
        return q

    def kinematics(self, qpos: np.ndarray) -> None:
        self.data.qpos[:] = qpos
        self.mujoco.mj_kinematics(self.model, self.data)

    def max_pose_error(self, kin: origami.Kinematics, angles: np.ndarray) -> tuple[float, float]:
        """Largest |xpos - t| (m) and |xmat - R| over all tiles, against kin.tile_poses."""
        self.kinematics(self.qpos_of(angles))
        poses = kin.tile_poses(angles)
        xpos = self.data.xpos[self.body_of_tile]
        xmat = self.data.xmat[self.body_of_tile].reshape(-1, 3, 3)
        return float(np.abs(xpos - poses[:, :3, 3]).max()), float(np.abs(xmat - poses[:, :3, :3]).max())


# ----------------------------------------------------------------------------------------------------------
# One pattern
# ----------------------------------------------------------------------------------------------------------


def bench_pattern(
    name: str, pat: origami.Pattern, frames: int, reps: int, min_rep_s: float
) -> dict[str, Any]:
    kin = origami.Kinematics(pat, root=0)
    n_tiles, n_hinges, n_verts = kin.n_tiles, kin.n_hinges, kin.n_vertices
    rng = np.random.default_rng(SEED)
    batch = rng.uniform(-ANGLE_RANGE_RAD, ANGLE_RANGE_RAD, size=(frames, n_hinges))
    single = np.ascontiguousarray(batch[0])
    n_threads = os.cpu_count() or 1
    res: dict[str, Any] = {"pattern": name, "tiles": n_tiles, "hinges": n_hinges, "vertices": n_verts}
    res["frames"] = frames

    # --- correctness: numpy and MuJoCo against ours --------------------------------------------------------
    npk = NumpyKinematics(pat, kin)
    check = batch[: min(frames, 16)]
    ref, got = kin.fold(check), npk.fold(check)
    err_np = float(np.abs(got - ref).max())
    if not np.allclose(got, ref, rtol=0.0, atol=ATOL_COORDS_M):
        raise AssertionError(f"{name}: numpy differs from kin.fold by {err_np:.3g} m")
    res["numpy_levels"] = len(npk.levels)
    res["numpy_max_err_m"] = err_np

    mj = MujocoTree(pat, kin)
    res["mujoco_build_s"] = mj.build_s
    errs = [mj.max_pose_error(kin, a) for a in check[:4]]
    err_pos, err_rot = max(e[0] for e in errs), max(e[1] for e in errs)
    if err_pos > ATOL_MUJOCO or err_rot > ATOL_MUJOCO:
        raise AssertionError(
            f"{name}: MuJoCo differs from tile_poses: pos {err_pos:.3g} m, rot {err_rot:.3g}"
        )
    res["mujoco_max_err"] = {"xpos_m": err_pos, "xmat": err_rot}

    # --- ours ----------------------------------------------------------------------------------------------
    out1 = np.empty((n_verts, 3))
    pose1 = np.empty((n_tiles, 4, 4))
    outb = np.empty((frames, n_verts, 3))
    timings: dict[str, dict[str, Any]] = {}
    # Single frames run on the calling thread whatever the pool; both settings are reported as a check.
    origami.set_num_threads(1)
    timings[ONE_POOL1] = measure(lambda: kin.fold(single, out=out1), reps=reps, min_rep_s=min_rep_s)
    origami.set_num_threads(None)
    timings[ONE_CALLER] = measure(lambda: kin.fold(single, out=out1), reps=reps, min_rep_s=min_rep_s)
    timings[POSES_CALLER] = measure(lambda: kin.tile_poses(single, out=pose1), reps=reps, min_rep_s=min_rep_s)
    origami.set_num_threads(1)
    timings[f"ours fold, T={frames}, 1 thread"] = measure(
        lambda: kin.fold(batch, out=outb), reps=reps, min_rep_s=min_rep_s
    )
    origami.set_num_threads(n_threads)
    timings[f"ours fold, T={frames}, {n_threads} threads"] = measure(
        lambda: kin.fold(batch, out=outb), reps=reps, min_rep_s=min_rep_s
    )
    origami.set_num_threads(None)

    # --- numpy ---------------------------------------------------------------------------------------------
    outn = np.empty((frames, n_verts, 3))
    timings[f"numpy, T={frames}"] = measure(lambda: npk.fold(batch, out=outn), reps=reps, min_rep_s=min_rep_s)

    # --- MuJoCo (single-threaded) -------------------------------------------------------------------------
    qbatch = mj.qpos_of(batch)
    mj_model, mj_data, mj_kin = mj.model, mj.data, mj.mujoco.mj_kinematics

    def mj_frames() -> None:
        qpos = mj_data.qpos
        for q in qbatch:
            qpos[:] = q
            mj_kin(mj_model, mj_data)

    def mj_pure() -> None:
        for _ in range(MJ_PURE_CALLS):
            mj_kin(mj_model, mj_data)

    mj.kinematics(qbatch[0])
    timings[f"mujoco mj_kinematics, T={frames} loop"] = _per(
        measure(mj_frames, reps=reps, min_rep_s=min_rep_s), frames
    )
    timings["mujoco mj_kinematics, bare call"] = _per(
        measure(mj_pure, reps=reps, min_rep_s=min_rep_s), MJ_PURE_CALLS
    )

    # Frames per timed call.
    per_call_frames = {
        ONE_POOL1: 1,
        ONE_CALLER: 1,
        POSES_CALLER: 1,
        f"ours fold, T={frames}, 1 thread": frames,
        f"ours fold, T={frames}, {n_threads} threads": frames,
        f"numpy, T={frames}": frames,
    }
    rows = []
    for method, t in timings.items():
        ns_frame = t["median_ns"] / per_call_frames.get(method, 1)
        rows.append(
            {"method": method, "ns_per_tile_frame": ns_frame / n_tiles, "frames_per_s": 1e9 / ns_frame}
        )
    res["timings"] = timings
    res["rows"] = rows

    by = {r["method"]: r for r in rows}
    single_ns = by[ONE_POOL1]["ns_per_tile_frame"]
    caller_ns = by[ONE_CALLER]["ns_per_tile_frame"]
    poses_ns = by[POSES_CALLER]["ns_per_tile_frame"]
    b1 = by[f"ours fold, T={frames}, 1 thread"]["frames_per_s"]
    bn = by[f"ours fold, T={frames}, {n_threads} threads"]["frames_per_s"]
    npy = by[f"numpy, T={frames}"]["frames_per_s"]
    mj_bare = by["mujoco mj_kinematics, bare call"]["ns_per_tile_frame"]
    mj_loop = by[f"mujoco mj_kinematics, T={frames} loop"]["ns_per_tile_frame"]
    res["ratios"] = {
        "mujoco_bare_over_ours_fold_single": mj_bare / single_ns,
        "mujoco_bare_over_ours_fold_single_caller": mj_bare / caller_ns,
        "mujoco_bare_over_ours_poses_single": mj_bare / poses_ns,
        "mujoco_loop_over_ours_fold_single": mj_loop / single_ns,
        "ours_1thread_over_numpy_batch": b1 / npy,
        "ours_allthreads_over_numpy_batch": bn / npy,
        "ours_allthreads_over_1thread": bn / b1,
        "threads": n_threads,
    }
    return res


def _per(t: dict[str, Any], n: int) -> dict[str, Any]:
    """Rescale a measurement of n repeated calls to one call."""
    return {
        "median_ns": t["median_ns"] / n,
        "samples_ns": [s / n for s in t["samples_ns"]],
        "calls_per_rep": t["calls_per_rep"] * n,
    }


# ----------------------------------------------------------------------------------------------------------
# Report
# ----------------------------------------------------------------------------------------------------------


def machine() -> dict[str, Any]:
    model = ""
    try:
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import mujoco

    core = pathlib.Path(origami._core.__file__)
    built = datetime.datetime.fromtimestamp(core.stat().st_mtime, datetime.timezone.utc)
    try:
        repo = pathlib.Path(__file__).resolve().parent.parent
        head = subprocess.run(
            ["git", "-C", str(repo), "log", "-1", "--format=%h %cI"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        head = "unknown"
    return {
        "origami_core_built_utc": built.strftime("%Y-%m-%d %H:%M:%S UTC"),
        "git_head": head,
        "processor": platform.processor(),
        "cpu_count": os.cpu_count(),
        "cpu_model": model,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "mujoco": mujoco.__version__,
        "origami": origami.__version__,
        "date_utc": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC"),
    }


def print_report(info: dict[str, Any], results: list[dict[str, Any]], quick: bool) -> None:
    print(
        f"machine: processor={info['processor']!r}, os.cpu_count()={info['cpu_count']}, "
        f"CPU model {info['cpu_model']!r}; python {info['python']}, numpy {info['numpy']}, "
        f"mujoco {info['mujoco']}, origami {info['origami']}"
    )
    print(f"date: {info['date_utc']}{'  (--quick)' if quick else ''}")
    print(f"origami extension built {info['origami_core_built_utc']}; repo HEAD {info['git_head']}")
    print()
    print("| pattern | tiles | method | ns/tile/frame | frames/s |")
    print("|---|---:|---|---:|---:|")
    for res in results:
        for row in res["rows"]:
            print(
                f"| {res['pattern']} | {res['tiles']} | {row['method']} | "
                f"{row['ns_per_tile_frame']:.2f} | {row['frames_per_s']:,.0f} |"
            )
    print()
    print("Ratios (same run; > 1 means ours is faster):")
    for res in results:
        r = res["ratios"]
        print(
            f"- {res['pattern']} ({res['tiles']} tiles): single frame, MuJoCo bare call / ours fold per tile "
            f"{r['mujoco_bare_over_ours_fold_single']:.2f}x with set_num_threads(1), "
            f"{r['mujoco_bare_over_ours_fold_single_caller']:.2f}x on the caller thread "
            f"(vs ours tile_poses {r['mujoco_bare_over_ours_poses_single']:.2f}x); "
            f"batch T={res['frames']}, ours / numpy {r['ours_1thread_over_numpy_batch']:.1f}x (1 thread), "
            f"{r['ours_allthreads_over_numpy_batch']:.1f}x ({r['threads']} threads); "
            f"thread scaling {r['ours_allthreads_over_1thread']:.2f}x on {r['threads']} threads"
        )
    big = results[-1]
    r, by = big["ratios"], {row["method"]: row for row in big["rows"]}
    single = by[ONE_POOL1]["ns_per_tile_frame"]
    caller = by[ONE_CALLER]["ns_per_tile_frame"]
    scale = r["ours_allthreads_over_1thread"]

    def mark(ok: bool) -> str:
        return "met" if ok else "MISSED"

    mj1, mjc = r["mujoco_bare_over_ours_fold_single"], r["mujoco_bare_over_ours_fold_single_caller"]
    np1, npn = r["ours_1thread_over_numpy_batch"], r["ours_allthreads_over_numpy_batch"]
    lines = [
        f"<= 15 ns/tile/frame, single frame, one core: {single:.2f} with set_num_threads(1) "
        f"[{mark(single <= 15)}], {caller:.2f} on the caller thread [{mark(caller <= 15)}]",
        f">= 2x faster than mj_kinematics per tile: {mj1:.2f}x with set_num_threads(1) [{mark(mj1 >= 2)}], "
        f"{mjc:.2f}x on the caller thread [{mark(mjc >= 2)}]",
        f">= 20x faster than numpy on batches: {np1:.1f}x on 1 thread [{mark(np1 >= 20)}], "
        f"{npn:.1f}x on {r['threads']} threads [{mark(npn >= 20)}]",
        f"near-linear thread scaling: {scale:.2f}x on {r['threads']} threads "
        f"({100 * scale / r['threads']:.0f}% efficiency) [{mark(scale >= 0.8 * r['threads'])}]",
    ]
    print()
    print(f"Targets, {big['pattern']} ({big['tiles']} tiles):")
    for line in lines:
        print(f"- {line}")
    print()
    for res in results:
        b, e = res["mujoco_build_s"], res["mujoco_max_err"]
        print(
            f"check {res['pattern']}: numpy max |diff| {res['numpy_max_err_m']:.2e} m over "
            f"{res['numpy_levels']} BFS levels; MuJoCo max |xpos diff| {e['xpos_m']:.2e} m, "
            f"|xmat diff| {e['xmat']:.2e}; MJCF written in {b['xml_write']:.2f} s, "
            f"parsed+compiled in {b['parse_compile']:.2f} s"
        )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller batches and fewer repetitions")
    ap.add_argument("--json", type=pathlib.Path, metavar="PATH", help="write the raw numbers to PATH")
    args = ap.parse_args(argv)
    if args.quick:
        small_frames, big_frames, reps, min_rep_s = 512, 32, 3, 0.02
    else:
        small_frames, big_frames, reps, min_rep_s = 4096, 256, 7, 0.2
    patterns = [
        ("sheet16", origami.load_pattern("sheet16"), small_frames),
        ("miura 8x8", origami.Pattern.from_fold(miura_ori(8, 8)), small_frames),
        ("miura 100x100", origami.Pattern.from_fold(miura_ori(100, 100)), big_frames),
    ]
    info = machine()
    results = []
    for name, pat, frames in patterns:
        print(f"... {name}", file=sys.stderr, flush=True)
        results.append(bench_pattern(name, pat, frames, reps, min_rep_s))
    print_report(info, results, args.quick)
    if args.json is not None:
        payload = {"machine": info, "quick": args.quick, "seed": SEED, "results": results}
        args.json.write_text(json.dumps(payload, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
