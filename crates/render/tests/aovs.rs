//! The auxiliary buffers that guide the denoisers: through mirrors and glass they describe the
//! first diffuse surface, as Intel Open Image Denoise asks ([`Integrator::first_hit`]).
use pathtracer_math::{Ray, Vec3};
use pathtracer_render::*;
use pathtracer_scene::{Material, MaterialKind, Mesh, Scene, Sphere};

const WALL: Vec3 = Vec3::new(0.2, 0.6, 0.4);

fn quad(a: Vec3, b: Vec3, c: Vec3, d: Vec3, material: u32) -> Mesh {
    let mut m =
        Mesh { positions: vec![a, b, c, d], indices: vec![[0, 1, 2], [0, 2, 3]], material, ..Default::default() };
    m.compute_vertex_normals();
    m
}

/// A quad centred on `c`, spanned by `u` and `v` (half sizes included).
fn quad_at(c: Vec3, u: Vec3, v: Vec3, material: u32) -> Mesh {
    quad(c - u - v, c + u - v, c + u + v, c - u + v, material)
}

fn first_hit(scene: Scene, ray: Ray) -> (Vec3, Vec3, f32) {
    let rs = RenderScene::new(scene, &Default::default());
    let integrator = Integrator {
        scene: &rs,
        kind: IntegratorKind::Path,
        direct: DirectStrategy::Mis,
        light_samples: 1,
        max_depth: 5,
        rr_depth: None,
        bounces: BounceFilter::All,
        bxdf_options: Default::default(),
        clamp: None,
    };
    integrator.first_hit(&ray, &mut RayCounters::default()).expect("the ray hits")
}

/// Material 0: the diffuse wall; 1: the specular material under test.
fn scene_with(specular: MaterialKind) -> Scene {
    let mut scene = Scene::default();
    scene.materials.push(Material::new("wall", MaterialKind::Diffuse { reflectance: WALL }));
    scene.materials.push(Material::new("specular", specular));
    scene
}

#[test]
fn a_diffuse_hit_gives_its_own_albedo_normal_and_distance() {
    let mut scene = scene_with(MaterialKind::Mirror { reflectance: Vec3::ONE });
    scene.meshes.push(quad_at(Vec3::new(3.0, 0.0, 0.0), Vec3::Y, Vec3::Z, 0));
    let (albedo, normal, depth) = first_hit(scene, Ray::new(Vec3::ZERO, Vec3::X));
    assert!((albedo - WALL).abs().max_element() < 1e-6, "{albedo}");
    assert!(normal.x.abs() > 0.999, "{normal}");
    assert!((depth - 3.0).abs() < 1e-4, "{depth}");
}

#[test]
fn through_a_mirror_the_buffers_show_the_surface_seen_in_it() {
    // A 45° mirror at x = 1 turns the +x ray up to a ceiling at y = 2.
    let mut scene = scene_with(MaterialKind::Mirror { reflectance: Vec3::splat(0.9) });
    let s = std::f32::consts::FRAC_1_SQRT_2 * 0.5;
    scene.meshes.push(quad_at(Vec3::X, Vec3::new(s, s, 0.0), Vec3::Z * 0.5, 1));
    scene.meshes.push(quad_at(Vec3::new(1.0, 2.0, 0.0), Vec3::X * 3.0, Vec3::Z * 3.0, 0));
    let (albedo, normal, depth) = first_hit(scene, Ray::new(Vec3::ZERO, Vec3::X));
    // The ceiling's albedo tinted by the mirror, its normal (±y, where the mirror's is
    // (−1, 1, 0)/√2), the length of the whole path.
    assert!((albedo - 0.9 * WALL).abs().max_element() < 1e-5, "{albedo}");
    let n = normal.normalize();
    assert!(n.y.abs() > 0.999, "{n}");
    assert!((depth - 3.0).abs() < 1e-3, "{depth}");
}

#[test]
fn through_glass_the_buffers_show_the_surface_behind_it_weighted_by_fresnel() {
    // A glass ball (η 1.5) on the axis of the +x ray, in front of a wall turned 45° about y.
    let mut scene =
        scene_with(MaterialKind::Glass { reflectance: Vec3::ONE, transmittance: Vec3::ONE, roughness: 0.0, ior: 1.5 });
    scene.spheres.push(Sphere { center: Vec3::new(2.0, 0.0, 0.0), radius: 0.5, material: 1 });
    let h = std::f32::consts::FRAC_1_SQRT_2 * 4.0;
    scene.meshes.push(quad_at(Vec3::new(3.0, 0.0, 0.0), Vec3::new(h, 0.0, h), Vec3::Y * 4.0, 0));
    let (albedo, normal, depth) = first_hit(scene, Ray::new(Vec3::ZERO, Vec3::X));
    // Straight through at normal incidence: two interfaces, each transmitting 1 − F with
    // F = ((1.5 − 1)/(1.5 + 1))² = 0.04; the reflected rays escape and add nothing (the light
    // bouncing inside the ball adds < 0.3 %).
    let t = (1.0f32 - 0.04) * (1.0 - 0.04);
    assert!((albedo - t * WALL).abs().max_element() < 0.004, "{albedo} vs {}", t * WALL);
    let n = normal.normalize();
    assert!((n.x.abs() - std::f32::consts::FRAC_1_SQRT_2).abs() < 0.01 && n.y.abs() < 0.01, "{n}");
    assert!((depth - 3.0).abs() < 0.02, "{depth}");
}
