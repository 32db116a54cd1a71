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
#[inline]
pub fn intersect_sphere(ray: &Ray, center: Vec3, radius: f32) -> Option<f32> {
    intersect_sphere_in(ray, ray.t_max, center, radius)
}

/// [`intersect_sphere`] for the interval `(ray.t_min, t_max)`: the form the BVH's leaves call,
/// inlined there (as a call, its centre went through memory and the loads of it waited on the
/// stores).
///
/// Many rays that reach a sphere's leaf miss the sphere, and one that misses by far more than
/// rounding is turned away before the robust discriminant's division: see
/// [`surely_misses`]. That changes no result, only the work.
#[must_use]
#[inline(always)]
pub(crate) fn intersect_sphere_in(ray: &Ray, t_max: f32, center: Vec3, radius: f32) -> Option<f32> {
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
    let f2 = f.length_squared();
    let r2 = radius * radius;
    let c = f2 - r2;
    if surely_misses(a, b, c, f2, r2) {
        return None;
    }
    let disc = robust_discriminant(d, f, a, b, r2);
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
        (t0 < t_max).then_some(t0)
    } else if t1 > ray.t_min && t1 < t_max {
        Some(t1)
    } else {
        None
    }
}

/// The discriminant `a·(r² − |perp|²)`, `perp = f − (b'/a)·d` the centre's offset from the
/// ray's line (see [`intersect_sphere`]).
#[inline(always)]
fn robust_discriminant(d: Vec3, f: Vec3, a: f32, b: f32, r2: f32) -> f32 {
    let perp = f - (b / a) * d;
    a * (r2 - perp.length_squared())
}

/// Whether the line misses the sphere by so much that the robust discriminant of
/// [`intersect_sphere`] is certainly negative: the textbook discriminant `b'² − a·c` (no
/// division) below `−10⁻⁴·(b'² + a·(|f|² + r²))`. Both discriminants approximate the same
/// exact value `b'² − a·c`, each within some tens of ulps of that scale (`b'² ≤ a·|f|²`, and the
/// robust form's `|perp|² ≤ |f|²`): 10⁻⁴ is more than a thousand times their rounding, so a
/// line turned away here is turned away by the robust form too. Overflow makes the bound
/// infinite and the test false.
#[inline(always)]
fn surely_misses(a: f32, b: f32, c: f32, f2: f32, r2: f32) -> bool {
    let b2 = b * b;
    b2 - a * c < -1.0e-4 * (b2 + a * (f2 + r2))
}

#[cfg(test)]
mod tests {
    use super::*;
    use pathtracer_math::Pcg32;

    /// Lines that pass a sphere within a small fraction of its radius of its silhouette, inside
    /// and outside, at distances up to 10⁶ radii and radii from 10⁻³ to 10³, where the textbook
    /// discriminant has lost all its digits: wherever the early test turns a line away, the
    /// robust discriminant is negative (so no result changes), and it does turn away the
    /// lines that miss by more than ten times its margin.
    #[test]
    fn the_early_miss_test_never_turns_away_a_hit() {
        let mut rng = Pcg32::new(11, 4);
        let (mut turned_away, mut clear_misses) = (0u32, 0u32);
        for i in 0..200_000 {
            let radius = 10f32.powf(rng.next_f32() * 6.0 - 3.0);
            let dist = radius * 10f32.powf(rng.next_f32() * 6.0);
            let center = Vec3::new(rng.next_f32() - 0.5, rng.next_f32() - 0.5, rng.next_f32() - 0.5) * 10.0 * radius;
            let axis = Vec3::new(rng.next_f32() - 0.5, rng.next_f32() - 0.5, rng.next_f32() - 0.5).normalize();
            let (s, _) = axis.any_orthonormal_pair();
            // The line's closest approach to the centre, relative to the radius: near the
            // silhouette (1 ± 10⁻⁷…10⁻¹) for half the lines, anywhere in [0, 3) for the others.
            let rel = if i % 2 == 0 {
                rng.next_f32() * 3.0
            } else {
                let e = 10f32.powf(-7.0 + 6.0 * rng.next_f32());
                if rng.next_f32() < 0.5 { 1.0 - e } else { 1.0 + e }
            };
            let o = center - dist * axis + rel * radius * s;
            let d = axis * (0.5 + rng.next_f32());
            let f = o - center;
            let (a, b, f2, r2) = (d.length_squared(), f.dot(d), f.length_squared(), radius * radius);
            let disc = robust_discriminant(d, f, a, b, r2);
            if surely_misses(a, b, f2 - r2, f2, r2) {
                turned_away += 1;
                assert!(
                    disc.is_nan() || disc < 0.0,
                    "a hit turned away: radius {radius}, distance {dist}, closest approach {rel}, disc {disc}"
                );
            }
            // A miss by more than ten times the early test's margin (which grows with the
            // distance, as the textbook form's rounding does) must be turned away.
            if disc < -1.0e-3 * a * (f2 + r2) {
                clear_misses += 1;
                assert!(
                    surely_misses(a, b, f2 - r2, f2, r2),
                    "a clear miss let through: radius {radius}, distance {dist}, closest approach {rel}"
                );
            }
        }
        assert!(
            clear_misses > 15_000 && turned_away >= clear_misses,
            "{turned_away} turned away, {clear_misses} clear misses"
        );
    }
}
