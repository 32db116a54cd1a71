//! Fresnel reflectance and the reflection/refraction of directions.
//!
//! All functions work with cosines measured against a normal `n` (usually the local `z` axis or a
//! microfacet normal) and with the *relative* index of refraction `eta = η_inside / η_outside`,
//! where "inside" is the side `n` points away from. A negative cosine means the direction lies
//! on the inside; the functions then swap the media themselves (`eta → 1/eta`).
//!
//! References: pbrt-v4 §9.3 (Pharr, Jakob, Humphreys, *Physically Based Rendering*, 4th ed.,
//! "Specular Reflection and Transmission"); Schlick 1994, "An Inexpensive BRDF Model for
//! Physically-based Rendering"; Born & Wolf, *Principles of Optics*, §1.5 and §14.2 (metals).
use pathtracer_math::Vec3;

/// How the reflectance of a dielectric interface is computed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum FresnelModel {
    /// The exact unpolarised Fresnel equations ([`fr_dielectric`]).
    #[default]
    Exact,
    /// Schlick's approximation `R₀ + (1 − R₀)(1 − cos θ)⁵` ([`fr_schlick`]).
    Schlick,
}

impl FresnelModel {
    /// All models with their command-line names.
    pub const ALL: &'static [(&'static str, FresnelModel)] =
        &[("exact", FresnelModel::Exact), ("schlick", FresnelModel::Schlick)];

    /// The model called `name`.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.iter().find(|(n, _)| *n == name).map(|&(_, k)| k)
    }
}

impl FresnelModel {
    /// Reflectance for `cos_i` (signed, against the normal) and `eta = η_inside/η_outside`.
    #[must_use]
    pub fn reflectance(self, cos_i: f32, eta: f32) -> f32 {
        match self {
            Self::Exact => fr_dielectric(cos_i, eta),
            Self::Schlick => fr_schlick(cos_i, eta),
        }
    }
}

/// Moves the problem to the side of the incident direction: returns `(|cos θ_i|, η_t/η_i)`.
#[inline]
fn incident_side(cos_i: f32, eta: f32) -> (f32, f32) {
    if cos_i < 0.0 { ((-cos_i).min(1.0), 1.0 / eta) } else { (cos_i.min(1.0), eta) }
}

/// The Fresnel amplitude reflectances squared for s- and p-polarised light,
/// `(R_s, R_p)` with
///
/// ```text
/// r_s = (cos θ_i − η cos θ_t) / (cos θ_i + η cos θ_t),   R_s = r_s²
/// r_p = (η cos θ_i − cos θ_t) / (η cos θ_i + cos θ_t),   R_p = r_p²
/// ```
///
/// where `η = η_t/η_i` and Snell's law gives `sin θ_t = sin θ_i / η`. Beyond the critical angle
/// (total internal reflection) both are 1.
#[must_use]
pub fn fr_dielectric_polarized(cos_i: f32, eta: f32) -> (f32, f32) {
    let (cos_i, eta) = incident_side(cos_i, eta);
    let sin2_t = (1.0 - cos_i * cos_i) / (eta * eta);
    if sin2_t >= 1.0 {
        return (1.0, 1.0);
    }
    let cos_t = (1.0 - sin2_t).max(0.0).sqrt();
    let r_s = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    let r_p = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    (r_s * r_s, r_p * r_p)
}

/// Unpolarised Fresnel reflectance of a dielectric interface: `(R_s + R_p)/2`
/// (see [`fr_dielectric_polarized`]). `cos_i` is signed (negative: arriving from the inside),
/// `eta = η_inside/η_outside`. Returns 1 under total internal reflection.
#[must_use]
pub fn fr_dielectric(cos_i: f32, eta: f32) -> f32 {
    let (r_s, r_p) = fr_dielectric_polarized(cos_i, eta);
    0.5 * (r_s + r_p)
}

/// Schlick's approximation of [`fr_dielectric`]: `R₀ + (1 − R₀)(1 − cos θ)⁵` with
/// `R₀ = ((η − 1)/(η + 1))²`, where θ is the angle on the optically thinner side (θ_t when
/// light arrives from the denser medium, as Schlick's derivation requires); 1 under total
/// internal reflection.
#[must_use]
pub fn fr_schlick(cos_i: f32, eta: f32) -> f32 {
    let (cos_i, eta) = incident_side(cos_i, eta);
    let r0 = ((eta - 1.0) / (eta + 1.0)).powi(2);
    let c = if eta >= 1.0 {
        cos_i
    } else {
        let sin2_t = (1.0 - cos_i * cos_i) / (eta * eta);
        if sin2_t >= 1.0 {
            return 1.0;
        }
        (1.0 - sin2_t).max(0.0).sqrt()
    };
    r0 + (1.0 - r0) * (1.0 - c).powi(5)
}

/// A complex number, just enough for [`fr_complex`].
#[derive(Clone, Copy, Debug, PartialEq)]
struct Complex {
    re: f32,
    im: f32,
}

impl Complex {
    const fn new(re: f32, im: f32) -> Self {
        Self { re, im }
    }
    fn add(self, o: Self) -> Self {
        Self::new(self.re + o.re, self.im + o.im)
    }
    fn sub(self, o: Self) -> Self {
        Self::new(self.re - o.re, self.im - o.im)
    }
    fn mul(self, o: Self) -> Self {
        Self::new(self.re * o.re - self.im * o.im, self.re * o.im + self.im * o.re)
    }
    fn div(self, o: Self) -> Self {
        let d = o.re * o.re + o.im * o.im;
        Self::new((self.re * o.re + self.im * o.im) / d, (self.im * o.re - self.re * o.im) / d)
    }
    /// |z|².
    fn norm(self) -> f32 {
        self.re * self.re + self.im * self.im
    }
    /// Principal square root.
    fn sqrt(self) -> Self {
        let n = self.norm().sqrt();
        if n == 0.0 {
            return Self::new(0.0, 0.0);
        }
        let t1 = (0.5 * (n + self.re.abs())).sqrt();
        let t2 = 0.5 * self.im / t1;
        if self.re >= 0.0 { Self::new(t1, t2) } else { Self::new(t2.abs(), t1.copysign(self.im)) }
    }
}

/// Unpolarised reflectance of a conductor with complex index of refraction `η + i·k`
/// (relative to the outside medium) for `cos_i` ∈ [0, 1]: the dielectric formulas of
/// [`fr_dielectric_polarized`] evaluated in complex arithmetic (pbrt-v4 `FrComplex`),
/// `R = (|r_s|² + |r_p|²)/2` with `sin²θ_t = sin²θ_i/η̃²` and `cos θ_t = √(1 − sin²θ_t)`.
/// At normal incidence this is `((η − 1)² + k²)/((η + 1)² + k²)`.
#[must_use]
pub fn fr_complex(cos_i: f32, eta: f32, k: f32) -> f32 {
    let cos_i = cos_i.clamp(0.0, 1.0);
    let eta = Complex::new(eta, k);
    let ci = Complex::new(cos_i, 0.0);
    let sin2_i = Complex::new(1.0 - cos_i * cos_i, 0.0);
    let sin2_t = sin2_i.div(eta.mul(eta));
    let cos_t = Complex::new(1.0, 0.0).sub(sin2_t).sqrt();
    let r_p = eta.mul(ci).sub(cos_t).div(eta.mul(ci).add(cos_t));
    let r_s = ci.sub(eta.mul(cos_t)).div(ci.add(eta.mul(cos_t)));
    0.5 * (r_p.norm() + r_s.norm())
}

/// [`fr_complex`] per RGB channel.
#[must_use]
pub fn fr_conductor(cos_i: f32, eta: Vec3, k: Vec3) -> Vec3 {
    Vec3::new(fr_complex(cos_i, eta.x, k.x), fr_complex(cos_i, eta.y, k.y), fr_complex(cos_i, eta.z, k.z))
}

/// Mirror reflection of `w` about the unit vector `n`: `−w + 2(w·n)n`.
#[inline]
#[must_use]
pub fn reflect(w: Vec3, n: Vec3) -> Vec3 {
    -w + 2.0 * w.dot(n) * n
}

/// Refraction of `wi` (pointing away from the surface) through the interface with normal `n`
/// and `eta = η_inside/η_outside` (`n` points to the outside). Returns the transmitted
/// direction (pointing away, on the other side) and the relative index `η_t/η_i` along it, or
/// `None` under total internal reflection (pbrt-v4 `Refract`).
#[must_use]
pub fn refract(wi: Vec3, n: Vec3, eta: f32) -> Option<(Vec3, f32)> {
    let mut cos_i = n.dot(wi);
    let (mut eta, mut n) = (eta, n);
    if cos_i < 0.0 {
        eta = 1.0 / eta;
        cos_i = -cos_i;
        n = -n;
    }
    let sin2_i = (1.0 - cos_i * cos_i).max(0.0);
    let sin2_t = sin2_i / (eta * eta);
    if sin2_t >= 1.0 {
        return None;
    }
    let cos_t = (1.0 - sin2_t).max(0.0).sqrt();
    let wt = -wi / eta + (cos_i / eta - cos_t) * n;
    Some((wt, eta))
}
