//! `uam-mocap`: a receive thread talks to the motion-capture server and
//! publishes `mocap/body` and `mocap/target`; the main thread runs the
//! wait loop (health, sd_notify, watchdog, SIGTERM).

mod rx;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use clap::Parser;
use uam_msgs::NodeId;
use uam_runtime::{CommonArgs, Flow, Runtime, Timer, mono_ns};

use uam_mocap::{EXIT_NO_MOCAP, LinkHealth, Settings};

#[derive(Parser, Debug)]
#[command(
    version,
    about = "Motion capture (VRPN or NatNet) for the UAM flight stack",
    after_help = "The server and the rigid bodies come from the airframe's [mocap] table, e.g.\n  \
                  uam-mocap --set mocap.kind=vrpn --set mocap.host=127.0.0.1 \
                  --set mocap.body=body --set mocap.target=target\n\
                  With mocap.kind = \"none\" it exits with status 2."
)]
struct Cli {
    #[command(flatten)]
    common: CommonArgs,
}

/// How long a stop waits for the receive thread (it checks every 50 ms,
/// but a connection attempt may hold it up to 1.5 s).
const JOIN_TIMEOUT: Duration = Duration::from_secs(2);

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    uam_runtime::init_logging();
    let airframe = cli.common.load_airframe().context("airframe")?;
    let settings = match Settings::from_airframe(&airframe) {
        Ok(s) => s,
        Err(e) => {
            tracing::error!("{e}");
            eprintln!("uam-mocap: {e}");
            std::process::exit(EXIT_NO_MOCAP);
        }
    };
    let mut rt = Runtime::new("mocap", NodeId::Mocap, &cli.common, &airframe)?;
    // On the control path: `runtime.cpus` and `runtime.rt_priority` apply.
    uam_runtime::control_path(&airframe.runtime)?;
    tracing::info!(
        "{} server: {}; rigid bodies mocap.body = {:?}, mocap.target = {:?}; up axis {:?}",
        settings.kind.name(),
        settings.address_keys(),
        settings.names[0],
        settings.names[1],
        airframe.mocap.up_axis,
    );
    let health = Arc::new(Mutex::new(LinkHealth::new(
        settings.kind.name(),
        &settings.host,
    )));
    let stop = Arc::new(AtomicBool::new(false));
    let thread = {
        let rx = rx::Rx {
            settings,
            prefix: cli.common.ipc_prefix.clone(),
            clock: cli.common.clock,
            sim_tick_ns: (1e9 / airframe.rates.sim_clock_hz) as u64,
            health: Arc::clone(&health),
            stop: Arc::clone(&stop),
        };
        std::thread::Builder::new()
            .name("mocap-rx".into())
            .spawn(move || rx::run(rx))
            .context("starting the receive thread")?
    };
    let (state, detail) = health
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .report(mono_ns());
    rt.ctx().health.state = Some(state);
    rt.ctx().health.detail = detail;
    let report_tick = rt.timer(Timer::hz(airframe.rates.health_hz));
    let result = rt.spin(|ctx, ev| {
        if thread.is_finished() {
            return Flow::Stop;
        }
        if ev.is(report_tick) {
            let mut h = health.lock().unwrap_or_else(|p| p.into_inner());
            let (state, detail) = h.report(mono_ns());
            ctx.health.state = Some(state);
            ctx.health.detail = detail;
            ctx.health.counters = h.counters.to_slots();
            ctx.health.messages_out = h.counters.published;
        }
        Flow::Continue
    });
    stop.store(true, Ordering::Relaxed);
    let deadline = Instant::now() + JOIN_TIMEOUT;
    while !thread.is_finished() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(10));
    }
    result?;
    if !thread.is_finished() {
        bail!("the receive thread did not stop within {JOIN_TIMEOUT:?}");
    }
    match thread.join() {
        Ok(r) => r.context("receive thread")?,
        Err(_) => bail!("the receive thread panicked"),
    }
    Ok(())
}
