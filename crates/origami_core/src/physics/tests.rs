//! Tests of the physics world: placement, springs, actuators, limits, determinism and divergence.

#![allow(clippy::unwrap_used)]

use std::f64::consts::PI;

use super::{JointMode, PhysicsError, Settings, Simulation};
use crate::kinematics::tests::bundled;
use crate::kinematics::Kinematics;

fn no_gravity() -> Settings {
    Settings {
        gravity: [0.0; 3],
        ..Settings::default()
    }
}

#[test]
fn tiles_start_where_kinematics_puts_them() {
    for mode in [JointMode::Multibody, JointMode::Impulse, JointMode::Projected] {
        let pat = bundled("tetra4");
        let sim = Simulation::new(
            &pat,
            Settings {
                joint_mode: mode,
                ..Settings::default()
            },
        )
        .unwrap();
        let kin = Kinematics::new(&pat, 0).unwrap();
        let expected = kin.tile_poses(&pat.hinge_fold_angles()).unwrap();
        for (got, want) in sim.tile_poses().iter().zip(&expected) {
            assert!((got.rotation - want.rotation).abs().max() < 1e-9, "{mode:?}");
            assert!((got.translation - want.translation).norm() < 1e-9, "{mode:?}");
        }
        for (a, b) in sim.hinge_angles().iter().zip(pat.hinge_fold_angles()) {
            assert!((a - b).abs() < 1e-12);
        }
    }
}

#[test]
fn angles_are_read_back_from_poses_after_a_step() {
    let pat = bundled("sheet16");
    let angles: Vec<f64> = (0..pat.n_hinges()).map(|_| 0.0).collect();
    let mut sim = Simulation::new(
        &pat,
        Settings {
            initial_angles: Some(angles),
            ..no_gravity()
        },
    )
    .unwrap();
    sim.step(1).unwrap();
    let kin = Kinematics::new(&pat, 0).unwrap();
    let poses = kin.tile_poses(&sim.hinge_angles()).unwrap();
    for (got, want) in sim.tile_poses().iter().zip(&poses) {
        assert!((got.translation - want.translation).norm() < 1e-9);
    }
}

#[test]
fn a_spring_hinge_returns_to_rest() {
    // dual_tetra's hinge 6 is a Kapton spring between the two modules.
    let pat = bundled("dual_tetra");
    let mut initial = vec![0.0; pat.n_hinges()];
    initial[6] = PI / 2.0;
    let settings = Settings {
        initial_angles: Some(initial),
        ..no_gravity()
    };
    let mut sim = Simulation::new(&pat, settings).unwrap();
    sim.step(30 * 20).unwrap();
    let a = sim.hinge_angles()[6];
    assert!(
        a.abs() < 2f64.to_radians(),
        "spring hinge at {:.2} deg after 20 s",
        a.to_degrees()
    );
}

#[test]
fn actuated_tetrahedron_closes() {
    // With and without tile contacts (then as a tree, whose motors are held at their torque limit).
    for tile_contacts in [true, false] {
        actuated_tetrahedron_closes_with(tile_contacts);
    }
}

fn actuated_tetrahedron_closes_with(tile_contacts: bool) {
    let pat = bundled("tetra4");
    let targets = pat.hinge_fold_angles();
    let settings = Settings {
        initial_angles: Some(vec![0.0; 3]),
        tile_contacts,
        ..Settings::default()
    };
    let mut sim = Simulation::new(&pat, settings).unwrap();
    sim.set_hinge_targets(&targets).unwrap();
    sim.step(30 * 5).unwrap();
    let kin = Kinematics::new(&pat, 0).unwrap();
    let coords = kin.fold(&sim.hinge_angles()).unwrap();
    let _ = coords;
    for (a, t) in sim.hinge_angles().iter().zip(&targets) {
        assert!(
            (a - t).abs() < 3f64.to_radians(),
            "hinge at {:.2} deg, target {:.2}",
            a.to_degrees(),
            t.to_degrees()
        );
    }
}

#[test]
fn same_inputs_give_bit_identical_outputs() {
    let run = || {
        let pat = bundled("sheet16");
        let mut sim = Simulation::new(&pat, Settings::default()).unwrap();
        let f = sim.add_fingertip([0.035, 0.035, 0.01], 0.004).unwrap();
        for i in 0..30 {
            sim.move_fingertip(f, [0.035, 0.035, 0.01 - 0.0005 * i as f64])
                .unwrap();
            sim.step(1).unwrap();
        }
        (sim.hinge_angles(), sim.tile_poses())
    };
    let (a1, p1) = run();
    let (a2, p2) = run();
    assert_eq!(
        a1.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
        a2.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
    );
    assert_eq!(p1, p2);
}

#[test]
fn blow_up_is_an_error_not_garbage() {
    // An absurd gravity flings the free tiles past the speed limit within the first substep, with rapier
    // stepping and as a tree (a loop-free pattern without contacts).
    for (name, tile_contacts) in [("sheet16", true), ("dual_tetra", false)] {
        let pat = bundled(name);
        let settings = Settings {
            gravity: [0.0, 0.0, -1.0e6],
            tile_contacts,
            ..Settings::default()
        };
        let mut sim = Simulation::new(&pat, settings).unwrap();
        let err = sim.step(10).unwrap_err();
        match err {
            PhysicsError::Diverged {
                frame,
                substep,
                ref what,
                ..
            } => assert_eq!((frame, substep), (0, 0), "{name}: {what}"),
            other => panic!("{name}: expected a divergence, got {other}"),
        }
    }
}

#[test]
fn bad_settings_are_named() {
    let pat = bundled("tetra4");
    let err = Simulation::new(
        &pat,
        Settings {
            substeps: 0,
            ..Settings::default()
        },
    )
    .err()
    .unwrap();
    assert!(err.to_string().contains("substeps"), "{err}");
    let err = Simulation::new(
        &pat,
        Settings {
            anchors: vec![9],
            ..Settings::default()
        },
    )
    .err()
    .unwrap();
    assert!(err.to_string().contains("tile 9"), "{err}");
    let mut sim = Simulation::new(&pat, Settings::default()).unwrap();
    let err = sim.set_hinge_targets(&[0.0, 0.0]).unwrap_err();
    assert!(err.to_string().contains("expected 3"), "{err}");
}

#[test]
fn a_free_sheet_turns_alike_in_both_joint_modes() {
    // An unanchored tetra4 in zero gravity, folded by its own springs: the tiles turn about their common
    // centre of mass, root tile included, whichever way the hinges are built. rapier's default damping on
    // a multibody's free root would hold the root tile nearly still.
    let pat = bundled("tetra4");
    let h = pat.n_hinges();
    let root_turn = |mode: JointMode| {
        let mut sim = Simulation::new(
            &pat,
            Settings {
                joint_mode: mode,
                anchors: vec![],
                initial_angles: Some(vec![0.0; h]),
                ..no_gravity()
            },
        )
        .unwrap();
        // One flap folds; the root tile turns the other way.
        let mut k = vec![0.0; h];
        k[0] = 1e-3;
        sim.set_hinge_springs(&k, &vec![1.0; h]).unwrap();
        sim.step(5).unwrap();
        let r = sim.tile_poses()[0].rotation;
        ((r.trace() - 1.0) / 2.0).clamp(-1.0, 1.0).acos()
    };
    let (multibody, impulse) = (root_turn(JointMode::Multibody), root_turn(JointMode::Impulse));
    assert!(impulse > 0.05, "the root tile turns by {impulse} rad");
    assert!(
        (multibody - impulse).abs() < 0.1 * impulse,
        "root tile turned {multibody} rad (multibody) and {impulse} rad (impulse)"
    );
}

/// A strip of three 20 mm square tiles whose two hinges are limited to +-30 deg.
fn limited_strip() -> crate::pattern::Pattern {
    let text = r#"{"frame_unit": "mm",
        "vertices_coords": [[0,0],[20,0],[40,0],[60,0],[0,20],[20,20],[40,20],[60,20]],
        "faces_vertices": [[0,1,5,4],[1,2,6,5],[2,3,7,6]],
        "edges_vertices": [[0,1],[1,2],[2,3],[3,7],[7,6],[6,5],[5,4],[4,0],[1,5],[2,6]],
        "edges_assignment": ["B","B","B","B","B","B","B","B","F","F"],
        "edges_origami:limits": [null,null,null,null,null,null,null,null,[-30,30],[-30,30]]}"#;
    crate::pattern::Pattern::from_fold_str(text, &crate::pattern::ParseOptions::default()).unwrap()
}

#[test]
fn hinge_limits_stop_a_spring_in_both_joint_modes() {
    // Springs pull both hinges toward 90 deg from flat; the 30 deg limits stop them. The stiff spring
    // swings the hinges into their limits fast, which the limit rows (armed only near a
    // limit) must catch within the substep. Measured: the multibody settles at 30.01 and 31.11 deg (the
    // same to 0.01 deg with its limit rows always armed); impulse joints overshoot to 33.4 deg and
    // settle at 30.0 under the soft spring, and give way to 35.1 deg under the stiff one (not tested).
    let pat = limited_strip();
    // Without tile contacts the multibody steps as a tree (`tree`), which stops a hinge on its limit.
    let cases = [
        (JointMode::Multibody, 1e-4, true),
        (JointMode::Multibody, 1e-2, true),
        (JointMode::Impulse, 1e-4, true),
        (JointMode::Multibody, 1e-4, false),
        (JointMode::Multibody, 1e-2, false),
    ];
    for (mode, stiffness, tile_contacts) in cases {
        {
            let mut sim = Simulation::new(
                &pat,
                Settings {
                    joint_mode: mode,
                    initial_angles: Some(vec![0.0; 2]),
                    tile_contacts,
                    ..no_gravity()
                },
            )
            .unwrap();
            sim.set_hinge_springs(&[stiffness; 2], &[PI / 2.0; 2]).unwrap();
            let mut widest: f64 = 0.0;
            for _ in 0..60 {
                sim.step(1).unwrap();
                widest = sim.hinge_angles().iter().fold(widest, |m, a| m.max(*a));
            }
            let at_end = sim.hinge_angles();
            for a in &at_end {
                assert!(
                    (a.to_degrees() - 30.0).abs() < 1.5,
                    "{mode:?} k = {stiffness}: hinge at {:.2} deg, limit 30",
                    a.to_degrees()
                );
            }
            assert!(
                widest.to_degrees() < 35.0,
                "{mode:?} k = {stiffness}: a hinge swung to {:.2} deg past its 30 deg limit",
                widest.to_degrees()
            );
        }
    }
}

/// The projection's own check: a hanging 8 x 8 Miura sheet folded by springs from flat. Plain impulse
/// joints open its loops by millimetres; projected ones stay closed, are deterministic, and fold it as far.
#[test]
fn projected_joints_close_what_impulse_joints_open() {
    let pat = bundled("miura_8x8");
    let h = pat.n_hinges();
    let run = |mode| {
        let mut sim = Simulation::new(
            &pat,
            Settings {
                joint_mode: mode,
                initial_angles: Some(vec![0.0; h]),
                ..Settings::default()
            },
        )
        .unwrap();
        sim.set_hinge_springs(&vec![0.01; h], &pat.hinge_fold_angles())
            .unwrap();
        let mut gap = 0.0_f64;
        for _ in 0..30 {
            sim.step(1).unwrap();
            gap = sim.closure_errors().iter().fold(gap, |m, e| m.max(e.0));
        }
        (gap, sim.hinge_angles())
    };
    let (impulse_gap, _) = run(JointMode::Impulse);
    let (gap, angles) = run(JointMode::Projected);
    assert!(impulse_gap > 1e-3, "impulse joints opened by {impulse_gap} m");
    assert!(gap < 1e-5, "projected joints opened by {gap} m");
    let fold_error = angles
        .iter()
        .zip(pat.hinge_fold_angles())
        .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(
        fold_error.to_degrees() < 2.0,
        "fold error {} deg",
        fold_error.to_degrees()
    );
    assert_eq!(run(JointMode::Projected).1, angles, "same inputs, same outputs");
}

#[test]
fn projected_springs_hold_gravity_as_the_multibody_does_at_any_step() {
    // A 3 cm tile hangs from an anchored one on a 0.01 N m/rad spring. The projection applies the spring
    // and gravity in its implicit solve, so the sag does not depend on the step (with rapier's joint
    // motor carrying the spring it hung 4.8 deg at 2 substeps, against the multibody's 2.2).
    let fold = r#"{"file_spec": 1.1,
        "vertices_coords": [[0, 0], [0.03, 0], [0.06, 0], [0.06, 0.03], [0.03, 0.03], [0, 0.03]],
        "edges_vertices": [[0, 1], [1, 2], [2, 3], [3, 4], [4, 5], [5, 0], [1, 4]],
        "edges_assignment": ["B", "B", "B", "B", "B", "B", "V"],
        "faces_vertices": [[0, 1, 4, 5], [1, 2, 3, 4]]}"#;
    let pat = crate::pattern::Pattern::from_fold_str(fold, &Default::default()).unwrap();
    let settle = |mode: JointMode, steps: usize| {
        let mut sim = Simulation::new(
            &pat,
            Settings {
                joint_mode: mode,
                substeps: steps,
                solver_iterations: steps,
                ..Settings::default()
            },
        )
        .unwrap();
        sim.set_hinge_springs(&[0.01], &[0.0]).unwrap();
        sim.step(90).unwrap();
        assert!(sim.hinge_velocities()[0].abs() < 1e-3, "{mode:?} at rest");
        sim.hinge_angles()[0]
    };
    let reference = settle(JointMode::Multibody, 8);
    assert!(reference < -1.0_f64.to_radians(), "the tile sags: {reference}");
    for steps in [1, 2, 8] {
        let sag = settle(JointMode::Projected, steps);
        assert!(
            (sag - reference).abs() < 0.01_f64.to_radians(),
            "{steps} steps: {sag} against {reference}"
        );
    }
}

#[test]
fn a_multibody_closes_its_loops_at_two_substeps() {
    // sheet16 folded by its springs along two crease lines (the benchmark's fold), at 2 substeps x 2
    // iterations: rapier's stiff loop rows alone left the loops open by 1.2 mm there.
    let pat = bundled("sheet16");
    let h = pat.n_hinges();
    let mut rest = vec![0.0; h];
    for i in [1, 5, 16, 18] {
        rest[i] = PI / 2.0;
    }
    let run = || {
        let mut sim = Simulation::new(
            &pat,
            Settings {
                joint_mode: JointMode::Multibody,
                initial_angles: Some(vec![0.0; h]),
                substeps: 2,
                solver_iterations: 2,
                ..Settings::default()
            },
        )
        .unwrap();
        sim.set_hinge_springs(&vec![0.01; h], &rest).unwrap();
        let mut gap = 0.0_f64;
        for _ in 0..60 {
            sim.step(1).unwrap();
            gap = sim.closure_errors().iter().fold(gap, |m, e| m.max(e.0));
        }
        (gap, sim.hinge_angles())
    };
    let (gap, angles) = run();
    assert!(gap < 1e-5, "the loops opened by {gap} m");
    let fold_error = angles
        .iter()
        .zip(&rest)
        .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(
        fold_error.to_degrees() < 1.0,
        "fold error {} deg",
        fold_error.to_degrees()
    );
    assert_eq!(run().1, angles, "same inputs, same outputs");
}

#[test]
fn projected_joints_solve_rapier_rows_only_in_a_sheet_something_may_touch() {
    let pat = bundled("sheet16");
    let rows_on = |sim: &Simulation| sim.hinges.iter().filter(|h| h.rows_on).count();
    let projected = Settings {
        joint_mode: JointMode::Projected,
        initial_angles: Some(vec![0.0; pat.n_hinges()]),
        ..no_gravity()
    };
    let mut sim = Simulation::new(&pat, projected.clone()).unwrap();
    sim.step(1).unwrap();
    assert_eq!(rows_on(&sim), 0, "a free flat sheet needs no rows");
    // A fingertip coming up under a tile: on before it touches, on while it pushes, off once it has left.
    // (It kicks the free sheet up at its own speed, so the push lasts a frame.)
    let (x, y) = (0.015, 0.015);
    let tip = sim.add_fingertip([x, y, -0.05], 0.004).unwrap();
    sim.step(1).unwrap();
    assert_eq!(rows_on(&sim), 0, "the fingertip is 5 cm away");
    sim.move_fingertip(tip, [x, y, -0.012]).unwrap();
    sim.step(1).unwrap();
    assert_eq!(rows_on(&sim), pat.n_hinges(), "the fingertip is within reach");
    sim.move_fingertip(tip, [x, y, 0.002]).unwrap();
    sim.step(1).unwrap();
    assert!(!sim.fingertip_contacts(tip).unwrap().is_empty());
    assert_eq!(rows_on(&sim), pat.n_hinges(), "the fingertip pushes");
    sim.move_fingertip(tip, [x, y, -0.5]).unwrap();
    sim.step(3).unwrap();
    assert_eq!(rows_on(&sim), 0, "the fingertip has gone");
    // A sheet lying on the ground needs none (the projection holds it there), and its contacts
    // warm-start; with a fingertip near, the rows are on and the contacts start cold.
    let mut grounded = Simulation::new(
        &pat,
        Settings {
            ground_z_m: Some(-0.001),
            ..projected
        },
    )
    .unwrap();
    grounded.step(1).unwrap();
    assert_eq!(rows_on(&grounded), 0, "on the ground");
    assert_eq!(grounded.params.warmstart_coefficient, 1.0);
    grounded.add_fingertip([x, y, 0.008], 0.004).unwrap();
    grounded.step(1).unwrap();
    assert_eq!(
        rows_on(&grounded),
        pat.n_hinges(),
        "a fingertip on the ground's sheet"
    );
    assert_eq!(grounded.params.warmstart_coefficient, 0.0);
}

/// dual_tetra flat, with no tile contacts and no ground (so it steps as a tree), its springs of `stiffness`
/// and `damping` pulling it toward its tetrahedra; the rest of `settings` as given.
fn contact_free_dual_tetra(settings: Settings, stiffness: f64, damping: f64) -> Simulation {
    let pat = bundled("dual_tetra");
    let h = pat.n_hinges();
    let mut sim = Simulation::new(
        &pat,
        Settings {
            tile_contacts: false,
            ground_z_m: None,
            initial_angles: Some(vec![0.0; h]),
            ..settings
        },
    )
    .unwrap();
    sim.set_hinge_springs(&vec![stiffness; h], &pat.hinge_fold_angles())
        .unwrap();
    sim.set_hinge_damping(&vec![damping; h]).unwrap();
    sim
}

/// dual_tetra folded from flat by 0.01 N m/rad springs toward its tetrahedra, released toward flat after
/// `frames / 2`; no tile contacts and no ground, so it steps as a tree unless `rapier` adds a fingertip far
/// away. The hinge angles of every frame.
fn contact_free_fold(steps: (usize, usize), frames: usize, rapier: bool) -> Vec<Vec<f64>> {
    let steps = Settings {
        substeps: steps.0,
        solver_iterations: steps.1,
        ..Settings::default()
    };
    let mut sim = contact_free_dual_tetra(steps, 0.01, 1e-4);
    let h = sim.n_hinges();
    if rapier {
        sim.add_fingertip([0.0, 0.0, 5.0], 0.001).unwrap();
    }
    (0..frames)
        .map(|i| {
            if i == frames / 2 {
                sim.set_hinge_springs(&vec![0.01; h], &vec![0.0; h]).unwrap();
            }
            sim.step(1).unwrap();
            sim.hinge_angles()
        })
        .collect()
}

fn worst_and_mean_deg(a: &[Vec<f64>], b: &[Vec<f64>]) -> (f64, f64) {
    let errors: Vec<f64> = a
        .iter()
        .zip(b)
        .flat_map(|(x, y)| x.iter().zip(y).map(|(p, q)| (p - q).abs().to_degrees()))
        .collect();
    let worst = errors.iter().fold(0.0f64, |m, e| m.max(*e));
    (worst, errors.iter().sum::<f64>() / errors.len() as f64)
}

#[test]
fn a_contact_free_tree_follows_rapiers_multibody() {
    // The tree's own steps (`tree`) and rapier's multibody integrate the same model: at many steps a
    // frame they give the same trajectory, and at the default 2 x 8 the tree is nearer it than rapier's
    // multibody is. Measured against rapier at 32 x 64 (worst / mean over hinges and frames): the tree at
    // 32 x 64 0.515 / 0.0106 deg, at 2 x 8 2.01 / 0.060; rapier at 2 x 8 24.1 / 0.44. (rapier converges
    // slowly: 16 x 64 against 32 x 64 is 2.4 / 0.056 deg, where the tree's is 0.017 / 0.0007.)
    let frames = 60;
    let reference = contact_free_fold((32, 64), frames, true);
    let tree_fine = contact_free_fold((32, 64), frames, false);
    let tree = contact_free_fold((2, 8), frames, false);
    let rapier = contact_free_fold((2, 8), frames, true);
    let (fine_worst, fine_mean) = worst_and_mean_deg(&tree_fine, &reference);
    let (tree_worst, tree_mean) = worst_and_mean_deg(&tree, &reference);
    let (rapier_worst, rapier_mean) = worst_and_mean_deg(&rapier, &reference);
    eprintln!(
        "tree 32x64 {fine_worst:.3}/{fine_mean:.4}, tree 2x8 {tree_worst:.3}/{tree_mean:.4}, \
         rapier 2x8 {rapier_worst:.3}/{rapier_mean:.4} deg"
    );
    assert!(fine_worst < 1.0 && fine_mean < 0.1, "{fine_worst} {fine_mean}");
    assert!(tree_mean < rapier_mean && tree_worst < rapier_worst);
    // Folded by the release (gravity holds hinge 0 3.2 deg past its spring's rest).
    let folded = bundled("dual_tetra").hinge_fold_angles();
    for (a, t) in tree[frames / 2 - 1].iter().zip(&folded) {
        assert!((a - t).abs() < 5f64.to_radians(), "{a} {t}");
    }
}

#[test]
fn a_tree_world_carries_on_in_rapier_once_a_fingertip_arrives() {
    // Twenty frames as a tree, then a fingertip far away hands the world to rapier: the next frames go
    // on from the same state, as close to the tree's own as rapier's steps are to the tree's.
    let run = |switch: Option<usize>| {
        let steps = Settings {
            substeps: 8,
            solver_iterations: 32,
            ..Settings::default()
        };
        let mut sim = contact_free_dual_tetra(steps, 1e-3, 1e-4);
        let mut out = Vec::new();
        for frame in 0..30 {
            if Some(frame) == switch {
                sim.add_fingertip([0.0, 0.0, 5.0], 0.001).unwrap();
            }
            sim.step(1).unwrap();
            out.push((sim.hinge_angles(), sim.hinge_velocities(), sim.energy().total_j()));
        }
        out
    };
    let (tree, switched) = (run(None), run(Some(20)));
    for frame in 0..20 {
        assert_eq!(tree[frame].0, switched[frame].0, "frame {frame}");
    }
    for frame in 20..30 {
        for (a, b) in tree[frame].0.iter().zip(&switched[frame].0) {
            assert!(
                (a - b).abs() < 0.2f64.to_radians(),
                "frame {frame}: {a} against {b}"
            );
        }
        for (a, b) in tree[frame].1.iter().zip(&switched[frame].1) {
            assert!(
                (a - b).abs() < 0.05 * (1.0 + a.abs()),
                "frame {frame}: {a} rad/s against {b}"
            );
        }
    }
}

#[test]
fn a_tree_loses_energy_and_never_gains_it() {
    // Springs and gravity, no damping and no drag: the tree's implicit springs may only dissipate.
    let no_drag = Settings {
        drag_n_s2_per_m2: 0.0,
        angular_drag_n_m_s2: 0.0,
        ..Settings::default()
    };
    let mut sim = contact_free_dual_tetra(no_drag, 1e-3, 0.0);
    let start = sim.energy().total_j();
    let mut last = start;
    for frame in 0..60 {
        sim.step(1).unwrap();
        let e = sim.energy().total_j();
        assert!(
            e <= last + 1e-9 * start.abs().max(1e-6),
            "frame {frame}: {e} J after {last} J"
        );
        last = e;
    }
    assert!(last < start, "{last} {start}");
}

#[path = "../../benches/common/mod.rs"]
mod bench_patterns;

#[test]
fn a_sheet_started_with_torn_loops_closes_them_with_its_tiles_in_contact() {
    // The criterion bench's Miura world: 256 tiles (projected joints) started with hinges alternately at
    // +-0.5 rad, which no folded state has, so loops start 65 mm open with tiles 2.2 mm into each other.
    // The projection closes them within 60 frames to within the issue's 0.1 mm (measured: 0.016 mm; in a
    // release build 64.9 mm open after 25 frames, 0.0001 mm after 50).
    // With rapier's contacts started cold whenever its hinge rows are on (as they are wherever tiles
    // touch), the contacts held the tiles against it: 64.3 mm open after 2,000 frames, closed after 3,500.
    let text = bench_patterns::miura_fold(16, 16);
    let pat = crate::pattern::Pattern::from_fold_str(&text, &Default::default()).unwrap();
    let h = pat.n_hinges();
    let start: Vec<f64> = (0..h).map(|i| if i % 2 == 0 { 0.5 } else { -0.5 }).collect();
    let (substeps, solver_iterations) = JointMode::Projected.default_steps(&pat);
    let mut sim = Simulation::new(
        &pat,
        Settings {
            initial_angles: Some(start),
            substeps,
            solver_iterations,
            ..Settings::default()
        },
    )
    .unwrap();
    assert_eq!(sim.joint_mode(), JointMode::Projected);
    sim.set_hinge_springs(&vec![0.01; h], &vec![0.0; h]).unwrap();
    let gap = |sim: &Simulation| sim.closure_errors().iter().map(|e| e.0).fold(0.0, f64::max);
    assert!(gap(&sim) > 0.05, "the start is torn: {} m", gap(&sim));
    sim.step(60).unwrap();
    assert!(
        gap(&sim) < 1e-4,
        "loops still {} mm open after 60 frames",
        gap(&sim) * 1e3
    );
}
