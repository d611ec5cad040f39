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

use rapier3d_f64::prelude::*;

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
    /// Where the rapier multibody keeps this hinge: its joint and degree of freedom.
    joint: MultibodyJointHandle,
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
    kin: Vec<Kin>,
    q: Vec<f64>,
    qd: Vec<f64>,
    /// The angles the rapier multibody was last set to.
    q_synced: Vec<f64>,
    // Scratch, n x n row-major.
    m: Vec<f64>,
    chol: Vec<f64>,
    /// The generalized forces of gravity, drag and the velocity products, and the step's velocity change.
    f: Vec<f64>,
    dqd: Vec<f64>,
    /// Motors held at their torque limit this step: the torque they give.
    clamped: Vec<Option<f64>>,
    forces: Vec<HingeForces>,
    /// One body's Jacobian columns along its path: linear part, axis, inertia times axis.
    columns: Vec<(Vector, Vector, Vector)>,
}

impl Tree {
    /// The tree of a world, or `None` unless every tile is a fixed root or a multibody link under one.
    /// `tree` is the kinematic tree's steps in BFS order as `(parent tile, child tile, hinge)`.
    pub(super) fn new(
        bodies: &RigidBodySet,
        multibody_joints: &MultibodyJointSet,
        tile_body: &[RigidBodyHandle],
        tree: &[(usize, usize, usize)],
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
        for &(parent, child, h) in tree {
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
            let (parent_link, root_kin) = match (link_of_tile[parent], root_of_tile[parent]) {
                (Some(l), _) => (Some(l), Kin::default()),
                (None, Some(r)) => (None, roots[r]),
                (None, None) => return None,
            };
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
                joint,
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
            m: vec![0.0; n * n],
            chol: vec![0.0; n * n],
            f: vec![0.0; n],
            dqd: vec![0.0; n],
            clamped: vec![None; n],
            forces: Vec::with_capacity(n),
            columns: Vec::with_capacity(n),
            links,
        })
    }

    /// Takes the hinge angles (unwrapped) and velocities the world holds now.
    pub(super) fn load(&mut self, angle: impl Fn(usize) -> f64, velocity: impl Fn(usize) -> f64) {
        for (i, l) in self.links.iter().enumerate() {
            self.q[i] = angle(l.hinge);
            self.qd[i] = velocity(l.hinge);
        }
        self.q_synced.clone_from(&self.q);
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
    pub(super) fn step(
        &mut self,
        hinge: impl Fn(usize) -> HingeForces,
        body: &BodyForces,
        h: f64,
    ) -> Result<(), Blowup> {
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
                    self.m[j * n + m] += v;
                    if m != j {
                        self.m[m * n + j] += v;
                    }
                }
            }
        }
        let mut forces = std::mem::take(&mut self.forces);
        forces.clear();
        forces.extend(self.links.iter().map(|l| hinge(l.hinge)));
        self.clamped.fill(None);
        // A motor over its torque limit is held at it: each pass holds at least one more, or ends.
        for _ in 0..=n {
            self.factor(&forces, h)?;
            self.solve(&forces, h);
            let mut again = false;
            for (i, f) in forces.iter().enumerate() {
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
        self.limit(&forces, h);
        self.forces = forces;
        for i in 0..n {
            self.qd[i] += self.dqd[i];
            self.q[i] += h * self.qd[i];
        }
        Ok(())
    }

    /// Factors `M + h C + h^2 K` into `chol` (its lower Cholesky factor, row-major).
    fn factor(&mut self, forces: &[HingeForces], h: f64) -> Result<(), Blowup> {
        let n = self.links.len();
        self.chol.copy_from_slice(&self.m);
        for (i, f) in forces.iter().enumerate() {
            let (mut k, mut c) = (f.stiffness, f.damping);
            if let (Some([km, cm, _, _]), None) = (f.motor, self.clamped[i]) {
                k += km;
                c += cm;
            }
            self.chol[i * n + i] += h * c + h * h * k;
        }
        for j in 0..n {
            let row_j = j * n;
            let mut d = self.chol[row_j + j];
            for k in 0..j {
                d -= self.chol[row_j + k] * self.chol[row_j + k];
            }
            if !(d > 0.0 && d.is_finite()) {
                let what = "or another made the tree's mass matrix indefinite".to_string();
                return Err((self.links[j].tile, what));
            }
            let d = d.sqrt();
            self.chol[row_j + j] = d;
            for i in j + 1..n {
                let row_i = i * n;
                let mut v = self.chol[row_i + j];
                for k in 0..j {
                    v -= self.chol[row_i + k] * self.chol[row_j + k];
                }
                self.chol[row_i + j] = v / d;
            }
        }
        Ok(())
    }

    /// Solves `chol chol^T x = x` in place.
    fn substitute(&self, x: &mut [f64]) {
        let n = self.links.len();
        for i in 0..n {
            let row = &self.chol[i * n..i * n + i];
            let v = x[i] - row.iter().zip(&x[..i]).map(|(l, y)| l * y).sum::<f64>();
            x[i] = v / self.chol[i * n + i];
        }
        for i in (0..n).rev() {
            let mut v = x[i];
            for (k, y) in x.iter().enumerate().skip(i + 1) {
                v -= self.chol[k * n + i] * y;
            }
            x[i] = v / self.chol[i * n + i];
        }
    }

    /// `dqd` becomes the step's velocity change, `(M + h C + h^2 K)^-1 h (f + tau)`, with the hinge
    /// torques `tau` of springs, damping, motors and commands at the end of the step.
    fn solve(&mut self, forces: &[HingeForces], h: f64) {
        let mut x = std::mem::take(&mut self.dqd);
        for (i, f) in forces.iter().enumerate() {
            let (q, qd) = (self.q[i], self.qd[i]);
            let mut tau = f.torque - f.stiffness * (q + h * qd - f.rest) - f.damping * qd;
            match (f.motor, self.clamped[i]) {
                (_, Some(held)) => tau += held,
                (Some([k, c, target, _]), None) => tau -= k * (q + h * qd - target) + c * qd,
                (None, None) => {}
            }
            x[i] = h * (self.f[i] + tau);
        }
        self.substitute(&mut x);
        self.dqd = x;
    }

    /// Stops every hinge that the step would carry past a limit on that limit, by impulses on those
    /// hinges alone that push it back (an active set on the factored matrix).
    fn limit(&mut self, forces: &[HingeForces], h: f64) {
        let n = self.links.len();
        let crosses = |i: usize, dqd: f64| {
            let next = self.q[i] + h * (self.qd[i] + dqd);
            next > forces[i].limits[1] || next < forces[i].limits[0]
        };
        if !(0..n).any(|i| crosses(i, self.dqd[i])) {
            return;
        }
        let free = self.dqd.clone();
        let mut active: Vec<(usize, f64)> = Vec::new();
        let mut columns: Vec<Vec<f64>> = Vec::new();
        for _ in 0..n {
            let mut grew = false;
            for i in 0..n {
                let [lo, hi] = forces[i].limits;
                let next = self.q[i] + h * (self.qd[i] + self.dqd[i]);
                let bound = if next > hi {
                    hi
                } else if next < lo {
                    lo
                } else {
                    continue;
                };
                if !active.iter().any(|&(j, _)| j == i) {
                    active.push((i, bound));
                    let mut e = vec![0.0; n];
                    e[i] = 1.0;
                    self.substitute(&mut e);
                    columns.push(e);
                    grew = true;
                }
            }
            if !grew {
                return;
            }
            // Impulses on the active hinges that put each on its limit: S lambda = r, S = E^T A^-1 E.
            let m = active.len();
            let mut s = vec![0.0; m * m];
            let mut r = vec![0.0; m];
            for (a, &(i, bound)) in active.iter().enumerate() {
                for (b, col) in columns.iter().enumerate() {
                    s[a * m + b] = col[i];
                }
                r[a] = (bound - self.q[i]) / h - self.qd[i] - free[i];
            }
            let Some(lambda) = solve_dense(&mut s, &mut r, m) else {
                return;
            };
            self.dqd.clone_from(&free);
            for (col, l) in columns.iter().zip(&lambda) {
                for (d, c) in self.dqd.iter_mut().zip(col) {
                    *d += c * l;
                }
            }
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
        let mut multibodies: Vec<MultibodyJointHandle> = Vec::new();
        for (i, l) in self.links.iter().enumerate() {
            let Some((mb, _)) = multibody_joints.get_mut(l.joint) else {
                continue;
            };
            let mut disp = vec![0.0; mb.ndofs()];
            disp[l.dof] = self.q[i] - self.q_synced[i];
            mb.apply_displacements(&disp);
            mb.generalized_velocity_mut()[l.dof] = self.qd[i];
            if !multibodies
                .iter()
                .any(|&m| same_multibody(multibody_joints, m, l.joint))
            {
                multibodies.push(l.joint);
            }
        }
        self.q_synced.clone_from(&self.q);
        for &joint in &multibodies {
            if let Some((mb, _)) = multibody_joints.get_mut(joint) {
                mb.forward_kinematics(bodies, false);
                mb.update_rigid_bodies(bodies, true);
            }
        }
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

/// Whether two joints belong to the same rapier multibody.
fn same_multibody(set: &MultibodyJointSet, a: MultibodyJointHandle, b: MultibodyJointHandle) -> bool {
    match (set.get(a), set.get(b)) {
        (Some((ma, _)), Some((mb, _))) => std::ptr::eq(ma, mb),
        _ => false,
    }
}

/// Solves the small dense system `s x = r` (`m x m`, row-major) by Gaussian elimination with partial
/// pivoting; `None` if it is singular.
fn solve_dense(s: &mut [f64], r: &mut [f64], m: usize) -> Option<Vec<f64>> {
    for c in 0..m {
        let p = (c..m).max_by(|&a, &b| s[a * m + c].abs().total_cmp(&s[b * m + c].abs()))?;
        if s[p * m + c].abs() < 1e-300 {
            return None;
        }
        if p != c {
            for k in 0..m {
                s.swap(c * m + k, p * m + k);
            }
            r.swap(c, p);
        }
        for row in c + 1..m {
            let f = s[row * m + c] / s[c * m + c];
            for k in c..m {
                s[row * m + k] -= f * s[c * m + k];
            }
            r[row] -= f * r[c];
        }
    }
    let mut x = vec![0.0; m];
    for c in (0..m).rev() {
        let mut v = r[c];
        for k in c + 1..m {
            v -= s[c * m + k] * x[k];
        }
        x[c] = v / s[c * m + c];
    }
    Some(x)
}
