//! Which cores a process may run on: pinning the mission to one core, moving a watcher off
//! the mission's cores. The one place that talks to `sched_*affinity`.

use crate::sys::exit::Failure;

/// The cores process `pid` (0: this one) may run on.
pub fn allowed(pid: i32) -> Option<Vec<usize>> {
    // SAFETY: a zeroed cpu_set_t is a valid empty set for sched_getaffinity to fill.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(pid, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return None;
        }
        Some(
            (0..online())
                .filter(|c| libc::CPU_ISSET(*c, &set))
                .collect(),
        )
    }
}

/// Restricts this process (and the children it starts afterwards) to `cores`.
pub fn restrict_to(cores: &[usize]) -> Result<(), Failure> {
    // SAFETY: a zeroed cpu_set_t is a valid empty set; CPU_SET writes inside it.
    let failed = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        for c in cores {
            libc::CPU_SET(*c, &mut set);
        }
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0
    };
    if failed {
        return Err(Failure::runtime(format!(
            "cannot run on cores {cores:?}: {}",
            std::io::Error::last_os_error()
        )));
    }
    Ok(())
}

/// The core this process runs on now.
pub fn current() -> Result<usize, Failure> {
    // SAFETY: sched_getcpu has no preconditions.
    let cpu = unsafe { libc::sched_getcpu() };
    usize::try_from(cpu)
        .map_err(|_| Failure::runtime("cannot tell which core this process runs on"))
}

/// Cores online.
pub fn online() -> usize {
    // SAFETY: sysconf has no preconditions.
    unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) }.max(1) as usize
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn this_process_runs_on_a_core_it_is_allowed() {
        let cores = allowed(0).unwrap();
        assert!(!cores.is_empty() && cores.len() <= online());
        assert!(cores.contains(&current().unwrap()));
    }
}
