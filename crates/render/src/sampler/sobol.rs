//! The Owen-scrambled, index-shuffled Sobol sampler (pbrt-v4's padded Sobol, with Burley's
//! hash-based shuffling instead of a permutation of a fixed sample count).
use super::{DimCache, Dims, lk_permute, owen_van_der_corput, sobol_2d, to_unit};
use pathtracer_math::{Vec2, hash_u64};

/// Per pair of dimensions, the 2-D Sobol (0, 2)-sequence; per single dimension, the van der
/// Corput sequence. For each (pixel, dimension) the sample index is first shuffled by a
/// nested uniform scramble of its bits (bit j flipped by a hash of the bits above it, which
/// maps every aligned block of 2^k indices onto another such block), then the point is
/// Owen-scrambled. So for any k, samples [m·2^k, (m+1)·2^k) of a pixel form a (0, k, 2)-net
/// in every 2-D pair, different pairs and different pixels are decorrelated, and every sample
/// is uniformly distributed. No job-level parameter: the samples of a pixel are a sequence.
/// Sample indices are taken modulo 2³².
#[derive(Clone, Debug)]
pub struct SobolSampler {
    seed: u64,
    /// Hash of (seed, pixel).
    pixel_key: u64,
    /// The sample index, bit-reversed.
    index_reversed: u32,
    dim: u32,
    /// The pixel whose per-dimension hashes `hashes` holds (they do not depend on the sample).
    pixel: [u32; 2],
    hashes: DimCache<u64>,
}

impl SobolSampler {
    /// A sampler for the render seed `seed`.
    #[must_use]
    pub fn new(seed: u64) -> Self {
        Self { seed, pixel_key: 0, index_reversed: 0, dim: Dims::FIRST, pixel: [0; 2], hashes: DimCache::new() }
    }

    /// Starts sample `sample_index` of pixel (x, y).
    #[inline]
    pub fn start_pixel_sample(&mut self, pixel: [u32; 2], sample_index: u64) {
        let key = hash_u64(self.seed ^ hash_u64((u64::from(pixel[1]) << 32) | u64::from(pixel[0])).rotate_left(17));
        if key != self.pixel_key || pixel != self.pixel {
            (self.pixel_key, self.pixel) = (key, pixel);
            self.hashes.clear();
        }
        self.index_reversed = (sample_index as u32).reverse_bits();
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

    /// The hash of (seed, pixel, dimension).
    #[inline]
    fn hash(&self, dim: u32) -> u64 {
        hash_u64(self.pixel_key ^ u64::from(dim).wrapping_mul(0x9E37_79B9_7F4A_7C15))
    }

    /// [`Self::hash`], kept for the pixel's later samples.
    #[inline]
    fn hash_cached(&mut self, dim: u32) -> u64 {
        match self.hashes.get(dim) {
            Some(h) => h,
            None => self.hashes.put(dim, self.hash(dim)),
        }
    }

    /// The index shuffle's seed and the two scrambling seeds from a dimension's hash `h`.
    #[inline]
    fn seeds(h: u64) -> (u64, u64, u64) {
        // The other two seeds by odd multiplications (each seed's two halves stay uniform and
        // independent of each other, which is all the scrambles need).
        (h, h.wrapping_mul(0xD6E8_FEB8_6659_FD93), h.rotate_left(32).wrapping_mul(0xA24B_AED4_963E_E407))
    }

    /// The shuffled index: a nested uniform scramble of the index bits, each flipped by a
    /// function of the seed and the bits above it (so aligned blocks of 2^k indices go to
    /// aligned blocks).
    #[inline]
    fn shuffled(&self, seed: u64) -> u32 {
        lk_permute(self.index_reversed, seed).reverse_bits()
    }

    #[inline]
    fn point_2d(&self, h: u64) -> Vec2 {
        let (si, sx, sy) = Self::seeds(h);
        sobol_2d(self.shuffled(si), sx, sy)
    }

    /// A number in [0, 1).
    #[inline]
    pub fn get_1d(&mut self) -> f32 {
        let (si, sx, _) = Self::seeds(self.hash_cached(self.dim));
        self.dim += 1;
        to_unit(owen_van_der_corput(self.shuffled(si), sx))
    }

    /// A point in [0, 1)².
    #[inline]
    pub fn get_2d(&mut self) -> Vec2 {
        let h = self.hash_cached(self.dim);
        let p = self.point_2d(h);
        self.dim += 2;
        p
    }

    /// The position in the pixel: dimensions 0 and 1.
    #[inline]
    #[must_use]
    pub fn get_pixel_2d(&self) -> Vec2 {
        self.point_2d(self.hash(Dims::PIXEL))
    }
}
