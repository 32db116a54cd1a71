//! The reference aggregate: test every primitive.
use crate::bvh::Hit;
use crate::shape::Shape;
use pathtracer_math::Ray;

/// Intersects rays with every shape of a slice, in order. `O(n)` per ray: a reference for
/// tests and a fallback for tiny scenes. Answers exactly what [`Bvh`](crate::Bvh) answers,
/// up to ties between primitives hit at the same `t`.
#[derive(Clone, Copy, Debug)]
pub struct BruteForce<'a> {
    shapes: &'a [Shape],
}

impl<'a> BruteForce<'a> {
    /// Wraps `shapes` (no preprocessing).
    #[must_use]
    pub fn new(shapes: &'a [Shape]) -> Self {
        Self { shapes }
    }

    /// The closest hit with `t` in `(ray.t_min, ray.t_max)`; on exact ties the lowest index wins.
    #[must_use]
    pub fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let mut r = *ray;
        let mut best = None;
        for (i, s) in self.shapes.iter().enumerate() {
            if let Some((t, u, v)) = s.intersect(&r) {
                r.t_max = t;
                best = Some(Hit { t, prim: i as u32, u, v, order: i as u32 });
            }
        }
        best
    }

    /// Whether any shape is hit with `t` in `(ray.t_min, ray.t_max)`.
    #[must_use]
    pub fn occluded(&self, ray: &Ray) -> bool {
        self.shapes.iter().any(|s| s.intersect(ray).is_some())
    }
}
