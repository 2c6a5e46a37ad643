//! `lsmdp render`: a record as an animated GIF, or one PNG per frame.

use std::path::PathBuf;

use inspect::Recording;
use inspect::animation::{Style, write_gif, write_pngs};

use runtime::console::{counted, emit};

/// `lsmdp render` flags.
#[derive(clap::Args)]
pub(crate) struct RenderArgs {
    /// The record (`.jsonl`, or `.mcap` from `lsmdp record convert`).
    record: PathBuf,
    /// The GIF to write.
    #[arg(short = 'o', long = "out", value_name = "FILE", required_unless_present = "frames")]
    out: Option<PathBuf>,
    /// Also (or instead) write one PNG per frame into this folder.
    #[arg(long, value_name = "DIR")]
    frames: Option<PathBuf>,
    /// Screen pixels per frame pixel.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u16).range(1..=16))]
    scale: u16,
    /// Frames per second.
    #[arg(long, default_value_t = 4.0, value_parser = parse_fps)]
    fps: f64,
    /// The layout the record was played on [default: the one its header names].
    #[arg(long, value_name = "FILE")]
    layout: Option<PathBuf>,
}

fn parse_fps(text: &str) -> Result<f64, world::flag::FlagValueError> {
    // GIF delays are hundredths of a second, and browsers play a delay
    // under 2 as 10: 50 frames a second is the most a GIF plays at.
    world::flag::number(
        text,
        |f: &f64| f.is_finite() && (0.1..=50.0).contains(f),
        "a frame rate from 0.1 to 50",
    )
}

pub(crate) fn run(args: RenderArgs) -> anyhow::Result<()> {
    let recording = Recording::open(&args.record, args.layout.as_deref()).map_err(runtime::bad_input)?;
    if let Some(note) = &recording.cut_short {
        eprintln!(
            "lsmdp render: {note}; drawing its {} complete ticks",
            recording.ticks.len()
        );
    }
    let style = Style {
        scale: usize::from(args.scale),
        fps: args.fps,
    };
    if let Some(out) = &args.out {
        let frames = write_gif(&recording, out, style).map_err(anyhow::Error::msg)?;
        emit(&format!(
            "{}: {} ({} and the start)\n",
            out.display(),
            counted(frames, "frame"),
            counted(recording.ticks.len(), "tick")
        ))?;
    }
    if let Some(dir) = &args.frames {
        let frames = write_pngs(&recording, dir, style).map_err(anyhow::Error::msg)?;
        emit(&format!("{}: {}\n", dir.display(), counted(frames, "PNG frame")))?;
    }
    Ok(())
}
