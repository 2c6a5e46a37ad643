//! What the commands print, and the class of each error they end with: the
//! class is set where the error is made, and decides the exit code.

/// Writes to stdout, returning an error instead of panicking when the reader has gone.
pub fn emit(text: &str) -> std::io::Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())?;
    out.flush()
}

/// What an error means for the command that met it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ExitClass {
    /// Input the command cannot take: a flag's value, a file's content, a
    /// file or prefix that is not there. Exit code 2.
    BadInput,
    /// The work failed after its input was accepted: a process died, a
    /// write failed, the bus refused. Exit code 1.
    Failed,
    /// Ctrl-C or SIGTERM ended it. Exit code 130.
    Interrupted,
}

impl ExitClass {
    /// The exit code of the class.
    pub fn code(self) -> u8 {
        match self {
            ExitClass::BadInput => 2,
            ExitClass::Failed => 1,
            ExitClass::Interrupted => 130,
        }
    }

    /// The class `err` was made with: bad input where a cause is one (a
    /// [`BadInput`], or an input error of the lower crates, which make them
    /// only for input), interrupted where a cause is [`Interrupted`], and
    /// otherwise a failure.
    pub fn of(err: &anyhow::Error) -> ExitClass {
        for cause in err.chain() {
            if cause.is::<BadInput>()
                || cause.is::<world::InputError>()
                || cause.is::<world::scenario::UnknownScenario>()
                || cause.is::<world::state::StateError>()
                || cause.is::<world::scenario::GroundedParseError>()
                || cause.is::<bus_schemas::endpoint::EndpointError>()
            {
                return ExitClass::BadInput;
            }
            if cause.is::<Interrupted>() {
                return ExitClass::Interrupted;
            }
        }
        ExitClass::Failed
    }
}

/// Input a command cannot take, said in one line (exit 2).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct BadInput(pub String);

/// The error of bad input `message`.
pub fn bad_input(message: impl std::fmt::Display) -> anyhow::Error {
    BadInput(message.to_string()).into()
}

/// Makes the folder a command writes into (`--out DIR`), or says which
/// folder cannot be made and why, as bad input: the user chose the path.
pub fn output_folder(dir: &std::path::Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| {
        let why = match e.kind() {
            std::io::ErrorKind::AlreadyExists | std::io::ErrorKind::NotADirectory => {
                format!("a file, not a folder, is on its path ({e})")
            }
            _ => e.to_string(),
        };
        bad_input(format!("{}: cannot create the output folder: {why}", dir.display()))
    })
}

/// `n` `thing`s, in English: "1 file", "3 files", "2 live processes".
pub fn counted(n: usize, thing: &str) -> String {
    match (n, thing.ends_with('s')) {
        (1, _) => format!("1 {thing}"),
        (_, true) => format!("{n} {thing}es"),
        (_, false) => format!("{n} {thing}s"),
    }
}

/// A run that failed after its input was accepted (a process died, a write failed): exit 1.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Failed(pub String);

/// Work a signal ended before it was done (exit 130).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Interrupted(pub String);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_class_is_the_one_the_error_was_made_with() {
        let input = anyhow::Error::from(world::InputError::unreadable("x.toml", &std::io::Error::other("gone")));
        assert_eq!(ExitClass::of(&input.context("loading")), ExitClass::BadInput);
        assert_eq!(ExitClass::of(&bad_input("--ticks -5")), ExitClass::BadInput);
        let interrupted = anyhow::Error::from(Interrupted("interrupted while starting the solver".into()));
        assert_eq!(ExitClass::of(&interrupted), ExitClass::Interrupted);
        assert_eq!(
            ExitClass::of(&Failed("the world died".into()).into()),
            ExitClass::Failed
        );
        let bus = anyhow::Error::from(std::io::Error::other("cannot join the bus"));
        assert_eq!(ExitClass::of(&bus), ExitClass::Failed, "what is not input is a failure");
        let codes: Vec<u8> = [ExitClass::BadInput, ExitClass::Failed, ExitClass::Interrupted]
            .iter()
            .map(|c| c.code())
            .collect();
        assert_eq!(codes, [2, 1, 130]);
    }
}
