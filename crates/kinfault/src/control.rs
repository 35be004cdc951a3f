//! Talking to a long computation from outside: a progress sink it reports to, and a
//! cancellation token it checks between chunks of work (a sweep's block of lock angles, a
//! joint of a prevention pass, a state of the failure-tolerance map), so that a signal handler
//! or a Python `KeyboardInterrupt` can stop it without killing the process.

use crate::error::{Error, Result};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// A flag shared by the caller and the computation; once set, the computation returns
/// [`Error::Cancelled`] at its next check. Clones share the flag.
#[derive(Clone, Debug, Default)]
pub struct CancelToken(Arc<AtomicBool>);

impl CancelToken {
    /// A token that nothing has cancelled yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Asks the computation to stop (safe from a signal handler: one atomic store).
    pub fn cancel(&self) {
        self.0.store(true, Ordering::Relaxed);
    }

    /// Whether [`CancelToken::cancel`] has been called.
    pub fn is_cancelled(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }

    /// `Err(Error::Cancelled)` once cancelled: the check a computation makes between chunks.
    pub fn check(&self) -> Result<()> {
        if self.is_cancelled() {
            Err(Error::Cancelled)
        } else {
            Ok(())
        }
    }
}

type Sink = dyn Fn(&str, &str) + Send + Sync;

/// Where a computation says what it is doing: `(phase, step)` pairs such as
/// `("Fig. 8: ckpi:0.006, release", "pass 2: J4")`. The default sink says nothing.
#[derive(Clone, Default)]
pub struct Progress {
    sink: Option<Arc<Sink>>,
    phase: Arc<str>,
}

impl Progress {
    /// A sink that calls `f(phase, step)`.
    pub fn new(f: impl Fn(&str, &str) + Send + Sync + 'static) -> Self {
        Progress { sink: Some(Arc::new(f)), phase: Arc::from("") }
    }

    /// The same sink, reporting under `phase`.
    pub fn phase(&self, phase: &str) -> Progress {
        Progress { sink: self.sink.clone(), phase: Arc::from(phase) }
    }

    /// Reports `step` of the current phase.
    pub fn step(&self, step: &str) {
        if let Some(f) = &self.sink {
            f(&self.phase, step);
        }
    }
}

impl std::fmt::Debug for Progress {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Progress").field("phase", &self.phase).field("sink", &self.sink.is_some()).finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    #[test]
    fn a_cancelled_token_fails_its_check_in_every_clone() {
        let t = CancelToken::new();
        let c = t.clone();
        assert!(c.check().is_ok());
        t.cancel();
        assert!(matches!(c.check(), Err(Error::Cancelled)));
    }

    #[test]
    fn progress_reports_under_its_phase() {
        let seen = Arc::new(Mutex::new(Vec::new()));
        let s = seen.clone();
        let p = Progress::new(move |phase, step| s.lock().unwrap().push(format!("{phase}/{step}")));
        p.phase("limits").step("J2");
        Progress::default().step("nobody hears this");
        assert_eq!(*seen.lock().unwrap(), vec!["limits/J2".to_string()]);
    }
}
