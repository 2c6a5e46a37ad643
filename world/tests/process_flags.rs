//! `lsmdp-world`'s own command line: a bad value is one line naming its
//! flag, exit 2, before the process joins any bus.

use std::process::Command;

fn refused(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_lsmdp-world"))
        .args(args)
        .output()
        .unwrap();
    let err = String::from_utf8(out.stderr).unwrap();
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
    err
}

#[test]
fn a_deadline_of_zero_or_below_is_refused_by_name() {
    for value in ["0", "500,0", "-3"] {
        let err = refused(&["--deadline-ms", value]);
        assert!(err.contains("'--deadline-ms <"), "{value}: {err}");
    }
    assert!(refused(&["--deadline-ms", "0"]).contains("a deadline of 0 ms leaves no robot time to answer"));
}
