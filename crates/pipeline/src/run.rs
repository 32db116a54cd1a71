//! Running a job: progressive whole-image passes, progress, cancellation and checkpoints.
use crate::error::PipelineError;
use crate::prepare::Job;
use pathtracer_render::{RayCounters, render_pass};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Passes are sized (from the speed of the previous pass) so that one tile's share of a pass
/// takes about this long: a cancel waits for at most that (the tiles in flight finish their
/// pass), while the passes stay long enough that the wait at their ends (the last tiles) costs
/// little. The image does not depend on the pass sizes.
const TILE_PASS_TARGET: Duration = Duration::from_millis(40);
/// Bounds on a pass's length, whatever the number of tiles: progress, checkpoints and a look
/// at the image come at least this often.
const PASS_TIME_RANGE: (Duration, Duration) = (Duration::from_millis(250), Duration::from_secs(4));

/// How far a running job is, reported after every tile.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Progress {
    /// Pixel samples the film holds (those of a resumed film included).
    pub samples_done: u64,
    /// Pixel samples the job ends with (at most: adaptive sampling may stop pixels early).
    pub samples_total: u64,
    /// Fewest samples a pixel of the region holds after the last finished pass.
    pub spp_done: u32,
    /// Passes finished.
    pub passes: u32,
    /// Time since [`Job::run`] started.
    pub elapsed: Duration,
}

/// What [`Job::run`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RunStats {
    /// Rays traced (and traversal work, if it was counted).
    pub counters: RayCounters,
    /// Camera samples taken by this run.
    pub samples: u64,
    /// Time spent rendering.
    pub time: Duration,
    /// Whether the run was cancelled before every pixel had its samples.
    pub cancelled: bool,
    /// Passes run.
    pub passes: u32,
    /// Checkpoints written.
    pub checkpoints: u32,
}

impl Job {
    /// The samples the film holds and the most it will hold, over the region.
    fn sample_totals(&self) -> (u64, u64) {
        let done =
            self.film.region_pixels().map(|(x, y)| u64::from(self.film.pixels[self.film.index(x, y)].count)).sum();
        let [_, _, w, h] = self.film.meta.region;
        (done, u64::from(w) * u64::from(h) * u64::from(self.settings.spp))
    }

    /// Renders in progressive passes until every pixel holds
    /// [`RenderSettings::spp`](pathtracer_render::RenderSettings::spp) samples or adaptive sampling stopped it, or until
    /// `cancel` is set (then the tiles in flight finish their pass, within a fraction of a
    /// second, and the film keeps every sample taken). `progress` is called after every tile.
    /// With [`JobDesc::checkpoint`](crate::JobDesc::checkpoint), the output is written (with
    /// its film state, atomically) whenever that much time has passed since the last write.
    ///
    /// # Errors
    /// Only from writing a checkpoint.
    pub fn run(
        &mut self,
        progress: &(dyn Fn(&Progress) + Sync),
        cancel: &AtomicBool,
    ) -> Result<RunStats, PipelineError> {
        let start = Instant::now();
        let mut stats = RunStats {
            counters: RayCounters { count_traversal: self.settings.count_traversal, ..Default::default() },
            ..Default::default()
        };
        let spp = self.settings.spp;
        let (mut done, total) = self.sample_totals();
        let mut level = self.film.count_range().0.min(spp);
        let mut increment = 1u32;
        let mut last_checkpoint = Instant::now();
        let [_, _, rw, rh] = self.film.meta.region;
        let tiles = rw.div_ceil(pathtracer_render::TILE_SIZE) * rh.div_ceil(pathtracer_render::TILE_SIZE);
        let pass_target = (TILE_PASS_TARGET.as_secs_f64() * f64::from(tiles) / self.threads as f64)
            .clamp(PASS_TIME_RANGE.0.as_secs_f64(), PASS_TIME_RANGE.1.as_secs_f64());
        while level < spp {
            if cancel.load(Ordering::Relaxed) {
                stats.cancelled = true;
                break;
            }
            let target = level.saturating_add(increment).min(spp);
            let pass_start = Instant::now();
            let base = done;
            let passes = stats.passes;
            let report = |n: u64| {
                progress(&Progress {
                    samples_done: base + n,
                    samples_total: total,
                    spp_done: level,
                    passes,
                    elapsed: start.elapsed(),
                });
            };
            let pass = self.pool.install(|| {
                render_pass(&self.scene, &self.camera, &self.settings, &mut self.film, target, &report, cancel)
            });
            stats.counters.merge(&pass.counters);
            stats.samples += pass.samples;
            done += pass.samples;
            if pass.cancelled {
                stats.cancelled = true;
                break;
            }
            stats.passes += 1;
            let advanced = target - level;
            level = target;
            progress(&Progress {
                samples_done: done,
                samples_total: total,
                spp_done: level,
                passes: stats.passes,
                elapsed: start.elapsed(),
            });
            // Size the next pass to take about `pass_target`: double the increment while
            // passes are short, shrink it when one was long.
            let per_level = pass_start.elapsed().as_secs_f64().max(1e-6) / f64::from(advanced.max(1));
            let fit = (pass_target / per_level).floor().max(1.0);
            increment = (f64::from(increment) * 2.0).min(fit).min(f64::from(u32::MAX)) as u32;
            if let Some(every) = self.desc.checkpoint
                && last_checkpoint.elapsed() >= every
                && level < spp
            {
                self.write_state()?;
                stats.checkpoints += 1;
                last_checkpoint = Instant::now();
            }
        }
        stats.time = start.elapsed();
        Ok(stats)
    }
}
