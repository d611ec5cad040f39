"""The physics world timed against MuJoCo on the same fold-and-release runs, in one run, with ratios.

Run as ``python benches/bench_physics.py [--models NAME ...] [--json PATH]``. Needs ``pip install
mujoco`` (the ``bench`` extra). The MuJoCo side, its scenario and its equal-drift search are
``benches/mujoco_peer.py``.

For each model (sheet16, dual_tetra, miura_16x16, miura_32x32) and with tile contacts on and off:

- ours: ``origami.Simulation`` with the joint formulation ``--joint-mode`` names (default ``auto``) at that
  formulation's default steps for the pattern (``JointMode::default_steps``: 1 substep x 4 solver
  iterations for projected joints, 2 x 2 for a multibody with loops, 2 x 8 for one without) or
  ``--steps S I``, started flat, every hinge spring set to 0.01 N m/rad toward the peer's consistent folded
  state q* for the first half of the run and toward flat for the second half (as
  ``mujoco_peer.run_fold_release``). Only ``step`` is timed. Loop drift is the worst over frames of
  ``closure_errors`` (the gap between a loop hinge's end points as its two tiles place them, the same
  measure as the peer's connect anchors); ``project_loops`` is off, so nothing hides the solver's error.
  The fold error is the largest hinge's distance from q* at the release: a setting that is fast but does
  not fold the sheet shows there.
- MuJoCo at its default build (8 substeps), and at the cheapest setting whose drift is no larger than ours
  (``equal_drift``), which is the comparison the issue asks for. When MuJoCo cannot reach our drift on the
  ladder, the row says so.
- A pattern without loops (dual_tetra) drifts by nothing in either engine, so there the equal error is the
  trajectory's (``mujoco_peer.equal_trajectory_error``): each engine's hinge angles, frame by frame,
  against its own converged run (ours at 16 x 64 steps, MuJoCo at 512 substeps), by the mean over frames
  and hinges; MuJoCo at the cheapest substep count whose error is no larger than ours.

Both builds give every hinge the peer's damping (1e-4 N m s/rad; ours through ``set_hinge_springs``).
Differences that remain: our loop hinges carry the 0.01 N m/rad spring too (MuJoCo's connect constraints
cannot), and where a pattern gives tile masses we use them (sheet16's 1850 kg/m^3 laminate, dual_tetra's
1.08 g tiles) where the peer uses 1900 kg/m^3. All runs are one process, one core, on a shared machine:
expect noise of tens of percent.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time
from typing import Any

import numpy as np

import origami

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import mujoco_peer

DURATION_S = {"sheet16": 10.0, "dual_tetra": 10.0, "miura_16x16": 2.0, "miura_32x32": 1.0}
STIFFNESS = 0.01


def ours(
    pattern: origami.Pattern,
    q_star: np.ndarray,
    *,
    duration_s: float,
    contacts: bool,
    joint_mode: str = "auto",
    steps: tuple[int, int] | None = None,
) -> dict[str, Any]:
    """Our fold-and-release run; returns rtf, ms_per_frame, drift_mm_max, fold_error_deg, joint_mode,
    error (or None), and angles (n_frames, H) rad after each frame."""
    h = pattern.n_hinges
    substeps, iterations = steps if steps else (None, None)
    sim = origami.Simulation(
        pattern,
        initial_angles=np.zeros(h),
        tile_contacts=contacts,
        joint_mode=joint_mode,
        substeps=substeps,
        solver_iterations=iterations,
    )
    sim.set_hinge_springs(
        stiffness=np.full(h, STIFFNESS), rest=q_star, damping=np.full(h, mujoco_peer.DAMPING_NMS_PER_RAD)
    )
    frames = round(duration_s * 30)
    wall, drift, error, fold = 0.0, 0.0, None, float("nan")
    angles = np.full((frames, h), np.nan)
    for i in range(frames):
        if i == frames // 2:
            fold = float(np.degrees(np.abs(sim.hinge_angles() - q_star).max()))
            sim.set_hinge_springs(rest=np.zeros(h))
        t0 = time.perf_counter()
        try:
            sim.step(1)
        except origami.PhysicsError as e:
            error = str(e)
            break
        wall += time.perf_counter() - t0
        angles[i] = sim.hinge_angles()
        e = sim.closure_errors()
        if len(e):
            drift = max(drift, float(e[:, 0].max()))
    done = i + 1 if error is None else i
    sim_s = done / 30
    return {
        "rtf": sim_s / wall if wall else float("nan"),
        "ms_per_frame": wall / max(done, 1) * 1e3,
        "drift_mm_max": drift * 1e3,
        "fold_error_deg": fold,
        "joint_mode": sim.joint_mode if error is None else "?",
        "error": error,
        "angles": angles,
    }


#: Our converged run for `mujoco_peer.equal_trajectory_error`: substeps x iterations.
REFERENCE_STEPS = (16, 64)


def best_rung(models: list[str], joint_mode: str, steps: tuple[int, int] | None) -> None:
    """Ours against MuJoCo's most accurate ladder rung only (the top of `LADDER_SUBSTEPS` with the last of
    `LADDER_VARIANTS`): for sheets where the ladder cannot reach our drift and climbing it all takes long."""
    n_sub = mujoco_peer.LADDER_SUBSTEPS[-1]
    label, tc_steps, solimp = mujoco_peer.LADDER_VARIANTS[-1]
    dt = mujoco_peer.FRAME_S / n_sub
    print(f"MuJoCo at {n_sub} substeps, {label}")
    for name in models:
        pattern, q_star = mujoco_peer.fold_targets(name)
        for contacts in (True, False):
            mine = ours(
                pattern,
                q_star,
                duration_s=DURATION_S[name],
                contacts=contacts,
                joint_mode=joint_mode,
                steps=steps,
            )
            mj = mujoco_peer.run_fold_release(
                pattern,
                q_star,
                duration_s=DURATION_S[name],
                contacts=contacts,
                substeps=n_sub,
                eq_solref=None if tc_steps is None else (tc_steps * dt, 1.0),
                eq_solimp=solimp,
            )
            print(
                f"{name:12s} {'on' if contacts else 'off':8s} | ours {mine['rtf']:.3g}x, "
                f"{mine['drift_mm_max']:.4f} mm, fold {mine['fold_error_deg']:.1f} deg "
                f"({mine['joint_mode']}) | "
                f"MuJoCo {mj['rtf']:.3g}x, "
                f"{mj['drift_mm_max']:.3f} mm{' (unstable)' if mj.get('unstable') else ''} | "
                f"{mine['rtf'] / mj['rtf']:.1f}x",
                flush=True,
            )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", nargs="*", default=list(DURATION_S))
    parser.add_argument("--json", type=pathlib.Path)
    parser.add_argument(
        "--best-rung", action="store_true", help="time MuJoCo at its most accurate ladder rung only"
    )
    parser.add_argument(
        "--joint-mode", default="auto", help="our joint formulation (auto, multibody, impulse, projected)"
    )
    parser.add_argument(
        "--steps", nargs=2, type=int, metavar=("SUBSTEPS", "ITERATIONS"), help="our steps per frame"
    )
    args = parser.parse_args(argv)
    steps = tuple(args.steps) if args.steps else None
    if args.best_rung:
        print(f"{mujoco_peer.machine()}")
        best_rung(args.models, args.joint_mode, steps)
        return 0
    rows = []
    print(f"{mujoco_peer.machine()}")
    header = (
        f"{'model':12s} {'contacts':8s} | {'ours RTF':>9s} {'drift mm':>9s} {'fold deg':>8s} {'mode':9s} | "
        f"{'MJ default RTF':>14s} {'drift mm':>9s} | {'MJ equal-error RTF':>18s} {'setting':>22s} | ratio"
    )
    print(header)
    for name in args.models:
        pattern, q_star = mujoco_peer.fold_targets(name)
        duration = DURATION_S[name]
        for contacts in (True, False):
            mine = ours(
                pattern,
                q_star,
                duration_s=duration,
                contacts=contacts,
                joint_mode=args.joint_mode,
                steps=steps,
            )
            mj = mujoco_peer.run_fold_release(pattern, q_star, duration_s=duration, contacts=contacts)
            trajectory = None
            if origami.Kinematics(pattern).loop_hinges.size == 0:
                ref = ours(
                    pattern,
                    q_star,
                    duration_s=duration,
                    contacts=contacts,
                    joint_mode=args.joint_mode,
                    steps=REFERENCE_STEPS,
                )
                mean, worst = mujoco_peer.trajectory_error_deg(mine["angles"], ref["angles"])
                trajectory = {"error_mean_deg": mean, "error_worst_deg": worst}
                eq = mujoco_peer.equal_trajectory_error(
                    pattern, q_star, mean, duration_s=duration, contacts=contacts
                )
            else:
                target = max(mine["drift_mm_max"], 0.01)
                eq = mujoco_peer.equal_drift(pattern, q_star, target, duration_s=duration, contacts=contacts)
            best = eq["best"]
            ratio = mine["rtf"] / best["rtf"] if best else float("nan")
            if best and trajectory:
                setting = f"{best['substeps']} substeps (angles)"
                print(
                    f"  trajectory error, mean / worst deg: ours {trajectory['error_mean_deg']:.4f} / "
                    f"{trajectory['error_worst_deg']:.2f}, MuJoCo at {best['substeps']} substeps "
                    f"{best['error_mean_deg']:.4f} / {best['error_worst_deg']:.2f}",
                    flush=True,
                )
            elif best:
                setting = f"{best['substeps']} substeps, solref {best['solver']['eq_solref']}"
            else:
                setting = "not reached"
            mj_flag = " (unstable)" if mj.get("unstable") else ""
            print(
                f"{name:12s} {'on' if contacts else 'off':8s} | "
                f"{mine['rtf']:9.2f} {mine['drift_mm_max']:9.3f} {mine['fold_error_deg']:8.1f} "
                f"{mine['joint_mode']:9s} | {mj['rtf']:14.2f} {mj['drift_mm_max']:9.2f}{mj_flag} | "
                f"{(best['rtf'] if best else float('nan')):18.3f} {setting[:22]:>22s} | {ratio:.1f}x",
                flush=True,
            )
            rows.append(
                {
                    "model": name,
                    "contacts": contacts,
                    "duration_s": duration,
                    "ours": {k: v for k, v in mine.items() if k != "angles"},
                    "ours_trajectory": trajectory,
                    "mujoco_default": {k: mj[k] for k in ("rtf", "ms_per_frame", "drift_mm_max", "unstable")},
                    "mujoco_equal_error": (
                        {
                            k: best[k]
                            for k in (
                                "rtf",
                                "ms_per_frame",
                                "drift_mm_max",
                                "substeps",
                                "solver",
                                "error_mean_deg",
                            )
                            if k in best
                        }
                        if best
                        else None
                    ),
                    "ratio": ratio,
                }
            )
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2, default=str))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
