//! The recorder's readers: one subscriber per topic of the table (all but the launcher's own),
//! drained in chain order into [`Record`]s.

use crate::exit::Failure;
use oats_shared::flight_log::{LogTopic, Record};
use oats_shared::service_loop::Waitable;
use oats_shared::topic::{per_topic, PerTopic, Topic};
use oats_shared::{Mesh, MeshError, MeshSubscriber};

/// One topic's subscriber, type-erased.
trait Drain {
    fn topic(&self) -> LogTopic;
    fn drain(&self, f: &mut dyn FnMut(Record) -> Result<(), Failure>) -> Result<(), Failure>;
    fn waitable(&self) -> &dyn Waitable;
}

struct Reader<T: Topic>(MeshSubscriber<T::Payload>);

impl<T: Topic> Drain for Reader<T> {
    fn topic(&self) -> LogTopic {
        T::KIND
    }
    fn drain(&self, f: &mut dyn FnMut(Record) -> Result<(), Failure>) -> Result<(), Failure> {
        while let Some(s) = self.0.take()? {
            f(T::record(s))?;
        }
        Ok(())
    }
    fn waitable(&self) -> &dyn Waitable {
        &self.0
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
                let sub = self.0.subscriber::<T>(T::KIND.recorder_reader())?;
                Ok(Some(Box::new(Reader::<T>(sub))))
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
            .find(|r| r.topic().ends_chain())
            .expect("the topic table has a chain")
            .waitable()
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
