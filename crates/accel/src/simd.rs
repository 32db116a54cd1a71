//! The ray–box slab test, one box (`SlabRay::entry`, the tests' reference) or the eight
//! children of a [`Node`] at once: [`SlabRay::hit8_avx2`] (one 8-lane AVX pass, x86-64 CPUs with AVX2),
//! [`SlabRay::hit8`] (two 4-lane SSE passes on x86-64, where SSE2 is always present; a scalar
//! loop elsewhere). All of them do the same operations in the same order (no FMA), so they
//! return bit-identical masks and distances; the tests check it.
use crate::bvh::{Node, WIDTH};
#[cfg(test)]
use pathtracer_math::Bounds3;
use pathtracer_math::Ray;

/// `1 + 2·γ(3)` (pbrt-v4): the far slab distances are scaled by this so that rounding never
/// culls a box the ray really passes through. It is folded into the per-ray reciprocal used
/// for the far planes; the one extra rounding that adds is far inside the margin.
const FAR_SCALE: f32 = 1.0 + 2.0 * gamma(3);

const fn gamma(n: u32) -> f32 {
    let e = f32::EPSILON * 0.5 * n as f32;
    e / (1.0 - e)
}

/// The octant of a ray's direction: bit `a` set when the direction is negative on axis `a`
/// (a negative zero counts as negative, as `1/−0 = −∞` does for [`SlabRay`]).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(crate) fn octant(ray: &Ray) -> u32 {
    u32::from(ray.d.x.is_sign_negative())
        | u32::from(ray.d.y.is_sign_negative()) << 1
        | u32::from(ray.d.z.is_sign_negative()) << 2
}

/// Per-ray constants of the slab test.
///
/// A plane's distance is computed as `(o − plane) · (−1/d)`, the same value as the textbook
/// `(plane − o) · (1/d)` (negating both factors changes no bit of a product, and `o − plane`
/// is exactly `−(plane − o)`), but with the node's row as the subtraction's second operand,
/// which x86 can read straight from memory: no separate load per row. Only the sign of a zero
/// distance (the origin on a plane) can differ. With `t_min ≥ 0` (every ray the renderer
/// traces) nothing sees it: the running maximum starts at `t_min` and keeps it on equal
/// zeros, and the comparisons treat ±0 alike. With a negative `t_min` it can change the order
/// in which that node's children are visited, which decides only between primitives hit at
/// exactly the same `t`.
pub(crate) struct SlabRay {
    o: [f32; 3],
    /// `−1/d`.
    neg_inv: [f32; 3],
    /// `−(1/d) · (1 + 2·γ(3))`, for the far planes.
    neg_inv_far: [f32; 3],
    /// Row of [`Node::bounds`] holding the near plane on each axis (`a`, or `3 + a` when the
    /// direction is negative); the far plane is the other one.
    near: [usize; 3],
}

impl SlabRay {
    #[inline]
    pub(crate) fn new(ray: &Ray) -> Self {
        let inv = ray.d.recip();
        // `1/−0 = −∞`, so a negative zero counts as negative, consistently with `neg_inv`.
        let near = |a: usize, neg: bool| if neg { 3 + a } else { a };
        Self {
            o: ray.o.to_array(),
            neg_inv: (-inv).to_array(),
            neg_inv_far: (-(inv * FAR_SCALE)).to_array(),
            near: [near(0, inv.x < 0.0), near(1, inv.y < 0.0), near(2, inv.z < 0.0)],
        }
    }

    /// The octant of the ray's direction: bit `a` set when the direction is negative on axis
    /// `a` (a negative zero counts as negative), that is when the near plane on that axis is
    /// the box's upper bound.
    #[cfg(any(test, target_arch = "x86_64"))]
    #[inline(always)]
    pub(crate) fn octant(&self) -> u32 {
        u32::from(self.near[0] == 3) | u32::from(self.near[1] == 4) << 1 | u32::from(self.near[2] == 5) << 2
    }

    /// Entry distance of the ray into `b` clipped to `(t_min, t_max)`, or `+∞` on a miss.
    ///
    /// The near and far planes are picked by the sign of the direction, so no per-axis
    /// min/max is needed. For a zero direction component the distances are `±∞`, or `NaN`
    /// (`0·∞`) when the origin lies on the slab's plane; the comparisons below ignore `NaN`,
    /// which makes that axis impose no constraint (the origin is inside the closed slab).
    /// The reference the eight-box kernels are tested against (the traversal no longer tests
    /// the scene's box on its own).
    #[cfg(test)]
    pub(crate) fn entry(&self, b: &Bounds3, t_min: f32, t_max: f32) -> f32 {
        let mut t0 = t_min;
        let mut t1 = t_max;
        for a in 0..3 {
            let (lo, hi) = if self.near[a] == a { (b.min[a], b.max[a]) } else { (b.max[a], b.min[a]) };
            let tn = (self.o[a] - lo) * self.neg_inv[a];
            let tf = (self.o[a] - hi) * self.neg_inv_far[a];
            if tn > t0 {
                t0 = tn;
            }
            if tf < t1 {
                t1 = tf;
            }
        }
        if t0 <= t1 { t0 } else { f32::INFINITY }
    }

    /// The slab test against the eight child boxes of `n` on the baseline path: a mask of the
    /// children entered (bit `i` for child `i`) and their entry distances (meaningful for set
    /// bits only). Same arithmetic, `NaN` rules and results as `SlabRay::entry`, lane by
    /// lane; unused slots have inverted boxes and are never entered.
    #[inline(always)]
    pub(crate) fn hit8(&self, n: &Node, t_min: f32, t_max: f32) -> (u32, [f32; WIDTH]) {
        #[cfg(target_arch = "x86_64")]
        {
            // SAFETY: SSE and SSE2 are part of the x86-64 baseline; `Node` is 64-byte aligned,
            // so its rows of eight `f32` and their halves are 16-byte aligned.
            unsafe { self.hit8_sse(n, t_min, t_max) }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            self.hit8_scalar(n, t_min, t_max)
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    unsafe fn hit8_sse(&self, n: &Node, t_min: f32, t_max: f32) -> (u32, [f32; WIDTH]) {
        use std::arch::x86_64::*;
        // SAFETY (whole body): aligned loads of the node's rows; SSE2 is baseline on x86-64.
        unsafe {
            let mut out = [0f32; WIDTH];
            let mut mask = 0;
            for half in 0..2 {
                let mut t0 = _mm_set1_ps(t_min);
                let mut t1 = _mm_set1_ps(t_max);
                for a in 0..3 {
                    let near = self.near[a];
                    let far = if near == a { 3 + a } else { a };
                    let o = _mm_set1_ps(self.o[a]);
                    let neg_inv = _mm_set1_ps(self.neg_inv[a]);
                    let neg_inv_far = _mm_set1_ps(self.neg_inv_far[a]);
                    let lo = _mm_load_ps(n.bounds[near].as_ptr().add(4 * half));
                    let hi = _mm_load_ps(n.bounds[far].as_ptr().add(4 * half));
                    let tn = _mm_mul_ps(_mm_sub_ps(o, lo), neg_inv);
                    let tf = _mm_mul_ps(_mm_sub_ps(o, hi), neg_inv_far);
                    // `maxps`/`minps` return the second operand when either is NaN: a NaN
                    // distance leaves the running bound as it is, like `entry`'s comparisons.
                    t0 = _mm_max_ps(tn, t0);
                    t1 = _mm_min_ps(tf, t1);
                }
                mask |= (_mm_movemask_ps(_mm_cmple_ps(t0, t1)) as u32) << (4 * half);
                _mm_storeu_ps(out.as_mut_ptr().add(4 * half), t0);
            }
            (mask, out)
        }
    }

    /// [`SlabRay::hit8`] in one pass of 8-lane AVX operations (the same operations, so the
    /// same bits), the distances and the mask also left in registers. The ray's direction lies in octant `OCT`
    /// ([`SlabRay::octant`]), so the rows of the near and far planes are constants.
    ///
    /// # Safety
    /// The CPU must support AVX2 (checked once by the caller).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(crate) unsafe fn hit8_avx2<const OCT: u32>(
        &self,
        n: &Node,
        t_min: f32,
        t_max: f32,
    ) -> (u32, std::arch::x86_64::__m256, std::arch::x86_64::__m256) {
        debug_assert_eq!(self.octant(), OCT);
        use std::arch::x86_64::*;
        // SAFETY (whole body): `Node` is 64-byte aligned, so its rows of eight `f32` are
        // 32-byte aligned; AVX is enabled on this function.
        unsafe {
            let mut t0 = _mm256_set1_ps(t_min);
            let mut t1 = _mm256_set1_ps(t_max);
            for a in 0..3 {
                let (near, far) = if OCT >> a & 1 == 1 { (3 + a, a) } else { (a, 3 + a) };
                let o = _mm256_set1_ps(self.o[a]);
                let neg_inv = _mm256_set1_ps(self.neg_inv[a]);
                let neg_inv_far = _mm256_set1_ps(self.neg_inv_far[a]);
                let lo = _mm256_load_ps(n.bounds[near].as_ptr());
                let hi = _mm256_load_ps(n.bounds[far].as_ptr());
                let tn = _mm256_mul_ps(_mm256_sub_ps(o, lo), neg_inv);
                let tf = _mm256_mul_ps(_mm256_sub_ps(o, hi), neg_inv_far);
                t0 = _mm256_max_ps(tn, t0);
                t1 = _mm256_min_ps(tf, t1);
            }
            let entered = _mm256_cmp_ps::<_CMP_LE_OQ>(t0, t1);
            (_mm256_movemask_ps(entered) as u32, t0, entered)
        }
    }

    /// The portable version of [`SlabRay::hit8`] (also checked against it in the tests).
    #[cfg_attr(target_arch = "x86_64", allow(dead_code))]
    #[inline(always)]
    pub(crate) fn hit8_scalar(&self, n: &Node, t_min: f32, t_max: f32) -> (u32, [f32; WIDTH]) {
        let mut mask = 0;
        let mut out = [0f32; WIDTH];
        for (i, t) in out.iter_mut().enumerate() {
            let mut t0 = t_min;
            let mut t1 = t_max;
            for a in 0..3 {
                let near = self.near[a];
                let far = if near == a { 3 + a } else { a };
                let tn = (self.o[a] - n.bounds[near][i]) * self.neg_inv[a];
                let tf = (self.o[a] - n.bounds[far][i]) * self.neg_inv_far[a];
                if tn > t0 {
                    t0 = tn;
                }
                if tf < t1 {
                    t1 = tf;
                }
            }
            *t = t0;
            mask |= u32::from(t0 <= t1) << i;
        }
        (mask, out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pathtracer_math::Pcg32;

    /// The slab test's form `(o − plane) · (−1/d)` gives the bits of the textbook
    /// `(plane − o) · (1/d)` for every input, up to the sign of a zero (the origin on the plane)
    /// and NaN payloads: so the hits of the traversal are those of the textbook test.
    #[test]
    fn negated_distance_form_is_the_textbook_distance() {
        let mut rng = Pcg32::new(5, 9);
        let special = [0.0, -0.0, 1.0, -1.0, 1e-30, -3e38, f32::MIN_POSITIVE, 1e-45, f32::INFINITY, f32::NEG_INFINITY];
        let pick = |rng: &mut Pcg32| match rng.next_u32() % 4 {
            0 => special[(rng.next_u32() % special.len() as u32) as usize],
            1 => f32::from_bits(rng.next_u32()),
            _ => (rng.next_f32() - 0.5) * 10f32.powi((rng.next_u32() % 20) as i32 - 10),
        };
        let (mut zeros, mut checked) = (0, 0);
        for _ in 0..1_000_000 {
            let (plane, o, d) = (pick(&mut rng), pick(&mut rng), pick(&mut rng));
            let o = if rng.next_u32().is_multiple_of(8) { plane } else { o };
            let inv = 1.0 / d;
            for scale in [1.0, FAR_SCALE] {
                let textbook = (plane - o) * (inv * scale);
                let ours = (o - plane) * -(inv * scale);
                if textbook == 0.0 && ours == 0.0 {
                    zeros += 1;
                } else if !(textbook.is_nan() && ours.is_nan()) {
                    assert_eq!(ours.to_bits(), textbook.to_bits(), "plane {plane} o {o} d {d} scale {scale}");
                }
                checked += 1;
            }
        }
        assert!(zeros > 10_000 && checked == 2_000_000);
    }
}
