use super::*;
use oats_mission::config::CameraConfig;
use oats_mission::world::BoxObstacle;
use proptest::prelude::*;

const DT: f64 = 0.05;

fn motion() -> Motion {
    Motion {
        typical_speed: 3.0,
        min_turn_radius: 4.0,
        decisions_per_s: 0.5,
        avoids_buildings: true,
        area_radius: None,
    }
}

fn camera() -> Camera {
    Camera::new(&CameraConfig::default(), 1.5)
}

/// A target seen driving east at 3 m/s for a second, up to (0, 0) at tick 20.
fn seen_driving_east() -> Belief {
    let mut b = Belief::new(motion(), DT, 7, 30);
    for k in 0..=20u64 {
        let x = (k as f64 - 20.0) * 3.0 * DT;
        b.seen(k, Point2::new(x, 0.0));
    }
    b
}

fn tick<'a>(
    world: &'a World,
    camera: &'a Camera,
    at: Point3<f64>,
    guess: Point2<f64>,
) -> HiddenTick<'a> {
    HiddenTick {
        world,
        camera,
        camera_at: at,
        guess,
        uncertainty_m: 2.0,
        reach_m: 20.0,
        step_m: 20.0,
    }
}

#[test]
fn a_trusted_fill_in_the_camera_cannot_see_is_the_estimate() {
    let world = World::default();
    let cam = camera();
    let mut b = seen_driving_east();
    // The camera far off: it sees none of the ground round the target.
    let far = Point3::new(500.0, 500.0, 10.0);
    let guess = Point2::new(1.5, 0.2);
    assert_eq!(b.hidden(21, &tick(&world, &cam, far, guess)), guess);
}

#[test]
fn a_fill_in_where_the_camera_looks_and_sees_nothing_gives_way_to_the_hypotheses() {
    let world = World::default();
    let cam = camera();
    let mut b = seen_driving_east();
    // The camera looks at the ground ahead of the target, the guess inside what it sees: had
    // the target driven on there, it would have been seen. It is behind, where the camera
    // does not look.
    let guess = Point2::new(1.5, 0.0);
    let ahead = Point3::new(6.0, 0.0, 6.0);
    assert!(cam.sees(&world, &ahead, &guess));
    let e = b.hidden(21, &tick(&world, &cam, ahead, guess));
    assert!(e.x < guess.x - 1.0, "drawn back from the seen ground: {e}");
}

#[test]
fn past_the_trusted_ticks_a_fill_in_that_ran_on_is_pulled_back_to_where_the_target_can_be() {
    // A building east of the last fix: the target cannot have driven on east through it, and
    // a fill-in that carries on east past the wall is drawn to the hypotheses that turned.
    let world = World::new(vec![BoxObstacle::new([7.0, 0.0], [2.0, 30.0], 15.0, 0.0)]);
    let cam = camera();
    let mut b = seen_driving_east();
    let far = Point3::new(500.0, 500.0, 10.0);
    let mut e = Point2::origin();
    for k in 21..=100u64 {
        let hidden_s = (k - 20) as f64 * DT;
        let guess = Point2::new(3.0 * hidden_s, 0.0);
        let mut t = tick(&world, &cam, far, guess);
        t.uncertainty_m = 1.0 + 1.5 * hidden_s;
        e = b.hidden(k, &t);
    }
    assert!(e.x < 5.0, "not through the wall: {e}");
}

#[test]
fn a_new_fix_forgets_the_occlusion() {
    let world = World::default();
    let cam = camera();
    let mut b = seen_driving_east();
    let far = Point3::new(500.0, 500.0, 10.0);
    b.hidden(21, &tick(&world, &cam, far, Point2::new(0.2, 0.0)));
    assert!(b.cloud.is_some());
    b.seen(22, Point2::new(0.3, 0.0));
    assert!(b.cloud.is_none());
}

#[test]
fn before_any_fix_the_guess_is_the_estimate() {
    let world = World::default();
    let cam = camera();
    let mut b = Belief::new(motion(), DT, 1, 30);
    let g = Point2::new(4.0, 4.0);
    let at = Point3::new(4.0, 4.0, 10.0);
    assert_eq!(b.hidden(3, &tick(&world, &cam, at, g)), g);
}

#[test]
fn the_weighted_mean_leans_to_the_hypotheses_near_the_guess() {
    let c = Cloud::scatter(Point2::new(0.0, 0.0), 10.0, motion(), 3);
    let near_right = weighted_mean(&c, Point2::new(8.0, 0.0), 1.0).unwrap();
    let wide = weighted_mean(&c, Point2::new(8.0, 0.0), 1e3).unwrap();
    assert!(near_right.x > 5.0, "{near_right}");
    assert!(
        wide.coords.norm() < 2.0,
        "a wide normal is the cloud's mean: {wide}"
    );
}

proptest! {
    /// Whatever the fill-in guesses, and wherever the camera is, the estimate stays in the
    /// disc the target can have reached and moves no faster than the target.
    #[test]
    fn the_estimate_never_leaves_the_reachable_disc(
        gx in -80.0..80.0f64, gy in -80.0..80.0f64,
        cx in -30.0..30.0f64, cy in -30.0..30.0f64, cz in 5.0..30.0f64,
        ticks in 1u64..80, unc in 0.0..30.0f64,
    ) {
        let world = World::new(vec![BoxObstacle::new([8.0, 5.0], [4.0, 4.0], 12.0, 0.0)]);
        let cam = camera();
        let mut b = seen_driving_east();
        let step = 3.3 * DT;
        let mut previous = Point2::origin();
        for k in 21..21 + ticks {
            let reach = 0.5 + step * (k - 20) as f64;
            let t = HiddenTick {
                world: &world,
                camera: &cam,
                camera_at: Point3::new(cx, cy, cz),
                guess: Point2::new(gx, gy),
                uncertainty_m: unc,
                reach_m: reach,
                step_m: step,
            };
            let e = b.hidden(k, &t);
            prop_assert!(e.coords.norm() <= reach + 1e-9, "{} beyond {}", e, reach);
            prop_assert!((e - previous).norm() <= step + 1e-9, "a jump from {} to {}", previous, e);
            previous = e;
        }
    }
}
