//! The scene model of the pathtracer and the loaders that fill it: CS184 COLLADA (`.dae`), PLY,
//! Wavefront OBJ/MTL, glTF 2.0 (`.gltf`, `.glb`) and the native TOML format (`.toml`).
//!
//! A [`Scene`] is what every later stage reads: triangle [`Mesh`]es and [`Sphere`]s in world
//! space, their [`Material`]s, the [`Light`]s and the file's [`CameraDesc`]. Loaders do all
//! unit and axis conversion, so the renderer never sees a file's conventions.
//!
//! # Conventions
//! - World space is right-handed and **Y up**. COLLADA files declaring `Z_UP` are turned with
//!   (x, y, z) → (−x, z, y) and `X_UP` with (x, y, z) → (y, x, −z), the rotations CS184 applies
//!   (see [`collada`]); `Y_UP` needs nothing.
//! - Transforms are composed in `f64` (parent × child, column vectors) and positions are
//!   rounded to `f32` once, in world space.
//! - Colours, reflectances and radiances are linear RGB; light colours are radiance
//!   (area, directional, ambient) or radiant intensity (point, spot), in the files' units.
//! - Directions stored in lights point the way the light *travels* (from the light into the
//!   scene), except [`Light::Area::normal`], which is the side that emits.
//!
//! # Example
//! ```no_run
//! let scene = pathtracer_scene::load(std::path::Path::new("scenes/cornell.dae")).unwrap();
//! println!("{} triangles, {} spheres", scene.triangle_count(), scene.spheres.len());
//! ```
#![warn(missing_docs)]
// `!(x > 0.0)` is how this crate rejects NaN along with the out-of-range values: keep it.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod collada;
pub mod envmap;
mod error;
pub mod gltf;
mod model;
pub mod native;
pub mod obj;
pub mod ply;
pub mod texture;

pub use error::{LoadError, Location};
pub use model::*;
pub use texture::{Texture, Wrap};

use std::path::Path;

/// Loads a scene file, choosing the loader by the file's extension: `.dae` (CS184 COLLADA,
/// [`collada`]), `.ply` ([`ply`]), `.obj` (Wavefront OBJ/MTL, [`obj`]), `.gltf`/`.glb`
/// (glTF 2.0, [`gltf`]) or `.toml` (the native scene format, [`native`]).
///
/// Defaults: a scene from any format but COLLADA that has no light, no emitting material and no
/// environment map gets [`Light::Ambient`] of radiance 1 and a warning
/// ([`Scene::add_default_light_if_unlit`]); COLLADA scenes are left as CS184 reads them. A scene
/// without a camera has `camera: None` and a warning; the renderer then uses
/// [`CameraDesc::framing`] of [`Scene::bounds`].
///
/// # Errors
/// Any [`LoadError`]: the file cannot be read, its format is unknown, or its content is
/// malformed. The error names the file and, where there is one, the line and element.
pub fn load(path: &Path) -> Result<Scene, LoadError> {
    let ext = extension(path);
    let mut scene = match ext.as_deref() {
        Some("toml") => native::load(path)?,
        _ => load_geometry(path)?,
    };
    if ext.as_deref() != Some("dae") {
        scene.add_default_light_if_unlit(path);
    }
    scene.warn_if_empty(path);
    Ok(scene)
}

fn extension(path: &Path) -> Option<String> {
    path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase)
}

/// Loads a file of one of the geometry formats (`.dae`, `.ply`, `.obj`, `.gltf`, `.glb`) as it
/// is, without [`load`]'s default light: what a native scene's `[[mesh]] file` includes.
///
/// # Errors
/// As [`load`]; a `.toml` file is refused (native scenes do not nest).
pub fn load_geometry(path: &Path) -> Result<Scene, LoadError> {
    let ext = extension(path);
    let mut scene = match ext.as_deref() {
        Some("dae") => collada::load(path),
        Some("ply") => ply::load(path),
        Some("obj") => obj::load(path),
        Some("gltf" | "glb") => gltf::load(path),
        _ => {
            // Check readability first so that a missing file is reported as such.
            let meta = std::fs::metadata(path).map_err(|source| LoadError::Io { path: path.to_path_buf(), source })?;
            if meta.is_dir() {
                return Err(LoadError::Malformed {
                    path: path.to_path_buf(),
                    message: "is a directory, not a scene file (supported: .dae, .ply, .obj, .gltf, .glb, .toml)"
                        .into(),
                });
            }
            Err(LoadError::UnsupportedFormat { path: path.to_path_buf(), ext: ext.unwrap_or_default() })
        }
    }?;
    scene.files.insert(0, path.to_path_buf());
    Ok(scene)
}

/// A reader of the files a scene names that records each path it reads in `files`.
fn recording_reader(
    files: &std::cell::RefCell<Vec<std::path::PathBuf>>,
) -> impl Fn(&Path) -> std::io::Result<Vec<u8>> + '_ {
    move |p: &Path| {
        let bytes = std::fs::read(p)?;
        files.borrow_mut().push(p.to_path_buf());
        Ok(bytes)
    }
}
