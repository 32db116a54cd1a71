//! The PLY loader (`.ply`, Turk 1994): ASCII, binary little-endian and binary big-endian.
//!
//! Reads the `vertex` element's `x y z` (required), `nx ny nz` and `u v` / `s t` /
//! `texture_u texture_v` (optional), and the `face` element's `vertex_indices` (or
//! `vertex_index`) lists, fanned into triangles (p0, p_i, p_i+1). Every other element and
//! property is read past and ignored. Positions are used as they are (no transform, no axis
//! change); the mesh gets CS184-style recomputed vertex normals like every other mesh, and the
//! file's normals (if any) are kept per corner in [`Mesh::file_normals`].
//!
//! A PLY file has no materials, lights or camera: the scene gets one default diffuse material
//! and no light or camera; [`Scene::warnings`] says so.
//!
//! Counts in the header are checked against the bytes present before anything is allocated
//! from them, and every index is checked against the vertex count.
use crate::{LoadError, Location, Material, Mesh, Scene};
use pathtracer_math::{Vec2, Vec3};
use std::path::Path;

/// Loads a PLY file.
///
/// # Errors
/// See [`LoadError`]; header errors name the header line.
pub fn load(path: &Path) -> Result<Scene, LoadError> {
    let bytes = std::fs::read(path).map_err(|source| LoadError::Io { path: path.to_path_buf(), source })?;
    parse(&bytes, path)
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Format {
    Ascii,
    BinaryLe,
    BinaryBe,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "char" | "int8" => Self::I8,
            "uchar" | "uint8" => Self::U8,
            "short" | "int16" => Self::I16,
            "ushort" | "uint16" => Self::U16,
            "int" | "int32" => Self::I32,
            "uint" | "uint32" => Self::U32,
            "float" | "float32" => Self::F32,
            "double" | "float64" => Self::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Self::I8 | Self::U8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::I32 | Self::U32 | Self::F32 => 4,
            Self::F64 => 8,
        }
    }
}

#[derive(Clone, Debug)]
enum Property {
    Scalar { name: String, ty: Scalar },
    List { name: String, count: Scalar, item: Scalar },
}

#[derive(Clone, Debug)]
struct Element {
    name: String,
    count: usize,
    props: Vec<Property>,
    line: u32,
}

/// Reads values one at a time from the body, in either encoding.
struct Body<'a> {
    format: Format,
    bytes: &'a [u8],
    pos: usize,
    /// ASCII: the line number of `pos` (for messages).
    line: u32,
}

impl Body<'_> {
    fn read(&mut self, ty: Scalar) -> Option<f64> {
        match self.format {
            Format::Ascii => {
                // Skip whitespace, counting lines.
                while let Some(&b) = self.bytes.get(self.pos) {
                    if b == b'\n' {
                        self.line += 1;
                    }
                    if !b.is_ascii_whitespace() {
                        break;
                    }
                    self.pos += 1;
                }
                let start = self.pos;
                while self.bytes.get(self.pos).is_some_and(|b| !b.is_ascii_whitespace()) {
                    self.pos += 1;
                }
                let tok = std::str::from_utf8(&self.bytes[start..self.pos]).ok()?;
                let v: f64 = tok.parse().ok()?;
                v.is_finite().then_some(v)
            }
            Format::BinaryLe | Format::BinaryBe => {
                let n = ty.size();
                let raw = self.bytes.get(self.pos..self.pos + n)?;
                self.pos += n;
                let le = self.format == Format::BinaryLe;
                let mut b = [0u8; 8];
                b[..n].copy_from_slice(raw);
                if !le {
                    b[..n].reverse();
                }
                Some(match ty {
                    Scalar::I8 => f64::from(b[0] as i8),
                    Scalar::U8 => f64::from(b[0]),
                    Scalar::I16 => f64::from(i16::from_le_bytes([b[0], b[1]])),
                    Scalar::U16 => f64::from(u16::from_le_bytes([b[0], b[1]])),
                    Scalar::I32 => f64::from(i32::from_le_bytes([b[0], b[1], b[2], b[3]])),
                    Scalar::U32 => f64::from(u32::from_le_bytes([b[0], b[1], b[2], b[3]])),
                    Scalar::F32 => f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
                    Scalar::F64 => f64::from_le_bytes(b),
                })
            }
        }
    }
}

/// Parses PLY bytes; `path` is used in messages only.
///
/// # Errors
/// See [`LoadError`].
pub fn parse(bytes: &[u8], path: &Path) -> Result<Scene, LoadError> {
    let invalid = |line: u32, element: &str, message: String| LoadError::Invalid {
        path: path.to_path_buf(),
        loc: Location { line, col: 1 },
        element: element.to_string(),
        message,
    };
    if !bytes.starts_with(b"ply\n") && !bytes.starts_with(b"ply\r\n") {
        return Err(invalid(1, "ply", "not a PLY file: it does not start with 'ply'".into()));
    }
    // Header: lines up to "end_header".
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    let mut pos = 0usize;
    let mut line_no = 0u32;
    let mut unknown_header: Option<(u32, String)> = None;
    let mut unknown_lines = 0usize;
    let mut header_warnings = Vec::new();
    loop {
        let Some(end) = bytes[pos..].iter().position(|&b| b == b'\n') else {
            return Err(invalid(line_no + 1, "header", "the header has no 'end_header' line".into()));
        };
        let raw = &bytes[pos..pos + end];
        pos += end + 1;
        line_no += 1;
        let line = std::str::from_utf8(raw)
            .map_err(|_| invalid(line_no, "header", "the header line is not text".into()))?
            .trim_end_matches('\r');
        let mut words = line.split_ascii_whitespace();
        match words.next() {
            Some("ply") | Some("comment") | Some("obj_info") | None => {}
            Some("format") => {
                format = Some(match words.next() {
                    Some("ascii") => Format::Ascii,
                    Some("binary_little_endian") => Format::BinaryLe,
                    Some("binary_big_endian") => Format::BinaryBe,
                    other => {
                        return Err(invalid(line_no, "format", format!("unknown format {:?}", other.unwrap_or(""))));
                    }
                });
            }
            Some("element") => {
                let (Some(name), Some(count)) = (words.next(), words.next()) else {
                    return Err(invalid(line_no, "element", "expected 'element NAME COUNT'".into()));
                };
                let count: usize = count.parse().map_err(|_| {
                    invalid(line_no, "element", format!("count '{count}' is not a non-negative integer"))
                })?;
                elements.push(Element { name: name.to_string(), count, props: Vec::new(), line: line_no });
            }
            Some("property") => {
                let Some(el) = elements.last_mut() else {
                    return Err(invalid(line_no, "property", "a property before any element".into()));
                };
                let ws: Vec<&str> = words.collect();
                let prop = match ws.as_slice() {
                    ["list", c, i, name] => {
                        let (Some(count), Some(item)) = (Scalar::parse(c), Scalar::parse(i)) else {
                            return Err(invalid(line_no, "property", format!("unknown list types '{c} {i}'")));
                        };
                        if matches!(count, Scalar::F32 | Scalar::F64) {
                            return Err(invalid(line_no, "property", "a list count must be an integer type".into()));
                        }
                        Property::List { name: (*name).to_string(), count, item }
                    }
                    [t, name] => {
                        let Some(ty) = Scalar::parse(t) else {
                            return Err(invalid(line_no, "property", format!("unknown type '{t}'")));
                        };
                        Property::Scalar { name: (*name).to_string(), ty }
                    }
                    _ => return Err(invalid(line_no, "property", format!("cannot read '{line}'"))),
                };
                el.props.push(prop);
            }
            Some("end_header") => break,
            Some(other) => {
                // Other writers put free text in the header (Blender 2.47: "Created by
                // Blender3D 247 - www.blender3d.org"): skip such lines, with one warning.
                if unknown_header.is_none() {
                    unknown_header = Some((line_no, other.to_string()));
                }
                unknown_lines += 1;
            }
        }
    }
    if let Some((first, word)) = unknown_header {
        let more = if unknown_lines > 1 { format!(" and {} more", unknown_lines - 1) } else { String::new() };
        header_warnings.push(format!(
            "{}:{first}: unknown header line starting with '{word}'{more} skipped (PLY headers know ply, format, comment, obj_info, element, property, end_header)",
            path.display()
        ));
    }
    let Some(format) = format else {
        return Err(invalid(line_no, "header", "the header has no 'format' line".into()));
    };
    let Some(vi) = elements.iter().position(|e| e.name == "vertex") else {
        return Err(invalid(line_no, "header", "there is no 'vertex' element".into()));
    };
    // Never allocate from a header count before checking it against the bytes present:
    // every record takes at least one byte in binary (two in ASCII: a digit and a separator).
    let remaining = bytes.len() - pos;
    let min_record = |e: &Element| -> usize {
        let per = match format {
            Format::Ascii => e.props.len() * 2,
            _ => e
                .props
                .iter()
                .map(|p| match p {
                    Property::Scalar { ty, .. } => ty.size(),
                    Property::List { count, .. } => count.size(),
                })
                .sum(),
        };
        per.max(1)
    };
    let mut need = 0usize;
    for e in &elements {
        need = need.saturating_add(e.count.saturating_mul(min_record(e)));
        if need > remaining {
            return Err(invalid(
                e.line,
                "element",
                format!(
                    "element '{}' declares {} records, more than the {remaining} bytes of data can hold",
                    e.name, e.count
                ),
            ));
        }
    }

    let vertex = &elements[vi];
    let find = |names: &[&str]| {
        names
            .iter()
            .find_map(|n| vertex.props.iter().position(|p| matches!(p, Property::Scalar { name, .. } if name == n)))
    };
    let (Some(px), Some(py), Some(pz)) = (find(&["x"]), find(&["y"]), find(&["z"])) else {
        return Err(invalid(vertex.line, "element", "the vertex element has no x, y and z properties".into()));
    };
    let normal_props = (find(&["nx"]), find(&["ny"]), find(&["nz"]));
    let uv_props = (find(&["u", "s", "texture_u"]), find(&["v", "t", "texture_v"]));

    let mut body = Body { format, bytes, pos, line: line_no + 1 };
    let mut positions = Vec::with_capacity(vertex.count);
    let mut normals: Option<Vec<Vec3>> = matches!(normal_props, (Some(_), Some(_), Some(_))).then(Vec::new);
    let mut uvs: Option<Vec<Vec2>> = matches!(uv_props, (Some(_), Some(_))).then(Vec::new);
    let mut tris: Vec<[u32; 3]> = Vec::new();
    let mut tri_corners: Vec<[u32; 3]> = Vec::new();
    let mut skipped_faces = 0usize;
    let mut values: Vec<f64> = Vec::new();
    let mut list: Vec<f64> = Vec::new();
    for (ei, e) in elements.iter().enumerate() {
        let is_face = e.name == "face";
        let face_list = e.props.iter().position(
            |p| matches!(p, Property::List { name, .. } if name == "vertex_indices" || name == "vertex_index"),
        );
        for r in 0..e.count {
            let truncated = |body: &Body| {
                let where_ =
                    if format == Format::Ascii { format!("line {}", body.line) } else { format!("byte {}", body.pos) };
                invalid(
                    e.line,
                    "element",
                    format!("record {} of element '{}' is truncated or not a number ({where_})", r + 1, e.name),
                )
            };
            values.clear();
            for (pi, p) in e.props.iter().enumerate() {
                match p {
                    Property::Scalar { ty, .. } => values.push(body.read(*ty).ok_or_else(|| truncated(&body))?),
                    Property::List { count, item, .. } => {
                        let n = body.read(*count).ok_or_else(|| truncated(&body))?;
                        if n < 0.0 || n.fract() != 0.0 {
                            return Err(invalid(
                                e.line,
                                "element",
                                format!("record {} has a list length of {n}", r + 1),
                            ));
                        }
                        let n = n as usize;
                        if n > body.bytes.len() - body.pos.min(body.bytes.len()) {
                            return Err(truncated(&body));
                        }
                        let keep = is_face && Some(pi) == face_list;
                        if keep {
                            list.clear();
                        }
                        for _ in 0..n {
                            let v = body.read(*item).ok_or_else(|| truncated(&body))?;
                            if keep {
                                list.push(v);
                            }
                        }
                        values.push(f64::NAN);
                    }
                }
            }
            if ei == vi {
                let p = Vec3::new(values[px] as f32, values[py] as f32, values[pz] as f32);
                if !p.is_finite() {
                    return Err(invalid(e.line, "element", format!("vertex {} has a non-finite position", r + 1)));
                }
                positions.push(p);
                if let (Some(ns), (Some(a), Some(b), Some(c))) = (normals.as_mut(), normal_props) {
                    ns.push(Vec3::new(values[a] as f32, values[b] as f32, values[c] as f32).normalize_or_zero());
                }
                if let (Some(us), (Some(a), Some(b))) = (uvs.as_mut(), uv_props) {
                    us.push(Vec2::new(values[a] as f32, values[b] as f32));
                }
            } else if is_face && face_list.is_some() {
                if list.len() < 3 {
                    skipped_faces += 1;
                    continue;
                }
                for &v in &list {
                    if v < 0.0 || v.fract() != 0.0 || v >= vertex.count as f64 {
                        return Err(invalid(
                            e.line,
                            "element",
                            format!("face {} refers to vertex {v}, but there are {} vertices", r + 1, vertex.count),
                        ));
                    }
                }
                for j in 1..list.len() - 1 {
                    let t = [list[0] as u32, list[j] as u32, list[j + 1] as u32];
                    tris.push(t);
                    tri_corners.push(t);
                }
            }
        }
    }
    if !elements.iter().any(|e| e.name == "face") {
        return Err(invalid(line_no, "header", "there is no 'face' element: point clouds are not supported".into()));
    }

    let mut scene = Scene::default();
    scene.materials.push(Material::default_diffuse());
    let file_normals = normals.map(|ns| tri_corners.iter().map(|t| t.map(|i| ns[i as usize])).collect());
    let uvs = uvs.map(|us| tri_corners.iter().map(|t| t.map(|i| us[i as usize])).collect());
    let name = path.file_stem().map_or_else(|| "mesh".to_string(), |s| s.to_string_lossy().into_owned());
    let mut mesh = Mesh {
        name,
        positions,
        indices: tris,
        normals: Vec::new(),
        file_normals,
        uvs,
        material: 0,
        ..Default::default()
    };
    mesh.compute_vertex_normals();
    scene.meshes.push(mesh);
    scene.warnings.append(&mut header_warnings);
    if skipped_faces > 0 {
        scene
            .warnings
            .push(format!("{}: {skipped_faces} face(s) with fewer than 3 vertices are skipped", path.display()));
    }
    scene.warnings.push(format!(
        "{}: a PLY file has no camera, lights or materials: default diffuse 0.5 is used",
        path.display()
    ));
    Ok(scene)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse_str(s: &str) -> Result<Scene, LoadError> {
        parse(s.as_bytes(), Path::new("t.ply"))
    }

    const QUAD: &str = "ply\nformat ascii 1.0\ncomment a unit quad\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n";

    #[test]
    fn ascii_quad_is_fanned() {
        let s = parse_str(QUAD).unwrap();
        assert_eq!(s.meshes[0].indices, vec![[0, 1, 2], [0, 2, 3]]);
        assert_eq!(s.meshes[0].positions[2], Vec3::new(1.0, 1.0, 0.0));
        assert!(s.meshes[0].normals.iter().all(|n| (*n - Vec3::Z).length() < 1e-6));
    }

    #[test]
    fn binary_matches_ascii() {
        for (fmt, le) in [("binary_little_endian", true), ("binary_big_endian", false)] {
            let mut b = format!("ply\nformat {fmt} 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nproperty uchar flags\nelement face 1\nproperty list uchar uint vertex_indices\nend_header\n").into_bytes();
            for v in [[0.0f32, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 3.0, 0.5]] {
                for c in v {
                    b.extend(if le { c.to_le_bytes() } else { c.to_be_bytes() });
                }
                b.push(7);
            }
            b.push(3);
            for i in [0u32, 1, 2] {
                b.extend(if le { i.to_le_bytes() } else { i.to_be_bytes() });
            }
            let s = parse(&b, Path::new("b.ply")).unwrap();
            assert_eq!(s.meshes[0].indices, vec![[0, 1, 2]], "{fmt}");
            assert_eq!(s.meshes[0].positions[2], Vec3::new(0.0, 3.0, 0.5), "{fmt}");
        }
    }

    #[test]
    fn bad_files_are_refused_with_a_location() {
        let e = parse_str("hello").unwrap_err().to_string();
        assert!(e.contains("t.ply") && e.contains("does not start with 'ply'"), "{e}");
        let e = parse_str(&QUAD.replace("element vertex 4", "element vertex 99999999999")).unwrap_err().to_string();
        assert!(e.contains("t.ply:4:") && e.contains("more than"), "{e}");
        let e = parse_str(&QUAD.replace("4 0 1 2 3", "4 0 1 2 9")).unwrap_err().to_string();
        assert!(e.contains("refers to vertex 9"), "{e}");
        let e = parse_str(&QUAD.replace("1 1 0\n", "1 x 0\n")).unwrap_err().to_string();
        assert!(e.contains("record 3 of element 'vertex'") && e.contains("line 13"), "{e}");
        let e = parse_str(&QUAD.replace("end_header\n", "")).unwrap_err().to_string();
        assert!(e.contains("end_header"), "{e}");
        let e = parse_str(&QUAD.replace("format ascii", "format weird")).unwrap_err().to_string();
        assert!(e.contains("t.ply:2:") && e.contains("unknown format"), "{e}");
    }
}
