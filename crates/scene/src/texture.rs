//! Textures: linear-RGB images sampled by texture coordinates.
//!
//! # Convention
//! Texels are stored row-major with **row 0 at the top** of the image (as image files store
//! them). Texture coordinates follow OpenGL/OBJ: u = 0 is the left edge, u = 1 the right edge,
//! **v = 0 the bottom edge and v = 1 the top** ([`crate::Mesh::uvs`]). glTF's v points down;
//! its loader stores 1 − v, which commutes with every [`Wrap`] mode, so the image appears as
//! in any glTF viewer.
use pathtracer_math::{Vec2, Vec3};

/// Largest texture accepted (texels), so a corrupt header cannot allocate gigabytes.
pub const MAX_TEXELS: usize = 1 << 26;

/// How texture coordinates outside [0, 1] are mapped back (glTF sampler wrap modes).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Wrap {
    /// Tile the image (glTF's default; OBJ's only mode).
    #[default]
    Repeat,
    /// Use the edge texels.
    ClampToEdge,
    /// Tile the image, mirroring every other copy.
    MirroredRepeat,
}

impl Wrap {
    /// The texel index `i` mapped into `0..n`.
    #[inline]
    fn index(self, i: i64, n: i64) -> i64 {
        match self {
            Self::Repeat => i.rem_euclid(n),
            Self::ClampToEdge => i.clamp(0, n - 1),
            Self::MirroredRepeat => {
                let j = i.rem_euclid(2 * n);
                if j >= n { 2 * n - 1 - j } else { j }
            }
        }
    }
}

/// A linear-RGB texture.
#[derive(Clone, Debug, PartialEq)]
pub struct Texture {
    /// Width in texels.
    pub width: u32,
    /// Height in texels.
    pub height: u32,
    /// Row-major linear RGB, row 0 at the top (v = 1).
    pub texels: Vec<Vec3>,
    /// Wrap mode along u.
    pub wrap_s: Wrap,
    /// Wrap mode along v.
    pub wrap_t: Wrap,
}

/// The sRGB transfer function inverted (8-bit code → linear), IEC 61966-2-1.
#[must_use]
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 { c / 12.92 } else { ((c + 0.055) / 1.055).powf(2.4) }
}

impl Texture {
    /// A texture from texels.
    ///
    /// # Panics
    /// If `texels.len() != width × height` or the texture is empty.
    #[must_use]
    pub fn new(width: u32, height: u32, texels: Vec<Vec3>, wrap_s: Wrap, wrap_t: Wrap) -> Self {
        assert!(width > 0 && height > 0 && texels.len() == width as usize * height as usize);
        Self { width, height, texels, wrap_s, wrap_t }
    }

    /// A one-texel texture of colour `c`.
    #[must_use]
    pub fn constant(c: Vec3) -> Self {
        Self::new(1, 1, vec![c], Wrap::Repeat, Wrap::Repeat)
    }

    /// Decodes a PNG or JPEG image (8 or 16 bits, grey or RGB, alpha ignored) whose colours are
    /// sRGB-encoded, into linear RGB. `what` names the image in messages.
    ///
    /// # Errors
    /// A message when the bytes are no image this crate decodes, or the image is empty or
    /// larger than [`MAX_TEXELS`].
    pub fn decode_srgb(bytes: &[u8], wrap_s: Wrap, wrap_t: Wrap) -> Result<Self, String> {
        let mut reader = image::ImageReader::new(std::io::Cursor::new(bytes))
            .with_guessed_format()
            .map_err(|e| format!("cannot read the image: {e}"))?;
        if reader.format().is_none() {
            return Err("the image is neither PNG nor JPEG".into());
        }
        let mut limits = image::Limits::default();
        limits.max_alloc = Some((MAX_TEXELS * 8) as u64);
        reader.limits(limits);
        let (w, h) = reader.into_dimensions().map_err(|e| format!("cannot read the image header: {e}"))?;
        if w == 0 || h == 0 || (w as usize).saturating_mul(h as usize) > MAX_TEXELS {
            return Err(format!("a {w}×{h} image is empty or too large (at most {MAX_TEXELS} texels)"));
        }
        let mut reader = image::ImageReader::new(std::io::Cursor::new(bytes))
            .with_guessed_format()
            .map_err(|e| format!("cannot read the image: {e}"))?;
        let mut limits = image::Limits::default();
        limits.max_alloc = Some((MAX_TEXELS * 8) as u64);
        reader.limits(limits);
        let img = reader.decode().map_err(|e| format!("cannot decode the image: {e}"))?.into_rgb8();
        let lut: Vec<f32> = (0..=255u8).map(|c| srgb_to_linear(f32::from(c) / 255.0)).collect();
        let texels =
            img.pixels().map(|p| Vec3::new(lut[p.0[0] as usize], lut[p.0[1] as usize], lut[p.0[2] as usize])).collect();
        Ok(Self::new(img.width(), img.height(), texels, wrap_s, wrap_t))
    }

    /// Texel (x, y) (x right, y down from the top row), wrapped by the texture's modes.
    #[inline]
    #[must_use]
    pub fn texel(&self, x: i64, y: i64) -> Vec3 {
        let (w, h) = (i64::from(self.width), i64::from(self.height));
        let x = self.wrap_s.index(x, w);
        let y = self.wrap_t.index(y, h);
        self.texels[(y * w + x) as usize]
    }

    /// The colour at texture coordinates `uv` (v up, see the module doc): bilinear
    /// interpolation between texel centres, wrapped by [`Texture::wrap_s`] and
    /// [`Texture::wrap_t`]. Non-finite coordinates read texel (0, 0).
    #[must_use]
    pub fn sample(&self, uv: Vec2) -> Vec3 {
        if !uv.is_finite() {
            return self.texels[0];
        }
        // Reduce large coordinates first (periods of 2 keep every mode exact) so that f32
        // keeps its precision and the i64 conversion cannot saturate.
        let reduce = |t: f32, wrap: Wrap| match wrap {
            Wrap::ClampToEdge => t.clamp(-1.0, 2.0),
            _ => t.rem_euclid(2.0),
        };
        let u = reduce(uv.x, self.wrap_s);
        let v = reduce(1.0 - uv.y, self.wrap_t);
        let x = u * self.width as f32 - 0.5;
        let y = v * self.height as f32 - 0.5;
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let a = self.texel(x0, y0).lerp(self.texel(x0 + 1, y0), fx);
        let b = self.texel(x0, y0 + 1).lerp(self.texel(x0 + 1, y0 + 1), fx);
        a.lerp(b, fy)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn checker(wrap: Wrap) -> Texture {
        // 2×1: left black, right white.
        Texture::new(2, 1, vec![Vec3::ZERO, Vec3::ONE], wrap, wrap)
    }

    #[test]
    fn texel_centres_and_wraps() {
        let t = checker(Wrap::Repeat);
        assert_eq!(t.sample(Vec2::new(0.25, 0.5)), Vec3::ZERO);
        assert_eq!(t.sample(Vec2::new(0.75, 0.5)), Vec3::ONE);
        assert!((t.sample(Vec2::new(0.5, 0.5)).x - 0.5).abs() < 1e-6);
        // Repeat: u = 1.25 is u = 0.25; across the seam u = 0 is half-way.
        assert_eq!(t.sample(Vec2::new(1.25, 0.5)), Vec3::ZERO);
        assert!((t.sample(Vec2::new(0.0, 0.5)).x - 0.5).abs() < 1e-6);
        let c = checker(Wrap::ClampToEdge);
        assert_eq!(c.sample(Vec2::new(0.0, 0.5)), Vec3::ZERO);
        assert_eq!(c.sample(Vec2::new(7.0, 0.5)), Vec3::ONE);
        let m = checker(Wrap::MirroredRepeat);
        assert_eq!(m.sample(Vec2::new(1.25, 0.5)), Vec3::ONE); // mirrored: 1.25 -> 0.75
        assert_eq!(m.sample(Vec2::new(-0.25, 0.5)), Vec3::ZERO); // -0.25 -> 0.25
        assert_eq!(m.sample(Vec2::new(f32::NAN, 0.5)), Vec3::ZERO);
    }

    #[test]
    fn v_points_up() {
        // 1×2: top row red, bottom row blue.
        let t = Texture::new(1, 2, vec![Vec3::X, Vec3::Z], Wrap::ClampToEdge, Wrap::ClampToEdge);
        assert_eq!(t.sample(Vec2::new(0.5, 0.9)), Vec3::X);
        assert_eq!(t.sample(Vec2::new(0.5, 0.1)), Vec3::Z);
    }

    #[test]
    fn srgb_decoding() {
        assert!((srgb_to_linear(0.5) - 0.214_041).abs() < 1e-5);
        assert_eq!(srgb_to_linear(1.0), 1.0);
        assert!(Texture::decode_srgb(b"not an image", Wrap::Repeat, Wrap::Repeat).is_err());
    }
}
