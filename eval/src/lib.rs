//! How the laws fly, measured in one process: the in-process run drives the same node cores
//! the process graph runs ([`sim`]), many of them on all cores; Table II and the sweeps are
//! built on it, and the figures drawn from its traces. No shared memory, no processes: this
//! is the reference the lockstep graph must match bit for bit.

#![forbid(unsafe_code)]

pub mod figures;
pub mod output;
pub mod sim;
pub mod suite;
pub mod sweep;
pub mod table2;
