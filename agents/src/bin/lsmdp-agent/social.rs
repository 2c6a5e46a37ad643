//! The social robot's driver: nested beliefs, plans through the shared solver.

use bus_schemas::process::ProcessError;
use std::time::Duration;

use agents::bus_solver::BusSolver;
use agents::{PlannerConfig, SocialRobot, TickPlan};
use bus_schemas::{Bus, SCHEMA_VERSION, Telemetry, WorldState};
use solver::SolveError;
use world::{Layout, ResolvedEpisode};

use crate::{Driver, Ports, last_actions, state_of};

/// A [`SocialRobot`] on the bus.
pub struct Social<'a> {
    layout: Layout,
    robot: SocialRobot,
    /// Who the robot is and how it plans, to build it again.
    spec: world::RobotSpec,
    config: PlannerConfig,
    solver: BusSolver<'a>,
    /// The tick last planned, and that plan's solve counts.
    planned: Option<(u32, TickPlan)>,
    /// Every state planned at, in order: what a rebuild replays.
    history: Vec<WorldState>,
}

/// Rebuilds in a row after which a robot gives up (a solver that keeps losing tables).
const MAX_REBUILDS: u32 = 3;

impl<'a> Social<'a> {
    /// Robot `me` of `episode`, asking the run's solver.
    pub fn new(
        bus: &'a Bus,
        episode: &ResolvedEpisode,
        me: usize,
        config: PlannerConfig,
        solve_timeout: Duration,
    ) -> Result<Social<'a>, ProcessError> {
        let spec = episode.scenario.robots[me].clone();
        eprintln!(
            "lsmdp-agent {me}: social robot, level {}, goals {:?}",
            spec.level, spec.goals
        );
        Ok(Social {
            layout: episode.layout.clone(),
            robot: SocialRobot::new(me, spec.clone(), config),
            spec,
            config,
            solver: BusSolver::new(bus, solve_timeout)?,
            planned: None,
            history: Vec::new(),
        })
    }

    /// Takes in the joint action that led to `msg`, when `msg` follows the
    /// tick planned at before (`after`).
    fn observe(&mut self, msg: &WorldState, after: Option<u32>) {
        if after.is_some_and(|t| msg.tick == t + 1) {
            // A robot the world defaulted did not choose its stay: nothing to learn from it.
            let imposed = msg.defaulted.map(|d| d != 0);
            self.robot.observe(last_actions(msg), imposed);
        }
    }

    /// Plans at `msg`'s state.
    fn plan_at(&mut self, msg: &WorldState) -> Result<TickPlan, PlanError> {
        let index = self.layout.index(&state_of(&self.layout, msg)?);
        Ok(self.robot.plan(&mut self.solver, index)?)
    }

    /// A fresh robot taken through every state planned at so far, then
    /// `current`'s joint action: the solver lost tables (it restarted), and
    /// the same requests in the same order give the same tables again, so the
    /// beliefs are the same too.
    fn rebuild(&mut self, current: &WorldState) -> Result<(), PlanError> {
        self.robot = SocialRobot::new(self.robot.me(), self.spec.clone(), self.config);
        let mut after = None;
        for k in 0..self.history.len() {
            let msg = self.history[k];
            self.observe(&msg, after);
            self.plan_at(&msg)?;
            after = Some(msg.tick);
        }
        self.observe(current, after);
        Ok(())
    }
}

/// Why a robot could not plan at a state.
#[derive(Debug, thiserror::Error)]
enum PlanError {
    /// The world's message does not fit the layout.
    #[error(transparent)]
    State(#[from] agents::wire::InvalidWorldState),
    /// The solver did not solve.
    #[error(transparent)]
    Solve(#[from] SolveError),
}

impl PlanError {
    /// The robot's end: a request the solver refuses as too big or as
    /// invalid would be refused again after a restart, so the robot cannot
    /// go on; anything else is a failure a restart may mend.
    fn ended(self) -> ProcessError {
        match self {
            PlanError::Solve(refused @ (SolveError::OutOfMemory(_) | SolveError::Invalid(_))) => {
                ProcessError::cannot_go_on(refused)
            }
            other => other.into(),
        }
    }
}

impl Driver for Social<'_> {
    /// Observes the last joint action, then plans and, for the latest state, acts.
    fn take(&mut self, msg: &WorldState, latest: bool, ports: &Ports) -> Result<bool, ProcessError> {
        let previous = self.planned.take();
        if let Some((tick, _)) = &previous {
            if msg.tick <= *tick {
                // A state already taken in (history sent again): skip.
                self.planned = previous;
                return Ok(false);
            }
            if msg.tick > tick + 1 {
                eprintln!(
                    "lsmdp-agent {}: missed ticks {}..{}; beliefs not updated for them, planning at tick {}",
                    self.robot.me(),
                    tick + 1,
                    msg.tick - 1,
                    msg.tick
                );
            }
        } else if msg.tick > 0 && self.robot.level() > 0 {
            // Joined mid-episode without the history: beliefs cannot be rebuilt.
            return Err(format!("joined at tick {} without the world's history", msg.tick).into());
        }
        self.observe(msg, previous.as_ref().map(|p| p.0));
        if let Some((_, plan)) = &previous {
            ports.send_telemetry(telemetry(&self.robot, msg.tick - 1, plan))?;
        }
        if msg.done != 0 {
            return Ok(true);
        }
        let mut rebuilds = 0;
        let plan = loop {
            match self.plan_at(msg) {
                Ok(plan) => break plan,
                // The solver no longer holds a table it named.
                Err(e @ PlanError::Solve(SolveError::UnknownTable(_))) if rebuilds < MAX_REBUILDS => {
                    rebuilds += 1;
                    eprintln!(
                        "lsmdp-agent {}: {e}: the solver lost its tables; solving the {} ticks so far again",
                        self.robot.me(),
                        self.history.len()
                    );
                    self.rebuild(msg).map_err(PlanError::ended)?;
                }
                Err(e) => return Err(e.ended()),
            }
        };
        self.history.push(*msg);
        if latest {
            ports.act(msg.tick, plan.action)?;
        }
        self.planned = Some((msg.tick, plan));
        Ok(false)
    }
}

fn telemetry(robot: &SocialRobot, tick: u32, plan: &TickPlan) -> Telemetry {
    let marginals = robot.marginals();
    Telemetry {
        schema: SCHEMA_VERSION,
        robot: robot.me() as u32,
        tick,
        kind: Telemetry::SOCIAL,
        level: u32::from(robot.level()),
        has_belief: u32::from(marginals.is_some()),
        held: marginals.as_ref().map_or(0, |m| m.held as u32),
        solves_asked: plan.solves as u32,
        solves_cached: plan.cached as u32,
        reserved: 0,
        goals: marginals.as_ref().map_or([0.0; 3], |m| m.goals),
        interactions: marginals.as_ref().map_or([[0.0; 6]; 3], |m| m.interactions),
    }
}
