//! The recorder's readers: one subscriber per topic of the table (all but the launcher's own),
//! drained in chain order into [`Record`]s.

use crate::exit::Failure;
use oats_shared::flight_log::{LogTopic, Record};
use oats_shared::service_loop::Waitable;
use oats_shared::topic::{visit_all, Topic, TopicVisitor};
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
        struct Open<'a> {
            mesh: &'a Mesh,
            readers: Vec<Box<dyn Drain>>,
            error: Option<MeshError>,
        }
        impl TopicVisitor for Open<'_> {
            fn visit<T: Topic>(&mut self) {
                if T::KIND.publisher() == LAUNCHER || self.error.is_some() {
                    return;
                }
                match self.mesh.subscriber::<T>(T::KIND.recorder_reader()) {
                    Ok(s) => self.readers.push(Box::new(Reader::<T>(s))),
                    Err(e) => self.error = Some(e),
                }
            }
        }
        let mut open = Open {
            mesh,
            readers: Vec::new(),
            error: None,
        };
        visit_all(&mut open);
        if let Some(e) = open.error {
            return Err(e);
        }
        // Chain order first (upstream first), then the topics off the chain.
        open.readers
            .sort_by_key(|r| (r.topic().chain_position().unwrap_or(usize::MAX), r.topic()));
        Ok(Readers {
            readers: open.readers,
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
