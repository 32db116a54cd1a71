//! The BVH builders (midpoint and binned SAH) and the collapse of the binary tree into the
//! 4-wide one. Large ranges are built in parallel (`rayon::join` on the two halves of a
//! split); below [`PARALLEL_SPLIT`] primitives a range is built on one thread with an explicit
//! work stack.
use crate::bvh::{
    BinaryNode, BuildOptions, Bvh, MAX_DEPTH, MAX_LEAF_SIZE, META_EMPTY, META_INTERIOR, META_SPHERES, Node4,
    SplitMethod, WIDTH, pack,
};
use crate::shape::Shape;
use pathtracer_math::{Bounds3, Vec3};
use rayon::prelude::*;

/// Inputs at least this large get their bounds and centroids computed in parallel.
const PARALLEL_THRESHOLD: usize = 16 * 1024;

/// From this depth on, ranges are split at the median primitive, which halves them; so the
/// tree depth is at most `MEDIAN_DEPTH + 32 <= MAX_DEPTH` for any `u32` primitive count.
const MEDIAN_DEPTH: usize = 32;
const _: () = assert!(MEDIAN_DEPTH + 32 <= MAX_DEPTH);

/// Ranges of at least this many primitives have their two halves built in parallel.
const PARALLEL_SPLIT: usize = 4096;

/// Cost of one traversal step and of one primitive test in the binary SAH (relative units).
/// A traversal step costs three primitive tests: that favours leaves of 2–4 primitives,
/// which the 4-wide tree needs to stay within 64 bytes per triangle (fewer 128-byte nodes),
/// and measured as fast as `C_TRAV = 1` on the ray sets.
const C_TRAV: f32 = 3.0;
const C_ISECT: f32 = 1.0;

/// A primitive as the builder sees it.
#[derive(Clone, Copy, Debug)]
struct PrimRef {
    bounds: Bounds3,
    centroid: Vec3,
    index: u32,
}

/// A range of `refs` still to be turned into a subtree.
struct Task {
    start: usize,
    end: usize,
    depth: usize,
    /// The node (index in the task's output) whose `offset` (second child) must be set to
    /// this subtree's root.
    parent: Option<usize>,
}

/// One SAH bin.
#[derive(Clone, Copy)]
struct Bin {
    bounds: Bounds3,
    count: u32,
}

const EMPTY_BIN: Bin = Bin {
    bounds: Bounds3::EMPTY,
    count: 0,
};

/// Maps a centroid coordinate to its bin. Used for binning and for the final partition, so
/// both agree exactly. Saturating casts send `NaN` to 0 and `∞` to the last bin.
#[inline]
fn bin_of(c: f32, c_min: f32, scale: f32, bins: usize) -> usize {
    (((c - c_min) * scale) as usize).min(bins - 1)
}

/// Stable-enough in-place partition: moves the elements satisfying `pred` to the front and
/// returns how many there are.
fn partition(range: &mut [PrimRef], mut pred: impl FnMut(&PrimRef) -> bool) -> usize {
    let mut first = 0;
    for j in 0..range.len() {
        if pred(&range[j]) {
            range.swap(first, j);
            first += 1;
        }
    }
    first
}

/// Splits at the median element along `axis`; always yields two non-empty halves.
fn median_split(range: &mut [PrimRef], axis: usize) -> usize {
    let mid = range.len() / 2;
    range.select_nth_unstable_by(mid, |a, b| a.centroid[axis].total_cmp(&b.centroid[axis]));
    mid
}

struct Builder {
    max_leaf: usize,
    split: SplitMethod,
    bins: usize,
    /// Scratch for the SAH: `3 × bins` bins, and the right-to-left sweep costs.
    bin_scratch: Vec<Bin>,
    right_area: Vec<f32>,
}

/// The decision for one range.
enum Decision {
    Leaf,
    /// Split after `mid` elements (the range has been partitioned).
    Split {
        mid: usize,
    },
}

impl Builder {
    /// A builder with the same settings and its own scratch space.
    fn fresh(&self) -> Builder {
        Builder {
            max_leaf: self.max_leaf,
            split: self.split,
            bins: self.bins,
            bin_scratch: Vec::with_capacity(3 * self.bins),
            right_area: Vec::with_capacity(self.bins),
        }
    }

    fn decide(&mut self, range: &mut [PrimRef], bounds: &Bounds3, centroids: &Bounds3, depth: usize) -> Decision {
        let count = range.len();
        if count == 1 {
            return Decision::Leaf;
        }
        let fits = count <= self.max_leaf;
        let axis = centroids.max_axis();
        let ext = centroids.extent();
        // All centroids coincide (or the tree is getting deep): no plane separates anything.
        if ext.max_element() <= 0.0 || depth >= MEDIAN_DEPTH {
            return if fits {
                Decision::Leaf
            } else {
                Decision::Split {
                    mid: median_split(range, axis),
                }
            };
        }
        match self.split {
            SplitMethod::Midpoint => {
                if fits {
                    return Decision::Leaf;
                }
                let plane = centroids.centroid()[axis];
                let mut mid = partition(range, |p| p.centroid[axis] < plane);
                if mid == 0 || mid == count {
                    mid = median_split(range, axis);
                }
                Decision::Split { mid }
            }
            SplitMethod::Sah => {
                let area = bounds.surface_area();
                let Some((cost, axis, bin)) = self.best_sah_split(range, centroids, area) else {
                    return if fits {
                        Decision::Leaf
                    } else {
                        Decision::Split {
                            mid: median_split(range, axis),
                        }
                    };
                };
                if fits && C_ISECT * count as f32 <= cost {
                    return Decision::Leaf;
                }
                let scale = self.bins as f32 / ext[axis];
                let (c_min, bins) = (centroids.min[axis], self.bins);
                let mut mid = partition(range, |p| bin_of(p.centroid[axis], c_min, scale, bins) <= bin);
                if mid == 0 || mid == count {
                    mid = median_split(range, axis);
                }
                Decision::Split { mid }
            }
        }
    }

    /// Bins the centroids on all three axes and returns the cheapest split as
    /// `(cost, axis, last bin of the left side)`, with
    /// `cost = C_trav + Σ_child SA(child)/SA(parent)·N(child)·C_isect`.
    fn best_sah_split(&mut self, range: &[PrimRef], centroids: &Bounds3, area: f32) -> Option<(f32, usize, usize)> {
        if !(area > 0.0 && area.is_finite()) {
            return None;
        }
        let nb = self.bins;
        let ext = centroids.extent();
        let scale = Vec3::splat(nb as f32) / ext;
        self.bin_scratch.clear();
        self.bin_scratch.resize(3 * nb, EMPTY_BIN);
        for p in range {
            for axis in 0..3 {
                if ext[axis] > 0.0 {
                    let b = &mut self.bin_scratch
                        [axis * nb + bin_of(p.centroid[axis], centroids.min[axis], scale[axis], nb)];
                    b.count += 1;
                    b.bounds = b.bounds.union(&p.bounds);
                }
            }
        }
        let inv_area = 1.0 / area;
        let mut best: Option<(f32, usize, usize)> = None;
        for axis in 0..3 {
            if ext[axis] <= 0.0 {
                continue;
            }
            let bins = &self.bin_scratch[axis * nb..(axis + 1) * nb];
            // right_area[i] = SA(bins i+1..) · N(bins i+1..), for splits after bin i.
            self.right_area.clear();
            self.right_area.resize(nb, 0.0);
            let (mut rb, mut rn) = (Bounds3::EMPTY, 0u32);
            for i in (1..nb).rev() {
                rb = rb.union(&bins[i].bounds);
                rn += bins[i].count;
                self.right_area[i - 1] = if rn > 0 {
                    rb.surface_area() * rn as f32
                } else {
                    f32::NAN
                };
            }
            let (mut lb, mut ln) = (Bounds3::EMPTY, 0u32);
            for (i, bin) in bins.iter().enumerate().take(nb - 1) {
                lb = lb.union(&bin.bounds);
                ln += bin.count;
                let right = self.right_area[i];
                if ln == 0 || right.is_nan() {
                    continue;
                }
                let cost = C_TRAV + C_ISECT * (lb.surface_area() * ln as f32 + right) * inv_area;
                if best.is_none_or(|(c, _, _)| cost < c) {
                    best = Some((cost, axis, i));
                }
            }
        }
        best
    }
}

/// Bounds of the primitives and of their centroids.
fn range_bounds(range: &[PrimRef]) -> (Bounds3, Bounds3) {
    range
        .iter()
        .fold((Bounds3::EMPTY, Bounds3::EMPTY), |(mut b, mut c), p| {
            b = b.union(&p.bounds);
            c.grow(p.centroid);
            (b, c)
        })
}

fn node(bounds: &Bounds3, offset: u32, count: u16) -> BinaryNode {
    BinaryNode {
        min: bounds.min.to_array(),
        offset,
        max: bounds.max.to_array(),
        count,
        _pad: 0,
    }
}

/// Builds the binary subtree over `refs` (which start at `base` in the leaf order) and returns
/// its nodes, depth-first with relative second-child offsets. Splits the range here and builds
/// both halves in parallel while it is large; then builds with an explicit stack.
fn build_range(
    cfg: &Builder,
    refs: &mut [PrimRef],
    base: usize,
    depth: usize,
    bounds: Bounds3,
    centroids: Bounds3,
) -> Vec<BinaryNode> {
    if refs.len() < PARALLEL_SPLIT {
        return build_serial(cfg, refs, base, depth);
    }
    let mut builder = cfg.fresh();
    match builder.decide(refs, &bounds, &centroids, depth) {
        Decision::Leaf => vec![node(&bounds, base as u32, refs.len() as u16)],
        Decision::Split { mid } => {
            let (left, right) = refs.split_at_mut(mid);
            let ((lb, lc), (rb, rc)) = rayon::join(|| par_range_bounds(left), || par_range_bounds(right));
            let (l, r) = rayon::join(
                || build_range(cfg, left, base, depth + 1, lb, lc),
                || build_range(cfg, right, base + mid, depth + 1, rb, rc),
            );
            let mut out = Vec::with_capacity(1 + l.len() + r.len());
            out.push(node(&bounds, 1 + l.len() as u32, 0));
            out.extend_from_slice(&l);
            out.extend_from_slice(&r);
            out
        }
    }
}

/// [`range_bounds`], in parallel for large ranges.
fn par_range_bounds(range: &[PrimRef]) -> (Bounds3, Bounds3) {
    if range.len() < PARALLEL_THRESHOLD {
        return range_bounds(range);
    }
    range.par_chunks(PARALLEL_THRESHOLD / 2).map(range_bounds).reduce(
        || (Bounds3::EMPTY, Bounds3::EMPTY),
        |a, b| (a.0.union(&b.0), a.1.union(&b.1)),
    )
}

/// The single-threaded builder: an explicit stack of ranges.
fn build_serial(cfg: &Builder, refs: &mut [PrimRef], base: usize, depth: usize) -> Vec<BinaryNode> {
    let mut builder = cfg.fresh();
    let mut nodes: Vec<BinaryNode> = Vec::with_capacity(2 * refs.len().div_ceil(cfg.max_leaf));
    let mut work = vec![Task {
        start: 0,
        end: refs.len(),
        depth,
        parent: None,
    }];
    while let Some(task) = work.pop() {
        let index = nodes.len();
        if let Some(parent) = task.parent {
            nodes[parent].offset = (index - parent) as u32;
        }
        let range = &mut refs[task.start..task.end];
        let (bounds, centroids) = range_bounds(range);
        match builder.decide(range, &bounds, &centroids, task.depth) {
            Decision::Leaf => {
                debug_assert!(range.len() <= MAX_LEAF_SIZE);
                nodes.push(node(&bounds, (base + task.start) as u32, range.len() as u16));
            }
            Decision::Split { mid } => {
                nodes.push(node(&bounds, 0, 0));
                let split = task.start + mid;
                let depth = task.depth + 1;
                // The second child is built later and patches `offset`; the first child is
                // popped next, so it lands at `index + 1`.
                work.push(Task {
                    start: split,
                    end: task.end,
                    depth,
                    parent: Some(index),
                });
                work.push(Task {
                    start: task.start,
                    end: split,
                    depth,
                    parent: None,
                });
            }
        }
    }
    nodes
}

/// Collapses the binary tree into 4-wide nodes: each 4-wide node takes a binary node's
/// children and keeps replacing its largest-area interior child by that child's two children
/// until it has four. Nodes are emitted depth-first; an explicit stack again.
fn collapse(bin: &[BinaryNode], has_sphere: impl Fn(usize, usize) -> bool) -> (Vec<Node4>, (u32, u32)) {
    let slot = |i: usize| -> (u32, u32) {
        let b = &bin[i];
        if b.is_leaf() {
            let (start, count) = (b.offset as usize, usize::from(b.count));
            let meta = count as u32 | if has_sphere(start, count) { META_SPHERES } else { 0 };
            (b.offset, meta)
        } else {
            (0, META_INTERIOR)
        }
    };
    if bin[0].is_leaf() {
        return (Vec::new(), slot(0));
    }
    let mut nodes: Vec<Node4> = Vec::with_capacity(bin.len() / 3 + 1);
    // (binary node, parent 4-wide node and slot to patch)
    let mut work: Vec<(usize, Option<(usize, usize)>)> = vec![(0, None)];
    while let Some((b, parent)) = work.pop() {
        let index = nodes.len();
        if let Some((p, i)) = parent {
            nodes[p].child[i] = index as u32;
        }
        let mut kids: [usize; WIDTH] = [0; WIDTH];
        kids[0] = b + 1;
        kids[1] = b + bin[b].offset as usize;
        let mut k = 2;
        while k < WIDTH {
            // The interior child with the largest surface area.
            let mut pick = None;
            let mut best = f32::NEG_INFINITY;
            for (j, &c) in kids[..k].iter().enumerate() {
                if !bin[c].is_leaf() {
                    let a = bin[c].bounds().surface_area();
                    if a > best {
                        best = a;
                        pick = Some(j);
                    }
                }
            }
            let Some(j) = pick else { break };
            // Replace it by its two children, in place, so the slots keep the depth-first
            // (leaf) order.
            let c = kids[j];
            kids.copy_within(j + 1..k, j + 2);
            kids[j] = c + 1;
            kids[j + 1] = c + bin[c].offset as usize;
            k += 1;
        }
        let mut n = Node4::EMPTY;
        for (i, &c) in kids[..k].iter().enumerate() {
            n.set_child_bounds(i, &bin[c].bounds());
            (n.child[i], n.meta[i]) = slot(c);
        }
        nodes.push(n);
        // Interior children, first child on top so it is emitted next (depth-first order).
        for (i, &c) in kids[..k].iter().enumerate().rev() {
            if !bin[c].is_leaf() {
                work.push((c, Some((index, i))));
            }
        }
    }
    debug_assert!(
        nodes
            .iter()
            .all(|n| n.meta.iter().filter(|&&m| m != META_EMPTY).count() >= 2)
    );
    (nodes, (0, META_INTERIOR))
}

pub(crate) fn build(shapes: &[Shape], opts: &BuildOptions) -> Bvh {
    assert!(u32::try_from(shapes.len()).is_ok(), "at most u32::MAX primitives");
    let make = |(i, s): (usize, &Shape)| {
        let bounds = s.bounds();
        let ok = s.is_valid() && bounds.min.is_finite() && bounds.max.is_finite();
        ok.then(|| PrimRef {
            bounds,
            centroid: s.centroid(),
            index: i as u32,
        })
    };
    let mut refs: Vec<PrimRef> = if shapes.len() >= PARALLEL_THRESHOLD {
        shapes.par_iter().enumerate().filter_map(make).collect()
    } else {
        shapes.iter().enumerate().filter_map(make).collect()
    };
    if refs.is_empty() {
        return Bvh::default();
    }

    let max_leaf = opts.max_leaf_size.clamp(1, MAX_LEAF_SIZE);
    let cfg = Builder {
        max_leaf,
        split: opts.split,
        bins: opts.buckets.clamp(2, 256),
        bin_scratch: Vec::new(),
        right_area: Vec::new(),
    };
    let (bounds, centroids) = par_range_bounds(&refs);
    let bin = build_range(&cfg, &mut refs, 0, 0, bounds, centroids);
    let is_sphere = |r: &PrimRef| matches!(shapes[r.index as usize], Shape::Sphere { .. });
    let (nodes, root) = collapse(&bin, |start, count| refs[start..start + count].iter().any(is_sphere));
    let (prims, prim_ids) = if refs.len() >= PARALLEL_THRESHOLD {
        (
            refs.par_iter().map(|r| pack(&shapes[r.index as usize])).collect(),
            refs.par_iter().map(|r| r.index).collect(),
        )
    } else {
        (
            refs.iter().map(|r| pack(&shapes[r.index as usize])).collect(),
            refs.iter().map(|r| r.index).collect(),
        )
    };
    Bvh {
        nodes,
        root,
        bounds,
        prims,
        prim_ids,
    }
}
