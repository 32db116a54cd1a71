//! Integrators: what radiance a camera ray carries back.
//!
//! # Conventions
//! - Radiance is linear RGB; `wo` points back along the incoming ray (away from the surface).
//! - Depth counts bounces as CS184 does: camera rays carry depth = `max_depth`; `0` shows
//!   emitted light only, `1` direct light, each further unit one more bounce.
//! - Direct light at a point is estimated with `light_samples` samples (CS184's `-l`); each
//!   light sample picks one light in proportion to its power ([`LightDistribution`]), so in a
//!   scene with a single area light this is exactly CS184's "samples per area light".
//! - Clamping ([`Integrator::clamp`], `--clamp L`, off by default) bounds each contribution of
//!   **indirect** light that a path adds at one of its vertices — an emitter found by a
//!   continuation ray, or a next-event estimate — to a largest RGB component of `L`, scaling
//!   the colour down (hue kept), as Cycles' "clamp indirect" does. Indirect means: two or more
//!   bounces, on a path that has scattered at a non-specular vertex. So emission seen directly,
//!   direct light, and emitters seen through mirrors and glass alone (camera → specular
//!   vertices → light: no random direction was drawn, these are not fireflies) are never
//!   clamped; a caustic (diffuse → glass → light) is. Paths and random numbers are the same with
//!   and without it, so each pixel can only get darker as `L` falls; the bias is the energy of
//!   the fireflies it removes.
use crate::bsdf::{Bsdf, BsdfSample, Bxdf, BxdfOptions};
use crate::geometry::{RayCounters, SurfaceInteraction};
use crate::light::LightDistribution;
use crate::render_scene::RenderScene;
use crate::sampler::{Dims, Sampler};
use pathtracer_math::{Frame, Ray, Vec2, Vec3, warp};

mod lanes;
mod wide;
pub use lanes::LANES;

/// The integrators the renderer offers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum IntegratorKind {
    /// The shading normal at the first hit as a colour: `n·0.5 + 0.5` (black where the ray
    /// escapes). The normal is the interpolated vertex normal as the mesh's winding orients it,
    /// not flipped toward the viewer.
    Normals,
    /// Emitted light seen directly plus direct illumination at the first hit (one bounce).
    Direct,
    /// Path tracing (global illumination) up to `max_depth` bounces: at every vertex,
    /// next-event estimation plus a BSDF-sampled continuation, with Russian roulette.
    #[default]
    Path,
}

impl IntegratorKind {
    /// All integrators with their command-line names.
    pub const ALL: &'static [(&'static str, IntegratorKind)] =
        &[("path", IntegratorKind::Path), ("direct", IntegratorKind::Direct), ("normals", IntegratorKind::Normals)];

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
    /// BSDF sampling only: no shadow rays; light counts when a BSDF-sampled ray hits an
    /// emitter (for the path integrator: path tracing without next-event estimation).
    Bsdf,
    /// Light and BSDF samples combined by multiple importance sampling with the power heuristic
    /// (Veach 1997, β = 2).
    #[default]
    Mis,
}

impl DirectStrategy {
    /// All strategies with their command-line names.
    pub const ALL: &'static [(&'static str, DirectStrategy)] = &[
        ("mis", DirectStrategy::Mis),
        ("lights", DirectStrategy::Lights),
        ("bsdf", DirectStrategy::Bsdf),
        ("hemisphere", DirectStrategy::Hemisphere),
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

/// `l` scaled so that its largest component is at most `max` (unchanged if it already is).
#[inline]
#[must_use]
pub fn clamp_radiance(l: Vec3, max: f32) -> Vec3 {
    let m = l.max_element();
    if m > max { l * (max / m) } else { l }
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
    /// Russian roulette from this many bounces on (`None`: never).
    pub rr_depth: Option<u32>,
    /// Which bounces the returned radiance includes.
    pub bounces: BounceFilter,
    /// Choices of Fresnel model and microfacet distributions.
    pub bxdf_options: BxdfOptions,
    /// The largest RGB component an indirect contribution may have (`None`: no clamping; see
    /// the [module docs](self)).
    pub clamp: Option<f32>,
}

/// Which light a render keeps, by the number of bounces it took (0 = emission seen directly,
/// 1 = direct light, …; the depth convention of [`crate::integrator`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum BounceFilter {
    /// Every bounce up to the maximum depth.
    #[default]
    All,
    /// Only light that took exactly this many bounces (`--only-bounce`).
    Only(u32),
    /// Light that took at most this many bounces (`--max-bounce`).
    UpTo(u32),
}

impl BounceFilter {
    /// Whether light that took `bounces` bounces is kept.
    #[inline]
    #[must_use]
    pub fn keeps(self, bounces: u32) -> bool {
        match self {
            Self::All => true,
            Self::Only(k) => bounces == k,
            Self::UpTo(k) => bounces <= k,
        }
    }
}

/// Where the contributions of a path go: the filtered total, and optionally one slot per
/// bounce count (the last slot also takes anything deeper).
struct Contributions<'a> {
    filter: BounceFilter,
    clamp: Option<f32>,
    total: Vec3,
    layers: Option<&'a mut [Vec3]>,
}

impl Contributions<'_> {
    /// Adds light that took `bounces` bounces, never clamped.
    #[inline]
    fn add(&mut self, bounces: u32, l: Vec3) {
        self.add_path(bounces, l, false);
    }

    /// Adds light that took `bounces` bounces along a path that has (`scattered`) or has not
    /// scattered at a non-specular vertex yet: clamped if it is indirect (module docs).
    #[inline]
    fn add_path(&mut self, bounces: u32, l: Vec3, scattered: bool) {
        let l = match self.clamp {
            Some(max) if bounces >= 2 && scattered => clamp_radiance(l, max),
            _ => l,
        };
        if self.filter.keeps(bounces) {
            self.total += l;
        }
        if let Some(layers) = self.layers.as_deref_mut() {
            let i = (bounces as usize).min(layers.len() - 1);
            layers[i] += l;
        }
    }
}

impl Integrator<'_> {
    /// The BSDF at a hit.
    #[must_use]
    pub fn bsdf(&self, si: &SurfaceInteraction) -> Bsdf {
        Bsdf::new(Bxdf::from_material_with(&self.material_kind(si), &self.bxdf_options), si.ns, si.n)
    }

    /// The material at a hit, with its base-colour texture (if any) applied to a diffuse
    /// reflectance at the hit's texture coordinates.
    fn material_kind(&self, si: &SurfaceInteraction) -> pathtracer_scene::MaterialKind {
        let m = &self.scene.scene.materials[si.material as usize];
        match (m.kind, &m.base_color_texture) {
            (pathtracer_scene::MaterialKind::Diffuse { reflectance }, Some(t)) => {
                pathtracer_scene::MaterialKind::Diffuse { reflectance: reflectance * t.sample(si.uv) }
            }
            (kind, _) => kind,
        }
    }

    /// The albedo of the surface at `si` for auxiliary buffers: the diffuse or specular
    /// reflectance, the transmittance of dielectrics, a conductor's reflectance at normal
    /// incidence, 1 for emitters.
    #[must_use]
    pub fn albedo(&self, si: &SurfaceInteraction) -> Vec3 {
        use pathtracer_scene::MaterialKind as K;
        match self.material_kind(si) {
            K::Diffuse { reflectance } | K::Mirror { reflectance } => reflectance,
            K::Glass { transmittance, .. } | K::Refraction { transmittance, .. } => transmittance,
            K::Microfacet { eta, k, .. } => {
                let f0 = |n: f32, k: f32| ((n - 1.0) * (n - 1.0) + k * k) / ((n + 1.0) * (n + 1.0) + k * k);
                Vec3::new(f0(eta.x, k.x), f0(eta.y, k.y), f0(eta.z, k.z))
            }
            K::Emission { .. } => Vec3::ONE,
        }
    }

    /// The auxiliary buffers' view of `ray` (`None` if it hits nothing): albedo, shading normal
    /// and path length of the first **non-specular** surface it reaches, as OIDN asks.
    ///
    /// Through a delta BSDF (mirror, smooth glass or conductor) every lobe is followed — for
    /// glass both the reflected and the refracted ray — and the results are blended with the
    /// lobes' weights `f·|cos θ|` (for refraction with the radiance factor `1/η²` taken out: the
    /// Fresnel reflectance or transmittance times the tint), so the albedo is the surface's seen
    /// in the mirror, tinted by it, and noise-free: no random choice is made. The normal is the
    /// weighted sum of the normals found (the caller normalises a pixel's sum), the distance the
    /// weighted mean path length (the first hit's distance if every lobe escaped). Rays that
    /// escape add nothing. A branch stops at 8 specular bounces, or when its weight falls below
    /// 1/256, or after 32 specular vertices in all; it then uses the specular surface's own
    /// [`albedo`](Self::albedo) and normal.
    pub fn first_hit(&self, ray: &Ray, counters: &mut RayCounters) -> Option<(Vec3, Vec3, f32)> {
        const MAX_SPECULAR_DEPTH: u32 = 8;
        const MAX_SPECULAR_VERTICES: u32 = 32;
        const MIN_WEIGHT: f32 = 1.0 / 256.0;
        let first = self.scene.geometry.intersect(&self.scene.scene, ray, counters)?;
        let first_t = first.t;
        let (mut albedo, mut normal, mut dist, mut dist_weight) = (Vec3::ZERO, Vec3::ZERO, 0.0f32, 0.0f32);
        // (hit, direction it was reached by, path weight, path length, specular bounces so far)
        let mut stack = vec![(first, ray.d, Vec3::ONE, 0.0f32, 0u32)];
        let mut vertices = 0u32;
        while let Some((si, d, weight, length, bounces)) = stack.pop() {
            let length = length + si.t;
            let bsdf = self.bsdf(&si);
            let budget_left = bounces < MAX_SPECULAR_DEPTH && vertices < MAX_SPECULAR_VERTICES;
            if !bsdf.is_delta() || !budget_left || weight.max_element() < MIN_WEIGHT {
                let w = weight.element_sum() / 3.0;
                albedo += weight * self.albedo(&si);
                normal += w * si.ns;
                dist += w * length;
                dist_weight += w;
                continue;
            }
            vertices += 1;
            let wo = -d;
            // The lobes of a delta BSDF: uc = 0 picks reflection (unless it has no weight),
            // uc → 1 refraction (unless total internal reflection); one lobe gives one direction.
            let mut seen: Option<Vec3> = None;
            for uc in [0.0, 1.0 - f32::EPSILON] {
                let Some(bs) = bsdf.sample_f(wo, uc, Vec2::splat(0.5)) else { continue };
                if seen == Some(bs.wi) || !(bs.pdf > 0.0) {
                    continue;
                }
                seen = Some(bs.wi);
                let lobe = bs.f * bsdf.abs_cos(bs.wi) * (bs.eta * bs.eta);
                let w = (weight * lobe).min(Vec3::ONE);
                if !w.is_finite() || w.max_element() <= 0.0 {
                    continue;
                }
                if let Some(next) = self.scene.geometry.intersect(&self.scene.scene, &si.spawn_ray(bs.wi), counters) {
                    stack.push((next, bs.wi, w, length, bounces + 1));
                }
            }
        }
        let depth = if dist_weight > 0.0 { dist / dist_weight } else { first_t };
        Some((albedo.clamp(Vec3::ZERO, Vec3::ONE), normal, depth))
    }

    /// Radiance emitted by the surface at `si` toward `wo`.
    #[must_use]
    pub fn emitted(&self, si: &SurfaceInteraction, wo: Vec3) -> Vec3 {
        si.light.map_or(Vec3::ZERO, |l| self.scene.lights[l as usize].le(wo))
    }

    /// The radiance arriving along `ray` (toward its origin), restricted to the bounces the
    /// [`BounceFilter`] keeps. With `layers`, every contribution is also added to the slot of
    /// its bounce count (for the normals integrator, slot 0).
    pub fn li(
        &self,
        ray: &Ray,
        sampler: &mut Sampler,
        counters: &mut RayCounters,
        layers: Option<&mut [Vec3]>,
    ) -> Vec3 {
        let mut out = Contributions {
            filter: self.bounces,
            clamp: self.clamp,
            total: Vec3::ZERO,
            layers: layers.filter(|l| !l.is_empty()),
        };
        match self.kind {
            IntegratorKind::Normals => {
                let n = self.scene.geometry.intersect(&self.scene.scene, ray, counters);
                out.add(0, n.map_or(Vec3::ZERO, |si| si.ns * 0.5 + Vec3::splat(0.5)));
            }
            IntegratorKind::Direct => {
                let Some(si) = self.scene.geometry.intersect(&self.scene.scene, ray, counters) else {
                    out.add(0, self.scene.le_escaped(ray.d));
                    return out.total;
                };
                let wo = -ray.d;
                out.add(0, self.emitted(&si, wo));
                if self.max_depth >= 1 {
                    let bsdf = self.bsdf(&si);
                    sampler.set_dimension(Dims::bounce(0, self.light_samples.max(1)));
                    out.add(1, self.estimate_direct(&si, &bsdf, wo, sampler, counters));
                }
            }
            IntegratorKind::Path => self.li_path(ray, sampler, counters, &mut out),
        }
        out.total
    }

    /// Path tracing. At each vertex: the emission found (MIS-weighted against the light
    /// sampling of the previous vertex, unless that vertex was specular or this is the camera
    /// ray), then — if the depth allows another bounce — next-event estimation and a
    /// BSDF-sampled continuation, then Russian roulette.
    ///
    /// With [`DirectStrategy::Mis`] the `light_samples` light samples and the one continuation
    /// ray form a multi-sample MIS estimator (power heuristic with sample counts). With
    /// [`DirectStrategy::Lights`] or [`DirectStrategy::Hemisphere`], direct light at each vertex
    /// comes from that estimator alone and the continuation ray's emission is counted only after
    /// specular bounces (as CS184's `at_least_one_bounce_radiance`). With
    /// [`DirectStrategy::Bsdf`] there is no next-event estimation: emission counts in full
    /// wherever a continuation ray finds it.
    fn li_path(&self, ray: &Ray, sampler: &mut Sampler, counters: &mut RayCounters, out: &mut Contributions) {
        self.continue_path(PathState::camera(*ray), sampler, counters, out);
    }

    /// The path tracer's loop from `s` on: [`Self::path_trace`], [`Self::path_emission`],
    /// [`Self::path_scatter`] until the path ends.
    #[inline]
    fn continue_path(
        &self,
        mut s: PathState,
        sampler: &mut Sampler,
        counters: &mut RayCounters,
        out: &mut Contributions,
    ) {
        loop {
            let Some(hit) = self.path_trace(&s, counters) else { return };
            self.path_emission(&s, hit.as_ref(), out);
            let Some(si) = hit else { return };
            if s.depth >= self.max_depth || !self.path_scatter(&mut s, &si, sampler, counters, out) {
                return;
            }
        }
    }

    /// The hit of the path's current ray (`Some(None)`: it escapes), or `None` where the path
    /// ends without it. Below the maximum depth the closest hit; the path's last ray counts
    /// only for the emission it finds: not traced where that would get no weight (NEE without
    /// MIS counted it), and otherwise traced only as far as it can find any.
    #[inline]
    fn path_trace(&self, s: &PathState, counters: &mut RayCounters) -> Option<Option<SurfaceInteraction>> {
        if s.depth < self.max_depth {
            return Some(self.scene.geometry.intersect(&self.scene.scene, &s.ray, counters));
        }
        let (nee, mis) = (self.direct != DirectStrategy::Bsdf, self.direct == DirectStrategy::Mis);
        if nee && !mis && matches!(s.prev, Some((_, _, _, false))) {
            return None;
        }
        self.trace_for_emission(&s.ray, counters)
    }

    /// Emission found along the path's current ray: counted in full at the camera and after
    /// specular bounces, MIS-weighted after others (and not at all without MIS: NEE counted it).
    #[inline]
    fn path_emission(&self, s: &PathState, hit: Option<&SurfaceInteraction>, out: &mut Contributions) {
        let n_light = self.light_samples.max(1);
        let (nee, mis) = (self.direct != DirectStrategy::Bsdf, self.direct == DirectStrategy::Mis);
        let weight_of = |p_light: f32| match s.prev {
            None | Some((_, _, _, true)) => 1.0,
            Some((_, _, pdf, false)) if mis => power_heuristic(1.0, pdf, n_light as f32, p_light),
            Some(_) if !nee => 1.0,
            Some(_) => 0.0,
        };
        let from = s.prev.map(|(p, n, _, _)| (p, n));
        let (le, p_light) = self.emission_along(from, s.ray.d, hit);
        if le != Vec3::ZERO {
            out.add_path(s.depth, s.beta * le * weight_of(p_light), s.scattered);
        }
    }

    /// The scattering at `si`, the hit of the path's current ray below the maximum depth:
    /// next-event estimation, then the BSDF-sampled continuation (made the path's next ray) and
    /// Russian roulette. `false` where the path ends here.
    #[inline]
    fn path_scatter(
        &self,
        s: &mut PathState,
        si: &SurfaceInteraction,
        sampler: &mut Sampler,
        counters: &mut RayCounters,
        out: &mut Contributions,
    ) -> bool {
        let n_light = self.light_samples.max(1);
        let (nee, mis) = (self.direct != DirectStrategy::Bsdf, self.direct == DirectStrategy::Mis);
        let wo = -s.ray.d;
        let bsdf = self.bsdf(si);
        // This vertex's dimensions (fixed whatever is drawn, see crate::sampler).
        let dims = Dims::bounce(s.depth, n_light);
        let nee_here = nee && !bsdf.is_delta();
        // With MIS, the first light sample is prepared, then the continuation's BSDF sample
        // drawn, then the light sample's shadow ray traced (neither sample depends on the
        // other; each draws its own dimensions): the two chains of dependent arithmetic
        // overlap, and the light sample's is not thrown away with the work after a
        // mispredicted branch of the BSDF sampling.
        let first_light = if nee_here && mis {
            sampler.set_dimension(dims);
            self.prepare_light_sample(si, &bsdf, wo, sampler, Some(n_light as f32))
        } else {
            None
        };
        sampler.set_dimension(Dims::bsdf(dims, n_light));
        let (uc, u) = bsdf_numbers(&bsdf, sampler);
        let sampled = bsdf.sample_f(wo, uc, u);
        if nee_here {
            let direct = if mis {
                // The light samples of `light_samples_mis`, the first one prepared above.
                let mut sum = Vec3::ZERO;
                sum += first_light.map_or(Vec3::ZERO, |l| l.trace(self, counters));
                sampler.set_dimension(dims + 3);
                for _ in 1..n_light {
                    sum += self.sample_light_weighted(si, &bsdf, wo, sampler, counters, Some(n_light as f32));
                }
                mean_of(sum, n_light)
            } else {
                self.estimate_direct(si, &bsdf, wo, sampler, counters)
            };
            out.add_path(s.depth + 1, s.beta * direct, true);
        }
        let Some(bs) = sampled else { return false };
        let weight = bs.f * bsdf.abs_cos(bs.wi) / bs.pdf;
        s.advance(si, &bs, weight) && self.roulette(s, dims, sampler)
    }

    /// Russian roulette on the throughput after the bounce into `s.depth` (with the η² of
    /// refractions taken out, so that paths inside glass are not killed for their radiance
    /// scaling), on the roulette dimension of the vertex whose dimensions start at `dims`.
    /// `false` where the path is killed.
    #[inline]
    fn roulette(&self, s: &mut PathState, dims: u32, sampler: &mut Sampler) -> bool {
        if let Some(rr) = self.rr_depth
            && s.depth >= rr
        {
            let survive = (s.beta * s.eta_scale).max_element().min(1.0);
            if survive < 1.0 {
                sampler.set_dimension(Dims::roulette(dims, self.light_samples.max(1)));
                if sampler.get_1d() >= survive {
                    return false;
                }
                s.beta /= survive;
            }
        }
        true
    }

    /// Direct light reflected toward `wo` at `si`: the average of `light_samples` estimates
    /// by the chosen [`DirectStrategy`]. Emission of the point itself is not included.
    pub fn estimate_direct(
        &self,
        si: &SurfaceInteraction,
        bsdf: &Bsdf,
        wo: Vec3,
        sampler: &mut Sampler,
        counters: &mut RayCounters,
    ) -> Vec3 {
        let n = self.light_samples.max(1);
        if self.direct == DirectStrategy::Mis {
            // Veach's multi-sample model: n light samples and one BSDF sample, each weighted
            // by the power heuristic with those counts.
            return self.light_samples_mis(si, bsdf, wo, sampler, counters)
                + self.sample_bsdf(si, bsdf, wo, sampler, counters, Some(n as f32));
        }
        let mut sum = Vec3::ZERO;
        for _ in 0..n {
            sum += match self.direct {
                DirectStrategy::Hemisphere => self.sample_hemisphere(si, bsdf, wo, sampler, counters),
                DirectStrategy::Lights => self.sample_light_weighted(si, bsdf, wo, sampler, counters, None),
                DirectStrategy::Bsdf => self.sample_bsdf(si, bsdf, wo, sampler, counters, None),
                DirectStrategy::Mis => unreachable!("handled above"),
            };
        }
        mean_of(sum, n)
    }

    /// The light-sampling half of the MIS estimator: the mean of `light_samples` light samples,
    /// each weighted by the power heuristic against one BSDF sample (which the caller takes:
    /// [`Integrator::estimate_direct`] at once, the path tracer as its continuation ray).
    fn light_samples_mis(
        &self,
        si: &SurfaceInteraction,
        bsdf: &Bsdf,
        wo: Vec3,
        sampler: &mut Sampler,
        counters: &mut RayCounters,
    ) -> Vec3 {
        let n = self.light_samples.max(1);
        let mut sum = Vec3::ZERO;
        for _ in 0..n {
            sum += self.sample_light_weighted(si, bsdf, wo, sampler, counters, Some(n as f32));
        }
        mean_of(sum, n)
    }

    /// One uniform-hemisphere sample: Le(wi)·f·cos / (1/2π) if the ray hits an emitter.
    fn sample_hemisphere(
        &self,
        si: &SurfaceInteraction,
        bsdf: &Bsdf,
        wo: Vec3,
        sampler: &mut Sampler,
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
        match self.trace_for_emission(&si.spawn_ray(wi), counters) {
            Some(hit) => self.emission_along(Some((si.p, si.ns)), wi, hit.as_ref()),
            None => (Vec3::ZERO, 0.0),
        }
    }

    /// The closest hit of a ray traced only for the emission it finds, or `None` where it
    /// cannot find any: where no emitter's box lies in its way
    /// ([`SceneGeometry::may_hit_emitter`](crate::geometry::SceneGeometry::may_hit_emitter))
    /// and there is no light at infinity or something blocks it (an occlusion test, which
    /// stops at the first hit, instead of the closest hit: the same traversal and primitive
    /// tests, so `Some(None)`, an escape, exactly where the closest hit would find nothing).
    /// The radiance found is bit for bit that of tracing the ray.
    fn trace_for_emission(&self, ray: &Ray, counters: &mut RayCounters) -> Option<Option<SurfaceInteraction>> {
        let geometry = &self.scene.geometry;
        if geometry.may_hit_emitter(ray) {
            Some(geometry.intersect(&self.scene.scene, ray, counters))
        } else if self.scene.infinite_lights.is_empty() || geometry.occluded(ray, counters) {
            None
        } else {
            Some(None)
        }
    }

    /// What a ray leaving `from` in direction `wi` receives from the emitter it hits (`hit`) or,
    /// if it escapes (`None`), from the lights at infinity: the radiance, and the density (per
    /// solid angle at `from`, light choice included) with which light sampling at `from` picks
    /// that direction — 0 when there is no `from` (a camera ray) or the light cannot be sampled.
    fn emission_along(&self, from: Option<(Vec3, Vec3)>, wi: Vec3, hit: Option<&SurfaceInteraction>) -> (Vec3, f32) {
        let dist: &LightDistribution = &self.scene.light_distribution;
        match hit {
            Some(hit) => match hit.light {
                Some(li) => {
                    let light = &self.scene.lights[li as usize];
                    let le = light.le(-wi);
                    let pdf = from.map_or(0.0, |(p, np)| dist.pmf(li as usize) * light.pdf_li(p, np, wi, hit.p, hit.n));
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
                    if let Some((p, np)) = from {
                        pdf += dist.pmf(i) * light.pdf_li(p, np, wi, Vec3::ZERO, Vec3::ZERO);
                    }
                }
                (le, pdf)
            }
        }
    }

    /// One light sample (a light chosen by power, a point on it, a shadow ray); with
    /// `mis_count = Some(n)`, weighted by the power heuristic for `n` light samples against one
    /// BSDF sample.
    fn sample_light_weighted(
        &self,
        si: &SurfaceInteraction,
        bsdf: &Bsdf,
        wo: Vec3,
        sampler: &mut Sampler,
        counters: &mut RayCounters,
        mis_count: Option<f32>,
    ) -> Vec3 {
        self.prepare_light_sample(si, bsdf, wo, sampler, mis_count).map_or(Vec3::ZERO, |s| s.trace(self, counters))
    }

    /// [`Integrator::sample_light_weighted`] up to its shadow ray: the sample's contribution if
    /// the ray is unoccluded, and the ray (`None`: it contributes nothing). Split off so that
    /// the path tracer can draw its continuation between the two (see `li_path`).
    fn prepare_light_sample(
        &self,
        si: &SurfaceInteraction,
        bsdf: &Bsdf,
        wo: Vec3,
        sampler: &mut Sampler,
        mis_count: Option<f32>,
    ) -> Option<ShadowTest> {
        // With one light the choice needs no number.
        let u_light = if self.scene.light_distribution.len() > 1 {
            sampler.get_1d()
        } else {
            sampler.skip(1);
            0.5
        };
        let u = sampler.get_2d();
        self.light_sample_with(si, bsdf, wo, u_light, u, mis_count)
    }

    /// [`Integrator::prepare_light_sample`] from its numbers: `u_light` chooses the light, `u`
    /// the point on it.
    #[inline]
    fn light_sample_with(
        &self,
        si: &SurfaceInteraction,
        bsdf: &Bsdf,
        wo: Vec3,
        u_light: f32,
        u: Vec2,
        mis_count: Option<f32>,
    ) -> Option<ShadowTest> {
        if bsdf.is_delta() {
            return None;
        }
        let (li, p_choose) = self.scene.light_distribution.sample(u_light)?;
        let light = &self.scene.lights[li];
        let ls = light.sample_li(si.p, si.ns, u)?;
        if ls.pdf <= 0.0 || ls.li == Vec3::ZERO {
            return None;
        }
        // The density too where MIS needs it, before the shadow ray: the two share their frame
        // change, which costs more than a diffuse density itself.
        let (f, p_bsdf) =
            if mis_count.is_some() && !ls.is_delta { bsdf.eval_pdf(wo, ls.wi) } else { (bsdf.f(wo, ls.wi), 0.0) };
        let f = f * bsdf.abs_cos(ls.wi);
        if f == Vec3::ZERO {
            return None;
        }
        let p_light = p_choose * ls.pdf;
        let weight = match mis_count {
            Some(n) if !ls.is_delta => power_heuristic(n, p_light, 1.0, p_bsdf),
            _ => 1.0,
        };
        Some(ShadowTest { ray: si.spawn_shadow_ray(ls.wi, ls.dist), contribution: f * ls.li * weight / p_light })
    }

    /// One BSDF sample that reaches an emitter; with `mis_light_count = Some(n)`, weighted by
    /// the power heuristic against `n` light samples.
    fn sample_bsdf(
        &self,
        si: &SurfaceInteraction,
        bsdf: &Bsdf,
        wo: Vec3,
        sampler: &mut Sampler,
        counters: &mut RayCounters,
        mis_light_count: Option<f32>,
    ) -> Vec3 {
        let (uc, u) = bsdf_numbers(bsdf, sampler);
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
        let weight = match mis_light_count {
            Some(n) if !bs.is_delta => power_heuristic(1.0, bs.pdf, n, p_light),
            _ => 1.0,
        };
        f * le * weight / bs.pdf
    }
}

/// A path between its vertices: what the path tracer carries from one to the next.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PathState {
    /// The ray to the next vertex.
    pub(crate) ray: Ray,
    /// The throughput: the product of `f·|cos θ| / pdf` (and roulette weights) so far.
    pub(crate) beta: Vec3,
    /// The product of η² over the refractions so far (taken out for the roulette).
    pub(crate) eta_scale: f32,
    /// The previous vertex: position, shading normal, BSDF pdf of the sampled direction,
    /// whether it was a delta (`None` for the camera ray).
    pub(crate) prev: Option<(Vec3, Vec3, f32, bool)>,
    /// Whether the path has scattered at a non-specular vertex (for the clamp).
    pub(crate) scattered: bool,
    /// The bounces so far (the depth convention of the module docs).
    pub(crate) depth: u32,
}

impl PathState {
    /// A path that starts with the camera ray `ray`.
    #[inline]
    pub(crate) fn camera(ray: Ray) -> Self {
        Self { ray, beta: Vec3::ONE, eta_scale: 1.0, prev: None, scattered: false, depth: 0 }
    }

    /// The bounce at `si` along the sample `bs` whose weight `f·|cos θ| / pdf` is `weight`:
    /// the next ray, the throughput and the previous vertex. `false` (and nothing changed)
    /// where the weight is zero or not finite: the path ends.
    #[inline]
    pub(crate) fn advance(&mut self, si: &SurfaceInteraction, bs: &BsdfSample, weight: Vec3) -> bool {
        self.advance_along(si, bs, weight, si.spawn_ray(bs.wi))
    }

    /// [`PathState::advance`] with the next ray given: `si.spawn_ray(bs.wi)`, made by the caller.
    #[inline]
    pub(crate) fn advance_along(&mut self, si: &SurfaceInteraction, bs: &BsdfSample, weight: Vec3, next: Ray) -> bool {
        if !(weight.max_element() > 0.0) || !weight.is_finite() {
            return false;
        }
        self.beta *= weight;
        if bs.eta != 1.0 {
            self.eta_scale *= bs.eta * bs.eta;
        }
        self.prev = Some((si.p, si.ns, bs.pdf, bs.is_delta));
        self.scattered |= !bs.is_delta;
        self.ray = next;
        self.depth += 1;
        true
    }
}

/// A light sample waiting for its shadow ray.
struct ShadowTest {
    ray: Ray,
    /// What the sample adds if `ray` is unoccluded.
    contribution: Vec3,
}

impl ShadowTest {
    /// The sample's contribution: traces the shadow ray.
    #[inline]
    fn trace(&self, it: &Integrator, counters: &mut RayCounters) -> Vec3 {
        if it.scene.geometry.occluded(&self.ray, counters) { Vec3::ZERO } else { self.contribution }
    }
}

/// The mean of `n` samples whose sum is `sum`: the sum itself for one sample (dividing by 1
/// changes nothing, and a vector division is three scalar ones on the path's critical path).
#[inline]
fn mean_of(sum: Vec3, n: u32) -> Vec3 {
    if n == 1 { sum } else { sum / n as f32 }
}

/// The numbers of a BSDF sample (lobe choice, direction) from the sampler's next three
/// dimensions, drawing only those that `bsdf` reads (the others are skipped, their values do
/// not matter).
#[inline]
fn bsdf_numbers(bsdf: &Bsdf, sampler: &mut Sampler) -> (f32, Vec2) {
    let (uses_c, uses_u) = bsdf.sample_uses();
    let uc = if uses_c {
        sampler.get_1d()
    } else {
        sampler.skip(1);
        0.5
    };
    let u = if uses_u {
        sampler.get_2d()
    } else {
        sampler.skip(2);
        Vec2::splat(0.5)
    };
    (uc, u)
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

    #[test]
    fn clamping_scales_the_largest_component_down_to_the_bound_and_keeps_the_hue() {
        let l = Vec3::new(8.0, 4.0, 2.0);
        assert_eq!(clamp_radiance(l, 2.0), Vec3::new(2.0, 1.0, 0.5));
        assert_eq!(clamp_radiance(l, 8.0), l);
        assert_eq!(clamp_radiance(l, 100.0), l);
    }

    /// Tracing a ray only as far as it can find emission gives bit for bit the radiance and
    /// light density of its closest hit: random rays in a room with an area light, an
    /// emitting sphere and emitting triangles among clutter, with and without a light at
    /// infinity; and the shortcut is taken for most of them.
    #[test]
    fn tracing_for_emission_finds_what_the_closest_hit_finds() {
        use pathtracer_math::Pcg32;
        use pathtracer_scene::{Light as SceneLight, Material, MaterialKind, Mesh, Scene, Sphere};
        for ambient in [false, true] {
            let mut rng = Pcg32::new(9, u64::from(ambient));
            let mut scene = Scene::default();
            scene.materials.push(Material::new("wall", MaterialKind::Diffuse { reflectance: Vec3::splat(0.5) }));
            scene.materials.push(Material::new("glow", MaterialKind::Emission { radiance: Vec3::new(3.0, 2.0, 1.0) }));
            let mut clutter = Mesh::default();
            for k in 0..300u32 {
                let c = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 3.6 - 1.8;
                let mut e = || (Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) - 0.5) * 0.4;
                clutter.positions.extend([c, c + e(), c + e()]);
                clutter.indices.push([3 * k, 3 * k + 1, 3 * k + 2]);
            }
            scene.meshes.push(clutter);
            let c = Vec3::new(1.0, -1.0, 0.5);
            let glow_mesh = Mesh {
                positions: vec![c, c + Vec3::new(0.3, 0.0, 0.0), c + Vec3::new(0.0, 0.3, 0.1)],
                indices: vec![[0, 1, 2]],
                material: 1,
                ..Default::default()
            };
            scene.meshes.push(glow_mesh);
            scene.spheres.push(Sphere { center: Vec3::new(-1.2, 0.8, -0.9), radius: 0.25, material: 1 });
            scene.lights.push(SceneLight::Area {
                position: Vec3::new(0.0, 1.95, 0.0),
                normal: Vec3::NEG_Y,
                dim_x: Vec3::X,
                dim_y: Vec3::Z,
                radiance: Vec3::splat(5.0),
            });
            if ambient {
                scene.lights.push(SceneLight::Ambient { radiance: Vec3::splat(0.25) });
            }
            let rs = RenderScene::new(scene, &Default::default());
            let it = Integrator {
                scene: &rs,
                kind: IntegratorKind::Path,
                direct: DirectStrategy::Mis,
                light_samples: 1,
                max_depth: 5,
                rr_depth: None,
                bounces: BounceFilter::default(),
                bxdf_options: BxdfOptions::default(),
                clamp: None,
            };
            let mut counters = RayCounters::default();
            let (mut shortcuts, mut found) = (0, 0);
            for _ in 0..20_000 {
                let o = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 3.8 - 1.9;
                let d = (Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) - 0.5).normalize();
                let np = (Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) - 0.5).normalize();
                let ray = Ray::new(o, d);
                let hit = rs.geometry.intersect(&rs.scene, &ray, &mut counters);
                shortcuts += usize::from(!rs.geometry.may_hit_emitter(&ray));
                let want = it.emission_along(Some((o, np)), d, hit.as_ref());
                let got = match it.trace_for_emission(&ray, &mut counters) {
                    Some(h) => it.emission_along(Some((o, np)), d, h.as_ref()),
                    None => (Vec3::ZERO, 0.0),
                };
                assert_eq!(
                    (want.0.to_array().map(f32::to_bits), want.1.to_bits()),
                    (got.0.to_array().map(f32::to_bits), got.1.to_bits()),
                    "ray {ray:?}, ambient {ambient}"
                );
                found += usize::from(want.0 != Vec3::ZERO);
            }
            assert!(found > 200, "{found} rays found emission");
            // Most rays miss the emitters' boxes: without the ambient light they are not
            // traced, with it they take the occlusion test instead of the closest hit.
            assert!(shortcuts > 10_000, "{shortcuts} shortcuts (ambient {ambient})");
        }
    }
}
