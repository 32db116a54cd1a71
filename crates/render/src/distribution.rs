//! Tabulated distributions for importance sampling: piecewise-constant in 1D and 2D (pbrt-v4's
//! PiecewiseConstant1D/2D), and a 2D density that interpolates its table bilinearly
//! ([`Bilinear2D`], for environment maps looked up bilinearly).

/// A piecewise-constant density on [0, 1) with `n` equal cells.
#[derive(Clone, Debug, PartialEq)]
pub struct Distribution1D {
    func: Vec<f32>,
    cdf: Vec<f32>,
    integral: f32,
}

impl Distribution1D {
    /// The distribution proportional to the non-negative `func` (uniform if it is all zero).
    ///
    /// # Panics
    /// If `func` is empty.
    #[must_use]
    pub fn new(func: &[f32]) -> Self {
        assert!(!func.is_empty());
        let n = func.len();
        let func: Vec<f32> = func.iter().map(|f| f.max(0.0)).collect();
        let mut cdf = vec![0.0f64; n + 1];
        for i in 0..n {
            cdf[i + 1] = cdf[i] + f64::from(func[i]) / n as f64;
        }
        let integral = cdf[n];
        let cdf: Vec<f32> = if integral > 0.0 {
            cdf.iter().map(|c| (c / integral) as f32).collect()
        } else {
            (0..=n).map(|i| i as f32 / n as f32).collect()
        };
        Self { func, cdf, integral: integral as f32 }
    }

    /// ∫ f over [0, 1).
    #[must_use]
    pub fn integral(&self) -> f32 {
        self.integral
    }

    /// Number of cells.
    #[must_use]
    pub fn len(&self) -> usize {
        self.func.len()
    }

    /// Whether there are no cells (never, by construction).
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.func.is_empty()
    }

    /// Samples x ∈ [0, 1) from `u`: (x, density at x, cell index).
    #[must_use]
    pub fn sample(&self, u: f32) -> (f32, f32, usize) {
        let n = self.func.len();
        let o = (self.cdf.partition_point(|&c| c <= u).max(1) - 1).min(n - 1);
        let width = self.cdf[o + 1] - self.cdf[o];
        let du = if width > 0.0 { ((u - self.cdf[o]) / width).clamp(0.0, 1.0) } else { 0.0 };
        let x = ((o as f32 + du) / n as f32).min(1.0 - f32::EPSILON);
        (x, self.pdf_cell(o), o)
    }

    /// Picks a cell with probability proportional to its value: (cell, its probability, `u`
    /// remapped to [0, 1) within the cell, for reuse).
    #[must_use]
    pub fn sample_discrete(&self, u: f32) -> (usize, f32, f32) {
        let n = self.func.len();
        let o = (self.cdf.partition_point(|&c| c <= u).max(1) - 1).min(n - 1);
        let width = self.cdf[o + 1] - self.cdf[o];
        let du = if width > 0.0 { ((u - self.cdf[o]) / width).clamp(0.0, 1.0 - f32::EPSILON / 2.0) } else { 0.0 };
        (o, self.pdf_cell(o) / n as f32, du)
    }

    fn pdf_cell(&self, o: usize) -> f32 {
        if self.integral > 0.0 { self.func[o] / self.integral } else { 1.0 }
    }

    /// Density at x ∈ [0, 1).
    #[must_use]
    pub fn pdf(&self, x: f32) -> f32 {
        let o = ((x * self.func.len() as f32) as usize).min(self.func.len() - 1);
        self.pdf_cell(o)
    }
}

/// A piecewise-constant density on [0, 1)² over an `nu × nv` grid: a marginal over rows and
/// one conditional per row.
#[derive(Clone, Debug, PartialEq)]
pub struct Distribution2D {
    rows: Vec<Distribution1D>,
    marginal: Distribution1D,
}

impl Distribution2D {
    /// The distribution proportional to `func` (row-major, `nu` per row).
    ///
    /// # Panics
    /// If `func.len()` is not a non-zero multiple of `nu`.
    #[must_use]
    pub fn new(func: &[f32], nu: usize) -> Self {
        assert!(nu > 0 && !func.is_empty() && func.len().is_multiple_of(nu));
        let rows: Vec<Distribution1D> = func.chunks_exact(nu).map(Distribution1D::new).collect();
        let marginal = Distribution1D::new(&rows.iter().map(Distribution1D::integral).collect::<Vec<_>>());
        Self { rows, marginal }
    }

    /// Samples (u, v) ∈ [0, 1)² from two uniform numbers; returns the point and its density.
    #[must_use]
    pub fn sample(&self, u: pathtracer_math::Vec2) -> (pathtracer_math::Vec2, f32) {
        let (v, pv, row) = self.marginal.sample(u.y);
        let (x, pu, _) = self.rows[row].sample(u.x);
        (pathtracer_math::Vec2::new(x, v), pv * pu)
    }

    /// Density at (u, v).
    #[must_use]
    pub fn pdf(&self, p: pathtracer_math::Vec2) -> f32 {
        let row = ((p.y * self.rows.len() as f32) as usize).min(self.rows.len() - 1);
        self.marginal.pdf(p.y) * self.rows[row].pdf(p.x)
    }
}

/// A density on [0, 1]² proportional to `f(x, y) · s(y)`, where `f` is the bilinear interpolant
/// of values at the nodes of a grid and `s` the linear interpolant of per-row weights, sampled
/// exactly (Mitsuba 3's approach for bilinearly looked-up maps: choose a cell by its integral,
/// then invert the interpolant inside it).
///
/// The cell is chosen by hierarchical sample warping (McCool and Harwood 1997, Clarberg et al.
/// 2005; Mitsuba's `Hierarchical2D`): down a pyramid of cell integrals, each level splits the
/// square's x at the share of the left children and then y at the share of the upper child,
/// rescaling the number each time. A small square of numbers mostly lands in a compact patch of
/// cells, so a stratified sampler's strata stay compact on the map. (The marginal–conditional
/// inversion used before, a row and then a cell in it, sent a stratum that spans a few rows to
/// distant cells of each: the same density, more error with stratified samples.)
///
/// The grid has `nx` equal columns of cells (`nx + 1` node columns) and rows of cells between
/// the increasing node positions `ys` (`ys[0] = 0`, last = 1). Sampling returns `(x, y)` and the
/// density there; [`Bilinear2D::pdf`] gives the same density at any point (it is continuous,
/// so a point that rounds into a neighbouring cell gets the same value).
#[derive(Clone, Debug, PartialEq)]
pub struct Bilinear2D {
    nx: usize,
    ys: Vec<f32>,
    /// Node values, row-major, `nx + 1` per row.
    f: Vec<f32>,
    /// Row weights, one per node row.
    s: Vec<f32>,
    /// The cell choice: integrals over the cells (the last level, `nx` × rows) and sums of
    /// 2 × 2 blocks of the level below, up to one node (the first level).
    pyramid: Vec<Level>,
    /// ∫ f·s over [0, 1]².
    integral: f64,
}

/// One level of [`Bilinear2D`]'s pyramid: `w` × `h` sums, row-major. Node (i, k) is the sum of
/// nodes (2i, 2k), (2i + 1, 2k), (2i, 2k + 1), (2i + 1, 2k + 1) of the level below, those that
/// exist.
#[derive(Clone, Debug, PartialEq)]
struct Level {
    w: usize,
    h: usize,
    mass: Vec<f32>,
}

impl Level {
    fn at(&self, i: usize, k: usize) -> f64 {
        if i < self.w && k < self.h { f64::from(self.mass[k * self.w + i]) } else { 0.0 }
    }
}

/// Chooses between two parts of masses `a` and `b` with the number `u` ∈ [0, 1), which is
/// rescaled to [0, 1) within the part chosen: whether the second was chosen. A part of mass 0 is
/// never chosen (unless both are 0: the first).
#[inline]
fn split(a: f64, b: f64, u: &mut f64) -> bool {
    let total = a + b;
    let share = if total > 0.0 { a / total } else { 1.0 };
    let second = *u >= share;
    *u = if second { (*u - share) / (1.0 - share) } else { *u / share };
    *u = u.clamp(0.0, 1.0 - f64::EPSILON / 2.0);
    second
}

impl Bilinear2D {
    /// The density of node values `f` (`ys.len()` rows of `nx + 1`; negative values read as 0)
    /// and row weights `s` (`ys.len()`, non-negative).
    ///
    /// # Panics
    /// If the sizes disagree, `ys` does not run increasing from 0 to 1, or a weight is negative.
    #[must_use]
    pub fn new(nx: usize, ys: Vec<f32>, f: Vec<f32>, s: Vec<f32>) -> Self {
        let ny = ys.len() - 1;
        assert!(nx > 0 && ny > 0 && f.len() == (nx + 1) * (ny + 1) && s.len() == ny + 1);
        assert!(ys[0] == 0.0 && ys[ny] == 1.0 && ys.windows(2).all(|w| w[0] < w[1]));
        assert!(s.iter().all(|&w| w >= 0.0));
        let f: Vec<f32> = f.into_iter().map(|v| if v > 0.0 { v } else { 0.0 }).collect();
        let mut integral = 0.0f64;
        let mut cells = Vec::with_capacity(nx * ny);
        for k in 0..ny {
            let dy = f64::from(ys[k + 1] - ys[k]);
            for i in 0..nx {
                let (a, c) = (f[k * (nx + 1) + i], f[(k + 1) * (nx + 1) + i]);
                let (b, d) = (f[k * (nx + 1) + i + 1], f[(k + 1) * (nx + 1) + i + 1]);
                let m = cell_integral(a, b, c, d, s[k], s[k + 1]) * dy / nx as f64;
                integral += m;
                cells.push(m as f32);
            }
        }
        let mut pyramid = vec![Level { w: nx, h: ny, mass: cells }];
        while let Some(below) = pyramid.last().filter(|l| l.w > 1 || l.h > 1) {
            let (w, h) = (below.w.div_ceil(2), below.h.div_ceil(2));
            let mass = (0..w * h)
                .map(|j| {
                    let (i, k) = (2 * (j % w), 2 * (j / w));
                    (below.at(i, k) + below.at(i + 1, k) + below.at(i, k + 1) + below.at(i + 1, k + 1)) as f32
                })
                .collect();
            pyramid.push(Level { w, h, mass });
        }
        pyramid.reverse();
        Self { nx, ys, f, s, pyramid, integral }
    }

    /// ∫ f·s over [0, 1]² (0: the density is undefined; [`Bilinear2D::pdf`] returns 0).
    #[must_use]
    pub fn integral(&self) -> f64 {
        self.integral
    }

    fn node(&self, i: usize, k: usize) -> f32 {
        self.f[k * (self.nx + 1) + i]
    }

    /// Samples a point from two uniform numbers: `(x, y)` and the density there. Only defined
    /// when [`Bilinear2D::integral`] is positive.
    #[must_use]
    pub fn sample(&self, u: pathtracer_math::Vec2) -> (pathtracer_math::Vec2, f32) {
        let (mut ux, mut uy) = (f64::from(u.x), f64::from(u.y));
        let (mut i, mut k) = (0, 0);
        for below in &self.pyramid[1..] {
            let (x, y) = (2 * i, 2 * k);
            let right =
                split(below.at(x, y) + below.at(x, y + 1), below.at(x + 1, y) + below.at(x + 1, y + 1), &mut ux);
            i = x + usize::from(right);
            k = y + usize::from(split(below.at(i, y), below.at(i, y + 1), &mut uy));
        }
        let (a, b) = (f64::from(self.node(i, k)), f64::from(self.node(i + 1, k)));
        let (c, d) = (f64::from(self.node(i, k + 1)), f64::from(self.node(i + 1, k + 1)));
        let (s0, s1) = (f64::from(self.s[k]), f64::from(self.s[k + 1]));
        // The marginal in t of the cell, ((1−t)A + tC)((1−t)s0 + t s1), then the conditional
        // in x at that t, which is linear.
        let t = sample_quadratic(0.5 * (a + b), 0.5 * (c + d), s0, s1, uy);
        let (p, q) = (a + (c - a) * t, b + (d - b) * t);
        let x = sample_linear(p, q, ux);
        let (y0, y1) = (f64::from(self.ys[k]), f64::from(self.ys[k + 1]));
        let px = ((i as f64 + x) / self.nx as f64).min(1.0) as f32;
        let py = (y0 + (y1 - y0) * t).clamp(y0, y1) as f32;
        // The density from the cell's own values (what `pdf` gives at the point, up to rounding).
        let density = (p + (q - p) * x) * (s0 + (s1 - s0) * t) / self.integral;
        (pathtracer_math::Vec2::new(px, py), density as f32)
    }

    /// Density at (x, y) ∈ [0, 1]².
    #[must_use]
    pub fn pdf(&self, p: pathtracer_math::Vec2) -> f32 {
        if self.integral <= 0.0 || !(0.0..=1.0).contains(&p.x) || !(0.0..=1.0).contains(&p.y) {
            return 0.0;
        }
        let ny = self.ys.len() - 1;
        let gx = p.x * self.nx as f32;
        let i = (gx as usize).min(self.nx - 1);
        let fx = gx - i as f32;
        let k = (self.ys.partition_point(|&y| y <= p.y).max(1) - 1).min(ny - 1);
        let t = ((p.y - self.ys[k]) / (self.ys[k + 1] - self.ys[k])).clamp(0.0, 1.0);
        let lerp = |a: f32, b: f32, w: f32| a + (b - a) * w;
        let f = lerp(
            lerp(self.node(i, k), self.node(i + 1, k), fx),
            lerp(self.node(i, k + 1), self.node(i + 1, k + 1), fx),
            t,
        );
        let s = lerp(self.s[k], self.s[k + 1], t);
        (f64::from(f * s) / self.integral) as f32
    }
}

/// ∫∫ over the unit cell of the bilinear interpolant of (a, b; c, d) (a, b on the row t = 0,
/// a, c on the column x = 0) times the linear weight (1−t) s0 + t s1.
fn cell_integral(a: f32, b: f32, c: f32, d: f32, s0: f32, s1: f32) -> f64 {
    let (a, b, c, d, s0, s1) = (f64::from(a), f64::from(b), f64::from(c), f64::from(d), f64::from(s0), f64::from(s1));
    let (top, bottom) = (0.5 * (a + b), 0.5 * (c + d));
    top * s0 / 3.0 + (top * s1 + bottom * s0) / 6.0 + bottom * s1 / 3.0
}

/// Inverts the CDF of the density ∝ (p (1 − x) + q x) on [0, 1] at `u` (p, q ≥ 0).
fn sample_linear(p: f64, q: f64, u: f64) -> f64 {
    if p + q <= 0.0 {
        return u;
    }
    // The root of p x + (q − p) x²/2 = u (p + q)/2 in the form that does not cancel.
    let den = p + (p * p + (q * q - p * p) * u).max(0.0).sqrt();
    if den <= 0.0 {
        return 0.0; // p = 0 and u = 0
    }
    (u * (p + q) / den).clamp(0.0, 1.0)
}

/// Inverts the CDF of the density ∝ ((1−t) a + t c)((1−t) s0 + t s1) on [0, 1] at `u` (all
/// four non-negative): Newton's method on the cubic CDF, kept inside a shrinking bracket.
fn sample_quadratic(a: f64, c: f64, s0: f64, s1: f64, u: f64) -> f64 {
    // density g(t) = α + β t + γ t², CDF G(t) = α t + β t²/2 + γ t³/3
    let (alpha, beta, gamma) = (a * s0, a * (s1 - s0) + s0 * (c - a), (c - a) * (s1 - s0));
    let big_g = |t: f64| t * (alpha + t * (beta / 2.0 + t * gamma / 3.0));
    let g = |t: f64| alpha + t * (beta + t * gamma);
    let total = big_g(1.0);
    if total <= 0.0 {
        return u;
    }
    let target = u * total;
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    // Start from the inverse for the linear density through g(0) and g(1).
    let mut t = sample_linear(g(0.0).max(0.0), g(1.0).max(0.0), u);
    for _ in 0..64 {
        let err = big_g(t) - target;
        if err.abs() <= 1e-10 * total {
            break;
        }
        if err > 0.0 {
            hi = t;
        } else {
            lo = t;
        }
        let slope = g(t);
        let next = if slope > 0.0 { t - err / slope } else { f64::NAN };
        t = if next > lo && next < hi { next } else { 0.5 * (lo + hi) };
        if hi - lo <= 1e-12 {
            break;
        }
    }
    t.clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use pathtracer_math::{Pcg32, Vec2};

    #[test]
    fn one_dimensional_samples_follow_the_function() {
        let d = Distribution1D::new(&[1.0, 0.0, 3.0, 4.0]);
        assert!((d.integral() - 2.0).abs() < 1e-6);
        let mut counts = [0u32; 4];
        let mut rng = Pcg32::new(1, 2);
        let n = 80_000;
        for _ in 0..n {
            let (x, pdf, o) = d.sample(rng.next_f32());
            assert!((0.0..1.0).contains(&x) && o == (x * 4.0) as usize);
            assert!((pdf - d.pdf(x)).abs() < 1e-6);
            counts[o] += 1;
        }
        assert_eq!(counts[1], 0, "a zero cell is never chosen");
        for (c, want) in counts.iter().zip([0.125, 0.0, 0.375, 0.5]) {
            let f = f64::from(*c) / f64::from(n);
            assert!((f - want).abs() < 0.006, "{f} vs {want}");
        }
    }

    #[test]
    fn two_dimensional_pdf_integrates_to_one_and_matches_samples() {
        let (nu, nv) = (8, 4);
        let func: Vec<f32> = (0..nu * nv).map(|i| ((i * 7) % 5) as f32 + 0.1).collect();
        let d = Distribution2D::new(&func, nu);
        // ∫ pdf = 1 (midpoint rule is exact for piecewise constants).
        let mut total = 0.0;
        for y in 0..nv {
            for x in 0..nu {
                total += d.pdf(Vec2::new((x as f32 + 0.5) / nu as f32, (y as f32 + 0.5) / nv as f32));
            }
        }
        assert!((total / (nu * nv) as f32 - 1.0).abs() < 1e-5);
        let mut rng = Pcg32::new(3, 4);
        for _ in 0..10_000 {
            let (p, pdf) = d.sample(Vec2::new(rng.next_f32(), rng.next_f32()));
            assert!((pdf - d.pdf(p)).abs() < 1e-4 * pdf, "{pdf} vs {}", d.pdf(p));
        }
    }

    #[test]
    fn bilinear_pdf_integrates_to_one_and_matches_its_samples() {
        // 5 × 3 cells with uneven rows, a zero weight at the top, and a zero node.
        let nx = 5;
        let ys = vec![0.0, 0.1, 0.6, 1.0];
        let f: Vec<f32> = (0..(nx + 1) * 4).map(|i| ((i * 5) % 7) as f32).collect();
        let s = vec![0.0, 1.0, 0.5, 2.0];
        let d = Bilinear2D::new(nx, ys, f, s);
        let n = 400;
        let mut total = 0.0f64;
        for y in 0..n {
            for x in 0..n {
                total += f64::from(d.pdf(Vec2::new((x as f32 + 0.5) / n as f32, (y as f32 + 0.5) / n as f32)));
            }
        }
        assert!((total / f64::from(n * n) - 1.0).abs() < 2e-3, "∫ pdf = {}", total / f64::from(n * n));
        // Samples: their density is the pdf, and they fall in a region as often as its integral says.
        let mut rng = Pcg32::new(7, 1);
        let m = 200_000;
        let mut left_bottom = 0u32;
        for _ in 0..m {
            let (p, pdf) = d.sample(Vec2::new(rng.next_f32(), rng.next_f32()));
            assert!(pdf > 0.0 && (pdf - d.pdf(p)).abs() <= 1e-5 * pdf);
            if p.x < 0.3 && p.y > 0.45 {
                left_bottom += 1;
            }
        }
        let mut want = 0.0f64;
        for y in 0..n {
            for x in 0..n {
                let p = Vec2::new((x as f32 + 0.5) / n as f32 * 0.3, 0.45 + (y as f32 + 0.5) / n as f32 * 0.55);
                want += f64::from(d.pdf(p)) * 0.3 * 0.55 / f64::from(n * n);
            }
        }
        let got = f64::from(left_bottom) / f64::from(m);
        let se = (want * (1.0 - want) / f64::from(m)).sqrt();
        assert!((got - want).abs() < 4.0 * se, "{got} vs {want} ± {se}");
    }

    /// Mean squared distance of the images of a stratum's points from their centroid, over the
    /// 8 × 8 strata of the unit square (16 jittered points each), for a warp `w`.
    fn stratum_spread(w: impl Fn(Vec2) -> Vec2) -> f64 {
        let mut rng = Pcg32::new(3, 9);
        let mut total = 0.0;
        for j in 0..64 {
            let pts: Vec<Vec2> = (0..16)
                .map(|_| {
                    let u = Vec2::new(((j % 8) as f32 + rng.next_f32()) / 8.0, ((j / 8) as f32 + rng.next_f32()) / 8.0);
                    w(u.min(Vec2::splat(1.0 - f32::EPSILON)))
                })
                .collect();
            let c = pts.iter().copied().sum::<Vec2>() / 16.0;
            total += pts.iter().map(|p| f64::from((*p - c).length_squared())).sum::<f64>() / 16.0;
        }
        total / 64.0
    }

    #[test]
    fn bilinear_sampling_keeps_strata_compact() {
        // Two bright lamps, left and right, at overlapping heights, on a dim map: in the rows
        // they share, a row's conditional splits its numbers between the two in a proportion
        // that changes from row to row. A marginal–conditional inversion (the cell choice of
        // `Distribution2D`, on the same cells) therefore sends a stratum of numbers that spans
        // a few rows to both lamps; hierarchical warping splits x first, by halves of the map,
        // and keeps a stratum on one lamp.
        let (nx, ny) = (32, 16);
        let ys: Vec<f32> = (0..=ny).map(|k| k as f32 / ny as f32).collect();
        let node = |i: usize, k: usize| {
            let (x, y) = (i as f32 / nx as f32, k as f32 / ny as f32);
            let lamp = |cx: f32, cy: f32| 100.0 * (-((x - cx).powi(2) + (y - cy).powi(2)) / 0.01).exp();
            1.0 + lamp(0.25, 0.4) + lamp(0.75, 0.55)
        };
        let f: Vec<f32> = (0..=ny).flat_map(|k| (0..=nx).map(move |i| node(i, k))).collect();
        let d = Bilinear2D::new(nx, ys, f.clone(), vec![1.0; ny + 1]);
        let cells: Vec<f32> = (0..ny)
            .flat_map(|k| {
                let f = &f;
                (0..nx).map(move |i| {
                    let at = |i: usize, k: usize| f[k * (nx + 1) + i];
                    (at(i, k) + at(i + 1, k) + at(i, k + 1) + at(i + 1, k + 1)) / 4.0
                })
            })
            .collect();
        let mc = Distribution2D::new(&cells, nx);
        let (hier, marginal_conditional) = (stratum_spread(|u| d.sample(u).0), stratum_spread(|u| mc.sample(u).0));
        // Measured: 0.0044 against 0.0114.
        assert!(hier < 0.5 * marginal_conditional, "spread {hier} vs marginal–conditional {marginal_conditional}");
    }

    #[test]
    fn inverse_cdfs_of_linear_and_quadratic_pieces() {
        for (p, q) in [(1.0, 3.0), (2.0, 0.0), (0.0, 1.0), (1.0, 1.0)] {
            for u in [0.0, 0.1, 0.5, 0.9, 1.0] {
                let x = sample_linear(p, q, u);
                let cdf = (p * x + (q - p) * x * x / 2.0) / ((p + q) / 2.0);
                assert!((cdf - u).abs() < 1e-9, "linear {p} {q} {u}: {x}");
            }
        }
        for (a, c, s0, s1) in [(1.0, 3.0, 0.0, 1.0), (2.0, 0.0, 1.0, 0.2), (0.0, 0.0, 1.0, 1.0), (5.0, 1.0, 3.0, 0.0)] {
            for u in [0.0, 0.05, 0.5, 0.95, 1.0] {
                let t = sample_quadratic(a, c, s0, s1, u);
                let g = |t: f64| (a + (c - a) * t) * (s0 + (s1 - s0) * t);
                let k = 20_000;
                let integral = |x: f64| (0..k).map(|j| g((j as f64 + 0.5) / k as f64 * x)).sum::<f64>() * x / k as f64;
                if integral(1.0) > 0.0 {
                    assert!((integral(t) / integral(1.0) - u).abs() < 1e-6, "quadratic {a} {c} {s0} {s1} {u}: {t}");
                }
            }
        }
    }
}
