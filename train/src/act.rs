//! What an observation and an action mean, apart from any batch. An env observes and acts
//! through these, and so does a graph node flying a trained policy (`skyloop.fly` in Python):
//! the policy sees the same numbers and its actions become the same commands, bit for bit, in
//! the env, in the lockstep graph and over a HIL link.

use nalgebra::Vector3;
use skyloop_control::node::{AttitudeInput, AttitudeNode, PositionInput, PositionNode};
use skyloop_runtime::node::{Clock, Node};
use skyloop_types::convert::{arr3, arr4, quat, quat_from_euler_zyx, vec3};
use skyloop_types::{
    ActionKind, ActuatorCommand, AttitudeSetpoint, Measurement, Observe, Reference, VehicleState,
    source,
};

use crate::Ground;

/// One tick's view of the vehicle: what an observation is made of and what a law reads.
#[derive(Debug, Clone, Copy)]
pub struct View<'a> {
    pub state: &'a VehicleState,
    /// With sensors on, the tick's measurement.
    pub measured: Option<&'a Measurement>,
    pub reference: &'a Reference,
    /// The wind at the vehicle (observed with `train.observe_wind`).
    pub wind: [f64; 3],
}

/// The observation of `view` (docs/training.md, "Observations"), written into `obs`.
pub fn observe(g: &Ground, view: &View<'_>, obs: &mut [f32]) {
    let (p, v, q, omega) = match (g.cfg.train.observe, view.measured) {
        (Observe::Measurement, Some(m)) => (m.p, m.v, m.q, m.omega),
        _ => {
            let s = view.state;
            (s.p, s.v, s.q, s.omega)
        }
    };
    let r = quat(q).to_rotation_matrix();
    let mut at = 0;
    let mut put = |x: f64| {
        obs[at] = x as f32;
        at += 1;
    };
    for (x, r) in p
        .iter()
        .zip(view.reference.p)
        .chain(v.iter().zip(view.reference.v))
    {
        put(x - r);
    }
    for i in 0..3 {
        for j in 0..3 {
            put(r.matrix()[(i, j)]);
        }
    }
    omega.iter().for_each(|x| put(*x));
    if g.cfg.train.observe_wind {
        view.wind.iter().for_each(|x| put(*x));
    }
}

/// An action's way to the vehicle: the built-in law's controllers it flies through (for the
/// attitude, position and residual actions), which keep their state from tick to tick.
pub struct Controls {
    laws: Option<(PositionNode, AttitudeNode)>,
}

impl Controls {
    pub fn new(g: &Ground) -> Self {
        Self {
            laws: (g.cfg.train.action != ActionKind::ThrustTorque)
                .then(|| skyloop_control::node::controller_nodes(&g.cfg, g.law)),
        }
    }

    /// The attitude setpoint an `attitude` or `position` action asks for at tick `tick` (the
    /// latter through the law's position controller, which must then see every tick); `None`
    /// for the actions that are not flown through a setpoint.
    pub fn setpoint(
        &mut self,
        g: &Ground,
        tick: u64,
        view: &View<'_>,
        action: &[f32],
    ) -> Option<AttitudeSetpoint> {
        let a = |i: usize| f64::from(action[i]).clamp(-1.0, 1.0);
        let t = &g.cfg.train;
        let clock = Clock::tick(tick, g.dt);
        match t.action {
            ActionKind::Attitude => {
                let tilt = t.max_tilt_deg.to_radians();
                let q = quat_from_euler_zyx(a(0) * tilt, a(1) * tilt, a(2) * std::f64::consts::PI);
                Some(AttitudeSetpoint {
                    header: clock.header(source::POSITION),
                    q_d: arr4(&q),
                    thrust: g.thrust(a(3)).max(0.0),
                    omega_d: [0.0; 3],
                })
            }
            ActionKind::Position => {
                let offset = Vector3::new(a(0), a(1), a(2)) * t.position_span_m;
                let reference = Reference {
                    p: arr3(&(vec3(view.reference.p) + offset)),
                    ..*view.reference
                };
                Some(self.position(&clock, view, reference))
            }
            ActionKind::ThrustTorque | ActionKind::Residual => None,
        }
    }

    /// The actuator command of tick `tick` for `action`.
    pub fn command(
        &mut self,
        g: &Ground,
        tick: u64,
        view: &View<'_>,
        action: &[f32],
    ) -> ActuatorCommand {
        let a = |i: usize| f64::from(action[i]).clamp(-1.0, 1.0);
        let t = &g.cfg.train;
        let clock = Clock::tick(tick, g.dt);
        if let Some(sp) = self.setpoint(g, tick, view, action) {
            return self.attitude(&clock, view, sp);
        }
        match t.action {
            ActionKind::Residual => {
                let sp = self.position(&clock, view, *view.reference);
                let mut cmd = self.attitude(&clock, view, sp);
                let f = t.residual_fraction;
                cmd.thrust += a(0) * f * g.hover_thrust;
                for i in 0..3 {
                    cmd.torque[i] += a(i + 1) * f * t.max_torque_nm[i];
                }
                cmd
            }
            _ => ActuatorCommand {
                thrust: g.thrust(a(0)).max(0.0),
                torque: [0, 1, 2].map(|i| a(i + 1) * t.max_torque_nm[i]),
                ..Default::default()
            },
        }
    }

    fn laws(&mut self) -> &mut (PositionNode, AttitudeNode) {
        self.laws
            .as_mut()
            .expect("the actions flown through the law have its controllers")
    }

    fn position(
        &mut self,
        clock: &Clock,
        view: &View<'_>,
        reference: Reference,
    ) -> AttitudeSetpoint {
        let input = PositionInput {
            state: *view.state,
            measured: view.measured.copied(),
            reference: Some(reference),
        };
        self.laws().0.step(clock, &input).0
    }

    fn attitude(
        &mut self,
        clock: &Clock,
        view: &View<'_>,
        sp: AttitudeSetpoint,
    ) -> ActuatorCommand {
        let input = AttitudeInput {
            state: *view.state,
            measured: view.measured.copied(),
            setpoint: Some(sp),
        };
        self.laws().1.step(clock, &input).0
    }
}
