//! Environment maps: latitude–longitude (equirectangular) images of the light arriving from
//! every direction, read from OpenEXR or Radiance `.hdr` files.
//!
//! # Orientation
//! Texel (u, v) ∈ [0, 1)² (u to the right, v down, row 0 at the top) is the direction with
//! θ = v·π from +Y (up) and φ = 2π·(u − ½) about +Y, with the **centre column looking along −Z**
//! and u = ¾ looking along +X:
//! `d = (sin θ·sin φ, cos θ, −sin θ·cos φ)`. Seen from inside, the panorama is not mirrored.
//! For Blender's studio lights (centre column along Blender's −Y in its Z-up world) this is
//! exactly Blender's orientation after CS184's Z-up → Y-up turn (x, y, z) → (−x, z, y).
use crate::LoadError;
use pathtracer_math::{Vec2, Vec3};
use std::f32::consts::{PI, TAU};
use std::path::Path;

/// Largest map accepted (texels), so a corrupt header cannot allocate gigabytes.
const MAX_TEXELS: usize = 1 << 27;

/// A linear-RGB latitude–longitude map.
#[derive(Clone, Debug, PartialEq)]
pub struct EnvironmentMap {
    /// Width in texels (2 × height for a full sphere).
    pub width: u32,
    /// Height in texels.
    pub height: u32,
    /// Row-major radiance, row 0 at the top (+Y).
    pub texels: Vec<Vec3>,
    /// How many texels of the file were negative, infinite or NaN and were set to 0 on load.
    pub fixed_texels: usize,
}

impl EnvironmentMap {
    /// A map from texels.
    ///
    /// # Panics
    /// If `texels.len() != width × height` or the map is empty.
    #[must_use]
    pub fn new(width: u32, height: u32, texels: Vec<Vec3>) -> Self {
        assert!(width > 0 && height > 0 && texels.len() == width as usize * height as usize);
        Self { width, height, texels, fixed_texels: 0 }
    }

    /// Texel (x, y), clamped to the map vertically and wrapped horizontally.
    #[inline]
    #[must_use]
    pub fn texel(&self, x: i64, y: i64) -> Vec3 {
        let w = i64::from(self.width);
        let x = x.rem_euclid(w);
        let y = y.clamp(0, i64::from(self.height) - 1);
        self.texels[(y * w + x) as usize]
    }

    /// Map coordinates (u, v) of a unit direction.
    #[inline]
    #[must_use]
    pub fn direction_to_uv(d: Vec3) -> Vec2 {
        let theta = d.y.clamp(-1.0, 1.0).acos();
        let phi = d.x.atan2(-d.z);
        Vec2::new((0.5 + phi / TAU).rem_euclid(1.0), theta / PI)
    }

    /// The unit direction of map coordinates (u, v).
    #[inline]
    #[must_use]
    pub fn uv_to_direction(uv: Vec2) -> Vec3 {
        let theta = uv.y * PI;
        let phi = (uv.x - 0.5) * TAU;
        let s = theta.sin();
        Vec3::new(s * phi.sin(), theta.cos(), -s * phi.cos())
    }

    /// Radiance arriving from direction `d` (bilinear interpolation between texel centres).
    #[must_use]
    pub fn lookup(&self, d: Vec3) -> Vec3 {
        let uv = Self::direction_to_uv(d);
        let x = uv.x * self.width as f32 - 0.5;
        let y = uv.y * self.height as f32 - 0.5;
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let a = self.texel(x0, y0).lerp(self.texel(x0 + 1, y0), fx);
        let b = self.texel(x0, y0 + 1).lerp(self.texel(x0 + 1, y0 + 1), fx);
        a.lerp(b, fy)
    }
}

/// Loads an environment map from an OpenEXR (`.exr`: any compression the `exr` crate reads —
/// none, RLE, ZIP, ZIPS, PIZ, PXR24, B44(A); DWAA/DWAB are refused with a message naming them)
/// or Radiance (`.hdr`) file.
///
/// # Errors
/// [`LoadError`] naming the file and the problem.
pub fn load(path: &Path) -> Result<EnvironmentMap, LoadError> {
    let invalid = |message: String| LoadError::Invalid {
        path: path.to_path_buf(),
        loc: crate::Location { line: 1, col: 1 },
        element: "image".into(),
        message,
    };
    let meta = std::fs::metadata(path).map_err(|source| LoadError::Io { path: path.to_path_buf(), source })?;
    let malformed = |message: String| LoadError::Malformed { path: path.to_path_buf(), message };
    if meta.is_dir() {
        return Err(malformed("is a directory, not an environment map (give an .exr or .hdr file)".into()));
    }
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    let map = match ext.as_deref() {
        Some("exr") => {
            // Refuse what the decoder cannot read, naming it, before decoding.
            let meta = exr::meta::MetaData::read_from_file(path, false)
                .map_err(|e| invalid(format!("not a readable OpenEXR file: {e}")))?;
            for header in &meta.headers {
                let c = header.compression;
                if matches!(c, exr::compression::Compression::DWAA(_) | exr::compression::Compression::DWAB(_)) {
                    return Err(invalid(format!(
                        "its compression is {c:?}, which this program cannot decode; re-save it with ZIP or PIZ compression"
                    )));
                }
                let size = header.layer_size;
                if size.area() > MAX_TEXELS {
                    return Err(invalid(format!("{}×{} texels is too large", size.width(), size.height())));
                }
            }
            let img = exr::prelude::read_first_rgba_layer_from_file(
                path,
                |res, _| (res.width(), vec![Vec3::ZERO; res.width() * res.height()]),
                |(w, px): &mut (usize, Vec<Vec3>), pos, (r, g, b, _a): (f32, f32, f32, f32)| {
                    px[pos.y() * *w + pos.x()] = Vec3::new(r, g, b);
                },
            )
            .map_err(|e| invalid(format!("cannot decode the OpenEXR image: {e}")))?;
            let size = img.layer_data.size;
            EnvironmentMap::new(size.width() as u32, size.height() as u32, img.layer_data.channel_data.pixels.1)
        }
        Some("hdr") => {
            // A Radiance file starts with "#?" (`#?RADIANCE`, `#?RGBE`); the decoder would
            // otherwise guess the format from the content and accept a renamed PNG or JPEG.
            let mut magic = [0u8; 2];
            let n = std::io::Read::read(
                &mut std::fs::File::open(path).map_err(|source| LoadError::Io { path: path.to_path_buf(), source })?,
                &mut magic,
            )
            .map_err(|source| LoadError::Io { path: path.to_path_buf(), source })?;
            if n < 2 || &magic != b"#?" {
                let what = match &magic[..n] {
                    [0x89, b'P'] => " (it looks like a PNG image)",
                    [0xff, 0xd8] => " (it looks like a JPEG image)",
                    _ => "",
                };
                return Err(invalid(format!(
                    "not a Radiance HDR file: it does not start with the signature '#?'{what}"
                )));
            }
            let img = image::ImageReader::open(path)
                .map_err(|source| LoadError::Io { path: path.to_path_buf(), source })?
                .with_guessed_format()
                .map_err(|source| LoadError::Io { path: path.to_path_buf(), source })?
                .decode()
                .map_err(|e| invalid(format!("cannot decode the Radiance HDR image: {e}")))?
                .into_rgb32f();
            let (w, h) = img.dimensions();
            let texels = img.pixels().map(|p| Vec3::new(p.0[0], p.0[1], p.0[2])).collect();
            EnvironmentMap::new(w, h, texels)
        }
        _ => {
            let ext = ext.map_or_else(|| "no extension".to_string(), |e| format!("'.{e}'"));
            return Err(malformed(format!(
                "unsupported environment map format ({ext}); environment maps are OpenEXR (.exr) or Radiance (.hdr) files"
            )));
        }
    };
    // Real maps carry a few slightly negative texels (lossy or half-float encodings): radiance
    // cannot be negative, so such channels (and infinite or NaN ones) become 0, counted.
    let mut map = map;
    let mut fixed = 0;
    for t in &mut map.texels {
        let clean = Vec3::from_array(t.to_array().map(|c| if c.is_finite() && c > 0.0 { c } else { 0.0 }));
        if clean != *t {
            fixed += 1;
        }
        *t = clean;
    }
    map.fixed_texels = fixed;
    Ok(map)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn directions_and_map_coordinates_round_trip() {
        assert!((EnvironmentMap::uv_to_direction(Vec2::new(0.5, 0.5)) - Vec3::NEG_Z).length() < 1e-6);
        assert!((EnvironmentMap::uv_to_direction(Vec2::new(0.75, 0.5)) - Vec3::X).length() < 1e-6);
        assert!((EnvironmentMap::uv_to_direction(Vec2::new(0.3, 0.0)) - Vec3::Y).length() < 1e-6);
        let mut r = pathtracer_math::Pcg32::new(1, 1);
        for _ in 0..1000 {
            let uv = Vec2::new(r.next_f32(), 0.01 + 0.98 * r.next_f32());
            let back = EnvironmentMap::direction_to_uv(EnvironmentMap::uv_to_direction(uv));
            assert!((back - uv).abs().max_element() < 1e-4, "{uv} -> {back}");
        }
    }

    #[test]
    fn lookup_interpolates_and_wraps() {
        let mut t = vec![Vec3::ZERO; 8];
        t[0] = Vec3::ONE; // top-left
        let m = EnvironmentMap::new(4, 2, t);
        // Exactly at the centre of texel (0, 0): its value.
        let d = EnvironmentMap::uv_to_direction(Vec2::new(0.125, 0.25));
        assert!((m.lookup(d) - Vec3::ONE).length() < 1e-4);
        // Half-way to texel (3, 0) across the seam u = 0: half.
        let d = EnvironmentMap::uv_to_direction(Vec2::new(0.0001, 0.25));
        assert!((m.lookup(d).x - 0.5).abs() < 2e-3, "{}", m.lookup(d));
    }
}
