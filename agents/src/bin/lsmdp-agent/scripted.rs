//! The scripted robot's driver: a plan file, resolved into actions at the
//! episode's first state, played one per tick, then staying. It holds no
//! beliefs and says so on its telemetry.

use bus_schemas::process::ProcessError;
use std::path::Path;

use agents::Plan;
use bus_schemas::{Telemetry, WorldState};
use world::{Action, Layout};

use crate::{Driver, Ports, state_of};

/// A robot playing a plan.
pub struct Scripted {
    layout: Layout,
    me: usize,
    plan: Plan,
    /// The plan's actions, once resolved at tick 0.
    actions: Option<Vec<Action>>,
}

impl Scripted {
    /// Robot `me`, playing the plan file at `path` (checked now against the layout).
    pub fn new(layout: &Layout, me: usize, path: &Path) -> Result<Scripted, ProcessError> {
        let plan = Plan::load(path, layout)?;
        eprintln!("lsmdp-agent {me}: scripted robot, plan {}", path.display());
        Ok(Scripted {
            layout: layout.clone(),
            me,
            plan,
            actions: None,
        })
    }
}

impl Driver for Scripted {
    fn take(&mut self, msg: &WorldState, latest: bool, ports: &Ports) -> Result<bool, ProcessError> {
        if msg.tick > 0 {
            ports.no_beliefs(msg.tick - 1, Telemetry::SCRIPTED)?;
        }
        let actions = match &self.actions {
            Some(actions) => actions,
            None if msg.tick == 0 => {
                let start = state_of(&self.layout, msg)?;
                let actions = self.plan.resolve(&self.layout, &start, self.me)?;
                let names: Vec<&str> = actions.iter().map(|a| a.name()).collect();
                eprintln!(
                    "lsmdp-agent {}: the plan is {} actions: {}",
                    self.me,
                    names.len(),
                    names.join(" ")
                );
                self.actions.insert(actions)
            }
            None => return Err(format!("joined at tick {} without the world's history", msg.tick).into()),
        };
        if msg.done != 0 {
            return Ok(true);
        }
        if latest {
            let action = actions.get(msg.tick as usize).copied().unwrap_or(Action::Stay);
            ports.act(msg.tick, action)?;
        }
        Ok(false)
    }
}
