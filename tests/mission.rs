//! Multi-process mission tests: `oats start` with the real service processes, real shared
//! memory and real signals; each mission on its own mesh instance and run folder.

use crate::common;

use crate::common::{run, services, summary, tick_of, Proc};
use oats_shared::MeshId;
use std::path::{Path, PathBuf};
use std::time::Duration;

const DONE: Duration = Duration::from_secs(120);

fn scratch(name: &str) -> PathBuf {
    common::scratch("mission-test", name)
}

/// The default mission, lasting `seconds` simulated seconds; with `goto`, a go-to mission
/// across the town block instead of tracking (the supervision tests judge the mesh, not how
/// well a random car is kept in view).
fn mission_file(name: &str, seconds: u32, goto: bool) -> String {
    let mut m = common::mission().duration(seconds.into());
    if goto {
        // Seed 7's car drives through the camera's view of this goal early on, so the
        // predictor has trained (and saved weights) by the time the tests interfere. A short
        // coordinate buffer (t_fill = 40 · 5 ticks = 10 s), so the predictor trains on the
        // few seconds the car is in view from the goal.
        m = m
            .goto([-5.0, -5.0, 10.0])
            .seed(7)
            .set("predictor", "buffer", "40");
    }
    m.write(scratch(&format!("{name}.toml")))
        .to_string_lossy()
        .into_owned()
}

/// After a mission: no file of its mesh left, the flight log whole and readable.
fn assert_clean(dir: &Path) {
    let id = std::fs::read_to_string(dir.join("mesh.id")).unwrap();
    let mesh = MeshId::new(id.trim()).unwrap();
    assert!(mesh.files().is_empty(), "left behind: {:?}", mesh.files());
    let log = oats_shared::flight_log::read(std::fs::File::open(dir.join("flight.log")).unwrap())
        .unwrap();
    assert!(!log.records.is_empty());
}

fn alive(pid: i32) -> bool {
    // A zombie still answers kill(0); read its state instead.
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|s| !s.contains(") Z "))
}

fn start(mission: &str, dir: &Path, extra: &[&str]) -> Proc {
    let d = dir.to_string_lossy().into_owned();
    let mut args = vec!["start", mission, "--out", &d];
    args.extend_from_slice(extra);
    Proc::start(&args)
}

/// A lockstep mission held at `tick` (a test acts on it there, then releases it: at 15,000
/// ticks/s a mission waited for by its progress lines is over before the test acts).
fn held_at(tick: u64, mission: &str, dir: &Path) -> Proc {
    let d = dir.to_string_lossy().into_owned();
    Proc::held_at(tick, &["start", mission, "--quiet", "--out", &d])
}

#[test]
fn the_default_mission_completes_without_collision_and_is_deterministic() {
    let a = common::default_flight();
    let b = scratch("default-b");
    let (code, _, err) = run(&["start", "--quiet", "--out", &b.to_string_lossy()]);
    assert_eq!(code, Some(0), "{err}");
    for dir in [a, &b] {
        assert_clean(dir);
    }
    let (sa, sb) = (summary(a), summary(&b));
    assert_eq!(sa["outcome"], "completed");
    assert_eq!(sa["ticks"], 2400);
    assert_eq!(sa["collisions"], 0);
    assert!(
        sa["min_clearance_m"].as_f64().unwrap() >= 1.5,
        "the margin held"
    );
    // The published predictions, scored against the truth (measured 1.1 m at this seed).
    let e6d = sa["E6d"].as_f64().expect("predictions were scored");
    assert!(e6d < 2.5, "E6d {e6d}");
    let models = &sa["models"];
    for m in ["ann", "cv", "ca"] {
        assert!(models[m]["E6d"].as_f64().is_some(), "{m}: {models}");
    }
    assert_eq!(
        sa["digest"], sb["digest"],
        "equal seeds, equal flights; restarts {} and {}",
        sa["restarts"], sb["restarts"]
    );
    for key in [
        "visible_fraction",
        "occlusions",
        "longest_occlusion_s",
        "E2d",
        "E4d",
        "E6d",
        "retrains",
        "restarts",
        "deadline_misses",
        "latency",
        "wall_s",
        "ticks_per_s",
    ] {
        assert!(!sa[key].is_null(), "summary lacks {key}");
    }
    assert!(sa["latency"]["end_to_end"]["p50_us"].as_f64().unwrap() > 0.0);
    let log =
        oats_shared::flight_log::read(std::fs::File::open(a.join("flight.log")).unwrap()).unwrap();
    assert_eq!(
        log.records.len() as u64,
        sa["flight_log_records"].as_u64().unwrap()
    );
    assert!(!log.truncated);
    // Another seed flies another flight.
    let c = scratch("default-c");
    let (code, _, _) = run(&[
        "start",
        "--quiet",
        "--seed",
        "8",
        "--out",
        &c.to_string_lossy(),
    ]);
    assert_eq!(code, Some(0));
    assert_ne!(summary(&c)["digest"], sa["digest"]);
}

#[test]
fn every_service_killed_mid_mission_is_restarted_and_the_mission_completes() {
    // The predictor killed once it has trained (its first weights are saved between ticks
    // 4,500 and 5,000 of this flight), the others at tick 1,500 of a flight half as long.
    let (long, short) = (
        mission_file("kill", 300, true),
        mission_file("kill-short", 150, true),
    );
    for victim in ["tracker", "predictor", "planner", "afcs-bridge", "plant"] {
        let dir = scratch(&format!("kill-{victim}"));
        let (mission, at, ticks) = if victim == "predictor" {
            (&long, 5200, 6000)
        } else {
            (&short, 1500, 3000)
        };
        let launcher = held_at(at, mission, &dir);
        if victim == "predictor" {
            // Kill it only once it has weights to come back with.
            let weights = dir.join("weights.bin");
            common::eventually("the predictor's weights", DONE, || {
                weights.exists().then_some(())
            });
        }
        let (_, pid) = services(launcher.pid())
            .into_iter()
            .find(|(n, _)| n == victim)
            .expect("the service runs");
        // SAFETY: the PID of a process the launcher (our child) started and still runs.
        unsafe { libc::kill(pid, libc::SIGKILL) };
        launcher.release();
        let (status, _, stderr) = launcher.wait(DONE);
        assert_eq!(status.code(), Some(0), "{victim}: {stderr}");
        let s = summary(&dir);
        assert_eq!(s["outcome"], "completed", "{victim}");
        assert_eq!(s["collisions"], 0, "{victim}");
        assert_eq!(s["restarts"][victim], 1, "{victim}: {}", s["restarts"]);
        assert_eq!(s["ticks"], ticks);
        match victim {
            "predictor" | "tracker" | "planner" | "afcs-bridge" => {
                assert!(stderr.contains("replayed its journal"), "{stderr}")
            }
            "plant" => assert!(stderr.contains("resumed from its checkpoint"), "{stderr}"),
            _ => {}
        }
        assert_clean(&dir);
    }
}

#[test]
fn a_stopped_service_is_caught_by_the_heartbeat_deadline_and_replaced() {
    let dir = scratch("sigstop");
    let launcher = held_at(1000, &mission_file("stop", 200, true), &dir);
    let (_, pid) = services(launcher.pid())
        .into_iter()
        .find(|(n, _)| n == "planner")
        .unwrap();
    // SAFETY: as above.
    unsafe { libc::kill(pid, libc::SIGSTOP) };
    launcher.release();
    let (status, _, stderr) = launcher.wait(DONE);
    assert_eq!(status.code(), Some(0), "{stderr}");
    assert!(stderr.contains("planner silent for"), "{stderr}");
    let s = summary(&dir);
    assert_eq!(s["outcome"], "completed");
    assert_eq!(s["restarts"]["planner"], 1);
    assert!(s["deadline_misses"]["planner"].as_u64().unwrap() >= 1);
    assert!(!alive(pid), "the stopped planner was ended");
    assert_clean(&dir);
}

#[test]
fn sigint_to_the_launcher_stops_everything_and_exits_130() {
    let dir = scratch("sigint");
    let launcher = held_at(2000, &mission_file("sigint", 600, false), &dir);
    let children = services(launcher.pid());
    assert_eq!(children.len(), 5, "{children:?}");
    for (name, pid) in &children {
        // Each process names itself, so `ps` and `top` tell them apart.
        let comm = std::fs::read_to_string(format!("/proc/{pid}/comm")).unwrap();
        let short = if name == "afcs-bridge" { "afcs" } else { name };
        assert_eq!(comm.trim(), format!("oats-{short}"));
    }
    launcher.signal(libc::SIGINT);
    let (status, _, stderr) = launcher.wait(Duration::from_secs(20));
    assert_eq!(status.code(), Some(130), "{stderr}");
    for (name, pid) in children {
        assert!(!alive(pid), "{name} ({pid}) still runs");
    }
    let s = summary(&dir);
    assert_eq!(s["outcome"], "interrupted");
    assert!(s["ticks"].as_u64().unwrap() < 12000);
    assert_clean(&dir);
}

#[test]
fn two_missions_in_parallel_fly_as_they_fly_alone() {
    let solo = common::default_flight();
    let (a, b) = (scratch("par-a"), scratch("par-b"));
    let pa = start("--quiet", &a, &[]);
    let pb = start("--quiet", &b, &[]);
    for p in [pa, pb] {
        let (status, _, stderr) = p.wait(DONE);
        assert_eq!(status.code(), Some(0), "{stderr}");
    }
    let d = summary(solo)["digest"].clone();
    assert_eq!(summary(&a)["digest"], d);
    assert_eq!(summary(&b)["digest"], d);
    assert_clean(&a);
    assert_clean(&b);
}

#[test]
fn a_nan_command_injected_into_the_mesh_is_rejected_by_the_plant() {
    let dir = scratch("nan");
    let launcher = held_at(1000, &mission_file("nan", 200, true), &dir);
    let mesh = std::fs::read_to_string(dir.join("mesh.id")).unwrap();
    let (code, _, err) = run(&["probe", "inject-nan", "--mesh", mesh.trim()]);
    assert_eq!(code, Some(0), "{err}");
    launcher.release();
    let (status, _, stderr) = launcher.wait(DONE);
    assert_eq!(status.code(), Some(0), "{stderr}");
    let s = summary(&dir);
    assert_eq!(s["rejected"]["plant"], 1, "{}", s["rejected"]);
    assert_eq!(s["collisions"], 0);
    assert_eq!(s["outcome"], "completed");
}

#[test]
fn a_bad_mission_file_exits_2_with_its_location() {
    let path = scratch("bad.toml");
    std::fs::write(&path, "[mission]\nduration_s = -5\n").unwrap();
    let (code, _, stderr) = run(&["start", &path.to_string_lossy()]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(
        stderr.contains("bad.toml:2:14: field `mission.duration_s`"),
        "{stderr}"
    );
    let (code, _, stderr) = run(&["start", "--speed", "fast"]);
    assert_eq!(code, Some(2), "{stderr}");
}

#[test]
fn a_real_time_run_is_paced_by_the_wall_clock() {
    let dir = scratch("realtime");
    let mission = mission_file("realtime", 10, false);
    let (code, _, stderr) = run(&[
        "start",
        &mission,
        "--speed",
        "20",
        "--quiet",
        "--out",
        &dir.to_string_lossy(),
    ]);
    assert_eq!(code, Some(0), "{stderr}");
    let s = summary(&dir);
    assert_eq!(s["ticks"], 200);
    assert_eq!(s["collisions"], 0);
    // 10 simulated seconds at 20x cannot take less than half a second of wall time.
    assert!(s["wall_s"].as_f64().unwrap() >= 0.45, "{}", s["wall_s"]);
    assert_clean(&dir);
    let (code, _, stderr) = run(&["start", &mission, "--speed", "-3"]);
    assert_eq!(code, Some(2), "{stderr}");
}

#[test]
fn only_evaluation_reads_the_ground_truth() {
    let dir = scratch("truth");
    let launcher = held_at(200, &mission_file("truth", 200, false), &dir);
    let mesh = std::fs::read_to_string(dir.join("mesh.id")).unwrap();
    let (code, stdout, err) = run(&["probe", "readers", "--mesh", mesh.trim()]);
    assert_eq!(code, Some(0), "{err}");
    let r: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    // The estimate has its real readers (the planner and the recorder), so the listing works...
    assert_eq!(
        r["target_estimate"],
        serde_json::json!(["launcher", "planner"]),
        "{r}"
    );
    // ...and the truth is read by the recorder alone: never by the predictor or the planner.
    assert_eq!(r["target_truth"], serde_json::json!(["launcher"]), "{r}");
    launcher.signal(libc::SIGINT);
    let (status, _, _) = launcher.wait(DONE);
    assert_eq!(status.code(), Some(130));
    assert_clean(&dir);
}

#[test]
fn a_killed_launcher_takes_its_services_with_it() {
    let dir = scratch("launcher-killed");
    let mut launcher = start(
        &mission_file("launcher-killed", 3000, true),
        &dir,
        &["--speed", "1"],
    );
    launcher.wait_for("tick 20", DONE, |l| tick_of(l).is_some_and(|t| t >= 20));
    let pids: Vec<i32> = services(launcher.pid())
        .into_iter()
        .map(|(_, p)| p)
        .collect();
    assert_eq!(pids.len(), 5, "{pids:?}");
    // Removes, pass or fail, what only the launcher would have removed.
    let id = std::fs::read_to_string(dir.join("mesh.id")).unwrap();
    let _mesh = common::TestMesh(MeshId::new(id.trim()).unwrap());
    // SAFETY: the PID of our own child, the launcher; it cannot clean up after SIGKILL.
    unsafe { libc::kill(launcher.pid(), libc::SIGKILL) };
    let until = std::time::Instant::now() + Duration::from_secs(10);
    while pids.iter().any(|p| alive(*p)) {
        if std::time::Instant::now() > until {
            let left: Vec<i32> = pids.iter().copied().filter(|p| alive(*p)).collect();
            for p in &left {
                // SAFETY: PIDs of the services this test's launcher started.
                unsafe { libc::kill(*p, libc::SIGKILL) };
            }
            panic!("services outlived their launcher: {left:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let (status, _, _) = launcher.wait(DONE);
    assert_eq!(status.code(), None, "killed by a signal");
}

/// The newest vehicle state's tick in the flight log `log` (as far as it reads).
fn newest_state(log: &Path) -> Option<u64> {
    let read = oats_shared::flight_log::read(std::fs::File::open(log).ok()?).ok()?;
    read.records
        .iter()
        .filter(|r| r.topic() == oats_shared::flight_log::LogTopic::VehicleState)
        .map(|r| r.header().tick)
        .max()
}

#[test]
fn a_held_missions_log_is_on_disk_within_a_second_and_survives_its_launchers_sigkill() {
    // Held, nothing more is recorded: the last records sat in the writer's buffer until the
    // end; now they are handed to the kernel within `FLUSH_AFTER` (1 s), where a SIGKILL of
    // the launcher cannot lose them.
    let dir = scratch("launcher-killed-log");
    let d = dir.to_string_lossy().into_owned();
    let mission = mission_file("launcher-killed-log", 300, true);
    let mut launcher = Proc::start_with(
        &["start", &mission, "--quiet", "--out", &d],
        &[("OATS_HOLD_AT", "1000")],
    );
    let line = launcher.wait_for("the hold", DONE, |l| l.starts_with("oats: held at tick"));
    let held = tick_of(&line).expect("held at tick K");
    let log = dir.join("flight.log");
    common::eventually(
        &format!("tick {held} in the flight log's file"),
        Duration::from_secs(5),
        || newest_state(&log).filter(|k| *k >= held),
    );
    let id = std::fs::read_to_string(dir.join("mesh.id")).unwrap();
    let _mesh = common::TestMesh(MeshId::new(id.trim()).unwrap());
    launcher.signal(libc::SIGKILL);
    let (status, _, _) = launcher.wait(DONE);
    assert_eq!(status.code(), None, "killed by a signal");
    assert!(newest_state(&log) >= Some(held), "after the SIGKILL too");
    // The check reads it and says it was cut off (never closed, whether it ends between two
    // records or inside one), and the report is made from it.
    let (code, stdout, stderr) = run(&["replay", &log.to_string_lossy(), "--check"]);
    assert_eq!(code, Some(1), "{stderr}");
    let check: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert!(check["records"].as_u64().unwrap() > 5000, "{check}");
    assert_eq!(check["truncated"], true, "{check}");
    let (code, _, stderr) = run(&["report", &d]);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(dir.join("map.svg").exists());
}

/// The digests of the default mission and the Fig. 2 go-to missions: a refactoring of the mesh
/// must fly the very same flights. (A change meant to alter the flights updates these, and
/// says so. Last: the planner publishes its waypoints up to two steps apart over a path twice
/// as long (`oats_planner::LOOK_AHEAD_STRIDE`), so the helicopter flies faster, which changes
/// every mission (before: f17d81dbcb54660d, 4dcfecf1b8e985c5, ed5ca91955ac2763,
/// 17b7f11cbc5ef23c). Before that: the simulated car looks along the whole of its way ahead and never steps into
/// a building, drives under a power line, and keeps to `target.area_radius_m`, which changes
/// the default mission (before: 047220ab27c75f1c) and not the go-to ones. Before that: the viewpoint looks 4 s ahead
/// instead of 3 s, which changed the default mission (before: eacbe7ca3a2a76fa). Before that: the hidden target's
/// estimate is held to what the camera saw
/// (`predictor.hidden = "held"`), which changes the Fig. 2 go-to missions' estimates and not the
/// default mission; with `hidden = "fill_in"` they fly 49e0345607193159, ffd7a0ffda2bddfe,
/// eca60c55caa94249 as before it. Before that: the overfly climbs on the way where the profile ahead asks for it (45°
/// steps, looking ahead along the crow line), which changes the Fig. 2 go-to missions and not
/// the default one; before it they flew c5f7c3409e52344c, f65a20b5bb7ce9a0, 40f3f69ae2594be3.
/// Before the viewpoints kept the target's reachable set in view, the overfly descended on
/// the way and the path-planning behaviour changed altitude on the way, these missions flew
/// 4f915d1574ffaf06, 158627ff3e0ba11c, caf9908a247b4ac7, e80d383060da1475.)
const GOLDEN_DIGESTS: [(&str, &str); 4] = [
    ("", "cc1bc7f4f3c45300"),
    ("goto-fig2a.toml", "ee6d8e5488055096"),
    ("goto-fig2b.toml", "0e49c84cdd29725b"),
    ("goto-fig2c.toml", "4c4f8908ae5e9731"),
];

#[test]
fn the_default_and_fig2_missions_fly_their_golden_digests() {
    for (file, digest) in GOLDEN_DIGESTS {
        if file.is_empty() {
            let flown = &summary(common::default_flight())["digest"];
            assert_eq!(flown, digest, "the default mission: the flight changed");
            continue;
        }
        let dir = scratch(&format!("golden-{file}"));
        let d = dir.to_string_lossy().into_owned();
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../configs")
            .join(file);
        let p = path.to_string_lossy().into_owned();
        let (code, _, stderr) = run(&["start", &p, "--quiet", "--out", &d]);
        assert_eq!(code, Some(0), "{file}: {stderr}");
        assert_eq!(
            summary(&dir)["digest"],
            digest,
            "{file}: the flight changed"
        );
    }
}

#[test]
fn cpu_time_counts_the_mission_only_when_started_through_a_busy_parent() {
    // `cargo run` execs the binary in a process whose reaped children (the compiler) already
    // used CPU; a shell that runs a busy child for 2 s and then execs `oats` does the same.
    let fly = |through_busy_parent: bool, name: &str| {
        let dir = scratch(name);
        let oats = env!("CARGO_BIN_EXE_oats");
        let start = format!(
            "exec {oats} start --quiet --duration 60 --out {}",
            dir.display()
        );
        let script = if through_busy_parent {
            format!("sh -c 'end=$(($(date +%s) + 2)); while [ $(date +%s) -lt $end ]; do :; done'; {start}")
        } else {
            start
        };
        let out = std::process::Command::new("sh")
            .args(["-c", &script])
            .output()
            .unwrap();
        assert_eq!(
            out.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        summary(&dir)["cpu_s"]["services"].as_f64().unwrap()
    };
    let direct = fly(false, "cpu-direct");
    let busy = fly(true, "cpu-busy-parent");
    assert!(direct > 0.0);
    assert!(
        busy < 2.0 * direct + 0.05,
        "services' CPU {busy:.2} s through a busy parent, {direct:.2} s directly"
    );
}

#[test]
fn the_test_kits_mission_edits_apply_or_fail_saying_why() {
    let m = common::mission()
        .duration(30.0)
        .seed(11)
        .speed(2.0)
        .put("timing", "speed", "4.0");
    let text = m.text();
    assert!(
        text.contains("duration_s = 30.0\n") && !text.contains("120.0"),
        "{text}"
    );
    assert!(text.contains("seed = 11\n"), "{text}");
    assert_eq!(
        text.matches("speed = ").count(),
        1,
        "put sets, once: {text}"
    );
    assert!(text.contains("speed = 4.0\n"), "{text}");
    // Each edit that cannot apply says so: never a silent no-op.
    for (edit, says) in [
        (
            m.try_set("mission", "no_such_key", "1"),
            "has no `no_such_key`",
        ),
        (
            m.try_set("no_such_table", "seed", "1"),
            "no [no_such_table]",
        ),
        (m.try_add("mission", "seed", "1"), "already has `seed`"),
        (m.try_replace("not in the file", "x"), "occurs 0 times"),
        (m.try_replace("[[world.obstacle]]", "x"), "not once"),
        (m.try_table("timing", "x = 1"), "is there already"),
        (m.try_without_table("ground"), "no [ground]"),
    ] {
        let e = edit.expect_err(says);
        assert!(
            e.contains(says) && e.contains("default-mission.toml"),
            "{e}"
        );
    }
    // What the kit writes is a mission the launcher takes.
    let file = m
        .without_table("launcher")
        .table("ground", "enabled = false")
        .write(scratch("kit.toml"));
    let (code, stdout, stderr) = run(&["config", "--json", &file.to_string_lossy()]);
    assert_eq!(code, Some(0), "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["mission"]["duration_s"], 30.0, "{v}");
    assert_eq!(v["mission"]["seed"], 11, "{v}");
    assert_eq!(v["timing"]["speed"], 4.0, "{v}");
    assert_eq!(v["ground"]["enabled"], false, "{v}");
}
