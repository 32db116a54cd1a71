//! The stratified (jittered) sampler.
use super::{Dims, ONE_MINUS_EPSILON, permutation_element, to_unit};
use pathtracer_math::{Vec2, hash_u64};

/// Jittered stratification of a job of N samples per pixel: each 1-D dimension is cut into N
/// strata, each 2-D pair into an a × b grid (a·b = N, a the largest divisor of N not above
/// √N), and sample r of the pixel takes the stratum given by a random permutation per
/// (pixel, dimension), at a uniformly random point inside it. Sample indices i ≥ N start a
/// new generation ⌊i/N⌋ with its own permutations (see the caveat in the
/// [module documentation](super)).
#[derive(Clone, Debug)]
pub struct StratifiedSampler {
    seed: u64,
    n: u32,
    /// Grid of the 2-D pairs: nx columns × ny rows.
    nx: u32,
    ny: u32,
    /// Hash of (seed, pixel, generation).
    key: u64,
    r: u32,
    dim: u32,
}

impl StratifiedSampler {
    /// A sampler for the render seed `seed` and `sample_count` samples per pixel (at least 1).
    #[must_use]
    pub fn new(seed: u64, sample_count: u32) -> Self {
        let n = sample_count.max(1);
        let mut nx = (f64::from(n).sqrt().floor() as u32).max(1);
        while !n.is_multiple_of(nx) {
            nx -= 1;
        }
        Self { seed, n, nx, ny: n / nx, key: 0, r: 0, dim: Dims::FIRST }
    }

    /// Starts sample `sample_index` of pixel (x, y).
    #[inline]
    pub fn start_pixel_sample(&mut self, pixel: [u32; 2], sample_index: u64) {
        let n = u64::from(self.n);
        let generation = sample_index / n;
        self.r = (sample_index % n) as u32;
        let p = (u64::from(pixel[1]) << 32) | u64::from(pixel[0]);
        self.key = hash_u64(hash_u64(self.seed ^ hash_u64(p)) ^ generation.wrapping_mul(0xA24B_AED4_963E_E407));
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

    /// The stratum of this sample in dimension `dim` among `n`, and 64 random bits for the jitter.
    #[inline]
    fn stratum(&self, dim: u32, n: u32) -> (u32, u64) {
        let h = hash_u64(self.key ^ u64::from(dim).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let h2 = hash_u64(h);
        (
            permutation_element(self.r, n, h, h2 as u32),
            hash_u64(h2 ^ u64::from(self.r).wrapping_mul(0xD6E8_FEB8_6659_FD93)),
        )
    }

    /// A number in [0, 1).
    #[inline]
    pub fn get_1d(&mut self) -> f32 {
        let (s, j) = self.stratum(self.dim, self.n);
        self.dim += 1;
        ((s as f32 + to_unit(j as u32)) / self.n as f32).min(ONE_MINUS_EPSILON)
    }

    #[inline]
    fn point_2d(&self, dim: u32) -> Vec2 {
        let (s, j) = self.stratum(dim, self.n);
        let (cx, cy) = (s % self.nx, s / self.nx);
        Vec2::new(
            ((cx as f32 + to_unit(j as u32)) / self.nx as f32).min(ONE_MINUS_EPSILON),
            ((cy as f32 + to_unit((j >> 32) as u32)) / self.ny as f32).min(ONE_MINUS_EPSILON),
        )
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
