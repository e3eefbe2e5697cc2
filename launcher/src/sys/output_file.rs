//! Files the tools write (the report's plots, an MCAP export): never through a symbolic link,
//! and an export appears whole or not at all.

use std::fs::File;
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};

/// Opens `path` for writing from its start, made if need be (mode 0600); a symbolic link
/// there is refused, not followed.
pub fn replace(path: &Path) -> std::io::Result<File> {
    std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(0o600)
        .custom_flags(libc::O_NOFOLLOW)
        .open(path)
}

/// A file written under a temporary name beside `path` and renamed onto it when done: a
/// reader never sees half of it, and a failure leaves what was there.
pub struct Whole {
    path: PathBuf,
    partial: PathBuf,
    done: bool,
}

impl Whole {
    /// The file and its temporary twin, new (`O_EXCL`, never through a link).
    pub fn create(path: &Path) -> std::io::Result<(Whole, File)> {
        let name = path
            .file_name()
            .map_or_else(|| "out".into(), |n| n.to_string_lossy().into_owned());
        let partial = path.with_file_name(format!(".{name}.{}.partial", std::process::id()));
        let file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .mode(0o600)
            .custom_flags(libc::O_NOFOLLOW)
            .open(&partial)?;
        Ok((
            Whole {
                path: path.to_path_buf(),
                partial,
                done: false,
            },
            file,
        ))
    }

    /// Renames the finished file onto its path.
    pub fn commit(mut self) -> std::io::Result<()> {
        std::fs::rename(&self.partial, &self.path)?;
        self.done = true;
        Ok(())
    }
}

impl Drop for Whole {
    fn drop(&mut self) {
        if !self.done {
            let _ = std::fs::remove_file(&self.partial);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    #[test]
    fn a_link_is_not_written_through_and_a_failed_export_leaves_nothing() {
        let d = std::env::temp_dir().join(format!("oats-output-file-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir(&d).unwrap();
        let target = d.join("target");
        std::fs::write(&target, "keep").unwrap();
        std::os::unix::fs::symlink(&target, d.join("map.svg")).unwrap();
        assert!(replace(&d.join("map.svg")).is_err());
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "keep");
        // Dropped before its commit: no file, no twin.
        {
            let (_w, mut f) = Whole::create(&d.join("flight.mcap")).unwrap();
            f.write_all(b"half").unwrap();
        }
        let names: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), 2, "{names:?}");
        let (w, mut f) = Whole::create(&d.join("flight.mcap")).unwrap();
        f.write_all(b"whole").unwrap();
        w.commit().unwrap();
        assert_eq!(
            std::fs::read_to_string(d.join("flight.mcap")).unwrap(),
            "whole"
        );
        std::fs::remove_dir_all(&d).unwrap();
    }
}
