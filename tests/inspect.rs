//! `oats list` and `oats inspect` against real running missions.

mod common;

use common::{run, tick_of, Proc};
use std::path::{Path, PathBuf};
use std::time::Duration;

const DONE: Duration = Duration::from_secs(120);

fn scratch(name: &str) -> PathBuf {
    common::scratch("inspect-test", name)
}

fn long_mission(seconds: u32) -> String {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/default-mission.toml"),
    )
    .unwrap();
    let path = scratch(&format!("long-{seconds}.toml"));
    std::fs::write(
        &path,
        text.replace("duration_s = 120.0", &format!("duration_s = {seconds}.0")),
    )
    .unwrap();
    path.to_string_lossy().into_owned()
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn an_attached_inspector_sees_every_topic_and_changes_nothing() {
    let mission = long_mission(300);
    let (plain, watched) = (scratch("plain"), scratch("watched"));
    let (code, _, err) = run(&[
        "start",
        &mission,
        "--quiet",
        "--out",
        &plain.to_string_lossy(),
    ]);
    assert_eq!(code, Some(0), "{err}");
    let mut launcher = Proc::start(&["start", &mission, "--out", &watched.to_string_lossy()]);
    launcher.wait_for("tick 500", DONE, |l| tick_of(l).is_some_and(|t| t >= 500));
    let mesh = std::fs::read_to_string(watched.join("mesh.id")).unwrap();
    let mesh = mesh.trim();
    let (code, stdout, err) = run(&["list", "--json"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(stdout.contains(mesh), "{stdout}");
    let (code, stdout, err) = run(&["inspect", mesh, "--once", "--json", "--window", "0.5"]);
    assert_eq!(code, Some(0), "{err}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    for key in [
        "mesh",
        "mission",
        "launcher_pid",
        "uptime_s",
        "run_dir",
        "topics",
        "services",
    ] {
        assert!(v.get(key).is_some(), "missing {key}: {v}");
    }
    for topic in [
        "vehicle_state",
        "target_observation",
        "target_estimate",
        "planner_setpoint",
        "afcs_command",
    ] {
        let t = &v["topics"][topic];
        assert!(t["rate_hz"].as_f64().unwrap() > 0.0, "{topic}: {t}");
        let p50 = t["latency_from_origin_us"]["p50"].as_f64().unwrap();
        assert!(
            (0.0..1e6).contains(&p50),
            "{topic}: implausible latency {p50}"
        );
        assert!(t["latest"]["tick"].as_u64().is_some(), "{topic}: {t}");
    }
    for s in ["plant", "tracker", "predictor", "planner", "afcs-bridge"] {
        assert_eq!(
            v["services"][s]["state"], "running",
            "{s}: {}",
            v["services"]
        );
    }
    // echo prints samples of the named topic.
    let mut echo = Proc::start(&["inspect", mesh, "echo", "afcs_command"]);
    echo.wait_for("an AfcsCommand", Duration::from_secs(20), |l| {
        l.starts_with("AfcsCommand {")
    });
    drop(echo);
    let (status, _, stderr) = launcher.wait(DONE);
    assert_eq!(status.code(), Some(0), "{stderr}");
    assert_eq!(
        summary(&watched)["digest"],
        summary(&plain)["digest"],
        "watching changed the flight"
    );
}

#[test]
fn inspecting_nothing_or_a_dying_mesh_says_so() {
    let (code, _, stderr) = run(&["inspect", "no-such-mesh", "--once"]);
    assert_eq!(code, Some(1));
    assert!(
        stderr.contains("no mesh \"no-such-mesh\" is running"),
        "{stderr}"
    );
    let (code, _, stderr) = run(&["inspect", "no-such-mesh", "echo", "vehicle_state"]);
    assert_eq!(code, Some(1), "{stderr}");
    // A mesh that ends while the echo is attached.
    let dir = scratch("dying");
    let mut launcher = Proc::start(&[
        "start",
        &long_mission(3000),
        "--out",
        &dir.to_string_lossy(),
    ]);
    launcher.wait_for("tick 200", DONE, |l| tick_of(l).is_some_and(|t| t >= 200));
    let mesh = std::fs::read_to_string(dir.join("mesh.id")).unwrap();
    let mut echo = Proc::start(&["inspect", mesh.trim(), "echo", "vehicle_state"]);
    echo.wait_for("a VehicleState", Duration::from_secs(20), |l| {
        l.starts_with("VehicleState {")
    });
    launcher.signal(libc::SIGINT);
    let (status, _, _) = launcher.wait(DONE);
    assert_eq!(status.code(), Some(130));
    let (status, _, stderr) = echo.wait(Duration::from_secs(20));
    assert_eq!(status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("ended"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    let id = oats_shared::MeshId::new(mesh.trim()).unwrap();
    id.remove_files();
    assert!(id.files().is_empty());
}
