//! Closed-loop safety and outcomes, flown by the real `oats` binary (every service its own
//! process, real shared memory): the safety margin holds on the true state over random towns
//! and seeds, a late climb over a tall wall in a tail wind stays clear, station-keeping in open
//! ground never overflies, a target that hides in a building is found again, every mission in
//! `configs/` meets its outcome, and `oats sweep` reports what the runs' summaries say.

use crate::common;

use crate::common::run;
use std::path::{Path, PathBuf};

fn scratch(name: &str) -> PathBuf {
    common::scratch("safety-test", name)
}

fn configs(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../configs")
        .join(name)
}

fn json(text: &str, what: &str) -> serde_json::Value {
    serde_json::from_str(text).unwrap_or_else(|e| panic!("{what}: {e}: {text}"))
}

/// Flies `mission` (lockstep) and returns its exit code and summary.
fn fly(mission: &Path, name: &str, extra: &[&str]) -> (Option<i32>, serde_json::Value) {
    let out = scratch(name);
    let (m, o) = (mission.to_string_lossy(), out.to_string_lossy());
    let mut args = vec!["start", &m, "--quiet", "--json", "--out", &o];
    args.extend_from_slice(extra);
    let (code, stdout, stderr) = run(&args);
    (code, json(&stdout, &format!("{name}: {stderr}")))
}

/// Writes a scripted mission, with [`common::mission::SCRIPTED_PLANNER`].
fn write(name: &str, text: &str) -> PathBuf {
    let p = scratch(name);
    std::fs::write(&p, format!("{text}{}", common::mission::SCRIPTED_PLANNER)).unwrap();
    p
}

/// Asserts the flight kept its margin on the true state, within the property's 5 cm. A world
/// with boxes has a clearance to report; one without reports none (null).
fn assert_kept_margin(s: &serde_json::Value, what: &str, boxes: bool) {
    assert_eq!(s["collisions"], 0, "{what}: {s}");
    let margin = s["safety_margin_m"].as_f64().expect("safety_margin_m");
    if !boxes {
        assert!(
            s["min_clearance_m"].is_null(),
            "{what}: no boxes, a clearance: {s}"
        );
        return;
    }
    let c = s["min_clearance_m"]
        .as_f64()
        .unwrap_or_else(|| panic!("{what}: no clearance reported among boxes: {s}"));
    assert!(
        c >= margin - 0.05,
        "{what}: came to {c} m (margin {margin})"
    );
}

#[test]
fn random_towns_keep_the_margin_and_the_target_in_view_in_every_flight() {
    let out = scratch("towns");
    let o = out.to_string_lossy();
    let (code, stdout, stderr) = run(&[
        "sweep",
        "--random-towns",
        "--seeds",
        "1..20",
        "--jobs",
        "2",
        "--json",
        "--out",
        &o,
    ]);
    let report = json(&stdout, &stderr);
    let flights = report["flights"].as_array().unwrap();
    assert_eq!(flights.len(), 20);
    for f in flights {
        assert_eq!(f["collisions"], 0, "{f}");
        // The hidden estimate never claims the target drove faster than it can.
        assert_eq!(f["outside_reachable_ticks"], 0, "{f}");
        // Nor does it swing: while hidden it draws no longer a path than the target can
        // drive (measured over 100 random towns: 0.89× at worst).
        if f["longest_occlusion_s"].as_f64().unwrap() >= 1.0 {
            let ratio = f["hidden_path_ratio_max"]
                .as_f64()
                .unwrap_or_else(|| panic!("an occlusion of 1 s or more, no path ratio: {f}"));
            assert!(
                ratio <= 1.5,
                "seed {}: the hidden estimate drew {ratio}× its reach",
                f["seed"]
            );
        }
        // And it keeps the target in view: at least 95 % of every flight (measured over towns
        // 1..100: the worst 94.8 %, town 41, where the helicopter climbs over a tall block
        // the car drives behind; of these twenty the worst 97.8 %, town 14. Before the
        // waypoints reached twice as far, town 14 was 93.7 %; before the simulated car stopped
        // driving through buildings the worst of 100 was 89.3 %, and 11 were below 95 %).
        let visible = f["visible_fraction"].as_f64().unwrap();
        assert!(
            visible >= 0.95,
            "seed {}: seen {visible} of the flight",
            f["seed"]
        );
        let (c, margin) = (
            f["min_clearance_m"].as_f64().unwrap(),
            f["safety_margin_m"].as_f64().unwrap(),
        );
        assert!(
            c >= margin - 0.05,
            "seed {}: {c} m (margin {margin})",
            f["seed"]
        );
    }
    assert_eq!(report["aggregate"]["collided"], 0);
    assert_eq!(code, Some(0), "no flight broke its margin: {stderr}");
}

/// A wall taller than the cruise altitude across the whole way, a tail wind pushing the
/// helicopter at it and a slow climb: the overfly must climb before it advances.
const LATE_CLIMB: &str = r#"
[mission]
name = "late-climb"
kind = "goto"
duration_s = 90.0
seed = 5
goal = [40.0, 0.0, 10.0]

[plant]
start = [0.0, 0.0, 10.0]
max_speed_mps = 6.0
max_climb_mps = 1.0
max_accel_mps2 = 4.0
wind_mps = [3.0, 0.0]
gust_std_mps = 0.3
gps_noise_m = 0.15

[target]
behaviour = "car"
start = [0.0, -20.0]


[[world.obstacle]]
center = [20.0, 0.0]
size = [4.0, 120.0]
height = 16.0
"#;

#[test]
fn a_late_climb_over_a_tall_wall_in_a_tail_wind_stays_clear() {
    // (The code before the guard flew into this wall: 1,666 ticks inside it.)
    let (code, s) = fly(&write("late-climb.toml", LATE_CLIMB), "late-climb", &[]);
    assert_kept_margin(&s, "late climb", true);
    assert!(s["min_clearance_m"].as_f64().unwrap() >= 1.5, "{s}");
    assert!(s["climbs"].as_u64().unwrap() >= 1, "it climbed over: {s}");
    assert!(s["max_altitude_m"].as_f64().unwrap() > 16.0 + 1.5, "{s}");
    assert_eq!(s["outcome"], "completed", "{s}");
    assert_eq!(code, Some(0));
}

#[test]
fn station_keeping_behind_a_slow_target_in_open_ground_never_overflies() {
    let mission = r#"
[mission]
name = "station-keeping"
kind = "track"
duration_s = 60.0
seed = 2
tracking_offset = [-5.0, -5.0]

[plant]
start = [-5.0, -5.0, 10.0]

[camera]
fov_deg = 110.0

[target]
behaviour = "car"
speed_mps = 0.5
area_radius_m = 8.0


[[world.obstacle]]
center = [60.0, 0.0]
size = [10.0, 10.0]
height = 12.0
"#;
    let (code, s) = fly(&write("station.toml", mission), "station", &[]);
    assert_eq!(s["oob_ticks"], 0, "{s}");
    assert_eq!(s["climbs"], 0, "{s}");
    assert!(s["max_altitude_m"].as_f64().unwrap() < 11.0, "{s}");
    assert_eq!(s["outcome"], "completed", "{s}");
    assert_eq!(code, Some(0));
}

#[test]
fn a_target_that_drives_through_a_building_is_found_on_its_far_side() {
    // 1.5 m/s east along y = 0 through a 30 m long building (a parking garage): hidden for
    // 20 s, longer than the fill-in and than `lost_after_s`, then out on the far side.
    let track = scratch("garage.csv");
    let mission = common::tracks::garage_mission(&track, 65.0, 30.0);
    let (code, s) = fly(&write("garage.toml", &mission), "garage", &[]);
    assert!(
        s["longest_occlusion_s"].as_f64().unwrap() >= 15.0,
        "it was hidden: {s}"
    );
    assert!(
        s["longest_search_s"].as_f64().unwrap() > 0.0,
        "it was lost: {s}"
    );
    assert!(
        s["reacquisitions"].as_u64().unwrap() >= 1,
        "and found again: {s}"
    );
    assert_eq!(s["outcome"], "completed", "{s}");
    assert_kept_margin(&s, "garage", true);
    assert_eq!(code, Some(0));
}

/// Asserts a flight among buildings completed (exit 0) with its margin kept and its target in
/// view: seen 95 % of the flight or more, never hidden longer than 2 s at once.
fn assert_kept_in_view(code: Option<i32>, s: &serde_json::Value, what: &str) {
    assert_eq!(code, Some(0), "{what}: {s}");
    let visible = s["visible_fraction"].as_f64().expect("visible_fraction");
    let longest = s["longest_occlusion_s"]
        .as_f64()
        .expect("longest_occlusion_s");
    assert!(visible >= 0.95, "{what}: seen {visible} of the flight: {s}");
    assert!(longest <= 2.0, "{what}: hidden {longest} s at once: {s}");
    assert_eq!(s["outcome"], "completed", "{what}: {s}");
    assert_kept_margin(s, what, true);
}

/// The default town's seed 19. Its car used to turn behind the tall buildings south of the
/// block: the viewpoint chosen for the offset alone (until 5f77703) lost it for 11.6 s and saw
/// it 46 % of the flight. Since the car keeps to `target.area_radius_m` (28 m, where it kept
/// 40 m before 68b1679) its track is another, and it passes within a metre of the building at
/// (20, −14); the scripted case below keeps the turn behind a tall block.
#[test]
fn the_default_towns_car_behind_the_tall_buildings_stays_in_view() {
    let default = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/default-mission.toml");
    let (code, s) = fly(&default, "seed-19", &["--seed", "19"]);
    assert_kept_in_view(code, &s, "seed 19");
}

/// The scripted case of a car that drives behind a tall building: round three sides of a
/// block taller than the cruise altitude, on a known road. With the tracking offset held
/// (south-west), the block stands between camera and car once it turns along the far side;
/// the viewpoint scored on the predicted path goes round with it, and the car is never out
/// of sight for more than 2 s.
#[test]
fn a_car_driven_round_a_tall_block_is_kept_in_view() {
    let track = scratch("round-the-block.csv");
    let mission = common::tracks::round_the_block_mission(&track, 45.0);
    let (code, s) = fly(&write("round-the-block.toml", &mission), "round", &[]);
    assert_kept_in_view(code, &s, "round the block");
}

#[test]
fn every_mission_in_configs_meets_its_outcome_margin_and_goal() {
    let mut missions: Vec<PathBuf> = std::fs::read_dir(configs(""))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            let text = std::fs::read_to_string(p).unwrap();
            text.contains("[mission]")
        })
        // A mission that flies a real autopilot needs one: tests/mavlink.rs flies it with the
        // PX4-like peer.
        .filter(|p| {
            let m = oats_shared::config::MissionConfig::load(p).unwrap();
            m.afcs.link == oats_shared::config::AfcsLink::Sim
        })
        .collect();
    missions.sort();
    assert!(missions.len() >= 6, "{missions:?}");
    for m in &missions {
        let name = m.file_stem().unwrap().to_string_lossy().into_owned();
        let (code, s) = fly(m, &name, &[]);
        assert_eq!(s["outcome"], "completed", "{name}: {s}");
        assert_eq!(code, Some(0), "{name}");
        let config = oats_shared::config::MissionConfig::load(m).unwrap();
        assert_kept_margin(&s, &name, !config.world.world().obstacles.is_empty());
        assert_eq!(s["margin_broken"], false, "{name}");
        // A go-to mission ends within its tolerance of the goal; a track mission has none.
        if config.mission.kind == oats_shared::config::MissionKind::Goto {
            let d = s["goal_distance_m"]
                .as_f64()
                .unwrap_or_else(|| panic!("{name}: a go-to without its goal distance: {s}"));
            let tol = config.planner.goal_tolerance.0;
            assert!(
                d <= tol,
                "{name}: ended {d} m from its goal (tolerance {tol})"
            );
        } else {
            assert!(s["goal_distance_m"].is_null(), "{name}: {s}");
        }
    }
}

#[test]
fn a_go_to_mission_held_away_from_its_goal_fails() {
    // Five simulated seconds are far too few to reach the goal: the flight is safe, ends
    // where it is, and is not counted as done.
    let (code, s) = fly(
        &configs("goto-fig2a.toml"),
        "held-away",
        &["--duration", "5"],
    );
    assert_eq!(s["outcome"], "failed", "{s}");
    assert_eq!(code, Some(1));
    let why = s["failure"].as_str().unwrap();
    assert!(why.contains("from the goal"), "{why}");
    assert_eq!(s["collisions"], 0);
}

#[test]
fn sweep_table_and_json_agree_with_the_runs_summaries() {
    let out = scratch("sweep");
    let o = out.to_string_lossy();
    // Seeds 52..56: the guard replaces commands in two of them (52: 8 ticks, 53: 1), so the
    // count below compares something.
    let (code, stdout, stderr) = run(&["sweep", "--seeds", "52..56", "--jobs", "2", "--out", &o]);
    assert_eq!(code, Some(0), "{stdout}{stderr}");
    let report = json(
        &std::fs::read_to_string(out.join("sweep.json")).unwrap(),
        "sweep.json",
    );
    let flights = report["flights"].as_array().unwrap();
    assert_eq!(flights.len(), 5);
    let lines: Vec<&str> = stdout.lines().filter(|l| l.starts_with("seed ")).collect();
    assert_eq!(lines.len(), 5, "{stdout}");
    let mut completed = 0;
    let mut counted = 0;
    for (k, f) in (52..=56).zip(flights) {
        let s = json(
            &std::fs::read_to_string(out.join(format!("seed-{k}/summary.json"))).unwrap(),
            "summary",
        );
        assert_eq!(f["seed"], k);
        assert_eq!(s["seed"], k);
        for (field, key) in [
            ("outcome", "outcome"),
            ("collisions", "collisions"),
            ("min_clearance_m", "min_clearance_m"),
            ("visible_fraction", "visible_fraction"),
            ("oob_ticks", "oob_ticks"),
            ("ticks_per_s", "ticks_per_s"),
        ] {
            assert_eq!(f[field], s[key], "seed {k}: {field}");
        }
        // Counted again from the flight log itself: the ticks whose AFCS command the guard
        // replaced (a repeated command, logged twice, counts once).
        let log = oats_shared::flight_log::read(
            std::fs::File::open(out.join(format!("seed-{k}/flight.log"))).unwrap(),
        )
        .unwrap();
        let replaced: std::collections::BTreeSet<u64> = log
            .records
            .iter()
            .filter_map(|r| match r {
                oats_shared::topic::Record::AfcsCommand(c)
                    if c.intervention() != Some(oats_shared::wire::Intervention::None) =>
                {
                    Some(c.header.tick)
                }
                _ => None,
            })
            .collect();
        assert_eq!(
            f["safety_interventions"],
            replaced.len() as u64,
            "seed {k}: the sweep's count against the flight log's"
        );
        let summarised: u64 = s["safety_interventions"]
            .as_object()
            .expect("the summary's interventions by kind")
            .values()
            .map(|v| v.as_u64().unwrap())
            .sum();
        assert_eq!(summarised, replaced.len() as u64, "seed {k}: the summary's");
        counted += replaced.len();
        let line = lines
            .iter()
            .find(|l| l.split_whitespace().nth(1) == Some(&k.to_string()))
            .unwrap_or_else(|| panic!("no line for seed {k}: {stdout}"));
        assert!(line.contains(s["outcome"].as_str().unwrap()), "{line}");
        assert!(
            line.contains(&format!("{:.2}", s["min_clearance_m"].as_f64().unwrap())),
            "{line}"
        );
        completed += usize::from(s["outcome"] == "completed");
    }
    assert_eq!(report["aggregate"]["completed"], completed);
    assert!(counted > 0, "no intervention in seeds 52..56 to count");
    assert_eq!(report["aggregate"]["flights"], 5);
    assert!(stdout.contains("5 flights:"), "{stdout}");
}

#[test]
fn a_sweep_flown_one_at_a_time_is_the_sweep_flown_two_at_a_time() {
    let fly = |name: &str, jobs: &str| {
        let out = scratch(&format!("jobs-{name}"));
        let o = out.to_string_lossy().into_owned();
        let (code, stdout, stderr) = run(&[
            "sweep",
            "--seeds",
            "1..3",
            "--duration",
            "40",
            "--jobs",
            jobs,
            "--out",
            &o,
        ]);
        assert_eq!(code, Some(0), "--jobs {jobs}: {stdout}{stderr}");
        json(
            &std::fs::read_to_string(out.join("sweep.json")).unwrap(),
            "sweep.json",
        )
    };
    let (one, two) = (fly("one", "1"), fly("two", "2"));
    let flights = |v: &serde_json::Value| {
        let mut f = v["flights"].as_array().unwrap().clone();
        for x in &mut f {
            // Wall time and where it ran are the machine's; everything else is the flight's.
            let o = x.as_object_mut().unwrap();
            o.remove("ticks_per_s");
            o.remove("run_dir");
        }
        f
    };
    assert_eq!(flights(&one).len(), 3);
    assert_eq!(flights(&one), flights(&two));
}

#[test]
fn a_sweep_flown_in_shards_and_merged_is_the_sweep_flown_whole() {
    // Each folder made once (scratch empties it).
    let dirs: std::collections::BTreeMap<&str, PathBuf> = ["whole", "a", "b", "merged"]
        .into_iter()
        .map(|n| (n, scratch(&format!("shards-{n}"))))
        .collect();
    let dir = |name: &str| dirs[name].clone();
    let fly = |name: &str, extra: &[&str]| {
        let out = dir(name);
        let o = out.to_string_lossy().into_owned();
        let mut args = vec!["sweep", "--seeds", "1..5", "--duration", "40", "--out", &o];
        args.extend_from_slice(extra);
        let (code, stdout, stderr) = run(&args);
        assert_eq!(code, Some(0), "{name}: {stdout}{stderr}");
        json(
            &std::fs::read_to_string(out.join("sweep.json")).unwrap(),
            "sweep.json",
        )
    };
    let whole = fly("whole", &[]);
    let first = fly("a", &["--shard", "1/2"]);
    let second = fly("b", &["--shard", "2/2"]);
    let seeds = |r: &serde_json::Value| -> Vec<u64> {
        r["flights"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| f["seed"].as_u64().unwrap())
            .collect()
    };
    assert_eq!(seeds(&first), [1, 3, 5]);
    assert_eq!(seeds(&second), [2, 4]);
    assert_eq!(first["shard"]["k"], 1);
    let merged_dir = dir("merged");
    let (code, stdout, stderr) = run(&[
        "sweep",
        "merge",
        &dir("a").to_string_lossy(),
        &dir("b").to_string_lossy(),
        "--out",
        &merged_dir.to_string_lossy(),
    ]);
    assert_eq!(code, Some(0), "{stdout}{stderr}");
    assert!(stdout.contains("5 flights:"), "{stdout}");
    let merged = json(
        &std::fs::read_to_string(merged_dir.join("sweep.json")).unwrap(),
        "merged sweep.json",
    );
    assert_eq!(seeds(&merged), [1, 2, 3, 4, 5]);
    // The same flights (lockstep: the same figures; only where and how fast they ran differ).
    let strip = |r: &serde_json::Value| -> Vec<serde_json::Value> {
        r["flights"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| {
                let mut f = f.clone();
                let o = f.as_object_mut().unwrap();
                o.remove("run_dir");
                o.remove("ticks_per_s");
                f
            })
            .collect()
    };
    assert_eq!(strip(&merged), strip(&whole));
    let mut a = merged["aggregate"].clone();
    let mut b = whole["aggregate"].clone();
    for g in [&mut a, &mut b] {
        g.as_object_mut().unwrap().remove("median_ticks_per_s");
    }
    assert_eq!(a, b);
    // Shards of different sweeps, or overlapping ones, are refused.
    let (code, _, stderr) = run(&[
        "sweep",
        "merge",
        &dir("a").to_string_lossy(),
        &dir("whole").to_string_lossy(),
    ]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("more than one shard"), "{stderr}");
    let (code, _, stderr) = run(&["sweep", "--shard", "3/2"]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("K/N"), "{stderr}");
}

#[test]
fn a_random_town_is_a_mission_oats_config_accepts() {
    let file = scratch("town.toml");
    let f = file.to_string_lossy();
    let (code, _, err) = run(&[
        "world",
        "random",
        "--seed",
        "11",
        "--buildings",
        "8",
        "--target",
        "aversive",
        "--out",
        &f,
    ]);
    assert_eq!(code, Some(0), "{err}");
    let (code, _, err) = run(&["config", &f]);
    assert_eq!(code, Some(0), "{err}");
    let m = oats_shared::config::MissionConfig::load(&file).unwrap();
    assert_eq!(m.target.behaviour, "aversive");
    assert!(
        m.world.obstacles.iter().any(|o| o.see_through),
        "a power line"
    );
    let (code, _, err) = run(&[
        "world",
        "random",
        "--seed",
        "1",
        "--buildings",
        "99",
        "--out",
        &f,
    ]);
    assert_eq!(code, Some(2), "{err}");
}

#[test]
fn a_mission_that_cannot_be_flown_safely_is_refused_with_its_field() {
    let windy = write(
        "windy.toml",
        "[plant]\nmax_speed_mps = 4.0\nwind_mps = [3.5, 0.0]\n",
    );
    let w = windy.to_string_lossy();
    for cmd in [vec!["config", &*w], vec!["start", &*w, "--quiet"]] {
        let (code, _, err) = run(&cmd);
        assert_eq!(code, Some(2), "{cmd:?}: {err}");
        assert!(
            err.contains(":3:") && err.contains("plant.wind_mps"),
            "{err}"
        );
        assert!(err.contains("cannot be flown safely"), "{err}");
    }
}

#[test]
fn a_sweep_whose_flights_cannot_be_flown_stops_at_the_first() {
    // A "binary" that flies nothing: every seed would fail alike.
    let out = scratch("sweep-false");
    let (code, _, stderr) = run(&[
        "sweep",
        "--binary",
        "/bin/false",
        "--seeds",
        "1..40",
        "--jobs",
        "2",
        "--out",
        &out.to_string_lossy(),
    ]);
    assert_eq!(code, Some(3), "{stderr}");
    assert_eq!(stderr.matches("no further seed").count(), 1, "{stderr}");
    let failed = stderr.matches("no summary").count();
    assert!(
        (1..=4).contains(&failed),
        "{failed} seeds tried after the first failed: {stderr}"
    );
}

/// The rendered camera's verdict on a flown run (`oats bench camera`), every 12th tick.
fn rendered_against_the_model(run_dir: &Path) -> serde_json::Value {
    let d = run_dir.to_string_lossy();
    common::run_json(&["bench", "camera", &d, "--every", "12", "--json"])
}

#[test]
fn the_rendered_camera_sees_the_target_where_the_geometric_model_does_and_not_where_it_hides() {
    // The default flight: the model sees the car throughout.
    let v = rendered_against_the_model(common::default_flight());
    let n = &v["agreement"];
    assert!(n["model_seen"].as_u64().unwrap() >= 150, "{v}");
    assert!(
        v["found_within_of_model_seen"].as_f64().unwrap() >= 0.95,
        "{v}"
    );
    // Random town 41: the car behind buildings at times; where the model hides it, so does the
    // rendered frame.
    let mission = scratch("town-41.toml");
    let (code, _, err) = run(&[
        "world",
        "random",
        "--seed",
        "41",
        "--out",
        &mission.to_string_lossy(),
    ]);
    assert_eq!(code, Some(0), "{err}");
    let dir = scratch("town-41-run");
    let (code, _, err) = run(&[
        "start",
        "--quiet",
        "--out",
        &dir.to_string_lossy(),
        &mission.to_string_lossy(),
    ]);
    assert_eq!(code, Some(0), "{err}");
    let v = rendered_against_the_model(&dir);
    let n = &v["agreement"];
    assert!(
        v["found_within_of_model_seen"].as_f64().unwrap() >= 0.95,
        "{v}"
    );
    // Of the ticks a building hid the car from the model (in its footprint and range).
    let seen_anyway = n["found_where_occluded"].as_u64().unwrap();
    let hidden = n["occluded_both"].as_u64().unwrap() + seen_anyway;
    assert!(
        hidden >= 3,
        "the flight was to hide the car behind buildings at times: {v}"
    );
    assert!(seen_anyway * 4 <= hidden, "{v}");
    for bad in [
        &["bench", "camera", "/nonexistent"][..],
        &["bench", "camera", &dir.to_string_lossy(), "--every", "0"],
    ] {
        let (code, _, err) = run(bad);
        assert_eq!(code, Some(2), "{bad:?}: {err}");
    }
}
