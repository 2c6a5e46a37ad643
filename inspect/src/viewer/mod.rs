//! The web viewer: a local HTTP server with one page (its HTML and script
//! compiled in: no build step, no CDN) that plays an episode on a canvas
//! with belief curves. A replay serves a record; a live view serves a
//! [`Feed`] that the bus fills tick by tick and streams it to the page as
//! server-sent events.

mod feed;

use std::io::Write;
use std::net::IpAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

pub use feed::{Ending, Feed, Meta, Update};

const PAGE: &str = include_str!("page.html");
const SCRIPT: &str = include_str!("viewer.js");

/// How long a stopping viewer lets its event streams send what is left.
const DRAIN: Duration = Duration::from_secs(2);

/// Why the viewer's server could not start.
#[derive(Debug, thiserror::Error)]
pub enum ViewerError {
    /// Another server holds the port.
    #[error("{bind}:{port}: the port is in use; choose another with {flag}")]
    PortInUse {
        /// The address asked for.
        bind: String,
        /// The port asked for.
        port: u16,
        /// The flag that chose the port (`--port`, `--view-port`).
        flag: &'static str,
    },
    /// The server could not listen there for another reason.
    #[error("{bind}:{port}: cannot serve the viewer: {error}")]
    Serve {
        /// The address asked for.
        bind: String,
        /// The port asked for.
        port: u16,
        /// What the server said.
        error: Box<dyn std::error::Error + Send + Sync>,
    },
    /// The server listens on something that is not an IP address.
    #[error("{bind}:{port}: not an IP address")]
    NotIp {
        /// The address asked for.
        bind: String,
        /// The port asked for.
        port: u16,
    },
}

/// A running viewer server; it stops when dropped.
pub struct Viewer {
    server: Arc<tiny_http::Server>,
    url: String,
    accept: Option<JoinHandle<()>>,
    /// Event streams still sending.
    streams: Arc<AtomicUsize>,
}

impl Viewer {
    /// Serves `feed` on `bind:port` (port 0: any free one); `port_flag` is
    /// the flag that chose the port, for the error that it is in use.
    pub fn start(feed: Arc<Feed>, bind: &str, port: u16, port_flag: &'static str) -> Result<Viewer, ViewerError> {
        let in_use = |e: &(dyn std::error::Error + 'static)| {
            e.downcast_ref::<std::io::Error>()
                .is_some_and(|e| e.kind() == std::io::ErrorKind::AddrInUse)
        };
        let bind = bind.to_string();
        let server = tiny_http::Server::http((bind.as_str(), port)).map_err(|error| {
            if in_use(error.as_ref()) {
                ViewerError::PortInUse {
                    bind: bind.clone(),
                    port,
                    flag: port_flag,
                }
            } else {
                ViewerError::Serve {
                    bind: bind.clone(),
                    port,
                    error,
                }
            }
        })?;
        let server = Arc::new(server);
        let address = server.server_addr().to_ip().ok_or(ViewerError::NotIp { bind, port })?;
        let url = format!("http://{address}/");
        let streams = Arc::new(AtomicUsize::new(0));
        let accept = {
            let server = Arc::clone(&server);
            let streams = Arc::clone(&streams);
            let loopback = address.ip().is_loopback();
            std::thread::spawn(move || {
                for request in server.incoming_requests() {
                    let feed = Arc::clone(&feed);
                    let streams = Arc::clone(&streams);
                    // One thread a request: an event stream holds its own.
                    std::thread::spawn(move || answer(request, &feed, &streams, loopback));
                }
            })
        };
        Ok(Viewer {
            server,
            url,
            accept: Some(accept),
            streams,
        })
    }

    /// Where the page is.
    pub fn url(&self) -> &str {
        &self.url
    }
}

impl Drop for Viewer {
    fn drop(&mut self) {
        self.server.unblock();
        if let Some(accept) = self.accept.take() {
            let _ = accept.join();
        }
        // An ended feed's streams send their last ticks and its ending, then stop.
        let started = Instant::now();
        while self.streams.load(Ordering::Acquire) > 0 && started.elapsed() < DRAIN {
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

/// Whether a request names this machine as its host: a page another site
/// loads in the browser (DNS rebinding) names that site, and is refused
/// while the viewer serves only this machine.
fn local_host(request: &tiny_http::Request) -> bool {
    let host = request
        .headers()
        .iter()
        .find(|h| h.field.equiv("Host"))
        .map_or("", |h| h.value.as_str());
    let name = host.rsplit_once(':').map_or(host, |(name, _)| name);
    let name = name.trim_start_matches('[').trim_end_matches(']');
    name == "localhost" || name.parse::<IpAddr>().is_ok()
}

fn answer(request: tiny_http::Request, feed: &Feed, streams: &AtomicUsize, loopback: bool) {
    let path = request.url().to_string();
    let (route, query) = path.split_once('?').unwrap_or((&path, ""));
    let respond = |request: tiny_http::Request, body: String, kind: &str, status: u16| {
        let header = tiny_http::Header::from_bytes("Content-Type", kind).expect("a valid header");
        let response = tiny_http::Response::from_string(body)
            .with_header(header)
            .with_status_code(status);
        // A page that went away mid-answer is no error of ours.
        let _ = request.respond(response);
    };
    if loopback && !local_host(&request) {
        return respond(
            request,
            "this viewer serves only this machine\n".into(),
            "text/plain",
            403,
        );
    }
    match route {
        "/" | "/index.html" => respond(request, PAGE.to_string(), "text/html; charset=utf-8", 200),
        "/viewer.js" => respond(request, SCRIPT.to_string(), "text/javascript; charset=utf-8", 200),
        "/episode" => respond(request, feed.snapshot().to_string(), "application/json", 200),
        "/events" => {
            let from = query
                .split('&')
                .find_map(|kv| kv.strip_prefix("from="))
                .and_then(|v| v.parse().ok())
                .unwrap_or(0);
            streams.fetch_add(1, Ordering::AcqRel);
            stream_events(request, feed, from);
            streams.fetch_sub(1, Ordering::AcqRel);
        }
        _ => respond(request, format!("no such page: {route}\n"), "text/plain", 404),
    }
}

/// Server-sent events: each tick that changed since `from` (`tick`), then,
/// once no more will come, the [`Ending`]'s own event (`episode-ended`,
/// `run-stopped` or `viewer-stopped`); a comment every few seconds keeps
/// the line open.
fn stream_events(request: tiny_http::Request, feed: &Feed, mut from: u64) {
    let mut out = request.into_writer();
    let head =
        "HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-cache\r\nConnection: close\r\n\r\n";
    let mut send = |text: &str| out.write_all(text.as_bytes()).and_then(|()| out.flush()).is_ok();
    if !send(head) {
        return;
    }
    loop {
        let update = feed.wait_since(from, std::time::Duration::from_secs(5));
        for tick in &update.ticks {
            if !send(&format!("event: tick\ndata: {tick}\n\n")) {
                return;
            }
        }
        from = update.seq;
        if let Some(ending) = &update.ending {
            send(&format!("event: {}\ndata: {}\n\n", ending.event(), ending.json()));
            return;
        }
        if update.ticks.is_empty() && !send(": waiting\n\n") {
            return;
        }
    }
}
