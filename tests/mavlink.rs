//! The AFCS bridge flying an autopilot over MAVLink 2, real UDP on 127.0.0.1: the autopilot is
//! a PX4-like peer written with pymavlink (`tests/peers/px4_peer.py`, pinned in
//! `tests/peers/requirements.txt`), which checks every frame the bridge sends.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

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
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/default-mission.toml"),
    )
    .unwrap();
    assert!(text.contains("[timing]\n") && text.contains("[afcs]\n"));
    let text = text
        .replace("[timing]\n", "[timing]\nspeed = 1.0\n")
        .replace(
            "[afcs]\n",
            &format!(
                "[afcs]\nlink = \"mavlink\"\naddress = \"udpin:127.0.0.1:{port}\"\nautopilot = \"{autopilot}\"\n"
            ),
        );
    let path = scratch(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// The peer, killed by PID if the test ends before it does.
struct Peer(Option<Child>);

impl Peer {
    /// The peer on `port`, with the peer's own options (`--drop`, `--autopilot`, …).
    fn start(port: u16, options: &[&str]) -> Peer {
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/peers/px4_peer.py");
        let child = Command::new(common::python::python())
            .arg(script)
            .args([
                "--port",
                &port.to_string(),
                "--start",
                "0,-6,10",
                "--duration",
                "120",
            ])
            .args(options)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        Peer(Some(child))
    }

    fn verdict(mut self) -> serde_json::Value {
        let out = self.0.take().unwrap().wait_with_output().unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "peer: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_str(stdout.lines().last().unwrap_or(""))
            .unwrap_or_else(|e| panic!("{e}: {stdout}"))
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        if let Some(mut c) = self.0.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// What one flight against the peer gave: the launcher's stderr, the summary, the peer's
/// verdict.
struct Flight {
    stderr: String,
    summary: serde_json::Value,
    verdict: serde_json::Value,
}

/// Flies `mission` for `seconds` against a peer started with `options`; asserts it completed.
fn fly(name: &str, mission: &Path, port: u16, seconds: u32, options: &[&str]) -> Flight {
    let peer = Peer::start(port, options);
    let dir = scratch(name);
    let out = common::oats()
        .args([
            "start",
            "--quiet",
            "--duration",
            &seconds.to_string(),
            "--out",
        ])
        .arg(&dir)
        .arg(mission)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    let verdict = peer.verdict();
    assert_eq!(out.status.code(), Some(0), "{stderr}\npeer: {verdict}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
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
    let file = scratch("lockstep.toml");
    let text = std::fs::read_to_string(&shipped)
        .unwrap()
        .replace("speed = 1.0", "speed = 0.0");
    std::fs::write(&file, text).unwrap();
    let (code, _, stderr) = common::run(&["config", &file.to_string_lossy()]);
    assert_eq!(code, Some(2));
    assert!(
        stderr.contains("afcs.link") && stderr.contains("lockstep.toml:"),
        "{stderr}"
    );
    let bad = scratch("bad-address.toml");
    let text = std::fs::read_to_string(&shipped)
        .unwrap()
        .replace("udpin:127.0.0.1:14540", "tcp:somewhere");
    std::fs::write(&bad, text).unwrap();
    let (code, _, stderr) = common::run(&["config", &bad.to_string_lossy()]);
    assert_eq!(code, Some(2));
    assert!(stderr.contains("udpin:IP:PORT"), "{stderr}");
}

/// The PID of the launcher's child running `oats service <name>`.
fn service_pid(launcher: u32, name: &str) -> Option<i32> {
    std::fs::read_dir("/proc").ok()?.flatten().find_map(|e| {
        let pid: i32 = e.file_name().to_str()?.parse().ok()?;
        let stat = std::fs::read_to_string(e.path().join("stat")).ok()?;
        let ppid: u32 = stat[stat.rfind(')')? + 2..]
            .split(' ')
            .nth(1)?
            .parse()
            .ok()?;
        let cmd = std::fs::read(e.path().join("cmdline")).ok()?;
        let args: Vec<&[u8]> = cmd.split(|b| *b == 0).collect();
        let is = args
            .windows(2)
            .any(|w| w[0] == b"service" && w[1] == name.as_bytes());
        (ppid == launcher && is).then_some(pid)
    })
}

/// Flies the default mission over MAVLink for 20 s against a clean peer, doing `fault` to the
/// running launcher (by its PID) at 8 s; asserts it completed. The launcher's stderr, the
/// summary and the peer's verdict.
fn fly_with_fault(name: &str, fault: impl FnOnce(u32)) -> Flight {
    let port = free_udp_port();
    let mission = mavlink_mission(&format!("{name}.toml"), port);
    let peer = Peer::start(port, &[]);
    let dir = scratch(&format!("{name}-run"));
    let mut launcher = common::oats()
        .args(["start", "--quiet", "--duration", "20", "--out"])
        .arg(&dir)
        .arg(&mission)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_secs(8));
    fault(launcher.id());
    let status = launcher.wait().unwrap();
    let mut stderr = String::new();
    use std::io::Read;
    launcher
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut stderr)
        .unwrap();
    let verdict = peer.verdict();
    assert_eq!(status.code(), Some(0), "{stderr}\npeer: {verdict}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["outcome"], "completed", "{summary}");
    Flight {
        stderr,
        summary,
        verdict,
    }
}

#[test]
fn a_bridge_killed_mid_flight_comes_back_and_the_autopilot_is_never_disarmed() {
    let f = fly_with_fault("px4-kill", |launcher| {
        let pid = service_pid(launcher, "afcs-bridge").expect("the bridge runs");
        // SAFETY: the PID of a process our child (the launcher) started and still runs.
        unsafe { libc::kill(pid, libc::SIGKILL) };
    });
    let (s, verdict, stderr) = (&f.summary, &f.verdict, &f.stderr);
    assert_eq!(s["restarts"]["afcs-bridge"], 1, "{}", s["restarts"]);
    assert!(stderr.contains("resuming the mission's clock"), "{stderr}");
    assert_eq!(verdict["disarms"], 0, "{verdict}");
    assert_eq!(verdict["frame_error_count"], 0, "{verdict}");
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
        f.stderr.contains("autopilot silent") && f.stderr.contains("heard again"),
        "{}",
        f.stderr
    );
}

#[test]
fn garbage_and_another_systems_frames_at_the_bridges_port_are_counted_and_ignored() {
    let port = free_udp_port();
    let mission = mavlink_mission("px4-fuzz.toml", port);
    let f = fly("px4-fuzz-run", &mission, port, 12, &["--fuzz"]);
    let (link, verdict) = (&f.summary["autopilot"], &f.verdict);
    assert!(verdict["fuzzed"].as_u64().unwrap() > 100, "{verdict}");
    assert!(link["malformed"].as_u64().unwrap() > 30, "{link}");
    assert!(link["foreign"].as_u64().unwrap() > 10, "{link}");
    // The other system's "disarmed, out of OFFBOARD" heartbeats fooled no one.
    assert_eq!(link["engagements"], 1, "{link}");
    assert_eq!(link["losses"], 0, "{link}");
    assert_eq!(verdict["mode_entries"], 1, "{verdict}");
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
    let f = fly_with_fault("px4-stale", |launcher| {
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
    let long: Vec<_> = holds
        .iter()
        .filter(|h| h["duration_s"].as_f64().unwrap() >= 0.5)
        .collect();
    assert!(
        !long.is_empty(),
        "no hold while the planner was frozen: {verdict}"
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
