//! The rules of one tick (docs/design.md §2): a hand-written case for every rule,
//! and properties over random states and joint actions.

use proptest::prelude::*;
use world::{Action, ClashDraw, Layout, State, step};

fn small() -> Layout {
    Layout::builtin("small").unwrap()
}

fn state(layout: &Layout, xy: [[i64; 2]; 4]) -> State {
    layout.state_from_xy(xy).unwrap()
}

/// `(p, coordinates, moved)` of every outcome, in order.
fn outcomes(layout: &Layout, s: [[i64; 2]; 4], a: [Action; 2]) -> Vec<(f32, [[u8; 2]; 4], [bool; 2])> {
    let s = state(layout, s);
    step(layout, &s, a)
        .as_slice()
        .iter()
        .map(|o| (o.p, layout.state_xy(&o.state), o.moved))
        .collect()
}

use Action::{Down, Left, Right, Stay, Up};

// The small world: tree (2,0), saw (0,1), fire (4,1); states are
// [yellow, red, water, log].

#[test]
fn free_moves_apply_together() {
    let l = small();
    let got = outcomes(&l, [[0, 4], [4, 4], [1, 2], [3, 2]], [Up, Left]);
    assert_eq!(got, vec![(1.0, [[0, 3], [3, 4], [1, 2], [3, 2]], [true, true])]);
}

#[test]
fn grid_edge_is_a_wall() {
    let l = small();
    for a in [Down, Left] {
        let got = outcomes(&l, [[0, 4], [4, 4], [1, 2], [3, 2]], [a, Stay]);
        assert_eq!(got, vec![(1.0, [[0, 4], [4, 4], [1, 2], [3, 2]], [false, false])]);
    }
}

#[test]
fn landmark_is_a_wall() {
    let l = small();
    let got = outcomes(&l, [[2, 1], [4, 4], [1, 2], [3, 2]], [Up, Stay]);
    assert_eq!(got, vec![(1.0, [[2, 1], [4, 4], [1, 2], [3, 2]], [false, false])]);
}

#[test]
fn push_moves_robot_and_object() {
    let l = small();
    let got = outcomes(&l, [[0, 2], [4, 4], [1, 2], [3, 3]], [Right, Stay]);
    assert_eq!(got, vec![(1.0, [[1, 2], [4, 4], [2, 2], [3, 3]], [true, false])]);
}

#[test]
fn push_into_landmark_or_off_grid_is_blocked() {
    let l = small();
    // Water under the tree, pushed up into it.
    let got = outcomes(&l, [[2, 2], [4, 4], [2, 1], [3, 2]], [Up, Stay]);
    assert_eq!(got, vec![(1.0, [[2, 2], [4, 4], [2, 1], [3, 2]], [false, false])]);
    // Water on the left edge, pushed off the grid.
    let got = outcomes(&l, [[1, 3], [4, 4], [0, 3], [3, 2]], [Left, Stay]);
    assert_eq!(got, vec![(1.0, [[1, 3], [4, 4], [0, 3], [3, 2]], [false, false])]);
}

#[test]
fn push_into_object_is_blocked() {
    let l = small();
    let got = outcomes(&l, [[0, 3], [4, 4], [1, 3], [2, 3]], [Right, Stay]);
    assert_eq!(got, vec![(1.0, [[0, 3], [4, 4], [1, 3], [2, 3]], [false, false])]);
}

#[test]
fn push_into_robot_is_blocked() {
    let l = small();
    // Red stands where the water would go; it moves away this tick, but moves
    // are checked against the state at the start of the tick.
    let got = outcomes(&l, [[0, 3], [2, 3], [1, 3], [3, 2]], [Right, Down]);
    assert_eq!(got, vec![(1.0, [[0, 3], [2, 4], [1, 3], [3, 2]], [false, true])]);
}

#[test]
fn both_robots_into_one_cell_clash() {
    let l = small();
    let got = outcomes(&l, [[1, 4], [3, 4], [1, 2], [3, 2]], [Right, Left]);
    assert_eq!(
        got,
        vec![
            (0.5, [[2, 4], [3, 4], [1, 2], [3, 2]], [true, false]),
            (0.5, [[1, 4], [2, 4], [1, 2], [3, 2]], [false, true]),
        ]
    );
}

#[test]
fn robot_cannot_enter_the_other_robots_cell() {
    let l = small();
    // Red moves on; yellow, behind it, is blocked by where red stood.
    let got = outcomes(&l, [[1, 4], [2, 4], [1, 2], [3, 2]], [Right, Right]);
    assert_eq!(got, vec![(1.0, [[1, 4], [3, 4], [1, 2], [3, 2]], [false, true])]);
    // Face to face, neither can pass.
    let got = outcomes(&l, [[1, 4], [2, 4], [1, 2], [3, 2]], [Right, Left]);
    assert_eq!(got, vec![(1.0, [[1, 4], [2, 4], [1, 2], [3, 2]], [false, false])]);
}

#[test]
fn both_pushing_one_object_clash() {
    let l = small();
    // Yellow pushes the water right, red pushes it up.
    let got = outcomes(&l, [[1, 3], [2, 4], [2, 3], [3, 1]], [Right, Up]);
    assert_eq!(
        got,
        vec![
            (0.5, [[2, 3], [2, 4], [3, 3], [3, 1]], [true, false]),
            (0.5, [[1, 3], [2, 3], [2, 2], [3, 1]], [false, true]),
        ]
    );
}

#[test]
fn push_into_the_cell_the_other_robot_enters_clash() {
    let l = small();
    // Yellow pushes the water into (2,3); red steps into (2,3).
    let got = outcomes(&l, [[0, 3], [3, 3], [1, 3], [3, 1]], [Right, Left]);
    assert_eq!(
        got,
        vec![
            (0.5, [[1, 3], [3, 3], [2, 3], [3, 1]], [true, false]),
            (0.5, [[0, 3], [2, 3], [1, 3], [3, 1]], [false, true]),
        ]
    );
}

#[test]
fn two_objects_pushed_into_one_cell_clash() {
    let l = small();
    // Yellow pushes the water right into (2,3); red pushes the log down into (2,3).
    let got = outcomes(&l, [[0, 3], [2, 1], [1, 3], [2, 2]], [Right, Down]);
    assert_eq!(got.len(), 2);
    assert_eq!(got[0], (0.5, [[1, 3], [2, 1], [2, 3], [2, 2]], [true, false]));
    assert_eq!(got[1], (0.5, [[0, 3], [2, 2], [1, 3], [2, 3]], [false, true]));
}

#[test]
fn clash_draw_is_reproducible_and_takes_both_sides() {
    let l = small();
    let s = state(&l, [[1, 4], [3, 4], [1, 2], [3, 2]]);
    let outcomes = step(&l, &s, [Right, Left]);
    let picks = |seed| {
        (0..200)
            .map(|t| ClashDraw::new(seed).pick(t, &outcomes).moved)
            .collect::<Vec<_>>()
    };
    assert_eq!(picks(7), picks(7));
    assert_ne!(picks(7), picks(8));
    let yellow_wins = picks(7).iter().filter(|m| m[0]).count();
    assert!((60..=140).contains(&yellow_wins), "yellow won {yellow_wins} of 200");
}

fn valid_state(layout: Layout) -> impl Strategy<Value = (Layout, State)> {
    (0..layout.num_states())
        .prop_map(move |i| (layout.clone(), layout.state(i)))
        .prop_filter("a valid state", |(l, s)| l.is_valid(s))
}

fn any_world() -> impl Strategy<Value = (Layout, State)> {
    prop_oneof![valid_state(Layout::builtin("tiny").unwrap()), valid_state(small())]
}

fn any_action() -> impl Strategy<Value = Action> {
    (0u8..5).prop_map(|i| Action::from_index(i).unwrap())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn outcomes_are_valid_states((l, s) in any_world(), a0 in any_action(), a1 in any_action()) {
        let out = step(&l, &s, [a0, a1]);
        let total: f32 = out.as_slice().iter().map(|o| o.p).sum();
        prop_assert_eq!(total, 1.0);
        for o in out.as_slice() {
            prop_assert!(l.is_valid(&o.state), "{:?}", o.state);
        }
    }

    #[test]
    fn robots_move_one_cell_or_stay((l, s) in any_world(), a0 in any_action(), a1 in any_action()) {
        let actions = [a0, a1];
        for o in step(&l, &s, actions).as_slice() {
            for (r, action) in actions.into_iter().enumerate() {
                if o.moved[r] {
                    prop_assert_eq!(Some(o.state.robots[r]), l.neighbour(s.robots[r], action));
                } else {
                    prop_assert_eq!(o.state.robots[r], s.robots[r]);
                }
            }
        }
    }

    #[test]
    fn objects_move_only_when_pushed((l, s) in any_world(), a0 in any_action(), a1 in any_action()) {
        let actions = [a0, a1];
        for o in step(&l, &s, actions).as_slice() {
            for k in 0..2 {
                let (before, after) = (s.objects[k], o.state.objects[k]);
                if before == after {
                    continue;
                }
                let pusher = (0..2).find(|&r| o.moved[r] && o.state.robots[r] == before);
                prop_assert!(pusher.is_some(), "object {} moved unpushed", k);
                prop_assert_eq!(Some(after), l.neighbour(before, actions[pusher.unwrap()]));
            }
        }
    }

    #[test]
    fn swapping_robots_mirrors_outcomes((l, s) in any_world(), a0 in any_action(), a1 in any_action()) {
        let key = |o: &world::Outcome| (o.state, o.moved, o.p.to_bits());
        let mut direct: Vec<_> = step(&l, &s, [a0, a1]).as_slice().iter().map(|o| {
            (o.state.swap_robots(), [o.moved[1], o.moved[0]], o.p.to_bits())
        }).collect();
        let mut mirrored: Vec<_> = step(&l, &s.swap_robots(), [a1, a0]).as_slice().iter().map(key).collect();
        direct.sort();
        mirrored.sort();
        prop_assert_eq!(direct, mirrored);
    }

    #[test]
    fn index_codec_round_trips((l, s) in any_world()) {
        prop_assert_eq!(l.state(l.index(&s)), s);
    }

    #[test]
    fn every_index_decodes_and_encodes_back(i in 0u32..390_625) {
        let l = small();
        prop_assert_eq!(l.index(&l.state(i)), i);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn successor_indices_are_steps_outcomes((l, s) in any_world()) {
        let all = world::successor_indices(&l, l.index(&s));
        for a0 in Action::ALL {
            for a1 in Action::ALL {
                let out = step(&l, &s, [a0, a1]);
                let o = out.as_slice();
                let want = [l.index(&o[0].state), l.index(&o[o.len() - 1].state)];
                prop_assert_eq!(all[a0.index() * 5 + a1.index()], want);
            }
        }
    }

    /// docs/design.md's definition, checked from the outside: two outcomes exactly
    /// when both moves applied together would put two entities in one cell or
    /// both push the same object.
    #[test]
    fn two_outcomes_exactly_on_a_clash((l, s) in any_world(), a0 in any_action(), a1 in any_action()) {
        let out = step(&l, &s, [a0, a1]);
        let o = out.as_slice();
        if o.len() == 2 {
            prop_assert!(o[0].moved == [true, false] && o[1].moved == [false, true]);
            let together = State {
                robots: [o[0].state.robots[0], o[1].state.robots[1]],
                objects: [0, 1].map(|k| {
                    if o[0].state.objects[k] != s.objects[k] { o[0].state.objects[k] } else { o[1].state.objects[k] }
                }),
            };
            let both_pushed = (0..2).any(|k| o[0].state.objects[k] != s.objects[k] && o[1].state.objects[k] != s.objects[k]);
            let e = together.entities();
            let collide = (0..4).any(|i| (i + 1..4).any(|j| e[i] == e[j]));
            prop_assert!(collide || both_pushed, "no clash in {:?}", together);
        } else {
            // Applied together, and the moves each robot made alone.
            let alone = [0, 1].map(|r| {
                let mut a = [Action::Stay; 2];
                a[r] = [a0, a1][r];
                step(&l, &s, a).as_slice()[0].moved[r]
            });
            prop_assert_eq!(o[0].moved, alone);
        }
    }
}
