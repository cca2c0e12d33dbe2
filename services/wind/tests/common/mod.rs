//! Estimators and their standard errors for the statistical tests.
//!
//! Every tolerance is Z standard errors of the estimator, computed from the *known* Dryden
//! autocorrelation, so it shrinks with N and with the number of correlation times covered.
//! Z = 5: a correct generator fails with probability ≈ 6e-7 per check whatever the seed, while
//! the tolerances stay at a few per cent (each test also asserts that they are tight enough to
//! catch the usual mistakes).
#![allow(dead_code)]

use std::f64::consts::PI;

use nalgebra::Complex;
use skyloop_types::WindParams;
use skyloop_wind::{Axis, Dryden, Scales};

pub const Z: f64 = 5.0;
pub const AXES: [Axis; 3] = [Axis::U, Axis::V, Axis::W];

/// Gust components along e_u, e_v, e_w.
pub struct Series {
    pub scales: Scales,
    pub dt: f64,
    pub x: [Vec<f64>; 3],
}

pub fn generate(params: &WindParams, dt: f64, altitude_m: f64, seed: u64, n: usize) -> Series {
    let mut wind = Dryden::new(params, dt, altitude_m, seed);
    let axes = *wind.axes();
    let mut x = [
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    ];
    let first = (params.on_at_s / dt).ceil() as usize;
    for _ in 0..first {
        wind.step();
    }
    for _ in 0..n {
        let g = axes.transpose() * wind.step().gust;
        for i in 0..3 {
            x[i].push(g[i]);
        }
    }
    Series {
        scales: wind.scales().clone(),
        dt,
        x,
    }
}

/// ρ(k·dt), the analytical autocorrelation at lag k ticks.
pub fn rho(s: &Scales, axis: Axis, dt: f64, k: i64) -> f64 {
    s.autocovariance(axis, k as f64 * dt) / s.sigma_mps[axis as usize].powi(2)
}

/// Lags beyond which ρ is below e^{-60}: the sums below are exact to rounding.
pub fn horizon(s: &Scales, axis: Axis, dt: f64) -> i64 {
    (60.0 * s.tau_s(axis) / dt).ceil() as i64 + 1
}

/// Σ_{k=−∞}^{∞} ρ_k^p.
pub fn sum_rho_pow(s: &Scales, axis: Axis, dt: f64, p: i32) -> f64 {
    let h = horizon(s, axis, dt);
    (-h..=h).map(|k| rho(s, axis, dt, k).powi(p)).sum()
}

/// Variance of the sample autocorrelation at lag k (Bartlett 1946):
/// N·var(r_k) ≈ Σ_v [ρ_v² + ρ_{v+k}ρ_{v−k} − 4ρ_kρ_vρ_{v−k} + 2ρ_v²ρ_k²].
pub fn bartlett_var(s: &Scales, axis: Axis, dt: f64, k: i64, n: usize) -> f64 {
    let r = |j: i64| rho(s, axis, dt, j);
    let h = horizon(s, axis, dt) + k;
    let rk = r(k);
    let sum: f64 = (-h..=h)
        .map(|v| {
            r(v).powi(2) + r(v + k) * r(v - k) - 4.0 * rk * r(v) * r(v - k)
                + 2.0 * r(v).powi(2) * rk * rk
        })
        .sum();
    sum / n as f64
}

/// r_k = ⟨x_i x_{i+k}⟩ / ⟨x_i²⟩ with the known zero mean.
pub fn sample_autocorrelation(x: &[f64], k: usize) -> f64 {
    let n = x.len();
    let c0 = x.iter().map(|a| a * a).sum::<f64>() / n as f64;
    let ck = x[..n - k]
        .iter()
        .zip(&x[k..])
        .map(|(a, b)| a * b)
        .sum::<f64>()
        / (n - k) as f64;
    ck / c0
}

/// In-place iterative radix-2 FFT, forward (e^{−i…}).
pub fn fft(a: &mut [Complex<f64>]) {
    let n = a.len();
    assert!(n.is_power_of_two());
    let mut j = 0;
    for i in 1..n {
        let mut bit = n >> 1;
        while j & bit != 0 {
            j ^= bit;
            bit >>= 1;
        }
        j |= bit;
        if i < j {
            a.swap(i, j);
        }
    }
    let mut len = 2;
    while len <= n {
        let w = Complex::from_polar(1.0, -2.0 * PI / len as f64);
        for start in (0..n).step_by(len) {
            let mut wk = Complex::new(1.0, 0.0);
            for k in 0..len / 2 {
                let (p, q) = (a[start + k], a[start + k + len / 2] * wk);
                a[start + k] = p + q;
                a[start + k + len / 2] = p - q;
                wk *= w;
            }
        }
        len <<= 1;
    }
}

/// Welch estimate of the one-sided PSD, (m/s)² per rad/s, at ω_j = 2πj/(M dt), j = 0..M/2:
/// non-overlapping Hann-windowed segments of length M, averaged.
///
/// For a sequence with autocovariance R_k, P(θ) = Σ R_k e^{−iθk} has R_0 = (1/2π)∫_{−π}^{π} P,
/// so the one-sided density in ω = θ/dt is Φ_d(ω) = (dt/π) P(ω dt); E|Σ w_n x_n e^{−iθn}|² ≈
/// P(θ) Σ w_n².
pub fn welch(x: &[f64], m: usize, dt: f64) -> Vec<f64> {
    let w: Vec<f64> = (0..m)
        .map(|n| 0.5 * (1.0 - (2.0 * PI * n as f64 / m as f64).cos()))
        .collect();
    let w2: f64 = w.iter().map(|v| v * v).sum();
    let segments = x.len() / m;
    let mut acc = vec![0.0; m / 2 + 1];
    let mut buf = vec![Complex::new(0.0, 0.0); m];
    for s in 0..segments {
        for (b, (xi, wi)) in buf.iter_mut().zip(x[s * m..(s + 1) * m].iter().zip(&w)) {
            *b = Complex::new(xi * wi, 0.0);
        }
        fft(&mut buf);
        for (a, b) in acc.iter_mut().zip(&buf) {
            *a += b.norm_sqr();
        }
    }
    acc.iter()
        .map(|a| a / segments as f64 / w2 * dt / PI)
        .collect()
}

/// Correlation of the periodograms of bins j and j+d of one Hann-windowed segment. The periodic
/// Hann window is the kernel [−¼, ½, −¼] over the rectangular bins, which are nearly independent
/// for a segment many correlation times long; so adjacent windowed bins have complex
/// correlation −(¼)/(⅜) = −⅔ and the periodograms (Gaussian data) |−⅔|² = 4/9; bins two apart
/// (1/16)/(3/8) = ⅙, hence 1/36.
pub fn hann_bin_correlation(d: usize) -> f64 {
    match d {
        0 => 1.0,
        1 => 4.0 / 9.0,
        2 => 1.0 / 36.0,
        _ => 0.0,
    }
}

/// Relative standard error of the mean of the Welch estimate over bins whose expectations are
/// `e`, from `segments` independent segments: each periodogram bin has relative variance 1
/// (χ²₂/2), and neighbours are correlated as above.
pub fn band_relative_se(e: &[f64], segments: usize) -> f64 {
    let mut var = 0.0;
    for (i, a) in e.iter().enumerate() {
        for (j, b) in e.iter().enumerate() {
            var += hann_bin_correlation(i.abs_diff(j)) * a * b;
        }
    }
    (var / segments as f64).sqrt() / e.iter().sum::<f64>()
}

/// The spectrum of the *sampled* process: Φ folded about the Nyquist frequency,
/// Φ_d(ω) = Σ_m Φ(|ω + m ω_s|). Beyond |m| = 100, Φ is C/ω² (C = lim ω²Φ) to a relative
/// (τ·100 ω_s)⁻², and
/// Σ_{m>M} C/(mω_s ± ω)² ≈ (C/ω_s)/((M + ½)ω_s ± ω).
pub fn aliased_psd(s: &Scales, axis: Axis, omega: f64, dt: f64) -> f64 {
    let ws = 2.0 * PI / dt;
    let m_max = 100;
    let sum: f64 = (-m_max..=m_max)
        .map(|m| s.psd(axis, (omega + m as f64 * ws).abs()))
        .sum();
    let big = 1e6 * ws;
    let c = s.psd(axis, big) * big * big;
    let edge = (m_max as f64 + 0.5) * ws;
    sum + c / ws * (1.0 / (edge + omega) + 1.0 / (edge - omega))
}
