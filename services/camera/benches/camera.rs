//! Render and detection time per 640 x 480 frame in the default town, from the cruise
//! altitude over the town's middle with the car in view (criterion's median is the figure).

use criterion::{criterion_main, Criterion};
use nalgebra::Point3;
use oats_camera::detect::Detector;
use oats_camera::render::CHANNELS;
use oats_camera::{render, Intrinsics, Pinhole, Scene, TargetBox};

fn town() -> oats_mission::world::World {
    let file = std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/default-mission.toml"
    ));
    oats_mission::config::MissionConfig::load(file)
        .expect("the default mission")
        .world
        .world()
}

fn frames(c: &mut Criterion) {
    let world = town();
    let target = TargetBox {
        x: 4.0,
        y: 3.0,
        heading_rad: 0.4,
        length_m: 1.8,
        width_m: 0.9,
        height_m: 0.3,
    };
    let scene = Scene::new(&world, Some(target));
    let k = Intrinsics::from_fov(640, 480, 90f64.to_radians());
    let cam = Pinhole::nadir(k, Point3::new(0.0, 0.0, 10.0), 0.0);
    let mut frame = vec![0u8; 640 * 480 * CHANNELS];
    let mut seed = 0;
    c.bench_function("render 640x480, default town", |b| {
        b.iter(|| {
            seed += 1;
            render(&scene, &cam, seed, 8, &mut frame)
        })
    });
    let mut detector = Detector::default();
    c.bench_function("detect 640x480", |b| {
        b.iter(|| detector.detect(&frame, &cam, &oats_camera::Gate::new(&k, 0.3, 1.8, 20.0)))
    });
}

/// The camera's benchmarks, configured from the command line (`cargo bench -- FILTER`); what
/// `criterion_group!` would write, with its doc.
pub fn camera_benches() {
    let mut c = Criterion::default().configure_from_args();
    frames(&mut c);
}

criterion_main!(camera_benches);
