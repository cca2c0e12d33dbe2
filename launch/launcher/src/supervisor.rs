//! `skyloop run`: starts every node of a launch file as its own process, shows progress,
//! supervises the children, and cleans up the run's shared memory whatever happens.

mod line;
mod locks;

use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use skyloop_logger::Summary;
use skyloop_logger::node::SUMMARY_FILE;
use skyloop_runtime::{
    NodeOptions, Runtime, SubscriberOptions, WaitOutcome, Waiter, cleanup_dead_nodes,
    reclaim_stale_runs, remove_prefix_files, shutdown_requested, unique_prefix,
};
use skyloop_types::{PTY_ENDPOINT, VehicleState, flags, source, topics};

use skyloop_runtime::graph::EXTERNAL_READS;
use skyloop_runtime::launch::failure_file;

use super::launchfile::{Launch, Mode, NodeSpec, OnExit, value_at};
use super::registry;
use line::Line;
pub use line::{LINE_FILE, LineReport};
use locks::{PidLock, install_reload_handler, lock_run_dir, lock_vehicle};

/// How often the launcher looks at its children when nothing else wakes it.
const POLL: Duration = Duration::from_millis(20);
/// How long children get to stop after SIGTERM before SIGKILL.
const GRACE: Duration = Duration::from_secs(3);

/// Where the launcher leaves the state a restarted plant resumes from (`skyloop node plant --resume`).
const RESUME_FILE: &str = "plant-resume.json";
/// A run stopped by SIGINT or SIGTERM: not a failure. Every node was stopped as at the end of a
/// flight, so the log and the summary hold what flew until then; the process exits 128 + the
/// signal's number (130 for Ctrl-C, 143 for SIGTERM), as shells report a process the signal
/// ended.
#[derive(Debug, thiserror::Error)]
#[error("stopped by {signal}: every node stopped, the log and summary keep what flew")]
pub struct Interrupted {
    pub signal: Signal,
}

impl Interrupted {
    fn now() -> Self {
        Self {
            signal: skyloop_runtime::shutdown_signal().unwrap_or(Signal::SIGINT),
        }
    }

    /// `128 + signal`, the shell's code for a process the signal ended.
    pub fn exit_code(&self) -> u8 {
        128 + self.signal as u8
    }
}

pub use skyloop_runtime::launch::{ENV_LAUNCH, ENV_NODE, ENV_PREFIX, ENV_VEHICLE};

struct Node {
    spec: NodeSpec,
    child: Option<Child>,
    restarts: u32,
    restart_at: Option<Instant>,
    finished: bool,
    /// When the running child started, and when its last heartbeat came (None: none yet).
    started_at: Instant,
    last_beat: Option<Instant>,
    /// Reported stalled, and not heard from since.
    silent: bool,
    /// Stopped on purpose to take a reloaded launch: started again as soon as it exits.
    reloading: bool,
}

impl Node {
    fn new(spec: &NodeSpec) -> Self {
        Self {
            spec: spec.clone(),
            child: None,
            restarts: 0,
            restart_at: None,
            finished: false,
            started_at: Instant::now(),
            last_beat: None,
            silent: false,
            reloading: false,
        }
    }

    fn label(&self) -> String {
        match &self.spec.exec {
            Some(e) => format!("{} ({e})", self.spec.id),
            None => self.spec.id.clone(),
        }
    }

    /// Whether it sends heartbeats: a built-in that joins shared memory, or a node in a role
    /// (the contract asks it to beat, as the built-in it replaces does).
    fn beats(&self) -> bool {
        match &self.spec.kind {
            Some(kind) => registry::find(kind).is_some_and(|b| b.kind.beats),
            None => self.spec.role.is_some(),
        }
    }

    /// The parts of a launch it is restarted for on a reload.
    fn reads(&self) -> &'static [&'static str] {
        match &self.spec.kind {
            Some(kind) => registry::find(kind).map_or(EXTERNAL_READS, |b| b.kind.reads),
            None => EXTERNAL_READS,
        }
    }
}

/// Re-reads the launch (file and command line) when the launcher gets SIGHUP.
type Reload = Box<dyn Fn() -> anyhow::Result<Launch>>;

/// A run in progress: its folder, its nodes, its prefix.
pub struct Supervisor {
    launch: Launch,
    launch_path: PathBuf,
    run_dir: PathBuf,
    nodes: Vec<Node>,
    reload: Option<Reload>,
    /// Real time: the newest state the plant published, from which a restarted plant resumes.
    last_state: Option<VehicleState>,
    /// HIL over the emulated serial line (`hil.listen = "pty"`): the line, alive as long as the run.
    line: Option<Line>,
    _vehicle: PidLock,
    _run_dir: PidLock,
}

const RUN_LAUNCH_FILE: &str = "launch.toml";

fn describe(status: ExitStatus) -> String {
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exited with code {c}"),
        (None, Some(sig)) => format!("was killed by signal {sig}"),
        _ => format!("ended ({status})"),
    }
}

fn terminate(child: &mut Child, signal: Signal) {
    // A child that already ended (ESRCH) has nothing left to stop.
    let _ = kill(Pid::from_raw(child.id() as i32), signal);
}

impl Supervisor {
    /// Resolves the run: unique prefix, run folder with the resolved launch for the nodes. A
    /// folder in use is refused, and one that holds an earlier run unless `replace`.
    pub fn prepare(mut launch: Launch, run_dir: &Path, replace: bool) -> anyhow::Result<Self> {
        let vehicle = lock_vehicle(&launch.vehicle)?;
        let run_dir_lock = lock_run_dir(run_dir, replace)?;
        // With the vehicle's lock held, any earlier run of it whose files are still there
        // crashed before it could remove them; nothing else would.
        let stale = reclaim_stale_runs(&launch.vehicle)
            .context("removing the shared memory of crashed runs")?;
        if !stale.is_empty() {
            tracing::warn!(
                files = stale.len(),
                "removed the shared memory that crashed runs of vehicle {:?} left behind",
                launch.vehicle
            );
        }
        launch.prefix = unique_prefix(&launch.vehicle);
        let launch_path = run_dir.join(RUN_LAUNCH_FILE);
        let nodes = launch.nodes.iter().map(Node::new).collect();
        let line = Self::open_line(&mut launch)?;
        let sup = Self {
            nodes,
            launch,
            launch_path,
            run_dir: run_dir.to_path_buf(),
            reload: None,
            last_state: None,
            line,
            _vehicle: vehicle,
            _run_dir: run_dir_lock,
        };
        sup.write_launch()?;
        Ok(sup)
    }

    /// The resolved launch and configuration in the run folder, which the nodes read.
    fn write_launch(&self) -> anyhow::Result<()> {
        std::fs::write(&self.launch_path, self.launch.to_toml())
            .with_context(|| format!("writing {}", self.launch_path.display()))?;
        std::fs::write(
            self.run_dir.join("config.toml"),
            self.launch.config.to_toml(),
        )?;
        Ok(())
    }

    /// On SIGHUP the launcher calls `reload` for the launch anew (the launch file re-read, the
    /// command line applied again). Valid changes are applied by restarting the nodes that read
    /// what changed; an invalid file is refused with its error, and the run goes on as it was.
    pub fn reload_with(&mut self, reload: impl Fn() -> anyhow::Result<Launch> + 'static) {
        self.reload = Some(Box::new(reload));
    }

    fn spawn(&self, spec: &NodeSpec) -> anyhow::Result<Child> {
        let mut cmd = match &spec.exec {
            Some(exec) => Command::new(exec),
            None => {
                let kind = spec.kind.as_deref().unwrap_or_default();
                let mut c =
                    Command::new(std::env::current_exe().context("locating the skyloop binary")?);
                c.arg("node")
                    .arg(kind)
                    .arg("--launch")
                    .arg(&self.launch_path)
                    .arg("--run-dir")
                    .arg(&self.run_dir);
                // A restarted plant continues the flight from the last state its predecessor
                // published, instead of starting it over at t = 0 from the initial state.
                // A restarted emulator likewise: the vehicle's physics went on while its software restarted.
                if let (true, Some(s)) = (
                    registry::find(kind).is_some_and(|b| b.resumes),
                    &self.last_state,
                ) {
                    let path = self.run_dir.join(RESUME_FILE);
                    std::fs::write(&path, serde_json::to_string(s)?)
                        .with_context(|| format!("writing {}", path.display()))?;
                    c.arg("--resume").arg(path);
                }
                c
            }
        };
        cmd.args(&spec.args)
            .env(ENV_PREFIX, &self.launch.prefix)
            .env(ENV_VEHICLE, &self.launch.vehicle)
            .env(ENV_LAUNCH, &self.launch_path)
            .env(ENV_NODE, &spec.id)
            .stdin(Stdio::null())
            .stdout(Stdio::null());
        skyloop_runtime::signals::terminate_with_parent(&mut cmd);
        cmd.spawn().with_context(|| {
            format!(
                "starting node {} ({})",
                spec.id,
                spec.exec.as_deref().unwrap_or("skyloop node")
            )
        })
    }

    /// Starts every node and supervises until the run ends; `progress(ticks)` reports the plant.
    pub fn run(&mut self, mut progress: impl FnMut(u64)) -> anyhow::Result<()> {
        let outcome = self.supervise(&mut progress);
        self.stop_all();
        if let Err(e) = self.write_line_report() {
            tracing::warn!("{e:#}");
        }
        let prefix = self.launch.prefix.clone();
        if let Err(e) = cleanup_dead_nodes(&prefix) {
            tracing::warn!("cleaning dead nodes of {prefix}: {e}");
        }
        remove_prefix_files(&prefix)
            .with_context(|| format!("removing the shared memory of {prefix}"))?;
        outcome
    }

    fn supervise(&mut self, progress: &mut impl FnMut(u64)) -> anyhow::Result<()> {
        install_reload_handler()?;
        let rt = Runtime::new(NodeOptions::new(
            &self.launch.vehicle,
            &self.launch.prefix,
            "launcher",
        ))?;
        let heartbeats = rt.subscriber_with(
            &topics::HEARTBEAT,
            SubscriberOptions {
                buffer_size: 32,
                history: 1,
                ..Default::default()
            },
        )?;
        let realtime = self.launch.mode == Mode::Realtime;
        // Only read, never waited on: the newest state stays in its one-slot queue.
        let state = realtime
            .then(|| {
                rt.subscriber_with(
                    &topics::STATE,
                    SubscriberOptions {
                        buffer_size: 1,
                        history: 1,
                        ..Default::default()
                    },
                )
            })
            .transpose()?;
        for i in 0..self.nodes.len() {
            self.start(i)?;
        }
        let mut waiter = Waiter::new()?;
        let list = waiter.attach(&[&heartbeats])?;
        let mut plant_ticks = 0;
        loop {
            if let WaitOutcome::Shutdown = list.wait(POLL)? {
                return Err(Interrupted::now().into());
            }
            while let Some(hb) = heartbeats.next()? {
                if hb.header.source == source::PLANT || hb.header.source == source::VEHICLE_LINK {
                    plant_ticks = hb.ticks;
                    progress(plant_ticks);
                }
                self.heard(hb.pid);
            }
            // Before `check_children`: a dead plant's last state is still in the queue.
            if let Some(s) = state.as_ref().map(|s| s.latest()).transpose()?.flatten() {
                self.last_state = Some(s);
            }
            if shutdown_requested() {
                return Err(Interrupted::now().into());
            }
            if crate::sys::take_hangup() {
                self.reload();
            }
            self.check_children(plant_ticks)?;
            if realtime {
                self.watch();
            }
            if self.run_is_over() {
                return Ok(());
            }
        }
    }

    fn start(&mut self, i: usize) -> anyhow::Result<()> {
        let child = self.spawn(&self.nodes[i].spec)?;
        let node = &mut self.nodes[i];
        tracing::info!(node = %node.label(), pid = child.id(), "started");
        node.child = Some(child);
        node.started_at = Instant::now();
        node.last_beat = None;
        node.silent = false;
        Ok(())
    }

    /// A heartbeat from `pid`.
    fn heard(&mut self, pid: u32) {
        let Some(node) = self
            .nodes
            .iter_mut()
            .find(|n| n.child.as_ref().is_some_and(|c| c.id() == pid))
        else {
            return;
        };
        let now = Instant::now();
        match node.last_beat {
            None => {
                tracing::info!(node = %node.label(), pid, "up: first heartbeat {:?} after its start", now - node.started_at)
            }
            Some(last) if node.silent => {
                tracing::warn!(node = %node.label(), pid, "heartbeats back after {:?} of silence", now - last)
            }
            Some(_) => {}
        }
        node.last_beat = Some(now);
        node.silent = false;
    }

    /// Real time: reports a built-in node that stopped beating (stopped, stuck, starved). It is
    /// not restarted: a stalled process usually resumes (a SIGSTOP, a page-fault storm, a long
    /// preemption), a restart would throw away its state, and a dead one is caught by
    /// `check_children`. Meanwhile its peers' failsafes cover the gap: the attitude node levels
    /// and descends when setpoints stop, the plant flags STALE_INPUT when commands stop.
    /// Lockstep needs no watchdog: there every node waits for the stalled one, and the tick
    /// timeout ends the run.
    fn watch(&mut self) {
        let (beat, startup) = (
            Duration::from_millis(self.launch.supervision.heartbeat_timeout_ms),
            Duration::from_millis(self.launch.supervision.startup_timeout_ms),
        );
        for node in self.nodes.iter_mut().filter(|n| n.beats() && !n.silent) {
            let Some(pid) = node.child.as_ref().map(Child::id) else {
                continue;
            };
            let (since, limit, what) = match node.last_beat {
                Some(t) => (t, beat, "no heartbeat"),
                None => (node.started_at, startup, "no first heartbeat"),
            };
            if since.elapsed() > limit {
                node.silent = true;
                tracing::error!(node = %node.label(), pid, "stalled: {what} for {:?} (limit {limit:?}); not restarted, its peers' failsafes cover it", since.elapsed());
            }
        }
    }

    /// SIGHUP: the launch anew, applied or refused.
    fn reload(&mut self) {
        let Some(new) = self.reload.as_ref().map(|reload| reload()) else {
            tracing::warn!("SIGHUP: nothing to reload, this run's launch is the embedded default");
            return;
        };
        match new.and_then(|new| self.apply(new)) {
            Ok(restarted) if restarted.is_empty() => {
                tracing::info!("reloaded the launch: nothing that a node reads changed")
            }
            Ok(restarted) => {
                tracing::warn!("reloaded the launch: restarting {}", restarted.join(", "))
            }
            Err(e) => tracing::error!("reload refused, the run goes on unchanged: {e:#}"),
        }
    }

    /// Takes a valid reloaded launch: the supervision settings at once, and the nodes that
    /// read a changed part restarted (a restarted plant resumes the flight). What shapes the
    /// graph itself cannot change during a run.
    fn apply(&mut self, mut new: Launch) -> anyhow::Result<Vec<String>> {
        new.prefix = self.launch.prefix.clone();
        // The emulated line stays: its ends are this run's.
        if self.line.is_some() && new.config.hil.listen == PTY_ENDPOINT {
            (new.config.hil.listen, new.config.hil.connect) = (
                self.launch.config.hil.listen.clone(),
                self.launch.config.hil.connect.clone(),
            );
        }
        let old = &self.launch;
        for (what, same) in [
            ("mode", old.mode == new.mode),
            ("vehicle", old.vehicle == new.vehicle),
            ("nodes", old.nodes == new.nodes),
        ] {
            if !same {
                bail!("`{what}` cannot change during a run: start a new run for that");
            }
        }
        let (before, after) = (old.to_value(), new.to_value());
        let changed = |node: &Node| {
            (node.reads().iter()).any(|key| value_at(&before, key) != value_at(&after, key))
        };
        let restart: Vec<String> = (self.nodes.iter())
            .filter(|n| changed(n))
            .map(|n| n.spec.id.clone())
            .collect();
        self.launch = new;
        self.write_launch()?;
        for node in self
            .nodes
            .iter_mut()
            .filter(|n| restart.contains(&n.spec.id))
        {
            if let Some(c) = node.child.as_mut() {
                node.reloading = true;
                terminate(c, Signal::SIGTERM);
            }
        }
        Ok(restart)
    }

    /// Built-in nodes end with the run; the user's own nodes are stopped then.
    fn run_is_over(&self) -> bool {
        (self.nodes.iter())
            .filter(|n| n.spec.kind.is_some())
            .all(|n| n.finished)
    }

    fn check_children(&mut self, plant_ticks: u64) -> anyhow::Result<()> {
        let t_sim = plant_ticks as f64 * self.launch.config.scenario.dt_s;
        let policy = self.launch.on_exit();
        let (max_restarts, backoff) = (
            self.launch.supervision.max_restarts,
            self.launch.supervision.backoff_ms,
        );
        for i in 0..self.nodes.len() {
            if let Some(at) = self.nodes[i].restart_at
                && Instant::now() >= at
            {
                self.start(i)?;
                tracing::warn!(node = %self.nodes[i].label(), restart = self.nodes[i].restarts, "restarted");
                self.nodes[i].restart_at = None;
            }
            // Over once the last state is out, whether or not its publisher has exited yet: a
            // node may fail on the last state before the plant's exit is seen.
            let flight_over = self
                .last_state
                .is_some_and(|s| s.header.flags & flags::END != 0)
                || self.nodes.iter().any(|n| n.spec.owns_time() && n.finished);
            let node = &mut self.nodes[i];
            let Some(child) = node.child.as_mut() else {
                continue;
            };
            let Some(status) = child.try_wait()? else {
                continue;
            };
            let pid = child.id();
            node.child = None;
            if std::mem::take(&mut node.reloading) {
                tracing::info!(node = %node.label(), pid, "stopped for the reload ({}), starting it again", describe(status));
                self.start(i)?;
                continue;
            }
            if status.success() {
                node.finished = true;
                continue;
            }
            // What the node said of its end, if it could say it.
            let said = std::fs::read_to_string(failure_file(&self.run_dir, &node.spec.id))
                .map(|e| format!(": {}", e.trim()))
                .unwrap_or_default();
            let what = format!(
                "node {} (pid {pid}) {} at t = {t_sim:.3} s{said}",
                node.label(),
                describe(status)
            );
            tracing::error!("{what}");
            // Its iceoryx2 resources would otherwise stay until the next run of this prefix.
            match cleanup_dead_nodes(&self.launch.prefix) {
                Ok(r) => tracing::info!(cleaned = r.cleaned, "dead node resources reclaimed"),
                Err(e) => tracing::warn!("reclaiming dead node resources: {e}"),
            }
            match policy {
                OnExit::Stop => bail!(
                    "{what}; {} mode stops the run",
                    if self.launch.mode == Mode::Lockstep {
                        "lockstep"
                    } else {
                        "this"
                    }
                ),
                // A node restarted after the plant's last state would wait for states that never
                // come (a logger that cannot write its summary on a full disk, say): the run
                // would never end.
                OnExit::Restart if flight_over => {
                    bail!("{what}, after the end of the flight: not restarted")
                }
                OnExit::Restart if node.restarts < max_restarts => {
                    let delay = Duration::from_millis(backoff << node.restarts);
                    node.restarts += 1;
                    node.restart_at = Some(Instant::now() + delay);
                    tracing::warn!(node = %node.label(), "restarting in {delay:?} ({}/{max_restarts})", node.restarts);
                }
                OnExit::Restart => bail!("{what}; gave up after {max_restarts} restarts"),
            }
        }
        Ok(())
    }

    /// SIGTERM to every child still running, SIGKILL after the grace period, then reap.
    fn stop_all(&mut self) {
        for n in &mut self.nodes {
            if let Some(c) = n.child.as_mut() {
                terminate(c, Signal::SIGTERM);
            }
        }
        let deadline = Instant::now() + GRACE;
        for n in &mut self.nodes {
            if let Some(c) = n.child.as_mut() {
                while c.try_wait().ok().flatten().is_none() && Instant::now() < deadline {
                    std::thread::sleep(Duration::from_millis(10));
                }
                if c.try_wait().ok().flatten().is_none() {
                    tracing::warn!(node = %n.spec.id, "did not stop within {GRACE:?}: SIGKILL");
                    terminate(c, Signal::SIGKILL);
                    let _ = c.wait();
                }
            }
            n.child = None;
        }
    }

    pub fn summary(&self) -> anyhow::Result<Summary> {
        let path = self.run_dir.join(SUMMARY_FILE);
        let text = std::fs::read_to_string(&path).with_context(|| {
            format!(
                "reading {} (is a logger node in the launch file?)",
                path.display()
            )
        })?;
        Ok(serde_json::from_str(&text)?)
    }

    pub fn run_dir(&self) -> &Path {
        &self.run_dir
    }
}
