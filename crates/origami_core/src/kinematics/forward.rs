//! Forward kinematics: fold angles to `world_from_tile` poses and vertex coordinates, one frame or a batch.

use rayon::prelude::*;

use super::kernel::{self, Pose, IDENTITY};
use super::{Kinematics, KinematicsError};
use crate::math::{Rigid, Vec3};

/// Reusable buffers for one thread's frames, so hot loops do not allocate.
#[derive(Debug, Clone, Default)]
pub struct Scratch {
    step_angles: Vec<f64>,
    sin: Vec<f64>,
    cos: Vec<f64>,
    poses: Vec<Pose>,
    placed: Vec<[f64; 3]>,
}

impl Kinematics {
    /// Buffers sized for this pattern.
    pub fn scratch(&self) -> Scratch {
        let n = self.steps.len();
        Scratch {
            step_angles: vec![0.0; n],
            sin: vec![0.0; n],
            cos: vec![1.0; n],
            poses: vec![IDENTITY; self.n_tiles],
            placed: vec![[0.0; 3]; self.n_vertices],
        }
    }

    /// Poses from checked angles into the scratch buffers, and, with `out`, each tile's own vertices
    /// written as soon as its pose is known. Dispatches to the AVX2 + FMA build where the CPU has it.
    pub(super) fn compose(&self, angles: &[f64], scratch: &mut Scratch, out: Option<&mut [f64]>) {
        #[cfg(target_arch = "x86_64")]
        if kernel::has_fma() {
            // SAFETY: the CPU supports the features this build of the loop is compiled for.
            unsafe { self.compose_fma(angles, scratch, out) };
            return;
        }
        self.compose_generic::<false>(angles, scratch, out);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn compose_fma(&self, angles: &[f64], scratch: &mut Scratch, out: Option<&mut [f64]>) {
        self.compose_generic::<true>(angles, scratch, out);
    }

    /// Gathers the tree's angles, takes all sines and cosines in one vectorised pass, then composes down
    /// the tree in BFS order.
    #[inline(always)]
    fn compose_generic<const FMA: bool>(
        &self,
        angles: &[f64],
        scratch: &mut Scratch,
        out: Option<&mut [f64]>,
    ) {
        let Scratch {
            step_angles,
            sin,
            cos,
            poses,
            placed,
        } = scratch;
        for (&a, &step) in angles.iter().zip(&self.hinge_step) {
            if let Some(slot) = step_angles.get_mut(step) {
                *slot = a;
            }
        }
        kernel::sin_cos_slice::<FMA>(step_angles, sin, cos);
        let with_vertices = out.is_some();
        for &r in &self.roots {
            poses[self.rank[r]] = IDENTITY;
            if with_vertices {
                self.place_vertices::<FMA>(self.rank[r], &IDENTITY, placed);
            }
        }
        let steps = self
            .step_ranks
            .iter()
            .zip(&self.joints)
            .zip(sin.iter())
            .zip(cos.iter());
        for (((&(parent, child), joint), &s), &c) in steps {
            let pose = kernel::place::<FMA>(joint, &poses[parent], s, c);
            if with_vertices {
                self.place_vertices::<FMA>(child, &pose, placed);
            }
            poses[child] = pose;
        }
        if let Some(out) = out {
            for (o, &slot) in out.chunks_exact_mut(3).zip(&self.vertex_slot) {
                o.copy_from_slice(&placed[slot]);
            }
        }
    }

    /// Writes the vertices that the tile of rank `rank` places (a plain function, not a closure, so that
    /// it inlines into the FMA build).
    #[inline(always)]
    fn place_vertices<const FMA: bool>(&self, rank: usize, pose: &Pose, placed: &mut [[f64; 3]]) {
        let range = self.owned_start[rank]..self.owned_start[rank + 1];
        for (q, p) in placed[range.clone()].iter_mut().zip(&self.owned[range]) {
            *q = kernel::apply::<FMA>(pose, p);
        }
    }

    /// `world_from_tile` for every tile, for one frame of fold angles.
    ///
    /// `angles`: (H,) rad. `poses`: (n_tiles,) output.
    pub fn poses_into(
        &self,
        angles: &[f64],
        poses: &mut [Rigid],
        scratch: &mut Scratch,
    ) -> Result<(), KinematicsError> {
        self.check_angles(angles, None)?;
        check_len("poses (one per tile)", self.n_tiles, poses.len())?;
        self.compose(angles, scratch, None);
        for (p, &r) in poses.iter_mut().zip(&self.rank) {
            *p = kernel::to_rigid(&scratch.poses[r]);
        }
        Ok(())
    }

    /// `world_from_tile` for one frame as row-major 4x4 matrices.
    ///
    /// `angles`: (H,) rad. `out`: (n_tiles * 16,), row-major (n_tiles, 4, 4).
    pub fn tile_poses_into(
        &self,
        angles: &[f64],
        out: &mut [f64],
        scratch: &mut Scratch,
    ) -> Result<(), KinematicsError> {
        self.check_angles(angles, None)?;
        check_len("out (16 per tile)", 16 * self.n_tiles, out.len())?;
        self.compose(angles, scratch, None);
        self.write_homogeneous(&scratch.poses, out);
        Ok(())
    }

    /// Writes rank-ordered poses as 4x4 matrices in tile order.
    fn write_homogeneous(&self, poses: &[Pose], out: &mut [f64]) {
        for (m, &r) in out.chunks_exact_mut(16).zip(&self.rank) {
            let p = &poses[r];
            m.copy_from_slice(&[
                p[0], p[1], p[2], p[9], p[3], p[4], p[5], p[10], p[6], p[7], p[8], p[11], 0.0, 0.0, 0.0, 1.0,
            ]);
        }
    }

    /// The pose of `tile` in the last frame composed into `scratch`.
    pub(super) fn pose_of(&self, scratch: &Scratch, tile: usize) -> Pose {
        scratch.poses[self.rank[tile]]
    }

    /// Vertex coordinates for one frame of fold angles, into a flat buffer.
    ///
    /// `angles`: (H,) rad. `out`: (V * 3,) metres, the world frame of the root tile.
    pub fn fold_into(
        &self,
        angles: &[f64],
        out: &mut [f64],
        scratch: &mut Scratch,
    ) -> Result<(), KinematicsError> {
        self.check_angles(angles, None)?;
        check_len("out (3 per vertex)", 3 * self.n_vertices, out.len())?;
        self.compose(angles, scratch, Some(out));
        Ok(())
    }

    /// Vertex coordinates for one frame: (H,) rad in, (V,) points out, metres.
    pub fn fold(&self, angles: &[f64]) -> Result<Vec<Vec3>, KinematicsError> {
        let mut flat = vec![0.0; 3 * self.n_vertices];
        self.fold_into(angles, &mut flat, &mut self.scratch())?;
        Ok(flat
            .chunks_exact(3)
            .map(|c| Vec3::new(c[0], c[1], c[2]))
            .collect())
    }

    /// `world_from_tile` for one frame: (H,) rad in, (n_tiles,) poses out.
    pub fn tile_poses(&self, angles: &[f64]) -> Result<Vec<Rigid>, KinematicsError> {
        let mut poses = vec![Rigid::identity(); self.n_tiles];
        self.poses_into(angles, &mut poses, &mut self.scratch())?;
        Ok(poses)
    }

    /// Vertex coordinates for a batch of frames, on all threads of the current rayon pool.
    ///
    /// `frames`: T. `angles`: (T * H,) rad, row-major (T, H). `out`: (T * V * 3,) metres, row-major (T, V, 3).
    pub fn fold_batch(&self, frames: usize, angles: &[f64], out: &mut [f64]) -> Result<(), KinematicsError> {
        self.par_frames(
            frames,
            angles,
            out,
            3 * self.n_vertices,
            "out (T * V * 3)",
            |a, s, o| self.compose(a, s, Some(o)),
        )
    }

    /// `world_from_tile` for a batch of frames as row-major 4x4 matrices, on all threads.
    ///
    /// `frames`: T. `angles`: (T * H,) rad. `out`: (T * n_tiles * 16,), row-major (T, n_tiles, 4, 4).
    pub fn tile_poses_batch(
        &self,
        frames: usize,
        angles: &[f64],
        out: &mut [f64],
    ) -> Result<(), KinematicsError> {
        self.par_frames(
            frames,
            angles,
            out,
            16 * self.n_tiles,
            "out (T * n_tiles * 16)",
            |a, s, o| {
                self.compose(a, s, None);
                self.write_homogeneous(&s.poses, o);
            },
        )
    }

    /// Checks a batch of angle frames and its output, then runs `per_frame(angles, scratch, out_row)` for
    /// every frame on the current rayon pool, one scratch per worker.
    pub(super) fn par_frames(
        &self,
        frames: usize,
        angles: &[f64],
        out: &mut [f64],
        row: usize,
        what: &'static str,
        per_frame: impl Fn(&[f64], &mut Scratch, &mut [f64]) + Sync,
    ) -> Result<(), KinematicsError> {
        self.check_angles(angles, Some(frames))?;
        check_len(what, frames * row, out.len())?;
        if row == 0 {
            return Ok(());
        }
        let h = self.n_hinges;
        out.par_chunks_mut(row).enumerate().for_each_init(
            || self.scratch(),
            |s, (f, o)| per_frame(&angles[f * h..(f + 1) * h], s, o),
        );
        Ok(())
    }
}

pub(super) fn check_len(what: &'static str, expected: usize, found: usize) -> Result<(), KinematicsError> {
    if expected == found {
        Ok(())
    } else {
        Err(KinematicsError::Length {
            what,
            expected,
            found,
        })
    }
}
