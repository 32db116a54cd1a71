//! Glass with smooth (interpolated) normals on a coarse mesh: where the shading normal and the
//! triangle's geometric normal disagree — along silhouettes — refracted and reflected paths
//! must go on, not be dropped (issue 14: CBgems came out 25–40 % too dark there).
use pathtracer_math::{Vec3, luminance};
use pathtracer_render::*;
use pathtracer_scene::{Light, Material, MaterialKind, Mesh, Scene, Sphere};
use std::sync::atomic::AtomicBool;

/// A unit icosphere subdivided `levels` times (20·4^levels triangles), wound outward, with
/// the area-weighted vertex normals every loader computes.
fn icosphere(levels: u32) -> Mesh {
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let mut p: Vec<Vec3> = [
        (-1.0, t, 0.0),
        (1.0, t, 0.0),
        (-1.0, -t, 0.0),
        (1.0, -t, 0.0),
        (0.0, -1.0, t),
        (0.0, 1.0, t),
        (0.0, -1.0, -t),
        (0.0, 1.0, -t),
        (t, 0.0, -1.0),
        (t, 0.0, 1.0),
        (-t, 0.0, -1.0),
        (-t, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| Vec3::new(x, y, z).normalize())
    .collect();
    let mut f: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..levels {
        let mut mid = std::collections::HashMap::new();
        let mut midpoint = |a: u32, b: u32, p: &mut Vec<Vec3>| {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                p.push(((p[a as usize] + p[b as usize]) * 0.5).normalize());
                (p.len() - 1) as u32
            })
        };
        let mut next = Vec::new();
        for [a, b, c] in f {
            let (ab, bc, ca) = (midpoint(a, b, &mut p), midpoint(b, c, &mut p), midpoint(c, a, &mut p));
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        f = next;
    }
    let mut m = Mesh { name: "icosphere".into(), positions: p, indices: f, material: 0, ..Default::default() };
    m.compute_vertex_normals();
    // Wound outward: the normals point away from the centre.
    assert!(m.positions.iter().zip(&m.normals).all(|(p, n)| p.dot(*n) > 0.0));
    m
}

fn white_glass() -> Material {
    Material::new(
        "white glass",
        MaterialKind::Glass { reflectance: Vec3::ONE, transmittance: Vec3::ONE, roughness: 0.0, ior: 1.5 },
    )
}

/// A 60° pinhole camera 3 units from the origin on +z, looking at it.
fn camera(w: u32, h: u32) -> Camera {
    let eye = Vec3::new(0.0, 0.0, 3.0);
    let screen_dist = f64::from(h) / 2.0 / (30f64.to_radians().tan());
    Camera {
        eye,
        target: Vec3::ZERO,
        basis: [Vec3::X, Vec3::Y, Vec3::Z],
        hfov: 2.0 * (f64::from(w) / 2.0 / screen_dist).atan().to_degrees(),
        vfov: 60.0,
        screen_dist,
        width: w,
        height: h,
        lens: ThinLens::PINHOLE,
    }
}

/// Mean luminance of the pixels whose centre ray hits the unit sphere (the silhouette ring
/// included), and its standard error.
fn mean_over_sphere(scene: Scene, w: u32, h: u32, spp: u32, seed: u64) -> (f64, f64) {
    let rs = RenderScene::new(scene, &Default::default());
    let cam = camera(w, h);
    let settings = RenderSettings { spp, max_depth: 40, seed, ..Default::default() };
    let out = render(&rs, &cam, &settings, &|_| {}, &AtomicBool::new(false)).film.to_image();
    let mut v = Vec::new();
    for y in 0..h {
        for x in 0..w {
            // The pixel centre's direction; the sphere subtends asin(1/3) from the eye.
            let d = Vec3::new(
                x as f32 + 0.5 - w as f32 / 2.0,
                h as f32 / 2.0 - (y as f32 + 0.5),
                -(cam.screen_dist as f32),
            )
            .normalize();
            if (-d.z) > (1.0f32 - 1.0 / 9.0).sqrt() {
                v.push(f64::from(luminance(out.pixels[(y * w + x) as usize])));
            }
        }
    }
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0);
    (m, (var / n).sqrt())
}

fn furnace_scene(geometry: impl FnOnce(&mut Scene)) -> Scene {
    let mut s = Scene::default();
    s.materials.push(white_glass());
    s.lights.push(Light::Ambient { radiance: Vec3::ONE });
    geometry(&mut s);
    s
}

#[test]
fn a_smooth_shaded_coarse_glass_sphere_keeps_its_light_at_the_silhouettes() {
    // White lossless glass in a white furnace: the analytic sphere is invisible (radiance 1).
    let (w, h, spp) = (48, 48, 32);
    let (ma, sa) = mean_over_sphere(
        furnace_scene(|s| s.spheres.push(Sphere { center: Vec3::ZERO, radius: 1.0, material: 0 })),
        w,
        h,
        spp,
        1,
    );
    assert!((ma - 1.0).abs() < 4.5 * sa + 1e-3, "analytic sphere: {ma} ± {sa}");
    // The 80-triangle icosphere of CBgems with smooth normals: dropping the paths whose refracted
    // or reflected direction lies on the other side of the triangle than the shading normal says
    // gave 0.979 ± 0.003 here (the loss is all along the rim); now 0.9999 ± 0.0001.
    let (mm, sm) = mean_over_sphere(furnace_scene(|s| s.meshes.push(icosphere(1))), w, h, spp, 2);
    eprintln!("analytic sphere {ma:.4} ± {sa:.4}, smooth icosphere {mm:.4} ± {sm:.4}");
    assert!((mm - ma).abs() < 4.5 * (sm + sa) + 3e-3, "smooth icosphere {mm} ± {sm} vs analytic sphere {ma} ± {sa}");
}

/// A shading normal tilted 35° from the geometric normal +z, as along a coarse mesh's rim.
fn tilted() -> (Vec3, Vec3) {
    let a = 35f32.to_radians();
    (Vec3::new(a.sin(), 0.0, a.cos()), Vec3::Z)
}

/// Directions on the geometric upper side, many of them below the tilted shading horizon.
fn upper_directions() -> Vec<Vec3> {
    let mut v = Vec::new();
    for i in 0..24 {
        for j in 1..12 {
            let phi = i as f32 / 24.0 * std::f32::consts::TAU;
            let cos_t = j as f32 / 12.0;
            let sin_t = (1.0 - cos_t * cos_t).sqrt();
            v.push(Vec3::new(sin_t * phi.cos(), sin_t * phi.sin(), cos_t));
        }
    }
    v
}

#[test]
fn smooth_glass_scatters_every_direction_whatever_side_the_triangle_says() {
    use pathtracer_render::bsdf::{Bsdf, Bxdf, FresnelModel};
    let (ns, ng) = tilted();
    let glass = Bxdf::Dielectric { r: Vec3::ONE, t: Vec3::ONE, eta: 1.5, fresnel: FresnelModel::Exact };
    let bsdf = Bsdf::new(glass, ns, ng);
    let mut lost = 0;
    let mut total = 0;
    for wo in upper_directions() {
        for uc in [0.001, 0.5, 0.999] {
            total += 1;
            match bsdf.sample_f(wo, uc, pathtracer_math::Vec2::new(0.5, 0.5)) {
                Some(s) => assert!(s.f.is_finite() && s.pdf > 0.0 && (s.wi.length() - 1.0).abs() < 1e-4),
                None => lost += 1,
            }
        }
    }
    assert_eq!(lost, 0, "{lost} of {total} glass samples were dropped");
}

#[test]
fn a_reflecting_bsdf_has_zero_pdf_where_its_f_is_zero_for_leaking() {
    use pathtracer_render::bsdf::{Bsdf, Bxdf};
    let (ns, ng) = tilted();
    let bsdf = Bsdf::new(Bxdf::Diffuse { r: Vec3::splat(0.8) }, ns, ng);
    let dirs = upper_directions();
    let mut checked = 0;
    for &wo in &dirs {
        for &w in &dirs {
            // wi on both geometric sides.
            for wi in [w, Vec3::new(w.x, w.y, -w.z)] {
                if bsdf.f(wo, wi) == Vec3::ZERO {
                    assert_eq!(bsdf.pdf(wo, wi), 0.0, "wo {wo} wi {wi}: f is 0 but the pdf is not");
                    checked += 1;
                }
            }
        }
    }
    assert!(checked > 1000, "{checked}");
}
