//! Tasks flown in process, those on one configuration together as a fleet (`sim::run_fleet`),
//! each result written atomically to `results/<index>.json`; and the local runner, which flies
//! the pending tasks of a plan on all cores. A finished task
//! whose hash still matches is not flown again, so retries, preemptions and re-runs are safe.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::bail;
use serde::{Deserialize, Serialize};
use skyloop_control::laws;
use skyloop_logger::Summary;
use skyloop_types::Config;

use super::manifest::{Manifest, RESULTS, Task, point_text, write_atomic};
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

/// Flies the tasks `fleet` of `m`, which all fly `cfg`, as one fleet (no I/O): each result is
/// the one the task gets flown alone.
pub fn fly(m: &Manifest, cfg: &Config, fleet: &[usize]) -> anyhow::Result<Vec<TaskResult>> {
    let tasks = fleet
        .iter()
        .map(|&i| m.task(i))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let laws = tasks
        .iter()
        .map(|t| laws::named(&t.planned.controller))
        .collect::<Result<Vec<_>, _>>()?;
    let result = |task: &Task, status, reason, summary| TaskResult {
        index: task.index,
        hash: task.hash.clone(),
        status,
        reason,
        summary,
    };
    if let Err(e) = skyloop_mission::feasibility::check(cfg) {
        let why = e.to_string();
        return Ok(tasks
            .iter()
            .map(|t| result(t, Status::Infeasible, Some(why.clone()), None))
            .collect());
    }
    let flown = crate::sim::run_fleet(cfg, &laws, |_| {})?;
    let limit = m.failure.diverged_max_error_m;
    Ok(tasks
        .iter()
        .zip(flown)
        .map(|(task, r)| {
            let summary = r.summary;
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
            result(task, status, reason, Some(summary))
        })
        .collect())
}

/// The tasks of `indices` (in range) without an up-to-date result, grouped into fleets (those
/// on one configuration fly together), each with the configuration it flies.
fn pending_fleets(
    m: &Manifest,
    dir: &Path,
    indices: &[usize],
) -> anyhow::Result<Vec<(Config, Vec<usize>)>> {
    let pending: Vec<usize> = indices
        .iter()
        .copied()
        .filter(|&i| !up_to_date(m, dir, i))
        .collect();
    let cfgs = pending
        .iter()
        .map(|&i| m.config(i))
        .collect::<anyhow::Result<Vec<_>>>()?;
    Ok(crate::sim::fleets(&cfgs)
        .into_iter()
        .map(|fleet| {
            let cfg = cfgs[fleet[0]].clone();
            (cfg, fleet.into_iter().map(|k| pending[k]).collect())
        })
        .collect())
}

/// Flies `fleet` on `cfg` and writes each task's result.
fn fly_and_write(
    m: &Manifest,
    dir: &Path,
    (cfg, fleet): &(Config, Vec<usize>),
) -> anyhow::Result<Vec<TaskResult>> {
    let results = fly(m, cfg, fleet)?;
    for r in &results {
        write_atomic(
            &result_path(dir, r.index),
            serde_json::to_string_pretty(r)?.as_bytes(),
        )?;
    }
    Ok(results)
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
    let indices: Vec<usize> = (first..first.saturating_add(count).min(m.tasks.len())).collect();
    let mut status: Vec<Option<Status>> = vec![None; m.tasks.len()];
    for fleet in pending_fleets(&m, dir, &indices)? {
        for r in fly_and_write(&m, dir, &fleet)? {
            status[r.index] = Some(r.status);
        }
    }
    for index in indices {
        let t = &m.tasks[index];
        let what = format!(
            "task {index} ({} {}, {})",
            t.planned.study,
            t.planned.controller,
            point_text(&t.planned)
        );
        match status[index] {
            Some(s) => println!("{what}: {}", s.name()),
            None => println!("{what}: up to date"),
        }
    }
    Ok(())
}

/// Flies every task of `m` without an up-to-date result on `jobs` threads (0: all cores),
/// with one progress bar. Returns how many flew.
pub fn run_pending(m: &Manifest, dir: &Path, jobs: usize, quiet: bool) -> anyhow::Result<usize> {
    let fleets = pending_fleets(m, dir, &(0..m.tasks.len()).collect::<Vec<_>>())?;
    let pending: usize = fleets.iter().map(|(_, f)| f.len()).sum();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let workers = if jobs == 0 { cores } else { jobs }.min(fleets.len().max(1));
    let bar = crate::output::count_bar(&format!("sweep {}", m.name), pending as u64, quiet);
    let (next, failed) = (AtomicUsize::new(0), AtomicUsize::new(0));
    let first_error = std::sync::Mutex::new(None);
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| {
                while let Some(fleet) = fleets.get(next.fetch_add(1, Ordering::Relaxed)) {
                    match fly_and_write(m, dir, fleet) {
                        Ok(results) => {
                            let bad = results.iter().filter(|r| r.status != Status::Ok).count();
                            if bad > 0 {
                                let n = failed.fetch_add(bad, Ordering::Relaxed) + bad;
                                bar.set_message(format!("{n} failed"));
                            }
                        }
                        Err(e) => {
                            first_error
                                .lock()
                                .expect("no panics while locked")
                                .get_or_insert(e);
                            // The other workers finish the fleet at hand and stop.
                            next.store(fleets.len(), Ordering::Relaxed);
                        }
                    }
                    bar.inc(fleet.1.len() as u64);
                }
            });
        }
    });
    bar.finish_and_clear();
    match first_error.into_inner().expect("no panics while locked") {
        Some(e) => Err(e),
        None => Ok(pending),
    }
}
