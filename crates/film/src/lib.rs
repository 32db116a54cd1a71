//! The film of the pathtracer and its image output.
//!
//! A [`Film`] accumulates linear RGB radiance in `f32` per pixel with a box filter (every
//! sample lands in the pixel it was taken in, with weight 1). [`Image`] is the finished,
//! averaged picture; [`write_image`] saves it as PNG (sRGB-encoded 8-bit) or OpenEXR (linear
//! `f32`), chosen by the file's extension.
//!
//! Row 0 is the top of the image; pixel (x, y) covers `[x, x+1) × [y, y+1)` in film coordinates.
//!
//! # Example
//! ```
//! use pathtracer_film::{Film, Image};
//! let mut film = Film::new(2, 1);
//! film.add_sample(0, 0, glam::Vec3::splat(0.25));
//! film.add_sample(0, 0, glam::Vec3::splat(0.75));
//! let img: Image = film.to_image();
//! assert_eq!(img.get(0, 0), glam::Vec3::splat(0.5));
//! ```
#![warn(missing_docs)]

mod blur;
pub mod denoise;
pub mod metrics;
mod output;
pub mod post;
pub mod state;
pub mod tonemap;

pub use blur::gaussian_blur;
pub use denoise::{Aovs, DenoiseOptions, DenoiseParams, Denoiser, denoise, denoise_with, denoiser_available};
pub use output::{
    FilmError, OutputFormat, check_writable, encode_srgb8, rate_colour, write_exr_layers, write_image, write_rate_map,
};
pub use post::{
    Bloom, MAX_BLOOM_RADIUS, MAX_RADIAL_BLUR, PostSettings, Vignette, apply, luminance, parse_bloom, parse_radial_blur,
    parse_vignette,
};
pub use state::{AovPixel, FilmMeta, FilmState, MergeError, PixelState, job_differences};
pub use tonemap::{Tonemap, aces_narkowicz, parse_tonemap, reinhard};

use glam::Vec3;

/// Accumulated samples: a sum of radiance and a sample count per pixel.
#[derive(Clone, Debug)]
pub struct Film {
    width: u32,
    height: u32,
    sum: Vec<Vec3>,
    weight: Vec<f32>,
}

impl Film {
    /// An empty (black, unsampled) film.
    #[must_use]
    pub fn new(width: u32, height: u32) -> Self {
        let n = width as usize * height as usize;
        Self { width, height, sum: vec![Vec3::ZERO; n], weight: vec![0.0; n] }
    }

    /// Width in pixels.
    #[must_use]
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    #[must_use]
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Adds one radiance sample to pixel (x, y) (box filter, weight 1).
    ///
    /// # Panics
    /// If (x, y) is outside the film.
    #[inline]
    pub fn add_sample(&mut self, x: u32, y: u32, l: Vec3) {
        let i = self.index(x, y);
        self.sum[i] += l;
        self.weight[i] += 1.0;
    }

    /// Sets pixel (x, y) to the sum of `count` samples totalling `sum`.
    ///
    /// # Panics
    /// If (x, y) is outside the film.
    #[inline]
    pub fn set_pixel(&mut self, x: u32, y: u32, sum: Vec3, count: f32) {
        let i = self.index(x, y);
        self.sum[i] = sum;
        self.weight[i] = count;
    }

    /// Number of samples pixel (x, y) has received.
    #[must_use]
    pub fn sample_count(&self, x: u32, y: u32) -> f32 {
        self.weight[self.index(x, y)]
    }

    #[inline]
    fn index(&self, x: u32, y: u32) -> usize {
        assert!(x < self.width && y < self.height, "pixel ({x}, {y}) outside a {}×{} film", self.width, self.height);
        y as usize * self.width as usize + x as usize
    }

    /// The averaged image (unsampled pixels are black).
    #[must_use]
    pub fn to_image(&self) -> Image {
        let pixels =
            self.sum.iter().zip(&self.weight).map(|(&s, &w)| if w > 0.0 { s / w } else { Vec3::ZERO }).collect();
        Image { width: self.width, height: self.height, pixels }
    }
}

/// A finished linear-RGB image, row-major with row 0 at the top.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width × height` pixels, row-major.
    pub pixels: Vec<Vec3>,
}

impl Image {
    /// The `w × h` sub-image whose top-left pixel is (x, y).
    ///
    /// # Panics
    /// If the rectangle is not inside the image.
    #[must_use]
    pub fn crop(&self, x: u32, y: u32, w: u32, h: u32) -> Image {
        assert!(x + w <= self.width && y + h <= self.height, "crop outside the image");
        let pixels =
            (y..y + h).flat_map(|yy| (x..x + w).map(move |xx| (xx, yy))).map(|(xx, yy)| self.get(xx, yy)).collect();
        Image { width: w, height: h, pixels }
    }

    /// Pixel (x, y).
    #[must_use]
    pub fn get(&self, x: u32, y: u32) -> Vec3 {
        self.pixels[y as usize * self.width as usize + x as usize]
    }
}
