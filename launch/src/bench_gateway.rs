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
use serde::Serialize;
use skyloop_hil_bridge::station::Station;
use skyloop_hil_bridge::wire;
use skyloop_types::VehicleState;
use zenoh::Wait;

use crate::bench::Distribution;

/// Seconds the graph runs before the measurement starts (start-up, session, subscriptions).
const WARM_UP_S: f64 = 3.0;

#[derive(Debug, Serialize)]
pub struct GatewayHop {
    pub seconds: f64,
    pub received: usize,
    /// Ticks between the first and last received that never arrived.
    pub dropped: u64,
    pub latency: Distribution,
}

fn launch_text(endpoint: &str, seconds: f64) -> String {
    let nodes: String = ["plant", "wind", "mission", "position", "attitude", "logger", "gateway"].iter().map(|k| format!("[[nodes]]\nkind = \"{k}\"\n\n")).collect();
    format!(
        "mode = \"realtime\"\n[config.scenario]\nduration_s = {}\n[config.gateway]\nlisten = [\"{endpoint}\"]\n[config.gateway.rates_hz]\nstate = 1000000.0\n\n{nodes}",
        seconds + WARM_UP_S + 2.0
    )
}

pub fn run(seconds: f64, dir: &Path) -> anyhow::Result<GatewayHop> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let port = std::net::TcpListener::bind("127.0.0.1:0")?.local_addr()?.port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let file = dir.join("gateway-bench.toml");
    std::fs::write(&file, launch_text(&endpoint, seconds))?;
    let vehicle = format!("gwbench{}", std::process::id());
    let mut child = Command::new(std::env::current_exe()?)
        .args(["run", file.to_str().unwrap_or_default(), "--vehicle", &vehicle, "--out"])
        .arg(dir.join("graph-run"))
        .arg("--json")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .context("starting the graph")?;
    let outcome = measure(&endpoint, &vehicle, seconds);
    let status = child.wait()?;
    let hop = outcome?;
    anyhow::ensure!(status.success(), "the graph under the gateway failed ({status})");
    // Its log is a few MB per second and of no use here.
    let _ = std::fs::remove_dir_all(dir.join("graph-run"));
    Ok(hop)
}

fn measure(endpoint: &str, vehicle: &str, seconds: f64) -> anyhow::Result<GatewayHop> {
    let deadline = Instant::now() + Duration::from_secs(20);
    let station = loop {
        match Station::connect(endpoint, vehicle, "bench", &toml::Table::new()) {
            Ok(s) => break s,
            Err(e) if Instant::now() > deadline => return Err(e.context("the gateway never came up")),
            Err(_) => std::thread::sleep(Duration::from_millis(100)),
        }
    };
    let got: Arc<Mutex<Vec<(u64, u64)>>> = Arc::default();
    let sink = got.clone();
    let recording = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let on = recording.clone();
    let key = wire::telemetry_key(vehicle, skyloop_types::topics::STATE);
    let _sub = station
        .session()
        .declare_subscriber(key)
        .callback(move |sample| {
            let now = skyloop_runtime::monotonic_ns();
            if on.load(std::sync::atomic::Ordering::Relaxed)
                && let Ok(s) = wire::decode::<VehicleState>(&sample.payload().to_bytes())
            {
                sink.lock().expect("not poisoned").push((s.header.seq, now.saturating_sub(s.header.t_pub_ns)));
            }
        })
        .wait()
        .map_err(|e| anyhow::anyhow!("subscribing: {e}"))?;
    std::thread::sleep(Duration::from_secs_f64(WARM_UP_S));
    recording.store(true, std::sync::atomic::Ordering::Relaxed);
    std::thread::sleep(Duration::from_secs_f64(seconds));
    recording.store(false, std::sync::atomic::Ordering::Relaxed);
    let samples = std::mem::take(&mut *got.lock().expect("not poisoned"));
    let (first, last) = (samples.iter().map(|s| s.0).min().unwrap_or(0), samples.iter().map(|s| s.0).max().unwrap_or(0));
    let mut seqs: Vec<u64> = samples.iter().map(|s| s.0).collect();
    seqs.sort_unstable();
    seqs.dedup();
    let dropped = if samples.is_empty() { 0 } else { (last - first + 1) - seqs.len() as u64 };
    Ok(GatewayHop {
        seconds,
        received: samples.len(),
        dropped,
        latency: Distribution::of("shared memory -> gateway -> Zenoh subscriber (tcp loopback)", samples.iter().map(|s| s.1).collect()),
    })
}
