//! The run folder: made by this launcher, the user's alone, never one someone else prepared.
//!
//! In a shared working directory another user could pre-create `runs/<mission>-<now…>` (mode
//! 0777) with `flight.log` and `summary.json` as symbolic links to the user's own files: the
//! launcher then wrote the flight through the links and overwrote them, and kept the flight
//! data in a folder anyone could read. So:
//! - a new folder is made with `mkdir` (never reused when it exists: the next free name is
//!   taken), mode 0700 from birth, in a parent that is this user's (or root's and sticky, as
//!   `/tmp`): nobody else can plant anything in it, or swap it, once it is made;
//! - an `--out` that exists is used only if it is a real folder of this user's and empty;
//!   one that holds files (a previous flight) only with `--overwrite`, which empties it first;
//!   a symbolic link, a folder of another user's, or one in which anything is a link or
//!   another user's is always refused: `--overwrite` never follows a link.

use crate::sys::exit::Failure;
use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};

/// Names tried after `runs/<mission>-<time>` when that exists already.
const OTHER_NAMES: u32 = 100;

/// The run folder for this start: `out` if given (checked as above), else a new folder under
/// `runs/`. Exists, empty and 0700 when this returns.
pub fn prepare(out: Option<&Path>, overwrite: bool, stem: &str) -> Result<PathBuf, Failure> {
    match out {
        Some(dir) => prepare_out(dir, overwrite),
        None => new_under_runs(stem),
    }
}

fn euid() -> u32 {
    // SAFETY: geteuid has no preconditions.
    unsafe { libc::geteuid() }
}

fn usage(path: &Path, why: impl std::fmt::Display) -> Failure {
    Failure::usage(format!("run folder {}: {why}", path.display()))
}

/// A parent in which nobody else can remove, rename or plant entries: this user's, or
/// root's and sticky (or closed to others).
fn check_parent(dir: &Path) -> Result<(), Failure> {
    let parent = match dir.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let meta = std::fs::metadata(&parent).map_err(|e| usage(&parent, e))?;
    let mode = meta.mode();
    let writable_by_others = mode & 0o022 != 0;
    let sticky = mode & 0o1000 != 0;
    let owner_ok = meta.uid() == euid() || meta.uid() == 0;
    if !owner_ok || (writable_by_others && !sticky) {
        return Err(usage(
            dir,
            format!(
                "its parent {} is {} (mode {:o}): another user could swap the run folder there; \
                 choose --out in a folder of yours",
                parent.display(),
                if owner_ok {
                    "writable by others and not sticky".to_string()
                } else {
                    format!("owned by uid {}", meta.uid())
                },
                mode & 0o7777
            ),
        ));
    }
    Ok(())
}

/// `mkdir dir` with mode 0700 (exactly: the umask cannot widen it, and a chmod follows for a
/// umask that narrowed it).
fn make(dir: &Path) -> std::io::Result<()> {
    std::fs::DirBuilder::new().mode(0o700).create(dir)?;
    std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o700))
}

fn new_under_runs(stem: &str) -> Result<PathBuf, Failure> {
    let runs = PathBuf::from("runs");
    match std::fs::symlink_metadata(&runs) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            make(&runs).map_err(|e| usage(&runs, e))?;
        }
        Err(e) => return Err(usage(&runs, e)),
        Ok(m) if m.file_type().is_symlink() || !m.is_dir() => {
            return Err(usage(&runs, "is not a folder (a symbolic link?): refused"));
        }
        Ok(m) if m.uid() != euid() => {
            return Err(usage(
                &runs,
                format!("belongs to uid {}, not to you: choose --out", m.uid()),
            ));
        }
        Ok(_) => {}
    }
    check_parent(&runs)?;
    check_parent(&runs.join("x"))?;
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    for k in 0..OTHER_NAMES {
        let name = if k == 0 {
            format!("{stem}-{secs}")
        } else {
            format!("{stem}-{secs}-{k}")
        };
        let dir = runs.join(name);
        match make(&dir) {
            Ok(()) => return Ok(dir),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(usage(&dir, e)),
        }
    }
    Err(usage(
        &runs,
        format!("{OTHER_NAMES} run folders named {stem}-{secs}… exist already: choose --out"),
    ))
}

fn prepare_out(dir: &Path, overwrite: bool) -> Result<PathBuf, Failure> {
    let meta = match std::fs::symlink_metadata(dir) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            if let Some(parent) = dir.parent().filter(|p| !p.as_os_str().is_empty()) {
                std::fs::create_dir_all(parent).map_err(|e| usage(parent, e))?;
            }
            check_parent(dir)?;
            make(dir).map_err(|e| usage(dir, e))?;
            return Ok(dir.to_path_buf());
        }
        Err(e) => return Err(usage(dir, e)),
        Ok(m) => m,
    };
    if meta.file_type().is_symlink() {
        return Err(usage(
            dir,
            "is a symbolic link: refused (--overwrite never follows one)",
        ));
    }
    if !meta.is_dir() {
        return Err(usage(dir, "exists and is not a folder"));
    }
    if meta.uid() != euid() {
        return Err(usage(
            dir,
            format!("belongs to uid {}, not to you: refused", meta.uid()),
        ));
    }
    check_parent(dir)?;
    let entries: Vec<std::fs::DirEntry> = std::fs::read_dir(dir)
        .map_err(|e| usage(dir, e))?
        .collect::<Result<_, _>>()
        .map_err(|e| usage(dir, e))?;
    if let Some(pid) = super::run_lock::live_holder(dir) {
        return Err(Failure::usage(format!(
            "run folder {} is in use by the launcher with pid {pid} (give another --out)",
            dir.display()
        )));
    }
    if !entries.is_empty() {
        if !overwrite {
            return Err(usage(
                dir,
                "holds files (a previous flight?): refused, so that no flight log is overwritten; \
                 pass --overwrite to empty it, or choose another --out",
            ));
        }
        if let Some(bad) = foreign_or_linked(dir) {
            return Err(usage(
                dir,
                format!(
                    "{} is a symbolic link or another user's: --overwrite refused",
                    bad.display()
                ),
            ));
        }
        for e in &entries {
            let p = e.path();
            let gone = if e.file_type().is_ok_and(|t| t.is_dir()) {
                std::fs::remove_dir_all(&p)
            } else {
                std::fs::remove_file(&p)
            };
            gone.map_err(|e| usage(&p, e))?;
        }
    }
    std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o700))
        .map_err(|e| usage(dir, e))?;
    Ok(dir.to_path_buf())
}

/// The first entry under `dir` (any depth) that is a symbolic link or not this user's.
fn foreign_or_linked(dir: &Path) -> Option<PathBuf> {
    let me = euid();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            return Some(d);
        };
        for e in entries.flatten() {
            let p = e.path();
            let Ok(m) = std::fs::symlink_metadata(&p) else {
                return Some(p);
            };
            if m.file_type().is_symlink() || m.uid() != me {
                return Some(p);
            }
            if m.is_dir() {
                stack.push(p);
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("oats-run-dir-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn a_new_out_is_made_owner_only_and_a_used_one_needs_overwrite() {
        let d = scratch("used");
        let made = prepare(Some(&d), false, "m").unwrap();
        assert_eq!(
            std::fs::metadata(&made).unwrap().permissions().mode() & 0o777,
            0o700
        );
        // Empty: used again.
        prepare(Some(&d), false, "m").unwrap();
        std::fs::write(d.join("flight.log"), "an earlier flight").unwrap();
        let e = prepare(Some(&d), false, "m").unwrap_err();
        assert_eq!(e.code, 2);
        assert!(e.message.contains("--overwrite"), "{}", e.message);
        assert!(d.join("flight.log").exists(), "refused, untouched");
        prepare(Some(&d), true, "m").unwrap();
        assert!(!d.join("flight.log").exists(), "emptied");
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_symbolic_link_is_never_followed_even_with_overwrite() {
        let d = scratch("link");
        let target = scratch("link-target");
        std::fs::create_dir_all(&target).unwrap();
        std::fs::write(target.join("notes.txt"), "keep").unwrap();
        std::os::unix::fs::symlink(&target, &d).unwrap();
        for overwrite in [false, true] {
            let e = prepare(Some(&d), overwrite, "m").unwrap_err();
            assert!(e.message.contains("symbolic link"), "{}", e.message);
        }
        assert_eq!(
            std::fs::read_to_string(target.join("notes.txt")).unwrap(),
            "keep"
        );
        // A link inside the folder: --overwrite refuses to empty it.
        std::fs::remove_file(&d).unwrap();
        std::fs::create_dir_all(&d).unwrap();
        std::os::unix::fs::symlink(target.join("notes.txt"), d.join("flight.log")).unwrap();
        let e = prepare(Some(&d), true, "m").unwrap_err();
        assert!(e.message.contains("flight.log"), "{}", e.message);
        assert_eq!(
            std::fs::read_to_string(target.join("notes.txt")).unwrap(),
            "keep"
        );
        std::fs::remove_dir_all(&d).unwrap();
        std::fs::remove_dir_all(&target).unwrap();
    }
}
