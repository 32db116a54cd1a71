//! Ray–primitive intersection and the bounding volume hierarchy of the pathtracer.
//!
//! - [`intersect_triangle`]: the watertight test of Woop, Benthin and Wald (JCGT 2013); both
//!   faces, no gaps along shared edges, degenerate triangles never hit.
//! - [`intersect_sphere`]: the cancellation-free quadratic of pbrt-v4 / *Ray Tracing Gems* ch. 7.
//! - [`Bvh`]: an 8-wide BVH over [`Shape`]s (triangles and spheres mixed), built as a binary
//!   tree with a binned SAH or midpoint splits and collapsed to eight children per node,
//!   traversed iteratively with an 8-wide SIMD box test (AVX2 where the CPU has it, two SSE
//!   passes otherwise: [`SimdPath`]) and a 4-wide SIMD watertight test over the triangles of a
//!   leaf. [`BruteForce`] is the reference.
//!
//! # Conventions
//! - A [`Ray`](pathtracer_math::Ray) covers `t_min < t < t_max` (both exclusive); every query
//!   returns `t` strictly inside. There is no self-intersection epsilon: spawn secondary rays
//!   with an offset origin or a positive `t_min`.
//! - [`Hit::prim`] is the index into the slice given to [`Bvh::build`]; for a triangle
//!   `(u, v)` are the barycentrics of `v1` and `v2`, so `p = (1 − u − v)·v0 + u·v1 + v·v2`;
//!   for a sphere `u = v = 0`.
//! - Invalid shapes (degenerate triangles, spheres with `radius <= 0`, non-finite coordinates;
//!   see [`Shape::is_valid`]) are never hit; the BVH leaves them out.
//!
//! # Layout
//! - **Nodes**: 256 bytes each (`#[repr(C, align(64))]`, four cache lines), one flat
//!   depth-first `Vec` of interior nodes. A node holds the boxes of its up to eight children as
//!   structure of arrays (`bounds: [[f32; 8]; 6]`: min x, y, z then max x, y, z, one lane per
//!   child; 192 bytes), then `child: [u32; 8]` and `meta: [u32; 8]`. `meta = 0`: the child is
//!   the interior node `child`; `meta = count (1..=16) | spheres flag`: the child is a leaf of
//!   the primitives `child .. child + count`; `meta = u32::MAX`: unused slot, with an inverted
//!   box that no ray enters. A tree of a single leaf has no node at all (the root is kept as
//!   such a `(child, meta)` pair, next to the scene bounds).
//! - **Primitives**: packed in leaf order, 36 bytes each, every coordinate exactly as given (so
//!   the watertight test sees the same inputs as [`intersect_triangle`] and returns
//!   bit-identical hits). A leaf of triangles only is stored for the SIMD leaf tests: in
//!   groups of eight triangles, each group as nine rows (`v0.x`, `v1.x`, `v2.x`, `v0.y`, …
//!   `v2.z`) of one float per triangle, so each row is one load with no transposition (one
//!   eight-lane load on the AVX2 paths for a group of five to eight, one four-lane load per
//!   half of a row otherwise). A leaf holding a sphere keeps
//!   one record per primitive: a triangle's three vertices, or a sphere as centre, radius and a
//!   NaN marker. One record of padding follows the last leaf. A `u32` map back to the input
//!   indices is read once per query, for the final hit. With the default options the dragon
//!   (100k triangles) takes about 52.8 bytes per triangle in all: ~12.8 for nodes, 36 + 4 for
//!   primitives and ids (with leaves of at most four, 17.5 for nodes; the greedy collapse of
//!   earlier versions left the nodes near the leaves half empty: ~27 for nodes, 67 in all).
//!
//! # Traversal
//! A fixed stack of `(child, meta, entry distance)` (seven entries per level, in three arrays;
//! occlusion queries leave the distances unwritten). At an interior node the ray is tested
//! against the eight child boxes at once (each plane's distance as `(o − plane)·(−1/d)`, the
//! textbook value's bits with the row read as a memory operand): one 8-lane AVX pass on x86-64
//! CPUs with AVX2 (detected at run time with `is_x86_feature_detected!`; the whole traversal
//! loop is compiled again with `#[target_feature(enable = "avx2,popcnt")]`, once for each of
//! the eight octants of ray directions, so that the rows of the near and far planes are
//! constants; a query picks its octant from the signs of the direction; on CPUs with AVX-512
//! the same loop is compiled once more with AVX-512 F/VL/BW/DQ enabled, for its 32 registers
//! and EVEX forms), two 4-lane SSE passes on other x86-64 CPUs (SSE2 is always there), an
//! equivalent scalar loop elsewhere. They do the same operations in the same order (no FMA),
//! so they return the same bits;
//! the tests check the kernels against each other and every path of whole trees against brute
//! force, and the AVX2 and baseline traversals return bit-identical hits (primitive, `t`, `u`,
//! `v`) on every test ray: the image does not depend on the path. Closest-hit queries visit
//! the children entered nearest entry distance first and push the others farthest first, in the
//! order of a 32-bit key per child (the distance's bits, the lane breaking near ties), which
//! the AVX2 path sorts with an 8-lane sorting network and pushes with vector stores; `t_max`
//! shrinks as hits are found and popped nodes entered beyond it are skipped. Occlusion queries
//! do no sorting at all (descend into the first child entered, push the others, no distance
//! check on pop) and stop at the first hit.
//!
//! A leaf of triangles is tested a group at a time: eight triangles with AVX2 (a group of five
//! to eight on the AVX2 and AVX-512 paths), four with SSE (smaller groups, and every group on
//! the baseline path, as two halves). Each row of a group is one load into a
//! structure-of-arrays register and the watertight test runs on the lanes with the scalar
//! test's operations in the same order, so `t`, `u`, `v` are bit-identical to
//! [`intersect_triangle`]'s. A group in which some edge function is
//! exactly zero (a ray through an edge or a vertex) is redone with the scalar test and its
//! `f64` re-evaluation, keeping the test watertight. Leaves holding spheres, and every leaf off
//! x86-64, use the scalar tests one primitive at a time. The SIMD and scalar leaf tests are
//! checked against each other bit for bit in the tests.
//!
//! # Build
//! The binary tree is built first, with binned SAH (or midpoint) splits. Primitive references
//! are 32 bytes, two rows of four `f32` (box min and max; the input index rides in the fourth
//! lane), so box unions and the bin of a centroid are a few 4-lane (SSE) operations. Each range
//! carries its bounds and centroid bounds, and the two-sided partition that splits a range
//! accumulates those of its halves, so a level costs one binning pass and one partition pass.
//! Ranges of fewer than [`BuildOptions::buckets`] primitives are binned with
//! `max(count, 4)` bins (the sweep over the bins dominated the cost of the many small ranges
//! near the leaves; the SAH cost of the trees is unchanged to 0.1 %); ranges of one or two
//! primitives that may be a leaf are one without binning (a split always costs more), and
//! ranges of three or four that may be a leaf try every split into two sets instead of bins.
//! A range of at least 4096 primitives is split on the calling thread (its bins filled in
//! parallel chunks when it holds at least 16k) and its two halves built in parallel with
//! `rayon::join`, bounded by the tree depth; smaller ranges are built on one thread with an
//! explicit work stack. The whole binary tree is written into one array of `2n − 1` nodes for
//! `n` primitives, each parallel half into its own part (relative child offsets, so the gaps a
//! subtree leaves unused cost nothing but memory). The binary tree is then collapsed into 8-wide
//! nodes by the dynamic program of Ylitie, Karras and Laine (2017): for every binary node and
//! every number of slots from one to eight, the least SAH cost of its subtree (a leaf of all its
//! primitives when they fit in one, an 8-wide node, or its children sharing the slots), so nodes
//! fill their slots where that pays and small subtrees become one leaf. The binary leaves hold
//! at most four primitives; the collapse merges them into leaves of up to
//! [`BuildOptions::max_leaf_size`] (default 8), pricing a group of five to eight at 1.5 times
//! one of four, and only where the leaf's box is at most twice its largest binary leaf's (so
//! the walls of a room do not become one leaf that every ray in it tests). The nodes are then
//! emitted depth first, large subtrees in parallel (the program also counts the nodes each
//! subtree emits, so each gets its own part of the array), and each leaf's records are laid
//! out for the leaf tests as the emission makes the leaf. The build's large arrays ask the
//! OS for transparent huge pages before they are first written (fewer page faults).
//! Nothing in the build depends on the number of threads: the tree is the same on any.
//!
//! # Example
//! ```
//! use pathtracer_accel::{BuildOptions, Bvh, Shape};
//! use pathtracer_math::{Ray, Vec3};
//!
//! let shapes = [
//!     Shape::Triangle([Vec3::new(-1.0, -1.0, 5.0), Vec3::new(1.0, -1.0, 5.0), Vec3::new(0.0, 1.0, 5.0)]),
//!     Shape::Sphere { center: Vec3::new(0.0, 0.0, 10.0), radius: 1.0 },
//! ];
//! let bvh = Bvh::build(&shapes, &BuildOptions::default());
//! let hit = bvh.intersect(&Ray::new(Vec3::ZERO, Vec3::Z)).unwrap();
//! assert_eq!((hit.prim, hit.t), (0, 5.0));
//! // Shadow ray that stops before the triangle.
//! assert!(!bvh.occluded(&Ray::with_interval(Vec3::ZERO, Vec3::Z, 0.0, 4.0)));
//! // Behind the triangle, the sphere.
//! let hit = bvh.intersect(&Ray::new(Vec3::new(0.0, 0.0, 6.0), Vec3::Z)).unwrap();
//! assert_eq!((hit.prim, hit.t), (1, 3.0));
//! ```
#![warn(missing_docs)]

mod brute;
mod build;
mod bvh;
mod leaf;
mod levels;
mod order;
mod pages;
pub mod rayset;
mod shape;
mod simd;
mod sphere;
mod triangle;

pub use brute::BruteForce;
pub use bvh::{BuildOptions, Bvh, BvhStats, Hit, MAX_LEAF_SIZE, SimdPath, SplitMethod, TraversalCounters};
pub use shape::Shape;
pub use sphere::intersect_sphere;
pub use triangle::intersect_triangle;

#[cfg(test)]
mod structure_tests;
