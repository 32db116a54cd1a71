//! `pathtracer compare`: how far an image is from a reference.
use anyhow::{Result, bail};
use clap::Args;
use pathtracer_film::metrics::{mean_luminance, read_exr, rel_mse};
use std::path::PathBuf;

/// Options of `compare`.
#[derive(Args, Debug)]
pub struct CompareArgs {
    /// The image (linear EXR).
    pub image: PathBuf,
    /// The reference (linear EXR, same size).
    pub reference: PathBuf,
}

/// Prints relMSE, relMSE of 8×8 block means and the mean-luminance ratio.
pub fn run(args: &CompareArgs) -> Result<()> {
    let a = read_exr(&args.image).map_err(anyhow::Error::msg)?;
    let b = read_exr(&args.reference).map_err(anyhow::Error::msg)?;
    if (a.width, a.height) != (b.width, b.height) {
        bail!(
            "{} is {}×{} but {} is {}×{}",
            args.image.display(),
            a.width,
            a.height,
            args.reference.display(),
            b.width,
            b.height
        );
    }
    println!(
        "relMSE {:.4e}  relMSE(8×8 blocks) {:.4e}  mean luminance {:.5} / {:.5} = {:.4}",
        rel_mse(&a, &b, 1),
        rel_mse(&a, &b, 8),
        mean_luminance(&a),
        mean_luminance(&b),
        mean_luminance(&a) / mean_luminance(&b)
    );
    Ok(())
}
