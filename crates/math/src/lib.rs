//! Geometry and numeric building blocks shared by every stage of the pathtracer.
//!
//! # Conventions
//! - World space is right-handed and **Y up** (COLLADA `Z_UP` scenes are converted on load; see
//!   `pathtracer-scene`).
//! - Rendering works in `f32` ([`Vec3`]); loaders compose transforms in `f64` and round once.
//! - A [`Ray`] is the set of points `o + t·d` with `t_min < t < t_max`; `d` need not be unit
//!   length, but every ray the renderer makes has a unit direction, so `t` is a distance.
//! - Radiance and colours are linear RGB.
//!
//! # Example
//! ```
//! use pathtracer_math::{Bounds3, Ray, Vec3};
//! let mut b = Bounds3::EMPTY;
//! b.grow(Vec3::ZERO);
//! b.grow(Vec3::ONE);
//! let ray = Ray::new(Vec3::new(0.5, 0.5, -1.0), Vec3::Z);
//! assert!(b.intersect_p(&ray).is_some());
//! ```
#![warn(missing_docs)]

mod bounds;
mod frame;
mod ray;
mod rng;
#[cfg(any(test, feature = "testing"))]
pub mod testing;
pub mod warp;

pub use bounds::Bounds3;
pub use frame::Frame;
pub use glam::{DMat4, DVec3, DVec4, Mat3, Vec2, Vec3, Vec3A, Vec4};
pub use ray::Ray;
pub use rng::{Pcg32, hash_u64};

/// Luminance of a linear Rec.709/sRGB colour (the weights CS184 and Mitsuba use).
#[inline]
#[must_use]
pub fn luminance(c: Vec3) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}
