//! Forward kinematics: fold angles to `world_from_tile` poses and vertex coordinates, one frame or a batch.

use rayon::prelude::*;

use super::{Kinematics, KinematicsError};
use crate::math::{Rigid, Vec3};

/// Reusable buffers for one thread's frames, so hot loops do not allocate.
#[derive(Debug, Clone, Default)]
pub struct Scratch {
    sincos: Vec<(f64, f64)>,
    poses: Vec<Rigid>,
}

impl Scratch {
    pub(super) fn buffers(&mut self) -> (&mut [(f64, f64)], &mut [crate::math::Rigid]) {
        (&mut self.sincos, &mut self.poses)
    }
}

impl Kinematics {
    /// Buffers sized for this pattern.
    pub fn scratch(&self) -> Scratch {
        Scratch {
            sincos: vec![(0.0, 1.0); self.steps.len()],
            poses: vec![Rigid::identity(); self.n_tiles],
        }
    }

    /// Poses from checked angles: all sines and cosines in one pass, then composition down the tree.
    #[inline]
    pub(super) fn compose(&self, angles: &[f64], sincos: &mut [(f64, f64)], poses: &mut [Rigid]) {
        for (sc, step) in sincos.iter_mut().zip(&self.steps) {
            *sc = angles[step.hinge].sin_cos();
        }
        for &r in &self.roots {
            poses[r] = Rigid::identity();
        }
        for ((step, joint), &(s, c)) in self.steps.iter().zip(&self.joints).zip(sincos.iter()) {
            let parent = poses[step.parent];
            poses[step.child] = parent.compose(&joint.local(s, c));
        }
    }

    #[inline]
    fn write_vertices(&self, poses: &[Rigid], out: &mut [f64]) {
        for ((o, p), &t) in out
            .chunks_exact_mut(3)
            .zip(&self.flat)
            .zip(&self.vertex_tile)
        {
            let q = poses[t].apply(p);
            o.copy_from_slice(q.as_slice());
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
        self.compose(angles, &mut scratch.sincos, poses);
        Ok(())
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
        self.compose(angles, &mut scratch.sincos, &mut scratch.poses);
        self.write_vertices(&scratch.poses, out);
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
    pub fn fold_batch(
        &self,
        frames: usize,
        angles: &[f64],
        out: &mut [f64],
    ) -> Result<(), KinematicsError> {
        let row = 3 * self.n_vertices;
        self.check_angles(angles, Some(frames))?;
        check_len("out (T * V * 3)", frames * row, out.len())?;
        if row == 0 {
            return Ok(());
        }
        out.par_chunks_mut(row)
            .enumerate()
            .map(|(f, o)| (o, &angles[f * self.n_hinges..(f + 1) * self.n_hinges]))
            .for_each_init(
                || self.scratch(),
                |s, (o, a)| {
                    self.compose(a, &mut s.sincos, &mut s.poses);
                    self.write_vertices(&s.poses, o);
                },
            );
        Ok(())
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
        let row = 16 * self.n_tiles;
        self.check_angles(angles, Some(frames))?;
        check_len("out (T * n_tiles * 16)", frames * row, out.len())?;
        if row == 0 {
            return Ok(());
        }
        out.par_chunks_mut(row)
            .enumerate()
            .map(|(f, o)| (o, &angles[f * self.n_hinges..(f + 1) * self.n_hinges]))
            .for_each_init(
                || self.scratch(),
                |s, (o, a)| {
                    self.compose(a, &mut s.sincos, &mut s.poses);
                    for (m, p) in o.chunks_exact_mut(16).zip(&s.poses) {
                        m.copy_from_slice(&p.to_homogeneous());
                    }
                },
            );
        Ok(())
    }
}

pub(super) fn check_len(
    what: &'static str,
    expected: usize,
    found: usize,
) -> Result<(), KinematicsError> {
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
