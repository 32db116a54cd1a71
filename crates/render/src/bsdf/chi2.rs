//! Test support: Pearson's χ² goodness-of-fit test of a direction sampler against the density it
//! claims, after Mitsuba 3's `chi2.py` and pbrt-v3/v4's `bsdfs_test.cpp`.
//!
//! The sphere is cut into a (θ, φ) grid; samples are histogrammed into it; the expected count of
//! each cell is `N ∫_cell pdf(ω) dω`, integrated with composite Simpson's rule in θ and φ (`sub`
//! intervals per cell and dimension, integrand `pdf(θ, φ) sin θ`). Cells with an expected count
//! below `min_expected` (5) are pooled (in increasing order of expected count) before the
//! statistic `Σ (O − E)²/E` is compared with the χ² distribution of (cells − 1) degrees of
//! freedom. A test rejects when its p-value is below the level of [`sidak_level`].
use pathtracer_math::Vec3;
use std::f64::consts::{PI, TAU};

/// The grid, sample count and integration resolution of a test.
#[derive(Clone, Copy, Debug)]
pub struct Chi2 {
    /// Cells in θ ∈ [0, π] (even, so that the horizon is a cell boundary).
    pub theta_res: usize,
    /// Cells in φ ∈ [0, 2π).
    pub phi_res: usize,
    /// Number of sampler calls (failed samples count too: they carry no direction).
    pub samples: usize,
    /// Simpson intervals per cell and dimension (even).
    pub sub: usize,
    /// Cells expected to get fewer samples are pooled.
    pub min_expected: f64,
}

impl Default for Chi2 {
    fn default() -> Self {
        Self { theta_res: 40, phi_res: 80, samples: 100_000, sub: 8, min_expected: 5.0 }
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
    /// Samples that fell in cells of zero expected count, plus non-finite samples.
    pub impossible: usize,
    /// ∫ pdf over the sphere (≤ 1; less when samples can fail).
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

impl Chi2 {
    fn cell(&self, w: Vec3) -> Option<usize> {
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
        let i = ((theta / PI * self.theta_res as f64) as usize).min(self.theta_res - 1);
        let j = ((phi / TAU * self.phi_res as f64) as usize).min(self.phi_res - 1);
        Some(i * self.phi_res + j)
    }

    /// Observed counts of `samples` calls of `sample` (None: a failed sample).
    pub fn histogram(&self, mut sample: impl FnMut() -> Option<Vec3>) -> (Vec<f64>, usize) {
        let mut h = vec![0.0; self.theta_res * self.phi_res];
        let mut bad = 0;
        for _ in 0..self.samples {
            if let Some(w) = sample() {
                match self.cell(w) {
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
    /// `0.03 √E`) is integrated again with 32 intervals. Each θ row of cells has its own nodes,
    /// the outermost nudged into the cell by 1e-4 of a step, so that a density that jumps at a
    /// cell boundary (the horizon) is integrated on each side with its own limit.
    pub fn expected(&self, pdf: impl Fn(Vec3) -> f64) -> Vec<f64> {
        let s = self.sub;
        assert!(s.is_multiple_of(4) && self.theta_res.is_multiple_of(2));
        let (dt, dp) = (PI / self.theta_res as f64, TAU / self.phi_res as f64);
        let mut fine = vec![0.0; self.theta_res * self.phi_res];
        let mut coarse = vec![0.0; self.theta_res * self.phi_res];
        let np = self.phi_res * s + 1;
        let mut row = vec![0.0; np];
        for ci in 0..self.theta_res {
            for a in 0..=s {
                let theta = dt * (ci as f64 + node(a, s));
                let st = theta.sin();
                for (j, v) in row.iter_mut().enumerate() {
                    *v = eval(&pdf, theta, j as f64 * dp / s as f64) * st;
                }
                let (wa, wa2) = (simpson_weight(a, s), if a % 2 == 0 { simpson_weight(a / 2, s / 2) } else { 0.0 });
                for cj in 0..self.phi_res {
                    let (mut acc, mut acc2) = (0.0, 0.0);
                    for b in 0..=s {
                        let v = row[cj * s + b];
                        acc += simpson_weight(b, s) * v;
                        if b % 2 == 0 {
                            acc2 += simpson_weight(b / 2, s / 2) * v;
                        }
                    }
                    fine[ci * self.phi_res + cj] += wa * acc;
                    coarse[ci * self.phi_res + cj] += wa2 * acc2;
                }
            }
        }
        let n = self.samples as f64;
        let h = dt * dp / (s * s) as f64;
        for (c, e) in fine.iter_mut().enumerate() {
            *e *= h / 9.0 * n;
            let half = coarse[c] * 4.0 * h / 9.0 * n;
            if (*e - half).abs() / 15.0 > 0.03 * e.max(1.0).sqrt() || !e.is_finite() {
                *e = self.integrate_cell(&pdf, c / self.phi_res, c % self.phi_res, 32) * n;
            }
        }
        fine
    }

    /// `∫_cell pdf` with `s × s` Simpson intervals.
    fn integrate_cell(&self, pdf: &impl Fn(Vec3) -> f64, ci: usize, cj: usize, s: usize) -> f64 {
        let (dt, dp) = (PI / self.theta_res as f64, TAU / self.phi_res as f64);
        let mut acc = 0.0;
        for a in 0..=s {
            let theta = dt * (ci as f64 + node(a, s));
            let st = theta.sin();
            let mut r = 0.0;
            for b in 0..=s {
                r += simpson_weight(b, s) * eval(pdf, theta, dp * (cj as f64 + b as f64 / s as f64));
            }
            acc += simpson_weight(a, s) * r * st;
        }
        acc * dt * dp / (9 * s * s) as f64
    }

    /// Runs the test of `sample` against `pdf`.
    pub fn run(&self, sample: impl FnMut() -> Option<Vec3>, pdf: impl Fn(Vec3) -> f64) -> Outcome {
        let (obs, bad) = self.histogram(sample);
        let exp = self.expected(pdf);
        let integral = exp.iter().sum::<f64>() / self.samples as f64;
        let mut order: Vec<usize> = (0..exp.len()).collect();
        order.sort_by(|&a, &b| exp[a].total_cmp(&exp[b]));
        let (mut stat, mut cells, mut impossible) = (0.0, 0usize, bad);
        let (mut pool_o, mut pool_e) = (0.0, 0.0);
        for &c in &order {
            let (o, e) = (obs[c], exp[c]);
            if !e.is_finite() {
                return Outcome { statistic: f64::INFINITY, dof: 0, p_value: 0.0, impossible, integral };
            }
            if e <= 0.0 {
                impossible += o as usize;
            } else if e < self.min_expected || (pool_e > 0.0 && pool_e < self.min_expected) {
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
        Outcome { statistic: stat, dof, p_value, impossible, integral }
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

/// The density at (θ, φ); infinite when not finite (which fails the test).
fn eval(pdf: &impl Fn(Vec3) -> f64, theta: f64, phi: f64) -> f64 {
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = phi.sin_cos();
    let p = pdf(Vec3::new((st * cp) as f32, (st * sp) as f32, ct as f32));
    if p.is_finite() { p } else { f64::INFINITY }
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

    #[test]
    fn sidak_level_is_the_per_test_level() {
        let l = sidak_level(0.01, 10);
        assert!(((1.0 - l).powi(10) - 0.99).abs() < 1e-12);
    }
}
