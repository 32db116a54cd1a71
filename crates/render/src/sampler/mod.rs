//! Samplers: where the random numbers of each camera sample come from.
//!
//! A [`Sampler`] is started for one sample of one pixel ([`Sampler::start_pixel_sample`]) and
//! then hands out numbers in [0, 1) by *dimension*: [`Sampler::get_1d`] reads one dimension,
//! [`Sampler::get_2d`] two (a 2-D point, stratified jointly by the low-discrepancy samplers),
//! both moving a counter on; [`Sampler::set_dimension`] moves the counter to a given
//! dimension. Every number is a pure function of the seed, the pixel (x, y), the sample index
//! and the dimension, plus the job-level parameters of [`SamplerKind`] (the stratified, CMJ
//! and ZSobol samplers' total sample count, ZSobol's image size). It does not depend on how the
//! samples of a pixel are split into passes, batches, offset ranges, cells or threads: the
//! samples [0, 16) and [16, 32) of a pixel, rendered apart, are the samples [0, 32).
//!
//! # Dimensions
//! Each dimension always means the same decision, so that the low-discrepancy samplers stratify
//! each decision on its own ([`Dims`]):
//!
//! | dimensions | decision |
//! |---|---|
//! | 0, 1 | position in the pixel ([`Sampler::get_pixel_2d`]; the centre is used at `-s 1`) |
//! | 2, 3 | point on the lens (drawn only with a thin lens) |
//! | from 4, per path vertex *k* = 0, 1, …: [`Dims::bounce`]`(k, n)` | |
//! | + 3·i, + 3·i + 1, + 3·i + 2 | light sample i < n (`-l n`): light choice (1-D), point on the light (2-D) |
//! | + 3·n, + 3·n + 1, + 3·n + 2 | BSDF sample: lobe choice (1-D), direction (2-D) |
//! | + 3·n + 3 | Russian roulette (1-D) |
//!
//! So a vertex takes 3·n + 4 dimensions whether or not it draws them all (a specular vertex
//! skips next-event estimation, Russian roulette starts at `--rr-depth`): the integrator sets
//! the counter at each group, and the dimensions of later vertices never shift. The `direct`
//! integrator uses the vertex-0 block: n light samples (or, for `hemisphere`, n 2-D directions)
//! then, with MIS, the BSDF sample.
//!
//! # Samplers
//! - [`IndependentSampler`]: a hash per number, no stratification.
//! - [`StratifiedSampler`]: jittered strata of the job's total sample count N (per 1-D
//!   dimension N strata, per 2-D pair an a × b grid with a·b = N), randomly permuted per pixel
//!   and dimension.
//! - [`CmjSampler`] (the default for a fixed sample count, [`SamplerKind::default_for`]):
//!   Kensler's correlated multi-jittered samples of the job's total sample count N (at most
//!   [`CmjSampler::MAX_LAYOUT`] per generation), per 2-D pair an m × n grid whose points are also
//!   N-rooks in both projections, per 1-D dimension N strata, in random orders per (seed,
//!   pixel, dimension) read from tables made once per job.
//! - [`SobolSampler`] (the default with adaptive sampling): the 2-D Sobol (0, 2)-sequence per pair of dimensions,
//!   with the sample index shuffled and the point Owen-scrambled by hashes of (seed, pixel,
//!   dimension) (pbrt-v4's padded Sobol with Burley's 2020 hash-based shuffling). Any aligned
//!   power-of-two range of sample indices, in particular the first 2^k, is a (0, k, 2)-net in
//!   every 2-D pair; it needs no job-level parameter.
//! - [`ZSobolSampler`]: Ahmed and Wonka's 2020 Z-order ordering: the samples of all pixels
//!   are one Sobol sequence walked in Morton order of the pixels with random base-4 digit
//!   permutations, so that the error is distributed as blue noise across neighbouring pixels.
//!   It needs the job's total sample count N and the image size.
//!
//! Job-level counts (stratified, CMJ, ZSobol): sample indices beyond the count N are valid too; the
//! index i is read as generation ⌊i / N⌋ (stratified, CMJ) or ⌊i / 2^⌈log₂ N⌉⌋ (ZSobol) of a fresh,
//! independently randomised set of the same structure, so every sample stays uniformly
//! distributed (renders stay unbiased) but only the first generation has the stratification
//! designed for N. A render continued beyond N, or parts of one job rendered with different N,
//! lose that structure: N is part of a job's identity, like the seed.
mod cmj;
mod independent;
mod sobol;
mod stratified;
mod zsobol;

pub use cmj::CmjSampler;
pub use independent::IndependentSampler;
pub use sobol::SobolSampler;
pub use stratified::StratifiedSampler;
pub use zsobol::ZSobolSampler;

use pathtracer_math::Vec2;

/// Values a sampler derives per (pixel, dimension) and keeps over the samples of a pixel's
/// visit, for the first 64 dimensions (later ones are recomputed at every draw).
#[derive(Clone, Copy, Debug)]
struct DimCache<T: Copy> {
    /// Which dimensions' values are in `values`.
    valid: u64,
    values: [T; 64],
}

impl<T: Copy + Default> DimCache<T> {
    fn new() -> Self {
        Self { valid: 0, values: [T::default(); 64] }
    }

    /// Forgets every value (a new pixel).
    #[inline]
    fn clear(&mut self) {
        self.valid = 0;
    }

    /// The value of `dim`, if kept.
    #[inline]
    fn get(&self, dim: u32) -> Option<T> {
        (dim < 64 && self.valid & (1 << dim) != 0).then(|| self.values[dim as usize])
    }

    /// Keeps `value` for `dim` (where it fits) and returns it.
    #[inline]
    fn put(&mut self, dim: u32, value: T) -> T {
        if dim < 64 {
            self.values[dim as usize] = value;
            self.valid |= 1 << dim;
        }
        value
    }
}

/// The fixed meaning of dimensions (see the [module documentation](self)).
#[derive(Clone, Copy, Debug)]
pub struct Dims;

impl Dims {
    /// The position in the pixel (2-D).
    pub const PIXEL: u32 = 0;
    /// The point on the lens (2-D).
    pub const LENS: u32 = 2;
    /// The first dimension after the pixel; where [`Sampler::start_pixel_sample`] leaves the
    /// counter.
    pub const FIRST: u32 = 2;
    /// The first dimension of the path vertices.
    pub const VERTICES: u32 = 4;

    /// Dimensions each path vertex takes with `light_samples` light samples.
    #[inline]
    #[must_use]
    pub const fn per_vertex(light_samples: u32) -> u32 {
        3 * light_samples + 4
    }

    /// The first dimension of path vertex `k` (0 = the camera ray's hit).
    #[inline]
    #[must_use]
    pub const fn bounce(k: u32, light_samples: u32) -> u32 {
        Self::VERTICES + k * Self::per_vertex(light_samples)
    }

    /// The first dimension of the BSDF sample of the vertex starting at `base`.
    #[inline]
    #[must_use]
    pub const fn bsdf(base: u32, light_samples: u32) -> u32 {
        base + 3 * light_samples
    }

    /// The Russian-roulette dimension of the vertex starting at `base`.
    #[inline]
    #[must_use]
    pub const fn roulette(base: u32, light_samples: u32) -> u32 {
        base + 3 * light_samples + 3
    }
}

/// The samplers, by name (`--sampler`), with their job-level parameters.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum SamplerKind {
    /// Independent uniform numbers.
    Independent,
    /// Jittered strata of the job's total sample count.
    Stratified,
    /// Correlated multi-jittered strata of the job's total sample count.
    #[default]
    Cmj,
    /// Owen-scrambled, index-shuffled 2-D Sobol per pair of dimensions.
    Sobol,
    /// Sobol in Z (Morton) order over the pixels: blue-noise error.
    ZSobol,
}

impl SamplerKind {
    /// All samplers with their command-line names.
    pub const ALL: &'static [(&'static str, SamplerKind)] = &[
        ("sobol", SamplerKind::Sobol),
        ("zsobol", SamplerKind::ZSobol),
        ("cmj", SamplerKind::Cmj),
        ("stratified", SamplerKind::Stratified),
        ("independent", SamplerKind::Independent),
    ];

    /// The sampler called `name`.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.iter().find(|(n, _)| *n == name).map(|&(_, k)| k)
    }

    /// The command-line name.
    #[must_use]
    pub fn name(self) -> &'static str {
        Self::ALL.iter().find(|(_, k)| *k == self).map_or("?", |(n, _)| n)
    }

    /// The default sampler of a job: [`Self::Cmj`] (the least error at a given sample count,
    /// measured in `benches/mitsuba`), but [`Self::Sobol`] for adaptive sampling, whose pixels
    /// stop early: every power-of-two run of Sobol samples is stratified, while a pixel that
    /// stops after a few of the job's N multi-jittered samples holds a random few of its N
    /// strata.
    #[must_use]
    pub fn default_for(adaptive: bool) -> Self {
        if adaptive { Self::Sobol } else { Self::Cmj }
    }

    /// Whether the sampler depends on the job's total sample count (so that parts of one
    /// image must agree on it).
    #[must_use]
    pub fn uses_sample_count(self) -> bool {
        matches!(self, Self::Stratified | Self::Cmj | Self::ZSobol)
    }
}

/// A sampler of any kind (a closed set, dispatched by `match`).
// The Sobol sampler carries its per-pixel cache (0.5 KiB) inline: there is one sampler per
// tile, and boxing it would add an indirection to every draw.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug)]
pub enum Sampler {
    /// See [`IndependentSampler`].
    Independent(IndependentSampler),
    /// See [`StratifiedSampler`].
    Stratified(StratifiedSampler),
    /// See [`CmjSampler`].
    Cmj(CmjSampler),
    /// See [`SobolSampler`].
    Sobol(SobolSampler),
    /// See [`ZSobolSampler`].
    ZSobol(ZSobolSampler),
}

macro_rules! each {
    ($self:ident, $s:ident => $e:expr) => {
        match $self {
            Sampler::Independent($s) => $e,
            Sampler::Stratified($s) => $e,
            Sampler::Cmj($s) => $e,
            Sampler::Sobol($s) => $e,
            Sampler::ZSobol($s) => $e,
        }
    };
}

impl Sampler {
    /// A sampler of `kind` for the render seed `seed`, a job of `sample_count` samples per
    /// pixel in total (used by the stratified and ZSobol samplers only) and a full image of
    /// `width` × `height` pixels (used by ZSobol only).
    #[must_use]
    pub fn new(kind: SamplerKind, seed: u64, sample_count: u32, width: u32, height: u32) -> Self {
        match kind {
            SamplerKind::Independent => Self::Independent(IndependentSampler::new(seed)),
            SamplerKind::Stratified => Self::Stratified(StratifiedSampler::new(seed, sample_count)),
            SamplerKind::Cmj => Self::Cmj(CmjSampler::new(seed, sample_count)),
            SamplerKind::Sobol => Self::Sobol(SobolSampler::new(seed)),
            SamplerKind::ZSobol => Self::ZSobol(ZSobolSampler::new(seed, sample_count, width, height)),
        }
    }

    /// Starts sample `sample_index` of pixel `pixel` = (x, y) of the full image; the next draw
    /// is dimension [`Dims::FIRST`].
    #[inline]
    pub fn start_pixel_sample(&mut self, pixel: [u32; 2], sample_index: u64) {
        match self {
            Sampler::Independent(s) => {
                s.start_pixel_sample((u64::from(pixel[1]) << 32) | u64::from(pixel[0]), sample_index);
            }
            Sampler::Stratified(s) => s.start_pixel_sample(pixel, sample_index),
            Sampler::Cmj(s) => s.start_pixel_sample(pixel, sample_index),
            Sampler::Sobol(s) => s.start_pixel_sample(pixel, sample_index),
            Sampler::ZSobol(s) => s.start_pixel_sample(pixel, sample_index),
        }
    }

    /// Makes `dim` the next dimension drawn.
    #[inline]
    pub fn set_dimension(&mut self, dim: u32) {
        each!(self, s => s.set_dimension(dim));
    }

    /// Moves past `n` dimensions without drawing them (for a decision that needs no number
    /// here, e.g. the light choice when there is one light: the draws after it keep their
    /// dimensions and values, and the draw's cost is saved).
    #[inline]
    pub fn skip(&mut self, n: u32) {
        each!(self, s => s.skip(n));
    }

    /// A number in [0, 1) (one dimension).
    #[inline]
    pub fn get_1d(&mut self) -> f32 {
        each!(self, s => s.get_1d())
    }

    /// A point in [0, 1)² (two dimensions).
    #[inline]
    pub fn get_2d(&mut self) -> Vec2 {
        each!(self, s => s.get_2d())
    }

    /// The position in the pixel, in [0, 1)²: dimensions 0 and 1, whatever the counter (which
    /// is not moved).
    #[inline]
    pub fn get_pixel_2d(&mut self) -> Vec2 {
        each!(self, s => s.get_pixel_2d())
    }
}

impl From<IndependentSampler> for Sampler {
    fn from(s: IndependentSampler) -> Self {
        Self::Independent(s)
    }
}

/// The largest f32 below 1.
pub(crate) const ONE_MINUS_EPSILON: f32 = 1.0 - f32::EPSILON / 2.0;

/// 32 bits as a number in [0, 1): the top 24 bits, exactly.
#[inline]
pub(crate) fn to_unit(bits: u32) -> f32 {
    (bits >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// A random bijection of 32-bit words in which bit j of the result is bit j of `x` flipped by
/// a function of the bits *below* j only (the Laine–Karras construction: adding, multiplying
/// by odd numbers and xor-ing with a multiple by an even number all have this form). The
/// addition of the low half of `seed` comes after the multiplication by the (odd) high half,
/// so for a uniformly random seed the result is uniformly distributed whatever `x`.
#[inline]
pub(crate) fn lk_permute(mut x: u32, seed: u64) -> u32 {
    x ^= x.wrapping_mul(0x6c50_b47c);
    x = x.wrapping_mul((seed >> 32) as u32 | 1);
    x = x.wrapping_add(seed as u32);
    x ^ x.wrapping_mul(0xb82f_1e52)
}

/// Owen scrambling (nested uniform scrambling in base 2) of the van der Corput point of index
/// `i`: with v = `i.reverse_bits()` the point as a 32-bit binary fraction, bit j of v (from the
/// most significant) is flipped by a function of `seed` and the bits of v above it. That maps
/// every elementary interval [k/2^m, (k+1)/2^m) onto one of the same size, so nets stay nets,
/// and makes each scrambled point uniform. Other coordinates are scrambled the same way:
/// `lk_permute(v.reverse_bits(), seed).reverse_bits()`.
#[inline]
pub(crate) fn owen_van_der_corput(i: u32, seed: u64) -> u32 {
    lk_permute(i, seed).reverse_bits()
}

/// The generator matrix of the second Sobol dimension as byte tables, bit-reversed:
/// `SOBOL1[k][b]` is the contribution of byte k of the index with value b. Columns: c₀ = 2³¹,
/// c_{j+1} = c_j ⊕ (c_j ≫ 1).
static SOBOL1: [[u32; 256]; 4] = sobol1_tables();

const fn sobol1_tables() -> [[u32; 256]; 4] {
    let mut cols = [0u32; 32];
    cols[0] = 1 << 31;
    let mut j = 1;
    while j < 32 {
        cols[j] = cols[j - 1] ^ (cols[j - 1] >> 1);
        j += 1;
    }
    let mut t = [[0u32; 256]; 4];
    let mut k = 0;
    while k < 4 {
        let mut b = 0;
        while b < 256 {
            let mut v = 0u32;
            let mut bit = 0;
            while bit < 8 {
                if b & (1 << bit) != 0 {
                    v ^= cols[k * 8 + bit].reverse_bits();
                }
                bit += 1;
            }
            t[k][b] = v;
            b += 1;
        }
        k += 1;
    }
    t
}

/// The second coordinate of the Sobol point of index `i` (32-bit fixed point), bit-reversed.
#[inline]
pub(crate) fn sobol1_reversed(i: u32) -> u32 {
    SOBOL1[0][(i & 0xff) as usize]
        ^ SOBOL1[1][((i >> 8) & 0xff) as usize]
        ^ SOBOL1[2][((i >> 16) & 0xff) as usize]
        ^ SOBOL1[3][(i >> 24) as usize]
}

/// Owen-scrambled 2-D Sobol point of index `i` with the scrambling seeds of its two
/// coordinates.
#[inline]
pub(crate) fn sobol_2d(i: u32, seed_x: u64, seed_y: u64) -> Vec2 {
    Vec2::new(to_unit(owen_van_der_corput(i, seed_x)), to_unit(lk_permute(sobol1_reversed(i), seed_y).reverse_bits()))
}

/// The domain [0, n) of a [`PermKey`] permutation, with its bit width.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct PermDomain {
    n: u32,
    /// 2^k − 1 for the next power of two 2^k ≥ n.
    mask: u32,
    /// The xor-shift of the rounds, about k/2.
    shift: u32,
}

impl PermDomain {
    pub(crate) fn new(n: u32) -> Self {
        let bits = 32 - n.saturating_sub(1).leading_zeros();
        Self { n, mask: if bits == 0 { 0 } else { u32::MAX >> (32 - bits) }, shift: (bits / 2).max(1) }
    }
}

/// One random permutation of a [`PermDomain`] [0, n): a keyed bijection of the k-bit numbers,
/// 2^k the next power of two, walked until it lands in [0, n) (cycle walking), then rotated by
/// a uniformly random amount (which makes the image of each element exactly uniform). The
/// bijection is three rounds of xor with a key word, multiplication by an odd key word modulo
/// 2^k (each result bit mixes the bits below it) and a right xor-shift by about k/2 (mixing
/// high bits back down). The first xor key is the low half of the seed, the other five words
/// come from its high half, the rotation from an independent word. Enough rounds and keyed
/// multipliers matter: with two rounds and fixed multipliers the permutations of different
/// seeds (dimensions, pixels) were few and related, and the stratified sampler padded with
/// them lost a fifth of its gain over independent samples on the Cornell boxes.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct PermKey {
    a: [u32; 3],
    m: [u32; 3],
    /// The rotation, in [0, n).
    rot: u32,
}

impl PermKey {
    /// The permutation of `domain` chosen by `seed`, rotated by `rotation`·n / 2³² (`rotation`
    /// uniform and independent of `seed`).
    #[inline]
    pub(crate) fn new(seed: u64, rotation: u32, domain: PermDomain) -> Self {
        let (lo, hi) = (seed as u32, (seed >> 32) as u32);
        Self {
            a: [lo, hi.wrapping_mul(0x2c1b_3c6d), hi.wrapping_mul(0x9e37_79b9)],
            m: [hi | 1, hi.wrapping_mul(0x297a_2d39) | 1, hi.wrapping_mul(0x85eb_ca6b) | 1],
            rot: ((u64::from(rotation) * u64::from(domain.n)) >> 32) as u32,
        }
    }

    /// The image of `i` < n.
    #[inline]
    pub(crate) fn permute(&self, i: u32, d: PermDomain) -> u32 {
        debug_assert!(i < d.n.max(1));
        if d.n <= 1 {
            return 0;
        }
        let mut x = i;
        loop {
            x = (x ^ self.a[0]).wrapping_mul(self.m[0]) & d.mask;
            x ^= x >> d.shift;
            x = (x ^ self.a[1]).wrapping_mul(self.m[1]) & d.mask;
            x ^= x >> d.shift;
            x = (x ^ self.a[2]).wrapping_mul(self.m[2]) & d.mask;
            x ^= x >> d.shift;
            if x < d.n {
                break;
            }
        }
        let y = x + self.rot;
        if y >= d.n { y - d.n } else { y }
    }
}

/// A random permutation of [0, n) chosen by `seed`: the image of `i` (see [`PermKey`]; the
/// rotation is `rotation`·n / 2³²).
#[inline]
pub(crate) fn permutation_element(i: u32, n: u32, seed: u64, rotation: u32) -> u32 {
    let d = PermDomain::new(n);
    PermKey::new(seed, rotation, d).permute(i, d)
}

#[cfg(test)]
mod tests;
