//! SIGINT/SIGTERM during a sequence: exit at once, unless a frame is being written, in
//! which case the write finishes (temp file renamed) and the run stops right after.
//! So an interrupted run (Ctrl-C, Slurm's SIGTERM at the time limit) never leaves a
//! temp file behind. SIGKILL cannot be caught: a temp file it leaves is removed by the
//! next run (see `remove_stale_temps`).
//!
//! The handlers are signal-hook's: for each signal, a conditional `_exit(128 + signal)`
//! armed while no frame is being written, then the recording of the signal's number
//! (which only matters while the exit is disarmed).

use signal_hook::consts::{SIGINT, SIGTERM};
use signal_hook::flag;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock};

/// The state the handlers share with [`writing`].
struct Handlers {
    /// No frame is being written: a signal exits at once.
    idle: Arc<AtomicBool>,
    /// The last signal that arrived while a frame was being written (0: none).
    stop: Arc<AtomicUsize>,
}

static HANDLERS: OnceLock<Result<Handlers, String>> = OnceLock::new();

/// Registers the SIGINT and SIGTERM actions (once per process: later calls return the
/// first one's outcome), or returns why a registration failed.
pub fn install() -> Result<(), String> {
    match HANDLERS.get_or_init(register) {
        Ok(_) => Ok(()),
        Err(e) => Err(e.clone()),
    }
}

/// The registration behind [`install`].
fn register() -> Result<Handlers, String> {
    let h = Handlers {
        idle: Arc::new(AtomicBool::new(true)),
        stop: Arc::new(AtomicUsize::new(0)),
    };
    for sig in [SIGINT, SIGTERM] {
        // The exit is registered first, so it runs before the signal is recorded.
        flag::register_conditional_shutdown(sig, 128 + sig, Arc::clone(&h.idle))
            .and_then(|_| flag::register_usize(sig, Arc::clone(&h.stop), sig as usize))
            .map_err(|e| format!("cannot handle signal {sig}: {e}"))?;
    }
    Ok(h)
}

/// Runs `f` (a frame's writes) with signals deferred; returns the signal that arrived
/// meanwhile, if any (the caller then stops).
pub fn writing<R>(f: impl FnOnce() -> R) -> (R, Option<i32>) {
    let Some(Ok(h)) = HANDLERS.get() else {
        return (f(), None);
    };
    h.idle.store(false, Ordering::SeqCst);
    let r = f();
    h.idle.store(true, Ordering::SeqCst);
    let sig = h.stop.swap(0, Ordering::SeqCst);
    (r, (sig != 0).then_some(sig as i32))
}
