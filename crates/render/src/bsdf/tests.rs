//! Tests of the BSDFs: closed forms (Fresnel, normalisation), sampling against densities
//! (χ², see [`pathtracer_math::testing::chi2`]), energy conservation, reciprocity.
use super::fresnel::{fr_complex, fr_dielectric, fr_dielectric_polarized, fr_schlick, refract};
use super::microfacet::{erf, erf_inv};
use super::*;
use pathtracer_math::testing::chi2::{Chi2, Outcome, sidak_level};
use pathtracer_math::{Pcg32, warp};
use std::f32::consts::PI;

/// Direction at polar angle `theta` and azimuth `phi` (degrees).
fn dir(theta: f32, phi: f32) -> Vec3 {
    let (t, p) = (theta.to_radians(), phi.to_radians());
    Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos())
}

fn u2(rng: &mut Pcg32) -> Vec2 {
    Vec2::new(rng.next_f32(), rng.next_f32())
}

fn uniform_sphere(rng: &mut Pcg32) -> Vec3 {
    warp::square_to_uniform_sphere(u2(rng))
}

fn close(a: f32, b: f32, rel: f32) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs()) + 1e-7
}

fn close3(a: Vec3, b: Vec3, rel: f32) -> bool {
    (a - b).abs().max_element() <= rel * a.abs().max(b.abs()).max_element() + 1e-7
}

const GOLD_ETA: Vec3 = Vec3::new(0.143, 0.374, 1.442);
const GOLD_K: Vec3 = Vec3::new(3.983, 2.385, 1.603);

fn conductor(d: MicrofacetDistribution, alpha: f32) -> Bxdf {
    Bxdf::Conductor { eta: GOLD_ETA, k: GOLD_K, microfacet: Microfacet::new(d, alpha) }
}

/// A conductor with F ≈ 1 everywhere (|η̃| → ∞).
fn white_conductor(d: MicrofacetDistribution, alpha: f32) -> Bxdf {
    Bxdf::Conductor { eta: Vec3::ONE, k: Vec3::splat(1e4), microfacet: Microfacet::new(d, alpha) }
}

fn rough_glass(d: MicrofacetDistribution, alpha: f32, eta: f32) -> Bxdf {
    Bxdf::RoughDielectric {
        r: Vec3::ONE,
        t: Vec3::ONE,
        eta,
        microfacet: Microfacet::new(d, alpha),
        fresnel: FresnelModel::Exact,
    }
}

fn smooth_glass(eta: f32) -> Bxdf {
    Bxdf::Dielectric { r: Vec3::ONE, t: Vec3::ONE, eta, fresnel: FresnelModel::Exact }
}

use MicrofacetDistribution::{Beckmann, Ggx};

// ---------------------------------------------------------------- Fresnel and helpers

#[test]
fn dielectric_fresnel_closed_forms() {
    // Normal incidence: ((n − 1)/(n + 1))², from either side.
    for n in [1.33f32, 1.5, 2.4] {
        let r0 = ((n - 1.0) / (n + 1.0)).powi(2);
        assert!(close(fr_dielectric(1.0, n), r0, 1e-5), "{n}");
        assert!(close(fr_dielectric(-1.0, n), r0, 1e-5), "{n} from inside");
        assert!(close(fr_schlick(1.0, n), r0, 1e-5), "Schlick is exact at normal incidence");
        // Brewster's angle tan θ_B = n: the p-polarised reflectance vanishes.
        let cos_b = n.atan().cos();
        let (rs, rp) = fr_dielectric_polarized(cos_b, n);
        assert!(rp < 1e-10 && rs > 0.01, "Brewster: R_p = {rp}, R_s = {rs}");
        // Grazing incidence reflects everything.
        assert!(fr_dielectric(1e-6, n) > 0.999);
        // Total internal reflection beyond the critical angle asin(1/n), from the inside.
        let crit = (1.0 / n).asin();
        assert_eq!(fr_dielectric(-(crit + 0.01).cos(), n), 1.0);
        assert_eq!(fr_schlick(-(crit + 0.01).cos(), n), 1.0);
        assert!(fr_dielectric(-(crit - 0.01).cos(), n) < 1.0);
    }
    // A hand-computed value: n = 1.5 at 60°: R_s = 0.176 43, R_p = 0.001 81.
    let (rs, rp) = fr_dielectric_polarized(0.5, 1.5);
    assert!((rs - 0.176_43).abs() < 2e-4 && (rp - 0.001_81).abs() < 2e-5, "{rs} {rp}");
    // Schlick stays close to exact up to 60°.
    for deg in [0.0f32, 20.0, 40.0, 60.0] {
        let c = deg.to_radians().cos();
        assert!((fr_schlick(c, 1.5) - fr_dielectric(c, 1.5)).abs() < 0.025, "{deg}°");
    }
    assert!(fr_dielectric(0.7, 1.0) == 0.0, "index-matched: no reflection");
}

#[test]
fn conductor_fresnel_closed_forms() {
    // Normal incidence: ((n − 1)² + k²)/((n + 1)² + k²); gold-like red channel by hand:
    // (0.857² + 3.983²)/(1.143² + 3.983²) = 16.598/17.171 = 0.966 64.
    for (n, k) in [(0.143f32, 3.983f32), (0.374, 2.385), (1.442, 1.603), (0.2, 7.0)] {
        let want = ((n - 1.0).powi(2) + k * k) / ((n + 1.0).powi(2) + k * k);
        assert!(close(fr_complex(1.0, n, k), want, 1e-5), "{n} {k}");
        assert!(fr_complex(1e-4, n, k) > 0.99, "grazing");
    }
    assert!((fr_complex(1.0, 0.143, 3.983) - 0.966_64).abs() < 1e-4);
    // With k = 0 the complex formula is the dielectric one.
    for deg in [0.0f32, 30.0, 60.0, 80.0, 89.0] {
        let c = deg.to_radians().cos();
        assert!(close(fr_complex(c, 1.5, 0.0), fr_dielectric(c, 1.5), 1e-4), "{deg}°");
    }
}

#[test]
fn refraction_obeys_snell() {
    let mut rng = Pcg32::new(11, 3);
    for _ in 0..1000 {
        let w = uniform_sphere(&mut rng);
        let eta = 1.5;
        match refract(w, Vec3::Z, eta) {
            Some((t, etap)) => {
                let (si, st) = (w.truncate().length(), t.truncate().length());
                assert!(close(si, etap * st, 1e-4) && w.z * t.z < 0.0 && close(t.length(), 1.0, 1e-5));
                // Tangential components are opposite; refracting back returns w.
                assert!(w.x * t.x <= 1e-6 && w.y * t.y <= 1e-6);
                let (back, e2) = refract(t, Vec3::Z, eta).unwrap();
                assert!((back - w).length() < 1e-4 && close(e2 * etap, 1.0, 1e-6));
            }
            None => assert!(w.z < 0.0 && w.truncate().length() > 1.0 / eta - 1e-5, "TIR only from inside"),
        }
    }
}

#[test]
fn erf_and_its_inverse() {
    for (x, want) in [(0.5f64, 0.520_499_877_813_046_5), (1.0, 0.842_700_792_949_714_9), (2.0, 0.995_322_265_018_952_7)]
    {
        assert!((erf(x) - want).abs() < 2e-7 && (erf(-x) + want).abs() < 2e-7, "erf({x})");
    }
    for i in -99..=99 {
        let y = f64::from(i) / 100.0;
        assert!((erf(erf_inv(y)) - y).abs() < 1e-6, "{y}");
    }
}

// ---------------------------------------------------------------- microfacet distributions

/// ∫ D(m) cos θ_m dm = 1 (projected area), by Simpson in θ (D is isotropic).
#[test]
fn normal_distributions_are_normalised() {
    for d in [Beckmann, Ggx] {
        for alpha in [0.05f32, 0.25, 0.6, 1.0] {
            let mf = Microfacet::new(d, alpha);
            let n = 20_000;
            let h = std::f64::consts::FRAC_PI_2 / f64::from(n);
            let mut s = 0.0;
            for i in 0..=n {
                let t = f64::from(i) * h;
                let w = if i == 0 || i == n {
                    1.0
                } else if i % 2 == 1 {
                    4.0
                } else {
                    2.0
                };
                let m = Vec3::new(t.sin() as f32, 0.0, t.cos() as f32);
                s += w * f64::from(mf.d(m)) * t.cos() * t.sin();
            }
            let integral = s * h / 3.0 * std::f64::consts::TAU;
            assert!((integral - 1.0).abs() < 1e-3, "{d:?} α={alpha}: {integral}");
        }
    }
}

/// The visible-normal density integrates to 1 — a check of Λ (exact for GGX; Beckmann's
/// rational Λ is within 0.4 %).
#[test]
fn visible_normal_densities_are_normalised() {
    for d in [Beckmann, Ggx] {
        for alpha in [0.25f32, 0.6] {
            let mf = Microfacet::new(d, alpha);
            for theta in [0.0f32, 45.0, 80.0] {
                let w = dir(theta, 30.0);
                let (nt, np) = (400, 400);
                let (ht, hp) = (std::f64::consts::FRAC_PI_2 / f64::from(nt), std::f64::consts::TAU / f64::from(np));
                let mut s = 0.0;
                for i in 0..nt {
                    let t = (f64::from(i) + 0.5) * ht;
                    for j in 0..np {
                        let p = (f64::from(j) + 0.5) * hp;
                        let m = Vec3::new((t.sin() * p.cos()) as f32, (t.sin() * p.sin()) as f32, t.cos() as f32);
                        s += f64::from(mf.pdf_visible(w, m)) * t.sin();
                    }
                }
                let integral = s * ht * hp;
                let tol = if d == Ggx { 2e-3 } else { 5e-3 };
                assert!((integral - 1.0).abs() < tol, "{d:?} α={alpha} θ={theta}: {integral}");
            }
        }
    }
}

// ---------------------------------------------------------------- mapping from materials

#[test]
fn materials_map_to_their_models() {
    let c = Vec3::new(0.9, 0.8, 0.7);
    let glass = |roughness| MaterialKind::Glass { reflectance: Vec3::ONE, transmittance: c, roughness, ior: 1.5 };
    assert!(matches!(
        Bxdf::from_material(&glass(0.0)),
        Bxdf::Dielectric { t, eta, fresnel: FresnelModel::Exact, .. } if t == c && eta == 1.5
    ));
    assert!(matches!(
        Bxdf::from_material(&glass(0.2)),
        Bxdf::RoughDielectric { microfacet: Microfacet { distribution: Ggx, alpha }, .. } if alpha == 0.2
    ));
    let refr = MaterialKind::Refraction { transmittance: c, roughness: 0.3, ior: 1.33 };
    assert_eq!(Bxdf::from_material(&refr), Bxdf::Refraction { t: c, eta: 1.33 });
    let mf = MaterialKind::Microfacet { alpha: 0.3, eta: GOLD_ETA, k: GOLD_K };
    assert_eq!(
        Bxdf::from_material(&mf),
        Bxdf::Conductor { eta: GOLD_ETA, k: GOLD_K, microfacet: Microfacet::new(Beckmann, 0.3) }
    );
    let opt = BxdfOptions { fresnel: FresnelModel::Schlick, conductor_distribution: Ggx, ..Default::default() };
    assert!(matches!(
        Bxdf::from_material_with(&glass(0.0), &opt),
        Bxdf::Dielectric { fresnel: FresnelModel::Schlick, .. }
    ));
    assert!(matches!(
        Bxdf::from_material_with(&mf, &opt),
        Bxdf::Conductor { microfacet: Microfacet { distribution: Ggx, .. }, .. }
    ));
    assert_eq!(
        Bxdf::from_material(&glass(0.0)).with_fresnel(FresnelModel::Schlick),
        Bxdf::from_material_with(&glass(0.0), &opt)
    );
    assert!(Bxdf::from_material(&glass(0.0)).is_delta() && Bxdf::from_material(&refr).is_delta());
    assert!(!Bxdf::from_material(&glass(0.2)).is_delta() && !Bxdf::from_material(&mf).is_delta());
    let smooth_metal = MaterialKind::Microfacet { alpha: 1e-5, eta: GOLD_ETA, k: GOLD_K };
    assert!(Bxdf::from_material(&smooth_metal).is_delta());
}

// ---------------------------------------------------------------- smooth lobes

#[test]
fn diffuse_sample_matches_f_and_pdf() {
    let b = Bxdf::Diffuse { r: Vec3::new(0.2, 0.5, 0.8) };
    let mut rng = Pcg32::new(3, 3);
    let wo = Vec3::new(0.3, -0.2, 0.9).normalize();
    for _ in 0..1000 {
        let s = b.sample_f(wo, 0.5, u2(&mut rng)).unwrap();
        assert!((s.pdf - b.pdf(wo, s.wi)).abs() < 1e-5);
        assert!((s.f - b.f(wo, s.wi)).length() < 1e-6);
        assert!(s.wi.z > 0.0 && !s.is_delta);
    }
    // Below the surface: no reflection.
    assert_eq!(b.f(wo, Vec3::new(0.0, 0.0, -1.0)), Vec3::ZERO);
}

#[test]
fn white_diffuse_conserves_energy_exactly_in_expectation() {
    // ∫ f cos dω = R: the sample weight f·cos/pdf is exactly R for cosine sampling.
    let b = Bxdf::Diffuse { r: Vec3::ONE };
    let wo = Vec3::Z;
    let mut rng = Pcg32::new(1, 2);
    for _ in 0..100 {
        let s = b.sample_f(wo, 0.5, u2(&mut rng)).unwrap();
        let w = s.f * s.wi.z / s.pdf;
        assert!((w - Vec3::ONE).abs().max_element() < 1e-4, "{w}");
    }
}

#[test]
fn mirror_reflects_about_the_normal() {
    let b = Bxdf::Mirror { r: Vec3::splat(0.9) };
    let wo = Vec3::new(0.6, 0.0, 0.8);
    let s = b.sample_f(wo, 0.5, Vec2::ZERO).unwrap();
    assert!((s.wi - Vec3::new(-0.6, 0.0, 0.8)).length() < 1e-6 && s.is_delta);
    assert!((s.f * s.wi.z / s.pdf - Vec3::splat(0.9)).length() < 1e-6);
    assert_eq!(b.f(wo, s.wi), Vec3::ZERO, "a delta has no density at a given direction");
}

#[test]
fn smooth_conductor_is_a_fresnel_mirror() {
    let b = conductor(Ggx, 1e-5);
    assert!(b.is_delta());
    let wo = dir(60.0, 10.0);
    let s = b.sample_f(wo, 0.5, Vec2::new(0.3, 0.7)).unwrap();
    assert!(s.is_delta && (s.wi - Vec3::new(-wo.x, -wo.y, wo.z)).length() < 1e-6);
    let want = super::fresnel::fr_conductor(0.5, GOLD_ETA, GOLD_K);
    assert!(close3(s.f * s.wi.z / s.pdf, want, 1e-5));
    assert_eq!(b.f(wo, s.wi), Vec3::ZERO);
    assert_eq!(b.pdf(wo, s.wi), 0.0);
}

/// R + T = 1: the two delta lobes' probabilities are F and 1 − F, their weights the tints
/// (transmission: over η²), so the expected throughput, with η² undone, is exactly 1.
#[test]
fn smooth_dielectric_splits_energy_by_fresnel() {
    let (r, t) = (Vec3::new(0.9, 0.8, 0.7), Vec3::new(0.5, 0.6, 0.7));
    for fresnel in [FresnelModel::Exact, FresnelModel::Schlick] {
        for eta in [1.33f32, 1.5, 2.0] {
            let b = Bxdf::Dielectric { r, t, eta, fresnel };
            for theta in [0.0f32, 30.0, 60.0, 89.0, 140.0, 170.0] {
                let wo = dir(theta, 25.0);
                let f = fresnel.reflectance(wo.z, eta);
                let sr = b.sample_f(wo, 0.0, Vec2::ZERO).unwrap();
                let st = b.sample_f(wo, 0.999_999, Vec2::ZERO).unwrap();
                assert!(sr.is_delta && st.is_delta && sr.eta == 1.0);
                assert!(close(sr.pdf, f, 1e-6), "{fresnel:?} η={eta} θ={theta}: F={f} {sr:?}");
                assert!((sr.wi - Vec3::new(-wo.x, -wo.y, wo.z)).length() < 1e-6);
                assert!(close3(sr.f * sr.wi.z.abs() / sr.pdf, r, 1e-5));
                if f == 1.0 {
                    assert!(st == sr, "total internal reflection");
                    continue;
                }
                assert!(close(st.pdf, 1.0 - f, 1e-5) && close(sr.pdf + st.pdf, 1.0, 1e-6), "{st:?}");
                // Transmission: Snell, the radiance factor 1/η², η = η_t/η_i along the path.
                let etap = if wo.z > 0.0 { eta } else { 1.0 / eta };
                assert!(st.wi.z * wo.z < 0.0 && close(st.eta, etap, 1e-6));
                assert!(close(wo.truncate().length(), etap * st.wi.truncate().length(), 1e-4));
                assert!(close3(st.f * st.wi.z.abs() / st.pdf, t / (etap * etap), 1e-4));
                let white = Bxdf::Dielectric { r: Vec3::ONE, t: Vec3::ONE, eta, fresnel };
                let (wr, wt) =
                    (white.sample_f(wo, 0.0, Vec2::ZERO).unwrap(), white.sample_f(wo, 0.999_999, Vec2::ZERO).unwrap());
                let energy = wr.pdf * (wr.f.x * wr.wi.z.abs() / wr.pdf)
                    + wt.pdf * (wt.f.x * wt.wi.z.abs() / wt.pdf) * wt.eta * wt.eta;
                assert!(close(energy, 1.0, 1e-5), "{fresnel:?} η={eta} θ={theta}: R + T = {energy}");
            }
        }
    }
}

/// From inside beyond the critical angle every sample reflects, with the full weight.
#[test]
fn total_internal_reflection() {
    let eta = 1.5f32;
    let crit = (1.0 / eta).asin().to_degrees();
    let mut rng = Pcg32::new(8, 8);
    for b in [smooth_glass(eta), Bxdf::Refraction { t: Vec3::splat(0.7), eta }] {
        for theta_inside in [crit + 0.5, 50.0, 70.0, 89.0] {
            let wo = dir(180.0 - theta_inside, 40.0);
            for _ in 0..200 {
                let s = b.sample_f(wo, rng.next_f32(), u2(&mut rng)).unwrap();
                assert!(s.wi.z < 0.0 && (s.wi - Vec3::new(-wo.x, -wo.y, wo.z)).length() < 1e-5, "{b:?} {theta_inside}");
                assert!(close3(s.f * s.wi.z.abs() / s.pdf, Vec3::ONE, 1e-5) && s.eta == 1.0);
            }
        }
        // Just inside the critical angle light gets out.
        let wo = dir(180.0 - (crit - 1.0), 40.0);
        let out = (0..200).filter(|_| b.sample_f(wo, rng.next_f32(), u2(&mut rng)).unwrap().wi.z > 0.0).count();
        assert!(out > 0, "{b:?}");
    }
}

#[test]
fn refraction_only_always_refracts_outside_tir() {
    let t = Vec3::new(0.9, 0.7, 0.5);
    let b = Bxdf::Refraction { t, eta: 1.5 };
    for theta in [0.0f32, 30.0, 80.0, 150.0, 170.0] {
        let wo = dir(theta, 70.0);
        for uc in [0.0, 0.5, 0.99] {
            let s = b.sample_f(wo, uc, Vec2::new(0.5, 0.5)).unwrap();
            let etap = if wo.z > 0.0 { 1.5 } else { 1.0 / 1.5 };
            assert!(s.is_delta && s.wi.z * wo.z < 0.0 && close(s.eta, etap, 1e-6));
            assert!(close3(s.f * s.wi.z.abs() / s.pdf, t / (etap * etap), 1e-5), "no Fresnel loss, radiance 1/η²");
        }
    }
}

// ---------------------------------------------------------------- rough lobes: consistency

fn rough_models() -> Vec<Bxdf> {
    let mut v = vec![Bxdf::Diffuse { r: Vec3::splat(0.7) }];
    for d in [Beckmann, Ggx] {
        for a in [0.05, 0.25, 0.6] {
            v.push(conductor(d, a));
            v.push(rough_glass(d, a, 1.5));
        }
    }
    v.push(Bxdf::RoughDielectric {
        r: Vec3::new(0.9, 0.5, 0.2),
        t: Vec3::new(0.2, 0.5, 0.9),
        eta: 1.33,
        microfacet: Microfacet::new(Ggx, 0.3),
        fresnel: FresnelModel::Schlick,
    });
    v
}

#[test]
fn sampled_f_and_pdf_match_evaluation() {
    let mut rng = Pcg32::new(21, 5);
    for b in rough_models() {
        assert!(!b.is_delta());
        let mut n = 0;
        for _ in 0..2000 {
            let wo = uniform_sphere(&mut rng);
            let Some(s) = b.sample_f(wo, rng.next_f32(), u2(&mut rng)) else {
                continue;
            };
            n += 1;
            assert!(!s.is_delta && s.pdf > 0.0 && s.pdf.is_finite() && s.f.is_finite());
            assert!(close(s.pdf, b.pdf(wo, s.wi), 2e-3), "{b:?} wo={wo} wi={} {} vs {}", s.wi, s.pdf, b.pdf(wo, s.wi));
            assert!(close3(s.f, b.f(wo, s.wi), 2e-3), "{b:?} wo={wo} wi={} {} vs {}", s.wi, s.f, b.f(wo, s.wi));
            let transmitted = s.wi.z * wo.z < 0.0;
            let etap = if !transmitted {
                1.0
            } else if let Bxdf::RoughDielectric { eta, .. } = b {
                if wo.z > 0.0 { eta } else { 1.0 / eta }
            } else {
                f32::NAN
            };
            assert!(close(s.eta, etap, 1e-5), "{b:?}");
        }
        assert!(n > 1000, "{b:?}: {n} samples");
    }
}

/// `eval_pdf` returns exactly `(f, pdf)`, bit for bit, for every model (delta ones and black
/// included) and for world-space BSDFs with tilted shading normals (where the leak check
/// refuses some pairs): light sampling uses it in their place, so images must not move.
#[test]
fn eval_pdf_is_f_and_pdf_exactly() {
    let mut rng = Pcg32::new(8, 13);
    let mut models = rough_models();
    models.extend([
        Bxdf::Black,
        Bxdf::Mirror { r: Vec3::ONE },
        smooth_glass(1.5),
        Bxdf::Diffuse { r: Vec3::new(0.2, 0.4, 0.8) },
    ]);
    let (mut nonzero, mut refused) = (0, 0);
    for b in &models {
        for _ in 0..500 {
            let (wo, wi) = (uniform_sphere(&mut rng), uniform_sphere(&mut rng));
            let (f, pdf) = b.eval_pdf(wo, wi);
            assert_eq!(
                (f.to_array().map(f32::to_bits), pdf.to_bits()),
                (b.f(wo, wi).to_array().map(f32::to_bits), b.pdf(wo, wi).to_bits()),
                "{b:?}"
            );
            let ng = uniform_sphere(&mut rng);
            let ns = (ng + 0.5 * uniform_sphere(&mut rng)).normalize();
            let bsdf = Bsdf::new(*b, ns, ng);
            let (f, pdf) = bsdf.eval_pdf(wo, wi);
            let want = (bsdf.f(wo, wi), bsdf.pdf(wo, wi));
            assert_eq!(
                (f.to_array().map(f32::to_bits), pdf.to_bits()),
                (want.0.to_array().map(f32::to_bits), want.1.to_bits()),
                "{b:?}"
            );
            nonzero += usize::from(pdf > 0.0);
            refused += usize::from(b.pdf(bsdf.frame.to_local(wo), bsdf.frame.to_local(wi)) > 0.0 && pdf == 0.0);
        }
    }
    assert!(nonzero > 3000 && refused > 50, "{nonzero} non-zero densities, {refused} refused by the leak check");
}

/// f(wo, wi) = f(wi, wo) for reflection; for transmission under radiance transport
/// f(wo, wi)/η(wo)² = f(wi, wo)/η(wi)² (η(w): the index on w's side).
#[test]
fn reciprocity() {
    let mut rng = Pcg32::new(4, 44);
    for b in rough_models() {
        let eta = if let Bxdf::RoughDielectric { eta, .. } = b { eta } else { 1.0 };
        let side = |w: Vec3| if w.z > 0.0 { 1.0 } else { eta };
        let (mut refl, mut trans) = (0, 0);
        for _ in 0..5_000 {
            // Pairs where f matters: wi sampled from wo.
            let wo = uniform_sphere(&mut rng);
            let Some(s) = b.sample_f(wo, rng.next_f32(), u2(&mut rng)) else {
                continue;
            };
            let wi = s.wi;
            let (a, c) = (b.f(wo, wi), b.f(wi, wo));
            let (a, c) = (a / (side(wo) * side(wo)), c / (side(wi) * side(wi)));
            assert!(close3(a, c, 2e-3), "{b:?} wo={wo} wi={wi}: {a} vs {c}");
            if wo.z * wi.z > 0.0 { refl += 1 } else { trans += 1 }
        }
        assert!(refl > 100, "{b:?}");
        assert!(eta == 1.0 || trans > 100, "{b:?}");
    }
}

// ---------------------------------------------------------------- energy

/// Mean and standard error of the sample weight f·|cos θi|/pdf (first channel), with the
/// radiance factor undone on transmission (multiplied by `eta²`), and its maximum.
fn albedo(b: &Bxdf, wo: Vec3, n: usize, rng: &mut Pcg32) -> (f64, f64, f64) {
    let (mut s, mut s2, mut max) = (0.0, 0.0, 0.0f64);
    for _ in 0..n {
        if let Some(x) = b.sample_f(wo, rng.next_f32(), u2(rng)) {
            let w = f64::from(x.f.x * x.wi.z.abs() / x.pdf * x.eta * x.eta);
            s += w;
            s2 += w * w;
            max = max.max(w);
        }
    }
    let m = s / n as f64;
    (m, ((s2 / n as f64 - m * m).max(0.0) / n as f64).sqrt(), max)
}

/// White furnace: with F = 1 (conductor) or white tints (dielectric, counting R + T), single
/// scattering can only lose energy: every weight is G/G₁ ≤ 1. Near-smooth surfaces at normal
/// incidence lose almost nothing.
#[test]
fn white_furnace_never_creates_energy() {
    let mut rng = Pcg32::new(99, 1);
    for d in [Beckmann, Ggx] {
        for alpha in [0.05f32, 0.25, 0.6, 1.0] {
            for b in [white_conductor(d, alpha), rough_glass(d, alpha, 1.5)] {
                for theta in [0.0f32, 60.0, 85.0, 130.0, 175.0] {
                    let wo = dir(theta, 15.0);
                    let (m, se, max) = albedo(&b, wo, 10_000, &mut rng);
                    assert!(max <= 1.0 + 1e-3, "{b:?} θ={theta}: weight {max}");
                    assert!(m <= 1.0 + 1e-3 && m > 0.3, "{b:?} θ={theta}: albedo {m} ± {se}");
                    if alpha == 0.05 && (theta == 0.0 || theta == 175.0) {
                        assert!(m > 0.99, "{b:?} θ={theta}: albedo {m}");
                    }
                }
            }
        }
    }
    // Lambert conserves exactly; a coloured conductor reflects less than its F at normal incidence.
    let (m, _, _) = albedo(&Bxdf::Diffuse { r: Vec3::ONE }, dir(40.0, 0.0), 1000, &mut rng);
    assert!((m - 1.0).abs() < 1e-4);
    let (m, _, _) = albedo(&conductor(Ggx, 0.05), Vec3::Z, 20_000, &mut rng);
    assert!(m <= f64::from(fr_complex(1.0, GOLD_ETA.x, GOLD_K.x)) + 1e-3 && m > 0.9, "{m}");
}

/// The importance-sampled albedo agrees with a uniform-sphere estimate of ∫ f |cos θi| dωi,
/// which does not involve the sampler or the pdf.
#[test]
fn albedo_agrees_with_uniform_sampling() {
    let mut rng = Pcg32::new(5, 55);
    let models =
        [conductor(Beckmann, 0.6), conductor(Ggx, 0.5), rough_glass(Ggx, 0.6, 1.5), rough_glass(Beckmann, 0.5, 1.33)];
    for b in models {
        let eta = if let Bxdf::RoughDielectric { eta, .. } = b { eta } else { 1.0 };
        for theta in [20.0f32, 70.0, 160.0] {
            let wo = dir(theta, 100.0);
            let (m, se, _) = albedo(&b, wo, 20_000, &mut rng);
            let n = 100_000;
            let (mut s, mut s2) = (0.0f64, 0.0f64);
            for _ in 0..n {
                let wi = uniform_sphere(&mut rng);
                let etap = if wo.z * wi.z > 0.0 {
                    1.0
                } else if wo.z > 0.0 {
                    eta
                } else {
                    1.0 / eta
                };
                let v = f64::from(b.f(wo, wi).x * wi.z.abs() * 4.0 * PI * etap * etap);
                s += v;
                s2 += v * v;
            }
            let mu = s / f64::from(n);
            let se_u = ((s2 / f64::from(n) - mu * mu) / f64::from(n)).sqrt();
            let z = (m - mu) / (se * se + se_u * se_u).sqrt();
            assert!(z.abs() < 4.5, "{b:?} θ={theta}: sampled {m} ± {se}, uniform {mu} ± {se_u}");
        }
    }
}

// ---------------------------------------------------------------- χ² tests of the samplers

/// What a χ² case samples: a BSDF's directions, or the visible normals of a distribution.
#[derive(Clone, Copy)]
enum Sampler {
    Bxdf(Bxdf),
    Vndf(Microfacet),
}

struct Case {
    name: String,
    sampler: Sampler,
    wo: Vec3,
}

/// Every χ² test of the suite (the Šidák correction counts them all).
fn chi2_cases() -> Vec<Case> {
    let mut v = Vec::new();
    let mut add = |name: String, bxdf: Bxdf, theta: f32| {
        v.push(Case { name, sampler: Sampler::Bxdf(bxdf), wo: dir(theta, 30.0) })
    };
    for theta in [0.0, 70.0, 120.0] {
        add(format!("diffuse θo={theta}"), Bxdf::Diffuse { r: Vec3::ONE }, theta);
    }
    for d in [Beckmann, Ggx] {
        for alpha in [0.05, 0.25, 0.6] {
            for theta in [0.0, 45.0, 85.0] {
                add(format!("conductor {d:?} α={alpha} θo={theta}"), conductor(d, alpha), theta);
            }
        }
        add(format!("conductor {d:?} α=0.25 from below"), conductor(d, 0.25), 140.0);
    }
    for alpha in [0.05, 0.25, 0.6] {
        // Outside: normal, oblique, grazing; inside: within and beyond the critical angle (41.8°).
        for theta in [0.0, 45.0, 85.0, 150.0, 125.0] {
            add(format!("rough glass GGX α={alpha} θo={theta}"), rough_glass(Ggx, alpha, 1.5), theta);
        }
    }
    add("rough glass Beckmann α=0.25 outside".into(), rough_glass(Beckmann, 0.25, 1.5), 45.0);
    add("rough glass Beckmann α=0.25 inside".into(), rough_glass(Beckmann, 0.25, 1.5), 150.0);
    for d in [Beckmann, Ggx] {
        for (alpha, theta) in [(0.1, 80.0), (0.5, 0.0), (0.5, 60.0), (0.5, 170.0)] {
            let sampler = Sampler::Vndf(Microfacet::new(d, alpha));
            v.push(Case {
                name: format!("visible normals {d:?} α={alpha} θo={theta}"), sampler, wo: dir(theta, 30.0)
            });
        }
    }
    v
}

fn chi2_level() -> f64 {
    sidak_level(0.01, chi2_cases().len())
}

fn run_chi2(case: &Case, seed: u64) -> Outcome {
    let mut rng = Pcg32::new(seed, 7);
    let wo = case.wo;
    match case.sampler {
        Sampler::Bxdf(b) => Chi2::default()
            .run(|| b.sample_f(wo, rng.next_f32(), u2(&mut rng)).map(|s| s.wi), |wi| f64::from(b.pdf(wo, wi))),
        Sampler::Vndf(mf) => {
            Chi2::default().run(|| Some(mf.sample_visible(wo, u2(&mut rng))), |m| f64::from(mf.pdf_visible(wo, m)))
        }
    }
}

fn run_chi2_group(filter: impl Fn(&Case) -> bool) {
    let level = chi2_level();
    let cases = chi2_cases();
    let mut failures = Vec::new();
    let mut ran = 0;
    for (i, case) in cases.iter().enumerate().filter(|(_, c)| filter(c)) {
        let out = run_chi2(case, 1000 + i as u64);
        ran += 1;
        // The density integrates to at most 1 (less where samples are lost).
        if !out.passes(level, Chi2::default().samples) || out.integral > 1.005 {
            failures.push(format!(
                "{}: χ² = {:.1} on {} dof, p = {:.3e}, {} impossible samples, ∫pdf = {:.4}",
                case.name, out.statistic, out.dof, out.p_value, out.impossible, out.integral
            ));
        }
    }
    assert!(ran > 0);
    assert!(failures.is_empty(), "χ² rejected (level {level:.2e}):\n{}", failures.join("\n"));
}

#[test]
fn chi2_diffuse() {
    run_chi2_group(|c| matches!(c.sampler, Sampler::Bxdf(Bxdf::Diffuse { .. })));
}

#[test]
fn chi2_conductor_beckmann() {
    run_chi2_group(|c| {
        matches!(
            c.sampler,
            Sampler::Bxdf(Bxdf::Conductor { microfacet: Microfacet { distribution: Beckmann, .. }, .. })
        )
    });
}

#[test]
fn chi2_conductor_ggx() {
    run_chi2_group(|c| {
        matches!(c.sampler, Sampler::Bxdf(Bxdf::Conductor { microfacet: Microfacet { distribution: Ggx, .. }, .. }))
    });
}

#[test]
fn chi2_rough_dielectric() {
    run_chi2_group(|c| matches!(c.sampler, Sampler::Bxdf(Bxdf::RoughDielectric { .. })));
}

#[test]
fn chi2_visible_normals() {
    run_chi2_group(|c| matches!(c.sampler, Sampler::Vndf(_)));
}

/// The harness can fail: samplers paired with a wrong density are rejected at the suite's level.
#[test]
fn chi2_rejects_wrong_densities() {
    let level = chi2_level();
    let cfg = Chi2::default();
    let wo = dir(45.0, 30.0);
    let mut rng = Pcg32::new(77, 7);
    let mut check = |name: &str, sampler: Bxdf, pdf: &dyn Fn(Vec3) -> f64| {
        let out = cfg.run(|| sampler.sample_f(wo, rng.next_f32(), u2(&mut rng)).map(|s| s.wi), pdf);
        println!("{name}: χ² = {:.1} on {} dof, p = {:.3e}", out.statistic, out.dof, out.p_value);
        assert!(!out.passes(level, cfg.samples), "{name}: accepted {out:?}");
    };
    let ggx = conductor(Ggx, 0.25);
    check("pdf scaled by 1.1", ggx, &|w| 1.1 * f64::from(ggx.pdf(wo, w)));
    let beck = conductor(Beckmann, 0.25);
    check("GGX samples, Beckmann pdf", ggx, &|w| f64::from(beck.pdf(wo, w)));
    let beck_wider = conductor(Beckmann, 0.28);
    check("Beckmann α=0.25 samples, α=0.28 pdf", beck, &|w| f64::from(beck_wider.pdf(wo, w)));
    let glass = rough_glass(Ggx, 0.25, 1.5);
    let other_ior = rough_glass(Ggx, 0.25, 1.6);
    check("rough glass η=1.5 samples, η=1.6 pdf", glass, &|w| f64::from(other_ior.pdf(wo, w)));
    // Cosine-weighted samples against a uniform-hemisphere density.
    check("cosine samples, uniform pdf", Bxdf::Diffuse { r: Vec3::ONE }, &|w| {
        if w.z > 0.0 { 0.5 / std::f64::consts::PI } else { 0.0 }
    });
    // And the right density passes with the same seed stream.
    let out = cfg.run(|| ggx.sample_f(wo, rng.next_f32(), u2(&mut rng)).map(|s| s.wi), |w| f64::from(ggx.pdf(wo, w)));
    assert!(out.passes(level, cfg.samples), "{out:?}");
}

// ---------------------------------------------------------------- world space

#[test]
fn world_space_bsdf_transmits_through_a_tilted_surface() {
    let n = Vec3::new(0.3, 0.5, -0.8).normalize();
    let b = Bsdf::new(rough_glass(Ggx, 0.3, 1.5), n, n);
    let frame = Frame::from_normal(n);
    let mut rng = Pcg32::new(6, 6);
    let wo = frame.to_world(dir(30.0, 10.0));
    let (mut refl, mut trans) = (0, 0);
    for _ in 0..2000 {
        let Some(s) = b.sample_f(wo, rng.next_f32(), u2(&mut rng)) else {
            continue;
        };
        if s.wi.dot(n) < 0.0 {
            trans += 1
        } else {
            refl += 1
        }
        assert!(close(s.pdf, b.pdf(wo, s.wi), 2e-3) && close3(s.f, b.f(wo, s.wi), 2e-3));
        assert!((b.abs_cos(s.wi) - frame.to_local(s.wi).z.abs()).abs() < 1e-5);
    }
    assert!(trans > 1500 && refl > 20, "{trans} {refl}");
}
