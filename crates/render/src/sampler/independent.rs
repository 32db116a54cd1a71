//! The independent sampler: uniform random numbers, no stratification.
use super::{Dims, to_unit};
use pathtracer_math::{Vec2, hash_u64};

/// Independent uniform random samples. Every number is a hash of (seed, pixel, sample index,
/// dimension), so any dimension can be read directly ([`IndependentSampler::set_dimension`]).
#[derive(Clone, Debug)]
pub struct IndependentSampler {
    seed: u64,
    /// Hash of (seed, pixel, sample index).
    key: u64,
    dim: u32,
}

impl IndependentSampler {
    /// A sampler for the render seed `seed`.
    #[must_use]
    pub fn new(seed: u64) -> Self {
        Self { seed, key: 0, dim: Dims::FIRST }
    }

    /// Starts sample `sample_index` of the pixel with key `pixel` (any number that names the
    /// pixel; [`super::Sampler`] passes y·2³² + x). The next draw is dimension [`Dims::FIRST`].
    #[inline]
    pub fn start_pixel_sample(&mut self, pixel: u64, sample_index: u64) {
        self.key = hash_u64(hash_u64(self.seed ^ hash_u64(pixel)) ^ sample_index);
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

    #[inline]
    fn bits(&self, dim: u32) -> u64 {
        hash_u64(self.key ^ u64::from(dim).wrapping_mul(0xD1B5_4A32_D192_ED03))
    }

    /// A uniform number in [0, 1).
    #[inline]
    pub fn get_1d(&mut self) -> f32 {
        let b = self.bits(self.dim);
        self.dim += 1;
        to_unit(b as u32)
    }

    /// A uniform point in [0, 1)² (two dimensions).
    #[inline]
    pub fn get_2d(&mut self) -> Vec2 {
        let b = self.bits(self.dim);
        self.dim += 2;
        Vec2::new(to_unit(b as u32), to_unit((b >> 32) as u32))
    }

    /// The position in the pixel: dimensions 0 and 1 (the counter is not moved).
    #[inline]
    #[must_use]
    pub fn get_pixel_2d(&self) -> Vec2 {
        let b = self.bits(Dims::PIXEL);
        Vec2::new(to_unit(b as u32), to_unit((b >> 32) as u32))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let mut a = IndependentSampler::new(3);
        let mut b = IndependentSampler::new(3);
        a.start_pixel_sample(10, 2);
        b.start_pixel_sample(10, 2);
        let (xa, xb) = (a.get_2d(), b.get_2d());
        assert_eq!(xa, xb);
        b.start_pixel_sample(10, 3);
        assert_ne!(xa, b.get_2d());
        b.start_pixel_sample(11, 2);
        assert_ne!(xa, b.get_2d());
        let mut c = IndependentSampler::new(4);
        c.start_pixel_sample(10, 2);
        assert_ne!(xa, c.get_2d());
        // Dimensions are addressed directly.
        a.start_pixel_sample(10, 2);
        let first = a.get_1d();
        a.set_dimension(Dims::FIRST);
        assert_eq!(first, a.get_1d());
    }
}
