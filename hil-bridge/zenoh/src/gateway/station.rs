//! The ground-station side: a Zenoh client that sends commands and reads telemetry. Used by
//! `skyloop cmd` and `skyloop monitor`, and by the tests as the remote party.

use std::time::Duration;

use serde::Serialize;
use zenoh::Wait;
use zenoh::handlers::FifoChannelHandler;
use zenoh::liveliness::LivelinessToken;
use zenoh::sample::Sample;

use crate::gateway::{ACCEPTED, RATE_LIMIT};
use crate::{keys, zenoh_config};
use skyloop_bridge::command::Envelope;
use skyloop_bridge::wire;

/// How long a command waits for its answer.
pub const REPLY_TIMEOUT: Duration = Duration::from_secs(3);

/// The gateway's answer to a command.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Reply {
    Accepted,
    Rejected(String),
    /// Nobody answered: no gateway serves this vehicle, or access control dropped the query.
    NoReply,
}

impl std::fmt::Display for Reply {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Reply::Accepted => f.write_str(ACCEPTED),
            Reply::Rejected(why) => write!(f, "rejected: {why}"),
            Reply::NoReply => f.write_str(
                "no reply: no gateway serves this vehicle, or access control denied the query",
            ),
        }
    }
}

/// A connected ground station.
pub struct Station {
    session: zenoh::Session,
    vehicle: String,
    name: String,
    seq: u64,
    token: Option<LivelinessToken>,
}

/// A station that could not open its session to the gateway, with the likely cause.
#[derive(Debug, thiserror::Error)]
#[error("could not connect to {endpoint} (Zenoh: {zenoh}): {why}")]
pub struct NotConnected {
    pub endpoint: String,
    pub zenoh: String,
    pub why: String,
}

impl Station {
    /// Connects to the gateway at `endpoint` (e.g. `tcp/127.0.0.1:7447`). `extra` holds Zenoh
    /// settings such as TLS trust and user/password (see launch/remote.toml).
    pub fn connect(
        endpoint: &str,
        vehicle: &str,
        name: &str,
        extra: &toml::Table,
    ) -> anyhow::Result<Self> {
        let config = zenoh_config::station(endpoint, extra)?;
        let session = zenoh::open(config).wait().map_err(|e| NotConnected {
            endpoint: endpoint.into(),
            zenoh: e.to_string(),
            why: super::diagnose::why_not(endpoint, extra),
        })?;
        // Counting from the clock in microseconds keeps one-shot stations of the same name increasing.
        let seq = skyloop_bridge::unix_ns() / 1_000;
        Ok(Self {
            session,
            vehicle: vehicle.into(),
            name: name.into(),
            seq,
            token: None,
        })
    }

    /// Declares this station's liveliness token: while it lives and this station commands, the
    /// gateway knows it is there; when it goes, the vehicle does what `commands.on_station_loss` says.
    pub fn declare_alive(&mut self) -> anyhow::Result<()> {
        let key = keys::station_key(&self.vehicle, &self.name);
        let token = self
            .session
            .liveliness()
            .declare_token(key.clone())
            .wait()
            .map_err(|e| anyhow::anyhow!("declaring {key}: {e}"))?;
        self.token = Some(token);
        Ok(())
    }

    /// The envelope of this station's next command.
    pub fn envelope<B>(&mut self, body: B, ttl_ms: u32) -> Envelope<B> {
        self.seq += 1;
        Envelope {
            station: self.name.clone(),
            seq: self.seq,
            issued_unix_ns: skyloop_bridge::unix_ns(),
            ttl_ms,
            body,
        }
    }

    /// Sends `body` to `cmd/<command>` in the binary format and waits for the answer.
    pub fn send<B: Serialize>(
        &mut self,
        command: &str,
        body: B,
        ttl_ms: u32,
    ) -> anyhow::Result<Reply> {
        let env = self.envelope(body, ttl_ms);
        self.send_raw(command, wire::encode(&env))
    }

    /// Sends any payload to `cmd/<command>` and waits for the answer.
    pub fn send_raw(&self, command: &str, payload: Vec<u8>) -> anyhow::Result<Reply> {
        Ok(answer(&self.ask(command, payload)?))
    }

    /// Sends `n` copies of `body` to `cmd/<command>` back to back, each its own command (own
    /// sequence number), without waiting for an answer in between: a flood, as a scripted or
    /// misbehaving station sends. Then waits for every answer.
    pub fn burst<B: Serialize + Clone>(
        &mut self,
        command: &str,
        body: &B,
        n: usize,
        ttl_ms: u32,
    ) -> anyhow::Result<Burst> {
        let pending = (0..n)
            .map(|_| {
                let env = self.envelope(body.clone(), ttl_ms);
                self.ask(command, wire::encode(&env))
            })
            .collect::<anyhow::Result<Vec<_>>>()?;
        let mut out = Burst::default();
        for replies in &pending {
            match answer(replies) {
                Reply::Accepted => out.accepted += 1,
                Reply::Rejected(why) if why.starts_with(RATE_LIMIT) => out.rate_limited += 1,
                Reply::Rejected(_) => out.rejected += 1,
                Reply::NoReply => out.unanswered += 1,
            }
        }
        Ok(out)
    }

    /// Sends a query to `cmd/<command>`; its answer arrives on the returned channel.
    fn ask(&self, command: &str, payload: Vec<u8>) -> anyhow::Result<Replies> {
        let key = keys::command_key(&self.vehicle, command);
        self.session
            .get(key.clone())
            .payload(payload)
            .timeout(REPLY_TIMEOUT)
            .wait()
            .map_err(|e| anyhow::anyhow!("querying {key}: {e}"))
    }

    /// Subscribes to `skyloop/<vehicle>/<topic>` (or any key under the vehicle, e.g. `state/json`).
    pub fn subscribe(
        &self,
        topic: &str,
    ) -> anyhow::Result<zenoh::pubsub::Subscriber<FifoChannelHandler<Sample>>> {
        let key = keys::telemetry_key(&self.vehicle, topic);
        self.session
            .declare_subscriber(key.clone())
            .wait()
            .map_err(|e| anyhow::anyhow!("subscribing to {key}: {e}"))
    }

    pub fn session(&self) -> &zenoh::Session {
        &self.session
    }
}

type Replies = FifoChannelHandler<zenoh::query::Reply>;

/// The first answer to a query, or [`Reply::NoReply`] when none came within [`REPLY_TIMEOUT`].
fn answer(replies: &Replies) -> Reply {
    let Ok(reply) = replies.recv() else {
        return Reply::NoReply;
    };
    let text = match reply.result() {
        Ok(sample) => sample.payload().try_to_string().map(|s| s.into_owned()),
        Err(err) => {
            return Reply::Rejected(
                err.payload()
                    .try_to_string()
                    .map(|s| s.into_owned())
                    .unwrap_or_default(),
            );
        }
    }
    .unwrap_or_default();
    match text.strip_prefix("rejected: ") {
        None if text == ACCEPTED => Reply::Accepted,
        Some(why) => Reply::Rejected(why.to_string()),
        None => Reply::Rejected(format!("unexpected reply `{text}`")),
    }
}

/// What the answers to a [`Station::burst`] were.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Burst {
    pub accepted: usize,
    /// Refused by a check of the command itself.
    pub rejected: usize,
    /// Refused by the gateway's per-station rate limit or its cap on commands in flight.
    pub rate_limited: usize,
    /// No answer within [`REPLY_TIMEOUT`]: lost on the way, or dropped by access control.
    pub unanswered: usize,
}

impl Burst {
    pub fn answered(&self) -> usize {
        self.accepted + self.rejected + self.rate_limited
    }
}

/// Decodes a telemetry sample.
pub fn decode<T: serde::de::DeserializeOwned>(sample: &Sample) -> Result<T, wire::WireError> {
    wire::decode(&sample.payload().to_bytes())
}
