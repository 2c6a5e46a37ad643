//! A robot's side of `lsmdp/world/state`: the schema check of its follow
//! loop, `agents::wire::state_of` against each built-in layout, and
//! `agents::wire::last_actions`. A state taken is a valid state of the
//! layout that is what the message says (it writes back to the same bytes);
//! the last actions are actions, a number outside 0..4 a stay.

#![no_main]

use std::sync::LazyLock;

use agents::wire::{last_actions, state_of};
use arbitrary::Unstructured;
use bus_schemas::{SCHEMA_VERSION, WorldState};
use libfuzzer_sys::fuzz_target;
use lsmdp_fuzz::world_state;
use world::{Action, Layout};

static LAYOUTS: LazyLock<Vec<Layout>> = LazyLock::new(|| {
    ["tiny", "small", "medium", "paper"]
        .map(|n| Layout::builtin(n).unwrap())
        .into()
});

fuzz_target!(|data: &[u8]| {
    let mut u = Unstructured::new(data);
    let Ok(k) = u.choose_index(LAYOUTS.len()) else { return };
    let layout = &LAYOUTS[k];
    let Ok(msg) = world_state(&mut u, layout.width(), layout.height()) else {
        return;
    };
    if msg.schema != SCHEMA_VERSION {
        return; // the robot stops with an error here
    }
    match state_of(layout, &msg) {
        Ok(state) => {
            assert!(layout.is_valid(&state), "an invalid state taken");
            assert!(layout.index(&state) < layout.num_states());
            assert_eq!(
                layout.state_flat(&state),
                msg.state,
                "the state is not what the message says"
            );
            // The world's own message for that state carries the same state.
            let again = WorldState::at(msg.tick, msg.horizon, layout.state_flat(&state), None);
            assert_eq!(state_of(layout, &again), Ok(state));
        }
        Err(e) => assert!(e.to_string().starts_with("the world sent an invalid state")),
    }
    let actions = last_actions(&msg);
    for (a, &n) in actions.iter().zip(&msg.last_actions) {
        assert_eq!(*a, Action::from_index(n).unwrap_or(Action::Stay));
        assert!(n > 4 || a.index() == usize::from(n));
    }
});
