//! Geometric tracking on SE(3) (Lee, Leok, McClamroch 2010), z up, with integral terms on the
//! position and attitude errors. Gains are per unit mass and inertia and act through m̂, Ĵ.
//! Ω_d = 0 (the paper's Remark 4.5): the position law outputs none, and Ω̇_d is not known.
//! Gains: `docs/tuning.md`.

use nalgebra::{UnitQuaternion, Vector3};
use skyloop_types::GeometricGains;

use crate::quat::{error, rotation};
use crate::reference_attitude::desired_attitude;
use crate::{AttitudeOutput, Controller, Law, Model, PositionOutput, Reference, State};

/// `f = m̂ (−kx e_x − kv e_v − ki ∫e_x + g e3 + ẍ_d) · R e3`, `b3d` along the bracket and R_d
/// from b3d and the heading b1d = (cos ψ, sin ψ, 0): Lee's construction is eqs 29–31, so
/// `desired_attitude` builds it.
pub struct GeometricPosition {
    gains: GeometricGains,
    integral: Vector3<f64>,
}

impl GeometricPosition {
    pub fn new(gains: &GeometricGains) -> Self {
        Self {
            gains: gains.clone(),
            integral: Vector3::zeros(),
        }
    }
}

impl crate::PositionLaw for GeometricPosition {
    fn step(&mut self, state: &State, r: &Reference, model: &Model, dt: f64) -> PositionOutput {
        let g = &self.gains;
        let e_x = state.p - r.p;
        let e_v = state.v - r.v;
        let integral_term = Vector3::from(g.ki).component_mul(&self.integral);
        let u_p = Vector3::z() * model.gravity + r.a
            - Vector3::from(g.kx).component_mul(&e_x)
            - Vector3::from(g.kv).component_mul(&e_v)
            - integral_term;
        self.integral += e_x * dt;
        let (q_d, _) = desired_attitude(&u_p, r.yaw, model.mass);
        // Lee's thrust is the projection on the current body axis, not ‖u_p‖: a tilted vehicle
        // gets less thrust until it has turned. Rotors cannot pull, hence the floor at 0.
        let thrust = (model.mass * u_p.dot(&(state.q * Vector3::z()))).max(0.0);
        PositionOutput {
            thrust,
            q_d,
            omega_d: Vector3::zeros(),
            accel_cmd: u_p,
            delta_hat: integral_term,
            sliding_surface: Vector3::zeros(),
        }
    }
}

/// `M = −Ĵ(kR e_R + kΩ e_Ω + kI ∫e_R) + Ω × ĴΩ − Ĵ(Ω × RᵀR_d Ω_d)` with
/// `e_R = ½ vee(R_dᵀR − RᵀR_d)`, `e_Ω = Ω − RᵀR_d Ω_d` (Ω̇_d taken as 0).
pub struct GeometricAttitude {
    gains: GeometricGains,
    integral: Vector3<f64>,
}

impl GeometricAttitude {
    pub fn new(gains: &GeometricGains) -> Self {
        Self {
            gains: gains.clone(),
            integral: Vector3::zeros(),
        }
    }
}

impl crate::AttitudeLaw for GeometricAttitude {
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
        let j = model.inertia;
        let w = state.omega;
        let q_err = error(q_d, &state.q);
        // R̃ = R_dᵀR; e_R = ½ vee(R̃ − R̃ᵀ) = 2 q̃0 q̃_v, blind to the sign of q̃.
        let rt = rotation(q_err.quaternion());
        let skew = 0.5 * (rt - rt.transpose());
        let e_r = Vector3::new(skew[(2, 1)], skew[(0, 2)], skew[(1, 0)]);
        let w_d = rt.transpose() * omega_d;
        let e_w = w - w_d;
        let integral_term = Vector3::from(g.ki_r).component_mul(&self.integral);
        let accel = -Vector3::from(g.kr).component_mul(&e_r)
            - Vector3::from(g.kw).component_mul(&e_w)
            - integral_term
            - w.cross(&w_d);
        self.integral += e_r * dt;
        AttitudeOutput {
            torque: super::torque_for(&w, &j, &accel),
            delta_hat: j.component_mul(&integral_term),
            error: q_err.imag(),
        }
    }
}

/// Geometric SE(3) tracking (Lee, Leok, McClamroch 2010) with an integral term.
pub static LAW: Law = Law {
    name: "geometric",
    about: "geometric SE(3) tracking (Lee, Leok, McClamroch 2010) with an integral term",
    build: |g, _| Controller {
        position: Box::new(GeometricPosition::new(&g.geometric)),
        attitude: Box::new(GeometricAttitude::new(&g.geometric)),
    },
};

#[cfg(test)]
pub(super) mod tests {
    use super::super::Case;
    use super::*;
    use crate::PositionLaw as _;
    use crate::testing::*;

    use crate::tuning::{attitude_targets, position_targets, tuned_geometric};

    /// The step: from e(0) = 1 with the integral empty, E(s) = s(s + kv)/P(s).
    pub(in crate::baselines) fn case() -> Case {
        let (ii, j) = tuning();
        let g = tuned_geometric(&ii, &j);
        let position_poles = cubic_poles(&position_targets(&ii.position)[0]);
        let attitude_poles = cubic_poles(&attitude_targets(&ii.attitude, &j)[0]);
        let attitude_bound_s = settling_bound(&attitude_poles, g.kw[0], 0.0, ONE_DEGREE_OF_90);
        Case {
            name: "geometric",
            step_bound_s: settling_bound(&position_poles, g.kv[0], 0.0, 0.01),
            attitude_bound_s,
            reject_s: 6.0 * attitude_bound_s,
            position: Box::new({
                let g = g.clone();
                move || Box::new(GeometricPosition::new(&g))
            }),
            attitude: Box::new(move || Box::new(GeometricAttitude::new(&g))),
            position_poles,
            attitude_poles,
        }
    }

    /// Tilted away from the commanded direction, Lee's thrust is its projection.
    #[test]
    fn thrust_is_projected_on_the_body_axis() {
        let m = model();
        let tilt = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.3);
        let s = State {
            p: Vector3::zeros(),
            v: Vector3::zeros(),
            q: tilt,
            omega: Vector3::zeros(),
            acceleration: None,
        };
        let r = Reference {
            p: Vector3::zeros(),
            v: Vector3::zeros(),
            a: Vector3::zeros(),
            yaw: 0.0,
        };
        let out = GeometricPosition::new(&GeometricGains::default()).step(&s, &r, &m, 1e-3);
        assert!((out.thrust - m.mass * G * 0.3f64.cos()).abs() < 1e-12);
        assert!(out.q_d.angle() < 1e-12);
    }
}
