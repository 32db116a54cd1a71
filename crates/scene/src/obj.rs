//! The Wavefront OBJ/MTL loader (`.obj`), on top of the `tobj` crate.
//!
//! # What is read
//! - `v`, `vt`, `vn` and `f` (polygons fanned into triangles (p0, p_i, p_i+1), tobj's
//!   `triangulate`; corners are de-duplicated per `o`/`g` object with tobj's `single_index`, so
//!   positions, normals and uvs align). Points and lines (`f` with fewer than 3 corners, `l`)
//!   are skipped with a warning. Negative (relative) indices work. One [`Mesh`] per object and
//!   material (`usemtl`), positions as in the file (OBJ has no up axis or units: used as Y up).
//!   Normals (`vn`) are kept per corner in [`Mesh::file_normals`], uvs in [`Mesh::uvs`] (OBJ's
//!   v already points up, as the model wants); if only some corners of an object have them,
//!   they are dropped with a warning. Vertex normals are recomputed CS184-style as for every mesh.
//! - `mtllib` files, relative to the OBJ file. **A missing or unreadable MTL file is a
//!   warning**, not an error (the geometry is still useful; its materials become diffuse 0.5),
//!   as are a missing or undecodable `map_Kd` image. A *malformed* MTL file is an error naming
//!   the MTL file and line.
//!
//! # Material mapping (MTL → [`MaterialKind`])
//! Checked in this order:
//! 1. **Dielectric**: `illum` 4, 6 or 7, or dissolve `d` < 1 (or `Tr` > 0) →
//!    [`MaterialKind::Glass`] with `ior` = `Ni` (1.5 when `Ni` is absent or ≤ 1, which exporters
//!    write as a placeholder), transmittance `Tf` (default 1), reflectance 1, roughness `Pr`
//!    (default 0).
//! 2. **Conductor**: `Pm` ≥ 0.5 (PBR extension), or `Ks` brighter than `Kd` (luminance) and
//!    non-zero → [`MaterialKind::Microfacet`] with α = `Pr`² if `Pr` is given, else the
//!    Blinn–Phong → Beckmann correspondence α = √(2 / (`Ns` + 2)) (`Ns` default 0 → α = 1);
//!    the colour F0 (`Ks`, or `Kd` for `Pm`) becomes eta = 1, k = 2√F0 / √(1 − F0), whose normal
//!    incidence Fresnel reflectance k² / (4 + k²) is exactly F0 (F0 clamped to ≤ 0.999).
//! 3. Otherwise **diffuse**: [`MaterialKind::Diffuse`] with reflectance `Kd` (0.5 if absent);
//!    a weaker `Ks` highlight is dropped.
//!
//! `Ke` is [`Material::emission`] (on top of the kind), `map_Kd` the
//! [`Material::base_color_texture`] (relative to the MTL file, repeat-wrapped; `-option`
//! arguments before the file name are skipped). Faces with no material get diffuse 0.5.
//!
//! # Robustness
//! Every index is checked against the elements defined so far before tobj sees the file, and
//! every error names the file and line. An OBJ file has no camera or lights: [`Scene::warnings`]
//! says so.
use crate::texture::{Texture, Wrap};
use crate::{LoadError, Location, Material, MaterialId, MaterialKind, Mesh, Scene};
use pathtracer_math::{Vec2, Vec3, luminance};
use std::cell::{Cell, RefCell};
use std::collections::HashMap;
use std::io::{BufRead, Read};
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::sync::Arc;

/// Loads an OBJ file and the MTL files and textures it names.
///
/// # Errors
/// See [`LoadError`]; errors name the file and line.
pub fn load(path: &Path) -> Result<Scene, LoadError> {
    let bytes = std::fs::read(path).map_err(|source| LoadError::Io { path: path.to_path_buf(), source })?;
    let files = std::cell::RefCell::new(Vec::new());
    let mut scene = parse_with(&bytes, path, &crate::recording_reader(&files))?;
    scene.files = files.into_inner();
    Ok(scene)
}

/// Parses OBJ bytes, reading the MTL files and textures it names relative to `path`'s folder.
///
/// # Errors
/// See [`LoadError`].
pub fn parse(bytes: &[u8], path: &Path) -> Result<Scene, LoadError> {
    parse_with(bytes, path, &|p: &Path| std::fs::read(p))
}

/// Parses OBJ bytes; `open` reads the MTL files and textures it names (given their paths
/// relative to `path`'s folder). Fuzzers and tests pass a closure that reads nothing.
///
/// # Errors
/// See [`LoadError`].
pub fn parse_with(
    bytes: &[u8],
    path: &Path,
    open: &dyn Fn(&Path) -> std::io::Result<Vec<u8>>,
) -> Result<Scene, LoadError> {
    let err = |line: usize, element: &str, message: String| LoadError::Invalid {
        path: path.to_path_buf(),
        loc: Location { line: u32::try_from(line).unwrap_or(u32::MAX), col: 1 },
        element: element.to_string(),
        message,
    };
    // Bytes that are not UTF-8 in a comment or a name (Latin-1 from an old exporter) are
    // replaced by U+FFFD, with one warning naming the first such line; elsewhere they are an
    // error.
    let (owned, lossy_line) =
        lossy_utf8(bytes).map_err(|line| err(line, "obj", "the file is not UTF-8 text".into()))?;
    let bytes: &[u8] = owned.as_deref().map_or(bytes, str::as_bytes);
    let text = std::str::from_utf8(bytes).expect("lossy_utf8 returns UTF-8");
    let skipped = precheck_obj(text).map_err(|(line, col, element, message)| LoadError::Invalid {
        path: path.to_path_buf(),
        loc: Location { line: u32::try_from(line).unwrap_or(u32::MAX), col },
        element,
        message,
    })?;
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();

    let pos = Rc::new(Cell::new(0usize));
    let mut reader = CountingReader { data: bytes, pos: pos.clone() };
    let line_of =
        |pos: usize| bytes[..pos.saturating_sub(1).min(bytes.len())].iter().filter(|&&b| b == b'\n').count() + 1;
    let warnings: RefCell<Vec<String>> = RefCell::new(Vec::new());
    let mtl_error: RefCell<Option<LoadError>> = RefCell::new(None);
    // Material name -> folder of the MTL file that defined it (for map_Kd paths).
    let mtl_dirs: RefCell<HashMap<String, PathBuf>> = RefCell::new(HashMap::new());
    #[allow(clippy::needless_update)]
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ignore_points: true,
        ignore_lines: true,
        // The other options (merging, reordering) depend on tobj's features.
        ..Default::default()
    };
    let result = tobj::load_obj_buf(&mut reader, &options, |mtl: &Path| {
        let line = line_of(pos.get());
        let mtl_path = dir.join(mtl);
        let data = match open(&mtl_path) {
            Ok(d) => d,
            Err(e) => {
                warnings.borrow_mut().push(format!(
                    "{}:{line}: cannot read the material library {}: {e}; its materials are diffuse 0.5",
                    path.display(),
                    mtl_path.display()
                ));
                return Err(tobj::LoadError::OpenFileFailed);
            }
        };
        match parse_mtl(&data, &mtl_path) {
            Ok((mut mats, map)) => {
                let mtl_dir = mtl_path.parent().map(Path::to_path_buf).unwrap_or_default();
                for m in &mut mats {
                    if let Some(w) = m.unknown_param.remove(NOT_UTF8_KEY) {
                        warnings.borrow_mut().push(w);
                    }
                    mtl_dirs.borrow_mut().insert(m.name.clone(), mtl_dir.clone());
                }
                Ok((mats, map))
            }
            Err(e) => {
                mtl_error.borrow_mut().get_or_insert(e);
                Err(tobj::LoadError::MaterialParseError)
            }
        }
    });
    if let Some(e) = mtl_error.into_inner() {
        return Err(e);
    }
    let (models, materials) = result.map_err(|e| {
        let line = line_of(pos.get());
        let word = text.lines().nth(line - 1).and_then(|l| l.split_whitespace().next()).unwrap_or("obj");
        err(line, word, format!("{e}"))
    })?;
    let materials = materials.unwrap_or_default();

    let mut scene = Scene { warnings: warnings.into_inner(), ..Default::default() };
    if let Some(line) = lossy_line {
        scene.warnings.insert(0, not_utf8_warning(path, line));
    }
    if skipped > 0 {
        scene.warnings.push(format!("{}: {skipped} point(s) and line(s) are skipped", path.display()));
    }
    // Materials, in MTL order; the default one only if used.
    let mtl_dirs = mtl_dirs.into_inner();
    let mut textures: HashMap<PathBuf, Option<Arc<Texture>>> = HashMap::new();
    for m in &materials {
        let mat_dir = mtl_dirs.get(&m.name).cloned().unwrap_or_else(|| dir.clone());
        let mut mat = convert_material(m);
        if let Some(map) = m.diffuse_texture.as_deref() {
            let file = texture_file_name(map);
            let tex_path = mat_dir.join(file);
            let tex = textures
                .entry(tex_path.clone())
                .or_insert_with(|| {
                    let r = open(&tex_path)
                        .map_err(|e| e.to_string())
                        .and_then(|bytes| Texture::decode_srgb(&bytes, Wrap::Repeat, Wrap::Repeat));
                    match r {
                        Ok(t) => Some(Arc::new(t)),
                        Err(e) => {
                            scene.warnings.push(format!(
                                "{}: material '{}': cannot use the texture {}: {e}; it is ignored",
                                path.display(),
                                m.name,
                                tex_path.display()
                            ));
                            None
                        }
                    }
                })
                .clone();
            mat.base_color_texture = tex;
        }
        scene.materials.push(mat);
    }
    let mut default_material: Option<MaterialId> = None;
    let mut partial = 0usize;
    for (index, model) in models.iter().enumerate() {
        let m = &model.mesh;
        let material = match m.material_id.filter(|&i| i < scene.materials.len()) {
            Some(i) => i as MaterialId,
            None => *default_material.get_or_insert_with(|| {
                scene.materials.push(Material::default_diffuse());
                (scene.materials.len() - 1) as MaterialId
            }),
        };
        let n = m.positions.len() / 3;
        let positions: Vec<Vec3> = m.positions.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect();
        let indices: Vec<[u32; 3]> = m.indices.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        if indices.is_empty() {
            continue;
        }
        if indices.iter().flatten().any(|&i| i as usize >= n) {
            return Err(LoadError::Malformed {
                path: path.to_path_buf(),
                message: format!("object '{}' has a corner index out of range", model.name),
            });
        }
        if !positions.iter().all(|p| p.is_finite()) {
            return Err(LoadError::Malformed {
                path: path.to_path_buf(),
                message: format!("object '{}' has a non-finite vertex position", model.name),
            });
        }
        let normals: Option<Vec<Vec3>> = (m.normals.len() == 3 * n && n > 0)
            .then(|| m.normals.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2]).normalize_or_zero()).collect());
        let uvs: Option<Vec<Vec2>> = (m.texcoords.len() == 2 * n && n > 0)
            .then(|| m.texcoords.chunks_exact(2).map(|c| Vec2::new(c[0], c[1])).collect());
        if (!m.normals.is_empty() && normals.is_none()) || (!m.texcoords.is_empty() && uvs.is_none()) {
            partial += 1;
        }
        let mut mesh = Mesh {
            name: model.name.clone(),
            file_normals: normals.map(|ns| indices.iter().map(|t| t.map(|i| ns[i as usize])).collect()),
            uvs: uvs.map(|us| indices.iter().map(|t| t.map(|i| us[i as usize])).collect()),
            positions,
            indices,
            material,
            source_order: [0, index as u32, 0],
            ..Default::default()
        };
        mesh.compute_vertex_normals();
        scene.meshes.push(mesh);
    }
    if partial > 0 {
        scene.warnings.push(format!(
            "{}: {partial} object(s) have normals or uvs on only some corners; those are dropped",
            path.display()
        ));
    }
    if scene.meshes.is_empty() {
        scene.warnings.push(format!("{}: the file has no faces", path.display()));
    }
    scene.warnings.push(format!("{}: an OBJ file has no camera or lights", path.display()));
    Ok(scene)
}

/// The file name of a `map_Kd` statement: options (`-o 1 1 1`, `-clamp on`, …) skipped.
fn texture_file_name(map: &str) -> &str {
    let map = map.trim();
    if map.starts_with('-') { map.split_whitespace().last().unwrap_or(map) } else { map }
}

fn f3(v: Option<[f32; 3]>) -> Option<Vec3> {
    v.map(Vec3::from_array).filter(|c| c.is_finite())
}

fn param(m: &tobj::Material, key: &str) -> Option<f32> {
    m.unknown_param.get(key).and_then(|v| v.split_whitespace().next()?.parse::<f32>().ok()).filter(|v| v.is_finite())
}

pub use crate::conductor_from_f0;

/// The MTL → [`MaterialKind`] mapping of the module doc.
fn convert_material(m: &tobj::Material) -> Material {
    let kd = f3(m.diffuse).unwrap_or(Vec3::splat(0.5)).max(Vec3::ZERO);
    let ks = f3(m.specular).unwrap_or(Vec3::ZERO).max(Vec3::ZERO);
    let dissolve = m.dissolve.filter(|d| d.is_finite()).or_else(|| param(m, "Tr").map(|t| 1.0 - t)).unwrap_or(1.0);
    let pr = param(m, "Pr").map(|r| r.clamp(0.0, 1.0));
    let pm = param(m, "Pm").unwrap_or(0.0);
    let illum = m.illumination_model.unwrap_or(2);
    let kind = if matches!(illum, 4 | 6 | 7) || dissolve < 1.0 {
        let ior = m.optical_density.filter(|&n| n.is_finite() && n > 1.0).unwrap_or(1.5);
        let tf = m
            .unknown_param
            .get("Tf")
            .and_then(|v| {
                let n: Vec<f32> = v.split_whitespace().filter_map(|t| t.parse().ok()).collect();
                match n.as_slice() {
                    [g] => Some(Vec3::splat(*g)),
                    [r, g, b, ..] => Some(Vec3::new(*r, *g, *b)),
                    _ => None,
                }
            })
            .filter(|c| c.is_finite())
            .unwrap_or(Vec3::ONE)
            .clamp(Vec3::ZERO, Vec3::ONE);
        MaterialKind::Glass { reflectance: Vec3::ONE, transmittance: tf, roughness: pr.unwrap_or(0.0), ior }
    } else if pm >= 0.5 || (luminance(ks) > luminance(kd) && ks.max_element() > 0.0) {
        let alpha = match pr {
            Some(r) => (r * r).max(1e-4),
            None => {
                let ns = m.shininess.filter(|n| n.is_finite()).unwrap_or(0.0).max(0.0);
                (2.0 / (ns + 2.0)).sqrt()
            }
        };
        let f0 = if pm >= 0.5 { kd } else { ks };
        let (eta, k) = conductor_from_f0(f0);
        MaterialKind::Microfacet { alpha, eta, k }
    } else {
        MaterialKind::Diffuse { reflectance: kd }
    };
    let mut mat = Material::new(m.name.clone(), kind);
    mat.emission = f3(m.emissive).unwrap_or(Vec3::ZERO).max(Vec3::ZERO);
    mat
}

/// Parses an MTL file with tobj, after checking what tobj would panic on; errors name the line.
fn parse_mtl(bytes: &[u8], path: &Path) -> Result<(Vec<tobj::Material>, HashMap<String, usize>), LoadError> {
    let err = |line: usize, element: &str, message: String| LoadError::Invalid {
        path: path.to_path_buf(),
        loc: Location { line: u32::try_from(line).unwrap_or(u32::MAX), col: 1 },
        element: element.to_string(),
        message,
    };
    let (owned, lossy_line) =
        lossy_utf8(bytes).map_err(|line| err(line, "mtl", "the file is not UTF-8 text".into()))?;
    let text = owned.as_deref().unwrap_or_else(|| std::str::from_utf8(bytes).expect("checked by lossy_utf8"));
    // A colour given as one number is a grey (`Ks 0`, as many exporters write): it is spread to
    // three before tobj, which needs r g b, sees it.
    let mut rewritten = String::with_capacity(text.len() + 16);
    for (i, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        if let Some(k @ ("Ka" | "Kd" | "Ks" | "Ke")) = words.next() {
            let nums: Vec<&str> = words.take(3).filter(|w| w.parse::<f32>().is_ok()).collect();
            match nums.len() {
                3 => {}
                1 => {
                    let g = nums[0];
                    rewritten.push_str(&format!("{k} {g} {g} {g}\n"));
                    continue;
                }
                _ => return Err(err(i + 1, k, format!("'{k}' needs three numbers (r g b) or one (a grey)"))),
            }
        }
        rewritten.push_str(line);
        rewritten.push('\n');
    }
    let bytes = rewritten.as_bytes();
    let pos = Rc::new(Cell::new(0usize));
    let mut reader = CountingReader { data: bytes, pos: pos.clone() };
    tobj::load_mtl_buf(&mut reader)
        .map_err(|e| {
            let p = pos.get();
            let line = bytes[..p.saturating_sub(1).min(bytes.len())].iter().filter(|&&b| b == b'\n').count() + 1;
            let word = text.lines().nth(line - 1).and_then(|l| l.split_whitespace().next()).unwrap_or("mtl");
            err(line, word, e.to_string())
        })
        .map(|(mut mats, map)| {
            if let Some(line) = lossy_line
                && let Some(m) = mats.first_mut()
            {
                // tobj's material has no warning list: the note travels in an unknown parameter
                // that `parse_with` turns into a scene warning.
                m.unknown_param.insert(NOT_UTF8_KEY.into(), not_utf8_warning(path, line));
            }
            (mats, map)
        })
}

/// The key under which [`parse_mtl`] leaves its "not UTF-8" warning in the first material.
const NOT_UTF8_KEY: &str = "\u{0}pathtracer-not-utf8";

fn not_utf8_warning(path: &Path, line: usize) -> String {
    format!(
        "{}:{line}: bytes that are not UTF-8 (from line {line} on) are replaced by U+FFFD; names and comments there may read wrong",
        path.display()
    )
}

/// The text of `bytes`: `(None, None)` when they are UTF-8 already, else the lossy decoding and
/// the 1-based line of the first invalid byte. Invalid bytes are tolerated only where text is
/// free: after a `#` (a comment) or in a line naming something (`o`, `g`, `usemtl`, `mtllib`,
/// `newmtl`, `map_…`); elsewhere (a binary file, a mangled number) the line is the error,
/// `Err(line)`.
fn lossy_utf8(bytes: &[u8]) -> Result<(Option<String>, Option<usize>), usize> {
    if std::str::from_utf8(bytes).is_ok() {
        return Ok((None, None));
    }
    let mut first = None;
    for (i, line) in bytes.split(|&b| b == b'\n').enumerate() {
        let Err(e) = std::str::from_utf8(line) else { continue };
        let prefix = String::from_utf8_lossy(&line[..e.valid_up_to()]);
        let word = prefix.split_whitespace().next().unwrap_or("");
        let free = prefix.contains('#')
            || matches!(word, "o" | "g" | "usemtl" | "mtllib" | "newmtl")
            || word.starts_with("map_");
        if !free {
            return Err(i + 1);
        }
        first.get_or_insert(i + 1);
    }
    Ok((Some(String::from_utf8_lossy(bytes).into_owned()), first))
}

/// Checks every face corner against the elements defined before it (so that tobj never sees
/// an index out of range, which it would report only at the end of the object, with no line).
/// Returns the number of points and lines (skipped).
fn precheck_obj(text: &str) -> Result<usize, (usize, u32, String, String)> {
    let (mut nv, mut nt, mut nn) = (0i64, 0i64, 0i64);
    let mut skipped = 0usize;
    for (i, line) in text.lines().enumerate() {
        let line_no = i + 1;
        let mut words = line.split_whitespace();
        match words.next() {
            Some(kw @ ("v" | "vn" | "vt")) => {
                match kw {
                    "v" => nv += 1,
                    "vn" => nn += 1,
                    _ => nt += 1,
                }
                // A number that is not finite (`nan`, `inf`) is refused where it stands.
                let mut at = 0usize;
                for w in line.split_whitespace() {
                    let start = at + line[at..].find(w).unwrap_or(0);
                    at = start + w.len();
                    if let Ok(x) = w.parse::<f64>()
                        && !x.is_finite()
                    {
                        let col = u32::try_from(line[..start].chars().count() + 1).unwrap_or(u32::MAX);
                        return Err((line_no, col, kw.into(), format!("'{w}' is not a finite number")));
                    }
                }
            }
            Some(kw @ ("f" | "l")) => {
                let corners: Vec<&str> = words.collect();
                if kw == "l" || corners.len() < 3 {
                    skipped += 1;
                }
                for (c, corner) in corners.iter().enumerate() {
                    let parts: Vec<&str> = corner.split('/').collect();
                    if parts.len() > 3 {
                        return Err((
                            line_no,
                            1,
                            kw.into(),
                            format!("corner {} ('{corner}') has more than three indices", c + 1),
                        ));
                    }
                    for (k, part) in parts.iter().enumerate() {
                        let (what, n) = [("vertex", nv), ("texture coordinate", nt), ("normal", nn)][k];
                        if part.is_empty() {
                            if k == 0 {
                                return Err((
                                    line_no,
                                    1,
                                    kw.into(),
                                    format!("corner {} ('{corner}') has no vertex index", c + 1),
                                ));
                            }
                            continue;
                        }
                        let Ok(x) = part.parse::<i64>() else {
                            return Err((
                                line_no,
                                1,
                                kw.into(),
                                format!("corner {} ('{corner}'): '{part}' is not an index", c + 1),
                            ));
                        };
                        if x == 0 || x > n || x < -n {
                            return Err((line_no, 1, kw.into(), {
                                let (are, whats) = match (n, what) {
                                    (1, _) => ("is", what.to_string()),
                                    (_, "vertex") => ("are", "vertices".to_string()),
                                    _ => ("are", format!("{what}s")),
                                };
                                format!(
                                    "corner {} refers to {what} {x}, but {n} {whats} {are} defined before this line",
                                    c + 1
                                )
                            }));
                        }
                    }
                }
            }
            _ => {}
        }
    }
    Ok(skipped)
}

/// A `BufRead` over bytes that publishes how far it has been read (for line numbers).
struct CountingReader<'a> {
    data: &'a [u8],
    pos: Rc<Cell<usize>>,
}

impl Read for CountingReader<'_> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let avail = self.fill_buf()?;
        let n = avail.len().min(buf.len());
        buf[..n].copy_from_slice(&avail[..n]);
        self.consume(n);
        Ok(n)
    }
}

impl BufRead for CountingReader<'_> {
    fn fill_buf(&mut self) -> std::io::Result<&[u8]> {
        Ok(&self.data[self.pos.get().min(self.data.len())..])
    }

    fn consume(&mut self, amt: usize) {
        self.pos.set((self.pos.get() + amt).min(self.data.len()));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f0_round_trips_through_the_conductor() {
        let f0 = Vec3::new(0.04, 0.5, 0.95);
        let (eta, k) = conductor_from_f0(f0);
        let back = ((eta - 1.0) * (eta - 1.0) + k * k) / ((eta + 1.0) * (eta + 1.0) + k * k);
        assert!((back - f0).abs().max_element() < 1e-5, "{back}");
    }

    #[test]
    fn option_arguments_are_skipped() {
        assert_eq!(texture_file_name("-s 1 1 1 wood.png"), "wood.png");
        assert_eq!(texture_file_name("my wood.png"), "my wood.png");
    }
}
