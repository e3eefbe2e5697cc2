//! `camera.svg`: a contact sheet of a rendered mission's kept frames. Up to six frames spread
//! over the flight, each with the detector's fix boxed (a car's length around where the fix
//! lands in the frame, through the frame's nadir pose) and the truth marked, and a caption of
//! what the detector said. The frames are embedded (JPEG), so the sheet is one file.

use crate::kept_frames::kept_frames;
use base64::Engine as _;
use nalgebra::Point3;
use oats_camera::{Intrinsics, Pinhole};
use oats_draw::escape;
use oats_shared::flight_log::Record;
use oats_shared::wire::{TargetObservation, FRAME_HEIGHT, FRAME_WIDTH};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Frames on a sheet.
const SHEET_FRAMES: usize = 6;
/// Frames across a sheet's row.
const ACROSS: usize = 3;
/// A frame on the sheet is half its size.
const SCALE: f64 = 0.5;

/// What the log says of one shown frame's tick.
#[derive(Debug, Default, Clone, Copy)]
struct Shown {
    camera: Option<Point3<f64>>,
    truth: Option<[f64; 2]>,
    observation: Option<TargetObservation>,
}

/// The frames a sheet shows and what the log says of their ticks.
pub struct ContactSheet {
    frames: Vec<(u64, PathBuf)>,
    ticks: BTreeMap<u64, Shown>,
}

impl ContactSheet {
    /// The sheet of `run_dir`'s kept frames (`None` without any): up to six, evenly spread.
    pub fn of(run_dir: &Path) -> Option<Self> {
        let all = kept_frames(run_dir);
        if all.is_empty() {
            return None;
        }
        let n = all.len().min(SHEET_FRAMES);
        let frames: Vec<(u64, PathBuf)> = (0..n)
            .map(|i| all[i * (all.len() - 1) / (n - 1).max(1)].clone())
            .collect();
        let ticks = frames.iter().map(|(k, _)| (*k, Shown::default())).collect();
        Some(ContactSheet { frames, ticks })
    }

    /// Notes a record of the log if it is of a shown frame's tick.
    pub fn add(&mut self, r: &Record) {
        let Some(t) = self.ticks.get_mut(&r.header().tick) else {
            return;
        };
        match r {
            Record::VehicleState(s) => {
                let p = s.true_position;
                t.camera = Some(Point3::new(p.x, p.y, p.z));
            }
            Record::TargetTruth(s) if t.truth.is_none() => {
                t.truth = Some([s.position.x, s.position.y]);
            }
            Record::TargetObservation(o) if t.observation.is_none() => t.observation = Some(*o),
            _ => {}
        }
    }

    /// The sheet as SVG: the camera's field of view across (radians), the car's length (m),
    /// the tick's seconds.
    pub fn svg(&self, fov_rad: f64, length_m: f64, dt_s: f64) -> Result<String, String> {
        let k = Intrinsics::from_fov(FRAME_WIDTH, FRAME_HEIGHT, fov_rad);
        let (w, h) = (f64::from(k.width) * SCALE, f64::from(k.height) * SCALE);
        let caption = 22.0;
        let rows = self.frames.len().div_ceil(ACROSS);
        let across = self.frames.len().min(ACROSS);
        let (width, height) = (
            across as f64 * (w + 10.0) + 10.0,
            rows as f64 * (h + caption + 10.0) + 40.0,
        );
        let mut out = String::new();
        let _ = writeln!(
            out,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.0} {height:.0}" font-family="sans-serif" font-size="12">"#
        );
        let _ = writeln!(out, r#"<rect width="100%" height="100%" fill="white"/>"#);
        let _ = writeln!(
            out,
            r#"<text x="10" y="22" font-size="15">{}</text>"#,
            escape("The camera's frames: the detector's fix boxed, the truth marked +")
        );
        for (i, (tick, path)) in self.frames.iter().enumerate() {
            let image = crate::kept_frames::read_kept(path)?;
            let (x0, y0) = (
                10.0 + (i % ACROSS) as f64 * (w + 10.0),
                40.0 + (i / ACROSS) as f64 * (h + caption + 10.0),
            );
            let _ = writeln!(
                out,
                r#"<g class="frame" data-tick="{tick}"><image x="{x0:.1}" y="{y0:.1}" width="{w:.0}" height="{h:.0}" href="data:image/jpeg;base64,{}"/>"#,
                base64::engine::general_purpose::STANDARD.encode(&image)
            );
            let t = self.ticks.get(tick).copied().unwrap_or_default();
            let text = self.mark(&mut out, &t, (k, length_m), (x0, y0));
            let _ = writeln!(
                out,
                r#"<text x="{x0:.1}" y="{:.1}">{}</text></g>"#,
                y0 + h + 15.0,
                escape(&format!("t = {:.1} s: {text}", *tick as f64 * dt_s))
            );
        }
        out.push_str("</svg>\n");
        Ok(out)
    }

    /// Draws the fix's box and the truth's mark on a frame at (`x0`, `y0`); the caption.
    fn mark(
        &self,
        out: &mut String,
        t: &Shown,
        (k, length_m): (Intrinsics, f64),
        (x0, y0): (f64, f64),
    ) -> String {
        let Some(camera) = t.camera else {
            return "no vehicle state in the log".to_string();
        };
        let cam = Pinhole::nadir(k, camera, 0.0);
        let roof = oats_tracker::camera::CAR_TOP_M;
        let at = |x: f64, y: f64| {
            cam.project(&Point3::new(x, y, roof))
                .map(|p| (x0 + p.x * SCALE, y0 + p.y * SCALE))
        };
        if let Some((px, py)) = t.truth.and_then(|[x, y]| at(x, y)) {
            let _ = writeln!(
                out,
                r#"<path class="truth" d="M {:.1} {py:.1} H {:.1} M {px:.1} {:.1} V {:.1}" stroke="white" stroke-width="1.5"/>"#,
                px - 6.0,
                px + 6.0,
                py - 6.0,
                py + 6.0
            );
        }
        match t.observation {
            Some(o) if o.is_visible() => {
                let (x, y) = (o.position.x, o.position.y);
                let half = length_m / 2.0;
                let corners = [at(x - half, y - half), at(x + half, y + half)];
                if let [Some((ax, ay)), Some((bx, by))] = corners {
                    let _ = writeln!(
                        out,
                        r#"<rect class="detection" x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="none" stroke="lime" stroke-width="2"/>"#,
                        ax.min(bx),
                        ay.min(by),
                        (bx - ax).abs(),
                        (by - ay).abs()
                    );
                }
                match t.truth {
                    Some([tx, ty]) => {
                        format!("found, {:.3} m from the truth", (x - tx).hypot(y - ty))
                    }
                    None => "found".to_string(),
                }
            }
            Some(_) => "not found".to_string(),
            None => "no observation in the log".to_string(),
        }
    }
}
