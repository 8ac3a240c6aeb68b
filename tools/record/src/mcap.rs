//! A [`Recording`] as an MCAP file that Foxglove and any MCAP reader decode
//! without this project's code.
//!
//! One channel per topic (`mocap/body`, ..., `sim/truth`, `health/<service>`),
//! messages JSON-encoded (`message_encoding` `json`), each channel with a
//! schema of encoding `jsonschema` that describes its message type. A
//! message's `log_time` is the recorder's monotonic receive time and its
//! `publish_time` the message's `header.stamp_ns` (its sample time); the
//! MCAP `sequence` is the low 32 bits of `header.seq`.
//!
//! JSON has no NaN or infinity: a non-finite number is written as `null` and
//! read back as NaN.

use crate::recording::{Rec, Recording, Visit};
use anyhow::Context;
use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::{Map, Value, json};
use std::collections::BTreeMap;
use std::io::{BufWriter, Write};
use std::path::Path;
use uam_msgs::Message;

/// The JSON Schema of a message type, generated from the JSON form of its
/// default value: objects list every key as a required property, `u64`
/// fields are integers, `f64` fields numbers, fixed arrays have their length.
/// Each type and field carries its doc comment (units included) as its
/// `description`, from the type's `schemars` schema.
pub fn json_schema<T: Message + Serialize + schemars::JsonSchema>() -> Value {
    let mut schema = match serde_json::to_value(T::default()) {
        Ok(v) => schema_of(&v),
        Err(_) => json!({}),
    };
    let documented = schemars::generate::SchemaSettings::draft2020_12()
        .with(|s| s.inline_subschemas = true)
        .into_generator()
        .into_root_schema_for::<T>();
    if let Ok(d) = serde_json::to_value(&documented) {
        describe(&mut schema, &d);
    }
    if let Value::Object(m) = &mut schema {
        m.insert(
            "$schema".into(),
            json!("https://json-schema.org/draft/2020-12/schema"),
        );
        m.insert("title".into(), json!(T::TYPE_NAME));
    }
    schema
}

/// Copies the `description`s of `documented` onto the same places of
/// `shape` (objects by property, arrays by their items).
fn describe(shape: &mut Value, documented: &Value) {
    if let Some(d) = documented.get("description").and_then(Value::as_str)
        && let Value::Object(m) = shape
    {
        m.insert("description".into(), json!(d));
    }
    if let (Some(props), Some(docs)) = (
        shape.get_mut("properties").and_then(Value::as_object_mut),
        documented.get("properties").and_then(Value::as_object),
    ) {
        for (k, v) in props.iter_mut() {
            if let Some(d) = docs.get(k) {
                describe(v, d);
            }
        }
    }
    if let (Some(items), Some(d)) = (shape.get_mut("items"), documented.get("items")) {
        describe(items, d);
    }
}

/// The schema of one JSON value (see [`json_schema`]).
fn schema_of(v: &Value) -> Value {
    match v {
        Value::Null => json!({"type": "null"}),
        Value::Bool(_) => json!({"type": "boolean"}),
        Value::Number(n) if n.is_f64() => json!({"type": "number"}),
        Value::Number(_) => json!({"type": "integer"}),
        Value::String(_) => json!({"type": "string"}),
        Value::Array(items) => {
            let item = items.first().map(schema_of).unwrap_or_else(|| json!({}));
            json!({"type": "array", "items": item, "minItems": items.len(), "maxItems": items.len()})
        }
        Value::Object(fields) => {
            let props: Map<String, Value> = fields
                .iter()
                .map(|(k, v)| (k.clone(), schema_of(v)))
                .collect();
            let required: Vec<&String> = fields.keys().collect();
            json!({"type": "object", "properties": props, "required": required, "additionalProperties": false})
        }
    }
}

/// One topic of a recording, seen without its message type.
trait Stream {
    fn topic(&self) -> &str;
    fn type_name(&self) -> &'static str;
    fn schema(&self) -> Value;
    fn len(&self) -> usize;
    fn log_ns(&self, i: usize) -> u64;
    /// Writes message `i` as JSON into `buf`; returns its seq and stamp.
    fn encode(&self, i: usize, buf: &mut Vec<u8>) -> serde_json::Result<(u64, u64)>;
}

struct Typed<'a, T> {
    topic: String,
    recs: &'a [Rec<T>],
}

impl<T: Message + Serialize + schemars::JsonSchema> Stream for Typed<'_, T> {
    fn topic(&self) -> &str {
        &self.topic
    }
    fn type_name(&self) -> &'static str {
        T::TYPE_NAME
    }
    fn schema(&self) -> Value {
        json_schema::<T>()
    }
    fn len(&self) -> usize {
        self.recs.len()
    }
    fn log_ns(&self, i: usize) -> u64 {
        self.recs[i].log_ns
    }
    fn encode(&self, i: usize, buf: &mut Vec<u8>) -> serde_json::Result<(u64, u64)> {
        let m = &self.recs[i].msg;
        serde_json::to_writer(&mut *buf, m)?;
        Ok((m.header().seq, m.header().stamp_ns))
    }
}

fn typed<'a, T: Message + Serialize + schemars::JsonSchema>(
    topic: &str,
    recs: &'a [Rec<T>],
) -> Box<dyn Stream + 'a> {
    Box::new(Typed {
        topic: topic.to_string(),
        recs,
    })
}

fn streams(rec: &Recording) -> Vec<Box<dyn Stream + '_>> {
    struct Streams<'a>(Vec<Box<dyn Stream + 'a>>);
    impl<'a> Visit<'a> for Streams<'a> {
        fn topic<T: Message + Serialize + schemars::JsonSchema>(
            &mut self,
            name: &str,
            recs: &'a [Rec<T>],
        ) {
            self.0.push(typed(name, recs));
        }
    }
    let mut s = Streams(Vec::new());
    rec.visit(&mut s);
    s.0
}

/// Writes `rec` to an MCAP file at `path` (zstd-compressed chunks, with
/// summary and indexes), messages of all topics merged in `log_time` order.
pub fn write_mcap(rec: &Recording, path: &Path) -> anyhow::Result<()> {
    let file =
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut w = mcap::WriteOptions::new()
        .profile("")
        .library(concat!("uam ", env!("CARGO_PKG_VERSION")))
        .create(BufWriter::new(file))
        .with_context(|| format!("starting {}", path.display()))?;
    let streams = streams(rec);
    let mut channels = Vec::with_capacity(streams.len());
    for s in &streams {
        let schema = serde_json::to_vec(&s.schema())?;
        let schema_id = w.add_schema(s.type_name(), "jsonschema", &schema)?;
        channels.push(w.add_channel(schema_id, s.topic(), "json", &BTreeMap::new())?);
    }
    let mut next = vec![0usize; streams.len()];
    let mut buf = Vec::with_capacity(4096);
    loop {
        // The stream whose next message was received first (few streams: a scan).
        let pick = (0..streams.len())
            .filter(|&k| next[k] < streams[k].len())
            .min_by_key(|&k| streams[k].log_ns(next[k]));
        let Some(k) = pick else { break };
        let i = next[k];
        next[k] += 1;
        buf.clear();
        let (seq, stamp_ns) = streams[k]
            .encode(i, &mut buf)
            .with_context(|| format!("encoding {} #{i}", streams[k].topic()))?;
        let header = mcap::records::MessageHeader {
            channel_id: channels[k],
            sequence: seq as u32,
            log_time: streams[k].log_ns(i),
            publish_time: stamp_ns,
        };
        w.write_to_known_channel(&header, &buf)?;
    }
    w.finish()
        .with_context(|| format!("finishing {}", path.display()))?;
    w.into_inner()
        .flush()
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// One JSON message of a recording, as [`for_each_json`] hands it over.
#[derive(Debug, Clone, PartialEq)]
pub struct JsonMessage<'a> {
    /// The channel's topic.
    pub topic: &'a str,
    /// The message's sequence number on its channel.
    pub sequence: u32,
    /// The message's publish time, ns.
    pub publish_time: u64,
    /// The message, decoded from its JSON encoding.
    pub value: Value,
}

/// Calls `f` with every JSON message of the MCAP file `path` on `topic`, in
/// file order, until `f` returns false. Returns whether the topic had any
/// message; a message that is not JSON is an error naming its topic and
/// sequence number. A file that was never closed is read up to its last
/// complete chunk, with a warning on stderr.
pub fn for_each_json(
    path: &Path,
    topic: &str,
    mut f: impl FnMut(JsonMessage<'_>) -> bool,
) -> anyhow::Result<bool> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let mut found = false;
    let stream =
        mcap::MessageStream::new_with_options(&bytes, mcap::read::Options::IgnoreEndMagic.into())
            .with_context(|| format!("opening {}", path.display()))?;
    for (read, m) in stream.enumerate() {
        let m = match m {
            Ok(m) => m,
            Err(e) if read > 0 => {
                eprintln!(
                    "warning: {}: cut after {read} messages ({e}): a recorder that did not close it",
                    path.display()
                );
                break;
            }
            Err(e) => return Err(e).with_context(|| format!("reading {}", path.display())),
        };
        if m.channel.topic != topic {
            continue;
        }
        found = true;
        let value: Value = serde_json::from_slice(&m.data)
            .with_context(|| format!("{topic} #{}: not JSON", m.sequence))?;
        let go_on = f(JsonMessage {
            topic,
            sequence: m.sequence,
            publish_time: m.publish_time,
            value,
        });
        if !go_on {
            break;
        }
    }
    Ok(found)
}

/// Reads an MCAP file written by [`write_mcap`] (or any file with the same
/// topics and JSON messages) back into a [`Recording`]. Channels of other
/// topics are skipped; a message that does not decode is an error naming
/// its topic.
///
/// A file whose writer was killed (no summary, a chunk cut short) is read up
/// to its last complete chunk, with a warning on stderr.
pub fn read_mcap(path: &Path) -> anyhow::Result<Recording> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let mut rec = Recording::default();
    let stream =
        mcap::MessageStream::new_with_options(&bytes, mcap::read::Options::IgnoreEndMagic.into())
            .with_context(|| format!("opening {}", path.display()))?;
    for m in stream {
        let m = match m {
            Ok(m) => m,
            Err(e) if !rec.is_empty() => {
                eprintln!(
                    "warning: {}: cut after {} messages ({e}): a recorder that did not close it",
                    path.display(),
                    rec.len()
                );
                break;
            }
            Err(e) => return Err(e).with_context(|| format!("reading {}", path.display())),
        };
        let topic = m.channel.topic.as_str();
        if m.channel.message_encoding != "json" {
            continue;
        }
        let res = rec.push_json(topic, m.log_time, &m.data);
        res.with_context(|| format!("decoding a {topic} message of {}", path.display()))?;
    }
    Ok(rec)
}

/// Decodes a message from its JSON form, `null` read as NaN.
pub(crate) fn decode_json<T: DeserializeOwned>(data: &[u8]) -> anyhow::Result<T> {
    let value: Value = serde_json::from_slice(data)?;
    Ok(T::deserialize(NullIsNan(value))?)
}

/// A JSON value as a deserializer that reads `null` as NaN where a float is
/// expected (JSON's spelling of a non-finite number).
struct NullIsNan(Value);

impl<'de> serde::de::IntoDeserializer<'de, serde::de::value::Error> for NullIsNan {
    type Deserializer = Self;
    fn into_deserializer(self) -> Self {
        self
    }
}

impl<'de> serde::Deserializer<'de> for NullIsNan {
    type Error = serde::de::value::Error;

    fn deserialize_any<V: serde::de::Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
        use serde::de::Error;
        use serde::de::value::{MapDeserializer, SeqDeserializer};
        match self.0 {
            Value::Null => v.visit_unit(),
            Value::Bool(b) => v.visit_bool(b),
            Value::Number(n) => {
                if let Some(u) = n.as_u64() {
                    v.visit_u64(u)
                } else if let Some(i) = n.as_i64() {
                    v.visit_i64(i)
                } else if let Some(f) = n.as_f64() {
                    v.visit_f64(f)
                } else {
                    Err(Self::Error::custom("unrepresentable number"))
                }
            }
            Value::String(s) => v.visit_string(s),
            Value::Array(a) => {
                let mut seq = SeqDeserializer::new(a.into_iter().map(NullIsNan));
                let out = v.visit_seq(&mut seq)?;
                seq.end()?;
                Ok(out)
            }
            Value::Object(o) => {
                let mut map = MapDeserializer::new(o.into_iter().map(|(k, x)| (k, NullIsNan(x))));
                let out = v.visit_map(&mut map)?;
                map.end()?;
                Ok(out)
            }
        }
    }

    fn deserialize_f64<V: serde::de::Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
        match self.0 {
            Value::Null => v.visit_f64(f64::NAN),
            other => NullIsNan(other).deserialize_any(v),
        }
    }

    fn deserialize_f32<V: serde::de::Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
        self.deserialize_f64(v)
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 char str string
        bytes byte_buf option unit unit_struct newtype_struct seq tuple
        tuple_struct map struct enum identifier ignored_any
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic;

    /// Every field of two recordings, compared one by one (NaN aside).
    fn assert_same(a: &Recording, b: &Recording) {
        assert_eq!(a.mocap_body, b.mocap_body);
        assert_eq!(a.mocap_target, b.mocap_target);
        assert_eq!(a.joint_state, b.joint_state);
        assert_eq!(a.autopilot, b.autopilot);
        assert_eq!(a.state, b.state);
        assert_eq!(a.body_ref, b.body_ref);
        assert_eq!(a.joint_ref, b.joint_ref);
        assert_eq!(a.gripper, b.gripper);
        assert_eq!(a.status, b.status);
        assert_eq!(a.hops, b.hops);
        assert_eq!(a.clock, b.clock);
        assert_eq!(a.truth, b.truth);
        assert_eq!(a.health, b.health);
    }

    #[test]
    fn synthetic_recording_round_trips() {
        let rec = synthetic::recording();
        assert!(rec.len() > 1000);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.mcap");
        write_mcap(&rec, &path).unwrap();
        let back = read_mcap(&path).unwrap();
        assert_eq!(back.len(), rec.len());
        assert_same(&rec, &back);
    }

    #[test]
    fn empty_recording_round_trips() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("e.mcap");
        write_mcap(&Recording::default(), &path).unwrap();
        assert!(read_mcap(&path).unwrap().is_empty());
    }

    #[test]
    fn non_finite_numbers_read_back_as_nan() {
        let mut rec = Recording::default();
        let s = uam_msgs::PlannerStatus {
            ee_error_m: f64::NAN,
            sigma_l: f64::INFINITY,
            solve_time_us: 12.5,
            ..Default::default()
        };
        rec.status.push(Rec { log_ns: 5, msg: s });
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("n.mcap");
        write_mcap(&rec, &path).unwrap();
        let back = read_mcap(&path).unwrap();
        let m = back.status[0].msg;
        assert!(m.ee_error_m.is_nan() && m.sigma_l.is_nan());
        assert_eq!(m.solve_time_us, 12.5);
    }

    /// Whether `v` has the shape `schema` describes (the subset this
    /// module generates: type, properties, required, items, min/maxItems).
    fn conforms(schema: &Value, v: &Value) -> Result<(), String> {
        let ty = schema["type"].as_str().ok_or("schema without a type")?;
        let ok = match ty {
            "object" => {
                let o = v.as_object().ok_or("not an object")?;
                let props = schema["properties"].as_object().ok_or("no properties")?;
                for r in schema["required"].as_array().ok_or("no required")? {
                    let r = r.as_str().ok_or("bad required")?;
                    if !o.contains_key(r) {
                        return Err(format!("missing {r}"));
                    }
                }
                for (k, x) in o {
                    let s = props.get(k).ok_or(format!("unexpected {k}"))?;
                    conforms(s, x).map_err(|e| format!("{k}: {e}"))?;
                }
                true
            }
            "array" => {
                let a = v.as_array().ok_or("not an array")?;
                let (lo, hi) = (schema["minItems"].as_u64(), schema["maxItems"].as_u64());
                if lo.is_some_and(|n| (a.len() as u64) < n)
                    || hi.is_some_and(|n| a.len() as u64 > n)
                {
                    return Err(format!("length {}", a.len()));
                }
                for (i, x) in a.iter().enumerate() {
                    conforms(&schema["items"], x).map_err(|e| format!("[{i}]: {e}"))?;
                }
                true
            }
            "integer" => v.is_u64() || v.is_i64(),
            "number" => v.is_number(),
            "string" => v.is_string(),
            "boolean" => v.is_boolean(),
            _ => false,
        };
        if ok {
            Ok(())
        } else {
            Err(format!("not {ty}: {v}"))
        }
    }

    #[test]
    fn every_channel_has_a_schema_that_validates_its_first_message() {
        let rec = synthetic::recording();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.mcap");
        write_mcap(&rec, &path).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let mut seen = std::collections::BTreeSet::new();
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            if !seen.insert(m.channel.topic.clone()) {
                continue;
            }
            assert_eq!(m.channel.message_encoding, "json");
            let schema = m.channel.schema.as_ref().expect("a schema");
            assert_eq!(schema.encoding, "jsonschema");
            assert!(schema.name.starts_with("uam::"));
            let schema: Value = serde_json::from_slice(&schema.data).unwrap();
            let msg: Value = serde_json::from_slice(&m.data).unwrap();
            conforms(&schema, &msg).unwrap_or_else(|e| panic!("{}: {e}", m.channel.topic));
            assert!(msg["header"]["seq"].is_u64());
            assert_eq!(m.publish_time, msg["header"]["stamp_ns"].as_u64().unwrap());
        }
        // 12 fixed topics and the synthetic recording's health topics.
        assert_eq!(seen.len(), 12 + rec.health.len());
        assert!(seen.contains("health/planner"));
    }

    #[test]
    fn schema_types_follow_the_fields() {
        let s = json_schema::<uam_msgs::JointState>();
        assert_eq!(s["title"], "uam::JointState");
        assert_eq!(s["properties"]["count"]["type"], "integer");
        assert_eq!(s["properties"]["q_rad"]["type"], "array");
        assert_eq!(s["properties"]["q_rad"]["maxItems"], 8);
        assert_eq!(s["properties"]["q_rad"]["items"]["type"], "number");
        let hop = &s["properties"]["header"]["properties"]["trace"]["properties"]["hops"]["items"];
        assert_eq!(hop["properties"]["send_ns"]["type"], "integer");
        let h = json_schema::<uam_msgs::Health>();
        assert_eq!(h["properties"]["detail"]["type"], "string");
        // Doc comments, with their units, are the descriptions.
        let st = json_schema::<uam_msgs::UamState>();
        let d = st["properties"]["body_position_w_m"]["description"].as_str();
        assert_eq!(d, Some("Body position (ENU), m."));
        assert!(st["description"].as_str().is_some_and(|d| !d.is_empty()));
        let seq = &st["properties"]["header"]["properties"]["seq"]["description"];
        assert!(
            seq.as_str().is_some_and(|d| d.contains("Sequence")),
            "{seq}"
        );
        let hop = &s["properties"]["header"]["properties"]["trace"]["properties"]["hops"]["items"];
        let recv = hop["properties"]["recv_ns"]["description"].as_str();
        assert!(recv.is_some_and(|d| d.contains("ns")), "{hop}");
        // A wrong type is caught by the check.
        assert!(conforms(&s, &json!({"header": 1})).is_err());
    }
}
