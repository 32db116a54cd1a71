//! The OBJ/MTL, glTF 2.0 and native TOML loaders: each feature on tiny files written by the
//! tests, the error cases (with file and line), and the same geometry from several formats.
use pathtracer_math::{DMat4, DVec3, Vec2, Vec3};
use pathtracer_scene::{Light, LoadError, MaterialKind, Scene, Wrap, load};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// A fresh folder for one test's files.
fn tmpdir(test: &str) -> PathBuf {
    static N: AtomicUsize = AtomicUsize::new(0);
    let d = std::env::temp_dir().join(format!(
        "pt-formats-{}-{}-{test}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn write(dir: &Path, name: &str, bytes: impl AsRef<[u8]>) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

fn close(a: Vec3, b: Vec3) -> bool {
    (a - b).abs().max_element() < 1e-5
}

/// A PNG of `w`×`h` sRGB texels.
fn png(w: u32, h: u32, f: impl Fn(u32, u32) -> [u8; 3]) -> Vec<u8> {
    let img = image::RgbImage::from_fn(w, h, |x, y| image::Rgb(f(x, y)));
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png).unwrap();
    out.into_inner()
}

/// Builds the binary buffer and the accessor JSON of a glTF file.
#[derive(Default)]
struct Bin {
    data: Vec<u8>,
    views: Vec<String>,
    accessors: Vec<String>,
}

impl Bin {
    fn view(&mut self, bytes: &[u8]) -> usize {
        while !self.data.len().is_multiple_of(4) {
            self.data.push(0);
        }
        self.views.push(format!(r#"{{"buffer":0,"byteOffset":{},"byteLength":{}}}"#, self.data.len(), bytes.len()));
        self.data.extend_from_slice(bytes);
        self.views.len() - 1
    }
    fn floats(&mut self, v: &[f32], ty: &str, n: usize) -> usize {
        let bytes: Vec<u8> = v.iter().flat_map(|f| f.to_le_bytes()).collect();
        let view = self.view(&bytes);
        let count = v.len() / n;
        let minmax = if ty == "VEC3" {
            let mut lo = [f32::MAX; 3];
            let mut hi = [f32::MIN; 3];
            for c in v.chunks(3) {
                for k in 0..3 {
                    lo[k] = lo[k].min(c[k]);
                    hi[k] = hi[k].max(c[k]);
                }
            }
            format!(r#","min":{lo:?},"max":{hi:?}"#)
        } else {
            String::new()
        };
        self.accessors
            .push(format!(r#"{{"bufferView":{view},"componentType":5126,"count":{count},"type":"{ty}"{minmax}}}"#));
        self.accessors.len() - 1
    }
    fn indices(&mut self, v: &[u16]) -> usize {
        let bytes: Vec<u8> = v.iter().flat_map(|f| f.to_le_bytes()).collect();
        let view = self.view(&bytes);
        self.accessors
            .push(format!(r#"{{"bufferView":{view},"componentType":5123,"count":{},"type":"SCALAR"}}"#, v.len()));
        self.accessors.len() - 1
    }
    /// The document: `body` holds the other top-level members (without the buffers, views and
    /// accessors); the buffer's uri is `uri` (None: the GLB chunk).
    fn json(&self, uri: Option<&str>, body: &str) -> String {
        let uri = uri.map_or(String::new(), |u| format!(r#","uri":"{u}""#));
        format!(
            r#"{{"asset":{{"version":"2.0"}},"buffers":[{{"byteLength":{}{uri}}}],"bufferViews":[{}],"accessors":[{}],{body}}}"#,
            self.data.len(),
            self.views.join(","),
            self.accessors.join(",")
        )
    }
    fn glb(&self, body: &str) -> Vec<u8> {
        let mut json = self.json(None, body).into_bytes();
        while !json.len().is_multiple_of(4) {
            json.push(b' ');
        }
        let mut bin = self.data.clone();
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        let total = 12 + 8 + json.len() + 8 + bin.len();
        let mut out = Vec::new();
        out.extend(b"glTF");
        out.extend(2u32.to_le_bytes());
        out.extend((total as u32).to_le_bytes());
        out.extend((json.len() as u32).to_le_bytes());
        out.extend(b"JSON");
        out.extend(json);
        out.extend((bin.len() as u32).to_le_bytes());
        out.extend(b"BIN\0");
        out.extend(bin);
        out
    }
}

/// The unit quad in the xy plane, facing +z: positions, normals, uvs, indices.
const QUAD_P: [f32; 12] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0, 0.0];
const QUAD_N: [f32; 12] = [0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0];
const QUAD_UV: [f32; 8] = [0.0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0];
const QUAD_I: [u16; 6] = [0, 1, 2, 0, 2, 3];

fn quad_bin() -> Bin {
    let mut b = Bin::default();
    b.floats(&QUAD_P, "VEC3", 3);
    b.floats(&QUAD_N, "VEC3", 3);
    b.floats(&QUAD_UV, "VEC2", 2);
    b.indices(&QUAD_I);
    b
}

const QUAD_MESH: &str = r#""meshes":[{"name":"quad","primitives":[{"attributes":{"POSITION":0,"NORMAL":1,"TEXCOORD_0":2},"indices":3,"material":0}]}]"#;

/// Parent: TRS (translate (1, 0, 0), 90° about +y, scale 2); child: matrix translating (0, 1, 0).
const HIERARCHY: &str = r#""scene":0,"scenes":[{"nodes":[0]}],"nodes":[
  {"translation":[1,0,0],"rotation":[0,0.7071067811865476,0,0.7071067811865476],"scale":[2,2,2],"children":[1]},
  {"matrix":[1,0,0,0, 0,1,0,0, 0,0,1,0, 0,1,0,1],"mesh":0}]"#;

fn hierarchy_world() -> DMat4 {
    DMat4::from_scale_rotation_translation(
        DVec3::splat(2.0),
        glam::DQuat::from_rotation_y(std::f64::consts::FRAC_PI_2),
        DVec3::X,
    ) * DMat4::from_translation(DVec3::Y)
}

fn diffuse_material(extra: &str) -> String {
    format!(
        r#""materials":[{{"pbrMetallicRoughness":{{"baseColorFactor":[0.2,0.4,0.6,1],"metallicFactor":0}}{extra}}}]"#
    )
}

/// World positions of every triangle, as sorted lists of corners (for comparing formats).
fn triangles(s: &Scene) -> Vec<[[i64; 3]; 3]> {
    let q = |v: Vec3| [(v.x * 1e4).round() as i64, (v.y * 1e4).round() as i64, (v.z * 1e4).round() as i64];
    let mut out: Vec<[[i64; 3]; 3]> = s
        .meshes
        .iter()
        .flat_map(|m| {
            m.indices.iter().map(|t| {
                let mut c = t.map(|i| q(m.positions[i as usize]));
                c.sort();
                c
            })
        })
        .collect();
    out.sort();
    out
}

#[test]
fn gltf_hierarchy_transforms_normals_and_uvs() {
    let dir = tmpdir("gltf-hier");
    let b = quad_bin();
    write(&dir, "quad.bin", &b.data);
    let body = format!("{HIERARCHY},{QUAD_MESH},{}", diffuse_material(""));
    let path = write(&dir, "quad.gltf", b.json(Some("quad.bin"), &body));
    let s = load(&path).unwrap();
    assert_eq!(s.meshes.len(), 1);
    let m = &s.meshes[0];
    assert_eq!(m.indices.len(), 2);
    let world = hierarchy_world();
    for (i, p) in QUAD_P.chunks(3).enumerate() {
        let want = world.transform_point3(DVec3::new(p[0].into(), p[1].into(), p[2].into())).as_vec3();
        assert!(close(m.positions[i], want), "{i}: {} vs {want}", m.positions[i]);
    }
    // The quad's +z normal turned 90° about +y is +x.
    let fnv = m.file_normals.as_ref().unwrap();
    assert!(fnv.iter().flatten().all(|n| close(*n, Vec3::X)), "{fnv:?}");
    // uvs are stored with v up: glTF (0, 1) (bottom-left corner of the image) becomes (0, 0).
    let uvs = m.uvs.as_ref().unwrap();
    assert_eq!(uvs[0], [Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0), Vec2::new(1.0, 1.0)]);
    assert!(
        matches!(s.materials[m.material as usize].kind, MaterialKind::Diffuse { reflectance } if close(reflectance, Vec3::new(0.2, 0.4, 0.6)))
    );
    // No camera, no light: warned, and an ambient light is added.
    assert!(s.camera.is_none());
    assert!(s.warnings.iter().any(|w| w.contains("no perspective camera")), "{:?}", s.warnings);
    assert!(matches!(s.lights.as_slice(), [Light::Ambient { radiance }] if *radiance == Vec3::ONE));
    assert!(s.warnings.iter().any(|w| w.contains("ambient light")), "{:?}", s.warnings);

    // The same file as .glb gives the same scene.
    let glb = write(&dir, "quad.glb", b.glb(&body));
    let g = load(&glb).unwrap();
    assert_eq!(g.meshes[0].positions, m.positions);
    assert_eq!(g.meshes[0].indices, m.indices);
}

#[test]
fn gltf_negative_determinant_keeps_the_facing() {
    let dir = tmpdir("gltf-mirror");
    let b = quad_bin();
    let data = base64(&b.data);
    let body = format!(
        r#""nodes":[{{"scale":[1,1,-1],"mesh":0}}],"scenes":[{{"nodes":[0]}}],{QUAD_MESH},{}"#,
        diffuse_material("")
    );
    let path = write(&dir, "m.gltf", b.json(Some(&format!("data:application/octet-stream;base64,{data}")), &body));
    let s = load(&path).unwrap();
    let m = &s.meshes[0];
    // Mirrored in z, the winding is reversed so the geometric normal still agrees with the
    // (mirrored) file normal, −z.
    let [a, bb, c] = m.indices[0].map(|i| m.positions[i as usize]);
    assert!((bb - a).cross(c - a).z < 0.0);
    assert!(m.file_normals.as_ref().unwrap()[0].iter().all(|n| close(*n, Vec3::NEG_Z)));
}

fn base64(b: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for c in b.chunks(3) {
        let n =
            (u32::from(c[0]) << 16) | (u32::from(*c.get(1).unwrap_or(&0)) << 8) | u32::from(*c.get(2).unwrap_or(&0));
        for k in 0..4 {
            if k <= c.len() {
                s.push(A[((n >> (18 - 6 * k)) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

#[test]
fn gltf_cameras_and_every_light_kind() {
    let dir = tmpdir("gltf-lights");
    let b = quad_bin();
    write(&dir, "q.bin", &b.data);
    // A camera at (0, 0, 5) looking down −z; lights: point at (1, 2, 3), spot turned to look
    // down (−y), directional turned 90° about +y (−z → −x).
    let s2 = std::f64::consts::FRAC_1_SQRT_2;
    let body = format!(
        r#""extensionsUsed":["KHR_lights_punctual"],
"extensions":{{"KHR_lights_punctual":{{"lights":[
  {{"type":"point","color":[1,0.5,0.25],"intensity":8}},
  {{"type":"spot","intensity":2,"spot":{{"innerConeAngle":0.2,"outerConeAngle":0.5}}}},
  {{"type":"directional","color":[1,1,1],"intensity":3}}]}}}},
"cameras":[{{"type":"perspective","perspective":{{"yfov":0.6,"aspectRatio":2.0,"znear":0.1,"zfar":50}}}}],
"scenes":[{{"nodes":[0,1,2,3,4]}}],
"nodes":[
  {{"camera":0,"translation":[0,0,5]}},
  {{"mesh":0}},
  {{"translation":[1,2,3],"extensions":{{"KHR_lights_punctual":{{"light":0}}}}}},
  {{"translation":[0,4,0],"rotation":[-{s2},0,0,{s2}],"extensions":{{"KHR_lights_punctual":{{"light":1}}}}}},
  {{"rotation":[0,{s2},0,{s2}],"extensions":{{"KHR_lights_punctual":{{"light":2}}}}}}],
{QUAD_MESH},{}"#,
        diffuse_material("")
    );
    let path = write(&dir, "l.gltf", b.json(Some("q.bin"), &body));
    let s = load(&path).unwrap();
    let cam = s.camera.unwrap();
    assert!((cam.vfov - 0.6f64.to_degrees()).abs() < 1e-5);
    let hfov = 2.0 * (0.3f64.tan() * 2.0).atan().to_degrees();
    assert!((cam.hfov - hfov).abs() < 1e-5, "{}", cam.hfov);
    assert!((cam.znear - 0.1).abs() < 1e-6 && (cam.zfar - 50.0).abs() < 1e-6);
    assert!((cam.camera_to_world.w_axis.truncate() - DVec3::new(0.0, 0.0, 5.0)).length() < 1e-12);
    assert_eq!(s.lights.len(), 3, "{:?}", s.lights);
    match s.lights[0] {
        Light::Point { position, intensity, .. } => {
            assert!(close(position, Vec3::new(1.0, 2.0, 3.0)));
            assert!(close(intensity, Vec3::new(8.0, 4.0, 2.0)));
        }
        ref l => panic!("{l:?}"),
    }
    match s.lights[1] {
        Light::Spot { position, direction, intensity, falloff_angle, falloff_exponent, .. } => {
            assert!(close(position, Vec3::new(0.0, 4.0, 0.0)));
            assert!(close(direction, Vec3::NEG_Y), "{direction}");
            assert!(close(intensity, Vec3::splat(2.0)));
            assert!((falloff_angle - 2.0 * 0.5f32.to_degrees()).abs() < 1e-4);
            assert_eq!(falloff_exponent, 0.0);
        }
        ref l => panic!("{l:?}"),
    }
    match s.lights[2] {
        Light::Directional { direction, radiance } => {
            assert!(close(direction, Vec3::NEG_X), "{direction}");
            assert!(close(radiance, Vec3::splat(3.0)));
        }
        ref l => panic!("{l:?}"),
    }
    assert!(s.warnings.iter().any(|w| w.contains("inner cone")), "{:?}", s.warnings);
    assert!(!s.warnings.iter().any(|w| w.contains("ambient")), "{:?}", s.warnings);
}

#[test]
fn gltf_materials_emissive_metallic_transmission_and_textures() {
    let dir = tmpdir("gltf-mat");
    let mut b = Bin::default();
    b.floats(&QUAD_P, "VEC3", 3);
    b.floats(&QUAD_UV, "VEC2", 2);
    b.indices(&QUAD_I);
    // Texture 1 (in a buffer view): 2×1, left black, right white (sRGB 188 ≈ linear 0.5).
    let tex_view = b.view(&png(2, 1, |x, _| if x == 0 { [0, 0, 0] } else { [188, 188, 188] }));
    write(&dir, "left-red.png", png(2, 2, |x, _| if x == 0 { [255, 0, 0] } else { [0, 0, 255] }));
    write(&dir, "t.bin", &b.data);
    let prims: Vec<String> = (0..6)
        .map(|m| format!(r#"{{"attributes":{{"POSITION":0,"TEXCOORD_0":1}},"indices":2,"material":{m}}}"#))
        .collect();
    let body = format!(
        r#""extensionsUsed":["KHR_materials_emissive_strength","KHR_materials_transmission","KHR_materials_ior"],
"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
"meshes":[{{"primitives":[{}]}}],
"images":[{{"uri":"left-red.png"}},{{"bufferView":{tex_view},"mimeType":"image/png"}}],
"samplers":[{{"wrapS":33071,"wrapT":33648}},{{}}],
"textures":[{{"source":0,"sampler":0}},{{"source":1,"sampler":1}}],
"materials":[
  {{"name":"lamp","emissiveFactor":[1,0.5,0.25],"extensions":{{"KHR_materials_emissive_strength":{{"emissiveStrength":4}}}},"pbrMetallicRoughness":{{"metallicFactor":0}}}},
  {{"name":"gold","pbrMetallicRoughness":{{"baseColorFactor":[1,0.8,0.3,1],"metallicFactor":1,"roughnessFactor":0.5}}}},
  {{"name":"water","pbrMetallicRoughness":{{"roughnessFactor":0}},"extensions":{{"KHR_materials_transmission":{{"transmissionFactor":1}},"KHR_materials_ior":{{"ior":1.33}}}}}},
  {{"name":"clamped","pbrMetallicRoughness":{{"metallicFactor":0,"baseColorTexture":{{"index":0}}}}}},
  {{"name":"repeat","pbrMetallicRoughness":{{"metallicFactor":0,"baseColorTexture":{{"index":1}}}}}},
  {{"name":"glass-default-ior","pbrMetallicRoughness":{{"roughnessFactor":0.1}},"extensions":{{"KHR_materials_transmission":{{"transmissionFactor":0.5}}}}}}]"#,
        prims.join(",")
    );
    let path = write(&dir, "t.gltf", b.json(Some("t.bin"), &body));
    let s = load(&path).unwrap();
    assert!(s.warnings.iter().all(|w| !w.contains("ignored")), "{:?}", s.warnings);
    let by = |n: &str| s.materials.iter().find(|m| m.name == n).unwrap();
    assert!(close(by("lamp").emission, Vec3::new(4.0, 2.0, 1.0)));
    assert!(by("lamp").emission().is_some());
    match by("gold").kind {
        MaterialKind::Microfacet { alpha, eta, k } => {
            assert!((alpha - 0.25).abs() < 1e-6);
            let f0 = ((eta - 1.0) * (eta - 1.0) + k * k) / ((eta + 1.0) * (eta + 1.0) + k * k);
            assert!((f0 - Vec3::new(0.999, 0.8, 0.3)).abs().max_element() < 1e-4, "{f0}");
        }
        k => panic!("{k:?}"),
    }
    assert!(
        matches!(by("water").kind, MaterialKind::Glass { ior, roughness, .. } if (ior - 1.33).abs() < 1e-6 && roughness == 0.0)
    );
    assert!(
        matches!(by("glass-default-ior").kind, MaterialKind::Glass { ior, roughness, .. } if ior == 1.5 && (roughness - 0.1).abs() < 1e-6)
    );
    // Texture from a file, clamp-to-edge in s and mirrored in t; red on the left.
    let t = by("clamped").base_color_texture.as_ref().unwrap();
    assert_eq!((t.width, t.height, t.wrap_s, t.wrap_t), (2, 2, Wrap::ClampToEdge, Wrap::MirroredRepeat));
    assert!(close(t.sample(Vec2::new(-3.0, 0.5)), Vec3::X));
    assert!(close(t.sample(Vec2::new(7.0, 0.5)), Vec3::Z));
    // Texture from a buffer view, default sampler (repeat), decoded from sRGB.
    let t = by("repeat").base_color_texture.as_ref().unwrap();
    assert_eq!((t.wrap_s, t.wrap_t), (Wrap::Repeat, Wrap::Repeat));
    assert!((t.sample(Vec2::new(0.75, 0.5)).x - 0.5029).abs() < 1e-3, "{}", t.sample(Vec2::new(0.75, 0.5)));
    assert!(close(t.sample(Vec2::new(1.25, 0.5)), Vec3::ZERO));
    // Emissive geometry lights the scene: no ambient light added.
    assert!(s.lights.is_empty());
}

#[test]
fn gltf_errors_name_the_file_and_where() {
    let dir = tmpdir("gltf-err");
    // Missing file.
    let e = load(&dir.join("none.gltf")).unwrap_err();
    assert!(matches!(e, LoadError::Io { .. }) && e.to_string().contains("none.gltf"), "{e}");
    // JSON syntax: the line and column.
    let p = write(&dir, "bad.gltf", "{\n  \"asset\": {\"version\": \"2.0\"},\n  \"nodes\": [ {\"mesh\": 0 ]\n}\n");
    let e = load(&p).unwrap_err().to_string();
    assert!(e.contains("bad.gltf:3:"), "{e}");
    // Validation: a node referring to a mesh that does not exist.
    let p = write(&dir, "val.gltf", r#"{"asset":{"version":"2.0"},"nodes":[{"mesh":3}]}"#);
    let e = load(&p).unwrap_err().to_string();
    assert!(e.contains("val.gltf") && e.contains("nodes[0].mesh"), "{e}");
    // Index out of range.
    let mut b = Bin::default();
    b.floats(&QUAD_P, "VEC3", 3);
    b.indices(&[0, 1, 9]);
    write(&dir, "i.bin", &b.data);
    let body = r#""scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],"meshes":[{"primitives":[{"attributes":{"POSITION":0},"indices":1}]}]"#;
    let p = write(&dir, "idx.gltf", b.json(Some("i.bin"), body));
    let e = load(&p).unwrap_err().to_string();
    assert!(e.contains("idx.gltf") && e.contains("index 9 is out of range"), "{e}");
    // An accessor claiming more elements than its buffer view holds: refused before reading.
    let json = b.json(Some("i.bin"), body).replace(r#""count":4"#, r#""count":400000000"#);
    let p = write(&dir, "count.gltf", json);
    let e = load(&p).unwrap_err().to_string();
    assert!(e.contains("do not fit in buffer view"), "{e}");
    // A missing external buffer.
    let p = write(&dir, "nobin.gltf", b.json(Some("gone.bin"), body));
    let e = load(&p).unwrap_err().to_string();
    assert!(e.contains("nobin.gltf") && e.contains("gone.bin"), "{e}");
    // A buffer shorter than it says.
    write(&dir, "short.bin", &b.data[..8]);
    let p = write(&dir, "short.gltf", b.json(Some("short.bin"), body));
    let e = load(&p).unwrap_err().to_string();
    assert!(e.contains("declares"), "{e}");
    // A truncated .glb.
    let glb = b.glb(body);
    let p = write(&dir, "cut.glb", &glb[..glb.len() - 10]);
    assert!(load(&p).is_err());
}

const OBJ_QUAD: &str = "# a quad with uvs and normals\nmtllib quad.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\nusemtl red\nf 1/1/1 2/2/1 3/3/1 4/4/1\n";

#[test]
fn obj_geometry_materials_and_textures() {
    let dir = tmpdir("obj");
    write(
        &dir,
        "quad.mtl",
        "newmtl red\nKd 0.8 0.1 0.1\nmap_Kd -s 1 1 1 checker.png\n\nnewmtl metal\nKd 0.1 0.1 0.1\nKs 0.9 0.9 0.9\nNs 98\n\nnewmtl glow\nKd 0.5 0.5 0.5\nKe 2 2 2\n\nnewmtl glass\nKd 1 1 1\nNi 1.33\nd 0.2\n\nnewmtl glass7\nillum 7\n",
    );
    write(&dir, "checker.png", png(2, 2, |x, y| if (x + y) % 2 == 0 { [255, 255, 255] } else { [0, 0, 0] }));
    let mut obj = OBJ_QUAD.to_string();
    for (i, m) in ["metal", "glow", "glass", "glass7"].iter().enumerate() {
        obj += &format!("o part{i}\nusemtl {m}\nf -4 -3 -2\n");
    }
    let path = write(&dir, "quad.obj", &obj);
    let s = load(&path).unwrap();
    assert!(s.warnings.iter().any(|w| w.contains("no camera")), "{:?}", s.warnings);
    assert_eq!(s.triangle_count(), 2 + 4);
    let m = &s.meshes[0];
    assert_eq!(m.indices, vec![[0, 1, 2], [0, 2, 3]]);
    assert_eq!(m.positions[2], Vec3::new(1.0, 1.0, 0.0));
    assert_eq!(m.uvs.as_ref().unwrap()[0], [Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0), Vec2::new(1.0, 1.0)]);
    assert!(m.file_normals.as_ref().unwrap().iter().flatten().all(|n| *n == Vec3::Z));
    let mat = |mesh: usize| &s.materials[s.meshes[mesh].material as usize];
    assert_eq!(mat(0).name, "red");
    assert!(
        matches!(mat(0).kind, MaterialKind::Diffuse { reflectance } if close(reflectance, Vec3::new(0.8, 0.1, 0.1)))
    );
    let t = mat(0).base_color_texture.as_ref().unwrap();
    assert_eq!((t.width, t.height), (2, 2));
    // Bottom-left texel (row 1, column 0) is black; v = 0.25 is the bottom row.
    assert!(close(t.sample(Vec2::new(0.25, 0.25)), Vec3::ZERO));
    assert!(close(t.sample(Vec2::new(0.25, 0.75)), Vec3::ONE));
    match mat(1).kind {
        MaterialKind::Microfacet { alpha, .. } => assert!((alpha - (2.0f32 / 100.0).sqrt()).abs() < 1e-6),
        k => panic!("{k:?}"),
    }
    assert!(close(mat(2).emission, Vec3::splat(2.0)) && matches!(mat(2).kind, MaterialKind::Diffuse { .. }));
    assert!(matches!(mat(3).kind, MaterialKind::Glass { ior, .. } if (ior - 1.33).abs() < 1e-6));
    assert!(matches!(mat(4).kind, MaterialKind::Glass { ior, .. } if ior == 1.5));
    // The emitter lights the scene.
    assert!(s.lights.is_empty());
}

#[test]
fn obj_missing_mtl_is_a_warning_and_bad_input_an_error_with_a_line() {
    let dir = tmpdir("obj-err");
    let path = write(&dir, "nomtl.obj", OBJ_QUAD);
    let s = load(&path).unwrap();
    assert!(s.warnings.iter().any(|w| w.contains("nomtl.obj:2") && w.contains("quad.mtl")), "{:?}", s.warnings);
    assert!(
        matches!(s.materials[s.meshes[0].material as usize].kind, MaterialKind::Diffuse { reflectance } if reflectance == Vec3::splat(0.5))
    );
    assert!(matches!(s.lights.as_slice(), [Light::Ambient { .. }]));

    let p = write(&dir, "range.obj", OBJ_QUAD.replace("f 1/1/1 2/2/1 3/3/1 4/4/1", "f 1 2 9"));
    let e = load(&p).unwrap_err().to_string();
    assert!(e.contains("range.obj:13:") && e.contains("vertex 9"), "{e}");
    let p = write(&dir, "uvrange.obj", OBJ_QUAD.replace("4/4/1", "4/5/1"));
    let e = load(&p).unwrap_err().to_string();
    assert!(e.contains("uvrange.obj:13:") && e.contains("texture coordinate 5"), "{e}");
    let p = write(&dir, "num.obj", OBJ_QUAD.replace("v 1 1 0", "v 1 x 0"));
    let e = load(&p).unwrap_err().to_string();
    assert!(e.contains("num.obj:5:") && e.contains("position"), "{e}");
    write(&dir, "quad.mtl", "newmtl red\nKd 0.8 0.1\n");
    let p = write(&dir, "badmtl.obj", OBJ_QUAD);
    let e = load(&p).unwrap_err().to_string();
    assert!(e.contains("quad.mtl:2:") && e.contains("Kd"), "{e}");
    write(&dir, "quad.mtl", "newmtl red\nNs shiny\n");
    let e = load(&p).unwrap_err().to_string();
    assert!(e.contains("quad.mtl:2:"), "{e}");
    let p = write(&dir, "bin.obj", b"v 0 0 0\n\xff\xfe\n");
    let e = load(&p).unwrap_err().to_string();
    assert!(e.contains("bin.obj:2:") && e.contains("UTF-8"), "{e}");
}

#[test]
fn the_same_geometry_from_four_formats_gives_the_same_triangles() {
    let dir = tmpdir("same");
    // A unit quad, placed by the transform T(1, 0, 0) · R_y(90°) · S(2) · T(0, 1, 0).
    let world = hierarchy_world();
    let placed: Vec<Vec3> = QUAD_P
        .chunks(3)
        .map(|p| world.transform_point3(DVec3::new(p[0].into(), p[1].into(), p[2].into())).as_vec3())
        .collect();
    let ply = format!(
        "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n{}\n4 0 1 2 3\n",
        placed.iter().map(|p| format!("{} {} {}", p.x, p.y, p.z)).collect::<Vec<_>>().join("\n")
    );
    let from_ply = load(&write(&dir, "q.ply", ply)).unwrap();
    let b = quad_bin();
    write(&dir, "q.bin", &b.data);
    let from_gltf = load(&write(
        &dir,
        "q.gltf",
        b.json(Some("q.bin"), &format!("{HIERARCHY},{QUAD_MESH},{}", diffuse_material(""))),
    ))
    .unwrap();
    write(&dir, "q.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n");
    // The native file places the OBJ with the same transform, as a matrix and as T·R·S.
    let m = world.transpose().to_cols_array();
    let from_toml = load(&write(&dir, "q.toml", format!("[[mesh]]\nfile = \"q.obj\"\nmatrix = {m:?}\n"))).unwrap();
    let from_trs = load(&write(
        &dir,
        "trs.toml",
        "[[mesh]]\nvertices = [[0,1,0],[1,1,0],[1,2,0],[0,2,0]]\nfaces = [[0,1,2,3]]\ntranslate = [1,0,0]\nrotate = [0,1,0,90]\nscale = 2\n",
    ))
    .unwrap();
    let want = triangles(&from_ply);
    assert_eq!(want.len(), 2);
    assert_eq!(triangles(&from_gltf), want);
    assert_eq!(triangles(&from_toml), want);
    assert_eq!(triangles(&from_trs), want);
    for s in [&from_ply, &from_gltf, &from_toml, &from_trs] {
        assert_eq!(s.triangle_count(), 2);
        assert!(s.camera.is_none());
        assert!(matches!(s.lights.as_slice(), [Light::Ambient { .. }]), "{:?}", s.lights);
    }
}

#[test]
fn native_scene_every_feature() {
    let dir = tmpdir("native");
    write(&dir, "floor.obj", "v -1 0 -1\nv 1 0 -1\nv 1 0 1\nv -1 0 1\nf 1 4 3 2\n");
    write(&dir, "wood.png", png(1, 1, |_, _| [255, 255, 255]));
    let toml = r#"
[render]
spp = 16
max_depth = 4
light_samples = 2
resolution = [200, 100]
seed = 7

[camera]
position = [0, 1, 4]
target = [0, 1, 0]
vfov = 30

[[material]]
name = "white"
kind = "diffuse"
reflectance = 0.8
texture = "wood.png"
wrap = "clamp"

[[material]]
name = "water"
kind = "glass"
ior = 1.33

[[material]]
name = "silver"
kind = "microfacet"
alpha = 0.05
f0 = [0.97, 0.96, 0.91]

[[material]]
name = "lamp"
kind = "emission"
radiance = [4, 4, 3]

[[mesh]]
file = "floor.obj"
material = "white"
scale = [2, 1, 2]

[[sphere]]
center = [0, 1, 0]
radius = 0.5
material = "water"

[[light]]
kind = "area"
position = [0, 2, 0]
edge_x = [0.5, 0, 0]
edge_y = [0, 0, 0.5]
radiance = 10

[[light]]
kind = "point"
position = [1, 1, 1]
intensity = [1, 2, 3]

[[light]]
kind = "spot"
position = [0, 3, 0]
target = [0, 0, 0]
angle = 30

[[light]]
kind = "directional"
direction = [0, -1, 0]
radiance = 2

[[light]]
kind = "ambient"
radiance = 0.1
"#;
    let s = load(&write(&dir, "scene.toml", toml)).unwrap();
    assert_eq!(
        s.render_settings,
        Some(pathtracer_scene::RenderHints {
            spp: Some(16),
            max_depth: Some(4),
            light_samples: Some(2),
            resolution: Some([200, 100]),
            seed: Some(7)
        })
    );
    let cam = s.camera.unwrap();
    assert!((cam.vfov - 30.0).abs() < 1e-9);
    assert!((cam.hfov - 2.0 * ((15f64).to_radians().tan() * 2.0).atan().to_degrees()).abs() < 1e-9);
    // Looking from (0, 1, 4) to (0, 1, 0): local −z is world −z.
    assert!((cam.camera_to_world.transform_vector3(DVec3::NEG_Z) - DVec3::NEG_Z).length() < 1e-12);
    assert_eq!(s.meshes.len(), 1);
    assert!(s.meshes[0].positions.iter().any(|p| *p == Vec3::new(2.0, 0.0, 2.0)));
    let white = &s.materials[s.meshes[0].material as usize];
    assert_eq!(white.name, "white");
    assert_eq!(white.base_color_texture.as_ref().unwrap().wrap_s, Wrap::ClampToEdge);
    assert!(
        matches!(s.materials[s.spheres[0].material as usize].kind, MaterialKind::Glass { ior, .. } if (ior - 1.33).abs() < 1e-6)
    );
    let kinds: Vec<&str> = s.lights.iter().map(Light::kind_name).collect();
    assert_eq!(kinds, ["area", "point", "spot", "directional", "ambient"]);
    match s.lights[0] {
        Light::Area { normal, .. } => assert!(close(normal, Vec3::NEG_Y), "{normal}"),
        _ => unreachable!(),
    }
    match s.lights[2] {
        Light::Spot { direction, falloff_angle, .. } => assert!(close(direction, Vec3::NEG_Y) && falloff_angle == 30.0),
        _ => unreachable!(),
    }
    assert!(!s.warnings.iter().any(|w| w.contains("ambient light")), "{:?}", s.warnings);

    // CS184 placement: looking at the centre of the bounding box.
    let s =
        load(&write(&dir, "p.toml", "[camera]\nplacement = \"cs184\"\n[[sphere]]\ncenter = [0, 1, 0]\nradius = 1\n"))
            .unwrap();
    let cam = s.camera.unwrap();
    let eye = cam.camera_to_world.w_axis.truncate();
    assert!((eye - DVec3::new(0.0, 1.0, 1.5 * 12f64.sqrt())).length() < 1e-5, "{eye}");
}

#[test]
fn native_errors_name_the_line() {
    let dir = tmpdir("native-err");
    let e = load(&write(&dir, "typo.toml", "[camera]\nposition = [0, 0, 1]\ntraget = [0, 0, 0]\n"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("typo.toml:3:") && e.contains("traget"), "{e}");
    let e = load(&write(&dir, "mat.toml", "\n[[sphere]]\ncenter = [0, 0, 0]\nradius = 1\nmaterial = \"nope\"\n"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("mat.toml:2:") && e.contains("no material is named 'nope'"), "{e}");
    let e = load(&write(&dir, "file.toml", "[[mesh]]\nfile = \"missing.obj\"\n")).unwrap_err().to_string();
    assert!(e.contains("file.toml:1:") && e.contains("missing.obj"), "{e}");
    let e = load(&write(&dir, "syntax.toml", "a = [1, 2\n")).unwrap_err().to_string();
    assert!(e.contains("syntax.toml:"), "{e}");
    let e = load(&write(&dir, "kind.toml", "[[light]]\nkind = \"laser\"\n")).unwrap_err().to_string();
    assert!(e.contains("kind.toml:1:") && e.contains("laser"), "{e}");
    let e = load(&write(&dir, "face.toml", "[[mesh]]\nvertices = [[0,0,0],[1,0,0],[0,1,0]]\nfaces = [[0,1,5]]\n"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("vertex 5"), "{e}");
}

#[test]
fn the_example_scenes_load() {
    let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes");
    let s = load(&scenes.join("example.toml")).unwrap();
    assert!(s.camera.is_some() && !s.meshes.is_empty() && !s.spheres.is_empty());
    assert!(s.lights.iter().any(|l| matches!(l, Light::Area { .. })));
    assert!(s.lights.iter().any(|l| matches!(l, Light::Point { .. })));
    let s = load(&scenes.join("art.toml")).unwrap();
    assert!(s.camera.is_some());
    let glass: Vec<_> = s
        .spheres
        .iter()
        .filter(|sp| matches!(s.materials[sp.material as usize].kind, MaterialKind::Glass { ior, .. } if (ior - 1.33).abs() < 1e-6))
        .collect();
    assert_eq!(glass.len(), 5);
    let floor_mirror =
        s.meshes.iter().any(|m| matches!(s.materials[m.material as usize].kind, MaterialKind::Mirror { .. }));
    assert!(floor_mirror);
}

#[test]
fn default_camera_frames_the_bounds() {
    let mut b = pathtracer_math::Bounds3::EMPTY;
    b.grow(Vec3::new(-1.0, 0.0, -1.0));
    b.grow(Vec3::new(1.0, 2.0, 1.0));
    let cam = pathtracer_scene::CameraDesc::framing(&b, DVec3::Z, 40.0, 2.0);
    let eye = cam.camera_to_world.w_axis.truncate();
    assert!((eye - DVec3::new(0.0, 1.0, 1.5 * 12f64.sqrt())).length() < 1e-5, "{eye}");
    assert!((cam.camera_to_world.transform_vector3(DVec3::NEG_Z) - DVec3::NEG_Z).length() < 1e-9);
    assert!((cam.hfov - 2.0 * (20f64.to_radians().tan() * 2.0).atan().to_degrees()).abs() < 1e-9);
    // Looking straight down works too (up is then −z).
    let cam = pathtracer_scene::CameraDesc::framing(&b, DVec3::Y, 40.0, 1.0);
    assert!((cam.camera_to_world.transform_vector3(DVec3::NEG_Z) - DVec3::NEG_Y).length() < 1e-9);
}

#[test]
fn the_data_files_agree_on_positions_uvs_and_normals() {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let scenes: Vec<Scene> =
        ["quad.gltf", "quad.obj", "quad.ply"].iter().map(|f| load(&data.join(f)).unwrap()).collect();
    let want = triangles(&scenes[0]);
    assert_eq!(want.len(), 2);
    for s in &scenes {
        assert_eq!(triangles(s), want);
        let m = &s.meshes[0];
        // Every format's uv (v up) at the corner (1, 1, −1) is (1, 1).
        let uvs = m.uvs.as_ref().unwrap();
        for (t, tri) in m.indices.iter().enumerate() {
            for (k, &i) in tri.iter().enumerate() {
                if m.positions[i as usize] == Vec3::new(1.0, 1.0, -1.0) {
                    assert_eq!(uvs[t][k], Vec2::new(1.0, 1.0));
                }
            }
        }
        assert!(m.normals.iter().all(|n| close(*n, Vec3::Z)));
    }
}

#[test]
fn the_projects_cornell_box_is_the_same_box_in_both_formats() {
    // scenes/tools/make_cornell.py writes cornell.toml (native, Y up) and cornell.dae (CS184's
    // Z-up COLLADA) from one table: loaded, they are the same walls, spheres and light.
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes");
    let (toml, dae) = (load(&dir.join("cornell.toml")).unwrap(), load(&dir.join("cornell.dae")).unwrap());
    assert_eq!(triangles(&toml), triangles(&dae));
    assert_eq!(toml.spheres.len(), 2);
    for (a, b) in toml.spheres.iter().zip(&dae.spheres) {
        assert!(close(a.center, b.center) && (a.radius - b.radius).abs() < 1e-6, "{a:?} vs {b:?}");
        let kind = |s: &Scene, id: u32| std::mem::discriminant(&s.materials[id as usize].kind);
        assert_eq!(kind(&toml, a.material), kind(&dae, b.material));
    }
    match (&toml.lights[..], &dae.lights[..]) {
        (
            [Light::Area { position: p, normal: n, dim_x: x, dim_y: y, radiance: r }],
            [Light::Area { position: q, normal: m, dim_x: u, dim_y: v, radiance: s }],
        ) => assert!(close(*p, *q) && close(*n, *m) && close(*x, *u) && close(*y, *v) && close(*r, *s)),
        other => panic!("one area light each: {other:?}"),
    }
}
