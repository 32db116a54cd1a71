//! The watertight ray–triangle test.
mod common;

use common::{closed_blob, grid, rand_dir, rand_vec};
use pathtracer_accel::{BruteForce, BuildOptions, Bvh, Shape, intersect_triangle};
use pathtracer_math::{Pcg32, Ray, Vec3};
use proptest::prelude::*;

const V0: Vec3 = Vec3::ZERO;
const V1: Vec3 = Vec3::X;
const V2: Vec3 = Vec3::Y;

fn close(a: f32, b: f32, tol: f32) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn hand_computed_hits() {
    // Unit right triangle in z = 0, ray along +z.
    let ray = Ray::new(Vec3::new(0.25, 0.5, -2.0), Vec3::Z);
    assert_eq!(intersect_triangle(&ray, V0, V1, V2), Some((2.0, 0.25, 0.5)));
    // Same from the back (both faces are hittable), non-unit direction: t scales.
    let ray = Ray::new(Vec3::new(0.25, 0.5, 3.0), Vec3::new(0.0, 0.0, -2.0));
    assert_eq!(intersect_triangle(&ray, V0, V1, V2), Some((1.5, 0.25, 0.5)));
    // The plane x + y/2 + z/3 = 1 hit from the origin along (1, 1, 1): t = 6/11, and the hit
    // point (6/11)(1, 1, 1) = (6/11)·v0 + (3/11)·v1 + (2/11)·v2.
    let (a, b, c) = (Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, 2.0, 0.0), Vec3::new(0.0, 0.0, 3.0));
    let (t, u, v) = intersect_triangle(&Ray::new(Vec3::ZERO, Vec3::ONE), a, b, c).unwrap();
    assert!(close(t, 6.0 / 11.0, 1e-6) && close(u, 3.0 / 11.0, 1e-6) && close(v, 2.0 / 11.0, 1e-6), "{t} {u} {v}");
    // Vertex order changes which barycentric is which.
    let (t2, u2, v2) = intersect_triangle(&Ray::new(Vec3::ZERO, Vec3::ONE), b, c, a).unwrap();
    assert!(close(t2, t, 1e-6) && close(u2, 2.0 / 11.0, 1e-6) && close(v2, 6.0 / 11.0, 1e-6));
}

#[test]
fn edges_and_vertices_count_as_inside() {
    let down = |x: f32, y: f32| Ray::new(Vec3::new(x, y, 1.0), Vec3::NEG_Z);
    // Edge v1–v2 (u + v = 1), edge v0–v1 (v = 0), edge v0–v2 (u = 0).
    assert_eq!(intersect_triangle(&down(0.5, 0.5), V0, V1, V2), Some((1.0, 0.5, 0.5)));
    assert_eq!(intersect_triangle(&down(0.5, 0.0), V0, V1, V2), Some((1.0, 0.5, 0.0)));
    assert_eq!(intersect_triangle(&down(0.0, 0.5), V0, V1, V2), Some((1.0, 0.0, 0.5)));
    // The three vertices.
    assert_eq!(intersect_triangle(&down(0.0, 0.0), V0, V1, V2), Some((1.0, 0.0, 0.0)));
    assert_eq!(intersect_triangle(&down(1.0, 0.0), V0, V1, V2), Some((1.0, 1.0, 0.0)));
    assert_eq!(intersect_triangle(&down(0.0, 1.0), V0, V1, V2), Some((1.0, 0.0, 1.0)));
    // Just outside.
    assert_eq!(intersect_triangle(&down(0.5, 0.500_001), V0, V1, V2), None);
    assert_eq!(intersect_triangle(&down(-1e-7, 0.5), V0, V1, V2), None);
    assert_eq!(intersect_triangle(&down(1.0, -1e-7), V0, V1, V2), None);
}

#[test]
fn parallel_rays_miss() {
    // In the plane, through the interior.
    assert_eq!(intersect_triangle(&Ray::new(Vec3::new(-1.0, 0.25, 0.0), Vec3::X), V0, V1, V2), None);
    // Above the plane.
    assert_eq!(intersect_triangle(&Ray::new(Vec3::new(-1.0, 0.25, 0.5), Vec3::X), V0, V1, V2), None);
    // A tilted triangle and a ray parallel to it.
    let (a, b, c) = (Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 1.0), Vec3::new(0.0, 1.0, 0.0));
    assert_eq!(intersect_triangle(&Ray::new(Vec3::new(-1.0, 0.3, -0.5), Vec3::new(1.0, 0.0, 1.0)), a, b, c), None);
}

#[test]
fn degenerate_triangles_never_hit() {
    let p = Vec3::new(0.3, 0.3, 0.0);
    let cases = [
        [p, p, p],
        [V0, V0, V1],
        [V0, V1, V1],
        [V0, Vec3::ONE, Vec3::splat(2.0)], // collinear
        [Vec3::X, Vec3::ZERO, Vec3::splat(0.5) * Vec3::X],
    ];
    let mut rng = Pcg32::new(5, 5);
    for [a, b, c] in cases {
        for _ in 0..2000 {
            let target = a + rng.next_f32() * (b - a) + rng.next_f32() * (c - a);
            let o = target + 3.0 * rand_dir(&mut rng);
            assert_eq!(intersect_triangle(&Ray::new(o, target - o), a, b, c), None);
        }
        assert!(!Shape::Triangle([a, b, c]).is_valid());
    }
}

#[test]
fn zero_or_nan_direction_misses() {
    let o = Vec3::new(0.25, 0.25, -1.0);
    assert_eq!(intersect_triangle(&Ray::new(o, Vec3::ZERO), V0, V1, V2), None);
    assert_eq!(intersect_triangle(&Ray::new(o, Vec3::new(0.0, 0.0, f32::NAN)), V0, V1, V2), None);
    assert_eq!(intersect_triangle(&Ray::new(o, Vec3::new(-0.0, 0.0, -0.0)), V0, V1, V2), None);
    assert_eq!(intersect_triangle(&Ray::new(o, Vec3::new(0.0, 0.0, f32::INFINITY)), V0, V1, V2), None);
    assert_eq!(intersect_triangle(&Ray::new(o, Vec3::new(0.0, f32::NEG_INFINITY, 1.0)), V0, V1, V2), None);
    // A non-finite origin never hits either; a huge finite one still does.
    let d = Vec3::Z;
    assert_eq!(intersect_triangle(&Ray::new(Vec3::new(f32::NAN, 0.25, -1.0), d), V0, V1, V2), None);
    assert_eq!(intersect_triangle(&Ray::new(Vec3::new(0.25, f32::INFINITY, -1.0), d), V0, V1, V2), None);
    assert!(intersect_triangle(&Ray::new(Vec3::new(0.25, 0.25, -f32::MAX / 2.0), d), V0, V1, V2).is_some());
}

#[test]
fn interval_is_open_on_both_ends() {
    let o = Vec3::new(0.25, 0.25, -2.0);
    let hit = |t_min, t_max| intersect_triangle(&Ray::with_interval(o, Vec3::Z, t_min, t_max), V0, V1, V2);
    assert!(hit(0.0, f32::INFINITY).is_some());
    assert!(hit(0.0, 2.0).is_none(), "t_max is exclusive");
    assert!(hit(0.0, 2.000_001).is_some());
    assert!(hit(2.0, 10.0).is_none(), "t_min is exclusive");
    assert!(hit(1.999_999, 10.0).is_some());
    assert!(hit(3.0, 10.0).is_none());
    // Behind the origin.
    assert!(intersect_triangle(&Ray::new(Vec3::new(0.25, 0.25, 1.0), Vec3::Z), V0, V1, V2).is_none());
}

#[test]
fn rays_leaving_the_surface_do_not_hit_it_beyond_rounding() {
    // Documented behaviour: no epsilon, so a hit at a tiny t may happen, never a real one.
    let mut rng = Pcg32::new(9, 9);
    let (a, b, c) = (Vec3::new(0.1, -2.0, 0.7), Vec3::new(3.0, 0.5, -1.0), Vec3::new(-1.0, 2.0, 2.5));
    let n = (b - a).cross(c - a).normalize();
    for _ in 0..10_000 {
        let (mut s, mut t) = (rng.next_f32(), rng.next_f32());
        if s + t > 1.0 {
            (s, t) = (1.0 - s, 1.0 - t);
        }
        let p = a + s * (b - a) + t * (c - a);
        let mut d = rand_dir(&mut rng);
        if d.dot(n).abs() < 0.05 {
            continue;
        }
        if rng.next_u32().is_multiple_of(2) {
            d = -d;
        }
        if let Some((t_hit, _, _)) = intersect_triangle(&Ray::new(p, d), a, b, c) {
            assert!(t_hit < 1e-4, "self-hit at t = {t_hit}");
        }
        // Exactly on an axis-aligned triangle: never beyond rounding either, and never at all
        // when the ray is steep enough that its dominant axis is the normal (then `t` is 0).
        let q = Vec3::new(s * 0.5, t * 0.5, 0.0);
        let hit = intersect_triangle(&Ray::new(q, d), V0, V1, V2);
        assert!(hit.is_none_or(|(t_hit, _, _)| t_hit < 1e-6), "{hit:?}");
        if d.z.abs() > d.x.abs().max(d.y.abs()) {
            assert!(hit.is_none());
        }
    }
}

/// Every ray through a point of a shared interior edge of a bumpy grid hits at least one of
/// the triangles (zero misses); the check also goes through the BVH. The rays are steeper than
/// the surface anywhere, so each crosses the height field exactly once, near its target point
/// (the target is only within rounding of the edge, and a grazing ray could legitimately pass
/// over a ridge).
#[test]
fn watertight_on_shared_edges_of_a_grid() {
    let n = 8;
    let mesh = grid(n, |x, y| 0.7 * (1.3 * x).sin() * (0.9 * y).cos());
    let brute = BruteForce::new(&mesh);
    let bvh = Bvh::build(&mesh, &BuildOptions::default());
    let mut rng = Pcg32::new(21, 2);
    let mut misses = 0;
    for k in 0..20_000 {
        // A random interior edge: shared by the two triangles of a quad (the diagonal), or by
        // two neighbouring quads.
        let q = 2 * ((rng.next_u32() as usize) % (n * n));
        let Shape::Triangle([a, _, c]) = mesh[q] else { unreachable!() };
        let Shape::Triangle([_, b, _]) = mesh[q] else { unreachable!() };
        let (p0, p1) = if k % 2 == 0 || b.x >= 9.99 { (a, c) } else { (b, c) }; // diagonal or right edge
        let target = p0.lerp(p1, rng.next_f32());
        let mut d = rand_dir(&mut rng);
        d = Vec3::new(0.4 * d.x, 0.4 * d.y, if d.z < 0.0 { -1.0 } else { 1.0 });
        let origin = target + 20.0 * d;
        let ray = Ray::new(origin, target - origin);
        let hit = brute.intersect(&ray);
        if hit.is_none() {
            misses += 1;
        }
        assert_eq!(bvh.occluded(&ray), hit.is_some());
        assert_eq!(bvh.intersect(&ray).map(|h| h.t), hit.map(|h| h.t));
    }
    assert_eq!(misses, 0, "rays through shared edges slipped through");
}

/// From inside a closed mesh every ray must hit it: random directions, directions straight at
/// the vertices (the hardest case), and axis-aligned directions.
#[test]
fn closed_mesh_has_no_holes() {
    let mesh = closed_blob(12);
    let brute = BruteForce::new(&mesh);
    let bvh = Bvh::build(&mesh, &BuildOptions::default());
    let mut rng = Pcg32::new(4, 4);
    let mut rays = Vec::new();
    for _ in 0..200 {
        let o = 0.3 * (rand_vec(&mut rng) - 0.5);
        for _ in 0..20 {
            rays.push(Ray::new(o, rand_dir(&mut rng)));
        }
        let Shape::Triangle([v, _, _]) = mesh[(rng.next_u32() as usize) % mesh.len()] else { unreachable!() };
        rays.push(Ray::new(o, v - o));
        for d in [Vec3::X, Vec3::Y, Vec3::Z, Vec3::NEG_X, Vec3::NEG_Y, Vec3::NEG_Z] {
            rays.push(Ray::new(o, d));
        }
    }
    // Rays from the exact centre to every vertex.
    for s in &mesh {
        let Shape::Triangle(v) = s else { unreachable!() };
        rays.extend(v.iter().map(|&v| Ray::new(Vec3::ZERO, v)));
    }
    for ray in &rays {
        assert!(brute.intersect(ray).is_some(), "brute force leaked {ray:?}");
        assert!(bvh.intersect(ray).is_some(), "BVH leaked {ray:?}");
        assert!(bvh.occluded(ray));
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// A ray aimed at an interior point hits, and the hit point from `t` agrees with the one
    /// from the barycentrics.
    #[test]
    fn hit_point_matches_barycentrics(
        v in prop::array::uniform3(prop::array::uniform3(-10.0f32..10.0)),
        s in 0.05f32..0.9, w in 0.05f32..0.9,
        dir in prop::array::uniform3(-1.0f32..1.0),
        dist in 0.5f32..50.0,
    ) {
        let [a, b, c] = v.map(Vec3::from_array);
        let n = (b - a).cross(c - a);
        prop_assume!(n.length() > 1.0); // not too thin
        let (s, w) = if s + w >= 0.95 { (s * 0.45, w * 0.45) } else { (s, w) };
        let d = Vec3::from_array(dir);
        prop_assume!(d.length() > 0.1 && (d.normalize().dot(n.normalize())).abs() > 0.2);
        let target = (1.0 - s - w) * a + s * b + w * c;
        let o = target - dist * d.normalize();
        let ray = Ray::new(o, d);
        let (t, u, vv) = intersect_triangle(&ray, a, b, c).expect("interior point hit");
        let p_t = ray.at(t);
        let p_b = (1.0 - u - vv) * a + u * b + vv * c;
        let scale = 1.0 + a.abs().max(b.abs()).max(c.abs()).max_element() + dist;
        prop_assert!((p_t - p_b).length() <= 1e-4 * scale, "{p_t} vs {p_b}");
        prop_assert!((p_t - target).length() <= 1e-4 * scale);
        prop_assert!((u - s).abs() < 1e-3 && (vv - w).abs() < 1e-3, "{u} {vv} vs {s} {w}");
    }
}
