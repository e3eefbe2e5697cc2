//! The loop every service process runs: block on a WaitSet until an input arrives, an input's
//! deadline passes, an interval elapses or a shutdown signal comes. A loop whose input is
//! periodic (real time) may instead poll a short window around the time it is due
//! ([`ServiceLoop::poll_ahead`], [`crate::cadence`]); it never spins longer.
//!
//! Each pass publishes the service's heartbeat (at most [`HEARTBEAT_MIN_PERIOD`] apart, so a
//! loop at thousands of ticks per second does not flood the heartbeat topic).

use crate::cadence::{Cadence, Plan, PollWindow};
use crate::clock::{monotonic_ns, process_cpu_ns};
use crate::mesh::{Mesh, MeshError};
use crate::park_timer::ParkTimer;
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
    /// Whether samples are waiting, seen without a system call (for polling).
    fn has_pending(&self) -> bool {
        false
    }
}

impl<T: ZeroCopySend + Stamped + Validate + Copy + Debug + 'static> Waitable for MeshSubscriber<T> {
    fn reader_stats(&self) -> ReaderStats {
        self.stats()
    }
    fn has_pending(&self) -> bool {
        self.has_samples()
    }
}

/// A timer as an input: the loop wakes when it fires (the caller sets and consumes it).
impl Waitable for crate::park_timer::ParkTimer {}

/// One input of the loop and how long it may stay silent.
pub struct Input<'a> {
    /// What the loop waits on: a subscriber, a listener or a timer.
    pub source: &'a dyn Waitable,
    /// When set, silence longer than this wakes the loop with [`LoopEvent::DeadlineMissed`].
    pub deadline: Option<Duration>,
}

impl<'a> Input<'a> {
    /// An input that may stay silent for ever.
    pub fn new(source: &'a dyn Waitable) -> Self {
        Input {
            source,
            deadline: None,
        }
    }
    /// An input whose silence longer than `deadline` wakes the loop.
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
    /// Wait for the next event.
    Continue,
    /// Leave the loop (`LoopExit::Stopped`).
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
    /// When the periodic input is due, if the loop polls for it.
    cadence: Option<Cadence>,
}

impl ServiceLoop {
    /// The loop of `service` on `mesh`, with its heartbeat publisher; SIGINT and SIGTERM end
    /// it from here on.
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
            cadence: None,
        })
    }

    /// The inputs come every `period` (real time): poll for them in `poll`'s window around
    /// the time the next is due instead of blocking until it comes. The due time is learned
    /// from the `publish_ns` of the samples the handler puts in [`ServiceLoop::current`].
    pub fn poll_ahead(&mut self, period: Duration, poll: PollWindow) {
        // A parked loop must wake when asked: the default timer slack (50 µs) would spend a
        // third of the lead.
        // SAFETY: PR_SET_TIMERSLACK takes one integer argument and changes only this thread.
        unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1_000 as libc::c_ulong) };
        self.cadence = Some(Cadence::new(period, poll));
    }

    /// What the heartbeat says of the flight log (the launcher's; `good_to_tick` once it
    /// stopped).
    pub fn set_log_state(&mut self, state: crate::wire::LogState, good_to_tick: u64) {
        self.beat.log_state = state.code();
        self.beat.log_good_to_tick = good_to_tick;
    }

    /// The service whose loop this is.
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
        let timers = Timers::new(self.cadence.is_some(), interval)?;
        let attached = Attached::attach(&waitset, &signal, inputs, &timers)?;
        let mut events: Vec<LoopEvent> = Vec::with_capacity(inputs.len() + 1);
        while !shutdown::requested() {
            events.clear();
            let plan = match &self.cadence {
                Some(c) => c.plan(monotonic_ns()),
                None => Plan::Block,
            };
            if let Plan::PollUntil(until) = plan {
                if !self.poll_window(inputs, until, &mut events) {
                    continue;
                }
            }
            attached.wait(&waitset, plan, &timers, &mut events)?;
            if shutdown::requested() {
                break;
            }
            if self.dispatch(inputs, &events, &mut handler)? == Flow::Stop {
                return Ok(LoopExit::Stopped);
            }
        }
        Ok(LoopExit::Shutdown)
    }

    /// Polls the inputs until `until`; whether they came (counted in the heartbeat: windows and
    /// hits). A window that passed empty tells the cadence.
    fn poll_window(
        &mut self,
        inputs: &[Input<'_>],
        until: u64,
        events: &mut Vec<LoopEvent>,
    ) -> bool {
        self.beat.poll_windows += 1;
        if poll(inputs, until, events) {
            self.beat.poll_hits += 1;
            return true;
        }
        if let Some(c) = &mut self.cadence {
            c.window_passed();
        }
        false
    }

    /// Hands each event to `handler` (a missed deadline counted first), then closes the pass.
    fn dispatch<E: From<MeshError>>(
        &mut self,
        inputs: &[Input<'_>],
        events: &[LoopEvent],
        handler: &mut impl FnMut(&mut ServiceLoop, LoopEvent) -> Result<Flow, E>,
    ) -> Result<Flow, E> {
        let started = monotonic_ns();
        for &event in events {
            if let LoopEvent::DeadlineMissed(_) = event {
                self.beat.deadline_misses += 1;
            }
            if handler(self, event)? == Flow::Stop {
                self.finish_pass(inputs, started, true)?;
                return Ok(Flow::Stop);
            }
        }
        self.finish_pass(inputs, started, false)?;
        Ok(Flow::Continue)
    }

    /// Tells the cadence when the newest input was published.
    fn note_arrival(&mut self) {
        if let Some(c) = &mut self.cadence {
            if self.current.publish_ns > 0 {
                c.arrived(self.current.publish_ns);
            }
        }
    }

    fn finish_pass(
        &mut self,
        inputs: &[Input<'_>],
        started: u64,
        force: bool,
    ) -> Result<(), MeshError> {
        self.note_arrival();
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
            self.beat.cpu_ns = process_cpu_ns();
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

/// Polls `inputs` until one has samples (its [`LoopEvent::Input`] in `events`, true) or
/// `until` passes (false). Yields the core between looks, so that the process that will
/// publish the input can run on it.
fn poll(inputs: &[Input<'_>], until: u64, events: &mut Vec<LoopEvent>) -> bool {
    loop {
        events.extend(
            inputs
                .iter()
                .enumerate()
                .filter(|(_, i)| i.source.has_pending())
                .map(|(i, _)| LoopEvent::Input(i)),
        );
        if !events.is_empty() {
            return true;
        }
        if shutdown::requested() || monotonic_ns() >= until {
            return false;
        }
        // SAFETY: sched_yield has no preconditions.
        unsafe { libc::sched_yield() };
    }
}

/// The loop's own timers: the park timer where it polls ahead (it parks on an exact timer
/// beside its inputs), and the interval's ticker — a timer of its own, not the WaitSet's: that
/// one rounds each wait up to a whole millisecond, and the plant's ticks would jitter by as
/// much.
struct Timers {
    park: Option<ParkTimer>,
    ticker: Option<Ticker>,
}

impl Timers {
    fn new(parks: bool, interval: Option<Duration>) -> Result<Self, MeshError> {
        let park = match parks {
            true => Some(ParkTimer::new().map_err(|e| MeshError::new("park timer", e))?),
            false => None,
        };
        let ticker = match interval {
            Some(i) => Some(Ticker::start(i).map_err(|e| MeshError::new("interval timer", e))?),
            None => None,
        };
        Ok(Timers { park, ticker })
    }
}

/// Everything the loop waits on, attached to its WaitSet: the shutdown signal, each input
/// (with its deadline, if any), the park timer and the interval.
struct Attached<'w, 'a> {
    signal: WaitSetGuard<'w, 'a, ipc::Service>,
    inputs: Vec<WaitSetGuard<'w, 'a, ipc::Service>>,
    park: Option<WaitSetGuard<'w, 'a, ipc::Service>>,
    interval: Option<WaitSetGuard<'w, 'a, ipc::Service>>,
}

impl<'w, 'a> Attached<'w, 'a> {
    fn attach(
        waitset: &'w WaitSet<ipc::Service>,
        signal: &'a shutdown::ShutdownSignal,
        inputs: &'a [Input<'a>],
        timers: &'a Timers,
    ) -> Result<Self, MeshError> {
        let attach_err = |e| MeshError::new("attach to waitset", format!("{e:?}"));
        let signal = waitset.attach_notification(signal).map_err(attach_err)?;
        let mut guards = Vec::with_capacity(inputs.len());
        for input in inputs {
            let guard = match input.deadline {
                Some(d) => waitset.attach_deadline(input.source, d),
                None => waitset.attach_notification(input.source),
            }
            .map_err(attach_err)?;
            guards.push(guard);
        }
        let park = match &timers.park {
            Some(t) => Some(waitset.attach_notification(t).map_err(attach_err)?),
            None => None,
        };
        let interval = match &timers.ticker {
            Some(t) => Some(waitset.attach_notification(&t.timer).map_err(attach_err)?),
            None => None,
        };
        Ok(Attached {
            signal,
            inputs: guards,
            park,
            interval,
        })
    }

    /// Waits as `plan` says (parked until its time, or blocked until an input), and adds what
    /// woke the loop to `events`. After a poll that found the inputs, `events` holds them.
    fn wait(
        &self,
        waitset: &WaitSet<ipc::Service>,
        plan: Plan,
        timers: &Timers,
        events: &mut Vec<LoopEvent>,
    ) -> Result<(), MeshError> {
        let collect = |id: WaitSetAttachmentId<ipc::Service>| {
            if id.has_event_from(&self.signal) {
                return CallbackProgression::Continue;
            }
            if let (Some(g), Some(timer)) = (&self.park, &timers.park) {
                if id.has_event_from(g) {
                    timer.consume();
                    return CallbackProgression::Continue;
                }
            }
            if let (Some(g), Some(t)) = (&self.interval, &timers.ticker) {
                if id.has_event_from(g) && t.elapsed() {
                    events.push(LoopEvent::Interval);
                }
            }
            for (i, g) in self.inputs.iter().enumerate() {
                if id.has_event_from(g) {
                    events.push(LoopEvent::Input(i));
                } else if id.has_missed_deadline(g) {
                    events.push(LoopEvent::DeadlineMissed(i));
                }
            }
            CallbackProgression::Continue
        };
        let woke = match (plan, &timers.park) {
            (Plan::ParkUntil(t), Some(timer)) => {
                timer
                    .fire_at(t)
                    .map_err(|e| MeshError::new("park timer", e))?;
                waitset.wait_and_process_once(collect)
            }
            (Plan::PollUntil(_), _) => Ok(iceoryx2::waitset::WaitSetRunResult::AllEventsHandled),
            _ => waitset.wait_and_process_once(collect),
        };
        woke.map(drop)
            .map_err(|e| MeshError::new("wait for inputs", format!("{e:?}")))
    }
}

/// A loop's interval: a timer that fires every `period` on a fixed schedule from its start
/// (a late pass does not shift the ones after it; passes missed altogether are skipped).
struct Ticker {
    timer: ParkTimer,
    period_ns: u64,
    next_ns: std::cell::Cell<u64>,
}

impl Ticker {
    fn start(period: Duration) -> Result<Self, String> {
        let period_ns = period.as_nanos().max(1) as u64;
        let next = monotonic_ns() + period_ns;
        let timer = ParkTimer::new()?;
        timer.fire_at(next)?;
        Ok(Ticker {
            timer,
            period_ns,
            next_ns: std::cell::Cell::new(next),
        })
    }

    /// Whether the interval elapsed (the timer's descriptor may be readable a moment early
    /// only if set so, never); sets it for the next.
    fn elapsed(&self) -> bool {
        let now = monotonic_ns();
        if now < self.next_ns.get() {
            return false;
        }
        let mut next = self.next_ns.get() + self.period_ns;
        if next <= now {
            next += (now - next).div_ceil(self.period_ns).max(1) * self.period_ns;
        }
        self.next_ns.set(next);
        // Setting it consumes the expiry. A failure here leaves the timer unset: the next
        // pass would never come, so fall back to firing at once (and trying again then).
        if self.timer.fire_at(next).is_err() {
            self.timer.consume();
        }
        true
    }
}
