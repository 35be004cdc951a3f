//! What a study's results record about how and where it ran and the library cannot know:
//! the command line, the binary's version and revision, the start time (UTC) and the
//! machine (CPU model, cores, threads, OS; no host name).

use kinfault::paper::{Invocation, Machine};
use std::time::{SystemTime, UNIX_EPOCH};

/// The binary's version and git revision, as `--version` prints them.
pub const VERSION: &str = concat!(env!("CARGO_PKG_VERSION"), " (", env!("KINFAULT_GIT_REVISION"), ")");

/// The record of this process, started at `started`.
pub fn invocation(started: SystemTime) -> Invocation {
    let words: Vec<String> = std::env::args().skip(1).map(|w| quote(&w)).collect();
    let command_line = std::iter::once("kinfault".to_string()).chain(words).collect::<Vec<_>>().join(" ");
    Invocation { command_line, version: VERSION.to_string(), started_utc: iso8601(started), machine: machine() }
}

/// A word as a POSIX shell would need it written.
fn quote(w: &str) -> String {
    let plain = !w.is_empty() && w.chars().all(|c| c.is_ascii_alphanumeric() || "-_./:=,+@%^".contains(c));
    if plain {
        w.to_string()
    } else {
        format!("'{}'", w.replace('\'', "'\\''"))
    }
}

/// `2025-01-31T12:34:56Z`: the time in UTC, to the second.
pub fn iso8601(t: SystemTime) -> String {
    let secs = t.duration_since(UNIX_EPOCH).map(|d| d.as_secs() as i64).unwrap_or(0);
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let (y, m, d) = civil_from_days(days);
    format!("{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z", rem / 3600, rem % 3600 / 60, rem % 60)
}

/// The proleptic Gregorian date of a day count from 1970-01-01 (H. Hinnant's algorithm).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (yoe + era * 400 + (m <= 2) as i64, m, d)
}

fn machine() -> Machine {
    let cpuinfo = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let (cpu, cores) = parse_cpuinfo(&cpuinfo);
    let os_release = std::fs::read_to_string("/etc/os-release").unwrap_or_default();
    let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease").ok().map(|k| k.trim().to_string()).filter(|k| !k.is_empty());
    Machine {
        cpu,
        cores,
        hardware_threads: std::thread::available_parallelism().ok().map(|n| n.get()),
        os: os_name(&os_release, std::env::consts::OS, kernel.as_deref()),
        arch: std::env::consts::ARCH.to_string(),
    }
}

/// The CPU model and the number of physical cores (distinct `physical id`/`core id` pairs;
/// processors when the file gives no core ids) of a `/proc/cpuinfo`.
fn parse_cpuinfo(text: &str) -> (Option<String>, Option<usize>) {
    let field = |line: &str, name: &str| {
        line.split_once(':').filter(|(k, _)| k.trim() == name).map(|(_, v)| v.split_whitespace().collect::<Vec<_>>().join(" "))
    };
    let cpu = text.lines().find_map(|l| field(l, "model name")).filter(|s| !s.is_empty());
    let mut pairs = std::collections::BTreeSet::new();
    let mut processors = 0;
    for block in text.split("\n\n").filter(|b| !b.trim().is_empty()) {
        processors += block.lines().any(|l| field(l, "processor").is_some()) as usize;
        let physical = block.lines().find_map(|l| field(l, "physical id"));
        if let Some(core) = block.lines().find_map(|l| field(l, "core id")) {
            pairs.insert((physical, core));
        }
    }
    let cores = if !pairs.is_empty() { Some(pairs.len()) } else { (processors > 0).then_some(processors) };
    (cpu, cores)
}

/// `Ubuntu 24.04 LTS, Linux 6.8.0`: the distribution's `PRETTY_NAME` (else the OS family) and
/// the kernel release.
fn os_name(os_release: &str, family: &str, kernel: Option<&str>) -> String {
    let pretty = os_release.lines().find_map(|l| l.strip_prefix("PRETTY_NAME=")).map(|v| v.trim().trim_matches('"').to_string());
    let kernel = kernel.map(|k| format!("{} {k}", if family == "linux" { "Linux" } else { family }));
    match (pretty.filter(|p| !p.is_empty()), kernel) {
        (Some(p), Some(k)) => format!("{p}, {k}"),
        (Some(p), None) => p,
        (None, Some(k)) => k,
        (None, None) => family.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn dates_are_iso_8601_utc() {
        assert_eq!(iso8601(UNIX_EPOCH), "1970-01-01T00:00:00Z");
        assert_eq!(iso8601(UNIX_EPOCH + Duration::from_secs(951_782_400)), "2000-02-29T00:00:00Z");
        assert_eq!(iso8601(UNIX_EPOCH + Duration::from_secs(1_738_326_896)), "2025-01-31T12:34:56Z");
    }

    #[test]
    fn words_are_quoted_for_a_shell() {
        assert_eq!(quote("--out"), "--out");
        assert_eq!(quote("/tmp/a b"), "'/tmp/a b'");
        assert_eq!(quote("it's"), "'it'\\''s'");
        assert_eq!(quote(""), "''");
    }

    #[test]
    fn cpuinfo_gives_the_model_and_the_cores() {
        let block = |p: usize, core: usize| {
            format!("processor\t: {p}\nmodel name\t: Intel(R)  Xeon(R) CPU @ 2.20GHz\nphysical id\t: 0\ncore id\t\t: {core}\n")
        };
        let text = [block(0, 0), block(1, 0), block(2, 1), block(3, 1)].join("\n");
        assert_eq!(parse_cpuinfo(&text), (Some("Intel(R) Xeon(R) CPU @ 2.20GHz".into()), Some(2)));
        assert_eq!(parse_cpuinfo("processor : 0\n\nprocessor : 1\n"), (None, Some(2)));
        assert_eq!(parse_cpuinfo(""), (None, None));
        assert_eq!(os_name("NAME=x\nPRETTY_NAME=\"Ubuntu 24.04 LTS\"\n", "linux", Some("6.8.0")), "Ubuntu 24.04 LTS, Linux 6.8.0");
        assert_eq!(os_name("", "macos", None), "macos");
    }
}
