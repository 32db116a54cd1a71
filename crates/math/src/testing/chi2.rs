//! Pearson's χ² goodness-of-fit test of a sampler against the density it claims, after
//! Mitsuba 3's `chi2.py` and pbrt-v3/v4's `bsdfs_test.cpp`.
//!
//! A [`Domain`] is parametrised by a rectangle `[0, X] × [0, Y]`: the sphere of directions by
//! (θ, φ) ∈ [0, π] × [0, 2π) ([`Sphere`]), a plane region by its coordinates ([`Rect`]). The
//! rectangle is cut into a `res[0] × res[1]` grid; samples are histogrammed into it; the
//! expected count of each cell is `N ∫_cell pdf`, integrated with composite Simpson's rule (`sub`
//! intervals per cell and dimension, integrand `pdf · J` with `J` the domain's Jacobian, sin θ on
//! the sphere). Cells with an expected count below `min_expected` (5) are pooled (in increasing
//! order of expected count) before the statistic `Σ (O − E)²/E` is compared with the χ²
//! distribution of (cells − 1) degrees of freedom ([`pearson`]). A test rejects when its p-value
//! is below the level of [`sidak_level`].
use crate::{Vec2, Vec3};
use std::f64::consts::{PI, TAU};

/// A domain that samples live in, parametrised by the rectangle `[0, X] × [0, Y]`.
pub trait Domain {
    /// A sample: a direction, a point.
    type Point: Copy;
    /// The parameter rectangle's sides `[X, Y]`.
    fn extent(&self) -> [f64; 2];
    /// The parameters of `p`, or None where `p` is not in the domain (non-finite, outside).
    fn params(&self, p: Self::Point) -> Option<[f64; 2]>;
    /// The point at parameters `x` and the Jacobian (domain measure per parameter area) there.
    fn point(&self, x: [f64; 2]) -> (Self::Point, f64);
}

/// Directions (any length but 0) by (θ, φ): θ from +z, φ from +x towards +y. Density per unit
/// solid angle.
#[derive(Clone, Copy, Debug, Default)]
pub struct Sphere;

impl Domain for Sphere {
    type Point = Vec3;
    fn extent(&self) -> [f64; 2] {
        [PI, TAU]
    }
    fn params(&self, w: Vec3) -> Option<[f64; 2]> {
        let w = w.as_dvec3();
        let len = w.length();
        if !len.is_finite() || len == 0.0 {
            return None;
        }
        let w = w / len;
        let theta = w.z.clamp(-1.0, 1.0).acos();
        let mut phi = w.y.atan2(w.x);
        if phi < 0.0 {
            phi += TAU;
        }
        Some([theta, phi])
    }
    fn point(&self, [theta, phi]: [f64; 2]) -> (Vec3, f64) {
        let (st, ct) = theta.sin_cos();
        let (sp, cp) = phi.sin_cos();
        (Vec3::new((st * cp) as f32, (st * sp) as f32, ct as f32), st)
    }
}

/// Points of the plane rectangle `[min, max)`. Density per unit area.
#[derive(Clone, Copy, Debug)]
pub struct Rect {
    /// The lower corner.
    pub min: Vec2,
    /// The upper corner.
    pub max: Vec2,
}

impl Rect {
    /// `[0, 1)²`.
    pub const UNIT: Self = Self { min: Vec2::ZERO, max: Vec2::ONE };
}

impl Domain for Rect {
    type Point = Vec2;
    fn extent(&self) -> [f64; 2] {
        let d = (self.max - self.min).as_dvec2();
        [d.x, d.y]
    }
    fn params(&self, p: Vec2) -> Option<[f64; 2]> {
        let inside = p.x >= self.min.x && p.y >= self.min.y && p.x < self.max.x && p.y < self.max.y;
        inside.then(|| {
            let d = (p - self.min).as_dvec2();
            [d.x, d.y]
        })
    }
    fn point(&self, [x, y]: [f64; 2]) -> (Vec2, f64) {
        (Vec2::new((f64::from(self.min.x) + x) as f32, (f64::from(self.min.y) + y) as f32), 1.0)
    }
}

/// The domain, grid, sample count and integration resolution of a test.
#[derive(Clone, Copy, Debug)]
pub struct Chi2<D = Sphere> {
    /// Where the samples live.
    pub domain: D,
    /// Cells along each parameter (on the sphere: θ ∈ [0, π], even so that the horizon is a
    /// cell boundary; φ ∈ [0, 2π)).
    pub res: [usize; 2],
    /// Number of sampler calls (failed samples count too: they carry no point).
    pub samples: usize,
    /// Simpson intervals per cell and dimension (a multiple of 4).
    pub sub: usize,
    /// Cells expected to get fewer samples are pooled.
    pub min_expected: f64,
}

impl Default for Chi2<Sphere> {
    fn default() -> Self {
        Self { domain: Sphere, res: [40, 80], samples: 100_000, sub: 8, min_expected: 5.0 }
    }
}

impl Chi2<Rect> {
    /// A test over `[0, 1)²` with `res × res` cells and 100 000 samples.
    #[must_use]
    pub fn unit_square(res: usize) -> Self {
        Self { domain: Rect::UNIT, res: [res, res], samples: 100_000, sub: 8, min_expected: 5.0 }
    }
}

/// The result of a test.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// Pearson's statistic.
    pub statistic: f64,
    /// Degrees of freedom (pooled cells − 1).
    pub dof: usize,
    /// P(χ²_dof ≥ statistic).
    pub p_value: f64,
    /// Samples that fell in cells of zero expected count, plus samples outside the domain.
    pub impossible: usize,
    /// ∫ pdf over the domain (≤ 1; less when samples can fail).
    pub integral: f64,
}

impl Outcome {
    /// Whether the sampler is consistent with the density at level `level`: p ≥ level, and at
    /// most a 1e-5 fraction of the samples where the density is zero (pbrt's tolerance for
    /// cells the integration rounds to zero).
    #[must_use]
    pub fn passes(&self, level: f64, samples: usize) -> bool {
        self.p_value >= level && (self.impossible as f64) <= 1e-5 * samples as f64 && self.dof > 0
    }
}

/// The per-test level that keeps the family-wise error rate at `significance` over `tests`
/// independent tests (Šidák): `1 − (1 − significance)^(1/tests)`.
#[must_use]
pub fn sidak_level(significance: f64, tests: usize) -> f64 {
    1.0 - (1.0 - significance).powf(1.0 / tests as f64)
}

/// Pearson's test of observed against expected counts: cells expected to get fewer than
/// `min_expected` samples are pooled (smallest first) until the pool reaches it; observations in
/// cells of zero expectation count as impossible. `integral` of the outcome is 0 (see
/// [`Chi2::run`]).
#[must_use]
pub fn pearson(observed: &[f64], expected: &[f64], min_expected: f64) -> Outcome {
    assert_eq!(observed.len(), expected.len());
    let mut order: Vec<usize> = (0..expected.len()).collect();
    order.sort_by(|&a, &b| expected[a].total_cmp(&expected[b]));
    let (mut stat, mut cells, mut impossible) = (0.0, 0usize, 0usize);
    let (mut pool_o, mut pool_e) = (0.0, 0.0);
    for &c in &order {
        let (o, e) = (observed[c], expected[c]);
        if !e.is_finite() {
            return Outcome { statistic: f64::INFINITY, dof: 0, p_value: 0.0, impossible, integral: 0.0 };
        }
        if e <= 0.0 {
            impossible += o as usize;
        } else if e < min_expected || (pool_e > 0.0 && pool_e < min_expected) {
            pool_o += o;
            pool_e += e;
        } else {
            stat += (o - e) * (o - e) / e;
            cells += 1;
        }
    }
    if pool_e > 0.0 {
        stat += (pool_o - pool_e) * (pool_o - pool_e) / pool_e;
        cells += 1;
    } else {
        impossible += pool_o as usize;
    }
    let dof = cells.saturating_sub(1);
    let p_value = if dof == 0 { 0.0 } else { chi2_survival(stat, dof as f64) };
    Outcome { statistic: stat, dof, p_value, impossible, integral: 0.0 }
}

impl<D: Domain> Chi2<D> {
    fn cell(&self, p: D::Point) -> Option<usize> {
        let [x, y] = self.domain.params(p)?;
        let [ex, ey] = self.domain.extent();
        let i = ((x / ex * self.res[0] as f64) as usize).min(self.res[0] - 1);
        let j = ((y / ey * self.res[1] as f64) as usize).min(self.res[1] - 1);
        Some(i * self.res[1] + j)
    }

    /// Observed counts of `samples` calls of `sample` (None: a failed sample), and the number
    /// of samples outside the domain.
    pub fn histogram(&self, mut sample: impl FnMut() -> Option<D::Point>) -> (Vec<f64>, usize) {
        let mut h = vec![0.0; self.res[0] * self.res[1]];
        let mut bad = 0;
        for _ in 0..self.samples {
            if let Some(p) = sample() {
                match self.cell(p) {
                    Some(c) => h[c] += 1.0,
                    None => bad += 1,
                }
            }
        }
        (h, bad)
    }

    /// Expected counts: `samples · ∫_cell pdf` by composite Simpson's rule with `sub` intervals
    /// per cell and dimension; a cell whose estimate differs from the half-resolution one by
    /// enough to matter to the statistic (Richardson's error estimate `|I − I½|/15` above
    /// `0.03 √E`) is integrated again with 32 intervals. Each row of cells (along the first
    /// parameter) has its own nodes, the outermost nudged into the cell by 1e-4 of a step, so
    /// that a density that jumps at a row boundary (the horizon) is integrated on each side with
    /// its own limit.
    pub fn expected(&self, pdf: impl Fn(D::Point) -> f64) -> Vec<f64> {
        let s = self.sub;
        assert!(s.is_multiple_of(4));
        let [rx, ry] = self.res;
        let [ex, ey] = self.domain.extent();
        let (dt, dp) = (ex / rx as f64, ey / ry as f64);
        let mut fine = vec![0.0; rx * ry];
        let mut coarse = vec![0.0; rx * ry];
        let np = ry * s + 1;
        let mut row = vec![0.0; np];
        for ci in 0..rx {
            for a in 0..=s {
                let x = dt * (ci as f64 + node(a, s));
                for (j, v) in row.iter_mut().enumerate() {
                    *v = self.eval(&pdf, x, j as f64 * dp / s as f64);
                }
                let (wa, wa2) = (simpson_weight(a, s), if a % 2 == 0 { simpson_weight(a / 2, s / 2) } else { 0.0 });
                for cj in 0..ry {
                    let (mut acc, mut acc2) = (0.0, 0.0);
                    for b in 0..=s {
                        let v = row[cj * s + b];
                        acc += simpson_weight(b, s) * v;
                        if b % 2 == 0 {
                            acc2 += simpson_weight(b / 2, s / 2) * v;
                        }
                    }
                    fine[ci * ry + cj] += wa * acc;
                    coarse[ci * ry + cj] += wa2 * acc2;
                }
            }
        }
        let n = self.samples as f64;
        let h = dt * dp / (s * s) as f64;
        for (c, e) in fine.iter_mut().enumerate() {
            *e *= h / 9.0 * n;
            let half = coarse[c] * 4.0 * h / 9.0 * n;
            if (*e - half).abs() / 15.0 > 0.03 * e.max(1.0).sqrt() || !e.is_finite() {
                *e = self.integrate_cell(&pdf, c / ry, c % ry, 32) * n;
            }
        }
        fine
    }

    /// `pdf · J` at parameters (x, y); infinite when not finite (which fails the test).
    fn eval(&self, pdf: &impl Fn(D::Point) -> f64, x: f64, y: f64) -> f64 {
        let (p, jacobian) = self.domain.point([x, y]);
        let v = pdf(p);
        if v.is_finite() { v * jacobian } else { f64::INFINITY }
    }

    /// `∫_cell pdf` with `s × s` Simpson intervals.
    fn integrate_cell(&self, pdf: &impl Fn(D::Point) -> f64, ci: usize, cj: usize, s: usize) -> f64 {
        let [ex, ey] = self.domain.extent();
        let (dt, dp) = (ex / self.res[0] as f64, ey / self.res[1] as f64);
        let mut acc = 0.0;
        for a in 0..=s {
            let x = dt * (ci as f64 + node(a, s));
            let mut r = 0.0;
            for b in 0..=s {
                r += simpson_weight(b, s) * self.eval(pdf, x, dp * (cj as f64 + b as f64 / s as f64));
            }
            acc += simpson_weight(a, s) * r;
        }
        acc * dt * dp / (9 * s * s) as f64
    }

    /// Runs the test of `sample` against `pdf`.
    pub fn run(&self, sample: impl FnMut() -> Option<D::Point>, pdf: impl Fn(D::Point) -> f64) -> Outcome {
        let (obs, bad) = self.histogram(sample);
        let exp = self.expected(pdf);
        let mut out = pearson(&obs, &exp, self.min_expected);
        out.impossible += bad;
        out.integral = exp.iter().sum::<f64>() / self.samples as f64;
        out
    }
}

/// Position of Simpson node `a` of `s` in a cell, as a fraction of it (end nodes nudged inside).
fn node(a: usize, s: usize) -> f64 {
    let nudge = if a == 0 {
        1e-4
    } else if a == s {
        -1e-4
    } else {
        0.0
    };
    (a as f64 + nudge) / s as f64
}

/// Composite Simpson weight (1, 4, 2, 4, …, 4, 1) of node `k` of `s` intervals.
fn simpson_weight(k: usize, s: usize) -> f64 {
    if k == 0 || k == s {
        1.0
    } else if k % 2 == 1 {
        4.0
    } else {
        2.0
    }
}

/// P(χ²_k ≥ x) = Q(k/2, x/2), the regularised upper incomplete gamma function.
#[must_use]
pub fn chi2_survival(x: f64, k: f64) -> f64 {
    gamma_q(0.5 * k, 0.5 * x)
}

/// ln Γ(x) for x > 0 (Lanczos, g = 7, n = 9; ~1e-15 relative).
fn ln_gamma(x: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        return (PI / (PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = G[0];
    let t = x + 7.5;
    for (i, g) in G.iter().enumerate().skip(1) {
        a += g / (x + i as f64);
    }
    0.5 * TAU.ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// Regularised upper incomplete gamma Q(a, x) (series for x < a + 1, Lentz's continued
/// fraction otherwise; Numerical Recipes §6.2).
fn gamma_q(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 1.0;
    }
    let lg = ln_gamma(a);
    if x < a + 1.0 {
        let (mut ap, mut sum, mut del) = (a, 1.0 / a, 1.0 / a);
        for _ in 0..100_000 {
            ap += 1.0;
            del *= x / ap;
            sum += del;
            if del.abs() < sum.abs() * 1e-15 {
                break;
            }
        }
        1.0 - sum * (-x + a * x.ln() - lg).exp()
    } else {
        const TINY: f64 = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / TINY;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..100_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < TINY {
                d = TINY;
            }
            c = b + an / c;
            if c.abs() < TINY {
                c = TINY;
            }
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < 1e-15 {
                break;
            }
        }
        (-x + a * x.ln() - lg).exp() * h
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chi2_survival_matches_tables() {
        // Upper-tail critical values of χ² tables.
        for (x, k, p) in
            [(6.634_897, 1.0, 0.01), (3.841_459, 1.0, 0.05), (23.209_25, 10.0, 0.01), (1_106.969, 1000.0, 0.01)]
        {
            let q = chi2_survival(x, k);
            assert!((q - p).abs() < 1e-4 * p.max(1e-2) * 10.0, "Q({x}; {k}) = {q}, want {p}");
        }
        assert!((chi2_survival(2.0, 2.0) - (-1.0f64).exp()).abs() < 1e-12, "k = 2 is exponential");
    }

    /// The harness accepts uniform samples of the unit square and rejects them against a
    /// density that is off by 5 % on each half (the warps' own tests are in `crate::warp`).
    #[test]
    fn accepts_the_right_density_and_rejects_a_wrong_one() {
        let c = Chi2::unit_square(10);
        let mut r = crate::Pcg32::new(11, 2);
        let mut u = || Some(Vec2::new(r.next_f32(), r.next_f32()));
        let right = c.run(&mut u, |_| 1.0);
        assert!(right.passes(0.01, c.samples) && (right.integral - 1.0).abs() < 1e-9, "{right:?}");
        let wrong = c.run(&mut u, |p| if p.x < 0.5 { 1.05 } else { 0.95 });
        assert!(!wrong.passes(0.01, c.samples), "{wrong:?}");
        // Samples outside the domain count as impossible.
        let outside = c.run(|| Some(Vec2::new(1.5, 0.5)), |_| 1.0);
        assert!(outside.impossible == c.samples && !outside.passes(0.01, c.samples));
    }

    /// Cells expected to get fewer than `min_expected` samples are pooled into one cell.
    #[test]
    fn sparse_cells_are_pooled() {
        let out = pearson(&[3.0, 2.0, 1.0, 100.0, 94.0], &[2.0, 2.0, 2.0, 97.0, 97.0], 5.0);
        assert_eq!(out.dof, 2);
        assert!((out.statistic - (0.0 + 9.0 / 97.0 + 9.0 / 97.0)).abs() < 1e-12, "{out:?}");
        let none = pearson(&[1.0, 0.0], &[0.0, 10.0], 5.0);
        assert_eq!(none.impossible, 1);
    }

    #[test]
    fn sidak_level_is_the_per_test_level() {
        let l = sidak_level(0.01, 10);
        assert!(((1.0 - l).powi(10) - 0.99).abs() < 1e-12);
    }
}
