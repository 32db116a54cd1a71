//! Photographic post-processing of a finished linear-RGB [`Image`] (CS184 Project 3-1,
//! Part 7 "art": radial blur, bloom, vignette; plus exposure and tone mapping).
//!
//! [`apply`] runs, in this fixed order, each step only if enabled:
//!
//! 1. **Exposure** — every channel × `2^exposure_ev` (photographic stops; +1 EV doubles).
//! 2. **Radial blur** ([`PostSettings::radial_blur`]) — see below.
//! 3. **Bloom** ([`Bloom`]) — bright-pass, Gaussian blur, added back.
//! 4. **Vignette** ([`Vignette`]) — elliptical darkening towards the corners.
//! 5. **Tone mapping** ([`Tonemap`]) — per-channel curve into [0, 1].
//!
//! Everything before tone mapping is linear in radiance, so it happens in scene-referred
//! units (a bloom threshold of 1 means "brighter than display white after exposure").
//! Denoising ([`denoise`](fn@crate::denoise)) belongs *before* [`apply`]: it wants the raw
//! radiance that its auxiliary buffers describe.
//!
//! Luminance everywhere is Rec.709/sRGB `Y = 0.2126 R + 0.7152 G + 0.0722 B`.
//!
//! # Radial blur
//! A blur whose radius grows linearly from 0 at the image centre to `STRENGTH` pixels at the
//! corners: at a pixel whose centre lies a fraction `ρ = |p − c| / |corner − c|` of the way
//! to the corners (`c` the image centre, `ρ ∈ [0, 1]`), the kernel's standard deviation is
//! `σ(ρ) = STRENGTH · ρ` pixels. This is the CS184 write-up's effect — a sharp centre and
//! speckle hidden toward the edges — rather than a zoom (motion) blur along the radius.
//!
//! A spatially varying Gaussian is not separable, so each pixel would cost O(σ²). Instead the
//! kernel is two passes of a box of half-width `k` read from a summed-area table (Crow 1984):
//! O(1) per pixel for any radius. Two boxes of width `2k + 1` form a tent of variance
//! `2k(k + 1)/3`, so `k = (√(1 + 6σ²) − 1)/2` matches the requested σ. A fractional `k` is
//! the linear blend of the boxes of half-widths `⌊k⌋` and `⌊k⌋ + 1`, so the blur fades in
//! continuously from the untouched centre (`k = 0` is the pixel itself) with no visible
//! rings. Boxes are clipped at the border and normalised by their area, so a constant image
//! stays constant (energy-preserving in that sense). Sums are kept in `f64`.
//!
//! # Bloom
//! `THRESHOLD,STRENGTH,RADIUS` (see [`Bloom`]). The bright pass keeps, of each pixel `c` with
//! luminance `Y > THRESHOLD`, the part above the threshold with the pixel's hue:
//! `b = c · (Y − THRESHOLD)/Y` (0 where `Y ≤ THRESHOLD`; continuous at the threshold, so no
//! separate soft knee is needed). `b` is blurred with a separable Gaussian of standard
//! deviation `RADIUS` **pixels** (taps to 3σ, normalised at the borders) and
//! `STRENGTH · blur(b)` is added to the image (the original is kept, as in a camera's
//! veiling glare). Away from the borders the added energy is exactly `STRENGTH · Σ b`.
//! Cost is O(RADIUS) per pixel; [`parse_bloom`] caps RADIUS at [`MAX_BLOOM_RADIUS`].
//!
//! # Vignette
//! `STRENGTH[,ROUNDNESS]` (see [`Vignette`]). In pixel coordinates about the image centre
//! (pixel centres at `x + ½`), the falloff is measured by an elliptical radius
//! `r = √((dx/a)² + (dy/b)²)`, normalised so that `r = 0` at the centre and `r = 1` at the
//! corners. The semi-axes interpolate between the image's own ellipse (`ROUNDNESS = 0`:
//! `a ∝ width`, `b ∝ height`, the ellipse inscribed in the frame's aspect, so mid-edges are
//! at `r = 1/√2` on all four sides) and a circle (`ROUNDNESS = 1`: `a = b`, the falloff of a
//! real lens, mid-edges of the long sides being darker than those of the short sides):
//! `a = lerp(w, d, ROUNDNESS)`, `b = lerp(h, d, ROUNDNESS)` with `d` the diagonal. Each
//! pixel is multiplied by `1 − STRENGTH · s(r²)` where `s(t) = t²(3 − 2t)` is smoothstep:
//! flat at the centre (the centre pixel of an odd-sized image is untouched), monotonic, and
//! reaching `1 − STRENGTH` exactly at the corners — strength 0 is no vignette, 1 black
//! corners. Defaults: ROUNDNESS = [`Vignette::DEFAULT_ROUNDNESS`] (1, a lens).
use std::str::FromStr;

use glam::Vec3;
use rayon::prelude::*;

use crate::Image;
use crate::blur::{Sat, gaussian_blur_in_place};
use crate::tonemap::Tonemap;

/// Rec.709 luminance of a linear RGB value (the one definition, in `pathtracer-math`).
pub use pathtracer_math::luminance;

/// The largest bloom radius (Gaussian σ in pixels) [`parse_bloom`] accepts: the blur costs
/// `2 · (6σ + 1)` taps per pixel.
pub const MAX_BLOOM_RADIUS: f32 = 256.0;

/// The largest radial-blur strength (corner σ in pixels) [`parse_radial_blur`] accepts; the
/// blur itself is O(1) per pixel at any strength.
pub const MAX_RADIAL_BLUR: f32 = 10_000.0;

/// The post-processing pipeline; [`Default`] does nothing (0 EV, no effects, [`Tonemap::Clamp`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PostSettings {
    /// Exposure in stops: pixels are multiplied by `2^exposure_ev`. Default 0.
    pub exposure_ev: f32,
    /// Radial blur STRENGTH: the blur's σ in pixels at the image corners (0 at the centre,
    /// linear in between). `None` (default) or `Some(0)` is off.
    pub radial_blur: Option<f32>,
    /// Bloom, off by default.
    pub bloom: Option<Bloom>,
    /// Vignette, off by default.
    pub vignette: Option<Vignette>,
    /// The tone curve, [`Tonemap::Clamp`] (identity) by default.
    pub tonemap: Tonemap,
}

impl PostSettings {
    /// Whether [`apply`] would return the image unchanged.
    #[must_use]
    pub fn is_identity(&self) -> bool {
        self.exposure_ev == 0.0
            && self.radial_blur.is_none_or(|s| s <= 0.0)
            && self.bloom.is_none_or(|b| b.strength <= 0.0)
            && self.vignette.is_none_or(|v| v.strength <= 0.0)
            && self.tonemap == Tonemap::Clamp
    }
}

/// Bloom: `--bloom THRESHOLD,STRENGTH,RADIUS` (see the [module docs](self)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bloom {
    /// Luminance (after exposure) above which light blooms, ≥ 0; 1 = display white.
    pub threshold: f32,
    /// Multiplier of the blurred bright pass added to the image, ≥ 0 (0.1–1 is typical).
    pub strength: f32,
    /// Standard deviation σ of the Gaussian, in pixels of the output image (> 0).
    pub radius: f32,
}

impl FromStr for Bloom {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        parse_bloom(s)
    }
}

/// Vignette: `--vignette STRENGTH[,ROUNDNESS]` (see the [module docs](self)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Vignette {
    /// 0 = none … 1 = black corners.
    pub strength: f32,
    /// 0 = the image's own ellipse (follows its aspect) … 1 = a circle.
    pub roundness: f32,
}

impl Vignette {
    /// The roundness when `--vignette` gives none: a circle, like a lens.
    pub const DEFAULT_ROUNDNESS: f32 = 1.0;
}

impl FromStr for Vignette {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        parse_vignette(s)
    }
}

/// Splits a comma-separated list of `min..=max` numbers for `flag`, whose syntax is `syntax`.
fn parse_numbers(s: &str, flag: &str, syntax: &str, min: usize, max: usize) -> Result<Vec<f32>, String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() < min || parts.len() > max {
        let want = if min == max { format!("{min}") } else { format!("{min} or {max}") };
        return Err(format!("{flag}: expected {syntax} ({want} comma-separated numbers), got '{s}'"));
    }
    parts
        .iter()
        .map(|p| match p.parse::<f32>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(format!("{flag}: '{p}' is not a finite number (expected {syntax}, got '{s}')")),
        })
        .collect()
}

fn check_range(flag: &str, what: &str, v: f32, lo: f32, hi: f32, lo_open: bool) -> Result<f32, String> {
    let ok = if lo_open { v > lo } else { v >= lo } && v <= hi;
    if ok {
        Ok(v)
    } else {
        let bound = match (lo_open, hi.is_finite()) {
            (false, true) => format!("in [{lo}, {hi}]"),
            (true, true) => format!("in ({lo}, {hi}]"),
            (false, false) => format!("≥ {lo}"),
            (true, false) => format!("> {lo}"),
        };
        Err(format!("{flag}: {what} must be {bound}, got {v}"))
    }
}

/// Parses `--bloom THRESHOLD,STRENGTH,RADIUS`: threshold ≥ 0 (luminance), strength ≥ 0,
/// radius in (0, [`MAX_BLOOM_RADIUS`]] pixels (the Gaussian's σ).
///
/// # Errors
/// A message naming the flag, the expected syntax and the offending value.
pub fn parse_bloom(s: &str) -> Result<Bloom, String> {
    const FLAG: &str = "--bloom";
    let v = parse_numbers(s, FLAG, "THRESHOLD,STRENGTH,RADIUS, e.g. 1,0.5,8", 3, 3)?;
    Ok(Bloom {
        threshold: check_range(FLAG, "THRESHOLD", v[0], 0.0, f32::INFINITY, false)?,
        strength: check_range(FLAG, "STRENGTH", v[1], 0.0, f32::INFINITY, false)?,
        radius: check_range(FLAG, "RADIUS (pixels)", v[2], 0.0, MAX_BLOOM_RADIUS, true)?,
    })
}

/// Parses `--vignette STRENGTH[,ROUNDNESS]`, both in [0, 1]; ROUNDNESS defaults to
/// [`Vignette::DEFAULT_ROUNDNESS`].
///
/// # Errors
/// A message naming the flag, the expected syntax and the offending value.
pub fn parse_vignette(s: &str) -> Result<Vignette, String> {
    const FLAG: &str = "--vignette";
    let v = parse_numbers(s, FLAG, "STRENGTH[,ROUNDNESS], e.g. 0.5 or 0.5,0", 1, 2)?;
    Ok(Vignette {
        strength: check_range(FLAG, "STRENGTH", v[0], 0.0, 1.0, false)?,
        roundness: match v.get(1) {
            Some(&r) => check_range(FLAG, "ROUNDNESS", r, 0.0, 1.0, false)?,
            None => Vignette::DEFAULT_ROUNDNESS,
        },
    })
}

/// Parses `--radial-blur STRENGTH`: the blur's σ at the corners in pixels, in
/// [0, [`MAX_RADIAL_BLUR`]] (0 = off).
///
/// # Errors
/// A message naming the flag and the offending value.
pub fn parse_radial_blur(s: &str) -> Result<f32, String> {
    const FLAG: &str = "--radial-blur";
    let v = parse_numbers(s, FLAG, "STRENGTH (corner blur radius in pixels), e.g. 4", 1, 1)?;
    check_range(FLAG, "STRENGTH", v[0], 0.0, MAX_RADIAL_BLUR, false)
}

/// Runs the pipeline of the [module docs](self) on a copy of `image`.
#[must_use]
pub fn apply(image: &Image, s: &PostSettings) -> Image {
    let (w, h) = (image.width as usize, image.height as usize);
    let mut px = image.pixels.clone();
    if s.exposure_ev != 0.0 {
        let k = s.exposure_ev.exp2();
        px.par_iter_mut().for_each(|p| *p *= k);
    }
    if let Some(strength) = s.radial_blur.filter(|&v| v > 0.0) {
        px = radial_blur(&px, w, h, strength);
    }
    if let Some(b) = s.bloom.filter(|b| b.strength > 0.0) {
        bloom(&mut px, w, h, &b);
    }
    if let Some(v) = s.vignette.filter(|v| v.strength > 0.0) {
        vignette(&mut px, w, h, &v);
    }
    if s.tonemap != Tonemap::Clamp {
        let t = s.tonemap;
        px.par_iter_mut().for_each(|p| *p = t.map(*p));
    }
    Image { width: image.width, height: image.height, pixels: px }
}

/// `ρ` of the module docs for pixel (x, y): 0 at the centre, 1 at the corners.
#[inline]
fn rho(x: usize, y: usize, w: usize, h: usize) -> f32 {
    let (cx, cy) = (w as f32 * 0.5, h as f32 * 0.5);
    let (dx, dy) = (x as f32 + 0.5 - cx, y as f32 + 0.5 - cy);
    ((dx * dx + dy * dy) / (cx * cx + cy * cy)).sqrt()
}

/// One pass of the variable box blur of the module docs, half-width `k(x, y)` (fractional).
fn variable_box_pass(
    src: &[Vec3],
    w: usize,
    h: usize,
    half_width: &(impl Fn(usize, usize) -> f32 + Sync),
) -> Vec<Vec3> {
    let sat = Sat::new(src, w, h);
    let mut out = vec![Vec3::ZERO; w * h];
    out.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        for (x, o) in row.iter_mut().enumerate() {
            let k = half_width(x, y);
            let k0 = k.floor();
            let t = f64::from(k - k0);
            let k0 = k0 as usize;
            let lo = if k0 == 0 { src[y * w + x].as_dvec3() } else { sat.box_mean(x, y, k0) };
            *o = if t > 0.0 { lo.lerp(sat.box_mean(x, y, k0 + 1), t).as_vec3() } else { lo.as_vec3() };
        }
    });
    out
}

/// The radial blur of the module docs: σ = `strength · ρ` pixels.
fn radial_blur(src: &[Vec3], w: usize, h: usize, strength: f32) -> Vec<Vec3> {
    if w == 0 || h == 0 {
        return src.to_vec();
    }
    let cap = w.max(h) as f32;
    let half_width = |x: usize, y: usize| {
        let sigma = strength * rho(x, y, w, h);
        (((1.0 + 6.0 * sigma * sigma).sqrt() - 1.0) * 0.5).min(cap)
    };
    let once = variable_box_pass(src, w, h, &half_width);
    variable_box_pass(&once, w, h, &half_width)
}

/// The bright pass of the module docs: the part of `c` above `threshold` in luminance.
#[inline]
fn bright_pass(c: Vec3, threshold: f32) -> Vec3 {
    let y = luminance(c);
    if y > threshold && y.is_finite() { c * ((y - threshold) / y) } else { Vec3::ZERO }
}

fn bloom(px: &mut [Vec3], w: usize, h: usize, b: &Bloom) {
    let mut bright: Vec<Vec3> = px.par_iter().map(|&c| bright_pass(c, b.threshold)).collect();
    gaussian_blur_in_place(&mut bright, w, h, b.radius);
    px.par_iter_mut().zip(&bright).for_each(|(p, &g)| *p += b.strength * g);
}

fn vignette(px: &mut [Vec3], w: usize, h: usize, v: &Vignette) {
    if w == 0 || h == 0 {
        return;
    }
    let (wf, hf) = (w as f32, h as f32);
    let d = wf.hypot(hf);
    let round = v.roundness.clamp(0.0, 1.0);
    let a = wf + (d - wf) * round;
    let b = hf + (d - hf) * round;
    // r² at a corner, so that corners sit at r = 1.
    let corner2 = (wf / a).powi(2) + (hf / b).powi(2);
    let (inv_a2, inv_b2) = (4.0 / (a * a * corner2), 4.0 / (b * b * corner2));
    let strength = v.strength.clamp(0.0, 1.0);
    px.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        let dy = y as f32 + 0.5 - hf * 0.5;
        for (x, p) in row.iter_mut().enumerate() {
            let dx = x as f32 + 0.5 - wf * 0.5;
            let t = (dx * dx * inv_a2 + dy * dy * inv_b2).min(1.0); // r²
            let s = t * t * (3.0 - 2.0 * t);
            *p *= 1.0 - strength * s;
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(w: u32, h: u32, f: impl Fn(u32, u32) -> Vec3) -> Image {
        Image {
            width: w,
            height: h,
            pixels: (0..h).flat_map(|y| (0..w).map(move |x| (x, y))).map(|(x, y)| f(x, y)).collect(),
        }
    }

    fn only(f: impl FnOnce(&mut PostSettings)) -> PostSettings {
        let mut s = PostSettings::default();
        f(&mut s);
        s
    }

    /// A deterministic hash in [0, 1).
    fn noise(x: u32, y: u32, c: u32) -> f32 {
        let mut h = x.wrapping_mul(0x9E37_79B9) ^ y.wrapping_mul(0x85EB_CA6B) ^ c.wrapping_mul(0xC2B2_AE35);
        h ^= h >> 16;
        h = h.wrapping_mul(0x7FEB_352D);
        h ^= h >> 15;
        h = h.wrapping_mul(0x846C_A68B);
        h ^= h >> 16;
        (h >> 8) as f32 / (1u32 << 24) as f32
    }

    #[test]
    fn default_settings_change_nothing() {
        let img = image(9, 4, |x, y| Vec3::new(x as f32, y as f32 * 3.0, 0.25));
        assert!(PostSettings::default().is_identity());
        assert_eq!(apply(&img, &PostSettings::default()), img);
    }

    #[test]
    fn exposure_doubles_per_stop() {
        let img = image(5, 3, |x, y| Vec3::new(x as f32 * 0.1, y as f32, 2.0));
        let up = apply(&img, &only(|s| s.exposure_ev = 1.0));
        let down = apply(&img, &only(|s| s.exposure_ev = -2.0));
        for i in 0..img.pixels.len() {
            assert_eq!(up.pixels[i], img.pixels[i] * 2.0);
            assert_eq!(down.pixels[i], img.pixels[i] * 0.25);
        }
    }

    #[test]
    fn radial_blur_keeps_a_constant_image_constant() {
        let c = Vec3::new(0.2, 3.0, 40.0);
        for (w, h) in [(40, 24), (7, 31), (1, 1)] {
            let img = image(w, h, |_, _| c);
            for strength in [0.7, 5.0, 100.0] {
                let out = apply(&img, &only(|s| s.radial_blur = Some(strength)));
                for p in &out.pixels {
                    assert!((*p - c).abs().max_element() < 1e-5 * 40.0, "{w}×{h} strength {strength}: {p}");
                }
            }
        }
    }

    #[test]
    fn radial_blur_is_sharp_at_the_centre_and_blurs_the_corners() {
        let img = image(41, 41, |x, y| Vec3::splat(noise(x, y, 0)));
        let out = apply(&img, &only(|s| s.radial_blur = Some(6.0)));
        assert_eq!(out.get(20, 20), img.get(20, 20), "σ = 0 at the centre");
        // Local contrast (difference to the right neighbour) drops far more in the corners.
        let contrast = |im: &Image, x0: u32, y0: u32| -> f32 {
            let mut s = 0.0;
            for y in y0..y0 + 4 {
                for x in x0..x0 + 4 {
                    s += (im.get(x + 1, y).x - im.get(x, y).x).abs();
                }
            }
            s
        };
        let (centre_before, centre_after) = (contrast(&img, 18, 18), contrast(&out, 18, 18));
        let (corner_before, corner_after) = (contrast(&img, 1, 1), contrast(&out, 1, 1));
        assert!(centre_after > 0.5 * centre_before, "{centre_after} vs {centre_before}");
        assert!(corner_after < 0.2 * corner_before, "{corner_after} vs {corner_before}");
        // The mean is roughly kept (normalised, symmetric kernels).
        let mean = |im: &Image| im.pixels.iter().map(|p| p.x).sum::<f32>() / im.pixels.len() as f32;
        assert!((mean(&out) - mean(&img)).abs() < 0.02);
    }

    #[test]
    fn bloom_adds_nothing_below_the_threshold() {
        let img = image(20, 12, |x, y| Vec3::new(noise(x, y, 0), noise(x, y, 1), noise(x, y, 2)) * 0.99);
        let out = apply(&img, &only(|s| s.bloom = Some(Bloom { threshold: 1.0, strength: 2.0, radius: 3.0 })));
        assert_eq!(out, img);
    }

    #[test]
    fn bloom_spreads_a_bright_pixel_symmetrically_with_the_excess_energy() {
        let hot = Vec3::new(8.0, 4.0, 2.0);
        let (threshold, strength) = (1.5, 0.3);
        let img = image(41, 41, |x, y| {
            if (x, y) == (20, 20) {
                hot
            } else {
                Vec3::splat(0.5) // below threshold: untouched
            }
        });
        let out = apply(&img, &only(|s| s.bloom = Some(Bloom { threshold, strength, radius: 2.5 })));
        let added: Vec<Vec3> = out.pixels.iter().zip(&img.pixels).map(|(o, i)| *o - *i).collect();
        let at = |x: u32, y: u32| added[(y * 41 + x) as usize];
        let y = luminance(hot);
        let excess = hot * (y - threshold) / y;
        let total: Vec3 = added.iter().sum();
        assert!((total - strength * excess).abs().max_element() < 1e-4, "{total} vs {}", strength * excess);
        for d in 1..=8 {
            // 3σ = 7.5: taps reach 8 px.
            let v = at(20 + d, 20);
            assert!(v.x > 0.0, "spreads to {d} px");
            for (x, y) in [(20 - d, 20), (20, 20 + d), (20, 20 - d)] {
                assert!((at(x, y) - v).abs().max_element() < 1e-6, "symmetric at {d}");
            }
            assert!((at(20 + d, 20 + d) - at(20 - d, 20 - d)).abs().max_element() < 1e-6);
        }
        // Hue is kept: the added light has the colour of the source.
        let c = at(21, 20);
        assert!((c / c.x - hot / hot.x).abs().max_element() < 1e-5);
    }

    #[test]
    fn vignette_keeps_the_centre_and_darkens_towards_the_corners() {
        let (w, h) = (61u32, 33u32);
        let img = image(w, h, |_, _| Vec3::ONE);
        for roundness in [0.0, 0.5, 1.0] {
            let out = apply(&img, &only(|s| s.vignette = Some(Vignette { strength: 0.8, roundness })));
            let g = |x: u32, y: u32| out.get(x, y).x;
            assert_eq!(g(30, 16), 1.0, "centre untouched");
            // Monotonic along the diagonal and along both axes, from the centre out.
            for k in 1..=16 {
                let x = 30 + (k * 30) / 16;
                let xp = 30 + ((k - 1) * 30) / 16;
                assert!(g(x, 16 + k) <= g(xp, 16 + k - 1), "diagonal {k}");
                assert!(g(30 + k, 16) <= g(30 + k - 1, 16));
                assert!(g(30, 16 + k) <= g(30, 16 + k - 1));
            }
            // Corners are the darkest, about 1 − strength; four-fold symmetric.
            let corner = g(0, 0);
            assert!((corner - 0.2).abs() < 0.05, "roundness {roundness}: corner {corner}");
            for y in 0..h {
                for x in 0..w {
                    let v = g(x, y);
                    assert!(v >= corner - 1e-6);
                    assert!((v - g(w - 1 - x, y)).abs() < 1e-6 && (v - g(x, h - 1 - y)).abs() < 1e-6);
                }
            }
            // Roundness 0 follows the frame: mid-edges of all four sides are equally dark.
            if roundness == 0.0 {
                assert!((g(0, 16) - g(30, 0)).abs() < 0.03, "{} vs {}", g(0, 16), g(30, 0));
            }
            if roundness == 1.0 {
                assert!(g(0, 16) < g(30, 0) - 0.2, "a circle darkens the far (left/right) edges more");
            }
        }
        let full = apply(&img, &only(|s| s.vignette = Some(Vignette { strength: 1.0, roundness: 1.0 })));
        let tiny = apply(
            &image(2, 2, |_, _| Vec3::ONE),
            &only(|s| s.vignette = Some(Vignette { strength: 1.0, roundness: 0.3 })),
        );
        assert!(full.get(0, 0).x < 0.02, "strength 1: black corners");
        assert!(tiny.pixels.iter().all(|p| p.x > 0.0 && p.x < 1.0));
    }

    #[test]
    fn the_pipeline_runs_in_order_and_tone_maps_last() {
        let img = image(15, 9, |x, y| Vec3::splat(noise(x, y, 0) * 4.0));
        let s = PostSettings {
            exposure_ev: 1.0,
            radial_blur: Some(2.0),
            bloom: Some(Bloom { threshold: 1.0, strength: 0.5, radius: 1.5 }),
            vignette: Some(Vignette { strength: 0.5, roundness: 1.0 }),
            tonemap: Tonemap::Aces,
        };
        let out = apply(&img, &s);
        assert!(out.pixels.iter().all(|p| p.min_element() >= 0.0 && p.max_element() <= 1.0));
        let linear = apply(&img, &PostSettings { tonemap: Tonemap::Clamp, ..s });
        for (o, l) in out.pixels.iter().zip(&linear.pixels) {
            assert_eq!(*o, Tonemap::Aces.map(*l));
        }
    }

    #[test]
    fn parsers_accept_good_strings() {
        assert_eq!(parse_bloom("1,0.5,8"), Ok(Bloom { threshold: 1.0, strength: 0.5, radius: 8.0 }));
        assert_eq!(" 0.8 , 2 , 1.5 ".parse::<Bloom>(), Ok(Bloom { threshold: 0.8, strength: 2.0, radius: 1.5 }));
        assert_eq!(parse_vignette("0.5"), Ok(Vignette { strength: 0.5, roundness: 1.0 }));
        assert_eq!("1,0".parse::<Vignette>(), Ok(Vignette { strength: 1.0, roundness: 0.0 }));
        assert_eq!(parse_radial_blur("4"), Ok(4.0));
        assert_eq!(parse_radial_blur("0"), Ok(0.0));
    }

    #[test]
    fn parsers_reject_bad_strings_with_messages() {
        let cases: [(Result<(), String>, &[&str]); 12] = [
            (parse_bloom("1,0.5").map(drop), &["--bloom", "THRESHOLD,STRENGTH,RADIUS", "'1,0.5'"]),
            (parse_bloom("1,0.5,8,2").map(drop), &["--bloom", "3 comma-separated"]),
            (parse_bloom("1,x,8").map(drop), &["--bloom", "'x' is not a finite number"]),
            (parse_bloom("1,0.5,0").map(drop), &["RADIUS (pixels) must be in (0, 256]", "got 0"]),
            (parse_bloom("-1,0.5,3").map(drop), &["THRESHOLD must be ≥ 0"]),
            (parse_bloom("1,inf,3").map(drop), &["'inf' is not a finite number"]),
            (parse_bloom("1,NaN,3").map(drop), &["'NaN' is not a finite number"]),
            (parse_vignette("").map(drop), &["--vignette", "'' is not a finite number"]),
            (parse_vignette("1.5").map(drop), &["--vignette: STRENGTH must be in [0, 1], got 1.5"]),
            (parse_vignette("0.5,2").map(drop), &["ROUNDNESS must be in [0, 1]"]),
            (parse_vignette("0.5,0,1").map(drop), &["STRENGTH[,ROUNDNESS]", "1 or 2"]),
            (parse_radial_blur("-3").map(drop), &["--radial-blur: STRENGTH must be in [0, 10000], got -3"]),
        ];
        for (result, wants) in cases {
            let e = result.unwrap_err();
            for want in wants {
                assert!(e.contains(want), "{e:?} should contain {want:?}");
            }
        }
        assert!(parse_radial_blur("four").unwrap_err().contains("'four' is not a finite number"));
    }
}
