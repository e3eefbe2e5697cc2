//! Standard output that may go away: `oats start | head -2` closes the pipe after two lines,
//! and a mission must not die of it (Rust's `println!` panics on a closed stdout). Once a
//! write fails, further lines are dropped; the mission, its log and its summary carry on.

use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};

static CLOSED: AtomicBool = AtomicBool::new(false);

/// Writes one line to standard output, unless it has been closed.
pub fn line(args: std::fmt::Arguments<'_>) {
    if CLOSED.load(Ordering::Relaxed) {
        return;
    }
    let mut out = std::io::stdout().lock();
    if out
        .write_fmt(args)
        .and_then(|_| out.write_all(b"\n"))
        .and_then(|_| out.flush())
        .is_err()
    {
        CLOSED.store(true, Ordering::Relaxed);
    }
}

/// `println!` that survives a closed standard output.
#[macro_export]
macro_rules! say {
    ($($arg:tt)*) => { $crate::sys::out::line(format_args!($($arg)*)) };
}
