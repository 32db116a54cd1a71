//! The scene model.
use pathtracer_math::{Bounds3, DMat4, DVec3, Vec2, Vec3};

/// Index of a material in [`Scene::materials`].
pub type MaterialId = u32;

/// A loaded scene, in world space (Y up).
#[derive(Clone, Debug, Default)]
pub struct Scene {
    /// Triangle meshes, one per instanced primitive list.
    pub meshes: Vec<Mesh>,
    /// Analytic spheres.
    pub spheres: Vec<Sphere>,
    /// Materials, referenced by [`MaterialId`].
    pub materials: Vec<Material>,
    /// Lights (not including emissive geometry, which is found through its material).
    pub lights: Vec<Light>,
    /// The camera the file defines, if any.
    pub camera: Option<CameraDesc>,
    /// An environment map lighting the scene from infinitely far away (`-e`).
    pub environment: Option<crate::envmap::EnvironmentMap>,
    /// Non-fatal problems met while loading (unsupported elements, ignored data), each once.
    pub warnings: Vec<String>,
    /// Render settings the file suggests (the native `.toml` format's `[render]` table). The
    /// CLI's flags override each of them; `None` (and each `None` field) means "no opinion".
    pub render_settings: Option<RenderHints>,
    /// How a renderer places the camera for this scene.
    pub camera_rule: CameraRule,
    /// The files the loader read, the scene file first (meshes, materials, buffers and textures
    /// after it): what a render's content hash covers, and what a remote worker needs.
    pub files: Vec<std::path::PathBuf>,
    /// The up axis the file declared (COLLADA's `<up_axis>`; Y for every other format). The
    /// geometry is already turned Y up; this says what the file's own frame was.
    pub up_axis: UpAxis,
}

/// How the camera of a scene is placed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum CameraRule {
    /// As the file places it ([`CameraDesc`] position and orientation), or framing the scene's
    /// bounds when it has no camera.
    #[default]
    AsPlaced,
    /// CS184's rule for its COLLADA files: the file's camera gives only the view direction and
    /// field of view, and the eye is put 1.5 bounding-box diagonals from the box's centre.
    Cs184Framing,
}

/// The up axis a file declares.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum UpAxis {
    /// `X_UP`.
    X,
    /// `Y_UP` (the default, and this crate's world frame).
    #[default]
    Y,
    /// `Z_UP` (CS184's files).
    Z,
}

/// Render settings a scene file may suggest. Every field is optional; command-line flags win.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RenderHints {
    /// Samples per pixel.
    pub spp: Option<u32>,
    /// Maximum path depth (bounces).
    pub max_depth: Option<u32>,
    /// Light samples per area light at each hit.
    pub light_samples: Option<u32>,
    /// Image size in pixels, `[width, height]`.
    pub resolution: Option<[u32; 2]>,
    /// Seed of the random number generator.
    pub seed: Option<u64>,
}

impl Scene {
    /// Total number of triangles.
    #[must_use]
    pub fn triangle_count(&self) -> usize {
        self.meshes.iter().map(|m| m.indices.len()).sum()
    }

    /// The bounding box of the geometry (meshes and spheres; lights do not count).
    #[must_use]
    pub fn bounds(&self) -> Bounds3 {
        let mut b = Bounds3::EMPTY;
        for m in &self.meshes {
            for t in &m.indices {
                for &i in t {
                    b.grow(m.positions[i as usize]);
                }
            }
        }
        for s in &self.spheres {
            b.grow(s.center - Vec3::splat(s.radius));
            b.grow(s.center + Vec3::splat(s.radius));
        }
        b
    }

    /// Whether anything lights the scene: a light, an emissive material that is used, or an
    /// environment map.
    #[must_use]
    pub fn is_lit(&self) -> bool {
        let used = |id: MaterialId| self.materials.get(id as usize).is_some_and(|m| m.emission().is_some());
        !self.lights.is_empty()
            || self.environment.is_some()
            || self.meshes.iter().any(|m| used(m.material))
            || self.spheres.iter().any(|s| used(s.material))
    }

    /// If the scene has no triangle of non-zero area and no sphere (an empty file, or one whose
    /// faces are all degenerate), says so in [`Scene::warnings`]: it would render only the lights and the
    /// environment. Returns whether it warned.
    pub fn warn_if_empty(&mut self, file: &std::path::Path) -> bool {
        let area = |m: &Mesh, t: &[u32; 3]| {
            let [a, b, c] = t.map(|i| m.positions.get(i as usize).copied().unwrap_or(Vec3::ZERO));
            (b - a).cross(c - a).length_squared() > 0.0
        };
        let has_area = self.meshes.iter().any(|m| m.indices.iter().any(|t| area(m, t)));
        if has_area || self.spheres.iter().any(|s| s.radius > 0.0) {
            return false;
        }
        self.warnings.push(format!(
            "{}: the scene is empty (no triangles or spheres); only lights and the environment will show",
            file.display()
        ));
        true
    }

    /// If nothing lights the scene ([`Scene::is_lit`]), adds [`Light::Ambient`] of radiance 1
    /// (a white furnace "sky") and says so in [`Scene::warnings`]. `file` names the file in
    /// the warning. Returns whether a light was added.
    pub fn add_default_light_if_unlit(&mut self, file: &std::path::Path) -> bool {
        if self.is_lit() {
            return false;
        }
        self.lights.push(Light::Ambient { radiance: Vec3::ONE });
        self.warnings.push(format!(
            "{}: the scene has no light, emitter or environment: a uniform ambient light of radiance 1 is added",
            file.display()
        ));
        true
    }
}

/// The conductor of normal-incidence reflectance `f0` (per channel, clamped to 0..0.999):
/// eta = 1, k = 2√F0 / √(1 − F0), whose normal-incidence Fresnel reflectance is F0. The OBJ,
/// glTF and native loaders all turn a colour into a metal with it.
#[must_use]
pub fn conductor_from_f0(f0: Vec3) -> (Vec3, Vec3) {
    let f0 = f0.clamp(Vec3::ZERO, Vec3::splat(0.999));
    let k = f0.to_array().map(|f| 2.0 * f.sqrt() / (1.0 - f).sqrt());
    (Vec3::ONE, Vec3::from_array(k))
}

/// A triangle mesh in world space with one material.
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    /// Name of the geometry it came from.
    pub name: String,
    /// Vertex positions.
    pub positions: Vec<Vec3>,
    /// Triangles as indices into `positions`; the winding is the file's.
    pub indices: Vec<[u32; 3]>,
    /// Per-vertex shading normals, recomputed as CS184 does: the normalised sum of the
    /// (area-weighted) face normals `(p1 − p0) × (p2 − p0)` of the triangles around the vertex.
    /// A vertex with no non-degenerate triangle gets the zero vector (callers fall back to the
    /// face normal).
    pub normals: Vec<Vec3>,
    /// The normals stored in the file, per triangle corner, in world space (if the file had any).
    pub file_normals: Option<Vec<[Vec3; 3]>>,
    /// Texture coordinates per triangle corner (if the file had any), in the OpenGL/OBJ
    /// convention: v = 0 is the *bottom* row of a texture image, v = 1 the top
    /// ([`crate::Texture::sample`]). Loaders of formats whose v points down (glTF) store 1 − v.
    pub uvs: Option<Vec<[Vec2; 3]>>,
    /// The material.
    pub material: MaterialId,
    /// Where the mesh came from, for the canonical triangle order of `shared/formats/rays.md`:
    /// (document index of its `<geometry>`, document index of the instancing node, index of the
    /// primitive list within the geometry). Sorting meshes by it gives that order.
    pub source_order: [u32; 3],
}

impl Mesh {
    /// Recomputes [`Mesh::normals`] from the triangles (area-weighted vertex normals).
    pub fn compute_vertex_normals(&mut self) {
        let mut n = vec![Vec3::ZERO; self.positions.len()];
        for t in &self.indices {
            let [a, b, c] = t.map(|i| self.positions[i as usize]);
            let face = (b - a).cross(c - a);
            for &i in t {
                n[i as usize] += face;
            }
        }
        self.normals = n.into_iter().map(Vec3::normalize_or_zero).collect();
    }
}

/// An analytic sphere.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sphere {
    /// Centre, world space.
    pub center: Vec3,
    /// Radius, world units.
    pub radius: f32,
    /// The material.
    pub material: MaterialId,
}

/// A material: the CS184 (CGL) set plus the phong/lambert diffuse colour.
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    /// The `<material>`'s name (or `"default"`).
    pub name: String,
    /// What the material is.
    pub kind: MaterialKind,
    /// Radiance emitted on top of the scattering of `kind` (zero for every CS184 material:
    /// CGL `emission` materials are pure emitters, [`MaterialKind::Emission`]). Formats such as
    /// OBJ (`Ke`) and glTF (`emissiveFactor`) give surfaces that both reflect and emit.
    pub emission: Vec3,
    /// A base-colour texture (glTF `baseColorTexture`, OBJ `map_Kd`, native `texture`): the
    /// renderer multiplies the diffuse reflectance of `kind` by [`Texture::sample`](crate::Texture::sample) at the hit's
    /// uv ([`Mesh::uvs`]); surfaces without uvs sample uv (0, 0). Shared, as textures are big.
    pub base_color_texture: Option<std::sync::Arc<crate::texture::Texture>>,
}

/// The kinds of material CS184's scenes describe.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MaterialKind {
    /// Lambertian diffuse reflection.
    Diffuse {
        /// Reflectance (albedo) per channel.
        reflectance: Vec3,
    },
    /// An emitter of uniform radiance (on the side the normal points to, and the other).
    Emission {
        /// Emitted radiance.
        radiance: Vec3,
    },
    /// Perfect specular reflection.
    Mirror {
        /// Reflectance per channel.
        reflectance: Vec3,
    },
    /// Specular transmission only (CS184's `refraction`: never reflects).
    Refraction {
        /// Transmittance tint.
        transmittance: Vec3,
        /// Roughness as written in the file (CS184 ignores it).
        roughness: f32,
        /// Index of refraction of the inside.
        ior: f32,
    },
    /// A dielectric that reflects and refracts (Fresnel).
    Glass {
        /// Reflectance tint.
        reflectance: Vec3,
        /// Transmittance tint.
        transmittance: Vec3,
        /// Roughness (0 = smooth).
        roughness: f32,
        /// Index of refraction of the inside.
        ior: f32,
    },
    /// A microfacet conductor.
    Microfacet {
        /// Roughness α of the distribution.
        alpha: f32,
        /// Real part of the complex index of refraction, per channel.
        eta: Vec3,
        /// Imaginary part (absorption), per channel.
        k: Vec3,
    },
}

impl Material {
    /// CS184's default: diffuse 0.5 (used for geometry with no material bound).
    #[must_use]
    pub fn default_diffuse() -> Self {
        Self::new("default", MaterialKind::Diffuse { reflectance: Vec3::splat(0.5) })
    }

    /// A material that does not emit (unless `kind` is [`MaterialKind::Emission`]).
    #[must_use]
    pub fn new(name: impl Into<String>, kind: MaterialKind) -> Self {
        Self { name: name.into(), kind, emission: Vec3::ZERO, base_color_texture: None }
    }

    /// The radiance the material emits, if it is an emitter.
    #[must_use]
    pub fn emission(&self) -> Option<Vec3> {
        match self.kind {
            MaterialKind::Emission { radiance } => Some(radiance + self.emission),
            _ => (self.emission != Vec3::ZERO).then_some(self.emission),
        }
    }
}

/// Distance attenuation of a point or spot light as COLLADA writes it:
/// `1 / (constant + linear·d + quadratic·d²)`. CS184 reads it but applies none of it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Attenuation {
    /// Constant term.
    pub constant: f32,
    /// Linear term.
    pub linear: f32,
    /// Quadratic term.
    pub quadratic: f32,
}

impl Default for Attenuation {
    fn default() -> Self {
        Self { constant: 1.0, linear: 0.0, quadratic: 0.0 }
    }
}

/// A light source.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Light {
    /// A one-sided emitting parallelogram (CGL `area`), reflecting nothing.
    Area {
        /// Centre of the rectangle.
        position: Vec3,
        /// Unit normal of the emitting side.
        normal: Vec3,
        /// First full edge vector (the node's local −x axis).
        dim_x: Vec3,
        /// Second full edge vector (the node's local +y axis).
        dim_y: Vec3,
        /// Emitted radiance.
        radiance: Vec3,
    },
    /// An isotropic point light.
    Point {
        /// Position.
        position: Vec3,
        /// Radiant intensity.
        intensity: Vec3,
        /// The file's attenuation coefficients.
        attenuation: Attenuation,
    },
    /// A spot light (cone around `direction`).
    Spot {
        /// Position.
        position: Vec3,
        /// Unit axis of the cone, the way the light travels.
        direction: Vec3,
        /// Radiant intensity on the axis.
        intensity: Vec3,
        /// Full cone angle in degrees (COLLADA `falloff_angle`).
        falloff_angle: f32,
        /// Falloff exponent (COLLADA `falloff_exponent`).
        falloff_exponent: f32,
        /// The file's attenuation coefficients.
        attenuation: Attenuation,
    },
    /// Light arriving from one direction (the sun).
    Directional {
        /// Unit direction the light travels.
        direction: Vec3,
        /// Radiance (irradiance on a surface facing the light).
        radiance: Vec3,
    },
    /// Uniform light from every direction (an infinite constant environment).
    Ambient {
        /// Radiance.
        radiance: Vec3,
    },
}

impl Light {
    /// A short name of the light's kind.
    #[must_use]
    pub fn kind_name(&self) -> &'static str {
        match self {
            Self::Area { .. } => "area",
            Self::Point { .. } => "point",
            Self::Spot { .. } => "spot",
            Self::Directional { .. } => "directional",
            Self::Ambient { .. } => "ambient",
        }
    }
}

/// A perspective camera as the file gives it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraDesc {
    /// Horizontal field of view, degrees (COLLADA `xfov`, or derived from `yfov`·aspect).
    pub hfov: f64,
    /// Vertical field of view, degrees (`yfov`, or 2·atan(tan(xfov/2)/aspect_ratio)).
    pub vfov: f64,
    /// Near clip distance.
    pub znear: f64,
    /// Far clip distance.
    pub zfar: f64,
    /// The camera node's world transform (Y up, camera looks down its local −z).
    pub camera_to_world: DMat4,
}

impl CameraDesc {
    /// A camera at `eye` looking at `target`, `up` giving the image's up direction; `vfov` in
    /// degrees and `aspect` = width / height give `hfov`. `None` when `eye == target` or `up` is
    /// parallel to the view direction.
    #[must_use]
    pub fn look_at(eye: DVec3, target: DVec3, up: DVec3, vfov: f64, aspect: f64) -> Option<Self> {
        let back = (eye - target).normalize_or_zero(); // the camera looks down its local −z
        let right = up.cross(back).normalize_or_zero();
        if back == DVec3::ZERO || right == DVec3::ZERO || !(vfov > 0.0 && vfov < 180.0) || !(aspect > 0.0) {
            return None;
        }
        let true_up = back.cross(right);
        let camera_to_world =
            DMat4::from_cols(right.extend(0.0), true_up.extend(0.0), back.extend(0.0), eye.extend(1.0));
        let hfov = 2.0 * ((vfov.to_radians() / 2.0).tan() * aspect).atan().to_degrees();
        Some(Self { hfov, vfov, znear: 0.01, zfar: 1e6, camera_to_world })
    }

    /// CS184's placement of its canonical camera: looking at the centre of `bounds` from the
    /// direction `dir_to_camera` (from the target towards the eye; +Z if zero), at a distance of
    /// 1.5 × the box's diagonal, Y up. This is the default camera for a file without one. An
    /// empty box frames the unit cube around the origin.
    #[must_use]
    pub fn framing(bounds: &Bounds3, dir_to_camera: DVec3, vfov: f64, aspect: f64) -> Self {
        let (centre, diag) = if bounds.is_empty() {
            (DVec3::ZERO, 3f64.sqrt())
        } else {
            (bounds.centroid().as_dvec3(), f64::from(bounds.extent().length()).max(1e-6))
        };
        let dir = dir_to_camera.normalize_or(DVec3::Z);
        let eye = centre + dir * (1.5 * diag);
        let up = if dir.cross(DVec3::Y).length_squared() < 1e-12 { DVec3::NEG_Z } else { DVec3::Y };
        Self::look_at(eye, centre, up, vfov, aspect)
            .or_else(|| Self::look_at(centre + DVec3::Z * 1.5 * diag, centre, DVec3::Y, 40.0, 4.0 / 3.0))
            .or_else(|| Self::look_at(DVec3::new(0.0, 0.0, 5.0), DVec3::ZERO, DVec3::Y, 40.0, 4.0 / 3.0))
            .expect("constant arguments")
    }
}
