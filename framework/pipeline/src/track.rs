//! Track: the keypoints of each episode's first frame followed through the episode by a point
//! tracker, and lifted to 3-D (`skil track SPEC --dataset DIR`) — the trajectory labels of
//! SKIL-H, which a video without actions still has.
//!
//! The queries are the frame-0 keypoints the spec's perception finds (the descriptor cache's
//! pixels, computed first when missing). The tracker is the spec's `[tracker]`, else
//! `lucas-kanade` with its defaults; trackers that ask for them get the backbone's feature map
//! of every frame. Each tracked pixel is lifted with the frame's depth into the robot base frame;
//! a point the tracker does not see keeps its last seen 3-D position. The result is one file,
//! `DIR/tracks/<tracker>.safetensors`:
//!
//! ```text
//! episode_00000.uv       F32 [T, N, 2]   tracked (u, v) per frame
//! episode_00000.visible  U8  [T, N]      1 where the tracker sees the point
//! episode_00000.points   F32 [T, N, 3]   base-frame positions, metres
//! __metadata__ { "skil": JSON }          format, tracker, its params, reference hash, episodes
//! ```
//!
//! With `accuracy`, the same queries are also tracked by the simulator's ground truth
//! (`skil_trackers::GroundTruthTracker`) and the report compares the two: the pixel error of the
//! points the truth sees, the share of them the tracker keeps, the share of hidden points it
//! wrongly reports as seen, and the 3-D error of the lifted positions.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use nalgebra::Point3;
use serde::Serialize;
use skil_core::plugin::{PluginContext, PointTracker, kind};
use skil_core::types::{CameraFrame, FeatureMap, Pixel, Tracks, Video};
use skil_dataset::{Dataset, write_atomic};
use skil_tensor_io::TensorWriter;
use skil_trackers::GroundTruthTracker;

use crate::Pipeline;
use crate::accuracy::quantile;
use crate::describe::descriptors;
use crate::report::{ProgressEvent, Stage};
use crate::spec::{dt, extractor, load_reference, load_spec, reference_path};

/// The folder, inside a dataset's folder, that holds its track files.
pub const TRACKS_DIR: &str = "tracks";

/// The tracker of a spec without `[tracker]`.
pub const DEFAULT_TRACKER: &str = "lucas-kanade";

/// What to track (`skil track`).
#[derive(Debug, Clone, PartialEq)]
pub struct TrackOptions {
    /// Task spec (TOML) with `[features]` and `[keypoints]`.
    pub spec: PathBuf,
    /// The dataset.
    pub dataset: PathBuf,
    /// The reference (default: beside the dataset).
    pub reference: Option<PathBuf>,
    /// A tracker other than the spec's (its default parameters).
    pub tracker: Option<String>,
    /// Only the first this many episodes.
    pub episodes: Option<usize>,
    /// Compare with the simulator's ground-truth tracks.
    pub accuracy: bool,
}

impl TrackOptions {
    /// Every episode of `dataset`, with the spec's tracker, no accuracy.
    pub fn new(spec: impl Into<PathBuf>, dataset: impl Into<PathBuf>) -> Self {
        Self {
            spec: spec.into(),
            dataset: dataset.into(),
            reference: None,
            tracker: None,
            episodes: None,
            accuracy: false,
        }
    }
}

/// How a tracker's tracks compare with the ground truth, over every frame after the first.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct TrackAccuracy {
    /// Point-frames the ground truth sees.
    pub visible: usize,
    /// Point-frames hidden in the ground truth.
    pub hidden: usize,
    /// Share of the seen point-frames the tracker also sees (tracks kept).
    pub kept: f64,
    /// Share of the hidden point-frames the tracker reports as seen.
    pub false_visible: f64,
    /// Median pixel error of the point-frames both see.
    pub pixel_median: f64,
    /// 90th-percentile pixel error of the point-frames both see.
    pub pixel_p90: f64,
    /// Share of the point-frames both see within 4 pixels.
    pub within_4px: f64,
    /// Median pixel error of every seen point-frame, kept or not (the tracker's last guess).
    pub pixel_median_all: f64,
    /// Median 3-D error of the lifted positions where the ground truth sees the point, mm.
    pub mm_median: f64,
    /// 90th-percentile of that error, mm.
    pub mm_p90: f64,
}

/// What [`track()`] did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrackReport {
    /// The task.
    pub task: String,
    /// The dataset.
    pub dataset: PathBuf,
    /// The tracker.
    pub tracker: String,
    /// Episodes tracked.
    pub episodes: usize,
    /// Frames tracked.
    pub frames: usize,
    /// Points per episode N.
    pub points: usize,
    /// Share of point-frames the tracker sees.
    pub visible_share: f64,
    /// The track file written.
    pub file: PathBuf,
    /// Wall-clock seconds (backbone, tracker and, with accuracy, the ground truth).
    pub seconds: f64,
    /// The comparison with the ground truth, when asked for: every point-frame, and the
    /// moving ones (more than [`MOVING_PIXELS`] from where the point started).
    pub accuracy: Option<(TrackAccuracy, TrackAccuracy)>,
}

/// The base-frame position of every tracked point in every frame: the depth at the rounded
/// tracked pixel where the tracker sees the point, else the last such position (frame 0's
/// queries, lifted, to start with). A point that has had no depth yet (a hole at its query and
/// every pixel since) is NaN.
pub fn lift(video: &[CameraFrame], tracks: &Tracks) -> Vec<Vec<Point3<f64>>> {
    let mut last: Vec<Option<Point3<f64>>> = vec![None; tracks.points()];
    let mut out = Vec::with_capacity(video.len());
    for (t, frame) in video.iter().enumerate().take(tracks.frames()) {
        let (w, h) = (frame.intrinsics.width, frame.intrinsics.height);
        for (i, p) in tracks.frame(t).iter().enumerate() {
            let (u, v) = (p.u.round(), p.v.round());
            let inside = u >= 0.0 && v >= 0.0 && u < w as f32 && v < h as f32;
            if (p.visible || last[i].is_none())
                && inside
                && let Some(q) = frame.point_in_base(Pixel::new(u as u32, v as u32))
            {
                last[i] = Some(q);
            }
        }
        let unknown = Point3::new(f64::NAN, f64::NAN, f64::NAN);
        out.push(last.iter().map(|p| p.unwrap_or(unknown)).collect());
    }
    out
}

/// A true point counts as moving in a frame once it is this many pixels from where it started.
pub const MOVING_PIXELS: f32 = 2.0;

/// Accumulates the comparison of a tracker with the ground truth.
#[derive(Default)]
struct Tally {
    visible: usize,
    hidden: usize,
    kept: usize,
    false_visible: usize,
    pixel: Vec<f64>,
    pixel_all: Vec<f64>,
    mm: Vec<f64>,
}

impl Tally {
    fn finish(mut self) -> TrackAccuracy {
        for v in [&mut self.pixel, &mut self.pixel_all, &mut self.mm] {
            v.sort_by(f64::total_cmp);
        }
        let share = |a: usize, b: usize| if b == 0 { 0.0 } else { a as f64 / b as f64 };
        TrackAccuracy {
            visible: self.visible,
            hidden: self.hidden,
            kept: share(self.kept, self.visible),
            false_visible: share(self.false_visible, self.hidden),
            pixel_median: quantile(&self.pixel, 0.5),
            pixel_p90: quantile(&self.pixel, 0.9),
            within_4px: share(
                self.pixel.iter().filter(|&&e| e <= 4.0).count(),
                self.pixel.len(),
            ),
            pixel_median_all: quantile(&self.pixel_all, 0.5),
            mm_median: quantile(&self.mm, 0.5),
            mm_p90: quantile(&self.mm, 0.9),
        }
    }
}

/// The tallies of every point-frame and of the moving ones (most keypoints of a scene sit on
/// still objects, where any tracker that holds still is right).
#[derive(Default)]
struct Comparison {
    all: Tally,
    moving: Tally,
}

impl Comparison {
    fn add(
        &mut self,
        tracks: &Tracks,
        truth: &Tracks,
        lifted: &[Vec<Point3<f64>>],
        true_points: &[Vec<Point3<f64>>],
    ) {
        for t in 1..tracks.frames().min(truth.frames()) {
            for i in 0..tracks.points() {
                let (p, g, g0) = (tracks.get(t, i), truth.get(t, i), truth.get(0, i));
                let moving = g.distance_to(g0.u, g0.v) > MOVING_PIXELS;
                let tallies: &mut [&mut Tally] = if moving {
                    &mut [&mut self.all, &mut self.moving]
                } else {
                    &mut [&mut self.all]
                };
                for tally in tallies.iter_mut() {
                    if !g.visible {
                        tally.hidden += 1;
                        tally.false_visible += usize::from(p.visible);
                        continue;
                    }
                    tally.visible += 1;
                    let err = f64::from(p.distance_to(g.u, g.v));
                    tally.pixel_all.push(err);
                    let mm = (lifted[t][i] - true_points[t][i]).norm() * 1000.0;
                    // A point without any depth yet has no 3-D position to compare.
                    if mm.is_finite() {
                        tally.mm.push(mm);
                    }
                    if p.visible {
                        tally.kept += 1;
                        tally.pixel.push(err);
                    }
                }
            }
        }
    }
}

/// Tracks the first frame's keypoints through every episode of the dataset and writes
/// `DIR/tracks/<tracker>.safetensors`.
pub fn track(pipeline: &Pipeline, args: &TrackOptions) -> anyhow::Result<TrackReport> {
    let registry = pipeline.registry();
    let spec = load_spec(pipeline, &args.spec)?;
    let data = Dataset::open(&args.dataset)?;
    let mut extractor = extractor(&spec, registry)?;
    let ref_path = reference_path(&spec, args.reference.as_deref(), Some(&args.dataset));
    let reference = load_reference(&spec, &ref_path, extractor.as_ref())?;
    let (cache, _) = descriptors(
        &spec,
        &data,
        extractor.as_mut(),
        &reference,
        pipeline.reporter(),
    )?;
    let empty = toml::Table::new();
    let (name, params) = match (&args.tracker, &spec.tracker) {
        (Some(name), Some(t)) if spec.plugin_name(&t.plugin) == *name => (name.clone(), &t.params),
        (Some(name), _) => (name.clone(), &empty),
        (None, Some(t)) => (spec.plugin_name(&t.plugin), &t.params),
        (None, None) => (DEFAULT_TRACKER.to_string(), &empty),
    };
    let mut tracker: Box<dyn PointTracker> = registry
        .create_in::<kind::TrackerKind>(&name, &PluginContext::new(params).with_spec(&spec))
        .with_context(|| format!("cannot create the point tracker `{name}` ([tracker])"))?;
    let episodes = args.episodes.unwrap_or(data.len()).min(data.len());
    let total: usize = (0..episodes).map(|e| cache.episodes()[e].frames()).sum();
    let t0 = Instant::now();
    let mut writer = TensorWriter::new();
    let mut comparison = args.accuracy.then(Comparison::default);
    let (mut frames_done, mut seen, mut point_frames) = (0usize, 0.0f64, 0usize);
    for index in 0..episodes {
        let episode = data.load_episode(index)?;
        let video: Vec<CameraFrame> = (0..episode.frames())
            .map(|t| data.camera_frame(index, &episode, t, dt(&spec)))
            .collect::<Result<_, _>>()?;
        let features: Option<Vec<FeatureMap>> = if tracker.needs_features() {
            Some(
                video
                    .iter()
                    .map(|f| extractor.extract(&f.rgb))
                    .collect::<Result<_, _>>()
                    .with_context(|| format!("episode {index}: the backbone ([features])"))?,
            )
        } else {
            None
        };
        let queries = cache.episodes()[index].pixels(0).to_vec();
        let tracks = tracker
            .track(
                &Video {
                    frames: &video,
                    features: features.as_deref(),
                },
                &queries,
            )
            .with_context(|| format!("episode {index}: the point tracker `{name}`"))?;
        anyhow::ensure!(
            tracks.frames() == video.len() && tracks.points() == queries.len(),
            "the point tracker `{name}` returned {} frames × {} points for episode {index} of \
             {} frames × {} points",
            tracks.frames(),
            tracks.points(),
            video.len(),
            queries.len()
        );
        let lifted = lift(&video, &tracks);
        if let Some(c) = &mut comparison {
            let truth = GroundTruthTracker
                .trajectories(&video, &queries)
                .with_context(|| format!("episode {index}: ground truth for --accuracy"))?;
            let truth_tracks = GroundTruthTracker::project(&video, &truth)?;
            c.add(&tracks, &truth_tracks, &lifted, &truth);
        }
        push_episode(&mut writer, index, &tracks, &lifted)?;
        seen += tracks.visible_share() * (tracks.frames() * tracks.points()) as f64;
        point_frames += tracks.frames() * tracks.points();
        frames_done += video.len();
        pipeline.reporter().progress(&ProgressEvent {
            stage: Stage::Track,
            done: frames_done as u64,
            total: total as u64,
            message: "tracking",
        });
    }
    pipeline.reporter().progress_done(Stage::Track);
    let meta = serde_json::json!({
        "format": "skil-tracks",
        "version": 1,
        "tracker": name,
        "params": params,
        "reference": reference.fingerprint(),
        "episodes": (0..episodes)
            .map(|e| data.meta().episodes[e].sha256.clone())
            .collect::<Vec<_>>(),
    });
    writer.metadata("skil", meta.to_string());
    let file = tracks_path(&args.dataset, &name);
    std::fs::create_dir_all(file.parent().unwrap_or(Path::new(".")))
        .with_context(|| format!("cannot create {}", file.display()))?;
    write_atomic(&file, &writer.to_bytes()?)?;
    Ok(TrackReport {
        task: spec.task.name.clone(),
        dataset: args.dataset.clone(),
        tracker: name,
        episodes,
        frames: frames_done,
        points: reference.count(),
        visible_share: if point_frames == 0 {
            1.0
        } else {
            seen / point_frames as f64
        },
        file,
        seconds: t0.elapsed().as_secs_f64(),
        accuracy: comparison.map(|c| (c.all.finish(), c.moving.finish())),
    })
}

/// `DIR/tracks/<tracker>.safetensors`; a library path's file name stands for its tracker.
pub fn tracks_path(dataset: &Path, tracker: &str) -> PathBuf {
    let stem: String = Path::new(tracker)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| tracker.to_string())
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    dataset.join(TRACKS_DIR).join(format!("{stem}.safetensors"))
}

fn push_episode(
    writer: &mut TensorWriter,
    index: usize,
    tracks: &Tracks,
    lifted: &[Vec<Point3<f64>>],
) -> anyhow::Result<()> {
    let (t, n) = (tracks.frames(), tracks.points());
    let mut uv = Vec::with_capacity(t * n * 2);
    let mut visible = Vec::with_capacity(t * n);
    let mut points = Vec::with_capacity(t * n * 3);
    for (f, positions) in lifted.iter().enumerate().take(t) {
        for (p, q) in tracks.frame(f).iter().zip(positions) {
            uv.extend([p.u, p.v]);
            visible.push(u8::from(p.visible));
            points.extend([q.x as f32, q.y as f32, q.z as f32]);
        }
    }
    let name = format!("episode_{index:05}");
    writer.push(format!("{name}.uv"), &[t, n, 2], &uv)?;
    writer.push(format!("{name}.visible"), &[t, n], &visible)?;
    writer.push(format!("{name}.points"), &[t, n, 3], &points)?;
    Ok(())
}

impl TrackReport {
    /// The report as pretty-printed JSON.
    pub fn json(&self) -> anyhow::Result<String> {
        Ok(serde_json::to_string_pretty(self)?)
    }

    /// The report as Markdown.
    pub fn markdown(&self) -> String {
        let mut out = format!(
            "# Point tracks: {}\n\nTracker `{}`, {} episodes, {} frames, {} points per episode; \
             dataset `{}`; {:.0} % of point-frames seen by the tracker; {:.1} s. Tracks in `{}`.\n",
            self.task,
            self.tracker,
            self.episodes,
            self.frames,
            self.points,
            self.dataset.display(),
            100.0 * self.visible_share,
            self.seconds,
            self.file.display()
        );
        if let Some((all, moving)) = &self.accuracy {
            out += "\n## Against the ground truth (frames after the first)\n\n| point-frames | seen \
                    | kept | pixel median | pixel p90 | within 4 px | pixel median, kept or not | \
                    3D median (mm) | 3D p90 (mm) | hidden | reported seen |\n\
                    |---|---|---|---|---|---|---|---|---|---|---|\n";
            for (name, a) in [("all", all), ("moving", moving)] {
                out += &format!(
                    "| {name} | {} | {:.0} % | {:.1} | {:.1} | {:.0} % | {:.1} | {:.1} | {:.1} | {} \
                     | {:.0} % |\n",
                    a.visible,
                    100.0 * a.kept,
                    a.pixel_median,
                    a.pixel_p90,
                    100.0 * a.within_4px,
                    a.pixel_median_all,
                    a.mm_median,
                    a.mm_p90,
                    a.hidden,
                    100.0 * a.false_visible
                );
            }
            out += &format!(
                "\n*Moving*: the true point is more than {MOVING_PIXELS} px from where it \
                 started. *Kept*: the tracker sees a point the truth sees; *reported seen*: it \
                 sees a point the truth has hidden.\n"
            );
        }
        out
    }
}
