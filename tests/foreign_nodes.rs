//! Nodes in other languages, as a user writes them: the wire contract `oats schema` generates
//! (a Python module, a C header, JSON), and the Python examples (`examples/python/`) attached to
//! real missions through iceoryx2's own Python bindings — an observer reading every sample, a
//! tracker and a planner in the lockstep chain in a service's place (`source = "external"`),
//! and what the launcher makes of one that stops answering.

use crate::common;

use crate::common::nodes::{example, example_with, finished, python, start_waiting};
use crate::common::{run, run_json, scratch, Proc};
use oats_shared::flight_log::{self, LogTopic};
use oats_shared::topic::Record;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

fn dir(name: &str) -> PathBuf {
    let d = scratch("foreign-nodes-test", name);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `oats schema python` into a fresh folder: where the examples import it from
/// (`OATS_SCHEMA_DIR`).
fn python_module(name: &str) -> PathBuf {
    common::nodes::schema_module(&dir(name))
}

/// The ticks of headers of one topic, each once, and their publisher's sequence numbers in the
/// order logged (a repeated tick, answered again, is logged twice).
fn ticks_and_sequences<'a>(
    headers: impl Iterator<Item = &'a oats_shared::wire::Header>,
) -> (Vec<u64>, Vec<u64>) {
    let mut ticks = Vec::new();
    let mut sequences = Vec::new();
    for h in headers {
        if ticks.last() != Some(&h.tick) {
            ticks.push(h.tick);
        }
        sequences.push(h.sequence);
    }
    (ticks, sequences)
}

/// The default mission with `[<role>] source = "external"`, and `launcher` lines added to its
/// `[launcher]` table.
fn external_mission(dir: &Path, role: &str, launcher: &str) -> PathBuf {
    let mut m = common::mission();
    for line in launcher.lines() {
        let (key, value) = line
            .split_once(" = ")
            .expect("launcher lines are key = value");
        m = m.add("launcher", key, value);
    }
    m = match m.try_add(role, "source", "\"external\"") {
        Ok(m) => m,
        Err(_) => m.table(role, "source = \"external\""),
    };
    m.write(dir.join(format!("external-{role}.toml")))
}

/// The samples of one kind among `records`, in the order logged.
fn picked<T>(records: &[Record], pick: impl Fn(&Record) -> Option<T>) -> Vec<T> {
    records.iter().filter_map(pick).collect()
}

fn log(run_dir: &Path) -> Vec<Record> {
    flight_log::read(std::fs::File::open(run_dir.join("flight.log")).unwrap())
        .unwrap()
        .records
}

#[test]
fn the_observer_reads_every_sample_of_a_live_mission_as_the_log_holds_it() {
    let module = python_module("observer-module");
    let run_dir = scratch("foreign-nodes-test", "observed");
    // Held while the observer subscribes: a lockstep mission does not wait for readers.
    let launcher = Proc::held_at(
        50,
        &[
            "start",
            "--duration",
            "30",
            "--quiet",
            "--json",
            "--out",
            &run_dir.to_string_lossy(),
        ],
    );
    // What a foreign node finds with `oats list --json`: the config and the layout.
    let listed = run_json(&["list", "--json"]);
    let mesh = std::fs::read_to_string(run_dir.join("mesh.id")).unwrap();
    let entry = listed
        .as_array()
        .expect("a list")
        .iter()
        .find(|r| r["mesh"] == mesh.trim())
        .unwrap_or_else(|| panic!("{mesh} not in {listed}"));
    let config = Path::new(entry["iceoryx2_config"].as_str().expect("iceoryx2_config"));
    assert!(
        config.starts_with(std::fs::canonicalize(&run_dir).unwrap()),
        "{entry}"
    );
    assert!(config.is_file(), "{}", config.display());
    let schema: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run_dir.join("config/schema.json")).unwrap())
            .unwrap();
    assert_eq!(entry["layout_hash"], schema["layout_hash"], "{entry}");

    let node = example(
        "observer.py",
        &module,
        &[
            &run_dir.to_string_lossy(),
            "--topic",
            "vehicle_state",
            "--topic",
            "target_estimate",
            "--json",
            "--stats",
        ],
        "subscribed",
    );
    launcher.release();
    let (status, lines, err) = launcher.wait(Duration::from_secs(120));
    assert!(status.success(), "{err}");
    let digest = common::last_json(&lines)["digest"].clone();
    let mut seen: Vec<serde_json::Value> = Vec::new();
    let mut stats = serde_json::Value::Null;
    for line in node.lines() {
        let v: serde_json::Value = serde_json::from_str(&line).unwrap();
        if v.get("topic").is_some() {
            seen.push(v);
        } else {
            stats = v;
        }
    }
    // Every sample it read is the flight log's, field for field.
    let records = log(&run_dir);
    for topic in [LogTopic::VehicleState, LogTopic::TargetEstimate] {
        let logged: BTreeMap<u64, serde_json::Value> = records
            .iter()
            .filter(|r| r.topic() == topic)
            .map(|r| (r.header().tick, serde_json::to_value(r).unwrap()))
            .collect();
        let read: Vec<&serde_json::Value> =
            seen.iter().filter(|v| v["topic"] == topic.name()).collect();
        // Subscribed before the hold ended, with a buffer larger than the flight: every
        // sample from the hold to the end.
        assert!(
            read.len() >= 350,
            "{}: {} samples",
            topic.name(),
            read.len()
        );
        let last = read.last().unwrap()["header"]["tick"].as_u64().unwrap();
        assert_eq!(Some(&last), logged.keys().last());
        for v in read {
            let tick = v["header"]["tick"].as_u64().unwrap();
            let mut v = v.clone();
            v.as_object_mut().unwrap().remove("topic");
            assert_eq!(&v, &logged[&tick], "{} at tick {tick}", topic.name());
        }
    }
    assert!(stats["samples"].as_u64().unwrap() >= 700, "{stats}");
    assert!(stats["latency_us_p50"].as_f64().unwrap() > 0.0, "{stats}");
    // And the mission flew as it does unwatched.
    let plain = scratch("foreign-nodes-test", "unobserved");
    let unwatched = run_json(&[
        "start",
        "--duration",
        "30",
        "--quiet",
        "--json",
        "--out",
        &plain.to_string_lossy(),
    ]);
    assert_eq!(unwatched["digest"], digest);
}

/// The tracker example in the chain, twice: every observation in the log is its own (its noise
/// figure, its seeded noise around the truth), and the two flights are the same flight.
#[test]
fn a_tracker_in_python_takes_the_simulators_place_in_the_lockstep_chain() {
    let module = python_module("tracker-module");
    let work = dir("tracker");
    let mission = external_mission(&work, "tracker", "");
    let mut digests = Vec::new();
    for flight in ["first", "second"] {
        let run_dir = work.join(flight);
        let launcher = start_waiting(&mission, &run_dir, &["--duration", "30", "--quiet"]);
        let node = example(
            "tracker.py",
            &module,
            &[&run_dir.to_string_lossy()],
            "ready",
        );
        let ready_ns = node.ready_ns();
        let (status, lines, err) = launcher.wait(Duration::from_secs(120));
        assert!(status.success(), "{err}");
        let answered = finished(node);
        assert_eq!(answered["answered"], 600, "{answered}");
        assert_eq!(answered["first"], serde_json::json!([0]), "{answered}");
        // The launcher said what the node needs.
        let mesh = std::fs::read_to_string(run_dir.join("mesh.id")).unwrap();
        assert!(
            err.contains("[tracker] source = \"external\"")
                && err.contains(&format!("OATS_MESH_ID={}", mesh.trim()))
                && err.contains(&format!("OATS_RUN_DIR={}", run_dir.display()))
                && err.contains("config/iceoryx2.toml"),
            "{err}"
        );
        let summary = common::last_json(&lines);
        assert_eq!(summary["outcome"], "completed", "{summary}");
        digests.push(summary["digest"].clone());
        let records = log(&run_dir);
        let truth: BTreeMap<u64, oats_shared::wire::TargetTruth> = picked(&records, |r| match r {
            Record::TargetTruth(t) => Some(*t),
            _ => None,
        })
        .into_iter()
        .map(|t| (t.header.tick, t))
        .collect();
        let observed = picked(&records, |r| match r {
            Record::TargetObservation(o) => Some(*o),
            _ => None,
        });
        // Held until the node was there: the first tick was published after the node began to
        // open its publisher (which the launcher waits to see).
        let first_state = records.iter().find_map(|r| match r {
            Record::VehicleState(v) => Some(v.header.publish_ns),
            _ => None,
        });
        assert!(
            first_state.unwrap() > ready_ns,
            "the plant did not wait for the node"
        );
        let (ticks, sequences) = ticks_and_sequences(observed.iter().map(|o| &o.header));
        assert_eq!(ticks, (0..600).collect::<Vec<_>>());
        // One publisher answered, in order: the node (the simulator published none).
        assert_eq!(sequences, (0..observed.len() as u64).collect::<Vec<_>>());
        let mut residuals = Vec::new();
        for o in &observed {
            let t = truth[&o.header.tick];
            assert!(
                o.is_visible() && o.noise_std_m == 0.25,
                "tick {}",
                o.header.tick
            );
            assert_eq!(
                o.header.origin_ns, t.header.origin_ns,
                "derived from the tick's header"
            );
            residuals.extend([o.position.x - t.position.x, o.position.y - t.position.y]);
        }
        let n = residuals.len() as f64;
        let mean = residuals.iter().sum::<f64>() / n;
        let std = (residuals.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / n).sqrt();
        assert!(
            mean.abs() < 0.05 && (0.2..0.3).contains(&std),
            "mean {mean}, std {std}"
        );
    }
    assert_eq!(digests[0], digests[1], "the same flight twice");
}

#[test]
fn an_external_node_that_stops_answering_fails_the_mission_naming_it() {
    let module = python_module("stopping-module");
    let work = dir("stopping");
    let mission = external_mission(&work, "tracker", "stall_timeout_s = 2.0\n");
    let run_dir = work.join("run");
    let launcher = start_waiting(&mission, &run_dir, &["--quiet"]);
    let node = example(
        "tracker.py",
        &module,
        &[&run_dir.to_string_lossy(), "--stop-after", "200"],
        "ready",
    );
    assert_eq!(finished(node)["last"], serde_json::json!([200]));
    let (status, _, err) = launcher.wait(Duration::from_secs(60));
    assert_eq!(status.code(), Some(1), "{err}");
    assert!(
        err.contains("no target_observation for tick 201")
            && err.contains("[tracker] source = \"external\" in the mission file")
            && err.contains("stopped answering after tick 200"),
        "{err}"
    );
    // It is not restarted: it is not the launcher's.
    assert!(!err.contains("restarting"), "{err}");
}

/// In real time the plant flies on without commands (it hovers on stale ones): the launcher
/// says the external topic went silent, then fails the mission once nothing is recorded for
/// the stall timeout. Nothing hangs, nothing of the mesh is left.
#[test]
fn a_real_time_mission_whose_external_tracker_is_killed_reports_it_and_ends() {
    let module = python_module("killed-module");
    let work = dir("killed");
    let mission = external_mission(&work, "tracker", "stall_timeout_s = 2.0\n");
    let run_dir = work.join("run");
    let mut launcher = start_waiting(&mission, &run_dir, &["--speed", "1", "--duration", "120"]);
    let node = example(
        "tracker.py",
        &module,
        &[&run_dir.to_string_lossy()],
        "ready",
    );
    launcher.wait_for("tick 40", Duration::from_secs(60), |l| {
        common::tick_of(l).is_some_and(|t| t >= 40)
    });
    node.kill();
    let (status, _, err) = launcher.wait(Duration::from_secs(60));
    assert_eq!(status.code(), Some(1), "{err}");
    assert!(
        err.contains("target_observation silent since tick")
            && err.contains("no target_observation for tick")
            && err.contains("[tracker] source = \"external\""),
        "{err}"
    );
    let mesh = oats_shared::MeshId::new(
        std::fs::read_to_string(run_dir.join("mesh.id"))
            .unwrap()
            .trim(),
    )
    .unwrap();
    assert!(mesh.files().is_empty(), "left behind: {:?}", mesh.files());
}

/// A planner of one's own that flies straight at the target, buildings or not: the mission
/// flies it, and the AFCS bridge's guard (ours, downstream) keeps the margin.
#[test]
fn a_naive_planner_in_python_flies_the_mission_and_the_guard_keeps_it_safe() {
    let module = python_module("planner-module");
    let work = dir("planner");
    let mission = external_mission(&work, "planner", "");
    let run_dir = work.join("run");
    let launcher = start_waiting(&mission, &run_dir, &["--duration", "60", "--quiet"]);
    // The run folder from the environment `oats start` prints, not an argument.
    let node = example_with(
        "planner.py",
        &module,
        &[],
        &[("OATS_RUN_DIR", &run_dir)],
        "ready",
    );
    let (status, lines, err) = launcher.wait(Duration::from_secs(120));
    assert!(status.success(), "{err}");
    assert_eq!(finished(node)["answered"], 1200);
    let summary = common::last_json(&lines);
    assert_eq!(summary["outcome"], "completed", "{summary}");
    assert_eq!(summary["collisions"], 0, "{summary}");
    assert_eq!(summary["margin_broken"], false, "{summary}");
    // The setpoints in the log are the node's: one waypoint 10 m above the estimate.
    let records = log(&run_dir);
    let estimates: BTreeMap<u64, oats_shared::wire::TargetEstimate> =
        picked(&records, |r| match r {
            Record::TargetEstimate(e) => Some(*e),
            _ => None,
        })
        .into_iter()
        .map(|e| (e.header.tick, e))
        .collect();
    let mut setpoints = Vec::new();
    for r in &records {
        if let Record::PlannerSetpoint(p) = r {
            let e = estimates[&p.header.tick];
            assert_eq!(p.waypoints().len(), 1);
            assert_eq!(
                (p.goal.x, p.goal.y, p.goal.z),
                (e.position.x, e.position.y, 10.0)
            );
            setpoints.push(p.header);
        }
    }
    let (ticks, _) = ticks_and_sequences(setpoints.iter());
    assert_eq!(ticks, (0..1200).collect::<Vec<_>>());
}

#[test]
fn external_sources_that_cannot_work_are_refused_naming_the_field() {
    let work = dir("refused");
    let path = work.join("m.toml");
    std::fs::write(
        &path,
        "[timing]\nspeed = 1.0\n[afcs]\nlink = \"mavlink\"\nsource = \"external\"\n",
    )
    .unwrap();
    let (code, _, err) = run(&["config", &path.to_string_lossy()]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("afcs.source") && err.contains("m.toml"),
        "{err}"
    );
    // Ground commands are the planner's to apply: not with a planner of one's own.
    std::fs::write(
        &path,
        "[planner]\nsource = \"external\"\n[ground]\nenabled = true\nlisten = [\"tcp/127.0.0.1:7447\"]\n",
    )
    .unwrap();
    let (code, _, err) = run(&["config", &path.to_string_lossy()]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("planner.source"), "{err}");
    // Waiting for external sources a mission does not have is a usage error, not a hang.
    let (code, _, err) = run(&["start", "--wait-external", "--duration", "1"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("no external source"), "{err}");
}

#[test]
fn the_python_module_refuses_a_mission_of_another_layout() {
    let module = dir("python-refuses");
    let (code, _, err) = run(&[
        "schema",
        "python",
        "--out",
        &module.join("oats_schema.py").to_string_lossy(),
    ]);
    assert_eq!(code, Some(0), "{err}");
    let run_dir = module.join("run");
    std::fs::create_dir_all(run_dir.join("config")).unwrap();
    let check = |hash: &str| {
        std::fs::write(
            run_dir.join("config/schema.json"),
            format!("{{\"layout_hash\": \"{hash}\"}}"),
        )
        .unwrap();
        python(&module)
            .current_dir(&module)
            .args([
                "-c",
                "import sys, oats_schema; oats_schema.check_run_folder(sys.argv[1])",
            ])
            .arg(&run_dir)
            .output()
            .unwrap()
    };
    let ours = run_json(&["schema", "json"])["layout_hash"]
        .as_str()
        .unwrap()
        .to_string();
    let same = check(&ours);
    assert!(
        same.status.success(),
        "{}",
        String::from_utf8_lossy(&same.stderr)
    );
    let other = check("0123456789abcdef");
    assert!(!other.status.success());
    let err = String::from_utf8_lossy(&other.stderr);
    assert!(
        err.contains("LayoutMismatch") && err.contains("0123456789abcdef") && err.contains(&ours),
        "{err}"
    );
}

/// ctypes lays out every generated class as the mesh does: each struct's size and alignment and
/// each field's offset, read from Python, equal the contract's (Rust's `size_of`/`offset_of`).
#[test]
fn the_python_classes_have_the_mesh_layout_for_every_struct() {
    let module = python_module("python-layout");
    let out = python(&module)
        .current_dir(&module)
        .args([
            "-c",
            "import ctypes, json, oats_schema as o\n\
             print(json.dumps({n: [ctypes.sizeof(c), ctypes.alignment(c), \
             {f: getattr(c, f).offset for f, _ in c._fields_}] \
             for n, c in vars(o).items() \
             if isinstance(c, type) and issubclass(c, ctypes.Structure)}))",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let python: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let contract = run_json(&["schema", "json"]);
    let structs = contract["structs"].as_array().unwrap();
    assert_eq!(python.as_object().unwrap().len(), structs.len());
    for s in structs {
        let name = s["name"].as_str().unwrap();
        let p = &python[name];
        assert_eq!((&p[0], &p[1]), (&s["size"], &s["align"]), "{name}");
        for f in s["fields"].as_array().unwrap() {
            let field = f["name"].as_str().unwrap();
            assert_eq!(p[2][field], f["offset"], "{name}.{field}");
        }
    }
}

/// A C program made from `oats schema json` prints every struct's size and every field's
/// offset as the compiler laid them out; they must be the mesh's.
#[test]
fn the_c_header_compiles_as_c_and_cpp_with_the_mesh_layout() {
    let d = dir("c-header");
    let header = d.join("oats_schema.h");
    let (code, _, err) = run(&["schema", "c", "--out", &header.to_string_lossy()]);
    assert_eq!(code, Some(0), "{err}");
    let contract = run_json(&["schema", "json"]);
    let mut program =
        String::from("#include \"oats_schema.h\"\n#include <stdio.h>\nint main(void) {\n");
    let mut expected = String::new();
    for s in contract["structs"].as_array().unwrap() {
        let name = s["name"].as_str().unwrap();
        program += &format!("    printf(\"{name} %zu\\n\", sizeof(oats_{name}));\n");
        expected += &format!("{name} {}\n", s["size"]);
        for f in s["fields"].as_array().unwrap() {
            let field = f["name"].as_str().unwrap();
            program += &format!(
                "    printf(\"{name}.{field} %zu\\n\", offsetof(oats_{name}, {field}));\n"
            );
            expected += &format!("{name}.{field} {}\n", f["offset"]);
        }
    }
    for t in contract["topics"].as_array().unwrap() {
        let upper = t["name"].as_str().unwrap().to_uppercase();
        program += &format!(
            "    printf(\"%s %s %zu\\n\", OATS_{upper}_SERVICE, OATS_{upper}_TYPE_NAME, sizeof(OATS_{upper}_STRUCT));\n"
        );
        let (service, size) = topic_of_the_mesh(t["name"].as_str().unwrap());
        expected += &format!("{service} {} {size}\n", t["type_name"].as_str().unwrap());
    }
    program += "    printf(\"%s\\n\", OATS_LAYOUT_HASH);\n    return 0;\n}\n";
    expected += &format!("{}\n", contract["layout_hash"].as_str().unwrap());
    for (compiler, source, std) in [
        ("cc", "layout.c", "-std=c11"),
        ("c++", "layout.cpp", "-std=c++17"),
    ] {
        std::fs::write(d.join(source), &program).unwrap();
        let exe = d.join(format!("{source}.out"));
        let built = Command::new(compiler)
            .args([std, "-Wall", "-Wextra", "-Werror", "-pedantic", "-o"])
            .arg(&exe)
            .arg(d.join(source))
            .current_dir(&d)
            .output()
            .unwrap_or_else(|e| panic!("this test needs a C and a C++ compiler ({compiler}: {e}); e.g. apt install build-essential"));
        assert!(
            built.status.success(),
            "{compiler}: {}",
            String::from_utf8_lossy(&built.stderr)
        );
        let out = Command::new(&exe).output().unwrap();
        assert_eq!(String::from_utf8_lossy(&out.stdout), expected, "{compiler}");
    }
}

#[test]
fn every_language_carries_the_same_contract_version_and_layout_hash() {
    let contract = run_json(&["schema", "json"]);
    let hash = contract["layout_hash"].as_str().expect("layout_hash");
    assert_eq!(hash.len(), 16, "{hash}");
    let version = contract["contract_version"]
        .as_u64()
        .expect("contract_version");
    let (_, python, _) = run(&["schema", "python"]);
    assert!(
        python.contains(&format!("LAYOUT_HASH = \"{hash}\"")),
        "python"
    );
    assert!(
        python.contains(&format!("CONTRACT_VERSION = {version}")),
        "python"
    );
    let (_, c, _) = run(&["schema", "c"]);
    assert!(
        c.contains(&format!("#define OATS_LAYOUT_HASH \"{hash}\"")),
        "c"
    );
    assert!(
        c.contains(&format!("#define OATS_CONTRACT_VERSION {version}")),
        "c"
    );
    let topics = contract["topics"].as_array().unwrap();
    // The table's topics, and the camera's frames (a topic too large for the table's records).
    assert_eq!(topics.len(), LogTopic::ALL.len() + 1);
    for t in topics {
        let (service, size) = topic_of_the_mesh(t["name"].as_str().unwrap());
        assert_eq!(t["size"].as_u64(), Some(size as u64), "{t}");
        assert_eq!(t["service"].as_str(), Some(service), "{t}");
    }
    assert_eq!(
        topic_of_the_mesh("camera_frame"),
        ("oats/camera_frame", 921_752)
    );
    // A bad language is a usage error that names the choices.
    let (code, _, err) = run(&["schema", "rust"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("python") && err.contains("json"), "{err}");
}

/// A topic's service and sample size as the mesh's own code has them: a row of the table, or
/// the camera's frames.
fn topic_of_the_mesh(name: &str) -> (&'static str, usize) {
    match LogTopic::from_name(name) {
        Some(kind) => (kind.service_name(), kind.size()),
        None if name == "camera_frame" => (
            "oats/camera_frame",
            std::mem::size_of::<oats_shared::wire::CameraFrame>(),
        ),
        None => panic!("{name}: not a topic of the mesh"),
    }
}
