//! Direct illumination against closed forms: irradiance under area lights, point lights,
//! agreement of the three estimators, light pdfs, shadow acne and light leaks.
use pathtracer_math::{Ray, Vec2, Vec3, warp};
use pathtracer_render::*;
use pathtracer_scene::{Attenuation, Light as SceneLight, Material, MaterialKind, Mesh, Scene, Sphere};
use std::f32::consts::PI;

const RHO: f32 = 0.7;

fn quad(a: Vec3, b: Vec3, c: Vec3, d: Vec3, material: u32) -> Mesh {
    let mut m =
        Mesh { positions: vec![a, b, c, d], indices: vec![[0, 1, 2], [0, 2, 3]], material, ..Default::default() };
    m.compute_vertex_normals();
    m
}

/// A floor y = 0 spanning ±s, diffuse RHO, as material 0.
fn floor_scene(s: f32) -> Scene {
    let mut scene = Scene::default();
    scene.materials.push(Material::new("floor", MaterialKind::Diffuse { reflectance: Vec3::splat(RHO) }));
    scene.meshes.push(quad(
        Vec3::new(-s, 0.0, -s),
        Vec3::new(-s, 0.0, s),
        Vec3::new(s, 0.0, s),
        Vec3::new(s, 0.0, -s),
        0,
    ));
    scene
}

fn integrator(scene: &RenderScene, direct: DirectStrategy, light_samples: u32) -> Integrator<'_> {
    Integrator {
        scene,
        kind: IntegratorKind::Direct,
        direct,
        light_samples,
        max_depth: 1,
        rr_depth: None,
        bounces: BounceFilter::All,
        bxdf_options: Default::default(),
        clamp: None,
    }
}

/// The surface point a downward ray from `from` hits.
fn hit_below(scene: &RenderScene, from: Vec3) -> SurfaceInteraction {
    let mut c = RayCounters::default();
    scene.geometry.intersect(&scene.scene, &Ray::new(from, Vec3::NEG_Y), &mut c).expect("the floor is below")
}

/// Mean and standard error of `n` independent one-sample estimates of Lo toward +y.
fn estimate(scene: &RenderScene, si: &SurfaceInteraction, direct: DirectStrategy, n: u32, seed: u64) -> (f64, f64) {
    let it = integrator(scene, direct, 1);
    let bsdf = it.bsdf(si);
    let mut sampler = Sampler::from(IndependentSampler::new(seed));
    let mut counters = RayCounters::default();
    let (mut sum, mut sum2) = (0.0f64, 0.0f64);
    for i in 0..n {
        sampler.start_pixel_sample([0, 0], u64::from(i));
        let l = f64::from(it.estimate_direct(si, &bsdf, Vec3::Y, &mut sampler, &mut counters).y);
        sum += l;
        sum2 += l * l;
    }
    let nf = f64::from(n);
    let mean = sum / nf;
    let var = (sum2 / nf - mean * mean).max(0.0);
    (mean, (var / nf).sqrt())
}

/// Point-to-parallel-rectangle form factor, rectangle a × b at height h with one corner above
/// the point (Howell's catalogue, C-11).
fn corner_form_factor(a: f64, b: f64, h: f64) -> f64 {
    let (x, y) = (a / h, b / h);
    let (sx, sy) = ((1.0 + x * x).sqrt(), (1.0 + y * y).sqrt());
    (x / sx * (y / sx).atan() + y / sy * (x / sy).atan()) / (2.0 * std::f64::consts::PI)
}

fn assert_within(name: &str, (mean, se): (f64, f64), exact: f64) {
    // 4.5 standard errors: a false alarm about once in 150,000 runs; fixed seeds make it stable.
    let tol = 4.5 * se + 1e-6 * exact.abs();
    assert!((mean - exact).abs() <= tol, "{name}: {mean} ± {se} vs exact {exact}");
    assert!(se < 0.05 * exact, "{name}: standard error {se} too large to test anything");
}

#[test]
fn irradiance_under_a_rectangle_matches_the_form_factor() {
    let (w, d, h, l) = (0.6f32, 0.8f32, 1.0f32, 10.0f32);
    let mut scene = floor_scene(5.0);
    scene.lights.push(SceneLight::Area {
        position: Vec3::new(0.0, h, 0.0),
        normal: Vec3::NEG_Y,
        dim_x: Vec3::new(w, 0.0, 0.0),
        dim_y: Vec3::new(0.0, 0.0, d),
        radiance: Vec3::splat(l),
    });
    let scene = RenderScene::new(scene, &Default::default());
    let si = hit_below(&scene, Vec3::new(0.0, 0.5, 0.0));
    let f = 4.0 * corner_form_factor(f64::from(w / 2.0), f64::from(d / 2.0), f64::from(h));
    let exact = f64::from(RHO * l) * f; // Lo = ρ/π · E, E = π L F
    assert_within("lights", estimate(&scene, &si, DirectStrategy::Lights, 4000, 1), exact);
    assert_within("mis", estimate(&scene, &si, DirectStrategy::Mis, 4000, 2), exact);
    assert_within("hemisphere", estimate(&scene, &si, DirectStrategy::Hemisphere, 200_000, 3), exact);
}

/// Form factor from the point at the origin (normal +y) to the rectangle `[x0, x1] × [z0, z1]`
/// at height `h` parallel to it: corner rectangles added and taken away.
fn rect_form_factor(x0: f64, x1: f64, z0: f64, z1: f64, h: f64) -> f64 {
    let g = |x: f64, z: f64| x.signum() * z.signum() * corner_form_factor(x.abs(), z.abs(), h);
    g(x1, z1) - g(x0, z1) - g(x1, z0) + g(x0, z0)
}

/// A one-sided rectangle light facing down at height `h` over `[x0, x1] × [z0, z1]` above the
/// floor.
fn scene_under_rect(x0: f32, x1: f32, z0: f32, z1: f32, h: f32, l: f32) -> RenderScene {
    let mut scene = floor_scene(5.0);
    scene.lights.push(SceneLight::Area {
        position: Vec3::new(0.5 * (x0 + x1), h, 0.5 * (z0 + z1)),
        normal: Vec3::NEG_Y,
        dim_x: Vec3::new(x1 - x0, 0.0, 0.0),
        dim_y: Vec3::new(0.0, 0.0, z1 - z0),
        radiance: Vec3::splat(l),
    });
    RenderScene::new(scene, &Default::default())
}

/// The same rectangle as [`scene_under_rect`] made of two emissive triangles (a mesh).
fn scene_under_emissive_quad(x0: f32, x1: f32, z0: f32, z1: f32, h: f32, l: f32) -> RenderScene {
    let mut scene = floor_scene(5.0);
    scene.materials.push(Material::new("e", MaterialKind::Emission { radiance: Vec3::splat(l) }));
    scene.meshes.push(quad(Vec3::new(x0, h, z0), Vec3::new(x1, h, z0), Vec3::new(x1, h, z1), Vec3::new(x0, h, z1), 1));
    RenderScene::new(scene, &Default::default())
}

#[test]
fn irradiance_close_to_a_rectangle_off_centre_matches_the_form_factor() {
    // Close below one edge of the light, where the inverse square and the cosine vary most
    // across it (what the bilinear light sampling follows).
    let ((x0, x1, z0, z1), h, l) = ((0.1f32, 0.7f32, -0.2f32, 0.6f32), 0.25f32, 10.0f32);
    let scene = scene_under_rect(x0, x1, z0, z1, h, l);
    let si = hit_below(&scene, Vec3::new(0.0, 0.1, 0.0));
    let f = rect_form_factor(f64::from(x0), f64::from(x1), f64::from(z0), f64::from(z1), f64::from(h));
    let exact = f64::from(RHO * l) * f;
    assert_within("lights", estimate(&scene, &si, DirectStrategy::Lights, 4000, 4), exact);
    assert_within("mis", estimate(&scene, &si, DirectStrategy::Mis, 4000, 5), exact);
    assert_within("bsdf", estimate(&scene, &si, DirectStrategy::Bsdf, 100_000, 6), exact);
    // The same rectangle as two emissive triangles.
    let scene = scene_under_emissive_quad(x0, x1, z0, z1, h, l);
    assert_eq!(scene.lights.len(), 2);
    let si = hit_below(&scene, Vec3::new(0.0, 0.1, 0.0));
    assert_within("triangles, lights", estimate(&scene, &si, DirectStrategy::Lights, 4000, 7), exact);
    assert_within("triangles, mis", estimate(&scene, &si, DirectStrategy::Mis, 4000, 8), exact);
}

#[test]
fn the_receiver_normal_lowers_the_variance_of_rectangle_and_triangle_light_samples() {
    // The one-sample estimate Li·cos θ / pdf of the irradiance under the light of the test
    // above: the same mean with the normal (bilinear sampling) and without it (uniform by
    // area), the variance several times lower with it.
    // The same for the rectangle made of two triangle lights, whose estimate is the sum of
    // one sample of each.
    let ((x0, x1, z0, z1), h) = ((0.1f32, 0.7f32, -0.2f32, 0.6f32), 0.25f32);
    let exact = PI as f64 * rect_form_factor(f64::from(x0), f64::from(x1), f64::from(z0), f64::from(z1), f64::from(h));
    for (name, scene, bound) in [
        ("rectangle", scene_under_rect(x0, x1, z0, z1, h, 1.0), 0.3),
        ("two triangles", scene_under_emissive_quad(x0, x1, z0, z1, h, 1.0), 0.5),
    ] {
        let mut moments = Vec::new();
        for np in [Vec3::Y, Vec3::ZERO] {
            let mut rng = pathtracer_math::Pcg32::new(12, 1);
            let n = 200_000;
            let (mut sum, mut sum2) = (0.0f64, 0.0f64);
            for _ in 0..n {
                let mut x = 0.0f64;
                for light in &scene.lights {
                    let u = Vec2::new(rng.next_f32(), rng.next_f32());
                    let ls = light.sample_li(Vec3::ZERO, np, u).expect("in front");
                    x += f64::from(ls.li.y * ls.wi.y / ls.pdf);
                }
                sum += x;
                sum2 += x * x;
            }
            let nf = f64::from(n);
            let mean = sum / nf;
            let var = sum2 / nf - mean * mean;
            assert_within(&format!("{name}: irradiance, normal {np}"), (mean, (var / nf).sqrt()), exact);
            moments.push(var);
        }
        let ratio = moments[0] / moments[1];
        println!("{name}: variance with the normal / without: {ratio}");
        assert!(ratio < bound, "{name}: variance with the normal / without: {ratio}");
    }
}

#[test]
fn emissive_triangles_and_spheres_are_lights() {
    // The same rectangle as two emissive triangles (two-sided), and an emissive sphere.
    let (w, d, h, l) = (0.6f32, 0.8f32, 1.0f32, 10.0f32);
    let mut scene = floor_scene(5.0);
    scene.materials.push(Material::new("e", MaterialKind::Emission { radiance: Vec3::splat(l) }));
    scene.meshes.push(quad(
        Vec3::new(-w / 2.0, h, -d / 2.0),
        Vec3::new(w / 2.0, h, -d / 2.0),
        Vec3::new(w / 2.0, h, d / 2.0),
        Vec3::new(-w / 2.0, h, d / 2.0),
        1,
    ));
    let tri_scene = RenderScene::new(scene.clone(), &Default::default());
    assert_eq!(tri_scene.lights.len(), 2);
    let si = hit_below(&tri_scene, Vec3::new(0.0, 0.5, 0.0));
    let exact = f64::from(RHO * l) * 4.0 * corner_form_factor(f64::from(w / 2.0), f64::from(d / 2.0), f64::from(h));
    assert_within("triangles/lights", estimate(&tri_scene, &si, DirectStrategy::Lights, 4000, 4), exact);
    assert_within("triangles/mis", estimate(&tri_scene, &si, DirectStrategy::Mis, 4000, 5), exact);

    // A sphere of radius r at height c: E = π L (r / c)² when it is wholly above the horizon.
    let (r, c) = (0.25f32, 1.2f32);
    let mut scene = floor_scene(5.0);
    scene.materials.push(Material::new("e", MaterialKind::Emission { radiance: Vec3::splat(l) }));
    scene.spheres.push(Sphere { center: Vec3::new(0.0, c, 0.0), radius: r, material: 1 });
    let sph = RenderScene::new(scene, &Default::default());
    let si = hit_below(&sph, Vec3::new(0.0, 0.5, 0.0));
    let exact = f64::from(RHO * l * (r / c) * (r / c));
    assert_within("sphere/lights", estimate(&sph, &si, DirectStrategy::Lights, 2000, 6), exact);
    assert_within("sphere/mis", estimate(&sph, &si, DirectStrategy::Mis, 2000, 7), exact);
    assert_within("sphere/hemisphere", estimate(&sph, &si, DirectStrategy::Hemisphere, 200_000, 8), exact);
}

#[test]
fn point_light_follows_the_inverse_square_law_and_the_cosine_exactly() {
    let intensity = 3.0f32;
    for (lp, x) in
        [(Vec3::new(0.0, 1.0, 0.0), 0.0f32), (Vec3::new(0.0, 2.0, 0.0), 0.0), (Vec3::new(1.0, 1.5, 0.5), 0.3)]
    {
        let mut scene = floor_scene(5.0);
        scene.lights.push(SceneLight::Point {
            position: lp,
            intensity: Vec3::splat(intensity),
            attenuation: Attenuation::default(),
        });
        let scene = RenderScene::new(scene, &Default::default());
        let si = hit_below(&scene, Vec3::new(x, 0.5, 0.0));
        let to = lp - si.p;
        let exact = RHO / PI * intensity * (to.normalize().y) / to.length_squared();
        for strategy in [DirectStrategy::Lights, DirectStrategy::Mis] {
            let (mean, se) = estimate(&scene, &si, strategy, 16, 9);
            assert!(se < 1e-7 && (mean as f32 - exact).abs() < 1e-5 * exact, "{strategy:?}: {mean} vs {exact}");
        }
        // Hemisphere sampling cannot find a point light.
        assert_eq!(estimate(&scene, &si, DirectStrategy::Hemisphere, 64, 9).0, 0.0);
    }
}

#[test]
fn directional_and_ambient_lights() {
    // Directional: Lo = ρ/π · E cos θ.
    let mut scene = floor_scene(5.0);
    let dir = Vec3::new(0.6, -0.8, 0.0);
    scene.lights.push(SceneLight::Directional { direction: dir, radiance: Vec3::splat(2.0) });
    let s = RenderScene::new(scene, &Default::default());
    let si = hit_below(&s, Vec3::new(0.0, 0.5, 0.0));
    let (mean, _) = estimate(&s, &si, DirectStrategy::Lights, 4, 1);
    assert!((mean as f32 - RHO / PI * 2.0 * 0.8).abs() < 1e-5, "{mean}");
    // Ambient: a floor under a uniform sky of radiance L reflects ρ L (it sees the upper half).
    let mut scene = floor_scene(5.0);
    scene.lights.push(SceneLight::Ambient { radiance: Vec3::splat(1.5) });
    let s = RenderScene::new(scene, &Default::default());
    let si = hit_below(&s, Vec3::new(0.0, 0.5, 0.0));
    let exact = f64::from(RHO * 1.5);
    assert_within("ambient/lights", estimate(&s, &si, DirectStrategy::Lights, 20_000, 2), exact);
    assert_within("ambient/mis", estimate(&s, &si, DirectStrategy::Mis, 20_000, 3), exact);
    assert_within("ambient/hemisphere", estimate(&s, &si, DirectStrategy::Hemisphere, 20_000, 4), exact);
}

#[test]
fn the_three_estimators_agree_in_a_cornell_box() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/cornell.dae");
    let loaded = pathtracer_scene::load(&path).unwrap();
    let camera = Camera::cs184(loaded.camera.as_ref(), loaded.bounds(), 800, 600);
    let scene = RenderScene::new(loaded, &Default::default());
    let mut counters = RayCounters::default();
    // Points on the floor, the walls and the back wall, seen from the camera.
    for (k, (x, y)) in
        [(400.0, 450.0), (250.0, 300.0), (560.0, 250.0), (400.0, 200.0), (330.0, 480.0)].iter().enumerate()
    {
        let ray = camera.generate_ray(Vec2::new(*x, *y));
        let si = scene.geometry.intersect(&scene.scene, &ray, &mut counters).unwrap();
        let it = integrator(&scene, DirectStrategy::Mis, 1);
        let bsdf = it.bsdf(&si);
        let wo = -ray.d;
        let mut run = |direct, n: u32, seed: u64| {
            let it = integrator(&scene, direct, 1);
            let mut sampler = Sampler::from(IndependentSampler::new(seed));
            let (mut s1, mut s2) = (0.0f64, 0.0f64);
            for i in 0..n {
                sampler.start_pixel_sample([k as u32, 0], u64::from(i));
                let l = pathtracer_math::luminance(it.estimate_direct(&si, &bsdf, wo, &mut sampler, &mut counters));
                s1 += f64::from(l);
                s2 += f64::from(l) * f64::from(l);
            }
            let m = s1 / f64::from(n);
            (m, ((s2 / f64::from(n) - m * m).max(0.0) / f64::from(n)).sqrt())
        };
        let (a, sa) = run(DirectStrategy::Lights, 20_000, 11);
        let (b, sb) = run(DirectStrategy::Mis, 20_000, 12);
        let (c, sc) = run(DirectStrategy::Hemisphere, 400_000, 13);
        let z = |x: f64, sx: f64, y: f64, sy: f64| (x - y).abs() / (sx * sx + sy * sy).sqrt().max(1e-12);
        assert!(z(a, sa, b, sb) < 4.5, "point {k}: lights {a}±{sa} vs mis {b}±{sb}");
        assert!(z(a, sa, c, sc) < 4.5, "point {k}: lights {a}±{sa} vs hemisphere {c}±{sc}");
        assert!(a > 0.0, "point {k} is lit");
    }
}

#[test]
fn light_choice_and_light_pdfs_are_consistent() {
    let mut scene = floor_scene(5.0);
    scene.materials.push(Material::new("e", MaterialKind::Emission { radiance: Vec3::new(1.0, 2.0, 3.0) }));
    scene.spheres.push(Sphere { center: Vec3::new(1.0, 1.0, 0.0), radius: 0.3, material: 1 });
    scene.meshes.push(quad(
        Vec3::new(-1.0, 1.0, -0.5),
        Vec3::new(-0.5, 1.0, -0.5),
        Vec3::new(-0.5, 1.2, 0.5),
        Vec3::new(-1.0, 1.2, 0.5),
        1,
    ));
    scene.lights.push(SceneLight::Area {
        position: Vec3::new(0.0, 2.0, 0.0),
        normal: Vec3::NEG_Y,
        dim_x: Vec3::new(0.5, 0.0, 0.0),
        dim_y: Vec3::new(0.0, 0.0, 0.4),
        radiance: Vec3::splat(5.0),
    });
    scene.lights.push(SceneLight::Point {
        position: Vec3::new(0.0, 1.0, 1.0),
        intensity: Vec3::ONE,
        attenuation: Attenuation::default(),
    });
    scene.lights.push(SceneLight::Ambient { radiance: Vec3::splat(0.1) });
    let s = RenderScene::new(scene, &Default::default());
    let dist = &s.light_distribution;
    let total: f32 = (0..s.lights.len()).map(|i| dist.pmf(i)).sum();
    assert!((total - 1.0).abs() < 1e-5, "pmfs sum to {total}");
    // Choice frequencies follow the pmf; pmf is proportional to power.
    let mut counts = vec![0u32; s.lights.len()];
    let n = 200_000;
    for i in 0..n {
        let (k, p) = dist.sample((i as f32 + 0.5) / n as f32).unwrap();
        assert_eq!(p, dist.pmf(k));
        counts[k] += 1;
    }
    for (k, l) in s.lights.iter().enumerate() {
        let f = counts[k] as f32 / n as f32;
        assert!((f - dist.pmf(k)).abs() < 1e-3, "light {k}: {f} vs {}", dist.pmf(k));
        let ratio = dist.pmf(k) / dist.pmf(0);
        assert!((ratio - l.power() / s.lights[0].power()).abs() < 1e-3 * ratio.max(1.0));
    }
    // sample_li's pdf equals pdf_li at what was sampled, from many points with random
    // surface normals (and none: the zero vector).
    let mut rng = pathtracer_math::Pcg32::new(4, 4);
    let mut checked = 0;
    for i in 0..3000 {
        let p = Vec3::new(rng.next_f32() * 4.0 - 2.0, rng.next_f32() * 0.9, rng.next_f32() * 4.0 - 2.0);
        let np = if i % 5 == 0 {
            Vec3::ZERO
        } else {
            warp::square_to_uniform_sphere(Vec2::new(rng.next_f32(), rng.next_f32()))
        };
        for l in &s.lights {
            let Some(ls) = l.sample_li(p, np, Vec2::new(rng.next_f32(), rng.next_f32())) else {
                continue;
            };
            if ls.is_delta {
                assert_eq!(l.pdf_li(p, np, ls.wi, Vec3::ZERO, Vec3::ZERO), 0.0);
                continue;
            }
            let q = p + ls.dist * ls.wi;
            // The normal at the sampled point, from the light's own geometry.
            let nq = match *l {
                Light::Rect { n, .. } => n,
                Light::Triangle { n, .. } => n,
                Light::Sphere { center, .. } => (q - center).normalize(),
                _ => Vec3::ZERO,
            };
            let pdf = l.pdf_li(p, np, ls.wi, q, nq);
            assert!((pdf - ls.pdf).abs() <= 2e-3 * ls.pdf, "{l:?}: sampled pdf {} vs pdf_li {pdf}", ls.pdf);
            checked += 1;
        }
    }
    assert!(checked > 5000);
}

#[test]
fn light_pdfs_integrate_to_one_over_the_directions_that_reach_the_light() {
    // E over uniform directions of pdf_li(ω)·4π is ∫ pdf_li dω = 1 for a light seen whole.
    let mut scene = Scene::default();
    scene.materials.push(Material::new("e", MaterialKind::Emission { radiance: Vec3::ONE }));
    scene.spheres.push(Sphere { center: Vec3::new(0.0, 2.0, 0.0), radius: 0.5, material: 0 });
    scene.meshes.push(quad(
        Vec3::new(1.0, -1.0, -0.5),
        Vec3::new(1.5, -1.0, -0.5),
        Vec3::new(1.5, -0.8, 0.5),
        Vec3::new(1.0, -0.8, 0.5),
        0,
    ));
    scene.lights.push(SceneLight::Area {
        position: Vec3::new(-1.0, 0.0, 0.0),
        normal: Vec3::X,
        dim_x: Vec3::new(0.0, 0.5, 0.0),
        dim_y: Vec3::new(0.0, 0.0, 0.7),
        radiance: Vec3::ONE,
    });
    let s = RenderScene::new(scene, &Default::default());
    let p = Vec3::ZERO;
    // Without a surface normal, and with normals that weight the area light's corners
    // differently (one grazing: the light straddles the horizon).
    for np in [Vec3::ZERO, Vec3::NEG_X, Vec3::new(-0.2, 1.0, 0.3).normalize(), Vec3::new(0.1, 0.0, 1.0).normalize()] {
        let mut rng = pathtracer_math::Pcg32::new(8, 1);
        let n = 400_000;
        let mut sums = vec![0.0f64; s.lights.len()];
        let mut sums2 = vec![0.0f64; s.lights.len()];
        let mut counters = RayCounters::default();
        for _ in 0..n {
            let w = warp::square_to_uniform_sphere(Vec2::new(rng.next_f32(), rng.next_f32()));
            if let Some(hit) = s.geometry.intersect(&s.scene, &Ray::new(p, w), &mut counters)
                && let Some(l) = hit.light
            {
                let x = f64::from(s.lights[l as usize].pdf_li(p, np, w, hit.p, hit.n) * 4.0 * PI);
                sums[l as usize] += x;
                sums2[l as usize] += x * x;
            }
        }
        // Lights: two emissive triangles (one quad), the sphere, the area light; each one's
        // pdf integrates to one over the directions that reach it.
        assert_eq!(s.lights.len(), 4);
        for k in 0..sums.len() {
            let nf = f64::from(n);
            let v = sums[k] / nf;
            let se = ((sums2[k] / nf - v * v).max(0.0) / nf).sqrt();
            assert!(
                (v - 1.0).abs() < 4.5 * se && se < 0.03,
                "light {k} ({:?}), normal {np}: ∫ pdf = {v} ± {se}",
                s.lights[k]
            );
        }
    }
}

#[test]
fn no_shadow_acne_far_from_the_origin() {
    // A tilted plane far from the origin, lit by a point light: every point gets the exact value.
    let c = Vec3::new(1000.0, 250.0, -730.0);
    let (u, v) = (Vec3::new(1.0, 0.2, 0.0).normalize() * 50.0, Vec3::new(0.0, 0.3, 1.0).normalize() * 50.0);
    let mut scene = Scene::default();
    scene.materials.push(Material::new("d", MaterialKind::Diffuse { reflectance: Vec3::ONE }));
    scene.meshes.push(quad(c - u - v, c + u - v, c + u + v, c - u + v, 0));
    let n = u.cross(v).normalize();
    let lp = c + 20.0 * n + Vec3::new(3.0, 0.0, 1.0);
    scene.lights.push(SceneLight::Point {
        position: lp,
        intensity: Vec3::splat(100.0),
        attenuation: Attenuation::default(),
    });
    let s = RenderScene::new(scene, &Default::default());
    let it = integrator(&s, DirectStrategy::Lights, 1);
    let mut rng = pathtracer_math::Pcg32::new(3, 7);
    let mut counters = RayCounters::default();
    let mut sampler = Sampler::from(IndependentSampler::new(0));
    for _ in 0..5000 {
        let target = c + (2.0 * rng.next_f32() - 1.0) * 0.9 * u + (2.0 * rng.next_f32() - 1.0) * 0.9 * v;
        let from = target + 5.0 * n + Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) - Vec3::splat(0.5);
        let ray = Ray::new(from, (target - from).normalize());
        let si = s.geometry.intersect(&s.scene, &ray, &mut counters).unwrap();
        let l = it.estimate_direct(&si, &it.bsdf(&si), -ray.d, &mut sampler, &mut counters);
        assert!(l.x > 0.0, "shadow acne at {:?}", si.p);
    }
}

#[test]
fn no_light_leaks_through_a_contact() {
    // A wall x = 0 standing on the floor y = 0; the light is on the +x side. Floor points just
    // behind the wall (x < 0) must be dark, points just in front lit.
    let mut scene = floor_scene(2.0);
    scene.meshes.push(quad(
        Vec3::new(0.0, 0.0, -2.0),
        Vec3::new(0.0, 1.0, -2.0),
        Vec3::new(0.0, 1.0, 2.0),
        Vec3::new(0.0, 0.0, 2.0),
        0,
    ));
    scene.lights.push(SceneLight::Point {
        position: Vec3::new(0.5, 0.5, 0.0),
        intensity: Vec3::ONE,
        attenuation: Attenuation::default(),
    });
    let s = RenderScene::new(scene, &Default::default());
    let it = integrator(&s, DirectStrategy::Lights, 1);
    let mut sampler = Sampler::from(IndependentSampler::new(0));
    for x in [1e-6f32, 1e-5, 1e-4, 1e-3] {
        for (side, lit) in [(-x, false), (x, true)] {
            let si = hit_below(&s, Vec3::new(side, 0.5, 0.1));
            let mut counters = RayCounters::default();
            let l = it.estimate_direct(&si, &it.bsdf(&si), Vec3::Y, &mut sampler, &mut counters);
            assert_eq!(l.x > 0.0, lit, "x = {side}: {l}");
        }
    }
}
