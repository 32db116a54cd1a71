//! BVH build and traversal on real meshes — the CS184 bunny and the Stanford dragon from the
//! shared scenes (`$PATHTRACER_SCENES`, skipped with a message when absent) — and on a
//! generated mesh of about a million triangles.
//!
//! `cargo bench -p pathtracer-accel --bench meshes -- --quick`
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use pathtracer_accel::{BuildOptions, Bvh, Shape, SplitMethod};
use pathtracer_math::{Bounds3, Pcg32, Ray, Vec2, Vec3, warp};
use std::hint::black_box;
use std::time::Duration;

fn triangles(scene: &pathtracer_scene::Scene) -> Vec<Shape> {
    scene
        .meshes
        .iter()
        .flat_map(|m| m.indices.iter().map(|t| Shape::Triangle(t.map(|i| m.positions[i as usize]))))
        .collect()
}

/// A UV sphere of `2·n·n` triangles with a bumpy radius.
fn displaced_sphere(n: usize) -> Vec<Shape> {
    let vert = |i: usize, j: usize| {
        let theta = std::f32::consts::PI * i as f32 / n as f32;
        let phi = std::f32::consts::TAU * j as f32 / n as f32;
        let d = Vec3::new(theta.sin() * phi.cos(), theta.cos(), theta.sin() * phi.sin());
        d * (1.0 + 0.1 * (7.0 * d.x).sin() * (5.0 * d.y).cos() + 0.03 * (23.0 * d.z).sin())
    };
    let mut out = Vec::with_capacity(2 * n * n);
    for i in 0..n {
        for j in 0..n {
            let (a, b, c, d) = (vert(i, j), vert(i + 1, j), vert(i + 1, j + 1), vert(i, j + 1));
            out.push(Shape::Triangle([a, b, c]));
            out.push(Shape::Triangle([a, c, d]));
        }
    }
    out
}

/// Rays from a sphere around the bounds toward random points inside them (incoherent).
fn rays(bounds: &Bounds3, n: usize) -> Vec<Ray> {
    let mut rng = Pcg32::new(7, 7);
    let (c, r) = (bounds.centroid(), bounds.extent().length());
    let mut unit = || (warp::square_to_uniform_sphere(Vec2::new(rng.next_f32(), rng.next_f32())), rng.next_f32());
    (0..n)
        .map(|_| {
            let (a, _) = unit();
            let (b, t) = unit();
            let o = c + r * a;
            let target = c + 0.3 * r * t * b;
            Ray::new(o, (target - o).normalize())
        })
        .collect()
}

fn bench_mesh(c: &mut Criterion, name: &str, mesh: &[Shape]) {
    let sah = BuildOptions::default();
    let mid = BuildOptions { split: SplitMethod::Midpoint, ..BuildOptions::default() };
    let mut g = c.benchmark_group(format!("{name}/build"));
    g.sample_size(10).measurement_time(Duration::from_secs(3));
    g.throughput(Throughput::Elements(mesh.len() as u64));
    g.bench_function(BenchmarkId::new("sah", mesh.len()), |b| b.iter(|| Bvh::build(black_box(mesh), &sah)));
    g.bench_function(BenchmarkId::new("midpoint", mesh.len()), |b| b.iter(|| Bvh::build(black_box(mesh), &mid)));
    g.finish();
    let bvh = Bvh::build(mesh, &sah);
    let rs = rays(&bvh.bounds(), 1 << 16);
    let mut g = c.benchmark_group(format!("{name}/trace"));
    g.sample_size(10).measurement_time(Duration::from_secs(3));
    g.throughput(Throughput::Elements(rs.len() as u64));
    g.bench_function("closest_hit", |b| b.iter(|| rs.iter().filter(|r| bvh.intersect(r).is_some()).count()));
    g.bench_function("occluded", |b| b.iter(|| rs.iter().filter(|r| bvh.occluded(r)).count()));
    g.finish();
}

fn benches(c: &mut Criterion) {
    match pathtracer_math::testing::shared_scenes_dir() {
        Some(dir) => {
            for (name, file) in [("bunny", "cs184/sky/CBbunny.dae"), ("dragon", "meshes/stanford_dragon_100k.ply")] {
                let scene = pathtracer_scene::load(&dir.join(file)).unwrap_or_else(|e| panic!("{e}"));
                bench_mesh(c, name, &triangles(&scene));
            }
        }
        None => {
            eprintln!("skipped the bunny and the dragon: the shared scenes folder is missing (set PATHTRACER_SCENES)")
        }
    }
    bench_mesh(c, "sphere_1m", &displaced_sphere(708));
}

criterion_group!(meshes, benches);
criterion_main!(meshes);
