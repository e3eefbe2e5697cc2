//! One frame of the default town, as a person would look at it: `cargo run --release -p
//! oats-camera --example frame -- OUT.ppm [X Y Z [TARGET_X TARGET_Y]]` writes a binary PPM
//! (any image viewer opens it) of the camera at (X, Y, Z) looking down, the target drawn where
//! it is and the detection's box outlined in white.

use nalgebra::Point3;
use oats_camera::detect::Detector;
use oats_camera::render::CHANNELS;
use oats_camera::{render, Intrinsics, Pinhole, Scene, TargetBox};
use std::io::Write;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(out) = args.first() else {
        eprintln!("usage: frame OUT.ppm [X Y Z [TARGET_X TARGET_Y]]");
        std::process::exit(2);
    };
    let number = |i: usize, default: f64| -> f64 {
        args.get(i).map_or(default, |a| {
            a.parse().unwrap_or_else(|_| {
                eprintln!("argument {i}: {a:?} is not a number");
                std::process::exit(2)
            })
        })
    };
    let (x, y, z) = (number(1, 0.0), number(2, 0.0), number(3, 12.0));
    let (tx, ty) = (number(4, x + 3.0), number(5, y + 2.0));
    let file = std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/default-mission.toml"
    ));
    let world = match oats_mission::config::MissionConfig::load(file) {
        Ok(m) => m.world.world(),
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(2)
        }
    };
    let target = TargetBox {
        x: tx,
        y: ty,
        heading_rad: 0.6,
        length_m: 1.8,
        width_m: 0.9,
        height_m: 0.3,
    };
    let k = Intrinsics::from_fov(640, 480, 90f64.to_radians());
    let cam = Pinhole::nadir(k, Point3::new(x, y, z), 0.0);
    let mut frame = vec![0u8; 640 * 480 * CHANNELS];
    render(&Scene::new(&world, Some(target)), &cam, 1, 8, &mut frame);
    match Detector::default().detect(&frame, &cam, &oats_camera::Gate::new(&k, 0.3, 1.8, 20.0)) {
        Some(d) => {
            let [u0, v0, u1, v1] = d.bbox.map(|c| c as usize);
            for u in u0.saturating_sub(2)..=(u1 + 2).min(639) {
                for v in [v0.saturating_sub(2), (v1 + 2).min(479)] {
                    frame[(v * 640 + u) * CHANNELS..][..CHANNELS].fill(255);
                }
            }
            for v in v0.saturating_sub(2)..=(v1 + 2).min(479) {
                for u in [u0.saturating_sub(2), (u1 + 2).min(639)] {
                    frame[(v * 640 + u) * CHANNELS..][..CHANNELS].fill(255);
                }
            }
            eprintln!(
                "target at ({:.2}, {:.2}), found at ({:.2}, {:.2}), {} px, {:.1} px long, sigma {:.3} m",
                tx, ty, d.ground.x, d.ground.y, d.pixels, d.length_px, d.sigma_m
            );
        }
        None => eprintln!("target at ({tx:.2}, {ty:.2}): not found"),
    }
    let written = std::fs::File::create(out).and_then(|mut f| {
        write!(f, "P6\n640 480\n255\n")?;
        f.write_all(&frame)
    });
    if let Err(e) = written {
        eprintln!("{out}: {e}");
        std::process::exit(1);
    }
}
