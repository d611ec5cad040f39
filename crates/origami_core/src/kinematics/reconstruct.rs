//! Consistent reconstruction: measured fold angles projected onto the loop-closure constraints.
//!
//! The paper places every tile along one BFS route and ignores the sensors on hinges outside the tree,
//! whose readings contradict the tree wherever there are interior vertices. Here all readings count: the
//! angles nearest the measurements (weighted least squares) that close the loop of tiles around every
//! interior vertex. That is the rigid-origami vertex condition: the rotations about the hinges around a
//! vertex compose to the identity. Every hinge axis passes through the vertex, so the condition is three
//! rows per vertex, touching only that vertex's hinges, and on a sheet without holes it is equivalent to
//! [`Kinematics::closure_residual_into`] vanishing.
//!
//! Gauss-Newton: each iteration linearises the vertex residuals with their exact Jacobian and takes the
//! minimum-norm correction toward the measurement, solved by conjugate gradients on
//! `(A A^T + mu I) y = b`, so the cost grows with the number of hinges, not with a dense matrix. A step
//! that would raise the residual is halved. Warm-starting from the previous frame keeps streaming frames
//! to a few iterations.

use super::{Kinematics, KinematicsError};
use crate::math::{plane_basis, rotation_about, rotation_vector, skew, Mat3, Vec3};
use crate::pattern::Pattern;

/// A warm start further than this from the measurement on any hinge is ignored.
pub const WARM_START_RANGE_RAD: f64 = 0.2;

/// Steps that leave the vertex residuals below this are always accepted (rad).
const ACCEPT_RESIDUAL_RAD: f64 = 1e-2;

/// Settings of [`Kinematics::reconstruct_into`].
#[derive(Debug, Clone, Copy)]
pub struct ReconstructOptions {
    /// Gauss-Newton iterations at most.
    pub max_iterations: usize,
    /// Stop when the vertex residuals' norm (rad) is below this ...
    pub tolerance: f64,
    /// ... and the last step moved the hinges by less than this (rad, 2-norm). The constrained
    /// Gauss-Newton step converges linearly along the constraints, so this is what ends most solves.
    pub step_tolerance: f64,
    /// Conjugate-gradient iterations at most per Gauss-Newton step.
    pub max_cg_iterations: usize,
}

impl Default for ReconstructOptions {
    fn default() -> Self {
        Self {
            max_iterations: 30,
            tolerance: 1e-7,
            step_tolerance: 1e-6,
            max_cg_iterations: 300,
        }
    }
}

/// What one reconstruction did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReconstructReport {
    /// Norm of the vertex closure residuals of the measured angles (rad).
    pub residual_before: f64,
    /// Norm of the vertex closure residuals of the result (rad).
    pub residual_after: f64,
    /// Gauss-Newton iterations taken.
    pub iterations: usize,
}

/// The loop of tiles around one interior vertex, counter-clockwise: crossing hinge `hinges[i]` turns
/// the next tile relative to the previous one by its angle about the unit `axes[i]`.
#[derive(Debug, Clone)]
pub(crate) struct VertexLoop {
    hinges: Vec<usize>,
    axes: Vec<Vec3>,
}

/// The loops around the interior vertices of a flat pattern: vertices all of whose edges border two
/// faces and are hinges or joins (a cut or boundary edge opens the loop).
pub(crate) fn vertex_loops(pattern: &Pattern, normal: &Vec3) -> Vec<VertexLoop> {
    let vs = pattern.vertices();
    let [u, w] = plane_basis(normal);
    let mut incident: Vec<Vec<usize>> = vec![Vec::new(); pattern.n_vertices()];
    for (e, &[a, b]) in pattern.edges().iter().enumerate() {
        incident[a].push(e);
        incident[b].push(e);
    }
    let mut loops = Vec::new();
    for (v, edges) in incident.iter().enumerate() {
        let closed = edges.len() >= 3
            && edges.iter().all(|&e| {
                pattern.edge_faces()[e].len() == 2
                    && (pattern.edge_hinges()[e].is_some()
                        || pattern.assignments()[e] == crate::pattern::Assignment::Join)
            });
        if !closed {
            continue;
        }
        let other = |e: usize| {
            let [a, b] = pattern.edges()[e];
            if a == v {
                b
            } else {
                a
            }
        };
        let mut around: Vec<(f64, usize)> = edges
            .iter()
            .map(|&e| {
                let d = vs[other(e)] - vs[v];
                (d.dot(&w).atan2(d.dot(&u)), e)
            })
            .collect();
        around.sort_by(|x, y| x.0.total_cmp(&y.0));
        let mut hinges = Vec::new();
        let mut axes = Vec::new();
        for &(_, e) in &around {
            let Some(k) = pattern.edge_hinges()[e] else {
                continue;
            };
            // Counter-clockwise about the normal, the tile after the edge turns relative to the tile
            // before it by +angle about the outward direction v -> w, whichever face the hinge lists
            // first (a valley lifts the next tile toward +normal).
            axes.push((vs[other(e)] - vs[v]).normalize());
            hinges.push(k);
        }
        loops.push(VertexLoop { hinges, axes });
    }
    loops
}

/// One vertex loop's Jacobian: its 3 rows against its hinges.
struct LoopRows {
    entries: Vec<(usize, [f64; 3])>,
}

impl Kinematics {
    /// The consistent angles nearest the measured ones.
    ///
    /// `measured`: (H,) rad. `weights`: (H,) >= 0, one per hinge (None: all 1); a larger weight trusts
    /// that sensor more, 0 leaves a hinge free. `initial`: (H,) starting point (None: the measurement),
    /// for warm starts, used only within [`WARM_START_RANGE_RAD`] of the measurement. `out`: (H,) rad.
    /// Hinges around no interior vertex come out equal to their measurement.
    pub fn reconstruct_into(
        &self,
        measured: &[f64],
        weights: Option<&[f64]>,
        initial: Option<&[f64]>,
        out: &mut [f64],
        options: &ReconstructOptions,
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
            if x.iter()
                .zip(measured)
                .all(|(a, b)| (a - b).abs() < WARM_START_RANGE_RAD)
            {
                out.copy_from_slice(x);
            }
        }
        let mut residual = vec![0.0; 3 * self.vertex_loops.len()];
        let residual_before = norm(self.vertex_residual(measured, &mut residual));
        if self.vertex_loops.is_empty() {
            out.copy_from_slice(measured);
            return Ok(ReconstructReport {
                residual_before,
                residual_after: residual_before,
                iterations: 0,
            });
        }
        let mut iterations = 0;
        let mut trial = vec![0.0; h];
        let mut trial_residual = residual.clone();
        for _ in 0..options.max_iterations {
            let rows = self.linearise(out, &mut residual);
            let residual_now = norm(&residual);
            let d: Vec<f64> = (0..h).map(|k| sqrt_w[k] * (measured[k] - out[k])).collect();
            let step = solve_step(&rows, &sqrt_w, &d, &residual, h, options.max_cg_iterations);
            // Halve a step that would make loops that are already open open further (far from closure
            // the linear model lies); near closure a step may open them slightly while it moves toward
            // the measurement, and the next iteration closes them again. If even a small step does not
            // help, stop where we are.
            let mut scale = 1.0;
            let mut accepted = false;
            for _ in 0..8 {
                for k in 0..h {
                    trial[k] = out[k] + scale * step[k];
                }
                let r = norm(self.vertex_residual(&trial, &mut trial_residual));
                if r <= residual_now.max(ACCEPT_RESIDUAL_RAD) * (1.0 + 1e-9) {
                    accepted = true;
                    break;
                }
                scale *= 0.5;
            }
            if !accepted {
                break;
            }
            out.copy_from_slice(&trial);
            iterations += 1;
            if residual_now < options.tolerance && scale * norm(&step) < options.step_tolerance {
                break;
            }
        }
        let residual_after = norm(self.vertex_residual(out, &mut residual));
        Ok(ReconstructReport {
            residual_before,
            residual_after,
            iterations,
        })
    }

    /// The rotation vector of the composed rotations around every interior vertex, (3 * loops,) rad.
    fn vertex_residual<'a>(&self, angles: &[f64], out: &'a mut [f64]) -> &'a [f64] {
        for (lp, o) in self.vertex_loops.iter().zip(out.chunks_exact_mut(3)) {
            let mut r = Mat3::identity();
            for (&k, a) in lp.hinges.iter().zip(&lp.axes) {
                r *= rotation_about(a, angles[k]);
            }
            o.copy_from_slice(rotation_vector(&r).as_slice());
        }
        out
    }

    /// The vertex residuals at `angles` (into `residual`) and their exact Jacobian.
    fn linearise(&self, angles: &[f64], residual: &mut [f64]) -> Vec<LoopRows> {
        let mut rows = Vec::with_capacity(self.vertex_loops.len());
        for (lp, o) in self.vertex_loops.iter().zip(residual.chunks_exact_mut(3)) {
            // d(R_1 .. R_n)/d(theta_i) = [P_(i-1) a_i]x (R_1 .. R_n), with P_(i-1) = R_1 .. R_(i-1).
            let mut prefix = Mat3::identity();
            let mut columns = Vec::with_capacity(lp.hinges.len());
            for (&k, a) in lp.hinges.iter().zip(&lp.axes) {
                columns.push((k, prefix * a));
                prefix *= rotation_about(a, angles[k]);
            }
            let w = rotation_vector(&prefix);
            o.copy_from_slice(w.as_slice());
            let log_jacobian = left_jacobian_inverse(&w);
            let entries = columns
                .into_iter()
                .map(|(k, c)| {
                    let j = log_jacobian * c;
                    (k, [j.x, j.y, j.z])
                })
                .collect();
            rows.push(LoopRows { entries });
        }
        rows
    }
}

/// The inverse of SO(3)'s left Jacobian at rotation vector `w`: how `log` responds to a rotation applied
/// on the left.
fn left_jacobian_inverse(w: &Vec3) -> Mat3 {
    let theta = w.norm();
    let k = skew(w);
    let coef = if theta < 1e-6 {
        1.0 / 12.0
    } else {
        1.0 / (theta * theta) - (1.0 + theta.cos()) / (2.0 * theta * theta.sin())
    };
    Mat3::identity() - k * 0.5 + k * k * coef
}

fn norm(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum::<f64>().sqrt()
}

fn solve_step(
    rows: &[LoopRows],
    sqrt_w: &[f64],
    d: &[f64],
    residual: &[f64],
    h: usize,
    max_cg: usize,
) -> Vec<f64> {
    let n = 3 * rows.len();
    // y -> A^T y (H)
    let at = |y: &[f64]| {
        let mut z = vec![0.0; h];
        for (l, row) in rows.iter().enumerate() {
            for (k, j) in &row.entries {
                let s: f64 = (0..3).map(|i| j[i] * y[3 * l + i]).sum();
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
                for i in 0..3 {
                    y[3 * l + i] += j[i] * zk;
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

#[cfg(test)]
mod tests {
    use super::super::Kinematics;
    use crate::pattern::{ParseOptions, Pattern};

    #[test]
    fn jacobian_matches_finite_differences() {
        let text = include_str!("../../../../python/origami/patterns/sheet16.fold");
        let pat = Pattern::from_fold_str(text, &ParseOptions::default()).expect("valid");
        let kin = Kinematics::new(&pat, 0).expect("flat");
        let h = kin.n_hinges();
        let angles: Vec<f64> = (0..h).map(|k| ((k * 37 % 11) as f64 - 5.0) * 0.13).collect();
        let n = 3 * kin.vertex_loops.len();
        let mut r0 = vec![0.0; n];
        let rows = kin.linearise(&angles, &mut r0);
        let eps = 1e-6;
        for k in 0..h {
            let mut plus = angles.clone();
            plus[k] += eps;
            let mut minus = angles.clone();
            minus[k] -= eps;
            let (mut rp, mut rm) = (vec![0.0; n], vec![0.0; n]);
            kin.vertex_residual(&plus, &mut rp);
            kin.vertex_residual(&minus, &mut rm);
            for (l, row) in rows.iter().enumerate() {
                let analytic = row.entries.iter().find(|e| e.0 == k).map_or([0.0; 3], |e| e.1);
                for i in 0..3 {
                    let numeric = (rp[3 * l + i] - rm[3 * l + i]) / (2.0 * eps);
                    assert!(
                        (numeric - analytic[i]).abs() < 1e-6,
                        "loop {l} hinge {k} row {i}: numeric {numeric} analytic {}",
                        analytic[i]
                    );
                }
            }
        }
    }
}
