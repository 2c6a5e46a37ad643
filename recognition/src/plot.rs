//! Plots: Fig. 4-style belief curves (each goal's interaction posterior over
//! time, with the paper's digitized curves as markers where it has them)
//! and a confusion matrix per model. Each plot is drawn once as a list of
//! shapes, then written as SVG and PNG (the same shapes, rasterised with
//! `image`, text in the 3×5 pixel font of `inspect::font`, scaled).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use image::{Rgb, RgbImage};

use crate::protocol::{Model, TYPES};
use crate::record::Record;
use crate::summary::{PAPER_FIG4, PAPER_FIG4_EVERY, PaperCurve};

/// The curve colours of the five types: cooperation blue, conflict olive,
/// competition green, coercion red, exchange orange.
pub const COLOURS: [[u8; 3]; 5] = [
    [31, 119, 180],
    [128, 128, 0],
    [44, 160, 44],
    [214, 39, 40],
    [255, 127, 14],
];

/// Why a plot could not be written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The SVG cannot be written.
    #[error("{}: cannot write: {error}", .path.display())]
    Svg {
        /// The file.
        path: PathBuf,
        /// Why.
        error: std::io::Error,
    },
    /// The PNG cannot be encoded or written.
    #[error("{}: cannot write: {error}", .path.display())]
    Png {
        /// The file.
        path: PathBuf,
        /// Why.
        error: image::ImageError,
    },
}

/// One shape.
enum Shape {
    Line {
        from: (f64, f64),
        to: (f64, f64),
        colour: [u8; 3],
        width: f64,
    },
    Rect {
        at: (f64, f64),
        size: (f64, f64),
        colour: [u8; 3],
    },
    Text {
        at: (f64, f64),
        text: String,
        size: f64,
        anchor: &'static str,
    },
}

/// A drawing in pixel coordinates, y down.
struct Drawing {
    width: u32,
    height: u32,
    shapes: Vec<Shape>,
}

impl Drawing {
    fn new(width: u32, height: u32) -> Drawing {
        Drawing {
            width,
            height,
            shapes: vec![Shape::Rect {
                at: (0.0, 0.0),
                size: (f64::from(width), f64::from(height)),
                colour: [255, 255, 255],
            }],
        }
    }

    fn line(&mut self, from: (f64, f64), to: (f64, f64), colour: [u8; 3], width: f64) {
        self.shapes.push(Shape::Line {
            from,
            to,
            colour,
            width,
        });
    }

    fn rect(&mut self, at: (f64, f64), size: (f64, f64), colour: [u8; 3]) {
        self.shapes.push(Shape::Rect { at, size, colour });
    }

    fn text(&mut self, at: (f64, f64), text: impl Into<String>, size: f64, anchor: &'static str) {
        self.shapes.push(Shape::Text {
            at,
            text: text.into(),
            size,
            anchor,
        });
    }

    fn svg(&self) -> String {
        let hex = |c: [u8; 3]| format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2]);
        let mut s = format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{}\" height=\"{}\" font-family=\"sans-serif\">\n",
            self.width, self.height
        );
        for shape in &self.shapes {
            let _ = match shape {
                Shape::Line {
                    from,
                    to,
                    colour,
                    width,
                } => writeln!(
                    s,
                    "<line x1=\"{:.1}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" stroke=\"{}\" stroke-width=\"{width}\"/>",
                    from.0,
                    from.1,
                    to.0,
                    to.1,
                    hex(*colour)
                ),
                Shape::Rect { at, size, colour } => writeln!(
                    s,
                    "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"{}\"/>",
                    at.0,
                    at.1,
                    size.0,
                    size.1,
                    hex(*colour)
                ),
                Shape::Text { at, text, size, anchor } => writeln!(
                    s,
                    "<text x=\"{:.1}\" y=\"{:.1}\" font-size=\"{size}\" text-anchor=\"{anchor}\">{}</text>",
                    at.0,
                    at.1,
                    text.replace('&', "&amp;").replace('<', "&lt;")
                ),
            };
        }
        s.push_str("</svg>\n");
        s
    }

    fn png(&self) -> RgbImage {
        let mut img = RgbImage::new(self.width, self.height);
        let mut put = |x: f64, y: f64, c: [u8; 3]| {
            if x >= 0.0 && y >= 0.0 && (x as u32) < self.width && (y as u32) < self.height {
                img.put_pixel(x as u32, y as u32, Rgb(c));
            }
        };
        for shape in &self.shapes {
            match shape {
                Shape::Rect { at, size, colour } => {
                    for y in (at.1 as i64)..((at.1 + size.1) as i64) {
                        for x in (at.0 as i64)..((at.0 + size.0) as i64) {
                            put(x as f64, y as f64, *colour);
                        }
                    }
                }
                Shape::Line {
                    from,
                    to,
                    colour,
                    width,
                } => {
                    let steps = ((to.0 - from.0).abs().max((to.1 - from.1).abs()) * 2.0).ceil().max(1.0) as usize;
                    let r = (width / 2.0).max(0.5);
                    for i in 0..=steps {
                        let f = i as f64 / steps as f64;
                        let (x, y) = (from.0 + (to.0 - from.0) * f, from.1 + (to.1 - from.1) * f);
                        let mut dy = -r;
                        while dy <= r {
                            let mut dx = -r;
                            while dx <= r {
                                put(x + dx, y + dy, *colour);
                                dx += 1.0;
                            }
                            dy += 1.0;
                        }
                    }
                }
                Shape::Text { at, text, size, anchor } => {
                    let scale = (size / 6.0).round().max(1.0);
                    let width = inspect::font::text_width(text) as f64 * scale;
                    let left = match *anchor {
                        "middle" => at.0 - width / 2.0,
                        "end" => at.0 - width,
                        _ => at.0,
                    };
                    let top = at.1 - inspect::font::HEIGHT as f64 * scale;
                    for (i, c) in text.chars().enumerate() {
                        let Some(rows) = inspect::font::glyph(c) else { continue };
                        let x0 = left + (i * inspect::font::ADVANCE) as f64 * scale;
                        for (r, row) in rows.iter().enumerate() {
                            for (k, ink) in row.chars().enumerate() {
                                if ink != '#' {
                                    continue;
                                }
                                for dy in 0..scale as usize {
                                    for dx in 0..scale as usize {
                                        let x = x0 + k as f64 * scale + dx as f64;
                                        put(x, top + r as f64 * scale + dy as f64, [0, 0, 0]);
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
        img
    }

    /// Writes `<stem>.svg` and `<stem>.png`.
    fn save(&self, stem: &Path) -> Result<(), PlotError> {
        let svg = stem.with_extension("svg");
        if let Err(error) = std::fs::write(&svg, self.svg()) {
            return Err(PlotError::Svg { path: svg, error });
        }
        let png = stem.with_extension("png");
        self.png()
            .save(&png)
            .map_err(|error| PlotError::Png { path: png, error })
    }
}

/// Fig. 4: one panel per grounding goal of `record` (an LSMDP record), the
/// five types' posteriors over the episode, into `<stem>.svg`/`.png`.
pub fn belief_curves(record: &Record, stem: &Path) -> Result<(), PlotError> {
    // Panels in canonical goal order (T, F, S), or the one ungrounded row.
    let panels: Vec<(&String, &Vec<[f64; 5]>)> = crate::protocol::GOALS
        .iter()
        .map(|g| g.name())
        .chain([crate::record::UNGROUNDED])
        .filter_map(|name| record.series.interaction.get_key_value(name))
        .collect();
    let (pw, ph, margin) = (300.0, 220.0, 45.0);
    let width = (margin + panels.len() as f64 * (pw + margin)) as u32;
    let height = (ph + 2.0 * margin + 40.0) as u32;
    let mut d = Drawing::new(width, height);
    let paper = paper_curves(record);
    let paper_end = paper
        .iter()
        .map(|c| c.values.len() as u32 * PAPER_FIG4_EVERY)
        .max()
        .unwrap_or(0);
    let steps = record.episode.steps.max(paper_end).max(1) as f64;
    d.text(
        (f64::from(width) / 2.0, 18.0),
        format!(
            "scenario {} level {}: {} on {} ({})",
            record.scenario,
            record.video_level,
            record.other.name(),
            record.target.name(),
            record.model.name()
        ),
        14.0,
        "middle",
    );
    for (p, (goal, rows)) in panels.iter().enumerate() {
        let panel = Panel {
            x0: margin + p as f64 * (pw + margin),
            y0: margin,
            width: pw,
            height: ph,
            steps,
        };
        panel.axes(&mut d);
        panel.labels(&mut d, goal, &truth_on(record, goal));
        panel.curves(&mut d, rows);
        panel.paper(&mut d, &paper, goal);
    }
    legend(&mut d, margin, f64::from(height) - 14.0, !paper.is_empty());
    d.save(stem)
}

/// The paper's curves of this record's figure, if it is one of Fig. 4's
/// (scenario 77, Red's interactions, the LSMDP, at its video level).
fn paper_curves(record: &Record) -> Vec<&'static PaperCurve> {
    PAPER_FIG4
        .iter()
        .filter(|c| {
            record.scenario == 77
                && record.target == crate::protocol::Robot::Red
                && record.model == Model::Lsmdp
                && c.video_level == record.video_level
        })
        .collect()
}

/// The record's true types on `goal`, joined, or `none`.
fn truth_on(record: &Record, goal: &str) -> String {
    let truth: Vec<&str> = record
        .truth
        .slots
        .iter()
        .filter(|s| s.on.name() == goal)
        .map(|s| s.kind.name())
        .collect();
    if truth.is_empty() {
        "none".to_string()
    } else {
        truth.join(", ")
    }
}

/// One panel of Fig. 4: where it stands, its size, and the ticks its
/// x axis spans.
struct Panel {
    x0: f64,
    y0: f64,
    width: f64,
    height: f64,
    steps: f64,
}

impl Panel {
    /// The point of posterior `q` at tick `t`.
    fn at(&self, t: f64, q: f64) -> (f64, f64) {
        (self.x0 + t / self.steps * self.width, self.y0 + (1.0 - q) * self.height)
    }

    /// The grid at quarters of the posterior, with its labels, and the axes.
    fn axes(&self, d: &mut Drawing) {
        for k in 0..=4 {
            let q = f64::from(k) / 4.0;
            d.line(self.at(0.0, q), self.at(self.steps, q), [225, 225, 225], 1.0);
            d.text((self.x0 - 4.0, self.at(0.0, q).1 + 4.0), format!("{q:.2}"), 10.0, "end");
        }
        d.line(self.at(0.0, 0.0), self.at(self.steps, 0.0), [0, 0, 0], 1.0);
        d.line(self.at(0.0, 0.0), self.at(0.0, 1.0), [0, 0, 0], 1.0);
    }

    /// The heading (the goal and its truth) and the tick axis's labels.
    fn labels(&self, d: &mut Drawing, goal: &str, truth: &str) {
        let middle = self.x0 + self.width / 2.0;
        d.text(
            (middle, self.y0 - 6.0),
            format!("{goal} (truth: {truth})"),
            12.0,
            "middle",
        );
        d.text((middle, self.y0 + self.height + 28.0), "tick", 11.0, "middle");
        for t in [0.0, self.steps / 2.0, self.steps] {
            d.text(
                (self.at(t, 0.0).0, self.y0 + self.height + 14.0),
                format!("{t:.0}"),
                10.0,
                "middle",
            );
        }
    }

    /// Each type's posterior over the ticks, in its colour.
    fn curves(&self, d: &mut Drawing, rows: &[[f64; 5]]) {
        for (k, colour) in COLOURS.iter().enumerate() {
            for (t, pair) in rows.windows(2).enumerate() {
                d.line(
                    self.at(t as f64, pair[0][k]),
                    self.at(t as f64 + 1.0, pair[1][k]),
                    *colour,
                    2.0,
                );
            }
        }
    }

    /// The paper's points on `goal`, as markers in their type's colour.
    fn paper(&self, d: &mut Drawing, paper: &[&PaperCurve], goal: &str) {
        for curve in paper.iter().filter(|c| c.goal == goal) {
            let Some(k) = TYPES.iter().position(|t| t.name() == curve.kind) else {
                continue;
            };
            for (i, &q) in curve.values.iter().enumerate().filter(|(_, q)| q.is_finite()) {
                let (x, y) = self.at(f64::from((i as u32 + 1) * PAPER_FIG4_EVERY), q);
                marker(d, (x, y), COLOURS[k]);
            }
        }
    }
}

/// A hollow square at `at`: one point of the paper's curves.
fn marker(d: &mut Drawing, at: (f64, f64), colour: [u8; 3]) {
    let (x, y, r) = (at.0, at.1, 3.5);
    d.line((x - r, y - r), (x + r, y - r), colour, 1.0);
    d.line((x + r, y - r), (x + r, y + r), colour, 1.0);
    d.line((x + r, y + r), (x - r, y + r), colour, 1.0);
    d.line((x - r, y + r), (x - r, y - r), colour, 1.0);
}

fn legend(d: &mut Drawing, x: f64, y: f64, paper: bool) {
    for (k, kind) in TYPES.iter().enumerate() {
        let x = x + k as f64 * 110.0;
        d.rect((x, y - 9.0), (14.0, 8.0), COLOURS[k]);
        d.text((x + 18.0, y), kind.name(), 11.0, "start");
    }
    if paper {
        let x = x + TYPES.len() as f64 * 110.0;
        marker(d, (x + 7.0, y - 5.0), [0, 0, 0]);
        d.text((x + 18.0, y), "paper Fig. 4 (digitized)", 11.0, "start");
    }
}

/// A confusion matrix (rows: true type; columns: predicted, credit shared
/// over ties), shaded by row share, into `<stem>.svg`/`.png`.
pub fn confusion(matrix: &[[f64; 5]; 5], model: Model, readout: &str, stem: &Path) -> Result<(), PlotError> {
    let (cell, left, top) = (60.0, 110.0, 70.0);
    let mut d = Drawing::new((left + 5.0 * cell + 20.0) as u32, (top + 5.0 * cell + 30.0) as u32);
    d.text(
        ((left + 5.0 * cell / 2.0), 20.0),
        format!(
            "{} confusion ({readout}): rows true, columns predicted",
            model.heading()
        ),
        13.0,
        "middle",
    );
    for (i, row) in matrix.iter().enumerate() {
        let total: f64 = row.iter().sum();
        d.text(
            (left - 6.0, top + (i as f64 + 0.55) * cell),
            TYPES[i].name(),
            11.0,
            "end",
        );
        d.text(
            (left + (i as f64 + 0.5) * cell, top - 8.0),
            &TYPES[i].name()[..5],
            11.0,
            "middle",
        );
        for (j, &v) in row.iter().enumerate() {
            let share = if total > 0.0 { v / total } else { 0.0 };
            let shade = (255.0 * (1.0 - share)) as u8;
            let (x, y) = (left + j as f64 * cell, top + i as f64 * cell);
            d.rect((x + 1.0, y + 1.0), (cell - 2.0, cell - 2.0), [shade, shade, 255]);
            d.text(
                (x + cell / 2.0, y + cell / 2.0 + 4.0),
                format!("{share:.2}"),
                11.0,
                "middle",
            );
        }
    }
    d.save(stem)
}
