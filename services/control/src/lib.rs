//! Control laws: the paper's I&I-BSMC position law (eqs 25–27), the reference attitude
//! (eqs 28–31), the quaternion I&I attitude law (eqs 47–49), and the baselines.
//!
//! Every law is a pure struct with `step(inputs, dt) -> outputs` and touches no IPC. The
//! position and attitude nodes ([`node`]) put the laws behind their samples; [`process`] puts
//! the nodes behind shared memory.
//! A controller is a position law (state and reference to thrust and desired attitude)
//! paired with an attitude law (state and desired attitude to torque).

#![forbid(unsafe_code)]

pub mod attitude_filter;
pub mod baselines;
pub mod estimator;
pub mod failsafe;
pub mod filter;
pub mod ii_attitude;
pub mod iibsmc;
pub mod indi;
pub mod laws;
pub mod node;
pub mod process;
pub mod quat;
pub mod reference_attitude;
#[cfg(test)]
pub(crate) mod testing;
pub mod tuning;

use nalgebra::{UnitQuaternion, Vector3};
use skyloop_types::{Controllers, Vehicle};

/// What a controller believes about the vehicle. It can differ from the plant's truth
/// (the scenario's wrong parameters from t = 15 s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Model {
    pub mass: f64,
    /// Principal inertia diag(J), kg·m².
    pub inertia: Vector3<f64>,
    pub gravity: f64,
}

/// The vehicle state as the controllers see it: the rigid body's exact state with the sensor
/// stage off, what the sensors give with it on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State {
    pub p: Vector3<f64>,
    pub v: Vector3<f64>,
    /// Body to world.
    pub q: UnitQuaternion<f64>,
    /// Body frame.
    pub omega: Vector3<f64>,
    /// Linear acceleration from the accelerometer, world frame, m/s² (the estimator's bias
    /// taken out); `None` without sensors, where a law that needs it differentiates `v`.
    pub acceleration: Option<Vector3<f64>>,
}

/// Position reference with feed-forward.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference {
    pub p: Vector3<f64>,
    pub v: Vector3<f64>,
    pub a: Vector3<f64>,
    pub yaw: f64,
}

/// Output of a position law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionOutput {
    /// Collective thrust U_T, N.
    pub thrust: f64,
    /// Desired attitude q_d.
    pub q_d: UnitQuaternion<f64>,
    /// Desired body rate (zero for laws that follow Remark 4.5).
    pub omega_d: Vector3<f64>,
    /// Commanded acceleration u_p (thrust direction times U_T / m̂), m/s².
    pub accel_cmd: Vector3<f64>,
    /// Disturbance estimate Δ̂_T, or the law's integral/adaptive term, m/s².
    pub delta_hat: Vector3<f64>,
    /// Sliding surface s (zero for laws without one).
    pub sliding_surface: Vector3<f64>,
}

/// Output of an attitude law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeOutput {
    /// Body torque Γ, N·m.
    pub torque: Vector3<f64>,
    /// Disturbance estimate Δ̂_R, or the law's integral/adaptive term, N·m.
    pub delta_hat: Vector3<f64>,
    /// Attitude error q̃_v (hemisphere-corrected).
    pub error: Vector3<f64>,
}

/// The outer loop of a controller: from the state and the reference to the thrust and the
/// desired attitude (the paper's eqs 25–31 for I&I-BSMC). A law keeps its own integral or
/// estimator states; `model` is what it believes of the vehicle now (it may be wrong, as in the
/// scenario from 15 s), `dt` the time since its last step, s.
pub trait PositionLaw: Send {
    fn step(
        &mut self,
        state: &State,
        reference: &Reference,
        model: &Model,
        dt: f64,
    ) -> PositionOutput;
}

/// The inner loop: from the state and the desired attitude and body rate to the body torque
/// (eqs 47–49 for the I&I attitude law). `thrust` is the collective thrust that goes out with
/// the torque, N, for a law that models how its actuators share it out (INDI). Same conventions
/// as [`PositionLaw`]; quaternions rotate body to world and rates are in the body frame.
pub trait AttitudeLaw: Send {
    fn step(
        &mut self,
        state: &State,
        q_d: &UnitQuaternion<f64>,
        omega_d: &Vector3<f64>,
        thrust: f64,
        model: &Model,
        dt: f64,
    ) -> AttitudeOutput;
}

/// A full controller: position law and attitude law.
pub struct Controller {
    pub position: Box<dyn PositionLaw>,
    pub attitude: Box<dyn AttitudeLaw>,
}

/// A controller by name: how to build its position and attitude laws from the gains.
pub struct Law {
    /// The name it is chosen by (`--controller`, `controller = ...`, `axes.controller`).
    pub name: &'static str,
    /// One line on what it is, for `--help` and docs.
    pub about: &'static str,
    /// Its laws with their gains from `[controllers]`, for `vehicle` (INDI models its rotors
    /// when the rotor profile is on).
    pub build: fn(&Controllers, &Vehicle) -> Controller,
}

impl Law {
    pub fn build(&self, gains: &Controllers, vehicle: &Vehicle) -> Controller {
        (self.build)(gains, vehicle)
    }
}

impl std::fmt::Display for Law {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name)
    }
}

impl std::fmt::Debug for Law {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name)
    }
}

/// Laws are told apart by name ([`laws::ALL`]'s test keeps names unique).
impl PartialEq for Law {
    fn eq(&self, other: &Self) -> bool {
        self.name == other.name
    }
}
impl Eq for Law {}
