//! `oats bench camera RUN`: a flown mission through the rendered camera, against the geometric
//! camera model that flew it. Every `--every`-th tick of the run's flight log, the town is
//! rendered from where the helicopter was (640 × 480, the mission's field of view, looking
//! down) with the target where it truly was, and the detector looks for it. Where the
//! geometric model saw the target, the detection should be there, within three of its noise
//! figures of the truth; where a building hid it from the model, the frame should not show it
//! either. (Where the model did not see it for being out of its round footprint or out of
//! range, the rectangular frame may: those ticks are counted apart.) Also the render and
//! detection time per frame. One target: the one the tracker followed, drawn alone.

use crate::sys::exit::Failure;
use clap::Args;
use nalgebra::Point3;
use oats_camera::detect::Detector;
use oats_camera::render::CHANNELS;
use oats_camera::{render, Gate, Intrinsics, Pinhole, Scene, TargetBox};
use oats_shared::config::MissionConfig;
use oats_shared::flight_log::Record;
use std::collections::BTreeMap;
use std::path::PathBuf;

#[derive(Args)]
pub struct CameraArgs {
    /// A run folder (its mission.toml and flight.log)
    run: PathBuf,
    /// Compare every K-th tick
    #[arg(long, default_value_t = 5)]
    every: u64,
    /// Print one JSON object
    #[arg(long)]
    json: bool,
}

/// What the log says of one tick.
#[derive(Debug, Default, Clone, Copy)]
struct Tick {
    camera: Option<Point3<f64>>,
    /// The target's truth: position, velocity.
    truth: Option<([f64; 2], [f64; 2])>,
    /// Whether the geometric model saw it.
    seen: Option<bool>,
}

/// The comparison's counts.
#[derive(Debug, Default, Clone, serde::Serialize)]
struct Agreement {
    ticks: usize,
    model_seen: usize,
    /// The model saw it, and the detection is within 3 σ of the truth.
    found_within: usize,
    /// The model saw it, and the detection is farther.
    found_off: usize,
    /// The model saw it, the detector did not, the target outside the image.
    missed_out_of_frame: usize,
    /// The model saw it, the detector did not, the target in the image.
    missed_in_frame: usize,
    /// A building hid it from the model (in its footprint and range); the detector found it.
    found_where_occluded: usize,
    /// A building hid it from the model, and the detector did not find it.
    occluded_both: usize,
    /// Out of the model's footprint or range; the detector found it.
    found_out_of_model_view: usize,
    /// Out of the model's footprint or range, and the detector did not find it.
    out_of_view_both: usize,
    /// Ticks without the vehicle's state, the target's truth or the observation in the log.
    skipped: usize,
}

fn ticks_of(run: &std::path::Path, every: u64) -> Result<BTreeMap<u64, Tick>, Failure> {
    let path = run.join("flight.log");
    let mut log = super::super::replay::open(&path)?;
    let mut ticks: BTreeMap<u64, Tick> = BTreeMap::new();
    while let Some(r) = super::super::replay::next(&path, &mut log)? {
        let k = r.header().tick;
        if k % every != 0 {
            continue;
        }
        let t = ticks.entry(k).or_default();
        match r {
            Record::VehicleState(s) => {
                let p = s.true_position;
                t.camera = Some(Point3::new(p.x, p.y, p.z));
            }
            // The target the tracker follows (one a tick).
            Record::TargetTruth(s) if t.truth.is_none() => {
                t.truth = Some(([s.position.x, s.position.y], [s.velocity.x, s.velocity.y]));
            }
            Record::TargetObservation(o) if t.seen.is_none() => t.seen = Some(o.is_visible()),
            _ => {}
        }
    }
    super::super::replay::warn_damage(&path, &log);
    Ok(ticks)
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

pub fn run(a: CameraArgs) -> Result<(), Failure> {
    if a.every == 0 {
        return Err(Failure::usage(
            "--every 0: expected a tick count of 1 or more",
        ));
    }
    let mission_file = a.run.join("mission.toml");
    let mission = MissionConfig::load(&mission_file).map_err(|e| Failure::usage(e.to_string()))?;
    let world = mission.world.world();
    if mission.target.all().len() > 1 {
        return Err(Failure::usage(format!(
            "{}: {} targets; the rendered camera draws one (the comparison would find another car)",
            mission_file.display(),
            mission.target.all().len()
        )));
    }
    let size = mission.target.all()[0].size_m.0;
    let k = Intrinsics::from_fov(640, 480, mission.camera.fov_deg.0.to_radians());
    // The frame's own pixels, counted by angle as the model counts its (fov / pixels).
    let gate = Gate::new(
        &k,
        oats_tracker::camera::CAR_TOP_M,
        size,
        mission.camera.min_target_px.0,
    );
    let model = oats_tracker::camera::Camera::new(&mission.camera, size);
    let ticks = ticks_of(&a.run, a.every)?;
    let mut frame = vec![0u8; 640 * 480 * CHANNELS];
    let mut detector = Detector::default();
    let mut n = Agreement::default();
    let (mut render_ms, mut detect_ms, mut miss_m) = (Vec::new(), Vec::new(), Vec::new());
    for (tick, t) in &ticks {
        let (Some(camera), Some((p, v)), Some(seen)) = (t.camera, t.truth, t.seen) else {
            n.skipped += 1;
            continue;
        };
        let heading = if v[0].hypot(v[1]) > 0.05 {
            v[1].atan2(v[0])
        } else {
            0.0
        };
        let target = TargetBox {
            x: p[0],
            y: p[1],
            heading_rad: heading,
            length_m: size,
            width_m: size / 2.0,
            height_m: gate.roof_m,
        };
        let cam = Pinhole::nadir(k, camera, 0.0);
        let t0 = std::time::Instant::now();
        render(
            &Scene::new(&world, Some(target)),
            &cam,
            *tick,
            8,
            &mut frame,
        );
        let t1 = std::time::Instant::now();
        let found = detector.detect(&frame, &cam, &gate);
        render_ms.push((t1 - t0).as_secs_f64() * 1e3);
        detect_ms.push(t1.elapsed().as_secs_f64() * 1e3);
        n.ticks += 1;
        let truth = Point3::new(p[0], p[1], gate.roof_m);
        let in_frame = cam.project(&truth).is_some_and(|q| {
            (0.0..f64::from(k.width)).contains(&q.x) && (0.0..f64::from(k.height)).contains(&q.y)
        });
        match (seen, found) {
            (true, Some(d)) => {
                n.model_seen += 1;
                let miss = (d.ground - truth).xy().norm();
                miss_m.push(miss);
                if miss <= 3.0 * d.sigma_m {
                    n.found_within += 1;
                } else {
                    n.found_off += 1;
                }
            }
            (true, None) => {
                n.model_seen += 1;
                if in_frame {
                    n.missed_in_frame += 1;
                } else {
                    n.missed_out_of_frame += 1;
                }
            }
            (false, found) => {
                let occluded = model.in_view(&camera, &nalgebra::Point2::new(p[0], p[1]));
                match (occluded, found.is_some()) {
                    (true, true) => n.found_where_occluded += 1,
                    (true, false) => n.occluded_both += 1,
                    (false, true) => n.found_out_of_model_view += 1,
                    (false, false) => n.out_of_view_both += 1,
                }
            }
        }
    }
    if n.ticks == 0 {
        return Err(Failure::runtime(format!(
            "{}: no tick with the vehicle's state, the target's truth and the camera's observation",
            a.run.join("flight.log").display()
        )));
    }
    let agree = n.found_within as f64 / n.model_seen.max(1) as f64;
    let figures = serde_json::json!({
        "agreement": n,
        "found_within_of_model_seen": agree,
        "miss_m": {"p50": quantile(&mut miss_m, 0.5), "p95": quantile(&mut miss_m, 0.95), "max": quantile(&mut miss_m, 1.0)},
        "render_ms": {"p50": quantile(&mut render_ms, 0.5), "p99": quantile(&mut render_ms, 0.99)},
        "detect_ms": {"p50": quantile(&mut detect_ms, 0.5), "p99": quantile(&mut detect_ms, 0.99)},
        "every": a.every,
    });
    if a.json {
        println!("{figures}");
        return Ok(());
    }
    println!(
        "{} ticks (one in {}): the model saw the target at {}; the rendered camera found it within 3 sigma at {} ({:.1} %), farther at {}; missed {} (its centre out of the 640 x 480 frame: {})",
        n.ticks,
        a.every,
        n.model_seen,
        n.found_within,
        100.0 * agree,
        n.found_off,
        n.missed_in_frame + n.missed_out_of_frame,
        n.missed_out_of_frame,
    );
    println!(
        "a building hid it from the model at {}: the frame showed it at {}; out of the model's footprint or range at {}: the frame showed it at {}",
        n.occluded_both + n.found_where_occluded,
        n.found_where_occluded,
        n.out_of_view_both + n.found_out_of_model_view,
        n.found_out_of_model_view
    );
    println!(
        "miss p50 {:.3} m, p95 {:.3} m; render p50 {:.1} ms p99 {:.1} ms; detect p50 {:.2} ms",
        figures["miss_m"]["p50"].as_f64().unwrap_or(f64::NAN),
        figures["miss_m"]["p95"].as_f64().unwrap_or(f64::NAN),
        figures["render_ms"]["p50"].as_f64().unwrap_or(f64::NAN),
        figures["render_ms"]["p99"].as_f64().unwrap_or(f64::NAN),
        figures["detect_ms"]["p50"].as_f64().unwrap_or(f64::NAN),
    );
    Ok(())
}
