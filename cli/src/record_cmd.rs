//! `lsmdp record convert`: a record from JSON Lines to MCAP and back;
//! `lsmdp record play`: a record published on a bus as if its run were
//! live; and the record formats `play` and `run` write (`--record-format`).

use std::path::{Path, PathBuf};
use std::time::Duration;

use clap::Subcommand;
use inspect::Recording;
use inspect::mcap_record;
use inspect::playback::{PlaybackError, Played, Player};
use inspect::recording::RecordLines;

use runtime::Failed;
use runtime::console::emit;

/// `lsmdp record …`.
#[derive(Subcommand)]
pub(crate) enum RecordCommand {
    /// Convert a record: `.jsonl` to `.mcap`, or `.mcap` to `.jsonl` (without loss either way).
    Convert {
        /// The record to read.
        input: PathBuf,
        /// The file to write; its ending (`.mcap` or `.jsonl`) says the format.
        #[arg(short = 'o', long = "out", value_name = "FILE")]
        out: PathBuf,
    },
    /// Publish a record's ticks on a bus as its run did (header, world states,
    /// beliefs), for `lsmdp view --live`, `lsmdp topic` and other followers.
    Play {
        /// The record to play (`.jsonl` or `.mcap`).
        record: PathBuf,
        /// The bus prefix to publish on [default: a fresh one, printed first].
        #[arg(long, value_name = "PREFIX", value_parser = bus_schemas::parse_prefix)]
        prefix: Option<String>,
        /// Ticks per second, from 0.1 to 200.
        #[arg(long, value_name = "X", default_value_t = 2.0, value_parser = parse_rate)]
        rate: f64,
        /// After the last tick, keep the bus this many seconds for late
        /// joiners [default: until Ctrl-C].
        #[arg(long, value_name = "SECS", value_parser = parse_hold)]
        hold: Option<f64>,
        /// The layout [default: the one the record's header names].
        #[arg(long, value_name = "FILE")]
        layout: Option<PathBuf>,
    },
}

/// `--rate`: ticks per second a follower's buffers keep up with.
fn parse_rate(text: &str) -> Result<f64, world::flag::FlagValueError> {
    world::flag::number(
        text,
        |r: &f64| r.is_finite() && (0.1..=200.0).contains(r),
        "a rate from 0.1 to 200 ticks per second",
    )
}

/// `--hold`: seconds, up to a day.
fn parse_hold(text: &str) -> Result<f64, world::flag::FlagValueError> {
    world::flag::number(
        text,
        |s: &f64| s.is_finite() && (0.0..=86_400.0).contains(s),
        "from 0 to 86400 seconds",
    )
}

/// Which files a run's record is kept in.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum RecordFormat {
    /// JSON Lines only.
    Jsonl,
    /// MCAP only (the JSON Lines are the working copy while the episode runs).
    Mcap,
    /// Both.
    Both,
}

/// `--record-format`, shared by `play` and `run`.
#[derive(clap::Args, Clone, Debug)]
pub(crate) struct RecordFormatArg {
    /// The record's format: MCAP is written from the JSON Lines when the episode ends.
    #[arg(long, value_enum, default_value_t = RecordFormat::Jsonl)]
    record_format: RecordFormat,
}

impl RecordFormatArg {
    /// Where the JSON Lines go for a record asked for at `out`: `out` itself,
    /// or, when `out` names the MCAP file, the `.jsonl` beside it (the
    /// working copy while the episode runs).
    pub(crate) fn working_copy(&self, out: &Path) -> anyhow::Result<PathBuf> {
        let names_mcap = out.extension().is_some_and(|e| e == "mcap");
        match (names_mcap, self.record_format) {
            (false, _) => Ok(out.to_path_buf()),
            (true, RecordFormat::Jsonl) => Err(runtime::bad_input(format!(
                "{}: an .mcap record needs --record-format mcap or both",
                out.display()
            ))),
            (true, _) => Ok(out.with_extension("jsonl")),
        }
    }

    /// Writes the MCAP twin of the finished record at `jsonl` when asked
    /// for, removing the JSON Lines when only MCAP is; returns what to name
    /// as the record.
    pub(crate) fn finish(&self, jsonl: &Path) -> anyhow::Result<PathBuf> {
        if self.record_format == RecordFormat::Jsonl {
            return Ok(jsonl.to_path_buf());
        }
        let mcap = jsonl.with_extension("mcap");
        convert(jsonl, &mcap)?;
        if self.record_format == RecordFormat::Mcap {
            std::fs::remove_file(jsonl).map_err(|e| Failed(format!("{}: cannot remove: {e}", jsonl.display())))?;
        }
        Ok(mcap)
    }
}

pub(crate) fn run(cmd: RecordCommand) -> anyhow::Result<()> {
    match cmd {
        RecordCommand::Convert { input, out } => {
            let ticks = convert(&input, &out)?;
            emit(&format!("{}: {ticks} ticks from {}\n", out.display(), input.display()))?;
            Ok(())
        }
        RecordCommand::Play {
            record,
            prefix,
            rate,
            hold,
            layout,
        } => play(
            &record,
            prefix,
            rate,
            hold.map(Duration::from_secs_f64),
            layout.as_deref(),
        ),
    }
}

/// Plays `record` on bus `prefix` (a fresh one when none) at `rate` ticks
/// a second, then holds the bus for late joiners; Ctrl-C ends it cleanly.
fn play(
    record: &Path,
    prefix: Option<String>,
    rate: f64,
    hold: Option<Duration>,
    layout: Option<&Path>,
) -> anyhow::Result<()> {
    let recording = Recording::open(record, layout).map_err(runtime::bad_input)?;
    let ticks = recording.ticks.len();
    if let Some(note) = &recording.cut_short {
        eprintln!("lsmdp record play: {note}; playing its {ticks} complete ticks");
    }
    let prefix = prefix.unwrap_or_else(runtime::process::fresh_prefix);
    let player = Player::join(&prefix).map_err(|e| match e {
        PlaybackError::InUse { .. } => runtime::bad_input(e),
        e => anyhow::Error::msg(e),
    })?;
    emit(&format!(
        "lsmdp record play: {} on bus prefix {prefix}, {ticks} ticks at {rate} a second (Ctrl-C to stop)\n",
        record.display()
    ))?;
    let result = player.publish(&recording, rate).map_err(anyhow::Error::msg).and_then(|played| match played {
        Played::All => {
            let until = hold.map_or("until Ctrl-C".to_string(), |h| format!("for {} s", h.as_secs_f64()));
            emit(&format!(
                "lsmdp record play: all {ticks} ticks published; holding bus prefix {prefix} for late joiners {until}\n"
            ))?;
            player.hold(hold);
            Ok(())
        }
        Played::Stopped(at) => Ok(emit(&format!("lsmdp record play: stopped before tick {at} of {ticks}\n"))?),
    });
    player.finish();
    result
}

/// Converts `input` into the format `out`'s ending names; returns the ticks.
fn convert(input: &Path, out: &Path) -> anyhow::Result<usize> {
    let lines = RecordLines::read(input).map_err(runtime::bad_input)?;
    if let Some(note) = &lines.cut_short {
        eprintln!(
            "lsmdp record: {note}; converting its {} complete ticks",
            lines.ticks.len()
        );
    }
    let bytes = match out.extension().and_then(|e| e.to_str()) {
        Some("mcap") => {
            let header = serde_json::to_string(&lines.header)?;
            mcap_record::from_record(&header, &lines.ticks).map_err(runtime::bad_input)?
        }
        Some("jsonl") => lines.to_jsonl().into_bytes(),
        _ => {
            return Err(runtime::bad_input(format!(
                "{}: name the output .mcap or .jsonl",
                out.display()
            )));
        }
    };
    std::fs::write(out, bytes).map_err(|e| Failed(format!("{}: cannot write: {e}", out.display())))?;
    Ok(lines.ticks.len())
}
