//! Helpers for the multi-process tests: start the real `oats` binary, read its output,
//! and end what was started, by PID, even when a test fails.

#![allow(dead_code)] // each test binary uses its own subset of these helpers

pub mod python;

use oats_shared::MeshId;
use std::io::{BufRead, BufReader, Read};
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{mpsc, Mutex};
use std::time::{Duration, Instant};

/// This test binary's scratch folders: removed when it exits, whatever the tests did (a suite
/// that left its run folders filled CI's disk, 1.5 GB a run). `OATS_KEEP_TEST_DIRS=1` keeps
/// them, to look at a failure.
static SCRATCH: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

extern "C" fn remove_scratch() {
    if std::env::var_os("OATS_KEEP_TEST_DIRS").is_some() {
        return;
    }
    if let Ok(dirs) = SCRATCH.lock() {
        for d in dirs.iter() {
            let _ = std::fs::remove_dir_all(d);
        }
    }
}

/// This test binary's scratch folder `<tmp>/oats-<group>-<pid>/`, made once and removed at exit.
pub fn scratch_dir(group: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("oats-{group}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut dirs = SCRATCH.lock().unwrap_or_else(|e| e.into_inner());
    if !dirs.contains(&dir) {
        if dirs.is_empty() {
            // SAFETY: registers a function without arguments that only removes folders.
            unsafe { libc::atexit(remove_scratch) };
        }
        dirs.push(dir.clone());
    }
    dir
}

/// A fresh path `name` in this test binary's scratch folder `<tmp>/oats-<group>-<pid>/`.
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

pub fn oats() -> Command {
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

/// A started process; dropping it kills it by PID (and reaps it).
pub struct Proc {
    child: Option<Child>,
    lines: mpsc::Receiver<String>,
    seen: Vec<String>,
    stderr: std::thread::JoinHandle<String>,
}

impl Proc {
    pub fn start(args: &[&str]) -> Proc {
        Proc::start_with(args, &[])
    }

    /// A lockstep mission held at `tick` (`OATS_HOLD_AT`): returns once the launcher says it
    /// is held; [`Proc::release`] lets it go on.
    pub fn held_at(tick: u64, args: &[&str]) -> Proc {
        let mut p = Proc::start_with(args, &[("OATS_HOLD_AT", &tick.to_string())]);
        p.wait_for("the hold", Duration::from_secs(60), |l| {
            l.starts_with("oats: held at tick")
        });
        p
    }

    /// Ends the hold of a mission started by [`Proc::held_at`].
    pub fn release(&self) {
        self.signal(libc::SIGUSR1);
    }

    /// `oats args` with `env` set.
    pub fn start_with(args: &[&str], env: &[(&str, &str)]) -> Proc {
        let mut child = oats()
            .args(args)
            .envs(env.iter().copied())
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start oats");
        let stdout = child.stdout.take().unwrap();
        let mut stderr = child.stderr.take().unwrap();
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        let stderr = std::thread::spawn(move || {
            let mut s = String::new();
            let _ = stderr.read_to_string(&mut s);
            s
        });
        Proc {
            child: Some(child),
            lines: rx,
            seen: Vec::new(),
            stderr,
        }
    }

    pub fn pid(&self) -> i32 {
        self.child.as_ref().unwrap().id() as i32
    }

    /// Waits for a stdout line equal to `want`.
    pub fn expect_line(&mut self, want: &str, timeout: Duration) {
        let until = Instant::now() + timeout;
        while let Some(left) = until.checked_duration_since(Instant::now()) {
            match self.lines.recv_timeout(left) {
                Ok(line) if line == want => return,
                Ok(line) => self.seen.push(line),
                Err(_) => break,
            }
        }
        let seen = std::mem::take(&mut self.seen);
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let status = c.wait();
            let stderr = std::mem::replace(&mut self.stderr, std::thread::spawn(String::new))
                .join()
                .unwrap_or_default();
            panic!(
                "no line {want:?} within {timeout:?}; saw {seen:?}; {status:?}; stderr: {stderr}"
            );
        }
        panic!("no line {want:?}: process already reaped");
    }

    /// Waits for a stdout line for which `want` is true; returns it.
    pub fn wait_for(
        &mut self,
        what: &str,
        timeout: Duration,
        want: impl Fn(&str) -> bool,
    ) -> String {
        let until = Instant::now() + timeout;
        while let Some(left) = until.checked_duration_since(Instant::now()) {
            match self.lines.recv_timeout(left) {
                Ok(line) if want(&line) => return line,
                Ok(line) => self.seen.push(line),
                Err(_) => break,
            }
        }
        panic!(
            "no line with {what} within {timeout:?}; last lines {:?}",
            self.seen.iter().rev().take(5).collect::<Vec<_>>()
        );
    }

    pub fn signal(&self, sig: i32) {
        // SAFETY: signalling the PID of a child this test started and has not reaped.
        assert_eq!(unsafe { libc::kill(self.pid(), sig) }, 0);
    }

    /// Waits for exit; returns status, remaining stdout lines and stderr.
    pub fn wait(mut self, timeout: Duration) -> (ExitStatus, Vec<String>, String) {
        let mut child = self.child.take().unwrap();
        let until = Instant::now() + timeout;
        let status = loop {
            if let Some(s) = child.try_wait().unwrap() {
                break s;
            }
            if Instant::now() > until {
                let _ = child.kill();
                let _ = child.wait();
                panic!(
                    "process did not exit within {timeout:?}; stdout so far {:?}",
                    self.seen
                );
            }
            std::thread::sleep(Duration::from_millis(2));
        };
        let mut lines = std::mem::take(&mut self.seen);
        while let Ok(l) = self.lines.recv_timeout(Duration::from_millis(500)) {
            lines.push(l);
        }
        let stderr = std::mem::replace(&mut self.stderr, std::thread::spawn(String::new))
            .join()
            .unwrap_or_default();
        (status, lines, stderr)
    }
}

impl Drop for Proc {
    /// SIGTERM first, so that a launcher ends its services and removes its mesh (a test that
    /// failed half-way leaves nothing running); SIGKILL if it has not exited within 5 s.
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            if let Ok(None) = c.try_wait() {
                // SAFETY: the PID of our own child, not yet reaped.
                unsafe { libc::kill(c.id() as i32, libc::SIGTERM) };
                let until = Instant::now() + Duration::from_secs(5);
                while Instant::now() < until {
                    if let Ok(Some(_)) = c.try_wait() {
                        return;
                    }
                    std::thread::sleep(Duration::from_millis(10));
                }
            }
            let _ = c.kill();
            let _ = c.wait();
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
