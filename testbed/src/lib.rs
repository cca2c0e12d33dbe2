//! `skyloop node vehicle-emulator`: the vehicle on the far end of the HIL link, standing in for
//! firmware. It is the plant and wind cores (and, when the loop is cut at the attitude setpoint,
//! the attitude controller's core) on the wall clock, speaking only the link: skyloop's samples
//! over Zenoh (docs/hil.md, [`OverZenoh`]) or MAVLink as a PX4 autopilot in offboard
//! ([`autopilot`]). It shares nothing with the ground graph but the link.
//!
//! On board, as a flight controller would:
//! - until the firmware flies (the first command; over MAVLink, armed in OFFBOARD) the vehicle
//!   is held still (on its stand) while time runs;
//! - a command older than `hil.onboard_timeout_s` is not flown: the vehicle levels and descends
//!   (the attitude node's failsafe law, on the on-board attitude controller);
//! - every change is logged and flagged FAILSAFE in the states it sends.

pub mod autopilot;
pub mod line;

use skyloop_runtime::graph::{Kind, Ports};
use skyloop_types::{Config, source};

use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::Context as _;
use serde::{Deserialize, Serialize};
use skyloop_runtime::{monotonic_ns, shutdown_requested};
use skyloop_types::{ActuatorCommand, AttitudeSetpoint, Cut, LinkProtocol, VehicleState, flags};
use skyloop_vehicle_link::sequence::{Arrival, SequenceCounts, SequenceTracker};
use skyloop_vehicle_link::{
    LinkActuator, LinkCommand, LinkSample, LinkSetpoint, LinkState, samples, state_stride,
};
use skyloop_zenoh_bridge::link;
use zenoh::Wait;

use skyloop_control::failsafe::failsafe_setpoint;
use skyloop_control::node::{AttitudeNode, believed_model, controller_nodes};
use skyloop_plant::node::PlantNode;
use skyloop_runtime::launch::Launch;
use skyloop_runtime::node::{Clock, Node};
use skyloop_types::tick_time;
use skyloop_wind::node::WindNode;

/// The emulator's account of a run of boot `boot` ([`VehicleReport`]), in the run folder.
pub fn report_file(boot: u32) -> String {
    format!("vehicle-{boot}.json")
}

/// With `--record`: every state boot `boot` sent, in order (postcard `Vec<LinkState>`), to check
/// that the ground accepted nothing else.
pub fn sent_file(boot: u32) -> String {
    format!("vehicle-sent-{boot}.postcard")
}

/// The last state goes out this many times, one state period apart: it ends the run on the
/// ground, and a single copy may be lost on the line.
const END_REPEATS: u32 = 3;

/// A change of the on-board failsafe.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FailsafeChange {
    /// CLOCK_MONOTONIC, s.
    pub at_s: f64,
    pub tick: u64,
    pub engaged: bool,
    /// Age of the newest command then, s.
    pub command_age_s: f64,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct VehicleReport {
    pub boot: u32,
    pub first_tick: u64,
    pub states_sent: u64,
    pub commands: SequenceCounts,
    /// Commands refused by their checks, by reason.
    pub corrupt: BTreeMap<String, u64>,
    /// CLOCK_MONOTONIC of the first command, s.
    pub first_command_s: Option<f64>,
    pub failsafe: Vec<FailsafeChange>,
}

/// What the vehicle flies in one tick.
#[derive(Debug, Clone, Copy)]
pub enum Flight {
    /// Held still, on its stand or disarmed.
    Stand,
    /// An attitude setpoint, flown by the on-board attitude controller.
    Setpoint(AttitudeSetpoint),
    /// Thrust and torques, applied as they come.
    Actuator(ActuatorCommand),
    /// The on-board failsafe: level and descend (the attitude node's failsafe law).
    Failsafe,
}

/// The vehicle's software as the link sees it: what it reads and sends. The emulator's loop
/// (physics, pacing, failsafe law) is the same whatever the link speaks.
pub trait Firmware {
    /// Reads what came since the last tick and says what to fly at tick `k` (`s`: its state).
    fn receive(
        &mut self,
        k: u64,
        s: &VehicleState,
        report: &mut VehicleReport,
    ) -> anyhow::Result<Flight>;
    /// Age of the newest command (for the failsafe's record).
    fn command_age(&self) -> Option<Duration>;
    /// Sends the state of a tick the ground steps on (`end`: the flight's last).
    fn send(&mut self, s: &VehicleState, end: bool) -> anyhow::Result<()>;
    /// Ends the link; what it recorded goes into `run_dir`.
    fn close(self, run_dir: &Path) -> anyhow::Result<()>;
}

/// A boot id that differs between starts: the process id and the wall clock's microseconds.
fn boot_id() -> u32 {
    let id = (skyloop_bridge::unix_ns() / 1000) as u32 ^ std::process::id().rotate_left(16);
    id.max(1)
}

/// Runs the emulated vehicle until the end of the scenario or shutdown. `resume`: the state a
/// restarted emulator continues from (the physics went on while the software restarted). The
/// link's configuration is the launcher's to check, as for the bridge on the other end.
pub fn run(
    launch: &Launch,
    run_dir: &Path,
    resume: Option<VehicleState>,
    record: bool,
) -> anyhow::Result<()> {
    let cfg = &launch.config;
    // SIGTERM ends the flight loop, so that the report is still written.
    skyloop_runtime::install_shutdown_handler()?;
    let boot = boot_id();
    match (cfg.hil.link, cfg.hil.cut) {
        (LinkProtocol::Mavlink, _) => fly(
            launch,
            run_dir,
            (resume, record),
            boot,
            autopilot::Px4::open(launch)?,
        ),
        (LinkProtocol::Zenoh, Cut::AttitudeSetpoint) => fly(
            launch,
            run_dir,
            (resume, record),
            boot,
            OverZenoh::<LinkSetpoint>::open(launch, boot)?,
        ),
        (LinkProtocol::Zenoh, Cut::Actuator) => fly(
            launch,
            run_dir,
            (resume, record),
            boot,
            OverZenoh::<LinkActuator>::open(launch, boot)?,
        ),
    }
}

/// The flight: the plant and wind on the wall clock, flying what the firmware says. With
/// `record`, every state sent is kept in [`sent_file`].
fn fly<F: Firmware>(
    launch: &Launch,
    run_dir: &Path,
    (resume, record): (Option<VehicleState>, bool),
    boot: u32,
    mut firmware: F,
) -> anyhow::Result<()> {
    let cfg = &launch.config;
    let mut plant = match &resume {
        Some(last) => PlantNode::resume(cfg, last)?,
        None => PlantNode::new(cfg)?,
    };
    let first = plant.seq();
    let mut wind = WindNode::new(cfg);
    let dt = cfg.scenario.dt_s;
    let mut w = wind.step(&Clock::tick(first, dt), &());
    let law = skyloop_control::laws::named(&launch.controller)?;
    let (_, mut attitude) = controller_nodes(cfg, law);
    let steps = cfg.scenario.steps();
    let stride = state_stride(&cfg.hil, &cfg.scenario);
    tracing::info!(boot, tick = first, connect = %cfg.hil.connect, cut = ?cfg.hil.cut, link = ?cfg.hil.link, "vehicle up{}", if resume.is_some() { ", resuming the flight" } else { "" });
    let mut report = VehicleReport {
        boot,
        first_tick: first,
        ..Default::default()
    };
    let mut in_failsafe = false;
    let mut sent: Vec<LinkState> = Vec::new();
    let start = Instant::now();
    for k in first..=steps {
        if shutdown_requested() {
            break;
        }
        let mut s = plant.state();
        let flight = firmware.receive(k, &s, &mut report)?;
        let failsafe = matches!(flight, Flight::Failsafe);
        if failsafe != in_failsafe {
            in_failsafe = failsafe;
            let age_s = firmware.command_age().map_or(0.0, |a| a.as_secs_f64());
            report.failsafe.push(FailsafeChange {
                at_s: monotonic_ns() as f64 * 1e-9,
                tick: k,
                engaged: failsafe,
                command_age_s: age_s,
            });
            if failsafe {
                tracing::warn!(
                    tick = k,
                    "no command for {:.0} ms: on-board failsafe, levelling and descending",
                    age_s * 1e3
                );
            } else {
                tracing::info!(tick = k, "commands back: failsafe cleared");
            }
        }
        if in_failsafe {
            s.header.flags |= flags::FAILSAFE;
        }
        let end = k == steps;
        // Ticks that are multiples of the stride, whatever the first: the ground's controllers
        // step on those.
        if k.is_multiple_of(stride) || end {
            if end {
                s.header.flags |= flags::END;
            }
            firmware.send(&s, end)?;
            report.states_sent += 1;
            if record {
                sent.push(LinkState::from_state(&s, boot, 0, 0));
            }
        }
        if end {
            break;
        }
        let cmd = match flight {
            Flight::Stand => None,
            Flight::Setpoint(sp) => Some(on_board(&mut attitude, dt, &s, &sp)),
            Flight::Actuator(a) => Some(a),
            Flight::Failsafe => {
                let model =
                    believed_model(&cfg.vehicle, &cfg.scenario.model_error, tick_time(k, dt));
                Some(on_board(
                    &mut attitude,
                    dt,
                    &s,
                    &failsafe_setpoint(&s, &model, &cfg.failsafe),
                ))
            }
        };
        match cmd {
            Some(c) => plant.apply(&c, &w),
            None => plant.hold(),
        }
        w = wind.step(&Clock::tick(k + 1, dt), &());
        let deadline = start + Duration::from_secs_f64((k + 1 - first) as f64 * dt);
        if let Some(left) = deadline.checked_duration_since(Instant::now()) {
            std::thread::sleep(left);
        }
    }
    let write = |name: &str, bytes: Vec<u8>| {
        let path = run_dir.join(name);
        std::fs::write(&path, bytes).with_context(|| format!("writing {}", path.display()))
    };
    write(&report_file(boot), serde_json::to_vec_pretty(&report)?)?;
    if record {
        write(&sent_file(boot), postcard::to_stdvec(&sent)?)?;
    }
    firmware.close(run_dir)
}

/// The on-board attitude controller's command for `setpoint`, on the exact state: the sensor
/// stage belongs to the simulated plant's node, and an emulated vehicle has none.
fn on_board(
    attitude: &mut AttitudeNode,
    dt_s: f64,
    s: &VehicleState,
    setpoint: &AttitudeSetpoint,
) -> ActuatorCommand {
    let clock = Clock::tick(s.header.seq, dt_s);
    attitude.command(&clock, s, None, setpoint).0
}

/// A command of the link's cut as the vehicle flies it.
trait OnBoard: LinkCommand {
    fn flight(&self, dt_s: f64) -> Flight;
}

impl OnBoard for LinkSetpoint {
    fn flight(&self, dt_s: f64) -> Flight {
        Flight::Setpoint(self.to_setpoint(dt_s))
    }
}

impl OnBoard for LinkActuator {
    fn flight(&self, dt_s: f64) -> Flight {
        Flight::Actuator(self.to_actuator(dt_s))
    }
}

/// Firmware written against skyloop's link (docs/hil.md): its samples over Zenoh. Until the
/// first command the vehicle is on its stand; a command older than `hil.onboard_timeout_s`
/// is not flown (the failsafe is), until commands return.
struct OverZenoh<C> {
    session: zenoh::Session,
    states: zenoh::pubsub::Publisher<'static>,
    commands: zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    tracker: SequenceTracker,
    held: Option<(C, Instant)>,
    timeout: Duration,
    boot: u32,
    dt_s: f64,
    stride: u64,
}

impl<C: OnBoard> OverZenoh<C> {
    fn open(launch: &Launch, boot: u32) -> anyhow::Result<Self> {
        let hil = &launch.config.hil;
        let session = zenoh::open(link::vehicle_config(hil)?)
            .wait()
            .map_err(|e| {
                anyhow::anyhow!(
                    "opening the vehicle's end of the link ({}): {e}",
                    hil.connect
                )
            })?;
        let states = link::publisher(&session, link::key(&launch.vehicle, LinkState::KEY))?;
        let commands = session
            .declare_subscriber(link::key(&launch.vehicle, C::KEY))
            .wait()
            .map_err(|e| anyhow::anyhow!("subscribing to the commands: {e}"))?;
        let stride = state_stride(hil, &launch.config.scenario);
        Ok(Self {
            session,
            states,
            commands,
            tracker: SequenceTracker::new(stride),
            held: None,
            timeout: Duration::from_secs_f64(hil.onboard_timeout_s),
            boot,
            dt_s: launch.config.scenario.dt_s,
            stride,
        })
    }
}

impl<C: OnBoard> Firmware for OverZenoh<C> {
    fn receive(
        &mut self,
        _: u64,
        _: &VehicleState,
        report: &mut VehicleReport,
    ) -> anyhow::Result<Flight> {
        while let Ok(Some(sample)) = self.commands.try_recv() {
            match C::decode(&sample.payload().to_bytes()) {
                Ok(c) => match self.tracker.observe(c.seq().into()) {
                    // A repeat is the ground holding its last command: it is alive, the command stays fresh.
                    a if a.is_new() || a == Arrival::Duplicate => {
                        report
                            .first_command_s
                            .get_or_insert(monotonic_ns() as f64 * 1e-9);
                        self.held = Some((c, Instant::now()));
                    }
                    _ => {}
                },
                Err(why) => samples::tally(&mut report.corrupt, "a command", &why),
            }
        }
        report.commands = self.tracker.counts;
        // The failsafe is for a link lost in flight; before the first command the vehicle is on its stand.
        Ok(match self.held {
            None => Flight::Stand,
            Some((c, at)) if at.elapsed() <= self.timeout => c.flight(self.dt_s),
            Some(_) => Flight::Failsafe,
        })
    }

    fn command_age(&self) -> Option<Duration> {
        self.held.map(|(_, at)| at.elapsed())
    }

    fn send(&mut self, s: &VehicleState, end: bool) -> anyhow::Result<()> {
        let (echo_us, held_us) = self.held.map_or((0, 0), |(c, at)| {
            (c.sent_us(), at.elapsed().as_micros() as u32)
        });
        let out = LinkState::from_state(s, self.boot, echo_us, held_us);
        for i in 0..if end { END_REPEATS } else { 1 } {
            if i > 0 {
                std::thread::sleep(Duration::from_secs_f64(self.stride as f64 * self.dt_s));
            }
            self.states
                .put(out.encode())
                .wait()
                .map_err(|e| anyhow::anyhow!("sending a state: {e}"))?;
        }
        Ok(())
    }

    fn close(self, _: &Path) -> anyhow::Result<()> {
        self.session
            .close()
            .wait()
            .map_err(|e| anyhow::anyhow!("closing the link: {e}"))
    }
}

/// The vehicle on the far end of the link, emulated (plant and wind cores, on-board attitude
/// control and failsafe): not a node of the graph's shared memory, only of the link.
pub const VEHICLE_EMULATOR: Kind = Kind {
    name: "vehicle-emulator",
    ports: |_: &Config| Ports::default(),
    // A whole vehicle: plant, wind and attitude control.
    reads: &["controller", "config"],
    source: source::VEHICLE_LINK,
    realtime_only: true,
    beats: false,
    role: false,
};
