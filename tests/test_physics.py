"""The physics world (issue: physics-based virtual robot): each demo of examples/ run and checked, plus the
API's errors, determinism and state read-outs."""

from __future__ import annotations

import importlib.util
import pathlib
import sys
from types import ModuleType

import numpy as np
import pytest

import origami
from origami.generate import miura_ori
from origami.simulate import meeting_gaps, meeting_pairs, vertex_positions

EXAMPLES = pathlib.Path(__file__).resolve().parent.parent / "examples"


def example(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def test_initial_state_matches_kinematics() -> None:
    pat = origami.load_pattern("tetra4")
    sim = origami.Simulation(pat)
    np.testing.assert_allclose(sim.hinge_angles(), pat.hinge_fold_angles, atol=1e-12)
    np.testing.assert_allclose(
        sim.tile_poses(), origami.Kinematics(pat).tile_poses(pat.hinge_fold_angles), atol=1e-9
    )
    assert sim.time == 0.0 and sim.frame == 0
    sim.step(3)
    assert sim.frame == 3 and sim.time == pytest.approx(0.1)


def test_spring_hinge_returns_to_rest_and_stays() -> None:
    angles = example("spring_release").spring_return(seconds=10.0)
    assert angles[0] > 80.0
    assert np.abs(angles[-60:]).max() < 1.0  # the last 2 s within 1 deg of rest


@pytest.mark.parametrize("joint_mode", ["multibody", "impulse", "projected"])
@pytest.mark.parametrize("tile_contacts", [True, False])
def test_hinge_damping_slows_a_spring_in_every_joint_mode(joint_mode: str, tile_contacts: bool) -> None:
    # Springs fold tetra4 toward 1 rad. Damping of 1e-3 N m s/rad makes them overdamped with a time
    # constant c / k of 1 s, so after 0.1 s the hinges have gone a small part of the way; with no damping,
    # well past half of it. (Without tile contacts the multibody steps as a tree, with its own damping.)
    pat = origami.load_pattern("tetra4")
    h = pat.n_hinges

    def after(damping: float) -> np.ndarray:
        sim = origami.Simulation(
            pat,
            initial_angles=np.zeros(h),
            gravity=[0, 0, 0],
            joint_mode=joint_mode,
            tile_contacts=tile_contacts,
        )
        sim.set_hinge_springs(stiffness=np.full(h, 1e-3), rest=np.ones(h), damping=np.full(h, damping))
        sim.step(3)
        return sim.hinge_angles()

    assert after(0.0).min() > 0.5
    assert after(1e-3).max() < 0.2


def test_bad_hinge_damping_is_named() -> None:
    sim = origami.Simulation(origami.load_pattern("tetra4"))
    with pytest.raises(ValueError, match="damping"):
        sim.set_hinge_springs(damping=[1e-4, -1.0, 0.0])
    with pytest.raises(ValueError, match="expected 3"):
        sim.set_hinge_springs(damping=[1e-4])


def test_stop_on_release_brings_the_sheet_to_rest_within_half_a_second() -> None:
    demo = example("spring_release")
    with_drag = demo.rest_time(demo.flick_and_stop(True))
    without = demo.rest_time(demo.flick_and_stop(False))
    assert with_drag < 0.5
    assert with_drag < without


def test_fingertip_folds_the_corner_pair_without_passing_through() -> None:
    r = example("fingertip_fold").run()
    final = r["angles_deg"][-1]
    assert final[8] == pytest.approx(90.0, abs=5.0) and final[9] == pytest.approx(90.0, abs=5.0)
    assert np.abs(np.delete(final, [8, 9])).max() < 1.0
    assert r["penetration_m"].max() < 0.2e-3
    # The fingertip centre never reaches the tile it pushes from below.
    assert r["side_m"].max() < -0.002


@pytest.mark.parametrize("steps", [(None, None), (2, 4), (8, 8)])
def test_projected_joints_fold_the_corner_pair_where_the_fingertip_takes_it(
    steps: tuple[int | None, int | None],
) -> None:
    # The same demo with the hinges projected: the projection holds the fingertip's contact, so the
    # corner follows the fingertip (its arc ends at 95 deg, pressed 0.5 mm into the tile 9 mm from the
    # fold line: 95 + atan(0.5 / 9) = 98.2 deg) and the springs' reaction goes into the whole sheet. Without
    # the hold the fingertip passed through tile 8 at 1 x 4 and 2 x 4, and other hinges swung to 63 deg.
    substeps, iterations = steps
    r = example("fingertip_fold").run(joint_mode="projected", substeps=substeps, solver_iterations=iterations)
    final = r["angles_deg"][-1]
    expected = 95.0 + np.degrees(np.arctan(0.5 / 9.0))
    assert final[8] == pytest.approx(expected, abs=1.0) and final[9] == pytest.approx(expected, abs=1.0)
    assert np.abs(np.delete(r["angles_deg"], [8, 9], axis=1)).max() < 1.0  # at every frame
    assert r["penetration_m"].max() < 0.2e-3
    assert r["side_m"].max() < -0.002


def test_actuated_tetrahedron_closes_with_tips_within_1_mm() -> None:
    r = example("tetra_close").run()
    assert r["max_gap_m"] < 1e-3
    np.testing.assert_allclose(r["angles_deg"], 109.47, atol=2.0)


def test_a_closed_seam_stops_a_flap_folding_into_the_tetrahedron() -> None:
    # The closed tetrahedron, then flap 0 pushed on by 2e-3 N m, about its SMA's full torque there. Its
    # seams with the other two flaps are a rigid stop: it gains only what the two motors holding them
    # yield (2e-3 / 0.05 N m/rad, about 2.3 deg), where a uniform inset let it fold 11 deg into the solid.
    tet = 1.9106
    sim = origami.Simulation(origami.load_pattern("tetra4"), frame_dt_s=1 / 200, substeps=2)
    sim.set_hinge_targets([tet, tet, tet])
    sim.step(400)
    closed = sim.hinge_angles()
    sim.set_hinge_targets([np.nan, tet, tet])
    sim.set_hinge_torques([2e-3, np.nan, np.nan])
    sim.step(400)
    pushed = sim.hinge_angles()
    assert np.degrees(pushed[0] - closed[0]) < 3.5
    assert np.degrees(closed[1:] - pushed[1:]).max() < 2.0  # it pushes its neighbours open, a little
    assert sim.max_tile_penetration() < 0.2e-3


def test_cube_net_folds_to_a_closed_box() -> None:
    pairs = meeting_pairs(origami.load_pattern("cube"))
    assert len(pairs) >= 7  # the seams of the box
    r = example("cube_box").run()
    assert r["max_gap_m"] < 1e-3
    np.testing.assert_allclose(r["angles_deg"], 90.0, atol=2.0)


def test_dual_module_folds_one_module_then_the_other() -> None:
    r = example("dual_module").run()
    first, second = r["after_first_deg"], r["after_second_deg"]
    np.testing.assert_allclose(first[:3], 109.47, atol=2.0)
    assert np.abs(first[3:6]).max() < 2.0  # module 2 waits
    np.testing.assert_allclose(second[:6], 109.47, atol=2.0)
    assert r["gaps_after_second_m"].max() < 1e-3


def test_ten_minute_poked_run_keeps_energy_bounded_and_loops_closed() -> None:
    r = example("long_run").run(minutes=10.0)
    assert np.isfinite(r["energy_j"]).all()
    assert r["max_energy_j"] < 0.01  # the pokes put in about a millijoule, never a blow-up
    assert r["final_kinetic_j"] < 1e-6  # at rest after the quiet 20 s
    # No drift: the loops are closed at the end, and as closed in the last quiet seconds as at the start.
    assert r["final_gap_m"] < 0.01e-3 and np.degrees(r["final_angle_rad"]) < 0.05
    assert r["gap_m"][-300:].max() < 0.01e-3
    # A hard poke may open a loop joint briefly, never break it.
    assert r["worst_gap_m"] < 3e-3


def test_same_inputs_give_bit_identical_runs() -> None:
    def once() -> tuple[np.ndarray, np.ndarray]:
        sim = origami.Simulation(origami.load_pattern("sheet16"))
        f = sim.add_fingertip([0.035, 0.035, 0.01], 0.004)
        for i in range(40):
            sim.move_fingertip(f, [0.035, 0.035, 0.01 - 0.0005 * i])
            sim.step(1)
        return sim.hinge_angles(), sim.tile_poses()

    (a1, p1), (a2, p2) = once(), once()
    assert a1.tobytes() == a2.tobytes() and p1.tobytes() == p2.tobytes()


def test_run_returns_the_trajectory_of_step() -> None:
    pat = origami.load_pattern("sheet16")
    a, b = origami.Simulation(pat), origami.Simulation(pat)
    times, angles = a.run(20)
    assert times.shape == (20,) and angles.shape == (20, pat.n_hinges)
    b.step(20)
    assert angles[-1].tobytes() == b.hinge_angles().tobytes()
    np.testing.assert_allclose(times, np.arange(1, 21) / 30)


def test_fingertip_contacts_report_the_pushed_tile() -> None:
    pat = origami.load_pattern("sheet16")
    sim = origami.Simulation(pat, gravity=[0, 0, 0])
    centre = pat.vertices[pat.faces[8]].mean(axis=0)
    f = sim.add_fingertip(centre - [0, 0, 0.006], 0.004)
    sim.move_fingertip(f, centre + np.array([0, 0, 0.001]))
    sim.step(2)
    c = sim.fingertip_contacts(f)
    assert 8 in c["tile"].tolist()
    assert c["force"].shape == (len(c["tile"]), 3) and (c["force"][:, 2] > 0).any()


def test_energy_is_reported_and_never_grows_in_a_passive_world() -> None:
    pat = origami.load_pattern("dual_tetra")
    start = np.zeros(pat.n_hinges)
    start[6] = 0.5
    sim = origami.Simulation(pat, initial_angles=start, gravity=[0, 0, 0])
    e0 = sim.energy()
    assert set(e0) == {"kinetic", "gravity", "spring", "total"}
    assert e0["kinetic"] == 0.0 and e0["spring"] == pytest.approx(0.5 * 1e-4 * 0.25)  # hinge 6: k = 1e-4
    totals = []
    for _ in range(60):
        sim.step(1)
        totals.append(sim.energy()["total"])
    # Hinge damping and drag only take energy out; nothing puts it in.
    assert max(totals) <= e0["total"] * (1 + 1e-6)
    assert np.all(np.diff(totals) <= 1e-12)
    assert sim.energy()["kinetic"] > 0.0


def test_divergence_raises_and_poisons_the_world() -> None:
    sim = origami.Simulation(origami.load_pattern("sheet16"), gravity=[0, 0, -1e6])
    with pytest.raises(origami.PhysicsError, match=r"diverged at t = .* tile \d+"):
        sim.step(5)
    with pytest.raises(RuntimeError, match="diverged earlier"):
        sim.step(1)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"substeps": 0}, "substeps"),
        ({"frame_dt_s": -1.0}, "frame_dt_s"),
        ({"anchors": [99]}, "tile 99"),
        ({"joint_mode": "spaghetti"}, "joint_mode"),
        ({"seam_angle_rad": 0.0}, "seam_angle_rad"),
        ({"gravity": [0, 0]}, "gravity has 2 values"),
        ({"initial_angles": [0.0]}, "initial_angles has 1 values, expected 3"),
        ({"initial_angles": [0.0, np.nan, 0.0]}, "initial angle of hinge 1"),
    ],
)
def test_bad_settings_name_what_is_wrong(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        origami.Simulation(origami.load_pattern("tetra4"), **kwargs)  # type: ignore[arg-type]


def test_bad_commands_name_what_is_wrong() -> None:
    pat = origami.load_pattern("dual_tetra")
    sim = origami.Simulation(pat)
    with pytest.raises(ValueError, match="expected 7"):
        sim.set_hinge_targets([0.0])
    with pytest.raises(ValueError, match="hinge 6"):
        sim.set_hinge_targets([np.nan] * 6 + [0.1])  # hinge 6 is a passive spring
    with pytest.raises(ValueError, match="fingertip 3 does not exist"):
        sim.move_fingertip(3, [0, 0, 0])
    with pytest.raises(ValueError, match="radius"):
        sim.add_fingertip([0, 0, 0], -1.0)


def test_joint_modes_agree_on_a_quiet_fold() -> None:
    pat = origami.load_pattern("tetra4")
    final = []
    for mode in ("multibody", "impulse", "projected"):
        # The same steps for all three (projected joints would default to 1 x 4).
        sim = origami.Simulation(
            pat, joint_mode=mode, initial_angles=np.zeros(3), substeps=8, solver_iterations=8
        )
        assert sim.joint_mode == mode
        sim.set_hinge_targets(pat.hinge_fold_angles)
        sim.step(90)
        final.append(sim.hinge_angles())
    np.testing.assert_allclose(final[0], final[1], atol=np.radians(1.0))
    np.testing.assert_allclose(final[0], final[2], atol=np.radians(1.0))
    assert origami.Simulation(pat).joint_mode == "multibody"


def test_meeting_gaps_are_zero_for_the_ideal_state() -> None:
    pat = origami.load_pattern("tetra4")
    sim = origami.Simulation(pat, gravity=[0, 0, 0], tile_contacts=False)
    assert len(meeting_pairs(pat)) == 3
    assert meeting_gaps(sim, pat).max() < 1e-9


@pytest.mark.parametrize("name", ["sheet16", "miura_4x4"])
def test_loops_stay_closed_through_a_60_s_fold_and_release(name: str) -> None:
    r = example("fold_release").run(name, seconds=60.0)
    assert r["n_loops"] > 0
    assert np.degrees(r["fold_error_rad"]) < 2.0  # the springs really folded the sheet
    assert r["gap_m"] < 0.1e-3
    assert np.degrees(r["angle_rad"]) < 0.5


def test_projected_joints_hold_a_hanging_256_tile_miura_closed() -> None:
    # The large-sheet case at the default settings (projected joints at 1 substep x 4 iterations, plain
    # impulse joints at 8 x 8): a 16 x 16 Miura sheet hangs from its anchored root tile under gravity
    # while 0.01 N m/rad springs fold it toward a 60 deg Miura state. Plain impulse joints let the hinges
    # at the anchor, which carry the whole sheet, open by millimetres.
    flat = origami.Pattern.from_fold(miura_ori(16, 16, fold_deg=0.0))
    target = origami.Pattern.from_fold(miura_ori(16, 16, fold_deg=60.0)).hinge_fold_angles
    h = flat.n_hinges
    assert origami.Simulation(flat).joint_mode == "projected"
    result = {}
    for mode in ("impulse", "projected"):
        sim = origami.Simulation(flat, joint_mode=mode, initial_angles=np.zeros(h))
        sim.set_hinge_springs(stiffness=np.full(h, 0.01), rest=target)
        gap = 0.0
        for _ in range(30):
            sim.step(1)
            gap = max(gap, float(sim.closure_errors()[:, 0].max()))
        fold_error = np.degrees(np.abs(sim.hinge_angles() - target).max())
        result[mode] = (gap, np.degrees(sim.closure_errors()[:, 1].max()), fold_error)
    assert result["impulse"][0] > 1e-3
    gap, angle_deg, fold_error_deg = result["projected"]
    assert gap < 0.1e-3 and angle_deg < 0.5
    assert fold_error_deg < 2.0  # the springs really folded it in the second


def test_a_1024_tile_miura_folds_and_releases_with_its_loops_closed() -> None:
    # The large-sheet target, its accuracy half: the fold-and-release of benches/bench_physics.py
    # (springs to the 60 deg Miura state for 0.5 s, then to flat). At the release rapier's step leaves
    # millimetres of gap, which the projection must close within the frame, with rapier's hinge rows off
    # since nothing touches the sheet.
    pat = origami.Pattern.from_fold(miura_ori(32, 32, fold_deg=60.0))
    target = pat.hinge_fold_angles
    h = pat.n_hinges
    sim = origami.Simulation(pat, initial_angles=np.zeros(h))
    assert pat.n_tiles == 1024 and sim.joint_mode == "projected"
    sim.set_hinge_springs(stiffness=np.full(h, 0.01), rest=target)
    gap = fold_error_deg = 0.0
    for i in range(30):
        if i == 15:
            fold_error_deg = float(np.degrees(np.abs(sim.hinge_angles() - target).max()))
            sim.set_hinge_springs(rest=np.zeros(h))
        sim.step(1)
        gap = max(gap, float(sim.closure_errors()[:, 0].max()))
    assert gap < 0.1e-3
    assert fold_error_deg < 1.0  # folded within half a second
    assert np.degrees(np.abs(sim.hinge_angles()).max()) < np.degrees(np.abs(target).max())  # released


def test_auto_projects_the_joints_of_sheets_over_64_tiles() -> None:
    # Up to 64 tiles `auto` keeps the multibody; above, its dense loop closure falls below real time, and
    # projected joints fold a 96-tile sheet hanging from its root tile with the loops closed.
    assert origami.Simulation(origami.load_pattern("miura_8x8")).joint_mode == "multibody"
    flat = origami.Pattern.from_fold(miura_ori(8, 12, fold_deg=0.0))
    target = origami.Pattern.from_fold(miura_ori(8, 12, fold_deg=60.0)).hinge_fold_angles
    h = flat.n_hinges
    sim = origami.Simulation(flat, initial_angles=np.zeros(h))
    assert flat.n_tiles == 96 and sim.joint_mode == "projected"
    sim.set_hinge_springs(stiffness=np.full(h, 0.01), rest=target)
    gap = 0.0
    for _ in range(30):
        sim.step(1)
        gap = max(gap, float(sim.closure_errors()[:, 0].max()))
    assert gap < 0.1e-3
    assert np.degrees(np.abs(sim.hinge_angles() - target).max()) < 2.0


@pytest.mark.parametrize("sector_deg", [60.0, 89.9])
def test_projected_joints_hold_a_hanging_near_square_grid(sector_deg: float) -> None:
    # At 89.9 deg sectors a 12 x 12 Miura is a square grid: straight crease lines cross at every flat
    # vertex, a bifurcation that the first projected joints stepped through with tiles flipped over and
    # hinges open by 12-33 mm. It hangs from its anchored corner under gravity, springs pulling it flat.
    flat = origami.Pattern.from_fold(miura_ori(12, 12, sector_deg=sector_deg, fold_deg=0.0))
    h = flat.n_hinges
    sim = origami.Simulation(flat, initial_angles=np.zeros(h))
    assert sim.joint_mode == "projected"
    sim.set_hinge_springs(stiffness=np.full(h, 0.01), rest=np.zeros(h))
    gap = 0.0
    for _ in range(60):
        sim.step(1)
        gap = max(gap, float(sim.closure_errors()[:, 0].max()))
    assert gap < 0.1e-3
    assert np.degrees(np.abs(sim.hinge_angles()).max()) < 20.0  # it sags; no tile flipped over


def test_a_projected_spring_balances_gravity_where_the_multibody_does() -> None:
    # A 3 cm tile on a 0.01 N m/rad hinge, hanging from an anchored tile under gravity. The projection
    # applies the spring and gravity inside its implicit solve, so the sag does not depend on the step:
    # with rapier's joint motor carrying the spring it hung 4.8 deg at 2 substeps instead of 2.2.
    side = 0.03
    fold = {
        "file_spec": 1.1,
        "vertices_coords": [[0, 0], [side, 0], [2 * side, 0], [2 * side, side], [side, side], [0, side]],
        "edges_vertices": [[0, 1], [1, 2], [2, 3], [3, 4], [4, 5], [5, 0], [1, 4]],
        "edges_assignment": ["B", "B", "B", "B", "B", "B", "V"],
        "faces_vertices": [[0, 1, 4, 5], [1, 2, 3, 4]],
    }
    pat = origami.Pattern.from_fold(fold)
    sag = {}
    for mode, steps in [("multibody", 8), ("projected", 2), ("projected", 1)]:
        sim = origami.Simulation(pat, joint_mode=mode, substeps=steps, solver_iterations=steps)
        sim.set_hinge_springs(stiffness=[0.01], rest=[0.0])
        sim.step(90)
        assert abs(sim.hinge_velocities()[0]) < np.radians(0.1)  # at rest
        sag[(mode, steps)] = float(np.degrees(sim.hinge_angles()[0]))
    for key, deg in sag.items():
        assert deg == pytest.approx(sag[("multibody", 8)], abs=0.01), key
    # And near the static balance m g l cos(theta) = k theta of a full 3 cm square (the collider's 1.5 mm
    # inset at the hinge and knife-edged free edges move the mass a little).
    mass, lever, theta = side * side * 1.5e-3 * 1900.0, side / 2, 0.0
    for _ in range(50):
        theta = -mass * 9.81 * lever * np.cos(theta) / 0.01
    assert sag[("multibody", 8)] == pytest.approx(np.degrees(theta), rel=0.05)


def test_a_fingertip_lifts_a_corner_of_a_144_tile_sheet_without_tearing_it() -> None:
    # No gravity: the fingertip alone folds the sheet, pushing its far corner tile 4 cm up from below.
    pat = origami.Pattern.from_fold(miura_ori(12, 12, fold_deg=0.0))
    corner = pat.vertices[int(np.argmax(np.linalg.norm(pat.vertices[:, :2], axis=1)))]
    inward = corner / np.linalg.norm(corner)
    sim = origami.Simulation(pat, initial_angles=np.zeros(pat.n_hinges), gravity=[0, 0, 0])
    assert sim.joint_mode == "projected"
    tip = sim.add_fingertip(corner - 0.004 * inward + [0, 0, -0.01], 0.004)
    gap = penetration = 0.0
    for i in range(60):
        sim.move_fingertip(tip, corner - 0.004 * inward + [0, 0, -0.01 + 0.04 * min(1.0, i / 45)])
        sim.step(1)
        gap = max(gap, float(sim.closure_errors()[:, 0].max()))
        penetration = max(penetration, sim.max_tile_penetration())
    assert sim.fingertip_position(tip)[2] == pytest.approx(0.03, abs=1e-3)
    assert np.degrees(np.abs(sim.hinge_angles()).max()) > 30.0  # it folded the corner up
    assert gap < 0.1e-3 and penetration < 0.2e-3


def test_a_poked_144_tile_sheet_keeps_its_hinges_closed() -> None:
    # 30 s of random pokes from above and below (the long run's), on a Miura sheet with Kapton-like 1e-4
    # N m/rad springs hanging from its root tile: projected joints, at their defaults. With 3 position
    # steps a substep at most, its hinges opened by up to 0.52 mm; the steps that still converge close them.
    pat = origami.Pattern.from_fold(miura_ori(12, 12, fold_deg=0.0))
    sim = origami.Simulation(pat)
    assert sim.joint_mode == "projected"
    sim.set_hinge_springs(stiffness=np.full(pat.n_hinges, 1e-4), rest=np.zeros(pat.n_hinges))
    rng = np.random.default_rng(1)
    lo, hi = pat.vertices.min(axis=0), pat.vertices.max(axis=0)
    tip = sim.add_fingertip([0.02, 0.02, 0.05], 0.004)
    worst, next_poke = 0.0, 0
    for i in range(900):
        if i >= next_poke:
            xy, side, start = lo[:2] + rng.random(2) * (hi[:2] - lo[:2]), rng.choice([-1.0, 1.0]), i
            next_poke = i + int(rng.integers(30, 90))
        k = i - start
        depth = 0.02 * side * (1 - abs(k - 7) / 7) if k < 15 else 0.0
        sim.move_fingertip(tip, [*xy, 0.03 * side - depth * 2])
        sim.step(1)
        worst = max(worst, float(sim.closure_errors()[:, 0].max()))
    assert worst < 0.1e-3


def test_a_144_tile_sheet_dropped_on_the_ground_comes_to_rest_on_it() -> None:
    # Projected joints, at their defaults. Before the ground met the tiles' gravity in rapier's solve, and
    # sunk corners became rows of the projection, 60 tiles ended 8 mm under the ground in a three-frame
    # bouncing cycle of about 2 mJ.
    pat = origami.Pattern.from_fold(miura_ori(12, 12, fold_deg=0.0))
    sim = origami.Simulation(pat, anchors=[], ground_z_m=-0.05, initial_angles=np.zeros(pat.n_hinges))
    assert sim.joint_mode == "projected"
    sim.set_hinge_springs(stiffness=np.full(pat.n_hinges, 1e-4), rest=np.zeros(pat.n_hinges))
    lowest = np.inf
    for _ in range(60):
        sim.step(1)
        lowest = min(lowest, corner_heights(sim, pat, -0.05).min())
    assert lowest > 0.0  # no tile's mid-plane corner under the ground, even at the impact
    # Resting, half a thickness up.
    np.testing.assert_allclose(corner_heights(sim, pat, -0.05), 0.00075, atol=0.05e-3)
    assert sim.energy()["kinetic"] < 1e-9


@pytest.mark.parametrize("clearance_m", [0.002, 0.008])
def test_a_sheet_hanging_just_above_the_ground_hangs_as_without_it(clearance_m: float) -> None:
    # A 144-tile Miura hangs from its root tile on 0.01 N m/rad springs, and a ground is put `clearance_m`
    # under its lowest tile. Nothing touches the ground, so nothing may change. When rapier gave gravity
    # to every tile within 1 cm (plus its size) of the ground, those tiles fell g dt^2 (11 mm) a substep
    # ahead of the rest: hinges opened by 16 mm and flipped over.
    pat = origami.Pattern.from_fold(miura_ori(12, 12, fold_deg=0.0))
    free = origami.Simulation(pat, initial_angles=np.zeros(pat.n_hinges))
    assert free.joint_mode == "projected"
    free.set_hinge_springs(stiffness=np.full(pat.n_hinges, 0.01), rest=np.zeros(pat.n_hinges))
    free.step(150)
    hanging = free.hinge_angles()
    ground = float(corner_heights(free, pat, 0.0).min()) - 0.00075 - clearance_m
    sim = origami.Simulation(pat, initial_angles=hanging, ground_z_m=ground)
    sim.set_hinge_springs(stiffness=np.full(pat.n_hinges, 0.01), rest=np.zeros(pat.n_hinges))
    gap = 0.0
    for _ in range(60):
        sim.step(1)
        gap = max(gap, float(sim.closure_errors()[:, 0].max()))
    assert gap < 0.1e-3
    np.testing.assert_allclose(sim.hinge_angles(), hanging, atol=np.radians(0.1))


@pytest.mark.parametrize("joint_mode", ["multibody", "projected"])
def test_a_folded_sheet_dropped_on_the_ground_lands_folded(joint_mode: str) -> None:
    # A 64-tile Miura folded to 40 deg on 0.01 N m/rad springs resting there falls 5 mm onto the ground,
    # tips over onto its lowest corners and comes to rest, still folded. With projected joints rapier's
    # contact solve used to stop the tiles that met the ground one by one while their neighbours fell on,
    # and the position step closing the gaps flattened the sheet in one frame.
    pat = origami.Pattern.from_fold(miura_ori(8, 8, fold_deg=40.0))
    folded = origami.Simulation(pat, anchors=[]).hinge_angles()
    start = origami.Simulation(pat, anchors=[])
    ground = float(corner_heights(start, pat, 0.0).min()) - 0.00075 - 0.005
    sim = origami.Simulation(pat, anchors=[], ground_z_m=ground, joint_mode=joint_mode)
    sim.set_hinge_springs(stiffness=np.full(pat.n_hinges, 0.01), rest=folded)
    lowest = np.inf
    for _ in range(45):
        sim.step(1)
        lowest = min(lowest, corner_heights(sim, pat, ground).min())
    assert np.degrees(np.abs(sim.hinge_angles() - folded).max()) < 3.0
    if joint_mode == "projected":
        # At the impact mid-plane corners go at most a third of a thickness into the ground (0.17 mm
        # measured; the multibody's go 2.9 mm in for two frames).
        assert lowest > -0.5e-3
    heights = corner_heights(sim, pat, ground)
    assert heights.min() > 0.0 and heights.max() < 5e-3  # lying on its corners, 3.3 mm tall
    assert sim.energy()["kinetic"] < 1e-6


def corner_heights(sim: origami.Simulation, pat: origami.Pattern, ground_z_m: float) -> np.ndarray:
    """Every tile's mid-plane corners' heights above the ground, m (flat array)."""
    return np.array([p[2] for d in vertex_positions(sim, pat) for p in d.values()]) - ground_z_m


@pytest.mark.parametrize("press_m", [0.0005, 0.0025])
def test_a_fingertip_pressing_a_sheet_on_the_ground_neither_sinks_it_nor_shakes_it(press_m: float) -> None:
    # A 4 mm fingertip comes down on a 144-tile Miura lying on the ground, is driven `press_m` into its
    # tile (the tile top is 4.5 mm below the fingertip's centre at first touch), held there for 2 s,
    # dragged 3 cm across the sheet and lifted away; twice. Projected joints, at their defaults. With
    # rapier's hinge rows solved for a sheet on the ground, and its contacts warm-started while they
    # were, the sheet went unstable: mid-plane corners 11-72 mm under the ground, loops open by 2.8-4.2
    # mm, and the fingertip lost the sheet for a third of the frames.
    pat = origami.Pattern.from_fold(miura_ori(12, 12, fold_deg=0.0))
    ground = -0.001
    sim = origami.Simulation(pat, anchors=[], ground_z_m=ground, initial_angles=np.zeros(pat.n_hinges))
    assert sim.joint_mode == "projected"
    sim.set_hinge_springs(stiffness=np.full(pat.n_hinges, 1e-4), rest=np.zeros(pat.n_hinges))
    lo, hi = pat.vertices.min(axis=0), pat.vertices.max(axis=0)
    top, low = 0.03, ground + 0.0015 + 0.004 - press_m
    path: list[list[float]] = []
    for at in [[0.3, 0.4], [0.6, 0.5]]:
        a = lo[:2] + np.array(at) * (hi[:2] - lo[:2])
        b = a + np.array([0.03, 0.015])
        path += [[*a, top + (low - top) * s / 10] for s in range(11)] + [[*a, low]] * 60
        path += [[*(a + (b - a) * s / 60), low] for s in range(61)]
        path += [[*b, low + (top - low) * s / 10] for s in range(11)] + [[*b, top]] * 30
    tip = sim.add_fingertip(path[0], 0.004)
    gap, lowest, touched = 0.0, np.inf, 0
    for p in path:
        sim.move_fingertip(tip, p)
        sim.step(1)
        gap = max(gap, float(sim.closure_errors()[:, 0].max()))
        lowest = min(lowest, corner_heights(sim, pat, ground).min())
        touched += len(sim.fingertip_contacts(tip)["tile"]) > 0
    assert touched > 200  # through most of the holds and drags (242 frames)
    assert gap < 0.1e-3
    assert lowest > 0.0
    # Back at rest, flat, half a thickness up.
    assert np.degrees(np.abs(sim.hinge_angles()).max()) < 0.5
    np.testing.assert_allclose(corner_heights(sim, pat, ground), 0.00075, atol=0.05e-3)
    assert sim.energy()["kinetic"] < 1e-9


def test_soft_miura_stays_closed_at_16_substeps() -> None:
    demo = example("fold_release")
    at_16 = demo.run("miura_4x4", seconds=10.0, stiffness=1e-4, substeps=16)
    assert at_16["gap_m"] < 0.1e-3 and np.degrees(at_16["angle_rad"]) < 0.5


def test_a_fast_hand_cannot_fling_a_tile() -> None:
    # A fingertip input at 10 m/s strikes the corner tile of sheet16 near its hinge, from below.
    pat = origami.load_pattern("sheet16")
    near_hinge = 0.8 * pat.vertices[2] + 0.2 * pat.vertices[9]

    def corners(sim: origami.Simulation) -> np.ndarray:
        return np.concatenate([np.array(list(d.values())) for d in vertex_positions(sim, pat)])

    def fastest_point(top_speed: float) -> float:
        """The fastest tile corner of the sheet, m/s, averaged over each 1/30 s frame."""
        sim = origami.Simulation(pat, gravity=[0, 0, 0], fingertip_max_speed_m_s=top_speed)
        f = sim.add_fingertip(near_hinge - np.array([0, 0, 0.006]), 0.003)
        before, fastest = corners(sim), 0.0
        for i in range(10):
            sim.move_fingertip(f, near_hinge + np.array([0, 0, 0.33 * (i + 1)]))
            sim.step(1)
            after = corners(sim)
            fastest = max(fastest, float(np.linalg.norm(after - before, axis=1).max()) * 30.0)
            before = after
        return fastest

    slow, fast = fastest_point(0.3), fastest_point(1.0)
    assert slow <= 0.3 * 1.05 and fast <= 1.0 * 1.05  # never faster than the hand
    assert fast > 1.5 * slow  # the hand's speed is what sets the push


def test_non_convex_tiles_are_split_into_convex_pieces() -> None:
    # One L-shaped tile (a non-convex hexagon) hinged to a square; a fingertip dropped into the L's notch
    # meets nothing (a single convex hull would fill the notch), one dropped onto the L is stopped.
    fold = {
        "frame_unit": "mm",
        "vertices_coords": [[0, 0], [20, 0], [20, 10], [10, 10], [10, 20], [0, 20], [-20, 0], [-20, 20]],
        "faces_vertices": [[0, 1, 2, 3, 4, 5], [6, 0, 5, 7]],
    }
    pat = origami.Pattern.from_fold(fold)
    assert pat.n_tiles == 2
    sim = origami.Simulation(pat, gravity=[0, 0, 0], anchors=[0, 1])
    in_notch = sim.add_fingertip([0.016, 0.016, 0.01], 0.002)
    on_tile = sim.add_fingertip([0.005, 0.005, 0.01], 0.002)
    for _ in range(10):
        sim.move_fingertip(in_notch, [0.016, 0.016, -0.01])
        sim.move_fingertip(on_tile, [0.005, 0.005, -0.01])
        sim.step(1)
    assert sim.fingertip_position(in_notch)[2] == pytest.approx(-0.01, abs=1e-4)
    assert sim.fingertip_position(on_tile)[2] > 0.002  # resting on the 1.5 mm slab: 0.75 + 2 mm


def test_ground_plane_catches_a_free_sheet() -> None:
    pat = origami.load_pattern("tetra4")
    sim = origami.Simulation(pat, anchors=[], ground_z_m=-0.05, initial_angles=np.zeros(3))
    sim.step(60)
    z = sim.tile_poses()[:, 2, 3]
    # Every tile lies on the ground: its mid-plane half a thickness above it.
    np.testing.assert_allclose(z, -0.05 + 0.00075, atol=3e-4)

    # Without ground: free fall, at g without drag, and at the terminal speed sqrt(m g / D) with it.
    vacuum = origami.Simulation(pat, anchors=[], initial_angles=np.zeros(3), drag_n_s2_per_m2=0.0)
    vacuum.step(30)
    assert vacuum.tile_poses()[0, 2, 3] == pytest.approx(-0.5 * 9.81, rel=0.01)
    air = origami.Simulation(pat, anchors=[], initial_angles=np.zeros(3), angular_drag_n_m_s2=0.0)
    air.step(45)
    z0 = air.tile_poses()[0, 2, 3]
    air.step(15)
    speed = (z0 - air.tile_poses()[0, 2, 3]) / 0.5
    mass = pat.face_mass[0]  # four equal tiles, so the sheet falls as one tile would
    assert speed == pytest.approx(np.sqrt(mass * 9.81 / 0.05), rel=0.03)


def test_a_virtual_demonstration_becomes_the_papers_five_step_program(tmp_path: pathlib.Path) -> None:
    # The paper's Fig. 13 scenario, demonstrated on the virtual tetra4 through its hinge motors (0-based
    # hinges): 2; 0 and 1 together; 0; 1; 2. Recorded as it runs, then segmented by the CLI.
    from origami.cli import main
    from origami.program import Program
    from origami.simulate import record

    pat = origami.load_pattern("tetra4")
    sim = origami.Simulation(pat, initial_angles=np.zeros(3))
    plan = [(2, {2: 50}), (5, {0: 40, 1: 40}), (8, {0: 80}), (11, {1: 80}), (14, {2: 100})]
    targets = np.zeros(3)

    def demonstrate(s: origami.Simulation, i: int) -> None:
        for start_s, moves in plan:
            if i == round(start_s * 30):
                for h, deg in moves.items():
                    targets[h] = np.radians(deg)
                s.set_hinge_targets(targets)

    rec = record(sim, pat, tmp_path / "virtual.jsonl", 17 * 30, pattern_name="tetra4", on_frame=demonstrate)
    assert main(["segment", str(rec), "-o", str(tmp_path / "program.json")]) == 0
    program = Program.load(tmp_path / "program.json")
    moved = [set(step.moved) for step in program.steps]
    assert moved == [{2}, {0, 1}, {0}, {1}, {2}]
    np.testing.assert_allclose(program.steps[-1].targets_deg, [80, 80, 100], atol=3.0)
