//! The thin lens: bokeh takes the aperture's shape and size; partial renders equal the same
//! pixels of a full render.
use pathtracer_math::{Vec2, Vec3};
use pathtracer_render::*;
use pathtracer_scene::{Material, MaterialKind, Scene, Sphere};
use std::sync::atomic::AtomicBool;

fn camera(w: u32, h: u32, lens: ThinLens) -> Camera {
    let screen_dist = f64::from(h) / 2.0 / 30f64.to_radians().tan();
    Camera {
        eye: Vec3::ZERO,
        target: Vec3::NEG_Z,
        basis: [Vec3::X, Vec3::Y, Vec3::Z],
        hfov: 2.0 * (f64::from(w) / 2.0 / screen_dist).atan().to_degrees(),
        vfov: 60.0,
        screen_dist,
        width: w,
        height: h,
        lens,
    }
}

/// A tiny bright sphere 4 units away, focus at 1: its image is the aperture, blurred.
fn bokeh(aperture: Aperture) -> (Vec<f32>, u32) {
    let mut scene = Scene::default();
    scene.materials.push(Material::new("lamp", MaterialKind::Emission { radiance: Vec3::splat(100.0) }));
    scene.spheres.push(Sphere { center: Vec3::new(0.0, 0.0, -4.0), radius: 0.15, material: 0 });
    let rs = RenderScene::new(scene, &Default::default());
    let n = 128;
    let cam = camera(n, n, ThinLens { radius: 0.2, focal_distance: 1.0, aperture });
    let settings = RenderSettings { spp: 512, max_depth: 0, ..Default::default() };
    let out = render(&rs, &cam, &settings, &|_| {}, &AtomicBool::new(false));
    (out.film.to_image().pixels.iter().map(|p| p.y).collect(), n)
}

/// Area (pixels above half the plateau, the plateau being the mean within r/2 of the centre), and
/// the chord lengths of the bright region along the central rows and columns.
fn measure(v: &[f32], n: u32, r: f64) -> (f64, f64, f64) {
    let c = f64::from(n) / 2.0;
    let central: Vec<f32> = (0..n * n)
        .filter(|i| ((f64::from(i % n) + 0.5 - c).powi(2) + (f64::from(i / n) + 0.5 - c).powi(2)).sqrt() < 0.5 * r)
        .map(|i| v[i as usize])
        .collect();
    let plateau = central.iter().sum::<f32>() / central.len() as f32;
    let bright = |x: u32, y: u32| v[(y * n + x) as usize] > 0.5 * plateau;
    let area = (0..n * n).filter(|&i| bright(i % n, i / n)).count() as f64;
    // Chord lengths through the centre as line integrals over the plateau (robust to noise),
    // averaged over the four middle rows (columns).
    let band = n / 2 - 2..n / 2 + 2;
    let p = f64::from(plateau);
    let row =
        band.clone().map(|y| (0..n).map(|x| f64::from(v[(y * n + x) as usize])).sum::<f64>() / p).sum::<f64>() / 4.0;
    let col = band.map(|x| (0..n).map(|y| f64::from(v[(y * n + x) as usize])).sum::<f64>() / p).sum::<f64>() / 4.0;
    (area, row, col)
}

#[test]
fn bokeh_has_the_shape_and_size_of_the_aperture() {
    // Blur radius on the film: screen distance × R × |1/f − 1/z| pixels.
    let sd = 64.0 / 30f64.to_radians().tan();
    let r = sd * 0.2 * (1.0 - 0.25);
    let (c, n) = bokeh(Aperture::Circle);
    let (s, _) = bokeh(Aperture::Square);
    let (h, _) = bokeh(Aperture::Polygon { sides: 6, rotation: 0.0 });
    let (ac, wc, hc) = measure(&c, n, r);
    let (as_, ws, hs) = measure(&s, n, r);
    let (ah, wh, hh) = measure(&h, n, r);
    let pi = std::f64::consts::PI;
    assert!((ac / (pi * r * r) - 1.0).abs() < 0.08, "circle area {ac} vs {}", pi * r * r);
    assert!((as_ / ac - 4.0 / pi).abs() < 0.06, "square/circle area {}", as_ / ac);
    assert!((ah / ac - 1.5 * 3f64.sqrt() / pi).abs() < 0.05, "hexagon/circle area {}", ah / ac);
    // Widths through the centre: the circle and square are as wide as tall (2r); the hexagon,
    // with a vertex on +x, is 2r wide and √3·r tall.
    assert!((wc - 2.0 * r).abs() <= 1.5 && (hc - wc).abs() <= 1.0, "circle {wc}×{hc}, r {r}");
    assert!((ws - 2.0 * r).abs() <= 1.5 && (hs - ws).abs() <= 1.0, "square {ws}×{hs}");
    // (The light's own image, ~4 px across, rounds the vertices: the vertex-to-vertex chord comes
    // out a little short of 2r; the flat-to-flat one is exact.)
    assert!((hh - 3f64.sqrt() * r).abs() <= 1.5 && wh / hh > 1.05 && wh / hh < 1.2, "hexagon {wh}×{hh}, r {r}");
}

#[test]
fn a_pinhole_and_a_lens_focused_on_a_plane_agree_there() {
    // Points on the plane of focus are sharp: a lens ray and the pinhole ray meet there.
    let lens = ThinLens { radius: 0.3, focal_distance: 2.5, aperture: Aperture::Circle };
    let c = camera(64, 48, lens);
    let mut s = IndependentSampler::new(1);
    for i in 0..100 {
        s.start_pixel_sample(i, 0);
        let p = Vec2::new(64.0 * s.get_1d(), 48.0 * s.get_1d());
        let pin = c.generate_ray(p);
        let lr = c.generate_ray_lens(p, s.get_2d());
        let t_pin = 2.5 / -pin.d.z;
        let t_lens = (2.5 + lr.o.z) / -lr.d.z;
        assert!((pin.at(t_pin) - lr.at(t_lens)).length() < 1e-4);
        assert!(lr.o.z.abs() < 1e-6 && lr.o.length() <= 0.3 + 1e-5, "the ray starts on the lens");
    }
}

#[test]
fn a_cell_is_the_same_as_those_pixels_of_the_whole_image() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/cornell.dae");
    let loaded = pathtracer_scene::load(&path).unwrap();
    let desc = loaded.camera;
    let rs = RenderScene::new(loaded, &Default::default());
    let mut cam = Camera::cs184(desc.as_ref(), rs.camera_bounds(), 120, 90);
    cam.lens = ThinLens { radius: 0.02, focal_distance: cam.target_distance(), aperture: Aperture::Square };
    let base = RenderSettings { spp: 4, max_depth: 3, seed: 9, ..Default::default() };
    let full = render(&rs, &cam, &base, &|_| {}, &AtomicBool::new(false));
    let cell = [37, 21, 45, 40];
    let part = render(&rs, &cam, &RenderSettings { region: Some(cell), ..base }, &|_| {}, &AtomicBool::new(false));
    assert!(!part.stats.cancelled && part.stats.pixels_done == 45 * 40);
    let (a, b) = (full.film.to_image(), part.film.to_image());
    for y in 0..90 {
        for x in 0..120 {
            let inside = (37..82).contains(&x) && (21..61).contains(&y);
            if inside {
                assert_eq!(a.get(x, y), b.get(x, y), "pixel {x},{y}");
            } else {
                assert_eq!(b.get(x, y), Vec3::ZERO);
            }
        }
    }
}
