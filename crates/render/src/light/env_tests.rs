//! Environment-light sampling against the lookup: χ² of `sample_li` against `pdf_li` and
//! against the density ∝ the luminance `le_escaped` returns, that density checked pointwise,
//! never zero where the radiance is not, and the variance of an irradiance estimate under a
//! small bright source.
use super::{EnvSampling, EnvironmentLight, Light};
use pathtracer_math::testing::chi2::{Chi2, sidak_level};
use pathtracer_math::{Pcg32, Vec2, Vec3, luminance};
use pathtracer_scene::envmap::EnvironmentMap;
use std::f32::consts::PI;
use std::sync::Arc;

/// A map of `w × h` texels of `background` with a 2×2-texel spot of `spot` at texel (x, y).
fn spot_map(w: u32, h: u32, background: Vec3, spot: f32, (x, y): (u32, u32)) -> EnvironmentMap {
    let mut t = vec![background; (w * h) as usize];
    for dy in 0..2 {
        for dx in 0..2 {
            t[((y + dy) * w + x + dx) as usize] = Vec3::splat(spot);
        }
    }
    EnvironmentMap::new(w, h, t)
}

fn env_light(map: EnvironmentMap) -> Light {
    Light::Environment(Arc::new(EnvironmentLight::new(map, EnvSampling::Importance, 1.0)))
}

fn pdf_li(light: &Light, wi: Vec3) -> f32 {
    light.pdf_li(Vec3::ZERO, Vec3::ZERO, wi, Vec3::ZERO, Vec3::ZERO)
}

/// ∫ luminance(lookup) dω over the sphere: midpoint rule on `q × q` points per texel.
fn radiance_integral(map: &EnvironmentMap, q: u32) -> f64 {
    let (w, h) = (map.width * q, map.height * q);
    let mut sum = 0.0f64;
    for y in 0..h {
        let v = (y as f32 + 0.5) / h as f32;
        let d_omega = 2.0 * PI * PI * (v * PI).sin() / (w * h) as f32;
        for x in 0..w {
            let d = EnvironmentMap::uv_to_direction(Vec2::new((x as f32 + 0.5) / w as f32, v));
            sum += f64::from(luminance(map.lookup(d)) * d_omega);
        }
    }
    sum
}

/// 64 × 32 texels of 0.02 with a 2×2 spot of 500 (97 % of the power) at u ≈ 0.64, v ≈ 0.34,
/// away from the poles of the χ² grid (±Z).
fn small_bright_spot() -> EnvironmentMap {
    spot_map(64, 32, Vec3::splat(0.02), 500.0, (40, 10))
}

const CHI2_TESTS: usize = 2;

fn chi2() -> Chi2 {
    Chi2 { res: [60, 120], samples: 200_000, ..Default::default() }
}

#[test]
fn chi_square_sample_li_against_pdf_li_under_a_small_bright_spot() {
    let light = env_light(small_bright_spot());
    let mut rng = Pcg32::new(3, 17);
    let chi = chi2();
    let out = chi.run(
        || light.sample_li(Vec3::ZERO, Vec3::ZERO, Vec2::new(rng.next_f32(), rng.next_f32())).map(|s| s.wi),
        |w| f64::from(pdf_li(&light, w)),
    );
    assert!((out.integral - 1.0).abs() < 1e-3, "∫ pdf_li = {}", out.integral);
    assert!(out.passes(sidak_level(0.01, CHI2_TESTS), chi.samples), "{out:?}");
}

/// The density the sampler should have: luminance of the lookup / its integral. Fails for a
/// density that spreads the spot's samples over darker neighbours.
#[test]
fn chi_square_sample_li_against_the_looked_up_radiance_under_a_small_bright_spot() {
    let map = small_bright_spot();
    let z = radiance_integral(&map, 16);
    let light = env_light(map.clone());
    let mut rng = Pcg32::new(5, 23);
    let chi = chi2();
    let out = chi.run(
        || light.sample_li(Vec3::ZERO, Vec3::ZERO, Vec2::new(rng.next_f32(), rng.next_f32())).map(|s| s.wi),
        |w| f64::from(luminance(map.lookup(w))) / z,
    );
    assert!((out.integral - 1.0).abs() < 1e-3, "∫ L / Z = {}", out.integral);
    assert!(out.passes(sidak_level(0.01, CHI2_TESTS), chi.samples), "{out:?}");
}

#[test]
fn pdf_li_is_proportional_to_the_looked_up_luminance() {
    // A varied map with a spot: pdf_li · Z / L = 1 wherever L is not negligible.
    let (w, h) = (48u32, 24u32);
    let mut t: Vec<Vec3> =
        (0..w * h).map(|i| Vec3::new(0.1 + ((i * 37) % 11) as f32 / 5.0, 0.3, ((i * 7) % 5) as f32)).collect();
    t[(3 * w + 20) as usize] = Vec3::splat(300.0);
    t[(22 * w + 47) as usize] = Vec3::new(0.0, 0.0, 80.0); // next to the seam and the bottom pole
    let map = EnvironmentMap::new(w, h, t);
    let z = radiance_integral(&map, 16) as f32;
    let light = env_light(map.clone());
    let mut rng = Pcg32::new(9, 1);
    let mut worst = 0.0f32;
    for _ in 0..100_000 {
        let uv = Vec2::new(rng.next_f32(), 0.001 + 0.998 * rng.next_f32());
        let d = EnvironmentMap::uv_to_direction(uv);
        let l = luminance(map.lookup(d));
        worst = worst.max((pdf_li(&light, d) * z / l - 1.0).abs());
    }
    assert!(worst < 2e-3, "pdf_li · Z / L is off by {worst}");
}

#[test]
fn the_density_is_not_zero_where_radiance_is() {
    // Sparse texels, some with one channel only, on black: every direction that sees any of
    // them must be possible to sample.
    let (w, h) = (64u32, 32u32);
    let mut rng = Pcg32::new(2, 2);
    let t: Vec<Vec3> = (0..w * h)
        .map(|i| match (rng.next_f32() < 0.03, i % 3) {
            (false, _) => Vec3::ZERO,
            (true, 0) => Vec3::new(0.0, 0.0, 1e-3),
            (true, 1) => Vec3::new(7.0, 0.0, 0.0),
            (true, _) => Vec3::splat(1e4),
        })
        .collect();
    let map = EnvironmentMap::new(w, h, t);
    let light = env_light(map.clone());
    let mut seen = 0;
    for _ in 0..200_000 {
        let uv = Vec2::new(rng.next_f32(), rng.next_f32());
        let d = EnvironmentMap::uv_to_direction(uv);
        if map.lookup(d).max_element() > 0.0 {
            seen += 1;
            assert!(pdf_li(&light, d) > 0.0, "radiance {} at {uv} but pdf 0", map.lookup(d));
        }
    }
    assert!(seen > 10_000);
}

/// Under a map that is one bright 2×2-texel spot on black, light sampling estimates the
/// irradiance E = ∫ L cos⁺θ dω at an unoccluded upward-facing point with L cos θ / pdf. With a
/// pdf ∝ L that is (∫ L dω) cos θ: its relative variance is that of cos θ over the spot's
/// footprint (θ ≈ 58° ± 2°), about 3e-3. The bound is 0.02; spreading the spot's samples over a
/// 4×4-texel box of constant density gives about 1.8.
#[test]
fn irradiance_from_a_small_bright_spot_has_low_relative_variance() {
    let (w, h) = (256u32, 128u32);
    let map = spot_map(w, h, Vec3::ZERO, 1000.0, (100, 40));
    let light = env_light(map.clone());
    let mut rng = Pcg32::new(4, 4);
    let n = 20_000;
    let (mut s1, mut s2) = (0.0f64, 0.0f64);
    for _ in 0..n {
        let e = light
            .sample_li(Vec3::ZERO, Vec3::ZERO, Vec2::new(rng.next_f32(), rng.next_f32()))
            .map_or(0.0, |s| f64::from(luminance(s.li) * s.wi.y.max(0.0) / s.pdf));
        s1 += e;
        s2 += e * e;
    }
    let mean = s1 / f64::from(n);
    let var = (s2 / f64::from(n) - mean * mean).max(0.0);
    let rel_var = var / (mean * mean);
    // The exact irradiance of the bilinear map, by quadrature.
    let q = 8;
    let mut exact = 0.0f64;
    for y in 0..h * q {
        let v = (y as f32 + 0.5) / (h * q) as f32;
        let d_omega = 2.0 * PI * PI * (v * PI).sin() / (w * q * h * q) as f32;
        for x in 0..w * q {
            let d = EnvironmentMap::uv_to_direction(Vec2::new((x as f32 + 0.5) / (w * q) as f32, v));
            exact += f64::from(luminance(map.lookup(d)) * d.y.max(0.0) * d_omega);
        }
    }
    let se = (var / f64::from(n)).sqrt();
    assert!((mean - exact).abs() < 4.5 * se + 1e-4 * exact, "E = {mean} ± {se}, exact {exact}");
    assert!(rel_var < 0.02, "relative variance {rel_var}");
}
