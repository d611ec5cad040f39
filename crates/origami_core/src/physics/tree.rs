//! Contact-free trees stepped in their own joint coordinates.
//!
//! Where nothing can touch (no tile contacts, no ground, no fingertip) and every hinge is a multibody
//! joint of a tree hanging from an anchored root, a step needs none of rapier's collision pipeline, and
//! rapier's multibody is the slow part of it: it rebuilds and factors its mass matrix with heap-allocated
//! matrices at each of its solver iterations (56 % of a frame's instructions on sheet16; a 7-hinge tree at
//! 2 x 8 steps costs 160 us a frame). [`Tree`] steps such a world itself, on the same model: the same
//! bodies (mass, centre of mass and inertia read from rapier), hinges, springs, drives, limits, drag and
//! gravity, with the same number of steps a frame (`substeps x solver_iterations`), so a trajectory
//! converges to rapier's as the steps grow (`physics::tests`). The state lives in the hinge angles; after
//! each frame the rapier multibody and its bodies are set from it, so every read, and rapier's own step
//! once a fingertip is added, carries on from the same state.
//!
//! Each step is semi-implicit Euler in joint coordinates: the mass matrix `M` from the bodies' Jacobians,
//! the velocity-product and gravity forces by a recursive Newton-Euler pass, springs, motors, hinge damping
//! and drag implicit (`(M + h C + h^2 K) dqd = h f`), a motor over its torque limit held at the limit,
//! and a hinge that would pass a limit stopped on it by an impulse found with the same factorisation. So a
//! limit holds exactly, where rapier's soft limit rows let a hinge sag a little past it (dual_tetra lying
//! flat against its 0 rad limits under gravity: 0 deg as a tree, -0.12 deg on rapier's multibody).

use nalgebra::{Cholesky, DMatrix, DVector, Dyn};
use rapier3d_f64::prelude::*;

use crate::kinematics::TreeStep;

/// How one hinge is driven in a step, from [`super::HingeJoint`] and the settings.
#[derive(Debug, Clone, Copy)]
pub(super) struct HingeForces {
    /// The passive spring: N m/rad, toward `rest` (rad); the hinge damping, N m s/rad.
    pub stiffness: f64,
    pub rest: f64,
    pub damping: f64,
    /// A position motor: stiffness (N m/rad), damping (N m s/rad), target (rad), largest torque (N m).
    pub motor: Option<[f64; 4]>,
    /// A commanded torque, N m (already clamped to the actuator's limit).
    pub torque: f64,
    /// Lower and upper angle, rad.
    pub limits: [f64; 2],
}

/// Drag and gravity of a step, as `Simulation::apply_drag` applies them.
#[derive(Debug, Clone, Copy)]
pub(super) struct BodyForces {
    pub gravity: Vector,
    pub drag_n_s2_per_m2: f64,
    pub angular_drag_n_m_s2: f64,
    /// The release drag's decay rate, 1/s (0 when off).
    pub release_rate_per_s: f64,
    pub max_speed_m_s: f64,
}

#[derive(Debug, Clone)]
struct Link {
    hinge: usize,
    tile: usize,
    /// The parent link, or `None` when the parent is a fixed root tile, whose state is `root_kin`.
    parent: Option<usize>,
    root_kin: Kin,
    /// The hinge axis and a point on it in the parent's body frame; the same point in the child's.
    axis: Vector,
    point_in_parent: Vector,
    point_in_child: Vector,
    mass: f64,
    local_com: Vector,
    local_inertia: Matrix,
    i_min: f64,
    /// Links from the top of the tree down to this one, inclusive.
    path: Vec<usize>,
    /// Where rapier keeps this hinge: its multibody (an index into `Tree::multibodies`) and degree of
    /// freedom there.
    multibody: usize,
    dof: usize,
}

/// A body's state in the world frame: pose, centre of mass, velocities at the centre of mass, and the
/// accelerations the velocities alone cause (`qdd = 0`).
#[derive(Debug, Clone, Copy, Default)]
struct Kin {
    rotation: Rotation,
    translation: Vector,
    com: Vector,
    omega: Vector,
    v: Vector,
    alpha: Vector,
    a: Vector,
    /// The hinge's world axis and axis point (links only).
    s: Vector,
    p: Vector,
    inertia: Matrix,
}

/// Why a step failed: the tile and what is wrong with it.
pub(super) type Blowup = (usize, String);

/// A contact-free forest of anchored trees, stepped in joint coordinates (module docs).
#[derive(Debug, Clone)]
pub(super) struct Tree {
    links: Vec<Link>,
    /// One joint of each rapier multibody, and the links in that multibody.
    multibodies: Vec<(MultibodyJointHandle, Vec<usize>)>,
    kin: Vec<Kin>,
    /// Hinge angles (unwrapped, rad) and velocities (rad/s), per link: the world's state while it is a tree.
    q: Vec<f64>,
    qd: Vec<f64>,
    /// The angles the rapier multibody was last set to.
    q_synced: Vec<f64>,
    /// This frame's hinge forces, per link ([`Tree::set_forces`]).
    forces: Vec<HingeForces>,
    /// The step's joint-space mass matrix, with the drag's damping.
    m: DMatrix<f64>,
    /// `M + h C + h^2 K`, factored; its storage is reused from step to step.
    chol: Option<Cholesky<f64, Dyn>>,
    /// The generalized forces of gravity, drag and the velocity products, and the step's velocity change.
    f: DVector<f64>,
    dqd: DVector<f64>,
    /// Motors held at their torque limit this step: the torque they give.
    clamped: Vec<Option<f64>>,
    /// The limit step's scratch: the velocity change before it, and `A^-1` of each active hinge's unit.
    free_dqd: DVector<f64>,
    limit_columns: DMatrix<f64>,
    /// One body's Jacobian columns along its path: linear part, axis, inertia times axis.
    columns: Vec<(Vector, Vector, Vector)>,
}

impl Tree {
    /// The tree of a world, or `None` unless every tile is a fixed root or a multibody link under one.
    /// `tree` is the kinematic tree's steps in BFS order. It starts at the hinges' angles, at rest.
    pub(super) fn new(
        bodies: &RigidBodySet,
        multibody_joints: &MultibodyJointSet,
        tile_body: &[RigidBodyHandle],
        tree: &[TreeStep],
        hinges: &[super::HingeJoint],
    ) -> Option<Self> {
        let n_tiles = tile_body.len();
        let mut link_of_tile: Vec<Option<usize>> = vec![None; n_tiles];
        let mut root_of_tile: Vec<Option<usize>> = vec![None; n_tiles];
        let mut roots = Vec::new();
        for (tile, &b) in tile_body.iter().enumerate() {
            let rb = &bodies[b];
            if rb.is_fixed() {
                let pose = rb.position();
                let com = pose.transform_point(rb.mass_properties().local_mprops.local_com);
                root_of_tile[tile] = Some(roots.len());
                roots.push(Kin {
                    rotation: pose.rotation,
                    translation: pose.translation,
                    com,
                    ..Kin::default()
                });
            }
        }
        let mut links: Vec<Link> = Vec::with_capacity(tree.len());
        // A root tile's children are the tops of its multibody.
        let mut multibodies: Vec<(MultibodyJointHandle, Vec<usize>)> = Vec::new();
        let mut multibody_of_root: Vec<Option<usize>> = vec![None; n_tiles];
        for &TreeStep {
            parent,
            child,
            hinge: h,
        } in tree
        {
            let hinge = &hinges[h];
            let super::JointRef::Multibody(joint) = hinge.joint else {
                return None;
            };
            let rb = &bodies[tile_body[child]];
            if !rb.is_dynamic() || hinge.tiles != [parent, child] {
                return None;
            }
            let (mb, link_id) = multibody_joints.get(joint)?;
            let dof = mb.link(link_id)?.assembly_id();
            let (parent_link, root_kin, multibody) = match (link_of_tile[parent], root_of_tile[parent]) {
                (Some(l), _) => (Some(l), Kin::default(), links[l].multibody),
                (None, Some(r)) => {
                    let m = *multibody_of_root[parent].get_or_insert_with(|| {
                        multibodies.push((joint, Vec::new()));
                        multibodies.len() - 1
                    });
                    (None, roots[r], m)
                }
                (None, None) => return None,
            };
            multibodies[multibody].1.push(links.len());
            let mut path = parent_link.map_or_else(Vec::new, |l: usize| links[l].path.clone());
            path.push(links.len());
            let props = &rb.mass_properties().local_mprops;
            let principal = props.principal_inertia();
            link_of_tile[child] = Some(links.len());
            links.push(Link {
                hinge: h,
                tile: child,
                parent: parent_link,
                root_kin,
                axis: super::to_glam(&hinge.axis),
                point_in_parent: super::to_glam(&hinge.point_in_parent),
                point_in_child: super::to_glam(&hinge.point_in_child),
                mass: props.mass(),
                local_com: props.local_com,
                local_inertia: props.reconstruct_inertia_matrix(),
                i_min: principal.x.min(principal.y).min(principal.z),
                path,
                multibody,
                dof,
            });
        }
        if (0..n_tiles).any(|t| link_of_tile[t].is_none() && root_of_tile[t].is_none()) {
            return None;
        }
        let n = links.len();
        let q: Vec<f64> = links.iter().map(|l| hinges[l.hinge].angle).collect();
        Some(Self {
            kin: vec![Kin::default(); n],
            q_synced: q.clone(),
            q,
            qd: vec![0.0; n],
            forces: Vec::with_capacity(n),
            m: DMatrix::zeros(n, n),
            chol: None,
            f: DVector::zeros(n),
            dqd: DVector::zeros(n),
            clamped: vec![None; n],
            free_dqd: DVector::zeros(n),
            limit_columns: DMatrix::zeros(n, n),
            columns: Vec::with_capacity(n),
            links,
            multibodies,
        })
    }

    /// Sets the hinge forces of the frame's steps from `hinge` (by hinge index).
    pub(super) fn set_forces(&mut self, hinge: impl Fn(usize) -> HingeForces) {
        self.forces.clear();
        self.forces.extend(self.links.iter().map(|l| hinge(l.hinge)));
    }

    /// Poses, velocities and velocity-product accelerations of every link from `q`, `qd`.
    fn kinematics(&mut self) {
        for i in 0..self.links.len() {
            let l = &self.links[i];
            let parent = match l.parent {
                Some(p) => self.kin[p],
                None => l.root_kin,
            };
            let (q, qd) = (self.q[i], self.qd[i]);
            let rotation = parent.rotation * Rotation::from_axis_angle(l.axis, q);
            let s = parent.rotation * l.axis;
            let p = parent.translation + parent.rotation * l.point_in_parent;
            let translation = p - rotation * l.point_in_child;
            let com = translation + rotation * l.local_com;
            let omega = parent.omega + s * qd;
            let alpha = parent.alpha + parent.omega.cross(s * qd);
            let r_p = p - parent.com;
            let v_p = parent.v + parent.omega.cross(r_p);
            let a_p = parent.a + parent.alpha.cross(r_p) + parent.omega.cross(parent.omega.cross(r_p));
            let r_c = com - p;
            let r = Matrix::from_quat(rotation);
            self.kin[i] = Kin {
                rotation,
                translation,
                com,
                omega,
                v: v_p + omega.cross(r_c),
                alpha,
                a: a_p + alpha.cross(r_c) + omega.cross(omega.cross(r_c)),
                s,
                p,
                inertia: r * l.local_inertia * r.transpose(),
            };
        }
    }

    /// One step of `h` seconds.
    pub(super) fn step(&mut self, body: &BodyForces, h: f64) -> Result<(), Blowup> {
        self.kinematics();
        self.check(body.max_speed_m_s)?;
        let n = self.links.len();
        self.m.fill(0.0);
        self.f.fill(0.0);
        // M = sum_k J_k^T M_k J_k plus the drag's damping h J^T B J; f = J^T (gravity, drag, bias).
        for k in 0..n {
            let (l, kk) = (&self.links[k], self.kin[k]);
            let b_lin =
                (body.drag_n_s2_per_m2 * kk.v.length() + body.release_rate_per_s * l.mass).min(l.mass / h);
            let b_ang = (body.angular_drag_n_m_s2 * kk.omega.length() + body.release_rate_per_s * l.i_min)
                .min(l.i_min / h);
            let force = (body.gravity - kk.a) * l.mass - kk.v * b_lin;
            let torque = -(kk.inertia * kk.alpha + kk.omega.cross(kk.inertia * kk.omega)) - kk.omega * b_ang;
            self.columns.clear();
            for &j in &l.path {
                let (s, p) = (self.kin[j].s, self.kin[j].p);
                let lin = s.cross(kk.com - p);
                self.columns.push((lin, s, kk.inertia * s));
                self.f[j] += lin.dot(force) + s.dot(torque);
            }
            let (m_lin, m_ang) = (l.mass + h * b_lin, h * b_ang);
            for (a, &j) in l.path.iter().enumerate() {
                let (lin_j, s_j, is_j) = self.columns[a];
                for (b, &m) in l.path.iter().enumerate().skip(a) {
                    let (lin_m, s_m, _) = self.columns[b];
                    let v = m_lin * lin_j.dot(lin_m) + (is_j + s_j * m_ang).dot(s_m);
                    self.m[(j, m)] += v;
                    if m != j {
                        self.m[(m, j)] += v;
                    }
                }
            }
        }
        self.clamped.fill(None);
        // A motor over its torque limit is held at it: each pass holds at least one more, or ends.
        for _ in 0..=n {
            self.factor(h)?;
            self.solve(h);
            let mut again = false;
            for (i, f) in self.forces.iter().enumerate() {
                let Some([k, c, target, max]) = f.motor else {
                    continue;
                };
                if self.clamped[i].is_some() {
                    continue;
                }
                let qd = self.qd[i] + self.dqd[i];
                let tau = -k * (self.q[i] + h * qd - target) - c * qd;
                if tau.abs() > max {
                    self.clamped[i] = Some(max.copysign(tau));
                    again = true;
                }
            }
            if !again {
                break;
            }
        }
        self.limit(h);
        for i in 0..n {
            self.qd[i] += self.dqd[i];
            self.q[i] += h * self.qd[i];
        }
        Ok(())
    }

    /// Factors `M + h C + h^2 K` into `chol`.
    fn factor(&mut self, h: f64) -> Result<(), Blowup> {
        let mut a = match self.chol.take() {
            Some(chol) => chol.unpack_dirty(),
            None => self.m.clone(),
        };
        a.copy_from(&self.m);
        for (i, f) in self.forces.iter().enumerate() {
            let (mut k, mut c) = (f.stiffness, f.damping);
            if let (Some([km, cm, _, _]), None) = (f.motor, self.clamped[i]) {
                k += km;
                c += cm;
            }
            a[(i, i)] += h * c + h * h * k;
        }
        let finite = a.iter().all(|v| v.is_finite());
        self.chol = finite.then(|| Cholesky::new(a)).flatten();
        match self.chol {
            Some(_) => Ok(()),
            None => Err((
                self.links.first().map_or(0, |l| l.tile),
                "or another made the tree's mass matrix indefinite".into(),
            )),
        }
    }

    /// `dqd` becomes the step's velocity change, `(M + h C + h^2 K)^-1 h (f + tau)`, with the hinge
    /// torques `tau` of springs, damping, motors and commands at the end of the step.
    fn solve(&mut self, h: f64) {
        for (i, f) in self.forces.iter().enumerate() {
            let (q, qd) = (self.q[i], self.qd[i]);
            let mut tau = f.torque - f.stiffness * (q + h * qd - f.rest) - f.damping * qd;
            match (f.motor, self.clamped[i]) {
                (_, Some(held)) => tau += held,
                (Some([k, c, target, _]), None) => tau -= k * (q + h * qd - target) + c * qd,
                (None, None) => {}
            }
            self.dqd[i] = h * (self.f[i] + tau);
        }
        if let Some(chol) = &self.chol {
            chol.solve_mut(&mut self.dqd);
        }
    }

    /// Stops every hinge that the step would carry past a limit on that limit, by impulses on those
    /// hinges alone that push it back (an active set on the factored matrix).
    fn limit(&mut self, h: f64) {
        let Some(chol) = &self.chol else {
            return;
        };
        let n = self.links.len();
        let (q, qd, forces) = (&self.q, &self.qd, &self.forces);
        let outside = |i: usize, dqd: &DVector<f64>| {
            let next = q[i] + h * (qd[i] + dqd[i]);
            let [lo, hi] = forces[i].limits;
            (next > hi).then_some(hi).or((next < lo).then_some(lo))
        };
        if !(0..n).any(|i| outside(i, &self.dqd).is_some()) {
            return;
        }
        self.free_dqd.copy_from(&self.dqd);
        let mut active: Vec<(usize, f64)> = Vec::new();
        loop {
            let before = active.len();
            for i in 0..n {
                if let Some(bound) = outside(i, &self.dqd) {
                    if !active.iter().any(|&(j, _)| j == i) {
                        // Column b of `limit_columns`: A^-1 e_i for the b-th active hinge i.
                        let mut column = self.limit_columns.column_mut(active.len());
                        column.fill(0.0);
                        column[i] = 1.0;
                        chol.solve_mut(&mut column);
                        active.push((i, bound));
                    }
                }
            }
            if active.len() == before {
                return;
            }
            // Impulses on the active hinges that put each on its limit: S lambda = r, S = E^T A^-1 E.
            let m = active.len();
            let columns = self.limit_columns.columns(0, m);
            let s = DMatrix::from_fn(m, m, |a, b| columns[(active[a].0, b)]);
            let r = DVector::from_fn(m, |a, _| {
                let (i, bound) = active[a];
                (bound - q[i]) / h - qd[i] - self.free_dqd[i]
            });
            let Some(lambda) = s.lu().solve(&r) else {
                return;
            };
            self.dqd.copy_from(&self.free_dqd);
            self.dqd.gemv(1.0, &columns, &lambda, 1.0);
        }
    }

    fn check(&self, max_speed_m_s: f64) -> Result<(), Blowup> {
        for (l, k) in self.links.iter().zip(&self.kin) {
            if !(k.v.is_finite() && k.omega.is_finite() && k.com.is_finite()) {
                return Err((l.tile, "has a NaN or infinite pose or velocity".into()));
            }
            let speed = k.v.length();
            if speed > max_speed_m_s {
                return Err((
                    l.tile,
                    format!("moves at {speed:.1} m/s (limit {max_speed_m_s} m/s)"),
                ));
            }
        }
        Ok(())
    }

    /// Sets the rapier multibodies, and from them the tiles' bodies, to the tree's state.
    pub(super) fn store(
        &mut self,
        bodies: &mut RigidBodySet,
        multibody_joints: &mut MultibodyJointSet,
        tile_body: &[RigidBodyHandle],
        max_speed_m_s: f64,
    ) -> Result<(), Blowup> {
        self.kinematics();
        self.check(max_speed_m_s)?;
        for (joint, links) in &self.multibodies {
            let Some((mb, _)) = multibody_joints.get_mut(*joint) else {
                continue;
            };
            let mut disp = vec![0.0; mb.ndofs()];
            for &i in links {
                let dof = self.links[i].dof;
                disp[dof] = self.q[i] - self.q_synced[i];
                mb.generalized_velocity_mut()[dof] = self.qd[i];
            }
            mb.apply_displacements(&disp);
            mb.forward_kinematics(bodies, false);
            mb.update_rigid_bodies(bodies, true);
        }
        self.q_synced.clone_from(&self.q);
        for (l, k) in self.links.iter().zip(&self.kin) {
            if let Some(rb) = bodies.get_mut(tile_body[l.tile]) {
                debug_assert!(
                    (rb.translation() - k.translation).length() < 1e-9,
                    "tile {}: the tree puts it at {:?}, rapier's multibody at {:?}",
                    l.tile,
                    k.translation,
                    rb.translation()
                );
                rb.set_linvel(k.v, true);
                rb.set_angvel(k.omega, true);
            }
        }
        Ok(())
    }
}
