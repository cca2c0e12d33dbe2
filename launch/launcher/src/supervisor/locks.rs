//! One launcher a vehicle and one a run folder: each holds a lock file with its pid, and a stale
//! lock (its process gone) is taken over; and the reload signal's handler.

use std::path::{Path, PathBuf};

use anyhow::{Context as _, anyhow, bail};
use nix::fcntl::{Flock, FlockArg};

use super::{RUN_LAUNCH_FILE, SUMMARY_FILE};

/// SIGHUP asks the launcher to re-read its launch file (`Supervisor::reload_with`).
pub(super) fn install_reload_handler() -> anyhow::Result<()> {
    crate::sys::install_hangup_handler()
        .map_err(|e| anyhow!("installing the SIGHUP handler: {}", std::io::Error::from(e)))
}

/// An advisory `flock` on a file that holds the pid of the process holding it, released (and
/// the file removed) when dropped; the kernel releases it too if the process dies.
pub(super) struct PidLock {
    path: PathBuf,
    _file: Flock<std::fs::File>,
}

impl PidLock {
    /// The lock, or `Err` with the pid of its holder.
    fn acquire(path: PathBuf) -> anyhow::Result<Result<Self, String>> {
        use std::io::Write;
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .read(true)
            .write(true)
            .open(&path)
            .with_context(|| format!("opening {}", path.display()))?;
        let Ok(mut file) = Flock::lock(file, FlockArg::LockExclusiveNonblock) else {
            let holder = std::fs::read_to_string(&path).unwrap_or_default();
            return Ok(Err(holder.trim().to_string()));
        };
        file.set_len(0)?;
        write!(file, "{}", std::process::id())?;
        Ok(Ok(Self { path, _file: file }))
    }
}

impl Drop for PidLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// One launcher per vehicle on a host: two graphs commanding one vehicle would fight over it.
pub(super) fn lock_vehicle(vehicle: &str) -> anyhow::Result<PidLock> {
    let path = std::env::temp_dir().join(format!("skyloop-vehicle-{vehicle}.lock"));
    PidLock::acquire(path.clone())?.map_err(|pid| {
        anyhow!(
            "vehicle {vehicle:?} is already flown by another launcher (pid {pid}; lock {}): one launcher per vehicle",
            path.display()
        )
    })
}

/// The lock file of a run folder, and the file that shows a run was there.
pub(super) const RUN_LOCK_FILE: &str = "run.lock";
/// One run per folder: two runs in one folder would each write the `launch.toml` the other's
/// nodes read, and cross-wire. A folder that holds an earlier run is refused too, unless
/// `replace`, which removes what is in it first.
pub(super) fn lock_run_dir(run_dir: &Path, replace: bool) -> anyhow::Result<PidLock> {
    std::fs::create_dir_all(run_dir).with_context(|| format!("creating {}", run_dir.display()))?;
    let lock = PidLock::acquire(run_dir.join(RUN_LOCK_FILE))?.map_err(|pid| {
        anyhow!(
            "run folder {} is in use by another run (launcher pid {pid}): choose another --out",
            run_dir.display()
        )
    })?;
    if run_dir.join(RUN_LAUNCH_FILE).exists() {
        if !replace {
            let finished = run_dir.join(SUMMARY_FILE).exists();
            bail!(
                "run folder {} already holds a {} run: choose another --out, or --force to replace it",
                run_dir.display(),
                if finished {
                    "finished"
                } else {
                    "crashed or unfinished"
                }
            );
        }
        for entry in std::fs::read_dir(run_dir)? {
            let path = entry?.path();
            if path.file_name() == Some(std::ffi::OsStr::new(RUN_LOCK_FILE)) {
                continue;
            }
            let removed = if path.is_dir() {
                std::fs::remove_dir_all(&path)
            } else {
                std::fs::remove_file(&path)
            };
            removed.with_context(|| {
                format!("replacing the earlier run: removing {}", path.display())
            })?;
        }
    }
    Ok(lock)
}
