//! Layouts: the grid's size and where the seven entities start, read from the
//! project's TOML layout files, plus the neighbour table the dynamics use.

use std::path::Path;

use serde::Deserialize;
use toml::Spanned;

use crate::cell::{Action, Cell};
use crate::entity::Landmark;
use crate::input_error::InputError;
use crate::state::State;

/// The most cells a layout may have, so that a cell fits a byte and a state
/// index (four cells) fits a `u32`.
pub const MAX_CELLS: usize = 255;

/// A gridworld: its size, its landmarks (walls) and its start state.
#[derive(Clone, Debug, PartialEq)]
pub struct Layout {
    width: u8,
    height: u8,
    landmarks: [Cell; 3],
    start: State,
    /// `neighbours[cell * 5 + action]`: the cell one step away, or `None` when
    /// that is off the grid or a landmark. Computed once; the dynamics and the
    /// distance tables read it on every move.
    neighbours: Vec<Option<Cell>>,
}

/// The built-in layouts, shipped in `scenarios/layouts/` and compiled in so the
/// binaries need no files at run time.
const BUILTIN: [(&str, &str); 4] = [
    ("paper", include_str!("../../scenarios/layouts/paper.toml")),
    ("medium", include_str!("../../scenarios/layouts/medium.toml")),
    ("small", include_str!("../../scenarios/layouts/small.toml")),
    ("tiny", include_str!("../../scenarios/layouts/tiny.toml")),
];

impl Layout {
    /// A built-in layout by name: `paper` (10x10), `medium` (7x7), `small` (5x5) or `tiny` (4x4).
    pub fn builtin(name: &str) -> Option<Layout> {
        let (_, text) = BUILTIN.iter().find(|(n, _)| *n == name)?;
        let origin = format!("scenarios/layouts/{name}.toml");
        Some(Layout::from_toml(text, &origin).expect("built-in layouts are valid"))
    }

    /// The small world, the default layout of every command.
    pub fn default_small() -> Layout {
        Layout::builtin("small").expect("small is built in")
    }

    /// Reads a layout file, or, when no such file exists, the built-in layout
    /// of that name (`--layout medium`).
    pub fn load(path: &Path) -> Result<Layout, InputError> {
        if !path.exists()
            && let Some(layout) = path.to_str().and_then(Layout::builtin)
        {
            return Ok(layout);
        }
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| {
            // A bare name that is no file was meant as a built-in one.
            let bare = path.components().count() == 1 && path.extension().is_none();
            match (bare, e.kind()) {
                (true, std::io::ErrorKind::NotFound) => InputError {
                    origin: origin.clone(),
                    line: None,
                    problem: format!(
                        "no such layout file, nor a built-in layout (those are {})",
                        BUILTIN.map(|(name, _)| name).join(", ")
                    ),
                },
                _ => InputError::unreadable(&origin, &e),
            }
        })?;
        Layout::from_toml(&text, &origin)
    }

    /// Where a layout named in a file (a scenario, a launch file) in folder
    /// `dir` is: the file beside it, or, when there is none, a built-in
    /// name as it stands (`layout = "tiny"`), as `--layout` takes it.
    pub fn anchored(dir: &Path, named: &Path) -> std::path::PathBuf {
        let beside = dir.join(named);
        match !beside.exists() && named.to_str().and_then(Layout::builtin).is_some() {
            true => named.to_path_buf(),
            false => beside,
        }
    }

    /// Parses layout TOML; `origin` names it in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<Layout, InputError> {
        let file: LayoutFile = toml::from_str(text).map_err(|e| InputError::from_toml(origin, text, &e))?;
        let err =
            |span: std::ops::Range<usize>, problem: String| InputError::at(origin, text, Some(span.start), problem);

        let (w, h) = (*file.width.get_ref(), *file.height.get_ref());
        if w < 2 || h < 2 || w * h > MAX_CELLS as i64 {
            return Err(err(
                file.width.span(),
                format!("a grid of {w}x{h}: width and height must be at least 2, and width*height at most {MAX_CELLS}"),
            ));
        }
        let (width, height) = (w as u8, h as u8);

        // Every entity in file order, with its key, so errors can name it.
        let entities = [
            ("landmarks.tree", &file.landmarks.tree),
            ("landmarks.saw", &file.landmarks.saw),
            ("landmarks.fire", &file.landmarks.fire),
            ("robots.yellow", &file.robots.yellow),
            ("robots.red", &file.robots.red),
            ("objects.water", &file.objects.water),
            ("objects.log", &file.objects.log),
        ];
        let mut cells = [Cell(0); 7];
        for (i, (key, spanned)) in entities.iter().enumerate() {
            // A plain `[i64; 2]` would let `[1, 2, 3]` through unnoticed.
            let &[x, y] = spanned.get_ref().as_slice() else {
                let got = spanned.get_ref().len();
                return Err(err(spanned.span(), format!("{key} must be [x, y], got {got} numbers")));
            };
            let cell = cell_of(width, height, x, y)
                .ok_or_else(|| err(spanned.span(), format!("{key} [{x}, {y}] is off the {w}x{h} grid")))?;
            if let Some(j) = cells[..i].iter().position(|&c| c == cell) {
                return Err(err(
                    spanned.span(),
                    format!("{key} [{x}, {y}] is in the same cell as {}", entities[j].0),
                ));
            }
            cells[i] = cell;
        }
        let landmarks = [cells[0], cells[1], cells[2]];
        let start = State {
            robots: [cells[3], cells[4]],
            objects: [cells[5], cells[6]],
        };
        Ok(Layout::new(width, height, landmarks, start))
    }

    /// The cells of tree, saw, fire, yellow, red, water and log at the start:
    /// with the grid's size, the whole layout, as a run's header carries it.
    pub fn entity_cells(&self) -> [u8; 7] {
        let [tree, saw, fire] = self.landmarks.map(|c| c.0);
        let [yellow, red] = self.start.robots.map(|c| c.0);
        let [water, log] = self.start.objects.map(|c| c.0);
        [tree, saw, fire, yellow, red, water, log]
    }

    /// The layout of a `width`×`height` grid with [`Layout::entity_cells`]
    /// `cells`, or `None` when that is no layout (a grid too small or too
    /// large, a cell off it, two entities in one cell).
    pub fn from_entity_cells(width: u8, height: u8, cells: [u8; 7]) -> Option<Layout> {
        let size = usize::from(width) * usize::from(height);
        let distinct = cells.iter().enumerate().all(|(i, c)| !cells[..i].contains(c));
        if width < 2 || height < 2 || size > MAX_CELLS || !distinct || cells.iter().any(|&c| usize::from(c) >= size) {
            return None;
        }
        let [tree, saw, fire, yellow, red, water, log] = cells.map(Cell);
        let start = State {
            robots: [yellow, red],
            objects: [water, log],
        };
        Some(Layout::new(width, height, [tree, saw, fire], start))
    }

    fn new(width: u8, height: u8, landmarks: [Cell; 3], start: State) -> Layout {
        let cells = usize::from(width) * usize::from(height);
        let mut neighbours = Vec::with_capacity(cells * 5);
        for c in 0..cells {
            let (x, y) = (c % usize::from(width), c / usize::from(width));
            for a in Action::ALL {
                let (dx, dy) = a.delta();
                let next = cell_of(width, height, x as i64 + i64::from(dx), y as i64 + i64::from(dy))
                    .filter(|n| !landmarks.contains(n));
                neighbours.push(next);
            }
        }
        Layout {
            width,
            height,
            landmarks,
            start,
            neighbours,
        }
    }

    /// Columns of the grid.
    pub fn width(&self) -> u8 {
        self.width
    }

    /// Rows of the grid.
    pub fn height(&self) -> u8 {
        self.height
    }

    /// `C = width * height`, the number of cells.
    pub fn cells(&self) -> usize {
        usize::from(self.width) * usize::from(self.height)
    }

    /// `C^4`, the size of the dense state index (invalid combinations included).
    pub fn num_states(&self) -> u32 {
        (self.cells() as u32).pow(4)
    }

    /// The cell at `(x, y)`, if it is on the grid.
    pub fn cell(&self, x: i64, y: i64) -> Option<Cell> {
        cell_of(self.width, self.height, x, y)
    }

    /// A cell's `(x, y)`.
    pub fn xy(&self, cell: Cell) -> (u8, u8) {
        (cell.0 % self.width, cell.0 / self.width)
    }

    /// Where a landmark stands.
    pub fn landmark(&self, landmark: Landmark) -> Cell {
        self.landmarks[landmark as usize]
    }

    /// The landmark at `cell`, if any.
    pub fn landmark_at(&self, cell: Cell) -> Option<Landmark> {
        Landmark::ALL.into_iter().find(|&l| self.landmark(l) == cell)
    }

    /// The start state: robots and objects as the layout file places them.
    pub fn start(&self) -> State {
        self.start
    }

    /// The cell one `action` away from `cell`, or `None` when that is off the
    /// grid or a landmark (`Stay` gives `cell` itself).
    pub fn neighbour(&self, cell: Cell, action: Action) -> Option<Cell> {
        self.neighbours[cell.index() * 5 + action.index()]
    }

    /// Whether two cells share an edge (4-neighbourhood).
    pub fn adjacent(&self, a: Cell, b: Cell) -> bool {
        let ((ax, ay), (bx, by)) = (self.xy(a), self.xy(b));
        ax.abs_diff(bx) + ay.abs_diff(by) == 1
    }

    /// A 64-bit digest of what a solver's tables depend on (the grid's size
    /// and its landmarks, not the start): a solver host on another machine
    /// serves only runs whose layout has its fingerprint. FNV-1a, fixed
    /// across builds and machines.
    pub fn fingerprint(&self) -> u64 {
        let bytes = [self.width, self.height].into_iter().chain(self.landmarks.map(|c| c.0));
        bytes.fold(0xcbf2_9ce4_8422_2325, |h, b| {
            (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
        })
    }

    /// The dense index `((r0*C + r1)*C + w)*C + l` of docs/design.md §2.
    pub fn index(&self, state: &State) -> u32 {
        let c = self.cells() as u32;
        let [r0, r1] = state.robots.map(|r| u32::from(r.0));
        let [w, l] = state.objects.map(|o| u32::from(o.0));
        ((r0 * c + r1) * c + w) * c + l
    }

    /// The state at a dense index (any index below [`Layout::num_states`]).
    pub fn state(&self, index: u32) -> State {
        let c = self.cells() as u32;
        let cell = |i: u32| Cell((i % c) as u8);
        State {
            robots: [cell(index / (c * c * c)), cell(index / (c * c))],
            objects: [cell(index / c), cell(index)],
        }
    }
}

/// The cell at `(x, y)` on a `width` x `height` grid, if on it.
fn cell_of(width: u8, height: u8, x: i64, y: i64) -> Option<Cell> {
    let on_grid = (0..i64::from(width)).contains(&x) && (0..i64::from(height)).contains(&y);
    on_grid.then(|| Cell((y * i64::from(width) + x) as u8))
}

/// An entity's `[x, y]` as written, with where it was written.
type Coordinates = Spanned<Vec<i64>>;

/// A layout file as written; see `scenarios/layouts/paper.toml`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LayoutFile {
    width: Spanned<i64>,
    height: Spanned<i64>,
    landmarks: LandmarksFile,
    objects: ObjectsFile,
    robots: RobotsFile,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LandmarksFile {
    tree: Coordinates,
    saw: Coordinates,
    fire: Coordinates,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ObjectsFile {
    water: Coordinates,
    log: Coordinates,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RobotsFile {
    yellow: Coordinates,
    red: Coordinates,
}

/// `--layout FILE`, shared by every command that works on a world.
#[cfg(feature = "cli")]
#[derive(clap::Args, Clone, Debug)]
pub struct LayoutArg {
    /// The layout file [default: the built-in small world, scenarios/layouts/small.toml].
    #[arg(long, value_name = "FILE")]
    pub layout: Option<std::path::PathBuf>,
}

#[cfg(feature = "cli")]
impl LayoutArg {
    /// Loads the layout, or the small world by default.
    pub fn load(&self) -> Result<Layout, InputError> {
        match &self.layout {
            Some(p) => Layout::load(p),
            None => Ok(Layout::default_small()),
        }
    }
}
