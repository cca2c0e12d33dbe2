//! `--rt`: SCHED_FIFO, mlockall and CPU pinning for a measuring process, each reported as
//! granted or refused (and why) so that a run without the privilege says so and carries on;
//! and the CPU hog of the "under load" cases.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;

use nix::sched::{CpuSet, sched_setaffinity};
use nix::sys::mman::{MlockAllFlags, mlockall};
use nix::unistd::Pid;
use serde::{Deserialize, Serialize};

use crate::sys::{self, Policy};

/// SCHED_FIFO priority of the measuring processes: above every SCHED_OTHER task, below the
/// kernel's own real-time threads (watchdogs and migration run at 99).
pub const FIFO_PRIORITY: i32 = 80;

/// What `--rt` asked of one process and what the kernel granted.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RtStatus {
    pub process: String,
    /// `SCHED_FIFO` at [`FIFO_PRIORITY`]: "granted" or the reason it was refused.
    pub sched_fifo: String,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)`.
    pub mlockall: String,
    /// The CPU the process was pinned to, and the outcome.
    pub cpu: Option<usize>,
    pub pinning: String,
}

impl RtStatus {
    pub fn all_granted(&self) -> bool {
        [&self.sched_fifo, &self.mlockall, &self.pinning]
            .iter()
            .all(|s| s.as_str() == GRANTED || s.as_str() == NOT_ASKED)
    }
}

const GRANTED: &str = "granted";
const NOT_ASKED: &str = "not asked";

fn outcome(result: nix::Result<()>) -> String {
    match result {
        Ok(()) => GRANTED.into(),
        Err(e) => format!("refused: {}", std::io::Error::from(e)),
    }
}

/// Number of CPUs this process may run on.
pub fn cpus() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Pins the calling thread to `cpu`.
fn pin(cpu: usize) -> String {
    let mut set = CpuSet::new();
    // The calling thread is pid 0.
    outcome(
        set.set(cpu % CpuSet::count())
            .and_then(|()| sched_setaffinity(Pid::from_raw(0), &set)),
    )
}

/// Sets the calling thread's policy (threads and children created later inherit it).
fn set_policy(policy: Policy, priority: i32) -> String {
    outcome(sys::set_scheduler(policy, priority))
}

/// Applies SCHED_FIFO, mlockall and (with `cpu`) pinning to the calling process's thread, and
/// reports each outcome. Refusals (no CAP_SYS_NICE, RLIMIT_MEMLOCK, a restricted cpuset) are
/// reported, never fatal.
pub fn apply(process: &str, cpu: Option<usize>) -> RtStatus {
    let sched_fifo = set_policy(Policy::Fifo, FIFO_PRIORITY);
    let mlockall = outcome(mlockall(
        MlockAllFlags::MCL_CURRENT | MlockAllFlags::MCL_FUTURE,
    ));
    let pinning = cpu.map_or(NOT_ASKED.into(), pin);
    RtStatus {
        process: process.into(),
        sched_fifo,
        mlockall,
        cpu,
        pinning,
    }
}

/// SCHED_FIFO for the calling thread while the guard lives (children started meanwhile
/// inherit it), then SCHED_OTHER again: for the process graph, whose nodes the launcher starts.
pub struct FifoGuard {
    pub status: RtStatus,
}

impl FifoGuard {
    /// SCHED_FIFO only: mlockall is not inherited across `exec`, and the nodes stay unpinned.
    pub fn new(process: &str) -> Self {
        let sched_fifo = set_policy(Policy::Fifo, FIFO_PRIORITY);
        Self {
            status: RtStatus {
                process: process.into(),
                sched_fifo,
                mlockall: NOT_ASKED.into(),
                cpu: None,
                pinning: NOT_ASKED.into(),
            },
        }
    }
}

impl Drop for FifoGuard {
    fn drop(&mut self) {
        set_policy(Policy::Other, 0);
    }
}

/// A thread that spins on one CPU at normal priority until dropped: the load of the "under
/// load" cases. It never runs SCHED_FIFO, even when started from a thread that does.
pub struct Hog {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    pub cpu: usize,
}

impl Hog {
    pub fn start(cpu: usize) -> anyhow::Result<Self> {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::Builder::new()
            .name("cpu-hog".into())
            .spawn(move || {
                set_policy(Policy::Other, 0);
                pin(cpu);
                let mut x = 0u64;
                while !flag.load(Ordering::Relaxed) {
                    x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
                }
            })
            .map_err(|e| anyhow::anyhow!("starting the CPU hog thread: {e}"))?;
        Ok(Self {
            stop,
            thread: Some(thread),
            cpu,
        })
    }
}

impl Drop for Hog {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
