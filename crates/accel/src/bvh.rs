//! The bounding volume hierarchy: node layout, traversal and statistics.
use crate::build;
use crate::shape::Shape;
use crate::sphere::intersect_sphere;
use crate::triangle::WatertightRay;
use pathtracer_math::{Bounds3, Ray, Vec3};

/// How [`Bvh::build`] chooses split planes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SplitMethod {
    /// Split the centroid bounds at the middle of their longest axis; when every primitive
    /// falls on one side, split at the median primitive instead. Fast to build, slower to trace.
    Midpoint,
    /// Binned surface area heuristic (Wald 2007; pbrt-v4 §7.3): `buckets` bins on each of the
    /// three axes, the cheapest of the `3·(buckets − 1)` candidate planes wins.
    #[default]
    Sah,
}

/// Options for [`Bvh::build`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BuildOptions {
    /// The split heuristic.
    pub split: SplitMethod,
    /// SAH bins per axis (default 16; clamped to `2..=256`). Ignored by [`SplitMethod::Midpoint`].
    pub buckets: usize,
    /// Most primitives in one leaf (default 4; clamped to `1..=`[`MAX_LEAF_SIZE`]). A range of
    /// more primitives is always split. A range of at most this many becomes a leaf with
    /// [`SplitMethod::Midpoint`], and with [`SplitMethod::Sah`] when the SAH says a leaf is
    /// no more expensive than the best split.
    pub max_leaf_size: usize,
}

/// The hard upper bound on [`BuildOptions::max_leaf_size`].
pub const MAX_LEAF_SIZE: usize = 16;

impl Default for BuildOptions {
    fn default() -> Self {
        Self {
            split: SplitMethod::Sah,
            buckets: 16,
            max_leaf_size: 4,
        }
    }
}

/// A closest hit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Ray parameter of the hit, in `(ray.t_min, ray.t_max)`.
    pub t: f32,
    /// Index of the primitive in the slice given to [`Bvh::build`] (or [`BruteForce::new`](crate::BruteForce::new)).
    pub prim: u32,
    /// Triangle: barycentric of `v1` (`p = (1 − u − v)·v0 + u·v1 + v·v2`). Sphere: 0.
    pub u: f32,
    /// Triangle: barycentric of `v2`. Sphere: 0.
    pub v: f32,
}

/// Work counted by [`Bvh::intersect_counted`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TraversalCounters {
    /// Nodes visited: every node whose box the ray entered and whose children or primitives
    /// were then examined (the root included).
    pub nodes: u64,
    /// Ray–primitive tests performed.
    pub prims: u64,
}

/// Structural statistics of a [`Bvh`], from [`Bvh::stats`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BvhStats {
    /// Valid primitives stored (invalid input shapes are left out).
    pub prims: usize,
    /// All nodes (interior and leaves).
    pub nodes: usize,
    /// Leaf nodes.
    pub leaves: usize,
    /// Depth of the deepest leaf (the root has depth 0).
    pub max_depth: usize,
    /// `leaf_size_histogram[k]` = number of leaves holding `k` primitives (`k <= MAX_LEAF_SIZE`).
    pub leaf_size_histogram: Vec<usize>,
    /// SAH cost of the tree with `C_trav = 1` and `C_isect = 1`:
    /// `Σ_interior SA(n)/SA(root) + Σ_leaf SA(n)/SA(root)·count(n)` (0 for an empty tree).
    pub sah_cost: f32,
    /// Bytes of the node array (32 per node).
    pub node_bytes: usize,
    /// Bytes of the primitive storage (leaf-ordered shapes plus the index map).
    pub prim_bytes: usize,
}

/// One 32-byte BVH node, stored flat in depth-first order.
///
/// An interior node's first child is the next node (`this + 1`) and its second child is
/// `offset`; a leaf (`count > 0`) holds the primitives `offset .. offset + count` of the
/// leaf-ordered primitive array.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
pub(crate) struct BvhNode {
    /// Lower corner of the node's bounds.
    pub(crate) min: [f32; 3],
    /// Leaf: first primitive. Interior: index of the second child.
    pub(crate) offset: u32,
    /// Upper corner of the node's bounds.
    pub(crate) max: [f32; 3],
    /// Number of primitives; 0 for an interior node.
    pub(crate) count: u16,
    /// Split axis of an interior node (0 = x, 1 = y, 2 = z).
    pub(crate) axis: u8,
    pub(crate) _pad: u8,
}

const _: () = assert!(std::mem::size_of::<BvhNode>() == 32);

impl BvhNode {
    #[inline]
    pub(crate) fn is_leaf(&self) -> bool {
        self.count > 0
    }

    #[inline]
    pub(crate) fn bounds(&self) -> Bounds3 {
        Bounds3 {
            min: Vec3::from_array(self.min),
            max: Vec3::from_array(self.max),
        }
    }
}

/// A bounding volume hierarchy over triangles and spheres.
///
/// Nodes are 32 bytes each in one flat array (see the crate docs for the layout); the
/// primitives are copied in leaf order so every leaf is one contiguous range, next to a map
/// back to the caller's indices. Invalid shapes (see [`Shape::is_valid`]) are left out: they
/// can never be hit.
#[derive(Clone, Debug, Default)]
pub struct Bvh {
    pub(crate) nodes: Vec<BvhNode>,
    /// Valid primitives in leaf order.
    pub(crate) prims: Vec<Shape>,
    /// `prim_ids[i]` is the input index of `prims[i]`.
    pub(crate) prim_ids: Vec<u32>,
}

/// Traversal stack size. The builder bounds the tree depth so that it always suffices.
pub(crate) const STACK_SIZE: usize = 64;

/// `1 + 2·γ(3)` (pbrt-v4): the far slab distances are scaled by this so that rounding never
/// culls a box the ray really passes through.
const FAR_SCALE: f32 = 1.0 + 2.0 * gamma(3);

const fn gamma(n: u32) -> f32 {
    let e = f32::EPSILON * 0.5 * n as f32;
    e / (1.0 - e)
}

/// Per-ray constants of the slab test.
struct SlabRay {
    o: [f32; 3],
    inv_d: [f32; 3],
    neg: [bool; 3],
}

impl SlabRay {
    #[inline]
    fn new(ray: &Ray) -> Self {
        let inv = ray.d.recip();
        Self {
            o: ray.o.to_array(),
            inv_d: inv.to_array(),
            // `1/−0 = −∞`, so a negative zero counts as negative, consistently with `inv_d`.
            neg: [inv.x < 0.0, inv.y < 0.0, inv.z < 0.0],
        }
    }

    /// Entry distance of the ray into `node` clipped to `(t_min, t_max)`, or `+∞` on a miss.
    ///
    /// The near and far planes are picked by the sign of the direction, so no per-axis
    /// min/max is needed. For a zero direction component the distances are `±∞`, or `NaN`
    /// (`0·∞`) when the origin lies on the slab's plane; the comparisons below ignore `NaN`,
    /// which makes that axis impose no constraint (the origin is inside the closed slab).
    #[inline(always)]
    fn entry(&self, node: &BvhNode, t_min: f32, t_max: f32) -> f32 {
        let mut t0 = t_min;
        let mut t1 = t_max;
        for a in 0..3 {
            let (lo, hi) = if self.neg[a] {
                (node.max[a], node.min[a])
            } else {
                (node.min[a], node.max[a])
            };
            let tn = (lo - self.o[a]) * self.inv_d[a];
            let tf = (hi - self.o[a]) * self.inv_d[a] * FAR_SCALE;
            if tn > t0 {
                t0 = tn;
            }
            if tf < t1 {
                t1 = tf;
            }
        }
        if t0 <= t1 { t0 } else { f32::INFINITY }
    }
}

impl Bvh {
    /// Builds a BVH over `shapes` (any number, including none).
    ///
    /// The build is iterative (an explicit work stack), so arbitrarily unbalanced inputs cannot
    /// overflow the call stack; once a branch gets deep it falls back to median splits so the
    /// depth stays within the traversal stack. Primitive bounds and centroids are precomputed
    /// in parallel with rayon for large inputs; the tree itself is built on one thread.
    ///
    /// # Panics
    /// If `shapes.len()` does not fit in a `u32`.
    #[must_use]
    pub fn build(shapes: &[Shape], opts: &BuildOptions) -> Bvh {
        build::build(shapes, opts)
    }

    /// The closest hit with `t` in `(ray.t_min, ray.t_max)`, if any.
    #[must_use]
    pub fn intersect(&self, ray: &Ray) -> Option<Hit> {
        self.traverse::<false, false>(ray, &mut TraversalCounters::default())
    }

    /// Like [`Bvh::intersect`], also adding the work done to `counters`.
    pub fn intersect_counted(&self, ray: &Ray, counters: &mut TraversalCounters) -> Option<Hit> {
        self.traverse::<false, true>(ray, counters)
    }

    /// Whether anything is hit with `t` in `(ray.t_min, ray.t_max)`; stops at the first hit found.
    #[must_use]
    pub fn occluded(&self, ray: &Ray) -> bool {
        self.traverse::<true, false>(ray, &mut TraversalCounters::default())
            .is_some()
    }

    /// Bounds of everything stored ([`Bounds3::EMPTY`] for an empty tree).
    #[must_use]
    pub fn bounds(&self) -> Bounds3 {
        self.nodes.first().map_or(Bounds3::EMPTY, BvhNode::bounds)
    }

    /// Number of valid primitives stored.
    #[must_use]
    pub fn len(&self) -> usize {
        self.prims.len()
    }

    /// Whether the tree holds no primitive.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.prims.is_empty()
    }

    /// Structural statistics (a walk over the whole tree).
    #[must_use]
    pub fn stats(&self) -> BvhStats {
        let mut s = BvhStats {
            prims: self.prims.len(),
            nodes: self.nodes.len(),
            leaf_size_histogram: vec![0; MAX_LEAF_SIZE + 1],
            node_bytes: std::mem::size_of_val(self.nodes.as_slice()),
            prim_bytes: std::mem::size_of_val(self.prims.as_slice()) + std::mem::size_of_val(self.prim_ids.as_slice()),
            ..BvhStats::default()
        };
        let Some(root) = self.nodes.first() else { return s };
        let root_area = f64::from(root.bounds().surface_area());
        let mut cost = 0.0f64;
        let mut stack = vec![(0usize, 0usize)];
        while let Some((i, depth)) = stack.pop() {
            let n = &self.nodes[i];
            let rel = if root_area > 0.0 {
                f64::from(n.bounds().surface_area()) / root_area
            } else {
                1.0
            };
            if n.is_leaf() {
                s.leaves += 1;
                s.max_depth = s.max_depth.max(depth);
                s.leaf_size_histogram[usize::from(n.count)] += 1;
                cost += rel * f64::from(n.count);
            } else {
                cost += rel;
                stack.push((i + 1, depth + 1));
                stack.push((n.offset as usize, depth + 1));
            }
        }
        s.sah_cost = cost as f32;
        s
    }

    /// The traversal loop. `ANY`: stop at the first hit (occlusion). `COUNT`: fill `counters`
    /// (compiled out otherwise).
    #[inline(always)]
    fn traverse<const ANY: bool, const COUNT: bool>(&self, ray: &Ray, counters: &mut TraversalCounters) -> Option<Hit> {
        let root = self.nodes.first()?;
        let wt = WatertightRay::new(ray)?;
        let slab = SlabRay::new(ray);
        let t_min = ray.t_min;
        let mut t_max = ray.t_max;
        if slab.entry(root, t_min, t_max) == f32::INFINITY {
            return None;
        }
        let mut best: Option<(f32, u32, f32, f32)> = None;
        let mut stack = [(0u32, 0f32); STACK_SIZE];
        let mut sp = 0usize;
        let mut node = 0usize;
        'walk: loop {
            let n = &self.nodes[node];
            if COUNT {
                counters.nodes += 1;
            }
            if n.is_leaf() {
                let start = n.offset as usize;
                let end = start + usize::from(n.count);
                if COUNT {
                    counters.prims += u64::from(n.count);
                }
                for (i, prim) in self.prims[start..end].iter().enumerate() {
                    let hit = match prim {
                        Shape::Triangle(tri) => wt.intersect(tri, t_min, t_max),
                        &Shape::Sphere { center, radius } => {
                            let r = Ray { t_max, ..*ray };
                            intersect_sphere(&r, center, radius).map(|t| (t, 0.0, 0.0))
                        }
                    };
                    if let Some((t, u, v)) = hit {
                        t_max = t;
                        best = Some((t, (start + i) as u32, u, v));
                        if ANY {
                            break 'walk;
                        }
                    }
                }
            } else {
                let (first, second) = (node + 1, n.offset as usize);
                let (near, far) = if slab.neg[usize::from(n.axis)] {
                    (second, first)
                } else {
                    (first, second)
                };
                let t_near = slab.entry(&self.nodes[near], t_min, t_max);
                let t_far = slab.entry(&self.nodes[far], t_min, t_max);
                match (t_near < f32::INFINITY, t_far < f32::INFINITY) {
                    (true, true) => {
                        debug_assert!(sp < STACK_SIZE);
                        stack[sp] = (far as u32, t_far);
                        sp += 1;
                        node = near;
                        continue;
                    }
                    (true, false) => {
                        node = near;
                        continue;
                    }
                    (false, true) => {
                        node = far;
                        continue;
                    }
                    (false, false) => {}
                }
            }
            // Pop the next node whose entry distance is not past the closest hit so far.
            loop {
                if sp == 0 {
                    break 'walk;
                }
                sp -= 1;
                let (i, t_entry) = stack[sp];
                if t_entry <= t_max {
                    node = i as usize;
                    break;
                }
            }
        }
        best.map(|(t, i, u, v)| Hit {
            t,
            prim: self.prim_ids[i as usize],
            u,
            v,
        })
    }
}
