//! The render loop: tiles over threads, samples per pixel, into a [`Film`].
use crate::bsdf::BxdfOptions;
use crate::camera::Camera;
use crate::geometry::RayCounters;
use crate::integrator::{BounceFilter, DirectStrategy, Integrator, IntegratorKind, LANES};
use crate::render_scene::RenderScene;
use crate::sampler::{Sampler, SamplerKind};

use pathtracer_film::{AovPixel, Aovs, Film, FilmState, PixelState};
use pathtracer_math::{DVec3, Ray, Vec2, Vec3, luminance};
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
    /// ray goes through the pixel centre (as CS184); otherwise through the positions in the
    /// pixel that the sampler picks, averaged (box filter).
    pub spp: u32,
    /// Samples per area light (`-l`), for the lighting integrators.
    pub light_samples: u32,
    /// Maximum ray depth (`-m`), see [`crate::integrator`] for how it counts.
    pub max_depth: u32,
    /// Seed of every random stream.
    pub seed: u64,
    /// Where the random numbers come from (`--sampler`).
    pub sampler: SamplerKind,
    /// The job's total samples per pixel, for the samplers whose pattern depends on it
    /// ([`SamplerKind::uses_sample_count`]); `None`: `spp`. Parts of one image must agree on it.
    pub sample_count: Option<u32>,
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
    /// The largest RGB component of each indirect path-vertex contribution (`--clamp`; `None`:
    /// unclamped, unbiased). See [`crate::integrator`]'s conventions.
    pub clamp: Option<f32>,
}

impl Default for RenderSettings {
    fn default() -> Self {
        Self {
            spp: 1,
            light_samples: 1,
            max_depth: 1,
            seed: 0,
            sampler: SamplerKind::default(),
            sample_count: None,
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
            clamp: None,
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
    /// First-hit auxiliary buffers averaged over a pixel's samples, when asked for
    /// ([`RenderSettings::aovs`]): the albedo ([`Integrator::albedo`]), the unit shading normal
    /// and the distance along the path (see [`Aovs`]).
    pub aovs: Option<Aovs>,
    /// Counters and timings.
    pub stats: RenderStats,
    /// The accumulation state the images were made from.
    pub state: FilmState,
}

/// The film a render of `settings` through `camera` accumulates into: the camera's size, the
/// region of [`RenderSettings::region`] (clamped to the image), bounce layers and AOVs as
/// asked, no sample ranges yet.
#[must_use]
pub fn new_film(camera: &Camera, settings: &RenderSettings) -> FilmState {
    let n_layers = if settings.bounce_layers { settings.max_depth as usize + 1 } else { 0 };
    FilmState::new(camera.width, camera.height, region_of(camera, settings), n_layers, settings.aovs)
}

/// The region of `settings` clamped to the image: x, y, width, height.
fn region_of(camera: &Camera, settings: &RenderSettings) -> [u32; 4] {
    let (w, h) = (camera.width, camera.height);
    let [rx, ry, rw, rh] = settings.region.unwrap_or([0, 0, w, h]);
    let (rx1, ry1) = ((rx.saturating_add(rw)).min(w), (ry.saturating_add(rh)).min(h));
    let (rx, ry) = (rx.min(rx1), ry.min(ry1));
    [rx, ry, rx1 - rx, ry1 - ry]
}

/// What one [`render_pass`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PassStats {
    /// Rays traced (and traversal work, if it was counted).
    pub counters: RayCounters,
    /// Camera samples taken.
    pub samples: u64,
    /// Whether `cancel` stopped the pass before every tile was done.
    pub cancelled: bool,
}

/// One tile's pixels, copied out of the film and back.
struct TileWork {
    x0: u32,
    y0: u32,
    x1: u32,
    y1: u32,
    pixels: Vec<PixelState>,
    bounces: Vec<DVec3>,
    aovs: Vec<AovPixel>,
    counters: RayCounters,
    samples: u64,
}

/// CS184's stopping rule: with `n` samples taken (a multiple of the batch, more than one), the
/// pixel stops when the 95 % confidence interval of its illuminance is within the tolerance.
#[inline]
fn converged(adaptive: Option<Adaptive>, p: &PixelState) -> bool {
    let Some(a) = adaptive else { return false };
    let n = p.count;
    if n <= 1 || !n.is_multiple_of(a.batch) {
        return false;
    }
    let nf = f64::from(n);
    let mean = p.lum_sum / nf;
    let var = ((p.lum_sq_sum - p.lum_sum * p.lum_sum / nf) / (nf - 1.0)).max(0.0);
    1.96 * (var / nf).sqrt() <= f64::from(a.tolerance) * mean
}

/// The camera ray of the sample `sampler` was started at, in pixel (x, y): through the pixel's
/// centre where `centre` is set, else through the sampler's point in it (and on the lens).
#[inline]
fn camera_ray(camera: &Camera, sampler: &mut Sampler, x: u32, y: u32, centre: bool) -> Ray {
    let offset = if centre { Vec2::splat(0.5) } else { sampler.get_pixel_2d() };
    let film_p = Vec2::new(x as f32, y as f32) + offset;
    if camera.lens.radius > 0.0 {
        camera.generate_ray_lens(film_p, sampler.get_2d())
    } else {
        camera.generate_ray(film_p)
    }
}

/// Adds the auxiliary buffers' view of `ray` ([`Integrator::first_hit`]) to a pixel's sums.
#[inline]
fn add_first_hit(a: &mut AovPixel, integrator: &Integrator, ray: &Ray, counters: &mut RayCounters) {
    if let Some((albedo, normal, depth)) = integrator.first_hit(ray, counters) {
        a.albedo += albedo.as_dvec3();
        a.normal += normal.as_dvec3();
        a.depth += f64::from(depth);
        a.hits += 1;
    }
}

/// One progressive pass: every pixel of the film's region takes samples until it holds
/// `until` (at most [`RenderSettings::spp`]) or adaptive sampling stops it, continuing at its
/// own next sample index ([`FilmState::next_index`]); the caller opens the film's sample range
/// first ([`FilmState::open_range`]).
///
/// Each (pixel, sample index) has its own random stream and every pixel adds its samples to
/// its sums in index order, so the film after any sequence of passes is bit-identical to the
/// film after one pass to the same count, whatever the number of threads (the caller picks the
/// rayon pool). Tiles of [`TILE_SIZE`]² pixels run in parallel; `progress` gets the number of
/// samples taken so far in this pass after each tile, and setting `cancel` stops the pass
/// before the next tile (the tiles done keep their samples; the others keep what they had).
pub fn render_pass(
    scene: &RenderScene,
    camera: &Camera,
    settings: &RenderSettings,
    film: &mut FilmState,
    until: u32,
    progress: &(dyn Fn(u64) + Sync),
    cancel: &AtomicBool,
) -> PassStats {
    let integrator = Integrator {
        scene,
        kind: settings.integrator,
        direct: settings.direct,
        light_samples: settings.light_samples,
        max_depth: settings.max_depth,
        rr_depth: settings.rr_depth,
        bounces: settings.bounces,
        bxdf_options: settings.bxdf_options,
        clamp: settings.clamp,
    };
    let until = until.min(settings.spp.max(1));
    let n_layers = film.bounce_layers;
    let with_aovs = !film.aovs.is_empty();
    let w = film.width();
    let [rx, ry, rw, rh] = film.meta.region;
    let (rx1, ry1) = (rx + rw, ry + rh);
    let tiles: Vec<(u32, u32)> = (0..rh.div_ceil(TILE_SIZE))
        .flat_map(|ty| (0..rw.div_ceil(TILE_SIZE)).map(move |tx| (rx + tx * TILE_SIZE, ry + ty * TILE_SIZE)))
        .collect();
    let adaptive = settings.adaptive.filter(|a| a.batch > 0 && a.tolerance > 0.0);
    let lanes_apply = integrator.lanes_apply();
    let centre = settings.spp <= 1;
    let taken = AtomicU64::new(0);
    let film_ref = &*film;
    // One sampler per pass (the CMJ sampler builds its job-level tables here), cloned per tile.
    let sample_count = settings.sample_count.unwrap_or(settings.spp.max(1));
    let sampler = Sampler::new(settings.sampler, settings.seed, sample_count, w, film_ref.height());
    let results: Vec<Option<TileWork>> = tiles
        .par_iter()
        .map(|&(x0, y0)| {
            if cancel.load(Ordering::Relaxed) {
                return None;
            }
            let (x1, y1) = ((x0 + TILE_SIZE).min(rx1), (y0 + TILE_SIZE).min(ry1));
            let idx: Vec<usize> = (y0..y1).flat_map(|y| (x0..x1).map(move |x| film_ref.index(x, y))).collect();
            let mut t = TileWork {
                x0,
                y0,
                x1,
                y1,
                pixels: idx.iter().map(|&i| film_ref.pixels[i]).collect(),
                bounces: idx
                    .iter()
                    .flat_map(|&i| film_ref.bounces[i * n_layers..(i + 1) * n_layers].to_vec())
                    .collect(),
                aovs: if with_aovs { idx.iter().map(|&i| film_ref.aovs[i]).collect() } else { Vec::new() },
                counters: RayCounters { count_traversal: settings.count_traversal, ..Default::default() },
                samples: 0,
            };
            let mut sampler = sampler.clone();
            let mut layer_buf = vec![Vec3::ZERO; n_layers];
            // The tile's samples in lanes where the integrator can (the same values): each lane
            // takes a pixel and all its samples of the pass, in order, then the next pixel left,
            // so that a pixel's values are summed in sample order and its sampler keeps the
            // pixel's cached draws.
            if lanes_apply && n_layers == 0 && adaptive.is_none() {
                let mut lane_samplers: Box<[Sampler; LANES]> = Box::new(std::array::from_fn(|_| sampler.clone()));
                // Per lane: its pixel (tile slot, film index), next sample index, samples left.
                let mut current = [(0usize, 0usize, 0u32, 0u32); LANES];
                // The tile's pixels with samples left, the first last (taken by `pop`).
                let mut next_pixel: Vec<_> = idx
                    .iter()
                    .enumerate()
                    .rev()
                    .filter_map(|(k, &i)| {
                        let left = until.saturating_sub(t.pixels[k].count);
                        (left > 0).then(|| (k, i, film_ref.next_index(i), left))
                    })
                    .collect();
                let (pixels, aovs, samples) = (&mut t.pixels, &mut t.aovs, &mut t.samples);
                integrator.li_stream(
                    &mut lane_samplers,
                    &mut t.counters,
                    |lane, s, counters| {
                        let c = &mut current[lane];
                        if c.3 == 0 {
                            *c = next_pixel.pop()?;
                        }
                        let (k, i, index) = (c.0, c.1, c.2);
                        c.2 += 1;
                        c.3 -= 1;
                        let (x, y) = ((i % w as usize) as u32, (i / w as usize) as u32);
                        s.start_pixel_sample([x, y], u64::from(index));
                        let ray = camera_ray(camera, s, x, y, centre);
                        if with_aovs {
                            add_first_hit(&mut aovs[k], &integrator, &ray, counters);
                        }
                        Some((ray, k))
                    },
                    |k, l| {
                        pixels[k].add(l, luminance(l));
                        *samples += 1;
                    },
                );
            } else {
                for (k, &i) in idx.iter().enumerate() {
                    let (x, y) = ((i % w as usize) as u32, (i / w as usize) as u32);
                    let mut index = film_ref.next_index(i);
                    let p = &mut t.pixels[k];
                    while p.count < until && !converged(adaptive, p) {
                        sampler.start_pixel_sample([x, y], u64::from(index));
                        let ray = camera_ray(camera, &mut sampler, x, y, centre);
                        if with_aovs {
                            add_first_hit(&mut t.aovs[k], &integrator, &ray, &mut t.counters);
                        }
                        let l = if n_layers > 0 {
                            layer_buf.fill(Vec3::ZERO);
                            let l = integrator.li(&ray, &mut sampler, &mut t.counters, Some(&mut layer_buf));
                            for (b, v) in t.bounces[k * n_layers..(k + 1) * n_layers].iter_mut().zip(&layer_buf) {
                                *b += v.as_dvec3();
                            }
                            l
                        } else {
                            integrator.li(&ray, &mut sampler, &mut t.counters, None)
                        };
                        p.add(l, luminance(l));
                        t.samples += 1;
                        index += 1;
                    }
                }
            }
            let n = taken.fetch_add(t.samples, Ordering::Relaxed) + t.samples;
            progress(n);
            Some(t)
        })
        .collect();
    let mut stats = PassStats {
        counters: RayCounters { count_traversal: settings.count_traversal, ..Default::default() },
        ..Default::default()
    };
    let mut done = 0usize;
    for t in results.iter().flatten() {
        let mut k = 0usize;
        for y in t.y0..t.y1 {
            for x in t.x0..t.x1 {
                let i = film.index(x, y);
                film.pixels[i] = t.pixels[k];
                film.bounces[i * n_layers..(i + 1) * n_layers]
                    .copy_from_slice(&t.bounces[k * n_layers..(k + 1) * n_layers]);
                if with_aovs {
                    film.aovs[i] = t.aovs[k];
                }
                k += 1;
            }
        }
        stats.counters.merge(&t.counters);
        stats.samples += t.samples;
        done += 1;
    }
    stats.cancelled = done < tiles.len();
    stats
}

/// Renders the image seen by `camera` in one pass to [`RenderSettings::spp`] samples per
/// pixel (sample indices from 0): [`new_film`] + [`render_pass`], collected as a
/// [`RenderOutput`]. `progress` gets the pixels finished so far; `cancel` stops the render
/// before the next tile, leaving unfinished tiles black.
pub fn render(
    scene: &RenderScene,
    camera: &Camera,
    settings: &RenderSettings,
    progress: &(dyn Fn(u64) + Sync),
    cancel: &AtomicBool,
) -> RenderOutput {
    let start = Instant::now();
    let spp = settings.spp.max(1);
    let mut film = new_film(camera, settings);
    film.open_range(0, spp);
    let pass = render_pass(scene, camera, settings, &mut film, spp, &|n| progress(n / u64::from(spp)), cancel);
    RenderOutput::from_film(film, &pass, spp, start.elapsed())
}

impl RenderOutput {
    /// The output of a render whose film is `film`, after passes with the combined `stats`,
    /// for `spp` samples per pixel at most.
    #[must_use]
    pub fn from_film(film: FilmState, stats: &PassStats, spp: u32, time: Duration) -> Self {
        let (w, h) = (film.width(), film.height());
        let mut image = Film::new(w, h);
        let mut bounce_layers = vec![Film::new(w, h); film.bounce_layers];
        let bounce_images: Vec<_> = (0..film.bounce_layers).map(|k| film.bounce_image(k)).collect();
        for y in 0..h {
            for x in 0..w {
                let p = film.pixels[film.index(x, y)];
                image.set_pixel(x, y, p.sum.as_vec3(), p.count as f32);
                for (layer, img) in bounce_layers.iter_mut().zip(&bounce_images) {
                    layer.set_pixel(x, y, img.get(x, y) * p.count as f32, p.count as f32);
                }
            }
        }
        let aovs = film.aov_means();
        // Without a cancel every pixel is done (adaptive sampling may have stopped it early);
        // after one, the pixels that hold all their samples.
        let pixels_done = film
            .region_pixels()
            .filter(|&(x, y)| !stats.cancelled || film.pixels[film.index(x, y)].count >= spp)
            .count() as u64;
        let render_stats = RenderStats {
            counters: stats.counters,
            samples: stats.samples,
            time,
            cancelled: stats.cancelled,
            pixels_done,
        };
        RenderOutput {
            film: image,
            bounce_layers,
            sample_counts: film.counts(),
            aovs,
            stats: render_stats,
            state: film,
        }
    }
}
