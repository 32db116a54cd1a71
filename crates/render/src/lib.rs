//! Cameras, samplers, integrators and the render loop of the pathtracer.
//!
//! The pipeline: a [`pathtracer_scene::Scene`] is turned into [`SceneGeometry`] (one BVH over
//! every primitive); a [`Camera`] makes rays for film positions; an integrator
//! ([`IntegratorKind::li`]) estimates the radiance each ray carries; [`render`] runs that over
//! tiles in parallel into a [`pathtracer_film::Film`].
//!
//! # Example
//! ```no_run
//! use pathtracer_render::*;
//! use std::sync::atomic::AtomicBool;
//! let scene = pathtracer_scene::load("scenes/cornell.dae".as_ref()).unwrap();
//! let geometry = SceneGeometry::new(&scene, &Default::default());
//! let camera = Camera::cs184(scene.camera.as_ref(), scene.bounds(), 480, 360);
//! let ctx = IntegratorContext { scene: &scene, geometry: &geometry };
//! let settings = RenderSettings { spp: 4, integrator: IntegratorKind::Normals, ..Default::default() };
//! let (film, stats) = render(&ctx, &camera, &settings, &|_| {}, &AtomicBool::new(false));
//! println!("{} rays", stats.counters.rays);
//! ```
#![warn(missing_docs)]

pub mod camera;
pub mod geometry;
pub mod integrator;
pub mod renderer;
pub mod sampler;

pub use camera::Camera;
pub use geometry::{RayCounters, SceneGeometry, SurfaceInteraction};
pub use integrator::{IntegratorContext, IntegratorKind};
pub use renderer::{RenderSettings, RenderStats, TILE_SIZE, render};
pub use sampler::IndependentSampler;
