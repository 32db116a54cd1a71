//! The render job of the pathtracer: the one place that knows how loading, building,
//! rendering and writing fit together. The command line, the Python package and the viewer
//! call it and add only their own interface.
//!
//! # Brief overview
//! A [`JobDesc`] describes the job (scene, camera, render settings, post-processing,
//! output); [`Job::prepare`] loads and checks everything and builds the scene's BVH;
//! [`Job::run`] renders in progressive whole-image passes (progress after every tile,
//! prompt cancellation, checkpoints); [`Job::write`] denoises, post-processes, crops and
//! writes. The film ([`Job::film`], a `pathtracer_film::FilmState`) holds everything
//! accumulated; EXR output carries it, so a render can be resumed ([`JobDesc::resume`]) or
//! split over processes by sample ranges ([`JobDesc::sample_offset`]) and merged
//! ([`merge_files`]).
//!
//! Renders are reproducible: the same scene, settings and seed give the same film whatever
//! the thread count and pass sizes; a merge of parts with disjoint sample ranges equals the
//! whole to float rounding (the parts' sums are added in f64).
//!
//! # Example
//! ```no_run
//! use pathtracer_pipeline::{Job, JobDesc};
//! use std::sync::atomic::AtomicBool;
//! let desc = JobDesc { scene: "scenes/cornell.dae".into(), spp: Some(16), ..JobDesc::default() };
//! let mut job = Job::prepare(desc).unwrap();
//! let stats = job.run(&|_| {}, &AtomicBool::new(false)).unwrap();
//! println!("{} samples; wrote {}", stats.samples, job.write().unwrap().image.display());
//! ```
#![warn(missing_docs)]
// `!(x > 0.0)` is how this crate rejects NaN along with the out-of-range values: keep it.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod error;
mod job;
mod merge;
mod output;
mod prepare;
mod run;

pub use error::{PipelineError, Setting};
pub use job::{
    DEFAULT_LIGHT_SAMPLES, DEFAULT_MAX_DEPTH, DEFAULT_RESOLUTION, DEFAULT_SPP, JobDesc, MAX_PIXELS, OutputDesc,
};
pub use merge::{merge_files, merge_films};
pub use output::{Written, processed_image, resolve_denoiser, state_path_for};
pub use prepare::{Job, SceneCounts};
pub use run::{Progress, RunStats};
