//! Nodes in other languages (`oats schema`): the generated Python module reads a live mission
//! sample for sample through iceoryx2's own Python bindings, the generated C header compiles as
//! C11 and C++17 with the mesh's sizes and offsets, and every file names the layout hash the
//! run folder and `oats list` record.

mod common;

use common::{run, run_json, scratch, Proc};
use oats_shared::flight_log::{self, LogTopic};
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

fn dir(name: &str) -> std::path::PathBuf {
    let d = scratch("schema-test", name);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn python_script(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/peers")
        .join(name)
}

/// The flight log's samples of `topic`, by tick, as bytes.
fn logged(run_dir: &Path, topic: LogTopic) -> BTreeMap<u64, Vec<u8>> {
    let log = flight_log::read(std::fs::File::open(run_dir.join("flight.log")).unwrap()).unwrap();
    log.records
        .iter()
        .filter(|r| r.topic() == topic)
        .map(|r| (r.header().tick, r.bytes().to_vec()))
        .collect()
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

#[test]
fn a_python_node_made_by_oats_schema_reads_a_live_mission_sample_for_sample() {
    let module = dir("python-module");
    let (code, _, err) = run(&[
        "schema",
        "python",
        "--out",
        &module.join("oats_schema.py").to_string_lossy(),
    ]);
    assert_eq!(code, Some(0), "{err}");
    let run_dir = scratch("schema-test", "live");
    // Held while the Python node subscribes: a lockstep mission does not wait for readers.
    let launcher = Proc::held_at(
        50,
        &[
            "start",
            "--duration",
            "30",
            "--quiet",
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
    let hash = schema["layout_hash"].as_str().expect("layout_hash");
    assert_eq!(entry["layout_hash"].as_str(), Some(hash), "{entry}");

    let mut node = Command::new(common::python::python())
        .arg(python_script("schema_reader.py"))
        .arg(&run_dir)
        .arg(&module)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut out = BufReader::new(node.stdout.take().unwrap()).lines();
    let first = out.next().and_then(Result::ok);
    assert_eq!(first.as_deref(), Some("subscribed"), "{:?}", {
        let _ = node.kill();
        node.wait_with_output()
    });
    launcher.release();
    let (status, _, err) = launcher.wait(Duration::from_secs(120));
    assert!(status.success(), "{err}");
    let result = out.next().and_then(Result::ok).unwrap_or_default();
    let node_status = node.wait().unwrap();
    assert!(
        node_status.success(),
        "schema_reader.py: {node_status}: {result}"
    );
    let seen: serde_json::Value = serde_json::from_str(&result).expect("the node's JSON");

    for (name, topic) in [
        ("vehicle_state", LogTopic::VehicleState),
        ("target_estimate", LogTopic::TargetEstimate),
    ] {
        let log = logged(&run_dir, topic);
        let samples = seen[name].as_array().expect(name);
        // Subscribed before the hold ended, with a buffer larger than the flight: every sample
        // from the hold to the end.
        assert!(samples.len() >= 350, "{name}: {} samples", samples.len());
        let last_logged = *log.keys().last().unwrap();
        assert_eq!(samples.last().unwrap()["tick"].as_u64(), Some(last_logged));
        for s in samples {
            let tick = s["tick"].as_u64().expect("tick");
            let logged = log
                .get(&tick)
                .unwrap_or_else(|| panic!("{name} {tick} not logged"));
            assert_eq!(
                s["bytes"].as_str(),
                Some(hex(logged).as_str()),
                "{name} {tick}"
            );
        }
        // And the generated classes decode the fields where the mesh put them.
        let s = samples.last().unwrap();
        let record = oats_shared::topic::Record::decode(topic, &log[&last_logged]).unwrap();
        match record {
            oats_shared::topic::Record::VehicleState(v) => {
                assert_eq!(s["gps_x"].as_f64(), Some(v.gps_position.x));
                assert_eq!(s["gps_z"].as_f64(), Some(v.gps_position.z));
                assert_eq!(s["yaw_rate"].as_f64(), Some(v.yaw_rate));
            }
            oats_shared::topic::Record::TargetEstimate(e) => {
                assert_eq!(s["cp2_y"].as_f64(), Some(e.control_points[2].y));
                assert_eq!(s["uncertainty_m"].as_f64(), Some(e.uncertainty_m));
                let mode = e.mode().unwrap().name().replace('-', "_").to_uppercase();
                assert_eq!(s["mode"].as_str(), Some(mode.as_str()));
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(s["sim_time_s"].as_f64(), Some(record.header().sim_time_s));
    }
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
        Command::new(common::python::python())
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
        let kind = LogTopic::from_name(t["name"].as_str().unwrap()).unwrap();
        expected += &format!(
            "{} {} {}\n",
            kind.service_name(),
            t["type_name"].as_str().unwrap(),
            kind.size()
        );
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
    assert_eq!(topics.len(), LogTopic::ALL.len());
    for t in topics {
        let kind = LogTopic::from_name(t["name"].as_str().unwrap()).expect("a topic of the table");
        assert_eq!(t["size"].as_u64(), Some(kind.size() as u64), "{t}");
        assert_eq!(t["service"].as_str(), Some(kind.service_name()), "{t}");
    }
    // A bad language is a usage error that names the choices.
    let (code, _, err) = run(&["schema", "rust"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("python") && err.contains("json"), "{err}");
}

/// The default mission with `[tracker] source = "external"`, and `launcher` lines added to its
/// `[launcher]` table.
fn external_tracker_mission(dir: &Path, launcher: &str) -> std::path::PathBuf {
    let default = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/default-mission.toml"),
    )
    .unwrap();
    let path = dir.join("external-tracker.toml");
    assert!(default.contains("\n[launcher]\n"));
    let default = default.replace("\n[launcher]\n", &format!("\n[launcher]\n{launcher}"));
    std::fs::write(
        &path,
        format!("{default}\n[tracker]\nsource = \"external\"\n"),
    )
    .unwrap();
    path
}

/// Starts `external_tracker.py` on `run_dir` (optionally stopping after a tick); returns it
/// once its publisher is open, and its stdout's remaining lines.
fn python_tracker(
    run_dir: &Path,
    module: &Path,
    stop_after: Option<u64>,
) -> (
    std::process::Child,
    std::io::Lines<BufReader<std::process::ChildStdout>>,
) {
    let mut cmd = Command::new(common::python::python());
    cmd.arg(python_script("external_tracker.py"))
        .arg(run_dir)
        .arg(module)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    if let Some(k) = stop_after {
        cmd.arg(k.to_string());
    }
    let mut node = cmd.spawn().unwrap();
    let mut out = BufReader::new(node.stdout.take().unwrap()).lines();
    let first = out.next().and_then(Result::ok);
    if first.as_deref() != Some("ready") {
        let _ = node.kill();
        panic!(
            "external_tracker.py: {first:?}: {:?}",
            node.wait_with_output()
        );
    }
    (node, out)
}

fn python_module(name: &str) -> std::path::PathBuf {
    let module = dir(name);
    let (code, _, err) = run(&[
        "schema",
        "python",
        "--out",
        &module.join("oats_schema.py").to_string_lossy(),
    ]);
    assert_eq!(code, Some(0), "{err}");
    module
}

#[test]
fn a_tracker_in_python_takes_the_simulators_place_in_the_lockstep_chain() {
    let module = python_module("external-module");
    let work = dir("external");
    let mission = external_tracker_mission(&work, "");
    let run_dir = work.join("run");
    let launcher = Proc::start(&[
        "start",
        &mission.to_string_lossy(),
        "--duration",
        "30",
        "--wait-external",
        "--quiet",
        "--json",
        "--out",
        &run_dir.to_string_lossy(),
    ]);
    // The mission is held for the node: the run folder's attach files exist by then.
    common::eventually("the run folder's schema", Duration::from_secs(30), || {
        run_dir.join("config/schema.json").is_file().then_some(())
    });
    let (mut node, mut out) = python_tracker(&run_dir, &module, None);
    let (status, lines, err) = launcher.wait(Duration::from_secs(120));
    assert!(status.success(), "{err}");
    let answered: serde_json::Value =
        serde_json::from_str(&out.next().and_then(Result::ok).unwrap_or_default()).unwrap();
    assert!(node.wait().unwrap().success());
    // Every tick from the first: without the hold, tick 0's truth would have gone by before
    // the node subscribed, and the chain would have waited for its answer for ever.
    assert_eq!(answered["answered"], 600, "{answered}");
    assert_eq!(answered["first"], serde_json::json!([0]), "{answered}");
    // The launcher said what the node needs.
    let mesh = std::fs::read_to_string(run_dir.join("mesh.id")).unwrap();
    assert!(
        err.contains("[tracker] source = \"external\"")
            && err.contains(&format!("OATS_MESH_ID={}", mesh.trim()))
            && err.contains("config/iceoryx2.toml"),
        "{err}"
    );
    let summary = common::last_json(&lines);
    assert_eq!(summary["outcome"], "completed", "{summary}");
    // Every observation in the log is the Python node's (it sees the target where the truth
    // is, exactly, with its own noise figure), one per tick.
    let log = flight_log::read(std::fs::File::open(run_dir.join("flight.log")).unwrap()).unwrap();
    let truth: BTreeMap<u64, oats_shared::wire::TargetTruth> = log
        .records
        .iter()
        .filter_map(|r| match r {
            oats_shared::topic::Record::TargetTruth(t) => Some((t.header.tick, *t)),
            _ => None,
        })
        .collect();
    let observed: Vec<_> = log
        .records
        .iter()
        .filter_map(|r| match r {
            oats_shared::topic::Record::TargetObservation(o) => Some(*o),
            _ => None,
        })
        .collect();
    assert_eq!(observed.len(), 600);
    for o in &observed {
        let t = truth[&o.header.tick];
        assert!(o.is_visible(), "tick {}", o.header.tick);
        assert_eq!(
            (o.position, o.noise_std_m),
            (t.position, 0.05),
            "tick {}",
            o.header.tick
        );
        assert_eq!(
            o.header.origin_ns, t.header.origin_ns,
            "derived from the tick's header"
        );
    }
    // No tracker process answered in its place: the chain's observations are all the node's.
    let sequences: Vec<u64> = observed.iter().map(|o| o.header.sequence).collect();
    assert_eq!(sequences, (0..600).collect::<Vec<_>>());
}

#[test]
fn an_external_node_that_stops_answering_fails_the_mission_naming_it() {
    let module = python_module("stopping-module");
    let work = dir("stopping");
    let mission = external_tracker_mission(&work, "stall_timeout_s = 2.0\n");
    let run_dir = work.join("run");
    let launcher = Proc::start(&[
        "start",
        &mission.to_string_lossy(),
        "--wait-external",
        "--quiet",
        "--out",
        &run_dir.to_string_lossy(),
    ]);
    common::eventually("the run folder's schema", Duration::from_secs(30), || {
        run_dir.join("config/schema.json").is_file().then_some(())
    });
    let (mut node, mut out) = python_tracker(&run_dir, &module, Some(200));
    let answered: serde_json::Value =
        serde_json::from_str(&out.next().and_then(Result::ok).unwrap_or_default()).unwrap();
    assert!(node.wait().unwrap().success());
    assert_eq!(answered["last"], serde_json::json!([200]), "{answered}");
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

#[test]
fn an_external_afcs_over_mavlink_is_refused_naming_the_field() {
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
}
