//! The watertight triangle test over a whole leaf: eight triangles at a time with AVX2
//! ([`leaf8`]), four at a time with SSE ([`Woop4`], the baseline path on x86-64).
//!
//! A leaf of triangles is stored in groups of [`GROUP`] (eight), each group as nine rows of one
//! coordinate for its (up to) eight triangles ([`soa_offset`]): each row is one unaligned load
//! (each half of a row, for the four-lane test), already in structure-of-arrays form.
//! [`WatertightRay::intersect_verts`] then runs on the lanes at once with the same operations in
//! the same order, so every lane yields bit-identical `t`, `u`, `v` (no FMA contraction, a true
//! division for `1/det`). When an edge function of any lane comes out exactly zero (an edge or
//! vertex hit, which the scalar test re-evaluates in `f64`), those lanes are redone with the
//! scalar test, in order. The closest lane wins, ties going to the lower index: exactly what
//! the sequential scalar loop returns.
use crate::bvh::soa_verts;
#[cfg(target_arch = "x86_64")]
use crate::bvh::{GROUP, LEAF_OVERREAD, soa_offset};
use crate::triangle::WatertightRay;
use std::ops::Range;

/// A leaf hit: `(t, index in the leaf, u, v)`.
pub(crate) type LeafHit = (f32, usize, f32, f32);

/// The scalar loop over the triangles `range` of a leaf of `count` triangles (`leaf`: its
/// floats, laid out by [`crate::bvh::soa_offset`]): the reference, and the path
/// off x86-64. `ANY`: return the first hit found instead of the closest.
#[inline(always)]
pub(crate) fn leaf_scalar<const ANY: bool>(
    wt: &WatertightRay,
    leaf: &[f32],
    count: usize,
    range: Range<usize>,
    t_min: f32,
    mut t_max: f32,
) -> Option<LeafHit> {
    let mut best = None;
    for i in range {
        let [a, b, c] = soa_verts(leaf, count, i);
        if let Some((t, u, v)) = wt.intersect_verts(&a, &b, &c, t_min, t_max) {
            t_max = t;
            best = Some((t, i, u, v));
            if ANY {
                break;
            }
        }
    }
    best
}

/// Per-ray constants of the four-lane test, broadcast once per ray.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
pub(crate) struct Woop4 {
    /// `3·kx`, `3·ky`, `3·kz`: the first row of each axis in a group, in rows.
    kx3: usize,
    ky3: usize,
    kz3: usize,
    /// The origin's coordinates on the axes `kx`, `ky`, `kz`, broadcast.
    ox: std::arch::x86_64::__m128,
    oy: std::arch::x86_64::__m128,
    oz: std::arch::x86_64::__m128,
    sx: std::arch::x86_64::__m128,
    sy: std::arch::x86_64::__m128,
    sz: std::arch::x86_64::__m128,
}

#[cfg(target_arch = "x86_64")]
impl Woop4 {
    #[inline(always)]
    pub(crate) fn new(wt: &WatertightRay) -> Self {
        use std::arch::x86_64::*;
        // SAFETY: SSE is part of the x86-64 baseline.
        unsafe {
            Self {
                kx3: 3 * wt.kx,
                ky3: 3 * wt.ky,
                kz3: 3 * wt.kz,
                ox: _mm_set1_ps(wt.ox),
                oy: _mm_set1_ps(wt.oy),
                oz: _mm_set1_ps(wt.oz),
                sx: _mm_set1_ps(wt.sx),
                sy: _mm_set1_ps(wt.sy),
                sz: _mm_set1_ps(wt.sz),
            }
        }
    }

    /// The closest hit among the `count` triangles of `leaf` (its floats, laid out by
    /// [`soa_offset`], and [`LEAF_OVERREAD`] more after them) with `t` in `(t_min, t_max)`, or
    /// with `ANY` some hit; bit-identical to [`leaf_scalar`]. Each group of eight is tested as
    /// two halves of four lanes.
    #[inline(always)]
    pub(crate) fn leaf<const ANY: bool>(
        &self,
        wt: &WatertightRay,
        leaf: &[f32],
        count: usize,
        t_min: f32,
        mut t_max: f32,
    ) -> Option<LeafHit> {
        debug_assert!(leaf.len() >= 9 * count + LEAF_OVERREAD);
        if count <= 4 {
            // One half of one group (most leaves): no loop.
            return self.half::<ANY>(wt, leaf, count, 0, 0, t_min, t_max);
        }
        let mut best: Option<LeafHit> = None;
        let mut start = 0;
        while start < count {
            let m = (count - start).min(GROUP);
            for h in (0..m).step_by(4) {
                if let Some(hit) = self.half::<ANY>(wt, leaf, count, start, h, t_min, t_max) {
                    t_max = hit.0;
                    best = Some(hit);
                    if ANY {
                        return best;
                    }
                }
            }
            start += GROUP;
        }
        best
    }

    /// The closest hit among the triangles `start + h ..` (at most four) of the group `start ..`
    /// (`start` a multiple of [`GROUP`], `h` 0 or 4) of a leaf of `count` laid out as
    /// [`Woop4::leaf`] says, with `t` in `(t_min, t_max)`, or with `ANY` some hit.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn half<const ANY: bool>(
        &self,
        wt: &WatertightRay,
        leaf: &[f32],
        count: usize,
        start: usize,
        h: usize,
        t_min: f32,
        t_max: f32,
    ) -> Option<LeafHit> {
        use std::arch::x86_64::*;
        // The group's lanes (the length of its rows) and this half's.
        let m = (count - start).min(GROUP);
        let lanes = (m - h).min(4);
        debug_assert!(start.is_multiple_of(GROUP) && (h == 0 || h == 4) && h < m);
        let valid = (1u32 << lanes) - 1;
        // SAFETY: the group's rows start at `soa_offset(count, start, v, k)` and hold `m`
        // floats; each load reads four from lane `h`, at most three past the group's last
        // float, which `leaf` holds (see `leaf`). SSE/SSE2 are baseline on x86-64.
        let (mask, t, u, v) = unsafe {
            // The group's first float, and the first of each axis's three rows (one row
            // of `m` floats per vertex), at this half's first lane.
            let group = leaf.as_ptr().add(9 * start);
            let axis = |k3: usize| group.add(k3 * m + h);
            let (px, py, pz) = (axis(self.kx3), axis(self.ky3), axis(self.kz3));
            debug_assert!([(px, self.kx3), (py, self.ky3), (pz, self.kz3)].iter().all(|&(p, k3)| {
                (0..3).all(|v| p.add(v * m) == leaf.as_ptr().add(soa_offset(count, start + h, v, k3 / 3)))
            }));
            let row = |p: *const f32, v: usize| {
                debug_assert!(p.add(v * m).offset_from(leaf.as_ptr()) as usize + 4 <= leaf.len());
                _mm_loadu_ps(p.add(v * m))
            };
            let (ox, oy, oz) = (self.ox, self.oy, self.oz);
            let az = _mm_sub_ps(row(pz, 0), oz);
            let bz = _mm_sub_ps(row(pz, 1), oz);
            let cz = _mm_sub_ps(row(pz, 2), oz);
            let ax = _mm_sub_ps(_mm_sub_ps(row(px, 0), ox), _mm_mul_ps(self.sx, az));
            let ay = _mm_sub_ps(_mm_sub_ps(row(py, 0), oy), _mm_mul_ps(self.sy, az));
            let bx = _mm_sub_ps(_mm_sub_ps(row(px, 1), ox), _mm_mul_ps(self.sx, bz));
            let by = _mm_sub_ps(_mm_sub_ps(row(py, 1), oy), _mm_mul_ps(self.sy, bz));
            let cx = _mm_sub_ps(_mm_sub_ps(row(px, 2), ox), _mm_mul_ps(self.sx, cz));
            let cy = _mm_sub_ps(_mm_sub_ps(row(py, 2), oy), _mm_mul_ps(self.sy, cz));
            let eu = _mm_sub_ps(_mm_mul_ps(cx, by), _mm_mul_ps(cy, bx));
            let ev = _mm_sub_ps(_mm_mul_ps(ax, cy), _mm_mul_ps(ay, cx));
            let ew = _mm_sub_ps(_mm_mul_ps(bx, ay), _mm_mul_ps(by, ax));
            let zero = _mm_setzero_ps();
            let any_zero = _mm_or_ps(_mm_or_ps(_mm_cmpeq_ps(eu, zero), _mm_cmpeq_ps(ev, zero)), _mm_cmpeq_ps(ew, zero));
            // Edge functions of both signs: the ray passes outside the triangle. Read off
            // the sign bits (`u ^ v` is negative when their signs differ), which decides it
            // exactly in the lanes where it is used: no edge function there is ±0 (those
            // groups take the scalar path), and a NaN one fails the distance test anyway.
            let mixed = _mm_or_ps(_mm_xor_ps(eu, ev), _mm_xor_ps(ev, ew));
            if _mm_movemask_ps(any_zero) as u32 & valid != 0 {
                // An exact zero somewhere: the scalar test (with its f64 re-evaluation),
                // lane by lane in order.
                (u32::MAX, _mm_setzero_ps(), zero, zero)
            } else if ANY && !_mm_movemask_ps(mixed) as u32 & valid == 0 {
                // The ray passes outside every triangle of the group: no distance to compute.
                // Occlusion only: for closest hits the distances are computed in every case,
                // as this branch is a coin toss on incoherent rays (the dragon's diffuse set:
                // −10 % mispredictions under callgrind, +7–20 % timed; the building's primary
                // set −9 %, CBbunny's −1–7 %); for occlusion it measured the better choice.
                (0, zero, zero, zero)
            } else {
                let det = _mm_add_ps(_mm_add_ps(eu, ev), ew);
                let t_scaled = _mm_add_ps(
                    _mm_add_ps(_mm_mul_ps(eu, _mm_mul_ps(self.sz, az)), _mm_mul_ps(ev, _mm_mul_ps(self.sz, bz))),
                    _mm_mul_ps(ew, _mm_mul_ps(self.sz, cz)),
                );
                let inv_det = _mm_div_ps(_mm_set1_ps(1.0), det);
                let t = _mm_mul_ps(t_scaled, inv_det);
                // `mixed` as a lane mask (all ones where the sign bit is set).
                let mixed = _mm_castsi128_ps(_mm_srai_epi32::<31>(_mm_castps_si128(mixed)));
                // (No `det ≠ 0` test: where the signs agree and no edge function is zero,
                // their sum is not zero either; a NaN `det` makes `t` NaN, which fails.)
                let ok = _mm_andnot_ps(
                    mixed,
                    _mm_and_ps(_mm_cmpgt_ps(t, _mm_set1_ps(t_min)), _mm_cmplt_ps(t, _mm_set1_ps(t_max))),
                );
                let mask = _mm_movemask_ps(ok) as u32 & valid;
                (mask, t, _mm_mul_ps(ev, inv_det), _mm_mul_ps(ew, inv_det))
            }
        };
        if mask == u32::MAX {
            return leaf_scalar::<ANY>(wt, leaf, count, start + h..start + h + lanes, t_min, t_max);
        }
        if mask == 0 {
            return None;
        }
        let (t, u, v) = (to_array(t), to_array(u), to_array(v));
        let pick = nearest_lane(mask, &t);
        Some((t[pick], start + h + pick, u[pick], v[pick]))
    }
}

#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn to_array(x: std::arch::x86_64::__m128) -> [f32; 4] {
    let mut out = [0f32; 4];
    // SAFETY: unaligned store of four floats into a local array; SSE is baseline.
    unsafe { std::arch::x86_64::_mm_storeu_ps(out.as_mut_ptr(), x) };
    out
}

/// The lane of the least `t` among the lanes set in `mask` (not 0), the lowest of equal ones.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn nearest_lane(mask: u32, t: &[f32]) -> usize {
    let mut rest = mask;
    let mut pick = rest.trailing_zeros() as usize;
    rest &= rest - 1;
    while rest != 0 {
        let l = rest.trailing_zeros() as usize;
        rest &= rest - 1;
        if t[l] < t[pick] {
            pick = l;
        }
    }
    pick
}

/// [`Woop4::leaf`] with one eight-lane AVX2 test per group of [`GROUP`] triangles (a group of
/// at most four takes `w4`'s four-lane test: the eight-lane loads would read twice as far past
/// the group, into cache lines the leaf does not otherwise touch, which cost 3–20 % of the
/// ray queries' time at the default leaf size): the same operations in the same order on each
/// lane, so the same hits to the bit.
///
/// Not a `#[target_feature]` function, so that it can be inlined always: it is compiled with
/// AVX2 where it is inlined into the traversal's AVX2 kernels (a call of its own per leaf
/// cost 10–20 % of the ray queries' time).
///
/// # Safety
/// The CPU must support AVX2 (checked once by the caller), and the caller must be compiled
/// with it enabled.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(crate) unsafe fn leaf8<const ANY: bool>(
    w4: &Woop4,
    wt: &WatertightRay,
    leaf: &[f32],
    count: usize,
    t_min: f32,
    mut t_max: f32,
) -> Option<LeafHit> {
    use std::arch::x86_64::*;
    debug_assert!(leaf.len() >= 9 * count + LEAF_OVERREAD);
    let (kx3, ky3, kz3) = (3 * wt.kx, 3 * wt.ky, 3 * wt.kz);
    // SAFETY (here and below): the caller guarantees AVX2.
    let (ox, oy, oz, sx, sy, sz, zero, lo) = unsafe {
        (
            _mm256_set1_ps(wt.ox),
            _mm256_set1_ps(wt.oy),
            _mm256_set1_ps(wt.oz),
            _mm256_set1_ps(wt.sx),
            _mm256_set1_ps(wt.sy),
            _mm256_set1_ps(wt.sz),
            _mm256_setzero_ps(),
            _mm256_set1_ps(t_min),
        )
    };
    let mut best: Option<LeafHit> = None;
    let mut start = 0;
    while start < count {
        // The group's lanes (the length of its rows).
        let m = (count - start).min(GROUP);
        if m <= 4 {
            // The last group (or a leaf of at most four): the four-lane test.
            if let Some(hit) = w4.half::<ANY>(wt, leaf, count, start, 0, t_min, t_max) {
                best = Some(hit);
            }
            return best;
        }
        let valid = (1u32 << m) - 1;
        // SAFETY: the group's rows start at `soa_offset(count, start, v, k)` and hold `m`
        // floats, five or more; each load reads eight, at most three past the group's last
        // float, which `leaf` holds (`LEAF_OVERREAD`); the caller guarantees AVX2.
        let (mask, t, u, v) = unsafe {
            let group = leaf.as_ptr().add(9 * start);
            let axis = |k3: usize| group.add(k3 * m);
            let (px, py, pz) = (axis(kx3), axis(ky3), axis(kz3));
            debug_assert!([(px, kx3), (py, ky3), (pz, kz3)].iter().all(|&(p, k3)| {
                (0..3).all(|v| p.add(v * m) == leaf.as_ptr().add(soa_offset(count, start, v, k3 / 3)))
            }));
            let row = |p: *const f32, v: usize| {
                debug_assert!(p.add(v * m).offset_from(leaf.as_ptr()) as usize + GROUP <= leaf.len());
                _mm256_loadu_ps(p.add(v * m))
            };
            let az = _mm256_sub_ps(row(pz, 0), oz);
            let bz = _mm256_sub_ps(row(pz, 1), oz);
            let cz = _mm256_sub_ps(row(pz, 2), oz);
            let ax = _mm256_sub_ps(_mm256_sub_ps(row(px, 0), ox), _mm256_mul_ps(sx, az));
            let ay = _mm256_sub_ps(_mm256_sub_ps(row(py, 0), oy), _mm256_mul_ps(sy, az));
            let bx = _mm256_sub_ps(_mm256_sub_ps(row(px, 1), ox), _mm256_mul_ps(sx, bz));
            let by = _mm256_sub_ps(_mm256_sub_ps(row(py, 1), oy), _mm256_mul_ps(sy, bz));
            let cx = _mm256_sub_ps(_mm256_sub_ps(row(px, 2), ox), _mm256_mul_ps(sx, cz));
            let cy = _mm256_sub_ps(_mm256_sub_ps(row(py, 2), oy), _mm256_mul_ps(sy, cz));
            let eu = _mm256_sub_ps(_mm256_mul_ps(cx, by), _mm256_mul_ps(cy, bx));
            let ev = _mm256_sub_ps(_mm256_mul_ps(ax, cy), _mm256_mul_ps(ay, cx));
            let ew = _mm256_sub_ps(_mm256_mul_ps(bx, ay), _mm256_mul_ps(by, ax));
            let eq0 = |x| _mm256_cmp_ps::<_CMP_EQ_OQ>(x, zero);
            let any_zero = _mm256_or_ps(_mm256_or_ps(eq0(eu), eq0(ev)), eq0(ew));
            // As in `Woop4::half`: the sign bits decide whether the ray passes outside.
            let mixed = _mm256_or_ps(_mm256_xor_ps(eu, ev), _mm256_xor_ps(ev, ew));
            if _mm256_movemask_ps(any_zero) as u32 & valid != 0 {
                (u32::MAX, zero, zero, zero)
            } else if ANY && !_mm256_movemask_ps(mixed) as u32 & valid == 0 {
                // Occlusion only, as in `Woop4::half`.
                (0, zero, zero, zero)
            } else {
                let det = _mm256_add_ps(_mm256_add_ps(eu, ev), ew);
                let t_scaled = _mm256_add_ps(
                    _mm256_add_ps(_mm256_mul_ps(eu, _mm256_mul_ps(sz, az)), _mm256_mul_ps(ev, _mm256_mul_ps(sz, bz))),
                    _mm256_mul_ps(ew, _mm256_mul_ps(sz, cz)),
                );
                let inv_det = _mm256_div_ps(_mm256_set1_ps(1.0), det);
                let t = _mm256_mul_ps(t_scaled, inv_det);
                let mixed = _mm256_castsi256_ps(_mm256_srai_epi32::<31>(_mm256_castps_si256(mixed)));
                let inside = _mm256_and_ps(
                    _mm256_cmp_ps::<_CMP_GT_OQ>(t, lo),
                    _mm256_cmp_ps::<_CMP_LT_OQ>(t, _mm256_set1_ps(t_max)),
                );
                let mask = _mm256_movemask_ps(_mm256_andnot_ps(mixed, inside)) as u32 & valid;
                (mask, t, _mm256_mul_ps(ev, inv_det), _mm256_mul_ps(ew, inv_det))
            }
        };
        let hit = if mask == u32::MAX {
            // An exact zero somewhere: the scalar test (with its f64 re-evaluation), lane by
            // lane in order.
            leaf_scalar::<ANY>(wt, leaf, count, start..start + m, t_min, t_max)
        } else if mask == 0 {
            None
        } else {
            let mut out = [[0f32; 8]; 3];
            // SAFETY: unaligned stores of eight floats into local arrays.
            unsafe {
                _mm256_storeu_ps(out[0].as_mut_ptr(), t);
                _mm256_storeu_ps(out[1].as_mut_ptr(), u);
                _mm256_storeu_ps(out[2].as_mut_ptr(), v);
            }
            let [t, u, v] = out;
            let pick = nearest_lane(mask, &t);
            Some((t[pick], start + pick, u[pick], v[pick]))
        };
        if let Some(hit) = hit {
            t_max = hit.0;
            best = Some(hit);
            if ANY {
                return best;
            }
        }
        start += GROUP;
    }
    best
}
