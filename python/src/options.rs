//! Keyword arguments → a [`JobDesc`]: the CLI's long option names, in Python's spelling
//! (`lens_radius=` for `--lens-radius`), mapped through the same library parsers the CLI uses.
use pathtracer_film::PostSettings;
use pathtracer_pipeline::{JobDesc, OutputDesc};
use pathtracer_render::bsdf::{FresnelModel, MicrofacetDistribution};
use pathtracer_render::{Adaptive, Aperture, BounceFilter, DirectStrategy, EnvSampling, IntegratorKind};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;

/// The option names `render(**options)` takes besides its named parameters.
pub const OPTION_NAMES: &[&str] = &[
    "integrator",
    "direct",
    "hemisphere",
    "sampler",
    "sample_count",
    "lens_radius",
    "focal_distance",
    "aperture",
    "rr_depth",
    "no_rr",
    "clamp",
    "only_bounce",
    "max_bounce",
    "bounce_layers",
    "fresnel",
    "microfacet",
    "env_sampling",
    "envmap",
    "camera",
    "cell",
    "adaptive",
    "aovs",
    "denoise",
    "exposure",
    "radial_blur",
    "bloom",
    "vignette",
    "tonemap",
    "bvh",
    "bvh_buckets",
    "bvh_leaf_size",
];

/// The settings the Python functions name as parameters (the rest come as `**options`).
pub struct Named {
    pub spp: Option<i64>,
    pub resolution: Option<(i64, i64)>,
    pub max_depth: Option<i64>,
    pub light_samples: Option<i64>,
    pub seed: Option<i64>,
    pub sample_offset: i64,
    pub threads: Option<i64>,
}

fn value_error(name: &str, value: impl std::fmt::Display, reason: &str) -> PyErr {
    PyValueError::new_err(format!("{name}={value}: {reason}"))
}

/// A whole number in `0..=u32::MAX`, or a `ValueError` naming the setting.
fn to_u32(name: &str, v: i64) -> PyResult<u32> {
    u32::try_from(v).map_err(|_| value_error(name, v, "must be a whole number from 0 to 4294967295"))
}

/// One of the `(name, value)` pairs of `all`, or a `ValueError` listing them.
fn named<T: Copy>(option: &str, value: &str, all: &[(&str, T)]) -> PyResult<T> {
    all.iter().find(|(n, _)| *n == value).map(|&(_, v)| v).ok_or_else(|| {
        let names: Vec<&str> = all.iter().map(|(n, _)| *n).collect();
        value_error(option, format!("'{value}'"), &format!("unknown (one of: {})", names.join(", ")))
    })
}

/// `bvh=`, `bvh_buckets=`, `bvh_leaf_size=`: the CLI's `--bvh`, `--bvh-buckets` (2–256) and
/// `--bvh-leaf-size` (1–8), with the same defaults.
fn bvh_options(options: Option<&Bound<'_, PyDict>>) -> PyResult<pathtracer_accel::BuildOptions> {
    let mut o = pathtracer_accel::BuildOptions::default();
    if let Some(b) = get::<String>(options, "bvh")? {
        o.split = named("bvh", &b, pathtracer_accel::SplitMethod::ALL)?;
    }
    if let Some(n) = get::<i64>(options, "bvh_buckets")? {
        if !(2..=256).contains(&n) {
            return Err(value_error("bvh_buckets", n, "must be in 2..=256"));
        }
        o.buckets = n as usize;
    }
    if let Some(n) = get::<i64>(options, "bvh_leaf_size")? {
        if !(1..=8).contains(&n) {
            return Err(value_error("bvh_leaf_size", n, "must be in 1..=8"));
        }
        o.max_leaf_size = n as usize;
    }
    Ok(o)
}

fn get<'py, T: FromPyObjectOwned<'py>>(options: Option<&Bound<'py, PyDict>>, name: &str) -> PyResult<Option<T>> {
    let Some(d) = options else { return Ok(None) };
    match d.get_item(name)? {
        None => Ok(None),
        Some(v) if v.is_none() => Ok(None),
        Some(v) => v.extract::<T>().map(Some).map_err(|e| {
            let e: PyErr = e.into();
            let why = e.value(d.py()).str().map_or_else(|_| String::new(), |s| s.to_string());
            PyTypeError::new_err(format!("{name}: {why}"))
        }),
    }
}

/// Checks that every key of `options` is an option this package knows.
fn check_names(options: Option<&Bound<'_, PyDict>>, function: &str) -> PyResult<()> {
    let Some(d) = options else { return Ok(()) };
    for k in d.keys() {
        let k: String = k.extract()?;
        if !OPTION_NAMES.contains(&k.as_str()) {
            return Err(PyTypeError::new_err(format!(
                "{function}() got an unexpected keyword argument '{k}' (options: {})",
                OPTION_NAMES.join(", ")
            )));
        }
    }
    Ok(())
}

/// The output settings (denoising and post-processing) that `options` ask for.
pub fn output_desc(options: Option<&Bound<'_, PyDict>>) -> PyResult<OutputDesc> {
    let err = |e: String| PyValueError::new_err(e);
    let exposure: f32 = get(options, "exposure")?.unwrap_or(0.0);
    let radial_blur = match options.map(|d| d.get_item("radial_blur")).transpose()?.flatten() {
        Some(v) if !v.is_none() => Some(pathtracer_film::parse_radial_blur(&v.str()?.to_string()).map_err(err)?),
        _ => None,
    };
    let bloom: Option<String> = get(options, "bloom")?;
    let vignette: Option<String> = get(options, "vignette")?;
    let tonemap: String = get(options, "tonemap")?.unwrap_or_else(|| "clamp".into());
    let post = PostSettings {
        exposure_ev: exposure,
        radial_blur,
        bloom: bloom.as_deref().map(pathtracer_film::parse_bloom).transpose().map_err(err)?,
        vignette: vignette.as_deref().map(pathtracer_film::parse_vignette).transpose().map_err(err)?,
        tonemap: pathtracer_film::parse_tonemap(&tonemap).map_err(err)?,
    };
    let denoise = denoise_option(options)?;
    Ok(OutputDesc {
        // The Python functions return the image the options describe: post-processing applies
        // to the linear (EXR) result too, as the CLI's --post-exr.
        post_exr: true,
        post,
        denoise: denoise.0,
        denoise_fallback: denoise.1,
        ..OutputDesc::default()
    })
}

/// `denoise=`: `True` or `"auto"` (OIDN, else the à-trous filter with a warning), `"oidn"`
/// (refuses if OIDN is missing), `"atrous"`, `False`/`None` (off): the denoiser and whether to
/// fall back.
fn denoise_option(options: Option<&Bound<'_, PyDict>>) -> PyResult<(Option<pathtracer_film::Denoiser>, bool)> {
    use pathtracer_film::Denoiser;
    let Some(v) = options.map(|d| d.get_item("denoise")).transpose()?.flatten() else { return Ok((None, false)) };
    if v.is_none() {
        return Ok((None, false));
    }
    if let Ok(b) = v.extract::<bool>() {
        return Ok(if b { (Some(Denoiser::Oidn), true) } else { (None, false) });
    }
    let name: String = v.extract()?;
    match name.as_str() {
        "auto" => Ok((Some(Denoiser::Oidn), true)),
        "oidn" => Ok((Some(Denoiser::Oidn), false)),
        "atrous" => Ok((Some(Denoiser::Atrous), false)),
        other => Err(pyo3::exceptions::PyValueError::new_err(format!(
            "denoise={other:?}: use True, False, 'auto', 'oidn' or 'atrous'"
        ))),
    }
}

/// Whether `aovs=` asks for AOVs: `True`, or a non-empty list of names.
fn aovs_option(options: Option<&Bound<'_, PyDict>>) -> PyResult<bool> {
    let Some(v) = options.map(|d| d.get_item("aovs")).transpose()?.flatten() else { return Ok(false) };
    if v.is_none() {
        return Ok(false);
    }
    if let Ok(b) = v.extract::<bool>() {
        return Ok(b);
    }
    let names: Vec<String> =
        v.extract().map_err(|_| PyTypeError::new_err("aovs: expected a bool or a list of names"))?;
    for n in &names {
        if !["albedo", "normal", "depth"].contains(&n.as_str()) {
            return Err(value_error("aovs", format!("'{n}'"), "unknown (one of: albedo, normal, depth)"));
        }
    }
    Ok(!names.is_empty())
}

/// The job `scene`, the named settings and `options` describe. `function` names the Python
/// function in messages about unknown options.
pub fn job_desc(
    scene: PathBuf,
    named_settings: &Named,
    options: Option<&Bound<'_, PyDict>>,
    function: &str,
) -> PyResult<JobDesc> {
    check_names(options, function)?;
    let n = named_settings;
    let opt_u32 = |name: &str, v: Option<i64>| v.map(|v| to_u32(name, v)).transpose();
    let resolution = match n.resolution {
        Some((w, h)) => Some([to_u32("resolution", w)?, to_u32("resolution", h)?]),
        None => None,
    };
    let seed = match n.seed {
        Some(s) => Some(u64::try_from(s).map_err(|_| value_error("seed", s, "must be a whole number ≥ 0"))?),
        None => None,
    };
    let threads = match n.threads {
        Some(t) => Some(usize::try_from(t).map_err(|_| value_error("threads", t, "at least one thread is needed"))?),
        None => None,
    };
    let integrator: Option<String> = get(options, "integrator")?;
    let direct: Option<String> = get(options, "direct")?;
    let hemisphere: bool = get(options, "hemisphere")?.unwrap_or(false);
    let aperture: Option<String> = get(options, "aperture")?;
    let rr_depth: Option<i64> = get(options, "rr_depth")?;
    let no_rr: bool = get(options, "no_rr")?.unwrap_or(false);
    let only_bounce: Option<i64> = get(options, "only_bounce")?;
    let max_bounce: Option<i64> = get(options, "max_bounce")?;
    if only_bounce.is_some() && max_bounce.is_some() {
        return Err(PyValueError::new_err("only_bounce and max_bounce cannot be used together"));
    }
    let fresnel: Option<String> = get(options, "fresnel")?;
    let microfacet: Option<String> = get(options, "microfacet")?;
    let env_sampling: Option<String> = get(options, "env_sampling")?;
    let sampler: Option<String> = get(options, "sampler")?;
    let bvh = bvh_options(options)?;
    let sample_count: Option<i64> = get(options, "sample_count")?;
    let cell: Option<(i64, i64, i64, i64)> = get(options, "cell")?;
    let adaptive: Option<(f64, f64)> = get(options, "adaptive")?;
    let adaptive = match adaptive {
        Some((batch, tol)) => {
            let whole = batch >= 1.0 && batch.fract() == 0.0 && batch <= f64::from(u32::MAX);
            if !whole || tol.is_nan() || tol < 0.0 {
                return Err(value_error(
                    "adaptive",
                    format!("({batch}, {tol})"),
                    "the batch must be a whole number ≥ 1 and the tolerance ≥ 0",
                ));
            }
            Some(Adaptive { batch: batch as u32, tolerance: tol as f32 })
        }
        None => None,
    };
    let cell = match cell {
        Some((x, y, dx, dy)) => {
            Some([to_u32("cell", x)?, to_u32("cell", y)?, to_u32("cell", dx)?, to_u32("cell", dy)?])
        }
        None => None,
    };
    let mut bxdf_options = pathtracer_render::bsdf::BxdfOptions::default();
    if let Some(f) = &fresnel {
        bxdf_options.fresnel = named("fresnel", f, FresnelModel::ALL)?;
    }
    if let Some(m) = &microfacet {
        bxdf_options.conductor_distribution = named("microfacet", m, MicrofacetDistribution::ALL)?;
    }
    Ok(JobDesc {
        scene,
        envmap: get::<PathBuf>(options, "envmap")?,
        env_sampling: match &env_sampling {
            Some(s) => named("env_sampling", s, EnvSampling::ALL)?,
            None => EnvSampling::default(),
        },
        camera_file: get::<PathBuf>(options, "camera")?,
        lens_radius: get(options, "lens_radius")?,
        focal_distance: get(options, "focal_distance")?,
        aperture: match &aperture {
            Some(a) => Aperture::parse(a).map_err(|e| PyValueError::new_err(format!("aperture: {e}")))?,
            None => Aperture::Circle,
        },
        spp: opt_u32("spp", n.spp)?,
        max_depth: opt_u32("max_depth", n.max_depth)?,
        light_samples: opt_u32("light_samples", n.light_samples)?,
        seed,
        resolution,
        integrator: match &integrator {
            Some(s) => named("integrator", s, IntegratorKind::ALL)?,
            None => IntegratorKind::default(),
        },
        direct: match (&direct, hemisphere) {
            (_, true) => DirectStrategy::Hemisphere,
            (Some(s), false) => named("direct", s, DirectStrategy::ALL)?,
            (None, false) => DirectStrategy::default(),
        },
        rr_depth: if no_rr { None } else { Some(opt_u32("rr_depth", rr_depth)?.unwrap_or(5)) },
        bounces: match (only_bounce, max_bounce) {
            (Some(k), _) => BounceFilter::Only(to_u32("only_bounce", k)?),
            (_, Some(k)) => BounceFilter::UpTo(to_u32("max_bounce", k)?),
            _ => BounceFilter::All,
        },
        bxdf_options,
        clamp: get(options, "clamp")?,
        sampler: match &sampler {
            Some(s) => Some(named("sampler", s, pathtracer_render::SamplerKind::ALL)?),
            None => None,
        },
        sample_count: opt_u32("sample_count", sample_count)?,
        adaptive,
        cell,
        sample_offset: to_u32("sample_offset", n.sample_offset)?,
        bounce_layers: get(options, "bounce_layers")?.unwrap_or(false),
        aovs: aovs_option(options)?,
        threads,
        bvh,
        output: output_desc(options)?,
        ..JobDesc::default()
    })
}
