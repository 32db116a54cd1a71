//! Environment lights: maps the tests make themselves (constant, sky with a tiny sun,
//! checkerboard), written as EXR and read back, sampled by importance and uniformly. The χ²
//! tests of the sampling density are unit tests beside it (`light/env_tests.rs`).
use pathtracer_film::{Image, write_image};
use pathtracer_math::{Pcg32, Ray, Vec2, Vec3, warp};
use pathtracer_render::*;
use pathtracer_scene::envmap::{self, EnvironmentMap};
use pathtracer_scene::{Material, MaterialKind, Mesh, Scene, Sphere};
use std::f32::consts::PI;

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("pt-envmap-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// Writes `texels` as an EXR and loads it back as an environment map.
fn via_exr(name: &str, w: u32, h: u32, texels: Vec<Vec3>) -> EnvironmentMap {
    let p = tmp(name);
    write_image(&Image { width: w, height: h, pixels: texels.clone() }, &p).unwrap();
    let m = envmap::load(&p).unwrap();
    assert_eq!(m.texels, texels, "EXR round trip");
    m
}

/// A dim blue sky with a sun of `sun` radiance covering about 2×2 texels, 40° above the horizon.
fn sun_sky(w: u32, h: u32, sun: f32) -> (Vec<Vec3>, Vec3) {
    let sun_dir = EnvironmentMap::uv_to_direction(Vec2::new(0.6, 50.0 / 180.0));
    let mut t = vec![Vec3::new(0.2, 0.3, 0.5); (w * h) as usize];
    let (sx, sy) = ((0.6 * w as f32) as u32, (50.0 / 180.0 * h as f32) as u32);
    for y in sy..sy + 2 {
        for x in sx..sx + 2 {
            t[(y * w + x) as usize] = Vec3::splat(sun);
        }
    }
    (t, sun_dir)
}

fn floor_scene(map: EnvironmentMap) -> Scene {
    let mut scene = Scene::default();
    scene.materials.push(Material::new("floor", MaterialKind::Diffuse { reflectance: Vec3::ONE }));
    let s = 10.0;
    let mut m = Mesh {
        positions: vec![Vec3::new(-s, 0.0, -s), Vec3::new(-s, 0.0, s), Vec3::new(s, 0.0, s), Vec3::new(s, 0.0, -s)],
        indices: vec![[0, 1, 2], [0, 2, 3]],
        ..Default::default()
    };
    m.compute_vertex_normals();
    scene.meshes.push(m);
    scene.environment = Some(map);
    scene
}

#[test]
fn furnace_under_a_constant_map() {
    // A white diffuse sphere under a constant environment L looks exactly like the sky: L.
    let map = via_exr("const.exr", 32, 16, vec![Vec3::splat(0.7); 32 * 16]);
    let mut scene = Scene::default();
    scene.materials.push(Material::new("white", MaterialKind::Diffuse { reflectance: Vec3::ONE }));
    scene.spheres.push(Sphere { center: Vec3::ZERO, radius: 1.0, material: 0 });
    scene.environment = Some(map);
    let rs = RenderScene::new(scene, &Default::default());
    let camera = Camera::cs184(None, rs.camera_bounds(), 40, 30);
    let settings = RenderSettings { spp: 16, max_depth: 60, rr_depth: Some(3), ..Default::default() };
    let out = render(&rs, &camera, &settings, &|_| {}, &std::sync::atomic::AtomicBool::new(false));
    let img = out.film.to_image();
    let n = img.pixels.len() as f64;
    let m: f64 = img.pixels.iter().map(|p| f64::from(p.y)).sum::<f64>() / n;
    let se = (img.pixels.iter().map(|p| (f64::from(p.y) - m).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt();
    assert!((m - 0.7).abs() < 4.5 * se + 1e-4 && se < 0.01, "{m} ± {se}");
}

#[test]
fn a_tiny_sun_is_found_by_importance_sampling_and_both_strategies_agree() {
    let (w, h) = (256u32, 128u32);
    let (texels, _sun) = sun_sky(w, h, 20_000.0);
    let map = via_exr("sun.exr", w, h, texels);
    // The exact irradiance on an upward-facing surface for the bilinear map, by quadrature.
    let mut exact = 0.0f64;
    let q = 4; // sub-samples per texel and axis
    for y in 0..h * q {
        for x in 0..w * q {
            let uv = Vec2::new((x as f32 + 0.5) / (w * q) as f32, (y as f32 + 0.5) / (h * q) as f32);
            let d = EnvironmentMap::uv_to_direction(uv);
            if d.y > 0.0 {
                let d_omega = 2.0 * PI * PI * (uv.y * PI).sin() / ((w * q * h * q) as f32);
                exact += f64::from(pathtracer_math::luminance(map.lookup(d)) * d.y * d_omega);
            }
        }
    }
    let exact_lo = exact / f64::from(PI); // Lo of a white diffuse surface = E/π
    let mut results = Vec::new();
    for (sampling, n, seed) in [(EnvSampling::Importance, 20_000u32, 1u64), (EnvSampling::Uniform, 200_000, 2)] {
        let rs = RenderScene::with_env_sampling(floor_scene(map.clone()), &Default::default(), sampling);
        let mut counters = RayCounters::default();
        let si =
            rs.geometry.intersect(&rs.scene, &Ray::new(Vec3::new(0.0, 1.0, 0.0), Vec3::NEG_Y), &mut counters).unwrap();
        let it = Integrator {
            scene: &rs,
            kind: IntegratorKind::Direct,
            direct: DirectStrategy::Lights,
            light_samples: 1,
            max_depth: 1,
            rr_depth: None,
            bounces: BounceFilter::All,
            bxdf_options: Default::default(),
            clamp: None,
        };
        let bsdf = it.bsdf(&si);
        let mut sampler = Sampler::from(IndependentSampler::new(seed));
        let (mut s1, mut s2) = (0.0f64, 0.0f64);
        for i in 0..n {
            sampler.start_pixel_sample([0, 0], u64::from(i));
            let l = f64::from(pathtracer_math::luminance(it.estimate_direct(
                &si,
                &bsdf,
                Vec3::Y,
                &mut sampler,
                &mut counters,
            )));
            s1 += l;
            s2 += l * l;
        }
        let m = s1 / f64::from(n);
        let sd = (s2 / f64::from(n) - m * m).max(0.0).sqrt();
        results.push((m, sd / f64::from(n).sqrt(), sd));
    }
    let (mi, sei, sdi) = results[0];
    let (mu, seu, sdu) = results[1];
    assert!((mi - exact_lo).abs() < 4.5 * sei + 1e-3 * exact_lo, "importance {mi} ± {sei} vs {exact_lo}");
    assert!((mu - exact_lo).abs() < 4.5 * seu + 1e-3 * exact_lo, "uniform {mu} ± {seu} vs {exact_lo}");
    // Importance sampling has far less variance per sample on a sun-dominated map.
    assert!(sdi * 20.0 < sdu, "per-sample σ: importance {sdi}, uniform {sdu}");
    assert!(sei < 0.01 * exact_lo, "importance estimate too noisy to test: {sei}");
}

#[test]
fn environment_pdfs_are_consistent_and_integrate_to_one() {
    let (w, h) = (64u32, 32u32);
    // A checkerboard with a bright patch, to give the distribution structure.
    let mut t: Vec<Vec3> =
        (0..w * h).map(|i| if ((i % w) / 8 + (i / w) / 8) % 2 == 0 { Vec3::splat(0.1) } else { Vec3::ONE }).collect();
    t[(10 * w + 40) as usize] = Vec3::splat(500.0);
    let map = via_exr("checker.exr", w, h, t);
    // The centre column looks along −Z, u = 3/4 along +X, the top row is up.
    assert!((EnvironmentMap::uv_to_direction(Vec2::new(0.5, 0.5)) - Vec3::NEG_Z).length() < 1e-6);
    let light = Light::Environment(std::sync::Arc::new(EnvironmentLight::new(map, EnvSampling::Importance, 1.0)));
    let mut rng = Pcg32::new(5, 5);
    let n = 200_000;
    let mut integral = 0.0f64;
    for _ in 0..n {
        let w = warp::square_to_uniform_sphere(Vec2::new(rng.next_f32(), rng.next_f32()));
        let wi = Vec3::new(w.x, w.z, w.y);
        integral += f64::from(light.pdf_li(Vec3::ZERO, Vec3::ZERO, wi, Vec3::ZERO, Vec3::ZERO) * 4.0 * PI);
        let s = light.sample_li(Vec3::ZERO, Vec3::ZERO, Vec2::new(rng.next_f32(), rng.next_f32())).unwrap();
        let p = light.pdf_li(Vec3::ZERO, Vec3::ZERO, s.wi, Vec3::ZERO, Vec3::ZERO);
        assert!((p - s.pdf).abs() <= 2e-3 * s.pdf, "sampled pdf {} vs pdf_li {p}", s.pdf);
    }
    let v = integral / f64::from(n);
    assert!((v - 1.0).abs() < 0.05, "∫ pdf = {v}");
}
