//! `lsmdp record convert`: a record from JSON Lines to MCAP and back, and
//! the record formats `play` and `run` write (`--record-format`).

use std::path::{Path, PathBuf};

use clap::Subcommand;
use inspect::mcap_record;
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
    }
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
