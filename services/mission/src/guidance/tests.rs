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
        Plan::TwoLegs { first, second, .. } => first.duration + second.duration,
        Plan::Steady(_) => 0.0,
    }
}

#[test]
fn a_landed_start_waits_disarmed_on_the_ground_then_takes_off_straight_up() {
    let params = MissionParams {
        hover_position_m: [0.0, 0.0, 0.0],
        start_landed: true,
        ..Default::default()
    };
    let mut g = Guidance::new(&params, &CommandLimits::default());
    assert!(!g.armed() && g.landed());
    assert_eq!(g.reference(50.0).p, Vector3::zeros());
    g.apply(&cmd_armed(1), 1.0).unwrap();
    g.apply(
        &GuidanceCommand {
            kind: command_kind::TAKEOFF,
            p: [0.0, 0.0, 2.5],
            ..Default::default()
        },
        2.0,
    )
    .unwrap();
    assert!(!g.landed());
    // Straight up: no horizontal motion on the way.
    for i in 0..100 {
        let r = g.reference(2.0 + 0.1 * i as f64);
        assert!(r.p.x.abs() < 1e-12 && r.p.y.abs() < 1e-12, "{r:?}");
    }
    assert!((g.reference(30.0).p - Vector3::new(0.0, 0.0, 2.5)).norm() < 1e-12);
}

fn cmd_armed(armed: u32) -> GuidanceCommand {
    GuidanceCommand {
        kind: command_kind::ARM,
        armed,
        ..Default::default()
    }
}

#[test]
fn return_to_launch_flies_home_at_its_height_then_lands_there() {
    let mut g = guidance();
    g.apply(&goto([4.0, 3.0, 3.0], 0.2), 1.0).unwrap();
    let t = 30.0;
    let before = g.reference(t);
    g.apply(&cmd(command_kind::RTL), t).unwrap();
    assert_continuous(&before, &g.reference(t));
    let Plan::TwoLegs { first, second, .. } = g.plan else {
        panic!("two legs")
    };
    // Level on the way home: the height is kept until above home.
    for i in 0..=100 {
        let r = g.reference(t + first.duration * i as f64 / 100.0);
        assert!((r.p.z - 3.0).abs() < 1e-9, "{r:?}");
    }
    let above = g.reference(first.end());
    assert!((above.p - Vector3::new(0.0, 0.0, 3.0)).norm() < 1e-9);
    // Then straight down at the landing speed, landed at the end.
    let mid = g.reference(first.end() + second.duration / 2.0);
    assert!(mid.p.x.abs() < 1e-9 && mid.p.y.abs() < 1e-9);
    let end = second.end();
    g.settle(end + 1.0);
    assert!(g.landed());
    assert_eq!(
        g.reference(end + 1.0).p,
        Vector3::new(0.0, 0.0, CommandLimits::default().ground_z_m)
    );
    // A resume returns to where it was before the return.
    g.apply(&cmd(command_kind::RESUME), end + 2.0).unwrap();
    assert!((g.reference(end + 60.0).p - Vector3::new(4.0, 3.0, 3.0)).norm() < 1e-9);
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
