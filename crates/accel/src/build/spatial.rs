//! Spatial splits: the binned SAH builder that may also cut primitives (the SBVH of Stich,
//! Friedrich and Dietrich, "Spatial Splits in Bounding Volume Hierarchies", HPG 2009).
//!
//! Besides the object splits of the binned SAH, where each reference goes to one side by its
//! centroid, a range may be split by a plane that cuts references: a triangle that straddles
//! the plane is clipped against it, and each side gets a reference bounded by the part of the
//! triangle on its side (inside the reference's box). On meshes of long, thin or large
//! triangles (architecture) this removes much of the overlap between sibling boxes that
//! object splits leave, at the cost of storing some primitives more than once.
//!
//! The choice follows the paper: the best object split first; when its two boxes overlap by
//! more than [`OVERLAP`] of the root's area, the best of [`SPATIAL_BINS`] spatial planes per
//! axis as well (each reference chopped into the bins it spans), the cheaper of the two by
//! the same SAH (`C_TRAV`, `C_ISECT`); a reference that straddles the chosen plane is kept
//! whole on one side instead of cut when that is cheaper ("reference unsplitting").
//!
//! The extra references are bounded by a budget, shared out deterministically: the root may
//! hold `⌊(1 + SPLIT_BUDGET)·n⌋` references, and each split gives its children their own
//! references plus the unused slack in proportion to their SAH weights (area times count;
//! Embree and tinybvh share it by count), so the tree does not depend on how the work was
//! spread over threads. A spatial split is only taken when both children fit in the
//! range's share.
//!
//! Clipped boxes are conservative: the clipped polygon's points are padded by a few ulps of
//! the triangle's largest coordinate before the box is intersected with the reference's, so
//! rounding in the edge–plane intersections never leaves a point of the triangle outside
//! every box that holds it. Spheres are cut as boxes (the half-spaces of their box).
//!
//! The output is the same as the object-split builder's: the references in leaf order and
//! the binary nodes depth-first with relative second-child offsets, the rest of the pipeline
//! (the collapse, the leaf records) unchanged; a primitive may now appear in several leaves.
use super::{
    Aabb, Builder, C_ISECT, C_TRAV, Decision, EXACT_SPLIT, Info, MEDIAN_DEPTH, PARALLEL_SPLIT, PrimRef, V4,
    exact_split, median_split, node, partition, range_info,
};
use crate::bvh::{BinaryNode, MAX_LEAF_SIZE};
use crate::shape::Shape;

/// Most spatial bins per axis. On the three benchmark meshes 16 made trees as good as 32
/// (better on CBbunny: SAH cost 7.44 against 7.95) in 60 % of the time.
const SPATIAL_BINS: usize = 16;

/// Spatial splits are tried where the best object split's two boxes overlap by more than this
/// fraction of the root's surface area (the paper's α). The paper takes 1e-5; on the
/// benchmark meshes 1e-3 made trees within 0.1 node per ray of it (traversal counters of
/// the diffuse and shadow sets) in a third of the time (it tries 641 ranges of the dragon
/// instead of 19,538).
const OVERLAP: f32 = 1e-3;

/// Extra references the whole tree may hold, as a fraction of the valid primitives.
pub(crate) const SPLIT_BUDGET: f32 = 0.25;

/// References in leaf order and binary nodes, depth-first (see `build_range`).
#[derive(Default)]
struct Out {
    refs: Vec<PrimRef>,
    nodes: Vec<BinaryNode>,
}

impl Out {
    /// Appends a subtree built on its own (its leaves numbered from 0).
    fn append(&mut self, o: Out) {
        let base = self.refs.len() as u32;
        self.nodes.extend(o.nodes.into_iter().map(|mut n| {
            if n.is_leaf() {
                n.offset += base;
            }
            n
        }));
        self.refs.extend(o.refs);
    }
}

/// The split of a range into two new reference lists and their bounds.
struct Halves {
    left: Vec<PrimRef>,
    left_info: Info,
    right: Vec<PrimRef>,
    right_info: Info,
}

/// The best spatial plane of a range.
struct SpatialSplit {
    cost: f32,
    axis: usize,
    grid: Grid,
    /// The last bin on the left side.
    bin: usize,
    /// The sweep's boxes and reference counts of the two sides.
    left: Aabb,
    right: Aabb,
    n_left: u32,
    n_right: u32,
}

/// Ranges of at least this many references are binned for spatial splits in parallel
/// (the halves of the range, and the three axes).
const PARALLEL_SPATIAL: usize = 8 * 1024;

/// The spatial bins of one axis: each bin's box (of the parts of references in it), and how
/// many references start (`entries`) and end (`exits`) in it.
struct SpatialBins {
    boxes: [Aabb; SPATIAL_BINS],
    entries: [u32; SPATIAL_BINS],
    exits: [u32; SPATIAL_BINS],
}

impl Default for SpatialBins {
    fn default() -> Self {
        SpatialBins { boxes: [Aabb::EMPTY; SPATIAL_BINS], entries: [0; SPATIAL_BINS], exits: [0; SPATIAL_BINS] }
    }
}

/// The spatial bins of one axis of a range's box: bin `i` covers
/// `[lo + i·w, lo + (i + 1)·w)`.
#[derive(Clone, Copy)]
struct Grid {
    lo: f32,
    width: f32,
    inv_width: f32,
    /// Bins (at most [`SPATIAL_BINS`]).
    n: usize,
}

impl Grid {
    fn new(lo: f32, extent: f32, n: usize) -> Grid {
        debug_assert!((2..=SPATIAL_BINS).contains(&n));
        let width = extent / n as f32;
        Grid { lo, width, inv_width: 1.0 / width, n }
    }

    fn bin(&self, x: f32) -> usize {
        let f = ((x - self.lo) * self.inv_width).max(0.0);
        (f as usize).min(self.n - 1)
    }

    /// The first and last bins a box `[lo, hi]` on this axis touches.
    fn span(&self, lo: f32, hi: f32) -> (usize, usize) {
        let first = self.bin(lo);
        (first, self.bin(hi).max(first))
    }

    /// The plane between bins `i − 1` and `i`.
    fn plane(&self, i: usize) -> f32 {
        self.lo + i as f32 * self.width
    }
}

impl Aabb {
    fn of(r: &PrimRef) -> Aabb {
        Aabb { lo: r.lo.xyz(), hi: r.hi.xyz() }
    }

    fn is_empty(&self) -> bool {
        (0..3).any(|a| self.lo.0[a] > self.hi.0[a])
    }

    fn intersection(&self, o: &Aabb) -> Aabb {
        Aabb { lo: self.lo.max(o.lo), hi: self.hi.min(o.hi) }
    }

    fn grow_point(&mut self, p: [f32; 3]) {
        let v = V4([p[0], p[1], p[2], 0.0]);
        self.grow(v, v);
    }
}

/// Spatial bins per axis for a range of `count` references: fewer for small ranges, as for
/// the object bins.
fn spatial_bins(count: usize) -> usize {
    count.clamp(4, SPATIAL_BINS)
}

/// A reference to primitive `index` bounded by `b`.
fn reference(b: &Aabb, index: u32) -> PrimRef {
    PrimRef {
        lo: V4([b.lo.0[0], b.lo.0[1], b.lo.0[2], 0.0]),
        hi: V4([b.hi.0[0], b.hi.0[1], b.hi.0[2], f32::from_bits(index)]),
    }
}

/// The SBVH builder's constants.
struct Spatial<'a> {
    shapes: &'a [Shape],
    max_leaf: usize,
    root_area: f32,
}

/// Builds the binary tree with spatial splits: the references in leaf order (some primitives
/// more than once) and the nodes. `refs` are the valid primitives' references, `info` their
/// bounds.
pub(super) fn build(
    cfg: &Builder,
    shapes: &[Shape],
    refs: Vec<PrimRef>,
    info: Info,
) -> (Vec<PrimRef>, Vec<BinaryNode>) {
    let n = refs.len();
    let cap = n + (n as f64 * f64::from(SPLIT_BUDGET)) as usize;
    let cap = cap.min(u32::MAX as usize);
    let s = Spatial { shapes, max_leaf: cfg.max_leaf, root_area: info.bounds.area() };
    let mut out = Out { refs: Vec::with_capacity(cap), nodes: Vec::with_capacity(2 * cap) };
    s.subtree(cfg, &mut cfg.fresh(), refs, info, 0, cap, &mut out);
    (out.refs, out.nodes)
}

/// Shares `cap` references between the two halves `h` (`nl + nr ≤ cap` references): each
/// gets its own, and the slack in proportion to its SAH weight, its box's surface area times
/// its references (the expected number of its references a ray tests). Sharing by
/// reference counts alone starved the subtrees of large triangles, which need the slack
/// most (building: shadow rays tested 4.2 primitives each against 2.4 with this, at the
/// same budget).
fn share(cap: usize, h: &Halves) -> (usize, usize) {
    let (nl, nr) = (h.left.len(), h.right.len());
    debug_assert!(nl + nr <= cap);
    let slack = cap - nl - nr;
    let wl = f64::from(h.left_info.bounds.area()) * nl as f64;
    let wr = f64::from(h.right_info.bounds.area()) * nr as f64;
    let extra = if wl + wr > 0.0 { ((slack as f64 * wl / (wl + wr)) as usize).min(slack) } else { slack / 2 };
    (nl + extra, cap - nl - extra)
}

impl Spatial<'_> {
    /// Builds the subtree of `refs` into `out`, which may hold at most `cap` references.
    #[allow(clippy::too_many_arguments)]
    fn subtree(
        &self,
        cfg: &Builder,
        b: &mut Builder,
        mut refs: Vec<PrimRef>,
        info: Info,
        depth: usize,
        cap: usize,
        out: &mut Out,
    ) {
        let Some(h) = self.decide(b, &mut refs, &info, depth, cap) else {
            debug_assert!(refs.len() <= MAX_LEAF_SIZE);
            out.nodes.push(node(&info.bounds, out.refs.len() as u32, refs.len() as u16));
            out.refs.extend_from_slice(&refs);
            return;
        };
        drop(refs);
        let (lcap, rcap) = share(cap.max(h.left.len() + h.right.len()), &h);
        let index = out.nodes.len();
        out.nodes.push(node(&info.bounds, 0, 0));
        if h.left.len() + h.right.len() >= PARALLEL_SPLIT {
            let (l, r) = rayon::join(
                || {
                    let mut o = Out::default();
                    self.subtree(cfg, &mut cfg.fresh(), h.left, h.left_info, depth + 1, lcap, &mut o);
                    o
                },
                || {
                    let mut o = Out::default();
                    self.subtree(cfg, &mut cfg.fresh(), h.right, h.right_info, depth + 1, rcap, &mut o);
                    o
                },
            );
            out.append(l);
            out.nodes[index].offset = (out.nodes.len() - index) as u32;
            out.append(r);
        } else {
            self.subtree(cfg, b, h.left, h.left_info, depth + 1, lcap, out);
            out.nodes[index].offset = (out.nodes.len() - index) as u32;
            self.subtree(cfg, b, h.right, h.right_info, depth + 1, rcap, out);
        }
    }

    /// How to treat `refs`: `None` for a leaf, else the two halves (`refs` may be reordered).
    fn decide(
        &self,
        b: &mut Builder,
        refs: &mut Vec<PrimRef>,
        info: &Info,
        depth: usize,
        cap: usize,
    ) -> Option<Halves> {
        let count = refs.len();
        if count == 1 {
            return None;
        }
        let fits = count <= self.max_leaf;
        let centroids = &info.centroids;
        let c_axis = centroids.max_axis();
        let area = info.bounds.area();
        let median = |refs: &mut Vec<PrimRef>| {
            if fits {
                return None;
            }
            let split = median_split(refs, c_axis);
            Some(halves(refs, split))
        };
        if depth >= MEDIAN_DEPTH || !(area > 0.0 && area < f32::INFINITY) {
            return median(refs);
        }
        if fits && C_ISECT * count as f32 <= C_TRAV {
            return None;
        }
        if fits && count <= EXACT_SPLIT {
            return match exact_split(refs, info) {
                Decision::Leaf => None,
                Decision::Split { mid, left, right } => Some(halves(refs, (mid, left, right))),
            };
        }
        // The best object split, and its two boxes.
        let object = if centroids.extent()[c_axis] > 0.0 {
            let binning = super::Binning::new(centroids, b.bins_for(count));
            b.best_sah_split(refs, info, &binning, None).map(|(cost, axis, bin)| {
                let (mut l, mut r) = (Aabb::EMPTY, Aabb::EMPTY);
                for i in 0..binning.n {
                    let bx = &b.scratch.boxes[3 * i + axis];
                    if i <= bin { l = l.union(bx) } else { r = r.union(bx) }
                }
                (cost, axis, bin, binning, l, r)
            })
        } else {
            None
        };
        let overlap = |l: &Aabb, r: &Aabb| {
            let both = l.intersection(r);
            if both.is_empty() { 0.0 } else { both.area() }
        };
        let try_spatial = cap > count && object.as_ref().is_none_or(|o| overlap(&o.4, &o.5) > OVERLAP * self.root_area);
        let spatial = if try_spatial { self.best_spatial(refs, info, cap) } else { None };
        let object_cost = object.as_ref().map_or(f32::INFINITY, |o| o.0);
        let spatial_cost = spatial.as_ref().map_or(f32::INFINITY, |s| s.cost);
        let best = object_cost.min(spatial_cost);
        if !best.is_finite() {
            return median(refs);
        }
        if fits && C_ISECT * count as f32 <= best {
            return None;
        }
        if spatial_cost < object_cost
            && let Some(h) = self.spatial_partition(refs, spatial.as_ref().expect("a spatial split"))
        {
            return Some(h);
        }
        let Some((_, axis, bin, binning, _, _)) = object else {
            return median(refs);
        };
        let part = partition(refs, axis, binning.at_most(axis, bin));
        if part.0 == 0 || part.0 == count {
            let split = median_split(refs, axis);
            return Some(halves(refs, split));
        }
        Some(halves(refs, part))
    }

    /// The bounds of the two parts of primitive `r` (bounded by `bx`) on either side of the
    /// plane `pos` on `axis`; either may be empty.
    fn clip(&self, r: &PrimRef, bx: &Aabb, axis: usize, pos: f32) -> (Aabb, Aabb) {
        let (mut l, mut h) = (Aabb::EMPTY, Aabb::EMPTY);
        match self.shapes[r.index() as usize] {
            Shape::Triangle(v) => {
                let v = v.map(|p| p.to_array());
                let mut largest = 0f32;
                for k in 0..3 {
                    let (p, q) = (v[k], v[(k + 1) % 3]);
                    largest = largest.max(p[0].abs()).max(p[1].abs()).max(p[2].abs());
                    let (pa, qa) = (p[axis], q[axis]);
                    if pa <= pos {
                        l.grow_point(p);
                    }
                    if pa >= pos {
                        h.grow_point(p);
                    }
                    if (pa < pos && pos < qa) || (qa < pos && pos < pa) {
                        let t = (pos - pa) / (qa - pa);
                        let mut x = [0.0; 3];
                        for (c, xc) in x.iter_mut().enumerate() {
                            *xc = p[c] + (q[c] - p[c]) * t;
                        }
                        x[axis] = pos;
                        l.grow_point(x);
                        h.grow_point(x);
                    }
                }
                // Rounding of the intersection points: a few ulps of the largest coordinate.
                let pad = 8.0 * f32::EPSILON * largest;
                let pad = V4([pad, pad, pad, 0.0]);
                for s in [&mut l, &mut h] {
                    if !s.is_empty() {
                        *s = Aabb { lo: s.lo.sub(pad), hi: s.hi.add(pad) };
                    }
                }
                l = l.intersection(bx);
                h = h.intersection(bx);
            }
            Shape::Sphere { .. } => {
                (l, h) = (*bx, *bx);
            }
        }
        l.hi.0[axis] = l.hi.0[axis].min(pos);
        h.lo.0[axis] = h.lo.0[axis].max(pos);
        let empty = |b: Aabb| if b.is_empty() { Aabb::EMPTY } else { b };
        (empty(l), empty(h))
    }

    /// Adds to `boxes` the bounds of the parts of `r` in the spatial bins `first ..= last` it
    /// spans on `axis` (the paper's chopping). These boxes only estimate the costs of the
    /// planes (the references of the chosen split are cut by [`Spatial::clip`]), so they need
    /// not be conservative to the ulp: a triangle's part in a bin is bounded by its vertices
    /// in the bin and its sections by the bin's two planes, each section two points (on the
    /// edge that spans the axis and on the one of the other two the plane crosses), every
    /// section computed once for the two bins it bounds.
    fn chop(&self, r: &PrimRef, axis: usize, grid: &Grid, (first, last): (usize, usize), boxes: &mut [Aabb]) {
        let rb = Aabb::of(r);
        let slab = |mut b: Aabb, i: usize| {
            if i > first {
                b.lo.0[axis] = b.lo.0[axis].max(grid.plane(i));
            }
            if i < last {
                b.hi.0[axis] = b.hi.0[axis].min(grid.plane(i + 1));
            }
            b
        };
        let Shape::Triangle(v) = self.shapes[r.index() as usize] else {
            for (i, bx) in boxes.iter_mut().enumerate().take(last + 1).skip(first) {
                *bx = bx.union(&slab(rb, i));
            }
            return;
        };
        let mut v = v.map(|p| p.to_array());
        // The vertices in order along the axis (three compare-and-swaps).
        for (i, j) in [(0, 1), (1, 2), (0, 1)] {
            if v[j][axis] < v[i][axis] {
                v.swap(i, j);
            }
        }
        let lerp = |p: [f32; 3], q: [f32; 3], x: f32| -> [f32; 3] {
            let d = q[axis] - p[axis];
            let t = if d > 0.0 { ((x - p[axis]) / d).clamp(0.0, 1.0) } else { 0.0 };
            [0, 1, 2].map(|c| p[c] + (q[c] - p[c]) * t)
        };
        let section = |x: f32| {
            let mut s = Aabb::EMPTY;
            s.grow_point(lerp(v[0], v[2], x));
            s.grow_point(if x < v[1][axis] { lerp(v[0], v[1], x) } else { lerp(v[1], v[2], x) });
            s
        };
        let mut below = Aabb::EMPTY;
        let mut next_vertex = 0;
        for (i, bx) in boxes.iter_mut().enumerate().take(last + 1).skip(first) {
            let mut part = below;
            let top = if i < last { grid.plane(i + 1) } else { f32::INFINITY };
            while next_vertex < 3 && v[next_vertex][axis] < top {
                part.grow_point(v[next_vertex]);
                next_vertex += 1;
            }
            if i < last {
                below = section(top);
                part = part.union(&below);
            }
            let part = slab(part.intersection(&rb), i);
            if !part.is_empty() {
                *bx = bx.union(&part);
            }
        }
    }

    /// The spatial bins of `refs` on `axis` (in parallel chunks for large ranges).
    fn bin_axis(&self, refs: &[PrimRef], axis: usize, grid: &Grid) -> SpatialBins {
        if refs.len() >= PARALLEL_SPATIAL {
            let (a, b) = refs.split_at(refs.len() / 2);
            let (mut x, y) = rayon::join(|| self.bin_axis(a, axis, grid), || self.bin_axis(b, axis, grid));
            for i in 0..grid.n {
                x.boxes[i] = x.boxes[i].union(&y.boxes[i]);
                x.entries[i] += y.entries[i];
                x.exits[i] += y.exits[i];
            }
            return x;
        }
        let mut bins = SpatialBins::default();
        for r in refs {
            let (first, last) = grid.span(r.lo.0[axis], r.hi.0[axis]);
            bins.entries[first] += 1;
            bins.exits[last] += 1;
            if first == last {
                bins.boxes[first] = bins.boxes[first].union(&Aabb::of(r));
            } else {
                self.chop(r, axis, grid, (first, last), &mut bins.boxes);
            }
        }
        bins
    }

    /// The cheapest spatial plane whose two sides hold at most `cap` references together.
    fn best_spatial(&self, refs: &[PrimRef], info: &Info, cap: usize) -> Option<SpatialSplit> {
        let bounds = &info.bounds;
        let area = bounds.area();
        let ext = bounds.extent();
        let mut best: Option<SpatialSplit> = None;
        let nb = spatial_bins(refs.len());
        let mut binned: [Option<(Grid, SpatialBins)>; 3] = [None, None, None];
        for (axis, &e) in ext.iter().enumerate() {
            if e <= 0.0 || !e.is_finite() {
                continue;
            }
            let grid = Grid::new(bounds.lo.0[axis], e, nb);
            binned[axis] = Some((grid, self.bin_axis(refs, axis, &grid)));
        }
        for (axis, b) in binned.iter().enumerate() {
            let Some((grid, SpatialBins { boxes, entries, exits })) = b else { continue };
            let grid = *grid;
            // Right-to-left: the right side's area·count for a split after bin `i`.
            let mut right = [(Aabb::EMPTY, 0u32); SPATIAL_BINS];
            let (mut rb, mut rn) = (Aabb::EMPTY, 0u32);
            for i in (1..nb).rev() {
                rb = rb.union(&boxes[i]);
                rn += exits[i];
                right[i - 1] = (rb, rn);
            }
            let (mut lb, mut ln) = (Aabb::EMPTY, 0u32);
            for i in 0..nb - 1 {
                lb = lb.union(&boxes[i]);
                ln += entries[i];
                let (rb, rn) = right[i];
                if ln == 0 || rn == 0 || (ln + rn) as usize > cap || lb.is_empty() || rb.is_empty() {
                    continue;
                }
                let cost = C_TRAV + C_ISECT * (lb.area() * ln as f32 + rb.area() * rn as f32) / area;
                if best.as_ref().is_none_or(|b| cost < b.cost) {
                    best =
                        Some(SpatialSplit { cost, axis, grid, bin: i, left: lb, right: rb, n_left: ln, n_right: rn });
                }
            }
        }
        best
    }

    /// Splits `refs` at the plane of `s`: references on one side go there; a straddling one
    /// is kept whole on the side where that is cheaper than cutting it (Stich et al. §4.3),
    /// else cut into its two parts. `None` (and `refs` untouched) if a side ends up empty.
    fn spatial_partition(&self, refs: &[PrimRef], s: &SpatialSplit) -> Option<Halves> {
        let axis = s.axis;
        let grid = s.grid;
        let pos = grid.plane(s.bin + 1);
        let (mut lb, mut rb) = (s.left, s.right);
        let (mut nl, mut nr) = (s.n_left as f32, s.n_right as f32);
        let mut left = Vec::with_capacity(s.n_left as usize);
        let mut right = Vec::with_capacity(s.n_right as usize);
        for r in refs {
            let (first, last) = grid.span(r.lo.0[axis], r.hi.0[axis]);
            if last <= s.bin {
                left.push(*r);
            } else if first > s.bin {
                right.push(*r);
            } else {
                let bx = Aabb::of(r);
                let cut = lb.area() * nl + rb.area() * nr;
                let all_left = lb.union(&bx).area() * nl + rb.area() * (nr - 1.0);
                let all_right = lb.area() * (nl - 1.0) + rb.union(&bx).area() * nr;
                if all_left < cut && all_left <= all_right {
                    left.push(*r);
                    lb = lb.union(&bx);
                    nr -= 1.0;
                } else if all_right < cut {
                    right.push(*r);
                    rb = rb.union(&bx);
                    nl -= 1.0;
                } else {
                    let (l, h) = self.clip(r, &bx, axis, pos);
                    if !l.is_empty() {
                        left.push(reference(&l, r.index()));
                    }
                    if !h.is_empty() {
                        right.push(reference(&h, r.index()));
                    }
                }
            }
        }
        if left.is_empty() || right.is_empty() {
            return None;
        }
        let (left_info, right_info) = (range_info(&left), range_info(&right));
        Some(Halves { left, left_info, right, right_info })
    }
}

/// The halves of `refs` split after `mid` elements, whose bounds are `left_info` and
/// `right_info`.
fn halves(refs: &mut Vec<PrimRef>, (mid, left_info, right_info): (usize, Info, Info)) -> Halves {
    let right = refs.split_off(mid);
    let left = std::mem::take(refs);
    Halves { left_info, right_info, left, right }
}
