//! `pathtracer merge`: join renders of one job with disjoint sample ranges.
use anyhow::Result;
use clap::Args;
use std::path::PathBuf;

/// Options of `merge`.
#[derive(Args, Debug)]
pub struct MergeArgs {
    /// The merged film (an `.exr` file).
    #[arg(short = 'o', long = "output", value_name = "OUT.exr")]
    pub output: PathBuf,
    /// The parts: EXR files this program wrote for the same scene and settings, with
    /// disjoint sample ranges (`--sample-offset`), each complete.
    #[arg(required = true, value_name = "IN.exr")]
    pub inputs: Vec<PathBuf>,
}

/// Merges the parts and says what the result holds.
pub fn run(args: &MergeArgs) -> Result<()> {
    let film = pathtracer_pipeline::merge_files(&args.inputs, &args.output)?;
    eprintln!(
        "merged {} films: samples {} ({} per pixel); wrote {}",
        args.inputs.len(),
        film.meta.ranges_text(),
        film.meta.total_samples(),
        args.output.display()
    );
    Ok(())
}
