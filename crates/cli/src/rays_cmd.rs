//! `pathtracer rays`: writes the primary, diffuse and shadow ray sets of a mesh by the rules of
//! `shared/formats/rays.md`, with the triangle list and reference hits next to them.
use crate::mesh_input;
use anyhow::{Context, Result, bail};
use clap::Args;
use pathtracer_accel::rayset::{self, HitRecord, NO_HIT};
use pathtracer_accel::{BuildOptions, Bvh, Shape};
use pathtracer_math::{Bounds3, Frame, Pcg32, Ray, Vec2, Vec3, warp};
use rayon::prelude::*;
use std::path::PathBuf;

/// Options of `rays`.
#[derive(Args, Debug)]
pub struct RaysArgs {
    /// The mesh: a `.tris`, a PLY or a CS184 `.dae`.
    #[arg(long)]
    pub mesh: PathBuf,
    /// Output folder; gets `NAME.tris`, `{primary,diffuse,shadow}.{rays,hits}` and `meta.json`.
    #[arg(long)]
    pub out: PathBuf,
    /// Seed of the random directions and light points.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

const WIDTH: u32 = 1024;
const HEIGHT: u32 = 768;

/// The primary rays of rays.md: a 45° (vertical) 4:3 pinhole looking at the centre of the
/// bounds along −w, from the nearest distance that keeps every corner of the bounds in view.
pub fn primary_rays(bounds: &Bounds3, w: Vec3) -> Vec<Ray> {
    let c = bounds.centroid();
    let right = (-w).cross(Vec3::Y).normalize();
    let up = right.cross(-w);
    let tv = (45f32.to_radians() / 2.0).tan();
    let th = tv * (WIDTH as f32 / HEIGHT as f32);
    let mut d = 0.0f32;
    for i in 0..8 {
        let q = Vec3::new(
            if i & 1 == 0 { bounds.min.x } else { bounds.max.x },
            if i & 2 == 0 { bounds.min.y } else { bounds.max.y },
            if i & 4 == 0 { bounds.min.z } else { bounds.max.z },
        ) - c;
        let (x, y, z) = (q.dot(right), q.dot(up), q.dot(-w));
        d = d.max(x.abs() / th - z).max(y.abs() / tv - z);
    }
    let eye = c + d * w;
    (0..HEIGHT)
        .flat_map(|y| (0..WIDTH).map(move |x| (x, y)))
        .map(|(x, y)| {
            let sx = (2.0 * (x as f32 + 0.5) / WIDTH as f32 - 1.0) * th;
            let sy = (1.0 - 2.0 * (y as f32 + 0.5) / HEIGHT as f32) * tv;
            Ray::new(eye, (-w + sx * right + sy * up).normalize())
        })
        .collect()
}

/// The closest hit of every ray (shadow rays too: the ray-set format records the first hit of
/// every ray, not only whether there is one).
fn trace(bvh: &Bvh, rays: &[Ray]) -> Vec<HitRecord> {
    rays.par_iter()
        .map(|r| {
            bvh.intersect(r)
                .map_or(HitRecord { t: f32::INFINITY, prim: NO_HIT }, |h| HitRecord { t: h.t, prim: h.prim })
        })
        .collect()
}

/// Writes the three ray sets.
pub fn run(args: &RaysArgs) -> Result<()> {
    let mesh = mesh_input::load(&args.mesh)?;
    if mesh.tris.is_empty() {
        bail!("{}: the mesh has no triangles", args.mesh.display());
    }
    std::fs::create_dir_all(&args.out).with_context(|| format!("{}: cannot create the folder", args.out.display()))?;
    let name = args.mesh.file_stem().map_or_else(|| "mesh".into(), |s| s.to_string_lossy().into_owned());
    let mut bounds = Bounds3::EMPTY;
    for t in &mesh.tris {
        for v in t {
            bounds.grow(*v);
        }
    }
    let diag = bounds.extent().length();
    let shapes: Vec<Shape> = mesh.tris.iter().map(|t| Shape::Triangle(*t)).collect();
    let bvh = Bvh::build(&shapes, &BuildOptions::default());

    let primary = primary_rays(&bounds, mesh.view_axis);
    let primary_hits = trace(&bvh, &primary);

    // Offset origins and normals of the primary hits, in primary order.
    let mut rng = Pcg32::new(args.seed, 0x5eed);
    let mut diffuse = Vec::new();
    let mut shadow = Vec::new();
    let (cx, cz) = (bounds.centroid().x, bounds.centroid().z);
    let ext = bounds.extent();
    let light_y = bounds.min.y + 0.99 * ext.y;
    for (r, h) in primary.iter().zip(&primary_hits) {
        if h.prim == NO_HIT {
            continue;
        }
        let [v0, v1, v2] = mesh.tris[h.prim as usize];
        let mut n = (v1 - v0).cross(v2 - v0).normalize();
        if n.dot(r.d) > 0.0 {
            n = -n;
        }
        let origin = r.at(h.t) + 1e-4 * diag * n;
        let local = warp::square_to_cosine_hemisphere(Vec2::new(rng.next_f32(), rng.next_f32()));
        diffuse.push(Ray::new(origin, Frame::from_normal(n).to_world(local).normalize()));
        let l = Vec3::new(
            cx + (2.0 * rng.next_f32() - 1.0) * 0.25 * ext.x,
            light_y,
            cz + (2.0 * rng.next_f32() - 1.0) * 0.25 * ext.z,
        );
        let to_l = l - origin;
        if n.dot(to_l) > 0.0 {
            let dist = to_l.length();
            shadow.push(Ray::with_interval(origin, to_l / dist, 0.0, 0.999 * dist));
        }
    }
    let diffuse_hits = trace(&bvh, &diffuse);
    let shadow_hits = trace(&bvh, &shadow);

    rayset::write_tris(&args.out.join(format!("{name}.tris")), &mesh.tris)?;
    for (set, rays, hits) in
        [("primary", &primary, &primary_hits), ("diffuse", &diffuse, &diffuse_hits), ("shadow", &shadow, &shadow_hits)]
    {
        rayset::write_rays(&args.out.join(format!("{set}.rays")), rays)?;
        rayset::write_hits(&args.out.join(format!("{set}.hits")), hits)?;
        let hit = hits.iter().filter(|h| h.prim != NO_HIT).count();
        println!("{set}: {} rays, {hit} hit/occluded", rays.len());
    }
    let v = |p: Vec3| format!("[{}, {}, {}]", p.x, p.y, p.z);
    let meta = format!(
        "{{\n  \"mesh\": \"{}\",\n  \"triangles\": {},\n  \"bounds_min\": {},\n  \"bounds_max\": {},\n  \"view_axis\": {},\n  \"image\": [{WIDTH}, {HEIGHT}],\n  \"vfov_deg\": 45,\n  \"light_y\": {light_y},\n  \"light_half_size\": [{}, {}],\n  \"seed\": {},\n  \"counts\": {{\"primary\": {}, \"diffuse\": {}, \"shadow\": {}}}\n}}\n",
        args.mesh.display().to_string().replace('\\', "\\\\").replace('"', "\\\""),
        mesh.tris.len(),
        v(bounds.min),
        v(bounds.max),
        v(mesh.view_axis),
        0.25 * ext.x,
        0.25 * ext.z,
        args.seed,
        primary.len(),
        diffuse.len(),
        shadow.len()
    );
    std::fs::write(args.out.join("meta.json"), meta).context("cannot write meta.json")?;
    println!("wrote {}", args.out.display());
    Ok(())
}
