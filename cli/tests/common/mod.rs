//! Running the `lsmdp` binary from tests, shared by the test files.
#![allow(dead_code)] // each test file uses its own part

use std::path::PathBuf;
use std::process::{Command, Output};

/// Runs `lsmdp` in the repository root.
pub fn lsmdp(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_lsmdp"))
        .args(args)
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .output()
        .expect("lsmdp runs")
}

/// Runs a command that must succeed; returns its stdout.
pub fn stdout(args: &[&str]) -> String {
    let out = lsmdp(args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// Runs a bad command; checks exit 2, one stderr line, no panic, nothing on
/// stdout; returns the line.
pub fn rejected(args: &[&str]) -> String {
    let out = lsmdp(args);
    let err = String::from_utf8(out.stderr).unwrap();
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert_eq!(err.lines().count(), 1, "{args:?}: not one line: {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(out.stdout.is_empty(), "{args:?} printed to stdout");
    err.trim_end().to_string()
}

/// [`rejected`], and the line says `expected`.
pub fn rejected_with(args: &[&str], expected: &str) {
    let err = rejected(args);
    assert!(err.contains(expected), "{args:?}: {err}");
}

/// A path in this test process's own temporary folder.
pub fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("lsmdp-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}
