//! `skyloop run`: starts every node of a launch file as its own process, shows progress,
//! supervises the children, and cleans up the run's shared memory whatever happens.

use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use skyloop_logger::Summary;
use skyloop_runtime::{NodeOptions, Runtime, SubscriberOptions, WaitOutcome, Waiter, cleanup_dead_nodes, remove_prefix_files, shutdown_requested, unique_prefix};
use skyloop_types::{Heartbeat, source, topics};

use super::launchfile::{Launch, Mode, NodeSpec, OnExit};
use super::topology::NodeKind;

/// How often the launcher looks at its children when nothing else wakes it.
const POLL: Duration = Duration::from_millis(20);
/// How long children get to stop after SIGTERM before SIGKILL.
const GRACE: Duration = Duration::from_secs(3);

/// Environment an external node gets, so that it can join the run.
pub const ENV_PREFIX: &str = "SKYLOOP_PREFIX";
pub const ENV_VEHICLE: &str = "SKYLOOP_VEHICLE";
pub const ENV_LAUNCH: &str = "SKYLOOP_LAUNCH";

struct Node {
    spec: NodeSpec,
    child: Option<Child>,
    restarts: u32,
    restart_at: Option<Instant>,
    finished: bool,
}

impl Node {
    fn label(&self) -> String {
        match &self.spec.exec {
            Some(e) => format!("external {e}"),
            None => self.spec.kind.to_string(),
        }
    }
}

/// A run in progress: its folder, its nodes, its prefix.
pub struct Supervisor {
    launch: Launch,
    launch_path: PathBuf,
    run_dir: PathBuf,
    nodes: Vec<Node>,
    _vehicle: VehicleLock,
}

/// One launcher per vehicle on a host: two graphs commanding one vehicle would fight over it.
/// An advisory `flock` on a file named after the vehicle, released (and the file removed) when
/// the run ends; the kernel releases it too if the launcher dies.
struct VehicleLock {
    path: PathBuf,
    _file: std::fs::File,
}

impl VehicleLock {
    fn acquire(vehicle: &str) -> anyhow::Result<Self> {
        use std::io::Write;
        use std::os::fd::AsRawFd;
        let path = std::env::temp_dir().join(format!("skyloop-vehicle-{vehicle}.lock"));
        let mut file = std::fs::OpenOptions::new().create(true).truncate(false).read(true).write(true).open(&path).with_context(|| format!("opening {}", path.display()))?;
        // SAFETY: flock on a file descriptor we own.
        if unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } != 0 {
            let holder = std::fs::read_to_string(&path).unwrap_or_default();
            bail!("vehicle {vehicle:?} is already flown by another launcher (pid {}; lock {}): one launcher per vehicle", holder.trim(), path.display());
        }
        file.set_len(0)?;
        write!(file, "{}", std::process::id())?;
        Ok(Self { path, _file: file })
    }
}

impl Drop for VehicleLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

fn describe(status: ExitStatus) -> String {
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exited with code {c}"),
        (None, Some(sig)) => format!("was killed by signal {sig}"),
        _ => format!("ended ({status})"),
    }
}

fn terminate(child: &mut Child, signal: i32) {
    // SAFETY: kill(2) on our own child's pid; a stale pid at worst gets ESRCH.
    unsafe {
        libc::kill(child.id() as i32, signal);
    }
}

impl Supervisor {
    /// Resolves the run: unique prefix, run folder with the resolved launch for the nodes.
    pub fn prepare(mut launch: Launch, run_dir: &Path) -> anyhow::Result<Self> {
        let vehicle = VehicleLock::acquire(&launch.vehicle)?;
        launch.prefix = unique_prefix(&launch.vehicle);
        std::fs::create_dir_all(run_dir).with_context(|| format!("creating {}", run_dir.display()))?;
        let launch_path = run_dir.join("launch.toml");
        std::fs::write(&launch_path, launch.to_toml()).with_context(|| format!("writing {}", launch_path.display()))?;
        std::fs::write(run_dir.join("config.toml"), launch.config.to_toml())?;
        let nodes = launch.nodes.iter().map(|spec| Node { spec: spec.clone(), child: None, restarts: 0, restart_at: None, finished: false }).collect();
        Ok(Self { launch, launch_path, run_dir: run_dir.to_path_buf(), nodes, _vehicle: vehicle })
    }

    fn spawn(&self, spec: &NodeSpec) -> anyhow::Result<Child> {
        let mut cmd = match &spec.exec {
            Some(exec) => Command::new(exec),
            None => {
                let mut c = Command::new(std::env::current_exe().context("locating the skyloop binary")?);
                c.arg("node").arg(spec.kind.name()).arg("--launch").arg(&self.launch_path).arg("--run-dir").arg(&self.run_dir);
                c
            }
        };
        cmd.args(&spec.args)
            .env(ENV_PREFIX, &self.launch.prefix)
            .env(ENV_VEHICLE, &self.launch.vehicle)
            .env(ENV_LAUNCH, &self.launch_path)
            .stdin(Stdio::null())
            .stdout(Stdio::null());
        // SAFETY: prctl is async-signal-safe; it makes the child die with the launcher, so no
        // orphan outlives a launcher that was itself killed.
        unsafe {
            cmd.pre_exec(|| {
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
                Ok(())
            });
        }
        cmd.spawn().with_context(|| format!("starting {:?}", spec.exec.as_deref().unwrap_or(spec.kind.name())))
    }

    /// Starts every node and supervises until the run ends; `progress(ticks)` reports the plant.
    pub fn run(&mut self, mut progress: impl FnMut(u64)) -> anyhow::Result<()> {
        let outcome = self.supervise(&mut progress);
        self.stop_all();
        let prefix = self.launch.prefix.clone();
        if let Err(e) = cleanup_dead_nodes(&prefix) {
            tracing::warn!("cleaning dead nodes of {prefix}: {e}");
        }
        remove_prefix_files(&prefix).with_context(|| format!("removing the shared memory of {prefix}"))?;
        outcome
    }

    fn supervise(&mut self, progress: &mut impl FnMut(u64)) -> anyhow::Result<()> {
        let rt = Runtime::new(NodeOptions::new(&self.launch.vehicle, &self.launch.prefix, "launcher"))?;
        let heartbeats = rt.subscriber_with::<Heartbeat>(topics::HEARTBEAT, SubscriberOptions { buffer_size: 32, history: 1 })?;
        for i in 0..self.nodes.len() {
            let child = self.spawn(&self.nodes[i].spec)?;
            tracing::info!(node = %self.nodes[i].label(), pid = child.id(), "started");
            self.nodes[i].child = Some(child);
        }
        let mut waiter = Waiter::new()?;
        let list = waiter.attach(&[&heartbeats])?;
        let mut plant_ticks = 0;
        loop {
            if let WaitOutcome::Shutdown = list.wait(POLL)? {
                bail!("interrupted: stopped every node");
            }
            while let Some(hb) = heartbeats.next()? {
                if hb.header.source == source::PLANT {
                    plant_ticks = hb.ticks;
                    progress(plant_ticks);
                }
            }
            if shutdown_requested() {
                bail!("interrupted: stopped every node");
            }
            self.check_children(plant_ticks)?;
            if self.run_is_over() {
                return Ok(());
            }
        }
    }

    /// Built-in nodes end with the run; external nodes are stopped then.
    fn run_is_over(&self) -> bool {
        self.nodes.iter().filter(|n| n.spec.kind != NodeKind::External).all(|n| n.finished)
    }

    fn check_children(&mut self, plant_ticks: u64) -> anyhow::Result<()> {
        let t_sim = plant_ticks as f64 * self.launch.config.scenario.dt_s;
        let policy = self.launch.on_exit();
        let (max_restarts, backoff) = (self.launch.supervision.max_restarts, self.launch.supervision.backoff_ms);
        for i in 0..self.nodes.len() {
            if let Some(at) = self.nodes[i].restart_at
                && Instant::now() >= at
            {
                let child = self.spawn(&self.nodes[i].spec)?;
                tracing::warn!(node = %self.nodes[i].label(), pid = child.id(), restart = self.nodes[i].restarts, "restarted");
                self.nodes[i].child = Some(child);
                self.nodes[i].restart_at = None;
            }
            let node = &mut self.nodes[i];
            let Some(child) = node.child.as_mut() else { continue };
            let Some(status) = child.try_wait()? else { continue };
            let pid = child.id();
            node.child = None;
            if status.success() {
                node.finished = true;
                continue;
            }
            let what = format!("node {} (pid {pid}) {} at t = {t_sim:.3} s", node.label(), describe(status));
            tracing::error!("{what}");
            // Its iceoryx2 resources would otherwise stay until the next run of this prefix.
            match cleanup_dead_nodes(&self.launch.prefix) {
                Ok(r) => tracing::info!(cleaned = r.cleaned, "dead node resources reclaimed"),
                Err(e) => tracing::warn!("reclaiming dead node resources: {e}"),
            }
            match policy {
                OnExit::Stop => bail!("{what}; {} mode stops the run", if self.launch.mode == Mode::Lockstep { "lockstep" } else { "this" }),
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
                terminate(c, libc::SIGTERM);
            }
        }
        let deadline = Instant::now() + GRACE;
        for n in &mut self.nodes {
            if let Some(c) = n.child.as_mut() {
                while c.try_wait().ok().flatten().is_none() && Instant::now() < deadline {
                    std::thread::sleep(Duration::from_millis(10));
                }
                if c.try_wait().ok().flatten().is_none() {
                    tracing::warn!(node = %n.spec.kind, "did not stop within {GRACE:?}: SIGKILL");
                    terminate(c, libc::SIGKILL);
                    let _ = c.wait();
                }
            }
            n.child = None;
        }
    }

    pub fn summary(&self) -> anyhow::Result<Summary> {
        let path = self.run_dir.join("summary.json");
        let text = std::fs::read_to_string(&path).with_context(|| format!("reading {} (is a logger node in the launch file?)", path.display()))?;
        Ok(serde_json::from_str(&text)?)
    }

    pub fn run_dir(&self) -> &Path {
        &self.run_dir
    }
}
