//! Global illumination: the white furnace, bounce isolation, Russian roulette, adaptive
//! sampling, and converged renders against the references in `shared/refs`.
use pathtracer_film::metrics::{mean_luminance, read_exr, rel_mse};
use pathtracer_math::testing::shared_scenes_dir;
use pathtracer_math::{Vec3, luminance};
use pathtracer_render::*;
use pathtracer_scene::{Material, MaterialKind, Scene, Sphere};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

fn run(scene: &RenderScene, camera: &Camera, settings: &RenderSettings) -> RenderOutput {
    render(scene, camera, settings, &|_| {}, &AtomicBool::new(false))
}

/// A camera at `eye` looking down −z with a 60° vertical field of view.
fn camera_at(eye: Vec3, w: u32, h: u32) -> Camera {
    let screen_dist = f64::from(h) / 2.0 / (30f64.to_radians().tan());
    Camera {
        eye,
        target: eye - Vec3::Z,
        basis: [Vec3::X, Vec3::Y, Vec3::Z],
        hfov: 2.0 * (f64::from(w) / 2.0 / screen_dist).atan().to_degrees(),
        vfov: 60.0,
        screen_dist,
        width: w,
        height: h,
        lens: ThinLens::PINHOLE,
    }
}

/// Mean over pixels and its standard error (pixels are independent estimates of one value).
fn pixel_mean(img: &pathtracer_film::Image) -> (f64, f64) {
    let v: Vec<f64> = img.pixels.iter().map(|p| f64::from(luminance(*p))).collect();
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0);
    (m, (var / n).sqrt())
}

fn furnace(rho: f32, le: f32) -> RenderScene {
    let mut scene = Scene::default();
    let mut m = Material::new("furnace", MaterialKind::Diffuse { reflectance: Vec3::splat(rho) });
    m.emission = Vec3::splat(le);
    scene.materials.push(m);
    scene.spheres.push(Sphere { center: Vec3::ZERO, radius: 1.0, material: 0 });
    RenderScene::new(scene, &Default::default())
}

#[test]
fn white_furnace_gives_le_over_one_minus_rho_with_and_without_russian_roulette() {
    let (rho, le) = (0.5f32, 0.8f32);
    let scene = furnace(rho, le);
    let camera = camera_at(Vec3::new(0.2, -0.1, 0.3), 24, 16);
    let max_depth = 40; // ρ^41 ≈ 5e-13: the truncation is invisible
    let exact = f64::from(le / (1.0 - rho));
    let mut costs = Vec::new();
    for (rr, seed) in [(None, 1), (Some(1), 2), (Some(3), 3)] {
        let settings = RenderSettings { spp: 32, max_depth, rr_depth: rr, seed, ..Default::default() };
        let out = run(&scene, &camera, &settings);
        let (m, se) = pixel_mean(&out.film.to_image());
        assert!((m - exact).abs() < 4.5 * se && se < 0.01 * exact, "rr {rr:?}: {m} ± {se} vs {exact}");
        costs.push(out.stats.counters.rays as f64 / out.stats.samples as f64);
    }
    // Russian roulette ends paths early: fewer rays per sample than running all 40 bounces.
    assert!(costs[1] < 0.5 * costs[0] && costs[2] < costs[0], "rays per sample {costs:?}");
}

fn cornell() -> (RenderScene, Camera) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/cornell.dae");
    let loaded = pathtracer_scene::load(&path).unwrap();
    let desc = loaded.camera;
    let scene = RenderScene::new(loaded, &Default::default());
    // At 100×80 the CS184 framing shows the middle of the box (walls, floor, spheres).
    let camera = Camera::cs184(desc.as_ref(), scene.camera_bounds(), 100, 80);
    (scene, camera)
}

#[test]
fn single_bounces_add_up_to_the_cumulative_image() {
    let (scene, camera) = cornell();
    let base = RenderSettings { spp: 4, max_depth: 4, seed: 5, ..Default::default() };
    let upto = run(&scene, &camera, &RenderSettings { bounces: BounceFilter::UpTo(3), ..base.clone() }).film.to_image();
    let mut sum = vec![Vec3::ZERO; upto.pixels.len()];
    for k in 0..=3 {
        let only =
            run(&scene, &camera, &RenderSettings { bounces: BounceFilter::Only(k), ..base.clone() }).film.to_image();
        for (s, p) in sum.iter_mut().zip(&only.pixels) {
            *s += *p;
        }
        if k == 2 {
            assert!(only.pixels.iter().any(|p| p.max_element() > 0.0), "bounce 2 carries light");
        }
    }
    for (i, (a, b)) in sum.iter().zip(&upto.pixels).enumerate() {
        assert!((*a - *b).abs().max_element() <= 1e-5 * b.max_element().max(1e-3), "pixel {i}: {a} vs {b}");
    }
    // And the layers of one render are the same single bounces.
    let layered = run(&scene, &camera, &RenderSettings { bounce_layers: true, ..base.clone() });
    assert_eq!(layered.bounce_layers.len(), 5);
    let only1 =
        run(&scene, &camera, &RenderSettings { bounces: BounceFilter::Only(1), ..base.clone() }).film.to_image();
    let layer1 = layered.bounce_layers[1].to_image();
    for (a, b) in layer1.pixels.iter().zip(&only1.pixels) {
        assert!((*a - *b).abs().max_element() <= 1e-6 * b.max_element().max(1e-3));
    }
}

#[test]
fn russian_roulette_keeps_the_mean_and_lowers_the_cost() {
    let (scene, camera) = cornell();
    let base = RenderSettings { spp: 16, max_depth: 12, ..Default::default() };
    let off = run(&scene, &camera, &RenderSettings { rr_depth: None, seed: 1, ..base.clone() });
    let on = run(&scene, &camera, &RenderSettings { rr_depth: Some(2), seed: 2, ..base.clone() });
    // Compare per-pixel differences: their mean is 0 if both are unbiased.
    let (a, b) = (off.film.to_image(), on.film.to_image());
    let d: Vec<f64> =
        a.pixels.iter().zip(&b.pixels).map(|(x, y)| f64::from(luminance(*x)) - f64::from(luminance(*y))).collect();
    let n = d.len() as f64;
    let m = d.iter().sum::<f64>() / n;
    let se = (d.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0) / n).sqrt();
    assert!(m.abs() < 4.5 * se, "mean difference {m} ± {se}");
    let cost = |o: &RenderOutput| o.stats.counters.rays as f64 / o.stats.samples as f64;
    assert!(cost(&on) < 0.8 * cost(&off), "rays per sample: on {} off {}", cost(&on), cost(&off));
}

#[test]
fn adaptive_sampling_stops_flat_pixels_early() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/cornell.dae");
    let loaded = pathtracer_scene::load(&path).unwrap();
    let desc = loaded.camera;
    let scene = RenderScene::new(loaded, &Default::default());
    // At 160×120 the 800×600 framing is cropped to the box's middle... use the full view at a
    // tenth of the size instead: the CS184 framing keeps the screen distance, so build it at
    // 800×600 and scale the screen distance.
    let mut camera = Camera::cs184(desc.as_ref(), scene.camera_bounds(), 800, 600);
    camera.width = 160;
    camera.height = 120;
    camera.screen_dist /= 5.0;
    let (spp, batch) = (64, 8);
    let settings =
        RenderSettings { spp, max_depth: 3, adaptive: Some(Adaptive { batch, tolerance: 0.05 }), ..Default::default() };
    let out = run(&scene, &camera, &settings);
    let counts = &out.sample_counts;
    // The black surround (no geometry) is flat: it stops at the first check.
    assert_eq!(counts[0], batch, "corner pixel");
    assert_eq!(counts[counts.len() - 1], batch);
    // Inside the box, pixels are noisy and take more samples on average.
    let centre: Vec<u32> =
        (50..70).flat_map(|y| (70..90).map(move |x| (x, y))).map(|(x, y)| counts[y * 160 + x]).collect();
    let mean_centre = centre.iter().map(|&c| f64::from(c)).sum::<f64>() / centre.len() as f64;
    assert!(mean_centre > 2.0 * f64::from(batch), "box pixels average {mean_centre} samples");
    assert!(counts.iter().all(|&c| c >= batch && c <= spp && (c % batch == 0 || c == spp)));
    assert_eq!(out.stats.samples, counts.iter().map(|&c| u64::from(c)).sum::<u64>());
    // Tolerance 0: every pixel takes every sample.
    let all = run(&scene, &camera, &RenderSettings { adaptive: Some(Adaptive { batch, tolerance: 0.0 }), ..settings });
    assert!(all.sample_counts.iter().all(|&c| c == spp));
}

#[test]
fn converged_references_are_matched() {
    let Some(scenes) = shared_scenes_dir() else {
        eprintln!("skipped: the shared scenes folder is missing (set PATHTRACER_SCENES)");
        return;
    };
    let refs: PathBuf = scenes.join("../refs");
    if !refs.join("README.md").exists() {
        eprintln!("skipped: no reference renders in {}", refs.display());
        return;
    }
    // README of the refs: Mitsuba path tracer, max_depth 6 = CS184 -m 5, 480×360, box filter.
    // 16 spp here (the 64-spp yardstick's noise scales as 1/spp, so the allowed figures are 4×).
    let spp = 16;
    for name in ["CBspheres_lambertian", "CBbunny"] {
        let loaded = pathtracer_scene::load(&scenes.join(format!("cs184/sky/{name}.dae"))).unwrap();
        let desc = loaded.camera;
        let scene = RenderScene::new(loaded, &Default::default());
        let camera = Camera::cs184(desc.as_ref(), scene.camera_bounds(), 480, 360);
        let settings = RenderSettings { spp, light_samples: 1, max_depth: 5, seed: 1, ..Default::default() };
        let ours = run(&scene, &camera, &settings).film.to_image();
        let converged = read_exr(&refs.join(format!("{name}_m5.exr"))).unwrap();
        let mitsuba64 = read_exr(&refs.join(format!("{name}_m5_64spp.exr"))).unwrap();
        assert_eq!((converged.width, converged.height), (480, 360));
        let (lo, lr) = (mean_luminance(&ours), mean_luminance(&converged));
        assert!((lo / lr - 1.0).abs() < 0.02, "{name}: mean luminance {lo} vs reference {lr}");
        let scale = 64.0 / f64::from(spp);
        let (yard, yard_block) = (rel_mse(&mitsuba64, &converged, 1), rel_mse(&mitsuba64, &converged, 8));
        let (ours_px, ours_block) = (rel_mse(&ours, &converged, 1), rel_mse(&ours, &converged, 8));
        eprintln!(
            "{name}: mean luminance {lo:.5} vs {lr:.5}; relMSE {ours_px:.3e} (yardstick ×{scale}: {:.3e}), 8×8 blocks {ours_block:.3e} ({:.3e})",
            yard * scale,
            yard_block * scale
        );
        assert!(ours_px < 1.3 * scale * yard, "{name}: relMSE {ours_px} vs {scale}× the 64-spp yardstick {yard}");
        assert!(ours_block < 1.3 * scale * yard_block, "{name}: block relMSE {ours_block} vs {}", scale * yard_block);
    }
}

#[test]
fn path_tracing_without_next_event_estimation_converges_to_the_same_image() {
    // The white furnace with pure BSDF sampling (no shadow rays) and with light sampling only.
    let (rho, le) = (0.5f32, 0.8f32);
    let scene = furnace(rho, le);
    let camera = camera_at(Vec3::new(0.1, 0.2, -0.3), 24, 16);
    let exact = f64::from(le / (1.0 - rho));
    for (direct, seed) in [(DirectStrategy::Bsdf, 7), (DirectStrategy::Lights, 8)] {
        let settings = RenderSettings { spp: 32, max_depth: 40, direct, seed, ..Default::default() };
        let (m, se) = pixel_mean(&run(&scene, &camera, &settings).film.to_image());
        assert!((m - exact).abs() < 4.5 * se && se < 0.01 * exact, "{direct:?}: {m} ± {se} vs {exact}");
    }
    // And on the Cornell box, NEE (MIS) and pure BSDF sampling agree on the mean.
    let (scene, camera) = cornell();
    let base = RenderSettings { spp: 64, max_depth: 3, ..Default::default() };
    let a =
        run(&scene, &camera, &RenderSettings { direct: DirectStrategy::Mis, seed: 1, ..base.clone() }).film.to_image();
    let b = run(&scene, &camera, &RenderSettings { direct: DirectStrategy::Bsdf, seed: 2, ..base }).film.to_image();
    let d: Vec<f64> = a.pixels.iter().zip(&b.pixels).map(|(x, y)| f64::from(luminance(*x) - luminance(*y))).collect();
    let n = d.len() as f64;
    let m = d.iter().sum::<f64>() / n;
    let se = (d.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0) / n).sqrt();
    assert!(m.abs() < 4.5 * se, "MIS vs BSDF-only mean difference {m} ± {se}");
}

#[test]
fn white_furnace_with_every_material() {
    // A unit sphere under a uniform sky of radiance 1, filling the view: a lossless material is
    // invisible (radiance 1 everywhere); a lossy one is never brighter than the sky.
    let materials = [
        ("diffuse 1", MaterialKind::Diffuse { reflectance: Vec3::ONE }, true),
        ("mirror 1", MaterialKind::Mirror { reflectance: Vec3::ONE }, true),
        (
            "glass",
            MaterialKind::Glass { reflectance: Vec3::ONE, transmittance: Vec3::ONE, roughness: 0.0, ior: 1.5 },
            true,
        ),
        ("refraction", MaterialKind::Refraction { transmittance: Vec3::ONE, roughness: 0.0, ior: 1.33 }, true),
        (
            "rough glass",
            MaterialKind::Glass { reflectance: Vec3::ONE, transmittance: Vec3::ONE, roughness: 0.3, ior: 1.5 },
            false,
        ),
        (
            "copper",
            MaterialKind::Microfacet { alpha: 0.2, eta: Vec3::new(0.2, 0.92, 1.1), k: Vec3::new(3.9, 2.45, 2.14) },
            false,
        ),
        (
            "near-perfect conductor",
            MaterialKind::Microfacet { alpha: 0.05, eta: Vec3::ONE, k: Vec3::splat(1e3) },
            false,
        ),
    ];
    for (i, (name, kind, lossless)) in materials.into_iter().enumerate() {
        let mut scene = Scene::default();
        scene.materials.push(Material::new(name, kind));
        scene.spheres.push(Sphere { center: Vec3::ZERO, radius: 1.0, material: 0 });
        scene.lights.push(pathtracer_scene::Light::Ambient { radiance: Vec3::ONE });
        let rs = RenderScene::new(scene, &Default::default());
        // From 2.2 units away the 60° view sees the sphere over its middle.
        let camera = camera_at(Vec3::new(0.0, 0.0, 2.2), 20, 20);
        let settings = RenderSettings { spp: 64, max_depth: 50, seed: i as u64, ..Default::default() };
        let (m, se) = pixel_mean(&run(&rs, &camera, &settings).film.to_image());
        if lossless {
            assert!((m - 1.0).abs() < 4.5 * se + 1e-4 && se < 0.01, "{name}: {m} ± {se}");
        } else {
            assert!(m < 1.0 + 4.5 * se + 1e-4 && m > 0.3, "{name}: {m} ± {se}");
        }
    }
}
