//! Lane vectors for the vector stage of [`super::lanes`]: [`W`] `f32`s ([`F`]), masks
//! ([`M`]) and 3-vectors of lanes ([`V`]), each operation lane by lane with exactly the scalar
//! operation (IEEE `+ − × ÷ √`, `f32::min`/`max`/`abs`/`copysign`), so that a lane's result is bit
//! for bit what the scalar code computes. The fixed-length loops compile to vector
//! instructions.
#![allow(clippy::needless_range_loop, reason = "indexed loops over the lanes are what vectorizes")]
use pathtracer_math::Vec3;
use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

/// The lanes of one vector: eight `f32`s (one AVX register).
pub(super) const W: usize = 8;

/// One `f32` per lane.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(super) struct F(pub(super) [f32; W]);

/// One condition per lane, as a word of all ones (true) or zeros (false), so that masks
/// combine and select with bitwise vector instructions.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(super) struct M(pub(super) [u32; W]);

/// A 3-vector per lane, by components.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(super) struct V {
    pub(super) x: F,
    pub(super) y: F,
    pub(super) z: F,
}

// Plain indexed loops over the lanes: LLVM turns these into vector instructions (it does
// not for `array::from_fn` and `array::map`).

#[inline(always)]
fn map1(a: [f32; W], f: impl Fn(f32) -> f32) -> [f32; W] {
    let mut r = [0.0; W];
    for i in 0..W {
        r[i] = f(a[i]);
    }
    r
}

#[inline(always)]
fn map2(a: [f32; W], b: [f32; W], f: impl Fn(f32, f32) -> f32) -> [f32; W] {
    let mut r = [0.0; W];
    for i in 0..W {
        r[i] = f(a[i], b[i]);
    }
    r
}

#[inline(always)]
fn mask2(a: [u32; W], b: [u32; W], f: impl Fn(u32, u32) -> u32) -> M {
    let mut r = [0; W];
    for i in 0..W {
        r[i] = f(a[i], b[i]);
    }
    M(r)
}

#[inline(always)]
fn cmp(a: [f32; W], b: [f32; W], f: impl Fn(f32, f32) -> bool) -> M {
    let mut r = [0; W];
    for i in 0..W {
        r[i] = mask(f(a[i], b[i]));
    }
    M(r)
}

/// A condition as a mask word.
#[inline(always)]
fn mask(c: bool) -> u32 {
    if c { u32::MAX } else { 0 }
}

impl F {
    #[inline(always)]
    pub(super) fn splat(v: f32) -> Self {
        Self([v; W])
    }

    #[inline(always)]
    pub(super) fn from_fn(f: impl FnMut(usize) -> f32) -> Self {
        Self(std::array::from_fn(f))
    }

    #[inline(always)]
    pub(super) fn sqrt(self) -> Self {
        Self(map1(self.0, f32::sqrt))
    }

    #[inline(always)]
    pub(super) fn abs(self) -> Self {
        Self(map1(self.0, f32::abs))
    }

    /// `f32::min` lane by lane.
    #[inline(always)]
    pub(super) fn min(self, o: Self) -> Self {
        Self(map2(self.0, o.0, f32::min))
    }

    /// `f32::max` lane by lane.
    #[inline(always)]
    pub(super) fn max(self, o: Self) -> Self {
        Self(map2(self.0, o.0, f32::max))
    }

    /// `f32::copysign` lane by lane.
    #[inline(always)]
    pub(super) fn copysign(self, sign: Self) -> Self {
        Self(map2(self.0, sign.0, f32::copysign))
    }

    #[inline(always)]
    pub(super) fn lt(self, o: Self) -> M {
        cmp(self.0, o.0, |a, b| a < b)
    }

    #[inline(always)]
    pub(super) fn le(self, o: Self) -> M {
        cmp(self.0, o.0, |a, b| a <= b)
    }

    #[inline(always)]
    pub(super) fn ge(self, o: Self) -> M {
        cmp(self.0, o.0, |a, b| a >= b)
    }

    #[inline(always)]
    pub(super) fn gt(self, o: Self) -> M {
        cmp(self.0, o.0, |a, b| a > b)
    }

    #[inline(always)]
    pub(super) fn eq(self, o: Self) -> M {
        cmp(self.0, o.0, |a, b| a == b)
    }

    /// `f32::is_finite` lane by lane: `|x| < ∞`.
    #[inline(always)]
    pub(super) fn is_finite(self) -> M {
        self.abs().lt(F::splat(f32::INFINITY))
    }

    /// `f32::is_infinite` lane by lane: `|x| = ∞`.
    #[inline(always)]
    pub(super) fn is_infinite(self) -> M {
        self.abs().eq(F::splat(f32::INFINITY))
    }
}

impl M {
    /// The conditions `f(lane)`.
    #[inline(always)]
    pub(super) fn from_fn(f: impl Fn(usize) -> bool) -> Self {
        Self(std::array::from_fn(|i| mask(f(i))))
    }

    /// Whether lane `i`'s condition holds.
    #[inline(always)]
    pub(super) fn get(self, i: usize) -> bool {
        self.0[i] != 0
    }

    /// `a` where the lane's condition holds, else `b` (bitwise, so exactly `a` or `b`).
    #[inline(always)]
    pub(super) fn select(self, a: F, b: F) -> F {
        let mut r = [0.0; W];
        for i in 0..W {
            r[i] = f32::from_bits((self.0[i] & a.0[i].to_bits()) | (!self.0[i] & b.0[i].to_bits()));
        }
        F(r)
    }

    /// [`M::select`] on each component.
    #[inline(always)]
    pub(super) fn select_v(self, a: V, b: V) -> V {
        V { x: self.select(a.x, b.x), y: self.select(a.y, b.y), z: self.select(a.z, b.z) }
    }

    /// Lane by lane equality of two masks.
    #[inline(always)]
    pub(super) fn eq(self, o: Self) -> Self {
        mask2(self.0, o.0, |a, b| !(a ^ b))
    }
}

macro_rules! binop {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for F {
            type Output = F;
            #[inline(always)]
            fn $f(self, o: F) -> F {
                F(map2(self.0, o.0, |a, b| a $op b))
            }
        }
        impl $tr<f32> for F {
            type Output = F;
            #[inline(always)]
            fn $f(self, o: f32) -> F {
                F(map1(self.0, |a| a $op o))
            }
        }
        impl $tr<F> for f32 {
            type Output = F;
            #[inline(always)]
            fn $f(self, o: F) -> F {
                F(map1(o.0, |b| self $op b))
            }
        }
    };
}
binop!(Add, add, +);
binop!(Sub, sub, -);
binop!(Mul, mul, *);
binop!(Div, div, /);

impl Neg for F {
    type Output = F;
    #[inline(always)]
    fn neg(self) -> F {
        F(map1(self.0, |a| -a))
    }
}

impl BitAnd for M {
    type Output = M;
    #[inline(always)]
    fn bitand(self, o: M) -> M {
        mask2(self.0, o.0, |a, b| a & b)
    }
}

impl BitOr for M {
    type Output = M;
    #[inline(always)]
    fn bitor(self, o: M) -> M {
        mask2(self.0, o.0, |a, b| a | b)
    }
}

impl Not for M {
    type Output = M;
    #[inline(always)]
    fn not(self) -> M {
        mask2(self.0, self.0, |a, _| !a)
    }
}

impl V {
    /// The lanes' vectors from `f(lane)`.
    #[inline(always)]
    pub(super) fn from_fn(f: impl Fn(usize) -> Vec3) -> Self {
        Self { x: F::from_fn(|i| f(i).x), y: F::from_fn(|i| f(i).y), z: F::from_fn(|i| f(i).z) }
    }

    /// The same vector in every lane.
    #[inline(always)]
    pub(super) fn splat(v: Vec3) -> Self {
        Self { x: F::splat(v.x), y: F::splat(v.y), z: F::splat(v.z) }
    }

    /// Lane `i`'s vector.
    #[inline(always)]
    pub(super) fn lane(&self, i: usize) -> Vec3 {
        Vec3::new(self.x.0[i], self.y.0[i], self.z.0[i])
    }

    /// As `Vec3::dot`: `(x·x' + y·y') + z·z'`.
    #[inline(always)]
    pub(super) fn dot(self, o: V) -> F {
        self.x * o.x + self.y * o.y + self.z * o.z
    }

    /// Each component times the lane's `s` (`Vec3 * f32`).
    #[inline(always)]
    pub(super) fn scale(self, s: F) -> V {
        V { x: self.x * s, y: self.y * s, z: self.z * s }
    }

    /// Each component divided by the lane's `s` (`Vec3 / f32`).
    #[inline(always)]
    pub(super) fn div(self, s: F) -> V {
        V { x: self.x / s, y: self.y / s, z: self.z / s }
    }

    /// Component-wise product (`Vec3 * Vec3`).
    #[inline(always)]
    pub(super) fn mul(self, o: V) -> V {
        V { x: self.x * o.x, y: self.y * o.y, z: self.z * o.z }
    }

    #[inline(always)]
    pub(super) fn add(self, o: V) -> V {
        V { x: self.x + o.x, y: self.y + o.y, z: self.z + o.z }
    }

    #[inline(always)]
    pub(super) fn sub(self, o: V) -> V {
        V { x: self.x - o.x, y: self.y - o.y, z: self.z - o.z }
    }

    /// Whether all three components are zero (`== Vec3::ZERO`).
    #[inline(always)]
    pub(super) fn is_zero(self) -> M {
        let z = F::splat(0.0);
        self.x.eq(z) & self.y.eq(z) & self.z.eq(z)
    }
}

/// `geometry::offset_ray_origin(p, n)` lane by lane (its axis-by-axis definition): the origin
/// `p` moved off the surface along `n` by 256·n units in the last place of each coordinate,
/// or by n/65536 for coordinates within 1/32 of zero.
#[inline(always)]
pub(super) fn offset_ray_origin(p: V, n: V) -> V {
    #[inline(always)]
    fn axis(p: F, n: F) -> F {
        let mut r = [0.0; W];
        for i in 0..W {
            let (p, n) = (p.0[i], n.0[i]);
            let of_i = (256.0 * n) as i32;
            let bits = p.to_bits() as i32;
            let moved =
                f32::from_bits((if p < 0.0 { bits.wrapping_sub(of_i) } else { bits.wrapping_add(of_i) }) as u32);
            r[i] = if p.abs() < 1.0 / 32.0 { p + 1.0 / 65536.0 * n } else { moved };
        }
        F(r)
    }
    V { x: axis(p.x, n.x), y: axis(p.y, n.y), z: axis(p.z, n.z) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pathtracer_math::Pcg32;

    /// The lane version of the ray-origin offset is bit for bit the renderer's, near zero and
    /// far from it, on both sides.
    #[test]
    fn offset_ray_origin_matches_the_scalar_one() {
        let mut rng = Pcg32::new(3, 3);
        for round in 0..2000 {
            let scale = [1e-3, 0.05, 1.0, 300.0][round % 4];
            let v = |rng: &mut Pcg32| Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 2.0 - 1.0;
            let p: [Vec3; W] = std::array::from_fn(|_| v(&mut rng) * scale);
            let n: [Vec3; W] = std::array::from_fn(|_| v(&mut rng).normalize());
            let got = offset_ray_origin(V::from_fn(|l| p[l]), V::from_fn(|l| n[l]));
            for l in 0..W {
                let want = crate::geometry::offset_ray_origin(p[l], n[l]);
                assert_eq!(got.lane(l).to_array().map(f32::to_bits), want.to_array().map(f32::to_bits));
            }
        }
    }

    /// Selection is exact (bitwise), also for −0 and NaN, and the comparisons are IEEE's.
    #[test]
    fn masks_select_and_compare_like_scalar_code() {
        let a = F([-0.0, 1.0, f32::NAN, 2.0, -3.0, 0.0, f32::INFINITY, 5.0]);
        let b = F::splat(0.0);
        let m = a.ge(b);
        assert_eq!(m.0.map(|x| x != 0), a.0.map(|x| x >= 0.0));
        assert_eq!(a.lt(b).0.map(|x| x != 0), a.0.map(|x| x < 0.0));
        let s = m.select(a, F::splat(7.0));
        for i in 0..W {
            let want = if a.0[i] >= 0.0 { a.0[i] } else { 7.0 };
            assert_eq!(s.0[i].to_bits(), want.to_bits());
        }
        assert_eq!(a.is_finite().0.map(|x| x != 0), a.0.map(f32::is_finite));
        assert_eq!(a.is_infinite().0.map(|x| x != 0), a.0.map(f32::is_infinite));
        assert_eq!((!m).0.map(|x| x != 0), a.0.map(|x| !(x >= 0.0)));
    }
}
