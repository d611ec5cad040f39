"""Loop-closure stability through a 60 s fold-and-release run, on sheet16 and on a Miura sheet.

Run ``python examples/fold_release.py``. Each sheet starts flat with gravity on and its root tile anchored;
for the first 30 s its hinge springs (0.01 N m/rad, the MuJoCo reference build's) pull toward a consistent
folded state (sheet16: 90 deg along one straight crease line; the Miura sheet: its rigid folded state at 60
deg), then toward flat. Printed: the worst loop-closure gap and axis angle over the run, at the default
settings. With Kapton-soft springs (1e-4 N m/rad) the sheets sag under gravity instead, and the Miura sheet
then needs ``substeps=16`` to keep its axis error under 0.5 deg (0.63 deg at 8, 0.17 deg at 16).
"""

from __future__ import annotations

import numpy as np

import origami
from origami.generate import miura_ori

SHEETS = ("sheet16", "miura_4x4")


def sheet(name: str) -> tuple[origami.Pattern, np.ndarray]:
    """The pattern and its consistent folded state q* (H,) rad."""
    if name == "sheet16":
        pat = origami.load_pattern("sheet16")
        v, axes = pat.vertices, pat.hinge_axis_vertices
        on_line = [
            h for h, (a, b) in enumerate(axes) if abs(v[a, 1] - 0.02) < 1e-12 and abs(v[b, 1] - 0.02) < 1e-12
        ]
        q = np.zeros(pat.n_hinges)
        q[on_line] = np.pi / 2
        return pat, q
    pat = origami.Pattern.from_fold(miura_ori(4, 4, fold_deg=60.0))
    return pat, pat.hinge_fold_angles


def run(
    name: str, seconds: float = 60.0, stiffness: float = 0.01, substeps: int | None = None
) -> dict[str, float]:
    """Fold toward q* for half the run, then release; the worst closure gap (m) and angle (rad)."""
    pat, q = sheet(name)
    h = pat.n_hinges
    sim = origami.Simulation(pat, initial_angles=np.zeros(h), substeps=substeps)
    sim.set_hinge_springs(stiffness=np.full(h, stiffness), rest=q)
    frames = round(seconds * 30)
    gap = angle = 0.0
    folded = 0.0
    for i in range(frames):
        if i == frames // 2:
            folded = float(np.abs(sim.hinge_angles() - q).max())
            sim.set_hinge_springs(rest=np.zeros(h))
        sim.step(1)
        err = sim.closure_errors()
        gap, angle = max(gap, float(err[:, 0].max())), max(angle, float(err[:, 1].max()))
    return {"gap_m": gap, "angle_rad": angle, "fold_error_rad": folded, "n_loops": len(sim.loop_hinges)}


if __name__ == "__main__":
    for name in SHEETS:
        r = run(name)
        print(
            f"{name}: {r['n_loops']} loop hinges; worst closure {r['gap_m'] * 1e3:.4f} mm, "
            f"{np.degrees(r['angle_rad']):.3f} deg; "
            f"at the release, {np.degrees(r['fold_error_rad']):.1f} deg from the folded state"
        )
