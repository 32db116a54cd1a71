//! Clamping of indirect contributions (`RenderSettings::clamp`): a bound that is never reached
//! changes nothing, the bound holds for every sample, and lowering it only darkens pixels.
//! The scene is the project's own Cornell box (`scenes/cornell.toml`), whose glass sphere
//! focuses the ceiling light into caustics: fireflies far above 1 for a path tracer.
use pathtracer_film::Image;
use pathtracer_math::luminance;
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

#[test]
fn every_indirect_sample_is_bounded() {
    // With light sampling only (no MIS), a bounce count gets exactly one contribution per
    // sample: the next-event estimate at the vertex before, or — after a specular vertex — the
    // emitter a continuation ray hits. Keeping only bounce 3 (wall → glass → glass → light
    // among them), every sample is then a single contribution, and so is bounded by L; a pixel
    // is a mean of samples, bounded too.
    let (scene, camera) = cornell();
    let settings = RenderSettings { direct: DirectStrategy::Lights, bounces: BounceFilter::Only(3), spp: 16, ..base() };
    let l = 0.25f32;
    let plain = image(&scene, &camera, &settings);
    let worst = plain.pixels.iter().map(|p| p.max_element()).fold(0.0f32, f32::max);
    assert!(worst > 4.0 * l, "the unclamped caustic should exceed the bound by far, max {worst}");
    let clamped = image(&scene, &camera, &RenderSettings { clamp: Some(l), ..settings });
    let worst = clamped.pixels.iter().map(|p| p.max_element()).fold(0.0f32, f32::max);
    assert!(worst <= l * (1.0 + 1e-5), "a clamped pixel has a component {worst} > {l}");
    assert!(worst > 0.5 * l, "the clamped image still has its caustic, max {worst}");
}

#[test]
fn lowering_the_bound_darkens_every_pixel_and_the_mean() {
    // Paths and random numbers do not depend on the bound, so each contribution, hence each
    // pixel, can only fall as the bound does.
    let (scene, camera) = cornell();
    let bounds = [None, Some(16.0), Some(4.0), Some(1.0), Some(0.25)];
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
    assert!(means[4] < means[0] * 0.95, "a bound of 0.25 removes visible indirect light: {means:?}");
}
