"""Consistent reconstruction against the paper's plain BFS tree, on the paper's sensor noise.

Run as ``python benches/bench_reconstruct.py``. For sheet16 (20 sensed hinges, 5 interior vertices) and
a 1,024-tile sheet of the same cells, it makes ground-truth rigid motions, adds the paper's sensor noise
(12 mOhm standard deviation at 6 mOhm/deg, i.e. 2 deg on every hinge), and compares

- the plain tree: the noisy angles folded as they are (the paper's method; loop hinges are ignored), and
- ``Kinematics.reconstruct``: the noisy angles projected onto the loop-closure constraints,

by fold-angle RMS error and vertex RMS error against the truth, and times ``reconstruct`` on the stream
(each frame warm-started from the previous one).
"""

from __future__ import annotations

import datetime
import os
import platform
import time

import numpy as np

import origami

NOISE_DEG = 12.0 / 6.0  # 12 mOhm std over 6 mOhm/deg
SEED = 20261212


def sheet16_motion(pat: origami.Pattern, frames: int) -> np.ndarray:
    """Slow sweeps of each straight fold line of the sheet (each a rigid motion): (frames, H) rad."""
    xy = pat.vertices[:, :2]
    lines = [
        lambda p: p[1] - 0.02,
        lambda p: p[0] - 0.02,
        lambda p: p[1] - p[0],
        lambda p: p[0] + p[1] - 0.04,
    ]
    truth = np.zeros((frames, pat.n_hinges))
    per = frames // len(lines)
    for i, on in enumerate(lines):
        hinges = [
            h for h, (u, v) in enumerate(pat.hinge_axis_vertices) if abs(on(xy[u])) + abs(on(xy[v])) < 1e-12
        ]
        t = np.linspace(0.0, np.pi, per)
        truth[i * per : (i + 1) * per, hinges] = 2.6 * np.sin(t)[:, None]
    return truth


def big_sheet(cells: int) -> origami.Pattern:
    """sheet16's cell tiled cells x cells times: 20 mm squares cut by both diagonals (4 * cells^2 tiles)."""
    n = cells
    grid = [[i * 20.0, j * 20.0] for j in range(n + 1) for i in range(n + 1)]
    centres = [[i * 20.0 + 10.0, j * 20.0 + 10.0] for j in range(n) for i in range(n)]
    corner = lambda i, j: j * (n + 1) + i  # noqa: E731
    faces = []
    for j in range(n):
        for i in range(n):
            c = len(grid) + j * n + i
            a, b, d, e = corner(i, j), corner(i + 1, j), corner(i + 1, j + 1), corner(i, j + 1)
            faces += [[a, b, c], [b, d, c], [d, e, c], [e, a, c]]
    return origami.Pattern.from_fold(
        {"frame_unit": "mm", "vertices_coords": grid + centres, "faces_vertices": faces}
    )


def big_sheet_motion(pat: origami.Pattern, frames: int) -> np.ndarray:
    """Three parallel straight folds across the sheet (a rigid motion), swept slowly: (frames, H) rad."""
    xy = pat.vertices[:, :2]
    size = xy.max()
    truth = np.zeros((frames, pat.n_hinges))
    t = np.linspace(0.0, np.pi, frames)
    for k, y in enumerate((0.25, 0.5, 0.75)):
        on = [
            h
            for h, (u, v) in enumerate(pat.hinge_axis_vertices)
            if abs(xy[u, 1] - y * size) + abs(xy[v, 1] - y * size) < 1e-12
        ]
        truth[:, on] = (1.2 if k != 1 else -1.2) * np.sin(t)[:, None]
    return truth


def compare(name: str, pat: origami.Pattern, truth: np.ndarray) -> None:
    kin = origami.Kinematics(pat)
    rng = np.random.default_rng(SEED)
    measured = truth + rng.normal(0.0, np.radians(NOISE_DEG), truth.shape)
    kin.reconstruct(measured[:3])  # warm up
    t0 = time.perf_counter()
    consistent, info = kin.reconstruct(measured, full_output=True)
    dt = time.perf_counter() - t0
    xyz_truth = kin.fold(truth)

    def angle_rms(a: np.ndarray) -> float:
        return float(np.degrees(np.sqrt(np.mean((a - truth) ** 2))))

    def vertex_rms(a: np.ndarray) -> float:
        return float(np.sqrt(np.mean(np.sum((kin.fold(a) - xyz_truth) ** 2, axis=-1))) * 1e3)

    frames = len(truth)
    print(
        f"\n### {name}: {pat.n_tiles} tiles, {pat.n_hinges} hinges, {len(kin.loop_hinges)} loop hinges, "
        f"{frames} frames, noise {NOISE_DEG:.1f} deg std\n"
    )
    print("| method | fold-angle RMS error (deg) | vertex RMS error (mm) |")
    print("|---|---:|---:|")
    print(f"| plain tree (paper) | {angle_rms(measured):.3f} | {vertex_rms(measured):.3f} |")
    print(f"| consistent reconstruction | {angle_rms(consistent):.3f} | {vertex_rms(consistent):.3f} |")
    it = info["iterations"]
    print(
        f"\nreconstruct: {frames / dt:,.0f} frames/s on one core ({dt / frames * 1e6:.1f} us per frame), "
        f"Gauss-Newton iterations median {np.median(it):.0f}, max {it.max()}; closure residual "
        f"{np.median(info['residual_before']):.2e} before -> {info['residual_after'].max():.1e} after (max)"
    )


def main() -> None:
    print(
        f"date {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M UTC}; {platform.machine()}, "
        f"{os.cpu_count()} cores; origami {origami.__version__}"
    )
    sheet = origami.load_pattern("sheet16")
    compare("sheet16", sheet, sheet16_motion(sheet, 2000))
    big = big_sheet(16)
    compare("sheet16's cell tiled 16 x 16", big, big_sheet_motion(big, 300))


if __name__ == "__main__":
    main()
