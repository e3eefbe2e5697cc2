//! Flights flown once for the whole suite and read by every test that only reads them. Under
//! nextest each test is a process of its own, so a `OnceLock` would fly them once per test:
//! the default mission was flown nine times a run. The first test that asks flies it (the
//! others wait on a lock), under `target/tmp/flights/<name>/`, with the `oats` binary it was
//! flown by and what it was flown from as its key: a new build, or another mission, flies it
//! again in place (one folder per name, so nothing piles up). A flight that failed leaves no
//! key, and the next test flies it again.

use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};

/// The `oats` binary this suite runs, as it is now: a rebuild changes it.
fn binary_identity() -> String {
    use std::os::unix::fs::MetadataExt;
    let exe = env!("CARGO_BIN_EXE_oats");
    let m = std::fs::metadata(exe).unwrap_or_else(|e| panic!("{exe}: {e}"));
    format!(
        "{exe} {} bytes, inode {}, modified {}.{:09}",
        m.len(),
        m.ino(),
        m.mtime(),
        m.mtime_nsec()
    )
}

/// The folder the flight `name` is flown in (what it is flown from may name files there).
pub fn folder(name: &str) -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("flights")
        .join(name)
}

/// The run folder of the flight `name`: flown by `fly` into the folder it is given (it writes
/// what the flight needs there and returns the run folder), unless a flight of this binary
/// from the same `source` is there already. Tests must not change what they read there
/// (`copy_run` first).
pub fn flown_once(name: &str, source: &str, fly: impl FnOnce(&Path) -> PathBuf) -> PathBuf {
    let dir = folder(name);
    let flights = dir.parent().unwrap();
    std::fs::create_dir_all(flights).unwrap();
    let lock = std::fs::File::create(flights.join(format!("{name}.lock"))).unwrap();
    // SAFETY: flock on a descriptor this function owns; released when `lock` is dropped (or
    // the process ends, a failed flight's too).
    assert_eq!(unsafe { libc::flock(lock.as_raw_fd(), libc::LOCK_EX) }, 0);
    let (key_file, run_file) = (dir.join("key.txt"), dir.join("run-folder.txt"));
    let key = format!("{}\n{source}", binary_identity());
    if std::fs::read_to_string(&key_file).is_ok_and(|k| k == key) {
        if let Ok(run) = std::fs::read_to_string(&run_file) {
            return PathBuf::from(run);
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let run = fly(&dir);
    std::fs::write(&run_file, run.to_string_lossy().as_bytes()).unwrap();
    // Last: only a flight flown to its end has a key.
    std::fs::write(&key_file, key).unwrap();
    run
}
