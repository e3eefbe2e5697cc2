//! Process shutdown on SIGINT/SIGTERM, as something a WaitSet can wait on.
//!
//! iceoryx2's own signal handling is disabled on every node and WaitSet of the mesh (it would
//! override `ctrlc`, and a process that waited once and then slept survived SIGTERM). Instead
//! `ctrlc` sets a flag and writes one byte into a pipe whose read end every WaitSet watches, so a
//! blocked service wakes at once, whichever thread the kernel delivered the signal to.

use iceoryx2::prelude::{FileDescriptor, FileDescriptorBased, SynchronousMultiplexing};
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::sync::OnceLock;

static REQUESTED: AtomicBool = AtomicBool::new(false);
/// The signal that asked for the shutdown (0: none, or [`request`]).
static SIGNAL: AtomicI32 = AtomicI32::new(0);
static WRITE_END: AtomicI32 = AtomicI32::new(-1);
static READ_END: OnceLock<Result<i32, String>> = OnceLock::new();

/// The read end of the shutdown pipe, attachable to a WaitSet.
#[derive(Debug)]
pub struct ShutdownSignal {
    fd: FileDescriptor,
}

impl FileDescriptorBased for ShutdownSignal {
    fn file_descriptor(&self) -> &FileDescriptor {
        &self.fd
    }
}

impl SynchronousMultiplexing for ShutdownSignal {}

/// Installs the SIGINT/SIGTERM handler once per process and returns a waitable signal.
pub fn install() -> Result<ShutdownSignal, String> {
    let read_end = READ_END
        .get_or_init(|| {
            let mut fds = [0i32; 2];
            // SAFETY: `fds` has room for the two descriptors pipe2 writes.
            if unsafe { libc::pipe2(fds.as_mut_ptr(), libc::O_NONBLOCK | libc::O_CLOEXEC) } != 0 {
                return Err(format!(
                    "cannot create the shutdown pipe: {}",
                    std::io::Error::last_os_error()
                ));
            }
            WRITE_END.store(fds[1], Ordering::SeqCst);
            ctrlc::set_handler(request)
                .map_err(|e| format!("cannot install signal handler: {e}"))?;
            restart_interrupted_calls()?;
            Ok(fds[0])
        })
        .clone()?;
    FileDescriptor::non_owning_new(read_end)
        .map(|fd| ShutdownSignal { fd })
        .ok_or_else(|| "shutdown pipe descriptor is invalid".to_string())
}

/// `ctrlc`'s own handler (it wakes ctrlc's thread, which calls [`request`]).
static CTRLC_HANDLER: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
static CTRLC_SIGINFO: AtomicBool = AtomicBool::new(false);

/// The signal handler: the request is set in the handler itself — `ctrlc` sets it from its
/// own thread, which a loaded machine may run only after a short mission has ended (seen: a
/// Ctrl-C at 0 ms lost, the mission flown to its end) — then `ctrlc`'s handler runs as before.
/// Only async-signal-safe work: an atomic store and write(2).
extern "C" fn on_signal(sig: libc::c_int, info: *mut libc::siginfo_t, ctx: *mut libc::c_void) {
    let _ = SIGNAL.compare_exchange(0, sig, Ordering::SeqCst, Ordering::SeqCst);
    REQUESTED.store(true, Ordering::SeqCst);
    let fd = WRITE_END.load(Ordering::SeqCst);
    if fd >= 0 {
        let byte = 1u8;
        // SAFETY: one byte from a valid buffer; a full pipe already wakes the readers.
        unsafe { libc::write(fd, (&byte as *const u8).cast(), 1) };
    }
    let h = CTRLC_HANDLER.load(Ordering::SeqCst);
    if h == libc::SIG_DFL || h == libc::SIG_IGN {
        return;
    }
    // SAFETY: `h` is the handler ctrlc installed for this signal, of the kind its flags say.
    unsafe {
        if CTRLC_SIGINFO.load(Ordering::SeqCst) {
            let f: extern "C" fn(libc::c_int, *mut libc::siginfo_t, *mut libc::c_void) =
                std::mem::transmute(h);
            f(sig, info, ctx);
        } else {
            let f: extern "C" fn(libc::c_int) = std::mem::transmute(h);
            f(sig);
        }
    }
}

/// Puts [`on_signal`] in front of the handlers `ctrlc` installed, with SA_RESTART (ctrlc
/// installs them without): a signal that comes while iceoryx2 creates a port must not fail the
/// creation with EINTR (seen: a Ctrl-C 5 ms into a mission failed "create listener …
/// ResourceCreationFailed").
fn restart_interrupted_calls() -> Result<(), String> {
    for sig in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: reading the process's own disposition of `sig` and installing ours with the
        // same mask, with valid pointers to a zeroed then filled sigaction.
        let ok = unsafe {
            let mut action: libc::sigaction = std::mem::zeroed();
            libc::sigaction(sig, std::ptr::null(), &mut action) == 0 && {
                CTRLC_HANDLER.store(action.sa_sigaction, Ordering::SeqCst);
                CTRLC_SIGINFO.store(action.sa_flags & libc::SA_SIGINFO != 0, Ordering::SeqCst);
                action.sa_sigaction = on_signal as *const () as usize;
                action.sa_flags |= libc::SA_RESTART | libc::SA_SIGINFO;
                libc::sigaction(sig, &action, std::ptr::null_mut()) == 0
            }
        };
        if !ok {
            return Err(format!(
                "cannot set SA_RESTART on signal {sig}: {}",
                std::io::Error::last_os_error()
            ));
        }
    }
    Ok(())
}

/// Asks the process to shut down, as a signal would.
pub fn request() {
    REQUESTED.store(true, Ordering::SeqCst);
    let fd = WRITE_END.load(Ordering::SeqCst);
    if fd >= 0 {
        let byte = 1u8;
        // SAFETY: writing one byte from a valid buffer; a full pipe already wakes the readers.
        unsafe { libc::write(fd, (&byte as *const u8).cast(), 1) };
    }
}

/// True once SIGINT or SIGTERM arrived (or [`request`] was called).
pub fn requested() -> bool {
    REQUESTED.load(Ordering::SeqCst)
}

/// The first signal that asked for the shutdown: SIGINT (a Ctrl-C reaches the whole process
/// group) or SIGTERM (a supervisor, or a launcher's death); `None` before one, or after a
/// [`request`] without one.
pub fn signal() -> Option<i32> {
    match SIGNAL.load(Ordering::SeqCst) {
        0 => None,
        s => Some(s),
    }
}
