//! `lsmdp topic list|echo|hz` and `lsmdp runs`: a live run's bus looked
//! at from outside, as `ros2 topic` and `ros2 node list` do.

use std::time::Duration;

use bus_schemas::introspect::{Topic, live_runs, processes, services};
use clap::Subcommand;
use inspect::topic::{Rate, Subscription};
use serde_json::json;

use runtime::console::emit;

/// `lsmdp topic …`.
#[derive(Subcommand)]
pub(crate) enum TopicCommand {
    /// The services of the run with this bus prefix.
    List {
        /// The run's bus prefix (`lsmdp runs` lists them).
        #[arg(value_parser = bus_schemas::parse_prefix)]
        prefix: String,
        /// One JSON array of {name, pattern} objects instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Print a topic's messages as they pass, one JSON object a line, until the run ends.
    Echo {
        /// The run's bus prefix.
        #[arg(value_parser = bus_schemas::parse_prefix)]
        prefix: String,
        /// The topic, e.g. lsmdp/world/state.
        service: String,
        /// Stop after this many messages.
        #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
        count: Option<u64>,
    },
    /// Print a topic's message rate every window, until the run ends.
    Hz {
        /// The run's bus prefix.
        #[arg(value_parser = bus_schemas::parse_prefix)]
        prefix: String,
        /// The topic, e.g. lsmdp/world/state.
        service: String,
        /// Seconds per printed rate.
        #[arg(long, default_value_t = 1.0, value_parser = parse_window)]
        window: f64,
    },
}

fn parse_window(text: &str) -> Result<f64, world::flag::FlagValueError> {
    world::flag::number(
        text,
        |w: &f64| w.is_finite() && (0.1..=3600.0).contains(w),
        "a window from 0.1 to 3600 seconds",
    )
}

pub(crate) fn run(cmd: TopicCommand) -> anyhow::Result<()> {
    match cmd {
        TopicCommand::List { prefix, json } => {
            let found = services(&prefix)?;
            if found.is_empty() {
                return Err(runtime::bad_input(format!(
                    "no services under bus prefix {prefix} (`lsmdp runs` lists the live runs)"
                )));
            }
            let text = if json {
                let list: Vec<_> = found
                    .iter()
                    .map(|s| json!({"name": s.name, "pattern": s.pattern}))
                    .collect();
                format!("{}\n", serde_json::Value::from(list))
            } else {
                found
                    .iter()
                    .map(|s| format!("{:<32} {}\n", s.name, s.pattern))
                    .collect()
            };
            emit(&text)?;
        }
        TopicCommand::Echo { prefix, service, count } => {
            let topic = Topic::parse(&service).map_err(runtime::bad_input)?;
            let mut sub = Subscription::open(&prefix, topic, "topic-echo").map_err(runtime::bad_input)?;
            let mut shown = 0u64;
            while let Some(messages) = sub.poll().map_err(anyhow::Error::msg)? {
                for m in messages {
                    emit(&format!("{m}\n"))?;
                    shown += 1;
                    if count.is_some_and(|c| shown >= c) {
                        return Ok(());
                    }
                }
            }
        }
        TopicCommand::Hz {
            prefix,
            service,
            window,
        } => {
            let topic = Topic::parse(&service).map_err(runtime::bad_input)?;
            let mut sub = Subscription::open(&prefix, topic, "topic-hz").map_err(runtime::bad_input)?;
            let mut rate = Rate::new(Duration::from_secs_f64(window));
            while let Some(messages) = sub.poll().map_err(anyhow::Error::msg)? {
                if let Some(line) = rate.count(messages.len()) {
                    emit(&format!("{service}: {line}\n"))?;
                }
            }
            emit(&format!("{service}: {}\n", rate.summary()))?;
        }
    }
    Ok(())
}

/// `lsmdp runs` flags.
#[derive(clap::Args)]
pub(crate) struct RunsArgs {
    /// One JSON array of {prefix, tick, horizon, processes: [{name, pid}]}
    /// objects instead of text (tick and horizon null before the first tick).
    #[arg(long)]
    json: bool,
}

/// `lsmdp runs`: the live runs, their processes and their tick.
pub(crate) fn runs(args: RunsArgs) -> anyhow::Result<()> {
    let mut found = Vec::new();
    for prefix in live_runs() {
        let live = processes(&prefix)?;
        let tick = latest_tick(&prefix);
        found.push((prefix, tick, live));
    }
    if args.json {
        let list: Vec<_> = found
            .iter()
            .map(|(prefix, tick, live)| {
                let processes: Vec<_> = live.iter().map(|p| json!({"name": p.name, "pid": p.pid})).collect();
                json!({"prefix": prefix, "tick": tick.map(|(t, _)| t), "horizon": tick.map(|(_, h)| h),
                    "processes": processes})
            })
            .collect();
        return Ok(emit(&format!("{}\n", serde_json::Value::from(list)))?);
    }
    if found.is_empty() {
        return Ok(emit("no live runs\n")?);
    }
    let mut text = String::new();
    for (prefix, tick, live) in found {
        let names: Vec<String> = live.iter().map(|p| format!("{} ({})", p.name, p.pid)).collect();
        let tick = tick.map_or_else(|| "no tick yet".to_string(), |(t, h)| format!("tick {t} of {h}"));
        text.push_str(&format!("{prefix}  {tick}  {}\n", names.join(", ")));
    }
    Ok(emit(&text)?)
}

/// The run's latest state: its tick and horizon.
fn latest_tick(prefix: &str) -> Option<(u32, u32)> {
    let mut sub = Subscription::open(prefix, Topic::WorldState, "runs").ok()?;
    // The world hands its history to a new subscriber at its next wait or tick.
    let mut last = None;
    for _ in 0..6 {
        last = sub.poll().ok()??.pop().or(last);
    }
    let last = last?;
    let tick = last.get("tick")?.as_u64()?;
    let horizon = last.get("horizon")?.as_u64()?;
    Some((u32::try_from(tick).ok()?, u32::try_from(horizon).ok()?))
}
