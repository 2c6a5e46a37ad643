//! What the launchers print, and the error of a run that failed after its
//! input was accepted.

/// Writes to stdout, returning an error instead of panicking when the reader has gone.
pub fn emit(text: &str) -> std::io::Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())?;
    out.flush()
}

/// A run that failed after its input was accepted (a process died, a write failed).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Failed(pub String);
