//! A pseudo-terminal pair, and the few system calls the relay makes on it. Everything here that
//! touches the OS is in this file, so the relay is safe code.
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

use std::ffi::CStr;
use std::io;
use std::os::fd::{AsFd, AsRawFd, BorrowedFd, FromRawFd, OwnedFd};
use std::os::unix::ffi::OsStrExt;
use std::path::{Path, PathBuf};
use std::ptr;
use std::time::Duration;

/// Room for a slave's name: `/dev/pts/N`, far shorter; ptsname_r reports ERANGE if not.
const PATH_BUFFER: usize = 64;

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
        let (master, slave) = open_pair()?;
        for fd in [master.as_fd(), slave.as_fd()] {
            set_fd_flag(fd, libc::FD_CLOEXEC)?;
        }
        set_raw(slave.as_fd())?;
        set_nonblocking(master.as_fd())?;
        let path = slave_path(master.as_fd())?;
        Ok(Pty {
            master,
            _slave: slave,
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

fn check(rc: libc::c_int) -> io::Result<libc::c_int> {
    if rc < 0 {
        Err(io::Error::last_os_error())
    } else {
        Ok(rc)
    }
}

fn check_size(n: libc::ssize_t) -> io::Result<usize> {
    usize::try_from(n).map_err(|_| io::Error::last_os_error())
}

fn open_pair() -> io::Result<(OwnedFd, OwnedFd)> {
    let (mut master, mut slave): (libc::c_int, libc::c_int) = (-1, -1);
    // SAFETY: openpty writes one fd into each of the two valid, exclusively borrowed ints. The
    // name, termios and winsize pointers are null, which openpty takes as "not wanted" (its name
    // buffer has no length, so the path is asked for with ptsname_r instead).
    check(unsafe {
        libc::openpty(
            &mut master,
            &mut slave,
            ptr::null_mut(),
            ptr::null(),
            ptr::null(),
        )
    })?;
    // SAFETY: openpty succeeded, so both are open fds that nothing else owns; each is wrapped once.
    Ok(unsafe { (OwnedFd::from_raw_fd(master), OwnedFd::from_raw_fd(slave)) })
}

fn set_fd_flag(fd: BorrowedFd<'_>, flag: libc::c_int) -> io::Result<()> {
    // SAFETY: F_GETFD/F_SETFD on an fd that `fd` keeps open; no pointers are passed.
    unsafe {
        let flags = check(libc::fcntl(fd.as_raw_fd(), libc::F_GETFD))?;
        check(libc::fcntl(fd.as_raw_fd(), libc::F_SETFD, flags | flag))?;
    }
    Ok(())
}

fn set_nonblocking(fd: BorrowedFd<'_>) -> io::Result<()> {
    // SAFETY: F_GETFL/F_SETFL on an fd that `fd` keeps open; no pointers are passed.
    unsafe {
        let flags = check(libc::fcntl(fd.as_raw_fd(), libc::F_GETFL))?;
        check(libc::fcntl(
            fd.as_raw_fd(),
            libc::F_SETFL,
            flags | libc::O_NONBLOCK,
        ))?;
    }
    Ok(())
}

/// Raw mode (cfmakeraw) on the tty behind `fd`: bytes pass as they are, both ways.
pub(crate) fn set_raw(fd: BorrowedFd<'_>) -> io::Result<()> {
    // SAFETY: termios is plain old data; all zeroes is a valid value, overwritten by tcgetattr.
    let mut termios: libc::termios = unsafe { std::mem::zeroed() };
    // SAFETY: tcgetattr fills the termios we own through a valid pointer; the fd is open.
    check(unsafe { libc::tcgetattr(fd.as_raw_fd(), &mut termios) })?;
    // SAFETY: cfmakeraw only edits the flags of the termios it is given, a valid local.
    unsafe { libc::cfmakeraw(&mut termios) };
    // SAFETY: tcsetattr reads the termios through a valid pointer; the fd is open.
    check(unsafe { libc::tcsetattr(fd.as_raw_fd(), libc::TCSANOW, &termios) })?;
    Ok(())
}

fn slave_path(master: BorrowedFd<'_>) -> io::Result<PathBuf> {
    let mut name = [0 as libc::c_char; PATH_BUFFER];
    // SAFETY: ptsname_r writes a NUL-terminated name of at most `name.len()` bytes into the
    // buffer we own, or fails without writing past it.
    let rc = unsafe { libc::ptsname_r(master.as_raw_fd(), name.as_mut_ptr(), name.len()) };
    if rc != 0 {
        return Err(io::Error::from_raw_os_error(rc));
    }
    // SAFETY: on success the buffer holds a NUL-terminated string, and it outlives the borrow.
    let name = unsafe { CStr::from_ptr(name.as_ptr()) };
    Ok(PathBuf::from(std::ffi::OsStr::from_bytes(name.to_bytes())))
}

/// Reads what `fd` has without blocking; `ErrorKind::WouldBlock` if nothing.
pub(crate) fn read(fd: BorrowedFd<'_>, buf: &mut [u8]) -> io::Result<usize> {
    // SAFETY: read writes at most `buf.len()` bytes into the buffer we borrow mutably; the fd is open.
    check_size(unsafe { libc::read(fd.as_raw_fd(), buf.as_mut_ptr().cast(), buf.len()) })
}

/// Writes what `fd` takes without blocking (possibly part of `buf`); `WouldBlock` if nothing.
pub(crate) fn write(fd: BorrowedFd<'_>, buf: &[u8]) -> io::Result<usize> {
    // SAFETY: write reads at most `buf.len()` bytes from the buffer we borrow; the fd is open.
    check_size(unsafe { libc::write(fd.as_raw_fd(), buf.as_ptr().cast(), buf.len()) })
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
    let mut fds = [libc::pollfd {
        fd: -1,
        events: 0,
        revents: 0,
    }; 2];
    let mut n = 0;
    for (fd, events) in [(read_fd, libc::POLLIN), (write_fd, libc::POLLOUT)] {
        if let Some(fd) = fd {
            fds[n] = libc::pollfd {
                fd: fd.as_raw_fd(),
                events,
                revents: 0,
            };
            n += 1;
        }
    }
    let ts = libc::timespec {
        tv_sec: libc::time_t::try_from(timeout.as_secs()).unwrap_or(libc::time_t::MAX),
        // Below 10^9, so it fits a c_long of any width.
        tv_nsec: timeout.subsec_nanos() as libc::c_long,
    };
    // SAFETY: `fds` is a valid array of at least `n` pollfds that ppoll may update; `ts` is a
    // valid timespec; a null signal mask leaves the thread's mask as it is.
    match check(unsafe { libc::ppoll(fds.as_mut_ptr(), n as libc::nfds_t, &ts, ptr::null()) }) {
        Err(e) if e.kind() == io::ErrorKind::Interrupted => return Ok(Ready::default()),
        other => other?,
    };
    let mut ready = Ready::default();
    for fd in &fds[..n] {
        if fd.events & libc::POLLIN != 0
            && fd.revents & (libc::POLLIN | libc::POLLHUP | libc::POLLERR) != 0
        {
            ready.readable = true;
        }
        if fd.events & libc::POLLOUT != 0 && fd.revents & (libc::POLLOUT | libc::POLLERR) != 0 {
            ready.writable = true;
        }
    }
    Ok(ready)
}

/// A peer's end: what a vehicle emulator or the bridge does with the slave path, here for tests.
#[cfg(test)]
pub(crate) mod peer {
    use std::ffi::CString;
    use std::time::Instant;

    use super::*;

    /// If nothing arrives for this long, a test read gives up: a guard against hanging, not a
    /// timing requirement.
    const QUIET: Duration = Duration::from_secs(5);

    /// Bytes taken per read; any size works, this one is a pty's line buffer.
    const READ_CHUNK: usize = 4096;

    pub fn open(path: &Path) -> io::Result<OwnedFd> {
        let c_path = CString::new(path.as_os_str().as_bytes()).map_err(io::Error::other)?;
        let flags = libc::O_RDWR | libc::O_NOCTTY | libc::O_NONBLOCK | libc::O_CLOEXEC;
        // SAFETY: `c_path` is a valid NUL-terminated string that outlives the call.
        let fd = check(unsafe { libc::open(c_path.as_ptr(), flags) })?;
        // SAFETY: open succeeded, so `fd` is an open fd that nothing else owns.
        let fd = unsafe { OwnedFd::from_raw_fd(fd) };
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
