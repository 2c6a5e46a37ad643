//! Values of command-line flags and launch-file fields that are numbers
//! within bounds: one parser and one error, so every binary says a bad value
//! the same way (clap prints the error after the flag's name).

use std::str::FromStr;

/// A value that is not what its flag takes: the text given and what the flag wants.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("`{text}` is not {wanted}")]
pub struct FlagValueError {
    /// The value as given.
    pub text: String,
    /// What the flag takes, as a noun phrase ("a tolerance (a number >= 0)").
    pub wanted: String,
}

/// `text` as a `T` that `accepts`, or the error saying it is not `wanted`.
pub fn number<T: FromStr>(
    text: &str,
    accepts: impl Fn(&T) -> bool,
    wanted: impl std::fmt::Display,
) -> Result<T, FlagValueError> {
    text.parse::<T>().ok().filter(accepts).ok_or_else(|| FlagValueError {
        text: text.to_string(),
        wanted: wanted.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_number_in_bounds_is_taken_and_others_are_named() {
        assert_eq!(number::<u32>("3", |n| *n >= 1, "a count"), Ok(3));
        let err = number::<u32>("0", |n| *n >= 1, "a count (1 or more)").unwrap_err();
        assert_eq!(err.to_string(), "`0` is not a count (1 or more)");
        assert!(number::<f64>("NaN", |x| x.is_finite(), "a number").is_err());
        assert!(number::<f64>("ten", |_| true, "a number").is_err());
    }
}
