//! The VRPN wire format: cookie, message header, system messages
//! (sender/type/UDP descriptions), the UDP connection request and
//! `vrpn_Tracker Pos_Quat` reports. Pure functions, no sockets.
//!
//! Layout, as `vrpn_Connection.C` writes and reads it:
//!
//! - Cookie, 24 bytes: the 16-byte magic `vrpn: ver. 07.35`, two spaces, the
//!   ASCII digit of the log mode the sender asks of the remote side
//!   (`'0'` = none), then NULs. A receiver compares through the last `.`
//!   (any `07.xx` minor interoperates) and accepts log modes 0 to 3.
//! - Header, 24 bytes, big-endian: `u32` length (header + payload, without
//!   the padding), `u32` seconds, `u32` microseconds (the sender's wall
//!   clock), `i32` sender id, `i32` type id, `u32` sequence number. The
//!   payload follows, NUL-padded to a multiple of 8 bytes.
//! - Negative type ids are system messages: −1 sender description, −2 type
//!   description (the header's sender field is the id described; the payload
//!   is a big-endian `u32` name length counting its NUL, then the name and
//!   the NUL), −3 UDP description (sender field = UDP port, payload = the
//!   host's dotted IP and a NUL), −4 log description, −5 disconnect.

use std::time::{SystemTime, UNIX_EPOCH};

/// The magic this side writes: VRPN 07.35.
pub const MAGIC: &[u8; 16] = b"vrpn: ver. 07.35";
/// Length of the cookie exchanged first on every TCP connection.
pub const COOKIE_LEN: usize = 24;
/// Length of a message header (five 32-bit words, the sequence number in the
/// sixth word that aligns the header to 8 bytes).
pub const HEADER_LEN: usize = 24;
/// Payloads are padded with NULs to a multiple of this.
pub const ALIGN: usize = 8;
/// The largest payload accepted: the reference's TCP receive buffer
/// (`vrpn_CONNECTION_TCP_BUFLEN`). A longer length means a broken stream.
pub const MAX_PAYLOAD_LEN: usize = 64_000;
/// The largest datagram the reference sends (`vrpn_CONNECTION_UDP_BUFLEN`).
pub const MAX_DATAGRAM_LEN: usize = 1472;
/// Names (senders, types) are at most this long including their NUL
/// (`vrpn_CNAME`); a description payload is at most this long.
pub const CNAME_LEN: usize = 100;
/// The longest host text (with its NUL) a UDP description may carry (the
/// reference copies it into a 1000-byte buffer).
pub const MAX_HOST_LEN: usize = 1000;
/// The well-known VRPN port, TCP and UDP.
pub const DEFAULT_PORT: u16 = 3883;

/// System type id: sender description.
pub const SENDER_DESCRIPTION: i32 = -1;
/// System type id: type description.
pub const TYPE_DESCRIPTION: i32 = -2;
/// System type id: UDP description (where to send lossy messages).
pub const UDP_DESCRIPTION: i32 = -3;
/// System type id: log description (remote logging request).
pub const LOG_DESCRIPTION: i32 = -4;
/// System type id: disconnect (forget the other side's ids).
pub const DISCONNECT_MESSAGE: i32 = -5;

/// The sender every VRPN connection registers first.
pub const CONTROL_SENDER: &str = "VRPN Control";
/// The type name of a tracker pose report.
pub const POS_QUAT_TYPE: &str = "vrpn_Tracker Pos_Quat";
/// The type name of a client's liveness request.
pub const PING_TYPE: &str = "vrpn_Base ping_message";
/// The type name of a server's answer to a ping.
pub const PONG_TYPE: &str = "vrpn_Base pong_message";
/// Payload length of a `Pos_Quat` report (`!ii3d4d`).
pub const POS_QUAT_LEN: usize = 64;

/// Why bytes could not be decoded or a value not encoded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CodecError {
    /// Fewer bytes than the item needs (a stream waits for more).
    #[error("truncated: need {need} bytes, have {have}")]
    Truncated {
        /// Bytes the item needs.
        need: usize,
        /// Bytes available.
        have: usize,
    },
    /// The cookie's magic is not a VRPN 07.xx one.
    #[error("not a VRPN 07.xx cookie: {0:?}")]
    BadCookie(String),
    /// The cookie's log-mode digit is outside 0..=3.
    #[error("cookie log mode {0:?} is not 0 to 3")]
    BadLogMode(char),
    /// A header length shorter than the header or longer than
    /// [`MAX_PAYLOAD_LEN`] allows: the stream's framing is lost.
    #[error("message length {0} out of bounds")]
    BadLength(u32),
    /// A payload of the wrong size or content for its type.
    #[error("bad {what} payload ({len} bytes)")]
    BadPayload {
        /// The message kind.
        what: &'static str,
        /// Its payload length.
        len: usize,
    },
    /// A name too long for a description (`vrpn_CNAME`).
    #[error("name of {0} bytes is too long for a VRPN description")]
    NameTooLong(usize),
    /// A malformed UDP connection request.
    #[error("bad connection request: {0}")]
    BadRequest(String),
}

/// The receiver's view of a cookie.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Cookie {
    /// The version text after `vrpn: ver. `, e.g. `07.35`.
    pub version: String,
    /// The log mode the peer asks of us (bit 0 incoming, bit 1 outgoing).
    pub log_mode: u8,
    /// Whether the minor version equals ours (a difference still connects).
    pub exact: bool,
}

/// Writes the cookie asking the remote side for `log_mode` (0 = no logging).
pub fn encode_cookie(log_mode: u8) -> [u8; COOKIE_LEN] {
    let mut out = [0u8; COOKIE_LEN];
    out[..16].copy_from_slice(MAGIC);
    out[16] = b' ';
    out[17] = b' ';
    out[18] = b'0' + (log_mode & 3);
    out
}

/// Checks a received cookie as the reference does: the text through its
/// last `.` must equal ours (so any `07.xx` passes), and the log-mode digit
/// must be 0 to 3.
pub fn decode_cookie(buf: &[u8]) -> Result<Cookie, CodecError> {
    if buf.len() < COOKIE_LEN {
        return Err(CodecError::Truncated {
            need: COOKIE_LEN,
            have: buf.len(),
        });
    }
    let buf = &buf[..COOKIE_LEN];
    let text_end = buf.iter().position(|&b| b == 0).unwrap_or(COOKIE_LEN);
    let text = &buf[..text_end];
    let shown = String::from_utf8_lossy(text).into_owned();
    // Our magic as a C string: 16 characters and a NUL.
    let mut ours = [0u8; 17];
    ours[..16].copy_from_slice(MAGIC);
    let cmp_len = match text.iter().rposition(|&b| b == b'.') {
        Some(dot) => dot + 1,
        None => MAGIC.len(),
    };
    if cmp_len > ours.len() || !c_prefix_eq(buf, &ours, cmp_len) {
        return Err(CodecError::BadCookie(shown));
    }
    let digit = buf[MAGIC.len() + 2];
    let log_mode = digit.wrapping_sub(b'0');
    if log_mode > 3 {
        return Err(CodecError::BadLogMode(char::from(digit)));
    }
    let exact = c_prefix_eq(buf, &ours, MAGIC.len());
    let version = String::from_utf8_lossy(&buf[11..MAGIC.len()])
        .trim_end_matches('\0')
        .to_string();
    Ok(Cookie {
        version,
        log_mode,
        exact,
    })
}

/// `strncmp(a, b, n) == 0` for two NUL-padded byte strings.
fn c_prefix_eq(a: &[u8], b: &[u8], n: usize) -> bool {
    for i in 0..n {
        let x = a.get(i).copied().unwrap_or(0);
        let y = b.get(i).copied().unwrap_or(0);
        if x != y {
            return false;
        }
        if x == 0 {
            return true;
        }
    }
    true
}

/// A header's wall-clock time (the sender's clock: never use it for
/// staleness).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WireTime {
    /// Seconds since the Unix epoch.
    pub sec: u32,
    /// Microseconds.
    pub usec: u32,
}

impl WireTime {
    /// This machine's wall clock, as a VRPN sender stamps a message.
    pub fn now() -> Self {
        let d = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .unwrap_or_default();
        Self {
            sec: d.as_secs() as u32,
            usec: d.subsec_micros(),
        }
    }
}

/// A decoded message header.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Header {
    /// Length field: header plus payload, without padding.
    pub length: u32,
    /// The sender's wall-clock time.
    pub time: WireTime,
    /// Sender id, in the sending side's numbering (or, for a UDP
    /// description, the UDP port).
    pub sender: i32,
    /// Type id, in the sending side's numbering; negative = system message.
    pub msg_type: i32,
    /// Per-channel sequence number.
    pub sequence: u32,
}

/// Rounds a payload length up to the 8-byte alignment.
pub fn padded_len(len: usize) -> usize {
    len.div_ceil(ALIGN) * ALIGN
}

impl Header {
    /// Decodes and bounds-checks the first [`HEADER_LEN`] bytes of `buf`.
    pub fn decode(buf: &[u8]) -> Result<Header, CodecError> {
        if buf.len() < HEADER_LEN {
            return Err(CodecError::Truncated {
                need: HEADER_LEN,
                have: buf.len(),
            });
        }
        let w = |i: usize| u32::from_be_bytes([buf[i], buf[i + 1], buf[i + 2], buf[i + 3]]);
        let length = w(0);
        let h = Header {
            length,
            time: WireTime {
                sec: w(4),
                usec: w(8),
            },
            sender: w(12) as i32,
            msg_type: w(16) as i32,
            sequence: w(20),
        };
        let len = length as usize;
        if len < HEADER_LEN || padded_len(len - HEADER_LEN) > MAX_PAYLOAD_LEN {
            return Err(CodecError::BadLength(length));
        }
        Ok(h)
    }

    /// Payload length without padding.
    pub fn payload_len(&self) -> usize {
        (self.length as usize).saturating_sub(HEADER_LEN)
    }

    /// Bytes the whole message takes on the wire, padding included.
    pub fn wire_len(&self) -> usize {
        HEADER_LEN + padded_len(self.payload_len())
    }

    /// The 24 header bytes.
    pub fn encode(&self) -> [u8; HEADER_LEN] {
        let mut out = [0u8; HEADER_LEN];
        let words = [
            self.length,
            self.time.sec,
            self.time.usec,
            self.sender as u32,
            self.msg_type as u32,
            self.sequence,
        ];
        for (chunk, w) in out.chunks_exact_mut(4).zip(words) {
            chunk.copy_from_slice(&w.to_be_bytes());
        }
        out
    }
}

/// One message, payload without padding.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Message {
    /// Its header.
    pub header: Header,
    /// Its payload (padding removed).
    pub payload: Vec<u8>,
}

impl Message {
    /// The message as a [`MessageRef`] borrowing its payload.
    pub fn view(&self) -> MessageRef<'_> {
        MessageRef {
            header: self.header,
            payload: &self.payload,
        }
    }
}

/// One message whose payload (padding removed) borrows the bytes it was
/// decoded from: decoding it copies nothing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MessageRef<'a> {
    /// Its header.
    pub header: Header,
    /// Its payload (padding removed).
    pub payload: &'a [u8],
}

impl MessageRef<'_> {
    /// An owned copy of the message.
    pub fn to_message(&self) -> Message {
        Message {
            header: self.header,
            payload: self.payload.to_vec(),
        }
    }
}

impl<'a> From<&'a Message> for MessageRef<'a> {
    fn from(m: &'a Message) -> Self {
        m.view()
    }
}

/// Appends one message (header, payload, NUL padding) to `out`.
pub fn encode_message(
    out: &mut Vec<u8>,
    time: WireTime,
    sender: i32,
    msg_type: i32,
    sequence: u32,
    payload: &[u8],
) -> Result<(), CodecError> {
    if padded_len(payload.len()) > MAX_PAYLOAD_LEN {
        return Err(CodecError::BadPayload {
            what: "oversized",
            len: payload.len(),
        });
    }
    let header = Header {
        length: (HEADER_LEN + payload.len()) as u32,
        time,
        sender,
        msg_type,
        sequence,
    };
    out.extend_from_slice(&header.encode());
    out.extend_from_slice(payload);
    out.resize(out.len() + padded_len(payload.len()) - payload.len(), 0);
    Ok(())
}

/// Decodes the message at the start of `buf`; returns it and the bytes it
/// took (padding included). [`CodecError::Truncated`] if `buf` ends early.
pub fn decode_message(buf: &[u8]) -> Result<(Message, usize), CodecError> {
    decode_message_ref(buf).map(|(m, used)| (m.to_message(), used))
}

/// [`decode_message`] without the copy: the message's payload borrows
/// `buf`.
pub fn decode_message_ref(buf: &[u8]) -> Result<(MessageRef<'_>, usize), CodecError> {
    let header = Header::decode(buf)?;
    let wire = header.wire_len();
    if buf.len() < wire {
        return Err(CodecError::Truncated {
            need: wire,
            have: buf.len(),
        });
    }
    let payload = &buf[HEADER_LEN..HEADER_LEN + header.payload_len()];
    Ok((MessageRef { header, payload }, wire))
}

/// The payload of a sender (−1) or type (−2) description of `name`.
pub fn name_description_payload(name: &str) -> Result<Vec<u8>, CodecError> {
    let len = name.len() + 1;
    if name.as_bytes().contains(&0) || 4 + len > CNAME_LEN {
        return Err(CodecError::NameTooLong(name.len()));
    }
    let mut p = Vec::with_capacity(4 + len);
    p.extend_from_slice(&(len as u32).to_be_bytes());
    p.extend_from_slice(name.as_bytes());
    p.push(0);
    Ok(p)
}

/// Appends a sender (`kind` = [`SENDER_DESCRIPTION`]) or type
/// ([`TYPE_DESCRIPTION`]) description: `id` goes in the header's sender field.
pub fn encode_name_description(
    out: &mut Vec<u8>,
    kind: i32,
    id: i32,
    name: &str,
    time: WireTime,
    sequence: u32,
) -> Result<(), CodecError> {
    let payload = name_description_payload(name)?;
    encode_message(out, time, id, kind, sequence, &payload)
}

/// Decodes the name in a sender or type description payload, with the
/// reference's bound (payload at most [`CNAME_LEN`]) and a check it skips
/// (the length word must fit in the payload).
pub fn decode_name_description(payload: &[u8]) -> Result<String, CodecError> {
    let bad = CodecError::BadPayload {
        what: "description",
        len: payload.len(),
    };
    if payload.len() < 4 || payload.len() > CNAME_LEN {
        return Err(bad);
    }
    let n = u32::from_be_bytes([payload[0], payload[1], payload[2], payload[3]]) as usize;
    let body = payload.get(4..4 + n).ok_or(bad.clone())?;
    let end = body.iter().position(|&b| b == 0).unwrap_or(body.len());
    String::from_utf8(body[..end].to_vec()).map_err(|_| bad)
}

/// Appends a UDP description: "send your lossy messages to `host`:`port`".
pub fn encode_udp_description(
    out: &mut Vec<u8>,
    host: &str,
    port: u16,
    time: WireTime,
    sequence: u32,
) -> Result<(), CodecError> {
    if host.len() + 1 > MAX_HOST_LEN || host.as_bytes().contains(&0) {
        return Err(CodecError::NameTooLong(host.len()));
    }
    let mut payload = host.as_bytes().to_vec();
    payload.push(0);
    encode_message(
        out,
        time,
        i32::from(port),
        UDP_DESCRIPTION,
        sequence,
        &payload,
    )
}

/// Decodes a UDP description message (a [`Message`] by reference or a
/// [`MessageRef`]) into host and port.
pub fn decode_udp_description<'a>(
    msg: impl Into<MessageRef<'a>>,
) -> Result<(String, u16), CodecError> {
    let msg = msg.into();
    let bad = CodecError::BadPayload {
        what: "UDP description",
        len: msg.payload.len(),
    };
    let port = u16::try_from(msg.header.sender).map_err(|_| bad.clone())?;
    let end = msg
        .payload
        .iter()
        .position(|&b| b == 0)
        .ok_or(bad.clone())?;
    let host = String::from_utf8(msg.payload[..end].to_vec()).map_err(|_| bad.clone())?;
    if host.is_empty() || port == 0 {
        return Err(bad);
    }
    Ok((host, port))
}

/// The datagram a plain `host:port` client sends to the server's UDP port:
/// "`ip` `tcp_port`" and a NUL, asking to be called back over TCP.
pub fn encode_connection_request(ip: &str, tcp_port: u16) -> Vec<u8> {
    let mut out = format!("{ip} {tcp_port}").into_bytes();
    out.push(0);
    out
}

/// Parses a connection request as the reference server checks it: a host of
/// letters, digits and dots, a space, a port of at least 1024.
pub fn decode_connection_request(buf: &[u8]) -> Result<(String, u16), CodecError> {
    let end = buf
        .iter()
        .position(|&b| b == 0)
        .unwrap_or(buf.len())
        .min(199);
    let text =
        std::str::from_utf8(&buf[..end]).map_err(|_| CodecError::BadRequest("not text".into()))?;
    let mut parts = text.split_ascii_whitespace();
    let (Some(host), Some(port)) = (parts.next(), parts.next()) else {
        return Err(CodecError::BadRequest(format!(
            "{text:?}: want \"HOST PORT\""
        )));
    };
    if !host.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'.') {
        return Err(CodecError::BadRequest(format!("bad host {host:?}")));
    }
    let port: u16 = port
        .parse()
        .map_err(|_| CodecError::BadRequest(format!("bad port {port:?}")))?;
    if port < 1024 {
        return Err(CodecError::BadRequest(format!("port {port} below 1024")));
    }
    Ok((host.to_string(), port))
}

/// A `vrpn_Tracker Pos_Quat` report.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PosQuat {
    /// Sensor index within the tracker (rigid bodies: 0).
    pub sensor: i32,
    /// Position, in the tracker's units and frame (mocap systems: m).
    pub position: [f64; 3],
    /// Orientation quaternion (x, y, z, w).
    pub quat_xyzw: [f64; 4],
}

impl PosQuat {
    /// The 64-byte payload: sensor, sensor again as padding (as the
    /// reference writes it), xyz, quaternion xyzw; all big-endian.
    pub fn encode(&self) -> [u8; POS_QUAT_LEN] {
        let mut out = [0u8; POS_QUAT_LEN];
        out[0..4].copy_from_slice(&self.sensor.to_be_bytes());
        out[4..8].copy_from_slice(&self.sensor.to_be_bytes());
        let values = self.position.iter().chain(self.quat_xyzw.iter());
        for (chunk, v) in out[8..].chunks_exact_mut(8).zip(values) {
            chunk.copy_from_slice(&v.to_be_bytes());
        }
        out
    }

    /// Decodes a payload, which must be exactly 64 bytes (as the reference
    /// client requires); the padding word is ignored.
    pub fn decode(payload: &[u8]) -> Result<PosQuat, CodecError> {
        if payload.len() != POS_QUAT_LEN {
            return Err(CodecError::BadPayload {
                what: "Pos_Quat",
                len: payload.len(),
            });
        }
        let f = |i: usize| {
            let mut b = [0u8; 8];
            b.copy_from_slice(&payload[8 + 8 * i..16 + 8 * i]);
            f64::from_be_bytes(b)
        };
        Ok(PosQuat {
            sensor: i32::from_be_bytes([payload[0], payload[1], payload[2], payload[3]]),
            position: [f(0), f(1), f(2)],
            quat_xyzw: [f(3), f(4), f(5), f(6)],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cookie_bytes_as_write_vrpn_cookie_makes_them() {
        // snprintf("%.16s  %c", MAGIC, '0' + mode) into a zeroed buffer, 24 sent.
        let c = encode_cookie(0);
        let mut want = b"vrpn: ver. 07.35  0".to_vec();
        want.resize(24, 0);
        assert_eq!(c.to_vec(), want);
        assert_eq!(encode_cookie(2)[18], b'2');
    }

    #[test]
    fn cookie_check_accepts_any_07_minor_and_rejects_others() {
        let mut other = *b"vrpn: ver. 07.38  0\0\0\0\0\0";
        let c = decode_cookie(&other).unwrap();
        assert_eq!(
            c,
            Cookie {
                version: "07.38".into(),
                log_mode: 0,
                exact: false
            }
        );
        let c = decode_cookie(&encode_cookie(3)).unwrap();
        assert!(c.exact);
        assert_eq!(c.log_mode, 3);
        assert_eq!(c.version, "07.35");
        other[18] = b'4';
        assert_eq!(decode_cookie(&other), Err(CodecError::BadLogMode('4')));
        let old = *b"vrpn: ver. 06.01  0\0\0\0\0\0";
        assert!(matches!(decode_cookie(&old), Err(CodecError::BadCookie(_))));
        let http = *b"GET / HTTP/1.1\r\nHost: a\r\n";
        assert!(matches!(
            decode_cookie(&http[..24]),
            Err(CodecError::BadCookie(_))
        ));
        assert!(matches!(
            decode_cookie(&[0u8; 10]),
            Err(CodecError::Truncated { .. })
        ));
    }

    #[test]
    fn header_and_padding_byte_for_byte() {
        // marshall_message: htonl(24 + len), sec, usec, sender, type, seq,
        // payload, NULs to a multiple of 8.
        let mut out = Vec::new();
        let t = WireTime {
            sec: 0x0102_0304,
            usec: 0x0005_0607,
        };
        encode_message(&mut out, t, 1, 4, 7, b"abc").unwrap();
        let want: Vec<u8> = vec![
            0, 0, 0, 27, 1, 2, 3, 4, 0, 5, 6, 7, 0, 0, 0, 1, 0, 0, 0, 4, 0, 0, 0, 7, b'a', b'b',
            b'c', 0, 0, 0, 0, 0,
        ];
        assert_eq!(out, want);
        let (m, used) = decode_message(&out).unwrap();
        assert_eq!(used, 32);
        assert_eq!(m.payload, b"abc");
        let (r, used_ref) = decode_message_ref(&out).unwrap();
        assert_eq!((r, used_ref), (m.view(), used));
        assert_eq!(r.to_message(), m);
        assert_eq!(m.header.sender, 1);
        assert_eq!(m.header.msg_type, 4);
        assert_eq!(m.header.sequence, 7);
        assert_eq!(m.header.time, t);
        // An empty payload is a bare header.
        out.clear();
        encode_message(&mut out, t, 0, 2, 0, &[]).unwrap();
        assert_eq!(out.len(), 24);
        assert_eq!(&out[..4], &[0, 0, 0, 24]);
    }

    #[test]
    fn header_lengths_are_bounded() {
        let mut h = [0u8; 24];
        h[3] = 23;
        assert_eq!(Header::decode(&h), Err(CodecError::BadLength(23)));
        h[..4].copy_from_slice(&((24 + 64_001) as u32).to_be_bytes());
        assert!(matches!(Header::decode(&h), Err(CodecError::BadLength(_))));
        h[..4].copy_from_slice(&((24 + 64_000) as u32).to_be_bytes());
        assert!(Header::decode(&h).is_ok());
        h[..4].copy_from_slice(&u32::MAX.to_be_bytes());
        assert!(matches!(Header::decode(&h), Err(CodecError::BadLength(_))));
    }

    #[test]
    fn sender_description_byte_for_byte() {
        // pack_sender_description: sender field = id, type -1, payload
        // htonl(strlen + 1) then the name and its NUL.
        let mut out = Vec::new();
        let t = WireTime { sec: 10, usec: 20 };
        encode_name_description(&mut out, SENDER_DESCRIPTION, 1, "body", t, 3).unwrap();
        let want: Vec<u8> = vec![
            0, 0, 0, 33, 0, 0, 0, 10, 0, 0, 0, 20, 0, 0, 0, 1, 0xff, 0xff, 0xff, 0xff, 0, 0, 0, 3,
            0, 0, 0, 5, b'b', b'o', b'd', b'y', 0, 0, 0, 0, 0, 0, 0, 0,
        ];
        assert_eq!(out, want);
        let (m, _) = decode_message(&out).unwrap();
        assert_eq!(m.header.msg_type, SENDER_DESCRIPTION);
        assert_eq!(decode_name_description(&m.payload).unwrap(), "body");
        // Type description: type -2.
        out.clear();
        encode_name_description(&mut out, TYPE_DESCRIPTION, 4, POS_QUAT_TYPE, t, 0).unwrap();
        assert_eq!(&out[16..20], &[0xff, 0xff, 0xff, 0xfe]);
        assert_eq!(&out[24..28], &[0, 0, 0, 22]);
        assert_eq!(&out[28..49], POS_QUAT_TYPE.as_bytes());
        assert_eq!(out[49], 0);
        assert_eq!(out.len(), 24 + 32);
    }

    #[test]
    fn descriptions_reject_bad_payloads() {
        assert!(name_description_payload(&"x".repeat(95)).is_ok());
        assert_eq!(
            name_description_payload(&"x".repeat(96)),
            Err(CodecError::NameTooLong(96))
        );
        assert!(decode_name_description(&[0, 0, 0]).is_err());
        assert!(decode_name_description(&[0, 0, 0, 9, b'a', 0]).is_err());
        assert!(decode_name_description(&[0u8; 101]).is_err());
        assert_eq!(
            decode_name_description(&[0, 0, 0, 2, b'a', 0]).unwrap(),
            "a"
        );
    }

    #[test]
    fn udp_description_byte_for_byte() {
        // pack_udp_description: sender field = port, type -3, "ip\0".
        let mut out = Vec::new();
        encode_udp_description(&mut out, "10.0.0.2", 40000, WireTime::default(), 0).unwrap();
        let mut want: Vec<u8> = vec![0, 0, 0, 33, 0, 0, 0, 0, 0, 0, 0, 0];
        want.extend_from_slice(&40000u32.to_be_bytes());
        want.extend_from_slice(&[0xff, 0xff, 0xff, 0xfd, 0, 0, 0, 0]);
        want.extend_from_slice(b"10.0.0.2\0");
        want.resize(40, 0);
        assert_eq!(out, want);
        let (m, _) = decode_message(&out).unwrap();
        assert_eq!(
            decode_udp_description(&m).unwrap(),
            ("10.0.0.2".to_string(), 40000)
        );
        assert_eq!(decode_udp_description(m.view()), decode_udp_description(&m));
    }

    #[test]
    fn connection_request_as_the_server_checks_it() {
        assert_eq!(
            encode_connection_request("192.168.1.7", 45123),
            b"192.168.1.7 45123\0"
        );
        assert_eq!(
            decode_connection_request(b"192.168.1.7 45123\0").unwrap(),
            ("192.168.1.7".to_string(), 45123)
        );
        assert!(decode_connection_request(b"10.0.0.1 80\0").is_err());
        assert!(decode_connection_request(b"bad;host 4000\0").is_err());
        assert!(decode_connection_request(b"justonefield\0").is_err());
        assert!(decode_connection_request(&[0xff, 0xfe, 0x20, 0x31]).is_err());
    }

    #[test]
    fn pos_quat_byte_for_byte() {
        // encode_to: sensor, sensor (padding), pos[3], quat[4], htond each.
        let r = PosQuat {
            sensor: 2,
            position: [1.0, -2.0, 0.5],
            quat_xyzw: [0.0, 0.0, 0.0, 1.0],
        };
        let b = r.encode();
        let mut want = vec![0, 0, 0, 2, 0, 0, 0, 2];
        want.extend_from_slice(&[0x3f, 0xf0, 0, 0, 0, 0, 0, 0]); // 1.0
        want.extend_from_slice(&[0xc0, 0x00, 0, 0, 0, 0, 0, 0]); // -2.0
        want.extend_from_slice(&[0x3f, 0xe0, 0, 0, 0, 0, 0, 0]); // 0.5
        want.extend_from_slice(&[0; 24]);
        want.extend_from_slice(&[0x3f, 0xf0, 0, 0, 0, 0, 0, 0]); // w = 1.0
        assert_eq!(b.to_vec(), want);
        assert_eq!(PosQuat::decode(&b).unwrap(), r);
        assert!(PosQuat::decode(&b[..63]).is_err());
        assert!(PosQuat::decode(&[0u8; 72]).is_err());
    }
}
