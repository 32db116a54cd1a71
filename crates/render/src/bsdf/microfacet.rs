//! Isotropic microfacet distributions: normal distribution `D`, Smith masking `Λ`/`G`, and
//! sampling of the distribution of visible normals.
//!
//! Everything is in the local frame of the macro-surface (`z` = normal). With
//! `tan²θ = (x² + y²)/z²`:
//!
//! - **GGX** (Trowbridge–Reitz; Walter et al. 2007, "Microfacet Models for Refraction through
//!   Rough Surfaces"): `D(m) = 1 / (π α² cos⁴θ_m (1 + tan²θ_m/α²)²)`,
//!   exact Smith `Λ(ω) = (√(1 + α² tan²θ) − 1) / 2`.
//! - **Beckmann**: `D(m) = exp(−tan²θ_m/α²) / (π α² cos⁴θ_m)`, Smith `Λ` by Walter et al.'s
//!   rational approximation (as pbrt-v3): with `a = 1/(α tan θ)`,
//!   `Λ = (1 − 1.259a + 0.396a²)/(3.535a + 2.181a²)` for `a < 1.6`, else 0.
//! - Masking–shadowing is the height-correlated Smith form `G(ωo, ωi) = 1/(1 + Λ(ωo) + Λ(ωi))`
//!   (Heitz 2014, "Understanding the Masking-Shadowing Function"), `G₁(ω) = 1/(1 + Λ(ω))`.
//! - The distribution of normals visible from `ω` is
//!   `D_ω(m) = G₁(ω) max(0, ω·m) D(m) / cos θ` (Heitz & d'Eon 2014). It is sampled exactly:
//!   GGX by Heitz 2018, "Sampling the GGX Distribution of Visible Normals" (JCGT 7(4)); Beckmann
//!   by the stretch–sample-slopes–unstretch method of Heitz & d'Eon 2014 with pbrt-v3's numerical
//!   inversion of the slope CDF (`BeckmannSample11`). The sampled density therefore uses the
//!   *exact* Beckmann `Λ` implicitly while `D_ω` uses the rational one; they differ by < 0.4%
//!   (Walter et al.), far below what the χ² tests resolve.
//!
//! Directions below the surface are handled by symmetry: `Λ` and `D` depend on `z²` only, and
//! visible normals are sampled for the mirror image `−ω` when `ω.z < 0` (the normal returned is
//! always in the upper hemisphere).
use pathtracer_math::{Vec2, Vec3, warp};
use std::f32::consts::PI;

/// Which microfacet normal distribution.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum MicrofacetDistribution {
    /// Beckmann–Spizzichino (Gaussian slopes); CS184's choice for its `microfacet` material.
    Beckmann,
    /// GGX / Trowbridge–Reitz (long tails).
    Ggx,
}

impl MicrofacetDistribution {
    /// All distributions with their command-line names.
    pub const ALL: &'static [(&'static str, MicrofacetDistribution)] =
        &[("beckmann", MicrofacetDistribution::Beckmann), ("ggx", MicrofacetDistribution::Ggx)];

    /// The distribution called `name`.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.iter().find(|(n, _)| *n == name).map(|&(_, k)| k)
    }
}

/// An isotropic microfacet distribution of roughness `alpha` (for Beckmann the RMS slope of the
/// microsurface; for GGX the width parameter of the slope distribution).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Microfacet {
    /// Which distribution.
    pub distribution: MicrofacetDistribution,
    /// Roughness α.
    pub alpha: f32,
}

impl Microfacet {
    /// Below this α a surface is treated as perfectly smooth (a delta lobe): the distribution
    /// would be too peaked to evaluate or sample in `f32`.
    pub const SMOOTH_ALPHA: f32 = 1e-4;

    /// A distribution of roughness `alpha` (negative or NaN values are taken as 0).
    #[must_use]
    pub fn new(distribution: MicrofacetDistribution, alpha: f32) -> Self {
        Self { distribution, alpha: alpha.max(0.0) }
    }

    /// Whether the surface is treated as smooth (α < [`Self::SMOOTH_ALPHA`]).
    #[must_use]
    pub fn is_smooth(&self) -> bool {
        self.alpha.is_nan() || self.alpha < Self::SMOOTH_ALPHA
    }

    /// The normal distribution `D(m)` (per unit solid angle of `m`, normalised so that
    /// `∫ D(m) cos θ_m dm = 1`). Symmetric under `m → −m`.
    #[must_use]
    pub fn d(&self, m: Vec3) -> f32 {
        let cos2 = m.z * m.z;
        let sin2 = m.x * m.x + m.y * m.y;
        let a2 = self.alpha * self.alpha;
        match self.distribution {
            MicrofacetDistribution::Ggx => {
                // 1/(π α² cos⁴θ (1 + tan²θ/α²)²), multiplied out so that it holds at cos θ = 0.
                let e = cos2 + sin2 / a2;
                1.0 / (PI * a2 * e * e)
            }
            MicrofacetDistribution::Beckmann => {
                if cos2 == 0.0 {
                    return 0.0;
                }
                let e = (-sin2 / (cos2 * a2)).exp();
                if e == 0.0 { 0.0 } else { e / (PI * a2 * cos2 * cos2) }
            }
        }
    }

    /// Smith's auxiliary function `Λ(ω)` (see the module notes).
    #[must_use]
    pub fn lambda(&self, w: Vec3) -> f32 {
        let cos2 = w.z * w.z;
        if cos2 == 0.0 {
            return f32::INFINITY;
        }
        let tan2 = (w.x * w.x + w.y * w.y) / cos2;
        match self.distribution {
            MicrofacetDistribution::Ggx => 0.5 * ((1.0 + self.alpha * self.alpha * tan2).sqrt() - 1.0),
            MicrofacetDistribution::Beckmann => {
                let a = 1.0 / (self.alpha * tan2.sqrt());
                if a >= 1.6 { 0.0 } else { (1.0 - 1.259 * a + 0.396 * a * a) / (3.535 * a + 2.181 * a * a) }
            }
        }
    }

    /// Smith masking `G₁(ω) = 1/(1 + Λ(ω))`.
    #[must_use]
    pub fn g1(&self, w: Vec3) -> f32 {
        1.0 / (1.0 + self.lambda(w))
    }

    /// Height-correlated Smith masking–shadowing `G(ωo, ωi) = 1/(1 + Λ(ωo) + Λ(ωi))`.
    #[must_use]
    pub fn g(&self, wo: Vec3, wi: Vec3) -> f32 {
        1.0 / (1.0 + self.lambda(wo) + self.lambda(wi))
    }

    /// Density of [`Self::sample_visible`] choosing `m` given `w`:
    /// `D_w(m) = G₁(w) max(0, w'·m) D(m) / |cos θ_w|` for `m.z > 0`, with `w' = w` flipped into
    /// the upper hemisphere.
    #[must_use]
    pub fn pdf_visible(&self, w: Vec3, m: Vec3) -> f32 {
        if w.z == 0.0 || m.z <= 0.0 {
            return 0.0;
        }
        let w = if w.z < 0.0 { -w } else { w };
        let cos = w.dot(m);
        if cos <= 0.0 {
            return 0.0;
        }
        self.g1(w) / w.z * self.d(m) * cos
    }

    /// Samples a microfacet normal `m` (upper hemisphere) from the normals visible from `w`
    /// (flipped into the upper hemisphere when below). Density: [`Self::pdf_visible`].
    #[must_use]
    pub fn sample_visible(&self, w: Vec3, u: Vec2) -> Vec3 {
        let w = if w.z < 0.0 { -w } else { w };
        match self.distribution {
            MicrofacetDistribution::Ggx => sample_ggx_visible(w, self.alpha, u),
            MicrofacetDistribution::Beckmann => sample_beckmann_visible(w, self.alpha, u),
        }
    }
}

/// Heitz 2018, listing 1: stretch `w` to the α = 1 configuration, sample the projected
/// hemisphere seen from it, unstretch.
fn sample_ggx_visible(w: Vec3, alpha: f32, u: Vec2) -> Vec3 {
    let wh = Vec3::new(alpha * w.x, alpha * w.y, w.z).normalize();
    let len2 = wh.x * wh.x + wh.y * wh.y;
    let t1 = if len2 > 0.0 { Vec3::new(-wh.y, wh.x, 0.0) / len2.sqrt() } else { Vec3::X };
    let t2 = wh.cross(t1);
    // A uniform point on the unit disk (polar map), then squashed onto the visible half.
    let Vec2 { x: p1, y: mut p2 } = warp::square_to_uniform_disk_polar(u);
    let s = 0.5 * (1.0 + wh.z);
    p2 = (1.0 - s) * (1.0 - p1 * p1).max(0.0).sqrt() + s * p2;
    let nh = p1 * t1 + p2 * t2 + (1.0 - p1 * p1 - p2 * p2).max(0.0).sqrt() * wh;
    Vec3::new(alpha * nh.x, alpha * nh.y, nh.z.max(1e-6)).normalize()
}

/// Heitz & d'Eon 2014 for Beckmann (pbrt-v3 `BeckmannSample`): stretch, sample the slopes of
/// the α = 1 distribution visible from the stretched direction, rotate, unstretch.
fn sample_beckmann_visible(w: Vec3, alpha: f32, u: Vec2) -> Vec3 {
    let ws = Vec3::new(alpha * w.x, alpha * w.y, w.z).normalize();
    let (sx, sy) = beckmann_sample11(f64::from(ws.z), f64::from(u.x), f64::from(u.y));
    let sin = (ws.x * ws.x + ws.y * ws.y).sqrt();
    let (cos_phi, sin_phi) = if sin > 0.0 { (f64::from(ws.x / sin), f64::from(ws.y / sin)) } else { (1.0, 0.0) };
    let rx = cos_phi * sx - sin_phi * sy;
    let ry = sin_phi * sx + cos_phi * sy;
    let a = f64::from(alpha);
    Vec3::new((-rx * a) as f32, (-ry * a) as f32, 1.0).normalize()
}

/// Slopes `(x̃, ỹ)` of the α = 1 Beckmann distribution of visible normals for an incident
/// direction at `cos θ` in the x–z plane, by numerical inversion of the x̃ marginal CDF (the
/// Newton–bisection routine of pbrt-v3 / Mitsuba 0.6 `sampleVisible11`, done here in `f64`).
fn beckmann_sample11(cos_theta: f64, u1: f64, u2: f64) -> (f64, f64) {
    if cos_theta > 0.9999 {
        // Normal incidence: the visible slopes are the plain (Gaussian) slopes.
        let r = (-(1.0 - u1).ln()).sqrt();
        let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
        return (r * c, r * s);
    }
    let sin_theta = (1.0 - cos_theta * cos_theta).max(0.0).sqrt();
    let tan_theta = sin_theta / cos_theta;
    let cot_theta = 1.0 / tan_theta;
    // The search interval, in the erf domain.
    let mut a = -1.0;
    let mut c = erf(cot_theta);
    let x = u1.max(1e-6);
    // Initial guess: the inverse of a fit (pbrt-v3).
    let theta = cos_theta.acos();
    let fit = 1.0 + theta * (-0.876 + theta * (0.4265 - 0.0594 * theta));
    let mut b = c - (1.0 + c) * (1.0 - x).powf(fit);
    let normalization = 1.0 / (1.0 + c + SQRT_PI_INV * tan_theta * (-cot_theta * cot_theta).exp());
    for _ in 0..20 {
        if !(b >= a && b <= c) {
            b = 0.5 * (a + c);
        }
        let inv = erf_inv(b);
        let value = normalization * (1.0 + b + SQRT_PI_INV * tan_theta * (-inv * inv).exp()) - x;
        let derivative = normalization * (1.0 - inv * tan_theta);
        if value.abs() < 1e-7 {
            break;
        }
        if value > 0.0 {
            c = b;
        } else {
            a = b;
        }
        b -= value / derivative;
    }
    (erf_inv(b), erf_inv(2.0 * u2.max(1e-6) - 1.0))
}

/// The error function, from the Chebyshev fit of `erfc` in Numerical Recipes (2nd ed., §6.2;
/// fractional error of `erfc` < 1.2e-7 everywhere).
pub(crate) fn erf(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let r = t
        * (-z * z - 1.265_512_23
            + t * (1.000_023_68
                + t * (0.374_091_96
                    + t * (0.096_784_18
                        + t * (-0.186_288_06
                            + t * (0.278_868_07
                                + t * (-1.135_203_98
                                    + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77)))))))))
            .exp();
    if x >= 0.0 { 1.0 - r } else { r - 1.0 }
}

/// The inverse error function on (−1, 1): Giles 2010, "Approximating the erfinv function"
/// (the single-precision fit, |relative error| < 4e-7).
pub(crate) fn erf_inv(x: f64) -> f64 {
    let x = x.clamp(-1.0 + 1e-15, 1.0 - 1e-15);
    let mut w = -((1.0 - x) * (1.0 + x)).ln();
    let p = if w < 5.0 {
        w -= 2.5;
        let mut p = 2.810_226_36e-08;
        p = 3.432_739_39e-07 + p * w;
        p = -3.523_387_7e-06 + p * w;
        p = -4.391_506_54e-06 + p * w;
        p = 0.000_218_580_87 + p * w;
        p = -0.001_253_725_03 + p * w;
        p = -0.004_177_681_64 + p * w;
        p = 0.246_640_727 + p * w;
        1.501_409_41 + p * w
    } else {
        w = w.sqrt() - 3.0;
        let mut p = -0.000_200_214_257;
        p = 0.000_100_950_558 + p * w;
        p = 0.001_349_343_22 + p * w;
        p = -0.003_673_428_44 + p * w;
        p = 0.005_739_507_73 + p * w;
        p = -0.007_622_461_3 + p * w;
        p = 0.009_438_870_47 + p * w;
        p = 1.001_674_06 + p * w;
        2.832_976_82 + p * w
    };
    p * x
}

/// 1/√π.
const SQRT_PI_INV: f64 = 0.564_189_583_547_756_3;
