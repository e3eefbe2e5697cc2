//! `oats track`, `oats train` and `oats predict` as a user runs them.

use crate::common;

use crate::common::{run, run_json};
use std::path::PathBuf;

fn scratch(name: &str) -> String {
    common::scratch_dir("predict-test")
        .join(name)
        .to_string_lossy()
        .into_owned()
}

fn track(behaviour: &str, steps: &str, seed: &str, name: &str) -> String {
    let out = scratch(name);
    let (code, _, err) = run(&[
        "track",
        "--behaviour",
        behaviour,
        "--steps",
        steps,
        "--seed",
        seed,
        "--out",
        &out,
    ]);
    assert_eq!(code, Some(0), "{err}");
    out
}

#[test]
fn tracks_are_seeded_csv() {
    let a = std::fs::read_to_string(track("car", "500", "3", "car-a.csv")).unwrap();
    let b = std::fs::read_to_string(track("car", "500", "3", "car-b.csv")).unwrap();
    let c = std::fs::read_to_string(track("car", "500", "4", "car-c.csv")).unwrap();
    assert_eq!(a, b);
    assert_ne!(a, c);
    assert_eq!(a.lines().next(), Some("t,x,y"));
    assert_eq!(a.lines().count(), 501);
    let (code, stdout, _) = run(&["track", "--behaviour", "figure8", "--steps", "3"]);
    assert_eq!(code, Some(0));
    assert_eq!(stdout.lines().count(), 4);
}

#[test]
fn predict_on_the_figure_of_eight_writes_csv_json_and_svg_deterministically() {
    // The buffer (500 coordinates, 5 ticks apart) fills at tick 2,500.
    let f8 = track("figure8", "4000", "1", "f8.csv");
    let (csv1, csv2, svg) = (scratch("p1.csv"), scratch("p2.csv"), scratch("p.svg"));
    let v = run_json(&[
        "predict",
        "--track",
        &f8,
        "--delay",
        "5",
        "--buffer",
        "500",
        "--occlude",
        "3000:30",
        "--out",
        &csv1,
        "--svg",
        &svg,
        "--json",
    ]);
    for key in [
        "E2d",
        "E4d",
        "E6d",
        "running_E2d",
        "running_E4d",
        "running_E6d",
        "retrains",
        "train_ms",
        "epochs",
        "mse",
    ] {
        assert!(!v[key].is_null(), "missing {key} in {v}");
    }
    assert!(v["E6d"].as_f64().unwrap() < 0.5, "{v}");
    assert_eq!(v["hidden_ticks"], 30);
    run_json(&[
        "predict",
        "--track",
        &f8,
        "--occlude",
        "3000:30",
        "--out",
        &csv2,
        "--json",
    ]);
    let (a, b) = (std::fs::read(&csv1).unwrap(), std::fs::read(&csv2).unwrap());
    assert_eq!(a, b, "same seed, same predictions");
    let text = String::from_utf8(a).unwrap();
    assert_eq!(text.lines().next(), Some("t,x,y,px2,py2,px4,py4,px6,py6"));
    assert_eq!(text.lines().count() as u64, v["rows"].as_u64().unwrap() + 1);
    let svg = std::fs::read_to_string(&svg).unwrap();
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    for id in [
        "panel-x",
        "panel-y",
        "panel-track",
        "fill-in",
        "prediction-6d",
    ] {
        assert!(svg.contains(id), "missing {id}");
    }
    assert_eq!(svg.matches("<g").count(), svg.matches("</g>").count());
}

#[test]
fn a_track_whose_path_holds_xml_characters_still_plots_a_well_formed_svg() {
    let f = track("figure8", "300", "1", "f8 & <co> \"q\".csv");
    let svg = scratch("xml.svg");
    run_json(&[
        "predict", "--track", &f, "--buffer", "40", "--delay", "1", "--svg", &svg, "--json",
    ]);
    let text = std::fs::read_to_string(&svg).unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap_or_else(|e| panic!("{e}: {text}"));
    let title = doc
        .descendants()
        .filter_map(|n| n.text())
        .find(|t| t.contains("f8 & <co>"))
        .unwrap_or_else(|| panic!("the title, unescaped, names the track: {text}"));
    assert!(title.contains("\"q\""), "{title}");
}

#[test]
fn networks_beat_both_kalman_baselines_on_the_same_track() {
    let f8 = track("figure8", "4000", "1", "f8-cmp.csv");
    let e = |model: &str| {
        run_json(&["predict", "--track", &f8, "--model", model, "--json"])["E6d"]
            .as_f64()
            .unwrap()
    };
    let (ann, cv, ca) = (e("ann"), e("cv"), e("ca"));
    assert!(ann < cv && ann < ca, "ann {ann} cv {cv} ca {ca}");
}

#[test]
fn trained_weights_load_and_predict_from_the_first_full_history() {
    let f8 = track("figure8", "2600", "1", "f8-train.csv");
    let weights = scratch("w.bin");
    let t = run_json(&["train", "--track", &f8, "--out", &weights]);
    assert_eq!(t["stop"][0], "Goal");
    let v = run_json(&[
        "predict",
        "--track",
        &f8,
        "--weights",
        &weights,
        "--retrain",
        "never",
        "--json",
    ]);
    assert_eq!(v["retrains"], 0);
    // No warm-up: predictions from tick 6d on.
    assert_eq!(v["rows"], 2600 - 30);
    assert!(v["E6d"].as_f64().unwrap() < 0.1, "{v}");
}

fn bad(args: &[&str], want: &str) {
    let (code, _, stderr) = run(args);
    assert_eq!(code, Some(2), "{args:?}: {stderr}");
    assert!(
        stderr.contains(want),
        "{args:?}: want {want:?} in {stderr:?}"
    );
    assert!(!stderr.contains("panicked"));
}

#[test]
fn bad_inputs_exit_2_with_line_and_field() {
    let write = |name: &str, text: &str| {
        let p = scratch(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let mut rows = String::from("t,x,y\n");
    for i in 0..3000 {
        rows.push_str(&format!("{},{},{}\n", i as f64 * 0.05, i, 0));
    }
    let malformed = write(
        "m.csv",
        &rows
            .replacen("10,10,0", "10,ten,0", 1)
            .replacen("0.5,10,0", "0.5,ten,0", 1),
    );
    bad(&["predict", "--track", &malformed], "m.csv:12: field `x`");
    let backwards = write("b.csv", &rows.replacen("0.5,10,0", "0.3,10,0", 1));
    bad(&["predict", "--track", &backwards], "b.csv:12: field `t`");
    let nan = write("n.csv", &rows.replacen("0.5,10,0", "0.5,NaN,0", 1));
    bad(
        &["predict", "--track", &nan, "--buffer", "100"],
        "n.csv:12: field `x`",
    );
    let short = write("s.csv", "t,x,y\n0,0,0\n0.05,1,1\n");
    bad(
        &["predict", "--track", &short, "--buffer", "100"],
        "fewer than the buffer",
    );
    let ok = write("ok.csv", &rows);
    bad(
        &["predict", "--track", &ok, "--occlude", "10-20"],
        "--occlude: \"10-20\"",
    );
    bad(
        &["predict", "--track", &ok, "--occlude", "2990:30"],
        "outside the track",
    );
    bad(
        &["predict", "--track", &ok, "--buffer", "20"],
        "--buffer: 20 is too small",
    );
    bad(&["predict", "--track", &ok, "--delay", "0"], "--delay");
    let junk = write("junk.bin", "not weights");
    bad(
        &["predict", "--track", &ok, "--weights", &junk],
        "not a predictor weights file",
    );
    bad(
        &["track", "--behaviour", "zigzag", "--steps", "3"],
        "unknown behaviour",
    );
    bad(
        &[
            "predict",
            "--track",
            &PathBuf::from("/nonexistent.csv").to_string_lossy(),
        ],
        "/nonexistent.csv: cannot read",
    );
}

#[test]
fn bench_accuracy_tabulates_every_model_per_delay() {
    let v = run_json(&[
        "bench",
        "accuracy",
        "--behaviour",
        "figure8",
        "--steps",
        "3000",
        "--delays",
        "1,5",
        "--buffer",
        "100",
        "--json",
    ]);
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2, "{v}");
    for r in rows {
        for m in ["ann", "cv", "ca", "auto"] {
            for h in ["E2d", "E4d", "E6d"] {
                assert!(r[m][h].as_f64().is_some_and(|e| e > 0.0), "{m} {h}: {r}");
            }
        }
        let e = |m: &str| r[m]["E6d"].as_f64().unwrap();
        // Auto is never far from the best column.
        assert!(e("auto") <= 1.2 * e("ann").min(e("cv")).min(e("ca")), "{r}");
        if r["delay"] == 5 {
            // The buffer spans 500 ticks, more than a loop of the eight (§IV-C: t_patt ≤
            // t_fill): the networks win and auto publishes theirs. (At d = 1 it spans a
            // quarter of a loop, and the CA filter is better.)
            assert!(e("ann") < e("ca") && e("ann") < e("cv"), "{r}");
            assert!(e("auto") <= 1.05 * e("ann"), "{r}");
        }
    }
    let (code, table, err) = run(&[
        "bench",
        "accuracy",
        "--behaviour",
        "car",
        "--steps",
        "2000",
        "--delays",
        "3",
        "--buffer",
        "100",
    ]);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        table.contains("| d | ann | cv | ca | auto | scored |"),
        "{table}"
    );
    assert!(table.lines().any(|l| l.starts_with("| 3 |")), "{table}");
    let (code, _, err) = run(&["bench", "accuracy", "--behaviour", "car", "--delays", "0"]);
    assert_eq!(code, Some(2), "{err}");
}

/// `track` moved by (dx, dy), scaled by `s` and turned by `deg` about the origin, as a new CSV.
fn transformed(track: &str, name: &str, s: f64, deg: f64, dx: f64, dy: f64) -> String {
    let text = std::fs::read_to_string(track).unwrap();
    let (sin, cos) = deg.to_radians().sin_cos();
    let mut out = String::from("t,x,y\n");
    for line in text.lines().skip(1) {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        let (x, y) = (v[1] * s, v[2] * s);
        out += &format!(
            "{},{},{}\n",
            v[0],
            cos * x - sin * y + dx,
            sin * x + cos * y + dy
        );
    }
    let path = scratch(name);
    std::fs::write(&path, out).unwrap();
    path
}

#[test]
fn auto_costs_no_accuracy_at_any_offset_scale_or_rotation_of_a_track() {
    for (behaviour, seed) in [("figure8", "1"), ("car", "12")] {
        let base = track(behaviour, "5000", seed, &format!("auto-{behaviour}.csv"));
        for (tag, s, deg, dx, dy) in [
            ("as-is", 1.0, 0.0, 0.0, 0.0),
            ("far", 1.0, 0.0, 500.0, -300.0),
            ("larger", 3.0, 0.0, 0.0, 0.0),
            ("turned", 1.0, 40.0, 0.0, 0.0),
            ("all", 3.0, 40.0, 500.0, -300.0),
        ] {
            let file = transformed(
                &base,
                &format!("auto-{behaviour}-{tag}.csv"),
                s,
                deg,
                dx,
                dy,
            );
            let v = run_json(&["predict", "--track", &file, "--model", "auto", "--json"]);
            for horizon in ["E2d", "E4d", "E6d"] {
                let auto = v[horizon].as_f64().unwrap();
                let best = ["ann", "cv", "ca"]
                    .iter()
                    .map(|m| v["models"][m][horizon].as_f64().unwrap())
                    .fold(f64::INFINITY, f64::min);
                assert!(
                    auto <= 1.05 * best,
                    "{behaviour} {tag} {horizon}: auto {auto:.4} m, the best single model {best:.4} m"
                );
            }
        }
    }
}

/// `track` with a straight road after its end: `steps` more samples at its last velocity.
fn then_straight(track: &str, name: &str, steps: u32) -> String {
    let text = std::fs::read_to_string(track).unwrap();
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    let (a, b) = (&rows[rows.len() - 2], &rows[rows.len() - 1]);
    let dt = b[0] - a[0];
    let (vx, vy) = ((b[1] - a[1]) / dt, (b[2] - a[2]) / dt);
    let mut out = text.clone();
    for k in 1..=steps {
        let s = f64::from(k) * dt;
        out += &format!("{},{},{}\n", b[0] + s, b[1] + vx * s, b[2] + vy * s);
    }
    let path = scratch(name);
    std::fs::write(&path, out).unwrap();
    path
}

#[test]
fn auto_switches_models_on_a_track_that_changes_character() {
    // A figure of eight the networks learn, then a straight road at the same speed, where a
    // Kalman filter's constant velocity is exact: auto publishes one model, then another.
    let eight = track("figure8", "3000", "1", "changes-eight.csv");
    let file = then_straight(&eight, "changes.csv", 3000);
    let v = run_json(&["predict", "--track", &file, "--model", "auto", "--json"]);
    let share = |m: &str, h: &str| v["models"][m]["chosen_share"][h].as_f64().unwrap();
    for h in ["2d", "4d", "6d"] {
        let ann = share("ann", h);
        let kalman = share("cv", h) + share("ca", h);
        assert!(
            (ann - (1.0 - kalman)).abs() < 1e-9,
            "{h}: the shares cover every tick"
        );
        assert!(
            ann > 0.1 && kalman > 0.1,
            "{h}: auto chose the networks for {ann:.2} of the ticks, a Kalman filter for {kalman:.2}: {v}"
        );
    }
    // Switching is worth it at every horizon: better than any one model over the whole
    // track. Measured: auto 0.0049/0.0125/0.0148 m at +2d/+4d/+6d; the networks
    // 0.093/0.148/0.118, CV 0.046/0.157/0.323, CA 0.020/0.089/0.233. (Judged over the whole
    // fill-in window alone, 2,500 ticks here, auto kept the networks long after the road
    // began: 0.048/0.102/0.096 m, worse than CA at +2d and +4d. The change-point rule of
    // `oats_predictor::arbiter` switches within 40·d.)
    for horizon in ["E2d", "E4d", "E6d"] {
        let auto = v[horizon].as_f64().unwrap();
        for m in ["ann", "cv", "ca"] {
            let single = v["models"][m][horizon].as_f64().unwrap();
            assert!(
                auto < single,
                "{horizon}: auto {auto:.4} m, {m} alone {single:.4} m"
            );
        }
    }
}
