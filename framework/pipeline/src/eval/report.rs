//! The evaluation report: per-episode results, success per split × situation with a Wilson
//! 95 % interval, per-instance success, per-stage latency; as Markdown and JSON.

use std::path::{Path, PathBuf};

use anyhow::Context;
use serde::Serialize;
use skil_runtime::{LatencySummary, Metrics};

/// File name of the JSON report in its folder.
pub const REPORT_JSON: &str = "report.json";
/// File name of the Markdown report in its folder.
pub const REPORT_MD: &str = "report.md";

/// One evaluated episode.
#[derive(Debug, Clone, Serialize)]
pub struct EpisodeResult {
    /// `train` or `test`.
    pub split: String,
    /// The situation.
    pub situation: u8,
    /// The episode seed.
    pub seed: u64,
    /// The instance seed of each task object that has several, `name instance` joined by `, `.
    pub instances: String,
    /// The instance index the setup named (`--first-instance` reruns the episode).
    pub instance_index: usize,
    /// Whether the success predicate held.
    pub success: bool,
    /// `success`, `timeout`, `failed` or `fault: reason`.
    pub end: String,
    /// Ticks run.
    pub steps: u64,
}

/// Success of one split × situation.
#[derive(Debug, Clone, Serialize)]
pub struct Cell {
    /// `train` or `test`.
    pub split: String,
    /// The situation.
    pub situation: u8,
    /// Episodes run.
    pub episodes: usize,
    /// Of them, successful.
    pub successes: usize,
    /// Success rate.
    pub rate: f64,
    /// Wilson 95 % interval of the rate.
    pub ci95: [f64; 2],
    /// Mean ticks per episode.
    pub mean_steps: f64,
}

/// Success on one object instance of a split (only reported when a split has several).
#[derive(Debug, Clone, Serialize)]
pub struct InstanceCell {
    /// `train` or `test`.
    pub split: String,
    /// The instance seed of each task object (as in [`EpisodeResult::instances`]).
    pub instances: String,
    /// Episodes run.
    pub episodes: usize,
    /// Of them, successful.
    pub successes: usize,
}

/// Latency of one stage, milliseconds.
#[derive(Debug, Clone, Serialize)]
pub struct StageLatency {
    /// Stage name.
    pub stage: String,
    /// Samples.
    pub count: usize,
    /// Mean.
    pub mean_ms: f64,
    /// Median.
    pub p50_ms: f64,
    /// 99th percentile.
    pub p99_ms: f64,
}

/// The evaluation report.
#[derive(Debug, Clone, Serialize)]
pub struct EvalReport {
    /// Task name.
    pub task: String,
    /// The checkpoint.
    pub checkpoint: String,
    /// The `--set` overrides the spec was evaluated with, as given (`KEY=VALUE`).
    pub overrides: Vec<String>,
    /// Per split × situation.
    pub cells: Vec<Cell>,
    /// Per object instance, for splits with more than one.
    pub per_instance: Vec<InstanceCell>,
    /// Every episode.
    pub episodes: Vec<EpisodeResult>,
    /// Commands the guard changed.
    pub guard_clamps: u64,
    /// Commands the guard refused.
    pub guard_rejections: u64,
    /// Of them, how many for each kind of reason (`collision`, `workspace`, …), most first.
    pub guard_rejections_by_reason: Vec<(String, u64)>,
    /// Of the refused commands, those whose gripper part was still applied on the held arm
    /// target (a grasp closing while the arm's motion was refused).
    pub guard_gripper_applied: u64,
    /// Per-stage latency.
    pub latency: Vec<StageLatency>,
    /// Episodes that ran at a time, each in its own runtime (the latency above is measured
    /// with that many sharing the cores).
    pub workers: usize,
    /// The report files written (Markdown, JSON); empty before they are.
    #[serde(skip)]
    pub files: Vec<PathBuf>,
}

/// Wilson score interval (95 %) of `k` successes in `n` trials.
pub fn wilson95(k: usize, n: usize) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let (z, n_f) = (1.959_963_985, n as f64);
    let p = k as f64 / n_f;
    let denom = 1.0 + z * z / n_f;
    let centre = (p + z * z / (2.0 * n_f)) / denom;
    let half = z * (p * (1.0 - p) / n_f + z * z / (4.0 * n_f * n_f)).sqrt() / denom;
    [(centre - half).max(0.0), (centre + half).min(1.0)]
}

/// Success per split × instance, in the order the episodes ran; splits that ran one instance
/// only are left out (their cell says it all).
pub(super) fn instance_cells(results: &[EpisodeResult]) -> Vec<InstanceCell> {
    let mut cells: Vec<InstanceCell> = Vec::new();
    for r in results {
        match cells
            .iter_mut()
            .find(|c| c.split == r.split && c.instances == r.instances)
        {
            Some(c) => {
                c.episodes += 1;
                c.successes += usize::from(r.success);
            }
            None => cells.push(InstanceCell {
                split: r.split.clone(),
                instances: r.instances.clone(),
                episodes: 1,
                successes: usize::from(r.success),
            }),
        }
    }
    let several = |split: &str| cells.iter().filter(|c| c.split == split).count() > 1;
    let keep: Vec<bool> = cells.iter().map(|c| several(&c.split)).collect();
    cells
        .into_iter()
        .zip(keep)
        .filter_map(|(c, k)| k.then_some(c))
        .collect()
}

/// The stages a report lists, in tick order.
pub const STAGES: [&str; 6] = [
    "render", "backbone", "matching", "policy", "guard", "physics",
];

impl StageLatency {
    /// A named summary in milliseconds.
    pub fn new(stage: &str, l: LatencySummary) -> Self {
        Self {
            stage: stage.to_string(),
            count: l.count,
            mean_ms: l.mean * 1e3,
            p50_ms: l.p50 * 1e3,
            p99_ms: l.p99 * 1e3,
        }
    }
}

/// The latency of each of `stages` recorded in `metrics`.
pub fn stage_latency(metrics: &Metrics, stages: &[&str]) -> Vec<StageLatency> {
    stages
        .iter()
        .map(|s| StageLatency::new(s, metrics.stage(s)))
        .collect()
}

/// The report as Markdown.
pub fn markdown(r: &EvalReport) -> String {
    let mut s = format!(
        "# {} — evaluation of {}\n\n| split | situation | success | 95 % CI | mean steps |\n|---|---|---|---|---|\n",
        r.task, r.checkpoint
    );
    if !r.overrides.is_empty() {
        let set: Vec<String> = r.overrides.iter().map(|o| format!("`--set {o}`")).collect();
        s = s.replacen(
            "\n\n|",
            &format!("\n\nSpec overrides: {}.\n\n|", set.join(" ")),
            1,
        );
    }
    for c in &r.cells {
        s += &format!(
            "| {} | {} | {}/{} = {:.0} % | {:.0}–{:.0} % | {:.1} |\n",
            c.split,
            c.situation,
            c.successes,
            c.episodes,
            100.0 * c.rate,
            100.0 * c.ci95[0],
            100.0 * c.ci95[1],
            c.mean_steps
        );
    }
    if !r.per_instance.is_empty() {
        s += "\n| split | instance | success |\n|---|---|---|\n";
        for c in &r.per_instance {
            s += &format!(
                "| {} | {} | {}/{} |\n",
                c.split, c.instances, c.successes, c.episodes
            );
        }
    }
    let reasons = if r.guard_rejections_by_reason.is_empty() {
        String::new()
    } else {
        let parts: Vec<String> = r
            .guard_rejections_by_reason
            .iter()
            .map(|(kind, n)| format!("{n} {kind}"))
            .collect();
        format!(" ({})", parts.join(", "))
    };
    let gripper = match r.guard_gripper_applied {
        0 => String::new(),
        n => format!("; the gripper part of {n} of them still went through"),
    };
    s += &format!(
        "\nGuard: {} clamped, {} rejected commands{reasons}{gripper}.\n\n| stage | mean ms | p50 ms | p99 ms | samples |\n|---|---|---|---|---|\n",
        r.guard_clamps, r.guard_rejections
    );
    if r.workers > 1 {
        s = s.replacen(
            "\n\n| stage | mean ms",
            &format!(
                "\n\nLatency with {} episodes running at a time on the same cores \
                 (`--workers 1` for one at a time).\n\n| stage | mean ms",
                r.workers
            ),
            1,
        );
    }
    for l in &r.latency {
        s += &format!(
            "| {} | {:.2} | {:.2} | {:.2} | {} |\n",
            l.stage, l.mean_ms, l.p50_ms, l.p99_ms, l.count
        );
    }
    let missed: Vec<&EpisodeResult> = r.episodes.iter().filter(|e| !e.success).collect();
    if !missed.is_empty() {
        // Faults (the policy or the simulator errored) count as failures and say why.
        s += "\nEpisodes that did not succeed (rerun one with `--split S --seed N --episodes 1 --first-instance I --gifs`):\n";
        for e in missed {
            let what = if e.instances.is_empty() {
                String::new()
            } else {
                format!(" ({}, instance index {})", e.instances, e.instance_index)
            };
            s += &format!(
                "- {} seed {}{what}: {} after {} ticks\n",
                e.split, e.seed, e.end, e.steps
            );
        }
    }
    s
}

/// Writes `report.json` and `report.md` into `dir` (atomically).
pub fn write_report(r: &EvalReport, dir: &Path) -> anyhow::Result<(PathBuf, PathBuf)> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let json = dir.join(REPORT_JSON);
    let md = dir.join(REPORT_MD);
    skil_dataset::write_atomic(&json, serde_json::to_string_pretty(r)?.as_bytes())?;
    skil_dataset::write_atomic(&md, markdown(r).as_bytes())?;
    Ok((json, md))
}

#[cfg(test)]
mod tests {
    use super::{EpisodeResult, EvalReport, instance_cells, markdown, wilson95};

    fn episode(split: &str, instances: &str, success: bool) -> EpisodeResult {
        EpisodeResult {
            split: split.into(),
            situation: 0,
            seed: 0,
            instances: instances.into(),
            instance_index: 0,
            success,
            end: if success { "success" } else { "timeout" }.into(),
            steps: 1,
        }
    }

    #[test]
    fn instance_cells_count_per_instance_and_skip_single_instance_splits() {
        let r = [
            episode("train", "cup 0", true),
            episode("test", "cup 100", true),
            episode("test", "cup 100", false),
            episode("test", "cup 101", true),
            episode("train", "cup 0", false),
        ];
        let cells = instance_cells(&r);
        let got: Vec<(&str, &str, usize, usize)> = cells
            .iter()
            .map(|c| {
                (
                    c.split.as_str(),
                    c.instances.as_str(),
                    c.successes,
                    c.episodes,
                )
            })
            .collect();
        assert_eq!(
            got,
            vec![("test", "cup 100", 1, 2), ("test", "cup 101", 1, 1)]
        );
    }

    #[test]
    fn the_guard_line_breaks_rejections_down_by_reason() {
        let report = |by_reason: Vec<(String, u64)>| EvalReport {
            task: "laptop".into(),
            checkpoint: "c".into(),
            overrides: vec!["policy.params.ensemble=4".into()],
            cells: Vec::new(),
            per_instance: Vec::new(),
            episodes: Vec::new(),
            guard_clamps: 7,
            guard_rejections: 5,
            guard_rejections_by_reason: by_reason,
            guard_gripper_applied: 0,
            latency: Vec::new(),
            workers: 1,
            files: Vec::new(),
        };
        let md = markdown(&report(vec![
            ("collision".into(), 4),
            ("workspace".into(), 1),
        ]));
        assert!(
            md.contains("Guard: 7 clamped, 5 rejected commands (4 collision, 1 workspace)."),
            "{md}"
        );
        assert!(
            md.starts_with(
                "# laptop — evaluation of c\n\nSpec overrides: `--set policy.params.ensemble=4`.\n\n| split |"
            ),
            "{md}"
        );
        let md = markdown(&report(Vec::new()));
        assert!(
            md.contains("Guard: 7 clamped, 5 rejected commands.\n"),
            "{md}"
        );
        let mut gripped = report(vec![("collision".into(), 5)]);
        gripped.guard_gripper_applied = 2;
        let md = markdown(&gripped);
        assert!(
            md.contains(
                "Guard: 7 clamped, 5 rejected commands (5 collision); the gripper part of 2 of them still went through."
            ),
            "{md}"
        );
    }

    #[test]
    fn wilson_interval_matches_known_values() {
        // 45/50: the textbook Wilson interval is 0.786–0.957.
        let [lo, hi] = wilson95(45, 50);
        assert!(
            (lo - 0.786).abs() < 1e-3 && (hi - 0.957).abs() < 1e-3,
            "{lo} {hi}"
        );
        let [lo, hi] = wilson95(0, 10);
        assert!(lo == 0.0 && (hi - 0.2775).abs() < 1e-3, "{hi}");
        assert_eq!(wilson95(0, 0), [0.0, 1.0]);
    }
}
