"""The dual module (paper Fig. 14) folds its two tetrahedra one after the other.

Run ``python examples/dual_module.py``. Module 1 (hinges 0-2) gets its targets first; once it has settled,
module 2 (hinges 3-5) gets its own. The sheet lies on a table (a ground plane). Printed: each
phase's angles and the tip gaps of both modules.
"""

from __future__ import annotations

import numpy as np

import origami
from origami.simulate import meeting_gaps, meeting_pairs


def run(seconds_per_module: float = 5.0) -> dict[str, object]:
    """Fold module 1, then module 2; return the angles (deg) after each phase and the tip gaps (m)."""
    pat = origami.load_pattern("dual_tetra")
    # On a table: the ground plane carries module 2 while it waits, as in the paper's experiment.
    sim = origami.Simulation(pat, initial_angles=np.zeros(pat.n_hinges), ground_z_m=-0.00076)
    target = pat.hinge_fold_angles
    pairs = meeting_pairs(pat)
    frames = round(seconds_per_module * 30)
    first = np.full(pat.n_hinges, np.nan)
    first[:3] = target[:3]
    sim.set_hinge_targets(first)
    sim.step(frames)
    after_first = np.degrees(sim.hinge_angles())
    gaps_first = meeting_gaps(sim, pat, pairs)
    second = np.full(pat.n_hinges, np.nan)
    second[3:6] = target[3:6]
    sim.set_hinge_targets(second)
    sim.step(frames)
    return {
        "after_first_deg": after_first,
        "after_second_deg": np.degrees(sim.hinge_angles()),
        "pairs": pairs,
        "gaps_after_first_m": gaps_first,
        "gaps_after_second_m": meeting_gaps(sim, pat, pairs),
    }


if __name__ == "__main__":
    r = run()
    print("after module 1 (deg):", np.round(r["after_first_deg"], 1))
    print("after module 2 (deg):", np.round(r["after_second_deg"], 1))
    print("tip gaps after module 2 (mm):", np.round(np.asarray(r["gaps_after_second_m"]) * 1e3, 2))
