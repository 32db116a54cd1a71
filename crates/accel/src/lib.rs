//! Ray–primitive intersection and the bounding volume hierarchy of the pathtracer.
//!
//! - [`intersect_triangle`]: the watertight test of Woop, Benthin and Wald (JCGT 2013); both
//!   faces, no gaps along shared edges, degenerate triangles never hit.
//! - [`intersect_sphere`]: the cancellation-free quadratic of pbrt-v4 / *Ray Tracing Gems* ch. 7.
//! - [`Bvh`]: a binary BVH over [`Shape`]s (triangles and spheres mixed), built with a binned
//!   SAH or midpoint splits, traversed iteratively. [`BruteForce`] is the reference.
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
//! Nodes are 32 bytes (`#[repr(C)]`: `min: [f32; 3]`, `offset: u32`, `max: [f32; 3]`,
//! `count: u16`, `axis: u8`, pad) in one depth-first `Vec`: an interior node's first child is
//! the next node and `offset` is the second child; a leaf's primitives are the contiguous range
//! `offset .. offset + count` of a leaf-ordered copy of the shapes, next to a map back to the
//! input indices. Traversal keeps a fixed 64-entry stack of `(node, entry distance)`, visits
//! the near child first (by the sign of the direction on the node's split axis), shrinks
//! `t_max` as hits are found, and skips popped nodes entered beyond it.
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
mod sphere;
mod triangle;

pub use brute::BruteForce;
pub use bvh::{BuildOptions, Bvh, BvhStats, Hit, MAX_LEAF_SIZE, SplitMethod, TraversalCounters};
pub use shape::Shape;
pub use sphere::intersect_sphere;
pub use triangle::intersect_triangle;

#[cfg(test)]
mod structure_tests;
