//! Lights: sampling incident radiance at a point, and the density of doing so.
//!
//! # Conventions
//! - `wi` points from the shading point **toward** the light; pdfs are per unit solid angle at
//!   the shading point (delta lights: 1, with [`LightSample::is_delta`] set).
//! - Area lights ([`Light::Rect`], [`Light::Triangle`], [`Light::Sphere`]) are also geometry:
//!   camera and BSDF rays hit them, and [`Light::le`] gives what they emit toward a direction.
//! - The CGL `area` light is a **one-sided** rectangle that reflects nothing; emissive
//!   triangles and spheres (materials with emission) emit on both sides, like CS184's.
//! - Sampling: a parallelogram light by a bilinear density over it whose corner weights follow
//!   the receiver's cosine and the inverse square ([`Light::sample_li`] takes the receiver's
//!   normal for it); a triangle by the same bilinear warp of the square before the uniform
//!   map onto it; a sphere uniformly in the cone it subtends (by area from inside).
//! - Point and spot lights fall off with the inverse square of the distance (physically; the
//!   files' constant/linear/quadratic attenuation coefficients are ignored, and CS184 applies
//!   no fall-off at all). A spot light's intensity is I·cos^e(θ) inside its cone
//!   (`falloff_angle` is the full cone angle, `falloff_exponent` is e) and 0 outside.
//! - A directional light's colour is the irradiance it gives a surface facing it; the ambient
//!   light is a uniform environment of that radiance.
use crate::distribution::Bilinear2D;
use pathtracer_accel::intersect_sphere;
use pathtracer_math::{Frame, Ray, Vec2, Vec3, Vec4, luminance, warp};
use pathtracer_scene::envmap::EnvironmentMap;
use std::f32::consts::{PI, TAU};
use std::sync::Arc;

#[cfg(test)]
mod env_tests;

/// A light sample seen from a shading point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightSample {
    /// Incident radiance along `-wi` (for delta lights: the irradiance-producing intensity / r²).
    pub li: Vec3,
    /// Unit direction from the shading point toward the light.
    pub wi: Vec3,
    /// Density of `wi` per solid angle (1 for delta lights).
    pub pdf: f32,
    /// Distance to the sampled point (`f32::INFINITY` for lights at infinity).
    pub dist: f32,
    /// Whether the light is a delta light (point, spot, directional).
    pub is_delta: bool,
}

/// How an environment map is sampled.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum EnvSampling {
    /// In proportion to the luminance of the radiance the lookup returns (see
    /// [`EnvironmentLight`]).
    #[default]
    Importance,
    /// Uniformly over the sphere of directions (for comparison: hopeless with a small sun).
    Uniform,
}

impl EnvSampling {
    /// All strategies with their command-line names.
    pub const ALL: &'static [(&'static str, EnvSampling)] =
        &[("importance", EnvSampling::Importance), ("uniform", EnvSampling::Uniform)];

    /// The strategy called `name`.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.iter().find(|(n, _)| *n == name).map(|&(_, k)| k)
    }
}

/// An environment map light: radiance from every direction, looked up bilinearly.
///
/// Importance sampling draws directions with a density per solid angle proportional to the
/// luminance of [`EnvironmentMap::lookup`] itself: in map coordinates (u, v) the lookup is the
/// bilinear interpolant between texel centres (wrapping in u, constant in v above the first and
/// below the last row of centres), and the density is that interpolant times sin θ, with sin θ
/// interpolated linearly between the rows of texel centres and 0 at the poles (which differs
/// from sin θ by less than 1e-5 relative at 512 rows). The bilinear patches are sampled
/// exactly ([`Bilinear2D`]: a patch chosen by hierarchical warping, which keeps a stratified
/// sampler's strata compact on the map, then the interpolant inverted inside it), so
/// radiance / pdf is constant up to that sin θ error, and the density is zero only where the
/// looked-up radiance is.
#[derive(Clone, Debug, PartialEq)]
pub struct EnvironmentLight {
    /// The map (see [`pathtracer_scene::envmap`] for its orientation).
    pub map: EnvironmentMap,
    /// Sampling strategy (uniform when the map is black).
    pub sampling: EnvSampling,
    dist: Bilinear2D,
    power: f32,
}

impl EnvironmentLight {
    /// The light of `map`, with its sampling density (see [`EnvironmentLight`]).
    #[must_use]
    pub fn new(map: EnvironmentMap, sampling: EnvSampling, scene_radius: f32) -> Self {
        let (w, h) = (map.width as usize, map.height as usize);
        // Node rows: the top pole, the H rows of texel centres, the bottom pole; node columns:
        // the W texel-centre columns and the first again (the seam). Cell column i covers
        // u ∈ [(i + ½)/W, (i + 3/2)/W) (mod 1), so x = u − ½/W (mod 1).
        let mut ys = Vec::with_capacity(h + 2);
        let mut weights = Vec::with_capacity(h + 2);
        ys.push(0.0);
        weights.push(0.0);
        for y in 0..h {
            let v = (y as f32 + 0.5) / h as f32;
            ys.push(v);
            weights.push((v * PI).sin().max(0.0));
        }
        ys.push(1.0);
        weights.push(0.0);
        let mut nodes = Vec::with_capacity((w + 1) * (h + 2));
        let mut weighted = 0.0f64;
        for k in 0..h + 2 {
            let y = k.saturating_sub(1).min(h - 1) as i64;
            for x in 0..=w {
                nodes.push(luminance(map.texel(x as i64, y)));
            }
        }
        for y in 0..h {
            let sin_theta = (((y as f32) + 0.5) / h as f32 * PI).sin();
            for x in 0..w {
                weighted += f64::from(luminance(map.texel(x as i64, y as i64)) * sin_theta);
            }
        }
        // Mean radiance over the sphere: Σ L sin θ ΔθΔφ / 4π, with ΔθΔφ = 2π²/(w h).
        let mean = weighted * 2.0 * f64::from(PI) * f64::from(PI) / (w * h) as f64 / (4.0 * f64::from(PI));
        let power = (mean as f32) * 4.0 * PI * PI * scene_radius * scene_radius;
        let dist = Bilinear2D::new(w, ys, nodes, weights);
        let sampling = if dist.integral() > 0.0 { sampling } else { EnvSampling::Uniform };
        Self { dist, map, sampling, power }
    }

    /// Map coordinates (u, v) → the distribution's (x, y).
    fn uv_to_xy(&self, uv: Vec2) -> Vec2 {
        let x = uv.x - 0.5 / self.map.width as f32;
        Vec2::new(if x < 0.0 { x + 1.0 } else { x }, uv.y)
    }

    fn pdf(&self, wi: Vec3) -> f32 {
        match self.sampling {
            EnvSampling::Uniform => warp::square_to_uniform_sphere_pdf(wi),
            EnvSampling::Importance => {
                let uv = EnvironmentMap::direction_to_uv(wi);
                // At the poles the density per solid angle is the limit of its value nearby
                // (both the map density and sin θ go to 0 linearly there): directions within
                // f32 rounding of a pole (where acos returns exactly 0 or π) keep a density.
                let v = uv.y.clamp(1e-6, 1.0 - 1e-6);
                let sin_theta = (v * PI).sin();
                self.dist.pdf(self.uv_to_xy(Vec2::new(uv.x, v))) / (2.0 * PI * PI * sin_theta)
            }
        }
    }

    fn sample(&self, u: Vec2) -> Option<LightSample> {
        let (wi, pdf) = match self.sampling {
            EnvSampling::Uniform => {
                let wi = uniform_sphere_y_up(u);
                (wi, warp::square_to_uniform_sphere_pdf(wi))
            }
            EnvSampling::Importance => {
                let (xy, density) = self.dist.sample(u);
                let x = xy.x + 0.5 / self.map.width as f32;
                let wi = EnvironmentMap::uv_to_direction(Vec2::new(if x >= 1.0 { x - 1.0 } else { x }, xy.y));
                // As in `pdf` (the density is continuous, so the two agree up to rounding).
                let v = xy.y.clamp(1e-6, 1.0 - 1e-6);
                (wi, density / (2.0 * PI * PI * (v * PI).sin()))
            }
        };
        (pdf > 0.0).then(|| LightSample { li: self.map.lookup(wi), wi, pdf, dist: f32::INFINITY, is_delta: false })
    }
}

/// [`warp::square_to_uniform_sphere`] with its pole on +Y (world up) instead of +Z.
fn uniform_sphere_y_up(u: Vec2) -> Vec3 {
    let w = warp::square_to_uniform_sphere(u);
    Vec3::new(w.x, w.z, w.y)
}

/// A light the renderer can sample.
#[derive(Clone, Debug, PartialEq)]
pub enum Light {
    /// A one-sided parallelogram `corner + s·e1 + t·e2`, `s, t ∈ [0, 1]`, emitting toward `n`.
    /// Made with [`Light::rect`], which derives `area`.
    Rect {
        /// One corner.
        corner: Vec3,
        /// First edge.
        e1: Vec3,
        /// Second edge.
        e2: Vec3,
        /// Unit normal of the emitting side.
        n: Vec3,
        /// Emitted radiance.
        radiance: Vec3,
        /// `|e1 × e2|`, kept so that sampling and densities do not recompute it.
        area: f32,
        /// The dual basis of `(e1, e2)` in the light's plane: a point `q` of the plane is
        /// `corner + ((q − corner)·f1)·e1 + ((q − corner)·f2)·e2`.
        f1: Vec3,
        /// See `f1`.
        f2: Vec3,
    },
    /// A two-sided emitting triangle. Made with [`Light::triangle`], which derives `n` and
    /// `area`.
    Triangle {
        /// Vertices.
        p: [Vec3; 3],
        /// Emitted radiance.
        radiance: Vec3,
        /// Unit normal `(p1 − p0) × (p2 − p0)`, normalised.
        n: Vec3,
        /// `|(p1 − p0) × (p2 − p0)| / 2`.
        area: f32,
    },
    /// An emitting sphere (both sides: seen from inside it lights its interior).
    Sphere {
        /// Centre.
        center: Vec3,
        /// Radius.
        radius: f32,
        /// Emitted radiance.
        radiance: Vec3,
    },
    /// An isotropic point light.
    Point {
        /// Position.
        p: Vec3,
        /// Radiant intensity.
        intensity: Vec3,
    },
    /// A spot light.
    Spot {
        /// Position.
        p: Vec3,
        /// Unit axis, the way the light travels.
        axis: Vec3,
        /// Intensity on the axis.
        intensity: Vec3,
        /// cos of the half cone angle.
        cos_cutoff: f32,
        /// Fall-off exponent.
        exponent: f32,
    },
    /// Light from one direction.
    Directional {
        /// Unit direction the light travels.
        dir: Vec3,
        /// Irradiance on a surface facing the light.
        irradiance: Vec3,
        /// Radius of the scene's bounding sphere (for the power estimate).
        scene_radius: f32,
    },
    /// An environment map at infinity.
    Environment(Arc<EnvironmentLight>),
    /// A uniform environment.
    Ambient {
        /// Radiance from every direction.
        radiance: Vec3,
        /// Radius of the scene's bounding sphere (for the power estimate).
        scene_radius: f32,
    },
}

impl Light {
    /// A one-sided parallelogram light (see [`Light::Rect`]).
    #[must_use]
    pub fn rect(corner: Vec3, e1: Vec3, e2: Vec3, n: Vec3, radiance: Vec3) -> Light {
        // The rows of the pseudo-inverse of [e1 e2]: Gram matrix inverted.
        let (g11, g12, g22) = (e1.dot(e1), e1.dot(e2), e2.dot(e2));
        let det = g11 * g22 - g12 * g12;
        let (f1, f2) = if det > 0.0 {
            ((g22 * e1 - g12 * e2) / det, (g11 * e2 - g12 * e1) / det)
        } else {
            (Vec3::ZERO, Vec3::ZERO)
        };
        Light::Rect { corner, e1, e2, n, radiance, area: e1.cross(e2).length(), f1, f2 }
    }

    /// A two-sided triangle light (see [`Light::Triangle`]).
    #[must_use]
    pub fn triangle(p: [Vec3; 3], radiance: Vec3) -> Light {
        let c = (p[1] - p[0]).cross(p[2] - p[0]);
        Light::Triangle { p, radiance, n: c.normalize(), area: 0.5 * c.length() }
    }

    /// Whether the light is a delta light (cannot be hit by rays).
    #[must_use]
    pub fn is_delta(&self) -> bool {
        matches!(self, Self::Point { .. } | Self::Spot { .. } | Self::Directional { .. })
    }

    /// Whether the light is at infinity and seen by rays that escape the scene.
    #[must_use]
    pub fn is_infinite(&self) -> bool {
        matches!(self, Self::Ambient { .. } | Self::Environment(_))
    }

    /// Total emitted power (luminance of the RGB power), used to choose among lights.
    #[must_use]
    pub fn power(&self) -> f32 {
        let phi = match *self {
            Self::Rect { radiance, area, .. } => radiance * PI * area,
            Self::Triangle { radiance, area, .. } => radiance * 2.0 * PI * area,
            Self::Sphere { radius, radiance, .. } => radiance * PI * 4.0 * PI * radius * radius,
            Self::Point { intensity, .. } => intensity * 4.0 * PI,
            Self::Spot { intensity, cos_cutoff, exponent, .. } => {
                // ∫ cos^e θ dω over the cone = 2π (1 − cos^(e+1) θc) / (e + 1)
                intensity * TAU * (1.0 - cos_cutoff.powf(exponent + 1.0)) / (exponent + 1.0)
            }
            Self::Directional { irradiance, scene_radius, .. } => irradiance * PI * scene_radius * scene_radius,
            Self::Ambient { radiance, scene_radius } => radiance * 4.0 * PI * PI * scene_radius * scene_radius,
            Self::Environment(ref e) => return e.power.max(0.0),
        };
        luminance(phi).max(0.0)
    }

    /// Radiance emitted from a point on this light toward `w` (pointing away from the light);
    /// which side emits is the light's own (an area light's normal), not the hit's.
    #[must_use]
    pub fn le(&self, w: Vec3) -> Vec3 {
        match *self {
            Self::Rect { n: ln, radiance, .. } => {
                if ln.dot(w) > 0.0 {
                    radiance
                } else {
                    Vec3::ZERO
                }
            }
            Self::Triangle { radiance, .. } | Self::Sphere { radiance, .. } => radiance,
            _ => Vec3::ZERO,
        }
    }

    /// Radiance arriving along a ray that escaped the scene in direction `d` (infinite lights).
    #[must_use]
    pub fn le_escaped(&self, d: Vec3) -> Vec3 {
        match *self {
            Self::Ambient { radiance, .. } => radiance,
            Self::Environment(ref e) => e.map.lookup(d),
            _ => Vec3::ZERO,
        }
    }

    /// Samples the light as seen from `p`, a point whose surface normal is `np` (the zero
    /// vector where there is no surface, e.g. a point in a medium or a test): parallelogram
    /// lights take it into account (a bilinear density whose corner weights are the geometric
    /// term at each corner, see the module docs); every density of this light seen from `p`
    /// ([`Light::pdf_li`]) must be asked with the same `np`.
    #[must_use]
    pub fn sample_li(&self, p: Vec3, np: Vec3, u: Vec2) -> Option<LightSample> {
        match *self {
            Self::Rect { corner, e1, e2, n, radiance, area, .. } => {
                // One-sided: nothing reaches points behind the panel (nor, by rounding, the
                // sampled point, which is tested again below).
                if n.dot(p - corner) <= 0.0 {
                    return None;
                }
                let (st, pdf_st) = match rect_weights(p, np, corner, e1, e2) {
                    Some(w) => {
                        let st = warp::square_to_bilinear(u, w);
                        (st, warp::square_to_bilinear_pdf(st, w))
                    }
                    None => (u, 1.0),
                };
                let q = corner + st.x * e1 + st.y * e2;
                if n.dot(p - q) <= 0.0 || !(pdf_st > 0.0) {
                    return None;
                }
                area_sample(p, q, n, area, pdf_st, radiance)
            }
            Self::Triangle { p: v, radiance, n, area } => {
                // The square warped by the corner weights first (see `triangle_weights`), then
                // mapped uniformly onto the triangle; the third barycentric as 1 − b0 − b1 (the
                // plane's rounding).
                let (u, density) = match triangle_weights(p, np, v) {
                    Some(w) => {
                        let u = warp::square_to_bilinear(u, w);
                        (u, warp::square_to_bilinear_pdf(u, w))
                    }
                    None => (u, 1.0),
                };
                if !(density > 0.0) {
                    return None;
                }
                let b = warp::square_to_uniform_triangle(u);
                let q = b.x * v[0] + b.y * v[1] + (1.0 - b.x - b.y) * v[2];
                area_sample(p, q, n, area, density, radiance)
            }
            Self::Sphere { center, radius, radiance } => {
                let to_c = center - p;
                let d2 = to_c.length_squared();
                if d2 <= radius * radius {
                    // Inside: uniform by area over the whole sphere.
                    let n = warp::square_to_uniform_sphere(u);
                    return area_sample(p, center + radius * n, n, 4.0 * PI * radius * radius, 1.0, radiance);
                }
                let d = d2.sqrt();
                let sin2_max = (radius * radius / d2).min(1.0);
                let cos_max = (1.0 - sin2_max).max(0.0).sqrt();
                let frame = Frame::from_normal(to_c / d);
                let wi = frame.to_world(warp::square_to_uniform_cone(u, cos_max)).normalize();
                // The cone's edge can miss by rounding: clamp the hit distance to the tangent.
                let t = intersect_sphere(&Ray::new(p, wi), center, radius)
                    .unwrap_or((d2 - radius * radius).max(0.0).sqrt());
                let pdf = warp::square_to_uniform_cone_pdf(Vec3::Z, cos_max);
                (pdf.is_finite()).then_some(LightSample { li: radiance, wi, pdf, dist: t, is_delta: false })
            }
            Self::Point { p: lp, intensity } => {
                let d = lp - p;
                let r2 = d.length_squared();
                (r2 > 0.0).then(|| {
                    let r = r2.sqrt();
                    LightSample { li: intensity / r2, wi: d / r, pdf: 1.0, dist: r, is_delta: true }
                })
            }
            Self::Spot { p: lp, axis, intensity, cos_cutoff, exponent } => {
                let d = lp - p;
                let r2 = d.length_squared();
                if r2 == 0.0 {
                    return None;
                }
                let r = r2.sqrt();
                let wi = d / r;
                let cos = (-wi).dot(axis);
                if cos < cos_cutoff {
                    return None;
                }
                Some(LightSample { li: intensity * cos.powf(exponent) / r2, wi, pdf: 1.0, dist: r, is_delta: true })
            }
            Self::Directional { dir, irradiance, .. } => {
                Some(LightSample { li: irradiance, wi: -dir, pdf: 1.0, dist: f32::INFINITY, is_delta: true })
            }
            Self::Ambient { radiance, .. } => Some(LightSample {
                li: radiance,
                wi: uniform_sphere_y_up(u),
                pdf: warp::square_to_uniform_sphere_pdf(Vec3::Y),
                dist: f32::INFINITY,
                is_delta: false,
            }),
            Self::Environment(ref e) => e.sample(u),
        }
    }

    /// Density (per solid angle at `p`, whose surface normal is `np` as for
    /// [`Light::sample_li`]) with which [`Light::sample_li`] picks direction `wi`, given that
    /// the ray from `p` along `wi` reaches the light at `q` with geometric normal `nq`
    /// (ignored for lights at infinity).
    #[must_use]
    pub fn pdf_li(&self, p: Vec3, np: Vec3, wi: Vec3, q: Vec3, nq: Vec3) -> f32 {
        let area_pdf = |area: f32| {
            let d2 = (q - p).length_squared();
            let cos = nq.dot(wi).abs();
            if cos == 0.0 || area == 0.0 { 0.0 } else { d2 / (cos * area) }
        };
        match *self {
            Self::Rect { corner, e1, e2, n, area, f1, f2, .. } => {
                if !(n.dot(-wi) > 0.0) {
                    return 0.0;
                }
                match rect_weights(p, np, corner, e1, e2) {
                    Some(w) => {
                        let d = q - corner;
                        let st = Vec2::new(d.dot(f1), d.dot(f2)).clamp(Vec2::ZERO, Vec2::ONE);
                        area_pdf(area) * warp::square_to_bilinear_pdf(st, w)
                    }
                    None => area_pdf(area),
                }
            }
            Self::Triangle { p: v, n, area, .. } => match triangle_weights(p, np, v) {
                Some(w) => {
                    // The barycentrics of q (signed areas over the whole), then the point of
                    // the square that the uniform map sends there.
                    let (e1, e2, d) = (v[1] - v[0], v[2] - v[0], q - v[0]);
                    let inv = 1.0 / (2.0 * area);
                    let (b1, b2) = (n.dot(d.cross(e2)) * inv, n.dot(e1.cross(d)) * inv);
                    let b = Vec3::new(1.0 - b1 - b2, b1, b2).clamp(Vec3::ZERO, Vec3::ONE);
                    let u = warp::invert_uniform_triangle(b).clamp(Vec2::ZERO, Vec2::ONE);
                    area_pdf(area) * warp::square_to_bilinear_pdf(u, w)
                }
                None => area_pdf(area),
            },
            Self::Sphere { center, radius, .. } => {
                let d2 = (center - p).length_squared();
                if d2 <= radius * radius {
                    return area_pdf(4.0 * PI * radius * radius);
                }
                let cos_max = (1.0 - radius * radius / d2).max(0.0).sqrt();
                // The ray from p reached the sphere, so wi is inside the cone (the +z of its frame).
                warp::square_to_uniform_cone_pdf(Vec3::Z, cos_max)
            }
            Self::Ambient { .. } => warp::square_to_uniform_sphere_pdf(wi),
            Self::Environment(ref e) => e.pdf(wi),
            Self::Point { .. } | Self::Spot { .. } | Self::Directional { .. } => 0.0,
        }
    }
}

/// The corner weights `[w00, w10, w01, w11]` of the bilinear density with which a
/// parallelogram light `corner + s·e1 + t·e2` is sampled from `p` (normal `np`): at each corner
/// `c`, `|np·(c − p)| / |c − p|⁴`, the geometric term `cos θ_p · cos θ_c / r²` of that corner
/// up to the factor `cos θ_c · r = n·(p − c)`, which is the same at every corner of a planar
/// light. Sampling the light in proportion to their bilinear interpolant follows how the
/// cosine at `p` and the inverse square fall off across the light, which area sampling ignores
/// (Hart et al. 2020, "Practical product sampling by fitting and composing warps", in the
/// area domain). `None` (uniform sampling by area) where `np` is zero or the weights are not
/// usable (not finite, or all zero: `p` in the light's plane or on its corner).
#[inline]
fn rect_weights(p: Vec3, np: Vec3, corner: Vec3, e1: Vec3, e2: Vec3) -> Option<[f32; 4]> {
    corner_weights(p, np, corner, [Vec3::ZERO, e1, e2, e1 + e2])
}

/// The weights of the bilinear warp with which a triangle light `v` is sampled from `p`
/// (normal `np`), for the square that [`warp::square_to_uniform_triangle`] maps onto it: its
/// corners (0, 0) and (0, 1) go to `v[0]`, (1, 0) to `v[2]` and (1, 1) to `v[1]`, so they get
/// those vertices' geometric terms as [`rect_weights`] computes them for a rectangle's corners
/// (the triangle's cosine times distance, too, is the same at its three vertices). `None` as
/// there.
#[inline]
fn triangle_weights(p: Vec3, np: Vec3, v: [Vec3; 3]) -> Option<[f32; 4]> {
    corner_weights(p, np, v[0], [Vec3::ZERO, v[2] - v[0], Vec3::ZERO, v[1] - v[0]])
}

/// `|np·(c − p)| / |c − p|⁴` at the four points `c = base + offset[i]`, all at once (one lane
/// each: one vector division instead of four); `None` where `np` is zero or the weights are
/// not finite or all zero.
#[inline]
fn corner_weights(p: Vec3, np: Vec3, base: Vec3, offset: [Vec3; 4]) -> Option<[f32; 4]> {
    if np == Vec3::ZERO {
        return None;
    }
    let d = base - p;
    let lanes = |d: f32, k: fn(&Vec3) -> f32| Vec4::splat(d) + Vec4::from_array(offset.each_ref().map(k));
    let (x, y, z) = (lanes(d.x, |v| v.x), lanes(d.y, |v| v.y), lanes(d.z, |v| v.z));
    let r2 = x * x + y * y + z * z;
    let w = (x * np.x + y * np.y + z * np.z).abs() / (r2 * r2);
    let sum = w.element_sum();
    (sum > 0.0 && sum.is_finite()).then_some(w.to_array())
}

/// A sample at `q` (normal `n`) of a light of area `area`, drawn with `density` times the
/// uniform density by area (1: uniform), seen from `p`: the density converted to solid angle.
fn area_sample(p: Vec3, q: Vec3, n: Vec3, area: f32, density: f32, li: Vec3) -> Option<LightSample> {
    let d = q - p;
    let d2 = d.length_squared();
    if d2 == 0.0 || area == 0.0 {
        return None;
    }
    let dist = d2.sqrt();
    let wi = d / dist;
    let cos = n.dot(wi).abs();
    if cos == 0.0 {
        return None;
    }
    // One division: `density` is 1 for uniform samples, and `d2 · 1` is exact.
    Some(LightSample { li, wi, pdf: d2 * density / (cos * area), dist, is_delta: false })
}

/// Chooses lights in proportion to their power (uniformly if none has any).
#[derive(Clone, Debug, Default)]
pub struct LightDistribution {
    cdf: Vec<f32>,
    pmf: Vec<f32>,
}

impl LightDistribution {
    /// The distribution over `lights`.
    #[must_use]
    pub fn new(lights: &[Light]) -> Self {
        let mut w: Vec<f64> = lights.iter().map(|l| f64::from(l.power())).collect();
        let total: f64 = w.iter().sum();
        if !(total > 0.0) {
            w.iter_mut().for_each(|x| *x = 1.0);
        }
        let total: f64 = w.iter().sum();
        let pmf: Vec<f32> = w.iter().map(|x| (x / total) as f32).collect();
        let mut acc = 0.0f64;
        let cdf = w
            .iter()
            .map(|x| {
                acc += x / total;
                acc as f32
            })
            .collect();
        Self { cdf, pmf }
    }

    /// The number of lights.
    #[must_use]
    pub fn len(&self) -> usize {
        self.pmf.len()
    }

    /// Whether there is no light.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.pmf.is_empty()
    }

    /// Picks a light from a uniform number: (index, probability).
    #[must_use]
    pub fn sample(&self, u: f32) -> Option<(usize, f32)> {
        if self.pmf.is_empty() {
            return None;
        }
        let i = self.cdf.partition_point(|&c| c <= u).min(self.pmf.len() - 1);
        // Skip zero-probability entries that rounding could land on.
        let i = (i..self.pmf.len()).chain(0..i).find(|&j| self.pmf[j] > 0.0)?;
        Some((i, self.pmf[i]))
    }

    /// Probability of choosing light `i`.
    #[must_use]
    pub fn pmf(&self, i: usize) -> f32 {
        self.pmf.get(i).copied().unwrap_or(0.0)
    }
}
