//! The emulated UART: two ptys, and one thread per direction that moves bytes between their
//! masters at the line's rate, through the fault model.

use std::collections::VecDeque;
use std::io;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};
use skyloop_types::LineFaults;

use super::faults::{BITS_PER_BYTE, FaultCounts, FaultModel, Pacer};
use super::pty::{self, Pty};

/// A UART driver's transmit buffer (Linux's serial core: one page). Bytes the line has not yet
/// sent beyond this stay unread in the writer's pty, so its writes block as a real tty's would.
pub const TX_BUFFER_BYTES: usize = 4096;

/// The longest a relay thread sleeps without looking at its stop flag: how long dropping the
/// relay may wait for it.
const STOP_TICK: Duration = Duration::from_millis(10);

/// The fault streams of the two directions (`FaultModel::new`'s `stream`).
const STREAM_TO_VEHICLE: u64 = 0;
const STREAM_TO_BRIDGE: u64 = 1;

/// What one direction of the line carried.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct DirectionStats {
    /// Bytes read from the sender.
    pub bytes_in: u64,
    /// Bytes written to the receiver (the far end's kernel buffer; a peer may not have read them).
    pub bytes_out: u64,
    pub faults: FaultCounts,
}

/// Both directions of the line.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RelayStats {
    /// Bridge (end A) to vehicle (end B).
    pub to_vehicle: DirectionStats,
    /// Vehicle (end B) to bridge (end A).
    pub to_bridge: DirectionStats,
}

/// An emulated serial line between two pty slaves: end A for the bridge, end B for the vehicle.
/// Dropping it stops both threads and closes the ptys.
#[derive(Debug)]
pub struct Relay {
    bridge: Arc<Pty>,
    vehicle: Arc<Pty>,
    stop: Arc<AtomicBool>,
    to_vehicle: Arc<Mutex<DirectionStats>>,
    to_bridge: Arc<Mutex<DirectionStats>>,
    threads: Vec<JoinHandle<()>>,
}

impl Relay {
    /// Opens the line at `baud` with `faults` drawn from `seed`; time zero of the blackouts is now.
    pub fn open(baud: u32, faults: &LineFaults, seed: u64) -> io::Result<Relay> {
        let origin = Instant::now();
        let mut relay = Relay {
            bridge: Arc::new(Pty::open()?),
            vehicle: Arc::new(Pty::open()?),
            stop: Arc::new(AtomicBool::new(false)),
            to_vehicle: Arc::default(),
            to_bridge: Arc::default(),
            threads: Vec::new(),
        };
        let directions = [
            (
                "line-to-vehicle",
                &relay.bridge,
                &relay.vehicle,
                STREAM_TO_VEHICLE,
                &relay.to_vehicle,
            ),
            (
                "line-to-bridge",
                &relay.vehicle,
                &relay.bridge,
                STREAM_TO_BRIDGE,
                &relay.to_bridge,
            ),
        ];
        let mut workers = Vec::new();
        for (name, src, dst, stream, stats) in directions {
            let worker = Worker {
                name,
                src: Arc::clone(src),
                dst: Arc::clone(dst),
                line: Line::new(baud, faults, seed, stream),
                origin,
                stop: Arc::clone(&relay.stop),
                stats: Arc::clone(stats),
                warned: false,
            };
            workers.push(worker);
        }
        for worker in workers {
            // On failure `relay` is dropped here, which stops and joins the threads already started.
            let thread = std::thread::Builder::new()
                .name(worker.name.into())
                .spawn(move || worker.run())?;
            relay.threads.push(thread);
        }
        Ok(relay)
    }

    /// The slave the bridge opens (end A).
    pub fn bridge_path(&self) -> &Path {
        self.bridge.path()
    }

    /// The slave the vehicle (or its emulator) opens (end B).
    pub fn vehicle_path(&self) -> &Path {
        self.vehicle.path()
    }

    /// What the line has carried so far.
    pub fn stats(&self) -> RelayStats {
        RelayStats {
            to_vehicle: snapshot(&self.to_vehicle),
            to_bridge: snapshot(&self.to_bridge),
        }
    }
}

impl Drop for Relay {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for thread in self.threads.drain(..) {
            if thread.join().is_err() {
                tracing::warn!("an emulated serial line thread panicked");
            }
        }
    }
}

fn snapshot(stats: &Mutex<DirectionStats>) -> DirectionStats {
    // Counters stay meaningful even if a holder panicked mid-update: take them anyway.
    *stats.lock().unwrap_or_else(PoisonError::into_inner)
}

/// Bytes read from the sender, faulted, waiting for the time they reach the receiver.
struct Pending {
    due_s: f64,
    bytes: Vec<u8>,
    sent: usize,
}

/// One direction's line, without I/O: faults, pacing and the bytes in flight.
struct Line {
    faults: FaultModel,
    pacer: Pacer,
    queue: VecDeque<Pending>,
    /// Bytes in `queue` not yet written.
    queued: usize,
    /// The most `queued` may be before the relay stops reading the sender.
    limit: usize,
    last_due_s: f64,
}

impl Line {
    fn new(baud: u32, faults: &LineFaults, seed: u64, stream: u64) -> Self {
        let faults = FaultModel::new(faults, seed, stream);
        Self {
            limit: in_flight_limit(baud, faults.max_extra_delay_s()),
            faults,
            pacer: Pacer::new(baud),
            queue: VecDeque::new(),
            queued: 0,
            last_due_s: 0.0,
        }
    }

    fn room(&self) -> usize {
        self.limit.saturating_sub(self.queued)
    }

    /// Takes `chunk`, read from the sender at `now_s`, onto the line.
    ///
    /// The sender's line time is that of every byte it sent, lost or not: a UART shifts out what
    /// it is given, and what the wire does to it is the receiver's problem.
    fn push(&mut self, chunk: &[u8], now_s: f64) -> FaultCounts {
        let mut bytes = Vec::with_capacity(chunk.len());
        let counts = self.faults.apply(chunk, now_s, &mut bytes);
        let sent_s = self.pacer.deliver_at(now_s, chunk.len());
        // Jitter must not reorder bytes: a chunk never arrives before the one ahead of it.
        let due_s = (sent_s + self.faults.extra_delay_s()).max(self.last_due_s);
        self.last_due_s = due_s;
        if !bytes.is_empty() {
            self.queued += bytes.len();
            self.queue.push_back(Pending {
                due_s,
                bytes,
                sent: 0,
            });
        }
        counts
    }

    /// The bytes of the first chunk that are due by `now_s` and not yet written.
    fn due(&self, now_s: f64) -> Option<&[u8]> {
        self.queue
            .front()
            .filter(|p| p.due_s <= now_s)
            .map(|p| &p.bytes[p.sent..])
    }

    /// Marks `n` bytes of the first chunk as gone (written, or lost to a write error).
    fn consume(&mut self, n: usize) {
        let Some(head) = self.queue.front_mut() else {
            return;
        };
        let n = n.min(head.bytes.len() - head.sent);
        head.sent += n;
        self.queued -= n;
        if head.sent == head.bytes.len() {
            self.queue.pop_front();
        }
    }

    /// How long until the first chunk is due (`None`: nothing in flight).
    fn until_due(&self, now_s: f64) -> Option<Duration> {
        self.queue
            .front()
            .map(|p| Duration::from_secs_f64((p.due_s - now_s).max(0.0)))
    }
}

/// The transmit buffer plus what the wire holds while it delays bytes: without that second
/// term a long `delay_ms` would throttle the line below its rate.
fn in_flight_limit(baud: u32, max_delay_s: f64) -> usize {
    let bytes_per_s = f64::from(baud) / BITS_PER_BYTE;
    TX_BUFFER_BYTES + (bytes_per_s * max_delay_s).ceil() as usize
}

/// One direction's thread: reads `src`'s master, writes `dst`'s.
struct Worker {
    name: &'static str,
    src: Arc<Pty>,
    dst: Arc<Pty>,
    line: Line,
    origin: Instant,
    stop: Arc<AtomicBool>,
    stats: Arc<Mutex<DirectionStats>>,
    /// One warning per direction: a peer that keeps failing must not flood the log.
    warned: bool,
}

/// Why `deliver` stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Delivery {
    /// Nothing more is due yet.
    Done,
    /// The receiver's buffer is full: wait for room.
    Full,
}

impl Worker {
    fn run(mut self) {
        // One transmit buffer per read: more at once would only make the chunks coarser.
        let mut buf = vec![0u8; TX_BUFFER_BYTES];
        while !self.stop.load(Ordering::Relaxed) {
            let delivery = self.deliver();
            let read_ready = self.wait(delivery);
            if read_ready {
                self.take_input(&mut buf);
            }
        }
    }

    fn now_s(&self) -> f64 {
        self.origin.elapsed().as_secs_f64()
    }

    fn update(&self, f: impl FnOnce(&mut DirectionStats)) {
        f(&mut self.stats.lock().unwrap_or_else(PoisonError::into_inner));
    }

    /// Writes everything that is due to the receiver, as far as it takes it.
    fn deliver(&mut self) -> Delivery {
        loop {
            let Some(bytes) = self.line.due(self.now_s()) else {
                return Delivery::Done;
            };
            let (result, len) = (pty::write(self.dst.master(), bytes), bytes.len());
            match result {
                Ok(0) => return Delivery::Full,
                Ok(n) => {
                    self.line.consume(n);
                    self.update(|s| s.bytes_out += n as u64);
                }
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => return Delivery::Full,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => {
                    self.warn_once("write", &e);
                    self.line.consume(len);
                }
            }
        }
    }

    /// Sleeps until the sender has input (if there is room for it), the receiver has room (if it
    /// was full), the next chunk is due, or `STOP_TICK`. True if the sender has input.
    fn wait(&mut self, delivery: Delivery) -> bool {
        let read_fd = (self.line.room() > 0).then(|| self.src.master());
        let write_fd = (delivery == Delivery::Full).then(|| self.dst.master());
        let timeout = match delivery {
            Delivery::Full => STOP_TICK,
            Delivery::Done => self
                .line
                .until_due(self.now_s())
                .map_or(STOP_TICK, |d| d.min(STOP_TICK)),
        };
        match pty::wait(read_fd, write_fd, timeout) {
            Ok(ready) => ready.readable,
            Err(e) => {
                self.warn_once("poll", &e);
                std::thread::sleep(STOP_TICK);
                false
            }
        }
    }

    fn take_input(&mut self, buf: &mut [u8]) {
        let room = self.line.room().min(buf.len());
        match pty::read(self.src.master(), &mut buf[..room]) {
            Ok(n) if n > 0 => {
                let counts = self.line.push(&buf[..n], self.now_s());
                self.update(|s| {
                    s.bytes_in += n as u64;
                    s.faults += counts;
                });
            }
            Ok(_) => {}
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock | io::ErrorKind::Interrupted
                ) => {}
            Err(e) => {
                // EIO would mean no slave fd is open, which the pty's own fd prevents; back off so
                // an error that persists does not turn this thread into a busy loop.
                self.warn_once("read", &e);
                std::thread::sleep(STOP_TICK);
            }
        }
    }

    fn warn_once(&mut self, what: &str, error: &io::Error) {
        if !self.warned {
            self.warned = true;
            tracing::warn!(direction = self.name, %error, "emulated serial line: {what} failed; its bytes are dropped (not reported again)");
        }
    }
}

#[cfg(test)]
mod tests {
    use std::os::fd::{AsFd, OwnedFd};

    use super::pty::peer;
    use super::*;

    /// Fast enough that 10 000 bytes take a few milliseconds on the line.
    const TEST_BAUD: u32 = 3_000_000;
    const N: usize = 10_000;
    const SEED: u64 = 42;

    fn payload() -> Vec<u8> {
        (0..N).map(|i| (i * 7 + i / 256) as u8).collect()
    }

    /// Writes `bytes` at `from` in uneven pieces from another thread, as a peer would, while the
    /// caller reads the far end.
    fn send(from: OwnedFd, bytes: Vec<u8>) -> std::thread::JoinHandle<OwnedFd> {
        std::thread::spawn(move || {
            let mut rest = &bytes[..];
            for size in [1, 17, 256, 1000, 3].iter().cycle() {
                if rest.is_empty() {
                    break;
                }
                let (piece, tail) = rest.split_at((*size).min(rest.len()));
                peer::write_all(from.as_fd(), piece).unwrap();
                rest = tail;
            }
            from
        })
    }

    /// Waits (bounded, as a guard against hanging) until the relay has counted `n` bytes out.
    fn settled(
        relay: &Relay,
        n: u64,
        direction: fn(&RelayStats) -> DirectionStats,
    ) -> DirectionStats {
        let deadline = Instant::now() + Duration::from_secs(5);
        loop {
            let stats = direction(&relay.stats());
            if stats.bytes_out >= n || Instant::now() > deadline {
                return stats;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    fn transfer(from: &Path, to: &Path) -> Vec<u8> {
        let (from, to) = (peer::open(from).unwrap(), peer::open(to).unwrap());
        let writer = send(from, payload());
        let got = peer::read_up_to(to.as_fd(), N).unwrap();
        drop(writer.join().unwrap());
        got
    }

    #[test]
    fn clean_line_delivers_every_byte_unchanged() {
        let relay = Relay::open(TEST_BAUD, &LineFaults::default(), SEED).unwrap();
        let got = transfer(relay.bridge_path(), relay.vehicle_path());
        assert_eq!(got, payload());
        let stats = settled(&relay, N as u64, |s| s.to_vehicle);
        assert_eq!(
            stats,
            DirectionStats {
                bytes_in: N as u64,
                bytes_out: N as u64,
                faults: FaultCounts::default()
            }
        );
        assert_eq!(relay.stats().to_bridge, DirectionStats::default());
    }

    #[test]
    fn flips_are_injected_and_counted() {
        let faults = LineFaults {
            flip: 0.01,
            ..LineFaults::default()
        };
        let relay = Relay::open(TEST_BAUD, &faults, SEED).unwrap();
        let got = transfer(relay.bridge_path(), relay.vehicle_path());
        let sent = payload();
        assert_eq!(got.len(), N);
        let stats = settled(&relay, N as u64, |s| s.to_vehicle);
        let differing: Vec<u32> = sent
            .iter()
            .zip(&got)
            .map(|(a, b)| (a ^ b).count_ones())
            .filter(|&d| d > 0)
            .collect();
        assert!(stats.faults.flipped > 0);
        assert_eq!(differing.len() as u64, stats.faults.flipped);
        assert!(differing.iter().all(|&bits| bits == 1));
        assert_eq!((stats.bytes_in, stats.bytes_out), (N as u64, N as u64));
        assert_eq!(
            stats.faults,
            FaultCounts {
                flipped: stats.faults.flipped,
                ..FaultCounts::default()
            }
        );
    }

    #[test]
    fn vehicle_to_bridge_works_too() {
        let relay = Relay::open(TEST_BAUD, &LineFaults::default(), SEED).unwrap();
        let got = transfer(relay.vehicle_path(), relay.bridge_path());
        assert_eq!(got, payload());
        assert_eq!(
            settled(&relay, N as u64, |s| s.to_bridge).bytes_out,
            N as u64
        );
    }

    #[test]
    fn a_restarted_peer_gets_the_line_back() {
        let relay = Relay::open(TEST_BAUD, &LineFaults::default(), SEED).unwrap();
        drop(peer::open(relay.vehicle_path()).unwrap());
        let got = transfer(relay.bridge_path(), relay.vehicle_path());
        assert_eq!(got, payload());
    }

    #[test]
    fn stats_round_trip_through_json() {
        let stats = RelayStats {
            to_vehicle: DirectionStats {
                bytes_in: 3,
                bytes_out: 2,
                faults: FaultCounts {
                    dropped: 1,
                    ..FaultCounts::default()
                },
            },
            to_bridge: DirectionStats::default(),
        };
        let json = serde_json::to_string(&stats).unwrap();
        assert_eq!(serde_json::from_str::<RelayStats>(&json).unwrap(), stats);
    }

    #[test]
    fn line_paces_and_keeps_order_under_jitter() {
        let faults = LineFaults {
            delay_ms: 1.0,
            jitter_ms: 5.0,
            ..LineFaults::default()
        };
        let mut line = Line::new(TEST_BAUD, &faults, SEED, 0);
        let mut last = 0.0;
        for i in 0..1000 {
            line.push(&[i as u8; 10], f64::from(i) * 1e-4);
            let due = line.queue.back().unwrap().due_s;
            assert!(due >= last);
            last = due;
        }
        assert_eq!(line.queued, 10_000);
        assert_eq!(line.limit, in_flight_limit(TEST_BAUD, 0.006));
    }

    #[test]
    fn in_flight_limit_is_the_tx_buffer_plus_the_delayed_bytes() {
        assert_eq!(in_flight_limit(921_600, 0.0), TX_BUFFER_BYTES);
        assert_eq!(in_flight_limit(1_000_000, 0.01), TX_BUFFER_BYTES + 1000);
    }

    #[test]
    fn consume_moves_through_partial_writes() {
        let mut line = Line::new(TEST_BAUD, &LineFaults::default(), SEED, 0);
        line.push(b"abcdef", 0.0);
        line.push(b"gh", 0.0);
        let later = 1.0;
        assert_eq!(line.due(later), Some(&b"abcdef"[..]));
        line.consume(4);
        assert_eq!(line.due(later), Some(&b"ef"[..]));
        line.consume(2);
        assert_eq!(line.due(later), Some(&b"gh"[..]));
        assert_eq!(line.due(0.0), None, "not due before its time on the wire");
        line.consume(2);
        assert_eq!((line.due(later), line.queued), (None, 0));
    }
}
