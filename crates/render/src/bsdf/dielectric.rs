//! Dielectrics: the smooth Fresnel interface, CS184's refraction-only interface and the rough
//! (microfacet) interface of Walter et al. 2007.
//!
//! `eta` is always `η_inside/η_outside` with the outside (`z > 0`, where the shading normal
//! points) of index 1. Transmitted samples report `BsdfSample::eta = η_t/η_i` along the sampled
//! path (`eta` when entering, `1/eta` when leaving), and their `f` is divided by it squared:
//! radiance, not importance, is transported (pbrt-v4 `TransportMode::Radiance`).
use super::BsdfSample;
use super::fresnel::{FresnelModel, reflect, refract};
use super::microfacet::Microfacet;
use pathtracer_math::{Vec2, Vec3};

/// Smooth dielectric (pbrt-v4 `DielectricBxDF`, specular case): reflection with probability
/// `F(cos θo)`, refraction with probability `1 − F`. The sample weights `f·|cos θi|/pdf` are
/// `r` (reflection) and `t/η²` (refraction).
pub(super) fn sample_smooth(
    wo: Vec3,
    uc: f32,
    r: Vec3,
    t: Vec3,
    eta: f32,
    fresnel: FresnelModel,
) -> Option<BsdfSample> {
    if wo.z == 0.0 {
        return None;
    }
    let fr = fresnel.reflectance(wo.z, eta);
    if uc < fr {
        let wi = Vec3::new(-wo.x, -wo.y, wo.z);
        Some(BsdfSample { f: r * (fr / wi.z.abs()), wi, pdf: fr, is_delta: true, eta: 1.0 })
    } else {
        let (wi, etap) = refract(wo, Vec3::Z, eta)?;
        if wi.z == 0.0 {
            return None;
        }
        let ft = (1.0 - fr) / wi.z.abs() / (etap * etap);
        Some(BsdfSample { f: t * ft, wi, pdf: 1.0 - fr, is_delta: true, eta: etap })
    }
}

/// Refraction only (CS184's `refraction` material): every sample refracts, with weight `t/η²`
/// and no Fresnel factor. Under total internal reflection there is no refracted direction;
/// rather than losing the path (CS184 returns nothing) it is reflected with weight 1, which is
/// what the Fresnel equations say happens to all of the light there and keeps a white material
/// lossless.
pub(super) fn sample_refraction(wo: Vec3, t: Vec3, eta: f32) -> Option<BsdfSample> {
    if wo.z == 0.0 {
        return None;
    }
    match refract(wo, Vec3::Z, eta) {
        Some((wi, etap)) if wi.z != 0.0 => {
            Some(BsdfSample { f: t / (wi.z.abs() * etap * etap), wi, pdf: 1.0, is_delta: true, eta: etap })
        }
        Some(_) => None,
        None => {
            let wi = Vec3::new(-wo.x, -wo.y, wo.z);
            Some(BsdfSample { f: Vec3::ONE / wi.z.abs(), wi, pdf: 1.0, is_delta: true, eta: 1.0 })
        }
    }
}

/// Parameters of the rough dielectric.
#[derive(Clone, Copy)]
pub(super) struct Rough {
    pub r: Vec3,
    pub t: Vec3,
    pub eta: f32,
    pub mf: Microfacet,
    pub fresnel: FresnelModel,
}

/// What (wo, wi) means for the rough dielectric: the generalised half vector and the relative
/// index along wi.
struct Config {
    reflect: bool,
    /// `η_t/η_i` (1 for reflection).
    etap: f32,
    /// The microfacet normal, upper hemisphere.
    wm: Vec3,
}

impl Rough {
    /// Walter et al. 2007 eq. 16 / pbrt-v4: `m ∝ ±(η_i ωo + η_t ωi)`, i.e. `ωo + etap·ωi`,
    /// turned to `z > 0`; `None` when the pair cannot be connected by a microfacet facing both.
    fn config(&self, wo: Vec3, wi: Vec3) -> Option<Config> {
        let (co, ci) = (wo.z, wi.z);
        if co == 0.0 || ci == 0.0 {
            return None;
        }
        let reflect = co * ci > 0.0;
        let etap = if reflect {
            1.0
        } else if co > 0.0 {
            self.eta
        } else {
            1.0 / self.eta
        };
        let wm = wi * etap + wo;
        if wm.length_squared() == 0.0 {
            return None;
        }
        let mut wm = wm.normalize();
        if wm.z < 0.0 {
            wm = -wm;
        }
        // Discard back-facing microfacets.
        if wm.dot(wi) * ci < 0.0 || wm.dot(wo) * co < 0.0 {
            return None;
        }
        Some(Config { reflect, etap, wm })
    }

    /// Walter et al. 2007 eqs. 20–21 with height-correlated Smith G:
    /// reflection `f = r F D G / (4 |cos θo cos θi|)`; transmission
    /// `f = t (1 − F) D G |ωi·m| |ωo·m| / (|cos θo cos θi| (ωi·m + ωo·m/η)²) / η²` with
    /// `η = η_t/η_i` (the last `1/η²`: radiance transport).
    pub fn f(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        let Some(c) = self.config(wo, wi) else {
            return Vec3::ZERO;
        };
        let fr = self.fresnel.reflectance(wo.dot(c.wm), self.eta);
        let dg = self.mf.d(c.wm) * self.mf.g(wo, wi);
        if c.reflect {
            self.r * (fr * dg / (4.0 * (wo.z * wi.z).abs()))
        } else {
            let s = wi.dot(c.wm) + wo.dot(c.wm) / c.etap;
            let denom = s * s * wi.z * wo.z;
            if denom == 0.0 {
                return Vec3::ZERO;
            }
            let ft = (1.0 - fr) * dg * (wi.dot(c.wm) * wo.dot(c.wm) / denom).abs() / (c.etap * c.etap);
            self.t * ft
        }
    }

    /// `D_ωo(m)` times the Jacobian of `m → ωi` (`1/(4|ωo·m|)` for reflection,
    /// `|ωi·m| / (ωi·m + ωo·m/η)²` for refraction, Walter et al. eqs. 14 and 17) times the
    /// probability `F` or `1 − F` of the lobe.
    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        let Some(c) = self.config(wo, wi) else {
            return 0.0;
        };
        let fr = self.fresnel.reflectance(wo.dot(c.wm), self.eta);
        let pm = self.mf.pdf_visible(wo, c.wm);
        if c.reflect {
            pm / (4.0 * wo.dot(c.wm).abs()) * fr
        } else {
            let s = wi.dot(c.wm) + wo.dot(c.wm) / c.etap;
            if s == 0.0 {
                return 0.0;
            }
            pm * wi.dot(c.wm).abs() / (s * s) * (1.0 - fr)
        }
    }

    /// Samples a visible normal, then reflects (probability `F(ωo·m)`) or refracts through it.
    /// A reflection that ends below the surface is a lost sample (single scattering).
    pub fn sample(&self, wo: Vec3, uc: f32, u: Vec2) -> Option<BsdfSample> {
        if wo.z == 0.0 {
            return None;
        }
        let wm = self.mf.sample_visible(wo, u);
        let cos_om = wo.dot(wm);
        let fr = self.fresnel.reflectance(cos_om, self.eta);
        let pm = self.mf.pdf_visible(wo, wm);
        if pm == 0.0 {
            return None;
        }
        if uc < fr {
            let wi = reflect(wo, wm);
            if wo.z * wi.z <= 0.0 {
                return None;
            }
            let pdf = pm / (4.0 * cos_om.abs()) * fr;
            let f = self.r * (fr * self.mf.d(wm) * self.mf.g(wo, wi) / (4.0 * (wo.z * wi.z).abs()));
            Some(BsdfSample { f, wi, pdf, is_delta: false, eta: 1.0 })
        } else {
            let (wi, etap) = refract(wo, wm, self.eta)?;
            if wo.z * wi.z >= 0.0 {
                return None;
            }
            let s = wi.dot(wm) + cos_om / etap;
            let denom = s * s * wi.z * wo.z;
            if denom == 0.0 {
                return None;
            }
            let pdf = pm * wi.dot(wm).abs() / (s * s) * (1.0 - fr);
            let dg = self.mf.d(wm) * self.mf.g(wo, wi);
            let ft = (1.0 - fr) * dg * (wi.dot(wm) * cos_om / denom).abs() / (etap * etap);
            (pdf > 0.0).then_some(BsdfSample { f: self.t * ft, wi, pdf, is_delta: false, eta: etap })
        }
    }
}
