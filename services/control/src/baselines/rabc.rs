//! Robust adaptive backstepping (docs/paper-notes.md (q)). Per loop, step 1 takes the virtual rate
//! `−c1 e`, step 2 the error `z2 = ė + c1 e`; with `V = ½e² + ½z2² + Δ̃²/2η + ρ̃²/2η_ρ` the law
//! `u = … − c1 ė − e − c2 z2 − Δ̂ − ρ̂ tanh(z2/w)` with `Δ̂̇ = η z2` (adaptive estimate of the
//! constant part of the disturbance) and `ρ̂̇ = η_ρ(|z2| − σρ̂)` (adaptive bound on the rest,
//! σ-modification so that ρ̂ stays bounded) gives `V̇ ≤ −c1 e² − c2 z2² + O(w ρ̂) − σ ρ̃ ρ̂`.
//! Δ̂ + ρ̂ tanh(z2/w) is reported as the disturbance estimate. Gains: `docs/tuning.md`.

use nalgebra::{UnitQuaternion, Vector3};
use skyloop_types::RabcGains;

use crate::quat::{AngleError, angle_error};
use crate::reference_attitude::desired_attitude;
use crate::{AttitudeOutput, Controller, Law, Model, PositionOutput, Reference, State};

/// The adaptive states of one loop and their update.
#[derive(Default)]
struct Adaptation {
    estimate: Vector3<f64>,
    bound: Vector3<f64>,
}

impl Adaptation {
    fn robust(&self, z2: &Vector3<f64>, w: [f64; 3]) -> Vector3<f64> {
        Vector3::from_fn(|i, _| self.bound[i] * (z2[i] / w[i]).tanh())
    }

    fn update(
        &mut self,
        z2: &Vector3<f64>,
        eta: [f64; 3],
        eta_bound: [f64; 3],
        sigma: [f64; 3],
        dt: f64,
    ) {
        self.estimate += Vector3::from(eta).component_mul(z2) * dt;
        self.bound +=
            Vector3::from_fn(|i, _| eta_bound[i] * (z2[i].abs() - sigma[i] * self.bound[i])) * dt;
    }
}

pub struct RabcPosition {
    gains: RabcGains,
    adapt: Adaptation,
}

impl RabcPosition {
    pub fn new(gains: &RabcGains) -> Self {
        Self {
            gains: gains.clone(),
            adapt: Adaptation::default(),
        }
    }
}

impl crate::PositionLaw for RabcPosition {
    fn step(&mut self, state: &State, r: &Reference, model: &Model, dt: f64) -> PositionOutput {
        let g = &self.gains;
        let (c1, c2) = (Vector3::from(g.position_c1), Vector3::from(g.position_c2));
        let e = state.p - r.p;
        let e_dot = state.v - r.v;
        let z2 = e_dot + c1.component_mul(&e);
        let compensation = self.adapt.estimate + self.adapt.robust(&z2, g.boundary_layer);
        // ż2 = ë + c1 ė = u_p − g e3 − a_d + Δ + c1 ė; −e cancels step 1's cross term e·z2.
        let u_p = Vector3::z() * model.gravity + r.a
            - c1.component_mul(&e_dot)
            - e
            - c2.component_mul(&z2)
            - compensation;
        self.adapt.update(
            &z2,
            g.position_adaptation,
            g.position_bound_adaptation,
            g.leakage,
            dt,
        );
        let (q_d, thrust) = desired_attitude(&u_p, r.yaw, model.mass);
        PositionOutput {
            thrust,
            q_d,
            omega_d: Vector3::zeros(),
            accel_cmd: u_p,
            delta_hat: compensation,
            sliding_surface: z2,
        }
    }
}

/// The attitude loop in `θ = 2 q̃_v` (exact kinematics `θ̇ = 2 T(q̃) ω_e`), per unit inertia,
/// acting through Ĵ: `Γ = ω × Ĵω + Ĵ(−c1 θ̇ − θ − c2 z2 − Δ̂ − ρ̂ tanh(z2/w))`.
pub struct RabcAttitude {
    gains: RabcGains,
    adapt: Adaptation,
}

impl RabcAttitude {
    pub fn new(gains: &RabcGains) -> Self {
        Self {
            gains: gains.clone(),
            adapt: Adaptation::default(),
        }
    }
}

impl crate::AttitudeLaw for RabcAttitude {
    fn step(
        &mut self,
        state: &State,
        q_d: &UnitQuaternion<f64>,
        omega_d: &Vector3<f64>,
        _thrust: f64,
        model: &Model,
        dt: f64,
    ) -> AttitudeOutput {
        let g = &self.gains;
        let (c1, c2) = (Vector3::from(g.attitude_c1), Vector3::from(g.attitude_c2));
        let j = model.inertia;
        let w = state.omega;
        let AngleError {
            q: q_err,
            theta,
            rate: w_e,
            theta_dot,
        } = angle_error(q_d, &state.q, &w, omega_d);
        let z2 = w_e + c1.component_mul(&theta);
        let compensation = self.adapt.estimate + self.adapt.robust(&z2, g.boundary_layer);
        let accel = -c1.component_mul(&theta_dot) - theta - c2.component_mul(&z2) - compensation;
        self.adapt.update(
            &z2,
            g.attitude_adaptation,
            g.attitude_bound_adaptation,
            g.leakage,
            dt,
        );
        AttitudeOutput {
            torque: super::torque_for(&w, &j, &accel),
            delta_hat: j.component_mul(&compensation),
            error: q_err.imag(),
        }
    }
}

/// Robust adaptive backstepping.
pub static LAW: Law = Law {
    name: "rabc",
    about: "robust adaptive backstepping",
    build: |g, _| Controller {
        position: Box::new(RabcPosition::new(&g.rabc)),
        attitude: Box::new(RabcAttitude::new(&g.rabc)),
    },
};

#[cfg(test)]
pub(super) mod tests {
    use super::super::Case;
    use super::*;
    use crate::testing::*;

    use crate::tuning::{attitude_targets, position_targets, tuned_rabc};

    /// ρ̂ enters only at second order (ρ̂ ∝ |z2|, times tanh(z2/w)), so the identified loop is
    /// the cubic of (c1, c2, η). The step: from e(0) = 1, Δ̂ = η(e − e(0)) + η c1 ∫e, so
    /// E(s) = (s² + (c1 + c2) s + η)/P(s); the attitude loop likewise.
    pub(in crate::baselines) fn case() -> Case {
        let (ii, j) = tuning();
        let g = tuned_rabc(&ii, &j);
        let position_poles = cubic_poles(&position_targets(&ii.position)[0]);
        let attitude_poles = cubic_poles(&attitude_targets(&ii.attitude, &j)[0]);
        let attitude_bound_s = settling_bound(
            &attitude_poles,
            g.attitude_c1[0] + g.attitude_c2[0],
            g.attitude_adaptation[0],
            ONE_DEGREE_OF_90,
        );
        Case {
            name: "rabc",
            step_bound_s: settling_bound(
                &position_poles,
                g.position_c1[0] + g.position_c2[0],
                g.position_adaptation[0],
                0.01,
            ),
            attitude_bound_s,
            reject_s: 6.0 * attitude_bound_s,
            position: Box::new({
                let g = g.clone();
                move || Box::new(RabcPosition::new(&g))
            }),
            attitude: Box::new(move || Box::new(RabcAttitude::new(&g))),
            position_poles,
            attitude_poles,
        }
    }
}
