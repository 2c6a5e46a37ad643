//! The messages. Bump [`SCHEMA_VERSION`] whenever any of them changes.
//!
//! Every message is plain old data (`bytemuck::Pod`: `#[repr(C)]`, no
//! padding, any bits valid, checked at compile time), so any of them can
//! cross between hosts as the same bytes it has in shared memory; the Zenoh
//! bridge carries solve requests, answers and the solver's counters
//! (`crate::frame`).

use iceoryx2::prelude::ZeroCopySend;

/// The version of every message below, announced in each [`Hello`].
pub const SCHEMA_VERSION: u32 = 6;

/// Marks a [`Hello`] as ours, whatever its version.
pub const HELLO_MAGIC: u32 = 0x4c53_4d44;

/// The most hypotheses a mixture may combine (all 48 of docs/design.md §4).
pub const MAX_MIXTURE: usize = 48;

/// The most states one solve request may ask Q for.
pub const MAX_QUERY: usize = 4;

/// The most requests in one solve batch.
pub const MAX_BATCH: usize = 64;

/// The most ticks the world keeps for late joiners (its episode horizon cap).
pub const MAX_HISTORY: usize = 1024;

/// The longest record path a [`RunHeader`] carries, in bytes.
pub const MAX_RECORD_PATH: usize = 1024;

/// What kind of process says hello.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Role {
    /// The world process.
    World = 1,
    /// The solver process.
    Solver = 2,
    /// A robot.
    Agent = 3,
    /// A bridge that is not in the solver's place: a solver host's
    /// (`lsmdp serve solver`), which carries batches between the Zenoh
    /// network and the solver on its host, or a relay of a run's topics
    /// between the launcher's host and a robot host (`lsmdp serve robot`).
    Bridge = 4,
}

impl Role {
    /// The role of a [`Hello::role`] number.
    pub fn from_u32(n: u32) -> Option<Role> {
        [Role::World, Role::Solver, Role::Agent, Role::Bridge]
            .into_iter()
            .find(|r| *r as u32 == n)
    }
}

/// Sent once by every process when its ports are open: the ready handshake.
/// Its layout never changes, so any version can read any other's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
#[type_name("lsmdp::Hello")]
pub struct Hello {
    /// [`HELLO_MAGIC`].
    pub magic: u32,
    /// The sender's [`SCHEMA_VERSION`].
    pub schema: u32,
    /// [`Role`] as a number.
    pub role: u32,
    /// The robot, for agents.
    pub robot: u32,
    /// The sender's process id.
    pub pid: u32,
    /// The bytes of `detail` used.
    pub detail_len: u32,
    /// What it serves on, in its own words (a solver: its backend), UTF-8;
    /// empty for most processes.
    pub detail: [u8; 64],
}

impl Hello {
    /// What the process says it serves on, as far as it is valid UTF-8.
    pub fn detail(&self) -> String {
        let len = (self.detail_len as usize).min(self.detail.len());
        String::from_utf8_lossy(&self.detail[..len]).into_owned()
    }
}

/// `text` cut to `N` bytes at a character boundary, and its length: the
/// fixed-size strings of messages.
pub(crate) fn fixed_text<const N: usize>(text: &str) -> ([u8; N], u32) {
    let mut end = text.len().min(N);
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    let mut bytes = [0; N];
    bytes[..end].copy_from_slice(&text.as_bytes()[..end]);
    (bytes, end as u32)
}

/// Launcher to every process.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
#[type_name("lsmdp::Command")]
pub struct Command {
    /// [`SCHEMA_VERSION`].
    pub schema: u32,
    /// A [`CommandKind`]'s code.
    pub command: u32,
    /// The run's token ([`crate::RUN_TOKEN`]): processes obey only their own launcher.
    pub token: u64,
}

/// What a [`Command`] says, as the processes read it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CommandKind {
    /// The world starts ticking.
    Start,
    /// Everyone exits cleanly.
    Stop,
    /// To the world: robot 0 or 1 is gone for good (out of restarts); it
    /// stays every tick from now on without a deadline's wait.
    Gone(usize),
}

impl CommandKind {
    /// The code of the kind on the wire.
    pub fn code(self) -> u32 {
        match self {
            CommandKind::Start => 1,
            CommandKind::Stop => 2,
            CommandKind::Gone(robot) => 3 + u32::from(robot >= 1),
        }
    }

    /// The kind of wire code `code`, if it is one.
    pub fn from_code(code: u32) -> Option<CommandKind> {
        match code {
            1 => Some(CommandKind::Start),
            2 => Some(CommandKind::Stop),
            3 | 4 => Some(CommandKind::Gone(code as usize - 3)),
            _ => None,
        }
    }
}

impl Command {
    /// `kind` from the launcher holding `token`.
    pub fn new(kind: CommandKind, token: u64) -> Command {
        Command {
            schema: SCHEMA_VERSION,
            command: kind.code(),
            token,
        }
    }

    /// What it says, if it is a command of this schema's.
    pub fn kind(&self) -> Option<CommandKind> {
        CommandKind::from_code(self.command)
    }
}

/// The world each tick: the state robots act in and what happened last tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
#[type_name("lsmdp::WorldState")]
pub struct WorldState {
    /// [`SCHEMA_VERSION`].
    pub schema: u32,
    /// The tick about to be played (when `done`, the ticks played: an
    /// episode may end before its horizon).
    pub tick: u32,
    /// Ticks in the episode at most.
    pub horizon: u32,
    /// `x0,y0,x1,y1,xw,yw,xl,yl`.
    pub state: [u8; 8],
    /// The joint action of the previous tick (tick 0: stays).
    pub last_actions: [u8; 2],
    /// Whether each robot's last action was the world's default (it did not answer).
    pub defaulted: [u8; 2],
    /// 1 when the episode is over: no action is wanted for `tick`.
    pub done: u8,
    /// Unused; keeps the layout explicit.
    pub reserved: [u8; 3],
}

impl WorldState {
    /// The state message of `tick` of an episode of `horizon` ticks, in
    /// `state`, after the joint action and defaults of the tick before
    /// (`previous`; none at tick 0). The world sends these; a robot rebuilding
    /// from a record makes the same ones.
    pub fn at(tick: u32, horizon: u32, state: [u8; 8], previous: Option<([u8; 2], [bool; 2])>) -> WorldState {
        WorldState {
            schema: SCHEMA_VERSION,
            tick,
            horizon,
            state,
            last_actions: previous.map_or([0; 2], |p| p.0),
            defaulted: previous.map_or([0; 2], |p| p.1.map(u8::from)),
            done: u8::from(tick == horizon),
            reserved: [0; 3],
        }
    }

    /// The same message marked as the episode's last: the end rule ended it
    /// (at its horizon, [`WorldState::at`] marks it already).
    pub fn last(self) -> WorldState {
        WorldState { done: 1, ..self }
    }
}

/// What a run is, published once by its world (history 1, so every late
/// joiner gets it): a viewer learns the layout from it, and reads the ticks
/// played before it joined from the record it names (the bus is one
/// host's shared memory, so the file is on this host).
#[derive(Clone, Copy, PartialEq, Eq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
#[type_name("lsmdp::RunHeader")]
pub struct RunHeader {
    /// [`SCHEMA_VERSION`].
    pub schema: u32,
    /// Ticks in the episode at most (its cap).
    pub ticks: u32,
    /// The seed of the clash draws.
    pub seed: u64,
    /// The layout's grid: width, height.
    pub grid: [u8; 2],
    /// The layout's cells of tree, saw, fire, yellow, red, water and log at
    /// the start (`world::Layout::entity_cells`).
    pub cells: [u8; 7],
    /// Unused; keeps the layout explicit.
    pub reserved: [u8; 3],
    /// The bytes of `record` used; 0 when the path did not fit.
    pub record_len: u32,
    /// The absolute path of the record the world writes (or a player plays).
    pub record: [u8; MAX_RECORD_PATH],
}

impl RunHeader {
    /// The header of an episode of `ticks` ticks at most, drawn with `seed`, on
    /// the layout of `grid` and `cells`, recorded at `record` (absolute; one
    /// longer than [`MAX_RECORD_PATH`] is left out).
    pub fn new(ticks: u32, seed: u64, grid: [u8; 2], cells: [u8; 7], record: &std::path::Path) -> RunHeader {
        use std::os::unix::ffi::OsStrExt;
        let bytes = record.as_os_str().as_bytes();
        let mut path = [0; MAX_RECORD_PATH];
        let fits = bytes.len() <= MAX_RECORD_PATH;
        if fits {
            path[..bytes.len()].copy_from_slice(bytes);
        }
        RunHeader {
            schema: SCHEMA_VERSION,
            ticks,
            seed,
            grid,
            cells,
            reserved: [0; 3],
            record_len: if fits { bytes.len() as u32 } else { 0 },
            record: path,
        }
    }

    /// The record's path, when the header carries one.
    pub fn record(&self) -> Option<std::path::PathBuf> {
        use std::os::unix::ffi::OsStrExt;
        let len = self.record_len as usize;
        (len > 0 && len <= MAX_RECORD_PATH)
            .then(|| std::path::PathBuf::from(std::ffi::OsStr::from_bytes(&self.record[..len])))
    }
}

/// The record's path as text, not its 1024 bytes (`lsmdp topic echo` prints this).
impl std::fmt::Debug for RunHeader {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunHeader")
            .field("schema", &self.schema)
            .field("ticks", &self.ticks)
            .field("seed", &self.seed)
            .field("grid", &self.grid)
            .field("cells", &self.cells)
            .field("record", &self.record())
            .finish()
    }
}

/// A robot's action for one tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
#[type_name("lsmdp::Action")]
pub struct ActionMsg {
    /// [`SCHEMA_VERSION`].
    pub schema: u32,
    /// Which robot sends it (must match the service).
    pub robot: u32,
    /// The tick it is for (must be the current one).
    pub tick: u32,
    /// 0 stay, 1 up, 2 down, 3 left, 4 right.
    pub action: u32,
}

/// What a robot believes after a tick, published for anyone to watch.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
#[type_name("lsmdp::Telemetry")]
pub struct Telemetry {
    /// [`SCHEMA_VERSION`].
    pub schema: u32,
    /// The robot.
    pub robot: u32,
    /// The tick whose joint action the belief has taken in.
    pub tick: u32,
    /// [`Telemetry::SOCIAL`], [`Telemetry::SCRIPTED`] or [`Telemetry::HUMAN`].
    pub kind: u32,
    /// Its level of reasoning.
    pub level: u32,
    /// 1 when the belief fields hold a belief (level ≥ 1).
    pub has_belief: u32,
    /// Hypotheses still held.
    pub held: u32,
    /// Solve requests made for this tick.
    pub solves_asked: u32,
    /// Of those, answered from the solver's cache.
    pub solves_cached: u32,
    /// Unused; keeps the layout explicit.
    pub reserved: u32,
    /// `P(g ∈ G̃)` per goal.
    pub goals: [f64; 3],
    /// Per grounding goal, the distribution over the six interaction types.
    pub interactions: [[f64; 6]; 3],
}

impl Telemetry {
    /// A planning robot with beliefs.
    pub const SOCIAL: u32 = 1;
    /// A robot playing a plan file.
    pub const SCRIPTED: u32 = 2;
    /// A robot driven from a keyboard.
    pub const HUMAN: u32 = 3;
}

/// One value-iteration problem (the solver crate's `SolveRequest`).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
#[type_name("lsmdp::SolveRequest")]
pub struct SolveRequestMsg {
    /// [`SCHEMA_VERSION`].
    pub schema: u32,
    /// The planning robot.
    pub robot: u32,
    /// State part of its reward, coefficients of `b(·, g, k)`.
    pub reward: [f32; 6],
    /// Cost of one of its moves.
    pub move_cost: f32,
    /// Convergence tolerance.
    pub tol: f32,
    /// Sweep cap.
    pub max_sweeps: u32,
    /// 1 when `warm_start` names a table.
    pub has_warm_start: u32,
    /// The table to start from.
    pub warm_start: u64,
    /// Mixture entries used (0: a uniform opponent).
    pub mixture_len: u32,
    /// Query states used.
    pub query_len: u32,
    /// Mixture weights.
    pub mixture_weights: [f32; MAX_MIXTURE],
    /// Mixture tables.
    pub mixture_tables: [u64; MAX_MIXTURE],
    /// Dense state indices whose Q is wanted.
    pub query: [u32; MAX_QUERY],
}

/// The answer to one [`SolveRequestMsg`].
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
#[type_name("lsmdp::SolveResult")]
pub struct SolveResultMsg {
    /// [`SCHEMA_VERSION`].
    pub schema: u32,
    /// [`SolveResultMsg::OK`] or an error.
    pub status: u32,
    /// The table solved (`OK`), or the table that does not exist (`UNKNOWN_TABLE`).
    pub table: u64,
    /// Sweeps it took.
    pub sweeps: u32,
    /// `max|ΔV|` of its last sweep.
    pub residual: f32,
    /// 1 when the cache answered.
    pub cached: u32,
    /// Query states answered.
    pub query_len: u32,
    /// Q per query state.
    pub q: [[f32; 5]; MAX_QUERY],
    /// Boltzmann policy per query state.
    pub policy: [[f32; 5]; MAX_QUERY],
    /// With [`SolveResultMsg::BUSY`]: how long to wait before sending again, in ms.
    pub retry_after_ms: u32,
    /// Unused; keeps the layout explicit.
    pub reserved: u32,
}

impl SolveResultMsg {
    /// Solved.
    pub const OK: u32 = 0;
    /// A table the request names does not exist.
    pub const UNKNOWN_TABLE: u32 = 1;
    /// The request is invalid.
    pub const INVALID: u32 = 2;
    /// The solver is too busy; retry later.
    pub const BUSY: u32 = 3;
    /// The request's tables would not fit the solver's device memory.
    pub const OUT_OF_MEMORY: u32 = 4;
}

/// Asks the solver for one of its tables.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
#[type_name("lsmdp::TableRequest")]
pub struct TableRequest {
    /// [`SCHEMA_VERSION`].
    pub schema: u32,
    /// Unused; keeps the layout explicit.
    pub reserved: u32,
    /// The table.
    pub table: u64,
}

/// The solver's counters, after every batch.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
#[type_name("lsmdp::SolverStats")]
pub struct SolverStatsMsg {
    /// [`SCHEMA_VERSION`].
    pub schema: u32,
    /// Unused; keeps the layout explicit.
    pub reserved: u32,
    /// Batches served.
    pub batches: u64,
    /// Requests received.
    pub requests: u64,
    /// Of those, answered from the cache.
    pub cached: u64,
    /// Requests refused.
    pub errors: u64,
    /// Sweeps run.
    pub sweeps: u64,
    /// Tables evicted.
    pub evicted: u64,
    /// Bytes of tables held.
    pub table_bytes: u64,
    /// Milliseconds the last batch took.
    pub last_batch_ms: f64,
    /// State backups done (one state, all joint actions).
    pub backups: u64,
    /// Batches answered busy because the queue was full.
    pub busy: u64,
    /// Batches dropped because their client left before they were served.
    pub abandoned: u64,
    /// Batches waiting now.
    pub queued: u64,
}

/// What a run's bridge tells its launcher about the remote solver hosts it
/// uses: the launcher reports them, and cannot restart them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
#[type_name("lsmdp::HostReport")]
pub struct HostReport {
    /// [`SCHEMA_VERSION`].
    pub schema: u32,
    /// A [`HostEvent`]'s code.
    pub event: u32,
    /// Robots' clients whose batches it now serves (`JOINED`), or that moved
    /// to other hosts (`LOST`).
    pub clients: u32,
    /// The bytes of `name` used.
    pub name_len: u32,
    /// The host's name and Zenoh id, as the bridge writes them in its log (UTF-8).
    pub name: [u8; 96],
}

/// What a [`HostReport`] says happened.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HostEvent {
    /// A solver host was found and serves this run.
    Joined,
    /// A solver host is gone; its clients' batches go to the others.
    Lost,
    /// A solver host was refused (another schema or layout).
    Refused,
    /// A robot host took this run's robots there (`clients` of them).
    RobotsJoined,
    /// A robot host is gone; its `clients` robots stay for the rest of the
    /// episode (the relay has told the world they are gone).
    RobotsLost,
    /// A robot host was refused (another schema).
    RobotsRefused,
    /// A robot host serves another run now: this run's robots wait for it.
    RobotsBusy,
    /// No robot host has answered at the endpoint `name` yet.
    RobotsWaiting,
}

impl HostEvent {
    const ALL: [HostEvent; 8] = [
        HostEvent::Joined,
        HostEvent::Lost,
        HostEvent::Refused,
        HostEvent::RobotsJoined,
        HostEvent::RobotsLost,
        HostEvent::RobotsRefused,
        HostEvent::RobotsBusy,
        HostEvent::RobotsWaiting,
    ];

    /// The code of the event on the wire: 1 to 8.
    pub fn code(self) -> u32 {
        HostEvent::ALL
            .iter()
            .position(|&e| e == self)
            .map_or(0, |i| i as u32 + 1)
    }

    /// The event of wire code `code`, if it is one.
    pub fn from_code(code: u32) -> Option<HostEvent> {
        let i = usize::try_from(code).ok()?.checked_sub(1)?;
        HostEvent::ALL.get(i).copied()
    }
}

impl HostReport {
    /// The report of `event` about the host `name` (cut to 96 bytes at a character boundary).
    pub fn new(event: HostEvent, name: &str, clients: u32) -> HostReport {
        let (name, name_len) = fixed_text(name);
        HostReport {
            schema: SCHEMA_VERSION,
            event: event.code(),
            clients,
            name_len,
            name,
        }
    }

    /// What happened, if the code is one of this schema's.
    pub fn event(&self) -> Option<HostEvent> {
        HostEvent::from_code(self.event)
    }

    /// The host's name, as far as it is valid UTF-8.
    pub fn name(&self) -> String {
        let len = (self.name_len as usize).min(self.name.len());
        String::from_utf8_lossy(&self.name[..len]).into_owned()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn command_kinds_keep_their_wire_codes() {
        let kinds = [
            CommandKind::Start,
            CommandKind::Stop,
            CommandKind::Gone(0),
            CommandKind::Gone(1),
        ];
        let codes: Vec<u32> = kinds.iter().map(|k| k.code()).collect();
        assert_eq!(codes, [1, 2, 3, 4], "the codes older builds send");
        for kind in kinds {
            assert_eq!(Command::new(kind, 7).kind(), Some(kind));
        }
        assert_eq!(CommandKind::from_code(0), None);
        assert_eq!(CommandKind::from_code(5), None);
    }

    #[test]
    fn a_run_header_carries_its_record_path_or_none_when_too_long() {
        let path = std::path::Path::new("/tmp/run/record.jsonl");
        let header = RunHeader::new(40, 7, [4, 4], [1, 12, 7, 0, 15, 9, 10], path);
        assert_eq!(header.record().as_deref(), Some(path));
        let long = std::path::PathBuf::from(format!("/{}", "x".repeat(MAX_RECORD_PATH)));
        assert_eq!(RunHeader::new(40, 7, [4, 4], [0; 7], &long).record(), None);
    }

    #[test]
    fn host_events_keep_their_wire_codes() {
        let codes: Vec<u32> = HostEvent::ALL.iter().map(|e| e.code()).collect();
        assert_eq!(codes, [1, 2, 3, 4, 5, 6, 7, 8], "the codes older builds send");
        for event in HostEvent::ALL {
            assert_eq!(HostReport::new(event, "h", 1).event(), Some(event));
        }
        assert_eq!(HostEvent::from_code(0), None);
        assert_eq!(HostEvent::from_code(9), None);
    }
}
