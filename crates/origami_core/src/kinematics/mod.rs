//! Tile-chain kinematics (paper section 3.1, eq. 1-4), generalised to any planar polygonal tiles.
//!
//! - [`Kinematics::new`] builds the BFS spanning tree of the tile graph from a root tile, shortest path
//!   first, ties broken by the lower hinge index; every other connected component gets its lowest tile as
//!   root. [`Kinematics::tree`] lists the steps (parent, child, hinge) in BFS order.
//! - Forward: [`Kinematics::fold`] / [`Kinematics::fold_into`] give vertex coordinates,
//!   [`Kinematics::poses_into`] the `world_from_tile` poses; the `*_batch` variants run many frames on all
//!   cores (rayon).
//! - Inverse: [`Kinematics::fold_angles`] measures signed fold angles from folded coordinates.
//! - Loops: [`Kinematics::closure_residual_into`] says how far the angles of the hinges outside the tree
//!   are from a consistent rigid state.
//!
//! The hinge rule: with face A's counter-clockwise order running along the hinge from u to v, face B is
//! its flat position rotated by `-angle` about the axis from u to v. A valley (positive) fold therefore
//! turns the child toward the parent's +normal side.

mod forward;
mod kernel;
pub use forward::Scratch;
pub use inverse::measured_fold_angles;
pub use reconstruct::{ReconstructOptions, ReconstructReport};
mod inverse;
mod reconstruct;

use std::collections::VecDeque;

use crate::math::Vec3;
use crate::pattern::Pattern;
use kernel::Joint;

/// Errors of the kinematics domain.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KinematicsError {
    /// The root tile index does not exist.
    #[error("root tile {root} is out of range (the pattern has {n_tiles} tiles)")]
    RootOutOfRange {
        /// Requested root.
        root: usize,
        /// Number of tiles.
        n_tiles: usize,
    },
    /// The pattern is not a flat crease pattern.
    #[error("the pattern is not flat: vertex {vertex} is {distance_m:.3e} m off the sheet's plane; kinematics needs the flat crease pattern (load its creasePattern frame)")]
    NotFlat {
        /// The first vertex found off the plane.
        vertex: usize,
        /// Its distance from the plane of face 0, metres.
        distance_m: f64,
    },
    /// An input array has the wrong length.
    #[error("{what}: expected {expected} values, found {found}")]
    Length {
        /// What the array is.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Actual length.
        found: usize,
    },
    /// An input value is NaN or infinite.
    #[error("{what} {index}{} is not finite ({value})", frame.map(|f| format!(" in frame {f}")).unwrap_or_default())]
    NonFinite {
        /// What the value is ("angle of hinge", "coordinate of vertex").
        what: &'static str,
        /// Its index.
        index: usize,
        /// The frame of a batch, if any.
        frame: Option<usize>,
        /// The value.
        value: f64,
    },
}

/// One step of the spanning tree: `child` is placed from `parent` through `hinge`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TreeStep {
    /// Parent tile (already placed).
    pub parent: usize,
    /// Child tile.
    pub child: usize,
    /// Hinge joining them.
    pub hinge: usize,
}

/// Forward and inverse tile-chain kinematics of one pattern.
#[derive(Debug, Clone)]
pub struct Kinematics {
    n_vertices: usize,
    n_tiles: usize,
    n_hinges: usize,
    roots: Vec<usize>,
    steps: Vec<TreeStep>,
    joints: Vec<Joint>,
    tile_order: Vec<usize>,
    tile_parent: Vec<Option<usize>>,
    tile_hinge: Vec<Option<usize>>,
    /// The loops of tiles around the interior vertices, for reconstruction.
    vertex_loops: Vec<reconstruct::VertexLoop>,
    loop_hinges: Vec<usize>,
    loop_joints: Vec<Joint>,
    loop_tiles: Vec<[usize; 2]>,
    loop_midpoints: Vec<Vec3>,
    vertex_tile: Vec<usize>,
    /// Each tile's position in `tile_order`. Poses are stored in that order, so the composition loop
    /// reads parents and writes children almost sequentially.
    rank: Vec<usize>,
    /// Per step, the ranks of its parent and child.
    step_ranks: Vec<(usize, usize)>,
    /// Per hinge, the step it drives (`usize::MAX` for loop hinges): angles are read in hinge order,
    /// which streams the caller's array instead of gathering from it.
    hinge_step: Vec<usize>,
    /// Vertices grouped by the rank of the tile that places them: rank r owns
    /// `owned[owned_start[r]..owned_start[r + 1]]`, so they are read in the order tiles are placed.
    owned_start: Vec<usize>,
    owned: Vec<Vec3>,
    /// Where each vertex sits in `owned`: vertices are computed in placement order, then copied out in
    /// vertex order, so the caller's array is written sequentially.
    vertex_slot: Vec<usize>,
    // For the inverse.
    faces: Vec<Vec<usize>>,
    hinge_faces: Vec<[usize; 2]>,
    hinge_axis: Vec<[usize; 2]>,
    hinge_pi_sign: Vec<f64>,
}

impl Kinematics {
    /// Builds the spanning tree from `root` (a tile index) and precomputes every hinge.
    pub fn new(pattern: &Pattern, root: usize) -> Result<Self, KinematicsError> {
        let n_tiles = pattern.n_tiles();
        if root >= n_tiles {
            return Err(KinematicsError::RootOutOfRange { root, n_tiles });
        }
        if pattern.flat_normal().is_none() {
            let (vertex, distance_m) = off_plane(pattern);
            return Err(KinematicsError::NotFlat { vertex, distance_m });
        }
        let hinges = pattern.hinges();
        let mut adjacency: Vec<Vec<(usize, usize)>> = vec![Vec::new(); n_tiles];
        for (k, h) in hinges.iter().enumerate() {
            adjacency[h.tiles[0]].push((k, h.tiles[1]));
            adjacency[h.tiles[1]].push((k, h.tiles[0]));
        }
        // Hinges are pushed in increasing index, so each list is already in tie-break order.
        let mut tile_parent = vec![None; n_tiles];
        let mut tile_hinge = vec![None; n_tiles];
        let mut visited = vec![false; n_tiles];
        let mut in_tree = vec![false; hinges.len()];
        let mut roots = Vec::new();
        let mut steps = Vec::new();
        let mut tile_order = Vec::with_capacity(n_tiles);
        let starts = std::iter::once(root).chain((0..n_tiles).filter(|&t| t != root));
        for start in starts {
            if visited[start] {
                continue;
            }
            roots.push(start);
            visited[start] = true;
            tile_order.push(start);
            let mut queue = VecDeque::from([start]);
            while let Some(t) = queue.pop_front() {
                for &(k, n) in &adjacency[t] {
                    if !visited[n] {
                        visited[n] = true;
                        in_tree[k] = true;
                        tile_parent[n] = Some(t);
                        tile_hinge[n] = Some(k);
                        steps.push(TreeStep {
                            parent: t,
                            child: n,
                            hinge: k,
                        });
                        tile_order.push(n);
                        queue.push_back(n);
                    }
                }
            }
        }
        let joints = steps
            .iter()
            .map(|s| Joint::new(pattern, s.hinge, hinges[s.hinge].tiles[0] == s.parent))
            .collect();
        let loop_hinges: Vec<usize> = (0..hinges.len()).filter(|&k| !in_tree[k]).collect();
        let normal = pattern.flat_normal().unwrap_or_else(Vec3::z);
        let vertex_loops = reconstruct::vertex_loops(pattern, &normal);
        let loop_joints = loop_hinges
            .iter()
            .map(|&k| Joint::new(pattern, k, true))
            .collect();
        let loop_tiles = loop_hinges.iter().map(|&k| hinges[k].tiles).collect();
        let loop_midpoints = loop_hinges
            .iter()
            .map(|&k| {
                let [a, b] = hinges[k].axis_vertices;
                (pattern.vertices()[a] + pattern.vertices()[b]) * 0.5
            })
            .collect();

        let mut rank = vec![0; n_tiles];
        for (i, &t) in tile_order.iter().enumerate() {
            rank[t] = i;
        }
        let mut vertex_tile = vec![usize::MAX; pattern.n_vertices()];
        for (t, vs) in pattern.tile_vertices().iter().enumerate() {
            for &v in vs {
                if vertex_tile[v] == usize::MAX || rank[t] < rank[vertex_tile[v]] {
                    vertex_tile[v] = t;
                }
            }
        }
        // A vertex on no face stays where the flat pattern has it: give it the first root's frame.
        for vt in vertex_tile.iter_mut() {
            if *vt == usize::MAX {
                *vt = root;
            }
        }
        let mut owned_start = vec![0; n_tiles + 1];
        for &t in &vertex_tile {
            owned_start[rank[t] + 1] += 1;
        }
        for r in 0..n_tiles {
            owned_start[r + 1] += owned_start[r];
        }
        let mut fill = owned_start.clone();
        let mut owned = vec![Vec3::zeros(); vertex_tile.len()];
        let mut vertex_slot = vec![0; vertex_tile.len()];
        for (v, &t) in vertex_tile.iter().enumerate() {
            owned[fill[rank[t]]] = pattern.vertices()[v];
            vertex_slot[v] = fill[rank[t]];
            fill[rank[t]] += 1;
        }
        let step_ranks = steps.iter().map(|s| (rank[s.parent], rank[s.child])).collect();
        let mut hinge_step = vec![usize::MAX; hinges.len()];
        for (i, s) in steps.iter().enumerate() {
            hinge_step[s.hinge] = i;
        }
        let hinge_pi_sign = hinges.iter().map(inverse::pi_sign).collect();
        Ok(Kinematics {
            n_vertices: pattern.n_vertices(),
            n_tiles,
            n_hinges: hinges.len(),
            roots,
            steps,
            joints,
            tile_order,
            tile_parent,
            tile_hinge,
            vertex_loops,
            loop_hinges,
            loop_joints,
            loop_tiles,
            loop_midpoints,
            vertex_tile,
            rank,
            step_ranks,
            hinge_step,
            owned_start,
            owned,
            vertex_slot,
            faces: pattern.faces().to_vec(),
            hinge_faces: hinges.iter().map(|h| h.faces).collect(),
            hinge_axis: hinges.iter().map(|h| h.axis_vertices).collect(),
            hinge_pi_sign,
        })
    }

    /// Number of vertices.
    pub fn n_vertices(&self) -> usize {
        self.n_vertices
    }
    /// Number of tiles.
    pub fn n_tiles(&self) -> usize {
        self.n_tiles
    }
    /// Number of hinges.
    pub fn n_hinges(&self) -> usize {
        self.n_hinges
    }
    /// One root tile per connected component: the requested root first, then each other component's
    /// lowest tile.
    pub fn roots(&self) -> &[usize] {
        &self.roots
    }
    /// The spanning tree's steps in BFS order.
    pub fn tree(&self) -> &[TreeStep] {
        &self.steps
    }
    /// Tiles in the order the BFS placed them.
    pub fn tile_order(&self) -> &[usize] {
        &self.tile_order
    }
    /// Each tile's parent in the tree (`None` for roots).
    pub fn tile_parent(&self) -> &[Option<usize>] {
        &self.tile_parent
    }
    /// The hinge that places each tile (`None` for roots).
    pub fn tile_hinge(&self) -> &[Option<usize>] {
        &self.tile_hinge
    }
    /// Hinges outside the tree, ascending: each closes a loop.
    pub fn loop_hinges(&self) -> &[usize] {
        &self.loop_hinges
    }
    /// The tile each vertex's folded position is taken from (the one nearest the root in BFS order).
    pub fn vertex_tiles(&self) -> &[usize] {
        &self.vertex_tile
    }

    /// Checks a batch of `frames` angle rows: length and finiteness.
    fn check_angles(&self, angles: &[f64], frames: Option<usize>) -> Result<(), KinematicsError> {
        check_values(
            angles,
            self.n_hinges,
            frames,
            "angles (one per hinge)",
            "angle of hinge",
        )
    }

    /// Checks a batch of coordinate rows (3 values per vertex).
    fn check_coords(&self, coords: &[f64], frames: Option<usize>) -> Result<(), KinematicsError> {
        check_values(
            coords,
            3 * self.n_vertices,
            frames,
            "coords (3 per vertex)",
            "coordinate of vertex",
        )
        .map_err(|e| match e {
            KinematicsError::NonFinite {
                what,
                index,
                frame,
                value,
            } => KinematicsError::NonFinite {
                what,
                index: index / 3,
                frame,
                value,
            },
            other => other,
        })
    }
}

/// Whether no value is NaN or infinite: a branch-free test on the exponent bits, in chunks the compiler
/// vectorises, since it runs on every call.
fn all_finite(values: &[f64]) -> bool {
    const EXPONENT: u64 = 0x7ff0_0000_0000_0000;
    values.chunks(16).all(|c| {
        c.iter()
            .fold(0u64, |acc, v| acc | u64::from(v.to_bits() & EXPONENT == EXPONENT))
            == 0
    })
}

fn check_values(
    values: &[f64],
    row: usize,
    frames: Option<usize>,
    what: &'static str,
    item: &'static str,
) -> Result<(), KinematicsError> {
    let expected = row * frames.unwrap_or(1);
    if values.len() != expected {
        return Err(KinematicsError::Length {
            what,
            expected,
            found: values.len(),
        });
    }
    if all_finite(values) {
        return Ok(());
    }
    if let Some((i, &value)) = values.iter().enumerate().find(|(_, a)| !a.is_finite()) {
        let (frame, index) = i.checked_div(row).map_or((0, i), |f| (f, i % row));
        return Err(KinematicsError::NonFinite {
            what: item,
            index,
            frame: frames.map(|_| frame),
            value,
        });
    }
    Ok(())
}

fn off_plane(pattern: &Pattern) -> (usize, f64) {
    let face = &pattern.faces()[0];
    let vs = pattern.vertices();
    let n = crate::math::newell_normal(face.iter().map(|&v| &vs[v])).normalize();
    let origin = vs[face[0]];
    vs.iter()
        .enumerate()
        .map(|(i, v)| (i, (v - origin).dot(&n).abs()))
        .fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a })
}

#[cfg(test)]
pub(crate) mod tests;
