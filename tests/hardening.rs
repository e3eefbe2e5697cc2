//! What a careless user does to a mission, done by the real binary: close its standard output,
//! start a second launcher into the same run folder, hand it values out of range; and a check
//! over the flight log itself (not the recorder's counter) that the recorder lost nothing.

mod common;

use common::{oats, run, Proc};
use oats_shared::flight_log::{self, LogTopic};
use std::collections::{BTreeMap, BTreeSet};
use std::io::{BufRead, BufReader};
use std::os::unix::fs::PermissionsExt;
use std::path::PathBuf;
use std::process::Stdio;
use std::time::Duration;

fn scratch(name: &str) -> PathBuf {
    common::scratch("hardening-test", name)
}

fn summary(dir: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// `oats start` flying the default mission in real time for a minute into `dir`, once its
/// first progress line is out; and its mesh.
fn flying(dir: &std::path::Path) -> (Proc, oats_shared::MeshId) {
    let d = dir.to_string_lossy().into_owned();
    let mut launcher = Proc::start(&["start", "--speed", "1", "--duration", "60", "--out", &d]);
    launcher.wait_for("a progress line", Duration::from_secs(30), |l| {
        l.contains("tick")
    });
    let id = std::fs::read_to_string(dir.join("mesh.id")).unwrap();
    (launcher, oats_shared::MeshId::new(id.trim()).unwrap())
}

#[test]
fn a_closed_standard_output_ends_the_progress_lines_not_the_mission() {
    // As `oats start | head -2` does it: two lines read, then the pipe closed.
    let dir = scratch("closed-stdout");
    let mut child = oats()
        .args(["start", "--out", &dir.to_string_lossy()])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    for _ in 0..2 {
        assert!(lines.next().unwrap().unwrap().contains("tick"));
    }
    drop(lines);
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(summary(&dir)["outcome"], "completed");
}

#[test]
fn two_launchers_cannot_share_a_run_folder_and_it_is_the_users_alone() {
    let dir = scratch("shared-folder");
    let d = dir.to_string_lossy().into_owned();
    // The first flies in real time, long enough for the second to try.
    let (first, _) = flying(&dir);
    let (code, _, err) = run(&["start", "--quiet", "--out", &d]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains(&format!("pid {}", first.pid())),
        "names the first launcher: {err}"
    );
    let mode = std::fs::metadata(&dir).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o700, "run folder mode {mode:o}");
    drop(first);
    // A lock left by a launcher that died is taken over.
    std::fs::write(dir.join("oats.lock"), "999999999\n").unwrap();
    let (code, _, err) = run(&["start", "--quiet", "--duration", "2", "--out", &d]);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        !dir.join("oats.lock").exists(),
        "the lock goes with its launcher"
    );
}

#[test]
fn values_out_of_range_are_refused_with_their_location() {
    for (text, field) in [
        (
            "[launcher]\nrestart_delay_s = 1e20\n",
            "launcher.restart_delay_s",
        ),
        ("[target]\nbehaviour = \"zigzag\"\n", "target.behaviour"),
        ("[mission]\nname = \"../x\"\n", "mission.name"),
        ("# only a comment\n", ""),
    ] {
        let file = scratch("range.toml");
        std::fs::write(&file, text).unwrap();
        let (code, _, err) = run(&["start", &file.to_string_lossy(), "--quiet"]);
        assert_eq!(code, Some(2), "{text}: {err}");
        assert!(err.contains(field), "{text}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    let (code, _, err) = run(&["start", "--speed", "1e-300"]);
    assert_eq!(code, Some(2), "{err}");
    // Inputs are read with a limit, and implausible values are refused with their line.
    let (code, _, err) = run(&["config", "/dev/zero"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("/dev/zero") && err.contains("larger than"),
        "{err}"
    );
    let csv = scratch("huge.csv");
    std::fs::write(
        &csv,
        "t,x,y
0,0,0
0.05,1e300,0
",
    )
    .unwrap();
    let (code, _, err) = run(&["predict", "--track", &csv.to_string_lossy()]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("huge.csv:3: field `x`"), "{err}");
    let (code, _, err) = run(&["track", "--behaviour", "car", "--steps", "99999999999"]);
    assert_eq!(code, Some(2), "{err}");
    // A weights file cut short reads as a sentence, not as a decoder's enum.
    let track = scratch("eight.csv");
    let t = track.to_string_lossy().into_owned();
    let weights = scratch("w.bin");
    let w = weights.to_string_lossy().into_owned();
    let (code, _, err) = run(&[
        "track",
        "--behaviour",
        "figure8",
        "--steps",
        "2600",
        "--out",
        &t,
    ]);
    assert_eq!(code, Some(0), "{err}");
    let (code, _, err) = run(&["train", "--track", &t, "--out", &w]);
    assert_eq!(code, Some(0), "{err}");
    let bytes = std::fs::read(&weights).unwrap();
    std::fs::write(&weights, &bytes[..bytes.len() / 2]).unwrap();
    let (code, _, err) = run(&["predict", "--track", &t, "--weights", &w]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("w.bin: not a predictor weights file: the file ends"),
        "{err}"
    );
    assert!(!err.contains("UnexpectedEnd"), "{err}");
}

#[test]
fn the_flight_log_holds_every_topic_at_every_tick() {
    let dir = scratch("lossless");
    let (code, _, err) = run(&["start", "--quiet", "--out", &dir.to_string_lossy()]);
    assert_eq!(code, Some(0), "{err}");
    let log = flight_log::read(std::fs::File::open(dir.join("flight.log")).unwrap()).unwrap();
    assert!(!log.truncated);
    let mut ticks: BTreeMap<LogTopic, BTreeSet<u64>> = BTreeMap::new();
    for r in &log.records {
        ticks.entry(r.topic()).or_default().insert(r.header().tick);
    }
    let last = summary(&dir)["ticks"].as_u64().unwrap() - 1;
    for topic in [
        LogTopic::VehicleState,
        LogTopic::TargetObservation,
        LogTopic::TargetTruth,
        LogTopic::TargetEstimate,
        LogTopic::PlannerSetpoint,
        LogTopic::AfcsCommand,
    ] {
        let seen = ticks.get(&topic).cloned().unwrap_or_default();
        let missing: Vec<u64> = (0..=last).filter(|k| !seen.contains(k)).collect();
        assert!(missing.is_empty(), "{topic:?} lacks ticks {missing:?}");
    }
}

#[test]
fn the_mesh_of_a_killed_launcher_is_removed_by_oats_clean() {
    let (launcher, mesh) = flying(&scratch("killed"));
    // SAFETY: the PID of the launcher this test started and has not reaped.
    unsafe { libc::kill(launcher.pid(), libc::SIGKILL) };
    let _ = launcher.wait(Duration::from_secs(10));
    // Its services follow it (they get SIGTERM when it dies); what the launcher itself held
    // stays behind until someone cleans.
    let until = std::time::Instant::now() + Duration::from_secs(10);
    let mut cleaned = String::new();
    while std::time::Instant::now() < until {
        let (code, out, err) = run(&["clean"]);
        assert_eq!(code, Some(0), "{err}");
        if out.contains(mesh.as_str()) {
            cleaned = out;
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    assert!(
        cleaned.contains(&format!("removed {}", mesh.as_str())),
        "{cleaned}"
    );
    assert!(mesh.files().is_empty(), "left: {:?}", mesh.files());
}

#[test]
fn an_early_ctrl_c_leaves_nothing_behind() {
    // A mesh root of this test's own, so that anything left in it is this test's (short: the
    // mesh's socket paths must fit in 107 bytes).
    let root = PathBuf::from(format!("/tmp/oats-es-{}", std::process::id()));
    std::fs::create_dir_all(&root).unwrap();
    std::fs::set_permissions(&root, std::fs::Permissions::from_mode(0o700)).unwrap();
    let mission = scratch("early-sigint.toml");
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/default-mission.toml"),
    )
    .unwrap();
    let stem = "esig";
    let named = text.replacen("name = \"", &format!("name = \"{stem}"), 1);
    std::fs::write(&mission, named).unwrap();
    for (i, delay_ms) in [0u64, 2, 5, 10, 15, 20, 30, 40, 60, 100]
        .into_iter()
        .enumerate()
    {
        let dir = scratch(&format!("early-sigint-{i}"));
        let mut cmd = oats();
        cmd.args(["start", "--quiet"])
            .arg(&mission)
            .arg("--out")
            .arg(&dir)
            .env(oats_shared::mesh::ROOT_ENV, &root)
            .stdout(Stdio::null())
            .stderr(Stdio::piped());
        // SIGINT's default disposition, as from a terminal: run in the background of a
        // non-interactive shell, the suite inherits SIGINT ignored, and a Ctrl-C before the
        // launcher's handler is in place would be lost (the mission then flies to its end).
        use std::os::unix::process::CommandExt;
        // SAFETY: signal(2) is async-signal-safe, as pre_exec requires.
        unsafe {
            cmd.pre_exec(|| {
                libc::signal(libc::SIGINT, libc::SIG_DFL);
                Ok(())
            });
        }
        let child = cmd.spawn().unwrap();
        std::thread::sleep(Duration::from_millis(delay_ms));
        // SAFETY: the PID of the child this test started and has not reaped.
        unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
        let out = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        // Before `main` runs there is no handler yet, and nothing to leave either.
        use std::os::unix::process::ExitStatusExt;
        let ended = out.status.code() == Some(130) || out.status.signal() == Some(libc::SIGINT);
        assert!(ended, "after {delay_ms} ms: {:?} {stderr}", out.status);
        assert!(!stderr.contains("panicked"), "{stderr}");
        let meshes: Vec<_> = std::fs::read_dir(&root).unwrap().flatten().collect();
        assert!(
            meshes.is_empty(),
            "after {delay_ms} ms, mesh folders left: {meshes:?}"
        );
        let shm: Vec<_> = std::fs::read_dir(oats_shared::mesh::SHM_DIR)
            .unwrap()
            .flatten()
            .filter(|e| {
                e.file_name()
                    .to_string_lossy()
                    .starts_with(&format!("oats_{stem}"))
            })
            .collect();
        assert!(
            shm.is_empty(),
            "after {delay_ms} ms, shared memory left: {shm:?}"
        );
    }
    std::fs::remove_dir(&root).unwrap();
}

#[test]
fn a_mesh_root_too_long_for_its_sockets_is_refused_naming_the_variable() {
    let root = scratch("a-mesh-root-folder-whose-path-is-far-too-long-for-unix-sockets");
    let out = oats()
        .args(["start", "--quiet", "--out"])
        .arg(scratch("long-root"))
        .env(oats_shared::mesh::ROOT_ENV, &root)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("too long for the mesh's sockets"),
        "{stderr}"
    );
    assert!(stderr.contains("OATS_MESH_ROOT"), "{stderr}");
    assert!(!root.exists());
}

/// Runs `script` with `sh -c` as the user `nobody` (uid 65534), through `setpriv`.
fn as_nobody(script: &str) -> (Option<i32>, String) {
    let out = std::process::Command::new("setpriv")
        .args(["--reuid=65534", "--regid=65534", "--clear-groups", "--"])
        .args(["/bin/sh", "-c", script])
        .output()
        .expect("setpriv (util-linux) runs");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.code(), text)
}

#[test]
fn another_user_can_neither_read_nor_write_nor_see_a_mesh() {
    // SAFETY: getuid has no preconditions.
    if unsafe { libc::getuid() } != 0 {
        println!("NOT RUN: this test needs root to run a reader as another user");
        return;
    }
    let (launcher, mesh) = flying(&scratch("other-user"));
    let files = mesh.files();
    assert!(files.len() > 10, "a live mesh has files: {files:?}");
    for f in &files {
        let mode = std::fs::metadata(f).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode & 0o077, 0, "{} is mode {mode:o}", f.display());
    }
    // The binary where `nobody` may run it.
    let bin_dir = scratch("bin");
    std::fs::create_dir_all(&bin_dir).unwrap();
    for p in [bin_dir.parent().unwrap(), &bin_dir] {
        std::fs::set_permissions(p, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
    let bin = bin_dir.join("oats");
    std::fs::copy(env!("CARGO_BIN_EXE_oats"), &bin).unwrap();
    let names: Vec<String> = files.iter().map(|f| format!("'{}'", f.display())).collect();
    let (_, touched) = as_nobody(&format!(
        "for f in {}; do cat \"$f\" >/dev/null 2>&1 && echo READ \"$f\"; \
         (echo x >> \"$f\") 2>/dev/null && echo WROTE \"$f\"; done; true",
        names.join(" ")
    ));
    assert!(
        !touched.contains("READ") && !touched.contains("WROTE"),
        "{touched}"
    );
    let root = oats_shared::mesh::mesh_root();
    let (code, planted) = as_nobody(&format!("touch '{}/planted'", root.display()));
    assert_ne!(code, Some(0), "planted a file in the mesh root: {planted}");
    let (code, listed) = as_nobody(&format!("'{}' list --json", bin.display()));
    assert_eq!(code, Some(0), "{listed}");
    assert!(
        !listed.contains(mesh.as_str()),
        "another user sees the mesh: {listed}"
    );
    let (code, inspected) = as_nobody(&format!(
        "'{}' inspect {} --once --json",
        bin.display(),
        mesh.as_str()
    ));
    assert_ne!(code, Some(0), "another user attached: {inspected}");
    drop(launcher);
}

#[test]
fn a_flipped_byte_in_a_flight_log_is_found_and_its_record_named() {
    let dir = scratch("flip");
    let (code, _, err) = run(&["start", "--quiet", "--out", &dir.to_string_lossy()]);
    assert_eq!(code, Some(0), "{err}");
    let log = dir.join("flight.log");
    let clean = std::fs::read(&log).unwrap();
    // Twenty flips spread over the records (past the header).
    for i in 1..=20 {
        let mut bad = clean.clone();
        let pos = 200 + (clean.len() - 400) * i / 21;
        bad[pos] ^= 0x08;
        std::fs::write(&log, &bad).unwrap();
        for cmd in [
            vec!["replay", &*log.to_string_lossy(), "--check"],
            vec!["report", &*dir.to_string_lossy()],
        ] {
            let (code, _, err) = run(&cmd);
            assert_ne!(code, Some(0), "flip at byte {pos} passed {cmd:?}");
            assert!(err.contains("record") && err.contains("corrupt"), "{err}");
        }
    }
    std::fs::write(&log, &clean).unwrap();
}

#[test]
fn a_service_busy_in_a_loop_that_never_returns_is_replaced() {
    // The predictor trains in line for ever (no stopping rule can end it): its CPU time keeps
    // growing, its heartbeat stops. After `busy_timeout_s` it is replaced; it does the same
    // again, and the start limit ends the mission with the reason.
    let mission = r#"
[mission]
name = "busy-predictor"
duration_s = 600.0

[plant]
start = [0.0, 0.0, 14.0]

[camera]
fov_deg = 120.0

[target]
behaviour = "figure8"

[planner]
cruise_altitude = 14.0

[predictor]
delay = 1
buffer = 2000

[predictor.lm]
epochs = 1000000
goal = 0.0
min_grad = 0.0
max_fail = 1000000

[launcher]
health_check_timeout_s = 0.5
busy_timeout_s = 2.0
max_restarts = 1
"#;
    let file = scratch("busy.toml");
    std::fs::write(&file, mission).unwrap();
    let dir = scratch("busy");
    let (code, _, err) = run(&[
        "start",
        &file.to_string_lossy(),
        "--quiet",
        "--out",
        &dir.to_string_lossy(),
    ]);
    assert!(
        err.contains("predictor silent for") && err.contains("while busy: replacing it"),
        "{err}"
    );
    assert_eq!(code, Some(1), "{err}");
    let s = summary(&dir);
    assert_eq!(s["outcome"], "failed");
    assert!(s["failure"].as_str().unwrap().contains("predictor"), "{s}");
}
