//! The three checks of docs/paper-notes.md on long generated series: variance, autocorrelation, PSD;
//! plus the zero mean and the stationary start. Tolerances: see `common`.
//!
//! The main series uses the default wind (2 m/s along +x, W20 = 15 kt, 10 ft floor) sampled at
//! dt = 0.15 s. A sampled Dryden process depends on dt only through T/τ, and this dt gives
//! τ_w/T ≈ 10, τ_u/T ≈ 77: many correlation times in few samples. The kilohertz test repeats the
//! variance and lag-τ checks at the scenario's rate with other scales, so a noise scaling that is
//! right at one dt only (the usual mistake) cannot pass both.

mod common;

use std::sync::OnceLock;

use common::*;
use skyloop_types::WindParams;
use skyloop_wind::{Axis, Dryden, Scales};

const DT: f64 = 0.15;
const ALTITUDE_M: f64 = 2.0;
const N: usize = 1 << 22;
const SEED: u64 = 0x5eed_d1de;

fn params() -> WindParams {
    WindParams {
        on_at_s: 0.0,
        ..WindParams::default()
    }
}

fn series() -> &'static Series {
    static S: OnceLock<Series> = OnceLock::new();
    S.get_or_init(|| generate(&params(), DT, ALTITUDE_M, SEED, N))
}

/// var(ŝ²) = (2σ⁴/N²) Σ_{i,j} ρ²_{i−j} ≤ (2σ⁴/N) Σ_k ρ_k² for ŝ² = ⟨x²⟩ (known zero mean).
fn variance_check(s: &Series, axis: Axis, max_rel_tol: f64) {
    let x = &s.x[axis as usize];
    let n = x.len();
    let sigma2 = s.scales.sigma_mps[axis as usize].powi(2);
    let est = x.iter().map(|v| v * v).sum::<f64>() / n as f64;
    let se = sigma2 * (2.0 * sum_rho_pow(&s.scales, axis, s.dt, 2) / n as f64).sqrt();
    println!(
        "{axis:?}: σ² = {sigma2:.5}, estimate {est:.5}, z = {:+.2}, tol ±{:.2} %",
        (est - sigma2) / se,
        100.0 * Z * se / sigma2
    );
    assert!(
        (est - sigma2).abs() <= Z * se,
        "{axis:?}: variance {est} vs σ² {sigma2} (se {se})"
    );
    assert!(
        Z * se <= max_rel_tol * sigma2,
        "{axis:?}: tolerance too loose to mean anything"
    );
}

#[test]
fn variance_matches_sigma_squared() {
    let s = series();
    for axis in AXES {
        variance_check(s, axis, 0.04);
    }
}

/// var(x̄) ≈ (σ²/N) Σ_k ρ_k.
#[test]
fn gust_mean_is_zero() {
    let s = series();
    for axis in AXES {
        let x = &s.x[axis as usize];
        let mean = x.iter().sum::<f64>() / x.len() as f64;
        let sigma = s.scales.sigma_mps[axis as usize];
        let se = sigma * (sum_rho_pow(&s.scales, axis, s.dt, 1) / x.len() as f64).sqrt();
        println!("{axis:?}: mean {mean:+.5} m/s, z = {:+.2}", mean / se);
        assert!(mean.abs() <= Z * se, "{axis:?}: mean {mean} (se {se})");
    }
}

/// Lag k ticks, ξ = V·k·dt; tolerance Z·sqrt(Bartlett variance) at each lag.
#[test]
fn autocorrelation_matches_dryden() {
    let s = series();
    let exp_form = |x: f64| (-x).exp();
    let second_form = |x: f64| (1.0 - x / 2.0) * (-x).exp();
    for axis in AXES {
        let tau = s.scales.tau_s(axis);
        let x = &s.x[axis as usize];
        let (mut rejects_other_form, mut rejects_longer_l) = (false, false);
        for xi_over_l in [0.1, 0.25, 0.5, 1.0, 2.0, 3.0] {
            let k = ((xi_over_l * tau / s.dt).round() as i64).max(1);
            let got = sample_autocorrelation(x, k as usize);
            let want = rho(&s.scales, axis, s.dt, k);
            let tol = Z * bartlett_var(&s.scales, axis, s.dt, k, x.len()).sqrt();
            println!(
                "{axis:?} ξ/L = {:.3}: r = {got:.4}, ρ = {want:.4}, tol ±{tol:.4}",
                k as f64 * s.dt / tau
            );
            assert!(
                (got - want).abs() <= tol,
                "{axis:?} lag {k}: r = {got}, ρ = {want}, tol {tol}"
            );

            // Would the test notice the wrong spectral form, or a 10 % error in L?
            let r = k as f64 * s.dt / tau;
            let other = if axis == Axis::U {
                second_form(r)
            } else {
                exp_form(r)
            };
            rejects_other_form |= (got - other).abs() > tol;
            let mut longer = s.scales.clone();
            longer.length_m[axis as usize] *= 1.1;
            rejects_longer_l |= (got - rho(&longer, axis, s.dt, k)).abs() > tol;
        }
        assert!(
            rejects_other_form && rejects_longer_l,
            "{axis:?}: the check cannot tell a wrong model"
        );
    }
}

/// Welch: 128 Hann segments of 2^15 samples (4915 s ≈ 430 τ_u, so the bins resolve the corner
/// 1/τ_u with ~14 bins per 1/τ_u and window bias is negligible). Compared in octave bands from
/// 0.1/τ to a quarter of the sampling rate (half of Nyquist) against the aliased Φ, the spectrum
/// of the sampled process.
#[test]
fn psd_matches_dryden_across_the_band() {
    let s = series();
    let m = 1 << 15;
    let segments = N / m;
    let nyquist = std::f64::consts::PI / s.dt;
    let bin = 2.0 * std::f64::consts::PI / (m as f64 * s.dt);
    for axis in AXES {
        let est = welch(&s.x[axis as usize], m, s.dt);
        let tau = s.scales.tau_s(axis);
        let (mut bands, mut rejects_unaliased, mut rejects_longer_l) = (0, false, false);
        let mut centre = 0.1 / tau;
        while centre * std::f64::consts::SQRT_2 <= nyquist / 2.0 {
            let (lo, hi) = (
                centre / std::f64::consts::SQRT_2,
                centre * std::f64::consts::SQRT_2,
            );
            let bins: Vec<usize> = (1..=m / 2)
                .filter(|&j| (lo..hi).contains(&(j as f64 * bin)))
                .collect();
            let expect: Vec<f64> = bins
                .iter()
                .map(|&j| aliased_psd(&s.scales, axis, j as f64 * bin, s.dt))
                .collect();
            let got = bins.iter().map(|&j| est[j]).sum::<f64>() / bins.len() as f64;
            let want = expect.iter().sum::<f64>() / bins.len() as f64;
            let rel_tol = Z * band_relative_se(&expect, segments);
            println!(
                "{axis:?} ωτ = {:7.2}: {} bins, Φ̂/Φ = {:.4}, tol ±{:.2} %",
                centre * tau,
                bins.len(),
                got / want,
                100.0 * rel_tol
            );
            assert!(bins.len() >= 3, "band too narrow for the segment length");
            assert!(
                (got / want - 1.0).abs() <= rel_tol,
                "{axis:?} at ω = {centre}: Φ̂ = {got}, Φ = {want}, tol {rel_tol}"
            );
            assert!(rel_tol < 0.3);

            let unaliased = bins
                .iter()
                .map(|&j| s.scales.psd(axis, j as f64 * bin))
                .sum::<f64>()
                / bins.len() as f64;
            rejects_unaliased |= (got / unaliased - 1.0).abs() > rel_tol;
            let mut longer = s.scales.clone();
            longer.length_m[axis as usize] *= 1.1;
            let l = bins
                .iter()
                .map(|&j| aliased_psd(&longer, axis, j as f64 * bin, s.dt))
                .sum::<f64>()
                / bins.len() as f64;
            rejects_longer_l |= (got / l - 1.0).abs() > rel_tol;
            bands += 1;
            centre *= 2.0;
        }
        assert!(bands >= 6, "{axis:?}: only {bands} bands");
        assert!(
            rejects_unaliased && rejects_longer_l,
            "{axis:?}: the check cannot tell a wrong spectrum"
        );
    }
}

/// The scenario's 1 kHz with a strong oblique wind (20 m/s) and moderate turbulence: other T/τ
/// (τ_u/T ≈ 1150, so the u tolerance is ±12 %: still far below any dt-scaling error), other σ.
#[test]
fn kilohertz_variance_and_correlation() {
    let p = WindParams {
        on_at_s: 0.0,
        mean_mps: [12.0, -16.0, 0.0],
        w20_kt: 30.0,
        ..WindParams::default()
    };
    let s = generate(&p, 0.001, ALTITUDE_M, 7, N);
    for axis in AXES {
        variance_check(&s, axis, 0.15);
        let k = (s.scales.tau_s(axis) / s.dt).round() as i64;
        let got = sample_autocorrelation(&s.x[axis as usize], k as usize);
        let want = rho(&s.scales, axis, s.dt, k);
        let tol = Z * bartlett_var(&s.scales, axis, s.dt, k, N).sqrt();
        println!("{axis:?} at lag τ: r = {got:.4}, ρ = {want:.4}, tol ±{tol:.4}");
        assert!((got - want).abs() <= tol);
    }
}

/// The state starts from its stationary distribution: across independent seeds, the gust at
/// switch-on already has variance σ², and its covariance with the gust `lag` ticks later is
/// R(lag·dt) (which needs the whole state, not only the output, to be stationary).
/// For M independent zero-mean Gaussian pairs: var(⟨y²⟩) = 2σ⁴/M, var(⟨y₀y_k⟩) = σ⁴(1 + ρ²)/M.
#[test]
fn no_start_transient() {
    let p = WindParams {
        on_at_s: 15.0,
        ..WindParams::default()
    };
    let dt = 0.001;
    let on = 15_000;
    let lag = 500; // 0.5 s, a third of τ_w
    let m = 20_000;
    let mut sum0 = [0.0; 3];
    let mut sum01 = [0.0; 3];
    let mut scales: Option<Scales> = None;
    for seed in 0..m {
        let mut w = Dryden::new(&p, dt, ALTITUDE_M, seed);
        for _ in 0..on {
            w.step();
        }
        let axes = w.axes().transpose();
        let y0 = axes * w.step().gust;
        for _ in 1..lag {
            w.step();
        }
        let yk = axes * w.step().gust;
        for i in 0..3 {
            sum0[i] += y0[i] * y0[i];
            sum01[i] += y0[i] * yk[i];
        }
        scales.get_or_insert_with(|| w.scales().clone());
    }
    let s = scales.unwrap();
    for axis in AXES {
        let i = axis as usize;
        let sigma2 = s.sigma_mps[i].powi(2);
        let var0 = sum0[i] / m as f64;
        let se0 = sigma2 * (2.0 / m as f64).sqrt();
        let r = s.autocovariance(axis, lag as f64 * dt);
        let cov = sum01[i] / m as f64;
        let se1 = sigma2 * ((1.0 + (r / sigma2).powi(2)) / m as f64).sqrt();
        println!(
            "{axis:?}: var at switch-on {var0:.4} vs {sigma2:.4} (z {:+.2}); cov {cov:.4} vs {r:.4} (z {:+.2})",
            (var0 - sigma2) / se0,
            (cov - r) / se1
        );
        assert!((var0 - sigma2).abs() <= Z * se0);
        assert!((cov - r).abs() <= Z * se1);
    }
}
