//! The kit of the multi-process tests: start the real `oats` binary (and the Python peers),
//! read their output, and end what was started (its process group, by the guard [`Proc`]) even
//! when a test fails; missions edited by name ([`mission()`]); scratch folders kept when a
//! test failed.

pub mod flown_once;
pub mod mission;
pub mod nodes;
pub mod proc;
pub mod python;
pub mod root;
pub mod tracks;

pub use flown_once::flown_once;
pub use mission::{mission, shipped, Mission, Replay};
pub use proc::Proc;

use oats_shared::MeshId;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

/// This test process's scratch folders: removed when it exits if every test passed, kept (and
/// named on stderr) for a look if one failed. (A suite that left its run folders filled CI's
/// disk, 1.5 GB a run.) `OATS_KEEP_TEST_DIRS=1` keeps them always.
static SCRATCH: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// Set by the first panic of any test of this binary.
static FAILED: AtomicBool = AtomicBool::new(false);

extern "C" fn remove_scratch() {
    let dirs = SCRATCH.lock().unwrap_or_else(|e| e.into_inner());
    if FAILED.load(Ordering::SeqCst) || std::env::var_os("OATS_KEEP_TEST_DIRS").is_some() {
        for d in dirs.iter() {
            eprintln!("kept for a look: {}", d.display());
        }
        return;
    }
    for d in dirs.iter() {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// This test process's scratch folder `<tmp>/oats-<group>-<pid>/`, made once; removed at exit
/// if every test passed, kept (and named) if one failed.
pub fn scratch_dir(group: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("oats-{group}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut dirs = SCRATCH.lock().unwrap_or_else(|e| e.into_inner());
    if !dirs.contains(&dir) {
        if dirs.is_empty() {
            // SAFETY: registers a function without arguments that only removes folders.
            unsafe { libc::atexit(remove_scratch) };
            note_failures();
        }
        dirs.push(dir.clone());
    }
    dir
}

/// A fresh path `name` in this test process's scratch folder `<tmp>/oats-<group>-<pid>/`.
pub fn scratch(group: &str, name: &str) -> std::path::PathBuf {
    let dir = scratch_dir(group);
    let p = dir.join(name);
    let _ = std::fs::remove_dir_all(&p);
    p
}

/// The tick of an `oats start` progress line (`… tick   1234 …`).
pub fn tick_of(line: &str) -> Option<u64> {
    line.split_whitespace()
        .skip_while(|w| *w != "tick")
        .nth(1)?
        .parse()
        .ok()
}

/// Polls `check` (every 20 ms at most) until it gives a value, and returns it; fails naming
/// `what` after `timeout`. A test waits on the event it needs, never on a fixed sleep.
pub fn eventually<T>(what: &str, timeout: Duration, mut check: impl FnMut() -> Option<T>) -> T {
    let until = Instant::now() + timeout;
    loop {
        let started = Instant::now();
        if let Some(v) = check() {
            return v;
        }
        assert!(Instant::now() < until, "{what}: not within {timeout:?}");
        std::thread::sleep(Duration::from_millis(20).saturating_sub(started.elapsed()));
    }
}

/// Marks this test process failed at its first panic (its scratch folders are then kept); set
/// before any test can panic, by the first scratch folder or the first `oats` command.
fn note_failures() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let report = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            FAILED.store(true, Ordering::SeqCst);
            report(info);
        }));
    });
}

pub fn oats() -> Command {
    note_failures();
    Command::new(env!("CARGO_BIN_EXE_oats"))
}

/// Runs `oats args` to completion: (exit code, stdout, stderr).
pub fn run(args: &[&str]) -> (Option<i32>, String, String) {
    let out = oats().args(args).output().expect("run oats");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Runs `oats args`, asserts exit 0, and parses stdout as one JSON object.
pub fn run_json(args: &[&str]) -> serde_json::Value {
    let (code, stdout, stderr) = run(args);
    assert_eq!(code, Some(0), "oats {args:?}: {stderr}");
    serde_json::from_str(&stdout).unwrap_or_else(|e| panic!("oats {args:?}: {e}: {stdout}"))
}

/// The PIDs of the launcher's service processes, by name (children of `launcher`).
pub fn services(launcher: i32) -> Vec<(String, i32)> {
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<i32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else {
            continue;
        };
        let after = &stat[stat.rfind(')').map_or(0, |i| i + 2)..];
        let ppid: i32 = after
            .split(' ')
            .nth(1)
            .and_then(|p| p.parse().ok())
            .unwrap_or(0);
        if ppid != launcher {
            continue;
        }
        let cmd = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
        let args: Vec<String> = cmd
            .split(|b| *b == 0)
            .map(|a| String::from_utf8_lossy(a).into_owned())
            .collect();
        if let Some(i) = args.iter().position(|a| a == "service") {
            out.push((args[i + 1].clone(), pid));
        }
    }
    out
}

/// The run folder's `summary.json`.
pub fn summary(dir: &Path) -> serde_json::Value {
    let path = dir.join("summary.json");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The default mission (`oats start --quiet`, lockstep), flown once for the whole suite by
/// this build ([`flown_once`]): its run folder, for the tests that only read what it wrote
/// (they must not change it). The mission is built into the binary, so the binary is its key.
pub fn default_flight() -> &'static Path {
    static FLOWN: OnceLock<PathBuf> = OnceLock::new();
    FLOWN.get_or_init(|| {
        flown_once("default", "oats start --quiet", |folder| {
            let dir = folder.join("run");
            let (code, _, stderr) = run(&["start", "--quiet", "--out", &dir.to_string_lossy()]);
            assert_eq!(code, Some(0), "the default mission: {stderr}");
            dir
        })
    })
}

/// A copy of the run folder `from` at `to`, for a test that changes what it reads.
pub fn copy_run(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap().flatten() {
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_run(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), target).unwrap();
        }
    }
}

/// A mesh id for one test; dropping it removes the mesh's files.
pub struct TestMesh(pub MeshId);

impl TestMesh {
    pub fn new(stem: &str) -> Self {
        TestMesh(MeshId::unique(stem))
    }
    pub fn id(&self) -> &str {
        self.0.as_str()
    }
    /// Files other than the one iceoryx2 keeps by design after a clean exit.
    pub fn stale_files(&self) -> Vec<std::path::PathBuf> {
        self.0
            .files()
            .into_iter()
            .filter(|f| !f.to_string_lossy().ends_with("global_mgmt"))
            .collect()
    }
}

impl Drop for TestMesh {
    fn drop(&mut self) {
        self.0.remove_files();
    }
}

/// The last stdout line parsed as JSON.
pub fn last_json(lines: &[String]) -> serde_json::Value {
    let line = lines
        .iter()
        .rev()
        .find(|l| l.starts_with('{'))
        .unwrap_or_else(|| panic!("no JSON line in {lines:?}"));
    serde_json::from_str(line).unwrap()
}
