//! A position law of your own, in Rust, without forking skyloop: this crate implements
//! [`PositionLaw`] and runs it in the built-in position node's shell
//! ([`run_position_law`]: the same estimator, rate, believed model and output checks as the
//! built-in node, and the whole node contract). The law here is the built-in cascaded PID's
//! position half written out again, so that the test that flies it can ask for the built-in's
//! final state hash, bit for bit; put your own arithmetic in its place.
//!
//! ```toml
//! controller = "pid"          # the attitude node flies PID's attitude half
//! [[nodes]]
//! role = "position"           # in the built-in position node's place, with its ports
//! exec = "target/release/my-position-law"
//! ```

use nalgebra::Vector3;
use skyloop_control::process::run_position_law;
use skyloop_control::reference_attitude::desired_attitude;
use skyloop_control::{Model, PositionLaw, PositionOutput, Reference, State};
use skyloop_types::PidGains;

/// Position P → velocity PID with acceleration feed-forward.
struct MyPid {
    gains: PidGains,
    integral: Vector3<f64>,
    /// The last velocity error, for its backward difference (none on the first step).
    last_e_v: Option<Vector3<f64>>,
}

impl PositionLaw for MyPid {
    fn step(&mut self, state: &State, r: &Reference, model: &Model, dt: f64) -> PositionOutput {
        let g = &self.gains;
        let gain = Vector3::from;
        let e_v = state.v - (r.v - gain(g.position_p).component_mul(&(state.p - r.p)));
        let e_v_dot = match self.last_e_v.replace(e_v) {
            Some(prev) if dt > 0.0 => (e_v - prev) / dt,
            _ => Vector3::zeros(),
        };
        let integral_term = gain(g.velocity_i).component_mul(&self.integral);
        let u_p = Vector3::z() * model.gravity + r.a
            - gain(g.velocity_p).component_mul(&e_v)
            - integral_term
            - gain(g.velocity_d).component_mul(&e_v_dot);
        self.integral += e_v * dt;
        let (q_d, thrust) = desired_attitude(&u_p, r.yaw, model.mass);
        PositionOutput {
            thrust,
            q_d,
            omega_d: Vector3::zeros(),
            accel_cmd: u_p,
            // The integral term is the law's estimate of the disturbance.
            delta_hat: integral_term,
            sliding_surface: Vector3::zeros(),
        }
    }
}

fn main() -> anyhow::Result<()> {
    run_position_law(|config| {
        Box::new(MyPid {
            gains: config.controllers.pid.clone(),
            integral: Vector3::zeros(),
            last_e_v: None,
        })
    })
}
