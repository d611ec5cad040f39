"""The actuated tetra4 closes to a tetrahedron in the physics world (paper Fig. 2, 8).

Run ``python examples/tetra_close.py``. The sheet starts flat; the three SMA hinges get the pattern's
fold angles (109.47 deg) as motor targets. Printed: the hinge angles and how far apart the three tips,
which meet in the ideal tetrahedron, end up.
"""

from __future__ import annotations

import numpy as np

import origami
from origami.simulate import fold_from_flat, meeting_gaps


def run(pattern: str = "tetra4", seconds: float = 5.0) -> dict[str, float]:
    """Fold `pattern` flat-to-target and return the final angles (deg) and the largest tip gap (m)."""
    pat = origami.load_pattern(pattern)
    sim = fold_from_flat(pat, seconds)
    return {"angles_deg": np.degrees(sim.hinge_angles()), "max_gap_m": float(meeting_gaps(sim, pat).max())}


if __name__ == "__main__":
    result = run()
    print("hinge angles (deg):", np.round(result["angles_deg"], 2))
    print(f"largest gap between tips that meet: {result['max_gap_m'] * 1e3:.2f} mm")
