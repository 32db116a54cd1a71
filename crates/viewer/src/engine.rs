//! The viewer's only contact with the renderer: load a scene, render it progressively on a
//! thread of its own, restart on every change, and answer questions about the current image.
//!
//! Everything else in this crate (server, page, camera controls) talks to [`Engine`] alone, so
//! that the body of this module can move to the library's render job without touching them.
//!
//! # Interface
//! - [`Engine::open`] loads the scene ([`SceneSource`]) and starts the render thread, which
//!   calls the `on_frame` callback with a [`Frame`] after every pass.
//! - [`Engine::restart`] cancels the pass under way (it stops at its next 32×32 tile) and
//!   starts over with a new camera and [`Settings`]: first a **preview** (a quarter of the
//!   resolution to begin with, then adapted between 1/2 and 1/16 so that it takes at most
//!   50 ms; one sample per pixel, through the pixel centres) so a camera move answers at once, then
//!   full-resolution passes until `settings.spp` samples per pixel are in.
//! - [`Engine::png_bytes`], [`Engine::exr_bytes`], [`Engine::pixel`] read the full-resolution
//!   accumulation; [`Engine::focus_distance`] and [`Engine::bvh_boxes`] query the geometry.
//!
//! # Passes
//! The full-resolution passes are the library's progressive render
//! ([`pathtracer_render::render_pass`] on one `pathtracer_film::FilmState`): 1, 1, 2, 4, then
//! 8 samples per pixel a pass, every pixel continuing at its own sample index, so after the
//! last pass the image is exactly what `pathtracer -s N` renders with the same settings (the
//! sampler's stratification included), and adaptive sampling (`-a`) stays progressive (each
//! pixel keeps CS184's stopping rule across passes). Only the preview is a render of its own.
//!
//! # Pixel statistics
//! Per pixel the engine keeps, per channel, the sum S = Σ nᵢ mᵢ and the weighted sum of squares
//! Q = Σ nᵢ mᵢ² over passes i with nᵢ samples of mean mᵢ. With N = Σ nᵢ and k passes, the mean
//! is M = S/N and the variance of one sample is estimated by batch means,
//! σ̂² = (Q − N M²)/(k − 1) (unbiased: E[nᵢ (mᵢ − M)²] sums to (k − 1) σ²), so the standard
//! error of the mean is √(σ̂²/N). It needs k ≥ 2. The estimate assumes independent samples
//! (`--sampler independent`); with the stratified samplers (the default `sobol`) the passes are
//! negatively correlated and the true error is smaller, so the figure is an upper bound.
use pathtracer_accel::BuildOptions;
use pathtracer_film::{Image, PostSettings, encode_srgb8};
use pathtracer_math::{Bounds3, Vec2, Vec3};
use pathtracer_render::{
    Adaptive, Aperture, BounceFilter, Camera, DirectStrategy, EnvSampling, EnvironmentLight, IntegratorKind, Light,
    LightDistribution, RayCounters, RenderScene, RenderSettings, render,
};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, RwLock};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Largest image the viewer renders (pixels).
pub const MAX_PIXELS: u64 = 1 << 24;
/// Most samples per pixel one full-resolution pass takes (keeps frames coming and cancelling
/// quick).
pub const MAX_PASS_SPP: u32 = 8;
/// The preview is rendered at 1/f of the resolution, f in this range, adapted so that it takes
/// [`PREVIEW_BUDGET`] or less (f starts at 4).
pub const PREVIEW_FACTORS: (u32, u32) = (2, 16);
/// Longest a preview should take.
pub const PREVIEW_BUDGET: Duration = Duration::from_millis(50);
/// Largest target spp the controls accept.
pub const MAX_SPP: u32 = 1 << 16;
/// Largest max depth the controls accept.
pub const MAX_DEPTH: u32 = 64;
/// The sampler names the renderer offers (`--sampler`).
#[must_use]
pub fn sampler_names() -> Vec<&'static str> {
    pathtracer_render::SamplerKind::ALL.iter().map(|(n, _)| *n).collect()
}

/// Errors of opening a scene.
#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    /// The scene or an environment map could not be loaded.
    #[error(transparent)]
    Load(#[from] pathtracer_scene::LoadError),
    /// The camera file could not be read or parsed.
    #[error("{path}: {message}")]
    Camera {
        /// The camera file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The settings asked for are invalid.
    #[error("{0}")]
    Settings(String),
    /// The render thread could not start.
    #[error("cannot start the render thread: {0}")]
    Thread(String),
}

/// Where the scene comes from and how it is framed (fixed for an engine's life).
#[derive(Clone, Debug)]
pub struct SceneSource {
    /// The scene file.
    pub path: PathBuf,
    /// Environment maps the page may choose from (the command line's `-e` files).
    pub envmaps: Vec<PathBuf>,
    /// Full-resolution image size.
    pub width: u32,
    /// Full-resolution image height.
    pub height: u32,
    /// A CS184 camera-settings file to start from (`-c`).
    pub camera_file: Option<PathBuf>,
    /// BVH build options.
    pub bvh: BuildOptions,
    /// Render threads (`None`: all cores).
    pub threads: Option<usize>,
}

/// What the page shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum View {
    /// The render, post-processed and tone-mapped.
    #[default]
    Image,
    /// First-hit albedo.
    Albedo,
    /// First-hit shading normal, n·0.5 + 0.5.
    Normal,
    /// First-hit distance, near white to far black.
    Depth,
    /// Samples taken / samples asked, CS184's blue–green–red ramp.
    SampleRate,
}

impl View {
    /// Every view with its name.
    pub const ALL: &'static [(&'static str, View)] = &[
        ("image", View::Image),
        ("albedo", View::Albedo),
        ("normal", View::Normal),
        ("depth", View::Depth),
        ("sample_rate", View::SampleRate),
    ];

    fn needs_aovs(self) -> bool {
        matches!(self, View::Albedo | View::Normal | View::Depth)
    }
}

/// Everything about a render the page can change; every change restarts it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Settings {
    /// `path`, `direct` or `normals`.
    pub integrator: String,
    /// Direct-light strategy (`mis`, `lights`, `bsdf`, `hemisphere`).
    pub direct: String,
    /// Target samples per pixel.
    pub spp: u32,
    /// Maximum ray depth (CS184's convention).
    pub max_depth: u32,
    /// Samples per area light.
    pub light_samples: u32,
    /// Sampler name (one of [`sampler_names`]).
    pub sampler: String,
    /// Thin-lens radius (0: pinhole).
    pub lens_radius: f32,
    /// Focal distance along the view axis.
    pub focal_distance: f32,
    /// `circle`, `square` or `polygon:N[:ROTATION]`.
    pub aperture: String,
    /// Index into [`SceneInfo::envmaps`].
    pub envmap: usize,
    /// Exposure, stops.
    pub exposure: f32,
    /// `clamp`, `reinhard` or `aces`.
    pub tonemap: String,
    /// What is shown.
    pub view: View,
    /// Keep only the light of this many bounces (`--only-bounce`).
    pub only_bounce: Option<u32>,
    /// Adaptive sampling `[batch, tolerance]` (`-a`).
    pub adaptive: Option<(u32, f32)>,
    /// Bound on each indirect path-vertex contribution's largest component (`--clamp`).
    pub clamp: Option<f32>,
    /// Base seed of the passes.
    pub seed: u64,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            integrator: "path".into(),
            direct: "mis".into(),
            spp: 64,
            max_depth: 5,
            light_samples: 1,
            // Open-ended progressive passes: the sampler whose every power-of-two run of a
            // pixel's samples is stratified, with no total to lay out for.
            sampler: pathtracer_render::SamplerKind::Sobol.name().into(),
            lens_radius: 0.0,
            focal_distance: 1.0,
            aperture: "circle".into(),
            envmap: 0,
            exposure: 0.0,
            tonemap: "clamp".into(),
            view: View::Image,
            only_bounce: None,
            adaptive: None,
            clamp: None,
            seed: 0,
        }
    }
}

/// Settings checked and turned into the renderer's.
#[derive(Clone, Debug)]
struct Job {
    render: RenderSettings,
    post: PostSettings,
    lens_radius: f32,
    focal_distance: f32,
    aperture: Aperture,
    envmap: usize,
    view: View,
    spp: u32,
}

impl Settings {
    /// Checks the settings against the limits and the scene (`n_envmaps` choices).
    ///
    /// # Errors
    /// A message naming the field and what is wrong.
    pub fn validate(&self, n_envmaps: usize) -> Result<(), String> {
        self.job(n_envmaps).map(|_| ())
    }

    fn job(&self, n_envmaps: usize) -> Result<Job, String> {
        let integrator = IntegratorKind::from_name(&self.integrator)
            .ok_or_else(|| format!("integrator: unknown '{}'", self.integrator))?;
        let direct =
            DirectStrategy::from_name(&self.direct).ok_or_else(|| format!("direct: unknown '{}'", self.direct))?;
        if !(1..=MAX_SPP).contains(&self.spp) {
            return Err(format!("spp: {} is not in 1..={MAX_SPP}", self.spp));
        }
        if self.max_depth > MAX_DEPTH {
            return Err(format!("max_depth: {} is above {MAX_DEPTH}", self.max_depth));
        }
        if !(1..=1024).contains(&self.light_samples) {
            return Err(format!("light_samples: {} is not in 1..=1024", self.light_samples));
        }
        let sampler = pathtracer_render::SamplerKind::from_name(&self.sampler).ok_or_else(|| {
            format!("sampler: unknown '{}' (available: {})", self.sampler, sampler_names().join(", "))
        })?;
        if !(self.lens_radius >= 0.0 && self.lens_radius.is_finite()) {
            return Err("lens_radius: must be ≥ 0".into());
        }
        if !(self.focal_distance > 0.0 && self.focal_distance.is_finite()) {
            return Err("focal_distance: must be positive".into());
        }
        let aperture = Aperture::parse(&self.aperture).map_err(|e| format!("aperture: {e}"))?;
        if self.envmap >= n_envmaps {
            return Err(format!("envmap: {} is not one of the {n_envmaps} choices", self.envmap));
        }
        if !(self.exposure.is_finite() && self.exposure.abs() <= 20.0) {
            return Err("exposure: must be within ±20 stops".into());
        }
        let tonemap = pathtracer_film::parse_tonemap(&self.tonemap)?;
        if let Some(k) = self.only_bounce
            && k > self.max_depth
        {
            return Err(format!("only_bounce: {k} is deeper than max_depth {}", self.max_depth));
        }
        let adaptive = match self.adaptive {
            Some((batch, tol)) => {
                if batch == 0 || !(tol >= 0.0 && tol.is_finite()) {
                    return Err("adaptive: the batch must be ≥ 1 and the tolerance ≥ 0".into());
                }
                Some(Adaptive { batch, tolerance: tol })
            }
            None => None,
        };
        if let Some(l) = self.clamp
            && !(l > 0.0 && l.is_finite())
        {
            return Err(format!("clamp: {l} is not a positive bound"));
        }
        let render = RenderSettings {
            spp: 1,
            light_samples: self.light_samples,
            max_depth: self.max_depth,
            seed: self.seed,
            sampler,
            integrator,
            direct,
            bounces: self.only_bounce.map_or(BounceFilter::All, BounceFilter::Only),
            adaptive,
            aovs: self.view.needs_aovs(),
            clamp: self.clamp,
            ..RenderSettings::default()
        };
        let post = PostSettings { exposure_ev: self.exposure, tonemap, ..PostSettings::default() };
        Ok(Job {
            render,
            post,
            lens_radius: self.lens_radius,
            focal_distance: self.focal_distance,
            aperture,
            envmap: self.envmap,
            view: self.view,
            spp: self.spp,
        })
    }
}

/// One displayable image, sent after every pass.
#[derive(Clone, Debug, Serialize)]
pub struct Frame {
    /// Which restart this frame belongs to (frames of older ones are never sent after a newer).
    pub generation: u64,
    /// Width of `rgba8`.
    pub width: u32,
    /// Height of `rgba8`.
    pub height: u32,
    /// Whether this is the low-resolution preview.
    pub preview: bool,
    /// Samples per pixel so far (full-resolution passes only; the preview counts 0).
    pub spp_done: u32,
    /// Target samples per pixel.
    pub spp_target: u32,
    /// Rays per second of the last pass.
    pub rays_per_s: f64,
    /// Estimated seconds until the target is reached.
    pub eta_s: f64,
    /// Seconds since the restart.
    pub elapsed_s: f64,
    /// Whether the target is reached.
    pub done: bool,
    /// 8-bit RGBA, row-major from the top (α = 255).
    #[serde(skip)]
    pub rgba8: Vec<u8>,
}

/// Statistics of one pixel of the full-resolution accumulation.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PixelStats {
    /// Pixel x.
    pub x: u32,
    /// Pixel y.
    pub y: u32,
    /// Samples taken.
    pub samples: u32,
    /// Passes those came in.
    pub passes: u32,
    /// Mean radiance (linear RGB).
    pub mean: [f32; 3],
    /// Standard error of the mean per channel (`None` with fewer than two passes).
    pub std_error: Option<[f32; 3]>,
}

/// What the page needs to know about the scene.
#[derive(Clone, Debug, Serialize)]
pub struct SceneInfo {
    /// The scene file's name (no folders).
    pub name: String,
    /// Triangles.
    pub triangles: usize,
    /// Spheres.
    pub spheres: usize,
    /// Lights the renderer samples.
    pub lights: usize,
    /// Environment choices: index 0 is what the scene file brought (or none), then the files.
    pub envmaps: Vec<String>,
    /// Primitives in the BVH.
    pub bvh_prims: usize,
    /// Nodes (interior and leaves) of the BVH.
    pub bvh_nodes: usize,
    /// Depth of the deepest BVH node.
    pub bvh_depth: usize,
    /// Full-resolution size.
    pub width: u32,
    /// Full-resolution height.
    pub height: u32,
    /// Clipping planes for the camera file.
    pub znear: f64,
    /// Far clipping plane.
    pub zfar: f64,
}

/// The full-resolution accumulation of the current restart.
#[derive(Clone, Debug, Default)]
struct Accum {
    width: u32,
    height: u32,
    sum: Vec<Vec3>,
    sum_sq: Vec<Vec3>,
    samples: Vec<u32>,
    passes: Vec<u32>,
    albedo: Vec<Vec3>,
    normal: Vec<Vec3>,
    depth: Vec<f32>,
    depth_w: Vec<u32>,
    post: PostSettings,
    view: View,
    spp_asked: u32,
}

impl Accum {
    fn new(width: u32, height: u32, post: PostSettings, view: View) -> Self {
        let n = width as usize * height as usize;
        Self {
            width,
            height,
            sum: vec![Vec3::ZERO; n],
            sum_sq: vec![Vec3::ZERO; n],
            samples: vec![0; n],
            passes: vec![0; n],
            albedo: if view.needs_aovs() { vec![Vec3::ZERO; n] } else { Vec::new() },
            normal: if view.needs_aovs() { vec![Vec3::ZERO; n] } else { Vec::new() },
            depth: if view.needs_aovs() { vec![0.0; n] } else { Vec::new() },
            depth_w: if view.needs_aovs() { vec![0; n] } else { Vec::new() },
            post,
            view,
            spp_asked: 0,
        }
    }

    /// Adds one render's output.
    fn add(&mut self, out: &pathtracer_render::RenderOutput, spp_asked: u32) {
        let mean = out.film.to_image();
        for i in 0..self.sum.len() {
            let n = out.sample_counts[i];
            if n == 0 {
                continue;
            }
            let m = mean.pixels[i];
            self.sum[i] += n as f32 * m;
            self.sum_sq[i] += n as f32 * m * m;
            self.samples[i] += n;
            self.passes[i] += 1;
        }
        if let Some(a) = &out.aovs {
            for i in 0..self.albedo.len() {
                let n = out.sample_counts[i] as f32;
                self.albedo[i] += n * a.albedo[i];
                self.normal[i] += n * a.normal[i];
                if a.depth[i].is_finite() {
                    self.depth[i] += n * a.depth[i];
                    self.depth_w[i] += out.sample_counts[i];
                }
            }
        }
        self.spp_asked += spp_asked;
    }

    /// Adds what one progressive pass added to `film` (its pixels and AOV sums before the pass
    /// are `before` and `aovs_before`).
    fn add_pass(
        &mut self,
        film: &pathtracer_film::FilmState,
        before: &[pathtracer_film::PixelState],
        aovs_before: &[pathtracer_film::AovPixel],
        spp_asked: u32,
    ) {
        for (i, (now, was)) in film.pixels.iter().zip(before).enumerate() {
            let n = now.count - was.count;
            if n == 0 {
                continue;
            }
            let m = ((now.sum - was.sum) / f64::from(n)).as_vec3();
            self.sum[i] += n as f32 * m;
            self.sum_sq[i] += n as f32 * m * m;
            self.samples[i] += n;
            self.passes[i] += 1;
            if let (Some(a), Some(b)) = (film.aovs.get(i), aovs_before.get(i))
                && i < self.albedo.len()
            {
                self.albedo[i] += (a.albedo - b.albedo).as_vec3();
                self.normal[i] += (a.normal - b.normal).as_vec3();
                if a.hits > b.hits {
                    self.depth[i] += (a.depth - b.depth) as f32;
                    self.depth_w[i] += a.hits - b.hits;
                }
            }
        }
        self.spp_asked = spp_asked;
    }

    fn mean(&self) -> Image {
        let pixels = self.sum.iter().zip(&self.samples).map(|(&s, &n)| if n > 0 { s / n as f32 } else { s }).collect();
        Image { width: self.width, height: self.height, pixels }
    }

    /// The image of `self.view`, 8-bit RGBA.
    fn rgba8(&self) -> Vec<u8> {
        let n = self.sum.len();
        let mut out = Vec::with_capacity(4 * n);
        let mut push = |c: [u8; 3]| out.extend_from_slice(&[c[0], c[1], c[2], 255]);
        let weight = |i: usize| self.samples[i].max(1) as f32;
        match self.view {
            View::Image => {
                let img = pathtracer_film::apply(&self.mean(), &self.post);
                img.pixels.iter().for_each(|p| push(p.to_array().map(encode_srgb8)));
            }
            View::Albedo if !self.albedo.is_empty() => {
                (0..n).for_each(|i| push((self.albedo[i] / weight(i)).to_array().map(encode_srgb8)));
            }
            View::Normal if !self.normal.is_empty() => (0..n).for_each(|i| {
                let v = self.normal[i].normalize_or_zero();
                let c = if v == Vec3::ZERO { Vec3::ZERO } else { 0.5 * v + Vec3::splat(0.5) };
                push(c.to_array().map(|x| (x.clamp(0.0, 1.0) * 255.0 + 0.5) as u8));
            }),
            View::Depth if !self.depth.is_empty() => {
                let d: Vec<f32> = (0..n)
                    .map(|i| if self.depth_w[i] > 0 { self.depth[i] / self.depth_w[i] as f32 } else { f32::INFINITY })
                    .collect();
                let (lo, hi) = d
                    .iter()
                    .filter(|v| v.is_finite())
                    .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
                let span = (hi - lo).max(1e-6);
                d.iter().for_each(|&v| {
                    let g = if v.is_finite() { (255.0 * (1.0 - 0.8 * (v - lo) / span)) as u8 } else { 0 };
                    push([g; 3]);
                });
            }
            View::SampleRate => {
                let max = self.spp_asked.max(1) as f32;
                self.samples.iter().for_each(|&s| push(pathtracer_film::rate_colour(s as f32 / max)));
            }
            _ => (0..n).for_each(|_| push([0; 3])),
        }
        out
    }

    fn pixel(&self, x: u32, y: u32) -> Option<PixelStats> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let i = y as usize * self.width as usize + x as usize;
        let (n, k) = (self.samples[i], self.passes[i]);
        let nf = n.max(1) as f32;
        let mean = self.sum[i] / nf;
        let std_error = (k >= 2).then(|| {
            let var = ((self.sum_sq[i] - nf * mean * mean) / (k - 1) as f32).max(Vec3::ZERO);
            (var / nf).to_array().map(f32::sqrt)
        });
        Some(PixelStats { x, y, samples: n, passes: k, mean: mean.to_array(), std_error })
    }
}

/// What the render thread is asked to do.
struct Request {
    generation: u64,
    camera: Camera,
    job: Job,
    quit: bool,
}

struct Shared {
    scene: RwLock<RenderScene>,
    /// Environment choices (index 0: the scene's own, possibly none).
    envs: Vec<Option<Arc<EnvironmentLight>>>,
    request: Mutex<Request>,
    wake: Condvar,
    cancel: AtomicBool,
    accum: Mutex<Arc<Accum>>,
    /// The preview's downscaling factor.
    preview_factor: std::sync::atomic::AtomicU32,
    on_frame: Box<dyn Fn(Frame) + Send + Sync>,
}

/// A scene being rendered progressively on a thread of its own (see the module docs).
pub struct Engine {
    shared: Arc<Shared>,
    worker: Option<JoinHandle<()>>,
    info: SceneInfo,
    camera: Camera,
}

impl Engine {
    /// Loads the scene, builds its BVH, places the camera as `pathtracer` does (CS184's rule for
    /// `.dae`, the file's own camera otherwise, or `source.camera_file`), and starts the render
    /// thread with `settings` (whose lens fields are replaced by the camera file's when one is
    /// given; a focal distance ≤ 0 means the distance to the camera's target). Frames go to `on_frame`, called on the render thread.
    ///
    /// Returns the engine and the settings it started with.
    ///
    /// # Errors
    /// A load error naming the file, or invalid settings.
    pub fn open(
        source: &SceneSource,
        mut settings: Settings,
        on_frame: impl Fn(Frame) + Send + Sync + 'static,
    ) -> Result<(Self, Settings), EngineError> {
        let (w, h) = (source.width, source.height);
        if w == 0 || h == 0 || u64::from(w) * u64::from(h) > MAX_PIXELS {
            return Err(EngineError::Settings(format!("-r {w} {h}: the image must have 1 to {MAX_PIXELS} pixels")));
        }
        let pool = match source.threads {
            Some(n) => Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(n.max(1))
                    .build()
                    .map_err(|e| EngineError::Thread(e.to_string()))?,
            ),
            None => None,
        };
        let scene = pathtracer_scene::load(&source.path)?;
        for warning in &scene.warnings {
            eprintln!("warning: {warning}");
        }
        let maps = source
            .envmaps
            .iter()
            .map(|p| {
                let map = pathtracer_scene::envmap::load(p)?;
                if map.fixed_texels > 0 {
                    eprintln!(
                        "warning: {}: {} texels were negative or not finite; read as 0",
                        p.display(),
                        map.fixed_texels
                    );
                }
                Ok(map)
            })
            .collect::<Result<Vec<_>, pathtracer_scene::LoadError>>()?;
        let had_env = scene.environment.is_some();
        let (triangles, spheres) = (scene.triangle_count(), scene.spheres.len());
        let desc = scene.camera;
        let bvh_options = source.bvh;
        let build = move || RenderScene::with_env_sampling(scene, &bvh_options, EnvSampling::Importance);
        let mut rs = match &pool {
            Some(p) => p.install(build),
            None => build(),
        };
        let radius = 0.5 * rs.camera_bounds().extent().length();
        let radius = if radius.is_finite() && radius > 0.0 { radius } else { 1.0 };
        let mut envs: Vec<Option<Arc<EnvironmentLight>>> = vec![match rs.lights.last() {
            Some(Light::Environment(e)) => Some(e.clone()),
            _ => None,
        }];
        let mut names = vec![if had_env { "scene".to_string() } else { "none".to_string() }];
        for (map, p) in maps.into_iter().zip(&source.envmaps) {
            envs.push(Some(Arc::new(EnvironmentLight::new(map, EnvSampling::Importance, radius))));
            names.push(p.file_name().map_or_else(|| p.display().to_string(), |n| n.to_string_lossy().into_owned()));
        }
        let camera = match &source.camera_file {
            Some(f) => {
                let text = std::fs::read_to_string(f)
                    .map_err(|e| EngineError::Camera { path: f.clone(), message: format!("cannot read: {e}") })?;
                let c = Camera::from_cs184_settings(&text, w, h)
                    .map_err(|message| EngineError::Camera { path: f.clone(), message })?;
                settings.lens_radius = c.lens.radius;
                settings.focal_distance = c.lens.focal_distance;
                c
            }
            None => {
                let collada = source.path.extension().is_some_and(|e| e.eq_ignore_ascii_case("dae"));
                match (&desc, collada) {
                    (Some(d), false) => Camera::from_desc(d, rs.camera_bounds(), w, h),
                    _ => Camera::cs184(desc.as_ref(), rs.camera_bounds(), w, h),
                }
            }
        };
        if source.camera_file.is_none() && settings.focal_distance <= 0.0 {
            settings.focal_distance = camera.target_distance().max(1e-3);
        }
        let job = settings.job(envs.len()).map_err(EngineError::Settings)?;
        set_environment(&mut rs, envs[job.envmap].clone());
        let stats = rs.geometry.bvh().stats();
        let info = SceneInfo {
            name: source.path.file_name().map_or_else(String::new, |n| n.to_string_lossy().into_owned()),
            triangles,
            spheres,
            lights: rs.lights.len(),
            envmaps: names,
            bvh_prims: stats.prims,
            bvh_nodes: stats.nodes,
            bvh_depth: rs.geometry.bvh().depth(),
            width: w,
            height: h,
            znear: desc.map_or(0.01, |d| d.znear),
            zfar: desc.map_or(1e6, |d| d.zfar),
        };
        let shared = Arc::new(Shared {
            scene: RwLock::new(rs),
            envs,
            request: Mutex::new(Request { generation: 1, camera: camera.clone(), job, quit: false }),
            wake: Condvar::new(),
            cancel: AtomicBool::new(false),
            accum: Mutex::new(Arc::new(Accum::default())),
            preview_factor: std::sync::atomic::AtomicU32::new(4),
            on_frame: Box::new(on_frame),
        });
        let worker = {
            let shared = shared.clone();
            std::thread::Builder::new()
                .name("viewer-render".into())
                .spawn(move || match pool {
                    Some(p) => p.install(|| render_loop(&shared)),
                    None => render_loop(&shared),
                })
                .map_err(|e| EngineError::Thread(e.to_string()))?
        };
        Ok((Self { shared, worker: Some(worker), info, camera }, settings))
    }

    /// The scene's counts and the choices it offers.
    #[must_use]
    pub fn info(&self) -> &SceneInfo {
        &self.info
    }

    /// The camera the scene (or the camera file) gives, at full resolution, pinhole.
    #[must_use]
    pub fn initial_camera(&self) -> &Camera {
        &self.camera
    }

    /// Stops the pass under way and starts over with `camera` (its lens is replaced by the
    /// settings' lens) and `settings`. Returns the new generation number.
    ///
    /// # Errors
    /// Invalid settings (nothing changes then).
    pub fn restart(&self, camera: &Camera, settings: &Settings) -> Result<u64, String> {
        let job = settings.job(self.shared.envs.len())?;
        let mut r = self.shared.request.lock().expect("request lock");
        r.generation += 1;
        r.camera = camera.clone();
        r.job = job;
        self.shared.cancel.store(true, Ordering::SeqCst);
        self.shared.wake.notify_all();
        Ok(r.generation)
    }

    /// Stops the pass under way; the render resumes on the next [`Engine::restart`].
    pub fn cancel(&self) {
        let mut r = self.shared.request.lock().expect("request lock");
        r.job.spp = 0;
        r.generation += 1;
        self.shared.cancel.store(true, Ordering::SeqCst);
        self.shared.wake.notify_all();
    }

    /// The full-resolution image so far as an sRGB PNG (post-processed as shown in the image
    /// view; the other views as shown).
    #[must_use]
    pub fn png_bytes(&self) -> Vec<u8> {
        let a = self.accum();
        let rgba = if a.sum.is_empty() { Vec::new() } else { a.rgba8() };
        let rgb: Vec<u8> = rgba.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect();
        let mut out = Vec::new();
        let enc = image::codecs::png::PngEncoder::new(&mut out);
        let _ = image::ImageEncoder::write_image(enc, &rgb, a.width, a.height, image::ExtendedColorType::Rgb8);
        out
    }

    /// The full-resolution mean radiance so far as a linear 32-bit float OpenEXR file.
    ///
    /// # Errors
    /// If the temporary file cannot be written or read.
    pub fn exr_bytes(&self) -> Result<Vec<u8>, String> {
        let a = self.accum();
        let path =
            std::env::temp_dir().join(format!("pathtracer-viewer-{}-{:?}.exr", std::process::id(), Instant::now()));
        pathtracer_film::write_image(&a.mean(), &path).map_err(|e| e.to_string())?;
        let bytes = std::fs::read(&path).map_err(|e| e.to_string());
        let _ = std::fs::remove_file(&path);
        bytes
    }

    /// Sample count, mean and standard error of pixel (x, y) of the full-resolution image.
    #[must_use]
    pub fn pixel(&self, x: u32, y: u32) -> Option<PixelStats> {
        self.accum().pixel(x, y)
    }

    /// Distance along the view axis of `camera` to the surface seen through pixel (x, y) (the
    /// thin lens's focal distance that puts it in focus), or `None` where the ray escapes.
    #[must_use]
    pub fn focus_distance(&self, camera: &Camera, x: f32, y: f32) -> Option<f32> {
        let scene = self.shared.scene.read().expect("scene lock");
        let ray = camera.generate_ray(Vec2::new(x, y));
        let si = scene.geometry.intersect(&scene.scene, &ray, &mut RayCounters::default())?;
        Some(si.t * ray.d.dot(-camera.basis[2]))
    }

    /// The BVH's node boxes at `depth` with the primitives below each.
    #[must_use]
    pub fn bvh_boxes(&self, depth: usize) -> Vec<(Bounds3, u32)> {
        self.shared.scene.read().expect("scene lock").geometry.bvh().boxes_at_depth(depth)
    }

    fn accum(&self) -> Arc<Accum> {
        self.shared.accum.lock().expect("accum lock").clone()
    }
}

impl Drop for Engine {
    /// Stops the render thread and waits for it.
    fn drop(&mut self) {
        {
            let mut r = self.shared.request.lock().expect("request lock");
            r.quit = true;
            self.shared.cancel.store(true, Ordering::SeqCst);
            self.shared.wake.notify_all();
        }
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
    }
}

/// Replaces the environment light of `scene` (always the last light) by `env`.
fn set_environment(scene: &mut RenderScene, env: Option<Arc<EnvironmentLight>>) {
    if matches!(scene.lights.last(), Some(Light::Environment(_))) {
        scene.lights.pop();
    }
    if let Some(e) = env {
        scene.lights.push(Light::Environment(e));
    }
    scene.infinite_lights = scene.lights.iter().enumerate().filter(|(_, l)| l.is_infinite()).map(|(i, _)| i).collect();
    scene.light_distribution = LightDistribution::new(&scene.lights);
}

/// The camera at 1/`factor` of the resolution, seeing the same view.
fn downscaled(camera: &Camera, factor: u32) -> Camera {
    let (w, h) = ((camera.width / factor).max(1), (camera.height / factor).max(1));
    let screen_dist = camera.screen_dist * f64::from(w) / f64::from(camera.width);
    Camera { width: w, height: h, screen_dist, ..camera.clone() }
}

/// The render thread: waits for a new request, renders it pass by pass, sends frames.
fn render_loop(shared: &Shared) {
    let mut env_index = usize::MAX;
    let mut seen = 0u64;
    loop {
        let (generation, mut camera, job) = {
            let mut r = shared.request.lock().expect("request lock");
            while !r.quit && r.generation == seen {
                r = shared.wake.wait(r).expect("request lock");
            }
            if r.quit {
                return;
            }
            seen = r.generation;
            shared.cancel.store(false, Ordering::SeqCst);
            (r.generation, r.camera.clone(), r.job.clone())
        };
        if job.spp == 0 {
            continue;
        }
        camera.lens.radius = job.lens_radius;
        camera.lens.focal_distance = job.focal_distance;
        camera.lens.aperture = job.aperture;
        if job.envmap != env_index {
            let mut scene = shared.scene.write().expect("scene lock");
            set_environment(&mut scene, shared.envs[job.envmap].clone());
            env_index = job.envmap;
        }
        run_job(shared, generation, &camera, &job);
    }
}

/// Whether the request `generation` has been superseded.
fn stale(shared: &Shared, generation: u64) -> bool {
    shared.cancel.load(Ordering::SeqCst) || shared.request.lock().expect("request lock").generation != generation
}

fn run_job(shared: &Shared, generation: u64, camera: &Camera, job: &Job) {
    let start = Instant::now();
    let scene = shared.scene.read().expect("scene lock");
    let cancel = &shared.cancel;
    let send = |accum: &Accum, preview: bool, spp_done: u32, rays_per_s: f64, eta_s: f64| {
        if stale(shared, generation) {
            return;
        }
        (shared.on_frame)(Frame {
            generation,
            width: accum.width,
            height: accum.height,
            preview,
            spp_done,
            spp_target: job.spp,
            rays_per_s,
            eta_s,
            elapsed_s: start.elapsed().as_secs_f64(),
            done: spp_done >= job.spp,
            rgba8: accum.rgba8(),
        });
    };
    let rate =
        |out: &pathtracer_render::RenderOutput| out.stats.counters.rays as f64 / out.stats.time.as_secs_f64().max(1e-9);

    // The preview: 1/f of the resolution, one sample per pixel; f grows (×2) when the preview
    // took longer than the budget and shrinks when it took under a quarter of it.
    let factor = shared.preview_factor.load(Ordering::Relaxed);
    let small = downscaled(camera, factor);
    let settings = RenderSettings { spp: 1, adaptive: None, ..job.render.clone() };
    let out = render(&scene, &small, &settings, &|_| {}, cancel);
    if out.stats.cancelled {
        return;
    }
    let (lo, hi) = PREVIEW_FACTORS;
    if out.stats.time > PREVIEW_BUDGET && factor < hi {
        shared.preview_factor.store(factor * 2, Ordering::Relaxed);
    } else if out.stats.time < PREVIEW_BUDGET / 4 && factor > lo {
        shared.preview_factor.store(factor / 2, Ordering::Relaxed);
    }
    let mut preview = Accum::new(small.width, small.height, job.post, job.view);
    preview.add(&out, 1);
    send(&preview, true, 0, rate(&out), f64::NAN);

    // Full-resolution passes of the library's progressive render (`render_pass`): every pixel
    // continues at its own sample index, so the result is the image `pathtracer -s N` renders,
    // whatever the pass sizes, and adaptive sampling stays progressive.
    let mut accum = Accum::new(camera.width, camera.height, job.post, job.view);
    let settings = RenderSettings { spp: job.spp, ..job.render.clone() };
    let mut film = pathtracer_render::new_film(camera, &settings);
    film.open_range(0, job.spp);
    let mut done = 0u32;
    let mut pass = 0u32;
    let mut full_time = Duration::ZERO;
    while done < job.spp {
        // 1, 1, 2, 4, 8, 8, … samples per pixel.
        let n = (1u32 << pass.saturating_sub(1).min(3)).min(MAX_PASS_SPP).min(job.spp - done);
        let (before, aovs_before) = (film.pixels.clone(), film.aovs.clone());
        let t = Instant::now();
        let st = pathtracer_render::render_pass(&scene, camera, &settings, &mut film, done + n, &|_| {}, cancel);
        if st.cancelled {
            return;
        }
        let dt = t.elapsed();
        full_time += dt;
        accum.add_pass(&film, &before, &aovs_before, done + n);
        done += n;
        pass += 1;
        let eta = full_time.as_secs_f64() / f64::from(done) * f64::from(job.spp - done);
        let snapshot = Arc::new(accum.clone());
        *shared.accum.lock().expect("accum lock") = snapshot;
        send(&accum, false, done, st.counters.rays as f64 / dt.as_secs_f64().max(1e-9), eta);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;
    use std::sync::mpsc;

    fn cornell() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/cornell.dae")
    }

    fn source(w: u32, h: u32) -> SceneSource {
        SceneSource {
            path: cornell(),
            envmaps: Vec::new(),
            width: w,
            height: h,
            camera_file: None,
            bvh: BuildOptions::default(),
            threads: Some(2),
        }
    }

    fn open(settings: Settings) -> (Engine, mpsc::Receiver<Frame>) {
        let (tx, rx) = mpsc::channel();
        let tx = Mutex::new(tx);
        let (engine, _) = Engine::open(&source(64, 48), settings, move |f| {
            let _ = tx.lock().unwrap().send(f);
        })
        .unwrap();
        (engine, rx)
    }

    fn until_done(rx: &mpsc::Receiver<Frame>, generation: u64) -> Vec<Frame> {
        let mut frames = Vec::new();
        loop {
            let f = rx.recv_timeout(Duration::from_secs(60)).expect("a frame within 60 s");
            if f.generation != generation {
                continue;
            }
            let done = f.done;
            frames.push(f);
            if done {
                return frames;
            }
        }
    }

    #[test]
    fn a_preview_then_passes_that_add_up_to_the_target() {
        let (engine, rx) = open(Settings { spp: 10, max_depth: 2, ..Settings::default() });
        let frames = until_done(&rx, 1);
        assert!(frames[0].preview && frames[0].width == 16 && frames[0].height == 12);
        let full: Vec<u32> = frames.iter().filter(|f| !f.preview).map(|f| f.spp_done).collect();
        assert_eq!(full, vec![1, 2, 4, 8, 10]);
        let last = frames.last().unwrap();
        assert_eq!(last.rgba8.len(), 64 * 48 * 4);
        assert!(last.rgba8.chunks(4).any(|p| p[0] > 20), "the Cornell box is not black");
        let px = engine.pixel(32, 24).unwrap();
        assert_eq!((px.samples, px.passes), (10, 5));
        let se = px.std_error.unwrap();
        assert!(se.iter().all(|s| s.is_finite() && *s >= 0.0));
        assert!(engine.pixel(64, 0).is_none());
        // Downloads.
        let png = engine.png_bytes();
        assert_eq!(&png[1..4], b"PNG");
        let exr = engine.exr_bytes().unwrap();
        assert_eq!(&exr[..4], &[0x76, 0x2f, 0x31, 0x01]);
    }

    #[test]
    fn restarts_supersede_and_views_differ() {
        let (engine, rx) = open(Settings { spp: 4, max_depth: 1, ..Settings::default() });
        let image = until_done(&rx, 1).pop().unwrap();
        let cam = engine.initial_camera().clone();
        let g = engine.restart(&cam, &Settings { spp: 4, view: View::Normal, ..Settings::default() }).unwrap();
        let normal = until_done(&rx, g).pop().unwrap();
        assert_ne!(image.rgba8, normal.rgba8);
        let g2 = engine.restart(&cam, &Settings { spp: 2, view: View::SampleRate, ..Settings::default() }).unwrap();
        let rate = until_done(&rx, g2).pop().unwrap();
        // Every pixel took every sample: all red.
        assert!(rate.rgba8.chunks(4).all(|p| p == [255, 0, 0, 255]));
        assert!(engine.restart(&cam, &Settings { spp: 0, ..Settings::default() }).is_err());
        assert!(engine.restart(&cam, &Settings { envmap: 1, ..Settings::default() }).is_err());
    }

    #[test]
    fn the_standard_error_matches_the_spread_of_independent_renders() {
        // Batch means over passes vs the spread of the pixel's mean over independent seeds.
        // Direct light on a diffuse wall: bounded samples (path tracing's caustics through the
        // glass sphere make rare fireflies, whose spread a dozen renders cannot measure).
        // Independent samples: the batch-means estimate assumes them. With the default Sobol
        // sampler the passes are stratified against each other and the true error is far
        // smaller (measured spread 2.0e-4 against an estimated 1.5e-3): there the inspector's
        // standard error is an upper bound.
        let base = Settings {
            spp: 24,
            integrator: "direct".into(),
            max_depth: 1,
            sampler: "independent".into(),
            ..Settings::default()
        };
        let (engine, rx) = open(base.clone());
        let _ = until_done(&rx, 1);
        let cam = engine.initial_camera().clone();
        let (x, y) = (20, 30);
        let (mut var_sum, mut means) = (0.0f64, Vec::new());
        let runs = 64u64;
        for seed in 0..runs {
            let g = engine.restart(&cam, &Settings { seed: seed * 1000, ..base.clone() }).unwrap();
            let _ = until_done(&rx, g);
            let p = engine.pixel(x, y).unwrap();
            assert_eq!((p.samples, p.passes), (24, 6));
            means.push(f64::from(p.mean[1]));
            var_sum += f64::from(p.std_error.unwrap()[1]).powi(2);
        }
        let m = means.iter().sum::<f64>() / runs as f64;
        let spread = (means.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (runs - 1) as f64).sqrt();
        let se = (var_sum / runs as f64).sqrt();
        // Measured: RMS SE 0.00243 vs spread 0.00204 (the single-render variance of this pixel,
        // over 400 seeds, predicts 0.00246 for 24 samples; why the sum of passes varies less
        // across seeds is not known yet). The estimator itself is checked exactly in
        // `batch_means_estimate_the_standard_error`; this guards the engine's bookkeeping (a
        // wrong sample count or pass count is off by √24 or more).
        assert!(spread > 0.0 && se / spread > 0.67 && se / spread < 1.5, "RMS SE {se} vs spread {spread}");
    }

    #[test]
    fn the_environment_is_chosen_among_the_files_given() {
        let scenes = std::env::var_os("PATHTRACER_SCENES")
            .map_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/scenes"), PathBuf::from);
        let dir = scenes.join("../envmaps");
        let files = [dir.join("city.exr"), dir.join("studio.exr")];
        if !files.iter().all(|f| f.is_file()) {
            println!("skipped: {} has no city.exr and studio.exr", dir.display());
            return;
        }
        let (tx, rx) = mpsc::channel();
        let tx = Mutex::new(tx);
        let src = SceneSource { envmaps: files.to_vec(), ..source(48, 36) };
        let base = Settings { spp: 2, max_depth: 1, envmap: 1, ..Settings::default() };
        let (engine, _) = Engine::open(&src, base.clone(), move |f| {
            let _ = tx.lock().unwrap().send(f);
        })
        .unwrap();
        assert_eq!(engine.info().envmaps, ["none", "city.exr", "studio.exr"]);
        let city = until_done(&rx, 1).pop().unwrap();
        let cam = engine.initial_camera().clone();
        let g = engine.restart(&cam, &Settings { envmap: 2, ..base.clone() }).unwrap();
        let studio = until_done(&rx, g).pop().unwrap();
        let g = engine.restart(&cam, &Settings { envmap: 0, ..base.clone() }).unwrap();
        let none = until_done(&rx, g).pop().unwrap();
        assert!(city.rgba8 != studio.rgba8 && studio.rgba8 != none.rgba8 && city.rgba8 != none.rgba8);
        assert!(engine.restart(&cam, &Settings { envmap: 3, ..base }).is_err());
    }

    #[test]
    fn batch_means_estimate_the_standard_error() {
        // Synthetic passes of 2, 2, 4, 8, 15 i.i.d. samples (uniform on [0, 1): σ² = 1/12) in one
        // pixel; over many replicas the mean estimated variance of the mean must be σ²/31.
        let mut rng = pathtracer_math::Pcg32::new(5, 9);
        let replicas = 4000;
        let mut sum_var = 0.0f64;
        for _ in 0..replicas {
            let mut acc = Accum::new(1, 1, PostSettings::default(), View::Image);
            for n in [2u32, 2, 4, 8, 15] {
                let sum: f32 = (0..n).map(|_| rng.next_f32()).sum();
                let mut film = pathtracer_film::Film::new(1, 1);
                film.set_pixel(0, 0, Vec3::splat(sum), n as f32);
                let out = pathtracer_render::RenderOutput {
                    film,
                    bounce_layers: Vec::new(),
                    sample_counts: vec![n],
                    aovs: None,
                    stats: Default::default(),
                    state: pathtracer_film::FilmState::new(1, 1, [0, 0, 1, 1], 0, false),
                };
                acc.add(&out, n);
            }
            let p = acc.pixel(0, 0).unwrap();
            assert_eq!((p.samples, p.passes), (31, 5));
            sum_var += f64::from(p.std_error.unwrap()[0]).powi(2);
        }
        let want = 1.0 / 12.0 / 31.0;
        let got = sum_var / f64::from(replicas);
        // The estimate has 4 degrees of freedom: relative sd √(2/4)/√4000 ≈ 1.1 %.
        assert!((got / want - 1.0).abs() < 0.05, "{got} vs {want}");
    }

    #[test]
    fn focus_distance_is_along_the_view_axis() {
        let (engine, _rx) = open(Settings { spp: 1, ..Settings::default() });
        let cam = engine.initial_camera().clone();
        let d = engine.focus_distance(&cam, 32.0, 24.0).unwrap();
        // The centre pixel of the Cornell box sees the back wall, beyond the target point.
        assert!(d > 0.5 * cam.target_distance() && d < 3.0 * cam.target_distance(), "{d}");
        // A corner pixel's ray is longer than its depth along the axis.
        let ray = cam.generate_ray(Vec2::new(0.5, 0.5));
        let dc = engine.focus_distance(&cam, 0.5, 0.5);
        if let Some(dc) = dc {
            assert!(dc > 0.0 && ray.d.dot(-cam.basis[2]) < 1.0);
        }
        assert!(!engine.bvh_boxes(1).is_empty());
    }
}
