//! The payload on the wire: the message's fixed layout as it is in shared
//! memory, and an attachment that names its type and layout version, so
//! that a receiver refuses bytes it cannot read.

use uam_msgs::Message;

/// The attachment's format tag and version.
const TAG: &str = "uam-layout/1";

/// What the attachment of a sample says about its payload.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Layout {
    /// The message's type name (`uam::UamState`).
    pub type_name: String,
    /// Its [`Message::LAYOUT_VERSION`].
    pub version: u32,
    /// Its size, bytes.
    pub size: usize,
}

/// Why a received sample was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    /// The sample has no attachment: not sent by a bridge of this stack.
    #[error("no layout attachment: not sent by uam-zenoh-bridge")]
    NoAttachment,
    /// The attachment is not of this stack's format.
    #[error("malformed layout attachment {0:?}")]
    BadAttachment(String),
    /// The sample's type is not the one the topic carries here.
    #[error("type {got} where this stack's topic carries {expected}")]
    WrongType {
        /// What the attachment says.
        got: String,
        /// What the topic carries here.
        expected: &'static str,
    },
    /// The type is known, but its layout is another version.
    #[error(
        "unknown layout of {type_name}: version {got}, size {got_size} B; this build reads version {known}, {known_size} B (update one side)"
    )]
    UnknownLayout {
        /// The type.
        type_name: String,
        /// The version received.
        got: u32,
        /// The size the attachment gives.
        got_size: usize,
        /// The version this build reads.
        known: u32,
        /// The size this build reads.
        known_size: usize,
    },
    /// The payload's length is not the layout's size.
    #[error("payload of {got} B where the layout has {expected} B")]
    Size {
        /// The layout's size.
        expected: usize,
        /// The payload's length.
        got: usize,
    },
    /// The topic is none of the stack's.
    #[error("`{0}` is no topic of the stack")]
    UnknownTopic(String),
}

/// The layout of message type `T`.
pub fn layout_of<T: Message>() -> Layout {
    Layout {
        type_name: T::TYPE_NAME.to_string(),
        version: T::LAYOUT_VERSION,
        size: size_of::<T>(),
    }
}

/// The attachment that goes with every sample of type `T`:
/// `uam-layout/1 <type name> <layout version> <size>`.
pub fn attachment_of<T: Message>() -> Vec<u8> {
    format!(
        "{TAG} {} {} {}",
        T::TYPE_NAME,
        T::LAYOUT_VERSION,
        size_of::<T>()
    )
    .into_bytes()
}

/// Reads an attachment made by [`attachment_of`].
pub fn parse_attachment(bytes: &[u8]) -> Result<Layout, WireError> {
    let bad = || WireError::BadAttachment(String::from_utf8_lossy(bytes).into_owned());
    let text = std::str::from_utf8(bytes).map_err(|_| bad())?;
    let mut it = text.split(' ');
    if it.next() != Some(TAG) {
        return Err(bad());
    }
    let (Some(type_name), Some(version), Some(size), None) =
        (it.next(), it.next(), it.next(), it.next())
    else {
        return Err(bad());
    };
    Ok(Layout {
        type_name: type_name.to_string(),
        version: version.parse().map_err(|_| bad())?,
        size: size.parse().map_err(|_| bad())?,
    })
}

/// Checks that a sample with `attachment` carries a `T` this build reads.
pub fn check<T: Message>(attachment: Option<&[u8]>) -> Result<(), WireError> {
    let l = parse_attachment(attachment.ok_or(WireError::NoAttachment)?)?;
    if l.type_name != T::TYPE_NAME {
        return Err(WireError::WrongType {
            got: l.type_name,
            expected: T::TYPE_NAME,
        });
    }
    if l.version != T::LAYOUT_VERSION || l.size != size_of::<T>() {
        return Err(WireError::UnknownLayout {
            type_name: l.type_name,
            got: l.version,
            got_size: l.size,
            known: T::LAYOUT_VERSION,
            known_size: size_of::<T>(),
        });
    }
    Ok(())
}

/// The bytes of `msg`: its fixed layout as it is.
pub fn encode<T: Message>(msg: &T) -> Vec<u8> {
    // SAFETY: every message is `#[repr(C)]` of `u64`/`f64` fields and
    // fixed arrays of them or of bytes, with no padding (uam-msgs pins each
    // size), so all `size_of::<T>()` bytes are initialised.
    unsafe { std::slice::from_raw_parts((msg as *const T).cast::<u8>(), size_of::<T>()) }.to_vec()
}

/// The message in `payload`, after [`check`]ing the attachment.
pub fn decode<T: Message>(attachment: Option<&[u8]>, payload: &[u8]) -> Result<T, WireError> {
    check::<T>(attachment)?;
    if payload.len() != size_of::<T>() {
        return Err(WireError::Size {
            expected: size_of::<T>(),
            got: payload.len(),
        });
    }
    // SAFETY: the length is the type's size, the read is unaligned, and
    // every bit pattern is a valid message (plain integers, floats and
    // bytes; enums are carried as `u64` and checked where they are read).
    Ok(unsafe { std::ptr::read_unaligned(payload.as_ptr().cast::<T>()) })
}

#[cfg(test)]
mod tests {
    use super::*;
    use uam_msgs::{Health, UamState};

    #[test]
    fn a_message_goes_through_as_its_bytes_with_its_layout_named() {
        let mut s = UamState::default();
        s.header.seq = 7;
        s.body_position_w_m = [1.0, -2.0, 3.5];
        let bytes = encode(&s);
        assert_eq!(bytes.len(), 624);
        let att = attachment_of::<UamState>();
        assert_eq!(att, b"uam-layout/1 uam::UamState 2 624");
        let back: UamState = decode(Some(&att), &bytes).unwrap();
        assert_eq!(back, s);
    }

    #[test]
    fn unknown_layouts_types_and_sizes_are_refused_by_name() {
        let bytes = encode(&UamState::default());
        let e = decode::<UamState>(Some(b"uam-layout/1 uam::UamState 3 624"), &bytes).unwrap_err();
        assert!(matches!(e, WireError::UnknownLayout { got: 3, .. }), "{e}");
        assert!(e.to_string().contains("unknown layout of uam::UamState"));
        let e = decode::<Health>(Some(&attachment_of::<UamState>()), &bytes).unwrap_err();
        assert!(matches!(e, WireError::WrongType { .. }), "{e}");
        let e = decode::<UamState>(None, &bytes).unwrap_err();
        assert_eq!(e, WireError::NoAttachment);
        let e = decode::<UamState>(Some(b"json"), &bytes).unwrap_err();
        assert!(matches!(e, WireError::BadAttachment(_)));
        let e = decode::<UamState>(Some(b"uam-layout/1 uam::UamState x 624"), &bytes).unwrap_err();
        assert!(matches!(e, WireError::BadAttachment(_)));
        let e = decode::<UamState>(Some(&attachment_of::<UamState>()), &bytes[1..]).unwrap_err();
        assert_eq!(
            e,
            WireError::Size {
                expected: 624,
                got: 623
            }
        );
    }
}
