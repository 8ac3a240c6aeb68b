//! The view against a real WebSocket client: a server on an ephemeral port
//! over a stack with its own IPC prefix, a `state` published on that
//! stack, and a tungstenite client speaking `foxglove.websocket.v1`.

use std::net::{SocketAddr, TcpStream};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use serde_json::{Value, json};
use tungstenite::client::IntoClientRequest;
use tungstenite::http::HeaderValue;
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message, WebSocket};
use uam_msgs::{UamState, topics};
use uam_runtime::Ipc;

/// How long a test waits for something that should come at once.
const PATIENCE: Duration = Duration::from_secs(20);

/// A view serving the stack with IPC prefix `prefix`, stopped on drop.
struct Running {
    addr: SocketAddr,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<Result<uam_view::Stats, uam_view::ViewError>>>,
}

impl Running {
    fn start(prefix: &str) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let (tx, rx) = std::sync::mpsc::channel();
        let opts = uam_view::Options {
            ipc_prefix: prefix.to_string(),
            listen: "127.0.0.1:0".parse().unwrap(),
            topics: Vec::new(),
            airframe: uam_config::Airframe::paper(),
        };
        let s = Arc::clone(&stop);
        let thread = std::thread::spawn(move || {
            uam_view::run(&opts, &s, |addr| {
                let _ = tx.send(addr);
            })
        });
        let addr = match rx.recv_timeout(PATIENCE) {
            Ok(a) => a,
            Err(_) => {
                stop.store(true, Ordering::Relaxed);
                panic!("the view did not start: {:?}", thread.join());
            }
        };
        Running {
            addr,
            stop,
            thread: Some(thread),
        }
    }

    fn stop(mut self) -> uam_view::Stats {
        self.stop.store(true, Ordering::Relaxed);
        self.thread
            .take()
            .unwrap()
            .join()
            .expect("the view panicked")
            .expect("the view failed")
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

type Ws = WebSocket<MaybeTlsStream<TcpStream>>;

fn connect(addr: SocketAddr) -> Ws {
    let mut req = format!("ws://{addr}").into_client_request().unwrap();
    req.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        HeaderValue::from_static("foxglove.websocket.v1"),
    );
    let (ws, resp) = tungstenite::connect(req).expect("connect");
    assert_eq!(
        resp.headers()
            .get("Sec-WebSocket-Protocol")
            .and_then(|v| v.to_str().ok()),
        Some("foxglove.websocket.v1")
    );
    if let MaybeTlsStream::Plain(s) = ws.get_ref() {
        s.set_read_timeout(Some(Duration::from_millis(100)))
            .unwrap();
    }
    ws
}

/// The next message, or `None` on a read timeout.
fn next(ws: &mut Ws) -> Option<Message> {
    match ws.read() {
        Ok(m) => Some(m),
        Err(tungstenite::Error::Io(e))
            if matches!(
                e.kind(),
                std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
            ) =>
        {
            None
        }
        Err(e) => panic!("read: {e}"),
    }
}

fn next_text(ws: &mut Ws) -> Value {
    let t0 = Instant::now();
    while t0.elapsed() < PATIENCE {
        if let Some(Message::Text(t)) = next(ws) {
            return serde_json::from_str(t.as_str()).unwrap();
        }
    }
    panic!("no text message");
}

/// Reads `serverInfo` and `advertise`; returns the channels by topic.
fn handshake(ws: &mut Ws) -> std::collections::HashMap<String, Value> {
    let info = next_text(ws);
    assert_eq!(info["op"], "serverInfo", "{info}");
    assert_eq!(info["capabilities"], json!([]), "read-only: {info}");
    let adv = next_text(ws);
    assert_eq!(adv["op"], "advertise", "{adv}");
    adv["channels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| (c["topic"].as_str().unwrap().to_string(), c.clone()))
        .collect()
}

/// A decoded Message Data frame.
struct Data {
    subscription: u32,
    time_ns: u64,
    payload: Value,
}

fn decode(frame: &[u8]) -> Data {
    assert!(frame.len() > 13, "short frame: {} bytes", frame.len());
    assert_eq!(frame[0], 0x01, "opcode");
    Data {
        subscription: u32::from_le_bytes(frame[1..5].try_into().unwrap()),
        time_ns: u64::from_le_bytes(frame[5..13].try_into().unwrap()),
        payload: serde_json::from_slice(&frame[13..]).expect("JSON payload"),
    }
}

fn utc_now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64
}

fn a_state() -> UamState {
    UamState {
        valid: 1,
        body_position_w_m: [1.25, -0.5, 2.0],
        joint_count: 4,
        ee_position_w_m: [1.5, -0.5, 1.7],
        target_position_w_m: [1.6, -0.4, 1.2],
        ..Default::default()
    }
}

#[test]
fn a_client_subscribes_to_state_and_tf_and_decodes_what_was_published() {
    let prefix = uam_test_support::unique_prefix("view");
    let view = Running::start(&prefix);
    let mut ws = connect(view.addr);
    let channels = handshake(&mut ws);

    let state = &channels["state"];
    assert_eq!(state["encoding"], "json");
    assert_eq!(state["schemaName"], "uam::UamState");
    assert_eq!(state["schemaEncoding"], "jsonschema");
    let schema: Value = serde_json::from_str(state["schema"].as_str().unwrap()).unwrap();
    assert!(
        schema["properties"]["body_position_w_m"].is_object(),
        "{schema}"
    );
    let tf = &channels["/tf"];
    assert_eq!(tf["schemaName"], "foxglove.FrameTransforms");
    assert!(channels.contains_key("health/planner"));

    ws.send(Message::text(
        json!({"op": "subscribe", "subscriptions": [
            {"id": 10, "channelId": state["id"]},
            {"id": 11, "channelId": tf["id"]},
        ]})
        .to_string(),
    ))
    .unwrap();

    let ipc = Ipc::new(&format!("{prefix}-pub"), &prefix).unwrap();
    let mut publisher = ipc.publisher(&topics::STATE).unwrap();
    let before = utc_now_ns();
    let (mut got_state, mut got_tf) = (None, None);
    let t0 = Instant::now();
    // Published until both arrive: the subscribe may be handled after the
    // first message went by.
    while (got_state.is_none() || got_tf.is_none()) && t0.elapsed() < PATIENCE {
        publisher.publish(a_state()).unwrap();
        while let Some(m) = next(&mut ws) {
            match m {
                Message::Binary(b) => {
                    let d = decode(&b);
                    match d.subscription {
                        10 => got_state = Some(d),
                        11 => got_tf = Some(d),
                        other => panic!("subscription {other} was never made"),
                    }
                }
                Message::Text(t) => panic!("unexpected {t}"),
                _ => {}
            }
            if got_state.is_some() && got_tf.is_some() {
                break;
            }
        }
    }
    let after = utc_now_ns();
    let s = got_state.expect("no state message");
    let tf = got_tf.expect("no /tf message");

    assert_eq!(s.payload["body_position_w_m"], json!([1.25, -0.5, 2.0]));
    assert_eq!(s.payload["valid"], 1);
    assert!(
        (before..=after).contains(&s.time_ns),
        "state stamped {} not within the UTC window {before}..{after}",
        s.time_ns
    );

    let body = tf.payload["transforms"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["parent_frame_id"] == "world" && t["child_frame_id"] == "body")
        .unwrap_or_else(|| panic!("no world → body in {}", tf.payload));
    assert_eq!(body["translation"], json!({"x": 1.25, "y": -0.5, "z": 2.0}));
    assert!(
        (before..=after).contains(&tf.time_ns),
        "tf at {}",
        tf.time_ns
    );
    let stamp = &body["timestamp"];
    let stamp_ns = stamp["sec"].as_u64().unwrap() * 1_000_000_000 + stamp["nsec"].as_u64().unwrap();
    assert_eq!(
        stamp_ns, tf.time_ns,
        "the transform's stamp is its UTC receipt"
    );

    // Unsubscribed, state stops; the stats count what went out.
    ws.send(Message::text(
        json!({"op": "unsubscribe", "subscriptionIds": [10, 11]}).to_string(),
    ))
    .unwrap();
    drop(ws);
    let stats = view.stop();
    assert!(stats.received >= 1, "{stats:?}");
    assert!(stats.sent >= 2, "{stats:?}");
    assert_eq!(stats.clients, 1, "{stats:?}");
    assert_eq!(stats.refused, 0, "{stats:?}");
}

#[test]
fn a_clients_publish_is_refused_and_nothing_reaches_the_stack() {
    let prefix = uam_test_support::unique_prefix("view-ro");
    let view = Running::start(&prefix);
    // The stack's side: a subscriber on the topic the client tries to publish.
    let ipc = Ipc::new(&format!("{prefix}-sub"), &prefix).unwrap();
    let sub = ipc.subscriber(&topics::STATE).unwrap();

    let mut ws = connect(view.addr);
    let _ = handshake(&mut ws);
    ws.send(Message::text(
        json!({"op": "advertise", "channels": [{
            "id": 1, "topic": "state", "encoding": "json", "schemaName": "uam::UamState",
        }]})
        .to_string(),
    ))
    .unwrap();
    let refused = next_text(&mut ws);
    assert_eq!(refused["op"], "status", "{refused}");
    assert_eq!(refused["level"], 2, "{refused}");
    assert!(
        refused["message"].as_str().unwrap().contains("read-only"),
        "{refused}"
    );

    let mut frame = vec![0x01, 1, 0, 0, 0];
    frame.extend_from_slice(
        serde_json::to_string(&a_state())
            .unwrap_or_else(|_| "{}".into())
            .as_bytes(),
    );
    ws.send(Message::binary(frame)).unwrap();
    let refused = next_text(&mut ws);
    assert_eq!(refused["op"], "status", "{refused}");
    assert_eq!(refused["level"], 2, "{refused}");

    // The server answered both, so it handled both: had it published, the
    // topic would have a publisher and a sample now.
    assert_eq!(sub.publishers(), 0, "the view opened a publisher on state");
    assert!(sub.receive().is_none(), "a sample reached the stack");
    drop(ws);
    let stats = view.stop();
    assert_eq!(stats.refused, 2, "{stats:?}");
}
