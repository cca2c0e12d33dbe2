//! MAVLink over UDP with every frame accounted for. rust-mavlink's reader skips a frame it cannot
//! use (bad CRC, unknown message id, cut short, badly signed) without a word, so a ground
//! station's flood of bad frames would leave no trace. Here each datagram is framed with
//! rust-mavlink's own pieces (its raw frames, CRC check, signature check and parser), and what
//! does not become a message is counted by [`Dropped`] reason. Sending is rust-mavlink's writer.

use std::io;
use std::net::{SocketAddr, UdpSocket};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU8, Ordering};

use mavlink::consts::v2::{IFLAG_SIGNED, SIGNATURE_SIZE};
use mavlink::dialects::common::MavMessage;
use mavlink::{
    MAVLinkV1MessageRaw, MAVLinkV2MessageRaw, MavHeader, MavlinkVersion, Message, SigningData,
};

const STX_V1: u8 = 0xFE;
const STX_V2: u8 = 0xFD;
/// Bytes before the payload: STX, then 5 (MAVLink 1) or 9 (MAVLink 2) header bytes.
const HEAD_V1: usize = 6;
const HEAD_V2: usize = 10;
const CRC: usize = 2;
/// Largest datagram read (a MAVLink 2 frame is at most 280 bytes; a station may pack several).
const DATAGRAM: usize = 65_536;

/// Why bytes did not become a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Dropped {
    /// Bytes before any frame start (one count per run of them).
    Garbage,
    /// A frame longer than what is left of the datagram.
    Truncated,
    /// Incompatibility flags this receiver does not know (MAVLink says: drop the frame).
    UnknownFlags,
    UnknownId,
    BadCrc,
    /// Unsigned (or MAVLink 1) where a signature is required.
    Unsigned,
    /// Signed, but not with the key, or replayed.
    BadSignature,
    /// Known id and good CRC, but the payload does not decode.
    Undecodable,
}

impl Dropped {
    pub fn name(self) -> &'static str {
        match self {
            Self::Garbage => "Garbage",
            Self::Truncated => "Truncated",
            Self::UnknownFlags => "UnknownFlags",
            Self::UnknownId => "UnknownId",
            Self::BadCrc => "BadCrc",
            Self::Unsigned => "Unsigned",
            Self::BadSignature => "BadSignature",
            Self::Undecodable => "Undecodable",
        }
    }
}

/// What one datagram held, frame by frame.
pub type Frames = Vec<Result<(MavHeader, MavMessage), Dropped>>;

/// The frames of `datagram`, each a message or the reason it is not one. With `signing`, only
/// MAVLink 2 frames signed with its key are messages.
pub fn decode(datagram: &[u8], signing: Option<&SigningData>) -> Frames {
    let mut out = Vec::new();
    let mut rest = datagram;
    while !rest.is_empty() {
        let Some(start) = rest.iter().position(|&b| b == STX_V1 || b == STX_V2) else {
            out.push(Err(Dropped::Garbage));
            break;
        };
        if start > 0 {
            out.push(Err(Dropped::Garbage));
            rest = &rest[start..];
        }
        let (frame, used) = match rest[0] {
            STX_V2 => v2(rest, signing),
            _ => v1(rest, signing),
        };
        out.push(frame);
        match used {
            Some(n) => rest = &rest[n..],
            None => break,
        }
    }
    out
}

/// One MAVLink 2 frame at the start of `b`, and the bytes it took (none: the datagram is spent).
fn v2(
    b: &[u8],
    signing: Option<&SigningData>,
) -> (Result<(MavHeader, MavMessage), Dropped>, Option<usize>) {
    if b.len() < HEAD_V2 {
        return (Err(Dropped::Truncated), None);
    }
    let (len, flags) = (usize::from(b[1]), b[2]);
    if flags & !IFLAG_SIGNED != 0 {
        // Without knowing the flag, the frame's length is unknown: the rest is spent.
        return (Err(Dropped::UnknownFlags), None);
    }
    let signed = flags & IFLAG_SIGNED != 0;
    let total = HEAD_V2 + len + CRC + if signed { SIGNATURE_SIZE } else { 0 };
    if b.len() < total {
        return (Err(Dropped::Truncated), None);
    }
    let mut raw = MAVLinkV2MessageRaw::new();
    raw.as_mut_slice()[..total].copy_from_slice(&b[..total]);
    let verdict = (|| {
        let id = raw.message_id();
        if MavMessage::default_message_from_id(id).is_none() {
            return Err(Dropped::UnknownId);
        }
        if !raw.has_valid_crc::<MavMessage>() {
            return Err(Dropped::BadCrc);
        }
        if let Some(s) = signing {
            if !signed {
                return Err(Dropped::Unsigned);
            }
            if !s.verify_signature(&raw) {
                return Err(Dropped::BadSignature);
            }
        }
        let msg = MavMessage::parse(MavlinkVersion::V2, id, raw.payload())
            .map_err(|_| Dropped::Undecodable)?;
        let header = MavHeader {
            system_id: raw.system_id(),
            component_id: raw.component_id(),
            sequence: raw.sequence(),
        };
        Ok((header, msg))
    })();
    (verdict, Some(total))
}

fn v1(
    b: &[u8],
    signing: Option<&SigningData>,
) -> (Result<(MavHeader, MavMessage), Dropped>, Option<usize>) {
    if b.len() < HEAD_V1 {
        return (Err(Dropped::Truncated), None);
    }
    let total = HEAD_V1 + usize::from(b[1]) + CRC;
    if b.len() < total {
        return (Err(Dropped::Truncated), None);
    }
    let mut raw = MAVLinkV1MessageRaw::new();
    raw.as_mut_slice()[..total].copy_from_slice(&b[..total]);
    let id = u32::from(raw.message_id());
    let verdict = if MavMessage::default_message_from_id(id).is_none() {
        Err(Dropped::UnknownId)
    } else if !raw.has_valid_crc::<MavMessage>() {
        Err(Dropped::BadCrc)
    } else if signing.is_some() {
        // MAVLink 1 has no signature.
        Err(Dropped::Unsigned)
    } else {
        MavMessage::parse(MavlinkVersion::V1, id, raw.payload())
            .map(|msg| {
                let header = MavHeader {
                    system_id: u32::from(raw.system_id()),
                    component_id: raw.component_id(),
                    sequence: raw.sequence(),
                };
                (header, msg)
            })
            .map_err(|_| Dropped::Undecodable)
    };
    (verdict, Some(total))
}

/// A UDP MAVLink link: `udpin:HOST:PORT` listens and answers whoever sent last; `udpout:HOST:PORT`
/// sends there (rust-mavlink's address forms).
pub struct UdpLink {
    socket: UdpSocket,
    peer: Mutex<Option<SocketAddr>>,
    listens: bool,
    signing: Option<SigningData>,
    sequence: AtomicU8,
    /// Where datagrams are read into: one buffer for the link's life, not one per read (the
    /// endpoint reads many times a millisecond, mostly to find nothing).
    buffer: Mutex<Box<[u8]>>,
}

impl UdpLink {
    /// Opens `address`, or returns `None` for an address that is not UDP.
    pub fn open(address: &str, signing: Option<SigningData>) -> io::Result<Option<Self>> {
        let (listens, at) = if let Some(at) = address.strip_prefix("udpin:") {
            (true, at)
        } else if let Some(at) = address.strip_prefix("udpout:") {
            (false, at)
        } else {
            return Ok(None);
        };
        let at: SocketAddr = std::net::ToSocketAddrs::to_socket_addrs(at)?
            .next()
            .ok_or_else(|| {
                io::Error::new(
                    io::ErrorKind::InvalidInput,
                    format!("no address in {address:?}"),
                )
            })?;
        let socket = if listens {
            UdpSocket::bind(at)?
        } else {
            let any: SocketAddr = if at.is_ipv4() { "0.0.0.0:0" } else { "[::]:0" }
                .parse()
                .expect("a valid address");
            UdpSocket::bind(any)?
        };
        socket.set_nonblocking(true)?;
        Ok(Some(Self {
            socket,
            peer: Mutex::new((!listens).then_some(at)),
            listens,
            signing,
            sequence: AtomicU8::new(0),
            buffer: Mutex::new(vec![0; DATAGRAM].into_boxed_slice()),
        }))
    }

    /// Sends one message as MAVLink 2 (signed when a key is set). Nobody to send to yet (a
    /// listening link before its first datagram) or nobody listening there is not an error.
    pub fn send(&self, header: &MavHeader, msg: &MavMessage) -> io::Result<()> {
        let Some(peer) = *self.peer.lock().expect("peer lock") else {
            return Ok(());
        };
        let header = MavHeader {
            sequence: self.sequence.fetch_add(1, Ordering::Relaxed),
            ..*header
        };
        let mut bytes = Vec::with_capacity(280);
        mavlink::write_v2_msg_signed(&mut bytes, header, msg, self.signing.as_ref())
            .map_err(|e| io::Error::other(e.to_string()))?;
        match self.socket.send_to(&bytes, peer) {
            Err(e) if e.kind() == io::ErrorKind::ConnectionRefused => Ok(()),
            r => r.map(drop),
        }
    }

    /// The frames of the next datagram, or none when nothing is waiting.
    pub fn try_recv(&self) -> io::Result<Option<Frames>> {
        let mut buf = self.buffer.lock().expect("buffer lock");
        match self.socket.recv_from(&mut buf) {
            Ok((n, from)) => {
                if self.listens {
                    *self.peer.lock().expect("peer lock") = Some(from);
                }
                Ok(Some(decode(&buf[..n], self.signing.as_ref())))
            }
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock | io::ErrorKind::ConnectionRefused
                ) =>
            {
                Ok(None)
            }
            Err(e) => Err(e),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::SigningConfig;
    use mavlink::dialects::common::*;

    fn heartbeat() -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 7,
            mavlink_version: 3,
            ..Default::default()
        })
    }

    fn frame(msg: &MavMessage, signing: Option<&SigningData>) -> Vec<u8> {
        let header = MavHeader {
            system_id: 255,
            component_id: 190,
            sequence: 9,
        };
        let mut bytes = Vec::new();
        mavlink::write_v2_msg_signed(&mut bytes, header, msg, signing).unwrap();
        bytes
    }

    fn reasons(frames: &Frames) -> Vec<Result<u32, Dropped>> {
        frames
            .iter()
            .map(|f| f.as_ref().map(|(_, m)| m.message_id()).map_err(|d| *d))
            .collect()
    }

    #[test]
    fn every_kind_of_bad_frame_is_named() {
        let good = frame(&heartbeat(), None);
        let mut bad_crc = good.clone();
        *bad_crc.last_mut().unwrap() ^= 0xFF;
        // A MAVLink 2 frame of message id 0x7FFFFF, which no dialect has.
        let unknown = [
            0xFD, 4, 0, 0, 0, 255, 190, 0xFF, 0xFF, 0x7F, 1, 2, 3, 4, 0x12, 0x34,
        ];
        let mut flags = good.clone();
        flags[2] = 0x80;
        for (bytes, want) in [
            (good.clone(), Ok(0)),
            (bad_crc, Err(Dropped::BadCrc)),
            (good[..good.len() / 2].to_vec(), Err(Dropped::Truncated)),
            (unknown.to_vec(), Err(Dropped::UnknownId)),
            (flags, Err(Dropped::UnknownFlags)),
            ((0..=0xFC).collect(), Err(Dropped::Garbage)),
        ] {
            assert_eq!(reasons(&decode(&bytes, None)), [want], "{bytes:02x?}");
        }
        // Garbage, then two frames in one datagram.
        let mut packed = vec![1, 2, 3];
        packed.extend(&good);
        packed.extend(&good);
        assert_eq!(
            reasons(&decode(&packed, None)),
            [Err(Dropped::Garbage), Ok(0), Ok(0)]
        );
        let (header, _) = decode(&good, None).remove(0).unwrap();
        assert_eq!(
            (header.system_id, header.component_id, header.sequence),
            (255, 190, 9)
        );
    }

    #[test]
    fn with_a_key_only_frames_signed_with_it_pass() {
        let key = [0x42; 32];
        let ours = SigningData::from_config(SigningConfig::new(key, 0, true, false));
        let theirs = SigningData::from_config(SigningConfig::new([7; 32], 0, true, false));
        let check = SigningData::from_config(SigningConfig::new(key, 0, true, false));
        let unsigned = frame(&heartbeat(), None);
        assert_eq!(
            reasons(&decode(&unsigned, Some(&check))),
            [Err(Dropped::Unsigned)]
        );
        let wrong = frame(&heartbeat(), Some(&theirs));
        assert_eq!(
            reasons(&decode(&wrong, Some(&check))),
            [Err(Dropped::BadSignature)]
        );
        let signed = frame(&heartbeat(), Some(&ours));
        assert_eq!(reasons(&decode(&signed, Some(&check))), [Ok(0)]);
        // The same frame again is a replay.
        assert_eq!(
            reasons(&decode(&signed, Some(&check))),
            [Err(Dropped::BadSignature)]
        );
        // Unsigned frames pass without a key.
        assert_eq!(reasons(&decode(&unsigned, None)), [Ok(0)]);
    }
}
