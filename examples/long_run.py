"""A long simulated run with random fingertip pokes: energy stays bounded and the loops do not drift.

Run ``python examples/long_run.py [--minutes 10]``. sheet16 (gravity on, root tile anchored) is poked by a
fingertip at random places, from above or below, every 1-3 s; the last 20 s are left without pokes. Printed:
the largest total energy, the kinetic energy at the end, and the worst loop-closure error of the run.
"""

from __future__ import annotations

import argparse

import numpy as np

import origami


def run(minutes: float = 10.0, seed: int = 1, solver_iterations: int = 12) -> dict[str, float | np.ndarray]:
    """Poke sheet16 for `minutes` of simulated time; return per-frame energy (J) and worst loop gap (m),
    and summary figures."""
    rng = np.random.default_rng(seed)
    pat = origami.load_pattern("sheet16")
    # 12 solver iterations, not sheet16's default 2: at 2 a hard poke opens a loop by up to 25 mm for a
    # moment (docs/physics.md); at 12, 0.18-0.6 mm over six seeds.
    sim = origami.Simulation(pat, solver_iterations=solver_iterations)
    lo, hi = pat.vertices.min(axis=0), pat.vertices.max(axis=0)
    f = sim.add_fingertip([0.02, 0.02, 0.05], 0.004)
    frames = round(minutes * 60 * 30)
    quiet_from = frames - 20 * 30
    energy = np.empty(frames)
    gap = np.zeros(frames)
    worst_gap = worst_angle = 0.0
    next_poke, poke = 0, None
    for i in range(frames):
        if i >= next_poke and i < quiet_from:
            # A poke: 0.5 s down (or up) through a random point of the sheet's current height, then away.
            xy = lo[:2] + rng.random(2) * (hi[:2] - lo[:2])
            side = rng.choice([-1.0, 1.0])
            poke = (i, xy, side)
            next_poke = i + int(rng.integers(30, 90))
        if poke is not None:
            start, xy, side = poke
            k = i - start
            depth = 0.02 * side * (1 - abs(k - 7) / 7) if k < 15 else 0.0
            sim.move_fingertip(f, [*xy, 0.03 * side - depth * 2])
        sim.step(1)
        energy[i] = sim.energy()["total"]
        err = sim.closure_errors()
        if len(err):
            gap[i] = err[:, 0].max()
            worst_gap = max(worst_gap, float(err[:, 0].max()))
            worst_angle = max(worst_angle, float(err[:, 1].max()))
    return {
        "energy_j": energy,
        "gap_m": gap,
        "final_gap_m": float(gap[-1]),
        "final_angle_rad": float(sim.closure_errors()[:, 1].max()),
        "max_energy_j": float(energy.max()),
        "final_kinetic_j": float(sim.energy()["kinetic"]),
        "worst_gap_m": worst_gap,
        "worst_angle_rad": worst_angle,
    }


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    args = parser.parse_args()
    r = run(args.minutes)
    print(
        f"largest total energy {r['max_energy_j'] * 1e3:.3f} mJ; "
        f"kinetic at the end {r['final_kinetic_j']:.2e} J"
    )
    print(f"worst loop closure: {r['worst_gap_m'] * 1e3:.4f} mm, {np.degrees(r['worst_angle_rad']):.4f} deg")
    final_deg = np.degrees(r["final_angle_rad"])
    print(f"loop closure at the end: {r['final_gap_m'] * 1e3:.5f} mm, {final_deg:.5f} deg")
