//! Finishing a job: denoise, post-process, crop and write the image, its film state and the
//! sample-rate map.
use crate::error::PipelineError;
use crate::job::OutputDesc;
use crate::prepare::Job;
use pathtracer_film::{DenoiseParams, FilmState, Image, OutputFormat};
use std::path::{Path, PathBuf};

/// The files a write produced.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Written {
    /// The image.
    pub image: PathBuf,
    /// The file with the film state, to resume or merge (the image itself for EXR output).
    pub state: Option<PathBuf>,
    /// The sample-rate map (adaptive sampling).
    pub rate_map: Option<PathBuf>,
}

/// The image `output` makes of `film`: denoised with the AOV-guided filter if it asks (and the
/// film has AOVs), then post-processed if `apply_post`; `None` when that is the plain mean.
/// What [`Job::image`] shows; a front end that merges films applies it to the merged one.
#[must_use]
pub fn processed_image(film: &FilmState, output: &OutputDesc, apply_post: bool) -> Option<Image> {
    let mut image = None;
    if output.denoise
        && let Some((albedo, normal, depth)) = film.aov_images()
    {
        let aovs = pathtracer_film::Aovs {
            albedo: albedo.pixels,
            normal: normal.pixels,
            depth: depth.pixels.iter().map(|d| d.x).collect(),
        };
        image = Some(pathtracer_film::denoise(&film.image(), &aovs, &DenoiseParams::default()));
    }
    if apply_post && !output.post.is_identity() {
        let img = image.unwrap_or_else(|| film.image());
        image = Some(pathtracer_film::apply(&img, &output.post));
    }
    image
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
    #[must_use]
    pub fn image(&self) -> Image {
        self.processed().unwrap_or_else(|| self.film.image())
    }

    /// The processed image, or `None` when the output shows the plain mean.
    fn processed(&self) -> Option<Image> {
        let out = &self.desc.output;
        processed_image(&self.film, out, !self.is_exr() || out.post_exr)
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
        let shown = self.processed();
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
        let mut written = Written { image: self.output.clone(), ..Written::default() };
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
