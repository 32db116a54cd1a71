//! Axis-aligned bounding boxes.
use crate::Ray;
use glam::Vec3;

/// An axis-aligned box `[min, max]`. [`Bounds3::EMPTY`] has `min > max` and contains nothing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds3 {
    /// Lower corner.
    pub min: Vec3,
    /// Upper corner.
    pub max: Vec3,
}

impl Default for Bounds3 {
    fn default() -> Self {
        Self::EMPTY
    }
}

impl Bounds3 {
    /// The empty box (the identity of [`Bounds3::union`]).
    pub const EMPTY: Self = Self { min: Vec3::splat(f32::INFINITY), max: Vec3::splat(f32::NEG_INFINITY) };

    /// The box spanned by two points.
    #[inline]
    #[must_use]
    pub fn from_points(a: Vec3, b: Vec3) -> Self {
        Self { min: a.min(b), max: a.max(b) }
    }

    /// Whether the box contains no point.
    #[inline]
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.min.x > self.max.x || self.min.y > self.max.y || self.min.z > self.max.z
    }

    /// Grows the box to contain `p`.
    #[inline]
    pub fn grow(&mut self, p: Vec3) {
        self.min = self.min.min(p);
        self.max = self.max.max(p);
    }

    /// The smallest box containing both.
    #[inline]
    #[must_use]
    pub fn union(&self, o: &Self) -> Self {
        Self { min: self.min.min(o.min), max: self.max.max(o.max) }
    }

    /// `max − min` (negative for the empty box).
    #[inline]
    #[must_use]
    pub fn extent(&self) -> Vec3 {
        self.max - self.min
    }

    /// The centre of the box.
    #[inline]
    #[must_use]
    pub fn centroid(&self) -> Vec3 {
        0.5 * (self.min + self.max)
    }

    /// Surface area (0 for the empty box).
    #[inline]
    #[must_use]
    pub fn surface_area(&self) -> f32 {
        if self.is_empty() {
            return 0.0;
        }
        let e = self.extent();
        2.0 * (e.x * e.y + e.y * e.z + e.z * e.x)
    }

    /// Index of the longest axis (0 = x, 1 = y, 2 = z).
    #[inline]
    #[must_use]
    pub fn max_axis(&self) -> usize {
        let e = self.extent();
        if e.x >= e.y && e.x >= e.z {
            0
        } else if e.y >= e.z {
            1
        } else {
            2
        }
    }

    /// Slab test: the parametric interval `(t0, t1)` where the ray is inside the box, clipped
    /// to the ray's own interval, or `None`. Zero direction components are handled (the
    /// reciprocal is ±∞ and the `NaN` of `0·∞` is discarded by `min`/`max`).
    #[must_use]
    pub fn intersect_p(&self, ray: &Ray) -> Option<(f32, f32)> {
        let inv = ray.d.recip();
        let ta = (self.min - ray.o) * inv;
        let tb = (self.max - ray.o) * inv;
        let t_near = ta.min(tb);
        let t_far = ta.max(tb);
        let t0 = ray.t_min.max(t_near.x).max(t_near.y).max(t_near.z);
        let t1 = ray.t_max.min(t_far.x).min(t_far.y).min(t_far.z);
        (t0 <= t1).then_some((t0, t1))
    }
}
