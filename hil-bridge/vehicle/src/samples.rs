//! The samples of the vehicle link: compact (`f32` where a flight needs no more), postcard with
//! the wire's version byte, checked on arrival. docs/hil.md is the contract for firmware.
//!
//! Precision: `f32` keeps 24 bits, so positions to 1 µm within 16 m of the origin, velocities
//! and rates to 1e-6 of their value, quaternions to 6e-8: far below what the sensors and the
//! controllers resolve, at half the bytes of `f64`.

use serde::{Deserialize, Serialize};
use skyloop_types::{ActuatorCommand, AttitudeSetpoint, Header, VehicleState, flags, source};

use skyloop_bridge::wire::{self, WireError};

/// The format version that leads every link payload (docs/hil.md), the link's own: the
/// gateway's payloads are versioned apart ([`wire::WIRE_VERSION`]). Bumped with any change of
/// the samples' fields, which `tests/wire_layouts.rs` ties to this number.
pub const LINK_VERSION: u8 = 1;

/// The header bits the link carries; anything else set in a received sample is a corruption.
pub const LINK_FLAGS: u32 = flags::VALID
    | flags::FAILSAFE
    | flags::STALE_INPUT
    | flags::ON_GROUND
    | flags::END
    | flags::DISARMED;
/// Largest position or velocity component accepted, m or m/s: a sample beyond it is not a
/// vehicle's (no multirotor leaves a 10 km box or flies at 10 km/s).
const MAX_ABS: f32 = 1.0e4;
/// Largest body rate accepted, rad/s (a racing quad's gyros saturate near 35 rad/s).
const MAX_RATE: f32 = 1.0e3;
/// A unit quaternion's norm after f32 rounding is 1 ± 1e-6; a sample off by more is corrupt.
const QUAT_NORM_TOLERANCE: f32 = 1.0e-3;
/// Largest thrust or torque component accepted, N or N·m.
const MAX_EFFORT: f32 = 1.0e4;

/// Vehicle → ground: the state of vehicle tick `seq`, with what the ground needs to measure the
/// link without a shared clock (see [`crate::stats`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct LinkState {
    /// Chosen anew at every start of the vehicle's software: a change is a restart.
    pub boot: u32,
    /// The vehicle's physics tick (t = seq · dt).
    pub seq: u32,
    /// [`Header`] flag bits, within [`LINK_FLAGS`].
    pub flags: u32,
    /// `sent_us` of the newest command the vehicle holds (0: none yet), ground clock, µs.
    pub echo_us: u32,
    /// How long the vehicle held that command before sending this state, µs.
    pub held_us: u32,
    pub p: [f32; 3],
    pub v: [f32; 3],
    /// Hamilton `[w, x, y, z]`, body to world.
    pub q: [f32; 4],
    /// Body rates, rad/s.
    pub omega: [f32; 3],
}

/// Ground → vehicle when the loop is cut at the attitude setpoint.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct LinkSetpoint {
    /// The `seq` of the state it was computed from.
    pub seq: u32,
    /// The ground's clock when it was sent, µs (wrapping), echoed by the vehicle.
    pub sent_us: u32,
    pub flags: u32,
    pub q_d: [f32; 4],
    /// Collective thrust, N.
    pub thrust: f32,
    pub omega_d: [f32; 3],
}

/// Ground → vehicle when the loop is cut at the actuators.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct LinkActuator {
    pub seq: u32,
    pub sent_us: u32,
    pub flags: u32,
    /// Collective thrust, N.
    pub thrust: f32,
    /// Body torque, N·m.
    pub torque: [f32; 3],
}

/// Why a received link sample was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Corrupt {
    #[error(transparent)]
    Wire(#[from] WireError),
    #[error("unknown flag bits {0:#x}")]
    Flags(u32),
    #[error("{0} is not finite or out of range")]
    Value(&'static str),
    #[error("attitude quaternion norm {0} is not 1")]
    Quaternion(f32),
}

/// Counts a refused sample under its reason; the first of each reason is logged.
pub fn tally(refused: &mut std::collections::BTreeMap<String, u64>, what: &str, why: &Corrupt) {
    let n = refused.entry(why.to_string()).or_default();
    *n += 1;
    if *n == 1 {
        tracing::warn!(
            "refused {what}: {why} (further refusals for this reason are counted, not logged)"
        );
    }
}

fn within(field: &'static str, v: &[f32], limit: f32) -> Result<(), Corrupt> {
    if v.iter().all(|x| x.is_finite() && x.abs() <= limit) {
        Ok(())
    } else {
        Err(Corrupt::Value(field))
    }
}

fn unit(q: &[f32; 4]) -> Result<(), Corrupt> {
    let n = q.iter().map(|x| x * x).sum::<f32>().sqrt();
    if n.is_finite() && (n - 1.0).abs() <= QUAT_NORM_TOLERANCE {
        Ok(())
    } else {
        Err(Corrupt::Quaternion(n))
    }
}

fn known_flags(f: u32) -> Result<(), Corrupt> {
    if f & !LINK_FLAGS == 0 {
        Ok(())
    } else {
        Err(Corrupt::Flags(f & !LINK_FLAGS))
    }
}

fn f32s<const N: usize>(v: &[f64; N]) -> [f32; N] {
    v.map(|x| x as f32)
}

fn f64s<const N: usize>(v: &[f32; N]) -> [f64; N] {
    v.map(f64::from)
}

/// A sample of the link: encoded and decoded the same way, checked on arrival.
pub trait LinkSample: Serialize + serde::de::DeserializeOwned + Copy {
    /// The key suffix: `skyloop/<vehicle>/link/<KEY>`.
    const KEY: &'static str;
    /// Refuses a decoded sample no sender could have sent.
    fn check(&self) -> Result<(), Corrupt>;

    fn encode(&self) -> Vec<u8> {
        wire::encode_as(LINK_VERSION, self)
    }

    /// Decodes and checks a payload; binary only (JSON is for ground stations).
    fn decode(bytes: &[u8]) -> Result<Self, Corrupt> {
        let s: Self = wire::decode_as(LINK_VERSION, bytes)?;
        s.check()?;
        Ok(s)
    }
}

impl LinkSample for LinkState {
    const KEY: &'static str = "state";
    fn check(&self) -> Result<(), Corrupt> {
        known_flags(self.flags)?;
        within("p", &self.p, MAX_ABS)?;
        within("v", &self.v, MAX_ABS)?;
        within("omega", &self.omega, MAX_RATE)?;
        unit(&self.q)
    }
}

/// What every command must satisfy: known flags and a thrust a rotor can make.
fn command_ok(flags: u32, thrust: f32) -> Result<(), Corrupt> {
    known_flags(flags)?;
    if thrust.is_finite() && (0.0..=MAX_EFFORT).contains(&thrust) {
        Ok(())
    } else {
        Err(Corrupt::Value("thrust"))
    }
}

impl LinkSample for LinkSetpoint {
    const KEY: &'static str = "attitude_setpoint";
    fn check(&self) -> Result<(), Corrupt> {
        command_ok(self.flags, self.thrust)?;
        within("omega_d", &self.omega_d, MAX_RATE)?;
        unit(&self.q_d)
    }
}

impl LinkSample for LinkActuator {
    const KEY: &'static str = "actuator";
    fn check(&self) -> Result<(), Corrupt> {
        command_ok(self.flags, self.thrust)?;
        within("torque", &self.torque, MAX_EFFORT)
    }
}

/// The header of a sample of vehicle tick `seq`.
fn header(seq: u64, dt_s: f64, source: u32, flags: u32) -> Header {
    Header {
        seq,
        t_sim_ns: (seq as f64 * dt_s * 1e9).round() as u64,
        t_pub_ns: 0,
        source,
        flags,
    }
}

impl LinkState {
    /// The vehicle's state for the link.
    pub fn from_state(s: &VehicleState, boot: u32, echo_us: u32, held_us: u32) -> Self {
        Self {
            boot,
            seq: s.header.seq as u32,
            flags: s.header.flags & LINK_FLAGS,
            echo_us,
            held_us,
            p: f32s(&s.p),
            v: f32s(&s.v),
            q: f32s(&s.q),
            omega: f32s(&s.omega),
        }
    }

    /// The state sample the bridge publishes into shared memory (ticks of `dt_s`).
    pub fn to_state(&self, dt_s: f64) -> VehicleState {
        VehicleState {
            header: header(
                self.seq.into(),
                dt_s,
                source::VEHICLE_LINK,
                self.flags | flags::VALID,
            ),
            p: f64s(&self.p),
            v: f64s(&self.v),
            q: f64s(&self.q),
            omega: f64s(&self.omega),
        }
    }
}

/// A ground command for the link (setpoint or actuator), from its shared-memory sample.
pub trait LinkCommand: LinkSample {
    /// The shared-memory sample it carries.
    type Sample: skyloop_runtime::Message;
    const TOPIC: skyloop_types::topics::Topic<Self::Sample>;
    fn from_sample(s: &Self::Sample, sent_us: u32) -> Self;
    /// The `seq` of the state it answers.
    fn seq(&self) -> u32;
    /// The ground's clock when it was sent, which the vehicle echoes.
    fn sent_us(&self) -> u32;
    /// Its flags, to mark a command the bridge holds (sends again while the vehicle is silent).
    fn flags_mut(&mut self) -> &mut u32;
}

impl LinkCommand for LinkSetpoint {
    type Sample = AttitudeSetpoint;
    const TOPIC: skyloop_types::topics::Topic<Self::Sample> =
        skyloop_types::topics::ATTITUDE_SETPOINT;
    fn from_sample(s: &AttitudeSetpoint, sent_us: u32) -> Self {
        Self {
            seq: s.header.seq as u32,
            sent_us,
            flags: s.header.flags & LINK_FLAGS,
            q_d: f32s(&s.q_d),
            thrust: s.thrust as f32,
            omega_d: f32s(&s.omega_d),
        }
    }
    fn seq(&self) -> u32 {
        self.seq
    }
    fn sent_us(&self) -> u32 {
        self.sent_us
    }
    fn flags_mut(&mut self) -> &mut u32 {
        &mut self.flags
    }
}

impl LinkCommand for LinkActuator {
    type Sample = ActuatorCommand;
    const TOPIC: skyloop_types::topics::Topic<Self::Sample> = skyloop_types::topics::ACTUATOR;
    fn from_sample(s: &ActuatorCommand, sent_us: u32) -> Self {
        Self {
            seq: s.header.seq as u32,
            sent_us,
            flags: s.header.flags & LINK_FLAGS,
            thrust: s.thrust as f32,
            torque: f32s(&s.torque),
        }
    }
    fn seq(&self) -> u32 {
        self.seq
    }
    fn sent_us(&self) -> u32 {
        self.sent_us
    }
    fn flags_mut(&mut self) -> &mut u32 {
        &mut self.flags
    }
}

impl LinkSetpoint {
    /// The setpoint the vehicle's attitude controller flies.
    pub fn to_setpoint(&self, dt_s: f64) -> AttitudeSetpoint {
        AttitudeSetpoint {
            header: header(
                self.seq.into(),
                dt_s,
                source::VEHICLE_LINK,
                self.flags | flags::VALID,
            ),
            q_d: f64s(&self.q_d),
            thrust: self.thrust.into(),
            omega_d: f64s(&self.omega_d),
        }
    }
}

impl LinkActuator {
    /// The command the vehicle's mixer applies.
    pub fn to_actuator(&self, dt_s: f64) -> ActuatorCommand {
        ActuatorCommand {
            header: header(
                self.seq.into(),
                dt_s,
                source::VEHICLE_LINK,
                self.flags | flags::VALID,
            ),
            thrust: self.thrust.into(),
            torque: f64s(&self.torque),
            rotor_thrust: [0.0; 4],
        }
    }
}

/// The largest encoding of each link sample, bytes (every varint at its widest): what the link
/// budget is computed from.
pub fn max_encoded_len<T: LinkSample>(widest: T) -> usize {
    widest.encode().len()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state() -> VehicleState {
        let mut s = VehicleState {
            p: [1.5, -2.25, 3.0],
            v: [0.1, 0.2, -0.3],
            q: [0.6, 0.0, 0.8, 0.0],
            omega: [0.5, -0.5, 1.0],
            ..Default::default()
        };
        s.header.seq = 12_345;
        s.header.flags = flags::VALID | flags::ON_GROUND;
        s
    }

    #[test]
    fn state_round_trips_within_f32_precision() {
        let s = state();
        let l = LinkState::from_state(&s, 7, 1000, 20);
        let back = LinkState::decode(&l.encode()).unwrap();
        assert_eq!(back, l);
        let g = back.to_state(0.001);
        assert_eq!(g.header.seq, 12_345);
        assert_eq!(g.header.t_sim_ns, 12_345_000_000);
        assert_eq!(g.header.flags, flags::VALID | flags::ON_GROUND);
        for (a, b) in
            s.p.iter()
                .chain(&s.v)
                .chain(&s.q)
                .chain(&s.omega)
                .zip(g.p.iter().chain(&g.v).chain(&g.q).chain(&g.omega))
        {
            assert!(
                (a - b).abs() <= a.abs() * f64::from(f32::EPSILON),
                "{a} vs {b}"
            );
        }
    }

    #[test]
    fn corrupt_samples_are_refused_with_their_reason() {
        let good = LinkState::from_state(&state(), 7, 0, 0);
        let mut bad = good;
        bad.q = [1.0, 1.0, 0.0, 0.0];
        assert!(matches!(
            LinkState::decode(&bad.encode()),
            Err(Corrupt::Quaternion(_))
        ));
        bad = good;
        bad.p[1] = f32::NAN;
        assert_eq!(LinkState::decode(&bad.encode()), Err(Corrupt::Value("p")));
        bad = good;
        bad.flags |= 1 << 20;
        assert_eq!(
            LinkState::decode(&bad.encode()),
            Err(Corrupt::Flags(1 << 20))
        );
        let bytes = good.encode();
        assert!(matches!(
            LinkState::decode(&bytes[..bytes.len() - 1]),
            Err(Corrupt::Wire(_))
        ));
        assert!(matches!(
            LinkState::decode(b"{\"seq\":1}"),
            Err(Corrupt::Wire(WireError::Version { .. }))
        ));
        let mut sp = LinkSetpoint {
            q_d: [1.0, 0.0, 0.0, 0.0],
            thrust: 6.0,
            ..Default::default()
        };
        assert!(LinkSetpoint::decode(&sp.encode()).is_ok());
        sp.thrust = -1.0;
        assert_eq!(
            LinkSetpoint::decode(&sp.encode()),
            Err(Corrupt::Value("thrust"))
        );
    }

    #[test]
    fn widest_samples_fit_the_budgeted_sizes() {
        let w = LinkState {
            boot: u32::MAX,
            seq: u32::MAX,
            flags: LINK_FLAGS,
            echo_us: u32::MAX,
            held_us: u32::MAX,
            ..Default::default()
        };
        // 1 version byte, four u32 varints of at most 5 bytes, the flags in one, 13 f32.
        assert_eq!(max_encoded_len(w), 1 + 4 * 5 + 1 + 13 * 4);
    }
}
