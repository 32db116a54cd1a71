//! Finishing a job: denoise, post-process, crop and write the image, its film state and the
//! sample-rate map.
use crate::error::PipelineError;
use crate::job::OutputDesc;
use crate::prepare::Job;
use pathtracer_film::{DenoiseOptions, Denoiser, FilmState, Image, OutputFormat};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The files a write produced.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Written {
    /// The image.
    pub image: PathBuf,
    /// The file with the film state, to resume or merge (the image itself for EXR output).
    pub state: Option<PathBuf>,
    /// The sample-rate map (adaptive sampling).
    pub rate_map: Option<PathBuf>,
    /// Time spent denoising, when the image was denoised.
    pub denoise_time: Option<Duration>,
}

/// The image a film shows once the output's processing is applied: denoised with `denoiser`
/// (`noisy_aux`: the AOVs are noisy, e.g. under depth of field), then post-processed when
/// `apply_post`; `None` when nothing applies (the plain mean). Also the time spent denoising.
///
/// # Errors
/// [`PipelineError::Film`] when the denoiser fails.
pub fn processed_image(
    film: &FilmState,
    output: &OutputDesc,
    denoiser: Option<Denoiser>,
    noisy_aux: bool,
    apply_post: bool,
) -> Result<(Option<Image>, Option<Duration>), PipelineError> {
    let mut image = None;
    let mut denoise_time = None;
    if let Some(denoiser) = denoiser
        && let Some(aovs) = film.aov_means()
    {
        let options =
            DenoiseOptions { noisy_aux, oidn_library: output.oidn_library.clone(), ..DenoiseOptions::default() };
        let t = Instant::now();
        image = Some(pathtracer_film::denoise_with(denoiser, &film.image(), &aovs, &options)?);
        denoise_time = Some(t.elapsed());
    }
    if apply_post && !output.post.is_identity() {
        let img = image.unwrap_or_else(|| film.image());
        image = Some(pathtracer_film::apply(&img, &output.post));
    }
    Ok((image, denoise_time))
}

/// The denoiser `output` asks for, as it can run here: OIDN when its library loads; else, with
/// [`OutputDesc::denoise_fallback`], the à-trous filter and a warning saying why.
///
/// # Errors
/// [`PipelineError::Film`] when OIDN is asked for without fallback and cannot be loaded.
pub fn resolve_denoiser(output: &OutputDesc) -> Result<(Option<Denoiser>, Option<String>), PipelineError> {
    match output.denoise {
        Some(Denoiser::Oidn) => {
            let options = DenoiseOptions { oidn_library: output.oidn_library.clone(), ..Default::default() };
            match pathtracer_film::denoiser_available(Denoiser::Oidn, &options) {
                Ok(_) => Ok((Some(Denoiser::Oidn), None)),
                Err(e) if output.denoise_fallback => {
                    Ok((Some(Denoiser::Atrous), Some(format!("{e}; denoising with the à-trous filter instead"))))
                }
                Err(e) => Err(e.into()),
            }
        }
        other => Ok((other, None)),
    }
}

/// Where a PNG render keeps its film state when one is needed (interrupt, checkpoint):
/// `out.png` → `out.film.exr`.
#[must_use]
pub fn state_path_for(output: &Path) -> PathBuf {
    let stem = output.file_stem().map_or_else(|| "render".into(), |s| s.to_string_lossy().into_owned());
    output.with_file_name(format!("{stem}.film.exr"))
}

impl Job {
    fn is_exr(&self) -> bool {
        OutputFormat::from_path(&self.output).is_ok_and(|f| f == OutputFormat::Exr)
    }

    /// The finished image at the full frame: the film's mean, denoised and post-processed as
    /// the output asks (post-processing only for PNG output unless `post_exr`).
    ///
    /// # Errors
    /// [`PipelineError::Film`] when the denoiser fails.
    pub fn image(&self) -> Result<Image, PipelineError> {
        Ok(self.processed()?.0.unwrap_or_else(|| self.film.image()))
    }

    /// The processed image (`None` when the output shows the plain mean) and the time spent
    /// denoising.
    fn processed(&self) -> Result<(Option<Image>, Option<Duration>), PipelineError> {
        let out = &self.desc.output;
        processed_image(&self.film, out, self.denoiser, self.camera.lens.radius > 0.0, !self.is_exr() || out.post_exr)
    }

    /// The cell to crop to, if the output is cropped.
    fn crop(&self) -> Option<[u32; 4]> {
        self.desc.cell.filter(|_| self.desc.output.crop)
    }

    /// Writes the output: the image (EXR output carries the film state: the plain mean as
    /// `R,G,B`, or as `raw.*` under a processed image), and the sample-rate map with adaptive
    /// sampling. Each file is written to a temporary name and renamed.
    ///
    /// # Errors
    /// [`PipelineError::Film`] when a file cannot be written.
    pub fn write(&self) -> Result<Written, PipelineError> {
        self.write_with(false)
    }

    /// As [`Job::write`], and for PNG output also the film state beside it
    /// ([`state_path_for`]), so that the render can be resumed: what an interrupt and a
    /// checkpoint write.
    ///
    /// # Errors
    /// As [`Job::write`].
    pub fn write_state(&self) -> Result<Written, PipelineError> {
        self.write_with(true)
    }

    fn write_with(&self, with_state: bool) -> Result<Written, PipelineError> {
        let (shown, denoise_time) = self.processed()?;
        let cropped = |img: Image| match self.crop() {
            Some([x, y, w, h]) => img.crop(x, y, w, h),
            None => img,
        };
        let film_for_file = || -> FilmState {
            match self.crop() {
                Some([x, y, w, h]) => self.film.crop(x, y, w, h),
                None => self.film.clone(),
            }
        };
        let mut written = Written { image: self.output.clone(), denoise_time, ..Written::default() };
        if self.is_exr() {
            let film = film_for_file();
            film.write_exr(&self.output, shown.map(cropped).as_ref(), &[])?;
            written.state = Some(self.output.clone());
        } else {
            let image = cropped(shown.unwrap_or_else(|| self.film.image()));
            write_atomically(&self.output, |tmp| pathtracer_film::write_image(&image, tmp))?;
            if with_state {
                let path = state_path_for(&self.output);
                film_for_file().write_exr(&path, None, &[])?;
                written.state = Some(path);
            }
        }
        if let Some(p) = &self.rate_map {
            let (w, h) = (self.film.width(), self.film.height());
            write_atomically(p, |tmp| {
                pathtracer_film::write_rate_map(tmp, w, h, &self.film.counts(), self.settings.spp)
            })?;
            written.rate_map = Some(p.clone());
        }
        Ok(written)
    }
}

/// Runs `write` on a temporary file beside `path` (same extension), then renames it to `path`.
fn write_atomically(
    path: &Path,
    write: impl FnOnce(&Path) -> Result<(), pathtracer_film::FilmError>,
) -> Result<(), PipelineError> {
    let name = path.file_name().map_or_else(|| "image".into(), |n| n.to_string_lossy().into_owned());
    let tmp = path.with_file_name(format!(".{}.tmp.{name}", std::process::id()));
    if let Err(e) = write(&tmp) {
        let _ = std::fs::remove_file(&tmp);
        return Err(rename_err(e, &tmp, path).into());
    }
    std::fs::rename(&tmp, path).map_err(|source| {
        let _ = std::fs::remove_file(&tmp);
        PipelineError::Film(pathtracer_film::FilmError::Io { path: path.to_path_buf(), source })
    })
}

/// An error about the temporary file, told about the real one.
fn rename_err(e: pathtracer_film::FilmError, tmp: &Path, path: &Path) -> pathtracer_film::FilmError {
    use pathtracer_film::FilmError as E;
    let fix = |p: PathBuf| if p == tmp { path.to_path_buf() } else { p };
    match e {
        E::Io { path: p, source } => E::Io { path: fix(p), source },
        E::Encode { path: p, message } => E::Encode { path: fix(p), message },
        E::UnsupportedFormat { path: p, ext } => E::UnsupportedFormat { path: fix(p), ext },
        other => other,
    }
}
