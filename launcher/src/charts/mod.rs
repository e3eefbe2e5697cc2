//! The charts of the tools that draw one (`oats plan --svg`, `oats predict --svg`), on the
//! drawing kit `oats-draw` (the report's charts are `command/report.rs`'s). The algorithm
//! crates return data; drawing it is here.

pub mod plan;
pub mod prediction;
