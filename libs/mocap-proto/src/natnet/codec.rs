//! The NatNet packet codec: pure functions from bytes to values and back.

use std::net::Ipv4Addr;

/// `NAT_CONNECT`: a client asks for the server's description.
pub const NAT_CONNECT: u16 = 0;
/// `NAT_SERVERINFO`: the server's description (answer to `NAT_CONNECT`).
pub const NAT_SERVERINFO: u16 = 1;
/// `NAT_REQUEST`: a text command.
pub const NAT_REQUEST: u16 = 2;
/// `NAT_RESPONSE`: the answer to a text command.
pub const NAT_RESPONSE: u16 = 3;
/// `NAT_REQUEST_MODELDEF`: a client asks for the data descriptions.
pub const NAT_REQUEST_MODELDEF: u16 = 4;
/// `NAT_MODELDEF`: the data descriptions (model definitions).
pub const NAT_MODELDEF: u16 = 5;
/// `NAT_REQUEST_FRAMEOFDATA`: a client asks for one frame.
pub const NAT_REQUEST_FRAMEOFDATA: u16 = 6;
/// `NAT_FRAMEOFDATA`: one frame of motion-capture data.
pub const NAT_FRAMEOFDATA: u16 = 7;
/// `NAT_MESSAGESTRING`: a text message from the server.
pub const NAT_MESSAGESTRING: u16 = 8;
/// `NAT_DISCONNECT`: a client leaves.
pub const NAT_DISCONNECT: u16 = 9;
/// `NAT_KEEPALIVE`: a unicast client is still there.
pub const NAT_KEEPALIVE: u16 = 10;
/// `NAT_UNRECOGNIZED_REQUEST`: the server did not understand a request.
pub const NAT_UNRECOGNIZED_REQUEST: u16 = 100;

/// Length of the fixed application-name field (`MAX_NAMELENGTH`).
pub const NAME_LEN: usize = 256;
/// Size of `sSender`: name, application version, NatNet version.
pub const SENDER_LEN: usize = NAME_LEN + 8;
/// Size of the packed `sSender_Server` that NatNet 3.0+ servers send.
pub const SERVER_INFO_LEN: usize = SENDER_LEN + 8 + 2 + 1 + 4;
/// Size of the `NAT_CONNECT` payload the 4.x SDK sends: `sSender`,
/// `sConnectionOptions` (bool + 4-byte bitstream version) and 4 spare bytes.
pub const CONNECT_LEN: usize = SENDER_LEN + 5 + 4;

/// Description type ids in `NAT_MODELDEF`.
const DESC_MARKER_SET: i32 = 0;
const DESC_RIGID_BODY: i32 = 1;
const DESC_SKELETON: i32 = 2;
const DESC_FORCE_PLATE: i32 = 3;
const DESC_DEVICE: i32 = 4;
const DESC_CAMERA: i32 = 5;
const DESC_ASSET: i32 = 6;

/// Frame params bit: Motive is recording.
pub const FRAME_RECORDING: i16 = 0x01;
/// Frame params bit: the list of tracked models changed (ask for the model
/// definitions again).
pub const FRAME_MODELS_CHANGED: i16 = 0x02;
/// Rigid-body params bit: the body was tracked in this frame.
pub const RIGID_BODY_TRACKED: i16 = 0x01;

/// A NatNet (bitstream) version, `[major, minor, build, revision]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Version(pub [u8; 4]);

impl Version {
    /// NatNet 3.0.
    pub const V3_0: Version = Version([3, 0, 0, 0]);
    /// NatNet 3.1.
    pub const V3_1: Version = Version([3, 1, 0, 0]);
    /// NatNet 4.0.
    pub const V4_0: Version = Version([4, 0, 0, 0]);
    /// NatNet 4.1.
    pub const V4_1: Version = Version([4, 1, 0, 0]);

    /// Major version.
    pub fn major(self) -> u8 {
        self.0[0]
    }

    /// Minor version.
    pub fn minor(self) -> u8 {
        self.0[1]
    }

    /// Whether this codec decodes frames and model definitions of this
    /// version (3.0 and later).
    pub fn is_supported(self) -> bool {
        self.major() >= 3
    }

    /// 4.1 and later: byte counts before every frame section and data
    /// description, assets in frames, precision timestamps.
    fn has_sizes(self) -> bool {
        (self.major() == 4 && self.minor() > 0) || self.major() > 4
    }

    /// 4.0 and later: rigid-body descriptions name their markers.
    fn has_marker_names(self) -> bool {
        self.major() >= 4
    }

    /// 4.2 and later: rigid-body descriptions have more fields than this
    /// codec knows; the byte counts of 4.1+ let it skip them.
    fn after_4_1(self) -> bool {
        (self.major() == 4 && self.minor() > 1) || self.major() > 4
    }
}

impl std::fmt::Display for Version {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let [a, b, c, d] = self.0;
        write!(f, "{a}.{b}.{c}.{d}")
    }
}

/// The payload of `NAT_CONNECT` (`sSender` + `sConnectionOptions`).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ConnectRequest {
    /// Client application name.
    pub app_name: String,
    /// Client application version.
    pub app_version: [u8; 4],
    /// The client's NatNet version.
    pub natnet_version: [u8; 4],
    /// Ask for subscribed data only.
    pub subscribed_data_only: bool,
    /// Bitstream version the client asks the server to switch to; all zero
    /// keeps the server's current version.
    pub bitstream_version: [u8; 4],
}

/// Connection details NatNet 3.0+ servers append to their description.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ServerConnection {
    /// Ticks per second of the server's high-resolution clock.
    pub clock_frequency_hz: u64,
    /// The data port the server streams to.
    pub data_port: u16,
    /// Whether the server streams multicast.
    pub multicast: bool,
    /// The multicast group.
    pub multicast_group: Ipv4Addr,
}

/// The payload of `NAT_SERVERINFO` (`sSender_Server`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServerInfo {
    /// Server application name (e.g. "Motive").
    pub app_name: String,
    /// Server application version.
    pub app_version: [u8; 4],
    /// The NatNet version the server streams; selects the layouts.
    pub natnet_version: Version,
    /// Clock and connection details (NatNet 3.0+ servers).
    pub connection: Option<ServerConnection>,
}

/// One marker of a rigid-body description (NatNet 3.0+).
#[derive(Debug, Clone, PartialEq)]
pub struct RigidBodyMarker {
    /// Offset from the rigid body's pivot, m.
    pub offset_m: [f32; 3],
    /// Required active label (0 for passive markers).
    pub active_label: i32,
    /// Marker name (NatNet 4.0+; empty before).
    pub name: String,
}

/// A rigid-body data description.
#[derive(Debug, Clone, PartialEq)]
pub struct RigidBodyDescription {
    /// Rigid-body name.
    pub name: String,
    /// Streaming id (the id frames carry).
    pub id: i32,
    /// Parent id (-1 for none).
    pub parent_id: i32,
    /// Offset from the parent, m.
    pub offset_m: [f32; 3],
    /// Markers (NatNet 3.0+).
    pub markers: Vec<RigidBodyMarker>,
}

/// The decoded part of `NAT_MODELDEF`: rigid bodies; other descriptions are
/// skipped and counted.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ModelDefinitions {
    /// Rigid-body descriptions, in the order the server sent them.
    pub rigid_bodies: Vec<RigidBodyDescription>,
    /// Number of other descriptions (marker sets, skeletons, force plates,
    /// devices, cameras, assets) that were skipped.
    pub skipped: usize,
}

/// One rigid body in a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidBodyData {
    /// Streaming id.
    pub id: i32,
    /// Position, m, in the server's world frame.
    pub position_m: [f32; 3],
    /// Orientation quaternion (x, y, z, w).
    pub quat_xyzw: [f32; 4],
    /// Mean marker error, m.
    pub mean_error_m: f32,
    /// Params; bit 0 ([`RIGID_BODY_TRACKED`]) = tracking valid.
    pub params: i16,
}

impl RigidBodyData {
    /// Whether the body was tracked in this frame.
    pub fn tracked(&self) -> bool {
        self.params & RIGID_BODY_TRACKED != 0
    }
}

/// The decoded part of `NAT_FRAMEOFDATA`: rigid bodies and the suffix;
/// the other sections are skipped and counted.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FrameOfData {
    /// Server frame number.
    pub frame_number: i32,
    /// Rigid bodies.
    pub rigid_bodies: Vec<RigidBodyData>,
    /// Number of items in the sections that were skipped (marker sets,
    /// unlabeled markers, skeletons, assets, labeled markers, force plates,
    /// devices).
    pub skipped_items: usize,
    /// SMPTE timecode.
    pub timecode: u32,
    /// Timecode subframe.
    pub timecode_sub: u32,
    /// Server timestamp, s.
    pub timestamp_s: f64,
    /// Camera mid-exposure time, server clock ticks (0 when unavailable).
    pub camera_mid_exposure: u64,
    /// Time the camera data arrived, server clock ticks.
    pub camera_data_received: u64,
    /// Time the frame was sent, server clock ticks.
    pub transmit: u64,
    /// Precision timestamp (seconds, fractional seconds), NatNet 4.1+.
    pub precision_timestamp: Option<(u32, u32)>,
    /// Frame params ([`FRAME_RECORDING`], [`FRAME_MODELS_CHANGED`]).
    pub params: i16,
}

impl FrameOfData {
    /// System latency as the SDK computes it: transmit minus camera
    /// mid-exposure, divided by the server's clock frequency. `None` when
    /// the server gives no mid-exposure time (USB cameras, playback), no
    /// clock frequency, or the times are out of order.
    pub fn system_latency_s(&self, clock_frequency_hz: u64) -> Option<f64> {
        if self.camera_mid_exposure == 0 || clock_frequency_hz == 0 {
            return None;
        }
        let ticks = self.transmit.checked_sub(self.camera_mid_exposure)?;
        Some(ticks as f64 / clock_frequency_hz as f64)
    }
}

/// A decoded packet.
#[derive(Debug, Clone, PartialEq)]
pub enum Message {
    /// `NAT_CONNECT`.
    Connect(ConnectRequest),
    /// `NAT_SERVERINFO`.
    ServerInfo(ServerInfo),
    /// `NAT_REQUEST` with its command text.
    Request(String),
    /// `NAT_RESPONSE` with its raw payload (a 4-byte number or a string).
    Response(Vec<u8>),
    /// `NAT_REQUEST_MODELDEF`.
    RequestModelDef,
    /// `NAT_MODELDEF`.
    ModelDef(ModelDefinitions),
    /// `NAT_REQUEST_FRAMEOFDATA`.
    RequestFrameOfData,
    /// `NAT_FRAMEOFDATA`.
    FrameOfData(FrameOfData),
    /// `NAT_MESSAGESTRING`.
    MessageString(String),
    /// `NAT_DISCONNECT`.
    Disconnect,
    /// `NAT_KEEPALIVE`.
    KeepAlive,
    /// `NAT_UNRECOGNIZED_REQUEST`.
    UnrecognizedRequest,
}

/// Why a packet did not decode.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// The packet ended before a field.
    #[error("truncated: {need} more bytes needed at offset {at} of {len}")]
    Truncated {
        /// Offset of the field in the payload.
        at: usize,
        /// Bytes the field needs.
        need: usize,
        /// Payload length.
        len: usize,
    },
    /// The header's payload byte count exceeds the datagram.
    #[error("header says {declared} payload bytes, the datagram has {available}")]
    LengthBeyondDatagram {
        /// Payload byte count in the header.
        declared: usize,
        /// Payload bytes present.
        available: usize,
    },
    /// The message id is not NatNet's.
    #[error("unknown message id {0}")]
    UnknownMessage(u16),
    /// A count is negative or more than the remaining bytes could hold.
    #[error("bad count {count} at offset {at}")]
    BadCount {
        /// The count read.
        count: i64,
        /// Its offset in the payload.
        at: usize,
    },
    /// A string has no NUL terminator within the packet.
    #[error("unterminated string at offset {0}")]
    UnterminatedString(usize),
    /// A data description of an unknown type in a layout without byte
    /// counts (before 4.1), which cannot be skipped.
    #[error("unknown data description type {0}")]
    UnknownDescription(i32),
    /// The layout of this NatNet version is not supported (before 3.0).
    #[error("NatNet version {0} is not supported (3.0 and later are)")]
    UnsupportedVersion(Version),
}

/// Why a packet could not be encoded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum EncodeError {
    /// The payload does not fit the header's `u16` byte count.
    #[error("payload of {0} bytes exceeds 65535")]
    TooLarge(usize),
    /// The layout of this NatNet version is not supported (before 3.0).
    #[error("NatNet version {0} is not supported (3.0 and later are)")]
    UnsupportedVersion(Version),
}

/// Cursor over a payload; every read is bounds-checked.
struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
    /// Offset of `buf` in the whole payload, for error messages.
    base: usize,
}

impl<'a> Reader<'a> {
    fn new(buf: &'a [u8]) -> Self {
        Reader {
            buf,
            pos: 0,
            base: 0,
        }
    }

    fn remaining(&self) -> usize {
        self.buf.len() - self.pos
    }

    fn at(&self) -> usize {
        self.base + self.pos
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], DecodeError> {
        if self.remaining() < n {
            return Err(DecodeError::Truncated {
                at: self.at(),
                need: n,
                len: self.base + self.buf.len(),
            });
        }
        let s = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    fn array<const N: usize>(&mut self) -> Result<[u8; N], DecodeError> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N)?);
        Ok(a)
    }

    fn u8(&mut self) -> Result<u8, DecodeError> {
        Ok(self.array::<1>()?[0])
    }
    fn i16(&mut self) -> Result<i16, DecodeError> {
        Ok(i16::from_le_bytes(self.array()?))
    }
    fn u16(&mut self) -> Result<u16, DecodeError> {
        Ok(u16::from_le_bytes(self.array()?))
    }
    fn i32(&mut self) -> Result<i32, DecodeError> {
        Ok(i32::from_le_bytes(self.array()?))
    }
    fn u32(&mut self) -> Result<u32, DecodeError> {
        Ok(u32::from_le_bytes(self.array()?))
    }
    fn u64(&mut self) -> Result<u64, DecodeError> {
        Ok(u64::from_le_bytes(self.array()?))
    }
    fn f32(&mut self) -> Result<f32, DecodeError> {
        Ok(f32::from_le_bytes(self.array()?))
    }
    fn f64(&mut self) -> Result<f64, DecodeError> {
        Ok(f64::from_le_bytes(self.array()?))
    }
    fn vec3(&mut self) -> Result<[f32; 3], DecodeError> {
        Ok([self.f32()?, self.f32()?, self.f32()?])
    }

    /// A count of items of at least `min_item` bytes each: negative counts
    /// and counts the remaining bytes cannot hold are errors (so a garbage
    /// count never drives a long loop or a large allocation).
    fn count(&mut self, min_item: usize) -> Result<usize, DecodeError> {
        let at = self.at();
        let n = self.i32()?;
        let bad = DecodeError::BadCount {
            count: i64::from(n),
            at,
        };
        let n = usize::try_from(n).map_err(|_| bad.clone())?;
        if n.saturating_mul(min_item.max(1)) > self.remaining() {
            return Err(bad);
        }
        Ok(n)
    }

    /// A NUL-terminated string (lossy UTF-8).
    fn cstr(&mut self) -> Result<String, DecodeError> {
        let rest = &self.buf[self.pos..];
        let end = rest
            .iter()
            .position(|&b| b == 0)
            .ok_or(DecodeError::UnterminatedString(self.at()))?;
        let s = String::from_utf8_lossy(&rest[..end]).into_owned();
        self.pos += end + 1;
        Ok(s)
    }

    fn skip_cstr(&mut self) -> Result<(), DecodeError> {
        self.cstr().map(|_| ())
    }

    /// A fixed-size, NUL-padded string field.
    fn fixed_str(&mut self, n: usize) -> Result<String, DecodeError> {
        let raw = self.take(n)?;
        let end = raw.iter().position(|&b| b == 0).unwrap_or(raw.len());
        Ok(String::from_utf8_lossy(&raw[..end]).into_owned())
    }

    /// A sub-reader over the next `n` bytes (a 4.1 byte-counted block).
    fn block(&mut self, n: usize) -> Result<Reader<'a>, DecodeError> {
        let base = self.at();
        let buf = self.take(n)?;
        Ok(Reader { buf, pos: 0, base })
    }

    /// A 4.1 byte count (i32, never negative).
    fn size(&mut self) -> Result<usize, DecodeError> {
        let at = self.at();
        let n = self.i32()?;
        usize::try_from(n).map_err(|_| DecodeError::BadCount {
            count: i64::from(n),
            at,
        })
    }
}

/// Splits a datagram into message id and payload. The payload is the
/// header's byte count; extra bytes after it are ignored, a byte count
/// beyond the datagram is an error.
pub fn split_packet(datagram: &[u8]) -> Result<(u16, &[u8]), DecodeError> {
    let mut r = Reader::new(datagram);
    let id = r.u16()?;
    let n = usize::from(r.u16()?);
    let available = datagram.len() - 4;
    if n > available {
        return Err(DecodeError::LengthBeyondDatagram {
            declared: n,
            available,
        });
    }
    Ok((id, &datagram[4..4 + n]))
}

/// Decodes one datagram. `version` is the server's NatNet version (from
/// `NAT_SERVERINFO`); it selects the layout of model definitions and frames
/// and is not used for the other messages.
pub fn decode(datagram: &[u8], version: Version) -> Result<Message, DecodeError> {
    let (id, payload) = split_packet(datagram)?;
    let mut r = Reader::new(payload);
    let msg = match id {
        NAT_CONNECT => Message::Connect(decode_connect(&mut r)?),
        NAT_SERVERINFO => Message::ServerInfo(decode_server_info(&mut r)?),
        NAT_REQUEST => Message::Request(lenient_str(payload)),
        NAT_RESPONSE => Message::Response(payload.to_vec()),
        NAT_REQUEST_MODELDEF => Message::RequestModelDef,
        NAT_MODELDEF => {
            check_version(version)?;
            Message::ModelDef(decode_model_defs(&mut r, version)?)
        }
        NAT_REQUEST_FRAMEOFDATA => Message::RequestFrameOfData,
        NAT_FRAMEOFDATA => {
            let mut f = FrameOfData::default();
            decode_frame_into(payload, version, &mut f)?;
            Message::FrameOfData(f)
        }
        NAT_MESSAGESTRING => Message::MessageString(lenient_str(payload)),
        NAT_DISCONNECT => Message::Disconnect,
        NAT_KEEPALIVE => Message::KeepAlive,
        NAT_UNRECOGNIZED_REQUEST => Message::UnrecognizedRequest,
        other => return Err(DecodeError::UnknownMessage(other)),
    };
    Ok(msg)
}

/// Decodes the payload of a `NAT_FRAMEOFDATA` packet (as
/// [`split_packet`] gives it) into `frame`, as [`decode`] does, replacing
/// every field. The rigid bodies go into `frame`'s vector, which keeps its
/// capacity: a frame no larger than earlier ones allocates nothing. After an
/// error `frame` holds a partial decoding.
pub fn decode_frame_into(
    payload: &[u8],
    version: Version,
    frame: &mut FrameOfData,
) -> Result<(), DecodeError> {
    check_version(version)?;
    decode_frame(&mut Reader::new(payload), version, frame)
}

fn check_version(v: Version) -> Result<(), DecodeError> {
    if v.is_supported() {
        Ok(())
    } else {
        Err(DecodeError::UnsupportedVersion(v))
    }
}

/// Text up to the first NUL (or the whole payload).
fn lenient_str(payload: &[u8]) -> String {
    let end = payload
        .iter()
        .position(|&b| b == 0)
        .unwrap_or(payload.len());
    String::from_utf8_lossy(&payload[..end]).into_owned()
}

fn decode_connect(r: &mut Reader<'_>) -> Result<ConnectRequest, DecodeError> {
    // PacketClient 3.x sends an empty NAT_CONNECT; the 4.x SDK sends
    // sSender and sConnectionOptions.
    let mut c = ConnectRequest::default();
    if r.remaining() == 0 {
        return Ok(c);
    }
    c.app_name = r.fixed_str(NAME_LEN)?;
    c.app_version = r.array()?;
    c.natnet_version = r.array()?;
    if r.remaining() >= 5 {
        c.subscribed_data_only = r.u8()? != 0;
        c.bitstream_version = r.array()?;
    }
    Ok(c)
}

fn decode_server_info(r: &mut Reader<'_>) -> Result<ServerInfo, DecodeError> {
    let app_name = r.fixed_str(NAME_LEN)?;
    let app_version = r.array()?;
    let natnet_version = Version(r.array()?);
    let connection = if r.remaining() >= SERVER_INFO_LEN - SENDER_LEN {
        Some(ServerConnection {
            clock_frequency_hz: r.u64()?,
            data_port: r.u16()?,
            multicast: r.u8()? != 0,
            multicast_group: Ipv4Addr::from(r.array::<4>()?),
        })
    } else {
        None
    };
    Ok(ServerInfo {
        app_name,
        app_version,
        natnet_version,
        connection,
    })
}

// ---------------------------------------------------------------- model defs

fn decode_model_defs(r: &mut Reader<'_>, v: Version) -> Result<ModelDefinitions, DecodeError> {
    let n = r.count(4)?;
    let mut defs = ModelDefinitions::default();
    for _ in 0..n {
        let kind = r.i32()?;
        if v.has_sizes() {
            // 4.1+: every description carries its own byte count, so any
            // description (even of an unknown type) can be skipped.
            let size = r.size()?;
            let mut body = r.block(size)?;
            if kind == DESC_RIGID_BODY {
                defs.rigid_bodies.push(rigid_body_desc(&mut body, v)?);
            } else {
                defs.skipped += 1;
            }
            continue;
        }
        match kind {
            DESC_RIGID_BODY => defs.rigid_bodies.push(rigid_body_desc(r, v)?),
            DESC_MARKER_SET => skip_marker_set_desc(r)?,
            DESC_SKELETON => skip_skeleton_desc(r, v)?,
            DESC_FORCE_PLATE => skip_force_plate_desc(r)?,
            DESC_DEVICE => skip_device_desc(r)?,
            DESC_CAMERA => {
                r.skip_cstr()?;
                r.take(28)?;
            }
            DESC_ASSET => skip_asset_desc(r, v)?,
            other => return Err(DecodeError::UnknownDescription(other)),
        }
        if kind != DESC_RIGID_BODY {
            defs.skipped += 1;
        }
    }
    Ok(defs)
}

fn rigid_body_desc(r: &mut Reader<'_>, v: Version) -> Result<RigidBodyDescription, DecodeError> {
    let name = r.cstr()?;
    let id = r.i32()?;
    let parent_id = r.i32()?;
    let offset_m = r.vec3()?;
    let mut d = RigidBodyDescription {
        name,
        id,
        parent_id,
        offset_m,
        markers: Vec::new(),
    };
    if v.after_4_1() {
        // Later layouts add fields here; the 4.1+ byte count skips them.
        return Ok(d);
    }
    // Marker offsets (12 bytes each), then active labels (4 each), then
    // (4.0+) names.
    let n = r.count(16)?;
    let offsets = r.take(12 * n)?;
    let labels = r.take(4 * n)?;
    let mut off = Reader::new(offsets);
    let mut lab = Reader::new(labels);
    for _ in 0..n {
        let offset_m = off.vec3()?;
        let active_label = lab.i32()?;
        let name = if v.has_marker_names() {
            r.cstr()?
        } else {
            String::new()
        };
        d.markers.push(RigidBodyMarker {
            offset_m,
            active_label,
            name,
        });
    }
    Ok(d)
}

fn skip_marker_set_desc(r: &mut Reader<'_>) -> Result<(), DecodeError> {
    r.skip_cstr()?;
    let n = r.count(1)?;
    for _ in 0..n {
        r.skip_cstr()?;
    }
    Ok(())
}

fn skip_skeleton_desc(r: &mut Reader<'_>, v: Version) -> Result<(), DecodeError> {
    r.skip_cstr()?;
    r.i32()?;
    let n = r.count(1)?;
    for _ in 0..n {
        rigid_body_desc(r, v)?;
    }
    Ok(())
}

fn skip_force_plate_desc(r: &mut Reader<'_>) -> Result<(), DecodeError> {
    r.i32()?; // id
    r.skip_cstr()?; // serial number
    // width, length, origin (3), calibration matrix 12x12, corners 4x3,
    // plate type, channel data type
    r.take(4 * (2 + 3 + 144 + 12) + 8)?;
    let n = r.count(1)?;
    for _ in 0..n {
        r.skip_cstr()?;
    }
    Ok(())
}

fn skip_device_desc(r: &mut Reader<'_>) -> Result<(), DecodeError> {
    r.i32()?; // id
    r.skip_cstr()?; // name
    r.skip_cstr()?; // serial number
    r.take(8)?; // device type, channel data type
    let n = r.count(1)?;
    for _ in 0..n {
        r.skip_cstr()?;
    }
    Ok(())
}

fn skip_asset_desc(r: &mut Reader<'_>, v: Version) -> Result<(), DecodeError> {
    r.skip_cstr()?; // name
    r.take(8)?; // asset type, id
    let n = r.count(1)?;
    for _ in 0..n {
        rigid_body_desc(r, v)?;
    }
    let m = r.count(1)?;
    for _ in 0..m {
        // marker description: name, id, position, size, params
        r.skip_cstr()?;
        r.take(4 + 12 + 4 + 2)?;
    }
    Ok(())
}

// -------------------------------------------------------------------- frames

/// Size of a rigid body in a 3.0+ frame: id, position, quaternion, mean
/// error, params.
const RIGID_BODY_LEN: usize = 4 + 12 + 16 + 4 + 2;

fn decode_frame(r: &mut Reader<'_>, v: Version, f: &mut FrameOfData) -> Result<(), DecodeError> {
    let mut bodies = std::mem::take(&mut f.rigid_bodies);
    bodies.clear();
    *f = FrameOfData {
        rigid_bodies: bodies,
        ..FrameOfData::default()
    };
    f.frame_number = r.i32()?;

    // Marker sets: name, marker count, positions.
    f.skipped_items += section(r, v, 1, |r| {
        r.skip_cstr()?;
        let n = r.count(12)?;
        r.take(12 * n).map(|_| ())
    })?;
    // Legacy unlabeled ("other") markers: positions.
    f.skipped_items += section(r, v, 12, |r| r.take(12).map(|_| ()))?;
    // Rigid bodies.
    let bodies = &mut f.rigid_bodies;
    section_parse(r, v, RIGID_BODY_LEN, |r| {
        bodies.push(rigid_body_data(r)?);
        Ok(())
    })?;
    // Skeletons: id, bone count, bones (rigid bodies).
    f.skipped_items += section(r, v, 8, |r| {
        r.i32()?;
        let n = r.count(RIGID_BODY_LEN)?;
        r.take(RIGID_BODY_LEN * n).map(|_| ())
    })?;
    // Assets (4.1+): id, rigid bodies, markers.
    if v.has_sizes() {
        f.skipped_items += section(r, v, 12, |r| {
            r.i32()?;
            let n = r.count(RIGID_BODY_LEN)?;
            r.take(RIGID_BODY_LEN * n)?;
            let m = r.count(26)?;
            r.take(26 * m).map(|_| ())
        })?;
    }
    // Labeled markers: id, position, size, params, residual.
    f.skipped_items += section(r, v, 26, |r| r.take(26).map(|_| ()))?;
    // Force plates, then devices: id, channels of frame values.
    for _ in 0..2 {
        f.skipped_items += section(r, v, 8, |r| {
            r.i32()?;
            let channels = r.count(4)?;
            for _ in 0..channels {
                let n = r.count(4)?;
                r.take(4 * n)?;
            }
            Ok(())
        })?;
    }

    // Suffix.
    f.timecode = r.u32()?;
    f.timecode_sub = r.u32()?;
    f.timestamp_s = r.f64()?;
    f.camera_mid_exposure = r.u64()?;
    f.camera_data_received = r.u64()?;
    f.transmit = r.u64()?;
    // Precision timestamps: 4.1+ (PacketClient). NatNetClient.py 4.0 reads
    // them for 4.0 as well while PacketClient 4.0 does not: for 4.0 they
    // are taken when the rest of the payload has room for them and params.
    let precision = v.has_sizes() || (v.major() == 4 && r.remaining() >= 10);
    if precision {
        f.precision_timestamp = Some((r.u32()?, r.u32()?));
    }
    f.params = r.i16()?;
    // An end-of-data tag (i32 0) may follow; it is not needed.
    Ok(())
}

fn rigid_body_data(r: &mut Reader<'_>) -> Result<RigidBodyData, DecodeError> {
    Ok(RigidBodyData {
        id: r.i32()?,
        position_m: r.vec3()?,
        quat_xyzw: [r.f32()?, r.f32()?, r.f32()?, r.f32()?],
        mean_error_m: r.f32()?,
        params: r.i16()?,
    })
}

/// A frame section that is skipped: count, (4.1+) byte count, items. With a
/// byte count the section is skipped by it; without, item by item. Returns
/// the item count.
fn section(
    r: &mut Reader<'_>,
    v: Version,
    min_item: usize,
    mut skip_item: impl FnMut(&mut Reader<'_>) -> Result<(), DecodeError>,
) -> Result<usize, DecodeError> {
    let n = r.count(0)?;
    if v.has_sizes() {
        let size = r.size()?;
        r.take(size)?;
        return Ok(n);
    }
    if n.saturating_mul(min_item) > r.remaining() {
        return Err(DecodeError::BadCount {
            count: n as i64,
            at: r.at(),
        });
    }
    for _ in 0..n {
        skip_item(r)?;
    }
    Ok(n)
}

/// A frame section that is parsed: count, (4.1+) byte count, items. With a
/// byte count, the items are read from that block and the reader moves to
/// its end.
fn section_parse(
    r: &mut Reader<'_>,
    v: Version,
    min_item: usize,
    mut item: impl FnMut(&mut Reader<'_>) -> Result<(), DecodeError>,
) -> Result<(), DecodeError> {
    let at = r.at();
    let n = r.count(0)?;
    let bad = DecodeError::BadCount {
        count: n as i64,
        at,
    };
    if v.has_sizes() {
        let size = r.size()?;
        let mut block = r.block(size)?;
        if n.saturating_mul(min_item) > block.remaining() {
            return Err(bad);
        }
        for _ in 0..n {
            item(&mut block)?;
        }
        return Ok(());
    }
    if n.saturating_mul(min_item) > r.remaining() {
        return Err(bad);
    }
    for _ in 0..n {
        item(r)?;
    }
    Ok(())
}

// ------------------------------------------------------------------ encoders

/// Builds a packet from a message id and a payload.
pub fn packet(id: u16, payload: &[u8]) -> Result<Vec<u8>, EncodeError> {
    let n = u16::try_from(payload.len()).map_err(|_| EncodeError::TooLarge(payload.len()))?;
    let mut out = Vec::with_capacity(4 + payload.len());
    out.extend_from_slice(&id.to_le_bytes());
    out.extend_from_slice(&n.to_le_bytes());
    out.extend_from_slice(payload);
    Ok(out)
}

/// An empty packet (`NAT_REQUEST_MODELDEF`, `NAT_KEEPALIVE`,
/// `NAT_UNRECOGNIZED_REQUEST`, ...).
pub fn encode_empty(id: u16) -> Vec<u8> {
    empty_packet(id).to_vec()
}

/// [`encode_empty`] as an array: the message id and a zero byte count.
pub fn empty_packet(id: u16) -> [u8; 4] {
    let [a, b] = id.to_le_bytes();
    [a, b, 0, 0]
}

fn put_fixed_str(out: &mut Vec<u8>, s: &str, n: usize) {
    let bytes = s.as_bytes();
    let len = bytes.len().min(n - 1);
    out.extend_from_slice(&bytes[..len]);
    out.resize(out.len() + (n - len), 0);
}

fn put_cstr(out: &mut Vec<u8>, s: &str) {
    // An interior NUL would end the string early on the wire: cut there.
    let bytes = s.as_bytes();
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    out.extend_from_slice(&bytes[..end]);
    out.push(0);
}

fn put_f32s(out: &mut Vec<u8>, v: &[f32]) {
    for x in v {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

fn put_i32(out: &mut Vec<u8>, v: i32) {
    out.extend_from_slice(&v.to_le_bytes());
}

fn put_len(out: &mut Vec<u8>, n: usize) {
    put_i32(out, i32::try_from(n).unwrap_or(i32::MAX));
}

/// `NAT_CONNECT` as the 4.x SDK's PacketClient sends it: `sSender`,
/// `sConnectionOptions` and 4 spare bytes ([`CONNECT_LEN`] bytes).
pub fn encode_connect(c: &ConnectRequest) -> Vec<u8> {
    let mut p = Vec::with_capacity(CONNECT_LEN);
    put_fixed_str(&mut p, &c.app_name, NAME_LEN);
    p.extend_from_slice(&c.app_version);
    p.extend_from_slice(&c.natnet_version);
    p.push(u8::from(c.subscribed_data_only));
    p.extend_from_slice(&c.bitstream_version);
    p.extend_from_slice(&[0; 4]);
    // CONNECT_LEN < 65536: packet() cannot fail.
    packet(NAT_CONNECT, &p).unwrap_or_default()
}

/// `NAT_SERVERINFO` (packed `sSender_Server`; the connection tail only when
/// `connection` is given).
pub fn encode_server_info(s: &ServerInfo) -> Vec<u8> {
    let mut p = Vec::with_capacity(SERVER_INFO_LEN);
    put_fixed_str(&mut p, &s.app_name, NAME_LEN);
    p.extend_from_slice(&s.app_version);
    p.extend_from_slice(&s.natnet_version.0);
    if let Some(c) = s.connection {
        p.extend_from_slice(&c.clock_frequency_hz.to_le_bytes());
        p.extend_from_slice(&c.data_port.to_le_bytes());
        p.push(u8::from(c.multicast));
        p.extend_from_slice(&c.multicast_group.octets());
    }
    packet(NAT_SERVERINFO, &p).unwrap_or_default()
}

/// `NAT_MESSAGESTRING` with a NUL-terminated text.
pub fn encode_message_string(text: &str) -> Result<Vec<u8>, EncodeError> {
    let mut p = Vec::new();
    put_cstr(&mut p, text);
    packet(NAT_MESSAGESTRING, &p)
}

fn put_rigid_body_desc(out: &mut Vec<u8>, d: &RigidBodyDescription, v: Version) {
    put_cstr(out, &d.name);
    put_i32(out, d.id);
    put_i32(out, d.parent_id);
    put_f32s(out, &d.offset_m);
    put_len(out, d.markers.len());
    for m in &d.markers {
        put_f32s(out, &m.offset_m);
    }
    for m in &d.markers {
        put_i32(out, m.active_label);
    }
    if v.has_marker_names() {
        for m in &d.markers {
            put_cstr(out, &m.name);
        }
    }
}

/// `NAT_MODELDEF` with rigid-body descriptions, in the layout of `v`
/// (3.0 to 4.1).
pub fn encode_model_defs(
    bodies: &[RigidBodyDescription],
    v: Version,
) -> Result<Vec<u8>, EncodeError> {
    if !v.is_supported() {
        return Err(EncodeError::UnsupportedVersion(v));
    }
    let mut p = Vec::new();
    put_len(&mut p, bodies.len());
    for d in bodies {
        put_i32(&mut p, DESC_RIGID_BODY);
        let mut body = Vec::new();
        put_rigid_body_desc(&mut body, d, v);
        if v.has_sizes() {
            put_len(&mut p, body.len());
        }
        p.extend_from_slice(&body);
    }
    packet(NAT_MODELDEF, &p)
}

/// An empty frame section: count 0 and (4.1+) byte count 0.
fn put_empty_section(out: &mut Vec<u8>, v: Version) {
    put_i32(out, 0);
    if v.has_sizes() {
        put_i32(out, 0);
    }
}

/// `NAT_FRAMEOFDATA` with the frame's rigid bodies (the other sections
/// empty), in the layout of `v` (3.0 to 4.1), ending with the end-of-data
/// tag PacketClient reads. 4.1 frames carry the precision timestamp
/// (zeros when `precision_timestamp` is `None`).
pub fn encode_frame(f: &FrameOfData, v: Version) -> Result<Vec<u8>, EncodeError> {
    if !v.is_supported() {
        return Err(EncodeError::UnsupportedVersion(v));
    }
    let mut p = Vec::new();
    put_i32(&mut p, f.frame_number);
    put_empty_section(&mut p, v); // marker sets
    put_empty_section(&mut p, v); // legacy unlabeled markers
    put_len(&mut p, f.rigid_bodies.len());
    if v.has_sizes() {
        put_len(&mut p, f.rigid_bodies.len() * RIGID_BODY_LEN);
    }
    for b in &f.rigid_bodies {
        put_i32(&mut p, b.id);
        put_f32s(&mut p, &b.position_m);
        put_f32s(&mut p, &b.quat_xyzw);
        put_f32s(&mut p, &[b.mean_error_m]);
        p.extend_from_slice(&b.params.to_le_bytes());
    }
    put_empty_section(&mut p, v); // skeletons
    if v.has_sizes() {
        put_empty_section(&mut p, v); // assets
    }
    put_empty_section(&mut p, v); // labeled markers
    put_empty_section(&mut p, v); // force plates
    put_empty_section(&mut p, v); // devices
    p.extend_from_slice(&f.timecode.to_le_bytes());
    p.extend_from_slice(&f.timecode_sub.to_le_bytes());
    p.extend_from_slice(&f.timestamp_s.to_le_bytes());
    p.extend_from_slice(&f.camera_mid_exposure.to_le_bytes());
    p.extend_from_slice(&f.camera_data_received.to_le_bytes());
    p.extend_from_slice(&f.transmit.to_le_bytes());
    if v.has_sizes() {
        let (s, frac) = f.precision_timestamp.unwrap_or((0, 0));
        p.extend_from_slice(&s.to_le_bytes());
        p.extend_from_slice(&frac.to_le_bytes());
    }
    p.extend_from_slice(&f.params.to_le_bytes());
    put_i32(&mut p, 0); // end-of-data tag
    packet(NAT_FRAMEOFDATA, &p)
}
