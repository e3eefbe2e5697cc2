//! `oats export RUN_DIR [--out FILE.mcap]`: a run's flight log as MCAP, the log format the
//! robotics tools read (Foxglove, the `mcap` CLI and libraries): one channel per topic of the
//! table, JSON messages described by a JSON Schema derived from the wire type (field names,
//! and units from the fields' documentation), log time = simulated time. A rendered mission's
//! kept frames (`frames/`) go on one more channel, `oats/camera_frame`, as Foxglove's own
//! `foxglove.CompressedImage` (JPEG), so Foxglove shows the camera beside the plots.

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
    let (written, images) = export(&a.run_dir.join("flight.log"), &out)?;
    crate::say!(
        "{}: {} messages on {} channels{}",
        out.display(),
        written.values().sum::<u64>() + images,
        written.len() + usize::from(images > 0),
        if images > 0 {
            format!(" ({images} camera frames as {IMAGE_SCHEMA})")
        } else {
            String::new()
        }
    );
    Ok(())
}

/// Streams the flight log at `path` into the MCAP file `out`, with the frames kept beside it;
/// warns of damage skipped. Returns the messages written per table topic (and the frames).
pub fn export(path: &Path, out: &Path) -> Result<(BTreeMap<LogTopic, u64>, u64), Failure> {
    let mut log = crate::command::replay::open(path)?;
    let mission = log.header().mission.clone();
    let dt = log.header().dt_s;
    let frames = path
        .parent()
        .map(crate::kept_frames::kept_frames)
        .unwrap_or_default();
    let records = std::iter::from_fn(|| crate::command::replay::next(path, &mut log).transpose());
    let written = write_mcap(&mission, records, (&frames, dt), out)?;
    crate::command::replay::warn_damage(path, &log);
    Ok(written)
}

/// Kept frames by tick, and the seconds of a tick (their log time).
type Frames<'a> = (&'a [(u64, PathBuf)], f64);

/// Writes a log's records to `out` as MCAP, one at a time (a topic's channel is added at its
/// first record), the kept frames among them at their ticks; returns the messages written per topic, and the
/// frames.
pub fn write_mcap(
    mission: &str,
    records: impl Iterator<Item = Result<Record, Failure>>,
    frames: Frames,
    out: &Path,
) -> Result<(BTreeMap<LogTopic, u64>, u64), Failure> {
    let fail = |e: mcap::McapError| Failure::runtime(format!("{}: {e}", out.display()));
    let (whole, file) = crate::sys::output_file::Whole::create(out)
        .map_err(|e| Failure::runtime(format!("{}: cannot create: {e}", out.display())))?;
    let mut w = mcap::Writer::new(BufWriter::new(file)).map_err(fail)?;
    let mut channels: BTreeMap<LogTopic, u16> = BTreeMap::new();
    let mut written: BTreeMap<LogTopic, u64> = BTreeMap::new();
    let image_failure = |e: ImageError| match e {
        ImageError::Mcap(e) => fail(e),
        ImageError::Frame(f) => f,
    };
    let mut images = Images::open(&mut w, mission, frames).map_err(image_failure)?;
    for r in records {
        let r = r?;
        images
            .write_until(&mut w, r.header().tick)
            .map_err(image_failure)?;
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
    images
        .write_until(&mut w, u64::MAX)
        .map_err(image_failure)?;
    let images = images.written as u64;
    w.finish().map_err(fail)?;
    // Flushed (and its error seen) before the rename.
    w.into_inner()
        .into_inner()
        .map_err(|e| Failure::runtime(format!("{}: {}", out.display(), e.error())))?;
    whole
        .commit()
        .map_err(|e| Failure::runtime(format!("{}: {e}", out.display())))?;
    Ok((written, images))
}

/// The channel of the kept frames, and its schema's name: exactly Foxglove's.
pub const IMAGE_SCHEMA: &str = "foxglove.CompressedImage";

/// Foxglove's `foxglove.CompressedImage` as a JSON Schema (its published fields: a timestamp
/// of seconds and nanoseconds, a frame id, the image bytes as base64, their format).
fn image_schema() -> serde_json::Value {
    serde_json::json!({
        "title": IMAGE_SCHEMA,
        "description": "A compressed image",
        "type": "object",
        "properties": {
            "timestamp": {
                "type": "object",
                "title": "time",
                "properties": {
                    "sec": {"type": "integer", "minimum": 0},
                    "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}
                }
            },
            "frame_id": {"type": "string"},
            "data": {"type": "string", "contentEncoding": "base64"},
            "format": {"type": "string"}
        }
    })
}

enum ImageError {
    Mcap(mcap::McapError),
    Frame(Failure),
}

/// The kept frames as `foxglove.CompressedImage` messages (JPEG) on `oats/camera_frame`, at
/// their ticks' simulated time, written among the records in time order (a reader that
/// streams the file sees the frame with its tick's samples).
struct Images<'a> {
    frames: &'a [(u64, PathBuf)],
    dt: f64,
    /// The channel (none: no frame kept).
    channel: Option<u16>,
    written: usize,
}

impl<'a> Images<'a> {
    fn open<W: std::io::Write + std::io::Seek>(
        w: &mut mcap::Writer<W>,
        mission: &str,
        (frames, dt): Frames<'a>,
    ) -> Result<Self, ImageError> {
        let channel = if frames.is_empty() {
            None
        } else {
            let schema = serde_json::to_vec(&image_schema()).expect("a schema serialises");
            let metadata = BTreeMap::from([("mission".to_string(), mission.to_string())]);
            let id = w
                .add_schema(IMAGE_SCHEMA, "jsonschema", &schema)
                .and_then(|id| {
                    w.add_channel(
                        id,
                        <oats_shared::topic::CameraFrameTopic as oats_shared::topic::LargeTopic>::NAME,
                        "json",
                        &metadata,
                    )
                })
                .map_err(ImageError::Mcap)?;
            Some(id)
        };
        Ok(Images {
            frames,
            dt,
            channel,
            written: 0,
        })
    }

    /// Writes the frames of ticks up to `tick` (all: `u64::MAX`) not yet written.
    fn write_until<W: std::io::Write + std::io::Seek>(
        &mut self,
        w: &mut mcap::Writer<W>,
        tick: u64,
    ) -> Result<(), ImageError> {
        use base64::Engine as _;
        let Some(channel) = self.channel else {
            return Ok(());
        };
        while let Some((k, path)) = self.frames.get(self.written).filter(|(k, _)| *k <= tick) {
            let image = crate::kept_frames::read_kept(path)
                .map_err(|e| ImageError::Frame(Failure::runtime(e)))?;
            let t = sim_time_ns(*k as f64 * self.dt);
            let message = serde_json::json!({
                "timestamp": {"sec": t / 1_000_000_000, "nsec": t % 1_000_000_000},
                "frame_id": "camera",
                "data": base64::engine::general_purpose::STANDARD.encode(&image),
                "format": crate::kept_frames::FRAME_FORMAT,
            });
            let header = mcap::records::MessageHeader {
                channel_id: channel,
                sequence: self.written as u32,
                log_time: t,
                publish_time: t,
            };
            let json = serde_json::to_vec(&message).expect("JSON serialises");
            w.write_to_known_channel(&header, &json)
                .map_err(ImageError::Mcap)?;
            self.written += 1;
        }
        Ok(())
    }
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
        let (written, _) = write_mcap("t", records.into_iter().map(Ok), (&[], 0.05), &out).unwrap();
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
