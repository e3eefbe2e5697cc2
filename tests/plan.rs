//! `oats plan` as a user runs it: world files in, CSV, JSON and SVG out, exit codes.

use crate::common;

use crate::common::{run, run_json};
use std::path::PathBuf;

fn config(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../configs")
        .join(name)
}

fn scratch(name: &str) -> PathBuf {
    common::scratch_dir("plan-test").join(name)
}

#[test]
fn fig2c_writes_csv_svg_and_json() {
    let (csv, svg) = (scratch("c.csv"), scratch("c.svg"));
    let (world, csv_s, svg_s) = (
        config("fig2c-vtrap-powerline.toml"),
        csv.to_string_lossy().into_owned(),
        svg.to_string_lossy().into_owned(),
    );
    let v = run_json(&[
        "plan",
        "--world",
        &world.to_string_lossy(),
        "--out",
        &csv_s,
        "--svg",
        &svg_s,
        "--json",
    ]);
    for key in [
        "reached",
        "steps",
        "length",
        "overflights",
        "max_altitude",
        "min_clearance",
        "plan_ms",
    ] {
        assert!(!v[key].is_null(), "missing {key} in {v}");
    }
    assert_eq!(v["reached"], true);
    assert_eq!(v["overflights"], 2);
    assert!(v["min_clearance"].as_f64().unwrap() >= 0.2);

    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("x,y,z,behaviour"));
    let rows: Vec<Vec<String>> = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    assert_eq!(rows.len() as u64, v["steps"].as_u64().unwrap() + 1);
    assert_eq!(&rows[0][..3], ["18.000000", "1.000000", "1.000000"]);
    assert!(
        rows.iter().any(|r| r[3] == "OOB") && rows.iter().all(|r| r[3] == "OOB" || r[3] == "PPB")
    );

    let svg_text = std::fs::read_to_string(&svg).unwrap();
    assert!(svg_text.starts_with("<svg") && svg_text.trim_end().ends_with("</svg>"));
    assert_eq!(svg_text.matches(r#"class="obstacle""#).count(), 3);
    assert!(
        svg_text.contains(r#"data-behaviour="OOB""#)
            && svg_text.contains(r#"data-behaviour="PPB""#)
    );
    assert!(svg_text.contains(r#"id="contours""#) && svg_text.contains(r#"class="altitude""#));
    // Well-formed enough for any XML reader: every element opened is closed.
    assert_eq!(
        svg_text.matches("<g").count(),
        svg_text.matches("</g>").count()
    );
}

#[test]
fn start_and_goal_from_the_command_line_override_the_file() {
    let world = config("fig2a-three-boxes.toml");
    let v = run_json(&[
        "plan",
        "--world",
        &world.to_string_lossy(),
        "--start",
        "9.5,0.5,1",
        "--goal",
        "0.5,9.5,1",
        "--json",
    ]);
    assert_eq!(v["reached"], true);
}

fn plan_error(world: &str, extra: &[&str]) -> (i32, String) {
    let file = scratch(&format!("w{}.toml", world.len() + extra.len()));
    std::fs::write(&file, world).unwrap();
    let path = file.to_string_lossy().into_owned();
    let mut args = vec!["plan", "--world", &path];
    args.extend_from_slice(extra);
    let (code, _, stderr) = run(&args);
    (code.unwrap_or(-1), stderr.replace(&path, "FILE"))
}

const ONE_BOX: &str = "start = [0, 0, 1]\ngoal = [10, 10, 1]\n[[obstacle]]\ncenter = [5, 5]\nsize = [2, 2]\nheight = 3\n";

#[test]
fn bad_input_exits_2_with_a_located_message() {
    let cases: Vec<(String, Vec<&str>, &str)> = vec![
        (
            ONE_BOX.to_string(),
            vec!["--start", "5,5,1"],
            "start lies inside the safety envelope of obstacle 0",
        ),
        (
            ONE_BOX.to_string(),
            vec!["--goal", "5,5,1"],
            "goal lies inside the safety envelope of obstacle 0",
        ),
        (ONE_BOX.to_string(), vec!["--goal", "1,nan,1"], "not finite"),
        (
            ONE_BOX.replace("size = [2, 2]", "size = [-2, 2]"),
            vec![],
            "FILE:5:8: field `obstacle[0].size`: expected sizes > 0, got -2",
        ),
        (
            ONE_BOX.replace("height = 3", "height = nan"),
            vec![],
            "FILE:6:10: field `obstacle[0].height`",
        ),
        (
            "start = [0, 0, 1]\ngoal = [1, 1, 1]\n".to_string(),
            vec![],
            "the world has no obstacles",
        ),
        (
            ONE_BOX.replace("goal = [10, 10, 1]\n", ""),
            vec![],
            "no goal",
        ),
        (
            format!("{ONE_BOX}[planner]\nsamples = 2\n"),
            vec![],
            "FILE:8:1: field `planner.samples`",
        ),
    ];
    for (world, extra, want) in cases {
        let (code, stderr) = plan_error(&world, &extra);
        assert_eq!(code, 2, "{world:?} {extra:?}: {stderr}");
        assert!(
            stderr.contains(want),
            "{world:?} {extra:?}: want {want:?} in {stderr:?}"
        );
        assert!(!stderr.contains("panicked"));
    }
}

#[test]
fn an_unreachable_goal_exits_1_and_says_why() {
    let world = format!("{ONE_BOX}[planner]\nmax_steps = 5\n");
    let (code, stderr) = plan_error(&world, &[]);
    assert_eq!(code, 1, "{stderr}");
    assert!(
        stderr.contains("goal not reached within max_steps = 5"),
        "{stderr}"
    );
}

#[test]
fn a_mission_file_with_a_world_table_is_accepted() {
    let mission = "[mission]\nname = \"m\"\nkind = \"goto\"\ngoal = [10, 10, 1]\n[plant]\nstart = [0, 0, 1]\n[[world.obstacle]]\ncenter = [5, 5]\nsize = [2, 2]\nheight = 3\n";
    let file = scratch("mission.toml");
    std::fs::write(&file, mission).unwrap();
    let v = run_json(&["plan", "--json", "--world", &file.to_string_lossy()]);
    assert_eq!(v["reached"], true);
}
