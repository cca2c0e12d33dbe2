//! The endpoint's link: UDP framed by the endpoint, every frame accounted for ([`UdpLink`]), or
//! rust-mavlink's own connection for TCP and serial.

use std::io::ErrorKind;

use anyhow::Context as _;
use mavlink::dialects::common::MavMessage;
use mavlink::error::MessageReadError;
use mavlink::{MavConnection, MavHeader, MavlinkVersion, SigningConfig, SigningData};

use crate::udp::UdpLink;

/// The endpoint's link: UDP framed here, every frame accounted for ([`UdpLink`]), or
/// rust-mavlink's own connection for TCP and serial.
pub(super) enum Link {
    Udp(UdpLink),
    Other(mavlink::Connection<MavMessage>),
}

/// What one read of the link gave.
pub(super) enum Read {
    Nothing,
    Frames(crate::udp::Frames),
    Unreadable(String),
}

impl Link {
    pub(super) fn open(address: &str, key: Option<[u8; 32]>) -> anyhow::Result<Self> {
        let what = || format!("opening the MAVLink link mavlink.connect = {address:?}");
        // Link id 0: one link per endpoint. Outgoing frames are signed; unsigned ones are not read.
        let config = key.map(|k| SigningConfig::new(k, 0, true, false));
        if let Some(udp) = UdpLink::open(address, config.clone().map(SigningData::from_config))
            .with_context(what)?
        {
            return Ok(Self::Udp(udp));
        }
        let mut link = mavlink::connect::<MavMessage>(address).with_context(what)?;
        link.set_protocol_version(MavlinkVersion::V2);
        // Sends MAVLink 2; takes both, as autopilots do (a station may start in MAVLink 1),
        // unless frames must be signed, which MAVLink 1 cannot be.
        link.set_allow_recv_any_version(config.is_none());
        link.setup_signing(config);
        Ok(Self::Other(link))
    }

    pub(super) fn send(&self, header: &MavHeader, msg: &MavMessage) -> Result<(), String> {
        match self {
            Self::Udp(l) => l.send(header, msg).map_err(|e| e.to_string()),
            Self::Other(l) => l.send(header, msg).map(drop).map_err(|e| e.to_string()),
        }
    }

    pub(super) fn read(&self) -> Read {
        match self {
            Self::Udp(l) => match l.try_recv() {
                Ok(Some(frames)) => Read::Frames(frames),
                Ok(None) => Read::Nothing,
                Err(e) => Read::Unreadable(e.to_string()),
            },
            Self::Other(l) => match l.try_recv() {
                Ok(m) => Read::Frames(vec![Ok(m)]),
                Err(MessageReadError::Io(e))
                    if matches!(
                        e.kind(),
                        ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::NotConnected
                    ) =>
                {
                    // NotConnected: a TCP client that has not connected yet.
                    Read::Nothing
                }
                Err(e) => Read::Unreadable(e.to_string()),
            },
        }
    }
}
