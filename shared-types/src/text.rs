//! A short fixed-capacity text, for reasons and names inside messages.

use iceoryx2::prelude::ZeroCopySend;

/// Capacity of a [`Text`] in bytes.
pub const TEXT_CAP: usize = 48;

/// A short UTF-8 text of at most [`TEXT_CAP`] bytes, zero padded. Longer
/// input is cut at a character boundary.
#[repr(C)]
#[derive(Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("uam::Text")]
pub struct Text {
    bytes: [u8; TEXT_CAP],
}

impl Text {
    /// A text holding `s`, cut to fit.
    pub fn new(s: &str) -> Self {
        let mut end = s.len().min(TEXT_CAP);
        while !s.is_char_boundary(end) {
            end -= 1;
        }
        let mut bytes = [0u8; TEXT_CAP];
        bytes[..end].copy_from_slice(&s.as_bytes()[..end]);
        Text { bytes }
    }

    /// The text (invalid UTF-8 from a foreign writer reads as empty).
    pub fn as_str(&self) -> &str {
        let len = self.bytes.iter().position(|b| *b == 0).unwrap_or(TEXT_CAP);
        core::str::from_utf8(&self.bytes[..len]).unwrap_or("")
    }
}

impl Default for Text {
    fn default() -> Self {
        Text {
            bytes: [0; TEXT_CAP],
        }
    }
}

impl core::fmt::Debug for Text {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        core::fmt::Debug::fmt(self.as_str(), f)
    }
}

impl core::fmt::Display for Text {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.as_str())
    }
}

#[cfg(feature = "serde")]
impl serde::Serialize for Text {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.as_str())
    }
}

#[cfg(feature = "serde")]
impl<'de> serde::Deserialize<'de> for Text {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = <std::borrow::Cow<'de, str>>::deserialize(d)?;
        Ok(Text::new(&s))
    }
}

#[cfg(feature = "schema")]
impl schemars::JsonSchema for Text {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "Text".into()
    }
    fn json_schema(_: &mut schemars::SchemaGenerator) -> schemars::Schema {
        schemars::json_schema!({ "type": "string" })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cuts_at_char_boundary() {
        let long = "é".repeat(40);
        let t = Text::new(&long);
        assert_eq!(t.as_str().len(), 48);
        assert!(t.as_str().chars().all(|c| c == 'é'));
        assert_eq!(Text::new("stale: mocap/body").as_str(), "stale: mocap/body");
        assert_eq!(Text::default().as_str(), "");
    }
}
