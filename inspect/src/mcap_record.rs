//! Records as MCAP, the log format Foxglove and the `mcap` tools open.
//!
//! Each tick becomes one JSON message on each of five channels, with a JSON
//! Schema for each (`jsonschema` schema encoding, `json` messages: the
//! Foxglove convention), logged at tick time (tick t at t seconds). The
//! header line, as this build writes it, rides along as the metadata
//! record [`HEADER_METADATA`], so a record converts both ways without loss.

use std::collections::BTreeMap;
use std::io::Cursor;

use serde_json::{Value, json};
use world::record::{Belief, Solves, Tick};

/// The first bytes of every MCAP file.
pub const MAGIC: &[u8] = b"\x89MCAP0\r\n";

/// The metadata record that holds the header line.
pub const HEADER_METADATA: &str = "lsmdp.record.header";

/// The channels, in the order they are written each tick.
pub const TOPICS: [&str; 5] = [
    "/world/state",
    "/world/action",
    "/yellow/belief",
    "/red/belief",
    "/solver/stats",
];

/// Why a record could not be written as MCAP, or an MCAP file is not one
/// [`from_record`] wrote: the file, and where in it.
#[derive(Debug, thiserror::Error)]
pub enum McapRecordError {
    /// The MCAP writer failed.
    #[error("cannot write MCAP: {0}")]
    Write(mcap::McapError),
    /// The file is not MCAP that reads.
    #[error("{name}: not an lsmdp MCAP record: {error}")]
    Unreadable {
        /// The file's name in errors.
        name: String,
        /// What the MCAP reader said.
        error: mcap::McapError,
    },
    /// No header line rides along.
    #[error("{name}: not an lsmdp MCAP record: no {} metadata", HEADER_METADATA)]
    NoHeader {
        /// The file's name in errors.
        name: String,
    },
    /// A message that is not JSON.
    #[error("{name}: not an lsmdp MCAP record: a {topic} message at sequence {sequence}: {error}")]
    NotJson {
        /// The file's name in errors.
        name: String,
        /// The message's topic.
        topic: String,
        /// The message's sequence number.
        sequence: u32,
        /// What parsing it said.
        error: serde_json::Error,
    },
    /// A message whose tick is not its sequence number.
    #[error("{name}: not an lsmdp MCAP record: a {topic} message at sequence {sequence} is of another tick")]
    OtherTick {
        /// The file's name in errors.
        name: String,
        /// The message's topic.
        topic: String,
        /// The message's sequence number.
        sequence: u32,
    },
    /// A tick with no messages at all.
    #[error("{name}: not an lsmdp MCAP record: tick {tick} is missing")]
    MissingTick {
        /// The file's name in errors.
        name: String,
        /// The tick.
        tick: usize,
    },
    /// A tick without a message on one of the topics.
    #[error("{name}: not an lsmdp MCAP record: tick {tick}: no {topic} message")]
    NoMessage {
        /// The file's name in errors.
        name: String,
        /// The tick.
        tick: u32,
        /// The topic with no message.
        topic: &'static str,
    },
    /// A message without a field a record line needs.
    #[error("{name}: not an lsmdp MCAP record: tick {tick}: {topic} has no {field}")]
    NoField {
        /// The file's name in errors.
        name: String,
        /// The tick.
        tick: u32,
        /// The message's topic.
        topic: &'static str,
        /// The field it lacks.
        field: &'static str,
    },
    /// A field that is not what a record line holds there.
    #[error("{name}: not an lsmdp MCAP record: tick {tick}: {topic}: {error}")]
    BadField {
        /// The file's name in errors.
        name: String,
        /// The tick.
        tick: u32,
        /// The message's topic.
        topic: &'static str,
        /// What parsing the field said.
        error: serde_json::Error,
    },
}

/// Nanoseconds of log time per tick.
const TICK_NS: u64 = 1_000_000_000;

/// The JSON Schema of each topic's messages.
fn schema(topic: &str) -> Value {
    let state = json!({"type": "array", "items": {"type": "integer"}, "minItems": 8, "maxItems": 8,
        "description": "x0,y0,x1,y1,xw,yw,xl,yl: yellow, red, water can, log"});
    let pair = |items: Value| json!({"type": "array", "items": items, "minItems": 2, "maxItems": 2});
    let probabilities = json!({"type": "object", "additionalProperties": {"type": "number"}});
    let tick = json!({"type": "integer", "description": "tick number, from 0"});
    let body = match topic {
        "/world/state" => json!({"tick": tick, "state": state}),
        "/world/action" => json!({"tick": tick,
            "actions": pair(json!({"type": "integer", "description": "0 stay, 1 up, 2 down, 3 left, 4 right"})),
            "action_names": pair(json!({"type": "string"})),
            "defaulted": pair(json!({"type": "boolean"})),
            "clash": {"type": "boolean"}, "next_state": state,
            "end": {"type": ["string", "null"], "enum": ["goals_done", "settled", "max_ticks", null],
                "description": "on the episode's last tick, why it ended there"}}),
        "/yellow/belief" | "/red/belief" => json!({"tick": tick, "belief": {"type": ["object", "null"],
            "properties": {"goals": probabilities,
                "interactions": {"type": "object", "additionalProperties": probabilities},
                "held": {"type": "integer"}}}}),
        _ => json!({"tick": tick, "solves": pair(json!({"type": "object",
            "properties": {"asked": {"type": "integer"}, "cached": {"type": "integer"}}}))}),
    };
    let required: Vec<&String> = body.as_object().map(|o| o.keys().collect()).unwrap_or_default();
    json!({"$schema": "https://json-schema.org/draft/2020-12/schema", "title": topic,
        "type": "object", "properties": body, "required": required})
}

/// The message of `topic` for `tick`.
fn message(topic: &str, tick: &Tick) -> Value {
    match topic {
        "/world/state" => json!({"tick": tick.tick, "state": tick.state}),
        "/world/action" => json!({"tick": tick.tick, "actions": tick.actions,
            "action_names": tick.actions.map(|a| world::Action::from_index(a).map_or("?", world::Action::name)),
            "defaulted": tick.defaulted, "clash": tick.clash, "next_state": tick.next_state,
            "end": tick.end}),
        "/yellow/belief" => json!({"tick": tick.tick, "belief": tick.beliefs[0]}),
        "/red/belief" => json!({"tick": tick.tick, "belief": tick.beliefs[1]}),
        _ => json!({"tick": tick.tick, "solves": tick.solves}),
    }
}

/// The MCAP file of a record: its header line and its ticks.
pub fn from_record(header_line: &str, ticks: &[Tick]) -> Result<Vec<u8>, McapRecordError> {
    let fail = McapRecordError::Write;
    let mut out = Cursor::new(Vec::new());
    {
        let mut writer = mcap::Writer::new(&mut out).map_err(fail)?;
        let mut channels = Vec::new();
        for topic in TOPICS {
            let schema_text = schema(topic).to_string();
            let schema_id = writer
                .add_schema(topic, "jsonschema", schema_text.as_bytes())
                .map_err(fail)?;
            channels.push(
                writer
                    .add_channel(schema_id, topic, "json", &BTreeMap::new())
                    .map_err(fail)?,
            );
        }
        writer
            .write_metadata(&mcap::records::Metadata {
                name: HEADER_METADATA.to_string(),
                metadata: BTreeMap::from([("line".to_string(), header_line.trim_end().to_string())]),
            })
            .map_err(fail)?;
        for tick in ticks {
            for (topic, &channel_id) in TOPICS.iter().zip(&channels) {
                let time = u64::from(tick.tick) * TICK_NS;
                let header = mcap::records::MessageHeader {
                    channel_id,
                    sequence: tick.tick,
                    log_time: time,
                    publish_time: time,
                };
                let data = message(topic, tick).to_string();
                writer.write_to_known_channel(&header, data.as_bytes()).map_err(fail)?;
            }
        }
        writer.finish().map_err(fail)?;
    }
    Ok(out.into_inner())
}

/// The JSON Lines record an MCAP file of [`from_record`] holds; `name`
/// names the file in errors.
pub fn to_jsonl(bytes: &[u8], name: &str) -> Result<String, McapRecordError> {
    let unreadable = |error| McapRecordError::Unreadable {
        name: name.to_string(),
        error,
    };
    let mut header = None;
    for record in mcap::read::LinearReader::new(bytes).map_err(unreadable)? {
        if let mcap::records::Record::Metadata(m) = record.map_err(unreadable)?
            && m.name == HEADER_METADATA
        {
            header = m.metadata.get("line").cloned();
        }
    }
    let header = header.ok_or_else(|| McapRecordError::NoHeader { name: name.to_string() })?;
    let mut parts: BTreeMap<u32, BTreeMap<String, Value>> = BTreeMap::new();
    for message in mcap::MessageStream::new(bytes).map_err(unreadable)? {
        let message = message.map_err(unreadable)?;
        let topic = message.channel.topic.clone();
        let sequence = message.sequence;
        let value: Value = match serde_json::from_slice(&message.data) {
            Ok(value) => value,
            Err(error) => {
                let name = name.to_string();
                return Err(McapRecordError::NotJson {
                    name,
                    topic,
                    sequence,
                    error,
                });
            }
        };
        if value.get("tick").and_then(Value::as_u64) != Some(u64::from(sequence)) {
            let name = name.to_string();
            return Err(McapRecordError::OtherTick { name, topic, sequence });
        }
        parts.entry(sequence).or_default().insert(topic, value);
    }
    let mut text = header + "\n";
    for (k, (&t, topics)) in parts.iter().enumerate() {
        if t as usize != k {
            let name = name.to_string();
            return Err(McapRecordError::MissingTick { name, tick: k });
        }
        let tick = assemble(name, t, topics)?;
        let line = serde_json::to_string(&tick).expect("a tick serialises");
        text.push_str(&line);
        text.push('\n');
    }
    Ok(text)
}

/// A record line from one tick's messages; `name` names the file in errors.
fn assemble(name: &str, tick: u32, topics: &BTreeMap<String, Value>) -> Result<Tick, McapRecordError> {
    let at = Messages { name, tick, topics };
    let beliefs: [Option<Belief>; 2] = [
        at.field("/yellow/belief", "belief")?,
        at.field("/red/belief", "belief")?,
    ];
    let solves: [Solves; 2] = at.field("/solver/stats", "solves")?;
    Ok(Tick {
        tick,
        state: at.field("/world/state", "state")?,
        actions: at.field("/world/action", "actions")?,
        defaulted: at.field("/world/action", "defaulted")?,
        next_state: at.field("/world/action", "next_state")?,
        clash: at.field("/world/action", "clash")?,
        beliefs,
        solves,
        end: match at.get("/world/action", "end") {
            Ok(end) => at.parse(end, "/world/action")?,
            Err(_) => None,
        },
    })
}

/// One tick's messages of an MCAP file, read field by field.
struct Messages<'a> {
    /// The file's name in errors.
    name: &'a str,
    tick: u32,
    /// Each topic's message of the tick.
    topics: &'a BTreeMap<String, Value>,
}

impl Messages<'_> {
    /// Field `field` of the tick's `topic` message.
    fn get(&self, topic: &'static str, field: &'static str) -> Result<Value, McapRecordError> {
        let (name, tick) = (self.name.to_string(), self.tick);
        let Some(message) = self.topics.get(topic) else {
            return Err(McapRecordError::NoMessage { name, tick, topic });
        };
        message.get(field).cloned().ok_or(McapRecordError::NoField {
            name,
            tick,
            topic,
            field,
        })
    }

    /// `value`, a field of the tick's `topic` message, as a `T`.
    fn parse<T: serde::de::DeserializeOwned>(&self, value: Value, topic: &'static str) -> Result<T, McapRecordError> {
        serde_json::from_value(value).map_err(|error| McapRecordError::BadField {
            name: self.name.to_string(),
            tick: self.tick,
            topic,
            error,
        })
    }

    /// Field `field` of the tick's `topic` message, as a `T`.
    fn field<T: serde::de::DeserializeOwned>(
        &self,
        topic: &'static str,
        field: &'static str,
    ) -> Result<T, McapRecordError> {
        self.parse(self.get(topic, field)?, topic)
    }
}
