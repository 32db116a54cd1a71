//! The robust ray–sphere test.
mod common;

use common::{rand_dir, rand_vec};
use pathtracer_accel::intersect_sphere;
use pathtracer_math::{DVec3, Pcg32, Ray, Vec3};
use proptest::prelude::*;

#[test]
fn from_outside_the_near_root() {
    let c = Vec3::ZERO;
    assert_eq!(intersect_sphere(&Ray::new(Vec3::new(0.0, 0.0, -5.0), Vec3::Z), c, 1.0), Some(4.0));
    // Non-unit direction: t is in units of |d|.
    assert_eq!(intersect_sphere(&Ray::new(Vec3::new(0.0, 0.0, -5.0), 2.0 * Vec3::Z), c, 1.0), Some(2.0));
    // Off-centre: enters at z = −√(1 − 0.6²) = −0.8.
    let t = intersect_sphere(&Ray::new(Vec3::new(0.6, 0.0, -5.0), Vec3::Z), c, 1.0).unwrap();
    assert!((t - 4.2).abs() < 1e-6, "{t}");
    // Translated sphere, diagonal ray.
    let d = Vec3::ONE.normalize();
    let t = intersect_sphere(&Ray::new(Vec3::splat(-3.0), d), Vec3::splat(2.0), 0.5).unwrap();
    assert!((t - (5.0 * 3f32.sqrt() - 0.5)).abs() < 1e-5, "{t}");
}

#[test]
fn the_far_root_when_the_near_one_is_excluded() {
    let o = Vec3::new(0.0, 0.0, -5.0);
    // Starting inside: the far side.
    assert_eq!(intersect_sphere(&Ray::new(Vec3::ZERO, Vec3::Z), Vec3::ZERO, 1.0), Some(1.0));
    assert_eq!(intersect_sphere(&Ray::new(Vec3::new(0.0, 0.0, 0.5), Vec3::NEG_Z), Vec3::ZERO, 1.0), Some(1.5));
    // t_min between the roots.
    assert_eq!(intersect_sphere(&Ray::with_interval(o, Vec3::Z, 4.0, 10.0), Vec3::ZERO, 1.0), Some(6.0));
    assert_eq!(intersect_sphere(&Ray::with_interval(o, Vec3::Z, 5.0, 10.0), Vec3::ZERO, 1.0), Some(6.0));
    // Interval bounds are exclusive.
    assert_eq!(intersect_sphere(&Ray::with_interval(o, Vec3::Z, 0.0, 4.0), Vec3::ZERO, 1.0), None);
    assert_eq!(intersect_sphere(&Ray::with_interval(o, Vec3::Z, 4.0, 6.0), Vec3::ZERO, 1.0), None);
    assert_eq!(intersect_sphere(&Ray::with_interval(o, Vec3::Z, 6.0, 10.0), Vec3::ZERO, 1.0), None);
}

#[test]
fn misses_behind_beside_and_invalid() {
    let c = Vec3::ZERO;
    assert_eq!(intersect_sphere(&Ray::new(Vec3::new(0.0, 0.0, 5.0), Vec3::Z), c, 1.0), None, "behind");
    assert_eq!(intersect_sphere(&Ray::new(Vec3::new(0.0, 0.0, 1.0), Vec3::Z), c, 1.0), None, "on it, leaving");
    assert_eq!(intersect_sphere(&Ray::new(Vec3::new(1.5, 0.0, -5.0), Vec3::Z), c, 1.0), None, "beside");
    let ray = Ray::new(Vec3::new(0.0, 0.0, -5.0), Vec3::Z);
    for r in [0.0, -1.0, f32::NAN, f32::INFINITY] {
        assert_eq!(intersect_sphere(&ray, c, r), None, "radius {r}");
    }
    assert_eq!(intersect_sphere(&Ray::new(Vec3::new(0.0, 0.0, -5.0), Vec3::ZERO), c, 1.0), None);
    assert_eq!(intersect_sphere(&Ray::new(Vec3::new(0.0, 0.0, -5.0), Vec3::splat(f32::NAN)), c, 1.0), None);
}

#[test]
fn tangent_ish_rays() {
    let c = Vec3::ZERO;
    for eps in [1e-2f32, 1e-3, 1e-4] {
        let inside = intersect_sphere(&Ray::new(Vec3::new(1.0 - eps, 0.0, -5.0), Vec3::Z), c, 1.0);
        let t = inside.expect("just inside the silhouette hits");
        let expect = 5.0 - (1.0 - (1.0 - eps) * (1.0 - eps)).sqrt();
        assert!((t - expect).abs() < 2e-3, "{t} vs {expect}");
        assert_eq!(intersect_sphere(&Ray::new(Vec3::new(1.0 + eps, 0.0, -5.0), Vec3::Z), c, 1.0), None);
    }
}

/// Radius 1 at distance 1e4: the near-root relative error stays below 1e-5 (a textbook
/// `b² − 4ac` loses most digits here).
#[test]
fn small_far_spheres_are_precise() {
    let mut rng = Pcg32::new(3, 8);
    let mut worst = 0.0f64;
    for _ in 0..10_000 {
        let dir = rand_dir(&mut rng);
        let center = 1.0e4 * dir;
        // Aim at a random point of the disc of radius 0.9 facing the origin.
        let (a, b) = (dir.any_orthonormal_pair().0, dir.any_orthonormal_pair().1);
        let (s, t) = (rng.next_f32() * 2.0 - 1.0, rng.next_f32() * 2.0 - 1.0);
        let offset = 0.9 * (s * a + t * b) / (1.0f32).max((s * s + t * t).sqrt());
        let ray = Ray::new(Vec3::ZERO, (center + offset).normalize());
        let got = f64::from(intersect_sphere(&ray, center, 1.0).expect("hit"));
        // Reference in f64 for the same f32 inputs.
        let (o, d, c) = (DVec3::ZERO, ray.d.as_dvec3(), center.as_dvec3());
        let f = o - c;
        let b = f.dot(d) / d.dot(d);
        let perp = f - b * d;
        let disc = (1.0 - perp.length_squared()) / d.dot(d);
        let want = -b - disc.sqrt();
        worst = worst.max((got - want).abs() / want);
    }
    assert!(worst < 1e-5, "relative error {worst}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// The reported point lies on the sphere, and rays from inside always hit.
    #[test]
    fn hit_points_lie_on_the_sphere(
        c in prop::array::uniform3(-100.0f32..100.0),
        r in 0.01f32..50.0,
        o in prop::array::uniform3(-1.0f32..1.0),
        seed in any::<u64>(),
    ) {
        let c = Vec3::from_array(c);
        let mut rng = Pcg32::new(seed, 0);
        let o_in = c + 0.99 * r * Vec3::from_array(o) / 3f32.sqrt();
        let d = rand_dir(&mut rng);
        let t = intersect_sphere(&Ray::new(o_in, d), c, r);
        prop_assert!(t.is_some(), "from inside");
        let p = o_in + t.unwrap() * d;
        prop_assert!(((p - c).length() - r).abs() <= 1e-4 * (r + c.abs().max_element()));
        // From outside, aimed at the centre.
        let o_out = c + (r * 3.0 + 1.0) * (rand_vec(&mut rng) - 0.5).normalize_or(Vec3::X);
        let t = intersect_sphere(&Ray::new(o_out, c - o_out), c, r).expect("aimed at the centre");
        let p = o_out + t * (c - o_out);
        prop_assert!(((p - c).length() - r).abs() <= 1e-4 * (r + c.abs().max_element()));
    }
}
