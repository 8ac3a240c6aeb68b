//! The server's side of the Foxglove WebSocket protocol, subprotocol
//! [`SUBPROTOCOL`]: the JSON messages it sends (`serverInfo`, `advertise`,
//! `status`), the binary Message Data frame, and what it makes of a
//! client's messages.
//!
//! The server is read-only: it declares no capability, so a client may
//! subscribe and unsubscribe, and nothing else. A client advertise, a
//! client message, a service call or a parameter request is answered with
//! an error status ([`ClientOp::Refused`]).

use serde::Serialize;
use serde_json::{Value, json};

/// The WebSocket subprotocol the server speaks.
pub const SUBPROTOCOL: &str = "foxglove.websocket.v1";

/// Opcode of the server's binary Message Data frame.
pub const OP_MESSAGE_DATA: u8 = 0x01;

/// Bytes of a Message Data frame before the payload: opcode, subscription
/// id (u32 LE), receive time (u64 LE, ns).
pub const MESSAGE_DATA_HEADER: usize = 1 + 4 + 8;

/// Level of a `status` message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    /// Information.
    Info = 0,
    /// A warning.
    Warning = 1,
    /// An error.
    Error = 2,
}

/// A channel the server advertises.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(rename_all = "camelCase")]
pub struct Channel {
    /// Channel id, unique on the server.
    pub id: u32,
    /// Topic, e.g. `state` or `/tf`.
    pub topic: String,
    /// Message encoding: always `json`.
    pub encoding: String,
    /// Schema name, e.g. `uam::UamState` or `foxglove.FrameTransforms`.
    pub schema_name: String,
    /// The JSON Schema, as text.
    pub schema: String,
    /// Always `jsonschema`.
    pub schema_encoding: String,
}

impl Channel {
    /// A JSON channel with a JSON Schema.
    pub fn json(id: u32, topic: &str, schema_name: &str, schema: &[u8]) -> Self {
        Channel {
            id,
            topic: topic.to_string(),
            encoding: "json".into(),
            schema_name: schema_name.to_string(),
            schema: String::from_utf8_lossy(schema).into_owned(),
            schema_encoding: "jsonschema".into(),
        }
    }
}

/// The `serverInfo` message: no capabilities (read-only), the IPC prefix
/// of the stack in `metadata`.
pub fn server_info(name: &str, ipc_prefix: &str, session_id: &str) -> String {
    json!({
        "op": "serverInfo",
        "name": name,
        "capabilities": [],
        "metadata": { "ipcPrefix": ipc_prefix },
        "sessionId": session_id,
    })
    .to_string()
}

/// The `advertise` message of `channels`.
pub fn advertise(channels: &[Channel]) -> String {
    json!({ "op": "advertise", "channels": channels }).to_string()
}

/// A `status` message.
pub fn status(level: Level, message: &str) -> String {
    json!({ "op": "status", "level": level as u8, "message": message }).to_string()
}

/// A Message Data frame: opcode 0x01, `subscription` (u32 LE), `time_ns`
/// (u64 LE), then `payload`.
pub fn message_data(subscription: u32, time_ns: u64, payload: &[u8]) -> Vec<u8> {
    let mut f = Vec::with_capacity(MESSAGE_DATA_HEADER + payload.len());
    f.push(OP_MESSAGE_DATA);
    f.extend_from_slice(&subscription.to_le_bytes());
    f.extend_from_slice(&time_ns.to_le_bytes());
    f.extend_from_slice(payload);
    f
}

/// One entry of a client's `subscribe`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Subscription {
    /// The id the client chose.
    pub id: u32,
    /// The channel.
    pub channel: u32,
}

/// What a client's message asks for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ClientOp {
    /// `subscribe`.
    Subscribe(Vec<Subscription>),
    /// `unsubscribe`, by subscription id.
    Unsubscribe(Vec<u32>),
    /// Anything that would write to the stack or that the server does not
    /// offer (`advertise`, client message data, service calls, parameters,
    /// ...): what it was.
    Refused(String),
    /// Not a message of the protocol.
    Invalid(String),
}

fn u32_of(v: &Value) -> Option<u32> {
    v.as_u64().and_then(|n| u32::try_from(n).ok())
}

/// Parses a client's text message.
pub fn parse_text(text: &str) -> ClientOp {
    let v: Value = match serde_json::from_str(text) {
        Ok(v) => v,
        Err(e) => return ClientOp::Invalid(format!("not JSON: {e}")),
    };
    let Some(op) = v["op"].as_str() else {
        return ClientOp::Invalid("no `op`".into());
    };
    match op {
        "subscribe" => {
            let Some(subs) = v["subscriptions"].as_array() else {
                return ClientOp::Invalid("subscribe: no `subscriptions`".into());
            };
            let mut out = Vec::with_capacity(subs.len());
            for s in subs {
                match (u32_of(&s["id"]), u32_of(&s["channelId"])) {
                    (Some(id), Some(channel)) => out.push(Subscription { id, channel }),
                    _ => return ClientOp::Invalid(format!("subscribe: bad entry {s}")),
                }
            }
            ClientOp::Subscribe(out)
        }
        "unsubscribe" => match v["subscriptionIds"].as_array() {
            Some(ids) => ClientOp::Unsubscribe(ids.iter().filter_map(u32_of).collect()),
            None => ClientOp::Invalid("unsubscribe: no `subscriptionIds`".into()),
        },
        "advertise" | "unadvertise" => ClientOp::Refused(format!(
            "{op}: this server is read-only, clients cannot publish to the stack"
        )),
        other => ClientOp::Refused(format!("{other}: not supported by this read-only server")),
    }
}

/// What a client's binary message is: always refused (0x01 client message
/// data, 0x02 service call request, ...).
pub fn parse_binary(data: &[u8]) -> ClientOp {
    match data.first() {
        Some(0x01) => ClientOp::Refused(
            "client message data: this server is read-only, clients cannot publish to the stack"
                .into(),
        ),
        Some(0x02) => ClientOp::Refused("service call: this server offers no services".into()),
        Some(op) => ClientOp::Refused(format!("binary opcode {op:#04x}: not supported")),
        None => ClientOp::Invalid("empty binary message".into()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn message_data_is_opcode_subscription_time_payload() {
        let f = message_data(7, 0x0102_0304_0506_0708, b"{}");
        assert_eq!(f[0], 0x01);
        assert_eq!(&f[1..5], &[7, 0, 0, 0]);
        assert_eq!(&f[5..13], &[8, 7, 6, 5, 4, 3, 2, 1]);
        assert_eq!(&f[13..], b"{}");
    }

    #[test]
    fn client_messages_are_parsed_and_writes_refused() {
        assert_eq!(
            parse_text(r#"{"op":"subscribe","subscriptions":[{"id":0,"channelId":3}]}"#),
            ClientOp::Subscribe(vec![Subscription { id: 0, channel: 3 }])
        );
        assert_eq!(
            parse_text(r#"{"op":"unsubscribe","subscriptionIds":[0,4]}"#),
            ClientOp::Unsubscribe(vec![0, 4])
        );
        assert!(matches!(
            parse_text(r#"{"op":"advertise","channels":[]}"#),
            ClientOp::Refused(_)
        ));
        assert!(matches!(
            parse_text(r#"{"op":"setParameters","parameters":[]}"#),
            ClientOp::Refused(_)
        ));
        assert!(matches!(parse_text("nope"), ClientOp::Invalid(_)));
        assert!(matches!(
            parse_text(r#"{"op":"subscribe","subscriptions":[{"id":-1,"channelId":3}]}"#),
            ClientOp::Invalid(_)
        ));
        assert!(matches!(
            parse_binary(&[1, 1, 0, 0, 0]),
            ClientOp::Refused(_)
        ));
    }

    #[test]
    fn advertise_names_json_channels_with_their_schemas() {
        let c = Channel::json(3, "state", "uam::UamState", br#"{"type":"object"}"#);
        let v: Value = serde_json::from_str(&advertise(&[c])).unwrap();
        assert_eq!(v["op"], "advertise");
        let ch = &v["channels"][0];
        assert_eq!(ch["id"], 3);
        assert_eq!(ch["topic"], "state");
        assert_eq!(ch["encoding"], "json");
        assert_eq!(ch["schemaName"], "uam::UamState");
        assert_eq!(ch["schemaEncoding"], "jsonschema");
        assert_eq!(ch["schema"], r#"{"type":"object"}"#);
        let info: Value = serde_json::from_str(&server_info("uam view", "p", "1")).unwrap();
        assert_eq!(info["capabilities"], json!([]));
    }
}
