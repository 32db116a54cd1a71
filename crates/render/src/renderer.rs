//! The render loop: tiles over threads, samples per pixel, into a [`Film`].
use crate::camera::Camera;
use crate::geometry::RayCounters;
use crate::integrator::{DirectStrategy, Integrator, IntegratorKind};
use crate::render_scene::RenderScene;
use crate::sampler::IndependentSampler;
use pathtracer_film::Film;
use pathtracer_math::{Vec2, Vec3};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// Edge length of the square tiles the image is split into (as CS184: 32).
pub const TILE_SIZE: u32 = 32;

/// What to render.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderSettings {
    /// Camera rays per pixel (`-s`). With 1, the ray goes through the pixel centre (as CS184);
    /// otherwise through uniformly random positions in the pixel, averaged (box filter).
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
    /// Count BVH nodes visited and primitives tested (see [`RenderStats::counters`]).
    pub count_traversal: bool,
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
            count_traversal: false,
        }
    }
}

/// Counters and timings of a render.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RenderStats {
    /// Rays traced (and traversal work, if it was counted).
    pub counters: RayCounters,
    /// Wall-clock time of the render loop.
    pub time: Duration,
    /// Whether the render was stopped before every pixel was done.
    pub cancelled: bool,
    /// Pixels finished.
    pub pixels_done: u64,
}

/// Renders the image seen by `camera` into a new film.
///
/// Pixels are computed independently, each from its own random streams (seed, pixel, sample),
/// and each pixel's samples are summed in order, so the image is bit-identical whatever the
/// number of threads (the caller picks the rayon pool). `progress` is called with the number of
/// pixels done after each tile; setting `cancel` stops the render at the next tile, leaving the
/// unfinished tiles black (their pixels have no samples).
pub fn render(
    scene: &RenderScene,
    camera: &Camera,
    settings: &RenderSettings,
    progress: &(dyn Fn(u64) + Sync),
    cancel: &AtomicBool,
) -> (Film, RenderStats) {
    let start = Instant::now();
    let integrator = Integrator {
        scene,
        kind: settings.integrator,
        direct: settings.direct,
        light_samples: settings.light_samples,
        max_depth: settings.max_depth,
    };
    let (w, h) = (camera.width, camera.height);
    let tiles: Vec<(u32, u32)> = (0..h.div_ceil(TILE_SIZE))
        .flat_map(|ty| (0..w.div_ceil(TILE_SIZE)).map(move |tx| (tx * TILE_SIZE, ty * TILE_SIZE)))
        .collect();
    let done = AtomicU64::new(0);
    let spp = settings.spp.max(1);
    let results: Vec<Option<(u32, u32, u32, u32, Vec<Vec3>, RayCounters)>> = tiles
        .par_iter()
        .map(|&(x0, y0)| {
            if cancel.load(Ordering::Relaxed) {
                return None;
            }
            let (x1, y1) = ((x0 + TILE_SIZE).min(w), (y0 + TILE_SIZE).min(h));
            let mut sampler = IndependentSampler::new(settings.seed);
            let mut counters = RayCounters { count_traversal: settings.count_traversal, ..Default::default() };
            let mut sums = Vec::with_capacity(((x1 - x0) * (y1 - y0)) as usize);
            for y in y0..y1 {
                for x in x0..x1 {
                    let pixel = u64::from(y) * u64::from(w) + u64::from(x);
                    let mut sum = Vec3::ZERO;
                    for s in 0..spp {
                        sampler.start_pixel_sample(pixel, u64::from(s));
                        let offset = if spp == 1 { Vec2::splat(0.5) } else { sampler.get_2d() };
                        let ray = camera.generate_ray(Vec2::new(x as f32, y as f32) + offset);
                        sum += integrator.li(&ray, &mut sampler, &mut counters);
                    }
                    sums.push(sum);
                }
            }
            let n = done.fetch_add(sums.len() as u64, Ordering::Relaxed) + sums.len() as u64;
            progress(n);
            Some((x0, y0, x1, y1, sums, counters))
        })
        .collect();
    let mut film = Film::new(w, h);
    let mut stats = RenderStats::default();
    for (x0, y0, x1, y1, sums, counters) in results.into_iter().flatten() {
        let mut it = sums.into_iter();
        for y in y0..y1 {
            for x in x0..x1 {
                film.set_pixel(x, y, it.next().unwrap_or_default(), spp as f32);
            }
        }
        stats.counters.merge(&counters);
        stats.pixels_done += u64::from((x1 - x0) * (y1 - y0));
    }
    stats.cancelled = stats.pixels_done < u64::from(w) * u64::from(h);
    stats.time = start.elapsed();
    (film, stats)
}
