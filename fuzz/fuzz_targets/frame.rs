//! What a bridge takes from the Zenoh network: `bus_schemas::frame::decode`
//! of raw bytes as each kind of frame (solver traffic and the relayed run topics). A frame taken holds at most the
//! count asked for, and encodes back to exactly the bytes it came from; a
//! frame of another schema is told apart from a malformed one.

#![no_main]

use bus_schemas::frame::{FrameError, Payload, decode, encode};
use bus_schemas::{
    ActionMsg, Command, Hello, HostReport, SCHEMA_VERSION, SolveRequestMsg, SolveResultMsg, SolverStatsMsg, Telemetry,
    WorldState,
};
use libfuzzer_sys::fuzz_target;

fn check<T: Payload + PartialEq + std::fmt::Debug>(data: &[u8], max: usize) {
    match decode::<T>(data, max) {
        Ok(items) => {
            assert!(items.len() <= max);
            assert_eq!(
                encode(&items, SCHEMA_VERSION),
                data,
                "a frame taken is not the bytes it came from"
            );
        }
        Err(FrameError::Schema(theirs)) => {
            assert_ne!(theirs, SCHEMA_VERSION);
            assert_eq!(data.get(4..8), Some(&theirs.to_le_bytes()[..]));
        }
        Err(FrameError::Malformed(_)) => {}
    }
}

fuzz_target!(|data: &[u8]| {
    let max = data.first().map_or(0, |b| usize::from(b % 66));
    let data = data.get(1..).unwrap_or_default();
    check::<SolveRequestMsg>(data, max);
    check::<SolveResultMsg>(data, max);
    check::<SolverStatsMsg>(data, 1);
    check::<HostReport>(data, max);
    check::<WorldState>(data, 1);
    check::<ActionMsg>(data, 1);
    check::<Telemetry>(data, 1);
    check::<Hello>(data, 1);
    check::<Command>(data, 1);
});
