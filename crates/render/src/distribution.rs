//! Piecewise-constant distributions in 1D and 2D (pbrt-v4's PiecewiseConstant1D/2D), for
//! importance sampling of tabulated functions such as environment maps.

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
}
