//! Finding the target in a frame: the pixels of its colour (whatever the light: red well above
//! green and blue), grouped into 4-connected components, the largest kept if it is long
//! enough to be told from a speck (the camera model's `min_target_px`, counted as the model
//! counts pixels); its pixels are taken to the plane of the target's roof and the fix is their
//! mean. What the detector cannot know it does not claim: a target partly behind a box, or cut
//! by the image's edge, is a shorter blob, and its fix's noise figure grows by half the length
//! it is short of (how far the hidden part can pull the centre); a blob too short is no
//! detection.

use crate::pinhole::Pinhole;
use crate::render::CHANNELS;
use nalgebra::{Point2, Point3};

/// Whether a pixel is the target's colour: red, whatever its shading and noise of up to 15
/// levels; no building, ground, cable or sky colour is.
pub fn is_target(px: &[u8]) -> bool {
    let (r, g, b) = (i32::from(px[0]), i32::from(px[1]), i32::from(px[2]));
    r >= 60 && r >= 2 * g + 20 && r >= 2 * b + 20
}

/// The target found in a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    /// The blob's centroid, pixel coordinates (a pixel's centre at +0.5).
    pub centroid: Point2<f64>,
    /// Its pixels.
    pub pixels: usize,
    /// Its bounding box: first column, first row, last column, last row.
    pub bbox: [u32; 4],
    /// Its length along its main axis on the plane of the target's roof, metres (√12 σ: a
    /// rectangle's length from its spread).
    pub length_m: f64,
    /// That length as the camera model counts pixels: over the slant range and the model's
    /// pixel angle ([`Gate::pixel_rad`]; a pinhole's own pixels span less towards the edge, so
    /// they would count the same car longer there).
    pub length_px: f64,
    /// Where its pixels lie on the plane of the target's roof, on average: the fix, world
    /// metres.
    pub ground: Point3<f64>,
    /// From the camera to there, metres.
    pub slant_m: f64,
    /// The fix's standard deviation: a pixel's footprint at the slant range, and half of any
    /// length the blob is short of the target's, metres.
    pub sigma_m: f64,
}

/// What the detector is told of the target and of the camera model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gate {
    /// Height of the target's roof above the ground, metres.
    pub roof_m: f64,
    /// The target's length, metres: a blob shorter on the roof's plane is a partial view.
    pub length_m: f64,
    /// Fewest pixels its length must span (the camera model's `min_target_px`).
    pub min_length_px: f64,
    /// The camera model's pixel angle, radians (field of view over pixels).
    pub pixel_rad: f64,
}

impl Gate {
    /// The gate for a car of `length_m` with its roof at `roof_m`, seen by a camera of `k`,
    /// at least `min_length_px` long.
    pub fn new(
        k: &crate::pinhole::Intrinsics,
        roof_m: f64,
        length_m: f64,
        min_length_px: f64,
    ) -> Gate {
        Gate {
            roof_m,
            length_m,
            min_length_px,
            pixel_rad: k.model_pixel_rad(),
        }
    }
}

/// A detector, holding its scratch buffers from frame to frame (a frame's labels are not
/// allocated anew each time).
#[derive(Debug, Default)]
pub struct Detector {
    seen: Vec<bool>,
    stack: Vec<u32>,
    /// The pixels of the blob being flooded, and of the largest so far.
    members: Vec<u32>,
    best_members: Vec<u32>,
}

/// Of a blob, the pixels at least this share of its brightest red are its roof's: the roof
/// faces up and is lit most; the walls a camera off to the side also sees are darker, and lie
/// below the roof's plane, so counted on it they would pull the fix towards the camera.
const ROOF_SHARE: f64 = 0.85;

/// One connected blob's sums: of its pixels, and of where they lie on the roof's plane.
#[derive(Debug, Default, Clone, Copy)]
struct Blob {
    n: usize,
    su: f64,
    sv: f64,
    bbox: [u32; 4],
    /// Its pixels that meet the plane.
    on: usize,
    /// Sums of x, y, x², y², xy on the plane, metres.
    m: [f64; 5],
}

impl Blob {
    fn add(&mut self, u: u32, v: u32, on_plane: Option<Point3<f64>>) {
        if self.n == 0 {
            self.bbox = [u, v, u, v];
        }
        self.n += 1;
        self.su += f64::from(u) + 0.5;
        self.sv += f64::from(v) + 0.5;
        self.bbox = [
            self.bbox[0].min(u),
            self.bbox[1].min(v),
            self.bbox[2].max(u),
            self.bbox[3].max(v),
        ];
        // A pixel of a nadir camera always meets the plane below it; one that does not is
        // left out of the figures on the plane.
        if let Some(p) = on_plane {
            self.on += 1;
            self.m[0] += p.x;
            self.m[1] += p.y;
            self.m[2] += p.x * p.x;
            self.m[3] += p.y * p.y;
            self.m[4] += p.x * p.y;
        }
    }

    fn centroid(&self) -> Point2<f64> {
        let n = self.n as f64;
        Point2::new(self.su / n, self.sv / n)
    }

    /// The mean of its pixels on the plane (none: no pixel meets it).
    fn on_plane(&self, height: f64) -> Option<Point3<f64>> {
        let n = self.on as f64;
        (self.on > 0).then(|| Point3::new(self.m[0] / n, self.m[1] / n, height))
    }

    /// √12 × the standard deviation along the main axis, on the plane.
    fn length(&self) -> f64 {
        let n = self.on.max(1) as f64;
        let (cx, cy) = (self.m[0] / n, self.m[1] / n);
        let (a, b, d) = (
            self.m[2] / n - cx * cx,
            self.m[4] / n - cx * cy,
            self.m[3] / n - cy * cy,
        );
        let largest = (a + d) / 2.0 + (((a - d) / 2.0).powi(2) + b * b).sqrt();
        (12.0 * largest.max(0.0)).sqrt()
    }
}

impl Detector {
    /// The target in `frame` (`rgb8` of `cam`'s size), if a blob of its colour long enough
    /// for `gate` is there.
    pub fn detect(&mut self, frame: &[u8], cam: &Pinhole, gate: &Gate) -> Option<Detection> {
        let roof_m = gate.roof_m;
        let (w, h) = (cam.k.width, cam.k.height);
        let n = (w * h) as usize;
        assert_eq!(frame.len(), n * CHANNELS, "a frame of {w} x {h} rgb8");
        self.seen.clear();
        self.seen.resize(n, false);
        let mut best = Blob::default();
        for start in 0..n {
            if self.seen[start] || !is_target(&frame[start * CHANNELS..][..CHANNELS]) {
                continue;
            }
            let blob = self.flood(frame, cam, roof_m, start as u32);
            if blob.n > best.n {
                best = blob;
                std::mem::swap(&mut self.members, &mut self.best_members);
            }
        }
        if best.n == 0 {
            return None;
        }
        let roof = self.roof(frame, cam, roof_m);
        let on_roof = if roof.on >= 4 { &roof } else { &best };
        let ground = on_roof.on_plane(roof_m)?;
        let slant_m = (ground - cam.position).norm();
        let length_m = on_roof.length();
        let length_px = length_m / (slant_m * gate.pixel_rad);
        let footprint = slant_m * gate.pixel_rad;
        let short_by = (gate.length_m - length_m).max(0.0);
        (length_px >= gate.min_length_px).then_some(Detection {
            centroid: best.centroid(),
            pixels: best.n,
            bbox: best.bbox,
            length_m,
            length_px,
            ground,
            slant_m,
            sigma_m: footprint + short_by / 2.0,
        })
    }

    /// The largest blob's roof: its pixels of at least [`ROOF_SHARE`] of its brightest red.
    fn roof(&self, frame: &[u8], cam: &Pinhole, height: f64) -> Blob {
        let red = |i: u32| f64::from(frame[i as usize * CHANNELS]);
        let brightest = self
            .best_members
            .iter()
            .map(|i| red(*i))
            .fold(0.0, f64::max);
        let mut roof = Blob::default();
        for &i in &self.best_members {
            if red(i) >= ROOF_SHARE * brightest {
                let (u, v) = (i % cam.k.width, i / cam.k.width);
                let on_plane = cam.to_plane(f64::from(u) + 0.5, f64::from(v) + 0.5, height);
                roof.add(u, v, on_plane);
            }
        }
        roof
    }

    /// The 4-connected blob of target pixels from `start`, marked seen (its pixels in
    /// `members`); its pixels taken to the plane at `height`.
    fn flood(&mut self, frame: &[u8], cam: &Pinhole, height: f64, start: u32) -> Blob {
        let (w, h) = (cam.k.width, cam.k.height);
        let mut blob = Blob::default();
        self.members.clear();
        self.stack.clear();
        self.stack.push(start);
        self.seen[start as usize] = true;
        while let Some(i) = self.stack.pop() {
            self.members.push(i);
            let (u, v) = (i % w, i / w);
            let on_plane = cam.to_plane(f64::from(u) + 0.5, f64::from(v) + 0.5, height);
            blob.add(u, v, on_plane);
            let mut visit = |j: u32| {
                let ju = j as usize;
                if !self.seen[ju] && is_target(&frame[ju * CHANNELS..][..CHANNELS]) {
                    self.seen[ju] = true;
                    self.stack.push(j);
                }
            };
            if u > 0 {
                visit(i - 1);
            }
            if u + 1 < w {
                visit(i + 1);
            }
            if v > 0 {
                visit(i - w);
            }
            if v + 1 < h {
                visit(i + w);
            }
        }
        blob
    }
}

/// [`Detector::detect`] with buffers of its own (a test, a one-off).
pub fn detect(frame: &[u8], cam: &Pinhole, gate: &Gate) -> Option<Detection> {
    Detector::default().detect(frame, cam, gate)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pinhole::Intrinsics;
    use crate::render::{palette, render};
    use crate::scene::{Scene, TargetBox};
    use oats_mission::world::{BoxObstacle, World};
    use proptest::prelude::*;

    fn car(x: f64, y: f64, heading_rad: f64) -> TargetBox {
        TargetBox {
            x,
            y,
            heading_rad,
            length_m: 1.8,
            width_m: 0.9,
            height_m: 0.3,
        }
    }

    fn camera(x: f64, y: f64, z: f64) -> Pinhole {
        let k = Intrinsics::from_fov(640, 480, 90f64.to_radians());
        Pinhole::nadir(k, Point3::new(x, y, z), 0.0)
    }

    fn gate(cam: &Pinhole, min_length_px: f64) -> Gate {
        Gate::new(&cam.k, 0.3, 1.8, min_length_px)
    }

    fn frame(world: &World, target: TargetBox, cam: &Pinhole) -> Vec<u8> {
        let mut f = vec![0u8; 640 * 480 * CHANNELS];
        render(&Scene::new(world, Some(target)), cam, 3, 8, &mut f);
        f
    }

    #[test]
    fn no_colour_of_the_town_is_taken_for_the_target_whatever_its_shading() {
        for base in [
            palette::GROUND,
            palette::GRID,
            palette::BUILDING,
            palette::CABLE,
            palette::SKY,
        ] {
            for k in [0.45, 0.7, 1.0] {
                for jitter in [-8i32, 0, 8] {
                    let px: Vec<u8> = base
                        .iter()
                        .map(|c| ((f64::from(*c) * k) as i32 + jitter).clamp(0, 255) as u8)
                        .collect();
                    assert!(!is_target(&px), "{base:?} x {k} + {jitter}");
                }
            }
        }
        for k in [0.45, 0.7, 1.0] {
            let px: Vec<u8> = palette::TARGET
                .iter()
                .map(|c| ((f64::from(*c) * k) as i32 - 8).clamp(0, 255) as u8)
                .collect();
            assert!(is_target(&px), "the target at {k}");
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]
        #[test]
        fn the_target_is_found_within_a_few_pixels_footprints_of_where_it_is(
            fx in -0.8..0.8f64, fy in -0.8..0.8f64, heading in -3.2..3.2f64, z in 8.0..20.0f64,
        ) {
            // Anywhere in the inner 80 % of the frame (its half-width is z, its half-height
            // 0.75 z at 90° across 640 x 480).
            let (x, y) = (fx * z, fy * 0.75 * z);
            let cam = camera(0.0, 0.0, z);
            let target = car(x, y, heading);
            let d = detect(&frame(&World::default(), target, &cam), &cam, &gate(&cam, 10.0));
            let d = d.expect("the target in plain view");
            let miss = ((d.ground.x - x).powi(2) + (d.ground.y - y).powi(2)).sqrt();
            // The roof's pixels alone: the walls the camera sees do not pull the fix.
            prop_assert!(miss < 3.0 * d.sigma_m, "missed by {miss} m (sigma {})", d.sigma_m);
            // Its length on the roof's plane: the car's 1.8 m (its roof's pixels; the walls
            // it sees are left out).
            prop_assert!((d.length_m / 1.8 - 1.0).abs() < 0.1, "{} m", d.length_m);
        }
    }

    #[test]
    fn a_target_behind_a_box_is_not_seen_and_one_too_far_is_too_short() {
        // The camera at 10 m over the origin, a 12-m block between it and a car 9 m east.
        let block = BoxObstacle::new([6.0, 0.0], [2.0, 6.0], 12.0, 0.0);
        let world = World::new(vec![block]);
        let cam = camera(0.0, 0.0, 10.0);
        let car = car(9.0, 0.0, 0.0);
        assert!(
            detect(&frame(&world, car, &cam), &cam, &gate(&cam, 20.0)).is_none(),
            "seen through a box"
        );
        assert!(detect(
            &frame(&World::default(), car, &cam),
            &cam,
            &gate(&cam, 20.0)
        )
        .is_some());
        // From 60 m up the car spans 1.8 / (60 × 1/320) ≈ 9.6 px: below the 20 px asked for.
        let high = camera(0.0, 0.0, 60.0);
        let f = frame(&World::default(), self::car(0.0, 0.0, 0.0), &high);
        assert!(detect(&f, &high, &gate(&high, 20.0)).is_none());
        assert!(detect(&f, &high, &gate(&high, 5.0)).is_some());
    }

    #[test]
    fn the_car_is_seen_out_to_the_camera_models_range_and_not_beyond() {
        // 90° over 640 px: a pixel is 2.45 mrad to the model, so a 1.8-m car spans 20 px at
        // 36.7 m (the pinhole's 1/fx at the centre would count it 20 px at 28.8 m).
        let seen = |z: f64| {
            let cam = camera(0.0, 0.0, z);
            detect(
                &frame(&World::default(), car(0.0, 0.0, 0.0), &cam),
                &cam,
                &gate(&cam, 20.0),
            )
        };
        assert!(seen(33.0).is_some(), "at 33 m");
        assert!(seen(40.0).is_none(), "at 40 m");
    }

    #[test]
    fn a_car_half_behind_a_box_is_found_with_a_noise_figure_that_covers_its_miss() {
        // From 20 m over the origin, a 5-m box at x 6..8 hides the roof's plane out to
        // x = 10.5 (the ray over its far top edge); a car centred there is half hidden.
        let world = World::new(vec![BoxObstacle::new([7.0, 0.0], [2.0, 6.0], 5.0, 0.0)]);
        let cam = camera(0.0, 0.0, 20.0);
        let d = detect(
            &frame(&world, car(10.5, 0.0, 0.0), &cam),
            &cam,
            &gate(&cam, 10.0),
        )
        .expect("the half in view");
        let miss = ((d.ground.x - 10.5).powi(2) + d.ground.y.powi(2)).sqrt();
        assert!(d.length_m < 1.2, "{} m long", d.length_m);
        assert!(miss > 0.2, "the hidden half pulls the fix: {miss}");
        assert!(
            miss <= 1.5 * d.sigma_m,
            "missed by {miss} m, sigma {} m",
            d.sigma_m
        );
    }

    #[test]
    fn an_empty_frame_is_no_detection() {
        let cam = camera(0.0, 0.0, 10.0);
        let mut f = vec![0u8; 640 * 480 * CHANNELS];
        render(&Scene::new(&World::default(), None), &cam, 0, 8, &mut f);
        assert!(detect(&f, &cam, &gate(&cam, 1.0)).is_none());
    }
}
