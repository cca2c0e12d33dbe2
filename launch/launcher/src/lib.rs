//! The process graph of a run: launch files ([`launchfile`]: parsed, resolved and checked
//! before anything starts), the built-in node kinds the `skyloop` binary runs ([`registry`];
//! the vehicle link's transport, [`link`]),
//! and the [`supervisor`] that starts every node, watches its heartbeats, restarts or stops it
//! and cleans up. The `skyloop` command, the bench and the tests drive graphs through it.

// What nix leaves unsafe, or lacks, is wrapped once, in `sys`; nowhere else.
#![deny(unsafe_code)]

pub mod launchfile;
pub mod link;
pub mod registry;
pub mod supervisor;
#[allow(unsafe_code)]
mod sys;
