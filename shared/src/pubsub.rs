//! Typed publishers and subscribers of one topic: an iceoryx2 publish-subscribe service for
//! the samples plus an event service of the same name that wakes blocked readers.
//!
//! Every topic's service is a ring (safe overflow): a publisher never blocks on a slow reader,
//! so an inspector can never slow the loop. Each reader counts what it lost from the gaps in
//! the header's `sequence`, and what it rejected as invalid; a reader that must lose nothing
//! (the flight recorder) takes the full buffer and is kept in step by the lockstep handshake.

use crate::clock::monotonic_ns;
use crate::error::MeshError;
use crate::validate::Validate;
use crate::wire::Stamped;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use std::cell::Cell;
use std::fmt::Debug;

/// Largest buffer a reader may ask for, per topic (samples).
pub const MAX_READER_BUFFER: usize = 1024;
/// Readers (subscribers) one topic allows: the services, the recorder, inspectors. The vehicle
/// state has six of the mission's in a rendered mission with a ground link (tracker, camera,
/// planner, AFCS bridge, recorder, ground link): ten leave four for inspectors and observers.
/// (Each reader costs every publisher its buffer of samples in shared memory, allocated up
/// front.)
pub const MAX_READERS: usize = 10;
/// Writers one topic allows: the heartbeat topic has one per process (nine in a rendered
/// mission with a ground link), plus restarted processes whose dead predecessors are not yet
/// cleaned up.
pub const MAX_WRITERS: usize = 12;
/// Processes that may open one topic.
pub const MAX_NODES: usize = 24;
/// The largest event id of a topic's wake-up event: the mesh uses one, 0.
pub const WAKE_EVENT_ID_MAX: usize = 0;

/// How much a reader keeps when it falls behind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReaderKind {
    /// Keeps up to [`MAX_READER_BUFFER`] samples: for readers that must see every sample.
    Lossless,
    /// Keeps only the newest few samples: monitors that may drop and must never slow the loop.
    Lossy,
}

impl ReaderKind {
    fn buffer(self) -> usize {
        match self {
            ReaderKind::Lossless => MAX_READER_BUFFER,
            ReaderKind::Lossy => 4,
        }
    }
}

/// What a reader has seen so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ReaderStats {
    /// Valid samples handed to the caller.
    pub received: u64,
    /// Samples refused by [`Validate`] (non-finite floats, unknown codes).
    pub rejected: u64,
    /// Samples overwritten before they were read (gaps in `sequence`).
    pub dropped: u64,
}

impl std::ops::AddAssign for ReaderStats {
    fn add_assign(&mut self, o: Self) {
        self.received += o.received;
        self.rejected += o.rejected;
        self.dropped += o.dropped;
    }
}

pub(crate) fn service_name(topic: &str) -> Result<ServiceName, MeshError> {
    ServiceName::new(topic)
        .map_err(|e| MeshError::new(format!("topic name {topic}"), format!("{e:?}")))
}

fn open_pubsub<T: ZeroCopySend + Debug + 'static>(
    node: &Node<ipc::Service>,
    topic: &str,
) -> Result<
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>,
    MeshError,
> {
    node.service_builder(&service_name(topic)?)
        .publish_subscribe::<T>()
        .enable_safe_overflow(true)
        .subscriber_max_buffer_size(MAX_READER_BUFFER)
        .history_size(0)
        .max_subscribers(MAX_READERS)
        .max_publishers(MAX_WRITERS)
        .max_nodes(MAX_NODES)
        .open_or_create()
        .map_err(|e| MeshError::new(format!("open topic {topic}"), e))
}

pub(crate) fn open_event(
    node: &Node<ipc::Service>,
    topic: &str,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>, MeshError> {
    node.service_builder(&service_name(topic)?)
        .event()
        // The mesh wakes readers with one event id (`notify()`'s default, 0). iceoryx2's
        // listener resets a counter per possible id on every wait: sized to the one used, not
        // to the default 256 (the largest single cost in a profile of the mission).
        .event_id_max_value(WAKE_EVENT_ID_MAX)
        .max_nodes(MAX_NODES)
        .max_listeners(MAX_READERS)
        .max_notifiers(MAX_WRITERS)
        .open_or_create()
        .map_err(|e| MeshError::new(format!("open wake-up event of {topic}"), e))
}

/// The nodes that have a subscriber on `topic` now.
pub(crate) fn reader_nodes<T: ZeroCopySend + Debug + 'static>(
    node: &Node<ipc::Service>,
    topic: &str,
) -> Result<Vec<u128>, MeshError> {
    let service = open_pubsub::<T>(node, topic)?;
    let mut ids = Vec::new();
    service.dynamic_config().list_subscribers(|d| {
        ids.push(d.node_id.value());
        CallbackProgression::Continue
    });
    Ok(ids)
}

/// How many publishers `topic` has now (its own included, for a caller that has one).
pub(crate) fn writer_count<T: ZeroCopySend + Debug + 'static>(
    node: &Node<ipc::Service>,
    topic: &str,
) -> Result<usize, MeshError> {
    let service = open_pubsub::<T>(node, topic)?;
    Ok(service.dynamic_config().number_of_publishers())
}

/// Writes samples of one topic and wakes its readers.
pub struct MeshPublisher<T: ZeroCopySend + Debug + 'static> {
    topic: &'static str,
    publisher: Publisher<ipc::Service, T, ()>,
    notifier: Option<Notifier<ipc::Service>>,
    sequence: Cell<u64>,
}

impl<T: ZeroCopySend + Stamped + Copy + Debug + 'static> MeshPublisher<T> {
    pub(crate) fn open(
        node: &Node<ipc::Service>,
        topic: &'static str,
        wakes_readers: bool,
    ) -> Result<Self, MeshError> {
        let publisher = open_pubsub::<T>(node, topic)?
            .publisher_builder()
            .create()
            .map_err(|e| MeshError::new(format!("create publisher on {topic}"), e))?;
        let notifier = if wakes_readers {
            Some(
                open_event(node, topic)?
                    .notifier_builder()
                    .create()
                    .map_err(|e| MeshError::new(format!("create notifier on {topic}"), e))?,
            )
        } else {
            None
        };
        Ok(MeshPublisher {
            topic,
            publisher,
            notifier,
            sequence: Cell::new(0),
        })
    }

    /// Stamps `sequence` and `publish_ns` into the header, writes the sample into shared
    /// memory and wakes the readers. Returns the stamped header.
    pub fn publish(&self, mut payload: T) -> Result<crate::wire::Header, MeshError> {
        let seq = self.sequence.get();
        self.sequence.set(seq + 1);
        let header = payload.header_mut();
        header.sequence = seq;
        header.publish_ns = monotonic_ns();
        let header = *header;
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| MeshError::new(format!("loan a sample on {}", self.topic), e))?;
        sample
            .write_payload(payload)
            .send()
            .map_err(|e| MeshError::new(format!("send on {}", self.topic), e))?;
        if let Some(n) = &self.notifier {
            n.notify()
                .map_err(|e| MeshError::new(format!("wake readers of {}", self.topic), e))?;
        }
        Ok(header)
    }

    /// Samples published so far.
    pub fn published(&self) -> u64 {
        self.sequence.get()
    }
}

/// Reads samples of one topic; attach it to a [`crate::ServiceLoop`] to block until one arrives.
pub struct MeshSubscriber<T: ZeroCopySend + Debug + 'static> {
    topic: &'static str,
    subscriber: Subscriber<ipc::Service, T, ()>,
    listener: Listener<ipc::Service>,
    stats: Cell<ReaderStats>,
    /// Per publisher (iceoryx2's unique id), the sequence expected next. Several publishers
    /// may write one topic (a restarted service, a test injector); gaps are counted per writer.
    next_sequence: std::cell::RefCell<Vec<(u128, u64)>>,
}

impl<T: ZeroCopySend + Debug + 'static> Debug for MeshSubscriber<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MeshSubscriber")
            .field("topic", &self.topic)
            .field("stats", &self.stats.get())
            .finish()
    }
}

impl<T: ZeroCopySend + Debug + 'static> FileDescriptorBased for MeshSubscriber<T> {
    fn file_descriptor(&self) -> &FileDescriptor {
        self.listener.file_descriptor()
    }
}

impl<T: ZeroCopySend + Debug + 'static> SynchronousMultiplexing for MeshSubscriber<T> {}

impl<T: ZeroCopySend + Stamped + Validate + Copy + Debug + 'static> MeshSubscriber<T> {
    pub(crate) fn open(
        node: &Node<ipc::Service>,
        topic: &'static str,
        kind: ReaderKind,
    ) -> Result<Self, MeshError> {
        let subscriber = open_pubsub::<T>(node, topic)?
            .subscriber_builder()
            .buffer_size(kind.buffer())
            .create()
            .map_err(|e| MeshError::new(format!("create subscriber on {topic}"), e))?;
        let listener = open_event(node, topic)?
            .listener_builder()
            .create()
            .map_err(|e| MeshError::new(format!("create listener on {topic}"), e))?;
        Ok(MeshSubscriber {
            topic,
            subscriber,
            listener,
            stats: Cell::new(ReaderStats::default()),
            next_sequence: std::cell::RefCell::new(Vec::new()),
        })
    }

    /// The service name read, e.g. `oats/vehicle_state`.
    pub fn topic(&self) -> &'static str {
        self.topic
    }

    /// The next valid sample, if one is waiting. Invalid samples are counted and skipped.
    pub fn take(&self) -> Result<Option<T>, MeshError> {
        loop {
            let payload = match self.receive()? {
                Some(p) => p,
                None => {
                    // Empty: consume the wake-ups (one syscall per pass, not per sample), then
                    // look once more, because a sample sent while we drained would otherwise
                    // wait for the next wake-up.
                    self.listener.try_wait(|_| {}).map_err(|e| {
                        MeshError::new(format!("read wake-ups of {}", self.topic), e)
                    })?;
                    match self.receive()? {
                        Some(p) => p,
                        None => return Ok(None),
                    }
                }
            };
            if let Some(valid) = self.account(payload) {
                return Ok(Some(valid));
            }
        }
    }

    fn receive(&self) -> Result<Option<(T, u128)>, MeshError> {
        let sample = self
            .subscriber
            .receive()
            .map_err(|e| MeshError::new(format!("receive on {}", self.topic), e))?;
        Ok(sample.map(|s| (*s.payload(), s.header().publisher_id().value())))
    }

    fn account(&self, item: (T, u128)) -> Option<T> {
        account(&self.stats, &self.next_sequence, item)
    }

    /// Every waiting valid sample, oldest first, into `each`. Returns how many.
    pub fn drain(&self, mut each: impl FnMut(T)) -> Result<usize, MeshError> {
        let mut n = 0;
        while let Some(s) = self.take()? {
            each(s);
            n += 1;
        }
        Ok(n)
    }

    /// The newest waiting valid sample; older ones are consumed.
    pub fn latest(&self) -> Result<Option<T>, MeshError> {
        let mut last = None;
        self.drain(|s| last = Some(s))?;
        Ok(last)
    }

    /// Samples received, rejected and dropped so far.
    pub fn stats(&self) -> ReaderStats {
        self.stats.get()
    }

    /// Whether samples wait in the buffer: a look into shared memory, no system call. An
    /// error counts as waiting, so that [`MeshSubscriber::take`] reports it.
    pub fn has_samples(&self) -> bool {
        self.subscriber.has_samples().unwrap_or(true)
    }
}

/// A reader that is never woken: no event listener, so writers notify it nothing and it costs
/// the loop only the samples it copies. Poll it with [`PolledReader::take`] on an interval
/// (the inspector does).
pub struct PolledReader<T: ZeroCopySend + Debug + 'static> {
    inner: MeshSubscriberCore<T>,
}

/// The receiving and accounting both reader kinds share.
struct MeshSubscriberCore<T: ZeroCopySend + Debug + 'static> {
    topic: &'static str,
    subscriber: Subscriber<ipc::Service, T, ()>,
    stats: Cell<ReaderStats>,
    next_sequence: std::cell::RefCell<Vec<(u128, u64)>>,
}

impl<T: ZeroCopySend + Stamped + Validate + Copy + Debug + 'static> PolledReader<T> {
    pub(crate) fn open(
        node: &Node<ipc::Service>,
        topic: &'static str,
        kind: ReaderKind,
    ) -> Result<Self, MeshError> {
        let subscriber = open_pubsub::<T>(node, topic)?
            .subscriber_builder()
            .buffer_size(kind.buffer())
            .create()
            .map_err(|e| MeshError::new(format!("create subscriber on {topic}"), e))?;
        Ok(PolledReader {
            inner: MeshSubscriberCore {
                topic,
                subscriber,
                stats: Cell::new(ReaderStats::default()),
                next_sequence: std::cell::RefCell::new(Vec::new()),
            },
        })
    }

    /// The next valid sample, if one is waiting.
    pub fn take(&self) -> Result<Option<T>, MeshError> {
        let c = &self.inner;
        loop {
            let sample = c
                .subscriber
                .receive()
                .map_err(|e| MeshError::new(format!("receive on {}", c.topic), e))?;
            let Some(sample) = sample else {
                return Ok(None);
            };
            let item = (*sample.payload(), sample.header().publisher_id().value());
            drop(sample);
            if let Some(v) = account(&c.stats, &c.next_sequence, item) {
                return Ok(Some(v));
            }
        }
    }

    /// Samples received, rejected and dropped so far.
    pub fn stats(&self) -> ReaderStats {
        self.inner.stats.get()
    }
}

/// Counts a sample (and any gap before it from the same publisher); returns it if valid.
fn account<T: Stamped + Validate>(
    stats: &Cell<ReaderStats>,
    next_sequence: &std::cell::RefCell<Vec<(u128, u64)>>,
    (payload, publisher): (T, u128),
) -> Option<T> {
    account_in_place(stats, next_sequence, &payload, publisher).then_some(payload)
}

/// Counts a sample read in place (and any gap before it from the same publisher); whether it
/// is valid.
pub(crate) fn account_in_place<T: Stamped + Validate + ?Sized>(
    stats: &Cell<ReaderStats>,
    next_sequence: &std::cell::RefCell<Vec<(u128, u64)>>,
    payload: &T,
    publisher: u128,
) -> bool {
    let mut st = stats.get();
    let seq = payload.header().sequence;
    let mut next = next_sequence.borrow_mut();
    match next.iter_mut().find(|(p, _)| *p == publisher) {
        Some((_, expected)) => {
            if seq > *expected {
                st.dropped += seq - *expected;
            }
            *expected = seq + 1;
        }
        None => {
            if next.len() >= 16 {
                next.remove(0);
            }
            next.push((publisher, seq + 1));
        }
    }
    drop(next);
    let valid = payload.validate().is_ok();
    if valid {
        st.received += 1;
    } else {
        st.rejected += 1;
    }
    stats.set(st);
    valid
}
