//! Building the rapier world of a pattern: tile bodies and colliders, hinge joints, anchors, ground.

use std::collections::HashMap;

use rapier3d_f64::prelude::*;

use super::collider;
use super::fingertip::{FINGERTIP_GROUP, GROUND_GROUP, TILE_GROUP};
use super::loop_closure::{LoopClosure, LoopHinge};
use super::projection;
use super::tree::Tree;
use super::{
    from_glam, pose_from_rigid, to_glam, Drive, HingeJoint, JointMode, JointRef, PhysicsError, Settings,
    Simulation,
};
use crate::kinematics::Kinematics;
use crate::math::{newell_normal, Mat3, Rigid, Vec3};
use crate::pattern::edge_lookup;
use crate::pattern::{HingeKind, Pattern};

fn bad(name: &'static str, value: impl ToString, reason: &'static str) -> PhysicsError {
    PhysicsError::Setting {
        name,
        value: value.to_string(),
        reason,
    }
}

fn validate(settings: &Settings, n_tiles: usize, n_hinges: usize) -> Result<(), PhysicsError> {
    let positive = [
        ("frame_dt_s", settings.frame_dt_s),
        ("thickness_m", settings.thickness_m),
        ("density_kg_m3", settings.density_kg_m3),
        ("fingertip_mass_kg", settings.fingertip_mass_kg),
        ("max_speed_m_s", settings.max_speed_m_s),
        ("contact_frequency_hz", settings.contact_frequency_hz),
    ];
    for (name, v) in positive {
        if !(v.is_finite() && v > 0.0) {
            return Err(bad(name, v, "must be finite and > 0"));
        }
    }
    let seam = settings.seam_angle_rad;
    if !(seam > 0.0 && seam <= std::f64::consts::PI) {
        return Err(bad("seam_angle_rad", seam, "must be in (0, pi]"));
    }
    let non_negative = [
        ("contact_inset_m", settings.contact_inset_m),
        ("drag_n_s2_per_m2", settings.drag_n_s2_per_m2),
        ("angular_drag_n_m_s2", settings.angular_drag_n_m_s2),
        ("release_delay_s", settings.release_delay_s),
        ("release_rate_per_s", settings.release_rate_per_s),
        (
            "actuator_stiffness_n_m_per_rad",
            settings.actuator_stiffness_n_m_per_rad,
        ),
        (
            "actuator_damping_n_m_s_per_rad",
            settings.actuator_damping_n_m_s_per_rad,
        ),
        ("actuator_max_torque_n_m", settings.actuator_max_torque_n_m),
        (
            "spring_stiffness_n_m_per_rad",
            settings.spring_stiffness_n_m_per_rad,
        ),
        (
            "hinge_damping_n_m_s_per_rad",
            settings.hinge_damping_n_m_s_per_rad,
        ),
        ("fingertip_friction", settings.fingertip_friction),
        ("fingertip_max_speed_m_s", settings.fingertip_max_speed_m_s),
        ("tile_friction", settings.tile_friction),
    ];
    for (name, v) in non_negative {
        if !(v.is_finite() && v >= 0.0) {
            return Err(bad(name, v, "must be finite and >= 0"));
        }
    }
    if settings.substeps == 0 || settings.substeps > 1000 {
        return Err(bad("substeps", settings.substeps, "must be in 1..=1000"));
    }
    if settings.solver_iterations == 0 || settings.solver_iterations > 1000 {
        return Err(bad(
            "solver_iterations",
            settings.solver_iterations,
            "must be in 1..=1000",
        ));
    }
    if let Some(i) = settings.gravity.iter().position(|g| !g.is_finite()) {
        return Err(PhysicsError::NonFinite {
            what: "gravity component",
            index: i,
            value: settings.gravity[i],
        });
    }
    if let Some(z) = settings.ground_z_m {
        if !z.is_finite() {
            return Err(bad("ground_z_m", z, "must be finite"));
        }
    }
    if settings.root >= n_tiles {
        return Err(PhysicsError::Tile {
            tile: settings.root,
            n_tiles,
        });
    }
    if let Some(&tile) = settings.anchors.iter().find(|&&t| t >= n_tiles) {
        return Err(PhysicsError::Tile { tile, n_tiles });
    }
    if let Some(a) = &settings.initial_angles {
        if a.len() != n_hinges {
            return Err(PhysicsError::Length {
                what: "initial_angles",
                got: a.len(),
                expected: n_hinges,
            });
        }
        super::check_finite("initial angle of hinge", a)?;
    }
    Ok(())
}

/// A convex piece of a tile: its polygon (pattern frame) and the pattern vertex at each corner, the face it
/// comes from and its area.
struct Piece {
    polygon: Vec<Vec3>,
    vertices: Vec<usize>,
    normal: Vec3,
    face: usize,
    area: f64,
}

fn polygon_area(points: &[Vec3], normal: &Vec3) -> f64 {
    let mut twice = 0.0;
    for i in 0..points.len() {
        twice += points[i].cross(&points[(i + 1) % points.len()]).dot(normal);
    }
    0.5 * twice
}

fn is_convex(points: &[Vec3], normal: &Vec3) -> bool {
    let n = points.len();
    (0..n).all(|i| {
        let (a, b, c) = (points[i], points[(i + 1) % n], points[(i + 2) % n]);
        (b - a).cross(&(c - b)).dot(normal) > -1e-15
    })
}

/// Ear clipping of a simple counter-clockwise polygon (about `normal`) into triangles, as indices into
/// `points`.
fn triangulate(points: &[Vec3], normal: &Vec3) -> Vec<[usize; 3]> {
    let mut idx: Vec<usize> = (0..points.len()).collect();
    let mut out = Vec::new();
    let mut guard = 0;
    while idx.len() > 3 && guard < 10 * points.len() * points.len() {
        guard += 1;
        let n = idx.len();
        let mut clipped = false;
        for i in 0..n {
            let (ia, ib, ic) = (idx[(i + n - 1) % n], idx[i], idx[(i + 1) % n]);
            let (a, b, c) = (points[ia], points[ib], points[ic]);
            if (b - a).cross(&(c - b)).dot(normal) <= 0.0 {
                continue;
            }
            let inside = idx.iter().any(|&j| {
                if j == ia || j == ib || j == ic {
                    return false;
                }
                let p = points[j];
                [(a, b), (b, c), (c, a)]
                    .iter()
                    .all(|(u, v)| (*v - *u).cross(&(p - *u)).dot(normal) >= 0.0)
            });
            if !inside {
                out.push([ia, ib, ic]);
                idx.remove(i);
                clipped = true;
                break;
            }
        }
        if !clipped {
            break;
        }
    }
    if idx.len() == 3 {
        out.push([idx[0], idx[1], idx[2]]);
    }
    out
}

fn tile_pieces(pattern: &Pattern, tile: usize) -> Result<Vec<Piece>, PhysicsError> {
    let vs = pattern.vertices();
    let mut pieces = Vec::new();
    for &f in &pattern.tile_faces()[tile] {
        let face = &pattern.faces()[f];
        let polygon: Vec<Vec3> = face.iter().map(|&v| vs[v]).collect();
        let normal = newell_normal(polygon.iter());
        if normal.norm() < 1e-300 {
            return Err(PhysicsError::Geometry {
                tile,
                reason: format!("face {f} has no area"),
            });
        }
        let normal = normal.normalize();
        if is_convex(&polygon, &normal) {
            let area = polygon_area(&polygon, &normal);
            pieces.push(Piece {
                polygon,
                vertices: face.clone(),
                normal,
                face: f,
                area,
            });
        } else {
            for tri in triangulate(&polygon, &normal) {
                let corners: Vec<Vec3> = tri.iter().map(|&i| polygon[i]).collect();
                let area = polygon_area(&corners, &normal);
                pieces.push(Piece {
                    polygon: corners,
                    vertices: tri.iter().map(|&i| face[i]).collect(),
                    normal,
                    face: f,
                    area,
                });
            }
        }
    }
    Ok(pieces)
}

/// The hinge axis as seen from `near`: a unit axis about which the far tile turns by `+angle`, and its two
/// end points (`u`, `v` in the pattern's vertex order).
fn hinge_axis(pattern: &Pattern, hinge: usize, near: usize) -> (Vec3, Vec3, Vec3) {
    let h = &pattern.hinges()[hinge];
    let (u, v) = (
        pattern.vertices()[h.axis_vertices[0]],
        pattern.vertices()[h.axis_vertices[1]],
    );
    let mut a = (v - u).normalize();
    if h.tiles[0] == near {
        a = -a;
    }
    (a, u, v)
}

fn components(n_tiles: usize, pattern: &Pattern) -> Vec<usize> {
    let mut parent: Vec<usize> = (0..n_tiles).collect();
    fn find(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    for h in pattern.hinges() {
        let (a, b) = (find(&mut parent, h.tiles[0]), find(&mut parent, h.tiles[1]));
        if a != b {
            parent[a.max(b)] = a.min(b);
        }
    }
    (0..n_tiles).map(|t| find(&mut parent, t)).collect()
}

/// Whether some hinge of `pattern` closes a loop (more hinges than a spanning forest has).
pub(super) fn has_loops(pattern: &Pattern) -> bool {
    let component = components(pattern.n_tiles(), pattern);
    let roots = (0..pattern.n_tiles()).filter(|&t| component[t] == t).count();
    pattern.n_hinges() + roots > pattern.n_tiles()
}

pub(super) fn build(pattern: &Pattern, settings: Settings) -> Result<Simulation, PhysicsError> {
    let n_tiles = pattern.n_tiles();
    let n_hinges = pattern.n_hinges();
    validate(&settings, n_tiles, n_hinges)?;
    let kin = Kinematics::new(pattern, settings.root)?;
    let joint_mode = settings.joint_mode.resolve(pattern);
    // Impulse and projected worlds hold every hinge by an impulse joint; a multibody world only its loops.
    let all_impulse = joint_mode != JointMode::Multibody;
    let initial = settings
        .initial_angles
        .clone()
        .unwrap_or_else(|| pattern.hinge_fold_angles());
    let world_from_tile = kin.tile_poses(&initial)?;

    let mut bodies = RigidBodySet::new();
    let mut colliders = ColliderSet::new();
    let mut impulse_joints = ImpulseJointSet::new();
    let mut multibody_joints = MultibodyJointSet::new();
    let mut collider_tile = HashMap::new();

    let tile_groups = InteractionGroups::new(
        TILE_GROUP,
        if settings.tile_contacts {
            TILE_GROUP | FINGERTIP_GROUP | GROUND_GROUP
        } else {
            FINGERTIP_GROUP | GROUND_GROUP
        },
        InteractionTestMode::And,
    );
    let edges = edge_lookup(pattern.edges());
    let mut tile_body = Vec::with_capacity(n_tiles);
    let mut tile_centroid = Vec::with_capacity(n_tiles);
    let mut extent_sum = 0.0;
    // Each tile's collider corners in its body frame, for the projection's ground rows.
    let mut tile_hull: Vec<Vec<Vec3>> = vec![Vec::new(); n_tiles];
    #[allow(clippy::needless_range_loop)] // tile indexes several parallel tables
    for tile in 0..n_tiles {
        let verts = &pattern.tile_vertices()[tile];
        let centroid = verts.iter().map(|&v| pattern.vertices()[v]).sum::<Vec3>() / verts.len() as f64;
        let anchored = settings.anchors.contains(&tile);
        // Anchors that are not tree roots are welded by an impulse joint below (a multibody link cannot be
        // fixed), so only roots become fixed bodies.
        let fixed = anchored && (kin.tile_parent()[tile].is_none() || all_impulse);
        let pose = pose_from_rigid(&world_from_tile[tile].compose(&Rigid {
            rotation: Mat3::identity(),
            translation: centroid,
        }));
        let builder = if fixed {
            RigidBodyBuilder::fixed()
        } else {
            RigidBodyBuilder::dynamic()
        };
        let body = bodies.insert(builder.pose(pose).can_sleep(false).build());
        let pieces = tile_pieces(pattern, tile)?;
        let tile_area: f64 = pieces.iter().map(|p| p.area).sum();
        extent_sum += tile_area.sqrt();
        for piece in &pieces {
            let thickness = pattern.face_thickness()[piece.face].unwrap_or(settings.thickness_m);
            let points = collider::piece_hull_points(
                pattern,
                &edges,
                tile,
                &piece.polygon,
                &piece.vertices,
                &piece.normal,
                thickness,
                &centroid,
                &settings,
            );
            tile_hull[tile].extend(points.iter().map(|&p| from_glam(p)));
            let builder = ColliderBuilder::convex_hull(&points).ok_or_else(|| PhysicsError::Geometry {
                tile,
                reason: format!("face {} gives no convex hull", piece.face),
            })?;
            // Mass from the face's mass field (shared among its pieces by area), else from the density of
            // the full (not inset) slab.
            let face_area: f64 = pieces
                .iter()
                .filter(|q| q.face == piece.face)
                .map(|q| q.area)
                .sum();
            let mass = match pattern.face_mass()[piece.face] {
                Some(m) => m * piece.area / face_area,
                None => settings.density_kg_m3 * piece.area * thickness,
            };
            let collider = builder
                .mass(mass)
                .friction(settings.tile_friction)
                .collision_groups(tile_groups)
                .solver_groups(InteractionGroups::new(
                    TILE_GROUP,
                    TILE_GROUP | GROUND_GROUP | FINGERTIP_GROUP,
                    InteractionTestMode::And,
                ))
                .build();
            let handle = colliders.insert_with_parent(collider, body, &mut bodies);
            collider_tile.insert(handle, tile);
        }
        tile_body.push(body);
        tile_centroid.push(centroid);
    }

    if let Some(z) = settings.ground_z_m {
        let ground = bodies.insert(RigidBodyBuilder::fixed().translation(Vector::new(0.0, 0.0, z)));
        let collider = ColliderBuilder::new(SharedShape::halfspace(Vector::Z))
            .friction(settings.tile_friction)
            .collision_groups(InteractionGroups::new(
                GROUND_GROUP,
                TILE_GROUP | FINGERTIP_GROUP,
                InteractionTestMode::And,
            ))
            .solver_groups(InteractionGroups::new(
                GROUND_GROUP,
                TILE_GROUP | FINGERTIP_GROUP,
                InteractionTestMode::And,
            ));
        colliders.insert_with_parent(collider, ground, &mut bodies);
    }

    // Hinges: parent -> child along the tree, near -> far (lower tile first) for loop hinges.
    let mut near_far = vec![[0usize; 2]; n_hinges];
    let mut in_tree = vec![false; n_hinges];
    for step in kin.tree() {
        near_far[step.hinge] = [step.parent, step.child];
        in_tree[step.hinge] = true;
    }
    let mut hinges = Vec::with_capacity(n_hinges);
    let mut loop_hinges = Vec::new();
    for (h, hinge) in pattern.hinges().iter().enumerate() {
        if !in_tree[h] {
            near_far[h] = hinge.tiles;
            loop_hinges.push(h);
        }
        let [near, far] = near_far[h];
        let (axis, u, v) = hinge_axis(pattern, h, near);
        let (cn, cf) = (tile_centroid[near], tile_centroid[far]);
        let stiffness = hinge.stiffness.unwrap_or(match hinge.kind {
            HingeKind::Spring => settings.spring_stiffness_n_m_per_rad,
            _ => 0.0,
        });
        let damping = hinge.damping.unwrap_or(settings.hinge_damping_n_m_s_per_rad);
        let limits = hinge
            .limits
            .unwrap_or([-std::f64::consts::PI, std::f64::consts::PI]);
        let mut joint = RevoluteJointBuilder::new(to_glam(&axis))
            .local_anchor1(to_glam(&(u - cn)))
            .local_anchor2(to_glam(&(u - cf)))
            .contacts_enabled(false)
            .limits(limits)
            .build();
        let rest = hinge.rest_angle.unwrap_or(0.0);
        let joint_ref = if !all_impulse && in_tree[h] {
            let handle = multibody_joints
                .insert(tile_body[near], tile_body[far], joint, true)
                .ok_or_else(|| bad("joint_mode", "multibody", "rapier refused a tree joint"))?;
            JointRef::Multibody(handle)
        } else {
            joint
                .set_motor_model(MotorModel::ForceBased)
                .set_motor_position(rest, stiffness, damping)
                .set_motor_max_force(f64::MAX);
            if joint_mode != JointMode::Impulse {
                // The projection (projected mode; it also applies the drives, and `apply_drive` removes
                // the motor) or the loop closure (a multibody's loop hinges) holds the hinge. rapier keeps
                // the hinge rows, velocity-only (no position correction at a natural frequency of 0), so
                // that a contact's impulse moves the tiles hinged to the one it pushes, not that light
                // tile alone: without them, a fingertip lifting a 144-tile sheet's corner opened its
                // hinges by 5.4 mm, and one folding sheet16's corner slipped through it. With rapier's
                // default stiff correction the rows fought the projection (a 256-tile sheet's loops
                // opened by 24 mm), and on a multibody did not converge in few iterations (`loop_closure`).
                joint.data.softness = SpringCoefficients::new(0.0, 1.0);
            }
            JointRef::Impulse(impulse_joints.insert(tile_body[near], tile_body[far], joint, true))
        };
        hinges.push(HingeJoint {
            kind: hinge.kind,
            tiles: [near, far],
            axis,
            point_in_parent: u - cn,
            point_in_child: u - cf,
            far_in_parent: v - cn,
            far_in_child: v - cf,
            stiffness,
            damping,
            rest,
            drive: Drive::None,
            angle: initial[h],
            limits,
            limit_armed: true,
            rows_on: true,
            joint: joint_ref,
        });
    }

    // Anchors that are multibody links are welded to a fixed world body by impulse joints.
    let mut world = None;
    for &tile in &settings.anchors {
        if bodies[tile_body[tile]].is_dynamic() {
            let w = *world.get_or_insert_with(|| bodies.insert(RigidBodyBuilder::fixed()));
            let pose = *bodies[tile_body[tile]].position();
            let weld = FixedJointBuilder::new()
                .local_frame1(pose)
                .contacts_enabled(false)
                .build();
            impulse_joints.insert(w, tile_body[tile], weld, true);
        }
    }

    // Multibodies: set the initial joint angles, springs and joint damping, then place the links.
    if joint_mode == JointMode::Multibody {
        let handles: Vec<(usize, MultibodyJointHandle)> = hinges
            .iter()
            .enumerate()
            .filter_map(|(h, j)| match j.joint {
                JointRef::Multibody(m) => Some((h, m)),
                JointRef::Impulse(_) => None,
            })
            .collect();
        // First pass: collapse fixed roots so that the DoF indices are final. rapier gives every angular
        // DoF a damping of 0.1 N m s/rad, which on the free root of an unanchored sheet would all but stop
        // it turning: clear them all, then set each hinge's own below.
        for (_, handle) in &handles {
            if let Some((mb, _)) = multibody_joints.get_mut(*handle) {
                mb.forward_kinematics(&bodies, true);
                mb.damping_mut().fill(0.0);
            }
        }
        for (h, handle) in &handles {
            let hinge = &hinges[*h];
            if let Some((mb, link_id)) = multibody_joints.get_mut(*handle) {
                let Some(link) = mb.link(link_id) else { continue };
                let dof = link.assembly_id();
                let mut disp = vec![0.0; mb.ndofs()];
                disp[dof] = initial[*h];
                mb.apply_displacements(&disp);
                if let Some(link) = mb.link_mut(link_id) {
                    link.joint.set_spring(3, hinge.stiffness, hinge.rest);
                }
                mb.damping_mut()[dof] = hinge.damping;
            }
        }
        for (_, handle) in &handles {
            if let Some((mb, _)) = multibody_joints.get_mut(*handle) {
                mb.forward_kinematics(&bodies, true);
                mb.update_rigid_bodies(&mut bodies, true);
            }
        }
    }

    let defaults = IntegrationParameters::default();
    let params = IntegrationParameters {
        dt: settings.frame_dt_s / settings.substeps as f64,
        num_solver_iterations: settings.solver_iterations,
        warmstart_joints: true,
        // Contacts assume ~1 m objects unless told the scale; tiles are centimetres.
        length_unit: (extent_sum / n_tiles.max(1) as f64).max(1e-4),
        contact_recycling: false,
        contact_softness: SpringCoefficients {
            natural_frequency: settings.contact_frequency_hz,
            ..defaults.contact_softness
        },
        static_contact_softness: SpringCoefficients {
            natural_frequency: 2.0 * settings.contact_frequency_hz,
            ..defaults.static_contact_softness
        },
        // Stiff contacts need room to push a pressed tile back out within a few substeps.
        normalized_max_corrective_velocity: 50.0,
        ..defaults
    };

    let tile_component = components(n_tiles, pattern);
    let n_components = tile_component.iter().max().map_or(0, |m| m + 1);
    let mut component_root = vec![0; n_components];
    for &r in kin.roots() {
        component_root[tile_component[r]] = r;
    }
    let tile_points: Vec<Vec<Vector>> = (0..n_tiles)
        .map(|t| {
            pattern.tile_vertices()[t]
                .iter()
                .map(|&v| to_glam(&(pattern.vertices()[v] - tile_centroid[t])))
                .collect()
        })
        .collect();
    let tile_extent_m = tile_points
        .iter()
        .map(|pts| pts.iter().map(|p| p.length()).fold(0.0, f64::max))
        .collect();
    let mut component_multibody = HashMap::new();
    for hinge in &hinges {
        if let JointRef::Multibody(handle) = hinge.joint {
            component_multibody
                .entry(tile_component[hinge.tiles[0]])
                .or_insert(handle);
        }
    }
    let mut sim = Simulation {
        n_tiles,
        tile_body,
        tile_centroid,
        tile_points,
        tile_extent_m,
        component_multibody,
        collider_tile,
        tile_component,
        component_last_touch_s: vec![f64::NEG_INFINITY; n_components],
        hinges,
        drift_hinges: (0..n_hinges).filter(|&h| all_impulse || !in_tree[h]).collect(),
        loop_hinges,
        fingertips: Vec::new(),
        joint_mode,
        bodies,
        colliders,
        impulse_joints,
        multibody_joints,
        pipeline: PhysicsPipeline::new(),
        islands: IslandManager::new(),
        broad_phase: DefaultBroadPhase::new(),
        narrow_phase: NarrowPhase::new(),
        soft_bodies: SoftBodySet::new(),
        ccd: CCDSolver::new(),
        params,
        time_s: 0.0,
        frame: 0,
        component_root,
        kin,
        projection: (0.0, 0.0),
        projector: None,
        loop_closure: None,
        tree: None,
        settings,
    };
    if joint_mode == JointMode::Projected {
        let tiles: Vec<[usize; 2]> = sim.hinges.iter().map(|h| h.tiles).collect();
        let points: Vec<[[Vec3; 2]; 2]> = sim.hinges.iter().map(HingeJoint::axis_points).collect();
        let axes: Vec<Vec3> = sim.hinges.iter().map(|h| h.axis).collect();
        let sheet = projection::Sheet {
            tile_body: &sim.tile_body,
            tile_extent: &sim.tile_extent_m,
            tile_hull: &tile_hull,
            hinge_tiles: &tiles,
            hinge_points: &points,
            hinge_axes: &axes,
        };
        sim.projector = projection::Projector::new(
            &sim.bodies,
            &sheet,
            sim.settings.ground_z_m,
            Vec3::from(sim.settings.gravity),
        )
        .map_err(|reason| bad("joint_mode", "projected", reason))?;
    }
    if joint_mode == JointMode::Multibody && !sim.loop_hinges.is_empty() {
        let hinges = sim
            .loop_hinges
            .iter()
            .map(|&h| {
                let j = &sim.hinges[h];
                LoopHinge {
                    bodies: j.tiles.map(|t| sim.tile_body[t]),
                    points: j.axis_points(),
                }
            })
            .collect();
        sim.loop_closure = Some(
            LoopClosure::new(hinges, &sim.multibody_joints).map_err(|r| bad("joint_mode", "multibody", r))?,
        );
    }
    for h in 0..n_hinges {
        sim.apply_drive(h);
    }
    let contact_free = !sim.settings.tile_contacts && sim.settings.ground_z_m.is_none();
    if joint_mode == JointMode::Multibody && contact_free && sim.impulse_joints.is_empty() {
        sim.tree = Tree::new(
            &sim.bodies,
            &sim.multibody_joints,
            &sim.tile_body,
            sim.kin.tree(),
            &sim.hinges,
        );
    }
    Ok(sim)
}
