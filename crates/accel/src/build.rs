//! The BVH builders (midpoint and binned SAH) and the collapse of the binary tree into the
//! 8-wide one.
//!
//! Primitive references are 32 bytes, two rows of four `f32` (`lo`, `hi`; the input index rides
//! in the fourth lane of `hi`), so that box unions and the bin index of a centroid are a few
//! 4-lane operations, which LLVM turns into SSE. Centroids are kept doubled (`lo + hi`), which
//! changes no split decision. Each range carries its bounds and centroid bounds: the
//! partition that splits a range accumulates those of its two halves, so every level costs
//! one binning pass and one partition pass. Large ranges are built in parallel (`rayon::join`
//! on the two halves of a split, and the root's bins in parallel chunks); below
//! [`PARALLEL_SPLIT`] primitives a range is built on one thread with an explicit work stack.
use crate::bvh::{
    BinaryNode, BuildOptions, Bvh, MAX_DEPTH, MAX_LEAF_SIZE, META_EMPTY, META_INTERIOR, META_SPHERES, Node, Prim,
    SplitMethod, WIDTH, is_sphere, pack, to_soa,
};
use crate::pages::advise_huge_pages;
use crate::shape::Shape;
use rayon::prelude::*;
use std::mem::MaybeUninit;

mod spatial;
#[cfg(test)]
pub(crate) use spatial::SPLIT_BUDGET;

/// Inputs at least this large get their references made, bounded and binned in parallel.
const PARALLEL_THRESHOLD: usize = 16 * 1024;

/// From this depth on, ranges are split at the median primitive, which halves them; so the
/// tree depth is at most `MEDIAN_DEPTH + 32 <= MAX_DEPTH` for any `u32` primitive count.
const MEDIAN_DEPTH: usize = 32;
const _: () = assert!(MEDIAN_DEPTH + 32 <= MAX_DEPTH);

/// Ranges of at least this many primitives have their two halves built in parallel.
const PARALLEL_SPLIT: usize = 4096;

/// Cost of one traversal step and of one primitive test in the binary SAH (relative units).
///
/// `C_TRAV` only decides when a range that fits in a leaf (at most [`BINARY_LEAF_SIZE`] and
/// `max_leaf_size` primitives) becomes one; the plane chosen does not depend on it. It must
/// stay below about 2.6, or the split of a range whose children are much smaller than itself loses to a leaf:
/// with `C_TRAV = 3`, the right wall and the ceiling of a Cornell box (two triangles each; the
/// range's box is the whole scene, its children's are two faces) cost
/// `3 + (0.3·2 + 0.4·2) = 4.4 > 4` split, so they became one leaf that every ray tested, and
/// the SAH tree was worse than the midpoint one on the CS184 scenes (bunny: 5.7 primitive
/// tests per diffuse ray against 2.4). At 2, a typical four-triangle range of a fine mesh
/// (children of about 0.6 of its area: `2 + 2.4 > 4`) still stays one leaf, so leaves keep
/// 2–4 primitives and the 4-wide tree about 62 bytes per triangle (`C_TRAV = 1`: 75–77 bytes,
/// for no measured speed-up on the ray sets; the 8-wide tree takes 67–69 with `C_TRAV = 2`).
///
/// These are costs per node of the binary tree; [`BvhStats::sah_cost`](crate::BvhStats) is
/// the cost of the collapsed 8-wide tree with unit weights, a different figure.
const C_TRAV: f32 = 2.0;
const C_ISECT: f32 = 1.0;

/// Four `f32` lanes; the operations are written lane by lane so that they vectorise.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(16))]
struct V4([f32; 4]);

impl V4 {
    const INF: V4 = V4([f32::INFINITY; 4]);
    const NEG_INF: V4 = V4([f32::NEG_INFINITY; 4]);
}

#[cfg(target_arch = "x86_64")]
macro_rules! v4_op {
    ($name:ident, $intr:ident, $op:tt) => {
        #[inline(always)]
        fn $name(self, o: V4) -> V4 {
            use std::arch::x86_64::*;
            // SAFETY: SSE is part of the x86-64 baseline; `V4` is 16-byte aligned.
            unsafe {
                let r = $intr(_mm_load_ps(self.0.as_ptr()), _mm_load_ps(o.0.as_ptr()));
                let mut out = V4([0.0; 4]);
                _mm_store_ps(out.0.as_mut_ptr(), r);
                out
            }
        }
    };
}

#[cfg(not(target_arch = "x86_64"))]
macro_rules! v4_op {
    ($name:ident, $intr:ident, $op:tt) => {
        #[inline(always)]
        fn $name(self, o: V4) -> V4 {
            let (a, b) = (self.0, o.0);
            V4([0, 1, 2, 3].map(|i| v4_op!(@ $op a[i], b[i])))
        }
    };
    (@ min $a:expr, $b:expr) => { if $a < $b { $a } else { $b } };
    (@ max $a:expr, $b:expr) => { if $a > $b { $a } else { $b } };
    (@ + $a:expr, $b:expr) => { $a + $b };
    (@ - $a:expr, $b:expr) => { $a - $b };
    (@ * $a:expr, $b:expr) => { $a * $b };
}

/// Lane-wise operations (SSE on x86-64, where `minps`/`maxps` return the second operand when
/// either is `NaN`, as the portable `if a < b { a } else { b }` does).
impl V4 {
    v4_op!(min, _mm_min_ps, min);
    v4_op!(max, _mm_max_ps, max);
    v4_op!(add, _mm_add_ps, +);
    v4_op!(sub, _mm_sub_ps, -);
    v4_op!(mul, _mm_mul_ps, *);

    /// The first three lanes (the fourth set to 0), by a bitwise mask: no floating-point
    /// operation reads the fourth lane, which may hold an index's bits (a subnormal float).
    #[inline(always)]
    fn xyz(self) -> V4 {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::x86_64::*;
            // SAFETY: SSE2 is part of the x86-64 baseline; `V4` is 16-byte aligned.
            unsafe {
                let m = _mm_castsi128_ps(_mm_setr_epi32(-1, -1, -1, 0));
                let r = _mm_and_ps(_mm_load_ps(self.0.as_ptr()), m);
                let mut out = V4([0.0; 4]);
                _mm_store_ps(out.0.as_mut_ptr(), r);
                out
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        V4([self.0[0], self.0[1], self.0[2], 0.0])
    }

    /// The lanes truncated to integers (each must be in `0 .. 2^31`).
    #[inline(always)]
    fn to_indices(self) -> [u32; 4] {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::x86_64::*;
            let mut out = [0u32; 4];
            // SAFETY: SSE2 is part of the x86-64 baseline; unaligned store into a local array.
            unsafe { _mm_storeu_si128(out.as_mut_ptr().cast(), _mm_cvttps_epi32(_mm_load_ps(self.0.as_ptr()))) };
            out
        }
        #[cfg(not(target_arch = "x86_64"))]
        self.0.map(|x| x as u32)
    }
}

/// A primitive as the builder sees it: its box, and its input index in the fourth lane of `hi`.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(16))]
struct PrimRef {
    lo: V4,
    hi: V4,
}

impl PrimRef {
    #[inline(always)]
    fn index(&self) -> u32 {
        self.hi.0[3].to_bits()
    }

    /// Twice the centroid of the box (fourth lane 0). The index lane of `hi` is masked off
    /// before the sum: adding its bits as a float would be arithmetic on a subnormal, which
    /// some CPUs run slowly.
    #[inline(always)]
    fn centroid2(&self) -> V4 {
        self.lo.add(self.hi.xyz())
    }
}

/// An axis-aligned box in two rows (the fourth lanes are ignored).
#[derive(Clone, Copy, Debug)]
struct Aabb {
    lo: V4,
    hi: V4,
}

impl Aabb {
    const EMPTY: Aabb = Aabb { lo: V4::INF, hi: V4::NEG_INF };

    #[inline(always)]
    fn grow(&mut self, lo: V4, hi: V4) {
        self.lo = self.lo.min(lo);
        self.hi = self.hi.max(hi);
    }

    #[inline(always)]
    fn union(self, o: &Aabb) -> Aabb {
        Aabb { lo: self.lo.min(o.lo), hi: self.hi.max(o.hi) }
    }

    /// Surface area (0 for an empty box).
    #[inline(always)]
    fn area(&self) -> f32 {
        let e = self.hi.sub(self.lo).0;
        if e[0] < 0.0 {
            return 0.0;
        }
        2.0 * (e[0] * e[1] + e[1] * e[2] + e[2] * e[0])
    }

    #[inline(always)]
    fn extent(&self) -> [f32; 3] {
        let e = self.hi.sub(self.lo).0;
        [e[0], e[1], e[2]]
    }

    fn max_axis(&self) -> usize {
        let e = self.extent();
        if e[0] > e[1] && e[0] > e[2] {
            0
        } else if e[1] > e[2] {
            1
        } else {
            2
        }
    }
}

/// The bounds of a range and of its (doubled) centroids.
#[derive(Clone, Copy, Debug)]
struct Info {
    bounds: Aabb,
    centroids: Aabb,
}

impl Info {
    const EMPTY: Info = Info { bounds: Aabb::EMPTY, centroids: Aabb::EMPTY };

    #[inline(always)]
    fn add(&mut self, p: &PrimRef) {
        self.add_with_centroid(p, p.centroid2());
    }

    /// [`Info::add`] with `p`'s (doubled) centroid `c` already computed.
    #[inline(always)]
    fn add_with_centroid(&mut self, p: &PrimRef, c: V4) {
        self.bounds.grow(p.lo, p.hi);
        self.centroids.grow(c, c);
    }

    fn union(self, o: &Info) -> Info {
        Info { bounds: self.bounds.union(&o.bounds), centroids: self.centroids.union(&o.centroids) }
    }
}

fn range_info(range: &[PrimRef]) -> Info {
    let mut info = Info::EMPTY;
    for p in range {
        info.add(p);
    }
    info
}

/// A range of `refs` still to be turned into a subtree.
struct Task {
    start: usize,
    end: usize,
    depth: usize,
    info: Info,
    /// The node (index in the task's output) whose `offset` (second child) must be set to
    /// this subtree's root.
    parent: Option<usize>,
}

/// Per-range constants of the binning: the bin of a (doubled) centroid on each axis.
#[derive(Clone, Copy)]
struct Binning {
    c_min: V4,
    /// `bins / extent` on axes with a positive extent, 0 on the others (everything in bin 0).
    scale: V4,
    /// `bins − 1` in every lane.
    last: V4,
    /// Bins per axis.
    n: usize,
}

impl Binning {
    fn new(centroids: &Aabb, bins: usize) -> Binning {
        let e = centroids.extent();
        let s = |a: usize| if e[a] > 0.0 { bins as f32 / e[a] } else { 0.0 };
        Binning { c_min: centroids.lo, scale: V4([s(0), s(1), s(2), 0.0]), last: V4([(bins - 1) as f32; 4]), n: bins }
    }

    /// The bin of `p` on each axis, as floats in `0 ..= bins − 1` (clamped; a `NaN` goes to
    /// 0) whose integer part is the bin. Used for binning and for the partition, so both
    /// agree exactly.
    #[inline(always)]
    fn bins(&self, p: &PrimRef) -> V4 {
        let f = p.centroid2().sub(self.c_min).mul(self.scale);
        // `max` with the zero second sends NaN to 0, like a saturating cast.
        let f = f.max(V4([0.0; 4]));
        f.min(self.last)
    }

    /// The test of whether a (doubled) centroid's coordinate on `axis` has its bin at most
    /// `last`, a split bin of the sweep (`last + 1 < bins`), exactly as [`Binning::bins`]
    /// places it: compared as floats, with no conversion (for `f ≥ 0`, `trunc(f) ≤ last`
    /// exactly when `f < last + 1`), on that axis alone. The clamping of `bins` cannot change
    /// the answer: below 0 (or `NaN`, sent to 0) is at most `last`, and the clamp at
    /// `bins − 1 ≥ last + 1` keeps larger values above it; so it is `!(f ≥ last + 1)` with
    /// the same `f` (`f < last + 1` or `NaN`). The constants are read out once, for the
    /// partition's loop.
    #[inline(always)]
    fn at_most(&self, axis: usize, last: usize) -> impl Fn(f32) -> bool {
        debug_assert!(last + 1 < self.n);
        let (c_min, scale, bound) = (self.c_min.0[axis], self.scale.0[axis], (last + 1) as f32);
        move |c| {
            let f = (c - c_min) * scale;
            f < bound || f.is_nan()
        }
    }
}

/// Ranges of at least this many primitives are binned into two sets of bins ([`Bins::fill`]).
const TWO_SETS: usize = 32;

/// SAH bins: `3 × bins` boxes and counts, bin-major (`boxes[3·i + axis]` is bin `i` of
/// `axis`; `counts[i]` holds the counts of bin `i` on the three axes, the fourth lane 0), so
/// that the sweep reads the three axes' bin `i` together.
#[derive(Clone)]
struct Bins {
    boxes: Vec<Aabb>,
    counts: Vec<[u32; 4]>,
}

impl Bins {
    fn new(n: usize) -> Bins {
        Bins { boxes: vec![Aabb::EMPTY; 3 * n], counts: vec![[0; 4]; n] }
    }

    /// Empties the first `nb` bins of each axis (the ones used with `nb` bins per axis).
    fn clear(&mut self, nb: usize) {
        self.boxes[..3 * nb].fill(Aabb::EMPTY);
        self.counts[..nb].fill([0; 4]);
    }

    #[inline(always)]
    fn add(&mut self, p: &PrimRef, binning: &Binning) {
        let nb = binning.n;
        debug_assert!(self.boxes.len() >= 3 * nb && self.counts.len() >= nb);
        let b = binning.bins(p).to_indices();
        for (axis, &bin) in b.iter().take(3).enumerate() {
            let bin = bin as usize;
            debug_assert!(bin < nb);
            // SAFETY: `Binning::bins` clamps every lane to `0 ..= nb − 1`, so `bin < nb` and
            // `3·bin + axis < 3·nb`; the arrays hold at least `nb` bins (`Bins::new` with at
            // least `nb`).
            unsafe {
                self.boxes.get_unchecked_mut(3 * bin + axis).grow(p.lo, p.hi);
                self.counts.get_unchecked_mut(bin)[axis] += 1;
            }
        }
    }

    /// Bins `range` into these (cleared) bins.
    ///
    /// Neighbouring primitives tend to fall into the same bin (a range is spatially coherent
    /// after the partitions above it), and then each update of a bin waits for the previous
    /// one to be stored. So ranges of at least [`TWO_SETS`] primitives alternate between these
    /// bins and `alt`, two independent chains, merged at the end. Unions and counts are exact,
    /// so the bins, and the tree, are the same.
    fn fill(&mut self, range: &[PrimRef], binning: &Binning, alt: &mut Bins) {
        if range.len() < TWO_SETS {
            for p in range {
                self.add(p, binning);
            }
            return;
        }
        let nb = binning.n;
        alt.clear(nb);
        let (pairs, last) = range.as_chunks::<2>();
        if let [last] = last {
            self.add(last, binning);
        }
        for [a, b] in pairs {
            self.add(a, binning);
            alt.add(b, binning);
        }
        for (a, b) in self.boxes[..3 * nb].iter_mut().zip(&alt.boxes[..3 * nb]) {
            *a = a.union(b);
        }
        for (a, b) in self.counts[..nb].iter_mut().zip(&alt.counts[..nb]) {
            for (x, y) in a.iter_mut().zip(b) {
                *x += y;
            }
        }
    }

    fn merge(mut self, o: &Bins) -> Bins {
        for (a, b) in self.boxes.iter_mut().zip(&o.boxes) {
            *a = a.union(b);
        }
        for (a, b) in self.counts.iter_mut().zip(&o.counts) {
            for (x, y) in a.iter_mut().zip(b) {
                *x += y;
            }
        }
        self
    }
}

/// Ranges of at most this many primitives that fit in a leaf are not binned: every split into
/// two non-empty sets is tried ([`exact_split`]).
const EXACT_SPLIT: usize = 4;

/// The SAH decision for a small range (2 ..= [`EXACT_SPLIT`] primitives that fit in a leaf)
/// by trying every split into two non-empty sets (1, 3 or 7 of them), not only those that a
/// plane between bins makes: the least cost of the binned build's formula, the first in the
/// order of the subsets' bit masks winning ties, and a leaf unless a split is cheaper.
/// Cheaper than filling and sweeping bins (a third of the decisions on the dragon), and never
/// a worse choice than the bins would make. The chosen first set is moved to the front, its
/// primitives and those of the second keeping their order.
fn exact_split(range: &mut [PrimRef], info: &Info) -> Decision {
    /// The number of set bits of each 4-bit mask, as a float.
    const SIZE: [f32; 16] = [0., 1., 1., 2., 1., 2., 2., 3., 1., 2., 2., 3., 2., 3., 3., 4.];
    let n = range.len();
    debug_assert!((2..=EXACT_SPLIT).contains(&n));
    let area = info.bounds.area();
    // Positive and finite (`is_finite` compiles to a long test of the bits here).
    if !(area > 0.0 && area < f32::INFINITY) {
        return Decision::Leaf;
    }
    let full = (1usize << n) - 1;
    // The area of every subset's box (bit `i`: primitive `i`), each box the union of a smaller
    // subset's and its lowest member's.
    let mut boxes = [Aabb::EMPTY; 1 << EXACT_SPLIT];
    let mut areas = [0f32; 1 << EXACT_SPLIT];
    for m in 1..=full {
        let p = &range[m.trailing_zeros() as usize];
        let mut b = boxes[m & (m - 1)];
        b.grow(p.lo, p.hi);
        boxes[m] = b;
        areas[m] = b.area();
    }
    // The first set holds primitive 0, so each split is seen once; the least sum of area
    // times count over the two sides (the cost formula's only varying part).
    let mut best = (f32::INFINITY, 0usize);
    for m in (1..full).step_by(2) {
        let rest = full ^ m;
        let sides = areas[m] * SIZE[m] + areas[rest] * SIZE[rest];
        if sides < best.0 {
            best = (sides, m);
        }
    }
    let (sides, m) = best;
    // (`sides` is finite, or infinite when no split was cheaper than infinity: a leaf.)
    if C_TRAV + C_ISECT * sides / area >= C_ISECT * n as f32 {
        return Decision::Leaf;
    }
    let mut ordered = [range[0]; EXACT_SPLIT];
    let mut k = 0;
    for want in [true, false] {
        for (i, p) in range.iter().enumerate() {
            if (m >> i & 1 == 1) == want {
                ordered[k] = *p;
                k += 1;
            }
        }
    }
    range.copy_from_slice(&ordered[..n]);
    let mid = m.count_ones() as usize;
    Decision::Split { mid, left: range_info(&range[..mid]), right: range_info(&range[mid..]) }
}

/// Two-sided in-place partition: moves the elements whose (doubled) centroid's coordinate on
/// `axis` satisfies `pred` to the front and returns how many there are, with the bounds of
/// both sides. Each element's centroid is computed once, for its side's bounds; the
/// predicate's coordinate is the same sum `lo + hi` of that axis, read as a scalar.
fn partition(range: &mut [PrimRef], axis: usize, pred: impl Fn(f32) -> bool) -> (usize, Info, Info) {
    debug_assert!(axis < 3);
    let pred = |p: &PrimRef| pred(p.lo.0[axis] + p.hi.0[axis]);
    let (mut left, mut right) = (Info::EMPTY, Info::EMPTY);
    let (mut i, mut j) = (0, range.len());
    loop {
        // The first element from the left that goes right, and its centroid.
        let mut goes_right = V4::INF;
        while i < j {
            let c = range[i].centroid2();
            if !pred(&range[i]) {
                goes_right = c;
                break;
            }
            left.add_with_centroid(&range[i], c);
            i += 1;
        }
        // The first element from the right that goes left.
        let mut goes_left = V4::INF;
        while i < j {
            let c = range[j - 1].centroid2();
            if pred(&range[j - 1]) {
                goes_left = c;
                break;
            }
            right.add_with_centroid(&range[j - 1], c);
            j -= 1;
        }
        if i >= j {
            break;
        }
        // `range[i]` goes right and `range[j − 1]` left.
        range.swap(i, j - 1);
        left.add_with_centroid(&range[i], goes_left);
        right.add_with_centroid(&range[j - 1], goes_right);
        i += 1;
        j -= 1;
    }
    (i, left, right)
}

/// Splits at the median element along `axis`; always yields two non-empty halves.
fn median_split(range: &mut [PrimRef], axis: usize) -> (usize, Info, Info) {
    let mid = range.len() / 2;
    range.select_nth_unstable_by(mid, |a, b| a.centroid2().0[axis].total_cmp(&b.centroid2().0[axis]));
    (mid, range_info(&range[..mid]), range_info(&range[mid..]))
}

struct Builder {
    max_leaf: usize,
    split: SplitMethod,
    bins: usize,
    /// Scratch for the SAH bins, and the right-to-left sweep costs.
    scratch: Bins,
    /// The second set of bins of [`Bins::fill`].
    scratch_alt: Bins,
    right_cost: Vec<V4>,
}

/// The decision for one range.
enum Decision {
    Leaf,
    /// Split after `mid` elements (the range has been partitioned); the halves' bounds.
    Split {
        mid: usize,
        left: Info,
        right: Info,
    },
}

impl Decision {
    fn split((mid, left, right): (usize, Info, Info)) -> Decision {
        Decision::Split { mid, left, right }
    }
}

impl Builder {
    /// Bins per axis for a range of `count` primitives: fewer for small ranges, where the
    /// constant cost of the sweep over the bins dominates.
    fn bins_for(&self, count: usize) -> usize {
        self.bins.min(count.max(4))
    }

    /// A builder with the same settings and its own scratch space.
    fn fresh(&self) -> Builder {
        Builder {
            max_leaf: self.max_leaf,
            split: self.split,
            bins: self.bins,
            scratch: Bins::new(self.bins),
            scratch_alt: Bins::new(self.bins),
            right_cost: vec![V4([0.0; 4]); self.bins],
        }
    }

    /// Decides how to treat `range`; `bins`, when given, are its SAH bins already filled
    /// (the parallel root level).
    fn decide(&mut self, range: &mut [PrimRef], info: &Info, depth: usize, bins: Option<&Bins>) -> Decision {
        let count = range.len();
        if count == 1 {
            return Decision::Leaf;
        }
        let fits = count <= self.max_leaf;
        let centroids = &info.centroids;
        let axis = centroids.max_axis();
        let ext = centroids.extent();
        // All centroids coincide (or the tree is getting deep): no plane separates anything.
        if ext[axis] <= 0.0 || depth >= MEDIAN_DEPTH {
            return if fits { Decision::Leaf } else { Decision::split(median_split(range, axis)) };
        }
        match self.split {
            SplitMethod::Midpoint => {
                if fits {
                    return Decision::Leaf;
                }
                let plane = 0.5 * (centroids.lo.0[axis] + centroids.hi.0[axis]);
                let part = partition(range, axis, |c| c < plane);
                if part.0 == 0 || part.0 == count {
                    return Decision::split(median_split(range, axis));
                }
                Decision::split(part)
            }
            SplitMethod::Sah | SplitMethod::Sbvh => {
                // Cheaper than any split (which costs at least `C_TRAV`): a leaf, no binning.
                if fits && C_ISECT * count as f32 <= C_TRAV {
                    return Decision::Leaf;
                }
                if fits && count <= EXACT_SPLIT {
                    return exact_split(range, info);
                }
                let binning = Binning::new(centroids, self.bins_for(count));
                let Some((cost, axis, bin)) = self.best_sah_split(range, info, &binning, bins) else {
                    return if fits { Decision::Leaf } else { Decision::split(median_split(range, axis)) };
                };
                if fits && C_ISECT * count as f32 <= cost {
                    return Decision::Leaf;
                }
                let part = partition(range, axis, binning.at_most(axis, bin));
                if part.0 == 0 || part.0 == count {
                    return Decision::split(median_split(range, axis));
                }
                Decision::split(part)
            }
        }
    }

    /// Bins the centroids on all three axes (or uses `filled`) and returns the cheapest split
    /// as `(cost, axis, last bin of the left side)`, with
    /// `cost = C_trav + Σ_child SA(child)/SA(parent)·N(child)·C_isect`.
    fn best_sah_split(
        &mut self,
        range: &[PrimRef],
        info: &Info,
        binning: &Binning,
        filled: Option<&Bins>,
    ) -> Option<(f32, usize, usize)> {
        let area = info.bounds.area();
        if !(area > 0.0 && area.is_finite()) {
            return None;
        }
        let nb = binning.n;
        let bins = match filled {
            Some(b) => b,
            None => {
                self.scratch.clear(nb);
                self.scratch.fill(range, binning, &mut self.scratch_alt);
                &self.scratch
            }
        };
        let ext = info.centroids.extent();
        #[cfg(target_arch = "x86_64")]
        {
            // SAFETY: SSE2 is part of the x86-64 baseline.
            unsafe { sweep_sse(bins, nb, ext, area, &mut self.right_cost) }
        }
        #[cfg(not(target_arch = "x86_64"))]
        sweep_scalar(bins, nb, ext, area, &mut self.right_cost)
    }
}

/// The SAH sweep over filled bins: the cheapest split as `(cost, axis, last bin of the left
/// side)`, axis by axis and bin by bin, the first of equal costs winning; axes whose centroid
/// extent `ext` is not positive are skipped. `right_cost` is scratch of `nb` or more entries
/// (lane `axis` of entry `i`: the right side's cost of a split after bin `i`). The
/// definition the SSE sweep is tested against (and the sweep on other CPUs).
#[cfg_attr(target_arch = "x86_64", allow(dead_code))]
fn sweep_scalar(
    bins: &Bins,
    nb: usize,
    ext: [f32; 3],
    area: f32,
    right_cost: &mut [V4],
) -> Option<(f32, usize, usize)> {
    let inv_area = 1.0 / area;
    let mut best: Option<(f32, usize, usize)> = None;
    for (axis, &e) in ext.iter().enumerate() {
        if e <= 0.0 {
            continue;
        }
        let boxes = |i: usize| &bins.boxes[3 * i + axis];
        let counts = |i: usize| bins.counts[i][axis];
        // right_cost[i] = SA(bins i+1..) · N(bins i+1..), for splits after bin i.
        let (mut rb, mut rn) = (Aabb::EMPTY, 0u32);
        for i in (1..nb).rev() {
            rb = rb.union(boxes(i));
            rn += counts(i);
            right_cost[i - 1].0[axis] = if rn > 0 { rb.area() * rn as f32 } else { f32::NAN };
        }
        let (mut lb, mut ln) = (Aabb::EMPTY, 0u32);
        for (i, rc) in right_cost.iter().enumerate().take(nb - 1) {
            lb = lb.union(boxes(i));
            ln += counts(i);
            let right = rc.0[axis];
            if ln == 0 || right.is_nan() {
                continue;
            }
            let cost = C_TRAV + C_ISECT * (lb.area() * ln as f32 + right) * inv_area;
            if best.is_none_or(|(c, _, _)| cost < c) {
                best = Some((cost, axis, i));
            }
        }
    }
    best
}

/// [`sweep_scalar`] with the three axes in the lanes of SSE registers: the same operations
/// in the same order on each lane (the areas of the three axes' boxes from one transposition
/// of their extents), so the same costs to the bit and the same winner.
///
/// # Safety
/// SSE2 must be available (it is on every x86-64 CPU).
#[cfg(target_arch = "x86_64")]
#[inline]
unsafe fn sweep_sse(bins: &Bins, nb: usize, ext: [f32; 3], area: f32, right: &mut [V4]) -> Option<(f32, usize, usize)> {
    use std::arch::x86_64::*;
    /// The surface areas of the three boxes (lanes 0–2; 0 for an empty box), as
    /// [`Aabb::area`] computes each.
    #[inline(always)]
    unsafe fn areas(b: &[Aabb; 3]) -> __m128 {
        // SAFETY: SSE is baseline; `V4` is 16-byte aligned.
        unsafe {
            let d = |b: &Aabb| _mm_sub_ps(_mm_load_ps(b.hi.0.as_ptr()), _mm_load_ps(b.lo.0.as_ptr()));
            let (dx, dy, dz) = (d(&b[0]), d(&b[1]), d(&b[2]));
            // Rows of the extents: x = [dx.x, dy.x, dz.x, ·], and so on.
            let xy_lo = _mm_unpacklo_ps(dx, dy); // dx.x dy.x dx.y dy.y
            let xy_hi = _mm_unpackhi_ps(dx, dy); // dx.z dy.z · ·
            let z_lo = _mm_unpacklo_ps(dz, dz); // dz.x dz.x dz.y dz.y
            let z_hi = _mm_unpackhi_ps(dz, dz); // dz.z dz.z · ·
            let x = _mm_movelh_ps(xy_lo, z_lo);
            let y = _mm_movehl_ps(z_lo, xy_lo);
            let z = _mm_movelh_ps(xy_hi, z_hi);
            let a = _mm_add_ps(_mm_add_ps(_mm_mul_ps(x, y), _mm_mul_ps(y, z)), _mm_mul_ps(z, x));
            let a = _mm_mul_ps(_mm_set1_ps(2.0), a);
            // An empty box has a negative extent: area 0.
            _mm_andnot_ps(_mm_cmplt_ps(x, _mm_setzero_ps()), a)
        }
    }
    debug_assert!(right.len() >= nb && bins.counts.len() >= nb);
    // SAFETY (whole body): SSE2 is baseline; `V4` is 16-byte aligned; loads of `[u32; 4]`
    // are unaligned loads.
    unsafe {
        let count = |i: usize| _mm_loadu_si128(bins.counts[i].as_ptr().cast());
        let nan = _mm_set1_ps(f32::NAN);
        let zero = _mm_setzero_si128();
        let mut rb = [Aabb::EMPTY; 3];
        let mut rn = zero;
        for i in (1..nb).rev() {
            for (a, b) in rb.iter_mut().enumerate() {
                *b = b.union(&bins.boxes[3 * i + a]);
            }
            rn = _mm_add_epi32(rn, count(i));
            let cost = _mm_mul_ps(areas(&rb), _mm_cvtepi32_ps(rn));
            // `rn > 0` (counts stay below 2^31); NaN marks an empty right side.
            let empty = _mm_castsi128_ps(_mm_cmpeq_epi32(rn, zero));
            let r = _mm_or_ps(_mm_andnot_ps(empty, cost), _mm_and_ps(empty, nan));
            _mm_store_ps(right[i - 1].0.as_mut_ptr(), r);
        }
        let inv_area = _mm_set1_ps(1.0 / area);
        let axis_ok = _mm_castsi128_ps(_mm_setr_epi32(
            -i32::from(ext[0] > 0.0),
            -i32::from(ext[1] > 0.0),
            -i32::from(ext[2] > 0.0),
            0,
        ));
        let mut best_cost = _mm_setzero_ps();
        let mut best_bin = zero;
        let mut has = _mm_setzero_ps();
        let mut lb = [Aabb::EMPTY; 3];
        let mut ln = zero;
        for (i, r) in right.iter().enumerate().take(nb - 1) {
            let r = _mm_load_ps(r.0.as_ptr());
            for (a, b) in lb.iter_mut().enumerate() {
                *b = b.union(&bins.boxes[3 * i + a]);
            }
            ln = _mm_add_epi32(ln, count(i));
            let l = _mm_mul_ps(areas(&lb), _mm_cvtepi32_ps(ln));
            let cost = _mm_add_ps(
                _mm_set1_ps(C_TRAV),
                _mm_mul_ps(_mm_mul_ps(_mm_set1_ps(C_ISECT), _mm_add_ps(l, r)), inv_area),
            );
            // A candidate: the axis is binned, the left side is not empty, the right side is
            // not empty (not NaN); taken when it is the lane's first or cheaper than its best.
            let valid = _mm_and_ps(
                _mm_and_ps(axis_ok, _mm_cmpord_ps(r, r)),
                _mm_castsi128_ps(_mm_xor_si128(_mm_cmpeq_epi32(ln, zero), _mm_set1_epi32(-1))),
            );
            let take = _mm_and_ps(valid, _mm_or_ps(_mm_cmplt_ps(cost, best_cost), _mm_andnot_ps(has, valid)));
            best_cost = _mm_or_ps(_mm_and_ps(take, cost), _mm_andnot_ps(take, best_cost));
            let take_i = _mm_castps_si128(take);
            best_bin =
                _mm_or_si128(_mm_and_si128(take_i, _mm_set1_epi32(i as i32)), _mm_andnot_si128(take_i, best_bin));
            has = _mm_or_ps(has, valid);
        }
        let (mut c, mut b) = ([0f32; 4], [0u32; 4]);
        _mm_storeu_ps(c.as_mut_ptr(), best_cost);
        _mm_storeu_si128(b.as_mut_ptr().cast(), best_bin);
        let has = _mm_movemask_ps(has);
        let mut best: Option<(f32, usize, usize)> = None;
        for axis in 0..3 {
            if has & (1 << axis) != 0 && best.is_none_or(|(cost, _, _)| c[axis] < cost) {
                best = Some((c[axis], axis, b[axis] as usize));
            }
        }
        best
    }
}

fn node(bounds: &Aabb, offset: u32, count: u16) -> BinaryNode {
    BinaryNode {
        min: [bounds.lo.0[0], bounds.lo.0[1], bounds.lo.0[2]],
        offset,
        max: [bounds.hi.0[0], bounds.hi.0[1], bounds.hi.0[2]],
        count,
        _pad: 0,
    }
}

/// The SAH bins of a large range, filled in parallel chunks.
fn par_bins(cfg: &Builder, range: &[PrimRef], info: &Info) -> Option<Bins> {
    if cfg.split == SplitMethod::Midpoint || range.len() < PARALLEL_THRESHOLD || range.len() <= cfg.max_leaf {
        return None;
    }
    let nb = cfg.bins_for(range.len());
    let binning = Binning::new(&info.centroids, nb);
    Some(
        range
            .par_chunks(PARALLEL_THRESHOLD / 2)
            .map(|c| {
                let mut b = Bins::new(nb);
                b.fill(c, &binning, &mut Bins::new(nb));
                b
            })
            .reduce(|| Bins::new(nb), |a, b| a.merge(&b)),
    )
}

/// Builds the binary subtree over `refs` (which start at `base` in the leaf order) into
/// `out`, depth-first with relative second-child offsets; `out` holds `2·refs.len() − 1`
/// nodes, the most a subtree of that many primitives can have. Splits the range here and
/// builds both halves in parallel while it is large, each into its own part of `out` (the
/// left half's `2·mid − 1` nodes after this one, the right half's after those), so nothing
/// is copied or reallocated; parts a subtree leaves unused are gaps that no offset reaches.
/// Small ranges are built with an explicit stack.
fn build_range(cfg: &Builder, refs: &mut [PrimRef], base: usize, depth: usize, info: Info, out: &mut [BinaryNode]) {
    debug_assert_eq!(out.len(), 2 * refs.len() - 1);
    if refs.len() < PARALLEL_SPLIT {
        build_serial(cfg, refs, base, depth, info, out);
        return;
    }
    let mut builder = cfg.fresh();
    let bins = par_bins(cfg, refs, &info);
    match builder.decide(refs, &info, depth, bins.as_ref()) {
        Decision::Leaf => out[0] = node(&info.bounds, base as u32, refs.len() as u16),
        Decision::Split { mid, left, right } => {
            out[0] = node(&info.bounds, (2 * mid) as u32, 0);
            let (l_refs, r_refs) = refs.split_at_mut(mid);
            let (l_out, r_out) = out[1..].split_at_mut(2 * mid - 1);
            rayon::join(
                || build_range(cfg, l_refs, base, depth + 1, left, l_out),
                || build_range(cfg, r_refs, base + mid, depth + 1, right, r_out),
            );
        }
    }
}

/// The single-threaded builder: an explicit stack of ranges, the nodes written to `out`
/// (which has room for `2·refs.len() − 1`) one after the other.
fn build_serial(cfg: &Builder, refs: &mut [PrimRef], base: usize, depth: usize, info: Info, out: &mut [BinaryNode]) {
    let mut builder = cfg.fresh();
    let mut len = 0;
    let mut work = vec![Task { start: 0, end: refs.len(), depth, info, parent: None }];
    while let Some(task) = work.pop() {
        let index = len;
        if let Some(parent) = task.parent {
            out[parent].offset = (index - parent) as u32;
        }
        let range = &mut refs[task.start..task.end];
        match builder.decide(range, &task.info, task.depth, None) {
            Decision::Leaf => {
                debug_assert!(range.len() <= MAX_LEAF_SIZE);
                out[index] = node(&task.info.bounds, (base + task.start) as u32, range.len() as u16);
                len += 1;
            }
            Decision::Split { mid, left, right } => {
                out[index] = node(&task.info.bounds, 0, 0);
                len += 1;
                let split = task.start + mid;
                let depth = task.depth + 1;
                // The second child is built later and patches `offset`; the first child is
                // popped next, so it lands at `index + 1`.
                work.push(Task { start: split, end: task.end, depth, info: right, parent: Some(index) });
                work.push(Task { start: task.start, end: split, depth, info: left, parent: None });
            }
        }
    }
}

/// The most primitives in a leaf of the binary tree (fewer when [`BuildOptions::max_leaf_size`]
/// is smaller). The collapse merges binary leaves into the 8-wide tree's leaves of up to
/// `max_leaf_size` where its cost model finds that cheaper. Letting the binary SAH make leaves
/// of up to eight instead (it prices each primitive of a leaf alike) put the Cornell box's six
/// wall triangles into one leaf at the root, which every ray tested: CBbunny's shadow rays took
/// 1.5× the time.
const BINARY_LEAF_SIZE: usize = 4;

/// Cost of testing the eight child boxes of one 8-wide node, in the collapse's cost model
/// (the binary build has its own constants). Tuned on the ray sets of `benches/embree` under
/// callgrind: from 0.6 to 1 the trees hardly change; at 2 the Cornell box's walls join the
/// bunny's leaves and CBbunny's shadow rays cost 1.5×.
pub(crate) const NODE_COST: f32 = 1.0;
/// Cost of a group of up to four triangles of a leaf (one four-lane watertight test; a group of
/// [`GROUP`](crate::bvh::GROUP) with at most four lanes used takes that test on every path).
const LEAF_GROUP_COST: f32 = 1.0;
/// Cost of a group of five to eight triangles (one eight-lane test on the AVX2 and AVX-512
/// paths, two four-lane tests on the baseline path). More than the four-lane test's: its loads
/// span twice the bytes. With the bound [`WIDE_LEAF_SPREAD`], 1.0, 1.2 and 1.5 give the
/// benchmark ray sets the same instructions within 1 % under callgrind; without it, at 1.2 the
/// Cornell box's walls in CBbunny became one leaf at the root, which every ray tested (shadow
/// rays: +41 % instructions).
const LEAF_WIDE_GROUP_COST: f32 = 1.5;
/// A leaf of more than four primitives is made only where its box's surface area is at most
/// this many times that of the largest binary leaf it merges. The SAH prices a leaf by the
/// chance that a ray from outside enters its box; rays that start inside a room enter the box
/// of a leaf made of its walls every time, but those of the walls apart only where they end.
/// Without this bound the four walls of the structure tests' room (two triangles each, boxes
/// of 0.3 of the room's area) became one leaf of the room's whole area, and the primitives
/// tested per ray tripled (2.8 → 9.7); the meshes' wide leaves, whose binary leaves overlap,
/// stay within it.
const WIDE_LEAF_SPREAD: f32 = 2.0;
/// Cost of each primitive of a leaf on top of its group's (so that of two leaves of equal
/// cost otherwise the one with fewer primitives wins).
const LEAF_PRIM_COST: f32 = 0.05;

/// The collapse's cost of a leaf of `count` primitives, per unit of relative area.
pub(crate) fn leaf_cost(count: u32) -> f32 {
    let group = crate::bvh::GROUP as u32;
    let group_cost = |lanes: u32| match lanes {
        0 => 0.0,
        1..=4 => LEAF_GROUP_COST,
        _ => LEAF_WIDE_GROUP_COST,
    };
    (count / group) as f32 * LEAF_WIDE_GROUP_COST + group_cost(count % group) + LEAF_PRIM_COST * count as f32
}

/// How the collapse represents a binary subtree given `i` slots of an 8-wide node.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Choice {
    /// One slot: a leaf of all the subtree's primitives.
    Leaf,
    /// One slot: an 8-wide interior node, its eight slots shared between the two binary
    /// children as by `Choice::Split(k)` with eight slots.
    Interior(u8),
    /// As with one slot fewer.
    Fewer,
    /// `k` slots to the first binary child, `i − k` to the second.
    Split(u8),
}

impl Choice {
    /// One byte for the tables (`Fewer` is 0, so a zeroed table says `Fewer` everywhere).
    #[inline]
    fn encode(self) -> u8 {
        match self {
            Choice::Fewer => 0,
            Choice::Leaf => 1,
            Choice::Interior(k) => 1 + k,
            Choice::Split(k) => 9 + k,
        }
    }

    #[inline]
    fn decode(b: u8) -> Choice {
        match b {
            0 => Choice::Fewer,
            1 => Choice::Leaf,
            2..=9 => Choice::Interior(b - 1),
            _ => Choice::Split(b - 9),
        }
    }
}

/// The SAH-optimal collapse of the binary tree into 8-wide nodes (the dynamic program of
/// Ylitie, Karras and Laine 2017, §3.1). For every binary node and every number of slots `i`
/// in `1..=8` it finds the least expected cost of the node's subtree when it may
/// fill `i` slots of its 8-wide parent: one leaf of all its primitives (if they fit in one and,
/// for more than four, its box is within [`WIDE_LEAF_SPREAD`] of its binary leaves'), one
/// interior node, or its two children sharing the slots. A cost is a surface area times
/// [`NODE_COST`] per 8-wide node, and for a leaf [`LEAF_GROUP_COST`] or
/// [`LEAF_WIDE_GROUP_COST`] per group of up to four or eight primitives ([`leaf_cost`]) plus
/// [`LEAF_PRIM_COST`] per primitive. So binary subtrees of a few primitives become
/// one leaf, and 8-wide nodes fill their slots where that pays: on the dragon the greedy
/// collapse of earlier versions (open the largest child until there are eight) made 10,691
/// nodes of 4.3 children on average, this one 6,830 of 6.0.
///
/// The tables are indexed like the binary nodes (the gaps that parallel parts of the build
/// left stay zero), and the two halves of large subtrees are planned in parallel: a
/// subtree's nodes are one contiguous part of the array, so the halves write disjoint parts.
struct Collapse<'a> {
    bin: &'a [BinaryNode],
    /// `choice[b][i − 1]`: how binary node `b` fills `i` slots ([`Choice::encode`]d).
    choice: Vec<[u8; WIDTH]>,
    /// For binary subtrees of at least [`PARALLEL_EMIT`] entries: the 8-wide nodes the
    /// subtree of `b` emits as an interior node (0 elsewhere).
    emitted: Vec<u32>,
    /// The 8-wide nodes of the whole tree (its root as an interior node; 0 if it is a leaf).
    root_nodes: u32,
    /// The least cost of the whole tree (its root's, with one slot; for the tests).
    #[cfg(test)]
    root_cost: f32,
}

/// The dynamic program's state of one subtree: its costs with 1–8 slots, its primitives,
/// and its binary leaves up to [`WIDTH`] (more slots than that do not help: the costs stay
/// the same and the choices `Choice::Fewer`).
#[derive(Clone, Copy)]
struct SubtreeCost {
    cost: [f32; WIDTH],
    /// `nodes[i − 1]`: the 8-wide nodes the subtree emits when it fills `i` slots as planned.
    nodes: [u32; WIDTH],
    /// The subtree's primitives: the first in the leaf order, and how many.
    start: u32,
    /// The largest surface area of its binary leaves.
    leaf_area: f32,
    count: u32,
    slots: u8,
}

/// Whether the primitives `start .. start + count` of the leaf order may form one leaf: with
/// spatial splits, not when two of them are pieces of one primitive (the leaf would test it
/// twice).
type Mergeable<'a> = &'a (dyn Fn(u32, u32) -> bool + Sync);

/// Binary subtrees whose part of the node array (gaps included) holds at least this many
/// entries have their halves planned in parallel.
const PARALLEL_PLAN: usize = 4096;

/// Plans the subtree whose root is `bin[0]` (the subtree's nodes are `bin`, its choices
/// `choice`, both starting at its root). For subtrees of at least [`PARALLEL_EMIT`] entries,
/// `emitted[0]` is set to the number of 8-wide nodes the subtree emits as an interior node
/// (`emitted` is indexed like `bin`; the other entries are not written).
fn plan(
    bin: &[BinaryNode],
    choice: &mut [[u8; WIDTH]],
    emitted: &mut [u32],
    max_leaf: usize,
    mergeable: Mergeable,
) -> SubtreeCost {
    let node = &bin[0];
    let area = node.bounds().surface_area();
    if node.is_leaf() {
        let count = u32::from(node.count);
        choice[0][0] = Choice::Leaf.encode();
        let cost = [area * leaf_cost(count); WIDTH];
        return SubtreeCost { cost, nodes: [0; WIDTH], start: node.offset, leaf_area: area, count, slots: 1 };
    }
    let second = node.offset as usize;
    let (own, rest) = choice.split_at_mut(1);
    let (c_left, c_right) = rest.split_at_mut(second - 1);
    let (own_emitted, e_rest) = emitted.split_at_mut(1);
    let (e_left, e_right) = e_rest.split_at_mut(second - 1);
    let (b_left, b_right) = (&bin[1..second], &bin[second..]);
    let (left, right) = if bin.len() >= PARALLEL_PLAN {
        rayon::join(
            || plan(b_left, c_left, e_left, max_leaf, mergeable),
            || plan(b_right, c_right, e_right, max_leaf, mergeable),
        )
    } else {
        (plan(b_left, c_left, e_left, max_leaf, mergeable), plan(b_right, c_right, e_right, max_leaf, mergeable))
    };
    let (cl, cr) = (left.cost, right.cost);
    // `split[j]`: the best sharing of `j + 1` slots between the children. A subtree of `m`
    // binary leaves costs the same with more than `m` slots (each leaf has its own already),
    // so only `k ≤ m_l` and `j + 1 − k ≤ m_r` are tried (which skips most of the work near
    // the leaves); more slots than `m_l + m_r` stay unused.
    let (ml, mr) = (usize::from(left.slots), usize::from(right.slots));
    let slots = (ml + mr).min(WIDTH);
    let mut split = [(f32::INFINITY, 0u8); WIDTH];
    for (j, s) in split.iter_mut().enumerate().take(ml + mr).skip(1) {
        for k in (j + 1).saturating_sub(mr).max(1)..=j.min(ml) {
            let v = cl[k - 1] + cr[j - k];
            if v < s.0 {
                *s = (v, k as u8);
            }
        }
    }
    let count = left.count + right.count;
    // As an interior node, all the slots that help (`Interior(k)` hands the second child
    // `8 − k`, of which it uses what it can).
    let all = split[slots - 1];
    let (mut best, mut how) = (area * NODE_COST + all.0, Choice::Interior(all.1));
    let leaf_area = left.leaf_area.max(right.leaf_area);
    let fits = count <= 4 || area <= WIDE_LEAF_SPREAD * leaf_area;
    if count as usize <= max_leaf && fits && mergeable(left.start, count) {
        let leaf = area * leaf_cost(count);
        if leaf <= best {
            (best, how) = (leaf, Choice::Leaf);
        }
    }
    let mut cost = [best; WIDTH];
    let mut nodes = [match how {
        Choice::Interior(k) => {
            let k = usize::from(k);
            1 + left.nodes[k - 1] + right.nodes[WIDTH - k - 1]
        }
        _ => 0,
    }; WIDTH];
    let choice = &mut own[0];
    choice[0] = how.encode();
    for i in 1..WIDTH {
        if split[i].0 < cost[i - 1] {
            let k = usize::from(split[i].1);
            (cost[i], choice[i]) = (split[i].0, Choice::Split(split[i].1).encode());
            nodes[i] = left.nodes[k - 1] + right.nodes[i - k];
        } else {
            (cost[i], nodes[i]) = (cost[i - 1], nodes[i - 1]);
        }
    }
    if bin.len() >= PARALLEL_EMIT {
        own_emitted[0] = nodes[0];
    }
    SubtreeCost { cost, nodes, start: left.start, leaf_area, count, slots: slots as u8 }
}

impl<'a> Collapse<'a> {
    fn new(bin: &'a [BinaryNode], max_leaf: usize, mergeable: Mergeable) -> Collapse<'a> {
        let mut choice = vec![[0u8; WIDTH]; bin.len()];
        advise_huge_pages(&mut choice);
        // Zeroed and written at a few entries only, so its pages are mostly never touched.
        let mut emitted = vec![0u32; bin.len()];
        let root = plan(bin, &mut choice, &mut emitted, max_leaf, mergeable);
        Collapse {
            bin,
            choice,
            emitted,
            root_nodes: root.nodes[0],
            #[cfg(test)]
            root_cost: root.cost[0],
        }
    }

    /// How binary node `b` fills `slots` slots.
    #[inline]
    fn choice(&self, b: usize, slots: usize) -> Choice {
        Choice::decode(self.choice[b][slots - 1])
    }

    /// The second child of the interior binary node `b`.
    #[inline]
    fn second(&self, b: usize) -> usize {
        b + self.bin[b].offset as usize
    }

    /// The primitives of the subtree of `b` (contiguous in the leaf order): first and count.
    fn range(&self, b: usize) -> (u32, u32) {
        let n = &self.bin[b];
        if n.is_leaf() {
            return (n.offset, u32::from(n.count));
        }
        let (start, l) = self.range(b + 1);
        (start, l + self.range(self.second(b)).1)
    }

    /// Appends to `out` the binary nodes that fill the `slots` slots given to the subtree of
    /// `b`, in depth-first (leaf) order.
    fn gather(&self, b: usize, mut slots: usize, out: &mut Kids) {
        loop {
            match self.choice(b, slots) {
                Choice::Leaf | Choice::Interior(_) => return out.push(b),
                Choice::Fewer => slots -= 1,
                Choice::Split(k) => {
                    let k = usize::from(k);
                    self.gather(b + 1, k, out);
                    return self.gather(self.second(b), slots - k, out);
                }
            }
        }
    }
}

/// The binary nodes that fill the slots of one 8-wide node.
#[derive(Default)]
struct Kids {
    b: [usize; WIDTH],
    n: usize,
}

impl Kids {
    #[inline]
    fn push(&mut self, b: usize) {
        self.b[self.n] = b;
        self.n += 1;
    }
}

/// Binary subtrees whose part of the node array holds at least this many entries have their
/// 8-wide node count kept by the plan, so that their 8-wide subtrees are emitted in parallel,
/// each into its own part of the output.
const PARALLEL_EMIT: usize = 4096;

impl Collapse<'_> {
    /// Writes the 8-wide subtree of binary node `p` (planned as an interior node) into the
    /// front of `out`, depth first: `p`'s node, then the subtree of its first interior child,
    /// and so on; the nodes are numbered from `base`. Returns how many it wrote. The interior
    /// children whose counts the plan kept are emitted in parallel into their parts of `out`.
    fn emit(
        &self,
        p: usize,
        base: u32,
        out: &mut [MaybeUninit<Node>],
        slot: &(impl Fn(usize) -> (u32, u32) + Sync),
    ) -> usize {
        let Choice::Interior(k) = self.choice(p, 1) else { unreachable!("only interior nodes are emitted") };
        let k = usize::from(k);
        let mut kids = Kids::default();
        self.gather(p + 1, k, &mut kids);
        self.gather(self.second(p), WIDTH - k, &mut kids);
        let mut n = Node::EMPTY;
        for (i, &c) in kids.b[..kids.n].iter().enumerate() {
            n.set_child_bounds(i, &self.bin[c].bounds());
            (n.child[i], n.meta[i]) = slot(c);
        }
        let (head, rest) = out.split_first_mut().expect("room for the 8-wide node");
        let written = if self.emitted[p] == 0 {
            // A small subtree: its children one after the other, on this thread.
            1 + self.emit_children(&kids, &mut n, base + 1, rest, slot, None)
        } else {
            1 + rayon::scope(|s| self.emit_children(&kids, &mut n, base + 1, rest, slot, Some(s)))
        };
        head.write(n);
        written
    }

    /// Emits the subtrees of the interior children among `kids` of node `n` into the front of
    /// `out` (numbered from `base`), one after the other, setting their indices in `n`; returns
    /// how many nodes that is. With a `scope`, the children whose counts the plan kept get their
    /// parts of `out` and their own tasks; the others are emitted on this thread.
    fn emit_children<'s>(
        &'s self,
        kids: &Kids,
        n: &mut Node,
        base: u32,
        mut out: &'s mut [MaybeUninit<Node>],
        slot: &'s (impl Fn(usize) -> (u32, u32) + Sync),
        scope: Option<&rayon::Scope<'s>>,
    ) -> usize {
        let mut written = 0;
        for i in (0..kids.n).filter(|&i| n.meta[i] == META_INTERIOR) {
            let (c, at) = (kids.b[i], base + written as u32);
            n.child[i] = at;
            let known = self.emitted[c] as usize;
            match scope {
                Some(s) if known > 0 => {
                    let (mine, tail) = out.split_at_mut(known);
                    out = tail;
                    s.spawn(move |_| {
                        let w = self.emit(c, at, mine, slot);
                        assert_eq!(w, known, "binary node {c}: emitted {w} nodes, planned {known}");
                    });
                    written += known;
                }
                _ => {
                    let w = self.emit(c, at, out, slot);
                    out = &mut out[w..];
                    written += w;
                }
            }
        }
        written
    }
}

/// Collapses the binary tree into 8-wide nodes as [`Collapse`] plans it. Nodes are emitted
/// depth-first, large subtrees in parallel ([`Collapse::emit`]). `make_leaf(start, count)` is
/// called exactly once for each leaf the collapse makes (its primitives `start .. start +
/// count` of the leaf order; the leaves' ranges are disjoint), from any thread, and says
/// whether the leaf holds spheres.
fn collapse(
    bin: &[BinaryNode],
    max_leaf: usize,
    mergeable: Mergeable,
    make_leaf: impl Fn(usize, usize) -> bool + Sync,
) -> (Vec<Node>, (u32, u32)) {
    let plan = Collapse::new(bin, max_leaf, mergeable);
    let slot = |b: usize| -> (u32, u32) {
        if plan.choice(b, 1) == Choice::Leaf {
            let (start, count) = plan.range(b);
            (start, count | if make_leaf(start as usize, count as usize) { META_SPHERES } else { 0 })
        } else {
            (0, META_INTERIOR)
        }
    };
    if plan.choice(0, 1) == Choice::Leaf {
        return (Vec::new(), slot(0));
    }
    let total = plan.root_nodes as usize;
    let mut nodes: Vec<Node> = Vec::with_capacity(total);
    advise_huge_pages(&mut nodes);
    let written = plan.emit(0, 0, &mut nodes.spare_capacity_mut()[..total], &slot);
    assert_eq!(written, total, "emitted {written} 8-wide nodes, planned {total}");
    // SAFETY: `emit` wrote every one of the first `total` entries: each call writes its node
    // at the front of its part and its children's subtrees right after, one after the other,
    // and returns the count written; the parts given to parallel calls are checked to be
    // filled exactly, and the whole count is `total`.
    unsafe { nodes.set_len(total) };
    debug_assert!(nodes.iter().all(|n| n.meta.iter().filter(|&&m| m != META_EMPTY).count() >= 2));
    (nodes, (0, META_INTERIOR))
}

/// `len` default (all-zero) binary nodes, allocated zeroed: fresh pages are mapped when first
/// written, by the thread that builds that part of the tree, instead of one thread filling
/// every node up front (6.4 MB for the dragon's 200k nodes, ~1,600 page faults).
fn zeroed_nodes(len: usize) -> Vec<BinaryNode> {
    if len == 0 {
        return Vec::new();
    }
    let layout = std::alloc::Layout::array::<BinaryNode>(len).expect("node array size");
    // SAFETY: `layout` has a non-zero size; the allocation is checked; `BinaryNode` is
    // `repr(C)` of `f32`, `u32` and `u16` fields, for which all-zero bytes are a valid value
    // (its `Default`, as `default_nodes_are_zero_bytes` checks), and the vector takes the
    // allocation with the layout it was made with (`len` elements of the same type).
    unsafe {
        let ptr = std::alloc::alloc_zeroed(layout).cast::<BinaryNode>();
        if ptr.is_null() {
            std::alloc::handle_alloc_error(layout);
        }
        let mut v = Vec::from_raw_parts(ptr, len, len);
        advise_huge_pages(&mut v);
        v
    }
}

/// The binary tree over the valid shapes: their references in leaf order and the nodes
/// (`None` when no shape is valid).
fn build_binary(shapes: &[Shape], opts: &BuildOptions) -> Option<(Vec<PrimRef>, Vec<BinaryNode>, Info)> {
    assert!(u32::try_from(shapes.len()).is_ok(), "at most u32::MAX primitives");
    // One reference per shape, written in place by the threads that fill it, with the bounds
    // of the valid ones gathered in the same pass. Invalid shapes are marked by a NaN in the
    // unused fourth lane of `lo` and dropped afterwards (usually there are none, and nothing
    // more is done).
    let make = |i: usize, s: &Shape| {
        let b = s.bounds();
        let valid = s.is_valid() && crate::shape::all_finite(&[b.min, b.max]);
        let r = PrimRef {
            lo: V4([b.min.x, b.min.y, b.min.z, if valid { 0.0 } else { f32::NAN }]),
            hi: V4([b.max.x, b.max.y, b.max.z, f32::from_bits(i as u32)]),
        };
        (r, valid)
    };
    // Fills `out` with the references of `shapes` (which start at index `first`): the bounds
    // of the valid ones and how many are invalid.
    let fill = |first: usize, out: &mut [MaybeUninit<PrimRef>], shapes: &[Shape]| {
        let (mut info, mut invalid) = (Info::EMPTY, 0usize);
        for (k, (o, s)) in out.iter_mut().zip(shapes).enumerate() {
            let (r, valid) = make(first + k, s);
            if valid {
                info.add(&r);
            } else {
                invalid += 1;
            }
            o.write(r);
        }
        (info, invalid)
    };
    let mut refs: Vec<PrimRef> = Vec::with_capacity(shapes.len());
    advise_huge_pages(&mut refs);
    let out = &mut refs.spare_capacity_mut()[..shapes.len()];
    let (info, invalid) = if shapes.len() >= PARALLEL_THRESHOLD {
        const CHUNK: usize = PARALLEL_THRESHOLD / 2;
        out.par_chunks_mut(CHUNK)
            .zip(shapes.par_chunks(CHUNK))
            .enumerate()
            .map(|(c, (out, shapes))| fill(c * CHUNK, out, shapes))
            .reduce(|| (Info::EMPTY, 0), |a, b| (a.0.union(&b.0), a.1 + b.1))
    } else {
        fill(0, out, shapes)
    };
    // SAFETY: `fill` wrote each of the first `shapes.len()` entries (the chunks of `out` and
    // of `shapes` pair up one to one and cover both).
    unsafe { refs.set_len(shapes.len()) };
    if invalid > 0 {
        refs.retain(|r| !r.lo.0[3].is_nan());
    }
    if refs.is_empty() {
        return None;
    }
    let cfg = Builder {
        max_leaf: opts.max_leaf_size.clamp(1, BINARY_LEAF_SIZE),
        split: opts.split,
        bins: opts.buckets.clamp(2, 256),
        scratch: Bins::new(0),
        scratch_alt: Bins::new(0),
        right_cost: Vec::new(),
    };
    if cfg.split == SplitMethod::Sbvh {
        let (refs, bin) = spatial::build(&cfg, shapes, refs, info);
        return Some((refs, bin, info));
    }
    let mut bin = zeroed_nodes(2 * refs.len() - 1);
    build_range(&cfg, &mut refs, 0, 0, info, &mut bin);
    Some((refs, bin, info))
}

/// The leaf records while the collapse lays them out: a pointer shared by its parallel tasks,
/// each of which touches only the records of the leaves it makes (see [`build`]).
struct LeafRecords(*mut Prim, usize);

// SAFETY: the pointer is only dereferenced on disjoint ranges, one per leaf (see `build`).
unsafe impl Sync for LeafRecords {}

impl LeafRecords {
    /// The records `start .. start + count`.
    ///
    /// # Safety
    /// No other reference to those records may be live while the slice is (the caller's
    /// ranges are disjoint), and the records must still exist.
    #[allow(clippy::mut_from_ref)]
    unsafe fn leaf(&self, start: usize, count: usize) -> &mut [Prim] {
        assert!(start + count <= self.1, "leaf {start}+{count} outside the {} records", self.1);
        // SAFETY: inside the allocation (asserted); exclusive by the caller's contract.
        unsafe { std::slice::from_raw_parts_mut(self.0.add(start), count) }
    }
}

pub(crate) fn build(shapes: &[Shape], opts: &BuildOptions) -> Bvh {
    let Some((refs, bin, info)) = build_binary(shapes, opts) else {
        return Bvh { simd: crate::bvh::SimdPath::detect(), ..Bvh::default() };
    };
    let max_leaf = opts.max_leaf_size.clamp(1, MAX_LEAF_SIZE);
    // Packed in leaf order first, so that the collapse finds a leaf's spheres in its own
    // contiguous records instead of looking each primitive up among the shapes; the ids in
    // the same pass. Room for the padding record from the start, so that pushing it copies
    // nothing.
    let n = refs.len();
    let mut prims: Vec<Prim> = Vec::with_capacity(n + 1);
    advise_huge_pages(&mut prims);
    let mut prim_ids: Vec<u32> = Vec::with_capacity(n);
    let pack_into = |refs: &[PrimRef], recs: &mut [MaybeUninit<Prim>], ids: &mut [MaybeUninit<u32>]| {
        for ((r, rec), id) in refs.iter().zip(recs).zip(ids) {
            rec.write(pack(&shapes[r.index() as usize]));
            id.write(r.index());
        }
    };
    let (recs, ids) = (&mut prims.spare_capacity_mut()[..n], &mut prim_ids.spare_capacity_mut()[..n]);
    if n >= PARALLEL_THRESHOLD {
        const CHUNK: usize = PARALLEL_THRESHOLD / 2;
        refs.par_chunks(CHUNK)
            .zip(recs.par_chunks_mut(CHUNK))
            .zip(ids.par_chunks_mut(CHUNK))
            .for_each(|((refs, recs), ids)| pack_into(refs, recs, ids));
    } else {
        pack_into(&refs, recs, ids);
    }
    // SAFETY: `pack_into` wrote the first `n` entries of both (the chunks pair up one to one
    // and cover all three slices).
    unsafe {
        prims.set_len(n);
        prim_ids.set_len(n);
    }
    // Each leaf's records are laid out for the leaf tests when the collapse makes the leaf,
    // inside its parallel emission.
    let records = LeafRecords(prims.as_mut_ptr(), n);
    // With spatial splits a primitive may have references in several binary leaves; no leaf
    // of the collapse holds two of them.
    let distinct = |start: u32, count: u32| {
        let ids = &refs[start as usize..(start + count) as usize];
        ids.iter().enumerate().all(|(k, r)| ids[..k].iter().all(|q| q.index() != r.index()))
    };
    let mergeable: Mergeable = if opts.split == SplitMethod::Sbvh { &distinct } else { &|_, _| true };
    let (nodes, root) = collapse(&bin, max_leaf, mergeable, |start, count| {
        // SAFETY: `prims` outlives the collapse and is not otherwise touched during it. The
        // collapse calls this once for each leaf it makes, and the leaves' ranges are
        // disjoint (each primitive is in exactly one leaf, which the structure tests check),
        // so no two calls, on whatever threads, reach the same records.
        let leaf = unsafe { records.leaf(start, count) };
        let spheres = leaf.iter().any(is_sphere);
        // Leaves of triangles only take the layout of the SIMD leaf tests.
        if !spheres {
            to_soa(leaf);
        }
        spheres
    });
    prims.push([0.0; 9]);
    let b = &info.bounds;
    Bvh {
        nodes,
        root,
        bounds: pathtracer_math::Bounds3 {
            min: pathtracer_math::Vec3::new(b.lo.0[0], b.lo.0[1], b.lo.0[2]),
            max: pathtracer_math::Vec3::new(b.hi.0[0], b.hi.0[1], b.hi.0[2]),
        },
        prims,
        prim_ids,
        simd: crate::bvh::SimdPath::detect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pathtracer_math::{Pcg32, Vec3};

    /// The zeroed node array holds default nodes (so the build may skip writing none).
    #[test]
    fn default_nodes_are_zero_bytes() {
        assert!(zeroed_nodes(0).is_empty());
        assert_eq!(zeroed_nodes(5), vec![BinaryNode::default(); 5]);
        let d = BinaryNode::default();
        assert!(d.min.iter().chain(&d.max).all(|x| x.to_bits() == 0) && d.offset == 0 && d.count == 0 && d._pad == 0);
    }

    fn area(bin: &[BinaryNode], b: usize) -> f32 {
        bin[b].bounds().surface_area()
    }

    fn count(bin: &[BinaryNode], b: usize) -> usize {
        if bin[b].is_leaf() {
            usize::from(bin[b].count)
        } else {
            count(bin, b + 1) + count(bin, b + bin[b].offset as usize)
        }
    }

    /// Every frontier (cut) of the subtree of `b` with at most `limit` nodes, as lists.
    fn frontiers(bin: &[BinaryNode], b: usize, limit: usize) -> Vec<Vec<usize>> {
        let mut out = vec![vec![b]];
        if !bin[b].is_leaf() {
            for l in frontiers(bin, b + 1, limit) {
                for r in frontiers(bin, b + bin[b].offset as usize, limit) {
                    if l.len() + r.len() <= limit {
                        out.push([l.clone(), r].concat());
                    }
                }
            }
        }
        out
    }

    /// The largest surface area of the binary leaves below `b`.
    fn largest_leaf(bin: &[BinaryNode], b: usize) -> f32 {
        if bin[b].is_leaf() {
            return area(bin, b);
        }
        largest_leaf(bin, b + 1).max(largest_leaf(bin, b + bin[b].offset as usize))
    }

    /// The least cost of the subtree of `b` in one slot, by trying every frontier of its
    /// children for its 8-wide node (exponential; small trees only).
    fn brute_slot(bin: &[BinaryNode], b: usize, max_leaf: usize) -> f32 {
        let n = count(bin, b);
        // A leaf of more than four only within the spread of its largest binary leaf.
        let fits = n <= 4 || area(bin, b) <= WIDE_LEAF_SPREAD * largest_leaf(bin, b);
        let leaf = if bin[b].is_leaf() || (n <= max_leaf && fits) {
            area(bin, b) * leaf_cost(n as u32)
        } else {
            f32::INFINITY
        };
        if bin[b].is_leaf() {
            return leaf;
        }
        let mut best = f32::INFINITY;
        for l in frontiers(bin, b + 1, WIDTH - 1) {
            for r in frontiers(bin, b + bin[b].offset as usize, WIDTH - l.len()) {
                let v: f32 = l.iter().chain(&r).map(|&c| brute_slot(bin, c, max_leaf)).sum();
                best = best.min(v);
            }
        }
        leaf.min(area(bin, b) * NODE_COST + best)
    }

    /// The cost of an emitted 8-wide tree in the collapse's model.
    fn tree_cost(nodes: &[Node], (child, meta): (u32, u32), area: f32) -> f32 {
        if meta != META_INTERIOR {
            return area * leaf_cost(meta & crate::bvh::META_COUNT);
        }
        let n = &nodes[child as usize];
        let kids = (0..WIDTH).filter(|&i| n.meta[i] != META_EMPTY);
        area * NODE_COST
            + kids.map(|i| tree_cost(nodes, (n.child[i], n.meta[i]), n.child_bounds(i).surface_area())).sum::<f32>()
    }

    /// The dynamic program finds the cheapest collapse that an exhaustive search over all
    /// frontiers finds, and the emitted tree costs what the program says (so the
    /// reconstruction follows the plan), on small random trees with leaves of one to four
    /// primitives and merges into leaves of up to one, four or eight.
    #[test]
    fn collapse_is_optimal_on_small_trees() {
        let mut rng = Pcg32::new(77, 5);
        let mut rand = || Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
        let mut interior_roots = 0;
        for round in 0..150 {
            let n = 2 + round % 13;
            let shapes: Vec<Shape> = (0..n)
                .map(|_| {
                    let p = rand();
                    let s = 0.05 + 0.3 * rand().x;
                    Shape::Triangle([p, p + s * (rand() - 0.5), p + s * (rand() - 0.5)])
                })
                .collect();
            let opts = BuildOptions { max_leaf_size: 1 + round % 4, ..BuildOptions::default() };
            let (_, bin, _) = build_binary(&shapes, &opts).unwrap();
            for max_leaf in [1, 4, 8] {
                let plan = Collapse::new(&bin, max_leaf, &|_, _| true);
                let want = brute_slot(&bin, 0, max_leaf);
                let got = plan.root_cost;
                assert!((got - want).abs() <= 1e-5 * want, "round {round}, leaves ≤ {max_leaf}: {got} vs {want}");
                let (nodes, root) = collapse(&bin, max_leaf, &|_, _| true, |_, _| false);
                interior_roots += usize::from(root.1 == META_INTERIOR);
                let emitted = tree_cost(&nodes, root, area(&bin, 0));
                assert!((emitted - want).abs() <= 1e-5 * want, "round {round}: emitted {emitted} vs {want}");
            }
        }
        assert!(interior_roots > 300, "{interior_roots}");
    }

    /// [`BvhStats::collapse_cost`](crate::BvhStats) reports the cost the collapse minimised.
    #[test]
    fn stats_report_the_collapse_cost() {
        let mut rng = Pcg32::new(9, 1);
        let mut rand = || Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
        let shapes: Vec<Shape> = (0..3000)
            .map(|_| {
                let p = rand();
                Shape::Triangle([p, p + 0.05 * (rand() - 0.5), p + 0.05 * (rand() - 0.5)])
            })
            .collect();
        let opts = BuildOptions::default();
        let (_, bin, _) = build_binary(&shapes, &opts).unwrap();
        let want = Collapse::new(&bin, opts.max_leaf_size, &|_, _| true).root_cost / area(&bin, 0);
        let got = Bvh::build(&shapes, &opts).stats().collapse_cost;
        assert!((got - want).abs() <= 1e-4 * want, "{got} vs {want}");
    }

    /// The partition's test (`Binning::at_most`) puts every reference on the side of the split
    /// bin that the binning put it in, on every axis and split bin: random boxes, ranges with
    /// a zero extent on some axis, and references right at the bin edges and outside the range.
    #[test]
    fn partition_test_agrees_with_the_bins() {
        let mut rng = Pcg32::new(41, 2);
        let mut checked = 0;
        for round in 0..2_000 {
            let nb = 2 + (rng.next_u32() % 31) as usize;
            let lo = V4([rng.next_f32(), rng.next_f32(), rng.next_f32(), 0.0]);
            let flat = (rng.next_u32() % 3) as usize;
            let e = V4(std::array::from_fn(|a| if a == flat && round % 4 == 0 { 0.0 } else { rng.next_f32() * 2.0 }));
            let centroids = Aabb { lo, hi: lo.add(e) };
            let binning = Binning::new(&centroids, nb);
            for _ in 0..50 {
                // Doubled centroids `lo + hi`: boxes of zero size at chosen points, some on the
                // bin edges (k/nb of the way) and some a little outside the range.
                let t: [f32; 3] = std::array::from_fn(|_| match rng.next_u32() % 3 {
                    0 => (rng.next_u32() % (nb as u32 + 1)) as f32 / nb as f32,
                    1 => rng.next_f32() * 1.2 - 0.1,
                    _ => rng.next_f32(),
                });
                let c = V4([lo.0[0] + t[0] * e.0[0], lo.0[1] + t[1] * e.0[1], lo.0[2] + t[2] * e.0[2], 0.0]);
                let half = c.mul(V4([0.5; 4]));
                let p = PrimRef { lo: half, hi: V4([half.0[0], half.0[1], half.0[2], f32::from_bits(7)]) };
                let bins = binning.bins(&p).to_indices();
                for (axis, &bin) in bins.iter().take(3).enumerate() {
                    for last in 0..nb - 1 {
                        let want = bin as usize <= last;
                        let got = binning.at_most(axis, last)(p.lo.0[axis] + p.hi.0[axis]);
                        assert_eq!(got, want, "axis {axis}, split after bin {last} of {nb}, point {t:?}");
                        checked += 1;
                    }
                }
            }
        }
        assert!(checked > 1_000_000, "{checked}");
    }

    /// The SSE sweep returns the scalar sweep's split, cost to the bit, on random bins with
    /// empty bins, empty sides, axes left out and exact ties (repeated boxes and counts).
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn sse_sweep_matches_the_scalar_one() {
        let mut rng = Pcg32::new(5, 9);
        let mut found = 0;
        for round in 0..4000 {
            let nb = 2 + (rng.next_u32() % 31) as usize;
            let mut bins = Bins::new(nb);
            // Few distinct boxes, so that equal costs (ties between bins and axes) are common.
            let pool: Vec<Aabb> = (0..3)
                .map(|_| {
                    let lo = V4([rng.next_f32(), rng.next_f32(), rng.next_f32(), 0.0]);
                    let e = V4([rng.next_f32(), rng.next_f32(), rng.next_f32(), 0.0]);
                    Aabb { lo, hi: lo.add(e) }
                })
                .collect();
            for i in 0..nb {
                for a in 0..3 {
                    if !rng.next_u32().is_multiple_of(4) {
                        bins.boxes[3 * i + a] = pool[(rng.next_u32() % 3) as usize];
                        bins.counts[i][a] = 1 + rng.next_u32() % if round % 2 == 0 { 2 } else { 1000 };
                    }
                }
            }
            let ext = [0, 1, 2].map(|_| if rng.next_u32().is_multiple_of(5) { 0.0 } else { 1.0 });
            let area = 0.5 + 4.0 * rng.next_f32();
            let want = sweep_scalar(&bins, nb, ext, area, &mut vec![V4([0.0; 4]); nb]);
            // SAFETY: SSE2 is part of the x86-64 baseline.
            let got = unsafe { sweep_sse(&bins, nb, ext, area, &mut vec![V4([0.0; 4]); nb]) };
            let bits = |b: Option<(f32, usize, usize)>| b.map(|(c, a, i)| (c.to_bits(), a, i));
            assert_eq!(bits(got), bits(want), "round {round}, {nb} bins, extents {ext:?}");
            found += usize::from(want.is_some());
        }
        assert!(found > 3000, "only {found} rounds had a split");
    }
}
