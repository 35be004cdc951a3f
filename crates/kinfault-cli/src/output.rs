//! Printing helpers and atomic file output.

use kinfault::error::{Error, Result};
use std::io::Write;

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

/// A progress bar on stderr that appears only once a run has taken a second, and never when
/// stderr is not a terminal.
pub struct Progress {
    bar: indicatif::ProgressBar,
    started: std::time::Instant,
}

impl Progress {
    pub fn new(what: &str, total: u64) -> Progress {
        let bar = indicatif::ProgressBar::with_draw_target(Some(total), indicatif::ProgressDrawTarget::hidden());
        bar.set_style(
            indicatif::ProgressStyle::with_template("{msg:>12} [{bar:40}] {pos}/{len} {elapsed}")
                .expect("valid template")
                .progress_chars("=> "),
        );
        bar.set_message(what.to_string());
        Progress { bar, started: std::time::Instant::now() }
    }

    pub fn set_message(&self, what: &str) {
        self.bar.set_message(what.to_string());
    }

    pub fn inc(&self) {
        if self.bar.is_hidden() && self.started.elapsed().as_secs_f64() > 1.0 && std::io::IsTerminal::is_terminal(&std::io::stderr()) {
            self.bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
        }
        self.bar.inc(1);
    }

    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}
