//! The hot inner loop of forward kinematics, written out in scalars so that each step is about 80
//! multiply-adds, and compiled twice: for baseline x86-64 and, chosen at run time, for AVX2 + FMA.

use crate::math::{Rigid, Vec3};
use crate::pattern::Pattern;

/// A pose `world_from_tile` as row-major rotation (9) then translation (3), metres.
pub(crate) type Pose = [f64; 12];

/// The identity pose.
pub(crate) const IDENTITY: Pose = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0];

/// A hinge crossed in a given direction, precomputed so that the child's pose is
/// `world_from_parent * (R, p - R p)` with `R = c I + s [a]x + (1 - c) a a^T` about a line through `p`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Joint {
    /// Unit axis, signed for the direction the hinge is crossed.
    a: [f64; 3],
    /// `a a^T`: xx, xy, xz, yy, yz, zz.
    aa: [f64; 6],
    /// `a x p`.
    a_cross_p: [f64; 3],
    /// `(a . p) a - p`.
    w: [f64; 3],
}

impl Joint {
    /// The joint placing the tile on the far side of `hinge` from the near side; `forward` says the
    /// hinge's first face is on the near side (then the child turns by `-angle` about u -> v).
    pub(crate) fn new(pattern: &Pattern, hinge: usize, forward: bool) -> Self {
        let h = &pattern.hinges()[hinge];
        let (u, v) = (
            pattern.vertices()[h.axis_vertices[0]],
            pattern.vertices()[h.axis_vertices[1]],
        );
        let mut a = (v - u).normalize();
        if forward {
            a = -a;
        }
        let acp = a.cross(&u);
        let w = a * a.dot(&u) - u;
        Joint {
            a: [a.x, a.y, a.z],
            aa: [a.x * a.x, a.x * a.y, a.x * a.z, a.y * a.y, a.y * a.z, a.z * a.z],
            a_cross_p: [acp.x, acp.y, acp.z],
            w: [w.x, w.y, w.z],
        }
    }
}

/// `a * b + c`, fused where the CPU has FMA.
#[inline(always)]
fn madd<const FMA: bool>(a: f64, b: f64, c: f64) -> f64 {
    if FMA {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

/// `world_from_child` from `world_from_parent` and the hinge angle's sine and cosine.
#[inline(always)]
pub(crate) fn place<const FMA: bool>(j: &Joint, p: &Pose, s: f64, c: f64) -> Pose {
    let d = 1.0 - c;
    let [ax, ay, az] = j.a;
    let [xx, xy, xz, yy, yz, zz] = j.aa;
    let (sx, sy, sz) = (s * ax, s * ay, s * az);
    let l = [
        madd::<FMA>(d, xx, c),
        madd::<FMA>(d, xy, -sz),
        madd::<FMA>(d, xz, sy),
        madd::<FMA>(d, xy, sz),
        madd::<FMA>(d, yy, c),
        madd::<FMA>(d, yz, -sx),
        madd::<FMA>(d, xz, -sy),
        madd::<FMA>(d, yz, sx),
        madd::<FMA>(d, zz, c),
    ];
    let u = [
        -madd::<FMA>(s, j.a_cross_p[0], d * j.w[0]),
        -madd::<FMA>(s, j.a_cross_p[1], d * j.w[1]),
        -madd::<FMA>(s, j.a_cross_p[2], d * j.w[2]),
    ];
    let mut out = [0.0; 12];
    for i in 0..3 {
        let (p0, p1, p2) = (p[3 * i], p[3 * i + 1], p[3 * i + 2]);
        for k in 0..3 {
            out[3 * i + k] = madd::<FMA>(p0, l[k], madd::<FMA>(p1, l[3 + k], p2 * l[6 + k]));
        }
        out[9 + i] = madd::<FMA>(p0, u[0], madd::<FMA>(p1, u[1], madd::<FMA>(p2, u[2], p[9 + i])));
    }
    out
}

/// A point moved by a pose.
#[inline(always)]
pub(crate) fn apply<const FMA: bool>(p: &Pose, v: &Vec3) -> [f64; 3] {
    let mut q = [0.0; 3];
    for (i, qi) in q.iter_mut().enumerate() {
        *qi = madd::<FMA>(
            p[3 * i],
            v.x,
            madd::<FMA>(p[3 * i + 1], v.y, madd::<FMA>(p[3 * i + 2], v.z, p[9 + i])),
        );
    }
    q
}

/// The pose as a [`Rigid`].
pub(crate) fn to_rigid(p: &Pose) -> Rigid {
    Rigid {
        rotation: crate::math::Mat3::new(p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8]),
        translation: Vec3::new(p[9], p[10], p[11]),
    }
}

/// `(sin, cos)` of every element of `x`; see [`crate::math::sin_cos`], here with fused multiply-adds
/// when available.
#[inline(always)]
pub(crate) fn sin_cos_slice<const FMA: bool>(x: &[f64], sin: &mut [f64], cos: &mut [f64]) {
    for ((&x, s), c) in x.iter().zip(sin.iter_mut()).zip(cos.iter_mut()) {
        (*s, *c) = crate::math::sin_cos_with(x, madd::<FMA>);
    }
}

/// Whether this CPU runs the AVX2 + FMA build of the kernels.
#[inline]
pub(crate) fn has_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}
