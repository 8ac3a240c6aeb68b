//! Child processes managed the way systemd manages units: each gets its own
//! `NOTIFY_SOCKET` and `WATCHDOG_USEC`; `READY=1`, `STATUS=`, `WATCHDOG=1`
//! and `STOPPING=1` are read back; a child that dies or stops pinging is
//! named with its exit status.

use anyhow::{Context, Result, bail};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use std::os::unix::net::UnixDatagram;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use crate::policy::Ending;

/// One managed child.
pub struct Child {
    /// Its name (`uam-planner`).
    pub name: String,
    proc: std::process::Child,
    sock: UnixDatagram,
    sock_path: PathBuf,
    /// `READY=1` received.
    pub ready: bool,
    /// The last `STATUS=` text.
    pub status: Option<String>,
    /// The last `WATCHDOG=1` (or start).
    pub last_ping: Instant,
    /// Its log file (stdout and stderr).
    pub log: PathBuf,
    exited: Option<ExitStatus>,
    exe: PathBuf,
    args: Vec<String>,
    env: Vec<(String, String)>,
    watchdog: Option<Duration>,
    started: Instant,
    /// When the supervisor's SIGABRT was sent, why, and the ending it makes.
    aborting: Option<(Instant, String, Ending)>,
    /// READY=1 must come within this, else the start failed (`None`: no limit).
    start_timeout: Option<Duration>,
    /// The grace after the watchdog's SIGABRT before SIGKILL.
    abort_grace: Duration,
    /// Stopped by a SIGSTOP from [`Children::signal`] and not continued since.
    stopped: bool,
}

/// Why a child is no longer running.
#[derive(Debug, Clone)]
pub struct Death {
    /// The child's name.
    pub name: String,
    /// What happened, e.g. "exited with status 1" or "stopped pinging the watchdog for 2.0 s".
    pub what: String,
    /// The child's log file.
    pub log: PathBuf,
    /// How it ended, as a restart policy tells endings apart.
    pub ending: Ending,
}

impl std::fmt::Display for Death {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} {} (log: {})",
            self.name,
            self.what,
            self.log.display()
        )?;
        if let Some(tail) = tail(&self.log, 5) {
            write!(f, "\n  last lines:\n{tail}")?;
        }
        Ok(())
    }
}

fn tail(path: &Path, n: usize) -> Option<String> {
    Some(tail_of(&std::fs::read_to_string(path).ok()?, n))
}

/// The last `n` lines of a log, indented, after the service's own error
/// line (`Error: ...`, as a `main` returning an error prints it) when that
/// line is further up: with `RUST_BACKTRACE` set, the backtrace after it
/// would otherwise fill the tail.
fn tail_of(text: &str, n: usize) -> String {
    let lines: Vec<&str> = text.lines().collect();
    let start = lines.len().saturating_sub(n);
    let error = lines[..start]
        .iter()
        .rposition(|l| l.starts_with("Error: "))
        .map(|i| lines[i]);
    error
        .into_iter()
        .chain(error.map(|_| "..."))
        .chain(lines[start..].iter().copied())
        .map(|l| format!("    {l}"))
        .collect::<Vec<_>>()
        .join("\n")
}

/// Describes an exit status.
pub fn describe(status: ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exited with status {c}"),
        (None, Some(s)) => format!(
            "was killed by signal {}",
            Signal::try_from(s).map_or(s.to_string(), |s| s.as_str().to_string())
        ),
        _ => format!("ended ({status:?})"),
    }
}

/// The managed children; dropping it stops them all.
pub struct Children {
    list: Vec<Child>,
    sock_dir: PathBuf,
    log_dir: PathBuf,
    watchdog: Duration,
}

impl Children {
    /// Children with notify sockets under `sock_dir` and logs under `log_dir`;
    /// each child gets `WATCHDOG_USEC` = `watchdog`.
    pub fn new(sock_dir: &Path, log_dir: &Path, watchdog: Duration) -> Result<Self> {
        std::fs::create_dir_all(sock_dir)
            .with_context(|| format!("creating {}", sock_dir.display()))?;
        std::fs::create_dir_all(log_dir)
            .with_context(|| format!("creating {}", log_dir.display()))?;
        Ok(Children {
            list: Vec::new(),
            sock_dir: sock_dir.to_path_buf(),
            log_dir: log_dir.to_path_buf(),
            watchdog,
        })
    }

    /// Starts `exe` with `args` under the name `name`, with the default
    /// watchdog and no extra environment.
    pub fn spawn(&mut self, name: &str, exe: &Path, args: &[String]) -> Result<()> {
        self.spawn_with(name, exe, args, &[], Some(self.watchdog))
    }

    /// Starts `exe` with `args` and the extra environment `env` under the
    /// name `name`; `watchdog` is its `WATCHDOG_USEC` (`None`: none).
    pub fn spawn_with(
        &mut self,
        name: &str,
        exe: &Path,
        args: &[String],
        env: &[(String, String)],
        watchdog: Option<Duration>,
    ) -> Result<()> {
        let child = self.start(name, exe, args, env, watchdog, false)?;
        self.list.retain(|c| c.name != name);
        self.list.push(child);
        Ok(())
    }

    /// Starts `name` again, with the executable, arguments and environment
    /// of its first start; its log is appended to. READY=1 must then come
    /// within `start_timeout`.
    pub fn restart(&mut self, name: &str, start_timeout: Duration) -> Result<()> {
        let i = self
            .list
            .iter()
            .position(|c| c.name == name)
            .with_context(|| format!("no child called {name}"))?;
        let old = &self.list[i];
        if old.exited.is_none() {
            bail!("{name} is still running");
        }
        let (exe, args, env, wd) = (
            old.exe.clone(),
            old.args.clone(),
            old.env.clone(),
            old.watchdog,
        );
        let mut child = self.start(name, &exe, &args, &env, wd, true)?;
        child.start_timeout = Some(start_timeout);
        self.list[i] = child;
        Ok(())
    }

    fn start(
        &self,
        name: &str,
        exe: &Path,
        args: &[String],
        env: &[(String, String)],
        watchdog: Option<Duration>,
        append: bool,
    ) -> Result<Child> {
        let sock_path = self.sock_dir.join(format!("{name}.sock"));
        let _ = std::fs::remove_file(&sock_path);
        let sock = UnixDatagram::bind(&sock_path)
            .with_context(|| format!("binding {}", sock_path.display()))?;
        sock.set_nonblocking(true)?;
        let log = self.log_dir.join(format!("{name}.log"));
        let out = std::fs::File::options()
            .create(true)
            .write(true)
            .append(append)
            .truncate(!append)
            .open(&log)
            .with_context(|| format!("creating {}", log.display()))?;
        let err = out.try_clone()?;
        let mut cmd = Command::new(exe);
        // A child outlives no launcher: should `uam sitl` itself be killed,
        // the kernel sends its children SIGTERM (they stop cleanly). A child
        // the watchdog aborts leaves no core file behind.
        // SAFETY: prctl and setrlimit are async-signal-safe; nothing else
        // runs between fork and exec.
        unsafe {
            cmd.pre_exec(|| {
                nix::sys::prctl::set_pdeathsig(nix::sys::signal::Signal::SIGTERM)
                    .map_err(std::io::Error::from)?;
                nix::sys::resource::setrlimit(nix::sys::resource::Resource::RLIMIT_CORE, 0, 0)
                    .map_err(std::io::Error::from)
            });
        }
        cmd.args(args)
            .env("NOTIFY_SOCKET", &sock_path)
            .env_remove("WATCHDOG_PID")
            .env_remove("WATCHDOG_USEC")
            .stdin(Stdio::null())
            .stdout(out)
            .stderr(err);
        if let Some(wd) = watchdog {
            cmd.env("WATCHDOG_USEC", wd.as_micros().to_string());
        }
        for (k, v) in env {
            cmd.env(k, v);
        }
        let proc = cmd
            .spawn()
            .with_context(|| format!("starting {}", exe.display()))?;
        Ok(Child {
            name: name.to_string(),
            proc,
            sock,
            sock_path,
            ready: false,
            status: None,
            last_ping: Instant::now(),
            log,
            exited: None,
            exe: exe.to_path_buf(),
            args: args.to_vec(),
            env: env.to_vec(),
            watchdog,
            started: Instant::now(),
            aborting: None,
            start_timeout: None,
            abort_grace: Duration::from_secs(1),
            stopped: false,
        })
    }

    /// Sends `sig` to `name` if it is running; `false` when it is not.
    pub fn signal(&mut self, name: &str, sig: Signal) -> bool {
        let Some(c) = self.list.iter_mut().find(|c| c.name == name) else {
            return false;
        };
        if c.exited.is_some() || c.proc.try_wait().ok().flatten().is_some() {
            return false;
        }
        let ok = kill(Pid::from_raw(c.proc.id() as i32), sig).is_ok();
        match sig {
            Signal::SIGSTOP if ok => c.stopped = true,
            Signal::SIGCONT if ok => c.stopped = false,
            _ => {}
        }
        ok
    }

    /// Continues `name` if a SIGSTOP stopped it, so that a signal sent to
    /// it is taken. A running child gets no SIGCONT: iceoryx2's signal
    /// handler keeps only the last signal, and a SIGCONT after a SIGTERM
    /// would hide the SIGTERM.
    pub fn continue_if_stopped(&mut self, name: &str) {
        if self.get(name).is_some_and(|c| c.stopped) {
            self.signal(name, Signal::SIGCONT);
        }
    }

    /// The process id of `name` while it runs.
    pub fn pid(&self, name: &str) -> Option<u32> {
        self.get(name)
            .filter(|c| c.exited.is_none())
            .map(|c| c.proc.id())
    }

    /// Reads every pending notification.
    pub fn poll(&mut self) {
        let mut buf = [0u8; 4096];
        for c in &mut self.list {
            while let Ok(n) = c.sock.recv(&mut buf) {
                for line in String::from_utf8_lossy(&buf[..n]).lines() {
                    match line {
                        "READY=1" => {
                            c.ready = true;
                            c.last_ping = Instant::now();
                        }
                        "WATCHDOG=1" => c.last_ping = Instant::now(),
                        l if l.starts_with("STATUS=") => {
                            c.status = Some(l["STATUS=".len()..].to_string())
                        }
                        _ => {}
                    }
                }
            }
        }
    }

    /// The child called `name`.
    pub fn get(&self, name: &str) -> Option<&Child> {
        self.list.iter().find(|c| c.name == name)
    }

    /// Waits until every child named in `names` sent `READY=1` (and, with
    /// `status`, a `STATUS=`), failing on a death or after `timeout`.
    pub fn wait_ready(
        &mut self,
        names: &[&str],
        need_status: bool,
        timeout: Duration,
    ) -> Result<()> {
        let start = Instant::now();
        loop {
            self.poll();
            if let Some(d) = self.check() {
                bail!("{d}");
            }
            let pending: Vec<&str> = names
                .iter()
                .copied()
                .filter(|n| {
                    self.get(n)
                        .is_none_or(|c| !c.ready || (need_status && c.status.is_none()))
                })
                .collect();
            if pending.is_empty() {
                return Ok(());
            }
            if start.elapsed() > timeout {
                bail!(
                    "{} did not report READY=1 within {:.0} s",
                    pending.join(", "),
                    timeout.as_secs_f64()
                );
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// The first child that has ended since the last call: exited, killed
    /// after its watchdog expired (SIGABRT, then SIGKILL after a grace, as
    /// systemd's `WatchdogSignal=` does), or killed because READY=1 did not
    /// come within its start timeout.
    pub fn check(&mut self) -> Option<Death> {
        for c in &mut self.list {
            if c.exited.is_some() {
                continue;
            }
            let pid = Pid::from_raw(c.proc.id() as i32);
            if let Ok(Some(st)) = c.proc.try_wait() {
                c.exited = Some(st);
                let (what, ending) = match c.aborting.take() {
                    Some((_, why, ending)) => (
                        format!(
                            "{why} and was killed ({})",
                            describe(st).trim_start_matches("was killed by signal ")
                        ),
                        ending,
                    ),
                    None => (describe(st), Ending::Exited(st)),
                };
                return Some(Death {
                    name: c.name.clone(),
                    what,
                    log: c.log.clone(),
                    ending,
                });
            }
            match &c.aborting {
                Some((t, ..)) => {
                    if t.elapsed() > c.abort_grace {
                        let _ = kill(pid, Signal::SIGKILL);
                    }
                }
                None => {
                    let why = match (c.ready, c.watchdog, c.start_timeout) {
                        (true, Some(wd), _) if c.last_ping.elapsed() > wd => Some((
                            format!("stopped pinging its watchdog for {:.1} s", wd.as_secs_f64()),
                            Ending::Watchdog,
                        )),
                        (false, _, Some(t)) if c.started.elapsed() > t => Some((
                            format!("did not report READY=1 within {:.0} s", t.as_secs_f64()),
                            Ending::Timeout,
                        )),
                        _ => None,
                    };
                    if let Some((why, ending)) = why {
                        let _ = kill(pid, Signal::SIGABRT);
                        // A stopped process only takes the signal once it runs.
                        if c.stopped {
                            c.stopped = false;
                            let _ = kill(pid, Signal::SIGCONT);
                        }
                        c.aborting = Some((Instant::now(), why, ending));
                    }
                }
            }
        }
        None
    }

    /// Exit status of `name` once it has exited.
    pub fn exited(&mut self, name: &str) -> Option<ExitStatus> {
        let c = self.list.iter_mut().find(|c| c.name == name)?;
        if c.exited.is_none() {
            c.exited = c.proc.try_wait().ok().flatten();
        }
        c.exited
    }

    /// Sends SIGTERM to every running child, waits up to `grace`, then SIGKILLs
    /// the rest. Returns the children that did not exit with status 0.
    pub fn stop_all(&mut self, grace: Duration) -> Vec<String> {
        for c in &mut self.list {
            if c.exited.is_none() && c.proc.try_wait().ok().flatten().is_none() {
                let pid = Pid::from_raw(c.proc.id() as i32);
                let _ = kill(pid, Signal::SIGTERM);
                // As systemd does: a stopped process takes SIGTERM once continued.
                if c.stopped {
                    c.stopped = false;
                    let _ = kill(pid, Signal::SIGCONT);
                }
            }
        }
        let start = Instant::now();
        let mut bad = Vec::new();
        for c in &mut self.list {
            let st = loop {
                if let Some(st) = c.exited {
                    break Some(st);
                }
                match c.proc.try_wait() {
                    Ok(Some(st)) => break Some(st),
                    Ok(None) if start.elapsed() < grace => {
                        std::thread::sleep(Duration::from_millis(10))
                    }
                    _ => {
                        let _ = c.proc.kill();
                        break c.proc.wait().ok();
                    }
                }
            };
            c.exited = st;
            if let Some(st) = st
                && !st.success()
            {
                bad.push(format!("{} {}", c.name, describe(st)));
            }
        }
        bad
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        self.stop_all(Duration::from_secs(3));
        for c in &self.list {
            let _ = std::fs::remove_file(&c.sock_path);
        }
        let _ = std::fs::remove_dir(&self.sock_dir);
    }
}

#[cfg(test)]
mod tail_tests {
    use super::tail_of;

    #[test]
    fn the_error_line_comes_first_when_a_backtrace_follows_it() {
        let log = "start\nError: runtime.cpus = [5]: refused\n\nStack backtrace:\n  0: a\n  1: b\n  2: c\n  3: d\n  4: e";
        let t = tail_of(log, 3);
        assert_eq!(
            t,
            "    Error: runtime.cpus = [5]: refused\n    ...\n      2: c\n      3: d\n      4: e"
        );
        // Within the tail already: the tail as it is.
        assert_eq!(tail_of("a\nError: x\nb", 5), "    a\n    Error: x\n    b");
        assert_eq!(tail_of("a\nb\nc", 2), "    b\n    c");
    }
}
