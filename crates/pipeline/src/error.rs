//! The pipeline's error type.
use std::path::PathBuf;

/// A setting of a [`JobDesc`](crate::JobDesc), named in [`PipelineError::InvalidSetting`] so
/// that a front end can name it its own way (a command-line flag, a keyword argument).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Setting {
    /// Samples per pixel.
    Spp,
    /// Image size.
    Resolution,
    /// Render threads.
    Threads,
    /// The bounce kept alone or up to (`BounceFilter`).
    Bounce,
    /// Adaptive sampling's batch and tolerance.
    Adaptive,
    /// Thin-lens radius.
    LensRadius,
    /// Focal distance.
    FocalDistance,
    /// The rendered cell.
    Cell,
    /// Bounce layers (need EXR output).
    BounceLayers,
    /// AOV layers (need EXR output).
    Aovs,
    /// Exposure.
    Exposure,
    /// The first sample index.
    SampleOffset,
    /// Checkpoint interval.
    Checkpoint,
    /// The bound on indirect contributions.
    Clamp,
}

impl Setting {
    /// The setting's name in the library's messages.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Setting::Spp => "spp",
            Setting::Resolution => "resolution",
            Setting::Threads => "threads",
            Setting::Bounce => "bounce",
            Setting::Adaptive => "adaptive",
            Setting::LensRadius => "lens radius",
            Setting::FocalDistance => "focal distance",
            Setting::Cell => "cell",
            Setting::BounceLayers => "bounce layers",
            Setting::Aovs => "aovs",
            Setting::Exposure => "exposure",
            Setting::SampleOffset => "sample offset",
            Setting::Checkpoint => "checkpoint",
            Setting::Clamp => "clamp",
        }
    }
}

/// Why a render job cannot be prepared, run or written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PipelineError {
    /// The scene (or the environment map) cannot be loaded.
    #[error(transparent)]
    Load(#[from] pathtracer_scene::LoadError),
    /// An image or film file cannot be read or written.
    #[error(transparent)]
    Film(#[from] pathtracer_film::FilmError),
    /// A setting is out of range; `value` is as given, `reason` says what it must be.
    #[error("{} {value}: {reason}", setting.name())]
    InvalidSetting {
        /// Which setting.
        setting: Setting,
        /// Its value, as text.
        value: String,
        /// What is wrong.
        reason: String,
    },
    /// The scene file asks, through its `[render]` table, for settings that are out of range.
    #[error("{}: the scene's [render] settings ask for {what}", path.display())]
    BadHints {
        /// The scene file.
        path: PathBuf,
        /// What is wrong.
        what: String,
    },
    /// A CS184 camera-settings file cannot be read or parsed.
    #[error("{}: {message}", path.display())]
    CameraFile {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// An aperture description cannot be parsed.
    #[error("aperture: {0}")]
    Aperture(String),
    /// A post-processing setting cannot be parsed.
    #[error("{0}")]
    Post(String),
    /// A file to resume from or to merge belongs to another job, or its samples cannot be
    /// combined.
    #[error("{}: {message}", path.display())]
    Incompatible {
        /// The film file.
        path: PathBuf,
        /// What differs.
        message: String,
    },
    /// A file cannot be written (camera files).
    #[error("{}: cannot write the file: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The render threads cannot be started.
    #[error("cannot start the render threads: {0}")]
    Threads(String),
}
