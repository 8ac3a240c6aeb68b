//! Helpers of the process tests: start `uam-mocap`, collect its stderr,
//! feed a simulated server, wait for poses.

#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use uam_mocap_server::ServedBody;
use uam_msgs::{Health, MocapPose, ServiceState, topics};
use uam_runtime::{Ipc, Received, Subscriber};
use uam_test_support::ChildGuard;

/// A running `uam-mocap` and what it wrote on stderr so far.
pub struct Service {
    pub child: ChildGuard,
    pub stderr: Arc<Mutex<String>>,
    reader: Option<JoinHandle<()>>,
}

impl Service {
    /// Starts `uam-mocap --ipc-prefix prefix --set s...`.
    pub fn start(prefix: &str, sets: &[String]) -> Service {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_uam-mocap"));
        cmd.args(["--ipc-prefix", prefix])
            .env_remove("NOTIFY_SOCKET")
            .env_remove("WATCHDOG_USEC")
            .env_remove("UAM_AIRFRAME")
            .env_remove("UAM_CLOCK")
            .env("RUST_LOG", "info")
            .stdout(Stdio::null())
            .stderr(Stdio::piped());
        for s in sets {
            cmd.args(["--set", s]);
        }
        let mut child = ChildGuard::spawn(&mut cmd).expect("run uam-mocap");
        let stderr = Arc::new(Mutex::new(String::new()));
        let pipe = child.child_mut().stderr.take().expect("piped stderr");
        let sink = Arc::clone(&stderr);
        let reader = std::thread::spawn(move || {
            for line in BufReader::new(pipe).lines().map_while(Result::ok) {
                let mut s = sink.lock().unwrap();
                s.push_str(&line);
                s.push('\n');
            }
        });
        Service {
            child,
            stderr,
            reader: Some(reader),
        }
    }

    /// Waits until stderr contains `text`.
    pub fn wait_stderr(&self, text: &str, timeout: Duration) -> bool {
        uam_test_support::wait_for(timeout, || {
            self.stderr.lock().unwrap().contains(text).then_some(())
        })
        .is_some()
    }

    /// Stderr so far.
    pub fn err(&self) -> String {
        self.stderr.lock().unwrap().clone()
    }
}

impl Drop for Service {
    fn drop(&mut self) {
        let _ = self.child.kill();
        if let Some(r) = self.reader.take() {
            let _ = r.join();
        }
    }
}

/// A body as a server sends it.
pub fn body(name: &str, p: [f64; 3], q: [f64; 4], tracked: bool) -> ServedBody {
    ServedBody {
        name: name.into(),
        position_m: p,
        quat_xyzw: q,
        tracked,
    }
}

/// Publishes the current frame through `publish` every 5 ms on a thread.
pub struct Feeder {
    pub frame: Arc<Mutex<Vec<ServedBody>>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Feeder {
    pub fn start<S: Send + Sync + 'static>(
        server: Arc<S>,
        frame: Vec<ServedBody>,
        publish: fn(&S, &[ServedBody]),
    ) -> Feeder {
        let frame = Arc::new(Mutex::new(frame));
        let stop = Arc::new(AtomicBool::new(false));
        let (f, s) = (Arc::clone(&frame), Arc::clone(&stop));
        let thread = std::thread::spawn(move || {
            while !s.load(Ordering::Relaxed) {
                let bodies = f.lock().unwrap().clone();
                publish(&server, &bodies);
                std::thread::sleep(Duration::from_millis(5));
            }
        });
        Feeder {
            frame,
            stop,
            thread: Some(thread),
        }
    }

    pub fn set(&self, frame: Vec<ServedBody>) {
        *self.frame.lock().unwrap() = frame;
    }

    /// Stops feeding and drops the thread's handle on the server.
    pub fn stop(mut self) {
        self.halt();
    }

    fn halt(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Feeder {
    fn drop(&mut self) {
        self.halt();
    }
}

/// The test's view of the stack: the mocap topics and the health.
pub struct Stack {
    pub ipc: Ipc,
    pub body: Subscriber<MocapPose>,
    pub target: Subscriber<MocapPose>,
    pub health: Subscriber<Health>,
}

impl Stack {
    pub fn open(prefix: &str) -> Stack {
        let ipc = Ipc::new(&format!("{prefix}/mocap-test"), prefix).expect("ipc");
        Stack {
            body: ipc.subscriber(&topics::MOCAP_BODY).expect("mocap/body"),
            target: ipc.subscriber(&topics::MOCAP_TARGET).expect("mocap/target"),
            health: ipc.subscriber(&topics::health("mocap")).expect("health"),
            ipc,
        }
    }

    /// Waits for a pose on `sub` that passes `ok`; the last one seen on failure.
    pub fn wait_pose(
        sub: &Subscriber<MocapPose>,
        timeout: Duration,
        ok: impl Fn(&MocapPose) -> bool,
    ) -> Result<Received<MocapPose>, Box<Option<MocapPose>>> {
        let start = Instant::now();
        let mut last = None;
        while start.elapsed() < timeout {
            while let Some(r) = sub.receive() {
                if ok(&r.msg) {
                    return Ok(r);
                }
                last = Some(r.msg);
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        Err(Box::new(last))
    }

    /// Waits for a health report in `state`; the last one seen on failure.
    pub fn wait_health(
        &self,
        state: ServiceState,
        timeout: Duration,
    ) -> Result<Health, Box<Option<Health>>> {
        let start = Instant::now();
        let mut last = None;
        while start.elapsed() < timeout {
            while let Some(r) = self.health.receive() {
                if ServiceState::from_u64(r.msg.state) == state {
                    return Ok(r.msg);
                }
                last = Some(r.msg);
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        Err(Box::new(last))
    }
}

/// True when `a` and `b` agree to `tol` in every element.
pub fn near(a: &[f64], b: &[f64], tol: f64) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
}

/// `--set` arguments from `key=value` pairs.
pub fn sets(pairs: &[&str]) -> Vec<String> {
    pairs.iter().map(|s| format!("mocap.{s}")).collect()
}
