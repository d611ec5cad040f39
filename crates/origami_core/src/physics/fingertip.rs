//! Virtual fingertips: the paper's character-controller hand (Fig. 6).
//!
//! A fingertip is a sphere driven by position: each substep its velocity is set to carry it to its input,
//! interpolated across the frame, so it goes where the input says. Its motion is not driven by forces, but
//! it is a rapier body of mass `M` (the paper's hand mass, [`Settings::fingertip_mass_kg`]), so the contact
//! solver stops it at a tile instead of letting it pass through (with CCD, however fast it moves), and the
//! impulse it can hand a tile in one step is bounded by its momentum: the paper's collision force
//! `F_c = M V_h / dt`. The hand speed `V_h` is capped by [`Settings::fingertip_max_speed_m_s`], so a fast
//! hand cannot fling a tile. Friction between fingertip and tile (`fingertip_friction`) lets fingertips
//! grasp. Gravity does not act on fingertips.
//!
//! [`Settings::fingertip_mass_kg`]: super::Settings::fingertip_mass_kg
//! [`Settings::fingertip_max_speed_m_s`]: super::Settings::fingertip_max_speed_m_s

use std::collections::HashMap;

use rapier3d_f64::prelude::*;

use super::Settings;

/// Collision groups of tiles, fingertips and the ground.
pub(super) const TILE_GROUP: Group = Group::GROUP_1;
pub(super) const FINGERTIP_GROUP: Group = Group::GROUP_2;
pub(super) const GROUND_GROUP: Group = Group::GROUP_3;

/// One fingertip-tile contact of the last substep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// The tile touched.
    pub tile: usize,
    /// Normal force of the fingertip on the tile, N (world), averaged over the substep.
    pub force_n: [f64; 3],
    /// Contact point (world, m).
    pub point_m: [f64; 3],
}

/// A position-driven fingertip sphere.
#[derive(Debug, Clone)]
pub struct Fingertip {
    pub(super) body: RigidBodyHandle,
    collider: ColliderHandle,
    /// Input for the end of the current frame, and where the frame started.
    pub(super) target: Vector,
    frame_start: Vector,
    pub(super) contacts: Vec<Contact>,
}

impl Fingertip {
    pub(super) fn new(
        bodies: &mut RigidBodySet,
        colliders: &mut ColliderSet,
        position: Vector,
        radius_m: f64,
        settings: &Settings,
    ) -> Self {
        let body = bodies.insert(
            RigidBodyBuilder::dynamic()
                .translation(position)
                .gravity_scale(0.0)
                .can_sleep(false)
                .ccd_enabled(true)
                .lock_rotations()
                .build(),
        );
        let groups = InteractionGroups::new(
            FINGERTIP_GROUP,
            TILE_GROUP | GROUND_GROUP,
            InteractionTestMode::And,
        );
        let collider = ColliderBuilder::ball(radius_m)
            .mass(settings.fingertip_mass_kg)
            .friction(settings.fingertip_friction)
            .collision_groups(groups)
            .solver_groups(groups)
            .build();
        let collider = colliders.insert_with_parent(collider, body, bodies);
        Self {
            body,
            collider,
            target: position,
            frame_start: position,
            contacts: Vec::new(),
        }
    }

    pub(super) fn begin_frame(&mut self, bodies: &RigidBodySet) {
        self.frame_start = bodies[self.body].translation();
    }

    /// Sets the velocity that carries the fingertip to its input at the end of this substep (`alpha` is the
    /// fraction of the frame elapsed then), capped at the hand's top speed.
    pub(super) fn drive(&self, alpha: f64, dt: f64, settings: &Settings, bodies: &mut RigidBodySet) {
        let goal = self.frame_start + (self.target - self.frame_start) * alpha;
        if let Some(rb) = bodies.get_mut(self.body) {
            let mut v = (goal - rb.translation()) / dt;
            let speed = v.length();
            if speed > settings.fingertip_max_speed_m_s {
                v *= settings.fingertip_max_speed_m_s / speed;
            }
            rb.set_linvel(v, true);
        }
    }

    /// Where the fingertip is, where this frame's input puts it (world, m), and its radius, m: the reach
    /// it can sweep before the frame ends.
    pub(super) fn sweep(&self, bodies: &RigidBodySet, colliders: &ColliderSet) -> (Vector, Vector, f64) {
        let radius = colliders[self.collider]
            .shape()
            .as_ball()
            .map_or(0.0, |ball| ball.radius);
        (bodies[self.body].translation(), self.target, radius)
    }

    /// Reads this substep's contacts from the narrow phase; returns the tiles touched.
    pub(super) fn read_contacts(
        &mut self,
        dt: f64,
        colliders: &ColliderSet,
        narrow_phase: &NarrowPhase,
        collider_tile: &HashMap<ColliderHandle, usize>,
    ) -> Vec<usize> {
        self.contacts.clear();
        for pair in narrow_phase.contact_pairs_with(self.collider) {
            let (other, sign) = if pair.collider1 == self.collider {
                (pair.collider2, 1.0)
            } else {
                (pair.collider1, -1.0)
            };
            let Some(&tile) = collider_tile.get(&other) else {
                continue;
            };
            for m in pair.manifolds() {
                // The manifold normal points from collider 1 to collider 2.
                let n = m.data.normal * sign;
                for p in &m.points {
                    if p.data.impulse <= 0.0 {
                        continue;
                    }
                    let point = colliders[other].position().transform_point(if sign > 0.0 {
                        p.local_p2
                    } else {
                        p.local_p1
                    });
                    self.contacts.push(Contact {
                        tile,
                        force_n: (n * (p.data.impulse / dt)).into(),
                        point_m: point.into(),
                    });
                }
            }
        }
        let mut tiles: Vec<usize> = self.contacts.iter().map(|c| c.tile).collect();
        tiles.dedup();
        tiles
    }
}
