//! Warps from the unit square to other domains, each with its density.
//!
//! Densities are with respect to the target domain's natural measure: area for disks, solid
//! angle for directions. Directions are in a local frame whose z axis is the normal.
use glam::{Vec2, Vec3};
use std::f32::consts::{FRAC_1_PI, FRAC_PI_2, FRAC_PI_4};

/// Shirley–Chiu concentric map of `[0,1)²` onto the unit disk (uniform by area).
#[must_use]
pub fn square_to_uniform_disk_concentric(u: Vec2) -> Vec2 {
    let o = 2.0 * u - Vec2::ONE;
    if o.x == 0.0 && o.y == 0.0 {
        return Vec2::ZERO;
    }
    let (r, theta) =
        if o.x.abs() > o.y.abs() { (o.x, FRAC_PI_4 * (o.y / o.x)) } else { (o.y, FRAC_PI_2 - FRAC_PI_4 * (o.x / o.y)) };
    r * Vec2::new(theta.cos(), theta.sin())
}

/// Cosine-weighted directions on the hemisphere z > 0 (Malley's method).
#[must_use]
pub fn square_to_cosine_hemisphere(u: Vec2) -> Vec3 {
    let d = square_to_uniform_disk_concentric(u);
    let z = (1.0 - d.length_squared()).max(0.0).sqrt();
    Vec3::new(d.x, d.y, z)
}

/// Density of [`square_to_cosine_hemisphere`] per unit solid angle: cos θ / π.
#[must_use]
pub fn square_to_cosine_hemisphere_pdf(w: Vec3) -> f32 {
    if w.z > 0.0 { w.z * FRAC_1_PI } else { 0.0 }
}

/// Uniform directions on the hemisphere z > 0.
#[must_use]
pub fn square_to_uniform_hemisphere(u: Vec2) -> Vec3 {
    let z = u.x;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = std::f32::consts::TAU * u.y;
    Vec3::new(r * phi.cos(), r * phi.sin(), z)
}

/// Density of [`square_to_uniform_hemisphere`] per unit solid angle: 1 / 2π.
#[must_use]
pub fn square_to_uniform_hemisphere_pdf(w: Vec3) -> f32 {
    if w.z >= 0.0 { 0.5 * FRAC_1_PI } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Pcg32;

    /// Mean of cos θ over the warp's samples against its closed form, and the pdf integrating
    /// to one (Monte Carlo over uniform directions).
    #[test]
    fn cosine_hemisphere_has_the_right_moments() {
        let mut r = Pcg32::new(5, 9);
        let n = 200_000;
        let (mut sum_z, mut sum_pdf) = (0.0f64, 0.0f64);
        for _ in 0..n {
            let w = square_to_cosine_hemisphere(Vec2::new(r.next_f32(), r.next_f32()));
            assert!((w.length() - 1.0).abs() < 1e-5 && w.z >= 0.0);
            sum_z += f64::from(w.z);
            let v = square_to_uniform_hemisphere(Vec2::new(r.next_f32(), r.next_f32()));
            sum_pdf += f64::from(square_to_cosine_hemisphere_pdf(v) / square_to_uniform_hemisphere_pdf(v));
        }
        // E[cos θ] under cos θ/π is 2/3 (σ ≈ 0.24, so the standard error is ~5e-4).
        assert!((sum_z / f64::from(n) - 2.0 / 3.0).abs() < 3e-3, "{}", sum_z / f64::from(n));
        assert!((sum_pdf / f64::from(n) - 1.0).abs() < 5e-3, "{}", sum_pdf / f64::from(n));
    }

    #[test]
    fn concentric_disk_stays_inside_and_is_area_uniform() {
        let mut r = Pcg32::new(1, 1);
        let n = 100_000;
        let mut inner = 0;
        for _ in 0..n {
            let p = square_to_uniform_disk_concentric(Vec2::new(r.next_f32(), r.next_f32()));
            assert!(p.length() <= 1.0 + 1e-6);
            inner += usize::from(p.length() < 0.5);
        }
        // A quarter of the area lies within radius 1/2 (σ of the fraction ≈ 0.0014).
        let f = inner as f64 / f64::from(n);
        assert!((f - 0.25).abs() < 0.007, "{f}");
    }
}
