//! Frames on every built-in layout, the paper world's included: the robots
//! are drawn on their cells, the frame has the size `frame::size` says, and
//! a GIF of them decodes to the same pixels.

use std::path::PathBuf;

use inspect::Recording;
use inspect::animation::{Style, write_gif};
use inspect::canvas::Ink;
use inspect::frame;
use world::Layout;
use world::record::{Belief, Header, Parameters, Solves, Tick};

/// A one-tick record on `layout`: both robots step off their start cells
/// where they can, yellow with a belief.
fn one_tick(name: &str, layout: Layout) -> Recording {
    let start = layout.start();
    let before = layout.state_flat(&start);
    let moved = world::Action::ALL
        .iter()
        .flat_map(|&a| world::Action::ALL.iter().map(move |&b| [a, b]))
        .map(|actions| world::step(&layout, &start, actions).as_slice()[0].state)
        .find(|s| *s != start)
        .expect("some joint action moves a robot");
    let belief = Belief::from_marginals([0.9, 0.1, 1.0], [[1.0 / 6.0; 6]; 3], 7);
    Recording {
        path: PathBuf::from(format!("{name}.jsonl")),
        header: Header {
            kind: "header".into(),
            record_version: world::record::RECORD_VERSION,
            writer: "test".into(),
            scenario: format!("{name} test"),
            layout: name.into(),
            levels: [1, 0],
            goals: [vec![], vec![]],
            social: [vec![], vec![]],
            ticks: 1,
            end_rule: world::EndRule::default(),
            seed: 0,
            parameters: Parameters {
                gamma: 0.9,
                beta: 1.0,
                move_cost: 0.1,
                tol: 1e-4,
                max_sweeps: 200,
                prune_threshold: 1e-3,
                top_k: 16,
                backend: "cpu".into(),
            },
        },
        ticks: vec![Tick {
            tick: 0,
            state: before,
            actions: [1, 0],
            defaulted: [false, true],
            next_state: layout.state_flat(&moved),
            clash: true,
            beliefs: [Some(belief), None],
            solves: [Solves { asked: 3, cached: 1 }, Solves::default()],
            end: Some(world::EndReason::MaxTicks),
        }],
        layout,
        cut_short: None,
    }
}

#[test]
fn robots_are_drawn_on_their_cells_on_every_built_in_layout() {
    for name in ["tiny", "small", "medium", "paper"] {
        let recording = one_tick(name, Layout::builtin(name).unwrap());
        let (w, h) = frame::size(&recording.layout);
        let states = [recording.ticks[0].state, recording.ticks[0].next_state];
        let path = std::env::temp_dir().join(format!("lsmdp-frames-{}-{name}.gif", std::process::id()));
        assert_eq!(write_gif(&recording, &path, Style { scale: 2, fps: 4.0 }).unwrap(), 2);
        let mut options = gif::DecodeOptions::new();
        options.set_color_output(gif::ColorOutput::Indexed);
        let mut decoder = options.read_info(std::fs::File::open(&path).unwrap()).unwrap();
        for (k, state) in states.iter().enumerate() {
            let canvas = frame::draw(&recording, k);
            assert_eq!((canvas.width, canvas.height), (w, h), "{name} frame {k}");
            let decoded = decoder.read_next_frame().unwrap().expect("a frame").buffer.to_vec();
            assert_eq!(
                decoded,
                canvas.scaled(2).pixels,
                "{name} frame {k}: the GIF holds the frame"
            );
            for (r, ink) in [Ink::Yellow, Ink::Red].into_iter().enumerate() {
                let (x, y) = frame::cell_centre(&recording.layout, state[2 * r], state[2 * r + 1], 1);
                assert_eq!(canvas.pixels[y * w + x], ink as u8, "{name} frame {k}: robot {r}");
            }
        }
        let _ = std::fs::remove_file(&path);
    }
}

#[test]
fn an_unknown_layout_or_a_state_off_the_layout_is_refused_with_the_file() {
    let dir = std::env::temp_dir().join(format!("lsmdp-frames-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let recording = one_tick("small", Layout::default_small());
    let mut text = serde_json::to_string(&recording.header).unwrap() + "\n";
    let mut tick = recording.ticks[0].clone();
    text.push_str(&serde_json::to_string(&tick).unwrap());
    text.push('\n');
    let path = dir.join("small.jsonl");
    std::fs::write(&path, &text).unwrap();
    assert!(Recording::open(&path, None).is_ok());
    // A layout given that is not the header's is refused before any state is read.
    let err = Recording::open(&path, Some(std::path::Path::new("tiny")))
        .unwrap_err()
        .to_string();
    assert_eq!(
        err,
        format!(
            "{}: played on layout small (5x5); --layout tiny is another (4x4)",
            path.display()
        )
    );
    // A cell the small world does not have.
    tick.next_state = [9, 9, 3, 4, 1, 2, 3, 2];
    let off = serde_json::to_string(&recording.header).unwrap() + "\n" + &serde_json::to_string(&tick).unwrap() + "\n";
    let off_path = dir.join("off.jsonl");
    std::fs::write(&off_path, off).unwrap();
    let err = Recording::open(&off_path, None).unwrap_err().to_string();
    assert!(err.starts_with(&format!("{}:2: ", off_path.display())), "{err}");
    let mut header = recording.header.clone();
    header.layout = "no/such/layout.toml".into();
    let lost = serde_json::to_string(&header).unwrap() + "\n";
    let lost_path = dir.join("lost.jsonl");
    std::fs::write(&lost_path, lost).unwrap();
    let err = Recording::open(&lost_path, None).unwrap_err().to_string();
    assert!(err.contains("lost.jsonl") && err.contains("--layout"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}
