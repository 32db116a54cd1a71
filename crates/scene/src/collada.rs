//! The CS184 COLLADA loader (`.dae`): COLLADA 1.4 as Blender exports it, plus the
//! `<extra><technique profile="CGL">` blocks of UC Berkeley's CS184/284A "PathTracer".
//!
//! # What is read
//! - `<up_axis>` (`Y_UP` by default). The scene is turned Y up exactly as CS184 does:
//!   `Z_UP` maps (x, y, z) → (−x, z, y) and `X_UP` maps (x, y, z) → (y, x, −z); both are
//!   rotations, applied as the root of the node hierarchy.
//! - The `<visual_scene>` named by `<scene><instance_visual_scene>` (else the first one), its
//!   node tree with `<matrix>` (row-major, column vectors; missing numbers read as 0 as in
//!   CS184, e.g. CBgems' 15-number camera matrix), `<translate>`, `<rotate>` (axis, degrees) and
//!   `<scale>`, composed parent × child in document order. (CS184 itself misreads `<scale>`,
//!   putting z into the y slot; this loader applies it as COLLADA defines it.)
//! - `<instance_geometry>` of a `<mesh>`: `<polylist>`, `<triangles>` and `<polygons>` with any
//!   number of `<input>`s at any offsets (`VERTEX` through `<vertices>`, `NORMAL`, the first
//!   `TEXCOORD` set), polygons triangulated as a fan (p0, p_i, p_i+1). One [`Mesh`] is made per
//!   primitive list and instance.
//! - `<instance_geometry>` of a CGL `<sphere><radius>`: centre T·(0,0,0), radius scaled by the
//!   cube root of |det| of the transform's linear part (1 in every CS184 file).
//! - Materials through `bind_material/instance_material` (symbol → `<material>` →
//!   `<instance_effect>` → `<effect>`): the **last** child of the effect's CGL technique
//!   (`emission`, `mirror`, `glass`, `refraction`, `microfacet`) decides the kind; otherwise the
//!   `phong`/`lambert`/`blinn` diffuse colour is a Lambertian reflectance; geometry with no bound
//!   material gets diffuse 0.5.
//! - `<instance_light>`: the light's kind is the first child of its CGL technique if there is
//!   one, else of `technique_common` (`area`, `point`, `spot`, `directional`, `ambient`). With
//!   T the node's world transform and L its linear part: position T·(0,0,0); direction
//!   normalize(L·(0,0,−1)); an area light's edges are L·(−1,0,0) and L·(0,1,0).
//! - `<instance_camera>` with a `<perspective>` (`xfov`/`yfov`/`aspect_ratio`/`znear`/`zfar`);
//!   the first camera in node order is used.
//!
//! # Robustness
//! Every error names the file, the line and column, and the element. Counts written in the
//! file are only compared against the data actually present, never used to allocate. Elements
//! this loader does not understand produce one warning per kind in [`Scene::warnings`].
use crate::{
    Attenuation, CameraDesc, Light, LoadError, Location, Material, MaterialId, MaterialKind, Mesh, Scene, Sphere,
    UpAxis,
};
use pathtracer_math::{DMat4, DVec3, DVec4, Vec2, Vec3};
use roxmltree::{Document, Node};
use std::collections::{HashMap, HashSet};
use std::path::Path;

/// Loads a COLLADA file.
///
/// # Errors
/// See [`LoadError`].
pub fn load(path: &Path) -> Result<Scene, LoadError> {
    let bytes = std::fs::read(path).map_err(|source| LoadError::Io { path: path.to_path_buf(), source })?;
    let text = String::from_utf8(bytes).map_err(|e| LoadError::NotXml {
        path: path.to_path_buf(),
        reason: format!("the file is not UTF-8 text (invalid byte at offset {})", e.utf8_error().valid_up_to()),
    })?;
    let mut scene = parse_str(&text, path)?;
    scene.camera_rule = crate::CameraRule::Cs184Framing;
    Ok(scene)
}

/// Parses COLLADA text; `path` is used in messages only.
///
/// # Errors
/// See [`LoadError`].
pub fn parse_str(text: &str, path: &Path) -> Result<Scene, LoadError> {
    let trimmed = text.trim_start_matches('\u{feff}').trim_start();
    if !trimmed.starts_with('<') {
        let start: String = trimmed.chars().take(16).collect();
        return Err(LoadError::NotXml {
            path: path.to_path_buf(),
            reason: format!("it starts with {start:?}, not with '<'"),
        });
    }
    let opts = roxmltree::ParsingOptions { allow_dtd: true, ..Default::default() };
    let doc = Document::parse_with_options(text, opts).map_err(|e| {
        let loc = match e {
            // roxmltree reports 1:1 for these; the parser stopped at the end of the text.
            roxmltree::Error::UnclosedRootNode | roxmltree::Error::UnexpectedEndOfStream => end_of(text),
            _ => Location { line: e.pos().row, col: e.pos().col },
        };
        // The location is already in front of the message; drop roxmltree's own " at L:C".
        let message = e.to_string().replacen(&format!(" at {}", e.pos()), "", 1);
        LoadError::Xml { path: path.to_path_buf(), loc, message }
    })?;
    Parser::new(&doc, path).run()
}

/// The location just past the last character of `text`.
fn end_of(text: &str) -> Location {
    let last_line = text.rsplit('\n').next().unwrap_or("");
    let line = text.bytes().filter(|&b| b == b'\n').count() + 1;
    let col = last_line.chars().count() + 1;
    Location { line: u32::try_from(line).unwrap_or(u32::MAX), col: u32::try_from(col).unwrap_or(u32::MAX) }
}

/// The rotation that turns a file's frame Y up (CS184's convention).
fn to_y_up(up: UpAxis) -> DMat4 {
    let rows = match up {
        UpAxis::Y => return DMat4::IDENTITY,
        // (x, y, z) -> (-x, z, y)
        UpAxis::Z => [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
        // (x, y, z) -> (y, x, -z)
        UpAxis::X => [0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0],
    };
    DMat4::from_cols_array(&rows).transpose()
}

/// A `<source>` read as a float array through its accessor.
struct Source {
    values: Vec<f64>,
    offset: usize,
    stride: usize,
    count: usize,
}

impl Source {
    fn get<const N: usize>(&self, i: usize) -> [f64; N] {
        let base = self.offset + i * self.stride;
        std::array::from_fn(|k| self.values[base + k])
    }
}

/// The role of one `<input>` of a primitive list.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Semantic {
    Vertex,
    Normal,
    TexCoord,
}

struct Parser<'a, 'input> {
    doc: &'a Document<'input>,
    path: &'a Path,
    ids: HashMap<&'a str, Node<'a, 'input>>,
    to_y_up: DMat4,
    scene: Scene,
    warned: HashSet<String>,
    materials: HashMap<roxmltree::NodeId, MaterialId>,
    default_material: Option<MaterialId>,
    cameras_seen: usize,
    /// Document index of every `<geometry>`.
    geometry_index: HashMap<roxmltree::NodeId, u32>,
    /// `<instance_geometry>` elements met so far (document order of the nodes).
    instances: u32,
}

type Res<T> = Result<T, LoadError>;

fn is(n: &Node, name: &str) -> bool {
    n.is_element() && n.tag_name().name() == name
}

fn child<'a, 'i>(n: Node<'a, 'i>, name: &str) -> Option<Node<'a, 'i>> {
    n.children().find(|c| is(c, name))
}

fn children<'a, 'i: 'a>(n: Node<'a, 'i>, name: &'a str) -> impl Iterator<Item = Node<'a, 'i>> + 'a {
    n.children().filter(move |c| is(c, name))
}

/// The `<technique profile="CGL">` inside an element's `<extra>`.
fn cgl_technique<'a, 'i>(n: Node<'a, 'i>) -> Option<Node<'a, 'i>> {
    children(n, "extra").flat_map(|e| children(e, "technique")).find(|t| t.attribute("profile") == Some("CGL"))
}

impl<'a, 'input> Parser<'a, 'input> {
    fn new(doc: &'a Document<'input>, path: &'a Path) -> Self {
        let ids = doc.descendants().filter_map(|n| n.attribute("id").map(|id| (id, n))).collect();
        let geometry_index =
            doc.descendants().filter(|n| is(n, "geometry")).enumerate().map(|(i, n)| (n.id(), i as u32)).collect();
        Self {
            doc,
            path,
            ids,
            to_y_up: DMat4::IDENTITY,
            scene: Scene::default(),
            warned: HashSet::new(),
            materials: HashMap::new(),
            default_material: None,
            cameras_seen: 0,
            geometry_index,
            instances: 0,
        }
    }

    fn loc(&self, n: Node) -> Location {
        let p = self.doc.text_pos_at(n.range().start);
        Location { line: p.row, col: p.col }
    }

    fn err(&self, n: Node, message: impl Into<String>) -> LoadError {
        LoadError::Invalid {
            path: self.path.to_path_buf(),
            loc: self.loc(n),
            element: n.tag_name().name().to_string(),
            message: message.into(),
        }
    }

    /// Records a warning once per `key`.
    fn warn(&mut self, key: &str, n: Node, message: impl Into<String>) {
        if self.warned.insert(key.to_string()) {
            let loc = self.loc(n);
            self.scene.warnings.push(format!("{}:{loc}: {} (reported once)", self.path.display(), message.into()));
        }
    }

    fn resolve(&self, from: Node<'a, 'input>, url: &str) -> Res<Node<'a, 'input>> {
        let Some(id) = url.strip_prefix('#') else {
            return Err(self.err(from, format!("reference '{url}' is not a local '#id' reference")));
        };
        self.ids
            .get(id)
            .copied()
            .ok_or_else(|| self.err(from, format!("reference '{url}' does not resolve: no element has id '{id}'")))
    }

    fn attr_url(&self, n: Node<'a, 'input>, attr: &str) -> Res<Node<'a, 'input>> {
        let url = n.attribute(attr).ok_or_else(|| self.err(n, format!("missing attribute '{attr}'")))?;
        self.resolve(n, url)
    }

    /// All numbers in an element's text.
    fn floats(&self, n: Node) -> Res<Vec<f64>> {
        let text = n.text().unwrap_or("");
        let mut out = Vec::new();
        for (i, tok) in text.split_ascii_whitespace().enumerate() {
            let v: f64 = tok.parse().map_err(|_| {
                // Some exporters (assimp's earthCylindrical.DAE, teapots.DAE) wrote numbers with
                // the locale's decimal comma: refused, naming the value, since "1,5" could as
                // well be a list written with commas.
                let hint = if tok.contains(',') && tok.replacen(',', ".", 1).parse::<f64>().is_ok() {
                    "; it has a decimal comma, but COLLADA (xs:float) numbers use a decimal point: re-export the file with '.' decimals"
                } else {
                    ""
                };
                self.err(n, format!("value {} ('{tok}') is not a number{hint}", i + 1))
            })?;
            if !v.is_finite() {
                return Err(self.err(n, format!("value {} ('{tok}') is not finite", i + 1)));
            }
            out.push(v);
        }
        Ok(out)
    }

    /// Exactly `N` numbers.
    fn floats_n<const N: usize>(&self, n: Node) -> Res<[f64; N]> {
        let v = self.floats(n)?;
        if v.len() < N {
            return Err(self.err(n, format!("expected {N} numbers, found {}", v.len())));
        }
        Ok(std::array::from_fn(|i| v[i]))
    }

    /// The colour in a child element (first three numbers), or `default`.
    fn color_of(&self, parent: Node, name: &str, default: Vec3) -> Res<Vec3> {
        match child(parent, name) {
            Some(c) => {
                // Either the numbers directly (CGL) or inside a <color> (COLLADA).
                let target = child(c, "color").unwrap_or(c);
                let [r, g, b] = self.floats_n::<3>(target)?;
                Ok(Vec3::new(r as f32, g as f32, b as f32))
            }
            None => Ok(default),
        }
    }

    fn scalar_of(&self, parent: Node, name: &str, default: f32) -> Res<f32> {
        match child(parent, name) {
            Some(c) => {
                let target = child(c, "float").unwrap_or(c);
                Ok(self.floats_n::<1>(target)?[0] as f32)
            }
            None => Ok(default),
        }
    }

    fn unsigned(&self, n: Node, tok: &str, what: &str) -> Res<usize> {
        tok.parse().map_err(|_| self.err(n, format!("{what} '{tok}' is not a non-negative integer")))
    }

    fn run(mut self) -> Res<Scene> {
        let root = self.doc.root_element();
        if root.tag_name().name() != "COLLADA" {
            return Err(self.err(root, "the root element is not <COLLADA>; this is not a COLLADA document"));
        }
        let up = match child(root, "asset").and_then(|a| child(a, "up_axis")) {
            Some(u) => match u.text().map(str::trim) {
                Some("Y_UP") | None => UpAxis::Y,
                Some("Z_UP") => UpAxis::Z,
                Some("X_UP") => UpAxis::X,
                Some(other) => {
                    return Err(self.err(u, format!("unknown up axis '{other}' (expected X_UP, Y_UP or Z_UP)")));
                }
            },
            None => UpAxis::Y,
        };
        self.to_y_up = to_y_up(up);
        self.scene.up_axis = up;

        for lib in root.children().filter(Node::is_element) {
            let name = lib.tag_name().name();
            let has_content = lib.children().any(|c| c.is_element());
            if has_content
                && matches!(
                    name,
                    "library_animations" | "library_controllers" | "library_physics_scenes" | "library_physics_models"
                )
            {
                self.warn(name, lib, format!("<{name}> is not supported and is ignored"));
            }
        }

        let visual_scene = match child(root, "scene").and_then(|s| child(s, "instance_visual_scene")) {
            Some(ivs) => self.attr_url(ivs, "url")?,
            None => match child(root, "library_visual_scenes").and_then(|l| child(l, "visual_scene")) {
                Some(vs) => vs,
                None => return Err(self.err(root, "the document has no <visual_scene>")),
            },
        };
        if visual_scene.tag_name().name() != "visual_scene" {
            return Err(self.err(visual_scene, "<instance_visual_scene> does not point to a <visual_scene>"));
        }

        // Depth-first, document order, without recursion.
        let mut stack: Vec<(Node<'a, 'input>, DMat4)> =
            children(visual_scene, "node").map(|n| (n, self.to_y_up)).collect::<Vec<_>>();
        stack.reverse();
        while let Some((node, parent)) = stack.pop() {
            let world = parent * self.node_transform(node)?;
            let mut kids = Vec::new();
            for c in node.children().filter(Node::is_element) {
                match c.tag_name().name() {
                    "matrix" | "translate" | "rotate" | "scale" | "extra" => {}
                    "node" => kids.push((c, world)),
                    "instance_geometry" => self.instance_geometry(c, &world)?,
                    "instance_light" => self.instance_light(c, &world)?,
                    "instance_camera" => self.instance_camera(c, &world)?,
                    other => {
                        let other = other.to_string();
                        self.warn(&other, c, format!("<{other}> in a <node> is not supported and is ignored"));
                    }
                }
            }
            stack.extend(kids.into_iter().rev());
        }
        if self.cameras_seen > 1 {
            let n = self.cameras_seen;
            self.scene
                .warnings
                .push(format!("{}: {n} cameras are instanced; the first one is used", self.path.display()));
        }
        if !self.scene.is_lit() {
            self.scene.warnings.push(format!(
                "{}: the scene has no light, emitter or environment; it renders black (COLLADA scenes get no default light, as in CS184; add a light or use -e)",
                self.path.display()
            ));
        }
        Ok(self.scene)
    }

    /// The product of a node's transform elements, in document order.
    fn node_transform(&mut self, node: Node<'a, 'input>) -> Res<DMat4> {
        let mut m = DMat4::IDENTITY;
        for c in node.children().filter(Node::is_element) {
            let t = match c.tag_name().name() {
                "matrix" => {
                    let v = self.floats(c)?;
                    if v.len() != 16 {
                        let n = v.len();
                        self.warn("matrix-size", c, format!("<matrix> has {n} numbers instead of 16; missing ones read as 0 and extra ones are ignored, as CS184 does"));
                    }
                    let mut a = [0.0; 16];
                    for (dst, src) in a.iter_mut().zip(&v) {
                        *dst = *src;
                    }
                    // Row-major in the file; glam is column-major.
                    DMat4::from_cols_array(&a).transpose()
                }
                "translate" => DMat4::from_translation(DVec3::from_array(self.floats_n::<3>(c)?)),
                "scale" => DMat4::from_scale(DVec3::from_array(self.floats_n::<3>(c)?)),
                "rotate" => {
                    let [x, y, z, deg] = self.floats_n::<4>(c)?;
                    let axis = DVec3::new(x, y, z);
                    if axis.length_squared() == 0.0 {
                        return Err(self.err(c, "rotation axis is the zero vector"));
                    }
                    DMat4::from_axis_angle(axis.normalize(), deg.to_radians())
                }
                "lookat" | "skew" => {
                    let name = c.tag_name().name().to_string();
                    self.warn(&name, c, format!("<{name}> transforms are not supported and are ignored"));
                    continue;
                }
                _ => continue,
            };
            m *= t;
        }
        Ok(m)
    }

    fn instance_camera(&mut self, inst: Node<'a, 'input>, world: &DMat4) -> Res<()> {
        let cam = self.attr_url(inst, "url")?;
        self.cameras_seen += 1;
        if self.scene.camera.is_some() {
            return Ok(());
        }
        let Some(persp) =
            child(cam, "optics").and_then(|o| child(o, "technique_common")).and_then(|t| child(t, "perspective"))
        else {
            self.warn("camera-kind", cam, "only perspective cameras are supported; this camera is ignored");
            return Ok(());
        };
        let get =
            |name| -> Res<Option<f64>> { child(persp, name).map(|e| self.floats_n::<1>(e).map(|v| v[0])).transpose() };
        let (xfov, yfov, aspect) = (get("xfov")?, get("yfov")?, get("aspect_ratio")?);
        // Without an aspect ratio, assume CS184's 4:3 window.
        let aspect_or_default = aspect.unwrap_or(4.0 / 3.0);
        let (hfov, vfov) = match (xfov, yfov) {
            (Some(x), Some(y)) => (x, y),
            (Some(x), None) => (x, 2.0 * ((x.to_radians() / 2.0).tan() / aspect_or_default).atan().to_degrees()),
            (None, Some(y)) => (2.0 * ((y.to_radians() / 2.0).tan() * aspect_or_default).atan().to_degrees(), y),
            (None, None) => return Err(self.err(persp, "the camera has neither <xfov> nor <yfov>")),
        };
        for (v, name) in [(hfov, "field of view (x)"), (vfov, "field of view (y)")] {
            if !(v > 0.0 && v < 180.0) {
                return Err(self.err(persp, format!("{name} is {v} degrees; it must be in (0, 180)")));
            }
        }
        self.scene.camera = Some(CameraDesc {
            hfov,
            vfov,
            znear: get("znear")?.unwrap_or(0.01),
            zfar: get("zfar")?.unwrap_or(1e6),
            camera_to_world: *world,
        });
        Ok(())
    }

    fn instance_light(&mut self, inst: Node<'a, 'input>, world: &DMat4) -> Res<()> {
        let light = self.attr_url(inst, "url")?;
        let kind = cgl_technique(light)
            .and_then(|t| t.children().find(Node::is_element))
            .or_else(|| child(light, "technique_common").and_then(|t| t.children().find(Node::is_element)));
        let Some(kind) = kind else {
            return Err(self.err(light, "the light has no type (no CGL technique and no <technique_common> child)"));
        };
        let p = world.transform_point3(DVec3::ZERO).as_vec3();
        let dir = |v: DVec3| world.transform_vector3(v).as_vec3();
        let color = self.color_of(kind, "color", Vec3::ONE)?;
        if color.min_element() < 0.0 {
            let at = child(kind, "color").unwrap_or(kind);
            return Err(self.err(at, format!("light colour {color} has a negative component; it must be >= 0")));
        }
        let attenuation = Attenuation {
            constant: self.scalar_of(kind, "constant_attenuation", 1.0)?,
            linear: self.scalar_of(kind, "linear_attenuation", 0.0)?,
            quadratic: self.scalar_of(kind, "quadratic_attenuation", 0.0)?,
        };
        let forward = dir(DVec3::NEG_Z).normalize_or_zero();
        let light = match kind.tag_name().name() {
            "area" => {
                let (dim_x, dim_y) = (dir(DVec3::NEG_X), dir(DVec3::Y));
                if forward == Vec3::ZERO || dim_x.cross(dim_y).length_squared() == 0.0 {
                    return Err(self.err(inst, "the area light's transform is degenerate (zero area)"));
                }
                Light::Area { position: p, normal: forward, dim_x, dim_y, radiance: color }
            }
            "point" => Light::Point { position: p, intensity: color, attenuation },
            "spot" => Light::Spot {
                position: p,
                direction: forward,
                intensity: color,
                falloff_angle: self.scalar_of(kind, "falloff_angle", 180.0)?,
                falloff_exponent: self.scalar_of(kind, "falloff_exponent", 0.0)?,
                attenuation,
            },
            "directional" => Light::Directional { direction: forward, radiance: color },
            "ambient" => Light::Ambient { radiance: color },
            other => {
                let other = other.to_string();
                self.warn(
                    &format!("light-{other}"),
                    kind,
                    format!("light type <{other}> is not supported; the light is ignored"),
                );
                return Ok(());
            }
        };
        if matches!(light, Light::Spot { .. } | Light::Directional { .. }) && forward == Vec3::ZERO {
            return Err(self.err(inst, "the light's transform is degenerate (no direction)"));
        }
        self.scene.lights.push(light);
        Ok(())
    }

    fn default_material(&mut self) -> MaterialId {
        *self.default_material.get_or_insert_with(|| {
            self.scene.materials.push(Material::default_diffuse());
            (self.scene.materials.len() - 1) as MaterialId
        })
    }

    /// The material bound to `symbol` by an `<instance_geometry>`.
    fn bound_material(&mut self, inst: Node<'a, 'input>, symbol: Option<&str>) -> Res<MaterialId> {
        let bindings: Vec<Node<'a, 'input>> = children(inst, "bind_material")
            .flat_map(|b| children(b, "technique_common"))
            .flat_map(|t| children(t, "instance_material"))
            .collect();
        let chosen = match symbol {
            Some(sym) => bindings.iter().find(|b| b.attribute("symbol") == Some(sym)).copied(),
            None => None,
        }
        .or_else(|| (bindings.len() == 1 && symbol.is_none()).then(|| bindings[0]));
        let Some(binding) = chosen else {
            if let Some(sym) = symbol.filter(|_| !bindings.is_empty()) {
                self.warn(
                    &format!("unbound-{sym}"),
                    inst,
                    format!("material symbol '{sym}' is not bound; diffuse 0.5 is used"),
                );
            }
            return Ok(self.default_material());
        };
        let material = self.attr_url(binding, "target")?;
        self.material(material)
    }

    fn material(&mut self, material: Node<'a, 'input>) -> Res<MaterialId> {
        if let Some(&id) = self.materials.get(&material.id()) {
            return Ok(id);
        }
        if material.tag_name().name() != "material" {
            return Err(self.err(material, "a material binding does not point to a <material>"));
        }
        let name = material.attribute("name").or(material.attribute("id")).unwrap_or("material").to_string();
        let kind = match child(material, "instance_effect") {
            Some(ie) => {
                let effect = self.attr_url(ie, "url")?;
                self.effect(effect)?
            }
            None => {
                self.warn("no-effect", material, "a <material> has no <instance_effect>; diffuse 0.5 is used");
                MaterialKind::Diffuse { reflectance: Vec3::splat(0.5) }
            }
        };
        self.scene.materials.push(Material::new(name, kind));
        let id = (self.scene.materials.len() - 1) as MaterialId;
        self.materials.insert(material.id(), id);
        Ok(id)
    }

    fn effect(&mut self, effect: Node<'a, 'input>) -> Res<MaterialKind> {
        if effect.tag_name().name() != "effect" {
            return Err(self.err(effect, "<instance_effect> does not point to an <effect>"));
        }
        if let Some(cgl) = cgl_technique(effect)
            && let Some(last) = cgl.children().rfind(Node::is_element)
        {
            let kind = match last.tag_name().name() {
                "emission" => {
                    let radiance = self.color_of(last, "radiance", Vec3::ONE)?;
                    if radiance.min_element() < 0.0 {
                        let at = child(last, "radiance").unwrap_or(last);
                        let msg = format!("emitted radiance {radiance} has a negative component; it must be >= 0");
                        return Err(self.err(at, msg));
                    }
                    MaterialKind::Emission { radiance }
                }
                "mirror" => MaterialKind::Mirror { reflectance: self.color_of(last, "reflectance", Vec3::ONE)? },
                "glass" => MaterialKind::Glass {
                    reflectance: self.color_of(last, "reflectance", Vec3::ONE)?,
                    transmittance: self.color_of(last, "transmittance", Vec3::ONE)?,
                    roughness: self.scalar_of(last, "roughness", 0.0)?,
                    ior: self.scalar_of(last, "ior", 1.5)?,
                },
                "refraction" => MaterialKind::Refraction {
                    transmittance: self.color_of(last, "transmittance", Vec3::ONE)?,
                    roughness: self.scalar_of(last, "roughness", 0.0)?,
                    ior: self.scalar_of(last, "ior", 1.5)?,
                },
                "microfacet" => MaterialKind::Microfacet {
                    alpha: self.scalar_of(last, "alpha", 0.5)?,
                    eta: self.color_of(last, "eta", Vec3::ONE)?,
                    k: self.color_of(last, "k", Vec3::ZERO)?,
                },
                other => {
                    let other = other.to_string();
                    self.warn(
                        &format!("bsdf-{other}"),
                        last,
                        format!("CGL material <{other}> is not supported; the diffuse colour is used"),
                    );
                    return self.common_diffuse(effect);
                }
            };
            if let MaterialKind::Glass { ior, .. } | MaterialKind::Refraction { ior, .. } = kind
                && !(ior > 0.0)
            {
                return Err(self.err(last, format!("index of refraction {ior} must be positive")));
            }
            return Ok(kind);
        }
        self.common_diffuse(effect)
    }

    /// The `profile_COMMON` diffuse colour as a Lambertian reflectance (0.5 if there is none).
    fn common_diffuse(&mut self, effect: Node<'a, 'input>) -> Res<MaterialKind> {
        let shader = child(effect, "profile_COMMON").and_then(|p| child(p, "technique")).and_then(|t| {
            t.children().find(|c| matches!(c.tag_name().name(), "phong" | "lambert" | "blinn" | "constant"))
        });
        let mut reflectance = Vec3::splat(0.5);
        if let Some(diffuse) = shader.and_then(|s| child(s, "diffuse")) {
            if let Some(color) = child(diffuse, "color") {
                let [r, g, b] = self.floats_n::<3>(color)?;
                reflectance = Vec3::new(r as f32, g as f32, b as f32);
            } else if child(diffuse, "texture").is_some() {
                self.warn("texture", diffuse, "diffuse textures are not supported yet; diffuse 0.5 is used");
            }
        }
        Ok(MaterialKind::Diffuse { reflectance })
    }

    fn instance_geometry(&mut self, inst: Node<'a, 'input>, world: &DMat4) -> Res<()> {
        let geom = self.attr_url(inst, "url")?;
        if geom.tag_name().name() != "geometry" {
            return Err(self.err(inst, "<instance_geometry> does not point to a <geometry>"));
        }
        let name = geom.attribute("name").or(geom.attribute("id")).unwrap_or("geometry").to_string();
        self.instances += 1;
        if let Some(mesh) = child(geom, "mesh") {
            return self.mesh(inst, mesh, &name, world);
        }
        if let Some(sphere) = cgl_technique(geom).and_then(|t| child(t, "sphere")) {
            let radius_el = child(sphere, "radius").ok_or_else(|| self.err(sphere, "missing <radius>"))?;
            let r = self.floats_n::<1>(radius_el)?[0];
            if !(r > 0.0) {
                return Err(self.err(radius_el, format!("sphere radius {r} must be positive")));
            }
            let scale = world.determinant().abs().cbrt();
            let material = self.bound_material(inst, None)?;
            self.scene.spheres.push(Sphere {
                center: world.transform_point3(DVec3::ZERO).as_vec3(),
                radius: (r * scale) as f32,
                material,
            });
            return Ok(());
        }
        self.warn(
            "geometry-kind",
            geom,
            format!("geometry '{name}' is neither a <mesh> nor a CGL sphere; it is ignored"),
        );
        Ok(())
    }

    /// Reads a `<source>` as `dims`-component elements.
    fn source(&self, src: Node<'a, 'input>, dims: usize) -> Res<Source> {
        if src.tag_name().name() != "source" {
            return Err(self.err(src, "expected a <source>"));
        }
        let array = child(src, "float_array").ok_or_else(|| self.err(src, "the source has no <float_array>"))?;
        let values = self.floats(array)?;
        if let Some(count) = array.attribute("count") {
            let count = self.unsigned(array, count, "count")?;
            if values.len() < count {
                return Err(
                    self.err(array, format!("count is {count} but the array holds only {} numbers", values.len()))
                );
            }
        }
        let Some(acc) = child(src, "technique_common").and_then(|t| child(t, "accessor")) else {
            // No accessor: tightly packed.
            let count = values.len() / dims;
            return Ok(Source { values, offset: 0, stride: dims, count });
        };
        let num = |name: &str, default: usize| -> Res<usize> {
            acc.attribute(name).map_or(Ok(default), |v| self.unsigned(acc, v, name))
        };
        let stride = num("stride", 1)?;
        let offset = num("offset", 0)?;
        let count = num("count", 0)?;
        if stride < dims {
            return Err(self.err(acc, format!("stride {stride} is too small for {dims}-component data")));
        }
        let needed = count.checked_mul(stride).and_then(|n| n.checked_add(offset));
        if count > 0 && needed.is_none_or(|n| n > values.len()) {
            return Err(self.err(
                acc,
                format!(
                    "count {count} × stride {stride} (+ offset {offset}) exceeds the {} numbers of the array",
                    values.len()
                ),
            ));
        }
        Ok(Source { values, offset, stride, count })
    }

    fn mesh(&mut self, inst: Node<'a, 'input>, mesh: Node<'a, 'input>, name: &str, world: &DMat4) -> Res<()> {
        let normal_matrix = world.inverse().transpose();
        let mut sources: HashMap<roxmltree::NodeId, std::rc::Rc<Source>> = HashMap::new();
        let mut get_source = |this: &Self, input: Node<'a, 'input>, dims: usize| -> Res<std::rc::Rc<Source>> {
            let src = this.attr_url(input, "source")?;
            if let Some(s) = sources.get(&src.id()) {
                return Ok(s.clone());
            }
            let s = std::rc::Rc::new(this.source(src, dims)?);
            sources.insert(src.id(), s.clone());
            Ok(s)
        };
        let geometry_order = mesh.parent().and_then(|g| self.geometry_index.get(&g.id()).copied()).unwrap_or(0);
        for (list_order, prim) in mesh.children().filter(Node::is_element).enumerate() {
            let kind = prim.tag_name().name();
            match kind {
                "polylist" | "triangles" | "polygons" => {}
                "source" | "vertices" | "extra" => continue,
                other => {
                    let other = other.to_string();
                    self.warn(&other, prim, format!("<{other}> primitives are not supported and are ignored"));
                    continue;
                }
            }
            // Inputs: (semantic, source, offset).
            let mut inputs: Vec<(Semantic, std::rc::Rc<Source>, usize)> = Vec::new();
            let mut stride = 0usize;
            for input in children(prim, "input") {
                let offset = match input.attribute("offset") {
                    Some(o) => self.unsigned(input, o, "offset")?,
                    None => 0,
                };
                if offset > 64 {
                    return Err(self.err(input, format!("offset {offset} is absurd")));
                }
                stride = stride.max(offset + 1);
                match input.attribute("semantic").unwrap_or("") {
                    "VERTEX" => {
                        let vertices = self.attr_url(input, "source")?;
                        if vertices.tag_name().name() != "vertices" {
                            return Err(self.err(input, "the VERTEX input does not point to a <vertices>"));
                        }
                        for vi in children(vertices, "input") {
                            match vi.attribute("semantic").unwrap_or("") {
                                "POSITION" => inputs.push((Semantic::Vertex, get_source(self, vi, 3)?, offset)),
                                "NORMAL" => inputs.push((Semantic::Normal, get_source(self, vi, 3)?, offset)),
                                "TEXCOORD" => inputs.push((Semantic::TexCoord, get_source(self, vi, 2)?, offset)),
                                _ => {}
                            }
                        }
                    }
                    "NORMAL" if !inputs.iter().any(|i| i.0 == Semantic::Normal) => {
                        inputs.push((Semantic::Normal, get_source(self, input, 3)?, offset));
                    }
                    "TEXCOORD" if !inputs.iter().any(|i| i.0 == Semantic::TexCoord) => {
                        inputs.push((Semantic::TexCoord, get_source(self, input, 2)?, offset));
                    }
                    _ => {}
                }
            }
            let Some(pos_input) = inputs.iter().position(|i| i.0 == Semantic::Vertex) else {
                return Err(self.err(prim, "the primitive list has no VERTEX input with a POSITION source"));
            };

            // Polygon sizes and the index lists they are read from.
            let mut polys: Vec<(Node<'a, 'input>, Vec<usize>, Vec<usize>)> = Vec::new(); // (<p>, sizes, indices)
            let declared: Option<usize> =
                prim.attribute("count").map(|c| self.unsigned(prim, c, "count")).transpose()?;
            let parse_p = |this: &Self, p: Node<'a, 'input>| -> Res<Vec<usize>> {
                p.text().unwrap_or("").split_ascii_whitespace().map(|t| this.unsigned(p, t, "index")).collect()
            };
            match kind {
                "polylist" => {
                    let p = child(prim, "p").ok_or_else(|| self.err(prim, "missing <p>"))?;
                    let idx = parse_p(self, p)?;
                    let sizes = match child(prim, "vcount") {
                        Some(vc) => vc
                            .text()
                            .unwrap_or("")
                            .split_ascii_whitespace()
                            .map(|t| self.unsigned(vc, t, "vertex count"))
                            .collect::<Res<Vec<_>>>()?,
                        None => return Err(self.err(prim, "missing <vcount>")),
                    };
                    if let Some(c) = declared
                        && c != sizes.len()
                    {
                        return Err(self.err(prim, format!("count is {c} but <vcount> lists {} polygons", sizes.len())));
                    }
                    let total =
                        sizes.iter().try_fold(0usize, |a, &s| a.checked_add(s)).and_then(|n| n.checked_mul(stride));
                    if total != Some(idx.len()) {
                        return Err(self.err(
                            p,
                            format!(
                                "<vcount> needs {} indices ({} inputs per vertex) but <p> holds {}",
                                total.map_or("too many".to_string(), |t| t.to_string()),
                                stride,
                                idx.len()
                            ),
                        ));
                    }
                    polys.push((p, sizes, idx));
                }
                "triangles" => {
                    let p = child(prim, "p").ok_or_else(|| self.err(prim, "missing <p>"))?;
                    let idx = parse_p(self, p)?;
                    if idx.len() % (3 * stride) != 0 {
                        return Err(
                            self.err(p, format!("<p> holds {} indices, not a multiple of 3 × {stride}", idx.len()))
                        );
                    }
                    let n = idx.len() / (3 * stride);
                    if let Some(c) = declared
                        && c != n
                    {
                        return Err(self.err(prim, format!("count is {c} but <p> holds {n} triangles")));
                    }
                    polys.push((p, vec![3; n], idx));
                }
                _ => {
                    // <polygons>: one <p> per polygon; <ph> holds an outer <p> and holes.
                    let mut n = 0usize;
                    for c in prim.children().filter(Node::is_element) {
                        let p = match c.tag_name().name() {
                            "p" => c,
                            "ph" => {
                                self.warn(
                                    "ph",
                                    c,
                                    "holes in <polygons> (<ph>) are not supported; the outer polygon is used",
                                );
                                match child(c, "p") {
                                    Some(p) => p,
                                    None => continue,
                                }
                            }
                            _ => continue,
                        };
                        let idx = parse_p(self, p)?;
                        if idx.len() % stride != 0 {
                            return Err(
                                self.err(p, format!("<p> holds {} indices, not a multiple of {stride}", idx.len()))
                            );
                        }
                        n += 1;
                        polys.push((p, vec![idx.len() / stride], idx));
                    }
                    if let Some(c) = declared
                        && c != n
                    {
                        return Err(self.err(prim, format!("count is {c} but there are {n} polygons")));
                    }
                }
            }

            // Validate every index against its source before using any.
            for (p, _, idx) in &polys {
                for (s, src, off) in &inputs {
                    for (k, &i) in idx.iter().skip(*off).step_by(stride).enumerate() {
                        if i >= src.count {
                            let what = match s {
                                Semantic::Vertex => "VERTEX",
                                Semantic::Normal => "NORMAL",
                                Semantic::TexCoord => "TEXCOORD",
                            };
                            return Err(self.err(
                                *p,
                                format!(
                                    "{what} index {i} (vertex {}) is out of range: the source has {} elements",
                                    k + 1,
                                    src.count
                                ),
                            ));
                        }
                    }
                }
            }

            let material = self.bound_material(inst, prim.attribute("material"))?;
            let positions = inputs[pos_input].1.clone();
            let pos_off = inputs[pos_input].2;
            let normal_in = inputs.iter().find(|i| i.0 == Semantic::Normal).cloned();
            let uv_in = inputs.iter().find(|i| i.0 == Semantic::TexCoord).cloned();

            let mut out = Mesh {
                name: name.to_string(),
                material,
                source_order: [geometry_order, self.instances, list_order as u32],
                ..Default::default()
            };
            let mut remap = vec![u32::MAX; positions.count];
            let mut file_normals = normal_in.as_ref().map(|_| Vec::new());
            let mut uvs = uv_in.as_ref().map(|_| Vec::new());
            let mut skipped = 0usize;
            for (_, sizes, idx) in &polys {
                let mut base = 0usize;
                for &n in sizes {
                    let corner = |j: usize, off: usize| idx[(base + j) * stride + off];
                    if n < 3 {
                        skipped += 1;
                        base += n;
                        continue;
                    }
                    for j in 1..n - 1 {
                        let tri = [0, j, j + 1];
                        let mut t = [0u32; 3];
                        for (slot, &c) in t.iter_mut().zip(&tri) {
                            let pi = corner(c, pos_off);
                            if remap[pi] == u32::MAX {
                                remap[pi] = out.positions.len() as u32;
                                let [x, y, z] = positions.get::<3>(pi);
                                out.positions.push(world.transform_point3(DVec3::new(x, y, z)).as_vec3());
                            }
                            *slot = remap[pi];
                        }
                        out.indices.push(t);
                        if let (Some(fnv), Some((_, src, off))) = (file_normals.as_mut(), normal_in.as_ref()) {
                            fnv.push(tri.map(|c| {
                                let [x, y, z] = src.get::<3>(corner(c, *off));
                                let n4 = normal_matrix * DVec4::new(x, y, z, 0.0);
                                n4.truncate().normalize_or_zero().as_vec3()
                            }));
                        }
                        if let (Some(uvv), Some((_, src, off))) = (uvs.as_mut(), uv_in.as_ref()) {
                            uvv.push(tri.map(|c| {
                                let [u, v] = src.get::<2>(corner(c, *off));
                                Vec2::new(u as f32, v as f32)
                            }));
                        }
                    }
                    base += n;
                }
            }
            if skipped > 0 {
                self.warn(
                    "small-polygon",
                    prim,
                    format!("{skipped} polygon(s) with fewer than 3 vertices are skipped"),
                );
            }
            out.file_normals = file_normals;
            out.uvs = uvs;
            out.compute_vertex_normals();
            if !out.indices.is_empty() {
                self.scene.meshes.push(out);
            }
        }
        Ok(())
    }
}
