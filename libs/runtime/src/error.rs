//! The runtime's error.

use iceoryx2::node::{NodeCreationFailure, NodeListFailure};
use iceoryx2::port::listener::ListenerCreateError;
use iceoryx2::port::notifier::{NotifierCreateError, NotifierNotifyError};
use iceoryx2::port::publisher::PublisherCreateError;
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::port::{LoanError, SendError};
use iceoryx2::service::builder::event::EventOpenOrCreateError;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenOrCreateError;
use iceoryx2::waitset::{WaitSetAttachmentError, WaitSetCreateError, WaitSetRunError};

/// An error of the runtime: creating ports, sending, waiting.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    /// An iceoryx2 operation failed: `what` says which, on which service,
    /// and `source` is iceoryx2's own error (its [`Display`](std::fmt::Display)
    /// names the failure, e.g. `PublisherCreateError::ExceedsMaxSupportedPublishers`).
    #[error("{what}")]
    Ipc {
        /// The operation and the service name.
        what: String,
        /// iceoryx2's error.
        #[source]
        source: IpcError,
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
    /// An actuator topic's service, opened as it was found, admits more
    /// than one publisher: someone else created it first with more
    /// publisher slots, so a second publisher could command the actuator.
    #[error(
        "actuator topic {service} admits {max_publishers} publishers, not 1: it was created by \
         another process; refusing to start (stop that process, or use another --ipc-prefix)"
    )]
    ActuatorTopicOpen {
        /// The iceoryx2 service name (`[<prefix>/]uam/<topic>`).
        service: String,
        /// The publisher slots the service admits.
        max_publishers: usize,
    },
    /// `runtime.rt_priority` asks for real-time scheduling that the kernel
    /// refused (no root, no `CAP_SYS_NICE`, `RLIMIT_RTPRIO` too low).
    #[error(
        "runtime.rt_priority = {priority}: SCHED_FIFO refused ({source}); run as root, give the \
         service CAP_SYS_NICE or LimitRTPRIO={priority}, or set runtime.rt_priority = 0"
    )]
    RealTime {
        /// The priority asked for.
        priority: u8,
        /// The kernel's error.
        source: nix::Error,
    },
    /// `runtime.cpus` names CPUs this process may not run on (none of them
    /// online, outside the cpuset of its cgroup, or past the kernel's limit).
    #[error(
        "runtime.cpus = {cpus:?}: the kernel refused them ({source}); this computer has CPUs \
         0 to {last}; name CPUs that exist, or set runtime.cpus = [] for all"
    )]
    Affinity {
        /// The CPUs asked for.
        cpus: Vec<u16>,
        /// The last CPU this computer has configured.
        last: usize,
        /// The kernel's error.
        source: nix::Error,
    },
}

/// iceoryx2's error of a failed operation, one variant per kind of
/// operation the runtime does; each shows iceoryx2's text.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    /// Creating the node.
    #[error(transparent)]
    NodeCreation(#[from] NodeCreationFailure),
    /// Listing the nodes.
    #[error(transparent)]
    NodeList(#[from] NodeListFailure),
    /// Opening or creating an event service.
    #[error(transparent)]
    EventService(#[from] EventOpenOrCreateError),
    /// Opening or creating a publish-subscribe service.
    #[error(transparent)]
    PubSubService(#[from] PublishSubscribeOpenOrCreateError),
    /// Creating a publisher.
    #[error(transparent)]
    PublisherCreate(#[from] PublisherCreateError),
    /// Creating a subscriber.
    #[error(transparent)]
    SubscriberCreate(#[from] SubscriberCreateError),
    /// Creating a notifier.
    #[error(transparent)]
    NotifierCreate(#[from] NotifierCreateError),
    /// Creating a listener.
    #[error(transparent)]
    ListenerCreate(#[from] ListenerCreateError),
    /// Waking the listeners.
    #[error(transparent)]
    Notify(#[from] NotifierNotifyError),
    /// Loaning a sample.
    #[error(transparent)]
    Loan(#[from] LoanError),
    /// Sending a sample.
    #[error(transparent)]
    Send(#[from] SendError),
    /// Creating a WaitSet.
    #[error(transparent)]
    WaitSetCreate(#[from] WaitSetCreateError),
    /// Attaching to a WaitSet.
    #[error(transparent)]
    WaitSetAttach(#[from] WaitSetAttachmentError),
    /// Waiting on a WaitSet.
    #[error(transparent)]
    WaitSetRun(#[from] WaitSetRunError),
}

impl RuntimeError {
    pub(crate) fn ipc(what: impl Into<String>, source: impl Into<IpcError>) -> Self {
        RuntimeError::Ipc {
            what: what.into(),
            source: source.into(),
        }
    }

    /// The message with its causes, `what: cause: ...`: for a log line,
    /// where only one line is printed. (`{}` of the error itself is its
    /// own message; the cause is its [`source`](std::error::Error::source).)
    pub fn report(&self) -> impl std::fmt::Display + '_ {
        Report(self)
    }
}

struct Report<'e>(&'e RuntimeError);

impl std::fmt::Display for Report<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.0)?;
        let mut cause = std::error::Error::source(self.0);
        while let Some(c) = cause {
            write!(f, ": {c}")?;
            cause = c.source();
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_ipc_error_keeps_iceoryx2s_error_as_its_source_and_the_report_shows_both() {
        let e = RuntimeError::ipc(
            "send on state",
            SendError::ConnectionBrokenSinceSenderNoLongerExists,
        );
        assert_eq!(e.to_string(), "send on state");
        let source = std::error::Error::source(&e).expect("a source");
        assert!(
            matches!(
                source.downcast_ref::<IpcError>(),
                Some(IpcError::Send(
                    SendError::ConnectionBrokenSinceSenderNoLongerExists
                ))
            ),
            "{source:?}"
        );
        let report = e.report().to_string();
        assert!(report.starts_with("send on state: "), "{report}");
        assert!(report.contains("ConnectionBroken"), "{report}");
    }
}
