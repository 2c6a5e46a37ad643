//! `runtime::launch_file::LaunchFile::load` (the file is written to a private
//! temporary folder first, as `lsmdp launch` reads it from disk): a file
//! accepted passes its own check again, has one robot process of each colour
//! with a deadline, and every path in it anchored at the file's folder.

#![no_main]

use std::path::PathBuf;
use std::sync::LazyLock;

use runtime::launch_file::LaunchFile;
use libfuzzer_sys::fuzz_target;
use lsmdp_fuzz::{check_error, text};
use world::scenario::MAX_LEVEL;

/// A folder of this process's own.
static DIR: LazyLock<PathBuf> = LazyLock::new(|| {
    let dir = std::env::temp_dir().join(format!("lsmdp-fuzz-launch-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
});

fuzz_target!(|data: &[u8]| {
    let Some(text) = text(data) else { return };
    let path = DIR.join("run.toml");
    std::fs::write(&path, text).unwrap();
    let origin = path.display().to_string();
    let file = match LaunchFile::load(&path) {
        Ok(file) => file,
        Err(e) => return check_error(&e, &origin, text),
    };
    if let Err(problem) = file.check() {
        panic!("a loaded launch file fails its check: {problem}");
    }
    for robot in 0..2u8 {
        let played = file
            .processes
            .iter()
            .filter(|p| p.robot_played() == Some(usize::from(robot)));
        assert_eq!(played.count(), 1, "robot {robot}");
        assert!(file.robot_deadline_ms(robot) > 0);
    }
    if let Some(levels) = file.episode.levels {
        assert!(levels.iter().all(|&l| l <= MAX_LEVEL));
    }
    let paths = [&file.episode.scenario_file, &file.episode.layout]
        .into_iter()
        .chain(file.processes.iter().map(|p| &p.plan));
    for p in paths.flatten() {
        assert!(p.is_absolute(), "{} is not anchored", p.display());
    }
});
