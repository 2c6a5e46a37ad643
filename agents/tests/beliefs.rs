//! The nested belief model over real episodes on the tiny world.

use agents::hypothesis::GOAL_PAIRS;
use agents::{Marginals, PlannerConfig, SocialRobot};
use solver::solver::DEFAULT_BUDGET_BYTES;
use solver::{CpuBackend, Solver};
use world::distance::solo_push;
use world::scenario::paper_scenario;
use world::{Action, DistanceTables, Episode, Goal, Layout, RobotSpec, State};

fn tiny() -> Layout {
    Layout::builtin("tiny").unwrap()
}

fn solver(layout: &Layout) -> Solver<CpuBackend> {
    Solver::new(CpuBackend::new(layout, 2).unwrap(), DEFAULT_BUDGET_BYTES)
}

/// Paper scenario 77 with both robots social, at `levels`; each robot's
/// marginals after every tick.
fn social_episode(levels: [u8; 2], ticks: usize) -> Vec<[Option<Marginals>; 2]> {
    let layout = tiny();
    let scenario = paper_scenario(77).unwrap();
    let mut solver = solver(&layout);
    let mut robots = [0, 1].map(|r| {
        let spec = RobotSpec {
            level: levels[r],
            ..scenario.robots[r].clone()
        };
        SocialRobot::new(r, spec, PlannerConfig::default())
    });
    let mut episode = Episode::new(&layout, 1);
    let mut history = Vec::new();
    for _ in 0..ticks {
        let index = layout.index(&episode.state());
        let actions = [0, 1].map(|r| robots[r].plan(&mut solver, index).unwrap().action);
        episode.advance(actions);
        robots.iter_mut().for_each(|r| r.observe(actions, [false; 2]));
        history.push(robots.each_ref().map(|r| r.marginals()));
    }
    history
}

#[test]
fn the_solves_a_robot_expects_are_the_solves_its_plan_makes() {
    let layout = tiny();
    let scenario = paper_scenario(77).unwrap();
    let mut solver = solver(&layout);
    let mut episode = Episode::new(&layout, 1);
    let mut robots = [2u8, 1].map(|level| {
        let spec = RobotSpec {
            level,
            ..scenario.robots[usize::from(level == 1)].clone()
        };
        SocialRobot::new(usize::from(level == 1), spec, PlannerConfig::default())
    });
    // Before the first tick every node holds all 48 hypotheses.
    assert_eq!(robots.each_ref().map(SocialRobot::solves_next_plan), [97, 49]);
    for _ in 0..3 {
        let index = layout.index(&episode.state());
        let expected = robots.each_ref().map(SocialRobot::solves_next_plan);
        let plans = robots.each_mut().map(|r| r.plan(&mut solver, index).unwrap());
        assert_eq!(plans.each_ref().map(|p| p.solves), expected);
        let actions = plans.map(|p| p.action);
        episode.advance(actions);
        robots.iter_mut().for_each(|r| r.observe(actions, [false; 2]));
    }
}

fn spread(row: &[f64; 6]) -> f64 {
    let max = row.iter().copied().fold(f64::MIN, f64::max);
    let min = row.iter().copied().fold(f64::MAX, f64::min);
    max - min
}

#[test]
fn level_1_interaction_posterior_stays_uniform_level_2_does_not() {
    let history = social_episode([2, 1], 8);
    for (t, [yellow, red]) in history.iter().enumerate() {
        let red = red.as_ref().expect("red is level 1");
        for row in &red.interactions {
            assert!(spread(row) < 1e-12, "tick {t}: red's interaction posterior {row:?}");
        }
        assert!(yellow.is_some());
    }
    let last = history.last().unwrap()[0].as_ref().unwrap();
    let moved = last.interactions.iter().map(spread).fold(0.0, f64::max);
    assert!(
        moved > 0.02,
        "yellow's (level 2) interaction posterior stayed flat: {:?}",
        last.interactions
    );
}

#[test]
fn level_0_robot_holds_no_beliefs() {
    let history = social_episode([0, 1], 2);
    assert!(history.iter().all(|[yellow, red]| yellow.is_none() && red.is_some()));
}

/// The action that brings `goal` closest for a robot alone (lowest index on ties).
fn shortest_route_step(layout: &Layout, d: &DistanceTables, s: &State, robot: usize, goal: Goal) -> Action {
    let object = s.objects[goal.object().index()];
    let cost = |a: Action| {
        let (r, o) = solo_push(layout, s.robots[robot], object, a);
        d.distance(goal, r, o).unwrap_or(u16::MAX)
    };
    Action::ALL.into_iter().min_by_key(|&a| cost(a)).unwrap()
}

#[test]
fn goal_posterior_finds_a_robot_walking_its_goals_routes() {
    let layout = tiny();
    let d = DistanceTables::new(&layout);
    let mut solver = solver(&layout);
    let true_goals = [Goal::WaterTree, Goal::LogFire];
    // Yellow wants only the water at the tree, so it leaves red's log alone.
    let spec = RobotSpec {
        goals: vec![Goal::WaterTree],
        social: vec![],
        level: 1,
    };
    let mut yellow = SocialRobot::new(0, spec, PlannerConfig::default());
    let mut episode = Episode::new(&layout, 1);
    for _ in 0..14 {
        let s = episode.state();
        let a0 = yellow.plan(&mut solver, layout.index(&s)).unwrap().action;
        // Red walks the shortest route of its first unmet goal, then stays.
        let a1 = true_goals
            .iter()
            .find(|g| !g.is_satisfied(&layout, &s))
            .map_or(Action::Stay, |&g| shortest_route_step(&layout, &d, &s, 1, g));
        episode.advance([a0, a1]);
        yellow.observe([a0, a1], [false; 2]);
    }
    assert!(true_goals.iter().all(|g| g.is_satisfied(&layout, &episode.state())));
    let m = yellow.marginals().unwrap();
    let best = (0..3)
        .max_by(|&a, &b| m.goal_pairs[a].total_cmp(&m.goal_pairs[b]))
        .unwrap();
    assert_eq!(GOAL_PAIRS[best], true_goals, "goal-pair posterior {:?}", m.goal_pairs);
}

#[test]
fn an_imposed_action_teaches_nothing_about_the_robot_that_did_not_choose_it() {
    let layout = tiny();
    let scenario = paper_scenario(77).unwrap();
    let mut solver = solver(&layout);
    let spec = RobotSpec {
        level: 2,
        ..scenario.robots[0].clone()
    };
    let start = layout.index(&Episode::new(&layout, 1).state());
    let mut planned = || {
        let mut yellow = SocialRobot::new(0, spec.clone(), PlannerConfig::default());
        yellow.plan(&mut solver, start).unwrap();
        yellow
    };
    let (mut imposed, mut chosen) = (planned(), planned());
    let before = imposed.marginals();
    // Red "stayed" because the world defaulted it: yellow's belief about red
    // (its top node) keeps its prior.
    imposed.observe([Action::Up, Action::Stay], [false, true]);
    assert_eq!(imposed.marginals(), before);
    chosen.observe([Action::Up, Action::Stay], [false, false]);
    assert_ne!(chosen.marginals(), before);
}
