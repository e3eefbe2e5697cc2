//! The one lockstep driver of the tick-handling services (tracker, camera, detector, predictor,
//! planner, AFCS bridge). A shell gives it three things: its [`Step`] (the library behind the mapping from
//! and to wire samples), its [`Inputs`] (which topics, and how one tick's inputs are put
//! together) and how to publish a tick's outputs. The driver does the rest, once for all:
//! the Stop on the control topic, the journal replay after a restart, stale and repeated
//! ticks (a repeat is answered with the cached output), the journal record before each new
//! tick is handled, and the heartbeat's current tick.

use super::{replay_journal, stop_requested, Context, TickCache, IDLE_WAKE};
use crate::sys::exit::Failure;
use oats_shared::journal::{Entry, Pair, With};
use oats_shared::pubsub::PolledReader;
use oats_shared::service_loop::{Flow, Input, LoopEvent, ServiceLoop, Waitable};
use oats_shared::topic::{GroundCommandTopic, Topic};
use oats_shared::wire::{GroundCommand, Header, ServiceId, Stamped};
use oats_shared::{Mesh, MeshSubscriber, ReaderKind};
use std::cell::RefCell;

/// A service's work on one tick.
pub trait Step {
    /// One tick's inputs, as journaled.
    type In: Entry + Copy;
    /// One tick's outputs, as published.
    type Out: Copy;
    fn step(&mut self, inputs: &Self::In) -> Result<Self::Out, Failure>;
}

/// One tick's inputs as they came: the header they are keyed by (its tick is the tick's),
/// the inputs, and whether they ask again for a tick already handled.
pub struct Ready<I> {
    pub header: Header,
    pub inputs: I,
    pub repeat: bool,
}

/// Where a service's inputs come from.
pub trait Inputs {
    type In;
    /// The subscribers the loop waits on.
    fn waitables(&self) -> Vec<&dyn Waitable>;
    /// Reads what arrived: the ticks whose inputs are complete, in order. `handled` is the
    /// tick handled last (a sample of it is a repeat).
    fn take(&self, handled: Option<u64>) -> Result<Vec<Ready<Self::In>>, Failure>;
}

/// One topic, each sample a tick's whole input (tracker: the state; predictor: the
/// observation).
pub struct Single<T: Topic> {
    sub: MeshSubscriber<T::Payload>,
}

impl<T: Topic> Single<T> {
    pub fn open(mesh: &Mesh) -> Result<Self, Failure> {
        Ok(Single {
            sub: mesh.subscriber::<T>(ReaderKind::Lossless)?,
        })
    }
}

impl<T: Topic> Inputs for Single<T> {
    type In = T::Payload;
    fn waitables(&self) -> Vec<&dyn Waitable> {
        vec![&self.sub]
    }
    fn take(&self, _handled: Option<u64>) -> Result<Vec<Ready<T::Payload>>, Failure> {
        let mut ready = Vec::new();
        while let Some(s) = self.sub.take()? {
            ready.push(Ready {
                header: *s.header(),
                inputs: s,
                repeat: true,
            });
        }
        Ok(ready)
    }
}

/// Two topics: a tick is keyed by `K`'s sample and handled with the newest `N` of at least
/// the same tick (planner: the estimate and the state; AFCS bridge: the setpoint and the
/// state). In lockstep both are of the same tick; in real time the state may be newer. Only
/// `K` wakes the service: `N` is published before the chain that leads to `K` (the state
/// starts every tick), so it is there when `K` comes, and a wake-up for it would find nothing
/// to do.
pub struct Keyed<N: Topic, K: Topic> {
    newest: PolledReader<N::Payload>,
    key: MeshSubscriber<K::Payload>,
    /// The newest sample of each.
    slots: RefCell<Slots<N, K>>,
}

struct Slots<N: Topic, K: Topic> {
    newest: Option<N::Payload>,
    key: Option<K::Payload>,
}

impl<N: Topic, K: Topic> Keyed<N, K> {
    pub fn open(mesh: &Mesh) -> Result<Self, Failure> {
        Ok(Keyed {
            newest: mesh.unwoken_reader::<N>(ReaderKind::Lossless)?,
            key: mesh.subscriber::<K>(ReaderKind::Lossless)?,
            slots: RefCell::new(Slots {
                newest: None,
                key: None,
            }),
        })
    }
}

/// Keeps the newest tick's sample that `take` gives in `slot`; whether one of them was of tick
/// `handled` (asking for that tick's output again).
fn keep_newest<T: Stamped + Copy>(
    take: impl Fn() -> Result<Option<T>, oats_shared::MeshError>,
    slot: &mut Option<T>,
    handled: Option<u64>,
) -> Result<bool, Failure> {
    let mut repeated = false;
    while let Some(s) = take()? {
        let tick = s.header().tick;
        repeated |= handled == Some(tick);
        if slot.is_none_or(|old| tick >= old.header().tick) {
            *slot = Some(s);
        }
    }
    Ok(repeated)
}

impl<N: Topic, K: Topic> Inputs for Keyed<N, K> {
    type In = Pair<N::Payload, K::Payload>;
    fn waitables(&self) -> Vec<&dyn Waitable> {
        vec![&self.key]
    }
    fn take(&self, handled: Option<u64>) -> Result<Vec<Ready<Self::In>>, Failure> {
        let mut slots = self.slots.borrow_mut();
        let slots = &mut *slots;
        let repeat = keep_newest(|| self.newest.take(), &mut slots.newest, handled)?
            | keep_newest(|| self.key.take(), &mut slots.key, handled)?;
        let (Some(n), Some(k)) = (slots.newest, slots.key) else {
            return Ok(Vec::new());
        };
        if n.header().tick < k.header().tick {
            return Ok(Vec::new());
        }
        Ok(vec![Ready {
            header: *k.header(),
            inputs: Pair(n, k),
            repeat,
        }])
    }
}

/// Inputs `I` and the ground's commands: each new tick's inputs come with the first command
/// due at or before it (a zero command when none; one per tick, later ones wait for the next
/// ticks), so the command is in the tick's journal record and a restart replays it.
pub struct Commanded<I: Inputs> {
    inner: I,
    /// Unwoken: commands wait for the next tick's inputs, and a woken reader would cost every
    /// tick a read of its (empty) wake-ups.
    commands: PolledReader<GroundCommand>,
    pending: RefCell<std::collections::VecDeque<GroundCommand>>,
}

impl<I: Inputs> Commanded<I> {
    pub fn open(mesh: &Mesh, inner: I) -> Result<Self, Failure> {
        Ok(Commanded {
            inner,
            commands: mesh.unwoken_reader::<GroundCommandTopic>(ReaderKind::Lossless)?,
            pending: RefCell::new(Default::default()),
        })
    }
}

impl<I: Inputs> Inputs for Commanded<I> {
    type In = With<I::In, GroundCommand>;
    fn waitables(&self) -> Vec<&dyn Waitable> {
        // Commands wake no one: they wait for the next tick's inputs.
        self.inner.waitables()
    }
    fn take(&self, handled: Option<u64>) -> Result<Vec<Ready<Self::In>>, Failure> {
        let mut pending = self.pending.borrow_mut();
        while let Some(c) = self.commands.take()? {
            pending.push_back(c);
        }
        let ready = self.inner.take(handled)?;
        Ok(ready
            .into_iter()
            .map(|r| {
                let new = handled.is_none_or(|h| r.header.tick > h);
                let due = pending
                    .front()
                    .is_some_and(|c| c.header.tick <= r.header.tick);
                let command = if new && due {
                    pending.pop_front().unwrap_or_default()
                } else {
                    GroundCommand::default()
                };
                Ready {
                    header: r.header,
                    inputs: With(r.inputs, command),
                    repeat: r.repeat,
                }
            })
            .collect())
    }
}

/// Runs service `name` until Stop or a shutdown signal.
pub fn drive<S: Step, I: Inputs<In = S::In>>(
    ctx: &Context,
    name: &'static str,
    id: ServiceId,
    mut work: S,
    inputs: I,
    publish: impl Fn(&S::Out) -> Result<S::Out, Failure>,
) -> Result<(), Failure> {
    let mut cache: TickCache<S::Out> = TickCache::new();
    let mut journal = replay_journal(ctx, name, &mut cache, |i| work.step(i))?;
    let control = ctx.control()?;
    let mut service = ServiceLoop::new(&ctx.mesh, id)?;
    ctx.poll_ahead(&mut service);
    let mut waits = vec![Input::new(&control)];
    waits.extend(inputs.waitables().into_iter().map(Input::new));
    service.run(&waits, Some(IDLE_WAKE), |svc, event| {
        if event == LoopEvent::Input(0) && stop_requested(&control)? {
            return Ok(Flow::Stop);
        }
        for r in inputs.take(cache.tick())? {
            let k = r.header.tick;
            if cache.stale(k) {
                continue;
            }
            if let Some(out) = cache.output_of(k) {
                if r.repeat {
                    publish(&out)?;
                }
                continue;
            }
            svc.current = r.header;
            journal.record(k, &r.inputs)?;
            let out = work.step(&r.inputs)?;
            cache.store(k, publish(&out)?);
        }
        Ok::<_, Failure>(Flow::Continue)
    })?;
    Ok(())
}
