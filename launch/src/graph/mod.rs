//! The process graph: launch files, the node shells, the launcher and its supervision.

pub mod launcher;
pub mod launchfile;
pub mod shells;
pub mod topology;
