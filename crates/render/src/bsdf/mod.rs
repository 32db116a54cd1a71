//! BSDFs: how surfaces scatter light.
//!
//! # Conventions
//! - `wo` (toward the camera / previous path vertex) and `wi` (toward the light / next vertex)
//!   both point **away** from the surface.
//! - BSDFs work in the local shading frame: z is the shading normal, so `cos θ = w.z`.
//!   [`Bsdf`] converts from world space with the hit's [`Frame`]. The shading normal points to
//!   the **outside** (the scene's normals point outward on closed meshes and spheres), so for a
//!   dielectric the sign of `wo.z` says which side the path is on: `wo.z > 0` outside (index 1),
//!   `wo.z < 0` inside (index `eta`).
//! - [`Bxdf::f`] / [`Bsdf::f`] is the BSDF value **without** the cosine factor; `pdf` is a
//!   density per unit solid angle of `wi`.
//! - Delta lobes (mirror, smooth glass, refraction, smooth conductor) are flagged in
//!   [`BsdfSample::is_delta`] (and [`Bxdf::is_delta`] when every lobe is one). Their `pdf` is the
//!   probability of choosing the lobe and their `f` is chosen so that `f·|cos θi|/pdf` is the
//!   sample's weight; `f` and `pdf` evaluated at a given direction are zero.
//! - **Radiance** is transported (paths start at the camera; importance transport is not
//!   implemented). On refraction radiance is compressed by the change of solid angle, so the
//!   `f` of a transmitted direction is divided by `η²`, `η = η_t/η_i` along the sampled path
//!   (pbrt-v4's `TransportMode::Radiance`); [`BsdfSample::eta`] reports that `η`. A camera path
//!   entering glass of index 1.5 thus has its throughput scaled by `1/2.25`, and by `2.25` when it
//!   leaves again. Non-symmetric as a consequence: for transmission
//!   `f(wo, wi)/η(wo)² = f(wi, wo)/η(wi)²` with `η(w)` the index on `w`'s side.
//! - Radiance is linear RGB.
//!
//! # Models
//! | [`Bxdf`] variant | model |
//! |---|---|
//! | [`Bxdf::Diffuse`] | Lambert, `f = R/π`, cosine-weighted sampling |
//! | [`Bxdf::Mirror`] | perfect specular reflection (delta) |
//! | [`Bxdf::Dielectric`] | smooth Fresnel interface: reflection with probability F, refraction with 1 − F |
//! | [`Bxdf::Refraction`] | refraction only (CS184's `refraction`); reflects only under TIR |
//! | [`Bxdf::RoughDielectric`] | Walter et al. 2007 microfacet reflection + transmission |
//! | [`Bxdf::Conductor`] | microfacet conductor with complex-IOR Fresnel (delta when α < 1e-4) |
//! | [`Bxdf::Black`] | nothing (emitters) |
//!
//! References: M. Pharr, W. Jakob, G. Humphreys, *Physically Based Rendering* 3rd ed. §8.4 and
//! 4th ed. §9.3–9.7 (pbrt-v3/v4); Mitsuba 3's `dielectric`, `roughdielectric`, `roughconductor`
//! plugins; B. Walter, S. Marschner, H. Li, K. Torrance, "Microfacet Models for Refraction
//! through Rough Surfaces", EGSR 2007; E. Heitz, "Sampling the GGX Distribution of Visible
//! Normals", JCGT 7(4) 2018; E. Heitz, E. d'Eon, "Importance Sampling Microfacet-Based BSDFs
//! using the Distribution of Visible Normals", EGSR 2014.
use pathtracer_math::{Frame, Vec2, Vec3, warp};
use pathtracer_scene::MaterialKind;
use std::f32::consts::FRAC_1_PI;

mod conductor;
mod dielectric;
pub mod fresnel;
pub mod microfacet;

#[cfg(test)]
mod tests;

pub use fresnel::FresnelModel;
pub use microfacet::{Microfacet, MicrofacetDistribution};

/// A sampled direction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BsdfSample {
    /// The BSDF value for (wo, wi), without the cosine (for a delta lobe: its weight, see the
    /// module conventions).
    pub f: Vec3,
    /// The sampled direction (world space from [`Bsdf::sample_f`], local from
    /// [`Bxdf::sample_f`]), pointing away from the surface.
    pub wi: Vec3,
    /// Density of `wi` per unit solid angle (for delta lobes: the probability of the lobe).
    pub pdf: f32,
    /// Whether `wi` was chosen by a Dirac delta (no other direction could have been).
    pub is_delta: bool,
    /// Relative index of refraction `η_t/η_i` along the sampled path if the sample was
    /// transmitted (`ior` when entering, `1/ior` when leaving), else 1. `f` already includes the
    /// radiance factor `1/eta²`.
    pub eta: f32,
}

/// The closed set of scattering models. Dielectric `eta` is the inside's index of refraction
/// (the outside has index 1); `r`/`t` are reflectance/transmittance tints multiplying the
/// reflected/transmitted lobes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Bxdf {
    /// Lambertian reflection: f = R/π (two-sided).
    Diffuse {
        /// Reflectance.
        r: Vec3,
    },
    /// Perfect specular reflection (delta, two-sided).
    Mirror {
        /// Reflectance.
        r: Vec3,
    },
    /// A smooth dielectric interface (delta): reflection with probability `F(cos θo)`,
    /// refraction with `1 − F`; total internal reflection beyond the critical angle. Sample
    /// weights: `r` and `t/η²`.
    Dielectric {
        /// Reflectance tint.
        r: Vec3,
        /// Transmittance tint.
        t: Vec3,
        /// Index of refraction of the inside.
        eta: f32,
        /// How F is computed.
        fresnel: FresnelModel,
    },
    /// Refraction only (delta; CS184's `refraction`): always refracts, weight `t/η²`, no
    /// Fresnel. Under total internal reflection, where no refracted ray exists, it reflects with
    /// weight 1 (all light is reflected there) instead of losing the path as CS184 does.
    Refraction {
        /// Transmittance tint.
        t: Vec3,
        /// Index of refraction of the inside.
        eta: f32,
    },
    /// A rough dielectric interface (Walter et al. 2007): microfacet reflection and
    /// transmission, sampled through visible normals. Behaves as [`Bxdf::Dielectric`] when
    /// the roughness is below [`Microfacet::SMOOTH_ALPHA`] or `eta == 1`.
    RoughDielectric {
        /// Reflectance tint.
        r: Vec3,
        /// Transmittance tint.
        t: Vec3,
        /// Index of refraction of the inside.
        eta: f32,
        /// The microfacet distribution.
        microfacet: Microfacet,
        /// How F is computed.
        fresnel: FresnelModel,
    },
    /// A microfacet conductor (two-sided): `f = F D G / (4 cos θo cos θi)` with the exact
    /// complex-IOR Fresnel term per channel; a smooth (delta) conductor when the roughness is
    /// below [`Microfacet::SMOOTH_ALPHA`].
    Conductor {
        /// Real part of the index of refraction, per channel.
        eta: Vec3,
        /// Absorption coefficient (imaginary part), per channel.
        k: Vec3,
        /// The microfacet distribution.
        microfacet: Microfacet,
    },
    /// Reflects nothing (emitters and light panels).
    Black,
}

/// Choices [`Bxdf::from_material_with`] makes that the scene file does not.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BxdfOptions {
    /// Fresnel model of dielectrics (default exact).
    pub fresnel: FresnelModel,
    /// Distribution of rough glass (default GGX).
    pub dielectric_distribution: MicrofacetDistribution,
    /// Distribution of CGL `microfacet` conductors (default Beckmann, as CS184).
    pub conductor_distribution: MicrofacetDistribution,
}

impl Default for BxdfOptions {
    fn default() -> Self {
        Self {
            fresnel: FresnelModel::Exact,
            dielectric_distribution: MicrofacetDistribution::Ggx,
            conductor_distribution: MicrofacetDistribution::Beckmann,
        }
    }
}

/// A usable index of refraction (non-positive or non-finite values become 1).
fn sane_ior(ior: f32) -> f32 {
    if ior.is_finite() && ior > 0.0 { ior } else { 1.0 }
}

impl Bxdf {
    /// The scattering model of a material, with the default [`BxdfOptions`]:
    ///
    /// - `Diffuse` → [`Bxdf::Diffuse`]; `Mirror` → [`Bxdf::Mirror`]; `Emission` → [`Bxdf::Black`];
    /// - `Refraction` → [`Bxdf::Refraction`] (its roughness is ignored, as in CS184);
    /// - `Glass` with roughness 0 → [`Bxdf::Dielectric`], with roughness > 0 →
    ///   [`Bxdf::RoughDielectric`] with GGX and α = roughness;
    /// - `Microfacet` → [`Bxdf::Conductor`] with Beckmann and α = `alpha`.
    #[must_use]
    pub fn from_material(kind: &MaterialKind) -> Self {
        Self::from_material_with(kind, &BxdfOptions::default())
    }

    /// [`Bxdf::from_material`] with explicit choices of Fresnel model and distributions.
    #[must_use]
    pub fn from_material_with(kind: &MaterialKind, opt: &BxdfOptions) -> Self {
        match *kind {
            MaterialKind::Diffuse { reflectance } => Self::Diffuse { r: reflectance },
            MaterialKind::Mirror { reflectance } => Self::Mirror { r: reflectance },
            MaterialKind::Emission { .. } => Self::Black,
            MaterialKind::Refraction { transmittance, ior, .. } => {
                Self::Refraction { t: transmittance, eta: sane_ior(ior) }
            }
            MaterialKind::Glass { reflectance, transmittance, roughness, ior } => {
                let (r, t, eta) = (reflectance, transmittance, sane_ior(ior));
                if roughness > 0.0 {
                    let microfacet = Microfacet::new(opt.dielectric_distribution, roughness);
                    Self::RoughDielectric { r, t, eta, microfacet, fresnel: opt.fresnel }
                } else {
                    Self::Dielectric { r, t, eta, fresnel: opt.fresnel }
                }
            }
            MaterialKind::Microfacet { alpha, eta, k } => {
                Self::Conductor { eta, k, microfacet: Microfacet::new(opt.conductor_distribution, alpha) }
            }
        }
    }

    /// The same model with dielectric Fresnel term `fresnel` (no change for other models).
    #[must_use]
    pub fn with_fresnel(mut self, model: FresnelModel) -> Self {
        if let Self::Dielectric { fresnel, .. } | Self::RoughDielectric { fresnel, .. } = &mut self {
            *fresnel = model;
        }
        self
    }

    /// Whether the model transmits light (the dielectrics), so that both sides of the surface
    /// are valid for `wi`.
    #[must_use]
    pub fn transmits(&self) -> bool {
        matches!(self, Self::Dielectric { .. } | Self::Refraction { .. } | Self::RoughDielectric { .. })
    }

    /// Whether every lobe is a Dirac delta (no light sampling can help).
    #[must_use]
    pub fn is_delta(&self) -> bool {
        match *self {
            Self::Mirror { .. } | Self::Dielectric { .. } | Self::Refraction { .. } => true,
            Self::RoughDielectric { eta, microfacet, .. } => microfacet.is_smooth() || eta == 1.0,
            Self::Conductor { microfacet, .. } => microfacet.is_smooth(),
            Self::Diffuse { .. } | Self::Black => false,
        }
    }

    /// Which of [`Self::sample_f`]'s numbers the model reads: (`uc`, `u`). A sampler may skip
    /// the others (their values do not matter).
    #[must_use]
    pub fn sample_uses(&self) -> (bool, bool) {
        match *self {
            Self::Diffuse { .. } | Self::Conductor { .. } => (false, true),
            Self::Dielectric { .. } => (true, false),
            Self::RoughDielectric { eta, microfacet, .. } => (true, !(microfacet.is_smooth() || eta == 1.0)),
            Self::Mirror { .. } | Self::Refraction { .. } | Self::Black => (false, false),
        }
    }

    /// f(wo, wi), local frame, without the cosine.
    #[must_use]
    pub fn f(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        if self.is_delta() {
            return Vec3::ZERO;
        }
        match *self {
            Self::Diffuse { r } if wo.z * wi.z > 0.0 => r * FRAC_1_PI,
            Self::RoughDielectric { r, t, eta, microfacet, fresnel } => {
                dielectric::Rough { r, t, eta, mf: microfacet, fresnel }.f(wo, wi)
            }
            Self::Conductor { eta, k, microfacet } => conductor::Conductor { eta, k, mf: microfacet }.f(wo, wi),
            _ => Vec3::ZERO,
        }
    }

    /// Density of [`Bxdf::sample_f`] choosing `wi` given `wo` (local frame), per solid angle
    /// (zero for delta lobes).
    #[must_use]
    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        if self.is_delta() {
            return 0.0;
        }
        match *self {
            Self::Diffuse { .. } if wo.z * wi.z > 0.0 => wi.z.abs() * FRAC_1_PI,
            Self::RoughDielectric { r, t, eta, microfacet, fresnel } => {
                dielectric::Rough { r, t, eta, mf: microfacet, fresnel }.pdf(wo, wi)
            }
            Self::Conductor { eta, k, microfacet } => conductor::Conductor { eta, k, mf: microfacet }.pdf(wo, wi),
            _ => 0.0,
        }
    }

    /// [`Bxdf::f`] and [`Bxdf::pdf`] together (Mitsuba's `eval_pdf`): the same values, with
    /// the work they share done once.
    #[must_use]
    pub fn eval_pdf(&self, wo: Vec3, wi: Vec3) -> (Vec3, f32) {
        match *self {
            Self::Diffuse { r } if wo.z * wi.z > 0.0 => (r * FRAC_1_PI, wi.z.abs() * FRAC_1_PI),
            Self::Diffuse { .. } => (Vec3::ZERO, 0.0),
            _ => (self.f(wo, wi), self.pdf(wo, wi)),
        }
    }

    /// Samples `wi` given `wo` (local frame) from uniform numbers: `uc` chooses among lobes
    /// (reflection vs transmission), `u` places the direction.
    #[must_use]
    pub fn sample_f(&self, wo: Vec3, uc: f32, u: Vec2) -> Option<BsdfSample> {
        match *self {
            Self::Diffuse { r } => {
                let mut wi = warp::square_to_cosine_hemisphere(u);
                if wo.z < 0.0 {
                    wi.z = -wi.z;
                }
                let pdf = wi.z.abs() * FRAC_1_PI;
                (pdf > 0.0).then_some(BsdfSample { f: r * FRAC_1_PI, wi, pdf, is_delta: false, eta: 1.0 })
            }
            Self::Mirror { r } => {
                let wi = Vec3::new(-wo.x, -wo.y, wo.z);
                // f·cos/pdf = r: the delta's weight is r / |cos θ|.
                (wo.z != 0.0).then(|| BsdfSample { f: r / wi.z.abs(), wi, pdf: 1.0, is_delta: true, eta: 1.0 })
            }
            Self::Dielectric { r, t, eta, fresnel } => dielectric::sample_smooth(wo, uc, r, t, eta, fresnel),
            Self::Refraction { t, eta } => dielectric::sample_refraction(wo, t, eta),
            Self::RoughDielectric { r, t, eta, microfacet, fresnel } => {
                if microfacet.is_smooth() || eta == 1.0 {
                    dielectric::sample_smooth(wo, uc, r, t, eta, fresnel)
                } else {
                    dielectric::Rough { r, t, eta, mf: microfacet, fresnel }.sample(wo, uc, u)
                }
            }
            Self::Conductor { eta, k, microfacet } => conductor::Conductor { eta, k, mf: microfacet }.sample(wo, u),
            Self::Black => None,
        }
    }
}

/// A BSDF at one surface point: a [`Bxdf`] in the local shading frame.
#[derive(Clone, Copy, Debug)]
pub struct Bsdf {
    frame: Frame,
    /// Geometric normal, for leak checks.
    ng: Vec3,
    bxdf: Bxdf,
}

impl Bsdf {
    /// The BSDF of `bxdf` at a point with shading normal `ns` and geometric normal `ng`.
    #[must_use]
    pub fn new(bxdf: Bxdf, ns: Vec3, ng: Vec3) -> Self {
        Self { frame: Frame::from_normal(ns), ng, bxdf }
    }

    /// The scattering model.
    #[must_use]
    pub fn bxdf(&self) -> &Bxdf {
        &self.bxdf
    }

    /// Whether every lobe is a delta.
    #[must_use]
    pub fn is_delta(&self) -> bool {
        self.bxdf.is_delta()
    }

    /// Which of [`Self::sample_f`]'s numbers it reads: (`uc`, `u`) (see [`Bxdf::sample_uses`]).
    #[inline]
    #[must_use]
    pub fn sample_uses(&self) -> (bool, bool) {
        self.bxdf.sample_uses()
    }

    /// Whether the pair (`wo`, `wi`) is one the BSDF may scatter: always for models that
    /// transmit; for reflection-only models, only when the geometric normal agrees with the
    /// shading frame on whether `wi` is reflected or transmitted.
    ///
    /// Where shading and geometric normals disagree (along the silhouettes of coarse
    /// smooth-shaded meshes), a reflection-only surface would otherwise leak light through
    /// itself. A dielectric has light on both sides anyway: its side (index 1 or `eta`) and
    /// its lobes are decided in the shading frame alone, and the continuation ray leaves on
    /// whichever geometric side its direction points to ([`crate::geometry`]'s ray spawning).
    /// This is what pbrt-v4 and Mitsuba 3 do; dropping such glass paths, as the geometric
    /// check did, lost 25–40 % of the light along the lower silhouettes of CBgems' gems.
    #[inline]
    fn admits(&self, wo: Vec3, wi: Vec3, lo: Vec3, li: Vec3) -> bool {
        if self.bxdf.transmits() {
            return true;
        }
        let reflect = wo.dot(self.ng) * wi.dot(self.ng) > 0.0;
        reflect == (lo.z * li.z > 0.0)
    }

    /// f(wo, wi) for world-space directions, without the cosine (zero for pairs the leak check
    /// refuses: for a reflection-only model, those that the geometric normal and the shading
    /// frame disagree on, one seeing a reflection and the other a transmission).
    #[must_use]
    pub fn f(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        let (lo, li) = (self.frame.to_local(wo), self.frame.to_local(wi));
        if !self.admits(wo, wi, lo, li) {
            return Vec3::ZERO;
        }
        self.bxdf.f(lo, li)
    }

    /// Density of sampling `wi` (world space) given `wo`, per solid angle: zero where
    /// [`Bsdf::sample_f`] never returns `wi` (the pairs the leak check of [`Bsdf::f`] refuses),
    /// so that it agrees with what sampling does and with [`Bsdf::f`].
    #[must_use]
    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        let (lo, li) = (self.frame.to_local(wo), self.frame.to_local(wi));
        if !self.admits(wo, wi, lo, li) {
            return 0.0;
        }
        self.bxdf.pdf(lo, li)
    }

    /// [`Bsdf::f`] and [`Bsdf::pdf`] together, each exactly as those return it, with the
    /// frame change and the leak check done once (Mitsuba's `eval_pdf`).
    #[must_use]
    pub fn eval_pdf(&self, wo: Vec3, wi: Vec3) -> (Vec3, f32) {
        let (lo, li) = (self.frame.to_local(wo), self.frame.to_local(wi));
        if !self.admits(wo, wi, lo, li) {
            return (Vec3::ZERO, 0.0);
        }
        self.bxdf.eval_pdf(lo, li)
    }

    /// Samples an incident direction (world space) given `wo`; `uc` chooses among lobes, `u`
    /// places the direction. Samples that the leak check of [`Bsdf::f`] refuses are `None`.
    #[must_use]
    pub fn sample_f(&self, wo: Vec3, uc: f32, u: Vec2) -> Option<BsdfSample> {
        let lo = self.frame.to_local(wo);
        let mut s = self.bxdf.sample_f(lo, uc, u)?;
        let li = s.wi;
        s.wi = self.frame.to_world(li);
        self.admits(wo, s.wi, lo, li).then_some(s)
    }

    /// cos θ of a world direction with the shading normal.
    #[must_use]
    pub fn abs_cos(&self, w: Vec3) -> f32 {
        w.dot(self.frame.n).abs()
    }
}
