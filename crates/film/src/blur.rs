//! Blurs shared by the post-processing steps: a separable Gaussian (bloom) and a
//! variable-radius box blur over a summed-area table (radial blur).
//!
//! Both are *normalised* convolutions: near the border the kernel is cut to the taps inside the
//! image and divided by their total weight, so a constant image stays exactly constant (up to
//! rounding) and nothing darkens at the edges. The price is that energy falling off the image
//! is redistributed inward rather than lost; away from the border (kernel fully inside) the
//! total energy of the image is preserved.
use glam::{DVec3, Vec3};
use rayon::prelude::*;

use crate::Image;

/// Taps beyond `3σ` are dropped (they carry 0.27 % of a Gaussian's weight).
const GAUSS_SUPPORT_SIGMAS: f32 = 3.0;

/// The Gaussian weights `exp(−i²/2σ²)` for `i = 0..=ceil(3σ)` (unnormalised; the blur divides
/// by the sum of the taps it uses). The half-width is also capped at `max_half`.
fn gaussian_weights(sigma: f32, max_half: usize) -> Vec<f32> {
    let half = ((GAUSS_SUPPORT_SIGMAS * sigma).ceil() as usize).min(max_half);
    let inv = 1.0 / (2.0 * sigma * sigma);
    (0..=half).map(|i| (-((i * i) as f32) * inv).exp()).collect()
}

/// A Gaussian blur with standard deviation `sigma` pixels (separable: one horizontal and one
/// vertical pass of `2·ceil(3σ) + 1` taps, so O(σ) work per pixel), normalised at the borders.
/// `sigma ≤ 0` (or NaN) returns the image unchanged.
#[must_use]
pub fn gaussian_blur(image: &Image, sigma: f32) -> Image {
    let mut pixels = image.pixels.clone();
    gaussian_blur_in_place(&mut pixels, image.width as usize, image.height as usize, sigma);
    Image { width: image.width, height: image.height, pixels }
}

pub(crate) fn gaussian_blur_in_place(pixels: &mut [Vec3], w: usize, h: usize, sigma: f32) {
    if sigma.is_nan() || sigma <= 0.0 || w == 0 || h == 0 {
        return;
    }
    let k = gaussian_weights(sigma, w.max(h));
    let n = k.len() as isize - 1;
    let mut tmp = vec![Vec3::ZERO; w * h];
    // Horizontal pass: pixels → tmp.
    tmp.par_chunks_mut(w).enumerate().for_each(|(y, out)| {
        let row = &pixels[y * w..(y + 1) * w];
        for (x, o) in out.iter_mut().enumerate() {
            let lo = (x as isize - n).max(0) as usize;
            let hi = (x as isize + n).min(w as isize - 1) as usize;
            let (mut sum, mut wsum) = (Vec3::ZERO, 0.0);
            for (xx, &p) in row.iter().enumerate().take(hi + 1).skip(lo) {
                let wt = k[xx.abs_diff(x)];
                sum += wt * p;
                wsum += wt;
            }
            *o = sum / wsum;
        }
    });
    // Vertical pass: tmp → pixels.
    pixels.par_chunks_mut(w).enumerate().for_each(|(y, out)| {
        let lo = (y as isize - n).max(0) as usize;
        let hi = (y as isize + n).min(h as isize - 1) as usize;
        let wsum: f32 = (lo..=hi).map(|yy| k[yy.abs_diff(y)]).sum();
        out.fill(Vec3::ZERO);
        for yy in lo..=hi {
            let wt = k[yy.abs_diff(y)] / wsum;
            for (o, &p) in out.iter_mut().zip(&tmp[yy * w..(yy + 1) * w]) {
                *o += wt * p;
            }
        }
    });
}

/// A summed-area table (Crow 1984) in `f64`: `s[(y)(w+1) + x]` is the sum of all pixels above
/// and left of (x, y), exclusive, so any axis-aligned box sum costs four look-ups.
pub(crate) struct Sat {
    w: usize,
    h: usize,
    s: Vec<DVec3>,
}

impl Sat {
    pub(crate) fn new(pixels: &[Vec3], w: usize, h: usize) -> Self {
        let stride = w + 1;
        let mut s = vec![DVec3::ZERO; stride * (h + 1)];
        for y in 0..h {
            let mut row = DVec3::ZERO;
            for x in 0..w {
                row += pixels[y * w + x].as_dvec3();
                s[(y + 1) * stride + x + 1] = s[y * stride + x + 1] + row;
            }
        }
        Self { w, h, s }
    }

    /// The mean of the square of half-width `k` around (x, y), clipped to the image.
    #[inline]
    pub(crate) fn box_mean(&self, x: usize, y: usize, k: usize) -> DVec3 {
        let x0 = x.saturating_sub(k);
        let y0 = y.saturating_sub(k);
        let x1 = (x + k + 1).min(self.w);
        let y1 = (y + k + 1).min(self.h);
        let st = self.w + 1;
        let sum = self.s[y1 * st + x1] - self.s[y0 * st + x1] - self.s[y1 * st + x0] + self.s[y0 * st + x0];
        sum / ((x1 - x0) * (y1 - y0)) as f64
    }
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

    #[test]
    fn gaussian_blur_keeps_a_constant_image_constant() {
        let c = Vec3::new(0.3, 1.7, 25.0);
        let img = image(23, 9, |_, _| c);
        for sigma in [0.5, 2.0, 7.0, 40.0] {
            let out = gaussian_blur(&img, sigma);
            for p in &out.pixels {
                assert!((*p - c).abs().max_element() < 1e-5 * c.max_element(), "σ {sigma}: {p}");
            }
        }
    }

    #[test]
    fn gaussian_blur_preserves_energy_and_spreads_symmetrically() {
        let img = image(31, 31, |x, y| if (x, y) == (15, 15) { Vec3::splat(10.0) } else { Vec3::ZERO });
        let out = gaussian_blur(&img, 2.5);
        let total: Vec3 = out.pixels.iter().sum();
        assert!((total - Vec3::splat(10.0)).abs().max_element() < 1e-4, "{total}");
        for d in 1..8 {
            let v = out.get(15 + d, 15).x;
            for (x, y) in [(15 - d, 15), (15, 15 + d), (15, 15 - d)] {
                assert!((out.get(x, y).x - v).abs() < 1e-6);
            }
            assert!(v < out.get(15 + d - 1, 15).x, "falls off with distance");
        }
        // σ matches: the second moment along x is σ².
        let var: f32 = (0..31).map(|x| (x as f32 - 15.0).powi(2) * out.get(x, 15).x).sum::<f32>()
            / (0..31).map(|x| out.get(x, 15).x).sum::<f32>();
        assert!((var - 2.5f32 * 2.5).abs() < 0.1, "{var}");
        assert_eq!(gaussian_blur(&img, 0.0), img);
    }

    #[test]
    fn box_means_come_from_the_table() {
        let img = image(5, 4, |x, y| Vec3::splat((x + 10 * y) as f32));
        let sat = Sat::new(&img.pixels, 5, 4);
        assert_eq!(sat.box_mean(2, 1, 0).x, 12.0);
        assert_eq!(sat.box_mean(2, 1, 1).x, 12.0); // 3×3 mean of a linear ramp
        assert_eq!(sat.box_mean(0, 0, 1).x, (0.0 + 1.0 + 10.0 + 11.0) / 4.0);
        assert_eq!(sat.box_mean(4, 3, 9).x, img.pixels.iter().map(|p| p.x as f64).sum::<f64>() / 20.0);
    }
}
