//! The end rule (`world::end`): goals done (latched, the start included),
//! settled after K unchanged ticks, the tick cap, and the fixed length.

use world::{Action, EndReason, EndRule, EndWatch, Goal, Layout, RobotSpec, Scenario, State, step};

use Action::{Stay, Up};

fn small() -> Layout {
    Layout::builtin("small").unwrap()
}

/// Both robots want only the water at the tree.
fn water_only() -> Scenario {
    let robot = RobotSpec {
        goals: vec![Goal::WaterTree],
        social: vec![],
        level: 0,
    };
    Scenario {
        name: "water only".into(),
        robots: [robot.clone(), robot],
        layout: None,
        horizon: 40,
    }
}

fn state(layout: &Layout, xy: [[i64; 2]; 4]) -> State {
    layout.state_from_xy(xy).unwrap()
}

/// Plays `actions` from `start` (no clashes in these cases), feeding the watch.
fn play(layout: &Layout, watch: &mut EndWatch, start: State, actions: &[[Action; 2]]) -> Vec<Option<EndReason>> {
    let mut s = start;
    actions
        .iter()
        .map(|&a| {
            let next = step(layout, &s, a).as_slice()[0].state;
            let end = watch.see(layout, &s, &next);
            s = next;
            end
        })
        .collect()
}

#[test]
fn goals_done_when_the_last_goal_is_reached_and_says_who() {
    let l = small();
    // Yellow below the water; one push up puts the water beside the tree (2,0).
    let start = state(&l, [[2, 3], [4, 4], [2, 2], [3, 3]]);
    let mut watch = EndWatch::new(EndRule::default(), &water_only(), &l, &start, 40);
    let ends = play(&l, &mut watch, start, &[[Stay, Up], [Up, Stay]]);
    assert_eq!(ends, [None, Some(EndReason::GoalsDone)]);
    let achieved: Vec<_> = watch.achieved().collect();
    assert_eq!(achieved.len(), 1);
    assert_eq!((achieved[0].tick, achieved[0].by), (Some(1), Some(0)));
    assert!(watch.describe(&water_only()).contains("by yellow at tick 1"));
}

#[test]
fn a_goal_done_at_the_start_counts() {
    let l = small();
    let start = state(&l, [[0, 4], [4, 4], [2, 1], [3, 3]]);
    let mut watch = EndWatch::new(EndRule::default(), &water_only(), &l, &start, 40);
    assert_eq!(watch.achieved().next().unwrap().tick, None);
    assert_eq!(play(&l, &mut watch, start, &[[Up, Up]]), [Some(EndReason::GoalsDone)]);
}

#[test]
fn settled_after_k_unchanged_ticks_and_a_move_restarts_the_count() {
    let l = small();
    let start = l.start();
    let rule = EndRule {
        goals_done: true,
        settle_ticks: 3,
    };
    let mut watch = EndWatch::new(rule, &water_only(), &l, &start, 40);
    let ends = play(
        &l,
        &mut watch,
        start,
        &[
            [Stay, Stay],
            [Stay, Stay],
            [Up, Stay],
            [Stay, Stay],
            [Stay, Stay],
            [Stay, Stay],
        ],
    );
    assert_eq!(ends, [None, None, None, None, None, Some(EndReason::Settled)]);
    assert_eq!(watch.ticks(), 6);
    // Once over, it stays over.
    assert_eq!(watch.see(&l, &start, &start), Some(EndReason::Settled));
    assert_eq!(watch.ticks(), 6);
}

#[test]
fn the_cap_ends_what_nothing_else_does() {
    let l = small();
    let start = l.start();
    let mut watch = EndWatch::new(EndRule::default(), &water_only(), &l, &start, 2);
    assert_eq!(
        play(&l, &mut watch, start, &[[Up, Up], [Up, Up]]),
        [None, Some(EndReason::MaxTicks)]
    );
}

#[test]
fn a_fixed_length_ignores_goals_and_standstills() {
    let l = small();
    let start = state(&l, [[0, 4], [4, 4], [2, 1], [3, 3]]);
    let mut watch = EndWatch::new(EndRule::fixed(), &water_only(), &l, &start, 7);
    let ends = play(&l, &mut watch, start, &[[Stay, Stay]; 7]);
    assert_eq!(ends[..6], [None; 6]);
    assert_eq!(ends[6], Some(EndReason::MaxTicks));
}

#[test]
fn a_record_replays_to_the_same_end() {
    let l = small();
    let start = state(&l, [[2, 3], [4, 4], [2, 2], [3, 3]]);
    let mut live = EndWatch::new(EndRule::default(), &water_only(), &l, &start, 40);
    let mut s = start;
    let mut ticks = Vec::new();
    for (t, a) in [[Stay, Up], [Up, Stay]].into_iter().enumerate() {
        let next = step(&l, &s, a).as_slice()[0].state;
        let end = live.see(&l, &s, &next);
        ticks.push(world::record::Tick {
            tick: t as u32,
            state: l.state_flat(&s),
            actions: a.map(|x| x as u8),
            defaulted: [false; 2],
            next_state: l.state_flat(&next),
            clash: false,
            beliefs: [None, None],
            solves: Default::default(),
            end,
        });
        s = next;
    }
    let replayed = EndWatch::replay(EndRule::default(), &water_only(), &l, &ticks).unwrap();
    assert_eq!(replayed.ended(), live.ended());
    assert_eq!(replayed.describe(&water_only()), live.describe(&water_only()));
}
