//! `skil dataset`: looking at a dataset and moving it between formats.
//!
//! - `info DIR`: what a dataset holds, from its `meta.json` — task, robot, camera, features with
//!   their shapes, episodes by embodiment, split and situation, frame counts, seeds, success,
//!   disk use and the caches beside it; `--stats` also reads every episode (checking its hash)
//!   for the per-dimension range of the state and the action.
//! - `export DIR --format lerobot OUT` and `import LEROBOT_DIR OUT`: LeRobot dataset v3 both
//!   ways (`skil_lerobot`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use skil_dataset::{Dataset, DatasetMeta};

/// Arguments of `skil dataset`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(subcommand)]
    command: Command,
}

#[derive(clap::Subcommand, Debug)]
enum Command {
    /// Summarise a dataset folder (from `skil collect` or `skil eval --record`).
    Info {
        /// The dataset folder.
        #[arg(value_name = "DIR")]
        dir: PathBuf,
        /// Also list every episode.
        #[arg(long)]
        episodes: bool,
        /// Also read every episode for the minimum, mean and maximum of each state and action
        /// dimension.
        #[arg(long)]
        stats: bool,
    },
    /// Write a dataset in another format: LeRobot dataset v3 (parquet, images inside it).
    Export {
        /// The dataset folder.
        #[arg(value_name = "DIR")]
        dir: PathBuf,
        /// Output folder; must not exist or be empty.
        #[arg(value_name = "OUT")]
        out: PathBuf,
        /// The format to write.
        #[arg(long, value_enum, default_value_t = Format::Lerobot)]
        format: Format,
        /// Frame rate, for datasets whose `meta.json` records none.
        #[arg(long, value_name = "HZ")]
        fps: Option<f64>,
        /// Start a new data file once one reaches this size.
        #[arg(long, value_name = "MB", default_value_t = 100)]
        data_file_size_mb: usize,
    },
    /// Read a LeRobot dataset v3 folder into a new SKIL dataset. Images must be image features
    /// (video features need a decoder this build lacks); depth and the camera model are
    /// required, from the dataset's features or the options below.
    Import {
        /// The LeRobot dataset folder (with `meta/info.json`).
        #[arg(value_name = "LEROBOT_DIR")]
        src: PathBuf,
        /// Output folder; must not exist or be empty. Nothing is written there on failure.
        #[arg(value_name = "OUT")]
        out: PathBuf,
        /// The format to read.
        #[arg(long, value_enum, default_value_t = Format::Lerobot)]
        format: Format,
        /// The image feature to take frames from (default `observation.image`, else the only
        /// image feature).
        #[arg(long, value_name = "FEATURE")]
        camera: Option<String>,
        /// The depth feature, float `[height, width]` in metres (default `observation.depth`).
        #[arg(long, value_name = "FEATURE")]
        depth: Option<String>,
        /// Camera intrinsics in pixels, when the dataset has no `observation.camera.intrinsics`.
        #[arg(long, value_name = "FX,FY,CX,CY", value_parser = floats::<4>)]
        intrinsics: Option<[f64; 4]>,
        /// Camera pose in the robot base frame (metres, unit quaternion), when the dataset has
        /// no `observation.camera.pose`.
        #[arg(long, value_name = "X,Y,Z,QW,QX,QY,QZ", value_parser = floats::<7>)]
        camera_pose: Option<[f64; 7]>,
        /// Robot plugin name (default: the dataset's `robot_type`).
        #[arg(long, value_name = "NAME")]
        robot: Option<String>,
        /// Task name (default: the dataset folder's name).
        #[arg(long, value_name = "NAME")]
        task: Option<String>,
    },
}

/// Dataset formats besides SKIL's own.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
enum Format {
    /// LeRobot dataset v3 (`meta/info.json`, parquet data and episode files).
    Lerobot,
}

/// `N` comma-separated numbers.
fn floats<const N: usize>(text: &str) -> Result<[f64; N], String> {
    let values: Vec<f64> = text
        .split(',')
        .map(|v| {
            v.trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| format!("`{}` is not a finite number", v.trim()))
        })
        .collect::<Result<_, _>>()?;
    values
        .try_into()
        .map_err(|v: Vec<f64>| format!("{} numbers, expected {N}", v.len()))
}

/// Runs `skil dataset`.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    match &args.command {
        Command::Info {
            dir,
            episodes,
            stats,
        } => info(dir, *episodes, *stats),
        Command::Export {
            dir,
            out,
            format: Format::Lerobot,
            fps,
            data_file_size_mb,
        } => {
            let dataset = Dataset::open(dir)?;
            let options = skil_lerobot::ExportOptions {
                fps: *fps,
                data_file_size_mb: *data_file_size_mb,
            };
            let s = skil_lerobot::export(&dataset, out, &options)?;
            let mut text = String::new();
            outln!(
                text,
                "exported {} episodes, {} frames as LeRobot {} to {} ({} data file(s))",
                s.episodes,
                s.frames,
                skil_lerobot::CODEBASE_VERSION,
                out.display(),
                s.data_files.len()
            );
            outln!(text, "features  {}", s.features.join(", "));
            crate::printer::write_stdout(&text)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Import {
            src,
            out,
            format: Format::Lerobot,
            camera,
            depth,
            intrinsics,
            camera_pose,
            robot,
            task,
        } => {
            let options = skil_lerobot::ImportOptions {
                camera: camera.clone(),
                depth: depth.clone(),
                intrinsics: *intrinsics,
                camera_pose: *camera_pose,
                robot: robot.clone(),
                task: task.clone(),
            };
            let meta = skil_lerobot::import(src, out, &options)?;
            let mut text = String::new();
            outln!(
                text,
                "imported {} episodes, {} frames from {} into {}",
                meta.episodes.len(),
                meta.total_frames(),
                src.display(),
                out.display()
            );
            summary(&Dataset::open(out)?, false, &mut text)?;
            crate::printer::write_stdout(&text)?;
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// Counts of `key` over the episodes, as `a: 3, b: 2`.
fn tally(meta: &DatasetMeta, key: impl Fn(&skil_dataset::EpisodeMeta) -> String) -> String {
    let mut counts: BTreeMap<String, usize> = BTreeMap::new();
    for e in &meta.episodes {
        *counts.entry(key(e)).or_default() += 1;
    }
    counts
        .iter()
        .map(|(k, n)| format!("{k}: {n}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Bytes of the regular files directly in `dir` whose names satisfy `keep`.
fn bytes_in(dir: &Path, keep: impl Fn(&str) -> bool) -> u64 {
    std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| e.file_name().to_str().is_some_and(&keep))
        .filter_map(|e| e.metadata().ok())
        .filter(|m| m.is_file())
        .map(|m| m.len())
        .sum()
}

fn info(dir: &Path, list: bool, stats: bool) -> anyhow::Result<ExitCode> {
    let dataset = Dataset::open(dir)?;
    let mut out = String::new();
    summary(&dataset, list, &mut out)?;
    if stats {
        print_stats(&dataset, &mut out)?;
    }
    crate::printer::write_stdout(&out)?;
    Ok(ExitCode::SUCCESS)
}

/// The summary of `dataset` (and with `list` its episode table) into `out`.
fn summary(dataset: &Dataset, list: bool, out: &mut String) -> anyhow::Result<()> {
    let dir = dataset.dir();
    let meta = dataset.meta();
    let (w, h) = (meta.camera.width, meta.camera.height);
    outln!(
        out,
        "dataset   {} ({} v{})",
        dir.display(),
        meta.format,
        meta.version
    );
    outln!(
        out,
        "task      {} · robot {} · spec sha256 {}",
        meta.task,
        meta.robot,
        &meta.spec_hash[..meta.spec_hash.len().min(16)]
    );
    let [x, y, z, ..] = meta.camera.camera_to_base;
    outln!(
        out,
        "camera    {w}×{h}, fx {:.1} fy {:.1} cx {:.1} cy {:.1}, at ({x:.3}, {y:.3}, {z:.3}) m in the base frame",
        meta.camera.fx,
        meta.camera.fy,
        meta.camera.cx,
        meta.camera.cy
    );
    if let Some(text) = &meta.task_text {
        outln!(out, "task text {text}");
    }
    if let Some(fps) = meta.fps {
        outln!(out, "rate      {fps} frames per second");
    }
    let (s, a) = (meta.dims.state, meta.dims.action);
    let seg = meta.episodes.iter().filter(|e| e.has_segmentation).count();
    let acted = meta.episodes.iter().filter(|e| e.has_actions).count();
    let stated = meta.episodes.iter().filter(|e| e.has_state).count();
    let state_in = if stated == meta.episodes.len() {
        String::new()
    } else {
        format!(" in {stated} episode(s)")
    };
    outln!(
        out,
        "features  rgb [T, {h}, {w}, 3] u8 · depth [T, {h}, {w}] f32 (m) · state [T, {s}] f32{state_in}"
    );
    outln!(
        out,
        "          action [T, {a}] f32 in {acted} episode(s) · seg [T, {h}, {w}] u16 in {seg} episode(s)"
    );
    let frames: Vec<usize> = meta.episodes.iter().map(|e| e.frames).collect();
    let n = frames.len();
    if n == 0 {
        outln!(out, "episodes  none");
        return Ok(());
    }
    outln!(
        out,
        "episodes  {n} · {} frames (per episode min {}, mean {:.1}, max {})",
        meta.total_frames(),
        frames.iter().min().copied().unwrap_or(0),
        meta.total_frames() as f64 / n as f64,
        frames.iter().max().copied().unwrap_or(0)
    );
    outln!(
        out,
        "          embodiment {}",
        tally(meta, |e| e.embodiment.clone())
    );
    outln!(
        out,
        "          split {}",
        tally(meta, |e| format!(
            "{} situation {}",
            e.split.as_deref().unwrap_or("?"),
            e.situation.map_or("?".into(), |s| s.to_string())
        ))
    );
    outln!(
        out,
        "          success {}",
        tally(meta, |e| match e.success {
            Some(true) => "yes".into(),
            Some(false) => "no".into(),
            None => "unknown".into(),
        })
    );
    let seeds: Vec<u64> = meta.episodes.iter().filter_map(|e| e.seed).collect();
    if let (Some(lo), Some(hi)) = (seeds.iter().min(), seeds.iter().max()) {
        outln!(
            out,
            "          seeds {lo}–{hi} ({} episodes seeded)",
            seeds.len()
        );
    }
    let episode_bytes = bytes_in(dir, |name| name.starts_with("episode_"));
    outln!(
        out,
        "disk      {:.1} MB of episode files",
        episode_bytes as f64 / 1e6
    );
    let mut beside: Vec<String> = std::fs::read_dir(dir)?
        .flatten()
        .filter_map(|e| e.file_name().into_string().ok())
        .filter(|name| !name.starts_with("episode_") && name != "meta.json")
        .collect();
    beside.sort();
    if !beside.is_empty() {
        outln!(out, "beside    {}", beside.join(", "));
    }
    if list {
        outln!(
            out,
            "\n| episode | frames | embodiment | split | situation | seed | success | actions |"
        );
        outln!(out, "|---:|---:|---|---|---:|---:|---|---|");
        for e in &meta.episodes {
            let opt = |v: Option<String>| v.unwrap_or_else(|| "–".into());
            outln!(
                out,
                "| {} | {} | {} | {} | {} | {} | {} | {} |",
                e.index,
                e.frames,
                e.embodiment,
                opt(e.split.clone()),
                opt(e.situation.map(|s| s.to_string())),
                opt(e.seed.map(|s| s.to_string())),
                opt(e
                    .success
                    .map(|s| if s { "yes".into() } else { "no".into() })),
                if e.has_actions { "yes" } else { "no" }
            );
        }
    }
    Ok(())
}

/// Minimum, mean and maximum of each dimension of `rows` (flattened `[T, D]`).
#[derive(Default)]
struct Running {
    min: Vec<f64>,
    max: Vec<f64>,
    sum: Vec<f64>,
    count: usize,
}

impl Running {
    fn add(&mut self, rows: &[f32], dim: usize) {
        if dim == 0 {
            return;
        }
        if self.min.is_empty() {
            self.min = vec![f64::INFINITY; dim];
            self.max = vec![f64::NEG_INFINITY; dim];
            self.sum = vec![0.0; dim];
        }
        for row in rows.chunks_exact(dim) {
            for (d, v) in row.iter().enumerate() {
                let v = f64::from(*v);
                self.min[d] = self.min[d].min(v);
                self.max[d] = self.max[d].max(v);
                self.sum[d] += v;
            }
            self.count += 1;
        }
    }

    fn print(&self, name: &str, out: &mut String) {
        if self.count == 0 {
            outln!(out, "{name}: no frames");
            return;
        }
        outln!(
            out,
            "\n| {name} dim | min | mean | max |\n|---:|---:|---:|---:|"
        );
        for d in 0..self.min.len() {
            outln!(
                out,
                "| {d} | {:.4} | {:.4} | {:.4} |",
                self.min[d],
                self.sum[d] / self.count as f64,
                self.max[d]
            );
        }
    }
}

fn print_stats(dataset: &Dataset, out: &mut String) -> anyhow::Result<()> {
    let (mut state, mut action) = (Running::default(), Running::default());
    for i in 0..dataset.len() {
        let e = dataset.load_episode(i)?;
        state.add(e.state(), e.state_dim());
        if let Some(a) = e.action_dim() {
            action.add(e.action(), a);
        }
    }
    state.print("state", out);
    action.print("action", out);
    Ok(())
}
