//! The primitives the accelerator stores.
use pathtracer_math::{Bounds3, Ray, Vec3};

/// A geometric primitive.
///
/// Both kinds live in the same [`Bvh`](crate::Bvh). A primitive that can never be hit is
/// *invalid* (see [`Shape::is_valid`]): degenerate (zero-area) triangles, spheres with a
/// radius that is not positive, and anything with a non-finite coordinate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// A triangle `[v0, v1, v2]`; both faces are hittable (no back-face culling).
    Triangle([Vec3; 3]),
    /// A sphere.
    Sphere {
        /// Centre.
        center: Vec3,
        /// Radius (must be `> 0` to be hittable).
        radius: f32,
    },
}

impl Shape {
    /// A conservative bounding box.
    ///
    /// Triangles get the exact box of their vertices. Spheres get `center ± radius`, padded by
    /// a few ulps so that rounding in [`intersect_sphere`](crate::intersect_sphere) never reports a
    /// hit outside the box. Invalid shapes may return a box containing `NaN`/`∞`.
    #[must_use]
    pub fn bounds(&self) -> Bounds3 {
        match *self {
            Shape::Triangle([a, b, c]) => {
                let mut bb = Bounds3::from_points(a, b);
                bb.grow(c);
                bb
            }
            Shape::Sphere { center, radius } => {
                let pad = 8.0 * f32::EPSILON * (radius.abs() + center.abs().max_element());
                let r = Vec3::splat(radius.abs() + pad);
                Bounds3 { min: center - r, max: center + r }
            }
        }
    }

    /// The point used to sort the primitive while building: the centre of its bounds.
    #[inline]
    #[must_use]
    pub fn centroid(&self) -> Vec3 {
        match *self {
            Shape::Triangle(_) => self.bounds().centroid(),
            Shape::Sphere { center, .. } => center,
        }
    }

    /// Whether the shape can be hit at all: finite coordinates, and a triangle whose edge cross
    /// product `(v1 − v0) × (v2 − v0)` (in `f32`) is not the zero vector, or a sphere with
    /// `radius > 0`. The [`Bvh`](crate::Bvh) leaves invalid shapes out.
    #[must_use]
    pub fn is_valid(&self) -> bool {
        match *self {
            Shape::Triangle([a, b, c]) => all_finite(&[a, b, c]) && !crate::triangle::is_degenerate(a, b, c),
            Shape::Sphere { center, radius } => center.is_finite() && radius.is_finite() && radius > 0.0,
        }
    }

    /// Intersects the ray with this shape: `(t, u, v)` with `t` in `(ray.t_min, ray.t_max)`;
    /// `(u, v)` are the barycentrics of `v1` and `v2` for a triangle and `(0, 0)` for a sphere.
    #[must_use]
    pub fn intersect(&self, ray: &Ray) -> Option<(f32, f32, f32)> {
        match *self {
            Shape::Triangle([a, b, c]) => crate::intersect_triangle(ray, a, b, c),
            Shape::Sphere { center, radius } => crate::intersect_sphere(ray, center, radius).map(|t| (t, 0.0, 0.0)),
        }
    }
}

/// Whether every coordinate of `points` is finite, in one pass without branches: `x · 0` is
/// `±0` for a finite `x` and `NaN` for an infinite or `NaN` one, so the sum of those products
/// is zero exactly when all are finite (`Vec3::is_finite` tests each coordinate in turn).
#[inline]
pub(crate) fn all_finite(points: &[Vec3]) -> bool {
    let z = points.iter().fold(Vec3::ZERO, |acc, &p| acc + p * 0.0);
    z.x + z.y + z.z == 0.0
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `all_finite` agrees with testing every coordinate, for every position of a special value.
    #[test]
    fn all_finite_matches_the_coordinate_test() {
        let specials = [f32::INFINITY, f32::NEG_INFINITY, f32::NAN, f32::MAX, -0.0, 1e-45];
        for &x in &specials {
            for k in 0..9 {
                let mut c = [1.5f32; 9];
                c[k] = x;
                let pts = [Vec3::new(c[0], c[1], c[2]), Vec3::new(c[3], c[4], c[5]), Vec3::new(c[6], c[7], c[8])];
                assert_eq!(all_finite(&pts), pts.iter().all(|p| p.is_finite()), "{x} at {k}");
            }
        }
        assert!(all_finite(&[Vec3::splat(f32::MAX), Vec3::splat(-f32::MAX)]));
    }
}
