//! The recorder's readers: one subscriber per topic of the table (all but the launcher's own),
//! drained in chain order into [`Record`]s.
//!
//! Only the chain's last topic wakes the recorder; every other reader is unwoken (no event
//! listener): a listener would cost each publish of its topic a notification (a datagram)
//! and each drain of the recorder a read of it, for a wake-up the recorder never waits for.

use crate::sys::exit::Failure;
use oats_shared::flight_log::{LogTopic, Record};
use oats_shared::pubsub::PolledReader;
use oats_shared::service_loop::Waitable;
use oats_shared::topic::{per_topic, PerTopic, Topic};
use oats_shared::{Mesh, MeshError, MeshSubscriber};

/// One topic's subscriber, type-erased.
trait Drain {
    fn topic(&self) -> LogTopic;
    fn drain(&self, f: &mut dyn FnMut(Record) -> Result<(), Failure>) -> Result<(), Failure>;
    /// The reader to block on, for the one topic that wakes the recorder.
    fn waitable(&self) -> Option<&dyn Waitable>;
}

/// A topic's reader: the chain end's is woken by each sample, every other one is read when
/// the chain end wakes the recorder, and on its interval.
enum Source<T: Topic> {
    // Boxed: a woken reader carries its listener, ten times the size of an unwoken one.
    Woken(Box<MeshSubscriber<T::Payload>>),
    Unwoken(PolledReader<T::Payload>),
}

struct Reader<T: Topic>(Source<T>);

impl<T: Topic> Drain for Reader<T> {
    fn topic(&self) -> LogTopic {
        T::KIND
    }
    fn drain(&self, f: &mut dyn FnMut(Record) -> Result<(), Failure>) -> Result<(), Failure> {
        loop {
            let sample = match &self.0 {
                Source::Woken(r) => r.take()?,
                Source::Unwoken(r) => r.take()?,
            };
            match sample {
                Some(s) => f(T::record(s))?,
                None => return Ok(()),
            }
        }
    }
    fn waitable(&self) -> Option<&dyn Waitable> {
        match &self.0 {
            Source::Woken(r) => Some(r.as_ref()),
            Source::Unwoken(_) => None,
        }
    }
}

/// Every topic the recorder logs, with a reader each.
pub struct Readers {
    readers: Vec<Box<dyn Drain>>,
}

impl Readers {
    pub fn open(mesh: &Mesh) -> Result<Self, MeshError> {
        struct Open<'a>(&'a Mesh);
        impl PerTopic for Open<'_> {
            type Item = Box<dyn Drain>;
            type Error = MeshError;
            fn make<T: Topic>(&mut self) -> Result<Option<Box<dyn Drain>>, MeshError> {
                if T::KIND.publisher() == LAUNCHER {
                    return Ok(None);
                }
                let kind = T::KIND.recorder_reader();
                let source = if T::KIND.ends_chain() {
                    Source::Woken(Box::new(self.0.subscriber::<T>(kind)?))
                } else {
                    Source::Unwoken(self.0.unwoken_reader::<T>(kind)?)
                };
                Ok(Some(Box::new(Reader::<T>(source))))
            }
        }
        let readers = per_topic(&mut Open(mesh))?;
        Ok(Readers {
            readers: readers.into_iter().map(|(_, r)| r).collect(),
        })
    }

    /// The reader of the chain's last topic: its samples close a tick, so it is the one
    /// input that wakes the recorder.
    pub fn chain_end(&self) -> &dyn Waitable {
        self.readers
            .iter()
            .find_map(|r| r.waitable())
            .expect("the topic table has a chain")
    }

    /// Hands every waiting sample of the topics `wanted` to `f`, topic by topic in chain order.
    pub fn drain(
        &self,
        wanted: impl Fn(LogTopic) -> bool,
        mut f: impl FnMut(Record) -> Result<(), Failure>,
    ) -> Result<(), Failure> {
        for r in self.readers.iter().filter(|r| wanted(r.topic())) {
            r.drain(&mut f)?;
        }
        Ok(())
    }
}

/// The launcher's name as a publisher in the topic table.
const LAUNCHER: &str = "launcher";
