//! `oats export RUN_DIR [--out FILE.mcap]`: a run's flight log as MCAP, the log format the
//! robotics tools read (Foxglove, the `mcap` CLI and libraries): one channel per topic of the
//! table, JSON messages described by a JSON Schema derived from the wire type (field names,
//! and units from the fields' documentation), log time = simulated time.

use crate::sys::exit::Failure;
use clap::Args;
use oats_shared::flight_log::{LogTopic, Record};
use oats_shared::topic::{visit_all, Topic, TopicVisitor};
use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct ExportArgs {
    /// The run folder (its flight.log is read)
    run_dir: PathBuf,
    /// The MCAP file to write (default: RUN_DIR/flight.mcap)
    #[arg(long)]
    out: Option<PathBuf>,
}

/// The MCAP file of a run folder unless told otherwise.
pub const MCAP_FILE: &str = "flight.mcap";

pub fn run(a: ExportArgs) -> Result<(), Failure> {
    let out = a.out.unwrap_or_else(|| a.run_dir.join(MCAP_FILE));
    let written = export(&a.run_dir.join("flight.log"), &out)?;
    crate::say!(
        "{}: {} messages on {} channels",
        out.display(),
        written.values().sum::<u64>(),
        written.len()
    );
    Ok(())
}

/// Streams the flight log at `path` into the MCAP file `out`; warns of damage skipped.
pub fn export(path: &Path, out: &Path) -> Result<BTreeMap<LogTopic, u64>, Failure> {
    let mut log = crate::command::replay::open(path)?;
    let mission = log.header().mission.clone();
    let records = std::iter::from_fn(|| crate::command::replay::next(path, &mut log).transpose());
    let written = write_mcap(&mission, records, out)?;
    crate::command::replay::warn_damage(path, &log);
    Ok(written)
}

/// Writes a log's records to `out` as MCAP, one at a time (a topic's channel is added at its
/// first record); returns the messages written per topic.
pub fn write_mcap(
    mission: &str,
    records: impl Iterator<Item = Result<Record, Failure>>,
    out: &Path,
) -> Result<BTreeMap<LogTopic, u64>, Failure> {
    let fail = |e: mcap::McapError| Failure::runtime(format!("{}: {e}", out.display()));
    let (whole, file) = crate::sys::output_file::Whole::create(out)
        .map_err(|e| Failure::runtime(format!("{}: cannot create: {e}", out.display())))?;
    let mut w = mcap::Writer::new(BufWriter::new(file)).map_err(fail)?;
    let mut channels: BTreeMap<LogTopic, u16> = BTreeMap::new();
    let mut written: BTreeMap<LogTopic, u64> = BTreeMap::new();
    for r in records {
        let r = r?;
        let topic = r.topic();
        let channel_id = match channels.get(&topic) {
            Some(id) => *id,
            None => {
                let id = add_channel(&mut w, topic, mission)
                    .ok_or_else(|| {
                        Failure::runtime(format!("{}: not in the topic table", topic.name()))
                    })?
                    .map_err(fail)?;
                *channels.entry(topic).or_insert(id)
            }
        };
        let count = written.entry(topic).or_default();
        let h = r.header();
        let json = serde_json::to_vec(&r).map_err(Failure::runtime)?;
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: *count as u32,
            log_time: sim_time_ns(h.sim_time_s),
            publish_time: h.publish_ns,
        };
        w.write_to_known_channel(&header, &json).map_err(fail)?;
        *count += 1;
    }
    w.finish().map_err(fail)?;
    // Flushed (and its error seen) before the rename.
    w.into_inner()
        .into_inner()
        .map_err(|e| Failure::runtime(format!("{}: {}", out.display(), e.error())))?;
    whole
        .commit()
        .map_err(|e| Failure::runtime(format!("{}: {e}", out.display())))?;
    Ok(written)
}

/// Simulated seconds as MCAP's nanosecond timestamps (negative or non-finite: 0).
fn sim_time_ns(s: f64) -> u64 {
    if s.is_finite() && s > 0.0 {
        (s * 1e9).round() as u64
    } else {
        0
    }
}

/// Adds `topic`'s schema (a JSON Schema of its wire type) and channel; returns the channel
/// (`None`: the topic is not in the table).
fn add_channel<W: std::io::Write + std::io::Seek>(
    w: &mut mcap::Writer<W>,
    topic: LogTopic,
    mission: &str,
) -> Option<Result<u16, mcap::McapError>> {
    struct Add<'a, W: std::io::Write + std::io::Seek> {
        w: &'a mut mcap::Writer<W>,
        topic: LogTopic,
        mission: &'a str,
        added: Option<Result<u16, mcap::McapError>>,
    }
    impl<W: std::io::Write + std::io::Seek> TopicVisitor for Add<'_, W> {
        fn visit<T: Topic>(&mut self) {
            if T::KIND != self.topic {
                return;
            }
            let schema = schemars::schema_for!(T::Payload);
            let data = serde_json::to_vec(&schema).expect("a schema serialises");
            let name = format!(
                "oats.{}",
                std::any::type_name::<T::Payload>()
                    .rsplit("::")
                    .next()
                    .unwrap_or("")
            );
            let metadata = BTreeMap::from([
                ("mission".to_string(), self.mission.to_string()),
                ("publisher".to_string(), T::KIND.publisher().to_string()),
            ]);
            self.added = Some(
                self.w
                    .add_schema(&name, "jsonschema", &data)
                    .and_then(|schema_id| {
                        self.w.add_channel(schema_id, T::NAME, "json", &metadata)
                    }),
            );
        }
    }
    let mut add = Add {
        w,
        topic,
        mission,
        added: None,
    };
    visit_all(&mut add);
    add.added
}

impl crate::Run for ExportArgs {
    fn run(self) -> Result<(), Failure> {
        run(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use oats_shared::wire::{Header, VehicleState};

    #[test]
    fn a_log_becomes_one_channel_per_topic_with_every_message() {
        let mut records = Vec::new();
        for k in 0..5 {
            let header = Header {
                tick: k,
                sim_time_s: k as f64 * 0.05,
                ..Default::default()
            };
            records.push(Record::VehicleState(VehicleState {
                header,
                ..Default::default()
            }));
        }
        records.push(Record::AfcsCommand(Default::default()));
        let out = std::env::temp_dir().join(format!("oats-export-{}.mcap", std::process::id()));
        let written = write_mcap("t", records.into_iter().map(Ok), &out).unwrap();
        assert_eq!(written[&LogTopic::VehicleState], 5);
        assert_eq!(written[&LogTopic::AfcsCommand], 1);
        let bytes = std::fs::read(&out).unwrap();
        assert!(bytes.starts_with(mcap::MAGIC));
        std::fs::remove_file(&out).unwrap();
    }

    #[test]
    fn the_schema_carries_field_names_and_units() {
        let schema = serde_json::to_string(&schemars::schema_for!(VehicleState)).unwrap();
        assert!(schema.contains("gps_position"), "{schema}");
        assert!(schema.contains("m/s"), "{schema}");
    }
}
