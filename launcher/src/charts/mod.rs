//! The charts of the tools that draw one (`oats plan --svg`, `oats predict --svg`, the flight
//! report), on the drawing kit `oats-draw`. The algorithm crates return data; drawing it is
//! here.

pub mod flight;
pub mod plan;
pub mod prediction;
