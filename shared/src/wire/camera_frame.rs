//! The camera's frame: the one sample of the mesh too large to copy (921,600 bytes of pixels
//! at 640 × 480 `rgb8`). The camera writes it in place into a loaned sample and the detector
//! reads it in place (see [`crate::frame`]); it never passes through the stack, a `Record` or
//! the flight log by value.
//!
//! Its size is a compile-time constant: iceoryx2 samples are fixed-size, and a reader in
//! another language maps the same struct (`oats schema`).

use super::{Header, Vec3};
use crate::validate::{code, finite, Invalid, Validate};
use crate::wire_layout;
use iceoryx2::prelude::ZeroCopySend;
use schemars::JsonSchema;

/// Pixels across a frame.
pub const FRAME_WIDTH: u32 = 640;
/// Pixels down a frame.
pub const FRAME_HEIGHT: u32 = 480;
/// Bytes a pixel takes in the frame's encoding (`rgb8`).
pub const FRAME_CHANNELS: usize = 3;
/// Bytes of a frame's pixels.
pub const FRAME_BYTES: usize = FRAME_WIDTH as usize * FRAME_HEIGHT as usize * FRAME_CHANNELS;

wire_code!(
    /// How a frame's pixels are laid out.
    PixelEncoding {
        /// Rows top to bottom, pixels left to right, three bytes each: red, green, blue.
        Rgb8 = 0 => "rgb8",
    }
);

/// One exposure of the helicopter's camera.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, JsonSchema)]
#[type_name("oats::CameraFrame")]
pub struct CameraFrame {
    /// The common header; its tick is the tick of the vehicle state the frame was exposed at.
    pub header: Header,
    /// The camera's position in the world, m (x east, y north, z up).
    pub position: Vec3,
    /// The camera's attitude: the unit quaternion (w, x, y, z) that turns a vector of the
    /// camera's frame (x right in the image, y down the image, z along the optical axis) into
    /// the world's.
    pub attitude: [f64; 4],
    /// Focal length along the image's rows, pixels.
    pub fx: f64,
    /// Focal length down the image's columns, pixels.
    pub fy: f64,
    /// Principal point, pixels from the left edge.
    pub cx: f64,
    /// Principal point, pixels from the top edge.
    pub cy: f64,
    /// Monotonic time (ns) at which the frame was exposed (rendered).
    pub exposure_ns: u64,
    /// Pixels across.
    pub width: u32,
    /// Pixels down.
    pub height: u32,
    /// The pixels' layout (`PixelEncoding`).
    pub encoding: u32,
    /// Padding, always 0: keeps `pixels` 8-byte aligned.
    #[schemars(skip)]
    pub _reserved: u32,
    /// The pixels, `height` rows of `width` pixels in `encoding`.
    #[schemars(with = "Vec<u8>")]
    pub pixels: [u8; FRAME_BYTES],
}
wire_layout!(CameraFrame {
    header,
    position: "m",
    attitude,
    fx: "px",
    fy: "px",
    cx: "px",
    cy: "px",
    exposure_ns: "ns",
    width,
    height,
    encoding => PixelEncoding,
    _reserved,
    pixels,
});

impl CameraFrame {
    /// The pixels' encoding, when its code is known.
    pub fn pixel_encoding(&self) -> Option<PixelEncoding> {
        PixelEncoding::from_code(self.encoding)
    }
}

impl Validate for CameraFrame {
    fn validate(&self) -> Result<(), Invalid> {
        self.header.validate()?;
        finite(
            "position",
            &[self.position.x, self.position.y, self.position.z],
        )?;
        finite("attitude", &self.attitude)?;
        finite("intrinsics", &[self.fx, self.fy, self.cx, self.cy])?;
        code("encoding", self.encoding, PixelEncoding::COUNT)?;
        if (self.width, self.height) != (FRAME_WIDTH, FRAME_HEIGHT) {
            return Err(Invalid {
                field: "width",
                value: format!("{} x {}", self.width, self.height),
            });
        }
        Ok(())
    }
}

impl super::Stamped for CameraFrame {
    fn header(&self) -> &Header {
        &self.header
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
}

const _: () = {
    assert!(FRAME_BYTES.is_multiple_of(8));
    assert!(core::mem::size_of::<CameraFrame>() == 40 + 24 + 32 + 4 * 8 + 8 + 4 * 4 + FRAME_BYTES);
};
