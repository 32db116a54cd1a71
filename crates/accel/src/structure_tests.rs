//! Structural invariants of built trees (white-box: they read the node array).
use crate::bvh::{BvhNode, STACK_SIZE};
use crate::{BuildOptions, Bvh, Shape, SplitMethod};
use pathtracer_math::{Bounds3, Pcg32, Vec3};

fn rand_vec(rng: &mut Pcg32) -> Vec3 {
    Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32())
}

/// A soup of small random triangles and spheres in the unit cube, with some invalid shapes.
fn soup(seed: u64, n: usize) -> Vec<Shape> {
    let mut rng = Pcg32::new(seed, 3);
    (0..n)
        .map(|i| match i % 17 {
            5 => Shape::Sphere {
                center: rand_vec(&mut rng),
                radius: 0.05 * rng.next_f32() + 1e-3,
            },
            11 => {
                let p = rand_vec(&mut rng);
                Shape::Triangle([p, p, rand_vec(&mut rng)]) // degenerate
            }
            13 => Shape::Sphere {
                center: rand_vec(&mut rng),
                radius: 0.0,
            }, // invalid
            _ => {
                let p = rand_vec(&mut rng);
                let s = 0.1 * rng.next_f32();
                Shape::Triangle([
                    p,
                    p + s * (rand_vec(&mut rng) - 0.5),
                    p + s * (rand_vec(&mut rng) - 0.5),
                ])
            }
        })
        .collect()
}

fn contains(outer: &Bounds3, inner: &Bounds3) -> bool {
    outer.min.cmple(inner.min).all() && inner.max.cmple(outer.max).all()
}

/// Checks every invariant and returns the maximum depth.
fn check(shapes: &[Shape], bvh: &Bvh, max_leaf: usize) -> usize {
    assert_eq!(std::mem::size_of::<BvhNode>(), 32);
    // Every valid primitive exactly once, invalid ones never.
    let mut seen = vec![0u32; shapes.len()];
    assert_eq!(bvh.prims.len(), bvh.prim_ids.len());
    for (p, &id) in bvh.prims.iter().zip(&bvh.prim_ids) {
        seen[id as usize] += 1;
        assert_eq!(*p, shapes[id as usize], "leaf-ordered copy matches the input");
    }
    for (i, s) in shapes.iter().enumerate() {
        assert_eq!(seen[i], u32::from(s.is_valid()), "primitive {i} ({s:?})");
    }
    if bvh.prims.is_empty() {
        assert!(bvh.nodes.is_empty());
        return 0;
    }
    // Walk: each node reached once; leaves tile the primitive array in order (depth-first).
    let mut reached = vec![false; bvh.nodes.len()];
    let mut next_prim = 0u32;
    let mut max_depth = 0;
    let mut stack = vec![(0usize, 0usize)];
    while let Some((i, depth)) = stack.pop() {
        assert!(!reached[i], "node {i} reached twice");
        reached[i] = true;
        max_depth = max_depth.max(depth);
        let n = &bvh.nodes[i];
        let b = n.bounds();
        if n.is_leaf() {
            assert!(usize::from(n.count) <= max_leaf, "leaf of {} > {max_leaf}", n.count);
            assert_eq!(n.offset, next_prim, "leaves are contiguous and in depth-first order");
            next_prim += u32::from(n.count);
            for p in &bvh.prims[n.offset as usize..next_prim as usize] {
                assert!(contains(&b, &p.bounds()), "leaf bounds hold its primitives");
            }
        } else {
            let (c0, c1) = (i + 1, n.offset as usize);
            assert!(c1 > c0 && c1 < bvh.nodes.len());
            assert!(n.axis < 3);
            for c in [c0, c1] {
                assert!(contains(&b, &bvh.nodes[c].bounds()), "child {c} inside parent {i}");
            }
            // Push the second child first so the first child is walked first.
            stack.push((c1, depth + 1));
            stack.push((c0, depth + 1));
        }
    }
    assert_eq!(next_prim as usize, bvh.prims.len());
    assert!(reached.iter().all(|&r| r), "no orphan nodes");
    assert!(max_depth <= STACK_SIZE, "depth {max_depth}");
    // Stats agree.
    let s = bvh.stats();
    assert_eq!(s.nodes, bvh.nodes.len());
    assert_eq!(s.nodes, 2 * s.leaves - 1);
    assert_eq!(s.max_depth, max_depth);
    assert_eq!(s.leaf_size_histogram.iter().sum::<usize>(), s.leaves);
    let total: usize = s.leaf_size_histogram.iter().enumerate().map(|(k, n)| k * n).sum();
    assert_eq!(total, s.prims);
    assert_eq!(s.node_bytes, 32 * s.nodes);
    assert!(s.sah_cost.is_finite() && s.sah_cost >= 1.0);
    max_depth
}

fn all_options() -> Vec<BuildOptions> {
    let mut v = Vec::new();
    for max_leaf_size in [1, 2, 4, 8] {
        v.push(BuildOptions {
            split: SplitMethod::Midpoint,
            buckets: 16,
            max_leaf_size,
        });
        for buckets in [2, 8, 16, 32] {
            v.push(BuildOptions {
                split: SplitMethod::Sah,
                buckets,
                max_leaf_size,
            });
        }
    }
    v
}

#[test]
fn invariants_hold_for_random_soups() {
    for (seed, n) in [(1, 0), (2, 1), (3, 2), (4, 7), (5, 100), (6, 3000)] {
        let shapes = soup(seed, n);
        for opts in all_options() {
            let bvh = Bvh::build(&shapes, &opts);
            check(&shapes, &bvh, opts.max_leaf_size);
        }
    }
}

#[test]
fn leaf_size_is_clamped() {
    let shapes = soup(9, 500);
    for (asked, limit) in [(0, 1), (1, 1), (100, crate::MAX_LEAF_SIZE)] {
        for split in [SplitMethod::Sah, SplitMethod::Midpoint] {
            let bvh = Bvh::build(
                &shapes,
                &BuildOptions {
                    split,
                    buckets: 0,
                    max_leaf_size: asked,
                },
            );
            check(&shapes, &bvh, limit);
        }
    }
}

#[test]
fn coincident_centroids_still_respect_the_leaf_limit() {
    let t = Shape::Triangle([Vec3::ZERO, Vec3::X, Vec3::Y]);
    let shapes = vec![t; 200];
    for opts in all_options() {
        let bvh = Bvh::build(&shapes, &opts);
        check(&shapes, &bvh, opts.max_leaf_size);
    }
}

#[test]
fn exponentially_spaced_primitives_keep_the_depth_bounded() {
    // Midpoint splits peel one primitive per level here; the median fallback must cap the depth.
    let shapes: Vec<Shape> = (0..120)
        .map(|i| {
            let x = 0.5f32.powi(i);
            let s = x * 0.25;
            Shape::Triangle([Vec3::new(x, 0.0, 0.0), Vec3::new(x + s, 0.0, 0.0), Vec3::new(x, s, 0.0)])
        })
        .collect();
    for opts in all_options() {
        let bvh = Bvh::build(&shapes, &opts);
        let depth = check(&shapes, &bvh, opts.max_leaf_size);
        assert!(depth <= STACK_SIZE);
        // And the traversal agrees with brute force (which finds every triangle until the
        // edge functions, products of ~size² values, underflow `f32`).
        let brute = crate::BruteForce::new(&shapes);
        for (i, s) in shapes.iter().enumerate() {
            let Shape::Triangle([a, b, c]) = *s else { unreachable!() };
            let p = (a + b + c) / 3.0;
            let ray = pathtracer_math::Ray::new(p - Vec3::Z, Vec3::Z);
            let got = bvh.intersect(&ray).map(|h| h.prim);
            assert_eq!(got, brute.intersect(&ray).map(|h| h.prim), "{opts:?}");
            if i <= 40 {
                assert_eq!(got, Some(i as u32), "{opts:?}");
            }
        }
    }
}

#[test]
fn sah_beats_midpoint_on_clustered_input() {
    // Clusters of tiny triangles: midpoint splits cut through empty space badly.
    let mut rng = Pcg32::new(77, 1);
    let mut shapes = Vec::new();
    for _ in 0..20 {
        let c = 100.0 * rand_vec(&mut rng) * rand_vec(&mut rng);
        for _ in 0..100 {
            let p = c + rand_vec(&mut rng);
            shapes.push(Shape::Triangle([p, p + 0.05 * Vec3::X, p + 0.05 * Vec3::Y]));
        }
    }
    let sah = Bvh::build(&shapes, &BuildOptions::default()).stats().sah_cost;
    let mid = Bvh::build(
        &shapes,
        &BuildOptions {
            split: SplitMethod::Midpoint,
            ..BuildOptions::default()
        },
    )
    .stats()
    .sah_cost;
    assert!(sah < mid, "SAH cost {sah} vs midpoint {mid}");
}
