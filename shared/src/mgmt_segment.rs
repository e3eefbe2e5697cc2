//! A mesh's iceoryx2 management segment, made owner-only before iceoryx2 makes it.
//!
//! iceoryx2 0.10 creates its global management segment (`<prefix><type hash>_node.<ver>
//! .global_mgmt` in `/dev/shm`: the node counter that makes node ids unique) world-readable and
//! -writable, on purpose (it is meant to be shared between users). Tightening it to 0600
//! afterwards leaves a window: a local user polling `/dev/shm` got a read-write fd in 9 of 12
//! starts and, writing 0xff into it, stopped every later node of the mesh from joining. A
//! umask does not close the window (measured: 0666 with umask 077 too; iceoryx2 sets the
//! mode). Replacing the file after the fact (a 0600 copy renamed over it) leaves old fds
//! harmless but cannot undo a write made inside the window (measured: the poller wrote into 48
//! of 50 starts, each of which then had to be refused).
//!
//! So the mesh's creator makes the file first: created `O_CREAT | O_EXCL | O_NOFOLLOW`, 0600,
//! holding what iceoryx2 itself would initialise it to (its version, a zero counter); iceoryx2's
//! `open_or_create` then opens it. It was never open to anyone else. The name iceoryx2 will use
//! (its type hash, its version) is learnt once per process from a throw-away mesh of a random
//! name, never written into the code.

use std::io::Write;
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};

/// The segment's size in iceoryx2 0.10: an 8-byte version, then the 4-byte node counter and
/// its padding.
const SEGMENT_LEN: usize = 16;
const MGMT_SUFFIX: &str = ".global_mgmt";

/// Why a segment was not sealed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SegmentError {
    /// The segment file in `/dev/shm`.
    pub path: PathBuf,
    /// Why it was not sealed, in words.
    pub reason: String,
}

impl std::fmt::Display for SegmentError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.reason)
    }
}

/// The iceoryx2 version a segment's file name says (`…node.0_10_0.global_mgmt` → 0.10.0), as
/// iceoryx2 stores it (major << 32 | minor << 16 | patch).
fn version_of(name: &str) -> Option<u64> {
    let stem = name.strip_suffix(MGMT_SUFFIX)?;
    let version = stem.rsplit('.').next()?;
    let mut parts = version.split('_').map(|p| p.parse::<u16>().ok());
    let (major, minor, patch) = (parts.next()??, parts.next()??, parts.next()??);
    if parts.next().is_some() {
        return None;
    }
    Some(((major as u64) << 32) | ((minor as u64) << 16) | patch as u64)
}

/// The bytes iceoryx2 initialises the segment named `name` to: its version, a zero counter.
pub fn initial_bytes(name: &str) -> Option<[u8; SEGMENT_LEN]> {
    let mut b = [0u8; SEGMENT_LEN];
    b[..8].copy_from_slice(&version_of(name)?.to_le_bytes());
    Some(b)
}

/// The part of a management segment's file name after its mesh's prefix (the type hash, the
/// node name, the version, the suffix), from the segment of `prefix` in `shm_dir`.
pub fn name_after_prefix(shm_dir: &Path, prefix: &str) -> Option<String> {
    std::fs::read_dir(shm_dir).ok()?.flatten().find_map(|e| {
        let name = e.file_name().to_string_lossy().into_owned();
        (name.ends_with(MGMT_SUFFIX))
            .then(|| name.strip_prefix(prefix).map(str::to_string))
            .flatten()
    })
}

/// Creates the segment `shm_dir/<prefix><rest>` owner-only and exclusive, initialised as
/// iceoryx2 would: before any node of the mesh exists, so it never had a window.
pub fn precreate(shm_dir: &Path, prefix: &str, rest: &str) -> Result<PathBuf, SegmentError> {
    let name = format!("{prefix}{rest}");
    let path = shm_dir.join(&name);
    let fail = |reason: String| SegmentError {
        path: path.clone(),
        reason,
    };
    let bytes = initial_bytes(&name).ok_or_else(|| fail("not a management segment name".into()))?;
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .custom_flags(libc::O_NOFOLLOW)
        .open(&path)
        .map_err(|e| {
            fail(format!(
                "cannot create it owner-only: {e} (planted by someone?)"
            ))
        })?;
    f.write_all(&bytes)
        .map_err(|e| fail(format!("cannot write it: {e}")))?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    const NAME: &str = "oats_m-1-2_9204dd_node.0_10_0.global_mgmt";

    #[test]
    fn the_version_comes_from_the_name() {
        assert_eq!(version_of(NAME), Some(10 << 16));
        assert_eq!(version_of("x.global_mgmt"), None);
        assert_eq!(
            version_of("a_node.1_2_3.global_mgmt"),
            Some((1 << 32) | (2 << 16) | 3)
        );
    }

    #[test]
    fn a_precreated_segment_is_owner_only_initialised_and_never_replaces_one() {
        use std::os::unix::fs::PermissionsExt;
        let dir = std::env::temp_dir().join(format!("oats-precreate-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let rest = "9204dd_node.0_10_0.global_mgmt";
        let path = precreate(&dir, "oats_m-1-2_", rest).unwrap();
        let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o600);
        assert_eq!(std::fs::read(&path).unwrap(), pristine(0));
        assert_eq!(
            name_after_prefix(&dir, "oats_m-1-2_").as_deref(),
            Some(rest)
        );
        // One that exists (planted) is an error, not overwritten.
        std::fs::write(&path, [0xff; 16]).unwrap();
        assert!(precreate(&dir, "oats_m-1-2_", rest).is_err());
        assert_eq!(std::fs::read(&path).unwrap(), [0xff; 16]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    fn pristine(nodes: u32) -> Vec<u8> {
        let mut b = (10u64 << 16).to_le_bytes().to_vec();
        b.extend(nodes.to_le_bytes());
        b.extend([0; 4]);
        b
    }
}
