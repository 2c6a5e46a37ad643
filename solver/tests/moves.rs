//! The CPU backend's move codes decode to the world's own successors
//! (`world::successor_indices`) on every valid state of the tiny, small and
//! medium worlds, clashes included.

use solver::bellman::Model;
use solver::moves::{check, encode_all};
use world::Layout;

#[test]
fn move_codes_decode_to_the_world_successors_on_every_state() {
    for name in ["tiny", "small", "medium"] {
        let layout = Layout::builtin(name).unwrap();
        let model = Model::new(&layout);
        let codes = encode_all(&layout, model.valid());
        check(&layout, model.valid(), &codes).unwrap_or_else(|e| panic!("{name}: {e}"));
        // Clashes happen, so their bits are exercised.
        assert!(codes.iter().any(|c| c >> 16 != 0), "{name}: no clash anywhere");
    }
}

#[test]
fn a_wrong_code_is_caught() {
    let layout = Layout::builtin("tiny").unwrap();
    let model = Model::new(&layout);
    let mut codes = encode_all(&layout, model.valid());
    // A robot that could move recorded as staying.
    let k = codes.iter().position(|&c| c & 3 != 0).unwrap();
    codes[k] &= !3;
    let wrong = check(&layout, model.valid(), &codes).unwrap_err();
    assert_eq!(
        wrong.to_string(),
        format!(
            "state {}: its move code {:#010x} decodes to other successors",
            model.valid()[k],
            codes[k]
        )
    );
}
