//! Rays.
use glam::Vec3;

/// A ray: the points `o + t·d` for `t_min < t < t_max`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Origin.
    pub o: Vec3,
    /// Direction (unit length for every ray the renderer traces).
    pub d: Vec3,
    /// Start of the valid interval (exclusive).
    pub t_min: f32,
    /// End of the valid interval (exclusive); `f32::INFINITY` for an unbounded ray.
    pub t_max: f32,
}

impl Ray {
    /// A ray over `(0, ∞)`.
    #[inline]
    #[must_use]
    pub fn new(o: Vec3, d: Vec3) -> Self {
        Self { o, d, t_min: 0.0, t_max: f32::INFINITY }
    }

    /// A ray over `(t_min, t_max)`.
    #[inline]
    #[must_use]
    pub fn with_interval(o: Vec3, d: Vec3, t_min: f32, t_max: f32) -> Self {
        Self { o, d, t_min, t_max }
    }

    /// The point at parameter `t`.
    #[inline]
    #[must_use]
    pub fn at(&self, t: f32) -> Vec3 {
        self.o + t * self.d
    }
}
