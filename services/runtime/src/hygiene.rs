//! Resource hygiene for a prefix: reclaim what crashed processes left, and delete what a
//! finished run leaves.
//!
//! Where iceoryx2 0.10 keeps a prefix's resources on Linux (root `/tmp/iceoryx2/`, found by
//! running nodes and listing the directories):
//!
//! | path | what |
//! | --- | --- |
//! | `/dev/shm/<prefix><hash>_node.0_10_0.global_mgmt` | the prefix's node counter. **Persistent**: it stays after every node exited cleanly, so each unique prefix leaves one behind unless removed |
//! | `/dev/shm/<prefix>…​.dynamic` | a service's dynamic config (its ports) |
//! | `/dev/shm/<prefix>…​.data` | a publisher's data segment (the samples) |
//! | `/dev/shm/<prefix>…​.connection` | a publisher→subscriber queue |
//! | `/dev/shm/<prefix>…​.event_mgmt` | a listener's event bits |
//! | `/tmp/iceoryx2/<prefix><id>.event` | a listener's Unix datagram socket (the wake-up) |
//! | `/tmp/iceoryx2/services/<prefix><hash>.service` | a service's static config |
//! | `/tmp/iceoryx2/nodes/<prefix><id>.node_monitor{,_context,_owner_lock}` | the node's liveness lock (how a dead node is recognised) |
//! | `/tmp/iceoryx2/nodes/<id>/<prefix>…​{.details,.service_tag,.port_tag}` | the node's details and the tags that let a survivor clean up after it; the `<id>` directory itself carries no prefix |
//!
//! A clean exit (every port and node dropped) removes all of these except the global_mgmt
//! segment; a killed process leaves all of them, which [`cleanup_dead_nodes`] reclaims
//! (iceoryx2 would also do so whenever a node is created or opens a service; `config_for_prefix`
//! turns that off, see there, so the launcher alone decides when).

use std::fs;
use std::io::ErrorKind;
use std::path::{Path, PathBuf};

use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;

use crate::error::{Result, RuntimeError};
use crate::runtime::config_for_prefix;

/// Where POSIX shared memory objects live on Linux (iceoryx2's `SHARED_MEMORY_DIRECTORY`).
pub const SHM_DIR: &str = "/dev/shm";

/// What [`cleanup_dead_nodes`] found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CleanupReport {
    /// Dead nodes whose resources were removed.
    pub cleaned: u64,
    /// Dead nodes that could not be removed (permissions, or another process is at it).
    pub failed: u64,
    /// Nodes of the prefix still alive.
    pub alive: u64,
}

/// Removes the resources of every node of `prefix` whose process died without cleaning up
/// (killed, crashed), and detaches them from the services they used. Live nodes are left
/// alone, so this is safe while a run is going.
pub fn cleanup_dead_nodes(prefix: &str) -> Result<CleanupReport> {
    let config = config_for_prefix(prefix)?;
    let mut report = CleanupReport::default();
    let mut dead = Vec::new();
    Node::<ipc::Service>::list(&config, |state| {
        match state {
            NodeState::Alive(_) => report.alive += 1,
            NodeState::Dead(view) => dead.push(view),
            NodeState::Inaccessible(id) | NodeState::Undefined(id) => {
                tracing::warn!(prefix, node = %id, "node in an unknown state, not touched");
            }
        }
        CallbackProgression::Continue
    })
    .map_err(|e| RuntimeError::ipc(format!("listing the nodes of prefix {prefix}"), e))?;
    for view in dead {
        let id = *view.id();
        match view.try_remove_stale_resources() {
            Ok(()) => report.cleaned += 1,
            Err(e) => {
                report.failed += 1;
                tracing::warn!(prefix, node = %id, error = ?e, "could not remove a dead node");
            }
        }
    }
    Ok(report)
}

/// Removes the files of every run of `tag` (the prefixes [`unique_prefix`](crate::unique_prefix)
/// makes of it) that has no live node left: what a run whose launcher was killed before it could
/// clean up (SIGKILL, OOM killer, power cut) leaves in /dev/shm and /tmp/iceoryx2, and nothing
/// else would ever remove, since every run has a prefix of its own. A run that is still going
/// has a live node (its launcher's) and is left alone. Returns what was removed.
pub fn reclaim_stale_runs(tag: &str) -> Result<Vec<PathBuf>> {
    let (root, services, nodes) = roots();
    let mut names = Vec::new();
    for dir in [Path::new(SHM_DIR), &root, &services, &nodes] {
        names.extend(entries(dir)?.into_iter().map(|e| e.file_name()));
    }
    for node_dir in entries(&nodes)?.into_iter().filter(is_dir) {
        names.extend(
            entries(&node_dir.path())?
                .into_iter()
                .map(|e| e.file_name()),
        );
    }
    // A prefix ends at its only '_'.
    let prefixes: std::collections::BTreeSet<String> = names
        .iter()
        .filter_map(|n| {
            n.to_str()?
                .split_once('_')
                .map(|(head, _)| format!("{head}_"))
        })
        .filter(|p| crate::names::is_unique_prefix_of(p, tag))
        .collect();
    let mut removed = Vec::new();
    for prefix in prefixes {
        let files = list_prefix_files(&prefix)?;
        // Most of them go with the dead nodes (iceoryx2's own cleanup), the rest after.
        if cleanup_dead_nodes(&prefix)?.alive == 0 {
            remove_prefix_files(&prefix)?;
            removed.extend(files);
        }
    }
    Ok(removed)
}

/// The iceoryx2 directories of the default root, plus /dev/shm.
fn roots() -> (PathBuf, PathBuf, PathBuf) {
    let global = &Config::default().global;
    let path = |p: &iceoryx2::prelude::Path| {
        PathBuf::from(String::from_utf8_lossy(p.as_bytes()).into_owned())
    };
    (
        path(global.root_path()),
        path(&global.service_dir()),
        path(&global.node_dir()),
    )
}

fn entries(dir: &Path) -> Result<Vec<fs::DirEntry>> {
    match fs::read_dir(dir) {
        Ok(it) => it
            .collect::<std::io::Result<Vec<_>>>()
            .map_err(|e| RuntimeError::io(format!("reading {}", dir.display()), e)),
        Err(e) if e.kind() == ErrorKind::NotFound => Ok(Vec::new()),
        Err(e) => Err(RuntimeError::io(format!("reading {}", dir.display()), e)),
    }
}

fn is_dir(entry: &fs::DirEntry) -> bool {
    entry.file_type().map(|t| t.is_dir()).unwrap_or(false)
}

fn has_prefix(entry: &fs::DirEntry, prefix: &str) -> bool {
    !is_dir(entry) && entry.file_name().to_string_lossy().starts_with(prefix)
}

/// Files of `prefix` in `dir` (not recursive).
fn prefix_files_in(dir: &Path, prefix: &str) -> Result<Vec<PathBuf>> {
    Ok(entries(dir)?
        .into_iter()
        .filter(|e| has_prefix(e, prefix))
        .map(|e| e.path())
        .collect())
}

/// Every file of `prefix` in /dev/shm and under /tmp/iceoryx2 (root, `services/`, `nodes/`
/// and the per-node directories in `nodes/`).
pub fn list_prefix_files(prefix: &str) -> Result<Vec<PathBuf>> {
    crate::names::validate_prefix(prefix)?;
    let (root, services, nodes) = roots();
    let mut found = Vec::new();
    for dir in [Path::new(SHM_DIR), &root, &services, &nodes] {
        found.extend(prefix_files_in(dir, prefix)?);
    }
    for node_dir in entries(&nodes)?.into_iter().filter(is_dir) {
        found.extend(prefix_files_in(&node_dir.path(), prefix)?);
    }
    Ok(found)
}

/// Deletes every file [`list_prefix_files`] finds, and each per-node directory in
/// `/tmp/iceoryx2/nodes/` that this emptied. The shared directories (`/tmp/iceoryx2`,
/// `services/`, `nodes/`) stay: other runs may be creating files in them right now.
/// Returns what was removed.
///
/// Only for a prefix no live process uses any more (the end of a run or test, or a launcher
/// starting over): deleting a live node's files breaks its peers' next open.
pub fn remove_prefix_files(prefix: &str) -> Result<Vec<PathBuf>> {
    let files = list_prefix_files(prefix)?;
    let mut removed = Vec::with_capacity(files.len());
    for file in files {
        match fs::remove_file(&file) {
            Ok(()) => removed.push(file),
            Err(e) if e.kind() == ErrorKind::NotFound => {}
            Err(e) => return Err(RuntimeError::io(format!("removing {}", file.display()), e)),
        }
    }
    let (_, _, nodes) = roots();
    let emptied: std::collections::BTreeSet<PathBuf> = removed
        .iter()
        .filter_map(|f| f.parent())
        .filter(|dir| dir.parent() == Some(nodes.as_path()))
        .map(Path::to_path_buf)
        .collect();
    for dir in emptied {
        // Fails harmlessly if another file appeared meanwhile (not empty) or it is gone.
        if fs::remove_dir(&dir).is_ok() {
            removed.push(dir);
        }
    }
    Ok(removed)
}
