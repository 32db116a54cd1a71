//! Randomised comparison of the BVH (every builder configuration) against brute force.
mod common;

use common::{closed_blob, grid, ray_mix, sphere_set, triangle_soup};
use pathtracer_accel::{BruteForce, BuildOptions, Bvh, Hit, Shape, SimdPath, SplitMethod, TraversalCounters};
use pathtracer_math::{Bounds3, Pcg32, Ray, Vec3};
use proptest::prelude::*;

fn configs() -> Vec<BuildOptions> {
    let mut v = Vec::new();
    for max_leaf_size in [1, 4, 8] {
        v.push(BuildOptions { split: SplitMethod::Midpoint, buckets: 16, max_leaf_size });
        for buckets in [4, 12, 16, 32] {
            v.push(BuildOptions { split: SplitMethod::Sah, buckets, max_leaf_size });
        }
        for buckets in [4, 16] {
            v.push(BuildOptions { split: SplitMethod::Sbvh, buckets, max_leaf_size });
        }
    }
    v
}

/// Same primitive (then bit-identical t, u, v), or a tie: the same t within 1e-5 relative.
fn same_hit(got: Option<Hit>, want: Option<Hit>) -> bool {
    match (got, want) {
        (None, None) => true,
        (Some(g), Some(w)) if g.prim == w.prim => (g.t, g.u, g.v) == (w.t, w.u, w.v),
        (Some(g), Some(w)) => (g.t - w.t).abs() <= 1e-5 * w.t.abs().max(1.0),
        _ => false,
    }
}

fn scene_bounds(shapes: &[Shape]) -> Bounds3 {
    let b = shapes.iter().filter(|s| s.is_valid()).fold(Bounds3::EMPTY, |b, s| b.union(&s.bounds()));
    if b.is_empty() { Bounds3 { min: Vec3::ZERO, max: Vec3::ONE } } else { b }
}

fn compare(name: &str, shapes: &[Shape], rays: &[Ray]) {
    let brute = BruteForce::new(shapes);
    let want: Vec<(Option<Hit>, bool)> = rays.iter().map(|r| (brute.intersect(r), brute.occluded(r))).collect();
    let hits = want.iter().filter(|w| w.0.is_some()).count();
    assert!(shapes.is_empty() || hits > 0, "{name}: the rays must hit something");
    for opts in configs() {
        let mut bvh = Bvh::build(shapes, &opts);
        assert_eq!(bvh.simd_path(), SimdPath::detect());
        let mut counters = TraversalCounters::default();
        assert!(bvh.set_simd_path(SimdPath::Baseline));
        let baseline: Vec<Option<Hit>> = rays.iter().map(|r| bvh.intersect(r)).collect();
        for (ray, (&(hit, occ), &got)) in rays.iter().zip(want.iter().zip(&baseline)) {
            assert!(same_hit(got, hit), "{name} {opts:?} {ray:?}: BVH {got:?} vs brute {hit:?}");
            if let Some(h) = got {
                assert_eq!(bvh.leaf_order()[h.order as usize], h.prim, "{name} {opts:?} {ray:?}: leaf order");
            }
            assert_eq!(bvh.occluded(ray), occ, "{name} {opts:?} {ray:?}: occluded");
            assert_eq!(bvh.intersect_counted(ray, &mut counters), got, "{name}: counted == plain");
        }
        // Every other SIMD path this CPU has: the very same hits (bits and primitive, ties
        // included) and occlusion answers as the baseline.
        for path in [SimdPath::Avx2, SimdPath::Avx512] {
            if !bvh.set_simd_path(path) {
                continue;
            }
            for (ray, (&(_, occ), &base)) in rays.iter().zip(want.iter().zip(&baseline)) {
                let got = bvh.intersect(ray);
                let bits = |h: Option<Hit>| h.map(|h| (h.prim, h.order, h.t.to_bits(), h.u.to_bits(), h.v.to_bits()));
                assert_eq!(bits(got), bits(base), "{name} {opts:?} {ray:?}: {path:?} vs baseline");
                assert_eq!(bvh.occluded(ray), occ, "{name} {opts:?} {ray:?}: {path:?} occluded");
            }
        }
        if !shapes.is_empty() {
            assert!(counters.nodes > 0 && counters.prims > 0);
            // The BVH must actually cull: far fewer tests than brute force.
            if shapes.len() >= 1000 {
                let per_ray = counters.prims as f64 / rays.len() as f64;
                assert!(per_ray < 0.2 * shapes.len() as f64, "{name} {opts:?}: {per_ray} tests per ray");
            }
        }
    }
}

fn rays_for(seed: u64, n: usize, shapes: &[Shape]) -> Vec<Ray> {
    let b = scene_bounds(shapes);
    ray_mix(&mut Pcg32::new(seed, 11), n, b.min, b.max, shapes)
}

#[test]
fn empty_scene() {
    let bvh = Bvh::build(&[], &BuildOptions::default());
    assert!(bvh.is_empty() && bvh.bounds().is_empty());
    assert_eq!(bvh.intersect(&Ray::new(Vec3::ZERO, Vec3::Z)), None);
    assert!(!bvh.occluded(&Ray::new(Vec3::ZERO, Vec3::Z)));
    let s = bvh.stats();
    assert_eq!((s.nodes, s.leaves, s.prims, s.node_bytes), (0, 0, 0, 0));
    // Only invalid shapes: also empty.
    let junk = [
        Shape::Triangle([Vec3::ZERO, Vec3::ZERO, Vec3::X]),
        Shape::Sphere { center: Vec3::ZERO, radius: -1.0 },
        Shape::Triangle([Vec3::splat(f32::NAN), Vec3::X, Vec3::Y]),
        Shape::Sphere { center: Vec3::splat(f32::INFINITY), radius: 1.0 },
    ];
    let bvh = Bvh::build(&junk, &BuildOptions::default());
    assert!(bvh.is_empty());
    compare("junk", &[], &rays_for(1, 200, &junk));
}

#[test]
fn single_primitive() {
    let tri = [Shape::Triangle([Vec3::ZERO, Vec3::X, Vec3::Y])];
    compare("one triangle", &tri, &rays_for(2, 2000, &tri));
    let sph = [Shape::Sphere { center: Vec3::splat(0.5), radius: 0.25 }];
    compare("one sphere", &sph, &rays_for(3, 2000, &sph));
    let bvh = Bvh::build(&tri, &BuildOptions::default());
    assert_eq!(bvh.stats().nodes, 1);
    assert_eq!(bvh.bounds(), tri[0].bounds());
}

#[test]
fn triangle_soups() {
    let mut rng = Pcg32::new(100, 1);
    for (n, size) in [(10, 3.0), (300, 1.0), (2000, 0.6)] {
        let shapes = triangle_soup(&mut rng, n, size);
        compare(&format!("soup {n}"), &shapes, &rays_for(n as u64, 3000, &shapes));
    }
}

#[test]
fn sphere_sets_and_mixed_scenes_with_invalid_shapes() {
    let mut rng = Pcg32::new(200, 1);
    let spheres = sphere_set(&mut rng, 500, 0.4);
    compare("spheres", &spheres, &rays_for(7, 3000, &spheres));
    let mut mixed = triangle_soup(&mut rng, 1500, 0.8);
    mixed.extend(sphere_set(&mut rng, 300, 0.3));
    for i in (0..mixed.len()).step_by(37) {
        mixed[i] = Shape::Triangle([Vec3::splat(i as f32 * 0.01); 3]); // degenerate: never hit
    }
    compare("mixed", &mixed, &rays_for(8, 3000, &mixed));
}

#[test]
fn large_scenes_built_in_parallel() {
    // Above the builder's parallel threshold (a few thousand primitives): the top of the tree
    // is split with rayon::join and the 4-wide collapse spans subtrees built on different
    // threads.
    let mut rng = Pcg32::new(300, 1);
    let mut shapes = triangle_soup(&mut rng, 20_000, 0.15);
    shapes.extend(sphere_set(&mut rng, 2_000, 0.05));
    compare("large mixed", &shapes, &rays_for(12, 1500, &shapes));
    let blob = closed_blob(60);
    assert!(blob.len() > 10_000);
    compare("large blob", &blob, &rays_for(13, 1500, &blob));
}

/// Long thin triangles, large ones across the whole scene and spheres among small triangles:
/// the scene where the SBVH cuts references (spheres as boxes), so that hits in every part
/// of a cut primitive must be found in the leaf that holds that part.
#[test]
fn long_and_large_primitives_cut_by_spatial_splits() {
    let mut rng = Pcg32::new(400, 1);
    let mut shapes = triangle_soup(&mut rng, 3000, 0.03);
    let r = |rng: &mut Pcg32| 10.0 * Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
    for _ in 0..400 {
        let (p, q) = (r(&mut rng), r(&mut rng));
        shapes.push(Shape::Triangle([p, q, q + 0.004 * (r(&mut rng) - Vec3::splat(5.0))]));
    }
    for _ in 0..20 {
        shapes.push(Shape::Triangle([
            r(&mut rng) * 2.0 - Vec3::splat(5.0),
            r(&mut rng) * 2.0 - Vec3::splat(5.0),
            r(&mut rng) * 2.0 - Vec3::splat(5.0),
        ]));
    }
    shapes.extend(sphere_set(&mut rng, 30, 0.3));
    let sbvh = Bvh::build(&shapes, &BuildOptions { split: SplitMethod::Sbvh, ..BuildOptions::default() });
    let valid = shapes.iter().filter(|s| s.is_valid()).count();
    assert!(sbvh.len() > valid + valid / 20, "spatial splits cut references: {} of {valid}", sbvh.len());
    compare("long and large", &shapes, &rays_for(14, 4000, &shapes));
}

#[test]
fn meshes_with_shared_vertices_and_axis_aligned_geometry() {
    // A flat grid lies in one plane: nodes have zero thickness in z and rays along the grid
    // lines sit exactly on slab planes.
    let flat = grid(20, |_, _| 1.0);
    compare("flat grid", &flat, &rays_for(9, 3000, &flat));
    let bumpy = grid(20, |x, y| (x * 0.7).sin() + (y * 1.1).cos());
    compare("bumpy grid", &bumpy, &rays_for(10, 3000, &bumpy));
    let blob = closed_blob(10);
    compare("blob", &blob, &rays_for(11, 3000, &blob));
    // Axis-aligned rays along the grid lines of the flat grid (origins on vertex coordinates).
    let mut rays = Vec::new();
    for i in 0..=20 {
        let x = 10.0 * i as f32 / 20.0;
        for (o, d) in [
            (Vec3::new(x, -1.0, 1.0), Vec3::Y),
            (Vec3::new(-1.0, x, 1.0), Vec3::X),
            (Vec3::new(x, 3.3, 5.0), Vec3::NEG_Z),
            (Vec3::new(x, x, 5.0), Vec3::NEG_Z),
            (Vec3::new(x, 10.0, -5.0), Vec3::Z),
        ] {
            rays.push(Ray::new(o, d));
        }
    }
    compare("grid lines", &flat, &rays);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Small arbitrary scenes (coordinates on a coarse lattice, so coincident vertices, shared
    /// planes and zero-extent boxes are common) agree with brute force.
    #[test]
    fn small_scenes_agree(
        tris in prop::collection::vec(prop::array::uniform3(prop::array::uniform3(-4i8..4)), 0..40),
        spheres in prop::collection::vec((prop::array::uniform3(-4i8..4), 1u8..4), 0..8),
        rays in prop::collection::vec((prop::array::uniform3(-5i8..5), prop::array::uniform3(-2i8..3)), 1..30),
        leaf in 1usize..9, buckets in 2usize..20, split in 0u8..3,
    ) {
        let v = |p: [i8; 3]| Vec3::new(f32::from(p[0]), f32::from(p[1]), f32::from(p[2])) * 0.5;
        let mut shapes: Vec<Shape> = tris.iter().map(|t| Shape::Triangle(t.map(v))).collect();
        shapes.extend(spheres.iter().map(|&(c, r)| Shape::Sphere { center: v(c), radius: f32::from(r) * 0.2 }));
        let split = [SplitMethod::Midpoint, SplitMethod::Sah, SplitMethod::Sbvh][usize::from(split)];
        let opts = BuildOptions { split, buckets, max_leaf_size: leaf };
        let bvh = Bvh::build(&shapes, &opts);
        let brute = BruteForce::new(&shapes);
        for (o, d) in rays {
            let ray = Ray::new(v(o) + Vec3::splat(0.1), v(d));
            let (got, want) = (bvh.intersect(&ray), brute.intersect(&ray));
            prop_assert!(same_hit(got, want), "{ray:?}: {got:?} vs {want:?}");
            prop_assert_eq!(bvh.occluded(&ray), brute.occluded(&ray));
            // Lattice origins too (on slab planes), along lattice directions.
            let ray = Ray::new(v(o), v(d));
            prop_assert!(same_hit(bvh.intersect(&ray), brute.intersect(&ray)), "{:?}", ray);
            prop_assert_eq!(bvh.occluded(&ray), brute.occluded(&ray));
        }
    }
}
