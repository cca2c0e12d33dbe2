//! One task flown in process, its result written atomically to `results/<index>.json`; and
//! the local runner, which flies the pending tasks of a plan on all cores. A finished task
//! whose hash still matches is not flown again, so retries, preemptions and re-runs are safe.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::bail;
use serde::{Deserialize, Serialize};
use skyloop_logger::Summary;
use skyloop_types::ControllerKind;

use super::manifest::{Manifest, RESULTS, point_text, write_atomic};
use crate::output::non_finite_error;

/// How a task ended. Every one but `Ok` is a failure that `collect` counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Status {
    Ok,
    /// Flew to the end with a 3D error beyond `failure.diverged_max_error_m`.
    Diverged,
    /// The controller's output or the error went NaN or infinite.
    Nan,
    /// The mission asks more than the mission limits allow (`skyloop_mission::feasibility`).
    Infeasible,
}

impl Status {
    pub const FAILURES: [Status; 3] = [Status::Diverged, Status::Nan, Status::Infeasible];

    pub fn name(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Diverged => "diverged",
            Status::Nan => "nan",
            Status::Infeasible => "infeasible",
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TaskResult {
    pub index: usize,
    /// The task's hash when it flew: a result whose hash the manifest no longer has is stale.
    pub hash: String,
    pub status: Status,
    /// Why it failed, in words.
    pub reason: Option<String>,
    /// None when it did not fly (infeasible).
    pub summary: Option<Summary>,
}

pub fn result_path(dir: &Path, index: usize) -> PathBuf {
    dir.join(RESULTS).join(format!("{index}.json"))
}

/// The result of `index` in `dir`, if there is one that parses.
pub fn read_result(dir: &Path, index: usize) -> Option<TaskResult> {
    let text = std::fs::read_to_string(result_path(dir, index)).ok()?;
    serde_json::from_str(&text).ok()
}

/// Whether `index` has a result for the task as planned now.
fn up_to_date(m: &Manifest, dir: &Path, index: usize) -> bool {
    read_result(dir, index).is_some_and(|r| r.hash == m.tasks[index].hash)
}

/// Flies task `index` of `m` (no I/O).
pub fn fly(m: &Manifest, index: usize) -> anyhow::Result<TaskResult> {
    let task = m.task(index)?;
    let kind: ControllerKind = task.planned.controller.parse()?;
    let cfg = m.config(index)?;
    let result = |status, reason, summary| TaskResult {
        index,
        hash: task.hash.clone(),
        status,
        reason,
        summary,
    };
    if let Err(e) = skyloop_mission::feasibility::check(&cfg) {
        return Ok(result(Status::Infeasible, Some(e.to_string()), None));
    }
    let summary = crate::sim::run(&cfg, kind, |_| {})?.summary;
    let limit = m.failure.diverged_max_error_m;
    let (status, reason) = if let Some(e) = non_finite_error(&summary) {
        (Status::Nan, Some(e))
    } else if !(summary.rms.xyz.is_finite() && summary.max_error_m.is_finite()) {
        (
            Status::Nan,
            Some("the tracking error was not finite".into()),
        )
    } else if summary.max_error_m > limit {
        (
            Status::Diverged,
            Some(format!(
                "largest 3D error {:.3} m at some tick, beyond failure.diverged_max_error_m = {limit} m",
                summary.max_error_m
            )),
        )
    } else {
        (Status::Ok, None)
    };
    Ok(result(status, reason, Some(summary)))
}

/// Flies `index` unless its result is up to date, and writes the result. The result if it
/// flew, `None` if it was up to date.
pub fn run_one(m: &Manifest, dir: &Path, index: usize) -> anyhow::Result<Option<TaskResult>> {
    m.task(index)?;
    if up_to_date(m, dir, index) {
        return Ok(None);
    }
    let r = fly(m, index)?;
    write_atomic(
        &result_path(dir, index),
        serde_json::to_string_pretty(&r)?.as_bytes(),
    )?;
    Ok(Some(r))
}

/// `skyloop sweep task`: tasks `first .. first + count` (clipped to the plan) of the sweep in
/// `dir`, one after the other. `manifest_hash`, the plan the caller was made for (the array
/// script passes it), must be the folder's.
pub fn command(
    dir: &Path,
    first: usize,
    count: usize,
    manifest_hash: Option<&str>,
) -> anyhow::Result<()> {
    let m = Manifest::read(dir)?;
    if let Some(h) = manifest_hash
        && h != m.hash
    {
        bail!(
            "the manifest in {} changed since this job was made (the job's plan {h}, the folder's {}): \
             submit the folder's sweep.sbatch again",
            dir.display(),
            m.hash
        );
    }
    if count == 0 {
        bail!("--count 0 runs nothing: it must be >= 1");
    }
    m.task(first)?;
    for index in first..(first.saturating_add(count)).min(m.tasks.len()) {
        let t = &m.tasks[index];
        let what = format!(
            "task {index} ({} {}, {})",
            t.planned.study,
            t.planned.controller,
            point_text(&t.planned)
        );
        match run_one(&m, dir, index)? {
            Some(r) => println!("{what}: {}", r.status.name()),
            None => println!("{what}: up to date"),
        }
    }
    Ok(())
}

/// Flies every task of `m` without an up-to-date result on `jobs` threads (0: all cores),
/// with one progress bar. Returns how many flew.
pub fn run_pending(m: &Manifest, dir: &Path, jobs: usize, quiet: bool) -> anyhow::Result<usize> {
    let pending: Vec<usize> = (0..m.tasks.len())
        .filter(|&i| !up_to_date(m, dir, i))
        .collect();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let workers = if jobs == 0 { cores } else { jobs }.min(pending.len().max(1));
    let bar = crate::output::count_bar(&format!("sweep {}", m.name), pending.len() as u64, quiet);
    let (next, failed) = (AtomicUsize::new(0), AtomicUsize::new(0));
    let first_error = std::sync::Mutex::new(None);
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| {
                while let Some(&i) = pending.get(next.fetch_add(1, Ordering::Relaxed)) {
                    // Pending tasks were not up to date: each flies and has a result.
                    match run_one(m, dir, i) {
                        Ok(Some(r)) if r.status != Status::Ok => {
                            let n = failed.fetch_add(1, Ordering::Relaxed) + 1;
                            bar.set_message(format!("{n} failed"));
                        }
                        Ok(_) => {}
                        Err(e) => {
                            first_error
                                .lock()
                                .expect("no panics while locked")
                                .get_or_insert(e);
                            // The other workers finish the task at hand and stop.
                            next.store(pending.len(), Ordering::Relaxed);
                        }
                    }
                    bar.inc(1);
                }
            });
        }
    });
    bar.finish_and_clear();
    match first_error.into_inner().expect("no panics while locked") {
        Some(e) => Err(e),
        None => Ok(pending.len()),
    }
}
