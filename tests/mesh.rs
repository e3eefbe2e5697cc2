//! Multi-process tests of the mesh runtime: the real `oats` binary, real shared memory,
//! real signals. Each test has its own mesh instance.

use crate::common;

use crate::common::{last_json, oats, run, run_json, Proc, TestMesh};
use std::time::Duration;

const READY: Duration = Duration::from_secs(20);
const DONE: Duration = Duration::from_secs(60);

fn subscriber(mesh: &TestMesh, extra: &[&str]) -> Proc {
    let mut args = vec!["probe", "subscribe", "--mesh", mesh.id()];
    args.extend_from_slice(extra);
    let mut p = Proc::start(&args);
    p.expect_line("ready", READY);
    p
}

fn publisher(mesh: &TestMesh, extra: &[&str]) -> Proc {
    let mut args = vec!["probe", "publish", "--mesh", mesh.id()];
    args.extend_from_slice(extra);
    let mut p = Proc::start(&args);
    p.expect_line("ready", READY);
    p
}

#[test]
fn ten_thousand_samples_cross_two_processes_in_order() {
    let mesh = TestMesh::new("t-exchange");
    let sub = subscriber(&mesh, &["--count", "10000"]);
    // 5 kHz: the 1024-sample buffer then rides out a 200 ms stall of the reader.
    let publ = publisher(&mesh, &["--count", "10000", "--rate", "5000"]);
    let (pstatus, plines, perr) = publ.wait(DONE);
    assert!(pstatus.success(), "publisher failed: {perr}");
    assert_eq!(last_json(&plines)["published"], 10000);
    let (status, lines, err) = sub.wait(DONE);
    assert!(status.success(), "subscriber failed: {err}");
    let r = last_json(&lines);
    assert_eq!(r["received"], 10000, "{r}");
    assert_eq!(r["dropped"], 0, "{r}");
    assert_eq!(r["rejected"], 0, "{r}");
    assert_eq!(r["in_order"], true, "{r}");
    assert_eq!(r["monotonic"], true, "{r}");
    assert_eq!(
        (r["first_tick"].as_u64(), r["last_tick"].as_u64()),
        (Some(0), Some(9999))
    );
    assert!(mesh.stale_files().is_empty(), "{:?}", mesh.stale_files());
}

#[test]
fn two_meshes_with_equal_topics_never_cross() {
    let a = TestMesh::new("t-iso-a");
    let b = TestMesh::new("t-iso-b");
    let sub_a = subscriber(&a, &["--count", "500"]);
    let sub_b = subscriber(&b, &["--count", "500"]);
    let pub_a = publisher(&a, &["--count", "500", "--rate", "2000"]);
    let pub_b = publisher(
        &b,
        &[
            "--count",
            "500",
            "--rate",
            "2000",
            "--first-tick",
            "1000000",
        ],
    );
    for p in [pub_a, pub_b] {
        assert!(p.wait(DONE).0.success());
    }
    let (sa, la, _) = sub_a.wait(DONE);
    let (sb, lb, _) = sub_b.wait(DONE);
    assert!(sa.success() && sb.success());
    let (ra, rb) = (last_json(&la), last_json(&lb));
    // Each saw exactly its own 500 samples and none of the other's ticks.
    assert_eq!(
        (
            ra["received"].as_u64(),
            ra["first_tick"].as_u64(),
            ra["last_tick"].as_u64()
        ),
        (Some(500), Some(0), Some(499)),
        "{ra}"
    );
    assert_eq!(
        (
            rb["received"].as_u64(),
            rb["first_tick"].as_u64(),
            rb["last_tick"].as_u64()
        ),
        (Some(500), Some(1_000_000), Some(1_000_499)),
        "{rb}"
    );
    assert_eq!(ra["in_order"], true);
    assert_eq!(rb["in_order"], true);
}

#[test]
fn a_killed_publisher_is_replaced_and_the_reader_carries_on() {
    let mesh = TestMesh::new("t-restart");
    // The reader stops once it has seen the replacement's last tick.
    let sub = subscriber(
        &mesh,
        &[
            "--count",
            "1000000",
            "--until-tick",
            "1000999",
            "--timeout-s",
            "20",
        ],
    );
    let first = publisher(&mesh, &["--count", "1000000", "--rate", "2000"]);
    // Let the first publisher get mid-stream, then kill it without any chance to clean up.
    std::thread::sleep(Duration::from_millis(300));
    first.signal(libc::SIGKILL);
    let (status, _, _) = first.wait(DONE);
    assert_eq!(
        std::os::unix::process::ExitStatusExt::signal(&status),
        Some(libc::SIGKILL)
    );
    let second = publisher(
        &mesh,
        &[
            "--count",
            "1000",
            "--rate",
            "2000",
            "--first-tick",
            "1000000",
        ],
    );
    assert!(second.wait(DONE).0.success());
    let (status, lines, err) = sub.wait(DONE);
    assert!(status.success(), "subscriber failed: {err}");
    let r = last_json(&lines);
    assert_eq!(r["last_tick"], 1_000_999, "{r}");
    assert_eq!(r["in_order"], true, "{r}");
    let received = r["received"].as_u64().unwrap();
    assert!(
        received > 1000,
        "nothing from the first publisher arrived: {r}"
    );
    // The killed node's files were removed when the replacement joined; the clean exits
    // leave nothing but iceoryx2's by-design management file.
    assert!(mesh.stale_files().is_empty(), "{:?}", mesh.stale_files());
    mesh.0.remove_files();
    assert!(mesh.0.files().is_empty(), "{:?}", mesh.0.files());
}

#[test]
fn sigint_and_sigterm_end_a_waiting_service_cleanly() {
    for sig in [libc::SIGINT, libc::SIGTERM] {
        let mesh = TestMesh::new("t-signal");
        let mut p = Proc::start(&["probe", "wait", "--mesh", mesh.id()]);
        p.expect_line("ready", READY);
        assert!(
            !mesh.stale_files().is_empty(),
            "a running service has files"
        );
        p.signal(sig);
        // A waiting service wakes for the signal: it does not wait out its wait. (The 100-ms
        // requirement is measured, not asserted: a loaded test machine is not a timing.)
        let (status, lines, err) = p.wait(Duration::from_secs(5));
        assert!(status.success(), "signal {sig}: {status:?} {err}");
        assert_eq!(last_json(&lines)["exit"], "shutdown");
        assert!(mesh.stale_files().is_empty(), "{:?}", mesh.stale_files());
    }
}

#[test]
fn a_nan_sample_is_rejected_and_counted() {
    let mesh = TestMesh::new("t-nan");
    let sub = subscriber(&mesh, &["--count", "99"]);
    let publ = publisher(
        &mesh,
        &["--count", "100", "--rate", "2000", "--nan-at", "50"],
    );
    let (pstatus, plines, perr) = publ.wait(DONE);
    assert!(
        pstatus.success(),
        "publisher: {pstatus:?} {plines:?} {perr}"
    );
    let (status, lines, err) = sub.wait(DONE);
    // Seen once in a loaded CI run (the subscriber waited out its 10 s): say what it got.
    assert!(status.success(), "subscriber: {status:?} {lines:?} {err}");
    let r = last_json(&lines);
    assert_eq!(
        (r["received"].as_u64(), r["rejected"].as_u64()),
        (Some(99), Some(1)),
        "{r}"
    );
    assert_eq!(r["dropped"], 0);
}

fn config_error(content: &str) -> (i32, String) {
    let dir = common::scratch_dir("config-test");
    let file = dir.join(format!("m{}.toml", content.len()));
    std::fs::write(&file, content).unwrap();
    let out = oats().arg("config").arg(&file).output().unwrap();
    let _ = std::fs::remove_file(&file);
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    (
        out.status.code().unwrap_or(-1),
        stderr.replace(&*file.to_string_lossy(), "FILE"),
    )
}

#[test]
fn bad_mission_files_exit_2_with_file_line_col_and_field() {
    let cases = [
        ("[planner\nxi = 1\n", "FILE:1:"),
        (
            "[planner]\nstep = 0.1\nstpe = 0.2\n",
            "FILE:3:1: field `planner.stpe`: unknown field",
        ),
        (
            "[[world.obstacle]]\ncenter = [0, 0]\nsize = [-1, 2]\nheight = 1\n",
            "FILE:3:8: field `world.obstacle[0].size`: expected sizes > 0, got -1",
        ),
        (
            "[planner]\nxi = nan\n",
            "FILE:2:6: field `planner.xi`: expected a finite number > 0, got NaN",
        ),
    ];
    for (content, want) in cases {
        let (code, stderr) = config_error(content);
        assert_eq!(code, 2, "{content:?}: {stderr}");
        assert!(
            stderr.contains(want),
            "{content:?}: want {want:?} in {stderr:?}"
        );
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
    let (code, _, stderr) = run(&["config", "/nonexistent/m.toml"]);
    assert_eq!(code, Some(2));
    assert!(
        stderr.contains("/nonexistent/m.toml: cannot read"),
        "{stderr}"
    );
}

#[test]
fn usage_errors_exit_2() {
    let (code, _, _) = run(&["bench", "ipc", "--pin", "sideways"]);
    assert_eq!(code, Some(2));
    let (code, _, stderr) = run(&["probe", "wait", "--mesh", "bad id!"]);
    assert_eq!(code, Some(2));
    assert!(stderr.contains("invalid mesh id"), "{stderr}");
}

#[test]
fn bench_ipc_json_reports_both_paths() {
    let v = run_json(&[
        "bench",
        "ipc",
        "--round-trips",
        "400",
        "--rounds",
        "2",
        "--pin",
        "same",
        "--json",
    ]);
    for path in ["raw", "mesh"] {
        let p50 = v[path]["p50_us"].as_f64().unwrap();
        let p99 = v[path]["p99_us"].as_f64().unwrap();
        assert!(p50 > 0.0 && p99 >= p50, "{v}");
        assert_eq!(v[path]["samples"], 400);
    }
    let ratio = v["ratio_p50"].as_f64().unwrap();
    assert!(
        (ratio - v["mesh"]["p50_us"].as_f64().unwrap() / v["raw"]["p50_us"].as_f64().unwrap())
            .abs()
            < 1e-9
    );
}

#[test]
fn bench_frame_moves_whole_frames_over_both_transports() {
    // The reader sums a byte of every cache line and the bench refuses an answer that does not
    // match the frame sent: a count here is of frames the other process read.
    let v = run_json(&[
        "bench",
        "frame",
        "--frames",
        "40",
        "--realtime-frames",
        "4",
        "--rate-hz",
        "50",
        "--rounds",
        "2",
        "--json",
    ]);
    assert_eq!(v["frame_bytes"], 16 + 640 * 480 * 3, "{v}");
    for (mode, frames) in [("lockstep", 40), ("realtime", 4)] {
        for transport in ["zero_copy", "unix_socket"] {
            for hop in ["handed", "read"] {
                let s = &v[mode][transport][hop];
                assert_eq!(s["samples"], frames, "{v}");
                assert!(s["p50_us"].as_f64().unwrap() > 0.0, "{v}");
            }
        }
    }
    for rate in ["0", "1e-300", "-5"] {
        let (code, _, stderr) = run(&["bench", "frame", &format!("--rate-hz={rate}")]);
        assert_eq!(code, Some(2), "--rate-hz {rate}: {stderr}");
        assert!(stderr.contains("--rate-hz"), "{stderr}");
    }
}
