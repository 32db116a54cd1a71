//! Conductors: a microfacet BRDF (Cook–Torrance form, Walter et al. 2007 eq. 20) with the
//! complex-IOR Fresnel term, or a smooth mirror when the roughness is negligible.
//!
//! The surface is two-sided: for `ωo.z < 0` both directions are mirrored to `z > 0`.
use super::BsdfSample;
use super::fresnel::{fr_conductor, reflect};
use super::microfacet::Microfacet;
use pathtracer_math::{Vec2, Vec3};

/// Parameters of a conductor.
#[derive(Clone, Copy)]
pub(super) struct Conductor {
    pub eta: Vec3,
    pub k: Vec3,
    pub mf: Microfacet,
}

/// Mirrors `w` to the upper hemisphere when `wo` is below.
#[inline]
fn up(w: Vec3, flip: bool) -> Vec3 {
    if flip { -w } else { w }
}

impl Conductor {
    /// `f = F(ωo·m) D(m) G(ωo, ωi) / (4 cos θo cos θi)` with `m = (ωo + ωi)/|ωo + ωi|`;
    /// zero for a smooth conductor (a delta) and across the surface.
    pub fn f(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        if self.mf.is_smooth() {
            return Vec3::ZERO;
        }
        let flip = wo.z < 0.0;
        let (wo, wi) = (up(wo, flip), up(wi, flip));
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return Vec3::ZERO;
        }
        let wm = wo + wi;
        if wm.length_squared() == 0.0 {
            return Vec3::ZERO;
        }
        let wm = wm.normalize();
        let fr = fr_conductor(wo.dot(wm), self.eta, self.k);
        fr * (self.mf.d(wm) * self.mf.g(wo, wi) / (4.0 * wo.z * wi.z))
    }

    /// `D_ωo(m) / (4 ωo·m)` (visible-normal sampling and the reflection Jacobian).
    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        if self.mf.is_smooth() {
            return 0.0;
        }
        let flip = wo.z < 0.0;
        let (wo, wi) = (up(wo, flip), up(wi, flip));
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return 0.0;
        }
        let wm = wo + wi;
        if wm.length_squared() == 0.0 {
            return 0.0;
        }
        let wm = wm.normalize();
        self.mf.pdf_visible(wo, wm) / (4.0 * wo.dot(wm))
    }

    /// Samples a visible normal and reflects about it (a delta mirror when smooth). A direction
    /// below the surface is a lost sample.
    pub fn sample(&self, wo: Vec3, u: Vec2) -> Option<BsdfSample> {
        if wo.z == 0.0 {
            return None;
        }
        if self.mf.is_smooth() {
            let wi = Vec3::new(-wo.x, -wo.y, wo.z);
            let f = fr_conductor(wo.z.abs(), self.eta, self.k) / wi.z.abs();
            return Some(BsdfSample { f, wi, pdf: 1.0, is_delta: true, eta: 1.0 });
        }
        let flip = wo.z < 0.0;
        let wo = up(wo, flip);
        let wm = self.mf.sample_visible(wo, u);
        let wi = reflect(wo, wm);
        let cos_om = wo.dot(wm);
        if wi.z <= 0.0 || cos_om <= 0.0 {
            return None;
        }
        let pdf = self.mf.pdf_visible(wo, wm) / (4.0 * cos_om);
        if pdf <= 0.0 {
            return None;
        }
        let fr = fr_conductor(cos_om, self.eta, self.k);
        let f = fr * (self.mf.d(wm) * self.mf.g(wo, wi) / (4.0 * wo.z * wi.z));
        Some(BsdfSample { f, wi: up(wi, flip), pdf, is_delta: false, eta: 1.0 })
    }
}
