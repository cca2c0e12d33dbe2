//! The I&I backstepping sliding-mode position law, eqs 25–27 (Remark 4.1), with the readings
//! of docs/paper-notes.md: (c) `λ_T d e_2T` is `λ_T e_2T`; (b) the printed sign of the ρ term by default,
//! the corrected derivation behind [`PositionForm::Corrected`]; (f) `sign(s)` as `tanh(s/w)`.

use nalgebra::Vector3;
use skyloop_types::{IiPositionGains, PositionForm};

use crate::reference_attitude::desired_attitude;
use crate::{Model, PositionOutput, Reference, State};

/// Errors of the backstepping design, eqs 9, 10 and 19.
#[derive(Debug, Clone, Copy)]
pub struct TrackingErrors {
    /// e_1T = p − p_d
    pub e1: Vector3<f64>,
    /// ė_1T = v − v_d
    pub e1_dot: Vector3<f64>,
    /// e_2T = ė_1T + ρ e_1T
    pub e2: Vector3<f64>,
    /// s = e_2T + γ e_1T
    pub s: Vector3<f64>,
}

impl TrackingErrors {
    pub fn new(g: &IiPositionGains, state: &State, r: &Reference) -> Self {
        let rho = Vector3::from(g.rho);
        let gamma = Vector3::from(g.gamma);
        let e1 = state.p - r.p;
        let e1_dot = state.v - r.v;
        let e2 = e1_dot + rho.component_mul(&e1);
        let s = e2 + gamma.component_mul(&e1);
        Self { e1, e1_dot, e2, s }
    }
}

/// I&I-BSMC. Its state is the I&I estimate Δ̂_T of eq 25.
pub struct IiBsmc {
    gains: IiPositionGains,
    delta_hat: Vector3<f64>,
}

impl IiBsmc {
    pub fn new(gains: &IiPositionGains) -> Self {
        Self {
            gains: gains.clone(),
            delta_hat: Vector3::zeros(),
        }
    }

    /// Δ̂_eT = Δ̂_T + β_T (eq 26): the estimate of the lumped disturbance Δ_T once z_T → 0.
    pub fn disturbance_estimate(&self, e: &TrackingErrors) -> Vector3<f64> {
        self.delta_hat + Vector3::from(self.gains.lambda).component_mul(&e.e2)
    }

    /// The commanded acceleration u_p of eq 27 (printed) or of its corrected derivation.
    pub fn accel_command(&self, e: &TrackingErrors, r: &Reference, gravity: f64) -> Vector3<f64> {
        let g = &self.gains;
        let rho = Vector3::from(g.rho);
        let gamma = Vector3::from(g.gamma);
        let switching = Vector3::from(g.q1)
            .component_mul(&e.s.map(|s| (s / g.boundary_layer).tanh()))
            + Vector3::from(g.q2).component_mul(&e.s);
        let feedback = match g.law {
            // −(ρ² + I) e_1T − (γ − ρ) e_2T
            PositionForm::Printed => {
                (rho.component_mul(&rho) + Vector3::repeat(1.0)).component_mul(&e.e1)
                    + (gamma - rho).component_mul(&e.e2)
            }
            // With ṡ = ë_1 + (ρ + γ) ė_1, V̇ = −(ρ+γ)‖e_1‖² − sᵀQ… needs u_eq ∋ −(ρ+γ) ė_1 − e_1.
            PositionForm::Corrected => (rho + gamma).component_mul(&e.e1_dot) + e.e1,
        };
        Vector3::z() * gravity + r.a - self.disturbance_estimate(e) - feedback - switching
    }

    /// Δ̂̇_T of eq 25 (printed: `− ρ ė_1T`; corrected: `+ ρ ė_1T`).
    fn delta_hat_rate(
        &self,
        e: &TrackingErrors,
        u_p: &Vector3<f64>,
        r: &Reference,
        gravity: f64,
    ) -> Vector3<f64> {
        let g = &self.gains;
        let lambda = Vector3::from(g.lambda);
        let rho_term = Vector3::from(g.rho).component_mul(&e.e1_dot);
        let rho_term = match g.law {
            PositionForm::Printed => -rho_term,
            PositionForm::Corrected => rho_term,
        };
        let predicted_e2_rate =
            -Vector3::z() * gravity + u_p + self.disturbance_estimate(e) - r.a + rho_term;
        -lambda.component_mul(&predicted_e2_rate)
    }
}

impl crate::PositionLaw for IiBsmc {
    fn step(&mut self, state: &State, r: &Reference, model: &Model, dt: f64) -> PositionOutput {
        let e = TrackingErrors::new(&self.gains, state, r);
        let u_p = self.accel_command(&e, r, model.gravity);
        let estimate = self.disturbance_estimate(&e);
        self.delta_hat += self.delta_hat_rate(&e, &u_p, r, model.gravity) * dt;
        let (q_d, thrust) = desired_attitude(&u_p, r.yaw, model.mass);
        PositionOutput {
            thrust,
            q_d,
            omega_d: Vector3::zeros(),
            accel_cmd: u_p,
            delta_hat: estimate,
            sliding_surface: e.s,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::PositionLaw as _;
    use nalgebra::UnitQuaternion;

    fn hover_ref() -> Reference {
        Reference {
            p: Vector3::zeros(),
            v: Vector3::zeros(),
            a: Vector3::zeros(),
            yaw: 0.0,
        }
    }

    const G: f64 = 9.81;

    /// Point-mass loop ë = u_p − g e3 + Δ under a constant Δ: for the corrected law the
    /// manifold error z_T = Δ̂_T + β_T − Δ obeys ż = −λ z (eq 15), so z(t) = z(0) e^{−λt}
    /// up to the O(dt) error of explicit Euler.
    #[test]
    fn estimate_converges_at_the_rate_of_eq15() {
        let gains = IiPositionGains {
            law: PositionForm::Corrected,
            ..Default::default()
        };
        let lambda = gains.lambda[0];
        let mut law = IiBsmc::new(&gains);
        let model = Model {
            mass: 1.0,
            inertia: Vector3::repeat(0.01),
            gravity: G,
        };
        let delta = Vector3::new(0.8, -0.5, 1.5);
        let (mut p, mut v) = (Vector3::new(0.3, -0.2, 0.1), Vector3::zeros());
        let dt = 5e-4;
        let r = hover_ref();
        let state = |p, v| State {
            p,
            v,
            q: UnitQuaternion::identity(),
            omega: Vector3::zeros(),
        };
        let z0 = {
            let e = TrackingErrors::new(&gains, &state(p, v), &r);
            law.disturbance_estimate(&e) - delta
        };
        for k in 1..=40_000 {
            let out = law.step(&state(p, v), &r, &model, dt);
            let acc = out.accel_cmd - Vector3::z() * G + delta;
            p += v * dt;
            v += acc * dt;
            if k % 2000 == 0 && k <= 10_000 {
                let t = k as f64 * dt;
                let e = TrackingErrors::new(&gains, &state(p, v), &r);
                let z = law.disturbance_estimate(&e) - delta;
                let predicted = z0 * (-lambda * t).exp();
                // Explicit Euler on ż = −λz: relative error ≈ λ² t dt / 2, plus the O(dt) lag of
                // evaluating z after the state update.
                let tol = z0.norm() * (lambda * lambda * t * dt + 2.0 * lambda * dt) + 1e-9;
                assert!(
                    (z - predicted).norm() < tol + 0.02 * z0.norm() * (-lambda * t).exp(),
                    "t={t} z={z:?} pred={predicted:?}"
                );
            }
        }
        // And the tracking error vanishes: the disturbance is rejected.
        assert!(p.norm() < 1e-3, "p = {p:?}");
    }

    /// docs/paper-notes.md (b): with the printed law the estimate settles at Δ + 2ρė_1, i.e. still at Δ
    /// once the vehicle is at rest; the loop stays stable and rejects the disturbance.
    #[test]
    fn printed_law_is_stable_and_rejects_a_constant_disturbance() {
        let gains = IiPositionGains::default();
        let mut law = IiBsmc::new(&gains);
        let model = Model {
            mass: 1.0,
            inertia: Vector3::repeat(0.01),
            gravity: G,
        };
        let delta = Vector3::new(-1.0, 0.5, 2.0);
        let (mut p, mut v) = (Vector3::new(1.0, 1.0, -1.0), Vector3::zeros());
        let dt = 1e-3;
        let r = hover_ref();
        let mut last_estimate = Vector3::zeros();
        for _ in 0..40_000 {
            let out = law.step(
                &State {
                    p,
                    v,
                    q: UnitQuaternion::identity(),
                    omega: Vector3::zeros(),
                },
                &r,
                &model,
                dt,
            );
            last_estimate = out.delta_hat;
            v += (out.accel_cmd - Vector3::z() * G + delta) * dt;
            p += v * dt;
        }
        assert!(p.norm() < 1e-3 && v.norm() < 1e-3, "p={p:?} v={v:?}");
        assert!((last_estimate - delta).norm() < 1e-3, "{last_estimate:?}");
    }

    #[test]
    fn thrust_uses_the_mass_estimate() {
        let mut law = IiBsmc::new(&IiPositionGains::default());
        let model = Model {
            mass: 0.52,
            inertia: Vector3::repeat(0.01),
            gravity: G,
        };
        let out = law.step(
            &State {
                p: Vector3::zeros(),
                v: Vector3::zeros(),
                q: UnitQuaternion::identity(),
                omega: Vector3::zeros(),
            },
            &hover_ref(),
            &model,
            1e-3,
        );
        assert!((out.thrust - 0.52 * G).abs() < 1e-12);
        assert!(out.q_d.angle() < 1e-12);
    }
}
