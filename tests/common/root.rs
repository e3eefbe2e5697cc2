//! What the root-only tests (`#[ignore = "needs root"]`, which `.ci/run` runs: CI runs as
//! root) stand on: the check that they are root, and a small disk that fills.

use std::path::PathBuf;

/// Fails the test, saying why, unless it runs as root.
pub fn needs_root(why: &str) {
    // SAFETY: getuid has no preconditions.
    let uid = unsafe { libc::getuid() };
    assert_eq!(
        uid, 0,
        "this test needs root to {why}: run it as root (`.ci/run` does)"
    );
}

/// A tmpfs of `size` mounted at `dir` for a test, unmounted when dropped.
pub struct SmallDisk(pub PathBuf);

impl SmallDisk {
    pub fn mount(dir: PathBuf, size: &str) -> Self {
        std::fs::create_dir_all(&dir).unwrap();
        let ok = std::process::Command::new("mount")
            .args([
                "-t",
                "tmpfs",
                "-o",
                &format!("size={size},mode=0700"),
                "tmpfs",
            ])
            .arg(&dir)
            .status()
            .expect("mount runs");
        assert!(ok.success(), "mount a {size} tmpfs at {}", dir.display());
        SmallDisk(dir)
    }
}

impl Drop for SmallDisk {
    fn drop(&mut self) {
        let _ = std::process::Command::new("umount").arg(&self.0).status();
        let _ = std::fs::remove_dir(&self.0);
    }
}
