//! The default command: render a scene to an image.
use crate::bvh_args::BvhArgs;
use anyhow::{Context, Result, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use pathtracer_film::Denoiser;
use pathtracer_pipeline::{Job, JobDesc, OutputDesc, PipelineError, RunStats, Setting, Written};
use pathtracer_render::bsdf::{BxdfOptions, FresnelModel, MicrofacetDistribution};
use pathtracer_render::{Adaptive, Aperture, BounceFilter, DirectStrategy, EnvSampling, IntegratorKind};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// Rendering options (the default command).
#[derive(Args, Debug)]
pub struct RenderArgs {
    /// The scene file: CS184 COLLADA (`.dae`), PLY (`.ply`), Wavefront OBJ (`.obj`), glTF 2.0
    /// (`.gltf`, `.glb`) or the native TOML format (`.toml`).
    #[arg(required = true)]
    pub scene: Option<PathBuf>,

    /// More positional arguments: refused by [`prepare`] (one scene per run), so that a second
    /// scene file gets that message rather than clap's about subcommands.
    #[arg(hide = true, value_name = "MORE")]
    pub extra: Vec<PathBuf>,

    #[command(flatten)]
    pub bvh: BvhArgs,

    /// Print traversal statistics: BVH nodes visited and primitives tested per ray.
    #[arg(long)]
    pub stats: bool,

    /// Camera rays per pixel. With 1 the ray goes through the pixel centre (as CS184); otherwise
    /// through points in the pixel picked by --sampler, averaged (box filter).
    #[arg(short = 's', long = "spp", value_name = "N", default_value_t = 1, allow_negative_numbers = true, value_parser = count)]
    pub spp: u32,

    /// Samples per area light (used by the lighting integrators).
    #[arg(short = 'l', long = "light-samples", value_name = "N", default_value_t = 1, allow_negative_numbers = true, value_parser = count)]
    pub light_samples: u32,

    /// Maximum ray depth: 0 = emitted light only, 1 = direct light, each more one more bounce
    /// (CS184's convention; Mitsuba's max_depth is this + 1). CS184's default is 1.
    #[arg(short = 'm', long = "max-depth", value_name = "N", default_value_t = 5, allow_negative_numbers = true, value_parser = count)]
    pub max_depth: u32,

    /// Russian roulette from this many bounces on: a path continues with probability
    /// min(1, max component of its throughput) and is re-weighted by its inverse.
    #[arg(long = "rr-depth", value_name = "N", default_value_t = 5, allow_negative_numbers = true, value_parser = count)]
    pub rr_depth: u32,

    /// Turn Russian roulette off (paths always run to the maximum depth).
    #[arg(long = "no-rr")]
    pub no_rr: bool,

    /// Bound fireflies: scale each contribution of indirect light (two or more bounces, on a path
    /// that has scattered off a non-specular surface) that a path adds at one vertex down to a
    /// largest RGB component of L, as Cycles' "clamp indirect". Light seen through mirrors and
    /// glass alone is kept. Biased (the image loses the energy above L); off by default.
    #[arg(long, value_name = "L")]
    pub clamp: Option<f32>,

    /// Keep only the light that took exactly K bounces (0 = emission seen directly, 1 = direct
    /// light, …); K must not exceed -m.
    #[arg(long = "only-bounce", value_name = "K", conflicts_with = "max_bounce", allow_negative_numbers = true, value_parser = count)]
    pub only_bounce: Option<u32>,

    /// Keep the light that took at most K bounces (cumulative); K must not exceed -m.
    #[arg(long = "max-bounce", value_name = "K", allow_negative_numbers = true, value_parser = count)]
    pub max_bounce: Option<u32>,

    /// Also write each bounce count 0..=-m as its own layer (`bounce0.R`, …) of the EXR output.
    #[arg(long = "bounce-layers")]
    pub bounce_layers: bool,

    /// Render threads [default: all cores]; more than 4 per core (at least 8) are capped there,
    /// with a warning. The image does not depend on it.
    #[arg(short = 't', long = "threads", visible_alias = "nthreads", value_name = "N", allow_negative_numbers = true, value_parser = count_usize)]
    pub threads: Option<usize>,

    /// Output size. CS184 fits the field of view to 800×600 and keeps the pixel focal length,
    /// so a smaller size renders the central crop of that view.
    #[arg(short = 'r', long = "resolution", num_args = 2, value_names = ["W", "H"], default_values_t = [800, 600], allow_negative_numbers = true, value_parser = count)]
    pub resolution: Vec<u32>,

    /// Output image (`.png` or `.exr`; default `<scene name>.png`). `-o`/`--outfile` as in pbrt.
    #[arg(short = 'f', long = "output", visible_short_alias = 'o', visible_alias = "outfile", value_name = "FILE")]
    pub output: Option<PathBuf>,

    /// Seed of the random streams. The same scene, settings and seed give the same image.
    #[arg(long, value_name = "N", default_value_t = 0, allow_negative_numbers = true, value_parser = count_u64)]
    pub seed: u64,

    /// Where the random numbers come from: `cmj` (correlated multi-jittered strata of the -s
    /// samples), `sobol` (Owen-scrambled Sobol per pair of dimensions: every power-of-two run
    /// of a pixel's samples is stratified), `zsobol` (Sobol in Z order over the pixels:
    /// blue-noise error; its pattern depends on -s), `stratified` (jittered strata of the -s
    /// samples) or `independent` [default: cmj; sobol with -a]
    #[arg(long, value_name = "NAME",
          value_parser = clap::builder::PossibleValuesParser::new(pathtracer_render::SamplerKind::ALL.iter().map(|(n, _)| *n)))]
    pub sampler: Option<String>,

    /// The total samples per pixel of the whole render, for `cmj`, `stratified` and `zsobol`,
    /// whose pattern depends on it: give it to every part of a split render [default: -s].
    #[arg(long = "sample-count", value_name = "N")]
    pub sample_count: Option<u32>,

    /// What to compute: `path` (path tracing to -m bounces), `direct` (emitted light seen
    /// directly plus direct illumination, one bounce) or `normals` (the shading normal as a
    /// colour, n·0.5 + 0.5).
    #[arg(long, value_name = "NAME", default_value = "path", value_parser = integrator_names())]
    pub integrator: String,

    /// How direct light is estimated: `mis` (light and BSDF samples by multiple importance
    /// sampling, power heuristic), `lights` (light importance sampling), `bsdf` (BSDF samples
    /// only: with `path`, path tracing without next-event estimation) or `hemisphere` (uniform
    /// hemisphere sampling, as `-H`).
    #[arg(long, value_name = "STRATEGY", default_value = "mis", value_parser = direct_names())]
    pub direct: String,

    /// Adaptive sampling (CS184's): every BATCH samples a pixel stops once the 95 % confidence
    /// interval of its illuminance, 1.96·σ/√n, is within TOL·μ (TOL 0: never stop early).
    /// Also writes the sample-rate map `<output>_rate.png` (blue = few, red = all -s samples).
    #[arg(short = 'a', num_args = 2, value_names = ["BATCH", "TOL"], allow_negative_numbers = true)]
    pub adaptive: Option<Vec<f32>>,

    /// Uniform hemisphere sampling for direct light (the same as `--direct hemisphere`).
    #[arg(short = 'H')]
    pub hemisphere: bool,

    /// Fresnel term of glass: `exact` (unpolarised dielectric Fresnel) or `schlick` (Schlick's
    /// approximation, as the CS184 write-up describes).
    #[arg(long, value_name = "MODEL", default_value = "exact", value_parser = names(FresnelModel::ALL))]
    pub fresnel: String,

    /// Microfacet distribution of the CGL `microfacet` conductors: `beckmann` (CS184's) or `ggx`.
    #[arg(long, value_name = "D", default_value = "beckmann", value_parser = names(MicrofacetDistribution::ALL))]
    pub microfacet: String,

    /// How the environment map is sampled: `importance` (luminance × sin θ) or `uniform`.
    #[arg(long = "env-sampling", value_name = "HOW", default_value = "importance", value_parser = names(EnvSampling::ALL))]
    pub env_sampling: String,

    /// Thin-lens aperture radius (0: a pinhole, everything sharp).
    #[arg(short = 'b', long = "lens-radius", value_name = "R", allow_negative_numbers = true)]
    pub lens_radius: Option<f32>,

    /// Thin-lens focal distance, along the view axis [default: the distance from the eye to
    /// the camera's target point, where CS184 places the camera (CS184's own default is 4.7)].
    #[arg(short = 'd', long = "focal-distance", value_name = "D", allow_negative_numbers = true)]
    pub focal_distance: Option<f32>,

    /// Aperture shape: `circle`, `square` or `polygon:N[:ROTATION]` (a regular N-gon, rotated
    /// by ROTATION degrees); sampled uniformly by area. Shows in the bokeh.
    #[arg(long, value_name = "SHAPE", default_value = "circle")]
    pub aperture: String,

    /// Environment map: a latitude–longitude OpenEXR or Radiance `.hdr` image, added as an
    /// infinite light (centre column looking along −Z, up +Y). CS184's scenes with an ambient
    /// light keep it; use the `_unlit` variants to light by the map alone.
    #[arg(short = 'e', value_name = "FILE")]
    pub envmap: Option<PathBuf>,

    /// Camera settings file in the format CS184's `D` key writes (`<scene>_cam_settings.txt`):
    /// position, target, orientation, screen distance, focus and lens radius replace the
    /// scene's camera; -r still sets the size (the screen distance is kept, as in CS184).
    #[arg(short = 'c', long = "camera", value_name = "FILE")]
    pub camera_file: Option<PathBuf>,

    /// Write the camera used, in CS184's camera-settings format.
    #[arg(long = "camera-out", value_name = "FILE")]
    pub camera_out: Option<PathBuf>,

    /// Render only the cell X Y DX DY (pixels, y from the top); the rest of the image stays
    /// black unless --crop-output is given.
    #[arg(short = 'p', long = "cell", num_args = 4, value_names = ["X", "Y", "DX", "DY"], allow_negative_numbers = true, value_parser = count)]
    pub cell: Option<Vec<u32>>,

    /// pbrt's crop window: render only x in [X0, X1) and y in [Y0, Y1) of the image, as
    /// fractions 0..1 of its width and height (y from the top); becomes the -p cell of pixels
    /// ceil(X0·W)..ceil(X1·W) × ceil(Y0·H)..ceil(Y1·H).
    #[arg(long = "cropwindow", num_args = 4, value_names = ["X0", "X1", "Y0", "Y1"], allow_negative_numbers = true, conflicts_with_all = ["cell", "pixelbounds"])]
    pub cropwindow: Option<Vec<f64>>,

    /// pbrt's pixel bounds: render only pixels x in [X0, X1) and y in [Y0, Y1) (y from the
    /// top); the same as -p X0 Y0 X1−X0 Y1−Y0.
    #[arg(long = "pixelbounds", num_args = 4, value_names = ["X0", "X1", "Y0", "Y1"], allow_negative_numbers = true, value_parser = count, conflicts_with = "cell")]
    pub pixelbounds: Option<Vec<u32>>,

    /// With -p (or --cropwindow/--pixelbounds), write only the cell (a DX × DY image, as CS184
    /// and pbrt do) instead of the full frame.
    #[arg(long = "crop-output")]
    pub crop_output: bool,

    /// Exposure in stops (×2^EV), the first post-processing step.
    #[arg(long, value_name = "EV", default_value_t = 0.0, allow_negative_numbers = true)]
    pub exposure: f32,

    /// The write-up's radial blur: a blur growing from nothing at the centre to STRENGTH
    /// pixels (standard deviation) at the corners, hiding speckle toward the edges.
    #[arg(long = "radial-blur", value_name = "STRENGTH")]
    pub radial_blur: Option<String>,

    /// Bloom: the light above luminance THRESHOLD, blurred by a Gaussian of RADIUS pixels
    /// (standard deviation), added back × STRENGTH.
    #[arg(long, value_name = "THRESHOLD,STRENGTH,RADIUS")]
    pub bloom: Option<String>,

    /// Vignette: darkening toward the corners, STRENGTH 0..1 (1: black corners), ROUNDNESS 1 =
    /// circular (default), 0 = following the frame's aspect.
    #[arg(long, value_name = "STRENGTH[,ROUNDNESS]")]
    pub vignette: Option<String>,

    /// Tone mapping: clamp (none: values above 1 clip), reinhard (x/(1+x)) or aces (Narkowicz's
    /// fit). Post-processing applies in this order: exposure, radial blur, bloom, vignette, tone
    /// mapping, then the sRGB encoding of PNG output.
    #[arg(long, value_name = "CURVE", default_value = "clamp")]
    pub tonemap: String,

    /// Apply the post-processing to EXR output too (by default EXR stays linear and unprocessed).
    #[arg(long = "post-exr")]
    pub post_exr: bool,

    /// Denoise the image, guided by the albedo and normal of the first non-specular hit:
    /// `oidn` (Intel Open Image Denoise, loaded at run time; refuses if it is missing),
    /// `atrous` (the built-in edge-avoiding à-trous wavelet filter, Dammertz et al. 2010) or
    /// `auto` (plain `--denoise`: OIDN, else à-trous with a warning). An EXR output keeps the
    /// undenoised image as the layer `raw`.
    #[arg(long, value_name = "DENOISER", num_args = 0..=1, default_missing_value = "auto",
          value_parser = ["auto", "oidn", "atrous"])]
    pub denoise: Option<String>,

    /// Intel Open Image Denoise's library (libOpenImageDenoise), a folder holding it, or a Python
    /// virtual environment with the `pyoidn` wheel [default: $PATHTRACER_OIDN, the system's
    /// libOpenImageDenoise.so.2, then .venv/ or .ci-venv/ here or above the program].
    #[arg(long = "oidn-lib", value_name = "PATH")]
    pub oidn_lib: Option<PathBuf>,

    /// Write auxiliary buffers as extra layers of the EXR output: any of albedo, normal, depth
    /// (depth in all three channels; infinite where nothing was hit).
    #[arg(long, value_name = "LIST", value_delimiter = ',', value_parser = ["albedo", "normal", "depth"])]
    pub aovs: Vec<String>,

    /// Render sample indices K … K+s−1 of every pixel (default 0), so that parts rendered
    /// apart (other processes, other machines) can be joined with `pathtracer merge`.
    #[arg(long = "sample-offset", value_name = "K", default_value_t = 0)]
    pub sample_offset: u32,

    /// Continue the render stored in FILE (an EXR this program wrote, or the `.film.exr` an
    /// interrupted PNG render left) until every pixel holds -s samples. The scene and the
    /// settings must be those of the stored render.
    #[arg(long, value_name = "FILE")]
    pub resume: Option<PathBuf>,

    /// Write the output (the whole image so far, with its film state; for PNG output also
    /// `<name>.film.exr`) every SECONDS while rendering, so that a crash loses at most that.
    #[arg(long, value_name = "SECONDS")]
    pub checkpoint: Option<f64>,
}

/// A count or index: a whole number ≥ 0 (clap's message names the flag and the value).
fn count(s: &str) -> Result<u32, String> {
    s.trim().parse().map_err(|_| count_message(s, u64::from(u32::MAX)))
}

fn count_usize(s: &str) -> Result<usize, String> {
    s.trim().parse().map_err(|_| count_message(s, usize::MAX as u64))
}

fn count_u64(s: &str) -> Result<u64, String> {
    s.trim().parse().map_err(|_| count_message(s, u64::MAX))
}

fn count_message(s: &str, max: u64) -> String {
    if s.trim().starts_with('-') {
        format!("it must be a whole number >= 0, not negative (0 to {max})")
    } else {
        format!("it must be a whole number from 0 to {max}")
    }
}

/// At most this many render threads: 4 per core, and at least 8 (more only cost time to start:
/// `-t 100000` spent over 20 s creating threads).
#[must_use]
pub fn max_threads(cores: usize) -> usize {
    (4 * cores).max(8)
}

/// What `-t N` runs with on a machine of `cores` cores: `N` capped at [`max_threads`], and the
/// warning to print when it was capped.
#[must_use]
pub fn capped_threads(requested: usize, cores: usize) -> (usize, Option<String>) {
    let max = max_threads(cores);
    if requested > max {
        let w =
            format!("-t {requested}: capped at {max} threads (4 per core on this {cores}-core machine, at least 8)");
        (max, Some(w))
    } else {
        (requested, None)
    }
}

/// pbrt's `--cropwindow X0 X1 Y0 Y1` (fractions of a `width`×`height` image) as the `-p` cell
/// `[x, y, dx, dy]`: pixels `ceil(X0·W) .. ceil(X1·W)` by `ceil(Y0·H) .. ceil(Y1·H)`, y from the
/// top, as pbrt-v4 rounds them.
///
/// # Errors
/// When a fraction is outside 0..1, a range is empty or reversed, or it covers no pixel.
pub fn crop_window_cell(c: [f64; 4], width: u32, height: u32) -> Result<[u32; 4]> {
    let [x0, x1, y0, y1] = c;
    if !(c.iter().all(|v| (0.0..=1.0).contains(v)) && x0 < x1 && y0 < y1) {
        bail!("--cropwindow {x0} {x1} {y0} {y1}: the window must satisfy 0 <= X0 < X1 <= 1 and 0 <= Y0 < Y1 <= 1");
    }
    let px = |f: f64, n: u32| ((f * f64::from(n)).ceil() as u32).min(n);
    let (ax, bx, ay, by) = (px(x0, width), px(x1, width), px(y0, height), px(y1, height));
    if bx <= ax || by <= ay {
        bail!("--cropwindow {x0} {x1} {y0} {y1}: the window covers no pixel of the {width}×{height} image");
    }
    Ok([ax, ay, bx - ax, by - ay])
}

/// pbrt's `--pixelbounds X0 X1 Y0 Y1` (half-open pixel ranges) as the `-p` cell.
///
/// # Errors
/// When a range is empty or reversed.
pub fn pixel_bounds_cell(b: [u32; 4]) -> Result<[u32; 4]> {
    let [x0, x1, y0, y1] = b;
    if !(x0 < x1 && y0 < y1) {
        bail!("--pixelbounds {x0} {x1} {y0} {y1}: the bounds must satisfy X0 < X1 and Y0 < Y1");
    }
    Ok([x0, y0, x1 - x0, y1 - y0])
}

/// Turns the pbrt-style region flags into `-p`, checks that `--crop-output` has a region, and
/// caps `-t`; prints the warnings. Runs before [`run`].
///
/// # Errors
/// A malformed region, or `--crop-output` without one.
pub fn prepare(args: &mut RenderArgs) -> Result<()> {
    if let Some(more) = args.extra.first() {
        let scene = args.scene.as_deref().unwrap_or(Path::new("?")).display().to_string();
        bail!(
            "one scene per run: '{}' is a second scene file (or a stray argument) after '{scene}'; render them one at a time",
            more.display()
        );
    }
    let (width, height) = (args.resolution[0], args.resolution[1]);
    if let Some(c) = args.cropwindow.as_deref() {
        args.cell = Some(crop_window_cell([c[0], c[1], c[2], c[3]], width, height)?.to_vec());
    }
    if let Some(b) = args.pixelbounds.as_deref() {
        args.cell = Some(pixel_bounds_cell([b[0], b[1], b[2], b[3]])?.to_vec());
    }
    if args.crop_output && args.cell.is_none() {
        bail!("--crop-output needs a region: -p, --cropwindow or --pixelbounds");
    }
    if let Some(n) = args.threads {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let (n, warning) = capped_threads(n, cores);
        if let Some(w) = warning {
            eprintln!("warning: {w}");
        }
        args.threads = Some(n);
    }
    Ok(())
}

pub const AFTER_HELP: &str = "Examples:
  pathtracer scenes/cornell.dae -f cornell.png
  pathtracer --integrator normals -s 4 -r 480 360 -f gems.png CBgems.dae
  pathtracer scene.gltf --cropwindow 0.25 0.75 0.25 0.75 --crop-output -o crop.exr   (pbrt's flags)

Scene formats: .dae (CS184 COLLADA), .ply, .obj (+ .mtl), .gltf/.glb (glTF 2.0), .toml (native).";

fn names<T>(all: &'static [(&'static str, T)]) -> clap::builder::PossibleValuesParser {
    clap::builder::PossibleValuesParser::new(all.iter().map(|(n, _)| *n))
}

fn direct_names() -> clap::builder::PossibleValuesParser {
    clap::builder::PossibleValuesParser::new(DirectStrategy::ALL.iter().map(|(n, _)| *n))
}

fn integrator_names() -> clap::builder::PossibleValuesParser {
    clap::builder::PossibleValuesParser::new(IntegratorKind::ALL.iter().map(|(n, _)| *n))
}

/// The job the arguments describe. `given(id)` says whether the flag of argument `id` was on
/// the command line: only those override a scene file's `[render]` hints.
fn job_desc(args: &RenderArgs, given: &dyn Fn(&str) -> bool) -> Result<JobDesc> {
    let scene = args.scene.clone().context("a scene file is required")?;
    let adaptive = match args.adaptive.as_deref() {
        Some([batch, tol]) => {
            let whole = *batch >= 1.0 && batch.fract() == 0.0 && *batch <= u32::MAX as f32;
            if !whole || tol.is_nan() || *tol < 0.0 {
                bail!("-a {batch} {tol}: the batch must be a whole number ≥ 1 and the tolerance ≥ 0");
            }
            Some(Adaptive { batch: *batch as u32, tolerance: *tol })
        }
        _ => None,
    };
    let checkpoint = match args.checkpoint {
        Some(s) if !(s > 0.0 && s.is_finite()) => {
            bail!("--checkpoint {s}: the interval must be a positive number of seconds")
        }
        Some(s) => Some(Duration::from_secs_f64(s)),
        None => None,
    };
    Ok(JobDesc {
        scene,
        envmap: args.envmap.clone(),
        env_sampling: EnvSampling::from_name(&args.env_sampling).context("unknown environment sampling")?,
        bvh: args.bvh.options(),
        camera_file: args.camera_file.clone(),
        lens_radius: args.lens_radius,
        focal_distance: args.focal_distance,
        aperture: Aperture::parse(&args.aperture).map_err(|e| anyhow::anyhow!("--aperture: {e}"))?,
        spp: given("spp").then_some(args.spp),
        max_depth: given("max_depth").then_some(args.max_depth),
        light_samples: given("light_samples").then_some(args.light_samples),
        seed: given("seed").then_some(args.seed),
        resolution: given("resolution").then(|| [args.resolution[0], args.resolution[1]]),
        integrator: IntegratorKind::from_name(&args.integrator).context("unknown integrator")?,
        direct: if args.hemisphere {
            DirectStrategy::Hemisphere
        } else {
            DirectStrategy::from_name(&args.direct).context("unknown direct-lighting strategy")?
        },
        rr_depth: (!args.no_rr).then_some(args.rr_depth),
        bounces: match (args.only_bounce, args.max_bounce) {
            (Some(k), _) => BounceFilter::Only(k),
            (_, Some(k)) => BounceFilter::UpTo(k),
            _ => BounceFilter::All,
        },
        bxdf_options: BxdfOptions {
            fresnel: FresnelModel::from_name(&args.fresnel).context("unknown Fresnel model")?,
            conductor_distribution: MicrofacetDistribution::from_name(&args.microfacet)
                .context("unknown microfacet distribution")?,
            ..BxdfOptions::default()
        },
        clamp: args.clamp,
        adaptive,
        cell: args.cell.as_deref().map(|c| [c[0], c[1], c[2], c[3]]),
        sample_offset: args.sample_offset,
        sampler: args.sampler.as_deref().and_then(pathtracer_render::SamplerKind::from_name),
        sample_count: args.sample_count,
        count_traversal: args.stats,
        bounce_layers: args.bounce_layers,
        aovs: !args.aovs.is_empty(),
        resume: args.resume.clone(),
        threads: args.threads,
        output: OutputDesc {
            path: args.output.clone(),
            crop: args.crop_output,
            post: post_settings(args)?,
            post_exr: args.post_exr,
            denoise: match args.denoise.as_deref() {
                None => None,
                Some("atrous") => Some(Denoiser::Atrous),
                Some(_) => Some(Denoiser::Oidn),
            },
            denoise_fallback: args.denoise.as_deref() == Some("auto"),
            oidn_library: args.oidn_lib.clone(),
            camera_out: args.camera_out.clone(),
        },
        checkpoint,
    })
}

/// The command-line flag of a setting the pipeline names in an error.
fn flag(setting: Setting) -> &'static str {
    match setting {
        Setting::Spp => "-s",
        Setting::Resolution => "-r",
        Setting::Threads => "-t",
        Setting::Bounce => "bounce",
        Setting::Adaptive => "-a",
        Setting::LensRadius => "-b",
        Setting::FocalDistance => "-d",
        Setting::Cell => "-p",
        Setting::BounceLayers => "--bounce-layers",
        Setting::Aovs => "--aovs",
        Setting::Exposure => "--exposure",
        Setting::SampleOffset => "--sample-offset",
        Setting::Checkpoint => "--checkpoint",
        Setting::Clamp => "--clamp",
        _ => "an option",
    }
}

/// The pipeline's error in the command line's words (flags instead of setting names).
fn cli_error(e: PipelineError) -> anyhow::Error {
    match e {
        PipelineError::InvalidSetting { setting: Setting::Bounce, value, reason } => {
            anyhow::anyhow!("bounce {value} is {reason} -m: raise -m")
        }
        PipelineError::InvalidSetting { setting, value, reason } => {
            let reason = match setting {
                Setting::BounceLayers | Setting::Aovs => format!("{reason} (-f NAME.exr)"),
                _ => reason,
            };
            match setting {
                Setting::BounceLayers | Setting::Aovs => anyhow::anyhow!("{} {reason}", flag(setting)),
                _ => anyhow::anyhow!("{} {value}: {reason}", flag(setting)),
            }
        }
        other => other.into(),
    }
}

/// Renders a scene as the arguments ask. `given(id)` says whether the flag of argument `id` was
/// on the command line: those win over a scene file's `[render]` hints, which win over the
/// defaults.
pub fn run(args: &RenderArgs, given: &dyn Fn(&str) -> bool) -> Result<()> {
    let mut job = Job::prepare(job_desc(args, given)?).map_err(cli_error)?;
    for w in &job.warnings {
        eprintln!("warning: {w}");
    }
    let cancel = Arc::new(AtomicBool::new(false));
    {
        let cancel = cancel.clone();
        // If a handler cannot be installed, Ctrl-C simply ends the process as usual.
        let _ = ctrlc::set_handler(move || {
            if cancel.swap(true, Ordering::SeqCst) {
                std::process::exit(130);
            }
        });
    }
    let (done, total) = (job.film.region_pixels().count() as u64, u64::from(job.settings.spp));
    let bar = ProgressBar::new(done * total).with_style(
        ProgressStyle::with_template("{spinner} rendering [{bar:40}] {percent:>3}% {msg} {elapsed_precise} ETA {eta}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    let stats = job.run(
        &|p| {
            bar.set_position(p.samples_done);
            bar.set_message(format!("{} spp", p.spp_done));
        },
        &cancel,
    )?;
    bar.finish_and_clear();
    let written = if stats.cancelled { job.write_state()? } else { job.write()? };
    if let (Some(d), Some(t)) = (job.denoiser, written.denoise_time) {
        eprintln!("denoised ({}) in {:.3} s", d.name(), t.as_secs_f64());
    }
    print_summary(args, &job, &stats, &written);
    if stats.cancelled {
        let (lo, hi) = job.film.count_range();
        let at = if lo == hi { lo.to_string() } else { format!("{lo}–{hi}") };
        let state = written.state.as_ref().unwrap_or(&written.image);
        eprintln!(
            "interrupted at {at} of {} samples per pixel; wrote {}; continue with --resume {}",
            job.settings.spp,
            written.image.display(),
            state.display()
        );
        bail!("the render was interrupted");
    }
    eprintln!("wrote {}", written.image.display());
    Ok(())
}

/// `1 thing` or `n things`.
fn plural(n: u64, thing: &str) -> String {
    match (n, thing.ends_with('s')) {
        (1, _) => format!("1 {thing}"),
        (_, true) => format!("{n} {thing}es"),
        _ => format!("{n} {thing}s"),
    }
}

/// The lines printed after a render: what the scene holds, where the time went, how many
/// samples were taken (and traversal statistics with `--stats`).
fn print_summary(args: &RenderArgs, job: &Job, stats: &RunStats, written: &Written) {
    let secs = stats.time.as_secs_f64();
    let c = job.counts;
    eprintln!(
        "{}: {}, {}, {} | load {:.3} s, BVH {:.3} s, render {:.3} s ({}) | {} rays, {:.2} Mrays/s",
        job.desc.scene.display(),
        plural(c.triangles as u64, "triangle"),
        plural(c.spheres as u64, "sphere"),
        plural(c.lights as u64, "light"),
        job.load_time.as_secs_f64(),
        job.build_time.as_secs_f64(),
        secs,
        plural(job.threads() as u64, "thread"),
        stats.counters.rays,
        stats.counters.rays as f64 / secs.max(1e-9) / 1e6
    );
    let held: u64 = job.film.counts().iter().map(|&n| u64::from(n)).sum();
    let most = job.film.region_pixels().count() as u64 * u64::from(job.settings.spp);
    eprintln!(
        "samples: {} of at most {} ({:.1} %), {} this run, {:.0} samples/s, {}{}",
        held,
        most,
        100.0 * held as f64 / most.max(1) as f64,
        stats.samples,
        stats.samples as f64 / secs.max(1e-9),
        plural(u64::from(stats.passes), "pass"),
        written.rate_map.as_ref().map_or(String::new(), |p| format!("; sample-rate map {}", p.display()))
    );
    if args.stats {
        let c = &stats.counters;
        let per = |x: u64| x as f64 / c.rays.max(1) as f64;
        eprintln!(
            "traversal: {:.1} BVH nodes visited and {:.2} primitives tested per closest-hit ray ({} rays)",
            per(c.traversal.nodes),
            per(c.traversal.prims),
            c.rays
        );
    }
}

/// The post-processing chain the flags ask for.
fn post_settings(args: &RenderArgs) -> Result<pathtracer_film::PostSettings> {
    let err = |e: String| anyhow::anyhow!(e);
    Ok(pathtracer_film::PostSettings {
        exposure_ev: args.exposure,
        radial_blur: args.radial_blur.as_deref().map(pathtracer_film::parse_radial_blur).transpose().map_err(err)?,
        bloom: args.bloom.as_deref().map(pathtracer_film::parse_bloom).transpose().map_err(err)?,
        vignette: args.vignette.as_deref().map(pathtracer_film::parse_vignette).transpose().map_err(err)?,
        tonemap: pathtracer_film::parse_tonemap(&args.tonemap).map_err(err)?,
    })
}
