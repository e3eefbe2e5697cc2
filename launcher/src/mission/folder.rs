//! The run folder held open: every file the launcher makes in it is opened relative to the
//! folder's descriptor (`openat`), new (`O_EXCL`) and never through a symbolic link
//! (`O_NOFOLLOW`), mode 0600. Once the folder is open, renaming or swapping its path (or a
//! parent's) cannot send a write elsewhere, and nothing planted in it is written through.

use std::ffi::CString;
use std::fs::File;
use std::io::Write;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::os::unix::ffi::OsStrExt;
use std::path::{Path, PathBuf};

/// An open folder and the path it was opened by (for messages).
#[derive(Debug)]
pub struct Folder {
    fd: OwnedFd,
    path: PathBuf,
}

fn c_name(name: &str) -> std::io::Result<CString> {
    if name.is_empty() || name.contains('/') || name == "." || name == ".." {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("{name:?} is not a plain file name"),
        ));
    }
    CString::new(name).map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidInput, e))
}

fn last_error<T>(r: libc::c_int, ok: impl FnOnce(libc::c_int) -> T) -> std::io::Result<T> {
    if r < 0 {
        Err(std::io::Error::last_os_error())
    } else {
        Ok(ok(r))
    }
}

impl Folder {
    /// Opens the folder at `path`; a symbolic link is refused.
    pub fn open(path: &Path) -> std::io::Result<Folder> {
        let c = CString::new(path.as_os_str().as_bytes())
            .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidInput, e))?;
        let flags = libc::O_RDONLY | libc::O_DIRECTORY | libc::O_NOFOLLOW | libc::O_CLOEXEC;
        // SAFETY: a NUL-terminated path; the descriptor returned is owned here.
        let fd = last_error(unsafe { libc::open(c.as_ptr(), flags) }, |fd| unsafe {
            OwnedFd::from_raw_fd(fd)
        })?;
        Ok(Folder {
            fd,
            path: path.to_path_buf(),
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// A new file `name` in the folder, for writing: fails if anything of that name exists.
    pub fn create(&self, name: &str) -> std::io::Result<File> {
        let c = c_name(name)?;
        let flags =
            libc::O_WRONLY | libc::O_CREAT | libc::O_EXCL | libc::O_NOFOLLOW | libc::O_CLOEXEC;
        // SAFETY: a descriptor this folder owns, a NUL-terminated plain name; the descriptor
        // returned is owned by the File.
        last_error(
            unsafe {
                libc::openat(
                    self.fd.as_raw_fd(),
                    c.as_ptr(),
                    flags,
                    0o600 as libc::c_uint,
                )
            },
            |fd| unsafe { File::from_raw_fd(fd) },
        )
    }

    /// Writes a new file `name` whole.
    pub fn write_new(&self, name: &str, bytes: &[u8]) -> std::io::Result<()> {
        self.create(name)?.write_all(bytes)
    }

    /// Writes a new file `name` whole under a temporary name and renames it into place, so a
    /// process that waits for `name` (a node in another language) never reads half of it.
    pub fn publish_new(&self, name: &str, bytes: &[u8]) -> std::io::Result<()> {
        let partial = format!(".{name}.partial");
        self.write_new(&partial, bytes)?;
        let renamed = self.rename(&partial, name);
        if renamed.is_err() {
            let _ = self.remove(&partial);
        }
        renamed
    }

    /// Renames the file `from` of this folder to `to`, in this folder (replacing a file of
    /// that name).
    pub fn rename(&self, from: &str, to: &str) -> std::io::Result<()> {
        let (from, to) = (c_name(from)?, c_name(to)?);
        // SAFETY: as above, both names in this folder.
        last_error(
            unsafe {
                libc::renameat(
                    self.fd.as_raw_fd(),
                    from.as_ptr(),
                    self.fd.as_raw_fd(),
                    to.as_ptr(),
                )
            },
            |_| (),
        )
    }

    /// Removes the file `name` from this folder (not through a path that may have moved).
    pub fn remove(&self, name: &str) -> std::io::Result<()> {
        let c = c_name(name)?;
        // SAFETY: as above.
        last_error(
            unsafe { libc::unlinkat(self.fd.as_raw_fd(), c.as_ptr(), 0) },
            |_| (),
        )
    }

    /// A new subfolder `name` (mode 0700), opened.
    pub fn subfolder(&self, name: &str) -> std::io::Result<Folder> {
        let c = c_name(name)?;
        // SAFETY: as above.
        last_error(
            unsafe { libc::mkdirat(self.fd.as_raw_fd(), c.as_ptr(), 0o700) },
            |_| (),
        )?;
        let flags = libc::O_RDONLY | libc::O_DIRECTORY | libc::O_NOFOLLOW | libc::O_CLOEXEC;
        // SAFETY: as above.
        let fd = last_error(
            unsafe { libc::openat(self.fd.as_raw_fd(), c.as_ptr(), flags) },
            |fd| unsafe { OwnedFd::from_raw_fd(fd) },
        )?;
        Ok(Folder {
            fd,
            path: self.path.join(name),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("oats-folder-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir(&d).unwrap();
        d
    }

    #[test]
    fn files_are_new_private_and_never_written_through_a_link() {
        let d = scratch("links");
        let f = Folder::open(&d).unwrap();
        f.write_new("a", b"one").unwrap();
        let mode = std::fs::metadata(d.join("a")).unwrap().permissions().mode();
        assert_eq!(mode & 0o777, 0o600);
        // Exists: refused, untouched.
        assert!(f.write_new("a", b"two").is_err());
        assert_eq!(std::fs::read(d.join("a")).unwrap(), b"one");
        // A planted link: refused, its target untouched.
        let target = d.join("target");
        std::fs::write(&target, "keep").unwrap();
        std::os::unix::fs::symlink(&target, d.join("planted")).unwrap();
        assert!(f.write_new("planted", b"x").is_err());
        assert_eq!(std::fs::read(&target).unwrap(), b"keep");
        // Names that would leave the folder.
        for bad in ["", ".", "..", "../x", "a/b"] {
            assert!(f.create(bad).is_err(), "{bad:?}");
        }
        let sub = f.subfolder("config").unwrap();
        sub.write_new("x.toml", b"k = 1").unwrap();
        assert_eq!(std::fs::read(d.join("config/x.toml")).unwrap(), b"k = 1");
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_folder_swapped_after_it_was_opened_is_still_the_one_written() {
        let d = scratch("swap");
        let f = Folder::open(&d).unwrap();
        // The path now names another folder: the write goes to the folder opened.
        let moved = d.with_extension("moved");
        let _ = std::fs::remove_dir_all(&moved);
        std::fs::rename(&d, &moved).unwrap();
        std::fs::create_dir(&d).unwrap();
        f.write_new("flight.log", b"data").unwrap();
        assert!(moved.join("flight.log").exists());
        assert!(!d.join("flight.log").exists());
        std::fs::remove_dir_all(&d).unwrap();
        std::fs::remove_dir_all(&moved).unwrap();
        // A link is not opened as a folder.
        let real = scratch("real");
        let link = real.with_extension("link");
        let _ = std::fs::remove_file(&link);
        std::os::unix::fs::symlink(&real, &link).unwrap();
        assert!(Folder::open(&link).is_err());
        std::fs::remove_file(&link).unwrap();
        std::fs::remove_dir_all(&real).unwrap();
    }
}
