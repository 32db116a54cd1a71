//! Options that choose how the BVH is built, shared by every subcommand.
use clap::{Args, ValueEnum};
use pathtracer_accel::{BuildOptions, SplitMethod};

/// The split heuristic on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum BvhKind {
    /// Middle of the longest centroid axis (median element when that fails).
    Midpoint,
    /// Binned surface area heuristic.
    Sah,
    /// Binned SAH with spatial splits (SBVH): may cut triangles; faster to trace on meshes of
    /// long or large triangles, slower to build, up to 25 % more primitive references.
    Sbvh,
}

/// `--bvh`, `--bvh-buckets`, `--bvh-leaf-size`.
#[derive(Args, Clone, Debug)]
pub struct BvhArgs {
    /// BVH builder.
    #[arg(long = "bvh", value_enum, default_value_t = BvhKind::Sah)]
    pub bvh: BvhKind,
    /// SAH buckets per axis.
    #[arg(long = "bvh-buckets", value_name = "B", default_value_t = 16, value_parser = clap::value_parser!(u32).range(2..=256))]
    pub buckets: u32,
    /// Most primitives per leaf.
    #[arg(long = "bvh-leaf-size", value_name = "N", default_value_t = 8, value_parser = clap::value_parser!(u32).range(1..=8))]
    pub leaf_size: u32,
}

impl BvhArgs {
    /// The build options these flags ask for.
    pub fn options(&self) -> BuildOptions {
        BuildOptions {
            split: match self.bvh {
                BvhKind::Midpoint => SplitMethod::Midpoint,
                BvhKind::Sah => SplitMethod::Sah,
                BvhKind::Sbvh => SplitMethod::Sbvh,
            },
            buckets: self.buckets as usize,
            max_leaf_size: self.leaf_size as usize,
        }
    }
}
