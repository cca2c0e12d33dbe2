//! The `skyloop` command's library: node cores behind samples, the in-process runner,
//! Table II, sweeps, figures and output. `main.rs` is only the command line.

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
pub mod table2;
