//! A frame: one ray a pixel through the scene, the surface it meets shaded by how it faces
//! the sun, the sensor's noise added. Pixels are `rgb8`, row by row, written straight into the
//! caller's buffer (a loaned shared-memory sample: no frame is built on the stack and copied;
//! a sample loaned uninitialised is filled once, e.g. with zeros, before it is handed here as
//! bytes).
//!
//! Each solid is traced only within its hull's projection. Of one partly behind the camera's
//! image plane (a building taller than it flies, a power line over it) only the part in front
//! is projected: the hull cut by a plane just in front of the camera.

use crate::noise::offsets;
use crate::pinhole::Pinhole;
use crate::scene::{Scene, Solid, Surface};
use nalgebra::Vector3;

/// Bytes a pixel takes (`rgb8`).
pub const CHANNELS: usize = 3;

/// Colours of the surfaces, before shading.
pub mod palette {
    /// The ground, a grey-green.
    pub const GROUND: [u8; 3] = [112, 122, 98];
    /// The lines every [`super::GRID_M`] metres on the ground, lighter (a person sees the
    /// camera move over them).
    pub const GRID: [u8; 3] = [138, 146, 124];
    /// Buildings, a warm grey.
    pub const BUILDING: [u8; 3] = [186, 178, 166];
    /// A power line's cable.
    pub const CABLE: [u8; 3] = [24, 24, 28];
    /// The target: a red no surface of the town has (the detector looks for it).
    pub const TARGET: [u8; 3] = [225, 32, 40];
    /// Above the horizon.
    pub const SKY: [u8; 3] = [158, 196, 232];
}

/// Spacing of the ground's grid, metres.
pub const GRID_M: f64 = 5.0;

/// The sun's direction, towards it: high, from the south-west (unit length).
const SUN: [f64; 3] = [-0.350_455_889, -0.450_586_143, 0.821_068_083];

/// How bright a face of normal `n` is: an ambient part and Lambert's.
fn shade(n: &Vector3<f64>) -> f64 {
    0.45 + 0.55 * n.dot(&Vector3::from(SUN)).max(0.0)
}

/// The frame `cam` sees of `scene` into `out` (`width × height × 3` bytes, row by row), with
/// noise of up to `noise` levels seeded by `seed` (the frame's number, say).
///
/// Panics if `out` is not the frame's size (a caller's bug: the sample's size is a constant).
pub fn render(scene: &Scene, cam: &Pinhole, seed: u64, noise: u8, out: &mut [u8]) {
    let (w, h) = (cam.k.width as usize, cam.k.height as usize);
    assert_eq!(out.len(), w * h * CHANNELS, "a frame of {w} x {h} rgb8");
    let o = cam.position;
    // Each solid is looked for only within its image bound: most pixels see the ground alone.
    let bounds: Vec<(&Solid, [f64; 4])> = scene
        .solids
        .iter()
        .map(|s| (s, image_bound(s, cam)))
        .collect();
    let mut in_row: Vec<(&Solid, [f64; 4])> = Vec::with_capacity(bounds.len());
    // A pixel's ray, unnormalised (every test takes any length): linear along a row.
    let du = cam.rotation * Vector3::new(1.0 / cam.k.fx, 0.0, 0.0);
    for (v, row) in out.chunks_exact_mut(w * CHANNELS).enumerate() {
        let vc = v as f64 + 0.5;
        in_row.clear();
        in_row.extend(bounds.iter().filter(|(_, b)| b[1] <= vc && vc <= b[3]));
        let d0 = cam.rotation
            * Vector3::new((0.5 - cam.k.cx) / cam.k.fx, (vc - cam.k.cy) / cam.k.fy, 1.0);
        for (u, px) in row.chunks_exact_mut(CHANNELS).enumerate() {
            let uc = u as f64 + 0.5;
            let d = d0 + du * u as f64;
            let here = in_row
                .iter()
                .filter(|(_, b)| b[0] <= uc && uc <= b[2])
                .map(|(s, _)| *s);
            let colour = match scene.trace_among(&o, &d, here) {
                None => palette::SKY,
                Some((surface, t, n)) => {
                    let base = match surface {
                        Surface::Ground => ground(&(o + d * t)),
                        Surface::Building(_) => palette::BUILDING,
                        Surface::Cable(_) => palette::CABLE,
                        Surface::Target => palette::TARGET,
                    };
                    let k = shade(&n);
                    base.map(|c| (f64::from(c) * k) as u8)
                }
            };
            let jitter = offsets(seed, (v * w + u) as u64, noise);
            for ((p, c), j) in px.iter_mut().zip(colour).zip(jitter) {
                *p = (i16::from(c) + j).clamp(0, 255) as u8;
            }
        }
    }
}

/// Depth (along the optical axis) in front of which the camera sees, metres: a surface closer
/// than this would have the camera inside it.
const NEAR_M: f64 = 1e-6;

/// The part of the image `s` can cover: the projection of its hull's part in front of the
/// camera, a pixel wider each way (nothing when none of it is in front).
///
/// The hull cut by the plane at depth [`NEAR_M`] is the hull of its points in front and of
/// where the segments between a point in front and one behind cross the plane (its edges'
/// crossings among them), so the box of their projections holds every pixel that can see it.
fn image_bound(s: &Solid, cam: &Pinhole) -> [f64; 4] {
    let inverse = cam.rotation.inverse();
    let in_camera: Vec<Vector3<f64>> = s
        .hull()
        .iter()
        .map(|p| inverse * (p - cam.position))
        .collect();
    let (front, behind): (Vec<Vector3<f64>>, Vec<Vector3<f64>>) =
        in_camera.into_iter().partition(|c| c.z >= NEAR_M);
    let crossings = front.iter().flat_map(|f| {
        behind.iter().map(move |b| {
            let t = (NEAR_M - b.z) / (f.z - b.z);
            b + (f - b) * t
        })
    });
    let mut bound = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for c in front.iter().copied().chain(crossings) {
        let z = c.z.max(NEAR_M);
        let (u, v) = (cam.k.fx * c.x / z + cam.k.cx, cam.k.fy * c.y / z + cam.k.cy);
        bound = [
            bound[0].min(u),
            bound[1].min(v),
            bound[2].max(u),
            bound[3].max(v),
        ];
    }
    [
        bound[0] - 1.0,
        bound[1] - 1.0,
        bound[2] + 1.0,
        bound[3] + 1.0,
    ]
}

/// The ground's colour at `p`: the grid's lines, or plain.
fn ground(p: &nalgebra::Point3<f64>) -> [u8; 3] {
    let near_line = |x: f64| {
        let f = (x / GRID_M).rem_euclid(1.0);
        !(0.02..=0.98).contains(&f)
    };
    if near_line(p.x) || near_line(p.y) {
        palette::GRID
    } else {
        palette::GROUND
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pinhole::Intrinsics;
    use crate::scene::TargetBox;
    use nalgebra::Point3;
    use oats_mission::world::{BoxObstacle, World};

    /// The bounding rectangle (min u, min v, max u, max v) of the pixels whose colour is
    /// `colour` shaded flat up (a roof), within `tolerance`.
    fn extent_of(frame: &[u8], w: usize, colour: [u8; 3], tolerance: i16) -> [usize; 4] {
        let lit = colour.map(|c| (f64::from(c) * shade(&Vector3::z())) as u8);
        let mut r = [usize::MAX, usize::MAX, 0, 0];
        for (i, px) in frame.chunks_exact(CHANNELS).enumerate() {
            let close = px
                .iter()
                .zip(lit)
                .all(|(a, b)| (i16::from(*a) - i16::from(b)).abs() <= tolerance);
            if close {
                let (u, v) = (i % w, i / w);
                r = [r[0].min(u), r[1].min(v), r[2].max(u), r[3].max(v)];
            }
        }
        r
    }

    #[test]
    fn the_sun_is_a_unit_vector() {
        let sun = Vector3::from(SUN);
        assert!((sun.norm() - 1.0).abs() < 1e-6);
        assert!((sun - Vector3::new(-0.35, -0.45, 0.82).normalize()).norm() < 1e-6);
    }

    #[test]
    fn a_box_seen_from_above_has_its_roof_where_the_pinhole_model_puts_its_corners() {
        // A 6 x 4 m box, 5 m tall, turned 0°, 3 m east and 2 m north of under a camera at
        // 20 m: its roof's corners projected by the model, against the roof's pixels.
        let b = BoxObstacle::new([3.0, 2.0], [6.0, 4.0], 5.0, 0.0);
        let scene = Scene::new(&World::new(vec![b]), None);
        let k = Intrinsics::from_fov(640, 480, 90f64.to_radians());
        let cam = Pinhole::nadir(k, Point3::new(0.0, 0.0, 20.0), 0.0);
        let mut frame = vec![0u8; 640 * 480 * CHANNELS];
        render(&scene, &cam, 1, 0, &mut frame);
        let corners: Vec<_> = [(0.0, 0.0), (6.0, 0.0), (6.0, 4.0), (0.0, 4.0)]
            .iter()
            .map(|&(x, y)| cam.project(&Point3::new(x, y, 5.0)).unwrap())
            .collect();
        let min_u = corners.iter().map(|p| p.x).fold(f64::INFINITY, f64::min);
        let max_u = corners
            .iter()
            .map(|p| p.x)
            .fold(f64::NEG_INFINITY, f64::max);
        let min_v = corners.iter().map(|p| p.y).fold(f64::INFINITY, f64::min);
        let max_v = corners
            .iter()
            .map(|p| p.y)
            .fold(f64::NEG_INFINITY, f64::max);
        let [u0, v0, u1, v1] = extent_of(&frame, 640, palette::BUILDING, 0);
        // A pixel is the roof's when its centre is: the first and last such pixels' edges are
        // within a pixel of the projected corners.
        for (px, model) in [
            (u0 as f64, min_u),
            (v0 as f64, min_v),
            (u1 as f64 + 1.0, max_u),
            (v1 as f64 + 1.0, max_v),
        ] {
            assert!(
                (px - model).abs() <= 1.0,
                "pixel edge {px} vs projected {model}"
            );
        }
        // The roof is 6 x 4 m at 15 m from the camera: 128 x 85 px (fx = 320).
        assert!(((u1 - u0 + 1) as f64 - 6.0 * 320.0 / 15.0).abs() <= 1.0);
        assert!(((v1 - v0 + 1) as f64 - 4.0 * 320.0 / 15.0).abs() <= 1.0);
    }

    #[test]
    fn a_turned_box_and_the_target_land_on_their_projected_pixels_and_noise_is_bounded() {
        let b = BoxObstacle::new([-6.0, -3.0], [5.0, 3.0], 8.0, 35.0);
        let target = TargetBox {
            x: 4.0,
            y: 3.0,
            heading_rad: 0.5,
            length_m: 1.8,
            width_m: 0.9,
            height_m: 0.3,
        };
        let scene = Scene::new(&World::new(vec![b]), Some(target));
        let k = Intrinsics::from_fov(640, 480, 90f64.to_radians());
        let cam = Pinhole::nadir(k, Point3::new(0.0, 0.0, 12.0), 0.3);
        let mut frame = vec![0u8; 640 * 480 * CHANNELS];
        render(&scene, &cam, 9, 6, &mut frame);
        let at = |p: Point3<f64>| {
            let q = cam.project(&p).unwrap();
            let i = (q.y as usize * 640 + q.x as usize) * CHANNELS;
            [frame[i], frame[i + 1], frame[i + 2]]
        };
        let near = |got: [u8; 3], want: [u8; 3]| {
            let lit = want.map(|c| (f64::from(c) * shade(&Vector3::z())) as u8);
            got.iter()
                .zip(lit)
                .all(|(a, b)| (i16::from(*a) - i16::from(b)).abs() <= 6)
        };
        assert!(near(at(Point3::new(-6.0, -3.0, 8.0)), palette::BUILDING));
        assert!(near(at(Point3::new(4.0, 3.0, 0.3)), palette::TARGET));
        assert!(near(at(Point3::new(1.3, -0.6, 0.0)), palette::GROUND));
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(12))]
        #[test]
        fn looking_for_each_solid_only_within_its_image_bound_loses_none(
            boxes in proptest::collection::vec(
                (-25.0..25.0f64, -25.0..25.0f64, 1.0..8.0f64, 1.0..8.0f64, 1.0..16.0f64, 0.0..90.0f64, proptest::bool::weighted(0.2)),
                1..10,
            ),
            cam_x in -10.0..10.0f64, cam_y in -10.0..10.0f64, cam_z in 6.0..25.0f64, heading in -3.2..3.2f64,
        ) {
            let world = World::new(boxes.iter().map(|&(x, y, sx, sy, h, yaw, line)| {
                let b = BoxObstacle::new([x, y], [sx, sy], h, yaw);
                if line { b.seen_through() } else { b }
            }).collect());
            let target = TargetBox { x: cam_x + 1.0, y: cam_y, heading_rad: 0.3, length_m: 1.8, width_m: 0.9, height_m: 0.3 };
            let scene = Scene::new(&world, Some(target));
            let k = Intrinsics::from_fov(160, 120, 90f64.to_radians());
            let cam = Pinhole::nadir(k, Point3::new(cam_x, cam_y, cam_z), heading);
            let mut frame = vec![0u8; 160 * 120 * CHANNELS];
            render(&scene, &cam, 0, 0, &mut frame);
            proptest::prop_assert_eq!(untraced_pixel(&scene, &cam, &frame), None);
        }
    }

    /// The first pixel of `frame` (rendered without noise) whose colour is not that of a trace
    /// through every solid of `scene`.
    fn untraced_pixel(scene: &Scene, cam: &Pinhole, frame: &[u8]) -> Option<(usize, usize)> {
        let (w, h) = (cam.k.width as usize, cam.k.height as usize);
        for v in 0..h {
            for u in 0..w {
                let d = cam.ray(u as f64 + 0.5, v as f64 + 0.5).into_inner();
                let colour = match scene.trace(&cam.position, &d) {
                    None => palette::SKY,
                    Some((surface, t, n)) => {
                        let base = match surface {
                            Surface::Ground => ground(&(cam.position + d * t)),
                            Surface::Building(_) => palette::BUILDING,
                            Surface::Cable(_) => palette::CABLE,
                            Surface::Target => palette::TARGET,
                        };
                        base.map(|c| (f64::from(c) * shade(&n)) as u8)
                    }
                };
                let i = (v * w + u) * CHANNELS;
                if frame[i..i + CHANNELS] != colour {
                    return Some((u, v));
                }
            }
        }
        None
    }

    #[test]
    fn a_block_taller_than_the_camera_is_traced_only_where_its_front_part_projects() {
        // The camera at 10 m, 6 m west of a 14-m block's west wall: the block rises past the
        // camera's height, so part of it is behind the image plane; its part in front covers
        // the image's east side only.
        let world = World::new(vec![BoxObstacle::new([10.0, 0.0], [8.0, 8.0], 14.0, 0.0)]);
        let scene = Scene::new(&world, None);
        let k = Intrinsics::from_fov(160, 120, 90f64.to_radians());
        let cam = Pinhole::nadir(k, Point3::new(0.0, 0.0, 10.0), 0.0);
        let bound = image_bound(&scene.solids[0], &cam);
        assert!(
            bound[0] > 80.0 && bound[0] < 160.0,
            "its west edge is in the image's east half, not at its edge: {bound:?}"
        );
        let mut frame = vec![0u8; 160 * 120 * CHANNELS];
        render(&scene, &cam, 0, 0, &mut frame);
        assert_eq!(untraced_pixel(&scene, &cam, &frame), None);
        // Wholly behind the image plane (the camera looking down from under a roof's height,
        // the block behind it): no pixel to trace.
        let up = World::new(vec![BoxObstacle::new([0.0, 0.0], [2.0, 2.0], 30.0, 0.0)]);
        let high = Scene::new(&up, None);
        let under = Pinhole::nadir(k, Point3::new(0.0, 0.0, -1.0), 0.0);
        let b = image_bound(&high.solids[0], &under);
        assert!(b[0] > b[2] && b[1] > b[3], "an empty bound: {b:?}");
    }

    #[test]
    fn a_cable_a_few_metres_below_is_drawn_its_whole_width() {
        // 6 m below at full resolution the cable is 4 px across: every pixel of its band
        // against a trace through every solid.
        let line = BoxObstacle::new([0.0, -30.0], [70.0, 0.3], 14.0, 0.0).seen_through();
        let scene = Scene::new(&World::new(vec![line]), None);
        let k = Intrinsics::from_fov(640, 480, 90f64.to_radians());
        let cam = Pinhole::nadir(k, Point3::new(0.0, -30.0, 20.0), 0.0);
        let mut frame = vec![0u8; 640 * 480 * CHANNELS];
        render(&scene, &cam, 0, 0, &mut frame);
        let mut cable_px = 0;
        for v in 230..250usize {
            for u in 0..640usize {
                let d = cam.ray(u as f64 + 0.5, v as f64 + 0.5).into_inner();
                let hit = scene.trace(&cam.position, &d).map(|(s, _, _)| s);
                let i = (v * 640 + u) * CHANNELS;
                let dark = frame[i] < 60;
                assert_eq!(dark, hit == Some(Surface::Cable(0)), "pixel ({u}, {v})");
                cable_px += usize::from(dark);
            }
        }
        assert!(cable_px >= 640 * 3, "{cable_px} cable pixels");
    }

    #[test]
    #[should_panic(expected = "a frame of 640 x 480 rgb8")]
    fn a_buffer_of_another_size_is_a_bug_said_so() {
        let k = Intrinsics::from_fov(640, 480, 1.0);
        let cam = Pinhole::nadir(k, Point3::new(0.0, 0.0, 10.0), 0.0);
        render(
            &Scene::new(&World::default(), None),
            &cam,
            0,
            0,
            &mut [0u8; 10],
        );
    }
}
