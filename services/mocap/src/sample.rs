//! The per-sample step: one rigid-body sample of the protocol client
//! stamped, mapped into ENU and published, the link health told.

use uam_mocap_proto::BodySample;
use uam_msgs::{Header, MocapPose, NodeId};
use uam_runtime::{Publisher, mono_ns, trace};

use crate::{Converted, LinkHealth, Settings, Stamper, convert, latency_ns, trace_id};

/// Publishes the samples of one connection's client: a [`Stamper`] per
/// topic, the frame count for trace ids.
#[derive(Debug)]
pub struct SampleOut<'a> {
    settings: &'a Settings,
    stampers: [Stamper; 2],
    count: u64,
}

impl<'a> SampleOut<'a> {
    /// A publisher of samples under `settings` (latency, world frame).
    pub fn new(settings: &'a Settings) -> Self {
        Self {
            settings,
            stampers: [Stamper::default(), Stamper::default()],
            count: 0,
        }
    }

    /// Publishes one sample received at `now` (stack clock; `None`: not yet
    /// running) and `mono` (monotonic), on `pubs[s.body]` (`[body,
    /// target]`); `speed` is the clock's speed (sim clock):
    /// [`SampleOut::prepare`], then the publish.
    pub fn publish(
        &mut self,
        pubs: &mut [Publisher<MocapPose>; 2],
        h: &mut LinkHealth,
        s: &BodySample,
        now: Option<u64>,
        mono: u64,
        speed: f64,
    ) {
        let Some(publisher) = pubs.get_mut(s.body) else {
            h.on_dropped();
            return;
        };
        let Some((msg, c)) = self.prepare(h, s, now, mono, speed) else {
            return;
        };
        match publisher.publish(msg) {
            Ok(_) => h.on_published(mono, s.body, c.tracked, c.degenerate),
            Err(e) => {
                h.on_dropped();
                tracing::warn!("{}: {}", publisher.topic(), e.report());
            }
        }
    }

    /// The message of one sample: stamped, mapped into ENU, its trace
    /// started; `None` (counted as dropped in `h`) before the clock runs,
    /// for a body other than the two, or when the stamp would not increase.
    /// Does not allocate.
    pub fn prepare(
        &mut self,
        h: &mut LinkHealth,
        s: &BodySample,
        now: Option<u64>,
        mono: u64,
        speed: f64,
    ) -> Option<(MocapPose, Converted)> {
        let (Some(now), Some(stamper)) = (now, self.stampers.get_mut(s.body)) else {
            h.on_dropped();
            return None;
        };
        self.count += 1;
        let latency = latency_ns(s, self.settings.latency_ns);
        let Some(stamp_ns) = stamper.stamp(now, (latency as f64 * speed) as u64) else {
            h.on_dropped();
            return None;
        };
        let c = convert(s, &self.settings.world);
        let msg = MocapPose {
            header: Header {
                stamp_ns,
                trace: trace::start(
                    trace_id(s, self.count),
                    NodeId::Mocap,
                    mono.saturating_sub(latency),
                    mono_ns(),
                ),
                ..Default::default()
            },
            position_w_m: c.position_w_m,
            rpy_rad: c.rpy_rad,
            tracked: u64::from(c.tracked),
        };
        Some((msg, c))
    }
}
