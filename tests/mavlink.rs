//! The AFCS bridge flying an autopilot over MAVLink 2, real UDP on 127.0.0.1: the autopilot is
//! a PX4-like peer written with pymavlink (`tests/peers/px4_peer.py`, pinned in
//! `tests/peers/requirements.txt`), which checks every frame the bridge sends.

use crate::common;

use crate::common::{summary, Proc};

use std::path::{Path, PathBuf};
use std::time::Duration;

fn scratch(name: &str) -> PathBuf {
    common::scratch("mavlink-test", name)
}

/// A UDP port free now on 127.0.0.1 (each test its own, so parallel tests never collide).
fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// The default mission in real time, its AFCS bridge on MAVLink at `port`.
fn mavlink_mission(name: &str, port: u16) -> PathBuf {
    mavlink_mission_to(name, port, "px4")
}

/// The default mission in real time, its AFCS bridge on MAVLink at `port` to `autopilot`.
fn mavlink_mission_to(name: &str, port: u16, autopilot: &str) -> PathBuf {
    mavlink_mission_with(name, port, autopilot, "")
}

/// The default mission in real time, its AFCS bridge on MAVLink at `port` to `autopilot`,
/// with `afcs` (more lines of the `[afcs]` table).
fn mavlink_mission_with(name: &str, port: u16, autopilot: &str, afcs: &str) -> PathBuf {
    let mut m = common::mission()
        .speed(1.0)
        .add("afcs", "link", "\"mavlink\"")
        .add("afcs", "address", &format!("\"udpin:127.0.0.1:{port}\""))
        .add("afcs", "autopilot", &format!("\"{autopilot}\""));
    for line in afcs.lines().filter(|l| !l.trim().is_empty()) {
        let (key, value) = line.split_once('=').expect("afcs lines are key = value");
        m = m.add("afcs", key.trim(), value.trim());
    }
    m.write(scratch(name))
}

/// The PX4-like peer on `port`, with the peer's own options (`--drop`, `--autopilot`, …).
fn peer(port: u16, options: &[&str]) -> Proc {
    let port = port.to_string();
    let mut args = vec!["--port", &port, "--start", "0,-6,10", "--duration", "120"];
    args.extend_from_slice(options);
    Proc::peer("px4_peer.py", &args)
}

/// Once the mission is over: tells the peer (SIGUSR1, so it does not wait 3 s for the bridge
/// to stay quiet) and reads what it saw.
fn verdict(peer: Proc) -> serde_json::Value {
    peer.signal(libc::SIGUSR1);
    let (code, stdout, stderr) = peer.finish();
    assert_eq!(code, Some(0), "peer: {stderr}");
    serde_json::from_str(stdout.lines().last().unwrap_or(""))
        .unwrap_or_else(|e| panic!("{e}: {stdout}"))
}

/// What one flight against the peer gave: the launcher's stderr, the summary, the peer's
/// verdict.
struct Flight {
    stderr: String,
    summary: serde_json::Value,
    verdict: serde_json::Value,
    /// The run folder (its flight log).
    run: PathBuf,
}

/// Flies `mission` for `seconds` against a peer started with `options`, whatever the end: the
/// launcher's exit code, its stderr, the summary and the peer's verdict.
fn fly_any(
    name: &str,
    mission: &Path,
    port: u16,
    seconds: u32,
    options: &[&str],
) -> (Option<i32>, Flight) {
    let peer = peer(port, options);
    let dir = scratch(name);
    let (d, m, s) = (
        dir.to_string_lossy(),
        mission.to_string_lossy(),
        seconds.to_string(),
    );
    let (code, _, stderr) =
        Proc::start(&["start", "--quiet", "--duration", &s, "--out", &d, &m]).finish();
    let verdict = verdict(peer);
    assert!(
        dir.join("summary.json").exists(),
        "no summary: {stderr}\npeer: {verdict}"
    );
    let summary = summary(&dir);
    // Whatever the link did, every setpoint the autopilot was sent was one it may fly.
    assert_eq!(verdict["setpoints_nonfinite"], 0, "{verdict}");
    assert_eq!(verdict["setpoints_outside"], 0, "{verdict}");
    assert_eq!(verdict["spoofer_received"], 0, "{verdict}");
    (
        code,
        Flight {
            stderr,
            summary,
            verdict,
            run: dir,
        },
    )
}

/// Flies `mission` for `seconds` against a peer started with `options`; asserts it completed.
fn fly(name: &str, mission: &Path, port: u16, seconds: u32, options: &[&str]) -> Flight {
    let (code, f) = fly_any(name, mission, port, seconds, options);
    let (stderr, summary, verdict, run) = (f.stderr, f.summary, f.verdict, f.run);
    assert_eq!(code, Some(0), "{stderr}\npeer: {verdict}");
    assert_eq!(summary["outcome"], "completed", "{summary}");
    assert_eq!(summary["ticks"], seconds as u64 * 20, "{summary}");
    // Whatever the link did, the autopilot saw only good frames and never a disarm.
    assert_eq!(verdict["bad_frames"], 0, "{verdict}");
    assert_eq!(verdict["frame_error_count"], 0, "{verdict}");
    assert_eq!(verdict["disarms"], 0, "{verdict}");
    assert!(verdict["armed"].as_bool().unwrap(), "{verdict}");
    Flight {
        stderr,
        summary,
        verdict,
        run,
    }
}

#[test]
fn a_track_mission_flies_a_px4_like_autopilot_over_mavlink() {
    let port = free_udp_port();
    let mission = mavlink_mission("px4.toml", port);
    let Flight {
        stderr,
        summary: s,
        verdict,
        ..
    } = fly("px4-run", &mission, port, 20, &[]);
    let link = &s["autopilot"];
    assert_eq!(link["phase"], "engaged", "{link}");
    assert_eq!(
        (&link["engagements"], &link["losses"]),
        (&1.into(), &0.into()),
        "{link}"
    );
    assert_eq!(
        (&link["malformed"], &link["foreign"]),
        (&0.into(), &0.into()),
        "{link}"
    );
    assert!(
        link["frames"].as_u64().unwrap() > 1000,
        "50 Hz of state: {link}"
    );
    assert!(link["engaged_after_s"].as_f64().unwrap() < 10.0, "{link}");
    assert_eq!(s["ticks"], 400);
    assert_eq!(
        s["restarts"].get("plant"),
        None,
        "no plant over MAVLink: {}",
        s["restarts"]
    );
    // What the autopilot saw.
    assert_eq!(verdict["mode_entries"], 1, "{verdict}");
    let engaged = verdict["engaged_after_s"]
        .as_f64()
        .expect("engaged in offboard");
    assert!(engaged < 10.0, "{verdict}");
    let p50 = verdict["setpoint_interval_ms"]["p50"].as_f64().unwrap();
    assert!(
        p50 <= 100.0,
        "setpoints at {p50} ms, below 10 Hz: {verdict}"
    );
    assert!(stderr.contains("autopilot: engaged"), "{stderr}");
}

#[test]
fn a_mavlink_mission_refuses_lockstep_and_the_shipped_one_checks() {
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/px4-offboard.toml");
    let (code, _, stderr) = common::run(&["config", &shipped.to_string_lossy()]);
    assert_eq!(code, Some(0), "{stderr}");
    let (code, _, stderr) = common::run(&["start", &shipped.to_string_lossy(), "--speed", "max"]);
    assert_eq!(code, Some(2));
    assert!(stderr.contains("real time only"), "{stderr}");
    let file = common::shipped("px4-offboard.toml")
        .set("timing", "speed", "0.0")
        .write(scratch("lockstep.toml"));
    let (code, _, stderr) = common::run(&["config", &file.to_string_lossy()]);
    assert_eq!(code, Some(2));
    assert!(
        stderr.contains("afcs.link") && stderr.contains("lockstep.toml:"),
        "{stderr}"
    );
    let bad = common::shipped("px4-offboard.toml")
        .set("afcs", "address", "\"tcp:somewhere\"")
        .write(scratch("bad-address.toml"));
    let (code, _, stderr) = common::run(&["config", &bad.to_string_lossy()]);
    assert_eq!(code, Some(2));
    assert!(stderr.contains("udpin:IP:PORT"), "{stderr}");
    // The link's new settings are checked too, each named with its value.
    for (line, field, says) in [
        ("signing_key = \"abc\"", "afcs.signing_key", "64 hex digits"),
        (
            "signing_key = \"zz00000000000000000000000000000000000000000000000000000000000000\"",
            "afcs.signing_key",
            "non-hex",
        ),
        (
            "reengage_max = 50",
            "afcs.reengage_max",
            "50 is out of range",
        ),
        (
            "autopilot_address = \"somewhere\"",
            "afcs.autopilot_address",
            "somewhere",
        ),
        (
            "area_half_width_m = 1.0",
            "afcs.area_half_width_m",
            "out of range",
        ),
    ] {
        let (key, value) = line.split_once(" = ").unwrap();
        let file = common::shipped("px4-offboard.toml")
            .add("afcs", key, value)
            .write(scratch("bad-link.toml"));
        let (code, _, stderr) = common::run(&["config", &file.to_string_lossy()]);
        assert_eq!(code, Some(2), "{line}: {stderr}");
        assert!(
            stderr.contains(field) && stderr.contains(says) && stderr.contains("bad-link.toml:"),
            "{line}: {stderr}"
        );
        // A key never shows in an error.
        assert!(!stderr.contains("zz0000000000"), "{stderr}");
    }
}

/// Seconds of `CLOCK_MONOTONIC`, the clock Python's `time.monotonic()` reads on Linux.
fn monotonic_s() -> f64 {
    oats_shared::clock::monotonic_ns() as f64 * 1e-9
}

/// The PID of the launcher's child running `oats service <name>`.
fn service_pid(launcher: i32, name: &str) -> Option<i32> {
    common::services(launcher)
        .into_iter()
        .find_map(|(n, pid)| (n == name).then_some(pid))
}

/// Flies the default mission over MAVLink for 20 s against a clean peer, doing `fault` to the
/// running launcher (by its PID) once its progress line says 8 s have flown; asserts it
/// completed. The launcher's stderr, the summary, the peer's verdict; and when the fault came,
/// on the peer's clock (both read `CLOCK_MONOTONIC`).
fn fly_with_fault(name: &str, fault: impl FnOnce(i32)) -> (Flight, f64) {
    let eight_s_flown = |launcher: &mut Proc, _: &Path| {
        launcher.wait_for("8 s flown", std::time::Duration::from_secs(60), |l| {
            common::tick_of(l).is_some_and(|t| t >= 160)
        });
    };
    fly_with_fault_when(name, &[], eight_s_flown, fault)
}

/// As [`fly_with_fault`], against a peer started with `options`, the fault done once `wait`
/// (given the launcher and its run folder) returns.
fn fly_with_fault_when(
    name: &str,
    options: &[&str],
    wait: impl FnOnce(&mut Proc, &Path),
    fault: impl FnOnce(i32),
) -> (Flight, f64) {
    let port = free_udp_port();
    let mission = mavlink_mission(&format!("{name}.toml"), port);
    let peer = peer(port, options);
    let dir = scratch(&format!("{name}-run"));
    let (d, m) = (dir.to_string_lossy(), mission.to_string_lossy());
    let mut launcher = Proc::start(&["start", "--duration", "20", "--out", &d, &m]);
    wait(&mut launcher, &dir);
    let fault_at = monotonic_s();
    fault(launcher.pid());
    let (status, _, stderr) = launcher.wait(std::time::Duration::from_secs(60));
    let verdict = verdict(peer);
    let origin = verdict["clock_origin_monotonic_s"]
        .as_f64()
        .expect("the peer says where its clock starts");
    let fault_at_s = fault_at - origin;
    assert_eq!(status.code(), Some(0), "{stderr}\npeer: {verdict}");
    let summary = summary(&dir);
    assert_eq!(summary["outcome"], "completed", "{summary}");
    (
        Flight {
            stderr,
            summary,
            verdict,
            run: dir,
        },
        fault_at_s,
    )
}

#[test]
fn a_bridge_killed_mid_flight_comes_back_and_the_autopilot_is_never_disarmed() {
    let (f, _) = fly_with_fault("px4-kill", |launcher| {
        let pid = service_pid(launcher, "afcs-bridge").expect("the bridge runs");
        // SAFETY: the PID of a process our child (the launcher) started and still runs.
        unsafe { libc::kill(pid, libc::SIGKILL) };
    });
    let (s, verdict, stderr) = (&f.summary, &f.verdict, &f.stderr);
    assert_eq!(s["restarts"]["afcs-bridge"], 1, "{}", s["restarts"]);
    assert!(stderr.contains("resuming the mission's clock"), "{stderr}");
    assert_eq!(verdict["disarms"], 0, "{verdict}");
    assert_eq!(verdict["frame_error_count"], 0, "{verdict}");
    // The restarted bridge took over the authority: no second arm.
    assert_eq!(verdict["arm_requests"], 1, "{verdict}");
}

#[test]
fn a_bridge_killed_while_the_autopilot_is_silent_comes_back_holding_and_re_engages_without_arming()
{
    // The radio is dead for 4 s from the peer's 9th second; the bridge is killed as soon as
    // it has saved the mission's clock stopped, so its replacement starts in
    // the hold, with no autopilot to hear.
    let (f, _) = fly_with_fault_when(
        "px4-kill-in-hold",
        &["--silent-at", "9", "--silent-for", "4"],
        |_, run| {
            // The stopped clock as the bridge saved it: its origin, then when it stopped.
            let clock = run.join("restart/afcs-bridge.clock");
            common::eventually(
                "the clock stopped and saved",
                Duration::from_secs(30),
                || {
                    let b = std::fs::read(&clock).ok()?;
                    (b.len() == 16 && b[8..].iter().any(|x| *x != 0)).then_some(())
                },
            );
        },
        |launcher| {
            let pid = service_pid(launcher, "afcs-bridge").expect("the bridge runs");
            // SAFETY: the PID of a process our child (the launcher) started and still runs.
            unsafe { libc::kill(pid, libc::SIGKILL) };
        },
    );
    let (s, verdict, stderr) = (&f.summary, &f.verdict, &f.stderr);
    assert_eq!(s["restarts"]["afcs-bridge"], 1, "{}", s["restarts"]);
    // It took over the stopped clock: no tick while the autopilot was silent, none skipped.
    // Its replacement started in the silence: it said it resumed the stopped clock before the
    // link came back.
    let resumed = stderr
        .find("resuming the mission's clock, stopped (the link was lost)")
        .unwrap_or_else(|| panic!("no stopped clock resumed: {stderr}"));
    let whole = stderr
        .find("the link is whole again after")
        .unwrap_or_else(|| panic!("the link never came back: {stderr}"));
    assert!(
        resumed < whole,
        "resumed after the link came back: {stderr}"
    );
    assert_eq!(s["ticks"], 400, "{s}");
    // Every tick's state was published, none skipped across the kill and the pause.
    let log = std::fs::read(f.run.join("flight.log")).unwrap();
    let log = oats_shared::flight_log::read(&log[..]).unwrap();
    let mut ticks: Vec<u64> = log
        .records
        .iter()
        .filter(|r| r.topic() == oats_shared::flight_log::LogTopic::VehicleState)
        .map(|r| r.header().tick)
        .collect();
    ticks.dedup();
    assert_eq!(
        ticks,
        (0..400).collect::<Vec<_>>(),
        "a tick skipped or out of order"
    );
    let link = &s["autopilot"];
    assert_eq!(link["phase"], "engaged", "{link}");
    let paused = link["paused_s"].as_f64().unwrap();
    assert!((1.0..4.5).contains(&paused), "paused {paused} s: {link}");
    // Engaged again (the peer had left OFFBOARD in the silence), never armed again, never
    // disarmed.
    assert_eq!(verdict["mode_entries"], 2, "{verdict}");
    assert_eq!(verdict["arm_requests"], 1, "{verdict}");
    assert_eq!(verdict["disarms"], 0, "{verdict}");
    assert_eq!(verdict["frame_error_count"], 0, "{verdict}");
    // The hold held where the vehicle was.
    for h in verdict["holds"].as_array().unwrap() {
        assert!(h["moved_m"].as_f64().unwrap() < 1e-3, "{h}");
    }
}

#[test]
#[ignore = "needs root: .ci/run runs it (CI runs as root)"]
fn on_a_disk_that_fills_in_flight_the_bridge_saves_its_stopped_clock_and_flies_on() {
    common::root::needs_root("mount a small file system");
    // 400 KB: the flight log fills it in about 6 s of flight, before the radio goes dead
    // (the peer's 12th second, for 3 s); the bridge saves its stopped clock on the full disk.
    let disk = common::root::SmallDisk::mount(scratch("small-disk"), "400k");
    let port = free_udp_port();
    let mission = mavlink_mission("px4-full-disk.toml", port);
    let peer = peer(port, &["--silent-at", "12", "--silent-for", "3"]);
    let out = disk.0.join("run");
    let (o, m) = (out.to_string_lossy(), mission.to_string_lossy());
    let (code, stdout, stderr) = Proc::start(&[
        "start",
        "--quiet",
        "--json",
        "--duration",
        "20",
        "--out",
        &o,
        &m,
    ])
    .finish();
    let verdict = verdict(peer);
    assert_eq!(
        code,
        Some(5),
        "the exit says the log is incomplete: {stderr}"
    );
    let lines: Vec<String> = stdout.lines().map(String::from).collect();
    let s = common::last_json(&lines);
    let _ = std::fs::remove_file(
        std::env::temp_dir().join(format!("oats-summary-{}.json", s["mesh"].as_str().unwrap())),
    );
    assert_eq!(s["outcome"], "completed", "{s}");
    assert_eq!(s["ticks"], 400, "{s}");
    // The disk was full before the clock stopped: the stop was saved on a full disk.
    let full_at = s["log_incomplete_at_tick"]
        .as_u64()
        .expect("log_incomplete_at_tick");
    let stopped_at: u64 = stderr
        .split("the mission's clock stops at tick ")
        .nth(1)
        .and_then(|t| t.split_whitespace().next())
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("the clock never stopped: {stderr}"));
    assert!(
        full_at < stopped_at,
        "full at {full_at}, stopped at {stopped_at}"
    );
    let full = stderr
        .find("the flight log could not be written")
        .unwrap_or_else(|| panic!("the disk never filled: {stderr}"));
    let stopped = stderr.find("the mission's clock stops at tick").unwrap();
    assert!(
        full < stopped,
        "the clock stopped before the disk was full: {stderr}"
    );
    // Neither the stop nor the resume failed the bridge (a save that needed a new file or
    // block did: the bridge ended, was restarted, and resumed a running clock).
    assert_eq!(
        s["restarts"]["afcs-bridge"], 0,
        "{}\n{stderr}",
        s["restarts"]
    );
    assert!(stderr.contains("the link is whole again after"), "{stderr}");
    assert_eq!(s["autopilot"]["losses"], 1, "{}", s["autopilot"]);
    assert_eq!(s["autopilot"]["phase"], "engaged", "{}", s["autopilot"]);
    assert_eq!(verdict["arm_requests"], 1, "{verdict}");
    assert_eq!(verdict["disarms"], 0, "{verdict}");
}

#[test]
fn a_lossy_link_then_three_silent_seconds_hold_the_mission_and_it_re_engages() {
    let port = free_udp_port();
    let mission = mavlink_mission("px4-lossy.toml", port);
    let f = fly(
        "px4-lossy-run",
        &mission,
        port,
        20,
        &["--drop", "0.1", "--silent-at", "9", "--silent-for", "3"],
    );
    let (link, verdict) = (&f.summary["autopilot"], &f.verdict);
    assert!(verdict["dropped"].as_u64().unwrap() > 100, "{verdict}");
    // The silence: lost once, the clock stood still, engaged again (the peer had left
    // OFFBOARD, as PX4 does without setpoints).
    assert_eq!(link["losses"], 1, "{link}");
    assert_eq!(link["engagements"], 2, "{link}");
    assert_eq!(link["phase"], "engaged", "{link}");
    let paused = link["paused_s"].as_f64().unwrap();
    assert!((0.5..3.5).contains(&paused), "paused {paused} s: {link}");
    assert_eq!(verdict["mode_entries"], 2, "{verdict}");
    assert!(
        verdict["offboard_exits"].as_u64().unwrap() >= 1,
        "{verdict}"
    );
    assert!(
        f.stderr.contains("autopilot silent") && f.stderr.contains("the link is whole again after"),
        "{}",
        f.stderr
    );
}

#[test]
fn with_the_autopilots_address_pinned_garbage_and_another_systems_frames_from_elsewhere_are_counted_and_never_taken(
) {
    // The fuzzer sends from t = 0, before the autopilot's first heartbeat: its heartbeats of
    // another PX4 (system 42, "disarmed, out of OFFBOARD") cannot bind the link to it.
    let (port, autopilot_port) = (free_udp_port(), free_udp_port());
    let mission = mavlink_mission_with(
        "px4-fuzz.toml",
        port,
        "px4",
        &format!("autopilot_address = \"127.0.0.1:{autopilot_port}\""),
    );
    let source = autopilot_port.to_string();
    let f = fly(
        "px4-fuzz-run",
        &mission,
        port,
        12,
        // A 50k/s flood before the first heartbeat too: the pinned autopilot's own socket
        // is there from the start.
        &[
            "--fuzz",
            "--source-port",
            &source,
            "--flood-at",
            "0",
            "--flood-for",
            "3",
        ],
    );
    let (link, verdict) = (&f.summary["autopilot"], &f.verdict);
    assert!(verdict["fuzzed"].as_u64().unwrap() > 100, "{verdict}");
    assert!(
        link["foreign_by_reason"]["address"].as_u64().unwrap() > 100,
        "{link}"
    );
    // Nothing from elsewhere is even decoded: nothing malformed, nothing of another system.
    assert_eq!(link["malformed"], 0, "{link}");
    assert_eq!(link["foreign_by_reason"]["system"], 0, "{link}");
    assert!(verdict["flooded"].as_u64().unwrap() > 50_000, "{verdict}");
    assert_eq!(link["engagements"], 1, "{link}");
    assert_eq!(link["losses"], 0, "{link}");
    assert_eq!(verdict["mode_entries"], 1, "{verdict}");
    assert!(
        f.stderr
            .contains(&format!("the autopilot is 127.0.0.1:{autopilot_port}")),
        "{}",
        f.stderr
    );
}

#[test]
fn an_ardupilot_like_autopilot_is_put_in_guided_armed_and_taken_off() {
    let port = free_udp_port();
    let mission = mavlink_mission_to("ardupilot.toml", port, "ardupilot");
    let f = fly(
        "ardupilot-run",
        &mission,
        port,
        12,
        &["--autopilot", "ardupilot"],
    );
    let (link, verdict) = (&f.summary["autopilot"], &f.verdict);
    assert_eq!(verdict["mode_entries"], 1, "{verdict}");
    assert_eq!(verdict["takeoffs"], 1, "{verdict}");
    assert_eq!(link["engagements"], 1, "{link}");
    assert!(f.stderr.contains("asking to takeoff"), "{}", f.stderr);
}

#[test]
fn a_frozen_planner_makes_the_bridge_hold_the_vehicle_where_it_was() {
    let (f, frozen_at) = fly_with_fault("px4-stale", |launcher| {
        let pid = service_pid(launcher, "planner").expect("the planner runs");
        // SAFETY: the PID of a process our child (the launcher) started and still runs.
        unsafe { libc::kill(pid, libc::SIGSTOP) };
        std::thread::sleep(std::time::Duration::from_secs(2));
        // The launcher may have replaced it meanwhile; continue it only if it is still its child.
        if service_pid(launcher, "planner") == Some(pid) {
            // SAFETY: as above, checked again just now.
            unsafe { libc::kill(pid, libc::SIGCONT) };
        }
    });
    let verdict = &f.verdict;
    let holds = verdict["holds"].as_array().unwrap();
    eprintln!("holds seen by the autopilot: {holds:?}");
    // A hold of half a second or more that began while the planner was frozen: its setpoint
    // goes stale `afcs.stale_after_s` (0.5 s) into the 2-s freeze (and the peer stamps what it
    // reads at the top of its loop: half a second of slack for a busy machine).
    let during: Vec<_> = holds
        .iter()
        .filter(|h| h["duration_s"].as_f64().unwrap() >= 0.5)
        .filter(|h| {
            let at = h["start_s"].as_f64().unwrap();
            (frozen_at..=frozen_at + 2.5).contains(&at)
        })
        .collect();
    assert!(
        !during.is_empty(),
        "no hold while the planner was frozen (from {frozen_at:.1} s): {verdict}"
    );
    for h in holds {
        // A hold holds where the vehicle was when it began, and stays there.
        assert!(h["offset_m"].as_f64().unwrap() < 1.0, "{h}");
        assert!(h["moved_m"].as_f64().unwrap() < 1e-3, "{h}");
    }
    assert_eq!(verdict["disarms"], 0, "{verdict}");
    assert_eq!(
        verdict["mode_entries"], 1,
        "never out of OFFBOARD: {verdict}"
    );
}

/// Flies the default mission over MAVLink against a peer with `options`, expecting the bridge
/// to give the vehicle back: the launcher exits 1, the mission failed with a reason that holds
/// `reason`, the bridge was not restarted for it.
fn fly_to_an_end(name: &str, seconds: u32, options: &[&str], reason: &str) -> Flight {
    let port = free_udp_port();
    let mission = mavlink_mission(&format!("{name}.toml"), port);
    let (code, f) = fly_any(&format!("{name}-run"), &mission, port, seconds, options);
    assert_eq!(code, Some(1), "{}\npeer: {}", f.stderr, f.verdict);
    let s = &f.summary;
    assert_eq!(s["outcome"], "failed", "{s}");
    let failure = s["failure"].as_str().expect("a failure names its reason");
    assert!(failure.contains(reason), "{failure}");
    assert!(f.stderr.contains(reason), "{}", f.stderr);
    assert_eq!(s["restarts"]["afcs-bridge"], 0, "{}", s["restarts"]);
    assert_eq!(s["autopilot"]["phase"], "failed", "{s}");
    assert_eq!(f.verdict["disarms"], 0, "{}", f.verdict);
    f
}

#[test]
fn a_vehicle_that_disarms_itself_in_flight_is_never_armed_again_and_the_mission_fails() {
    let f = fly_to_an_end(
        "px4-disarm",
        20,
        &["--disarm-at", "8"],
        "autopilot disarmed in flight at",
    );
    let (link, verdict) = (&f.summary["autopilot"], &f.verdict);
    assert_eq!(link["end"], "disarmed in flight", "{link}");
    let at = link["end_s"].as_f64().unwrap();
    assert!((2.0..12.0).contains(&at), "{link}");
    assert!(verdict["disarmed_at_s"].as_f64().is_some(), "{verdict}");
    assert_eq!(verdict["arm_requests_after_disarm"], 0, "{verdict}");
    assert_eq!(verdict["arm_requests"], 1, "{verdict}");
    assert_eq!(link["engagements"], 1, "{link}");
}

#[test]
fn a_mode_a_pilot_chose_while_the_link_was_fine_is_never_asked_back() {
    let f = fly_to_an_end(
        "px4-pilot",
        20,
        &["--mode-change-at", "8"],
        "left OFFBOARD at",
    );
    let verdict = &f.verdict;
    assert_eq!(verdict["mode_requests_after_change"], 0, "{verdict}");
    assert_eq!(verdict["mode_requests"], 1, "{verdict}");
    assert_eq!(verdict["mode_entries"], 1, "{verdict}");
    assert!(verdict["armed"].as_bool().unwrap(), "{verdict}");
    assert_eq!(f.summary["autopilot"]["end"], "mode taken over");
}

#[test]
fn a_denied_arm_is_an_answer_one_request_no_restart() {
    let f = fly_to_an_end(
        "px4-deny",
        15,
        &["--deny-arm", "2"],
        "refused arm with MAV_RESULT 2",
    );
    assert_eq!(f.verdict["arm_requests"], 1, "{}", f.verdict);
    assert_eq!(f.summary["autopilot"]["end"], "refused");
    assert_eq!(f.summary["autopilot"]["engagements"], 0);
}

#[test]
fn a_temporary_refusal_is_asked_again_three_times_then_the_mission_fails() {
    let f = fly_to_an_end(
        "px4-busy",
        15,
        &["--deny-arm", "1"],
        "refused arm with MAV_RESULT 1",
    );
    assert_eq!(f.verdict["arm_requests"], 3, "{}", f.verdict);
}

/// Flies 16 s with the autopilot's position `kind` garbage from 6 s for 3 s (`more`: more of
/// the peer's options): the bridge rejects every such fix (counted under `reason`), stops the
/// clock and holds still (velocity only: the frame may have moved), and flies on when the
/// truth comes back; the autopilot saw no setpoint it could not fly.
fn garbage_is_never_flown(name: &str, kind: &str, reason: &str, more: &[&str]) {
    let port = free_udp_port();
    let mission = mavlink_mission(&format!("{name}.toml"), port);
    let f = fly(
        &format!("{name}-run"),
        &mission,
        port,
        16,
        &[
            &["--garbage", kind, "--garbage-at", "6", "--garbage-for", "3"],
            more,
        ]
        .concat(),
    );
    let (s, link, verdict) = (&f.summary, &f.summary["autopilot"], &f.verdict);
    assert!(
        link["implausible_state"][reason].as_u64().unwrap() > 50,
        "{link}"
    );
    assert_eq!(
        link["losses"], 1,
        "a 3-s run of bad fixes is a lost link: {link}"
    );
    assert_eq!(link["unsafe_setpoints"], 0, "{link}");
    assert!(
        verdict["velocity_holds"].as_u64().unwrap() > 20,
        "no velocity-only hold while the position was in doubt: {verdict}"
    );
    // The hold was at the last good fix, never at the garbage.
    let offset = verdict["max_setpoint_offset_m"].as_f64().unwrap();
    assert!(
        offset < 5.0,
        "a setpoint {offset} m from the vehicle: {verdict}"
    );
    assert_eq!(verdict["mode_entries"], 1, "{verdict}");
    // The summary saw only plausible state.
    let top = s["max_altitude_m"].as_f64().unwrap();
    assert!(top < 15.0, "max altitude {top}: {s}");
    assert!(
        f.stderr.contains("implausible position from the autopilot"),
        "{}",
        f.stderr
    );
}

#[test]
fn a_position_of_1e30_is_never_flown() {
    garbage_is_never_flown("px4-huge", "huge", "outside the area", &[]);
}

#[test]
fn a_position_of_nan_is_never_flown() {
    garbage_is_never_flown("px4-nan", "nan", "non-finite", &[]);
}

#[test]
fn a_1_km_jump_in_position_is_never_flown() {
    garbage_is_never_flown("px4-jump-1km", "jump", "outside the area", &[]);
}

#[test]
fn a_100_m_jump_inside_the_area_is_never_flown() {
    garbage_is_never_flown("px4-jump-100m", "jump", "jump", &["--jump-m", "100"]);
}

#[test]
fn a_spoofer_and_a_50k_datagram_flood_from_other_sockets_neither_take_the_link_nor_break_the_stream(
) {
    let port = free_udp_port();
    let mission = mavlink_mission("px4-hostile.toml", port);
    let f = fly(
        "px4-hostile-run",
        &mission,
        port,
        18,
        &[
            "--spoof-at",
            "6",
            "--flood-at",
            "8",
            "--flood-for",
            "5",
            "--flood-rate",
            "50000",
        ],
    );
    let (s, link, verdict) = (&f.summary, &f.summary["autopilot"], &f.verdict);
    assert!(verdict["flooded"].as_u64().unwrap() > 100_000, "{verdict}");
    assert!(verdict["spoof_sent"].as_u64().unwrap() > 100, "{verdict}");
    let gap = verdict["setpoint_gap_max_ms"].as_f64().unwrap();
    assert!(gap < 300.0, "the stream stopped for {gap} ms: {verdict}");
    assert_eq!(
        verdict["mode_entries"], 1,
        "never out of OFFBOARD: {verdict}"
    );
    assert_eq!(link["losses"], 0, "{link}");
    assert_eq!(link["engagements"], 1, "{link}");
    assert!(
        link["foreign_by_reason"]["address"].as_u64().unwrap() > 1000,
        "{link}"
    );
    // The spoofer's 40 m never reached the mesh.
    let top = s["max_altitude_m"].as_f64().unwrap();
    assert!(top < 15.0, "max altitude {top}: {s}");
}

#[test]
fn a_mavlink_1_autopilot_is_answered_in_1_and_in_2_once_it_speaks_2() {
    let port = free_udp_port();
    let mission = mavlink_mission("px4-v1.toml", port);
    let f = fly(
        "px4-v1-run",
        &mission,
        port,
        15,
        &["--mavlink1", "--mavlink2-at", "9"],
    );
    let (link, verdict) = (&f.summary["autopilot"], &f.verdict);
    assert_eq!(link["engagements"], 1, "{link}");
    assert_eq!(link["malformed"], 0, "{link}");
    assert!(verdict["frames_v1"].as_u64().unwrap() > 50, "{verdict}");
    assert_eq!(verdict["v2_while_peer_v1"], 0, "{verdict}");
    assert!(verdict["frames_v2"].as_u64().unwrap() > 20, "{verdict}");
    let late = verdict["v1_after_switch_s"].as_f64().unwrap_or(0.0);
    assert!(
        late < 1.0,
        "MAVLink 1 for {late} s after the switch: {verdict}"
    );
    assert_eq!(link["mavlink_version"], 2, "{link}");
}

#[test]
fn on_a_signed_link_unsigned_frames_are_refused() {
    let key = "5a".repeat(32);
    let port = free_udp_port();
    let mission = mavlink_mission_with(
        "px4-signed.toml",
        port,
        "px4",
        &format!("signing_key = \"{key}\""),
    );
    // The peer signs its frames and refuses ours unsigned; from its own socket it also sends
    // unsigned heartbeats of a disarmed PX4 and positions at 40 m, which must fool no one.
    let f = fly(
        "px4-signed-run",
        &mission,
        port,
        14,
        &["--sign", &key, "--inject-unsigned"],
    );
    let (s, link, verdict) = (&f.summary, &f.summary["autopilot"], &f.verdict);
    assert!(link["unsigned"].as_u64().unwrap() > 50, "{link}");
    assert!(
        verdict["injected_unsigned"].as_u64().unwrap() > 50,
        "{verdict}"
    );
    assert!(
        verdict["signing"]["good"].as_u64().unwrap() > 100,
        "{verdict}"
    );
    assert_eq!(verdict["signing"]["rejected"], 0, "{verdict}");
    assert_eq!(link["engagements"], 1, "{link}");
    let top = s["max_altitude_m"].as_f64().unwrap();
    assert!(top < 15.0, "max altitude {top}: {s}");
}
