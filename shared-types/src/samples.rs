//! The fixed-layout samples of `docs/architecture.md`. Every sample is `#[repr(C)]`, `Copy`,
//! `ZeroCopySend`, carries an explicit versioned type name and starts with a [`Header`].
//! Sizes are checked at compile time so that a layout change is a deliberate act
//! (bump the `@vN` in the type name with it).

use iceoryx2::prelude::*;
use serde::{Deserialize, Serialize};

/// Leading header of every sample.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[type_name("skyloop::Header@v1")]
pub struct Header {
    /// Lockstep tick (simulation) or publish counter (real time).
    pub seq: u64,
    /// Simulated time of the data, ns.
    pub t_sim_ns: u64,
    /// `CLOCK_MONOTONIC` at publication, ns (latency stamps).
    pub t_pub_ns: u64,
    /// Which node published it (see [`source`]).
    pub source: u32,
    /// Validity and failsafe bits (see [`flags`]).
    pub flags: u32,
}

/// Values of [`Header::source`].
pub mod source {
    pub const PLANT: u32 = 1;
    pub const WIND: u32 = 2;
    pub const MISSION: u32 = 3;
    pub const POSITION: u32 = 4;
    pub const ATTITUDE: u32 = 5;
    pub const LOGGER: u32 = 6;
    pub const BRIDGE: u32 = 7;
    pub const LAUNCHER: u32 = 8;
    /// The HIL bridge: samples that came over the vehicle link.
    pub const VEHICLE_LINK: u32 = 9;
    /// A node of the user's own that takes no built-in's role.
    pub const EXTERNAL: u32 = 10;
}

/// Bits of [`Header::flags`].
pub mod flags {
    /// The payload is valid.
    pub const VALID: u32 = 1 << 0;
    /// The publisher is in failsafe.
    pub const FAILSAFE: u32 = 1 << 1;
    /// The publisher's inputs are stale.
    pub const STALE_INPUT: u32 = 1 << 2;
    /// The vehicle is touching the ground.
    pub const ON_GROUND: u32 = 1 << 3;
    /// Four rotor thrusts are filled in ([`super::ActuatorCommand::rotor_thrust`]).
    pub const HAS_ROTORS: u32 = 1 << 4;
    /// The last sample of a run: consumers finish when they see it.
    pub const END: u32 = 1 << 5;
    /// The vehicle is disarmed: the mission flags its reference, the position controller its
    /// setpoint, and the attitude controller then commands no thrust and no torque.
    pub const DISARMED: u32 = 1 << 6;
    /// A controller's output holds a NaN or an infinity (the plant then applies no thrust and
    /// no torque); the run's summary counts them and the run fails.
    pub const NON_FINITE: u32 = 1 << 7;
}

/// Values of [`GuidanceCommand::kind`].
pub mod command_kind {
    /// Fly to `p` and face `yaw`, then hold there.
    pub const GOTO: u32 = 1;
    /// Switch the mission to trajectory number `trajectory` (see [`crate::Trajectory::code`]).
    pub const TRAJECTORY: u32 = 2;
    /// Stop and hold the current reference position.
    pub const HOLD: u32 = 3;
    /// Descend at the configured speed to the ground below the reference, then stay.
    pub const LAND: u32 = 4;
    /// Track the configured mission again, from where it was left.
    pub const MISSION: u32 = 5;
    /// Return to what was flown before the last hold.
    pub const RESUME: u32 = 6;
    /// Arm (`armed` = 1) or disarm (`armed` = 0).
    pub const ARM: u32 = 7;
    /// Climb to `p` (straight up from where the reference is) and hold there: a go-to that
    /// says it is a takeoff, so that a ground station can show it as one.
    pub const TAKEOFF: u32 = 8;
    /// Return to launch: fly to above home (the world origin) at the current height, then
    /// land there, as PX4's RTL does below its return altitude.
    pub const RTL: u32 = 9;
}

/// Rigid-body state of the vehicle (world frame z up, body frame z along thrust).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[type_name("skyloop::VehicleState@v1")]
pub struct VehicleState {
    pub header: Header,
    /// Position in the world frame, m.
    pub p: [f64; 3],
    /// Velocity in the world frame, m/s.
    pub v: [f64; 3],
    /// Attitude, Hamilton `[w, x, y, z]`, rotating body to world.
    pub q: [f64; 4],
    /// Angular velocity in the body frame, rad/s.
    pub omega: [f64; 3],
}

/// What the sensor stage gives the controllers (`[sensors]`; not published when it is off):
/// the state as measured, each part as old as its sensor's delay, and the IMU's accelerometer.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[type_name("skyloop::Measurement@v1")]
pub struct Measurement {
    pub header: Header,
    /// Position fix (mocap or GNSS), world frame, m: held between fixes.
    pub p: [f64; 3],
    /// Velocity of the fix, world frame, m/s.
    pub v: [f64; 3],
    /// Attitude (mocap, or the AHRS), Hamilton `[w, x, y, z]`, body to world.
    pub q: [f64; 4],
    /// Gyroscope: body rate with its bias and noise, body frame, rad/s.
    pub omega: [f64; 3],
    /// Accelerometer: specific force (acceleration less gravity), body frame, m/s².
    pub specific_force: [f64; 3],
    /// The tick the position fix was true at (its time of validity, as GNSS receivers stamp
    /// it): an estimator fuses it there, `seq − fix_tick` ticks late.
    pub fix_tick: u64,
}

/// Wind at the vehicle: air velocity in the world frame.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[type_name("skyloop::Wind@v1")]
pub struct Wind {
    pub header: Header,
    /// Total air velocity (mean plus turbulence), world frame, m/s.
    pub velocity: [f64; 3],
    /// The turbulent part alone, world frame, m/s.
    pub gust: [f64; 3],
}

/// Position reference with feed-forward.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[type_name("skyloop::Reference@v1")]
pub struct Reference {
    pub header: Header,
    pub p: [f64; 3],
    pub v: [f64; 3],
    pub a: [f64; 3],
    /// Desired heading, rad.
    pub yaw: f64,
}

/// Output of the position controller, input of the attitude controller.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[type_name("skyloop::AttitudeSetpoint@v1")]
pub struct AttitudeSetpoint {
    pub header: Header,
    /// Desired attitude, Hamilton `[w, x, y, z]`.
    pub q_d: [f64; 4],
    /// Collective thrust, N.
    pub thrust: f64,
    /// Desired body rate, rad/s (zero by Remark 4.5 for the paper's law).
    pub omega_d: [f64; 3],
}

/// What the plant (or the vehicle) applies.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[type_name("skyloop::ActuatorCommand@v1")]
pub struct ActuatorCommand {
    pub header: Header,
    /// Collective thrust along body z, N.
    pub thrust: f64,
    /// Body torque, N·m.
    pub torque: [f64; 3],
    /// Per-rotor thrusts, N, when [`flags::HAS_ROTORS`] is set.
    pub rotor_thrust: [f64; 4],
}

/// Internals of the controllers, for monitoring and the paper's figures.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[type_name("skyloop::ControllerStatus@v1")]
pub struct ControllerStatus {
    pub header: Header,
    /// Translational disturbance estimate Δ̂_T (or the baseline's integral/adaptive term), m/s².
    pub delta_t_hat: [f64; 3],
    /// Rotational disturbance estimate Δ̂_R, N·m.
    pub delta_r_hat: [f64; 3],
    /// Position sliding surface s.
    pub sliding_surface: [f64; 3],
    /// Position tracking error e_1T = p - p_d, m.
    pub position_error: [f64; 3],
    /// Attitude error q̃_v.
    pub attitude_error: [f64; 3],
}

/// A ground-station command that passed every check of the gateway, for the mission node.
/// Only the gateway publishes it; nothing unchecked ever reaches shared memory.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[type_name("skyloop::GuidanceCommand@v1")]
pub struct GuidanceCommand {
    pub header: Header,
    /// What to do (see [`command_kind`]).
    pub kind: u32,
    /// [`command_kind::TRAJECTORY`]: the trajectory's code.
    pub trajectory: u32,
    /// [`command_kind::GOTO`] and [`command_kind::TAKEOFF`]: target position, world frame, m.
    pub p: [f64; 3],
    /// [`command_kind::GOTO`] and [`command_kind::TAKEOFF`]: target heading, rad.
    pub yaw: f64,
    /// [`command_kind::ARM`]: 1 arms, 0 disarms.
    pub armed: u32,
    /// Zero: keeps `station_seq` 8-byte aligned. Named as ROS 2 requires of a field (a lower-case
    /// letter first), since the log's schemas are read off these names.
    pub reserved: u32,
    /// The ground station's sequence number of the command.
    pub station_seq: u64,
}

/// Values of [`LinkStatus::state`].
pub mod link_state {
    /// No state from the vehicle yet.
    pub const CONNECTING: u32 = 0;
    /// States arrive.
    pub const UP: u32 = 1;
    /// States stopped: the bridge sends the last command again, for `hil.hold_s`.
    pub const HOLDING: u32 = 2;
    /// States stopped for longer than `hil.hold_s`: nothing is sent, the vehicle's failsafe flies.
    pub const FAILSAFE: u32 = 3;
}

/// The HIL bridge's view of the vehicle link, once a second and at every change of `state`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[type_name("skyloop::LinkStatus@v1")]
pub struct LinkStatus {
    pub header: Header,
    /// See [`link_state`].
    pub state: u32,
    /// The vehicle's current boot id; a change is a restart.
    pub boot: u32,
    /// Vehicle restarts seen.
    pub restarts: u64,
    /// States received, lost (missing numbers), duplicated, late (out of order), corrupt (refused).
    pub received: u64,
    pub lost: u64,
    pub duplicated: u64,
    pub late: u64,
    pub corrupt: u64,
    /// Commands sent to the vehicle (held ones included).
    pub sent: u64,
    /// One-way latency (half the round trip) p50 and p99 since the start, µs.
    pub latency_p50_us: f64,
    pub latency_p99_us: f64,
    /// Arrival jitter p50 and p99 since the start, µs.
    pub jitter_p50_us: f64,
    pub jitter_p99_us: f64,
}

/// Liveness of a node.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize)]
#[type_name("skyloop::Heartbeat@v1")]
pub struct Heartbeat {
    pub header: Header,
    /// Process id of the node.
    pub pid: u32,
    /// Node state (0 starting, 1 running, 2 failsafe, 3 stopping).
    pub state: u32,
    /// Ticks handled since start.
    pub ticks: u64,
}

/// A sample of `size_of::<Probe<N>>() = 32 + N` bytes for measuring the transport alone
/// (`skyloop bench`): a header and `N` bytes of payload. Its iceoryx2 type name is Rust's
/// (`skyloop_types::samples::Probe<N>`), which carries `N`, so each size is a type of its own.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
pub struct Probe<const N: usize> {
    pub header: Header,
    pub payload: [u8; N],
}

impl<const N: usize> Probe<N> {
    /// A probe stamped `seq` whose last payload byte is `seq as u8`, so a reader can check
    /// that the payload arrived without copying it.
    pub fn new(seq: u64) -> Self {
        let mut payload = [0u8; N];
        if let Some(last) = payload.last_mut() {
            *last = seq as u8;
        }
        Self {
            header: Header {
                seq,
                flags: flags::VALID,
                ..Header::default()
            },
            payload,
        }
    }
}

const _: () = {
    assert!(size_of::<Probe<32>>() == 64);
    assert!(size_of::<Header>() == 32);
    assert!(size_of::<VehicleState>() == 32 + 13 * 8);
    assert!(size_of::<Measurement>() == 32 + 17 * 8);
    assert!(size_of::<Wind>() == 32 + 6 * 8);
    assert!(size_of::<Reference>() == 32 + 10 * 8);
    assert!(size_of::<AttitudeSetpoint>() == 32 + 8 * 8);
    assert!(size_of::<ActuatorCommand>() == 32 + 8 * 8);
    assert!(size_of::<ControllerStatus>() == 32 + 15 * 8);
    assert!(size_of::<Heartbeat>() == 32 + 16);
    assert!(size_of::<LinkStatus>() == 32 + 8 + 7 * 8 + 4 * 8);
    assert!(size_of::<GuidanceCommand>() == 32 + 8 + 4 * 8 + 8 + 8);
};
