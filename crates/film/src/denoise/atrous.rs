//! Edge-avoiding à-trous wavelet denoising guided by auxiliary buffers (AOVs), after
//! H. Dammertz, D. Sewtz, J. Hanika and H. P. A. Lensch, "Edge-Avoiding À-Trous Wavelet
//! Transform for fast Global Illumination Filtering", High Performance Graphics 2010.
//!
//! # Algorithm
//! 1. **Demodulation.** The noisy colour `c` is divided by the first-hit albedo `a` per
//!    channel, `l = c / (a + ε)`, so that the filter smooths the *illumination* and texture
//!    detail — which is carried by the (noise-free) albedo — survives; the result is multiplied
//!    back by `(a + ε)` at the end (an exact round trip where nothing was filtered).
//!    `ε` = [`DenoiseParams::albedo_epsilon`] keeps zero albedo (black surfaces, background)
//!    finite. Non-finite colours (NaN/∞ samples) are treated as black.
//! 2. **À-trous iterations** `i = 0 … N−1` (N = [`DenoiseParams::iterations`]; 2 by
//!    default, the paper uses 5 — see the defaults below): each is a 5×5 convolution with the B3-spline kernel `h = [1, 4, 6, 4, 1]/16`
//!    (outer product) whose taps are spread `2^i` pixels apart ("with holes"), so two
//!    iterations cover a 13×13 footprint and five a 125×125 one, with 25 taps each. Every tap `q` of pixel `p` is
//!    further weighted by edge-stopping functions
//!    `w(p, q) = exp(−‖l_p − l_q‖²/(μ² σ_c,i²) − ‖n_p − n_q‖²/σ_n² − δz²/σ_z² − ‖a_p − a_q‖²/σ_a²)`
//!    and the weighted sum divided by the sum of weights (taps outside the image are dropped).
//!    The output of iteration `i` is the input of iteration `i + 1`; as in the paper the final
//!    image is the last, coarsest level (the detail coefficients are not added back).
//!    * **Colour**: `l` is the current level's illumination. As in the paper, the colour sigma is
//!      halved each iteration, `σ_c,i = σ_c · 2^−i`, since each level has less noise. Unlike
//!      the paper, distances are measured relative to `μ`, the median luminance of the
//!      demodulated illumination (pixels with a positive, finite value; 1 if none), so one
//!      default works at any exposure or light power: `σ_c = 1` tolerates differences of the
//!      order of the typical illumination at the first level.
//!    * **Normal**: the paper's `‖Δn‖²` form. Zero normals (nothing hit) match each other and
//!      differ by `‖Δn‖ = 1` from any surface.
//!    * **Depth** (in place of the paper's world position): the relative difference
//!      `δz = |z_p − z_q| / max(z_p, z_q)`, scale-free; two infinite depths (both background)
//!      match, a finite and an infinite one never do (the tap gets weight 0). NaN depths are
//!      read as ∞.
//!    * **Albedo**: `‖Δa‖²`, so texture and material edges stop the filter even where
//!      normal and depth are continuous.
//!
//! The cost is `25 · N` taps (one `exp` each) per pixel; rows are processed in parallel
//! with rayon. Apply it to the raw radiance, before exposure and the other post effects.
//!
//! # Defaults ([`DenoiseParams::default`])
//! `iterations = 2`, `σ_c = 1` (relative to the median illumination), `σ_n = 0.3`
//! (about 17° between normals costs `e^−1`; a 90° crease `e^−22`), `σ_z = 0.1` (10 % depth
//! change costs `e^−1`), `σ_a = 0.1`, `ε = 10⁻³`.
//!
//! Two iterations, not the paper's five: wider footprints smooth away illumination gradients
//! (soft shadows, colour bleeding, the light falling off along a wall) that neither normal,
//! depth nor albedo mark, so the filter's bias grows with every level. On CBbunny at 16 spp
//! (`-l 1 -m 5 -r 480 360`, against the converged reference) five iterations gave relMSE
//! 1.66e-3 with an 8×8-block relMSE of 3.8e-4, twice the noisy input's 1.8e-4; two give 1.40e-3
//! and 1.5e-4 (CBspheres_lambertian: 1.39e-3 and 1.8e-4, input 2.5e-4), lower on both counts.
use glam::Vec3;
use rayon::prelude::*;

use super::Aovs;
use crate::Image;
use crate::post::luminance;

/// The filter's parameters (see the [module docs](self) for their meaning and defaults).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DenoiseParams {
    /// À-trous iterations; step `2^i` at iteration `i`. Default 2. 0 returns the input
    /// (with non-finite pixels zeroed).
    pub iterations: u32,
    /// Colour sigma at the first iteration, relative to the median illumination; halved each
    /// iteration. Default 1.
    pub sigma_color: f32,
    /// Normal sigma (on `‖Δn‖`). Default 0.3.
    pub sigma_normal: f32,
    /// Depth sigma (on the relative depth difference). Default 0.1.
    pub sigma_depth: f32,
    /// Albedo sigma (on `‖Δa‖`). Default 0.1.
    pub sigma_albedo: f32,
    /// ε added to the albedo for demodulation. Default 10⁻³.
    pub albedo_epsilon: f32,
}

impl Default for DenoiseParams {
    fn default() -> Self {
        Self {
            iterations: 2,
            sigma_color: 1.0,
            sigma_normal: 0.3,
            sigma_depth: 0.1,
            sigma_albedo: 0.1,
            albedo_epsilon: 1.0e-3,
        }
    }
}

/// The sanitised guide buffers of one pixel.
struct Guide {
    albedo: Vec3,
    normal: Vec3,
    /// Finite, or `+∞` (background, NaN).
    depth: f32,
}

/// The B3-spline taps `[1, 4, 6, 4, 1] / 16`.
const B3: [f32; 5] = [1.0 / 16.0, 4.0 / 16.0, 6.0 / 16.0, 4.0 / 16.0, 1.0 / 16.0];

/// `1/σ²`, with σ ≤ 0 or NaN meaning "disabled" (a very small σ is the way to make a guide
/// strict).
fn inv_sq(sigma: f32) -> f32 {
    if sigma > 0.0 { 1.0 / (sigma * sigma) } else { 0.0 }
}

/// The squared relative depth difference, or `None` where the tap must be rejected. Depths
/// have been sanitised: finite, or `+∞` for the background.
#[inline]
fn depth_term(zp: f32, zq: f32) -> Option<f32> {
    match (zp.is_finite(), zq.is_finite()) {
        (true, true) => {
            let m = zp.abs().max(zq.abs());
            Some(if m > 0.0 { ((zp - zq) / m).powi(2) } else { 0.0 })
        }
        (false, false) => Some(0.0), // background meets background
        _ => None,                   // surface vs background
    }
}

/// Denoises `image` with the edge-avoiding à-trous filter of the [module docs](self).
///
/// # Panics
/// If an AOV buffer's length differs from the image's pixel count.
#[must_use]
pub fn denoise(image: &Image, aovs: &Aovs, params: &DenoiseParams) -> Image {
    let (w, h) = (image.width as usize, image.height as usize);
    let n = w * h;
    assert_eq!(image.pixels.len(), n, "image has {} pixels, not {w}×{h}", image.pixels.len());
    for (name, len) in [("albedo", aovs.albedo.len()), ("normal", aovs.normal.len()), ("depth", aovs.depth.len())] {
        assert_eq!(len, n, "the {name} buffer has {len} entries for a {w}×{h} image");
    }
    let eps = params.albedo_epsilon.max(0.0);
    let modulation: Vec<Vec3> = aovs
        .albedo
        .iter()
        .map(|a| {
            let a = if a.is_finite() { a.max(Vec3::ZERO) } else { Vec3::ZERO };
            // ε = 0 with a zero albedo: do not demodulate that pixel at all.
            Vec3::select(a.cmpgt(Vec3::ZERO) | Vec3::splat(eps).cmpgt(Vec3::ZERO), a + eps, Vec3::ONE)
        })
        .collect();
    // The guides, packed per pixel so that a tap touches one place.
    let guide: Vec<Guide> = (0..n)
        .map(|i| {
            let (a, nn, z) = (aovs.albedo[i], aovs.normal[i], aovs.depth[i]);
            Guide {
                albedo: if a.is_finite() { a } else { Vec3::ZERO },
                normal: if nn.is_finite() { nn } else { Vec3::ZERO },
                depth: if z.is_finite() { z } else { f32::INFINITY },
            }
        })
        .collect();
    let mut cur: Vec<Vec3> =
        image.pixels.iter().zip(&modulation).map(|(c, m)| if c.is_finite() { *c / *m } else { Vec3::ZERO }).collect();

    // μ: the median positive luminance of the illumination.
    let mut lum: Vec<f32> = cur.iter().map(|&l| luminance(l)).filter(|y| *y > 0.0 && y.is_finite()).collect();
    let mu = if lum.is_empty() {
        1.0
    } else {
        let mid = lum.len() / 2;
        *lum.select_nth_unstable_by(mid, f32::total_cmp).1
    };

    let kn = inv_sq(params.sigma_normal);
    let kz = inv_sq(params.sigma_depth);
    let ka = inv_sq(params.sigma_albedo);
    let mut next = vec![Vec3::ZERO; n];
    for i in 0..params.iterations.min(31) {
        let step = 1usize << i;
        if step >= 2 * w.max(h) {
            break; // every tap but the centre falls outside the image
        }
        let kc = inv_sq(params.sigma_color * mu * 0.5f32.powi(i as i32));
        let src = &cur;
        next.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
            for (x, out) in row.iter_mut().enumerate() {
                let p = y * w + x;
                let (lp, gp) = (src[p], &guide[p]);
                let (mut sum, mut wsum) = (Vec3::ZERO, 0.0f32);
                for (j, hy) in B3.iter().enumerate() {
                    let yy = y as isize + (j as isize - 2) * step as isize;
                    if yy < 0 || yy >= h as isize {
                        continue;
                    }
                    for (k, hx) in B3.iter().enumerate() {
                        let xx = x as isize + (k as isize - 2) * step as isize;
                        if xx < 0 || xx >= w as isize {
                            continue;
                        }
                        let q = yy as usize * w + xx as usize;
                        let gq = &guide[q];
                        let Some(dz) = depth_term(gp.depth, gq.depth) else {
                            continue;
                        };
                        let e = kc * (lp - src[q]).length_squared()
                            + kn * (gp.normal - gq.normal).length_squared()
                            + ka * (gp.albedo - gq.albedo).length_squared()
                            + kz * dz;
                        if e > 30.0 {
                            continue; // weight < 1e-13: not worth an exp
                        }
                        let wt = hy * hx * (-e).exp();
                        sum += wt * src[q];
                        wsum += wt;
                    }
                }
                // The centre tap has weight 36/256 · e^0 > 0 unless e.g. lp is huge enough to
                // overflow; then keep the pixel.
                *out = if wsum > 0.0 && sum.is_finite() { sum / wsum } else { lp };
            }
        });
        std::mem::swap(&mut cur, &mut next);
    }

    let pixels = cur.iter().zip(&modulation).map(|(l, m)| *l * *m).collect();
    Image { width: image.width, height: image.height, pixels }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::denoise::test_noise as noise;

    fn flat_aovs(n: usize) -> Aovs {
        Aovs { albedo: vec![Vec3::splat(0.8); n], normal: vec![Vec3::Z; n], depth: vec![5.0; n] }
    }

    fn img(w: u32, h: u32, pixels: Vec<Vec3>) -> Image {
        Image { width: w, height: h, pixels }
    }

    fn mse(a: &[Vec3], b: &[Vec3]) -> f32 {
        a.iter().zip(b).map(|(x, y)| (*x - *y).length_squared()).sum::<f32>() / a.len() as f32
    }

    #[test]
    fn a_flat_noisy_image_gets_much_cleaner() {
        let (w, h) = (64u32, 48u32);
        let n = (w * h) as usize;
        let clean = Vec3::new(0.5, 0.4, 0.3);
        // Uniform noise of ±40 % per channel.
        let noisy: Vec<Vec3> =
            (0..n).map(|i| clean * (Vec3::new(noise(i, 0), noise(i, 1), noise(i, 2)) * 0.8 + 0.6)).collect();
        let truth = vec![clean; n];
        let before = mse(&noisy, &truth);
        let out = denoise(&img(w, h, noisy), &flat_aovs(n), &DenoiseParams::default());
        let after = mse(&out.pixels, &truth);
        assert!(after * 5.0 < before, "MSE {before} → {after}");
        eprintln!("flat: MSE {before:.3e} → {after:.3e} ({:.0}× lower)", before / after);
    }

    #[test]
    fn a_constant_image_is_unchanged() {
        let (w, h) = (19u32, 11u32);
        let n = (w * h) as usize;
        let c = Vec3::new(0.7, 2.0, 0.05);
        let out = denoise(&img(w, h, vec![c; n]), &flat_aovs(n), &DenoiseParams::default());
        for p in &out.pixels {
            assert!((*p - c).abs().max_element() < 1e-5, "{p}");
        }
    }

    /// A left/right step in colour; `edge` puts a matching step into one guide buffer.
    fn step_case(edge: &str) -> (Image, Aovs) {
        let (w, h) = (32u32, 16u32);
        let n = (w * h) as usize;
        let mut aovs = flat_aovs(n);
        let mut pixels = Vec::with_capacity(n);
        for i in 0..n {
            let left = (i % w as usize) < 16;
            let jitter = 0.9 + 0.2 * noise(i, 7);
            match edge {
                "albedo" => {
                    // Albedo 0.2 | 0.8 under illumination 0.5 | 1.0.
                    aovs.albedo[i] = Vec3::splat(if left { 0.2 } else { 0.8 });
                    pixels.push(Vec3::splat(if left { 0.1 } else { 0.8 }) * jitter);
                }
                _ => {
                    if edge == "normal" && !left {
                        aovs.normal[i] = Vec3::X;
                    }
                    pixels.push(Vec3::splat(if left { 0.2 } else { 0.8 }) * jitter);
                }
            }
        }
        (img(w, h, pixels), aovs)
    }

    /// Mean of column x.
    fn column(im: &Image, x: u32) -> f32 {
        (0..im.height).map(|y| im.get(x, y).x).sum::<f32>() / im.height as f32
    }

    #[test]
    fn edges_in_the_normal_or_albedo_buffer_are_preserved() {
        // Colour alone may not stop the filter: make it tolerate anything.
        let params = DenoiseParams { sigma_color: 1.0e6, ..DenoiseParams::default() };
        for (edge, lo, hi) in [("normal", 0.2, 0.8), ("albedo", 0.1, 0.8)] {
            let (image, aovs) = step_case(edge);
            let out = denoise(&image, &aovs, &params);
            let (a, b) = (column(&out, 15), column(&out, 16));
            assert!((a - lo).abs() < 0.03 && (b - hi).abs() < 0.03, "{edge}: {a} | {b}");
        }
        // Without the guide the same filter blurs the step away.
        let (image, aovs) = step_case("none");
        let out = denoise(&image, &aovs, &params);
        let (a, b) = (column(&out, 15), column(&out, 16));
        assert!(b - a < 0.2, "unguided: {a} | {b}");
    }

    #[test]
    fn colour_edges_stop_the_filter_by_default() {
        let (image, aovs) = step_case("none");
        let out = denoise(&image, &aovs, &DenoiseParams::default());
        let (a, b) = (column(&out, 15), column(&out, 16));
        assert!(a < 0.3 && b > 0.7, "{a} | {b}");
    }

    #[test]
    fn depth_edges_and_background_are_respected() {
        let (w, h) = (24u32, 8u32);
        let n = (w * h) as usize;
        let mut aovs = flat_aovs(n);
        let mut pixels = Vec::new();
        for i in 0..n {
            let x = i % w as usize;
            let (c, z) = match x {
                0..8 => (0.2, 2.0),
                8..16 => (0.8, 4.0),
                _ => (0.5, f32::INFINITY),
            };
            aovs.depth[i] = z;
            pixels.push(Vec3::splat(c) * (0.9 + 0.2 * noise(i, 3)));
        }
        let params = DenoiseParams { sigma_color: 1.0e6, ..DenoiseParams::default() };
        let out = denoise(&img(w, h, pixels), &aovs, &params);
        let cols: Vec<f32> = [7, 8, 15, 16].iter().map(|&x| column(&out, x)).collect();
        for (got, want) in cols.iter().zip([0.2, 0.8, 0.8, 0.5]) {
            assert!((got - want).abs() < 0.03, "{cols:?}");
        }
    }

    #[test]
    fn zero_albedo_infinite_depth_and_bad_samples_stay_finite() {
        let (w, h) = (16u32, 12u32);
        let n = (w * h) as usize;
        let mut pixels: Vec<Vec3> = (0..n).map(|i| Vec3::splat(noise(i, 5) * 3.0)).collect();
        pixels[7] = Vec3::new(f32::NAN, 1.0, 1.0);
        pixels[40] = Vec3::splat(f32::INFINITY);
        let aovs = Aovs { albedo: vec![Vec3::ZERO; n], normal: vec![Vec3::ZERO; n], depth: vec![f32::INFINITY; n] };
        let mut mixed = flat_aovs(n);
        for i in (0..n).step_by(3) {
            mixed.albedo[i] = Vec3::ZERO;
            mixed.depth[i] = f32::INFINITY;
            mixed.normal[i] = Vec3::ZERO;
        }
        mixed.depth[5] = f32::NAN;
        for aovs in [&aovs, &mixed] {
            for eps in [1.0e-3, 0.0] {
                let params = DenoiseParams { albedo_epsilon: eps, ..DenoiseParams::default() };
                let out = denoise(&img(w, h, pixels.clone()), aovs, &params);
                assert!(out.pixels.iter().all(|p| p.is_finite()), "ε {eps}");
            }
        }
        let black = denoise(&img(w, h, vec![Vec3::ZERO; n]), &aovs, &DenoiseParams::default());
        assert!(black.pixels.iter().all(|p| *p == Vec3::ZERO));
    }

    #[test]
    #[should_panic(expected = "the depth buffer has 3 entries for a 2×2 image")]
    fn mismatched_buffers_are_refused() {
        let mut aovs = flat_aovs(4);
        aovs.depth.truncate(3);
        let _ = denoise(&img(2, 2, vec![Vec3::ONE; 4]), &aovs, &DenoiseParams::default());
    }
}
