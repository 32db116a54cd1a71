//! The same geometry from PLY, OBJ and glTF renders the same image (same seed).
use pathtracer_math::Vec3;
use pathtracer_render::*;
use pathtracer_scene::{Light, Material, MaterialKind};
use std::path::Path;
use std::sync::atomic::AtomicBool;

fn render_file(name: &str, integrator: IntegratorKind) -> Vec<Vec3> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scene/tests/data").join(name);
    let mut scene = pathtracer_scene::load(&p).unwrap_or_else(|e| panic!("{e}"));
    // Same materials and light for all: only the geometry (positions, triangles, uvs) differs
    // by format.
    for m in &mut scene.materials {
        *m = Material::new("grey", MaterialKind::Diffuse { reflectance: Vec3::splat(0.5) });
    }
    scene.lights = vec![Light::Ambient { radiance: Vec3::ONE }];
    scene.camera = None;
    let rs = RenderScene::new(scene, &Default::default());
    let camera = Camera::cs184(None, rs.camera_bounds(), 64, 48);
    let settings = RenderSettings { spp: 2, max_depth: 3, integrator, seed: 4, ..Default::default() };
    render(&rs, &camera, &settings, &|_| {}, &AtomicBool::new(false)).film.to_image().pixels
}

#[test]
fn ply_obj_and_gltf_of_one_quad_render_identically() {
    for integrator in [IntegratorKind::Normals, IntegratorKind::Path] {
        let ply = render_file("quad.ply", integrator);
        assert!(ply.iter().any(|p| p.max_element() > 0.0), "something is visible");
        for other in ["quad.obj", "quad.gltf"] {
            let img = render_file(other, integrator);
            let diff = ply.iter().zip(&img).map(|(a, b)| (*a - *b).abs().max_element()).fold(0.0f32, f32::max);
            assert!(diff < 1e-5, "{other} vs quad.ply ({integrator:?}): max difference {diff}");
        }
    }
}

#[test]
fn base_colour_textures_tint_the_diffuse_reflectance_at_the_hit() {
    use pathtracer_math::{Ray, Vec2};
    use pathtracer_scene::{Mesh, Scene, Texture, Wrap};
    // A unit quad in z = 0 with uv = (x, y); a texture red on the left half, blue on the right.
    let mut scene = Scene::default();
    let mut m = Material::new("tex", MaterialKind::Diffuse { reflectance: Vec3::splat(0.5) });
    let tex = Texture::new(2, 1, vec![Vec3::X, Vec3::Z], Wrap::ClampToEdge, Wrap::ClampToEdge);
    m.base_color_texture = Some(std::sync::Arc::new(tex));
    scene.materials.push(m);
    let (a, b, c, d) = (Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y);
    let uv = |p: Vec3| Vec2::new(p.x, p.y);
    let mut mesh = Mesh {
        positions: vec![a, b, c, d],
        indices: vec![[0, 1, 2], [0, 2, 3]],
        uvs: Some(vec![[uv(a), uv(b), uv(c)], [uv(a), uv(c), uv(d)]]),
        ..Default::default()
    };
    mesh.compute_vertex_normals();
    scene.meshes.push(mesh);
    let rs = RenderScene::new(scene, &Default::default());
    let it = Integrator {
        scene: &rs,
        kind: IntegratorKind::Path,
        direct: DirectStrategy::Mis,
        light_samples: 1,
        max_depth: 1,
        rr_depth: None,
        bounces: BounceFilter::All,
        bxdf_options: Default::default(),
        clamp: None,
    };
    let mut counters = RayCounters::default();
    let albedo_at = |x: f32, counters: &mut RayCounters| {
        it.first_hit(&Ray::new(Vec3::new(x, 0.5, 1.0), Vec3::NEG_Z), counters).unwrap().0
    };
    assert!((albedo_at(0.1, &mut counters) - Vec3::new(0.5, 0.0, 0.0)).length() < 1e-5);
    assert!((albedo_at(0.9, &mut counters) - Vec3::new(0.0, 0.0, 0.5)).length() < 1e-5);
    let mid = albedo_at(0.5, &mut counters);
    assert!((mid - Vec3::new(0.25, 0.0, 0.25)).length() < 1e-4, "bilinear between the texels: {mid}");
}
