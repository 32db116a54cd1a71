//! The description of a render job: what to render, how, and where the result goes.
use pathtracer_accel::BuildOptions;
use pathtracer_film::{Denoiser, PostSettings};
use pathtracer_render::bsdf::BxdfOptions;
use pathtracer_render::{Adaptive, Aperture, BounceFilter, DirectStrategy, EnvSampling, IntegratorKind, SamplerKind};
use std::path::PathBuf;
use std::time::Duration;

/// Samples per pixel when neither the job nor the scene's `[render]` table says.
pub const DEFAULT_SPP: u32 = 1;
/// Maximum depth (CS184's `-m`) when neither the job nor the scene says.
pub const DEFAULT_MAX_DEPTH: u32 = 5;
/// Light samples per shading point when neither the job nor the scene says.
pub const DEFAULT_LIGHT_SAMPLES: u32 = 1;
/// Image size when neither the job nor the scene says (CS184's 800 × 600).
pub const DEFAULT_RESOLUTION: [u32; 2] = [800, 600];
/// The largest image a job renders (pixels), so that a typo cannot allocate gigabytes.
pub const MAX_PIXELS: u64 = 1 << 28;

/// A render job, as a front end describes it. [`Default`] gives CS184's defaults for a scene
/// path left empty; set [`JobDesc::scene`] and whatever else differs.
///
/// The five settings a native scene's `[render]` table may suggest (`spp`, `max_depth`,
/// `light_samples`, `seed`, `resolution`) are `Option`s: `Some` wins over the scene's hint,
/// which wins over the default constants of this module.
#[derive(Clone, Debug)]
pub struct JobDesc {
    /// The scene file (any format `pathtracer_scene::load` reads).
    pub scene: PathBuf,
    /// An environment map (lat-long `.exr` or `.hdr`) added as an infinite light.
    pub envmap: Option<PathBuf>,
    /// How the environment map is sampled.
    pub env_sampling: EnvSampling,
    /// How the BVH is built (it does not change the image).
    pub bvh: BuildOptions,
    /// A CS184 camera-settings file that replaces the scene's camera.
    pub camera_file: Option<PathBuf>,
    /// Thin-lens radius (default: the camera's, 0 for a pinhole).
    pub lens_radius: Option<f32>,
    /// Focal distance (default: the eye–target distance).
    pub focal_distance: Option<f32>,
    /// Aperture shape.
    pub aperture: Aperture,
    /// Samples per pixel: the total a pixel holds when the job ends (with a resumed film, the
    /// samples it already has count).
    pub spp: Option<u32>,
    /// Maximum depth (CS184's convention: 0 = emission only, 1 = direct light).
    pub max_depth: Option<u32>,
    /// Light samples per shading point.
    pub light_samples: Option<u32>,
    /// Seed of the random streams.
    pub seed: Option<u64>,
    /// Image size `[width, height]`.
    pub resolution: Option<[u32; 2]>,
    /// Where the random numbers come from. `None`: [`SamplerKind::default_for`] the job
    /// (`cmj` for a fixed sample count, `sobol` with adaptive sampling).
    pub sampler: Option<SamplerKind>,
    /// The total samples per pixel of the whole job, for the samplers whose pattern depends on
    /// it (`stratified`, `zsobol`): parts rendered apart and resumed films must agree on it.
    /// `None`: the job's `spp` (with `resume`, the resumed film's).
    pub sample_count: Option<u32>,
    /// The integrator.
    pub integrator: IntegratorKind,
    /// How direct light is estimated.
    pub direct: DirectStrategy,
    /// Russian roulette from this depth on (`None`: off). Default `Some(5)`.
    pub rr_depth: Option<u32>,
    /// Which bounces the image keeps.
    pub bounces: BounceFilter,
    /// Fresnel model and microfacet distributions.
    pub bxdf_options: BxdfOptions,
    /// Bound each indirect path-vertex contribution's largest RGB component to this (`None`:
    /// unclamped). Biased, opt-in: see `pathtracer_render::integrator`.
    pub clamp: Option<f32>,
    /// CS184's adaptive sampling.
    pub adaptive: Option<Adaptive>,
    /// Render only the pixels x, y, width, height (y from the top).
    pub cell: Option<[u32; 4]>,
    /// The first sample index of every pixel (renders indices `offset .. offset + spp`), so
    /// that parts rendered apart can be merged. Default 0.
    pub sample_offset: u32,
    /// Count BVH nodes and primitives per ray.
    pub count_traversal: bool,
    /// Accumulate one layer per bounce count (EXR output only).
    pub bounce_layers: bool,
    /// Accumulate first-hit albedo, normal and depth and write them as EXR layers.
    pub aovs: bool,
    /// Continue the film stored in this EXR file (it must belong to the same job).
    pub resume: Option<PathBuf>,
    /// Render threads (default: all cores). The image does not depend on it.
    pub threads: Option<usize>,
    /// Where and how the result is written.
    pub output: OutputDesc,
    /// Write the output (with its film state) every this often while rendering.
    pub checkpoint: Option<Duration>,
}

impl Default for JobDesc {
    fn default() -> Self {
        Self {
            scene: PathBuf::new(),
            envmap: None,
            env_sampling: EnvSampling::Importance,
            bvh: BuildOptions::default(),
            camera_file: None,
            lens_radius: None,
            focal_distance: None,
            aperture: Aperture::Circle,
            spp: None,
            max_depth: None,
            light_samples: None,
            seed: None,
            resolution: None,
            sampler: None,
            sample_count: None,
            integrator: IntegratorKind::default(),
            direct: DirectStrategy::default(),
            rr_depth: Some(5),
            bounces: BounceFilter::All,
            bxdf_options: BxdfOptions::default(),
            clamp: None,
            adaptive: None,
            cell: None,
            sample_offset: 0,
            count_traversal: false,
            bounce_layers: false,
            aovs: false,
            resume: None,
            threads: None,
            output: OutputDesc::default(),
            checkpoint: None,
        }
    }
}

/// Where the result goes and what is done to it on the way.
#[derive(Clone, Debug, Default)]
pub struct OutputDesc {
    /// The image file (`.png` or `.exr`); `None`: `<scene name>.png` in the current folder.
    pub path: Option<PathBuf>,
    /// With a cell, write only the cell instead of the full frame.
    pub crop: bool,
    /// Display post-processing (exposure, blur, bloom, vignette, tone mapping).
    pub post: PostSettings,
    /// Apply the post-processing to EXR output too (EXR is linear and unprocessed otherwise).
    pub post_exr: bool,
    /// Denoise the image, guided by the albedo and normal of the first non-specular hit.
    pub denoise: Option<Denoiser>,
    /// When OIDN is asked for and its library is missing, denoise with the à-trous filter and
    /// a warning instead of refusing the job.
    pub denoise_fallback: bool,
    /// Where OIDN's library is (see `pathtracer_film::DenoiseOptions::oidn_library`).
    pub oidn_library: Option<PathBuf>,
    /// Also write the camera used, in CS184's camera-settings format.
    pub camera_out: Option<PathBuf>,
}
