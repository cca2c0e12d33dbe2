//! A pseudo-terminal pair, and the few system calls the relay makes on it. Everything here that
//! touches the OS is in this file, and goes through nix's safe wrappers.
//!
//! Linux's ptys, as they matter here (measured on 6.x kernels):
//! - reading the master once no slave fd is open fails with EIO and poll reports POLLHUP at once
//!   (a relay polling it would spin); this is why the pair keeps its own slave fd open: a peer
//!   that exits and is restarted then leaves only an empty read (EAGAIN) behind;
//! - termios belong to the tty, not to an fd, so the raw mode set here holds for every later
//!   opener as long as the pair lives; the baud rate a peer sets is accepted and ignored;
//! - bytes written toward a slave that nobody reads wait in the kernel (about 20 KiB each way
//!   before writes return EAGAIN) and are handed to the next opener unless it flushes (Zenoh's
//!   serial link does `tcflush` when it opens).

use std::io;
use std::os::fd::{AsFd, BorrowedFd, OwnedFd};
use std::path::{Path, PathBuf};
use std::time::Duration;

use nix::fcntl::{FcntlArg, FdFlag, OFlag, fcntl};
use nix::poll::{PollFd, PollFlags, ppoll};
use nix::sys::termios::{SetArg, cfmakeraw, tcgetattr, tcsetattr};
use nix::sys::time::TimeSpec;

/// The longest ppoll timeout asked for: fits a `time_t` of any width, and a longer wait is
/// not one anybody could tell apart.
const LONGEST_WAIT_S: u64 = i32::MAX as u64;

/// One pseudo-terminal: the master the relay reads and writes, and a slave fd held open for the
/// life of the pair (see the module docs). Both are closed on drop.
#[derive(Debug)]
pub struct Pty {
    master: OwnedFd,
    /// Never read or written: it only keeps the tty alive between peers.
    _slave: OwnedFd,
    path: PathBuf,
}

impl Pty {
    /// A new pair: the slave raw (no echo, no line editing, no CR/LF translation, 8 bits), the
    /// master non-blocking, both close-on-exec so the launcher's child processes do not inherit
    /// them (a child holding the master would keep the line alive after the relay is gone).
    pub fn open() -> io::Result<Pty> {
        let pair = nix::pty::openpty(None, None)?;
        for fd in [pair.master.as_fd(), pair.slave.as_fd()] {
            set_close_on_exec(fd)?;
        }
        set_raw(pair.slave.as_fd())?;
        set_nonblocking(pair.master.as_fd())?;
        // The slave's own name, not openpty's: that buffer has no length.
        let path = nix::unistd::ttyname(pair.slave.as_fd())?;
        Ok(Pty {
            master: pair.master,
            _slave: pair.slave,
            path,
        })
    }

    /// The slave's path (`/dev/pts/N`): what a peer opens as its serial port.
    pub fn path(&self) -> &Path {
        &self.path
    }

    pub(crate) fn master(&self) -> BorrowedFd<'_> {
        self.master.as_fd()
    }
}

fn set_close_on_exec(fd: BorrowedFd<'_>) -> io::Result<()> {
    let flags = FdFlag::from_bits_retain(fcntl(fd, FcntlArg::F_GETFD)?);
    fcntl(fd, FcntlArg::F_SETFD(flags | FdFlag::FD_CLOEXEC))?;
    Ok(())
}

fn set_nonblocking(fd: BorrowedFd<'_>) -> io::Result<()> {
    let flags = OFlag::from_bits_retain(fcntl(fd, FcntlArg::F_GETFL)?);
    fcntl(fd, FcntlArg::F_SETFL(flags | OFlag::O_NONBLOCK))?;
    Ok(())
}

/// Raw mode (cfmakeraw) on the tty behind `fd`: bytes pass as they are, both ways.
pub(crate) fn set_raw(fd: BorrowedFd<'_>) -> io::Result<()> {
    let mut termios = tcgetattr(fd)?;
    cfmakeraw(&mut termios);
    tcsetattr(fd, SetArg::TCSANOW, &termios)?;
    Ok(())
}

/// Reads what `fd` has without blocking; `ErrorKind::WouldBlock` if nothing.
pub(crate) fn read(fd: BorrowedFd<'_>, buf: &mut [u8]) -> io::Result<usize> {
    Ok(nix::unistd::read(fd, buf)?)
}

/// Writes what `fd` takes without blocking (possibly part of `buf`); `WouldBlock` if nothing.
pub(crate) fn write(fd: BorrowedFd<'_>, buf: &[u8]) -> io::Result<usize> {
    Ok(nix::unistd::write(fd, buf)?)
}

/// What `wait` found ready.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct Ready {
    pub readable: bool,
    pub writable: bool,
}

/// Waits until `read_fd` has input or `write_fd` has room, or `timeout` passes (nanosecond
/// resolution: ppoll, since poll's milliseconds are coarser than a byte at 921600 baud). Either
/// fd may be absent; with neither, this is a sleep. An error or hang-up on `read_fd` counts as
/// readable, so the caller's read reports it.
pub(crate) fn wait(
    read_fd: Option<BorrowedFd<'_>>,
    write_fd: Option<BorrowedFd<'_>>,
    timeout: Duration,
) -> io::Result<Ready> {
    let read = read_fd.map(|fd| PollFd::new(fd, PollFlags::POLLIN));
    let write = write_fd.map(|fd| PollFd::new(fd, PollFlags::POLLOUT));
    let (mut both, mut one);
    let fds: &mut [PollFd<'_>] = match (read, write) {
        (Some(read), Some(write)) => {
            both = [read, write];
            &mut both
        }
        (Some(fd), None) | (None, Some(fd)) => {
            one = [fd];
            &mut one
        }
        (None, None) => &mut [],
    };
    let timeout = Duration::new(
        timeout.as_secs().min(LONGEST_WAIT_S),
        timeout.subsec_nanos(),
    );
    // No signal mask: the thread's stays as it is.
    match ppoll(fds, Some(TimeSpec::from_duration(timeout)), None) {
        Err(nix::errno::Errno::EINTR) => return Ok(Ready::default()),
        other => other?,
    };
    let mut ready = Ready::default();
    for fd in fds.iter() {
        let revents = fd.revents().unwrap_or(PollFlags::empty());
        if fd.events().contains(PollFlags::POLLIN)
            && revents.intersects(PollFlags::POLLIN | PollFlags::POLLHUP | PollFlags::POLLERR)
        {
            ready.readable = true;
        }
        if fd.events().contains(PollFlags::POLLOUT)
            && revents.intersects(PollFlags::POLLOUT | PollFlags::POLLERR)
        {
            ready.writable = true;
        }
    }
    Ok(ready)
}

/// A peer's end: what a vehicle emulator or the bridge does with the slave path, here for tests.
#[cfg(test)]
pub(crate) mod peer {
    use std::time::Instant;

    use super::*;

    /// If nothing arrives for this long, a test read gives up: a guard against hanging, not a
    /// timing requirement.
    const QUIET: Duration = Duration::from_secs(5);

    /// Bytes taken per read; any size works, this one is a pty's line buffer.
    const READ_CHUNK: usize = 4096;

    pub fn open(path: &Path) -> io::Result<OwnedFd> {
        let flags = OFlag::O_RDWR | OFlag::O_NOCTTY | OFlag::O_NONBLOCK | OFlag::O_CLOEXEC;
        let fd = nix::fcntl::open(path, flags, nix::sys::stat::Mode::empty())?;
        set_raw(fd.as_fd())?;
        Ok(fd)
    }

    pub fn write_all(fd: BorrowedFd<'_>, mut bytes: &[u8]) -> io::Result<()> {
        while !bytes.is_empty() {
            match write(fd, bytes) {
                Ok(n) => bytes = &bytes[n..],
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                    wait(None, Some(fd), QUIET)?;
                }
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
        Ok(())
    }

    /// Reads until `n` bytes came or the line stayed quiet for `QUIET`.
    pub fn read_up_to(fd: BorrowedFd<'_>, n: usize) -> io::Result<Vec<u8>> {
        let mut got = Vec::with_capacity(n);
        let mut buf = [0u8; READ_CHUNK];
        let mut last = Instant::now();
        while got.len() < n && last.elapsed() < QUIET {
            wait(Some(fd), None, QUIET.saturating_sub(last.elapsed()))?;
            match read(fd, &mut buf[..(n - got.len()).min(READ_CHUNK)]) {
                Ok(k) => {
                    got.extend_from_slice(&buf[..k]);
                    last = Instant::now();
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::WouldBlock | io::ErrorKind::Interrupted
                    ) => {}
                Err(e) => return Err(e),
            }
        }
        Ok(got)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bytes a cooked tty would translate or act on: NUL, ^C, ^D, LF, CR, ^S, ^Q, DEL, and high bytes.
    const SPECIAL: &[u8] = &[0x00, 0x03, 0x04, b'\n', b'\r', 0x11, 0x13, 0x7f, 0x80, 0xff];

    fn all_bytes() -> Vec<u8> {
        (0..=255u8).chain(SPECIAL.iter().copied()).collect()
    }

    #[test]
    fn open_gives_a_pts_path() {
        let pty = Pty::open().unwrap();
        assert!(
            pty.path().starts_with("/dev/pts"),
            "{}",
            pty.path().display()
        );
        assert!(pty.path().exists());
    }

    #[test]
    fn every_byte_passes_unchanged_both_ways() {
        let pty = Pty::open().unwrap();
        let peer = peer::open(pty.path()).unwrap();
        let bytes = all_bytes();
        peer::write_all(pty.master(), &bytes).unwrap();
        assert_eq!(peer::read_up_to(peer.as_fd(), bytes.len()).unwrap(), bytes);
        peer::write_all(peer.as_fd(), &bytes).unwrap();
        assert_eq!(
            peer::read_up_to(pty.master(), bytes.len()).unwrap(),
            bytes,
            "no echo, no translation"
        );
    }

    #[test]
    fn master_reads_would_block_not_eio_after_a_peer_left() {
        let pty = Pty::open().unwrap();
        drop(peer::open(pty.path()).unwrap());
        let err = read(pty.master(), &mut [0u8; 16]).unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::WouldBlock, "{err}");
        // The next peer still finds the line raw and working.
        let peer = peer::open(pty.path()).unwrap();
        peer::write_all(peer.as_fd(), b"\r\n").unwrap();
        assert_eq!(peer::read_up_to(pty.master(), 2).unwrap(), b"\r\n");
    }

    #[test]
    fn wait_times_out_with_nothing_ready() {
        let pty = Pty::open().unwrap();
        assert_eq!(
            wait(Some(pty.master()), None, Duration::from_millis(1)).unwrap(),
            Ready::default()
        );
    }
}
