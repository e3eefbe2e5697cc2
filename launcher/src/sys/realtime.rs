//! Real-time scheduling of the chain's processes: SCHED_FIFO, as PX4 runs its modules on
//! Linux, and the clear refusal a user needs when the machine does not allow it. The one
//! place that talks to `sched_setscheduler`.

use oats_shared::config::{MissionConfig, Scheduler};

/// Whether the chain's processes run under SCHED_FIFO in this mission, and at which priority:
/// only in real time (a lockstep chain keeps its core busy on purpose, and a real-time policy
/// would only take the core from the recorder it waits for).
pub fn fifo_priority(m: &MissionConfig) -> Option<u8> {
    (m.timing.scheduler == Scheduler::Fifo && m.timing.speed.0 > 0.0)
        .then_some(m.timing.fifo_priority)
}

/// Puts the calling thread under SCHED_FIFO at `priority`. Threads and processes it starts
/// afterwards start under the default policy (SCHED_RESET_ON_FORK): a predictor's training
/// thread must not run ahead of the chain.
pub fn enter_fifo(priority: u8) -> Result<(), String> {
    let param = libc::sched_param {
        sched_priority: i32::from(priority),
    };
    // SAFETY: `param` is a valid sched_param; pid 0 is the calling thread.
    let r = unsafe {
        libc::sched_setscheduler(0, libc::SCHED_FIFO | libc::SCHED_RESET_ON_FORK, &param)
    };
    if r == 0 {
        Ok(())
    } else {
        Err(refusal(priority, std::io::Error::last_os_error()))
    }
}

/// Whether this process may enter SCHED_FIFO at `priority`, found out on a thread of its own
/// that ends at once, so the caller's own policy is unchanged.
pub fn check_fifo_allowed(priority: u8) -> Result<(), String> {
    std::thread::spawn(move || enter_fifo(priority))
        .join()
        .unwrap_or_else(|_| Err("the scheduling check's thread panicked".to_string()))
}

/// Why SCHED_FIFO was refused, and what would allow it.
fn refusal(priority: u8, e: std::io::Error) -> String {
    let remedy = if e.raw_os_error() == Some(libc::EPERM) {
        format!(
            ": the processes need CAP_SYS_NICE (run as root, or `sudo setcap cap_sys_nice+ep \"$(command -v oats)\"`) or an RLIMIT_RTPRIO of at least {priority} (`ulimit -r {priority}`; `rtprio` in /etc/security/limits.conf), and a cgroup that grants real-time time (cpu.rt_runtime_us); or set timing.scheduler = \"normal\""
        )
    } else {
        String::new()
    };
    format!("timing.scheduler = \"fifo\": SCHED_FIFO at priority {priority} refused ({e}){remedy}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fifo_applies_in_real_time_only() {
        let mut m = MissionConfig::default();
        m.timing.scheduler = Scheduler::Fifo;
        m.timing.fifo_priority = 30;
        assert_eq!(fifo_priority(&m), None, "lockstep");
        m.timing.speed.0 = 1.0;
        assert_eq!(fifo_priority(&m), Some(30));
        m.timing.scheduler = Scheduler::Normal;
        assert_eq!(fifo_priority(&m), None);
    }

    #[test]
    fn a_refusal_says_what_would_allow_it() {
        let m = refusal(50, std::io::Error::from_raw_os_error(libc::EPERM));
        for needle in [
            "priority 50",
            "CAP_SYS_NICE",
            "ulimit -r 50",
            "timing.scheduler",
        ] {
            assert!(m.contains(needle), "{m}");
        }
    }

    #[test]
    fn the_check_leaves_the_caller_as_it_was() {
        // SAFETY: querying the calling thread's policy.
        let before = unsafe { libc::sched_getscheduler(0) };
        let _ = check_fifo_allowed(1);
        assert_eq!(unsafe { libc::sched_getscheduler(0) }, before);
    }
}
