//! One module per subcommand of `skyloop`: its arguments and its handler.

pub mod args;
pub mod bench;
pub mod graph;
pub mod node;
pub mod report;
pub mod run;
pub mod sim;
pub mod suite;
pub mod sweep;
pub mod table2;

/// A run that ended with non-finite controller output failed, though it has a summary.
pub(crate) fn sound(summary: &skyloop_logger::Summary) -> anyhow::Result<()> {
    match skyloop_eval::output::non_finite_error(summary) {
        Some(e) => Err(anyhow::anyhow!(e)),
        None => Ok(()),
    }
}
