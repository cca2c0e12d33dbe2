//! The MCAP writer: every topic of a run, as JSON with a JSON schema per channel, so that
//! Foxglove and the `mcap` CLI read the log without plugins (docs/architecture.md, "Logs").
//!
//! Time stamps. An MCAP message's `log_time` is the sample's **simulated** time
//! (`header.t_sim_ns`): a lockstep run at 30× real time then plays back at its own pace, and
//! a log lines up with the run's figures. `publish_time` is the publisher's `CLOCK_MONOTONIC`
//! stamp (`header.t_pub_ns`), or `log_time` where the publisher left it 0; it is not Unix time.
//! `sequence` is the low 32 bits of `header.seq`.
//!
//! Crash safety. Messages go into chunks that are built in memory and handed to the OS whole
//! ([`CHUNK_BYTES`] or [`MAX_CHUNK_SPAN_NS`] of simulated time, whichever comes first), so a
//! logger killed mid-run (SIGKILL, no destructor) loses the open chunk only: at 1 kHz ×
//! 8 topics (≈2.5 kB of JSON per tick) that is at most ≈0.1 s of simulated time. The data is
//! not fsynced: a killed process loses nothing the kernel already holds, a power cut may.
//! [`read_log`](crate::read_log) recovers every complete chunk of such a file.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata};
use mcap::write::NoSeek;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value, json};
use skyloop_types::Header;
use skyloop_types::topics::service_name;

use crate::error::{LogError, Result};

/// Target size of a chunk, uncompressed bytes. At the nominal 1 kHz × 8 topics (≈2.5 kB of
/// JSON per tick) this is ≈0.1 s of simulated time, the most a crash can lose; large enough
/// that the per-chunk cost (one write of the chunk, its index records) is noise.
pub const CHUNK_BYTES: u64 = 256 * 1024;

/// A chunk is also closed once it spans this much simulated time, so that a slow stream
/// (a real-time run, a few topics) is bounded in time as well as in bytes.
pub const MAX_CHUNK_SPAN_NS: u64 = 100_000_000;

/// Bytes of an MCAP message record besides its data (opcode, length, channel, sequence, two
/// times): counted so that a chunk's size is what mcap will write.
const MESSAGE_RECORD_OVERHEAD: u64 = 1 + 8 + 2 + 4 + 8 + 8;

/// Names of the metadata records. "scenario" and "launch" hold the TOML text under `toml`.
pub mod records {
    pub const SCENARIO: &str = "scenario";
    pub const LAUNCH: &str = "launch";
    pub const BUILD: &str = "build";
    pub const RUN: &str = "run";
}

/// What is known about a run before its first sample; stored as the log's metadata records.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RunMetadata {
    /// Vehicle name: channels are `skyloop/<vehicle>/<topic>`.
    pub vehicle: String,
    /// Controller name (`ControllerKind::name`).
    pub controller: String,
    pub seed: u64,
    /// "lockstep" or "realtime".
    pub mode: String,
    /// The run's effective configuration as TOML (`Config::to_toml` after overrides, so that a
    /// replay sees what ran, not what the file said before `--set`).
    pub scenario_toml: String,
    /// The launch file's TOML text (empty for an in-process run).
    pub launch_toml: String,
    /// Which readings of docs/paper-notes.md the configuration flies (`Summary::reading`).
    pub reading: String,
    /// Anything else worth keeping (host, command line…); stored in the "run" record.
    pub extra: BTreeMap<String, String>,
}

impl RunMetadata {
    /// The metadata records of the log, by name.
    pub fn to_records(&self) -> BTreeMap<String, BTreeMap<String, String>> {
        let one = |k: &str, v: &str| BTreeMap::from([(k.to_string(), v.to_string())]);
        let mut run = self.extra.clone();
        for (k, v) in [
            ("vehicle", self.vehicle.clone()),
            ("controller", self.controller.clone()),
            ("seed", self.seed.to_string()),
            ("mode", self.mode.clone()),
            ("reading", self.reading.clone()),
        ] {
            run.insert(k.to_string(), v);
        }
        BTreeMap::from([
            (
                records::SCENARIO.to_string(),
                one("toml", &self.scenario_toml),
            ),
            (records::LAUNCH.to_string(), one("toml", &self.launch_toml)),
            (records::BUILD.to_string(), build_info()),
            (records::RUN.to_string(), run),
        ])
    }

    /// Rebuilds the metadata from a log's records (missing fields stay empty).
    pub fn from_records(r: &BTreeMap<String, BTreeMap<String, String>>) -> Self {
        let get = |rec: &str, key: &str| {
            r.get(rec)
                .and_then(|m| m.get(key))
                .cloned()
                .unwrap_or_default()
        };
        let mut extra = r.get(records::RUN).cloned().unwrap_or_default();
        for k in ["vehicle", "controller", "seed", "mode", "reading"] {
            extra.remove(k);
        }
        Self {
            vehicle: get(records::RUN, "vehicle"),
            controller: get(records::RUN, "controller"),
            seed: get(records::RUN, "seed").parse().unwrap_or(0),
            mode: get(records::RUN, "mode"),
            scenario_toml: get(records::SCENARIO, "toml"),
            launch_toml: get(records::LAUNCH, "toml"),
            reading: get(records::RUN, "reading"),
            extra,
        }
    }
}

/// The "build" record: crate version, and `git describe` when the build set
/// `SKYLOOP_GIT_DESCRIBE` in its environment (e.g. CI: `SKYLOOP_GIT_DESCRIBE=$(git describe
/// --always --dirty) cargo build`); no build script, so nothing reruns on every commit.
fn build_info() -> BTreeMap<String, String> {
    let version = env!("CARGO_PKG_VERSION");
    let git = option_env!("SKYLOOP_GIT_DESCRIBE").unwrap_or("");
    let described = if git.is_empty() {
        version.to_string()
    } else {
        format!("{version} ({git})")
    };
    BTreeMap::from([
        ("version".to_string(), version.to_string()),
        ("git".to_string(), git.to_string()),
        ("describe".to_string(), described),
        (
            "profile".to_string(),
            if cfg!(debug_assertions) {
                "debug"
            } else {
                "release"
            }
            .to_string(),
        ),
        ("mcap".to_string(), mcap::LIBRARY_IDENTIFIER.to_string()),
    ])
}

/// Chunking. The defaults are what the logger uses.
///
/// Chunks are not compressed: in lockstep the plant waits for the logger (`logger_progress`),
/// so the logger's cost per message paces the graph, and lz4 cost ≈75 % more per message
/// (benches/mcap.rs) for a file ≈2× smaller. `mcap compress` shrinks a log after the run.
#[derive(Debug, Clone, Copy)]
pub struct WriterOptions {
    /// See [`CHUNK_BYTES`].
    pub chunk_bytes: u64,
    /// See [`MAX_CHUNK_SPAN_NS`].
    pub max_chunk_span_ns: u64,
}

impl Default for WriterOptions {
    fn default() -> Self {
        Self {
            chunk_bytes: CHUNK_BYTES,
            max_chunk_span_ns: MAX_CHUNK_SPAN_NS,
        }
    }
}

/// Writes one run's samples to an MCAP file. Not thread-safe by design: one logger, one file.
pub struct McapWriter {
    path: PathBuf,
    vehicle: String,
    opts: WriterOptions,
    inner: mcap::Writer<NoSeek<BufWriter<File>>>,
    /// Channel id by the topic string the caller passes (no allocation on the hot path).
    channels: HashMap<String, u16>,
    /// Reused for every message's JSON.
    buf: Vec<u8>,
    /// Uncompressed bytes and first simulated time of the open chunk.
    open_bytes: u64,
    open_since_ns: Option<u64>,
    messages: u64,
}

impl McapWriter {
    /// Creates (truncates) `path` and writes the metadata records, which reach the file
    /// before this returns: even a log killed before its first chunk says what ran.
    pub fn create(path: impl AsRef<Path>, meta: &RunMetadata) -> Result<Self> {
        Self::create_with(path, meta, WriterOptions::default())
    }

    pub fn create_with(
        path: impl AsRef<Path>,
        meta: &RunMetadata,
        opts: WriterOptions,
    ) -> Result<Self> {
        let path = path.as_ref().to_path_buf();
        let file = File::create(&path).map_err(LogError::io("creating", &path))?;
        // The chunk is assembled in memory by mcap (disable_seeking) and written in one go, so
        // the file never holds a half-written chunk header; chunk_size(None) because we decide
        // where chunks end (`write`), each ending with a flush to the OS.
        let options = mcap::WriteOptions::new()
            .compression(None)
            .chunk_size(None)
            .disable_seeking(true)
            .library(format!(
                "skyloop-logger/{} {}",
                env!("CARGO_PKG_VERSION"),
                mcap::LIBRARY_IDENTIFIER
            ));
        let sink = NoSeek::new(BufWriter::with_capacity(1 << 20, file));
        let mut inner = options.create(sink).map_err(LogError::mcap(&path))?;
        for (name, map) in meta.to_records() {
            inner
                .write_metadata(&Metadata {
                    name,
                    metadata: map,
                })
                .map_err(LogError::mcap(&path))?;
        }
        inner.flush().map_err(LogError::mcap(&path))?;
        Ok(Self {
            path,
            vehicle: meta.vehicle.clone(),
            opts,
            inner,
            channels: HashMap::new(),
            buf: Vec::with_capacity(1024),
            open_bytes: 0,
            open_since_ns: None,
            messages: 0,
        })
    }

    /// Logs `sample` on `topic`: a short topic name (`topics::STATE`) becomes the channel
    /// `skyloop/<vehicle>/state`; a name starting with `skyloop/` is taken as it is. The
    /// channel and its schema are made on the topic's first sample, from `T::default()`.
    pub fn write<T: Serialize + Default>(
        &mut self,
        topic: &str,
        header: &Header,
        sample: &T,
    ) -> Result<()> {
        self.write_at(topic, header.t_sim_ns, header, sample)
    }

    /// [`write`](Self::write) with an explicit `log_time`, for samples that carry no simulated
    /// time: heartbeats leave `t_sim_ns` 0, and would all sit at the start of the timeline
    /// (and widen every chunk's time range) unless the shell stamps them with the last tick's.
    pub fn write_at<T: Serialize + Default>(
        &mut self,
        topic: &str,
        log_time_ns: u64,
        header: &Header,
        sample: &T,
    ) -> Result<()> {
        let channel_id = match self.channels.get(topic) {
            Some(&id) => id,
            None => self.add_channel::<T>(topic)?,
        };
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, sample).map_err(|source| LogError::Encode {
            topic: topic.to_string(),
            source,
        })?;

        // Close the open chunk before this message would overfill it or stretch it too long.
        // A sample without simulated time (log time 0: unstamped heartbeats) does not count
        // for the span, or every heartbeat would cut a chunk short.
        let t = log_time_ns;
        let size = self.buf.len() as u64 + MESSAGE_RECORD_OVERHEAD;
        let too_long = t != 0
            && self
                .open_since_ns
                .is_some_and(|since| t.saturating_sub(since) >= self.opts.max_chunk_span_ns);
        if self.open_bytes > 0 && (self.open_bytes + size > self.opts.chunk_bytes || too_long) {
            self.flush()?;
        }
        if t != 0 {
            self.open_since_ns.get_or_insert(t);
        }
        self.open_bytes += size;

        let mh = MessageHeader {
            channel_id,
            sequence: header.seq as u32,
            log_time: t,
            publish_time: if header.t_pub_ns == 0 {
                t
            } else {
                header.t_pub_ns
            },
        };
        self.inner
            .write_to_known_channel(&mh, &self.buf)
            .map_err(LogError::mcap(&self.path))?;
        self.messages += 1;
        Ok(())
    }

    /// Closes the open chunk and hands it to the OS. `write` does this by itself; a shell may
    /// also call it when its inputs go quiet, so that an idle logger holds nothing back.
    pub fn flush(&mut self) -> Result<()> {
        self.inner.flush().map_err(LogError::mcap(&self.path))?;
        self.open_bytes = 0;
        self.open_since_ns = None;
        Ok(())
    }

    /// Messages written so far.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    /// Writes the last chunk, the summary section (indexes, statistics) and the footer.
    pub fn finish(mut self) -> Result<()> {
        self.inner.finish().map_err(LogError::mcap(&self.path))?;
        Ok(())
    }

    fn add_channel<T: Serialize + Default>(&mut self, topic: &str) -> Result<u16> {
        let name = if topic.starts_with("skyloop/") {
            topic.to_string()
        } else {
            service_name(&self.vehicle, topic)
        };
        let type_name = schema_name::<T>();
        let schema = json_schema::<T>(&type_name);
        let data = serde_json::to_vec_pretty(&schema).expect("a JSON value serializes");
        let err = LogError::mcap(&self.path);
        let schema_id = self
            .inner
            .add_schema(&type_name, "jsonschema", &data)
            .map_err(err)?;
        let err = LogError::mcap(&self.path);
        let id = self
            .inner
            .add_channel(schema_id, &name, "json", &BTreeMap::new())
            .map_err(err)?;
        self.open_bytes += data.len() as u64 + name.len() as u64;
        self.channels.insert(topic.to_string(), id);
        Ok(id)
    }
}

/// `skyloop.VehicleState` for `skyloop_types::samples::VehicleState`.
fn schema_name<T>() -> String {
    let full = std::any::type_name::<T>();
    let base = full.split('<').next().unwrap_or(full);
    format!("skyloop.{}", base.rsplit("::").next().unwrap_or(base))
}

/// The JSON schema of `T`'s serde form, read off the JSON of `T::default()`: objects give
/// their properties, fixed arrays their length, numbers tell integers (u64/u32 fields) from
/// floats (serde_json keeps `0.0` a float). Non-finite floats are logged as `null` (JSON has
/// no NaN); the schema still says `number`, which is what a plot wants.
pub fn json_schema<T: Serialize + Default>(title: &str) -> Value {
    let value = serde_json::to_value(T::default()).expect("samples serialize to JSON");
    let mut schema = schema_of(&value);
    if let Value::Object(m) = &mut schema {
        m.insert(
            "$schema".into(),
            json!("http://json-schema.org/draft-07/schema#"),
        );
        m.insert("title".into(), json!(title));
    }
    schema
}

fn schema_of(v: &Value) -> Value {
    match v {
        Value::Object(fields) => {
            let properties: Map<String, Value> = fields
                .iter()
                .map(|(k, v)| (k.clone(), schema_of(v)))
                .collect();
            let required: Vec<&String> = fields.keys().collect();
            json!({ "type": "object", "properties": properties, "required": required })
        }
        Value::Array(items) => json!({
            "type": "array",
            "items": items.first().map(schema_of).unwrap_or_else(|| json!({})),
            "minItems": items.len(),
            "maxItems": items.len(),
        }),
        Value::Number(n) if n.is_f64() => json!({ "type": "number" }),
        Value::Number(n) if n.is_u64() => json!({ "type": "integer", "minimum": 0 }),
        Value::Number(_) => json!({ "type": "integer" }),
        Value::Bool(_) => json!({ "type": "boolean" }),
        Value::String(_) => json!({ "type": "string" }),
        Value::Null => json!({}),
    }
}
