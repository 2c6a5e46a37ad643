//! The live page's event stream tells apart why no more ticks will come: the
//! episode ended (with its reason), the run stopped before its end, or the
//! viewer itself was stopped; `/episode` says the same to a page loaded later.

use std::io::{Read, Write};
use std::sync::Arc;

use bus_schemas::WorldState;
use inspect::live::Assembler;
use inspect::viewer::{Ending, Feed, Meta, Viewer};
use world::Layout;
use world::record::{Solves, Tick};

fn live_feed() -> Arc<Feed> {
    Arc::new(Feed::new(Meta {
        title: "test".into(),
        subtitle: String::new(),
        layout: Layout::builtin("tiny").unwrap(),
        levels: [Some(0), Some(0)],
        live: true,
    }))
}

fn tick(t: u32) -> Tick {
    let state = [0, 0, 3, 3, 1, 2, 2, 2];
    Tick {
        tick: t,
        state,
        actions: [0, 0],
        defaulted: [false, false],
        next_state: state,
        clash: false,
        beliefs: [None, None],
        solves: [Solves::default(); 2],
        end: None,
    }
}

/// GET `path` from the viewer serving at `url` (HTTP/1.0: the body to the end).
fn get(url: &str, path: &str) -> String {
    let address = url.trim_start_matches("http://").trim_end_matches('/');
    let mut stream = std::net::TcpStream::connect(address).unwrap();
    write!(stream, "GET {path} HTTP/1.0\r\nHost: {address}\r\n\r\n").unwrap();
    let mut response = String::new();
    stream.read_to_string(&mut response).unwrap();
    response.split_once("\r\n\r\n").unwrap().1.to_string()
}

/// The events of a whole stream (`event: NAME` then its `data:` line) of a
/// feed that gets one tick and then `ending`.
fn events_until(ending: Ending) -> Vec<(String, serde_json::Value)> {
    let feed = live_feed();
    let viewer = Viewer::start(Arc::clone(&feed), "127.0.0.1", 0, "--port").unwrap();
    let url = viewer.url().to_string();
    let stream = std::thread::spawn(move || get(&url, "/events?from=0"));
    feed.put(tick(0));
    std::thread::sleep(std::time::Duration::from_millis(100));
    feed.end(ending);
    let text = stream.join().unwrap();
    let snapshot: serde_json::Value = serde_json::from_str(&get(viewer.url(), "/episode")).unwrap();
    let mut events = Vec::new();
    let mut lines = text.lines();
    while let Some(line) = lines.next() {
        if let Some(name) = line.strip_prefix("event: ") {
            let data = lines.next().and_then(|d| d.strip_prefix("data: ")).unwrap();
            events.push((name.to_string(), serde_json::from_str(data).unwrap()));
        }
    }
    let last = &events.last().unwrap().1;
    assert_eq!(
        &snapshot["ending"], last,
        "/episode says what the stream's last event said"
    );
    events
}

#[test]
fn a_viewer_stopped_and_an_episode_ended_are_different_events() {
    let names = |events: &[(String, serde_json::Value)]| events.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>();
    let stopped = events_until(Ending::ViewerStopped);
    assert_eq!(names(&stopped), ["tick", "viewer-stopped"]);
    let ended = events_until(Ending::EpisodeEnded {
        reason: Some("settled".into()),
    });
    assert_eq!(names(&ended), ["tick", "episode-ended"]);
    assert_eq!(ended[1].1["reason"], "settled");
    let run = events_until(Ending::RunStopped {
        why: "the world went away".into(),
    });
    assert_eq!(names(&run), ["tick", "run-stopped"]);
    assert_eq!(run[1].1["why"], "the world went away");
}

#[test]
fn an_assembler_ends_as_the_episode_once_the_world_said_done_else_as_a_stopped_run() {
    let state = [0, 0, 3, 3, 1, 2, 2, 2];
    for (done, event) in [(true, "episode-ended"), (false, "run-stopped")] {
        let feed = live_feed();
        let mut assembler = Assembler::new(Layout::builtin("tiny").unwrap(), Arc::clone(&feed), 2);
        assembler.state(&WorldState::at(0, 2, state, None));
        let next = WorldState::at(1, 2, state, Some(([0, 0], [false, false])));
        assembler.state(&if done { next.last() } else { next });
        // The README's episode, which settled: the reason comes from its record's last line.
        let record = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/episode.jsonl"));
        assembler.end(Some(record));
        assert_eq!(feed.ending().map(|e| e.event()), Some(event), "done: {done}");
        if done {
            assert_eq!(feed.ending().unwrap().json()["reason"], "settled");
        }
        assert_eq!(feed.ticks(), 1, "tick 0, from its two states");
    }
}
