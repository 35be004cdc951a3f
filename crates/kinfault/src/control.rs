//! Talking to a long computation from outside: a progress sink it reports to (steps, counted
//! work such as a sweep's lock angles, results as they are known), and a
//! cancellation token it checks between chunks of work (a sweep's block of lock angles, a
//! joint of a prevention pass, a state of the failure-tolerance map), so that a signal handler
//! or a Python `KeyboardInterrupt` can stop it without killing the process.

use crate::error::{Error, Result};
use std::any::Any;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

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

type Sink = dyn Fn(&str, &Event) + Send + Sync;

/// What a computation tells its [`Progress`] sink, under the sink's phase.
#[derive(Clone, Copy, Debug)]
#[non_exhaustive]
pub enum Event<'a> {
    /// What the phase is doing now, e.g. `pass 2: J4`.
    Step(&'a str),
    /// `done` of the `total` units of one piece of work are finished: the lock angles of a
    /// sweep (`unit` = `"angles"`, reported per block of angles), the coping steps of the
    /// failure-tolerance map (`"states"`). Each piece starts with `done = 0`; after that `done`
    /// only grows, up to `total`.
    Work {
        /// What is counted, plural: `"angles"`, `"states"`.
        unit: &'static str,
        /// Units finished.
        done: u64,
        /// Units in the piece.
        total: u64,
    },
    /// A result of the phase is known before the whole computation ends (a case of the
    /// paper's study, say), for a caller that shows results as they come: `downcast_ref` it
    /// to the type the computation documents.
    Finished(&'a dyn Any),
}

/// Where a computation says what it is doing: steps such as `("Fig. 8: ckpi:0.006, release",
/// "pass 2: J4")`, counted work (a sweep's lock angles) and finished results, as [`Event`]s.
/// The default sink says nothing and costs nothing: no event is built for it. Reporting
/// never changes a result.
#[derive(Clone, Default)]
pub struct Progress {
    sink: Option<Arc<Sink>>,
    phase: Arc<str>,
    /// Whether [`Progress::step`] reaches the sink ([`Progress::without_steps`]).
    quiet_steps: bool,
}

impl Progress {
    /// A sink that calls `f(phase, step)` for each step (and ignores the other events).
    pub fn new(f: impl Fn(&str, &str) + Send + Sync + 'static) -> Self {
        Progress::with_events(move |phase, e| {
            if let Event::Step(step) = e {
                f(phase, step)
            }
        })
    }

    /// A sink that calls `f(phase, event)` for every event. `f` may be called from several
    /// threads, though never at once by one [`Counter`].
    pub fn with_events(f: impl Fn(&str, &Event) + Send + Sync + 'static) -> Self {
        Progress { sink: Some(Arc::new(f)), phase: Arc::from(""), quiet_steps: false }
    }

    /// The same sink, reporting under `phase`.
    pub fn phase(&self, phase: &str) -> Progress {
        Progress { phase: Arc::from(phase), ..self.clone() }
    }

    /// The same sink and phase, without the steps (counted work and results still reach it):
    /// for the inner computations of a phase that reports its own steps.
    pub fn without_steps(&self) -> Progress {
        Progress { quiet_steps: true, ..self.clone() }
    }

    /// Whether nothing listens (the default sink).
    pub fn is_silent(&self) -> bool {
        self.sink.is_none()
    }

    fn emit(&self, e: &Event) {
        if let Some(f) = &self.sink {
            f(&self.phase, e);
        }
    }

    /// Reports `step` of the current phase.
    pub fn step(&self, step: &str) {
        if !self.quiet_steps {
            self.emit(&Event::Step(step));
        }
    }

    /// Reports a result of the current phase as soon as it is known.
    pub fn finished(&self, result: &dyn Any) {
        self.emit(&Event::Finished(result));
    }

    /// Starts a piece of `total` units of `unit` (reported at once, as `done = 0`); the
    /// returned counter reports each [`Counter::add`].
    pub fn counter(&self, unit: &'static str, total: u64) -> Counter {
        let c = Counter { progress: self.sink.as_ref().map(|_| self.clone()), unit, total, done: Mutex::new(0) };
        c.add(0);
        c
    }
}

impl std::fmt::Debug for Progress {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Progress").field("phase", &self.phase).field("sink", &self.sink.is_some()).finish()
    }
}

/// Counted work of one piece ([`Progress::counter`]): shared by the threads that do it
/// (`Sync`); each [`Counter::add`] reports the new total done, in increasing order whatever
/// the threads. With the default sink it does nothing.
#[derive(Debug)]
pub struct Counter {
    /// `None` for the default sink.
    progress: Option<Progress>,
    unit: &'static str,
    total: u64,
    /// Held while reporting, so that reports leave in the order of their counts.
    done: Mutex<u64>,
}

impl Counter {
    /// `n` more units are done.
    pub fn add(&self, n: u64) {
        let Some(p) = &self.progress else { return };
        let mut done = self.done.lock().unwrap_or_else(|e| e.into_inner());
        *done += n;
        p.emit(&Event::Work { unit: self.unit, done: *done, total: self.total });
    }

    /// Units in the piece.
    pub fn total(&self) -> u64 {
        self.total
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

    /// Every event, as `phase/what`.
    fn recorder() -> (Progress, Arc<Mutex<Vec<String>>>) {
        let seen = Arc::new(Mutex::new(Vec::new()));
        let s = seen.clone();
        let p = Progress::with_events(move |phase, e| {
            let what = match e {
                Event::Step(step) => format!("step {step}"),
                Event::Work { unit, done, total } => format!("{done}/{total} {unit}"),
                Event::Finished(r) => format!("finished {:?}", r.downcast_ref::<u32>()),
            };
            s.lock().unwrap().push(format!("{phase}/{what}"));
        });
        (p, seen)
    }

    #[test]
    fn events_carry_their_phase_and_steps_can_be_left_out() {
        let (p, seen) = recorder();
        let p = p.phase("map");
        p.step("J1");
        p.without_steps().step("hidden");
        let c = p.without_steps().counter("angles", 3);
        c.add(2);
        c.add(1);
        p.finished(&7u32);
        Progress::new(|_, _| panic!("a step sink hears only steps")).counter("angles", 2).add(2);
        let expected = ["map/step J1", "map/0/3 angles", "map/2/3 angles", "map/3/3 angles", "map/finished Some(7)"];
        assert_eq!(*seen.lock().unwrap(), expected);
    }

    /// Many threads adding at once: every unit is counted once, and the reports arrive in
    /// increasing order, ending at the total.
    #[test]
    fn a_counter_shared_by_many_threads_counts_every_unit_once_in_order() {
        let (p, seen) = recorder();
        let total = 64 * 500;
        let c = p.counter("units", total);
        std::thread::scope(|scope| {
            for _ in 0..64 {
                scope.spawn(|| (0..500).for_each(|_| c.add(1)));
            }
        });
        use rayon::prelude::*;
        let c2 = p.counter("units", 10_000);
        (0..10_000).into_par_iter().for_each(|_| c2.add(1));
        let seen = seen.lock().unwrap();
        let done: Vec<u64> = seen.iter().map(|s| s.split('/').nth(1).unwrap().parse().unwrap()).collect();
        let (first, second) = done.split_at(total as usize + 1);
        for (run, n) in [(first, total), (second, 10_000)] {
            assert_eq!(run.len() as u64, n + 1);
            assert!(run.windows(2).all(|w| w[1] == w[0] + 1), "reports in order, one per unit");
            assert_eq!(*run.last().unwrap(), n);
        }
    }

    #[test]
    fn the_default_sink_hears_nothing_and_counts_nothing() {
        let p = Progress::default();
        assert!(p.is_silent());
        let c = p.phase("x").counter("angles", 5);
        c.add(5);
        assert_eq!(c.total(), 5);
        assert!(c.progress.is_none());
    }
}
