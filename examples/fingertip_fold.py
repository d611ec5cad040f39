"""A virtual fingertip folds a corner of sheet16 up to 90 deg (paper Fig. 6).

Run ``python examples/fingertip_fold.py``. The fingertip starts under corner tile 8 and follows a scripted
arc about the corner's fold line (hinges 8 and 9, through vertices 1, 2 and 3), pressing 0.5 mm into the
tile, then holds for a second. Gravity is off, as for a sheet held in the air. Checked every frame: no two
tiles that share no hinge interpenetrate, and the fingertip stays on its side of the tile it pushes.
"""

from __future__ import annotations

from typing import Any

import numpy as np

import origami

RADIUS_M = 0.004


def run(
    final_deg: float = 95.0, frames: int = 90, hold_frames: int = 30, **settings: Any
) -> dict[str, np.ndarray]:
    """Fold the corner; per frame return the angles (deg), the deepest tile-tile penetration (m), and the
    fingertip centre's signed distance from tile 8's mid-plane (m, negative = the side it pushes from).
    ``settings`` go to `origami.Simulation` (e.g. ``joint_mode``; ``auto`` gives sheet16 a multibody)."""
    pat = origami.load_pattern("sheet16")
    sim = origami.Simulation(pat, gravity=[0, 0, 0], **settings)
    v = pat.vertices
    mid = v[2]  # the fold line runs through vertices 1, 2 and 3
    u = (v[9] - mid) / np.linalg.norm(v[9] - mid)  # from the fold line toward the corner
    along = (v[1] - v[3]) / np.linalg.norm(v[1] - v[3])
    z = np.array([0.0, 0.0, 1.0])
    half_thickness = 0.00075

    def tip(phi: float, press_m: float) -> np.ndarray:
        normal = -u * np.sin(phi) + z * np.cos(phi)
        on_tile = mid + along * 0.004 + u * 0.009 * np.cos(phi) + z * 0.009 * np.sin(phi)
        return on_tile - normal * (RADIUS_M + half_thickness - press_m)

    f = sim.add_fingertip(tip(np.radians(-10.0), -0.002), RADIUS_M)
    angles, penetration, side = [], [], []
    for i in range(frames + hold_frames):
        phi = np.radians(-10.0 + (final_deg + 10.0) * min(i, frames) / frames)
        sim.move_fingertip(f, tip(phi, 0.0005))
        sim.step(1)
        angles.append(np.degrees(sim.hinge_angles()))
        penetration.append(sim.max_tile_penetration())
        pose = sim.tile_poses()[8]
        normal = pose[:3, :3] @ z
        side.append(float((sim.fingertip_position(f) - pose[:3, 3] - pose[:3, :3] @ mid) @ normal))
    return {"angles_deg": np.array(angles), "penetration_m": np.array(penetration), "side_m": np.array(side)}


if __name__ == "__main__":
    r = run()
    a = r["angles_deg"][-1]
    print(
        f"corner hinges 8, 9: {a[8]:.1f}, {a[9]:.1f} deg; "
        f"largest other hinge {np.abs(np.delete(a, [8, 9])).max():.2f} deg"
    )
    print(f"deepest tile-tile penetration: {r['penetration_m'].max() * 1e3:.3f} mm")
    print(f"fingertip centre to tile 8 mid-plane: {r['side_m'].max() * 1e3:.2f} mm at most (negative: below)")
