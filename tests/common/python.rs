//! The Python peers of the tests (the reference readers and implementations no one here
//! wrote), in one virtual environment under `target/`, made on first use from the pinned
//! `tests/peers/requirements.txt`. A missing `python3` fails the test with what to install;
//! it is never a silent skip.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The virtual environment's interpreter, with the pinned peers installed.
pub fn python() -> PathBuf {
    let peers = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/peers");
    let requirements = peers.join("requirements.txt");
    let wanted = std::fs::read_to_string(&requirements).expect("tests/peers/requirements.txt");
    let venv = Path::new(env!("CARGO_TARGET_TMPDIR")).join("py-peers");
    let python = venv.join("bin/python");
    let done = venv.join("installed.txt");
    std::fs::create_dir_all(venv.parent().unwrap()).unwrap();
    // One test binary at a time makes the environment; the others wait, then use it.
    let lock = std::fs::File::create(venv.with_extension("lock")).unwrap();
    // SAFETY: flock on a descriptor this function owns; released when `lock` is dropped.
    assert_eq!(
        unsafe { libc::flock(std::os::fd::AsRawFd::as_raw_fd(&lock), libc::LOCK_EX) },
        0
    );
    if std::fs::read_to_string(&done).is_ok_and(|d| d == wanted) && python.exists() {
        return python;
    }
    let made = Command::new("python3")
        .args(["-m", "venv", "--clear"])
        .arg(&venv)
        .status()
        .unwrap_or_else(|e| {
            panic!("these tests need python3 with its venv module (e.g. apt install python3 python3-venv): {e}")
        });
    assert!(made.success(), "python3 -m venv {} failed", venv.display());
    let pip = Command::new(&python)
        .args([
            "-m",
            "pip",
            "install",
            "--quiet",
            "--disable-pip-version-check",
            "-r",
        ])
        .arg(&requirements)
        .output()
        .unwrap();
    assert!(
        pip.status.success(),
        "pip install -r {} failed (the test peers come from PyPI): {}",
        requirements.display(),
        String::from_utf8_lossy(&pip.stderr)
    );
    std::fs::write(&done, wanted).unwrap();
    python
}

/// Runs the peer script `tests/peers/<script>` with `args`; its stdout parsed as JSON.
pub fn run_peer(script: &str, args: &[&std::ffi::OsStr]) -> serde_json::Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/peers")
        .join(script);
    let out = Command::new(python())
        .arg(&path)
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{script}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(stdout.trim()).unwrap_or_else(|e| panic!("{script}: {e}: {stdout}"))
}
