//! The vehicle link over MAVLink, as both ends put it on the wire: the ground is the autopilot's
//! offboard companion computer, as a PX4 or ArduPilot board sees one.
//!
//! - Vehicle → ground, per state: ATTITUDE_QUATERNION (attitude FRD → NED, body rates FRD) and
//!   LOCAL_POSITION_NED (position and velocity), both stamped with the tick's time; the ground
//!   joins the two halves of one tick. HEARTBEAT at 1 Hz carries arming, mode and failsafe.
//! - Ground → vehicle, per setpoint: SET_ATTITUDE_TARGET (attitude, body rates, and thrust
//!   normalised to [0, 1] by the thrust curve [`ThrustCurve`]). HEARTBEAT at 1 Hz as an onboard
//!   controller; COMMAND_LONG for the mode and arming; TIMESYNC for the round trip.

use std::sync::mpsc;

use anyhow::Context as _;
use mavlink::dialects::common::*;
use mavlink::{MAVLinkV2MessageRaw, MavConnection, MavHeader, MavlinkVersion, Message as _};
use skyloop_types::{Autopilot, HilMavlink, Vehicle};

use crate::{HEARTBEAT_PERIOD_S, frames};
use skyloop_vehicle_link::{LinkSetpoint, LinkState};

/// PX4's main mode OFFBOARD, in bits 16–23 of HEARTBEAT's custom mode.
pub const PX4_OFFBOARD: u8 = 6;
/// PX4's main mode AUTO (sub mode in bits 24–31).
pub const PX4_AUTO: u8 = 4;
/// PX4's AUTO sub mode LAND: where its offboard-loss failsafe goes.
pub const PX4_AUTO_LAND: u8 = 6;
/// PX4's main mode MANUAL, where it boots.
pub const PX4_MANUAL: u8 = 1;

/// ArduCopter's GUIDED_NOGPS, its custom mode for attitude setpoints (`COPTER_MODE_GUIDED_NOGPS`
/// of the `ardupilotmega` dialect; HEARTBEAT and the commands are `common`, so the number is all
/// that dialect would add here).
pub const ARDUCOPTER_GUIDED_NOGPS: u32 = 20;

/// The mode the companion asks for, as MAV_CMD_DO_SET_MODE's (param2, param3).
pub fn offboard_request(autopilot: Autopilot) -> (f32, f32) {
    match autopilot {
        Autopilot::Px4 => (f32::from(PX4_OFFBOARD), 0.0),
        Autopilot::Ardupilot => (ARDUCOPTER_GUIDED_NOGPS as f32, 0.0),
    }
}

/// Whether a HEARTBEAT's custom mode is the mode the companion flies in.
pub fn in_offboard(autopilot: Autopilot, custom_mode: u32) -> bool {
    match autopilot {
        Autopilot::Px4 => px4_main_mode(custom_mode) == PX4_OFFBOARD,
        Autopilot::Ardupilot => custom_mode == ARDUCOPTER_GUIDED_NOGPS,
    }
}

/// HEARTBEAT's custom mode of PX4 main mode `main` and sub mode `sub`.
pub fn px4_mode(main: u8, sub: u8) -> u32 {
    (u32::from(main) << 16) | (u32::from(sub) << 24)
}

/// PX4's main mode in a custom mode.
pub fn px4_main_mode(custom_mode: u32) -> u8 {
    (custom_mode >> 16) as u8
}

/// SET_ATTITUDE_TARGET's normalised thrust `u` and the vehicle's thrust, N: thrust / full =
/// f·u² + (1 − f)·u (PX4's THR_MDL_FAC model), full = four rotors at their greatest thrust.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThrustCurve {
    pub full_n: f64,
    pub factor: f64,
}

impl ThrustCurve {
    pub fn new(vehicle: &Vehicle, link: &HilMavlink) -> Self {
        Self {
            full_n: 4.0 * vehicle.rotors.thrust_max_n,
            factor: link.thrust_model_factor,
        }
    }

    /// The thrust of a normalised command (clamped to [0, 1], as an autopilot does).
    pub fn thrust(&self, u: f64) -> f64 {
        let u = u.clamp(0.0, 1.0);
        self.full_n * (self.factor * u * u + (1.0 - self.factor) * u)
    }

    /// The normalised command for `thrust_n`, in [0, 1]: the curve's inverse.
    pub fn normalised(&self, thrust_n: f64) -> f64 {
        let r = (thrust_n / self.full_n).clamp(0.0, 1.0);
        let f = self.factor;
        if f < 1e-9 {
            r
        } else {
            // The positive root of f·u² + (1 − f)·u − r = 0.
            let b = 1.0 - f;
            (-b + (b * b + 4.0 * f * r).sqrt()) / (2.0 * f)
        }
    }
}

/// The time stamp of vehicle tick `seq`, ms since the flight began.
pub fn tick_ms(seq: u64, dt_s: f64) -> u32 {
    (seq as f64 * dt_s * 1e3).round() as u32
}

/// The vehicle tick of a time stamp: the nearest tick (the states' period is at least 1 ms,
/// which [`super::check`] holds a MAVLink link to).
pub fn tick_of_ms(ms: u32, dt_s: f64) -> u64 {
    (f64::from(ms) * 1e-3 / dt_s).round() as u64
}

/// The two messages of one state.
pub fn state_messages(s: &LinkState, dt_s: f64) -> [MavMessage; 2] {
    let time_boot_ms = tick_ms(s.seq.into(), dt_s);
    let f64s = |v: [f32; 3]| v.map(f64::from);
    let [qw, qx, qy, qz] = frames::attitude(s.q.map(f64::from)).map(|c| c as f32);
    let [rollspeed, pitchspeed, yawspeed] = frames::body(f64s(s.omega)).map(|w| w as f32);
    let [x, y, z] = frames::world(f64s(s.p)).map(|c| c as f32);
    let [vx, vy, vz] = frames::world(f64s(s.v)).map(|c| c as f32);
    [
        MavMessage::ATTITUDE_QUATERNION(ATTITUDE_QUATERNION_DATA {
            time_boot_ms,
            q1: qw,
            q2: qx,
            q3: qy,
            q4: qz,
            rollspeed,
            pitchspeed,
            yawspeed,
            ..Default::default()
        }),
        MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
            time_boot_ms,
            x,
            y,
            z,
            vx,
            vy,
            vz,
        }),
    ]
}

/// One tick's state, from its two halves as they arrive in either order. Ticks count from the
/// first state heard: an autopilot stamps with its time since boot, the emulator with the
/// flight's (from 0, so its ticks are the flight's own).
#[derive(Debug, Default)]
pub struct StateJoin {
    attitude: Option<ATTITUDE_QUATERNION_DATA>,
    position: Option<LOCAL_POSITION_NED_DATA>,
    origin_ms: Option<u32>,
}

impl StateJoin {
    /// Takes a message; returns the tick's state once both halves of the same time stamp came.
    /// A half whose partner never came (lost on the line) is replaced by the next tick's.
    pub fn take(&mut self, msg: &MavMessage, dt_s: f64) -> Option<LinkState> {
        match msg {
            MavMessage::ATTITUDE_QUATERNION(a) => self.attitude = Some(a.clone()),
            MavMessage::LOCAL_POSITION_NED(p) => self.position = Some(p.clone()),
            _ => return None,
        }
        let (Some(a), Some(p)) = (&self.attitude, &self.position) else {
            return None;
        };
        if a.time_boot_ms != p.time_boot_ms {
            return None;
        }
        let (a, p) = (self.attitude.take()?, self.position.take()?);
        let origin = *self.origin_ms.get_or_insert(a.time_boot_ms);
        let to32 = |v: [f64; 3]| v.map(|c| c as f32);
        let f64s = |v: [f32; 3]| v.map(f64::from);
        let q = frames::attitude([a.q1, a.q2, a.q3, a.q4].map(f64::from));
        Some(LinkState {
            seq: tick_of_ms(a.time_boot_ms.wrapping_sub(origin), dt_s) as u32,
            p: to32(frames::world(f64s([p.x, p.y, p.z]))),
            v: to32(frames::world(f64s([p.vx, p.vy, p.vz]))),
            q: q.map(|c| c as f32),
            omega: to32(frames::body(f64s([a.rollspeed, a.pitchspeed, a.yawspeed]))),
            ..Default::default()
        })
    }
}

impl StateJoin {
    /// The autopilot's time of tick 0, ms (0 until a state came).
    pub fn origin_ms(&self) -> u32 {
        self.origin_ms.unwrap_or(0)
    }
}

/// A setpoint as SET_ATTITUDE_TARGET for the autopilot `target`, stamped with its tick's time on
/// the autopilot's clock (tick 0 at `origin_ms`).
pub fn setpoint_message(
    c: &LinkSetpoint,
    curve: &ThrustCurve,
    target: (u8, u8),
    origin_ms: u32,
    dt_s: f64,
) -> MavMessage {
    let f64s = |v: [f32; 3]| v.map(f64::from);
    let [p, q, r] = frames::body(f64s(c.omega_d)).map(|w| w as f32);
    MavMessage::SET_ATTITUDE_TARGET(SET_ATTITUDE_TARGET_DATA {
        time_boot_ms: origin_ms.wrapping_add(tick_ms(c.seq.into(), dt_s)),
        q: frames::attitude(c.q_d.map(f64::from)).map(|x| x as f32),
        body_roll_rate: p,
        body_pitch_rate: q,
        body_yaw_rate: r,
        thrust: curve.normalised(c.thrust.into()) as f32,
        target_system: target.0,
        target_component: target.1,
        type_mask: AttitudeTargetTypemask::empty(),
        ..Default::default()
    })
}

/// The setpoint a SET_ATTITUDE_TARGET carries, in skyloop's frames and newtons.
pub fn setpoint_of(m: &SET_ATTITUDE_TARGET_DATA, curve: &ThrustCurve, dt_s: f64) -> LinkSetpoint {
    let rates = if m
        .type_mask
        .contains(AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE)
    {
        [0.0; 3]
    } else {
        frames::body([m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate].map(f64::from))
    };
    LinkSetpoint {
        seq: tick_of_ms(m.time_boot_ms, dt_s) as u32,
        q_d: frames::attitude(m.q.map(f64::from)).map(|x| x as f32),
        thrust: curve.thrust(m.thrust.into()) as f32,
        omega_d: rates.map(|w| w as f32),
        ..Default::default()
    }
}

/// Bytes of `msg` as a MAVLink 2 frame (unsigned), as it goes on the line.
pub fn frame_len(msg: &MavMessage) -> usize {
    let mut raw = MAVLinkV2MessageRaw::new();
    raw.serialize_message(MavHeader::default(), msg);
    raw.raw_bytes().len()
}

/// Bytes per second the MAVLink link needs beside its states and setpoints: a HEARTBEAT a
/// second and TIMESYNC at `timesync_hz` each way.
pub fn upkeep_bytes_per_s(timesync_hz: f64) -> f64 {
    let beat = frame_len(&MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: u32::MAX,
        mavlink_version: 3,
        ..Default::default()
    }));
    let sync = frame_len(&MavMessage::TIMESYNC(TIMESYNC_DATA {
        tc1: i64::MAX,
        ts1: i64::MAX,
        ..Default::default()
    }));
    beat as f64 / HEARTBEAT_PERIOD_S + sync as f64 * timesync_hz
}

/// Bytes on the line of one state (down) and one setpoint (up), each field non-zero: MAVLink 2
/// cuts a payload's trailing zeros, so these are the widest frames the link sends.
pub fn widest_frames() -> (usize, usize) {
    // Any tick length: the time stamp is a full u32 either way.
    let dt_s = 1e-3;
    let s = LinkState {
        seq: u32::MAX / 2,
        p: [1.5, -2.5, 3.5],
        v: [0.5, -0.5, 0.25],
        q: [0.5, 0.5, 0.5, 0.5],
        omega: [0.1, -0.2, 0.3],
        ..Default::default()
    };
    let c = LinkSetpoint {
        seq: u32::MAX / 2,
        q_d: [0.5, 0.5, 0.5, 0.5],
        thrust: 6.0,
        omega_d: [0.1, -0.2, 0.3],
        ..Default::default()
    };
    let curve = ThrustCurve {
        full_n: 16.0,
        factor: 0.0,
    };
    let mut up = setpoint_message(&c, &curve, (1, 1), 0, dt_s);
    if let MavMessage::SET_ATTITUDE_TARGET(m) = &mut up {
        m.type_mask = AttitudeTargetTypemask::all();
    }
    let down = state_messages(&s, dt_s).iter().map(frame_len).sum();
    (down, frame_len(&up))
}

/// Whether a heartbeat says armed.
pub fn armed(h: &HEARTBEAT_DATA) -> bool {
    h.base_mode
        .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
}

pub type Link = std::sync::Arc<mavlink::Connection<MavMessage>>;

/// Opens a rust-mavlink link for MAVLink 2 and a thread that hands over what it reads (the
/// link's reads block; the flight loop must not).
pub fn open_link(address: &str) -> anyhow::Result<(Link, mpsc::Receiver<(MavHeader, MavMessage)>)> {
    let mut link = mavlink::connect::<MavMessage>(address)
        .with_context(|| format!("opening the MAVLink vehicle link {address:?}"))?;
    link.set_protocol_version(MavlinkVersion::V2);
    let link = std::sync::Arc::new(link);
    let (tx, rx) = mpsc::channel();
    let reader = link.clone();
    std::thread::Builder::new()
        .name("mavlink-read".into())
        .spawn(move || {
            loop {
                match reader.recv() {
                    Ok(m) => {
                        if tx.send(m).is_err() {
                            return;
                        }
                    }
                    Err(mavlink::error::MessageReadError::Io(e))
                        if e.kind() == std::io::ErrorKind::UnexpectedEof =>
                    {
                        return;
                    }
                    Err(e) => tracing::debug!("unreadable MAVLink frame: {e}"),
                }
            }
        })?;
    Ok((link, rx))
}

/// Sends `msg` on `link`. Over UDP nobody may be listening yet (the other end comes up later, or
/// restarts): a refused datagram is not an error.
pub fn send(link: &Link, header: &MavHeader, msg: &MavMessage) -> anyhow::Result<()> {
    match link.send(header, msg) {
        Ok(_) => Ok(()),
        Err(mavlink::error::MessageWriteError::Io(e))
            if e.kind() == std::io::ErrorKind::ConnectionRefused =>
        {
            Ok(())
        }
        Err(e) => Err(anyhow::anyhow!(
            "sending {} on the MAVLink link: {e}",
            msg.message_name()
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn curve(factor: f64) -> ThrustCurve {
        ThrustCurve {
            full_n: 16.0,
            factor,
        }
    }

    /// A join that has heard tick 0 at time 0, as the emulator's first state: ticks are then
    /// the stamps' own.
    fn primed(dt: f64) -> StateJoin {
        let mut join = StateJoin::default();
        let first = LinkState {
            q: [1.0, 0.0, 0.0, 0.0],
            ..Default::default()
        };
        let [a, l] = state_messages(&first, dt);
        join.take(&a, dt);
        assert_eq!(join.take(&l, dt).map(|s| s.seq), Some(0));
        join
    }

    proptest! {
        #[test]
        fn the_thrust_curve_inverts(t in 0.0..16.0f64, f in 0.0..1.0f64) {
            let c = curve(f);
            let u = c.normalised(t);
            prop_assert!((0.0..=1.0).contains(&u));
            prop_assert!((c.thrust(u) - t).abs() < 1e-9, "{} N -> u {} -> {} N", t, u, c.thrust(u));
        }

        /// A state through the wire and back is the state to f32 rounding (the frames' maps
        /// are half-turns: no loss beyond the MAVLink fields' f32).
        #[test]
        fn a_state_survives_its_two_messages(
            seq in 0u32..1_000_000,
            p in [-100.0..100.0f32, -100.0..100.0f32, -100.0..100.0f32],
            v in [-10.0..10.0f32, -10.0..10.0f32, -10.0..10.0f32],
            w in [-5.0..5.0f32, -5.0..5.0f32, -5.0..5.0f32],
            (r, pi, y) in (-3.0..3.0f64, -1.5..1.5f64, -3.0..3.0f64),
            attitude_first in any::<bool>(),
        ) {
            let q = skyloop_types::convert::arr4(&skyloop_types::convert::quat_from_euler_zyx(r, pi, y));
            let s = LinkState { seq, p, v, q: q.map(|c| c as f32), omega: w, ..Default::default() };
            let dt = 0.001;
            let [a, l] = state_messages(&s, dt);
            let mut join = primed(dt);
            let (first, second) = if attitude_first { (a, l) } else { (l, a) };
            prop_assert!(join.take(&first, dt).is_none());
            let back = join.take(&second, dt).expect("both halves");
            prop_assert_eq!(back.seq, seq);
            for (x, y) in back.p.iter().chain(&back.v).chain(&back.omega).zip(s.p.iter().chain(&s.v).chain(&s.omega)) {
                prop_assert!((x - y).abs() <= 1e-6 * (1.0 + y.abs()), "{} against {}", x, y);
            }
            let angle = skyloop_types::convert::quat(back.q.map(f64::from)).angle_to(&skyloop_types::convert::quat(q));
            prop_assert!(angle < 1e-6, "attitude off by {} rad", angle);
        }
    }

    #[test]
    fn ticks_count_from_the_first_state_heard() {
        let dt = 0.001;
        let mut join = StateJoin::default();
        let at = |ms| {
            let s = LinkState {
                q: [1.0, 0.0, 0.0, 0.0],
                ..Default::default()
            };
            state_messages(&s, dt).map(|mut m| {
                match &mut m {
                    MavMessage::ATTITUDE_QUATERNION(a) => a.time_boot_ms = ms,
                    MavMessage::LOCAL_POSITION_NED(p) => p.time_boot_ms = ms,
                    _ => unreachable!(),
                }
                m
            })
        };
        // A board up for 5 minutes: its first state is tick 0, the next 4 ms later tick 4.
        for (ms, tick) in [(300_000, 0), (300_004, 4)] {
            let [a, p] = at(ms);
            join.take(&a, dt);
            assert_eq!(join.take(&p, dt).map(|s| s.seq), Some(tick));
        }
        assert_eq!(join.origin_ms(), 300_000);
    }

    #[test]
    fn halves_of_different_ticks_do_not_join() {
        let dt = 0.001;
        let s = |seq| LinkState {
            seq,
            q: [1.0, 0.0, 0.0, 0.0],
            ..Default::default()
        };
        let [a4, _] = state_messages(&s(4), dt);
        let [a8, l8] = state_messages(&s(8), dt);
        let mut join = primed(dt);
        // Tick 4's position was lost: its attitude waits, then gives way to tick 8's.
        assert!(join.take(&a4, dt).is_none());
        assert!(join.take(&l8, dt).is_none());
        assert_eq!(join.take(&a8, dt).map(|s| s.seq), Some(8));
    }

    #[test]
    fn a_hover_setpoint_reads_as_an_autopilot_reads_it() {
        // Level, nose east (ENU yaw 0): NED yaw +90°, thrust 6.5 N of 16.
        let c = LinkSetpoint {
            seq: 40,
            q_d: [1.0, 0.0, 0.0, 0.0],
            thrust: 6.5,
            omega_d: [0.0, 0.0, 0.5],
            ..Default::default()
        };
        let MavMessage::SET_ATTITUDE_TARGET(m) =
            setpoint_message(&c, &curve(0.0), (1, 1), 0, 0.001)
        else {
            unreachable!()
        };
        assert_eq!(m.time_boot_ms, 40);
        assert!((m.thrust - 6.5 / 16.0).abs() < 1e-6);
        let [_, _, yaw] =
            skyloop_types::convert::euler_zyx(&skyloop_types::convert::quat(m.q.map(f64::from)));
        assert!(
            (yaw - std::f64::consts::FRAC_PI_2).abs() < 1e-6,
            "NED yaw {yaw}"
        );
        // A left turn (FLU +z) is a negative yaw rate in FRD.
        assert!((m.body_yaw_rate + 0.5).abs() < 1e-6);
        let back = setpoint_of(&m, &curve(0.0), 0.001);
        assert_eq!(back.seq, 40);
        assert!((back.thrust - 6.5).abs() < 1e-5);
        assert!((back.omega_d[2] - 0.5).abs() < 1e-6);
    }

    #[test]
    fn px4_modes_are_packed_as_px4_packs_them() {
        // PX4's custom_mode for AUTO.LAND is 0x0604_0000, OFFBOARD 0x0006_0000.
        assert_eq!(px4_mode(PX4_AUTO, PX4_AUTO_LAND), 0x0604_0000);
        assert_eq!(px4_mode(PX4_OFFBOARD, 0), 0x0006_0000);
        assert_eq!(px4_main_mode(0x0604_0000), PX4_AUTO);
    }
}
