//! The run folder's kept frames (`frames/`): how each is named by its tick and encoded, and how
//! they are listed and read. The flight recorder writes them (`mission/frames.rs`); `oats
//! export` and `oats report` read them, never through a symbolic link (a run folder may be
//! another's copy: a planted `frame-0000000.jpg -> ~/.ssh/id_ed25519` must not end up in an
//! export) and never more than [`MAX_FRAME_BYTES`].

use std::io::Read as _;
use std::os::unix::fs::OpenOptionsExt as _;
use std::path::{Path, PathBuf};

/// The run folder's folder of kept frames.
pub const FRAMES_DIR: &str = "frames";

/// The kept frames' encoding, as MCAP's `foxglove.CompressedImage` names it, and their files'
/// extension.
pub const FRAME_FORMAT: &str = "jpeg";
const FRAME_EXTENSION: &str = "jpg";
/// The kept frames' JPEG quality (a 640 x 480 frame of the town is about 31 KB).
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

/// The most a kept frame is read of: a JPEG of a 640 x 480 frame is far smaller than its raw
/// 921,600 bytes.
pub const MAX_FRAME_BYTES: u64 = 4 << 20;

/// The bytes of the kept frame at `path`: a regular file (not through a link), at most
/// [`MAX_FRAME_BYTES`].
pub fn read_kept(path: &Path) -> Result<Vec<u8>, String> {
    let fail = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK)
        .open(path)
        .map_err(|e| fail(&e))?;
    let meta = file.metadata().map_err(|e| fail(&e))?;
    if !meta.is_file() {
        return Err(fail(&"not a regular file"));
    }
    if meta.len() > MAX_FRAME_BYTES {
        return Err(fail(&format!(
            "{} bytes: more than a kept frame's {MAX_FRAME_BYTES}",
            meta.len()
        )));
    }
    let mut bytes = Vec::new();
    file.take(MAX_FRAME_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| fail(&e))?;
    Ok(bytes)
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
    fn a_kept_frame_is_read_only_as_a_regular_file_of_its_size() {
        let dir = std::env::temp_dir().join(format!("oats-kept-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let real = dir.join(frame_name(0));
        std::fs::write(&real, b"\xFF\xD8jpeg\xFF\xD9").unwrap();
        assert_eq!(read_kept(&real).unwrap(), b"\xFF\xD8jpeg\xFF\xD9");
        let secret = dir.join("secret");
        std::fs::write(&secret, b"key").unwrap();
        let planted = dir.join(frame_name(20));
        std::os::unix::fs::symlink(&secret, &planted).unwrap();
        let e = read_kept(&planted).unwrap_err();
        assert!(e.contains("frame-0000020.jpg"), "{e}");
        let folder = dir.join(frame_name(40));
        std::fs::create_dir(&folder).unwrap();
        assert!(read_kept(&folder)
            .unwrap_err()
            .contains("not a regular file"));
        let big = dir.join(frame_name(60));
        std::fs::File::create(&big)
            .unwrap()
            .set_len(MAX_FRAME_BYTES + 1)
            .unwrap();
        assert!(read_kept(&big).unwrap_err().contains("more than"));
        std::fs::remove_dir_all(&dir).unwrap();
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
