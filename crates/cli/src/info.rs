//! `pathtracer info SCENE`: what a scene holds and what its BVH looks like.
use crate::bvh_args::BvhArgs;
use anyhow::Result;
use clap::Args;
use pathtracer_render::SceneGeometry;
use std::path::PathBuf;
use std::time::Instant;

/// Options of `info`.
#[derive(Args, Debug)]
pub struct InfoArgs {
    /// The scene file (`.dae`, `.ply`).
    pub scene: PathBuf,
    #[command(flatten)]
    pub bvh: BvhArgs,
}

/// Prints the scene's counts and BVH statistics.
pub fn run(args: &InfoArgs) -> Result<()> {
    let t0 = Instant::now();
    let scene = pathtracer_scene::load(&args.scene)?;
    let load = t0.elapsed();
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
    let t1 = Instant::now();
    let geometry = SceneGeometry::new(&scene, &args.bvh.options(), Vec::new(), Vec::new());
    let build = t1.elapsed();
    let s = geometry.bvh().stats();
    let mut out = String::new();
    macro_rules! outln {
        ($o:expr, $($arg:tt)*) => {{
            use std::fmt::Write as _;
            let _ = writeln!($o, $($arg)*);
        }};
    }
    let tris = scene.triangle_count();
    let prims = tris + scene.spheres.len();
    outln!(out, "scene       {}", args.scene.display());
    outln!(out, "triangles   {tris}");
    outln!(out, "spheres     {}", scene.spheres.len());
    let mut kinds: Vec<&str> = scene.lights.iter().map(|l| l.kind_name()).collect();
    kinds.sort_unstable();
    outln!(out, "lights      {} ({})", scene.lights.len(), kinds.join(", "));
    outln!(out, "materials   {}", scene.materials.len());
    outln!(out, "camera      {}", if scene.camera.is_some() { "yes" } else { "no" });
    let b = scene.bounds();
    outln!(out, "bounds      {:?} .. {:?}", b.min.to_array(), b.max.to_array());
    outln!(out, "load        {:.2} ms", load.as_secs_f64() * 1e3);
    outln!(out, "bvh         {:?}, {} buckets, leaf size ≤ {}", args.bvh.bvh, args.bvh.buckets, args.bvh.leaf_size);
    outln!(out, "build       {:.2} ms", build.as_secs_f64() * 1e3);
    outln!(out, "nodes       {} ({} leaves)", s.nodes, s.leaves);
    if s.prims != prims {
        // Spatial splits store some primitives in several leaves (invalid ones in none).
        outln!(
            out,
            "references  {} in the leaves ({:.3} per primitive)",
            s.prims,
            s.prims as f64 / prims.max(1) as f64
        );
    }
    outln!(out, "depth       {}", s.max_depth);
    let hist: Vec<String> =
        s.leaf_size_histogram.iter().enumerate().filter(|(_, n)| **n > 0).map(|(k, n)| format!("{k}:{n}")).collect();
    outln!(out, "leaf sizes  {}", hist.join(" "));
    outln!(out, "SAH cost    {:.3} (C_trav = 1, C_isect = 1, relative to the root's area)", s.sah_cost);
    outln!(
        out,
        "build cost  {:.3} (the collapse's weights: 1 per 8-wide node; a leaf 1 per group of up to 4, 1.5 per group of 5 to 8, + 0.05 per primitive)",
        s.collapse_cost
    );
    let per = |b: usize| b as f64 / prims.max(1) as f64;
    outln!(
        out,
        "memory      {:.1} bytes/primitive: BVH nodes {:.1} + primitive data {:.1} ({} primitives)",
        per(s.node_bytes + s.prim_bytes),
        per(s.node_bytes),
        per(s.prim_bytes),
        prims
    );
    // A closed pipe (`| head`) is not an error worth a panic.
    use std::io::Write as _;
    match std::io::stdout().lock().write_all(out.as_bytes()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e.into()),
        _ => Ok(()),
    }
}
