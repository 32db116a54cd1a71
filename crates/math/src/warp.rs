//! Warps from the unit square to other domains: for each, `square_to_*` (the warp), `*_pdf` (its
//! density) and, where a caller needs to go back, `invert_*` (the inverse map, so that
//! `invert(sample(u)) = u` up to rounding).
//!
//! Densities are with respect to the target domain's natural measure: area for disks and
//! triangles, solid angle for directions. Directions are in a local frame whose z axis is the
//! pole (the normal, or a cone's axis); φ is measured from +x towards +y.
//!
//! Every warp is tested by χ² against its density (`testing::chi2`, behind the `testing`
//! feature) and every inverse by a round trip.
use glam::{Vec2, Vec3};
use std::f32::consts::{FRAC_1_PI, FRAC_PI_2, FRAC_PI_4, PI, TAU};

/// φ ∈ [0, 1) as a fraction of a turn, of the direction or point `(x, y)`.
fn turn_fraction(x: f32, y: f32) -> f32 {
    let phi = y.atan2(x);
    let t = if phi < 0.0 { phi / TAU + 1.0 } else { phi / TAU };
    // −0 and tiny negative angles round to exactly 1.
    if t >= 1.0 { 0.0 } else { t }
}

/// Shirley–Chiu concentric map of `[0,1)²` onto the unit disk (uniform by area).
///
/// The angle is `π/4 · t` (or `π/2 − π/4 · t`) with `|t| ≤ 1`, so its sine and cosine come
/// from a short polynomial (`sin_cos_quarter`) instead of the general-range `sin`/`cos`,
/// several times cheaper; the points agree with the trigonometric map to within 2·10⁻⁷.
#[must_use]
#[inline]
pub fn square_to_uniform_disk_concentric(u: Vec2) -> Vec2 {
    let o = 2.0 * u - Vec2::ONE;
    if o.x == 0.0 && o.y == 0.0 {
        return Vec2::ZERO;
    }
    if o.x.abs() > o.y.abs() {
        let (s, c) = sin_cos_quarter(FRAC_PI_4 * (o.y / o.x));
        o.x * Vec2::new(c, s)
    } else {
        // cos(π/2 − x) = sin x and sin(π/2 − x) = cos x.
        let (s, c) = sin_cos_quarter(FRAC_PI_4 * (o.x / o.y));
        o.y * Vec2::new(s, c)
    }
}

/// `(sin x, cos x)` for `|x| ≤ π/4`, by the Taylor polynomials to degree 9 and 8 in Horner
/// form. Their truncation errors there are below 2·10⁻⁹ and 3·10⁻⁸, under half an ulp of
/// the results (`cos x ≥ 0.7`), so what remains is the rounding of the few operations: at
/// most 1.2·10⁻⁷ from the exact values (a test checks it over the whole interval).
#[inline]
fn sin_cos_quarter(x: f32) -> (f32, f32) {
    let x2 = x * x;
    let sin = x * (1.0 + x2 * (-1.0 / 6.0 + x2 * (1.0 / 120.0 + x2 * (-1.0 / 5040.0 + x2 * (1.0 / 362_880.0)))));
    let cos = 1.0 + x2 * (-0.5 + x2 * (1.0 / 24.0 + x2 * (-1.0 / 720.0 + x2 * (1.0 / 40_320.0))));
    (sin, cos)
}

/// Density of [`square_to_uniform_disk_concentric`] per unit area: 1/π inside the disk.
#[must_use]
#[inline]
pub fn square_to_uniform_disk_concentric_pdf(p: Vec2) -> f32 {
    if p.length_squared() <= 1.0 { FRAC_1_PI } else { 0.0 }
}

/// Inverse of [`square_to_uniform_disk_concentric`] (Shirley and Chiu 1997, §3).
#[must_use]
#[inline]
pub fn invert_uniform_disk_concentric(p: Vec2) -> Vec2 {
    let r = p.length();
    let mut phi = p.y.atan2(p.x);
    if phi < -FRAC_PI_4 {
        phi += TAU;
    }
    // The square's point (a, b) ∈ [−1, 1]², by the quadrant of the disk point.
    let (a, b) = if phi < FRAC_PI_4 {
        (r, phi * r / FRAC_PI_4)
    } else if phi < 3.0 * FRAC_PI_4 {
        (-(phi - FRAC_PI_2) * r / FRAC_PI_4, r)
    } else if phi < 5.0 * FRAC_PI_4 {
        (-r, -(phi - PI) * r / FRAC_PI_4)
    } else {
        ((phi - 3.0 * FRAC_PI_2) * r / FRAC_PI_4, -r)
    };
    Vec2::new(0.5 * (a + 1.0), 0.5 * (b + 1.0))
}

/// Polar map of `[0,1)²` onto the unit disk (uniform by area): r = √u.x, φ = 2π u.y. Unlike
/// the concentric map it tears the square apart at φ = 0; Heitz's visible-normal sampling
/// squashes its y coordinate, which needs the polar form.
#[must_use]
#[inline]
pub fn square_to_uniform_disk_polar(u: Vec2) -> Vec2 {
    let r = u.x.sqrt();
    let phi = TAU * u.y;
    Vec2::new(r * phi.cos(), r * phi.sin())
}

/// Density of [`square_to_uniform_disk_polar`] per unit area: 1/π inside the disk.
#[must_use]
#[inline]
pub fn square_to_uniform_disk_polar_pdf(p: Vec2) -> f32 {
    square_to_uniform_disk_concentric_pdf(p)
}

/// Inverse of [`square_to_uniform_disk_polar`].
#[must_use]
#[inline]
pub fn invert_uniform_disk_polar(p: Vec2) -> Vec2 {
    Vec2::new(p.length_squared(), turn_fraction(p.x, p.y))
}

/// Uniform directions on the unit sphere: z = 1 − 2u.x, φ = 2π u.y.
#[must_use]
#[inline]
pub fn square_to_uniform_sphere(u: Vec2) -> Vec3 {
    let z = 1.0 - 2.0 * u.x;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = TAU * u.y;
    Vec3::new(r * phi.cos(), r * phi.sin(), z)
}

/// Density of [`square_to_uniform_sphere`] per unit solid angle: 1/4π.
#[must_use]
#[inline]
pub fn square_to_uniform_sphere_pdf(_w: Vec3) -> f32 {
    1.0 / (4.0 * PI)
}

/// Inverse of [`square_to_uniform_sphere`] for a unit direction.
#[must_use]
#[inline]
pub fn invert_uniform_sphere(w: Vec3) -> Vec2 {
    Vec2::new(0.5 * (1.0 - w.z), turn_fraction(w.x, w.y))
}

/// Uniform directions on the hemisphere z > 0: z = u.x, φ = 2π u.y.
#[must_use]
#[inline]
pub fn square_to_uniform_hemisphere(u: Vec2) -> Vec3 {
    let z = u.x;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = TAU * u.y;
    Vec3::new(r * phi.cos(), r * phi.sin(), z)
}

/// Density of [`square_to_uniform_hemisphere`] per unit solid angle: 1 / 2π.
#[must_use]
#[inline]
pub fn square_to_uniform_hemisphere_pdf(w: Vec3) -> f32 {
    if w.z >= 0.0 { 0.5 * FRAC_1_PI } else { 0.0 }
}

/// Inverse of [`square_to_uniform_hemisphere`] for a unit direction with z ≥ 0.
#[must_use]
#[inline]
pub fn invert_uniform_hemisphere(w: Vec3) -> Vec2 {
    Vec2::new(w.z, turn_fraction(w.x, w.y))
}

/// Cosine-weighted directions on the hemisphere z > 0 (Malley's method: the concentric disk
/// lifted onto the hemisphere).
#[must_use]
#[inline]
pub fn square_to_cosine_hemisphere(u: Vec2) -> Vec3 {
    let d = square_to_uniform_disk_concentric(u);
    let z = (1.0 - d.length_squared()).max(0.0).sqrt();
    Vec3::new(d.x, d.y, z)
}

/// Density of [`square_to_cosine_hemisphere`] per unit solid angle: cos θ / π.
#[must_use]
#[inline]
pub fn square_to_cosine_hemisphere_pdf(w: Vec3) -> f32 {
    if w.z > 0.0 { w.z * FRAC_1_PI } else { 0.0 }
}

/// Inverse of [`square_to_cosine_hemisphere`] for a unit direction with z ≥ 0.
#[must_use]
#[inline]
pub fn invert_cosine_hemisphere(w: Vec3) -> Vec2 {
    invert_uniform_disk_concentric(Vec2::new(w.x, w.y))
}

/// Uniform directions in the cone of directions within θ_max of +z, given cos θ_max:
/// cos θ = 1 − u.x (1 − cos θ_max), φ = 2π u.y.
#[must_use]
#[inline]
pub fn square_to_uniform_cone(u: Vec2, cos_max: f32) -> Vec3 {
    let cos_t = 1.0 - u.x * (1.0 - cos_max);
    let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
    let phi = TAU * u.y;
    Vec3::new(sin_t * phi.cos(), sin_t * phi.sin(), cos_t)
}

/// Density of [`square_to_uniform_cone`] per unit solid angle: 1 / (2π (1 − cos θ_max)) inside
/// the cone, 0 outside.
#[must_use]
#[inline]
pub fn square_to_uniform_cone_pdf(w: Vec3, cos_max: f32) -> f32 {
    if w.z >= cos_max { 1.0 / (TAU * (1.0 - cos_max)) } else { 0.0 }
}

/// Inverse of [`square_to_uniform_cone`] for a unit direction inside the cone.
#[must_use]
#[inline]
pub fn invert_uniform_cone(w: Vec3, cos_max: f32) -> Vec2 {
    Vec2::new((1.0 - w.z) / (1.0 - cos_max), turn_fraction(w.x, w.y))
}

/// Uniform points of a triangle, as barycentrics `(b0, b1, b2)` of its vertices (the
/// square-root parametrisation): with s = √u.x, `(1 − s, s·u.y, s·(1 − u.y))`.
#[must_use]
#[inline]
pub fn square_to_uniform_triangle(u: Vec2) -> Vec3 {
    let s = u.x.sqrt();
    Vec3::new(1.0 - s, u.y * s, s * (1.0 - u.y))
}

/// Density of [`square_to_uniform_triangle`] per unit area of the barycentric plane `(b1, b2)`:
/// 2 inside the triangle `b1, b2 ≥ 0, b1 + b2 ≤ 1` (a triangle of area A has density 1/A).
#[must_use]
#[inline]
pub fn square_to_uniform_triangle_pdf(b: Vec3) -> f32 {
    if b.y >= 0.0 && b.z >= 0.0 && b.y + b.z <= 1.0 { 2.0 } else { 0.0 }
}

/// Inverse of [`square_to_uniform_triangle`].
#[must_use]
#[inline]
pub fn invert_uniform_triangle(b: Vec3) -> Vec2 {
    let s = 1.0 - b.x;
    Vec2::new(s * s, if s > 0.0 { b.y / s } else { 0.0 })
}

/// The point of `[0, 1]` where the CDF of the linear density ∝ `(1 − x)·a + x·b` (`a, b ≥ 0`,
/// not both zero) reaches `u`: the root of `a·x + (b − a)·x²/2 = u·(a + b)/2` in the form
/// that does not cancel, `u·(a + b) / (a + √((1 − u)·a² + u·b²))`.
#[must_use]
#[inline]
pub fn sample_linear(u: f32, a: f32, b: f32) -> f32 {
    let den = a + ((1.0 - u) * a * a + u * b * b).sqrt();
    if den > 0.0 { (u * (a + b) / den).min(1.0) } else { u }
}

/// Bilinear interpolation on the unit square of the corner values `w = [w00, w10, w01, w11]`
/// (`w10` at `(1, 0)`, `w01` at `(0, 1)`).
#[must_use]
#[inline]
pub fn bilerp(p: Vec2, w: [f32; 4]) -> f32 {
    (1.0 - p.y) * ((1.0 - p.x) * w[0] + p.x * w[1]) + p.y * ((1.0 - p.x) * w[2] + p.x * w[3])
}

/// Points of the unit square with density proportional to the bilinear interpolant of the
/// corner weights `w` ([`bilerp`]; all `≥ 0`, not all zero): `x` from its marginal, then `y`
/// from its conditional, both linear (pbrt-v4's bilinear warp, Hart et al. 2020).
#[must_use]
#[inline]
pub fn square_to_bilinear(u: Vec2, w: [f32; 4]) -> Vec2 {
    let x = sample_linear(u.x, w[0] + w[2], w[1] + w[3]);
    let y = sample_linear(u.y, (1.0 - x) * w[0] + x * w[1], (1.0 - x) * w[2] + x * w[3]);
    Vec2::new(x, y)
}

/// Density of [`square_to_bilinear`] per unit area of the square: `4·bilerp(p, w) / Σ w`.
#[must_use]
#[inline]
pub fn square_to_bilinear_pdf(p: Vec2, w: [f32; 4]) -> f32 {
    4.0 * bilerp(p, w) / (w[0] + w[1] + w[2] + w[3])
}

/// Inverse of [`square_to_bilinear`]: the CDF of the marginal at `p.x`, then of the conditional
/// at `p.y`.
#[must_use]
#[inline]
pub fn invert_bilinear(p: Vec2, w: [f32; 4]) -> Vec2 {
    // CDF of the linear density ∝ (1 − x)·a + x·b at x.
    let cdf = |x: f32, a: f32, b: f32| if a + b > 0.0 { x * (a * (2.0 - x) + b * x) / (a + b) } else { x };
    let ux = cdf(p.x, w[0] + w[2], w[1] + w[3]);
    let uy = cdf(p.y, (1.0 - p.x) * w[0] + p.x * w[1], (1.0 - p.x) * w[2] + p.x * w[3]);
    Vec2::new(ux, uy)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Pcg32;
    use crate::testing::chi2::{Chi2, Outcome, Rect, sidak_level};

    /// The accepting χ² tests below (one per warp), for the family-wise level 0.01.
    const CHI2_TESTS: usize = 8;

    fn level() -> f64 {
        sidak_level(0.01, CHI2_TESTS)
    }

    fn u2(r: &mut Pcg32) -> Vec2 {
        Vec2::new(r.next_f32(), r.next_f32())
    }

    fn accept(name: &str, out: &Outcome, samples: usize) {
        println!("{name}: χ² = {:.1} on {} dof, p = {:.3}", out.statistic, out.dof, out.p_value);
        assert!(out.passes(level(), samples), "{name}: rejected {out:?}");
        assert!((out.integral - 1.0).abs() < 2e-3, "{name}: ∫ pdf = {}", out.integral);
    }

    fn reject(name: &str, out: &Outcome, samples: usize) {
        println!("{name}: χ² = {:.1} on {} dof, p = {:.3e}", out.statistic, out.dof, out.p_value);
        assert!(!out.passes(level(), samples), "{name}: accepted {out:?}");
    }

    /// The disk over [-1, 1]².
    fn disk_chi2() -> Chi2<Rect> {
        Chi2 { domain: Rect { min: Vec2::splat(-1.0), max: Vec2::ONE }, ..Chi2::unit_square(20) }
    }

    /// A cone whose edge (45°) is a row boundary of the default 40-row θ grid.
    const CONE_COS_MAX: f32 = std::f32::consts::FRAC_1_SQRT_2;

    #[test]
    fn chi_square_disk() {
        let mut r = Pcg32::new(1, 1);
        let c = disk_chi2();
        let out = c.run(
            || Some(square_to_uniform_disk_concentric(u2(&mut r))),
            |p| f64::from(square_to_uniform_disk_concentric_pdf(p)),
        );
        accept("concentric disk", &out, c.samples);
    }

    /// The polynomial sine and cosine against `f64` over all of `[−π/4, π/4]`, and the disk
    /// map against its trigonometric form.
    #[test]
    fn quarter_sin_cos_is_accurate() {
        let n = 200_000;
        let mut worst = 0f64;
        for i in 0..=n {
            let x = (-FRAC_PI_4 + std::f32::consts::FRAC_PI_2 * i as f32 / n as f32).clamp(-FRAC_PI_4, FRAC_PI_4);
            let (s, c) = sin_cos_quarter(x);
            let xd = f64::from(x);
            worst = worst.max((f64::from(s) - xd.sin()).abs()).max((f64::from(c) - xd.cos()).abs());
        }
        assert!(worst <= 1.2e-7, "worst error {worst:e}");
        let mut r = Pcg32::new(21, 5);
        for _ in 0..100_000 {
            let u = u2(&mut r);
            let o = 2.0 * u - Vec2::ONE;
            let (rad, theta) = if o.x.abs() > o.y.abs() {
                (o.x, FRAC_PI_4 * (o.y / o.x))
            } else {
                (o.y, FRAC_PI_2 - FRAC_PI_4 * (o.x / o.y))
            };
            let want = rad * Vec2::new(theta.cos(), theta.sin());
            let got = square_to_uniform_disk_concentric(u);
            assert!((got - want).abs().max_element() <= 2e-7, "{u:?}: {got:?} vs {want:?}");
        }
    }

    #[test]
    fn chi_square_polar_disk() {
        let mut r = Pcg32::new(9, 1);
        let c = disk_chi2();
        let out = c
            .run(|| Some(square_to_uniform_disk_polar(u2(&mut r))), |p| f64::from(square_to_uniform_disk_polar_pdf(p)));
        accept("polar disk", &out, c.samples);
    }

    #[test]
    fn chi_square_sphere() {
        let mut r = Pcg32::new(2, 1);
        let c = Chi2::default();
        let out = c.run(|| Some(square_to_uniform_sphere(u2(&mut r))), |w| f64::from(square_to_uniform_sphere_pdf(w)));
        accept("uniform sphere", &out, c.samples);
    }

    #[test]
    fn chi_square_hemisphere() {
        let mut r = Pcg32::new(3, 1);
        let c = Chi2::default();
        let out = c
            .run(|| Some(square_to_uniform_hemisphere(u2(&mut r))), |w| f64::from(square_to_uniform_hemisphere_pdf(w)));
        accept("uniform hemisphere", &out, c.samples);
    }

    #[test]
    fn chi_square_cosine_hemisphere() {
        let mut r = Pcg32::new(4, 1);
        let c = Chi2::default();
        let out =
            c.run(|| Some(square_to_cosine_hemisphere(u2(&mut r))), |w| f64::from(square_to_cosine_hemisphere_pdf(w)));
        accept("cosine hemisphere", &out, c.samples);
    }

    #[test]
    fn chi_square_cone() {
        let mut r = Pcg32::new(5, 1);
        let c = Chi2::default();
        let out = c.run(
            || Some(square_to_uniform_cone(u2(&mut r), CONE_COS_MAX)),
            |w| f64::from(square_to_uniform_cone_pdf(w, CONE_COS_MAX)),
        );
        accept("uniform cone", &out, c.samples);
    }

    /// Barycentrics (b1, b2) over [0, 1)².
    #[test]
    fn chi_square_triangle() {
        let mut r = Pcg32::new(6, 1);
        let c = Chi2::unit_square(20);
        let out = c.run(
            || {
                let b = square_to_uniform_triangle(u2(&mut r));
                Some(Vec2::new(b.y, b.z))
            },
            |p| f64::from(square_to_uniform_triangle_pdf(Vec3::new(1.0 - p.x - p.y, p.x, p.y))),
        );
        accept("uniform triangle", &out, c.samples);
    }

    /// Corner weights of the bilinear tests: skewed, one corner zero (as where a light's corner
    /// lies on a receiver's horizon), and nearly flat.
    const BILINEAR_WEIGHTS: [[f32; 4]; 3] = [[0.2, 3.0, 0.7, 9.0], [0.0, 1.0, 2.5, 0.4], [1.0, 1.0001, 0.9999, 1.0]];

    /// The bilinear warp for each of [`BILINEAR_WEIGHTS`] (one χ² test: the three sets of
    /// samples side by side in x, so the family-wise level counts it once), and its density
    /// integrating to one.
    #[test]
    fn chi_square_bilinear() {
        let mut r = Pcg32::new(9, 1);
        let c = Chi2 { domain: Rect { min: Vec2::ZERO, max: Vec2::new(3.0, 1.0) }, ..Chi2::unit_square(20) };
        let mut k = 0usize;
        let out = c.run(
            || {
                k += 1;
                let i = k % 3;
                Some(square_to_bilinear(u2(&mut r), BILINEAR_WEIGHTS[i]) + Vec2::new(i as f32, 0.0))
            },
            // Each third of the samples lands in its own unit square: density / 3 there.
            |p| {
                let i = (p.x.floor() as usize).min(2);
                f64::from(square_to_bilinear_pdf(p - Vec2::new(i as f32, 0.0), BILINEAR_WEIGHTS[i])) / 3.0
            },
        );
        accept("bilinear", &out, c.samples);
    }

    /// The linear inverse CDF at its ends and where one weight is zero, and points of the
    /// bilinear warp inside the square.
    #[test]
    fn linear_and_bilinear_warps_stay_in_the_square() {
        assert_eq!(sample_linear(0.0, 1.0, 3.0), 0.0);
        assert_eq!(sample_linear(1.0, 1.0, 3.0), 1.0);
        assert_eq!(sample_linear(0.0, 0.0, 3.0), 0.0);
        assert_eq!(sample_linear(0.25, 2.0, 2.0), 0.25);
        // Density ∝ x: CDF x², so u = 1/4 is x = 1/2.
        assert!((sample_linear(0.25, 0.0, 1.0) - 0.5).abs() < 1e-6);
        let mut r = Pcg32::new(10, 1);
        for _ in 0..20_000 {
            let u = u2(&mut r);
            for w in BILINEAR_WEIGHTS {
                let p = square_to_bilinear(u, w);
                assert!((0.0..=1.0).contains(&p.x) && (0.0..=1.0).contains(&p.y), "{u} → {p}");
                assert!(square_to_bilinear_pdf(p, w) >= 0.0);
            }
        }
    }

    /// The warp tests can fail: each warp paired with a wrong density (or a wrong warp with the
    /// right density) is rejected at the level the accepting tests use.
    #[test]
    fn chi_square_rejects_wrong_pairs() {
        let mut r = Pcg32::new(7, 1);
        let c = Chi2::default();
        let out =
            c.run(|| Some(square_to_cosine_hemisphere(u2(&mut r))), |w| f64::from(square_to_uniform_hemisphere_pdf(w)));
        reject("cosine samples, uniform-hemisphere pdf", &out, c.samples);
        // 10 % too dense above the equator and 10 % too sparse below (still integrating to 1).
        let out = c.run(
            || Some(square_to_uniform_sphere(u2(&mut r))),
            |w| f64::from(square_to_uniform_sphere_pdf(w)) * if w.z > 0.0 { 1.1 } else { 0.9 },
        );
        reject("uniform sphere, lopsided pdf", &out, c.samples);
        let out = c.run(
            || Some(square_to_uniform_cone(u2(&mut r), 0.72)),
            |w| f64::from(square_to_uniform_cone_pdf(w, CONE_COS_MAX)),
        );
        reject("cone of cos 0.72, pdf of cos 0.707", &out, c.samples);
        // A radial profile (1 + 0.1 (2r² − 1)) / π that also integrates to 1.
        let d = disk_chi2();
        let out = d.run(
            || Some(square_to_uniform_disk_concentric(u2(&mut r))),
            |p| f64::from(square_to_uniform_disk_concentric_pdf(p) * (1.0 + 0.1 * (2.0 * p.length_squared() - 1.0))),
        );
        reject("concentric disk, radially skewed pdf", &out, d.samples);
        // The polar map with r = u.x (no square root) crowds the centre.
        let out = d.run(
            || {
                let u = u2(&mut r);
                Some(square_to_uniform_disk_polar(Vec2::new(u.x * u.x, u.y)))
            },
            |p| f64::from(square_to_uniform_disk_polar_pdf(p)),
        );
        reject("polar disk with r = u.x, uniform pdf", &out, d.samples);
        // Barycentrics without the square root cluster at the first vertex.
        let t = Chi2::unit_square(20);
        let out = t.run(
            || {
                let u = u2(&mut r);
                Some(Vec2::new(u.x * u.y, u.x * (1.0 - u.y)))
            },
            |p| f64::from(square_to_uniform_triangle_pdf(Vec3::new(1.0 - p.x - p.y, p.x, p.y))),
        );
        reject("linear barycentrics, uniform pdf", &out, t.samples);
        // The bilinear warp with its weights' columns swapped in the density.
        let w = BILINEAR_WEIGHTS[0];
        let out = t.run(
            || Some(square_to_bilinear(u2(&mut r), w)),
            |p| f64::from(square_to_bilinear_pdf(p, [w[1], w[0], w[3], w[2]])),
        );
        reject("bilinear, mirrored pdf", &out, t.samples);
    }

    /// `|a − b|` on the circle of circumference 1 (φ wraps around).
    fn turn_distance(a: f32, b: f32) -> f32 {
        let d = (a - b).abs();
        d.min(1.0 - d)
    }

    fn round_trip(name: &str, seed: u64, periodic_y: bool, f: impl Fn(Vec2) -> Vec2) {
        let mut r = Pcg32::new(seed, 3);
        for _ in 0..20_000 {
            let u = u2(&mut r);
            let v = f(u);
            let dy = if periodic_y { turn_distance(u.y, v.y) } else { (u.y - v.y).abs() };
            assert!((u.x - v.x).abs() < 2e-4 && dy < 2e-4, "{name}: {u} → {v}");
        }
    }

    #[test]
    fn inverses_undo_their_warps() {
        round_trip("disk", 1, false, |u| invert_uniform_disk_concentric(square_to_uniform_disk_concentric(u)));
        round_trip("polar disk", 7, true, |u| invert_uniform_disk_polar(square_to_uniform_disk_polar(u)));
        round_trip("sphere", 2, true, |u| invert_uniform_sphere(square_to_uniform_sphere(u)));
        round_trip("hemisphere", 3, true, |u| invert_uniform_hemisphere(square_to_uniform_hemisphere(u)));
        round_trip("cosine hemisphere", 4, false, |u| invert_cosine_hemisphere(square_to_cosine_hemisphere(u)));
        round_trip("cone", 5, true, |u| invert_uniform_cone(square_to_uniform_cone(u, 0.3), 0.3));
        round_trip("triangle", 6, false, |u| invert_uniform_triangle(square_to_uniform_triangle(u)));
        for (i, w) in BILINEAR_WEIGHTS.into_iter().enumerate() {
            round_trip("bilinear", 11 + i as u64, false, |u| invert_bilinear(square_to_bilinear(u, w), w));
        }
        // And the round trip can fail: the disk's inverse is not the identity.
        let u = Vec2::new(0.9, 0.2);
        assert!((invert_uniform_disk_concentric(u) - u).length() > 0.1);
    }

    /// Every direction warp returns unit vectors in its domain.
    #[test]
    fn directions_are_unit_and_in_their_domain() {
        let mut r = Pcg32::new(8, 8);
        for _ in 0..20_000 {
            let u = u2(&mut r);
            for (w, lo) in [
                (square_to_uniform_sphere(u), -1.0),
                (square_to_uniform_hemisphere(u), 0.0),
                (square_to_cosine_hemisphere(u), 0.0),
                (square_to_uniform_cone(u, 0.3), 0.3 - 1e-6),
            ] {
                assert!((w.length() - 1.0).abs() < 1e-5 && w.z >= lo, "{u} → {w}");
            }
            assert!(square_to_uniform_disk_concentric(u).length() <= 1.0 + 1e-6);
            assert!(square_to_uniform_disk_polar(u).length() <= 1.0 + 1e-6);
        }
    }
}
