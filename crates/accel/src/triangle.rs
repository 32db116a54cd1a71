//! The watertight ray–triangle test of Woop, Benthin and Wald, "Watertight Ray/Triangle
//! Intersection", *Journal of Computer Graphics Techniques* 2(1), 2013.
//!
//! The ray is transformed so that it starts at the origin and points along `+z` (a
//! translation, an axis permutation that makes the largest direction component `z`, and a
//! shear). The triangle is projected the same way and the three 2-D edge functions `U, V, W`
//! of the origin decide containment. Because an edge shared by two triangles yields exactly
//! negated edge functions in the two triangles, a ray can never slip through between them.
//! Edge functions that come out exactly zero in `f32` are recomputed in `f64`, as pbrt-v4 does,
//! so that hits on edges and vertices are classified consistently.
use pathtracer_math::{Ray, Vec3};

/// Per-ray constants of the watertight test (the permutation and the shear).
#[derive(Clone, Copy, Debug)]
pub(crate) struct WatertightRay {
    /// The origin's coordinates on the axes `kx`, `ky`, `kz` (permuted once per ray, so the
    /// tests index only the vertices by the permutation).
    pub(crate) ox: f32,
    pub(crate) oy: f32,
    pub(crate) oz: f32,
    pub(crate) kx: usize,
    pub(crate) ky: usize,
    pub(crate) kz: usize,
    pub(crate) sx: f32,
    pub(crate) sy: f32,
    pub(crate) sz: f32,
}

impl WatertightRay {
    /// Precomputes the transform for `ray`. Returns `None` for a zero or non-finite direction.
    #[inline]
    pub(crate) fn new(ray: &Ray) -> Option<Self> {
        let d = ray.d.to_array();
        // Finite origin and direction, direction not zero: one branch on the magnitudes' bits
        // (a float is finite when its exponent is not all ones; ±0 has no other bits).
        let mag = |x: f32| x.to_bits() & 0x7fff_ffff;
        let o = ray.o.to_array();
        let largest = mag(d[0]).max(mag(d[1])).max(mag(d[2])).max(mag(o[0])).max(mag(o[1])).max(mag(o[2]));
        let dir_bits = mag(d[0]) | mag(d[1]) | mag(d[2]);
        if largest >= 0x7f80_0000 || dir_bits == 0 {
            return None;
        }
        let ad = ray.d.abs();
        let kz = if ad.x >= ad.y && ad.x >= ad.z {
            0
        } else if ad.y >= ad.z {
            1
        } else {
            2
        };
        let mut kx = (kz + 1) % 3;
        let mut ky = (kx + 1) % 3;
        // Keep the winding of the projected triangle (only matters for culling, which we don't
        // do, but it keeps the sign of `det` meaningful: positive for counter-clockwise).
        if d[kz] < 0.0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        let sz = 1.0 / d[kz];
        Some(Self { ox: o[kx], oy: o[ky], oz: o[kz], kx, ky, kz, sx: d[kx] * sz, sy: d[ky] * sz, sz })
    }

    /// The test itself: `(t, u, v)` with `t_min < t < t_max`, `u`/`v` the barycentrics of
    /// `v1`/`v2`. The triangle must not be degenerate (that is checked by the callers).
    #[inline(always)]
    pub(crate) fn intersect(&self, tri: &[Vec3; 3], t_min: f32, t_max: f32) -> Option<(f32, f32, f32)> {
        self.intersect_verts(tri[0].as_ref(), tri[1].as_ref(), tri[2].as_ref(), t_min, t_max)
    }

    /// [`WatertightRay::intersect`] on vertices given as arrays (the BVH's packed storage).
    #[inline(always)]
    pub(crate) fn intersect_verts(
        &self,
        p0: &[f32; 3],
        p1: &[f32; 3],
        p2: &[f32; 3],
        t_min: f32,
        t_max: f32,
    ) -> Option<(f32, f32, f32)> {
        let (kx, ky, kz) = (self.kx, self.ky, self.kz);
        let (ox, oy, oz) = (self.ox, self.oy, self.oz);
        // Components are read straight from memory by (per-ray) index; indexing a local array
        // or a `Vec3` by a runtime index would go through the stack or a branch.
        // Vertices relative to the ray origin, then sheared into ray space.
        let (az, bz, cz) = (p0[kz] - oz, p1[kz] - oz, p2[kz] - oz);
        let ax = (p0[kx] - ox) - self.sx * az;
        let ay = (p0[ky] - oy) - self.sy * az;
        let bx = (p1[kx] - ox) - self.sx * bz;
        let by = (p1[ky] - oy) - self.sy * bz;
        let cx = (p2[kx] - ox) - self.sx * cz;
        let cy = (p2[ky] - oy) - self.sy * cz;
        // Scaled barycentrics: U for v0 (edge v1→v2), V for v1, W for v2.
        let mut eu = cx * by - cy * bx;
        let mut ev = ax * cy - ay * cx;
        let mut ew = bx * ay - by * ax;
        if (eu == 0.0) | (ev == 0.0) | (ew == 0.0) {
            let (ax, ay, bx, by, cx, cy) =
                (f64::from(ax), f64::from(ay), f64::from(bx), f64::from(by), f64::from(cx), f64::from(cy));
            eu = (cx * by - cy * bx) as f32;
            ev = (ax * cy - ay * cx) as f32;
            ew = (bx * ay - by * ax) as f32;
        }
        // Both faces: reject only when the signs are mixed. (Non-short-circuit `|`/`&`: one
        // branch instead of several hard-to-predict ones.)
        let any_neg = (eu < 0.0) | (ev < 0.0) | (ew < 0.0);
        let any_pos = (eu > 0.0) | (ev > 0.0) | (ew > 0.0);
        if any_neg & any_pos {
            return None;
        }
        let det = eu + ev + ew;
        if det == 0.0 {
            return None; // edge-on (ray parallel to the plane) or degenerate projection
        }
        let t_scaled = eu * (self.sz * az) + ev * (self.sz * bz) + ew * (self.sz * cz);
        let inv_det = 1.0 / det;
        let t = t_scaled * inv_det;
        // Written so that a NaN `t` is rejected.
        if t > t_min && t < t_max { Some((t, ev * inv_det, ew * inv_det)) } else { None }
    }
}

/// Whether the triangle has zero area in `f32`: `(v1 − v0) × (v2 − v0) == 0`.
#[inline]
pub(crate) fn is_degenerate(v0: Vec3, v1: Vec3, v2: Vec3) -> bool {
    (v1 - v0).cross(v2 - v0) == Vec3::ZERO
}

/// Intersects `ray` with the triangle `(v0, v1, v2)` using the watertight test of Woop, Benthin
/// and Wald (JCGT 2013).
///
/// Returns `(t, u, v)` with `ray.t_min < t < ray.t_max` and the hit point
/// `p = (1 − u − v)·v0 + u·v1 + v·v2` (`u`, `v` are the barycentrics of `v1`, `v2`).
///
/// - Both faces are hit (no back-face culling).
/// - Points on edges and vertices count as inside, so a ray through an edge shared by two
///   triangles hits at least one of them (watertightness).
/// - Degenerate triangles (see [`Shape::is_valid`](crate::Shape::is_valid)) and rays parallel
///   to the triangle's plane never hit; nor does a ray with a zero or non-finite direction.
/// - There is no self-intersection epsilon: a ray that starts on the triangle may report a hit
///   at a tiny `t` (of the order of the rounding error of the vertex coordinates) when
///   `t_min = 0`. Callers that spawn rays from surfaces should offset the origin or raise
///   `t_min`.
///
/// ```
/// use pathtracer_accel::intersect_triangle;
/// use pathtracer_math::{Ray, Vec3};
/// let ray = Ray::new(Vec3::new(0.25, 0.25, -1.0), Vec3::Z);
/// let (t, u, v) = intersect_triangle(&ray, Vec3::ZERO, Vec3::X, Vec3::Y).unwrap();
/// assert_eq!((t, u, v), (1.0, 0.25, 0.25));
/// ```
#[must_use]
pub fn intersect_triangle(ray: &Ray, v0: Vec3, v1: Vec3, v2: Vec3) -> Option<(f32, f32, f32)> {
    if is_degenerate(v0, v1, v2) {
        return None;
    }
    WatertightRay::new(ray)?.intersect(&[v0, v1, v2], ray.t_min, ray.t_max)
}
