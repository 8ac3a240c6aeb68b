//! A network namespace joined to the current one by a veth pair, for
//! running a vehicle's bridge behind a real network interface on one
//! machine (SITL with several vehicles, the link-fault tests, the
//! benchmark). Needs root and `ip` (iproute2); removed on drop.

use std::process::Command;
use std::sync::atomic::{AtomicU32, Ordering};

/// Why a namespace could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum NetnsError {
    /// Not root, or `ip netns` does not work here.
    #[error("network namespaces unavailable: {0}")]
    Unavailable(String),
    /// An `ip` command failed.
    #[error("`ip {args}` failed: {error}")]
    Ip {
        /// Its arguments.
        args: String,
        /// Its error output.
        error: String,
    },
}

fn ip(args: &[&str]) -> Result<(), NetnsError> {
    let out = Command::new("ip")
        .args(args)
        .output()
        .map_err(|e| NetnsError::Unavailable(format!("ip: {e}")))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(NetnsError::Ip {
            args: args.join(" "),
            error: String::from_utf8_lossy(&out.stderr).trim().to_string(),
        })
    }
}

/// True when this process can make network namespaces: root, and `ip
/// netns list` works.
pub fn available() -> bool {
    nix::unistd::geteuid().is_root() && ip(&["netns", "list"]).is_ok()
}

/// A namespace with one end of a veth pair (address `inner_addr`) and the
/// other end in the current namespace (`outer_addr`), both up, on a /30.
#[derive(Debug)]
pub struct VethNs {
    /// The namespace's name.
    pub ns: String,
    /// The interface in the current namespace.
    pub outer_if: String,
    /// The interface in the namespace.
    pub inner_if: String,
    /// The current namespace's address.
    pub outer_addr: String,
    /// The namespace's address.
    pub inner_addr: String,
}

impl VethNs {
    /// Makes a namespace named after `tag`, the process and a counter
    /// (unique among parallel tests), with a /30 of 10.213.0.0/16 of its own.
    pub fn new(tag: &str) -> Result<Self, NetnsError> {
        static N: AtomicU32 = AtomicU32::new(0);
        if !available() {
            return Err(NetnsError::Unavailable(
                "not root, or `ip netns` does not work".into(),
            ));
        }
        let n = N.fetch_add(1, Ordering::Relaxed);
        let pid = std::process::id();
        // 16 384 /30 subnets: by pid and counter, so that parallel processes differ.
        let slot = (pid.wrapping_mul(64).wrapping_add(n)) % 16_384;
        let base = slot * 4;
        let (b, c) = (base / 256, base % 256);
        let id = format!("{:x}{}", pid % 0xfffff, n);
        let v = VethNs {
            ns: format!("uam-{tag}-{pid}-{n}"),
            outer_if: format!("uo{id}"),
            inner_if: format!("ui{id}"),
            outer_addr: format!("10.213.{b}.{}", c + 1),
            inner_addr: format!("10.213.{b}.{}", c + 2),
        };
        ip(&["netns", "add", &v.ns])?;
        // From here on, drop cleans up whatever was made.
        v.setup()?;
        Ok(v)
    }

    fn setup(&self) -> Result<(), NetnsError> {
        ip(&[
            "link",
            "add",
            &self.outer_if,
            "type",
            "veth",
            "peer",
            "name",
            &self.inner_if,
        ])?;
        ip(&["link", "set", &self.inner_if, "netns", &self.ns])?;
        ip(&[
            "addr",
            "add",
            &format!("{}/30", self.outer_addr),
            "dev",
            &self.outer_if,
        ])?;
        ip(&["link", "set", &self.outer_if, "up"])?;
        self.exec(&[
            "addr",
            "add",
            &format!("{}/30", self.inner_addr),
            "dev",
            &self.inner_if,
        ])?;
        self.exec(&["link", "set", &self.inner_if, "up"])?;
        self.exec(&["link", "set", "lo", "up"])?;
        Ok(())
    }

    fn exec(&self, args: &[&str]) -> Result<(), NetnsError> {
        let mut all = vec!["netns", "exec", &self.ns, "ip"];
        all.extend_from_slice(args);
        ip(&all)
    }

    /// A command run inside the namespace (`ip netns exec <ns> program`).
    pub fn command(&self, program: impl AsRef<std::ffi::OsStr>) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", &self.ns]).arg(program);
        c
    }

    /// Takes the link down (`up = false`) or up again, from the outer end.
    pub fn set_link(&self, up: bool) -> Result<(), NetnsError> {
        ip(&[
            "link",
            "set",
            &self.outer_if,
            if up { "up" } else { "down" },
        ])
    }
}

impl Drop for VethNs {
    fn drop(&mut self) {
        // Deleting one end deletes the pair; deleting the namespace removes
        // the inner end with it.
        let _ = ip(&["link", "del", &self.outer_if]);
        let _ = ip(&["netns", "del", &self.ns]);
    }
}
