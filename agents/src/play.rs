//! One tick of an episode played in one process: both social robots plan,
//! the world takes the joint action, both update their beliefs, and the
//! record line is made. `lsmdp play` and the recognition experiment's
//! episodes run exactly this, so their records are the same kind of thing.

use solver::SolveError;
use world::Episode;
use world::record::{Belief, Solves, Tick};

use crate::belief::Marginals;
use crate::social::{SocialRobot, SolveService, TickPlan};

/// What one played tick gave.
pub struct PlayedTick {
    /// Its record line.
    pub tick: Tick,
    /// Each robot's plan.
    pub plans: [TickPlan; 2],
    /// Each robot's belief about the other after the tick (none at level 0).
    pub beliefs: [Option<Marginals>; 2],
}

/// Plays one tick of `episode` with `robots` (yellow, red), both planning
/// through `solver`.
pub fn play_tick(
    robots: &mut [SocialRobot; 2],
    solver: &mut dyn SolveService,
    episode: &mut Episode,
) -> Result<PlayedTick, SolveError> {
    let layout = episode.layout().clone();
    let index = layout.index(&episode.state());
    let yellow = robots[0].plan(solver, index)?;
    let red = robots[1].plan(solver, index)?;
    let plans = [yellow, red];
    let actions = [plans[0].action, plans[1].action];
    let outcome = episode.advance(actions);
    for robot in robots.iter_mut() {
        robot.observe(actions, [false; 2]);
    }
    let beliefs = robots.each_ref().map(|r| r.marginals());
    let tick = Tick::played(
        episode.tick() - 1,
        &layout,
        actions,
        [false; 2],
        &outcome,
        beliefs
            .clone()
            .map(|b| b.map(|m| Belief::from_marginals(m.goals, m.interactions, m.held))),
        [0, 1].map(|r| Solves {
            asked: plans[r].solves,
            cached: plans[r].cached,
        }),
    );
    Ok(PlayedTick { tick, plans, beliefs })
}
