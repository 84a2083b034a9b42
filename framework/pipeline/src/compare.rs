//! `skil compare SPEC --policies skil,dp,dp3 [--demos 10,20] [--situations 0,1,2,3]
//! [--splits train,test]`: the paper's comparison tables. Every policy (and demonstration
//! count) is a grid point of [`sweep`](crate::sweep) over `policy.plugin` (and
//! `policy.train.demos`), so the points share one dataset and the descriptor cache, and a point
//! whose checkpoint is current is not retrained. Each trained point is then evaluated on every
//! (split, situation) cell with the same episode seeds, and `OUT/compare.{md,json,svg}` hold one
//! row per point: success with its Wilson 95 % interval per cell, the policy's mean inference
//! time per chunk and the training time.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, bail};
use serde::Serialize;
use skil_core::plugin::Split;
use toml::Value;

use crate::Pipeline;
use crate::eval::{EvalOptions, eval, wilson95};
use crate::sweep::{SweepAxis, SweepOptions, train_points, write_table};

/// What to compare (`skil compare`).
#[derive(Debug, Clone, PartialEq)]
pub struct CompareOptions {
    /// The task spec; its `[policy] plugin` is replaced by each of `policies`.
    pub spec: PathBuf,
    /// Policy plugins, e.g. `skil`, `dp`, `dp3`.
    pub policies: Vec<String>,
    /// Demonstration counts (empty: the spec's `policy.train.demos`).
    pub demos: Vec<usize>,
    /// Situations 0–3 to evaluate in.
    pub situations: Vec<u8>,
    /// Splits to evaluate on.
    pub splits: Vec<Split>,
    /// Output folder.
    pub out: PathBuf,
    /// Train each point at most this many steps.
    pub max_steps: Option<usize>,
    /// Evaluation episodes per cell.
    pub episodes: usize,
    /// Episodes per instance in the evaluations (default: the spec's).
    pub episodes_per_instance: Option<u64>,
    /// Cap evaluation episodes at this many ticks (default: `[task] max_steps`).
    pub eval_max_steps: Option<u32>,
}

/// One evaluation cell of a row.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CompareCell {
    /// `train` or `test`.
    pub split: String,
    /// The situation.
    pub situation: u8,
    /// Episodes.
    pub episodes: usize,
    /// Of them, successful.
    pub successes: usize,
    /// Success rate.
    pub rate: f64,
    /// Wilson 95 % interval.
    pub ci95: [f64; 2],
}

/// One policy (at one demonstration count).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CompareRow {
    /// The policy plugin.
    pub policy: String,
    /// Demonstrations it trained on.
    pub demos: usize,
    /// Its folder (spec, checkpoint, evaluation reports).
    pub dir: PathBuf,
    /// The checkpoint evaluated.
    pub checkpoint: PathBuf,
    /// One cell per (split, situation), splits outermost.
    pub cells: Vec<CompareCell>,
    /// Mean milliseconds of a policy call (one chunk) over every evaluation tick that called it.
    pub policy_ms: Option<f64>,
    /// Seconds training took (`None`: the checkpoint was current and reused).
    pub train_seconds: Option<f64>,
    /// Best validation loss and its step, when trained now.
    pub best_val: Option<(f64, usize)>,
}

/// What [`compare()`] did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CompareReport {
    /// The spec.
    pub spec: PathBuf,
    /// The task.
    pub task: String,
    /// First evaluation seed of every cell.
    pub seed: u64,
    /// One row per (policy, demos), policies outermost.
    pub rows: Vec<CompareRow>,
    /// Wall-clock seconds.
    pub seconds: f64,
    /// The files written.
    pub files: Vec<PathBuf>,
}

fn split_name(split: Split) -> &'static str {
    match split {
        Split::Train => "train",
        Split::Test => "test",
    }
}

/// Trains what is missing and evaluates every policy in every cell.
pub fn compare(pipeline: &Pipeline, args: &CompareOptions) -> anyhow::Result<CompareReport> {
    let t0 = Instant::now();
    if args.policies.is_empty() {
        bail!("nothing to compare: give --policies, e.g. skil,dp,dp3");
    }
    if let Some(bad) = args
        .policies
        .iter()
        .find(|p| pipeline.trainables().get(p).is_none())
    {
        bail!(
            "--policies: `{bad}` is not a trainable policy (trainable: {})",
            pipeline.trainables().names().join(", ")
        );
    }
    if args.situations.is_empty() || args.splits.is_empty() {
        bail!("--situations and --splits need at least one value each");
    }
    if let Some(s) = args.situations.iter().find(|s| **s > 3) {
        bail!("--situations: {s} does not exist (the paper's are 0–3)");
    }
    let mut axes = vec![SweepAxis {
        key: "policy.plugin".into(),
        values: args.policies.iter().cloned().map(Value::String).collect(),
    }];
    if !args.demos.is_empty() {
        axes.push(SweepAxis {
            key: "policy.train.demos".into(),
            values: args
                .demos
                .iter()
                .map(|d| Value::Integer(*d as i64))
                .collect(),
        });
    }
    let sweep = SweepOptions {
        spec: args.spec.clone(),
        axes,
        out: args.out.clone(),
        max_steps: args.max_steps,
        eval_episodes: args.episodes,
        episodes_per_instance: args.episodes_per_instance,
        eval_max_steps: args.eval_max_steps,
    };
    let (task, points) = train_points(pipeline, &sweep)?;
    let seed = EvalOptions::new(&args.spec, PathBuf::new()).seed;
    let mut rows = Vec::with_capacity(points.len());
    for p in points {
        let policy = p
            .settings
            .iter()
            .find(|(k, _)| k == "policy.plugin")
            .map(|(_, v)| v.clone())
            .context("a compared point has no policy")?;
        let mut cells = Vec::new();
        let (mut policy_calls, mut policy_ms_sum) = (0usize, 0.0f64);
        for &split in &args.splits {
            for &situation in &args.situations {
                let mut options = EvalOptions::new(&p.spec, &p.checkpoint)
                    .episodes(args.episodes)
                    .split(split)
                    .out(
                        p.dir
                            .join(format!("eval-{}-s{situation}", split_name(split))),
                    )
                    .overwrite(true);
                options.situation = situation;
                options.episodes_per_instance = args.episodes_per_instance;
                options.max_steps = args.eval_max_steps;
                options.reference = p.reference.clone();
                let report = eval(pipeline, &options)?;
                let (episodes, successes) = report
                    .cells
                    .iter()
                    .fold((0, 0), |(n, k), c| (n + c.episodes, k + c.successes));
                if let Some(l) = report.latency.iter().find(|l| l.stage == "policy") {
                    policy_calls += l.count;
                    policy_ms_sum += l.mean_ms * l.count as f64;
                }
                cells.push(CompareCell {
                    split: split_name(split).into(),
                    situation,
                    episodes,
                    successes,
                    rate: successes as f64 / episodes.max(1) as f64,
                    ci95: wilson95(successes, episodes),
                });
            }
        }
        rows.push(CompareRow {
            policy,
            demos: p.demos,
            dir: p.dir,
            checkpoint: p.checkpoint,
            cells,
            policy_ms: (policy_calls > 0).then(|| policy_ms_sum / policy_calls as f64),
            train_seconds: p.train_seconds,
            best_val: p.best_val,
        });
    }
    let mut report = CompareReport {
        spec: args.spec.clone(),
        task,
        seed,
        rows,
        seconds: t0.elapsed().as_secs_f64(),
        files: Vec::new(),
    };
    let [md, json] = write_table(&args.out, "compare", &report.markdown(), &report)?;
    let (svg, png) = (args.out.join("compare.svg"), args.out.join("compare.png"));
    crate::compare_plot::write(&report, &svg)?;
    crate::compare_plot::write(&report, &png)?;
    report.files = vec![md, json, svg, png];
    Ok(report)
}

impl CompareReport {
    /// The table as Markdown: one row per policy and demonstration count, one column per
    /// (split, situation) cell.
    pub fn markdown(&self) -> String {
        let Some(first) = self.rows.first() else {
            return format!("# Comparison on {}\n\nNo policies.\n", self.task);
        };
        let heads: Vec<String> = first
            .cells
            .iter()
            .map(|c| format!("{} · situation {}", c.split, c.situation))
            .collect();
        let mut out = format!(
            "# Comparison on {}\n\nSpec `{}`; every cell from seed {} on, the same seeds for every \
             policy; success (successes/episodes) with its Wilson 95 % interval.\n\n| policy | \
             demos | {} | policy ms | training |\n|---|---|{}---|---|\n",
            self.task,
            self.spec.display(),
            self.seed,
            heads.join(" | "),
            "---|".repeat(heads.len())
        );
        for r in &self.rows {
            let cells: Vec<String> = r
                .cells
                .iter()
                .map(|c| {
                    format!(
                        "{:.0} % ({}/{}; {:.0}–{:.0} %)",
                        100.0 * c.rate,
                        c.successes,
                        c.episodes,
                        100.0 * c.ci95[0],
                        100.0 * c.ci95[1]
                    )
                })
                .collect();
            out += &format!(
                "| {} | {} | {} | {} | {} |\n",
                r.policy,
                r.demos,
                cells.join(" | "),
                r.policy_ms.map_or("—".into(), |m| format!("{m:.1}")),
                match r.train_seconds {
                    None => "(reused)".into(),
                    Some(s) if s < 120.0 => format!("{s:.0} s"),
                    Some(s) => format!("{:.1} min", s / 60.0),
                },
            );
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_has_a_column_per_cell_and_a_row_per_policy() {
        let cell = |split: &str, situation, k| CompareCell {
            split: split.into(),
            situation,
            episodes: 10,
            successes: k,
            rate: k as f64 / 10.0,
            ci95: wilson95(k, 10),
        };
        let row = |policy: &str, k| CompareRow {
            policy: policy.into(),
            demos: 20,
            dir: PathBuf::from(policy),
            checkpoint: PathBuf::from("best.safetensors"),
            cells: vec![cell("test", 0, k), cell("test", 3, k / 2)],
            policy_ms: Some(12.5),
            train_seconds: None,
            best_val: None,
        };
        let report = CompareReport {
            spec: PathBuf::from("spec.toml"),
            task: "grasp_cup_handle".into(),
            seed: 10_000,
            rows: vec![row("skil", 9), row("dp", 2)],
            seconds: 1.0,
            files: Vec::new(),
        };
        let md = report.markdown();
        assert!(
            md.contains("| policy | demos | test · situation 0 | test · situation 3 |"),
            "{md}"
        );
        assert!(
            md.contains(
                "| skil | 20 | 90 % (9/10; 60–98 %) | 40 % (4/10; 17–69 %) | 12.5 | (reused) |"
            ),
            "{md}"
        );
        assert!(md.contains("| dp | 20 | 20 % (2/10;"), "{md}");
        let dir = tempfile::tempdir().expect("dir");
        let svg = dir.path().join("compare.svg");
        crate::compare_plot::write(&report, &svg).expect("plot");
        let text = std::fs::read_to_string(&svg).expect("svg");
        assert!(
            text.starts_with("<svg") && text.contains("skil") && text.contains("dp"),
            "{text}"
        );
        let png = dir.path().join("compare.png");
        crate::compare_plot::write(&report, &png).expect("plot");
        let (w, h) = image::image_dimensions(&png).expect("a PNG");
        assert_eq!((w, h), (520, 380));
    }
}
