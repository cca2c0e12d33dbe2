//! The gateway's front door. Every command query is admitted or refused on the Zenoh thread
//! that receives it, before it can queue for the gateway's loop: a station over its token
//! bucket, or any station while `commands.max_in_flight` commands wait, is answered
//! `rejected: rate limit …` at once. So a flood costs the gateway a decode and a reply per
//! query, never a longer queue, and the loop that forwards telemetry does no more work per tick
//! than `max_in_flight` commands.

use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::sync::{Arc, Mutex};

use skyloop_runtime::monotonic_ns;
use skyloop_types::CommandLimits;
use zenoh::Wait;
use zenoh::query::{Query, Queryable};

use crate::keys;
use skyloop_bridge::command::{COMMANDS, Command, Rejection};
use skyloop_bridge::rate::TokenBucket;

/// Beyond this many stations remembered, those whose buckets have refilled are forgotten (a
/// full bucket is a new one), so that made-up station names cannot grow the map without end.
const MAX_BUCKETS: usize = 1024;

/// A command admitted to the gateway's loop, decoded (or why it does not decode).
pub struct Pending {
    pub name: &'static str,
    pub query: Query,
    pub command: Result<Command, Rejection>,
}

/// The per-station token buckets.
#[derive(Debug)]
pub struct Buckets {
    rate_hz: f64,
    burst: u32,
    stations: HashMap<String, TokenBucket>,
}

impl Buckets {
    pub fn new(limits: &CommandLimits) -> Self {
        Self {
            rate_hz: limits.rate_limit_hz,
            burst: limits.rate_limit_burst,
            stations: HashMap::new(),
        }
    }

    /// Takes a token of `station`'s bucket at `now_s`.
    pub fn admit(&mut self, station: &str, now_s: f64) -> Result<(), Rejection> {
        if self.stations.len() >= MAX_BUCKETS && !self.stations.contains_key(station) {
            self.stations.retain(|_, b| !b.is_full(now_s));
        }
        let (rate_hz, burst) = (self.rate_hz, self.burst);
        self.stations
            .entry(station.to_string())
            .or_insert_with(|| TokenBucket::new(rate_hz, burst))
            .take(now_s)
            .map_err(|retry_s| Rejection::RateLimit {
                station: station.to_string(),
                rate_hz,
                burst,
                retry_ms: retry_s * 1e3,
            })
    }
}

/// The command queryables and the queue of what they admitted.
pub struct Door {
    _queryables: Vec<Queryable<()>>,
    admitted: Receiver<Pending>,
    max_in_flight: usize,
    /// Commands refused here (rate limit or in flight) since the start.
    pub refused: Arc<AtomicU64>,
}

impl Door {
    /// Declares `skyloop/<vehicle>/cmd/<name>` for every command.
    pub fn open(
        session: &zenoh::Session,
        vehicle: &str,
        limits: &CommandLimits,
    ) -> anyhow::Result<Self> {
        let (tx, admitted) = sync_channel(limits.max_in_flight as usize);
        let buckets = Arc::new(Mutex::new(Buckets::new(limits)));
        let refused = Arc::new(AtomicU64::new(0));
        let mut queryables = Vec::new();
        for name in COMMANDS {
            let key = keys::command_key(vehicle, name);
            let admit = Admit {
                name,
                tx: tx.clone(),
                buckets: buckets.clone(),
                refused: refused.clone(),
                max_in_flight: limits.max_in_flight,
            };
            let q = session
                .declare_queryable(key.clone())
                .callback(move |query| admit.query(query))
                .wait()
                .map_err(|e| anyhow::anyhow!("declaring the queryable {key}: {e}"))?;
            queryables.push(q);
        }
        Ok(Self {
            _queryables: queryables,
            admitted,
            max_in_flight: limits.max_in_flight as usize,
            refused,
        })
    }

    /// The commands admitted so far, at most `max_in_flight`: what arrives meanwhile waits for
    /// the next call, so that one call's work is bounded however fast stations send.
    pub fn take(&self) -> Vec<Pending> {
        self.admitted.try_iter().take(self.max_in_flight).collect()
    }
}

/// One queryable's callback.
struct Admit {
    name: &'static str,
    tx: SyncSender<Pending>,
    buckets: Arc<Mutex<Buckets>>,
    refused: Arc<AtomicU64>,
    max_in_flight: u32,
}

impl Admit {
    fn query(&self, query: Query) {
        let command = query
            .payload()
            .ok_or(Rejection::NoPayload)
            .and_then(|p| Command::decode(self.name, &p.to_bytes()));
        // Undecodable queries share the bucket of the nameless station.
        let station = command.as_ref().map_or("", |c| c.station());
        let now_s = monotonic_ns() as f64 * 1e-9;
        let admitted = self
            .buckets
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .admit(station, now_s);
        if let Err(why) = admitted {
            return self.refuse(&query, why);
        }
        match self.tx.try_send(Pending {
            name: self.name,
            query,
            command,
        }) {
            Err(TrySendError::Full(p)) => {
                self.refuse(&p.query, Rejection::InFlight(self.max_in_flight))
            }
            // Disconnected: the gateway is closing, and the dropped query tells the station it
            // got no answer.
            Ok(()) | Err(TrySendError::Disconnected(_)) => {}
        }
    }

    fn refuse(&self, query: &Query, why: Rejection) {
        self.refused.fetch_add(1, Ordering::Relaxed);
        tracing::debug!(command = self.name, "rejected: {why}");
        super::answer(query, self.name, &Err(why));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gateway::RATE_LIMIT;

    #[test]
    fn each_station_has_its_own_bucket() {
        let limits = CommandLimits {
            rate_limit_hz: 10.0,
            rate_limit_burst: 3,
            ..Default::default()
        };
        let mut b = Buckets::new(&limits);
        for _ in 0..3 {
            assert!(b.admit("flood", 0.0).is_ok());
        }
        let why = b.admit("flood", 0.0).unwrap_err().to_string();
        assert!(why.starts_with(RATE_LIMIT), "{why}");
        assert!(why.contains("`flood`") && why.contains("100 ms"), "{why}");
        assert!(
            b.admit("quiet", 0.0).is_ok(),
            "a flood never limits another station"
        );
        assert!(b.admit("flood", 0.1).is_ok(), "one token back after 1/rate");
        assert!(
            Rejection::InFlight(64).to_string().starts_with(RATE_LIMIT),
            "both refusals read as a rate limit"
        );
    }

    #[test]
    fn made_up_names_cannot_grow_the_map_without_end() {
        let mut b = Buckets::new(&CommandLimits::default());
        for i in 0..10 * MAX_BUCKETS {
            // One command each, spread out so that the older buckets have refilled.
            b.admit(&format!("s{i}"), i as f64).unwrap();
        }
        assert!(b.stations.len() <= MAX_BUCKETS, "{}", b.stations.len());
    }
}
