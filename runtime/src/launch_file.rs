//! Launch files: which processes a run starts, their kinds and arguments, and
//! how each is restarted. `lsmdp run` builds one from its flags; `lsmdp launch`
//! reads one (see `examples/`), with its values replaced by `--set` where asked.

use std::path::{Path, PathBuf};

use agents::args::{AgentKind, PlannerArgs, PruneArgs};
use serde::{Deserialize, Serialize};
use world::{EpisodeArgs, InputError};

/// The default deadline for a robot's action, in ms: long enough for a
/// level-2 robot's first tick on the small world on two cores.
pub const DEFAULT_DEADLINE_MS: u64 = 600_000;

/// The default deadline for a human's action, in ms: an hour.
pub const HUMAN_DEADLINE_MS: u64 = 3_600_000;

/// A whole run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LaunchFile {
    /// Which episode.
    #[serde(default)]
    pub episode: EpisodeArgs,
    /// Value iteration.
    #[serde(default)]
    pub planner: PlannerArgs,
    /// Hypothesis pruning.
    #[serde(default)]
    pub pruning: PruneArgs,
    /// How long the world waits for each action, in ms.
    #[serde(default = "default_deadline")]
    pub deadline_ms: u64,
    /// A Zenoh configuration file (JSON5: TLS, see docs/user-guide.md) for the
    /// bridges to this run's solver and robot hosts.
    #[serde(default)]
    pub zenoh_config: Option<PathBuf>,
    /// The processes.
    #[serde(rename = "process")]
    pub processes: Vec<ProcessSpec>,
    /// Where these values came from, so an error found later (a plan that
    /// cannot be read) names what to fix.
    #[serde(skip)]
    pub origin: Origin,
}

/// Where a [`LaunchFile`]'s values came from.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum Origin {
    /// `lsmdp run`'s flags.
    #[default]
    Flags,
    /// A launch file (`lsmdp launch FILE`), with its overrides.
    File(PathBuf),
}

fn default_deadline() -> u64 {
    DEFAULT_DEADLINE_MS
}

/// One process of a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProcessSpec {
    /// Its name in logs and reports (`yellow.log`, "yellow was killed ...").
    pub name: String,
    /// What it is.
    pub kind: Kind,
    /// The robot, for agents: 0 (yellow) or 1 (red).
    #[serde(default)]
    pub robot: Option<u8>,
    /// What happens when it fails.
    #[serde(default)]
    pub restart: Restart,
    /// Restarts allowed with `on-failure`.
    #[serde(default = "default_max_restarts")]
    pub max_restarts: u32,
    /// The plan file a scripted robot plays.
    #[serde(default)]
    pub plan: Option<PathBuf>,
    /// How long the world waits for this robot's action, in ms [default: the
    /// run's `deadline_ms`; an hour for a human].
    #[serde(default)]
    pub deadline_ms: Option<u64>,
    /// Extra arguments.
    #[serde(default)]
    pub args: Vec<String>,
    /// Where it runs: absent, beside the launcher, which starts it. For a
    /// solver, the Zenoh endpoint of a solver host (`lsmdp serve solver
    /// --listen ENDPOINT`, such as `tcp/10.0.0.2:7447`): the launcher starts
    /// a bridge to every such host in the solvers' place, and cannot restart
    /// them. For a social or scripted robot, the endpoint of a robot host
    /// (`lsmdp serve robot --listen ENDPOINT`): the launcher's relay offers
    /// it the robot, the robot host starts it (and restarts it as `restart`
    /// says), and the launcher reports a robot host that is gone. The world
    /// runs beside the launcher.
    #[serde(default)]
    pub host: Option<String>,
}

impl ProcessSpec {
    /// A process of `kind` with the defaults a launch file gives: no plan,
    /// no deadline of its own, no extra arguments, beside the launcher.
    pub fn new(name: &str, kind: Kind, robot: Option<u8>, restart: Restart) -> ProcessSpec {
        ProcessSpec {
            name: name.into(),
            kind,
            robot,
            restart,
            max_restarts: default_max_restarts(),
            plan: None,
            deadline_ms: None,
            args: Vec::new(),
            host: None,
        }
    }

    /// The robot this process plays, if it is a robot.
    pub fn robot_played(&self) -> Option<usize> {
        self.robot.filter(|_| self.kind.agent().is_some()).map(usize::from)
    }
}

fn default_max_restarts() -> u32 {
    3
}

/// The kinds of process.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Kind {
    /// `lsmdp-solver`.
    Solver,
    /// `lsmdp-world`.
    World,
    /// `lsmdp-agent`, the social robot.
    Social,
    /// `lsmdp-agent --kind scripted`, playing `plan`.
    Scripted,
    /// `lsmdp-agent --kind human`, at this terminal.
    Human,
    /// `lsmdp-bridge relay`: the launcher's relay of the run to its robot
    /// hosts, which it adds itself (never written in a launch file).
    #[serde(skip)]
    Relay,
}

impl Kind {
    /// The robot kind, for the three kinds of robot.
    pub fn agent(self) -> Option<AgentKind> {
        match self {
            Kind::Solver | Kind::World | Kind::Relay => None,
            Kind::Social => Some(AgentKind::Social),
            Kind::Scripted => Some(AgentKind::Scripted),
            Kind::Human => Some(AgentKind::Human),
        }
    }

    /// The process kind of a robot kind.
    pub fn of_agent(kind: AgentKind) -> Kind {
        match kind {
            AgentKind::Social => Kind::Social,
            AgentKind::Scripted => Kind::Scripted,
            AgentKind::Human => Kind::Human,
        }
    }
}

/// What plays one robot in a run built from flags.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RobotChoice {
    /// Its kind.
    pub kind: AgentKind,
    /// Its plan, when scripted.
    pub plan: Option<PathBuf>,
}

pub use bus_schemas::offer::Restart;

impl LaunchFile {
    /// The standard run: a solver, a world, and a robot of the chosen kind
    /// per colour, the solver, the world (which resumes from its record) and
    /// social or scripted robots restarted on failure (a human who quits is
    /// not brought back).
    pub fn standard(
        episode: EpisodeArgs,
        planner: PlannerArgs,
        pruning: PruneArgs,
        deadline_ms: u64,
        robots: [RobotChoice; 2],
    ) -> LaunchFile {
        let process = ProcessSpec::new;
        let [yellow, red] = robots.map(|choice| {
            let restart = match choice.kind {
                AgentKind::Human => Restart::Never,
                _ => Restart::OnFailure,
            };
            (Kind::of_agent(choice.kind), choice.plan, restart)
        });
        let robot = |name: &str, r: u8, (kind, plan, restart): (Kind, Option<PathBuf>, Restart)| ProcessSpec {
            plan,
            ..process(name, kind, Some(r), restart)
        };
        LaunchFile {
            episode,
            planner,
            pruning,
            deadline_ms,
            zenoh_config: None,
            origin: Origin::Flags,
            processes: vec![
                process("solver", Kind::Solver, None, Restart::OnFailure),
                process("world", Kind::World, None, Restart::OnFailure),
                robot("yellow", 0, yellow),
                robot("red", 1, red),
            ],
        }
    }

    /// The same run with its solver on the solver hosts at `endpoints`
    /// (one solver process per host), started by no one here.
    pub fn with_remote_solvers(mut self, endpoints: &[String]) -> LaunchFile {
        let Some(at) = self
            .processes
            .iter()
            .position(|p| p.kind == Kind::Solver)
            .filter(|_| !endpoints.is_empty())
        else {
            return self;
        };
        let local = self.processes.remove(at);
        for (i, endpoint) in endpoints.iter().enumerate().rev() {
            let name = if endpoints.len() == 1 {
                local.name.clone()
            } else {
                format!("{}-{}", local.name, i + 1)
            };
            let remote = ProcessSpec {
                name,
                host: Some(endpoint.clone()),
                ..local.clone()
            };
            self.processes.insert(at, remote);
        }
        self
    }

    /// The same run with robot `robot` on the robot host at `endpoint`.
    pub fn with_robot_host(mut self, robot: u8, endpoint: &str) -> LaunchFile {
        for p in self
            .processes
            .iter_mut()
            .filter(|p| p.robot_played() == Some(usize::from(robot)))
        {
            p.host = Some(endpoint.to_string());
        }
        self
    }

    /// The robots on other hosts, by robot host endpoint (in the file's order).
    pub fn robot_hosts(&self) -> Vec<(String, Vec<&ProcessSpec>)> {
        let mut hosts: Vec<(String, Vec<&ProcessSpec>)> = Vec::new();
        for p in self.processes.iter().filter(|p| p.robot_played().is_some()) {
            let Some(endpoint) = &p.host else { continue };
            match hosts.iter_mut().find(|(e, _)| e == endpoint) {
                Some((_, robots)) => robots.push(p),
                None => hosts.push((endpoint.clone(), vec![p])),
            }
        }
        hosts
    }

    /// The solver hosts' endpoints, when the run's solvers are remote.
    pub fn solver_hosts(&self) -> Vec<String> {
        self.processes
            .iter()
            .filter(|p| p.kind == Kind::Solver)
            .filter_map(|p| p.host.clone())
            .collect()
    }

    /// Reads a launch file; relative paths in it are taken from its folder.
    pub fn load(path: &Path) -> Result<LaunchFile, InputError> {
        LaunchFile::load_with(path, &[])
    }

    /// Reads a launch file with `overrides` (`lsmdp launch --set`) applied in
    /// order, a later one winning, so a user need not copy a file to change
    /// a value of it. Each override must give a value of the type the file's
    /// key takes; the whole is then checked as a file is ([`LaunchFile::check`]).
    /// A problem is the file's when the file alone has it, else the override's
    /// after which the check never passed again. Paths in an override are
    /// taken from the current folder, where it was typed.
    pub fn load_with(path: &Path, overrides: &[Override]) -> Result<LaunchFile, InputError> {
        let origin = path.display().to_string();
        let mut file = LaunchFile::read(path, &origin)?;
        let mut blame: Option<(Option<&Override>, LaunchProblem)> = file.check().err().map(|p| (None, p));
        if !overrides.is_empty() {
            let mut table = toml::Table::try_from(&file).map_err(|e| InputError {
                origin: origin.clone(),
                line: None,
                problem: format!("cannot apply --set to it: {e}"),
            })?;
            for o in overrides {
                file = o.apply(&mut table).map_err(|problem| o.refusal(problem))?;
                match file.check() {
                    Ok(()) => blame = None,
                    Err(problem) if blame.is_none() => blame = Some((Some(o), problem)),
                    Err(_) => {}
                }
            }
        }
        match blame {
            None => Ok(LaunchFile {
                origin: Origin::File(path.to_path_buf()),
                ..file
            }),
            Some((Some(o), problem)) => Err(o.refusal(problem)),
            Some((None, problem)) => Err(InputError {
                origin,
                line: None,
                problem: problem.to_string(),
            }),
        }
    }

    /// The file at `path` as written, its paths anchored, not yet checked.
    fn read(path: &Path, origin: &str) -> Result<LaunchFile, InputError> {
        let text = std::fs::read_to_string(path).map_err(|e| InputError::unreadable(origin, &e))?;
        let mut file: LaunchFile = toml::from_str(&text).map_err(|e| InputError::from_toml(origin, &text, &e))?;
        let dir = path.parent().unwrap_or(Path::new(""));
        let anchor = |p: &mut Option<PathBuf>| {
            if let Some(p) = p.as_mut().filter(|p| p.is_relative()) {
                *p = dir.join(&*p);
            }
        };
        anchor(&mut file.episode.scenario_file);
        anchor(&mut file.zenoh_config);
        if let Some(layout) = &mut file.episode.layout {
            *layout = world::Layout::anchored(dir, layout);
        }
        for p in &mut file.processes {
            anchor(&mut p.plan);
        }
        Ok(file)
    }

    /// How long the world waits for `robot`'s action, in ms.
    pub fn robot_deadline_ms(&self, robot: u8) -> u64 {
        let spec = self
            .processes
            .iter()
            .find(|p| p.kind.agent().is_some() && p.robot == Some(robot));
        match spec {
            Some(ProcessSpec {
                deadline_ms: Some(ms), ..
            }) => *ms,
            Some(p) if p.kind == Kind::Human => HUMAN_DEADLINE_MS,
            _ => self.deadline_ms,
        }
    }

    /// Exactly one solver and one world, one robot of each colour, distinct
    /// names, and planner values the flags would accept.
    pub fn check(&self) -> Result<(), LaunchProblem> {
        self.check_settings()?;
        self.check_solvers()?;
        self.check_hosts()?;
        self.check_robots()?;
        self.check_names()
    }

    /// The planner's, pruning's and episode's values, and the deadline.
    fn check_settings(&self) -> Result<(), LaunchProblem> {
        self.planner.check()?;
        self.pruning.check()?;
        if self.episode.fixed_length && self.episode.settle_ticks.is_some() {
            return Err(LaunchProblem::SettleAndFixedLength);
        }
        if self.deadline_ms == 0 {
            return Err(LaunchProblem::NoDeadline);
        }
        if let Some(levels) = self.episode.levels
            && let Some(&level) = levels.iter().find(|&&l| l > world::scenario::MAX_LEVEL)
        {
            return Err(LaunchProblem::Level(level));
        }
        if self.episode.ticks == Some(0) {
            return Err(LaunchProblem::NoTicks);
        }
        Ok(())
    }

    /// One world; one solver here or all on other hosts, with the solver's
    /// own settings left to those hosts; Zenoh settings only with hosts.
    fn check_solvers(&self) -> Result<(), LaunchProblem> {
        let count = |k: Kind| self.processes.iter().filter(|p| p.kind == k).count();
        let remote = self.solver_hosts().len();
        if count(Kind::World) != 1 || (remote == 0 && count(Kind::Solver) != 1) {
            return Err(LaunchProblem::SolverAndWorld);
        }
        let defaults = PlannerArgs::default();
        let solver_flags = |p: &PlannerArgs| (p.backend, p.threads, p.memory_mib, p.cache_mib);
        if remote > 0 && solver_flags(&self.planner) != solver_flags(&defaults) {
            return Err(LaunchProblem::SolverSettingsOfHost);
        }
        if self.zenoh_config.is_some() && self.processes.iter().all(|p| p.host.is_none()) {
            return Err(LaunchProblem::ZenohWithoutHosts);
        }
        if remote > 0 && remote != count(Kind::Solver) {
            return Err(LaunchProblem::SolversHereAndThere);
        }
        Ok(())
    }

    /// Only solvers and social or scripted robots on other hosts, each at an endpoint.
    fn check_hosts(&self) -> Result<(), LaunchProblem> {
        for p in &self.processes {
            match (&p.host, p.kind) {
                (None, _) => {}
                (Some(endpoint), Kind::Solver | Kind::Social | Kind::Scripted) => {
                    bus_schemas::endpoint::parse_endpoint(endpoint).map_err(|e| LaunchProblem::Host {
                        process: p.name.clone(),
                        problem: e,
                    })?;
                }
                (Some(_), Kind::Human) => {
                    return Err(LaunchProblem::RemoteHuman(p.name.clone()));
                }
                (Some(_), Kind::World | Kind::Relay) => {
                    return Err(LaunchProblem::RemoteWorld(p.name.clone()));
                }
            }
        }
        Ok(())
    }

    /// One robot of each colour; plans for scripted robots alone; deadlines
    /// for robots alone; one human at most.
    fn check_robots(&self) -> Result<(), LaunchProblem> {
        let is_robot = |p: &&ProcessSpec| p.kind.agent().is_some();
        for robot in 0..2 {
            let n = self
                .processes
                .iter()
                .filter(is_robot)
                .filter(|p| p.robot == Some(robot))
                .count();
            if n != 1 {
                return Err(LaunchProblem::RobotCount { robot, found: n });
            }
        }
        for p in &self.processes {
            if is_robot(&p) && p.robot.is_none_or(|r| r > 1) {
                return Err(LaunchProblem::NoColour(p.name.clone()));
            }
            if (p.kind == Kind::Scripted) != p.plan.is_some() {
                return Err(LaunchProblem::Plan(p.name.clone()));
            }
            if p.deadline_ms == Some(0) {
                return Err(LaunchProblem::NoRobotDeadline(p.name.clone()));
            }
            if p.deadline_ms.is_some() && !is_robot(&p) {
                return Err(LaunchProblem::DeadlineOfNoRobot(p.name.clone()));
            }
        }
        if self.processes.iter().filter(|p| p.kind == Kind::Human).count() > 1 {
            return Err(LaunchProblem::TwoHumans);
        }
        Ok(())
    }

    /// Distinct process names of letters, digits, `_` or `-`.
    fn check_names(&self) -> Result<(), LaunchProblem> {
        if let Some(p) = self.processes.iter().find(|p| {
            p.name.is_empty()
                || !p
                    .name
                    .bytes()
                    .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
        }) {
            return Err(LaunchProblem::Name(p.name.clone()));
        }
        let mut names: Vec<&str> = self.processes.iter().map(|p| p.name.as_str()).collect();
        names.sort();
        if names.windows(2).any(|w| w[0] == w[1]) {
            return Err(LaunchProblem::SameNames);
        }
        Ok(())
    }
}

/// One `--set KEY=VALUE` of `lsmdp launch`: a value of the launch file
/// replaced from the command line, as `ros2 launch` takes arguments. `KEY` is
/// the value's dotted path in the file (`episode.ticks`, `planner.tol`), a
/// `[[process]]` picked by its name (`process.red.kind`); `VALUE` is read as
/// TOML (`20`, `[1, 0]`, `true`), or else taken as a string (`tiny`).
#[derive(Clone, Debug)]
pub struct Override {
    /// As typed, for errors.
    text: String,
    /// The path, one name a step.
    key: Vec<String>,
    /// The value it gets.
    value: toml::Value,
}

impl Override {
    /// Parses `KEY=VALUE`, as `--set` takes it.
    pub fn parse(text: &str) -> Result<Override, OverrideError> {
        let (key, value) = text.split_once('=').ok_or(OverrideError::NoEquals)?;
        let names: Vec<String> = key.split('.').map(str::to_string).collect();
        let bare = |name: &String| {
            !name.is_empty()
                && name
                    .bytes()
                    .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
        };
        if !names.iter().all(bare) {
            return Err(OverrideError::Key(key.to_string()));
        }
        Ok(Override {
            text: text.to_string(),
            key: names,
            value: value
                .parse::<toml::Value>()
                .unwrap_or_else(|_| toml::Value::String(value.to_string())),
        })
    }

    /// Puts the value into `table` (a launch file as TOML) and reads the file
    /// it then is.
    fn apply(&self, table: &mut toml::Table) -> Result<LaunchFile, SetProblem> {
        set_in(table, &self.key, self.value.clone())?;
        table
            .clone()
            .try_into()
            .map_err(|e: toml::de::Error| SetProblem::Value(world::input_error::toml_problem(&e)))
    }

    /// An error of this override, naming it.
    fn refusal(&self, problem: impl std::fmt::Display) -> InputError {
        InputError {
            origin: format!("--set {}", self.text),
            line: None,
            problem: problem.to_string(),
        }
    }
}

/// Sets the value at `keys` in `table`, making the tables on the way that
/// are missing; an array of tables (`process`) is stepped into by the
/// `name` of one of them.
fn set_in(table: &mut toml::Table, keys: &[String], value: toml::Value) -> Result<(), SetProblem> {
    let Some((key, rest)) = keys.split_first() else {
        return Ok(());
    };
    if rest.is_empty() {
        table.insert(key.clone(), value);
        return Ok(());
    }
    let slot = table
        .entry(key.clone())
        .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    match slot {
        toml::Value::Table(inner) => set_in(inner, rest, value),
        toml::Value::Array(items) if items.iter().all(toml::Value::is_table) => {
            let Some((name, rest)) = rest.split_first() else {
                return Ok(());
            };
            let names: Vec<String> = items
                .iter()
                .filter_map(|item| item.get("name").and_then(toml::Value::as_str))
                .map(str::to_string)
                .collect();
            let mut named = items
                .iter_mut()
                .filter(|item| item.get("name").and_then(toml::Value::as_str) == Some(name.as_str()));
            let (Some(item), None) = (named.next(), named.next()) else {
                return Err(SetProblem::NoItem {
                    array: key.clone(),
                    name: name.clone(),
                    names: names.join(", "),
                });
            };
            match item {
                toml::Value::Table(inner) if !rest.is_empty() => set_in(inner, rest, value),
                item => {
                    *item = value;
                    Ok(())
                }
            }
        }
        _ => Err(SetProblem::NotATable(key.clone())),
    }
}

/// A `--set` that is not `KEY=VALUE`.
#[derive(Debug, thiserror::Error)]
pub enum OverrideError {
    /// No `=` in it.
    #[error("write KEY=VALUE, such as episode.ticks=20")]
    NoEquals,
    /// A key that is not a dotted path of names.
    #[error("`{0}` is not a key: names of letters, digits, `_` or `-` joined by dots, such as process.red.kind")]
    Key(String),
}

/// Why an override could not be applied to its launch file.
#[derive(Debug, thiserror::Error)]
enum SetProblem {
    /// A path through a value that is no table.
    #[error("`{0}` is a value, not a table of keys")]
    NotATable(String),
    /// An array of tables with no one (or more than one) of that name.
    #[error("no one [[{array}]] is named `{name}` (the file's are named {names})")]
    NoItem {
        /// The array's key.
        array: String,
        /// The name asked for.
        name: String,
        /// The names there are.
        names: String,
    },
    /// A value the file's key does not take, or a key it does not have.
    #[error("{0}")]
    Value(String),
}

/// Why a launch file, or the flags standing for one, cannot be run: found by
/// [`LaunchFile::check`] before anything starts.
#[derive(Debug, thiserror::Error)]
pub enum LaunchProblem {
    /// A `[planner]` or `[pruning]` value its flag would not take.
    #[error(transparent)]
    Field(#[from] agents::args::FieldValueError),
    /// Both ways of ending an episode at once.
    #[error("[episode]: settle_ticks and fixed_length cannot both be given: a fixed length never settles")]
    SettleAndFixedLength,
    /// The run's deadline is 0.
    #[error("a deadline_ms of 0 leaves no robot time to answer")]
    NoDeadline,
    /// A level above the planner's deepest.
    #[error("episode.levels: level {0} is outside 0..{max}", max = world::scenario::MAX_LEVEL)]
    Level(u8),
    /// An episode of no ticks.
    #[error("episode.ticks must be at least 1")]
    NoTicks,
    /// Not one solver and one world.
    #[error("a run needs exactly one solver and one world process (or, for the solver, solvers all on other hosts)")]
    SolverAndWorld,
    /// Solver settings given to a run whose solvers are on other hosts.
    #[error(
        "backend, threads, memory_mib and cache_mib are the solver host's (`lsmdp serve solver --backend B -- --threads N`), not a run's on remote solvers"
    )]
    SolverSettingsOfHost,
    /// A Zenoh configuration for a run on one host.
    #[error("zenoh_config is for runs with solvers or robots on other hosts (`host`)")]
    ZenohWithoutHosts,
    /// Solvers both here and on other hosts.
    #[error("a run's solvers are all on this host (one) or all on other hosts (`host`), not both")]
    SolversHereAndThere,
    /// A process's host that is no endpoint.
    #[error("process {process}: host {problem}")]
    Host {
        /// The process's name.
        process: String,
        /// What is wrong with its endpoint.
        problem: bus_schemas::endpoint::EndpointError,
    },
    /// A human robot placed on another host.
    #[error("process {0}: a human robot plays at the launcher's terminal, not on another host")]
    RemoteHuman(String),
    /// The world or a relay placed on another host.
    #[error("process {0}: the world runs beside its launcher, which writes its record")]
    RemoteWorld(String),
    /// Not one robot of a colour.
    #[error("a run needs exactly one robot {robot} process, found {found}")]
    RobotCount {
        /// The colour, 0 or 1.
        robot: u8,
        /// How many processes are that robot.
        found: usize,
    },
    /// A robot with no colour, or one other than 0 and 1.
    #[error("process {0} is a robot and needs robot = 0 or 1")]
    NoColour(String),
    /// A plan on a robot that is not scripted, or a scripted one without.
    #[error("process {0}: a scripted robot, and only one, has a plan")]
    Plan(String),
    /// A robot's deadline of 0.
    #[error("process {0}: a deadline_ms of 0 leaves no time to answer")]
    NoRobotDeadline(String),
    /// A deadline on a process that is no robot.
    #[error("process {0}: only robots have a deadline_ms")]
    DeadlineOfNoRobot(String),
    /// Two human robots.
    #[error("one terminal holds one human robot at most")]
    TwoHumans,
    /// A process name with characters a bus name cannot hold.
    #[error("process name `{0}` must be letters, digits, `_` or `-`")]
    Name(String),
    /// Two processes of one name.
    #[error("process names must be distinct")]
    SameNames,
}
