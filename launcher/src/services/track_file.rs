//! Reading a track file (CSV `t,x,y`): what the tracker service replays, and what `oats
//! predict`, `oats train` and `oats bench accuracy` read.

use crate::sys::exit::Failure;
use oats_tracker::Track;
use std::path::Path;

/// Largest track file read, bytes (a day of 20 Hz samples is ~60 MB).
const MAX_TRACK_BYTES: u64 = 256 << 20;

/// Reads a track file; a bad line is a usage error naming file, line and field.
pub fn load(path: &Path) -> Result<Track, Failure> {
    let text = oats_shared::config::read_limited(path, MAX_TRACK_BYTES)
        .map_err(|e| Failure::usage(format!("{}: cannot read: {e}", path.display())))?;
    Track::from_csv(&text).map_err(|e| {
        Failure::usage(format!(
            "{}:{}: field `{}`: {}",
            path.display(),
            e.line,
            e.field,
            e.message
        ))
    })
}
