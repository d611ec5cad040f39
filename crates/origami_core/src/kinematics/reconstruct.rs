//! Consistent reconstruction: measured fold angles projected onto the loop-closure constraints.
//!
//! The paper places every tile along one BFS route and ignores the sensors on hinges outside the tree,
//! whose readings contradict the tree wherever there are interior vertices. Here all readings count: the
//! angles nearest the measurements (weighted least squares) that close every loop, found by Gauss-Newton
//! on [`Kinematics::closure_residual_into`]. Each iteration linearises the residual with its exact
//! Jacobian at closure (hinge twists in the world frame, common ancestors cancelling) and solves the
//! minimum-norm correction by conjugate gradients on `(A A^T + mu I) y = b`, so the cost grows with the
//! number of loop entries, not with a dense matrix. Warm-starting from the previous frame keeps it to a
//! couple of iterations per frame.

use super::forward::Scratch;
use super::kernel::{place, to_rigid};
use super::{Kinematics, KinematicsError};
use crate::math::{rotation_vector, skew, Rigid, Vec3};

/// A warm start further than this from the measurement on any hinge is ignored.
pub const WARM_START_RANGE_RAD: f64 = 0.2;

/// Settings of [`Kinematics::reconstruct_into`].
#[derive(Debug, Clone, Copy)]
pub struct ReconstructOptions {
    /// Gauss-Newton iterations at most.
    pub max_iterations: usize,
    /// Stop when the closure residual's norm (rad, displacements divided by the sheet's size) is below.
    pub tolerance: f64,
    /// ... and the last step moved no hinge by more than this in total (rad, 2-norm). The constrained
    /// Gauss-Newton step converges linearly along the constraints, so this is what ends most solves.
    pub step_tolerance: f64,
    /// Conjugate-gradient iterations at most per Gauss-Newton step.
    pub max_cg_iterations: usize,
}

impl Default for ReconstructOptions {
    fn default() -> Self {
        Self {
            max_iterations: 30,
            tolerance: 1e-8,
            step_tolerance: 1e-6,
            max_cg_iterations: 500,
        }
    }
}

/// What one reconstruction did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReconstructReport {
    /// Closure residual norm of the measured angles (rad; displacements divided by the sheet's size).
    pub residual_before: f64,
    /// Closure residual norm of the result, same units.
    pub residual_after: f64,
    /// Gauss-Newton iterations taken.
    pub iterations: usize,
}

/// One loop's Jacobian: its 6 rows (rotation, scaled displacement) against the hinges it involves.
struct LoopRows {
    entries: Vec<(usize, [f64; 6])>,
}

impl Kinematics {
    /// The consistent angles nearest the measured ones.
    ///
    /// `measured`: (H,) rad. `weights`: (H,) >= 0, one per hinge (None: all 1); a larger weight trusts
    /// that sensor more, 0 leaves a hinge free. `initial`: (H,) starting point (None: the measurement),
    /// for warm starts, used only within [`WARM_START_RANGE_RAD`] of the measurement. `out`: (H,) rad. Hinges in no loop come out equal to their measurement.
    pub fn reconstruct_into(
        &self,
        measured: &[f64],
        weights: Option<&[f64]>,
        initial: Option<&[f64]>,
        out: &mut [f64],
        options: &ReconstructOptions,
        scratch: &mut Scratch,
    ) -> Result<ReconstructReport, KinematicsError> {
        self.check_angles(measured, None)?;
        super::forward::check_len("out (one per hinge)", self.n_hinges, out.len())?;
        let h = self.n_hinges;
        let sqrt_w: Vec<f64> = match weights {
            None => vec![1.0; h],
            Some(w) => {
                super::forward::check_len("weights (one per hinge)", h, w.len())?;
                if let Some((index, &value)) =
                    w.iter().enumerate().find(|(_, x)| !(x.is_finite() && **x >= 0.0))
                {
                    return Err(KinematicsError::NonFinite {
                        what: "weight (must be finite and >= 0) of hinge",
                        index,
                        frame: None,
                        value,
                    });
                }
                // A zero weight would make the hinge's column infinite: a tiny one leaves it free instead.
                w.iter().map(|x| x.max(1e-12).sqrt()).collect()
            }
        };
        out.copy_from_slice(measured);
        if let Some(x) = initial {
            self.check_angles(x, None)?;
            // A warm start only helps from nearby; after a jump the measurement is the better start.
            let near = x
                .iter()
                .zip(measured)
                .all(|(a, b)| (a - b).abs() < WARM_START_RANGE_RAD);
            if near {
                out.copy_from_slice(x);
            }
        }
        let mut residual = vec![0.0; 6 * self.loop_hinges.len()];
        let residual_before = {
            self.scaled_residual(measured, &mut residual, scratch);
            norm(&residual)
        };
        if self.loop_hinges.is_empty() {
            out.copy_from_slice(measured);
            return Ok(ReconstructReport {
                residual_before,
                residual_after: residual_before,
                iterations: 0,
            });
        }
        let mut iterations = 0;
        for _ in 0..options.max_iterations {
            let rows = self.linearise(out, &mut residual, scratch);
            let residual_now = norm(&residual);
            let d: Vec<f64> = (0..h).map(|k| sqrt_w[k] * (measured[k] - out[k])).collect();
            let step = solve_step(&rows, &sqrt_w, &d, &residual, h, options.max_cg_iterations);
            let step_norm = norm(&step);
            for (x, s) in out.iter_mut().zip(&step) {
                *x += s;
            }
            iterations += 1;
            if residual_now < options.tolerance && step_norm < options.step_tolerance {
                break;
            }
        }
        self.scaled_residual(out, &mut residual, scratch);
        let residual_after = norm(&residual);
        Ok(ReconstructReport {
            residual_before,
            residual_after,
            iterations,
        })
    }

    /// The closure mismatch of every loop in the frame of its far tile, with displacements divided by the
    /// sheet's size so all rows are radians: for loop hinge h from tile a to tile b, `M = (pose_a L_h)^-1
    /// pose_b`, and the rows are `log(R_M)` and `M(m) - m` at the hinge's midpoint m. Zero exactly when
    /// [`Kinematics::closure_residual_into`] is; unlike the world-frame residual it does not depend on the
    /// tiles above the loop, which makes its Jacobian exact and sparse.
    fn scaled_residual(&self, angles: &[f64], out: &mut [f64], scratch: &mut Scratch) {
        self.compose(angles, scratch, None);
        for (l, row) in out.chunks_exact_mut(6).enumerate() {
            let (m, _, _) = self.loop_mismatch(angles, l, scratch);
            row.copy_from_slice(&m);
        }
    }

    /// Loop `l`'s scaled residual rows, its `M`, and `(pose_a L_h)^-1` (poses must be composed).
    fn loop_mismatch(&self, angles: &[f64], l: usize, scratch: &Scratch) -> ([f64; 6], Rigid, Rigid) {
        let [a, b] = self.loop_tiles[l];
        let (s, c) = angles[self.loop_hinges[l]].sin_cos();
        let by_hinge = to_rigid(&place::<false>(
            &self.loop_joints[l],
            &self.pose_of(scratch, a),
            s,
            c,
        ));
        let from_world = by_hinge.inverse();
        let mismatch = from_world.compose(&to_rigid(&self.pose_of(scratch, b)));
        let w = rotation_vector(&mismatch.rotation);
        let m = &self.loop_midpoints[l];
        let d = (mismatch.apply(m) - m) / self.length_scale_m;
        ([w.x, w.y, w.z, d.x, d.y, d.z], mismatch, from_world)
    }

    /// The scaled residual at `angles` (into `residual`) and its exact Jacobian, one block per loop.
    fn linearise(&self, angles: &[f64], residual: &mut [f64], scratch: &mut Scratch) -> Vec<LoopRows> {
        self.compose(angles, scratch, None);
        let inv_len = 1.0 / self.length_scale_m;
        let mut rows = Vec::with_capacity(self.loop_hinges.len());
        for (l, &loop_hinge) in self.loop_hinges.iter().enumerate() {
            let (r, mismatch, from_world) = self.loop_mismatch(angles, l, scratch);
            residual[6 * l..6 * l + 6].copy_from_slice(&r);
            let w = Vec3::new(r[0], r[1], r[2]);
            let log_jacobian = left_jacobian_inverse(&w);
            let x = mismatch.apply(&self.loop_midpoints[l]);
            let mut entries = Vec::new();
            // A hinge turning by d(theta) about a line (axis, point) given in M's frame changes M by that
            // twist on the left.
            let mut push = |hinge: usize, near: &Rigid, axis_flat: [f64; 3], point_flat: &Vec3, sign: f64| {
                let to_m = from_world.compose(near);
                let axis = to_m.rotation * Vec3::new(axis_flat[0], axis_flat[1], axis_flat[2]);
                let point = to_m.apply(point_flat);
                let rot = log_jacobian * axis * sign;
                let t = axis.cross(&(x - point)) * (sign * inv_len);
                entries.push((hinge, [rot.x, rot.y, rot.z, t.x, t.y, t.z]));
            };
            // Climb from both ends to their lowest common ancestor: the hinges above it cancel in M.
            let [a, b] = self.loop_tiles[l];
            let (mut ta, mut tb) = (a, b);
            while ta != tb {
                let climb_b = self.tile_depth[tb] >= self.tile_depth[ta];
                let tile = if climb_b { tb } else { ta };
                let (Some(parent), Some(hinge)) = (self.tile_parent[tile], self.tile_hinge[tile]) else {
                    break;
                };
                let step = self.hinge_step[hinge];
                let near = to_rigid(&self.pose_of(scratch, parent));
                let sign = if climb_b { 1.0 } else { -1.0 };
                push(hinge, &near, self.joints[step].a, &self.step_points[step], sign);
                if climb_b {
                    tb = parent;
                } else {
                    ta = parent;
                }
            }
            let near = to_rigid(&self.pose_of(scratch, a));
            push(
                loop_hinge,
                &near,
                self.loop_joints[l].a,
                &self.loop_points[l],
                -1.0,
            );
            rows.push(LoopRows { entries });
        }
        rows
    }
}

/// The inverse of SO(3)'s left Jacobian at rotation vector `w`: how `log` responds to a rotation applied
/// on the left.
fn left_jacobian_inverse(w: &Vec3) -> crate::math::Mat3 {
    let theta = w.norm();
    let k = skew(w);
    let coef = if theta < 1e-6 {
        1.0 / 12.0
    } else {
        1.0 / (theta * theta) - (1.0 + theta.cos()) / (2.0 * theta * theta.sin())
    };
    crate::math::Mat3::identity() - k * 0.5 + k * k * coef
}

fn norm(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum::<f64>().sqrt()
}

/// The Gauss-Newton step: with `A = J W^-1/2` and `d = W^1/2 (m - x)`, the smallest change of the scaled
/// angles toward `d` that zeroes the linearised residual is `d - A^T y`, `(A A^T + mu I) y = A d + r`.
fn solve_step(
    rows: &[LoopRows],
    sqrt_w: &[f64],
    d: &[f64],
    residual: &[f64],
    h: usize,
    max_cg: usize,
) -> Vec<f64> {
    let n = 6 * rows.len();
    // y -> A^T y (H)
    let at = |y: &[f64]| {
        let mut z = vec![0.0; h];
        for (l, row) in rows.iter().enumerate() {
            for (k, j) in &row.entries {
                let s: f64 = (0..6).map(|i| j[i] * y[6 * l + i]).sum();
                z[*k] += s / sqrt_w[*k];
            }
        }
        z
    };
    // z -> A z (6L)
    let a = |z: &[f64]| {
        let mut y = vec![0.0; n];
        for (l, row) in rows.iter().enumerate() {
            for (k, j) in &row.entries {
                let zk = z[*k] / sqrt_w[*k];
                for i in 0..6 {
                    y[6 * l + i] += j[i] * zk;
                }
            }
        }
        y
    };
    let mut b = a(d);
    for (bi, ri) in b.iter_mut().zip(residual) {
        *bi += ri;
    }
    let scale: f64 = rows
        .iter()
        .flat_map(|r| {
            r.entries
                .iter()
                .map(|(k, j)| j.iter().map(|v| v * v).sum::<f64>() / (sqrt_w[*k] * sqrt_w[*k]))
        })
        .sum::<f64>()
        / n.max(1) as f64;
    let mu = 1e-10 * scale.max(f64::MIN_POSITIVE);
    let op = |y: &[f64]| {
        let mut out = a(&at(y));
        for (o, yi) in out.iter_mut().zip(y) {
            *o += mu * yi;
        }
        out
    };
    let y = conjugate_gradient(op, &b, max_cg);
    let aty = at(&y);
    (0..h).map(|k| (d[k] - aty[k]) / sqrt_w[k]).collect()
}

/// Solves `op(y) = b` for a symmetric positive-definite `op`, from `y = 0`.
fn conjugate_gradient(op: impl Fn(&[f64]) -> Vec<f64>, b: &[f64], max_iterations: usize) -> Vec<f64> {
    let mut y = vec![0.0; b.len()];
    let mut r = b.to_vec();
    let mut p = r.clone();
    let mut rr: f64 = r.iter().map(|v| v * v).sum();
    let stop = 1e-30 * rr.max(f64::MIN_POSITIVE) + 1e-300;
    for _ in 0..max_iterations {
        if rr <= stop {
            break;
        }
        let q = op(&p);
        let pq: f64 = p.iter().zip(&q).map(|(x, y)| x * y).sum();
        if pq.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            break;
        }
        let alpha = rr / pq;
        for i in 0..y.len() {
            y[i] += alpha * p[i];
            r[i] -= alpha * q[i];
        }
        let rr_new: f64 = r.iter().map(|v| v * v).sum();
        let beta = rr_new / rr;
        rr = rr_new;
        for i in 0..p.len() {
            p[i] = r[i] + beta * p[i];
        }
    }
    y
}
