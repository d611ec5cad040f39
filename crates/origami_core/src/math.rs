//! Small geometry aliases and helpers shared by the domains: 3-vectors, rotations about lines, polygon
//! normals. Everything is `f64`, metres and radians.

use nalgebra::{Matrix3, Vector3};

/// A 3-vector of `f64` (a point or a direction, metres where it is a point).
pub type Vec3 = Vector3<f64>;
/// A 3x3 `f64` matrix (a rotation where it is used as one).
pub type Mat3 = Matrix3<f64>;

/// A rigid transform `b_from_a`: `p_b = rotation * p_a + translation`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rigid {
    /// Rotation part.
    pub rotation: Mat3,
    /// Translation part, metres.
    pub translation: Vec3,
}

impl Rigid {
    /// The identity transform.
    pub fn identity() -> Self {
        Self {
            rotation: Mat3::identity(),
            translation: Vec3::zeros(),
        }
    }

    /// Applies the transform to a point.
    #[inline]
    pub fn apply(&self, p: &Vec3) -> Vec3 {
        self.rotation * p + self.translation
    }

    /// `self * other`: applies `other` first, then `self`.
    #[inline]
    pub fn compose(&self, other: &Rigid) -> Rigid {
        Rigid {
            rotation: self.rotation * other.rotation,
            translation: self.rotation * other.translation + self.translation,
        }
    }

    /// The inverse transform.
    pub fn inverse(&self) -> Rigid {
        let rt = self.rotation.transpose();
        Rigid {
            rotation: rt,
            translation: -(rt * self.translation),
        }
    }

    /// Row-major 4x4 homogeneous matrix.
    pub fn to_homogeneous(&self) -> [f64; 16] {
        let r = &self.rotation;
        let t = &self.translation;
        [
            r[(0, 0)],
            r[(0, 1)],
            r[(0, 2)],
            t.x, //
            r[(1, 0)],
            r[(1, 1)],
            r[(1, 2)],
            t.y, //
            r[(2, 0)],
            r[(2, 1)],
            r[(2, 2)],
            t.z, //
            0.0,
            0.0,
            0.0,
            1.0,
        ]
    }
}

/// The cross-product matrix `[a]x`, so that `skew(a) * b == a.cross(&b)`.
#[inline]
pub fn skew(a: &Vec3) -> Mat3 {
    Mat3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// Rotation by `angle` rad about the unit `axis` (right-hand rule), by Rodrigues' formula.
pub fn rotation_about(axis: &Vec3, angle: f64) -> Mat3 {
    let k = skew(axis);
    let (s, c) = angle.sin_cos();
    Mat3::identity() + k * s + k * k * (1.0 - c)
}

/// Rotation vector (axis times angle, rad) of a rotation matrix; robust near 0 and near pi.
pub fn rotation_vector(r: &Mat3) -> Vec3 {
    let cos = ((r.trace() - 1.0) * 0.5).clamp(-1.0, 1.0);
    let w = Vec3::new(
        r[(2, 1)] - r[(1, 2)],
        r[(0, 2)] - r[(2, 0)],
        r[(1, 0)] - r[(0, 1)],
    ) * 0.5;
    let sin = w.norm();
    let angle = sin.atan2(cos);
    if sin > 1e-6 {
        return w * (angle / sin);
    }
    if cos > 0.0 {
        // Near identity: the first-order term is exact enough.
        return w;
    }
    // Near pi: the axis is the dominant column of (R + I) / 2.
    let b = (r + Mat3::identity()) * 0.5;
    let mut col = 0;
    for j in 1..3 {
        if b[(j, j)] > b[(col, col)] {
            col = j;
        }
    }
    let mut axis = b.column(col).into_owned();
    let n = axis.norm();
    if n > 0.0 {
        axis /= n;
    }
    if axis.dot(&w) < 0.0 {
        axis = -axis;
    }
    axis * angle
}

/// Two unit vectors that complete the unit vector `n` to a right-handed orthonormal basis `(u, w, n)`: the
/// axes of the plane across `n`.
pub fn plane_basis(n: &Vec3) -> [Vec3; 2] {
    let helper = if n.x.abs() < 0.9 { Vec3::x() } else { Vec3::y() };
    let u = n.cross(&helper).normalize();
    [u, n.cross(&u)]
}

/// Newell's normal of a closed polygon: its direction follows the right-hand rule of the vertex order and
/// its length is twice the polygon's area. Works for non-convex polygons.
pub fn newell_normal<'a>(points: impl Iterator<Item = &'a Vec3> + Clone) -> Vec3 {
    let mut n = Vec3::zeros();
    let mut it = points.clone().peekable();
    let first = match it.peek() {
        Some(p) => **p,
        None => return n,
    };
    while let Some(p) = it.next() {
        let q = it.peek().copied().copied().unwrap_or(first);
        n.x += (p.y - q.y) * (p.z + q.z);
        n.y += (p.z - q.z) * (p.x + q.x);
        n.z += (p.x - q.x) * (p.y + q.y);
    }
    n
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_vector_inverts_rotation_about() {
        let axis = Vec3::new(1.0, 2.0, -0.5).normalize();
        for &angle in &[0.0, 1e-9, 0.3, 2.0, 3.1, std::f64::consts::PI - 1e-9] {
            let r = rotation_about(&axis, angle);
            let w = rotation_vector(&r);
            assert!((w - axis * angle).norm() < 1e-6, "angle {angle}: {w:?}");
        }
    }

    #[test]
    fn newell_normal_of_unit_square_is_twice_area_up() {
        let sq = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
        ];
        let n = newell_normal(sq.iter());
        assert!((n - Vec3::new(0.0, 0.0, 2.0)).norm() < 1e-12);
    }
}

/// `(sin x, cos x)` for every element, written to `sin` and `cos`: a branch-free polynomial kernel that
/// the compiler vectorises, accurate to about 1e-16 for |x| < 1e5 (fold angles live in [-pi, pi]).
///
/// `x`, `sin` and `cos` must have the same length (extra elements are ignored).
pub fn sin_cos_slice(x: &[f64], sin: &mut [f64], cos: &mut [f64]) {
    for ((&x, s), c) in x.iter().zip(sin.iter_mut()).zip(cos.iter_mut()) {
        (*s, *c) = sin_cos(x);
    }
}

/// Branch-free `(sin x, cos x)`; see [`sin_cos_slice`].
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    sin_cos_with(x, |a, b, c| a * b + c)
}

/// [`sin_cos`] with the multiply-add `madd(a, b, c) = a * b + c` supplied, so callers compiled for FMA
/// can fuse it.
#[inline(always)]
pub fn sin_cos_with(x: f64, madd: impl Fn(f64, f64, f64) -> f64) -> (f64, f64) {
    // Round x / (pi/2) to the nearest integer with the 1.5 * 2^52 trick, which keeps the integer in the
    // low mantissa bits, so the quadrant is read without a float-to-int conversion.
    const SHIFT: f64 = 6755399441055744.0;
    const TWO_OVER_PI: f64 = std::f64::consts::FRAC_2_PI;
    // pi/2 split in three parts (Cody-Waite) so that x - k pi/2 stays exact for moderate k.
    const P1: f64 = 1.5707963267341256;
    const P2: f64 = 6.077100506303966e-11;
    const P3: f64 = 2.0222662487959506e-21;
    // Taylor coefficients 1/n! with alternating signs; on |r| <= pi/4 the first omitted terms are < 1e-17.
    const SIN: [f64; 9] = [
        1.0 / 355687428096000.0,
        -1.0 / 1307674368000.0,
        1.0 / 6227020800.0,
        -1.0 / 39916800.0,
        1.0 / 362880.0,
        -1.0 / 5040.0,
        1.0 / 120.0,
        -1.0 / 6.0,
        1.0,
    ];
    const COS: [f64; 10] = [
        -1.0 / 6402373705728000.0,
        1.0 / 20922789888000.0,
        -1.0 / 87178291200.0,
        1.0 / 479001600.0,
        -1.0 / 3628800.0,
        1.0 / 40320.0,
        -1.0 / 720.0,
        1.0 / 24.0,
        -0.5,
        1.0,
    ];
    let shifted = madd(x, TWO_OVER_PI, SHIFT);
    let quadrant = shifted.to_bits();
    let k = shifted - SHIFT;
    let r = madd(-k, P3, madd(-k, P2, madd(-k, P1, x)));
    let r2 = r * r;
    let s = r * SIN[1..].iter().fold(SIN[0], |acc, &coef| madd(acc, r2, coef));
    let c = COS[1..].iter().fold(COS[0], |acc, &coef| madd(acc, r2, coef));
    let swap = quadrant & 1 == 1;
    let (sr, cr) = if swap { (c, s) } else { (s, c) };
    // sin flips sign in quadrants 2 and 3, cos in quadrants 1 and 2.
    let sin_sign = (quadrant & 2) << 62;
    let cos_sign = (quadrant.wrapping_add(1) & 2) << 62;
    (
        f64::from_bits(sr.to_bits() ^ sin_sign),
        f64::from_bits(cr.to_bits() ^ cos_sign),
    )
}

#[cfg(test)]
mod sin_cos_tests {
    use super::sin_cos;

    #[test]
    fn matches_std_over_fold_angles_and_beyond() {
        let mut worst: f64 = 0.0;
        for i in -200_000..=200_000 {
            let x = i as f64 * 1.7e-5 * std::f64::consts::PI;
            let (s, c) = sin_cos(x);
            worst = worst.max((s - x.sin()).abs()).max((c - x.cos()).abs());
        }
        assert!(worst < 4e-16, "worst error {worst:e}");
        for &x in &[
            0.0,
            -0.0,
            1e-300,
            1e3,
            -1e3,
            12345.678,
            std::f64::consts::FRAC_PI_4,
        ] {
            let (s, c) = sin_cos(x);
            assert!(
                (s - x.sin()).abs() < 1e-14 && (c - x.cos()).abs() < 1e-14,
                "{x}: {s} {c}"
            );
        }
    }
}
