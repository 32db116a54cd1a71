//! `pathtracer view`: the interactive viewer in the browser (the `pathtracer-viewer` crate).
use crate::bvh_args::BvhArgs;
use anyhow::{Result, bail};
use clap::Args;
use pathtracer_viewer::engine::{SceneSource, Settings};
use pathtracer_viewer::server::ServeOptions;
use std::path::PathBuf;

/// Options of `pathtracer view`.
#[derive(Args, Debug)]
pub struct ViewArgs {
    /// The scene file.
    pub scene: PathBuf,

    /// Address to listen on. Anything but a loopback address lets other machines in (the
    /// viewer has no authentication): prefer an SSH tunnel.
    #[arg(long, default_value = "127.0.0.1")]
    pub host: String,

    /// Port to listen on (0: any free port).
    #[arg(long, default_value_t = 8080)]
    pub port: u16,

    /// Do not open the page in a browser.
    #[arg(long = "no-open")]
    pub no_open: bool,

    #[command(flatten)]
    pub bvh: BvhArgs,

    /// Target samples per pixel of the progressive render.
    #[arg(short = 's', long = "spp", value_name = "N", default_value_t = 256)]
    pub spp: u32,

    /// Samples per area light.
    #[arg(short = 'l', long = "light-samples", value_name = "N", default_value_t = 1)]
    pub light_samples: u32,

    /// Maximum ray depth (CS184's convention: 0 = emission, 1 = direct light).
    #[arg(short = 'm', long = "max-depth", value_name = "N", default_value_t = 5)]
    pub max_depth: u32,

    /// Keep only the light that took exactly K bounces.
    #[arg(long = "only-bounce", value_name = "K")]
    pub only_bounce: Option<u32>,

    /// Bound each indirect contribution's largest component to L (as for rendering).
    #[arg(long, value_name = "L")]
    pub clamp: Option<f32>,

    /// Render threads [default: all cores].
    #[arg(short = 't', long = "threads", value_name = "N")]
    pub threads: Option<usize>,

    /// Image size (CS184's framing: the pixel focal length of an 800×600 view is kept).
    #[arg(short = 'r', long = "resolution", num_args = 2, value_names = ["W", "H"], default_values_t = [800, 600])]
    pub resolution: Vec<u32>,

    /// Seed of the first pass (pass i uses SEED + i).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub seed: u64,

    /// `path`, `direct` or `normals`.
    #[arg(long, value_name = "NAME", default_value = "path")]
    pub integrator: String,

    /// Direct-light strategy: `mis`, `lights`, `bsdf` or `hemisphere`.
    #[arg(long, value_name = "STRATEGY", default_value = "mis")]
    pub direct: String,

    /// Adaptive sampling (CS184's -a BATCH TOL).
    #[arg(short = 'a', num_args = 2, value_names = ["BATCH", "TOL"])]
    pub adaptive: Option<Vec<f32>>,

    /// Thin-lens aperture radius.
    #[arg(short = 'b', long = "lens-radius", value_name = "R", default_value_t = 0.0)]
    pub lens_radius: f32,

    /// Focal distance [default: the distance to the camera's target].
    #[arg(short = 'd', long = "focal-distance", value_name = "D")]
    pub focal_distance: Option<f32>,

    /// Aperture shape: `circle`, `square` or `polygon:N[:ROTATION]`.
    #[arg(long, value_name = "SHAPE", default_value = "circle")]
    pub aperture: String,

    /// Environment map (`.exr` or `.hdr`); repeat to offer several in the page's list (the
    /// first is used at start). The page can only choose among these.
    #[arg(short = 'e', value_name = "FILE")]
    pub envmaps: Vec<PathBuf>,

    /// Camera settings file written by CS184's `D` key (or the viewer's "save camera").
    #[arg(short = 'c', long = "camera", value_name = "FILE")]
    pub camera_file: Option<PathBuf>,

    /// Exposure in stops.
    #[arg(long, value_name = "EV", default_value_t = 0.0, allow_negative_numbers = true)]
    pub exposure: f32,

    /// Tone map: clamp, reinhard or aces.
    #[arg(long, value_name = "CURVE", default_value = "clamp")]
    pub tonemap: String,
}

/// Runs the viewer until Ctrl-C.
pub fn run(args: &ViewArgs) -> Result<()> {
    let (width, height) = (args.resolution[0], args.resolution[1]);
    if args.threads == Some(0) {
        bail!("-t 0: at least one thread is needed");
    }
    let adaptive = match args.adaptive.as_deref() {
        Some([batch, tol]) => {
            if !(*batch >= 1.0 && batch.fract() == 0.0 && *tol >= 0.0) {
                bail!("-a {batch} {tol}: the batch must be a whole number ≥ 1 and the tolerance ≥ 0");
            }
            Some((*batch as u32, *tol))
        }
        _ => None,
    };
    if let Some(d) = args.focal_distance
        && !(d > 0.0 && d.is_finite())
    {
        bail!("-d {d}: the focal distance must be positive");
    }
    let settings = Settings {
        integrator: args.integrator.clone(),
        direct: args.direct.clone(),
        spp: args.spp,
        max_depth: args.max_depth,
        light_samples: args.light_samples,
        lens_radius: args.lens_radius,
        focal_distance: args.focal_distance.unwrap_or(0.0),
        aperture: args.aperture.clone(),
        envmap: usize::from(!args.envmaps.is_empty()),
        exposure: args.exposure,
        tonemap: args.tonemap.clone(),
        only_bounce: args.only_bounce,
        clamp: args.clamp,
        adaptive,
        seed: args.seed,
        ..Settings::default()
    };
    let config = pathtracer_viewer::ViewConfig {
        source: SceneSource {
            path: args.scene.clone(),
            envmaps: args.envmaps.clone(),
            width,
            height,
            camera_file: args.camera_file.clone(),
            bvh: args.bvh.options(),
            threads: args.threads,
        },
        settings,
        serve: ServeOptions { host: args.host.clone(), port: args.port, open: !args.no_open },
        camera_dir: std::env::current_dir()?,
    };
    pathtracer_viewer::run(config)?;
    Ok(())
}
