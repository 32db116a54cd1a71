//! Integrators: what radiance a camera ray carries back.
//!
//! # Conventions
//! - Radiance is linear RGB; `wo` points back along the incoming ray (away from the surface).
//! - Depth counts bounces as CS184 does: camera rays carry depth = `max_depth`; `0` shows
//!   emitted light only, `1` direct light, each further unit one more bounce.
//! - Direct light at a point is estimated with `light_samples` samples (CS184's `-l`); each
//!   light sample picks one light in proportion to its power ([`LightDistribution`]), so in a
//!   scene with a single area light this is exactly CS184's "samples per area light".
use crate::bsdf::{Bsdf, Bxdf};
use crate::geometry::{RayCounters, SurfaceInteraction};
use crate::light::LightDistribution;
use crate::render_scene::RenderScene;
use crate::sampler::IndependentSampler;
use pathtracer_math::{Frame, Ray, Vec3, warp};

/// The integrators the renderer offers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum IntegratorKind {
    /// The shading normal at the first hit as a colour: `n·0.5 + 0.5` (black where the ray
    /// escapes). The normal is the interpolated vertex normal as the mesh's winding orients it,
    /// not flipped toward the viewer.
    Normals,
    /// Emitted light seen directly plus direct illumination at the first hit (one bounce).
    #[default]
    Direct,
}

impl IntegratorKind {
    /// All integrators with their command-line names.
    pub const ALL: &'static [(&'static str, IntegratorKind)] =
        &[("normals", IntegratorKind::Normals), ("direct", IntegratorKind::Direct)];

    /// The integrator called `name`.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.iter().find(|(n, _)| *n == name).map(|&(_, k)| k)
    }
}

/// How direct light is estimated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum DirectStrategy {
    /// Uniform hemisphere sampling around the shading normal (CS184's `-H`): only light that a
    /// sampled ray happens to hit counts; point, spot and directional lights are never found.
    Hemisphere,
    /// Light importance sampling: a point on a light, a shadow ray.
    Lights,
    /// Light and BSDF samples combined by multiple importance sampling with the power heuristic
    /// (Veach 1997, β = 2).
    #[default]
    Mis,
}

impl DirectStrategy {
    /// All strategies with their command-line names.
    pub const ALL: &'static [(&'static str, DirectStrategy)] = &[
        ("hemisphere", DirectStrategy::Hemisphere),
        ("lights", DirectStrategy::Lights),
        ("mis", DirectStrategy::Mis),
    ];

    /// The strategy called `name`.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.iter().find(|(n, _)| *n == name).map(|&(_, k)| k)
    }
}

/// The power heuristic with β = 2 for `nf` samples of density `f_pdf` against `ng` of `g_pdf`.
#[inline]
#[must_use]
pub fn power_heuristic(nf: f32, f_pdf: f32, ng: f32, g_pdf: f32) -> f32 {
    let (f, g) = (nf * f_pdf, ng * g_pdf);
    if f.is_infinite() {
        return 1.0;
    }
    let (f2, g2) = (f * f, g * g);
    if f2 + g2 == 0.0 { 0.0 } else { f2 / (f2 + g2) }
}

/// Everything an integrator needs besides the ray.
pub struct Integrator<'a> {
    /// The scene.
    pub scene: &'a RenderScene,
    /// What to compute.
    pub kind: IntegratorKind,
    /// How direct light is estimated.
    pub direct: DirectStrategy,
    /// Light samples per shading point (`-l`).
    pub light_samples: u32,
    /// Maximum depth (`-m`).
    pub max_depth: u32,
}

impl Integrator<'_> {
    /// The BSDF at a hit.
    #[must_use]
    pub fn bsdf(&self, si: &SurfaceInteraction) -> Bsdf {
        let kind = &self.scene.scene.materials[si.material as usize].kind;
        Bsdf::new(Bxdf::from_material(kind), si.ns, si.n)
    }

    /// Radiance emitted by the surface at `si` toward `wo`.
    #[must_use]
    pub fn emitted(&self, si: &SurfaceInteraction, wo: Vec3) -> Vec3 {
        si.light.map_or(Vec3::ZERO, |l| self.scene.lights[l as usize].le(si.n, wo))
    }

    /// The radiance arriving along `ray` (toward its origin).
    pub fn li(&self, ray: &Ray, sampler: &mut IndependentSampler, counters: &mut RayCounters) -> Vec3 {
        let geometry = &self.scene.geometry;
        let Some(si) = geometry.intersect(&self.scene.scene, ray, counters) else {
            return match self.kind {
                IntegratorKind::Normals => Vec3::ZERO,
                IntegratorKind::Direct => self.scene.le_escaped(ray.d),
            };
        };
        match self.kind {
            IntegratorKind::Normals => si.ns * 0.5 + Vec3::splat(0.5),
            IntegratorKind::Direct => {
                let wo = -ray.d;
                let mut l = self.emitted(&si, wo);
                if self.max_depth >= 1 {
                    let bsdf = self.bsdf(&si);
                    l += self.estimate_direct(&si, &bsdf, wo, sampler, counters);
                }
                l
            }
        }
    }

    /// Direct light reflected toward `wo` at `si`: the average of `light_samples` estimates
    /// by the chosen [`DirectStrategy`]. Emission of the point itself is not included.
    pub fn estimate_direct(
        &self,
        si: &SurfaceInteraction,
        bsdf: &Bsdf,
        wo: Vec3,
        sampler: &mut IndependentSampler,
        counters: &mut RayCounters,
    ) -> Vec3 {
        let n = self.light_samples.max(1);
        let mut sum = Vec3::ZERO;
        for _ in 0..n {
            sum += match self.direct {
                DirectStrategy::Hemisphere => self.sample_hemisphere(si, bsdf, wo, sampler, counters),
                DirectStrategy::Lights => self.sample_light(si, bsdf, wo, sampler, counters, false),
                DirectStrategy::Mis => {
                    self.sample_light(si, bsdf, wo, sampler, counters, true)
                        + self.sample_bsdf(si, bsdf, wo, sampler, counters)
                }
            };
        }
        sum / n as f32
    }

    /// One uniform-hemisphere sample: Le(wi)·f·cos / (1/2π) if the ray hits an emitter.
    fn sample_hemisphere(
        &self,
        si: &SurfaceInteraction,
        bsdf: &Bsdf,
        wo: Vec3,
        sampler: &mut IndependentSampler,
        counters: &mut RayCounters,
    ) -> Vec3 {
        let u = sampler.get_2d();
        let n = if si.ns.dot(wo) >= 0.0 { si.ns } else { -si.ns };
        let wi = Frame::from_normal(n).to_world(warp::square_to_uniform_hemisphere(u));
        let pdf = warp::square_to_uniform_hemisphere_pdf(Vec3::Z);
        let f = bsdf.f(wo, wi) * bsdf.abs_cos(wi);
        if f == Vec3::ZERO {
            return Vec3::ZERO;
        }
        let le = self.incident_emission(si, wi, counters).0;
        f * le / pdf
    }

    /// Radiance emitted toward `si` along `wi` by whatever the ray from `si` reaches (an
    /// emitter or the environment), with the density light sampling would give that direction
    /// (light choice included).
    fn incident_emission(&self, si: &SurfaceInteraction, wi: Vec3, counters: &mut RayCounters) -> (Vec3, f32) {
        let ray = si.spawn_ray(wi);
        let dist: &LightDistribution = &self.scene.light_distribution;
        match self.scene.geometry.intersect(&self.scene.scene, &ray, counters) {
            Some(hit) => match hit.light {
                Some(li) => {
                    let light = &self.scene.lights[li as usize];
                    let le = light.le(hit.n, -wi);
                    let pdf = dist.pmf(li as usize) * light.pdf_li(si.p, wi, hit.p, hit.n);
                    (le, pdf)
                }
                None => (Vec3::ZERO, 0.0),
            },
            None => {
                let mut le = Vec3::ZERO;
                let mut pdf = 0.0;
                for &i in &self.scene.infinite_lights {
                    let light = &self.scene.lights[i];
                    le += light.le_escaped(wi);
                    pdf += dist.pmf(i) * light.pdf_li(si.p, wi, Vec3::ZERO, Vec3::ZERO);
                }
                (le, pdf)
            }
        }
    }

    /// One light sample (a light chosen by power, a point on it, a shadow ray), MIS-weighted
    /// against BSDF sampling when `mis` is set.
    fn sample_light(
        &self,
        si: &SurfaceInteraction,
        bsdf: &Bsdf,
        wo: Vec3,
        sampler: &mut IndependentSampler,
        counters: &mut RayCounters,
        mis: bool,
    ) -> Vec3 {
        let u_light = sampler.get_1d();
        let u = sampler.get_2d();
        if bsdf.is_delta() {
            return Vec3::ZERO;
        }
        let Some((li, p_choose)) = self.scene.light_distribution.sample(u_light) else {
            return Vec3::ZERO;
        };
        let light = &self.scene.lights[li];
        let Some(ls) = light.sample_li(si.p, u) else {
            return Vec3::ZERO;
        };
        if ls.pdf <= 0.0 || ls.li == Vec3::ZERO {
            return Vec3::ZERO;
        }
        let f = bsdf.f(wo, ls.wi) * bsdf.abs_cos(ls.wi);
        if f == Vec3::ZERO {
            return Vec3::ZERO;
        }
        if self.scene.geometry.occluded(&si.spawn_shadow_ray(ls.wi, ls.dist), counters) {
            return Vec3::ZERO;
        }
        let p_light = p_choose * ls.pdf;
        let weight = if ls.is_delta || !mis { 1.0 } else { power_heuristic(1.0, p_light, 1.0, bsdf.pdf(wo, ls.wi)) };
        f * ls.li * weight / p_light
    }

    /// One BSDF sample that reaches an emitter, MIS-weighted against light sampling.
    fn sample_bsdf(
        &self,
        si: &SurfaceInteraction,
        bsdf: &Bsdf,
        wo: Vec3,
        sampler: &mut IndependentSampler,
        counters: &mut RayCounters,
    ) -> Vec3 {
        let uc = sampler.get_1d();
        let u = sampler.get_2d();
        let Some(bs) = bsdf.sample_f(wo, uc, u) else {
            return Vec3::ZERO;
        };
        let f = bs.f * bsdf.abs_cos(bs.wi);
        if f == Vec3::ZERO || bs.pdf <= 0.0 {
            return Vec3::ZERO;
        }
        let (le, p_light) = self.incident_emission(si, bs.wi, counters);
        if le == Vec3::ZERO {
            return Vec3::ZERO;
        }
        let weight = if bs.is_delta { 1.0 } else { power_heuristic(1.0, bs.pdf, 1.0, p_light) };
        f * le * weight / bs.pdf
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn power_heuristic_weights_sum_to_one() {
        for (a, b) in [(0.3f32, 2.0f32), (1.0, 1.0), (5.0, 0.01)] {
            let s = power_heuristic(1.0, a, 1.0, b) + power_heuristic(1.0, b, 1.0, a);
            assert!((s - 1.0).abs() < 1e-6);
        }
        assert_eq!(power_heuristic(1.0, 0.0, 1.0, 0.0), 0.0);
        assert_eq!(power_heuristic(1.0, f32::INFINITY, 1.0, 1.0), 1.0);
    }
}
