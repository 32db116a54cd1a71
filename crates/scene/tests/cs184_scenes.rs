//! Every CS184 scene in the shared folder loads with the counts of `shared/scenes/README.md`.
use pathtracer_math::testing::shared_scenes_dir;
use pathtracer_scene::{Light, MaterialKind, Scene};

/// (file, triangles, spheres, light kinds, material kinds)
type Row = (&'static str, usize, usize, &'static [&'static str], &'static [&'static str]);
const TABLE: &[Row] = &[
    ("cs184/sky/CBempty.dae", 10, 0, &["point"], &["diffuse"; 5]),
    ("cs184/sky/CBbunny.dae", 28_586, 0, &["area"], &["diffuse"; 6]),
    (
        "cs184/sky/CBbunny_microfacet_cu.dae",
        28_586,
        0,
        &["area"],
        &["microfacet", "diffuse", "diffuse", "diffuse", "diffuse", "diffuse"],
    ),
    ("cs184/sky/CBcoil.dae", 7_882, 0, &["area"], &["mirror", "diffuse", "diffuse", "diffuse", "diffuse", "diffuse"]),
    (
        "cs184/sky/CBgems.dae",
        250,
        0,
        &["area"],
        &["glass", "glass", "glass", "diffuse", "diffuse", "diffuse", "diffuse", "diffuse"],
    ),
    (
        "cs184/sky/CBspheres.dae",
        10,
        2,
        &["area"],
        &["glass", "mirror", "diffuse", "diffuse", "diffuse", "diffuse", "diffuse"],
    ),
    ("cs184/sky/CBspheres_lambertian.dae", 10, 2, &["area"], &["diffuse"; 7]),
    (
        "cs184/sky/CBspheres_microfacet_al_ag.dae",
        10,
        2,
        &["area"],
        &["microfacet", "microfacet", "diffuse", "diffuse", "diffuse", "diffuse", "diffuse"],
    ),
    (
        "cs184/sky/CBspheres_refract.dae",
        10,
        2,
        &["area"],
        &["refraction", "mirror", "diffuse", "diffuse", "diffuse", "diffuse", "diffuse"],
    ),
    (
        "cs184/sky/CBspheres_tex.dae",
        10,
        2,
        &["area"],
        &["glass", "mirror", "diffuse", "diffuse", "diffuse", "diffuse", "diffuse"],
    ),
    ("cs184/sky/CBdragon.dae", 100_010, 0, &["area"], &["diffuse"; 6]),
    (
        "cs184/sky/CBdragon_mirror_gold.dae",
        100_010,
        0,
        &["area"],
        &["mirror", "diffuse", "diffuse", "diffuse", "diffuse", "diffuse"],
    ),
    ("cs184/sky/CBlucy.dae", 99_980, 0, &["area"], &["diffuse"; 6]),
    ("cs184/sky/bunny.dae", 33_696, 0, &["ambient"], &["diffuse"; 2]),
    ("cs184/sky/bunny_unlit.dae", 33_696, 0, &["ambient"], &["diffuse"; 2]),
    ("cs184/sky/bunny_microfacet_cu.dae", 33_696, 0, &["ambient"], &["microfacet", "diffuse"]),
    ("cs184/sky/bunny_microfacet_cu_unlit.dae", 33_696, 0, &["ambient"], &["microfacet", "diffuse"]),
    ("cs184/meshedit/beetle.dae", 7_558, 0, &["directional"], &["diffuse"]),
    ("cs184/meshedit/cow.dae", 5_856, 0, &["directional"], &["diffuse"]),
    ("cs184/meshedit/maxplanck.dae", 50_801, 0, &["directional"], &["diffuse"]),
    ("cs184/meshedit/peter.dae", 40_018, 0, &["directional"], &["diffuse"]),
    ("cs184/meshedit/teapot.dae", 2_464, 0, &["directional"], &["diffuse"]),
    ("cs184/keenan/banana.dae", 2_458, 0, &["ambient", "directional"], &["diffuse"; 3]),
    ("cs184/keenan/building.dae", 39_506, 0, &["ambient", "directional"], &["diffuse"; 2]),
    ("cs184/simple/cube.dae", 12, 0, &["point"], &["diffuse"]),
    ("cs184/simple/plane.dae", 2, 0, &["point"], &["diffuse"]),
];

fn kind_name(k: &MaterialKind) -> &'static str {
    match k {
        MaterialKind::Diffuse { .. } => "diffuse",
        MaterialKind::Emission { .. } => "emission",
        MaterialKind::Mirror { .. } => "mirror",
        MaterialKind::Refraction { .. } => "refraction",
        MaterialKind::Glass { .. } => "glass",
        MaterialKind::Microfacet { .. } => "microfacet",
    }
}

fn load(rel: &str) -> Option<Scene> {
    let Some(dir) = shared_scenes_dir() else {
        eprintln!("skipped: the shared scenes folder is missing (set PATHTRACER_SCENES)");
        return None;
    };
    Some(pathtracer_scene::load(&dir.join(rel)).unwrap_or_else(|e| panic!("{e}")))
}

#[test]
fn every_cs184_scene_loads_with_the_documented_counts() {
    let Some(dir) = shared_scenes_dir() else {
        eprintln!("skipped: the shared scenes folder is missing (set PATHTRACER_SCENES)");
        return;
    };
    // The table must cover every file in the folder.
    let mut on_disk = Vec::new();
    for sub in ["sky", "meshedit", "keenan", "simple"] {
        for e in std::fs::read_dir(dir.join("cs184").join(sub)).unwrap() {
            let name = e.unwrap().file_name().into_string().unwrap();
            if name.ends_with(".dae") {
                on_disk.push(format!("cs184/{sub}/{name}"));
            }
        }
    }
    for f in &on_disk {
        assert!(TABLE.iter().any(|t| t.0 == f), "{f} is not in the table");
    }
    for &(file, tris, spheres, lights, materials) in TABLE {
        let s = pathtracer_scene::load(&dir.join(file)).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(s.triangle_count(), tris, "{file}: triangles");
        assert_eq!(s.spheres.len(), spheres, "{file}: spheres");
        let mut got: Vec<&str> = s.lights.iter().map(Light::kind_name).collect();
        got.sort_unstable();
        assert_eq!(got, lights, "{file}: lights");
        let mut got: Vec<&str> = s.materials.iter().map(|m| kind_name(&m.kind)).collect();
        let mut want = materials.to_vec();
        got.sort_unstable();
        want.sort_unstable();
        assert_eq!(got, want, "{file}: materials");
        assert!(s.camera.is_some(), "{file}: camera");
        for m in &s.meshes {
            assert!(m.indices.iter().flatten().all(|&i| (i as usize) < m.positions.len()));
            assert!(m.positions.iter().all(|p| p.is_finite()));
        }
    }
}

#[test]
fn cornell_box_is_turned_y_up_as_cs184_does() {
    let Some(s) = load("cs184/sky/CBspheres.dae") else {
        return;
    };
    let b = s.bounds();
    // Walls: x in [-1, 1], floor y = 0, ceiling y = 1.5, z in [-1, 1] (plus spheres inside).
    assert!((b.min - pathtracer_math::Vec3::new(-1.0, 0.0, -1.0)).abs().max_element() < 1e-3, "{b:?}");
    assert!((b.max - pathtracer_math::Vec3::new(1.0, 1.5, 1.0)).abs().max_element() < 5e-3, "{b:?}");
    match s.lights[0] {
        Light::Area { position, normal, dim_x, dim_y, radiance } => {
            assert!((position - pathtracer_math::Vec3::new(0.0, 1.49, 0.0)).length() < 1e-5);
            assert!((normal - pathtracer_math::Vec3::NEG_Y).length() < 1e-6);
            assert!((dim_x.length() - 0.6).abs() < 1e-6 && (dim_y.length() - 0.8).abs() < 1e-6);
            assert!(dim_x.y.abs() < 1e-6 && dim_y.y.abs() < 1e-6, "the panel is horizontal");
            assert_eq!(radiance, pathtracer_math::Vec3::splat(10.0));
        }
        other => panic!("expected an area light, got {other:?}"),
    }
    // Sphere1 (glass) at Z-up (-0.4, 0.3, 0.3) -> Y-up (0.4, 0.3, 0.3); radius 0.3.
    let glass = s
        .spheres
        .iter()
        .find(|sp| matches!(s.materials[sp.material as usize].kind, MaterialKind::Glass { .. }))
        .unwrap();
    assert!((glass.center - pathtracer_math::Vec3::new(0.4, 0.3, 0.3)).length() < 1e-6, "{:?}", glass.center);
    assert!((glass.radius - 0.3).abs() < 1e-6);
    let MaterialKind::Glass { ior, .. } = s.materials[glass.material as usize].kind else { unreachable!() };
    assert!((ior - 1.45).abs() < 1e-6);
    // The left wall (red) is at x = -1 ... in CS184's turned frame: (x, y, z) -> (-x, z, y).
    let red = s.meshes.iter().find(|m| m.name == "leftWall").unwrap();
    let MaterialKind::Diffuse { reflectance } = s.materials[red.material as usize].kind else { panic!() };
    assert!((reflectance - pathtracer_math::Vec3::new(0.6, 0.2, 0.2)).length() < 1e-6);
    assert!(red.positions.iter().all(|p| (p.x.abs() - 1.0).abs() < 1e-3));
}

#[test]
fn microfacet_parameters_are_read() {
    let Some(s) = load("cs184/sky/CBspheres_microfacet_al_ag.dae") else {
        return;
    };
    let alphas: Vec<f32> = s
        .materials
        .iter()
        .filter_map(|m| match m.kind {
            MaterialKind::Microfacet { alpha, eta, k } => {
                assert!(eta.min_element() > 0.0 && k.min_element() > 0.0);
                Some(alpha)
            }
            _ => None,
        })
        .collect();
    assert_eq!(alphas.len(), 2);
    assert!(alphas.contains(&0.25) && alphas.contains(&0.025));
}

#[test]
fn shared_environment_maps_load_and_dwab_is_refused_by_name() {
    let Some(dir) = shared_scenes_dir() else {
        eprintln!("skipped: the shared scenes folder is missing (set PATHTRACER_SCENES)");
        return;
    };
    let env = dir.join("../envmaps");
    if !env.is_dir() {
        eprintln!("skipped: no shared envmaps folder");
        return;
    }
    let city = pathtracer_scene::envmap::load(&env.join("city.exr")).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((city.width, city.height), (1024, 512));
    let peak = city.texels.iter().map(|t| pathtracer_math::luminance(*t)).fold(0.0f32, f32::max);
    let mean = city.texels.iter().map(|t| pathtracer_math::luminance(*t)).sum::<f32>() / city.texels.len() as f32;
    // README: peak luminance 31,594, mean 1.03.
    assert!((peak / 31_594.0 - 1.0).abs() < 0.01 && (mean / 1.03 - 1.0).abs() < 0.02, "peak {peak}, mean {mean}");
    let e = pathtracer_scene::envmap::load(&env.join("dwab/sunset_dwab.exr")).unwrap_err().to_string();
    assert!(e.contains("sunset_dwab.exr") && e.contains("DWAB"), "{e}");
}

#[test]
fn shared_ply_meshes_load_with_their_documented_counts() {
    let Some(dir) = shared_scenes_dir() else {
        eprintln!("skipped: the shared scenes folder is missing (set PATHTRACER_SCENES)");
        return;
    };
    for (file, vertices, triangles, has_normals) in [
        ("meshes/stanford_dragon_100k.ply", 50_000, 100_000, true),
        ("meshes/stanford_lucy_100k.ply", 49_987, 99_970, false),
    ] {
        let s = pathtracer_scene::load(&dir.join(file)).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(s.meshes.len(), 1, "{file}");
        let m = &s.meshes[0];
        assert_eq!((m.positions.len(), m.indices.len()), (vertices, triangles), "{file}");
        assert_eq!(m.file_normals.is_some(), has_normals, "{file}");
        if let Some(n) = &m.file_normals {
            // README: the dragon's normals agree with the face orientation.
            let agree = m.indices.iter().zip(n).filter(|(t, c)| {
                let [a, b, d] = t.map(|i| m.positions[i as usize]);
                (b - a).cross(d - a).dot(c[0] + c[1] + c[2]) > 0.0
            });
            assert!(agree.count() as f64 > 0.99 * triangles as f64, "{file}: normals disagree with the winding");
        }
    }
}
