//! `skil sweep SPEC --set KEY=V1,V2 …`: a grid of runs over spec keys (the paper's ablations:
//! keypoint count, proposer, demonstrations), one table and one plot.
//!
//! Every grid point is a small spec of its own, `OUT/<point>/spec.toml`, that `extends` the given
//! spec and sets the point's keys, so each point can be rerun alone with the ordinary commands.
//! Points share what they can:
//!
//! - **Demonstrations:** keys under `[keypoints]`, `[features]` and `[policy]` do not change what
//!   the expert does, so the points that differ only there share one dataset
//!   (`OUT/data-<k>/`), collected once with as many episodes as the largest
//!   `policy.train.demos` among them; a point with fewer demonstrations trains on the first ones.
//! - **Descriptors:** the descriptor cache lives beside the dataset and is keyed by the reference,
//!   so points with the same reference (e.g. a demonstration sweep) compute it once.
//!
//! Each point then builds its reference, trains (skipped when its checkpoint was trained with the
//! point's current spec) and is evaluated on the test instances. `OUT/sweep.md` and `sweep.json`
//! hold one row per point (success with its Wilson 95 % interval, best validation loss); the plot
//! `sweep.svg` draws the success rates with their intervals.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, bail};
use serde::Serialize;
use skil_core::plugin::Split;
use skil_dataset::{dataset_hash, spec_hash};
use toml::{Table, Value};

use crate::Pipeline;
use crate::collect::{CollectOptions, collect, dataset_is_current};
use crate::eval::{EvalOptions, eval, wilson95};
use crate::reference::{ReferenceOptions, reference};
use crate::spec::load_spec;
use crate::train::{TrainOptions, train};
use crate::trainable::DatasetNeeds;

/// Top-level sections whose keys leave the demonstrations unchanged.
const POLICY_SECTIONS: [&str; 3] = ["keypoints", "features", "policy"];

/// One swept key and its values.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepAxis {
    /// Dotted spec key, e.g. `keypoints.count`.
    pub key: String,
    /// Its values, as TOML values.
    pub values: Vec<Value>,
}

impl SweepAxis {
    /// Parses `KEY=V1,V2,…`. Each value is read as TOML (`10`, `0.5`, `true`, `"x"`, `[1, 2]`);
    /// a bare word that is not TOML is a string (`kmeans`). Commas inside brackets or quotes do
    /// not split.
    pub fn parse(text: &str) -> anyhow::Result<Self> {
        let (key, values) = text
            .split_once('=')
            .with_context(|| format!("--set `{text}`: expected KEY=V1,V2,…"))?;
        let key = key.trim();
        if key.is_empty() || key.split('.').any(|s| s.trim().is_empty()) {
            bail!("--set `{text}`: `{key}` is not a dotted spec key such as keypoints.count");
        }
        let values: Vec<Value> = split_values(values)
            .into_iter()
            .map(|v| parse_value(&v))
            .collect();
        if values.is_empty() {
            bail!("--set `{text}`: no values after `=`");
        }
        Ok(Self {
            key: key.to_string(),
            values,
        })
    }
}

/// Splits on commas outside brackets and quotes; trims; drops empty pieces.
fn split_values(text: &str) -> Vec<String> {
    let (mut out, mut cur, mut depth, mut quote) = (Vec::new(), String::new(), 0i32, None);
    for c in text.chars() {
        match (c, quote) {
            ('"' | '\'', None) => quote = Some(c),
            (q, Some(open)) if q == open => quote = None,
            ('[' | '{', None) => depth += 1,
            (']' | '}', None) => depth -= 1,
            (',', None) if depth == 0 => {
                out.push(std::mem::take(&mut cur));
                continue;
            }
            _ => {}
        }
        cur.push(c);
    }
    out.push(cur);
    out.into_iter()
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .collect()
}

fn parse_value(raw: &str) -> Value {
    toml::from_str::<Table>(&format!("v = {raw}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| Value::String(raw.to_string()))
}

/// What to sweep (`skil sweep`).
#[derive(Debug, Clone, PartialEq)]
pub struct SweepOptions {
    /// The base task spec.
    pub spec: PathBuf,
    /// The keys and their values; the grid is their product.
    pub axes: Vec<SweepAxis>,
    /// Output folder.
    pub out: PathBuf,
    /// Train each point at most this many steps.
    pub max_steps: Option<usize>,
    /// Evaluation episodes per point on the test instances.
    pub eval_episodes: usize,
    /// Episodes per instance in the evaluation (default: the spec's).
    pub episodes_per_instance: Option<u64>,
    /// Cap evaluation episodes at this many ticks (default: `[task] max_steps`).
    pub eval_max_steps: Option<u32>,
}

/// One grid point's result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepPoint {
    /// The point's folder name.
    pub name: String,
    /// Its key settings, in axis order (values as TOML text).
    pub settings: Vec<(String, String)>,
    /// Its spec.
    pub spec: PathBuf,
    /// The dataset it trained on.
    pub dataset: PathBuf,
    /// Demonstrations it trained on.
    pub demos: usize,
    /// Test episodes and successes.
    pub episodes: usize,
    /// Of them, successful.
    pub successes: usize,
    /// Success rate.
    pub rate: f64,
    /// Wilson 95 % interval.
    pub ci95: [f64; 2],
    /// Best validation loss and its step, when the trainer reports one.
    pub best_val: Option<(f64, usize)>,
    /// Whether training was skipped (the point's checkpoint was current).
    pub reused_policy: bool,
}

/// What [`sweep()`] did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepReport {
    /// The base spec.
    pub spec: PathBuf,
    /// The task.
    pub task: String,
    /// The swept keys.
    pub keys: Vec<String>,
    /// One entry per grid point, in grid order (the last key varies fastest).
    pub points: Vec<SweepPoint>,
    /// Wall-clock seconds.
    pub seconds: f64,
    /// The files written.
    pub files: Vec<PathBuf>,
}

/// The grid: every combination of the axes' values, the last axis varying fastest.
fn grid(axes: &[SweepAxis]) -> Vec<Vec<Value>> {
    axes.iter().fold(vec![Vec::new()], |acc, axis| {
        acc.into_iter()
            .flat_map(|prefix| {
                axis.values.iter().map(move |v| {
                    let mut p = prefix.clone();
                    p.push(v.clone());
                    p
                })
            })
            .collect()
    })
}

/// `v` as compact TOML text (strings without quotes, for names and tables).
fn show(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// A folder-name-safe rendering of settings.
fn point_name(settings: &[(String, String)]) -> String {
    settings
        .iter()
        .map(|(k, v)| {
            let leaf = k.rsplit('.').next().unwrap_or(k);
            let v: String = v
                .chars()
                .map(|c| {
                    if c.is_ascii_alphanumeric() || c == '.' || c == '-' {
                        c
                    } else {
                        '_'
                    }
                })
                .collect();
            format!("{leaf}-{v}")
        })
        .collect::<Vec<_>>()
        .join("_")
}

/// Sets dotted `key` in `table`, creating the tables on the way. Fails when a part of the path
/// is already a value that is not a table.
fn set_dotted(table: &mut Table, key: &str, value: Value) -> anyhow::Result<()> {
    let mut parts = key.split('.').map(str::trim).peekable();
    let mut t = table;
    while let Some(part) = parts.next() {
        if parts.peek().is_none() {
            t.insert(part.to_string(), value);
            return Ok(());
        }
        let entry = t
            .entry(part.to_string())
            .or_insert_with(|| Value::Table(Table::new()));
        t = entry
            .as_table_mut()
            .with_context(|| format!("--set {key}: `{part}` is a value, not a section"))?;
    }
    Ok(())
}

/// The text of a point's spec: `extends` the base spec (by absolute path) and sets the keys.
fn point_spec(base: &Path, settings: &[(String, Value)]) -> anyhow::Result<String> {
    let mut table = Table::new();
    for (k, v) in settings {
        set_dotted(&mut table, k, v.clone())?;
    }
    let base = base
        .canonicalize()
        .with_context(|| format!("cannot resolve {}", base.display()))?;
    let settings_text = toml::to_string(&table).context("cannot write the point's spec")?;
    Ok(format!(
        "# A point of `skil sweep` over {}: the base spec with these keys set.\nextends = {}\n\n{}",
        base.display(),
        Value::String(base.display().to_string()),
        settings_text
    ))
}

/// A grid point after training: what its evaluations need.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct TrainedPoint {
    pub name: String,
    pub settings: Vec<(String, String)>,
    pub spec: PathBuf,
    pub dir: PathBuf,
    pub dataset: PathBuf,
    pub demos: usize,
    pub checkpoint: PathBuf,
    /// The point's reference, when its policy reads keypoints.
    pub reference: Option<PathBuf>,
    pub best_val: Option<(f64, usize)>,
    pub reused_policy: bool,
    /// Seconds training took (`None` when it was skipped).
    pub train_seconds: Option<f64>,
}

/// Writes every grid point's spec, collects the shared datasets, and builds each point's
/// reference and policy (skipping a policy whose checkpoint was trained with the point's current
/// spec). Returns the base spec's task name and the points in grid order.
pub(crate) fn train_points(
    pipeline: &Pipeline,
    args: &SweepOptions,
) -> anyhow::Result<(String, Vec<TrainedPoint>)> {
    if args.axes.is_empty() {
        bail!("nothing to sweep: give at least one --set KEY=V1,V2");
    }
    let base = load_spec(pipeline, &args.spec)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;

    // Every point's spec, written and checked before anything runs.
    struct Planned {
        name: String,
        settings: Vec<(String, String)>,
        spec: PathBuf,
        data_key: String,
        demos: usize,
    }
    let mut planned = Vec::new();
    for values in grid(&args.axes) {
        let settings: Vec<(String, Value)> = args
            .axes
            .iter()
            .map(|a| a.key.clone())
            .zip(values)
            .collect();
        let shown: Vec<(String, String)> =
            settings.iter().map(|(k, v)| (k.clone(), show(v))).collect();
        let name = point_name(&shown);
        let dir = args.out.join(&name);
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("cannot create {}", dir.display()))?;
        let spec_path = dir.join("spec.toml");
        std::fs::write(&spec_path, point_spec(&args.spec, &settings)?)
            .with_context(|| format!("cannot write {}", spec_path.display()))?;
        let spec = load_spec(pipeline, &spec_path)
            .with_context(|| format!("grid point {name} gives an invalid spec"))?;
        let demos = spec
            .policy
            .as_ref()
            .and_then(|p| p.train.as_ref())
            .map_or(10, |t| t.demos);
        let data_key = shown
            .iter()
            .filter(|(k, _)| {
                let top = k.split('.').next().unwrap_or_default();
                !POLICY_SECTIONS.contains(&top)
            })
            .map(|(k, v)| format!("{k}={v}"))
            .collect::<Vec<_>>()
            .join(",");
        planned.push(Planned {
            name,
            settings: shown,
            spec: spec_path,
            data_key,
            demos,
        });
    }

    // One dataset per distinct demonstration-changing setting, as large as its points need.
    let mut datasets: BTreeMap<String, (PathBuf, PathBuf, usize)> = BTreeMap::new();
    for p in &planned {
        let next = datasets.len();
        let entry = datasets.entry(p.data_key.clone()).or_insert_with(|| {
            (
                args.out.join(format!("data-{next}")),
                p.spec.clone(),
                p.demos,
            )
        });
        entry.2 = entry.2.max(p.demos);
    }
    for (dir, spec, demos) in datasets.values() {
        let hash = dataset_hash(&load_spec(pipeline, spec)?)?;
        if !dataset_is_current(dir, &hash, *demos) {
            collect(
                pipeline,
                &CollectOptions::new(spec, dir)
                    .episodes(*demos)
                    .overwrite(true),
            )?;
        }
    }

    let mut points = Vec::new();
    for p in planned {
        let spec = load_spec(pipeline, &p.spec)?;
        let trainable = pipeline.trainables().for_spec(&spec)?;
        let data = &datasets[&p.data_key].0;
        let dir = args.out.join(&p.name);
        let keypoints = trainable.needs().contains(DatasetNeeds::DESCRIPTORS);
        let reference_file = dir.join("reference.safetensors");
        if keypoints {
            let mut options = ReferenceOptions::new(&p.spec)
                .from_dataset(data)
                .overwrite(true);
            options.out = Some(dir.clone());
            reference(pipeline, &options)?;
        }
        let policy_dir = dir.join("policy");
        let best = policy_dir.join(trainable.best_checkpoint());
        let hash = spec_hash(&spec)?;
        let reused_policy = args.max_steps.is_none()
            && trainable
                .recorded_spec_hash(&best)
                .is_ok_and(|h| h.as_deref() == Some(hash.as_str()));
        let mut best_val = None;
        let mut train_seconds = None;
        if !reused_policy {
            let mut options = TrainOptions::new(&p.spec, data)
                .out(&policy_dir)
                .overwrite(true)
                .demos(p.demos);
            options.max_steps = args.max_steps;
            if keypoints {
                options.reference = Some(reference_file.clone());
            }
            let report = train(pipeline, &options)?;
            best_val = report.summary.best_val;
            train_seconds = Some(report.seconds);
        }
        points.push(TrainedPoint {
            dataset: data.clone(),
            checkpoint: best,
            reference: keypoints.then_some(reference_file),
            best_val,
            reused_policy,
            train_seconds,
            name: p.name,
            settings: p.settings,
            spec: p.spec,
            dir,
            demos: p.demos,
        });
    }
    Ok((base.task.name.clone(), points))
}

/// Runs the grid.
pub fn sweep(pipeline: &Pipeline, args: &SweepOptions) -> anyhow::Result<SweepReport> {
    let t0 = Instant::now();
    let (task, trained) = train_points(pipeline, args)?;
    let mut points = Vec::new();
    for p in trained {
        let mut options = EvalOptions::new(&p.spec, &p.checkpoint)
            .episodes(args.eval_episodes)
            .split(Split::Test)
            .out(p.dir.join("eval"))
            .overwrite(true);
        options.episodes_per_instance = args.episodes_per_instance;
        options.max_steps = args.eval_max_steps;
        options.reference = p.reference.clone();
        let report = eval(pipeline, &options)?;
        let (episodes, successes) = report
            .cells
            .iter()
            .fold((0, 0), |(n, k), c| (n + c.episodes, k + c.successes));
        points.push(SweepPoint {
            name: p.name,
            settings: p.settings,
            spec: p.spec,
            dataset: p.dataset,
            demos: p.demos,
            episodes,
            successes,
            rate: successes as f64 / episodes.max(1) as f64,
            ci95: wilson95(successes, episodes),
            best_val: p.best_val,
            reused_policy: p.reused_policy,
        });
    }

    let mut report = SweepReport {
        spec: args.spec.clone(),
        task,
        keys: args.axes.iter().map(|a| a.key.clone()).collect(),
        points,
        seconds: t0.elapsed().as_secs_f64(),
        files: Vec::new(),
    };
    let [md, json] = write_table(&args.out, "sweep", &report.markdown(), &report)?;
    let svg = args.out.join("sweep.svg");
    crate::sweep_plot::write(&report, &svg)?;
    report.files = vec![md, json, svg];
    Ok(report)
}

/// Writes `OUT/STEM.md` (`markdown`) and `OUT/STEM.json` (`report`), returning both paths.
pub(crate) fn write_table(
    out: &Path,
    stem: &str,
    markdown: &str,
    report: &impl Serialize,
) -> anyhow::Result<[PathBuf; 2]> {
    let (md, json) = (
        out.join(format!("{stem}.md")),
        out.join(format!("{stem}.json")),
    );
    std::fs::write(&md, markdown).with_context(|| format!("cannot write {}", md.display()))?;
    std::fs::write(&json, serde_json::to_string_pretty(report)?)
        .with_context(|| format!("cannot write {}", json.display()))?;
    Ok([md, json])
}

impl SweepReport {
    /// The table as Markdown.
    pub fn markdown(&self) -> String {
        let mut out = format!(
            "# Sweep of {} over {}\n\nBase spec `{}`; each point evaluated on the test \
             instances.\n\n| {} | demos | success | rate | 95 % interval | best val loss (step) \
             |\n|{}---|---|---|---|---|\n",
            self.task,
            self.keys.join(", "),
            self.spec.display(),
            self.keys.join(" | "),
            "---|".repeat(self.keys.len())
        );
        for p in &self.points {
            let values: Vec<&str> = p.settings.iter().map(|(_, v)| v.as_str()).collect();
            out += &format!(
                "| {} | {} | {}/{} | {:.0} % | {:.0}–{:.0} % | {} |\n",
                values.join(" | "),
                p.demos,
                p.successes,
                p.episodes,
                100.0 * p.rate,
                100.0 * p.ci95[0],
                100.0 * p.ci95[1],
                match p.best_val {
                    Some((l, s)) => format!("{l:.4} ({s})"),
                    None if p.reused_policy => "(reused)".to_string(),
                    None => "—".to_string(),
                }
            );
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_parse_as_toml_or_words_and_split_outside_brackets() {
        let a = SweepAxis::parse("keypoints.count=10, 20,30").unwrap();
        assert_eq!(a.key, "keypoints.count");
        assert_eq!(
            a.values,
            vec![Value::Integer(10), Value::Integer(20), Value::Integer(30)]
        );
        let b = SweepAxis::parse("keypoints.proposer=kmeans,random,\"manual\"").unwrap();
        assert_eq!(
            b.values.iter().map(show).collect::<Vec<_>>(),
            ["kmeans", "random", "manual"]
        );
        let c = SweepAxis::parse("camera.position=[1.0, 0.0, 0.75],[0.9, 0.1, 0.6]").unwrap();
        assert_eq!(c.values.len(), 2);
        assert!(c.values[0].is_array());
        assert!(SweepAxis::parse("keypoints.count").is_err());
        assert!(SweepAxis::parse("keypoints..count=1").is_err());
        assert!(SweepAxis::parse("keypoints.count=").is_err());
    }

    #[test]
    fn the_grid_is_the_product_with_the_last_key_fastest() {
        let axes = [
            SweepAxis::parse("a.x=1,2").unwrap(),
            SweepAxis::parse("b.y=p,q,r").unwrap(),
        ];
        let g = grid(&axes);
        assert_eq!(g.len(), 6);
        assert_eq!(show(&g[0][0]), "1");
        assert_eq!(show(&g[1][1]), "q");
        assert_eq!(show(&g[3][0]), "2");
        assert_eq!(
            point_name(&[
                ("keypoints.count".into(), "10".into()),
                ("a.b".into(), "x y".into())
            ]),
            "count-10_b-x_y"
        );
    }

    #[test]
    fn the_plot_draws_every_point_with_its_label() {
        let dir = tempfile::tempdir().unwrap();
        let point = |v: &str, k: usize| SweepPoint {
            name: format!("count-{v}"),
            settings: vec![("keypoints.count".into(), v.into())],
            spec: PathBuf::from("spec.toml"),
            dataset: PathBuf::from("data-0"),
            demos: 20,
            episodes: 10,
            successes: k,
            rate: k as f64 / 10.0,
            ci95: wilson95(k, 10),
            best_val: None,
            reused_policy: false,
        };
        let report = SweepReport {
            spec: PathBuf::from("spec.toml"),
            task: "pick_mouse".into(),
            keys: vec!["keypoints.count".into()],
            points: vec![point("10", 3), point("30", 8)],
            seconds: 1.0,
            files: Vec::new(),
        };
        let svg = dir.path().join("sweep.svg");
        crate::sweep_plot::write(&report, &svg).unwrap();
        let text = std::fs::read_to_string(&svg).unwrap();
        assert!(text.starts_with("<svg"), "{text}");
        assert!(text.contains("\n10\n") && text.contains("\n30\n"), "{text}");
        assert!(text.contains("success on unseen instances"), "{text}");
        let md = report.markdown();
        assert!(md.contains("| 10 | 20 | 3/10 | 30 % |"), "{md}");
    }

    #[test]
    fn a_point_spec_extends_the_base_and_sets_nested_keys() {
        let dir = tempfile::tempdir().unwrap();
        let base = dir.path().join("base.toml");
        std::fs::write(&base, "").unwrap();
        let text = point_spec(
            &base,
            &[
                ("keypoints.count".into(), Value::Integer(10)),
                ("policy.train.demos".into(), Value::Integer(20)),
            ],
        )
        .unwrap();
        let t: Table = toml::from_str(&text).unwrap();
        assert!(t["extends"].as_str().unwrap().ends_with("base.toml"));
        assert_eq!(t["keypoints"]["count"].as_integer(), Some(10));
        assert_eq!(t["policy"]["train"]["demos"].as_integer(), Some(20));
        let mut clash = Table::new();
        clash.insert("keypoints".into(), Value::Integer(1));
        assert!(set_dotted(&mut clash, "keypoints.count", Value::Integer(2)).is_err());
    }
}
