//! Hardware in the loop, emulated: the ground graph with the HIL bridge in the plant's place,
//! the vehicle emulator on the far end of a serial line made of two pseudo-terminals and a
//! paced, fault-injecting relay (all opened by the launcher). Real time, real processes, real
//! Zenoh serial transport; the relay's faults come from the run's seed.

use std::path::Path;
use std::time::Duration;

use serde_json::Value;
use skyloop_launcher::supervisor::{LINE_FILE, LineReport};
use skyloop_testbed::autopilot::{AutopilotEvent, EVENTS_FILE};
use skyloop_testbed::{VehicleReport, sent_file};
use skyloop_tests::*;
use skyloop_types::link_state::{FAILSAFE, HOLDING, UP};
use skyloop_types::{HilParams, VehicleState, flags};
use skyloop_vehicle_link::LinkState;
use skyloop_vehicle_link::{LinkReport, REPORT_FILE};

/// One real-time HIL flight at a time: each paces a serial line at its baud rate on a relay
/// thread, and two at once on a two-core machine starve each other's line (a 3-Mbaud flight
/// then saw 150 ms one-way latency), which tests the machine, not the link.
static ONE_FLIGHT: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn one_flight() -> std::sync::MutexGuard<'static, ()> {
    // A failed test poisons the lock; the next flight still runs alone.
    ONE_FLIGHT.lock().unwrap_or_else(|e| e.into_inner())
}

/// `launch/hil.toml` with the `key = value` lines of `set` replacing its lines of the same key
/// (or added to `[config.hil]`), and more of the launch (tables, nodes) appended.
fn hil_launch(set: &[(&str, &str)], extra: &str) -> String {
    edited(include_str!("../launch/hil.toml"), set, extra)
}

/// The same edit of `launch/hil-mavlink.toml`.
fn mavlink_launch(set: &[(&str, &str)], extra: &str) -> String {
    edited(include_str!("../launch/hil-mavlink.toml"), set, extra)
}

fn edited(launch: &str, set: &[(&str, &str)], extra: &str) -> String {
    let mut text = launch.to_string();
    for (key, value) in set {
        let line = format!("{key} = {value}");
        let old = text
            .lines()
            .find(|l| l.starts_with(&format!("{key} = ")))
            .map(str::to_string);
        text = match old {
            Some(old) => text.replacen(&old, &line, 1),
            None => text.replacen("[config.hil]\n", &format!("[config.hil]\n{line}\n"), 1),
        };
    }
    format!("{text}\n{extra}")
}

fn read<T: serde::de::DeserializeOwned>(path: &Path) -> T {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The emulator's reports, one per boot, in boot order.
fn vehicle_reports(dir: &Path) -> Vec<VehicleReport> {
    let mut reports: Vec<VehicleReport> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .filter(|e| {
            e.file_name().to_string_lossy().starts_with("vehicle-")
                && e.file_name().to_string_lossy().ends_with(".json")
        })
        .map(|e| read(&e.path()))
        .collect();
    reports.sort_by_key(|r| r.first_tick);
    reports
}

/// The 3D RMS after 15 s of a flight of the paper's scenario (110 s), which its summary must have
/// scored to the end: a summary that scored no tick has an RMS of 0, within any bound.
fn rms_after_15(summary: &Value) -> f64 {
    let scored_s = summary["sim_s"].as_f64().unwrap();
    assert!(
        summary["steps"].as_u64().unwrap() > 0 && scored_s >= 0.97 * 110.0,
        "scored up to {scored_s} s of 110: {summary}"
    );
    summary["rms_after_15s"]["xyz"].as_f64().unwrap()
}

fn assert_finite(states: &[VehicleState]) {
    for s in states {
        let all = s.p.iter().chain(&s.v).chain(&s.q).chain(&s.omega);
        assert!(
            all.clone().all(|x| x.is_finite()),
            "a state that is not finite: {s:?}"
        );
    }
}

/// The paper's scenario (Table I, the 3D square, Dryden wind, wrong model from 15 s) flown
/// through the emulated 921600-baud serial line, the loop cut at the attitude setpoint (the
/// cut that fits that line): its 3D RMS beside the simulation's.
#[test]
fn paper_scenario_through_the_emulated_serial_link_tracks_like_the_simulation() {
    let _alone = one_flight();
    let flight = Flight::start("hilpaper", Some(&hil_launch(&[], "")), &[]);
    let dir = flight.dir.clone();
    let landed = flight.land();
    let hil = landed.summary();
    let sim = sim(&[]);
    let (e_hil, e_sim) = (rms_after_15(&hil), rms_after_15(&sim));
    let link: LinkReport = read(&dir.join(REPORT_FILE));
    let line: LineReport = read(&dir.join(LINE_FILE));
    let t = link.timing;
    println!(
        "HIL over 921600 baud: 3D RMS after 15 s {e_hil:.4} m (simulation {e_sim:.4} m, ratio {:.2}); link one-way latency p50 {:.0} us, p99 {:.0} us (round trip p50 {:.0}, p99 {:.0}); jitter p50 {:.0} us, p99 {:.0} us; states {} received, {} lost; line {:.0} B/s down, {:.0} B/s up",
        e_hil / e_sim,
        t.one_way.p50_us,
        t.one_way.p99_us,
        t.round_trip.p50_us,
        t.round_trip.p99_us,
        t.jitter.p50_us,
        t.jitter.p99_us,
        link.states.received,
        link.states.lost,
        line.stats.to_bridge.bytes_out as f64 / 110.0,
        line.stats.to_vehicle.bytes_out as f64 / 110.0,
    );
    assert!(
        e_hil <= 1.5 * e_sim,
        "HIL 3D RMS {e_hil} m is more than 1.5x the simulation's {e_sim} m"
    );
    // 250 states a second for 110 s; the run's first second is the link coming up.
    let expected = 110.0 * HilParams::default().state_rate_hz;
    assert!(
        link.states.received as f64 >= 0.97 * expected,
        "{} of {expected} states",
        link.states.received
    );
    assert_eq!(
        link.corrupt_total(),
        0,
        "a clean line corrupts nothing: {:?}",
        link.corrupt
    );
    assert!(
        t.one_way.count > 0 && t.one_way.p50_us > 0.0,
        "latency measured: {t:?}"
    );
    // Never a failsafe on a clean line (a state late by a few periods on a loaded host makes
    // the bridge hold the last command for a moment; that is allowed).
    assert!(
        link.transitions.iter().all(|t| t.to != FAILSAFE),
        "{:?}",
        link.transitions
    );
    assert!(vehicle_reports(&dir).iter().all(|r| r.failsafe.is_empty()));
    assert_clean("hilpaper", &dir);
}

/// The autopilot's commands and failsafes (the emulator as PX4), in order.
fn autopilot_events(dir: &Path) -> Vec<AutopilotEvent> {
    read(&dir.join(EVENTS_FILE))
}

/// `launch/hil-mavlink.toml`: the paper's scenario with the ground as a PX4 autopilot's offboard
/// companion over the emulated 921600-baud line, MAVLink framing. The handshake goes as PX4
/// wants it (setpoints first, then OFFBOARD, then arming), the flight tracks like the simulation,
/// and the line carries what the link's byte budget says it does.
#[test]
fn paper_scenario_over_mavlink_to_an_emulated_px4_tracks_like_the_simulation() {
    let _alone = one_flight();
    let flight = Flight::start("hilmav", Some(&mavlink_launch(&[], "")), &[]);
    let dir = flight.dir.clone();
    let landed = flight.land();
    let hil_log = landed.log();
    let (e_hil, e_sim) = (rms_after_15(&landed.summary()), rms_after_15(&sim(&[])));
    let link: LinkReport = read(&dir.join(REPORT_FILE));
    let line: LineReport = read(&dir.join(LINE_FILE));
    let events = autopilot_events(&dir);
    // The configuration the run resolved and flew.
    let config = skyloop_types::Config::load(&dir.join("config.toml")).unwrap();
    let hil = &config.hil;
    let budget = skyloop_launcher::link::budget(hil);
    let duration = config.scenario.duration_s;
    let (down, up) = (
        line.stats.to_bridge.bytes_out as f64 / duration,
        line.stats.to_vehicle.bytes_out as f64 / duration,
    );
    let t = link.timing;
    println!(
        "MAVLink HIL over 921600 baud: 3D RMS after 15 s {e_hil:.4} m (simulation {e_sim:.4} m, ratio {:.2}); TIMESYNC round trip p50 {:.0} us, p99 {:.0} us, max {:.0} us; jitter p50 {:.0} us, p99 {:.0} us; states {} received, {} lost; line {down:.0} B/s down, {up:.0} B/s up (budget {:.0}, {:.0}); autopilot: {events:?}",
        e_hil / e_sim,
        t.round_trip.p50_us,
        t.round_trip.p99_us,
        t.round_trip.max_us,
        t.jitter.p50_us,
        t.jitter.p99_us,
        link.states.received,
        link.states.lost,
        budget.down,
        budget.up,
    );
    assert!(
        e_hil <= 1.5 * e_sim,
        "MAVLink HIL 3D RMS {e_hil} m is more than 1.5x the simulation's {e_sim} m"
    );
    let expected = duration * hil.state_rate_hz;
    assert!(
        link.states.received as f64 >= 0.97 * expected,
        "{} of {expected} states",
        link.states.received
    );
    assert_eq!(link.corrupt_total(), 0, "{:?}", link.corrupt);
    assert!(t.round_trip.count as f64 >= 0.9 * duration * hil.mavlink.timesync_hz);
    // The handshake: OFFBOARD accepted (a stream was running), then arming, nothing refused,
    // no failsafe.
    let what: Vec<(&str, &str)> = events
        .iter()
        .map(|e| (e.what.as_str(), e.result.as_str()))
        .collect();
    assert_eq!(
        what,
        [
            ("MAV_CMD_DO_SET_MODE", "MAV_RESULT_ACCEPTED"),
            ("MAV_CMD_COMPONENT_ARM_DISARM", "MAV_RESULT_ACCEPTED")
        ],
        "{hil_log}"
    );
    assert!(events[0].at_s >= hil.mavlink.stream_before_offboard_s);
    assert!(vehicle_reports(&dir).iter().all(|r| r.failsafe.is_empty()));
    // The budget is what the line carried: the frames as counted, plus the repeats of no kind.
    for (what, carried, budgeted) in [("down", down, budget.down), ("up", up, budget.up)] {
        assert!(
            carried <= budgeted && carried >= 0.95 * budgeted,
            "{what}: {carried:.0} B/s on the line against a budget of {budgeted:.0}"
        );
    }
    assert_clean("hilmav", &dir);
}

/// Over MAVLink, a blackout of the line: the emulated PX4 loses its offboard stream, leaves
/// OFFBOARD for AUTO.LAND and descends (the failsafe the states carry); when the line returns
/// the companion sees the mode, asks for OFFBOARD again, and the flight goes on.
#[test]
fn over_mavlink_a_blackout_lands_and_the_companion_takes_offboard_back() {
    let _alone = one_flight();
    let (start, length) = (6.0, 1.0);
    let flight = Flight::start(
        "hilmavblack",
        Some(&mavlink_launch(
            &[],
            &format!("[config.hil.faults]\nblackouts = [[{start}, {length}]]\n"),
        )),
        &["--duration", "14"],
    );
    let dir = flight.dir.clone();
    let landed = flight.land();
    let summary = landed.summary();
    let hil = HilParams::default();
    let events = autopilot_events(&dir);
    let failsafe = events
        .iter()
        .position(|e| e.what == "failsafe")
        .unwrap_or_else(|| panic!("no failsafe: {events:?}"));
    assert_eq!(events[failsafe].result, "AUTO.LAND");
    assert!(
        events[failsafe]
            .reason
            .as_deref()
            .is_some_and(|r| r.contains("offboard lost")),
        "{events:?}"
    );
    let back = events[failsafe..]
        .iter()
        .find(|e| e.what == "MAV_CMD_DO_SET_MODE" && e.result == "MAV_RESULT_ACCEPTED")
        .unwrap_or_else(|| panic!("OFFBOARD never taken back: {events:?}"));
    let vehicle = &vehicle_reports(&dir)[0];
    let engaged = vehicle.failsafe.iter().find(|c| c.engaged).unwrap();
    let cleared = vehicle.failsafe.iter().find(|c| !c.engaged).unwrap();
    assert!(
        engaged.command_age_s >= hil.onboard_timeout_s
            && engaged.command_age_s <= hil.onboard_timeout_s + 0.01,
        "{engaged:?}"
    );
    // Back within the retry period after the line returns (the stream must run again first).
    let dark = back.at_s - events[failsafe].at_s;
    assert!(
        dark >= length - 0.2 && dark <= length + hil.mavlink.retry_s + 0.3,
        "OFFBOARD back {dark} s after the failsafe (blackout {length} s)"
    );
    let log = skyloop_logger::read_log(dir.join("run.mcap")).unwrap();
    assert_finite(&log.states);
    // The failsafe went into the states the ground got, and out again.
    let flagged = |s: &VehicleState| s.header.flags & flags::FAILSAFE != 0;
    let first = log
        .states
        .iter()
        .position(flagged)
        .expect("a FAILSAFE state on the ground");
    assert!(log.states[first..].iter().any(|s| !flagged(s)));
    assert!(cleared.tick > engaged.tick);
    println!(
        "MAVLink blackout {length} s: the emulated PX4 lost offboard after {:.0} ms without a setpoint, OFFBOARD back {:.0} ms after; 3D RMS {:.4} m",
        engaged.command_age_s * 1e3,
        dark * 1e3,
        summary["rms"]["xyz"].as_f64().unwrap()
    );
    assert_clean("hilmavblack", &dir);
}

/// The actuator cut (attitude control on the ground) needs the state at the attitude rate,
/// which 921600 baud cannot carry (the launch file is refused, naming the field and the limit);
/// on a 3 Mbaud line it flies.
#[test]
fn actuator_cut_is_refused_at_921600_baud_and_flies_at_3_mbaud() {
    let _alone = one_flight();
    let cut = [
        ("cut", "\"actuator\""),
        ("state_rate_hz", "1000.0"),
        ("position_rate_hz", "1000.0"),
    ];
    let nodes = "[[nodes]]\nkind = \"attitude\"\n";
    let refused = Flight::start("hilactref", Some(&hil_launch(&cut, nodes)), &[]).land();
    assert!(!refused.status.success());
    let log = refused.log();
    assert!(
        log.contains("hil.state_rate_hz") && log.contains("921600"),
        "{log}"
    );

    let launch = hil_launch(&[&cut[..], &[("baud", "3000000")]].concat(), nodes);
    let flight = Flight::start("hilact", Some(&launch), &["--duration", "20"]);
    let dir = flight.dir.clone();
    let summary = flight.land().summary();
    let sim = sim(&["--duration", "20"]);
    let (e_hil, e_sim) = (
        summary["rms"]["xyz"].as_f64().unwrap(),
        sim["rms"]["xyz"].as_f64().unwrap(),
    );
    let link: LinkReport = read(&dir.join(REPORT_FILE));
    println!(
        "actuator cut over 3 Mbaud: 3D RMS {e_hil:.4} m (simulation {e_sim:.4} m); one-way latency p50 {:.0} us, p99 {:.0} us",
        link.timing.one_way.p50_us, link.timing.one_way.p99_us
    );
    assert!(
        e_hil <= 1.5 * e_sim,
        "actuator cut 3D RMS {e_hil} m vs simulation {e_sim} m"
    );
    assert!(
        link.states.received as f64 >= 0.9 * 20.0 * 1000.0,
        "{:?}",
        link.states
    );
    assert_clean("hilact", &dir);
}

/// Bit flips, drops, duplicates and truncations on the line: the ground accepts only states the
/// vehicle sent (each the exact f32 of a sent one), every state stays finite, and the flight goes on.
#[test]
fn no_corrupted_sample_is_ever_accepted() {
    let _alone = one_flight();
    let faults =
        "[config.hil.faults]\nflip = 1e-5\ndrop = 5e-6\nduplicate = 5e-6\ntruncate = 2e-5\n";
    let emulator = "[[nodes]]\nkind = \"vehicle-emulator\"\nargs = [\"--record\"]\n";
    let launch =
        hil_launch(&[], faults).replace("[[nodes]]\nkind = \"vehicle-emulator\"\n", "") + emulator;
    let flight = Flight::start("hilflip", Some(&launch), &["--duration", "20"]);
    let dir = flight.dir.clone();
    let summary = flight.land().summary();
    let line: LineReport = read(&dir.join(LINE_FILE));
    let injected = line.stats.to_bridge.faults;
    assert!(
        injected.flipped + injected.truncated > 0,
        "the line injected nothing: {injected:?}"
    );
    let boot = vehicle_reports(&dir)[0].boot;
    let sent: Vec<LinkState> =
        postcard::from_bytes(&std::fs::read(dir.join(sent_file(boot))).unwrap()).unwrap();
    let by_seq: std::collections::BTreeMap<u64, VehicleState> = sent
        .iter()
        .map(|s| (u64::from(s.seq), s.to_state(0.001)))
        .collect();
    let log = skyloop_logger::read_log(dir.join("run.mcap")).unwrap();
    assert!(!log.states.is_empty());
    for s in &log.states {
        let want = by_seq
            .get(&s.header.seq)
            .unwrap_or_else(|| panic!("state {} was never sent", s.header.seq));
        // When the line is down at the end, the bridge ends the graph with the last state it
        // has, flagged END | STALE_INPUT by itself.
        let bridge_end = flags::END | flags::STALE_INPUT;
        let flags = if s.header.flags & bridge_end == bridge_end {
            s.header.flags & !bridge_end | (want.header.flags & flags::END)
        } else {
            s.header.flags
        };
        assert_eq!(
            (s.p, s.v, s.q, s.omega, flags),
            (want.p, want.v, want.q, want.omega, want.header.flags),
            "state {} differs from the one sent",
            s.header.seq
        );
    }
    assert_finite(&log.states);
    let link: LinkReport = read(&dir.join(REPORT_FILE));
    println!(
        "line faults to the bridge {injected:?}; bridge: {} states accepted, {} lost, refused {:?}; {} of {} sent states reached the log; link transitions {:?}; 3D RMS {:.4} m",
        link.states.received,
        link.states.lost,
        link.corrupt,
        log.states.len(),
        sent.len(),
        link.transitions.iter().map(|t| t.to).collect::<Vec<_>>(),
        summary["rms"]["xyz"].as_f64().unwrap()
    );
    assert_clean("hilflip", &dir);
}

/// A 2 s blackout of the line in flight: the bridge holds the last command, then flags
/// failsafe at `hil.hold_s`; the vehicle levels and descends after `hil.onboard_timeout_s`;
/// both clear when the line returns and the flight goes on.
#[test]
fn failsafe_engages_within_its_deadline_after_a_blackout_and_the_link_recovers() {
    let _alone = one_flight();
    let (start, length) = (6.0, 2.0);
    let flight = Flight::start(
        "hilblack",
        Some(&hil_launch(
            &[],
            &format!("[config.hil.faults]\nblackouts = [[{start}, {length}]]\n"),
        )),
        &["--duration", "16"],
    );
    let dir = flight.dir.clone();
    let landed = flight.land();
    let summary = landed.summary();
    let hil = HilParams::default();
    let line: LineReport = read(&dir.join(LINE_FILE));
    let link: LinkReport = read(&dir.join(REPORT_FILE));
    let (dark, light) = (line.opened_s + start, line.opened_s + start + length);
    let to = |state: u32| {
        link.transitions
            .iter()
            .find(|t| t.to == state && t.at_s >= dark)
            .unwrap_or_else(|| panic!("no transition to {state}: {:?}", link.transitions))
    };
    let (holding, failsafe) = (to(HOLDING), to(FAILSAFE));
    let back = link
        .transitions
        .iter()
        .find(|t| t.to == UP && t.at_s > failsafe.at_s)
        .unwrap_or_else(|| panic!("the link never came back: {:?}", link.transitions));
    // The bridge's deadline is its own: hold_s of silence, checked every state period.
    let period = 1.0 / hil.state_rate_hz;
    assert!(holding.at_s < failsafe.at_s);
    assert!(
        failsafe.silence_s >= hil.hold_s && failsafe.silence_s <= hil.hold_s + 2.0 * period + 0.02,
        "bridge failsafe after {} s of silence",
        failsafe.silence_s
    );
    // The line goes dark at `dark`; the last state before it may still be on the wire.
    assert!(
        failsafe.at_s - dark <= hil.hold_s + 0.05,
        "bridge failsafe {} s after the blackout began",
        failsafe.at_s - dark
    );
    let vehicle = &vehicle_reports(&dir)[0];
    let engaged = vehicle
        .failsafe
        .iter()
        .find(|c| c.engaged)
        .expect("the vehicle's failsafe engaged");
    let cleared = vehicle
        .failsafe
        .iter()
        .find(|c| !c.engaged)
        .expect("the vehicle's failsafe cleared");
    assert!(
        engaged.command_age_s >= hil.onboard_timeout_s
            && engaged.command_age_s <= hil.onboard_timeout_s + 0.01,
        "{engaged:?}"
    );
    assert!(
        engaged.at_s - dark <= hil.onboard_timeout_s + 0.05,
        "on-board failsafe {} s after the blackout began",
        engaged.at_s - dark
    );
    // Recovery: the Zenoh session may have lapsed (lease 1 s < 2 s of blackout) and is set up
    // again: retry period, open timeout and a lease's worth of slack.
    let recovery = (hil.retry_ms + hil.open_timeout_ms + hil.lease_ms) as f64 * 1e-3;
    assert!(
        back.at_s >= light - 0.01 && back.at_s - light <= recovery,
        "link back {} s after the line returned",
        back.at_s - light
    );
    assert!(
        cleared.at_s > engaged.at_s && cleared.at_s - light <= recovery + hil.onboard_timeout_s
    );
    let log = skyloop_logger::read_log(dir.join("run.mcap")).unwrap();
    assert_finite(&log.states);
    // The log holds the link's status at every change: the failsafe and the recovery.
    let states: Vec<u32> = log.link_status.iter().map(|s| s.state).collect();
    assert!(
        states.windows(2).any(|w| w == [FAILSAFE, UP]),
        "link status in the log: {states:?}"
    );
    assert!(log.link_status.last().unwrap().latency_p50_us > 0.0);
    // The failsafe descended at its rate for the time it flew: the altitude lost between the
    // last state before it and the first after it, within a tenth of a metre of settling.
    let before = log
        .states
        .iter()
        .rev()
        .find(|s| s.header.seq < engaged.tick)
        .expect("a state before the failsafe");
    let after = log
        .states
        .iter()
        .find(|s| s.header.seq > cleared.tick)
        .expect("a state after the failsafe");
    let flown = (after.header.seq - before.header.seq) as f64 * 1e-3;
    let rate = skyloop_types::Failsafe::default().descent_rate_mps;
    let descent = before.p[2] - after.p[2];
    assert!(
        descent <= rate * flown + 0.1 && descent >= 0.5 * rate * (cleared.at_s - engaged.at_s),
        "descended {descent} m in {flown} s at {rate} m/s"
    );
    println!(
        "blackout {length} s: bridge holding after {:.0} ms, failsafe after {:.0} ms of silence; vehicle failsafe after {:.0} ms without a command; link back {:.0} ms after the line, vehicle failsafe cleared {:.0} ms after; descended {descent:.3} m; 3D RMS {:.4} m",
        holding.silence_s * 1e3,
        failsafe.silence_s * 1e3,
        engaged.command_age_s * 1e3,
        (back.at_s - light) * 1e3,
        (cleared.at_s - light) * 1e3,
        summary["rms"]["xyz"].as_f64().unwrap()
    );
    assert_clean("hilblack", &dir);
}

/// The emulator killed in flight (a vehicle's software crash): the launcher restarts it, the
/// bridge sees the new boot, resets its sequence and timing, and the flight goes on.
#[test]
fn an_emulator_restart_is_detected_and_handled() {
    let _alone = one_flight();
    let flight = Flight::start("hilboot", Some(&hil_launch(&[], "")), &["--duration", "16"]);
    let dir = flight.dir.clone();
    let up = flight.wait_line(
        0,
        &["vehicle link: connecting -> up"],
        Duration::from_secs(20),
    );
    std::thread::sleep(Duration::from_secs(4));
    let killed = signal(wait_for_node(&dir, "vehicle-emulator"), Signal::SIGKILL);
    let seen = flight.wait_line(killed, &["the vehicle restarted"], Duration::from_secs(15));
    let landed = flight.land();
    let summary = landed.summary();
    let link: LinkReport = read(&dir.join(REPORT_FILE));
    assert_eq!(link.restarts.len(), 1, "{:?}", link.restarts);
    let restart = link.restarts[0];
    assert_ne!(restart.from_boot, restart.to_boot);
    let reports = vehicle_reports(&dir);
    assert_eq!(
        reports.len(),
        1,
        "only the restarted boot lives to write its report"
    );
    assert_eq!(reports[0].boot, restart.to_boot);
    assert!(
        reports[0].first_tick > 1000 && reports[0].first_tick <= restart.seq,
        "the restarted vehicle resumes the flight (tick {}), it does not start it over",
        reports[0].first_tick
    );
    let back = link
        .transitions
        .iter()
        .find(|t| t.to == UP && t.at_s >= restart.at_s - 0.01);
    assert!(
        back.is_some() || link.transitions.last().is_some_and(|t| t.to == UP),
        "{:?}",
        link.transitions
    );
    let log = skyloop_logger::read_log(dir.join("run.mcap")).unwrap();
    assert_finite(&log.states);
    assert!(
        log.states.last().unwrap().header.seq >= 15_900,
        "the flight ran to its end"
    );
    println!(
        "emulator SIGKILL {:.0} ms after link up: restart seen {:.0} ms after the kill (new boot {} from tick {}); 3D RMS {:.4} m",
        ms(killed - up),
        ms(seen - killed),
        restart.to_boot,
        restart.seq,
        summary["rms"]["xyz"].as_f64().unwrap()
    );
    assert_clean("hilboot", &dir);
}
