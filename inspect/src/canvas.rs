//! An indexed-colour picture: every pixel is an index into [`PALETTE`], so a
//! frame goes into a GIF as it is and into a PNG through the same table.

use crate::font;

/// The colours frames are drawn in, RGB; [`Ink`] names the indices.
pub const PALETTE: [[u8; 3]; 18] = [
    [250, 250, 246], // paper
    [200, 200, 195], // grid
    [30, 30, 30],    // text
    [46, 139, 60],   // tree
    [130, 130, 140], // saw
    [235, 90, 20],   // fire
    [40, 110, 220],  // water can
    [140, 90, 40],   // log
    [245, 200, 20],  // yellow robot
    [215, 30, 45],   // red robot
    [200, 0, 200],   // clash
    [228, 228, 222], // bar background
    [150, 150, 150], // the "none" interaction
    [60, 170, 90],   // cooperation
    [230, 120, 40],  // conflict
    [90, 90, 200],   // competition
    [150, 60, 170],  // coercion
    [30, 170, 180],  // exchange
];

/// Names of the palette entries.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Ink {
    /// The background.
    Paper = 0,
    /// Cell borders.
    Grid = 1,
    /// Labels.
    Text = 2,
    /// The tree landmark.
    Tree = 3,
    /// The saw landmark.
    Saw = 4,
    /// The fire landmark.
    Fire = 5,
    /// The water can.
    Water = 6,
    /// The log.
    Log = 7,
    /// Robot 0.
    Yellow = 8,
    /// Robot 1.
    Red = 9,
    /// A clash's marker.
    Clash = 10,
    /// The empty part of a bar.
    Track = 11,
    /// The `none` interaction.
    KindNone = 12,
    /// Cooperation.
    KindCooperation = 13,
    /// Conflict.
    KindConflict = 14,
    /// Competition.
    KindCompetition = 15,
    /// Coercion.
    KindCoercion = 16,
    /// Exchange.
    KindExchange = 17,
}

/// A picture of `width × height` palette indices, row by row.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Canvas {
    /// Pixels across.
    pub width: usize,
    /// Pixels down.
    pub height: usize,
    /// `width · height` indices into [`PALETTE`].
    pub pixels: Vec<u8>,
}

impl Canvas {
    /// A blank canvas.
    pub fn new(width: usize, height: usize) -> Canvas {
        Canvas {
            width,
            height,
            pixels: vec![Ink::Paper as u8; width * height],
        }
    }

    /// Fills the rectangle at `(x, y)` of `w × h`, clipped to the canvas.
    pub fn fill(&mut self, x: usize, y: usize, w: usize, h: usize, ink: Ink) {
        for row in y..(y + h).min(self.height) {
            let start = row * self.width;
            for col in x..(x + w).min(self.width) {
                self.pixels[start + col] = ink as u8;
            }
        }
    }

    /// A one-pixel outline of the rectangle.
    pub fn outline(&mut self, x: usize, y: usize, w: usize, h: usize, ink: Ink) {
        self.fill(x, y, w, 1, ink);
        self.fill(x, y + h - 1, w, 1, ink);
        self.fill(x, y, 1, h, ink);
        self.fill(x + w - 1, y, 1, h, ink);
    }

    /// A filled disc of radius `r` centred on `(cx, cy)`.
    pub fn disc(&mut self, cx: usize, cy: usize, r: usize, ink: Ink) {
        let r2 = (r * r) as i64;
        for y in cy.saturating_sub(r)..=(cy + r).min(self.height - 1) {
            for x in cx.saturating_sub(r)..=(cx + r).min(self.width - 1) {
                let (dx, dy) = (x as i64 - cx as i64, y as i64 - cy as i64);
                if dx * dx + dy * dy <= r2 {
                    self.pixels[y * self.width + x] = ink as u8;
                }
            }
        }
    }

    /// `text` in the 3×5 font with its top-left corner at `(x, y)`.
    pub fn text(&mut self, x: usize, y: usize, text: &str, ink: Ink) {
        for (i, c) in text.chars().enumerate() {
            let Some(rows) = font::glyph(c) else { continue };
            for (dy, row) in rows.iter().enumerate() {
                for (dx, bit) in row.bytes().enumerate() {
                    if bit == b'#' {
                        self.fill(x + i * font::ADVANCE + dx, y + dy, 1, 1, ink);
                    }
                }
            }
        }
    }

    /// Every pixel repeated `factor` times across and down.
    pub fn scaled(&self, factor: usize) -> Canvas {
        let factor = factor.max(1);
        let (width, height) = (self.width * factor, self.height * factor);
        let mut pixels = Vec::with_capacity(width * height);
        for row in self.pixels.chunks(self.width) {
            let wide: Vec<u8> = row.iter().flat_map(|&p| std::iter::repeat_n(p, factor)).collect();
            for _ in 0..factor {
                pixels.extend_from_slice(&wide);
            }
        }
        Canvas { width, height, pixels }
    }

    /// The pixels as RGB bytes.
    pub fn rgb(&self) -> Vec<u8> {
        self.pixels.iter().flat_map(|&p| PALETTE[p as usize]).collect()
    }
}
