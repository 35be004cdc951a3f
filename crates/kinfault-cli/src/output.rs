//! Printing helpers: numbers, JSON lines, notes, and the progress on stderr.

use kinfault::control::{self, Event};
use kinfault::error::{Error, Result};
use std::any::Any;
use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// `println!` that returns a failed write (a full disk behind `>`) as an error naming stdout,
/// where `println!` would panic.
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout(), $($arg)*).map_err($crate::output::stdout_error)
    }};
}
pub(crate) use outln;

/// A failed write to stdout.
pub fn stdout_error(e: std::io::Error) -> Error {
    Error::Write { path: "stdout".into(), source: e }
}

/// Prints a JSON value on one line to stdout.
pub fn print_json<T: serde::Serialize>(value: &T) -> Result<()> {
    let text = serde_json::to_string(value).map_err(|e| Error::encoding("the JSON output", e))?;
    let mut out = std::io::stdout().lock();
    writeln!(out, "{text}").and_then(|_| out.flush()).map_err(stdout_error)
}

/// Formats a number with 6 decimals (trailing zeros dropped), `inf` for infinity, `0` for ±0.
pub fn num(v: f64) -> String {
    if v == 0.0 {
        // −0 (a rounded −1e-17°, say) reads as 0.
        "0".into()
    } else if v.is_infinite() {
        "inf".into()
    } else if v.abs() >= 1e-3 && v.abs() < 1e6 {
        format!("{:.6}", v).trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:.5e}")
    }
}

static QUIET: AtomicBool = AtomicBool::new(false);

/// `--quiet`: no progress and no notes on stderr (warnings and errors still).
pub fn set_quiet(quiet: bool) {
    QUIET.store(quiet, Ordering::Relaxed);
}

fn quiet() -> bool {
    QUIET.load(Ordering::Relaxed)
}

/// A `note: …` line on stderr, unless `--quiet`.
pub fn note(text: impl std::fmt::Display) {
    if !quiet() {
        eprintln!("note: {text}");
    }
}

/// Runs longer than this are announced before they start, seconds.
const ANNOUNCE_ABOVE: f64 = 180.0;

/// Before a long run (over 3 minutes by [`kinfault::estimate`]), says how long it will take
/// on stderr; nothing with `--quiet` or `--json`.
pub fn announce(work: kinfault::estimate::Work, json: bool) {
    let seconds = work.seconds(threads());
    if !json && seconds > ANNOUNCE_ABOVE {
        let took = if seconds < 5400.0 { format!("{:.0} min", seconds / 60.0) } else { format!("{:.1} h", seconds / 3600.0) };
        note(format!("this run will take about {took} ({:.1e} configuration evaluations)", work.evaluations));
    }
}

/// The library's worker threads (rayon's global pool sizes itself so).
pub fn threads() -> usize {
    std::env::var("RAYON_NUM_THREADS")
        .ok()
        .and_then(|v| v.parse::<usize>().ok())
        .filter(|&n| n > 0)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

type OnFinished = Box<dyn Fn(&Progress, &dyn Any) + Send + Sync>;

/// Progress on stderr at the grain of the work: a line with the phase (and, for `paper`, its
/// number) and the step, then one bar per kind of counted work the library reports — the
/// failure-tolerance map's states, a sweep's lock angles — each with its position and ETA.
/// Drawn only on a terminal, once the run has taken a second, never with `--quiet` or
/// `--json`.
///
/// `MultiProgress` rather than one bar with a composed message: the map's states and the
/// current sweep's angles move at their own pace, and each needs its own position, length and
/// ETA (indicatif estimates one per bar); the phase line needs none.
pub struct Progress {
    multi: indicatif::MultiProgress,
    line: indicatif::ProgressBar,
    /// One bar per unit (`"states"`, `"angles"`), in the order they first report.
    bars: Mutex<Vec<(&'static str, indicatif::ProgressBar)>>,
    /// The phase last heard and its number.
    phase: Mutex<(String, usize)>,
    /// Phases of the run, when known (`paper`).
    phases: Option<usize>,
    started: Instant,
    /// Drawn at all (a terminal, not `--quiet`, not `--json`).
    draws: bool,
    on_finished: Option<OnFinished>,
    /// The first failed write of [`Progress::println`] (a full disk behind stdout), returned by
    /// [`Progress::finish`]: lines are printed from the library's callbacks, which cannot fail.
    write_error: Mutex<Option<std::io::Error>>,
}

impl Progress {
    /// Progress of `what`; `show` is false in `--json` mode.
    pub fn new(what: &str, show: bool) -> Arc<Progress> {
        Progress::build(what, show, None, None)
    }

    /// Progress of a run of `phases` phases, which calls `on_finished` with each result the
    /// library reports as known (whether or not the progress is drawn).
    pub fn with_results(
        what: &str,
        show: bool,
        phases: usize,
        on_finished: Option<impl Fn(&Progress, &dyn Any) + Send + Sync + 'static>,
    ) -> Arc<Progress> {
        Progress::build(what, show, Some(phases), on_finished.map(|f| Box::new(f) as OnFinished))
    }

    fn build(what: &str, show: bool, phases: Option<usize>, on_finished: Option<OnFinished>) -> Arc<Progress> {
        let multi = indicatif::MultiProgress::with_draw_target(indicatif::ProgressDrawTarget::hidden());
        let line = multi.add(indicatif::ProgressBar::new_spinner());
        line.set_style(indicatif::ProgressStyle::with_template("{msg} ({elapsed})").expect("valid template"));
        line.set_message(what.to_string());
        Arc::new(Progress {
            multi,
            line,
            bars: Mutex::new(Vec::new()),
            phase: Mutex::new((String::new(), 0)),
            phases,
            started: Instant::now(),
            draws: show && !quiet() && std::io::IsTerminal::is_terminal(&std::io::stderr()),
            on_finished,
            write_error: Mutex::new(None),
        })
    }

    /// The library's sink: the default (silent, free) one when nothing is drawn and no
    /// result is waited for.
    pub fn sink(self: &Arc<Self>) -> control::Progress {
        if !self.draws && self.on_finished.is_none() {
            return control::Progress::default();
        }
        let me = self.clone();
        control::Progress::with_events(move |phase, e| me.hear(phase, e))
    }

    fn hear(&self, phase: &str, e: &Event) {
        if let Event::Finished(result) = e {
            if let Some(f) = &self.on_finished {
                f(self, *result);
            }
        }
        if !self.draws {
            return;
        }
        self.wake();
        let mut last = self.phase.lock().expect("progress lock");
        if !phase.is_empty() && last.0 != phase {
            *last = (phase.to_string(), last.1 + 1);
        }
        let prefix = match (self.phases, last.1) {
            (Some(n), k) if k > 0 => format!("phase {k}/{n} {phase}"),
            _ => phase.to_string(),
        };
        match e {
            Event::Step(step) if prefix.is_empty() => self.line.set_message(step.to_string()),
            Event::Step(step) => self.line.set_message(format!("{prefix}: {step}")),
            Event::Work { unit, done, total } => {
                if !prefix.is_empty() && !self.line.message().starts_with(&prefix) {
                    self.line.set_message(prefix);
                }
                self.work(unit, *done, *total);
            }
            _ => {}
        }
    }

    fn work(&self, unit: &'static str, done: u64, total: u64) {
        let mut bars = self.bars.lock().expect("progress lock");
        let bar = match bars.iter().find(|(u, _)| *u == unit) {
            Some((_, b)) => b.clone(),
            None => {
                let b = self.multi.add(indicatif::ProgressBar::new(total));
                b.set_style(
                    indicatif::ProgressStyle::with_template("  {prefix:>6} [{bar:30}] {pos}/{len}  eta {eta}")
                        .expect("valid template")
                        .progress_chars("=> "),
                );
                b.set_prefix(unit);
                bars.push((unit, b.clone()));
                b
            }
        };
        if done == 0 {
            // A new piece of work: its own length, and an ETA of its own pace.
            bar.reset();
            bar.set_length(total);
        }
        bar.set_position(done);
    }

    /// Starts drawing once the run has taken a second (on a terminal, not `--quiet`).
    fn wake(&self) {
        if self.draws && self.multi.is_hidden() && self.started.elapsed().as_secs_f64() > 1.0 {
            self.multi.set_draw_target(indicatif::ProgressDrawTarget::stderr());
        }
    }

    /// Prints a line on stdout above the progress; a failed write is kept for [`Progress::finish`].
    pub fn println(&self, text: &str) {
        let mut error = self.write_error.lock().expect("progress lock");
        if error.is_none() {
            *error = self.multi.suspend(|| outln!("{text}")).err().and_then(|e| match e {
                Error::Write { source, .. } => Some(source),
                _ => None,
            });
        }
    }

    /// Clears the bars; the first line [`Progress::println`] could not write is the error.
    pub fn finish(&self) -> Result<()> {
        for (_, b) in self.bars.lock().expect("progress lock").iter() {
            b.finish_and_clear();
        }
        self.line.finish_and_clear();
        self.write_error.lock().expect("progress lock").take().map_or(Ok(()), |e| Err(stdout_error(e)))
    }
}
