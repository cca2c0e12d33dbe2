//! The process graph: launch files and the launcher with its supervision.

pub mod launcher;
pub mod launchfile;
pub mod registry;
