//! Property tests of the kinematics: rigid tiles, inverse(forward) on tree hinges, batch == per frame,
//! zero closure residual on consistent states.

use std::f64::consts::PI;

use proptest::prelude::*;

use super::Kinematics;
use crate::math::Vec3;
use crate::pattern::{ParseOptions, Pattern};

pub(crate) fn bundled(name: &str) -> Pattern {
    let text = match name {
        "sheet16" => include_str!("../../../../python/origami/patterns/sheet16.fold"),
        "tetra4" => include_str!("../../../../python/origami/patterns/tetra4.fold"),
        "cube" => include_str!("../../../../python/origami/patterns/cube.fold"),
        "dual_tetra" => include_str!("../../../../python/origami/patterns/dual_tetra.fold"),
        "miura_8x8" => include_str!("../../../../python/origami/patterns/miura_8x8.fold"),
        _ => unreachable!("unknown bundled pattern {name}"),
    };
    Pattern::from_fold_str(text, &ParseOptions::default()).expect("bundled patterns are valid")
}

/// A jittered grid of `n x n` cells, each split along one diagonal: generic triangles with interior
/// vertices (loops), or with `quads` the cells themselves (generic convex quads).
fn jittered_grid(n: usize, jitter: &[f64], quads: bool) -> Pattern {
    let id = |i: usize, j: usize| j * (n + 1) + i;
    let mut coords = Vec::new();
    for j in 0..=n {
        for i in 0..=n {
            let k = 2 * id(i, j);
            let interior = i > 0 && i < n && j > 0 && j < n;
            let (dx, dy) = if interior {
                (jitter[k % jitter.len()], jitter[(k + 1) % jitter.len()])
            } else {
                (0.0, 0.0)
            };
            coords.push(format!("[{},{}]", i as f64 + 0.3 * dx, j as f64 + 0.3 * dy));
        }
    }
    let mut faces = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            if quads {
                faces.push(format!("[{a},{b},{c},{d}]"));
            } else {
                faces.push(format!("[{a},{b},{c}]"));
                faces.push(format!("[{a},{c},{d}]"));
            }
        }
    }
    let text = format!(
        r#"{{"vertices_coords":[{}],"faces_vertices":[{}]}}"#,
        coords.join(","),
        faces.join(",")
    );
    Pattern::from_fold_str(&text, &ParseOptions::default()).expect("jittered grid is valid")
}

/// Every tile's folded vertices (placed by its own pose) keep all their flat pairwise distances.
fn assert_tiles_rigid(pat: &Pattern, kin: &Kinematics, angles: &[f64]) {
    let poses = kin.tile_poses(angles).expect("valid angles");
    let flat = pat.vertices();
    for (t, vs) in pat.tile_vertices().iter().enumerate() {
        let folded: Vec<Vec3> = vs.iter().map(|&v| poses[t].apply(&flat[v])).collect();
        for i in 0..vs.len() {
            for j in i + 1..vs.len() {
                let d0 = (flat[vs[i]] - flat[vs[j]]).norm();
                let d1 = (folded[i] - folded[j]).norm();
                assert!((d0 - d1).abs() < 1e-12 * (1.0 + d0), "tile {t}: {d0} vs {d1}");
            }
        }
        // A rigid motion, not a reflection.
        assert!((poses[t].rotation.determinant() - 1.0).abs() < 1e-12);
    }
}

fn angles_strategy(n: usize, max: f64) -> impl Strategy<Value = Vec<f64>> {
    proptest::collection::vec(-max..max, n)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn tiles_stay_congruent_and_inverse_recovers_tree_angles(
        jitter in proptest::collection::vec(-1.0f64..1.0, 8),
        seed_angles in angles_strategy(64, PI - 1e-3),
        quads in any::<bool>(),
    ) {
        let pat = jittered_grid(3, &jitter, quads);
        let kin = Kinematics::new(&pat, 0).expect("flat");
        let angles: Vec<f64> = (0..kin.n_hinges()).map(|k| seed_angles[k % seed_angles.len()]).collect();
        assert_tiles_rigid(&pat, &kin, &angles);
        // On tree hinges, measuring the folded shape gives back the angles (each child is placed by its
        // own hinge, so the measurement is exact there even when loops do not close).
        let poses = kin.tile_poses(&angles).expect("valid");
        let mut coords = vec![Vec3::zeros(); pat.n_vertices()];
        for step in kin.tree() {
            let h = &pat.hinges()[step.hinge];
            for &f in &h.faces {
                for &v in &pat.faces()[f] {
                    coords[v] = poses[pat.face_tiles()[f]].apply(&pat.vertices()[v]);
                }
            }
            let measured = kin.fold_angles(&coords).expect("finite");
            prop_assert!((measured[step.hinge] - angles[step.hinge]).abs() < 1e-9,
                "hinge {}: {} vs {}", step.hinge, measured[step.hinge], angles[step.hinge]);
        }
    }

    #[test]
    fn fold_angles_inverts_fold_on_tree_patterns(angles in angles_strategy(7, PI - 1e-6)) {
        for name in ["tetra4", "cube", "dual_tetra"] {
            let pat = bundled(name);
            let kin = Kinematics::new(&pat, 0).expect("flat");
            let a = &angles[..kin.n_hinges()];
            let coords = kin.fold(a).expect("valid");
            let back = kin.fold_angles(&coords).expect("finite");
            for (x, y) in a.iter().zip(&back) {
                prop_assert!((x - y).abs() < 1e-9, "{name}: {x} vs {y}");
            }
            assert_tiles_rigid(&pat, &kin, a);
        }
    }

    #[test]
    fn batch_equals_per_frame(frames in proptest::collection::vec(angles_strategy(20, PI), 1..6)) {
        let pat = bundled("sheet16");
        let kin = Kinematics::new(&pat, 0).expect("flat");
        let flat_angles: Vec<f64> = frames.concat();
        let t = frames.len();
        let mut batch = vec![0.0; t * 3 * kin.n_vertices()];
        kin.fold_batch(t, &flat_angles, &mut batch).expect("valid");
        let mut residuals = vec![0.0; t * 6 * kin.loop_hinges().len()];
        kin.closure_residual_batch(t, &flat_angles, &mut residuals).expect("valid");
        let mut measured = vec![0.0; t * kin.n_hinges()];
        kin.fold_angles_batch(t, &batch, &mut measured).expect("finite");
        let mut scratch = kin.scratch();
        for (f, a) in frames.iter().enumerate() {
            let mut one = vec![0.0; 3 * kin.n_vertices()];
            kin.fold_into(a, &mut one, &mut scratch).expect("valid");
            prop_assert_eq!(&one[..], &batch[f * one.len()..(f + 1) * one.len()]);
            let mut r = vec![0.0; 6 * kin.loop_hinges().len()];
            kin.closure_residual_into(a, &mut r, &mut scratch).expect("valid");
            prop_assert_eq!(&r[..], &residuals[f * r.len()..(f + 1) * r.len()]);
            let mut m = vec![0.0; kin.n_hinges()];
            kin.fold_angles_into(&one, &mut m).expect("finite");
            prop_assert_eq!(&m[..], &measured[f * m.len()..(f + 1) * m.len()]);
        }
    }
}

#[test]
fn tree_is_bfs_shortest_path_with_hinge_tie_break() {
    let pat = bundled("sheet16");
    let kin = Kinematics::new(&pat, 0).expect("flat");
    // BFS depth of each tile equals its graph distance from the root.
    let mut depth = vec![usize::MAX; pat.n_tiles()];
    depth[0] = 0;
    for s in kin.tree() {
        depth[s.child] = depth[s.parent] + 1;
    }
    let mut dist = vec![usize::MAX; pat.n_tiles()];
    dist[0] = 0;
    for _ in 0..pat.n_tiles() {
        for h in pat.hinges() {
            let [a, b] = h.tiles;
            if dist[a] != usize::MAX {
                dist[b] = dist[b].min(dist[a] + 1);
            }
            if dist[b] != usize::MAX {
                dist[a] = dist[a].min(dist[b] + 1);
            }
        }
    }
    assert_eq!(depth, dist);
    assert_eq!(kin.tree().len(), pat.n_tiles() - 1);
    assert_eq!(kin.loop_hinges().len(), pat.n_hinges() - kin.tree().len());
    // The root's children come in increasing hinge order.
    let first: Vec<usize> = kin
        .tree()
        .iter()
        .filter(|s| s.parent == 0)
        .map(|s| s.hinge)
        .collect();
    assert!(first.windows(2).all(|w| w[0] < w[1]));
}

#[test]
fn miura_consistent_state_closes() {
    let pat = bundled("miura_8x8");
    let kin = Kinematics::new(&pat, 0).expect("flat");
    let angles = pat.hinge_fold_angles();
    let mut r = vec![0.0; 6 * kin.loop_hinges().len()];
    kin.closure_residual_into(&angles, &mut r, &mut kin.scratch())
        .expect("valid");
    assert!(
        r.iter().all(|x| x.abs() < 1e-9),
        "max {}",
        r.iter().fold(0.0f64, |m, x| m.max(x.abs()))
    );
    // A perturbed state does not.
    let mut bent = angles.clone();
    bent[kin.loop_hinges()[0]] += 0.1;
    kin.closure_residual_into(&bent, &mut r, &mut kin.scratch())
        .expect("valid");
    assert!(r.iter().any(|x| x.abs() > 1e-3));
}

#[test]
fn every_component_gets_its_lowest_tile_as_root() {
    // Two separate squares, each split into two triangles.
    let text = r#"{"vertices_coords":[[0,0],[1,0],[1,1],[0,1],[3,0],[4,0],[4,1],[3,1]],
        "faces_vertices":[[0,1,2],[0,2,3],[4,5,6],[4,6,7]]}"#;
    let pat = Pattern::from_fold_str(text, &ParseOptions::default()).expect("valid");
    let kin = Kinematics::new(&pat, 1).expect("flat");
    assert_eq!(kin.roots(), &[1, 2]);
    let coords = kin.fold(&[0.5, -0.5]).expect("valid");
    // Roots stay put.
    for v in [0, 2, 3, 4, 6, 5] {
        if pat.tile_vertices()[1].contains(&v) || pat.tile_vertices()[2].contains(&v) {
            assert!((coords[v] - pat.vertices()[v]).norm() < 1e-15, "vertex {v}");
        }
    }
}

mod reconstruct {
    use super::*;
    use crate::kinematics::ReconstructOptions;

    /// sheet16 hinges on the straight line through the centre with direction `dir`.
    fn line_hinges(pat: &Pattern, dir: Vec3) -> Vec<usize> {
        let c = Vec3::new(0.02, 0.02, 0.0);
        pat.hinges()
            .iter()
            .enumerate()
            .filter(|(_, h)| {
                h.axis_vertices
                    .iter()
                    .all(|&v| (pat.vertices()[v] - c).cross(&dir).norm() < 1e-12)
            })
            .map(|(k, _)| k)
            .collect()
    }

    #[test]
    fn consistent_states_are_kept_and_noisy_ones_closed_closer_to_truth() {
        let pat = bundled("sheet16");
        let kin = Kinematics::new(&pat, 0).expect("flat");
        let dirs = [
            Vec3::x(),
            Vec3::y(),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(1.0, -1.0, 0.0),
        ];
        let opts = ReconstructOptions::default();
        let (mut tree_err, mut rec_err, mut tree_ang, mut rec_ang) = (0.0, 0.0, 0.0, 0.0);
        let mut seed = 12345u64;
        let mut noise = || {
            // Box-Muller on a small LCG: deterministic and dependency-free.
            let mut u = || {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((seed >> 11) as f64 + 0.5) / (1u64 << 53) as f64
            };
            (-2.0 * u().ln()).sqrt() * (2.0 * PI * u()).cos()
        };
        for trial in 0..200 {
            let mut truth = vec![0.0; kin.n_hinges()];
            let on = line_hinges(&pat, dirs[trial % 4]);
            assert!(on.len() >= 2);
            let angle = (trial as f64 * 0.37).sin() * 2.5;
            for &k in &on {
                truth[k] = angle;
            }
            let mut out = vec![0.0; kin.n_hinges()];
            let report = kin
                .reconstruct_into(&truth, None, None, &mut out, &opts)
                .expect("ok");
            assert!(report.residual_before < 1e-12 && report.residual_after < 1e-12);
            assert!(out.iter().zip(&truth).all(|(a, b)| (a - b).abs() < 1e-9));

            let sigma = 2.0f64.to_radians();
            let measured: Vec<f64> = truth.iter().map(|t| t + sigma * noise()).collect();
            let report = kin
                .reconstruct_into(&measured, None, None, &mut out, &opts)
                .expect("ok");
            assert!(report.residual_before > 1e-4, "noise breaks closure");
            assert!(report.residual_after < 1e-6, "trial {trial}: {report:?}");
            let truth_xyz = kin.fold(&truth).expect("ok");
            let vertex_rms = |a: &[f64]| {
                let xyz = kin.fold(a).expect("ok");
                (xyz.iter()
                    .zip(&truth_xyz)
                    .map(|(p, q)| (p - q).norm_squared())
                    .sum::<f64>()
                    / xyz.len() as f64)
                    .sqrt()
            };
            let angle_rms = |a: &[f64]| {
                (a.iter().zip(&truth).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / a.len() as f64).sqrt()
            };
            tree_err += vertex_rms(&measured);
            rec_err += vertex_rms(&out);
            tree_ang += angle_rms(&measured);
            rec_ang += angle_rms(&out);
        }
        eprintln!(
            "vertex RMS tree {:.3} mm, consistent {:.3} mm; angle RMS tree {:.3} deg, consistent {:.3} deg",
            tree_err / 200.0 * 1e3,
            rec_err / 200.0 * 1e3,
            (tree_ang / 200.0).to_degrees(),
            (rec_ang / 200.0).to_degrees()
        );
        assert!(rec_err < tree_err && rec_ang < tree_ang);
    }
}
