//! BSDFs: how surfaces scatter light.
//!
//! # Conventions
//! - `wo` (toward the camera / previous path vertex) and `wi` (toward the light / next vertex)
//!   both point **away** from the surface.
//! - BSDFs work in the local shading frame: z is the shading normal, so `cos θ = w.z`.
//!   [`Bsdf`] converts from world space with the hit's [`Frame`].
//! - [`Bsdf::f`] is the BSDF value **without** the cosine factor; [`Bsdf::pdf`] is a density per
//!   unit solid angle; delta lobes (mirror, smooth glass) are flagged in [`BsdfSample::is_delta`],
//!   their `f` and `pdf` are then the weights of the Dirac deltas, and `f`/`pdf` evaluated at a
//!   given direction are zero.
//! - Radiance is linear RGB.
use pathtracer_math::{Frame, Vec2, Vec3, warp};
use pathtracer_scene::MaterialKind;
use std::f32::consts::FRAC_1_PI;

/// A sampled direction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BsdfSample {
    /// The BSDF value for (wo, wi), without the cosine.
    pub f: Vec3,
    /// The sampled direction (world space), pointing away from the surface.
    pub wi: Vec3,
    /// Density of `wi` per unit solid angle (for delta lobes: the probability of the lobe).
    pub pdf: f32,
    /// Whether `wi` was chosen by a Dirac delta (no other direction could have been).
    pub is_delta: bool,
    /// Relative index of refraction η_i/η_t if the sample was transmitted, else 1.
    pub eta: f32,
}

/// The closed set of scattering models.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Bxdf {
    /// Lambertian reflection: f = R/π.
    Diffuse {
        /// Reflectance.
        r: Vec3,
    },
    /// Perfect specular reflection (delta).
    Mirror {
        /// Reflectance.
        r: Vec3,
    },
    /// Reflects nothing (emitters and light panels).
    Black,
}

/// A BSDF at one surface point: a [`Bxdf`] in the local shading frame.
#[derive(Clone, Copy, Debug)]
pub struct Bsdf {
    frame: Frame,
    /// Geometric normal, for leak checks.
    ng: Vec3,
    bxdf: Bxdf,
}

impl Bxdf {
    /// The scattering model of a material. Microfacet conductors, glass and refraction are not
    /// implemented yet: they are rendered as Lambertian (reflectance 0.5 for the conductor,
    /// the tint for the dielectrics) until the materials issue lands, and the CLI warns.
    #[must_use]
    pub fn from_material(kind: &MaterialKind) -> Self {
        match *kind {
            MaterialKind::Diffuse { reflectance } => Self::Diffuse { r: reflectance },
            MaterialKind::Mirror { reflectance } => Self::Mirror { r: reflectance },
            MaterialKind::Emission { .. } => Self::Black,
            MaterialKind::Glass { transmittance, .. } | MaterialKind::Refraction { transmittance, .. } => {
                Self::Diffuse { r: transmittance * 0.8 }
            }
            MaterialKind::Microfacet { .. } => Self::Diffuse { r: Vec3::splat(0.5) },
        }
    }

    /// Whether every lobe is a Dirac delta (no light sampling can help).
    #[must_use]
    pub fn is_delta(&self) -> bool {
        matches!(self, Self::Mirror { .. })
    }

    /// f(wo, wi), local frame, without the cosine.
    #[must_use]
    pub fn f(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        match *self {
            Self::Diffuse { r } if wo.z * wi.z > 0.0 => r * FRAC_1_PI,
            _ => Vec3::ZERO,
        }
    }

    /// Density of [`Bxdf::sample_f`] choosing `wi` given `wo` (local frame), per solid angle.
    #[must_use]
    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        match *self {
            Self::Diffuse { .. } if wo.z * wi.z > 0.0 => wi.z.abs() * FRAC_1_PI,
            _ => 0.0,
        }
    }

    /// Samples `wi` given `wo` (local frame) from uniform numbers: `uc` chooses among lobes,
    /// `u` places the direction.
    #[must_use]
    pub fn sample_f(&self, wo: Vec3, _uc: f32, u: Vec2) -> Option<BsdfSample> {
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
            Self::Black => None,
        }
    }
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

    /// f(wo, wi) for world-space directions, without the cosine. Reflection and transmission
    /// are told apart by the geometric normal, so shading normals cannot leak light through a
    /// surface.
    #[must_use]
    pub fn f(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        let (lo, li) = (self.frame.to_local(wo), self.frame.to_local(wi));
        let reflect = wo.dot(self.ng) * wi.dot(self.ng) > 0.0;
        let same_side_shading = lo.z * li.z > 0.0;
        if reflect != same_side_shading {
            return Vec3::ZERO;
        }
        self.bxdf.f(lo, li)
    }

    /// Density of sampling `wi` (world space) given `wo`, per solid angle.
    #[must_use]
    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        self.bxdf.pdf(self.frame.to_local(wo), self.frame.to_local(wi))
    }

    /// Samples an incident direction (world space) given `wo`; `uc` chooses among lobes, `u`
    /// places the direction.
    #[must_use]
    pub fn sample_f(&self, wo: Vec3, uc: f32, u: Vec2) -> Option<BsdfSample> {
        let lo = self.frame.to_local(wo);
        let mut s = self.bxdf.sample_f(lo, uc, u)?;
        s.wi = self.frame.to_world(s.wi);
        // A sample that crosses the geometric surface while the shading frame says reflection
        // (or the reverse) would leak light: refuse it.
        let reflect = wo.dot(self.ng) * s.wi.dot(self.ng) > 0.0;
        let local_reflect = lo.z * self.frame.to_local(s.wi).z > 0.0;
        (reflect == local_reflect).then_some(s)
    }

    /// cos θ of a world direction with the shading normal.
    #[must_use]
    pub fn abs_cos(&self, w: Vec3) -> f32 {
        w.dot(self.frame.n).abs()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pathtracer_math::Pcg32;

    #[test]
    fn diffuse_sample_matches_f_and_pdf() {
        let b = Bxdf::Diffuse { r: Vec3::new(0.2, 0.5, 0.8) };
        let mut rng = Pcg32::new(3, 3);
        let wo = Vec3::new(0.3, -0.2, 0.9).normalize();
        for _ in 0..1000 {
            let s = b.sample_f(wo, 0.5, Vec2::new(rng.next_f32(), rng.next_f32())).unwrap();
            assert!((s.pdf - b.pdf(wo, s.wi)).abs() < 1e-5);
            assert!((s.f - b.f(wo, s.wi)).length() < 1e-6);
            assert!(s.wi.z > 0.0 && !s.is_delta);
        }
        // Below the surface: no reflection.
        assert_eq!(b.f(wo, Vec3::new(0.0, 0.0, -1.0)), Vec3::ZERO);
    }

    #[test]
    fn white_diffuse_conserves_energy_exactly_in_expectation() {
        // ∫ f cos dω = R: the sample weight f·cos/pdf is exactly R for cosine sampling.
        let b = Bxdf::Diffuse { r: Vec3::ONE };
        let wo = Vec3::Z;
        let mut rng = Pcg32::new(1, 2);
        for _ in 0..100 {
            let s = b.sample_f(wo, 0.5, Vec2::new(rng.next_f32(), rng.next_f32())).unwrap();
            let w = s.f * s.wi.z / s.pdf;
            assert!((w - Vec3::ONE).abs().max_element() < 1e-4, "{w}");
        }
    }

    #[test]
    fn mirror_reflects_about_the_normal() {
        let b = Bxdf::Mirror { r: Vec3::splat(0.9) };
        let wo = Vec3::new(0.6, 0.0, 0.8);
        let s = b.sample_f(wo, 0.5, Vec2::ZERO).unwrap();
        assert!((s.wi - Vec3::new(-0.6, 0.0, 0.8)).length() < 1e-6 && s.is_delta);
        assert!((s.f * s.wi.z / s.pdf - Vec3::splat(0.9)).length() < 1e-6);
        assert_eq!(b.f(wo, s.wi), Vec3::ZERO, "a delta has no density at a given direction");
    }
}
