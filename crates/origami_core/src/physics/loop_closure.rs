//! Loop closure of a multibody world (joint mode `multibody`).
//!
//! The tree of hinges is a rapier multibody, exact by construction; a hinge that closes a loop is an
//! impulse joint between two of its links. rapier's stiff position correction of those joints did not
//! converge at a few solver iterations (sheet16 at 2 substeps x 2 iterations: loops open by 1.2 mm), so
//! their rows are velocity-only, like the projected mode's (a contact still moves the whole loop), and
//! after every substep this module closes the loops in joint coordinates: the multibody's generalized
//! velocity `v` and its coordinates `q` are moved, by the smallest change in rapier's own (augmented)
//! mass metric `M`, onto the loop constraints `G v = 0` and `e(q) = 0`:
//!
//! `dv = -M^-1 G^T (G M^-1 G^T + eps)^-1 G v`, and the same with the gaps `e` for `dq` (a Newton step,
//! repeated from fresh Jacobians while a gap over [`GAP_TOLERANCE_M`] is left).
//!
//! `G` holds five rows per loop hinge: the relative velocity of its first axis point, and that of its
//! second across the axis (its part along the axis is the first point's). `M^-1` is rapier's LU of the
//! substep, and the Jacobians are the ones rapier's forward kinematics left at the end of it, so the only
//! dense factorisation here is of `G M^-1 G^T`, five rows per loop hinge. Numbers: `docs/physics.md`,
//! "Multibody loops closed in joint coordinates".

use nalgebra::{DMatrix, DVector, Vector3};
use rapier3d_f64::prelude::*;

use super::{from_glam, to_glam, Vec3};
use crate::math::plane_basis;

/// A gap above this, m, gets a position step, and more from fresh Jacobians while one is left (up to
/// [`EXTRA_STEPS`] more); what is left carries over to the next substep.
const GAP_TOLERANCE_M: f64 = 1.0e-6;
const EXTRA_STEPS: usize = 3;
/// Regularisation of `G M^-1 G^T`, relative to its largest diagonal entry: the rows of a loop's
/// redundant hinges (and of a flat sheet's singular vertices) are dependent.
const REGULARISATION: f64 = 1.0e-9;
/// A position step turns no joint by more than this many gaps over the shortest loop hinge's length.
const MAX_STEP_PER_GAP: f64 = 30.0;
/// Halvings of a position step that does not close the gap, before it is undone.
const BACKTRACKS: usize = 4;

/// A loop hinge: its two tiles' bodies, and its two axis points in each body's frame.
#[derive(Debug, Clone)]
pub(super) struct LoopHinge {
    pub(super) bodies: [RigidBodyHandle; 2],
    pub(super) points: [[Vec3; 2]; 2],
}

/// The loops of one multibody.
#[derive(Debug, Clone)]
struct Group {
    multibody: MultibodyIndex,
    hinges: Vec<LoopHinge>,
    links: Vec<[Option<usize>; 2]>,
    g: DMatrix<f64>,
    minv_gt: DMatrix<f64>,
    residual: DVector<f64>,
    /// The shortest loop hinge of the group, m.
    shortest_m: f64,
}

/// Closes the loops of every multibody of a world after each substep.
#[derive(Debug, Clone)]
pub(super) struct LoopClosure {
    groups: Vec<Group>,
}

impl LoopClosure {
    /// `hinges`: every loop hinge of the world, each between two links of one multibody.
    pub(super) fn new(hinges: Vec<LoopHinge>, multibodies: &MultibodyJointSet) -> Result<Self, &'static str> {
        let mut groups: Vec<Group> = Vec::new();
        for hinge in hinges {
            let ids = hinge.bodies.map(|b| multibodies.rigid_body_link(b).copied());
            let Some(index) = ids.iter().flatten().map(|l| l.multibody).next() else {
                return Err("a loop hinge joins no multibody link");
            };
            if ids.iter().flatten().any(|l| l.multibody != index) {
                return Err("a loop hinge joins two multibodies");
            }
            let links = ids.map(|l| l.map(|l| l.id));
            let length = (hinge.points[1][0] - hinge.points[0][0]).norm();
            match groups.iter_mut().find(|g| g.multibody == index) {
                Some(group) => {
                    group.shortest_m = group.shortest_m.min(length);
                    group.hinges.push(hinge);
                    group.links.push(links);
                }
                None => groups.push(Group {
                    multibody: index,
                    hinges: vec![hinge],
                    links: vec![links],
                    g: DMatrix::zeros(0, 0),
                    minv_gt: DMatrix::zeros(0, 0),
                    residual: DVector::zeros(0),
                    shortest_m: length,
                }),
            }
        }
        Ok(Self { groups })
    }

    /// Moves every multibody's velocities, then its coordinates, onto its loop constraints (above).
    /// `false` if a matrix was not numerically positive definite (a pose went NaN or blew up).
    pub(super) fn close(&mut self, multibodies: &mut MultibodyJointSet, bodies: &mut RigidBodySet) -> bool {
        self.groups.iter_mut().all(|g| g.close(multibodies, bodies))
    }
}

impl Group {
    /// Fills `g` at the current poses and `residual` with the gaps; returns the worst gap, m.
    fn linearise(&mut self, mb: &Multibody, bodies: &RigidBodySet) -> f64 {
        let n = mb.ndofs();
        let m = 5 * self.hinges.len();
        if self.g.shape() != (m, n) {
            self.g = DMatrix::zeros(m, n);
            self.minv_gt = DMatrix::zeros(n, m);
            self.residual = DVector::zeros(m);
        }
        self.g.fill(0.0);
        let mut worst = 0.0_f64;
        for (i, (hinge, links)) in self.hinges.iter().zip(&self.links).enumerate() {
            // The two axis points as each body carries them ([point][body]), and the bodies' centres.
            let world: [[Vector3<f64>; 2]; 2] = [0, 1].map(|k| {
                [0, 1].map(|s| {
                    from_glam(
                        bodies[hinge.bodies[s]]
                            .position()
                            .transform_point(to_glam(&hinge.points[k][s])),
                    )
                })
            });
            let com = hinge.bodies.map(|b| from_glam(bodies[b].center_of_mass()));
            let axis = (world[1][0] - world[0][0]).normalize();
            let [b, c] = plane_basis(&axis);
            let rows: [(usize, Vector3<f64>); 5] = [
                (0, Vector3::x()),
                (0, Vector3::y()),
                (0, Vector3::z()),
                (1, b),
                (1, c),
            ];
            for (r, (k, d)) in rows.iter().enumerate() {
                let p = world[*k][0];
                let gap = p - world[*k][1];
                worst = worst.max(gap.norm());
                self.residual[5 * i + r] = d.dot(&gap);
                for s in 0..2 {
                    let Some(link) = links[s] else { continue };
                    let jac = mb.body_jacobian(link);
                    let arm = p - com[s];
                    let sign = if s == 0 { 1.0 } else { -1.0 };
                    // d . v(p) = d . v_com + (arm x d) . omega
                    let ad = arm.cross(d);
                    for col in 0..n {
                        let j = jac.column(col);
                        let v =
                            d.x * j[0] + d.y * j[1] + d.z * j[2] + ad.x * j[3] + ad.y * j[4] + ad.z * j[5];
                        self.g[(5 * i + r, col)] += sign * v;
                    }
                }
            }
        }
        worst
    }

    /// `M^-1 G^T` from rapier's LU, and the Cholesky factor of `G M^-1 G^T + eps`.
    fn factorise(&mut self, mb: &Multibody) -> Option<nalgebra::Cholesky<f64, nalgebra::Dyn>> {
        self.g.transpose_to(&mut self.minv_gt);
        if !mb.inv_augmented_mass().solve_mut(&mut self.minv_gt) {
            return None;
        }
        let mut s = &self.g * &self.minv_gt;
        let scale = s.diagonal().max();
        for i in 0..s.nrows() {
            s[(i, i)] += REGULARISATION * scale + f64::MIN_POSITIVE;
        }
        s.cholesky()
    }

    fn close(&mut self, multibodies: &mut MultibodyJointSet, bodies: &mut RigidBodySet) -> bool {
        let Some(mb) = multibodies.get_multibody_mut(self.multibody) else {
            return true;
        };
        if mb.ndofs() == 0 {
            return true;
        }
        let mut gap = self.linearise(mb, bodies);
        let Some(mut chol) = self.factorise(mb) else {
            return false;
        };
        let v = &self.g * mb.generalized_velocity();
        let dv = &self.minv_gt * chol.solve(&v);
        let mut velocity = mb.generalized_velocity_mut();
        velocity -= dv;
        for step in 0..=EXTRA_STEPS {
            if gap <= GAP_TOLERANCE_M {
                break;
            }
            if step > 0 {
                match self.factorise(mb) {
                    Some(c) => chol = c,
                    None => return false,
                }
            }
            let mut dq = -(&self.minv_gt * chol.solve(&self.residual));
            // Near a singular configuration (a flat sheet's vertices) the linearised closure asks for
            // turns far larger than the gap needs; such a step is cut back to MAX_STEP_PER_GAP gaps'
            // worth at the shortest hinge, then halved while it does not close the gap.
            let bound = MAX_STEP_PER_GAP * gap / self.shortest_m;
            let largest = dq.amax();
            if largest > bound {
                dq *= bound / largest;
            }
            // Backtracking: far from the linearisation's reach the full step can open the loops further.
            let before = gap;
            let mut at = 0.0;
            for k in 0..=BACKTRACKS {
                // Scales 1, 1/2, ... 1/2^(BACKTRACKS - 1), and at last 0: the step undone.
                let target = if k < BACKTRACKS {
                    0.5_f64.powi(k as i32)
                } else {
                    0.0
                };
                mb.apply_displacements((&dq * (target - at)).as_slice());
                at = target;
                mb.forward_kinematics(bodies, false);
                mb.update_rigid_bodies(bodies, false);
                gap = self.linearise(mb, bodies);
                if gap < before {
                    break;
                }
            }
            if at == 0.0 {
                break;
            }
        }
        mb.update_rigid_bodies(bodies, false);
        true
    }
}
