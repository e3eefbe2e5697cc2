//! The charts of the tools that draw one (`oats plan --svg`, `oats predict --svg`, the flight
//! report), on the drawing kit `oats-draw`. The algorithm crates return data; drawing it is
//! here.

pub mod flight;
pub mod plan;
pub mod prediction;

use oats_draw::Frame;
use oats_shared::world::World;
use std::fmt::Write as _;

/// Every box's footprint as a polygon, shaded by height (darker is taller), with its index and
/// height as data: the obstacles of the plan's chart and of the report's map.
pub fn obstacles(s: &mut String, f: &Frame, world: &World) {
    let hmax = world
        .obstacles
        .iter()
        .map(|o| o.height)
        .fold(1e-9, f64::max);
    for (i, o) in world.obstacles.iter().enumerate() {
        let shade = (200.0 - 150.0 * o.height / hmax) as u8;
        let pts: Vec<String> = o
            .footprint_corners()
            .iter()
            .map(|c| format!("{:.1},{:.1}", f.px(c.x), f.py(c.y)))
            .collect();
        let _ = writeln!(
            s,
            r##"<polygon class="obstacle" data-index="{i}" data-height="{}" points="{}" fill="rgb({shade},{shade},{shade})" stroke="#333"/>"##,
            o.height,
            pts.join(" ")
        );
    }
}
