//! The thin lens: bokeh takes the aperture's shape and size; partial renders equal the same
//! pixels of a full render.
use pathtracer_math::testing::chi2::{Chi2, Rect, pearson};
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

#[test]
fn a_zero_radius_lens_is_the_pinhole_exactly() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/cornell.dae");
    let loaded = pathtracer_scene::load(&path).unwrap();
    let desc = loaded.camera;
    let rs = RenderScene::new(loaded, &Default::default());
    let pin = Camera::cs184(desc.as_ref(), rs.camera_bounds(), 60, 45);
    let mut lens0 = pin.clone();
    lens0.lens = ThinLens { radius: 0.0, focal_distance: 3.0, aperture: Aperture::Polygon { sides: 5, rotation: 0.2 } };
    let s = RenderSettings { spp: 4, max_depth: 3, seed: 3, ..Default::default() };
    let a = render(&rs, &pin, &s, &|_| {}, &AtomicBool::new(false)).film.to_image();
    let b = render(&rs, &lens0, &s, &|_| {}, &AtomicBool::new(false)).film.to_image();
    assert_eq!(a, b);
}

/// Whether `p` lies in the unit-size aperture.
fn inside(shape: &Aperture, p: Vec2) -> bool {
    match *shape {
        Aperture::Circle => p.length() <= 1.0,
        Aperture::Square => p.abs().max_element() <= 1.0,
        Aperture::Polygon { sides, rotation } => (0..sides).all(|i| {
            let a0 = rotation + std::f32::consts::TAU * i as f32 / sides as f32;
            let a1 = rotation + std::f32::consts::TAU * (i + 1) as f32 / sides as f32;
            let (v0, v1) = (Vec2::new(a0.cos(), a0.sin()), Vec2::new(a1.cos(), a1.sin()));
            (v1 - v0).perp_dot(p - v0) >= 0.0
        }),
    }
}

#[test]
fn aperture_samples_are_uniform_over_the_shape_chi_square() {
    let grid = 10usize;
    for shape in [
        Aperture::Circle,
        Aperture::Square,
        Aperture::Polygon { sides: 6, rotation: 0.0 },
        Aperture::Polygon { sides: 5, rotation: 0.4 },
    ] {
        // Cells of [-1,1]², x-major as the harness counts them. Expected share of each: the
        // fraction of the shape's area in it (by 40×40 sub-samples per cell; the density is an
        // indicator, which Simpson's rule would integrate poorly at the edges).
        let chi = Chi2 {
            domain: Rect { min: Vec2::splat(-1.0), max: Vec2::ONE },
            res: [grid, grid],
            samples: 100_000,
            sub: 8,
            min_expected: 5.0,
        };
        let sub = 40;
        let mut area = vec![0.0f64; grid * grid];
        for (c, a) in area.iter_mut().enumerate() {
            let (cx, cy) = (c / grid, c % grid);
            let mut k = 0;
            for j in 0..sub * sub {
                let p = Vec2::new(
                    -1.0 + 2.0 * (cx as f32 + ((j % sub) as f32 + 0.5) / sub as f32) / grid as f32,
                    -1.0 + 2.0 * (cy as f32 + ((j / sub) as f32 + 0.5) / sub as f32) / grid as f32,
                );
                k += usize::from(inside(&shape, p));
            }
            *a = k as f64 / (sub * sub) as f64;
        }
        let total: f64 = area.iter().sum();
        let expected: Vec<f64> = area.iter().map(|a| a / total * chi.samples as f64).collect();
        let mut s = IndependentSampler::new(17);
        let mut i = 0;
        let (observed, outside) = chi.histogram(|| {
            s.start_pixel_sample(i, 0);
            i += 1;
            let p = shape.sample(s.get_2d());
            assert!(inside(&shape, p * (1.0 - 1e-5)), "{shape:?}: {p} outside");
            Some(p)
        });
        let out = pearson(&observed, &expected, chi.min_expected);
        // The sub-sampled cell areas are accurate to ~1e-3, far below the statistical error.
        assert!(outside == 0 && out.p_value >= 0.01, "{shape:?}: {out:?}");
    }
}
