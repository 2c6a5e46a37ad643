//! `lsmdp-bridge`'s command line: every bad input is one line on stderr and
//! exit 2, before anything joins a bus or the network. (Its work is tested
//! end to end, with real hosts and runs, in `tests/tests/hosts.rs`.)

use std::process::Command;

fn bridge(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_lsmdp-bridge"))
        .args(args)
        .output()
        .expect("lsmdp-bridge runs")
}

fn assert_refused(args: &[&str], expected: &str) {
    let o = bridge(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert_eq!(err.lines().count(), 1, "{args:?}: not one line: {err}");
    assert!(err.contains(expected), "{args:?}: {err}");
}

#[test]
fn bad_command_lines_are_one_line_and_exit_2() {
    assert_refused(
        &["run", "--prefix", "p", "--solver", "127.0.0.1:7447"],
        "has no transport: write tcp/HOST:PORT",
    );
    assert_refused(
        &["run", "--prefix", "p", "--solver", "udp/127.0.0.1:7447"],
        "names a transport other than tcp or tls",
    );
    assert_refused(
        &["run", "--prefix", "bad.prefix", "--solver", "tcp/127.0.0.1:7447"],
        "bus prefix",
    );
    assert_refused(&["run", "--prefix", "p"], "--solver");
    assert_refused(
        &["host", "--prefix", "p", "--listen", "tcp/127.0.0.1:7447", "--bogus"],
        "--bogus",
    );
    if !cfg!(feature = "tls") {
        assert_refused(
            &[
                "host",
                "--prefix",
                "p",
                "--solvers",
                "d",
                "--listen",
                "tls/127.0.0.1:7447",
            ],
            "no TLS",
        );
    }
}

#[test]
fn a_zenoh_configuration_that_is_not_one_is_refused_in_one_line() {
    let file = std::env::temp_dir().join(format!("lsmdp-bridge-config-{}.json5", std::process::id()));
    std::fs::write(&file, "{ mode: ").unwrap();
    let prefix = format!("bridgecli{}", std::process::id());
    let o = bridge(&[
        "host",
        "--prefix",
        &prefix,
        "--listen",
        "tcp/127.0.0.1:1",
        "--solvers",
        std::env::temp_dir().to_str().unwrap(),
        "--zenoh-config",
        file.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_eq!(err.lines().count(), 1, "not one line: {err}");
    assert!(
        err.contains("not a Zenoh configuration") && !err.contains(".cargo"),
        "{err}"
    );
    bus_schemas::Bus::remove_dead_run(&prefix);
}
