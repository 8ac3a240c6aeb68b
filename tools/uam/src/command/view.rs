//! `uam view [--ipc-prefix P] [--listen 127.0.0.1:8765] [--topics PATTERNS]`:
//! a live, read-only Foxglove WebSocket server on the running stack
//! ([`uam_view`]). In Foxglove: Open connection → Foxglove WebSocket →
//! `ws://127.0.0.1:8765`; the layout `libs/foxglove/uam.foxglove-layout.json`
//! shows the 3D view and the plots.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use uam_runtime::CommonArgs;

/// Arguments of `uam view`.
#[derive(clap::Args, Debug)]
pub struct ViewArgs {
    /// IPC prefix of the stack.
    #[arg(long, value_name = "P", env = "UAM_IPC_PREFIX", default_value = "")]
    pub ipc_prefix: String,
    /// The stack's airframe file, for the arm's geometry in `/tf` and
    /// `/scene` (default: the shipped paper airframe).
    #[arg(long, value_name = "FILE", env = "UAM_AIRFRAME")]
    pub airframe: Option<PathBuf>,
    /// Address to listen on. The view has no authentication: keep it on
    /// the loopback and forward the port (`ssh -L 8765:127.0.0.1:8765`).
    #[arg(long, value_name = "ADDR", default_value = uam_view::DEFAULT_LISTEN)]
    pub listen: SocketAddr,
    /// Topics to serve, comma-separated patterns (`state`, `plan/*`,
    /// `health/*`; default: all). The Foxglove channels (`/tf`, `/scene`,
    /// ...) are built from `state`, `health/*` and `trace/hops`.
    #[arg(long, value_name = "PATTERNS", value_delimiter = ',')]
    pub topics: Vec<String>,
}

/// Runs `uam view` until Ctrl-C or SIGTERM.
pub fn run(a: ViewArgs) -> anyhow::Result<()> {
    let common = CommonArgs {
        airframe: a.airframe.clone(),
        ipc_prefix: a.ipc_prefix.clone(),
        ..Default::default()
    };
    let opts = uam_view::Options {
        ipc_prefix: a.ipc_prefix,
        listen: a.listen,
        topics: a.topics,
        airframe: common.load_airframe()?,
    };
    let stop = AtomicBool::new(false);
    let stats = uam_view::run(&opts, &stop, |addr| {
        println!(
            "uam view: Foxglove → Open connection → Foxglove WebSocket → ws://{addr}; Ctrl-C stops"
        );
    })?;
    println!(
        "uam view: {} messages from the stack, {} sent to {} client(s), {} dropped for slow clients, {} requests refused",
        stats.received, stats.sent, stats.clients, stats.dropped, stats.refused
    );
    Ok(())
}
