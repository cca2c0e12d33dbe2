//! Guidance: what the mission flies once a ground station has a say. By default it is the
//! configured [`Mission`]; accepted commands (go to, hold, land, switch trajectory, resume,
//! arm) change the plan. Every change of plan starts with a [`Transfer`]: a quintic per axis
//! from the reference's current position, velocity and acceleration to those of the new
//! target, so the controllers' feed-forward never sees a step, whatever the command.
//!
//! The gateway has checked each command against the limits before it gets here; guidance
//! only flies it. Still pure: a function of the commands and the time.

use nalgebra::Vector3;
use skyloop_types::{CommandLimits, GuidanceCommand, MissionParams, Trajectory, command_kind};

use crate::{Mission, ReferencePoint};

/// The quintic polynomial's peak speed over its average: a transfer of distance d at cruise
/// speed v takes `PEAK_OVER_MEAN · d / v`, so that it never exceeds v on the way.
const PEAK_OVER_MEAN: f64 = 1.875;

/// A quintic from (p0, v0, a0) to (p1, v1, a1) in time `T`, per axis, plus heading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transfer {
    t0: f64,
    duration: f64,
    /// Coefficients c0..c5 of x, y, z and yaw.
    c: [[f64; 6]; 4],
}

impl Transfer {
    /// From `from` at time `t0` to `to`, in `duration` seconds.
    pub fn new(t0: f64, duration: f64, from: &ReferencePoint, to: &ReferencePoint) -> Self {
        // The heading turns the short way round.
        let yaw1 = from.yaw + wrap_angle(to.yaw - from.yaw);
        let axis = |i: usize| match i {
            3 => coefficients(duration, [from.yaw, 0.0, 0.0], [yaw1, 0.0, 0.0]),
            i => coefficients(
                duration,
                [from.p[i], from.v[i], from.a[i]],
                [to.p[i], to.v[i], to.a[i]],
            ),
        };
        Self {
            t0,
            duration,
            c: [axis(0), axis(1), axis(2), axis(3)],
        }
    }

    pub fn end(&self) -> f64 {
        self.t0 + self.duration
    }

    pub fn at(&self, t: f64) -> ReferencePoint {
        let tau = (t - self.t0).clamp(0.0, self.duration);
        let [x, y, z, yaw] = self.c.map(|c| eval(&c, tau));
        ReferencePoint {
            p: Vector3::new(x[0], y[0], z[0]),
            v: Vector3::new(x[1], y[1], z[1]),
            a: Vector3::new(x[2], y[2], z[2]),
            yaw: wrap_angle(yaw[0]),
        }
    }
}

/// The quintic meeting position, velocity and acceleration at both ends.
fn coefficients(t: f64, [p0, v0, a0]: [f64; 3], [p1, v1, a1]: [f64; 3]) -> [f64; 6] {
    let (t2, t3) = (t * t, t * t * t);
    let dp = p1 - p0;
    [
        p0,
        v0,
        a0 / 2.0,
        (20.0 * dp - (8.0 * v1 + 12.0 * v0) * t - (3.0 * a0 - a1) * t2) / (2.0 * t3),
        (-30.0 * dp + (14.0 * v1 + 16.0 * v0) * t + (3.0 * a0 - 2.0 * a1) * t2) / (2.0 * t3 * t),
        (12.0 * dp - 6.0 * (v1 + v0) * t - (a0 - a1) * t2) / (2.0 * t3 * t2),
    ]
}

/// Value, first and second derivative of the polynomial `c` at `tau`.
fn eval(c: &[f64; 6], tau: f64) -> [f64; 3] {
    let p = c.iter().rev().fold(0.0, |acc, k| acc * tau + k);
    let v = (1..6).rev().fold(0.0, |acc, i| acc * tau + i as f64 * c[i]);
    let a = (2..6)
        .rev()
        .fold(0.0, |acc, i| acc * tau + (i * (i - 1)) as f64 * c[i]);
    [p, v, a]
}

/// Angle in (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let w = a.rem_euclid(std::f64::consts::TAU);
    if w > std::f64::consts::PI {
        w - std::f64::consts::TAU
    } else {
        w
    }
}

/// Where a plan ends up.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Goal {
    /// Stay at a point; `landed` once a landing has ended there.
    Point {
        p: Vector3<f64>,
        yaw: f64,
        landed: bool,
    },
    /// Follow the mission with mission time `t - offset`.
    Mission { offset: f64 },
}

/// What guidance flies now.
#[derive(Debug, Clone, Copy, PartialEq)]
// One plan per mission node, replaced a few times a flight: boxing the transfer buys nothing.
#[allow(clippy::large_enum_variant)]
enum Plan {
    Transfer {
        transfer: Transfer,
        then: Goal,
    },
    /// A transfer, then a second one from where the first ends (a return: home at the same
    /// height, then down).
    TwoLegs {
        first: Transfer,
        second: Transfer,
        then: Goal,
    },
    Steady(Goal),
}

/// The reference trajectory under remote command.
#[derive(Debug, Clone)]
pub struct Guidance {
    params: MissionParams,
    limits: CommandLimits,
    mission: Mission,
    plan: Plan,
    /// What a `resume` returns to: the goal before the last hold or landing.
    before_hold: Option<Goal>,
    /// Mission time at which the mission was last left.
    mission_tau: f64,
    armed: bool,
}

/// A command guidance did not fly, and why (the gateway's checks make this rare).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GuidanceError {
    #[error("unknown command kind {0}")]
    UnknownKind(u32),
    #[error("unknown trajectory code {0}")]
    UnknownTrajectory(u32),
    #[error("nothing to resume: no hold or landing since the last plan")]
    NothingToResume,
}

impl Guidance {
    /// Flies `params`' mission, armed, until told otherwise; or, with `params.start_landed`,
    /// waits disarmed on the ground at the hover point.
    pub fn new(params: &MissionParams, limits: &CommandLimits) -> Self {
        let plan = if params.start_landed {
            Plan::Steady(Goal::Point {
                p: Vector3::from(params.hover_position_m),
                yaw: params.yaw_rad,
                landed: true,
            })
        } else {
            Plan::Steady(Goal::Mission { offset: 0.0 })
        };
        Self {
            params: params.clone(),
            limits: limits.clone(),
            mission: Mission::new(params),
            plan,
            before_hold: None,
            mission_tau: 0.0,
            armed: !params.start_landed,
        }
    }

    pub fn armed(&self) -> bool {
        self.armed
    }

    /// True once a landing has ended.
    pub fn landed(&self) -> bool {
        matches!(self.plan, Plan::Steady(Goal::Point { landed: true, .. }))
    }

    /// The reference at time `t` (never earlier than the last command).
    pub fn reference(&self, t: f64) -> ReferencePoint {
        match self.plan {
            Plan::Transfer { transfer, .. } if t < transfer.end() => transfer.at(t),
            Plan::TwoLegs { first, .. } if t < first.end() => first.at(t),
            Plan::TwoLegs { second, .. } if t < second.end() => second.at(t),
            Plan::Transfer { then, .. } | Plan::TwoLegs { then, .. } | Plan::Steady(then) => {
                self.goal_at(&then, t)
            }
        }
    }

    fn goal_at(&self, goal: &Goal, t: f64) -> ReferencePoint {
        match *goal {
            Goal::Point { p, yaw, .. } => ReferencePoint {
                p,
                v: Vector3::zeros(),
                a: Vector3::zeros(),
                yaw,
            },
            Goal::Mission { offset } => self.mission.reference(t - offset),
        }
    }

    /// Settles a finished transfer into its goal, so the plan reads what is flown.
    fn settle(&mut self, t: f64) {
        if let Plan::TwoLegs {
            first,
            second,
            then,
        } = self.plan
            && t >= first.end()
        {
            self.plan = Plan::Transfer {
                transfer: second,
                then,
            };
        }
        if let Plan::Transfer { transfer, then } = self.plan
            && t >= transfer.end()
        {
            self.plan = Plan::Steady(then);
        }
    }

    /// The goal being flown or flown towards.
    fn goal(&self) -> Goal {
        match self.plan {
            Plan::Transfer { then, .. } | Plan::TwoLegs { then, .. } | Plan::Steady(then) => then,
        }
    }

    /// Remembers the mission time when the mission is left, so it can be rejoined there.
    fn leave(&mut self, t: f64) {
        if let Goal::Mission { offset } = self.goal() {
            self.mission_tau = t - offset;
        }
    }

    /// A transfer from `from` (the reference at `t` before the change) to `target`, then `then`.
    fn transfer_to(
        &mut self,
        t: f64,
        from: &ReferencePoint,
        target: &ReferencePoint,
        speed: f64,
        then: impl FnOnce(&Transfer) -> Goal,
    ) {
        let transfer = self.transfer(t, from, target, speed);
        self.plan = Plan::Transfer {
            transfer,
            then: then(&transfer),
        };
    }

    /// From `from` at `t` to `target` at `speed`, never shorter than the configured minimum.
    fn transfer(
        &self,
        t: f64,
        from: &ReferencePoint,
        target: &ReferencePoint,
        speed: f64,
    ) -> Transfer {
        let distance = (target.p - from.p).norm();
        let duration = (PEAK_OVER_MEAN * distance / speed).max(self.limits.transfer_min_s);
        Transfer::new(t, duration, from, target)
    }

    /// Return to launch: above home (the world origin) at the height of `here`, then down to
    /// the ground there at the landing speed.
    fn return_to_launch(&mut self, t: f64, here: &ReferencePoint) {
        let above = Goal::Point {
            p: Vector3::new(0.0, 0.0, here.p.z),
            yaw: here.yaw,
            landed: false,
        };
        let first = self.transfer(
            t,
            here,
            &self.goal_at(&above, t),
            self.limits.transfer_speed_mps,
        );
        let ground = Goal::Point {
            p: Vector3::new(0.0, 0.0, self.limits.ground_z_m),
            yaw: here.yaw,
            landed: true,
        };
        let second = self.transfer(
            first.end(),
            &first.at(first.end()),
            &self.goal_at(&ground, t),
            self.limits.land_speed_mps,
        );
        self.plan = Plan::TwoLegs {
            first,
            second,
            then: ground,
        };
    }

    fn go_to(
        &mut self,
        t: f64,
        from: &ReferencePoint,
        p: Vector3<f64>,
        yaw: f64,
        landed: bool,
        speed: f64,
    ) {
        let goal = Goal::Point { p, yaw, landed };
        self.transfer_to(t, from, &self.goal_at(&goal, t), speed, |_| goal);
    }

    /// Joins the mission at mission time `tau`: the transfer ends where the mission is then.
    fn join_mission(&mut self, t: f64, from: &ReferencePoint, tau: f64) {
        let target = self.mission.reference(tau);
        self.transfer_to(t, from, &target, self.limits.transfer_speed_mps, |tr| {
            Goal::Mission {
                offset: tr.end() - tau,
            }
        });
    }

    /// Flies an accepted command from time `t` on.
    pub fn apply(&mut self, cmd: &GuidanceCommand, t: f64) -> Result<(), GuidanceError> {
        self.settle(t);
        let speed = self.limits.transfer_speed_mps;
        let here = self.reference(t);
        let on_mission = matches!(self.goal(), Goal::Mission { .. });
        match cmd.kind {
            command_kind::GOTO | command_kind::TAKEOFF => {
                self.leave(t);
                self.go_to(t, &here, Vector3::from(cmd.p), cmd.yaw, false, speed);
            }
            command_kind::RTL => {
                if !self.landed() {
                    self.before_hold = Some(self.goal());
                }
                self.leave(t);
                self.return_to_launch(t, &here);
            }
            command_kind::TRAJECTORY => {
                let trajectory = Trajectory::from_code(cmd.trajectory)
                    .ok_or(GuidanceError::UnknownTrajectory(cmd.trajectory))?;
                self.mission = Mission::new(&switched_params(&self.params, trajectory, &here));
                self.before_hold = None;
                self.join_mission(t, &here, 0.0);
            }
            command_kind::HOLD => {
                self.before_hold = Some(self.goal());
                self.leave(t);
                self.go_to(t, &here, here.p, here.yaw, false, speed);
            }
            command_kind::LAND => {
                if !self.landed() {
                    self.before_hold = Some(self.goal());
                }
                self.leave(t);
                let ground = Vector3::new(here.p.x, here.p.y, self.limits.ground_z_m);
                self.go_to(t, &here, ground, here.yaw, true, self.limits.land_speed_mps);
            }
            // Already on the mission: nothing to change.
            command_kind::MISSION if on_mission => {}
            command_kind::MISSION => {
                self.before_hold = None;
                self.join_mission(t, &here, self.mission_tau);
            }
            command_kind::RESUME => match self
                .before_hold
                .take()
                .ok_or(GuidanceError::NothingToResume)?
            {
                Goal::Mission { .. } if on_mission => {}
                Goal::Mission { .. } => self.join_mission(t, &here, self.mission_tau),
                Goal::Point { p, yaw, landed } => {
                    self.leave(t);
                    self.go_to(
                        t,
                        &here,
                        p,
                        yaw,
                        landed,
                        if landed {
                            self.limits.land_speed_mps
                        } else {
                            speed
                        },
                    );
                }
            },
            command_kind::ARM => self.armed = cmd.armed != 0,
            other => return Err(GuidanceError::UnknownKind(other)),
        }
        Ok(())
    }
}

/// `params` switched to `trajectory`, starting at once from `here` (the gateway checks the
/// same trajectory against the geofence before it is flown).
pub fn switched_params(
    params: &MissionParams,
    trajectory: Trajectory,
    here: &ReferencePoint,
) -> MissionParams {
    MissionParams {
        trajectory,
        hover_position_m: here.p.into(),
        start_s: 0.0,
        ..params.clone()
    }
}

#[cfg(test)]
mod tests;
