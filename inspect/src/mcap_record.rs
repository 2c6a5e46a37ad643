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
pub fn from_record(header_line: &str, ticks: &[Tick]) -> Result<Vec<u8>, String> {
    let fail = |e: mcap::McapError| format!("cannot write MCAP: {e}");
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
pub fn to_jsonl(bytes: &[u8], name: &str) -> Result<String, String> {
    let bad = |what: String| format!("{name}: not an lsmdp MCAP record: {what}");
    let mut header = None;
    for record in mcap::read::LinearReader::new(bytes).map_err(|e| bad(e.to_string()))? {
        if let mcap::records::Record::Metadata(m) = record.map_err(|e| bad(e.to_string()))?
            && m.name == HEADER_METADATA
        {
            header = m.metadata.get("line").cloned();
        }
    }
    let header = header.ok_or_else(|| bad(format!("no {HEADER_METADATA} metadata")))?;
    let mut parts: BTreeMap<u32, BTreeMap<String, Value>> = BTreeMap::new();
    for message in mcap::MessageStream::new(bytes).map_err(|e| bad(e.to_string()))? {
        let message = message.map_err(|e| bad(e.to_string()))?;
        let topic = message.channel.topic.clone();
        let value: Value = serde_json::from_slice(&message.data)
            .map_err(|e| bad(format!("a {topic} message at sequence {}: {e}", message.sequence)))?;
        if value.get("tick").and_then(Value::as_u64) != Some(u64::from(message.sequence)) {
            return Err(bad(format!(
                "a {topic} message at sequence {} is of another tick",
                message.sequence
            )));
        }
        parts.entry(message.sequence).or_default().insert(topic, value);
    }
    let mut text = header + "\n";
    for (k, (&t, topics)) in parts.iter().enumerate() {
        if t as usize != k {
            return Err(bad(format!("tick {k} is missing")));
        }
        let tick = assemble(t, topics).map_err(|e| bad(format!("tick {t}: {e}")))?;
        let line = serde_json::to_string(&tick).expect("a tick serialises");
        text.push_str(&line);
        text.push('\n');
    }
    Ok(text)
}

/// A record line from one tick's messages.
fn assemble(tick: u32, topics: &BTreeMap<String, Value>) -> Result<Tick, String> {
    let get = |topic: &str, field: &str| -> Result<Value, String> {
        topics
            .get(topic)
            .ok_or_else(|| format!("no {topic} message"))?
            .get(field)
            .cloned()
            .ok_or_else(|| format!("{topic} has no {field}"))
    };
    fn field<T: serde::de::DeserializeOwned>(v: Value, what: &str) -> Result<T, String> {
        serde_json::from_value(v).map_err(|e| format!("{what}: {e}"))
    }
    let beliefs: [Option<Belief>; 2] = [
        field(get("/yellow/belief", "belief")?, "/yellow/belief")?,
        field(get("/red/belief", "belief")?, "/red/belief")?,
    ];
    let solves: [Solves; 2] = field(get("/solver/stats", "solves")?, "/solver/stats")?;
    Ok(Tick {
        tick,
        state: field(get("/world/state", "state")?, "/world/state")?,
        actions: field(get("/world/action", "actions")?, "/world/action")?,
        defaulted: field(get("/world/action", "defaulted")?, "/world/action")?,
        next_state: field(get("/world/action", "next_state")?, "/world/action")?,
        clash: field(get("/world/action", "clash")?, "/world/action")?,
        beliefs,
        solves,
        end: match get("/world/action", "end") {
            Ok(end) => field(end, "/world/action")?,
            Err(_) => None,
        },
    })
}
