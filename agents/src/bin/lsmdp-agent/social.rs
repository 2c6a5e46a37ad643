//! The social robot's driver: nested beliefs, plans through the shared solver.

use std::error::Error;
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
    solver: BusSolver<'a>,
    /// The tick last planned, and that plan's solve counts.
    planned: Option<(u32, TickPlan)>,
}

impl<'a> Social<'a> {
    /// Robot `me` of `episode`, asking the run's solver.
    pub fn new(
        bus: &'a Bus,
        episode: &ResolvedEpisode,
        me: usize,
        config: PlannerConfig,
        solve_timeout: Duration,
    ) -> Result<Social<'a>, Box<dyn Error>> {
        let spec = episode.scenario.robots[me].clone();
        eprintln!(
            "lsmdp-agent {me}: social robot, level {}, goals {:?}",
            spec.level, spec.goals
        );
        Ok(Social {
            layout: episode.layout.clone(),
            robot: SocialRobot::new(me, spec, config),
            solver: BusSolver::new(bus, solve_timeout)?,
            planned: None,
        })
    }
}

impl Driver for Social<'_> {
    /// Observes the last joint action, then plans and, for the latest state, acts.
    fn take(&mut self, msg: &WorldState, latest: bool, ports: &Ports) -> Result<bool, Box<dyn Error>> {
        if let Some((tick, plan)) = self.planned.take() {
            if msg.tick <= tick {
                // A state already taken in (history sent again): skip.
                self.planned = Some((tick, plan));
                return Ok(false);
            }
            if msg.tick == tick + 1 {
                // A robot the world defaulted did not choose its stay: nothing to learn from it.
                let imposed = msg.defaulted.map(|d| d != 0);
                self.robot.observe(last_actions(msg), imposed);
            } else {
                eprintln!(
                    "lsmdp-agent {}: missed ticks {}..{}; beliefs not updated for them, planning at tick {}",
                    self.robot.me(),
                    tick + 1,
                    msg.tick - 1,
                    msg.tick
                );
            }
            ports.send_telemetry(telemetry(&self.robot, msg.tick - 1, &plan))?;
        } else if msg.tick > 0 && self.robot.level() > 0 {
            // Joined mid-episode without the history: beliefs cannot be rebuilt.
            return Err(format!("joined at tick {} without the world's history", msg.tick).into());
        }
        if msg.done != 0 {
            return Ok(true);
        }
        let index = self.layout.index(&state_of(&self.layout, msg)?);
        let plan = loop {
            match self.robot.plan(&mut self.solver, index) {
                Ok(plan) => break plan,
                Err(SolveError::UnknownTable(id)) => {
                    eprintln!(
                        "lsmdp-agent {}: the solver lost table {id:016x}; planning from scratch",
                        self.robot.me()
                    );
                    self.robot.forget_tables();
                }
                Err(e) => return Err(e.into()),
            }
        };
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
