//! `oats-camera`: the rendered camera (`[camera] model = "rendered"`, flown by the launcher's
//! `camera` and `detector` services), as pure functions (no IPC, no files, no clock): where the
//! camera is and what a pixel looks along ([`pinhole`]), the frame it sees of the town
//! ([`render`]), and the target found in a frame and put back on the ground ([`detect`]).
//!
//! Rendering is a ray caster over nalgebra: one ray a pixel, against the ground plane, the
//! boxes (a slab test in each box's own frame), the power line's cable and the target. No 3-D
//! crate is both maintained and free of native libraries (a GPU, a windowing system), and the
//! scene is a few dozen boxes: a ray caster is short, exact (a box's corner lands on the pixel
//! the pinhole model puts it on, which the tests check), and fast enough on one core.
//!
//! - [`pinhole`]: intrinsics, a pose, projection and a pixel's ray;
//! - [`scene`]: what is drawn (the town's boxes, the cable of a power line, the target);
//! - [`render`]: a frame of `rgb8` pixels, written into a buffer the caller owns (a loaned
//!   sample);
//! - [`noise`]: the sensor's noise, deterministic per frame and pixel;
//! - [`detect`]: colour segmentation, connected components, and the blob's pixels on the
//!   plane of the target's roof.

pub mod detect;
pub mod noise;
pub mod pinhole;
pub mod render;
pub mod scene;

pub use detect::{detect, Detection, Gate};
pub use pinhole::{Intrinsics, Pinhole};
pub use render::render;
pub use scene::{Scene, TargetBox};
