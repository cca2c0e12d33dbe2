//! The second-order Butterworth low-pass filter INDI puts on its measured accelerations and on
//! the commands it compares them with (the same filter on both, so their delays cancel).

use nalgebra::Vector3;

/// A second-order Butterworth low-pass filter on each axis of a vector (bilinear transform
/// with the cut-off pre-warped), sampled at the rate of its caller.
#[derive(Debug, Clone)]
pub struct Butterworth2 {
    cutoff_hz: f64,
    /// (b0, b1, b2, a1, a2) for the sample period `dt`.
    coeffs: Option<(f64, [f64; 5])>,
    x: [Vector3<f64>; 2],
    y: [Vector3<f64>; 2],
}

impl Butterworth2 {
    /// Starts in steady state at `initial`.
    pub fn new(cutoff_hz: f64, initial: Vector3<f64>) -> Self {
        Self {
            cutoff_hz,
            coeffs: None,
            x: [initial; 2],
            y: [initial; 2],
        }
    }

    fn coefficients(&mut self, dt: f64) -> [f64; 5] {
        match self.coeffs {
            Some((at, c)) if at == dt => c,
            _ => {
                // Pre-warped: the −3 dB point stays at the cut-off even near Nyquist.
                let k = (std::f64::consts::PI * self.cutoff_hz * dt).tan();
                let (k2, r2) = (k * k, std::f64::consts::SQRT_2 * k);
                let norm = 1.0 / (1.0 + r2 + k2);
                let b0 = k2 * norm;
                let c = [
                    b0,
                    2.0 * b0,
                    b0,
                    2.0 * (k2 - 1.0) * norm,
                    (1.0 - r2 + k2) * norm,
                ];
                self.coeffs = Some((dt, c));
                c
            }
        }
    }

    /// Filters the next sample, `dt` after the previous one.
    pub fn step(&mut self, x: Vector3<f64>, dt: f64) -> Vector3<f64> {
        let [b0, b1, b2, a1, a2] = self.coefficients(dt);
        let y = x * b0 + self.x[0] * b1 + self.x[1] * b2 - self.y[0] * a1 - self.y[1] * a2;
        self.x = [x, self.x[0]];
        self.y = [y, self.y[0]];
        y
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Unit DC gain, −3 dB at the cut-off, and the −40 dB/decade roll-off of a second order.
    #[test]
    fn gain_is_one_at_dc_half_power_at_the_cutoff_and_falls_40_db_a_decade() {
        let (fc, dt) = (40.0, 1e-3);
        let gain = |f: f64| {
            let mut filter = Butterworth2::new(fc, Vector3::zeros());
            let mut peak: f64 = 0.0;
            for k in 0..20_000 {
                let t = k as f64 * dt;
                let y = filter.step(Vector3::x() * (std::f64::consts::TAU * f * t).sin(), dt);
                if k > 10_000 {
                    peak = peak.max(y.x.abs());
                }
            }
            peak
        };
        let mut dc = Butterworth2::new(fc, Vector3::zeros());
        let y = (0..2000).fold(Vector3::zeros(), |_, _| dc.step(Vector3::repeat(2.5), dt));
        assert!((y - Vector3::repeat(2.5)).norm() < 1e-9);
        assert!(
            (gain(fc) - std::f64::consts::FRAC_1_SQRT_2).abs() < 0.01,
            "{}",
            gain(fc)
        );
        // At 4 fc the analogue filter gives 1/√(1 + 4⁴) = 0.0624; the bilinear map a little less.
        let g4 = gain(4.0 * fc);
        assert!(g4 < 0.0624 && g4 > 0.04, "{g4}");
    }
}
