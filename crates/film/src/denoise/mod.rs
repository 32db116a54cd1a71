//! Denoising a rendered image with the help of auxiliary buffers (AOVs).
//!
//! Two denoisers, picked by [`Denoiser`] and run by [`denoise_with`]:
//! - [`Denoiser::Oidn`], Intel Open Image Denoise's `RT` filter (a trained U-Net), loaded at
//!   run time from a shared library that the project does not need to build ([`oidn`]);
//! - [`Denoiser::Atrous`], the edge-avoiding à-trous wavelet filter of [`atrous`], built in.
//!
//! Both take the linear radiance straight from the film (before exposure and the other post
//! effects) and the first-hit albedo and normal; the à-trous filter also uses the depth.
pub mod atrous;
pub mod oidn;

use std::path::PathBuf;

use glam::Vec3;

use crate::{FilmError, Image};

pub use atrous::{DenoiseParams, denoise};

/// Auxiliary buffers, one entry per pixel of the image (row-major, row 0 at the top, like
/// [`Image::pixels`]), averaged over the pixel's camera samples. They describe the first
/// non-specular surface a camera ray reaches: through mirrors and glass the path is followed
/// to the surface seen in them, as OIDN asks.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Aovs {
    /// Surface albedo (reflectance) in linear RGB, tinted by the mirrors and glass on the way;
    /// zero where nothing was hit.
    pub albedo: Vec<Vec3>,
    /// Shading normal (unit, or shorter where the samples disagree); zero where nothing was
    /// hit.
    pub normal: Vec<Vec3>,
    /// Length of the path from the camera to that surface; `f32::INFINITY` where nothing was
    /// hit.
    pub depth: Vec<f32>,
}

impl Aovs {
    /// The buffers as `width × height` images: albedo, normal, and depth in all three channels.
    #[must_use]
    pub fn images(&self, width: u32, height: u32) -> [Image; 3] {
        let image = |pixels: Vec<Vec3>| Image { width, height, pixels };
        [
            image(self.albedo.clone()),
            image(self.normal.clone()),
            image(self.depth.iter().map(|&d| Vec3::splat(d)).collect()),
        ]
    }
}

/// Which denoiser to run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Denoiser {
    /// Intel Open Image Denoise (`RT` filter, HDR, albedo and normal). Needs the library at
    /// run time ([`oidn`]).
    #[default]
    Oidn,
    /// The built-in edge-avoiding à-trous wavelet filter ([`atrous`]).
    Atrous,
}

impl Denoiser {
    /// All denoisers with their command-line names.
    pub const ALL: &'static [(&'static str, Denoiser)] = &[("oidn", Denoiser::Oidn), ("atrous", Denoiser::Atrous)];

    /// The denoiser called `name`.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.iter().find(|(n, _)| *n == name).map(|&(_, d)| d)
    }

    /// The command-line name.
    #[must_use]
    pub fn name(self) -> &'static str {
        Self::ALL.iter().find(|(_, d)| *d == self).map_or("?", |(n, _)| n)
    }
}

/// Options of [`denoise_with`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DenoiseOptions {
    /// The albedo and normal are noisy (depth of field, motion blur): OIDN denoises them first
    /// (then tells its main filter they are clean, `cleanAux`). Without it OIDN takes them
    /// as noise-free, which the per-pixel averages of a pinhole camera are.
    pub noisy_aux: bool,
    /// Where the OIDN library is (a file, a folder, or a virtual environment with `pyoidn`);
    /// `None`: [`oidn::ENV_VAR`], then the default places ([`oidn::locate`]).
    pub oidn_library: Option<PathBuf>,
    /// The à-trous filter's parameters.
    pub atrous: DenoiseParams,
}

/// Denoises `image` with `denoiser`.
///
/// # Errors
/// [`FilmError::Denoise`] if an AOV buffer's length differs from the image's pixel count or
/// OIDN fails; [`FilmError::DenoiserUnavailable`] if OIDN is asked for and cannot be loaded
/// (the message says what was tried and how to install it).
pub fn denoise_with(
    denoiser: Denoiser,
    image: &Image,
    aovs: &Aovs,
    options: &DenoiseOptions,
) -> Result<Image, FilmError> {
    let n = image.width as usize * image.height as usize;
    if image.pixels.len() != n {
        return Err(FilmError::Denoise {
            message: format!("the image has {} pixels, not {}×{}", image.pixels.len(), image.width, image.height),
        });
    }
    for (name, len) in [("albedo", aovs.albedo.len()), ("normal", aovs.normal.len()), ("depth", aovs.depth.len())] {
        if len != n {
            return Err(FilmError::Denoise {
                message: format!("the {name} buffer has {len} entries for a {}×{} image", image.width, image.height),
            });
        }
    }
    match denoiser {
        Denoiser::Atrous => Ok(atrous::denoise(image, aovs, &options.atrous)),
        Denoiser::Oidn => oidn::denoise(image, aovs, options.noisy_aux, options.oidn_library.as_deref()),
    }
}

/// Whether `denoiser` can run here; for OIDN, where the library was found, or why it was not.
///
/// # Errors
/// As [`oidn::availability`].
pub fn denoiser_available(denoiser: Denoiser, options: &DenoiseOptions) -> Result<String, FilmError> {
    match denoiser {
        Denoiser::Atrous => Ok("built in".to_string()),
        Denoiser::Oidn => {
            let info = oidn::availability(options.oidn_library.as_deref())?;
            let v = info.version;
            Ok(format!(
                "Intel Open Image Denoise {}.{}.{} ({})",
                v / 10000,
                v / 100 % 100,
                v % 100,
                info.library.display()
            ))
        }
    }
}

/// A deterministic hash in [0, 1): the noise the denoisers' tests add.
#[cfg(test)]
pub(crate) fn test_noise(i: usize, c: u32) -> f32 {
    let mut h = (i as u32).wrapping_mul(0x9E37_79B9) ^ c.wrapping_mul(0x85EB_CA6B);
    h ^= h >> 16;
    h = h.wrapping_mul(0x7FEB_352D);
    h ^= h >> 15;
    h = h.wrapping_mul(0x846C_A68B);
    h ^= h >> 16;
    (h >> 8) as f32 / (1u32 << 24) as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn denoisers_have_names_and_buffers_of_the_wrong_size_are_refused() {
        for &(name, d) in Denoiser::ALL {
            assert_eq!(Denoiser::from_name(name), Some(d));
            assert_eq!(d.name(), name);
        }
        assert_eq!(Denoiser::default(), Denoiser::Oidn);
        let img = Image { width: 2, height: 2, pixels: vec![Vec3::ONE; 4] };
        let aovs = Aovs { albedo: vec![Vec3::ONE; 4], normal: vec![Vec3::Z; 4], depth: vec![1.0; 3] };
        for d in [Denoiser::Atrous, Denoiser::Oidn] {
            let e = denoise_with(d, &img, &aovs, &DenoiseOptions::default()).unwrap_err();
            assert!(e.to_string().contains("the depth buffer has 3 entries for a 2×2 image"), "{e}");
        }
        assert_eq!(denoiser_available(Denoiser::Atrous, &DenoiseOptions::default()).unwrap(), "built in");
    }
}
