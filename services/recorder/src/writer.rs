//! The writer thread: owns the [`Recorder`], fed through a bounded queue.
//! The IPC side never waits on the disk: when the queue is full, the
//! message is dropped and counted for its topic.

use std::collections::BTreeMap;
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use crate::view::{View, ViewMsg};
use crate::{ClockMap, Item, Recorder, RecorderError, RecorderStats, RunMeta, Settings};

/// Messages the queue holds; with the stack's messages (under 4 KB of JSON
/// each) this bounds the recorder's memory to a few tens of MB.
pub const QUEUE: usize = 8192;

enum Msg {
    Item(Item),
    View(Box<ViewMsg>),
    Behind(BTreeMap<String, u64>),
}

/// The IPC side's end of the writer thread.
pub struct Writer {
    tx: Option<SyncSender<Msg>>,
    thread: Option<JoinHandle<Result<RecorderStats, RecorderError>>>,
    stats: Arc<Mutex<RecorderStats>>,
    /// Drops not yet told to the thread, by topic.
    behind: BTreeMap<String, u64>,
    behind_total: u64,
    has_view: bool,
}

impl Writer {
    /// Starts the thread; with `view`, it also writes Foxglove's channels
    /// ([`Writer::push_view`]).
    pub fn spawn(
        settings: Settings,
        meta: RunMeta,
        clock: ClockMap,
        view: Option<View>,
    ) -> std::io::Result<Self> {
        let has_view = view.is_some();
        let (tx, rx) = std::sync::mpsc::sync_channel(QUEUE);
        let stats = Arc::new(Mutex::new(RecorderStats::default()));
        let shared = Arc::clone(&stats);
        let chunk_ns = settings.chunk_ns;
        let thread = std::thread::Builder::new()
            .name("recorder-write".into())
            .spawn(move || {
                let rec = Recorder::new(settings, meta, clock);
                write_loop(rec, view, rx, shared, chunk_ns)
            })?;
        Ok(Writer {
            tx: Some(tx),
            thread: Some(thread),
            stats,
            behind: BTreeMap::new(),
            behind_total: 0,
            has_view,
        })
    }

    /// Queues `item`; never waits. A full queue drops it (counted).
    pub fn push(&mut self, item: Item) {
        let Some(tx) = &self.tx else { return };
        if !self.behind.is_empty() {
            let b = std::mem::take(&mut self.behind);
            if let Err(
                TrySendError::Full(Msg::Behind(b)) | TrySendError::Disconnected(Msg::Behind(b)),
            ) = tx.try_send(Msg::Behind(b))
            {
                self.behind = b;
            }
        }
        match tx.try_send(Msg::Item(item)) {
            Ok(()) => {}
            Err(TrySendError::Full(Msg::Item(i)) | TrySendError::Disconnected(Msg::Item(i))) => {
                *self.behind.entry(i.channel.topic.clone()).or_default() += 1;
                self.behind_total += 1;
            }
            Err(_) => {}
        }
    }

    /// Queues a copy of a message for the Foxglove view, if there is one;
    /// never waits (a full queue drops it: the view is a picture, not the
    /// record).
    pub fn push_view(&mut self, msg: &dyn std::any::Any, recv_ns: u64) {
        if !self.has_view {
            return;
        }
        if let (Some(tx), Some(v)) = (&self.tx, ViewMsg::of(msg, recv_ns)) {
            let _ = tx.try_send(Msg::View(Box::new(v)));
        }
    }

    /// Messages dropped on a full queue so far.
    pub fn dropped_behind(&self) -> u64 {
        self.behind_total
    }

    /// The counts, as of the thread's last update.
    pub fn stats(&self) -> RecorderStats {
        self.stats.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }

    /// Whether the thread ended (a panic, or an error at close).
    pub fn is_finished(&self) -> bool {
        self.thread.as_ref().is_none_or(|t| t.is_finished())
    }

    /// Writes what is queued, closes the file and returns the counts.
    pub fn close(mut self) -> Result<RecorderStats, RecorderError> {
        if let Some(tx) = self.tx.take() {
            if !self.behind.is_empty() {
                let _ = tx.send(Msg::Behind(std::mem::take(&mut self.behind)));
            }
            drop(tx);
        }
        match self.thread.take().map(JoinHandle::join) {
            Some(Ok(r)) => r,
            Some(Err(_)) => Err(RecorderError::Io {
                path: "recorder-write".into(),
                error: std::io::Error::other("the writer thread panicked"),
            }),
            None => Ok(RecorderStats::default()),
        }
    }
}

impl Drop for Writer {
    fn drop(&mut self) {
        self.tx = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn write_loop(
    mut rec: Recorder,
    mut view: Option<View>,
    rx: Receiver<Msg>,
    shared: Arc<Mutex<RecorderStats>>,
    chunk_ns: u64,
) -> Result<RecorderStats, RecorderError> {
    // Wake often enough to close a chunk within a tenth of its age limit.
    let wake = Duration::from_nanos((chunk_ns / 10).clamp(1_000_000, 100_000_000));
    let mut last_share = 0u64;
    loop {
        let msg = rx.recv_timeout(wake);
        let now = uam_runtime::mono_ns();
        match msg {
            Ok(Msg::Item(item)) => rec.record(&item, now),
            Ok(Msg::View(m)) => {
                if let Some(v) = &mut view {
                    v.convert(&m, &mut |item| rec.record(&item, now));
                }
            }
            Ok(Msg::Behind(b)) => {
                for (topic, n) in b {
                    rec.dropped_behind(&topic, n);
                }
            }
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => break,
        }
        rec.tick(now);
        if now.saturating_sub(last_share) >= 50_000_000 {
            last_share = now;
            *shared.lock().unwrap_or_else(|p| p.into_inner()) = rec.stats().clone();
        }
    }
    let stats = rec.close()?;
    *shared.lock().unwrap_or_else(|p| p.into_inner()) = stats.clone();
    Ok(stats)
}
