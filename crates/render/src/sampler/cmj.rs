//! The correlated multi-jittered sampler (Kensler 2013, "Correlated Multi-Jittered Sampling",
//! Pixar Technical Memo 13-01).
use super::{Dims, ONE_MINUS_EPSILON, PermDomain, PermKey, to_unit};
use pathtracer_math::{Vec2, hash_u64};

/// Correlated multi-jittered samples of a job of N samples per pixel. Each 2-D pair of
/// dimensions is cut into an m × n grid of cells (m = ⌊√N⌋ columns, n = ⌈N/m⌉ rows, so
/// m·n − N < m cells stay empty), and each cell into n × m sub-cells so that both 1-D
/// projections are stratified too (N-rooks): the cell of column c and row r holds its point in
/// sub-column σ(r) and sub-row τ(c) for one permutation σ of the rows and one τ of the
/// columns (the "correlated" shuffle, which keeps the points apart), jittered uniformly inside
/// the sub-cell. Sample r of the pixel takes the cell given by a random permutation of all m·n
/// cells (so when N < m·n every sample is still uniformly distributed). Each 1-D dimension is
/// cut into N strata, taken in a random order. Permutations and jitter are hashes of
/// (seed, pixel, dimension, generation), so different dimensions and pixels are independent
/// (padding). Sample indices i ≥ N start a new generation ⌊i/N⌋ with its own permutations
/// (see the caveat in the [module documentation](super)).
#[derive(Clone, Debug)]
pub struct CmjSampler {
    seed: u64,
    n: u32,
    /// Grid of the 2-D pairs: `cols` × `rows` cells, `cols`·`rows` ≥ N.
    cols: u32,
    rows: u32,
    /// ⌈2⁶⁴ / cols⌉ for `cols` > 1: the quotient of a 32-bit number by `cols` is the high word
    /// of its product with this (Lemire, Kaser and Kurz 2019).
    cols_inv: u64,
    /// The permutations' domains: the N strata of a 1-D dimension, the cells, rows and columns.
    strata: PermDomain,
    cells: PermDomain,
    rows_domain: PermDomain,
    cols_domain: PermDomain,
    /// 1 / N and 1 / (cols·rows).
    inv_n: f32,
    inv_cells: f32,
    /// Hash of (seed, pixel, generation).
    key: u64,
    /// The sample index within its generation.
    r: u32,
    dim: u32,
    /// The pixel and generation whose per-dimension keys the caches hold.
    cached_for: ([u32; 2], u64),
    /// Which of the first 64 dimensions' keys are in `keys_1d` and `keys_2d`.
    cached_1d: u64,
    cached_2d: u64,
    keys_1d: [Keys1d; 64],
    keys_2d: [Keys2d; 64],
}

/// The random words of a 1-D dimension for one pixel and generation.
#[derive(Clone, Copy, Debug, Default)]
struct Keys1d {
    strata: PermKey,
    jitter: u64,
}

/// The random words of a 2-D pair for one pixel and generation.
#[derive(Clone, Copy, Debug, Default)]
struct Keys2d {
    cells: PermKey,
    /// The rows' sub-columns and the columns' sub-rows (the correlated shuffle).
    sub_cols: PermKey,
    sub_rows: PermKey,
    jitter: u64,
}

impl CmjSampler {
    /// A sampler for the render seed `seed` and `sample_count` samples per pixel (at least 1).
    /// The cells fit in 32 bits for any count: m·n is the first multiple of m = ⌊√N⌋ at or
    /// above N, at most 65535 · 65537 = 2³² − 1.
    #[must_use]
    pub fn new(seed: u64, sample_count: u32) -> Self {
        let n = sample_count.max(1);
        let cols = (f64::from(n).sqrt().floor() as u32).max(1);
        let rows = n.div_ceil(cols);
        Self {
            seed,
            n,
            cols,
            rows,
            cols_inv: (u64::MAX / u64::from(cols)).wrapping_add(1),
            strata: PermDomain::new(n),
            cells: PermDomain::new(cols * rows),
            rows_domain: PermDomain::new(rows),
            cols_domain: PermDomain::new(cols),
            inv_n: 1.0 / n as f32,
            inv_cells: 1.0 / (cols * rows) as f32,
            key: 0,
            r: 0,
            dim: Dims::FIRST,
            cached_for: ([u32::MAX; 2], u64::MAX),
            cached_1d: 0,
            cached_2d: 0,
            keys_1d: [Keys1d::default(); 64],
            keys_2d: [Keys2d::default(); 64],
        }
    }

    /// Starts sample `sample_index` of pixel (x, y).
    #[inline]
    pub fn start_pixel_sample(&mut self, pixel: [u32; 2], sample_index: u64) {
        let n = u64::from(self.n);
        let generation = sample_index / n;
        self.r = (sample_index % n) as u32;
        if (pixel, generation) != self.cached_for {
            let p = (u64::from(pixel[1]) << 32) | u64::from(pixel[0]);
            self.key = hash_u64(hash_u64(self.seed ^ hash_u64(p)) ^ generation.wrapping_mul(0xA24B_AED4_963E_E407));
            (self.cached_for, self.cached_1d, self.cached_2d) = ((pixel, generation), 0, 0);
        }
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

    /// Five random words of dimension `dim` for this pixel and generation.
    #[inline]
    fn words(&self, dim: u32) -> [u64; 5] {
        let mut w = [0; 5];
        let mut h = self.key ^ u64::from(dim).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        for x in &mut w {
            h = hash_u64(h);
            *x = h;
        }
        w
    }

    #[inline]
    fn keys_1d(&self, dim: u32) -> Keys1d {
        let [h0, h1, ..] = self.words(dim);
        Keys1d { strata: PermKey::new(h0, (h1 >> 32) as u32, self.strata), jitter: h1 }
    }

    #[inline]
    fn keys_2d(&self, dim: u32) -> Keys2d {
        let [h0, h1, h2, h3, h4] = self.words(dim);
        Keys2d {
            cells: PermKey::new(h0, h3 as u32, self.cells),
            sub_cols: PermKey::new(h1, (h3 >> 32) as u32, self.rows_domain),
            sub_rows: PermKey::new(h2, (h4 >> 32) as u32, self.cols_domain),
            jitter: h4,
        }
    }

    /// 64 random bits for the jitter of this sample from a dimension's jitter key.
    #[inline]
    fn jitter(&self, key: u64) -> u64 {
        hash_u64(key ^ u64::from(self.r).wrapping_mul(0xD6E8_FEB8_6659_FD93))
    }

    /// A number in [0, 1).
    #[inline]
    pub fn get_1d(&mut self) -> f32 {
        let dim = self.dim;
        self.dim += 1;
        let k = if dim < 64 {
            let bit = 1u64 << dim;
            if self.cached_1d & bit == 0 {
                self.keys_1d[dim as usize] = self.keys_1d(dim);
                self.cached_1d |= bit;
            }
            self.keys_1d[dim as usize]
        } else {
            self.keys_1d(dim)
        };
        let s = k.strata.permute(self.r, self.strata);
        ((s as f32 + to_unit(self.jitter(k.jitter) as u32)) * self.inv_n).min(ONE_MINUS_EPSILON)
    }

    #[inline]
    fn point_2d(&self, k: &Keys2d) -> Vec2 {
        let (cols, rows) = (self.cols, self.rows);
        let cell = k.cells.permute(self.r, self.cells);
        let row = if cols == 1 { cell } else { ((u128::from(self.cols_inv) * u128::from(cell)) >> 64) as u32 };
        let col = cell - row * cols;
        // The correlated shuffle: one permutation of the rows gives each row's sub-column,
        // one of the columns each column's sub-row.
        let sub_col = k.sub_cols.permute_one_round(row, self.rows_domain);
        let sub_row = k.sub_rows.permute_one_round(col, self.cols_domain);
        let j = self.jitter(k.jitter);
        // x = (col + (sub_col + jx) / rows) / cols, y = (row + (sub_row + jy) / cols) / rows.
        let inv = self.inv_cells;
        Vec2::new(
            (((col * rows + sub_col) as f32 + to_unit(j as u32)) * inv).min(ONE_MINUS_EPSILON),
            (((row * cols + sub_row) as f32 + to_unit((j >> 32) as u32)) * inv).min(ONE_MINUS_EPSILON),
        )
    }

    /// A point in [0, 1)².
    #[inline]
    pub fn get_2d(&mut self) -> Vec2 {
        let dim = self.dim;
        self.dim += 2;
        if dim < 64 {
            let bit = 1u64 << dim;
            if self.cached_2d & bit == 0 {
                self.keys_2d[dim as usize] = self.keys_2d(dim);
                self.cached_2d |= bit;
            }
            self.point_2d(&self.keys_2d[dim as usize])
        } else {
            self.point_2d(&self.keys_2d(dim))
        }
    }

    /// The position in the pixel: dimensions 0 and 1.
    #[inline]
    #[must_use]
    pub fn get_pixel_2d(&self) -> Vec2 {
        self.point_2d(&self.keys_2d(Dims::PIXEL))
    }
}
