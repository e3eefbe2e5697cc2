//! Supervision of the service processes, with systemd's and dora's vocabulary: a restart
//! policy (never / on-failure / always), a restart delay doubling up to a maximum, a start
//! limit (at most `max_restarts` within `restart_window`), and a heartbeat deadline (a service
//! silent past it that also uses no CPU gets SIGTERM, then SIGKILL, then the restart path; a
//! restarted one has `busy_timeout_s` for its first heartbeat, unless it is stopped).

use super::restart_budget::{Decision, RestartBudget};
use oats_shared::config::LauncherConfig;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// One supervised service.
pub struct Supervised {
    pub name: &'static str,
    args: Vec<String>,
    child: Option<Child>,
    pub restarts: u32,
    budget: RestartBudget,
    restart_at: Option<Instant>,
    pub last_heartbeat: Option<Instant>,
    /// Restarted and not yet heard: it is loading, opening the mesh (and the ground link its
    /// network), so it is given `busy_timeout_s` for its first heartbeat, not the heartbeat's
    /// deadline. (On a busy disk a restarted link took over a second to start, idle in page
    /// faults, and was replaced again and again.)
    starting: bool,
    pub pid: u32,
    terminating: Option<Instant>,
    pub deadline_misses: u64,
    /// When the silence was first examined, and the CPU time (clock ticks) then: tells a busy
    /// service from a hung one.
    cpu_seen: Option<(Instant, u64)>,
}

/// User + system CPU time of `pid`, in clock ticks (from /proc).
fn cpu_time(pid: u32) -> Option<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let after = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = after.split(' ').collect();
    // Fields 14 and 15 of stat (utime, stime), counted from after the command name.
    Some(f.get(11)?.parse::<u64>().ok()? + f.get(12)?.parse::<u64>().ok()?)
}

/// Whether `pid` is stopped (SIGSTOP, SIGTSTP, a debugger): state `T` or `t` in
/// /proc/PID/stat, the letter after the command name.
fn stopped(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .ok()
        .and_then(|stat| {
            let after = stat.rfind(')')? + 2;
            stat[after..].chars().next()
        })
        .is_some_and(|state| state == 'T' || state == 't')
}

/// What the supervisor saw in one pass.
#[derive(Debug, PartialEq)]
pub enum Event {
    Exited {
        name: &'static str,
        status: String,
        restarting_in: Option<Duration>,
    },
    Restarted {
        name: &'static str,
        pid: u32,
    },
    Silent {
        name: &'static str,
        for_ms: u128,
        /// It was using CPU all along (a loop that does not return), not stopped.
        busy: bool,
    },
    /// The service ended the mission on purpose ([`crate::sys::exit::ENDS_MISSION`]): not
    /// restarted; the mission fails with the service's reason.
    Ended {
        name: &'static str,
    },
    /// Out of restarts: the mission fails.
    GaveUp {
        name: &'static str,
        why: String,
    },
}

pub struct Supervisor {
    pub services: Vec<Supervised>,
    cfg: LauncherConfig,
}

fn describe(s: &ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (s.code(), s.signal()) {
        (Some(c), _) => format!("exit code {c}"),
        (None, Some(sig)) => format!("signal {sig}"),
        _ => "unknown status".into(),
    }
}

/// What reaping a service found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Reaped {
    /// Still running, or ended and handled by the restart policy.
    Handled,
    /// It ended the mission itself (`ENDS_MISSION`): not restarted.
    EndedMission,
}

impl Supervised {
    /// A silent service that has used no CPU either for half a second (stopped, or stuck):
    /// SIGTERM, then SIGKILL if that does not end it. A silent service that computes (a long
    /// training on a loaded machine) is busy, not hung — until it has been silent for
    /// `busy_timeout_s`. A restarted service not yet heard is starting: it has
    /// `busy_timeout_s` for its first heartbeat, unless it is stopped (SIGSTOP): then it is
    /// replaced at the heartbeat's deadline. `timeouts`: the heartbeat's and the busy one.
    fn watch_silence(
        &mut self,
        now: Instant,
        timeouts: (Duration, Duration),
        events: &mut Vec<Event>,
    ) {
        let (timeout, busy_timeout) = timeouts;
        let (Some(child), Some(beat)) = (&self.child, self.last_heartbeat) else {
            return;
        };
        let pid = child.id();
        let silent = now.duration_since(beat) > timeout;
        if self.starting && self.terminating.is_none() {
            // Loading from a busy disk it sleeps in page faults and uses no CPU, so the CPU
            // test below would take it for hung; a stopped one is not loading, and waiting
            // `busy_timeout` for it held the mission 10 s.
            if now.duration_since(beat) > busy_timeout || (silent && stopped(pid)) {
                self.replace_silent(pid, now.duration_since(beat), false, events);
            }
            return;
        }
        match self.terminating {
            Some(at) => {
                if now.duration_since(at) > Duration::from_millis(500) {
                    // SAFETY: signalling the PID of a child we own and have not reaped.
                    unsafe { libc::kill(pid as i32, libc::SIGKILL) };
                }
            }
            None if silent => {
                let cpu = cpu_time(pid);
                match self.cpu_seen {
                    Some((since, before))
                        if now.duration_since(since) >= Duration::from_millis(500) =>
                    {
                        let busy = now.duration_since(beat) > busy_timeout;
                        if cpu == Some(before) || busy {
                            let silent_for = now.duration_since(beat);
                            self.replace_silent(pid, silent_for, cpu != Some(before), events);
                        } else {
                            self.cpu_seen = cpu.map(|c| (now, c));
                        }
                    }
                    Some(_) => {}
                    None => self.cpu_seen = cpu.map(|c| (now, c)),
                }
            }
            None => self.cpu_seen = None,
        }
    }

    /// Ends a silent service (SIGTERM, and SIGCONT: a stopped process only acts on SIGTERM
    /// once continued); `watch_silence` SIGKILLs it if that does not end it.
    fn replace_silent(
        &mut self,
        pid: u32,
        silent_for: Duration,
        busy: bool,
        events: &mut Vec<Event>,
    ) {
        self.deadline_misses += 1;
        events.push(Event::Silent {
            name: self.name,
            for_ms: silent_for.as_millis(),
            busy,
        });
        // SAFETY: signalling the PID of a child we own and have not reaped.
        unsafe {
            libc::kill(pid as i32, libc::SIGTERM);
            libc::kill(pid as i32, libc::SIGCONT);
        }
        self.terminating = Some(Instant::now());
    }

    /// Reaps the service if it ended, and decides by the restart budget and `policy`.
    fn reap(
        &mut self,
        now: Instant,
        policy: oats_shared::config::RestartPolicy,
        events: &mut Vec<Event>,
    ) -> Reaped {
        let Some(child) = &mut self.child else {
            return Reaped::Handled;
        };
        let Ok(Some(status)) = child.try_wait() else {
            return Reaped::Handled;
        };
        self.child = None;
        if status.code() == Some(crate::sys::exit::ENDS_MISSION) {
            self.terminating = None;
            events.push(Event::Ended { name: self.name });
            return Reaped::EndedMission;
        }
        let failed = !status.success() || self.terminating.is_some();
        self.terminating = None;
        let name = self.name;
        events.push(match self.budget.on_exit(failed, now) {
            Decision::Restart(after) => {
                self.restart_at = Some(now + after);
                Event::Exited {
                    name,
                    status: describe(&status),
                    restarting_in: Some(after),
                }
            }
            Decision::Exhausted(n) => Event::GaveUp {
                name,
                why: format!(
                    "{}; {n} restarts within {} s",
                    describe(&status),
                    self.budget.window().as_secs()
                ),
            },
            Decision::NotByPolicy => Event::GaveUp {
                name,
                why: format!("{} (restart policy: {policy:?})", describe(&status)),
            },
        });
        Reaped::Handled
    }

    /// Starts the service again once its restart is due.
    fn restart_if_due(&mut self, now: Instant, events: &mut Vec<Event>) {
        if self.restart_at.is_none_or(|t| now < t) {
            return;
        }
        self.restart_at = None;
        match Supervisor::spawn(&self.args) {
            Ok(child) => {
                self.pid = child.id();
                self.child = Some(child);
                self.restarts += 1;
                self.budget.restarted(now);
                self.last_heartbeat = Some(now);
                self.starting = true;
                events.push(Event::Restarted {
                    name: self.name,
                    pid: self.pid,
                });
            }
            Err(e) => events.push(Event::GaveUp {
                name: self.name,
                why: format!("cannot restart: {e}"),
            }),
        }
    }
}

impl Supervisor {
    pub fn new(cfg: LauncherConfig) -> Self {
        Supervisor {
            services: Vec::new(),
            cfg,
        }
    }

    fn spawn(args: &[String]) -> std::io::Result<Child> {
        use std::os::unix::process::CommandExt;
        let launcher = std::process::id() as libc::pid_t;
        let mut cmd = Command::new(std::env::current_exe()?);
        cmd.args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::inherit());
        // SAFETY: the closure runs in the child between fork and exec and calls only
        // async-signal-safe functions (prctl, getppid, _exit).
        unsafe {
            cmd.pre_exec(move || {
                // A launcher that dies — even by SIGKILL — takes its services with it
                // (SIGTERM: they end cleanly); none is left running a mission nobody
                // supervises. If it died before this line, end now.
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
                if libc::getppid() != launcher {
                    libc::_exit(1);
                }
                Ok(())
            });
        }
        cmd.spawn()
    }

    pub fn start(&mut self, name: &'static str, args: Vec<String>) -> std::io::Result<()> {
        let child = Self::spawn(&args)?;
        let pid = child.id();
        self.services.push(Supervised {
            name,
            args,
            child: Some(child),
            restarts: 0,
            budget: RestartBudget::new(&self.cfg),
            restart_at: None,
            last_heartbeat: None,
            starting: false,
            pid,
            terminating: None,
            deadline_misses: 0,
            cpu_seen: None,
        });
        Ok(())
    }

    /// Records a heartbeat of the service with `pid`.
    pub fn heartbeat(&mut self, pid: u32) {
        if let Some(s) = self.services.iter_mut().find(|s| s.pid == pid) {
            s.last_heartbeat = Some(Instant::now());
            s.starting = false;
        }
    }

    pub fn all_alive_and_beating(&self) -> bool {
        self.services
            .iter()
            .all(|s| s.child.is_some() && s.last_heartbeat.is_some())
    }

    /// One supervision pass: reap, restart, and enforce heartbeat deadlines.
    pub fn check(&mut self) -> Vec<Event> {
        let mut events = Vec::new();
        let now = Instant::now();
        let timeout = Duration::from_secs_f64(self.cfg.health_check_timeout_s.0);
        let busy_timeout = Duration::from_secs_f64(self.cfg.busy_timeout_s.0);
        let policy = self.cfg.restart;
        for s in &mut self.services {
            s.watch_silence(now, (timeout, busy_timeout), &mut events);
            if s.reap(now, policy, &mut events) == Reaped::EndedMission {
                continue;
            }
            s.restart_if_due(now, &mut events);
        }
        events
    }

    /// Ends every service: they are asked (the caller has published Stop) and given `grace`
    /// together, then the rest get SIGTERM and another `grace`, then SIGKILL. A service that
    /// never sent a heartbeat has not reached its loop and cannot have read the Stop: it gets
    /// SIGTERM at once (it handles the signal from its first instruction).
    pub fn stop_all(&mut self, grace: Duration) {
        let mut children: Vec<(std::process::Child, bool)> = Vec::new();
        for s in &mut self.services {
            s.restart_at = None;
            if let Some(child) = s.child.take() {
                children.push((child, s.last_heartbeat.is_some()));
            }
        }
        let term = |child: &std::process::Child| {
            // SAFETY: signalling the PID of a child we own and have not reaped.
            unsafe {
                libc::kill(child.id() as i32, libc::SIGTERM);
                libc::kill(child.id() as i32, libc::SIGCONT);
            }
        };
        for (child, _) in children.iter().filter(|(_, beating)| !beating) {
            term(child);
        }
        let until = Instant::now() + grace;
        let mut termed = false;
        loop {
            children.retain_mut(|(c, _)| !matches!(c.try_wait(), Ok(Some(_))));
            if children.is_empty() {
                return;
            }
            let now = Instant::now();
            if now > until + grace {
                for (c, _) in &mut children {
                    let _ = c.kill();
                    let _ = c.wait();
                }
                return;
            }
            if now > until && !termed {
                children.iter().for_each(|(c, _)| term(c));
                termed = true;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }
}

impl Drop for Supervisor {
    fn drop(&mut self) {
        self.stop_all(Duration::from_millis(200));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A supervised `sleep` child, ended (by its PID: it is ours) and reaped on drop, also
    /// when a test fails with it stopped.
    struct Sleeper(Supervised);

    impl Drop for Sleeper {
        fn drop(&mut self) {
            if let Some(mut child) = self.0.child.take() {
                let _ = child.kill();
                let _ = child.wait();
            }
        }
    }

    /// A restarted service not yet heard from: a `sleep` child, last "heard" `silent_for` ago.
    fn starting(silent_for: Duration) -> Sleeper {
        let child = Command::new("sleep")
            .arg("30")
            .stdin(Stdio::null())
            .spawn()
            .expect("sleep");
        let cfg = LauncherConfig::default();
        Sleeper(Supervised {
            name: "predictor",
            args: Vec::new(),
            pid: child.id(),
            child: Some(child),
            restarts: 1,
            budget: RestartBudget::new(&cfg),
            restart_at: None,
            last_heartbeat: Some(Instant::now() - silent_for),
            starting: true,
            terminating: None,
            deadline_misses: 0,
            cpu_seen: None,
        })
    }

    const TIMEOUTS: (Duration, Duration) = (Duration::from_secs(1), Duration::from_secs(10));

    #[test]
    fn a_starting_service_that_is_loading_has_the_busy_timeout_for_its_first_heartbeat() {
        // Silent past the heartbeat's deadline, asleep (as in a page fault), not stopped.
        let mut sleeper = starting(Duration::from_secs(2));
        let s = &mut sleeper.0;
        let mut events = Vec::new();
        s.watch_silence(Instant::now(), TIMEOUTS, &mut events);
        assert!(events.is_empty(), "{events:?}");
        assert!(s.terminating.is_none());
        // Past the busy timeout it is replaced after all.
        s.watch_silence(
            Instant::now() + Duration::from_secs(9),
            TIMEOUTS,
            &mut events,
        );
        assert!(
            matches!(events[..], [Event::Silent { busy: false, .. }]),
            "{events:?}"
        );
    }

    #[test]
    fn a_starting_service_that_is_stopped_is_replaced_at_the_heartbeat_s_deadline() {
        let mut sleeper = starting(Duration::from_secs(2));
        let s = &mut sleeper.0;
        // SAFETY: signalling the PID of a child we own and have not reaped.
        unsafe { libc::kill(s.pid as i32, libc::SIGSTOP) };
        let deadline = Instant::now() + Duration::from_secs(5);
        while !stopped(s.pid) {
            assert!(Instant::now() < deadline, "sleep did not stop");
            std::thread::sleep(Duration::from_millis(1));
        }
        let mut events = Vec::new();
        s.watch_silence(Instant::now(), TIMEOUTS, &mut events);
        assert!(
            matches!(
                events[..],
                [Event::Silent {
                    name: "predictor",
                    busy: false,
                    ..
                }]
            ),
            "{events:?}"
        );
        assert_eq!(s.deadline_misses, 1);
        // It was sent SIGTERM and SIGCONT: it ends.
        let status = s.child.as_mut().unwrap().wait().unwrap();
        assert!(!status.success(), "{status:?}");
        s.child = None;
    }

    #[test]
    fn a_process_state_is_read_from_proc() {
        let sleeper = starting(Duration::ZERO);
        let s = &sleeper.0;
        assert!(!stopped(s.pid), "a sleeping process is not stopped");
        assert!(!stopped(u32::MAX), "no such process");
    }
}
