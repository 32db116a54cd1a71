//! Cameras, samplers, integrators and the render loop of the pathtracer.
//!
//! The pipeline: a [`pathtracer_scene::Scene`] is turned into a [`RenderScene`] (one BVH over
//! every primitive, lights ready to sample); a [`Camera`] makes rays for film positions; an
//! [`Integrator`] estimates the radiance each ray carries; [`render`] runs that over tiles in
//! parallel into a [`pathtracer_film::Film`].
//!
//! # Example
//! ```no_run
//! use pathtracer_render::*;
//! use std::sync::atomic::AtomicBool;
//! let scene = pathtracer_scene::load("scenes/cornell.dae".as_ref()).unwrap();
//! let camera_desc = scene.camera;
//! let scene = RenderScene::new(scene, &Default::default());
//! let camera = Camera::cs184(camera_desc.as_ref(), scene.camera_bounds(), 480, 360);
//! let settings = RenderSettings { spp: 4, integrator: IntegratorKind::Path, max_depth: 5, ..Default::default() };
//! let out = render(&scene, &camera, &settings, &|_| {}, &AtomicBool::new(false));
//! println!("{} rays", out.stats.counters.rays);
//! ```
#![warn(missing_docs)]
// `!(x > 0.0)` is how this crate rejects NaN along with the out-of-range values: keep it.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod bsdf;
pub mod camera;
pub mod distribution;
pub mod geometry;
pub mod integrator;
pub mod light;
pub mod render_scene;
pub mod renderer;
pub mod sampler;

pub use camera::{Aperture, Camera, ThinLens};
pub use geometry::{RayCounters, SceneGeometry, SurfaceInteraction};
pub use integrator::{BounceFilter, DirectStrategy, Integrator, IntegratorKind};
pub use light::{EnvSampling, EnvironmentLight, Light, LightDistribution, LightSample};
pub use render_scene::RenderScene;
pub use renderer::{
    Adaptive, PassStats, RenderOutput, RenderSettings, RenderStats, TILE_SIZE, new_film, render, render_pass,
};
pub use sampler::{Dims, IndependentSampler, Sampler, SamplerKind};
