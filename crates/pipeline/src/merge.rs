//! Merging films rendered apart: parts of one job with disjoint sample ranges.
use crate::error::PipelineError;
use pathtracer_film::{FilmState, OutputFormat};
use std::path::{Path, PathBuf};

/// Reads the film of every file in `inputs`, adds them (in the order of their first sample
/// index, so the result does not depend on the order given), and returns the merged film.
///
/// # Errors
/// [`PipelineError::Film`] for a file that cannot be read or has no film state;
/// [`PipelineError::Incompatible`], naming the file, for parts of different scenes or settings,
/// overlapping sample ranges, or incomplete (interrupted) parts.
pub fn merge_films(inputs: &[PathBuf]) -> Result<FilmState, PipelineError> {
    let mut films = Vec::with_capacity(inputs.len());
    for p in inputs {
        films.push((p.clone(), FilmState::read_exr(p)?));
    }
    films.sort_by_key(|(_, f)| f.meta.ranges.first().copied().unwrap_or((0, 0)));
    let mut parts = films.into_iter();
    let Some((first_path, mut merged)) = parts.next() else {
        return Err(PipelineError::Incompatible { path: PathBuf::from("(none)"), message: "no films to merge".into() });
    };
    if !merged.is_complete() {
        let (min, max) = merged.count_range();
        return Err(PipelineError::Incompatible {
            path: first_path,
            message: format!(
                "the film is incomplete (its pixels hold {min}..{max} of {} samples): resume it first",
                merged.meta.total_samples()
            ),
        });
    }
    for (path, film) in parts {
        merged.merge(&film).map_err(|e| PipelineError::Incompatible {
            path: path.clone(),
            message: format!("cannot be merged with {}: {e}", first_path.display()),
        })?;
    }
    Ok(merged)
}

/// [`merge_films`], written to `output` (an `.exr` file) with its film state.
///
/// # Errors
/// As [`merge_films`], and [`PipelineError::Film`] when `output` is not an EXR path or cannot
/// be written.
pub fn merge_files(inputs: &[PathBuf], output: &Path) -> Result<FilmState, PipelineError> {
    if pathtracer_film::check_writable(output)? != OutputFormat::Exr {
        return Err(PipelineError::Film(pathtracer_film::FilmError::UnsupportedFormat {
            path: output.to_path_buf(),
            ext: output.extension().map_or_else(String::new, |e| e.to_string_lossy().into_owned()),
        }));
    }
    let merged = merge_films(inputs)?;
    merged.write_exr(output, None, &[])?;
    Ok(merged)
}
