//! A record as pictures: an animated GIF with one frame for the start and
//! one per tick, or one PNG per frame.

use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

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

/// The frames of `recording`, scaled: the start, then one per tick.
fn frames(recording: &Recording, scale: usize) -> impl Iterator<Item = crate::canvas::Canvas> + '_ {
    (0..=recording.ticks.len()).map(move |k| frame::draw(recording, k).scaled(scale))
}

/// Writes the episode as an animated GIF that loops; returns the frame count.
pub fn write_gif(recording: &Recording, path: &Path, style: Style) -> Result<usize, String> {
    let name = path.display();
    let (w, h) = frame::size(&recording.layout);
    let (w, h) = (w * style.scale, h * style.scale);
    let too_big = || format!("{name}: a {w}x{h} frame is too big for a GIF; use a smaller --scale");
    let (gw, gh) = (
        u16::try_from(w).map_err(|_| too_big())?,
        u16::try_from(h).map_err(|_| too_big())?,
    );
    let file = File::create(path).map_err(|e| format!("{name}: cannot write: {e}"))?;
    let palette: Vec<u8> = PALETTE.iter().flatten().copied().collect();
    let fail = |e: gif::EncodingError| format!("{name}: cannot write the GIF: {e}");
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
pub fn write_pngs(recording: &Recording, dir: &Path, style: Style) -> Result<usize, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: cannot create: {e}", dir.display()))?;
    let mut count = 0;
    for (k, canvas) in frames(recording, style.scale).enumerate() {
        let path = dir.join(format!("frame-{k:04}.png"));
        let image = image::RgbImage::from_raw(canvas.width as u32, canvas.height as u32, canvas.rgb())
            .expect("the buffer is width × height × 3");
        image
            .save_with_format(&path, image::ImageFormat::Png)
            .map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
        count += 1;
    }
    Ok(count)
}
