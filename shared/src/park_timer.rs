//! A wake-up at an exact time that a WaitSet can wait on beside its inputs: a `timerfd`.
//!
//! iceoryx2's WaitSet times its waits with `epoll_wait`, whose timeout is whole milliseconds
//! (it rounds up): a loop that must wake 150 µs before its input is due cannot park with it.
//! A timerfd on the same clock as the samples' stamps wakes the WaitSet to the nanosecond
//! (within the thread's timer slack), and an input that comes earlier still wakes it first.

use iceoryx2::prelude::{FileDescriptor, FileDescriptorBased, SynchronousMultiplexing};

/// A one-shot `timerfd` on `CLOCK_MONOTONIC`, attachable to a WaitSet, that wakes it at an exact
/// nanosecond.
#[derive(Debug)]
pub struct ParkTimer {
    fd: FileDescriptor,
}

impl FileDescriptorBased for ParkTimer {
    fn file_descriptor(&self) -> &FileDescriptor {
        &self.fd
    }
}

impl SynchronousMultiplexing for ParkTimer {}

impl ParkTimer {
    /// A disarmed, non-blocking timer; an error if the system refuses one.
    pub fn new() -> Result<Self, String> {
        // SAFETY: timerfd_create takes a clock id and flags and returns a new descriptor or -1.
        let raw = unsafe {
            libc::timerfd_create(
                libc::CLOCK_MONOTONIC,
                libc::TFD_NONBLOCK | libc::TFD_CLOEXEC,
            )
        };
        if raw < 0 {
            return Err(format!(
                "cannot create a timer: {}",
                std::io::Error::last_os_error()
            ));
        }
        FileDescriptor::new(raw)
            .map(|fd| ParkTimer { fd })
            .ok_or_else(|| "the timer's descriptor is invalid".to_string())
    }

    /// Fires once at `at_ns` of `CLOCK_MONOTONIC` (at once if that has passed); replaces any
    /// earlier time set and clears an expiry not yet consumed.
    pub fn fire_at(&self, at_ns: u64) -> Result<(), String> {
        self.consume();
        let spec = libc::itimerspec {
            it_interval: libc::timespec {
                tv_sec: 0,
                tv_nsec: 0,
            },
            // A zero it_value would disarm the timer: a time in the past is 1 ns.
            it_value: libc::timespec {
                tv_sec: (at_ns / 1_000_000_000) as libc::time_t,
                tv_nsec: (at_ns % 1_000_000_000).max(1) as libc::c_long,
            },
        };
        // SAFETY: the descriptor is a timerfd this value owns; `spec` is a valid itimerspec
        // and the old value may be null.
        let r = unsafe {
            libc::timerfd_settime(
                self.raw(),
                libc::TFD_TIMER_ABSTIME,
                &spec,
                std::ptr::null_mut(),
            )
        };
        if r != 0 {
            return Err(format!(
                "cannot set a timer: {}",
                std::io::Error::last_os_error()
            ));
        }
        Ok(())
    }

    /// Reads a pending expiry, so that the descriptor is no longer readable.
    pub fn consume(&self) {
        let mut expirations = 0u64;
        // SAFETY: reading 8 bytes from a non-blocking timerfd into a u64; EAGAIN when none.
        unsafe {
            libc::read(
                self.raw(),
                (&mut expirations as *mut u64).cast(),
                std::mem::size_of::<u64>(),
            )
        };
    }

    fn raw(&self) -> i32 {
        // SAFETY: the value is used only for system calls while `self` owns the descriptor.
        unsafe { self.fd.native_handle() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clock::monotonic_ns;

    fn readable(t: &ParkTimer, timeout_ms: i32) -> bool {
        let mut p = libc::pollfd {
            fd: t.raw(),
            events: libc::POLLIN,
            revents: 0,
        };
        // SAFETY: one valid pollfd.
        unsafe { libc::poll(&mut p, 1, timeout_ms) == 1 }
    }

    #[test]
    fn fires_at_the_time_set_not_before() {
        let t = ParkTimer::new().unwrap();
        let at = monotonic_ns() + 3_000_000;
        t.fire_at(at).unwrap();
        assert!(readable(&t, 1000));
        assert!(monotonic_ns() >= at);
        t.consume();
        assert!(!readable(&t, 0));
    }

    #[test]
    fn a_time_past_fires_at_once_and_a_new_time_replaces_the_old() {
        let t = ParkTimer::new().unwrap();
        t.fire_at(1).unwrap();
        assert!(readable(&t, 100));
        t.fire_at(monotonic_ns() + 60_000_000_000).unwrap();
        assert!(!readable(&t, 20));
    }
}
