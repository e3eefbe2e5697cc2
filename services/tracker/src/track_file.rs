//! Reading a track file (CSV `t,x,y`), the crate's one reader of files: what the tracker
//! service replays, and what `oats predict`, `oats train` and `oats bench accuracy` read.

use crate::track::Track;
use std::path::Path;

/// Largest track file read, bytes (a day of 20 Hz samples is ~60 MB).
pub const MAX_TRACK_BYTES: u64 = 256 << 20;

/// Reads the track file `path`. The error names the file and, for a bad line, its line and
/// field (`tracks/a.csv:12: field `x`: …`), as a usage error would print it.
pub fn load(path: &Path) -> Result<Track, String> {
    let text = oats_mission::config::read_limited(path, MAX_TRACK_BYTES)
        .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    Track::from_csv(&text).map_err(|e| {
        format!(
            "{}:{}: field `{}`: {}",
            path.display(),
            e.line,
            e.field,
            e.message
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bad_line_is_named_with_its_file_line_and_field() {
        let dir = std::env::temp_dir().join(format!("oats-track-file-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("bad.csv");
        std::fs::write(&path, "t,x,y\n0.0,1.0,2.0\n0.05,one,2.0\n").unwrap();
        let e = load(&path).unwrap_err();
        assert!(e.contains("bad.csv:3: field `x`"), "{e}");
        std::fs::write(&path, "t,x,y\n0.0,1.0,2.0\n0.05,1.5,2.0\n").unwrap();
        assert_eq!(load(&path).unwrap().len(), 2);
        let missing = load(&dir.join("none.csv")).unwrap_err();
        assert!(missing.contains("none.csv: cannot read"), "{missing}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
