//! Quaternion integral sliding mode (docs/paper-notes.md (q)). Per loop the surface carries an integral,
//! `s = ė + c1 e + c0 ∫e`, and the equivalent control enforces the reaching law
//! `ṡ = −Q tanh(s/w) − k s` (+ the unknown Δ). At rest under a constant Δ the reaching term
//! equals Δ, so it is reported as the law's disturbance estimate. Gains: `docs/tuning.md`.

use nalgebra::{UnitQuaternion, Vector3};
use skyloop_types::QismGains;

use crate::quat::{AngleError, angle_error};
use crate::reference_attitude::desired_attitude;
use crate::{AttitudeOutput, Controller, Law, Model, PositionOutput, Reference, State};

/// `Q ⊙ tanh(s/w) + k ⊙ s`.
fn reaching(s: &Vector3<f64>, q: [f64; 3], k: [f64; 3], w: [f64; 3]) -> Vector3<f64> {
    Vector3::from_fn(|i, _| q[i] * (s[i] / w[i]).tanh() + k[i] * s[i])
}

pub struct QismPosition {
    gains: QismGains,
    integral: Vector3<f64>,
}

impl QismPosition {
    pub fn new(gains: &QismGains) -> Self {
        Self {
            gains: gains.clone(),
            integral: Vector3::zeros(),
        }
    }
}

impl crate::PositionLaw for QismPosition {
    fn step(&mut self, state: &State, r: &Reference, model: &Model, dt: f64) -> PositionOutput {
        let g = &self.gains;
        let (c1, c0) = (
            Vector3::from(g.position_slope),
            Vector3::from(g.position_integral),
        );
        let e = state.p - r.p;
        let e_dot = state.v - r.v;
        let s = e_dot + c1.component_mul(&e) + c0.component_mul(&self.integral);
        let reach = reaching(
            &s,
            g.position_switch,
            g.position_linear,
            g.position_boundary_layer,
        );
        // ṡ = ë + c1 ė + c0 e = (u_p − g e3 − a_d + Δ) + c1 ė + c0 e = −reach + Δ.
        let u_p = Vector3::z() * model.gravity + r.a
            - c1.component_mul(&e_dot)
            - c0.component_mul(&e)
            - reach;
        self.integral += e * dt;
        let (q_d, thrust) = desired_attitude(&u_p, r.yaw, model.mass);
        PositionOutput {
            thrust,
            q_d,
            omega_d: Vector3::zeros(),
            accel_cmd: u_p,
            delta_hat: reach,
            sliding_surface: s,
        }
    }
}

/// The attitude loop in `θ = 2 q̃_v` (≈ the rotation vector, exact kinematics
/// `θ̇ = 2 T(q̃) ω_e`), acting through Ĵ: `Γ = ω × Ĵω + Ĵ(−c1 θ̇ − c0 θ − reach)`.
pub struct QismAttitude {
    gains: QismGains,
    integral: Vector3<f64>,
}

impl QismAttitude {
    pub fn new(gains: &QismGains) -> Self {
        Self {
            gains: gains.clone(),
            integral: Vector3::zeros(),
        }
    }
}

impl crate::AttitudeLaw for QismAttitude {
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
        let (c1, c0) = (
            Vector3::from(g.attitude_slope),
            Vector3::from(g.attitude_integral),
        );
        let j = model.inertia;
        let w = state.omega;
        let AngleError {
            q: q_err,
            theta,
            rate: w_e,
            theta_dot,
        } = angle_error(q_d, &state.q, &w, omega_d);
        let s = w_e + c1.component_mul(&theta) + c0.component_mul(&self.integral);
        let reach = reaching(
            &s,
            g.attitude_switch,
            g.attitude_linear,
            g.attitude_boundary_layer,
        );
        let accel = -c1.component_mul(&theta_dot) - c0.component_mul(&theta) - reach;
        self.integral += theta * dt;
        AttitudeOutput {
            torque: super::torque_for(&w, &j, &accel),
            delta_hat: j.component_mul(&reach),
            error: q_err.imag(),
        }
    }
}

/// Quaternion integral sliding mode.
pub static LAW: Law = Law {
    name: "qism",
    about: "quaternion integral sliding mode",
    build: |g, _| Controller {
        position: Box::new(QismPosition::new(&g.qism)),
        attitude: Box::new(QismAttitude::new(&g.qism)),
    },
};

#[cfg(test)]
pub(super) mod tests {
    use super::super::Case;
    use super::*;
    use crate::testing::*;

    use crate::tuning::{attitude_targets, position_targets, tuned_qism};

    /// From 90° the surface starts far outside its layer (s(0) = c1 θ0 = 64 rad/s ≫ w = 1.7)
    /// and reaches slowly, but the angle does not wait: linearised, θ̈ + c1 θ̇ + c0 θ = ṡ with
    /// |ṡ| ≤ f(s0), and the surface pair (p1, p2 = −12.6, −32.7) is overdamped (impulse
    /// response ≥ 0 with integral 1/c0), so |θ| ≤ θ0 p2/(p2 − p1) e^{p1 t} + f(s0)/c0, and
    /// f(s0)/c0 = 0.75° < 1°. The torque is rejected at the slope of f where f(s) = d/J:
    /// f' = 0.64 /s at the largest (1.07 rad/s²), so 40 s is 25 time constants.
    pub(in crate::baselines) fn case() -> Case {
        let (ii, j) = tuning();
        let g = tuned_qism(&ii, &j);
        let (c1, c0) = (g.attitude_slope[0], g.attitude_integral[0]);
        let theta0 = 2.0 * 45f64.to_radians().sin();
        let s0 = c1 * theta0;
        let forced = (g.attitude_switch[0] * (s0 / g.attitude_boundary_layer[0]).tanh()
            + g.attitude_linear[0] * s0)
            / c0;
        let disc = (c1 * c1 - 4.0 * c0).sqrt();
        let (p1, p2) = ((-c1 + disc) / 2.0, (-c1 - disc) / 2.0);
        let one_degree = 1f64.to_radians();
        assert!(forced < one_degree);
        Case {
            name: "qism",
            step_bound_s: step_bound(&g),
            attitude_bound_s: (theta0 * p2 / (p2 - p1) / (one_degree - forced)).ln() / -p1,
            reject_s: 40.0,
            position: Box::new({
                let g = g.clone();
                move || Box::new(QismPosition::new(&g))
            }),
            attitude: Box::new({
                let g = g.clone();
                move || Box::new(QismAttitude::new(&g))
            }),
            position_poles: cubic_poles(&position_targets(&ii.position)[0]),
            attitude_poles: cubic_poles(&attitude_targets(&ii.attitude, &j)[0]),
        }
    }

    fn f_position(g: &QismGains, s: f64) -> f64 {
        g.position_switch[0] * (s / g.position_boundary_layer[0]).tanh() + g.position_linear[0] * s
    }

    /// A 1 m step starts outside the boundary layer (s(0) = c1 = 4.6 > w = 1.6), where the
    /// reaching slows. Since f(s) = Q tanh(s/w) + k s is concave, f(s)/s ≥ κ = f(s0)/s0 on
    /// [0, s0]: the comparison loop has the reaching pole −κ = −0.41 in place of −K' = −1.06.
    /// With s(0) = c1 e(0) and the integral empty, E(s) = s(s + κ + c1)/P(s).
    fn step_bound(g: &QismGains) -> f64 {
        let (c1, c0) = (g.position_slope[0], g.position_integral[0]);
        let kappa = f_position(g, c1) / c1;
        let poles = cubic_poles(&crate::tuning::Cubic {
            a2: c1 + kappa,
            a1: c0 + kappa * c1,
            a0: kappa * c0,
        });
        settling_bound(&poles, kappa + c1, 0.0, 0.01)
    }

    /// QISM's weakness, by design of the rule: a disturbance beyond the switching amplitude Q
    /// (here the 20 % mass error's −0.2 g/0.8 = −2.45 m/s², with Q = 1.6) is carried by the
    /// linear tail k s alone. Saturated, ṡ ≈ Δ + Q − k s, so ṡ and with it the error
    /// e ≈ ṡ/c0 decay at the rate k = 0.063 /s, not K' = 1.06 /s.
    #[test]
    fn a_disturbance_beyond_the_switching_amplitude_is_rejected_at_the_linear_rate() {
        let (ii, j) = tuning();
        let g = tuned_qism(&ii, &j);
        let (k, c0, q) = (
            g.position_linear[2],
            g.position_integral[2],
            g.position_switch[2],
        );
        let k_reach = q / g.position_boundary_layer[2] + k;
        let delta = -0.2 * G / 0.8;
        let (t1, t2) = (1.0 / k, 2.0 / k);
        let (mut e1, mut e2, mut e_linear_settled) = (0.0, 0.0, 0.0);
        fly_position(
            &mut QismPosition::new(&g),
            Vector3::zeros(),
            Vector3::new(0.0, 0.0, delta),
            t2,
            1e-3,
            |t, p, _, _| {
                if (t - 5.0 / k_reach).abs() < 5e-4 {
                    e_linear_settled = p.z;
                }
                if (t - t1).abs() < 5e-4 {
                    e1 = p.z;
                }
                e2 = p.z;
            },
        );
        // Where the linear loop would be within e^{−5} of rest, the error is still centimetres.
        assert!(e_linear_settled.abs() > 0.05, "{e_linear_settled}");
        // Decay rate k between 1/k and 2/k (the entry into saturation shifts the origin only).
        let rate = (e1 / e2).ln() / (t2 - t1);
        assert!((rate - k).abs() < 0.01 * k, "rate {rate} vs k {k}");
        // And the size: e ≈ (Δ + Q) e^{−k t}/c0, up to that shift (e^{k δt} for δt of a few s).
        let predicted = (delta + q) / c0 * (-k * t1).exp();
        assert!(
            (e1 / predicted - 1.0).abs() < 0.1,
            "e(1/k) = {e1}, predicted {predicted}"
        );
    }
}
