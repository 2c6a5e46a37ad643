//! `lsmdp-bridge`: joins a run's bus on this host to other hosts, over
//! Zenoh. `lsmdp serve solver` starts one in `host` mode beside its solver;
//! `lsmdp run --solver` starts one in `run` mode in the solver's place. A
//! run with robots on robot hosts has a `relay` beside its launcher, and
//! each robot host (`lsmdp serve robot`) a `robot-host` relay for it.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use bridge::opening::ShippedLayout;
use bridge::relay::{self, Offer, RelayOptions, RobotHostOptions};
use bridge::remote_solver::{self, RunOptions};
use bridge::solver_host::{self, Budget, HostOptions};
use bridge::{Common, Failure, session};
use clap::{Parser, Subcommand};

/// The Zenoh bridge of an lsmdp bus.
#[derive(Parser)]
#[command(name = "lsmdp-bridge", version)]
struct Args {
    #[command(subcommand)]
    mode: Mode,
}

/// What every mode is told: the bus on this host and Zenoh's configuration.
#[derive(clap::Args)]
struct BusArgs {
    /// This host's bus: the run's, or this host's own.
    #[arg(long, value_parser = bus_schemas::parse_prefix)]
    prefix: String,
    /// A Zenoh configuration file (JSON5), for TLS and the like.
    #[arg(long, value_name = "FILE")]
    zenoh_config: Option<PathBuf>,
}

impl BusArgs {
    /// What both solver modes are told.
    fn common(self) -> Common {
        Common {
            prefix: self.prefix,
            zenoh_config: self.zenoh_config,
        }
    }
}

impl BusArgs {
    fn relay(self) -> RelayOptions {
        RelayOptions {
            prefix: self.prefix,
            zenoh_config: self.zenoh_config,
        }
    }
}

#[derive(Subcommand)]
enum Mode {
    /// Serve runs on other hosts, of any layout, each with a solver of its
    /// layout that `lsmdp serve solver` starts when this bridge asks (see `--solvers`).
    Host {
        #[command(flatten)]
        bus: BusArgs,
        /// Serve runs of this layout only (a file or a built-in name); its solver starts at once.
        #[arg(long, value_name = "FILE")]
        layout: Option<PathBuf>,
        /// The folder where this bridge asks for solvers: `BUS.want` (the solver's flags), answered by `BUS.refused`.
        #[arg(long, value_name = "DIR")]
        solvers: PathBuf,
        /// The memory all its solvers may hold together, in MiB [default: no limit].
        #[arg(long, value_name = "MIB", value_parser = clap::value_parser!(u64).range(1..))]
        memory_mib: Option<u64>,
        /// Each solver's table cache, in MiB.
        #[arg(long, value_name = "MIB", default_value_t = 2048, value_parser = clap::value_parser!(u64).range(1..))]
        cache_mib: u64,
        /// The Zenoh endpoints to listen on (comma-separated).
        #[arg(long, value_delimiter = ',', default_value = "tcp/127.0.0.1:7447", value_parser = session::parse_endpoint)]
        listen: Vec<String>,
        /// How runs' logs name this host [default: the machine's name].
        #[arg(long)]
        name: Option<String>,
    },
    /// Be the solver of the run on this bus, sending its batches to solver hosts.
    Run {
        #[command(flatten)]
        bus: BusArgs,
        /// The run's layout, shipped to the hosts (a file or a built-in name) [default: the built-in small world].
        #[arg(long, value_name = "FILE")]
        layout: Option<PathBuf>,
        /// The solver hosts' Zenoh endpoints (comma-separated).
        #[arg(long, value_delimiter = ',', required = true, value_parser = session::parse_endpoint)]
        solver: Vec<String>,
        /// How long the run may be without a usable solver host before it stops, in seconds.
        #[arg(long, value_name = "S", default_value_t = 30, value_parser = clap::value_parser!(u64).range(1..=86_400))]
        host_timeout_s: u64,
    },
    /// Carry the run on this bus to the robot hosts its launcher's offers name.
    Relay {
        #[command(flatten)]
        bus: BusArgs,
        /// An offer of robots to one robot host, as the launcher wrote it
        /// (JSON with its `endpoint` and `robots`); one per robot host.
        #[arg(long, value_name = "FILE", required = true)]
        offer: Vec<PathBuf>,
    },
    /// On a robot host: wait for a run's offer of robots, write it to
    /// `--taken`, then carry that run to this host's bus.
    RobotHost {
        #[command(flatten)]
        bus: BusArgs,
        /// The Zenoh endpoints to listen on (comma-separated).
        #[arg(long, value_delimiter = ',', default_value = "tcp/127.0.0.1:7448", value_parser = session::parse_endpoint)]
        listen: Vec<String>,
        /// How runs' logs name this host [default: the machine's name].
        #[arg(long)]
        name: Option<String>,
        /// Where to write the offer taken (this host starts its robots from it).
        #[arg(long, value_name = "FILE")]
        taken: PathBuf,
        /// How long the run may be gone before this relay ends, in seconds.
        #[arg(long, value_name = "S", default_value_t = 30, value_parser = clap::value_parser!(u64).range(1..=86_400))]
        run_timeout_s: u64,
    },
}

fn main() -> ExitCode {
    let args = match bus_schemas::process::parse_args::<Args>("lsmdp-bridge") {
        Ok(a) => a,
        Err(code) => return code,
    };
    match serve(args.mode) {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::CannotGoOn(why)) => {
            eprintln!("lsmdp-bridge: error: {why}");
            ExitCode::from(bus_schemas::process::CANNOT_GO_ON)
        }
        Err(other) => {
            eprintln!("lsmdp-bridge: error: {other}");
            ExitCode::from(1)
        }
    }
}

fn serve(mode: Mode) -> Result<(), Failure> {
    match mode {
        Mode::Host {
            bus,
            layout,
            solvers,
            memory_mib,
            cache_mib,
            listen,
            name,
        } => solver_host::serve(&HostOptions {
            common: bus.common(),
            name: name.unwrap_or_else(machine_name),
            listen,
            only: layout,
            folder: solvers,
            budget: Budget {
                limit_mib: memory_mib,
                cache_mib,
            },
        }),
        Mode::Run {
            bus,
            layout,
            solver,
            host_timeout_s,
        } => {
            let (shipped, layout) =
                ShippedLayout::from_arg(layout.as_deref()).map_err(|e| Failure::Error(e.to_string()))?;
            remote_solver::bridge(&RunOptions {
                common: bus.common(),
                layout: shipped,
                fingerprint: layout.fingerprint(),
                connect: solver,
                host_timeout: Duration::from_secs(host_timeout_s),
            })
        }
        Mode::Relay { bus, offer } => {
            let offers = offer.iter().map(|path| read_offer(path)).collect::<Result<_, _>>()?;
            let token = std::env::var(bus_schemas::RUN_TOKEN)
                .ok()
                .and_then(|t| t.parse().ok())
                .ok_or_else(|| {
                    Failure::Error(format!(
                        "a relay is started by its run's launcher, which sets {}",
                        bus_schemas::RUN_TOKEN
                    ))
                })?;
            relay::launcher(&bus.relay(), offers, token)
        }
        Mode::RobotHost {
            bus,
            listen,
            name,
            taken,
            run_timeout_s,
        } => relay::robot_host(
            &bus.relay(),
            &RobotHostOptions {
                listen,
                name: name.unwrap_or_else(machine_name),
                taken,
                run_timeout: Duration::from_secs(run_timeout_s),
            },
        ),
    }
}

/// An offer file: its text, and the robot host and robots it names.
fn read_offer(path: &std::path::Path) -> Result<Offer, Failure> {
    let bad = |why: String| Failure::Error(format!("{}: {why}", path.display()));
    let text = std::fs::read_to_string(path).map_err(|e| bad(format!("cannot read the offer: {e}")))?;
    let offer: bus_schemas::offer::Offer =
        serde_json::from_str(&text).map_err(|e| bad(format!("not an offer: {e}")))?;
    let endpoint = session::parse_endpoint(&offer.endpoint).map_err(|e| bad(e.to_string()))?;
    let robots = offer.robot_numbers();
    Ok(Offer { endpoint, text, robots })
}

/// This machine's name, as the kernel has it.
fn machine_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname").map_or_else(|_| "solver-host".into(), |n| n.trim().to_string())
}
