//! The correlated multi-jittered sampler (Kensler 2013, "Correlated Multi-Jittered Sampling",
//! Pixar Technical Memo 13-01).
use super::{DimCache, Dims, ONE_MINUS_EPSILON};
use pathtracer_math::{Pcg32, Vec2, hash_u64};
use std::sync::Arc;

/// log₂ of the most random orders of each kind a job keeps (fewer for large layouts, so that
/// the cell and strata tables stay within 512 KiB each).
const ORDER_BITS: u32 = 3;
/// The most table entries (u16) of the cells' and of the strata's orders.
const TABLE_ENTRIES: usize = 1 << 18;
/// log₂ of the orders of the rows and of the columns (the shuffles σ and τ; at most 256
/// entries each, so 2⁷ orders always fit in 128 KiB). These fix a pixel's 2-D point set up to
/// the jitter, and Kensler's point sets differ in quality: with 2³ orders, 64 × 64 sets were all
/// the pixels of a job could have, and the error of a whole image moved with the seed
/// (`bunny_unlit.dae` under `studio.exr`, 64 spp: relMSE 2.65–2.86e-3 over seeds 0–3 against
/// 2.67–2.71e-3 with 2⁷ orders).
const SUB_ORDER_BITS: u32 = 7;

/// Correlated multi-jittered samples of a job of N samples per pixel (N ≤ [`Self::MAX_LAYOUT`]; a
/// larger job uses layouts of [`Self::MAX_LAYOUT`] samples). Each 2-D pair of dimensions is cut into
/// an m × n grid of cells (m = ⌊√N⌋ columns, n = ⌈N/m⌉ rows, so m·n − N < m cells stay empty),
/// and each cell into n × m sub-cells so that both 1-D projections are stratified too
/// (N-rooks): the cell of column c and row r holds its point in sub-column σ(r) and sub-row
/// τ(c) for one permutation σ of the rows and one τ of the columns (the "correlated" shuffle,
/// which keeps the points apart), jittered uniformly inside the sub-cell. Each 1-D dimension is
/// cut into N strata.
///
/// The permutations are read from tables made once per job from the seed and N: a few random
/// orders (Fisher–Yates) of the m·n cells and of the N strata (`2^ORDER_BITS`) and more of the
/// rows and of the columns (`2^SUB_ORDER_BITS`), each taken as a cycle. Each (pixel, dimension) picks one order of each kind and a uniformly
/// random starting position in it (hashes of seed, pixel, generation and dimension): sample r
/// of the pixel takes the cell at position k + r of the picked cells' cycle, and σ and τ are
/// the picked row and column cycles read from their own starting positions. So every sample is
/// uniformly distributed in [0, 1)² (also when N < m·n), the N samples of a pixel fill N
/// distinct cells, and different dimensions and pixels are decorrelated (padding): two
/// dimensions of a pixel are paired by a random permutation unless they picked the same cells'
/// order (then the pairing is a rotation of it, conjugated). A draw reads three table entries
/// instead of evaluating permutations. Sample indices i ≥ N start a new generation ⌊i/N⌋ with
/// its own picks (see the caveat in the [module documentation](super)).
///
/// Uniformity is exact up to the multiply-shift reduction of 32 random bits to a range of L
/// values (a relative deviation below L / 2³² ≤ 2⁻¹⁶).
#[derive(Clone, Debug)]
pub struct CmjSampler {
    tables: Arc<Tables>,
    seed: u64,
    /// Hash of (seed, pixel, generation): the picks of each dimension.
    key: u64,
    /// Hash of (`key`, r): the jitter of each dimension.
    sample_key: u64,
    /// The sample index within its generation.
    r: u32,
    dim: u32,
    /// The pixel and generation whose picks the caches hold.
    cached_for: ([u32; 2], u64),
    picks_1d: DimCache<u32>,
    picks_2d: DimCache<Picks>,
}

/// Where a 2-D pair reads the tables: the first entry of its cycle in the cells' orders and of
/// its row and column cycles. (A 1-D dimension's pick is the first entry of its cycle in the
/// strata's orders.)
#[derive(Clone, Copy, Debug, Default)]
struct Picks {
    cells: u32,
    sub_cols: u32,
    sub_rows: u32,
}

/// The job-level random orders (see [`CmjSampler`]). Each order is stored twice over, so that
/// a position k + r (both below the order's length) needs no wrap-around.
#[derive(Debug)]
struct Tables {
    /// The layout's sample count N.
    n: u32,
    /// ⌈2⁶⁴ / N⌉: the quotient of a 32-bit number by N is the high word of its product with
    /// this (Lemire, Kaser and Kurz 2019); unused when N = 1.
    n_inv: u64,
    /// The grid: `cols` × `rows` cells, `cols`·`rows` ≥ N.
    cols: u32,
    rows: u32,
    /// log₂ of the number of orders of the cells and of the strata.
    order_bits: u32,
    /// Orders of the cells (row · 256 + column), of the N strata, of the rows and of the
    /// columns; the row order gives each row's sub-column, the column order each column's
    /// sub-row.
    cells: Box<[u16]>,
    strata: Box<[u16]>,
    sub_cols: Box<[u16]>,
    sub_rows: Box<[u16]>,
    /// 2⁻²⁴ / N and 2⁻²⁴ / (cols·rows): a stratum s with 24 bits of jitter j is at
    /// (s·2²⁴ + j) · `inv_n`.
    inv_n: f32,
    inv_cells: f32,
}

/// `count` random permutations of [0, n) (Fisher–Yates), each stored twice over.
fn doubled_permutations(n: u32, count: u32, rng: &mut Pcg32) -> Box<[u16]> {
    let mut out = Vec::with_capacity(2 * (n * count) as usize);
    for _ in 0..count {
        let start = out.len();
        out.extend((0..n).map(|i| i as u16));
        let p = &mut out[start..];
        for i in (1..p.len()).rev() {
            let j = ((u64::from(rng.next_u32()) * (i as u64 + 1)) >> 32) as usize;
            p.swap(i, j);
        }
        out.extend_from_within(start..);
    }
    out.into_boxed_slice()
}

impl Tables {
    /// The tables of seed `seed` and layout count `n` (1 ≤ n ≤ [`CmjSampler::MAX_LAYOUT`]).
    fn new(seed: u64, n: u32) -> Self {
        let cols = (f64::from(n).sqrt().floor() as u32).max(1);
        let rows = n.div_ceil(cols);
        let cells = cols * rows;
        // As many orders as fit the budget, up to 2^ORDER_BITS: 2·cells·2^bits ≤ entries.
        let order_bits = (0..=ORDER_BITS).rev().find(|&b| (2 * cells as usize) << b <= TABLE_ENTRIES).unwrap_or(0);
        let mut rng = Pcg32::new(hash_u64(seed ^ 0x636d_6a5f_7461_626c), u64::from(n));
        Self {
            n,
            cols,
            rows,
            n_inv: (u64::MAX / u64::from(n)).wrapping_add(1),
            order_bits,
            cells: doubled_permutations(cells, 1 << order_bits, &mut rng)
                .iter()
                .map(|&c| ((c / cols as u16) << 8) | (c % cols as u16))
                .collect(),
            strata: doubled_permutations(n, 1 << order_bits, &mut rng),
            sub_cols: doubled_permutations(rows, 1 << SUB_ORDER_BITS, &mut rng),
            sub_rows: doubled_permutations(cols, 1 << SUB_ORDER_BITS, &mut rng),
            inv_n: 1.0 / (n as f32 * 16_777_216.0),
            inv_cells: 1.0 / (cells as f32 * 16_777_216.0),
        }
    }

    /// The first entry of a cycle of length `len` picked by `order` (< the number of orders)
    /// starting at a position given by 32 random `bits`.
    #[inline]
    fn start(order: u64, len: u32, bits: u64) -> u32 {
        (order as u32) * 2 * len + (((bits & 0xffff_ffff) * u64::from(len)) >> 32) as u32
    }
}

/// A stratum index with 24 bits of jitter below it, times `scale`, as a number below 1.
#[inline]
fn unit(fixed: u64, scale: f32) -> f32 {
    let v = fixed as f32 * scale;
    if v < ONE_MINUS_EPSILON { v } else { ONE_MINUS_EPSILON }
}

impl CmjSampler {
    /// The most samples one layout holds: a job of more samples per pixel is a sequence of
    /// layouts of this many (generations, see [`CmjSampler`]). Up to this count the grid has
    /// at most 256 rows and columns (255 × 256 here), so a cell is a row and a column byte.
    pub const MAX_LAYOUT: u32 = 255 * 256;

    /// A sampler for the render seed `seed` and `sample_count` samples per pixel (at least 1).
    /// Making one builds the job's tables (microseconds for small counts, milliseconds for
    /// thousands of samples); clones share them.
    #[must_use]
    pub fn new(seed: u64, sample_count: u32) -> Self {
        Self {
            tables: Arc::new(Tables::new(seed, sample_count.clamp(1, Self::MAX_LAYOUT))),
            seed,
            key: 0,
            sample_key: 0,
            r: 0,
            dim: Dims::FIRST,
            cached_for: ([u32::MAX; 2], u64::MAX),
            picks_1d: DimCache::new(),
            picks_2d: DimCache::new(),
        }
    }

    /// Starts sample `sample_index` of pixel (x, y).
    #[inline]
    pub fn start_pixel_sample(&mut self, pixel: [u32; 2], sample_index: u64) {
        let t = &*self.tables;
        let generation = if t.n == 1 {
            sample_index
        } else if let Ok(i) = u32::try_from(sample_index) {
            ((u128::from(t.n_inv) * u128::from(i)) >> 64) as u64
        } else {
            sample_index / u64::from(t.n)
        };
        self.r = (sample_index - generation * u64::from(t.n)) as u32;
        if (pixel, generation) != self.cached_for {
            let p = (u64::from(pixel[1]) << 32) | u64::from(pixel[0]);
            self.key = hash_u64(hash_u64(self.seed ^ hash_u64(p)) ^ generation.wrapping_mul(0xA24B_AED4_963E_E407));
            self.cached_for = (pixel, generation);
            self.picks_1d.clear();
            self.picks_2d.clear();
        }
        self.sample_key = hash_u64(self.key ^ u64::from(self.r).wrapping_mul(0xD6E8_FEB8_6659_FD93));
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

    /// The hash of (seed, pixel, generation, dimension) and the dimension's order of the cells
    /// or strata among the job's (its top bits).
    #[inline]
    fn dimension_hash(&self, dim: u32) -> (u64, u64) {
        let h = hash_u64(self.key ^ u64::from(dim).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let bits = self.tables.order_bits;
        (h, if bits == 0 { 0 } else { h >> (64 - bits) })
    }

    /// The pick of 1-D dimension `dim` for this pixel and generation.
    #[inline]
    fn compute_pick_1d(&self, dim: u32) -> u32 {
        let (h, order) = self.dimension_hash(dim);
        Tables::start(order, self.tables.n, h)
    }

    /// The picks of the 2-D pair starting at `dim` for this pixel and generation.
    #[inline]
    fn compute_picks_2d(&self, dim: u32) -> Picks {
        let t = &*self.tables;
        let (h, order) = self.dimension_hash(dim);
        // Bits 0–31 of h: the starting position in the cells' order; bits 32–38 and 39–45: the
        // row and column orders; the top bits (61–63): the cells' order. The starting positions of the
        // row and column cycles come from a second hash.
        let h2 = hash_u64(h);
        const _: () = assert!(32 + 2 * SUB_ORDER_BITS <= 64 - ORDER_BITS);
        let mask = (1 << SUB_ORDER_BITS) - 1;
        Picks {
            cells: Tables::start(order, t.cols * t.rows, h),
            sub_cols: Tables::start((h >> 32) & mask, t.rows, h2),
            sub_rows: Tables::start((h >> (32 + SUB_ORDER_BITS)) & mask, t.cols, h2 >> 32),
        }
    }

    /// The pick of 1-D dimension `dim`, from the cache where it can.
    #[inline]
    fn pick_1d(&mut self, dim: u32) -> u32 {
        match self.picks_1d.get(dim) {
            Some(p) => p,
            None => self.picks_1d.put(dim, self.compute_pick_1d(dim)),
        }
    }

    /// The picks of the 2-D pair starting at `dim`, from the cache where it can.
    #[inline]
    fn picks_2d(&mut self, dim: u32) -> Picks {
        match self.picks_2d.get(dim) {
            Some(p) => p,
            None => self.picks_2d.put(dim, self.compute_picks_2d(dim)),
        }
    }

    /// 64 random bits of this sample's jitter in dimension `dim`: a bijection of the (uniformly
    /// random) sample key, so uniform; one multiply and shift suffice to spread it over both
    /// 24-bit fields read, as the jitter only places a point inside its sub-cell.
    #[inline]
    fn jitter(&self, dim: u32) -> u64 {
        let x =
            (self.sample_key ^ u64::from(dim).wrapping_mul(0xD1B5_4A32_D192_ED03)).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        x ^ (x >> 32)
    }

    /// A number in [0, 1).
    #[inline]
    pub fn get_1d(&mut self) -> f32 {
        let dim = self.dim;
        self.dim += 1;
        let start = self.pick_1d(dim);
        let t = &*self.tables;
        // SAFETY: `start` is the first entry of a cycle of the N strata stored twice over
        // (`Tables::start`), and r < N.
        let s = u64::from(unsafe { *t.strata.get_unchecked((start + self.r) as usize) });
        unit((s << 24) | (self.jitter(dim) >> 40), t.inv_n)
    }

    /// The x and y strata (each of cols·rows) of this sample in a 2-D pair with picks `p`.
    #[inline]
    fn strata_2d(&self, p: Picks) -> (u32, u32) {
        let t = &*self.tables;
        let (cols, rows) = (t.cols, t.rows);
        // SAFETY: `p.cells` is the first entry of a cycle of the cells stored twice over and
        // r < N ≤ cells; the row and column cycles are stored twice over too, and row < rows,
        // col < cols (`Tables::start`, `compute_picks_2d`).
        let (sub_col, sub_row, row, col) = unsafe {
            let cell = u32::from(*t.cells.get_unchecked((p.cells + self.r) as usize));
            let (row, col) = (cell >> 8, cell & 0xff);
            // The correlated shuffle: one cycle of the rows gives each row's sub-column, one
            // of the columns each column's sub-row.
            (
                u32::from(*t.sub_cols.get_unchecked((p.sub_cols + row) as usize)),
                u32::from(*t.sub_rows.get_unchecked((p.sub_rows + col) as usize)),
                row,
                col,
            )
        };
        (col * rows + sub_col, row * cols + sub_row)
    }

    #[inline]
    fn point_2d(&self, dim: u32, p: Picks) -> Vec2 {
        // x = (col + (sub_col + jx) / rows) / cols, y = (row + (sub_row + jy) / cols) / rows.
        let (sx, sy) = self.strata_2d(p);
        let j = self.jitter(dim);
        let inv = self.tables.inv_cells;
        Vec2::new(unit(u64::from(sx) << 24 | (j & 0xff_ffff), inv), unit(u64::from(sy) << 24 | (j >> 40), inv))
    }

    /// A point in [0, 1)².
    #[inline]
    pub fn get_2d(&mut self) -> Vec2 {
        let dim = self.dim;
        self.dim += 2;
        let p = self.picks_2d(dim);
        self.point_2d(dim, p)
    }

    /// The position in the pixel: dimensions 0 and 1.
    #[inline]
    pub fn get_pixel_2d(&mut self) -> Vec2 {
        let p = self.picks_2d(Dims::PIXEL);
        self.point_2d(Dims::PIXEL, p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_order_is_a_permutation_stored_twice() {
        for n in [1u32, 2, 7, 64, 1000] {
            let t = Tables::new(5, n);
            let cells = t.cols * t.rows;
            for (table, len, what) in [
                (&t.cells, cells, "cells"),
                (&t.strata, n, "strata"),
                (&t.sub_cols, t.rows, "rows"),
                (&t.sub_rows, t.cols, "columns"),
            ] {
                assert_eq!(table.len() % (2 * len as usize), 0, "{what}");
                for order in table.chunks(2 * len as usize) {
                    let (a, b) = order.split_at(len as usize);
                    assert_eq!(a, b, "n {n}: {what} not stored twice");
                    let mut v: Vec<u32> = a
                        .iter()
                        .map(|&e| {
                            if what == "cells" {
                                u32::from(e >> 8) * t.cols + u32::from(e & 0xff)
                            } else {
                                u32::from(e)
                            }
                        })
                        .collect();
                    v.sort_unstable();
                    assert!(v.iter().copied().eq(0..len), "n {n}: {what} not a permutation");
                }
            }
        }
    }

    #[test]
    fn the_largest_layout_fills_every_cell_once_and_is_n_rooks() {
        // 255 × 256 cells, all used; and the count just above, whose samples [0, MAX_LAYOUT)
        // are one layout (the rest a second one).
        let n = CmjSampler::MAX_LAYOUT;
        for count in [n, n + 1] {
            let mut s = CmjSampler::new(3, count);
            let (mut sx, mut sy) = (vec![false; n as usize], vec![false; n as usize]);
            for i in 0..n {
                s.start_pixel_sample([5, 9], u64::from(i));
                let p = s.picks_2d(Dims::bounce(0, 1) + 1);
                let (x, y) = s.strata_2d(p);
                assert!(!std::mem::replace(&mut sx[x as usize], true), "count {count}: x stratum {x} twice");
                assert!(!std::mem::replace(&mut sy[y as usize], true), "count {count}: y stratum {y} twice");
            }
        }
    }
}
