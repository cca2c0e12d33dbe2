//! The gateway hop: from the plant's publication in shared memory to a Zenoh subscriber on
//! loopback, at the graph's 1 kHz, as a latency distribution with the samples lost.
//!
//! A real-time graph (every node, plus the gateway with the state's rate limit above 1 kHz) runs as a child `skyloop run`; this process is the ground station. Both read
//! `CLOCK_MONOTONIC`, so `now − header.t_pub_ns` at the subscriber's callback is the hop.

use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::Context;
use skyloop_hil_bridge::gateway::station::Station;
use skyloop_hil_bridge::wire;
use skyloop_types::VehicleState;
use zenoh::Wait;

use super::{Case, Group, Plan, VEHICLE};
use skyloop_runtime::stats::Latency;

/// Seconds the graph runs before the measurement starts (start-up, session, subscriptions).
const WARM_UP_S: f64 = 2.0;

fn launch_text(endpoint: &str, seconds: f64) -> String {
    let nodes: String = [
        "plant", "wind", "mission", "position", "attitude", "logger", "gateway",
    ]
    .iter()
    .map(|k| format!("[[nodes]]\nkind = \"{k}\"\n\n"))
    .collect();
    format!(
        "mode = \"realtime\"\n[config.scenario]\nduration_s = {}\n[config.gateway]\nlisten = [\"{endpoint}\"]\n[config.gateway.rates_hz]\nstate = 1000000.0\n\n{nodes}",
        seconds + WARM_UP_S + 1.0
    )
}

/// The gateway hop as a case of the suite, measured for `plan.opts.realtime_s`.
pub fn case(plan: &Plan, under_load: bool) -> anyhow::Result<Case> {
    let latency = run(plan.opts.realtime_s, &plan.out.join("gateway-run"))?;
    Ok(Case {
        group: Group::Gateway,
        name: "iceoryx2 → gateway → Zenoh subscriber (tcp loopback)".into(),
        under_load,
        latency,
    })
}

fn run(seconds: f64, dir: &Path) -> anyhow::Result<Latency> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let port = std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let file = dir.join("gateway-bench.toml");
    std::fs::write(&file, launch_text(&endpoint, seconds))?;
    let vehicle = format!("{VEHICLE}gw");
    let mut child = Command::new(std::env::current_exe()?)
        .args([
            "run",
            file.to_str().unwrap_or_default(),
            "--vehicle",
            &vehicle,
            "--out",
        ])
        .arg(dir.join("graph-run"))
        .arg("--json")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .context("starting the graph")?;
    let outcome = measure(&endpoint, &vehicle, seconds);
    let status = child.wait()?;
    let hop = outcome?;
    anyhow::ensure!(
        status.success(),
        "the graph under the gateway failed ({status})"
    );
    // Its log is a few MB per second and of no use here.
    let _ = std::fs::remove_dir_all(dir);
    Ok(hop)
}

fn measure(endpoint: &str, vehicle: &str, seconds: f64) -> anyhow::Result<Latency> {
    let deadline = Instant::now() + Duration::from_secs(20);
    let station = loop {
        match Station::connect(endpoint, vehicle, "bench", &toml::Table::new()) {
            Ok(s) => break s,
            Err(e) if Instant::now() > deadline => {
                return Err(e.context("the gateway never came up"));
            }
            Err(_) => std::thread::sleep(Duration::from_millis(100)),
        }
    };
    let latency: Arc<Mutex<Option<Latency>>> = Arc::default();
    let sink = latency.clone();
    let key = wire::telemetry_key(vehicle, &skyloop_types::topics::STATE);
    let _sub = station
        .session()
        .declare_subscriber(key)
        .callback(move |sample| {
            let now = skyloop_runtime::monotonic_ns();
            if let Some(l) = sink.lock().expect("not poisoned").as_mut()
                && let Ok(s) = wire::decode::<VehicleState>(&sample.payload().to_bytes())
            {
                l.record_stamps(s.header.seq, s.header.t_pub_ns, now);
            }
        })
        .wait()
        .map_err(|e| anyhow::anyhow!("subscribing: {e}"))?;
    std::thread::sleep(Duration::from_secs_f64(WARM_UP_S));
    *latency.lock().expect("not poisoned") = Some(Latency::new());
    std::thread::sleep(Duration::from_secs_f64(seconds));
    Ok(latency
        .lock()
        .expect("not poisoned")
        .take()
        .expect("set above"))
}
