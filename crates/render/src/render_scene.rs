//! The scene as the integrators see it: geometry in a BVH, lights ready to sample.
use crate::geometry::{Emitter, SceneGeometry};
use crate::light::{EnvSampling, EnvironmentLight, Light, LightDistribution};
use pathtracer_accel::BuildOptions;
use pathtracer_math::{Bounds3, Vec3};
use pathtracer_scene::{Light as SceneLight, Material, MaterialKind, Mesh, Scene};

/// A [`Scene`] prepared for rendering.
///
/// The CGL area lights become one-sided emitting rectangles that rays can hit (two triangles
/// each, reflecting nothing); every triangle and sphere with an `emission` material becomes a
/// light of its own. Lights are chosen for sampling in proportion to their power.
pub struct RenderScene {
    /// The scene model, with the area lights' panels appended to its meshes.
    pub scene: Scene,
    /// Every primitive in one BVH.
    pub geometry: SceneGeometry,
    /// Every light (scene lights and emissive primitives).
    pub lights: Vec<Light>,
    /// Light choice by power.
    pub light_distribution: LightDistribution,
    /// Indices of the lights at infinity (seen by rays that escape).
    pub infinite_lights: Vec<usize>,
    camera_bounds: Bounds3,
}

impl RenderScene {
    /// Prepares `scene` with a BVH built as `opts` says; an environment map is importance
    /// sampled.
    #[must_use]
    pub fn new(scene: Scene, opts: &BuildOptions) -> Self {
        Self::with_env_sampling(scene, opts, EnvSampling::Importance)
    }

    /// Prepares `scene`, sampling its environment map (if any) as `env_sampling` says.
    #[must_use]
    pub fn with_env_sampling(mut scene: Scene, opts: &BuildOptions, env_sampling: EnvSampling) -> Self {
        let camera_bounds = scene.bounds();
        let radius = if camera_bounds.is_empty() { 1.0 } else { 0.5 * camera_bounds.extent().length() };
        let mut lights = Vec::new();
        let mut mesh_emitters: Vec<Emitter> = vec![Emitter::None; scene.meshes.len()];
        let mut sphere_emitters: Vec<Option<u32>> = vec![None; scene.spheres.len()];

        // Emissive geometry.
        for (mi, m) in scene.meshes.iter().enumerate() {
            if let Some(radiance) = scene.materials[m.material as usize].emission() {
                mesh_emitters[mi] = Emitter::PerTriangle(lights.len() as u32);
                lights.extend(m.indices.iter().map(|t| Light::triangle(t.map(|i| m.positions[i as usize]), radiance)));
            }
        }
        for (si, s) in scene.spheres.iter().enumerate() {
            if let Some(radiance) = scene.materials[s.material as usize].emission() {
                sphere_emitters[si] = Some(lights.len() as u32);
                lights.push(Light::Sphere { center: s.center, radius: s.radius, radiance });
            }
        }

        // The file's lights.
        let scene_lights = scene.lights.clone();
        for l in &scene_lights {
            let light = match *l {
                SceneLight::Area { position, normal, dim_x, dim_y, radiance } => {
                    let corner = position - 0.5 * dim_x - 0.5 * dim_y;
                    let index = lights.len() as u32;
                    // The panel: two triangles, wound so that their normal is the emitting side.
                    let (a, b, c, d) = (corner, corner + dim_x, corner + dim_x + dim_y, corner + dim_y);
                    let (b, d) = if (b - a).cross(d - a).dot(normal) >= 0.0 { (b, d) } else { (d, b) };
                    scene.materials.push(Material::new("area light panel", MaterialKind::Emission { radiance }));
                    let mut panel = Mesh {
                        name: "area light".into(),
                        positions: vec![a, b, c, d],
                        indices: vec![[0, 1, 2], [0, 2, 3]],
                        material: (scene.materials.len() - 1) as u32,
                        source_order: [u32::MAX; 3],
                        ..Default::default()
                    };
                    panel.compute_vertex_normals();
                    scene.meshes.push(panel);
                    mesh_emitters.push(Emitter::Whole(index));
                    Light::rect(corner, dim_x, dim_y, normal, radiance)
                }
                SceneLight::Point { position, intensity, .. } => Light::Point { p: position, intensity },
                SceneLight::Spot { position, direction, intensity, falloff_angle, falloff_exponent, .. } => {
                    Light::Spot {
                        p: position,
                        axis: direction,
                        intensity,
                        cos_cutoff: (0.5 * falloff_angle.clamp(0.0, 360.0)).to_radians().cos(),
                        exponent: falloff_exponent.max(0.0),
                    }
                }
                SceneLight::Directional { direction, radiance } => {
                    Light::Directional { dir: direction, irradiance: radiance, scene_radius: radius }
                }
                SceneLight::Ambient { radiance } => Light::Ambient { radiance, scene_radius: radius },
            };
            lights.push(light);
        }
        if let Some(map) = scene.environment.take() {
            lights.push(Light::Environment(std::sync::Arc::new(EnvironmentLight::new(map, env_sampling, radius))));
        }
        let infinite_lights = lights.iter().enumerate().filter(|(_, l)| l.is_infinite()).map(|(i, _)| i).collect();
        let light_distribution = LightDistribution::new(&lights);
        let geometry = SceneGeometry::new(&scene, opts, mesh_emitters, sphere_emitters);
        Self { scene, geometry, lights, light_distribution, infinite_lights, camera_bounds }
    }

    /// The bounds CS184's camera placement uses: the file's meshes and spheres, without the
    /// light panels.
    #[must_use]
    pub fn camera_bounds(&self) -> Bounds3 {
        self.camera_bounds
    }

    /// Radiance arriving along an escaped ray's direction `d`, from every infinite light.
    #[must_use]
    pub fn le_escaped(&self, d: Vec3) -> Vec3 {
        self.infinite_lights.iter().map(|&i| self.lights[i].le_escaped(d)).sum()
    }
}
