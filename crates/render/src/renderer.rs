//! The render loop: tiles over threads, samples per pixel, into a [`Film`].
use crate::bsdf::BxdfOptions;
use crate::camera::Camera;
use crate::geometry::RayCounters;
use crate::integrator::{BounceFilter, DirectStrategy, Integrator, IntegratorKind};
use crate::render_scene::RenderScene;
use crate::sampler::IndependentSampler;
use pathtracer_film::Film;
use pathtracer_math::{Vec2, Vec3, luminance};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// Edge length of the square tiles the image is split into (as CS184: 32).
pub const TILE_SIZE: u32 = 32;

/// CS184's adaptive sampling: every `batch` samples a pixel checks whether
/// 1.96·σ/√n ≤ `tolerance`·μ for the mean μ and standard deviation σ of its samples'
/// illuminance (luminance), and stops if so.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Adaptive {
    /// Samples between two checks.
    pub batch: u32,
    /// Relative half-width of the 95 % confidence interval at which a pixel stops; 0 never
    /// stops early.
    pub tolerance: f32,
}

/// What to render.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderSettings {
    /// Camera rays per pixel (`-s`), the most a pixel takes with adaptive sampling. With 1, the
    /// ray goes through the pixel centre (as CS184); otherwise through uniformly random
    /// positions in the pixel, averaged (box filter).
    pub spp: u32,
    /// Samples per area light (`-l`), for the lighting integrators.
    pub light_samples: u32,
    /// Maximum ray depth (`-m`), see [`crate::integrator`] for how it counts.
    pub max_depth: u32,
    /// Seed of every random stream.
    pub seed: u64,
    /// The integrator.
    pub integrator: IntegratorKind,
    /// How direct light is estimated.
    pub direct: DirectStrategy,
    /// Russian roulette from this many bounces on (`None`: off).
    pub rr_depth: Option<u32>,
    /// Which bounces the image keeps.
    pub bounces: BounceFilter,
    /// Fresnel model and microfacet distributions of the materials.
    pub bxdf_options: BxdfOptions,
    /// Also accumulate one image per bounce count, 0..=`max_depth`.
    pub bounce_layers: bool,
    /// Adaptive sampling (`-a`), off when `None`.
    pub adaptive: Option<Adaptive>,
    /// Count BVH nodes visited and primitives tested (see [`RenderStats::counters`]).
    pub count_traversal: bool,
    /// Also compute the first-hit albedo, normal and depth (for `--aovs` and `--denoise`; one
    /// more ray per sample).
    pub aovs: bool,
    /// Render only the pixels x ∈ [x0, x0 + w), y ∈ [y0, y0 + h) (`-p`, y from the top); the
    /// others get no samples. Each pixel keeps the random streams it has in a full render, so
    /// a region is bit-identical to the same pixels of the whole image.
    pub region: Option<[u32; 4]>,
}

impl Default for RenderSettings {
    fn default() -> Self {
        Self {
            spp: 1,
            light_samples: 1,
            max_depth: 1,
            seed: 0,
            integrator: IntegratorKind::default(),
            direct: DirectStrategy::default(),
            rr_depth: Some(5),
            bounces: BounceFilter::All,
            bxdf_options: BxdfOptions::default(),
            bounce_layers: false,
            adaptive: None,
            count_traversal: false,
            aovs: false,
            region: None,
        }
    }
}

/// Counters and timings of a render.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RenderStats {
    /// Rays traced (and traversal work, if it was counted).
    pub counters: RayCounters,
    /// Camera samples taken, over all pixels.
    pub samples: u64,
    /// Wall-clock time of the render loop.
    pub time: Duration,
    /// Whether the render was stopped before every pixel (of the region) was done.
    pub cancelled: bool,
    /// Pixels finished.
    pub pixels_done: u64,
}

/// What a render produces.
#[derive(Clone, Debug)]
pub struct RenderOutput {
    /// The image.
    pub film: Film,
    /// One film per bounce count (0..=max depth), when asked for.
    pub bounce_layers: Vec<Film>,
    /// Samples each pixel took, row-major (0 for pixels not rendered).
    pub sample_counts: Vec<u32>,
    /// First-hit auxiliary buffers, when asked for ([`RenderSettings::aovs`]).
    pub aovs: Option<AovBuffers>,
    /// Counters and timings.
    pub stats: RenderStats,
}

/// Auxiliary buffers of the first hit of the camera rays, averaged over a pixel's samples: the
/// albedo ([`Integrator::albedo`]), the shading normal (zero where nothing was hit) and the
/// distance along the ray (infinite where every sample escaped; else the mean over hits).
#[derive(Clone, Debug)]
pub struct AovBuffers {
    /// Albedo.
    pub albedo: Film,
    /// Shading normal.
    pub normal: Film,
    /// Distance to the first hit, row-major.
    pub depth: Vec<f32>,
}

/// The results of one tile.
struct Tile {
    x0: u32,
    y0: u32,
    x1: u32,
    y1: u32,
    /// Per pixel: sum of samples and the sample count.
    sums: Vec<(Vec3, u32)>,
    /// Per pixel and bounce (row-major pixels, then bounces).
    layers: Vec<Vec3>,
    /// Per pixel, when AOVs are asked for: albedo sum, normal sum, depth sum and hit count.
    aovs: Vec<(Vec3, Vec3, f32, u32)>,
    counters: RayCounters,
}

/// Renders the image seen by `camera`.
///
/// Pixels are computed independently, each from its own random streams (seed, pixel, sample),
/// and each pixel's samples are summed in order, so the image is bit-identical whatever the
/// number of threads (the caller picks the rayon pool); adaptive stopping depends only on a
/// pixel's own samples, so it is reproducible too. `progress` is called with the number of
/// pixels done after each tile; setting `cancel` stops the render at the next tile, leaving the
/// unfinished tiles black (their pixels have no samples).
pub fn render(
    scene: &RenderScene,
    camera: &Camera,
    settings: &RenderSettings,
    progress: &(dyn Fn(u64) + Sync),
    cancel: &AtomicBool,
) -> RenderOutput {
    let start = Instant::now();
    let integrator = Integrator {
        scene,
        kind: settings.integrator,
        direct: settings.direct,
        light_samples: settings.light_samples,
        max_depth: settings.max_depth,
        rr_depth: settings.rr_depth,
        bounces: settings.bounces,
        bxdf_options: settings.bxdf_options,
    };
    let n_layers = if settings.bounce_layers { settings.max_depth as usize + 1 } else { 0 };
    let (w, h) = (camera.width, camera.height);
    let [rx, ry, rw, rh] = settings.region.unwrap_or([0, 0, w, h]);
    let (rx1, ry1) = ((rx.saturating_add(rw)).min(w), (ry.saturating_add(rh)).min(h));
    let (rx, ry) = (rx.min(rx1), ry.min(ry1));
    let tiles: Vec<(u32, u32)> = (0..(ry1 - ry).div_ceil(TILE_SIZE))
        .flat_map(|ty| (0..(rx1 - rx).div_ceil(TILE_SIZE)).map(move |tx| (rx + tx * TILE_SIZE, ry + ty * TILE_SIZE)))
        .collect();
    let region_pixels = u64::from(rx1 - rx) * u64::from(ry1 - ry);
    let done = AtomicU64::new(0);
    let spp = settings.spp.max(1);
    let adaptive = settings.adaptive.filter(|a| a.batch > 0 && a.tolerance > 0.0);
    let results: Vec<Option<Tile>> = tiles
        .par_iter()
        .map(|&(x0, y0)| {
            if cancel.load(Ordering::Relaxed) {
                return None;
            }
            let (x1, y1) = ((x0 + TILE_SIZE).min(rx1), (y0 + TILE_SIZE).min(ry1));
            let mut sampler = IndependentSampler::new(settings.seed);
            let mut counters = RayCounters { count_traversal: settings.count_traversal, ..Default::default() };
            let n_pixels = ((x1 - x0) * (y1 - y0)) as usize;
            let mut sums = Vec::with_capacity(n_pixels);
            let mut layers = vec![Vec3::ZERO; n_pixels * n_layers];
            let mut aovs = Vec::with_capacity(if settings.aovs { n_pixels } else { 0 });
            let mut k = 0usize;
            for y in y0..y1 {
                for x in x0..x1 {
                    let pixel = u64::from(y) * u64::from(w) + u64::from(x);
                    let mut sum = Vec3::ZERO;
                    let (mut s1, mut s2) = (0.0f64, 0.0f64);
                    let mut aov = (Vec3::ZERO, Vec3::ZERO, 0.0f32, 0u32);
                    let mut taken = 0u32;
                    let pixel_layers = &mut layers[k * n_layers..(k + 1) * n_layers];
                    for s in 0..spp {
                        sampler.start_pixel_sample(pixel, u64::from(s));
                        let offset = if spp == 1 { Vec2::splat(0.5) } else { sampler.get_2d() };
                        let film = Vec2::new(x as f32, y as f32) + offset;
                        let ray = if camera.lens.radius > 0.0 {
                            camera.generate_ray_lens(film, sampler.get_2d())
                        } else {
                            camera.generate_ray(film)
                        };
                        if settings.aovs
                            && let Some((albedo, normal, depth)) = integrator.first_hit(&ray, &mut counters)
                        {
                            aov.0 += albedo;
                            aov.1 += normal;
                            aov.2 += depth;
                            aov.3 += 1;
                        }
                        let l = integrator.li(&ray, &mut sampler, &mut counters, Some(&mut *pixel_layers));
                        sum += l;
                        taken = s + 1;
                        if let Some(a) = adaptive {
                            let v = f64::from(luminance(l));
                            s1 += v;
                            s2 += v * v;
                            if taken.is_multiple_of(a.batch) && taken < spp && taken > 1 {
                                let n = f64::from(taken);
                                let mean = s1 / n;
                                let var = ((s2 - s1 * s1 / n) / (n - 1.0)).max(0.0);
                                if 1.96 * (var / n).sqrt() <= f64::from(a.tolerance) * mean {
                                    break;
                                }
                            }
                        }
                    }
                    sums.push((sum, taken));
                    if settings.aovs {
                        aovs.push(aov);
                    }
                    k += 1;
                }
            }
            let n = done.fetch_add(n_pixels as u64, Ordering::Relaxed) + n_pixels as u64;
            progress(n);
            Some(Tile { x0, y0, x1, y1, sums, layers, aovs, counters })
        })
        .collect();
    let mut film = Film::new(w, h);
    let mut bounce_layers = vec![Film::new(w, h); n_layers];
    let mut sample_counts = vec![0u32; w as usize * h as usize];
    let mut aov_buffers = settings.aovs.then(|| AovBuffers {
        albedo: Film::new(w, h),
        normal: Film::new(w, h),
        depth: vec![f32::INFINITY; w as usize * h as usize],
    });
    let mut stats = RenderStats::default();
    for t in results.into_iter().flatten() {
        let mut k = 0usize;
        for y in t.y0..t.y1 {
            for x in t.x0..t.x1 {
                let (sum, n) = t.sums[k];
                film.set_pixel(x, y, sum, n as f32);
                for (b, layer) in bounce_layers.iter_mut().enumerate() {
                    layer.set_pixel(x, y, t.layers[k * n_layers + b], n as f32);
                }
                sample_counts[y as usize * w as usize + x as usize] = n;
                if let Some(b) = aov_buffers.as_mut() {
                    let (albedo, normal, depth, hits) = t.aovs[k];
                    b.albedo.set_pixel(x, y, albedo, n as f32);
                    b.normal.set_pixel(x, y, normal.normalize_or_zero(), 1.0);
                    if hits > 0 {
                        b.depth[y as usize * w as usize + x as usize] = depth / hits as f32;
                    }
                }
                stats.samples += u64::from(n);
                k += 1;
            }
        }
        stats.counters.merge(&t.counters);
        stats.pixels_done += u64::from((t.x1 - t.x0) * (t.y1 - t.y0));
    }
    stats.cancelled = stats.pixels_done < region_pixels;
    stats.time = start.elapsed();
    RenderOutput { film, bounce_layers, sample_counts, aovs: aov_buffers, stats }
}
