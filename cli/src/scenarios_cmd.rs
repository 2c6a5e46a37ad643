//! `lsmdp scenarios list|show`: the paper's 180 scenarios, readable.

use std::path::PathBuf;

use clap::Subcommand;
use world::entity::ROBOT_NAMES;

use runtime::console::emit;
use world::scenario::{paper_scenario, paper_scenarios};
use world::{RobotSpec, Scenario};

#[derive(Subcommand)]
pub(crate) enum ScenariosCommand {
    /// One line per paper scenario: each robot's goals and interactions.
    List,
    /// One scenario in full: a paper scenario by number, or a scenario file.
    Show {
        /// The paper scenario's number, 1..180.
        #[arg(required_unless_present = "file", allow_negative_numbers = true)]
        number: Option<i64>,
        /// A scenario file instead (see scenarios/examples/).
        #[arg(long, value_name = "FILE", conflicts_with = "number")]
        file: Option<PathBuf>,
    },
}

pub(crate) fn run(cmd: ScenariosCommand) -> anyhow::Result<()> {
    match cmd {
        ScenariosCommand::List => {
            let mut out = format!("{:>3}  {:<58}  red\n", "id", "yellow");
            for (i, s) in paper_scenarios().iter().enumerate() {
                let (yellow, red) = (summary(&s.robots[0]), summary(&s.robots[1]));
                out.push_str(&format!("{:>3}  {yellow:<58}  {red}\n", i + 1));
            }
            emit(&out)?;
        }
        ScenariosCommand::Show { number, file } => {
            let scenario = match (number, file) {
                (_, Some(path)) => Scenario::load(&path)?,
                (Some(n), None) => paper_scenario(n)?,
                (None, None) => unreachable!("clap requires one"),
            };
            emit(&details(&scenario))?;
        }
    }
    Ok(())
}

/// `goals: a + b; social: kind@goal, ...` in one line.
fn summary(robot: &RobotSpec) -> String {
    let goals: Vec<&str> = robot.goals.iter().map(|g| g.name()).collect();
    let social: Vec<String> = robot.social.iter().map(|s| s.to_string()).collect();
    format!("{} | {}", goals.join("+"), social.join(", "))
}

fn details(s: &Scenario) -> String {
    let mut out = format!("{}\n", s.name);
    if let Some(layout) = &s.layout {
        out.push_str(&format!("  layout   {}\n", layout.display()));
    }
    out.push_str(&format!("  horizon  {} ticks\n", s.horizon));
    for (r, robot) in s.robots.iter().enumerate() {
        let other = ROBOT_NAMES[1 - r];
        out.push_str(&format!("  {} (robot {r}), level {}\n", ROBOT_NAMES[r], robot.level));
        let goals: Vec<&str> = robot.goals.iter().map(|g| g.name()).collect();
        out.push_str(&format!("    goals   {}\n", goals.join(", ")));
        for g in &robot.social {
            out.push_str(&format!(
                "    social  {} toward {other} when {other} pursues {}\n",
                g.kind, g.goal
            ));
        }
    }
    out
}
