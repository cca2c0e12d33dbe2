//! The `skyloop` command's library: launch files and the launcher with its supervision, and the
//! ground-station tools (monitor, remote commands). The in-process runs, Table II, sweeps and
//! figures are `skyloop-eval`'s, the latency suite `skyloop-bench`'s. `main.rs` and
//! `commands/` (one module per subcommand: its arguments and handler) are only the command
//! line; every node's core and process entry live in its service's crate.

// What nix leaves unsafe, or lacks, is wrapped once, in `sys`; nowhere else.
#![deny(unsafe_code)]

pub mod graph;
pub mod monitor;
pub mod remote;
#[allow(unsafe_code)]
mod sys;
