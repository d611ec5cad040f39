//! The physics-based virtual robot (paper section 3.2.1), on rapier3d.
//!
//! [`Simulation`] turns a [`Pattern`] into a rapier world:
//!
//! - every tile is a dynamic rigid body whose collider is the tile polygon extruded by its thickness (split
//!   into convex pieces when the tile is not convex), inset from its edges by
//!   [`Settings::contact_inset_m`] at hinges so that tiles meeting at a vertex do not touch when flat, and
//!   knife-edged at unhinged edges so that a closed seam stops a tile folding past it
//!   ([`Settings::seam_angle_rad`]);
//! - the BFS spanning tree of [`Kinematics`] becomes reduced-coordinate multibody joints, which cannot drift,
//!   and every hinge that closes a loop becomes an impulse revolute joint between two links
//!   ([`JointMode`] chooses; see `docs/physics.md` for the measurements behind the default);
//! - hinges are free, passive springs (`-k (theta - rest) - c omega`) or actuated (a force-based joint motor
//!   toward a target angle, or a commanded torque);
//! - quadratic air drag acts on every tile, and the paper's "stop on release" drag on tiles no fingertip
//!   has touched for [`Settings::release_delay_s`];
//! - fingertips ([`Fingertip`]) are position-driven spheres that go where their input says but stop at
//!   tiles, and push them with at most the paper's collision force `F_c = M V_h / dt`, plus friction.
//!
//! Where nothing can touch (no tile contacts, no ground, no fingertip) and the hinges form multibody trees
//! under anchored roots, the world is stepped in its own joint coordinates instead (module `tree`): the same
//! model, without rapier's collision pipeline and its multibody's per-iteration rebuilds.
//!
//! Units are SI and angles radians. A frame is [`Settings::frame_dt_s`] (1/30 s), split into
//! [`Settings::substeps`] rapier steps. The same inputs give bit-identical outputs (one thread, no sleeping).

mod build;
mod collider;
mod fingertip;
mod loop_closure;
mod projection;
#[cfg(test)]
mod tests;
mod tree;

use rapier3d_f64::prelude::*;

use crate::kinematics::{Kinematics, KinematicsError, ReconstructOptions};
use crate::math::{Mat3, Rigid, Vec3};
use crate::pattern::{HingeKind, Pattern};

pub use fingertip::{Contact, Fingertip};

/// Why a simulation could not be built or stepped.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum PhysicsError {
    /// The pattern's tile tree could not be built.
    #[error(transparent)]
    Kinematics(#[from] KinematicsError),
    /// A setting is out of range.
    #[error("setting {name} = {value}: {reason}")]
    Setting {
        /// The setting's name.
        name: &'static str,
        /// Its value, as text.
        value: String,
        /// What is wrong.
        reason: &'static str,
    },
    /// An input array has the wrong length.
    #[error("{what} has {got} values, expected {expected}")]
    Length {
        /// What the input is.
        what: &'static str,
        /// Its length.
        got: usize,
        /// The expected length.
        expected: usize,
    },
    /// An input value is NaN or infinite where a number is needed.
    #[error("{what} {index} is not finite ({value})")]
    NonFinite {
        /// What the value is.
        what: &'static str,
        /// Its index.
        index: usize,
        /// The value.
        value: f64,
    },
    /// A tile index is out of range.
    #[error("tile {tile} does not exist (the pattern has {n_tiles} tiles)")]
    Tile {
        /// The index given.
        tile: usize,
        /// The number of tiles.
        n_tiles: usize,
    },
    /// A fingertip handle is unknown.
    #[error("fingertip {0} does not exist")]
    Fingertip(usize),
    /// A tile's polygon cannot be made into a collider.
    #[error("tile {tile}: {reason}")]
    Geometry {
        /// The tile.
        tile: usize,
        /// What is wrong.
        reason: String,
    },
    /// The state became NaN or blew up; the simulation stops here and must be rebuilt.
    #[error(
        "simulation diverged at t = {time_s:.4} s (frame {frame}, substep {substep}): tile {tile} {what}; \
         lower the frame time, raise the substeps or soften the gains"
    )]
    Diverged {
        /// Simulated time of the failing substep, s.
        time_s: f64,
        /// Frame index.
        frame: u64,
        /// Substep within the frame.
        substep: usize,
        /// The first tile found bad.
        tile: usize,
        /// What went wrong.
        what: String,
    },
}

/// How hinges become joints.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointMode {
    /// BFS-tree hinges are multibody joints (reduced coordinates, no drift); loop hinges are velocity-only
    /// impulse joints, and after every substep their gaps are closed in joint coordinates.
    Multibody,
    /// Every hinge is an impulse joint (maximal coordinates; the cost grows linearly with the tiles).
    Impulse,
    /// Every hinge is a velocity-only impulse joint, and after every substep one sparse direct solve
    /// applies gravity and the hinge drives, removes the velocity that would open a hinge, and moves the
    /// tiles back onto all hinge constraints. For large sheets, and fast on small ones (see
    /// `docs/physics.md` for where it holds and where it does not).
    Projected,
    /// [`JointMode::Multibody`] up to [`AUTO_MULTIBODY_MAX_TILES`] tiles, [`JointMode::Projected`] above.
    Auto,
}

impl JointMode {
    /// Parses `"multibody"`, `"impulse"`, `"projected"` or `"auto"`.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "multibody" => Some(Self::Multibody),
            "impulse" => Some(Self::Impulse),
            "projected" => Some(Self::Projected),
            "auto" => Some(Self::Auto),
            _ => None,
        }
    }

    /// The formulation `pattern` gets: [`JointMode::Auto`] resolved, any other as is. `auto` keeps the
    /// multibody up to [`AUTO_MULTIBODY_MAX_TILES`] tiles and projects the joints above.
    pub fn resolve(self, pattern: &Pattern) -> Self {
        match self {
            Self::Auto if pattern.n_tiles() <= AUTO_MULTIBODY_MAX_TILES => Self::Multibody,
            Self::Auto => Self::Projected,
            mode => mode,
        }
    }

    /// Substeps per frame and solver iterations that suit this (resolved) formulation on `pattern`:
    /// - [`JointMode::Projected`]: 1 and 4. Its direct solve holds the hinges, so one rapier step a frame
    ///   will do; at 1 x 4 rapier's own substeps are as short as at 2 x 2, and the 1,024-tile Miura sheet
    ///   runs 1.6-2.7x faster than at 2 x 2 (criterion: 2.3x), within 0.02 mm. Fewer iterations slow a
    ///   fold.
    /// - A [`JointMode::Multibody`] with loops: 2 and 2, which its loop closure holds (sheet16 within
    ///   0.002 mm at about 100x real time).
    /// - A loop-free multibody: 2 and 8. At 2 x 2 a flap of the dual module ends 4.6 deg past its place
    ///   (limit 2); 1 x 8 blows up on the ground.
    /// - Impulse joints: 8 and 8.
    ///
    /// Numbers: `docs/physics.md`.
    pub fn default_steps(self, pattern: &Pattern) -> (usize, usize) {
        match self {
            Self::Projected => (1, 4),
            Self::Multibody if build::has_loops(pattern) => (2, 2),
            Self::Multibody => (2, 8),
            _ => (8, 8),
        }
    }

    /// The name [`JointMode::from_name`] reads.
    pub fn name(self) -> &'static str {
        match self {
            Self::Multibody => "multibody",
            Self::Impulse => "impulse",
            Self::Projected => "projected",
            Self::Auto => "auto",
        }
    }
}

/// Above this many tiles, [`JointMode::Auto`] uses projected joints. Below it the multibody passes small
/// demos that projected joints fail: with every pattern projected, eight physics tests fail (the
/// tetrahedron's closed seam, the dual module, the poked ten-minute run, passive energy, the joint modes'
/// agreement, the fast hand, free fall at exactly `g t`, and the fingertip demo's 90 +- 5 deg, which the
/// projected corner passes at 98.2 deg by following the fingertip). Above it the multibody's dense loop
/// closure falls below real time (Miura sheets at its defaults: 64 tiles 1.2x, 96 tiles 0.6x, 128 tiles
/// 0.2x; projected joints 22x, 23x and 10x). Numbers: `docs/physics.md`.
pub const AUTO_MULTIBODY_MAX_TILES: usize = 64;

/// Every setting of a [`Simulation`], SI units. `Default` gives the paper's defaults.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// The tile the kinematic tree is rooted at.
    pub root: usize,
    /// Tiles welded to the world where the flat pattern (or `initial_angles`) puts them. Default: the root.
    pub anchors: Vec<usize>,
    /// Gravity, m/s^2 (default `[0, 0, -9.81]`; zeros switch it off).
    pub gravity: [f64; 3],
    /// Height of a ground plane (`z`, m), or `None` for no ground.
    pub ground_z_m: Option<f64>,
    /// Duration of one frame, s (default 1/30).
    pub frame_dt_s: f64,
    /// rapier steps per frame (default 8; [`JointMode::default_steps`] gives what suits a formulation,
    /// and the Python binding uses it when none is given).
    pub substeps: usize,
    /// Tile thickness, m, where the pattern gives none (default 1.5 mm).
    pub thickness_m: f64,
    /// Tile density, kg/m^3, where the pattern gives no mass (default 1900, glass fibre laminate).
    pub density_kg_m3: f64,
    /// Collider inset from the tile polygon's edges, m (default 1.5 mm, the thickness): the hinge gap of the real tiles.
    pub contact_inset_m: f64,
    /// The sharpest seam that closes, rad (default 60 deg): where two tiles meet along unhinged edges once
    /// folded, the interior dihedral angle between them. Unhinged edges are knife-edged to it, so that a
    /// closed seam is a rigid stop (a flap cannot fold past its closed neighbours into a tetrahedron).
    pub seam_angle_rad: f64,
    /// Whether tiles collide with each other (pairs joined by a hinge never do).
    pub tile_contacts: bool,
    /// How hinges become joints.
    pub joint_mode: JointMode,
    /// rapier velocity solver iterations per step (default 8; see [`JointMode::default_steps`]).
    pub solver_iterations: usize,
    /// Natural frequency of contact constraints, Hz (rapier's default is 30; thin tiles pushed by a hand
    /// need stiffer contacts).
    pub contact_frequency_hz: f64,
    /// Quadratic drag on every tile, N s^2/m^2: `F = -D |v| v`.
    pub drag_n_s2_per_m2: f64,
    /// Quadratic angular drag on every tile, N m s^2: `tau = -D_a |w| w`.
    pub angular_drag_n_m_s2: f64,
    /// The paper's "stop on release" drag: tiles of a sheet no fingertip has touched for
    /// `release_delay_s` are braked at `release_rate_per_s` (a velocity decay rate, 1/s).
    pub stop_on_release: bool,
    /// How long after the last fingertip contact the release drag starts, s.
    pub release_delay_s: f64,
    /// Decay rate of the release drag, 1/s (default 40: velocity falls by e every 25 ms).
    pub release_rate_per_s: f64,
    /// Stiffness of actuated hinges' position motors, N m/rad.
    pub actuator_stiffness_n_m_per_rad: f64,
    /// Damping of actuated hinges' position motors, N m s/rad.
    pub actuator_damping_n_m_s_per_rad: f64,
    /// Largest torque an actuated hinge's motor gives, N m.
    pub actuator_max_torque_n_m: f64,
    /// Stiffness of spring hinges whose pattern gives none, N m/rad.
    pub spring_stiffness_n_m_per_rad: f64,
    /// Damping of hinges whose pattern gives none, N m s/rad.
    pub hinge_damping_n_m_s_per_rad: f64,
    /// Fingertip friction coefficient.
    pub fingertip_friction: f64,
    /// The hand's mass `M` in the paper's contact force `F_c = M V_h / dt`, kg.
    pub fingertip_mass_kg: f64,
    /// The hand's top speed, m/s: with the mass it caps the contact force at `M V_max / dt`.
    pub fingertip_max_speed_m_s: f64,
    /// Tile-tile friction coefficient.
    pub tile_friction: f64,
    /// Speed above which a tile counts as blown up, m/s.
    pub max_speed_m_s: f64,
    /// Starting fold angles (H,), rad; `None` uses the pattern's `edges_foldAngle`.
    pub initial_angles: Option<Vec<f64>>,
    /// Project the joint angles back onto the loop-closure constraints after every frame (see
    /// [`Simulation::projection`]), so that the impulse joints' error cannot accumulate.
    pub project_loops: bool,
}

impl Settings {
    /// An actuated hinge's position motor under `drive`: stiffness (N m/rad), damping (N m s/rad), target
    /// (rad) and largest torque (N m); `None` unless the drive is a target.
    fn motor(&self, drive: Drive) -> Option<[f64; 4]> {
        match drive {
            Drive::Target(target) => Some([
                self.actuator_stiffness_n_m_per_rad,
                self.actuator_damping_n_m_s_per_rad,
                target,
                self.actuator_max_torque_n_m,
            ]),
            _ => None,
        }
    }

    /// A commanded hinge torque, N m, within the actuator's limit.
    fn clamp_torque(&self, tau: f64) -> f64 {
        tau.clamp(-self.actuator_max_torque_n_m, self.actuator_max_torque_n_m)
    }
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            root: 0,
            anchors: vec![0],
            gravity: [0.0, 0.0, -9.81],
            ground_z_m: None,
            frame_dt_s: 1.0 / 30.0,
            substeps: 8,
            thickness_m: 1.5e-3,
            density_kg_m3: 1900.0,
            contact_inset_m: 1.5e-3,
            seam_angle_rad: std::f64::consts::FRAC_PI_3,
            tile_contacts: true,
            joint_mode: JointMode::Auto,
            solver_iterations: 8,
            contact_frequency_hz: 120.0,
            drag_n_s2_per_m2: 0.05,
            angular_drag_n_m_s2: 2.0e-7,
            stop_on_release: false,
            release_delay_s: 0.05,
            release_rate_per_s: 40.0,
            actuator_stiffness_n_m_per_rad: 0.05,
            actuator_damping_n_m_s_per_rad: 5.0e-4,
            actuator_max_torque_n_m: 0.05,
            spring_stiffness_n_m_per_rad: 1.0e-4,
            hinge_damping_n_m_s_per_rad: 1.0e-6,
            fingertip_friction: 0.8,
            fingertip_mass_kg: 0.005,
            fingertip_max_speed_m_s: 1.0,
            tile_friction: 0.3,
            max_speed_m_s: 50.0,
            initial_angles: None,
            project_loops: false,
        }
    }
}

/// How a hinge is driven this frame.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Drive {
    /// No drive (free or spring hinge, or an actuated hinge left alone).
    None,
    /// Position motor toward a target angle, rad.
    Target(f64),
    /// A commanded torque, N m (positive folds toward positive angles).
    Torque(f64),
}

/// One hinge as the world holds it.
#[derive(Debug, Clone)]
struct HingeJoint {
    kind: HingeKind,
    /// Parent and child tile: the child turns by `+angle` about `axis` relative to the parent.
    tiles: [usize; 2],
    /// Unit axis and a point on it, in the parent tile's body frame (= flat frame minus its centroid).
    axis: Vec3,
    point_in_parent: Vec3,
    point_in_child: Vec3,
    /// Second axis point, in both body frames, for the closure error.
    far_in_parent: Vec3,
    far_in_child: Vec3,
    stiffness: f64,
    damping: f64,
    rest: f64,
    drive: Drive,
    /// Unwrapped angle and its last wrapped reading.
    angle: f64,
    /// Joint limits, rad, and whether the multibody joint's limit row is armed (see
    /// [`Simulation::arm_limits`]).
    limits: [f64; 2],
    limit_armed: bool,
    /// Whether rapier solves the hinge's rows this substep (projected joints only; see
    /// [`Simulation::arm_rows`]).
    rows_on: bool,
    joint: JointRef,
}

impl HingeJoint {
    /// The hinge's two axis points, each in the parent's and the child's body frame: `[point][tile]`.
    fn axis_points(&self) -> [[Vec3; 2]; 2] {
        [
            [self.point_in_parent, self.point_in_child],
            [self.far_in_parent, self.far_in_child],
        ]
    }
}

#[derive(Debug, Clone, Copy)]
enum JointRef {
    Multibody(MultibodyJointHandle),
    Impulse(ImpulseJointHandle),
}

/// Total energy and its parts, J.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Energy {
    /// Kinetic energy of the tiles.
    pub kinetic_j: f64,
    /// Gravitational potential energy of the tiles, zero at `z = 0`.
    pub gravity_j: f64,
    /// Energy stored in hinge springs (passive springs and actuator motors).
    pub spring_j: f64,
}

impl Energy {
    /// The sum of the parts.
    pub fn total_j(&self) -> f64 {
        self.kinetic_j + self.gravity_j + self.spring_j
    }
}

/// The physics world of one pattern.
pub struct Simulation {
    settings: Settings,
    n_tiles: usize,
    /// Per tile: its body, and its flat centroid (the body frame's origin in the flat pattern).
    tile_body: Vec<RigidBodyHandle>,
    tile_centroid: Vec<Vec3>,
    /// Per tile, its polygon's corners in its body frame (for the speed cap).
    tile_points: Vec<Vec<Vector>>,
    /// Per tile, its farthest corner from its flat centroid, m.
    tile_extent_m: Vec<f64>,
    /// Per component with a multibody, one of its joints (to reach its generalized velocities).
    component_multibody: std::collections::HashMap<usize, MultibodyJointHandle>,
    collider_tile: std::collections::HashMap<ColliderHandle, usize>,
    /// Component (connected set of tiles) of each tile, for the release drag.
    tile_component: Vec<usize>,
    /// The kinematic root tile of each component.
    component_root: Vec<usize>,
    component_last_touch_s: Vec<f64>,
    hinges: Vec<HingeJoint>,
    loop_hinges: Vec<usize>,
    /// Hinges held by impulse joints, which can drift: the loop hinges, or every hinge in impulse mode.
    drift_hinges: Vec<usize>,
    fingertips: Vec<Fingertip>,
    joint_mode: JointMode,
    // rapier state
    bodies: RigidBodySet,
    colliders: ColliderSet,
    impulse_joints: ImpulseJointSet,
    multibody_joints: MultibodyJointSet,
    pipeline: PhysicsPipeline,
    islands: IslandManager,
    broad_phase: DefaultBroadPhase,
    narrow_phase: NarrowPhase,
    soft_bodies: SoftBodySet,
    ccd: CCDSolver,
    params: IntegrationParameters,
    time_s: f64,
    frame: u64,
    kin: Kinematics,
    /// The last frame's projection: worst closure gap (m) before it, and the largest angle change (rad).
    projection: (f64, f64),
    /// The direct hinge projection of [`JointMode::Projected`].
    projector: Option<projection::Projector>,
    /// A multibody world's loop closure (none without loops).
    loop_closure: Option<loop_closure::LoopClosure>,
    /// A contact-free world of anchored trees, stepped in joint coordinates while no fingertip is in it
    /// ([`tree`]).
    tree: Option<tree::Tree>,
}

/// How near a fingertip must be to a tile, m, for the projection to hold the point it touches
/// (`Simulation::contact_rows`): a contact further off cannot close within a substep at the hand's speeds
/// the projection sees (what rapier's substep has left).
const CONTACT_MARGIN_M: f64 = 0.002;

/// How near a fingertip's sweep must come to a tile's polygon's bounding sphere, m, for rapier to solve
/// its sheet's hinge rows ([`Simulation::arm_rows`]); more than any tile's thickness.
const ROW_REACH_M: f64 = 0.01;

/// The distance from `p` to the segment from `a` to `b`, m.
fn distance_to_segment(p: Vector, a: Vector, b: Vector) -> f64 {
    let ab = b - a;
    let along = if ab.length_squared() > 0.0 {
        ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + ab * along - p).length()
}

pub(super) fn to_glam(v: &Vec3) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

pub(super) fn from_glam(v: Vector) -> Vec3 {
    Vec3::new(v.x, v.y, v.z)
}

pub(super) fn mat3_from_glam(m: &glamx::DMat3) -> Mat3 {
    Mat3::from_fn(|r, c| m.col(c)[r])
}

pub(super) fn rigid_from_pose(pose: &Pose) -> Rigid {
    let rotation = mat3_from_glam(&glamx::DMat3::from_quat(pose.rotation));
    Rigid {
        rotation,
        translation: from_glam(pose.translation),
    }
}

pub(super) fn pose_from_rigid(rigid: &Rigid) -> Pose {
    let r = &rigid.rotation;
    let m = glamx::DMat3::from_cols_array(&[
        r[(0, 0)],
        r[(1, 0)],
        r[(2, 0)],
        r[(0, 1)],
        r[(1, 1)],
        r[(2, 1)],
        r[(0, 2)],
        r[(1, 2)],
        r[(2, 2)],
    ]);
    Pose::from_parts(
        to_glam(&rigid.translation),
        glamx::DQuat::from_mat3(&m).normalize(),
    )
}

pub(super) fn check_finite(what: &'static str, values: &[f64]) -> Result<(), PhysicsError> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(PhysicsError::NonFinite {
            what,
            index,
            value: values[index],
        }),
        None => Ok(()),
    }
}

impl Simulation {
    /// Builds the world of `pattern` with `settings`.
    pub fn new(pattern: &Pattern, settings: Settings) -> Result<Self, PhysicsError> {
        build::build(pattern, settings)
    }

    /// The settings the world was built with.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// The joint formulation in use (never [`JointMode::Auto`]).
    pub fn joint_mode(&self) -> JointMode {
        self.joint_mode
    }

    /// Number of tiles.
    pub fn n_tiles(&self) -> usize {
        self.n_tiles
    }

    /// Number of hinges.
    pub fn n_hinges(&self) -> usize {
        self.hinges.len()
    }

    /// The hinges that close loops (impulse joints in multibody mode), ascending.
    pub fn loop_hinges(&self) -> &[usize] {
        &self.loop_hinges
    }

    /// Simulated time, s.
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// Frames stepped so far.
    pub fn frame(&self) -> u64 {
        self.frame
    }

    /// Hinge angles (H,), rad, unwrapped since the start.
    pub fn hinge_angles(&self) -> Vec<f64> {
        self.hinges.iter().map(|h| h.angle).collect()
    }

    /// Hinge angular velocities (H,), rad/s.
    pub fn hinge_velocities(&self) -> Vec<f64> {
        (0..self.hinges.len()).map(|h| self.hinge_velocity(h)).collect()
    }

    fn hinge_velocity(&self, h: usize) -> f64 {
        let hinge = &self.hinges[h];
        let parent = &self.bodies[self.tile_body[hinge.tiles[0]]];
        let child = &self.bodies[self.tile_body[hinge.tiles[1]]];
        let axis_world = parent.rotation() * to_glam(&hinge.axis);
        (child.angvel() - parent.angvel()).dot(axis_world)
    }

    /// `world_from_tile` of every tile: maps the tile's flat pattern coordinates to the world.
    pub fn tile_poses(&self) -> Vec<Rigid> {
        (0..self.n_tiles).map(|t| self.world_from_tile(t)).collect()
    }

    fn world_from_tile(&self, tile: usize) -> Rigid {
        let body = rigid_from_pose(self.bodies[self.tile_body[tile]].position());
        body.compose(&Rigid {
            rotation: Mat3::identity(),
            translation: -self.tile_centroid[tile],
        })
    }

    /// The hinges held by impulse joints, whose constraint can drift: the loop hinges in multibody mode,
    /// every hinge in impulse mode. Ascending.
    pub fn drift_hinges(&self) -> &[usize] {
        &self.drift_hinges
    }

    /// Closure error of every hinge in [`Simulation::drift_hinges`]: the largest distance, m, between the
    /// hinge's axis end points as its two tiles place them, and the angle, rad, between the axis as each
    /// tile carries it. Multibody hinges cannot drift.
    pub fn closure_errors(&self) -> Vec<(f64, f64)> {
        self.drift_hinges
            .iter()
            .map(|&h| {
                let hinge = &self.hinges[h];
                let p = self.bodies[self.tile_body[hinge.tiles[0]]].position();
                let c = self.bodies[self.tile_body[hinge.tiles[1]]].position();
                let gap = |a: &Vec3, b: &Vec3| {
                    (p.transform_point(to_glam(a)) - c.transform_point(to_glam(b))).length()
                };
                let d = gap(&hinge.point_in_parent, &hinge.point_in_child)
                    .max(gap(&hinge.far_in_parent, &hinge.far_in_child));
                let ap = p.rotation * to_glam(&hinge.axis);
                let ac = c.rotation * to_glam(&hinge.axis);
                (d, ap.cross(ac).length().atan2(ap.dot(ac)))
            })
            .collect()
    }

    /// Kinetic, gravitational and spring energy.
    pub fn energy(&self) -> Energy {
        let g = Vector::from(self.settings.gravity);
        let mut e = Energy::default();
        for &b in &self.tile_body {
            let rb = &self.bodies[b];
            if !rb.is_dynamic() {
                continue;
            }
            e.kinetic_j += rb.kinetic_energy();
            e.gravity_j -= rb.mass() * g.dot(rb.center_of_mass());
        }
        for h in &self.hinges {
            e.spring_j += 0.5 * h.stiffness * (h.angle - h.rest).powi(2);
            if let Drive::Target(target) = h.drive {
                e.spring_j += 0.5 * self.settings.actuator_stiffness_n_m_per_rad * (h.angle - target).powi(2);
            }
        }
        e
    }

    /// Sets position targets (H,), rad, for actuated hinges. NaN leaves a hinge as it is; a finite value on a
    /// hinge that is not actuated is an error.
    pub fn set_hinge_targets(&mut self, targets: &[f64]) -> Result<(), PhysicsError> {
        self.command("hinge target", targets, Drive::Target)
    }

    /// Commands torques (H,), N m, on actuated hinges; positive folds toward positive angles. NaN leaves a
    /// hinge as it is. A torque replaces the hinge's position target until a new target is set.
    pub fn set_hinge_torques(&mut self, torques: &[f64]) -> Result<(), PhysicsError> {
        self.command("hinge torque", torques, Drive::Torque)
    }

    /// Validates a command for every hinge (all of it before any takes effect) and applies it.
    fn command(
        &mut self,
        what: &'static str,
        values: &[f64],
        drive: fn(f64) -> Drive,
    ) -> Result<(), PhysicsError> {
        self.check_actuated(what, values, |v| !v.is_nan())?;
        if let Some(index) = values.iter().position(|v| v.is_infinite()) {
            return Err(PhysicsError::NonFinite {
                what,
                index,
                value: values[index],
            });
        }
        for (h, &v) in values.iter().enumerate() {
            if !v.is_nan() {
                self.hinges[h].drive = drive(v);
                self.apply_drive(h);
            }
        }
        Ok(())
    }

    /// Sets the passive springs of hinges: `stiffness` (H,) N m/rad and `rest` (H,) rad. NaN leaves a value
    /// as it is. This is how a scenario moves a sheet through its springs (the benchmarks' fold and release).
    pub fn set_hinge_springs(&mut self, stiffness: &[f64], rest: &[f64]) -> Result<(), PhysicsError> {
        self.check_per_hinge("spring stiffness", stiffness, true)?;
        self.check_per_hinge("spring rest angle", rest, false)?;
        for h in 0..self.hinges.len() {
            let hinge = &mut self.hinges[h];
            if !stiffness[h].is_nan() {
                hinge.stiffness = stiffness[h];
            }
            if !rest[h].is_nan() {
                hinge.rest = rest[h];
            }
            let (k, r) = (hinge.stiffness, hinge.rest);
            if let JointRef::Multibody(handle) = hinge.joint {
                if let Some((mb, link)) = self.multibody_joints.get_mut(handle) {
                    if let Some(link) = mb.link_mut(link) {
                        link.joint.set_spring(3, k, r);
                    }
                }
            }
            self.apply_drive(h);
        }
        Ok(())
    }

    /// An error unless `values` has one entry per hinge, none infinite (NaN means "leave as it is"), and
    /// with `non_negative` none below zero.
    fn check_per_hinge(
        &self,
        what: &'static str,
        values: &[f64],
        non_negative: bool,
    ) -> Result<(), PhysicsError> {
        let n = self.hinges.len();
        if values.len() != n {
            return Err(PhysicsError::Length {
                what,
                got: values.len(),
                expected: n,
            });
        }
        if let Some(index) = values.iter().position(|v| v.is_infinite()) {
            return Err(PhysicsError::NonFinite {
                what,
                index,
                value: values[index],
            });
        }
        match values.iter().position(|&v| non_negative && v < 0.0) {
            Some(h) => Err(PhysicsError::Setting {
                name: what,
                value: format!("{} on hinge {h}", values[h]),
                reason: "must be >= 0",
            }),
            None => Ok(()),
        }
    }

    /// Sets hinges' damping, N m s/rad (H,), the `c` of `-k (theta - rest) - c omega`; NaN leaves a hinge's
    /// as it is.
    pub fn set_hinge_damping(&mut self, damping: &[f64]) -> Result<(), PhysicsError> {
        self.check_per_hinge("hinge damping", damping, true)?;
        for (h, &c) in damping.iter().enumerate() {
            if c.is_nan() {
                continue;
            }
            self.hinges[h].damping = c;
            if let JointRef::Multibody(handle) = self.hinges[h].joint {
                if let Some((mb, link)) = self.multibody_joints.get_mut(handle) {
                    if let Some(dof) = mb.link(link).map(|l| l.assembly_id()) {
                        mb.damping_mut()[dof] = c;
                    }
                }
            }
            self.apply_drive(h);
        }
        Ok(())
    }

    /// Releases every actuated hinge (no target, no torque).
    pub fn release_actuators(&mut self) {
        for h in 0..self.hinges.len() {
            if self.hinges[h].drive != Drive::None {
                self.hinges[h].drive = Drive::None;
                self.apply_drive(h);
            }
        }
    }

    fn check_actuated(
        &self,
        what: &'static str,
        values: &[f64],
        is_set: impl Fn(f64) -> bool,
    ) -> Result<(), PhysicsError> {
        if values.len() != self.hinges.len() {
            return Err(PhysicsError::Length {
                what,
                got: values.len(),
                expected: self.hinges.len(),
            });
        }
        for (h, &v) in values.iter().enumerate() {
            if is_set(v) && self.hinges[h].kind != HingeKind::Actuated {
                return Err(PhysicsError::Setting {
                    name: what,
                    value: format!("{v} on hinge {h}"),
                    reason: "only actuated hinges take commands (pass NaN for the others)",
                });
            }
        }
        Ok(())
    }

    /// Writes hinge `h`'s drive into its joint's motor.
    ///
    /// On a multibody joint the passive spring is rapier's implicit joint spring and the motor is the
    /// actuator alone. With projected joints the projection applies both (see `projection::HingeDrive`).
    /// An impulse joint has no spring, so its motor carries both: two springs
    /// `k1 (q - r1) + k2 (q - r2)` are one spring of stiffness `k1 + k2` at the weighted rest angle.
    fn apply_drive(&mut self, h: usize) {
        let s = &self.settings;
        let hinge = &self.hinges[h];
        let [k, c, target, _] = s.motor(hinge.drive).unwrap_or([0.0; 4]);
        let set = |data: &mut GenericJoint, target: f64, k: f64, c: f64, max: f64| {
            data.set_motor_model(JointAxis::AngX, MotorModel::ForceBased);
            data.set_motor_position(JointAxis::AngX, target, k, c);
            data.set_motor_max_force(JointAxis::AngX, max);
        };
        match hinge.joint {
            JointRef::Multibody(handle) => {
                if let Some((mb, link)) = self.multibody_joints.get_mut(handle) {
                    if let Some(link) = mb.link_mut(link) {
                        if k > 0.0 {
                            set(&mut link.joint.data, target, k, c, s.actuator_max_torque_n_m);
                        } else {
                            // No motor at all rather than an idle one: rapier builds every multibody
                            // motor row at every solver iteration, with a solve of the mass matrix, even at
                            // zero gains (and with a non-zero force limit an idle motor brakes).
                            link.joint.data.motor_axes.remove(JointAxesMask::ANG_X);
                        }
                    }
                }
            }
            JointRef::Impulse(handle) if self.projector.is_some() => {
                let drive = projection::HingeDrive {
                    stiffness: hinge.stiffness,
                    damping: hinge.damping,
                    rest: hinge.rest,
                    motor_stiffness: k,
                    motor_damping: c,
                    motor_target: target,
                    motor_max_torque: s.actuator_max_torque_n_m,
                };
                if let Some(joint) = self.impulse_joints.get_mut(handle, true) {
                    joint.data.motor_axes.remove(JointAxesMask::ANG_X);
                }
                if let Some(projector) = &mut self.projector {
                    projector.set_drive(h, drive);
                }
            }
            JointRef::Impulse(handle) => {
                let k_sum = k + hinge.stiffness;
                let rest = if k_sum > 0.0 {
                    (k * target + hinge.stiffness * hinge.rest) / k_sum
                } else {
                    0.0
                };
                if let Some(joint) = self.impulse_joints.get_mut(handle, true) {
                    set(&mut joint.data, rest, k_sum, c + hinge.damping, f64::MAX);
                }
            }
        }
    }

    /// Adds a fingertip sphere of `radius_m` at `position` (world, m); returns its handle.
    pub fn add_fingertip(&mut self, position: [f64; 3], radius_m: f64) -> Result<usize, PhysicsError> {
        check_finite("fingertip coordinate", &position)?;
        if !(radius_m.is_finite() && radius_m > 0.0) {
            return Err(PhysicsError::Setting {
                name: "radius",
                value: radius_m.to_string(),
                reason: "must be finite and > 0",
            });
        }
        let tip = Fingertip::new(
            &mut self.bodies,
            &mut self.colliders,
            Vector::from(position),
            radius_m,
            &self.settings,
        );
        self.fingertips.push(tip);
        Ok(self.fingertips.len() - 1)
    }

    /// Sets where fingertip `handle` should be at the end of the next frame (world, m).
    pub fn move_fingertip(&mut self, handle: usize, position: [f64; 3]) -> Result<(), PhysicsError> {
        check_finite("fingertip coordinate", &position)?;
        let tip = self
            .fingertips
            .get_mut(handle)
            .ok_or(PhysicsError::Fingertip(handle))?;
        tip.target = Vector::from(position);
        Ok(())
    }

    /// Where fingertip `handle` is (world, m): where its input put it, or where a tile stopped it.
    pub fn fingertip_position(&self, handle: usize) -> Result<[f64; 3], PhysicsError> {
        let tip = self
            .fingertips
            .get(handle)
            .ok_or(PhysicsError::Fingertip(handle))?;
        Ok(self.bodies[tip.body].translation().into())
    }

    /// The contacts fingertip `handle` made in the last substep: rapier's, then with projected joints the
    /// projection's holds (`projection::Projector::hold_contacts`).
    pub fn fingertip_contacts(&self, handle: usize) -> Result<&[Contact], PhysicsError> {
        let tip = self
            .fingertips
            .get(handle)
            .ok_or(PhysicsError::Fingertip(handle))?;
        Ok(&tip.contacts)
    }

    /// Number of fingertips.
    pub fn n_fingertips(&self) -> usize {
        self.fingertips.len()
    }

    /// The deepest interpenetration, m, between any two tiles that share no hinge (0 when none touch).
    pub fn max_tile_penetration_m(&self) -> f64 {
        let mut deepest: f64 = 0.0;
        for pair in self.narrow_phase.contact_pairs() {
            let (Some(&a), Some(&b)) = (
                self.collider_tile.get(&pair.collider1),
                self.collider_tile.get(&pair.collider2),
            ) else {
                continue;
            };
            if a == b {
                continue;
            }
            for m in pair.manifolds() {
                for p in &m.points {
                    deepest = deepest.max(-p.dist);
                }
            }
        }
        deepest
    }

    /// Runs `n` frames. On divergence the error names the time and tile; the world is then unusable.
    pub fn step(&mut self, n: usize) -> Result<(), PhysicsError> {
        for _ in 0..n {
            self.step_frame()?;
        }
        Ok(())
    }

    fn step_frame(&mut self) -> Result<(), PhysicsError> {
        if self.fingertips.is_empty() {
            if let Some(mut tree) = self.tree.take() {
                let stepped = self.step_tree(&mut tree);
                self.tree = Some(tree);
                return stepped;
            }
        }
        let substeps = self.settings.substeps;
        let dt = self.params.dt;
        for tip in &mut self.fingertips {
            tip.begin_frame(&self.bodies);
        }
        for sub in 0..substeps {
            let alpha = (sub + 1) as f64 / substeps as f64;
            for b in &self.tile_body {
                if let Some(rb) = self.bodies.get_mut(*b) {
                    rb.reset_forces(false);
                    rb.reset_torques(false);
                }
            }
            self.apply_torques();
            self.apply_drag();
            self.arm_limits();
            for tip in &self.fingertips {
                tip.drive(alpha, dt, &self.settings, &mut self.bodies);
            }
            self.arm_rows();
            // With projected joints, gravity is part of the projection's velocity update, but for the
            // tiles near the ground (`hand_gravity`).
            let gravity = if self.projector.is_some() && !self.hand_gravity() {
                Vector::ZERO
            } else {
                Vector::from(self.settings.gravity)
            };
            self.pipeline.step(
                gravity,
                &self.params,
                &mut self.islands,
                &mut self.broad_phase,
                &mut self.narrow_phase,
                &mut self.bodies,
                &mut self.colliders,
                &mut self.impulse_joints,
                &mut self.multibody_joints,
                &mut self.soft_bodies,
                &mut self.ccd,
                &(),
                &(),
            );
            if self.projector.is_some() {
                self.update_angles();
            }
            if let Some(loops) = &mut self.loop_closure {
                if !loops.close(&mut self.multibody_joints, &mut self.bodies) {
                    return Err(self.indefinite(sub, "loop closure's"));
                }
            }
            if self.projector.is_some() && !self.fingertips.is_empty() {
                let rows = self.contact_rows();
                if let Some(projector) = &mut self.projector {
                    projector.set_contacts(rows);
                }
            }
            let hinges = &self.hinges;
            let projected = match &mut self.projector {
                Some(projector) => {
                    projector.project(&mut self.bodies, &self.tile_body, |h| hinges[h].angle, dt)
                }
                None => true,
            };
            self.time_s = (self.frame as f64 + alpha) * self.settings.frame_dt_s;
            self.check(sub)?;
            if !projected {
                return Err(self.indefinite(sub, "hinge projection's"));
            }
            self.update_angles();
            let mut touched_now = Vec::new();
            for i in 0..self.fingertips.len() {
                let mut touched = self.fingertips[i].read_contacts(
                    dt,
                    &self.colliders,
                    &self.narrow_phase,
                    &self.collider_tile,
                );
                if let Some(projector) = &self.projector {
                    // The projection's holds are contacts too: in them the fingertip carries the springs.
                    for (row, impulse) in projector.contact_impulses().filter(|(row, _)| row.tip == i) {
                        let point = self.bodies[self.tile_body[row.tile]]
                            .position()
                            .transform_point(to_glam(&row.local_point));
                        self.fingertips[i].contacts.push(Contact {
                            tile: row.tile,
                            force_n: (impulse / dt).into(),
                            point_m: point.into(),
                        });
                        if !touched.contains(&row.tile) {
                            touched.push(row.tile);
                        }
                    }
                }
                for tile in touched {
                    let c = self.tile_component[tile];
                    self.component_last_touch_s[c] = self.time_s;
                    if !touched_now.contains(&c) {
                        touched_now.push(c);
                    }
                }
            }
            for &c in &touched_now {
                self.limit_speed(c);
            }
        }
        self.frame += 1;
        self.time_s = self.frame as f64 * self.settings.frame_dt_s;
        if self.settings.project_loops && !self.drift_hinges.is_empty() {
            self.project();
        }
        Ok(())
    }

    /// One frame of a contact-free tree world ([`tree`]): as many steps as rapier would take
    /// (`substeps x solver_iterations`), then rapier's multibody and bodies are set to the result.
    fn step_tree(&mut self, tree: &mut tree::Tree) -> Result<(), PhysicsError> {
        let s = &self.settings;
        let hinges = &self.hinges;
        let iterations = s.solver_iterations.max(1);
        let n_steps = s.substeps.max(1) * iterations;
        let h = s.frame_dt_s / n_steps as f64;
        let body = tree::BodyForces {
            gravity: Vector::from(s.gravity),
            drag_n_s2_per_m2: s.drag_n_s2_per_m2,
            angular_drag_n_m_s2: s.angular_drag_n_m_s2,
            // No fingertip has ever touched a world that steps as a tree (fingertips are never removed).
            release_rate_per_s: if s.stop_on_release {
                s.release_rate_per_s
            } else {
                0.0
            },
            max_speed_m_s: s.max_speed_m_s,
        };
        tree.set_forces(|h| {
            let hinge = &hinges[h];
            tree::HingeForces {
                stiffness: hinge.stiffness,
                rest: hinge.rest,
                damping: hinge.damping,
                motor: s.motor(hinge.drive).filter(|[k, ..]| *k > 0.0),
                torque: match hinge.drive {
                    Drive::Torque(tau) => s.clamp_torque(tau),
                    _ => 0.0,
                },
                limits: hinge.limits,
            }
        });
        let frame = self.frame;
        let diverged = |step: usize, (tile, what): tree::Blowup| PhysicsError::Diverged {
            time_s: (frame as f64 + step as f64 / n_steps as f64) * s.frame_dt_s,
            frame,
            substep: step / iterations,
            tile,
            what,
        };
        for step in 0..n_steps {
            tree.step(&body, h).map_err(|e| diverged(step, e))?;
        }
        tree.store(
            &mut self.bodies,
            &mut self.multibody_joints,
            &self.tile_body,
            s.max_speed_m_s,
        )
        .map_err(|e| diverged(n_steps, e))?;
        self.frame += 1;
        self.time_s = self.frame as f64 * self.settings.frame_dt_s;
        self.update_angles();
        Ok(())
    }

    /// What the last frame's loop projection did: the worst closure gap (m) of the drift hinges before
    /// it, and the largest hinge-angle change (rad) it made. Zeros when projection is off or not needed.
    pub fn projection(&self) -> (f64, f64) {
        self.projection
    }

    /// Post-stabilisation of the loops: the hinge angles are projected onto the loop-closure constraints
    /// (weighted least squares, as `Kinematics::reconstruct`) and the tiles are moved there. Velocities are
    /// left as the solver made them. The correction is the error one frame accumulates, so it stays small.
    fn project(&mut self) {
        let before = self.closure_errors().iter().fold(0.0_f64, |m, e| m.max(e.0));
        let measured = self.hinge_angles();
        let mut out = vec![0.0; measured.len()];
        let options = ReconstructOptions {
            max_iterations: 8,
            ..ReconstructOptions::default()
        };
        if self
            .kin
            .reconstruct_into(&measured, None, Some(&measured), &mut out, &options)
            .is_err()
            || out.iter().any(|a| !a.is_finite())
        {
            return;
        }
        let change = measured
            .iter()
            .zip(&out)
            .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
        self.projection = (before, change);
        match self.joint_mode {
            JointMode::Multibody => {
                let mut touched = Vec::new();
                for (h, hinge) in self.hinges.iter().enumerate() {
                    let JointRef::Multibody(handle) = hinge.joint else {
                        continue;
                    };
                    let Some((mb, link)) = self.multibody_joints.get_mut(handle) else {
                        continue;
                    };
                    let Some(dof) = mb.link(link).map(|l| l.assembly_id()) else {
                        continue;
                    };
                    let mut disp = vec![0.0; mb.ndofs()];
                    disp[dof] = out[h] - measured[h];
                    mb.apply_displacements(&disp);
                    if !touched.contains(&handle) {
                        touched.push(handle);
                    }
                }
                for handle in touched {
                    if let Some((mb, _)) = self.multibody_joints.get_mut(handle) {
                        mb.forward_kinematics(&self.bodies, false);
                        mb.update_rigid_bodies(&mut self.bodies, false);
                    }
                }
            }
            _ => {
                let Ok(chain) = self.kin.tile_poses(&out) else {
                    return;
                };
                // Each component keeps its root where it is; its other tiles follow the projected angles.
                let root_pose: Vec<Rigid> = (0..self.n_tiles)
                    .map(|t| {
                        let root = self.component_root[self.tile_component[t]];
                        self.world_from_tile(root)
                    })
                    .collect();
                for t in 0..self.n_tiles {
                    let world_from_tile = root_pose[t].compose(&chain[t]);
                    let pose = pose_from_rigid(&world_from_tile.compose(&Rigid {
                        rotation: Mat3::identity(),
                        translation: self.tile_centroid[t],
                    }));
                    if let Some(rb) = self.bodies.get_mut(self.tile_body[t]) {
                        if rb.is_dynamic() {
                            rb.set_position(pose, false);
                        }
                    }
                }
            }
        }
        for (h, a) in out.iter().enumerate() {
            self.hinges[h].angle = *a;
        }
    }

    /// Caps the sheet a fingertip touches at the hand's top speed: if any point of one of its tiles moves
    /// faster than `fingertip_max_speed_m_s`, every velocity of the sheet is scaled down to it. A light tile
    /// struck near its hinge would otherwise spin up far faster than the hand (the lever), which is the
    /// fling the paper's force cap exists to prevent.
    fn limit_speed(&mut self, component: usize) {
        let cap = self.settings.fingertip_max_speed_m_s;
        let mut fastest: f64 = 0.0;
        for (tile, &b) in self.tile_body.iter().enumerate() {
            if self.tile_component[tile] != component {
                continue;
            }
            let rb = &self.bodies[b];
            if !rb.is_dynamic() {
                continue;
            }
            for p in &self.tile_points[tile] {
                fastest = fastest.max(rb.velocity_at_point(rb.position().transform_point(*p)).length());
            }
        }
        if fastest <= cap {
            return;
        }
        let factor = cap / fastest;
        for (tile, &b) in self.tile_body.iter().enumerate() {
            if self.tile_component[tile] != component {
                continue;
            }
            if let Some(rb) = self.bodies.get_mut(b) {
                if rb.is_dynamic() {
                    let (v, w) = (rb.linvel(), rb.angvel());
                    rb.set_linvel(v * factor, true);
                    rb.set_angvel(w * factor, true);
                }
            }
        }
        if let Some(&handle) = self.component_multibody.get(&component) {
            if let Some((mb, _)) = self.multibody_joints.get_mut(handle) {
                mb.generalized_velocity_mut().scale_mut(factor);
            }
        }
    }

    /// Arms a hinge's limit row only while its limit is within reach of this substep.
    ///
    /// rapier builds every joint's limit row at every solver iteration (on a multibody, each with a solve
    /// of the dense mass matrix), even when the joint is far inside its range, where the row cannot act
    /// (its impulse bounds are zero until the limit is passed). A hinge is armed when it is within
    /// `LIMIT_REACH_RAD` plus twice the substep's travel at its current speed of a limit, so the row is
    /// there whenever the hinge could pass a limit in this substep.
    fn arm_limits(&mut self) {
        const LIMIT_REACH_RAD: f64 = 0.1;
        let dt = self.params.dt;
        for h in 0..self.hinges.len() {
            let hinge = &self.hinges[h];
            let reach = LIMIT_REACH_RAD + 2.0 * self.hinge_velocity(h).abs() * dt;
            let [lo, hi] = hinge.limits;
            let armed = hinge.angle - lo < reach || hi - hinge.angle < reach;
            if armed == hinge.limit_armed {
                continue;
            }
            let data = match hinge.joint {
                JointRef::Multibody(handle) => self
                    .multibody_joints
                    .get_mut(handle)
                    .and_then(|(mb, link)| mb.link_mut(link))
                    .map(|link| &mut link.joint.data),
                JointRef::Impulse(handle) => self
                    .impulse_joints
                    .get_mut(handle, false)
                    .map(|joint| &mut joint.data),
            };
            if let Some(data) = data {
                if armed {
                    data.limit_axes.insert(JointAxesMask::ANG_X);
                } else {
                    data.limit_axes.remove(JointAxesMask::ANG_X);
                }
                self.hinges[h].limit_armed = armed;
            }
        }
    }

    /// With projected joints and a ground, gives rapier the gravity of the tiles lying on the ground
    /// ([`Projector::lying_on_ground`]) by their bodies' gravity scale; the projection gives the others
    /// theirs. `false` when there is no ground.
    ///
    /// A tile resting on the ground must meet gravity in the same solve as its contact: added after it,
    /// in the projection, every frame left it falling at `g dt` into the next contact solve, which bounced
    /// it (a 144-tile sheet on the ground never came to rest: a three-frame cycle of 2 mJ with tiles 8 mm
    /// under the ground). But rapier moves a tile it gives gravity by `g dt^2` in its own step (11 mm at
    /// 1/30 s), and the projection moves the others only from the next step, so a hinge between the two
    /// kinds opens by that much unless the ground holds the first tile whole:
    /// - given to every tile within 1 cm (plus its size) of the ground, a 144-tile sheet hanging from its
    ///   root 2-8 mm above the ground opened by 16 mm and flipped hinges over;
    /// - given to a tile touching the ground on a corner or an edge, it swung the tile about them: a folded
    ///   64-tile Miura landing on its corners flattened in one frame.
    ///
    /// Tiles coming down onto the ground are held by the projection instead (`Projector::hold_contacts`).
    fn hand_gravity(&mut self) -> bool {
        let Some(projector) = &mut self.projector else {
            return false;
        };
        if self.settings.ground_z_m.is_none() {
            return false;
        }
        let near = projector.lying_on_ground(&self.bodies, &self.tile_body);
        for (tile, &b) in self.tile_body.iter().enumerate() {
            let Some(rb) = self.bodies.get_mut(b) else {
                continue;
            };
            let scale = if near[tile] { 1.0 } else { 0.0 };
            if rb.gravity_scale() != scale {
                rb.set_gravity_scale(scale, false);
            }
        }
        true
    }

    /// With projected joints, every fingertip's contacts with tiles, at the poses rapier's substep has just
    /// left, for the projection to hold: a point of the tile within [`CONTACT_MARGIN_M`] of the fingertip,
    /// the normal along which the fingertip pushes it, and the fingertip's velocity, friction and cap.
    fn contact_rows(&self) -> Vec<projection::ContactRow> {
        let mut rows = Vec::new();
        for (i, tip) in self.fingertips.iter().enumerate() {
            let (centre, _, radius) = tip.sweep(&self.bodies, &self.colliders);
            let tip_rb = &self.bodies[tip.body];
            let ball = rapier3d_f64::parry::shape::Ball::new(radius);
            for (tile, &b) in self.tile_body.iter().enumerate() {
                let rb = &self.bodies[b];
                if !rb.is_dynamic()
                    || (rb.translation() - centre).length()
                        > radius + self.tile_extent_m[tile] + CONTACT_MARGIN_M
                {
                    continue;
                }
                for &handle in rb.colliders() {
                    let collider = &self.colliders[handle];
                    let Ok(Some(c)) = rapier3d_f64::parry::query::contact(
                        tip_rb.position(),
                        &ball,
                        collider.position(),
                        collider.shape(),
                        CONTACT_MARGIN_M,
                    ) else {
                        continue;
                    };
                    rows.push(projection::ContactRow {
                        tip: i,
                        tile,
                        local_point: from_glam(rb.position().inverse_transform_point(c.point2)),
                        normal: from_glam(c.normal1),
                        tip_velocity: from_glam(tip_rb.linvel()),
                        dist: c.dist,
                        // rapier's default rule: the mean of the two coefficients.
                        friction: 0.5 * (self.settings.fingertip_friction + collider.friction()),
                        max_impulse: self.settings.fingertip_mass_kg * self.settings.fingertip_max_speed_m_s,
                    });
                }
            }
        }
        rows
    }

    /// With projected joints, switches rapier's hinge rows on only in sheets that a contact may push this
    /// substep, and on hinges whose limit is armed.
    ///
    /// The rows are there so that a contact's impulse moves the tiles hinged to the one it pushes (see
    /// `build`); the projection holds the hinges either way. Where nothing touches a sheet they only cost
    /// time and slow its fold: rapier's iterations over them were half of a 1,024-tile Miura sheet's frame,
    /// and without them its fold-and-release ran 1.2-1.3x faster and folded closer to its target (0.22 deg
    /// off at the release, from 0.46). Its loops then opened by up to 0.081 mm (from 0.019), all of it
    /// left after the release by the position step's bound (`projection::MAX_STEP_PER_GAP`); at the bound
    /// of 100, 0.0195 mm, and 0.10 deg.
    ///
    /// A sheet counts as touched when the last substep left a contact with a fingertip or another tile
    /// within rapier's prediction distance on any of its tiles, or when a fingertip's sweep to its input
    /// for this frame comes within [`ROW_REACH_M`] of a tile's bounding sphere. The ground does not count:
    /// the projection holds a sheet on it (`Projector::ground_rows`), and a flat sheet lying there with
    /// its rows on was not stable (below).
    ///
    /// While any rows are on and a fingertip is in the world, rapier's contacts start each substep from
    /// zero instead of from the last substep's impulses. The rows do not carry their impulses over (switching `warmstart_joints` off
    /// changed no bit of the runs below), and the hinges' real impulses are the projection's, which rapier
    /// never sees; so a warm-started contact impulse that the rows balanced one substep landed the next on
    /// the light tile it touches before the four iterations could hand it on, and threw that tile by up to
    /// 8 mm in one substep, which the position step then had to close. A 144-tile Miura (1e-4 N m/rad
    /// springs) lying on the ground and pressed by a fingertip went unstable with its rows on: tile
    /// mid-planes went up to 33 mm under the ground (1 mm press) and its loops opened by 2.9 mm; a fingertip
    /// held on it for 2 s and dragged 3 cm opened them by 0.4-0.5 mm. Without the ground's rows and with
    /// cold contacts while rows are on, 0.001-0.009 mm, no mid-plane under the ground, and the sheet comes
    /// back to rest flat (`docs/physics.md`, "The ground, rapier's hinge rows and gravity"). Without either change
    /// alone it still failed. Where no rows are on, contacts warm-start as usual: a resting sheet needs it
    /// (cold, a sheet on the ground kept its edge column lifted by 1.3 deg). Without a fingertip they do too:
    /// tiles pressed into each other (a 256-tile Miura started with its loops torn 65 mm open) held the
    /// projection off for 3,000 frames with cold contacts, where warm ones let it close the loops within 60.
    fn arm_rows(&mut self) {
        if self.projector.is_none() {
            return;
        }
        let mut touched = vec![false; self.component_root.len()];
        for pair in self.narrow_phase.contact_pairs() {
            let grounded = [pair.collider1, pair.collider2]
                .iter()
                .any(|&c| self.is_ground(c));
            if grounded || !pair.has_any_active_contact() {
                continue;
            }
            for c in [pair.collider1, pair.collider2] {
                if let Some(&tile) = self.collider_tile.get(&c) {
                    touched[self.tile_component[tile]] = true;
                }
            }
        }
        let sweeps: Vec<_> = self
            .fingertips
            .iter()
            .map(|tip| tip.sweep(&self.bodies, &self.colliders))
            .collect();
        for (tile, &b) in self.tile_body.iter().enumerate() {
            let c = self.tile_component[tile];
            if touched[c] {
                continue;
            }
            let centre = self.bodies[b].translation();
            let reach = ROW_REACH_M + self.tile_extent_m[tile];
            touched[c] = sweeps
                .iter()
                .any(|&(from, to, radius)| distance_to_segment(centre, from, to) < reach + radius);
        }
        for h in 0..self.hinges.len() {
            let hinge = &self.hinges[h];
            let on = hinge.limit_armed || touched[self.tile_component[hinge.tiles[0]]];
            if on == hinge.rows_on {
                continue;
            }
            if let JointRef::Impulse(handle) = hinge.joint {
                if let Some(joint) = self.impulse_joints.get_mut(handle, false) {
                    joint.data.set_enabled(on);
                    self.hinges[h].rows_on = on;
                }
            }
        }
        let any_rows = self.hinges.iter().any(|h| h.rows_on);
        let cold = any_rows && !self.fingertips.is_empty();
        self.params.warmstart_coefficient = if cold { 0.0 } else { 1.0 };
    }

    /// Whether collider `c` is the ground plane's.
    fn is_ground(&self, c: ColliderHandle) -> bool {
        self.colliders[c]
            .collision_groups()
            .memberships
            .contains(fingertip::GROUND_GROUP)
    }

    /// Commanded torques, as equal and opposite user torques on the hinge's two tiles.
    fn apply_torques(&mut self) {
        for h in &self.hinges {
            let Drive::Torque(tau) = h.drive else { continue };
            let tau = self.settings.clamp_torque(tau);
            let axis = self.bodies[self.tile_body[h.tiles[0]]].rotation() * to_glam(&h.axis);
            if let Some(rb) = self.bodies.get_mut(self.tile_body[h.tiles[1]]) {
                rb.add_torque(axis * tau, true);
            }
            if let Some(rb) = self.bodies.get_mut(self.tile_body[h.tiles[0]]) {
                rb.add_torque(-axis * tau, true);
            }
        }
    }

    /// Quadratic air drag, plus the release drag on sheets no fingertip has touched lately.
    fn apply_drag(&mut self) {
        let s = &self.settings;
        let dt = self.params.dt;
        for (tile, &b) in self.tile_body.iter().enumerate() {
            let Some(rb) = self.bodies.get_mut(b) else {
                continue;
            };
            if !rb.is_dynamic() {
                continue;
            }
            let (v, w) = (rb.linvel(), rb.angvel());
            let released = s.stop_on_release
                && self.time_s - self.component_last_touch_s[self.tile_component[tile]] >= s.release_delay_s;
            let rate = if released { s.release_rate_per_s } else { 0.0 };
            let m = rb.mass();
            let inertia = rb.mass_properties().local_mprops.principal_inertia();
            let i_min = inertia.x.min(inertia.y).min(inertia.z);
            // Explicit drag is clamped so that it never more than stops a free tile within one step.
            let lin = (s.drag_n_s2_per_m2 * v.length() + rate * m).min(m / dt);
            let ang = (s.angular_drag_n_m_s2 * w.length() + rate * i_min).min(i_min / dt);
            rb.add_force(-v * lin, false);
            rb.add_torque(-w * ang, false);
        }
    }

    /// The error of a substep whose `solver` ("loop closure's", ...) met a matrix that is not positive
    /// definite: a pose went NaN or blew up, so no tile can be named.
    fn indefinite(&self, substep: usize, solver: &str) -> PhysicsError {
        PhysicsError::Diverged {
            time_s: self.time_s,
            frame: self.frame,
            substep,
            tile: 0,
            what: format!("or another made the {solver} matrix indefinite"),
        }
    }

    fn check(&self, substep: usize) -> Result<(), PhysicsError> {
        for (tile, &b) in self.tile_body.iter().enumerate() {
            let rb = &self.bodies[b];
            let (x, v, w) = (rb.translation(), rb.linvel(), rb.angvel());
            let what = if !(x.is_finite() && v.is_finite() && w.is_finite()) {
                "has a NaN or infinite pose or velocity".to_string()
            } else if v.length() > self.settings.max_speed_m_s {
                format!(
                    "moves at {:.1} m/s (limit {} m/s)",
                    v.length(),
                    self.settings.max_speed_m_s
                )
            } else {
                continue;
            };
            return Err(PhysicsError::Diverged {
                time_s: self.time_s,
                frame: self.frame,
                substep,
                tile,
                what,
            });
        }
        Ok(())
    }

    /// Reads every hinge's angle from its two tiles' poses, unwrapping across +-pi.
    fn update_angles(&mut self) {
        for h in 0..self.hinges.len() {
            let hinge = &self.hinges[h];
            let p = self.bodies[self.tile_body[hinge.tiles[0]]].rotation();
            let c = self.bodies[self.tile_body[hinge.tiles[1]]].rotation();
            let rel = p.inverse() * *c;
            let axis = to_glam(&hinge.axis);
            let v = Vector::new(rel.x, rel.y, rel.z);
            let wrapped = 2.0 * v.dot(axis).atan2(rel.w);
            let prev = hinge.angle;
            let turns = ((prev - wrapped) / std::f64::consts::TAU).round();
            self.hinges[h].angle = wrapped + turns * std::f64::consts::TAU;
        }
    }
}
