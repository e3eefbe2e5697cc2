//! Publishing and reading a [`LargeTopic`] (the camera's frames) in place: the writer fills a
//! loaned sample of shared memory, the reader looks at the sample where it lies. Nothing of a
//! frame is copied on the way, and no frame is ever built on a stack (900 KB overflows a
//! thread's default stack in a debug build).
//!
//! The service is sized for its topic (see [`LargeTopic::MAX_READERS`] and
//! [`LargeTopic::READER_BUFFER`]): iceoryx2's defaults would preallocate 34 samples per
//! publisher, 31 MB for one frame type. Like every topic of the mesh it is a ring, so a slow
//! reader never blocks the camera; readers count what they lost from the header's sequence.

use crate::clock::monotonic_ns;
use crate::error::MeshError;
use crate::pubsub::{account_in_place, open_event, service_name, ReaderStats};
use crate::topic::LargeTopic;
use crate::wire::{Header, Stamped};
use crate::Mesh;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use std::cell::{Cell, RefCell};
use std::fmt::Debug;

/// Processes that may open a large topic (a restarted camera's dead predecessor included).
const MAX_NODES: usize = 8;
/// Publishers a large topic allows: the camera, and a restarted one beside its dead
/// predecessor until that is cleaned up.
const MAX_WRITERS: usize = 2;

type Factory<T> = iceoryx2::service::port_factory::publish_subscribe::PortFactory<
    ipc::Service,
    <T as LargeTopic>::Payload,
    (),
>;

fn open_service<T: LargeTopic>(node: &Node<ipc::Service>) -> Result<Factory<T>, MeshError> {
    node.service_builder(&service_name(T::NAME)?)
        .publish_subscribe::<T::Payload>()
        .enable_safe_overflow(true)
        .subscriber_max_buffer_size(T::READER_BUFFER)
        .subscriber_max_borrowed_samples(1)
        .history_size(0)
        .max_subscribers(T::MAX_READERS)
        .max_publishers(MAX_WRITERS)
        .max_nodes(MAX_NODES)
        .open_or_create()
        .map_err(|e| MeshError::new(format!("open topic {}", T::NAME), e))
}

/// Writes samples of a large topic in place and wakes its readers.
pub struct FramePublisher<T: LargeTopic> {
    publisher: Publisher<ipc::Service, T::Payload, ()>,
    notifier: Notifier<ipc::Service>,
    sequence: Cell<u64>,
}

impl<T: LargeTopic> FramePublisher<T> {
    /// The publisher of `T` on `mesh`.
    pub fn open(mesh: &Mesh) -> Result<Self, MeshError> {
        let publisher = open_service::<T>(mesh.node())?
            .publisher_builder()
            .max_loaned_samples(1)
            .create()
            .map_err(|e| MeshError::new(format!("create publisher on {}", T::NAME), e))?;
        let notifier = open_event(mesh.node(), T::NAME)?
            .notifier_builder()
            .create()
            .map_err(|e| MeshError::new(format!("create notifier on {}", T::NAME), e))?;
        Ok(FramePublisher {
            publisher,
            notifier,
            sequence: Cell::new(0),
        })
    }

    /// Loans a sample, zeroes it, lets `fill` write it where it lies, stamps `header` (its
    /// sequence and publish time) into it, sends it and wakes the readers. Returns the
    /// stamped header.
    ///
    /// The loan is zeroed first so that no byte of it is ever read uninitialised: 0.1 ms for
    /// a 900-KB frame, against a 30-ms render.
    pub fn publish_with(
        &self,
        header: Header,
        fill: impl FnOnce(&mut T::Payload),
    ) -> Result<Header, MeshError> {
        let mut loan = self
            .publisher
            .loan_uninit()
            .map_err(|e| MeshError::new(format!("loan a sample on {}", T::NAME), e))?;
        let at = loan.payload_mut().as_mut_ptr();
        // SAFETY: the loaned sample is `T::Payload`'s memory, ours until sent, and all-zero
        // bytes are a valid value of it (`LargeTopic`'s safety contract).
        let mut sample = unsafe {
            at.write_bytes(0, 1);
            loan.assume_init()
        };
        let payload = sample.payload_mut();
        fill(payload);
        let seq = self.sequence.get();
        self.sequence.set(seq + 1);
        let h = payload.header_mut();
        *h = Header {
            sequence: seq,
            publish_ns: monotonic_ns(),
            ..header
        };
        let stamped = *h;
        sample
            .send()
            .map_err(|e| MeshError::new(format!("send on {}", T::NAME), e))?;
        self.notifier
            .notify()
            .map_err(|e| MeshError::new(format!("wake readers of {}", T::NAME), e))?;
        Ok(stamped)
    }

    /// Samples published so far.
    pub fn published(&self) -> u64 {
        self.sequence.get()
    }
}

/// Reads samples of a large topic in place; attach it to a [`crate::ServiceLoop`] to block
/// until one arrives.
pub struct FrameReader<T: LargeTopic> {
    subscriber: Subscriber<ipc::Service, T::Payload, ()>,
    listener: Listener<ipc::Service>,
    stats: Cell<ReaderStats>,
    next_sequence: RefCell<Vec<(u128, u64)>>,
}

impl<T: LargeTopic> Debug for FrameReader<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FrameReader")
            .field("topic", &T::NAME)
            .field("stats", &self.stats.get())
            .finish()
    }
}

impl<T: LargeTopic> FileDescriptorBased for FrameReader<T> {
    fn file_descriptor(&self) -> &FileDescriptor {
        self.listener.file_descriptor()
    }
}

impl<T: LargeTopic> SynchronousMultiplexing for FrameReader<T> {}

impl<T: LargeTopic> crate::service_loop::Waitable for FrameReader<T> {
    fn reader_stats(&self) -> ReaderStats {
        self.stats.get()
    }
    fn has_pending(&self) -> bool {
        self.subscriber.has_samples().unwrap_or(true)
    }
}

impl<T: LargeTopic> FrameReader<T> {
    /// A reader of `T` on `mesh`, with the topic's buffer.
    pub fn open(mesh: &Mesh) -> Result<Self, MeshError> {
        let subscriber = open_service::<T>(mesh.node())?
            .subscriber_builder()
            .buffer_size(T::READER_BUFFER)
            .create()
            .map_err(|e| MeshError::new(format!("create subscriber on {}", T::NAME), e))?;
        let listener = open_event(mesh.node(), T::NAME)?
            .listener_builder()
            .create()
            .map_err(|e| MeshError::new(format!("create listener on {}", T::NAME), e))?;
        Ok(FrameReader {
            subscriber,
            listener,
            stats: Cell::new(ReaderStats::default()),
            next_sequence: RefCell::new(Vec::new()),
        })
    }

    /// Calls `read` with the next valid sample where it lies in shared memory, and returns
    /// what it returned; `None` when no sample waits. Invalid samples are counted and skipped.
    pub fn read_next<R>(
        &self,
        read: impl FnOnce(&T::Payload) -> R,
    ) -> Result<Option<R>, MeshError> {
        let mut read = Some(read);
        loop {
            let sample = match self.receive()? {
                Some(s) => s,
                None => {
                    // Empty: consume the wake-ups, then look once more (a sample sent while
                    // they were consumed would otherwise wait for the next one).
                    self.listener
                        .try_wait(|_| {})
                        .map_err(|e| MeshError::new(format!("read wake-ups of {}", T::NAME), e))?;
                    match self.receive()? {
                        Some(s) => s,
                        None => return Ok(None),
                    }
                }
            };
            let publisher = sample.header().publisher_id().value();
            let payload = sample.payload();
            if account_in_place(&self.stats, &self.next_sequence, payload, publisher) {
                let read = read.take().expect("called once: the loop returns after it");
                return Ok(Some(read(payload)));
            }
        }
    }

    fn receive(
        &self,
    ) -> Result<Option<iceoryx2::sample::Sample<ipc::Service, T::Payload, ()>>, MeshError> {
        self.subscriber
            .receive()
            .map_err(|e| MeshError::new(format!("receive on {}", T::NAME), e))
    }

    /// Samples received, rejected and dropped so far.
    pub fn stats(&self) -> ReaderStats {
        self.stats.get()
    }
}
