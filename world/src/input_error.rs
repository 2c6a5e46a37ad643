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
        InputError::at(origin, text, err.span().map(|s| s.start), toml_problem(err))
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

/// What a TOML value's error says, on one line, with serde's Rust type
/// names said as a reader would ("expected u32" is "expected a whole number").
pub fn toml_problem(err: &toml::de::Error) -> String {
    plain_expected(&err.message().trim().replace('\n', " "))
}

/// `message` with each "expected TYPE" of serde's in words: an unsigned or
/// signed integer type is a whole number, a float a number, a struct a table.
pub fn plain_expected(message: &str) -> String {
    const MARK: &str = "expected ";
    let mut out = String::with_capacity(message.len());
    let mut rest = message;
    while let Some(at) = rest.find(MARK) {
        let (before, after) = rest.split_at(at + MARK.len());
        out.push_str(before);
        let word_len = |t: &str| t.find(|c: char| !(c.is_alphanumeric() || c == '_')).unwrap_or(t.len());
        let word = &after[..word_len(after)];
        let (plain, taken) = match word {
            "u8" | "u16" | "u32" | "u64" | "usize" | "i8" | "i16" | "i32" | "i64" | "isize" => {
                ("a whole number", word.len())
            }
            "f32" | "f64" => ("a number", word.len()),
            "struct" => {
                let name = &after[word.len()..];
                let name = name.trim_start_matches(' ');
                ("a table", after.len() - name.len() + word_len(name))
            }
            _ => ("", 0),
        };
        out.push_str(plain);
        rest = &after[taken..];
    }
    out.push_str(rest);
    out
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

#[cfg(test)]
mod tests {
    use super::plain_expected;

    #[test]
    fn serdes_rust_types_are_said_in_words() {
        assert_eq!(
            plain_expected("invalid type: string \"abc\", expected u32"),
            "invalid type: string \"abc\", expected a whole number"
        );
        assert_eq!(plain_expected("expected f32"), "expected a number");
        assert_eq!(
            plain_expected("invalid type: integer `3`, expected struct EpisodeArgs"),
            "invalid type: integer `3`, expected a table"
        );
        assert_eq!(plain_expected("expected a boolean"), "expected a boolean");
        assert_eq!(
            plain_expected("expected usize or expected i64."),
            "expected a whole number or expected a whole number."
        );
    }
}
