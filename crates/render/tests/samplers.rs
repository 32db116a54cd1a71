//! Every sampler converges to the references in `shared/refs` (no bias), and the default
//! sampler is clearly less noisy than the independent one at equal samples.
use pathtracer_film::Image;
use pathtracer_film::metrics::{mean_luminance, read_exr, rel_mse};
use pathtracer_math::testing::shared_scenes_dir;
use pathtracer_render::*;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

/// The shared scenes and references, or `None` (the test then skips).
fn shared() -> Option<(PathBuf, PathBuf)> {
    let Some(scenes) = shared_scenes_dir() else {
        eprintln!("skipped: the shared scenes folder is missing (set PATHTRACER_SCENES)");
        return None;
    };
    let refs = scenes.join("../refs");
    if !refs.join("README.md").exists() {
        eprintln!("skipped: no reference renders in {}", refs.display());
        return None;
    }
    Some((scenes, refs))
}

fn crop(img: &Image, [x0, y0, w, h]: [u32; 4]) -> Image {
    let pixels = (y0..y0 + h)
        .flat_map(|y| (x0..x0 + w).map(move |x| (y * img.width + x) as usize))
        .map(|i| img.pixels[i])
        .collect();
    Image { width: w, height: h, pixels }
}

/// Renders the cell of a CS184 Cornell box at 480×360, `-l 1 -m 5` (the references' settings).
fn render_cell(
    scenes: &std::path::Path,
    name: &str,
    sampler: SamplerKind,
    spp: u32,
    seed: u64,
    cell: [u32; 4],
) -> Image {
    let loaded = pathtracer_scene::load(&scenes.join(format!("cs184/sky/{name}.dae"))).unwrap();
    let desc = loaded.camera;
    let scene = RenderScene::new(loaded, &Default::default());
    let camera = Camera::cs184(desc.as_ref(), scene.camera_bounds(), 480, 360);
    let settings =
        RenderSettings { spp, light_samples: 1, max_depth: 5, seed, sampler, region: Some(cell), ..Default::default() };
    let out = render(&scene, &camera, &settings, &|_| {}, &AtomicBool::new(false));
    crop(&out.film.to_image(), cell)
}

#[test]
fn every_sampler_converges_to_the_references() {
    let Some((scenes, refs)) = shared() else { return };
    // 16 spp on a 160×120 cell (floor, box sides, the bunny or spheres, the light's bounce).
    let (spp, cell) = (16, [160, 150, 160, 120]);
    for name in ["CBspheres_lambertian", "CBbunny"] {
        let converged = crop(&read_exr(&refs.join(format!("{name}_m5.exr"))).unwrap(), cell);
        let mitsuba64 = crop(&read_exr(&refs.join(format!("{name}_m5_64spp.exr"))).unwrap(), cell);
        let scale = 64.0 / f64::from(spp);
        let (yard, yard_block) = (rel_mse(&mitsuba64, &converged, 1), rel_mse(&mitsuba64, &converged, 8));
        for &(sname, kind) in SamplerKind::ALL {
            let img = render_cell(&scenes, name, kind, spp, 3, cell);
            let (lo, lr) = (mean_luminance(&img), mean_luminance(&converged));
            let (px, block) = (rel_mse(&img, &converged, 1), rel_mse(&img, &converged, 8));
            eprintln!(
                "{name} / {sname}: mean luminance {:.4} of the reference's, relMSE {px:.3e}, 8×8 blocks {block:.3e} (independent 64-spp yardstick ×{scale}: {:.3e}, {:.3e})",
                lo / lr,
                yard * scale,
                yard_block * scale
            );
            // The cell's mean has a relative standard error of about 0.1 % at 16 spp.
            assert!((lo / lr - 1.0).abs() < 0.01, "{name} / {sname}: mean luminance {lo} vs reference {lr}");
            assert!(px < 1.3 * scale * yard, "{name} / {sname}: relMSE {px} vs {scale}× the yardstick {yard}");
            assert!(
                block < 1.3 * scale * yard_block,
                "{name} / {sname}: block relMSE {block} vs {}",
                scale * yard_block
            );
        }
    }
}

#[test]
fn the_default_sampler_is_clearly_less_noisy_than_the_independent_one() {
    let Some((scenes, refs)) = shared() else { return };
    // 64 spp on a 120×90 cell around the bunny / the spheres, fixed seeds.
    let cell = [180, 135, 120, 90];
    for name in ["CBspheres_lambertian", "CBbunny"] {
        let converged = crop(&read_exr(&refs.join(format!("{name}_m5.exr"))).unwrap(), cell);
        let e = |kind| rel_mse(&render_cell(&scenes, name, kind, 64, 1, cell), &converged, 1);
        let (default, independent) = (e(SamplerKind::default()), e(SamplerKind::Independent));
        eprintln!("{name}: relMSE at 64 spp: default sampler {default:.3e}, independent {independent:.3e}");
        assert!(
            default < RATIO * independent,
            "{name}: relMSE {default} not below {RATIO}× independent's {independent}"
        );
    }
}

/// The largest allowed ratio of the default sampler's relMSE to the independent sampler's.
const RATIO: f64 = 0.5;
