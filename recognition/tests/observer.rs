//! The LSMDP observer over a recorded episode: in Yellow's seat at Yellow's
//! level it is Yellow's own belief, bit for bit; at level 1 its ties are
//! bitwise.

use agents::play::play_tick;
use agents::{PlannerConfig, SocialRobot};
use recognition::experiment::{belief_arrays, episode_states, recorded_readings};
use recognition::observe::{IpObserver, LsmdpObserver, Observer, Rows};
use recognition::protocol::{IpVariant, Robot};
use solver::{CpuBackend, Solver};
use world::{Action, Episode, Layout};

fn solver(layout: &Layout) -> Solver<CpuBackend> {
    Solver::new(CpuBackend::new(layout, 1).unwrap(), 1 << 30)
}

#[test]
fn the_matched_observer_of_red_is_yellows_recorded_belief_bit_for_bit() {
    let layout = Layout::builtin("tiny").unwrap();
    let mut scenario = world::scenario::paper_scenario(77).unwrap();
    scenario.robots[0].level = 2;
    scenario.robots[1].level = 1;
    let config = PlannerConfig::default();
    let mut robots = [0, 1].map(|r| SocialRobot::new(r, scenario.robots[r].clone(), config));
    let mut episode = Episode::new(&layout, 5);
    let mut shared = solver(&layout);
    let ticks: Vec<_> = (0..8)
        .map(|_| play_tick(&mut robots, &mut shared, &mut episode).unwrap().tick)
        .collect();

    // A fresh solver, the record only: Yellow's seat, Yellow's level, target Red.
    let mut own = solver(&layout);
    let mut observer = LsmdpObserver::new(Robot::Red, 2, config);
    let recorded = recorded_readings(&ticks, Robot::Yellow);
    assert_eq!(observer.reading(), recorded[0], "the uniform prior at t = 0");
    let states = episode_states(&layout, &ticks).unwrap();
    for (t, (tick, state)) in ticks.iter().zip(&states).enumerate() {
        observer.before(&mut own, layout.index(state)).unwrap();
        observer.after(tick.actions.map(|a| Action::from_index(a).unwrap()), tick.defaulted);
        let m = observer.marginals();
        let belief = tick.beliefs[0].as_ref().unwrap();
        let (goals, rows) = belief_arrays(belief);
        assert_eq!(m.goals.map(f64::to_bits), goals.map(f64::to_bits), "goals at tick {t}");
        for (mine, recorded) in m.interactions.iter().zip(&rows) {
            assert_eq!(
                mine.map(f64::to_bits),
                recorded.map(f64::to_bits),
                "interactions at tick {t}"
            );
        }
        assert_eq!(m.held, belief.held);
        let mine = observer.reading();
        assert_eq!(mine.interaction, recorded[t + 1].interaction, "reading at tick {t}");
        assert_eq!(mine.p_none.to_bits(), recorded[t + 1].p_none.to_bits());
    }

    // Red is at level 1: conflict and competition have one solve, so their
    // posteriors are equal to the bit on every goal at every tick.
    for r in &recorded {
        let Rows::Grounded(rows) = r.interaction else {
            panic!("grounded")
        };
        for row in rows {
            assert_eq!(row[1].to_bits(), row[2].to_bits(), "{row:?}");
        }
    }
}

#[test]
fn inverse_planning_ties_conflict_and_competition_and_learns_something() {
    let layout = Layout::builtin("tiny").unwrap();
    let scenario = world::scenario::paper_scenario(1).unwrap();
    let config = PlannerConfig::default();
    let mut robots = [0, 1].map(|r| SocialRobot::new(r, scenario.robots[r].clone(), config));
    let mut episode = Episode::new(&layout, 1);
    let mut solver = solver(&layout);
    let mut ip = IpObserver::new(Robot::Yellow, IpVariant::Level1, config.tol, config.max_sweeps);
    for _ in 0..6 {
        let state = layout.index(&episode.state());
        let tick = play_tick(&mut robots, &mut solver, &mut episode).unwrap().tick;
        ip.before(&mut solver, state).unwrap();
        ip.after(tick.actions.map(|a| Action::from_index(a).unwrap()), tick.defaulted);
        let Rows::Ungrounded(q) = ip.reading().interaction else {
            panic!("ungrounded")
        };
        assert_eq!(
            q[1].to_bits(),
            q[2].to_bits(),
            "conflict and competition share a solve: {q:?}"
        );
        assert!((q.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }
    let r = ip.reading();
    assert!(
        r.goal_pair.unwrap().iter().any(|&p| (p - 1.0 / 3.0).abs() > 1e-3),
        "goal inference moved"
    );
}
