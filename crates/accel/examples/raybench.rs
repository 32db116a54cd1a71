//! Times one ray set (`shared/formats/rays.md`) on every traversal path this CPU has, one
//! thread, and checks that the paths return bit-identical hits.
//!
//! ```sh
//! cargo run --release -p pathtracer-accel --example raybench -- MESH.tris SET.rays [--occlusion] [--passes N]
//! ```
//! `pathtracer bench` is the benchmark the README quotes; this is the accelerator-only tool
//! for comparing the SIMD paths (it builds in seconds, without the rest of the workspace).
//! Besides wall time it reports the tracing thread's CPU time (Linux
//! `/proc/thread-self/schedstat`), which a busy machine disturbs much less.
use pathtracer_accel::{BuildOptions, Bvh, Shape, SimdPath};
use pathtracer_math::{Ray, Vec3};
use std::time::Instant;

fn read(path: &str, magic: &[u8; 8], rec: usize) -> Vec<u8> {
    let data = std::fs::read(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    assert!(data.len() >= 16 && &data[..8] == magic, "{path}: bad magic");
    let n = u64::from_le_bytes(data[8..16].try_into().unwrap()) as usize;
    assert_eq!(data.len(), 16 + n * rec, "{path}: bad length");
    data[16..].to_vec()
}

fn f32s(b: &[u8]) -> Vec<f32> {
    b.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect()
}

/// Nanoseconds this thread has run on a CPU (Linux), if known.
fn thread_cpu_ns() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    s.split_whitespace().next()?.parse().ok()
}

/// Nanoseconds all threads of this process have run on a CPU (Linux), if known.
fn process_cpu_ns() -> Option<u64> {
    let mut total = 0;
    for task in std::fs::read_dir("/proc/self/task").ok()? {
        let s = std::fs::read_to_string(task.ok()?.path().join("schedstat")).ok()?;
        total += s.split_whitespace().next()?.parse::<u64>().ok()?;
    }
    Some(total)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        eprintln!("usage: raybench MESH.tris SET.rays [--occlusion] [--passes N]");
        std::process::exit(2);
    }
    let occlusion = args.iter().any(|a| a == "--occlusion");
    let passes = args.iter().position(|a| a == "--passes").map_or(5, |i| args[i + 1].parse().unwrap());
    let t = f32s(&read(&args[1], b"PTTRIS01", 36));
    let shapes: Vec<Shape> = t
        .chunks_exact(9)
        .map(|v| {
            Shape::Triangle([Vec3::new(v[0], v[1], v[2]), Vec3::new(v[3], v[4], v[5]), Vec3::new(v[6], v[7], v[8])])
        })
        .collect();
    let r = f32s(&read(&args[2], b"PTRAYS01", 32));
    let rays: Vec<Ray> = r
        .chunks_exact(8)
        .map(|v| Ray::with_interval(Vec3::new(v[0], v[1], v[2]), Vec3::new(v[4], v[5], v[6]), v[3], v[7]))
        .collect();
    let mut builds = Vec::new();
    let mut build_cpu = Vec::new();
    let mut bvh = Bvh::default();
    for _ in 0..passes {
        let c0 = process_cpu_ns();
        let t0 = Instant::now();
        bvh = Bvh::build(&shapes, &BuildOptions::default());
        builds.push(t0.elapsed().as_secs_f64() * 1e3);
        if let (Some(a), Some(b)) = (c0, process_cpu_ns()) {
            build_cpu.push((b - a) as f64 * 1e-6);
        }
    }
    builds.sort_by(f64::total_cmp);
    build_cpu.sort_by(f64::total_cmp);
    let s = bvh.stats();
    println!(
        "{}: {} triangles, build {:.1} ms wall (median of {passes}, min {:.1}), {:.1} ms CPU time (all threads), {:.1} bytes/triangle, SAH cost {:.2}",
        args[1],
        shapes.len(),
        builds[passes / 2],
        builds[0],
        build_cpu.get(passes / 2).copied().unwrap_or(f64::NAN),
        (s.node_bytes + s.prim_bytes) as f64 / shapes.len() as f64,
        s.sah_cost
    );
    let mut results: Vec<(SimdPath, Vec<(u32, u32)>)> = Vec::new();
    for path in [SimdPath::Baseline, SimdPath::Avx2, SimdPath::Avx512] {
        if !bvh.set_simd_path(path) {
            println!("{path:?}: not available on this CPU");
            continue;
        }
        let mut times = Vec::new();
        let mut cpu = Vec::new();
        let mut out = Vec::new();
        for _ in 0..passes {
            let c0 = thread_cpu_ns();
            let t0 = Instant::now();
            out = if occlusion {
                rays.iter().map(|r| (u32::from(bvh.occluded(r)), 0)).collect::<Vec<_>>()
            } else {
                rays.iter().map(|r| bvh.intersect(r).map_or((u32::MAX, 0), |h| (h.prim, h.t.to_bits()))).collect()
            };
            times.push(t0.elapsed().as_secs_f64());
            if let (Some(a), Some(b)) = (c0, thread_cpu_ns()) {
                cpu.push((b - a) as f64 * 1e-9);
            }
        }
        times.sort_by(f64::total_cmp);
        cpu.sort_by(f64::total_cmp);
        let m = times[passes / 2];
        let c = cpu.get(passes / 2).copied().unwrap_or(f64::NAN);
        println!(
            "{path:?}: {:.2} Mrays/s wall, {:.2} Mrays/s CPU time (medians of {passes} passes: {:.1} ms, {:.1} ms)",
            rays.len() as f64 / m / 1e6,
            rays.len() as f64 / c / 1e6,
            m * 1e3,
            c * 1e3
        );
        results.push((path, out));
    }
    if let [(_, a), (_, b)] = &results[..] {
        let same = a.iter().zip(b).filter(|(x, y)| x == y).count();
        println!("baseline vs AVX2: {same} of {} results bit-identical", a.len());
    }
}
