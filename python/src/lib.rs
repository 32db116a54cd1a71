//! `pathtracer._native`: the Rust side of the `pathtracer` Python package. The Python modules
//! (`pathtracer/__init__.py`, `pathtracer/distributed.py`) wrap it; arrays cross as bytes
//! (little-endian `f32`/`u32`, row-major, row 0 at the top) that the Python side views with
//! `numpy.frombuffer`, which keeps the extension on the stable ABI (abi3).
//!
//! Renders run on a separate thread with the GIL released; the calling thread waits in steps
//! of at most 50 ms, checking for signals (Ctrl-C cancels the render: the tiles in flight
//! finish, then `KeyboardInterrupt` is raised) and calling the progress callback.
mod options;

use options::{Named, job_desc};
use pathtracer_film::{FilmError, FilmState, Image, OutputFormat};
use pathtracer_pipeline::{Job, OutputDesc, PipelineError, Progress, Setting, processed_image, resolve_denoiser};
use pathtracer_scene::LoadError;
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyFileNotFoundError, PyOSError, PyRuntimeError, PyUserWarning, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use std::ffi::CString;
use std::io::ErrorKind;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Condvar, Mutex};
use std::time::Duration;

create_exception!(
    pathtracer,
    SceneError,
    PyException,
    "A scene file (or a file it refers to) exists but cannot be used: a syntax error, a missing element, an unsupported format or feature."
);

/// How often the waiting thread checks for Ctrl-C and reports progress.
const POLL: Duration = Duration::from_millis(50);

/// The keyword a setting has in the Python API.
fn keyword(setting: Setting) -> &'static str {
    match setting {
        Setting::Spp => "spp",
        Setting::Resolution => "resolution",
        Setting::Threads => "threads",
        Setting::Bounce => "only_bounce/max_bounce",
        Setting::Adaptive => "adaptive",
        Setting::LensRadius => "lens_radius",
        Setting::FocalDistance => "focal_distance",
        Setting::Cell => "cell",
        Setting::BounceLayers => "bounce_layers",
        Setting::Aovs => "aovs",
        Setting::Exposure => "exposure",
        Setting::SampleOffset => "sample_offset",
        Setting::Checkpoint => "checkpoint",
        Setting::Clamp => "clamp",
        _ => "an option",
    }
}

fn io_error(kind: ErrorKind, message: String) -> PyErr {
    match kind {
        ErrorKind::NotFound => PyFileNotFoundError::new_err(message),
        _ => PyOSError::new_err(message),
    }
}

/// A film-file error as a Python exception.
fn film_error(e: FilmError) -> PyErr {
    let message = e.to_string();
    match e {
        FilmError::Io { source, .. } => io_error(source.kind(), message),
        FilmError::UnsupportedFormat { .. } => PyValueError::new_err(message),
        _ => PyValueError::new_err(message),
    }
}

/// The pipeline's error as a Python exception, with the CLI's message (the settings named by
/// their keywords instead of their flags).
fn py_error(e: PipelineError) -> PyErr {
    let message = e.to_string();
    match e {
        PipelineError::Load(LoadError::Io { source, .. }) => io_error(source.kind(), message),
        PipelineError::Load(_) | PipelineError::BadHints { .. } => SceneError::new_err(message),
        PipelineError::Film(f) => film_error(f),
        PipelineError::InvalidSetting { setting: Setting::Bounce, value, reason } => {
            PyValueError::new_err(format!("bounce {value} is {reason} max_depth: raise max_depth"))
        }
        PipelineError::InvalidSetting { setting, value, reason } => match setting {
            Setting::BounceLayers | Setting::Aovs => PyValueError::new_err(format!("{} {reason}", keyword(setting))),
            _ => PyValueError::new_err(format!("{}={value}: {reason}", keyword(setting))),
        },
        PipelineError::CameraFile { path, .. } if !path.exists() => PyFileNotFoundError::new_err(message),
        PipelineError::Io { source, .. } => io_error(source.kind(), message),
        PipelineError::Threads(_) => PyRuntimeError::new_err(message),
        _ => PyValueError::new_err(message),
    }
}

/// Little-endian `f32` RGB triples of `image`.
fn rgb_bytes(image: &Image) -> Vec<u8> {
    image.pixels.iter().flat_map(|p| [p.x, p.y, p.z]).flat_map(f32::to_le_bytes).collect()
}

/// A file name under the system's temporary folder that no other call of this process uses.
fn temp_path(ext: &str) -> PathBuf {
    static NEXT: AtomicU64 = AtomicU64::new(0);
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    std::env::temp_dir().join(format!("pathtracer-py-{}-{n}.{ext}", std::process::id()))
}

/// A render's result: the accumulated samples (per-pixel sums and counts, AOVs, bounce layers,
/// the sample ranges) and the output settings (denoising, post-processing) its image gets.
#[pyclass(module = "pathtracer._native", name = "Film")]
#[derive(Clone)]
struct PyFilm {
    state: FilmState,
    output: OutputDesc,
}

impl PyFilm {
    /// The processed image (`None`: the plain mean). OIDN that cannot be loaded falls back to
    /// the à-trous filter only when the render asked for `denoise=True` (auto).
    fn shown(&self) -> Result<Option<Image>, PipelineError> {
        let (denoiser, warning) = resolve_denoiser(&self.output)?;
        if let Some(w) = warning {
            eprintln!("warning: {w}");
        }
        Ok(processed_image(&self.state, &self.output, denoiser, false, true)?.0)
    }
}

#[pymethods]
impl PyFilm {
    /// Image width in pixels.
    #[getter]
    fn width(&self) -> u32 {
        self.state.width()
    }

    /// Image height in pixels.
    #[getter]
    fn height(&self) -> u32 {
        self.state.height()
    }

    /// The sample-index ranges `[start, end)` the film holds.
    #[getter]
    fn ranges(&self) -> Vec<(u32, u32)> {
        self.state.meta.ranges.clone()
    }

    /// Samples per pixel of all ranges.
    #[getter]
    fn spp(&self) -> u64 {
        self.state.meta.total_samples()
    }

    /// Whether every pixel of the region holds all samples of the film's ranges.
    #[getter]
    fn complete(&self) -> bool {
        self.state.is_complete()
    }

    /// The image (denoised and post-processed as the render asked) as f32 RGB bytes.
    fn image_bytes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let image = py.detach(|| self.shown()).map_err(py_error)?.unwrap_or_else(|| self.state.image());
        Ok(PyBytes::new(py, &rgb_bytes(&image)))
    }

    /// The plain mean (no denoising, no post-processing) as f32 RGB bytes.
    fn mean_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &rgb_bytes(&self.state.image()))
    }

    /// Per-pixel sample counts as u32 bytes.
    fn counts_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        let b: Vec<u8> = self.state.pixels.iter().flat_map(|p| p.count.to_le_bytes()).collect();
        PyBytes::new(py, &b)
    }

    /// Per-pixel radiance sums (f64 RGB bytes).
    fn sums_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        let b: Vec<u8> =
            self.state.pixels.iter().flat_map(|p| [p.sum.x, p.sum.y, p.sum.z]).flat_map(f64::to_le_bytes).collect();
        PyBytes::new(py, &b)
    }

    /// The AOV images (albedo, normal, depth) as f32 RGB bytes, or `None` without AOVs.
    #[allow(clippy::type_complexity)]
    fn aov_bytes<'py>(
        &self,
        py: Python<'py>,
    ) -> Option<(Bound<'py, PyBytes>, Bound<'py, PyBytes>, Bound<'py, PyBytes>)> {
        let [a, n, d] = self.state.aov_means()?.images(self.state.width(), self.state.height());
        Some((PyBytes::new(py, &rgb_bytes(&a)), PyBytes::new(py, &rgb_bytes(&n)), PyBytes::new(py, &rgb_bytes(&d))))
    }

    /// Bounce layers per pixel (0 without bounce layers).
    #[getter]
    fn bounce_layers(&self) -> usize {
        self.state.bounce_layers
    }

    /// The mean of bounce layer `k` as f32 RGB bytes.
    fn bounce_bytes<'py>(&self, py: Python<'py>, k: usize) -> PyResult<Bound<'py, PyBytes>> {
        if k >= self.state.bounce_layers {
            return Err(PyValueError::new_err(format!(
                "bounce {k}: the film has {} bounce layers",
                self.state.bounce_layers
            )));
        }
        Ok(PyBytes::new(py, &rgb_bytes(&self.state.bounce_image(k))))
    }

    /// Adds the samples of `other` (another part of the same job, with disjoint sample ranges).
    fn merge(&mut self, py: Python<'_>, other: &PyFilm) -> PyResult<()> {
        let other = &other.state;
        py.detach(|| self.state.merge(other)).map_err(|e| PyValueError::new_err(format!("cannot merge the films: {e}")))
    }

    /// Writes the image to `path`: `.exr` (the image, and the film state to resume or merge)
    /// or `.png` (sRGB, 8 bits).
    fn write(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let shown = py.detach(|| self.shown()).map_err(py_error)?;
        py.detach(|| match OutputFormat::from_path(&path)? {
            OutputFormat::Exr => self.state.write_exr(&path, shown.as_ref(), &[]),
            _ => pathtracer_film::write_image(&shown.unwrap_or_else(|| self.state.image()), &path),
        })
        .map_err(film_error)
    }

    /// The film state as the bytes of its EXR file (what `Film.from_exr_bytes` reads).
    fn to_exr_bytes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let path = temp_path("exr");
        let bytes = py.detach(|| {
            let r = self.state.write_exr(&path, None, &[]).map_err(film_error).and_then(|()| {
                std::fs::read(&path).map_err(|e| io_error(e.kind(), format!("{}: {e}", path.display())))
            });
            let _ = std::fs::remove_file(&path);
            r
        })?;
        Ok(PyBytes::new(py, &bytes))
    }

    /// A film from the bytes of an EXR file this renderer wrote.
    #[staticmethod]
    fn from_exr_bytes(py: Python<'_>, data: Vec<u8>) -> PyResult<PyFilm> {
        let path = temp_path("exr");
        let state = py.detach(|| {
            let r = std::fs::write(&path, &data)
                .map_err(|e| io_error(e.kind(), format!("{}: {e}", path.display())))
                .and_then(|()| FilmState::read_exr(&path).map_err(film_error));
            let _ = std::fs::remove_file(&path);
            r
        })?;
        Ok(PyFilm { state, output: OutputDesc::default() })
    }

    /// The film of an EXR file this renderer wrote.
    #[staticmethod]
    fn read(py: Python<'_>, path: PathBuf) -> PyResult<PyFilm> {
        let state = py.detach(|| FilmState::read_exr(&path)).map_err(film_error)?;
        Ok(PyFilm { state, output: OutputDesc::default() })
    }

    /// The same samples with the denoising and post-processing `options` ask for.
    #[pyo3(signature = (**options))]
    fn with_output(&self, options: Option<&Bound<'_, PyDict>>) -> PyResult<PyFilm> {
        Ok(PyFilm { state: self.state.clone(), output: options::output_desc(options)? })
    }

    fn __repr__(&self) -> String {
        format!(
            "Film({}×{}, samples {}{})",
            self.state.width(),
            self.state.height(),
            self.state.meta.ranges_text(),
            if self.state.aovs.is_empty() { "" } else { ", AOVs" }
        )
    }
}

/// What `load_scene` tells about a scene.
#[pyfunction]
fn load_scene(py: Python<'_>, path: PathBuf) -> PyResult<Bound<'_, PyDict>> {
    let scene = py.detach(|| pathtracer_scene::load(&path)).map_err(|e| py_error(PipelineError::Load(e)))?;
    let d = PyDict::new(py);
    d.set_item("path", &path)?;
    d.set_item("triangles", scene.triangle_count())?;
    d.set_item("meshes", scene.meshes.len())?;
    d.set_item("spheres", scene.spheres.len())?;
    d.set_item("lights", scene.lights.len())?;
    d.set_item("materials", scene.materials.len())?;
    let b = scene.bounds();
    d.set_item("bounds", ((b.min.x, b.min.y, b.min.z), (b.max.x, b.max.y, b.max.z)))?;
    let camera = scene.camera.map(|c| {
        let m = c.camera_to_world;
        let eye = m.w_axis.truncate();
        let forward = -m.z_axis.truncate();
        let up = m.y_axis.truncate();
        (c.hfov, c.vfov, (eye.x, eye.y, eye.z), (forward.x, forward.y, forward.z), (up.x, up.y, up.z))
    });
    d.set_item("camera", camera)?;
    d.set_item("files", scene.files.iter().map(|p| p.to_string_lossy().into_owned()).collect::<Vec<_>>())?;
    d.set_item("warnings", scene.warnings)?;
    d.set_item("hints", scene.render_settings.map(|h| (h.spp, h.max_depth, h.light_samples, h.resolution, h.seed)))?;
    Ok(d)
}

/// Emits each of `warnings` as a Python `UserWarning`.
fn warn_all(py: Python<'_>, warnings: &[String]) -> PyResult<()> {
    for w in warnings {
        let message = CString::new(w.replace('\0', " ")).unwrap_or_default();
        PyErr::warn(py, &py.get_type::<PyUserWarning>(), &message, 2)?;
    }
    Ok(())
}

/// Renders `scene` and returns its film. `progress(samples_done, samples_total, spp_done,
/// passes, elapsed_seconds)` is called from this thread about every 50 ms while rendering.
#[pyfunction]
#[pyo3(signature = (scene, spp, resolution, max_depth, light_samples, seed, sample_offset, threads, progress=None, **options))]
#[allow(clippy::too_many_arguments)]
fn render_film(
    py: Python<'_>,
    scene: PathBuf,
    spp: Option<i64>,
    resolution: Option<(i64, i64)>,
    max_depth: Option<i64>,
    light_samples: Option<i64>,
    seed: Option<i64>,
    sample_offset: i64,
    threads: Option<i64>,
    progress: Option<Bound<'_, PyAny>>,
    options: Option<&Bound<'_, PyDict>>,
) -> PyResult<PyFilm> {
    let named = Named { spp, resolution, max_depth, light_samples, seed, sample_offset, threads };
    let mut desc = job_desc(scene, &named, options, "render")?;
    // The job wants an output file to check; the Python API writes only on Film.write.
    let scratch = temp_path("exr");
    desc.output.path = Some(scratch);
    let mut job = py.detach(|| Job::prepare(desc)).map_err(py_error)?;
    warn_all(py, &job.warnings)?;

    let cancel = AtomicBool::new(false);
    let latest: Mutex<Option<Progress>> = Mutex::new(None);
    let done = (Mutex::new(false), Condvar::new());
    let mut raised: Option<PyErr> = None;
    let outcome = std::thread::scope(|s| {
        let worker = s.spawn(|| {
            let r = job.run(&|p| *latest.lock().unwrap_or_else(|e| e.into_inner()) = Some(*p), &cancel);
            *done.0.lock().unwrap_or_else(|e| e.into_inner()) = true;
            done.1.notify_all();
            r
        });
        loop {
            let finished = py.detach(|| {
                let g = done.0.lock().unwrap_or_else(|e| e.into_inner());
                let (g, _) = done.1.wait_timeout_while(g, POLL, |d| !*d).unwrap_or_else(|e| e.into_inner());
                *g
            });
            if let Err(e) = py.check_signals() {
                raised = Some(e);
            } else if let Some(cb) = &progress {
                let p = latest.lock().unwrap_or_else(|e| e.into_inner()).take();
                if let Some(p) = p
                    && let Err(e) =
                        cb.call1((p.samples_done, p.samples_total, p.spp_done, p.passes, p.elapsed.as_secs_f64()))
                {
                    raised = Some(e);
                }
            }
            if raised.is_some() {
                cancel.store(true, Ordering::SeqCst);
            }
            if finished || raised.is_some() {
                break;
            }
        }
        py.detach(|| worker.join())
    });
    if let Some(e) = raised {
        return Err(e);
    }
    let stats = match outcome {
        Ok(r) => r.map_err(py_error)?,
        Err(_) => return Err(PyRuntimeError::new_err("the render thread panicked")),
    };
    if stats.cancelled {
        return Err(PyRuntimeError::new_err("the render was cancelled"));
    }
    let output = job.desc.output.clone();
    Ok(PyFilm { state: job.film, output })
}

/// The film's mean image of an EXR file as f32 RGB bytes with its size (for comparisons).
#[pyfunction]
fn read_exr_image(py: Python<'_>, path: PathBuf) -> PyResult<(u32, u32, Bound<'_, PyBytes>)> {
    let image = py.detach(|| pathtracer_film::metrics::read_exr(&path)).map_err(|e| {
        if Path::new(&path).exists() { PyValueError::new_err(e) } else { PyFileNotFoundError::new_err(e) }
    })?;
    Ok((image.width, image.height, PyBytes::new(py, &rgb_bytes(&image))))
}

/// The native part of the `pathtracer` package.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("SceneError", m.py().get_type::<SceneError>())?;
    m.add_class::<PyFilm>()?;
    m.add_function(wrap_pyfunction!(render_film, m)?)?;
    m.add_function(wrap_pyfunction!(load_scene, m)?)?;
    m.add_function(wrap_pyfunction!(read_exr_image, m)?)?;
    m.add("OPTION_NAMES", options::OPTION_NAMES.to_vec())?;
    Ok(())
}
