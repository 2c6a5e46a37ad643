//! How every lsmdp program reads its command line: help and version as clap
//! prints them, any usage error as one line on stderr and exit code 2.

use std::process::ExitCode;

/// The exit code of a rejected command line.
pub const USAGE_ERROR: u8 = 2;

/// The exit code of a process that stopped on something a restart would meet
/// again (the solver refused its requests as too big): the launcher does not
/// restart it, and ends the run with its reason.
pub const CANNOT_GO_ON: u8 = 4;

/// The error a process binary ends with, and so its exit code: exit 1, a
/// failure, for any error `?` brings into it, or [`CANNOT_GO_ON`] where the
/// error is made with [`ProcessError::cannot_go_on`]. It is not an `Error`
/// itself, so that `?` takes every error into it.
pub struct ProcessError {
    code: u8,
    error: Box<dyn std::error::Error>,
}

impl<E: Into<Box<dyn std::error::Error>>> From<E> for ProcessError {
    fn from(error: E) -> ProcessError {
        ProcessError {
            code: 1,
            error: error.into(),
        }
    }
}

impl ProcessError {
    /// An error a restart would meet again (the solver refused a request
    /// as too big): the launcher ends the run with it instead of restarting.
    pub fn cannot_go_on(error: impl Into<Box<dyn std::error::Error>>) -> ProcessError {
        ProcessError {
            code: CANNOT_GO_ON,
            error: error.into(),
        }
    }

    /// Says the error as `{program}: error: {error}` on stderr, and gives
    /// the exit code of its class.
    pub fn exit(&self, program: &str) -> ExitCode {
        eprintln!("{program}: error: {}", self.error);
        ExitCode::from(self.code)
    }

    /// The exit code it ends its process with.
    pub fn code(&self) -> u8 {
        self.code
    }
}

impl std::fmt::Debug for ProcessError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} (exit {})", self.error, self.code)
    }
}

impl std::fmt::Display for ProcessError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.error.fmt(f)
    }
}

/// Parses `A` from the process's arguments, or says why not and gives the exit code.
pub fn parse_args<A: clap::Parser>(program: &str) -> Result<A, ExitCode> {
    parse_from::<A, _>(std::env::args_os(), program)
}

/// [`parse_args`] of the arguments `args` (the program's name first).
pub fn parse_from<A: clap::Parser, I: IntoIterator<Item = std::ffi::OsString>>(
    args: I,
    program: &str,
) -> Result<A, ExitCode> {
    let command = negatives_as_values(A::command());
    let args = negative_values_joined(&command, args.into_iter().collect());
    command
        .try_get_matches_from(args)
        .and_then(|mut matches| A::from_arg_matches_mut(&mut matches))
        .map_err(|err| usage_error(err, program))
}

/// `command` with every argument that takes a value taking a negative number
/// as one (`--ticks -5`, a scenario number `-5`), so the argument's own
/// parser names what it takes instead of clap reading `-5` as another flag.
fn negatives_as_values(command: clap::Command) -> clap::Command {
    command
        .mut_args(|arg| match arg.get_action().takes_values() {
            true => arg.allow_negative_numbers(true),
            false => arg,
        })
        .mut_subcommands(negatives_as_values)
}

/// `args` with a value that starts like a negative number but is not one
/// (`--levels -1,2`) joined to its flag (`--levels=-1,2`): clap takes only
/// whole negative numbers as values, and would read the rest as a flag.
fn negative_values_joined(command: &clap::Command, args: Vec<std::ffi::OsString>) -> Vec<std::ffi::OsString> {
    let mut flags = std::collections::BTreeSet::new();
    value_flags(command, &mut flags);
    let mut out: Vec<std::ffi::OsString> = Vec::with_capacity(args.len());
    let mut rest = args.into_iter().peekable();
    while let Some(arg) = rest.next() {
        if arg == "--" {
            out.push(arg);
            out.extend(rest);
            break;
        }
        let negative = |next: &std::ffi::OsString| {
            let next = next.to_string_lossy();
            let mut chars = next.chars();
            chars.next() == Some('-') && chars.next().is_some_and(|c| c.is_ascii_digit() || c == '.')
        };
        match (arg.to_str(), rest.peek()) {
            (Some(flag), Some(next)) if flags.contains(flag) && negative(next) => {
                let mut joined = std::ffi::OsString::from(format!("{flag}="));
                joined.push(rest.next().unwrap_or_default());
                out.push(joined);
            }
            _ => out.push(arg),
        }
    }
    out
}

/// Every `--long` and `-s` of `command` and its subcommands that takes a value.
fn value_flags(command: &clap::Command, flags: &mut std::collections::BTreeSet<String>) {
    for arg in command.get_arguments().filter(|a| a.get_action().takes_values()) {
        flags.extend(arg.get_long().map(|l| format!("--{l}")));
        flags.extend(arg.get_short().map(|s| format!("-{s}")));
    }
    for sub in command.get_subcommands() {
        value_flags(sub, flags);
    }
}

/// What a flag's value fails to be, where clap would say only Rust's parse
/// error ("invalid digit found in string" for `--deadline-ms -3`).
fn number_error(err: &clap::Error) -> Option<String> {
    use clap::error::{ContextKind, ContextValue};
    let source = std::error::Error::source(err)?;
    let value = match err.get(ContextKind::InvalidValue) {
        Some(ContextValue::String(v)) => v.as_str(),
        _ => return None,
    };
    let arg = match err.get(ContextKind::InvalidArg) {
        Some(ContextValue::String(a)) => a.as_str(),
        _ => return None,
    };
    let wanted = if let Some(e) = source.downcast_ref::<std::num::ParseIntError>() {
        use std::num::IntErrorKind;
        match e.kind() {
            IntErrorKind::InvalidDigit if value.starts_with('-') && value[1..].parse::<f64>().is_ok() => {
                "it takes a whole number, not a negative one"
            }
            IntErrorKind::Empty | IntErrorKind::InvalidDigit => "it takes a whole number",
            IntErrorKind::PosOverflow | IntErrorKind::NegOverflow => "the number is too large for it",
            _ => return None,
        }
    } else if source.downcast_ref::<std::num::ParseFloatError>().is_some() {
        "it takes a number"
    } else {
        let range = source
            .to_string()
            .strip_prefix(&format!("{value} is not in "))?
            .to_string();
        return Some(format!(
            "error: invalid value '{value}' for '{arg}': it takes a whole number {}",
            range_in_words(&range)?
        ));
    };
    Some(format!("error: invalid value '{value}' for '{arg}': {wanted}"))
}

/// clap's range of a flag's whole numbers (`1..=4294967295`, `0..10`,
/// `1..`) in words: "from 1 to 9", or "1 or more" where the top is only the
/// type's own.
fn range_in_words(range: &str) -> Option<String> {
    let (low, high) = range.split_once("..")?;
    let low: i128 = low.parse().ok()?;
    let high: Option<i128> = match high.strip_prefix('=') {
        Some(inclusive) => Some(inclusive.parse().ok()?),
        None if high.is_empty() => None,
        None => Some(high.parse::<i128>().ok()? - 1),
    };
    let type_top = |h: i128| {
        [
            u8::MAX as i128,
            u16::MAX as i128,
            u32::MAX as i128,
            i64::MAX as i128,
            u64::MAX as i128 - 1,
            u64::MAX as i128,
        ]
        .contains(&h)
    };
    Some(match high {
        Some(h) if !type_top(h) => format!("from {low} to {h}"),
        _ => format!("{low} or more"),
    })
}

/// Says a command-line error as one line, or prints help or the version, and gives the exit code.
fn usage_error(err: clap::Error, program: &str) -> ExitCode {
    use clap::error::ErrorKind;
    if matches!(
        err.kind(),
        ErrorKind::DisplayHelp | ErrorKind::DisplayVersion | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
    ) {
        let _ = err.print();
        return ExitCode::from(err.exit_code() as u8);
    }
    if let Some(line) = number_error(&err) {
        eprintln!("{program}: {line}");
        return ExitCode::from(USAGE_ERROR);
    }
    let text = err.render().to_string();
    let message: Vec<&str> = text
        .lines()
        .take_while(|l| !l.starts_with("Usage:"))
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with("For more information"))
        .collect();
    eprintln!("{program}: {}", message.join(" "));
    ExitCode::from(USAGE_ERROR)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(clap::Parser, Debug)]
    struct Flags {
        #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
        ticks: u32,
        #[arg(long, default_value_t = 0.5)]
        tol: f64,
        #[arg(long, default_value_t = 1)]
        deadline_ms: u64,
        #[arg(long, value_delimiter = ',')]
        levels: Vec<u8>,
    }

    fn args(a: &[&str]) -> Vec<std::ffi::OsString> {
        std::iter::once("prog")
            .chain(a.iter().copied())
            .map(Into::into)
            .collect()
    }

    /// The one line `parse_from` would print for `a`.
    fn said(a: &[&str]) -> String {
        let command = negatives_as_values(<Flags as clap::CommandFactory>::command());
        let err = command
            .clone()
            .try_get_matches_from(negative_values_joined(&command, args(a)))
            .unwrap_err();
        number_error(&err).unwrap_or_else(|| err.to_string())
    }

    #[test]
    fn a_list_starting_with_a_negative_number_is_its_flags_value() {
        assert_eq!(
            negative_values_joined(
                &<Flags as clap::CommandFactory>::command(),
                args(&["--levels", "-1,2", "--", "--tol", "-1,2"])
            ),
            args(&["--levels=-1,2", "--", "--tol", "-1,2"])
        );
        let text = said(&["--ticks", "1", "--levels", "-1,2"]);
        assert!(text.contains("'--levels <LEVELS>'") && text.contains("-1"), "{text}");
        assert!(!text.contains("unexpected argument"), "{text}");
    }

    #[test]
    fn an_unsigned_flag_says_what_it_takes_not_rusts_parse_error() {
        assert_eq!(
            said(&["--ticks", "1", "--deadline-ms", "-3"]),
            "error: invalid value '-3' for '--deadline-ms <DEADLINE_MS>': it takes a whole number, not a negative one"
        );
        assert_eq!(
            said(&["--ticks", "1", "--deadline-ms", "soon"]),
            "error: invalid value 'soon' for '--deadline-ms <DEADLINE_MS>': it takes a whole number"
        );
        assert_eq!(
            said(&["--ticks", "1", "--tol", "tight"]),
            "error: invalid value 'tight' for '--tol <TOL>': it takes a number"
        );
    }

    #[test]
    fn a_negative_number_is_a_value_its_flag_refuses_by_name() {
        let flags: Flags = parse_from(args(&["--ticks", "3", "--tol", "-1"]), "prog").unwrap();
        assert_eq!((flags.ticks, flags.tol), (3, -1.0), "-1 taken as --tol's value");
        let refused = parse_from::<Flags, _>(args(&["--ticks", "-5"]), "prog").unwrap_err();
        assert_eq!(refused, ExitCode::from(USAGE_ERROR));
        let text = negatives_as_values(<Flags as clap::CommandFactory>::command())
            .try_get_matches_from(args(&["--ticks", "-5"]))
            .unwrap_err()
            .to_string();
        assert!(
            text.contains("'--ticks <TICKS>'") && text.contains("-5 is not in 1.."),
            "{text}"
        );
        assert_eq!(
            said(&["--ticks", "-5"]),
            "error: invalid value '-5' for '--ticks <TICKS>': it takes a whole number 1 or more"
        );
        assert_eq!(range_in_words("0..=3").as_deref(), Some("from 0 to 3"));
        assert_eq!(range_in_words("1..18446744073709551615").as_deref(), Some("1 or more"));
        assert_eq!(range_in_words("1..").as_deref(), Some("1 or more"));
    }

    #[test]
    fn errors_brought_by_question_marks_are_failures_and_cannot_go_on_is_set_where_made() {
        fn parse(text: &str) -> Result<u8, ProcessError> {
            Ok(text.parse::<u8>()?)
        }
        let failure = parse("x").unwrap_err();
        assert_eq!(failure.code(), 1);
        assert_eq!(failure.to_string(), "invalid digit found in string");
        let said: ProcessError = "the world sent an invalid state".into();
        assert_eq!(said.code(), 1);
        let refused = ProcessError::cannot_go_on("the solver refused the batch as too big");
        assert_eq!(refused.code(), CANNOT_GO_ON);
        assert_eq!(
            format!("{refused:?}"),
            "the solver refused the batch as too big (exit 4)"
        );
    }
}
