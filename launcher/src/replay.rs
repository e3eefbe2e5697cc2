//! `oats replay`: publish a flight log's samples onto a new mesh at the logged pace (or
//! faster), so the inspector or any subscriber can watch a past flight; `--check` reads a log
//! end to end and reports its integrity.

use crate::exit::Failure;
use clap::Args;
use oats_shared::clock::monotonic_ns;
use oats_shared::flight_log::{read, LogContents, LogTopic};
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

/// Reads a flight log; a damaged one yields its good records before the damage, with a
/// warning on stderr naming where it is damaged.
pub fn load(path: &Path) -> Result<LogContents, Failure> {
    let log = load_quietly(path)?;
    if let Some(d) = &log.damaged {
        eprintln!(
            "oats: warning: {}: {d}; using the {} good records before it",
            path.display(),
            d.record
        );
    }
    Ok(log)
}

fn load_quietly(path: &Path) -> Result<LogContents, Failure> {
    let file = std::fs::File::open(path)
        .map_err(|e| Failure::usage(format!("{}: cannot read: {e}", path.display())))?;
    read(std::io::BufReader::new(file))
        .map_err(|e| Failure::usage(format!("{}: {e}", path.display())))
}

fn check(path: &Path, log: &LogContents) {
    let mut counts: BTreeMap<&str, u64> = BTreeMap::new();
    for r in &log.records {
        *counts.entry(r.topic().name()).or_default() += 1;
    }
    let ticks = log
        .records
        .iter()
        .filter(|r| r.topic() == LogTopic::VehicleState)
        .map(|r| r.header().tick)
        .max();
    println!(
        "{}",
        serde_json::json!({
            "file": path.display().to_string(),
            "mission": log.header.mission, "seed": log.header.seed, "dt_s": log.header.dt_s, "version": log.header.version,
            "records": log.records.len(), "topics": counts, "last_tick": ticks, "truncated": log.truncated,
            "damaged_at_byte": log.damaged.as_ref().map(|d| d.at),
            "damage": log.damaged.as_ref().map(|d| d.why.clone()),
        })
    );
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

pub fn run(a: ReplayArgs) -> Result<(), Failure> {
    if a.check {
        let log = load_quietly(&a.log)?;
        check(&a.log, &log);
        // A log that is not whole fails its check, saying how much of it is good.
        return match (&log.damaged, log.truncated) {
            (Some(d), _) => Err(Failure::with_code(
                crate::exit::NOT_REACHED,
                format!("{}: {d}", a.log.display()),
            )),
            (None, true) => Err(Failure::with_code(
                crate::exit::NOT_REACHED,
                format!(
                    "{}: {} good records, then a torn end (the writer stopped mid-record)",
                    a.log.display(),
                    log.records.len()
                ),
            )),
            (None, false) => Ok(()),
        };
    }
    let log = load(&a.log)?;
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
    let id = match &a.mesh {
        Some(m) => MeshId::new(m).map_err(Failure::usage)?,
        None => MeshId::unique("replay"),
    };
    eprintln!(
        "oats: replaying {} ({} records{}) on mesh {id}",
        a.log.display(),
        log.records.len(),
        if log.truncated { ", truncated" } else { "" }
    );
    let result = replay(&id, &log, speed, a.wait_for_readers);
    if a.mesh.is_none() {
        id.remove_files();
    }
    result
}

fn replay(id: &MeshId, log: &LogContents, speed: f64, readers: usize) -> Result<(), Failure> {
    let mesh = Mesh::open(id, "replay")?;
    let p = Publishers::open(&mesh)?;
    let mut service = ServiceLoop::new(&mesh, ServiceId::Probe)?;
    let mut next = 0usize;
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
        while let Some(r) = log.records.get(next) {
            // Pace by the simulated time of the states: a state is due at sim_time / speed.
            if let Record::VehicleState(s) = r {
                if speed.is_finite() && s.header.sim_time_s / speed > elapsed_s {
                    return Ok(Flow::Continue);
                }
            }
            p.publish(r)?;
            published += 1;
            next += 1;
        }
        Ok::<_, Failure>(Flow::Stop)
    })?;
    println!(
        "{}",
        serde_json::json!({ "mesh": id.to_string(), "published": published })
    );
    Ok(())
}
