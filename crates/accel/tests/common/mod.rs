//! Scene and ray generators shared by the integration tests (fixed seeds).
#![allow(dead_code)]
use pathtracer_accel::Shape;
use pathtracer_math::{Pcg32, Ray, Vec2, Vec3, warp};

pub fn rand_vec(rng: &mut Pcg32) -> Vec3 {
    Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32())
}

/// Uniform on the unit sphere.
pub fn rand_dir(rng: &mut Pcg32) -> Vec3 {
    warp::square_to_uniform_sphere(Vec2::new(rng.next_f32(), rng.next_f32()))
}

/// Random triangles of size up to `size` in `[0, 10]³`.
pub fn triangle_soup(rng: &mut Pcg32, n: usize, size: f32) -> Vec<Shape> {
    (0..n)
        .map(|_| {
            let p = 10.0 * rand_vec(rng);
            Shape::Triangle([p, p + size * (rand_vec(rng) - 0.5), p + size * (rand_vec(rng) - 0.5)])
        })
        .collect()
}

/// Random spheres with radius up to `r_max` in `[0, 10]³`.
pub fn sphere_set(rng: &mut Pcg32, n: usize, r_max: f32) -> Vec<Shape> {
    (0..n).map(|_| Shape::Sphere { center: 10.0 * rand_vec(rng), radius: r_max * rng.next_f32() + 1e-3 }).collect()
}

/// A `n × n` quad grid over `[0, 10]²` at height `h(x, y)`, two triangles per quad, vertices
/// shared bit-for-bit between neighbouring triangles.
pub fn grid(n: usize, h: impl Fn(f32, f32) -> f32) -> Vec<Shape> {
    let vert = |i: usize, j: usize| {
        let (x, y) = (10.0 * i as f32 / n as f32, 10.0 * j as f32 / n as f32);
        Vec3::new(x, y, h(x, y))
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

/// A closed, watertight, bumpy "cube sphere" around the origin (radius ≈ 1): every cube face
/// is an `n × n` grid; positions depend only on the cube point, so seams match exactly.
pub fn closed_blob(n: usize) -> Vec<Shape> {
    let pos = |p: Vec3| {
        let s = p.normalize();
        s * (1.0 + 0.15 * (5.0 * s.x).sin() * (4.0 * s.y).cos() + 0.05 * (9.0 * s.z).sin())
    };
    let coord = |i: usize| -1.0 + 2.0 * i as f32 / n as f32;
    let mut out = Vec::new();
    for axis in 0..3 {
        for sign in [-1.0f32, 1.0] {
            let point = |i: usize, j: usize| {
                let mut c = [0.0f32; 3];
                c[axis] = sign;
                c[(axis + 1) % 3] = coord(i);
                c[(axis + 2) % 3] = coord(j);
                pos(Vec3::from_array(c))
            };
            for i in 0..n {
                for j in 0..n {
                    let (a, b, c, d) = (point(i, j), point(i + 1, j), point(i + 1, j + 1), point(i, j + 1));
                    out.push(Shape::Triangle([a, b, c]));
                    out.push(Shape::Triangle([a, c, d]));
                }
            }
        }
    }
    out
}

/// A mix of ray kinds over the box `[lo, hi]`: random origins inside and outside, random
/// directions, axis-aligned directions, directions with one or two zero components, and
/// axis-aligned rays whose origin shares a coordinate with a vertex (so it lies exactly on
/// some node's slab plane).
pub fn ray_mix(rng: &mut Pcg32, n: usize, lo: Vec3, hi: Vec3, shapes: &[Shape]) -> Vec<Ray> {
    let ext = hi - lo;
    let inside = |rng: &mut Pcg32| lo + ext * rand_vec(rng);
    let outside = |rng: &mut Pcg32| lo + 0.5 * (hi - lo) + ext.max_element() * 1.5 * rand_dir(rng);
    let axes = [Vec3::X, Vec3::Y, Vec3::Z, Vec3::NEG_X, Vec3::NEG_Y, Vec3::NEG_Z];
    (0..n)
        .map(|i| {
            let mut ray = match i % 8 {
                0 | 1 => Ray::new(inside(rng), rand_dir(rng)),
                2 => {
                    let o = outside(rng);
                    let target = inside(rng);
                    Ray::new(o, (target - o).normalize())
                }
                3 => Ray::new(inside(rng), axes[(rng.next_u32() % 6) as usize]),
                4 => {
                    let mut d = rand_dir(rng);
                    d[(rng.next_u32() % 3) as usize] = 0.0;
                    Ray::new(inside(rng), d.normalize_or(Vec3::X))
                }
                5 => {
                    // Origin on a vertex's coordinate planes, travelling along an axis.
                    let v = vertex_of(rng, shapes).unwrap_or(lo);
                    let axis = (rng.next_u32() % 3) as usize;
                    let mut o = v;
                    o[axis] = lo[axis] - 1.0;
                    if rng.next_u32().is_multiple_of(2) {
                        o[axis] = hi[axis] + 1.0;
                        Ray::new(o, -axes[axis])
                    } else {
                        Ray::new(o, axes[axis])
                    }
                }
                6 => {
                    // Aimed exactly at a vertex, with a zero component sometimes.
                    let v = vertex_of(rng, shapes).unwrap_or(lo);
                    let mut o = outside(rng);
                    if rng.next_u32().is_multiple_of(2) {
                        o.y = v.y;
                    }
                    Ray::new(o, v - o)
                }
                _ => Ray::new(outside(rng), rand_dir(rng)),
            };
            if i % 5 == 0 {
                // A bounded interval now and then (shadow-ray style).
                ray.t_min = 0.1 * rng.next_f32();
                ray.t_max = ext.max_element() * rng.next_f32();
            }
            ray
        })
        .collect()
}

fn vertex_of(rng: &mut Pcg32, shapes: &[Shape]) -> Option<Vec3> {
    if shapes.is_empty() {
        return None;
    }
    Some(match shapes[(rng.next_u32() as usize) % shapes.len()] {
        Shape::Triangle(v) => v[(rng.next_u32() % 3) as usize],
        Shape::Sphere { center, .. } => center,
    })
}
