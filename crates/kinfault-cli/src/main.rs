//! `kinfault`: the command-line front of the kinfault library. Parses arguments, maps them
//! onto the library's settings, prints results and writes files; all science lives in the
//! library.

mod args;
mod commands;
mod output;
mod provenance;
mod signals;

use clap::Parser;
use kinfault::Error;
use std::process::ExitCode;

fn main() -> ExitCode {
    // Behave like other Unix tools when the reader of stdout goes away (`kinfault … | head`).
    #[cfg(unix)]
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = args::Cli::parse();
    match commands::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(Error::Cancelled) => {
            eprintln!("stopped by a signal; nothing was written");
            ExitCode::from(signals::exit_code())
        }
        Err(e) => {
            eprintln!("error: {}", commands::for_the_command_line(e));
            ExitCode::from(2)
        }
    }
}
