//! A record as pictures: an animated GIF with one frame for the start and
//! one per tick, or one PNG per frame.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use crate::canvas::PALETTE;
use crate::frame;
use crate::recording::Recording;

/// How a record is drawn.
#[derive(Clone, Copy, Debug)]
pub struct Style {
    /// Each frame pixel becomes `scale × scale` pixels.
    pub scale: usize,
    /// Frames per second of the GIF.
    pub fps: f64,
}

/// Why a record's pictures could not be written.
#[derive(Debug, thiserror::Error)]
pub enum AnimationError {
    /// Frames larger than a GIF can hold (65535 pixels a side).
    #[error("{path}: a {width}x{height} frame is too big for a GIF; use a smaller --scale")]
    TooBig {
        /// The GIF's path.
        path: PathBuf,
        /// The frame's width in pixels.
        width: usize,
        /// The frame's height in pixels.
        height: usize,
    },
    /// The output file could not be created.
    #[error("{path}: cannot write: {error}")]
    Create {
        /// The file's path.
        path: PathBuf,
        /// What creating it said.
        error: std::io::Error,
    },
    /// The GIF encoder failed.
    #[error("{path}: cannot write the GIF: {error}")]
    Gif {
        /// The GIF's path.
        path: PathBuf,
        /// What the encoder said.
        error: gif::EncodingError,
    },
    /// The folder for the PNGs could not be created.
    #[error("{dir}: cannot create: {error}")]
    Folder {
        /// The folder's path.
        dir: PathBuf,
        /// What creating it said.
        error: std::io::Error,
    },
    /// A PNG could not be written.
    #[error("{path}: cannot write: {error}")]
    Png {
        /// The PNG's path.
        path: PathBuf,
        /// What the encoder said.
        error: image::ImageError,
    },
}

/// The frames of `recording`, scaled: the start, then one per tick.
fn frames(recording: &Recording, scale: usize) -> impl Iterator<Item = crate::canvas::Canvas> + '_ {
    (0..=recording.ticks.len()).map(move |k| frame::draw(recording, k).scaled(scale))
}

/// Writes the episode as an animated GIF that loops; returns the frame count.
pub fn write_gif(recording: &Recording, path: &Path, style: Style) -> Result<usize, AnimationError> {
    let (w, h) = frame::size(&recording.layout);
    let (w, h) = (w * style.scale, h * style.scale);
    let too_big = |_| AnimationError::TooBig {
        path: path.to_path_buf(),
        width: w,
        height: h,
    };
    let (gw, gh) = (u16::try_from(w).map_err(too_big)?, u16::try_from(h).map_err(too_big)?);
    let file = File::create(path).map_err(|error| AnimationError::Create {
        path: path.to_path_buf(),
        error,
    })?;
    let palette: Vec<u8> = PALETTE.iter().flatten().copied().collect();
    let fail = |error| AnimationError::Gif {
        path: path.to_path_buf(),
        error,
    };
    let mut encoder = gif::Encoder::new(BufWriter::new(file), gw, gh, &palette).map_err(fail)?;
    encoder.set_repeat(gif::Repeat::Infinite).map_err(fail)?;
    // GIF delays are in hundredths of a second.
    let delay = (100.0 / style.fps).round().clamp(1.0, f64::from(u16::MAX)) as u16;
    let mut count = 0;
    for canvas in frames(recording, style.scale) {
        let mut f = gif::Frame::from_indexed_pixels(gw, gh, canvas.pixels, None);
        f.delay = delay;
        encoder.write_frame(&f).map_err(fail)?;
        count += 1;
    }
    Ok(count)
}

/// Writes `frame-0000.png`, … into `dir`; returns the frame count.
pub fn write_pngs(recording: &Recording, dir: &Path, style: Style) -> Result<usize, AnimationError> {
    std::fs::create_dir_all(dir).map_err(|error| AnimationError::Folder {
        dir: dir.to_path_buf(),
        error,
    })?;
    let mut count = 0;
    for (k, canvas) in frames(recording, style.scale).enumerate() {
        let path = dir.join(format!("frame-{k:04}.png"));
        let image = image::RgbImage::from_raw(canvas.width as u32, canvas.height as u32, canvas.rgb())
            .expect("the buffer is width × height × 3");
        image
            .save_with_format(&path, image::ImageFormat::Png)
            .map_err(|error| AnimationError::Png { path, error })?;
        count += 1;
    }
    Ok(count)
}
