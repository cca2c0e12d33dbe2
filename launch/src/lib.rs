//! The `skyloop` command's library: the ground-station tools (monitor, remote commands). Launch
//! files and the supervisor are `skyloop-launcher`'s, the in-process runs, Table II, sweeps and
//! figures `skyloop-eval`'s, the latency suite `skyloop-bench`'s. `main.rs` and
//! `commands/` (one module per subcommand: its arguments and handler) are only the command
//! line; every node's core and process entry live in its service's crate.

#![forbid(unsafe_code)]

pub mod monitor;
pub mod remote;
