//! `FlightSeries`: what the report's charts show, gathered from a flight log record by record
//! — bounded, however long the flight (each series keeps at most `POINTS` points, spans at
//! most `SPANS`).

use crate::stats::histogram::Histogram;
use crate::trace::{Bands, Trace};
use oats_shared::chain::ChainTimes;
use oats_shared::flight_log::{LogTopic, Record};
use oats_shared::wire::*;
use std::collections::BTreeMap;

/// Ticks of publish times kept to pair chain topics (a log is in arrival order, a few ticks
/// apart at most).
const CHAIN_MEMORY: usize = 1000;

/// Points a plotted series keeps (a chart is under 700 pixels wide; a map's path at this
/// many points is smooth).
const POINTS: usize = 8192;

/// Shaded spans a chart keeps.
const SPANS: usize = 1000;

/// What the plots show, gathered from the log record by record: bounded, however long the
/// flight.
pub struct FlightSeries {
    dt: f64,
    /// The newest tick taken of each topic: a restarted service repeats ticks, taken once.
    newest: BTreeMap<LogTopic, u64>,
    /// The helicopter: (t, x, y, z, behaviour flown).
    pub heli: Trace<(f64, f64, f64, f64, Behaviour)>,
    /// The target's true path: (x, y).
    pub truth: Trace<(f64, f64)>,
    /// The estimates: (x, y, hidden).
    pub est: Trace<(f64, f64, bool)>,
    /// Horizontal distance to the target: (t, m).
    pub dist: Trace<(f64, f64)>,
    /// The running errors E2d, E4d, E6d: (t, [m; 3]).
    pub errors: Trace<(f64, [f64; 3])>,
    /// When the networks were retrained, s.
    pub retrains: Trace<f64>,
    generation: u32,
    /// The planner's behaviour from a tick on, for the states of the next ticks.
    behaviour: BTreeMap<u64, Behaviour>,
    /// The target's true position of recent ticks, for the distance of a later state.
    truth_at: BTreeMap<u64, (f64, f64)>,
    chain: ChainTimes,
    /// Each hop's latency, by the service that published it.
    pub hops: BTreeMap<&'static str, Histogram>,
    /// The chain's latency: the AFCS command's publish after the tick's origin (the plant's
    /// publish of its state).
    pub end_to_end: Histogram,
    /// The spans of time the camera did not see the target, s.
    pub hidden: Bands,
}

impl FlightSeries {
    /// Nothing gathered yet, for a log of tick `dt` seconds.
    pub fn new(dt: f64) -> Self {
        FlightSeries {
            dt,
            newest: BTreeMap::new(),
            heli: Trace::new(POINTS),
            truth: Trace::new(POINTS),
            est: Trace::new(POINTS),
            dist: Trace::new(POINTS),
            errors: Trace::new(POINTS),
            retrains: Trace::new(POINTS),
            generation: 0,
            behaviour: BTreeMap::new(),
            truth_at: BTreeMap::new(),
            chain: ChainTimes::new(CHAIN_MEMORY),
            hops: BTreeMap::new(),
            end_to_end: Histogram::new(),
            hidden: Bands::new(SPANS, 0.5 * dt),
        }
    }

    /// Takes one record of the log (a tick a restarted service repeats is taken once).
    pub fn add(&mut self, r: &Record) {
        let tick = r.header().tick;
        if self.newest.get(&r.topic()).is_some_and(|&n| tick <= n) {
            return;
        }
        self.newest.insert(r.topic(), tick);
        let t = tick as f64 * self.dt;
        let noted = self.chain.note(r.topic(), r.header());
        if let Some(us) = noted.hop_us {
            self.hops.entry(r.topic().publisher()).or_default().add(us);
        }
        if let Some(us) = noted.end_to_end_us {
            self.end_to_end.add(us);
        }
        match r {
            Record::PlannerSetpoint(p) => {
                self.behaviour
                    .insert(tick, p.behaviour().unwrap_or(Behaviour::Ppb));
            }
            Record::VehicleState(s) => self.state(tick, t, s),
            Record::TargetObservation(o) if !o.is_visible() => self.hidden.add(t, t + self.dt),
            Record::TargetTruth(v) => {
                self.truth.push((v.position.x, v.position.y));
                self.truth_at.insert(tick, (v.position.x, v.position.y));
                // States come within a few ticks of their truth.
                while self
                    .truth_at
                    .first_key_value()
                    .is_some_and(|(k, _)| k + (CHAIN_MEMORY as u64) < tick)
                {
                    self.truth_at.pop_first();
                }
            }
            Record::TargetEstimate(e) => {
                let hidden = matches!(
                    e.mode(),
                    Some(EstimateMode::Predicting) | Some(EstimateMode::Lost)
                );
                self.est.push((e.position.x, e.position.y, hidden));
                self.errors.push((t, e.running_error));
                if e.model_generation > self.generation {
                    if self.generation > 0 {
                        self.retrains.push(t);
                    }
                    self.generation = e.model_generation;
                }
            }
            _ => {}
        }
    }

    fn state(&mut self, tick: u64, t: f64, s: &VehicleState) {
        let flown = self
            .behaviour
            .range(..=tick)
            .next_back()
            .map(|(k, b)| (*k, *b));
        if let Some((from, _)) = flown {
            // Older behaviours are behind every state to come.
            self.behaviour = self.behaviour.split_off(&from);
        }
        let b = flown.map_or(Behaviour::Ppb, |(_, b)| b);
        let p = s.true_position;
        self.heli.push((t, p.x, p.y, p.z, b));
        if let Some((x, y)) = self.truth_at.get(&tick.saturating_sub(1)) {
            self.dist
                .push((t, ((p.x - x).powi(2) + (p.y - y).powi(2)).sqrt()));
        }
    }
}
