//! Integrators: what radiance a camera ray carries back.
//!
//! # Conventions
//! - Radiance is linear RGB.
//! - Depth counts bounces as CS184 does: camera rays carry depth = `max_depth`; `0` shows
//!   emitted light only, `1` direct light, each further unit one more bounce.
use crate::geometry::{RayCounters, SceneGeometry};
use crate::sampler::IndependentSampler;
use pathtracer_math::{Ray, Vec3};
use pathtracer_scene::Scene;

/// The integrators the renderer offers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum IntegratorKind {
    /// The shading normal at the first hit as a colour: `n·0.5 + 0.5` (black where the ray
    /// escapes). The normal is the interpolated vertex normal as the mesh's winding orients it,
    /// not flipped toward the viewer.
    #[default]
    Normals,
}

impl IntegratorKind {
    /// All integrators with their command-line names.
    pub const ALL: &'static [(&'static str, IntegratorKind)] = &[("normals", IntegratorKind::Normals)];

    /// The integrator called `name`.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.iter().find(|(n, _)| *n == name).map(|&(_, k)| k)
    }
}

/// Everything an integrator reads.
pub struct IntegratorContext<'a> {
    /// The scene model (materials, lights, meshes).
    pub scene: &'a Scene,
    /// Its geometry.
    pub geometry: &'a SceneGeometry,
}

impl IntegratorKind {
    /// The radiance arriving along `ray` (toward its origin).
    #[inline]
    pub fn li(
        &self,
        ctx: &IntegratorContext,
        ray: &Ray,
        _sampler: &mut IndependentSampler,
        counters: &mut RayCounters,
    ) -> Vec3 {
        match self {
            Self::Normals => {
                ctx.geometry
                    .intersect(ctx.scene, ray, counters)
                    .map_or(Vec3::ZERO, |si| si.ns * 0.5 + Vec3::splat(0.5))
            }
        }
    }
}
