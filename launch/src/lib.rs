//! The `skyloop` command's library: node cores behind samples, the in-process runner,
//! Table II, sweeps, figures and output. `main.rs` is only the command line.

// What nix leaves unsafe, or lacks, is wrapped once, in `sys`; nowhere else.
#![deny(unsafe_code)]

pub mod bench;
pub mod emulator;
pub mod figures;
pub mod graph;
pub mod monitor;
pub mod nodes;
pub mod output;
pub mod remote;
pub mod sim;
pub mod sweep;
#[allow(unsafe_code)]
mod sys;
pub mod table2;
