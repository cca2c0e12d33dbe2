//! Incremental nonlinear dynamic inversion (INDI) for attitude (Smeur, Chu & de Croon 2016)
//! and position (Smeur, de Croon & Chu 2018), with the reference's acceleration fed forward
//! and the desired attitude from the thrust vector (differential flatness, Tal & Karaman 2018).
//!
//! Each loop asks for an acceleration ν and changes its last command by what is missing: the
//! torque `Γ = Γ_f + Ĵ (ν_ω − ω̇_f)` and the specific thrust vector `u = u_f + (ν_a − a_f)`,
//! where ω̇_f and a_f are the measured angular and linear accelerations and Γ_f, u_f the
//! commands that produced them, all through one Butterworth filter. Whatever the model leaves
//! out (wind, drag, a wrong mass or inertia) is in the measured acceleration, so it is
//! cancelled within the filter's bandwidth without an estimator: the law needs the
//! accelerations and a model of its actuators instead. Here the accelerations are the
//! derivatives of the measured velocity and body rate. Gains: `docs/tuning.md`, "INDI".
//!
//! The command compared with the measurement must be what the actuators deliver, or a
//! saturated rotor winds the increment up: with the rotor profile on, the law shares its
//! command out over the rotors as the plant does ([`Actuators`]) and feeds back what they give.

use nalgebra::{UnitQuaternion, Vector3};
use skyloop_types::mixer::Mixer;
use skyloop_types::{IndiGains, Vehicle};

use crate::filter::Butterworth2;
use crate::quat::angle_error;
use crate::reference_attitude::{FlatRate, desired_attitude};
use crate::{AttitudeOutput, Controller, Law, Model, PositionOutput, Reference, State};

/// The command as the actuators have applied it: a first-order lag of time constant `tau`.
fn lag(applied: Vector3<f64>, command: Vector3<f64>, tau: f64, dt: f64) -> Vector3<f64> {
    applied + (command - applied) * (dt / (tau + dt))
}

/// The rotors as the law models them (the rotor profile): the X mixer and each rotor's limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Actuators {
    mixer: Mixer,
    min_n: f64,
    max_n: f64,
}

impl Actuators {
    /// `None` without the rotor profile: thrust and torque are then applied as commanded.
    pub fn of(vehicle: &Vehicle) -> Option<Self> {
        let r = &vehicle.rotors;
        r.enabled.then(|| Self {
            mixer: Mixer::new(vehicle.arm_m, r.yaw_moment_per_thrust_m),
            min_n: r.thrust_min_n,
            max_n: r.thrust_max_n,
        })
    }

    /// The collective thrust the four rotors can give, N.
    fn collective(&self, thrust: f64) -> f64 {
        thrust.clamp(4.0 * self.min_n, 4.0 * self.max_n)
    }

    /// The torque to command with `thrust`, and the torque the rotors then give. Yaw, the
    /// weakest axis (reaction torque, not lift), gives way first: it is scaled back until every
    /// rotor is within its limits, so roll and pitch keep their authority. What is still beyond
    /// the limits the plant clips rotor by rotor, and so does this model.
    fn allocate(&self, thrust: f64, torque: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
        let tilt = Vector3::new(torque.x, torque.y, 0.0);
        let base = self.mixer.thrusts(thrust, &tilt);
        let yaw = self.mixer.thrusts(0.0, &(Vector3::z() * torque.z));
        let scale = (0..4).fold(1.0f64, |s, i| {
            let room = if yaw[i] > 0.0 {
                self.max_n - base[i]
            } else {
                self.min_n - base[i]
            };
            if yaw[i] == 0.0 {
                s
            } else {
                s.min((room / yaw[i]).max(0.0))
            }
        });
        let command = Vector3::new(torque.x, torque.y, torque.z * scale);
        let rotors = self
            .mixer
            .thrusts(thrust, &command)
            .map(|f| f.clamp(self.min_n, self.max_n));
        (command, self.mixer.wrench(&rotors).1)
    }
}

/// The measured acceleration (a filtered derivative) and the command that caused it (the
/// same filter), side by side.
struct Increment {
    previous: Option<Vector3<f64>>,
    measured: Butterworth2,
    applied: Vector3<f64>,
    command: Butterworth2,
}

impl Increment {
    fn new(cutoff_hz: f64, command: Vector3<f64>) -> Self {
        Self {
            previous: None,
            measured: Butterworth2::new(cutoff_hz, Vector3::zeros()),
            applied: command,
            command: Butterworth2::new(cutoff_hz, command),
        }
    }

    /// `(acceleration, command)` filtered, from the rate `x` now (differentiated, unless the
    /// acceleration is `measured`) and the command `last` that acted since the previous step.
    fn step(
        &mut self,
        x: Vector3<f64>,
        measured: Option<Vector3<f64>>,
        last: Vector3<f64>,
        tau: f64,
        dt: f64,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let derivative = self.previous.map_or(Vector3::zeros(), |p| (x - p) / dt);
        let raw = measured.unwrap_or(derivative);
        self.previous = Some(x);
        self.applied = lag(self.applied, last, tau, dt);
        (
            self.measured.step(raw, dt),
            self.command.step(self.applied, dt),
        )
    }
}

pub struct IndiPosition {
    gains: IndiGains,
    actuators: Option<Actuators>,
    increment: Increment,
    /// The specific thrust vector last commanded along the body axis it acted on, m/s².
    last: Option<Vector3<f64>>,
    flat: FlatRate,
}

impl IndiPosition {
    pub fn new(gains: &IndiGains, actuators: Option<Actuators>) -> Self {
        Self {
            gains: gains.clone(),
            actuators,
            increment: Increment::new(gains.filter_cutoff_hz, Vector3::zeros()),
            last: None,
            flat: FlatRate::default(),
        }
    }
}

impl crate::PositionLaw for IndiPosition {
    fn step(&mut self, state: &State, r: &Reference, model: &Model, dt: f64) -> PositionOutput {
        let g = &self.gains;
        let hover = Vector3::z() * model.gravity;
        if self.last.is_none() {
            // Start as if hovering: no filter transient at take-over.
            self.increment = Increment::new(g.filter_cutoff_hz, hover);
        }
        let last = self.last.unwrap_or(hover);
        // The accelerometer, when there is one: a velocity fix is too slow and too late to
        // differentiate (GNSS: 7 Hz, 110 ms).
        let (a_f, u_f) = self.increment.step(
            state.v,
            state.acceleration,
            last,
            g.actuator_time_constant_s,
            dt,
        );
        let (kp, kd) = (Vector3::from(g.position_kp), Vector3::from(g.position_kd));
        let nu = r.a + kp.component_mul(&(r.p - state.p)) + kd.component_mul(&(r.v - state.v));
        let u = u_f + (nu - a_f);
        let (q_d, thrust) = desired_attitude(&u, r.yaw, model.mass);
        let thrust = self.actuators.map_or(thrust, |a| a.collective(thrust));
        // The thrust acts along the body axis the vehicle has, not the one it was asked for.
        self.last = Some(state.q * Vector3::z() * (thrust / model.mass));
        // The body rate that turns the thrust axis with the reference's jerk (flatness).
        let omega_d = self.flat.step(&u, &q_d, &r.a, dt);
        PositionOutput {
            thrust,
            q_d,
            omega_d,
            accel_cmd: u,
            // What the increment cancels: the measured acceleration the thrust and gravity
            // do not explain.
            delta_hat: a_f + hover - u_f,
            sliding_surface: Vector3::zeros(),
        }
    }
}

pub struct IndiAttitude {
    gains: IndiGains,
    actuators: Option<Actuators>,
    increment: Increment,
    /// The torque the actuators were last asked to give, as they give it, N·m.
    last: Vector3<f64>,
}

impl IndiAttitude {
    pub fn new(gains: &IndiGains, actuators: Option<Actuators>) -> Self {
        Self {
            gains: gains.clone(),
            actuators,
            increment: Increment::new(gains.filter_cutoff_hz, Vector3::zeros()),
            last: Vector3::zeros(),
        }
    }
}

impl crate::AttitudeLaw for IndiAttitude {
    fn step(
        &mut self,
        state: &State,
        q_d: &UnitQuaternion<f64>,
        omega_d: &Vector3<f64>,
        thrust: f64,
        model: &Model,
        dt: f64,
    ) -> AttitudeOutput {
        let g = &self.gains;
        let (alpha_f, torque_f) =
            self.increment
                .step(state.omega, None, self.last, g.actuator_time_constant_s, dt);
        let e = angle_error(q_d, &state.q, &state.omega, omega_d);
        let (kp, kd) = (Vector3::from(g.attitude_kp), Vector3::from(g.attitude_kd));
        let nu = -kp.component_mul(&e.theta) - kd.component_mul(&e.rate);
        let wanted = torque_f + model.inertia.component_mul(&(nu - alpha_f));
        let (torque, given) = self
            .actuators
            .map_or((wanted, wanted), |a| a.allocate(thrust, &wanted));
        self.last = given;
        AttitudeOutput {
            torque,
            delta_hat: torque_f - model.inertia.component_mul(&alpha_f),
            error: e.q.imag(),
        }
    }
}

/// Incremental nonlinear dynamic inversion, modelling the rotors when their profile is on.
pub static LAW: Law = Law {
    name: "indi",
    about: "incremental nonlinear dynamic inversion for position and attitude",
    build: |g, vehicle| {
        let actuators = Actuators::of(vehicle);
        Controller {
            position: Box::new(IndiPosition::new(&g.indi, actuators)),
            attitude: Box::new(IndiAttitude::new(&g.indi, actuators)),
        }
    },
};

#[cfg(test)]
mod tests {
    use super::*;
    use crate::PositionLaw as _;
    use crate::testing::cubic_poles;
    use crate::tuning::{attitude_targets, position_targets, table_i};

    /// The tracking pair of each loop is the tuning rule's target without its slow root.
    #[test]
    fn the_gains_are_the_targets_quadratic_factor() {
        let g = IndiGains::default();
        let (ii, j) = table_i();
        let quadratic = |t: &crate::tuning::Cubic| {
            let slow = cubic_poles(t)
                .into_iter()
                .filter(|p| p.im.abs() < 1e-9)
                .min_by(|a, b| a.re.abs().total_cmp(&b.re.abs()))
                .expect("a real root")
                .re;
            // s³ + a2 s² + a1 s + a0 = (s − slow)(s² + b1 s + b0)
            let b1 = t.a2 + slow;
            (t.a1 + slow * b1, b1)
        };
        for i in 0..3 {
            let (kp, kd) = quadratic(&position_targets(&ii.position)[i]);
            assert!((kp - g.position_kp[i]).abs() < 1e-9 && (kd - g.position_kd[i]).abs() < 1e-9);
            let (kp, kd) = quadratic(&attitude_targets(&ii.attitude, &j)[i]);
            assert!((kp - g.attitude_kp[i]).abs() < 1e-9 && (kd - g.attitude_kd[i]).abs() < 1e-9);
        }
    }

    /// The rotor profile of the suite (0–2.5 N a rotor) at hover asked for 0.8 N·m of yaw
    /// (15° of heading error at the attitude gains), ten times what the rotors can twist:
    /// yaw gives way until the rotors are within their limits, roll keeps all it asked for,
    /// and the torque fed back is the one the rotors give.
    #[test]
    fn yaw_gives_way_to_the_rotor_limits_and_roll_keeps_its_authority() {
        let mut vehicle = Vehicle::default();
        vehicle.rotors.enabled = true;
        vehicle.rotors.thrust_max_n = 2.5;
        let a = Actuators::of(&vehicle).expect("rotor profile on");
        let hover = vehicle.mass_kg * vehicle.gravity_mps2;
        let wanted = Vector3::new(0.2, 0.0, 0.8);
        let (command, given) = a.allocate(hover, &wanted);
        assert_eq!((command.x, command.y), (wanted.x, wanted.y));
        assert!(
            command.z > 0.0 && command.z < 0.1 * wanted.z,
            "yaw {}",
            command.z
        );
        let rotors = a.mixer.thrusts(hover, &command);
        assert!(
            rotors.iter().all(|f| (-1e-12..=2.5 + 1e-12).contains(f)),
            "{rotors:?}"
        );
        assert!(
            rotors.iter().any(|f| (f - 2.5).abs() < 1e-9),
            "yaw not at its limit"
        );
        assert!((given - command).norm() < 1e-12);
        // Beyond what even roll alone can have: the rotors clip, and so does the model.
        let (command, given) = a.allocate(hover, &Vector3::new(5.0, 0.0, 0.0));
        let clipped = a.mixer.thrusts(hover, &command).map(|f| f.clamp(0.0, 2.5));
        assert!((given - a.mixer.wrench(&clipped).1).norm() < 1e-12 && given.x < 1.0);
    }

    /// A point mass whose thrust goes where it is asked (an ideal attitude loop), with a wrong
    /// mass, and a 2 m/s² step of disturbance at 1 s. The increment turns the disturbance into
    /// (1 − H) d, H the filter: a pulse of velocity of area d (√2/ω_c + dt) (the step response
    /// of a second-order Butterworth falls short by ∫(1 − h) = 2ζ/ω_c, plus one step of delay),
    /// which the tracking pair (ω_n = 2.5 rad/s) turns into at most that over ω_n of position.
    /// A PD alone would hold d/kp = 0.32 m.
    #[test]
    fn a_step_of_disturbance_is_rejected_within_the_filters_time() {
        let g = IndiGains::default();
        let mut law = IndiPosition::new(&g, None);
        let (m, dt, grav) = (0.65, 1e-3, 9.81);
        let believed = Model {
            mass: 0.8 * m,
            inertia: Vector3::repeat(0.01),
            gravity: grav,
        };
        let d = Vector3::new(2.0, 0.0, 0.0);
        let (mut p, mut v) = (Vector3::zeros(), Vector3::zeros());
        let r = Reference {
            p: Vector3::zeros(),
            v: Vector3::zeros(),
            a: Vector3::zeros(),
            yaw: 0.0,
        };
        let (mut peak, mut late): (f64, f64) = (0.0, 0.0);
        let mut q = UnitQuaternion::identity();
        for k in 0..8000 {
            let t = k as f64 * dt;
            let out = law.step(
                &State {
                    p,
                    v,
                    q,
                    omega: Vector3::zeros(),
                    acceleration: None,
                },
                &r,
                &believed,
                dt,
            );
            q = out.q_d;
            let dist = if t >= 1.0 { d } else { Vector3::zeros() };
            let a = q * Vector3::z() * (out.thrust / m) - Vector3::z() * grav + dist;
            v += a * dt;
            p += v * dt;
            if t > 1.0 {
                peak = peak.max(p.norm());
            }
            if t > 6.0 {
                late = late.max(p.norm());
            }
        }
        let omega_c = std::f64::consts::TAU * g.filter_cutoff_hz;
        let bound = d.norm() * (std::f64::consts::SQRT_2 / omega_c + dt) / 2.499;
        assert!(peak < bound, "peak {peak} m, bound {bound} m");
        assert!(late < 1e-4, "still {late} m off after 5 s");
    }
}
