//! `bench::loadtest_report::parse_mix`, the load test's mix file: levels accepted
//! are at least one, each a level a robot may have.

#![no_main]

use libfuzzer_sys::fuzz_target;
use lsmdp_fuzz::{check_error, text};
use world::scenario::MAX_LEVEL;

fuzz_target!(|data: &[u8]| {
    let Some(text) = text(data) else { return };
    match bench::loadtest_report::parse_mix(text, "mix.toml") {
        Ok(levels) => assert!(!levels.is_empty() && levels.iter().all(|&l| l <= MAX_LEVEL)),
        Err(e) => check_error(&e, "mix.toml", text),
    }
});
