//! One launcher per run folder: `oats.lock` holds the pid of the launcher flying into it,
//! created exclusively (O_CREAT|O_EXCL, never through a planted link); a second launcher is
//! refused naming the first, and a lock left by a launcher that died is taken over.

use crate::sys::exit::Failure;
use std::io::Write;
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};

pub const LOCK_FILE: &str = "oats.lock";

/// The lock of a run folder, removed when dropped.
pub struct RunLock {
    path: PathBuf,
}

/// Whether `pid` is a live process (not a zombie).
fn alive(pid: i32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|s| !s.contains(") Z "))
}

/// The live launcher (not this one) flying into `run_dir`, if any.
pub fn live_holder(run_dir: &Path) -> Option<i32> {
    let text = std::fs::read_to_string(run_dir.join(LOCK_FILE)).ok()?;
    let pid = text.trim().parse::<i32>().ok()?;
    (alive(pid) && pid != std::process::id() as i32).then_some(pid)
}

impl RunLock {
    pub fn take(run_dir: &Path) -> Result<Self, Failure> {
        let path = run_dir.join(LOCK_FILE);
        for _ in 0..2 {
            match std::fs::File::options()
                .write(true)
                .create_new(true)
                .mode(0o600)
                .custom_flags(libc::O_NOFOLLOW)
                .open(&path)
            {
                Ok(mut f) => {
                    writeln!(f, "{}", std::process::id())
                        .map_err(|e| Failure::runtime(format!("{}: {e}", path.display())))?;
                    return Ok(RunLock { path });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let holder = std::fs::read_to_string(&path)
                        .ok()
                        .and_then(|t| t.trim().parse::<i32>().ok());
                    match holder {
                        Some(pid) if alive(pid) && pid != std::process::id() as i32 => {
                            return Err(Failure::usage(format!(
                                "run folder {} is in use by the launcher with pid {pid} \
                                 (give another --out)",
                                run_dir.display()
                            )))
                        }
                        // Left by a launcher that died: take it over.
                        _ => {
                            let _ = std::fs::remove_file(&path);
                        }
                    }
                }
                Err(e) => return Err(Failure::runtime(format!("{}: {e}", path.display()))),
            }
        }
        Err(Failure::runtime(format!(
            "{}: cannot take the run folder's lock",
            path.display()
        )))
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}
