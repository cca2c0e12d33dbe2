//! Free loopback ports for the bench's and the tests' own servers, bound with the protocol that
//! will use them: a port free for TCP may be taken for UDP (and the other way round), so a QUIC
//! or MAVLink-over-UDP server handed a TCP-free port can fail to bind.

use std::net::{TcpListener, UdpSocket};

/// The transport under a link's scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Protocol {
    Tcp,
    Udp,
}

impl Protocol {
    /// The transport of a Zenoh endpoint's or a rust-mavlink address's scheme (`tcp`, `tls`,
    /// `quic`, `udp`, `udpin`, `tcpout`, …); `None` for one that is neither (serial).
    pub fn of_scheme(scheme: &str) -> Option<Self> {
        match scheme {
            "tcp" | "tls" | "ws" | "tcpin" | "tcpout" => Some(Self::Tcp),
            "udp" | "quic" | "udpin" | "udpout" | "udpbcast" => Some(Self::Udp),
            _ => None,
        }
    }
}

/// A socket bound to a kernel-picked port of 127.0.0.1; the port is free while it is held.
enum Held {
    Tcp(TcpListener),
    Udp(UdpSocket),
}

impl Held {
    fn bind(protocol: Protocol) -> std::io::Result<Self> {
        Ok(match protocol {
            Protocol::Tcp => Self::Tcp(TcpListener::bind("127.0.0.1:0")?),
            Protocol::Udp => Self::Udp(UdpSocket::bind("127.0.0.1:0")?),
        })
    }

    fn port(&self) -> std::io::Result<u16> {
        Ok(match self {
            Self::Tcp(l) => l.local_addr()?.port(),
            Self::Udp(s) => s.local_addr()?.port(),
        })
    }
}

/// A port of 127.0.0.1 that nobody holds for `protocol` now, released for the caller's server
/// to bind.
pub fn free_port(protocol: Protocol) -> std::io::Result<u16> {
    Held::bind(protocol)?.port()
}

/// `N` distinct such ports: each is held until all are picked, so none is picked twice.
pub fn free_ports<const N: usize>(protocol: Protocol) -> std::io::Result<[u16; N]> {
    let held = (0..N)
        .map(|_| Held::bind(protocol))
        .collect::<std::io::Result<Vec<_>>>()?;
    let mut ports = [0; N];
    for (p, h) in ports.iter_mut().zip(&held) {
        *p = h.port()?;
    }
    Ok(ports)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schemes_map_to_their_transport() {
        assert_eq!(Protocol::of_scheme("quic"), Some(Protocol::Udp));
        assert_eq!(Protocol::of_scheme("udpin"), Some(Protocol::Udp));
        assert_eq!(Protocol::of_scheme("tls"), Some(Protocol::Tcp));
        assert_eq!(Protocol::of_scheme("serial"), None);
    }

    /// Another process on the machine may take a released port before it is bound again (the
    /// window every picked port has), so a pick may be retried, but not every one may fail.
    #[test]
    fn a_free_udp_port_binds_for_udp() {
        let binds = |protocol| {
            (0..5).any(|_| {
                let [a, b] = free_ports::<2>(protocol).unwrap();
                assert_ne!(a, b);
                match protocol {
                    Protocol::Udp => UdpSocket::bind(("127.0.0.1", a)).is_ok(),
                    Protocol::Tcp => TcpListener::bind(("127.0.0.1", a)).is_ok(),
                }
            })
        };
        assert!(binds(Protocol::Udp));
        assert!(binds(Protocol::Tcp));
    }
}
