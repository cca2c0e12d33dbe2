//! The bench's own processes. A peer is the `skyloop` binary re-run as the hidden `skyloop
//! bench-peer SPEC` with its spec as JSON; what it measures is its role, which the crate root
//! names (`Role`), so this module knows no case; it measures, prints one JSON report line on stdout, then
//! keeps its ports open until its stdin closes (so no sample in flight is taken away), and
//! dies with the bench (PR_SET_PDEATHSIG). The bench kills whatever is left on every path.

use std::io::{BufRead, BufReader, Read, Write};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use skyloop_runtime::{cleanup_dead_nodes, remove_prefix_files};

use super::rt::{self, RtStatus};
use skyloop_runtime::stats::Latency;

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PeerSpec<R> {
    /// Shown in errors and in the `--rt` report.
    pub name: String,
    /// `--rt`: SCHED_FIFO, mlockall and pinning to `cpu`.
    pub rt: bool,
    pub cpu: Option<usize>,
    pub role: R,
}

/// Named latency series.
pub type Series = Vec<(String, Latency)>;

/// What a peer prints when it is done.
#[derive(Debug, Serialize, Deserialize)]
pub struct PeerReport {
    pub rt: Option<RtStatus>,
    pub series: Series,
}

/// The peer side of `skyloop bench-peer SPEC`: `measure` does what the role says.
pub fn serve<R: DeserializeOwned>(
    spec_json: &str,
    measure: impl FnOnce(&R) -> anyhow::Result<Series>,
) -> anyhow::Result<()> {
    let spec: PeerSpec<R> =
        serde_json::from_str(spec_json).context("reading the bench peer's spec")?;
    let rt = spec.rt.then(|| rt::apply(&spec.name, spec.cpu));
    let series = measure(&spec.role)?;
    let mut out = std::io::stdout().lock();
    writeln!(
        out,
        "{}",
        serde_json::to_string(&PeerReport { rt, series })?
    )?;
    out.flush()?;
    // Keep the ports (and the samples they hold for others) until the bench has every report.
    std::io::stdin().read_to_end(&mut Vec::new())?;
    Ok(())
}

/// The bench side of a running peer.
pub struct Peer {
    name: String,
    child: Child,
    stdin: Option<ChildStdin>,
    report: mpsc::Receiver<std::io::Result<String>>,
}

impl Peer {
    pub fn spawn<R: Serialize>(spec: &PeerSpec<R>) -> anyhow::Result<Self> {
        let exe = std::env::current_exe().context("locating the skyloop binary")?;
        let mut cmd = Command::new(exe);
        cmd.arg("bench-peer")
            .arg(serde_json::to_string(spec)?)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped());
        // The peer dies with the bench, never orphaned.
        skyloop_runtime::signals::terminate_with_parent(&mut cmd);
        let mut child = cmd
            .spawn()
            .with_context(|| format!("starting bench peer {}", spec.name))?;
        let stdin = child.stdin.take();
        let stdout = child.stdout.take().context("the peer's stdout")?;
        let (tx, report) = mpsc::channel();
        std::thread::spawn(move || {
            let mut line = String::new();
            let _ = tx.send(BufReader::new(stdout).read_line(&mut line).map(|_| line));
        });
        Ok(Self {
            name: spec.name.clone(),
            child,
            stdin,
            report,
        })
    }

    /// Waits up to `timeout` for the peer's report.
    pub fn report(&mut self, timeout: Duration) -> anyhow::Result<PeerReport> {
        let line = match self.report.recv_timeout(timeout) {
            Ok(line) => line.with_context(|| format!("reading the report of {}", self.name))?,
            Err(_) => bail!("bench peer {} gave no report within {timeout:?}", self.name),
        };
        if line.trim().is_empty() {
            let status = self.child.wait().map(|s| s.to_string()).unwrap_or_default();
            bail!(
                "bench peer {} ended without a report ({status}; its error is above)",
                self.name
            );
        }
        serde_json::from_str(&line).with_context(|| format!("parsing the report of {}", self.name))
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        drop(self.stdin.take());
        let deadline = Instant::now() + Duration::from_secs(2);
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Collects every peer's report, in order; the peers stay up until all have reported.
pub fn reports(peers: &mut [Peer], timeout: Duration) -> anyhow::Result<Vec<PeerReport>> {
    let deadline = Instant::now() + timeout;
    peers
        .iter_mut()
        .map(|p| p.report(deadline.saturating_duration_since(Instant::now())))
        .collect()
}

/// An iceoryx2 prefix of the bench: unique, and its files removed when dropped (declare it
/// before the peers that use it, so that they are gone first).
pub struct Prefix(pub String);

impl Prefix {
    pub fn new(tag: &str) -> Self {
        Self(skyloop_runtime::unique_prefix(tag))
    }
}

impl Drop for Prefix {
    fn drop(&mut self) {
        if let Err(e) = cleanup_dead_nodes(&self.0) {
            tracing::warn!("cleaning dead nodes of {}: {e}", self.0);
        }
        if let Err(e) = remove_prefix_files(&self.0) {
            tracing::warn!("removing the files of {}: {e}", self.0);
        }
    }
}
