//! The `skyloop` command's library: launch files and the launcher, the in-process runner,
//! Table II, sweeps, figures and output. `main.rs` is only the command line; every node's core
//! and process entry live in its service's crate.

// What nix leaves unsafe, or lacks, is wrapped once, in `sys`; nowhere else.
#![deny(unsafe_code)]

pub mod bench;
pub mod figures;
pub mod graph;
pub mod monitor;
pub mod output;
pub mod remote;
pub mod sim;
pub mod sweep;
#[allow(unsafe_code)]
mod sys;
pub mod table2;
