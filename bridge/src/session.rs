//! Opening the Zenoh session of a bridge: a peer on the endpoints the user
//! names and no others (no multicast, no gossip), connections retried while
//! a peer is down, so a bridge may start before the host it connects to.

use zenoh::{Config, Session, Wait};

/// The session of a bridge that listens on `listen` and connects to `connect`
/// (Zenoh endpoints, such as `tcp/127.0.0.1:7447`). `config`, a Zenoh JSON5
/// configuration file (for TLS: see docs/user-guide.md), is read first; these
/// settings go over it.
pub fn open(listen: &[String], connect: &[String], config: Option<&std::path::Path>) -> Result<Session, SessionError> {
    let mut c = match config {
        Some(path) => Config::from_file(path).map_err(|e| SessionError::Config {
            path: path.to_path_buf(),
            problem: one_line(&e),
        })?,
        None => Config::default(),
    };
    let json = |items: &[String]| {
        format!(
            "[{}]",
            items.iter().map(|e| format!("{e:?}")).collect::<Vec<_>>().join(",")
        )
    };
    let settings = [
        ("mode", "\"peer\"".to_string()),
        ("listen/endpoints", json(listen)),
        ("connect/endpoints", json(connect)),
        // Only the hosts named: no multicast discovery on the user's network,
        // and no peers of peers (a run uses the solver hosts it names).
        ("scouting/multicast/enabled", "false".into()),
        ("scouting/gossip/enabled", "false".into()),
        // Open at once, and keep trying a host that is not up (yet, or
        // again) in the background: no timeout (0 would try once only).
        ("connect/timeout_ms", "-1".into()),
        ("connect/exit_on_failure", "false".into()),
        (
            "connect/retry",
            "{period_init_ms: 250, period_max_ms: 1000, period_increase_factor: 2}".into(),
        ),
    ];
    for (key, value) in settings {
        c.insert_json5(key, &value).map_err(|e| SessionError::Setting {
            key,
            value: value.clone(),
            problem: one_line(&e),
        })?;
    }
    zenoh::open(c).wait().map_err(|e| SessionError::Open {
        listening: listen.join(", "),
        problem: one_line(&e),
    })
}

/// Why a bridge's Zenoh session did not open.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// The `--zenoh-config` file is not one Zenoh reads.
    #[error("{}: not a Zenoh configuration: {problem}", path.display())]
    Config {
        /// The file.
        path: std::path::PathBuf,
        /// Zenoh's reason, in one line.
        problem: String,
    },
    /// A setting the bridge puts over the file was refused.
    #[error("Zenoh setting {key} = {value}: {problem}")]
    Setting {
        /// The setting's key.
        key: &'static str,
        /// Its value, in JSON5.
        value: String,
        /// Zenoh's reason, in one line.
        problem: String,
    },
    /// Zenoh could not open the session (a port in use, say).
    #[error("cannot open the Zenoh session (listening on {listening}): {problem}")]
    Open {
        /// The endpoints it was to listen on.
        listening: String,
        /// Zenoh's reason, in one line.
        problem: String,
    },
}

/// An endpoint a bridge cannot use.
#[derive(Debug, thiserror::Error)]
pub enum UnusableEndpoint {
    /// Not an endpoint at all.
    #[error(transparent)]
    Grammar(#[from] bus_schemas::endpoint::EndpointError),
    /// A TLS endpoint, and this build has no TLS.
    #[error("`{0}`: this build has no TLS (build lsmdp-bridge with --features bridge/tls)")]
    NoTls(String),
}

/// A Zenoh error as one line, without the source location it carries.
fn one_line(e: &dyn std::fmt::Display) -> String {
    let text = e.to_string();
    let joined = text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join("; ");
    let cut = joined.split(" at /").next().unwrap_or_default().trim_end_matches('.');
    // The source location cut off took a bracket's other half with it.
    match cut.matches('[').count() > cut.matches(']').count() {
        true => cut.replacen('[', "", 1),
        false => cut.to_string(),
    }
}

/// Checks one endpoint as `--listen` and `--solver` take it
/// ([`bus_schemas::endpoint`]'s grammar), and that this build carries its
/// transport.
pub fn parse_endpoint(text: &str) -> Result<String, UnusableEndpoint> {
    let endpoint = bus_schemas::endpoint::parse_endpoint(text)?;
    match endpoint.split_once('/') {
        Some(("tls", _)) if !cfg!(feature = "tls") => Err(UnusableEndpoint::NoTls(text.to_string())),
        _ => Ok(endpoint),
    }
}
