//! What a careless user does to a mission, done by the real binary: close its standard output,
//! start a second launcher into the same run folder, hand it values out of range; and a check
//! over the flight log itself (not the recorder's counter) that the recorder lost nothing.

use crate::common;

use crate::common::root::{needs_root, SmallDisk};
use crate::common::{oats, run, summary, Proc};
use oats_shared::flight_log::{self, LogTopic};
use std::collections::{BTreeMap, BTreeSet};
use std::io::{BufRead, BufReader};
use std::os::unix::fs::PermissionsExt;
use std::path::PathBuf;
use std::time::Duration;

/// The root-only tests are `#[ignore]`d, and run by `.ci/run` (as root) with `--run-ignored all`:
/// run without root, they fail saying why, never pass unrun.
fn scratch(name: &str) -> PathBuf {
    common::scratch("hardening-test", name)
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
    let mut cmd = oats();
    cmd.args(["start", "--out", &dir.to_string_lossy()]);
    let (launcher, stdout) = Proc::spawn_with_stdout(cmd);
    let mut lines = BufReader::new(stdout).lines();
    for _ in 0..2 {
        assert!(lines.next().unwrap().unwrap().contains("tick"));
    }
    drop(lines);
    let (code, _, stderr) = launcher.finish();
    assert_eq!(code, Some(0), "{stderr}");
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
    assert_eq!(
        code,
        Some(2),
        "the first flight's folder is not overwritten: {err}"
    );
    assert!(err.contains("--overwrite"), "{err}");
    let (code, _, err) = run(&[
        "start",
        "--quiet",
        "--duration",
        "2",
        "--out",
        &d,
        "--overwrite",
    ]);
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
    // The command line's overrides meet the file's ranges, named by their flag.
    for (flag, value, range) in [
        ("--speed", "1e-300", "expected 0.01 to 1000"),
        ("--speed", "2000", "expected 0.01 to 1000"),
        ("--duration", "1e9", "expected 0.05 to 86400"),
        ("--duration", "NaN", "expected 0.05 to 86400"),
    ] {
        let (code, _, err) = run(&["start", flag, value, "--quiet"]);
        assert_eq!(code, Some(2), "{flag} {value}: {err}");
        assert!(
            err.contains(&format!("{flag} {value}: ")) && err.contains(range),
            "{flag} {value}: {err}"
        );
    }
    // Inputs are read with a limit, and implausible values are refused with their line.
    let (code, _, err) = run(&["config", "/dev/zero"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("/dev/zero") && err.contains("a device, not a regular file"),
        "{err}"
    );
    // A FIFO would block `oats config` until a writer came: refused at once.
    let fifo = scratch("mission.fifo");
    let c = std::ffi::CString::new(fifo.to_string_lossy().as_bytes()).unwrap();
    // SAFETY: a valid NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    let (code, _, err) = run(&["config", &fifo.to_string_lossy()]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("a FIFO"), "{err}");
    std::fs::remove_file(&fifo).unwrap();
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
    let dir = common::default_flight();
    let log = flight_log::read(std::fs::File::open(dir.join("flight.log")).unwrap()).unwrap();
    assert!(!log.truncated);
    let mut ticks: BTreeMap<LogTopic, BTreeSet<u64>> = BTreeMap::new();
    for r in &log.records {
        ticks.entry(r.topic()).or_default().insert(r.header().tick);
    }
    let last = summary(dir)["ticks"].as_u64().unwrap() - 1;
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
    let stem = "esig";
    common::mission()
        .set("mission", "name", &format!("\"{stem}-town-block\""))
        .write(&mission);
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
            .env(oats_shared::mesh::ROOT_ENV, &root);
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
        let launcher = Proc::spawn(cmd);
        std::thread::sleep(Duration::from_millis(delay_ms));
        launcher.signal(libc::SIGINT);
        let (status, _, stderr) = launcher.wait(common::proc::ENDS_WITHIN);
        // Before `main` runs there is no handler yet, and nothing to leave either.
        use std::os::unix::process::ExitStatusExt;
        let ended = status.code() == Some(130) || status.signal() == Some(libc::SIGINT);
        assert!(ended, "after {delay_ms} ms: {status:?} {stderr}");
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
#[ignore = "needs root: .ci/run runs it (CI runs as root)"]
fn another_user_can_neither_read_nor_write_nor_see_a_mesh() {
    needs_root("run a reader as another user");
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
fn a_flipped_byte_in_a_flight_log_is_found_and_the_good_part_still_reads() {
    let dir = scratch("flip");
    common::copy_run(common::default_flight(), &dir);
    let log = dir.join("flight.log");
    let clean = std::fs::read(&log).unwrap();
    let whole = common::run_json(&["replay", &log.to_string_lossy(), "--check"]);
    let records = whole["records"].as_u64().unwrap();
    let mut read_on = 0;
    // Twenty flips spread over the records (past the header).
    for i in 1..=20 {
        let mut bad = clean.clone();
        let pos = 200 + (clean.len() - 400) * i / 21;
        bad[pos] ^= 0x08;
        std::fs::write(&log, &bad).unwrap();
        // The check fails, naming where the log is damaged and how many records are good.
        let (code, stdout, err) = run(&["replay", &log.to_string_lossy(), "--check"]);
        assert_eq!(code, Some(1), "flip at byte {pos} passed the check: {err}");
        assert!(err.contains("good records, damaged from byte"), "{err}");
        let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
        let at = v["damaged_at_byte"].as_u64().expect("damaged_at_byte") as usize;
        assert!(at <= pos, "damage found at {at}, after the flip at {pos}");
        // Past the next sync marker the log reads on: at most a marker's stretch is lost.
        let good = v["records"].as_u64().unwrap();
        let lost = records - good;
        assert!(
            lost <= flight_log::SYNC_EVERY + 1,
            "flip at byte {pos}: {lost} of {records} records lost"
        );
        if v["damaged"][0]["read_on_from_byte"].as_u64().is_some() {
            read_on += 1;
        }
        // The report is made from the good part, with a warning.
        let (code, _, err) = run(&["report", &dir.to_string_lossy()]);
        assert_eq!(code, Some(0), "flip at byte {pos}: {err}");
        assert!(
            err.contains("warning") && err.contains("damaged from byte"),
            "{err}"
        );
    }
    assert!(read_on >= 18, "read on after only {read_on} of 20 flips");
    // 4 KB of zeros after the last record (a crash after the file grew, so no end mark): a
    // torn end, every record read.
    let end_mark = oats_shared::flight_log::END.len();
    assert!(clean.ends_with(&oats_shared::flight_log::END));
    let mut zero_tail = clean[..clean.len() - end_mark].to_vec();
    zero_tail.extend([0u8; 4096]);
    std::fs::write(&log, &zero_tail).unwrap();
    let (code, stdout, err) = run(&["replay", &log.to_string_lossy(), "--check"]);
    assert_eq!(code, Some(1), "a torn end passed the check: {err}");
    assert!(
        err.contains("ends in zeros after its last whole record"),
        "{err}"
    );
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(
        (v["records"].as_u64(), v["truncated"].as_bool()),
        (Some(records), Some(true))
    );
    assert_eq!(v["ending"], "zeros", "{v}");
    assert_eq!(v["damaged"], serde_json::json!([]), "{v}");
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

/// The poller a hostile local user runs: opens every management segment of meshes whose names
/// start with `argv[1]` read-write as soon as it appears, writes 0xff over it at once, and keeps
/// the fd. Until `argv[3]` exists it also counts how often a held fd is still the live segment
/// once that is owner-only (it was tightened after it was open to all). Writes its counts to
/// `argv[2]`. It looks the moment a file is made in /dev/shm (inotify, woken by the kernel: a
/// quicker attacker than one scanning in a loop, and it leaves the cores to the missions it
/// attacks) and at least every 2 ms besides.
const SHM_POLLER: &str = r#"
import ctypes, json, os, select, sys
prefix, out, stop = sys.argv[1], sys.argv[2], sys.argv[3]
libc = ctypes.CDLL(None, use_errno=True)
IN_CREATE, IN_MOVED_TO, IN_ATTRIB = 0x100, 0x80, 0x4
watch = libc.inotify_init1(os.O_NONBLOCK)
assert watch >= 0 and libc.inotify_add_watch(watch, b'/dev/shm', IN_CREATE | IN_MOVED_TO | IN_ATTRIB) >= 0
held, names, live_sealed = {}, set(), 0
while not os.path.exists(stop):
    select.select([watch], [], [], 0.002)
    try:
        os.read(watch, 1 << 16)
    except BlockingIOError:
        pass
    for e in os.scandir('/dev/shm'):
        if not (e.name.startswith(prefix) and e.name.endswith('global_mgmt')):
            continue
        names.add(e.name)
        path = '/dev/shm/' + e.name
        try:
            fd = os.open(path, os.O_RDWR)
        except OSError:
            continue
        key = (e.name, os.fstat(fd).st_ino)
        if key in held:
            os.close(fd)
            continue
        held[key] = fd
        try:
            os.pwrite(fd, b'\xff' * 16, 0)
        except OSError:
            pass
    for (name, ino) in held:
        try:
            st = os.stat('/dev/shm/' + name)
        except OSError:
            continue
        if st.st_ino == ino and st.st_mode & 0o077 == 0:
            live_sealed += 1
json.dump({'seen': len(names), 'obtained': len(held), 'live_sealed': live_sealed}, open(out, 'w'))
"#;

#[test]
#[ignore = "needs root: .ci/run runs it (CI runs as root)"]
fn another_user_polling_the_shared_memory_never_opens_a_segment() {
    needs_root("run the poller as another user");
    let dir = scratch("shm-race");
    std::fs::create_dir_all(&dir).unwrap();
    // `nobody` reaches the folder and writes its counts there.
    let parent = dir.parent().unwrap();
    std::fs::set_permissions(parent, std::fs::Permissions::from_mode(0o755)).unwrap();
    std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o777)).unwrap();
    let (script, out, stop) = (dir.join("poll.py"), dir.join("poll.json"), dir.join("stop"));
    std::fs::write(&script, SHM_POLLER).unwrap();
    std::fs::set_permissions(&script, std::fs::Permissions::from_mode(0o644)).unwrap();
    // A mission name of its own: the poller attacks this test's meshes, no other test's.
    let mission = dir.join("zqxr.toml");
    std::fs::write(
        &mission,
        "[mission]\nname = \"zqxr-race\"\nduration_s = 1.0\n",
    )
    .unwrap();
    // The system Python (a pyenv shim under /root is not for nobody to run), as nobody
    // (setpriv, util-linux).
    let mut cmd = std::process::Command::new("setpriv");
    cmd.args([
        "--reuid=65534",
        "--regid=65534",
        "--clear-groups",
        "--",
        "/usr/bin/python3",
    ])
    .arg(&script)
    .args([
        "oats_zqxr-",
        &out.to_string_lossy(),
        &stop.to_string_lossy(),
    ]);
    let poller = Proc::spawn(cmd);
    let m = mission.to_string_lossy().into_owned();
    // The runs in a folder of root's alone (a run folder is refused under one others may write).
    let runs = scratch("shm-race-runs");
    std::fs::create_dir_all(&runs).unwrap();
    // Thirty starts, each a new mesh whose segment the poller races for (it reacts as the
    // kernel makes the file).
    for k in 0..30 {
        let o = runs.join(format!("run-{k}"));
        let (code, _, stderr) = run(&["start", &m, "--quiet", "--out", &o.to_string_lossy()]);
        assert_eq!(code, Some(0), "start {k}: {stderr}");
    }
    std::fs::write(&stop, "").unwrap();
    let (status, _, stderr) = poller.wait(common::proc::ENDS_WITHIN);
    assert!(status.success(), "the poller failed: {status}: {stderr}");
    let counts: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    println!("shm poller against 30 starts: {counts}");
    assert_eq!(counts["obtained"], 0, "{counts}");
    assert!(
        counts["seen"].as_u64().unwrap() >= 15,
        "the poller looked: {counts}"
    );
    assert_eq!(counts["live_sealed"], 0, "{counts}");
    let left: Vec<String> = std::fs::read_dir(oats_shared::mesh::SHM_DIR)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("oats_zqxr-"))
        .collect();
    assert!(left.is_empty(), "left in /dev/shm: {left:?}");
    std::fs::remove_dir_all(&dir).unwrap();
    std::fs::remove_dir_all(&runs).unwrap();
}

#[test]
#[ignore = "needs root: .ci/run runs it (CI runs as root)"]
fn planted_run_folders_and_a_linked_out_are_refused_and_nothing_is_written_through_them() {
    needs_root("plant files as another user");
    // A shared working directory where `nobody` planted runs/town-block-<now…now+20>, each
    // with flight.log and summary.json linking to files of root's.
    let shared = scratch("planted");
    std::fs::create_dir_all(&shared).unwrap();
    std::fs::set_permissions(
        shared.parent().unwrap(),
        std::fs::Permissions::from_mode(0o755),
    )
    .unwrap();
    std::fs::set_permissions(&shared, std::fs::Permissions::from_mode(0o777)).unwrap();
    let secret = scratch("planted-secret");
    std::fs::create_dir_all(&secret).unwrap();
    let (log_target, summary_target) = (secret.join("flight.log"), secret.join("summary.json"));
    std::fs::write(&log_target, "root's own").unwrap();
    std::fs::write(&summary_target, "root's own").unwrap();
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_secs();
    let (code, planted) = as_nobody(&format!(
        "cd '{}' && mkdir -m 777 runs && for s in $(seq {now} {}); do d=runs/town-block-$s; \
         mkdir -m 777 $d && ln -s '{}' $d/flight.log && ln -s '{}' $d/summary.json; done",
        shared.display(),
        now + 20,
        log_target.display(),
        summary_target.display()
    ));
    assert_eq!(code, Some(0), "planting: {planted}");
    let out = oats()
        .current_dir(&shared)
        .args(["start", "--quiet", "--duration", "2"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("runs") && stderr.contains("uid 65534"),
        "{stderr}"
    );
    // A --out that is a link to another user's folder, with --overwrite too.
    let theirs = scratch("planted-theirs");
    std::fs::create_dir_all(theirs.join("restart")).unwrap();
    std::fs::write(theirs.join("restart/notes.txt"), "theirs").unwrap();
    std::fs::write(theirs.join("flight.log"), "their flight").unwrap();
    let link = scratch("planted-link");
    std::os::unix::fs::symlink(&theirs, &link).unwrap();
    let l = link.to_string_lossy().into_owned();
    for extra in [&[][..], &["--overwrite"][..]] {
        let mut args = vec!["start", "--quiet", "--duration", "2", "--out", &l];
        args.extend_from_slice(extra);
        let (code, _, stderr) = run(&args);
        assert_eq!(code, Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains("symbolic link"), "{stderr}");
    }
    assert_eq!(std::fs::read_to_string(&log_target).unwrap(), "root's own");
    assert_eq!(
        std::fs::read_to_string(&summary_target).unwrap(),
        "root's own"
    );
    assert_eq!(
        std::fs::read_to_string(theirs.join("restart/notes.txt")).unwrap(),
        "theirs"
    );
    assert_eq!(
        std::fs::read_to_string(theirs.join("flight.log")).unwrap(),
        "their flight"
    );
    std::fs::remove_file(&link).unwrap();
    for d in [&shared, &secret, &theirs] {
        std::fs::remove_dir_all(d).unwrap();
    }
}

#[test]
#[ignore = "needs root: .ci/run runs it (CI runs as root)"]
fn a_full_disk_stops_the_log_not_the_flight() {
    needs_root("mount a small file system");
    let disk = SmallDisk::mount(scratch("small-disk"), "2m");
    let out = disk.0.join("run");
    let o = out.to_string_lossy().into_owned();
    // Real time (× 4): the chain runs on the clock, as on a vehicle; 2 MB fill in ~600 ticks.
    let launcher = Proc::start(&[
        "start",
        "--speed",
        "4",
        "--duration",
        "60",
        "--quiet",
        "--json",
        "--out",
        &o,
    ]);
    // While it flies on, the launcher's heartbeat says the log stopped (the inspector shows
    // it).
    let said = common::eventually(
        "the heartbeat saying the log stopped",
        Duration::from_secs(40),
        || {
            let mesh = std::fs::read_to_string(out.join("mesh.id")).ok()?;
            let (_, snap, _) = run(&["inspect", mesh.trim(), "--once", "--json"]);
            let snap: serde_json::Value = serde_json::from_str(&snap).unwrap_or_default();
            let launcher = &snap["services"]["launcher"];
            (launcher["log"] == "stopped").then(|| launcher.clone())
        },
    );
    assert!(
        said["log_good_to_tick"].as_u64().is_some(),
        "the heartbeat never said the log stopped: {said}"
    );
    let (status, lines, stderr) = launcher.wait(Duration::from_secs(60));
    assert_eq!(
        status.code(),
        Some(5),
        "the exit says the log is incomplete: {stderr}"
    );
    assert!(stderr.contains("logging stopped"), "{stderr}");
    let s = common::last_json(&lines);
    assert_eq!(s["outcome"], "completed", "{s}");
    assert_eq!(s["ticks"], 1200, "flew to its end: {s}");
    let at = s["log_incomplete_at_tick"]
        .as_u64()
        .expect("log_incomplete_at_tick");
    assert!(at > 0 && at < 1200, "{s}");
    assert_eq!(said["log_good_to_tick"].as_u64(), Some(at), "{said}");
    // The summary is kept: in the run folder, or where stderr says.
    let fallback =
        std::env::temp_dir().join(format!("oats-summary-{}.json", s["mesh"].as_str().unwrap()));
    let kept = std::fs::read_to_string(out.join("summary.json"))
        .or_else(|_| std::fs::read_to_string(&fallback))
        .expect("a summary written somewhere");
    assert!(kept.contains("log_incomplete_at_tick"), "{kept}");
    let _ = std::fs::remove_file(&fallback);
    // The log holds every tick up to where it stopped.
    let log = out.join("flight.log");
    let (_, check, err) = run(&["replay", &log.to_string_lossy(), "--check"]);
    let check: serde_json::Value =
        serde_json::from_str(&check).unwrap_or_else(|e| panic!("{e}: {err}"));
    let last = check["last_tick"].as_u64().expect("last_tick");
    assert!(
        last >= at,
        "log good up to {last}, stopped at {at}: {check}"
    );
}

#[test]
fn the_launchers_memory_does_not_grow_with_the_mission() {
    // Its figures stream (running quantiles, predictions scored as their tick comes), and so
    // do the report and the log's readers: ten times the flight, the same memory.
    // (2,000 and 20,000 ticks: the launcher before this held ~150 MB more at 50,000, ~3 KB a
    // tick, so ~60 MB more at 20,000 over a peak of ~20 MB.)
    let v = common::run_json(&["bench", "soak", "--ticks", "2000,20000", "--json"]);
    let soaks = v["soaks"].as_array().expect("two soaks");
    let figure = |i: usize, key: &str| soaks[i][key].as_f64().unwrap_or(f64::NAN);
    for (i, ticks) in [2_000.0, 20_000.0].into_iter().enumerate() {
        assert_eq!(soaks[i]["outcome"], "completed", "{v}");
        assert_eq!(figure(i, "ticks"), ticks, "{v}");
        assert!(figure(i, "peak_rss_mb") > 1.0, "no memory read: {v}");
    }
    // The long flight was really flown and logged whole: ten times the log.
    let logs = figure(1, "log_mb") / figure(0, "log_mb");
    assert!((9.0..11.0).contains(&logs), "logs {logs}× apart: {v}");
    let grown = figure(1, "peak_rss_mb") / figure(0, "peak_rss_mb");
    assert!(
        grown <= 1.10,
        "the launcher's peak grew {grown}× with the mission: {v}"
    );
}
