//! Incremental decoding of a VRPN TCP stream, and of UDP datagrams that
//! hold several messages.
//!
//! The reference drops a TCP connection whose header length is out of
//! bounds (its framing is lost). This decoder instead counts the error and
//! resynchronises: it skips 8 bytes at a time (every message starts on an
//! 8-byte boundary of the stream) until a plausible header follows. A client
//! that wants the reference's behaviour treats [`CodecError::BadLength`] as
//! fatal; the decoder itself never panics and never stalls.

use super::codec::{
    ALIGN, COOKIE_LEN, CodecError, Cookie, DISCONNECT_MESSAGE, HEADER_LEN, Header, Message,
    MessageRef, decode_cookie, decode_message_ref,
};

/// Something decoded from a stream.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum StreamItem {
    /// The peer's cookie (first on a connection).
    Cookie(Cookie),
    /// A message.
    Message(Message),
}

/// Something decoded from a stream, a message's payload borrowing the
/// decoder's buffer (see [`StreamDecoder::next_item_ref`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum StreamItemRef<'a> {
    /// The peer's cookie (first on a connection).
    Cookie(Cookie),
    /// A message.
    Message(MessageRef<'a>),
}

impl StreamItemRef<'_> {
    /// The item with its message's payload copied.
    pub fn into_owned(self) -> StreamItem {
        match self {
            StreamItemRef::Cookie(c) => StreamItem::Cookie(c),
            StreamItemRef::Message(m) => StreamItem::Message(m.to_message()),
        }
    }
}

/// Counters of a decoder.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DecoderStats {
    /// Items decoded.
    pub items: u64,
    /// Errors (bad cookie, bad lengths).
    pub errors: u64,
    /// Bytes skipped while resynchronising.
    pub skipped_bytes: u64,
}

/// Feed arbitrary chunks with [`StreamDecoder::push`], take items out with
/// [`StreamDecoder::next_item`]. Buffered bytes are bounded by one maximal
/// message.
#[derive(Debug, Default)]
pub struct StreamDecoder {
    buf: Vec<u8>,
    start: usize,
    want_cookie: bool,
    resyncing: bool,
    stats: DecoderStats,
}

impl StreamDecoder {
    /// A decoder for a stream of messages.
    pub fn new() -> Self {
        Self::default()
    }

    /// A decoder for a fresh connection: a cookie, then messages.
    pub fn with_cookie() -> Self {
        Self {
            want_cookie: true,
            ..Self::default()
        }
    }

    /// The counters so far.
    pub fn stats(&self) -> DecoderStats {
        self.stats
    }

    /// Bytes buffered and not yet decoded.
    pub fn buffered(&self) -> usize {
        self.buf.len() - self.start
    }

    /// Appends received bytes.
    pub fn push(&mut self, bytes: &[u8]) {
        if self.start > 0 && (self.start >= self.buf.len() / 2 || self.buf.len() > 1 << 16) {
            self.buf.drain(..self.start);
            self.start = 0;
        }
        self.buf.extend_from_slice(bytes);
    }

    /// The next item, `None` when more bytes are needed. An `Err` is a
    /// counted error; calling again continues after it.
    pub fn next_item(&mut self) -> Option<Result<StreamItem, CodecError>> {
        self.next_item_ref()
            .map(|r| r.map(StreamItemRef::into_owned))
    }

    /// [`StreamDecoder::next_item`] without copying a message's payload: it
    /// borrows the decoder's buffer until the next call.
    pub fn next_item_ref(&mut self) -> Option<Result<StreamItemRef<'_>, CodecError>> {
        loop {
            let avail = &self.buf[self.start..];
            if self.want_cookie {
                if avail.len() < COOKIE_LEN {
                    return None;
                }
                self.want_cookie = false;
                self.start += COOKIE_LEN;
                return Some(match decode_cookie(avail) {
                    Ok(c) => {
                        self.stats.items += 1;
                        Ok(StreamItemRef::Cookie(c))
                    }
                    Err(e) => {
                        self.stats.errors += 1;
                        Err(e)
                    }
                });
            }
            if avail.len() < HEADER_LEN {
                return None;
            }
            if self.resyncing && !plausible(avail) {
                self.skip(ALIGN.min(avail.len()));
                continue;
            }
            match decode_message_ref(avail) {
                Ok((msg, used)) => {
                    let header = msg.header;
                    let at = self.start + HEADER_LEN;
                    self.resyncing = false;
                    self.start += used;
                    self.stats.items += 1;
                    let payload = &self.buf[at..at + header.payload_len()];
                    return Some(Ok(StreamItemRef::Message(MessageRef { header, payload })));
                }
                Err(CodecError::Truncated { .. }) => return None,
                Err(e) => {
                    self.stats.errors += 1;
                    self.resyncing = true;
                    self.skip(ALIGN);
                    return Some(Err(e));
                }
            }
        }
    }

    fn skip(&mut self, n: usize) {
        let n = n.min(self.buf.len() - self.start);
        self.start += n;
        self.stats.skipped_bytes += n as u64;
    }
}

/// Whether a header looks like one a VRPN sender writes: bounded length,
/// microseconds below a second, a known system type or a type id below the
/// reference's 2000, a sender id in range. Used only while resynchronising.
fn plausible(buf: &[u8]) -> bool {
    let Ok(h) = Header::decode(buf) else {
        return false;
    };
    let ids_ok = (DISCONNECT_MESSAGE..2000).contains(&h.msg_type)
        && (0..=i32::from(u16::MAX)).contains(&h.sender);
    h.time.usec < 1_000_000 && ids_ok
}

/// Decodes the messages of one datagram, in order, their payloads borrowing
/// the datagram. An error ends the datagram (its remaining bytes cannot be
/// framed); [`Datagram::rest`] says how many bytes were left.
#[derive(Debug)]
pub struct Datagram<'a> {
    buf: &'a [u8],
    failed: bool,
}

impl<'a> Datagram<'a> {
    /// Starts decoding `buf`.
    pub fn new(buf: &'a [u8]) -> Self {
        Self { buf, failed: false }
    }

    /// Bytes not decoded (after an error, the bytes dropped).
    pub fn rest(&self) -> usize {
        self.buf.len()
    }
}

impl<'a> Iterator for Datagram<'a> {
    type Item = Result<MessageRef<'a>, CodecError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed || self.buf.is_empty() {
            return None;
        }
        match decode_message_ref(self.buf) {
            Ok((m, used)) => {
                self.buf = &self.buf[used..];
                Some(Ok(m))
            }
            Err(e) => {
                self.failed = true;
                Some(Err(e))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::codec::{PosQuat, WireTime, encode_cookie, encode_message};
    use super::*;

    fn pos_quat_msg(seq: u32) -> Vec<u8> {
        let r = PosQuat {
            sensor: 0,
            position: [1.0, 2.0, 3.0],
            quat_xyzw: [0.0, 0.0, 0.0, 1.0],
        };
        let mut out = Vec::new();
        encode_message(
            &mut out,
            WireTime { sec: 5, usec: 6 },
            1,
            4,
            seq,
            &r.encode(),
        )
        .unwrap();
        out
    }

    fn drain(d: &mut StreamDecoder) -> (Vec<StreamItem>, usize) {
        let (mut items, mut errors) = (Vec::new(), 0);
        while let Some(r) = d.next_item() {
            match r {
                Ok(i) => items.push(i),
                Err(_) => errors += 1,
            }
        }
        (items, errors)
    }

    #[test]
    fn byte_at_a_time_gives_the_cookie_then_the_messages() {
        let mut wire = encode_cookie(0).to_vec();
        wire.extend(pos_quat_msg(0));
        wire.extend(pos_quat_msg(1));
        let mut d = StreamDecoder::with_cookie();
        let mut items = Vec::new();
        for b in &wire {
            d.push(std::slice::from_ref(b));
            let (mut got, errors) = drain(&mut d);
            assert_eq!(errors, 0);
            items.append(&mut got);
        }
        assert_eq!(items.len(), 3);
        assert!(matches!(&items[0], StreamItem::Cookie(c) if c.exact));
        match &items[2] {
            StreamItem::Message(m) => {
                assert_eq!(m.header.sequence, 1);
                assert_eq!(
                    PosQuat::decode(&m.payload).unwrap().position,
                    [1.0, 2.0, 3.0]
                );
            }
            other => panic!("not a message: {other:?}"),
        }
        assert_eq!(d.buffered(), 0);
    }

    #[test]
    fn borrowed_items_match_the_owned_ones() {
        let mut wire = encode_cookie(0).to_vec();
        wire.extend(pos_quat_msg(0));
        wire.extend(pos_quat_msg(1));
        let mut owned = StreamDecoder::with_cookie();
        owned.push(&wire);
        let (want, _) = drain(&mut owned);
        let mut d = StreamDecoder::with_cookie();
        d.push(&wire);
        let mut got = Vec::new();
        while let Some(r) = d.next_item_ref() {
            got.push(r.unwrap().into_owned());
        }
        assert_eq!(got, want);
        assert_eq!(d.stats(), owned.stats());
        let mut dg = pos_quat_msg(0);
        dg.extend(pos_quat_msg(1));
        let from_datagram: Vec<StreamItem> = Datagram::new(&dg)
            .map(|m| StreamItem::Message(m.unwrap().to_message()))
            .collect();
        assert_eq!(from_datagram, want[1..]);
    }

    #[test]
    fn truncated_message_waits_for_more() {
        let m = pos_quat_msg(0);
        let mut d = StreamDecoder::new();
        d.push(&m[..50]);
        assert!(d.next_item().is_none());
        d.push(&m[50..]);
        assert!(matches!(d.next_item(), Some(Ok(StreamItem::Message(_)))));
        assert_eq!(d.stats().errors, 0);
    }

    #[test]
    fn oversized_length_is_counted_and_decoding_resumes() {
        let mut wire = pos_quat_msg(0);
        let mut bad = pos_quat_msg(1);
        bad[..4].copy_from_slice(&0x7fff_0000u32.to_be_bytes());
        wire.extend(bad);
        wire.extend(pos_quat_msg(2));
        let mut d = StreamDecoder::new();
        d.push(&wire);
        let (items, errors) = drain(&mut d);
        assert_eq!(errors, 1);
        let seqs: Vec<u32> = items
            .iter()
            .map(|i| match i {
                StreamItem::Message(m) => m.header.sequence,
                StreamItem::Cookie(_) => u32::MAX,
            })
            .collect();
        assert_eq!(seqs, vec![0, 2]);
        assert_eq!(d.stats().skipped_bytes, 88);
    }

    #[test]
    fn garbage_is_skipped_then_messages_decode() {
        let mut wire = vec![0xa5u8; 40];
        wire.extend(pos_quat_msg(9));
        let mut d = StreamDecoder::new();
        d.push(&wire);
        let (items, errors) = drain(&mut d);
        assert_eq!(errors, 1);
        assert_eq!(items.len(), 1);
        assert_eq!(d.stats().skipped_bytes, 40);
        // A header shorter than itself is the same kind of error.
        let mut d = StreamDecoder::new();
        let mut short = pos_quat_msg(0);
        short[..4].copy_from_slice(&8u32.to_be_bytes());
        d.push(&short);
        d.push(&pos_quat_msg(1));
        let (items, errors) = drain(&mut d);
        assert_eq!((items.len(), errors), (1, 1));
    }

    #[test]
    fn bad_cookie_is_an_error_and_messages_still_decode() {
        let mut wire = b"HTTP/1.1 400 Bad Request".to_vec();
        wire.extend(pos_quat_msg(0));
        let mut d = StreamDecoder::with_cookie();
        d.push(&wire);
        assert!(matches!(d.next_item(), Some(Err(CodecError::BadCookie(_)))));
        assert!(matches!(d.next_item(), Some(Ok(StreamItem::Message(_)))));
    }

    #[test]
    fn datagram_with_several_messages_and_a_truncated_tail() {
        let mut dg = pos_quat_msg(0);
        dg.extend(pos_quat_msg(1));
        dg.extend(&pos_quat_msg(2)[..30]);
        let mut it = Datagram::new(&dg);
        assert!(matches!(it.next(), Some(Ok(_))));
        assert!(matches!(it.next(), Some(Ok(_))));
        assert!(matches!(it.next(), Some(Err(CodecError::Truncated { .. }))));
        assert!(it.next().is_none());
        assert_eq!(it.rest(), 30);
    }

    proptest::proptest! {
        #[test]
        fn random_bytes_never_panic(chunks in proptest::collection::vec(
            proptest::collection::vec(proptest::num::u8::ANY, 0..200), 0..20)) {
            let mut d = StreamDecoder::with_cookie();
            for c in &chunks {
                d.push(c);
                while d.next_item().is_some() {}
                proptest::prop_assert!(d.buffered() <= HEADER_LEN + super::super::codec::MAX_PAYLOAD_LEN);
                for m in Datagram::new(c).flatten() {
                    let _ = super::super::codec::decode_name_description(m.payload);
                    let _ = super::super::codec::decode_udp_description(m);
                    let _ = PosQuat::decode(m.payload);
                }
                let _ = super::super::codec::decode_connection_request(c);
                let _ = super::super::codec::decode_cookie(c);
            }
        }

        #[test]
        fn messages_after_garbage_are_found(garbage in proptest::collection::vec(proptest::num::u8::ANY, 0..64),
                                            seq in 0u32..1000) {
            // Garbage of a multiple of 8 bytes keeps the stream's alignment.
            // Each word's top byte is set so that no garbage word reads as a
            // bounded length.
            let cut = garbage.len() / 8 * 8;
            let mut wire: Vec<u8> = garbage[..cut]
                .iter()
                .enumerate()
                .map(|(i, &b)| if i % 8 == 0 { b | 0x80 } else { b })
                .collect();
            wire.extend(pos_quat_msg(seq));
            wire.extend(pos_quat_msg(seq + 1));
            let mut d = StreamDecoder::new();
            d.push(&wire);
            let (items, _) = drain(&mut d);
            let last = items.last().and_then(|i| match i {
                StreamItem::Message(m) => Some(m.header.sequence),
                StreamItem::Cookie(_) => None,
            });
            proptest::prop_assert_eq!(last, Some(seq + 1));
        }
    }
}
