//! The native scene format (`.toml`): a scene written by hand, assembling meshes from other
//! files with materials, spheres, lights, a camera, an environment map and render settings.
//! `scenes/cornell.toml`, `scenes/example.toml` and `scenes/art.toml` are complete examples.
//!
//! # Format
//! Every file path is relative to the `.toml` file. Colours are `[r, g, b]` or one number
//! (grey). Unknown keys are errors (typos do not pass silently). Errors name the file, line and
//! column.
//! ```toml
//! environment = "sky.exr"          # optional: an .exr/.hdr lat-long map (Scene::environment)
//!
//! [render]                          # optional hints; the CLI's flags override each of them
//! spp = 64
//! max_depth = 5
//! light_samples = 4
//! resolution = [640, 480]
//! seed = 1
//!
//! [camera]                          # optional (absent: viewed from +z, framing the scene)
//! position = [0, 1, 4]
//! target = [0, 1, 0]
//! up = [0, 1, 0]                    # default +Y
//! vfov = 40                         # degrees; or hfov; default vfov 40
//! aspect = 1.333                    # default: resolution's, else 4:3
//! # placement = "cs184"            # instead of position/target: look at the centre of the
//! # direction = [0, 0, 1]          # bounding box from `direction`, at 1.5 × its diagonal
//!
//! [[material]]                      # referenced by name
//! name = "white"
//! kind = "diffuse"                  # diffuse | mirror | glass | refraction | microfacet | emission
//! reflectance = [0.8, 0.8, 0.8]     # diffuse, mirror, glass (default 1; diffuse 0.5)
//! # transmittance = 1               # glass, refraction (default 1)
//! # ior = 1.5                       # glass, refraction (default 1.5)
//! # roughness = 0                   # glass, refraction (default 0)
//! # alpha = 0.3                     # microfacet roughness α (default 0.5)
//! # eta = [0.2, 0.9, 1.1]           # microfacet complex IOR (default 1 / 0) …
//! # k = [3.9, 2.4, 2.2]
//! # f0 = [0.95, 0.64, 0.54]         # … or its normal-incidence colour (eta = 1, k from F0)
//! # radiance = 10                   # emission
//! # emission = 0                    # extra emission on top of any kind
//! # texture = "wood.png"            # base-colour texture (PNG/JPEG, sRGB)
//! # wrap = "repeat"                 # repeat | clamp | mirror
//!
//! [[mesh]]
//! file = "floor.obj"                # .obj, .ply, .gltf, .glb or .dae: its meshes, spheres and
//! material = "white"                # materials (lights and cameras of the file are ignored);
//! translate = [0, 0, 0]             # `material` replaces all of its materials
//! rotate = [0, 1, 0, 90]            # axis x y z, degrees
//! scale = 2                         # or [sx, sy, sz]; the transform is T · R · S
//! # matrix = [16 numbers, row-major]  instead of translate/rotate/scale
//!
//! [[mesh]]                          # an inline mesh: polygons fanned into triangles
//! vertices = [[-1, 0, -1], [1, 0, -1], [1, 0, 1], [-1, 0, 1]]
//! faces = [[0, 3, 2, 1]]
//! material = "white"
//!
//! [[sphere]]
//! center = [0, 1, 0]
//! radius = 0.5
//! material = "white"                # default: diffuse 0.5
//!
//! [[light]]
//! kind = "area"                     # a one-sided parallelogram
//! position = [0, 1.98, 0]           # centre
//! edge_x = [0.5, 0, 0]              # full edges; emits towards normalize(edge_x × edge_y)
//! edge_y = [0, 0, 0.5]              # unless `normal` is given
//! radiance = 15
//! # kind = "point":       position, intensity
//! # kind = "spot":        position, direction (or target), intensity, angle (full cone,
//! #                       degrees, default 45), exponent (default 0)
//! # kind = "directional": direction (the way light travels), radiance
//! # kind = "ambient":     radiance
//! ```
//! A scene with no light, emitter or environment gets an ambient light of radiance 1 and a
//! warning, as every format does ([`crate::load`]).
use crate::texture::{Texture, Wrap};
use crate::{
    Attenuation, CameraDesc, Light, LoadError, Location, Material, MaterialId, MaterialKind, Mesh, RenderHints, Scene,
    Sphere,
};
use pathtracer_math::{Bounds3, DMat4, DVec3, DVec4, Vec3};
use serde::Deserialize;
use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;
use toml::Spanned;

type Res<T> = Result<T, LoadError>;

/// Loads a native `.toml` scene and the files it names.
///
/// # Errors
/// See [`LoadError`].
pub fn load(path: &Path) -> Res<Scene> {
    let bytes = std::fs::read(path).map_err(|source| LoadError::Io { path: path.to_path_buf(), source })?;
    parse(&bytes, path)
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileToml {
    environment: Option<Spanned<String>>,
    render: Option<RenderToml>,
    camera: Option<Spanned<CameraToml>>,
    #[serde(default)]
    material: Vec<Spanned<MaterialToml>>,
    #[serde(default)]
    mesh: Vec<Spanned<MeshToml>>,
    #[serde(default)]
    sphere: Vec<Spanned<SphereToml>>,
    #[serde(default)]
    light: Vec<Spanned<LightToml>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RenderToml {
    spp: Option<u32>,
    max_depth: Option<u32>,
    light_samples: Option<u32>,
    resolution: Option<[u32; 2]>,
    seed: Option<u64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraToml {
    position: Option<[f64; 3]>,
    target: Option<[f64; 3]>,
    up: Option<[f64; 3]>,
    vfov: Option<f64>,
    hfov: Option<f64>,
    aspect: Option<f64>,
    znear: Option<f64>,
    zfar: Option<f64>,
    placement: Option<String>,
    direction: Option<[f64; 3]>,
}

#[derive(Deserialize, Clone, Copy)]
#[serde(untagged)]
enum Color {
    Grey(f32),
    Rgb([f32; 3]),
}

impl Color {
    fn get(self) -> Vec3 {
        match self {
            Self::Grey(g) => Vec3::splat(g),
            Self::Rgb(c) => Vec3::from_array(c),
        }
    }
}

#[derive(Deserialize, Clone, Copy)]
#[serde(untagged)]
enum Scale {
    Uniform(f64),
    Axes([f64; 3]),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MaterialToml {
    name: String,
    kind: String,
    reflectance: Option<Color>,
    transmittance: Option<Color>,
    ior: Option<f32>,
    roughness: Option<f32>,
    alpha: Option<f32>,
    eta: Option<Color>,
    k: Option<Color>,
    f0: Option<Color>,
    radiance: Option<Color>,
    emission: Option<Color>,
    texture: Option<String>,
    wrap: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MeshToml {
    file: Option<String>,
    vertices: Option<Vec<[f64; 3]>>,
    faces: Option<Vec<Vec<u32>>>,
    material: Option<String>,
    translate: Option<[f64; 3]>,
    rotate: Option<[f64; 4]>,
    scale: Option<Scale>,
    matrix: Option<[f64; 16]>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SphereToml {
    center: [f32; 3],
    radius: f32,
    material: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LightToml {
    kind: String,
    position: Option<[f32; 3]>,
    direction: Option<[f32; 3]>,
    target: Option<[f32; 3]>,
    normal: Option<[f32; 3]>,
    edge_x: Option<[f32; 3]>,
    edge_y: Option<[f32; 3]>,
    radiance: Option<Color>,
    intensity: Option<Color>,
    angle: Option<f32>,
    exponent: Option<f32>,
}

/// 1-based line and column of byte `offset` in `text`.
fn location(text: &str, offset: usize) -> Location {
    let offset = offset.min(text.len());
    let before = text.get(..offset).unwrap_or(text);
    let line = before.bytes().filter(|&b| b == b'\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    Location { line: u32::try_from(line).unwrap_or(u32::MAX), col: u32::try_from(col).unwrap_or(u32::MAX) }
}

/// Parses a native scene; the files it names are read relative to `path`'s folder.
///
/// # Errors
/// See [`LoadError`].
pub fn parse(bytes: &[u8], path: &Path) -> Res<Scene> {
    parse_impl(bytes, path, true)
}

/// Parses a native scene without reading any other file (every `file`, `texture` and
/// `environment` is then an error): for fuzzing.
///
/// # Errors
/// See [`LoadError`].
pub fn parse_standalone(bytes: &[u8], path: &Path) -> Res<Scene> {
    parse_impl(bytes, path, false)
}

fn parse_impl(bytes: &[u8], path: &Path, read_files: bool) -> Res<Scene> {
    let text = std::str::from_utf8(bytes).map_err(|e| LoadError::Invalid {
        path: path.to_path_buf(),
        loc: location(&String::from_utf8_lossy(&bytes[..e.valid_up_to()]), e.valid_up_to()),
        element: "toml".into(),
        message: "the file is not UTF-8 text".into(),
    })?;
    let file: FileToml = toml::from_str(text).map_err(|e| LoadError::Invalid {
        path: path.to_path_buf(),
        loc: e.span().map_or(Location { line: 1, col: 1 }, |s| location(text, s.start)),
        element: "toml".into(),
        message: e.message().trim_end().to_string(),
    })?;
    let b = Builder {
        text,
        path,
        dir: path.parent().unwrap_or(Path::new("")),
        read_files,
        files: std::cell::RefCell::new(vec![path.to_path_buf()]),
    };
    let mut scene = b.build(file)?;
    scene.files = b.files.into_inner();
    Ok(scene)
}

struct Builder<'a> {
    text: &'a str,
    path: &'a Path,
    dir: &'a Path,
    read_files: bool,
    /// The files read so far, this one first.
    files: std::cell::RefCell<Vec<std::path::PathBuf>>,
}

impl Builder<'_> {
    fn err<T>(&self, span: &Spanned<T>, element: &str, message: impl Into<String>) -> LoadError {
        LoadError::Invalid {
            path: self.path.to_path_buf(),
            loc: location(self.text, span.span().start),
            element: element.into(),
            message: message.into(),
        }
    }

    fn read(&self, rel: &str) -> Result<Vec<u8>, String> {
        if !self.read_files {
            return Err("this parser reads no other file".into());
        }
        let p = self.dir.join(rel);
        let bytes = std::fs::read(&p).map_err(|e| format!("cannot read {}: {e}", p.display()))?;
        self.files.borrow_mut().push(p);
        Ok(bytes)
    }

    fn build(&self, file: FileToml) -> Res<Scene> {
        let mut scene = Scene::default();
        // Materials.
        let mut by_name: HashMap<String, MaterialId> = HashMap::new();
        for m in &file.material {
            let mat = self.material(m)?;
            if by_name.insert(mat.name.clone(), scene.materials.len() as MaterialId).is_some() {
                return Err(self.err(m, "material", format!("a second material is named '{}'", mat.name)));
            }
            scene.materials.push(mat);
        }
        let mut default_material: Option<MaterialId> = None;
        let mut default_id = |scene: &mut Scene| {
            *default_material.get_or_insert_with(|| {
                scene.materials.push(Material::default_diffuse());
                (scene.materials.len() - 1) as MaterialId
            })
        };
        let find = |span: &dyn Fn(String) -> LoadError, name: &Option<String>| -> Res<Option<MaterialId>> {
            match name {
                None => Ok(None),
                Some(n) => by_name.get(n).copied().map(Some).ok_or_else(|| span(format!("no material is named '{n}'"))),
            }
        };
        // Meshes.
        for (index, sp) in file.mesh.iter().enumerate() {
            let m = sp.get_ref();
            let override_id = find(&|msg| self.err(sp, "mesh", msg), &m.material)?;
            let transform = self.transform(sp)?;
            let det = transform.determinant();
            if !(det.abs() > 0.0) || !transform.is_finite() {
                return Err(self.err(sp, "mesh", "the transform is degenerate (zero scale) or not finite"));
            }
            let normal_matrix = transform.inverse().transpose();
            let mut sub = match (&m.file, &m.vertices, &m.faces) {
                (Some(f), None, None) => {
                    if !self.read_files {
                        return Err(self.err(
                            sp,
                            "mesh",
                            format!("cannot read '{f}': this parser reads no other file"),
                        ));
                    }
                    let p = self.dir.join(f);
                    if p.extension().is_some_and(|e| e.eq_ignore_ascii_case("toml")) {
                        return Err(self.err(
                            sp,
                            "mesh",
                            format!(
                                "'{f}' is a native .toml scene; a [[mesh]] file must be geometry (.dae, .ply, .obj, .gltf, .glb): native scenes do not include one another"
                            ),
                        ));
                    }
                    crate::load_geometry(&p).map_err(|e| match e {
                        LoadError::Io { source, .. } => {
                            self.err(sp, "mesh", format!("cannot read {}: {source}", p.display()))
                        }
                        other => other,
                    })?
                }
                (None, Some(v), Some(faces)) => {
                    let mut s = Scene::default();
                    s.materials.push(Material::default_diffuse());
                    let positions: Vec<Vec3> = v.iter().map(|p| DVec3::from_array(*p).as_vec3()).collect();
                    let mut indices = Vec::new();
                    for (fi, face) in faces.iter().enumerate() {
                        if let Some(&bad) = face.iter().find(|&&i| i as usize >= positions.len()) {
                            return Err(self.err(
                                sp,
                                "mesh",
                                format!(
                                    "face {} refers to vertex {bad}, but there are {} vertices",
                                    fi + 1,
                                    positions.len()
                                ),
                            ));
                        }
                        if face.len() < 3 {
                            return Err(self.err(sp, "mesh", format!("face {} has fewer than 3 vertices", fi + 1)));
                        }
                        for j in 1..face.len() - 1 {
                            indices.push([face[0], face[j], face[j + 1]]);
                        }
                    }
                    s.meshes.push(Mesh {
                        name: format!("mesh{index}"),
                        positions,
                        indices,
                        material: 0,
                        ..Default::default()
                    });
                    s
                }
                _ => {
                    return Err(self.err(sp, "mesh", "a [[mesh]] needs either `file` or both `vertices` and `faces`"));
                }
            };
            if !sub.lights.is_empty() || sub.camera.is_some() {
                scene.warnings.push(format!(
                    "{}:{}: the lights and camera of {} are ignored (place them in the .toml file)",
                    self.path.display(),
                    location(self.text, sp.span().start),
                    m.file.as_deref().unwrap_or("the mesh")
                ));
            }
            scene.warnings.append(&mut sub.warnings);
            self.files.borrow_mut().append(&mut sub.files);
            let offset = scene.materials.len() as MaterialId;
            if override_id.is_none() {
                scene.materials.append(&mut sub.materials);
            }
            let remap = |id: MaterialId| override_id.unwrap_or(id + offset);
            for mut mesh in sub.meshes {
                for p in &mut mesh.positions {
                    *p = transform.transform_point3(p.as_dvec3()).as_vec3();
                }
                if let Some(fnv) = &mut mesh.file_normals {
                    for t in fnv.iter_mut() {
                        for n in t.iter_mut() {
                            let v = normal_matrix * DVec4::new(f64::from(n.x), f64::from(n.y), f64::from(n.z), 0.0);
                            *n = v.truncate().normalize_or_zero().as_vec3();
                        }
                    }
                }
                if det < 0.0 {
                    for t in &mut mesh.indices {
                        t.swap(1, 2);
                    }
                    for t in mesh.file_normals.iter_mut().flatten() {
                        t.swap(1, 2);
                    }
                    for t in mesh.uvs.iter_mut().flatten() {
                        t.swap(1, 2);
                    }
                }
                mesh.material = remap(mesh.material);
                mesh.source_order = [index as u32, mesh.source_order[1], mesh.source_order[2]];
                mesh.compute_vertex_normals();
                scene.meshes.push(mesh);
            }
            for s in sub.spheres {
                scene.spheres.push(Sphere {
                    center: transform.transform_point3(s.center.as_dvec3()).as_vec3(),
                    radius: (f64::from(s.radius) * det.abs().cbrt()) as f32,
                    material: remap(s.material),
                });
            }
        }
        for sp in &file.sphere {
            let s = sp.get_ref();
            let material = match find(&|msg| self.err(sp, "sphere", msg), &s.material)? {
                Some(id) => id,
                None => default_id(&mut scene),
            };
            let center = Vec3::from_array(s.center);
            if !(s.radius > 0.0 && s.radius.is_finite() && center.is_finite()) {
                return Err(self.err(
                    sp,
                    "sphere",
                    format!("radius {} must be positive and the centre finite", s.radius),
                ));
            }
            scene.spheres.push(Sphere { center, radius: s.radius, material });
        }
        for l in &file.light {
            scene.lights.push(self.light(l)?);
        }
        if let Some(env) = &file.environment {
            if !self.read_files {
                return Err(self.err(env, "environment", "this parser reads no other file"));
            }
            scene.environment = Some(crate::envmap::load(&self.dir.join(env.get_ref()))?);
        }
        let aspect_from_resolution = file
            .render
            .as_ref()
            .and_then(|r| r.resolution)
            .and_then(|[w, h]| (w > 0 && h > 0).then(|| f64::from(w) / f64::from(h)));
        if let Some(r) = &file.render {
            scene.render_settings = Some(RenderHints {
                spp: r.spp,
                max_depth: r.max_depth,
                light_samples: r.light_samples,
                resolution: r.resolution,
                seed: r.seed,
            });
        }
        match &file.camera {
            Some(c) => scene.camera = Some(self.camera(c, aspect_from_resolution, &scene.bounds())?),
            None => scene.warnings.push(format!(
                "{}: the file has no [camera]; the default camera is used (viewing the scene from +z, framing its bounding box)",
                self.path.display()
            )),
        }
        Ok(scene)
    }

    fn transform(&self, sp: &Spanned<MeshToml>) -> Res<DMat4> {
        let m = sp.get_ref();
        if let Some(a) = m.matrix {
            if m.translate.is_some() || m.rotate.is_some() || m.scale.is_some() {
                return Err(self.err(sp, "mesh", "`matrix` cannot be combined with translate/rotate/scale"));
            }
            return Ok(DMat4::from_cols_array(&a).transpose());
        }
        let t = DMat4::from_translation(DVec3::from_array(m.translate.unwrap_or([0.0; 3])));
        let r = match m.rotate {
            Some([x, y, z, deg]) => {
                let axis = DVec3::new(x, y, z);
                if !(axis.length_squared() > 0.0) {
                    return Err(self.err(sp, "mesh", "the rotation axis is the zero vector"));
                }
                DMat4::from_axis_angle(axis.normalize(), deg.to_radians())
            }
            None => DMat4::IDENTITY,
        };
        let s = match m.scale {
            Some(Scale::Uniform(s)) => DMat4::from_scale(DVec3::splat(s)),
            Some(Scale::Axes(a)) => DMat4::from_scale(DVec3::from_array(a)),
            None => DMat4::IDENTITY,
        };
        Ok(t * r * s)
    }

    fn material(&self, sp: &Spanned<MaterialToml>) -> Res<Material> {
        let m = sp.get_ref();
        let c = |v: Option<Color>, d: f32| v.map_or(Vec3::splat(d), Color::get);
        let ior = m.ior.unwrap_or(1.5);
        let roughness = m.roughness.unwrap_or(0.0);
        let kind = match m.kind.as_str() {
            "diffuse" => MaterialKind::Diffuse { reflectance: c(m.reflectance, 0.5) },
            "mirror" => MaterialKind::Mirror { reflectance: c(m.reflectance, 1.0) },
            "glass" => MaterialKind::Glass {
                reflectance: c(m.reflectance, 1.0),
                transmittance: c(m.transmittance, 1.0),
                roughness,
                ior,
            },
            "refraction" => MaterialKind::Refraction { transmittance: c(m.transmittance, 1.0), roughness, ior },
            "microfacet" => {
                let (eta, k) = match (m.f0, m.eta, m.k) {
                    (Some(f0), None, None) => crate::conductor_from_f0(f0.get()),
                    (None, eta, k) => (c(eta, 1.0), c(k, 0.0)),
                    _ => return Err(self.err(sp, "material", "give either `f0` or `eta` and `k`, not both")),
                };
                MaterialKind::Microfacet { alpha: m.alpha.unwrap_or(0.5), eta, k }
            }
            "emission" => MaterialKind::Emission { radiance: c(m.radiance, 1.0) },
            other => {
                return Err(self.err(
                    sp,
                    "material",
                    format!(
                        "unknown material kind '{other}' (diffuse, mirror, glass, refraction, microfacet, emission)"
                    ),
                ));
            }
        };
        if !(ior > 0.0) {
            return Err(self.err(sp, "material", format!("index of refraction {ior} must be positive")));
        }
        let mut mat = Material::new(m.name.clone(), kind);
        mat.emission = c(m.emission, 0.0);
        if let Some(t) = &m.texture {
            let wrap = match m.wrap.as_deref() {
                None | Some("repeat") => Wrap::Repeat,
                Some("clamp") => Wrap::ClampToEdge,
                Some("mirror") => Wrap::MirroredRepeat,
                Some(o) => return Err(self.err(sp, "material", format!("unknown wrap '{o}' (repeat, clamp, mirror)"))),
            };
            let tex = self
                .read(t)
                .and_then(|b| Texture::decode_srgb(&b, wrap, wrap))
                .map_err(|e| self.err(sp, "material", format!("texture '{t}': {e}")))?;
            mat.base_color_texture = Some(Arc::new(tex));
        }
        Ok(mat)
    }

    fn light(&self, sp: &Spanned<LightToml>) -> Res<Light> {
        let l = sp.get_ref();
        let need = |v: Option<[f32; 3]>, what: &str| -> Res<Vec3> {
            let v = v.ok_or_else(|| self.err(sp, "light", format!("a {} light needs `{what}`", l.kind)))?;
            let v = Vec3::from_array(v);
            if v.is_finite() { Ok(v) } else { Err(self.err(sp, "light", format!("`{what}` is not finite"))) }
        };
        let colour = |v: Option<Color>| v.map_or(Vec3::ONE, Color::get);
        let direction = || -> Res<Vec3> {
            let d = match (l.direction, l.target, l.position) {
                (Some(d), _, _) => Vec3::from_array(d),
                (None, Some(t), Some(p)) => Vec3::from_array(t) - Vec3::from_array(p),
                _ => return Err(self.err(sp, "light", "needs `direction` (or `position` and `target`)")),
            };
            let d = d.normalize_or_zero();
            if d == Vec3::ZERO { Err(self.err(sp, "light", "the direction is zero or not finite")) } else { Ok(d) }
        };
        let light = match l.kind.as_str() {
            "area" => {
                let (dim_x, dim_y) = (need(l.edge_x, "edge_x")?, need(l.edge_y, "edge_y")?);
                let normal = match l.normal {
                    Some(n) => Vec3::from_array(n).normalize_or_zero(),
                    None => dim_x.cross(dim_y).normalize_or_zero(),
                };
                if normal == Vec3::ZERO || dim_x.cross(dim_y).length_squared() == 0.0 {
                    return Err(self.err(sp, "light", "the area light is degenerate (zero area or normal)"));
                }
                Light::Area {
                    position: need(l.position, "position")?,
                    normal,
                    dim_x,
                    dim_y,
                    radiance: colour(l.radiance),
                }
            }
            "point" => Light::Point {
                position: need(l.position, "position")?,
                intensity: colour(l.intensity),
                attenuation: Attenuation::default(),
            },
            "spot" => Light::Spot {
                position: need(l.position, "position")?,
                direction: direction()?,
                intensity: colour(l.intensity),
                falloff_angle: l.angle.unwrap_or(45.0),
                falloff_exponent: l.exponent.unwrap_or(0.0),
                attenuation: Attenuation::default(),
            },
            "directional" => Light::Directional { direction: direction()?, radiance: colour(l.radiance) },
            "ambient" => Light::Ambient { radiance: colour(l.radiance) },
            other => {
                return Err(self.err(
                    sp,
                    "light",
                    format!("unknown light kind '{other}' (area, point, spot, directional, ambient)"),
                ));
            }
        };
        Ok(light)
    }

    fn camera(&self, sp: &Spanned<CameraToml>, aspect_res: Option<f64>, bounds: &Bounds3) -> Res<CameraDesc> {
        let c = sp.get_ref();
        let aspect = c.aspect.or(aspect_res).unwrap_or(4.0 / 3.0);
        if !(aspect > 0.0 && aspect.is_finite()) {
            return Err(self.err(sp, "camera", format!("aspect {aspect} must be positive")));
        }
        let vfov = match (c.vfov, c.hfov) {
            (Some(v), _) => v,
            (None, Some(h)) => 2.0 * ((h.to_radians() / 2.0).tan() / aspect).atan().to_degrees(),
            (None, None) => 40.0,
        };
        for (v, name) in [(Some(vfov), "vfov"), (c.hfov, "hfov")] {
            if let Some(v) = v
                && !(v > 0.0 && v < 180.0)
            {
                return Err(self.err(sp, "camera", format!("{name} is {v} degrees; it must be in (0, 180)")));
            }
        }
        let mut cam = match c.placement.as_deref() {
            Some("cs184") => {
                if c.position.is_some() || c.target.is_some() {
                    return Err(self.err(sp, "camera", "placement = \"cs184\" replaces position and target"));
                }
                CameraDesc::framing(bounds, DVec3::from_array(c.direction.unwrap_or([0.0, 0.0, 1.0])), vfov, aspect)
            }
            Some(o) => return Err(self.err(sp, "camera", format!("unknown placement '{o}' (only \"cs184\")"))),
            None => {
                let (Some(p), Some(t)) = (c.position, c.target) else {
                    return Err(self.err(sp, "camera", "needs `position` and `target` (or placement = \"cs184\")"));
                };
                let up = DVec3::from_array(c.up.unwrap_or([0.0, 1.0, 0.0]));
                CameraDesc::look_at(DVec3::from_array(p), DVec3::from_array(t), up, vfov, aspect).ok_or_else(|| {
                    self.err(sp, "camera", "position equals target, or up is parallel to the view direction")
                })?
            }
        };
        if let (Some(h), Some(_)) = (c.hfov, c.vfov) {
            cam.hfov = h;
        }
        if let Some(z) = c.znear {
            cam.znear = z;
        }
        if let Some(z) = c.zfar {
            cam.zfar = z;
        }
        Ok(cam)
    }
}
