//! The world's side of `lsmdp/world/action/<robot>`:
//! `world::wire::check_action` takes an action message exactly when it is of
//! this schema, from the robot whose service it came on, for the tick being
//! played, of an action 0..4, and the first for that tick.

#![no_main]

use arbitrary::{Result, Unstructured};
use bus_schemas::{ActionMsg, SCHEMA_VERSION};
use libfuzzer_sys::fuzz_target;
use lsmdp_fuzz::action_msg;
use world::wire::check_action;

fn inputs(u: &mut Unstructured) -> Result<(ActionMsg, usize, u32, bool, bool)> {
    let tick = if u.ratio(3, 4)? {
        u.int_in_range(0..=64)?
    } else {
        u.arbitrary()?
    };
    Ok((
        action_msg(u, tick)?,
        u.int_in_range(0..=1)?,
        tick,
        u.ratio(1, 8)?,
        u.ratio(1, 8)?,
    ))
}

fuzz_target!(|data: &[u8]| {
    let Ok((m, robot, tick, done, have)) = inputs(&mut Unstructured::new(data)) else {
        return;
    };
    let expected =
        m.schema == SCHEMA_VERSION && m.robot as usize == robot && m.tick == tick && m.action <= 4 && !done && !have;
    match check_action(&m, robot, tick, done, have) {
        Ok(a) => {
            assert!(expected, "{m:?} taken for robot {robot} at tick {tick}");
            assert_eq!(a as u32, m.action);
        }
        Err(why) => assert!(!expected && !why.to_string().is_empty(), "{m:?} refused: {why}"),
    }
});
