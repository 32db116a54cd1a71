//! Development tool: two diagnostics of where a closest-hit query's time goes, one thread.
//!
//! ```sh
//! cargo run --release -p pathtracer-accel --example raycost -- MESH.tris SET.rays [--passes N]
//! ```
//! - **Repeats**: every ray traced once, twice and three times in a row, in nanoseconds per
//!   query. The second and third traces of a ray find its nodes and triangles in the caches
//!   and its branches just seen by the predictor, so the first trace's excess over them bounds
//!   what cold caches and cold predictions cost.
//! - **By octant**: the set in its own order, then sorted by the octant of the directions (a
//!   stable sort, so the order within an octant is kept). The traversal runs one kernel per
//!   octant; sorted, the jump to it is always predicted, so the difference is what that
//!   dispatch costs on the set.
//!
//! Each figure is the median of N passes (default 7), the two orders alternated twice.
use pathtracer_accel::rayset::{read_rays, read_tris};
use pathtracer_accel::{BuildOptions, Bvh, Shape};
use pathtracer_math::Ray;
use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

/// The value, or the error printed and exit status 1.
fn load<T, E: std::fmt::Display>(r: Result<T, E>) -> T {
    r.unwrap_or_else(|e| {
        eprintln!("raycost: {e}");
        std::process::exit(1)
    })
}

/// Median seconds of `passes` runs of `f`.
fn median(passes: usize, mut f: impl FnMut()) -> f64 {
    let mut t: Vec<f64> = (0..passes)
        .map(|_| {
            let t0 = Instant::now();
            f();
            t0.elapsed().as_secs_f64()
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[passes / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        eprintln!("usage: raycost MESH.tris SET.rays [--passes N]");
        std::process::exit(2);
    }
    let passes = args.iter().position(|a| a == "--passes").map_or(7, |i| args[i + 1].parse().unwrap()).max(1);
    let shapes: Vec<Shape> = load(read_tris(Path::new(&args[1]))).into_iter().map(Shape::Triangle).collect();
    let rays: Vec<Ray> = load(read_rays(Path::new(&args[2])));
    let bvh = Bvh::build(&shapes, &BuildOptions::default());
    let n = rays.len() as f64;
    let trace = |set: &[Ray], reps: usize| {
        let mut sum = 0u32;
        for r in set {
            for _ in 0..reps {
                sum = sum.wrapping_add(bvh.intersect(black_box(r)).map_or(0, |h| h.prim));
            }
        }
        black_box(sum);
    };
    // Nanoseconds per ray for one, two and three traces of each.
    let per_query: Vec<f64> = (1..=3).map(|reps| median(passes, || trace(&rays, reps)) * 1e9 / n).collect();
    println!(
        "{} rays: {:.1} ns for one trace of each; {:.1} ns for the second, {:.1} for the third (the first's excess: {:.0} %)",
        rays.len(),
        per_query[0],
        per_query[1] - per_query[0],
        per_query[2] - per_query[1],
        100.0 * (1.0 - (per_query[2] - per_query[1]) / per_query[0])
    );
    let octant = |r: &Ray| u32::from(r.d.x < 0.0) | u32::from(r.d.y < 0.0) << 1 | u32::from(r.d.z < 0.0) << 2;
    let mut sorted = rays.clone();
    sorted.sort_by_key(octant);
    let (mut own, mut by_octant) = (Vec::new(), Vec::new());
    for _ in 0..2 {
        own.push(median(passes, || trace(&rays, 1)));
        by_octant.push(median(passes, || trace(&sorted, 1)));
    }
    let (own, by_octant) = (own[0].min(own[1]) * 1e9 / n, by_octant[0].min(by_octant[1]) * 1e9 / n);
    println!(
        "own order {own:.1} ns per query, sorted by octant {by_octant:.1} ns: the octant dispatch costs about {:.1} ns ({:.0} %)",
        own - by_octant,
        100.0 * (own - by_octant) / own
    );
}
