//! Dryden shaping filters for unit σ, discretised exactly.
//!
//! Each filter is `ẋ = A x + B n`, `y = C x`, with `n` white noise of intensity π
//! (E[n(t) n(s)] = π δ(t − s)): that is the normalisation of the MIL-F-8785C transfer functions,
//! under which the output variance is σ². Sampling the continuous process at the ticks, not
//! integrating it, gives `x⁺ = Φ x + q` with `Φ = e^{AT}` and `q ~ N(0, Q_d)`,
//! `Q_d = ∫₀ᵀ e^{As} π B Bᵀ e^{Aᵀs} ds`, so the samples carry the continuous autocorrelation
//! exactly, whatever T is.

use std::f64::consts::PI;

use nalgebra::{Cholesky, DMatrix, SMatrix, SVector};
use rand::Rng;
use rand_distr::StandardNormal;

/// White-noise intensity of the MIL-F-8785C normalisation.
pub(crate) const INTENSITY: f64 = PI;

#[derive(Debug, Clone)]
pub(crate) struct Shaping<const N: usize> {
    pub(crate) phi: SMatrix<f64, N, N>,
    /// A square root of Q_d (lower Cholesky factor when Q_d is positive definite).
    pub(crate) noise: SMatrix<f64, N, N>,
    /// A square root of the stationary covariance P∞, for the start.
    pub(crate) stationary: SMatrix<f64, N, N>,
    pub(crate) c: SVector<f64, N>,
    // Kept for the tests against the closed forms.
    #[cfg_attr(not(test), allow(dead_code))]
    pub(crate) qd: SMatrix<f64, N, N>,
    #[cfg_attr(not(test), allow(dead_code))]
    pub(crate) p_inf: SMatrix<f64, N, N>,
    x: SVector<f64, N>,
}

/// `H_u/σ = sqrt(2τ/π) / (1 + τs)`, realised as ẋ = −x/τ + n, y = sqrt(2τ/π)/τ · x.
pub(crate) fn first_order(tau: f64, dt: f64) -> Shaping<1> {
    let a = SMatrix::<f64, 1, 1>::new(-1.0 / tau);
    let b = SVector::<f64, 1>::new(1.0);
    let c = SVector::<f64, 1>::new((2.0 * tau / PI).sqrt() / tau);
    Shaping::new(a, b, c, dt)
}

/// `H_v/σ = sqrt(τ/π) (1 + √3 τ s) / (1 + τ s)²`.
///
/// The realisation takes x₁ = τ·(companion-form position), which makes P∞ = (πτ/4)·I: the two
/// states are equally scaled, whatever τ is, so Q_d stays well conditioned for T ≪ τ.
/// (sI − A)⁻¹B = [1/τ, s]ᵀ / (s + 1/τ)², hence C = sqrt(τ/π)/τ · [1, √3].
pub(crate) fn second_order(tau: f64, dt: f64) -> Shaping<2> {
    let a = SMatrix::<f64, 2, 2>::new(0.0, 1.0, -1.0, -2.0) / tau;
    let b = SVector::<f64, 2>::new(0.0, 1.0);
    let c = SVector::<f64, 2>::new(1.0, 3f64.sqrt()) * ((tau / PI).sqrt() / tau);
    Shaping::new(a, b, c, dt)
}

impl<const N: usize> Shaping<N> {
    pub(crate) fn new(
        a: SMatrix<f64, N, N>,
        b: SVector<f64, N>,
        c: SVector<f64, N>,
        dt: f64,
    ) -> Self {
        let (phi, qd) = van_loan(&a, &(b * b.transpose() * INTENSITY), dt);
        let p_inf = discrete_stationary(&phi, &qd);
        Self {
            phi,
            noise: sqrt_psd(&qd),
            stationary: sqrt_psd(&p_inf),
            c,
            qd,
            p_inf,
            x: SVector::zeros(),
        }
    }

    /// Draws the state from P∞ and returns its output.
    pub(crate) fn start(&mut self, rng: &mut impl Rng) -> f64 {
        self.x = self.stationary * normal(rng);
        self.c.dot(&self.x)
    }

    pub(crate) fn advance(&mut self, rng: &mut impl Rng) -> f64 {
        self.x = self.phi * self.x + self.noise * normal::<N>(rng);
        self.c.dot(&self.x)
    }
}

fn normal<const N: usize>(rng: &mut impl Rng) -> SVector<f64, N> {
    SVector::from_fn(|_, _| rng.sample(StandardNormal))
}

/// Van Loan (1978): with M = [[−A, Q_c], [0, Aᵀ]]·h, e^M = [[·, F₁₂], [0, F₂₂]],
/// Φ_h = F₂₂ᵀ and Q_h = F₂₂ᵀ F₁₂. The block e^{−Ah} grows like e^{h/τ} and overflows for
/// h ≫ τ, so h is T/2^k with ‖A‖h ≤ 1 and the pair is doubled back up to T:
/// Q_{2h} = Q_h + Φ_h Q_h Φ_hᵀ, Φ_{2h} = Φ_h² (sums of covariances, no cancellation).
pub(crate) fn van_loan<const N: usize>(
    a: &SMatrix<f64, N, N>,
    qc: &SMatrix<f64, N, N>,
    dt: f64,
) -> (SMatrix<f64, N, N>, SMatrix<f64, N, N>) {
    let k = (a.norm() * dt).log2().ceil().max(0.0) as i32;
    let h = dt / 2f64.powi(k);
    let mut m = DMatrix::<f64>::zeros(2 * N, 2 * N);
    m.view_mut((0, 0), (N, N)).copy_from(&(-a * h));
    m.view_mut((0, N), (N, N)).copy_from(&(qc * h));
    m.view_mut((N, N), (N, N)).copy_from(&(a.transpose() * h));
    let e = m.exp();
    let f12 = SMatrix::<f64, N, N>::from_fn(|i, j| e[(i, N + j)]);
    let mut phi = SMatrix::<f64, N, N>::from_fn(|i, j| e[(N + j, N + i)]);
    let mut qd = phi * f12;
    for _ in 0..k {
        qd += phi * qd * phi.transpose();
        phi *= phi;
    }
    (phi, (qd + qd.transpose()) / 2.0)
}

/// Stationary covariance of x⁺ = Φx + q, P = Σₖ Φᵏ Q_d Φᵏᵀ, by doubling (Smith's method).
/// Being the fixed point of the discrete recursion itself, starting from it leaves no
/// transient even to rounding; its agreement with the continuous P∞ is tested.
pub(crate) fn discrete_stationary<const N: usize>(
    phi: &SMatrix<f64, N, N>,
    qd: &SMatrix<f64, N, N>,
) -> SMatrix<f64, N, N> {
    let (mut f, mut p) = (*phi, *qd);
    // ‖Φ^{2^k}‖ ≤ 1e-10 leaves a remainder below 1e-20 · ‖P‖; 80 doublings cover T/τ ≥ 1e-20.
    for _ in 0..80 {
        if f.norm() < 1e-10 {
            break;
        }
        p += f * p * f.transpose();
        f *= f;
    }
    (p + p.transpose()) / 2.0
}

/// Cholesky factor, or an eigen square root should rounding leave `m` only semidefinite.
/// A precaution: the tests find Cholesky succeeding for T/τ from 5e-9 to 2000.
fn sqrt_psd<const N: usize>(m: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    match Cholesky::new(*m) {
        Some(c) => c.l(),
        None => {
            let e = DMatrix::from_fn(N, N, |i, j| m[(i, j)]).symmetric_eigen();
            let s =
                &e.eigenvectors * DMatrix::from_diagonal(&e.eigenvalues.map(|l| l.max(0.0).sqrt()));
            SMatrix::from_fn(|i, j| s[(i, j)])
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Complex, Matrix2};

    const DTS: [f64; 8] = [1e-5, 1e-4, 1e-3, 1e-2, 0.1, 1.0, 10.0, 100.0];
    const TAUS: [f64; 5] = [0.05, 1.524, 11.5, 100.0, 2000.0];

    fn rel_norm<const N: usize>(a: &SMatrix<f64, N, N>, b: &SMatrix<f64, N, N>) -> f64 {
        (a - b).norm() / b.norm()
    }

    /// docs/paper-notes.md: `x⁺ = a x + σ sqrt(1 − a²) η`, a = e^{−T/τ}; here in state units, P∞ = πτ/2.
    #[test]
    fn first_order_matches_closed_form() {
        for tau in TAUS {
            for dt in DTS {
                let f = first_order(tau, dt);
                let a = (-dt / tau).exp();
                let p = PI * tau / 2.0;
                assert!(
                    (f.phi[0] - a).abs() <= 1e-13 * a.max(1e-300),
                    "Φ τ={tau} T={dt}"
                );
                let qd = p * -(-2.0 * dt / tau).exp_m1(); // p(1 − a²) without cancellation
                assert!(
                    (f.qd[0] - qd).abs() <= 1e-9 * qd,
                    "Q_d τ={tau} T={dt}: {} vs {qd}",
                    f.qd[0]
                );
                // Φ = 1 − r holds r only to ε/r, and P∞ = Q_d/(1 − Φ²) inherits that.
                let tol = 1e-10 + 4.0 * f64::EPSILON * tau / dt;
                assert!(
                    (f.p_inf[0] - p).abs() <= tol * p,
                    "P∞ τ={tau} T={dt}: {} vs {p}",
                    f.p_inf[0]
                );
                // Unit output variance: the π normalisation.
                assert!((f.c[0].powi(2) * f.p_inf[0] - 1.0).abs() < tol);
            }
        }
    }

    /// Critically damped: (A + I/τ)² = 0, so Φ = e^{−r}(I + r N) with r = T/τ, N = [[1,1],[−1,−1]].
    /// The continuous Lyapunov equation A P + P Aᵀ + π B Bᵀ = 0 has P∞ = (πτ/4) I, and exact
    /// discretisation of a stationary process needs Q_d = P∞ − Φ P∞ Φᵀ.
    #[test]
    fn second_order_matches_closed_form() {
        for tau in TAUS {
            for dt in DTS {
                let f = second_order(tau, dt);
                let r = dt / tau;
                let phi =
                    (Matrix2::identity() + Matrix2::new(1.0, 1.0, -1.0, -1.0) * r) * (-r).exp();
                let p = Matrix2::identity() * (PI * tau / 4.0);
                let a = Matrix2::new(0.0, 1.0, -1.0, -2.0) / tau;
                let lyap = a * p + p * a.transpose() + Matrix2::new(0.0, 0.0, 0.0, PI);
                assert!(lyap.norm() < 1e-14 * p.norm() / tau, "Lyapunov");
                // Doubling from the sub-step compounds rounding by about the number of sub-steps.
                if phi.norm() > 1e-250 {
                    assert!(
                        rel_norm(&f.phi, &phi) < 1e-12 * (1.0 + r),
                        "Φ τ={tau} T={dt}: {} vs {phi}",
                        f.phi
                    );
                }
                assert!(
                    rel_norm(&f.p_inf, &p) < 1e-10 + 4.0 * f64::EPSILON / r,
                    "P∞ τ={tau} T={dt}: {} vs {p}",
                    f.p_inf
                );
                // Closed-form Q_d cancels for r ≪ 1; compare where it does not.
                if r > 1e-3 {
                    let qd = p - phi * p * phi.transpose();
                    assert!(
                        rel_norm(&f.qd, &qd) < 1e-9,
                        "Q_d τ={tau} T={dt}: {} vs {qd}",
                        f.qd
                    );
                }
                // For r ≪ 1 the leading terms are Q₂₂ ≈ πT, Q₁₂ ≈ πT²/(2τ), Q₁₁ ≈ πT³/(3τ²): the
                // smallest entry must still be accurate or the Cholesky factor is wrong.
                if r < 1e-3 {
                    let lead = Matrix2::new(r * r / 3.0, r / 2.0, r / 2.0, 1.0) * (PI * dt);
                    for (got, want) in f.qd.iter().zip(lead.iter()) {
                        assert!(
                            (got - want).abs() < 4.0 * r * want.abs(),
                            "Q_d entry τ={tau} T={dt}: {} vs {lead}",
                            f.qd
                        );
                    }
                }
                assert!(
                    (f.c.dot(&(f.p_inf * f.c)) - 1.0).abs() < 1e-10 + 4.0 * f64::EPSILON / r,
                    "unit variance"
                );
                assert!(((f.noise * f.noise.transpose()) - f.qd).norm() <= 1e-12 * f.qd.norm());
                assert_eq!(
                    f.noise[(0, 1)],
                    0.0,
                    "Cholesky, not the eigen fallback, τ={tau} T={dt}"
                );
            }
        }
    }

    /// The realisations are the transfer functions of docs/paper-notes.md (divided by σ).
    #[test]
    fn realisations_are_the_dryden_transfer_functions() {
        let tau = 2.7;
        let u = first_order(tau, 0.01);
        let v = second_order(tau, 0.01);
        let a_u = -1.0 / tau;
        let a_v = Matrix2::new(0.0, 1.0, -1.0, -2.0) / tau;
        for w in [0.0, 0.01, 0.3, 1.0, 7.0, 100.0] {
            let s = Complex::new(0.0, w);
            let h_u = Complex::from((2.0 * tau / PI).sqrt()) / (Complex::from(1.0) + s * tau);
            let got_u = Complex::from(u.c[0]) / (s - a_u);
            assert!((got_u - h_u).norm() < 1e-12 * h_u.norm());

            let one = Complex::from(1.0);
            let h_v = Complex::from((tau / PI).sqrt()) * (one + s * (3f64.sqrt() * tau))
                / (one + s * tau).powi(2);
            let si_a = Matrix2::from_diagonal_element(s) - a_v.map(Complex::from);
            let x = si_a.try_inverse().unwrap() * nalgebra::Vector2::new(Complex::from(0.0), one);
            let got_v = x[0] * v.c[0] + x[1] * v.c[1];
            assert!(
                (got_v - h_v).norm() < 1e-12 * h_v.norm(),
                "ω={w}: {got_v} vs {h_v}"
            );
        }
    }

    /// The π normalisation, checked against the spectrum rather than the state space:
    /// variance = (π/2π) ∫_{−∞}^{∞} |H(jω)|² dω = ∫₀^∞ |H|² dω must be 1 for unit σ.
    /// Analytically ∫₀^∞ (1 + 3u²)/(1 + u²)² du = π/4 + 3π/4 = π, times (τ/π)/τ.
    #[test]
    fn intensity_pi_gives_unit_variance() {
        let tau = 3.0;
        let n = 200_000;
        let h = (PI / 2.0) / n as f64;
        let (mut iu, mut iv) = (0.0, 0.0);
        for i in 0..n {
            let th = (i as f64 + 0.5) * h;
            let u = th.tan(); // u = τω
            let dw = h / (tau * th.cos().powi(2));
            iu += 2.0 * tau / PI / (1.0 + u * u) * dw;
            iv += tau / PI * (1.0 + 3.0 * u * u) / (1.0 + u * u).powi(2) * dw;
        }
        assert!(
            (iu - 1.0).abs() < 1e-9 && (iv - 1.0).abs() < 1e-9,
            "{iu} {iv}"
        );
    }

    #[test]
    fn sqrt_psd_handles_semidefinite() {
        let m = Matrix2::new(1.0, 1.0, 1.0, 1.0);
        let s = sqrt_psd(&m);
        assert!((s * s.transpose() - m).norm() < 1e-12);
        assert_eq!(sqrt_psd(&Matrix2::zeros()), Matrix2::zeros());
    }
}
