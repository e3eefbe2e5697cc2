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

/// One exposure of the helicopter's camera. Neither `Copy` nor `Clone`: a frame is read where it
/// lies, never copied onto a stack.
#[repr(C)]
#[derive(ZeroCopySend, JsonSchema)]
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

/// Everything of a frame but its pixels (a derived `Debug` would print 921,600 numbers).
impl std::fmt::Debug for CameraFrame {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CameraFrame")
            .field("header", &self.header)
            .field("position", &self.position)
            .field("attitude", &self.attitude)
            .field("fx", &self.fx)
            .field("fy", &self.fy)
            .field("cx", &self.cx)
            .field("cy", &self.cy)
            .field("exposure_ns", &self.exposure_ns)
            .field("width", &self.width)
            .field("height", &self.height)
            .field("encoding", &self.encoding)
            .finish_non_exhaustive()
    }
}

/// `field`'s value refused, with why.
fn refused(field: &'static str, value: String) -> Invalid {
    Invalid { field, value }
}

impl Validate for CameraFrame {
    fn validate(&self) -> Result<(), Invalid> {
        self.header.validate()?;
        let p = &self.position;
        finite("position", &[p.x, p.y, p.z])?;
        finite("attitude", &self.attitude)?;
        finite("intrinsics", &[self.fx, self.fy, self.cx, self.cy])?;
        code("encoding", self.encoding, PixelEncoding::COUNT)?;
        if (self.width, self.height) != (FRAME_WIDTH, FRAME_HEIGHT) {
            let (w, h) = (self.width, self.height);
            return Err(refused(
                "width",
                format!("{w} x {h} (the frame is {FRAME_WIDTH} x {FRAME_HEIGHT})"),
            ));
        }
        let norm = self.attitude.iter().map(|q| q * q).sum::<f64>().sqrt();
        if (norm - 1.0).abs() > 1e-6 {
            return Err(refused("attitude", format!("of norm {norm}, not 1")));
        }
        if self.fx <= 0.0 || self.fy <= 0.0 {
            return Err(refused("fx", format!("{} and fy {}", self.fx, self.fy)));
        }
        let (w, h) = (f64::from(self.width), f64::from(self.height));
        if !(0.0..=w).contains(&self.cx) || !(0.0..=h).contains(&self.cy) {
            let (cx, cy) = (self.cx, self.cy);
            return Err(refused("cx", format!("{cx}, cy {cy}: outside the image")));
        }
        if self._reserved != 0 {
            return Err(refused("_reserved", self._reserved.to_string()));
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A frame of a nadir camera over the origin, on the heap (a frame on a test thread's
    /// stack would overflow it).
    fn frame() -> Box<CameraFrame> {
        // SAFETY: all-zero bytes are a valid CameraFrame (integers and floats only).
        let mut f: Box<CameraFrame> = unsafe { Box::new_zeroed().assume_init() };
        f.attitude = [0.0, 1.0, 0.0, 0.0];
        (f.fx, f.fy, f.cx, f.cy) = (224.0, 224.0, 320.0, 240.0);
        (f.width, f.height) = (FRAME_WIDTH, FRAME_HEIGHT);
        f
    }

    #[test]
    fn a_frame_with_a_pose_it_cannot_have_is_refused_with_its_field() {
        assert_eq!(frame().validate(), Ok(()));
        type Spoil = fn(&mut CameraFrame);
        let cases: [(&str, Spoil); 7] = [
            ("position", |f| f.position.z = f64::NAN),
            ("attitude", |f| f.attitude = [0.0; 4]),
            ("fx", |f| f.fx = 0.0),
            ("cx", |f| f.cx = -1.0),
            ("width", |f| f.width = 320),
            ("encoding", |f| f.encoding = 7),
            ("_reserved", |f| f._reserved = 1),
        ];
        for (field, spoil) in cases {
            let mut f = frame();
            spoil(&mut f);
            let e = f.validate().unwrap_err();
            assert_eq!(e.field, field, "{e}");
        }
    }
}
