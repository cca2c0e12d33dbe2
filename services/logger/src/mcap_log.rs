//! The MCAP writer: every topic of a run in CDR with its `ros2msg` definition ([`crate::ros2msg`]),
//! and the 3D channels of [`crate::scene`] in Foxglove's protobuf schemas, so that Foxglove,
//! Lichtblick and the `mcap` tools read the log without plugins (docs/foxglove.md). Logs before
//! this encoding hold JSON with JSON schemas; [`read_log`](crate::read_log) reads both.
//!
//! Time stamps. An MCAP message's `log_time` is the sample's **simulated** time
//! (`header.t_sim_ns`): a lockstep run at 30× real time then plays back at its own pace, and
//! a log lines up with the run's figures. `publish_time` is the publisher's `CLOCK_MONOTONIC`
//! stamp (`header.t_pub_ns`), or `log_time` where the publisher left it 0; it is not Unix time.
//! `sequence` is the low 32 bits of `header.seq`.
//!
//! Crash safety. Messages go into chunks that are built (and compressed) in memory and handed to
//! the OS whole ([`WriterOptions`]: 256 KiB or 0.1 s of simulated time, whichever comes
//! first), so a logger killed mid-run (SIGKILL, no destructor) loses the open chunk only: at
//! most ≈0.1 s of simulated time. The data is
//! not fsynced: a killed process loses nothing the kernel already holds, a power cut may.
//! [`read_log`](crate::read_log) recovers every complete chunk of such a file.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata};
use mcap::write::NoSeek;
use serde::{Deserialize, Serialize};
use skyloop_types::topics::service_name;
use skyloop_types::{Header, LogParams};

use crate::error::{LogError, Result};

/// Bytes of an MCAP message record besides its data (opcode, length, channel, sequence, two
/// times): counted so that a chunk's size is what mcap will write.
const MESSAGE_RECORD_OVERHEAD: u64 = 1 + 8 + 2 + 4 + 8 + 8;

/// Names of the metadata records. "scenario" and "launch" hold the TOML text under `toml`.
pub mod records {
    pub const SCENARIO: &str = "scenario";
    pub const LAUNCH: &str = "launch";
    pub const BUILD: &str = "build";
    pub const RUN: &str = "run";
    /// Written as the log is finished: what the recording lost ([`crate::lost::LogLost`]), as
    /// JSON under `json`; `{}` when nothing was.
    pub const LOG_LOST: &str = "log_lost";
}

/// What is known about a run before its first sample; stored as the log's metadata records.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RunMetadata {
    /// Vehicle name: channels are `skyloop/<vehicle>/<topic>`.
    pub vehicle: String,
    /// The controller's name, as the launch chose it.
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

/// Chunking and compression: [`LogParams`] in the writer's units. The defaults are the
/// logger's.
///
/// By default zstd compresses each chunk on the logger's own thread as it closes: in lockstep the
/// plant waits for the logger (`logger_progress`), and on 2 cores zstd's worker thread (`threads`
/// = 1) cost the graph more than it saved (docs/foxglove.md, "Log size").
#[derive(Debug, Clone, Copy)]
pub struct WriterOptions {
    /// A chunk is closed before it would exceed this many uncompressed bytes...
    pub chunk_bytes: u64,
    /// ... or once it spans this much simulated time: the most a crash loses.
    pub max_chunk_span_ns: u64,
    /// `None` writes plain chunks.
    pub compression: Option<mcap::Compression>,
    pub level: u32,
    /// zstd's worker threads; 0 compresses on the logger's own thread.
    pub threads: u32,
}

impl From<&LogParams> for WriterOptions {
    fn from(p: &LogParams) -> Self {
        Self {
            chunk_bytes: p.chunk_kib * 1024,
            max_chunk_span_ns: (p.chunk_span_s * 1e9).round() as u64,
            compression: (p.zstd_level > 0).then_some(mcap::Compression::Zstd),
            level: p.zstd_level,
            threads: p.zstd_threads,
        }
    }
}

impl Default for WriterOptions {
    fn default() -> Self {
        Self::from(&LogParams::default())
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
    /// Chunks handed to the OS: a message written while this stays the same is in the open
    /// chunk, which a failed write loses with it.
    chunks: u64,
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
            .compression(opts.compression)
            .compression_level(opts.level)
            .compression_threads(opts.threads)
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
            chunks: 0,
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
            None => {
                let (type_name, text) =
                    crate::ros2msg::definition::<T>().map_err(|e| LogError::Encode {
                        topic: topic.to_string(),
                        reason: e.to_string(),
                    })?;
                let name = crate::ros2msg::schema_name(type_name);
                self.add_channel(topic, &name, "ros2msg", text.as_bytes(), "cdr")?
            }
        };
        let seq = header.seq as u32;
        self.encode_record(
            topic,
            channel_id,
            seq,
            log_time_ns,
            header.t_pub_ns,
            |buf| crate::ros2msg::encode(buf, sample).map_err(|e| e.to_string()),
        )
    }

    /// Logs one of Foxglove's well-known messages ([`crate::scene`]) on `topic` as is (a
    /// topic starting with `/`, as Foxglove's are), in the SDK's encoding and schema (protobuf).
    pub fn write_encoded<T: foxglove::Encode>(
        &mut self,
        topic: &str,
        log_time_ns: u64,
        sequence: u32,
        msg: &T,
    ) -> Result<()> {
        let channel_id = match self.channels.get(topic) {
            Some(&id) => id,
            None => {
                let schema = T::get_schema().ok_or_else(|| LogError::Encode {
                    topic: topic.to_string(),
                    reason: "the message type has no schema".into(),
                })?;
                let encoding = T::get_message_encoding();
                self.add_channel(
                    topic,
                    &schema.name,
                    &schema.encoding,
                    &schema.data,
                    &encoding,
                )?
            }
        };
        self.encode_record(topic, channel_id, sequence, log_time_ns, 0, |buf| {
            msg.encode(buf).map_err(|e| e.to_string())
        })
    }

    /// Encodes a message into the reused buffer with `encode`, then writes its record.
    fn encode_record(
        &mut self,
        topic: &str,
        channel_id: u16,
        sequence: u32,
        log_time_ns: u64,
        publish_ns: u64,
        encode: impl FnOnce(&mut Vec<u8>) -> std::result::Result<(), String>,
    ) -> Result<()> {
        let mut buf = std::mem::take(&mut self.buf);
        buf.clear();
        let written = encode(&mut buf)
            .map_err(|reason| LogError::Encode {
                topic: topic.to_string(),
                reason,
            })
            .and_then(|()| self.write_record(channel_id, sequence, log_time_ns, publish_ns, &buf));
        self.buf = buf;
        written
    }

    /// Writes one message record into the open chunk, closing that first when this message
    /// would overfill it or stretch it too long. A sample without simulated time (log time 0:
    /// unstamped heartbeats) does not count for the span, or every heartbeat would cut a chunk
    /// short.
    fn write_record(
        &mut self,
        channel_id: u16,
        sequence: u32,
        log_time_ns: u64,
        publish_ns: u64,
        data: &[u8],
    ) -> Result<()> {
        let t = log_time_ns;
        let size = data.len() as u64 + MESSAGE_RECORD_OVERHEAD;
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
            sequence,
            log_time: t,
            publish_time: if publish_ns == 0 { t } else { publish_ns },
        };
        self.inner
            .write_to_known_channel(&mh, data)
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
        self.chunks += 1;
        Ok(())
    }

    /// Messages written so far.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    /// Chunks handed to the OS so far.
    pub fn chunks(&self) -> u64 {
        self.chunks
    }

    /// Writes a metadata record (name → key → value) after the messages so far.
    pub fn write_metadata(&mut self, name: &str, map: BTreeMap<String, String>) -> Result<()> {
        self.inner
            .write_metadata(&Metadata {
                name: name.to_string(),
                metadata: map,
            })
            .map_err(LogError::mcap(&self.path))
    }

    /// Writes the last chunk, the summary section (indexes, statistics) and the footer.
    pub fn finish(mut self) -> Result<()> {
        self.inner.finish().map_err(LogError::mcap(&self.path))?;
        Ok(())
    }

    /// A new channel for `topic`: a short skyloop name (`topics::STATE`) becomes
    /// `skyloop/<vehicle>/state`; a name starting with `skyloop/` or `/` is taken as it is.
    fn add_channel(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema_encoding: &str,
        schema: &[u8],
        message_encoding: &str,
    ) -> Result<u16> {
        let name = if topic.starts_with("skyloop/") || topic.starts_with('/') {
            topic.to_string()
        } else {
            service_name(&self.vehicle, topic)
        };
        let err = LogError::mcap(&self.path);
        let schema_id = self
            .inner
            .add_schema(schema_name, schema_encoding, schema)
            .map_err(err)?;
        let err = LogError::mcap(&self.path);
        let id = self
            .inner
            .add_channel(schema_id, &name, message_encoding, &BTreeMap::new())
            .map_err(err)?;
        self.open_bytes += schema.len() as u64 + name.len() as u64;
        self.channels.insert(topic.to_string(), id);
        Ok(id)
    }
}
