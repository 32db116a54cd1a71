//! Tone mapping: the last step of [`apply`](crate::apply), from scene-referred linear radiance
//! to display-referred linear values in [0, 1] (the sRGB transfer function and 8-bit
//! quantisation follow in [`encode_srgb8`](crate::encode_srgb8), which clamps).
//!
//! Every curve is applied **per RGB channel** (no luminance coupling), maps 0 → 0, is
//! monotonically non-decreasing, and treats negative and NaN inputs as 0 (except
//! [`Tonemap::Clamp`], the identity, which leaves everything to the encoder).
//!
//! * [`Tonemap::Clamp`] — the identity here; values above 1 are clipped at 8-bit encoding
//!   (EXR output keeps them). The default, so that an unprocessed render is unchanged.
//! * [`Tonemap::Reinhard`] — the *simple* Reinhard operator `x / (1 + x)` (Reinhard, Stark,
//!   Shirley and Ferwerda, "Photographic Tone Reproduction for Digital Images", SIGGRAPH 2002,
//!   eq. 3), **not** the extended white-point version (eq. 4) and not luminance-based: applied to
//!   each channel it can never exceed 1, and saturated highlights desaturate towards white
//!   much as film does. Mid-grey 0.18 maps to 0.153; 1 maps to 0.5.
//! * [`Tonemap::Aces`] — Krzysztof Narkowicz's fitted ACES filmic curve ("ACES Filmic Tone
//!   Mapping Curve", 2016-01-06, knarkowicz.wordpress.com), a rational fit of ACES RRT+ODT
//!   (Rec.709, gamma removed), **not** Stephen Hill's RRT+ODT matrix fit:
//!   `f(x) = x(2.51x + 0.03) / (x(2.43x + 0.59) + 0.14)`, clamped to [0, 1].
//!   It is pre-exposed (1 → 0.80; the "original" ACES exposure would be `f(0.6x)`, i.e.
//!   `--exposure -0.737`), has a toe (slope 0.21 at 0) and a shoulder reaching 1 at x ≈ 7.25.
//!   Its derivative's numerator is `1.408x² + 0.7028x + 0.0042 > 0`, so it is monotonic.
use std::fmt;
use std::str::FromStr;

use glam::Vec3;

/// A tone curve (see the [module docs](self) for the formulas and sources).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Tonemap {
    /// Identity; clipping happens at 8-bit encoding.
    #[default]
    Clamp,
    /// Simple Reinhard `x / (1 + x)` per channel.
    Reinhard,
    /// Narkowicz's fitted ACES filmic curve per channel, clamped to [0, 1].
    Aces,
}

impl Tonemap {
    /// The names the CLI accepts, in order.
    pub const NAMES: [&'static str; 3] = ["clamp", "reinhard", "aces"];

    /// Tone-maps one linear RGB value.
    #[must_use]
    #[inline]
    pub fn map(self, c: Vec3) -> Vec3 {
        match self {
            Self::Clamp => c,
            Self::Reinhard => Vec3::new(reinhard(c.x), reinhard(c.y), reinhard(c.z)),
            Self::Aces => Vec3::new(aces_narkowicz(c.x), aces_narkowicz(c.y), aces_narkowicz(c.z)),
        }
    }

    /// The CLI name of this curve.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Clamp => "clamp",
            Self::Reinhard => "reinhard",
            Self::Aces => "aces",
        }
    }
}

impl fmt::Display for Tonemap {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Tonemap {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        parse_tonemap(s)
    }
}

/// Parses `--tonemap clamp|reinhard|aces` (case-insensitive, surrounding blanks ignored).
///
/// # Errors
/// A message naming the accepted values.
pub fn parse_tonemap(s: &str) -> Result<Tonemap, String> {
    match s.trim().to_ascii_lowercase().as_str() {
        "clamp" => Ok(Tonemap::Clamp),
        "reinhard" => Ok(Tonemap::Reinhard),
        "aces" => Ok(Tonemap::Aces),
        _ => Err(format!("--tonemap: unknown tone curve '{s}' (expected one of: {})", Tonemap::NAMES.join(", "))),
    }
}

/// Simple Reinhard (2002, eq. 3): `x / (1 + x)` for `x ≥ 0`; negative and NaN inputs give 0.
#[must_use]
#[inline]
pub fn reinhard(x: f32) -> f32 {
    let x = x.max(0.0); // NaN.max(0) = 0
    if x == f32::INFINITY { 1.0 } else { x / (1.0 + x) }
}

/// Narkowicz's fitted ACES filmic curve (2016), clamped to [0, 1]; negative and NaN inputs
/// give 0, +∞ gives 1.
#[must_use]
#[inline]
pub fn aces_narkowicz(x: f32) -> f32 {
    const A: f32 = 2.51;
    const B: f32 = 0.03;
    const C: f32 = 2.43;
    const D: f32 = 0.59;
    const E: f32 = 0.14;
    let x = x.max(0.0);
    if x > 1.0e6 {
        return 1.0; // f(7.25) already reaches 1; avoids ∞/∞
    }
    ((x * (A * x + B)) / (x * (C * x + D) + E)).clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn samples() -> Vec<f32> {
        // 0, then a geometric ramp from 1e-4 to 1e6.
        std::iter::once(0.0).chain((0..=400).map(|i| 1.0e-4 * 10f32.powf(i as f32 / 40.0))).collect()
    }

    #[test]
    fn tone_curves_map_zero_to_zero_and_are_monotonic() {
        for t in [Tonemap::Clamp, Tonemap::Reinhard, Tonemap::Aces] {
            assert_eq!(t.map(Vec3::ZERO), Vec3::ZERO, "{t}");
            let xs = samples();
            for pair in xs.windows(2) {
                let (a, b) = (t.map(Vec3::splat(pair[0])).x, t.map(Vec3::splat(pair[1])).x);
                assert!(b >= a, "{t}: f({}) = {a} > f({}) = {b}", pair[0], pair[1]);
            }
        }
    }

    #[test]
    fn reinhard_and_aces_stay_in_the_unit_interval() {
        for x in samples().into_iter().chain([1.0e30, f32::MAX, f32::INFINITY]) {
            for (name, y) in [("reinhard", reinhard(x)), ("aces", aces_narkowicz(x))] {
                assert!((0.0..=1.0).contains(&y), "{name}({x}) = {y}");
            }
        }
        assert_eq!(aces_narkowicz(1.0e6), 1.0);
        assert_eq!(reinhard(f32::INFINITY), 1.0);
        assert!(reinhard(1.0e6) > 0.999);
    }

    #[test]
    fn curves_have_their_published_values() {
        assert_eq!(reinhard(1.0), 0.5);
        assert!((reinhard(0.18) - 0.18 / 1.18).abs() < 1e-7);
        // Narkowicz: "1 on input maps to ~0.8 on output".
        assert!((aces_narkowicz(1.0) - 2.54 / 3.16).abs() < 1e-6);
        assert!((aces_narkowicz(1.0) - 0.8).abs() < 0.01);
        assert_eq!(aces_narkowicz(8.0), 1.0);
        assert!(aces_narkowicz(7.0) < 1.0);
        assert_eq!(Tonemap::Clamp.map(Vec3::new(3.0, -1.0, 0.5)), Vec3::new(3.0, -1.0, 0.5));
    }

    #[test]
    fn bad_inputs_map_to_black() {
        for f in [reinhard, aces_narkowicz] {
            assert_eq!(f(-2.0), 0.0);
            assert_eq!(f(f32::NAN), 0.0);
            assert_eq!(f(f32::NEG_INFINITY), 0.0);
        }
    }

    #[test]
    fn tonemap_names_parse() {
        assert_eq!(parse_tonemap("clamp"), Ok(Tonemap::Clamp));
        assert_eq!(parse_tonemap(" Reinhard "), Ok(Tonemap::Reinhard));
        assert_eq!("ACES".parse::<Tonemap>(), Ok(Tonemap::Aces));
        for t in [Tonemap::Clamp, Tonemap::Reinhard, Tonemap::Aces] {
            assert_eq!(t.to_string().parse::<Tonemap>(), Ok(t));
        }
        let e = parse_tonemap("filmic").unwrap_err();
        assert!(e.contains("'filmic'") && e.contains("clamp, reinhard, aces"), "{e}");
        assert!(parse_tonemap("").is_err());
    }
}
