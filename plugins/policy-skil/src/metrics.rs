//! `metrics.jsonl`: the loss history as it grows, one JSON object per line (`step`,
//! `train_loss`, `val_loss`, `lr`), flushed as each record is made, so a running training can be
//! followed (`tail -f`) and read by other tools (pandas' `read_json(lines=True)`, jq). A resumed
//! run rewrites the file from the checkpoint's history first: the lines a killed run wrote after
//! its last checkpoint go, and the file always matches the run that the checkpoint continues.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::{LossRecord, PolicyError};

/// File name of the metrics log in a training's output folder.
pub const METRICS: &str = "metrics.jsonl";

/// The open metrics log of a training run.
#[derive(Debug)]
pub struct MetricsLog {
    path: PathBuf,
    file: BufWriter<File>,
}

impl MetricsLog {
    /// Creates (or replaces) `path` holding `history`, the records made so far (none for a new
    /// run; the checkpoint's for a resumed one).
    pub fn start(path: &Path, history: &[LossRecord]) -> Result<Self, PolicyError> {
        let file = File::create(path).map_err(|e| PolicyError::io(path, e))?;
        let mut log = Self {
            path: path.to_path_buf(),
            file: BufWriter::new(file),
        };
        for record in history {
            log.write(record)?;
        }
        log.file.flush().map_err(|e| PolicyError::io(path, e))?;
        Ok(log)
    }

    /// Appends `record` and flushes it to the file.
    pub fn append(&mut self, record: &LossRecord) -> Result<(), PolicyError> {
        self.write(record)?;
        self.file
            .flush()
            .map_err(|e| PolicyError::io(&self.path, e))
    }

    fn write(&mut self, record: &LossRecord) -> Result<(), PolicyError> {
        serde_json::to_writer(&mut self.file, record)
            .map_err(|e| PolicyError::io(&self.path, e))?;
        self.file
            .write_all(b"\n")
            .map_err(|e| PolicyError::io(&self.path, e))
    }
}

/// Reads a metrics log back (one [`LossRecord`] per line; blank lines are skipped).
pub fn read_metrics(path: &Path) -> Result<Vec<LossRecord>, PolicyError> {
    let text = std::fs::read_to_string(path).map_err(|e| PolicyError::io(path, e))?;
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            serde_json::from_str(l)
                .map_err(|e| PolicyError::io(path, format!("line {}: {e}", i + 1)))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(step: usize) -> LossRecord {
        LossRecord {
            step,
            train_loss: 1.0 / step as f32,
            val_loss: step.is_multiple_of(2).then_some(0.5),
            lr: 1e-4,
        }
    }

    #[test]
    fn a_restart_keeps_the_checkpoints_history_and_drops_later_lines() {
        let dir = tempfile::tempdir().expect("dir");
        let path = dir.path().join(METRICS);
        let mut log = MetricsLog::start(&path, &[]).expect("start");
        for step in 1..=3 {
            log.append(&record(step)).expect("append");
        }
        // Flushed line by line: a reader sees every record before the run ends.
        assert_eq!(read_metrics(&path).expect("read").len(), 3);
        drop(log);
        // Resumed from a checkpoint taken after step 2: step 3's line is gone.
        let mut log = MetricsLog::start(&path, &[record(1), record(2)]).expect("restart");
        log.append(&record(4)).expect("append");
        let steps: Vec<usize> = read_metrics(&path)
            .expect("read")
            .iter()
            .map(|r| r.step)
            .collect();
        assert_eq!(steps, [1, 2, 4]);
        let text = std::fs::read_to_string(&path).expect("text");
        assert_eq!(
            text.lines().next(),
            Some(r#"{"step":1,"train_loss":1.0,"val_loss":null,"lr":0.0001}"#)
        );
    }
}
