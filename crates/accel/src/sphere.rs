//! Ray–sphere intersection.
use pathtracer_math::{Ray, Vec3};

/// Intersects `ray` with the sphere `|p − center| = radius` and returns the nearest `t` in
/// `(ray.t_min, ray.t_max)`: the near root if it lies past `t_min`, else the far root (so a ray
/// starting inside the sphere hits the far side). Returns `None` for a radius that is not
/// positive, or a zero or non-finite direction.
///
/// The quadratic `a t² + 2b' t + c = 0` (`a = d·d`, `b' = f·d`, `c = f·f − r²`, `f = o − center`)
/// is solved in the numerically robust form of pbrt-v4 and *Ray Tracing Gems* ch. 7
/// (Haines et al., "Precision Improvements for Ray/Sphere Intersection"): the discriminant is
/// computed as `a·(r² − |f − (b'/a)·d|²)`, which avoids the cancellation of `b'² − a c` when the
/// sphere is small compared with its distance, and the roots as `c/q` and `q/a` with
/// `q = −(b' + sign(b')·√Δ)`, which avoids the cancellation of `−b' ± √Δ`.
///
/// ```
/// use pathtracer_accel::intersect_sphere;
/// use pathtracer_math::{Ray, Vec3};
/// let ray = Ray::new(Vec3::new(0.0, 0.0, -5.0), Vec3::Z);
/// assert_eq!(intersect_sphere(&ray, Vec3::ZERO, 1.0), Some(4.0));
/// ```
#[must_use]
pub fn intersect_sphere(ray: &Ray, center: Vec3, radius: f32) -> Option<f32> {
    // Also rejects NaN.
    if !(radius.is_finite() && radius > 0.0) {
        return None;
    }
    let d = ray.d;
    let f = ray.o - center;
    let a = d.length_squared();
    if !(a.is_finite() && a > 0.0) {
        return None;
    }
    let b = f.dot(d); // half of the usual `b`
    let c = f.length_squared() - radius * radius;
    // Perpendicular offset of the centre from the ray line.
    let perp = f - (b / a) * d;
    let disc = a * (radius * radius - perp.length_squared());
    if disc.is_nan() || disc < 0.0 {
        return None;
    }
    let q = -(b + disc.sqrt().copysign(b));
    let (mut t0, mut t1) = (c / q, q / a);
    if t0 > t1 {
        std::mem::swap(&mut t0, &mut t1);
    }
    // NaN roots (q = 0: origin on the sphere with a tangent direction) fail every comparison.
    if t0 > ray.t_min {
        (t0 < ray.t_max).then_some(t0)
    } else if t1 > ray.t_min && t1 < ray.t_max {
        Some(t1)
    } else {
        None
    }
}
