//! Scripted target tracks (`t,x,y` CSV) for missions whose target replays a known road.

/// A road round three sides of a block taller than the cruise altitude (x −3..3, y −2..10,
/// 14 m): north along x = −7, east along y = 14, south along x = 7, corners of 4 m radius,
/// 2 m/s, sampled at 20 Hz as `t,x,y`.
pub fn round_the_block_csv() -> String {
    let mut points: Vec<(f64, f64)> = Vec::new();
    let line = |points: &mut Vec<(f64, f64)>, a: (f64, f64), b: (f64, f64)| {
        let n = ((b.0 - a.0).hypot(b.1 - a.1) / 0.1).round() as usize;
        points.extend((0..n).map(|i| {
            let s = i as f64 / n as f64;
            (a.0 + (b.0 - a.0) * s, a.1 + (b.1 - a.1) * s)
        }));
    };
    let arc = |points: &mut Vec<(f64, f64)>, c: (f64, f64), from: f64, to: f64| {
        let n = ((to - from).abs() * 4.0 / 0.1).round() as usize;
        points.extend((0..n).map(|i| {
            let a = from + (to - from) * i as f64 / n as f64;
            (c.0 + 4.0 * a.cos(), c.1 + 4.0 * a.sin())
        }));
    };
    use std::f64::consts::{FRAC_PI_2, PI};
    line(&mut points, (-7.0, -20.0), (-7.0, 10.0));
    arc(&mut points, (-3.0, 10.0), PI, FRAC_PI_2);
    line(&mut points, (-3.0, 14.0), (3.0, 14.0));
    arc(&mut points, (3.0, 10.0), FRAC_PI_2, 0.0);
    line(&mut points, (7.0, 10.0), (7.0, -20.0));
    let mut csv = String::from("t,x,y\n");
    for (i, (x, y)) in points.iter().enumerate() {
        csv.push_str(&format!("{:.2},{x:.4},{y:.4}\n", i as f64 * 0.05));
    }
    csv
}

/// The car driven east at 1.5 m/s along y = 0 from x = −30 for 65 s, sampled at 20 Hz as
/// `t,x,y`: through a building across its road (a parking garage) when a mission has one.
pub fn east_through_the_garage_csv() -> String {
    let mut csv = String::from("t,x,y\n");
    for i in 0..=1300 {
        let t = i as f64 * 0.05;
        csv.push_str(&format!("{t:.2},{:.4},0.0\n", -30.0 + 1.5 * t));
    }
    csv
}

/// A mission of `duration_s` whose car replays `track` (written from
/// [`east_through_the_garage_csv`]) through a 5-m high garage `length_m` long centred at
/// x = 5, followed from 35 m behind; lost after 8 s unseen.
pub fn garage_mission(track: &std::path::Path, duration_s: f64, length_m: f64) -> String {
    std::fs::write(track, east_through_the_garage_csv()).unwrap();
    super::Replay {
        name: "garage",
        duration_s,
        seed: 4,
        start: [-35.0, -5.0, 10.0],
        speed_mps: 1.5,
        plant: "",
        rest: &format!(
            "[predictor]
lost_after_s = 8.0

[[world.obstacle]]
center = [5.0, 0.0]
size = [{length_m:?}, 8.0]
height = 5.0
"
        ),
    }
    .toml(track)
}

/// A mission of `duration_s` whose car replays `track` (written from
/// [`round_the_block_csv`]) round a 14-m block, in wind, followed from its start.
pub fn round_the_block_mission(track: &std::path::Path, duration_s: f64) -> String {
    std::fs::write(track, round_the_block_csv()).unwrap();
    super::Replay {
        name: "round-the-block",
        duration_s,
        seed: 1,
        start: [-12.0, -25.0, 10.0],
        speed_mps: 2.0,
        plant: "max_speed_mps = 6.0\nwind_mps = [1.0, 0.5]\n",
        rest: "[[world.obstacle]]
center = [0.0, 4.0]
size = [6.0, 12.0]
height = 14.0
",
    }
    .toml(track)
}
