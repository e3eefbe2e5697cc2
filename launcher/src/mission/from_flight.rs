//! `Summary::from_flight`: the typed summary of a flight, from its recorder and supervisor.
//!
//! Each group of figures has its function (CPU, tracking, prediction, latency, the heartbeats'
//! counters, safety, the autopilot link); `from_flight` reads straight down as the summary's
//! table of fields.

use super::record::Recorder;
use super::supervise::{Supervised, Supervisor};
use crate::stats::Quantiles;
use crate::summary::{
    finite, AutopilotFigures, Interval, Latency, MeanP95, ModelFigures, Outcome, PerSide, Shares,
    Spread, Summary,
};
use oats_shared::config::MissionConfig;
use oats_shared::wire::ServiceId;
use oats_shared::wire::{AutopilotLink, Heartbeat, Intervention, LinkEnd, PredictionModel};
use oats_shared::MeshId;
use std::collections::BTreeMap;

/// How a flight ended, as the flight judged it.
pub struct End {
    pub outcome: Outcome,
    pub failure: Option<String>,
    /// Wall seconds from the launch to the end.
    pub wall: f64,
    pub cpu_s: PerSide,
    /// The final distance from the mission's goal, when it has one.
    pub goal_distance: Option<f64>,
    /// `planner.safety_margin`, metres.
    pub margin: f64,
}

impl Summary {
    /// The summary of a flight from its recorder and supervisor.
    pub fn from_flight(
        rec: &Recorder,
        sup: &Supervisor,
        m: &MissionConfig,
        id: &MeshId,
        end: End,
    ) -> Summary {
        let dt = m.timing.dt_s.0;
        let ticks = rec.last_command_tick.map_or(0, |k| k + 1);
        let est = rec.last_estimate;
        let (e_kd, scored) = rec.prediction_errors();
        let wall = end.wall;
        Summary {
            outcome: end.outcome,
            failure: end.failure,
            mission: m.mission.name.clone(),
            seed: m.mission.seed,
            ticks,
            sim_s: ticks as f64 * dt,
            wall_s: wall,
            ticks_per_s: ratio(ticks as f64, wall),
            cpu_s: end.cpu_s,
            cpu_us_per_tick: PerSide {
                services: ratio(end.cpu_s.services * 1e6, ticks as f64),
                launcher: ratio(end.cpu_s.launcher * 1e6, ticks as f64),
            },
            visible_fraction: ratio(rec.visible_ticks as f64, rec.observed_ticks as f64),
            occlusions: rec.occlusions,
            longest_occlusion_s: rec.longest_occlusion as f64 * dt,
            estimate_error_visible: mean_p95(&rec.error_visible),
            estimate_error_occluded: mean_p95(&rec.error_hidden),
            hidden_error_m: Spread::of(&rec.tracking.hidden_errors),
            hidden_path_ratio: Spread::of(&rec.tracking.path_ratios()),
            outside_reachable_ticks: rec.tracking.outside_reachable,
            truth_outside_reachable_ticks: rec.tracking.truth_outside_reachable,
            uncertainty_coverage: rec.tracking.coverage(),
            target_distance_m: Spread::of(&rec.tracking.distances),
            mean_altitude_m: (rec.states > 0).then(|| rec.altitude_sum / rec.states as f64),
            e2d: finite(e_kd[0]),
            e4d: finite(e_kd[1]),
            e6d: finite(e_kd[2]),
            predictions_scored: scored,
            models: model_figures(rec),
            running_e6d: est.map_or(0.0, |e| e.running_error[2]),
            retrains: est.map_or(0, |e| e.model_generation.saturating_sub(1)),
            collisions: rec.collisions,
            // A world without boxes has no clearance to speak of: null.
            min_clearance_m: finite(rec.min_clearance),
            restarts: per_service(sup, |s| s.restarts as u64),
            deadline_misses: per_service(sup, |s| s.deadline_misses),
            latency: latencies(rec),
            tick_interval: tick_interval(&rec.tick_intervals_us),
            rejected: per_heartbeat(rec, |h| h.rejected),
            dropped: per_heartbeat(rec, |h| h.dropped),
            core_percent: core_percent(&rec.process_cpu_ns, wall),
            poll_windows: per_heartbeat(rec, |h| h.poll_windows),
            poll_hits: per_heartbeat(rec, |h| h.poll_hits),
            mesh: id.to_string(),
            final_position: rec
                .last_state
                .map(|s| [s.true_position.x, s.true_position.y, s.true_position.z]),
            goal_distance_m: end.goal_distance,
            safety_margin_m: end.margin,
            margin_broken: rec.min_clearance < end.margin,
            safety_interventions: safety_interventions(rec),
            oob_ticks: rec.oob_ticks,
            climbs: rec.climbs,
            max_altitude_m: finite(rec.max_altitude),
            reacquisitions: rec.reacquisitions,
            longest_search_s: rec.longest_search as f64 * dt,
            flight_log_records: rec.records(),
            log_incomplete_at_tick: rec.log_stopped.as_ref().map(|(k, _)| *k),
            log_error: rec.log_stopped.as_ref().map(|(_, e)| e.clone()),
            ground_commands: rec.ground_commands,
            autopilot: rec.link.map(|l| autopilot_figures(rec, &l)),
            camera: rec.camera.as_ref().map(|c| c.figures()),
            digest: rec.digest(),
        }
    }
}

/// `a / b`, 0 when there is nothing to divide by (no tick, no wall time).
fn ratio(a: f64, b: f64) -> f64 {
    if b > 0.0 {
        a / b
    } else {
        0.0
    }
}

fn mean_p95(q: &Quantiles) -> MeanP95 {
    MeanP95 {
        mean: q.mean(),
        p95: q.quantile(0.95),
    }
}

fn tick_interval(q: &Quantiles) -> Interval {
    Interval {
        p1_us: q.quantile(0.01),
        p50_us: q.quantile(0.5),
        p99_us: q.quantile(0.99),
        max_us: q.max(),
    }
}

/// Each model's errors at +2d/+4d/+6d and how often the arbiter chose it, by model name.
fn model_figures(rec: &Recorder) -> BTreeMap<String, ModelFigures> {
    let share = |n: u64| ratio(n as f64, rec.common_ticks as f64);
    PredictionModel::ALL
        .iter()
        .filter(|m| **m != PredictionModel::None)
        .map(|m| {
            let e = rec.model_errors()[m.code() as usize];
            let c = rec.chosen[m.code() as usize];
            let figures = ModelFigures {
                e2d: finite(e[0]),
                e4d: finite(e[1]),
                e6d: finite(e[2]),
                chosen_share: Shares {
                    d2: share(c[0]),
                    d4: share(c[1]),
                    d6: share(c[2]),
                },
            };
            (m.name().to_string(), figures)
        })
        .collect()
}

/// Each hop's latency (p50, p99) by the service that published it, and the whole chain's. With
/// the rendered camera the observation is the detector's (the hop from the state covers the
/// truth, the render and the detection).
fn latencies(rec: &Recorder) -> BTreeMap<String, Latency> {
    let observer = if rec.camera.is_some() {
        "detector"
    } else {
        "tracker"
    };
    let none = Quantiles::new();
    let hop = |publisher: &str| rec.hops.by_publisher.get(publisher).unwrap_or(&none);
    let lat = |q: &Quantiles| Latency {
        p50_us: q.quantile(0.5),
        p99_us: q.quantile(0.99),
    };
    [
        (observer, lat(hop("tracker"))),
        ("predictor", lat(hop("predictor"))),
        ("planner", lat(hop("planner"))),
        ("afcs_bridge", lat(hop("afcs-bridge"))),
        ("end_to_end", lat(&rec.hops.end_to_end)),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect()
}

/// One counter of each service's last heartbeat, by service name.
fn per_heartbeat(rec: &Recorder, figure: fn(&Heartbeat) -> u64) -> BTreeMap<String, u64> {
    rec.heartbeats
        .values()
        .filter_map(|h| ServiceId::from_code(h.service).map(|s| (s.name().to_string(), figure(h))))
        .collect()
}

/// One figure of each supervised service, by name.
fn per_service(sup: &Supervisor, figure: fn(&Supervised) -> u64) -> BTreeMap<String, u64> {
    sup.services
        .iter()
        .map(|s| (s.name.to_string(), figure(s)))
        .collect()
}

/// How often each safety layer stepped in (every kind named, 0 included).
fn safety_interventions(rec: &Recorder) -> BTreeMap<String, u64> {
    Intervention::ALL
        .iter()
        .filter(|i| **i != Intervention::None)
        .map(|i| {
            let n = rec.interventions.get(i.name()).copied().unwrap_or(0);
            (i.name().to_string(), n)
        })
        .collect()
}

/// The MAVLink link's figures, from its last report.
fn autopilot_figures(rec: &Recorder, l: &AutopilotLink) -> AutopilotFigures {
    AutopilotFigures {
        phase: l.phase().map_or("?", |p| p.name()).to_string(),
        engaged_after_s: rec
            .link_heard_ns
            .zip(rec.link_engaged_ns)
            .map(|(heard, engaged)| engaged.saturating_sub(heard) as f64 * 1e-9),
        engagements: l.engagements,
        losses: l.losses,
        paused_s: l.paused_s,
        frames: l.frames,
        malformed: l.malformed,
        foreign: l.foreign,
        foreign_by_reason: [
            ("address".to_string(), l.foreign_address),
            ("system".to_string(), l.foreign_system),
        ]
        .into(),
        unsigned: l.unsigned_frames,
        implausible_state: [
            ("non-finite".to_string(), l.implausible_nonfinite),
            ("outside the area".to_string(), l.implausible_area),
            ("jump".to_string(), l.implausible_jump),
        ]
        .into(),
        unsafe_setpoints: l.unsafe_setpoints,
        mavlink_version: l.mavlink_version,
        end: l
            .end()
            .filter(|e| *e != LinkEnd::None)
            .map(|e| e.name().to_string()),
        end_s: (l.end != 0).then_some(l.end_s),
    }
}

/// Per service, the CPU time of its processes (`(service code, pid)` → ns) over `wall_s`, in
/// % of one core.
fn core_percent(cpu_ns: &BTreeMap<(u32, u32), u64>, wall_s: f64) -> BTreeMap<String, f64> {
    let mut total: BTreeMap<String, u64> = Default::default();
    for (&(code, _pid), &ns) in cpu_ns {
        if let Some(s) = ServiceId::from_code(code) {
            *total.entry(s.name().to_string()).or_default() += ns;
        }
    }
    total
        .into_iter()
        .map(|(name, ns)| (name, ratio(ns as f64 / 1e9, wall_s) * 100.0))
        .collect()
}
