//! The world's side of an episode: the state, the tick counter and the seeded
//! clash draw, advanced by one joint action at a time.

use crate::cell::Action;
use crate::dynamics::{ClashDraw, Outcome, step};
use crate::end::EndRule;
use crate::layout::Layout;
use crate::state::State;

/// A running episode, as the world owns it.
#[derive(Clone, Debug)]
pub struct Episode {
    layout: Layout,
    state: State,
    tick: u32,
    draw: ClashDraw,
}

/// What one tick did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TickOutcome {
    /// The state the actions were taken in.
    pub before: State,
    /// The outcome drawn.
    pub outcome: Outcome,
    /// Whether the moves clashed.
    pub clash: bool,
}

impl Episode {
    /// An episode from the layout's start state with clash draws from `seed`.
    pub fn new(layout: &Layout, seed: u64) -> Episode {
        Episode {
            layout: layout.clone(),
            state: layout.start(),
            tick: 0,
            draw: ClashDraw::new(seed),
        }
    }

    /// The current state.
    pub fn state(&self) -> State {
        self.state
    }

    /// Ticks done so far.
    pub fn tick(&self) -> u32 {
        self.tick
    }

    /// The layout.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// Applies one joint action.
    pub fn advance(&mut self, actions: [Action; 2]) -> TickOutcome {
        let outcomes = step(&self.layout, &self.state, actions);
        let outcome = *self.draw.pick(u64::from(self.tick), &outcomes);
        let before = self.state;
        self.state = outcome.state;
        self.tick += 1;
        TickOutcome {
            before,
            outcome,
            clash: outcomes.as_slice().len() == 2,
        }
    }
}

/// The flags that say which episode to run, shared by `lsmdp play`, `lsmdp
/// run` and the world and agent processes, so all resolve it the same way.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
#[serde(deny_unknown_fields)]
pub struct EpisodeArgs {
    /// A paper scenario, 1..180 [default: 77].
    #[cfg_attr(
        feature = "cli",
        arg(long, conflicts_with = "scenario_file", allow_negative_numbers = true)
    )]
    pub scenario: Option<i64>,
    /// A scenario file instead (see scenarios/examples/).
    #[cfg_attr(feature = "cli", arg(long, value_name = "FILE"))]
    pub scenario_file: Option<std::path::PathBuf>,
    /// The layout file [default: the scenario's, else the built-in small world].
    #[cfg_attr(feature = "cli", arg(long, value_name = "FILE"))]
    pub layout: Option<std::path::PathBuf>,
    /// Reasoning levels of yellow and red, each 0..3 [default: the scenario's, 2,1 for paper scenarios].
    #[cfg_attr(feature = "cli", arg(long, value_name = "LY,LR", value_parser = parse_levels))]
    pub levels: Option<[u8; 2]>,
    /// Ticks to run at most (the end rule may end the episode sooner) [default: the scenario's horizon, 40].
    #[cfg_attr(feature = "cli", arg(long, value_name = "T", value_parser = clap::value_parser!(u32).range(1..)))]
    pub ticks: Option<u32>,
    /// The seed of the world's clash draws.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = DEFAULT_SEED, value_parser = parse_seed))]
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// End the episode once the state has not changed for K ticks, 0 for never (it also ends once every goal of both robots was achieved) [default: 5].
    #[cfg_attr(feature = "cli", arg(long, value_name = "K"))]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub settle_ticks: Option<u32>,
    /// Play all --ticks: no early end when every goal is done or the robots settle.
    #[cfg_attr(feature = "cli", arg(long, conflicts_with = "settle_ticks"))]
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub fixed_length: bool,
}

fn default_seed() -> u64 {
    DEFAULT_SEED
}

impl Default for EpisodeArgs {
    fn default() -> EpisodeArgs {
        EpisodeArgs {
            scenario: None,
            scenario_file: None,
            layout: None,
            levels: None,
            ticks: None,
            seed: DEFAULT_SEED,
            settle_ticks: None,
            fixed_length: false,
        }
    }
}

/// The scenario an episode runs when none is named.
pub const DEFAULT_SCENARIO: i64 = 77;

/// The seed of the clash draws when none is given.
pub const DEFAULT_SEED: u64 = 2024;

/// An episode as resolved from [`EpisodeArgs`].
#[derive(Clone, Debug)]
pub struct ResolvedEpisode {
    /// The scenario, `--levels` applied.
    pub scenario: crate::Scenario,
    /// The layout.
    pub layout: Layout,
    /// Where the layout came from, for records.
    pub layout_origin: String,
    /// The layout file, unless it is the built-in default.
    pub layout_path: Option<std::path::PathBuf>,
    /// Ticks to run at most.
    pub ticks: u32,
    /// When the episode ends before `ticks`.
    pub end: EndRule,
    /// The clash-draw seed.
    pub seed: u64,
}

impl EpisodeArgs {
    /// Loads the scenario and layout these flags name.
    pub fn resolve(&self) -> Result<ResolvedEpisode, Box<dyn std::error::Error + Send + Sync>> {
        if self.fixed_length && self.settle_ticks.is_some() {
            return Err("settle_ticks and fixed_length cannot both be given: a fixed length never settles".into());
        }
        let mut scenario = match &self.scenario_file {
            Some(path) => crate::Scenario::load(path)?,
            None => crate::scenario::paper_scenario(self.scenario.unwrap_or(DEFAULT_SCENARIO))?,
        };
        if let Some(levels) = self.levels {
            for (robot, level) in scenario.robots.iter_mut().zip(levels) {
                robot.level = level;
            }
        }
        let path = self.layout.clone().or_else(|| scenario.layout.clone());
        let (layout, layout_origin) = match &path {
            Some(p) => (Layout::load(p)?, p.display().to_string()),
            None => (
                Layout::default_small(),
                "built-in small (scenarios/layouts/small.toml)".to_string(),
            ),
        };
        let ticks = self.ticks.unwrap_or(scenario.horizon);
        Ok(ResolvedEpisode {
            scenario,
            layout,
            layout_origin,
            layout_path: path,
            ticks,
            end: self.end_rule(),
            seed: self.seed,
        })
    }

    /// The end rule these flags ask for.
    pub fn end_rule(&self) -> EndRule {
        if self.fixed_length {
            EndRule::fixed()
        } else {
            EndRule {
                settle_ticks: self.settle_ticks.unwrap_or(crate::end::DEFAULT_SETTLE_TICKS),
                ..EndRule::default()
            }
        }
    }

    /// The flags again, as arguments for a child process.
    pub fn to_args(&self) -> Vec<String> {
        let mut args = Vec::new();
        if let Some(n) = self.scenario {
            args.extend(["--scenario".into(), n.to_string()]);
        }
        if let Some(f) = &self.scenario_file {
            args.extend(["--scenario-file".into(), f.display().to_string()]);
        }
        if let Some(l) = &self.layout {
            args.extend(["--layout".into(), l.display().to_string()]);
        }
        if let Some([y, r]) = self.levels {
            args.extend(["--levels".into(), format!("{y},{r}")]);
        }
        if let Some(t) = self.ticks {
            args.extend(["--ticks".into(), t.to_string()]);
        }
        args.extend(["--seed".into(), self.seed.to_string()]);
        if let Some(k) = self.settle_ticks {
            args.extend(["--settle-ticks".into(), k.to_string()]);
        }
        if self.fixed_length {
            args.push("--fixed-length".into());
        }
        args
    }
}

/// Why a text is not a level, or not the two levels `LY,LR`.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum LevelError {
    /// Not an integer.
    #[error("`{0}` is not a level")]
    NotALevel(String),
    /// An integer outside `0..MAX_LEVEL`.
    #[error("level {0} is outside 0..{max}", max = crate::scenario::MAX_LEVEL)]
    OutOfRange(i64),
    /// Not two comma-separated levels.
    #[error("expected two levels LY,LR, got `{0}`")]
    NotTwo(String),
}

/// A level 0..3.
pub fn parse_level(text: &str) -> Result<u8, LevelError> {
    let max = crate::scenario::MAX_LEVEL;
    let n: i64 = text
        .trim()
        .parse()
        .map_err(|_| LevelError::NotALevel(text.to_string()))?;
    u8::try_from(n)
        .ok()
        .filter(|&l| l <= max)
        .ok_or(LevelError::OutOfRange(n))
}

/// A clash-draw seed, 0 to 2^64 − 1 (the `--seed` flag's parser).
pub fn parse_seed(text: &str) -> Result<u64, crate::flag::FlagValueError> {
    crate::flag::number(text, |_| true, "a seed (a whole number from 0 to 2^64 - 1)")
}

/// `LY,LR`: yellow's and red's levels.
pub fn parse_levels(text: &str) -> Result<[u8; 2], LevelError> {
    match text.split(',').collect::<Vec<_>>().as_slice() {
        [y, r] => Ok([parse_level(y)?, parse_level(r)?]),
        _ => Err(LevelError::NotTwo(text.to_string())),
    }
}
