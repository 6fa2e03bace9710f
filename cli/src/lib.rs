//! # hwirl-cli
//!
//! What the two binaries, `hwirl` (host) and `hwirl-fw` (simulated vehicle computer), do
//! the same way at their edges, written once:
//!
//! * exit codes and error output: [`run_main`] (a `main` in one call), [`usage_error`]
//!   (clap's errors: help and version to stdout with status 0, a usage error as one line
//!   on stderr with status 2) and [`is_broken_pipe`] (a closed pipe, as in
//!   `hwirl styles | head -1`, is success, as in ripgrep);
//! * clap value parsers for arguments both binaries take: [`parse_probability`],
//!   [`parse_rate`], [`parse_style`], [`parse_traffic`].
//!
//! A `std` crate for binaries only: the libraries (`hwirl`, the `no_std` `hwirl-core`
//! and the firmware logic of `hwirl-fw`) never depend on it, so their commands stay
//! functions a test can call without a process.
//!
//! ```no_run
//! use std::io::Write;
//! use std::process::ExitCode;
//!
//! #[derive(clap::Parser)]
//! struct Cli {
//!     #[arg(long, value_parser = hwirl_cli::parse_probability)]
//!     noise: f64,
//! }
//!
//! fn main() -> ExitCode {
//!     hwirl_cli::run_main(
//!         <Cli as clap::Parser>::try_parse,
//!         |cli, out| Ok(writeln!(out, "noise {}", cli.noise)?),
//!     )
//! }
//! ```

use std::io::{self, Write};
use std::process::ExitCode;

use hwirl_core::highway::{LaneTraffic, TrafficModel};
use hwirl_core::style::Style;

/// Parse the command line with `parse`, run `run` with stdout, and turn the outcome into
/// the exit status, the same way in every hwirl binary:
///
/// * a parse error goes through [`usage_error`] (status 0 for help and version, 2 for a
///   usage error);
/// * success, and an error caused by a closed stdout ([`is_broken_pipe`]), exit 0 (stdout
///   is flushed before that is decided);
/// * any other error is printed as `error: {e:#}` (the whole context chain on one line)
///   on stderr, status 1.
pub fn run_main<C>(
    parse: impl FnOnce() -> Result<C, clap::Error>,
    run: impl FnOnce(C, &mut dyn Write) -> anyhow::Result<()>,
) -> ExitCode {
    let cli = match parse() {
        Ok(cli) => cli,
        Err(e) => return usage_error(&e),
    };
    let stdout = io::stdout();
    let mut out = stdout.lock();
    let result = run(cli, &mut out).and_then(|()| out.flush().map_err(Into::into));
    match error_line(&result) {
        None => ExitCode::SUCCESS,
        Some(line) => {
            eprintln!("{line}");
            ExitCode::FAILURE
        }
    }
}

/// The line [`run_main`] prints for a command's outcome: `None` for success or a closed
/// pipe, else `error: ` and the error's chain joined by `: ` (as `{e:#}`), each cause
/// once (a cause whose text its context already ends with is not repeated: "Is a
/// directory (os error 21)" once, not twice), and every control character escaped
/// ([`escape`]), since file names and fields in it come from the user.
pub fn error_line(result: &anyhow::Result<()>) -> Option<String> {
    match result {
        Ok(()) => None,
        Err(e) if is_broken_pipe(e) => None,
        Err(e) => {
            let mut line = String::new();
            for cause in e.chain() {
                let text = cause.to_string();
                if line.is_empty() {
                    line = text;
                } else if !line.ends_with(&text) {
                    line.push_str(": ");
                    line.push_str(&text);
                }
            }
            Some(format!("error: {}", escape(&line)))
        }
    }
}

/// `text` with every control character (C0, DEL and C1, newlines and tabs too) shown as
/// `\x1b`, so that a file name or a CSV field echoed in a
/// message cannot move the cursor, clear the terminal or split the line.
///
/// ```
/// assert_eq!(hwirl_cli::escape("a\x1b[2Jb\n"), "a\\x1b[2Jb\\x0a");
/// ```
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        // Control characters (Unicode's Cc) are U+0000..=U+001F and U+007F..=U+009F.
        if c.is_control() {
            out.push_str(&format!("\\x{:02x}", u32::from(c)));
        } else {
            out.push(c);
        }
    }
    out
}

/// A drive length in control steps, `1..=MAX_DRIVE_STEPS` (`hwirl drive --steps`,
/// `hwirl-fw drive --ticks`): the budget both binaries share.
pub fn parse_drive_steps(s: &str) -> Result<u32, String> {
    use hwirl_core::simulator::MAX_DRIVE_STEPS;
    let n: u64 = s
        .parse()
        .map_err(|_| format!("expected a number of steps, found `{}`", escape(s)))?;
    if (1..=u64::from(MAX_DRIVE_STEPS)).contains(&n) {
        Ok(n as u32)
    } else {
        Err(format!(
            "{n} steps is outside 1..={MAX_DRIVE_STEPS} (the limit of a drive)"
        ))
    }
}

/// Help and version go to stdout as clap renders them; a usage error is one line on
/// stderr (clap's message, which names the argument and the problem, then
/// ` (see --help)`), exit status 2.
pub fn usage_error(e: &clap::Error) -> ExitCode {
    match usage_line(e) {
        None => {
            let _ = e.print();
            ExitCode::SUCCESS
        }
        Some(line) => {
            eprintln!("{line}");
            ExitCode::from(2)
        }
    }
}

/// The one line [`usage_error`] prints for `e` on stderr, or `None` for help and version
/// (which clap prints as it renders them): clap's message up to its usage block, joined
/// into one line, then ` (see --help)`.
pub fn usage_line(e: &clap::Error) -> Option<String> {
    use clap::error::ErrorKind;
    match e.kind() {
        ErrorKind::DisplayHelp
        | ErrorKind::DisplayVersion
        | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => None,
        _ => {
            let text = e.render().to_string();
            let message: Vec<&str> = text
                .lines()
                .map(str::trim)
                .take_while(|l| !l.is_empty() && !l.starts_with("Usage:"))
                .collect();
            Some(format!("{} (see --help)", message.join(" ")))
        }
    }
}

/// Whether `e` was caused by a closed pipe (an [`io::ErrorKind::BrokenPipe`] anywhere in
/// its chain): `hwirl styles | head -1` is not an error.
pub fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<io::Error>()
            .is_some_and(|e| e.kind() == io::ErrorKind::BrokenPipe)
    })
}

/// A probability in `[0, 1]` (noise, link faults).
pub fn parse_probability(s: &str) -> Result<f64, String> {
    let p: f64 = s
        .parse()
        .map_err(|_| format!("expected a number in [0, 1], found `{s}`"))?;
    if (0.0..=1.0).contains(&p) {
        Ok(p)
    } else {
        Err(format!("expected a number in [0, 1], found {p}"))
    }
}

/// A traffic model (`--traffic`): `P,V` (every road lane arrives with probability `P`
/// and closes with `V`), or six numbers `P1,P2,P3,V1,V2,V3` (the three arrivals, then the
/// three closings, as the configuration's `traffic.p` and `traffic.v` list them); each in
/// `(0, 1]` as [`TrafficModel::new`] requires.
pub fn parse_traffic(s: &str) -> Result<TrafficModel, String> {
    let numbers: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("expected P,V or P1,P2,P3,V1,V2,V3 (numbers), found `{s}`"))?;
    let (p, v) = match numbers[..] {
        [p, v] => ([p; 3], [v; 3]),
        [p1, p2, p3, v1, v2, v3] => ([p1, p2, p3], [v1, v2, v3]),
        _ => {
            return Err(format!(
                "expected 2 numbers (P,V) or 6 (P1,P2,P3,V1,V2,V3), found {} in `{s}`",
                numbers.len()
            ));
        }
    };
    let lanes = [0, 1, 2].map(|k| LaneTraffic {
        arrival: p[k],
        closing: v[k],
    });
    TrafficModel::new(lanes).map_err(|e| e.to_string())
}

/// A rate in Hz, in `(0, 1000]` (replay and watch speeds).
pub fn parse_rate(s: &str) -> Result<f64, String> {
    let hz: f64 = s
        .parse()
        .map_err(|_| format!("expected a rate in Hz, found `{s}`"))?;
    if hz.is_finite() && hz > 0.0 && hz <= 1000.0 {
        Ok(hz)
    } else {
        Err(format!("expected a rate in (0, 1000] Hz, found {hz}"))
    }
}

/// One of the paper's 19 styles by its short name (`LN`, `LM3`, ...; see
/// [`Style::from_name`]).
pub fn parse_style(s: &str) -> Result<Style, String> {
    s.parse::<Style>().map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn traffic_settings_parse_for_all_lanes_or_each_and_are_checked() {
        let t = parse_traffic("0.5,0.25").unwrap();
        assert!(
            t.lanes()
                .iter()
                .all(|l| l.arrival == 0.5 && l.closing == 0.25)
        );
        let t = parse_traffic("0.4, 0.6, 0.8, 0.39, 0.65, 0.91").unwrap();
        assert_eq!(t.lanes()[2].arrival, 0.8);
        assert_eq!(t.lanes()[0].closing, 0.39);
        assert!(parse_traffic("0.5").unwrap_err().contains("found 1"));
        assert!(parse_traffic("0.5,x").unwrap_err().contains("numbers"));
        assert!(
            parse_traffic("0.5,0")
                .unwrap_err()
                .contains("closing probability of lane 1")
        );
        assert!(
            parse_traffic("0.1,0.2,1.5,0.3,0.3,0.3")
                .unwrap_err()
                .contains("arrival probability of lane 3")
        );
    }

    #[test]
    fn error_lines_escape_control_characters_and_name_each_cause_once() {
        let io = std::io::Error::from_raw_os_error(21);
        let text = io.to_string();
        let e = anyhow::Error::new(io).context(format!("cannot write out/values.csv: {text}"));
        assert_eq!(
            error_line(&Err(e)).unwrap(),
            format!("error: cannot write out/values.csv: {text}")
        );
        let e = anyhow::anyhow!("x.csv:2: found `\x1b[2J`\u{9b}");
        assert_eq!(
            error_line(&Err(e)).unwrap(),
            "error: x.csv:2: found `\\x1b[2J`\\x9b"
        );
        let e = anyhow::anyhow!("inner").context("outer");
        assert_eq!(error_line(&Err(e)).unwrap(), "error: outer: inner");
    }

    #[test]
    fn drive_lengths_are_bounded() {
        assert_eq!(parse_drive_steps("1200"), Ok(1200));
        assert!(parse_drive_steps("0").is_err());
        assert!(
            parse_drive_steps("4294967295")
                .unwrap_err()
                .contains("outside 1..=5000000")
        );
        assert!(parse_drive_steps("-1").is_err());
    }
    use clap::{Arg, Command};

    fn command() -> Command {
        Command::new("demo")
            .version("1.0")
            .arg(
                Arg::new("noise")
                    .long("noise")
                    .value_parser(parse_probability),
            )
            .subcommand(
                Command::new("run")
                    .arg_required_else_help(true)
                    .arg(Arg::new("x")),
            )
    }

    fn parse_error(args: &[&str]) -> clap::Error {
        command().try_get_matches_from(args).unwrap_err()
    }

    #[test]
    fn help_and_version_are_not_usage_errors() {
        assert_eq!(usage_line(&parse_error(&["demo", "--help"])), None);
        assert_eq!(usage_line(&parse_error(&["demo", "--version"])), None);
        assert_eq!(usage_line(&parse_error(&["demo", "run"])), None);
    }

    #[test]
    fn a_usage_error_is_one_line_naming_the_argument() {
        let line = usage_line(&parse_error(&["demo", "--noise", "2"])).unwrap();
        assert_eq!(
            line,
            "error: invalid value '2' for '--noise <noise>': expected a number in [0, 1], \
             found 2 (see --help)"
        );
        let line = usage_line(&parse_error(&["demo", "--bogus"])).unwrap();
        assert!(!line.contains('\n'), "{line}");
        assert!(line.contains("'--bogus'"), "{line}");
        assert!(line.ends_with(" (see --help)"), "{line}");
    }

    #[test]
    fn a_closed_pipe_is_success_and_other_errors_print_their_chain() {
        let pipe = anyhow::Error::new(io::Error::from(io::ErrorKind::BrokenPipe));
        assert!(is_broken_pipe(&pipe));
        assert!(is_broken_pipe(&pipe.context("writing the report")));
        assert_eq!(error_line(&Ok(())), None);
        let pipe = anyhow::Error::new(io::Error::from(io::ErrorKind::BrokenPipe));
        assert_eq!(error_line(&Err(pipe.context("stdout"))), None);
        let other = anyhow::Error::new(io::Error::other("disk full")).context("flash.bin");
        assert!(!is_broken_pipe(&other));
        assert_eq!(
            error_line(&Err(other)).as_deref(),
            Some("error: flash.bin: disk full")
        );
    }

    #[test]
    fn value_parsers_accept_their_range_and_name_what_they_found() {
        assert_eq!(parse_probability("0"), Ok(0.0));
        assert_eq!(parse_probability("1"), Ok(1.0));
        assert_eq!(parse_probability("0.25"), Ok(0.25));
        assert_eq!(
            parse_probability("1.5"),
            Err("expected a number in [0, 1], found 1.5".to_string())
        );
        assert_eq!(
            parse_probability("x"),
            Err("expected a number in [0, 1], found `x`".to_string())
        );
        assert!(parse_probability("NaN").is_err());
        assert_eq!(parse_rate("10"), Ok(10.0));
        assert_eq!(parse_rate("1000"), Ok(1000.0));
        assert_eq!(
            parse_rate("0"),
            Err("expected a rate in (0, 1000] Hz, found 0".to_string())
        );
        assert_eq!(
            parse_rate("fast"),
            Err("expected a rate in Hz, found `fast`".to_string())
        );
        assert!(parse_rate("inf").is_err());
        assert_eq!(parse_style("LM3"), Ok(Style::LM3));
        assert_eq!(
            parse_style("XX"),
            Err(hwirl_core::style::UnknownStyle.to_string())
        );
    }
}
