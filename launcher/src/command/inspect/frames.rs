//! The camera's frames as the inspector sees them, on a mission flown with the rendered camera:
//! their rate, their latency from the tick's origin (the truth published, then the frame
//! rendered), and the hop from a frame to the detector's observation of the same tick (the
//! frame handed over, looked at, the fix published). Only a frame's header is read, where the
//! frame lies: watching copies no pixel, and a reader that falls behind loses the oldest
//! frame (the topic's safe overflow), never slows the camera.

use crate::stats::quantile;
use crate::sys::exit::Failure;
use oats_shared::chain::hop_us;
use oats_shared::frame::FrameReader;
use oats_shared::topic::CameraFrameTopic;
use oats_shared::wire::Header;
use oats_shared::Mesh;
use std::collections::BTreeMap;
use std::path::Path;

/// Ticks of publish times kept to pair frames with observations.
const PAIRING_MEMORY: usize = 64;

/// Whether the mission flown in `run_dir` renders frames (its `config/mission.json`); a run
/// folder without it (an older launcher's) is taken as not.
pub fn rendered(run_dir: &Path) -> bool {
    std::fs::read_to_string(run_dir.join("config/mission.json"))
        .ok()
        .and_then(|text| serde_json::from_str::<serde_json::Value>(&text).ok())
        .is_some_and(|m| m["mission"]["camera"]["model"] == "rendered")
}

/// A reader of the frames, kept across windows.
pub struct FrameWatch {
    reader: FrameReader<CameraFrameTopic>,
}

/// What one window saw of the frames.
#[derive(Default)]
pub struct FramesSeen {
    /// The reader's counts when the window opened.
    base: u64,
    received: u64,
    dropped: u64,
    latency_us: Vec<f64>,
    to_observation_us: Vec<f64>,
    latest: Option<serde_json::Value>,
    /// Publish times by tick not yet paired: the frames', the observations'.
    frame_ns: BTreeMap<u64, u64>,
    observation_ns: BTreeMap<u64, u64>,
}

impl FrameWatch {
    /// A reader of the frames of the mission flown in `run_dir`, if it renders them.
    pub fn open(mesh: &Mesh, run_dir: &Path) -> Result<Option<FrameWatch>, Failure> {
        if !rendered(run_dir) {
            return Ok(None);
        }
        Ok(Some(FrameWatch {
            reader: FrameReader::open(mesh)?,
        }))
    }

    /// A new window's figures, counted from now.
    pub fn window(&self) -> FramesSeen {
        let st = self.reader.stats();
        FramesSeen {
            base: st.received + st.dropped,
            ..FramesSeen::default()
        }
    }

    /// Takes the frames waiting into `seen`: whether there were any.
    pub fn poll(&self, seen: &mut FramesSeen) -> Result<bool, Failure> {
        let mut any = false;
        while let Some((h, exposure_ns)) = self.reader.read_next(|f| (f.header, f.exposure_ns))? {
            any = true;
            seen.frame(&h, exposure_ns);
        }
        let st = self.reader.stats();
        (seen.received, seen.dropped) = (st.received, st.dropped);
        Ok(any)
    }
}

impl FramesSeen {
    fn frame(&mut self, h: &Header, exposure_ns: u64) {
        self.latency_us.extend(hop_us(h.origin_ns, h.publish_ns));
        self.latest = Some(serde_json::json!({
            "tick": h.tick, "sim_time_s": h.sim_time_s, "exposure_ns": exposure_ns,
        }));
        keep(&mut self.frame_ns, h.tick, h.publish_ns);
        self.pair();
    }

    /// The detector's observation of a tick was seen.
    pub fn observation(&mut self, h: &Header) {
        keep(&mut self.observation_ns, h.tick, h.publish_ns);
        self.pair();
    }

    /// The hops of the ticks both a frame and an observation were seen of (a tick between
    /// frames has no frame, and its observation is dropped once older than every frame kept).
    fn pair(&mut self) {
        let both: Vec<u64> = self
            .frame_ns
            .keys()
            .filter(|k| self.observation_ns.contains_key(k))
            .copied()
            .collect();
        for k in both {
            let (frame, obs) = (self.frame_ns[&k], self.observation_ns[&k]);
            self.to_observation_us.extend(hop_us(frame, obs));
            self.frame_ns.remove(&k);
            self.observation_ns.remove(&k);
        }
    }

    /// The snapshot's `camera_frame` object, over `window_s` seconds.
    pub fn json(&self, window_s: f64) -> serde_json::Value {
        let spread = |v: &[f64]| {
            (!v.is_empty())
                .then(|| serde_json::json!({ "p50": quantile(v, 0.5), "p99": quantile(v, 0.99) }))
        };
        serde_json::json!({
            "rate_hz": (self.received + self.dropped).saturating_sub(self.base) as f64 / window_s,
            "received": self.received,
            "dropped": self.dropped,
            "latency_from_origin_us": spread(&self.latency_us),
            "to_observation_us": spread(&self.to_observation_us),
            "latest": self.latest,
        })
    }
}

/// Keeps `ns` for `tick`, forgetting the oldest beyond [`PAIRING_MEMORY`].
fn keep(times: &mut BTreeMap<u64, u64>, tick: u64, ns: u64) {
    times.insert(tick, ns);
    while times.len() > PAIRING_MEMORY {
        times.pop_first();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(tick: u64, publish_ns: u64) -> Header {
        Header {
            tick,
            origin_ns: 1_000,
            publish_ns,
            ..Header::default()
        }
    }

    #[test]
    fn a_frame_pairs_with_its_ticks_observation_whichever_is_seen_first() {
        let mut seen = FramesSeen::default();
        seen.frame(&at(2, 5_000), 0);
        seen.observation(&at(3, 9_000)); // between frames: no frame of its own
        seen.observation(&at(2, 8_000));
        seen.observation(&at(4, 20_000));
        seen.frame(&at(4, 12_000), 0);
        assert_eq!(seen.to_observation_us, vec![3.0, 8.0]);
        assert_eq!(seen.latency_us, vec![4.0, 11.0]);
        let j = seen.json(1.0);
        assert_eq!(
            j["to_observation_us"]["p50"].as_f64().map(|v| v > 0.0),
            Some(true)
        );
        assert_eq!(j["latest"]["tick"], 4);
    }

    #[test]
    fn unpaired_times_are_forgotten_beyond_the_memory() {
        let mut seen = FramesSeen::default();
        for k in 0..200 {
            seen.observation(&at(2 * k + 1, 10));
        }
        assert_eq!(seen.observation_ns.len(), PAIRING_MEMORY);
        assert!(seen.json(1.0)["to_observation_us"].is_null());
    }

    #[test]
    fn a_run_folder_says_whether_its_mission_renders() {
        let dir = std::env::temp_dir().join(format!("oats-frames-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("config")).unwrap();
        assert!(!rendered(&dir), "no mission.json");
        std::fs::write(
            dir.join("config/mission.json"),
            r#"{"mission": {"camera": {"model": "rendered"}}}"#,
        )
        .unwrap();
        assert!(rendered(&dir));
        std::fs::write(
            dir.join("config/mission.json"),
            r#"{"mission": {"camera": {"model": "geometric"}}}"#,
        )
        .unwrap();
        assert!(!rendered(&dir));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
