//! MIL-F-8785C low-altitude intensities and scale lengths, and the analytical statistics they imply.

use std::f64::consts::PI;

use nalgebra::{Matrix3, Vector3};
use skyloop_types::WindParams;

/// The military formulas are in feet and knots; everything leaves here in SI.
const M_PER_FT: f64 = 0.3048;
const MPS_PER_KT: f64 = 1852.0 / 3600.0;
/// The low-altitude model holds below 1000 ft, where it meets the medium-altitude one
/// (L = 1000 ft, σ_u = σ_v = σ_w); a multirotor never needs the latter.
const LOW_ALTITUDE_CEILING_FT: f64 = 1000.0;

/// Turbulence component: u along the horizontal mean wind, v lateral horizontal, w vertical.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    U = 0,
    V = 1,
    W = 2,
}

/// Everything the Dryden spectra depend on, in SI.
#[derive(Debug, Clone, PartialEq)]
pub struct Scales {
    /// Altitude the formulas were evaluated at, ft, after the floor and the 1000 ft ceiling.
    pub altitude_ft: f64,
    /// RMS gust σ_u, σ_v, σ_w, m/s.
    pub sigma_mps: [f64; 3],
    /// Scale lengths L_u, L_v, L_w, m.
    pub length_m: [f64; 3],
    /// V of the frozen-turbulence hypothesis: mean wind speed, at least the floor, m/s.
    pub airspeed_mps: f64,
    /// World-frame columns e_u, e_v, e_w (right-handed, e_w = +z).
    pub axes: Matrix3<f64>,
}

impl Scales {
    pub fn low_altitude(params: &WindParams, altitude_m: f64) -> Self {
        // `max` before `min` so that a NaN altitude takes the floor and a floor above the
        // ceiling cannot panic as `clamp` would.
        let h = (altitude_m / M_PER_FT)
            .max(params.altitude_floor_ft)
            .min(LOW_ALTITUDE_CEILING_FT);
        let s = 0.177 + 0.000823 * h;
        let sigma_w = 0.1 * params.w20_kt * MPS_PER_KT;
        let sigma_uv = sigma_w / s.powf(0.4);
        let l_uv = h / s.powf(1.2) * M_PER_FT;
        let l_w = h * M_PER_FT;

        let mean = Vector3::from(params.mean_mps);
        let horizontal = Vector3::new(mean.x, mean.y, 0.0);
        // Below a micrometre per second the mean has no meaningful heading.
        let e_u = if horizontal.norm() > 1e-6 {
            horizontal.normalize()
        } else {
            Vector3::x()
        };
        let e_w = Vector3::z();
        let e_v = e_w.cross(&e_u);

        Self {
            altitude_ft: h,
            sigma_mps: [sigma_uv, sigma_uv, sigma_w],
            length_m: [l_uv, l_uv, l_w],
            airspeed_mps: mean.norm().max(params.airspeed_floor_mps),
            axes: Matrix3::from_columns(&[e_u, e_v, e_w]),
        }
    }

    /// Correlation time τ = L/V, s.
    pub fn tau_s(&self, axis: Axis) -> f64 {
        self.length_m[axis as usize] / self.airspeed_mps
    }

    /// One-sided power spectral density Φ(ω), (m/s)² per rad/s, with ∫₀^∞ Φ dω = σ².
    pub fn psd(&self, axis: Axis, omega: f64) -> f64 {
        let i = axis as usize;
        let (sigma, l, v) = (self.sigma_mps[i], self.length_m[i], self.airspeed_mps);
        let x2 = (l * omega / v).powi(2);
        match axis {
            Axis::U => sigma * sigma * 2.0 * l / (PI * v) / (1.0 + x2),
            Axis::V | Axis::W => {
                sigma * sigma * l / (PI * v) * (1.0 + 3.0 * x2) / (1.0 + x2).powi(2)
            }
        }
    }

    /// Autocovariance R(lag), (m/s)², with ξ = V·lag the distance the frozen field moved.
    pub fn autocovariance(&self, axis: Axis, lag_s: f64) -> f64 {
        let i = axis as usize;
        let r = (self.airspeed_mps * lag_s).abs() / self.length_m[i];
        let s2 = self.sigma_mps[i].powi(2);
        match axis {
            Axis::U => s2 * (-r).exp(),
            Axis::V | Axis::W => s2 * (1.0 - r / 2.0) * (-r).exp(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    // Expected values computed independently (Python, from the formulas of docs/paper-notes.md).
    #[test]
    fn low_altitude_formulas_and_units() {
        let p = WindParams::default(); // W20 = 15 kt
        let at_floor = Scales::low_altitude(&p, 0.0);
        assert_eq!(at_floor.altitude_ft, 10.0);
        // σ_w = 0.1 · 15 kt = 1.5 kt.
        assert!(rel(at_floor.sigma_mps[2], 0.7716666666666667) < 1e-12);
        assert!(rel(at_floor.sigma_mps[0], 1.5147648191233822) < 1e-12);
        assert_eq!(at_floor.sigma_mps[0], at_floor.sigma_mps[1]);
        assert!(rel(at_floor.length_m[2], 3.048) < 1e-12);
        assert!(rel(at_floor.length_m[0], 23.05480061160221) < 1e-12);

        let at_100ft = Scales::low_altitude(&p, 30.48);
        assert!(rel(at_100ft.sigma_mps[0], 1.3240632568427542) < 1e-12);
        assert!(rel(at_100ft.length_m[0], 153.9756132790826) < 1e-12);
        assert!(rel(at_100ft.length_m[2], 30.48) < 1e-12);

        // At the ceiling the low-altitude model meets the medium-altitude one; above, it stays there.
        for h_m in [304.8, 2000.0] {
            let s = Scales::low_altitude(&p, h_m);
            assert_eq!(s.altitude_ft, 1000.0);
            assert!(rel(s.sigma_mps[0], s.sigma_mps[2]) < 1e-12);
            assert!(rel(s.length_m[0], 304.8) < 1e-12 && rel(s.length_m[2], 304.8) < 1e-12);
        }
    }

    #[test]
    fn airspeed_is_mean_speed_with_floor() {
        let mut p = WindParams {
            mean_mps: [3.0, 4.0, 12.0],
            ..WindParams::default()
        };
        assert_eq!(Scales::low_altitude(&p, 2.0).airspeed_mps, 13.0);
        p.mean_mps = [0.0, 0.3, 0.0];
        assert_eq!(
            Scales::low_altitude(&p, 2.0).airspeed_mps,
            p.airspeed_floor_mps
        );
    }

    #[test]
    fn axes_follow_the_horizontal_mean_wind() {
        let mut p = WindParams {
            mean_mps: [3.0, 4.0, 5.0],
            ..WindParams::default()
        };
        let a = Scales::low_altitude(&p, 2.0).axes;
        assert!((a.column(0) - Vector3::new(0.6, 0.8, 0.0)).norm() < 1e-15);
        assert!((a.column(1) - Vector3::new(-0.8, 0.6, 0.0)).norm() < 1e-15);
        assert_eq!(a.column(2), Vector3::z());
        assert!((a.determinant() - 1.0).abs() < 1e-15);
        p.mean_mps = [0.0, 0.0, 1.0];
        assert_eq!(Scales::low_altitude(&p, 2.0).axes, Matrix3::identity());
    }

    /// The spectrum and the autocovariance are a Fourier pair: R(0) = ∫Φ and
    /// R(t) = ∫₀^∞ Φ(ω) cos(ωt) dω (one-sided Φ). Checked by quadrature on ω = tan(θ)/τ.
    #[test]
    fn spectrum_and_autocovariance_are_a_fourier_pair() {
        let s = Scales::low_altitude(&WindParams::default(), 2.0);
        for axis in [Axis::U, Axis::V, Axis::W] {
            let tau = s.tau_s(axis);
            for lag in [0.0, 0.3 * tau, tau, 2.5 * tau] {
                let n = 400_000;
                let h = (PI / 2.0) / n as f64;
                // Midpoint rule; the integrand is smooth and vanishes at θ = π/2 for lag = 0,
                // and oscillates there otherwise, which the fine grid resolves.
                let integral: f64 = (0..n)
                    .map(|i| {
                        let th = (i as f64 + 0.5) * h;
                        let w = th.tan() / tau;
                        s.psd(axis, w) * (w * lag).cos() / (tau * th.cos().powi(2))
                    })
                    .sum::<f64>()
                    * h;
                let expect = s.autocovariance(axis, lag);
                assert!(
                    (integral - expect).abs() < 2e-4 * s.sigma_mps[axis as usize].powi(2),
                    "{axis:?} lag {lag}: {integral} vs {expect}"
                );
            }
        }
    }
}
