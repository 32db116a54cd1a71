//! Clamping of indirect contributions (`RenderSettings::clamp`): a bound that is never reached
//! changes nothing, the bound holds for every sample, and lowering it only darkens pixels.
//! The scene is the project's own Cornell box (`scenes/cornell.toml`), whose glass sphere
//! focuses the ceiling light into caustics: fireflies far above 1 for a path tracer.
use pathtracer_film::Image;
use pathtracer_math::{Vec2, luminance};
use pathtracer_render::*;
use std::path::Path;
use std::sync::atomic::AtomicBool;

const W: u32 = 48;
const H: u32 = 48;

fn cornell() -> (RenderScene, Camera) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/cornell.toml");
    let scene = pathtracer_scene::load(&path).expect("scenes/cornell.toml loads");
    let desc = scene.camera.expect("cornell.toml has a camera");
    let rs = RenderScene::new(scene, &Default::default());
    let camera = Camera::from_desc(&desc, rs.camera_bounds(), W, H);
    (rs, camera)
}

fn image(scene: &RenderScene, camera: &Camera, settings: &RenderSettings) -> Image {
    render(scene, camera, settings, &|_| {}, &AtomicBool::new(false)).film.to_image()
}

fn base() -> RenderSettings {
    RenderSettings { spp: 8, max_depth: 6, light_samples: 1, seed: 3, ..Default::default() }
}

#[test]
fn a_bound_never_reached_changes_nothing_bit_for_bit() {
    let (scene, camera) = cornell();
    let plain = image(&scene, &camera, &base());
    let huge = image(&scene, &camera, &RenderSettings { clamp: Some(f32::MAX), ..base() });
    assert!(
        plain
            .pixels
            .iter()
            .zip(&huge.pixels)
            .all(|(a, b)| a.to_array().map(f32::to_bits) == b.to_array().map(f32::to_bits))
    );
}

/// Pixels whose whole footprint first meets a diffuse surface (probed at 5×5 points and at the
/// neighbouring pixels' too, so that no sample position can reach a sphere).
fn diffuse_pixels(scene: &RenderScene, camera: &Camera) -> Vec<bool> {
    let diffuse_at = |x: f32, y: f32| {
        let ray = camera.generate_ray(Vec2::new(x, y));
        scene.geometry.intersect(&scene.scene, &ray, &mut RayCounters::default()).is_some_and(|si| {
            matches!(scene.scene.materials[si.material as usize].kind, pathtracer_scene::MaterialKind::Diffuse { .. })
        })
    };
    let probe = |px: i32, py: i32| {
        (0..5).all(|i| (0..5).all(|j| diffuse_at(px as f32 + i as f32 / 4.0, py as f32 + j as f32 / 4.0)))
    };
    let (w, h) = (W as i32, H as i32);
    let ok: Vec<bool> = (0..h).flat_map(|y| (0..w).map(move |x| (x, y))).map(|(x, y)| probe(x, y)).collect();
    (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .map(|(x, y)| {
            (-1..=1).all(|dy| {
                (-1..=1).all(|dx| {
                    let (nx, ny) = (x + dx, y + dy);
                    !(0..w).contains(&nx) || !(0..h).contains(&ny) || ok[(ny * w + nx) as usize]
                })
            })
        })
        .collect()
}

#[test]
fn every_indirect_sample_is_bounded() {
    // With light sampling only (no MIS), a bounce count gets exactly one contribution per
    // sample: the next-event estimate at the vertex before, or — after a specular vertex — the
    // emitter a continuation ray hits. Keeping only bounce 3 (wall → glass → glass → light
    // among them), on pixels that first see a diffuse wall, every sample is then a single
    // indirect contribution, and so is bounded by L; a pixel is a mean of samples, bounded too.
    let (scene, camera) = cornell();
    let mask = diffuse_pixels(&scene, &camera);
    assert!(mask.iter().filter(|&&m| m).count() > mask.len() / 2, "most pixels see a wall first");
    let settings = RenderSettings { direct: DirectStrategy::Lights, bounces: BounceFilter::Only(3), spp: 16, ..base() };
    let l = 0.1f32;
    let worst = |img: &Image| {
        img.pixels.iter().zip(&mask).filter(|(_, m)| **m).map(|(p, _)| p.max_element()).fold(0.0f32, f32::max)
    };
    let plain = worst(&image(&scene, &camera, &settings));
    assert!(plain > 4.0 * l, "the unclamped caustic should exceed the bound by far, max {plain}");
    let clamped = worst(&image(&scene, &camera, &RenderSettings { clamp: Some(l), ..settings }));
    assert!(clamped <= l * (1.0 + 1e-5), "a clamped pixel has a component {clamped} > {l}");
    // Clamping scales contributions down; it does not drop them.
    assert!(clamped > 0.25 * l, "the clamped image still has its bounce-3 light, max {clamped}");
}

#[test]
fn light_seen_through_mirrors_and_glass_alone_is_not_clamped() {
    // Bounce 2 through the glass sphere (camera → glass → glass → light) draws no random
    // direction: not a firefly. Its pixels keep their unclamped value; the walls' do not.
    let (scene, camera) = cornell();
    let mask = diffuse_pixels(&scene, &camera);
    // The few pixels of light seen through the glass alone at this size and count are those
    // none of whose 8 paths reflected into the room on the way; which ones depends on the
    // sampler's pattern, so it is fixed here (Sobol: 1 of 3 such pixels at seed 3).
    let settings = RenderSettings {
        sampler: SamplerKind::Sobol,
        direct: DirectStrategy::Lights,
        bounces: BounceFilter::Only(2),
        ..base()
    };
    let plain = image(&scene, &camera, &settings);
    let clamped = image(&scene, &camera, &RenderSettings { clamp: Some(0.01), ..settings });
    let (mut kept_bright, mut walls_clamped) = (0, 0);
    for ((p, c), m) in plain.pixels.iter().zip(&clamped.pixels).zip(&mask) {
        if *m {
            assert!(c.max_element() <= 0.01 * (1.0 + 1e-5), "a wall pixel {c} above the bound");
            walls_clamped += usize::from(p.max_element() > 0.02);
        } else if p.max_element() > 1.0 && c == p {
            kept_bright += 1;
        }
    }
    assert!(kept_bright > 0, "the light seen through the glass sphere keeps its brightness");
    assert!(walls_clamped > 0, "the walls' two-bounce light is clamped");
}

#[test]
fn lowering_the_bound_darkens_every_pixel_and_the_mean() {
    // Paths and random numbers do not depend on the bound, so each contribution, hence each
    // pixel, can only fall as the bound does.
    let (scene, camera) = cornell();
    let bounds = [None, Some(16.0), Some(4.0), Some(1.0), Some(0.25), Some(0.01)];
    let images: Vec<Image> =
        bounds.iter().map(|&clamp| image(&scene, &camera, &RenderSettings { clamp, ..base() })).collect();
    let means: Vec<f64> = images
        .iter()
        .map(|img| img.pixels.iter().map(|p| f64::from(luminance(*p))).sum::<f64>() / img.pixels.len() as f64)
        .collect();
    for (pair, bound) in images.windows(2).zip(&bounds[1..]) {
        for (hi, lo) in pair[0].pixels.iter().zip(&pair[1].pixels) {
            assert!(lo.cmple(*hi).all(), "clamp {bound:?}: pixel {lo} above {hi} of the higher bound");
        }
    }
    for w in means.windows(2) {
        assert!(w[1] <= w[0], "means {means:?} must not increase as the bound falls");
    }
    // Where the bound lies between the walls' indirect contributions it removes part of them;
    // how much at 0.25 depends on the fireflies the 8 samples happened to catch (3.5 % to
    // 5 % here, by sampler). A bound of 0.01 lies below most of them: 19 % darker here.
    assert!(means[5] < means[0] * 0.9, "a bound of 0.01 removes visible indirect light: {means:?}");
}
