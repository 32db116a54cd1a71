//! The bounding volume hierarchy: node layout, traversal and statistics.
use crate::build;
#[cfg(target_arch = "x86_64")]
use crate::leaf::Woop4;
#[cfg(not(target_arch = "x86_64"))]
use crate::leaf::leaf_scalar;
use crate::order::{Stack, push_rest, push_sorted};
#[cfg(target_arch = "x86_64")]
use crate::order::{push_rest_avx2, push_sorted_avx2, push_two_avx2};
use crate::shape::Shape;
use crate::simd::SlabRay;
#[cfg(target_arch = "x86_64")]
use crate::simd::octant;
use crate::sphere::intersect_sphere_in;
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
    /// The binned SAH with spatial splits as well (SBVH; Stich, Friedrich and Dietrich 2009):
    /// a plane may cut triangles, each side keeping a reference bounded by its part of the
    /// triangle, where that is cheaper than the best object split. Fewer overlapping boxes on
    /// meshes of long, thin or large triangles, at the price of a slower build and some
    /// primitives stored in more than one leaf (at most 25 % more references; see
    /// `build/spatial.rs`).
    Sbvh,
}

impl SplitMethod {
    /// Every method with its name (the command line's `--bvh` values).
    pub const ALL: &'static [(&'static str, SplitMethod)] =
        &[("midpoint", SplitMethod::Midpoint), ("sah", SplitMethod::Sah), ("sbvh", SplitMethod::Sbvh)];
}

/// Options for [`Bvh::build`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BuildOptions {
    /// The split heuristic.
    pub split: SplitMethod,
    /// SAH bins per axis (default 16; clamped to `2..=256`). A range of fewer primitives than
    /// this is binned with `max(count, 4)` bins (never more than `buckets`). Ignored by
    /// [`SplitMethod::Midpoint`].
    pub buckets: usize,
    /// Most primitives in one leaf (default 8; clamped to `1..=`[`MAX_LEAF_SIZE`]). The binary
    /// tree that the builder makes first has leaves of at most `min(max_leaf_size, 4)`: a
    /// range of more primitives is always split, and one of at most that many becomes a leaf
    /// with [`SplitMethod::Midpoint`], and with [`SplitMethod::Sah`] when the SAH says a leaf
    /// is no more expensive than the best split. Its collapse into the 8-wide tree merges
    /// binary subtrees into leaves of up to `max_leaf_size` where its cost model finds that
    /// cheaper (a leaf of five to eight triangles is one eight-lane test on the AVX2 paths).
    pub max_leaf_size: usize,
}

/// The hard upper bound on [`BuildOptions::max_leaf_size`].
pub const MAX_LEAF_SIZE: usize = 16;

impl Default for BuildOptions {
    fn default() -> Self {
        Self { split: SplitMethod::Sah, buckets: 16, max_leaf_size: 8 }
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
    /// The primitive's position in the tree's leaf order ([`Bvh::leaf_order`]; for
    /// [`BruteForce`](crate::BruteForce), the input order: `order == prim`). Data a caller
    /// keeps per primitive in that order lies next to that of the primitives found near it,
    /// and is found without first reading `prim`.
    pub order: u32,
}

/// Work counted by [`Bvh::intersect_counted`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TraversalCounters {
    /// Nodes visited: the root (always, also for a ray that misses the scene's box: its
    /// children's boxes are the first test), then every node whose box the ray entered and
    /// whose children or primitives were examined.
    pub nodes: u64,
    /// Ray–primitive tests performed.
    pub prims: u64,
}

/// Structural statistics of a [`Bvh`], from [`Bvh::stats`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BvhStats {
    /// Primitive references in the leaves: each valid primitive once (invalid input shapes
    /// are left out), and with [`SplitMethod::Sbvh`] some of them more than once.
    pub prims: usize,
    /// All nodes (interior and leaves).
    pub nodes: usize,
    /// Interior nodes (each a 256-byte 8-wide node; leaves live in their parent's slots).
    pub interior_nodes: usize,
    /// Leaf nodes.
    pub leaves: usize,
    /// Depth of the deepest leaf (the root has depth 0).
    pub max_depth: usize,
    /// `leaf_size_histogram[k]` = number of leaves holding `k` primitives (`k <= MAX_LEAF_SIZE`).
    pub leaf_size_histogram: Vec<usize>,
    /// SAH cost of the 8-wide tree with `C_trav = 1` (one 8-box test) and `C_isect = 1`:
    /// `Σ_interior SA(n)/SA(root) + Σ_leaf SA(n)/SA(root)·count(n)` (0 for an empty tree).
    /// That is the expected number of 8-wide nodes visited plus primitives tested by a random
    /// line through the root's box (no early exit), the figures
    /// [`TraversalCounters`] counts. It is not a cost the builder minimises: see
    /// [`BvhStats::collapse_cost`].
    pub sah_cost: f32,
    /// The cost the builder's collapse into 8-wide nodes minimises, with its weights: 1 per
    /// 8-wide node, and per leaf 1 for each group of up to four primitives (one four-lane
    /// test) and 1.5 for each of five to eight (one eight-lane test), plus 0.05 per
    /// primitive, each times the node's area relative to the root's (0 for
    /// an empty tree). The binary tree before the collapse is built with the binned SAH's
    /// own weights (`C_trav = 2`, `C_isect = 1` per binary node, in `build.rs`).
    pub collapse_cost: f32,
    /// Bytes of the node array (256 per interior node).
    pub node_bytes: usize,
    /// Bytes of the primitive storage (36-byte packed primitives plus the 4-byte index map).
    pub prim_bytes: usize,
}

/// A node of the binary tree the builder makes before collapsing it (32 bytes, depth-first).
///
/// An interior node's first child is the next node (`this + 1`) and its second child is
/// `this + offset` (relative, so subtrees built on different threads concatenate as they are);
/// a leaf (`count > 0`) holds the primitives `offset .. offset + count` of the leaf order.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
pub(crate) struct BinaryNode {
    /// Lower corner of the node's bounds.
    pub(crate) min: [f32; 3],
    /// Leaf: first primitive. Interior: distance from this node to its second child.
    pub(crate) offset: u32,
    /// Upper corner of the node's bounds.
    pub(crate) max: [f32; 3],
    /// Number of primitives; 0 for an interior node.
    pub(crate) count: u16,
    pub(crate) _pad: u16,
}

const _: () = assert!(std::mem::size_of::<BinaryNode>() == 32);

impl BinaryNode {
    #[inline]
    pub(crate) fn is_leaf(&self) -> bool {
        self.count > 0
    }

    #[inline]
    pub(crate) fn bounds(&self) -> Bounds3 {
        Bounds3 { min: Vec3::from_array(self.min), max: Vec3::from_array(self.max) }
    }
}

/// Branching factor of the traversed tree.
pub(crate) const WIDTH: usize = 8;

/// `meta` of an interior child.
pub(crate) const META_INTERIOR: u32 = 0;
/// `meta` of an unused child slot (its box is empty, so no ray ever enters it).
pub(crate) const META_EMPTY: u32 = u32::MAX;
/// Set in a leaf's `meta` when the leaf holds at least one sphere.
pub(crate) const META_SPHERES: u32 = 1 << 8;
/// Mask of the primitive count in a leaf's `meta`.
pub(crate) const META_COUNT: u32 = 0xff;

/// One 256-byte node of the 8-wide BVH (four cache lines, 64-byte aligned).
///
/// The boxes of the eight children are stored as structure of arrays, so one SIMD lane tests
/// one child: `bounds[a]` is the lower and `bounds[3 + a]` the upper bound on axis `a` of
/// the eight children. Child `i` is an interior node (`meta[i] == 0`, node index `child[i]`),
/// a leaf (`meta[i]` = primitive count `1..=16`, plus [`META_SPHERES`]; primitives
/// `child[i] .. child[i] + count` of the leaf order), or unused ([`META_EMPTY`], with an
/// inverted box `+∞ .. −∞`).
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
pub(crate) struct Node {
    pub(crate) bounds: [[f32; WIDTH]; 6],
    pub(crate) child: [u32; WIDTH],
    pub(crate) meta: [u32; WIDTH],
}

const _: () = assert!(std::mem::size_of::<Node>() == 256);

impl Node {
    pub(crate) const EMPTY: Node = Node {
        bounds: [
            [f32::INFINITY; WIDTH],
            [f32::INFINITY; WIDTH],
            [f32::INFINITY; WIDTH],
            [f32::NEG_INFINITY; WIDTH],
            [f32::NEG_INFINITY; WIDTH],
            [f32::NEG_INFINITY; WIDTH],
        ],
        child: [0; WIDTH],
        meta: [META_EMPTY; WIDTH],
    };

    /// The box of child slot `i`.
    #[inline]
    pub(crate) fn child_bounds(&self, i: usize) -> Bounds3 {
        let b = &self.bounds;
        Bounds3 { min: Vec3::new(b[0][i], b[1][i], b[2][i]), max: Vec3::new(b[3][i], b[4][i], b[5][i]) }
    }

    /// Sets the box of child slot `i`.
    #[inline]
    pub(crate) fn set_child_bounds(&mut self, i: usize, bb: &Bounds3) {
        for a in 0..3 {
            self.bounds[a][i] = bb.min[a];
            self.bounds[3 + a][i] = bb.max[a];
        }
    }
}

/// A primitive in the leaf-ordered array: 36 bytes, no padding.
///
/// In a leaf flagged [`META_SPHERES`] each record is one primitive: a triangle's three
/// vertices `v0, v1, v2`, or a sphere as `[cx, cy, cz, r, NaN × 5]` (the NaN marks it). The
/// records of a leaf of triangles only are laid out for the SIMD leaf tests instead (see
/// [`soa_offset`]). Either way the coordinates are exactly as given, so the watertight test
/// sees bit-identical inputs to [`intersect_triangle`](crate::intersect_triangle).
pub(crate) type Prim = [f32; 9];

/// Triangles per group of a leaf's layout ([`soa_offset`]): a group of five to eight is one
/// eight-lane watertight test on the AVX2 and AVX-512 paths and two four-lane ones on the
/// baseline path; a group of at most four is one four-lane test on every path.
pub(crate) const GROUP: usize = 8;

/// Floats that a group's row loads may read past the leaf's last float: a row of five to eight
/// lanes is read with one load of eight floats (the AVX2 paths), and a row of at most four, or
/// each half of a row (the four-lane test), with one of four, so no load ends more than three
/// floats past its row. The padding record after the last leaf holds them.
pub(crate) const LEAF_OVERREAD: usize = 3;
const _: () = assert!(LEAF_OVERREAD <= 9, "the padding record must cover the row loads");

/// Where coordinate `a` of vertex `v` of triangle `i` lies among the `9 × count` floats of a
/// leaf of `count` triangles (no spheres): the triangles form groups of [`GROUP`] (the last
/// one `m = count mod GROUP` if that is not 0), each group nine rows of `m` floats, one per
/// lane, axis by axis (`v0.x, v1.x, v2.x, v0.y, …, v2.z`: the three rows of an axis are
/// adjacent, so the test, which reads the axes in a per-ray order, finds them from one offset
/// per axis). So the eight-lane test loads each row of a group of five to eight with one
/// unaligned load (the lanes past `m` read the next floats and are ignored), and the four-lane
/// test each row of a smaller group, or each half of a row, with one, with no transposition;
/// one record of padding after the last leaf keeps those loads inside the array
/// ([`LEAF_OVERREAD`]).
#[inline(always)]
pub(crate) fn soa_offset(count: usize, i: usize, v: usize, a: usize) -> usize {
    let g = i / GROUP;
    let m = (count - GROUP * g).min(GROUP);
    9 * GROUP * g + (3 * a + v) * m + i % GROUP
}

/// The vertices of triangle `i` of a leaf of `count` triangles laid out by [`soa_offset`]
/// (`leaf` starts at the leaf's first float).
#[inline(always)]
pub(crate) fn soa_verts(leaf: &[f32], count: usize, i: usize) -> [[f32; 3]; 3] {
    std::array::from_fn(|v| std::array::from_fn(|a| leaf[soa_offset(count, i, v, a)]))
}

/// Rewrites the records of a leaf of triangles (at most [`MAX_LEAF_SIZE`]) from one record
/// per triangle into the layout of [`soa_offset`].
///
/// Group by group: group `g` (of `m` triangles) is records `GROUP·g ..` of the leaf before and
/// floats `9·GROUP·g .. 9·GROUP·g + 9m` after, so each group is transposed within its own
/// records (with constant bounds, which the compiler unrolls).
pub(crate) fn to_soa(leaf: &mut [Prim]) {
    debug_assert!(leaf.len() <= MAX_LEAF_SIZE);
    #[inline(always)]
    fn group<const M: usize>(recs: &mut [Prim]) {
        let tris: [Prim; M] = std::array::from_fn(|i| recs[i]);
        let flat = recs.as_flattened_mut();
        for (i, p) in tris.iter().enumerate() {
            for v in 0..3 {
                for a in 0..3 {
                    flat[(3 * a + v) * M + i] = p[3 * v + a];
                }
            }
        }
    }
    const _: () = assert!(GROUP == 8, "one arm per group size below");
    for recs in leaf.chunks_mut(GROUP) {
        match recs.len() {
            8 => group::<8>(recs),
            7 => group::<7>(recs),
            6 => group::<6>(recs),
            5 => group::<5>(recs),
            4 => group::<4>(recs),
            3 => group::<3>(recs),
            2 => group::<2>(recs),
            _ => group::<1>(recs),
        }
    }
}

/// Packs a valid shape into its leaf-array form.
#[inline]
pub(crate) fn pack(shape: &Shape) -> Prim {
    match *shape {
        Shape::Triangle([a, b, c]) => [a.x, a.y, a.z, b.x, b.y, b.z, c.x, c.y, c.z],
        Shape::Sphere { center, radius } => {
            let n = f32::NAN;
            [center.x, center.y, center.z, radius, n, n, n, n, n]
        }
    }
}

#[inline(always)]
pub(crate) fn is_sphere(p: &Prim) -> bool {
    p[8].is_nan()
}

/// The three vertices of a packed triangle.
#[inline(always)]
pub(crate) fn verts(p: &Prim) -> (&[f32; 3], &[f32; 3], &[f32; 3]) {
    let (a, rest) = p.split_first_chunk::<3>().unwrap_or_else(|| unreachable!());
    let (b, c) = rest.split_first_chunk::<3>().unwrap_or_else(|| unreachable!());
    let c: &[f32; 3] = c.try_into().unwrap_or_else(|_| unreachable!());
    (a, b, c)
}

/// Unpacks a record of a leaf flagged [`META_SPHERES`] (tests).
#[cfg(test)]
pub(crate) fn unpack(p: &Prim) -> Shape {
    if is_sphere(p) {
        Shape::Sphere { center: Vec3::new(p[0], p[1], p[2]), radius: p[3] }
    } else {
        let (a, b, c) = verts(p);
        Shape::Triangle([Vec3::from_array(*a), Vec3::from_array(*b), Vec3::from_array(*c)])
    }
}

impl Bvh {
    /// The primitives of the leaf `(start, meta)`, decoded from either layout (tests).
    #[cfg(test)]
    pub(crate) fn leaf_shapes(&self, start: u32, meta: u32) -> Vec<Shape> {
        let (start, count) = (start as usize, (meta & META_COUNT) as usize);
        let recs = &self.prims[start..start + count];
        if meta & META_SPHERES != 0 {
            return recs.iter().map(unpack).collect();
        }
        (0..count).map(|i| Shape::Triangle(soa_verts(recs.as_flattened(), count, i).map(Vec3::from_array))).collect()
    }
}

/// A bounding volume hierarchy over triangles and spheres.
///
/// An 8-wide tree of 256-byte `Node`s in one flat array (see the crate docs for the
/// layout); the primitives are packed in leaf order (36 bytes each) so every leaf is one
/// contiguous range, next to a map back to the caller's indices. Invalid shapes (see
/// [`Shape::is_valid`]) are left out: they can never be hit.
#[derive(Clone, Debug, Default)]
pub struct Bvh {
    /// Interior nodes, depth-first; the root is `nodes[0]` unless the root is a leaf.
    pub(crate) nodes: Vec<Node>,
    /// The root: `(child, meta)` as in a [`Node`] slot (a leaf when the tree has one leaf).
    pub(crate) root: (u32, u32),
    /// Bounds of everything stored.
    pub(crate) bounds: Bounds3,
    /// Valid primitives in leaf order (each leaf in one of the two layouts of [`Prim`]),
    /// then one record of padding (none when the tree is empty).
    pub(crate) prims: Vec<Prim>,
    /// `prim_ids[i]` is the input index of the `i`-th primitive in leaf order (its
    /// coordinates lie in the records of its leaf, where that leaf's layout puts them).
    pub(crate) prim_ids: Vec<u32>,
    /// The traversal kernel queries use (the best this CPU has, from [`SimdPath::detect`]).
    pub(crate) simd: SimdPath,
}

/// The SIMD kernels a [`Bvh`] query can run on. All of them return bit-identical hits (same
/// `t`, `u`, `v` and primitive): they do the same floating-point operations in the same order,
/// only more lanes at a time, and visit the nodes in the same order.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SimdPath {
    /// The baseline: on x86-64 the eight child boxes of a node in two 4-lane SSE passes (SSE2
    /// is part of x86-64), a 4-lane SSE leaf test; elsewhere the portable scalar code.
    #[default]
    Baseline,
    /// x86-64 with AVX2 (and POPCNT, which every AVX2 CPU has): the eight child boxes in one
    /// 8-lane AVX pass; a leaf's group of five to eight triangles in one 8-lane test, smaller
    /// groups in the 4-lane test of [`SimdPath::Baseline`] (VEX-encoded, no FMA).
    Avx2,
    /// x86-64 with AVX-512 (F, VL, BW and DQ, with BMI1, BMI2 and LZCNT, which every such CPU
    /// has): the [`SimdPath::Avx2`] kernel compiled again with those enabled, so that the
    /// compiler may use 32 vector registers, mask registers and EVEX forms. The operations and
    /// their order are the AVX2 path's (no FMA), so are the hits.
    Avx512,
}

impl SimdPath {
    /// The best path this CPU supports (`is_x86_feature_detected!` at run time).
    #[must_use]
    pub fn detect() -> SimdPath {
        [Self::Avx512, Self::Avx2].into_iter().find(|p| p.is_supported()).unwrap_or(Self::Baseline)
    }

    /// Whether this CPU can run the path.
    #[must_use]
    pub fn is_supported(self) -> bool {
        match self {
            Self::Baseline => true,
            #[cfg(target_arch = "x86_64")]
            Self::Avx2 => std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("popcnt"),
            #[cfg(target_arch = "x86_64")]
            Self::Avx512 => {
                Self::Avx2.is_supported()
                    && std::is_x86_feature_detected!("avx512f")
                    && std::is_x86_feature_detected!("avx512vl")
                    && std::is_x86_feature_detected!("avx512bw")
                    && std::is_x86_feature_detected!("avx512dq")
                    && std::is_x86_feature_detected!("bmi1")
                    && std::is_x86_feature_detected!("bmi2")
                    && std::is_x86_feature_detected!("lzcnt")
            }
            #[cfg(not(target_arch = "x86_64"))]
            Self::Avx2 | Self::Avx512 => false,
        }
    }
}

/// The builder bounds the depth of the binary tree (and so of the 8-wide tree) by this.
pub(crate) const MAX_DEPTH: usize = 64;

/// Traversal stack size: at most seven siblings are pushed per level.
pub(crate) const STACK_SIZE: usize = (WIDTH - 1) * MAX_DEPTH + 1;

impl Bvh {
    /// Builds a BVH over `shapes` (any number, including none).
    ///
    /// A binary tree is built first with the chosen split method, then collapsed into the
    /// 8-wide tree that is traversed. Large ranges are split on the calling thread and their
    /// two halves built in parallel with `rayon::join`; each range below a few thousand
    /// primitives is built on one thread with an explicit work stack, so arbitrarily unbalanced
    /// inputs cannot overflow the call stack. Once a branch gets deep the builder falls back to
    /// median splits, so the depth stays within the traversal stack.
    ///
    /// # Panics
    /// If `shapes.len()` does not fit in a `u32`.
    #[must_use]
    pub fn build(shapes: &[Shape], opts: &BuildOptions) -> Bvh {
        build::build(shapes, opts)
    }

    /// The SIMD path the queries of this tree run on (set by [`Bvh::build`] to
    /// [`SimdPath::detect`]).
    #[must_use]
    pub fn simd_path(&self) -> SimdPath {
        self.simd
    }

    /// Makes the queries run on `path`, if this CPU supports it (returns whether it does; if
    /// not, nothing changes). For tests and benchmarks: every path returns the same hits.
    pub fn set_simd_path(&mut self, path: SimdPath) -> bool {
        let ok = path.is_supported();
        if ok {
            self.simd = path;
        }
        ok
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
        self.traverse::<true, false>(ray, &mut TraversalCounters::default()).is_some()
    }

    /// Bounds of everything stored ([`Bounds3::EMPTY`] for an empty tree).
    #[must_use]
    pub fn bounds(&self) -> Bounds3 {
        if self.is_empty() { Bounds3::EMPTY } else { self.bounds }
    }

    /// The input index of the primitive at each position of the leaf order (the order of
    /// [`Hit::order`]): `leaf_order()[hit.order as usize] == hit.prim`. Invalid shapes have no
    /// position; with [`SplitMethod::Sbvh`] a primitive may have several (one per leaf that
    /// holds a part of it).
    #[must_use]
    pub fn leaf_order(&self) -> &[u32] {
        &self.prim_ids
    }

    /// Number of primitive references stored: the valid primitives, some of them more than
    /// once with [`SplitMethod::Sbvh`].
    #[must_use]
    pub fn len(&self) -> usize {
        self.prim_ids.len()
    }

    /// Whether the tree holds no primitive.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.prim_ids.is_empty()
    }

    /// Structural statistics (a walk over the whole tree).
    #[must_use]
    pub fn stats(&self) -> BvhStats {
        let mut s = BvhStats {
            prims: self.len(),
            interior_nodes: self.nodes.len(),
            leaf_size_histogram: vec![0; MAX_LEAF_SIZE + 1],
            node_bytes: std::mem::size_of_val(self.nodes.as_slice()),
            prim_bytes: std::mem::size_of_val(self.prims.as_slice()) + std::mem::size_of_val(self.prim_ids.as_slice()),
            ..BvhStats::default()
        };
        if self.is_empty() {
            return s;
        }
        let root_area = f64::from(self.bounds.surface_area());
        let rel = |b: &Bounds3| {
            if root_area > 0.0 { f64::from(b.surface_area()) / root_area } else { 1.0 }
        };
        let mut cost = 0.0f64;
        let mut collapse = 0.0f64;
        // (child, meta, bounds, depth)
        let mut stack = vec![(self.root.0, self.root.1, self.bounds, 0usize)];
        while let Some((child, meta, bounds, depth)) = stack.pop() {
            if meta == META_INTERIOR {
                cost += rel(&bounds);
                collapse += rel(&bounds) * f64::from(build::NODE_COST);
                let n = &self.nodes[child as usize];
                for i in 0..WIDTH {
                    if n.meta[i] != META_EMPTY {
                        stack.push((n.child[i], n.meta[i], n.child_bounds(i), depth + 1));
                    }
                }
            } else {
                let count = (meta & META_COUNT) as usize;
                s.leaves += 1;
                s.max_depth = s.max_depth.max(depth);
                s.leaf_size_histogram[count] += 1;
                cost += rel(&bounds) * count as f64;
                collapse += rel(&bounds) * f64::from(build::leaf_cost(count as u32));
            }
        }
        s.nodes = s.interior_nodes + s.leaves;
        s.sah_cost = cost as f32;
        s.collapse_cost = collapse as f32;
        s
    }

    /// Runs the traversal on the tree's [`SimdPath`].
    #[inline(always)]
    fn traverse<const ANY: bool, const COUNT: bool>(&self, ray: &Ray, counters: &mut TraversalCounters) -> Option<Hit> {
        #[cfg(target_arch = "x86_64")]
        match self.simd {
            // SAFETY: `simd` is a path only when the CPU supports it (see `set_simd_path` and
            // `SimdPath::detect`).
            SimdPath::Avx512 => return unsafe { self.traverse_avx2::<ANY, COUNT, true>(ray, counters) },
            SimdPath::Avx2 => return unsafe { self.traverse_avx2::<ANY, COUNT, false>(ray, counters) },
            SimdPath::Baseline => {}
        }
        self.traverse_baseline::<ANY, COUNT>(ray, counters)
    }

    /// The baseline traversal, out of line so that the dispatch in [`Bvh::traverse`] (inlined
    /// into every query) stays small.
    #[inline(never)]
    fn traverse_baseline<const ANY: bool, const COUNT: bool>(
        &self,
        ray: &Ray,
        counters: &mut TraversalCounters,
    ) -> Option<Hit> {
        self.traverse_impl::<ANY, COUNT, false, 0>(ray, counters)
    }

    /// The traversal compiled with AVX2 enabled (`AVX512`: and AVX-512, see
    /// [`SimdPath::Avx512`]), so that the 8-lane box test inlines, and once for each octant of
    /// ray directions (`OCT` bit `a`: the direction is negative on axis `a`, as [`SlabRay`]
    /// counts it), so that the box test's near and far rows are constants.
    ///
    /// # Safety
    /// The CPU must support AVX2 (`AVX512`: [`SimdPath::Avx512`]'s features).
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    unsafe fn traverse_avx2<const ANY: bool, const COUNT: bool, const AVX512: bool>(
        &self,
        ray: &Ray,
        counters: &mut TraversalCounters,
    ) -> Option<Hit> {
        // SAFETY (each call): the caller guarantees the features.
        unsafe {
            match octant(ray) {
                0 => self.traverse_octant::<ANY, COUNT, AVX512, 0>(ray, counters),
                1 => self.traverse_octant::<ANY, COUNT, AVX512, 1>(ray, counters),
                2 => self.traverse_octant::<ANY, COUNT, AVX512, 2>(ray, counters),
                3 => self.traverse_octant::<ANY, COUNT, AVX512, 3>(ray, counters),
                4 => self.traverse_octant::<ANY, COUNT, AVX512, 4>(ray, counters),
                5 => self.traverse_octant::<ANY, COUNT, AVX512, 5>(ray, counters),
                6 => self.traverse_octant::<ANY, COUNT, AVX512, 6>(ray, counters),
                _ => self.traverse_octant::<ANY, COUNT, AVX512, 7>(ray, counters),
            }
        }
    }

    /// The kernel of octant `OCT` with AVX2 or AVX-512 enabled.
    ///
    /// # Safety
    /// As [`Bvh::traverse_avx2`].
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    unsafe fn traverse_octant<const ANY: bool, const COUNT: bool, const AVX512: bool, const OCT: u32>(
        &self,
        ray: &Ray,
        counters: &mut TraversalCounters,
    ) -> Option<Hit> {
        // SAFETY: the caller guarantees the features.
        unsafe {
            if AVX512 {
                self.traverse_avx512_octant::<ANY, COUNT, OCT>(ray, counters)
            } else {
                self.traverse_avx2_octant::<ANY, COUNT, OCT>(ray, counters)
            }
        }
    }

    /// [`Bvh::traverse_avx2`] for the rays of one octant.
    ///
    /// # Safety
    /// The CPU must support AVX2; the ray's direction must lie in octant `OCT`.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,popcnt")]
    unsafe fn traverse_avx2_octant<const ANY: bool, const COUNT: bool, const OCT: u32>(
        &self,
        ray: &Ray,
        counters: &mut TraversalCounters,
    ) -> Option<Hit> {
        self.traverse_impl::<ANY, COUNT, true, OCT>(ray, counters)
    }

    /// [`Bvh::traverse_avx2_octant`] compiled with AVX-512 enabled too.
    ///
    /// # Safety
    /// The CPU must support [`SimdPath::Avx512`]'s features; the ray's direction must lie in
    /// octant `OCT`.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,popcnt,avx512f,avx512vl,avx512bw,avx512dq,bmi1,bmi2,lzcnt")]
    unsafe fn traverse_avx512_octant<const ANY: bool, const COUNT: bool, const OCT: u32>(
        &self,
        ray: &Ray,
        counters: &mut TraversalCounters,
    ) -> Option<Hit> {
        self.traverse_impl::<ANY, COUNT, true, OCT>(ray, counters)
    }

    /// The traversal loop. `ANY`: stop at the first hit (occlusion; the hit's `prim` is then
    /// not looked up, `u32::MAX`). `COUNT`: fill `counters` (compiled out otherwise). `AVX2`:
    /// the 8-lane box test for rays of octant `OCT` (only called from
    /// [`Bvh::traverse_avx2_octant`] and [`Bvh::traverse_avx512_octant`]; `OCT` is unused
    /// otherwise).
    #[inline(always)]
    fn traverse_impl<const ANY: bool, const COUNT: bool, const AVX2: bool, const OCT: u32>(
        &self,
        ray: &Ray,
        counters: &mut TraversalCounters,
    ) -> Option<Hit> {
        if self.is_empty() {
            return None;
        }
        let wt = WatertightRay::new(ray)?;
        #[cfg(target_arch = "x86_64")]
        let w4 = Woop4::new(&wt);
        let slab = SlabRay::new(ray);
        let t_min = ray.t_min;
        let mut t_max = ray.t_max;
        // No test against the scene's box: the root's test of its children's boxes is as
        // cheap, and rays that hit something pass it anyway.
        let mut best: Option<(f32, u32, f32, f32)> = None;
        let mut stack = Stack::new();
        let (mut child, mut meta) = self.root;
        'walk: loop {
            if COUNT {
                counters.nodes += 1;
            }
            if meta == META_INTERIOR {
                debug_assert!((child as usize) < self.nodes.len());
                // SAFETY: interior children are node indices the build wrote, each inside
                // `nodes` (checked in debug builds and by the structure tests).
                let n = unsafe { self.nodes.get_unchecked(child as usize) };
                #[cfg(target_arch = "x86_64")]
                if AVX2 {
                    // SAFETY: `AVX2` is set only on the path of `traverse_avx2`, which the
                    // caller runs only on CPUs with AVX2; the pushes get the lanes they ask for.
                    let (mask, t, entered) = unsafe { slab.hit8_avx2::<OCT>(n, t_min, t_max) };
                    if mask != 0 {
                        (child, meta) = if mask & (mask - 1) == 0 {
                            // One child hit: descend (for occlusion too: cheaper than the
                            // compressing push, and on incoherent rays no slower for its
                            // coin-toss branch; see the README, 2026-12-25).
                            let i = mask.trailing_zeros() as usize;
                            (n.child[i], n.meta[i])
                        } else if ANY {
                            // Any hit will do: the rest in lane order, no sorting.
                            unsafe { push_rest_avx2(n, mask, &mut stack) }
                        } else if mask.count_ones() == 2 {
                            unsafe { push_two_avx2(n, mask, t, &mut stack) }
                        } else {
                            unsafe { push_sorted_avx2(n, mask, t, entered, &mut stack) }
                        };
                        continue;
                    }
                }
                if !AVX2 {
                    let (mask, t) = slab.hit8(n, t_min, t_max);
                    if mask != 0 {
                        (child, meta) = if mask & (mask - 1) == 0 {
                            let i = mask.trailing_zeros() as usize;
                            (n.child[i], n.meta[i])
                        } else if ANY {
                            // Any hit will do: no sorting (descending into the nearest child
                            // instead measured no faster); popped entries need no distance check.
                            push_rest(n, mask, &mut stack)
                        } else {
                            // Nearest first, the others pushed farthest first.
                            push_sorted(n, mask, &t, &mut stack)
                        };
                        continue;
                    }
                }
            } else {
                let start = child as usize;
                let count = (meta & META_COUNT) as usize;
                if COUNT {
                    counters.prims += count as u64;
                }
                if meta & META_SPHERES == 0 {
                    // The leaf's floats and the `LEAF_OVERREAD` after them that its last
                    // group's loads may read (the padding record guarantees them).
                    let flat = self.prims.as_flattened();
                    debug_assert!(9 * (start + count) + LEAF_OVERREAD <= flat.len());
                    // SAFETY: the build writes leaf ranges inside `prims` and one padding
                    // record after the last leaf, so the range and its extra floats lie
                    // inside (checked in debug builds; `Bvh`'s fields are private to this crate,
                    // so no tree from elsewhere gets here).
                    let leaf = unsafe { flat.get_unchecked(9 * start..9 * (start + count) + LEAF_OVERREAD) };
                    #[cfg(target_arch = "x86_64")]
                    let hit = if AVX2 && count > 4 {
                        // SAFETY: `AVX2` is set only on the path of `traverse_avx2`, which the
                        // caller runs only on CPUs with AVX2, and compiled with it enabled.
                        unsafe { crate::leaf::leaf8::<ANY>(&w4, &wt, leaf, count, t_min, t_max) }
                    } else {
                        w4.leaf::<ANY>(&wt, leaf, count, t_min, t_max)
                    };
                    #[cfg(not(target_arch = "x86_64"))]
                    let hit = leaf_scalar::<ANY>(&wt, leaf, count, 0..count, t_min, t_max);
                    if let Some((t, i, u, v)) = hit {
                        t_max = t;
                        best = Some((t, (start + i) as u32, u, v));
                        if ANY {
                            break 'walk;
                        }
                    }
                } else {
                    for (i, p) in self.prims[start..start + count].iter().enumerate() {
                        let hit = if is_sphere(p) {
                            intersect_sphere_in(ray, t_max, Vec3::new(p[0], p[1], p[2]), p[3]).map(|t| (t, 0.0, 0.0))
                        } else {
                            let (a, b, c) = verts(p);
                            wt.intersect_verts(a, b, c, t_min, t_max)
                        };
                        if let Some((t, u, v)) = hit {
                            t_max = t;
                            best = Some((t, (start + i) as u32, u, v));
                            if ANY {
                                break 'walk;
                            }
                        }
                    }
                }
            }
            // Pop the next node whose entry distance is not past the closest hit so far.
            loop {
                if ANY {
                    // Any hit will do: no distance to check (the pushes did not write them).
                    let Some((c, m)) = stack.pop_any() else { break 'walk };
                    (child, meta) = (c, m);
                    break;
                }
                let Some((c, m, t_entry)) = stack.pop() else { break 'walk };
                if t_entry <= t_max {
                    child = c;
                    meta = m;
                    break;
                }
            }
        }
        // Occlusion (`ANY`) only asks whether there is a hit: the index map, a random access
        // into an array of one entry per primitive, is not read for it.
        best.map(|(t, i, u, v)| Hit { t, prim: if ANY { u32::MAX } else { self.prim_ids[i as usize] }, u, v, order: i })
    }
}
