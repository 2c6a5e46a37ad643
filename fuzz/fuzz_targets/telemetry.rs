//! The world's side of `lsmdp/world/telemetry/<robot>`:
//! `world::wire::accepts_telemetry`, then `world::wire::belief` into a
//! record line. Telemetry is taken exactly when it is of this schema, from
//! that robot, for the tick before; the belief it makes names all three goals
//! and six interaction types per goal, a belief that is not all finite
//! numbers is left out, and the record line reads back the same, floats to a
//! few ulps (see `lsmdp_fuzz::json_close`).

#![no_main]

use arbitrary::{Result, Unstructured};
use bus_schemas::{SCHEMA_VERSION, Telemetry};
use libfuzzer_sys::fuzz_target;
use lsmdp_fuzz::{json_close, telemetry};
use serde_json::to_value;
use world::record::{Solves, Tick};
use world::wire::{accepts_telemetry, belief};

fn inputs(u: &mut Unstructured) -> Result<(Telemetry, usize, u32)> {
    let tick = if u.ratio(3, 4)? {
        u.int_in_range(0..=64)?
    } else {
        u.arbitrary()?
    };
    Ok((telemetry(u, tick)?, u.int_in_range(0..=1)?, tick))
}

fuzz_target!(|data: &[u8]| {
    let Ok((t, robot, tick)) = inputs(&mut Unstructured::new(data)) else {
        return;
    };
    let expected = t.schema == SCHEMA_VERSION && t.robot as usize == robot && u64::from(t.tick) + 1 == u64::from(tick);
    assert_eq!(
        accepts_telemetry(&t, robot, tick),
        expected,
        "{t:?} for robot {robot} at tick {tick}"
    );
    if !expected {
        return;
    }
    let finite = t
        .goals
        .iter()
        .chain(t.interactions.iter().flatten())
        .all(|x| x.is_finite());
    let b = belief(t);
    assert_eq!(b.is_some(), t.has_belief != 0 && finite);
    if let Some(b) = &b {
        assert_eq!(b.held, t.held as usize);
        assert_eq!(b.goals.len(), 3);
        assert_eq!(b.interactions.len(), 3);
        assert!(b.interactions.values().all(|row| row.len() == 6));
    }
    let line = Tick {
        tick: t.tick,
        state: [0; 8],
        actions: [0; 2],
        defaulted: [false; 2],
        next_state: [0; 8],
        clash: false,
        beliefs: [b.clone(), None],
        solves: [
            Solves {
                asked: t.solves_asked as usize,
                cached: t.solves_cached as usize,
            },
            Solves::default(),
        ],
        end: None,
    };
    let json = serde_json::to_string(&line).unwrap();
    let back = serde_json::from_str::<Tick>(&json).expect("every record line the world writes reads back");
    let (back, line) = (to_value(&back).unwrap(), to_value(&line).unwrap());
    assert!(
        json_close(&back, &line),
        "a record line does not read back the same: {back} {line}"
    );
});
