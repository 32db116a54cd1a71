//! Structural invariants of built trees (white-box: they read the node array).
use crate::bvh::{MAX_DEPTH, META_COUNT, META_EMPTY, META_INTERIOR, META_SPHERES, Node, WIDTH};
use crate::simd::SlabRay;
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
            5 => Shape::Sphere { center: rand_vec(&mut rng), radius: 0.05 * rng.next_f32() + 1e-3 },
            11 => {
                let p = rand_vec(&mut rng);
                Shape::Triangle([p, p, rand_vec(&mut rng)]) // degenerate
            }
            13 => Shape::Sphere { center: rand_vec(&mut rng), radius: 0.0 }, // invalid
            _ => {
                let p = rand_vec(&mut rng);
                let s = 0.1 * rng.next_f32();
                Shape::Triangle([p, p + s * (rand_vec(&mut rng) - 0.5), p + s * (rand_vec(&mut rng) - 0.5)])
            }
        })
        .collect()
}

fn contains(outer: &Bounds3, inner: &Bounds3) -> bool {
    outer.min.cmple(inner.min).all() && inner.max.cmple(outer.max).all()
}

/// Checks every invariant and returns the maximum depth. With `split ==
/// SplitMethod::Sbvh` a primitive may be in several leaves (at most once in each), the
/// references stay within the split budget, and a leaf's box need only hold the part of its
/// primitives that no other leaf holds: every point of a primitive lies in the box of some
/// leaf that holds it ([`check_coverage`]).
fn check(shapes: &[Shape], bvh: &Bvh, max_leaf: usize, split: SplitMethod) -> usize {
    assert_eq!(std::mem::size_of::<Node>(), 256);
    assert_eq!(std::mem::align_of::<Node>(), 64);
    let spatial = split == SplitMethod::Sbvh;
    // Every valid primitive exactly once (with spatial splits: at least once), invalid ones
    // never.
    let mut seen = vec![0u32; shapes.len()];
    for &id in &bvh.prim_ids {
        seen[id as usize] += 1;
    }
    for (i, s) in shapes.iter().enumerate() {
        if spatial && s.is_valid() {
            assert!(seen[i] >= 1, "primitive {i} ({s:?}) in no leaf");
        } else {
            assert_eq!(seen[i], u32::from(s.is_valid()), "primitive {i} ({s:?})");
        }
    }
    let valid = shapes.iter().filter(|s| s.is_valid()).count();
    let budget = valid + (valid as f64 * f64::from(crate::build::SPLIT_BUDGET)) as usize;
    assert!(bvh.len() <= if spatial { budget } else { valid }, "{} references of {valid} primitives", bvh.len());
    // Per primitive, the boxes of the leaves that hold it.
    let mut leaf_boxes: Vec<Vec<Bounds3>> = vec![Vec::new(); shapes.len()];
    if bvh.is_empty() {
        assert!(bvh.nodes.is_empty() && bvh.prims.is_empty());
        return 0;
    }
    assert_eq!(bvh.prims.len(), bvh.prim_ids.len() + 1, "one padding record");
    // Walk: each node reached once; leaves tile the primitive array in order (depth-first).
    let mut reached = vec![false; bvh.nodes.len()];
    let mut next_prim = 0u32;
    let mut max_depth = 0;
    let mut leaves = 0;
    let mut stack = vec![(bvh.root.0, bvh.root.1, bvh.bounds, 0usize)];
    while let Some((child, meta, b, depth)) = stack.pop() {
        max_depth = max_depth.max(depth);
        if meta == META_INTERIOR {
            let i = child as usize;
            assert!(!reached[i], "node {i} reached twice");
            reached[i] = true;
            let n = &bvh.nodes[i];
            let used = n.meta.iter().filter(|&&m| m != META_EMPTY).count();
            assert!(used >= 2, "node {i} has {used} children");
            // Used slots first, unused ones with an inverted box.
            for c in 0..WIDTH {
                let cb = n.child_bounds(c);
                if c < used {
                    assert_ne!(n.meta[c], META_EMPTY);
                    assert!(contains(&b, &cb), "child {c} inside parent {i}");
                } else {
                    assert_eq!(n.meta[c], META_EMPTY);
                    assert!(cb.min.cmpgt(cb.max).all(), "unused slot {c} of {i} is inverted");
                }
            }
            // Interior children are emitted depth-first, after their parent.
            for c in 0..used {
                if n.meta[c] == META_INTERIOR {
                    assert!(n.child[c] as usize > i && (n.child[c] as usize) < bvh.nodes.len());
                }
            }
            for c in (0..used).rev() {
                stack.push((n.child[c], n.meta[c], n.child_bounds(c), depth + 1));
            }
        } else {
            leaves += 1;
            let count = meta & META_COUNT;
            assert!(count >= 1 && count as usize <= max_leaf, "leaf of {count} > {max_leaf}");
            assert_eq!(child, next_prim, "leaves are contiguous and in depth-first order");
            next_prim += count;
            let prims = bvh.leaf_shapes(child, meta);
            for (p, &id) in prims.iter().zip(&bvh.prim_ids[child as usize..next_prim as usize]) {
                assert_eq!(*p, shapes[id as usize], "leaf-ordered copy matches the input");
            }
            let spheres = prims.iter().any(|p| matches!(p, Shape::Sphere { .. }));
            assert_eq!(meta & META_SPHERES != 0, spheres, "sphere flag");
            assert_eq!(meta & !(META_COUNT | META_SPHERES), 0);
            let ids = &bvh.prim_ids[child as usize..next_prim as usize];
            for (k, (p, &id)) in prims.iter().zip(ids).enumerate() {
                assert!(!ids[..k].contains(&id), "primitive {id} twice in one leaf");
                if !spatial {
                    assert!(contains(&b, &p.bounds()), "leaf bounds hold its primitives");
                }
                leaf_boxes[id as usize].push(b);
            }
        }
    }
    assert_eq!(next_prim as usize, bvh.len());
    if spatial {
        check_coverage(shapes, &leaf_boxes);
    }
    assert!(reached.iter().all(|&r| r), "no orphan nodes");
    assert!(max_depth <= MAX_DEPTH, "depth {max_depth}");
    // Stats agree.
    let s = bvh.stats();
    assert_eq!(s.interior_nodes, bvh.nodes.len());
    assert_eq!(s.leaves, leaves);
    assert_eq!(s.nodes, s.interior_nodes + s.leaves);
    assert_eq!(s.max_depth, max_depth);
    assert_eq!(s.leaf_size_histogram.iter().sum::<usize>(), s.leaves);
    let total: usize = s.leaf_size_histogram.iter().enumerate().map(|(k, n)| k * n).sum();
    assert_eq!(total, s.prims);
    assert_eq!(s.node_bytes, 256 * s.interior_nodes);
    assert_eq!(s.prim_bytes, 40 * s.prims + 36, "the records, the padding record and the ids");
    assert!(s.sah_cost.is_finite() && s.sah_cost >= 1.0);
    max_depth
}

/// Every point of each valid primitive lies in the box of a leaf that holds it: the vertices,
/// the edges' midpoints, the centroid and random points of a triangle; the poles and random
/// points of a sphere's surface (each with a tolerance of a few ulps for the rounding of the
/// point itself).
fn check_coverage(shapes: &[Shape], leaf_boxes: &[Vec<Bounds3>]) {
    let mut rng = Pcg32::new(41, 7);
    for (i, s) in shapes.iter().enumerate().filter(|(_, s)| s.is_valid()) {
        let mut points = Vec::new();
        match *s {
            Shape::Triangle([a, b, c]) => {
                points.extend([a, b, c, 0.5 * (a + b), 0.5 * (b + c), 0.5 * (c + a), (a + b + c) / 3.0]);
                for _ in 0..24 {
                    let (u, v) = (rng.next_f32(), rng.next_f32());
                    let (u, v) = if u + v > 1.0 { (1.0 - u, 1.0 - v) } else { (u, v) };
                    points.push(a + u * (b - a) + v * (c - a));
                }
            }
            Shape::Sphere { center, radius } => {
                for d in [Vec3::X, Vec3::Y, Vec3::Z, -Vec3::X, -Vec3::Y, -Vec3::Z] {
                    points.push(center + radius * d);
                }
                for _ in 0..24 {
                    let d = (rand_vec(&mut rng) - 0.5).normalize_or(Vec3::X);
                    points.push(center + radius * d);
                }
            }
        }
        for p in points {
            let tol = Vec3::splat(4.0 * f32::EPSILON) * p.abs().max(Vec3::ONE);
            let inside = leaf_boxes[i].iter().any(|b| (b.min - tol).cmple(p).all() && p.cmple(b.max + tol).all());
            assert!(inside, "point {p} of primitive {i} ({s:?}) outside its leaves' boxes {:?}", leaf_boxes[i]);
        }
    }
}

fn all_options() -> Vec<BuildOptions> {
    let mut v = Vec::new();
    for max_leaf_size in [1, 2, 4, 8] {
        v.push(BuildOptions { split: SplitMethod::Midpoint, buckets: 16, max_leaf_size });
        for buckets in [2, 8, 16, 32] {
            v.push(BuildOptions { split: SplitMethod::Sah, buckets, max_leaf_size });
        }
        for buckets in [2, 16] {
            v.push(BuildOptions { split: SplitMethod::Sbvh, buckets, max_leaf_size });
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
            check(&shapes, &bvh, opts.max_leaf_size, opts.split);
        }
    }
}

#[test]
fn leaf_size_is_clamped() {
    let shapes = soup(9, 500);
    for (asked, limit) in [(0, 1), (1, 1), (100, crate::MAX_LEAF_SIZE)] {
        for split in [SplitMethod::Sah, SplitMethod::Midpoint, SplitMethod::Sbvh] {
            let bvh = Bvh::build(&shapes, &BuildOptions { split, buckets: 0, max_leaf_size: asked });
            check(&shapes, &bvh, limit, split);
        }
    }
}

#[test]
fn coincident_centroids_still_respect_the_leaf_limit() {
    let t = Shape::Triangle([Vec3::ZERO, Vec3::X, Vec3::Y]);
    let shapes = vec![t; 200];
    for opts in all_options() {
        let bvh = Bvh::build(&shapes, &opts);
        check(&shapes, &bvh, opts.max_leaf_size, opts.split);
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
        let depth = check(&shapes, &bvh, opts.max_leaf_size, opts.split);
        assert!(depth <= MAX_DEPTH);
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
    let mid =
        Bvh::build(&shapes, &BuildOptions { split: SplitMethod::Midpoint, ..BuildOptions::default() }).stats().sah_cost;
    assert!(sah < mid, "SAH cost {sah} vs midpoint {mid}");
}

/// A Cornell-box-like scene: a bumpy sphere of small triangles (a displaced UV sphere) inside
/// a room of six walls, two large triangles each.
fn sphere_in_room(rings: usize, segments: usize) -> Vec<Shape> {
    let point = |i: usize, j: usize| {
        let (theta, phi) =
            (std::f32::consts::PI * i as f32 / rings as f32, std::f32::consts::TAU * j as f32 / segments as f32);
        let r = 0.4 * (1.0 + 0.15 * (5.0 * theta).sin() * (7.0 * phi).cos());
        Vec3::new(r * theta.sin() * phi.cos(), 0.5 + r * theta.cos(), r * theta.sin() * phi.sin())
    };
    let mut shapes = Vec::new();
    for i in 0..rings {
        for j in 0..segments {
            let (a, b, c, d) = (point(i, j), point(i + 1, j), point(i + 1, j + 1), point(i, j + 1));
            shapes.push(Shape::Triangle([a, b, c]));
            shapes.push(Shape::Triangle([a, c, d]));
        }
    }
    let (lo, hi) = (Vec3::new(-1.0, 0.0, -1.0), Vec3::new(1.0, 1.5, 1.0));
    let corner = |m: usize| Vec3::new([lo.x, hi.x][m & 1], [lo.y, hi.y][(m >> 1) & 1], [lo.z, hi.z][m >> 2]);
    // The faces of the box, by corner indices (bit 0: x, bit 1: y, bit 2: z).
    for [a, b, c, d] in [[0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5], [0, 1, 3, 2], [4, 5, 7, 6]] {
        shapes.push(Shape::Triangle([corner(a), corner(b), corner(c)]));
        shapes.push(Shape::Triangle([corner(a), corner(c), corner(d)]));
    }
    shapes
}

/// Primitives tested per ray, for rays from random points in the room in random directions.
fn prims_per_ray(bvh: &Bvh, n: usize) -> f64 {
    let mut rng = Pcg32::new(9, 4);
    let mut counters = crate::TraversalCounters::default();
    for _ in 0..n {
        let o = Vec3::new(-0.99, 0.01, -0.99) + rand_vec(&mut rng) * Vec3::new(1.98, 1.48, 1.98);
        let d = rand_vec(&mut rng) - 0.5;
        let _ = bvh.intersect_counted(&pathtracer_math::Ray::new(o, d), &mut counters);
    }
    counters.prims as f64 / n as f64
}

/// Regression: with a binary-SAH traversal cost of 3, the four triangles of a wall and the
/// ceiling made one leaf as large as the scene (the split into two faces cost 4.4 against 4),
/// which every ray tested: the SAH tree was worse than the midpoint tree in SAH cost and in
/// primitives tested per ray.
#[test]
fn sah_beats_midpoint_on_a_mesh_in_a_room() {
    let shapes = sphere_in_room(60, 120);
    let sah = Bvh::build(&shapes, &BuildOptions::default());
    let mid = Bvh::build(&shapes, &BuildOptions { split: SplitMethod::Midpoint, ..BuildOptions::default() });
    let (s_cost, m_cost) = (sah.stats().sah_cost, mid.stats().sah_cost);
    let (s_prims, m_prims) = (prims_per_ray(&sah, 20_000), prims_per_ray(&mid, 20_000));
    eprintln!("SAH cost {s_cost} vs midpoint {m_cost}; prims per ray {s_prims} vs {m_prims}");
    // In the 8-wide tree the collapse absorbs most of the binary tree's interior structure,
    // so the node term of the unit-weight cost is about the same for both builders (4-wide:
    // SAH 3 % lower; 8-wide: 0.4 %); the leaf term, which `prims_per_ray` measures directly,
    // carries the difference.
    assert!(s_cost < m_cost, "SAH cost {s_cost} vs midpoint {m_cost}");
    assert!(s_prims < 0.95 * m_prims, "primitives per ray {s_prims} vs midpoint {m_prims}");
    // No leaf of the SAH tree holds more than one face of the room.
    let root = sah.bounds.surface_area();
    let mut stack = vec![(sah.root.0, sah.root.1, sah.bounds)];
    while let Some((child, meta, b)) = stack.pop() {
        if meta == META_INTERIOR {
            let n = &sah.nodes[child as usize];
            stack.extend(
                (0..WIDTH).filter(|&i| n.meta[i] != META_EMPTY).map(|i| (n.child[i], n.meta[i], n.child_bounds(i))),
            );
        } else {
            assert!(
                b.surface_area() < 0.5 * root || meta & META_COUNT <= 2,
                "leaf of {} over {b:?}",
                meta & META_COUNT
            );
        }
    }
}

/// The default leaf size lets the collapse make leaves of five to eight triangles on a fine
/// mesh (one eight-lane test each), so the tree has fewer nodes than at leaf size 4, while the
/// room's walls stay apart (`sah_beats_midpoint_on_a_mesh_in_a_room`).
#[test]
fn fine_meshes_get_wide_leaves() {
    let shapes = sphere_in_room(60, 120);
    let wide = Bvh::build(&shapes, &BuildOptions::default());
    let four = Bvh::build(&shapes, &BuildOptions { max_leaf_size: 4, ..BuildOptions::default() });
    let (w, f) = (wide.stats(), four.stats());
    let count_wide = |h: &[usize]| h[5..].iter().sum::<usize>();
    assert_eq!(count_wide(&f.leaf_size_histogram), 0);
    assert!(count_wide(&w.leaf_size_histogram) * 20 > w.leaves, "{:?}", w.leaf_size_histogram);
    assert!(w.interior_nodes < f.interior_nodes, "{} nodes vs {}", w.interior_nodes, f.interior_nodes);
}

/// The SSE box test, the AVX2 one (where the CPU has it) and the portable one agree bit for
/// bit, including on slab planes, with zero direction components and on unused (inverted)
/// slots.
#[test]
fn simd_box_test_matches_scalar() {
    let mut rng = Pcg32::new(5, 5);
    let lattice = |rng: &mut Pcg32| (rng.next_f32() * 8.0).floor() * 0.25 - 1.0;
    for _ in 0..20_000 {
        let mut n = Node::EMPTY;
        let used = 1 + (rng.next_u32() % WIDTH as u32) as usize;
        for i in 0..used {
            let a = Vec3::new(lattice(&mut rng), lattice(&mut rng), lattice(&mut rng));
            let b = Vec3::new(lattice(&mut rng), lattice(&mut rng), lattice(&mut rng));
            n.set_child_bounds(i, &Bounds3::from_points(a, b));
            n.meta[i] = META_INTERIOR;
        }
        let o = Vec3::new(lattice(&mut rng), lattice(&mut rng), lattice(&mut rng));
        let d = Vec3::new(lattice(&mut rng), lattice(&mut rng), lattice(&mut rng));
        let ray = pathtracer_math::Ray::new(o, d);
        let slab = SlabRay::new(&ray);
        let (m, t) = slab.hit8(&n, 0.0, 10.0);
        let (ms, ts) = slab.hit8_scalar(&n, 0.0, 10.0);
        assert_eq!(m, ms, "{ray:?} {n:?}");
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: AVX2 was just detected.
            let (ma, ta, _) = unsafe {
                match slab.octant() {
                    0 => slab.hit8_avx2::<0>(&n, 0.0, 10.0),
                    1 => slab.hit8_avx2::<1>(&n, 0.0, 10.0),
                    2 => slab.hit8_avx2::<2>(&n, 0.0, 10.0),
                    3 => slab.hit8_avx2::<3>(&n, 0.0, 10.0),
                    4 => slab.hit8_avx2::<4>(&n, 0.0, 10.0),
                    5 => slab.hit8_avx2::<5>(&n, 0.0, 10.0),
                    6 => slab.hit8_avx2::<6>(&n, 0.0, 10.0),
                    _ => slab.hit8_avx2::<7>(&n, 0.0, 10.0),
                }
            };
            let mut ta_out = [0f32; WIDTH];
            // SAFETY: as above.
            unsafe { std::arch::x86_64::_mm256_storeu_ps(ta_out.as_mut_ptr(), ta) };
            let ta = ta_out;
            assert_eq!(ma, m, "{ray:?} {n:?}");
            for i in 0..WIDTH {
                if m & (1 << i) != 0 {
                    assert_eq!(ta[i].to_bits(), t[i].to_bits());
                }
            }
        }
        for i in 0..WIDTH {
            if m & (1 << i) != 0 {
                assert_eq!(t[i].to_bits(), ts[i].to_bits());
                let e = slab.entry(&n.child_bounds(i), 0.0, 10.0);
                assert_eq!(e.to_bits(), t[i].to_bits(), "one box and eight agree");
            } else {
                assert!(i < used || slab.entry(&n.child_bounds(i), 0.0, 10.0) == f32::INFINITY);
            }
        }
        assert_eq!(m >> used, 0, "unused slots are never entered");
    }
}

/// `to_soa` puts every coordinate where `soa_offset` says, and `soa_verts` reads each
/// triangle back, for leaves of every size up to `MAX_LEAF_SIZE`.
#[test]
fn soa_layout_round_trips() {
    use crate::bvh::{MAX_LEAF_SIZE, Prim, soa_offset, soa_verts, to_soa};
    for count in 1..=MAX_LEAF_SIZE {
        // Distinct values: triangle i, vertex v, axis a holds 100·i + 10·v + a.
        let recs: Vec<Prim> =
            (0..count).map(|i| std::array::from_fn(|k| (100 * i + 10 * (k / 3) + k % 3) as f32)).collect();
        let mut soa = recs.clone();
        to_soa(&mut soa);
        let flat = soa.as_flattened();
        for (i, r) in recs.iter().enumerate() {
            for v in 0..3 {
                for a in 0..3 {
                    assert_eq!(flat[soa_offset(count, i, v, a)], r[3 * v + a], "count {count}, triangle {i}, v{v}.{a}");
                }
            }
            let back = soa_verts(flat, count, i);
            assert_eq!(back.as_flattened(), &r[..], "count {count}, triangle {i}");
        }
    }
}

/// The four-lane and (where the CPU has AVX2) eight-lane leaf tests and the scalar loop agree
/// bit for bit (hit, index, `t`, `u`, `v`), for closest and any hits, on leaves of 1 to 16
/// triangles; lattice coordinates make edge
/// functions exactly zero (the scalar fallback) and rays hit shared edges and vertices.
#[cfg(target_arch = "x86_64")]
#[test]
fn simd_leaf_test_matches_scalar() {
    use crate::bvh::{Prim, pack, to_soa, verts};
    use crate::leaf::{Woop4, leaf_scalar};
    use crate::triangle::WatertightRay;
    let mut rng = Pcg32::new(11, 7);
    let lattice = |rng: &mut Pcg32| (rng.next_f32() * 8.0).floor() * 0.25 - 1.0;
    let (mut hits, mut zero_paths, mut avx2_checked) = (0, 0, 0);
    for round in 0..40_000 {
        let fine = round % 2 == 0;
        let coord = |rng: &mut Pcg32| if fine { rng.next_f32() * 2.0 - 1.0 } else { lattice(rng) };
        let count = 1 + (rng.next_u32() % 16) as usize;
        let prims: Vec<Prim> = (0..count)
            .map(|_| {
                loop {
                    let v = [(); 3].map(|_| Vec3::new(coord(&mut rng), coord(&mut rng), coord(&mut rng)));
                    let s = Shape::Triangle(v);
                    if s.is_valid() {
                        break pack(&s);
                    }
                }
            })
            .collect();
        let o = Vec3::new(coord(&mut rng), coord(&mut rng), coord(&mut rng) - 2.0);
        let d = Vec3::new(coord(&mut rng), coord(&mut rng), coord(&mut rng) + 0.5);
        let ray = pathtracer_math::Ray::new(o, d);
        let Some(wt) = WatertightRay::new(&ray) else { continue };
        let w4 = Woop4::new(&wt);
        let t_max = if round % 3 == 0 { 1.5 } else { f32::INFINITY };
        let bits = |h: Option<(f32, usize, f32, f32)>| h.map(|(t, i, u, v)| (t.to_bits(), i, u.to_bits(), v.to_bits()));
        // The reference: one record per triangle, the scalar test in order.
        let mut want = None;
        let mut t_best = t_max;
        for (i, p) in prims.iter().enumerate() {
            let (a, b, c) = verts(p);
            if let Some((t, u, v)) = wt.intersect_verts(a, b, c, 0.0, t_best) {
                t_best = t;
                want = Some((t, i, u, v));
            }
        }
        // The leaf layout, followed by the floats of padding the loads may read (zeros: lanes
        // past the end must be ignored even where their edge functions come out exactly zero).
        let mut soa = prims.clone();
        to_soa(&mut soa[..count]);
        let mut leaf = soa.as_flattened().to_vec();
        leaf.extend([0.0; crate::bvh::LEAF_OVERREAD]);
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2.
            let (closest, any) = unsafe {
                (
                    crate::leaf::leaf8::<false>(&w4, &wt, &leaf, count, 0.0, t_max),
                    crate::leaf::leaf8::<true>(&w4, &wt, &leaf, count, 0.0, t_max),
                )
            };
            assert_eq!(bits(closest), bits(want), "{ray:?} {prims:?}");
            assert_eq!(any.is_some(), want.is_some());
            avx2_checked += 1;
        }
        assert_eq!(bits(leaf_scalar::<false>(&wt, &leaf, count, 0..count, 0.0, t_max)), bits(want));
        assert_eq!(bits(w4.leaf::<false>(&wt, &leaf, count, 0.0, t_max)), bits(want), "{ray:?} {prims:?}");
        assert_eq!(w4.leaf::<true>(&wt, &leaf, count, 0.0, t_max).is_some(), want.is_some());
        assert_eq!(leaf_scalar::<true>(&wt, &leaf, count, 0..count, 0.0, t_max).is_some(), want.is_some());
        hits += usize::from(want.is_some());
        zero_paths += usize::from(!fine && want.is_some());
    }
    assert!(hits > 2_000 && zero_paths > 800, "{hits} hits, {zero_paths} on the lattice");
    println!("eight-lane test checked on {avx2_checked} rays");
}

/// A fingerprint of the whole tree: nodes (boxes, children, metadata), the primitive order
/// and the leaf records (FNV-1a over their bits).
fn fingerprint(bvh: &Bvh) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    let mut eat = |x: u32| {
        for b in x.to_le_bytes() {
            h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    };
    for n in &bvh.nodes {
        n.bounds.iter().flatten().for_each(|f| eat(f.to_bits()));
        n.child.iter().chain(&n.meta).for_each(|&x| eat(x));
    }
    eat(bvh.root.0);
    eat(bvh.root.1);
    bvh.prim_ids.iter().for_each(|&x| eat(x));
    bvh.prims.iter().flatten().for_each(|f| eat(f.to_bits()));
    h
}

/// The builder's speed work must not change the tree it builds (and so the traversal order
/// and the image): the SAH tree of a fixed soup, large enough for the parallel binning of
/// the top levels, is pinned. A deliberate change of the builder updates the constants (and
/// says why in its commit); the midpoint tree is pinned too. So are both at leaf size 4, the
/// default until the leaves of five to eight triangles (2026-12-25), whose trees that change
/// left as they were.
#[test]
fn built_trees_are_pinned() {
    let shapes = soup(2024, 40_000);
    let pinned = |max_leaf_size: usize| {
        let opts = BuildOptions { max_leaf_size, ..BuildOptions::default() };
        let sah = Bvh::build(&shapes, &opts);
        let mid = Bvh::build(&shapes, &BuildOptions { split: SplitMethod::Midpoint, ..opts });
        (fingerprint(&sah), fingerprint(&mid))
    };
    assert_eq!(BuildOptions::default().max_leaf_size, 8);
    let got = pinned(8);
    assert_eq!(got, (0x4077_cc73_55ae_178e, 0xf4fb_f1d3_7c60_6b7e), "fingerprints {got:#x?}");
    let got = pinned(4);
    assert_eq!(got, (0x170f_d751_8b7e_781b, 0xfff6_91b9_7ef8_31b2), "fingerprints at leaf size 4 {got:#x?}");
}

/// The tree does not depend on how many threads build it: the parallel parts (references,
/// binning, the two halves of large ranges, the collapse's plan and its emission) write the
/// same nodes in the same places.
#[test]
fn trees_do_not_depend_on_the_thread_count() {
    let shapes = soup(2024, 40_000);
    let build = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| fingerprint(&Bvh::build(&shapes, &BuildOptions::default())))
    };
    let one = build(1);
    assert_eq!(build(2), one);
    assert_eq!(build(5), one);
}

/// Long, thin triangles across the unit cube in random directions (like the beams, wires
/// and floor strips of an architectural model), and small ones among them.
fn slivers(seed: u64, n: usize) -> Vec<Shape> {
    let mut rng = Pcg32::new(seed, 11);
    (0..n)
        .map(|i| {
            let p = rand_vec(&mut rng);
            if i % 8 != 0 {
                return Shape::Triangle([p, p + 0.02 * rand_vec(&mut rng), p + 0.02 * rand_vec(&mut rng)]);
            }
            let q = p + 0.5 * (rand_vec(&mut rng) - 0.5);
            let w = 0.003 * (rand_vec(&mut rng) - 0.5);
            Shape::Triangle([p, q, q + w])
        })
        .collect()
}

/// Nodes plus primitives visited per ray, for rays through the unit cube.
fn work_per_ray(bvh: &Bvh, n: usize) -> f64 {
    let mut rng = Pcg32::new(19, 2);
    let mut counters = crate::TraversalCounters::default();
    for _ in 0..n {
        let o = rand_vec(&mut rng);
        let d = rand_vec(&mut rng) - 0.5;
        let _ = bvh.intersect_counted(&pathtracer_math::Ray::new(o, d), &mut counters);
    }
    (counters.nodes + counters.prims) as f64 / n as f64
}

/// Spatial splits pay where object splits cannot separate long triangles: on slivers the
/// SBVH cuts references (more references than primitives, within the budget, which
/// `check` enforces), its tree has a lower SAH cost and rays do less work, and it agrees
/// with brute force. On compact small triangles it changes little.
#[test]
fn spatial_splits_pay_on_long_thin_triangles() {
    let shapes = slivers(5, 3000);
    let sbvh_opts = BuildOptions { split: SplitMethod::Sbvh, ..BuildOptions::default() };
    let sah = Bvh::build(&shapes, &BuildOptions::default());
    let sbvh = Bvh::build(&shapes, &sbvh_opts);
    check(&shapes, &sbvh, sbvh_opts.max_leaf_size, SplitMethod::Sbvh);
    let (a, b) = (sah.stats(), sbvh.stats());
    let (wa, wb) = (work_per_ray(&sah, 20_000), work_per_ray(&sbvh, 20_000));
    eprintln!("SAH: cost {} work {wa}; SBVH: cost {} work {wb}, {} references", a.sah_cost, b.sah_cost, b.prims);
    assert!(b.prims > a.prims + a.prims / 20, "spatial splits cut references: {} of {}", b.prims, a.prims);
    assert!(b.sah_cost < 0.9 * a.sah_cost, "SAH cost {} vs {}", b.sah_cost, a.sah_cost);
    assert!(wb < 0.85 * wa, "work per ray {wb} vs {wa}");
    let brute = crate::BruteForce::new(&shapes);
    let mut rng = Pcg32::new(3, 3);
    for _ in 0..5000 {
        let ray = pathtracer_math::Ray::new(rand_vec(&mut rng), rand_vec(&mut rng) - 0.5);
        let (got, want) = (sbvh.intersect(&ray), brute.intersect(&ray));
        assert_eq!(got.map(|h| h.prim), want.map(|h| h.prim), "{ray:?}");
        assert_eq!(got.map(|h| h.t), want.map(|h| h.t), "{ray:?}");
        assert_eq!(sbvh.occluded(&ray), brute.occluded(&ray), "{ray:?}");
    }
    // Small compact triangles: few references are cut.
    let compact = soup(8, 3000);
    let c = Bvh::build(&compact, &sbvh_opts);
    check(&compact, &c, sbvh_opts.max_leaf_size, SplitMethod::Sbvh);
    let valid = compact.iter().filter(|s| s.is_valid()).count();
    assert!(c.len() < valid + valid / 5, "{} references of {valid}", c.len());
}

/// The SBVH does not depend on the thread count either (the reference budget is shared out
/// by sizes, not by which thread gets there first), and its tree is pinned like the others.
#[test]
fn spatial_split_trees_are_pinned_and_do_not_depend_on_the_thread_count() {
    let mut shapes = slivers(6, 12_000);
    shapes.extend(soup(7, 12_000));
    let opts = BuildOptions { split: SplitMethod::Sbvh, ..BuildOptions::default() };
    let build = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| fingerprint(&Bvh::build(&shapes, &opts)))
    };
    let one = build(1);
    assert_eq!(build(2), one);
    assert_eq!(build(3), one);
    assert_eq!(one, 0x75b1_68c2_9994_8fb0, "fingerprint {one:#x}");
    // At leaf size 4, the tree of before the leaves of five to eight triangles.
    let four = Bvh::build(&shapes, &BuildOptions { max_leaf_size: 4, ..opts });
    assert_eq!(fingerprint(&four), 0xb2ef_4521_6ffa_651e, "fingerprint at leaf size 4 {:#x}", fingerprint(&four));
}
