//! The loop every service process runs: block on a WaitSet until an input arrives, an input's
//! deadline passes, an interval elapses or a shutdown signal comes; never spin.
//!
//! Each pass publishes the service's heartbeat (at most [`HEARTBEAT_MIN_PERIOD`] apart, so a
//! loop at thousands of ticks per second does not flood the heartbeat topic).

use crate::clock::monotonic_ns;
use crate::mesh::{Mesh, MeshError};
use crate::pubsub::{MeshPublisher, MeshSubscriber, ReaderStats};
use crate::shutdown;
use crate::topic::HeartbeatTopic;
use crate::validate::Validate;
use crate::wire::{Header, Heartbeat, ServiceId, Stamped};
use iceoryx2::prelude::*;
use std::fmt::Debug;
use std::time::Duration;

/// Shortest time between two heartbeats of one service.
pub const HEARTBEAT_MIN_PERIOD: Duration = Duration::from_millis(10);

/// Something the loop can block on: a subscriber (or any readable descriptor).
pub trait Waitable: SynchronousMultiplexing + Debug {
    /// Reader counters, for the heartbeat.
    fn reader_stats(&self) -> ReaderStats {
        ReaderStats::default()
    }
}

impl<T: ZeroCopySend + Stamped + Validate + Copy + Debug + 'static> Waitable for MeshSubscriber<T> {
    fn reader_stats(&self) -> ReaderStats {
        self.stats()
    }
}

/// One input of the loop and how long it may stay silent.
pub struct Input<'a> {
    pub source: &'a dyn Waitable,
    /// When set, silence longer than this wakes the loop with [`LoopEvent::DeadlineMissed`].
    pub deadline: Option<Duration>,
}

impl<'a> Input<'a> {
    pub fn new(source: &'a dyn Waitable) -> Self {
        Input {
            source,
            deadline: None,
        }
    }
    pub fn with_deadline(source: &'a dyn Waitable, deadline: Duration) -> Self {
        Input {
            source,
            deadline: Some(deadline),
        }
    }
}

/// Why the handler is called: indices refer to the `inputs` slice given to [`ServiceLoop::run`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoopEvent {
    /// Input `i` has (probably) new samples.
    Input(usize),
    /// Input `i` stayed silent past its deadline.
    DeadlineMissed(usize),
    /// The loop's interval elapsed.
    Interval,
}

/// What the handler wants next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    Continue,
    Stop,
}

/// How the loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoopExit {
    /// SIGINT or SIGTERM.
    Shutdown,
    /// The handler returned [`Flow::Stop`].
    Stopped,
}

/// A service's loop, heartbeat and counters.
pub struct ServiceLoop {
    service: ServiceId,
    heartbeat: MeshPublisher<Heartbeat>,
    beat: Heartbeat,
    last_beat_ns: u64,
    /// Header of the newest input sample, so the heartbeat says which tick the service is at.
    pub current: Header,
}

impl ServiceLoop {
    pub fn new(mesh: &Mesh, service: ServiceId) -> Result<Self, MeshError> {
        // Install the signal handler now, not at the first wait: a SIGINT or SIGTERM that
        // comes in between must end the process cleanly, not kill it.
        shutdown::install().map_err(|e| MeshError::new("shutdown signal", e))?;
        Ok(ServiceLoop {
            service,
            heartbeat: mesh.publisher::<HeartbeatTopic>()?,
            beat: Heartbeat {
                service: service.code(),
                pid: std::process::id(),
                ..Default::default()
            },
            last_beat_ns: 0,
            current: Header::default(),
        })
    }

    pub fn service(&self) -> ServiceId {
        self.service
    }

    /// Deadline misses so far.
    pub fn deadline_misses(&self) -> u64 {
        self.beat.deadline_misses
    }

    /// Runs until shutdown or until `handler` returns [`Flow::Stop`]. Errors of the handler end
    /// the loop and are returned.
    pub fn run<E: From<MeshError>>(
        &mut self,
        inputs: &[Input<'_>],
        interval: Option<Duration>,
        mut handler: impl FnMut(&mut ServiceLoop, LoopEvent) -> Result<Flow, E>,
    ) -> Result<LoopExit, E> {
        let signal = shutdown::install().map_err(|e| MeshError::new("shutdown signal", e))?;
        let waitset = WaitSetBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| MeshError::new("create waitset", format!("{e:?}")))?;
        let attach_err = |e| MeshError::new("attach to waitset", format!("{e:?}"));
        let signal_guard = waitset.attach_notification(&signal).map_err(attach_err)?;
        let mut guards = Vec::with_capacity(inputs.len());
        for input in inputs {
            let guard = match input.deadline {
                Some(d) => waitset.attach_deadline(input.source, d),
                None => waitset.attach_notification(input.source),
            }
            .map_err(attach_err)?;
            guards.push(guard);
        }
        let interval_guard = match interval {
            Some(i) => Some(waitset.attach_interval(i).map_err(attach_err)?),
            None => None,
        };

        let mut events: Vec<LoopEvent> = Vec::with_capacity(inputs.len() + 1);
        while !shutdown::requested() {
            events.clear();
            let woke = waitset.wait_and_process_once(|id| {
                if id.has_event_from(&signal_guard) {
                    return CallbackProgression::Continue;
                }
                if let Some(g) = &interval_guard {
                    if id.has_event_from(g) {
                        events.push(LoopEvent::Interval);
                    }
                }
                for (i, g) in guards.iter().enumerate() {
                    if id.has_event_from(g) {
                        events.push(LoopEvent::Input(i));
                    } else if id.has_missed_deadline(g) {
                        events.push(LoopEvent::DeadlineMissed(i));
                    }
                }
                CallbackProgression::Continue
            });
            if let Err(e) = woke {
                return Err(MeshError::new("wait for inputs", format!("{e:?}")).into());
            }
            if shutdown::requested() {
                break;
            }
            let started = monotonic_ns();
            for &event in &events {
                if let LoopEvent::DeadlineMissed(_) = event {
                    self.beat.deadline_misses += 1;
                }
                if handler(self, event)? == Flow::Stop {
                    self.finish_pass(inputs, started, true)?;
                    return Ok(LoopExit::Stopped);
                }
            }
            self.finish_pass(inputs, started, false)?;
        }
        Ok(LoopExit::Shutdown)
    }

    fn finish_pass(
        &mut self,
        inputs: &[Input<'_>],
        started: u64,
        force: bool,
    ) -> Result<(), MeshError> {
        let now = monotonic_ns();
        self.beat.loops += 1;
        self.beat.loop_time_ns = now - started;
        if force || now - self.last_beat_ns >= HEARTBEAT_MIN_PERIOD.as_nanos() as u64 {
            let mut total = ReaderStats::default();
            for input in inputs {
                total += input.source.reader_stats();
            }
            self.beat.received = total.received;
            self.beat.rejected = total.rejected;
            self.beat.dropped = total.dropped;
            self.beat.header = Header {
                origin_ns: self.current.origin_ns,
                tick: self.current.tick,
                sim_time_s: self.current.sim_time_s,
                ..Default::default()
            };
            self.heartbeat.publish(self.beat)?;
            self.last_beat_ns = now;
        }
        Ok(())
    }
}
