//! Foxglove's view of the stack in the same file: `/tf`, `/ee`, `/target`,
//! `/joints`, `/scene`, `/limits`, `/log` and `/latency`
//! ([`uam_foxglove`]), built in the writer thread from copies of `state`,
//! `health/<service>` and `trace/hops`.
//!
//! Their timestamps are the UTC time the source message was received, the
//! same as the `log_time` of that message, so that the 3D panel's frames
//! and the plots of the stack's topics line up on one time axis (in SITL
//! the header stamps are sim time, which runs faster than the wall).

use std::any::Any;
use std::collections::HashMap;
use std::sync::Arc;

use uam_config::Airframe;
use uam_foxglove::SceneBuilder;
use uam_msgs::{Health, HopTrace, NodeId, UamState};

use crate::{ChannelSpec, ClockMap, Item};

/// A copy of a message the view is built from, with its receive time
/// (`CLOCK_MONOTONIC`, ns).
#[derive(Debug, Clone, Copy)]
#[allow(clippy::large_enum_variant)] // boxed on the queue
pub enum ViewMsg {
    /// A `state`.
    State(UamState, u64),
    /// A `health/<service>`.
    Health(Health, u64),
    /// A `trace/hops`.
    Hops(HopTrace, u64),
}

impl ViewMsg {
    /// The view's copy of `msg`, if it is of a type the view uses.
    pub fn of(msg: &dyn Any, recv_ns: u64) -> Option<Self> {
        if let Some(s) = msg.downcast_ref::<UamState>() {
            Some(ViewMsg::State(*s, recv_ns))
        } else if let Some(h) = msg.downcast_ref::<Health>() {
            Some(ViewMsg::Health(*h, recv_ns))
        } else {
            msg.downcast_ref::<HopTrace>()
                .map(|h| ViewMsg::Hops(*h, recv_ns))
        }
    }
}

/// Turns [`ViewMsg`]s into [`Item`]s on the Foxglove channels.
pub struct View {
    scene: SceneBuilder,
    channels: HashMap<&'static str, Arc<ChannelSpec>>,
    out: Vec<uam_foxglove::Out>,
}

impl View {
    /// The view of a stack with `airframe`, its clock mapped by `clock`;
    /// `grasp_tolerance_m` draws the tolerance on the EE-error plot.
    pub fn new(airframe: &Airframe, clock: ClockMap, grasp_tolerance_m: Option<f64>) -> Self {
        let offset = clock.utc_ns as i128 - clock.mono_ns as i128;
        let mut scene = SceneBuilder::new(airframe, offset);
        if let Some(t) = grasp_tolerance_m {
            scene = scene.with_grasp_tolerance(t);
        }
        let channels = uam_foxglove::channels()
            .into_iter()
            .map(|c| {
                (
                    c.topic,
                    Arc::new(ChannelSpec {
                        topic: c.topic.to_string(),
                        schema_name: c.schema_name.to_string(),
                        schema: c.schema.into_bytes(),
                    }),
                )
            })
            .collect();
        View {
            scene,
            channels,
            out: Vec::new(),
        }
    }

    /// The items of `m`, handed to `item`.
    pub fn convert(&mut self, m: &ViewMsg, item: &mut dyn FnMut(Item)) {
        self.out.clear();
        let recv_ns = match *m {
            ViewMsg::State(mut s, recv) => {
                s.header.stamp_ns = recv;
                self.scene.on_state(&s, &mut self.out);
                recv
            }
            ViewMsg::Health(h, recv) => {
                let service = NodeId::from_u64(h.node_id).map_or("unknown", |n| n.name());
                self.scene.on_health(service, &h, &mut self.out);
                recv
            }
            ViewMsg::Hops(mut h, recv) => {
                h.header.stamp_ns = recv;
                self.scene.on_hops(&h, &mut self.out);
                recv
            }
        };
        for o in self.out.drain(..) {
            let Some(channel) = self.channels.get(o.topic) else {
                continue;
            };
            item(Item {
                channel: Arc::clone(channel),
                recv_ns,
                publisher: 0,
                seq: 0,
                stamp_ns: o.time_ns,
                json: o.json,
                counted: false,
            });
        }
    }
}
