//! The grammar of a host's address, as every flag and file that names one
//! takes it (`--solver`, `--listen`, `--robot-host`, a launch file's
//! `host`): `tcp/HOST:PORT`, or `tls/HOST:PORT`. One parser, so the launcher
//! refuses what the bridge would refuse, before anything starts.

/// Why a text is no endpoint.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{text}` {why}: write tcp/HOST:PORT, such as tcp/127.0.0.1:7447")]
pub struct EndpointError {
    /// The text given.
    pub text: String,
    /// What is wrong with it.
    pub why: &'static str,
}

/// The transports a host can be reached over.
pub const TRANSPORTS: [&str; 2] = ["tcp", "tls"];

/// Checks `text` as an endpoint and gives it back: a transport of
/// [`TRANSPORTS`], a host name or address, a port 1 to 65535, and
/// optionally Zenoh's `#` settings after it.
pub fn parse_endpoint(text: &str) -> Result<String, EndpointError> {
    let why = |why| EndpointError {
        text: text.to_string(),
        why,
    };
    let (transport, address) = text.split_once('/').ok_or_else(|| why("has no transport"))?;
    if !TRANSPORTS.contains(&transport) {
        return Err(why("names a transport other than tcp or tls"));
    }
    let address = address.split('#').next().unwrap_or_default();
    let (host, port) = address.rsplit_once(':').ok_or_else(|| why("has no port"))?;
    let host_chars = |c: char| c.is_ascii_alphanumeric() || ".-_[]:".contains(c);
    if host.is_empty() || !host.chars().all(host_chars) {
        return Err(why("has no host name or address"));
    }
    if port.parse::<u16>().is_err() || port == "0" {
        return Err(why("has a port that is not 1 to 65535"));
    }
    Ok(text.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_are_read_as_the_bridge_takes_them() {
        for good in [
            "tcp/127.0.0.1:7447",
            "tls/gpu-1.lab:7447",
            "tcp/[::1]:7448",
            "tcp/host:1#iface=lo",
        ] {
            assert_eq!(parse_endpoint(good).as_deref(), Ok(good));
        }
        for (bad, why) in [
            ("127.0.0.1:7447", "has no transport"),
            ("udp/127.0.0.1:7447", "names a transport other than tcp or tls"),
            ("tcp/127.0.0.1", "has no port"),
            ("tcp/:7447", "has no host name or address"),
            ("tcp/host:0", "has a port that is not 1 to 65535"),
            ("tcp/host:65536", "has a port that is not 1 to 65535"),
        ] {
            assert_eq!(parse_endpoint(bad).map_err(|e| e.why), Err(why), "{bad}");
        }
    }
}
