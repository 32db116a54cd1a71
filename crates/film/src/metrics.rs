//! Image error metrics, as the reference renders' README defines them.
use crate::Image;
use glam::Vec3;

/// relMSE = mean over pixels and channels of (a − b)² / (b² + 0.01), b the reference; with
/// `block > 1` both images are first averaged over `block × block` tiles (which hides noise and
/// shows bias). Trailing rows and columns that do not fill a block are left out.
///
/// # Panics
/// If the images differ in size or `block` is 0.
#[must_use]
pub fn rel_mse(a: &Image, reference: &Image, block: u32) -> f64 {
    assert_eq!((a.width, a.height), (reference.width, reference.height), "images of different sizes");
    assert!(block > 0);
    let (bw, bh) = (a.width / block, a.height / block);
    let mean = |img: &Image, bx: u32, by: u32| {
        let mut s = Vec3::ZERO;
        for y in by * block..(by + 1) * block {
            for x in bx * block..(bx + 1) * block {
                s += img.get(x, y);
            }
        }
        s / (block * block) as f32
    };
    let mut sum = 0.0f64;
    for by in 0..bh {
        for bx in 0..bw {
            let (p, q) = (mean(a, bx, by), mean(reference, bx, by));
            for k in 0..3 {
                let (x, y) = (f64::from(p[k]), f64::from(q[k]));
                sum += (x - y) * (x - y) / (y * y + 0.01);
            }
        }
    }
    sum / f64::from((bw * bh * 3).max(1))
}

/// Mean luminance (Rec. 709 weights) of an image.
#[must_use]
pub fn mean_luminance(img: &Image) -> f64 {
    img.pixels.iter().map(|&p| f64::from(pathtracer_math::luminance(p))).sum::<f64>() / img.pixels.len().max(1) as f64
}

/// Reads the RGB channels of the first layer of an OpenEXR file.
///
/// # Errors
/// The decoder's message.
pub fn read_exr(path: &std::path::Path) -> Result<Image, String> {
    let img = exr::prelude::read_first_rgba_layer_from_file(
        path,
        |res, _| (res.width(), vec![Vec3::ZERO; res.width() * res.height()]),
        |(w, px): &mut (usize, Vec<Vec3>), pos, (r, g, b, _a): (f32, f32, f32, f32)| {
            px[pos.y() * *w + pos.x()] = Vec3::new(r, g, b);
        },
    )
    .map_err(|e| format!("{}: {e}", path.display()))?;
    let size = img.layer_data.size;
    Ok(Image { width: size.width() as u32, height: size.height() as u32, pixels: img.layer_data.channel_data.pixels.1 })
}

/// Reads the RGB channels of one layer of a (single-part) OpenEXR file as this project writes
/// them: `R`, `G`, `B` for `layer = ""`, else `layer.R`, `layer.G`, `layer.B` (e.g. `raw`,
/// `albedo`, `normal`, `depth`).
///
/// # Errors
/// The decoder's message, or which channel is missing or not 32-bit float.
pub fn read_exr_layer(path: &std::path::Path, layer: &str) -> Result<Image, String> {
    use exr::prelude::FlatSamples;
    let img = exr::prelude::read_all_flat_layers_from_file(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let part = img.layer_data.first().ok_or_else(|| format!("{}: no image data", path.display()))?;
    let size = part.size;
    let list = &part.channel_data.list;
    let mut chans = Vec::with_capacity(3);
    for c in ["R", "G", "B"] {
        let name = if layer.is_empty() { c.to_string() } else { format!("{layer}.{c}") };
        let ch = list
            .iter()
            .find(|ch| ch.name.to_string() == name)
            .ok_or_else(|| format!("{}: no channel {name}", path.display()))?;
        match &ch.sample_data {
            FlatSamples::F32(v) => chans.push(v),
            _ => return Err(format!("{}: channel {name} is not 32-bit float", path.display())),
        }
    }
    let pixels = (0..size.area()).map(|i| Vec3::new(chans[0][i], chans[1][i], chans[2][i])).collect();
    Ok(Image { width: size.width() as u32, height: size.height() as u32, pixels })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rel_mse_of_known_images() {
        let b = Image { width: 2, height: 2, pixels: vec![Vec3::splat(1.0); 4] };
        let mut a = b.clone();
        assert_eq!(rel_mse(&a, &b, 1), 0.0);
        a.pixels[0] = Vec3::splat(2.0);
        // One pixel of four off by 1 in every channel: (1/1.01)/4.
        assert!((rel_mse(&a, &b, 1) - 0.25 / 1.01).abs() < 1e-12);
        // Blocks of 2: the mean is off by 0.25: 0.0625/1.01.
        assert!((rel_mse(&a, &b, 2) - 0.0625 / 1.01).abs() < 1e-12);
        assert!((mean_luminance(&b) - 1.0).abs() < 1e-6);
    }
}
