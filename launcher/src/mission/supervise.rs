//! Supervision of the service processes, with systemd's and dora's vocabulary: a restart
//! policy (never / on-failure / always), a restart delay doubling up to a maximum, a start
//! limit (at most `max_restarts` within `restart_window`), and a heartbeat deadline (a service
//! silent past it that also uses no CPU gets SIGTERM, then SIGKILL, then the restart path).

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
        for s in &mut self.services {
            // A silent service that has used no CPU either for half a second (stopped, or
            // stuck): SIGTERM, then SIGKILL if that does not end it. A silent service that
            // computes (a long training on a loaded machine) is busy, not hung — until it has
            // been silent for `busy_timeout_s`.
            if let (Some(child), Some(beat)) = (&s.child, s.last_heartbeat) {
                let silent = now.duration_since(beat) > timeout;
                match s.terminating {
                    Some(at) => {
                        if now.duration_since(at) > Duration::from_millis(500) {
                            // SAFETY: signalling the PID of a child we own and have not reaped.
                            unsafe { libc::kill(child.id() as i32, libc::SIGKILL) };
                        }
                    }
                    None if silent => {
                        let cpu = cpu_time(child.id());
                        match s.cpu_seen {
                            Some((since, before))
                                if now.duration_since(since) >= Duration::from_millis(500) =>
                            {
                                let busy = now.duration_since(beat) > busy_timeout;
                                if cpu == Some(before) || busy {
                                    s.deadline_misses += 1;
                                    events.push(Event::Silent {
                                        name: s.name,
                                        for_ms: now.duration_since(beat).as_millis(),
                                        busy: cpu != Some(before),
                                    });
                                    // SAFETY: as above. A stopped process only acts on SIGTERM
                                    // once continued.
                                    unsafe {
                                        libc::kill(child.id() as i32, libc::SIGTERM);
                                        libc::kill(child.id() as i32, libc::SIGCONT);
                                    }
                                    s.terminating = Some(now);
                                } else {
                                    s.cpu_seen = cpu.map(|c| (now, c));
                                }
                            }
                            Some(_) => {}
                            None => s.cpu_seen = cpu.map(|c| (now, c)),
                        }
                    }
                    None => s.cpu_seen = None,
                }
            }
            if let Some(child) = &mut s.child {
                if let Ok(Some(status)) = child.try_wait() {
                    s.child = None;
                    if status.code() == Some(crate::sys::exit::ENDS_MISSION) {
                        s.terminating = None;
                        events.push(Event::Ended { name: s.name });
                        continue;
                    }
                    let failed = !status.success() || s.terminating.is_some();
                    s.terminating = None;
                    match s.budget.on_exit(failed, now) {
                        Decision::Restart(after) => {
                            s.restart_at = Some(now + after);
                            events.push(Event::Exited {
                                name: s.name,
                                status: describe(&status),
                                restarting_in: Some(after),
                            });
                        }
                        Decision::Exhausted(n) => events.push(Event::GaveUp {
                            name: s.name,
                            why: format!(
                                "{}; {n} restarts within {} s",
                                describe(&status),
                                s.budget.window().as_secs()
                            ),
                        }),
                        Decision::NotByPolicy => events.push(Event::GaveUp {
                            name: s.name,
                            why: format!(
                                "{} (restart policy: {:?})",
                                describe(&status),
                                self.cfg.restart
                            ),
                        }),
                    }
                }
            }
            if s.restart_at.is_some_and(|t| now >= t) {
                s.restart_at = None;
                match Self::spawn(&s.args) {
                    Ok(child) => {
                        s.pid = child.id();
                        s.child = Some(child);
                        s.restarts += 1;
                        s.budget.restarted(now);
                        s.last_heartbeat = Some(now);
                        events.push(Event::Restarted {
                            name: s.name,
                            pid: s.pid,
                        });
                    }
                    Err(e) => events.push(Event::GaveUp {
                        name: s.name,
                        why: format!("cannot restart: {e}"),
                    }),
                }
            }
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
