//! `oats list` and `oats inspect` against real running missions.

use crate::common;

use crate::common::{run, summary, tick_of, Proc};
use std::path::PathBuf;
use std::time::Duration;

const DONE: Duration = Duration::from_secs(120);

fn scratch(name: &str) -> PathBuf {
    common::scratch("inspect-test", name)
}

fn long_mission(seconds: u32) -> String {
    common::mission()
        .duration(seconds.into())
        .write(scratch(&format!("long-{seconds}.toml")))
        .to_string_lossy()
        .into_owned()
}

/// A long mission at real-time speed, once its first ticks are flown: its run folder and
/// launcher.
fn flying_in_real_time(name: &str) -> (PathBuf, Proc) {
    let dir = scratch(name);
    let mut launcher = Proc::start(&[
        "start",
        &long_mission(3000),
        "--speed",
        "1",
        "--out",
        &dir.to_string_lossy(),
    ]);
    launcher.wait_for("tick 20", DONE, |l| tick_of(l).is_some_and(|t| t >= 20));
    (dir, launcher)
}

#[test]
fn an_attached_inspector_sees_every_topic_and_changes_nothing() {
    // Held while the echo attaches; then long enough (30,000 ticks, 2 s even at 15,000
    // ticks/s) for the snapshot's half-second window while it flies.
    let mission = long_mission(1500);
    let (plain, watched) = (scratch("plain"), scratch("watched"));
    let (code, _, err) = run(&[
        "start",
        &mission,
        "--quiet",
        "--out",
        &plain.to_string_lossy(),
    ]);
    assert_eq!(code, Some(0), "{err}");
    // Held at tick 500 while the echo attaches (a lockstep mission does not wait for it).
    let launcher = Proc::held_at(
        500,
        &[
            "start",
            &mission,
            "--quiet",
            "--out",
            &watched.to_string_lossy(),
        ],
    );
    let mesh = std::fs::read_to_string(watched.join("mesh.id")).unwrap();
    let mesh = mesh.trim();
    let (code, stdout, err) = run(&["list", "--json"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(stdout.contains(mesh), "{stdout}");
    // echo prints samples of the named topic: attached (its heartbeat heard) before the
    // mission goes on.
    let mut echo = Proc::start(&["inspect", mesh, "echo", "afcs_command"]);
    common::eventually("the echo attached", Duration::from_secs(30), || {
        let (_, stdout, _) = run(&["inspect", mesh, "--once", "--json", "--window", "0.1"]);
        let v: serde_json::Value = serde_json::from_str(&stdout).unwrap_or_default();
        (v["services"]["probe"]["pid"].as_i64() == Some(echo.pid() as i64)).then_some(())
    });
    launcher.release();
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
        assert!(!v[key].is_null(), "missing {key}: {v}");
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
        if topic != "vehicle_state" {
            // A hop is part of the latency from the origin.
            let hop = t["hop_us"]["p50"].as_f64().expect("a hop measured");
            let p99 = t["latency_from_origin_us"]["p99"].as_f64().unwrap();
            assert!((0.0..=p99).contains(&hop), "{topic}: hop {hop} µs, {t}");
        }
    }
    assert!(
        v.as_object().unwrap().contains_key("camera_frame") && v["camera_frame"].is_null(),
        "a geometric mission has no frames to show: {v}"
    );
    for s in ["plant", "tracker", "predictor", "planner", "afcs-bridge"] {
        assert_eq!(
            v["services"][s]["state"], "running",
            "{s}: {}",
            v["services"]
        );
    }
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
    // A mesh that ends while the echo is attached (interrupted: long enough that it cannot end
    // by itself before a slow echo attaches).
    let dir = scratch("dying");
    let mut launcher = Proc::start(&[
        "start",
        &long_mission(30000),
        "--out",
        &dir.to_string_lossy(),
    ]);
    launcher.wait_for("tick 200", DONE, |l| tick_of(l).is_some_and(|t| t >= 200));
    let mesh = std::fs::read_to_string(dir.join("mesh.id")).unwrap();
    let mut echo = Proc::start(&["inspect", mesh.trim(), "echo", "vehicle_state"]);
    echo.wait_for("a VehicleState", Duration::from_secs(20), |l| {
        l.starts_with("VehicleState {")
    });
    // A snapshot whose window outlives the mesh: what it saw until the end, and says so.
    let mut snapshot = Proc::start(&["inspect", mesh.trim(), "--once", "--window", "600"]);
    snapshot.wait_for("the snapshot's window open", Duration::from_secs(20), |l| {
        l.starts_with("watching mesh")
    });
    launcher.signal(libc::SIGINT);
    let (status, _, _) = launcher.wait(DONE);
    assert_eq!(status.code(), Some(130));
    let (status, _, stderr) = echo.wait(Duration::from_secs(20));
    assert_eq!(status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("ended"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    let (status, lines, stderr) = snapshot.wait(Duration::from_secs(20));
    assert_eq!(status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("ended while attached") && stderr.contains("s into the 600 s window"),
        "{stderr}"
    );
    // Its table, with the rate it saw: `  vehicle_state   123.4 Hz  latency …`.
    let row = lines
        .iter()
        .find(|l| l.trim_start().starts_with("vehicle_state "))
        .unwrap_or_else(|| panic!("no vehicle_state row: {lines:?}"));
    let hz: f64 = row.split_whitespace().nth(1).unwrap().parse().unwrap();
    assert!(hz > 0.0, "{row}");
    let id = oats_shared::MeshId::new(mesh.trim()).unwrap();
    id.remove_files();
    assert!(id.files().is_empty());
}

/// The interactive view, in a real pseudo-terminal: it draws the topics, ↓ moves to the next
/// topic's fields, q quits with exit 0 and the terminal restored.
#[test]
fn the_interactive_view_draws_moves_and_quits_in_a_terminal() {
    use std::io::{Read, Write};
    use std::os::fd::{FromRawFd, OwnedFd};
    let (dir, launcher) = flying_in_real_time("tui");
    let mesh = std::fs::read_to_string(dir.join("mesh.id")).unwrap();
    let (mut master, mut slave) = (0, 0);
    let size = libc::winsize {
        ws_row: 40,
        ws_col: 110,
        ws_xpixel: 0,
        ws_ypixel: 0,
    };
    // SAFETY: openpty writes two new descriptors into the integers it is given.
    let rc = unsafe {
        libc::openpty(
            &mut master,
            &mut slave,
            std::ptr::null_mut(),
            std::ptr::null(),
            &size,
        )
    };
    assert_eq!(rc, 0, "openpty: {}", std::io::Error::last_os_error());
    // SAFETY: both descriptors are fresh and owned here alone.
    let (master, slave) = unsafe { (OwnedFd::from_raw_fd(master), OwnedFd::from_raw_fd(slave)) };
    let mut cmd = common::oats();
    cmd.args(["inspect", mesh.trim()])
        .stdin(slave.try_clone().unwrap())
        .stdout(slave.try_clone().unwrap())
        .stderr(slave);
    let view = Proc::spawn_as_is(cmd);
    let mut input = std::fs::File::from(master.try_clone().unwrap());
    let (tx, rx) = std::sync::mpsc::channel::<Vec<u8>>();
    std::thread::spawn(move || {
        let mut out = std::fs::File::from(master);
        let mut buf = [0u8; 4096];
        // Ends with EIO once the view exits and the terminal's last user is gone.
        while let Ok(n) = out.read(&mut buf) {
            if n == 0 || tx.send(buf[..n].to_vec()).is_err() {
                break;
            }
        }
    });
    let mut screen = String::new();
    let wait_for = |what: &str, screen: &mut String| {
        let until = std::time::Instant::now() + Duration::from_secs(20);
        while !screen.contains(what) {
            let left = until
                .checked_duration_since(std::time::Instant::now())
                .unwrap_or_else(|| panic!("no {what:?} on the screen: {screen:?}"));
            if let Ok(bytes) = rx.recv_timeout(left) {
                screen.push_str(&String::from_utf8_lossy(&bytes));
            }
        }
    };
    wait_for("vehicle_state", &mut screen);
    wait_for("afcs-bridge", &mut screen);
    // The first topic of the chain (vehicle_state) is selected — drawn in reverse video, its
    // fields shown — until ↓ selects the next one (target_observation).
    const REVERSE: &str = "\x1b[7m";
    wait_for(&format!("{REVERSE}vehicle_state"), &mut screen);
    wait_for("sim_time_s", &mut screen);
    assert!(
        !screen.contains(&format!("{REVERSE}target_observation")),
        "{screen:?}"
    );
    input.write_all(b"\x1b[B").unwrap();
    wait_for(&format!("{REVERSE}target_observation"), &mut screen);
    input.write_all(b"q").unwrap();
    // (A view that q did not quit fails here, and the guard ends it.)
    let (status, _, _) = view.wait(Duration::from_secs(10));
    assert_eq!(status.code(), Some(0));
    launcher.signal(libc::SIGINT);
    let (status, _, _) = launcher.wait(DONE);
    assert_eq!(status.code(), Some(130));
}

/// iceoryx2's own tools find a mission's mesh from its run folder: `iox2` reads
/// `./config/iceoryx2.toml`; here the same library calls it makes list the mission's services
/// and nodes through that file.
#[test]
fn stock_iceoryx2_tooling_sees_the_mesh_through_the_run_folder_config() {
    use iceoryx2::config::Config;
    use iceoryx2::prelude::*;
    let (dir, launcher) = flying_in_real_time("iox2");
    let file = dir.join("config/iceoryx2.toml");
    let path = FilePath::new(file.to_string_lossy().as_bytes()).unwrap();
    let config = Config::from_file(&path).unwrap();
    let mut services = Vec::new();
    ipc::Service::list(&config, |s| {
        services.push(s.static_details.name().to_string());
        CallbackProgression::Continue
    })
    .unwrap();
    for topic in ["vehicle_state", "target_estimate", "afcs_command"] {
        assert!(
            services.iter().any(|s| s.contains(topic)),
            "{topic} not in {services:?}"
        );
    }
    let mut nodes = 0;
    Node::<ipc::Service>::list(&config, |n| {
        if let NodeState::Alive(_) = n {
            nodes += 1;
        }
        CallbackProgression::Continue
    })
    .unwrap();
    assert!(nodes >= 6, "{nodes} live nodes");
    launcher.signal(libc::SIGINT);
    let (status, _, _) = launcher.wait(DONE);
    assert_eq!(status.code(), Some(130));
}

#[test]
fn the_inspector_bench_compares_alone_and_watched_runs() {
    let v = common::run_json(&[
        "bench",
        "inspect",
        "--pairs",
        "1",
        "--duration",
        // 24,000 ticks: a second or more of wall time even at 15,000 ticks/s, so the
        // inspector sees the mission fly; a run faster than the one alone ends inside the
        // window, and the rate is over the part of it the run flew.
        "1200",
        "--json",
    ]);
    assert_eq!(v["digests_equal"], true, "{v}");
    for figure in ["ticks_per_s", "cpu_us_per_tick"] {
        let f = &v[figure];
        assert!(f["alone_median"].as_f64().unwrap() > 0.0, "{v}");
        assert!(f["watched_median"].as_f64().unwrap() > 0.0, "{v}");
        assert!(f["median_pair_difference_pct"].as_f64().is_some(), "{v}");
    }
    // The inspector attached to the watched run and measured its rate.
    assert_eq!(v["inspector_attached"], 1, "{v}");
    let hz = v["inspector_vehicle_state_hz"][0]
        .as_f64()
        .unwrap_or_else(|| panic!("the inspector measured no rate: {v}"));
    assert!(hz > 0.0, "{v}");
    let (code, _, err) = run(&["bench", "inspect", "--pairs", "0"]);
    assert_eq!(code, Some(2), "{err}");
}

#[test]
fn the_mission_bench_compares_a_baseline_binary_with_this_one() {
    // This very binary as its own baseline: the figures are there, the digests equal.
    let exe = env!("CARGO_BIN_EXE_oats");
    let v = common::run_json(&[
        "bench",
        "mission",
        "--baseline",
        exe,
        "--pairs",
        "2",
        "--duration",
        "120",
        "--realtime",
        "1",
        "--json",
    ]);
    assert_eq!(v["digests_equal"], true, "{v}");
    for figure in [
        "lockstep_ticks_per_s",
        "lockstep_cpu_us_per_tick",
        "realtime_end_to_end_p50_us",
        "realtime_end_to_end_p99_us",
    ] {
        let f = &v[figure];
        assert!(
            f["baseline_median"].as_f64().unwrap() > 0.0,
            "{figure}: {v}"
        );
        assert!(f["this_median"].as_f64().unwrap() > 0.0, "{figure}: {v}");
        assert_eq!(f["pair_difference_pct"].as_array().unwrap().len(), 2, "{v}");
        assert!(f["mean_pair_difference_ci95_pct"].as_f64().is_some(), "{v}");
    }
    let (code, _, err) = run(&["bench", "mission", "--baseline", "/no/such/oats"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--baseline /no/such/oats"), "{err}");
}

#[test]
fn the_mission_bench_compares_two_settings_flown_by_one_binary() {
    // Polling ahead is a real-time setting: the lockstep flights of both missions are the
    // same flight, so their digests are equal.
    let default =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/default-mission.toml");
    let polled = common::mission()
        .add("timing", "poll_ahead_us", "200")
        .write(scratch("poll-ahead.toml"));
    let v = common::run_json(&[
        "bench",
        "mission",
        &polled.to_string_lossy(),
        "--baseline-mission",
        &default.to_string_lossy(),
        "--pairs",
        "1",
        "--duration",
        "60",
        "--realtime",
        "1",
        "--json",
    ]);
    assert_eq!(v["digests_equal"], true, "{v}");
    assert!(
        v["baseline_mission"]
            .as_str()
            .unwrap()
            .ends_with("default-mission.toml"),
        "{v}"
    );
    assert!(
        v["realtime_end_to_end_p50_us"]["this_median"]
            .as_f64()
            .unwrap()
            > 0.0,
        "{v}"
    );
    let (code, _, err) = run(&["bench", "mission", "--baseline-mission", "/no/such.toml"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--baseline-mission /no/such.toml"), "{err}");
}

/// A service that dies is shown restarting, then running again under a new pid with its
/// restart counted.
#[test]
fn the_inspector_shows_a_restarted_service_and_counts_it() {
    let (dir, launcher) = flying_in_real_time("restart");
    let mesh = std::fs::read_to_string(dir.join("mesh.id")).unwrap();
    let snapshot = || {
        common::run_json(&[
            "inspect",
            mesh.trim(),
            "--once",
            "--json",
            "--window",
            "0.3",
        ])
    };
    let before = snapshot()["services"]["tracker"].clone();
    assert_eq!(before["restarts"], 0, "{before}");
    let pid = before["pid"].as_i64().unwrap() as i32;
    // SAFETY: the tracker this test's launcher started (its pid read from its heartbeat).
    unsafe { libc::kill(pid, libc::SIGKILL) };
    let until = std::time::Instant::now() + Duration::from_secs(30);
    loop {
        let now = snapshot()["services"]["tracker"].clone();
        if now["restarts"] == 1 && now["state"] == "running" && now["pid"] != before["pid"] {
            break;
        }
        assert!(std::time::Instant::now() < until, "no restart seen: {now}");
    }
    launcher.signal(libc::SIGINT);
    let (status, _, _) = launcher.wait(DONE);
    assert_eq!(status.code(), Some(130));
}
