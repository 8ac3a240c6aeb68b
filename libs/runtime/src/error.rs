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
    /// The same service of the same stack runs already: one stack per
    /// vehicle (or per IPC prefix).
    #[error(
        "uam-{service} is already running on IPC prefix `{prefix}` (pid {pid}): one stack per \
         vehicle; stop it first (systemctl stop uam.target) or give this one another --ipc-prefix"
    )]
    AlreadyRunning {
        /// The service (`planner`, ...).
        service: String,
        /// The IPC prefix (empty: the default stack).
        prefix: String,
        /// The process id of the running one.
        pid: i64,
    },
}

impl RuntimeError {
    pub(crate) fn ipc(what: impl Into<String>, e: impl core::fmt::Debug) -> Self {
        RuntimeError::Ipc {
            what: what.into(),
            detail: format!("{e:?}"),
        }
    }
}
