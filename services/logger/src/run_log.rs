//! Reading a log back: metadata and typed samples per topic, from a finished file or from one
//! whose logger was killed mid-run.
//!
//! A killed logger leaves a file without summary or footer, whose last chunk may be cut
//! anywhere. The file is read front to back; a chunk counts only once its record is complete
//! and its CRC matches, so every message returned was written whole, and reading stops
//! quietly at the first record that runs past the end of the file (the torn tail).

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::Path;

use mcap::records::{Record, op};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use serde::de::{self, DeserializeOwned, DeserializeSeed, IntoDeserializer, Visitor};
use serde_json::Value;
use skyloop_types::topics;
use skyloop_types::{
    ActuatorCommand, AttitudeSetpoint, Config, ControllerStatus, GuidanceCommand, Heartbeat,
    LinkStatus, Measurement, Reference, VehicleState, Wind,
};

use crate::error::{LogError, Result};
use crate::lost::LogLost;
use crate::mcap_log::{RunMetadata, records};

/// A run as its log tells it. Samples keep the order of the file (per topic, publication order).
#[derive(Debug, Clone, Default)]
pub struct RunLog {
    /// The metadata records, decoded.
    pub meta: RunMetadata,
    /// The metadata records as stored: name → key → value.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    pub states: Vec<VehicleState>,
    pub references: Vec<Reference>,
    pub actuators: Vec<ActuatorCommand>,
    pub setpoints: Vec<AttitudeSetpoint>,
    pub winds: Vec<Wind>,
    /// `controller_status`: the position controller's half (Δ̂_T, s, e_1T).
    pub position_status: Vec<ControllerStatus>,
    /// `attitude_status`: the attitude controller's half (Δ̂_R, q̃_v).
    pub attitude_status: Vec<ControllerStatus>,
    pub heartbeats: Vec<Heartbeat>,
    /// `command`: the ground-station commands the gateway accepted (the audit trail).
    pub commands: Vec<GuidanceCommand>,
    /// `link_status`: the HIL bridge's view of the vehicle link, once a second and at each change.
    pub link_status: Vec<LinkStatus>,
    /// `measurement`: what the sensor stage gave the controllers (`[sensors]` on).
    pub measurements: Vec<Measurement>,
    /// Messages on topics this reader has no type for, counted by channel topic.
    pub other_topics: BTreeMap<String, u64>,
    pub recovery: Recovery,
}

/// How much of the file made it into the [`RunLog`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Recovery {
    /// The file ends with its footer (the writer finished) and every chunk was good: nothing
    /// is missing.
    pub complete: bool,
    /// Chunks decoded.
    pub chunks: u64,
    /// Messages decoded into samples (or counted in `other_topics`).
    pub messages: u64,
    /// Complete chunks skipped because their CRC or content was bad (corruption, not a crash).
    pub bad_chunks: u64,
    /// Messages skipped: JSON that is not the topic's sample, or an unknown channel.
    pub undecodable: u64,
    /// Bytes up to the end of the last record read, and the file's size: the difference is
    /// the torn tail a crash left (plus the end magic of a complete file).
    pub bytes_read: u64,
    pub file_bytes: u64,
    /// The first thing that went wrong, if anything: where the torn tail starts, a skipped
    /// chunk, or a file that ends without a footer.
    pub problem: Option<String>,
}

impl Recovery {
    /// Bytes at the end of the file that were not recovered.
    pub fn truncated_bytes(&self) -> u64 {
        if self.complete {
            0
        } else {
            self.file_bytes - self.bytes_read
        }
    }
}

impl RunLog {
    /// The run's configuration, when the "scenario" record holds one that still parses.
    pub fn config(&self) -> Option<Config> {
        (!self.meta.scenario_toml.is_empty())
            .then(|| Config::from_toml(&self.meta.scenario_toml, "log metadata").ok())
            .flatten()
    }

    /// What its recording lost, as the logger wrote it down when it finished
    /// ([`records::LOG_LOST`]); nothing when the log has no such record (the logger was killed, or
    /// the log predates the record).
    pub fn lost(&self) -> LogLost {
        (self.metadata.get(records::LOG_LOST))
            .and_then(|m| m.get("json"))
            .and_then(|j| serde_json::from_str(j).ok())
            .unwrap_or_default()
    }
}

/// Which vector a channel's messages go to, from the last segment of its topic.
#[derive(Debug, Clone)]
enum Kind {
    State,
    Reference,
    Actuator,
    Setpoint,
    Wind,
    PositionStatus,
    AttitudeStatus,
    Heartbeat,
    Command,
    LinkStatus,
    Measurement,
    Other(String),
}

/// How a channel's samples are encoded: CDR (the logs of today), JSON (older logs).
#[derive(Debug, Clone, Copy)]
enum Encoding {
    Cdr,
    Json,
}

impl Kind {
    /// The channel's kind and encoding; a channel in another encoding (the 3D channels'
    /// protobuf) is only counted.
    fn of(topic: &str, message_encoding: &str) -> (Self, Encoding) {
        let encoding = match message_encoding {
            "cdr" => Encoding::Cdr,
            "json" => Encoding::Json,
            _ => return (Self::Other(topic.to_string()), Encoding::Json),
        };
        let name = topic.rsplit('/').next().unwrap_or(topic);
        let kinds = [
            (topics::STATE.name(), Self::State),
            (topics::REFERENCE.name(), Self::Reference),
            (topics::ACTUATOR.name(), Self::Actuator),
            (topics::ATTITUDE_SETPOINT.name(), Self::Setpoint),
            (topics::WIND.name(), Self::Wind),
            (topics::CONTROLLER_STATUS.name(), Self::PositionStatus),
            (topics::ATTITUDE_STATUS.name(), Self::AttitudeStatus),
            (topics::HEARTBEAT.name(), Self::Heartbeat),
            (topics::COMMAND.name(), Self::Command),
            (topics::LINK_STATUS.name(), Self::LinkStatus),
            (topics::MEASUREMENT.name(), Self::Measurement),
        ];
        let kind = kinds
            .into_iter()
            .find(|(n, _)| *n == name)
            .map_or_else(|| Self::Other(topic.to_string()), |(_, k)| k);
        (kind, encoding)
    }
}

/// Lengths of the sample vectors, to drop what a bad chunk added.
type Mark = [usize; 11];

impl RunLog {
    fn mark(&self) -> Mark {
        [
            self.states.len(),
            self.references.len(),
            self.actuators.len(),
            self.setpoints.len(),
            self.winds.len(),
            self.position_status.len(),
            self.attitude_status.len(),
            self.heartbeats.len(),
            self.commands.len(),
            self.link_status.len(),
            self.measurements.len(),
        ]
    }

    fn rewind(&mut self, m: Mark) {
        self.states.truncate(m[0]);
        self.references.truncate(m[1]);
        self.actuators.truncate(m[2]);
        self.setpoints.truncate(m[3]);
        self.winds.truncate(m[4]);
        self.position_status.truncate(m[5]);
        self.attitude_status.truncate(m[6]);
        self.heartbeats.truncate(m[7]);
        self.commands.truncate(m[8]);
        self.link_status.truncate(m[9]);
        self.measurements.truncate(m[10]);
    }
}

struct Decoder {
    log: RunLog,
    channels: HashMap<u16, (Kind, Encoding)>,
}

impl Decoder {
    /// One record, at the top level or from inside a chunk.
    fn record(&mut self, rec: Record<'_>) {
        match rec {
            Record::Channel(c) => {
                self.channels
                    .entry(c.id)
                    .or_insert_with(|| Kind::of(&c.topic, &c.message_encoding));
            }
            Record::Metadata(m) => {
                self.log.metadata.insert(m.name, m.metadata);
            }
            Record::Message { header, data } => self.message(header.channel_id, &data),
            _ => {}
        }
    }

    fn message(&mut self, channel: u16, data: &[u8]) {
        let log = &mut self.log;
        let Some((kind, e)) = self.channels.get(&channel) else {
            log.recovery.undecodable += 1;
            return;
        };
        let e = *e;
        let ok = match kind {
            Kind::State => push(&mut log.states, e, data),
            Kind::Reference => push(&mut log.references, e, data),
            Kind::Actuator => push(&mut log.actuators, e, data),
            Kind::Setpoint => push(&mut log.setpoints, e, data),
            Kind::Wind => push(&mut log.winds, e, data),
            Kind::PositionStatus => push(&mut log.position_status, e, data),
            Kind::AttitudeStatus => push(&mut log.attitude_status, e, data),
            Kind::Heartbeat => push(&mut log.heartbeats, e, data),
            Kind::Command => push(&mut log.commands, e, data),
            Kind::LinkStatus => push(&mut log.link_status, e, data),
            Kind::Measurement => push(&mut log.measurements, e, data),
            Kind::Other(topic) => {
                *log.other_topics.entry(topic.clone()).or_default() += 1;
                true
            }
        };
        if ok {
            log.recovery.messages += 1;
        } else {
            log.recovery.undecodable += 1;
        }
    }

    /// A complete chunk record: all of its messages or none of them.
    fn chunk(
        &mut self,
        header: mcap::records::ChunkHeader,
        data: &[u8],
    ) -> std::result::Result<(), mcap::McapError> {
        let mark = self.log.mark();
        let counts = (
            self.log.recovery.messages,
            self.log.recovery.undecodable,
            self.log.other_topics.clone(),
        );
        let result = mcap::read::ChunkReader::new(header, data).and_then(|records| {
            for rec in records {
                self.record(rec?);
            }
            Ok(())
        });
        if result.is_err() {
            self.log.rewind(mark);
            (
                self.log.recovery.messages,
                self.log.recovery.undecodable,
                self.log.other_topics,
            ) = counts;
        }
        result
    }
}

fn push<T: DeserializeOwned>(v: &mut Vec<T>, encoding: Encoding, data: &[u8]) -> bool {
    let sample = match encoding {
        Encoding::Cdr => crate::ros2msg::decode(data).ok(),
        Encoding::Json => decode(data),
    };
    sample.map(|s| v.push(s)).is_some()
}

/// Decodes a sample's JSON (the logs before CDR). The fast path is serde_json straight into `T`;
/// a sample with a non-finite float was logged with `null` there (JSON has no NaN), which the typed path
/// refuses, so it is decoded again with `null` read as NaN: a diverged run stays readable.
pub fn decode<T: DeserializeOwned>(data: &[u8]) -> Option<T> {
    if let Ok(s) = serde_json::from_slice(data) {
        return Some(s);
    }
    let value: Value = serde_json::from_slice(data).ok()?;
    T::deserialize(NullAsNan(&value)).ok()
}

/// Reads the log at `path`, recovering what a crash left. Fails only when there is nothing to
/// recover: the file cannot be read, is not MCAP, or ends inside its header.
pub fn read_log(path: impl AsRef<Path>) -> Result<RunLog> {
    let path = path.as_ref();
    let file = File::open(path).map_err(LogError::io("opening", path))?;
    let file_bytes = file
        .metadata()
        .map_err(LogError::io("reading the size of", path))?
        .len();
    let mut input = BufReader::with_capacity(1 << 20, file);
    // Chunks come whole (emit_chunks) so that a chunk is all or nothing; no end magic is
    // required (a crashed log has none); and no record may claim more bytes than the file has,
    // so a torn length field is an error here rather than a huge allocation.
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_end_magic(true)
            .with_emit_chunks(true)
            .with_record_length_limit(usize::try_from(file_bytes).unwrap_or(usize::MAX)),
    );
    let mut dec = Decoder {
        log: RunLog::default(),
        channels: HashMap::new(),
    };
    let mut offset = mcap::MAGIC.len() as u64; // end of the last record read
    let mut saw_header = false;
    let mut saw_footer = false;
    let mut problem: Option<String> = None;

    while let Some(event) = reader.next_event() {
        match event {
            Ok(LinearReadEvent::ReadRequest(n)) => {
                let got = read_some(&mut input, reader.insert(n))
                    .map_err(LogError::io("reading", path))?;
                reader.notify_read(got);
            }
            Ok(LinearReadEvent::Record { opcode, data }) => {
                let at = offset;
                offset += 9 + data.len() as u64; // opcode, length, body
                match opcode {
                    op::HEADER => saw_header = true,
                    op::FOOTER => saw_footer = true,
                    _ => {}
                }
                match mcap::parse_record(opcode, data) {
                    Ok(Record::Chunk { header, data }) => match dec.chunk(header, &data) {
                        Ok(()) => dec.log.recovery.chunks += 1,
                        Err(e) => {
                            dec.log.recovery.bad_chunks += 1;
                            problem.get_or_insert(format!("chunk at byte {at} skipped: {e}"));
                        }
                    },
                    Ok(rec) => dec.record(rec),
                    Err(e) => {
                        problem.get_or_insert(format!(
                            "bad record (opcode {opcode:#04x}) at byte {at}: {e}"
                        ));
                        break;
                    }
                }
            }
            Err(e) => {
                if !saw_header {
                    return Err(LogError::NotALog {
                        path: path.to_path_buf(),
                        reason: header_reason(&e, file_bytes),
                    });
                }
                problem.get_or_insert(format!("torn at byte {offset} of {file_bytes}: {e}"));
                break;
            }
        }
    }
    if !saw_header {
        return Err(LogError::NotALog {
            path: path.to_path_buf(),
            reason: format!("it ends ({file_bytes} bytes) before its header record"),
        });
    }
    if !saw_footer && problem.is_none() {
        problem = Some(format!(
            "ends at byte {offset} without a footer (the logger did not finish)"
        ));
    }
    let mut log = dec.log;
    log.meta = RunMetadata::from_records(&log.metadata);
    log.recovery.complete = saw_footer && log.recovery.bad_chunks == 0;
    log.recovery.bytes_read = offset.min(file_bytes);
    log.recovery.file_bytes = file_bytes;
    log.recovery.problem = problem;
    Ok(log)
}

fn header_reason(e: &mcap::McapError, file_bytes: u64) -> String {
    match e {
        mcap::McapError::BadMagic => "it does not start with the MCAP magic bytes".to_string(),
        e => format!("its header is torn ({file_bytes} bytes in all): {e}"),
    }
}

/// `read` that retries on EINTR; 0 means end of file.
fn read_some(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    loop {
        match r.read(buf) {
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            other => return other,
        }
    }
}

/// A `serde_json::Value` seen as a deserializer in which `null` reads as NaN where an `f64`
/// (or `f32`) is wanted; everything else is the Value's own behaviour.
struct NullAsNan<'a>(&'a Value);

impl<'de> de::Deserializer<'de> for NullAsNan<'_> {
    type Error = serde_json::Error;

    fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, Self::Error> {
        match self.0 {
            Value::Array(items) => visitor.visit_seq(Seq(items.iter())),
            Value::Object(fields) => visitor.visit_map(Fields {
                iter: fields.iter(),
                value: None,
            }),
            scalar => scalar.clone().deserialize_any(visitor),
        }
    }

    fn deserialize_f64<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, Self::Error> {
        match self.0 {
            Value::Null => visitor.visit_f64(f64::NAN),
            v => v.clone().deserialize_f64(visitor),
        }
    }

    fn deserialize_f32<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, Self::Error> {
        match self.0 {
            Value::Null => visitor.visit_f32(f32::NAN),
            v => v.clone().deserialize_f32(visitor),
        }
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 char str string bytes byte_buf option unit
        unit_struct newtype_struct seq tuple tuple_struct map struct enum identifier ignored_any
    }
}

struct Seq<'a>(std::slice::Iter<'a, Value>);

impl<'de> de::SeqAccess<'de> for Seq<'_> {
    type Error = serde_json::Error;

    fn next_element_seed<T: DeserializeSeed<'de>>(
        &mut self,
        seed: T,
    ) -> Result<Option<T::Value>, Self::Error> {
        self.0
            .next()
            .map(|v| seed.deserialize(NullAsNan(v)))
            .transpose()
    }

    fn size_hint(&self) -> Option<usize> {
        Some(self.0.len())
    }
}

struct Fields<'a> {
    iter: serde_json::map::Iter<'a>,
    value: Option<&'a Value>,
}

impl<'de> de::MapAccess<'de> for Fields<'_> {
    type Error = serde_json::Error;

    fn next_key_seed<K: DeserializeSeed<'de>>(
        &mut self,
        seed: K,
    ) -> Result<Option<K::Value>, Self::Error> {
        let Some((k, v)) = self.iter.next() else {
            return Ok(None);
        };
        self.value = Some(v);
        seed.deserialize(IntoDeserializer::<serde_json::Error>::into_deserializer(
            k.as_str(),
        ))
        .map(Some)
    }

    fn next_value_seed<V: DeserializeSeed<'de>>(
        &mut self,
        seed: V,
    ) -> Result<V::Value, Self::Error> {
        seed.deserialize(NullAsNan(
            self.value.take().expect("a value follows its key"),
        ))
    }
}
