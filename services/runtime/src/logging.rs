//! tracing set-up shared by every process: RUST_LOG filter, compact lines on stderr, each
//! line prefixed with the node name (several processes write into one launcher terminal).

use std::fmt;
use std::io::IsTerminal;

use iceoryx2::prelude::{LogLevel, set_log_level_from_env_or};
use tracing::{Event, Subscriber};
use tracing_subscriber::EnvFilter;
use tracing_subscriber::fmt::format::{Compact, Format, Writer};
use tracing_subscriber::fmt::{FmtContext, FormatEvent, FormatFields};
use tracing_subscriber::registry::LookupSpan;

struct NodePrefixed {
    node: String,
    inner: Format<Compact>,
}

impl<S, N> FormatEvent<S, N> for NodePrefixed
where
    S: Subscriber + for<'a> LookupSpan<'a>,
    N: for<'a> FormatFields<'a> + 'static,
{
    fn format_event(
        &self,
        ctx: &FmtContext<'_, S, N>,
        mut writer: Writer<'_>,
        event: &Event<'_>,
    ) -> fmt::Result {
        write!(writer, "[{}] ", self.node)?;
        self.inner.format_event(ctx, writer, event)
    }
}

/// Installs the global tracing subscriber: `RUST_LOG` (default `info`), compact, stderr.
/// iceoryx2's own messages arrive through tracing too (target `iceoryx2_bb_loggers`); their
/// level is iceoryx2's, settable with `IOX2_LOG_LEVEL` (default info). Calling it twice, or
/// after another subscriber was set, is harmless: the first one stays.
pub fn init_tracing(node_name: &str) {
    set_log_level_from_env_or(LogLevel::Info);
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        // Colour codes only for a person at a terminal, not in a launcher's captured logs.
        .with_ansi(std::io::stderr().is_terminal())
        .event_format(NodePrefixed {
            node: node_name.to_owned(),
            inner: Format::default().compact(),
        })
        .try_init();
}

#[cfg(test)]
mod tests {
    #[test]
    fn init_twice_is_harmless() {
        super::init_tracing("test-node");
        super::init_tracing("test-node");
        tracing::info!("tracing is up");
    }
}
