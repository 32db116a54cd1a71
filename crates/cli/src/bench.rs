//! `pathtracer bench`: ray-query throughput on the ray sets of `shared/formats/rays.md`.
use crate::bvh_args::BvhArgs;
use crate::mesh_input;
use anyhow::{Context, Result, bail};
use clap::Args;
use pathtracer_accel::rayset::{self, HitRecord, NO_HIT};
use pathtracer_accel::{Bvh, Shape, SimdPath};
use pathtracer_math::Ray;
use rayon::prelude::*;
use std::path::PathBuf;
use std::time::Instant;

/// Options of `bench`.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// The triangles: a `.tris` file, a PLY, or a CS184 `.dae` (taken in the canonical order of
    /// rays.md, so primitive indices match the ray sets made from it).
    #[arg(long)]
    pub mesh: PathBuf,
    /// The rays (`.rays`).
    #[arg(long)]
    pub rays: PathBuf,
    /// Write the results here (`.hits`).
    #[arg(long, value_name = "OUT")]
    pub hits: Option<PathBuf>,
    /// Compare the results with this reference `.hits` file and report the agreement.
    #[arg(long, value_name = "HITS")]
    pub reference: Option<PathBuf>,
    /// Occlusion queries (any hit) instead of closest hit.
    #[arg(long)]
    pub occlusion: bool,
    /// Threads tracing rays (the build always uses every core).
    #[arg(short = 't', long, default_value_t = 1)]
    pub threads: usize,
    /// Timed passes over all rays; the median is reported.
    #[arg(long, default_value_t = 5)]
    pub passes: usize,
    /// Print one JSON object on the last line.
    #[arg(long)]
    pub json: bool,
    /// The traversal kernels: the best this CPU has, or one path named for a comparison (every
    /// path returns the same hits); a path this CPU cannot run is an error.
    #[arg(long, value_enum, default_value_t = SimdChoice::Auto)]
    pub simd: SimdChoice,
    #[command(flatten)]
    pub bvh: BvhArgs,
}

/// `--simd`: which of the traversal's SIMD paths ([`SimdPath`]) the queries run on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum SimdChoice {
    /// The best path this CPU supports ([`SimdPath::detect`]).
    Auto,
    /// SSE2 (x86-64) or portable scalar code.
    Baseline,
    /// AVX2 kernels.
    Avx2,
    /// AVX-512 kernels.
    Avx512,
}

impl SimdChoice {
    /// The path asked for (`None`: whatever the build chose).
    fn path(self) -> Option<SimdPath> {
        match self {
            Self::Auto => None,
            Self::Baseline => Some(SimdPath::Baseline),
            Self::Avx2 => Some(SimdPath::Avx2),
            Self::Avx512 => Some(SimdPath::Avx512),
        }
    }
}

/// The command-line name of `path`.
fn simd_name(path: SimdPath) -> &'static str {
    match path {
        SimdPath::Baseline => "baseline",
        SimdPath::Avx2 => "avx2",
        SimdPath::Avx512 => "avx512",
    }
}

/// Traces every ray into its record of `out` (as long as `rays`).
fn trace(bvh: &Bvh, rays: &[Ray], occlusion: bool, out: &mut [HitRecord]) {
    // Runs of at least this many rays per task, each written in place. `out` is allocated and
    // first written before the timed passes and kept across them, as tinybvh_bench keeps its
    // arrays, so that no pass allocates or maps memory (with a fresh vector per pass, 6 MB on
    // the 786k-ray sets, glibc mostly reused the freed one: ~150 page faults a pass).
    const CHUNK: usize = 1024;
    out.par_iter_mut().zip(rays.par_iter()).with_min_len(CHUNK).for_each(|(o, r)| {
        *o = if occlusion {
            // Only the flag is meaningful for an occlusion query (rays.md).
            if bvh.occluded(r) { HitRecord { t: 0.0, prim: 0 } } else { HitRecord { t: f32::INFINITY, prim: NO_HIT } }
        } else {
            bvh.intersect(r)
                .map_or(HitRecord { t: f32::INFINITY, prim: NO_HIT }, |h| HitRecord { t: h.t, prim: h.prim })
        };
    });
}

/// Nanoseconds the calling thread has run on a CPU (Linux: `/proc/thread-self/schedstat`);
/// `None` elsewhere. On a shared machine this is much steadier than wall time.
fn thread_cpu_ns() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    s.split_whitespace().next()?.parse().ok()
}

/// Agreement of `got` with `want` in the sense of rays.md.
pub struct Agreement {
    /// Rays compared.
    pub rays: usize,
    /// Same hit/miss (occlusion flag) answer.
    pub flag: usize,
    /// Same primitive (closest hit; both misses count).
    pub prim: usize,
    /// Distances agree: both miss, or |t − t_ref| ≤ 1e-4·t_ref.
    pub t: usize,
}

/// Compares two result sets.
pub fn compare(got: &[HitRecord], want: &[HitRecord]) -> Agreement {
    let mut a = Agreement { rays: want.len(), flag: 0, prim: 0, t: 0 };
    for (g, w) in got.iter().zip(want) {
        let (gh, wh) = (g.prim != NO_HIT, w.prim != NO_HIT);
        a.flag += usize::from(gh == wh);
        a.prim += usize::from(g.prim == w.prim);
        a.t += usize::from((!gh && !wh) || (gh && wh && (g.t - w.t).abs() <= 1e-4 * w.t));
    }
    a
}

/// Runs the benchmark.
pub fn run(args: &BenchArgs) -> Result<()> {
    if args.threads == 0 || args.passes == 0 {
        bail!("--threads and --passes must be at least 1");
    }
    if let Some(path) = args.simd.path()
        && !path.is_supported()
    {
        bail!("--simd {}: this CPU cannot run that path (it has {})", simd_name(path), simd_name(SimdPath::detect()));
    }
    let mesh = mesh_input::load(&args.mesh)?;
    let rays = rayset::read_rays(&args.rays)?;
    let shapes: Vec<Shape> = mesh.tris.iter().map(|t| Shape::Triangle(*t)).collect();
    let t0 = Instant::now();
    let mut bvh = Bvh::build(&shapes, &args.bvh.options());
    let build_ms = t0.elapsed().as_secs_f64() * 1e3;
    if let Some(path) = args.simd.path() {
        // Checked before the inputs are read, so this cannot fail here.
        let ok = bvh.set_simd_path(path);
        debug_assert!(ok);
    }
    let simd = simd_name(bvh.simd_path());

    let pool = rayon::ThreadPoolBuilder::new().num_threads(args.threads).build().context("cannot start threads")?;
    let mut times = Vec::with_capacity(args.passes);
    let mut cpu_times = Vec::with_capacity(args.passes);
    // Written once before the passes (untimed), so that no pass pays for its first touch.
    let mut hits = vec![HitRecord { t: f32::NAN, prim: NO_HIT }; rays.len()];
    for _ in 0..args.passes {
        let t = Instant::now();
        let cpu = pool.install(|| {
            // With one thread every chunk runs on this worker, so its CPU time is the pass's.
            let c0 = thread_cpu_ns();
            trace(&bvh, &rays, args.occlusion, &mut hits);
            c0.zip(thread_cpu_ns()).map(|(a, b)| b.saturating_sub(a) as f64 * 1e-9)
        });
        times.push(t.elapsed().as_secs_f64());
        if let (1, Some(c)) = (args.threads, cpu) {
            cpu_times.push(c);
        }
    }
    times.sort_by(f64::total_cmp);
    cpu_times.sort_by(f64::total_cmp);
    let median = times[times.len() / 2];
    let mrays = rays.len() as f64 / median / 1e6;
    // One thread only: the tracing thread's CPU time (steadier than wall time when other work
    // shares the cores).
    let cpu_mrays = (cpu_times.len() == args.passes)
        .then(|| rays.len() as f64 / cpu_times[cpu_times.len() / 2] / 1e6)
        .filter(|m| m.is_finite());
    let query = if args.occlusion { "occlusion" } else { "closest" };
    let hit_count = hits.iter().filter(|h| h.prim != NO_HIT).count();
    println!(
        "{}: {} triangles, BVH {:?} built in {build_ms:.1} ms; {} {query} rays ({} hit), {} thread(s), {simd} kernels: {mrays:.2} Mrays/s (median of {} passes, {:.1} ms)",
        args.mesh.display(),
        mesh.tris.len(),
        args.bvh.bvh,
        rays.len(),
        hit_count,
        args.threads,
        args.passes,
        median * 1e3
    );
    if let Some(c) = cpu_mrays {
        println!("CPU time of the tracing thread: {c:.2} Mrays/s (median of {} passes)", args.passes);
    }
    if let Some(out) = &args.hits {
        rayset::write_hits(out, &hits)?;
    }
    let mut agreement = None;
    if let Some(r) = &args.reference {
        let want = rayset::read_hits(r)?;
        if want.len() != hits.len() {
            bail!("{}: {} records for {} rays", r.display(), want.len(), hits.len());
        }
        let a = compare(&hits, &want);
        let pct = |n: usize| 100.0 * n as f64 / a.rays.max(1) as f64;
        if args.occlusion {
            println!("agreement with {}: occlusion {:.3} %", r.display(), pct(a.flag));
        } else {
            println!(
                "agreement with {}: hit/miss {:.3} %, primitive {:.3} %, distance {:.3} %",
                r.display(),
                pct(a.flag),
                pct(a.prim),
                pct(a.t)
            );
        }
        agreement = Some(if args.occlusion { pct(a.flag) } else { pct(a.prim) });
    }
    if args.json {
        let esc = |s: String| s.replace('\\', "\\\\").replace('"', "\\\"");
        println!(
            "{{\"mesh\":\"{}\",\"triangles\":{},\"build_ms\":{build_ms:.3},\"rays\":{},\"query\":\"{query}\",\"threads\":{},\"simd\":\"{simd}\",\"mrays_per_s\":{mrays:.4}{}{}}}",
            esc(args.mesh.display().to_string()),
            mesh.tris.len(),
            rays.len(),
            args.threads,
            agreement.map_or(String::new(), |a| format!(",\"agreement_pct\":{a:.4}")),
            cpu_mrays.map_or(String::new(), |c| format!(",\"cpu_mrays_per_s\":{c:.4}"))
        );
    }
    Ok(())
}
