//! The scene's geometry as the renderer traces it: one BVH over every triangle and sphere,
//! and the surface description at a hit.
use pathtracer_accel::{BuildOptions, Bvh, Shape, TraversalCounters};
use pathtracer_math::{Bounds3, Ray, Vec2, Vec3};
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
    /// Texture coordinates: a mesh's, interpolated (zero where the mesh has none); a sphere's
    /// `(φ/2π, θ/π)` (θ from +Y, φ from +X toward +Z) where its material has a texture, zero
    /// where it has none (nothing reads them then).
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
///
/// A hit record needs the triangle's vertices and normals. Looked up from the mesh (hit
/// primitive → its mesh's index triple → positions and normals) that is a chain of three
/// dependent loads, often cache misses. So the triangles' shading data is kept in the BVH's
/// leaf order ([`Hit::order`](pathtracer_accel::Hit)), which the hit gives at once: one load
/// for the triangle, then its three vertices (position and normal side by side, numbered in
/// the order the leaves first use them). Neighbouring rays hit neighbouring leaves, so these
/// loads mostly find what the previous rays brought into the cache. Costs 20 bytes per
/// triangle and 24 per vertex; the values are copies, so hit records are bit for bit the same.
pub struct SceneGeometry {
    bvh: Bvh,
    /// Per position of the leaf order: the triangle's shading data ([`ShadeTri::SPHERE`] for
    /// spheres).
    shade: Vec<ShadeTri>,
    /// Position and shading normal of each vertex that some triangle uses.
    verts: Vec<[Vec3; 2]>,
    mesh_emitters: Vec<Emitter>,
    sphere_emitters: Vec<Option<u32>>,
    /// Per sphere: whether its material has a texture, the only reader of a hit's `uv`
    /// (without one the sphere's hit record skips the `acos` and `atan2` of its coordinates).
    sphere_textured: Vec<bool>,
    n_tris: u32,
    /// Boxes around every emitting primitive.
    emitter_bounds: EmitterBounds,
}

/// A triangle's vertices in [`SceneGeometry::verts`], its mesh and its index in that mesh.
#[derive(Clone, Copy, Debug)]
struct ShadeTri {
    v: [u32; 3],
    mesh: u32,
    local: u32,
}

impl ShadeTri {
    /// The entry of a sphere (never read: spheres have their own hit record).
    const SPHERE: ShadeTri = ShadeTri { v: [0; 3], mesh: u32::MAX, local: 0 };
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
        let bvh = Bvh::build(&shapes, opts);
        drop(shapes);
        // Vertices numbered by first use in the leaf order (`u32::MAX`: not yet).
        let mut vertex_base = Vec::with_capacity(scene.meshes.len());
        let mut n_verts = 0usize;
        for m in &scene.meshes {
            vertex_base.push(n_verts);
            n_verts += m.positions.len();
        }
        let mut renumber = vec![u32::MAX; n_verts];
        let mut verts = Vec::new();
        let shade = bvh
            .leaf_order()
            .iter()
            .map(|&prim| {
                if prim >= n_tris {
                    return ShadeTri::SPHERE;
                }
                // The last mesh starting at or before the triangle (empty meshes share their
                // start with the next one, and the last of them is the one that holds it).
                let mi = mesh_start.partition_point(|&s| s <= prim) - 1;
                let m = &scene.meshes[mi];
                let local = prim - mesh_start[mi];
                let v = m.indices[local as usize].map(|i| {
                    let slot = &mut renumber[vertex_base[mi] + i as usize];
                    if *slot == u32::MAX {
                        *slot = verts.len() as u32;
                        // A mesh without normals gets zero ones: the hit takes the face normal.
                        let n = m.normals.get(i as usize).copied().unwrap_or(Vec3::ZERO);
                        verts.push([m.positions[i as usize], n]);
                    }
                    *slot
                });
                ShadeTri { v, mesh: mi as u32, local }
            })
            .collect();
        let emitter_bounds = EmitterBounds::new(scene, &mesh_emitters, &sphere_emitters);
        let sphere_textured = scene
            .spheres
            .iter()
            .map(|s| scene.materials.get(s.material as usize).is_some_and(|m| m.base_color_texture.is_some()))
            .collect();
        Self { bvh, shade, verts, mesh_emitters, sphere_emitters, sphere_textured, n_tris, emitter_bounds }
    }

    /// Whether `ray` may hit an emitting primitive in its interval: `false` only where the
    /// closest hit [`SceneGeometry::intersect`] would find, if any, is not a light's: the ray
    /// misses a few boxes, a little larger than need be, that hold every emitting primitive.
    /// A ray traced only for the emission it finds need not be traced where this is `false`.
    #[inline]
    #[must_use]
    pub fn may_hit_emitter(&self, ray: &Ray) -> bool {
        self.emitter_bounds.may_hit(ray)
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
        // Decided by the leaf-order entry, so that nothing waits for `hit.prim` to load.
        let tri = self.shade[hit.order as usize];
        if tri.mesh != ShadeTri::SPHERE.mesh {
            let mi = tri.mesh as usize;
            let mesh = &scene.meshes[mi];
            let local = tri.local as usize;
            let [[p0, n0], [p1, n1], [p2, n2]] = tri.v.map(|i| self.verts[i as usize]);
            let (u, v) = (hit.u, hit.v);
            let w = 1.0 - u - v;
            let n = (p1 - p0).cross(p2 - p0).normalize();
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
            let uv = if self.sphere_textured[si] {
                let theta = n.y.clamp(-1.0, 1.0).acos();
                let phi = n.z.atan2(n.x).rem_euclid(std::f32::consts::TAU);
                Vec2::new(phi / std::f32::consts::TAU, theta / std::f32::consts::PI)
            } else {
                Vec2::ZERO
            };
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

/// A few axis-aligned boxes that hold every emitting primitive of a scene (at most
/// [`EmitterBounds::MAX_BOXES`]: one per primitive where there are that few, else groups of
/// primitives neighbouring along the axis their centres spread most on), each grown by a
/// margin far above the rounding of the ray–box and ray–primitive tests, so that a ray that
/// misses every box cannot hit an emitter. Lets the integrator skip the last ray of a path (it
/// counts only for the emission it finds) where it cannot find any: in a Cornell box most of
/// them.
#[derive(Clone, Debug, Default)]
struct EmitterBounds {
    boxes: Vec<Bounds3>,
}

impl EmitterBounds {
    /// The most boxes kept (each costs a slab test for every ray asked about).
    const MAX_BOXES: usize = 8;

    fn new(scene: &Scene, mesh_emitters: &[Emitter], sphere_emitters: &[Option<u32>]) -> Self {
        let mut prims: Vec<Bounds3> = Vec::new();
        for (m, e) in scene.meshes.iter().zip(mesh_emitters) {
            if *e != Emitter::None {
                prims.extend(m.indices.iter().map(|t| {
                    let [a, b, c] = t.map(|i| m.positions[i as usize]);
                    let mut bounds = Bounds3::from_points(a, b);
                    bounds.grow(c);
                    bounds
                }));
            }
        }
        for (s, e) in scene.spheres.iter().zip(sphere_emitters) {
            if e.is_some() {
                let r = Vec3::splat(s.radius.abs());
                prims.push(Bounds3 { min: s.center - r, max: s.center + r });
            }
        }
        // A primitive with a coordinate that is not finite is not in the BVH (nothing hits it);
        // dropped before grouping, so that it cannot make its group's box infinite.
        prims.retain(|b| b.min.is_finite() && b.max.is_finite());
        if prims.len() > Self::MAX_BOXES {
            let centres = prims.iter().fold(Bounds3::EMPTY, |mut c, b| {
                c.grow(b.centroid());
                c
            });
            let axis = centres.max_axis();
            prims.sort_by(|a, b| a.centroid()[axis].total_cmp(&b.centroid()[axis]));
            let chunk = prims.len().div_ceil(Self::MAX_BOXES);
            prims = prims.chunks(chunk).map(|c| c.iter().fold(Bounds3::EMPTY, |u, b| u.union(b))).collect();
        }
        // Grown by 10⁻⁴ of the box's extent plus 10⁻⁴ of its largest coordinate: thousands of
        // times the relative rounding of f32 (and boxes of zero thickness, such as a
        // rectangle's, get some).
        let boxes = prims
            .into_iter()
            .map(|b| {
                let margin =
                    Vec3::splat(1e-4 * (b.extent().max_element() + b.min.abs().max(b.max.abs()).max_element()));
                Bounds3 { min: b.min - margin, max: b.max + margin }
            })
            .collect();
        Self { boxes }
    }

    /// Whether `ray` meets a box in its interval: [`Bounds3::intersect_p`]'s slab test with a
    /// relative slack on the far distance, so that rounding cannot refuse a ray that meets
    /// the box far from its origin (a ray that hits an emitter passes at least the margin
    /// inside every face).
    #[inline]
    fn may_hit(&self, ray: &Ray) -> bool {
        let inv = ray.d.recip();
        self.boxes.iter().any(|b| {
            let t0 = (b.min - ray.o) * inv;
            let t1 = (b.max - ray.o) * inv;
            // A ray parallel to a slab gets ±∞ for its planes (outside the slab: a miss), or a
            // NaN for a plane it starts on, which `min`/`max` drop; either way it cannot reach
            // the emitters, which lie strictly inside the grown box.
            let near = t0.min(t1).max_element();
            let far = t0.max(t1).min_element();
            let far = far + far.abs() * 1e-5;
            !(near > far || far < ray.t_min.max(0.0) || near > ray.t_max)
        })
    }
}

/// Moves `p` off the surface with geometric normal `n` (oriented toward the side the new ray
/// leaves from), far enough that a ray from it cannot hit the surface it started on, by the
/// method of Wächter and Binder ("A Fast and Robust Method for Avoiding Self-Intersection",
/// Ray Tracing Gems, ch. 6): a few ulps in integer space, or a tiny fixed step near the origin.
#[must_use]
#[inline]
pub fn offset_ray_origin(p: Vec3, n: Vec3) -> Vec3 {
    #[cfg(target_arch = "x86_64")]
    {
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe { offset_ray_origin_sse2(p, n) }
    }
    #[cfg(not(target_arch = "x86_64"))]
    offset_ray_origin_scalar(p, n)
}

const OFFSET_ORIGIN: f32 = 1.0 / 32.0;
const OFFSET_FLOAT_SCALE: f32 = 1.0 / 65536.0;
const OFFSET_INT_SCALE: f32 = 256.0;

/// [`offset_ray_origin`] axis by axis: the definition, which the SSE2 version matches bit
/// for bit (tested), and the path off x86-64.
#[cfg_attr(target_arch = "x86_64", allow(dead_code))]
fn offset_ray_origin_scalar(p: Vec3, n: Vec3) -> Vec3 {
    let off = |p: f32, n: f32| {
        let of_i = (OFFSET_INT_SCALE * n) as i32;
        let bits = p.to_bits() as i32;
        let moved = f32::from_bits((if p < 0.0 { bits.wrapping_sub(of_i) } else { bits.wrapping_add(of_i) }) as u32);
        if p.abs() < OFFSET_ORIGIN { p + OFFSET_FLOAT_SCALE * n } else { moved }
    };
    Vec3::new(off(p.x, n.x), off(p.y, n.y), off(p.z, n.z))
}

/// [`offset_ray_origin_scalar`] on the three axes at once (the next ray's origin waits on it,
/// and the scalar float-to-integer conversions with their saturation checks were a visible
/// part of a bounce). The same operations lane by lane: `256·n` truncated (a `NaN` lane to 0,
/// as `as i32` does; a unit normal never leaves the `i32` range), the integer step added to
/// or subtracted from the bits by the sign of `p`, and `p + n/65536` near the origin.
///
/// # Safety
/// SSE2 must be available (it is on every x86-64 CPU).
#[cfg(target_arch = "x86_64")]
#[inline]
unsafe fn offset_ray_origin_sse2(p: Vec3, n: Vec3) -> Vec3 {
    use std::arch::x86_64::*;
    // SAFETY: SSE2 is baseline; unaligned loads and stores of local arrays.
    unsafe {
        let pv = _mm_setr_ps(p.x, p.y, p.z, 0.0);
        let nv = _mm_setr_ps(n.x, n.y, n.z, 0.0);
        let scaled = _mm_mul_ps(_mm_set1_ps(OFFSET_INT_SCALE), nv);
        // Truncation; lanes that are NaN give 0 like the saturating cast.
        let of_i = _mm_and_si128(_mm_cvttps_epi32(scaled), _mm_castps_si128(_mm_cmpord_ps(scaled, scaled)));
        // Where p < 0 the step is subtracted: (x ^ m) − m is −x for m = −1 and x for m = 0.
        let neg = _mm_castps_si128(_mm_cmplt_ps(pv, _mm_setzero_ps()));
        let step = _mm_sub_epi32(_mm_xor_si128(of_i, neg), neg);
        let moved = _mm_castsi128_ps(_mm_add_epi32(_mm_castps_si128(pv), step));
        let abs = _mm_and_ps(pv, _mm_castsi128_ps(_mm_set1_epi32(0x7fff_ffff)));
        let near = _mm_cmplt_ps(abs, _mm_set1_ps(OFFSET_ORIGIN));
        let nudged = _mm_add_ps(pv, _mm_mul_ps(_mm_set1_ps(OFFSET_FLOAT_SCALE), nv));
        let r = _mm_or_ps(_mm_and_ps(near, nudged), _mm_andnot_ps(near, moved));
        let mut out = [0f32; 4];
        _mm_storeu_ps(out.as_mut_ptr(), r);
        Vec3::new(out[0], out[1], out[2])
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use pathtracer_math::Pcg32;
    use pathtracer_scene::{Mesh, Sphere};

    /// A mesh of `n` random triangles over `verts` random vertices (shared between
    /// triangles), with corner uvs when `uvs` is set.
    fn mesh(rng: &mut Pcg32, n: usize, verts: usize, material: u32, uvs: bool) -> Mesh {
        let mut r = || rng.next_f32();
        // In the box [-2, -0.2] × [-1, 1]², away from the spheres.
        let positions: Vec<Vec3> =
            (0..verts).map(|_| Vec3::new(-2.0 + 1.8 * r(), 2.0 * r() - 1.0, 2.0 * r() - 1.0)).collect();
        let mut pick = || (rng.next_u32() as usize % verts) as u32;
        let indices: Vec<[u32; 3]> = (0..n).map(|_| [pick(), pick(), pick()]).collect();
        let mut m = Mesh { positions, indices, material, ..Default::default() };
        m.compute_vertex_normals();
        if uvs {
            let mut r = || Vec2::new(rng.next_f32(), rng.next_f32());
            m.uvs = Some((0..n).map(|_| [r(), r(), r()]).collect());
        }
        m
    }

    /// The hit record as it reads off the mesh data: the primitive's mesh by a scan, its index
    /// triple, positions, normals and uvs (the lookup the leaf-order tables replace).
    fn from_meshes(scene: &Scene, hit: &pathtracer_accel::Hit, ray: &Ray) -> (Vec3, Vec3, Vec3, Vec2, u32, u32) {
        let mut prim = hit.prim as usize;
        for (mi, m) in scene.meshes.iter().enumerate() {
            if prim < m.indices.len() {
                let idx = m.indices[prim];
                let [p0, p1, p2] = idx.map(|i| m.positions[i as usize]);
                let [n0, n1, n2] = idx.map(|i| m.normals[i as usize]);
                let (u, v) = (hit.u, hit.v);
                let w = 1.0 - u - v;
                let n = (p1 - p0).cross(p2 - p0).normalize();
                let ns = (w * n0 + u * n1 + v * n2).try_normalize().unwrap_or(n);
                let uv =
                    m.uvs.as_ref().map_or(Vec2::ZERO, |uvs| w * uvs[prim][0] + u * uvs[prim][1] + v * uvs[prim][2]);
                return (w * p0 + u * p1 + v * p2, n, ns, uv, m.material, mi as u32);
            }
            prim -= m.indices.len();
        }
        let s = &scene.spheres[prim];
        let n = ((ray.at(hit.t) - s.center) / s.radius).normalize();
        // (A sphere's uv is its own formula, not the tables': left as the record has it.)
        (s.center + s.radius * n, n, n, Vec2::NAN, s.material, u32::MAX)
    }

    /// Hit records from the leaf-order tables are bit for bit those read off the meshes, on
    /// several meshes (one empty, one with uvs, per-triangle and whole-mesh emitters) and
    /// spheres.
    /// The SSE2 offset equals the scalar definition bit for bit: random points and unit
    /// normals over many magnitudes, both signs, points near the origin, zeros and NaNs.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn sse2_offset_matches_the_scalar_one() {
        let mut rng = Pcg32::new(3, 17);
        let bits = |v: Vec3| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()];
        let specials = [0.0f32, -0.0, 1.0 / 32.0, -1.0 / 32.0, 1e-30, -3.0e38, f32::NAN];
        for round in 0..200_000 {
            let mut coord = || {
                let m = (rng.next_f32() * 2.0 - 1.0) * 10f32.powi((rng.next_u32() % 12) as i32 - 6);
                if rng.next_u32().is_multiple_of(16) { specials[(rng.next_u32() % 7) as usize] } else { m }
            };
            let p = Vec3::new(coord(), coord(), coord());
            let n = Vec3::new(rng.next_f32() - 0.5, rng.next_f32() - 0.5, rng.next_f32() - 0.5).normalize_or_zero();
            let n = if round % 1000 == 0 { Vec3::new(f32::NAN, n.y, n.z) } else { n };
            // SAFETY: SSE2 is baseline on x86-64.
            let got = unsafe { offset_ray_origin_sse2(p, n) };
            assert_eq!(bits(got), bits(offset_ray_origin_scalar(p, n)), "p {p:?} n {n:?}");
        }
    }

    /// A sphere's hit record has its (φ/2π, θ/π) where its material has a texture, and zero
    /// where it has none (nothing would read them).
    #[test]
    fn sphere_uvs_only_where_a_texture_reads_them() {
        use pathtracer_scene::{Material, MaterialKind, Texture, Wrap};
        use std::sync::Arc;
        let mut scene = Scene::default();
        let plain = Material::new("plain", MaterialKind::Diffuse { reflectance: Vec3::splat(0.5) });
        let texture =
            Texture { width: 1, height: 1, texels: vec![Vec3::ONE], wrap_s: Wrap::Repeat, wrap_t: Wrap::Repeat };
        let textured = Material { base_color_texture: Some(Arc::new(texture)), ..plain.clone() };
        scene.materials = vec![plain, textured];
        scene.spheres.push(Sphere { center: Vec3::new(-2.0, 0.0, 0.0), radius: 1.0, material: 0 });
        scene.spheres.push(Sphere { center: Vec3::new(2.0, 0.0, 0.0), radius: 1.0, material: 1 });
        let geometry = SceneGeometry::new(&scene, &BuildOptions::default(), vec![], vec![]);
        let mut counters = RayCounters::default();
        for (x, textured) in [(-2.0f32, false), (2.0, true)] {
            // Down −Z onto n = (0.5, 0.5, √½): above the equator, off the poles and the seam.
            let ray = Ray::new(Vec3::new(x + 0.5, 0.5, 5.0), Vec3::NEG_Z);
            let si = geometry.intersect(&scene, &ray, &mut counters).expect("hit");
            let n = si.n;
            let want = if textured {
                let phi = n.z.atan2(n.x).rem_euclid(std::f32::consts::TAU);
                Vec2::new(phi / std::f32::consts::TAU, n.y.acos() / std::f32::consts::PI)
            } else {
                Vec2::ZERO
            };
            assert_eq!(si.uv, want, "textured {textured}");
            assert!(!textured || (si.uv.x > 0.0 && si.uv.y > 0.0 && si.uv.y < 0.5), "{:?}", si.uv);
        }
    }

    #[test]
    fn hit_records_match_the_mesh_data() {
        let mut rng = Pcg32::new(3, 7);
        let mut scene = Scene::default();
        scene.meshes.push(mesh(&mut rng, 300, 200, 1, false));
        scene.meshes.push(Mesh::default());
        scene.meshes.push(mesh(&mut rng, 200, 120, 2, true));
        scene.meshes.push(mesh(&mut rng, 100, 300, 3, false));
        scene.spheres.push(Sphere { center: Vec3::new(1.0, 0.0, 0.0), radius: 0.6, material: 4 });
        scene.spheres.push(Sphere { center: Vec3::new(1.2, 1.0, 0.5), radius: 0.4, material: 5 });
        let emitters = vec![Emitter::PerTriangle(10), Emitter::None, Emitter::Whole(7)];
        let geometry = SceneGeometry::new(&scene, &BuildOptions::default(), emitters, vec![None, Some(9)]);
        let mut counters = RayCounters::default();
        let (mut tris, mut spheres) = (0, 0);
        for _ in 0..4000 {
            let o = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 8.0 - 4.0;
            let target = Vec3::new(rng.next_f32() * 4.0 - 2.0, rng.next_f32() * 2.0 - 1.0, rng.next_f32() * 2.0 - 1.0);
            let ray = Ray::new(o, (target - o).normalize());
            let Some(si) = geometry.intersect(&scene, &ray, &mut counters) else { continue };
            let hit = geometry.bvh().intersect(&ray).expect("the same ray hits");
            let (p, n, ns, mut uv, material, mesh) = from_meshes(&scene, &hit, &ray);
            if uv.is_nan() {
                uv = si.uv;
            }
            assert_eq!((si.p, si.n, si.ns, si.uv, si.material, si.prim), (p, n, ns, uv, material, hit.prim));
            let light = match mesh {
                0 => Some(10 + hit.prim),
                2 => Some(7),
                u32::MAX => (hit.prim as usize == 600 + 1).then_some(9),
                _ => None,
            };
            assert_eq!(si.light, light, "prim {}", hit.prim);
            if mesh == u32::MAX { spheres += 1 } else { tris += 1 }
        }
        assert!(tris > 1000 && spheres > 100, "{tris} triangle and {spheres} sphere hits");
    }

    /// A Cornell-like room (floor, ceiling, a random clutter mesh) with a rectangle light of zero
    /// thickness under the ceiling, 40 small emitting triangles along a line (more than
    /// `MAX_BOXES`: grouped) and an emitting sphere. No ray whose closest hit is an emitter is
    /// refused by `may_hit_emitter`, also rays along the axes, rays aimed at the emitters'
    /// corners and edges and rays starting on the light; and most rays of random directions
    /// are refused (the test is of some use).
    #[test]
    fn emitter_bounds_never_refuse_a_ray_that_hits_an_emitter() {
        let mut rng = Pcg32::new(5, 11);
        let quad = |c: Vec3, a: Vec3, b: Vec3, material: u32| Mesh {
            positions: vec![c, c + a, c + a + b, c + b],
            indices: vec![[0, 1, 2], [0, 2, 3]],
            material,
            ..Default::default()
        };
        let mut scene = Scene::default();
        scene.meshes.push(quad(Vec3::new(-2.0, -2.0, -2.0), 4.0 * Vec3::X, 4.0 * Vec3::Z, 0));
        scene.meshes.push(quad(Vec3::new(-2.0, 2.0, -2.0), 4.0 * Vec3::Z, 4.0 * Vec3::X, 0));
        scene.meshes.push(quad(Vec3::new(-0.5, 1.99, -0.5), Vec3::Z, Vec3::X, 1));
        let mut strip = Mesh { material: 2, ..Default::default() };
        for k in 0..40 {
            let c = Vec3::new(-1.9 + 0.09 * k as f32, 0.5, 1.5);
            let base = strip.positions.len() as u32;
            strip.positions.extend([c, c + Vec3::new(0.05, 0.0, 0.0), c + Vec3::new(0.0, 0.05, 0.01)]);
            strip.indices.push([base, base + 1, base + 2]);
        }
        scene.meshes.push(strip);
        scene.meshes.push(mesh(&mut rng, 200, 150, 3, false));
        scene.spheres.push(Sphere { center: Vec3::new(1.2, -1.4, -1.0), radius: 0.3, material: 4 });
        let emitters = vec![Emitter::None, Emitter::None, Emitter::Whole(0), Emitter::PerTriangle(1)];
        let geometry = SceneGeometry::new(&scene, &BuildOptions::default(), emitters, vec![Some(41)]);
        assert!(geometry.emitter_bounds.boxes.len() <= EmitterBounds::MAX_BOXES);
        let mut targets: Vec<Vec3> = Vec::new();
        for m in &scene.meshes[2..4] {
            for t in &m.indices {
                let [a, b, c] = t.map(|i| m.positions[i as usize]);
                targets.extend([a, b, c, 0.5 * (a + b), 0.5 * (b + c), 0.5 * (a + c), (a + b + c) / 3.0]);
            }
        }
        let mut counters = RayCounters::default();
        let (mut emitter_hits, mut refused, mut random_refused) = (0, 0, 0);
        let mut check = |ray: Ray, emitter_hits: &mut u32, refused: &mut u32| {
            let hit = geometry.intersect(&scene, &ray, &mut counters);
            let may = geometry.may_hit_emitter(&ray);
            if hit.is_some_and(|h| h.light.is_some()) {
                assert!(may, "{ray:?} hits emitter {hit:?} but was refused");
                *emitter_hits += 1;
            }
            *refused += u32::from(!may);
        };
        let mut r = || rng.next_f32();
        for i in 0..20_000 {
            let o = Vec3::new(r(), r(), r()) * 3.8 - 1.9;
            let d = match i % 4 {
                // Along an axis, toward the ceiling or a side.
                0 => [Vec3::Y, Vec3::X, Vec3::NEG_X, Vec3::Z][(i / 4) % 4],
                // At an emitter's corner, edge or centre, a little off by rounding.
                1 => (targets[(i / 4) % targets.len()] - o).normalize(),
                // From a point of the light.
                2 => {
                    let from = Vec3::new(-0.5 + r(), 1.99, -0.5 + r());
                    let ray = Ray::new(from, (targets[(i / 4) % targets.len()] - from).normalize());
                    check(ray, &mut emitter_hits, &mut refused);
                    continue;
                }
                _ => (Vec3::new(r(), r(), r()) - 0.5).normalize(),
            };
            let before = refused;
            check(Ray::new(o, d), &mut emitter_hits, &mut refused);
            if i % 4 == 3 {
                random_refused += refused - before;
            }
        }
        assert!(emitter_hits > 1000, "{emitter_hits} emitter hits");
        // Random directions from random points of the room: the boxes cover little of the
        // sphere of directions.
        assert!(random_refused > 3000, "{random_refused} of 5000 random rays refused");
    }

    /// An emitting triangle with a coordinate that is not finite (not in the BVH) leaves the
    /// boxes finite and covering every other emitter, also when the emitters are grouped.
    #[test]
    fn emitter_bounds_ignore_primitives_that_are_not_finite() {
        for n in [5u32, 20] {
            let mut m = Mesh { material: 0, ..Default::default() };
            for k in 0..n {
                let c = Vec3::new(k as f32, 0.0, 0.0);
                m.positions.extend([c, c + Vec3::Y, c + Vec3::Z]);
                m.indices.push([3 * k, 3 * k + 1, 3 * k + 2]);
            }
            m.positions[3 * (n as usize / 2) + 1] = Vec3::new(0.0, f32::INFINITY, 0.0);
            let mut scene = Scene::default();
            scene.meshes.push(m);
            let b = EmitterBounds::new(&scene, &[Emitter::PerTriangle(0)], &[]);
            assert!(!b.boxes.is_empty() && b.boxes.len() <= EmitterBounds::MAX_BOXES);
            assert!(b.boxes.iter().all(|b| b.min.is_finite() && b.max.is_finite()), "{:?}", b.boxes);
            for (k, t) in scene.meshes[0].indices.iter().enumerate() {
                if k == n as usize / 2 {
                    continue;
                }
                let [a, c, d] = t.map(|i| scene.meshes[0].positions[i as usize]);
                let inside = |p: Vec3| b.boxes.iter().any(|b| p.cmpge(b.min).all() && p.cmple(b.max).all());
                assert!(inside(a) && inside(c) && inside(d), "triangle {k} of {n} outside {:?}", b.boxes);
            }
        }
    }
}
