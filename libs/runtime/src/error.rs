//! The runtime's error.

/// An error of the runtime: creating ports, sending, waiting.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    /// An iceoryx2 operation failed; `what` says which, on which service.
    #[error("{what}: {detail}")]
    Ipc {
        /// The operation and the service name.
        what: String,
        /// iceoryx2's error.
        detail: String,
    },
    /// The configuration could not be loaded.
    #[error(transparent)]
    Config(#[from] uam_config::ConfigError),
    /// A name is not a valid iceoryx2 service or node name.
    #[error("invalid name `{0}`")]
    Name(String),
}

impl RuntimeError {
    pub(crate) fn ipc(what: impl Into<String>, e: impl core::fmt::Debug) -> Self {
        RuntimeError::Ipc {
            what: what.into(),
            detail: format!("{e:?}"),
        }
    }
}
