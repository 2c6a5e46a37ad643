//! `lsmdp view`: the web viewer over a record, or following a live run;
//! and `--view` of `run` and `launch`, the same page during the run.

use std::path::PathBuf;
use std::sync::Arc;

use inspect::Recording;
use inspect::live::{Assembler, Attached, FollowError, Followed};
use inspect::viewer::{Ending, Feed, Meta, Viewer};
use world::Layout;

use runtime::console::emit;
use runtime::launch_file::LaunchFile;

/// How long `view --live` waits for a run that has not joined its bus yet.
const RUN_APPEARS_WITHIN: std::time::Duration = std::time::Duration::from_secs(5);

/// `lsmdp view` flags.
#[derive(clap::Args)]
pub(crate) struct ViewArgs {
    /// The record to replay (`.jsonl` or `.mcap`).
    #[arg(required_unless_present = "live", conflicts_with = "live")]
    record: Option<PathBuf>,
    /// Follow the run going on with this bus prefix (`lsmdp runs` lists them).
    #[arg(long, value_name = "PREFIX", value_parser = bus_schemas::parse_prefix)]
    live: Option<String>,
    /// The layout [default: the record's; live: the run's, which this must be
    /// when given (it is followed on when a run sends no header)].
    #[arg(long, value_name = "FILE")]
    layout: Option<PathBuf>,
    /// The address to serve on.
    #[arg(long, default_value = "127.0.0.1")]
    bind: String,
    /// The port to serve on (0: any free one).
    #[arg(long, default_value_t = 8000)]
    port: u16,
}

/// `--view` of `run` and `launch`.
#[derive(clap::Args, Clone, Debug)]
pub(crate) struct LiveViewArgs {
    /// Serve the web viewer while the episode runs, updated every tick from the bus.
    #[arg(long)]
    view: bool,
    /// The viewer's address.
    #[arg(long, value_name = "ADDRESS", default_value = "127.0.0.1", requires = "view")]
    view_bind: String,
    /// The viewer's port (0: any free one).
    #[arg(long, value_name = "PORT", default_value_t = 8000, requires = "view")]
    view_port: u16,
}

impl LiveViewArgs {
    /// The viewer and what fills it, when `--view` asks for them.
    pub(crate) fn start(&self, file: &LaunchFile, prefix: &str) -> anyhow::Result<Option<(Viewer, Assembler)>> {
        if !self.view {
            return Ok(None);
        }
        let episode = file.episode.resolve().map_err(runtime::bad_input)?;
        let robots = &episode.scenario.robots;
        let feed = Arc::new(Feed::new(Meta {
            title: format!(
                "{}: levels {},{} (live)",
                episode.scenario.name, robots[0].level, robots[1].level
            ),
            subtitle: format!(
                "bus prefix {prefix} · {} · {} ticks",
                episode.layout_origin, episode.ticks
            ),
            layout: episode.layout.clone(),
            levels: [Some(robots[0].level), Some(robots[1].level)],
            live: true,
        }));
        let viewer = Viewer::start(Arc::clone(&feed), &self.view_bind, self.view_port, "--view-port")
            .map_err(runtime::bad_input)?;
        Ok(Some((viewer, Assembler::new(episode.layout, feed, episode.ticks))))
    }
}

pub(crate) fn run(args: ViewArgs) -> anyhow::Result<()> {
    // Ctrl-C ends the serving, not the process mid-answer.
    bus_schemas::termination_requested();
    if let Some(record) = &args.record {
        let recording = Recording::open(record, args.layout.as_deref()).map_err(runtime::bad_input)?;
        if let Some(note) = &recording.cut_short {
            eprintln!(
                "lsmdp view: {note}; showing its {} complete ticks",
                recording.ticks.len()
            );
        }
        let viewer = Viewer::start(Arc::new(Feed::replay(&recording)), &args.bind, args.port, "--port")
            .map_err(runtime::bad_input)?;
        emit(&format!(
            "lsmdp view: {} at {} (Ctrl-C to stop)\n",
            record.display(),
            viewer.url()
        ))?;
        serve_until_stopped();
        return Ok(());
    }
    let Some(prefix) = &args.live else {
        return Err(runtime::bad_input("give a RECORD to replay or --live PREFIX to follow"));
    };
    // A run started a moment ago may not have joined its bus yet.
    let asked = std::time::Instant::now();
    let mut said = false;
    while !bus_schemas::introspect::run_is_live(prefix) {
        if asked.elapsed() > RUN_APPEARS_WITHIN {
            return Err(runtime::bad_input(format!(
                "no live run on bus prefix {prefix} (`lsmdp runs` lists them)"
            )));
        }
        if !said && asked.elapsed() > std::time::Duration::from_secs(1) {
            emit(&format!(
                "lsmdp view: no run on bus prefix {prefix} yet; waiting up to {} s for one to start
",
                RUN_APPEARS_WITHIN.as_secs()
            ))?;
            said = true;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    let layout = args.layout.as_deref().map(Layout::load).transpose()?;
    let attached = match Attached::open(prefix, layout) {
        Ok(attached) => attached,
        Err(FollowError::Stopped { .. }) => return Ok(()),
        Err(
            e @ (FollowError::NoHeader { .. } | FollowError::OtherLayout { .. } | FollowError::HeaderLayout { .. }),
        ) => return Err(runtime::bad_input(e)),
        Err(e) => return Err(anyhow::Error::msg(e)),
    };
    let feed = Arc::new(Feed::new(attached.meta()));
    let viewer = Viewer::start(Arc::clone(&feed), &args.bind, args.port, "--port").map_err(runtime::bad_input)?;
    emit(&format!(
        "lsmdp view: following {prefix} at {} (Ctrl-C to stop)\n",
        viewer.url()
    ))?;
    if attached.follow(Arc::clone(&feed)).map_err(anyhow::Error::msg)? == Followed::RunEnded {
        let how = match feed.ending() {
            Some(Ending::EpisodeEnded { reason: Some(reason) }) => format!("the episode has ended ({reason})"),
            Some(Ending::RunStopped { why }) => format!("the run stopped ({why})"),
            _ => "the episode has ended".to_string(),
        };
        emit(&format!(
            "lsmdp view: {how} after {} ticks; still serving\n",
            feed.ticks()
        ))?;
        serve_until_stopped();
    }
    Ok(())
}

fn serve_until_stopped() {
    while !bus_schemas::termination_requested() {
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
}

/// The live viewer's assembler, shown what the launcher takes in.
pub(crate) struct LiveWatch<'a>(pub &'a mut Assembler);

impl runtime::supervisor::Watch for LiveWatch<'_> {
    fn state(&mut self, state: &bus_schemas::WorldState) {
        self.0.state(state);
    }
    fn telemetry(&mut self, robot: usize, telemetry: &bus_schemas::Telemetry) {
        self.0.telemetry(robot, telemetry);
    }
}
