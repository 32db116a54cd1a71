//! Preparing a job: load, validate and build everything a render needs.
use crate::error::{PipelineError, Setting};
use crate::job::{DEFAULT_LIGHT_SAMPLES, DEFAULT_MAX_DEPTH, DEFAULT_RESOLUTION, DEFAULT_SPP, JobDesc, MAX_PIXELS};
use pathtracer_film::{Denoiser, FilmState, OutputFormat, job_differences};
use pathtracer_render::{Camera, RenderScene, RenderSettings, SamplerKind};
use pathtracer_scene::CameraRule;
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Counts of what the prepared scene holds, for a summary.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SceneCounts {
    /// Triangles.
    pub triangles: usize,
    /// Analytic spheres.
    pub spheres: usize,
    /// Lights, the environment map included (emissive geometry is not counted).
    pub lights: usize,
}

/// A prepared render job: the scene built, the camera placed, the settings resolved and
/// checked, the film (new, or read back to be resumed). [`Job::run`] renders it,
/// [`Job::write`] writes it.
pub struct Job {
    /// The description it was prepared from.
    pub desc: JobDesc,
    /// The scene with its acceleration structure and lights.
    pub scene: RenderScene,
    /// The camera.
    pub camera: Camera,
    /// The settings the renderer gets (`spp` is the total each pixel holds at the end).
    pub settings: RenderSettings,
    /// The accumulated samples.
    pub film: FilmState,
    /// The image file.
    pub output: PathBuf,
    /// The sample-rate map's file, with adaptive sampling.
    pub rate_map: Option<PathBuf>,
    /// What the scene holds.
    pub counts: SceneCounts,
    /// Time to load the scene (and the environment map).
    pub load_time: Duration,
    /// Time to build the BVH and light structures.
    pub build_time: Duration,
    /// Non-fatal problems, each once (the scene's, then the job's).
    pub warnings: Vec<String>,
    /// The denoiser that will run (OIDN asked for but missing may have become à-trous).
    pub denoiser: Option<Denoiser>,
    pub(crate) pool: rayon::ThreadPool,
    pub(crate) threads: usize,
}

fn invalid(setting: Setting, value: impl std::fmt::Display, reason: impl Into<String>) -> PipelineError {
    PipelineError::InvalidSetting { setting, value: value.to_string(), reason: reason.into() }
}

/// CS184's name for the sample-rate map: the output's name minus its extension, plus `_rate.png`.
fn rate_map_path(output: &Path) -> PathBuf {
    let stem = output.file_stem().map_or_else(|| "render".into(), |s| s.to_string_lossy().into_owned());
    output.with_file_name(format!("{stem}_rate.png"))
}

fn check_size(w: u32, h: u32) -> bool {
    w > 0 && h > 0 && u64::from(w) * u64::from(h) <= MAX_PIXELS
}

/// SHA-256 over the bytes of every file the scene was read from and of the environment map,
/// each preceded by its length.
fn content_hash(files: &[PathBuf], envmap: Option<&Path>) -> Result<String, PipelineError> {
    let mut h = Sha256::new();
    for f in files.iter().map(PathBuf::as_path).chain(envmap) {
        let bytes =
            std::fs::read(f).map_err(|source| pathtracer_scene::LoadError::Io { path: f.to_path_buf(), source })?;
        h.update((bytes.len() as u64).to_le_bytes());
        h.update(&bytes);
    }
    Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

impl JobDesc {
    /// Checks the settings that need no scene: counts, sizes, intervals, the post-processing
    /// numbers. [`Job::prepare`] calls it first; a front end may call it before anything else.
    ///
    /// # Errors
    /// [`PipelineError::InvalidSetting`] naming the setting, its value and what it must be.
    pub fn validate(&self) -> Result<(), PipelineError> {
        if let Some(spp) = self.spp
            && spp == 0
        {
            return Err(invalid(Setting::Spp, 0, "at least one sample per pixel is needed"));
        }
        if let Some([w, h]) = self.resolution
            && !check_size(w, h)
        {
            return Err(invalid(
                Setting::Resolution,
                format!("{w} {h}"),
                format!("the image must have between 1 and {MAX_PIXELS} pixels"),
            ));
        }
        if let Some(a) = self.adaptive
            && (a.batch == 0 || a.tolerance.is_nan() || a.tolerance < 0.0)
        {
            return Err(invalid(
                Setting::Adaptive,
                format!("{} {}", a.batch, a.tolerance),
                "the batch must be a whole number ≥ 1 and the tolerance ≥ 0",
            ));
        }
        if !self.output.post.exposure_ev.is_finite() {
            return Err(invalid(Setting::Exposure, self.output.post.exposure_ev, "must be a finite number of stops"));
        }
        if let Some(c) = self.checkpoint
            && c.is_zero()
        {
            return Err(invalid(Setting::Checkpoint, 0, "the interval must be positive"));
        }
        if self.threads == Some(0) {
            return Err(invalid(Setting::Threads, 0, "at least one thread is needed"));
        }
        if let Some([_, _, dx, dy]) = self.cell
            && (dx == 0 || dy == 0)
        {
            return Err(invalid(
                Setting::Cell,
                format!("{:?}", self.cell.unwrap_or_default()),
                "the cell must be non-empty",
            ));
        }
        Ok(())
    }
}

impl Job {
    /// Loads, validates and builds what `desc` describes. Nothing is rendered; the output
    /// file is checked to be writable (and left as it was).
    ///
    /// # Errors
    /// Any [`PipelineError`]: bad settings, a scene that does not load, an unwritable output,
    /// a film to resume that belongs to another job.
    pub fn prepare(desc: JobDesc) -> Result<Job, PipelineError> {
        desc.validate()?;
        let output = desc.output.path.clone().unwrap_or_else(|| {
            let stem = desc.scene.file_stem().map_or_else(|| "render".into(), |s| s.to_string_lossy().into_owned());
            PathBuf::from(format!("{stem}.png"))
        });
        let format = pathtracer_film::check_writable(&output)?;
        let threads = desc.threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| PipelineError::Threads(e.to_string()))?;

        let t0 = Instant::now();
        let mut scene = pathtracer_scene::load(&desc.scene)?;
        let mut warnings = std::mem::take(&mut scene.warnings);
        if let Some(e) = &desc.envmap {
            let map = pathtracer_scene::envmap::load(e)?;
            if map.fixed_texels > 0 {
                warnings.push(format!(
                    "{}: {} texels were negative, infinite or NaN and are read as 0",
                    e.display(),
                    map.fixed_texels
                ));
            }
            scene.environment = Some(map);
        }
        if scene.camera.is_none() && desc.camera_file.is_none() {
            warnings.push(format!(
                "{}: the scene has no camera; viewing it from +z, framing its bounding box",
                desc.scene.display()
            ));
        }
        let load_time = t0.elapsed();
        let hints = scene.render_settings.unwrap_or_default();
        let spp = desc.spp.or(hints.spp).unwrap_or(DEFAULT_SPP);
        let max_depth = desc.max_depth.or(hints.max_depth).unwrap_or(DEFAULT_MAX_DEPTH);
        let light_samples = desc.light_samples.or(hints.light_samples).unwrap_or(DEFAULT_LIGHT_SAMPLES);
        let seed = desc.seed.or(hints.seed).unwrap_or(0);
        let [width, height] = desc.resolution.or(hints.resolution).unwrap_or(DEFAULT_RESOLUTION);
        if !check_size(width, height) || spp == 0 {
            return Err(PipelineError::BadHints {
                path: desc.scene.clone(),
                what: "an empty or too large image".into(),
            });
        }
        if let Some(k) = match desc.bounces {
            pathtracer_render::BounceFilter::Only(k) | pathtracer_render::BounceFilter::UpTo(k) => Some(k),
            pathtracer_render::BounceFilter::All => None,
        } && k > max_depth
        {
            return Err(invalid(Setting::Bounce, k, format!("deeper than the maximum depth {max_depth}")));
        }
        if let Some(l) = desc.clamp
            && !(l > 0.0 && l.is_finite())
        {
            return Err(invalid(Setting::Clamp, l, "the bound must be positive and finite"));
        }
        let exr = format == OutputFormat::Exr;
        if desc.bounce_layers && !exr {
            return Err(invalid(Setting::BounceLayers, "on", "needs an .exr output"));
        }
        if desc.aovs && !exr {
            return Err(invalid(Setting::Aovs, "on", "needs an .exr output"));
        }
        if desc.sample_offset.checked_add(spp).is_none() {
            return Err(invalid(Setting::SampleOffset, desc.sample_offset, "the sample indices must stay below 2^32"));
        }
        let rate_map = desc.adaptive.map(|_| rate_map_path(&output));
        if let Some(p) = &rate_map {
            pathtracer_film::check_writable(p)?;
        }
        let (denoiser, warning) = crate::output::resolve_denoiser(&desc.output)?;
        warnings.extend(warning);
        let counts = SceneCounts {
            triangles: scene.triangle_count(),
            spheres: scene.spheres.len(),
            lights: scene.lights.len() + usize::from(scene.environment.is_some()),
        };
        let scene_hash = content_hash(&scene.files, desc.envmap.as_deref())?;
        let camera_desc = scene.camera;
        let camera_rule = scene.camera_rule;

        let t1 = Instant::now();
        let render_scene = pool.install(|| RenderScene::with_env_sampling(scene, &desc.bvh, desc.env_sampling));
        let build_time = t1.elapsed();

        let mut camera = match &desc.camera_file {
            Some(f) => {
                let err = |message: String| PipelineError::CameraFile { path: f.clone(), message };
                let text = std::fs::read_to_string(f).map_err(|e| err(format!("cannot read the camera file: {e}")))?;
                Camera::from_cs184_settings(&text, width, height).map_err(err)?
            }
            None => {
                let bounds = render_scene.camera_bounds();
                let mut c = match (&camera_desc, camera_rule) {
                    (Some(d), CameraRule::AsPlaced) => Camera::from_desc(d, bounds, width, height),
                    (d, _) => Camera::cs184(d.as_ref(), bounds, width, height),
                };
                c.lens.focal_distance = c.target_distance();
                c
            }
        };
        if let Some(r) = desc.lens_radius {
            if !(r >= 0.0 && r.is_finite()) {
                return Err(invalid(Setting::LensRadius, r, "the lens radius must be ≥ 0"));
            }
            camera.lens.radius = r;
        }
        if let Some(d) = desc.focal_distance {
            if !(d > 0.0 && d.is_finite()) {
                return Err(invalid(Setting::FocalDistance, d, "the focal distance must be positive"));
            }
            camera.lens.focal_distance = d;
        }
        camera.lens.aperture = desc.aperture;
        if let Some(out) = &desc.output.camera_out {
            let (znear, zfar) = camera_desc.map_or((0.01, 1e6), |d| (d.znear, d.zfar));
            std::fs::write(out, camera.to_cs184_settings(znear, zfar))
                .map_err(|source| PipelineError::Io { path: out.clone(), source })?;
        }
        if let Some([x, y, dx, dy]) = desc.cell
            && (dx == 0 || dy == 0 || x.saturating_add(dx) > width || y.saturating_add(dy) > height)
        {
            return Err(invalid(
                Setting::Cell,
                format!("{x} {y} {dx} {dy}"),
                format!("the cell must be non-empty and inside the {width}×{height} image"),
            ));
        }
        // The samplers whose pattern depends on the job's total keep the resumed film's.
        let resumed = desc.resume.as_deref().map(FilmState::read_exr).transpose()?;
        let sample_count = desc
            .sample_count
            .or_else(|| resumed.as_ref().and_then(|f| f.meta.job.get("sample_count")).and_then(|v| v.parse().ok()));
        let sampler = desc.sampler.unwrap_or_else(|| SamplerKind::default_for(desc.adaptive.is_some()));
        let sample_count = sampler.uses_sample_count().then(|| sample_count.unwrap_or(spp));
        let settings = RenderSettings {
            spp,
            sampler,
            sample_count,
            light_samples,
            max_depth,
            seed,
            integrator: desc.integrator,
            direct: desc.direct,
            rr_depth: desc.rr_depth,
            bounces: desc.bounces,
            bxdf_options: desc.bxdf_options,
            bounce_layers: desc.bounce_layers,
            adaptive: desc.adaptive,
            count_traversal: desc.count_traversal,
            aovs: desc.aovs || desc.output.denoise.is_some(),
            region: desc.cell,
            clamp: desc.clamp,
        };
        let mut film = pathtracer_render::new_film(&camera, &settings);
        film.meta.job = job_key(&settings, &camera, &desc);
        film.meta.scene_hash = scene_hash;
        match (resumed, &desc.resume) {
            (Some(stored), Some(path)) => film = resume_film(path, stored, film, spp)?,
            _ => film.open_range(desc.sample_offset, desc.sample_offset + spp),
        }
        Ok(Job {
            desc,
            scene: render_scene,
            camera,
            settings,
            film,
            output,
            rate_map,
            counts,
            load_time,
            build_time,
            warnings,
            denoiser,
            pool,
            threads,
        })
    }

    /// Render threads.
    #[must_use]
    pub fn threads(&self) -> usize {
        self.threads
    }
}

/// The settings that change the estimate, by name: what a film's [`FilmMeta::job`] holds
/// (`pathtracer_film::FilmMeta`). The sample count and the first sample index are not among
/// them (parts of one job differ in those); the BVH, threads and output settings neither.
fn job_key(s: &RenderSettings, camera: &Camera, desc: &JobDesc) -> BTreeMap<String, String> {
    let mut k = BTreeMap::new();
    let mut put = |name: &str, v: String| {
        k.insert(name.to_string(), v);
    };
    put("integrator", format!("{:?}", s.integrator));
    put("sampler", s.sampler.name().to_string());
    if let Some(n) = s.sample_count {
        put("sample_count", n.to_string());
    }
    put("direct", format!("{:?}", s.direct));
    put("max_depth", s.max_depth.to_string());
    put("light_samples", s.light_samples.to_string());
    put("seed", s.seed.to_string());
    put("rr_depth", format!("{:?}", s.rr_depth));
    put("bounces", format!("{:?}", s.bounces));
    put("bxdf", format!("{:?}", s.bxdf_options));
    put("adaptive", format!("{:?}", s.adaptive));
    if let Some(l) = s.clamp {
        put("clamp", l.to_string());
    }
    put("resolution", format!("{} {}", camera.width, camera.height));
    put("cell", format!("{:?}", s.region));
    put("env_sampling", format!("{:?}", desc.env_sampling));
    put("pixel_centre", (s.spp <= 1).to_string());
    put(
        "camera",
        format!(
            "eye {:?} target {:?} basis {:?} hfov {} vfov {} screen {} lens {:?}",
            camera.eye, camera.target, camera.basis, camera.hfov, camera.vfov, camera.screen_dist, camera.lens
        ),
    );
    k
}

/// The film `stored` (read from `path`), checked against the job's fresh `film` (same scene, settings and
/// size), with its last sample range extended so that every pixel ends with `spp` samples.
fn resume_film(path: &Path, stored: FilmState, fresh: FilmState, spp: u32) -> Result<FilmState, PipelineError> {
    let incompatible = |message: String| PipelineError::Incompatible { path: path.to_path_buf(), message };
    let mut film = stored;
    if film.meta.job.contains_key("crop") {
        return Err(incompatible("a cropped film cannot be resumed (render without the crop to resume)".into()));
    }
    if film.meta.scene_hash != fresh.meta.scene_hash {
        return Err(incompatible("the film is of another scene (or the scene's files changed since)".into()));
    }
    let diff = job_differences(&film.meta.job, &fresh.meta.job);
    if !diff.is_empty() {
        return Err(incompatible(format!("the film was rendered with other settings: {diff} (film vs now)")));
    }
    if (film.width(), film.height(), film.meta.region) != (fresh.width(), fresh.height(), fresh.meta.region) {
        return Err(incompatible("the film has another size or cell".into()));
    }
    if film.bounce_layers != fresh.bounce_layers || film.aovs.is_empty() != fresh.aovs.is_empty() {
        return Err(incompatible(
            "the film's layers (bounce layers, AOVs) differ from the job's: ask for the same ones".into(),
        ));
    }
    let (_, most) = film.count_range();
    if spp < most {
        return Err(incompatible(format!(
            "the film already holds {most} samples per pixel; ask for at least that many"
        )));
    }
    let before: u64 =
        film.meta.ranges[..film.meta.ranges.len().saturating_sub(1)].iter().map(|&(a, b)| u64::from(b - a)).sum();
    if let Some(last) = film.meta.ranges.last_mut() {
        last.1 = last.0 + (u64::from(spp) - before.min(u64::from(spp))) as u32;
    } else {
        film.open_range(0, spp);
    }
    Ok(film)
}
