//! Renders a scene with the library alone — the way to embed the renderer in a program:
//!
//! ```sh
//! cargo run --release --example render -- scenes/cornell.dae cornell.exr [SPP]
//! ```
use pathtracer_pipeline::{Job, JobDesc, OutputDesc};
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let (Some(scene), Some(out)) = (args.next(), args.next()) else {
        eprintln!("usage: render SCENE OUT.exr [SPP]");
        std::process::exit(2);
    };
    let spp = args.next().map(|s| s.parse()).transpose()?.unwrap_or(16);
    let desc = JobDesc {
        scene: scene.into(),
        spp: Some(spp),
        resolution: Some([480, 360]),
        output: OutputDesc { path: Some(out.into()), ..OutputDesc::default() },
        ..JobDesc::default()
    };
    let mut job = Job::prepare(desc)?;
    for w in &job.warnings {
        eprintln!("warning: {w}");
    }
    // Progress comes after every tile; say something once per finished pass.
    let passes = AtomicU32::new(0);
    let progress = |p: &pathtracer_pipeline::Progress| {
        if passes.swap(p.passes, Ordering::Relaxed) != p.passes {
            eprintln!("pass {}: {} samples per pixel", p.passes, p.spp_done);
        }
    };
    let stats = job.run(&progress, &AtomicBool::new(false))?;
    let written = job.write()?;
    eprintln!("{} rays in {:.2} s; wrote {}", stats.counters.rays, stats.time.as_secs_f64(), written.image.display());
    Ok(())
}
