//! Cascaded PID (docs/paper-notes.md (q)): position P → velocity PID with acceleration feed-forward, and
//! quaternion attitude P → body-rate PID; and [`EquivalentPid`], the linear PID that
//! I&I-BSMC's position law equals inside its boundary layer. Gains: `docs/tuning.md`.

use nalgebra::{UnitQuaternion, Vector3};
use skyloop_types::{IiPositionGains, PidGains};

use crate::quat::error;
use crate::reference_attitude::desired_attitude;
use crate::tuning::{EquivalentPidGains, iibsmc_equivalent_pid};
use crate::{AttitudeOutput, Controller, Law, Model, PositionOutput, Reference, State};

/// Backward difference of an error signal; zero on the first step (no history yet).
#[derive(Default)]
struct Derivative(Option<Vector3<f64>>);

impl Derivative {
    fn update(&mut self, x: Vector3<f64>, dt: f64) -> Vector3<f64> {
        let d = match self.0 {
            Some(prev) if dt > 0.0 => (x - prev) / dt,
            _ => Vector3::zeros(),
        };
        self.0 = Some(x);
        d
    }
}

/// Position P → velocity PID. `v_cmd = v_d − k_p,pos e`, `e_v = v − v_cmd`,
/// `u_p = g e3 + a_d − k_P e_v − k_I ∫e_v − k_D ė_v`.
pub struct PidPosition {
    gains: PidGains,
    integral: Vector3<f64>,
    derivative: Derivative,
}

impl PidPosition {
    pub fn new(gains: &PidGains) -> Self {
        Self {
            gains: gains.clone(),
            integral: Vector3::zeros(),
            derivative: Derivative::default(),
        }
    }
}

impl crate::PositionLaw for PidPosition {
    fn step(&mut self, state: &State, r: &Reference, model: &Model, dt: f64) -> PositionOutput {
        let g = &self.gains;
        let e = state.p - r.p;
        let v_cmd = r.v - Vector3::from(g.position_p).component_mul(&e);
        let e_v = state.v - v_cmd;
        let e_v_dot = self.derivative.update(e_v, dt);
        // At rest under a constant disturbance Δ the integral term alone holds u_p = g e3 − Δ,
        // so it is the law's disturbance estimate.
        let integral_term = Vector3::from(g.velocity_i).component_mul(&self.integral);
        let u_p = Vector3::z() * model.gravity + r.a
            - Vector3::from(g.velocity_p).component_mul(&e_v)
            - integral_term
            - Vector3::from(g.velocity_d).component_mul(&e_v_dot);
        self.integral += e_v * dt;
        let (q_d, thrust) = desired_attitude(&u_p, r.yaw, model.mass);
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

/// Quaternion P → body-rate PID. `θ = 2 q̃_v` (≈ the rotation vector), `ω_cmd = R̃ᵀω_d − k_att θ`,
/// `e_ω = ω − ω_cmd`, `Γ = Ĵ(−k_P e_ω − k_I ∫e_ω − k_D ė_ω) [+ ω × Ĵω]`.
pub struct PidAttitude {
    gains: PidGains,
    integral: Vector3<f64>,
    derivative: Derivative,
}

impl PidAttitude {
    pub fn new(gains: &PidGains) -> Self {
        Self {
            gains: gains.clone(),
            integral: Vector3::zeros(),
            derivative: Derivative::default(),
        }
    }
}

impl crate::AttitudeLaw for PidAttitude {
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
        let theta = 2.0 * q_err.imag();
        // q̃ maps body to desired axes, so its inverse brings ω_d into the body frame.
        let w_cmd = q_err.inverse() * omega_d - Vector3::from(g.attitude_p).component_mul(&theta);
        let e_w = w - w_cmd;
        let e_w_dot = self.derivative.update(e_w, dt);
        let integral_term = Vector3::from(g.rate_i).component_mul(&self.integral);
        let accel = -Vector3::from(g.rate_p).component_mul(&e_w)
            - integral_term
            - Vector3::from(g.rate_d).component_mul(&e_w_dot);
        let gyro = if g.gyroscopic_compensation {
            w.cross(&j.component_mul(&w))
        } else {
            Vector3::zeros()
        };
        self.integral += e_w * dt;
        AttitudeOutput {
            torque: j.component_mul(&accel) + gyro,
            delta_hat: j.component_mul(&integral_term),
            error: q_err.imag(),
        }
    }
}

/// The linear PID `u_p = g e3 + a_d − kp e − kd ė − ki ∫e` that I&I-BSMC's position law equals
/// while |s| ≪ w (tanh(s/w) ≈ s/w); gains from [`iibsmc_equivalent_pid`], which holds the
/// derivation. It equals I&I-BSMC exactly (to the cubic term of tanh) when both start with
/// e = 0; from e(0) ≠ 0 their outputs differ by λ(γ + K) e(0) until the integrals absorb it.
pub struct EquivalentPid {
    pid: EquivalentPidGains,
    /// λ and ρ + γ + K per axis, to report the Δ̂_e that I&I-BSMC would hold.
    lambda: Vector3<f64>,
    e_gain: Vector3<f64>,
    /// ρ + γ, for the sliding surface s = ė + (ρ + γ) e.
    slope: Vector3<f64>,
    integral: Vector3<f64>,
}

impl EquivalentPid {
    pub fn new(gains: &IiPositionGains) -> Self {
        let k = Vector3::from(gains.q1) / gains.boundary_layer + Vector3::from(gains.q2);
        let slope = Vector3::from(gains.rho) + Vector3::from(gains.gamma);
        Self {
            pid: iibsmc_equivalent_pid(gains),
            lambda: Vector3::from(gains.lambda),
            e_gain: slope + k,
            slope,
            integral: Vector3::zeros(),
        }
    }
}

impl crate::PositionLaw for EquivalentPid {
    fn step(&mut self, state: &State, r: &Reference, model: &Model, dt: f64) -> PositionOutput {
        let e = state.p - r.p;
        let e_dot = state.v - r.v;
        let integral_term = Vector3::from(self.pid.ki).component_mul(&self.integral);
        let u_p = Vector3::z() * model.gravity + r.a
            - Vector3::from(self.pid.kp).component_mul(&e)
            - Vector3::from(self.pid.kd).component_mul(&e_dot)
            - integral_term;
        // Δ̂_e = λ(ė + (ρ + γ + K) e) + λ c0 ∫e, with λ c0 = ki.
        let estimate = self
            .lambda
            .component_mul(&(e_dot + self.e_gain.component_mul(&e)))
            + integral_term;
        self.integral += e * dt;
        let (q_d, thrust) = desired_attitude(&u_p, r.yaw, model.mass);
        PositionOutput {
            thrust,
            q_d,
            omega_d: Vector3::zeros(),
            accel_cmd: u_p,
            delta_hat: estimate,
            sliding_surface: e_dot + self.slope.component_mul(&e),
        }
    }
}

/// What the baselines' tests share: a point mass and a rigid body to fly a law in, and the
/// identification of a closed loop's poles from its response.
/// The cascaded PID of Table II.
pub static LAW: Law = Law {
    name: "pid",
    about: "cascaded PID: position to velocity PID, quaternion P to rate PID",
    build: |g, _| Controller {
        position: Box::new(PidPosition::new(&g.pid)),
        attitude: Box::new(PidAttitude::new(&g.pid)),
    },
};

/// The linear PID that I&I-BSMC's position law equals inside its boundary layer, with the same
/// I&I attitude law: what the gains alone achieve.
pub static EQUIVALENT: Law = Law {
    name: "iibsmc-pid",
    about: "the PID that I&I-BSMC equals inside its boundary layer, with the I&I attitude law",
    build: |g, _| Controller {
        position: Box::new(EquivalentPid::new(&g.iibsmc.position)),
        attitude: Box::new(crate::ii_attitude::IiAttitude::new(&g.iibsmc.attitude)),
    },
};

#[cfg(test)]
pub(super) mod tests {
    use super::super::Case;
    use super::*;
    use crate::iibsmc::IiBsmc;
    use crate::testing::*;
    use crate::{AttitudeLaw as _, PositionLaw as _};
    use skyloop_types::PositionForm as Law;

    use crate::tuning::{attitude_targets, position_targets, tuned_pid};
    /// Inside the boundary layer I&I-BSMC is EquivalentPid. Both see the same prescribed
    /// small-error trajectory; with x = s/w the only difference is tanh's tail,
    /// `Q1 (x − tanh x) ≈ Q1 x³/3`, entering u_p directly and, through eq 25's Δ̂̇ = −λ(u_p + …),
    /// integrated: u_ii − u_pid = Q1(x − tanh x) + λ ∫ Q1(x − tanh x) dt. So
    /// |Δu| ≤ Q1 x_max³/3 (1 + λ t), and the cubic prediction itself matches Δu up to the
    /// quintic term (2/15) Q1 x⁵ (1 + λt) and the O(dt) of Euler (Δ̂ integrates ė, the PID uses e).
    #[test]
    fn equivalent_pid_is_iibsmc_inside_the_boundary_layer() {
        for law in [Law::Printed, Law::Corrected] {
            let gains = IiPositionGains {
                law,
                ..Default::default()
            };
            let (q1, w, lambda) = (gains.q1[0], gains.boundary_layer, gains.lambda[0]);
            let (slope, k) = (gains.rho[0] + gains.gamma[0], q1 / w + gains.q2[0]);
            let (mut ii, mut pid) = (IiBsmc::new(&gains), EquivalentPid::new(&gains));
            let m = model();
            let dt = 1e-3;
            // e(t) = A (1 − cos ωt) per axis, so e(0) = ė(0) = 0; |s| ≤ A(ω + 2 slope) < w.
            let amp = Vector3::new(0.05, -0.04, 0.03);
            let omega = Vector3::new(1.0, 1.7, 0.6);
            let x_max = amp
                .abs()
                .component_mul(&(omega + Vector3::repeat(2.0 * slope)))
                .max()
                / w;
            assert!(x_max < 0.5);
            let mut cubic_integral = Vector3::zeros();
            let mut largest: f64 = 0.0;
            for step in 0..20_000 {
                let t = step as f64 * dt;
                let e = amp.component_mul(&omega.map(|o| 1.0 - (o * t).cos()));
                let e_dot = amp.component_mul(&omega.map(|o| o * (o * t).sin()));
                // The reference moves (so a_d matters too); the vehicle is off it by e.
                let r = Reference {
                    p: Vector3::new(t, 0.5 * t, 2.0),
                    v: Vector3::new(1.0, 0.5, 0.0),
                    a: Vector3::new(0.0, 0.0, 0.3 * t.sin()),
                    yaw: 0.2,
                };
                let s = State {
                    p: r.p + e,
                    v: r.v + e_dot,
                    q: UnitQuaternion::identity(),
                    omega: Vector3::zeros(),
                    acceleration: None,
                };
                let (a, b) = (ii.step(&s, &r, &m, dt), pid.step(&s, &r, &m, dt));
                let x = (e_dot + e * slope) / w;
                let cubic = x.map(|x| q1 * x.powi(3) / 3.0);
                let diff = a.accel_cmd - b.accel_cmd;
                let bound = q1 * x_max.powi(3) / 3.0 * (1.0 + lambda * t);
                let quintic = 2.0 / 15.0 * q1 * x_max.powi(5) * (1.0 + lambda * t);
                // Euler: Δ̂ sums ė_k dt where the PID holds e, |Σ ė_k dt − e| ≤ t dt |ë|max / 2,
                // weighted by λ(γ + K).
                let euler = lambda
                    * (gains.gamma[0] + k)
                    * t
                    * dt
                    * amp.abs().component_mul(&omega.component_mul(&omega)).max()
                    / 2.0;
                assert!(
                    diff.amax() <= bound + euler,
                    "{law:?} t={t}: |Δu| = {:.3e} > {:.3e}",
                    diff.amax(),
                    bound + euler
                );
                let predicted = cubic + cubic_integral * lambda;
                assert!(
                    (diff - predicted).amax() <= quintic + euler,
                    "{law:?} t={t}: Δu − cubic = {:.3e} > {:.3e}",
                    (diff - predicted).amax(),
                    quintic + euler
                );
                // The PID also reports the Δ̂_e I&I-BSMC holds, to the same order.
                assert!(
                    (a.delta_hat - b.delta_hat).amax()
                        <= lambda * t * q1 * x_max.powi(3) / 3.0 + euler
                );
                assert!((a.sliding_surface - b.sliding_surface).amax() < 1e-15);
                cubic_integral += cubic * dt;
                largest = largest.max(diff.amax());
            }
            // The tolerance is not vacuous: the cubic term is really there.
            assert!(
                largest > 0.05 * q1 * x_max.powi(3) / 3.0,
                "{law:?}: largest Δu {largest:.3e}"
            );
        }
    }

    /// The identification itself, on I&I-BSMC (the target) and EquivalentPid: both have the
    /// poles of s³ + kd s² + kp s + ki (−1.064, −2.318 ± 0.935j).
    #[test]
    fn iibsmc_and_its_pid_have_the_target_poles() {
        let gains = IiPositionGains::default();
        let claimed = cubic_poles(&position_targets(&gains)[0]);
        assert_poles(
            &position_poles(|| Box::new(IiBsmc::new(&gains)), 3),
            &claimed,
            pole_tol,
            "iibsmc",
        );
        assert_poles(
            &position_poles(|| Box::new(EquivalentPid::new(&gains)), 3),
            &claimed,
            pole_tol,
            "equivalent pid",
        );
        let (ii, j) = tuning();
        let claimed = cubic_poles(&attitude_targets(&ii.attitude, &j)[0]);
        assert_poles(
            &attitude_poles(
                || Box::new(crate::ii_attitude::IiAttitude::new(&ii.attitude)),
                3,
            ),
            &claimed,
            pole_tol,
            "ii attitude",
        );
    }

    /// The tuned cascade's loop: I&I's with a1 raised to 2√(a2 a0).
    fn pid_position_poles() -> Vec<nalgebra::Complex<f64>> {
        let t = position_targets(&tuning().0.position)[0];
        cubic_poles(&crate::tuning::Cubic {
            a1: 2.0 * (t.a2 * t.a0).sqrt(),
            ..t
        })
    }

    #[test]
    fn hover_gives_weight_thrust_and_no_torque() {
        let g = PidGains::default();
        let m = model();
        let s = State {
            p: Vector3::zeros(),
            v: Vector3::zeros(),
            q: UnitQuaternion::identity(),
            omega: Vector3::zeros(),
            acceleration: None,
        };
        let r = Reference {
            p: Vector3::zeros(),
            v: Vector3::zeros(),
            a: Vector3::zeros(),
            yaw: 0.0,
        };
        let out = PidPosition::new(&g).step(&s, &r, &m, 1e-3);
        assert!((out.thrust - m.mass * G).abs() < 1e-12 && out.q_d.angle() < 1e-12);
        let out = PidAttitude::new(&g).step(
            &s,
            &UnitQuaternion::identity(),
            &Vector3::zeros(),
            m.mass * m.gravity,
            &m,
            1e-3,
        );
        assert_eq!(out.torque, Vector3::zeros());
    }

    /// The cascade cannot realise I&I-BSMC's a1 (its zeros are real): the tuned loop is
    /// s³ + kd s² + 2√(kd ki) s + ki, poles −0.787, −2.456 ± 1.552j ([`pid_position_poles`]);
    /// the attitude cascade matches the target exactly. The step: from e(0) = 1,
    /// ∫e_v = e − e(0) + k∫e gives E(s) = (s² + kvp s + kvi)/P(s).
    pub(in crate::baselines) fn case() -> Case {
        let (ii, j) = tuning();
        let g = tuned_pid(&ii, &j);
        let attitude_poles = cubic_poles(&attitude_targets(&ii.attitude, &j)[0]);
        let attitude_bound_s =
            settling_bound(&attitude_poles, g.rate_p[0], g.rate_i[0], ONE_DEGREE_OF_90);
        Case {
            name: "pid",
            step_bound_s: settling_bound(
                &pid_position_poles(),
                g.velocity_p[0],
                g.velocity_i[0],
                0.01,
            ),
            attitude_bound_s,
            reject_s: 6.0 * attitude_bound_s,
            position: Box::new({
                let g = g.clone();
                move || Box::new(PidPosition::new(&g))
            }),
            attitude: Box::new(move || Box::new(PidAttitude::new(&g))),
            position_poles: pid_position_poles(),
            attitude_poles,
        }
    }

    #[test]
    fn the_pid_cascades_slowest_pole_is_the_claimed_one() {
        let slowest = pid_position_poles()
            .iter()
            .map(|p| -p.re)
            .fold(f64::INFINITY, f64::min);
        assert!((slowest - 0.7873).abs() < 1e-3, "{slowest}");
    }
}
