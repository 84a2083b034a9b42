//! Keypoint accuracy: how far each matched keypoint is from its ground-truth track, frame by
//! frame, over a simulated dataset (`skil keypoints SPEC --dataset DIR --accuracy`).
//!
//! The dataset must carry segment poses (`skil collect` in the simulator records them) and the
//! reference must have ground-truth anchors (`skil reference` on such a dataset makes them). The
//! matched keypoints are those of the dataset's descriptor cache — exactly what training sees —
//! computed first when missing. Per frame and keypoint:
//!
//! - the **pixel error**, between the matched pixel and the projection of the true point;
//! - the **3D error**, between the matched keypoint's position (from depth) and the true point;
//! - whether the true point is **occluded**: outside the image, or with something more than
//!   [`OCCLUSION_MARGIN`] nearer to the camera at its pixel (the gripper over the mouse at grasp
//!   time, the object's own far side).
//!
//! Errors are summarised separately for visible and occluded points, and per tenth of the
//! episode (when in the task the errors arise).

use std::path::PathBuf;

use anyhow::Context;
use nalgebra::Point3;
use serde::Serialize;
use skil_core::spec::KeypointSource;
use skil_dataset::Dataset;
use skil_keypoints::{GroundTruthAnchors, Reference};

use crate::Pipeline;
use crate::describe::descriptors;
use crate::spec::{dt, extractor, load_reference, load_spec, reference_path};

/// A true point counts as occluded when the depth seen at its pixel is nearer than its own
/// depth by more than this, metres (well above the simulator's rounding of surfaces).
pub const OCCLUSION_MARGIN: f64 = 0.01;

/// Parts of an episode in [`AccuracyReport::by_phase`].
pub const PHASES: usize = 10;

/// What to measure (`skil keypoints --accuracy`).
#[derive(Debug, Clone, PartialEq)]
pub struct AccuracyOptions {
    /// Task spec (TOML) with `[features]` and `[keypoints]`.
    pub spec: PathBuf,
    /// A simulated dataset (with segment poses).
    pub dataset: PathBuf,
    /// The reference (default: beside the dataset).
    pub reference: Option<PathBuf>,
}

/// The `f`-quantile of ascending `sorted` values (the nearest rank), NaN when there are none.
pub(crate) fn quantile(sorted: &[f64], f: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * f).round() as usize]
}

/// Summary of a set of errors.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct ErrorStats {
    /// Keypoint-frames counted.
    pub count: usize,
    /// Median pixel error.
    pub pixel_median: f64,
    /// 90th-percentile pixel error.
    pub pixel_p90: f64,
    /// Median 3D error, millimetres.
    pub mm_median: f64,
    /// 90th-percentile 3D error, millimetres.
    pub mm_p90: f64,
    /// Share of keypoint-frames with a 3D error below 2 cm.
    pub within_2cm: f64,
}

impl ErrorStats {
    fn of(pixel: &mut [f64], mm: &mut [f64]) -> Self {
        if pixel.is_empty() {
            return Self::default();
        }
        pixel.sort_by(f64::total_cmp);
        mm.sort_by(f64::total_cmp);
        Self {
            count: pixel.len(),
            pixel_median: quantile(pixel, 0.5),
            pixel_p90: quantile(pixel, 0.9),
            mm_median: quantile(mm, 0.5),
            mm_p90: quantile(mm, 0.9),
            within_2cm: mm.iter().filter(|&&e| e < 20.0).count() as f64 / mm.len() as f64,
        }
    }
}

/// The errors of one part of the episodes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PhaseStats {
    /// Fraction of the episode where the part starts.
    pub from: f64,
    /// Share of its keypoint-frames that are occluded.
    pub occluded: f64,
    /// Errors of its visible keypoints.
    pub visible: ErrorStats,
    /// Errors of its occluded keypoints.
    pub hidden: ErrorStats,
}

/// What [`keypoint_accuracy`] measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AccuracyReport {
    /// The task.
    pub task: String,
    /// The dataset.
    pub dataset: PathBuf,
    /// Episodes measured.
    pub episodes: usize,
    /// Frames measured.
    pub frames: usize,
    /// Keypoints N.
    pub keypoints: usize,
    /// Image size (width, height).
    pub image: (u32, u32),
    /// Errors of the visible keypoints, all frames.
    pub visible: ErrorStats,
    /// Errors of the occluded keypoints, all frames.
    pub occluded: ErrorStats,
    /// Per keypoint (reference order): the segment it lies on and its visible errors.
    pub per_keypoint: Vec<(String, ErrorStats)>,
    /// Per object the keypoints lie on: its visible errors.
    pub per_object: Vec<(String, ErrorStats)>,
    /// Per tenth of the episode.
    pub by_phase: Vec<PhaseStats>,
}

/// One keypoint-frame's measurement.
struct Sample {
    phase: usize,
    hidden: bool,
    keypoint: usize,
    pixel: f64,
    mm: f64,
}

/// Measures the matched keypoints of every frame of the dataset against their true tracks.
pub fn keypoint_accuracy(
    pipeline: &Pipeline,
    args: &AccuracyOptions,
) -> anyhow::Result<AccuracyReport> {
    let registry = pipeline.registry();
    let spec = load_spec(pipeline, &args.spec)?;
    let data = Dataset::open(&args.dataset)?;
    let mut extractor = extractor(&spec, registry)?;
    let ref_path = reference_path(&spec, args.reference.as_deref(), Some(&args.dataset));
    // The matched keypoints are measured whatever the spec's source says.
    let reference: Reference = load_reference(&spec, &ref_path, extractor.as_ref())?
        .with_source(KeypointSource::Matched)?;
    let anchors = reference.anchors().with_context(|| {
        format!(
            "the reference {} has no ground-truth anchors: make it with `skil reference` on a \
             dataset the simulator recorded",
            ref_path.display()
        )
    })?;
    let (cache, _) = descriptors(
        &spec,
        &data,
        extractor.as_mut(),
        &reference,
        pipeline.reporter(),
    )?;
    let n = reference.count();
    let mut samples = Vec::new();
    let mut frames = 0;
    for (index, described) in cache.episodes().iter().enumerate() {
        let episode = data.load_episode(index)?;
        if !episode.has_segment_poses() {
            anyhow::bail!(
                "episode {index} of {} has no segment poses: collect it again with this \
                 version's simulator",
                args.dataset.display()
            );
        }
        let t_count = episode.frames();
        for t in 0..t_count {
            let frame = data.camera_frame(index, &episode, t, dt(&spec))?;
            let truth = anchors
                .positions(&frame)
                .with_context(|| format!("episode {index}, frame {t}"))?;
            let true_pixels = GroundTruthAnchors::project(&frame, &truth);
            let matched = described.pixels(t);
            let descriptor = described.frame(t);
            for i in 0..n {
                let token = descriptor.token(i);
                let p = &token[n..n + 3];
                let position = Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
                let (a, b) = (matched[i], true_pixels[i]);
                let du = f64::from(a.u) - f64::from(b.u);
                let dv = f64::from(a.v) - f64::from(b.v);
                samples.push(Sample {
                    phase: (t * PHASES / t_count).min(PHASES - 1),
                    hidden: !frame.sees(&truth[i], OCCLUSION_MARGIN),
                    keypoint: i,
                    pixel: du.hypot(dv),
                    mm: (position - truth[i]).norm() * 1000.0,
                });
            }
            frames += 1;
        }
    }
    let stats = |keep: &dyn Fn(&Sample) -> bool| {
        let (mut px, mut mm): (Vec<f64>, Vec<f64>) = samples
            .iter()
            .filter(|s| keep(s))
            .map(|s| (s.pixel, s.mm))
            .unzip();
        ErrorStats::of(&mut px, &mut mm)
    };
    let mut objects: Vec<String> = anchors
        .anchors()
        .iter()
        .map(|a| a.segment.object.clone())
        .collect();
    objects.sort();
    objects.dedup();
    let by_phase = (0..PHASES)
        .map(|k| {
            let in_phase = samples.iter().filter(|s| s.phase == k).count().max(1);
            let hidden = samples.iter().filter(|s| s.phase == k && s.hidden).count();
            PhaseStats {
                from: k as f64 / PHASES as f64,
                occluded: hidden as f64 / in_phase as f64,
                visible: stats(&|s| s.phase == k && !s.hidden),
                hidden: stats(&|s| s.phase == k && s.hidden),
            }
        })
        .collect();
    Ok(AccuracyReport {
        task: spec.task.name.clone(),
        dataset: args.dataset.clone(),
        episodes: cache.episodes().len(),
        frames,
        keypoints: n,
        image: reference.image_size(),
        visible: stats(&|s| !s.hidden),
        occluded: stats(&|s| s.hidden),
        per_keypoint: (0..n)
            .map(|i| {
                let a = &anchors.anchors()[i].segment;
                (
                    format!("{}.{}", a.object, a.part),
                    stats(&|s| s.keypoint == i && !s.hidden),
                )
            })
            .collect(),
        per_object: objects
            .iter()
            .map(|o| {
                let of = |i: usize| anchors.anchors()[i].segment.object == *o;
                (o.clone(), stats(&|s| of(s.keypoint) && !s.hidden))
            })
            .collect(),
        by_phase,
    })
}

impl AccuracyReport {
    /// Writes the chart of the errors over the episode (SVG) to `path`.
    pub fn write_plot(&self, path: &std::path::Path) -> anyhow::Result<()> {
        crate::accuracy_plot::write(self, path)
    }

    /// The report as pretty-printed JSON.
    pub fn json(&self) -> anyhow::Result<String> {
        Ok(serde_json::to_string_pretty(self)?)
    }

    /// The report as Markdown: the overall table, then the errors over the episode.
    pub fn markdown(&self) -> String {
        let row = |name: &str, s: &ErrorStats| {
            format!(
                "| {name} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.0} % |\n",
                s.count,
                s.pixel_median,
                s.pixel_p90,
                s.mm_median,
                s.mm_p90,
                100.0 * s.within_2cm
            )
        };
        let mut out = format!(
            "# Keypoint accuracy: {}\n\n{} episodes, {} frames, {} keypoints, {}×{} images; \
             dataset `{}`.\n\n| keypoints | keypoint-frames | pixel median | pixel p90 | 3D \
             median (mm) | 3D p90 (mm) | within 2 cm |\n|---|---|---|---|---|---|---|\n",
            self.task,
            self.episodes,
            self.frames,
            self.keypoints,
            self.image.0,
            self.image.1,
            self.dataset.display()
        );
        out += &row("visible", &self.visible);
        out += &row("occluded", &self.occluded);
        for (object, s) in &self.per_object {
            let n = self
                .per_keypoint
                .iter()
                .filter(|(seg, _)| seg.split('.').next() == Some(object.as_str()))
                .count();
            out += &row(&format!("visible, on `{object}` ({n})"), s);
        }
        out += "\n## Over the episode (visible keypoints)\n\n| part | occluded | pixel median | \
                3D median (mm) | 3D p90 (mm) | within 2 cm |\n|---|---|---|---|---|---|\n";
        for p in &self.by_phase {
            out += &format!(
                "| {:.0}–{:.0} % | {:.0} % | {:.1} | {:.1} | {:.1} | {:.0} % |\n",
                100.0 * p.from,
                100.0 * (p.from + 1.0 / PHASES as f64),
                100.0 * p.occluded,
                p.visible.pixel_median,
                p.visible.mm_median,
                p.visible.mm_p90,
                100.0 * p.visible.within_2cm
            );
        }
        out += "\n## Per keypoint (visible)\n\n| keypoint | on | pixel median | 3D median (mm) | \
                3D p90 (mm) |\n|---|---|---|---|---|\n";
        for (i, (segment, s)) in self.per_keypoint.iter().enumerate() {
            out += &format!(
                "| {i} | {segment} | {:.1} | {:.1} | {:.1} |\n",
                s.pixel_median, s.mm_median, s.mm_p90
            );
        }
        out
    }
}
