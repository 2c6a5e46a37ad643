//! How every lsmdp program reads its command line: help and version as clap
//! prints them, any usage error as one line on stderr and exit code 2.

use std::process::ExitCode;

/// The exit code of a rejected command line.
pub const USAGE_ERROR: u8 = 2;

/// The exit code of a process that stopped on something a restart would meet
/// again (the solver refused its requests as too big): the launcher does not
/// restart it, and ends the run with its reason.
pub const CANNOT_GO_ON: u8 = 4;

/// Parses `A` from the process's arguments, or says why not and gives the exit code.
pub fn parse_args<A: clap::Parser>(program: &str) -> Result<A, ExitCode> {
    A::try_parse().map_err(|err| {
        use clap::error::ErrorKind;
        if matches!(
            err.kind(),
            ErrorKind::DisplayHelp | ErrorKind::DisplayVersion | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
        ) {
            let _ = err.print();
            return ExitCode::from(err.exit_code() as u8);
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
    })
}
