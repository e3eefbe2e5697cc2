//! A small state file of a fixed size, opened once and rewritten in place: one `pwrite` of
//! the whole record at its start. Its blocks are allocated when it is opened, so a save in a
//! service's loop makes no file, renames none and, on a file system that overwrites in place
//! (ext4, xfs without reflinks, tmpfs), needs no new block: a disk that fills up during the
//! flight cannot fail it. (A copy-on-write one, btrfs or ZFS, may still need blocks to
//! overwrite.) Only a regular file of one link is opened: neither a symbolic link, a hard
//! link nor a FIFO planted in its place is written through or waited on. A process killed
//! mid-save leaves the old record or the new one (a write of under a page to a regular file
//! is done whole or not begun); a power loss may tear it, and ends the flight anyway.

use std::fs::File;
use std::io::Read;
use std::os::fd::AsRawFd;
use std::os::unix::fs::{FileExt, MetadataExt, OpenOptionsExt};
use std::path::{Path, PathBuf};

/// The file, open for reading and writing.
#[derive(Debug)]
pub struct InPlaceFile {
    file: File,
    path: PathBuf,
    size: usize,
}

impl InPlaceFile {
    /// Opens (or makes, mode 0600) the file at `path`, never through a symbolic link, and
    /// allocates its `size` bytes. Returns it with what it held before (empty for a new
    /// file; any length for a file someone else wrote).
    pub fn open(path: &Path, size: usize) -> std::io::Result<(InPlaceFile, Vec<u8>)> {
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .mode(0o600)
            .custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK)
            .open(path)?;
        let meta = file.metadata()?;
        if !meta.file_type().is_file() || meta.nlink() != 1 {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                "not a regular file of one link: refused",
            ));
        }
        let mut before = Vec::new();
        // Bounded: a file grown by someone else is not read whole into memory.
        (&mut file).take(size as u64 + 1).read_to_end(&mut before)?;
        // SAFETY: a descriptor this File owns; offsets within i64.
        let r = unsafe { libc::posix_fallocate(file.as_raw_fd(), 0, size as libc::off_t) };
        if r != 0 {
            return Err(std::io::Error::from_raw_os_error(r));
        }
        Ok((
            InPlaceFile {
                file,
                path: path.to_path_buf(),
                size,
            },
            before,
        ))
    }

    /// The path it was opened by (for messages).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes `record` at the file's start, padded with `pad` to the file's size; a record
    /// longer than the file is refused.
    pub fn write(&self, record: &[u8], pad: u8) -> std::io::Result<()> {
        if record.len() > self.size {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!(
                    "a record of {} bytes in a file of {}",
                    record.len(),
                    self.size
                ),
            ));
        }
        let mut whole = Vec::with_capacity(self.size);
        whole.extend_from_slice(record);
        whole.resize(self.size, pad);
        self.file.write_all_at(&whole, 0)?;
        // A file someone made longer is cut back to the record, so a reader sees it alone.
        if self.file.metadata()?.len() > self.size as u64 {
            self.file.set_len(self.size as u64)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::MetadataExt;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("oats-in-place-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn saves_rewrite_the_one_file_in_place_and_make_no_other() {
        let dir = scratch("rewrite");
        let path = dir.join("state");
        let (f, before) = InPlaceFile::open(&path, 32).unwrap();
        assert!(before.is_empty());
        let inode = std::fs::metadata(&path).unwrap().ino();
        // Allocated at open, not sparse: saves need no new block.
        let m = std::fs::metadata(&path).unwrap();
        assert_eq!(m.len(), 32);
        assert!(m.blocks() * 512 >= 32, "{} blocks", m.blocks());
        for k in 0..100u32 {
            f.write(format!("save {k}").as_bytes(), b' ').unwrap();
        }
        assert_eq!(
            std::fs::read(&path).unwrap(),
            format!("{:<32}", "save 99").as_bytes()
        );
        assert_eq!(
            std::fs::metadata(&path).unwrap().ino(),
            inode,
            "replaced, not rewritten"
        );
        let names: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, ["state"], "a save made another file");
        // Opened again (a restarted service): what the last save left.
        let (_, before) = InPlaceFile::open(&path, 32).unwrap();
        assert_eq!(before, format!("{:<32}", "save 99").as_bytes());
        assert!(
            f.write(&[0u8; 33], 0).is_err(),
            "a record longer than the file"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_planted_link_is_refused_and_a_longer_file_is_read_bounded_and_cut_back() {
        let dir = scratch("planted");
        let target = dir.join("elsewhere");
        std::fs::write(&target, b"untouched").unwrap();
        let link = dir.join("state");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        assert!(InPlaceFile::open(&link, 16).is_err());
        assert_eq!(std::fs::read(&target).unwrap(), b"untouched");
        // A hard link to someone's file, and a FIFO (which would block a read): refused.
        std::fs::remove_file(&link).unwrap();
        std::fs::hard_link(&target, &link).unwrap();
        assert!(InPlaceFile::open(&link, 16).is_err());
        assert_eq!(std::fs::read(&target).unwrap(), b"untouched");
        let fifo = dir.join("fifo");
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: a NUL-terminated path.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        assert!(InPlaceFile::open(&fifo, 16).is_err());
        let long = dir.join("long");
        std::fs::write(&long, vec![b'x'; 1000]).unwrap();
        let (f, before) = InPlaceFile::open(&long, 16).unwrap();
        assert_eq!(before.len(), 17, "read one byte past the size, no more");
        f.write(b"ok", 0).unwrap();
        assert_eq!(
            std::fs::read(&long).unwrap(),
            [&b"ok"[..], &[0u8; 14]].concat()
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
