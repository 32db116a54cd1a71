//! Writing images: PNG (sRGB 8-bit) and OpenEXR (linear f32).
use crate::Image;
use std::path::{Path, PathBuf};

/// An image file format, chosen by extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OutputFormat {
    /// 8-bit RGB PNG, sRGB-encoded, values clamped to [0, 1].
    Png,
    /// 32-bit float RGB OpenEXR, linear, unclamped.
    Exr,
}

impl OutputFormat {
    /// The format for a path's extension (`.png`, `.exr`, case-insensitive).
    ///
    /// # Errors
    /// [`FilmError::UnsupportedFormat`] for any other extension.
    pub fn from_path(path: &Path) -> Result<Self, FilmError> {
        match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
            Some("png") => Ok(Self::Png),
            Some("exr") => Ok(Self::Exr),
            other => {
                Err(FilmError::UnsupportedFormat { path: path.to_path_buf(), ext: other.unwrap_or("").to_string() })
            }
        }
    }
}

/// Why an image could not be written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FilmError {
    /// The extension names no supported format.
    #[error("{}: unsupported output format '.{ext}' (use .png or .exr)", path.display())]
    UnsupportedFormat {
        /// The output path.
        path: PathBuf,
        /// Its extension.
        ext: String,
    },
    /// The file cannot be created or written.
    #[error("{}: cannot write the output file: {source}", path.display())]
    Io {
        /// The output path.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The encoder failed.
    #[error("{}: cannot encode the image: {message}", path.display())]
    Encode {
        /// The output path.
        path: PathBuf,
        /// The encoder's message.
        message: String,
    },
    /// A film file cannot be decoded.
    #[error("{}: cannot read the film: {message}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// An EXR file without the film state this program writes (so it cannot be resumed or
    /// merged).
    #[error("{}: no film state ({missing} is missing): only EXR files of this renderer can be resumed or merged", path.display())]
    NoFilmState {
        /// The file.
        path: PathBuf,
        /// What is missing.
        missing: String,
    },
    /// A denoiser cannot run here (OIDN's library is missing); the reason says what was tried
    /// and how to install it.
    #[error("the {denoiser} denoiser is not available: {reason}")]
    DenoiserUnavailable {
        /// The denoiser's command-line name.
        denoiser: &'static str,
        /// What is missing.
        reason: String,
    },
    /// Denoising failed (bad buffer sizes, or the denoiser's own error).
    #[error("denoising failed: {message}")]
    Denoise {
        /// What went wrong.
        message: String,
    },
}

/// Checks, before any rendering, that `path` has a supported extension and can be written:
/// the file is opened for writing (created if absent, then removed again; an existing file is
/// left untouched).
///
/// # Errors
/// [`FilmError::UnsupportedFormat`] or [`FilmError::Io`].
pub fn check_writable(path: &Path) -> Result<OutputFormat, FilmError> {
    let format = OutputFormat::from_path(path)?;
    let io = |source| FilmError::Io { path: path.to_path_buf(), source };
    if path.is_dir() {
        return Err(io(std::io::Error::new(std::io::ErrorKind::IsADirectory, "it is a directory")));
    }
    let existed = path.exists();
    std::fs::OpenOptions::new().write(true).create(true).truncate(false).open(path).map_err(io)?;
    if !existed {
        std::fs::remove_file(path).map_err(io)?;
    }
    Ok(format)
}

/// The sRGB transfer function (IEC 61966-2-1) of a linear value, clamped to [0, 1] and
/// quantised to 8 bits (rounded to nearest).
#[must_use]
pub fn encode_srgb8(linear: f32) -> u8 {
    let c = if linear.is_nan() { 0.0 } else { linear.clamp(0.0, 1.0) };
    let v = if c <= 0.003_130_8 { 12.92 * c } else { 1.055 * c.powf(1.0 / 2.4) - 0.055 };
    (v * 255.0 + 0.5) as u8
}

/// How every EXR file is encoded: the exr crate's fast lossless choice (RLE in 64×64 tiles),
/// with the tiles stored in increasing order. In its default, unspecified order the crate's
/// parallel compression stores the tiles as they finish, so the same image gave other bytes from
/// run to run (the pixels the same); sorted, equal images give equal files.
pub(crate) const EXR_ENCODING: exr::prelude::Encoding =
    exr::prelude::Encoding { line_order: exr::prelude::LineOrder::Increasing, ..exr::prelude::Encoding::FAST_LOSSLESS };

/// An EXR encoder's error as a [`FilmError`] naming `path`.
fn exr_error(path: &Path) -> impl Fn(exr::error::Error) -> FilmError + '_ {
    move |e| match e {
        exr::error::Error::Io(source) => FilmError::Io { path: path.to_path_buf(), source },
        other => FilmError::Encode { path: path.to_path_buf(), message: other.to_string() },
    }
}

/// A PNG encoder's error as a [`FilmError`] naming `path`.
fn png_error(path: &Path) -> impl Fn(image::ImageError) -> FilmError + '_ {
    move |e| match e {
        image::ImageError::IoError(source) => FilmError::Io { path: path.to_path_buf(), source },
        other => FilmError::Encode { path: path.to_path_buf(), message: other.to_string() },
    }
}

/// Writes `image` to `path` in the format its extension names.
///
/// # Errors
/// See [`FilmError`].
pub fn write_image(image: &Image, path: &Path) -> Result<(), FilmError> {
    match OutputFormat::from_path(path)? {
        OutputFormat::Png => {
            let bytes: Vec<u8> = image.pixels.iter().flat_map(|p| p.to_array().map(encode_srgb8)).collect();
            image::save_buffer(path, &bytes, image.width, image.height, image::ColorType::Rgb8).map_err(png_error(path))
        }
        OutputFormat::Exr => {
            use exr::prelude::*;
            let w = image.width as usize;
            let pixels = SpecificChannels::rgb(|pos: Vec2<usize>| {
                let p = image.pixels[pos.y() * w + pos.x()];
                (p.x, p.y, p.z)
            });
            let layer = Layer::new((w, image.height as usize), LayerAttributes::default(), EXR_ENCODING, pixels);
            exr::image::Image::from_layer(layer).write().to_file(path).map_err(exr_error(path))
        }
    }
}

/// CS184's sample-rate colour ramp: rate 0 → blue (0, 0, 255), 0.5 → green, 1 → red,
/// linear in between (values outside [0, 1] are clamped).
#[must_use]
pub fn rate_colour(rate: f32) -> [u8; 3] {
    let r = if rate.is_nan() { 0.0 } else { rate.clamp(0.0, 1.0) };
    let (red, green, blue) = if r < 0.5 { (0.0, 2.0 * r, 1.0 - 2.0 * r) } else { (2.0 * r - 1.0, 2.0 - 2.0 * r, 0.0) };
    [red, green, blue].map(|c: f32| (c * 255.0 + 0.5) as u8)
}

/// Writes the sample-rate map of a render (`counts[i]` samples taken by pixel i out of at most
/// `max`) as an 8-bit PNG with [`rate_colour`].
///
/// # Errors
/// See [`FilmError`].
pub fn write_rate_map(path: &Path, width: u32, height: u32, counts: &[u32], max: u32) -> Result<(), FilmError> {
    let bytes: Vec<u8> = counts.iter().flat_map(|&n| rate_colour(n as f32 / max.max(1) as f32)).collect();
    image::save_buffer(path, &bytes, width, height, image::ColorType::Rgb8).map_err(png_error(path))
}

/// Writes several images of one size into one OpenEXR file (linear f32), as the layers of a
/// single part: the image named `""` gives the channels `R`, `G`, `B`, one named `bounce1`
/// gives `bounce1.R`, `bounce1.G`, `bounce1.B` (the convention of Nuke, Blender and
/// `exrheader`).
///
/// # Errors
/// See [`FilmError`].
///
/// # Panics
/// If the images differ in size or `layers` is empty.
pub fn write_exr_layers(path: &Path, layers: &[(&str, &Image)]) -> Result<(), FilmError> {
    use exr::prelude::*;
    let (w, h) = (layers[0].1.width as usize, layers[0].1.height as usize);
    let mut channels = Vec::new();
    for (name, img) in layers {
        assert_eq!((img.width as usize, img.height as usize), (w, h), "EXR layers must have one size");
        for (k, c) in ["R", "G", "B"].iter().enumerate() {
            let full = if name.is_empty() { (*c).to_string() } else { format!("{name}.{c}") };
            channels.push(AnyChannel::new(full.as_str(), FlatSamples::F32(img.pixels.iter().map(|p| p[k]).collect())));
        }
    }
    let layer = Layer::new((w, h), LayerAttributes::default(), EXR_ENCODING, AnyChannels::sort(channels.into()));
    exr::image::Image::from_layer(layer).write().to_file(path).map_err(exr_error(path))
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    fn tmp(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("pt-film-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir.join(name)
    }

    fn gradient() -> Image {
        let (w, h) = (7, 3);
        let pixels = (0..w * h).map(|i| Vec3::new(i as f32 / 20.0, 0.5, 2.0 - i as f32 / 10.0)).collect();
        Image { width: w, height: h, pixels }
    }

    #[test]
    fn rate_ramp_is_cs184s() {
        assert_eq!(rate_colour(0.0), [0, 0, 255]);
        assert_eq!(rate_colour(0.5), [0, 255, 0]);
        assert_eq!(rate_colour(1.0), [255, 0, 0]);
        assert_eq!(rate_colour(0.25), [0, 128, 128]);
        assert_eq!(rate_colour(0.75), [128, 128, 0]);
        assert_eq!(rate_colour(3.0), [255, 0, 0]);
    }

    #[test]
    fn exr_layers_are_written_and_read_back() {
        let a = gradient();
        let mut b = gradient();
        b.pixels.iter_mut().for_each(|p| *p *= 3.0);
        let p = tmp("layers.exr");
        write_exr_layers(&p, &[("", &a), ("bounce1", &b)]).unwrap();
        let img = exr::prelude::read_all_flat_layers_from_file(&p).unwrap();
        let list = &img.layer_data[0].channel_data.list;
        let names: Vec<String> = list.iter().map(|c| c.name.to_string()).collect();
        assert_eq!(names, ["B", "G", "R", "bounce1.B", "bounce1.G", "bounce1.R"]);
        let get = |n: &str| match &list.iter().find(|c| c.name.to_string() == n).unwrap().sample_data {
            exr::prelude::FlatSamples::F32(v) => v.clone(),
            _ => panic!("f32"),
        };
        assert_eq!(get("bounce1.R")[5], b.pixels[5].x);
        assert_eq!(get("G")[6], a.pixels[6].y);
    }

    #[test]
    fn srgb_encoding_matches_the_standard() {
        assert_eq!(encode_srgb8(0.0), 0);
        assert_eq!(encode_srgb8(1.0), 255);
        assert_eq!(encode_srgb8(7.0), 255);
        assert_eq!(encode_srgb8(-1.0), 0);
        assert_eq!(encode_srgb8(f32::NAN), 0);
        // 18 % grey is 118 in sRGB; 0.5 linear is 188.
        assert_eq!(encode_srgb8(0.18), 118);
        assert_eq!(encode_srgb8(0.5), 188);
        assert_eq!(encode_srgb8(0.002), 7); // linear segment: 0.002·12.92·255 = 6.6
    }

    #[test]
    fn exr_round_trips_linear_values_exactly() {
        let img = gradient();
        let p = tmp("a.exr");
        write_image(&img, &p).unwrap();
        let read = exr::prelude::read_first_rgba_layer_from_file(
            &p,
            |res, _| vec![Vec3::ZERO; res.width() * res.height()],
            |px: &mut Vec<Vec3>, pos, (r, g, b, _a): (f32, f32, f32, f32)| {
                px[pos.y() * 7 + pos.x()] = Vec3::new(r, g, b)
            },
        )
        .unwrap();
        assert_eq!(read.layer_data.channel_data.pixels, img.pixels);
    }

    #[test]
    fn png_is_srgb_encoded_top_row_first() {
        let img = gradient();
        let p = tmp("a.png");
        write_image(&img, &p).unwrap();
        let read = image::open(&p).unwrap().to_rgb8();
        assert_eq!((read.width(), read.height()), (7, 3));
        for y in 0..3 {
            for x in 0..7 {
                let want = img.get(x, y).to_array().map(encode_srgb8);
                assert_eq!(read.get_pixel(x, y).0, want, "pixel {x},{y}");
            }
        }
    }

    #[test]
    fn unwritable_and_unknown_outputs_are_refused_before_rendering() {
        let e = check_writable(Path::new("/nonexistent-dir/x.png")).unwrap_err();
        assert!(matches!(e, FilmError::Io { .. }) && e.to_string().contains("/nonexistent-dir/x.png"), "{e}");
        let e = check_writable(&tmp("x.jpg")).unwrap_err();
        assert!(e.to_string().contains("unsupported output format '.jpg'"), "{e}");
        let ok = tmp("fresh.exr");
        assert_eq!(check_writable(&ok).unwrap(), OutputFormat::Exr);
        assert!(!ok.exists(), "the check leaves no file behind");
    }
}
