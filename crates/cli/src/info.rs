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
    let tris = scene.triangle_count();
    let prims = tris + scene.spheres.len();
    println!("scene       {}", args.scene.display());
    println!("triangles   {tris}");
    println!("spheres     {}", scene.spheres.len());
    let mut kinds: Vec<&str> = scene.lights.iter().map(|l| l.kind_name()).collect();
    kinds.sort_unstable();
    println!("lights      {} ({})", scene.lights.len(), kinds.join(", "));
    println!("materials   {}", scene.materials.len());
    println!("camera      {}", if scene.camera.is_some() { "yes" } else { "no" });
    let b = scene.bounds();
    println!("bounds      {:?} .. {:?}", b.min.to_array(), b.max.to_array());
    println!("load        {:.2} ms", load.as_secs_f64() * 1e3);
    println!("bvh         {:?}, {} buckets, leaf size ≤ {}", args.bvh.bvh, args.bvh.buckets, args.bvh.leaf_size);
    println!("build       {:.2} ms", build.as_secs_f64() * 1e3);
    println!("nodes       {} ({} leaves)", s.nodes, s.leaves);
    println!("depth       {}", s.max_depth);
    let hist: Vec<String> =
        s.leaf_size_histogram.iter().enumerate().filter(|(_, n)| **n > 0).map(|(k, n)| format!("{k}:{n}")).collect();
    println!("leaf sizes  {}", hist.join(" "));
    println!("SAH cost    {:.3} (C_trav = 1, C_isect = 1, relative to the root's area)", s.sah_cost);
    let per = |b: usize| b as f64 / prims.max(1) as f64;
    println!(
        "memory      {:.1} bytes/primitive: BVH nodes {:.1} + primitive data {:.1} ({} primitives)",
        per(s.node_bytes + s.prim_bytes),
        per(s.node_bytes),
        per(s.prim_bytes),
        prims
    );
    Ok(())
}
