"""Kapton spring hinges and the paper's stop-on-release drag (paper Fig. 5, Table 1).

Run ``python examples/spring_release.py``. Part 1: dual_tetra's spring hinge (6) is released at 90 deg and
returns to its rest angle. Part 2: a fingertip flicks a free tile of a Miura sheet and leaves; with
``stop_on_release`` the sheet comes to rest soon after the contact ends.
"""

from __future__ import annotations

import numpy as np

import origami
from origami.generate import miura_ori


def spring_return(seconds: float = 10.0) -> np.ndarray:
    """Hinge 6's angle (deg) each frame after release at 90 deg, gravity off."""
    pat = origami.load_pattern("dual_tetra")
    start = np.zeros(pat.n_hinges)
    start[6] = np.pi / 2
    sim = origami.Simulation(pat, initial_angles=start, gravity=[0, 0, 0])
    _, angles = sim.run(round(seconds * 30))
    return np.degrees(angles[:, 6])


def flick_and_stop(stop_on_release: bool, seconds: float = 2.0) -> dict[str, np.ndarray]:
    """A fingertip sweeps up through the far corner tile of a free 2x2 Miura sheet, then leaves.

    Returns per frame: time (s), the largest hinge speed (rad/s), and whether the fingertip touched a tile.
    """
    pat = origami.Pattern.from_fold(miura_ori(2, 2, fold_deg=0.0))
    sim = origami.Simulation(
        pat, gravity=[0, 0, 0], stop_on_release=stop_on_release, initial_angles=np.zeros(pat.n_hinges)
    )
    corner = pat.vertices[pat.faces[3]].mean(axis=0)
    f = sim.add_fingertip(corner + np.array([0.0, 0.0, -0.006]), 0.003)
    times, speeds, touching = [], [], []
    for i in range(round(seconds * 30)):
        # Up through the tile for 4 frames (pushing it), then away sideways.
        lift = min(i, 4) * 0.003
        away = max(0, i - 4) * 0.01
        sim.move_fingertip(f, corner + np.array([away, 0.0, -0.006 + lift]))
        sim.step(1)
        times.append(sim.time)
        speeds.append(np.abs(sim.hinge_velocities()).max())
        touching.append(len(sim.fingertip_contacts(f)["tile"]) > 0)
    return {"time_s": np.array(times), "max_speed": np.array(speeds), "touching": np.array(touching)}


def rest_time(run: dict[str, np.ndarray], speed: float = 0.05) -> float:
    """Seconds from the last fingertip contact until every hinge stays slower than `speed` rad/s."""
    last_touch = int(np.flatnonzero(run["touching"]).max())
    moving = np.flatnonzero(run["max_speed"] > speed)
    settled = max(int(moving.max()) + 1, last_touch) if len(moving) else last_touch
    return float(run["time_s"][min(settled, len(run["time_s"]) - 1)] - run["time_s"][last_touch])


if __name__ == "__main__":
    a = spring_return()
    print(f"spring hinge: 90 deg -> {a[-1]:.2f} deg after 10 s (min {a.min():.1f}, max {a.max():.1f})")
    for stop in (False, True):
        r = flick_and_stop(stop)
        print(f"stop_on_release={stop}: at rest {rest_time(r):.2f} s after the last contact")
