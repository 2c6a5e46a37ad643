//! `lsmdp-bridge`: joins a run's bus on this host to solver hosts on others,
//! over Zenoh. `lsmdp serve solver` starts one in `host` mode beside its
//! solver; `lsmdp run --solver` starts one in `run` mode in the solver's place.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use bridge::remote_solver::{self, RunOptions};
use bridge::solver_host::{self, HostOptions};
use bridge::{Common, Failure, session};
use clap::{Parser, Subcommand};
use world::Layout;

/// The Zenoh bridge of an lsmdp bus.
#[derive(Parser)]
#[command(name = "lsmdp-bridge", version)]
struct Args {
    #[command(subcommand)]
    mode: Mode,
}

/// What both modes are told: the bus on this host, its layout, Zenoh's configuration.
#[derive(clap::Args)]
struct CommonArgs {
    /// This host's bus: the run's, or this solver host's own.
    #[arg(long, value_parser = bus_schemas::parse_prefix)]
    prefix: String,
    /// The layout file its solver solves [default: the built-in small world].
    #[arg(long, value_name = "FILE")]
    layout: Option<PathBuf>,
    /// A Zenoh configuration file (JSON5), for TLS and the like.
    #[arg(long, value_name = "FILE")]
    zenoh_config: Option<PathBuf>,
}

impl CommonArgs {
    /// The options, the layout read for its fingerprint.
    fn common(self) -> Result<Common, Failure> {
        let layout = match &self.layout {
            Some(path) => Layout::load(path).map_err(|e| Failure::Error(e.to_string()))?,
            None => Layout::default_small(),
        };
        Ok(Common {
            prefix: self.prefix,
            fingerprint: layout.fingerprint(),
            zenoh_config: self.zenoh_config,
        })
    }
}

#[derive(Subcommand)]
enum Mode {
    /// Serve batches from runs on other hosts with the solver on this host's bus.
    Host {
        #[command(flatten)]
        common: CommonArgs,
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
        common: CommonArgs,
        /// The solver hosts' Zenoh endpoints (comma-separated).
        #[arg(long, value_delimiter = ',', required = true, value_parser = session::parse_endpoint)]
        solver: Vec<String>,
        /// How long the run may be without a usable solver host before it stops, in seconds.
        #[arg(long, value_name = "S", default_value_t = 30, value_parser = clap::value_parser!(u64).range(1..=86_400))]
        host_timeout_s: u64,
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
        Err(Failure::Error(why)) => {
            eprintln!("lsmdp-bridge: error: {why}");
            ExitCode::from(1)
        }
    }
}

fn serve(mode: Mode) -> Result<(), Failure> {
    match mode {
        Mode::Host { common, listen, name } => solver_host::serve(&HostOptions {
            common: common.common()?,
            name: name.unwrap_or_else(machine_name),
            listen,
        }),
        Mode::Run {
            common,
            solver,
            host_timeout_s,
        } => remote_solver::bridge(&RunOptions {
            common: common.common()?,
            connect: solver,
            host_timeout: Duration::from_secs(host_timeout_s),
        }),
    }
}

/// This machine's name, as the kernel has it.
fn machine_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname").map_or_else(|_| "solver-host".into(), |n| n.trim().to_string())
}
