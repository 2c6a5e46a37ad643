//! A record reopened by a restarted world: what is kept, what is dropped,
//! what is refused.

use world::EpisodeArgs;
use world::record::{Header, Parameters, RecordWriter, Solves, Tick};

fn header(ticks: u32) -> Header {
    let episode = EpisodeArgs {
        ticks: Some(ticks),
        ..EpisodeArgs::default()
    }
    .resolve()
    .unwrap();
    let parameters = Parameters {
        gamma: 0.9,
        beta: 1.0,
        move_cost: 0.1,
        tol: 1e-4,
        max_sweeps: 200,
        prune_threshold: 1e-3,
        top_k: 16,
        backend: "cpu".into(),
    };
    Header::new(&episode, parameters)
}

fn tick(n: u32) -> Tick {
    Tick {
        tick: n,
        state: [n as u8; 8],
        actions: [0, 1],
        defaulted: [false; 2],
        next_state: [n as u8 + 1; 8],
        clash: false,
        beliefs: [None, None],
        solves: [Solves::default(); 2],
        end: None,
    }
}

fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("lsmdp-record-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir.join("record.jsonl")
}

#[test]
fn resume_keeps_whole_lines_drops_a_cut_one_and_appends_after() {
    let path = scratch("cut");
    let mut writer = RecordWriter::create(&path, &header(5)).unwrap();
    writer.tick(&tick(0)).unwrap();
    writer.tick(&tick(1)).unwrap();
    drop(writer);
    let whole = std::fs::read_to_string(&path).unwrap();
    // A world killed while writing tick 2's line.
    std::fs::write(&path, format!("{whole}{{\"tick\":2,\"sta")).unwrap();
    let (mut writer, kept) = RecordWriter::resume(&path, &header(5)).unwrap();
    assert_eq!(kept, vec![tick(0), tick(1)]);
    writer.tick(&tick(2)).unwrap();
    drop(writer);
    let expected = format!("{whole}{}\n", serde_json::to_string(&tick(2)).unwrap());
    assert_eq!(std::fs::read_to_string(&path).unwrap(), expected);
}

#[test]
fn resume_refuses_another_episode_and_creates_a_missing_record() {
    let path = scratch("other");
    RecordWriter::create(&path, &header(5)).unwrap();
    let err = RecordWriter::resume(&path, &header(6)).err().unwrap();
    assert!(
        err.to_string().contains(":1: the record is of another episode"),
        "{err}"
    );
    let missing = scratch("missing");
    let (_, kept) = RecordWriter::resume(&missing, &header(5)).unwrap();
    assert!(kept.is_empty());
    assert_eq!(std::fs::read_to_string(&missing).unwrap().lines().count(), 1);
}
