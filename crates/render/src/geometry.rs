//! The scene's geometry as the renderer traces it: one BVH over every triangle and sphere,
//! and the surface description at a hit.
use pathtracer_accel::{BuildOptions, Bvh, Shape, TraversalCounters};
use pathtracer_math::{Ray, Vec2, Vec3};
use pathtracer_scene::{MaterialId, Scene};

/// The geometric description of a ray's hit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceInteraction {
    /// Hit point.
    pub p: Vec3,
    /// Ray parameter of the hit.
    pub t: f32,
    /// Unit geometric normal (from the triangle's winding, or outward for spheres).
    pub n: Vec3,
    /// Unit shading normal (interpolated vertex normal; the geometric one where there is none).
    pub ns: Vec3,
    /// Texture coordinates (zero where the mesh has none).
    pub uv: Vec2,
    /// The material.
    pub material: MaterialId,
    /// The primitive index (triangles first, in mesh order, then spheres).
    pub prim: u32,
    /// The light this primitive belongs to, if it emits.
    pub light: Option<u32>,
}

/// Which lights a mesh's triangles are.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Emitter {
    /// Not an emitter.
    None,
    /// Each triangle is its own light: light `base + triangle index`.
    PerTriangle(u32),
    /// The whole mesh is one light (an area light's panel).
    Whole(u32),
}

/// Rays traced and, when asked for, the traversal work they took.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RayCounters {
    /// Rays traced (camera, bounce and shadow rays).
    pub rays: u64,
    /// Whether to count BVH nodes and primitive tests (a little slower).
    pub count_traversal: bool,
    /// BVH nodes visited and primitives tested, when `count_traversal` is set.
    pub traversal: TraversalCounters,
}

impl RayCounters {
    /// Adds another thread's counts.
    pub fn merge(&mut self, o: &Self) {
        self.rays += o.rays;
        self.traversal.nodes += o.traversal.nodes;
        self.traversal.prims += o.traversal.prims;
    }
}

/// Every primitive of a [`Scene`] in one BVH.
pub struct SceneGeometry {
    bvh: Bvh,
    /// First primitive index of each mesh (non-decreasing; a hit's mesh is found by binary
    /// search, which stays in cache, rather than by a per-triangle table, one more cache
    /// miss in the chain of loads that build a hit record).
    mesh_start: Vec<u32>,
    mesh_emitters: Vec<Emitter>,
    sphere_emitters: Vec<Option<u32>>,
    n_tris: u32,
}

impl SceneGeometry {
    /// Builds the BVH of `scene`; `mesh_emitters` and `sphere_emitters` say which primitives
    /// are lights (empty slices: none).
    #[must_use]
    pub fn new(
        scene: &Scene,
        opts: &BuildOptions,
        mut mesh_emitters: Vec<Emitter>,
        mut sphere_emitters: Vec<Option<u32>>,
    ) -> Self {
        mesh_emitters.resize(scene.meshes.len(), Emitter::None);
        sphere_emitters.resize(scene.spheres.len(), None);
        let mut shapes = Vec::with_capacity(scene.triangle_count() + scene.spheres.len());
        let mut mesh_start = Vec::with_capacity(scene.meshes.len());
        for m in &scene.meshes {
            mesh_start.push(shapes.len() as u32);
            for t in &m.indices {
                shapes.push(Shape::Triangle(t.map(|i| m.positions[i as usize])));
            }
        }
        let n_tris = shapes.len() as u32;
        shapes.extend(scene.spheres.iter().map(|s| Shape::Sphere { center: s.center, radius: s.radius }));
        Self { bvh: Bvh::build(&shapes, opts), mesh_start, mesh_emitters, sphere_emitters, n_tris }
    }

    /// The BVH.
    #[must_use]
    pub fn bvh(&self) -> &Bvh {
        &self.bvh
    }

    /// The closest hit along `ray`, with its surface description.
    #[inline]
    #[must_use]
    pub fn intersect(&self, scene: &Scene, ray: &Ray, counters: &mut RayCounters) -> Option<SurfaceInteraction> {
        counters.rays += 1;
        let hit = if counters.count_traversal {
            self.bvh.intersect_counted(ray, &mut counters.traversal)
        } else {
            self.bvh.intersect(ray)
        }?;
        let p_ray = ray.at(hit.t);
        if hit.prim < self.n_tris {
            // The last mesh starting at or before the hit (empty meshes share their start
            // with the next one, and the last of them is the one that holds the triangle).
            let mi = self.mesh_start.partition_point(|&s| s <= hit.prim) - 1;
            let mesh = &scene.meshes[mi];
            let local = (hit.prim - self.mesh_start[mi]) as usize;
            let idx = mesh.indices[local];
            let [p0, p1, p2] = idx.map(|i| mesh.positions[i as usize]);
            let (u, v) = (hit.u, hit.v);
            let w = 1.0 - u - v;
            let n = (p1 - p0).cross(p2 - p0).normalize();
            let [n0, n1, n2] = idx.map(|i| mesh.normals[i as usize]);
            let ns = (w * n0 + u * n1 + v * n2).try_normalize().unwrap_or(n);
            let uv = mesh.uvs.as_ref().map_or(Vec2::ZERO, |uvs| {
                let [a, b, c] = uvs[local];
                w * a + u * b + v * c
            });
            let light = match self.mesh_emitters[mi] {
                Emitter::None => None,
                Emitter::PerTriangle(base) => Some(base + local as u32),
                Emitter::Whole(l) => Some(l),
            };
            Some(SurfaceInteraction {
                light,
                p: w * p0 + u * p1 + v * p2,
                t: hit.t,
                n,
                ns,
                uv,
                material: mesh.material,
                prim: hit.prim,
            })
        } else {
            let si = (hit.prim - self.n_tris) as usize;
            let s = &scene.spheres[si];
            let n = ((p_ray - s.center) / s.radius).normalize();
            // Re-project onto the surface to remove the error of o + t·d.
            let p = s.center + s.radius * n;
            let theta = n.y.clamp(-1.0, 1.0).acos();
            let phi = n.z.atan2(n.x).rem_euclid(std::f32::consts::TAU);
            let uv = Vec2::new(phi / std::f32::consts::TAU, theta / std::f32::consts::PI);
            Some(SurfaceInteraction {
                p,
                t: hit.t,
                n,
                ns: n,
                uv,
                material: s.material,
                prim: hit.prim,
                light: self.sphere_emitters[si],
            })
        }
    }

    /// Whether anything blocks `ray` in its interval.
    #[inline]
    #[must_use]
    pub fn occluded(&self, ray: &Ray, counters: &mut RayCounters) -> bool {
        counters.rays += 1;
        self.bvh.occluded(ray)
    }
}

/// Moves `p` off the surface with geometric normal `n` (oriented toward the side the new ray
/// leaves from), far enough that a ray from it cannot hit the surface it started on, by the
/// method of Wächter and Binder ("A Fast and Robust Method for Avoiding Self-Intersection",
/// Ray Tracing Gems, ch. 6): a few ulps in integer space, or a tiny fixed step near the origin.
#[must_use]
pub fn offset_ray_origin(p: Vec3, n: Vec3) -> Vec3 {
    const ORIGIN: f32 = 1.0 / 32.0;
    const FLOAT_SCALE: f32 = 1.0 / 65536.0;
    const INT_SCALE: f32 = 256.0;
    let off = |p: f32, n: f32| {
        let of_i = (INT_SCALE * n) as i32;
        let bits = p.to_bits() as i32;
        let moved = f32::from_bits((if p < 0.0 { bits - of_i } else { bits + of_i }) as u32);
        if p.abs() < ORIGIN { p + FLOAT_SCALE * n } else { moved }
    };
    Vec3::new(off(p.x, n.x), off(p.y, n.y), off(p.z, n.z))
}

impl SurfaceInteraction {
    /// The geometric normal on the side that direction `w` points to.
    #[inline]
    #[must_use]
    pub fn n_toward(&self, w: Vec3) -> Vec3 {
        if self.n.dot(w) >= 0.0 { self.n } else { -self.n }
    }

    /// A ray leaving the surface in direction `d` (unit length).
    #[inline]
    #[must_use]
    pub fn spawn_ray(&self, d: Vec3) -> Ray {
        Ray::new(offset_ray_origin(self.p, self.n_toward(d)), d)
    }

    /// A shadow ray toward a point `dist` away along unit direction `d` (use
    /// `f32::INFINITY` for lights at infinity); it stops just short of the target.
    #[inline]
    #[must_use]
    pub fn spawn_shadow_ray(&self, d: Vec3, dist: f32) -> Ray {
        let o = offset_ray_origin(self.p, self.n_toward(d));
        let t_max = if dist.is_finite() { (dist - (o - self.p).length()) * (1.0 - 1e-4) } else { f32::INFINITY };
        Ray::with_interval(o, d, 0.0, t_max)
    }
}
