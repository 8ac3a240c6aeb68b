//! The wait loop: sleep on a WaitSet until an input arrives or a timer is
//! due; health, sd_notify and clean shutdown around it.

use crate::clock::{Clock, ClockMode, mono_ns};
use crate::ports::{Ipc, Publisher, Subscriber};
use crate::{CommonArgs, RuntimeError};
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use std::time::Duration;
use uam_config::Airframe;
use uam_msgs::{Health, Message, NodeId, ServiceState, Text, topics};

/// Something the wait loop can sleep on: a subscriber's wake-up listener.
pub trait Input {
    /// The listener to attach.
    fn listener(&self) -> &Listener<ipc::Service>;
    /// Consumes pending wake-ups.
    fn clear_wakeups(&self);
}

impl<T: Message> Input for Subscriber<T> {
    fn listener(&self) -> &Listener<ipc::Service> {
        Subscriber::listener(self)
    }
    fn clear_wakeups(&self) {
        Subscriber::clear_wakeups(self)
    }
}

/// Why the callback is called. Compare it with the handle that
/// [`Runtime::attach`] or [`Runtime::timer`] returned: `ev.is(state_in)`,
/// `ev == tick`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Event {
    /// The input at this position (attachment order for [`Runtime::spin`],
    /// the slice's order for [`Runtime::run`]) has new messages: receive
    /// them all.
    Input(usize),
    /// The timer at this position is due.
    Timer(usize),
}

impl Event {
    /// True when this event comes from `handle` (an [`InputId`] or a [`TimerId`]).
    pub fn is(self, handle: impl Into<Event>) -> bool {
        self == handle.into()
    }
}

/// The shortest wall time between two health messages sent because the
/// state changed, ns (a state that flaps goes out at most at 100 Hz).
const HEALTH_CHANGE_MIN_NS: u64 = 10_000_000;

/// The handle of an input attached with [`Runtime::attach`]: compare events
/// with it to learn which input has messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct InputId(usize);

/// The handle of a timer added with [`Runtime::timer`]: compare events with
/// it to learn which timer is due.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct TimerId(usize);

impl From<InputId> for Event {
    fn from(id: InputId) -> Event {
        Event::Input(id.0)
    }
}

impl From<TimerId> for Event {
    fn from(id: TimerId) -> Event {
        Event::Timer(id.0)
    }
}

impl PartialEq<InputId> for Event {
    fn eq(&self, id: &InputId) -> bool {
        self.is(*id)
    }
}

impl PartialEq<TimerId> for Event {
    fn eq(&self, id: &TimerId) -> bool {
        self.is(*id)
    }
}

/// What the loop does after a callback.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    /// Keep going.
    Continue,
    /// Leave the loop (clean shutdown, exit status 0).
    Stop,
}

/// A periodic timer in the service's clock (sim time in sim-clock mode).
#[derive(Debug, Clone)]
pub struct Timer {
    period_ns: u64,
    next_ns: Option<u64>,
}

impl Timer {
    /// A timer firing every `period`; the first time one period after the loop starts.
    pub fn every(period: Duration) -> Self {
        Timer {
            period_ns: (period.as_nanos() as u64).max(1),
            next_ns: None,
        }
    }

    /// A timer firing at `hz`.
    pub fn hz(hz: f64) -> Self {
        Self::every(Duration::from_secs_f64(1.0 / hz.max(1e-6)))
    }

    /// The period, ns.
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// Time until due, ns (0 when due); arms the timer on first use.
    fn until(&mut self, now: u64) -> u64 {
        let next = *self.next_ns.get_or_insert(now + self.period_ns);
        next.saturating_sub(now)
    }

    /// Fires if due, and schedules the next time (skipping missed periods).
    fn fire(&mut self, now: u64) -> bool {
        if self.until(now) > 0 {
            return false;
        }
        let next = self.next_ns.unwrap_or(now) + self.period_ns;
        self.next_ns = Some(if next <= now {
            now + self.period_ns
        } else {
            next
        });
        true
    }
}

/// The health a service reports; the loop publishes it at the configured rate.
#[derive(Debug, Clone, Default)]
pub struct HealthReport {
    /// Life-cycle state.
    pub state: Option<ServiceState>,
    /// Service-specific flags.
    pub flags: u64,
    /// Service-specific counters.
    pub counters: [u64; 8],
    /// Inputs handled.
    pub messages_in: u64,
    /// Outputs sent.
    pub messages_out: u64,
    /// A short detail.
    pub detail: String,
}

/// What a callback can reach: the clock and the health report.
pub struct Ctx {
    clock: Clock,
    /// The health to publish.
    pub health: HealthReport,
    node_id: NodeId,
}

impl Ctx {
    /// Now in the service's clock, ns (`None` in sim mode before the first tick).
    pub fn now_ns(&mut self) -> Option<u64> {
        self.clock.now_ns()
    }

    /// The clock.
    pub fn clock(&mut self) -> &mut Clock {
        &mut self.clock
    }

    /// The node id of this service.
    pub fn node_id(&self) -> NodeId {
        self.node_id
    }
}

/// A running service: its IPC node, clock, health publisher, sd_notify
/// state, and the inputs and timers its loop waits on. `'a` is the borrow of
/// the attached inputs: they outlive the loop.
pub struct Runtime<'a> {
    ipc: Ipc,
    inputs: Vec<&'a dyn Input>,
    timers: Vec<Timer>,
    ctx: Ctx,
    service: String,
    health_pub: Publisher<Health>,
    health_period: Duration,
    watchdog_period: Option<Duration>,
    spin_ns: u64,
}

/// When an input's messages came, to expect the next one: the last
/// arrival and a running mean of the period (monotonic ns).
#[derive(Debug, Clone, Copy, Default)]
struct Arrivals {
    last_ns: Option<u64>,
    period_ns: f64,
}

/// Periods outside this range are not taken as periodic, ns.
const PERIODIC_NS: std::ops::RangeInclusive<f64> = 100_000.0..=1_000_000_000.0;

impl Arrivals {
    fn note(&mut self, mono: u64) {
        if let Some(last) = self.last_ns {
            let dt = mono.saturating_sub(last) as f64;
            if !PERIODIC_NS.contains(&dt) {
                // A gap or a burst: start the mean again.
                self.period_ns = 0.0;
            } else if self.period_ns == 0.0 {
                self.period_ns = dt;
            } else {
                self.period_ns += (dt - self.period_ns) / 8.0;
            }
        }
        self.last_ns = Some(mono);
    }

    /// The expected next arrival, once a period is known.
    fn expected_ns(&self) -> Option<u64> {
        let last = self.last_ns?;
        PERIODIC_NS
            .contains(&self.period_ns)
            .then(|| last + self.period_ns as u64)
    }
}

/// Busy-polls `inputs` until one has a wake-up or `until_ns` (monotonic);
/// the positions of those that have one go in `fired`.
fn poll_inputs(inputs: &[&dyn Input], until_ns: u64, fired: &mut Vec<usize>) {
    loop {
        for (i, input) in inputs.iter().enumerate() {
            if input.listener().try_wait(|_| {}).is_ok_and(|n| n > 0) {
                fired.push(i);
            }
        }
        if !fired.is_empty() || mono_ns() >= until_ns {
            return;
        }
        std::hint::spin_loop();
    }
}

impl<'a> Runtime<'a> {
    /// Sets up a service named `service` (`estimator`, ...): its node, its
    /// clock and its health topic. Fails with
    /// [`RuntimeError::AlreadyRunning`] when the same service of the same
    /// stack (IPC prefix) is alive already.
    pub fn new(
        service: &str,
        node_id: NodeId,
        args: &CommonArgs,
        airframe: &Airframe,
    ) -> Result<Self, RuntimeError> {
        let ipc = Ipc::new(
            &crate::ports::node_name(&args.ipc_prefix, service),
            &args.ipc_prefix,
        )?;
        ipc.ensure_sole(service)?;
        let clock = match args.clock {
            ClockMode::Monotonic => Clock::monotonic(),
            ClockMode::Sim => {
                let tick = (1e9 / airframe.rates.sim_clock_hz) as u64;
                Clock::sim(ipc.subscriber(&topics::SIM_CLOCK)?, tick)
            }
        };
        let health_pub = ipc.publisher(&topics::health(service))?;
        let watchdog_period = sd_notify::watchdog_enabled().map(|d| d / 2);
        Ok(Runtime {
            ipc,
            inputs: Vec::new(),
            timers: Vec::new(),
            ctx: Ctx {
                clock,
                health: HealthReport::default(),
                node_id,
            },
            service: service.to_string(),
            health_pub,
            health_period: Duration::from_secs_f64(1.0 / airframe.rates.health_hz),
            watchdog_period,
            spin_ns: u64::from(airframe.runtime.spin_us) * 1000,
        })
    }

    /// Sets the busy-poll window (`runtime.spin_us` of the airframe by
    /// default; zero sleeps until woken). See [`uam_config::RuntimeWait`].
    pub fn set_spin(&mut self, spin: Duration) {
        self.spin_ns = spin.as_nanos() as u64;
    }

    /// Adds `input` to what [`spin`](Self::spin) waits on. The callback gets
    /// an [`Event`] equal to the returned handle when it has messages.
    pub fn attach(&mut self, input: &'a dyn Input) -> InputId {
        self.inputs.push(input);
        InputId(self.inputs.len() - 1)
    }

    /// Adds `timer` to [`spin`](Self::spin)'s timers. The callback gets an
    /// [`Event`] equal to the returned handle when it is due.
    pub fn timer(&mut self, timer: Timer) -> TimerId {
        self.timers.push(timer);
        TimerId(self.timers.len() - 1)
    }

    /// The IPC node, for creating ports.
    pub fn ipc(&self) -> &Ipc {
        &self.ipc
    }

    /// The callback context (clock, health) outside the loop.
    pub fn ctx(&mut self) -> &mut Ctx {
        &mut self.ctx
    }

    /// The service name.
    pub fn service(&self) -> &str {
        &self.service
    }

    /// Publishes the health now; returns the state it published.
    fn publish_health(&mut self, state: ServiceState) -> ServiceState {
        let h = &self.ctx.health;
        let published = h.state.unwrap_or(state);
        let mut m = Health {
            node_id: self.ctx.node_id as u64,
            state: published as u64,
            flags: h.flags,
            counters: h.counters,
            messages_in: h.messages_in,
            messages_out: h.messages_out,
            detail: Text::new(&h.detail),
            ..Default::default()
        };
        let mono = mono_ns();
        m.header.stamp_ns = self.ctx.clock.now_ns().unwrap_or(0);
        m.header.trace = crate::trace::start(0, self.ctx.node_id, mono, mono);
        if let Err(e) = self.health_pub.publish(m) {
            tracing::warn!("health: {}", e.report());
        }
        published
    }

    /// Runs the loop over the inputs and timers registered with
    /// [`attach`](Self::attach) and [`timer`](Self::timer), until
    /// SIGTERM/SIGINT or a callback returns [`Flow::Stop`]. Sends `READY=1`
    /// first, `WATCHDOG=1` at half of `WATCHDOG_USEC`, and `STOPPING=1` last.
    /// Inputs with messages are called back in attachment order, then due
    /// timers in the order they were added.
    pub fn spin<F>(&mut self, f: F) -> Result<(), RuntimeError>
    where
        F: FnMut(&mut Ctx, Event) -> Flow,
    {
        let inputs = std::mem::take(&mut self.inputs);
        let mut timers = std::mem::take(&mut self.timers);
        let result = self.run(&inputs, &mut timers, f);
        self.inputs = inputs;
        self.timers = timers;
        result
    }

    /// The same loop as [`spin`](Self::spin) over a list built at run time
    /// (a fan-in over a dynamic set of topics): [`Event::Input`] and
    /// [`Event::Timer`] carry positions in `inputs` and `timers`. Inputs and
    /// timers registered with [`attach`](Self::attach) and
    /// [`timer`](Self::timer) are not waited on here.
    pub fn run<F>(
        &mut self,
        inputs: &[&dyn Input],
        timers: &mut [Timer],
        mut f: F,
    ) -> Result<(), RuntimeError>
    where
        F: FnMut(&mut Ctx, Event) -> Flow,
    {
        let waitset = WaitSetBuilder::new()
            .create::<ipc::Service>()
            .map_err(|e| RuntimeError::ipc("create waitset", e))?;
        let mut guards = Vec::with_capacity(inputs.len());
        for i in inputs {
            guards.push(
                waitset
                    .attach_notification(i.listener())
                    .map_err(|e| RuntimeError::ipc("attach listener", e))?,
            );
        }
        // A wall-clock interval keeps the WaitSet non-empty and bounds every sleep.
        let max_sleep = Duration::from_millis(50);
        let _tick = waitset
            .attach_interval(max_sleep)
            .map_err(|e| RuntimeError::ipc("attach interval", e))?;
        let _ = sd_notify::notify(&[sd_notify::NotifyState::Ready]);
        tracing::info!("{} ready", self.service);
        let mut last_state = self.publish_health(ServiceState::Ok);
        let mut last_health = mono_ns();
        let mut fired: Vec<usize> = Vec::with_capacity(inputs.len());
        let mut next_health = mono_ns() + self.health_period.as_nanos() as u64;
        let mut next_watchdog = self
            .watchdog_period
            .map(|p| mono_ns() + p.as_nanos() as u64);
        let _ = self
            .watchdog_period
            .map(|_| sd_notify::notify(&[sd_notify::NotifyState::Watchdog]));
        let mut stop = false;
        let spin_ns = self.spin_ns;
        let mut arrivals = vec![Arrivals::default(); inputs.len()];
        // Poll after a message until then (spinning only).
        let mut poll_after_ns = 0u64;
        while !stop {
            // Sleep until the earliest of: a timer, health, watchdog, max_sleep.
            let now = self.ctx.clock.now_ns();
            let speed = self.ctx.clock.speed();
            let mono = mono_ns();
            let mut sleep = max_sleep;
            match now {
                Some(now) => {
                    for t in timers.iter_mut() {
                        let wall = Duration::from_nanos((t.until(now) as f64 / speed) as u64);
                        sleep = sleep.min(wall);
                    }
                }
                None => sleep = sleep.min(Duration::from_millis(5)),
            }
            sleep = sleep.min(Duration::from_nanos(next_health.saturating_sub(mono)));
            if let Some(w) = next_watchdog {
                sleep = sleep.min(Duration::from_nanos(w.saturating_sub(mono)));
            }
            fired.clear();
            if spin_ns > 0 {
                // Poll through the window after the last message, and
                // through each periodic input's window around its
                // expected arrival; sleep until the next window opens.
                let mono = mono_ns();
                let mut until = poll_after_ns;
                for a in &arrivals {
                    let Some(e) = a.expected_ns() else { continue };
                    let open = e.saturating_sub(spin_ns);
                    if open <= mono {
                        until = until.max(e + spin_ns);
                    } else {
                        sleep = sleep.min(Duration::from_nanos(open - mono));
                    }
                }
                let until = until.min(mono + sleep.as_nanos() as u64);
                if until > mono {
                    poll_inputs(inputs, until, &mut fired);
                    sleep = Duration::from_nanos(
                        (mono + sleep.as_nanos() as u64).saturating_sub(mono_ns()),
                    );
                }
            }
            let result = if !fired.is_empty() {
                Ok(WaitSetRunResult::AllEventsHandled)
            } else {
                waitset.wait_and_process_once_with_timeout(
                    |id| {
                        for (i, g) in guards.iter().enumerate() {
                            if id.has_event_from(g) {
                                fired.push(i);
                            }
                        }
                        CallbackProgression::Continue
                    },
                    sleep,
                )
            };
            match result {
                Ok(WaitSetRunResult::TerminationRequest) => break,
                Ok(_) => {}
                Err(e) => return Err(RuntimeError::ipc("wait", e)),
            }
            fired.sort_unstable();
            fired.dedup();
            if spin_ns > 0 && !fired.is_empty() {
                let mono = mono_ns();
                for &i in &fired {
                    arrivals[i].note(mono);
                }
            }
            for &i in &fired {
                inputs[i].clear_wakeups();
                if f(&mut self.ctx, Event::Input(i)) == Flow::Stop {
                    stop = true;
                }
            }
            if spin_ns > 0 && !fired.is_empty() {
                poll_after_ns = mono_ns() + spin_ns;
            }
            if let Some(now) = self.ctx.clock.now_ns() {
                for (i, t) in timers.iter_mut().enumerate() {
                    if !stop && t.fire(now) && f(&mut self.ctx, Event::Timer(i)) == Flow::Stop {
                        stop = true;
                    }
                }
            }
            let mono = mono_ns();
            if let (Some(w), Some(p)) = (next_watchdog, self.watchdog_period)
                && mono >= w
            {
                let _ = sd_notify::notify(&[sd_notify::NotifyState::Watchdog]);
                next_watchdog = Some(mono + p.as_nanos() as u64);
            }
            // A change of state goes out at once (at most every
            // HEALTH_CHANGE_MIN_NS), not at the next period: the bridge's
            // stack health and the fault report see it within a cycle.
            let changed = self.ctx.health.state.unwrap_or(ServiceState::Ok) != last_state
                && mono.saturating_sub(last_health) >= HEALTH_CHANGE_MIN_NS;
            if mono >= next_health || changed {
                last_state = self.publish_health(ServiceState::Ok);
                last_health = mono;
                next_health = mono + self.health_period.as_nanos() as u64;
            }
        }
        tracing::info!("{} stopping", self.service);
        let _ = sd_notify::notify(&[sd_notify::NotifyState::Stopping]);
        self.ctx.health.state = Some(ServiceState::Stopping);
        self.publish_health(ServiceState::Stopping);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_periodic_input_is_expected_one_mean_period_after_its_last_message() {
        let mut a = Arrivals::default();
        assert_eq!(a.expected_ns(), None);
        a.note(1_000_000);
        assert_eq!(a.expected_ns(), None, "no period from one message");
        for k in 1..=20u64 {
            // 8 ms ± 0.2 ms.
            let jitter = if k % 2 == 0 { 200_000 } else { 0 };
            a.note(1_000_000 + k * 8_000_000 + jitter);
        }
        let e = a.expected_ns().unwrap();
        let next = 1_000_000 + 21 * 8_000_000;
        assert!(e.abs_diff(next) < 300_000, "{e} vs {next}");
        // A gap of two seconds is not a period: nothing is expected until
        // the messages come regularly again.
        a.note(e + 2_000_000_000);
        assert_eq!(a.expected_ns(), None);
        a.note(e + 2_008_000_000);
        assert!(a.expected_ns().is_some());
    }

    #[test]
    fn an_event_is_its_own_handle_and_no_other() {
        let (a, b, t) = (InputId(0), InputId(1), TimerId(0));
        let ev = Event::from(b);
        assert!(ev.is(b) && ev == b);
        assert!(!ev.is(a));
        // An input and a timer at the same position are different sources.
        assert!(!Event::from(a).is(t));
        assert!(Event::Timer(0).is(t));
    }
}
