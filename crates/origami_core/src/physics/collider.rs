//! The convex hull points of a tile piece's collider: the piece polygon extruded by its thickness, with each
//! edge shaped by what it is.
//!
//! - A **hinge edge** is inset by [`Settings::contact_inset_m`] through the whole thickness: the hinge gap of
//!   the real tiles, so that tiles meeting at a vertex do not touch when flat.
//! - A **seam edge** (an unhinged edge of the pattern, where the tile meets another tile's edge once folded,
//!   as the flaps of a tetrahedron do) is knife-edged: the mid-plane reaches the edge, and both faces are
//!   bevelled back so that two tiles whose interior dihedral angle is at least [`Settings::seam_angle_rad`]
//!   can close their seam. A closed seam is then a rigid stop, as on the real robot: a tile cannot fold past
//!   its closed neighbours into the polyhedron, which a uniform inset would let it do.
//! - An edge inside the tile (between two of its faces, or from splitting a non-convex face) is not inset:
//!   the pieces are one body.

use std::collections::HashMap;

use super::{to_glam, Settings, Vec3};
use crate::pattern::Pattern;

/// What an edge of a tile piece is, for its inset.
#[derive(Debug, Clone, Copy, PartialEq)]
enum EdgeKind {
    Hinge,
    Seam,
    Internal,
}

fn edge_kind(
    pattern: &Pattern,
    edges: &HashMap<(usize, usize), usize>,
    tile: usize,
    a: usize,
    b: usize,
) -> EdgeKind {
    let Some(&e) = edges.get(&(a.min(b), a.max(b))) else {
        return EdgeKind::Internal; // a diagonal of a split face
    };
    if pattern.edge_hinges()[e].is_some() {
        return EdgeKind::Hinge;
    }
    let faces = &pattern.edge_faces()[e];
    if faces.len() >= 2 && faces.iter().all(|&f| pattern.face_tiles()[f] == tile) {
        EdgeKind::Internal
    } else {
        EdgeKind::Seam
    }
}

/// Moves each edge `i` (from `points[i]` to `points[i + 1]`) of a convex counter-clockwise polygon inward by
/// `insets[i]`, scaled down together if the polygon is too small for them.
fn inset_edges(points: &[Vec3], normal: &Vec3, insets: &[f64]) -> Vec<Vec3> {
    let n = points.len();
    let centroid = points.iter().sum::<Vec3>() / n as f64;
    let inward: Vec<Vec3> = (0..n)
        .map(|i| normal.cross(&(points[(i + 1) % n] - points[i])).normalize())
        .collect();
    let inradius = (0..n)
        .map(|i| (centroid - points[i]).dot(&inward[i]))
        .fold(f64::INFINITY, f64::min);
    let largest = insets.iter().copied().fold(0.0, f64::max);
    if largest <= 0.0 {
        return points.to_vec();
    }
    let scale = (0.3 * inradius / largest).min(1.0);
    (0..n)
        .map(|i| {
            let prev = (i + n - 1) % n;
            let (n1, n2) = (inward[prev], inward[i]);
            let (d1, d2) = (insets[prev] * scale, insets[i] * scale);
            // The offset x with x . n1 = d1 and x . n2 = d2, in the plane spanned by n1 and n2.
            let c = n1.dot(&n2);
            let det = 1.0 - c * c;
            let x = if det < 1e-9 {
                n2 * d2.max(d1)
            } else {
                n1 * ((d1 - c * d2) / det) + n2 * ((d2 - c * d1) / det)
            };
            points[i] + x
        })
        .collect()
}

/// The collider hull points of one convex piece of `tile` (`polygon`, with the pattern vertex `vertices[i]`
/// at `polygon[i]`), in the tile body's frame (pattern frame minus `centroid`): three layers (the lower
/// face, the mid-plane and the upper face) with the edge shaping above. `edges` is
/// [`crate::pattern::edge_lookup`] of the pattern's edges.
#[allow(clippy::too_many_arguments)]
pub(super) fn piece_hull_points(
    pattern: &Pattern,
    edges: &HashMap<(usize, usize), usize>,
    tile: usize,
    polygon: &[Vec3],
    vertices: &[usize],
    normal: &Vec3,
    thickness: f64,
    centroid: &Vec3,
    settings: &Settings,
) -> Vec<super::Vector> {
    let n = polygon.len();
    let kinds: Vec<EdgeKind> = (0..n)
        .map(|i| edge_kind(pattern, edges, tile, vertices[i], vertices[(i + 1) % n]))
        .collect();
    let bevel = 0.5 * thickness / (0.5 * settings.seam_angle_rad).tan();
    let layer = |seam: f64| -> Vec<f64> {
        kinds
            .iter()
            .map(|k| match k {
                EdgeKind::Hinge => settings.contact_inset_m,
                EdgeKind::Seam => seam,
                EdgeKind::Internal => 0.0,
            })
            .collect()
    };
    let mid = inset_edges(polygon, normal, &layer(0.0));
    let faces = inset_edges(polygon, normal, &layer(bevel));
    let half = normal * (0.5 * thickness);
    mid.iter()
        .map(|p| to_glam(&(p - centroid)))
        .chain(
            faces
                .iter()
                .flat_map(|p| [to_glam(&(p - centroid + half)), to_glam(&(p - centroid - half))]),
        )
        .collect()
}
