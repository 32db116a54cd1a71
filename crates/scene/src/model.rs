//! The scene model.
use pathtracer_math::{Bounds3, DMat4, Vec2, Vec3};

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
    /// Texture coordinates per triangle corner (if the file had any).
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
        Self { name: name.into(), kind, emission: Vec3::ZERO }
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
