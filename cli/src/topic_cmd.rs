//! `lsmdp topic list|echo|hz` and `lsmdp runs`: a live run's bus looked
//! at from outside, as `ros2 topic` and `ros2 node list` do.

use std::time::Duration;

use bus_schemas::introspect::{Topic, live_runs, processes, services};
use clap::Subcommand;
use inspect::topic::{Rate, Subscription};

use runtime::console::emit;

/// `lsmdp topic …`.
#[derive(Subcommand)]
pub(crate) enum TopicCommand {
    /// The services of the run with this bus prefix.
    List {
        /// The run's bus prefix (`lsmdp runs` lists them).
        #[arg(value_parser = bus_schemas::parse_prefix)]
        prefix: String,
    },
    /// Print a topic's messages as they pass, until the run ends.
    Echo {
        /// The run's bus prefix.
        #[arg(value_parser = bus_schemas::parse_prefix)]
        prefix: String,
        /// The topic, e.g. lsmdp/world/state.
        service: String,
        /// One JSON object a line instead of Rust values.
        #[arg(long)]
        json: bool,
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
        TopicCommand::List { prefix } => {
            let found = services(&prefix)?;
            if found.is_empty() {
                return Err(runtime::bad_input(format!(
                    "no services under bus prefix {prefix} (`lsmdp runs` lists the live runs)"
                )));
            }
            let mut text = String::new();
            for s in found {
                text.push_str(&format!("{:<32} {}\n", s.name, s.pattern));
            }
            emit(&text)?;
        }
        TopicCommand::Echo {
            prefix,
            service,
            json,
            count,
        } => {
            let topic = Topic::parse(&service).map_err(runtime::bad_input)?;
            let mut sub = Subscription::open(&prefix, topic, "topic-echo").map_err(runtime::bad_input)?;
            let mut shown = 0u64;
            while let Some(messages) = sub.poll().map_err(anyhow::Error::msg)? {
                for m in messages {
                    let line = if json { m.json.to_string() } else { m.debug };
                    emit(&format!("{line}\n"))?;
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

/// `lsmdp runs`: the live runs, their processes and their tick.
pub(crate) fn runs() -> anyhow::Result<()> {
    let prefixes = live_runs();
    if prefixes.is_empty() {
        return Ok(emit("no live runs\n")?);
    }
    let mut text = String::new();
    for prefix in prefixes {
        let live = processes(&prefix)?;
        let names: Vec<String> = live.iter().map(|p| format!("{} ({})", p.name, p.pid)).collect();
        let tick = latest_tick(&prefix).map_or_else(|| "no tick yet".to_string(), |(t, h)| format!("tick {t} of {h}"));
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
    let tick = last.json.get("tick")?.as_u64()?;
    let horizon = last.json.get("horizon")?.as_u64()?;
    Some((u32::try_from(tick).ok()?, u32::try_from(horizon).ok()?))
}
