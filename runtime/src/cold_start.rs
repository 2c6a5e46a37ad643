//! The first tick's wait, shown: before it, no table is cached and every
//! social robot solves all 48 hypotheses of each of its belief nodes, which
//! takes seconds to minutes while later ticks start warm. `lsmdp run` and
//! `lsmdp play` say so at once, then show the solve requests answered so far:
//! a bar on a terminal, a plain line every few seconds otherwise.

use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};

/// How often a plain line repeats the count where there is no bar.
const PLAIN_EVERY: Duration = Duration::from_secs(5);

/// Whether stdout and stderr are both a terminal, so a bar on stderr shares
/// the screen with the tick lines on stdout.
pub fn on_terminal() -> bool {
    use std::io::IsTerminal;
    std::io::stderr().is_terminal() && std::io::stdout().is_terminal()
}

/// The display of the first tick's solves, until [`ColdStart::finish`].
pub struct ColdStart {
    total: u64,
    answered: u64,
    started: Instant,
    said: Instant,
    bar: Option<ProgressBar>,
}

impl ColdStart {
    /// The display of `total` solve requests (see
    /// `agents::SocialRobot::solves_next_plan`), as a bar on stderr where
    /// `bar` (stderr is a terminal the caller's lines share), else as plain lines.
    pub fn new(total: u64, bar: bool) -> ColdStart {
        let bar = bar.then(|| {
            let bar = ProgressBar::new(total);
            bar.set_style(
                ProgressStyle::with_template("first tick {wide_bar} {pos}/{len} solve requests answered [{elapsed}]")
                    .expect("a valid template"),
            );
            bar.enable_steady_tick(Duration::from_millis(250));
            bar
        });
        let now = Instant::now();
        ColdStart {
            total,
            answered: 0,
            started: now,
            said: now,
            bar,
        }
    }

    /// The line that opens the wait, to say once before it.
    pub fn opening(&self) -> String {
        format!(
            "first tick: the robots solve every hypothesis cold, {} in all (the slowest tick; later ones start warm from the last)\n",
            crate::console::counted(self.total as usize, "solve request")
        )
    }

    /// `answered` requests are answered so far (`None`: no news); returns
    /// the plain line due now, if any (never while a bar shows the count).
    pub fn answered(&mut self, answered: Option<u64>) -> Option<String> {
        if let Some(n) = answered {
            self.answered = n.min(self.total);
            if let Some(bar) = &self.bar {
                bar.set_position(self.answered);
            }
        }
        if self.bar.is_some() || self.said.elapsed() < PLAIN_EVERY {
            return None;
        }
        self.said = Instant::now();
        Some(format!(
            "first tick: {} of {} solve requests answered ({:.0} s)\n",
            self.answered,
            self.total,
            self.started.elapsed().as_secs_f64()
        ))
    }

    /// The first tick is over: the bar goes, so the tick's line takes its place.
    pub fn finish(self) {
        if let Some(bar) = self.bar {
            bar.finish_and_clear();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn without_a_bar_a_plain_line_comes_every_few_seconds_with_the_count() {
        let mut cold = ColdStart::new(146, false);
        assert_eq!(
            cold.opening(),
            "first tick: the robots solve every hypothesis cold, 146 solve requests in all (the slowest tick; later ones start warm from the last)\n"
        );
        assert_eq!(cold.answered(Some(48)), None, "not yet due");
        cold.said -= PLAIN_EVERY;
        let line = cold.answered(None).expect("due");
        assert!(
            line.starts_with("first tick: 48 of 146 solve requests answered ("),
            "{line}"
        );
        assert_eq!(cold.answered(Some(500)), None);
        cold.said -= PLAIN_EVERY;
        assert!(
            cold.answered(None).unwrap().contains("146 of 146"),
            "clamped to the total"
        );
    }

    #[test]
    fn with_a_bar_no_plain_line_is_said() {
        let mut cold = ColdStart::new(10, true);
        cold.said -= PLAIN_EVERY;
        assert_eq!(cold.answered(Some(3)), None);
        cold.finish();
    }
}
