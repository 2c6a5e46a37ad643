//! `lsmdp-loadclient`'s command line: bad input gets one line naming what is
//! wrong and the usage exit. (Cargo builds a package's binaries for its own
//! integration tests, so this file is also what builds the client that
//! `lsmdp loadtest` and its end-to-end tests start.)

use std::process::Command;

/// Runs the client with `args`; its exit code and its stderr's lines.
fn client(args: &[&str]) -> (Option<i32>, Vec<String>) {
    let out = Command::new(env!("CARGO_BIN_EXE_lsmdp-loadclient"))
        .args(args)
        .output()
        .expect("lsmdp-loadclient starts");
    let stderr = String::from_utf8_lossy(&out.stderr);
    (out.status.code(), stderr.lines().map(str::to_owned).collect())
}

#[test]
fn a_level_out_of_range_gets_one_line() {
    let (code, lines) = client(&[
        "--prefix",
        "lsmdp_bench_test",
        "--client",
        "0",
        "--level",
        "9",
        "--batches",
        "1",
    ]);
    assert_eq!(code, Some(2), "{lines:?}");
    assert_eq!(lines.len(), 1, "{lines:?}");
    assert!(
        lines[0].starts_with("lsmdp-loadclient:") && lines[0].contains("--level"),
        "{lines:?}"
    );
}

#[test]
fn a_client_with_no_end_gets_one_line() {
    let (code, lines) = client(&["--prefix", "lsmdp_bench_test", "--client", "0", "--level", "1"]);
    assert_eq!(code, Some(2), "{lines:?}");
    assert_eq!(lines.len(), 1, "{lines:?}");
    assert!(lines[0].contains("--batches"), "{lines:?}");
}

#[test]
fn a_bad_prefix_gets_one_line() {
    let (code, lines) = client(&[
        "--prefix",
        "no spaces/here",
        "--client",
        "0",
        "--level",
        "1",
        "--batches",
        "1",
    ]);
    assert_eq!(code, Some(2), "{lines:?}");
    assert_eq!(lines.len(), 1, "{lines:?}");
    assert!(lines[0].contains("--prefix"), "{lines:?}");
}
