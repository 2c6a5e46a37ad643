//! The web viewer: a local HTTP server with one page (its HTML and script
//! compiled in: no build step, no CDN) that plays an episode on a canvas
//! with belief curves. A replay serves a record; a live view serves a
//! [`Feed`] that the bus fills tick by tick and streams it to the page as
//! server-sent events.

mod feed;

use std::io::Write;
use std::sync::Arc;
use std::thread::JoinHandle;

pub use feed::{Feed, Meta};

const PAGE: &str = include_str!("page.html");
const SCRIPT: &str = include_str!("viewer.js");

/// A running viewer server; it stops when dropped.
pub struct Viewer {
    server: Arc<tiny_http::Server>,
    url: String,
    accept: Option<JoinHandle<()>>,
}

impl Viewer {
    /// Serves `feed` on `bind:port` (port 0: any free one).
    pub fn start(feed: Arc<Feed>, bind: &str, port: u16) -> Result<Viewer, String> {
        let server = tiny_http::Server::http((bind, port)).map_err(|e| {
            let why = e.to_string();
            if why.contains("in use") {
                format!("{bind}:{port}: the port is in use; choose another with --port")
            } else {
                format!("{bind}:{port}: cannot serve the viewer: {why}")
            }
        })?;
        let server = Arc::new(server);
        let address = server
            .server_addr()
            .to_ip()
            .ok_or_else(|| format!("{bind}:{port}: not an IP address"))?;
        let url = format!("http://{address}/");
        let accept = {
            let server = Arc::clone(&server);
            std::thread::spawn(move || {
                for request in server.incoming_requests() {
                    let feed = Arc::clone(&feed);
                    // One thread a request: an event stream holds its own.
                    std::thread::spawn(move || answer(request, &feed));
                }
            })
        };
        Ok(Viewer {
            server,
            url,
            accept: Some(accept),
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
    }
}

fn answer(request: tiny_http::Request, feed: &Feed) {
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
            stream_events(request, feed, from);
        }
        _ => respond(request, format!("no such page: {route}\n"), "text/plain", 404),
    }
}

/// Server-sent events: each tick that changed since `from`, then `end` when
/// the episode is over; a comment every few seconds keeps the line open.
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
        if update.ended {
            send("event: end\ndata: {}\n\n");
            return;
        }
        if update.ticks.is_empty() && !send(": waiting\n\n") {
            return;
        }
    }
}
