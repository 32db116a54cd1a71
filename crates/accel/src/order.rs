//! The traversal stack and the order in which the children a ray entered are visited.
//!
//! A closest-hit query descends into the child entered nearest and pushes the others farthest
//! first. The order is that of a 32-bit sort key per child, [`sort_key`]: the entry distance's
//! bits with the low four cleared, a flag bit, and the lane in the low three bits (so every
//! key is distinct and non-zero). Distances within 16 ulps of each other are ordered by lane,
//! the higher lane visited first (as for exact ties before these keys): which child of such a
//! near tie is visited first is arbitrary anyway, and a distinct key makes the order a total
//! one that every path reproduces exactly. The AVX2 path sorts the eight keys of a node with a
//! sorting network in one register and pushes the children with three vector stores
//! ([`push_sorted_avx2`]); the baseline path sorts the same keys by insertion
//! ([`push_sorted`]): same keys, same order, the same nodes visited.
//!
//! Occlusion queries do not sort: they descend into the lowest lane entered and push the
//! others in lane order ([`push_rest`], [`push_rest_avx2`]).
use crate::bvh::{Node, STACK_SIZE, WIDTH};
use std::mem::MaybeUninit;

/// Slots of the stack: [`STACK_SIZE`] plus room for the full eight-lane stores of the AVX2
/// path, which write lanes past the entries they push.
const SLOTS: usize = STACK_SIZE + WIDTH;

/// The traversal stack, as three arrays so that the AVX2 path pushes eight entries with one
/// store each. Left uninitialised: only entries below `sp` are ever read, and those have been
/// written (zeroing the 5 KiB per ray would cost more than some whole queries).
pub(crate) struct Stack {
    child: [MaybeUninit<u32>; SLOTS],
    meta: [MaybeUninit<u32>; SLOTS],
    t: [MaybeUninit<f32>; SLOTS],
    sp: usize,
}

impl Stack {
    #[inline(always)]
    pub(crate) fn new() -> Self {
        Self {
            child: [const { MaybeUninit::uninit() }; SLOTS],
            meta: [const { MaybeUninit::uninit() }; SLOTS],
            t: [const { MaybeUninit::uninit() }; SLOTS],
            sp: 0,
        }
    }

    #[inline(always)]
    fn push(&mut self, child: u32, meta: u32, t: f32) {
        debug_assert!(self.sp < STACK_SIZE);
        self.child[self.sp].write(child);
        self.meta[self.sp].write(meta);
        self.t[self.sp].write(t);
        self.sp += 1;
    }

    /// The top entry `(child, meta)`, removed, without its distance; `None` when empty. The
    /// pop of occlusion queries, whose pushes ([`push_rest`], [`push_rest_avx2`]) need not
    /// write the distances.
    #[inline(always)]
    pub(crate) fn pop_any(&mut self) -> Option<(u32, u32)> {
        if self.sp == 0 {
            return None;
        }
        self.sp -= 1;
        let i = self.sp;
        debug_assert!(i < SLOTS);
        // SAFETY: as in `pop`; only the child and meta arrays are read, which every push writes.
        unsafe { Some((self.child.get_unchecked(i).assume_init(), self.meta.get_unchecked(i).assume_init())) }
    }

    /// The top entry `(child, meta, entry distance)`, removed; `None` when empty. Only for
    /// stacks whose every entry was pushed with its distance (closest-hit queries).
    #[inline(always)]
    pub(crate) fn pop(&mut self) -> Option<(u32, u32, f32)> {
        if self.sp == 0 {
            return None;
        }
        self.sp -= 1;
        let i = self.sp;
        debug_assert!(i < SLOTS);
        // SAFETY: `sp` never exceeds `SLOTS` (every push checks the room it writes), so `i`
        // is in bounds; entries below the old `sp` have been written by `push` or the
        // closest-hit vector stores, distances included.
        unsafe {
            Some((
                self.child.get_unchecked(i).assume_init(),
                self.meta.get_unchecked(i).assume_init(),
                self.t.get_unchecked(i).assume_init(),
            ))
        }
    }
}

/// The sort key of child `lane` entered at distance `t` (see the module docs): larger keys
/// are farther. For `t ≥ 0` the bits of `t` order as the distances do; a negative `t` (only
/// with a negative `t_min`) sorts as farthest, which changes the order of the visit, never
/// its result.
#[inline(always)]
pub(crate) fn sort_key(t: f32, lane: usize) -> u32 {
    (t.to_bits() & !15) | 8 | (7 - lane as u32)
}

/// The lane of a key made by [`sort_key`].
#[inline(always)]
fn key_lane(key: u32) -> usize {
    7 - (key & 7) as usize
}

/// Closest hit, two or more children entered (`mask`, with entry distances `t`): pushes all
/// but the nearest, farthest first, and returns the nearest's `(child, meta)`.
#[inline(always)]
pub(crate) fn push_sorted(n: &Node, mask: u32, t: &[f32; WIDTH], stack: &mut Stack) -> (u32, u32) {
    let mut keys = [0u32; WIDTH];
    let mut k = 0;
    let mut m = mask;
    while m != 0 {
        let i = m.trailing_zeros() as usize;
        m &= m - 1;
        // Insertion sort, descending.
        let key = sort_key(t[i], i);
        let mut j = k;
        while j > 0 && keys[j - 1] < key {
            keys[j] = keys[j - 1];
            j -= 1;
        }
        keys[j] = key;
        k += 1;
    }
    for &key in &keys[..k - 1] {
        let i = key_lane(key);
        stack.push(n.child[i], n.meta[i], t[i]);
    }
    let i = key_lane(keys[k - 1]);
    (n.child[i], n.meta[i])
}

/// Occlusion, two or more children entered: pushes all but the lowest lane, in lane order,
/// and returns the lowest lane's `(child, meta)`.
#[inline(always)]
pub(crate) fn push_rest(n: &Node, mask: u32, stack: &mut Stack) -> (u32, u32) {
    let first = mask.trailing_zeros() as usize;
    let mut m = mask & (mask - 1);
    while m != 0 {
        let i = m.trailing_zeros() as usize;
        m &= m - 1;
        stack.push(n.child[i], n.meta[i], 0.0);
    }
    (n.child[first], n.meta[first])
}

/// The lanes of the set bits of each 8-bit mask, lowest first, one byte each (unused bytes 0).
#[cfg(target_arch = "x86_64")]
static COMPRESS: [u64; 256] = {
    let mut t = [0u64; 256];
    let mut m = 0;
    while m < 256 {
        let (mut v, mut k, mut lane) = (0u64, 0, 0);
        while lane < 8 {
            if m & (1 << lane) != 0 {
                v |= (lane as u64) << (8 * k);
                k += 1;
            }
            lane += 1;
        }
        t[m] = v;
        m += 1;
    }
    t
};

/// [`push_sorted`] on the AVX2 path: the keys sorted in one register by a depth-six network of
/// 19 compare-exchanges, then the children, their metadata and distances permuted into that
/// order and stored eight at a time. Same keys, so the same order as [`push_sorted`].
///
/// `entered` is all ones in the lanes set in `mask`, zero in the others.
///
/// # Safety
/// The CPU must support AVX2 and POPCNT; `mask` must have at least two bits set.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,popcnt")]
#[inline]
pub(crate) unsafe fn push_sorted_avx2(
    n: &Node,
    mask: u32,
    t: std::arch::x86_64::__m256,
    entered: std::arch::x86_64::__m256,
    stack: &mut Stack,
) -> (u32, u32) {
    use std::arch::x86_64::*;
    // One layer of compare-exchanges: lane i meets lane `partner[i]`; the lanes set in `HI`
    // keep the larger key of their pair, the others the smaller.
    #[inline(always)]
    unsafe fn layer<const HI: i32>(v: __m256i, partner: __m256i) -> __m256i {
        // SAFETY: AVX2 is enabled on the caller.
        unsafe {
            let p = _mm256_permutevar8x32_epi32(v, partner);
            _mm256_blend_epi32::<HI>(_mm256_min_epu32(v, p), _mm256_max_epu32(v, p))
        }
    }
    // SAFETY (whole body): AVX2 is enabled on this function; the stores write lanes
    // `sp .. sp + 8` of arrays of `STACK_SIZE + 8` slots, and `sp + 8 <= SLOTS` is asserted.
    unsafe {
        let lanes = _mm256_setr_epi32(7, 6, 5, 4, 3, 2, 1, 0);
        let bits = _mm256_and_si256(_mm256_castps_si256(t), _mm256_set1_epi32(!15));
        let keys = _mm256_or_si256(bits, _mm256_or_si256(_mm256_set1_epi32(8), lanes));
        // Lanes not entered get key 0, below every real key.
        let mut v = _mm256_and_si256(keys, _mm256_castps_si256(entered));
        // The 19-comparator, depth-6 network for eight inputs:
        // (0,2)(1,3)(4,6)(5,7) (0,4)(1,5)(2,6)(3,7) (0,1)(2,3)(4,5)(6,7) (2,4)(3,5) (1,4)(3,6)
        // (1,2)(3,4)(5,6). In each layer the blend mask marks the lower lane of every pair,
        // which takes the maximum (lanes in no pair meet themselves).
        v = layer::<0b0011_0011>(v, _mm256_setr_epi32(2, 3, 0, 1, 6, 7, 4, 5));
        v = layer::<0b0000_1111>(v, _mm256_setr_epi32(4, 5, 6, 7, 0, 1, 2, 3));
        v = layer::<0b0101_0101>(v, _mm256_setr_epi32(1, 0, 3, 2, 5, 4, 7, 6));
        v = layer::<0b0000_1100>(v, _mm256_setr_epi32(0, 1, 4, 5, 2, 3, 6, 7));
        v = layer::<0b0000_1010>(v, _mm256_setr_epi32(0, 4, 2, 6, 1, 5, 3, 7));
        v = layer::<0b0010_1010>(v, _mm256_setr_epi32(0, 2, 1, 4, 3, 6, 5, 7));
        // Lanes of the sorted keys (garbage past the entered ones, never read).
        let order = _mm256_sub_epi32(_mm256_set1_epi32(7), _mm256_and_si256(v, _mm256_set1_epi32(7)));
        let child = _mm256_permutevar8x32_epi32(_mm256_load_si256(n.child.as_ptr().cast()), order);
        let meta = _mm256_permutevar8x32_epi32(_mm256_load_si256(n.meta.as_ptr().cast()), order);
        let dist = _mm256_permutevar8x32_ps(t, order);
        let sp = stack.sp;
        let k = mask.count_ones() as usize;
        debug_assert!(k >= 2 && sp + k - 1 <= STACK_SIZE);
        // The tree's depth bound keeps `sp` within `STACK_SIZE`; checked here all the same,
        // as the unchecked stores below rely on it (one predictable branch).
        assert!(sp + WIDTH <= SLOTS, "traversal stack overflow");
        _mm256_storeu_si256(stack.child.as_mut_ptr().add(sp).cast(), child);
        _mm256_storeu_si256(stack.meta.as_mut_ptr().add(sp).cast(), meta);
        _mm256_storeu_ps(stack.t.as_mut_ptr().add(sp).cast(), dist);
        // The nearest is the last entered lane of the sorted order: descend into it, keep
        // the `k − 1` before it.
        stack.sp = sp + k - 1;
        // SAFETY: `k ≤ 8`, so `sp + k − 1 < sp + WIDTH ≤ SLOTS` (asserted above); the
        // stores just wrote that entry.
        (stack.child.get_unchecked(sp + k - 1).assume_init(), stack.meta.get_unchecked(sp + k - 1).assume_init())
    }
}

/// [`push_sorted`] for exactly two children entered (the most common case of several): one
/// comparison of their keys instead of the sorting network, the same order.
///
/// # Safety
/// The CPU must support AVX2; `mask` must have exactly two bits set.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
pub(crate) unsafe fn push_two_avx2(n: &Node, mask: u32, t: std::arch::x86_64::__m256, stack: &mut Stack) -> (u32, u32) {
    debug_assert_eq!(mask.count_ones(), 2);
    let mut d = [0f32; WIDTH];
    // SAFETY: AVX is enabled on this function; an unaligned store into a local array.
    unsafe { std::arch::x86_64::_mm256_storeu_ps(d.as_mut_ptr(), t) };
    // (`& 7`: `mask` has two bits among the eight lanes, so the lanes are below 8 anyway;
    // said so, the indexing below needs no bounds checks.)
    let a = mask.trailing_zeros() as usize & 7;
    let b = (mask & (mask - 1)).trailing_zeros() as usize & 7;
    // Which is nearer is a coin toss to the branch predictor: selected without a branch.
    let a_far = sort_key(d[a], a) > sort_key(d[b], b);
    let (far, near) = (std::hint::select_unpredictable(a_far, a, b), std::hint::select_unpredictable(a_far, b, a));
    stack.push(n.child[far], n.meta[far], d[far]);
    (n.child[near], n.meta[near])
}

/// [`push_rest`] on the AVX2 path: the entered lanes but the first compressed with a table
/// and stored eight at a time. Same entries in the same order as [`push_rest`]; their
/// distances are not written (occlusion pops with [`Stack::pop_any`]).
///
/// # Safety
/// The CPU must support AVX2 and POPCNT; `mask` must have at least one bit set.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,popcnt")]
#[inline]
pub(crate) unsafe fn push_rest_avx2(n: &Node, mask: u32, stack: &mut Stack) -> (u32, u32) {
    use std::arch::x86_64::*;
    let first = mask.trailing_zeros() as usize;
    let rest = mask & (mask - 1);
    // SAFETY: AVX2 is enabled on this function; `rest < 256` indexes the table; the stores
    // write lanes `sp .. sp + 8` of arrays of `STACK_SIZE + 8` slots (asserted below).
    unsafe {
        let order = _mm256_cvtepu8_epi32(_mm_cvtsi64_si128(COMPRESS[rest as usize] as i64));
        let child = _mm256_permutevar8x32_epi32(_mm256_load_si256(n.child.as_ptr().cast()), order);
        let meta = _mm256_permutevar8x32_epi32(_mm256_load_si256(n.meta.as_ptr().cast()), order);
        let sp = stack.sp;
        debug_assert!(sp + rest.count_ones() as usize <= STACK_SIZE);
        assert!(sp + WIDTH <= SLOTS, "traversal stack overflow");
        _mm256_storeu_si256(stack.child.as_mut_ptr().add(sp).cast(), child);
        _mm256_storeu_si256(stack.meta.as_mut_ptr().add(sp).cast(), meta);
        stack.sp = sp + rest.count_ones() as usize;
    }
    (n.child[first], n.meta[first])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bvh::META_INTERIOR;
    use pathtracer_math::Pcg32;

    fn node() -> Node {
        let mut n = Node::EMPTY;
        for i in 0..WIDTH {
            n.child[i] = 100 + i as u32;
            n.meta[i] = if i % 3 == 0 { META_INTERIOR } else { i as u32 };
        }
        n
    }

    fn drain(stack: &mut Stack) -> Vec<(u32, u32, u32)> {
        let mut out = Vec::new();
        while let Some((c, m, t)) = stack.pop() {
            out.push((c, m, t.to_bits()));
        }
        out
    }

    fn drain_any(stack: &mut Stack) -> Vec<(u32, u32)> {
        std::iter::from_fn(|| stack.pop_any()).collect()
    }

    /// The scalar order is the definition: nearest descended, the rest popped nearest first,
    /// near ties higher lane first. Distances are drawn from a few values so that exact ties and
    /// 16-ulp near ties are frequent.
    #[test]
    fn scalar_order_is_nearest_first_with_lane_ties() {
        let n = node();
        let mut rng = Pcg32::new(7, 1);
        for _ in 0..5_000 {
            let mask = rng.next_u32() & 0xff;
            if mask.count_ones() < 2 {
                continue;
            }
            let base = [0.0f32, 1.0, 1.5, 2.0];
            let t: [f32; WIDTH] = std::array::from_fn(|_| {
                let b = base[(rng.next_u32() % 4) as usize];
                f32::from_bits(b.to_bits() + rng.next_u32() % 3)
            });
            let mut stack = Stack::new();
            let first = push_sorted(&n, mask, &t, &mut stack);
            let mut visit = vec![first];
            visit.extend(drain(&mut stack).iter().map(|&(c, m, _)| (c, m)));
            let mut expect: Vec<usize> = (0..WIDTH).filter(|&i| mask & (1 << i) != 0).collect();
            expect.sort_by_key(|&i| (t[i].to_bits() & !15, std::cmp::Reverse(i)));
            let expect: Vec<(u32, u32)> = expect.iter().map(|&i| (n.child[i], n.meta[i])).collect();
            assert_eq!(visit, expect, "mask {mask:08b} t {t:?}");
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_pushes_match_the_scalar_ones() {
        if !crate::SimdPath::Avx2.is_supported() {
            return;
        }
        let n = node();
        let mut rng = Pcg32::new(11, 3);
        for round in 0..20_000 {
            let mask = rng.next_u32() & 0xff;
            if mask.count_ones() < 2 {
                continue;
            }
            let t: [f32; WIDTH] = std::array::from_fn(|_| match rng.next_u32() % 4 {
                0 => 0.0,
                1 => 1.0 + (rng.next_u32() % 40) as f32 * 1e-7,
                2 => f32::from_bits(rng.next_u32() >> 2),
                _ => rng.next_f32() * 100.0,
            });
            // A partly filled stack, so the vector stores land at an offset.
            let depth = (round % 5) as u32;
            let (mut a, mut b) = (Stack::new(), Stack::new());
            for j in 0..depth {
                a.push(j, j, j as f32);
                b.push(j, j, j as f32);
            }
            let first_a = push_sorted(&n, mask, &t, &mut a);
            if mask.count_ones() == 2 {
                let mut c = Stack::new();
                for j in 0..depth {
                    c.push(j, j, j as f32);
                }
                // SAFETY: AVX2 was just detected; `mask` has two bits.
                let first_c =
                    unsafe { push_two_avx2(&n, mask, std::arch::x86_64::_mm256_loadu_ps(t.as_ptr()), &mut c) };
                let mut a2 = Stack::new();
                for j in 0..depth {
                    a2.push(j, j, j as f32);
                }
                assert_eq!(push_sorted(&n, mask, &t, &mut a2), first_c, "mask {mask:08b} t {t:?}");
                assert_eq!(drain(&mut a2), drain(&mut c), "mask {mask:08b} t {t:?}");
            }
            // SAFETY: AVX2 and POPCNT were just detected; `mask` has two or more bits.
            let entered: [u32; WIDTH] = std::array::from_fn(|i| if mask & (1 << i) != 0 { u32::MAX } else { 0 });
            let first_b = unsafe {
                use std::arch::x86_64::*;
                let entered = _mm256_castsi256_ps(_mm256_loadu_si256(entered.as_ptr().cast()));
                push_sorted_avx2(&n, mask, _mm256_loadu_ps(t.as_ptr()), entered, &mut b)
            };
            assert_eq!(first_a, first_b, "mask {mask:08b} t {t:?}");
            assert_eq!(drain(&mut a), drain(&mut b), "mask {mask:08b} t {t:?}");

            // Occlusion's AVX2 push also takes a single child (its contract, though the
            // traversal now descends into a lone child without it): a mask with one bit.
            let single = 1 << (round % 8);
            for mask in [mask, single] {
                let (mut a, mut b) = (Stack::new(), Stack::new());
                for j in 0..depth {
                    a.push(j, j, 0.0);
                    b.push(j, j, 0.0);
                }
                let first_a = push_rest(&n, mask, &mut a);
                // SAFETY: as above.
                let first_b = unsafe { push_rest_avx2(&n, mask, &mut b) };
                assert_eq!(first_a, first_b, "mask {mask:08b}");
                assert_eq!(drain_any(&mut a), drain_any(&mut b), "mask {mask:08b}");
            }
        }
    }
}
