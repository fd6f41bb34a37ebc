//! SIGINT/SIGTERM during a sequence: exit at once, unless a frame is being written, in
//! which case the write finishes (temp file renamed) and the run stops right after.
//! So an interrupted run (Ctrl-C, Slurm's SIGTERM at the time limit) never leaves a
//! temp file behind. SIGKILL cannot be caught: a temp file it leaves is removed by the
//! next run (see `remove_stale_temps`).

use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};

static WRITING: AtomicBool = AtomicBool::new(false);
static STOP: AtomicI32 = AtomicI32::new(0);

#[cfg(unix)]
mod sys {
    unsafe extern "C" {
        pub fn signal(signum: i32, handler: extern "C" fn(i32)) -> usize;
        pub fn _exit(code: i32) -> !;
    }
    pub const SIGINT: i32 = 2;
    pub const SIGTERM: i32 = 15;
}

#[cfg(unix)]
extern "C" fn on_signal(sig: i32) {
    if WRITING.load(Ordering::SeqCst) {
        STOP.store(sig, Ordering::SeqCst);
    } else {
        // SAFETY: _exit is async-signal-safe.
        unsafe { sys::_exit(128 + sig) }
    }
}

/// Installs the handlers (once per process).
pub fn install() {
    #[cfg(unix)]
    // SAFETY: the handler only touches atomics and calls _exit.
    unsafe {
        sys::signal(sys::SIGINT, on_signal);
        sys::signal(sys::SIGTERM, on_signal);
    }
}

/// Runs `f` (a frame's writes) with signals deferred; returns the signal that arrived
/// meanwhile, if any (the caller then stops).
pub fn writing<R>(f: impl FnOnce() -> R) -> (R, Option<i32>) {
    WRITING.store(true, Ordering::SeqCst);
    let r = f();
    WRITING.store(false, Ordering::SeqCst);
    let sig = STOP.swap(0, Ordering::SeqCst);
    (r, (sig != 0).then_some(sig))
}
