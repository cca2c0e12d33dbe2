//! The emulated serial line of a HIL run: what stands in for the UART between the bridge and a
//! vehicle emulator when both run on one host (`listen = connect = "pty"`).
//!
//! Both ends speak Zenoh's serial transport to a pty slave. A pty moves bytes as fast as the CPU
//! does and never loses one, which would make a HIL test over it dishonest: a link that fits
//! its budget only at memory speed would pass. So the line is two pty pairs with a relay between
//! their masters that sends bytes no faster than the configured baud rate (8N1) and injects the
//! seeded faults of `[hil.faults]` (`LineFaults`): lost, flipped and doubled bytes, chunks cut
//! short, latency and jitter, blackouts.
//!
//! ```text
//! bridge ── /dev/pts/A ══ master A ─┐ relay: pace + faults ┌─ master B ══ /dev/pts/B ── vehicle
//! ```

mod faults;
mod pty;
mod relay;

use std::path::Path;

pub use faults::{BITS_PER_BYTE, FaultCounts, FaultModel, Pacer};
pub use pty::Pty;
pub use relay::{DirectionStats, Relay, RelayStats, TX_BUFFER_BYTES};

/// The Zenoh endpoint of a serial port at `path`.
///
/// `exclusive=false`: exclusive mode sets TIOCEXCL on the tty, and the flag lives as long as the
/// tty is open. The relay keeps a slave fd open for the whole run, so after a peer dies without
/// clearing it, the flag would stay set and the restarted peer could not reopen its port (EBUSY).
pub fn serial_endpoint(path: &Path, baud: u32) -> String {
    format!("serial/{}#baudrate={baud};exclusive=false", path.display())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn serial_endpoint_names_the_port_and_rate() {
        assert_eq!(
            serial_endpoint(Path::new("/dev/pts/7"), 921_600),
            "serial//dev/pts/7#baudrate=921600;exclusive=false"
        );
    }
}
