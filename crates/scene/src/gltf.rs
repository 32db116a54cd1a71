//! The glTF 2.0 loader (`.gltf` with external or `data:` buffers, and binary `.glb`), on top
//! of the `gltf` crate (which parses and validates the JSON).
//!
//! # What is read
//! - The default scene (else the first; with no scene at all, every root node), its node tree
//!   with `matrix` or TRS transforms composed parent × child in `f64`. glTF is Y up, metres:
//!   no conversion.
//! - Mesh primitives of mode triangles, triangle strip or triangle fan (others are warned
//!   about and skipped), indexed or not: `POSITION`, `NORMAL` (kept per corner in
//!   [`Mesh::file_normals`], transformed by the inverse transpose) and `TEXCOORD_0` (float or
//!   normalized integers; stored as (u, 1 − v), see [`crate::texture`]). A node whose world
//!   transform has a negative determinant has its triangles' winding reversed, as glTF says.
//!   One [`Mesh`] per primitive and node.
//! - Perspective cameras (`yfov` → [`CameraDesc::vfov`], `hfov` = 2·atan(tan(yfov/2)·aspect);
//!   with no `aspectRatio`, 4:3 is assumed and a warning given); the first in node order is used.
//! - `KHR_lights_punctual`: `point` → [`Light::Point`] (colour × intensity, glTF's candela
//!   read as radiant intensity in the file's units), `spot` → [`Light::Spot`] with
//!   `falloff_angle` = 2·outerConeAngle in degrees and exponent 0 (a hard edge at the outer
//!   cone: the smooth inner → outer falloff is not modelled; a warning says so when the inner
//!   angle is not 0), `directional` → [`Light::Directional`] (colour × intensity, lux read as
//!   irradiance). Directions are the node's −Z; `range` is ignored (warned).
//! - Materials (metallic–roughness): `emissiveFactor` × `KHR_materials_emissive_strength` →
//!   [`Material::emission`]; `KHR_materials_transmission` factor > 0 → [`MaterialKind::Glass`]
//!   (transmittance = baseColor, reflectance 1, roughness, ior from `KHR_materials_ior`,
//!   default 1.5); else metallic ≥ 0.5 → [`MaterialKind::Microfacet`] with α = roughness² and
//!   the conductor whose normal-incidence reflectance is baseColor (eta = 1,
//!   k = 2√F0/√(1 − F0), [`crate::conductor_from_f0`]); else [`MaterialKind::Diffuse`]
//!   with baseColor. `baseColorTexture` (PNG or JPEG, from a file, a `data:` URI or a buffer
//!   view) → [`Material::base_color_texture`], with the sampler's wrap modes. Primitives with
//!   no material get diffuse 0.5 (not glTF's default metal).
//!
//! # Robustness
//! JSON syntax errors name the line and column (of the JSON chunk, for `.glb`); validation
//! errors name the JSON path. Every accessor's range is checked against its buffer view and
//! buffer before anything is read or allocated from its count, and every index against the
//! vertex count. Sparse accessors, skins, morph targets and animations are not supported.
use crate::texture::{Texture, Wrap};
use crate::{Attenuation, CameraDesc, Light, LoadError, Location, Material, MaterialId, MaterialKind, Mesh, Scene};
use glam::DQuat;
use gltf::accessor::{DataType, Dimensions};
use pathtracer_math::{DMat4, DVec3, DVec4, Vec2, Vec3};
use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::sync::Arc;

type Res<T> = Result<T, LoadError>;

/// Loads a `.gltf` or `.glb` file and the buffers and images it names.
///
/// # Errors
/// See [`LoadError`].
pub fn load(path: &Path) -> Res<Scene> {
    let bytes = std::fs::read(path).map_err(|source| LoadError::Io { path: path.to_path_buf(), source })?;
    let files = std::cell::RefCell::new(Vec::new());
    let mut scene = parse_with(&bytes, path, &crate::recording_reader(&files))?;
    scene.files = files.into_inner();
    Ok(scene)
}

/// Parses glTF (JSON or binary) bytes, reading external buffers and images relative to
/// `path`'s folder.
///
/// # Errors
/// See [`LoadError`].
pub fn parse(bytes: &[u8], path: &Path) -> Res<Scene> {
    parse_with(bytes, path, &|p: &Path| std::fs::read(p))
}

/// Parses glTF bytes; `open` reads the external files the document names (given their paths
/// relative to `path`'s folder).
///
/// # Errors
/// See [`LoadError`].
pub fn parse_with(bytes: &[u8], path: &Path, open: &dyn Fn(&Path) -> std::io::Result<Vec<u8>>) -> Res<Scene> {
    let malformed = |message: String| LoadError::Malformed { path: path.to_path_buf(), message };
    precheck(bytes).map_err(|m| malformed(format!("invalid glTF: {m}")))?;
    let patched;
    let mut bytes = bytes;
    if let Err(gltf::Error::Deserialize(_)) = gltf::Gltf::from_slice(bytes) {
        if let Some(v) = gltf1_version(bytes) {
            return Err(malformed(format!(
                "glTF 1.0 is not supported (asset.version \"{v}\"); only glTF 2.0 is read: convert the file to glTF 2.0 first"
            )));
        }
        if let Some(p) = with_scene_nodes(bytes) {
            patched = p;
            bytes = &patched;
        }
    }
    let gltf = gltf::Gltf::from_slice(bytes).map_err(|e| match e {
        gltf::Error::Deserialize(j) => {
            let loc = Location { line: j.line() as u32, col: j.column() as u32 };
            let message = j.to_string().replacen(&format!(" at line {} column {}", j.line(), j.column()), "", 1);
            LoadError::Invalid { path: path.to_path_buf(), loc, element: "json".into(), message }
        }
        gltf::Error::Validation(errs) => {
            let list: Vec<String> = errs.iter().take(5).map(|(p, e)| format!("{}: {e}", p.as_str())).collect();
            let more = if errs.len() > 5 { format!(" (and {} more)", errs.len() - 5) } else { String::new() };
            malformed(format!("invalid glTF: {}{more}", list.join("; ")))
        }
        gltf::Error::Binary(b) => malformed(format!("malformed binary glTF (.glb): {b}")),
        other => malformed(format!("cannot read the glTF document: {other}")),
    })?;
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let mut buffers: Vec<Vec<u8>> = Vec::new();
    for buffer in gltf.document.buffers() {
        let data = match buffer.source() {
            gltf::buffer::Source::Bin => gltf.blob.clone().ok_or_else(|| {
                malformed(format!("buffer {} refers to the GLB binary chunk, which is missing", buffer.index()))
            })?,
            gltf::buffer::Source::Uri(uri) => {
                read_uri(uri, &dir, open).map_err(|e| malformed(format!("buffer {}: {e}", buffer.index())))?
            }
        };
        if data.len() < buffer.length() {
            return Err(malformed(format!(
                "buffer {} declares {} bytes but holds {}",
                buffer.index(),
                buffer.length(),
                data.len()
            )));
        }
        buffers.push(data);
    }
    Loader {
        doc: &gltf.document,
        path,
        dir,
        open,
        buffers,
        scene: Scene::default(),
        warned: HashSet::new(),
        materials: HashMap::new(),
        default_material: None,
        textures: HashMap::new(),
        cameras_seen: 0,
    }
    .run()
}

/// Checks what the `gltf` crate reads unchecked (found by fuzzing): a GLB header length under
/// 12, and a primitive whose POSITION accessor does not exist (its validation indexes with it). Documents that do not
/// parse pass here; the crate reports them.
fn precheck(bytes: &[u8]) -> Result<(), String> {
    use gltf::json::validation::Checked;
    let json: std::borrow::Cow<[u8]> = if bytes.starts_with(b"glTF") {
        // The crate computes `length − 12` unchecked (an overflow panic: found by fuzzing).
        if let Some(len) = bytes.get(8..12).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            && len < 12
        {
            return Err(format!("the GLB header's length {len} is shorter than the header"));
        }
        match gltf::Glb::from_slice(bytes) {
            Ok(glb) => glb.json,
            Err(_) => return Ok(()),
        }
    } else {
        bytes.into()
    };
    let Ok(root) = gltf::json::deserialize::from_slice::<gltf::json::Root>(&json) else {
        return Ok(());
    };
    for (mi, m) in root.meshes.iter().enumerate() {
        for (pi, p) in m.primitives.iter().enumerate() {
            if let Some(a) = p.attributes.get(&Checked::Valid(gltf::json::mesh::Semantic::Positions))
                && a.value() >= root.accessors.len()
            {
                return Err(format!(
                    "meshes[{mi}].primitives[{pi}].attributes.POSITION: accessor {} does not exist ({} accessors)",
                    a.value(),
                    root.accessors.len()
                ));
            }
        }
    }
    Ok(())
}

/// The JSON text of a `.gltf` document (not a `.glb`) as a value, if it parses.
fn json_value(bytes: &[u8]) -> Option<gltf::json::Value> {
    if bytes.starts_with(b"glTF") {
        let glb = gltf::Glb::from_slice(bytes).ok()?;
        return gltf::json::deserialize::from_slice(&glb.json).ok();
    }
    gltf::json::deserialize::from_slice(bytes).ok()
}

/// `Some(version)` when the document is glTF 1.0: its `asset.version` starts with "1", or (for
/// files without one) its `scenes` or `meshes` are objects keyed by id, as 1.0 wrote them.
fn gltf1_version(bytes: &[u8]) -> Option<String> {
    let v = json_value(bytes)?;
    let version = v.get("asset").and_then(|a| a.get("version")).and_then(|x| x.as_str());
    match version {
        Some(s) if s.starts_with('1') => Some(s.to_string()),
        Some(_) => None,
        None => ["scenes", "meshes", "nodes"]
            .iter()
            .any(|k| v.get(*k).is_some_and(gltf::json::Value::is_object))
            .then(|| "none; 1.0 layout".to_string()),
    }
}

/// glTF 2.0 makes a scene's `nodes` optional (a scene without nodes is empty), but the `gltf`
/// crate requires it: the JSON with `"nodes": []` added to such scenes, or `None` when no scene
/// lacks it (or the document is binary).
fn with_scene_nodes(bytes: &[u8]) -> Option<Vec<u8>> {
    if bytes.starts_with(b"glTF") {
        return None;
    }
    let mut v = json_value(bytes)?;
    let mut changed = false;
    for scene in v.get_mut("scenes")?.as_array_mut()? {
        if let Some(obj) = scene.as_object_mut()
            && !obj.contains_key("nodes")
        {
            obj.insert("nodes".into(), gltf::json::Value::Array(Vec::new()));
            changed = true;
        }
    }
    changed.then(|| gltf::json::serialize::to_vec(&v).ok()).flatten()
}

/// Reads a `data:` URI or a file relative to `dir`.
fn read_uri(uri: &str, dir: &Path, open: &dyn Fn(&Path) -> std::io::Result<Vec<u8>>) -> Result<Vec<u8>, String> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let Some((_, b64)) = rest.split_once(";base64,") else {
            return Err("only base64 'data:' URIs are supported".into());
        };
        return base64_decode(b64).ok_or_else(|| "the 'data:' URI is not valid base64".to_string());
    }
    if uri.contains("://") && !uri.starts_with("file://") {
        return Err(format!("URI '{uri}' is not a relative file name"));
    }
    let rel = percent_decode(uri.strip_prefix("file://").unwrap_or(uri));
    let file = dir.join(&rel);
    open(&file).map_err(|e| format!("cannot read {}: {e}", file.display()))
}

fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%'
            && i + 2 < b.len()
            && let (Some(h), Some(l)) = (hex(b[i + 1]), hex(b[i + 2]))
        {
            out.push(h * 16 + l);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

fn hex(c: u8) -> Option<u8> {
    (c as char).to_digit(16).map(|d| d as u8)
}

/// Standard base64 (padding optional, whitespace ignored).
fn base64_decode(s: &str) -> Option<Vec<u8>> {
    let mut out = Vec::with_capacity(s.len() / 4 * 3 + 3);
    let (mut acc, mut bits) = (0u32, 0u32);
    for c in s.bytes() {
        let v = match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' | b'-' => 62,
            b'/' | b'_' => 63,
            b'=' => break,
            b' ' | b'\n' | b'\r' | b'\t' => continue,
            _ => return None,
        };
        acc = (acc << 6) | u32::from(v);
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
            acc &= (1 << bits) - 1;
        }
    }
    Some(out)
}

struct Loader<'a> {
    doc: &'a gltf::Document,
    path: &'a Path,
    dir: PathBuf,
    open: &'a dyn Fn(&Path) -> std::io::Result<Vec<u8>>,
    buffers: Vec<Vec<u8>>,
    scene: Scene,
    warned: HashSet<String>,
    materials: HashMap<usize, MaterialId>,
    default_material: Option<MaterialId>,
    textures: HashMap<usize, Option<Arc<Texture>>>,
    cameras_seen: usize,
}

fn node_transform(node: &gltf::Node) -> DMat4 {
    match node.transform() {
        gltf::scene::Transform::Matrix { matrix } => DMat4::from_cols_array_2d(&matrix.map(|c| c.map(f64::from))),
        gltf::scene::Transform::Decomposed { translation, rotation, scale } => {
            let [x, y, z, w] = rotation.map(f64::from);
            let q = DQuat::from_xyzw(x, y, z, w);
            let q = if q.length_squared() > 0.0 { q.normalize() } else { DQuat::IDENTITY };
            DMat4::from_scale_rotation_translation(
                DVec3::from_array(scale.map(f64::from)),
                q,
                DVec3::from_array(translation.map(f64::from)),
            )
        }
    }
}

impl Loader<'_> {
    fn malformed(&self, message: String) -> LoadError {
        LoadError::Malformed { path: self.path.to_path_buf(), message }
    }

    fn warn(&mut self, key: &str, message: String) {
        if self.warned.insert(key.to_string()) {
            self.scene.warnings.push(format!("{}: {message} (reported once)", self.path.display()));
        }
    }

    fn run(mut self) -> Res<Scene> {
        let doc = self.doc;
        let roots: Vec<gltf::Node> = match doc.default_scene().or_else(|| doc.scenes().next()) {
            Some(s) => s.nodes().collect(),
            None => {
                let children: HashSet<usize> = doc.nodes().flat_map(|n| n.children().map(|c| c.index())).collect();
                doc.nodes().filter(|n| !children.contains(&n.index())).collect()
            }
        };
        if doc.animations().next().is_some() {
            self.warn("animations", "animations are not supported; the rest pose is used".into());
        }
        if doc.skins().next().is_some() {
            self.warn("skins", "skins are not supported; meshes are placed by their nodes".into());
        }
        let mut seen = HashSet::new();
        let mut stack: Vec<(gltf::Node, DMat4)> = roots.into_iter().rev().map(|n| (n, DMat4::IDENTITY)).collect();
        let mut instance = 0u32;
        while let Some((node, parent)) = stack.pop() {
            if !seen.insert(node.index()) {
                return Err(
                    self.malformed(format!("node {} is reached twice: the node hierarchy is not a tree", node.index()))
                );
            }
            let world = parent * node_transform(&node);
            if !world.is_finite() {
                return Err(self.malformed(format!("node {} has a non-finite transform", node.index())));
            }
            if let Some(mesh) = node.mesh() {
                self.mesh(&mesh, &world, instance)?;
                instance += 1;
            }
            if let Some(camera) = node.camera() {
                self.camera(&camera, &world)?;
            }
            if let Some(light) = node.light() {
                self.light(&light, &world)?;
            }
            let kids: Vec<_> = node.children().collect();
            stack.extend(kids.into_iter().rev().map(|c| (c, world)));
        }
        if self.cameras_seen > 1 {
            let n = self.cameras_seen;
            self.scene
                .warnings
                .push(format!("{}: {n} cameras are instanced; the first one is used", self.path.display()));
        }
        if self.scene.camera.is_none() {
            self.scene.warnings.push(format!(
                "{}: the file has no perspective camera; the default camera is used (viewing the scene from +z, framing its bounding box)",
                self.path.display()
            ));
        }
        Ok(self.scene)
    }

    /// Bytes of an accessor's elements, checked: (data, byte offset of element 0, stride).
    fn accessor_bytes(&self, acc: &gltf::Accessor) -> Res<(&[u8], usize, usize)> {
        let what = format!("accessor {}", acc.index());
        if acc.sparse().is_some() {
            return Err(self.malformed(format!("{what} is sparse; sparse accessors are not supported")));
        }
        let Some(view) = acc.view() else {
            return Err(self.malformed(format!("{what} has no buffer view")));
        };
        let elem = acc.size();
        let stride = view.stride().unwrap_or(elem);
        if stride < elem {
            return Err(
                self.malformed(format!("{what}: byte stride {stride} is smaller than its element ({elem} bytes)"))
            );
        }
        let data = &self.buffers[view.buffer().index()];
        let view_end = view.offset().checked_add(view.length()).filter(|&e| e <= data.len()).ok_or_else(|| {
            self.malformed(format!("buffer view {} extends past the end of its buffer", view.index()))
        })?;
        let start = view.offset().checked_add(acc.offset());
        let end = start.and_then(|s| {
            if acc.count() == 0 {
                Some(s)
            } else {
                (acc.count() - 1).checked_mul(stride)?.checked_add(elem)?.checked_add(s)
            }
        });
        match (start, end) {
            (Some(s), Some(e)) if e <= view_end => Ok((&data[..view_end], s, stride)),
            _ => Err(self.malformed(format!(
                "{what}: {} elements of {elem} bytes (stride {stride}) at offset {} do not fit in buffer view {} ({} bytes)",
                acc.count(),
                acc.offset(),
                view.index(),
                view.length()
            ))),
        }
    }

    /// An accessor of `N`-component floats (or normalized integers when `normalized_ok`).
    fn read_floats<const N: usize>(
        &self,
        acc: &gltf::Accessor,
        semantic: &str,
        normalized_ok: bool,
    ) -> Res<Vec<[f32; N]>> {
        let dims_ok = matches!(
            (acc.dimensions(), N),
            (Dimensions::Scalar, 1) | (Dimensions::Vec2, 2) | (Dimensions::Vec3, 3) | (Dimensions::Vec4, 4)
        );
        let ty = acc.data_type();
        let ty_ok =
            ty == DataType::F32 || (normalized_ok && acc.normalized() && matches!(ty, DataType::U8 | DataType::U16));
        if !dims_ok || !ty_ok {
            return Err(self.malformed(format!(
                "accessor {} ({semantic}) is {:?} of {:?}{}; expected {N} floats",
                acc.index(),
                acc.dimensions(),
                ty,
                if acc.normalized() { " (normalized)" } else { "" }
            )));
        }
        let (data, start, stride) = self.accessor_bytes(acc)?;
        let size = ty.size();
        let mut out = Vec::with_capacity(acc.count());
        for i in 0..acc.count() {
            let base = start + i * stride;
            out.push(std::array::from_fn(|k| {
                let o = base + k * size;
                match ty {
                    DataType::U8 => f32::from(data[o]) / 255.0,
                    DataType::U16 => f32::from(u16::from_le_bytes([data[o], data[o + 1]])) / 65535.0,
                    _ => f32::from_le_bytes([data[o], data[o + 1], data[o + 2], data[o + 3]]),
                }
            }));
        }
        if out.iter().flatten().any(|v| !v.is_finite()) {
            return Err(self.malformed(format!("accessor {} ({semantic}) has non-finite values", acc.index())));
        }
        Ok(out)
    }

    fn read_indices(&self, acc: &gltf::Accessor) -> Res<Vec<u32>> {
        let ty = acc.data_type();
        if acc.dimensions() != Dimensions::Scalar || !matches!(ty, DataType::U8 | DataType::U16 | DataType::U32) {
            return Err(self.malformed(format!("index accessor {} is not of unsigned integer scalars", acc.index())));
        }
        let (data, start, stride) = self.accessor_bytes(acc)?;
        Ok((0..acc.count())
            .map(|i| {
                let o = start + i * stride;
                match ty {
                    DataType::U8 => u32::from(data[o]),
                    DataType::U16 => u32::from(u16::from_le_bytes([data[o], data[o + 1]])),
                    _ => u32::from_le_bytes([data[o], data[o + 1], data[o + 2], data[o + 3]]),
                }
            })
            .collect())
    }

    fn mesh(&mut self, mesh: &gltf::Mesh, world: &DMat4, instance: u32) -> Res<()> {
        let normal_matrix = world.inverse().transpose();
        let flip = world.determinant() < 0.0;
        let name = mesh.name().map_or_else(|| format!("mesh{}", mesh.index()), str::to_string);
        for prim in mesh.primitives() {
            use gltf::mesh::Mode;
            let mode = prim.mode();
            if !matches!(mode, Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan) {
                self.warn(
                    &format!("mode-{mode:?}"),
                    format!("primitives of mode {mode:?} are not supported and are skipped"),
                );
                continue;
            }
            if prim.morph_targets().next().is_some() {
                self.warn("morph", "morph targets are not supported; the base shape is used".into());
            }
            let Some(pos_acc) = prim.get(&gltf::Semantic::Positions) else {
                self.warn("no-position", "a primitive has no POSITION attribute and is skipped".into());
                continue;
            };
            let positions = self.read_floats::<3>(&pos_acc, "POSITION", false)?;
            let n = positions.len();
            let corners: Vec<u32> = match prim.indices() {
                Some(acc) => self.read_indices(&acc)?,
                None => (0..u32::try_from(n).map_err(|_| self.malformed("too many vertices".into()))?).collect(),
            };
            if let Some(&bad) = corners.iter().find(|&&i| i as usize >= n) {
                return Err(self
                    .malformed(format!("mesh '{name}': index {bad} is out of range: the primitive has {n} vertices")));
            }
            let mut tris: Vec<[u32; 3]> = match mode {
                Mode::Triangles => corners.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
                Mode::TriangleStrip => (2..corners.len())
                    .map(|i| {
                        if i % 2 == 0 {
                            [corners[i - 2], corners[i - 1], corners[i]]
                        } else {
                            [corners[i - 1], corners[i - 2], corners[i]]
                        }
                    })
                    .collect(),
                _ => (2..corners.len()).map(|i| [corners[0], corners[i - 1], corners[i]]).collect(),
            };
            if flip {
                for t in &mut tris {
                    t.swap(1, 2);
                }
            }
            let normals = match prim.get(&gltf::Semantic::Normals) {
                Some(acc) => Some(self.read_floats::<3>(&acc, "NORMAL", false)?),
                None => None,
            };
            let uvs = match prim.get(&gltf::Semantic::TexCoords(0)) {
                Some(acc) => Some(self.read_floats::<2>(&acc, "TEXCOORD_0", true)?),
                None => None,
            };
            for (attr, len) in [("NORMAL", normals.as_ref().map(Vec::len)), ("TEXCOORD_0", uvs.as_ref().map(Vec::len))]
            {
                if let Some(len) = len
                    && len != n
                {
                    return Err(
                        self.malformed(format!("mesh '{name}': {attr} has {len} elements but POSITION has {n}"))
                    );
                }
            }
            let material = self.material(prim.material())?;
            let mut out = Mesh {
                name: name.clone(),
                positions: positions
                    .iter()
                    .map(|p| world.transform_point3(DVec3::from_array(p.map(f64::from))).as_vec3())
                    .collect(),
                file_normals: normals.map(|ns| {
                    let ns: Vec<Vec3> = ns
                        .iter()
                        .map(|v| {
                            let v = DVec3::from_array(v.map(f64::from));
                            (normal_matrix * DVec4::new(v.x, v.y, v.z, 0.0)).truncate().normalize_or_zero().as_vec3()
                        })
                        .collect();
                    tris.iter().map(|t| t.map(|i| ns[i as usize])).collect()
                }),
                uvs: uvs.map(|us| {
                    tris.iter().map(|t| t.map(|i| Vec2::new(us[i as usize][0], 1.0 - us[i as usize][1]))).collect()
                }),
                indices: tris,
                material,
                source_order: [mesh.index() as u32, instance, prim.index() as u32],
                ..Default::default()
            };
            if !out.positions.iter().all(|p| p.is_finite()) {
                return Err(self.malformed(format!("mesh '{name}': a transformed position is not finite")));
            }
            out.compute_vertex_normals();
            if !out.indices.is_empty() {
                self.scene.meshes.push(out);
            }
        }
        Ok(())
    }

    fn material(&mut self, m: gltf::Material) -> Res<MaterialId> {
        let Some(index) = m.index() else {
            return Ok(*self.default_material.get_or_insert_with(|| {
                self.scene.materials.push(Material::default_diffuse());
                (self.scene.materials.len() - 1) as MaterialId
            }));
        };
        if let Some(&id) = self.materials.get(&index) {
            return Ok(id);
        }
        let pbr = m.pbr_metallic_roughness();
        let [r, g, b, _] = pbr.base_color_factor();
        let base = Vec3::new(r, g, b).clamp(Vec3::ZERO, Vec3::ONE);
        let roughness = pbr.roughness_factor().clamp(0.0, 1.0);
        let transmission = m.transmission().map_or(0.0, |t| t.transmission_factor());
        let kind = if transmission > 0.0 {
            let ior = m.ior().filter(|&i| i.is_finite() && i > 0.0).unwrap_or(1.5);
            MaterialKind::Glass { reflectance: Vec3::ONE, transmittance: base, roughness, ior }
        } else if pbr.metallic_factor() >= 0.5 {
            let (eta, k) = crate::conductor_from_f0(base);
            MaterialKind::Microfacet { alpha: (roughness * roughness).max(1e-4), eta, k }
        } else {
            MaterialKind::Diffuse { reflectance: base }
        };
        let name = m.name().map_or_else(|| format!("material{index}"), str::to_string);
        let mut mat = Material::new(name, kind);
        let strength = m.emissive_strength().unwrap_or(1.0);
        let e = Vec3::from_array(m.emissive_factor()) * strength;
        mat.emission = if e.is_finite() { e.max(Vec3::ZERO) } else { Vec3::ZERO };
        if m.emissive_texture().is_some() {
            self.warn("emissive-texture", "emissive textures are not supported; emissiveFactor alone is used".into());
        }
        if pbr.metallic_roughness_texture().is_some() || m.normal_texture().is_some() {
            self.warn("pbr-textures", "metallic-roughness and normal textures are not supported".into());
        }
        if let Some(info) = pbr.base_color_texture() {
            if info.tex_coord() != 0 {
                self.warn("texcoord-set", format!("a texture uses TEXCOORD_{}; TEXCOORD_0 is used", info.tex_coord()));
            }
            mat.base_color_texture = self.texture(&info.texture())?;
        }
        self.scene.materials.push(mat);
        let id = (self.scene.materials.len() - 1) as MaterialId;
        self.materials.insert(index, id);
        Ok(id)
    }

    fn texture(&mut self, tex: &gltf::Texture) -> Res<Option<Arc<Texture>>> {
        if let Some(t) = self.textures.get(&tex.index()) {
            return Ok(t.clone());
        }
        let wrap = |w: gltf::texture::WrappingMode| match w {
            gltf::texture::WrappingMode::ClampToEdge => Wrap::ClampToEdge,
            gltf::texture::WrappingMode::MirroredRepeat => Wrap::MirroredRepeat,
            gltf::texture::WrappingMode::Repeat => Wrap::Repeat,
        };
        let sampler = tex.sampler();
        let (ws, wt) = (wrap(sampler.wrap_s()), wrap(sampler.wrap_t()));
        let image_index = tex.source().index();
        // The raw JSON: the crate's accessors unwrap fields validation does not require.
        let json = &self.doc.as_json().images[image_index];
        let bytes: Result<Vec<u8>, String> = match (&json.buffer_view, &json.uri) {
            (Some(view), _) => match self.doc.views().nth(view.value()) {
                Some(view) => {
                    let data = &self.buffers[view.buffer().index()];
                    view.offset()
                        .checked_add(view.length())
                        .and_then(|end| data.get(view.offset()..end))
                        .map(<[u8]>::to_vec)
                        .ok_or_else(|| format!("buffer view {} extends past its buffer", view.index()))
                }
                None => Err("its buffer view does not exist".into()),
            },
            (None, Some(uri)) => read_uri(uri, &self.dir, self.open),
            (None, None) => Err("it has neither a uri nor a buffer view".into()),
        };
        let t = match bytes.and_then(|b| Texture::decode_srgb(&b, ws, wt)) {
            Ok(t) => Some(Arc::new(t)),
            Err(e) => {
                self.scene.warnings.push(format!(
                    "{}: image {image_index} cannot be used as a texture: {e}; it is ignored",
                    self.path.display()
                ));
                None
            }
        };
        self.textures.insert(tex.index(), t.clone());
        Ok(t)
    }

    fn camera(&mut self, camera: &gltf::Camera, world: &DMat4) -> Res<()> {
        self.cameras_seen += 1;
        if self.scene.camera.is_some() {
            return Ok(());
        }
        let gltf::camera::Projection::Perspective(p) = camera.projection() else {
            self.warn("ortho", "orthographic cameras are not supported and are ignored".into());
            return Ok(());
        };
        let vfov = f64::from(p.yfov()).to_degrees();
        let aspect = match p.aspect_ratio() {
            Some(a) if a.is_finite() && a > 0.0 => f64::from(a),
            _ => {
                self.warn(
                    "aspect",
                    "a camera has no aspectRatio; 4:3 is assumed for its horizontal field of view".into(),
                );
                4.0 / 3.0
            }
        };
        if !(vfov > 0.0 && vfov < 180.0) {
            return Err(
                self.malformed(format!("camera {}: yfov is {vfov} degrees; it must be in (0, 180)", camera.index()))
            );
        }
        let hfov = 2.0 * ((vfov.to_radians() / 2.0).tan() * aspect).atan().to_degrees();
        self.scene.camera = Some(CameraDesc {
            hfov,
            vfov,
            znear: f64::from(p.znear()),
            zfar: p.zfar().map_or(1e6, f64::from),
            camera_to_world: *world,
        });
        Ok(())
    }

    fn light(&mut self, light: &gltf::khr_lights_punctual::Light, world: &DMat4) -> Res<()> {
        use gltf::khr_lights_punctual::Kind;
        let colour = Vec3::from_array(light.color()) * light.intensity();
        if !colour.is_finite() {
            return Err(self.malformed(format!("light {}: its colour × intensity is not finite", light.index())));
        }
        if light.range().is_some() {
            self.warn("range", "light ranges are ignored (lights fall off with the inverse square only)".into());
        }
        let position = world.transform_point3(DVec3::ZERO).as_vec3();
        let direction = world.transform_vector3(DVec3::NEG_Z).normalize_or_zero().as_vec3();
        if direction == Vec3::ZERO && !matches!(light.kind(), Kind::Point) {
            return Err(
                self.malformed(format!("light {}: its node's transform is degenerate (no direction)", light.index()))
            );
        }
        let l = match light.kind() {
            Kind::Point => Light::Point { position, intensity: colour, attenuation: Attenuation::default() },
            Kind::Directional => Light::Directional { direction, radiance: colour },
            Kind::Spot { inner_cone_angle, outer_cone_angle } => {
                if inner_cone_angle > 0.0 {
                    self.warn(
                        "inner-cone",
                        "spot lights' inner cone (the smooth falloff towards the outer cone) is not modelled: the cone has a hard edge at the outer angle".into(),
                    );
                }
                Light::Spot {
                    position,
                    direction,
                    intensity: colour,
                    falloff_angle: 2.0 * outer_cone_angle.to_degrees(),
                    falloff_exponent: 0.0,
                    attenuation: Attenuation::default(),
                }
            }
        };
        self.scene.lights.push(l);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_and_percent_decoding() {
        assert_eq!(base64_decode("aGVsbG8=").unwrap(), b"hello");
        assert_eq!(base64_decode("aGVsbG8").unwrap(), b"hello");
        assert!(base64_decode("a$").is_none());
        assert_eq!(percent_decode("a%20b%zz%"), "a b%zz%");
    }
}
