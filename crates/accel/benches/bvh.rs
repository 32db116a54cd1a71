//! BVH build time and traversal throughput on a generated ~100k-triangle displaced sphere.
//!
//! `cargo bench -p pathtracer-accel --bench bvh -- --quick`
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use pathtracer_accel::{BuildOptions, Bvh, Shape, SplitMethod, TraversalCounters};
use pathtracer_math::{Pcg32, Ray, Vec2, Vec3, warp};
use std::hint::black_box;
use std::time::Duration;

/// A UV sphere of `2·n·n` triangles with a bumpy radius.
fn displaced_sphere(n: usize) -> Vec<Shape> {
    let vert = |i: usize, j: usize| {
        let theta = std::f32::consts::PI * i as f32 / n as f32;
        let phi = std::f32::consts::TAU * j as f32 / n as f32;
        let d = Vec3::new(theta.sin() * phi.cos(), theta.cos(), theta.sin() * phi.sin());
        let r = 1.0 + 0.1 * (7.0 * d.x).sin() * (5.0 * d.y).cos() + 0.03 * (23.0 * d.z).sin();
        d * r
    };
    let mut out = Vec::with_capacity(2 * n * n);
    for i in 0..n {
        for j in 0..n {
            let (a, b, c, d) = (vert(i, j), vert(i + 1, j), vert(i + 1, j + 1), vert(i, j + 1));
            out.push(Shape::Triangle([a, b, c])); // degenerate at the poles: left out by the build
            out.push(Shape::Triangle([a, c, d]));
        }
    }
    out
}

fn unit_vec(rng: &mut Pcg32) -> Vec3 {
    warp::square_to_uniform_sphere(Vec2::new(rng.next_f32(), rng.next_f32()))
}

/// Incoherent "camera" rays: from a sphere of radius 3 towards random points near the centre.
fn closest_hit_rays(n: usize) -> Vec<Ray> {
    let mut rng = Pcg32::new(1, 1);
    (0..n)
        .map(|_| {
            let o = 3.0 * unit_vec(&mut rng);
            let target = 0.8 * unit_vec(&mut rng);
            Ray::new(o, (target - o).normalize())
        })
        .collect()
}

/// Shadow-style segments between random points inside and outside the mesh.
fn occlusion_rays(n: usize) -> Vec<Ray> {
    let mut rng = Pcg32::new(2, 1);
    (0..n)
        .map(|_| {
            let a = 0.5 * unit_vec(&mut rng);
            let b = 2.0 * unit_vec(&mut rng);
            let d = b - a;
            let len = d.length();
            Ray::with_interval(a, d / len, 1e-4, len)
        })
        .collect()
}

fn benches(c: &mut Criterion) {
    let mesh = displaced_sphere(224);
    let sah = BuildOptions::default();
    let mid = BuildOptions { split: SplitMethod::Midpoint, ..BuildOptions::default() };

    let mut g = c.benchmark_group("build");
    g.sample_size(10).measurement_time(Duration::from_secs(3));
    g.throughput(Throughput::Elements(mesh.len() as u64));
    g.bench_function(BenchmarkId::new("sah", mesh.len()), |b| b.iter(|| Bvh::build(black_box(&mesh), &sah)));
    g.bench_function(BenchmarkId::new("midpoint", mesh.len()), |b| b.iter(|| Bvh::build(black_box(&mesh), &mid)));
    g.finish();

    let rays = closest_hit_rays(1 << 16);
    let shadow = occlusion_rays(1 << 16);
    let mut g = c.benchmark_group("trace");
    g.sample_size(10).measurement_time(Duration::from_secs(3));
    g.throughput(Throughput::Elements(rays.len() as u64));
    for (name, opts) in [("sah", sah), ("midpoint", mid)] {
        let bvh = Bvh::build(&mesh, &opts);
        let mut counters = TraversalCounters::default();
        let hits = rays.iter().filter(|r| bvh.intersect_counted(r, &mut counters).is_some()).count();
        let s = bvh.stats();
        eprintln!(
            "{name}: {} tris, {} nodes, {} leaves, depth {}, SAH cost {:.1}, {} KiB nodes + {} KiB prims; \
             closest-hit: {:.1}% hit, {:.1} nodes and {:.1} prims per ray",
            s.prims,
            s.nodes,
            s.leaves,
            s.max_depth,
            s.sah_cost,
            s.node_bytes / 1024,
            s.prim_bytes / 1024,
            100.0 * hits as f64 / rays.len() as f64,
            counters.nodes as f64 / rays.len() as f64,
            counters.prims as f64 / rays.len() as f64,
        );
        g.bench_function(BenchmarkId::new("closest_hit", name), |b| {
            b.iter(|| rays.iter().filter(|r| bvh.intersect(r).is_some()).count())
        });
        g.bench_function(BenchmarkId::new("occluded", name), |b| {
            b.iter(|| shadow.iter().filter(|r| bvh.occluded(r)).count())
        });
    }
    g.finish();
}

criterion_group!(bvh, benches);
criterion_main!(bvh);
