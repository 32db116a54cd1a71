//! `pathtracer view`: the renderer in the browser.
//!
//! A local web server ([`server`]) serves an embedded page (plain HTML, CSS and JavaScript,
//! compiled into the binary with `include_str!`) that shows the render as it refines, streamed
//! over a WebSocket, and drives it: orbit, pan and zoom as CS184's GUI does ([`orbit`]), the
//! render settings, the BVH level by level, AOVs, the sample-rate map and a pixel inspector.
//! All rendering goes through [`engine::Engine`].
//!
//! ```no_run
//! use pathtracer_viewer::{ViewConfig, engine::{SceneSource, Settings}, server::ServeOptions};
//! let config = ViewConfig {
//!     source: SceneSource {
//!         path: "scenes/cornell.dae".into(),
//!         envmaps: vec![],
//!         width: 800,
//!         height: 600,
//!         camera_file: None,
//!         bvh: Default::default(),
//!         threads: None,
//!     },
//!     settings: Settings::default(),
//!     serve: ServeOptions { host: "127.0.0.1".into(), port: 8080, open: false },
//!     camera_dir: ".".into(),
//! };
//! pathtracer_viewer::run(config).unwrap();
//! ```
#![warn(missing_docs)]
// `!(x > 0.0)` is how this crate rejects NaN along with the out-of-range values: keep it.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod engine;
pub mod orbit;
pub mod server;

use std::path::PathBuf;

/// Everything `pathtracer view` needs.
#[derive(Clone, Debug)]
pub struct ViewConfig {
    /// The scene and how it is framed.
    pub source: engine::SceneSource,
    /// The settings to start with.
    pub settings: engine::Settings,
    /// Where and how to serve.
    pub serve: server::ServeOptions,
    /// Where "save camera" writes `<scene>_cam_settings.txt`.
    pub camera_dir: PathBuf,
}

/// Errors of the viewer.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// The scene could not be opened.
    #[error(transparent)]
    Engine(#[from] engine::EngineError),
    /// The server could not run.
    #[error(transparent)]
    Serve(#[from] server::ServeError),
}

/// Opens the scene, serves the page until Ctrl-C, then stops the render.
///
/// # Errors
/// Load errors naming the file, invalid settings, or an address that cannot be bound.
pub fn run(config: ViewConfig) -> Result<(), ViewError> {
    let (on_frame, frames) = server::frame_channel();
    let (engine, settings) = engine::Engine::open(&config.source, config.settings, on_frame)?;
    let info = engine.info();
    eprintln!(
        "{}: {} triangles, {} spheres, {} lights; BVH {} nodes, depth {}",
        config.source.path.display(),
        info.triangles,
        info.spheres,
        info.lights,
        info.bvh_nodes,
        info.bvh_depth
    );
    let dir = config.camera_dir.clone();
    server::serve(move |stop| server::AppState::new(engine, settings, frames, dir, stop), &config.serve)?;
    Ok(())
}
