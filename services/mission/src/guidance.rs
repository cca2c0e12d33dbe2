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
    Transfer { transfer: Transfer, then: Goal },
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
    /// Flies `params`' mission, armed, until told otherwise.
    pub fn new(params: &MissionParams, limits: &CommandLimits) -> Self {
        Self {
            params: params.clone(),
            limits: limits.clone(),
            mission: Mission::new(params),
            plan: Plan::Steady(Goal::Mission { offset: 0.0 }),
            before_hold: None,
            mission_tau: 0.0,
            armed: true,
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
            Plan::Transfer { then, .. } | Plan::Steady(then) => self.goal_at(&then, t),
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
        if let Plan::Transfer { transfer, then } = self.plan
            && t >= transfer.end()
        {
            self.plan = Plan::Steady(then);
        }
    }

    /// The goal being flown or flown towards.
    fn goal(&self) -> Goal {
        match self.plan {
            Plan::Transfer { then, .. } | Plan::Steady(then) => then,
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
        let distance = (target.p - from.p).norm();
        let duration = (PEAK_OVER_MEAN * distance / speed).max(self.limits.transfer_min_s);
        let transfer = Transfer::new(t, duration, from, target);
        self.plan = Plan::Transfer {
            transfer,
            then: then(&transfer),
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
            command_kind::GOTO => {
                self.leave(t);
                self.go_to(t, &here, Vector3::from(cmd.p), cmd.yaw, false, speed);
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
mod tests {
    use super::*;

    fn cmd(kind: u32) -> GuidanceCommand {
        GuidanceCommand {
            kind,
            ..Default::default()
        }
    }

    fn goto(p: [f64; 3], yaw: f64) -> GuidanceCommand {
        GuidanceCommand {
            kind: command_kind::GOTO,
            p,
            yaw,
            ..Default::default()
        }
    }

    fn guidance() -> Guidance {
        Guidance::new(&MissionParams::default(), &CommandLimits::default())
    }

    /// The reference is C² across a change of plan at `t`: what was flown just before equals
    /// what is flown just after (to the change over one microsecond of the smooth parts).
    fn assert_continuous(before: &ReferencePoint, after: &ReferencePoint) {
        for (a, b, what) in [
            (before.p, after.p, "p"),
            (before.v, after.v, "v"),
            (before.a, after.a, "a"),
        ] {
            assert!((a - b).norm() < 1e-9, "{what} jumps from {a:?} to {b:?}");
        }
        assert!(wrap_angle(before.yaw - after.yaw).abs() < 1e-9);
    }

    #[test]
    fn transfer_meets_both_ends() {
        let from = ReferencePoint {
            p: Vector3::new(1.0, -2.0, 3.0),
            v: Vector3::new(0.5, 0.0, -0.2),
            a: Vector3::new(0.0, 0.1, 0.0),
            yaw: 3.0,
        };
        let to = ReferencePoint {
            p: Vector3::new(4.0, 1.0, 2.0),
            v: Vector3::new(0.0, 0.3, 0.0),
            a: Vector3::zeros(),
            yaw: -3.0,
        };
        let tr = Transfer::new(10.0, 4.0, &from, &to);
        assert_continuous(&tr.at(10.0), &from);
        assert_continuous(
            &tr.at(14.0),
            &ReferencePoint {
                yaw: wrap_angle(to.yaw),
                ..to
            },
        );
        // The short way round from 3.0 to −3.0 passes through π, not through 0.
        assert!(tr.at(12.0).yaw.abs() > 3.0);
    }

    #[test]
    fn untouched_guidance_is_the_mission() {
        let g = guidance();
        let m = Mission::new(&MissionParams::default());
        for t in [0.0, 17.3, 31.0, 95.5] {
            assert_eq!(g.reference(t), m.reference(t));
        }
    }

    #[test]
    fn goto_is_smooth_reaches_the_target_and_keeps_to_the_cruise_speed() {
        let mut g = guidance();
        let t = 42.0; // on the square's first leg, moving
        let before = g.reference(t);
        g.apply(&goto([3.0, 0.0, 3.0], 0.5), t).unwrap();
        assert_continuous(&before, &g.reference(t));
        let end = t + 60.0;
        let r = g.reference(end);
        assert!((r.p - Vector3::new(3.0, 0.0, 3.0)).norm() < 1e-12 && r.v.norm() < 1e-12);
        assert!((r.yaw - 0.5).abs() < 1e-12);
        // From rest, a transfer never exceeds the cruise speed.
        let mut g = guidance();
        g.apply(&goto([5.0, 3.0, 6.0], 0.0), 1.0).unwrap();
        let vmax = (0..4000)
            .map(|i| g.reference(1.0 + i as f64 * 0.01).v.norm())
            .fold(0.0, f64::max);
        let cruise = CommandLimits::default().transfer_speed_mps;
        assert!(
            vmax <= cruise * (1.0 + 1e-9) && vmax > 0.99 * cruise,
            "{vmax}"
        );
    }

    #[test]
    fn hold_then_resume_rejoins_the_mission_where_it_was_left() {
        let mut g = guidance();
        let m = Mission::new(&MissionParams::default());
        let t_hold = 50.0;
        g.apply(&cmd(command_kind::HOLD), t_hold).unwrap();
        let held = g.reference(t_hold + 30.0);
        assert!(held.v.norm() < 1e-12, "it stops");
        assert!(
            (held.p - m.reference(t_hold).p).norm() < 2.0,
            "near where it was"
        );
        let t_resume = 100.0;
        let before = g.reference(t_resume);
        g.apply(&cmd(command_kind::RESUME), t_resume).unwrap();
        assert_continuous(&before, &g.reference(t_resume));
        // After the join the mission continues from its time at the hold.
        let Plan::Transfer { transfer, .. } = g.plan else {
            panic!("a transfer first")
        };
        let later = transfer.end() + 5.0;
        assert_eq!(g.reference(later), m.reference(t_hold + 5.0));
        assert_eq!(
            g.apply(&cmd(command_kind::RESUME), later),
            Err(GuidanceError::NothingToResume)
        );
    }

    #[test]
    fn land_ends_on_the_ground_and_mission_rejoins() {
        let mut g = guidance();
        g.apply(&cmd(command_kind::LAND), 10.0).unwrap();
        assert!(!g.landed());
        let r = g.reference(100.0);
        g.settle(100.0);
        assert!(g.landed());
        assert_eq!(r.p.z, CommandLimits::default().ground_z_m);
        assert_eq!((r.p.x, r.p.y), (1.0, -1.0));
        g.apply(
            &GuidanceCommand {
                kind: command_kind::ARM,
                armed: 0,
                ..Default::default()
            },
            100.0,
        )
        .unwrap();
        assert!(!g.armed());
        g.apply(
            &GuidanceCommand {
                kind: command_kind::ARM,
                armed: 1,
                ..Default::default()
            },
            101.0,
        )
        .unwrap();
        assert!(g.armed());
        let before = g.reference(102.0);
        g.apply(&cmd(command_kind::MISSION), 102.0).unwrap();
        assert_continuous(&before, &g.reference(102.0));
        // Rejoined at the mission time of the landing (10 s), after the transfer.
        let offset = 102.0 + transfer_len(&g) - 10.0;
        assert_eq!(
            g.reference(200.0),
            Mission::new(&MissionParams::default()).reference(200.0 - offset)
        );
    }

    fn transfer_len(g: &Guidance) -> f64 {
        match g.plan {
            Plan::Transfer { transfer, .. } => transfer.duration,
            Plan::Steady(_) => 0.0,
        }
    }

    #[test]
    fn trajectory_switch_is_smooth_and_flies_the_new_curve() {
        let mut g = guidance();
        let t = 45.0;
        let here = g.reference(t);
        let before = here;
        g.apply(
            &GuidanceCommand {
                kind: command_kind::TRAJECTORY,
                trajectory: Trajectory::Circle.code(),
                ..Default::default()
            },
            t,
        )
        .unwrap();
        assert_continuous(&before, &g.reference(t));
        let circle = Mission::new(&switched_params(
            &MissionParams::default(),
            Trajectory::Circle,
            &here,
        ));
        let end = t + transfer_len(&g);
        assert_eq!(g.reference(end + 7.0), circle.reference(7.0));
        assert_eq!(
            g.apply(
                &GuidanceCommand {
                    kind: command_kind::TRAJECTORY,
                    trajectory: 99,
                    ..Default::default()
                },
                end
            ),
            Err(GuidanceError::UnknownTrajectory(99))
        );
        assert_eq!(g.apply(&cmd(42), end), Err(GuidanceError::UnknownKind(42)));
    }
}
