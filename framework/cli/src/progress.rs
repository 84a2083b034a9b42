//! Progress of the long-running commands (collect, describe, train, eval) on stderr, in one
//! style: indicatif bars on a terminal, and periodic log lines ([`LineLog`]) when stderr is a
//! file or a pipe, where bars would print nothing and a redirected run would look hung.

use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};
use skil_pipeline::{ProgressEvent, Stage};

/// A bar of `len` steps drawn with the indicatif `template` (the project's `=> ` bar
/// characters; indicatif's default style when the template does not parse).
pub fn bar(len: u64, template: &str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template(template)
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar
}

/// Seconds between two log lines of a loop unless `SKIL_PROGRESS_INTERVAL` says otherwise.
pub const DEFAULT_INTERVAL_SECS: f64 = 30.0;

/// Progress as log lines: one when a loop starts, then at most one per interval, and one when
/// it completes.
#[derive(Debug)]
pub struct LineLog {
    interval: Duration,
    current: Option<LoopState>,
}

/// The loop being logged.
#[derive(Debug)]
struct LoopState {
    stage: Stage,
    started: Instant,
    /// Units done when the loop was first seen (a resumed training starts past 0).
    first_done: u64,
    last_line: Instant,
    finished: bool,
}

/// What a stage counts.
fn unit(stage: Stage) -> &'static str {
    match stage {
        Stage::Collect | Stage::Eval => "episodes",
        Stage::Describe | Stage::Track => "frames",
        Stage::Train => "steps",
    }
}

/// The stage's name in a log line.
fn name(stage: Stage) -> &'static str {
    match stage {
        Stage::Collect => "collect",
        Stage::Describe => "describe",
        Stage::Train => "train",
        Stage::Eval => "eval",
        Stage::Track => "track",
    }
}

/// A duration as `1h 02m`, `3m 05s` or `12s`.
pub fn clock(seconds: f64) -> String {
    let s = seconds.max(0.0).round() as u64;
    match (s / 3600, s % 3600 / 60, s % 60) {
        (0, 0, s) => format!("{s}s"),
        (0, m, s) => format!("{m}m {s:02}s"),
        (h, m, _) => format!("{h}h {m:02}m"),
    }
}

impl LineLog {
    /// A log with a line every `interval` at most.
    pub fn new(interval: Duration) -> Self {
        Self {
            interval,
            current: None,
        }
    }

    /// The interval from `SKIL_PROGRESS_INTERVAL` (seconds, ≥ 0), else
    /// [`DEFAULT_INTERVAL_SECS`].
    pub fn from_env() -> Self {
        let secs = std::env::var("SKIL_PROGRESS_INTERVAL")
            .ok()
            .and_then(|v| v.trim().parse::<f64>().ok())
            .filter(|s| s.is_finite() && *s >= 0.0)
            .unwrap_or(DEFAULT_INTERVAL_SECS);
        Self::new(Duration::from_secs_f64(secs))
    }

    /// The line to print for `event` at `now`, if one is due.
    pub fn line_at(&mut self, event: &ProgressEvent<'_>, now: Instant) -> Option<String> {
        let new_loop = self.current.as_ref().is_none_or(|c| c.stage != event.stage);
        if new_loop {
            self.current = Some(LoopState {
                stage: event.stage,
                started: now,
                first_done: event.done,
                last_line: now,
                finished: false,
            });
        }
        let state = self.current.as_mut()?;
        let complete = event.total > 0 && event.done >= event.total;
        let due = new_loop
            || (complete && !state.finished)
            || now.duration_since(state.last_line) >= self.interval;
        if !due || (state.finished && complete) {
            return None;
        }
        state.last_line = now;
        state.finished = complete;
        let elapsed = now.duration_since(state.started).as_secs_f64();
        let mut line = format!("{} {}", name(event.stage), event.done);
        if event.total > 0 {
            line += &format!(
                "/{} {} ({:.0} %)",
                event.total,
                unit(event.stage),
                100.0 * event.done as f64 / event.total as f64
            );
        } else {
            line += &format!(" {}", unit(event.stage));
        }
        if !event.message.is_empty() {
            line += &format!(" {}", event.message);
        }
        line += &format!(", {} elapsed", clock(elapsed));
        let since = event.done.saturating_sub(state.first_done);
        if !complete && event.total > 0 && since > 0 && elapsed > 0.0 {
            let rate = since as f64 / elapsed;
            line += &format!(
                ", ETA {}",
                clock((event.total - event.done.min(event.total)) as f64 / rate)
            );
        }
        Some(line)
    }

    /// Forgets the loop of `stage` once it has ended, so that a rerun of it logs from the
    /// start.
    pub fn end(&mut self, stage: Stage) {
        if self.current.as_ref().is_some_and(|c| c.stage == stage) {
            self.current = None;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn event(done: u64, total: u64) -> ProgressEvent<'static> {
        ProgressEvent {
            stage: Stage::Train,
            done,
            total,
            message: "loss 0.1000",
        }
    }

    #[test]
    fn logs_the_start_then_once_per_interval_and_the_end() {
        let mut log = LineLog::new(Duration::from_secs(30));
        let t0 = Instant::now();
        let at = |s: u64| t0 + Duration::from_secs(s);
        assert_eq!(
            log.line_at(&event(1, 100), at(0)).as_deref(),
            Some("train 1/100 steps (1 %) loss 0.1000, 0s elapsed")
        );
        assert_eq!(log.line_at(&event(10, 100), at(10)), None);
        assert_eq!(
            log.line_at(&event(31, 100), at(30)).as_deref(),
            Some("train 31/100 steps (31 %) loss 0.1000, 30s elapsed, ETA 1m 09s")
        );
        assert_eq!(log.line_at(&event(40, 100), at(45)), None);
        assert_eq!(
            log.line_at(&event(100, 100), at(50)).as_deref(),
            Some("train 100/100 steps (100 %) loss 0.1000, 50s elapsed")
        );
        // Nothing more once complete, and a new stage starts its own log.
        assert_eq!(log.line_at(&event(100, 100), at(200)), None);
        let eval = ProgressEvent {
            stage: Stage::Eval,
            done: 0,
            total: 0,
            message: "",
        };
        assert_eq!(
            log.line_at(&eval, at(201)).as_deref(),
            Some("eval 0 episodes, 0s elapsed")
        );
    }

    #[test]
    fn clock_reads_like_a_person_writes_it() {
        assert_eq!(clock(12.4), "12s");
        assert_eq!(clock(185.0), "3m 05s");
        assert_eq!(clock(3720.0), "1h 02m");
    }
}
