//! Path tracing of several samples at once: [`LANES`] paths (lanes) step from vertex to vertex
//! together, so that the arithmetic of their diffuse vertices runs as one vector stage
//! ([`Integrator::li_stream`]); a lane whose path ends takes the next sample at once.
//!
//! Every lane computes exactly what [`Integrator::li`] computes for its sample: the same
//! operations in the same order on the same numbers, drawn from its own sampler in the same
//! order, so the radiance is bit for bit the one-path-at-a-time value (tested) and a render is
//! the same image whichever way its samples are grouped. Only the diffuse vertices (a
//! [`MaterialKind::Diffuse`] surface; its light sample where the chosen light is a
//! [`Light::Rect`]) take the vector stage; every other vertex is scattered by the scalar code
//! of [`Integrator::li`] for its lane, which then goes on with the others. The ray queries,
//! hit records and the samplers' numbers stay per lane.
//!
//! The stage (light sample with its BSDF value, density and MIS weight, cosine-weighted BSDF
//! sample, both rays' origins) is written on the lane vectors of [`super::wide`] and compiled
//! three times: for AVX-512 (F, VL, DQ) or AVX2 where the CPU has them (chosen at run time)
//! and for the x86-64 baseline; LLVM fuses no multiply-adds on its own, so all three give the
//! same bits (tested).
use super::wide::{self, F, M, V, W};
use super::{Contributions, Integrator, IntegratorKind, PathState, ShadowTest, mean_of};
use crate::bsdf::{Bsdf, BsdfSample, Bxdf};
use crate::geometry::{RayCounters, SurfaceInteraction};
use crate::integrator::{BounceFilter, DirectStrategy};
use crate::light::Light;
use crate::sampler::{Dims, Sampler};
use pathtracer_math::{Ray, Vec2, Vec3};
use pathtracer_scene::MaterialKind;
use std::f32::consts::{FRAC_1_PI, FRAC_PI_4};

/// The number of paths that step together: four vectors of eight lanes for the stage, which
/// runs its code once per vertex for all of them (so that its instructions, evicted by the ray
/// queries in between, are fetched once for 32 lanes rather than for 8).
pub const LANES: usize = 32;

/// The vectors of lanes.
const CHUNKS: usize = LANES / W;

/// A lane's diffuse vertex, gathered for the vector stage.
#[derive(Clone, Copy, Debug, Default)]
struct DiffuseVertex {
    /// The hit: position, geometric and shading normals.
    p: Vec3,
    n: Vec3,
    ns: Vec3,
    /// Toward the previous vertex.
    wo: Vec3,
    /// The reflectance.
    r: Vec3,
    /// The light sample's numbers and the BSDF sample's.
    u_light: f32,
    u_l: Vec2,
    u_b: Vec2,
}

impl Integrator<'_> {
    /// Whether [`Integrator::li_stream`] computes these settings' radiance (path tracing with
    /// MIS, no clamp, every bounce kept); where it does not, use [`Integrator::li`].
    #[must_use]
    pub fn lanes_apply(&self) -> bool {
        self.kind == IntegratorKind::Path
            && self.direct == DirectStrategy::Mis
            && self.clamp.is_none()
            && self.bounces == BounceFilter::All
    }

    /// Path tracing of a stream of samples, [`LANES`] at a time: `start(lane, sampler, …)` starts
    /// the next sample of lane `lane` on that lane's sampler (`Sampler::start_pixel_sample`) and
    /// returns its camera ray and a tag (`None`: the lane has no more samples), and `finish`
    /// receives each sample's tag and radiance, bit for bit `self.li(&ray, sampler, counters,
    /// None)` (the module docs). A lane whose path ends starts its next sample at once, so the
    /// lanes stay full; each lane's samples finish in the order it started them, the lanes'
    /// in any order. Only for settings where [`Integrator::lanes_apply`] holds.
    pub fn li_stream<T: Copy>(
        &self,
        samplers: &mut [Sampler; LANES],
        counters: &mut RayCounters,
        mut start: impl FnMut(usize, &mut Sampler, &mut RayCounters) -> Option<(Ray, T)>,
        mut finish: impl FnMut(T, Vec3),
    ) {
        debug_assert!(self.lanes_apply());
        let new_out = || Contributions { filter: self.bounces, clamp: None, total: Vec3::ZERO, layers: None };
        let mut s = [PathState::camera(Ray::new(Vec3::ZERO, Vec3::Z)); LANES];
        let mut out: [Contributions; LANES] = std::array::from_fn(|_| new_out());
        let mut tags = [None::<T>; LANES];
        let mut hits = [None::<SurfaceInteraction>; LANES];
        let mut v = [DiffuseVertex::default(); LANES];
        let mut stages: Box<[Stage; CHUNKS]> = Box::default();
        let mut diffuse = [None::<Vec3>; LANES];
        // Whether the lane's path goes on (false: it needs a new sample), and whether the lane
        // has had its last one.
        let mut active = [false; LANES];
        let mut idle = [false; LANES];
        loop {
            // Each lane to its next diffuse vertex: traced, its emission counted, and any other
            // vertex scattered by the scalar code; a lane whose path ends hands in its sample
            // and starts the next one.
            for l in 0..LANES {
                diffuse[l] = None;
                loop {
                    if !active[l] {
                        if let Some(tag) = tags[l].take() {
                            finish(tag, std::mem::replace(&mut out[l], new_out()).total);
                        }
                        if idle[l] {
                            break;
                        }
                        match start(l, &mut samplers[l], counters) {
                            Some((ray, tag)) => {
                                s[l] = PathState::camera(ray);
                                tags[l] = Some(tag);
                                active[l] = true;
                            }
                            None => {
                                idle[l] = true;
                                break;
                            }
                        }
                    }
                    active[l] = false;
                    let Some(hit) = self.path_trace(&s[l], counters) else { continue };
                    self.path_emission(&s[l], hit.as_ref(), &mut out[l]);
                    let Some(si) = hit else { continue };
                    if s[l].depth >= self.max_depth {
                        continue;
                    }
                    if let MaterialKind::Diffuse { reflectance } = self.material_kind(&si) {
                        diffuse[l] = Some(reflectance);
                        hits[l] = Some(si);
                        active[l] = true;
                        break;
                    }
                    active[l] = self.path_scatter(&mut s[l], &si, &mut samplers[l], counters, &mut out[l]);
                }
            }
            if diffuse.iter().all(Option::is_none) {
                return;
            }
            self.scatter_diffuse(
                &mut s,
                &hits,
                &diffuse,
                samplers,
                counters,
                &mut out,
                &mut active,
                &mut v,
                &mut stages,
            );
        }
    }

    /// [`Integrator::path_scatter`] at the lanes' diffuse vertices (`diffuse[l]`: the
    /// reflectance at `hits[l]`), the arithmetic as one stage over the lanes.
    #[allow(clippy::too_many_arguments)]
    fn scatter_diffuse(
        &self,
        s: &mut [PathState; LANES],
        hits: &[Option<SurfaceInteraction>; LANES],
        diffuse: &[Option<Vec3>; LANES],
        samplers: &mut [Sampler; LANES],
        counters: &mut RayCounters,
        out: &mut [Contributions; LANES],
        active: &mut [bool; LANES],
        v: &mut [DiffuseVertex; LANES],
        stages: &mut [Stage; CHUNKS],
    ) {
        let n_light = self.light_samples.max(1);
        let choose = self.scene.light_distribution.len() > 1;
        // The numbers, lane by lane, as `path_scatter` draws them for a diffuse BSDF (the
        // entries of other lanes keep stale values, which the stage computes on and nothing
        // reads).
        for l in 0..LANES {
            let (Some(r), Some(si)) = (diffuse[l], hits[l].as_ref()) else { continue };
            let sampler = &mut samplers[l];
            let dims = Dims::bounce(s[l].depth, n_light);
            sampler.set_dimension(dims);
            let u_light = if choose {
                sampler.get_1d()
            } else {
                sampler.skip(1);
                0.5
            };
            let u_l = sampler.get_2d();
            sampler.set_dimension(Dims::bsdf(dims, n_light));
            sampler.skip(1);
            let u_b = sampler.get_2d();
            v[l] = DiffuseVertex { p: si.p, n: si.n, ns: si.ns, wo: -s[l].ray.d, r, u_light, u_l, u_b };
        }
        // The stage: the first light sample and the BSDF sample of every diffuse lane. The
        // light is chosen lane by lane; lanes whose light is not a rectangle sample it with the
        // scalar code.
        let mut first: [Option<ShadowTest>; LANES] = [const { None }; LANES];
        let mut rect = [None::<(usize, f32)>; LANES];
        for l in 0..LANES {
            let (Some(_), Some(si)) = (diffuse[l], hits[l].as_ref()) else { continue };
            let x = &v[l];
            match self.scene.light_distribution.sample(x.u_light) {
                Some((li, p_choose)) if matches!(self.scene.lights[li], Light::Rect { .. }) => {
                    rect[l] = Some((li, p_choose));
                }
                Some(_) => {
                    let bsdf = Bsdf::new(Bxdf::Diffuse { r: x.r }, x.ns, x.n);
                    first[l] = self.light_sample_with(si, &bsdf, x.wo, x.u_light, x.u_l, Some(n_light as f32));
                }
                None => {}
            }
        }
        let busy: [bool; CHUNKS] = std::array::from_fn(|c| diffuse[c * W..(c + 1) * W].iter().any(Option::is_some));
        let input = StageInput { v, rect: &rect, busy: &busy, lights: &self.scene.lights, n_mis: n_light as f32 };
        diffuse_stage_dispatch(&input, stages);
        // The shadow rays, further light samples, the continuation and the roulette.
        for l in 0..LANES {
            let (Some(r), Some(si)) = (diffuse[l], hits[l].as_ref()) else { continue };
            let x = &v[l];
            let (stage, i) = (&stages[l / W], l % W);
            let sampler = &mut samplers[l];
            let dims = Dims::bounce(s[l].depth, n_light);
            let mut sum = Vec3::ZERO;
            if rect[l].is_some() {
                // (A refused sample adds nothing: `sum` stays +0, as the scalar code's `+= 0`.)
                if stage.light_ok.get(i) {
                    let o = stage.light_o.lane(i);
                    let shadow = Ray::with_interval(o, stage.light_wi.lane(i), 0.0, stage.light_t_max.0[i]);
                    let test = ShadowTest { ray: shadow, contribution: stage.contribution.lane(i) };
                    sum += test.trace(self, counters);
                }
            } else {
                sum += first[l].as_ref().map_or(Vec3::ZERO, |t| t.trace(self, counters));
            }
            if n_light > 1 {
                let bsdf = Bsdf::new(Bxdf::Diffuse { r }, x.ns, x.n);
                sampler.set_dimension(dims + 3);
                for _ in 1..n_light {
                    sum += self.sample_light_weighted(si, &bsdf, x.wo, sampler, counters, Some(n_light as f32));
                }
            }
            let direct = mean_of(sum, n_light);
            out[l].add_path(s[l].depth + 1, s[l].beta * direct, true);
            if !stage.bsdf_ok.get(i) {
                active[l] = false;
                continue;
            }
            let wi = stage.bsdf_wi.lane(i);
            let bs = BsdfSample { f: r * FRAC_1_PI, wi, pdf: stage.bsdf_pdf.0[i], is_delta: false, eta: 1.0 };
            // f·|cos θ| / pdf with the shading normal's cosine (`Bsdf::abs_cos`), from the stage.
            let weight = stage.bsdf_weight.lane(i);
            let next = Ray::new(stage.bsdf_o.lane(i), wi);
            active[l] = s[l].advance_along(si, &bs, weight, next) && self.roulette(&mut s[l], dims, sampler);
        }
    }
}

/// What the vector stage computes for the diffuse lanes of one vector.
#[derive(Debug, Default)]
struct Stage {
    /// The rectangle light's sample (lanes with `light_ok`): direction, distance, and what it
    /// adds if its shadow ray is unoccluded.
    light_ok: M,
    light_wi: V,
    contribution: V,
    /// Its shadow ray's origin and end (`SurfaceInteraction::spawn_shadow_ray`).
    light_o: V,
    light_t_max: F,
    /// The BSDF sample (lanes with `bsdf_ok`): direction (world) and density.
    bsdf_ok: M,
    bsdf_wi: V,
    bsdf_pdf: F,
    /// Its weight `f·|cos θ| / pdf`.
    bsdf_weight: V,
    /// The continuation ray's origin (`SurfaceInteraction::spawn_ray`).
    bsdf_o: V,
}

/// What the vector stage reads: the lanes' vertices, the rectangle light each lane chose
/// (index and probability; `None`: the lane's light sample is not the stage's), which vectors
/// of lanes have work, the scene's lights and the MIS sample count of the light samples.
struct StageInput<'a> {
    v: &'a [DiffuseVertex; LANES],
    rect: &'a [Option<(usize, f32)>; LANES],
    busy: &'a [bool; CHUNKS],
    lights: &'a [Light],
    n_mis: f32,
}

/// [`diffuse_stages`] compiled for the widest vector instructions this CPU has (AVX-512 or
/// AVX2: one instruction per lane vector, AVX-512 with twice the registers; the x86-64
/// baseline, SSE2: two). The same operations every way, so the same bits.
#[inline]
fn diffuse_stage_dispatch(input: &StageInput, out: &mut [Stage; CHUNKS]) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::is_x86_feature_detected as has;
        if has!("avx512f") && has!("avx512vl") && has!("avx512dq") {
            // SAFETY: the features are available (checked just above).
            return unsafe { diffuse_stages_avx512(input, out) };
        }
        if has!("avx2") {
            // SAFETY: AVX2 is available (checked just above).
            return unsafe { diffuse_stages_avx2(input, out) };
        }
    }
    diffuse_stages(input, out);
}

/// [`diffuse_stages`] with AVX2 enabled.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn diffuse_stages_avx2(input: &StageInput, out: &mut [Stage; CHUNKS]) {
    diffuse_stages(input, out);
}

/// [`diffuse_stages`] with AVX-512 enabled (the lane vectors in 256-bit registers, of which
/// AVX-512 VL has 32).
///
/// # Safety
/// The CPU must support AVX-512 F, VL and DQ.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx512dq")]
unsafe fn diffuse_stages_avx512(input: &StageInput, out: &mut [Stage; CHUNKS]) {
    diffuse_stages(input, out);
}

/// [`diffuse_stage`] into `out` for each vector of lanes that has work (`busy`; the others
/// keep what they held, which nothing reads).
#[inline(always)]
fn diffuse_stages(input: &StageInput, out: &mut [Stage; CHUNKS]) {
    let (v, _) = input.v.as_chunks::<W>();
    let (rect, _) = input.rect.as_chunks::<W>();
    for c in 0..CHUNKS {
        if input.busy[c] {
            out[c] = diffuse_stage(&v[c], &rect[c], input.lights, input.n_mis);
        }
    }
}

/// `Frame::from_normal(n)`'s tangents, lane by lane.
#[inline(always)]
fn frame(n: V) -> (V, V) {
    let sign = F::splat(1.0).copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    let s = V { x: 1.0 + sign * n.x * n.x * a, y: sign * b, z: -sign * n.x };
    let t = V { x: b, y: sign + n.y * n.y * a, z: -n.y };
    (s, t)
}

/// `warp::sin_cos_quarter`, lane by lane (the same polynomials).
#[inline(always)]
fn sin_cos_quarter(x: F) -> (F, F) {
    let x2 = x * x;
    let sin = x * (1.0 + x2 * (-1.0 / 6.0 + x2 * (1.0 / 120.0 + x2 * (-1.0 / 5040.0 + x2 * (1.0 / 362_880.0)))));
    let cos = 1.0 + x2 * (-0.5 + x2 * (1.0 / 24.0 + x2 * (-1.0 / 720.0 + x2 * (1.0 / 40_320.0))));
    (sin, cos)
}

/// The weight `|ns·(c − p)| / |c − p|⁴` of the corner `c = corner + off`, with `d = corner − p`
/// (`corner_weights`, lane by lane).
#[inline(always)]
fn corner_weight(d: V, off: V, ns: V) -> F {
    let (x, y, z) = (d.x + off.x, d.y + off.y, d.z + off.z);
    let r2 = x * x + y * y + z * z;
    (x * ns.x + y * ns.y + z * ns.z).abs() / (r2 * r2)
}

/// `warp::sample_linear`, lane by lane.
#[inline(always)]
fn sample_linear(u: F, a: F, b: F) -> F {
    let den = a + ((1.0 - u) * a * a + u * b * b).sqrt();
    den.gt(F::splat(0.0)).select((u * (a + b) / den).min(F::splat(1.0)), u)
}

/// The vector stage of [`Integrator::scatter_diffuse`] on the lanes of `v` (those whose
/// `rect` is set take a sample of that rectangle light, chosen with that probability; every
/// lane takes a BSDF sample, masked by the caller): lane by lane the operations of
/// `Bsdf::sample_f` for a diffuse BSDF, and of `Integrator::light_sample_with` with
/// `Light::sample_li` for a rectangle and `Bsdf::eval_pdf`.
#[inline(always)]
fn diffuse_stage(v: &[DiffuseVertex; W], rect: &[Option<(usize, f32)>; W], lights: &[Light], n_mis: f32) -> Stage {
    let zero = F::splat(0.0);
    let p = V::from_fn(|l| v[l].p);
    let ng = V::from_fn(|l| v[l].n);
    let ns = V::from_fn(|l| v[l].ns);
    let wo = V::from_fn(|l| v[l].wo);
    let (s, t) = frame(ns);
    let to_local = |w: V| V { x: w.dot(s), y: w.dot(t), z: w.dot(ns) };
    let lo = to_local(wo);
    let wo_ng = wo.dot(ng);

    // The BSDF sample: the concentric disk lifted onto the hemisphere of wo (Malley), in the
    // shading frame, then the leak check.
    let ox = 2.0 * F::from_fn(|l| v[l].u_b.x) - 1.0;
    let oy = 2.0 * F::from_fn(|l| v[l].u_b.y) - 1.0;
    let centre = ox.eq(zero) & oy.eq(zero);
    let x_major = ox.abs().gt(oy.abs());
    let (num, den) = (x_major.select(oy, ox), x_major.select(ox, oy));
    let (sn, cs) = sin_cos_quarter(FRAC_PI_4 * (num / den));
    let dx = centre.select(zero, den * x_major.select(cs, sn));
    let dy = centre.select(zero, den * x_major.select(sn, cs));
    let z = (1.0 - (dx * dx + dy * dy)).max(zero).sqrt();
    let wz = lo.z.lt(zero).select(-z, z);
    let bsdf_pdf = wz.abs() * FRAC_1_PI;
    let bsdf_wi = s.scale(dx).add(t.scale(dy)).add(ns.scale(wz));
    let bsdf_ok = bsdf_pdf.gt(zero) & (wo_ng * bsdf_wi.dot(ng)).gt(zero).eq((lo.z * wz).gt(zero));

    // The light sample, on the lanes with a rectangle light (the others read zeros).
    let param = |l: usize| match rect[l].map(|(i, p)| (&lights[i], p)) {
        Some((&Light::Rect { corner, e1, e2, n, radiance, area, .. }, p_choose)) => {
            (corner, e1, e2, n, radiance, area, p_choose)
        }
        _ => (Vec3::ZERO, Vec3::ZERO, Vec3::ZERO, Vec3::Z, Vec3::ZERO, 0.0, 0.0),
    };
    let params: [_; W] = std::array::from_fn(param);
    let corner = V::from_fn(|l| params[l].0);
    let e1 = V::from_fn(|l| params[l].1);
    let e2 = V::from_fn(|l| params[l].2);
    let ln = V::from_fn(|l| params[l].3);
    let radiance = V::from_fn(|l| params[l].4);
    let area = F::from_fn(|l| params[l].5);
    let p_choose = F::from_fn(|l| params[l].6);
    let has = M::from_fn(|l| rect[l].is_some());
    let mut ok = has & !ln.dot(p.sub(corner)).le(zero);
    // The corner weights `|ns·(c − p)| / |c − p|⁴` (`corner_weights`).
    let d = corner.sub(p);
    let e12 = e1.add(e2);
    let w = [V::splat(Vec3::ZERO), e1, e2, e12].map(|off| corner_weight(d, off, ns));
    // `Vec4::element_sum` on SSE2: (w0 + w1) + (w2 + w3).
    let sum = (w[0] + w[1]) + (w[2] + w[3]);
    let weighted = !ns.is_zero() & sum.gt(zero) & sum.is_finite();
    let (ux, uy) = (F::from_fn(|l| v[l].u_l.x), F::from_fn(|l| v[l].u_l.y));
    let bx = sample_linear(ux, w[0] + w[2], w[1] + w[3]);
    let by = sample_linear(uy, (1.0 - bx) * w[0] + bx * w[1], (1.0 - bx) * w[2] + bx * w[3]);
    let bilerp = (1.0 - by) * ((1.0 - bx) * w[0] + bx * w[1]) + by * ((1.0 - bx) * w[2] + bx * w[3]);
    let pdf_b = 4.0 * bilerp / (w[0] + w[1] + w[2] + w[3]);
    let (stx, sty) = (weighted.select(bx, ux), weighted.select(by, uy));
    let pdf_st = weighted.select(pdf_b, F::splat(1.0));
    let q = corner.add(e1.scale(stx)).add(e2.scale(sty));
    ok = ok & !ln.dot(p.sub(q)).le(zero) & pdf_st.gt(zero);
    // `area_sample`.
    let dq = q.sub(p);
    let d2 = dq.dot(dq);
    ok = ok & !d2.eq(zero) & !area.eq(zero);
    let dist = d2.sqrt();
    let wi = dq.div(dist);
    let cos = ln.dot(wi).abs();
    ok = ok & !cos.eq(zero);
    let light_pdf = d2 * pdf_st / (cos * area);
    ok = ok & !light_pdf.le(zero) & !radiance.is_zero();
    // `Bsdf::eval_pdf` for the diffuse BSDF, times |cos θ|, and the power heuristic.
    let li_z = wi.dot(ns);
    let reflects = (lo.z * li_z).gt(zero);
    let admitted = (wo_ng * wi.dot(ng)).gt(zero).eq(reflects) & reflects;
    let r = V::from_fn(|l| v[l].r);
    let fr = admitted.select_v(r.scale(F::splat(FRAC_1_PI)), V::default());
    let p_bsdf = admitted.select(li_z.abs() * FRAC_1_PI, zero);
    let f = fr.scale(wi.dot(ns).abs());
    ok = ok & !f.is_zero();
    let p_light = p_choose * light_pdf;
    let (fw, gw) = (n_mis * p_light, 1.0 * p_bsdf);
    let (f2, g2) = (fw * fw, gw * gw);
    let mis = fw.is_infinite().select(F::splat(1.0), (f2 + g2).eq(zero).select(zero, f2 / (f2 + g2)));
    let contribution = f.mul(radiance).scale(mis).div(p_light);
    // The rays' origins off the surface, on the side each direction leaves by
    // (`SurfaceInteraction::n_toward`), and the shadow ray's end just short of the light.
    let toward = |w: V| ng.dot(w).ge(zero).select_v(ng, V { x: -ng.x, y: -ng.y, z: -ng.z });
    let light_o = wide::offset_ray_origin(p, toward(wi));
    let back = light_o.sub(p);
    let light_t_max = dist.is_finite().select((dist - back.dot(back).sqrt()) * (1.0 - 1e-4), F::splat(f32::INFINITY));
    let bsdf_o = wide::offset_ray_origin(p, toward(bsdf_wi));
    let bsdf_weight = r.scale(F::splat(FRAC_1_PI)).scale(bsdf_wi.dot(ns).abs()).div(bsdf_pdf);
    Stage {
        light_ok: ok,
        light_wi: wi,
        contribution,
        light_o,
        light_t_max,
        bsdf_ok,
        bsdf_wi,
        bsdf_pdf,
        bsdf_weight,
        bsdf_o,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bsdf::BxdfOptions;
    use crate::render_scene::RenderScene;
    use crate::sampler::SamplerKind;
    use pathtracer_math::Pcg32;
    use pathtracer_scene::{Light as SceneLight, Material, Mesh, Scene, Sphere};

    /// A closed room of diffuse walls (smooth-shaded, so shading and geometric normals differ)
    /// with diffuse, mirror and glass clutter, a diffuse and a glass sphere, an emitting
    /// triangle and two rectangle lights of different power (so the light choice draws a
    /// number), and optionally a light at infinity (which the room hides from most points).
    fn room(rng: &mut Pcg32, ambient: bool) -> Scene {
        let mut scene = Scene::default();
        let m = |name: &str, kind| Material::new(name, kind);
        scene.materials.push(m("wall", MaterialKind::Diffuse { reflectance: Vec3::new(0.7, 0.5, 0.3) }));
        scene.materials.push(m("glow", MaterialKind::Emission { radiance: Vec3::new(3.0, 2.0, 1.0) }));
        scene.materials.push(m("mirror", MaterialKind::Mirror { reflectance: Vec3::splat(0.9) }));
        let glass = MaterialKind::Glass { reflectance: Vec3::ONE, transmittance: Vec3::ONE, roughness: 0.0, ior: 1.5 };
        scene.materials.push(m("glass", glass));
        // The room: a cube of 12 triangles facing in, vertex normals averaged at its corners.
        let c = |i: u32| Vec3::new(f32::from(i & 1 == 1), f32::from(i & 2 == 2), f32::from(i & 4 == 4)) * 4.0 - 2.0;
        let faces = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]];
        let mut walls = Mesh { positions: (0..8).map(c).collect(), ..Default::default() };
        for [a, b, c, d] in faces {
            walls.indices.extend([[a, c, b], [a, d, c]]);
        }
        walls.compute_vertex_normals();
        scene.meshes.push(walls);
        for material in [0, 2, 3] {
            let mut clutter = Mesh { material, ..Default::default() };
            for k in 0..60u32 {
                let c = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 3.0 - 1.5;
                let mut e = || (Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) - 0.5) * 0.6;
                clutter.positions.extend([c, c + e(), c + e()]);
                clutter.indices.push([3 * k, 3 * k + 1, 3 * k + 2]);
            }
            scene.meshes.push(clutter);
        }
        let t = Vec3::new(1.2, -1.5, 0.4);
        scene.meshes.push(Mesh {
            positions: vec![t, t + Vec3::new(0.4, 0.0, 0.0), t + Vec3::new(0.0, 0.3, 0.2)],
            indices: vec![[0, 1, 2]],
            material: 1,
            ..Default::default()
        });
        scene.spheres.push(Sphere { center: Vec3::new(-1.0, -1.4, -0.8), radius: 0.5, material: 0 });
        scene.spheres.push(Sphere { center: Vec3::new(0.9, 0.6, 1.0), radius: 0.4, material: 3 });
        for (x, radiance) in [(-0.8, 5.0), (0.9, 2.0)] {
            scene.lights.push(SceneLight::Area {
                position: Vec3::new(x, 1.95, 0.2),
                normal: Vec3::NEG_Y,
                dim_x: Vec3::X * 0.7,
                dim_y: Vec3::Z * 0.5,
                radiance: Vec3::splat(radiance),
            });
        }
        if ambient {
            scene.lights.push(SceneLight::Ambient { radiance: Vec3::splat(0.25) });
        }
        scene
    }

    /// Every sample's radiance from the lanes is bit for bit the one-path-at-a-time value, for
    /// rooms with and without a light at infinity, one and three light samples, early and
    /// late Russian roulette, several depths and samplers; the samples finish out of order.
    #[test]
    fn lanes_give_every_sample_the_scalar_radiance() {
        let mut rng = Pcg32::new(21, 4);
        let mut lit = 0usize;
        let mut out_of_order = 0usize;
        for (case, &(ambient, light_samples, rr_depth, max_depth, kind)) in [
            (false, 1, Some(5), 5, SamplerKind::Cmj),
            (true, 1, Some(1), 6, SamplerKind::Independent),
            (false, 3, None, 3, SamplerKind::Sobol),
            (true, 2, Some(2), 1, SamplerKind::Cmj),
            (false, 1, Some(3), 0, SamplerKind::Stratified),
        ]
        .iter()
        .enumerate()
        {
            let rs = RenderScene::new(room(&mut rng, ambient), &Default::default());
            let it = Integrator {
                scene: &rs,
                kind: IntegratorKind::Path,
                direct: DirectStrategy::Mis,
                light_samples,
                max_depth,
                rr_depth,
                bounces: BounceFilter::All,
                bxdf_options: BxdfOptions::default(),
                clamp: None,
            };
            assert!(it.lanes_apply());
            let (spp, pixels) = (16u32, 64u32);
            let sampler = Sampler::new(kind, 7, spp, 8, 8);
            let samples: Vec<([u32; 2], u64, Ray)> = (0..pixels * spp)
                .map(|i| {
                    let o = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 3.0 - 1.5;
                    let d = (Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) - 0.5).normalize();
                    ([i / spp % 8, i / spp / 8], u64::from(i % spp), Ray::new(o, d))
                })
                .collect();
            let mut counters = RayCounters::default();
            let expected: Vec<Vec3> = samples
                .iter()
                .map(|&(pixel, index, ray)| {
                    let mut s = sampler.clone();
                    s.start_pixel_sample(pixel, index);
                    it.li(&ray, &mut s, &mut counters, None)
                })
                .collect();
            let mut got = vec![None; samples.len()];
            let mut lanes: [Sampler; LANES] = std::array::from_fn(|_| sampler.clone());
            let mut next = 0usize;
            let mut last = None;
            it.li_stream(
                &mut lanes,
                &mut counters,
                |_, s, _| {
                    let &(pixel, index, ray) = samples.get(next)?;
                    s.start_pixel_sample(pixel, index);
                    next += 1;
                    Some((ray, next - 1))
                },
                |i, l| {
                    assert!(got[i].is_none(), "sample {i} finished twice");
                    got[i] = Some(l);
                    out_of_order += usize::from(last.is_some_and(|j| j > i));
                    last = Some(i);
                },
            );
            for (i, (want, got)) in expected.iter().zip(&got).enumerate() {
                let got = got.unwrap_or_else(|| panic!("case {case}: sample {i} never finished"));
                assert_eq!(
                    want.to_array().map(f32::to_bits),
                    got.to_array().map(f32::to_bits),
                    "case {case}, sample {i}: {got} from the lanes, {want} alone"
                );
                lit += usize::from(*want != Vec3::ZERO);
            }
        }
        // The rooms are lit, and lanes overtake each other.
        assert!(lit > 2000, "only {lit} samples found light");
        assert!(out_of_order > 100, "only {out_of_order} samples finished early");
    }

    /// Every compiled version of the stage this CPU can run gives the same bits: random
    /// vertices (some without a rectangle light) against random rectangle lights.
    #[test]
    fn every_vector_path_of_the_stage_gives_the_same_bits() {
        let mut rng = Pcg32::new(5, 8);
        let lights: Vec<Light> = (0..3)
            .map(|k| {
                let c = Vec3::new(rng.next_f32() - 0.5, 1.9, rng.next_f32() - 0.5);
                Light::rect(
                    c,
                    Vec3::X * (0.3 + rng.next_f32()),
                    Vec3::Z * 0.5,
                    Vec3::NEG_Y,
                    Vec3::splat(1.0 + k as f32),
                )
            })
            .collect();
        let unit = |rng: &mut Pcg32| (Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) - 0.5).normalize();
        let bits = |st: &Stage| {
            let v = |v: V| [v.x.0, v.y.0, v.z.0].concat();
            let f = [
                v(st.light_wi),
                v(st.contribution),
                v(st.light_o),
                st.light_t_max.0.to_vec(),
                v(st.bsdf_wi),
                st.bsdf_pdf.0.to_vec(),
                v(st.bsdf_weight),
                v(st.bsdf_o),
            ]
            .concat();
            let m = [st.light_ok.0, st.bsdf_ok.0].concat();
            // Values of lanes that are not ok are never read; compare them anyway (the
            // operations are the same on every lane).
            (f.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), m)
        };
        let mut compared = 0;
        for _ in 0..1000 {
            let v: [DiffuseVertex; LANES] = std::array::from_fn(|_| {
                let n = unit(&mut rng);
                DiffuseVertex {
                    p: Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 3.8 - 1.9,
                    n,
                    ns: (n + unit(&mut rng) * 0.3).normalize(),
                    wo: unit(&mut rng),
                    r: Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()),
                    u_light: rng.next_f32(),
                    u_l: Vec2::new(rng.next_f32(), rng.next_f32()),
                    u_b: Vec2::new(rng.next_f32(), rng.next_f32()),
                }
            });
            let rect: [Option<(usize, f32)>; LANES] = std::array::from_fn(|_| {
                (rng.next_f32() < 0.8).then(|| ((rng.next_u32() % 3) as usize, 0.25 + rng.next_f32()))
            });
            let busy: [bool; CHUNKS] = std::array::from_fn(|c| c != 1);
            let all = |st: &[Stage; CHUNKS]| st.iter().map(bits).collect::<Vec<_>>();
            let mut got: [Stage; CHUNKS] = Default::default();
            let input = StageInput { v: &v, rect: &rect, busy: &busy, lights: &lights, n_mis: 1.0 };
            diffuse_stages(&input, &mut got);
            let want = all(&got);
            #[cfg(target_arch = "x86_64")]
            {
                use std::arch::is_x86_feature_detected as has;
                if has!("avx2") {
                    let mut got: [Stage; CHUNKS] = Default::default();
                    // SAFETY: AVX2 is available.
                    unsafe { diffuse_stages_avx2(&input, &mut got) };
                    assert_eq!(all(&got), want);
                    compared += 1;
                }
                if has!("avx512f") && has!("avx512vl") && has!("avx512dq") {
                    let mut got: [Stage; CHUNKS] = Default::default();
                    // SAFETY: the features are available.
                    unsafe { diffuse_stages_avx512(&input, &mut got) };
                    assert_eq!(all(&got), want);
                    compared += 1;
                }
            }
        }
        println!("{compared} comparisons with the baseline stage");
    }

    /// The settings the lanes do not compute are left to `Integrator::li`.
    #[test]
    fn lanes_apply_only_where_they_compute_the_same() {
        let rs = RenderScene::new(Scene::default(), &Default::default());
        let base = Integrator {
            scene: &rs,
            kind: IntegratorKind::Path,
            direct: DirectStrategy::Mis,
            light_samples: 1,
            max_depth: 5,
            rr_depth: Some(5),
            bounces: BounceFilter::All,
            bxdf_options: BxdfOptions::default(),
            clamp: None,
        };
        assert!(base.lanes_apply());
        assert!(!Integrator { clamp: Some(10.0), ..base }.lanes_apply());
        assert!(!Integrator { bounces: BounceFilter::Only(2), ..base }.lanes_apply());
        assert!(!Integrator { direct: DirectStrategy::Lights, ..base }.lanes_apply());
        assert!(!Integrator { kind: IntegratorKind::Direct, ..base }.lanes_apply());
    }
}
