//! Geometric validation of a pattern: degenerate, self-intersecting and non-planar faces, duplicate vertices.

use super::PatternError;
use crate::math::{newell_normal, plane_basis, Vec3};

/// Relative tolerance on lengths, against the face's or the sheet's size.
const REL_TOL: f64 = 1e-9;
/// Relative tolerance for planarity, against the face's diameter.
const PLANAR_TOL: f64 = 1e-6;

/// Checks one face: non-zero area, no self-intersection and, in 3D, planarity.
pub(super) fn check_face(
    index: usize,
    face: &[usize],
    vertices: &[Vec3],
    check_planar: bool,
) -> Result<(), PatternError> {
    let err = |reason: String| PatternError::Face { index, reason };
    let pts: Vec<Vec3> = face.iter().map(|&v| vertices[v]).collect();
    let n = pts.len();
    let perimeter: f64 = (0..n).map(|i| (pts[(i + 1) % n] - pts[i]).norm()).sum();
    let normal = newell_normal(pts.iter());
    let area = normal.norm() * 0.5;
    // Written so that a NaN area also fails.
    if area.partial_cmp(&(REL_TOL * perimeter * perimeter)) != Some(std::cmp::Ordering::Greater) {
        return Err(err(format!("has zero area (vertices {face:?})")));
    }
    let nhat = normal / normal.norm();
    let centroid = pts.iter().sum::<Vec3>() / n as f64;
    if check_planar {
        let diameter = perimeter * 0.5;
        let (worst, dev) = pts
            .iter()
            .enumerate()
            .map(|(i, p)| (i, (p - centroid).dot(&nhat).abs()))
            .fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
        if dev > PLANAR_TOL * diameter {
            return Err(err(format!(
                "is not planar: vertex {} is {dev:.3e} m off the face's plane",
                face[worst]
            )));
        }
    }
    // Work in the face's own plane so 3D faces get the same test as 2D ones.
    let [u, w] = plane_basis(&nhat);
    let flat: Vec<[f64; 2]> = pts
        .iter()
        .map(|p| {
            let d = p - centroid;
            [d.dot(&u), d.dot(&w)]
        })
        .collect();
    let eps = REL_TOL * perimeter;
    for i in 0..n {
        let (a, b) = (flat[i], flat[(i + 1) % n]);
        // A spike: the next side folds straight back onto this one.
        let c = flat[(i + 2) % n];
        let (ba, bc) = (sub(a, b), sub(c, b));
        if cross(ba, bc).abs() <= eps * (len(ba) + len(bc)) && dot(ba, bc) > 0.0 {
            return Err(err(format!(
                "is self-intersecting: it doubles back at vertex {}",
                face[(i + 1) % n]
            )));
        }
        for j in (i + 2)..n {
            if i == 0 && j == n - 1 {
                continue;
            }
            let (c, d) = (flat[j], flat[(j + 1) % n]);
            if segments_touch(a, b, c, d, eps) {
                return Err(err(format!(
                    "is self-intersecting: sides {}-{} and {}-{} cross",
                    face[i],
                    face[(i + 1) % n],
                    face[j],
                    face[(j + 1) % n]
                )));
            }
        }
    }
    Ok(())
}

/// Finds two vertices closer than a tolerance relative to the sheet's size.
pub(super) fn check_duplicate_vertices(vertices: &[Vec3]) -> Result<(), PatternError> {
    if vertices.len() < 2 {
        return Ok(());
    }
    let (mut lo, mut hi) = (vertices[0], vertices[0]);
    for v in vertices {
        lo = lo.inf(v);
        hi = hi.sup(v);
    }
    let tol = REL_TOL * (hi - lo).norm().max(f64::MIN_POSITIVE);
    let mut order: Vec<usize> = (0..vertices.len()).collect();
    order.sort_by(|&a, &b| vertices[a].x.total_cmp(&vertices[b].x).then(a.cmp(&b)));
    for (k, &i) in order.iter().enumerate() {
        for &j in &order[k + 1..] {
            if vertices[j].x - vertices[i].x > tol {
                break;
            }
            if (vertices[j] - vertices[i]).norm() <= tol {
                let (a, b) = (i.min(j), i.max(j));
                return Err(PatternError::Vertex {
                    index: b,
                    reason: format!("duplicates vertex {a} (same coordinates)"),
                });
            }
        }
    }
    Ok(())
}

fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}
fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}
fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}
fn len(a: [f64; 2]) -> f64 {
    a[0].hypot(a[1])
}

/// Whether closed segments ab and cd intersect or touch (within `eps`).
fn segments_touch(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2], eps: f64) -> bool {
    let side = |p: [f64; 2], q: [f64; 2], r: [f64; 2]| {
        let v = cross(sub(q, p), sub(r, p));
        let scale = len(sub(q, p)).max(f64::MIN_POSITIVE);
        if v.abs() <= eps * scale {
            0.0
        } else {
            v.signum()
        }
    };
    let on_segment = |p: [f64; 2], q: [f64; 2], r: [f64; 2]| {
        r[0] >= p[0].min(q[0]) - eps
            && r[0] <= p[0].max(q[0]) + eps
            && r[1] >= p[1].min(q[1]) - eps
            && r[1] <= p[1].max(q[1]) + eps
    };
    let (d1, d2) = (side(c, d, a), side(c, d, b));
    let (d3, d4) = (side(a, b, c), side(a, b, d));
    if d1 * d2 < 0.0 && d3 * d4 < 0.0 {
        return true;
    }
    (d1 == 0.0 && on_segment(c, d, a))
        || (d2 == 0.0 && on_segment(c, d, b))
        || (d3 == 0.0 && on_segment(a, b, c))
        || (d4 == 0.0 && on_segment(a, b, d))
}
