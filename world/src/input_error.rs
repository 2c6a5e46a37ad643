//! One error type for every bad input file (layouts, scenarios, later plans):
//! it names the file, the line where known, and the problem, on one line.

use std::fmt;

/// A bad input file: where it is and what is wrong with it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct InputError {
    /// The file's path, or a name for built-in text.
    pub origin: String,
    /// The 1-based line of the problem, where known.
    pub line: Option<usize>,
    /// What is wrong, in one line.
    pub problem: String,
}

impl InputError {
    /// An error at byte `offset` of `text` (None: the whole file).
    pub fn at(origin: &str, text: &str, offset: Option<usize>, problem: impl Into<String>) -> Self {
        InputError {
            origin: origin.to_string(),
            line: offset.map(|o| line_of(text, o)),
            problem: problem.into(),
        }
    }

    /// A TOML syntax or shape error, reduced to its one-line message and line.
    pub fn from_toml(origin: &str, text: &str, err: &toml::de::Error) -> Self {
        let problem = err.message().trim().replace('\n', " ");
        InputError::at(origin, text, err.span().map(|s| s.start), problem)
    }

    /// A file that could not be read at all.
    pub fn unreadable(origin: &str, err: &std::io::Error) -> Self {
        InputError {
            origin: origin.to_string(),
            line: None,
            problem: format!("cannot read: {err}"),
        }
    }
}

/// The 1-based line number of byte `offset` in `text`.
fn line_of(text: &str, offset: usize) -> usize {
    let end = offset.min(text.len());
    text.as_bytes()[..end].iter().filter(|&&b| b == b'\n').count() + 1
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(line) => write!(f, "{}:{}: {}", self.origin, line, self.problem),
            None => write!(f, "{}: {}", self.origin, self.problem),
        }
    }
}

impl std::error::Error for InputError {}
