//! `oats replay`: publish a flight log's samples onto a new mesh at the logged pace (or
//! faster), so the inspector or any subscriber can watch a past flight; `--check` reads a log
//! end to end and reports its integrity.

use crate::sys::exit::Failure;
use clap::Args;
use oats_shared::clock::monotonic_ns;
use oats_shared::flight_log::{LogTopic, Reader, Record};
use oats_shared::service_loop::{Flow, ServiceLoop};
use oats_shared::topic::*;
use oats_shared::wire::*;
use oats_shared::{Mesh, MeshId, MeshPublisher};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

#[derive(Args)]
pub struct ReplayArgs {
    /// The flight log (a run folder's flight.log)
    log: PathBuf,
    /// `max`, or N times the logged pace
    #[arg(long, default_value = "1")]
    speed: String,
    /// Only read the log and report its integrity
    #[arg(long)]
    check: bool,
    /// Mesh id to publish on (default: a new one, printed)
    #[arg(long)]
    mesh: Option<String>,
    /// Wait until this many readers subscribe to vehicle_state before replaying
    #[arg(long, default_value_t = 0)]
    wait_for_readers: usize,
}

/// A flight log opened for reading, its header checked; records are read one at a time.
pub type LogReader = Reader<std::fs::File>;

/// Opens a flight log and checks its header (a file that is not one is refused after its
/// first bytes, however large it is).
pub fn open(path: &Path) -> Result<LogReader, Failure> {
    let file = std::fs::File::open(path)
        .map_err(|e| Failure::usage(format!("{}: cannot read: {e}", path.display())))?;
    Reader::open(file).map_err(|e| Failure::usage(format!("{}: {e}", path.display())))
}

/// The log's next record; a read error names the file.
pub fn next(path: &Path, log: &mut LogReader) -> Result<Option<Record>, Failure> {
    log.next_record()
        .map_err(|e| Failure::runtime(format!("{}: {e}", path.display())))
}

/// After reading a log through: a warning on stderr for each damaged stretch it skipped.
pub fn warn_damage(path: &Path, log: &LogReader) {
    for d in &log.damage {
        eprintln!(
            "oats: warning: {}: {d}; the records around it are used",
            path.display()
        );
    }
}

/// Reads a log through, counting its records per topic; its verdict on stdout as JSON.
fn check(path: &Path) -> Result<LogReader, Failure> {
    let mut log = open(path)?;
    let mut counts: BTreeMap<&str, u64> = BTreeMap::new();
    let mut last_tick = None;
    while let Some(r) = next(path, &mut log)? {
        *counts.entry(r.topic().name()).or_default() += 1;
        if r.topic() == LogTopic::VehicleState {
            last_tick = last_tick.max(Some(r.header().tick));
        }
    }
    let h = log.header();
    let first = log.damage.first();
    println!(
        "{}",
        serde_json::json!({
            "file": path.display().to_string(),
            "mission": h.mission, "seed": h.seed, "dt_s": h.dt_s, "version": h.version,
            "records": log.records(), "topics": counts, "last_tick": last_tick, "truncated": log.truncated, "unclosed": log.unclosed,
            "ending": log.ending().name(),
            "damaged_at_byte": first.map(|d| d.at),
            "damage": first.map(|d| d.why.clone()),
            "damaged_stretches": log.damaged(),
            "damaged": log.damage.iter().map(|d| serde_json::json!({
                "at_byte": d.at, "why": d.why, "good_records_before": d.record,
                "read_on_from_byte": d.resumed_at,
            })).collect::<Vec<_>>(),
        })
    );
    Ok(log)
}

/// A publisher per topic of the table, for the records of a log.
struct Publishers {
    by_topic: BTreeMap<LogTopic, Box<dyn Republish>>,
}

/// One topic's publisher, type-erased.
trait Republish {
    fn publish(&self, r: &Record) -> Result<(), Failure>;
}

struct Publisher<T: Topic>(MeshPublisher<T::Payload>);

impl<T: Topic> Republish for Publisher<T> {
    fn publish(&self, r: &Record) -> Result<(), Failure> {
        let sample =
            oats_shared::flight_log::from_bytes::<T::Payload>(r.bytes()).ok_or_else(|| {
                Failure::runtime(format!("a {} record of the wrong kind", r.topic().name()))
            })?;
        self.0.publish(sample)?;
        Ok(())
    }
}

impl Publishers {
    /// Publishers of every topic but the launcher's control (a replay has no launcher).
    fn open(mesh: &Mesh) -> Result<Self, Failure> {
        struct Open<'a>(&'a Mesh);
        impl PerTopic for Open<'_> {
            type Item = Box<dyn Republish>;
            type Error = oats_shared::MeshError;
            fn make<T: Topic>(&mut self) -> Result<Option<Box<dyn Republish>>, Self::Error> {
                if T::KIND == LogTopic::MissionControl {
                    return Ok(None);
                }
                Ok(Some(Box::new(Publisher::<T>(self.0.publisher::<T>()?))))
            }
        }
        Ok(Publishers {
            by_topic: per_topic(&mut Open(mesh))?.into_iter().collect(),
        })
    }

    fn publish(&self, r: &Record) -> Result<(), Failure> {
        match self.by_topic.get(&r.topic()) {
            Some(p) => p.publish(r),
            None => Ok(()),
        }
    }
}

/// "; the log ends …" when it was cut off, for a line that first names its damage.
fn ending_if_cut(log: &LogReader) -> String {
    if log.truncated {
        format!("; {}", log.ending())
    } else {
        String::new()
    }
}

pub fn run(a: ReplayArgs) -> Result<(), Failure> {
    if a.check {
        let log = check(&a.log)?;
        // A log that is not whole fails its check, saying how much of it is good.
        let say = |what: String| {
            Err(Failure::with_code(
                crate::sys::exit::NOT_REACHED,
                format!("{}: {what}", a.log.display()),
            ))
        };
        return match (log.damage.as_slice(), log.truncated) {
            ([], false) => Ok(()),
            ([], true) => say(format!("{} good records; {}", log.records(), log.ending())),
            ([d], _) => say(format!("{d}{}", ending_if_cut(&log))),
            (ds, _) => say(format!(
                "{}; {} damaged stretches in all, {} good records{}",
                ds[0],
                log.damaged(),
                log.records(),
                ending_if_cut(&log)
            )),
        };
    }
    let speed = match a.speed.as_str() {
        "max" => f64::INFINITY,
        s => match s.parse::<f64>() {
            Ok(v) if v.is_finite() && v > 0.0 => v,
            _ => {
                return Err(Failure::usage(format!(
                    "--speed {s:?}: expected max or a number > 0"
                )))
            }
        },
    };
    let mut log = open(&a.log)?;
    let id = match &a.mesh {
        Some(m) => MeshId::new(m).map_err(Failure::usage)?,
        None => MeshId::unique("replay"),
    };
    eprintln!("oats: replaying {} on mesh {id}", a.log.display());
    let result = replay(&id, &a.log, &mut log, speed, a.wait_for_readers);
    if a.mesh.is_none() {
        id.remove_files();
    }
    warn_damage(&a.log, &log);
    if log.truncated {
        eprintln!("oats: {}: {}", a.log.display(), log.ending());
    }
    result
}

fn replay(
    id: &MeshId,
    path: &Path,
    log: &mut LogReader,
    speed: f64,
    readers: usize,
) -> Result<(), Failure> {
    let mesh = Mesh::open(id, "replay")?;
    let p = Publishers::open(&mesh)?;
    let mut service = ServiceLoop::new(&mesh, ServiceId::Probe)?;
    // The next record, read but not yet due.
    let mut due = next(path, log)?;
    let mut started: Option<u64> = None;
    let mut published = 0u64;
    service.run(&[], Some(Duration::from_millis(1)), |_, _| {
        if started.is_none() {
            if mesh.readers::<VehicleStateTopic>()?.len() < readers {
                return Ok(Flow::Continue);
            }
            started = Some(monotonic_ns());
        }
        let elapsed_s = (monotonic_ns() - started.unwrap_or(0)) as f64 * 1e-9;
        while let Some(r) = &due {
            // Pace by the simulated time of the states: a state is due at sim_time / speed.
            if let Record::VehicleState(s) = r {
                if speed.is_finite() && s.header.sim_time_s / speed > elapsed_s {
                    return Ok(Flow::Continue);
                }
            }
            p.publish(r)?;
            published += 1;
            due = next(path, log)?;
        }
        Ok::<_, Failure>(Flow::Stop)
    })?;
    println!(
        "{}",
        serde_json::json!({ "mesh": id.to_string(), "published": published, "records": log.records() })
    );
    Ok(())
}

impl crate::Run for ReplayArgs {
    fn run(self) -> Result<(), Failure> {
        run(self)
    }
}
