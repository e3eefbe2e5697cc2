//! The run folder's kept frames (`frames/`): how each is named by its tick and encoded, and how
//! they are listed. The flight recorder writes them (`mission/frames.rs`); `oats export` and
//! `oats report` read them.

use std::path::{Path, PathBuf};

/// The run folder's folder of kept frames.
pub const FRAMES_DIR: &str = "frames";

/// The kept frames' encoding, as MCAP's `foxglove.CompressedImage` names it, and their files'
/// extension.
pub const FRAME_FORMAT: &str = "jpeg";
const FRAME_EXTENSION: &str = "jpg";
/// The kept frames' JPEG quality (a 640 x 480 frame of the town is about 50 KB).
const JPEG_QUALITY: u8 = 85;

/// The file name of the frame of `tick`.
pub fn frame_name(tick: u64) -> String {
    format!("frame-{tick:07}.{FRAME_EXTENSION}")
}

/// The tick of a kept frame's file name (`frame-0000120.jpg`); `None` for another file.
pub fn frame_tick(path: &Path) -> Option<u64> {
    let name = path.file_name()?.to_str()?;
    let stem = name.strip_suffix(FRAME_EXTENSION)?.strip_suffix('.')?;
    stem.strip_prefix("frame-")?.parse().ok()
}

/// The kept frames of a run folder, by tick.
pub fn kept_frames(run_dir: &Path) -> Vec<(u64, PathBuf)> {
    let Ok(entries) = std::fs::read_dir(run_dir.join(FRAMES_DIR)) else {
        return Vec::new();
    };
    let mut frames: Vec<(u64, PathBuf)> = entries
        .filter_map(|e| {
            let p = e.ok()?.path();
            Some((frame_tick(&p)?, p))
        })
        .collect();
    frames.sort();
    frames
}

/// Writes `pixels` (`rgb8`, `width` × `height`) as a JPEG into `out`.
pub fn encode_jpeg(
    out: impl std::io::Write,
    width: u32,
    height: u32,
    pixels: &[u8],
) -> Result<(), String> {
    let too_big = |v: u32| u16::try_from(v).map_err(|_| format!("{v} pixels: too large for JPEG"));
    jpeg_encoder::Encoder::new(out, JPEG_QUALITY)
        .encode(
            pixels,
            too_big(width)?,
            too_big(height)?,
            jpeg_encoder::ColorType::Rgb,
        )
        .map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_file_is_named_by_its_tick_and_read_back() {
        let p = Path::new("/run/frames").join(frame_name(120));
        assert_eq!(p, Path::new("/run/frames/frame-0000120.jpg"));
        assert_eq!(frame_tick(&p), Some(120));
        assert_eq!(frame_tick(Path::new(".frame-0000012.jpg.part")), None);
        assert_eq!(frame_tick(Path::new("report.md")), None);
    }

    /// The size a JPEG's start-of-frame segment declares, reading the markers.
    fn jpeg_size(b: &[u8]) -> Option<(u16, u16)> {
        let mut i = 2;
        while i + 9 < b.len() {
            let (marker, len) = (b[i + 1], u16::from_be_bytes([b[i + 2], b[i + 3]]) as usize);
            if b[i] == 0xFF && (0xC0..=0xC2).contains(&marker) {
                let h = u16::from_be_bytes([b[i + 5], b[i + 6]]);
                let w = u16::from_be_bytes([b[i + 7], b[i + 8]]);
                return Some((w, h));
            }
            i += 2 + len;
        }
        None
    }

    #[test]
    fn a_jpeg_says_its_size_and_ends_where_it_should() {
        let (w, h) = (64u32, 48u32);
        let pixels: Vec<u8> = (0..w * h * 3).map(|i| (i * 37 % 251) as u8).collect();
        let mut bytes = Vec::new();
        encode_jpeg(&mut bytes, w, h, &pixels).unwrap();
        assert_eq!(&bytes[..2], &[0xFF, 0xD8], "start of image");
        assert_eq!(&bytes[bytes.len() - 2..], &[0xFF, 0xD9], "end of image");
        assert_eq!(jpeg_size(&bytes), Some((64, 48)));
        assert!(encode_jpeg(&mut Vec::new(), 70_000, 1, &[0; 210_000]).is_err());
    }
}
