//! The process graph: launch files, the node shells, the launcher and its supervision.

pub mod launcher;
pub mod launchfile;
// Until the logger's SIGXFSZ call is `skyloop_runtime::signals::ignore_file_size_signal`;
// then this goes, with the crate's dependency on libc for it.
#[allow(unsafe_code)]
pub mod shells;
pub mod topology;
