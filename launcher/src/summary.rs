//! The mission summary (`summary.json`) as a type: what `oats start` writes and prints, and
//! what `oats sweep` and `oats bench inspect` read back. Every field has a default, so a
//! summary of an older build (fewer fields) still reads.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// How a mission ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Outcome {
    Completed,
    #[default]
    Failed,
    Interrupted,
}

impl Outcome {
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Completed => "completed",
            Outcome::Failed => "failed",
            Outcome::Interrupted => "interrupted",
        }
    }
}

/// A figure of the services (the launcher's children) and of the launcher.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct PerSide {
    pub services: f64,
    pub launcher: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct MeanP95 {
    pub mean: f64,
    pub p95: f64,
}

/// p50, p95 and the largest of a figure.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct Spread {
    pub p50: f64,
    pub p95: f64,
    pub max: f64,
}

impl Spread {
    /// The spread of `q` (`None` when empty).
    pub fn of(q: &crate::stats::Quantiles) -> Option<Spread> {
        (!q.is_empty()).then(|| Spread {
            p50: q.quantile(0.5),
            p95: q.quantile(0.95),
            max: q.max(),
        })
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct Latency {
    pub p50_us: f64,
    pub p99_us: f64,
}

/// A spread of wall-time intervals.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct Interval {
    pub p1_us: f64,
    pub p50_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
}

/// Share of the ticks each horizon's control point came from a model.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct Shares {
    #[serde(rename = "2d")]
    pub d2: f64,
    #[serde(rename = "4d")]
    pub d4: f64,
    #[serde(rename = "6d")]
    pub d6: f64,
}

/// One prediction model's errors on the ticks all models predicted, and how often it was
/// chosen.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct ModelFigures {
    #[serde(rename = "E2d")]
    pub e2d: Option<f64>,
    #[serde(rename = "E4d")]
    pub e4d: Option<f64>,
    #[serde(rename = "E6d")]
    pub e6d: Option<f64>,
    pub chosen_share: Shares,
}

/// The link to a real autopilot (MAVLink missions only).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct AutopilotFigures {
    /// The link's phase at the end ("engaged", "lost", …).
    pub phase: String,
    /// From the autopilot's first frame to the vehicle in the mode and armed, s.
    pub engaged_after_s: Option<f64>,
    /// Times engaged (re-engagements included), and times the link was lost.
    pub engagements: u64,
    pub losses: u64,
    /// Seconds the mission's clock stood still while the link was lost.
    pub paused_s: f64,
    /// Frames taken from the autopilot; datagrams from its address with no valid frame;
    /// datagrams and frames not from the autopilot (never answered), by reason
    /// (`address`: another socket; `system`: another system or component).
    pub frames: u64,
    pub malformed: u64,
    pub foreign: u64,
    pub foreign_by_reason: BTreeMap<String, u64>,
    /// Frames refused for want of a valid MAVLink 2 signature (with `afcs.signing_key`).
    pub unsigned: u64,
    /// Position fixes rejected before anything was made of them, by reason (`non-finite`,
    /// `outside the area`, `jump`).
    pub implausible_state: BTreeMap<String, u64>,
    /// Setpoints the last-line check replaced by a hold (0 unless something upstream broke).
    pub unsafe_setpoints: u64,
    /// The MAVLink version spoken with the autopilot (1 or 2).
    pub mavlink_version: u32,
    /// Why the bridge gave the vehicle back ("disarmed in flight", "refused", …), and when
    /// (mission time, s); null while it had it to the end.
    pub end: Option<String>,
    pub end_s: Option<f64>,
}

/// The rendered camera against the geometric model (`mission::camera_verdict`), frame by
/// frame: a fix is *within* three pixel footprints of the truth, or *on the car* (within its
/// length), or a false positive.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CameraCounts {
    /// Ticks a frame was rendered at whose state, truth and observation were all recorded.
    pub frames: u64,
    /// Frames the geometric model saw the target in.
    pub model_seen: u64,
    /// Of those, the detector's fix was within the bound.
    pub found_within: u64,
    /// Of those, the fix was on the car but farther (a view cut by a box or the frame's edge).
    pub found_off: u64,
    /// Of those, the detector found nothing, the car's centre in the frame.
    pub missed_in_frame: u64,
    /// Of those, the detector found nothing, the car's centre out of the 640 x 480 frame (the
    /// model's footprint is a disc as wide as the frame).
    pub missed_out_of_frame: u64,
    /// Frames the model had the target in its footprint and range but a building hid it.
    pub occluded: u64,
    /// Of those, the frame showed the car anyway (a corner the model's one ray missed).
    pub found_where_occluded: u64,
    /// Frames the target was out of the model's footprint or range.
    pub out_of_model_view: u64,
    /// Of those, the frame showed the car (the frame's corners reach farther).
    pub found_out_of_model_view: u64,
    /// Fixes farther than the car's length from the truth, at any frame.
    pub false_positives: u64,
}

/// A rendered mission's camera (`[camera] model = "rendered"`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct CameraFigures {
    /// `rendered`.
    pub model: String,
    /// Ticks from one frame to the next.
    pub frame_every_ticks: u64,
    #[serde(flatten)]
    pub counts: CameraCounts,
    /// `found_within` over `model_seen` (null when the model never saw the target).
    pub found_within_of_model_seen: Option<f64>,
    /// How far the fixes found within the bound were from the truth, m.
    pub miss_m: Option<Spread>,
    /// Frames kept in the run folder as JPEG (`camera.record_every`), their bytes, those due
    /// that the launcher's reader never saw, and why keeping them stopped (a full disk).
    pub kept_frames: u64,
    pub kept_bytes: u64,
    pub kept_missed: u64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub keep_error: Option<String>,
}

/// Figures per service, by name.
pub type PerService = BTreeMap<String, u64>;

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct Summary {
    pub outcome: Outcome,
    pub failure: Option<String>,
    pub mission: String,
    pub seed: u64,
    pub ticks: u64,
    pub sim_s: f64,
    pub wall_s: f64,
    pub ticks_per_s: f64,
    pub cpu_s: PerSide,
    pub cpu_us_per_tick: PerSide,
    pub visible_fraction: f64,
    pub occlusions: u64,
    pub longest_occlusion_s: f64,
    pub estimate_error_visible: MeanP95,
    pub estimate_error_occluded: MeanP95,
    /// Truth against estimate on the hidden ticks, m (null: never hidden).
    pub hidden_error_m: Option<Spread>,
    /// Per occlusion of 10 ticks or more, the path the hidden estimate drew (from the last
    /// fix) over the farthest the target can have gone meanwhile (its reach): near 1 for a
    /// fill-in that follows the target, many times that for one that swings (null: none).
    pub hidden_path_ratio: Option<Spread>,
    /// Hidden ticks whose estimate lay outside the disc the target can have reached since it
    /// was last seen (at `target.speed_mps` × `TargetConfig::REACH_FACTOR`, plus 3 × the
    /// camera's noise); and whose truth did (the disc's speed bound broken: should be 0).
    pub outside_reachable_ticks: u64,
    pub truth_outside_reachable_ticks: u64,
    /// The share of hidden ticks whose error was within the published uncertainty (null:
    /// never hidden).
    pub uncertainty_coverage: Option<f64>,
    /// The horizontal distance from the helicopter to the target, m.
    pub target_distance_m: Option<Spread>,
    /// The vehicle's mean altitude, m.
    pub mean_altitude_m: Option<f64>,
    /// Mean error of the +2d, +4d, +6d predictions against the truth; null when none scored.
    #[serde(rename = "E2d")]
    pub e2d: Option<f64>,
    #[serde(rename = "E4d")]
    pub e4d: Option<f64>,
    #[serde(rename = "E6d")]
    pub e6d: Option<f64>,
    pub predictions_scored: [usize; 3],
    pub models: BTreeMap<String, ModelFigures>,
    #[serde(rename = "running_E6d")]
    pub running_e6d: f64,
    pub retrains: u32,
    pub collisions: u64,
    /// Closest approach to a box, true position, every tick; null in a world without boxes.
    pub min_clearance_m: Option<f64>,
    pub restarts: PerService,
    pub deadline_misses: PerService,
    /// Per hop ("tracker", or "detector" with the rendered camera; "predictor", "planner",
    /// "afcs_bridge") and "end_to_end".
    pub latency: BTreeMap<String, Latency>,
    /// Wall time from one tick's state to the next's (in real time: the period, and how
    /// evenly the plant keeps it).
    pub tick_interval: Interval,
    pub rejected: PerService,
    pub dropped: PerService,
    /// Per service, its processes' CPU time over the run's wall time, in % of one core.
    pub core_percent: BTreeMap<String, f64>,
    /// Per service, the poll windows it opened for its input (`timing.poll_ahead_us`) and
    /// those in which the input came.
    pub poll_windows: PerService,
    pub poll_hits: PerService,
    pub mesh: String,
    pub final_position: Option<[f64; 3]>,
    pub goal_distance_m: Option<f64>,
    pub safety_margin_m: f64,
    pub margin_broken: bool,
    /// Commands the AFCS guard replaced, by reason.
    pub safety_interventions: BTreeMap<String, u64>,
    pub oob_ticks: u64,
    pub climbs: u64,
    pub max_altitude_m: Option<f64>,
    pub reacquisitions: u64,
    pub longest_search_s: f64,
    pub flight_log_records: u64,
    /// The tick at which writing the flight log failed (a full disk): the log is good up to
    /// it, the mission flew on. Absent when the log is whole.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub log_incomplete_at_tick: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub log_error: Option<String>,
    /// Ground commands the ground link passed to the planner (recorded in the flight log).
    pub ground_commands: u64,
    /// The autopilot link, on a MAVLink mission.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub autopilot: Option<AutopilotFigures>,
    /// The rendered camera against the geometric model, on a rendered mission.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub camera: Option<CameraFigures>,
    pub digest: String,
}

impl Summary {
    /// Guard interventions of every reason.
    pub fn interventions(&self) -> u64 {
        self.safety_interventions.values().sum()
    }

    /// The one line `oats start` prints at the end.
    pub fn line(&self) -> String {
        let clearance = self
            .min_clearance_m
            .map_or("- (no boxes)".to_string(), |c| format!("{c:.2} m"));
        format!(
            "{}: {} ticks ({:.1} s simulated) in {:.2} s wall = {:.0} ticks/s; visible {:.0} %, {} occlusions (longest {:.1} s); estimate error visible {:.2} m, hidden {:.2} m; E6d {:.2} m; retrains {}; collisions {}; min clearance {clearance} (margin {:.2} m); safety interventions {}; OOB ticks {}; digest {}",
            self.outcome.name(),
            self.ticks,
            self.sim_s,
            self.wall_s,
            self.ticks_per_s,
            100.0 * self.visible_fraction,
            self.occlusions,
            self.longest_occlusion_s,
            self.estimate_error_visible.mean,
            self.estimate_error_occluded.mean,
            self.e6d.unwrap_or(f64::NAN),
            self.retrains,
            self.collisions,
            self.safety_margin_m,
            self.interventions(),
            self.oob_ticks,
            self.digest
        ) + &self.camera.as_ref().map_or(String::new(), |c| {
            let n = &c.counts;
            format!(
                "; camera rendered, {} frames: the geometric model saw the target in {}, found within 3 pixel footprints {} ({}), farther {}, missed {} (out of the frame {}); hidden behind a building {}, found there {}; false positives {}",
                n.frames,
                n.model_seen,
                n.found_within,
                c.found_within_of_model_seen
                    .map_or("n/a".to_string(), |f| format!("{:.1} %", 100.0 * f)),
                n.found_off,
                n.missed_in_frame + n.missed_out_of_frame,
                n.missed_out_of_frame,
                n.occluded,
                n.found_where_occluded,
                n.false_positives
            )
        }) + &self.autopilot.as_ref().map_or(String::new(), |a| {
            format!(
                "; autopilot {}{} (MAVLink {}, engaged after {}, {} engagements, {} losses, clock stopped {:.1} s, {} malformed, {} foreign and {} unsigned frames ignored, {} implausible positions rejected)",
                a.phase,
                a.end.as_ref().map_or(String::new(), |e| format!(": {e}")),
                a.mavlink_version,
                a.engaged_after_s.map_or("-".to_string(), |s| format!("{s:.1} s")),
                a.engagements,
                a.losses,
                a.paused_s,
                a.malformed,
                a.foreign,
                a.unsigned,
                a.implausible_state.values().sum::<u64>()
            )
        })
    }
}

/// A figure that may have nothing to average: JSON has no NaN, so it is `null`.
pub fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_summary_round_trips_and_an_older_one_reads() {
        let mut s = Summary {
            outcome: Outcome::Completed,
            e6d: Some(1.25),
            ..Default::default()
        };
        s.safety_interventions.insert("slow".into(), 3);
        let text = serde_json::to_string(&s).unwrap();
        assert!(text.contains(r#""outcome":"completed""#) && text.contains(r#""E6d":1.25"#));
        assert_eq!(serde_json::from_str::<Summary>(&text).unwrap(), s);
        let old: Summary = serde_json::from_str(r#"{"outcome":"failed","ticks":7}"#).unwrap();
        assert_eq!(
            (old.outcome, old.ticks, old.interventions()),
            (Outcome::Failed, 7, 0)
        );
    }
}
