//! Ray–primitive intersection and the bounding volume hierarchy of the pathtracer.
//!
//! - [`intersect_triangle`]: the watertight test of Woop, Benthin and Wald (JCGT 2013); both
//!   faces, no gaps along shared edges, degenerate triangles never hit.
//! - [`intersect_sphere`]: the cancellation-free quadratic of pbrt-v4 / *Ray Tracing Gems* ch. 7.
//! - [`Bvh`]: a 4-wide BVH over [`Shape`]s (triangles and spheres mixed), built as a binary
//!   tree with a binned SAH or midpoint splits and collapsed to four children per node,
//!   traversed iteratively with a 4-wide SIMD box test. [`BruteForce`] is the reference.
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
//! - **Nodes**: 128 bytes each (`#[repr(C, align(64))]`, two cache lines), one flat
//!   depth-first `Vec` of interior nodes. A node holds the boxes of its up to four children as
//!   structure of arrays (`bounds: [[f32; 4]; 6]`: min x, y, z then max x, y, z, one lane per
//!   child; 96 bytes), then `child: [u32; 4]` and `meta: [u32; 4]`. `meta = 0`: the child is
//!   the interior node `child`; `meta = count (1..=16) | spheres flag`: the child is a leaf of
//!   the primitives `child .. child + count`; `meta = u32::MAX`: unused slot, with an inverted
//!   box that no ray enters. A tree of a single leaf has no node at all (the root is kept as
//!   such a `(child, meta)` pair, next to the scene bounds).
//! - **Primitives**: packed in leaf order, 36 bytes each: a triangle's three vertices exactly as
//!   given (so the watertight test sees the same inputs as [`intersect_triangle`] and returns
//!   bit-identical hits), or a sphere as centre, radius and a NaN marker (looked for only in
//!   leaves flagged as holding spheres). A `u32` map back to the input indices is read once
//!   per query, for the final hit. With the default options the dragon (100k triangles) takes
//!   about 60 bytes per triangle in all: ~20 for nodes, 36 + 4 for primitives and ids.
//!
//! # Traversal
//! A fixed stack of `(child, meta, entry distance)` (three entries per level). At an interior
//! node the ray is tested against the four child boxes at once (SSE on x86-64, where SSE2 is
//! always available; an equivalent scalar loop elsewhere, checked bit for bit against it in the
//! tests); the children entered are visited nearest entry distance first, the others pushed
//! farthest first. Leaves test their primitives one by one (the scalar watertight test);
//! `t_max` shrinks as hits are found and popped nodes entered beyond it are skipped. Occlusion
//! queries stop at the first hit.
//!
//! # Build
//! The binary tree is built first: bounds and centroids of the primitives in parallel (rayon),
//! then binned SAH (or midpoint) splits. A range of at least 4096 primitives is split on the
//! calling thread and its two halves built in parallel with `rayon::join`, bounded by the
//! tree depth; smaller ranges are built on one thread with an explicit work stack. Subtree
//! node arrays use relative child offsets, so the halves are simply concatenated. The binary
//! tree is then collapsed into 4-wide nodes (each node repeatedly opens its largest-area
//! interior child) with another explicit stack.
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
mod shape;
mod simd;
mod sphere;
mod triangle;

pub use brute::BruteForce;
pub use bvh::{BuildOptions, Bvh, BvhStats, Hit, MAX_LEAF_SIZE, SplitMethod, TraversalCounters};
pub use shape::Shape;
pub use sphere::intersect_sphere;
pub use triangle::intersect_triangle;

#[cfg(test)]
mod structure_tests;
