//! Ranges of the mission's values that the types alone do not bound: every duration, rate and
//! count has a plausible span, so that a typo (`restart_delay_s = 1e20`, `samples = 50000000`)
//! is refused with its field instead of panicking a service or running for hours.

use super::{MissionConfig, TargetConfig};
use crate::world::World;
use nalgebra::Vector2;

/// The target behaviours the tracker knows.
pub const TARGET_BEHAVIOURS: [&str; 5] = ["figure8", "circle", "car", "aversive", "replay"];

/// `v` as a person would type it: 1e-300, not three hundred zeros.
pub fn shown(v: f64) -> String {
    if v != 0.0 && !(1e-4..1e9).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// `(field, value, low, high)`: the value must lie in `[low, high]`.
fn within(field: &'static str, v: f64, low: f64, high: f64) -> Result<(), (&'static str, String)> {
    if (low..=high).contains(&v) {
        Ok(())
    } else {
        Err((
            field,
            format!("{} is out of range: expected {low} to {high}", shown(v)),
        ))
    }
}

/// The first value out of its range: (field, why). The sections in the order of the file's
/// documentation, the settings that must go together first.
pub fn check(m: &MissionConfig) -> Result<(), (&'static str, String)> {
    check_combinations(m)?;
    check_timing_and_afcs(m)?;
    check_mission(m)?;
    check_launcher(&m.launcher)?;
    check_vehicle(m)?;
    check_predictor(m)?;
    check_targets(m)
}

/// The name, and settings that cannot go together.
fn check_combinations(m: &MissionConfig) -> Result<(), (&'static str, String)> {
    check_name(&m.mission.name)?;
    if m.afcs.link == super::AfcsLink::Mavlink && m.afcs.source == super::Source::External {
        return Err((
            "afcs.source",
            "an external AFCS needs afcs.link = \"sim\": over MAVLink the AFCS bridge is the \
             vehicle's link"
                .to_string(),
        ));
    }
    if m.ground.enabled && m.planner.source == super::Source::External {
        return Err((
            "planner.source",
            "an external planner with ground.enabled: the ground's commands (goto, hold, \
             track, ...) are applied by the planner, so nothing would apply them"
                .to_string(),
        ));
    }
    check_rendered_camera(m)?;
    if m.afcs.link == super::AfcsLink::Mavlink && m.timing.speed.0 != 1.0 {
        return Err((
            "afcs.link",
            format!(
                "\"mavlink\" flies a real autopilot in real time: timing.speed must be 1, not {} (lockstep and faster-than-real-time runs need the simulated plant)",
                m.timing.speed.0
            ),
        ));
    }
    Ok(())
}

/// A rendered camera: one target drawn, the frame's width, a rate that divides the tick rate.
fn check_rendered_camera(m: &MissionConfig) -> Result<(), (&'static str, String)> {
    let c = &m.camera;
    if c.model != super::CameraModel::Rendered {
        if m.detector.source == super::Source::External {
            return Err((
                "detector.source",
                "\"external\" with camera.model = \"geometric\": a detector reads rendered \
                 frames, and only camera.model = \"rendered\" renders them"
                    .to_string(),
            ));
        }
        return Ok(());
    }
    if m.tracker.source == super::Source::External {
        return Err((
            "camera.model",
            "\"rendered\" with tracker.source = \"external\": the detector publishes \
             target_observation, so an external tracker would publish it twice"
                .to_string(),
        ));
    }
    let targets = m.target.all().len();
    if targets > 1 {
        return Err((
            "camera.model",
            format!(
                "\"rendered\" draws one target, and this mission has {targets} ([[target]]): \
                 the detector would take another car for the one followed"
            ),
        ));
    }
    if c.pixels.0 != f64::from(super::RENDERED_WIDTH_PX) {
        return Err((
            "camera.pixels",
            format!(
                "{}: a rendered frame is {} pixels across (its size is fixed on the wire)",
                shown(c.pixels.0),
                super::RENDERED_WIDTH_PX
            ),
        ));
    }
    within("camera.rate_hz", c.rate_hz.0, 1.0, 60.0)?;
    within("camera.record_every", c.record_every as f64, 0.0, 1e6)?;
    let tick_hz = 1.0 / m.timing.dt_s.0;
    if c.frame_every(m.timing.dt_s.0).is_none() {
        return Err((
            "camera.rate_hz",
            format!(
                "{}: a frame is rendered on a tick, so the rate must divide the tick rate \
                 ({} Hz, timing.dt_s = {}): {} / k for a whole k",
                shown(c.rate_hz.0),
                shown(tick_hz),
                shown(m.timing.dt_s.0),
                shown(tick_hz)
            ),
        ));
    }
    Ok(())
}

/// `[timing]` and the AFCS's limits.
fn check_timing_and_afcs(m: &MissionConfig) -> Result<(), (&'static str, String)> {
    within("timing.dt_s", m.timing.dt_s.0, 0.001, 1.0)?;
    // 0 is lockstep; otherwise a factor of real time.
    if m.timing.speed.0 != 0.0 {
        within("timing.speed", m.timing.speed.0, 0.01, 1_000.0)?;
    }
    within("afcs.reengage_max", m.afcs.reengage_max as f64, 0.0, 10.0)?;
    within(
        "afcs.area_half_width_m",
        m.afcs.area_half_width_m.0,
        10.0,
        100_000.0,
    )?;
    within("afcs.ceiling_m", m.afcs.ceiling_m.0, 1.0, 10_000.0)?;
    within(
        "timing.fifo_priority",
        m.timing.fifo_priority as f64,
        1.0,
        99.0,
    )?;
    // A window of more than a quarter of the tick would poll most of the time.
    within(
        "timing.poll_ahead_us",
        m.timing.poll_ahead_us as f64,
        0.0,
        (m.timing.dt_s.0 * 1e6 / 4.0).min(10_000.0).floor(),
    )?;
    within(
        "timing.input_deadline_s",
        m.timing.input_deadline_s.0,
        0.001,
        60.0,
    )?;
    Ok(())
}

/// `[mission]`: the duration (at least a tick) and the search ceiling.
fn check_mission(m: &MissionConfig) -> Result<(), (&'static str, String)> {
    within(
        "mission.duration_s",
        m.mission.duration_s.0,
        m.timing.dt_s.0,
        86_400.0,
    )?;
    within(
        "mission.search_max_altitude_m",
        m.mission.search_max_altitude_m.0,
        1.0,
        500.0,
    )?;
    Ok(())
}

/// `[launcher]`: restart delays, window and budget, the heartbeat and busy deadlines.
fn check_launcher(l: &super::LauncherConfig) -> Result<(), (&'static str, String)> {
    within(
        "launcher.restart_delay_s",
        l.restart_delay_s.0,
        0.0,
        3_600.0,
    )?;
    within(
        "launcher.max_restart_delay_s",
        l.max_restart_delay_s.0,
        l.restart_delay_s.0,
        3_600.0,
    )?;
    within(
        "launcher.restart_window_s",
        l.restart_window_s.0,
        0.0,
        86_400.0,
    )?;
    within(
        "launcher.health_check_timeout_s",
        l.health_check_timeout_s.0,
        0.05,
        3_600.0,
    )?;
    within("launcher.max_restarts", l.max_restarts as f64, 0.0, 1_000.0)?;
    within(
        "launcher.busy_timeout_s",
        l.busy_timeout_s.0,
        l.health_check_timeout_s.0,
        86_400.0,
    )?;
    Ok(())
}

/// `[planner]`, `[camera]` and `[plant]`.
fn check_vehicle(m: &MissionConfig) -> Result<(), (&'static str, String)> {
    within("planner.samples", m.planner.samples as f64, 4.0, 1_024.0)?;
    within(
        "planner.max_steps",
        m.planner.max_steps as f64,
        1.0,
        1_000_000.0,
    )?;
    within("camera.fov_deg", m.camera.fov_deg.0, 1.0, 170.0)?;
    within("camera.pixels", m.camera.pixels.0, 16.0, 100_000.0)?;
    within(
        "camera.min_target_px",
        m.camera.min_target_px.0,
        1.0,
        m.camera.pixels.0,
    )?;
    within("camera.noise_px", m.camera.noise_px.0, 0.0, 100.0)?;
    within("plant.max_speed_mps", m.plant.max_speed_mps.0, 0.01, 100.0)?;
    within("plant.max_climb_mps", m.plant.max_climb_mps.0, 0.01, 50.0)?;
    within(
        "plant.max_accel_mps2",
        m.plant.max_accel_mps2.0,
        0.01,
        100.0,
    )?;
    within("plant.start", m.plant.start.0[2], 0.0, 10_000.0)?;
    Ok(())
}

/// `[predictor]`: delay, buffer (its own message below 32), epochs.
fn check_predictor(m: &MissionConfig) -> Result<(), (&'static str, String)> {
    within("predictor.delay", m.predictor.delay as f64, 1.0, 100.0)?;
    // A training pair spans 12 coordinates of the buffer; training needs 20 pairs.
    if m.predictor.buffer < 32 {
        return Err((
            "predictor.buffer",
            format!(
                "buffer {} is too short: a training pair spans 12 of its coordinates and \
                 training needs 20 pairs, so at least 32",
                m.predictor.buffer
            ),
        ));
    }
    within(
        "predictor.buffer",
        m.predictor.buffer as f64,
        32.0,
        100_000.0,
    )?;
    within(
        "predictor.retrain_max_epochs",
        m.predictor.retrain_max_epochs as f64,
        1.0,
        100_000.0,
    )?;
    within(
        "predictor.lm.epochs",
        m.predictor.lm.epochs as f64,
        1.0,
        1_000_000.0,
    )?;
    Ok(())
}

/// Every target: a behaviour, a file, a start outside the buildings.
fn check_targets(m: &MissionConfig) -> Result<(), (&'static str, String)> {
    let world: World = m.world.world();
    for (i, target) in m.target.all().iter().enumerate() {
        check_target(target, i, &world)?;
    }
    Ok(())
}

/// One target (`[target]`, or the `i`-th `[[target]]`): a known behaviour, a file to replay,
/// a start outside the buildings.
fn check_target(
    target: &TargetConfig,
    i: usize,
    world: &World,
) -> Result<(), (&'static str, String)> {
    let which = if i == 0 {
        String::new()
    } else {
        format!("target {} of the [[target]] tables: ", i + 1)
    };
    if !TARGET_BEHAVIOURS.contains(&target.behaviour.as_str()) {
        return Err((
            "target.behaviour",
            format!(
                "{which}unknown behaviour {:?}: expected one of {}",
                target.behaviour,
                TARGET_BEHAVIOURS.join(", ")
            ),
        ));
    }
    if target.behaviour == "replay" && target.track_file.is_none() {
        return Err((
            "target.behaviour",
            format!("{which}\"replay\" needs target.track_file = \"track.csv\""),
        ));
    }
    within("target.size_m", target.size_m.0, 0.01, 100.0)?;
    let t = Vector2::from(target.start.0);
    // (A replayed track starts where its file says.)
    let generated = target.behaviour != "replay";
    if let Some(k) = generated
        .then(|| {
            world
                .obstacles
                .iter()
                .position(|o| !o.see_through && o.footprint_distance(&t) == 0.0)
        })
        .flatten()
    {
        return Err((
            "target.start",
            format!("{which}the target starts inside obstacle {k} (world.obstacle[{k}])"),
        ));
    }
    Ok(())
}

/// A mission name names run folders and mesh ids: printable ASCII letters, digits, '-', '_'
/// and spaces, 1 to 64 of them.
fn check_name(name: &str) -> Result<(), (&'static str, String)> {
    let ok = !name.trim().is_empty()
        && name.len() <= 64
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | ' '));
    if ok {
        Ok(())
    } else {
        Err((
            "mission.name",
            format!("{name:?}: use 1 to 64 letters, digits, '-', '_' or spaces"),
        ))
    }
}
