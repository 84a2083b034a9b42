//! [`Terminal`]: the pipeline's reporter of the `skil` command — progress on stderr (bars on a
//! terminal, log lines otherwise), each finished stage's summary on stdout, warnings on stderr.

use std::cell::RefCell;
use std::io::IsTerminal;
use std::time::Instant;

use indicatif::ProgressBar;
use skil_pipeline::{
    CollectReport, EvalReport, ProgressEvent, ReferenceReport, Reporter, Stage, StageReport,
    TrainReport,
};

use crate::progress::LineLog;

/// Prints what the stages report, as the `skil` commands always have.
pub struct Terminal {
    /// The bar of the loop that is running.
    bar: RefCell<Option<(Stage, ProgressBar)>>,
    /// Log lines instead of bars, when stderr is not a terminal.
    lines: Option<RefCell<LineLog>>,
}

impl Default for Terminal {
    /// Bars when stderr is a terminal, log lines otherwise.
    fn default() -> Self {
        Self {
            bar: RefCell::new(None),
            lines: (!std::io::stderr().is_terminal()).then(|| RefCell::new(LineLog::from_env())),
        }
    }
}

/// The indicatif template of each loop's bar.
fn template(stage: Stage) -> &'static str {
    match stage {
        Stage::Collect => {
            "{spinner} collect [{bar:30}] {pos}/{len} episodes {msg} ({elapsed}, ETA {eta})"
        }
        Stage::Describe => "{msg} [{bar:30}] {pos}/{len} frames, {per_sec}, eta {eta}",
        Stage::Train => "train [{bar:30}] {pos}/{len} steps {msg} ({elapsed}, ETA {eta})",
        Stage::Eval => "eval [{bar:30}] {pos}/{len} episodes {msg} ({elapsed}, ETA {eta})",
        Stage::Track => "track [{bar:30}] {pos}/{len} frames, {per_sec}, eta {eta}",
    }
}

impl Reporter for Terminal {
    fn progress(&self, event: &ProgressEvent<'_>) {
        if let Some(lines) = &self.lines {
            if let Some(line) = lines.borrow_mut().line_at(event, Instant::now()) {
                eprintln!("{line}");
            }
            return;
        }
        let mut slot = self.bar.borrow_mut();
        if slot.as_ref().is_none_or(|(s, _)| *s != event.stage) {
            if let Some((_, old)) = slot.take() {
                old.finish_and_clear();
            }
            *slot = Some((
                event.stage,
                crate::progress::bar(event.total, template(event.stage)),
            ));
        }
        if let Some((_, bar)) = slot.as_ref() {
            bar.set_length(event.total);
            bar.set_position(event.done);
            bar.set_message(event.message.to_string());
        }
    }

    fn progress_done(&self, stage: Stage) {
        if let Some(lines) = &self.lines {
            lines.borrow_mut().end(stage);
        }
        let mut slot = self.bar.borrow_mut();
        if slot.as_ref().is_some_and(|(s, _)| *s == stage)
            && let Some((_, bar)) = slot.take()
        {
            bar.finish_and_clear();
        }
    }

    fn note(&self, text: &str) {
        println!("{text}");
    }

    fn warn(&self, text: &str) {
        eprintln!("{text}");
    }

    fn stage_done(&self, report: StageReport<'_>) {
        match report {
            StageReport::Collect(r) => collected(r),
            StageReport::Reference(r) => referenced(r),
            StageReport::Train(r) => trained(r),
            StageReport::Eval(r) => evaluated(r),
        }
    }
}

fn collected(r: &CollectReport) {
    println!(
        "{}: {} episodes written to {} ({} of {} expert attempts succeeded), {} frames, {:.1} MB, {:.1} s ({:.0} frames/s)",
        r.task,
        r.written,
        r.out.display(),
        r.successes,
        r.attempts,
        r.frames,
        r.bytes as f64 / 1e6,
        r.seconds,
        r.frames as f64 / r.seconds.max(1e-9)
    );
    for (seed, reason) in &r.failures {
        println!("  failed: seed {seed}: {reason}");
    }
}

fn referenced(r: &ReferenceReport) {
    let b = &r.backbone;
    println!("reference of {} from the {}", r.task, r.source);
    println!(
        "  image      {}×{}, sha256 {}",
        r.width,
        r.height,
        &r.image_hash[..16]
    );
    println!("  mask       `{}`: {} pixels", r.mask, r.selected);
    println!(
        "  backbone   {} (weights sha256 {}), {}×{} patches × {}",
        b.model,
        &b.weights[..b.weights.len().min(16)],
        r.grid.0,
        r.grid.1,
        r.feature_dim
    );
    println!(
        "  keypoints  N = {} by `{}` (seed {})",
        r.count, r.proposer, r.seed
    );
    println!(
        "  time       image {:.0} ms, mask {:.0} ms, features {:.0} ms, proposals {:.0} ms",
        r.times.image.as_secs_f64() * 1e3,
        r.times.mask.as_secs_f64() * 1e3,
        r.times.features.as_secs_f64() * 1e3,
        r.times.proposals.as_secs_f64() * 1e3
    );
    println!("wrote {}", r.file.display());
    println!("wrote {}", r.png.display());
}

fn trained(r: &TrainReport) {
    let s = &r.summary;
    eprintln!("training took {:.1} s", r.seconds);
    println!(
        "trained {} of {} steps: last loss {:.4}{}",
        s.steps,
        s.total_steps,
        s.last_loss,
        s.best_val
            .map(|(l, step)| format!(", best validation loss {l:.4} at step {step}"))
            .unwrap_or_default()
    );
    println!(
        "  episodes: {} train, {} validation",
        s.train_episodes.len(),
        s.val_episodes.len()
    );
    if let Some(best) = &s.best_checkpoint {
        println!("wrote {}", best.display());
    }
    println!("wrote {}", s.last_checkpoint.display());
}

fn evaluated(r: &EvalReport) {
    print!("{}", skil_pipeline::eval::markdown(r));
    for f in &r.files {
        println!("wrote {}", f.display());
    }
}

/// Writes `text` to stdout. A reader that went away (`skil tasks | head`) ends the output
/// quietly, as `cat` does, instead of the panic of `println!`.
pub fn write_stdout(text: &str) -> anyhow::Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e.into()),
        _ => Ok(()),
    }
}
