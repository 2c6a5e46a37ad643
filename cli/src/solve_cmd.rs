//! `lsmdp solve`: one robot's plan at tick 0, exactly (all 48 hypotheses at
//! every node), for checking the math by hand.

use agents::SocialRobot;
use serde::Serialize;
use solver::bellman::max_q;
use world::{Goal, GroundedInteraction, RobotSpec};

use crate::app::flag;
use agents::args::PlannerArgs;
use runtime::console::emit;
use world::episode::parse_level;
use world::layout::LayoutArg;

/// `lsmdp solve` flags.
#[derive(clap::Args)]
pub(crate) struct SolveArgs {
    #[command(flatten)]
    layout: LayoutArg,
    /// The planning robot: 0 (yellow) or 1 (red).
    #[arg(long, value_parser = clap::value_parser!(u8).range(0..=1))]
    robot: u8,
    /// Its goals, one or two of water_tree, log_fire, log_saw.
    #[arg(long, value_name = "G1,G2", value_delimiter = ',', required = true)]
    goals: Vec<Goal>,
    /// A grounded interaction toward the other robot, TYPE@GOAL (repeatable).
    #[arg(long, value_name = "TYPE@GOAL")]
    social: Vec<GroundedInteraction>,
    /// Its reasoning level, 0..3.
    #[arg(long, value_parser = parse_level)]
    level: u8,
    /// The state, x0,y0,x1,y1,xw,yw,xl,yl.
    #[arg(long, value_name = "S", allow_hyphen_values = true)]
    state: String,
    #[command(flatten)]
    planner: PlannerArgs,
    /// Print one JSON line instead of text.
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct SolveJson {
    q: [f32; 5],
    v: f32,
    action: u8,
    sweeps: u32,
    residual: f32,
}

pub(crate) fn run(args: SolveArgs) -> anyhow::Result<()> {
    let layout = args.layout.load()?;
    let state = flag("--state", layout.parse_state(&args.state))?;
    let spec = RobotSpec {
        goals: distinct_goals(&args.goals)?,
        social: args.social.clone(),
        level: args.level,
    };
    let mut solver = args.planner.local_solver(&layout)?;
    let mut robot = SocialRobot::new(usize::from(args.robot), spec, args.planner.config(None));
    let plan = robot.plan(&mut solver, layout.index(&state))?;
    let out = SolveJson {
        q: plan.q,
        v: max_q(&plan.q),
        action: plan.action as u8,
        sweeps: plan.sweeps,
        residual: plan.residual,
    };
    if args.json {
        return Ok(emit(&format!("{}\n", serde_json::to_string(&out)?))?);
    }
    let stats = solver.stats();
    let q: Vec<String> = world::Action::ALL
        .iter()
        .map(|a| format!("{} {:.6}", a.name(), plan.q[a.index()]))
        .collect();
    Ok(emit(&format!(
        "Q: {}\nV = {:.6}, action {} ({}), own solve {} plain sweeps, residual {:.2e}\n\
         {} solves in all ({} answered from cache), {} plain sweeps and {} evaluation sweeps\n",
        q.join(", "),
        out.v,
        out.action,
        plan.action,
        plan.sweeps,
        plan.residual,
        stats.requests,
        stats.cached,
        stats.sweeps,
        stats.evaluations
    ))?)
}

/// One or two distinct goals.
fn distinct_goals(goals: &[Goal]) -> anyhow::Result<Vec<Goal>> {
    let distinct = goals.len() == 1 || (goals.len() == 2 && goals[0] != goals[1]);
    if !distinct {
        let names: Vec<&str> = goals.iter().map(|g| g.name()).collect();
        return Err(runtime::bad_input(format!(
            "--goals: expected one or two distinct goals, got {}",
            names.join(",")
        )));
    }
    Ok(goals.to_vec())
}
