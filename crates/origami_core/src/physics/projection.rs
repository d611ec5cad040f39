//! Direct projection of every hinge constraint (joint mode `projected`, what `auto` uses for large sheets).
//!
//! rapier solves impulse joints by projected Gauss-Seidel, which converges slowly where a few hinges carry
//! a large hanging sheet: its loops open by millimetres, and its multibody is far too slow at that size.
//! In this mode rapier steps without gravity (but for tiles near the ground, `Simulation::hand_gravity`),
//! and its hinge joints are velocity-only rows with no motor
//! (they couple the tiles a contact pushes, keep their limit rows, and keep hinged tiles from colliding),
//! solved only in a sheet that a contact may push and on hinges near a limit (`Simulation::arm_rows`).
//! After every rapier substep this module makes the velocity update (holding the fingertips' contacts in
//! it, [`Projector::hold_contacts`]), then moves the tiles back onto all hinge constraints (and sunk
//! corners out of the ground, [`Projector::ground_rows`]), with one sparse Cholesky factorisation (faer) per substep of the tiles'
//! mass-weighted normal equations
//!
//! `(M + J^T J / mu + W) dx = b`,
//!
//! the smallest mass-weighted change `dx` (6 per dynamic tile: centre-of-mass shift and rotation vector)
//! that closes the residual `e` in `b = -J^T e / mu` (relative velocities, then gaps) as `mu -> 0`. In the
//! velocity update `b` also holds gravity's and the hinge drives' impulses and `W` the drives' implicit
//! stiffness and damping ([`HingeDrive`]), so that rapier's `x += dt v` and this `v += dt a` are one
//! symplectic Euler step. The small `mu` also makes the loops' redundant constraints harmless: `J^T`
//! discards the part of `e` no motion can close. Each hinge holds its two axis end points together (six
//! rows, five independent). The matrix couples only tiles that share a hinge, so it is as sparse as the
//! tile graph; its pattern is fixed, so the fill-reducing ordering (AMD) and the symbolic factorisation
//! are done once, at build. Numbers and limits: `docs/physics.md`, "Projected joints".

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LltRef, SymbolicCholesky, SymmetricOrdering,
};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};
use nalgebra::{Matrix3, Matrix3x6, Matrix6, Vector3, Vector6};
use rapier3d_f64::prelude::*;

use super::{from_glam, mat3_from_glam, to_glam};

/// `1 / mu` relative to the mean tile mass: a solve leaves about `1 / PENALTY_PER_MASS` of the error it
/// can close. On a hanging 16 x 16 Miura sheet (8 substeps x 2 iterations, before rapier's hinge rows were
/// unlocked) 1e4 left 1.1 mm, 1e5 0.36 mm, 1e6 0.11 mm, 1e7 0.035 mm.
const PENALTY_PER_MASS: f64 = 1.0e7;
/// Solves per substep for the velocities (the second removes what the first's regularisation left).
const VELOCITY_ITERATIONS: usize = 2;
/// The largest position step, as a multiple of the worst gap it closes. Near a flat sheet's vertices a
/// Newton step can ask for 1,000 gaps' worth. At 30 the bound also cut the steps after a large release
/// (a 1,024-tile Miura whose springs flip from folded to flat: 3.3 mm of gap after rapier's step, closed
/// to only 81 um in four steps); at 100 it closed them to 19.5 um in fewer factorisations, and every
/// projected test, the flat starts among them, passes at 100 and at 300.
const MAX_STEP_PER_GAP: f64 = 100.0;
/// Halvings of a position step that does not close the gaps.
const BACKTRACKS: usize = 4;
/// A gap left above this after a position step, m, gets up to [`EXTRA_STEPS`] more, each from a fresh
/// factorisation: a fifth of the 0.1 mm. Each halving of it costs about a tenth more time on the
/// 32 x 32 Miura sheet (10 um: 0.7-0.9x real time; 20 um: 1.1x; 50 um: 1.1-1.2x).
const GAP_TOLERANCE_M: f64 = 2.0e-5;
/// What is left after them carries over to the next substep. Near flat, where the linearisation
/// converges only linearly, up to 20 closed the first frames of a fold from flat faster, but cost 1.5x on
/// an unclosable start (the 16 x 16 Miura at 8 x 8 from +-0.5 rad: 91 ms a frame against 60 at 3), so
/// after [`CONVERGING_AFTER`] steps more are taken only while each closes at least a tenth of the gap.
/// They matter where a hand pokes a sheet: a 144-tile Miura with 1e-4 N m/rad springs, hanging from its
/// root and poked at random for a minute, opened its hinges by up to 2.5 mm (1 x 4) and 3.5 mm (2 x 4)
/// with 3 steps, and by 0.019 mm with these. The fold-and-release benchmarks never needed more than 3.
const EXTRA_STEPS: usize = 12;
/// Extra steps always allowed before [`EXTRA_STEPS`]'s convergence test applies.
const CONVERGING_AFTER: usize = 3;

/// What turns a hinge, applied inside the velocity solve: a passive spring `-k (theta - rest) - c omega`
/// and an actuator's position motor of the same form, its torque clamped to `max_torque`. Solved
/// implicitly with the whole sheet's inertia, so a stiff spring on a light tile needs no small step and
/// holds its load exactly (rapier's joint motors see only the two tiles of their hinge: at 2 substeps a
/// 0.01 N m/rad spring held sheet16's corner 2.5 deg off under gravity).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(super) struct HingeDrive {
    pub stiffness: f64,
    pub damping: f64,
    pub rest: f64,
    pub motor_stiffness: f64,
    pub motor_damping: f64,
    pub motor_target: f64,
    pub motor_max_torque: f64,
}

impl HingeDrive {
    /// This substep's implicit stiffness and damping, and the explicit torque at the hinge's angle
    /// `theta` (N m/rad, N m s/rad, N m). An actuator whose spring asks for more than its torque limit
    /// pushes with the limit, explicitly; its damping stays implicit (explicit, it made a tetrahedron's
    /// light flaps flap at 8 substeps).
    fn linearise(&self, theta: f64) -> (f64, f64, f64) {
        let passive = -self.stiffness * (theta - self.rest);
        let motor = -self.motor_stiffness * (theta - self.motor_target);
        let damping = self.damping + self.motor_damping;
        if motor.abs() <= self.motor_max_torque {
            (self.stiffness + self.motor_stiffness, damping, passive + motor)
        } else {
            let limit = self.motor_max_torque;
            (self.stiffness, damping, passive + motor.clamp(-limit, limit))
        }
    }
}

/// A point of a tile that a fingertip touches or nearly touches, held in the velocity update and the
/// position step. Without it the projection adds the hinge springs after rapier has solved the
/// fingertip's contact without them; at 1/30 s a light tile's spring weight `dt^2 k + dt c` is many times
/// its inertia, so the update snapped a pressed hinge back through the fingertip (`docs/physics.md`,
/// "Fingertip contacts held in the projection").
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct ContactRow {
    /// The fingertip's index, and the tile it touches.
    pub tip: usize,
    pub tile: usize,
    /// The contact point on the tile's surface, in the tile's body frame.
    pub local_point: Vector3<f64>,
    /// Unit normal (world) along which the fingertip pushes the tile.
    pub normal: Vector3<f64>,
    /// The fingertip's velocity (world, m/s).
    pub tip_velocity: Vector3<f64>,
    /// Signed separation, m (negative: penetration).
    pub dist: f64,
    pub friction: f64,
    /// The largest normal impulse the fingertip can hand a tile in one substep, N s (the paper's
    /// collision-force cap `F_c dt = M V_h`).
    pub max_impulse: f64,
}

/// How deep a tile's collider corner must be below the ground, m, to become a row of the projection
/// ([`Projector::ground_rows`]). Shallower contacts are rapier's: they are its resting contacts.
const GROUND_DEPTH_M: f64 = 1.0e-4;

/// How near the ground a tile's collider must come, m, for rapier to give it gravity
/// ([`Projector::lying_on_ground`]): a third of a tile's thickness.
const GROUND_GRAVITY_M: f64 = 5.0e-4;

/// The least `z` component of a tile's normal for it to lie flat on the ground
/// ([`Projector::lying_on_ground`]): within 3 deg of flat.
const FLAT_ON_GROUND_COS: f64 = 0.9986;

/// Projected Gauss-Seidel sweeps over the contacts' small system (three unknowns per contact; a sweep
/// costs nothing beside a factorisation).
const CONTACT_SWEEPS: usize = 50;

/// One hinge: its tiles, their blocks among the unknowns (`None`: a fixed tile), and its two axis end
/// points in each tile's body frame.
#[derive(Debug, Clone, Copy)]
struct Hinge {
    /// The simulation's index of this hinge.
    index: usize,
    /// Its axis in tile 0's frame.
    axis: Vector3<f64>,
    tiles: [usize; 2],
    blocks: [Option<usize>; 2],
    /// `points[k] = [in tile 0's frame, in tile 1's frame]`.
    points: [[Vector3<f64>; 2]; 2],
    /// Position in its column of the off-diagonal block, when both tiles are dynamic.
    off_rank: Option<usize>,
}

/// The hinge-constraint projector of one world.
pub(super) struct Projector {
    /// Per dynamic tile (block): its tile, mass and body-frame inertia about its centre of mass.
    block_tile: Vec<usize>,
    /// Per tile, its block (`None`: a fixed tile).
    block_of_tile: Vec<Option<usize>>,
    mass: Vec<f64>,
    local_inertia: Vec<Matrix3<f64>>,
    hinges: Vec<Hinge>,
    /// Per simulation hinge, its drive; per projector hinge, this substep's implicit coefficient
    /// `dt^2 k + dt c` and explicit impulse (N m s) about its axis.
    drives: Vec<HingeDrive>,
    drive_weight: Vec<f64>,
    drive_impulse: Vec<f64>,
    /// Gravity, m/s^2, applied here rather than by rapier (see [`Projector::project`]), except to the
    /// blocks rapier gives it to this substep (`by_rapier`, [`Projector::lying_on_ground`]).
    gravity: Vector3<f64>,
    by_rapier: Vec<bool>,
    penalty: f64,
    /// Lower triangle of the matrix, compressed by columns; its values are rebuilt every substep.
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    values: Vec<f64>,
    symbolic: SymbolicCholesky<usize>,
    factor: Vec<f64>,
    factor_scratch: MemBuffer,
    solve_scratch: MemBuffer,
    /// Two right-hand sides, column-major: the velocity update's, then the position step's.
    rhs: Vec<f64>,
    /// Per block, this substep's centre of mass and world rotation.
    com: Vec<Vector3<f64>>,
    rotation: Vec<Matrix3<f64>>,
    /// Per block, the farthest corner of its tile from its centroid, m (for the step bound).
    extent: Vec<f64>,
    /// Per block, its collider's corners in the tile's body frame; the ground's height, m, if any; and this
    /// substep's ground rows: (block, corner in the body frame).
    hull: Vec<Vec<Vector3<f64>>>,
    ground_z: Option<f64>,
    ground_rows: Vec<(usize, Vector3<f64>)>,
    /// A position step's start poses and solution, kept between calls so the hot path does not allocate.
    start: Vec<Pose>,
    step: Vec<f64>,
    /// This substep's fingertip contacts, and the impulse each handed its tile (N s, world).
    contacts: Vec<ContactRow>,
    contact_impulse: Vec<Vector3<f64>>,
}

/// faer's symbolic analysis, always supernodal. faer picks its scalar simplicial factorisation for sheets
/// below about 1,000 tiles, by a flop-count rule; on these 6 x 6-block matrices the supernodal one is 1.5
/// to 4 times faster at every size measured (Miura sheets, numeric factorisation, two runs: 36 tiles 0.12
/// -> 0.06-0.10 ms, 96 tiles 0.53-0.75 -> 0.22-0.37, 144 tiles 1.0-1.8 -> 0.45-0.66, 256 tiles 2.5-4.9 ->
/// 0.9-1.1), and the same at 1,024 tiles, where faer already chose it (5.5-6.2 ms).
fn symbolic_params() -> CholeskySymbolicParams<'static> {
    CholeskySymbolicParams {
        supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
        ..Default::default()
    }
}

/// One point's velocity Jacobian on a body with centre of mass `com`: `[I, -[r]x]`, `r = p - com`.
fn point_jacobian(p: &Vector3<f64>, com: &Vector3<f64>) -> Matrix3x6<f64> {
    let r = p - com;
    let mut j = Matrix3x6::zeros();
    j.fixed_view_mut::<3, 3>(0, 0).fill_with_identity();
    j.fixed_view_mut::<3, 3>(0, 3).copy_from(&-r.cross_matrix());
    j
}

/// `sum_k J_k(r_k)^T J_k(s_k)` over a hinge's two points, where `J(r) = [I, -[r]x]` is the velocity
/// Jacobian of the point at lever arm `r` from a centre of mass (rows from `r`'s body, columns from `s`'s):
/// `[[I, -[s]x], [[r]x, (r . s) I - s r^T]]` per point. In closed form, and both points' sum added at once,
/// assembly takes 0.3 ms of a 1,024-tile sheet's factorisation; with nalgebra's products per point, 0.9-1.8
/// ms.
fn point_pair_normal(r: &[Vector3<f64>; 2], s: &[Vector3<f64>; 2]) -> Matrix6<f64> {
    let (sr, ss) = (r[0] + r[1], s[0] + s[1]);
    let mut rot = Matrix3::identity() * (r[0].dot(&s[0]) + r[1].dot(&s[1]));
    rot -= s[0] * r[0].transpose() + s[1] * r[1].transpose();
    let mut m = Matrix6::zeros();
    m.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(Matrix3::identity() * 2.0));
    m.fixed_view_mut::<3, 3>(0, 3).copy_from(&-ss.cross_matrix());
    m.fixed_view_mut::<3, 3>(3, 0).copy_from(&sr.cross_matrix());
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(&rot);
    m
}

/// The sheet a projector is built for: its tiles and hinges.
pub(super) struct Sheet<'a> {
    /// Per tile: its body, the farthest corner of its polygon from its centroid (m), and its collider's
    /// corners in its body frame.
    pub tile_body: &'a [RigidBodyHandle],
    pub tile_extent: &'a [f64],
    pub tile_hull: &'a [Vec<Vector3<f64>>],
    /// Per hinge: its tile pair, its axis end points (`[k] = [in tile 0's frame, in tile 1's frame]`) and
    /// its axis in tile 0's frame.
    pub hinge_tiles: &'a [[usize; 2]],
    pub hinge_points: &'a [[[Vector3<f64>; 2]; 2]],
    pub hinge_axes: &'a [Vector3<f64>],
}

/// Adds `d` (6: linear, then angular velocity) to a body's velocities.
fn add_velocity(rb: &mut RigidBody, d: &[f64]) {
    let linvel = rb.linvel() + Vector::new(d[0], d[1], d[2]);
    let angvel = rb.angvel() + Vector::new(d[3], d[4], d[5]);
    rb.set_linvel(linvel, false);
    rb.set_angvel(angvel, false);
}

impl Projector {
    /// Builds the projector of `sheet`'s hinges, with the ground at `ground_z` (m) if any. `Ok(None)` when
    /// no hinge joins a dynamic tile; `Err` (a reason) if faer cannot analyse the pattern.
    pub(super) fn new(
        bodies: &RigidBodySet,
        sheet: &Sheet,
        ground_z: Option<f64>,
        gravity: Vector3<f64>,
    ) -> Result<Option<Self>, &'static str> {
        let Sheet {
            tile_body,
            tile_extent,
            tile_hull,
            hinge_tiles,
            hinge_points,
            hinge_axes,
        } = *sheet;
        let mut block_of_tile = vec![None; tile_body.len()];
        let mut block_tile = Vec::new();
        let mut mass = Vec::new();
        let mut local_inertia = Vec::new();
        let mut extent = Vec::new();
        let mut hull = Vec::new();
        for (tile, &b) in tile_body.iter().enumerate() {
            let rb = &bodies[b];
            if rb.is_dynamic() {
                block_of_tile[tile] = Some(block_tile.len());
                block_tile.push(tile);
                let props = &rb.mass_properties().local_mprops;
                mass.push(props.mass());
                local_inertia.push(mat3_from_glam(&props.reconstruct_inertia_matrix()));
                extent.push(tile_extent[tile]);
                hull.push(tile_hull[tile].clone());
            }
        }
        let n_blocks = block_tile.len();
        let mut below = vec![Vec::new(); n_blocks];
        let mut hinges: Vec<Hinge> = hinge_tiles
            .iter()
            .zip(hinge_points)
            .enumerate()
            .map(|(index, (&tiles, &points))| Hinge {
                index,
                axis: hinge_axes[index],
                tiles,
                blocks: [block_of_tile[tiles[0]], block_of_tile[tiles[1]]],
                points,
                off_rank: None,
            })
            .filter(|h| h.blocks.iter().any(Option::is_some))
            .collect();
        if hinges.is_empty() {
            return Ok(None);
        }
        for h in &hinges {
            if let [Some(a), Some(b)] = h.blocks {
                if a != b {
                    below[a.min(b)].push(a.max(b));
                }
            }
        }
        for list in &mut below {
            list.sort_unstable();
            list.dedup();
        }
        for h in &mut hinges {
            if let [Some(a), Some(b)] = h.blocks {
                let (hi, lo) = (a.max(b), a.min(b));
                h.off_rank = below[lo].binary_search(&hi).ok();
            }
        }
        let n = 6 * n_blocks;
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::new();
        col_ptr.push(0);
        for (j, list) in below.iter().enumerate() {
            for c in 0..6 {
                row_idx.extend((c..6).map(|r| 6 * j + r));
                for &i in list {
                    row_idx.extend((0..6).map(|r| 6 * i + r));
                }
                col_ptr.push(row_idx.len());
            }
        }
        let pattern = SymbolicSparseColMatRef::new_checked(n, n, &col_ptr, None, &row_idx);
        let symbolic =
            factorize_symbolic_cholesky(pattern, Side::Lower, SymmetricOrdering::Amd, symbolic_params())
                .map_err(|_| "the hinge projection's symbolic factorisation failed")?;
        let factor_scratch =
            MemBuffer::new(symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()));
        let solve_scratch = MemBuffer::new(symbolic.solve_in_place_scratch::<f64>(2, Par::Seq));
        let mean_mass = mass.iter().sum::<f64>() / n_blocks.max(1) as f64;
        let n_hinges = hinges.len();
        Ok(Some(Self {
            gravity,
            by_rapier: vec![false; n_blocks],
            drives: vec![HingeDrive::default(); hinge_tiles.len()],
            drive_weight: vec![0.0; n_hinges],
            drive_impulse: vec![0.0; n_hinges],
            block_tile,
            block_of_tile,
            penalty: PENALTY_PER_MASS * mean_mass,
            mass,
            local_inertia,
            hinges,
            values: vec![0.0; row_idx.len()],
            factor: vec![0.0; symbolic.len_val()],
            col_ptr,
            row_idx,
            symbolic,
            factor_scratch,
            solve_scratch,
            rhs: vec![0.0; 2 * n],
            com: vec![Vector3::zeros(); n_blocks],
            rotation: vec![Matrix3::identity(); n_blocks],
            extent,
            hull,
            ground_z,
            ground_rows: Vec::new(),
            start: Vec::with_capacity(n_blocks),
            step: vec![0.0; n],
            contacts: Vec::new(),
            contact_impulse: Vec::new(),
        }))
    }

    /// Adds `m` to block (`bi`, `bj`) of the lower triangle (`bi >= bj`; `rank` is `bi`'s position in
    /// `below[bj]` when `bi > bj`).
    fn add_block(&mut self, bi: usize, bj: usize, rank: Option<usize>, m: &Matrix6<f64>) {
        for c in 0..6 {
            let start = self.col_ptr[6 * bj + c];
            if bi == bj {
                for r in c..6 {
                    self.values[start + r - c] += m[(r, c)];
                }
            } else if let Some(rank) = rank {
                let base = start + (6 - c) + 6 * rank;
                for r in 0..6 {
                    self.values[base + r] += m[(r, c)];
                }
            }
        }
    }

    /// World position of hinge `h`'s point `k` as tile `side` carries it.
    fn world_point(
        bodies: &RigidBodySet,
        tile_body: &[RigidBodyHandle],
        h: &Hinge,
        k: usize,
        side: usize,
    ) -> Vector3<f64> {
        let pose = bodies[tile_body[h.tiles[side]]].position();
        from_glam(pose.transform_point(to_glam(&h.points[k][side])))
    }

    /// Reads the blocks' poses and factorises this configuration's matrix. `false` if it is not
    /// numerically positive definite (never expected: `M` alone is).
    fn factorise(&mut self, bodies: &RigidBodySet, tile_body: &[RigidBodyHandle], drives: bool) -> bool {
        for (k, &tile) in self.block_tile.iter().enumerate() {
            let rb = &bodies[tile_body[tile]];
            self.com[k] = from_glam(rb.center_of_mass());
            self.rotation[k] = mat3_from_glam(&glamx::DMat3::from_quat(rb.position().rotation));
        }
        self.values.iter_mut().for_each(|v| *v = 0.0);
        for k in 0..self.block_tile.len() {
            let rot = self.rotation[k];
            let mut m = Matrix6::zeros();
            m.fixed_view_mut::<3, 3>(0, 0)
                .copy_from(&(Matrix3::identity() * self.mass[k]));
            m.fixed_view_mut::<3, 3>(3, 3)
                .copy_from(&(rot * self.local_inertia[k] * rot.transpose()));
            self.add_block(k, k, None, &m);
        }
        let pen = self.penalty;
        for hi in 0..self.hinges.len() {
            let h = self.hinges[hi];
            let p = [0, 1].map(|k| Self::world_point(bodies, tile_body, &h, k, 0));
            // Each side's lever arms to the two points, and the two points' blocks of pen J^T J summed.
            let arms = h.blocks.map(|b| b.map(|b| p.map(|pk| pk - self.com[b])));
            for (block, r) in h.blocks.iter().zip(&arms) {
                if let (Some(b), Some(r)) = (block, r) {
                    self.add_block(*b, *b, None, &(point_pair_normal(r, r) * pen));
                }
            }
            if let ([Some(a), Some(b)], [Some(ra), Some(rb)]) = (h.blocks, &arms) {
                // c = p_a - p_b: the cross term carries a minus sign.
                let (hi_b, lo_b, rh, rl) = if a > b { (a, b, ra, rb) } else { (b, a, rb, ra) };
                self.add_block(hi_b, lo_b, h.off_rank, &(point_pair_normal(rh, rl) * -pen));
            }
        }
        for i in 0..self.ground_rows.len() {
            let (b, corner) = self.ground_rows[i];
            let g = self.ground_jacobian(b, &corner, bodies, tile_body);
            self.add_block(b, b, None, &(g * g.transpose() * pen));
        }
        if drives {
            for hi in 0..self.hinges.len() {
                let w = self.drive_weight[hi];
                if w == 0.0 {
                    continue;
                }
                let h = self.hinges[hi];
                let u = self.hinge_axis(&h, bodies, tile_body);
                let mut uu = Matrix6::zeros();
                uu.fixed_view_mut::<3, 3>(3, 3)
                    .copy_from(&(u * u.transpose() * w));
                for b in h.blocks.iter().flatten() {
                    self.add_block(*b, *b, None, &uu);
                }
                if let [Some(a), Some(b)] = h.blocks {
                    self.add_block(a.max(b), a.min(b), h.off_rank, &-uu);
                }
            }
        }
        let a = SparseColMatRef::new(
            SymbolicSparseColMatRef::new_checked(
                self.step.len(),
                self.step.len(),
                &self.col_ptr,
                None,
                &self.row_idx,
            ),
            &self.values,
        );
        self.symbolic
            .factorize_numeric_llt(
                &mut self.factor,
                a,
                Side::Lower,
                Default::default(),
                Par::Seq,
                MemStack::new(&mut self.factor_scratch),
                Default::default(),
            )
            .is_ok()
    }

    /// Fills `rhs`'s column for velocities (`velocity`) or gaps with `-pen J^T e`, where `e[h][k]` is hinge
    /// `h`'s point-`k` relative velocity or position gap, and returns the largest residual.
    fn fill_rhs(&mut self, bodies: &RigidBodySet, tile_body: &[RigidBodyHandle], velocity: bool) -> f64 {
        let n = self.step.len();
        let column = if velocity { 0..n } else { n..2 * n };
        let rhs = &mut self.rhs[column];
        rhs.iter_mut().for_each(|v| *v = 0.0);
        let mut worst = 0.0_f64;
        for h in &self.hinges {
            for k in 0..2 {
                let p = [0, 1].map(|s| Self::world_point(bodies, tile_body, h, k, s));
                let e = if velocity {
                    let v = [0, 1].map(|s| {
                        let rb = &bodies[tile_body[h.tiles[s]]];
                        from_glam(rb.velocity_at_point(to_glam(&p[0])))
                    });
                    v[0] - v[1]
                } else {
                    p[0] - p[1]
                };
                worst = worst.max(e.norm());
                for s in 0..2 {
                    if let Some(b) = h.blocks[s] {
                        let sign = if s == 0 { -1.0 } else { 1.0 };
                        let g: Vector6<f64> =
                            point_jacobian(&p[0], &self.com[b]).transpose() * e * (sign * self.penalty);
                        for r in 0..6 {
                            rhs[6 * b + r] += g[r];
                        }
                    }
                }
            }
        }
        // The ground rows: hold a sunk corner's vertical velocity at zero, and lift it out by its depth.
        for i in 0..self.ground_rows.len() {
            let (b, corner) = self.ground_rows[i];
            let (p, depth) = self.ground_depth(b, &corner, bodies, tile_body);
            if depth <= 0.0 {
                continue; // lifted out by an earlier step of this substep
            }
            let wanted = if velocity {
                -from_glam(bodies[tile_body[self.block_tile[b]]].velocity_at_point(to_glam(&p))).z
            } else {
                worst = worst.max(depth);
                depth
            };
            let g = self.ground_jacobian(b, &corner, bodies, tile_body) * (wanted * self.penalty);
            let n = self.step.len();
            let offset = if velocity { 0 } else { n };
            for r in 0..6 {
                self.rhs[offset + 6 * b + r] += g[r];
            }
        }
        worst
    }

    /// The worst gap between a hinge's end points as its two tiles place them, m.
    fn worst_gap(&self, bodies: &RigidBodySet, tile_body: &[RigidBodyHandle]) -> f64 {
        let mut worst = self
            .ground_rows
            .iter()
            .map(|(b, corner)| self.ground_depth(*b, corner, bodies, tile_body).1)
            .fold(0.0_f64, f64::max);
        for h in &self.hinges {
            for k in 0..2 {
                let p = [0, 1].map(|s| Self::world_point(bodies, tile_body, h, k, s));
                worst = worst.max((p[0] - p[1]).norm());
            }
        }
        worst
    }

    /// Hinge `h`'s axis in the world, as tile 0 carries it.
    fn hinge_axis(&self, h: &Hinge, bodies: &RigidBodySet, tile_body: &[RigidBodyHandle]) -> Vector3<f64> {
        from_glam(bodies[tile_body[h.tiles[0]]].rotation() * to_glam(&h.axis))
    }

    /// Finds this substep's ground rows: every collider corner more than [`GROUND_DEPTH_M`] below the
    /// ground. rapier's contacts push a sunk tile out only locally, and its hinges, held here, pulled it
    /// back: a 144-tile sheet dropped 5 cm onto the ground ended with 60 tiles 8 mm under it. As rows of
    /// the projection, the whole sheet moves to lift them, in the position step, and they cannot sink
    /// further in the velocity update.
    fn ground_rows(&mut self, bodies: &RigidBodySet, tile_body: &[RigidBodyHandle]) {
        self.ground_rows.clear();
        let Some(z) = self.ground_z else {
            return;
        };
        for (b, &tile) in self.block_tile.iter().enumerate() {
            let pose = bodies[tile_body[tile]].position();
            for corner in &self.hull[b] {
                if z - pose.transform_point(to_glam(corner)).z > GROUND_DEPTH_M {
                    self.ground_rows.push((b, *corner));
                }
            }
        }
    }

    /// A ground row's corner in the world, and its depth below the ground, m (negative above it).
    fn ground_depth(
        &self,
        b: usize,
        corner: &Vector3<f64>,
        bodies: &RigidBodySet,
        tile_body: &[RigidBodyHandle],
    ) -> (Vector3<f64>, f64) {
        let p = from_glam(
            bodies[tile_body[self.block_tile[b]]]
                .position()
                .transform_point(to_glam(corner)),
        );
        (p, self.ground_z.unwrap_or(f64::NEG_INFINITY) - p.z)
    }

    /// A ground row's Jacobian on its block: the corner's vertical velocity, `[e_z; r x e_z]`.
    fn ground_jacobian(
        &self,
        b: usize,
        corner: &Vector3<f64>,
        bodies: &RigidBodySet,
        tile_body: &[RigidBodyHandle],
    ) -> Vector6<f64> {
        let (p, _) = self.ground_depth(b, corner, bodies, tile_body);
        point_jacobian(&p, &self.com[b]).transpose() * Vector3::z()
    }

    /// Per tile (of `tile_body`), whether it lies on the ground: a dynamic tile whose collider comes within
    /// [`GROUND_GRAVITY_M`] of the ground, lying within 3 deg of flat. rapier gives these tiles gravity
    /// this substep (`Simulation::hand_gravity`), so this velocity update leaves it out for them.
    pub(super) fn lying_on_ground(
        &mut self,
        bodies: &RigidBodySet,
        tile_body: &[RigidBodyHandle],
    ) -> Vec<bool> {
        let mut on_tile = vec![false; tile_body.len()];
        let Some(z) = self.ground_z else {
            self.by_rapier.iter_mut().for_each(|r| *r = false);
            return on_tile;
        };
        for (k, &tile) in self.block_tile.iter().enumerate() {
            let pose = bodies[tile_body[tile]].position();
            let lowest = self.hull[k]
                .iter()
                .map(|c| pose.transform_point(to_glam(c)).z)
                .fold(f64::INFINITY, f64::min);
            let flat = (pose.rotation * Vector::Z).z.abs() > FLAT_ON_GROUND_COS;
            self.by_rapier[k] = lowest - z < GROUND_GRAVITY_M && flat;
            on_tile[tile] = self.by_rapier[k];
        }
        on_tile
    }

    /// Sets this substep's fingertip contacts (before [`Projector::project`]).
    pub(super) fn set_contacts(&mut self, rows: Vec<ContactRow>) {
        self.contact_impulse = vec![Vector3::zeros(); rows.len()];
        self.contacts = rows;
    }

    /// The last substep's contacts that pushed, and the impulse each handed its tile (N s, world).
    pub(super) fn contact_impulses(&self) -> impl Iterator<Item = (&ContactRow, Vector3<f64>)> {
        self.contacts
            .iter()
            .zip(&self.contact_impulse)
            .filter(|(row, j)| j.dot(&row.normal) > 0.0)
            .map(|(row, j)| (row, *j))
    }

    /// Holds the fingertips' contacts, and the ground's, against the velocity update: the impulses
    /// `lambda` that keep each contact point from approaching its fingertip faster than closes its gap in
    /// the substep `dt`, pushing only (`0 <= lambda_n <= ` the fingertip's cap) and within the friction
    /// cone, and each tile corner that this velocity would carry into the ground from coming down further
    /// than onto it; all applied through the hinge-constrained compliance `A^-1` of this substep's
    /// factorisation. With `G` the contacts' Jacobian (normal and two tangents for a fingertip, the normal
    /// for the ground), the small system `G A^-1 G^T lambda + b` is solved by projected Gauss-Seidel, and
    /// `dv = A^-1 G^T lambda`: the sheet and its springs answer the fingertip, and the ground, as one body,
    /// as a multibody's contact solve would. Without the ground's, rapier's next contact solve stopped the
    /// tiles that met the ground one by one and let their neighbours fall on: a folded 64-tile Miura
    /// dropped 5 mm onto the ground was left with 2.4 mm of hinge gap, and the position step closing it
    /// flattened the sheet in one frame.
    fn hold_contacts(&mut self, bodies: &mut RigidBodySet, tile_body: &[RigidBodyHandle], dt: f64) {
        let rows: Vec<(usize, ContactRow)> = self
            .contacts
            .iter()
            .enumerate()
            .filter_map(|(c, row)| self.block_of_tile[row.tile].map(|_| (c, *row)))
            .collect();
        // Per unknown: its block, its Jacobian row on that block, and the relative velocity it starts at.
        let mut block = Vec::new();
        let mut g = Vec::new();
        let mut b = Vec::new();
        for (_, row) in &rows {
            let k = self.block_of_tile[row.tile].unwrap_or_default();
            let rb = &bodies[tile_body[row.tile]];
            let p = from_glam(rb.position().transform_point(to_glam(&row.local_point)));
            let v = from_glam(rb.velocity_at_point(to_glam(&p))) - row.tip_velocity;
            let [t1, t2] = crate::math::plane_basis(&row.normal);
            for (i, d) in [row.normal, t1, t2].into_iter().enumerate() {
                block.push(k);
                g.push(point_jacobian(&p, &self.com[k]).transpose() * d);
                // The normal may approach by the gap's worth in one substep.
                b.push(d.dot(&v) + if i == 0 { row.dist.max(0.0) / dt } else { 0.0 });
            }
        }
        // The ground's: a corner that this velocity would carry more than GROUND_DEPTH_M into the ground in
        // the next substep may come down only to it, pushed up without limit or friction.
        let first_ground = block.len();
        if let Some(z) = self.ground_z {
            for (k, &tile) in self.block_tile.iter().enumerate() {
                let rb = &bodies[tile_body[tile]];
                for corner in &self.hull[k] {
                    let p = from_glam(rb.position().transform_point(to_glam(corner)));
                    let height = p.z - z;
                    let vz = rb.velocity_at_point(to_glam(&p)).z;
                    if height < -GROUND_DEPTH_M || height + dt * vz >= -GROUND_DEPTH_M {
                        continue; // a row of the matrix already, or not reaching the ground
                    }
                    block.push(k);
                    g.push(point_jacobian(&p, &self.com[k]).transpose() * Vector3::z());
                    b.push(vz + height.max(0.0) / dt);
                }
            }
        }
        if block.is_empty() {
            return;
        }
        let n = self.step.len();
        let m = block.len();
        let mut y = vec![0.0; n * m];
        for (k, gk) in g.iter().enumerate() {
            y[k * n + 6 * block[k]..k * n + 6 * block[k] + 6].copy_from_slice(gk.as_slice());
        }
        let mut scratch = MemBuffer::new(self.symbolic.solve_in_place_scratch::<f64>(m, Par::Seq));
        LltRef::new(&self.symbolic, &self.factor).solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(&mut y, n, m),
            Par::Seq,
            MemStack::new(&mut scratch),
        );
        let delassus: Vec<f64> = (0..m * m)
            .map(|kl| {
                let (k, l) = (kl / m, kl % m);
                g[k].dot(&Vector6::from_column_slice(
                    &y[l * n + 6 * block[k]..l * n + 6 * block[k] + 6],
                ))
            })
            .collect();
        let mut lambda = vec![0.0; m];
        let residual = |lambda: &[f64], k: usize| -> f64 {
            b[k] + (0..m).map(|l| delassus[k * m + l] * lambda[l]).sum::<f64>()
        };
        for _ in 0..CONTACT_SWEEPS {
            for (c, (_, row)) in rows.iter().enumerate() {
                let k = 3 * c;
                if delassus[k * m + k] <= 0.0 {
                    continue;
                }
                let normal = lambda[k] - residual(&lambda, k) / delassus[k * m + k];
                lambda[k] = normal.clamp(0.0, row.max_impulse);
                for t in [k + 1, k + 2] {
                    if delassus[t * m + t] > 0.0 {
                        lambda[t] -= residual(&lambda, t) / delassus[t * m + t];
                    }
                }
                let limit = row.friction * lambda[k];
                let tangential = lambda[k + 1].hypot(lambda[k + 2]);
                if tangential > limit {
                    lambda[k + 1] *= limit / tangential;
                    lambda[k + 2] *= limit / tangential;
                }
            }
            for k in first_ground..m {
                if delassus[k * m + k] > 0.0 {
                    lambda[k] = (lambda[k] - residual(&lambda, k) / delassus[k * m + k]).max(0.0);
                }
            }
        }
        for (kb, &tile) in self.block_tile.iter().enumerate() {
            let mut d = Vector6::zeros();
            for (k, l) in lambda.iter().enumerate() {
                if *l != 0.0 {
                    d += Vector6::from_column_slice(&y[k * n + 6 * kb..k * n + 6 * kb + 6]) * *l;
                }
            }
            if d == Vector6::zeros() {
                continue;
            }
            add_velocity(&mut bodies[tile_body[tile]], d.as_slice());
        }
        for (c, (index, row)) in rows.iter().enumerate() {
            let [t1, t2] = crate::math::plane_basis(&row.normal);
            self.contact_impulse[*index] =
                row.normal * lambda[3 * c] + t1 * lambda[3 * c + 1] + t2 * lambda[3 * c + 2];
        }
    }

    /// Sets hinge `h`'s drive (the simulation's hinge index).
    pub(super) fn set_drive(&mut self, h: usize, drive: HingeDrive) {
        self.drives[h] = drive;
    }

    /// This substep's drive coefficients at the hinge angles `angle_of(h)` (the simulation's hinge `h`, rad).
    fn linearise_drives(
        &mut self,
        bodies: &RigidBodySet,
        tile_body: &[RigidBodyHandle],
        angle_of: impl Fn(usize) -> f64,
        dt: f64,
    ) {
        for hi in 0..self.hinges.len() {
            let h = self.hinges[hi];
            let drive = self.drives[h.index];
            if drive == HingeDrive::default() {
                self.drive_weight[hi] = 0.0;
                self.drive_impulse[hi] = 0.0;
                continue;
            }
            let u = self.hinge_axis(&h, bodies, tile_body);
            let w = h.tiles.map(|t| from_glam(bodies[tile_body[t]].angvel()));
            let omega = (w[1] - w[0]).dot(&u);
            let (k, c, torque) = drive.linearise(angle_of(h.index));
            // Implicit Euler: the torque at the end of the step, theta + dt omega' and omega'.
            let weight = dt * dt * k + dt * c;
            self.drive_weight[hi] = weight;
            self.drive_impulse[hi] = dt * torque - weight * omega;
        }
    }

    /// Adds each hinge's drive impulse to `rhs`: `+u` on tile 1's rotation, `-u` on tile 0's.
    fn add_drive_rhs(&mut self, bodies: &RigidBodySet, tile_body: &[RigidBodyHandle]) {
        for hi in 0..self.hinges.len() {
            let impulse = self.drive_impulse[hi];
            if impulse == 0.0 {
                continue;
            }
            let h = self.hinges[hi];
            let u = self.hinge_axis(&h, bodies, tile_body);
            for (s, block) in h.blocks.iter().enumerate() {
                if let Some(b) = block {
                    let sign = if s == 0 { -1.0 } else { 1.0 };
                    for r in 0..3 {
                        self.rhs[6 * b + 3 + r] += sign * impulse * u[r];
                    }
                }
            }
        }
    }

    /// Solves `rhs`'s velocity column (`velocity`), its gap column (`gaps`), or both in one pass over the
    /// factor.
    fn solve(&mut self, velocity: bool, gaps: bool) {
        let n = self.step.len();
        let columns = match (velocity, gaps) {
            (true, true) => 0..2 * n,
            (true, false) => 0..n,
            (false, true) => n..2 * n,
            (false, false) => return,
        };
        let k = columns.len() / n;
        LltRef::new(&self.symbolic, &self.factor).solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(&mut self.rhs[columns], n, k),
            Par::Seq,
            MemStack::new(&mut self.solve_scratch),
        );
    }

    /// The velocity update of the substep `dt` (s) that rapier has just integrated: gravity and the hinge
    /// drives (implicitly, at the hinge angles `angle_of(h)`, rad) in one solve with the removal of the
    /// velocities that would open a hinge; then the tiles are moved back onto the hinge constraints.
    /// rapier steps without gravity, so that its position update and this velocity update form one
    /// symplectic Euler step (`x += dt v` at the old velocity, then `v += dt a` at the new position). A
    /// sheet at rest then stays at rest where the springs balance gravity; with gravity and the drives
    /// applied before the projection instead, the velocity they leave at equilibrium biased the implicit
    /// damping, and a 3 cm tile on a 0.01 N m/rad spring hung 4.8 deg instead of 2.2 at 2 substeps.
    ///
    /// The position step is one Newton step, and more from fresh factorisations while a gap over
    /// [`GAP_TOLERANCE_M`] is left. The matrix is rebuilt at every call: reusing it over a frame diverged
    /// at once, since at this penalty a slightly stale `J` no longer matches the residuals.
    /// `false` if the matrix is not numerically positive definite (a pose went NaN or blew up).
    pub(super) fn project(
        &mut self,
        bodies: &mut RigidBodySet,
        tile_body: &[RigidBodyHandle],
        angle_of: impl Fn(usize) -> f64,
        dt: f64,
    ) -> bool {
        self.linearise_drives(bodies, tile_body, angle_of, dt);
        self.ground_rows(bodies, tile_body);
        if !self.factorise(bodies, tile_body, true) {
            return false;
        }
        // The position step's right-hand side depends only on the poses, which the velocity update leaves
        // alone, so its solve shares the first velocity solve's pass over the factor.
        let gap_before = self.fill_rhs(bodies, tile_body, false);
        for i in 0..VELOCITY_ITERATIONS {
            self.fill_rhs(bodies, tile_body, true);
            // Gravity and the drives' impulses once; the second solve only removes what the first left open.
            if i == 0 {
                self.add_drive_rhs(bodies, tile_body);
                for k in 0..self.block_tile.len() {
                    if self.by_rapier[k] {
                        continue;
                    }
                    for r in 0..3 {
                        self.rhs[6 * k + r] += dt * self.mass[k] * self.gravity[r];
                    }
                }
            }
            self.solve(true, i == 0 && gap_before > 0.0);
            for (k, &tile) in self.block_tile.iter().enumerate() {
                add_velocity(&mut bodies[tile_body[tile]], &self.rhs[6 * k..6 * k + 6]);
            }
        }
        self.hold_contacts(bodies, tile_body, dt);
        let mut gap = self.close_gaps(bodies, tile_body, Some(gap_before));
        // A sheet swinging through flat leaves more than the linearisation can close in one step; there
        // the matrix is rebuilt where the tiles now are, and stepped again. (Further steps with the same
        // factorisation, a chord method, stalled at once.)
        for step in 0..EXTRA_STEPS {
            if gap <= GAP_TOLERANCE_M || !self.factorise(bodies, tile_body, false) {
                break;
            }
            let before = gap;
            gap = self.close_gaps(bodies, tile_body, None);
            // Past the first few, only while the steps converge: on a start no motion can close they
            // would all be spent for nothing.
            if step + 1 >= CONVERGING_AFTER && gap > 0.9 * before {
                break;
            }
        }
        true
    }

    /// One Newton step of the positions toward the hinge constraints, bounded and backtracked (below).
    /// `solved`: the worst gap, when `rhs`'s gap column already holds this configuration's solved step.
    /// Returns the worst gap after it, m.
    fn close_gaps(
        &mut self,
        bodies: &mut RigidBodySet,
        tile_body: &[RigidBodyHandle],
        solved: Option<f64>,
    ) -> f64 {
        let before = match solved {
            Some(gap) => gap,
            None => self.fill_rhs(bodies, tile_body, false),
        };
        if before == 0.0 {
            return 0.0;
        }
        if solved.is_none() {
            self.solve(false, true);
        }
        let n = self.step.len();
        // Near a singular configuration (a flat sheet's vertices) the linearised closure asks for motions
        // far larger than the gap; such a step is cut back to MAX_STEP_PER_GAP gaps' worth.
        let largest = (0..self.block_tile.len())
            .map(|k| {
                let d = &self.rhs[n + 6 * k..n + 6 * k + 6];
                Vector3::new(d[0], d[1], d[2]).norm() + Vector3::new(d[3], d[4], d[5]).norm() * self.extent[k]
            })
            .fold(0.0_f64, f64::max);
        let bound = MAX_STEP_PER_GAP * before;
        let mut scale = if largest > bound { bound / largest } else { 1.0 };
        self.start.clear();
        self.start
            .extend(self.block_tile.iter().map(|&t| *bodies[tile_body[t]].position()));
        self.step.copy_from_slice(&self.rhs[n..]);
        // Backtracking: far from the linearisation's reach (a sheet unfolding toward flat) the full step can
        // open the hinges further; halve it until it closes them, or keep the tiles where they were.
        let mut after = before;
        for _ in 0..BACKTRACKS {
            self.move_tiles(bodies, tile_body, scale);
            after = self.worst_gap(bodies, tile_body);
            if after < before {
                break;
            }
            scale *= 0.5;
        }
        if after >= before {
            self.move_tiles(bodies, tile_body, 0.0);
            after = before;
        }
        after
    }

    /// Puts every block at its start pose displaced by `scale` times the step (6 per block: centre-of-mass
    /// shift and rotation vector).
    fn move_tiles(&self, bodies: &mut RigidBodySet, tile_body: &[RigidBodyHandle], scale: f64) {
        for (k, &tile) in self.block_tile.iter().enumerate() {
            let d = Vector6::from_column_slice(&self.step[6 * k..6 * k + 6]) * scale;
            let rb = &mut bodies[tile_body[tile]];
            let pose = self.start[k];
            let com = pose.transform_point(rb.mass_properties().local_mprops.local_com);
            let turn = glamx::DQuat::from_scaled_axis(Vector::new(d[3], d[4], d[5]));
            let new_com = com + Vector::new(d[0], d[1], d[2]);
            let translation = new_com + turn * (pose.translation - com);
            rb.set_position(
                Pose::from_parts(translation, (turn * pose.rotation).normalize()),
                false,
            );
        }
    }
}
