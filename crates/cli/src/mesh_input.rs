//! Triangle lists in the canonical order of `shared/formats/rays.md`, from a `.tris`, `.ply` or
//! `.dae` file, for the `bench`, `rays` and `info` commands.
use anyhow::Result;
use pathtracer_accel::rayset;
use pathtracer_math::{DMat4, DVec3, Vec3};
use pathtracer_scene::{Scene, UpAxis};
use std::path::Path;

/// A mesh for ray-query benchmarks.
pub struct BenchMesh {
    /// Triangles; index = primitive index.
    pub tris: Vec<[Vec3; 3]>,
    /// The view axis `w` of rays.md: the first camera's backward (+Z) axis, or
    /// normalize(0.1, 0.15, 1) without a camera.
    pub view_axis: Vec3,
}

/// CS184 turns Z-up files with (x, y, z) → (−x, z, y); rays.md with (x, y, z) → (x, z, −y).
/// The second is the first followed by this 180° turn about y (exact in floating point).
fn cs184_to_rays_frame(v: Vec3) -> Vec3 {
    Vec3::new(-v.x, v.y, -v.z)
}

/// Loads `path` as a triangle list in canonical order.
pub fn load(path: &Path) -> Result<BenchMesh> {
    let default_axis = Vec3::new(0.1, 0.15, 1.0).normalize();
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    if ext.as_deref() == Some("tris") {
        return Ok(BenchMesh { tris: rayset::read_tris(path)?, view_axis: default_axis });
    }
    let scene = pathtracer_scene::load(path)?;
    // The turn only applies to Z-up files (COLLADA; CS184's files all are).
    let turn = scene.up_axis == UpAxis::Z;
    Ok(from_scene(&scene, turn, default_axis))
}

/// The triangles of a loaded scene, meshes in canonical order (`Mesh::source_order`).
pub fn from_scene(scene: &Scene, turn: bool, default_axis: Vec3) -> BenchMesh {
    let mut meshes: Vec<_> = scene.meshes.iter().collect();
    meshes.sort_by_key(|m| m.source_order);
    let fix = |v: Vec3| if turn { cs184_to_rays_frame(v) } else { v };
    let tris = meshes.iter().flat_map(|m| m.indices.iter().map(|t| t.map(|i| fix(m.positions[i as usize])))).collect();
    let view_axis = scene.camera.as_ref().map_or(default_axis, |c| {
        let m: DMat4 = c.camera_to_world;
        fix(m.transform_vector3(DVec3::Z).normalize().as_vec3())
    });
    BenchMesh { tris, view_axis }
}
