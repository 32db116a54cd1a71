//! Samplers: where the random numbers of each camera sample come from.
//!
//! Every (pixel, sample index) pair has its own random stream, derived from the render seed,
//! so an image does not depend on how pixels are split among threads.
use pathtracer_math::{Pcg32, Vec2, hash_u64};

/// Independent uniform random samples (no stratification), one PCG32 stream per pixel sample.
#[derive(Clone, Debug)]
pub struct IndependentSampler {
    seed: u64,
    rng: Pcg32,
}

impl IndependentSampler {
    /// A sampler for the render seed `seed`.
    #[must_use]
    pub fn new(seed: u64) -> Self {
        Self { seed, rng: Pcg32::new(seed, 0) }
    }

    /// Starts the stream of sample `sample_index` of the pixel with linear index `pixel`
    /// (y·width + x of the full image).
    #[inline]
    pub fn start_pixel_sample(&mut self, pixel: u64, sample_index: u64) {
        self.rng = Pcg32::new(hash_u64(self.seed ^ hash_u64(pixel)), sample_index);
    }

    /// A uniform number in [0, 1).
    #[inline]
    pub fn get_1d(&mut self) -> f32 {
        self.rng.next_f32()
    }

    /// A uniform point in [0, 1)².
    #[inline]
    pub fn get_2d(&mut self) -> Vec2 {
        let x = self.rng.next_f32();
        Vec2::new(x, self.rng.next_f32())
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
    }
}
