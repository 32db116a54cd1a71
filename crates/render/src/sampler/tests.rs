//! Uniformity (χ²) and stratification of every sampler.
use super::*;
use pathtracer_math::testing::chi2::{Outcome, pearson};

const KINDS: [SamplerKind; 5] =
    [SamplerKind::Independent, SamplerKind::Stratified, SamplerKind::Cmj, SamplerKind::Sobol, SamplerKind::ZSobol];

/// The level of each uniformity test.
const LEVEL: f64 = 1e-4;

/// Pearson's test of `counts` against equal expected counts `expected`.
fn chi2(counts: &[u32], expected: f64) -> Outcome {
    let observed: Vec<f64> = counts.iter().map(|&c| f64::from(c)).collect();
    pearson(&observed, &vec![expected; counts.len()], 5.0)
}

/// The draws of one sample in the integrator's order: pixel 2-D, lens 2-D, then one path vertex
/// with one light sample (light 1-D, light 2-D, BSDF 1-D, BSDF 2-D, roulette 1-D): 11 numbers.
fn draws(s: &mut Sampler) -> [f32; 11] {
    let p = s.get_pixel_2d();
    let l = s.get_2d();
    s.set_dimension(Dims::bounce(0, 1));
    let a = s.get_1d();
    let b = s.get_2d();
    let c = s.get_1d();
    let d = s.get_2d();
    let e = s.get_1d();
    [p.x, p.y, l.x, l.y, a, b.x, b.y, c, d.x, d.y, e]
}

/// Every dimension is uniform (16 bins) and so are 2-D pairs of dimensions (8×8 bins), both
/// the pairs drawn together and pairs across decisions, over 64 pixels × `spp` samples
/// (indices up to `spp_drawn`, beyond the job's count where larger).
fn check_uniform(kind: SamplerKind, spp: u32, spp_drawn: u32) {
    let mut s = Sampler::new(kind, 7, spp, 64, 48);
    let mut pts = Vec::new();
    for py in 0..8 {
        for px in 0..8 {
            for i in 0..spp_drawn {
                s.start_pixel_sample([px * 3, py * 5], u64::from(i));
                pts.push(draws(&mut s));
            }
        }
    }
    let n = pts.len() as f64;
    for d in 0..11 {
        let mut c = [0u32; 16];
        for p in &pts {
            assert!((0.0..1.0).contains(&p[d]), "{kind:?}: dimension {d}: {} outside [0, 1)", p[d]);
            c[(p[d] * 16.0) as usize] += 1;
        }
        let x = chi2(&c, n / 16.0);
        assert!(x.p_value >= LEVEL && x.dof == 15, "{kind:?} spp {spp}: dimension {d}: {x:?}");
    }
    // (0,1) pixel, (2,3) lens, (5,6) light, (8,9) BSDF; across: (0,2), (4,7), (1,8), (5,9), (10,4).
    for (a, b) in [(0, 1), (2, 3), (5, 6), (8, 9), (0, 2), (4, 7), (1, 8), (5, 9), (10, 4), (3, 6)] {
        let mut c = [0u32; 64];
        for p in &pts {
            c[(p[a] * 8.0) as usize * 8 + (p[b] * 8.0) as usize] += 1;
        }
        let x = chi2(&c, n / 64.0);
        assert!(x.p_value >= LEVEL && x.dof == 63, "{kind:?} spp {spp}: dimensions ({a}, {b}): {x:?}");
    }
}

#[test]
fn every_sampler_is_uniform_in_each_dimension_and_pair() {
    for kind in KINDS {
        check_uniform(kind, 64, 64);
        check_uniform(kind, 48, 48);
        // Indices beyond the job's count (stratified and ZSobol start a new generation).
        check_uniform(kind, 16, 64);
    }
}

#[test]
fn a_biased_sampler_fails_the_uniformity_check() {
    // The check can fail: squaring a uniform number is far from uniform.
    let mut c = [0u32; 16];
    let mut s = IndependentSampler::new(1);
    for i in 0..4096 {
        s.start_pixel_sample(0, i);
        let u = s.get_1d();
        c[(u * u * 16.0) as usize] += 1;
    }
    assert!(chi2(&c, 256.0).p_value < LEVEL);
}

/// Whether `pts` (2^m of them) hold exactly one point in every elementary interval
/// [i/2^a, (i+1)/2^a) × [j/2^(m−a), (j+1)/2^(m−a)).
fn is_net(pts: &[Vec2], m: u32) -> bool {
    assert_eq!(pts.len(), 1 << m);
    (0..=m).all(|a| {
        let mut seen = vec![false; 1 << m];
        pts.iter().all(|p| {
            let i = (p.x * (1u32 << a) as f32) as usize;
            let j = (p.y * (1u32 << (m - a)) as f32) as usize;
            let k = (i << (m - a)) | j;
            !std::mem::replace(&mut seen[k], true)
        })
    })
}

fn pair_points(s: &mut Sampler, pixels: &[[u32; 2]], range: std::ops::Range<u64>, dim: u32) -> Vec<Vec2> {
    let mut v = Vec::new();
    for &p in pixels {
        for i in range.clone() {
            s.start_pixel_sample(p, i);
            v.push(if dim == Dims::PIXEL {
                s.get_pixel_2d()
            } else {
                s.set_dimension(dim);
                s.get_2d()
            });
        }
    }
    v
}

#[test]
fn sobol_power_of_two_ranges_are_0_m_2_nets_in_every_pair() {
    let mut s = Sampler::new(SamplerKind::Sobol, 3, 0, 0, 0);
    for m in [1, 4, 6, 8] {
        for block in 0..3u64 {
            let range = block << m..(block + 1) << m;
            for dim in [Dims::PIXEL, Dims::LENS, Dims::bounce(0, 1) + 1, Dims::bsdf(Dims::bounce(2, 1), 1) + 1] {
                for pixel in [[0, 0], [17, 3], [479, 359]] {
                    let pts = pair_points(&mut s, &[pixel], range.clone(), dim);
                    assert!(is_net(&pts, m), "sobol: samples {range:?}, dimension {dim}, pixel {pixel:?}");
                }
            }
        }
    }
    // The check can fail: independent points are not nets.
    let mut ind = Sampler::new(SamplerKind::Independent, 3, 0, 0, 0);
    assert!(!is_net(&pair_points(&mut ind, &[[0, 0]], 0..64, Dims::LENS), 6));
}

#[test]
fn zsobol_pixels_and_2x2_pixel_squares_are_nets() {
    for spp in [16u32, 32] {
        let m = spp.trailing_zeros();
        let mut s = Sampler::new(SamplerKind::ZSobol, 5, spp, 480, 360);
        for dim in [Dims::PIXEL, Dims::LENS, Dims::bounce(1, 1) + 1] {
            // One pixel's samples, and the samples of an aligned 2×2 square together (Morton
            // neighbours: their Sobol indices form one block of 4·spp).
            let one = pair_points(&mut s, &[[6, 10]], 0..u64::from(spp), dim);
            assert!(is_net(&one, m), "zsobol spp {spp}: one pixel, dimension {dim}");
            let square = pair_points(&mut s, &[[6, 10], [7, 10], [6, 11], [7, 11]], 0..u64::from(spp), dim);
            assert!(is_net(&square, m + 2), "zsobol spp {spp}: 2×2 square, dimension {dim}");
        }
    }
}

#[test]
fn stratified_samples_fill_every_stratum_once() {
    for n in [16u32, 12, 7] {
        let mut s = Sampler::new(SamplerKind::Stratified, 9, n, 0, 0);
        let (mut nx, mut seen1, mut seen2) =
            ((f64::from(n).sqrt() as u32).max(1), vec![0; n as usize], vec![0; n as usize]);
        while n % nx != 0 {
            nx -= 1;
        }
        let ny = n / nx;
        for i in 0..n {
            s.start_pixel_sample([4, 2], u64::from(i));
            let p = s.get_2d();
            let u = s.get_1d();
            seen2[(p.y * ny as f32) as usize * nx as usize + (p.x * nx as f32) as usize] += 1;
            seen1[(u * n as f32) as usize] += 1;
        }
        assert!(seen1.iter().all(|&c| c == 1), "n {n}: 1-D strata {seen1:?}");
        assert!(seen2.iter().all(|&c| c == 1), "n {n}: 2-D strata {seen2:?}");
    }
}

#[test]
fn samples_are_a_pure_function_of_pixel_index_and_dimension() {
    // Whatever was drawn before, and in whatever order samples are visited, a (pixel, sample,
    // dimension) gives the same number: ranges of samples rendered apart compose.
    for kind in KINDS {
        let mut a = Sampler::new(kind, 11, 32, 480, 360);
        let mut b = Sampler::new(kind, 11, 32, 480, 360);
        let forward: Vec<[f32; 11]> = (0..40)
            .map(|i| {
                a.start_pixel_sample([5, 9], i);
                draws(&mut a)
            })
            .collect();
        for i in (0..40).rev() {
            b.start_pixel_sample([6, 9], i);
            b.get_2d();
            b.start_pixel_sample([5, 9], i);
            assert_eq!(draws(&mut b), forward[i as usize], "{kind:?}: sample {i}");
        }
        a.start_pixel_sample([5, 9], 3);
        a.set_dimension(Dims::bsdf(Dims::bounce(0, 1), 1));
        assert_eq!(a.get_1d(), forward[3][7], "{kind:?}: a dimension read directly");
    }
}

#[test]
fn names_round_trip() {
    for &(name, kind) in SamplerKind::ALL {
        assert_eq!(SamplerKind::from_name(name), Some(kind));
        assert_eq!(kind.name(), name);
    }
    assert_eq!(SamplerKind::default(), SamplerKind::Cmj);
    assert_eq!(SamplerKind::default_for(false), SamplerKind::Cmj);
    assert_eq!(SamplerKind::default_for(true), SamplerKind::Sobol);
}

#[test]
fn cmj_fills_every_cell_once_and_both_projections_are_n_rooks() {
    // N = 64 (8 × 8), 48 (6 × 8), 50 (7 × 8 cells, 6 empty), 7 (2 × 4, 1 empty), 1.
    for n in [64u32, 48, 50, 7, 1] {
        let cols = (f64::from(n).sqrt() as u32).max(1);
        let rows = n.div_ceil(cols);
        let cells = (cols * rows) as usize;
        for pixel in [[4, 2], [100, 7]] {
            let mut s = Sampler::new(SamplerKind::Cmj, 9, n, 0, 0);
            let (mut cell, mut sx, mut sy, mut strata) =
                (vec![0; cells], vec![0; cells], vec![0; cells], vec![0; n as usize]);
            for i in 0..n {
                s.start_pixel_sample(pixel, u64::from(i));
                s.set_dimension(Dims::bounce(1, 1) + 1);
                let p = s.get_2d();
                let u = s.get_1d();
                cell[(p.y * rows as f32) as usize * cols as usize + (p.x * cols as f32) as usize] += 1;
                sx[(p.x * cells as f32) as usize] += 1;
                sy[(p.y * cells as f32) as usize] += 1;
                strata[(u * n as f32) as usize] += 1;
            }
            for (what, v) in [("cells", &cell), ("x strata", &sx), ("y strata", &sy), ("1-D strata", &strata)] {
                assert!(v.iter().all(|&c| c <= 1), "n {n}: {what} {v:?}");
                assert_eq!(v.iter().sum::<u32>(), n, "n {n}: {what}");
            }
        }
    }
}

#[test]
fn cmj_takes_any_sample_count() {
    // Counts above the largest layout are sequences of layouts; indices beyond 2^32 too.
    for n in [u32::MAX, u32::MAX - 70_000, (1 << 30) + 1, CmjSampler::MAX_LAYOUT + 1, 3] {
        let mut s = Sampler::new(SamplerKind::Cmj, 1, n, 0, 0);
        for i in [0u64, 1, u64::from(n) - 1, u64::from(n) + 5, 1 << 40] {
            s.start_pixel_sample([1, 2], i);
            let (u, p) = (s.get_1d(), s.get_2d());
            assert!(
                (0.0..1.0).contains(&u) && (0.0..1.0).contains(&p.x) && (0.0..1.0).contains(&p.y),
                "n {n}: {u} {p}"
            );
        }
    }
}

/// The permutations of independent seeds as a uniformly random permutation would relate
/// them: over pairs of seeds, σ = π₂ ∘ π₁⁻¹ of [0, 64) has on average one fixed point, and the
/// rank correlation of π₁(i) and π₂(i) has variance 1/(n − 1).
fn permutations_look_unrelated(perm: impl Fn(u32, u32, u64, u32) -> u32) -> Result<(), String> {
    let n = 64u32;
    let pairs = 4000u64;
    let (mut fixed, mut rho2) = (0.0f64, 0.0f64);
    for k in 0..pairs {
        let (s1, s2) = (pathtracer_math::hash_u64(2 * k), pathtracer_math::hash_u64(2 * k + 1));
        let (r1, r2) = (pathtracer_math::hash_u64(s1) as u32, pathtracer_math::hash_u64(s2) as u32);
        let (a, b): (Vec<u32>, Vec<u32>) = (0..n).map(|i| (perm(i, n, s1, r1), perm(i, n, s2, r2))).unzip();
        fixed += a.iter().zip(&b).filter(|(x, y)| x == y).count() as f64;
        let m = f64::from(n - 1) / 2.0;
        let cov: f64 = a.iter().zip(&b).map(|(&x, &y)| (f64::from(x) - m) * (f64::from(y) - m)).sum();
        let var: f64 = (0..n).map(|x| (f64::from(x) - m).powi(2)).sum();
        rho2 += (cov / var).powi(2);
    }
    let (fixed, rho2) = (fixed / pairs as f64, rho2 / pairs as f64 * f64::from(n - 1));
    // Standard errors over 4000 pairs: about 0.016 for the mean fixed points (Poisson, mean 1)
    // and 0.022 for n−1 times the mean ρ² (mean 1, variance about 2): 6σ bounds.
    if (fixed - 1.0).abs() > 0.1 || (rho2 - 1.0).abs() > 0.14 {
        return Err(format!("mean fixed points {fixed:.3} (1), (n − 1)·mean ρ² {rho2:.3} (1)"));
    }
    Ok(())
}

#[test]
fn permutations_of_different_seeds_are_unrelated() {
    permutations_look_unrelated(permutation_element).unwrap();
    // The test can fail: the two-round permutation with a fixed second multiplier that the
    // stratified sampler used before (its padding lost a fifth of the sampler's gain).
    let weak = |i: u32, n: u32, seed: u64, rotation: u32| {
        let mask = u32::MAX >> (n - 1).leading_zeros();
        let s = (mask.count_ones() / 2).max(1);
        let (a, m) = (seed as u32, ((seed >> 32) as u32).wrapping_mul(0x2c1b_3c6d) | 1);
        let mut x = i;
        loop {
            x ^= a & mask;
            x = x.wrapping_mul(m) & mask;
            x ^= x >> s;
            x = x.wrapping_mul(0x9e37_79b9 | 1) & mask;
            x ^= x >> s;
            if x < n {
                break;
            }
        }
        (x + ((u64::from(rotation) * u64::from(n)) >> 32) as u32) % n
    };
    let e = permutations_look_unrelated(weak).expect_err("the weak permutations pass");
    eprintln!("weak permutations: {e}");
}

#[test]
fn cmj_dimensions_of_a_pixel_are_paired_at_random() {
    // Every (pixel, dimension) reads one of the job's few random cell orders from a random
    // position. Two dimensions that picked the same order are paired by a conjugated rotation
    // of it, which for one position in N is the identity: every sample falls in the same
    // cell in both. With 2^3 orders that happens to one pixel in 2^3·64 = 512 for N = 64
    // (a uniformly random pairing: one in 64!); with a single order, to one in 64.
    let (n, pixels) = (64u32, 20_000u32);
    let mut s = Sampler::new(SamplerKind::Cmj, 11, n, 0, 0);
    let (light, bsdf) = (Dims::bounce(0, 1) + 1, Dims::bsdf(Dims::bounce(0, 1), 1) + 1);
    let cell = |p: Vec2| ((p.y * 8.0) as u32, (p.x * 8.0) as u32);
    let mut same = 0;
    for k in 0..pixels {
        let pixel = [k % 200, k / 200];
        let all_equal = (0..n).all(|i| {
            s.start_pixel_sample(pixel, u64::from(i));
            s.set_dimension(light);
            let a = cell(s.get_2d());
            s.set_dimension(bsdf);
            a == cell(s.get_2d())
        });
        same += u32::from(all_equal);
    }
    // Expected about 39 (Poisson); a single order would give about 312.
    assert!(same <= 80, "{same} of {pixels} pixels have the same cells in two dimensions");
}

#[test]
fn cmj_point_sets_differ_between_pixels() {
    // Up to the jitter, a pixel's 2-D point set is fixed by its row and column shuffles σ and
    // τ (its cell order only numbers the points). If the job's tables offer few of them, many
    // pixels share a set and an unlucky draw of the tables raises the error of the whole
    // image (see `SUB_ORDER_BITS`). Among 4,096 pixels nearly all sets must differ: with 2³
    // row and column orders (64 × 64 sets) about 2,590 would, with 2⁷ about 4,088.
    let (n, pixels) = (64u32, 4096u32);
    let mut s = Sampler::new(SamplerKind::Cmj, 5, n, 0, 0);
    let light = Dims::bounce(0, 1) + 1;
    let mut sets = std::collections::HashSet::new();
    for k in 0..pixels {
        let mut set: Vec<(u32, u32)> = (0..n)
            .map(|i| {
                s.start_pixel_sample([k % 64, k / 64], u64::from(i));
                s.set_dimension(light);
                let p = s.get_2d();
                ((p.x * n as f32) as u32, (p.y * n as f32) as u32)
            })
            .collect();
        set.sort_unstable();
        sets.insert(set);
    }
    assert!(sets.len() >= 4000, "only {} distinct point sets among {pixels} pixels", sets.len());
}
