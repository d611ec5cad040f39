//! The inverse direction: fold angles measured from folded coordinates, and the loop-closure residual of
//! the hinges outside the spanning tree.

use std::f64::consts::PI;

use rayon::prelude::*;

use super::forward::{check_len, Scratch};
use super::kernel::{place, to_rigid};
use super::{Kinematics, KinematicsError};
use crate::math::{newell_normal, rotation_vector, Vec3};
use crate::pattern::{Assignment, Hinge, Pattern};

/// Within this of +/-pi a measured fold angle takes its sign from the assignment: flat-folded faces give
/// no sign of their own.
const PI_SIGN_TOL: f64 = 1e-9;

/// Signed fold angle between faces with (unnormalised) normals `na`, `nb` about `axis` (u to v as face a
/// runs), rad in [-pi, pi]; `pi_sign` decides the sign at +/-pi.
#[inline]
fn dihedral(na: &Vec3, nb: &Vec3, axis: &Vec3, pi_sign: f64) -> f64 {
    let angle = -na.cross(nb).dot(axis).atan2(na.dot(nb) * axis.norm());
    // Near +/-pi the sine term is rounding noise, so the measured sign means nothing.
    if PI - angle.abs() < PI_SIGN_TOL {
        PI * pi_sign
    } else {
        angle
    }
}

/// The sign a fold angle of exactly +/-pi takes for a hinge: V positive, M negative, else the file's sign.
pub(super) fn pi_sign(h: &Hinge) -> f64 {
    match h.assignment {
        Assignment::Mountain => -1.0,
        Assignment::Valley => 1.0,
        _ if h.fold_angle < 0.0 => -1.0,
        _ => 1.0,
    }
}

/// Fold angles of a pattern's own coordinates (a folded form), (H,) rad. Needs no flat pattern and no tree.
pub fn measured_fold_angles(pattern: &Pattern) -> Vec<f64> {
    let vs = pattern.vertices();
    let normal = |f: usize| newell_normal(pattern.faces()[f].iter().map(|&v| &vs[v]));
    pattern
        .hinges()
        .iter()
        .map(|h| {
            let [u, v] = h.axis_vertices;
            dihedral(
                &normal(h.faces[0]),
                &normal(h.faces[1]),
                &(vs[v] - vs[u]),
                pi_sign(h),
            )
        })
        .collect()
}

impl Kinematics {
    /// Signed fold angles measured from folded vertex coordinates.
    ///
    /// `coords`: (V * 3,) metres. `out`: (H,) rad in [-pi, pi]. At +/-pi the sign follows the
    /// assignment (V positive, M negative, otherwise the file's fold angle).
    pub fn fold_angles_into(&self, coords: &[f64], out: &mut [f64]) -> Result<(), KinematicsError> {
        self.check_coords(coords, None)?;
        check_len("out (one per hinge)", self.n_hinges, out.len())?;
        self.measure(coords, out);
        Ok(())
    }

    /// Signed fold angles from folded points: (V,) points in, (H,) rad out.
    pub fn fold_angles(&self, coords: &[Vec3]) -> Result<Vec<f64>, KinematicsError> {
        let flat: Vec<f64> = coords.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
        let mut out = vec![0.0; self.n_hinges];
        self.fold_angles_into(&flat, &mut out)?;
        Ok(out)
    }

    /// [`Kinematics::fold_angles_into`] for a batch: `coords` (T * V * 3,), `out` (T * H,), on all threads.
    pub fn fold_angles_batch(
        &self,
        frames: usize,
        coords: &[f64],
        out: &mut [f64],
    ) -> Result<(), KinematicsError> {
        self.check_coords(coords, Some(frames))?;
        check_len("out (T * H)", frames * self.n_hinges, out.len())?;
        if self.n_hinges == 0 {
            return Ok(());
        }
        let row = 3 * self.n_vertices;
        out.par_chunks_mut(self.n_hinges)
            .enumerate()
            .for_each(|(f, o)| self.measure(&coords[f * row..(f + 1) * row], o));
        Ok(())
    }

    fn measure(&self, coords: &[f64], out: &mut [f64]) {
        let point = |v: usize| Vec3::new(coords[3 * v], coords[3 * v + 1], coords[3 * v + 2]);
        let normal = |f: usize| {
            let pts: Vec<Vec3> = self.faces[f].iter().map(|&v| point(v)).collect();
            newell_normal(pts.iter())
        };
        for (k, o) in out.iter_mut().enumerate() {
            let [fa, fb] = self.hinge_faces[k];
            let (na, nb) = (normal(fa), normal(fb));
            let [u, v] = self.hinge_axis[k];
            *o = dihedral(&na, &nb, &(point(v) - point(u)), self.hinge_pi_sign[k]);
        }
    }

    /// How far the angles of the hinges outside the tree are from a consistent rigid state.
    ///
    /// For loop hinge `l` (see [`Kinematics::loop_hinges`]) joining tiles a and b, the tree places b; the
    /// hinge's own angle places b from a. Row `l` of `out` is the rotation vector (rad, world frame) taking
    /// the second placement to the first, then the displacement (m, world frame) of the hinge's midpoint
    /// between them. `angles`: (H,) rad. `out`: (L * 6,). All zero on consistent states; empty on trees.
    pub fn closure_residual_into(
        &self,
        angles: &[f64],
        out: &mut [f64],
        scratch: &mut Scratch,
    ) -> Result<(), KinematicsError> {
        self.check_angles(angles, None)?;
        check_len("out (6 per loop hinge)", 6 * self.loop_hinges.len(), out.len())?;
        self.residual(angles, out, scratch);
        Ok(())
    }

    /// [`Kinematics::closure_residual_into`] for a batch: `angles` (T * H,), `out` (T * L * 6,).
    pub fn closure_residual_batch(
        &self,
        frames: usize,
        angles: &[f64],
        out: &mut [f64],
    ) -> Result<(), KinematicsError> {
        let row = 6 * self.loop_hinges.len();
        self.par_frames(frames, angles, out, row, "out (T * L * 6)", |a, s, o| {
            self.residual(a, o, s)
        })
    }

    pub(super) fn residual(&self, angles: &[f64], out: &mut [f64], scratch: &mut Scratch) {
        self.compose(angles, scratch, None);
        for (l, o) in out.chunks_exact_mut(6).enumerate() {
            let [a, b] = self.loop_tiles[l];
            let (s, c) = angles[self.loop_hinges[l]].sin_cos();
            let by_hinge = to_rigid(&place::<false>(
                &self.loop_joints[l],
                &self.pose_of(scratch, a),
                s,
                c,
            ));
            let by_tree = to_rigid(&self.pose_of(scratch, b));
            let w = rotation_vector(&(by_tree.rotation * by_hinge.rotation.transpose()));
            let m = &self.loop_midpoints[l];
            let d = by_tree.apply(m) - by_hinge.apply(m);
            o[..3].copy_from_slice(w.as_slice());
            o[3..].copy_from_slice(d.as_slice());
        }
    }
}
