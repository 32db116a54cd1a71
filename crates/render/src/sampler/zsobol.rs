//! The ZSobol sampler (Ahmed and Wonka 2020, as pbrt-v4's `ZSobolSampler`): one Sobol sequence
//! shared by all pixels in Z (Morton) order, so that neighbouring pixels' samples together
//! are well stratified and the error is distributed as blue noise.
use super::{Dims, owen_van_der_corput, sobol_2d, to_unit};
use pathtracer_math::{Vec2, hash_u64};

/// The 24 permutations of the four base-4 digits, in lexicographic order.
const PERMUTATIONS: [[u8; 4]; 24] = {
    let mut t = [[0u8; 4]; 24];
    let mut k = 0;
    let mut a = 0;
    while a < 4 {
        let mut b = 0;
        while b < 4 {
            let mut c = 0;
            while c < 4 {
                let d = 6 - a - b - c;
                if a != b && a != c && b != c {
                    t[k] = [a as u8, b as u8, c as u8, d as u8];
                    k += 1;
                }
                c += 1;
            }
            b += 1;
        }
        a += 1;
    }
    t
};

/// Sample i of pixel (x, y) is the point of Sobol index (Morton(x, y) · 2^L + i), L =
/// ⌈log₂ N⌉ for a job of N samples per pixel, with each base-4 digit of that index replaced
/// through a random permutation of {0, 1, 2, 3} chosen by a hash of the dimension and the
/// digits above it (with odd L, the lowest binary digit is flipped by such a hash), and the
/// point Owen-scrambled per dimension. The digit permutations keep blocks of 4^k consecutive
/// Morton indices (2^k × 2^k pixel squares) on blocks of Sobol indices, which is what makes
/// the pixels' errors negatively correlated. Needs the job's total N and the image size (the
/// number of Morton digits); sample indices i ≥ 2^L continue as generation ⌊i / 2^L⌋, whose
/// bits sit above the Morton digits (see the caveat in the [module documentation](super)).
/// Indices are taken modulo 2³² after this layout: images up to 2^((32 − L)/2) pixels wide
/// keep every digit.
#[derive(Clone, Debug)]
pub struct ZSobolSampler {
    seed: u64,
    log2_spp: u32,
    /// Bits of the Morton index and sample: 2·⌈log₂ max(w, h)⌉ + L.
    bits: u32,
    /// The unpermuted index of the current sample: generation, Morton index, sample.
    index: u64,
    dim: u32,
}

/// Spreads the low 32 bits of `v` to the even bits.
#[inline]
fn spread_bits(v: u32) -> u64 {
    let mut x = u64::from(v);
    x = (x | (x << 16)) & 0x0000_FFFF_0000_FFFF;
    x = (x | (x << 8)) & 0x00FF_00FF_00FF_00FF;
    x = (x | (x << 4)) & 0x0F0F_0F0F_0F0F_0F0F;
    x = (x | (x << 2)) & 0x3333_3333_3333_3333;
    (x | (x << 1)) & 0x5555_5555_5555_5555
}

impl ZSobolSampler {
    /// A sampler for the render seed `seed`, a job of `sample_count` samples per pixel and a
    /// full image of `width` × `height` pixels.
    #[must_use]
    pub fn new(seed: u64, sample_count: u32, width: u32, height: u32) -> Self {
        let log2_spp = sample_count.max(1).next_power_of_two().trailing_zeros();
        let res_bits = width.max(height).max(1).next_power_of_two().trailing_zeros();
        Self { seed, log2_spp, bits: 2 * res_bits + log2_spp, index: 0, dim: Dims::FIRST }
    }

    /// Starts sample `sample_index` of pixel (x, y).
    #[inline]
    pub fn start_pixel_sample(&mut self, pixel: [u32; 2], sample_index: u64) {
        let morton = spread_bits(pixel[0]) | (spread_bits(pixel[1]) << 1);
        let generation = sample_index >> self.log2_spp;
        let r = sample_index & ((1u64 << self.log2_spp) - 1);
        self.index = generation.checked_shl(self.bits).unwrap_or(0) | (morton << self.log2_spp) | r;
        self.dim = Dims::FIRST;
    }

    /// Makes `dim` the next dimension drawn.
    #[inline]
    pub fn set_dimension(&mut self, dim: u32) {
        self.dim = dim;
    }

    /// Moves past `n` dimensions without drawing them.
    #[inline]
    pub fn skip(&mut self, n: u32) {
        self.dim += n;
    }

    /// The Sobol index of this sample in dimension `dim`, and the two scrambling seeds.
    #[inline]
    fn permuted(&self, dim: u32) -> (u32, u64, u64) {
        let salt = hash_u64(self.seed ^ u64::from(dim).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let m = self.index;
        let mut out = if self.bits >= 64 { 0 } else { (m >> self.bits) << self.bits };
        let low = self.bits & 1;
        let mut p = self.bits;
        while p >= low + 2 {
            p -= 2;
            let digit = (m >> p) & 3;
            // The digits are permuted independently of each other (the loop runs in parallel).
            // A full 64-bit hash: a two-multiplication one correlated the permutations enough
            // to fail the uniformity test.
            let h = hash_u64((m >> (p + 2)) ^ salt);
            let perm = &PERMUTATIONS[(((h >> 32) * 24) >> 32) as usize];
            out |= u64::from(perm[digit as usize]) << p;
        }
        if low == 1 {
            out |= (m & 1) ^ (hash_u64((m >> 1) ^ salt) >> 63);
        }
        (out as u32, salt.wrapping_mul(0xD6E8_FEB8_6659_FD93), salt.rotate_left(32).wrapping_mul(0xA24B_AED4_963E_E407))
    }

    /// A number in [0, 1).
    #[inline]
    pub fn get_1d(&mut self) -> f32 {
        let (i, sx, _) = self.permuted(self.dim);
        self.dim += 1;
        to_unit(owen_van_der_corput(i, sx))
    }

    #[inline]
    fn point_2d(&self, dim: u32) -> Vec2 {
        let (i, sx, sy) = self.permuted(dim);
        sobol_2d(i, sx, sy)
    }

    /// A point in [0, 1)².
    #[inline]
    pub fn get_2d(&mut self) -> Vec2 {
        let p = self.point_2d(self.dim);
        self.dim += 2;
        p
    }

    /// The position in the pixel: dimensions 0 and 1.
    #[inline]
    #[must_use]
    pub fn get_pixel_2d(&self) -> Vec2 {
        self.point_2d(Dims::PIXEL)
    }
}
