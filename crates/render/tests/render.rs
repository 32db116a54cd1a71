//! End-to-end checks of the render crate: CS184's camera framing, determinism across thread
//! counts, and the normals integrator.
use pathtracer_math::testing::shared_scenes_dir;
use pathtracer_math::{Vec2, Vec3};
use pathtracer_render::*;
use pathtracer_scene::Scene;
use std::path::Path;
use std::sync::atomic::AtomicBool;

fn project_scene(name: &str) -> Scene {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes").join(name);
    pathtracer_scene::load(&p).unwrap_or_else(|e| panic!("{e}"))
}

fn render_with_threads(scene: &Scene, settings: &RenderSettings, w: u32, h: u32, threads: usize) -> Vec<Vec3> {
    let rs = RenderScene::new(scene.clone(), &Default::default());
    let camera = Camera::cs184(scene.camera.as_ref(), rs.camera_bounds(), w, h);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    let out = pool.install(|| render(&rs, &camera, settings, &|_| {}, &AtomicBool::new(false)));
    let (film, stats) = (out.film, out.stats);
    assert!(!stats.cancelled);
    if settings.integrator == IntegratorKind::Normals {
        assert_eq!(stats.counters.rays, u64::from(w * h * settings.spp));
    }
    film.to_image().pixels
}

#[test]
fn cbspheres_camera_matches_cs184() {
    let Some(dir) = shared_scenes_dir() else {
        eprintln!("skipped: the shared scenes folder is missing (set PATHTRACER_SCENES)");
        return;
    };
    let scene = pathtracer_scene::load(&dir.join("cs184/sky/CBspheres.dae")).unwrap();
    let cam = Camera::cs184(scene.camera.as_ref(), scene.bounds(), 480, 360);
    assert!((cam.eye - Vec3::new(0.0, 0.75, 4.8023)).length() < 2e-3, "eye {:?}", cam.eye);
    assert!((cam.target - Vec3::new(0.0, 0.75, 0.0)).length() < 2e-3, "target {:?}", cam.target);
    assert!((cam.vfov - 23.2488).abs() < 1e-3, "vfov {}", cam.vfov);
    assert!((cam.hfov - 30.6764).abs() < 1e-3, "hfov {}", cam.hfov);
    // The centre ray looks straight at the target, and the top edge is at vfov/2.
    let c = cam.generate_ray(Vec2::new(240.0, 180.0));
    assert!((c.d - (cam.target - cam.eye).normalize()).length() < 1e-5);
    let top = cam.generate_ray(Vec2::new(240.0, 0.0));
    let angle = f64::from(top.d.angle_between(c.d)).to_degrees();
    assert!((angle - cam.vfov / 2.0).abs() < 1e-3, "{angle}");
    // At 800×600 the field of view is the file's: xfov 49.13434° and the 4:3 vertical one.
    let full = Camera::cs184(scene.camera.as_ref(), scene.bounds(), 800, 600);
    assert!((full.hfov - 49.134_34).abs() < 1e-3 && (full.vfov - 37.8493).abs() < 1e-3, "{full:?}");
    assert!((full.screen_dist - cam.screen_dist).abs() < 1e-9, "-r keeps the screen distance");
}

#[test]
fn project_cornell_box_is_framed_from_the_front() {
    let scene = project_scene("cornell.dae");
    assert_eq!((scene.triangle_count(), scene.spheres.len(), scene.lights.len()), (10, 2, 1));
    let cam = Camera::cs184(scene.camera.as_ref(), scene.bounds(), 800, 600);
    // The published camera looks down +z at the open front: the eye is on the −z side.
    assert!(cam.eye.z < -1.0 && cam.eye.x.abs() < 1e-4 && cam.eye.y.abs() < 1e-3, "{:?}", cam.eye);
    // Fitted 4:3 from the file's square 39.3° view: vertical kept, horizontal widened.
    assert!((cam.vfov - 39.3077).abs() < 1e-3 && cam.hfov > cam.vfov, "{cam:?}");
}

#[test]
fn images_do_not_depend_on_the_thread_count() {
    let mut scenes = vec![("cornell.dae", project_scene("cornell.dae"))];
    if let Some(dir) = shared_scenes_dir() {
        scenes.push(("CBbunny.dae", pathtracer_scene::load(&dir.join("cs184/sky/CBbunny.dae")).unwrap()));
    } else {
        eprintln!("skipped CBbunny: the shared scenes folder is missing (set PATHTRACER_SCENES)");
    }
    for (name, scene) in &scenes {
        // Direct lighting (MIS), so light and BSDF sampling streams are exercised too.
        let settings = RenderSettings { spp: 2, seed: 7, integrator: IntegratorKind::Direct, ..Default::default() };
        // 810×610 is not a multiple of the tile size, so edge tiles are covered too, and at
        // this size the whole box is in view (CS184 framing), so there are edges to anti-alias.
        let (w, h) = (810, 610);
        let one = render_with_threads(scene, &settings, w, h, 1);
        let two = render_with_threads(scene, &settings, w, h, 2);
        let three = render_with_threads(scene, &settings, w, h, 3);
        let first_difference = |a: &[Vec3], b: &[Vec3]| {
            a.iter().zip(b).position(|(p, q)| p.to_array().map(f32::to_bits) != q.to_array().map(f32::to_bits))
        };
        assert_eq!(first_difference(&one, &two), None, "{name}: -t 1 and -t 2 differ");
        assert_eq!(first_difference(&one, &three), None, "{name}: -t 1 and -t 3 differ");
        // And the seed matters: another seed moves the sample positions (edges change).
        let other = render_with_threads(scene, &RenderSettings { seed: 8, ..settings }, w, h, 2);
        assert!(first_difference(&one, &other).is_some(), "{name}: the seed has no effect");
    }
}

#[test]
fn normals_integrator_shows_the_shading_normal() {
    let scene = project_scene("cornell.dae");
    let (w, h) = (800, 600);
    let settings = RenderSettings { integrator: IntegratorKind::Normals, ..Default::default() };
    let img = render_with_threads(&scene, &settings, w, h, 2);
    // At 800×600 the box sits in the middle of the frame: the corners look past it.
    assert_eq!(img[0], Vec3::ZERO);
    // The image centre sees the back wall, whose normal faces the camera (−z): (0.5, 0.5, 0).
    let c = img[(h / 2 * w + w / 2) as usize];
    assert!((c - Vec3::new(0.5, 0.5, 0.0)).length() < 1e-4, "{c}");
    // Every value is n·0.5 + 0.5 of a unit normal.
    for p in img.iter().filter(|p| **p != Vec3::ZERO) {
        let n = *p * 2.0 - Vec3::ONE;
        assert!((n.length() - 1.0).abs() < 1e-3, "{p}");
    }
}
