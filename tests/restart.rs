//! A restart changes nothing: a service SIGKILLed at any tick of a lockstep mission comes back
//! (the plant from its checkpoint, the others by replaying their input journals) and the
//! mission ends with the digest of the run nobody killed.
//!
//! The kills are real SIGKILLs, placed at exact ticks by the services' fault injection
//! (`OATS_FAULT_KILL`), before a tick's inputs are recorded and after; and `oats bench
//! faults`, the whole fault campaign, runs here in small.

use crate::common;

use crate::common::oats;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The default mission, one simulated minute (1,200 ticks), in lockstep.
const DURATION: &str = "60";

fn scratch(name: &str) -> PathBuf {
    common::scratch("restart-test", name)
}

/// Flies the mission into `dir` with `fault` injected; returns its summary and stderr.
fn fly(dir: &Path, fault: &str) -> (serde_json::Value, String) {
    fly_with(dir, fault, &[])
}

/// As [`fly`], with more arguments to `oats start`.
fn fly_with(dir: &Path, fault: &str, extra: &[&str]) -> (serde_json::Value, String) {
    let out = oats()
        .args(["start", "--quiet", "--duration", DURATION, "--out"])
        .arg(dir)
        .args(extra)
        .env("OATS_FAULT_KILL", fault)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(0), "{fault}: {stderr}");
    let summary = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    (serde_json::from_str(&summary).unwrap(), stderr)
}

/// The digest of the run nobody killed (flown once per test binary).
fn unkilled_digest() -> &'static str {
    static DIGEST: OnceLock<String> = OnceLock::new();
    DIGEST.get_or_init(|| {
        let (s, _) = fly(&scratch("unkilled"), "");
        assert_eq!(s["outcome"], "completed");
        s["digest"].as_str().unwrap().to_string()
    })
}

/// Kills `service` at its first tick, mid-mission after recording, and near the end; each
/// mission restarts it once and ends with the unkilled digest.
fn killed_at_three_ticks_changes_nothing(service: &str) {
    for at in ["0", "555:after", "1100"] {
        let fault = format!("{service}@{at}");
        let dir = scratch(&fault.replace([':', '@'], "-"));
        let (s, stderr) = fly(&dir, &fault);
        assert!(
            stderr.contains("fault injection: SIGKILL"),
            "{fault}: {stderr}"
        );
        assert_eq!(s["restarts"][service], 1, "{fault}: {}", s["restarts"]);
        assert_eq!(s["outcome"], "completed", "{fault}");
        assert_eq!(s["ticks"], 1200, "{fault}");
        assert_eq!(
            s["digest"],
            unkilled_digest(),
            "{fault}: the restart changed the flight"
        );
        let resumed = if service == "plant" {
            "resumed from its checkpoint"
        } else {
            "replayed its journal"
        };
        if at != "0" {
            assert!(stderr.contains(resumed), "{fault}: {stderr}");
        }
    }
}

#[test]
fn a_killed_tracker_changes_nothing() {
    killed_at_three_ticks_changes_nothing("tracker");
}

#[test]
fn a_killed_predictor_changes_nothing() {
    killed_at_three_ticks_changes_nothing("predictor");
}

#[test]
fn a_killed_planner_changes_nothing() {
    killed_at_three_ticks_changes_nothing("planner");
}

#[test]
fn a_killed_afcs_bridge_changes_nothing() {
    killed_at_three_ticks_changes_nothing("afcs-bridge");
}

#[test]
fn a_killed_plant_changes_nothing() {
    killed_at_three_ticks_changes_nothing("plant");
}

#[test]
fn a_fault_injection_that_names_no_service_is_refused_before_anything_starts() {
    let dir = scratch("bad-fault");
    let out = oats()
        .args(["start", "--quiet", "--out"])
        .arg(&dir)
        .env("OATS_FAULT_KILL", "navigator@10")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("OATS_FAULT_KILL=\"navigator@10\""),
        "{stderr}"
    );
    assert!(!dir.join("flight.log").exists());
}

#[test]
fn a_reused_run_folder_starts_a_fresh_flight() {
    // The journals and checkpoint of the last mission in a folder must not be replayed by
    // the next one.
    let dir = scratch("reused");
    let (first, _) = fly(&dir, "");
    // Flying into it again needs --overwrite (its flight log is not overwritten unasked).
    let (again, stderr) = fly_with(&dir, "", &["--overwrite"]);
    assert!(!stderr.contains("replayed its journal"), "{stderr}");
    assert!(!stderr.contains("resumed from its checkpoint"), "{stderr}");
    assert_eq!(first["digest"], again["digest"]);
}

#[test]
fn a_small_fault_campaign_passes_every_trial() {
    let out = oats()
        .args(["bench", "faults", "--kills", "5", "--interrupts", "3"])
        .args(["--mutations", "60", "--flips", "5", "--seed", "9", "--json"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}");
    let v: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
    for (campaign, trials) in [("kills", 5), ("interrupts", 3), ("flips", 5)] {
        assert_eq!(v[campaign]["trials"], trials, "{campaign}");
        assert_eq!(v[campaign]["failed"], 0, "{campaign}");
    }
    let m = &v["mutations"];
    assert_eq!(m["tally"]["trials"], 60);
    assert_eq!(m["tally"]["failed"], 0);
    // Most edits make the file wrong; each of those must say where.
    assert!(m["located"].as_u64().unwrap() >= 30, "{m}");
}
