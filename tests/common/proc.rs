//! The one guard for every process a test starts (the launcher, `oats ground`, a Python peer):
//! it reads the process's output as it comes, and on drop ends the whole process group it
//! leads and removes the mesh of its run folder, so a test that fails half-way leaves nothing
//! running and no shared-memory file behind.

use super::oats;
use oats_shared::MeshId;
use std::io::{BufRead, BufReader, Read};
use std::os::unix::process::CommandExt;
use std::path::PathBuf;
use std::process::{Child, ChildStdout, Command, ExitStatus, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// Long enough for any process of the suite to end by itself.
pub const ENDS_WITHIN: Duration = Duration::from_secs(180);

/// A started process, leading its own process group.
pub struct Proc {
    child: Option<Child>,
    lines: mpsc::Receiver<String>,
    seen: Vec<String>,
    /// Its whole stderr, once the pipe closes.
    stderr: Option<mpsc::Receiver<String>>,
    /// The `--out` run folder of a launcher: its `mesh.id` names the mesh to remove on drop.
    run_folder: Option<PathBuf>,
}

impl Proc {
    /// `oats args`.
    pub fn start(args: &[&str]) -> Proc {
        Proc::start_with(args, &[])
    }

    /// `oats args` with `env` set.
    pub fn start_with(args: &[&str], env: &[(&str, &str)]) -> Proc {
        let mut cmd = oats();
        cmd.args(args).envs(env.iter().copied());
        let mut p = Proc::spawn(cmd);
        p.run_folder = args
            .iter()
            .position(|a| *a == "--out")
            .and_then(|i| args.get(i + 1))
            .map(PathBuf::from);
        p
    }

    /// The Python peer `tests/peers/<script>` with `args`, in the pinned environment.
    pub fn peer(script: &str, args: &[&str]) -> Proc {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../tests/peers")
            .join(script);
        let mut cmd = Command::new(super::python::python());
        cmd.arg(path).args(args);
        Proc::spawn(cmd)
    }

    /// Any command: standard input closed, output read by this guard.
    pub fn spawn(cmd: Command) -> Proc {
        let (mut p, stdout) = Proc::spawn_with_stdout(cmd);
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        p.lines = rx;
        p
    }

    /// As [`Proc::spawn`], but the test reads (and may close) standard output itself.
    pub fn spawn_with_stdout(mut cmd: Command) -> (Proc, ChildStdout) {
        cmd.stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        let mut p = Proc::spawn_as_is(cmd);
        let stdout = p.child.as_mut().unwrap().stdout.take().unwrap();
        (p, stdout)
    }

    /// `cmd` with the standard streams it was given (a terminal, say); a piped stderr is
    /// read by the guard.
    pub fn spawn_as_is(mut cmd: Command) -> Proc {
        let test = std::process::id() as libc::pid_t;
        // SAFETY: the closure runs in the child between fork and exec and calls only
        // async-signal-safe functions (prctl, getppid, _exit).
        unsafe {
            cmd.pre_exec(move || {
                // In a group of its own, a Ctrl-C of the suite no longer reaches it: the
                // test binary's death does (SIGTERM, as the guard's drop would send), and a
                // test binary already gone ends it at once.
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
                if libc::getppid() != test {
                    libc::_exit(1);
                }
                Ok(())
            });
        }
        let mut child = cmd
            .process_group(0)
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {cmd:?}: {e}"));
        let stderr = child.stderr.take().map(|mut stderr| {
            let (tx, rx) = mpsc::channel();
            std::thread::spawn(move || {
                let mut s = String::new();
                let _ = stderr.read_to_string(&mut s);
                let _ = tx.send(s);
            });
            rx
        });
        Proc {
            child: Some(child),
            // No line comes on this one: standard output is not the guard's to read.
            lines: mpsc::channel().1,
            seen: Vec::new(),
            stderr,
            run_folder: None,
        }
    }

    /// A lockstep mission held at `tick` (`OATS_HOLD_AT`): returns once the launcher says it
    /// is held; [`Proc::release`] lets it go on.
    pub fn held_at(tick: u64, args: &[&str]) -> Proc {
        Proc::held_at_with(tick, args, &[])
    }

    /// [`Proc::held_at`] with `env` set.
    pub fn held_at_with(tick: u64, args: &[&str], env: &[(&str, &str)]) -> Proc {
        let tick = tick.to_string();
        let mut all = vec![("OATS_HOLD_AT", tick.as_str())];
        all.extend_from_slice(env);
        let mut p = Proc::start_with(args, &all);
        p.wait_for("the hold", Duration::from_secs(60), |l| {
            l.starts_with("oats: held at tick")
        });
        p
    }

    /// Ends the hold of a mission started by [`Proc::held_at`].
    pub fn release(&self) {
        self.signal(libc::SIGUSR1);
    }

    pub fn pid(&self) -> i32 {
        self.child.as_ref().expect("already reaped").id() as i32
    }

    /// Waits for a stdout line equal to `want`.
    pub fn expect_line(&mut self, want: &str, timeout: Duration) {
        self.wait_for(&format!("{want:?}"), timeout, |l| l == want);
    }

    /// Waits for a stdout line for which `want` is true; returns it. Fails naming `what`, the
    /// last lines seen and, if the process ended, its status and stderr.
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
                Err(mpsc::RecvTimeoutError::Timeout) => break,
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    let (status, rest, stderr) = self.reap(Duration::from_secs(5));
                    self.seen.extend(rest);
                    panic!(
                        "no line with {what}: the process ended ({status:?}); last lines {:?}; stderr: {stderr}",
                        self.last_seen()
                    );
                }
            }
        }
        panic!(
            "no line with {what} within {timeout:?}; last lines {:?}",
            self.last_seen()
        );
    }

    fn last_seen(&self) -> Vec<&String> {
        let mut last: Vec<&String> = self.seen.iter().rev().take(5).collect();
        last.reverse();
        last
    }

    pub fn signal(&self, sig: i32) {
        // SAFETY: signalling the PID of a child this test started and has not reaped.
        assert_eq!(unsafe { libc::kill(self.pid(), sig) }, 0);
    }

    /// Waits for the exit; returns the status, the stdout lines not yet read and stderr. Fails
    /// (the guard then ends the process) if it has not exited within `timeout`.
    pub fn wait(mut self, timeout: Duration) -> (ExitStatus, Vec<String>, String) {
        let (status, lines, stderr) = self.reap(timeout);
        let status = status.unwrap_or_else(|| {
            panic!(
                "the process did not exit within {timeout:?}; stdout so far {:?}; stderr: {stderr}",
                self.seen
            )
        });
        (status, lines, stderr)
    }

    /// Waits for the exit as [`Proc::wait`] does: (exit code, stdout, stderr).
    pub fn finish(self) -> (Option<i32>, String, String) {
        let (status, lines, stderr) = self.wait(ENDS_WITHIN);
        (status.code(), lines.join("\n"), stderr)
    }

    /// The exit status (`None` if still running after `timeout`), the stdout lines not yet
    /// read, and stderr (once the process has ended).
    fn reap(&mut self, timeout: Duration) -> (Option<ExitStatus>, Vec<String>, String) {
        let Some(pid) = self.child.as_ref().map(|c| c.id() as i32) else {
            return (None, Vec::new(), String::new());
        };
        let until = Instant::now() + timeout;
        while !ended(pid) {
            if Instant::now() > until {
                return (None, Vec::new(), String::new());
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        // Ended, not reaped: its group's id is still ours. Its output ends when the last
        // holder of its pipes lets go; one that holds them 5 s more (a service outliving its
        // launcher) is ended with the group.
        let mut lines = std::mem::take(&mut self.seen);
        let mut stderr = None;
        if !self.drain(&mut lines, &mut stderr, Duration::from_secs(5)) {
            // SAFETY: the group our unreaped child leads, only what it started.
            unsafe { libc::kill(-pid, libc::SIGKILL) };
            self.drain(&mut lines, &mut stderr, Duration::from_secs(1));
        }
        let status = self.child.take().map(|mut c| c.wait().unwrap());
        (status, lines, stderr.unwrap_or_default())
    }

    /// Reads stdout into `lines` and stderr into `stderr` until both pipes closed (true) or
    /// `patience` passed (false).
    fn drain(
        &mut self,
        lines: &mut Vec<String>,
        stderr: &mut Option<String>,
        patience: Duration,
    ) -> bool {
        let until = Instant::now() + patience;
        loop {
            let left = until.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(l) => lines.push(l),
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
                Err(mpsc::RecvTimeoutError::Timeout) => return false,
            }
        }
        if stderr.is_none() {
            // (Closed with stdout, or nearly: a moment's grace even at the deadline.)
            let left = until
                .saturating_duration_since(Instant::now())
                .max(Duration::from_millis(100));
            match self.stderr.as_ref().map(|rx| rx.recv_timeout(left)) {
                None => *stderr = Some(String::new()),
                Some(Ok(text)) => *stderr = Some(text),
                Some(Err(_)) => return false,
            }
        }
        true
    }
}

impl Drop for Proc {
    /// For a process the test did not wait for: SIGTERM first, so that a launcher ends its
    /// services and removes its mesh; SIGKILL to its whole group if it has not ended within
    /// 5 s; then the mesh of its run folder is removed, whatever was left.
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let pid = c.id() as i32;
            if !ended(pid) {
                // SAFETY: the PID of our own child, not yet reaped.
                unsafe { libc::kill(pid, libc::SIGTERM) };
                let until = Instant::now() + Duration::from_secs(5);
                while Instant::now() < until && !ended(pid) {
                    std::thread::sleep(Duration::from_millis(10));
                }
            }
            // SAFETY: the group this child leads (`process_group(0)`), only what it started;
            // its leader is not reaped yet, so the group's id cannot be anyone else's.
            unsafe { libc::kill(-pid, libc::SIGKILL) };
            let _ = c.wait();
            // (A process the test waited for is the test's: it may mean to find its mesh.)
            if let Some(dir) = &self.run_folder {
                if let Some(mesh) = std::fs::read_to_string(dir.join("mesh.id"))
                    .ok()
                    .and_then(|id| MeshId::new(id.trim()).ok())
                {
                    mesh.remove_files();
                }
            }
        }
    }
}

/// Whether our unreaped child `pid` has ended (a zombie; `try_wait` would reap it, and the
/// group's id with it).
fn ended(pid: i32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).map_or(true, |s| {
        s.rfind(')').is_some_and(|i| s[i..].starts_with(") Z"))
    })
}
