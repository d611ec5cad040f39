"""The cube net folds to a closed box (paper Fig. 15 a-c).

Run ``python examples/cube_box.py``. The five SMA hinges of the flat cross-shaped net get 90 deg targets;
printed are the hinge angles and the widest gap left along the box's seams (edges that meet when closed).
"""

from __future__ import annotations

import numpy as np

import origami
from origami.simulate import fold_from_flat, meeting_gaps


def run(seconds: float = 6.0) -> dict[str, np.ndarray | float]:
    """Fold the cube net from flat; return the final angles (deg) and the largest seam gap (m)."""
    pat = origami.load_pattern("cube")
    sim = fold_from_flat(pat, seconds)
    return {"angles_deg": np.degrees(sim.hinge_angles()), "max_gap_m": float(meeting_gaps(sim, pat).max())}


if __name__ == "__main__":
    result = run()
    print("hinge angles (deg):", np.round(result["angles_deg"], 2))
    print(f"widest seam gap of the box: {result['max_gap_m'] * 1e3:.2f} mm")
