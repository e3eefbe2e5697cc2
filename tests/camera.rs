//! The rendered camera in flight (`[camera] model = "rendered"`): real camera and detector
//! processes, frames over shared memory, the detector's observations flown by the predictor
//! and planner. Judged against the geometric camera model, which stays the ground truth: the
//! test counts, from the flight log, where that model saw the car and where the detector
//! found it, independently of the launcher's own figures, and holds both to each other.

use crate::common;

use crate::common::run;
use nalgebra::{Point2, Point3};
use oats_shared::config::MissionConfig;
use oats_shared::flight_log::{self, Record};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn scratch(name: &str) -> PathBuf {
    common::scratch("camera-test", name)
}

/// `mission` seen by the rendered camera at `rate_hz`.
fn rendered_text(mission: String, rate_hz: f64) -> String {
    let text = mission.replace(
        "[camera]\nfov_deg = 110.0\n",
        &format!("[camera]\nfov_deg = 110.0\nmodel = \"rendered\"\nrate_hz = {rate_hz:?}\n"),
    );
    assert!(text.contains("model = \"rendered\""), "{text}");
    text + common::mission::SCRIPTED_PLANNER
}

/// `mission` seen by the rendered camera at `rate_hz`, written as `name`.
fn rendered(name: &str, mission: String, rate_hz: f64) -> PathBuf {
    let path = scratch(&format!("{name}.toml"));
    std::fs::write(&path, rendered_text(mission, rate_hz)).unwrap();
    path
}

/// The car round three sides of a block taller than the cruise altitude (the scripted case of
/// `safety.rs`: kept in view throughout), for `duration_s`, at `rate_hz`.
fn round_the_block(name: &str, rate_hz: f64, duration_s: f64) -> PathBuf {
    let track = scratch(&format!("{name}.csv"));
    let mission = common::tracks::round_the_block_mission(&track, duration_s);
    rendered(name, mission, rate_hz)
}

/// How long the garage flights last: in sight for 19 s, hidden, then out for 5 s.
const GARAGE_S: f64 = 34.0;
/// Their ticks (20 Hz).
const GARAGE_TICKS: u64 = 680;

/// The car driven east at 1.5 m/s through a 12-m building (a parking garage, as in
/// `safety.rs`): in sight for 19 s, inside it, hidden by its roof, for 8 s (long enough to be
/// lost: `lost_after_s`), then out on the far side, found again.
fn into_the_garage(name: &str, rate_hz: f64, duration_s: f64) -> PathBuf {
    let track = scratch(&format!("{name}.csv"));
    let mission = common::tracks::garage_mission(&track, duration_s, 12.0);
    rendered(name, mission, rate_hz)
}

/// The garage seen by the Rust detector at 10 Hz, with the MCAP export: flown once for the
/// suite (`flown_once`), read by the garage test and held against the Python detector's
/// flight. Its summary and run folder.
fn garage_flight() -> (serde_json::Value, PathBuf) {
    const NAME: &str = "camera-garage";
    // Written here first (the shared folder is written only under its lock), then copied.
    let track_here = scratch("garage.csv");
    let here = rendered_text(
        common::tracks::garage_mission(&track_here, GARAGE_S, 12.0),
        10.0,
    );
    let track = common::flown_once::folder(NAME).join("garage.csv");
    let text = here.replace(&*track_here.to_string_lossy(), &track.to_string_lossy());
    assert_ne!(text, here, "the track's path in the mission");
    let run = common::flown_once(NAME, &format!("--mcap\n{text}"), |folder| {
        std::fs::copy(&track_here, &track).unwrap();
        let mission = folder.join("garage.toml");
        std::fs::write(&mission, &text).unwrap();
        let (code, s, dir) = fly_into(&mission, &folder.join("run"), &[], &["--mcap"]);
        assert_eq!(code, Some(0), "{s}");
        dir
    });
    (common::summary(&run), run)
}

/// Flies `mission` in lockstep into a fresh run folder, with `args` to `oats start`; its exit
/// code, summary and folder.
fn fly(
    mission: &Path,
    name: &str,
    env: &[(&str, &str)],
    args: &[&str],
) -> (Option<i32>, serde_json::Value, PathBuf) {
    fly_into(mission, &scratch(name), env, args)
}

/// [`fly`] into the run folder `out`.
fn fly_into(
    mission: &Path,
    out: &Path,
    env: &[(&str, &str)],
    args: &[&str],
) -> (Option<i32>, serde_json::Value, PathBuf) {
    let name = out.display();
    let output = common::oats()
        .args(["start", "--quiet", "--json", "--out"])
        .arg(out)
        .args(args)
        .arg(mission)
        .envs(env.iter().copied())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    let summary = serde_json::from_str(&stdout).unwrap_or_else(|e| {
        panic!(
            "{name}: {e}: {stdout}\n{}",
            String::from_utf8_lossy(&output.stderr)
        )
    });
    (output.status.code(), summary, out.to_path_buf())
}

/// What one frame's tick holds in the flight log.
#[derive(Default, Clone, Copy)]
struct FrameTick {
    heli: Option<Point3<f64>>,
    truth: Option<Point2<f64>>,
    /// The detector's fix and its noise figure, or `Some(None)` when it found nothing.
    observed: Option<Option<(Point2<f64>, f64)>>,
}

/// The geometric model's verdict on each frame, counted as the summary counts it: a fix within
/// three pixel footprints (the model's pixel angle at the slant range) of the truth, on the car
/// (within its length), or neither (a false positive).
#[derive(Debug, Default, PartialEq)]
struct Counted {
    frames: u64,
    model_seen: u64,
    found_within: u64,
    found_off: u64,
    missed: u64,
    occluded: u64,
    found_where_occluded: u64,
    false_positives: u64,
}

/// [`Counted`] from a run's flight log. It judges with the same geometric model
/// (`Camera::sees`) and the same bound as the launcher's verdict: held equal to the summary, it
/// checks the recorder's pairing and counting of every frame, not the model's definitions
/// (which the camera crate's and the tracker's own tests hold).
fn counted_from_the_log(run_dir: &Path, every: u64) -> FromTheLog {
    let m = MissionConfig::load(&run_dir.join("mission.toml")).unwrap();
    let world = m.world.world();
    let length = m.target.all()[0].size_m.0;
    let model = oats_tracker::camera::Camera::new(&m.camera, length);
    let log = flight_log::read(std::fs::File::open(run_dir.join("flight.log")).unwrap()).unwrap();
    let mut ticks: BTreeMap<u64, FrameTick> = BTreeMap::new();
    for r in &log.records {
        let k = r.header().tick;
        if k % every != 0 {
            continue;
        }
        let t = ticks.entry(k).or_default();
        match r {
            Record::VehicleState(s) => {
                let p = s.true_position;
                t.heli = Some(Point3::new(p.x, p.y, p.z));
            }
            Record::TargetTruth(s) => t.truth = Some(Point2::new(s.position.x, s.position.y)),
            Record::TargetObservation(o) => {
                t.observed = Some(
                    o.is_visible()
                        .then(|| (Point2::new(o.position.x, o.position.y), o.noise_std_m)),
                );
            }
            _ => {}
        }
    }
    let mut n = Counted::default();
    let mut found_within_after_hidden = 0;
    for t in ticks.values() {
        let (Some(heli), Some(truth), Some(observed)) = (t.heli, t.truth, t.observed) else {
            continue;
        };
        n.frames += 1;
        let roof = Point3::new(truth.x, truth.y, oats_tracker::camera::CAR_TOP_M);
        let bound = 3.0 * m.camera.pixel_rad() * (heli - roof).norm();
        let miss = observed.map(|(fix, _)| (fix - truth).norm());
        let within = miss.is_some_and(|d| d <= bound);
        let on_car = miss.is_some_and(|d| d <= length);
        n.false_positives += u64::from(miss.is_some() && !on_car);
        if model.sees(&world, &heli, &truth) {
            n.model_seen += 1;
            n.found_within += u64::from(within);
            found_within_after_hidden += u64::from(within && n.occluded > 0);
            n.found_off += u64::from(on_car && !within);
            n.missed += u64::from(miss.is_none());
        } else if model.in_view(&heli, &truth) {
            n.occluded += 1;
            found_within_after_hidden = 0;
            n.found_where_occluded += u64::from(on_car);
        }
    }
    FromTheLog {
        counted: n,
        records: log.records,
        found_within_after_hidden,
    }
}

/// What a flight's log says of its frames.
struct FromTheLog {
    counted: Counted,
    records: Vec<Record>,
    /// Frames found within the bound after the last one a building hid the car on.
    found_within_after_hidden: u64,
}

fn counted_in_the_summary(s: &serde_json::Value) -> Counted {
    let c = &s["camera"];
    let n = |k: &str| {
        c[k].as_u64()
            .unwrap_or_else(|| panic!("summary camera.{k}: {c}"))
    };
    Counted {
        frames: n("frames"),
        model_seen: n("model_seen"),
        found_within: n("found_within"),
        found_off: n("found_off"),
        missed: n("missed_in_frame") + n("missed_out_of_frame"),
        occluded: n("occluded"),
        found_where_occluded: n("found_where_occluded"),
        false_positives: n("false_positives"),
    }
}

/// The test: a rendered lockstep mission completes, its detections within three pixel
/// footprints of the truth on at least 95 % of the frames the geometric model saw the car in,
/// and hidden where that model has the garage's roof between camera and car.
#[test]
fn a_rendered_mission_finds_the_car_where_the_model_sees_it_and_not_in_the_garage() {
    let (s, dir) = garage_flight();
    assert_eq!(s["outcome"], "completed", "{s}");
    assert_eq!(s["camera"]["frame_every_ticks"], 2, "{s}");
    let FromTheLog {
        counted: n,
        records,
        found_within_after_hidden,
    } = counted_from_the_log(&dir, 2);
    assert_eq!(
        n,
        counted_in_the_summary(&s),
        "the log against the summary: {s}"
    );
    assert_eq!(n.frames, GARAGE_TICKS / 2, "{n:?}");
    assert!(n.model_seen >= 150, "in sight for 19 s and after: {n:?}");
    assert!(
        n.found_within * 100 >= 95 * n.model_seen,
        "found within 3 footprints on fewer than 95 % of the frames the model saw the car in: {n:?}"
    );
    assert!(n.occluded >= 40, "the car was to be in the garage: {n:?}");
    // Found again on the far side: the car out of the garage, in sight, fixed within the bound.
    assert!(
        s["reacquisitions"].as_u64().unwrap() >= 1 && found_within_after_hidden >= 10,
        "and found again ({found_within_after_hidden} frames within after the garage): {s}"
    );
    assert!(
        n.found_where_occluded * 4 <= n.occluded,
        "the frame showed the car where the roof hid it from the model: {n:?}"
    );
    assert_eq!(n.false_positives, 0, "{n:?}");
    // Between frames the detector holds its last fix, its noise figure grown.
    let observations = observations(&records);
    assert_eq!(observations.len() as u64, s["ticks"].as_u64().unwrap());
    for (k, o) in &observations {
        if k % 2 == 1 {
            let frame = &observations[&(k - 1)];
            assert_eq!(
                (o.visible, o.position),
                (frame.visible, frame.position),
                "tick {k}"
            );
            if o.is_visible() {
                assert!(o.noise_std_m > frame.noise_std_m, "tick {k}: {o:?}");
            }
        }
    }
    frames_kept_exported_and_shown(&dir, &s, 2 * 10, 0.05);
}

/// The kept frames (every `camera.record_every`-th, 10 by default: one in `every_ticks`
/// ticks), their MCAP channel as the reference Python reader sees it, and the report's
/// contact sheet.
fn frames_kept_exported_and_shown(dir: &Path, s: &serde_json::Value, every_ticks: u64, dt: f64) {
    let ticks = s["ticks"].as_u64().unwrap();
    let mut files: Vec<String> = std::fs::read_dir(dir.join("frames"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    let expected: Vec<String> = (0..ticks)
        .step_by(every_ticks as usize)
        .map(|k| format!("frame-{k:07}.jpg"))
        .collect();
    assert_eq!(files, expected);
    assert_eq!(s["camera"]["kept_frames"], expected.len() as u64, "{s}");
    assert_eq!(s["camera"]["kept_missed"], 0, "{s}");
    let bytes: u64 = files
        .iter()
        .map(|f| std::fs::metadata(dir.join("frames").join(f)).unwrap().len())
        .sum();
    assert_eq!(s["camera"]["kept_bytes"], bytes, "{s}");
    // As private as the rest of the run folder.
    use std::os::unix::fs::PermissionsExt;
    let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode(&dir.join("frames")), 0o700);
    for f in &files {
        assert_eq!(mode(&dir.join("frames").join(f)), 0o600, "{f}");
    }
    // Foxglove's image type, as another reader decodes it.
    let mcap = dir.join("flight.mcap");
    let seen = common::python::run_peer("read_images.py", &[mcap.as_os_str()]);
    let images = &seen["oats/camera_frame"];
    assert_eq!(images["schema"], "foxglove.CompressedImage", "{seen}");
    // Among the samples of their time in the file, as a reader that streams it meets them.
    let before = images["state_before"].as_array().unwrap();
    for (stamp, state) in images["stamps"]
        .as_array()
        .unwrap()
        .iter()
        .zip(before)
        .skip(1)
    {
        let (image, state) = (stamp[2].as_u64().unwrap(), state.as_u64().unwrap());
        assert!(
            state <= image && image - state <= 200_000_000,
            "an image at {image} ns after the state of {state} ns: {seen}"
        );
    }
    assert_eq!(images["schema_encoding"], "jsonschema", "{seen}");
    assert_eq!(images["message_encoding"], "json", "{seen}");
    assert_eq!(images["count"], expected.len() as u64, "{seen}");
    assert_eq!(images["formats"], serde_json::json!(["jpeg"]), "{seen}");
    assert_eq!(images["sizes"], serde_json::json!([[640, 480]]), "{seen}");
    for (i, stamp) in images["stamps"].as_array().unwrap().iter().enumerate() {
        let ns = (i as u64 * every_ticks) as f64 * dt * 1e9;
        let ns = ns.round() as u64;
        assert_eq!(
            stamp,
            &serde_json::json!([ns / 1_000_000_000, ns % 1_000_000_000, ns])
        );
    }
    // The contact sheet: six frames, each embedded, each captioned, the found ones boxed.
    let svg = std::fs::read_to_string(dir.join("camera.svg")).unwrap();
    let doc = roxmltree::Document::parse(&svg).unwrap();
    let frames: Vec<_> = doc
        .descendants()
        .filter(|n| n.attribute("class") == Some("frame"))
        .collect();
    assert_eq!(frames.len(), 6, "{svg:.300}");
    for f in &frames {
        let image = f.children().find(|n| n.has_tag_name("image")).unwrap();
        let href = image.attribute("href").unwrap();
        assert!(
            href.starts_with("data:image/jpeg;base64,/9j/"),
            "{:.60}",
            href
        );
        let caption: String = f
            .descendants()
            .filter(|n| n.is_text())
            .map(|n| n.text().unwrap())
            .collect();
        let boxed = f
            .children()
            .any(|n| n.attribute("class") == Some("detection"));
        assert_eq!(caption.contains("found,"), boxed, "{caption}");
    }
    assert!(
        frames.iter().any(|f| f
            .children()
            .any(|n| n.attribute("class") == Some("detection"))),
        "no frame of the sheet has the car boxed"
    );
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(report.contains("camera.svg"), "{report}");
}

/// `examples/python/detector.py` in the Rust detector's place (`[detector] source =
/// "external"`): it reads every frame in place as a numpy array, answers every tick, and the
/// flight is judged as the Rust detector's is, from the log, against the geometric model.
#[test]
fn a_detector_in_python_reads_the_frames_in_place_and_finds_the_car_as_the_model_sees_it() {
    let module = common::nodes::schema_module(&scratch("python-module"));
    let garage = into_the_garage("python-detector", 10.0, GARAGE_S);
    let mission = scratch("python-detector-external.toml");
    let text = std::fs::read_to_string(&garage).unwrap();
    std::fs::write(&mission, text + "\n[detector]\nsource = \"external\"\n").unwrap();
    let run_dir = scratch("python-detector-run");
    let launcher = common::nodes::start_waiting(&mission, &run_dir, &["--quiet"]);
    let node = common::nodes::example(
        "detector.py",
        &module,
        &[&run_dir.to_string_lossy()],
        "ready",
    );
    let (status, lines, err) = launcher.wait(std::time::Duration::from_secs(180));
    assert!(status.success(), "{err}");
    assert!(
        err.contains("[detector] source = \"external\""),
        "the launcher names the node's line: {err}"
    );
    let d = common::nodes::finished(node);
    let s = common::last_json(&lines);
    assert_eq!(s["outcome"], "completed", "{s}");
    assert_eq!(d["answered"], GARAGE_TICKS, "{d}");
    assert_eq!(d["first"], serde_json::json!([0]), "{d}");
    assert_eq!(d["frames"], GARAGE_TICKS / 2, "{d}");
    assert_eq!(d["read_in_place"], true, "a frame was copied: {d}");
    // In lockstep every frame's tick has its frame, and every frame is valid.
    assert_eq!(d["ticks_without_frame"], 0, "{d}");
    assert_eq!(d["rejected"], 0, "{d}");
    let FromTheLog {
        counted: n,
        records,
        found_within_after_hidden,
    } = counted_from_the_log(&run_dir, 2);
    assert_eq!(
        n,
        counted_in_the_summary(&s),
        "the log against the summary: {s}"
    );
    assert_eq!(n.frames, GARAGE_TICKS / 2, "{n:?}");
    assert!(n.model_seen >= 150, "{n:?}");
    assert!(
        n.found_within * 100 >= 95 * n.model_seen,
        "found within 3 footprints on fewer than 95 % of the frames the model saw the car in: {n:?}"
    );
    assert!(
        n.occluded >= 40 && n.found_where_occluded * 4 <= n.occluded,
        "{n:?}"
    );
    assert!(
        found_within_after_hidden >= 10,
        "found again on the garage's far side: {found_within_after_hidden} frames"
    );
    assert_eq!(n.false_positives, 0, "{n:?}");
    // Every tick answered once, in order, by the node's one publisher (no detector service ran).
    let observed: Vec<_> = records
        .iter()
        .filter_map(|r| match r {
            Record::TargetObservation(o) => Some(o.header),
            _ => None,
        })
        .collect();
    assert_eq!(
        observed.iter().map(|h| h.tick).collect::<Vec<_>>(),
        (0..GARAGE_TICKS).collect::<Vec<_>>()
    );
    assert_eq!(
        observed.iter().map(|h| h.sequence).collect::<Vec<_>>(),
        (0..GARAGE_TICKS).collect::<Vec<_>>()
    );
    // Tick by tick what the Rust detector says of the same flight (the same mission without
    // the node): the same verdicts, fixes within a millimetre, the same noise figures (the two
    // differ only in the last bits of their sums, so the flights stay together).
    let (_, rust_dir) = garage_flight();
    let theirs = observations(&records);
    let ours = observations(&counted_from_the_log(&rust_dir, 2).records);
    assert_eq!(theirs.len(), ours.len());
    for ((k, py), (_, rs)) in theirs.iter().zip(&ours) {
        assert_eq!(py.visible, rs.visible, "tick {k}: {py:?} against {rs:?}");
        let apart = (py.position.x - rs.position.x).hypot(py.position.y - rs.position.y);
        assert!(
            apart <= 1e-3,
            "tick {k}: {apart} m apart: {py:?} against {rs:?}"
        );
        assert!(
            (py.noise_std_m - rs.noise_std_m).abs() <= 1e-6,
            "tick {k}: {py:?} against {rs:?}"
        );
    }
}

/// The observations of a flight's log, by tick.
fn observations(records: &[Record]) -> BTreeMap<u64, oats_shared::wire::TargetObservation> {
    records
        .iter()
        .filter_map(|r| match r {
            Record::TargetObservation(o) => Some((o.header.tick, *o)),
            _ => None,
        })
        .collect()
}

/// `oats inspect` on a rendered mission shows the frames: their rate, their latency from the
/// tick's origin, the hop from a frame to the detector's observation of its tick; and the
/// camera and the detector among the services.
#[test]
fn the_inspector_shows_the_frame_rate_and_the_hop_to_the_detector() {
    // A minute of flight: at most ~40 ticks/s rendered, it outlasts the window by far; it is
    // interrupted once inspected.
    let mission = round_the_block("inspected", 10.0, 60.0);
    let run_dir = scratch("inspected-run");
    let launcher = common::Proc::held_at(
        20,
        &[
            "start",
            "--quiet",
            "--out",
            &run_dir.to_string_lossy(),
            &mission.to_string_lossy(),
        ],
    );
    let mesh = std::fs::read_to_string(run_dir.join("mesh.id")).unwrap();
    launcher.release();
    let (code, stdout, err) = run(&["inspect", mesh.trim(), "--once", "--json", "--window", "1"]);
    assert_eq!(code, Some(0), "{err}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let f = &v["camera_frame"];
    let rate = f["rate_hz"].as_f64().unwrap();
    // 10 Hz of simulated time: a frame every second tick, so half the ticks' rate (give or
    // take the frames at the window's edges).
    let ticks = v["topics"]["vehicle_state"]["rate_hz"].as_f64().unwrap();
    assert!(
        ticks > 0.0 && (ticks * 0.5 - 2.0..=ticks * 0.5 + 2.0).contains(&rate),
        "frames {rate} Hz at {ticks} ticks/s: {f}"
    );
    assert!(f["received"].as_u64().unwrap() > 0, "{f}");
    let latency = f["latency_from_origin_us"]["p50"].as_f64().unwrap();
    let hop = f["to_observation_us"]["p50"].as_f64().unwrap();
    assert!(latency > 0.0 && hop > 0.0, "{f}");
    assert!(
        f["latest"]["tick"].as_u64().unwrap().is_multiple_of(2),
        "a frame's tick: {f}"
    );
    for service in ["camera", "detector"] {
        assert_eq!(v["services"][service]["state"], "running", "{service}: {v}");
    }
    let (code, stdout, _) = run(&["inspect", mesh.trim(), "--once", "--window", "0.3"]);
    assert_eq!(code, Some(0));
    assert!(
        stdout
            .lines()
            .any(|l| l.trim_start().starts_with("camera_frame")
                && l.contains("to the detector's observation")),
        "{stdout}"
    );
    launcher.signal(libc::SIGINT);
    let (status, _, err) = launcher.wait(std::time::Duration::from_secs(60));
    assert_eq!(status.code(), Some(130), "interrupted: {err}");
}

/// A camera or detector killed mid-flight is restarted, replays its journal and carries on:
/// the flight is the one flown without the kill, to the digest.
#[test]
fn a_killed_camera_or_detector_changes_nothing_of_the_flight() {
    // 10 Hz: the camera killed on a frame's tick, the detector after a tick between frames.
    let mission = round_the_block("restart", 10.0, 6.0);
    let (code, clean, _) = fly(&mission, "clean", &[], &[]);
    assert_eq!(code, Some(0), "{clean}");
    // Each before and after it records a tick: the camera on frames' ticks (after: a repeated
    // truth is answered from the cached frame), the detector on a frame's tick (the frame,
    // read once, is gone: the repeated tick is answered from its journal) and between frames.
    for (service, tick) in [
        ("camera", "58"),
        ("camera", "58:after"),
        ("detector", "60"),
        ("detector", "83:after"),
    ] {
        let fault = format!("{service}@{tick}");
        let (code, s, _) = fly(&mission, service, &[("OATS_FAULT_KILL", &fault)], &[]);
        assert_eq!(code, Some(0), "{fault}: {s}");
        assert_eq!(s["restarts"][service], 1, "{fault}: {s}");
        assert_eq!(s["digest"], clean["digest"], "{fault}: {s}");
        let counts = |s: &serde_json::Value| {
            let mut c = s["camera"].clone();
            c.as_object_mut().unwrap().remove("kept_bytes");
            c
        };
        assert_eq!(counts(&s), counts(&clean), "{fault}");
    }
}

/// A rendered camera where it cannot fly is refused before anything starts, with its field.
#[test]
fn a_rendered_camera_that_cannot_fly_is_refused_with_its_field() {
    let base = round_the_block("refused", 10.0, 5.0);
    let text = std::fs::read_to_string(&base).unwrap();
    for (edit, field) in [
        (
            text.replace("rate_hz = 10.0", "rate_hz = 15.0"),
            "camera.rate_hz",
        ),
        (
            text.replace("rate_hz = 10.0", "rate_hz = 10.0\npixels = 320.0"),
            "camera.pixels",
        ),
        (
            format!("{text}\n[tracker]\nsource = \"external\"\n"),
            "camera.model",
        ),
        (
            format!(
                "{}\n[detector]\nsource = \"external\"\n",
                text.replace("model = \"rendered\"", "model = \"geometric\"")
            ),
            "detector.source",
        ),
    ] {
        let path = scratch("refused-edit.toml");
        std::fs::write(&path, &edit).unwrap();
        let (code, _, err) = run(&["start", "--quiet", &path.to_string_lossy()]);
        assert_eq!(code, Some(2), "{field}: {err}");
        assert!(err.contains(field), "{field}: {err}");
    }
}
