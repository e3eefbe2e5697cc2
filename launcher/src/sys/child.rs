//! Child processes this process started, ended by PID when dropped.

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A started `oats` child; dropping it sends SIGTERM, then SIGKILL after a grace period.
pub struct ChildGuard {
    child: Option<Child>,
}

impl ChildGuard {
    /// Starts this same binary with `args`.
    pub fn spawn_self(args: &[String]) -> std::io::Result<Self> {
        let exe = std::env::current_exe()?;
        let child = Command::new(exe)
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()?;
        Ok(ChildGuard { child: Some(child) })
    }

    /// Guards a child started some other way.
    pub fn new(child: Child) -> Self {
        ChildGuard { child: Some(child) }
    }

    /// Its PID (0 once waited for).
    pub fn id(&self) -> u32 {
        self.child.as_ref().map_or(0, Child::id)
    }

    /// Whether it has not exited yet (an exited one is reaped; `finish` still gives its
    /// status and output).
    pub fn running(&mut self) -> bool {
        self.child
            .as_mut()
            .is_some_and(|c| matches!(c.try_wait(), Ok(None)))
    }

    /// Waits for it to exit by itself; its exit status and whatever it printed on a piped
    /// standard output.
    pub fn finish(mut self) -> std::io::Result<std::process::Output> {
        let child = self.child.take().expect("a guarded child");
        child.wait_with_output()
    }

    /// SIGTERM, wait up to `grace`, then SIGKILL. Returns the exit status if it exited.
    pub fn stop(&mut self, grace: Duration) -> Option<std::process::ExitStatus> {
        let mut child = self.child.take()?;
        if let Ok(Some(status)) = child.try_wait() {
            return Some(status);
        }
        // SAFETY: signalling the PID of a child we own and have not yet reaped.
        unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
        let until = Instant::now() + grace;
        while Instant::now() < until {
            if let Ok(Some(status)) = child.try_wait() {
                return Some(status);
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        let _ = child.kill();
        child.wait().ok()
    }
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        self.stop(Duration::from_secs(2));
    }
}
