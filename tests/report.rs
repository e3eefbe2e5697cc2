//! `oats report` and `oats replay` on real run folders.

use crate::common;

use crate::common::{run, run_json, Proc};
use std::path::PathBuf;
use std::time::Duration;

fn scratch(name: &str) -> PathBuf {
    common::scratch("report-test", name)
}

/// The elements of `doc` of class `c`.
fn of_class<'a>(
    doc: &'a roxmltree::Document<'a>,
    c: &'a str,
) -> impl Iterator<Item = roxmltree::Node<'a, 'a>> + 'a {
    doc.descendants()
        .filter(move |n| n.attribute("class") == Some(c))
}

/// Points of a polyline.
fn points(n: &roxmltree::Node<'_, '_>) -> usize {
    n.attribute("points")
        .unwrap_or("")
        .split_whitespace()
        .count()
}

/// `text` parsed as SVG: an `<svg>` root with a frame, ticks on both axes, and a legend that
/// names each of `series`, each drawn with points (a `polyline` of that `data-name`, or of
/// that class on the map).
fn chart(name: &str, text: &str, series: &[&str]) {
    let doc = roxmltree::Document::parse(text).unwrap_or_else(|e| panic!("{name}: not XML: {e}"));
    assert_eq!(doc.root_element().tag_name().name(), "svg", "{name}");
    assert_eq!(of_class(&doc, "frame").count(), 1, "{name}: one frame");
    assert!(
        of_class(&doc, "tick").count() >= 6,
        "{name}: ticks on both axes"
    );
    let legend: Vec<&str> = of_class(&doc, "legend")
        .next()
        .unwrap_or_else(|| panic!("{name}: no legend"))
        .descendants()
        .filter_map(|n| n.text())
        .collect();
    for s in series {
        assert!(
            legend.iter().any(|l| l.contains(s)),
            "{name}: the legend {legend:?} does not name {s}"
        );
        let line = doc
            .descendants()
            .filter(|n| n.tag_name().name() == "polyline")
            .find(|n| n.attribute("data-name") == Some(s) || n.attribute("class") == Some(s))
            .unwrap_or_else(|| panic!("{name}: no series {s}"));
        assert!(
            points(&line) >= 2,
            "{name}: {s} has {} points",
            points(&line)
        );
    }
}

/// A mission whose target drives through a low building (a car park) twice: hidden while
/// inside, whatever the helicopter does, so its tracking chart has bands to shade.
fn car_park_flight() -> PathBuf {
    let track = scratch("car-park.csv");
    let mut csv = String::from("t,x,y\n");
    // East along y = 0 at 2 m/s through the building (x from -3 to 3), back west after 15 s.
    for i in 0..=600 {
        let t = i as f64 * 0.05;
        let x = if t < 15.0 {
            -15.0 + 2.0 * t
        } else {
            15.0 - 2.0 * (t - 15.0)
        };
        csv.push_str(&format!("{t:.2},{x:.4},0.0\n"));
    }
    std::fs::write(&track, csv).unwrap();
    let mission = scratch("car-park.toml");
    std::fs::write(
        &mission,
        common::Replay {
            name: "car-park",
            duration_s: 30.0,
            seed: 2,
            start: [-20.0, -5.0, 10.0],
            speed_mps: 2.0,
            plant: "",
            rest: "[[world.obstacle]]
center = [0.0, 0.0]
size = [6.0, 8.0]
height = 4.0
",
        }
        .toml(&track),
    )
    .unwrap();
    let dir = scratch("car-park-run");
    let (d, m) = (dir.to_string_lossy(), mission.to_string_lossy());
    let (code, _, stderr) = run(&["start", "--out", &d, &m]);
    // Each spell in the building is 3 s, shorter than `lost_after_s`: the flight completes.
    assert_eq!(code, Some(0), "{stderr}");
    assert_eq!(common::summary(&dir)["outcome"], "completed");
    dir
}

#[test]
fn the_tracking_chart_shades_each_span_the_target_was_hidden() {
    let dir = car_park_flight();
    let tracking = std::fs::read_to_string(dir.join("tracking.svg")).unwrap();
    chart("tracking.svg", &tracking, &["distance"]);
    let summary = common::summary(&dir);
    let occlusions = summary["occlusions"].as_u64().unwrap();
    assert!(
        occlusions >= 2,
        "in and out of the building twice: {summary}"
    );
    // Each span shaded, under its distance line, and the legend says what the shade is.
    assert_eq!(
        tracking.matches(r#"class="band""#).count() as u64,
        occlusions,
        "a band per occlusion"
    );
    assert!(tracking.find(r#"class="band""#) < tracking.find(r#"class="series""#));
    assert!(
        tracking.contains(">target hidden<"),
        "the legend names the bands"
    );
}

#[test]
fn start_writes_the_report_and_each_plot_shows_the_flight() {
    let dir = common::default_flight();
    let read =
        |f: &str| std::fs::read_to_string(dir.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
    chart(
        "altitude.svg",
        &read("altitude.svg"),
        &["altitude", "boxes below"],
    );
    chart("tracking.svg", &read("tracking.svg"), &["distance"]);
    chart("errors.svg", &read("errors.svg"), &["E2d", "E4d", "E6d"]);
    chart(
        "latency.svg",
        &read("latency.svg"),
        &["predictor", "planner", "end to end"],
    );
    // The map's lines are named by class; its legend by what they show.
    let map_svg = read("map.svg");
    chart("map.svg", &map_svg, &[]);
    let doc = roxmltree::Document::parse(&map_svg).unwrap();
    for (class, legend) in [
        ("path PPB", "helicopter, PPB"),
        ("target", "target (truth)"),
        ("estimate", "estimate"),
    ] {
        let line = of_class(&doc, class)
            .next()
            .unwrap_or_else(|| panic!("map.svg: no {class}"));
        assert!(
            points(&line) > 100,
            "map.svg: {class}: {} points",
            points(&line)
        );
        assert!(
            map_svg.contains(&format!(">{legend}<")),
            "map.svg: legend lacks {legend}"
        );
    }
    let map = std::fs::read_to_string(dir.join("map.svg")).unwrap();
    assert_eq!(
        map.matches(r#"class="obstacle""#).count(),
        7,
        "the six buildings and the power line"
    );
    assert!(map.contains(r#"class="path PPB""#) && map.contains(r#"class="target""#));
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(
        md.contains("![map.svg](map.svg)") && md.contains("| outcome | completed |"),
        "{md}"
    );
    assert!(!md.contains("truncated"));
    // Tables of the summary are flattened, numbers shown at a readable precision.
    assert!(md.contains("| latency.end_to_end | {p50_us: "), "{md}");
    assert!(md.contains("| restarts.planner | 0 |"), "{md}");
}

#[test]
fn a_truncated_flight_log_still_reports_and_says_so() {
    let dir = scratch("truncated");
    common::copy_run(common::default_flight(), &dir);
    let log = dir.join("flight.log");
    let bytes = std::fs::read(&log).unwrap();
    let end_mark = oats_shared::flight_log::END.len();
    assert!(
        bytes.ends_with(&oats_shared::flight_log::END),
        "a closed log ends with its mark"
    );
    // Cut a third of the way from its end (inside a record or between two: either is cut off).
    std::fs::write(&log, &bytes[..bytes.len() * 2 / 3 + 7]).unwrap();
    let (code, _, err) = run(&["report", &dir.to_string_lossy()]);
    assert_eq!(code, Some(0), "{err}");
    assert!(std::fs::read_to_string(dir.join("report.md"))
        .unwrap()
        .contains("truncated"));
    let (code, stdout, stderr) = run(&["replay", &log.to_string_lossy(), "--check"]);
    assert_eq!(code, Some(1), "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["truncated"], true);
    assert!(v["records"].as_u64().unwrap() > 1000);
    // Inside the last record (past a sync marker, if one follows it): a torn end. The check
    // fails it, saying how much of it is good.
    let records = &bytes[..bytes.len() - end_mark];
    let records = records
        .strip_suffix(&oats_shared::flight_log::SYNC)
        .unwrap_or(records);
    std::fs::write(&log, &records[..records.len() - 3]).unwrap();
    let (code, stdout, stderr) = run(&["replay", &log.to_string_lossy(), "--check"]);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains("good records; the log ends inside a record"),
        "{stderr}"
    );
    let torn: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(
        (&torn["truncated"], &torn["unclosed"], &torn["ending"]),
        (&true.into(), &false.into(), &"torn_record".into())
    );
    // Every record but no end mark (a crash right after a flush): cut off all the same.
    std::fs::write(&log, &bytes[..bytes.len() - end_mark]).unwrap();
    let (code, stdout, stderr) = run(&["replay", &log.to_string_lossy(), "--check"]);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(stderr.contains("without its end mark"), "{stderr}");
    let unclosed: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(unclosed["unclosed"], true);
    assert_eq!(unclosed["records"], torn["records"].as_u64().unwrap() + 1);
    // Cut inside the end mark (the recorder was closing it): every record whole, and said so,
    // not called a torn record.
    std::fs::write(&log, &bytes[..bytes.len() - 3]).unwrap();
    let (code, stdout, stderr) = run(&["replay", &log.to_string_lossy(), "--check"]);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains("ends inside its end mark: every record is whole"),
        "{stderr}"
    );
    let torn_mark: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(torn_mark["ending"], "torn_end_mark");
    assert_eq!(torn_mark["records"], unclosed["records"]);
    // The report says so too, in the same words, and does not call it truncated.
    let (code, _, err) = run(&["report", &dir.to_string_lossy()]);
    assert_eq!(code, Some(0), "{err}");
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(
        md.contains("was not closed whole") && md.contains("every record is whole"),
        "{md}"
    );
    assert!(!md.contains("truncated"), "{md}");
    let (code, _, stderr) = run(&["replay", "/nonexistent/flight.log", "--check"]);
    assert_eq!(code, Some(2), "{stderr}");
}

#[test]
fn a_replayed_log_gives_the_logged_sample_sequence() {
    let dir = common::default_flight();
    let log = dir.join("flight.log");
    let check = run_json(&["replay", &log.to_string_lossy(), "--check"]);
    let states = check["topics"]["vehicle_state"].as_u64().unwrap();
    let mesh = oats_shared::MeshId::unique("t-replay");
    let count = states.to_string();
    let mut sub = Proc::start(&[
        "probe",
        "subscribe",
        "--mesh",
        mesh.as_str(),
        "--count",
        &count,
    ]);
    sub.expect_line("ready", Duration::from_secs(20));
    let started = std::time::Instant::now();
    let out = run_json(&[
        "replay",
        &log.to_string_lossy(),
        "--mesh",
        mesh.as_str(),
        "--wait-for-readers",
        "1",
        "--speed",
        "40",
    ]);
    assert_eq!(out["published"], check["records"]);
    // At 40 times the logged pace: the flight's simulated time over 40, at least (a replay
    // that ignored --speed would be done in a blink).
    let sim_s = check["last_tick"].as_f64().unwrap() * check["dt_s"].as_f64().unwrap();
    let took = started.elapsed().as_secs_f64();
    assert!(
        took >= 0.95 * sim_s / 40.0,
        "replayed {sim_s} s at 40x in {took} s"
    );
    let (status, lines, err) = sub.wait(Duration::from_secs(60));
    assert!(status.success(), "{err}");
    let r = common::last_json(&lines);
    assert_eq!(r["received"].as_u64(), Some(states), "{r}");
    assert_eq!(r["first_tick"], 0);
    assert_eq!(r["last_tick"], check["last_tick"]);
    assert_eq!(r["in_order"], true);
    assert_eq!(r["dropped"], 0);
    mesh.remove_files();
    assert!(mesh.files().is_empty());
}

#[test]
fn the_mcap_export_is_read_by_the_reference_python_reader() {
    let dir = scratch("mcap");
    let (code, _, stderr) = run(&[
        "start",
        "--quiet",
        "--mcap",
        "--out",
        &dir.to_string_lossy(),
    ]);
    assert_eq!(code, Some(0), "{stderr}");
    let log = oats_shared::flight_log::read(std::fs::File::open(dir.join("flight.log")).unwrap())
        .unwrap();
    let mut counts: std::collections::BTreeMap<&str, u64> = Default::default();
    let mut first: std::collections::BTreeMap<&str, oats_shared::flight_log::Record> =
        Default::default();
    for r in &log.records {
        let name = r.topic().service_name();
        *counts.entry(name).or_default() += 1;
        first.entry(name).or_insert(*r);
    }
    let mcap = dir.join("flight.mcap");
    let seen = common::python::run_peer("read_mcap.py", &[mcap.as_os_str()]);
    for (topic, n) in &counts {
        let channel = &seen[*topic];
        assert_eq!(channel["count"], *n, "{topic}: {channel}");
        assert_eq!(channel["message_encoding"], "json");
        assert_eq!(channel["schema_encoding"], "jsonschema");
        // One field per topic, as the other reader decoded it, equal to ours.
        let ours = serde_json::to_value(first[topic]).unwrap();
        assert_eq!(channel["first"]["header"], ours["header"], "{topic}");
        let field = match *topic {
            "oats/vehicle_state" => "gps_position",
            "oats/target_observation" => "noise_std_m",
            "oats/target_truth" => "position",
            "oats/target_estimate" => "running_error",
            "oats/planner_setpoint" => "goal",
            "oats/afcs_command" => "velocity",
            "oats/heartbeat" => "pid",
            other => panic!("a topic this test does not know: {other}"),
        };
        assert_eq!(channel["first"][field], ours[field], "{topic}.{field}");
        let sim_ns = (first[topic].header().sim_time_s * 1e9).round() as u64;
        assert_eq!(
            channel["first_log_time"], sim_ns,
            "{topic}: log time is simulated time"
        );
    }
    assert_eq!(seen["_statistics_messages"], log.records.len() as u64);
}
