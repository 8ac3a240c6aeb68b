//! `uam-mavlink-bridge`: wires `plan/body_velocity` and the MAVLink link to
//! the bridge core; publishes `autopilot/state`, `trace/hops` and its health.
//! `mocap/body` goes to the autopilot as external vision (ODOMETRY) as each
//! sample arrives ([`uam_mavlink_bridge::vision`]).
//!
//! A receive thread blocks on the link and forwards decoded messages through
//! a channel. The wait loop wakes on a new reference (forwarded at once: core,
//! then the UDP send), on a poll timer (`POLL_HZ`, service clock) that hands
//! the received messages to the core and lets it stream, and on the
//! `rates.autopilot_hz` timer that publishes `autopilot/state` when new
//! telemetry arrived (a change of mode, arming or link is published at the
//! poll that sees it). Every decision uses the service clock (sim time with
//! `--clock sim`); nothing happens before that clock runs.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, mpsc};
use std::thread::JoinHandle;
use std::time::Duration;

use anyhow::Context;
use clap::Parser;
use uam_config::override_latch::OverrideLatch;
use uam_mavlink_bridge::link_watch::{LinkWatch, LinkWatchConfig};
use uam_mavlink_bridge::stack::{self, HopTracer, StateChange};
use uam_mavlink_bridge::stack_health::StackHealth;
use uam_mavlink_bridge::{
    Action, Bridge, BridgeConfig, EngagementState, VisionForwarder, link_config, ns_of_ms,
    vision_config,
};
use uam_mavlink_link::mavlink::dialects::common::MavSeverity;
use uam_mavlink_link::messages::statustext;
use uam_mavlink_link::{LinkConfig, MavHeader, MavLink, MavMessage, vision_odometry};
use uam_msgs::{HopTrace, NodeId, ServiceState, topics};
use uam_runtime::{CommonArgs, Flow, Publisher, Runtime, Timer, mono_ns};

#[derive(Parser, Debug)]
#[command(version, about = "MAVLink setpoint forwarder of the UAM flight stack")]
struct Cli {
    #[command(flatten)]
    common: CommonArgs,
}

/// Rate of the loop that takes the link's messages and advances the core, Hz
/// (service clock). References do not wait for it.
const POLL_HZ: f64 = 200.0;
/// Messages queued between the receive thread and the loop.
const RX_QUEUE: usize = 4096;
/// Longest block of the receive thread, so that it sees the stop flag.
const RX_TIMEOUT: Duration = Duration::from_millis(50);

type Rx = mpsc::Receiver<(MavHeader, MavMessage)>;

/// The link, replaced when it is reopened; `None` while the device is gone.
type Slot = Arc<Mutex<Option<Arc<MavLink>>>>;

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// The current link, if it is up.
fn current(slot: &Slot) -> Option<Arc<MavLink>> {
    lock(slot).clone()
}

/// How often the receive thread looks for a serial link's device node, ns.
const DEVICE_CHECK_NS: u64 = 100_000_000;

/// The device node of a `serial:<path>:<baud>` URL.
fn serial_device(url: &str) -> Option<std::path::PathBuf> {
    let rest = url.strip_prefix("serial:")?;
    let (path, _baud) = rest.rsplit_once(':')?;
    Some(std::path::PathBuf::from(path))
}

/// Reads the link until `stop`; counts messages that found the queue full.
/// Consecutive receive errors take the link down ([`LinkWatch`]); it is then
/// reopened with backoff from this thread.
fn spawn_receiver(
    slot: Slot,
    watch: Arc<Mutex<LinkWatch>>,
    link_cfg: LinkConfig,
    stop: Arc<AtomicBool>,
    overflow: Arc<AtomicU64>,
) -> anyhow::Result<(Rx, JoinHandle<()>)> {
    let (tx, rx) = mpsc::sync_channel(RX_QUEUE);
    let thread = std::thread::Builder::new()
        .name("mavlink-rx".into())
        .spawn(move || {
            let mut errors = 0u64;
            let device = serial_device(&link_cfg.url);
            let mut next_device_check = 0u64;
            while !stop.load(Ordering::Relaxed) {
                if let Some(dev) = &device
                    && mono_ns() >= next_device_check
                {
                    next_device_check = mono_ns() + DEVICE_CHECK_NS;
                    if current(&slot).is_some()
                        && !dev.exists()
                        && lock(&watch)
                            .on_device_missing(mono_ns(), format!("{} is gone", dev.display()))
                    {
                        tracing::error!(
                            "MAVLink device {} is gone: reopening with backoff",
                            dev.display()
                        );
                        *lock(&slot) = None;
                    }
                }
                let Some(link) = current(&slot) else {
                    let now = mono_ns();
                    if lock(&watch).should_try(now) {
                        match MavLink::open(&link_cfg) {
                            Ok(l) => {
                                tracing::warn!("MAVLink link {} reopened", link_cfg.url);
                                lock(&watch).on_opened();
                                *lock(&slot) = Some(Arc::new(l));
                            }
                            Err(e) => lock(&watch).on_open_failed(now, e.to_string()),
                        }
                    }
                    std::thread::sleep(Duration::from_millis(10));
                    continue;
                };
                match link.recv_timeout(RX_TIMEOUT) {
                    Ok(m) => {
                        lock(&watch).on_ok();
                        let Some(m) = m else { continue };
                        match tx.try_send(m) {
                            Ok(()) => {}
                            Err(mpsc::TrySendError::Full(_)) => {
                                overflow.fetch_add(1, Ordering::Relaxed);
                            }
                            Err(mpsc::TrySendError::Disconnected(_)) => break,
                        }
                    }
                    Err(e) => {
                        errors += 1;
                        if errors.is_power_of_two() {
                            tracing::warn!("MAVLink receive ({errors} errors so far): {e}");
                        }
                        if lock(&watch).on_error(mono_ns(), e.to_string()) {
                            tracing::error!(
                                "MAVLink link {} lost ({e}): reopening with backoff",
                                link_cfg.url
                            );
                            *lock(&slot) = None;
                        }
                        std::thread::sleep(Duration::from_millis(10));
                    }
                }
            }
        })
        .context("starting the MAVLink receive thread")?;
    Ok((rx, thread))
}

/// The link side of the loop: sends actions and publishes their hop traces.
struct Sender {
    slot: Slot,
    watch: Arc<Mutex<LinkWatch>>,
    /// Sends that failed in a row.
    failed_in_a_row: u32,
    tracer: HopTracer,
    hops: Publisher<HopTrace>,
    send_errors: u64,
}

impl Sender {
    fn send(&mut self, actions: impl IntoIterator<Item = Action>) {
        // The device is gone: nothing goes out until it is back.
        let Some(link) = current(&self.slot) else {
            return;
        };
        for a in actions {
            match link.send(a.message()) {
                Ok(0) => continue, // no peer yet (udpin): nothing left
                Ok(_) => self.failed_in_a_row = 0,
                Err(e) => {
                    // Writes that keep failing mean the device is gone too.
                    self.failed_in_a_row += 1;
                    if self.failed_in_a_row >= 3
                        && lock(&self.watch).on_device_missing(mono_ns(), e.to_string())
                    {
                        self.failed_in_a_row = 0;
                        tracing::error!("MAVLink link lost ({e}): reopening with backoff");
                        *lock(&self.slot) = None;
                        return;
                    }
                    self.send_errors += 1;
                    if self.send_errors.is_power_of_two() {
                        tracing::warn!("MAVLink send ({} errors so far): {e}", self.send_errors);
                    }
                    continue;
                }
            }
            let wire_ns = mono_ns();
            if let Action::SendSetpoint { source, .. } = a
                && let Some(h) = self.tracer.on_sent(source, wire_ns)
                && let Err(e) = self.hops.publish(h)
            {
                tracing::warn!("trace/hops: {}", e.report());
            }
        }
    }
}

/// Poll turns between two looks at the latch file (200 Hz: every 100 ms).
const LATCH_CHECK_EVERY: u32 = 20;

/// The core's override latch kept in step with its file.
struct LatchSync {
    latch: OverrideLatch,
    /// The file holds the core's latch (so its absence means "cleared").
    persisted: bool,
    turn: u32,
}

impl LatchSync {
    /// Persists a new override (retrying a failed write); lifts the core's
    /// latch once an operator removed the file.
    fn sync(&mut self, bridge: &mut Bridge, now: u64) {
        let fresh = bridge.take_new_override();
        if let Some(reason) = &fresh {
            tracing::warn!("override latched: {reason}");
            self.persisted = false;
        }
        self.turn += 1;
        if fresh.is_none() && self.turn < LATCH_CHECK_EVERY {
            return;
        }
        self.turn = 0;
        let Some(reason) = bridge.override_reason() else {
            return;
        };
        if !self.persisted {
            match self.latch.set(reason) {
                Ok(()) => self.persisted = true,
                Err(e) => tracing::error!(
                    "override latch {}: {e} (held in memory until this process ends)",
                    self.latch.path().display()
                ),
            }
        } else if self.latch.read().is_none() {
            tracing::warn!(
                "override cleared by an operator: the companion may ask for OFFBOARD again"
            );
            bridge.clear_override(now);
        }
    }
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    uam_runtime::init_logging();
    let airframe = cli.common.load_airframe().context("airframe")?;
    let mut bridge = Bridge::new(BridgeConfig::from_airframe(&airframe))?;
    // Bench keys on: the override latch must have a home, or nothing would
    // keep the companion from taking control again after a restart.
    let mut latch = if bridge.config().request_offboard {
        let file = OverrideLatch::locate(airframe.mavlink.override_dir.as_deref()).context(
            "mavlink.request_offboard is on but there is no directory for the override latch \
             ($RUNTIME_DIRECTORY, /run/uam or mavlink.override_dir)",
        )?;
        let persisted = file.read().is_some_and(|reason| {
            tracing::warn!(
                "override latched ({}): {reason}; the companion sends no mode or arm command \
                 until `uam override clear`",
                file.path().display()
            );
            bridge.restore_override(reason);
            true
        });
        tracing::warn!(
            "bench mode: the companion may ask for OFFBOARD{}",
            if bridge.config().request_arm {
                " and arm"
            } else {
                ""
            }
        );
        Some(LatchSync {
            latch: file,
            persisted,
            turn: 0,
        })
    } else {
        None
    };
    let link_cfg = link_config(&airframe)?;
    if link_cfg.signing.is_none() {
        tracing::warn!(
            "MAVLink link {} is unsigned (mavlink.allow_unsigned_serial): the serial wire \
             to the autopilot is the trust boundary; anything that can write to it can \
             command the vehicle",
            link_cfg.url
        );
    }
    let mut vision = VisionForwarder::new(vision_config(&airframe)?);
    let watch_cfg = LinkWatchConfig {
        give_up_after_ns: ns_of_ms(airframe.mavlink.link_timeout_ms).unwrap_or(0),
        ..LinkWatchConfig::default()
    };
    // A device that is not there yet (boot order, an adapter plugged late)
    // is waited for like one that went away.
    let first = match MavLink::open(&link_cfg) {
        Ok(l) => {
            tracing::info!(
                "MAVLink link {} (local {:?}), signing {}",
                link_cfg.url,
                l.local_addr(),
                if link_cfg.signing.is_some() {
                    "on"
                } else {
                    "off"
                }
            );
            Some(Arc::new(l))
        }
        Err(e) => {
            tracing::error!("opening the MAVLink link {}: {e}; retrying", link_cfg.url);
            None
        }
    };
    let watch = Arc::new(Mutex::new(LinkWatch::new(
        watch_cfg,
        first.is_some(),
        mono_ns(),
    )));
    let slot: Slot = Arc::new(Mutex::new(first));
    let fresh_ns = ns_of_ms(airframe.timeouts.autopilot_ms).unwrap_or(0);

    let mut rt = Runtime::new(
        "mavlink-bridge",
        NodeId::MavlinkBridge,
        &cli.common,
        &airframe,
    )?;
    // On the control path: `runtime.cpus` and `runtime.rt_priority` apply.
    uam_runtime::control_path(&airframe.runtime)?;
    let refs = rt.ipc().subscriber(&topics::PLAN_BODY_VELOCITY)?;
    let mocap = rt.ipc().subscriber(&topics::MOCAP_BODY)?;
    let mut state_pub = rt.ipc().publisher(&topics::AUTOPILOT_STATE)?;
    let mut out = Sender {
        slot: slot.clone(),
        watch: watch.clone(),
        failed_in_a_row: 0,
        tracer: HopTracer::default(),
        hops: rt.ipc().publisher(&topics::TRACE_HOPS)?,
        send_errors: 0,
    };
    let stop = Arc::new(AtomicBool::new(false));
    let overflow = Arc::new(AtomicU64::new(0));
    let (rx, rx_thread) = spawn_receiver(
        slot.clone(),
        watch.clone(),
        link_cfg.clone(),
        stop.clone(),
        overflow.clone(),
    )?;
    let health_subs = airframe
        .mavlink
        .stack_services
        .iter()
        .map(|s| rt.ipc().subscriber(&topics::health(s)))
        .collect::<Result<Vec<_>, _>>()?;
    let mut stack = StackHealth::new(
        &airframe.mavlink.stack_services,
        ns_of_ms(airframe.timeouts.service_health_ms).unwrap_or(0),
        mono_ns(),
    );
    let mut fatal: Option<String> = None;

    let refs_in = rt.attach(&refs);
    let mocap_in = rt.attach(&mocap);
    let mut vision_streaming = false;
    let poll = rt.timer(Timer::hz(POLL_HZ));
    let autopilot_out = rt.timer(Timer::hz(airframe.rates.autopilot_hz));
    let mut change = StateChange::default();
    let mut last_mode_key = None;
    let mut acks = 0u64;
    let mut last_state = EngagementState::NotStreaming;
    let mut last_lost = true;
    // The actions of one poll, the buffer reused: no allocation per reference.
    let mut actions: Vec<Action> = Vec::with_capacity(8);
    // The service clock's last reading, for the stop setpoint.
    let mut last_now: Option<u64> = None;
    let result = rt.spin(|ctx, ev| {
        last_now = ctx.now_ns().or(last_now);
        let Some(now) = ctx.now_ns() else {
            // Sim clock not running yet: nothing is decided, inputs are dropped.
            while refs.receive().is_some() {}
            while mocap.receive().is_some() {}
            while rx.try_recv().is_ok() {}
            return Flow::Continue;
        };
        if ev.is(refs_in) {
            while let Some(r) = refs.receive() {
                ctx.health.messages_in += 1;
                let checked = bridge.on_reference(now, stack::reference_of(&r.msg));
                out.tracer.on_reference(&r.msg, r.recv_ns, &checked);
            }
            bridge.poll_into(now, &mut actions);
            out.send(actions.drain(..));
        } else if ev.is(mocap_in) {
            while let Some(m) = mocap.receive() {
                ctx.health.messages_in += 1;
                if let (Some(pose), _) = vision.on_sample(now, &stack::body_sample_of(&m.msg)) {
                    actions.push(Action::Send(vision_odometry(&pose)));
                }
            }
            out.send(actions.drain(..));
        } else if ev.is(poll) {
            let mono = mono_ns();
            for (i, sub) in health_subs.iter().enumerate() {
                while let Some(h) = sub.receive() {
                    stack.on_health(i, mono, ServiceState::from_u64(h.msg.state));
                }
            }
            bridge.set_system_status(stack.system_status(mono));
            if let Some((severity, text)) = stack.change(mono) {
                if severity == MavSeverity::MAV_SEVERITY_INFO {
                    tracing::info!("stack health: {text}");
                } else {
                    tracing::warn!("stack health: {text}");
                }
                out.send(vec![Action::Send(statustext(severity, &text))]);
            }
            for (h, m) in rx.try_iter() {
                ctx.health.messages_in += 1;
                if matches!(m, MavMessage::COMMAND_ACK(_)) {
                    acks += 1;
                }
                bridge.on_message(now, &h, &m);
            }
            bridge.poll_into(now, &mut actions);
            out.send(actions.drain(..));
            // A change of mode, arming or link goes out at once, not at the
            // next autopilot/state period: the planner holds in this cycle.
            let view = bridge.autopilot();
            let key = view
                .heartbeat
                .map(|h| (h.value.custom_mode, h.value.armed, view.lost));
            if key != last_mode_key {
                last_mode_key = key;
                if change.changed(view)
                    && let Some(s) = stack::autopilot_state(view, now, fresh_ns)
                    && let Err(e) = state_pub.publish(s)
                {
                    tracing::warn!("autopilot/state: {}", e.report());
                }
            }
            if let Some(l) = &mut latch {
                l.sync(&mut bridge, now);
            }
            let status = bridge.status(now);
            if status.state != last_state {
                tracing::info!(
                    "engagement: {} → {}",
                    last_state.name(),
                    status.state.name()
                );
                last_state = status.state;
            }
            if vision.streaming(now) != vision_streaming {
                vision_streaming = !vision_streaming;
                let v = vision.stats();
                if vision_streaming {
                    tracing::info!(
                        "external vision to the autopilot (reset counter {})",
                        vision.reset_counter()
                    );
                } else {
                    tracing::warn!(
                        "no external vision to the autopilot: {} untracked, {} stale, {} future, \
                         {} non-finite samples so far",
                        v.untracked,
                        v.stale,
                        v.future,
                        v.non_finite
                    );
                }
            }
            if status.autopilot_lost != last_lost {
                if status.autopilot_lost {
                    tracing::warn!("autopilot heartbeat lost");
                } else {
                    tracing::info!("autopilot heartbeat received");
                }
                last_lost = status.autopilot_lost;
            }
            let link = current(&slot);
            let link_stats = link.as_ref().map(|l| l.stats()).unwrap_or_default();
            let local_port = link.as_ref().and_then(|l| l.local_addr()).map(|a| a.port());
            let w = lock(&watch).clone();
            if w.expired(mono) {
                fatal = Some(format!(
                    "no MAVLink link {} for {} ms (mavlink.link_timeout_ms): {}",
                    link_cfg.url,
                    w.down_for_ns(mono).unwrap_or(0) / 1_000_000,
                    w.last_error.as_deref().unwrap_or("unknown error")
                ));
                return Flow::Stop;
            }
            let h = &mut ctx.health;
            h.state = Some(if w.is_up() {
                stack::health_state(&status)
            } else {
                ServiceState::Error
            });
            h.flags = stack::health_flags(&status);
            h.counters = stack::health_counters(
                &status,
                &link_stats,
                acks,
                overflow.load(Ordering::Relaxed),
            )
            .to_slots();
            h.messages_out = link_stats.tx_messages;
            h.detail = stack::health_detail(&status, local_port);
            if link_stats.rx_bad_signature > 0 {
                h.detail = format!("{} bad-signature={}", h.detail, link_stats.rx_bad_signature);
            }
            if link_cfg.signing.is_none() {
                h.detail.push_str(" unsigned");
            }
            if let Some(d) = w.down_for_ns(mono) {
                h.detail = format!(
                    "link-down {} ms ({}) {}",
                    d / 1_000_000,
                    w.last_error.as_deref().unwrap_or("?"),
                    h.detail
                );
            }
            if w.reopens > 0 {
                h.detail = format!("{} reopens={}", h.detail, w.reopens);
            }
        } else if ev.is(autopilot_out) {
            let view = bridge.autopilot();
            if change.changed(view)
                && let Some(s) = stack::autopilot_state(view, now, fresh_ns)
                && let Err(e) = state_pub.publish(s)
            {
                tracing::warn!("autopilot/state: {}", e.report());
            }
        }
        Flow::Continue
    });
    // Whatever stopped the loop (SIGTERM, a lost link, an error): zero
    // velocity goes out first, so that PX4 holds until its failsafe.
    if let Some(link) = current(&slot) {
        let now = last_now.unwrap_or(0);
        match link.send(bridge.stop_setpoint(now).message()) {
            Ok(n) if n > 0 => tracing::info!("stopping: zero-velocity setpoint sent"),
            Ok(_) => tracing::info!("stopping: no autopilot heard, no setpoint sent"),
            Err(e) => tracing::warn!("stopping: the zero-velocity setpoint failed: {e}"),
        }
    }
    stop.store(true, Ordering::Relaxed);
    drop(rx);
    let _ = rx_thread.join();
    result?;
    if let Some(why) = fatal {
        // A non-zero exit: systemd restarts the unit, the journal says why.
        tracing::error!("{why}");
        anyhow::bail!(why);
    }
    Ok(())
}
