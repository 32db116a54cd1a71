//! Development tool: build a BVH over a `.tris` file (shared/formats/rays.md) and trace a `.rays`
//! file on one thread, printing the build time, throughput, work per ray and the agreement with
//! a `.hits` reference.
//!
//! `cargo run --release -p pathtracer-accel --example rayset -- MESH.tris RAYS.rays [HITS.hits] [--occlusion] [--passes N] [--builds N] [--build-only] [--twice] [--midpoint | --sbvh]`
//!
//! `--twice` traces each ray twice in a row and counts both: the second trace finds the
//! ray's nodes and triangles in the caches, so the throughput against a run without it shows
//! how much of a trace is spent waiting for memory: with the throughputs `once` and `twice` in
//! rays per second, a warm trace takes `2/twice − 1/once` seconds, a cold one `1/once`.
//!
//! Times are the process CPU time where available (Linux: `CLOCK_PROCESS_CPUTIME_ID`; with `RAYON_NUM_THREADS=1` that is one thread), so that
//! the figures on a loaded, shared machine are not diluted by time slicing; else wall time.
//! `--build-only` stops after the builds (for `perf stat` on the builder; with
//! `RAYON_NUM_THREADS=1` for one thread).
use pathtracer_accel::rayset::{NO_HIT, read_hits, read_rays, read_tris};
use pathtracer_accel::{BuildOptions, Bvh, Shape, SplitMethod, TraversalCounters};
use std::path::Path;

/// Seconds of CPU time used by this process (wall time off Linux).
fn now() -> f64 {
    #[cfg(target_os = "linux")]
    {
        #[repr(C)]
        struct Timespec {
            sec: i64,
            nsec: i64,
        }
        unsafe extern "C" {
            fn clock_gettime(clock: i32, ts: *mut Timespec) -> i32;
        }
        const CLOCK_PROCESS_CPUTIME_ID: i32 = 2;
        let mut ts = Timespec { sec: 0, nsec: 0 };
        // SAFETY: `ts` is a valid `struct timespec` (64-bit Linux layout) to write to.
        if unsafe { clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &mut ts) } == 0 {
            return ts.sec as f64 + ts.nsec as f64 * 1e-9;
        }
    }
    static START: std::sync::OnceLock<std::time::Instant> = std::sync::OnceLock::new();
    START.get_or_init(std::time::Instant::now).elapsed().as_secs_f64()
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let occlusion = args.iter().any(|a| a == "--occlusion");
    let twice = args.iter().any(|a| a == "--twice");
    let opts = if args.iter().any(|a| a == "--midpoint") {
        BuildOptions { split: SplitMethod::Midpoint, ..BuildOptions::default() }
    } else if args.iter().any(|a| a == "--sbvh") {
        BuildOptions { split: SplitMethod::Sbvh, ..BuildOptions::default() }
    } else {
        BuildOptions::default()
    };
    let passes = args.iter().position(|a| a == "--passes").map_or(3, |i| args[i + 1].parse().unwrap());
    let nbuilds: usize = args.iter().position(|a| a == "--builds").map_or(5, |i| args[i + 1].parse().unwrap());
    let files: Vec<&String> = args
        .iter()
        .enumerate()
        .filter(|(i, a)| !a.starts_with("--") && (*i == 0 || (args[i - 1] != "--passes" && args[i - 1] != "--builds")))
        .map(|(_, a)| a)
        .collect();
    let or_exit = |e: pathtracer_accel::rayset::RaySetError| -> ! {
        eprintln!("{e}");
        std::process::exit(1)
    };
    let shapes: Vec<Shape> =
        read_tris(Path::new(files[0])).unwrap_or_else(|e| or_exit(e)).into_iter().map(Shape::Triangle).collect();
    let rays = read_rays(Path::new(files[1])).unwrap_or_else(|e| or_exit(e));
    let mut builds = Vec::new();
    let mut bvh = Bvh::default();
    for _ in 0..nbuilds {
        let t = now();
        bvh = Bvh::build(&shapes, &opts);
        builds.push((now() - t) * 1e3);
    }
    builds.sort_by(f64::total_cmp);
    let s = bvh.stats();
    println!(
        "{} tris, build {:.1} ms (median of {nbuilds}), {} nodes, {} leaves, depth {}, SAH {:.2}, {:.1} B/prim",
        shapes.len(),
        builds[nbuilds / 2],
        s.nodes,
        s.leaves,
        s.max_depth,
        s.sah_cost,
        (s.node_bytes + s.prim_bytes) as f64 / s.prims.max(1) as f64
    );
    if args.iter().any(|a| a == "--build-only") {
        return;
    }
    let mut c = TraversalCounters::default();
    let mut hits = Vec::with_capacity(rays.len());
    for r in &rays {
        hits.push(bvh.intersect_counted(r, &mut c).map(|h| h.prim));
    }
    println!(
        "per ray: {:.1} nodes, {:.1} prim tests",
        c.nodes as f64 / rays.len() as f64,
        c.prims as f64 / rays.len() as f64
    );
    let mut times = Vec::new();
    let mut count = 0usize;
    for _ in 0..passes {
        let t = now();
        // `black_box` keeps the first of two traces of a ray from being merged with the second.
        count = if occlusion {
            rays.iter()
                .filter(|r| {
                    if twice {
                        std::hint::black_box(bvh.occluded(std::hint::black_box(r)));
                    }
                    bvh.occluded(r)
                })
                .count()
        } else {
            rays.iter()
                .filter(|r| {
                    if twice {
                        std::hint::black_box(bvh.intersect(std::hint::black_box(r)));
                    }
                    bvh.intersect(r).is_some()
                })
                .count()
        };
        times.push(now() - t);
    }
    times.sort_by(f64::total_cmp);
    let traced = rays.len() * if twice { 2 } else { 1 };
    println!(
        "{} rays{}, {count} hit: {:.2} Mrays/s (median of {passes})",
        rays.len(),
        if twice { ", each traced twice" } else { "" },
        traced as f64 / times[passes / 2] / 1e6
    );
    if let Some(h) = files.get(2) {
        let want: Vec<u32> =
            read_hits(Path::new(h.as_str())).unwrap_or_else(|e| or_exit(e)).into_iter().map(|h| h.prim).collect();
        let agree = if occlusion {
            rays.iter().zip(&want).filter(|(r, w)| bvh.occluded(r) == (**w != NO_HIT)).count()
        } else {
            hits.iter().zip(&want).filter(|(g, w)| g.unwrap_or(NO_HIT) == **w).count()
        };
        println!("agreement {:.3} %", 100.0 * agree as f64 / want.len() as f64);
    }
}
