//! The launcher's own lines: one per tick, once both robots' beliefs after
//! it have come (or the next tick began without them), and what the bridges
//! report of other hosts; on the terminal, or in `DIR/progress.log` while a
//! human robot's screen holds the terminal.

use std::fs::File;
use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::Context;
use bus_schemas::{HostEvent, HostReport, Sub, Telemetry, WorldState};
use world::entity::ROBOT_NAMES;

use crate::cold_start::ColdStart;
use crate::console::emit;
use crate::launch_file::{Kind, LaunchFile};
use crate::supervisor::{Listeners, Watch};

/// Where the launcher's own lines go: the terminal, or, while a human
/// robot's screen holds the terminal, `DIR/progress.log`.
pub(crate) struct Console {
    file: Option<File>,
}

impl Console {
    pub(crate) fn for_run(file: &LaunchFile, out: &Path) -> anyhow::Result<Console> {
        if !file.processes.iter().any(|p| p.kind == Kind::Human) {
            return Ok(Console { file: None });
        }
        let path = out.join("progress.log");
        let log = File::create(&path).with_context(|| format!("{}: cannot create", path.display()))?;
        Ok(Console { file: Some(log) })
    }

    /// Lines go to a terminal (not a file), so a progress bar may share it.
    pub(crate) fn is_terminal(&self) -> bool {
        self.file.is_none() && crate::cold_start::on_terminal()
    }

    pub(crate) fn say(&mut self, text: &str) -> std::io::Result<()> {
        use std::io::Write;
        match &mut self.file {
            Some(f) => f.write_all(text.as_bytes()),
            None => emit(text),
        }
    }
}

/// The per-tick lines: a tick is shown once both robots' beliefs after it
/// have arrived, or the next tick has begun without them; before the first,
/// the first tick's cold solves.
pub(crate) struct Progress {
    /// The first tick's solves, shown until the world has moved past it.
    cold: Option<ColdStart>,
    /// The world state that closed the tick waiting to be shown.
    waiting: Option<WorldState>,
    /// Beliefs by the tick they took in, until that tick is shown.
    beliefs: std::collections::BTreeMap<u32, [Option<Telemetry>; 2]>,
}

impl Progress {
    /// The lines of a run whose social robots here make `cold_solves`
    /// requests at the first tick (0: nothing to show before it).
    pub(crate) fn new(cold_solves: u64, console: &mut Console) -> anyhow::Result<Progress> {
        let cold = (cold_solves > 0).then(|| ColdStart::new(cold_solves, console.is_terminal()));
        if let Some(c) = &cold {
            console.say(&c.opening())?;
        }
        Ok(Progress {
            cold,
            waiting: None,
            beliefs: Default::default(),
        })
    }

    pub(crate) fn take_in(
        &mut self,
        ears: &Listeners,
        console: &mut Console,
        watch: &mut dyn Watch,
    ) -> anyhow::Result<()> {
        let mut answered = None;
        while let Some(stats) = ears.stats.receive()? {
            answered = Some(stats.requests);
        }
        if let Some(line) = self.cold.as_mut().and_then(|c| c.answered(answered)) {
            console.say(&line)?;
        }
        for (r, sub) in ears.telemetry.iter().enumerate() {
            while let Some(t) = sub.receive()? {
                watch.telemetry(r, &t);
                self.beliefs.entry(t.tick).or_default()[r] = Some(*t);
            }
        }
        while let Some(s) = ears.states.receive()? {
            if s.tick > 0
                && let Some(cold) = self.cold.take()
            {
                cold.finish();
            }
            watch.state(&s);
            self.flush(console)?;
            self.waiting = (s.tick > 0).then_some(*s);
        }
        let closed = |w: &WorldState| {
            self.beliefs
                .get(&(w.tick - 1))
                .is_some_and(|b| b.iter().all(Option::is_some))
        };
        if self.waiting.as_ref().is_some_and(closed) {
            self.flush(console)?;
        }
        Ok(())
    }

    /// Shows the waiting tick, with whatever beliefs arrived for it.
    pub(crate) fn flush(&mut self, console: &mut Console) -> anyhow::Result<()> {
        let Some(s) = self.waiting.take() else { return Ok(()) };
        let mut line = crate::terminal::tick_head(s.tick - 1, s.last_actions, s.defaulted.map(|d| d != 0));
        let beliefs = self.beliefs.remove(&(s.tick - 1)).unwrap_or_default();
        self.beliefs.retain(|&t, _| t >= s.tick);
        for (r, t) in beliefs.iter().enumerate() {
            if let Some(t) = t.filter(|t| t.has_belief != 0) {
                let (g, p) = world::Goal::ALL
                    .iter()
                    .map(|g| (g.name(), t.goals[g.index()]))
                    .fold(("", f64::MIN), |best, x| if x.1 > best.1 { x } else { best });
                line.push_str(&format!(
                    " | {} thinks {} wants {g} ({p:.2})",
                    ROBOT_NAMES[r],
                    ROBOT_NAMES[1 - r]
                ));
            }
        }
        line.push('\n');
        Ok(console.say(&line)?)
    }
}

/// While a run waits for its bridge to solver hosts: says that no solver
/// host has answered yet, after [`Unanswered::FIRST`] of silence and then
/// every [`Unanswered::AGAIN`], until one answers (serves or refuses).
pub(crate) struct Unanswered<'e> {
    /// The endpoints named (`--solver`).
    endpoints: &'e str,
    since: Instant,
    said: Option<Instant>,
    answered: bool,
}

impl<'e> Unanswered<'e> {
    const FIRST: Duration = Duration::from_secs(2);
    const AGAIN: Duration = Duration::from_secs(10);

    pub(crate) fn new(endpoints: &'e str) -> Unanswered<'e> {
        Unanswered {
            endpoints,
            since: Instant::now(),
            said: None,
            answered: false,
        }
    }

    /// Takes in the host `events` reported since the last call, and says the
    /// silence when it is time to.
    pub(crate) fn heard(&mut self, events: &[HostEvent], console: &mut Console) -> anyhow::Result<()> {
        self.answered |= events
            .iter()
            .any(|e| [HostEvent::Joined, HostEvent::Refused, HostEvent::Lost].contains(e));
        let due = match self.said {
            None => self.since.elapsed() >= Self::FIRST,
            Some(at) => at.elapsed() >= Self::AGAIN,
        };
        if self.answered || !due {
            return Ok(());
        }
        self.said = Some(Instant::now());
        Ok(console.say(&format!(
            "lsmdp run: no solver host answers at {} (is `lsmdp serve solver` running there?); retrying\n",
            self.endpoints
        ))?)
    }
}

/// Says what the bridges found of the remote solver and robot hosts (this
/// launcher cannot restart them, only report them); the events it said.
pub(crate) fn report_hosts(reports: &Sub<HostReport>, console: &mut Console) -> anyhow::Result<Vec<HostEvent>> {
    let mut events = Vec::new();
    while let Some(r) = reports.receive()? {
        let Some(event) = r.event() else {
            console.say(&format!(
                "lsmdp run: a report of event {} from {}, which this schema does not know\n",
                r.event,
                r.name()
            ))?;
            continue;
        };
        events.push(event);
        let robots = match r.clients {
            1 => "1 robot".to_string(),
            n => format!("{n} robots"),
        };
        let line = match event {
            HostEvent::RobotsJoined => format!("robot host {} runs {robots} of this run", r.name()),
            HostEvent::RobotsLost => format!(
                "robot host {} is gone (it runs on another host: this launcher cannot restart it)",
                r.name()
            ),
            HostEvent::RobotsRefused => format!("robot host {} refused (see relay.log)", r.name()),
            HostEvent::RobotsBusy => format!(
                "robot host {} serves another run, or this run's robots offered at another endpoint; the robots offered there wait for it (a robot host serves one run at a time: name each by one endpoint; see relay.log)",
                r.name()
            ),
            HostEvent::RobotsWaiting => format!(
                "no robot host answers at {} yet (is `lsmdp serve robot --listen {}` running there?); still trying",
                r.name(),
                r.name()
            ),
            HostEvent::Joined => format!("solver host {} serves this run", r.name()),
            HostEvent::Lost => format!(
                "solver host {} is gone (it runs on another host: this launcher cannot restart it); the batches of its {} robots go to another host once one is up",
                r.name(),
                r.clients
            ),
            HostEvent::Refused => format!(
                "solver host {} and this run refused each other (see bridge.log); the run goes on with the other hosts named",
                r.name()
            ),
        };
        console.say(&format!("lsmdp run: {line}\n"))?;
    }
    Ok(events)
}
