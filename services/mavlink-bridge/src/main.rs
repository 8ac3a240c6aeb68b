//! `uam-mavlink-bridge`: wires `plan/body_velocity` and the MAVLink link to
//! the bridge core; publishes `autopilot/state`, `trace/hops` and its health.
//!
//! A receive thread blocks on the link and forwards decoded messages through
//! a channel. The wait loop wakes on a new reference (forwarded at once: core,
//! then the UDP send), on a poll timer (`POLL_HZ`, service clock) that hands
//! the received messages to the core and lets it stream, and on the
//! `rates.autopilot_hz` timer that publishes `autopilot/state` when new
//! telemetry arrived. Every decision uses the service clock (sim time with
//! `--clock sim`); nothing happens before that clock runs.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, mpsc};
use std::thread::JoinHandle;
use std::time::Duration;

use anyhow::Context;
use clap::Parser;
use uam_mavlink_bridge::stack::{self, HopTracer, StateChange};
use uam_mavlink_bridge::{Action, Bridge, BridgeConfig, EngagementState, link_config, ns_of_ms};
use uam_mavlink_link::{MavHeader, MavLink, MavMessage};
use uam_msgs::{HopTrace, NodeId, topics};
use uam_runtime::{CommonArgs, Event, Flow, Publisher, Runtime, Timer, mono_ns};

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

/// Reads the link until `stop`; counts messages that found the queue full.
fn spawn_receiver(
    link: Arc<MavLink>,
    stop: Arc<AtomicBool>,
    overflow: Arc<AtomicU64>,
) -> anyhow::Result<(Rx, JoinHandle<()>)> {
    let (tx, rx) = mpsc::sync_channel(RX_QUEUE);
    let thread = std::thread::Builder::new()
        .name("mavlink-rx".into())
        .spawn(move || {
            let mut errors = 0u64;
            while !stop.load(Ordering::Relaxed) {
                match link.recv_timeout(RX_TIMEOUT) {
                    Ok(Some(m)) => match tx.try_send(m) {
                        Ok(()) => {}
                        Err(mpsc::TrySendError::Full(_)) => {
                            overflow.fetch_add(1, Ordering::Relaxed);
                        }
                        Err(mpsc::TrySendError::Disconnected(_)) => break,
                    },
                    Ok(None) => {}
                    Err(e) => {
                        errors += 1;
                        if errors.is_power_of_two() {
                            tracing::warn!("MAVLink receive ({errors} errors so far): {e}");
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
    link: Arc<MavLink>,
    tracer: HopTracer,
    hops: Publisher<HopTrace>,
    send_errors: u64,
}

impl Sender {
    fn send(&mut self, actions: Vec<Action>) {
        for a in actions {
            match self.link.send(a.message()) {
                Ok(0) => continue, // no peer yet (udpin): nothing left
                Ok(_) => {}
                Err(e) => {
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
                tracing::warn!("trace/hops: {e}");
            }
        }
    }
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    uam_runtime::init_logging();
    let airframe = cli.common.load_airframe().context("airframe")?;
    let mut bridge = Bridge::new(BridgeConfig::from_airframe(&airframe))?;
    let link_cfg = link_config(&airframe)?;
    let link =
        Arc::new(MavLink::open(&link_cfg).with_context(|| format!("opening {}", link_cfg.url))?);
    let local_port = link.local_addr().map(|a| a.port());
    tracing::info!(
        "MAVLink link {} (local {:?}), signing {}",
        link_cfg.url,
        link.local_addr(),
        if link_cfg.signing.is_some() {
            "on"
        } else {
            "off"
        }
    );
    let fresh_ns = ns_of_ms(airframe.timeouts.autopilot_ms).unwrap_or(0);

    let mut rt = Runtime::new(
        "mavlink-bridge",
        NodeId::MavlinkBridge,
        &cli.common,
        &airframe,
    )?;
    let refs = rt.ipc().subscriber(&topics::PLAN_BODY_VELOCITY)?;
    let mut state_pub = rt.ipc().publisher(&topics::AUTOPILOT_STATE)?;
    let mut out = Sender {
        link: link.clone(),
        tracer: HopTracer::default(),
        hops: rt.ipc().publisher(&topics::TRACE_HOPS)?,
        send_errors: 0,
    };
    let stop = Arc::new(AtomicBool::new(false));
    let overflow = Arc::new(AtomicU64::new(0));
    let (rx, rx_thread) = spawn_receiver(link.clone(), stop.clone(), overflow.clone())?;

    let mut timers = [Timer::hz(POLL_HZ), Timer::hz(airframe.rates.autopilot_hz)];
    let mut change = StateChange::default();
    let mut acks = 0u64;
    let mut last_state = EngagementState::NotStreaming;
    let mut last_lost = true;
    let result = rt.run(&[&refs], &mut timers, |ctx, ev| {
        let Some(now) = ctx.now_ns() else {
            // Sim clock not running yet: nothing is decided, inputs are dropped.
            while refs.receive().is_some() {}
            while rx.try_recv().is_ok() {}
            return Flow::Continue;
        };
        match ev {
            Event::Input(_) => {
                while let Some(r) = refs.receive() {
                    ctx.health.messages_in += 1;
                    let checked = bridge.on_reference(now, stack::reference_of(&r.msg));
                    out.tracer.on_reference(&r.msg, r.recv_ns, &checked);
                }
                out.send(bridge.poll(now));
            }
            Event::Timer(0) => {
                for (h, m) in rx.try_iter() {
                    ctx.health.messages_in += 1;
                    if matches!(m, MavMessage::COMMAND_ACK(_)) {
                        acks += 1;
                    }
                    bridge.on_message(now, &h, &m);
                }
                out.send(bridge.poll(now));
                let status = bridge.status(now);
                if status.state != last_state {
                    tracing::info!(
                        "engagement: {} → {}",
                        last_state.name(),
                        status.state.name()
                    );
                    last_state = status.state;
                }
                if status.autopilot_lost != last_lost {
                    if status.autopilot_lost {
                        tracing::warn!("autopilot heartbeat lost");
                    } else {
                        tracing::info!("autopilot heartbeat received");
                    }
                    last_lost = status.autopilot_lost;
                }
                let link_stats = link.stats();
                let h = &mut ctx.health;
                h.state = Some(stack::health_state(&status));
                h.flags = stack::health_flags(&status);
                h.counters = stack::health_counters(
                    &status,
                    &link_stats,
                    acks,
                    overflow.load(Ordering::Relaxed),
                );
                h.messages_out = link_stats.tx_messages;
                h.detail = stack::health_detail(&status, local_port);
            }
            Event::Timer(_) => {
                let view = bridge.autopilot();
                if change.changed(view)
                    && let Some(s) = stack::autopilot_state(view, now, fresh_ns)
                    && let Err(e) = state_pub.publish(s)
                {
                    tracing::warn!("autopilot/state: {e}");
                }
            }
        }
        Flow::Continue
    });
    stop.store(true, Ordering::Relaxed);
    drop(rx);
    let _ = rx_thread.join();
    result?;
    Ok(())
}
