//! The configuration error.

/// An error loading or validating configuration. Every variant names the
/// file; the schema and rule variants name the key as a dotted path
/// (`arm.joints[2].limit_rad`).
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{file}: cannot read: {cause}")]
    Io {
        /// The file.
        file: String,
        /// The cause (in the message, not repeated as the error's source).
        cause: std::io::Error,
    },
    /// The file is not valid TOML.
    #[error("{file}: not valid TOML: {message}")]
    Syntax {
        /// The file.
        file: String,
        /// The parser's message (with line and column).
        message: String,
    },
    /// A key is unknown, missing or of the wrong type.
    #[error("{file}: {key}: {message}")]
    Schema {
        /// The file.
        file: String,
        /// The key, dotted.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// A value breaks a rule.
    #[error("{file}: {key}: {rule}")]
    Invalid {
        /// The file.
        file: String,
        /// The key, dotted.
        key: String,
        /// The broken rule, with the values.
        rule: String,
    },
    /// A value lies beyond the fixed physical envelope
    /// ([`uam_msgs::envelope`]), which no configuration widens.
    #[error(
        "{file}: {key}: {value} is beyond the physical envelope {limit} \
         (uam_msgs::envelope::{name}, docs/safety.md \"Envelopes\")"
    )]
    OutOfEnvelope {
        /// The file.
        file: String,
        /// The key, dotted (`body.velocity_mps[0]`).
        key: String,
        /// The value given.
        value: f64,
        /// The limit, `[min, max] unit`.
        limit: uam_msgs::envelope::Limit,
        /// The limit's name in [`uam_msgs::envelope`].
        name: &'static str,
    },
    /// A `--set key=value` override is malformed.
    #[error("--set {spec}: {message}")]
    Override {
        /// The override as given.
        spec: String,
        /// What is wrong.
        message: String,
    },
}

impl ConfigError {
    /// The key the error is about, if it names one.
    pub fn key(&self) -> Option<&str> {
        match self {
            ConfigError::Schema { key, .. }
            | ConfigError::Invalid { key, .. }
            | ConfigError::OutOfEnvelope { key, .. } => Some(key),
            _ => None,
        }
    }
}
