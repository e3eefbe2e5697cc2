//! The flight recorder: writes every sample to the flight log and keeps what the summary
//! needs — coverage, estimate errors, clearance, latencies and the run's digest.

use super::camera_verdict::CameraVerdict;
use super::meet::Meet;
use super::prediction_score::PredictionScore;
use super::tracking::Tracking;
use crate::stats::Quantiles;
use nalgebra::Point3;
use oats_shared::chain::ChainTimes;
use oats_shared::flight_log::{LogError, LogHeader, LogTopic, LogWriter, Record};
use oats_shared::wire::*;
use oats_shared::world::World;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// Records written between two flushes of the flight log in lockstep, where 2,000 records are
/// a few milliseconds of wall time.
pub const FLUSH_EVERY: u64 = 2000;
/// The longest a written record waits in the writer's buffer (8 KiB, ~50 records) before it
/// is handed to the kernel, where a SIGKILLed launcher cannot lose it. A flowing flight
/// spills the buffer more often than this; a held or stalled one (nothing more to record)
/// kept its last records in it until the end. (Not an fsync: a power cut may still lose what
/// the kernel has not written.)
pub const FLUSH_AFTER: Duration = Duration::from_secs(1);
use std::io::BufWriter;

/// Latencies of the chain, µs: per chain topic its hop from the topic upstream (keyed by the
/// topic's publisher: "tracker", "predictor", …), and end to end.
#[derive(Debug, Default)]
pub struct Hops {
    pub by_publisher: BTreeMap<&'static str, Quantiles>,
    pub end_to_end: Quantiles,
}

/// FNV-1a, 64 bit: a stable hash (std's hasher may change between releases).
#[derive(Debug, Clone, Copy)]
struct Fnv(u64);

impl Fnv {
    fn new() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
    fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 ^= *b as u64;
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
}

/// Ticks of publish times kept to pair a chain topic with its upstream (the plant runs at most
/// `RECORDER_WINDOW` ticks ahead).
const CHAIN_MEMORY: usize = 4 * crate::services::RECORDER_WINDOW as usize;

/// Ticks a sample waits for its partner of the same tick from another topic (see `Meet`).
pub const PAIRING_WINDOW: u64 = CHAIN_MEMORY as u64;

/// The score of the predictions the predictor chose (the models' follow it).
const CHOSEN: usize = 0;

pub struct Recorder {
    log: LogWriter<BufWriter<std::fs::File>>,
    world: World,
    /// The newest tick counted of each topic. A topic's writer publishes its ticks in order
    /// (a restarted one repeats the newest, then goes on), so a sample of this tick or an
    /// older one is a repeat: logged, counted once. (A set of every (topic, tick) seen grew
    /// with the mission, rehashing as it went.)
    newest: BTreeMap<LogTopic, u64>,
    digests: BTreeMap<LogTopic, Fnv>,
    chain: ChainTimes,
    pub hops: Hops,
    /// A tick's estimate meets that tick's truth, whichever is read first.
    estimate_meets_truth: Meet<TargetEstimate, Vec2>,
    /// The predictor's +2d, +4d, +6d control points made while it observed, scored against
    /// the truth of their ticks (kind `CHOSEN`); and every model's, at the ticks all of them
    /// predict (kind 1 + the model's `PredictionModel` code).
    predictions: PredictionScore,
    /// How often each model was chosen per horizon.
    pub chosen: [[u64; 3]; 3],
    pub common_ticks: u64,
    pub visible_ticks: u64,
    pub observed_ticks: u64,
    pub occlusions: u64,
    pub longest_occlusion: u64,
    current_occlusion: u64,
    pub error_visible: Quantiles,
    pub error_hidden: Quantiles,
    pub collisions: u64,
    pub min_clearance: f64,
    pub last_state: Option<VehicleState>,
    pub last_truth: Option<TargetTruth>,
    pub last_observation: Option<TargetObservation>,
    pub last_estimate: Option<TargetEstimate>,
    pub last_setpoint: Option<PlannerSetpoint>,
    /// Highest tick whose AfcsCommand was recorded.
    pub last_command_tick: Option<u64>,
    pub unflushed: u64,
    /// When the flight log was last flushed.
    flushed_at: Instant,
    /// The newest tick recorded when writing the flight log failed, and why (the log is good
    /// up to there).
    pub log_stopped: Option<(u64, String)>,
    /// The newest tick in the log at its last successful flush.
    flushed_tick: Option<u64>,
    /// The newest heartbeat of each service (by service code).
    pub heartbeats: BTreeMap<u32, Heartbeat>,
    /// CPU time of each process, by (service code, pid), from its newest heartbeat: a
    /// restarted service's processes add up.
    pub process_cpu_ns: BTreeMap<(u32, u32), u64>,
    /// Wall time between the states of consecutive ticks, µs: in real time, how evenly the
    /// plant keeps the period.
    pub tick_intervals_us: Quantiles,
    /// The newest report of the AFCS bridge's autopilot link (MAVLink missions only), and when
    /// the autopilot was first heard and first engaged (monotonic ns).
    pub link: Option<AutopilotLink>,
    /// The ground's commands the ground link passed to the planner.
    pub ground_commands: u64,
    pub link_heard_ns: Option<u64>,
    pub link_engaged_ns: Option<u64>,
    /// Commands the AFCS bridge's safety guard replaced, by reason.
    pub interventions: BTreeMap<&'static str, u64>,
    /// Ticks the planner flew the obstacle-overfly behaviour, and how often it entered it.
    pub oob_ticks: u64,
    pub climbs: u64,
    pub max_altitude: f64,
    /// Times a lost target was seen again, and the longest search, in ticks.
    pub reacquisitions: u64,
    pub longest_search: u64,
    /// Ticks of the search going on now (0 when the target is in view).
    pub current_search: u64,
    /// The tracking figures (hidden-tick error, reachable disc, coverage, distance).
    pub tracking: Tracking,
    /// A rendered mission's camera against the geometric model.
    pub camera: Option<CameraVerdict>,
    /// Sum of the vehicle's altitude over its states, m (for the mean).
    pub altitude_sum: f64,
    pub states: u64,
}

/// The header's wall-clock and per-process fields (origin, publish time, sequence): hashed as
/// zeros, so what is hashed is equal for equal seeds.
const WALL_CLOCK_BYTES: std::ops::Range<usize> = 16..40;

impl Fnv {
    /// `bytes`, its wall-clock header fields as zeros (no copy: the recorder hashes every
    /// sample).
    fn write_deterministic(&mut self, bytes: &[u8]) {
        self.write(&bytes[..WALL_CLOCK_BYTES.start]);
        self.write(&[0u8; WALL_CLOCK_BYTES.end - WALL_CLOCK_BYTES.start]);
        self.write(&bytes[WALL_CLOCK_BYTES.end..]);
    }
}

impl Recorder {
    /// A recorder writing the flight log into `file` (new, made by the run folder).
    pub fn create(
        file: std::fs::File,
        header: &LogHeader,
        world: World,
        tracking: Tracking,
    ) -> Result<Self, LogError> {
        Ok(Recorder {
            log: LogWriter::new(BufWriter::new(file), header)?,
            world,
            newest: BTreeMap::new(),
            digests: BTreeMap::new(),
            chain: ChainTimes::new(CHAIN_MEMORY),
            hops: Hops::default(),
            estimate_meets_truth: Meet::new(PAIRING_WINDOW),
            predictions: PredictionScore::new(1 + 3, PAIRING_WINDOW),
            chosen: [[0; 3]; 3],
            common_ticks: 0,
            visible_ticks: 0,
            observed_ticks: 0,
            occlusions: 0,
            longest_occlusion: 0,
            current_occlusion: 0,
            error_visible: Quantiles::new(),
            error_hidden: Quantiles::new(),
            collisions: 0,
            min_clearance: f64::INFINITY,
            last_state: None,
            last_truth: None,
            last_observation: None,
            last_estimate: None,
            last_setpoint: None,
            last_command_tick: None,
            unflushed: 0,
            flushed_at: Instant::now(),
            log_stopped: None,
            flushed_tick: None,
            heartbeats: BTreeMap::new(),
            process_cpu_ns: BTreeMap::new(),
            tick_intervals_us: Quantiles::new(),
            link: None,
            ground_commands: 0,
            link_heard_ns: None,
            link_engaged_ns: None,
            interventions: BTreeMap::new(),
            oob_ticks: 0,
            climbs: 0,
            max_altitude: f64::NEG_INFINITY,
            reacquisitions: 0,
            longest_search: 0,
            current_search: 0,
            tracking,
            camera: None,
            altitude_sum: 0.0,
            states: 0,
        })
    }

    pub fn records(&self) -> u64 {
        self.log.records
    }

    /// Whether the log is due a flush at `now`: [`FLUSH_EVERY`] records written since the
    /// last, or any written [`FLUSH_AFTER`] ago.
    pub fn flush_due(&self, now: Instant) -> bool {
        self.unflushed > FLUSH_EVERY
            || (self.unflushed > 0 && now.saturating_duration_since(self.flushed_at) >= FLUSH_AFTER)
    }

    pub fn flush(&mut self) -> Result<(), LogError> {
        self.flush_with(LogWriter::flush)
    }

    /// The last flush: the end mark, then what is buffered, so that a reader can tell this
    /// log from one cut off between two records.
    pub fn close(&mut self) -> Result<(), LogError> {
        self.flush_with(LogWriter::finish)
    }

    fn flush_with(
        &mut self,
        flush: fn(&mut LogWriter<BufWriter<std::fs::File>>) -> Result<(), LogError>,
    ) -> Result<(), LogError> {
        self.unflushed = 0;
        self.flushed_at = Instant::now();
        if self.log_stopped.is_none() {
            match flush(&mut self.log) {
                Ok(()) => self.flushed_tick = self.newest.values().copied().max(),
                Err(e) => self.stop_logging(e),
            }
        }
        Ok(())
    }

    /// A write to the flight log failed (a full disk, an I/O error): logging stops, said once,
    /// and the figures go on, so the flight goes on: on a vehicle a log is not worth a flight.
    fn stop_logging(&mut self, e: LogError) {
        // What was buffered since the last flush may be lost: the log is known good up to the
        // newest tick flushed.
        let at = self.flushed_tick.unwrap_or(0);
        eprintln!(
            "oats: the flight log could not be written at tick {at} ({e}); logging stopped, the \
             mission flies on and its summary says where the log ends"
        );
        self.log_stopped = Some((at, e.to_string()));
    }

    /// Logs a sample and takes it into the summary's figures (the first of its topic and
    /// tick only: repeats after a restart are logged but counted once).
    pub fn record(&mut self, r: &Record) -> Result<(), LogError> {
        let topic = r.topic();
        if self.log_stopped.is_none() {
            if let Err(e) = self.log.record_raw(topic, r.bytes()) {
                self.stop_logging(e);
            }
        }
        self.unflushed += 1;
        if let Record::Heartbeat(h) = r {
            // Every heartbeat is news (many services, many per tick).
            self.heartbeats.insert(h.service, *h);
            self.process_cpu_ns.insert((h.service, h.pid), h.cpu_ns);
            return Ok(());
        }
        if let Record::GroundCommand(_) = r {
            // Two commands may be due at one tick; each counts.
            self.ground_commands += 1;
        }
        if let Record::AutopilotLink(l) = r {
            // Every report is news (the tick stands still while the link is lost).
            self.autopilot_link(l);
            return Ok(());
        }
        let tick = r.header().tick;
        if self.newest.get(&topic).is_some_and(|&n| tick <= n) {
            return Ok(());
        }
        self.newest.insert(topic, tick);
        if topic.in_digest() {
            self.digests
                .entry(topic)
                .or_insert_with(Fnv::new)
                .write_deterministic(r.bytes());
        }
        let noted = self.chain.note(topic, r.header());
        if let Some(us) = noted.hop_us {
            let by = self.hops.by_publisher.entry(topic.publisher());
            by.or_default().add(us);
        }
        if let Some(us) = noted.end_to_end_us {
            self.hops.end_to_end.add(us);
        }
        match r {
            Record::VehicleState(s) => self.vehicle_state(s),
            Record::TargetObservation(o) => self.observation(o),
            Record::TargetTruth(t) => self.truth(t),
            Record::TargetEstimate(e) => self.estimate(e),
            Record::PlannerSetpoint(p) => self.setpoint(p),
            Record::AfcsCommand(c) => self.command(c),
            Record::GroundCommand(_) => {}
            Record::Heartbeat(_) | Record::MissionControl(_) | Record::AutopilotLink(_) => {}
        }
        Ok(())
    }

    fn vehicle_state(&mut self, s: &VehicleState) {
        let p = Point3::new(s.true_position.x, s.true_position.y, s.true_position.z);
        let clearance = self.world.clearance(&p);
        self.min_clearance = self.min_clearance.min(clearance);
        if clearance <= 0.0 {
            self.collisions += 1;
        }
        self.max_altitude = self.max_altitude.max(p.z);
        self.altitude_sum += p.z;
        self.states += 1;
        self.tracking.state(s.header.tick, s.true_position);
        if let Some(c) = &mut self.camera {
            c.state(s.header.tick, s.true_position);
        }
        if let Some(last) = self.last_state {
            if s.header.tick == last.header.tick + 1 {
                let ns = s.header.publish_ns.saturating_sub(last.header.publish_ns);
                self.tick_intervals_us.add(ns as f64 / 1e3);
            }
        }
        self.last_state = Some(*s);
    }

    fn autopilot_link(&mut self, l: &AutopilotLink) {
        let at = l.header.publish_ns;
        if l.phase() != Some(LinkPhase::WaitHeartbeat) {
            self.link_heard_ns.get_or_insert(at);
        }
        if l.phase() == Some(LinkPhase::Engaged) {
            self.link_engaged_ns.get_or_insert(at);
        }
        self.link = Some(*l);
    }

    fn truth(&mut self, t: &TargetTruth) {
        self.tracking.truth(t.header.tick, t.position);
        if let Some(c) = &mut self.camera {
            c.truth(t.header.tick, t.position);
        }
        if let Some((e, t)) = self.estimate_meets_truth.right(t.header.tick, t.position) {
            self.judge_estimate(&e, t);
        }
        self.predictions.truth(t.header.tick, t.position);
        self.last_truth = Some(*t);
    }

    fn observation(&mut self, o: &TargetObservation) {
        self.observed_ticks += 1;
        if o.is_visible() {
            self.visible_ticks += 1;
            self.current_occlusion = 0;
        } else {
            if self.current_occlusion == 0 {
                self.occlusions += 1;
            }
            self.current_occlusion += 1;
            self.longest_occlusion = self.longest_occlusion.max(self.current_occlusion);
        }
        self.tracking.observed(o);
        if let Some(c) = &mut self.camera {
            c.observed(o);
        }
        self.last_observation = Some(*o);
    }

    fn estimate(&mut self, e: &TargetEstimate) {
        if let Some((e, t)) = self.estimate_meets_truth.left(e.header.tick, *e) {
            self.judge_estimate(&e, t);
        }
        // An estimate is an observation exactly when its uncertainty is zero.
        let observed = e.uncertainty_m == 0.0 && e.mode() != Some(EstimateMode::Lost);
        if e.mode() == Some(EstimateMode::Lost) {
            self.current_search += 1;
            self.longest_search = self.longest_search.max(self.current_search);
        } else if observed {
            if self.current_search > 0 {
                self.reacquisitions += 1;
            }
            self.current_search = 0;
        }
        // Control points are predictions only from a model that saw the target now.
        let at = |k: usize| e.header.tick + 2 * (k as u64 + 1) * e.delay_ticks;
        if e.mode() == Some(EstimateMode::Observing) && e.predicting != 0 {
            for (k, p) in e.control_points.iter().enumerate() {
                self.predictions.predicted(CHOSEN, k, at(k), *p);
            }
            if e.predicting & 0b111 == 0b111 {
                self.common_ticks += 1;
                for (m, points) in e.model_points.iter().enumerate() {
                    for (k, p) in points.iter().enumerate() {
                        self.predictions.predicted(1 + m, k, at(k), *p);
                    }
                }
                for (k, c) in e.chosen.iter().enumerate() {
                    if let Some(row) = self.chosen.get_mut(*c as usize) {
                        row[k] += 1;
                    }
                }
            }
        }
        self.last_estimate = Some(*e);
    }

    /// An estimate against the truth of its tick.
    fn judge_estimate(&mut self, e: &TargetEstimate, truth: Vec2) {
        let err = ((e.position.x - truth.x).powi(2) + (e.position.y - truth.y).powi(2)).sqrt();
        match e.mode() {
            Some(EstimateMode::Observing) => self.error_visible.add(err),
            Some(EstimateMode::Predicting) | Some(EstimateMode::Lost) => {
                self.error_hidden.add(err);
                self.tracking
                    .hidden(e.header.tick, e.position, e.uncertainty_m, truth);
            }
            _ => {}
        }
    }

    /// E_2d, E_4d, E_6d over the mission: the mean distance of each horizon's predictions
    /// from where the target truly was at their time, and how many were scored.
    pub fn prediction_errors(&self) -> ([f64; 3], [usize; 3]) {
        self.predictions.score(CHOSEN).means()
    }

    /// E_2d, E_4d, E_6d of each model (by `PredictionModel` code), on the ticks all of them
    /// predicted.
    pub fn model_errors(&self) -> [[f64; 3]; 3] {
        std::array::from_fn(|m| self.predictions.score(1 + m).means().0)
    }

    fn setpoint(&mut self, p: &PlannerSetpoint) {
        if p.behaviour() == Some(Behaviour::Oob) {
            self.oob_ticks += 1;
            if self.last_setpoint.and_then(|l| l.behaviour()) != Some(Behaviour::Oob) {
                self.climbs += 1;
            }
        }
        self.last_setpoint = Some(*p);
    }

    fn command(&mut self, c: &AfcsCommand) {
        let k = c.header.tick;
        if let Some(i) = c.intervention().filter(|i| *i != Intervention::None) {
            *self.interventions.entry(i.name()).or_default() += 1;
        }
        self.last_command_tick = Some(self.last_command_tick.map_or(k, |t| t.max(k)));
    }

    /// The run's digest: per topic (heartbeats and control excluded), the hash of its first
    /// samples per tick without wall-clock fields; combined in topic order.
    pub fn digest(&self) -> String {
        let mut all = Fnv::new();
        for (topic, d) in &self.digests {
            all.write(&[*topic as u8]);
            all.write(&d.0.to_le_bytes());
        }
        format!("{:016x}", all.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use oats_shared::flight_log::{MAGIC, VERSION};
    use rand::{Rng, SeedableRng};

    fn header(tick: u64) -> Header {
        Header {
            tick,
            sim_time_s: tick as f64 * 0.05,
            ..Default::default()
        }
    }

    /// A flight's samples per topic, each topic in tick order: the target on a circle, hidden
    /// from tick 200 to 300, the estimate drifting while hidden.
    fn flight(ticks: u64) -> Vec<Vec<Record>> {
        let at = |k: u64| {
            let a = k as f64 * 0.01;
            Vec2 {
                x: 20.0 * a.cos(),
                y: 20.0 * a.sin(),
            }
        };
        let hidden = |k: u64| (200..300).contains(&k);
        let (mut states, mut truths, mut observations, mut estimates) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for k in 0..ticks {
            let t = at(k);
            states.push(Record::VehicleState(VehicleState {
                header: header(k),
                true_position: Vec3 {
                    x: t.x + 3.0,
                    y: t.y - 4.0,
                    z: 12.0,
                },
                ..Default::default()
            }));
            truths.push(Record::TargetTruth(TargetTruth {
                header: header(k),
                position: t,
                ..Default::default()
            }));
            observations.push(Record::TargetObservation(TargetObservation {
                header: header(k),
                visible: u32::from(!hidden(k)),
                position: t,
                ..Default::default()
            }));
            let drift = if hidden(k) {
                (k - 200) as f64 * 0.07
            } else {
                0.0
            };
            let off = |h: u64, d: f64| Vec2 {
                x: at(k + h).x + d,
                y: at(k + h).y,
            };
            estimates.push(Record::TargetEstimate(TargetEstimate {
                header: header(k),
                mode: if hidden(k) {
                    EstimateMode::Predicting.code()
                } else {
                    EstimateMode::Observing.code()
                },
                position: off(0, drift),
                uncertainty_m: if hidden(k) { 0.5 + drift * 0.8 } else { 0.0 },
                delay_ticks: 5,
                predicting: 0b111,
                control_points: [off(10, 0.3), off(20, 0.9), off(30, 1.7)],
                model_points: std::array::from_fn(|m| {
                    [
                        off(10, 0.1 * m as f64),
                        off(20, 0.5),
                        off(30, 1.0 + m as f64),
                    ]
                }),
                ..Default::default()
            }));
        }
        vec![states, truths, observations, estimates]
    }

    /// Every figure the summary takes from the recorder, to the last bit.
    fn figures(rec: &Recorder) -> String {
        let q = |q: &Quantiles| {
            [
                q.count() as f64,
                q.mean(),
                q.quantile(0.5),
                q.quantile(0.95),
                q.max(),
            ]
        };
        format!(
            "{:?}",
            (
                (
                    rec.visible_ticks,
                    rec.observed_ticks,
                    rec.occlusions,
                    rec.longest_occlusion
                ),
                (q(&rec.error_visible), q(&rec.error_hidden)),
                (q(&rec.tracking.hidden_errors), q(&rec.tracking.distances)),
                (rec.tracking.covered, rec.tracking.outside_reachable),
                (
                    rec.prediction_errors(),
                    rec.model_errors(),
                    rec.common_ticks
                ),
                (rec.min_clearance, rec.altitude_sum, rec.digest()),
            )
        )
    }

    /// A recorder writing into a temporary file, unlinked at once (nothing left behind).
    fn recorder(name: &str) -> Recorder {
        let path = log_path(name);
        let file = std::fs::File::create(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        recorder_into(file)
    }

    fn log_path(name: &str) -> std::path::PathBuf {
        std::env::temp_dir().join(format!(
            "oats-record-test-{}-{name}.log",
            std::process::id()
        ))
    }

    fn recorder_into(file: std::fs::File) -> Recorder {
        let h = LogHeader {
            magic: MAGIC.into(),
            version: VERSION,
            mission: "t".into(),
            seed: 1,
            dt_s: 0.05,
        };
        let tracking = Tracking::new(0.2, 0.5, PAIRING_WINDOW);
        Recorder::create(file, &h, World::default(), tracking).unwrap()
    }

    /// Records `ticks` AFCS commands into a log at `name`, ends it with `end`, and reads it
    /// back (the file is removed).
    fn written_and_read(
        name: &str,
        ticks: u64,
        end: fn(&mut Recorder) -> Result<(), LogError>,
    ) -> oats_shared::flight_log::LogContents {
        let path = log_path(name);
        let mut rec = recorder_into(std::fs::File::create(&path).unwrap());
        for tick in 0..ticks {
            rec.record(&Record::AfcsCommand(AfcsCommand {
                header: header(tick),
                ..Default::default()
            }))
            .unwrap();
        }
        end(&mut rec).unwrap();
        assert!(rec.log_stopped.is_none(), "{:?}", rec.log_stopped);
        drop(rec);
        let read = oats_shared::flight_log::read(std::fs::File::open(&path).unwrap());
        std::fs::remove_file(&path).unwrap();
        read.unwrap()
    }

    #[test]
    fn a_closed_log_reads_back_whole_and_closed() {
        let log = written_and_read("closed", 300, Recorder::close);
        assert_eq!(log.records.len(), 300);
        assert!(!log.truncated && !log.unclosed, "{log:?}");
        assert!(log.damage.is_empty());
    }

    #[test]
    fn a_log_flushed_but_never_closed_reads_as_unclosed_with_every_record() {
        // A recorder that died after its last flush: every record is there, and the reader
        // can tell the log was not closed.
        let log = written_and_read("unclosed", 300, Recorder::flush);
        assert_eq!(log.records.len(), 300);
        assert!(log.unclosed && log.truncated, "{log:?}");
    }

    #[test]
    fn a_full_disk_stops_the_log_once_and_the_figures_go_on() {
        // /dev/full fails every write with ENOSPC: the buffered header and records fail at the
        // first flush (or when the buffer fills), and logging stops there, said once.
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .expect("/dev/full (Linux)");
        let mut rec = recorder_into(full);
        for tick in 0..5_000 {
            rec.record(&Record::AfcsCommand(AfcsCommand {
                header: header(tick),
                intervention: if tick % 100 == 0 {
                    Intervention::Slow.code()
                } else {
                    Intervention::None.code()
                },
                ..Default::default()
            }))
            .expect("a failed write is not the flight's error");
        }
        let (at, why) = rec.log_stopped.clone().expect("logging stopped");
        assert_eq!(
            at, 0,
            "nothing was ever flushed: the log is good up to no tick"
        );
        assert!(why.contains("No space left"), "{why}");
        // Closing a stopped log writes nothing more and is no error.
        rec.close().unwrap();
        assert_eq!(rec.log_stopped.as_ref().map(|s| s.0), Some(0));
        // The figures did not stop with the log.
        assert_eq!(rec.last_command_tick, Some(4_999));
        assert_eq!(rec.interventions.get("slow"), Some(&50));
    }

    fn record_in_order(order: &[Record], n: usize) -> String {
        let mut rec = recorder(&n.to_string());
        for r in order {
            rec.record(r).unwrap();
        }
        figures(&rec)
    }

    #[test]
    fn a_written_record_waits_at_most_a_second_or_two_thousand_records_for_its_flush() {
        let mut rec = recorder("flush-due");
        let now = Instant::now();
        assert!(
            !rec.flush_due(now + 10 * FLUSH_AFTER),
            "nothing written, nothing due"
        );
        rec.record(&Record::AfcsCommand(AfcsCommand {
            header: header(0),
            ..Default::default()
        }))
        .unwrap();
        assert!(!rec.flush_due(now), "one record, just written");
        assert!(rec.flush_due(now + FLUSH_AFTER), "one record, a second old");
        rec.flush().unwrap();
        assert!(!rec.flush_due(Instant::now()));
        rec.unflushed = FLUSH_EVERY + 1;
        assert!(rec.flush_due(Instant::now()), "many records, however young");
    }

    #[test]
    fn interventions_are_counted_once_per_tick_however_often_a_command_repeats() {
        // A restarted AFCS bridge repeats its newest command; both are logged, one counts.
        let mut rec = recorder("interventions");
        let command = |tick: u64, i: Intervention| {
            Record::AfcsCommand(AfcsCommand {
                header: header(tick),
                intervention: i.code(),
                ..Default::default()
            })
        };
        let sent = [
            (0, Intervention::None),
            (1, Intervention::Slow),
            (1, Intervention::Slow),
            (2, Intervention::Climb),
            (3, Intervention::Climb),
            (3, Intervention::Climb),
            (3, Intervention::Climb),
            (4, Intervention::Escape),
            // An older tick read late: a repeat too.
            (2, Intervention::Climb),
        ];
        for (tick, i) in sent {
            rec.record(&command(tick, i)).unwrap();
        }
        let want: BTreeMap<&str, u64> = [("slow", 1), ("climb", 2), ("escape", 1)].into();
        assert_eq!(rec.interventions, want);
        assert_eq!(rec.records(), sent.len() as u64, "every sample is logged");
        assert_eq!(rec.last_command_tick, Some(4));
    }

    #[test]
    fn the_figures_do_not_depend_on_the_order_the_topics_are_read_in() {
        // Real time reads the topics in whatever order the scheduler gives: each topic's
        // samples in tick order, one topic ahead of another by up to hundreds of ticks.
        let topics = flight(600);
        let in_tick_order: Vec<Record> = (0..600)
            .flat_map(|k| topics.iter().map(move |t| t[k]))
            .collect();
        let want = record_in_order(&in_tick_order, 0);
        assert!(
            want.starts_with("((500, 600, 1, 100)"),
            "the hidden ticks counted: {want}"
        );
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for trial in 1..=30 {
            let mut next = vec![0usize; topics.len()];
            let mut order = Vec::new();
            // Bursts: a topic drained for a while, as a busy reader does.
            while order.len() < 600 * topics.len() {
                let t = rng.random_range(0..topics.len());
                let burst = rng.random_range(1..=if trial % 3 == 0 { 400 } else { 8 });
                for _ in 0..burst {
                    if let Some(r) = topics[t].get(next[t]) {
                        order.push(*r);
                        next[t] += 1;
                    }
                }
            }
            assert_eq!(record_in_order(&order, trial), want, "trial {trial}");
        }
    }
}
