//! SIGINT and SIGTERM stop a run cleanly: the handler sets the library's cancellation token
//! (one atomic store, safe in a signal handler), the run stops at its next chunk of work, the
//! output folder's temporary files are removed as the error unwinds, and the process exits
//! 128 + the signal's number (130, 143).

use kinfault::control::CancelToken;
use std::sync::atomic::{AtomicI32, Ordering};
use std::sync::OnceLock;

static TOKEN: OnceLock<CancelToken> = OnceLock::new();
static SIGNAL: AtomicI32 = AtomicI32::new(0);

/// The token the signal handlers cancel (the handlers are installed on first use).
pub fn cancel_token() -> CancelToken {
    TOKEN
        .get_or_init(|| {
            #[cfg(unix)]
            // SAFETY: `on_signal` only stores atomics and reads the initialised OnceLock.
            unsafe {
                libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
                libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
            }
            CancelToken::new()
        })
        .clone()
}

#[cfg(unix)]
extern "C" fn on_signal(sig: libc::c_int) {
    SIGNAL.store(sig, Ordering::SeqCst);
    if let Some(t) = TOKEN.get() {
        t.cancel();
    }
}

/// The exit code of a run stopped by a signal: 128 + its number.
pub fn exit_code() -> u8 {
    let sig = SIGNAL.load(Ordering::SeqCst);
    if sig > 0 {
        (128 + sig).min(255) as u8
    } else {
        130
    }
}
