//! The gateway hop: from the plant's publication in shared memory to a Zenoh subscriber on
//! loopback, at the graph's 1 kHz, as a latency distribution with the samples lost, over plain
//! TCP and over the secure transports of [`pki`](super::pki).
//!
//! A real-time graph (every node, plus the gateway with the state's rate limit above 1 kHz)
//! runs as a child `skyloop run`; this process is the ground station. Both read
//! `CLOCK_MONOTONIC`, so `now − header.t_pub_ns` at the subscriber's callback is the hop.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::Context;
use skyloop_bridge::wire;
use skyloop_types::VehicleState;
use skyloop_zenoh_bridge::gateway::station::Station;
use skyloop_zenoh_bridge::keys;
use zenoh::Wait;

use super::pki::{Pki, Scheme};
use super::{Case, Group, Plan, VEHICLE};
use skyloop_runtime::stats::Latency;

/// Seconds the graph runs before the measurement starts (start-up, session, subscriptions).
const WARM_UP_S: f64 = 2.0;

/// A real-time graph with a gateway, run as a child `skyloop run` in its own folder.
pub struct Graph {
    child: Child,
    dir: PathBuf,
    /// What the graph's processes said (stderr), for an error's explanation.
    said: PathBuf,
    pub endpoint: String,
}

impl Graph {
    /// Every node plus a gateway on `scheme` at 127.0.0.1, for `seconds` after the warm-up;
    /// `gateway` goes into `[config.gateway]` and `zenoh` (the gateway's Zenoh tables) after it.
    pub fn start(
        dir: &Path,
        vehicle: &str,
        scheme: Scheme,
        seconds: f64,
        gateway: &str,
        zenoh: &str,
    ) -> anyhow::Result<Self> {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let port = crate::net::free_port(scheme.protocol())?;
        let endpoint = format!("{}/127.0.0.1:{port}", scheme.name());
        let nodes: String = [
            "plant", "wind", "mission", "position", "attitude", "logger", "gateway",
        ]
        .iter()
        .map(|k| format!("[[nodes]]\nkind = \"{k}\"\n\n"))
        .collect();
        let text = format!(
            "mode = \"realtime\"\n[config.scenario]\nduration_s = {}\n[config.gateway]\nlisten = [\"{endpoint}\"]\n{gateway}\n{zenoh}\n{nodes}",
            seconds + WARM_UP_S + 1.0
        );
        let file = dir.join("gateway-bench.toml");
        std::fs::write(&file, text)?;
        let said = dir.join("graph.log");
        let log =
            std::fs::File::create(&said).with_context(|| format!("creating {}", said.display()))?;
        let child = Command::new(std::env::current_exe()?)
            .args([
                "run",
                file.to_str().unwrap_or_default(),
                "--vehicle",
                vehicle,
                "--out",
            ])
            .arg(dir.join("graph-run"))
            .arg("--json")
            .stdout(Stdio::null())
            .stderr(log)
            .spawn()
            .context("starting the graph")?;
        Ok(Self {
            child,
            dir: dir.into(),
            said,
            endpoint,
        })
    }

    /// `e` with the last lines the graph's processes said: why a gateway never came up is
    /// there, not in the station's timeout.
    pub fn explain(&self, e: anyhow::Error) -> anyhow::Error {
        let text = std::fs::read_to_string(&self.said).unwrap_or_default();
        let lines: Vec<&str> = text.lines().collect();
        let last = lines[lines.len().saturating_sub(12)..].join("\n");
        e.context(format!(
            "the graph's last words ({}):\n{last}",
            self.said.display()
        ))
    }

    /// Waits for the graph to end; its folder goes (a log of a few MB per second, of no use here).
    pub fn finish(mut self) -> anyhow::Result<()> {
        let status = self.child.wait()?;
        anyhow::ensure!(
            status.success(),
            "the graph under the gateway failed ({status})"
        );
        let _ = std::fs::remove_dir_all(&self.dir);
        Ok(())
    }

    /// Stops the graph before its end (SIGTERM: every node stops cleanly), then as [`finish`](Self::finish).
    pub fn stop(mut self) -> anyhow::Result<()> {
        let pid = nix::unistd::Pid::from_raw(self.child.id() as i32);
        let _ = nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGTERM);
        self.child.wait()?;
        let _ = std::fs::remove_dir_all(&self.dir);
        Ok(())
    }
}

/// Connects once the gateway listens (its session comes up after the graph's start).
pub fn until_connected(
    endpoint: &str,
    vehicle: &str,
    name: &str,
    extra: &toml::Table,
) -> anyhow::Result<Station> {
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        match Station::connect(endpoint, vehicle, name, extra) {
            Ok(s) => return Ok(s),
            Err(e) if Instant::now() > deadline => {
                return Err(e.context("the gateway never came up"));
            }
            Err(_) => std::thread::sleep(Duration::from_millis(100)),
        }
    }
}

/// The gateway hop over `scheme` as a case of the suite, measured for `plan.opts.realtime_s`.
pub fn case(plan: &Plan, under_load: bool, scheme: Scheme) -> anyhow::Result<Case> {
    let dir = plan.out.join(format!("gateway-{}", scheme.name()));
    let pki = Pki::new(&dir.join("pki"))?;
    let (zenoh, station) = match scheme {
        Scheme::Tcp => (String::new(), toml::Table::new()),
        _ => (
            pki.gateway_toml(),
            pki.station("station", "operator", "operator-secret"),
        ),
    };
    let vehicle = format!("{VEHICLE}gw{}", scheme.name());
    let seconds = plan.opts.realtime_s;
    let graph = Graph::start(
        &dir,
        &vehicle,
        scheme,
        seconds,
        "[config.gateway.rates_hz]\nstate = 1000000.0\n",
        &zenoh,
    )?;
    let hop = measure(&graph.endpoint, &vehicle, &station, seconds).map_err(|e| graph.explain(e));
    graph.finish()?;
    Ok(Case {
        group: Group::Gateway,
        name: match scheme {
            Scheme::Tcp => "iceoryx2 → gateway → Zenoh subscriber (tcp loopback)".into(),
            s => format!(
                "iceoryx2 → gateway → Zenoh subscriber ({} loopback, mTLS + password)",
                s.name()
            ),
        },
        under_load,
        latency: hop?,
    })
}

fn measure(
    endpoint: &str,
    vehicle: &str,
    extra: &toml::Table,
    seconds: f64,
) -> anyhow::Result<Latency> {
    let station = until_connected(endpoint, vehicle, "bench", extra)?;
    let latency: Arc<Mutex<Option<Latency>>> = Arc::default();
    let sink = latency.clone();
    let key = keys::telemetry_key(vehicle, &skyloop_types::topics::STATE);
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
