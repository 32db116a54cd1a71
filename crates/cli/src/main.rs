//! `pathtracer`: the command line. CS184's flags (`-s -l -m -t -r -f …`) with long names, plus
//! the `info`, `bench`, `rays`, `compare` and `view` subcommands.
//!
//! Run `pathtracer --help` for the options.
// `!(x > 0.0)` is how this crate rejects NaN along with the out-of-range values: keep it.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod bench;
mod bvh_args;
mod compare;
mod info;
mod merge_cmd;
mod mesh_input;
mod rays_cmd;
mod render_cmd;
mod view_cmd;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// A physically based path tracer that reads CS184 PathTracer scenes (COLLADA `.dae`).
///
/// The flags are those of CS184's `pathtracer`; each also has a long name. Without `-f`, the
/// image is written to `<scene name>.png` in the current directory. PNG output is sRGB-encoded
/// 8-bit; EXR output is linear 32-bit float.
#[derive(Parser, Debug)]
#[command(
    name = "pathtracer",
    version,
    about,
    after_help = render_cmd::AFTER_HELP,
    args_conflicts_with_subcommands = true,
    subcommand_negates_reqs = true
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    render: render_cmd::RenderArgs,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Print a scene's counts and its BVH's statistics (build time, nodes, depth, leaf sizes,
    /// SAH cost, memory per primitive).
    Info(info::InfoArgs),
    /// Measure ray-query throughput on a ray set (shared/formats/rays.md).
    Bench(bench::BenchArgs),
    /// Write the primary, diffuse and shadow ray sets of a mesh (shared/formats/rays.md).
    Rays(rays_cmd::RaysArgs),
    /// Compare an EXR image with a reference: relMSE, relMSE of 8×8 block means, mean luminance.
    Compare(compare::CompareArgs),
    /// Merge renders of one scene and settings with disjoint sample ranges (`--sample-offset`)
    /// into one film: `pathtracer merge -o OUT.exr IN.exr…`.
    Merge(merge_cmd::MergeArgs),
    /// Open an interactive viewer in the browser: a local web server streaming the progressive
    /// render, with camera moves, settings, the BVH, AOVs and the sample-rate map.
    View(view_cmd::ViewArgs),
}

fn main() -> ExitCode {
    let matches = <Cli as clap::CommandFactory>::command().get_matches();
    let cli = match <Cli as clap::FromArgMatches>::from_arg_matches(&matches) {
        Ok(c) => c,
        Err(e) => e.exit(),
    };
    let given = |id: &str| matches.value_source(id) == Some(clap::parser::ValueSource::CommandLine);
    let mut cli = cli;
    let result = match &cli.command {
        None => render_cmd::prepare(&mut cli.render).and_then(|()| render_cmd::run(&cli.render, &given)),
        Some(Command::Info(a)) => info::run(a),
        Some(Command::Bench(a)) => bench::run(a),
        Some(Command::Rays(a)) => rays_cmd::run(a),
        Some(Command::Compare(a)) => compare::run(a),
        Some(Command::Merge(a)) => merge_cmd::run(a),
        Some(Command::View(a)) => view_cmd::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", message(&e));
            ExitCode::from(2)
        }
    }
}

/// The error and its causes, `: `-separated (as `{:#}` prints them), leaving out a cause whose
/// text is already in the message: the scene and film errors print their OS error themselves.
fn message(e: &anyhow::Error) -> String {
    let mut out = e.to_string();
    for cause in e.chain().skip(1) {
        let cause = cause.to_string();
        if !out.contains(&cause) {
            out.push_str(": ");
            out.push_str(&cause);
        }
    }
    out
}
