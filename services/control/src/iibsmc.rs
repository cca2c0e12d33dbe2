//! The I&I backstepping sliding-mode position law, eqs 25–27 (Remark 4.1), with the readings
//! of docs/paper-notes.md: (c) `λ_T d e_2T` is `λ_T e_2T`; (b) the printed sign of the ρ term by default,
//! the corrected derivation behind [`PositionForm::Corrected`]; (f) `sign(s)` as `tanh(s/w)`.

use nalgebra::Vector3;
use skyloop_types::{IiPositionGains, PositionForm};

use crate::reference_attitude::{FlatRate, desired_attitude};
use crate::{Controller, Law, Model, PositionOutput, Reference, State};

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
    /// The fixed variant (`iibsmc-fixed`): see [`IiBsmc::fixed`].
    flat: Option<FlatRate>,
}

impl IiBsmc {
    /// The law as printed (with the readings of docs/paper-notes.md).
    pub fn new(gains: &IiPositionGains) -> Self {
        Self {
            gains: gains.clone(),
            delta_hat: Vector3::zeros(),
            flat: None,
        }
    }

    /// The variant that mends the two weaknesses the scenario suite shows (docs/tuning.md,
    /// "I&I-BSMC fixed"). Its switching term keeps the boundary layer's slope on large errors,
    /// `(Q1/w + Q2) s` instead of `Q1 tanh(s/w) + Q2 s`: beyond the layer the printed law's
    /// gain on s falls from 3.4 to 0.2 (Q2), just when the error is large. And it feeds the
    /// flat body rate forward (Remark 4.5's ω_d = 0 lags the attitude on fast trajectories),
    /// which the I&I attitude law then tracks.
    pub fn fixed(gains: &IiPositionGains) -> Self {
        Self {
            flat: Some(FlatRate::default()),
            ..Self::new(gains)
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
        let (q1, q2) = (Vector3::from(g.q1), Vector3::from(g.q2));
        let switching = if self.flat.is_some() {
            (q1 / g.boundary_layer + q2).component_mul(&e.s)
        } else {
            q1.component_mul(&e.s.map(|s| (s / g.boundary_layer).tanh())) + q2.component_mul(&e.s)
        };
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
        let omega_d = match &mut self.flat {
            Some(flat) => flat.step(&u_p, &q_d, &r.a, dt),
            None => Vector3::zeros(),
        };
        PositionOutput {
            thrust,
            q_d,
            omega_d,
            accel_cmd: u_p,
            delta_hat: estimate,
            sliding_surface: e.s,
        }
    }
}

/// The paper's controller: this position law with the quaternion I&I attitude law.
pub static LAW: Law = Law {
    name: "iibsmc",
    about: "the paper's I&I-BSMC position law with the quaternion I&I attitude law",
    build: |g, _| Controller {
        position: Box::new(IiBsmc::new(&g.iibsmc.position)),
        attitude: Box::new(crate::ii_attitude::IiAttitude::new(&g.iibsmc.attitude)),
    },
};

/// I&I-BSMC with its two weaknesses mended ([`IiBsmc::fixed`]).
pub static FIXED: Law = Law {
    name: "iibsmc-fixed",
    about: "I&I-BSMC with no loss of gain beyond the boundary layer and the flat body rate fed forward",
    build: |g, _| Controller {
        position: Box::new(IiBsmc::fixed(&g.iibsmc.position)),
        attitude: Box::new(crate::ii_attitude::IiAttitude::new(&g.iibsmc.attitude)),
    },
};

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
            acceleration: None,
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
                    acceleration: None,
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

    /// The fixed variant's feedback is linear in s at the layer's slope Q1/w + Q2 at any error,
    /// while the printed law's slope beyond the layer falls to Q2; both agree to tanh's cubic
    /// term deep inside it.
    #[test]
    fn the_fixed_variant_keeps_the_layer_slope_beyond_it() {
        let gains = IiPositionGains::default();
        let (w, q1, q2) = (gains.boundary_layer, gains.q1[0], gains.q2[0]);
        let (printed, fixed) = (IiBsmc::new(&gains), IiBsmc::fixed(&gains));
        let r = hover_ref();
        // Along x only, at rest: s = (ρ + γ) e.
        let at = |law: &IiBsmc, s: f64| {
            let e = s / (gains.rho[0] + gains.gamma[0]);
            let state = State {
                p: Vector3::x() * e,
                v: Vector3::zeros(),
                q: UnitQuaternion::identity(),
                omega: Vector3::zeros(),
                acceleration: None,
            };
            let errors = TrackingErrors::new(&gains, &state, &r);
            law.accel_command(&errors, &r, G).x
        };
        let slope = |law: &IiBsmc, s: f64| (at(law, s + 1e-4) - at(law, s - 1e-4)) / 2e-4;
        // u_p falls with s: the rest of the feedback, then the switching term's −(Q1/w + Q2).
        let rest = slope(&printed, 0.0) + q1 / w + q2;
        for s in [0.0, 2.0 * w, 10.0 * w] {
            let want = rest - (q1 / w + q2);
            assert!((slope(&fixed, s) - want).abs() < 1e-6, "s = {s}");
        }
        // tanh′(10) = 8e-9.
        let beyond = slope(&printed, 10.0 * w);
        assert!(
            (beyond - (rest - q2)).abs() < 1e-6,
            "printed beyond: {beyond}"
        );
        let x: f64 = 0.01;
        let tail = q1 * x.powi(3) / 3.0;
        assert!((at(&printed, x * w) - at(&fixed, x * w)).abs() < 1.01 * tail);
    }

    /// The printed law asks for no body rate (Remark 4.5); the fixed one for the rate that turns
    /// the thrust axis as the reference's jerk does: on a reference accelerating ever harder
    /// along x (constant jerk j), about y at j/‖u‖.
    #[test]
    fn the_fixed_variant_feeds_the_flat_rate_forward() {
        let gains = IiPositionGains::default();
        let model = Model {
            mass: 1.0,
            inertia: Vector3::repeat(0.01),
            gravity: G,
        };
        let (mut printed, mut fixed) = (IiBsmc::new(&gains), IiBsmc::fixed(&gains));
        let jerk = 0.5;
        let dt = 1e-3;
        let (mut a, mut out) = (0.0, None);
        for _ in 0..100 {
            let r = Reference {
                a: Vector3::x() * a,
                ..hover_ref()
            };
            let state = State {
                p: Vector3::zeros(),
                v: Vector3::zeros(),
                q: UnitQuaternion::identity(),
                omega: Vector3::zeros(),
                acceleration: None,
            };
            assert_eq!(
                printed.step(&state, &r, &model, dt).omega_d,
                Vector3::zeros()
            );
            out = Some(fixed.step(&state, &r, &model, dt));
            a += jerk * dt;
        }
        let out = out.unwrap();
        let u = out.accel_cmd;
        // ż = (j − z (z·j))/‖u‖ with z = u/‖u‖; its body rate about y is x_d·ż.
        let z = u.normalize();
        let j = Vector3::x() * jerk;
        let want = (out.q_d * Vector3::x()).dot(&((j - z * z.dot(&j)) / u.norm()));
        assert!(
            (out.omega_d.y - want).abs() < 1e-9,
            "{:?} vs {want}",
            out.omega_d
        );
        assert!(out.omega_d.y > 0.0 && out.omega_d.x.abs() < 1e-9);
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
                acceleration: None,
            },
            &hover_ref(),
            &model,
            1e-3,
        );
        assert!((out.thrust - 0.52 * G).abs() < 1e-12);
        assert!(out.q_d.angle() < 1e-12);
    }
}
