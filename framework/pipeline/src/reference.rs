//! Reference: the one-time reference keypoints (paper, "One-time Reference Features
//! Generation"): features of one reference image, the task objects' mask, N proposed keypoints,
//! and their features, saved as `reference.safetensors` with a picture `reference.png`.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use skil_core::plugin::{
    BackboneId, EpisodeSetup, KeypointProposer, MaskSource, Registry, Split, kind,
};
use skil_core::spec::{KeypointSource, KeypointsSection, TaskSpec};
use skil_core::types::{
    CameraExtrinsics, CameraFrame, CameraIntrinsics, DepthImage, Mask, RgbImage,
};
use skil_dataset::Dataset;
use skil_keypoints::{GroundTruthAnchors, REFERENCE_FILE, Reference};

use crate::Pipeline;
use crate::overlay;
use crate::report::StageReport;
use crate::spec::{dt, extractor, keypoints_section, load_spec, run_dir};

/// Where to build the reference from and where to write it (`skil reference`). Without
/// `image`, `dataset` or `seed`, the spec's `[keypoints.reference]` decides (an image, else a
/// fresh render with its seed).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ReferenceOptions {
    /// Task spec (TOML) with `[features]` and `[keypoints]`.
    pub spec: PathBuf,
    /// Build the reference from this image (an 8-bit RGB PNG of the camera's size).
    pub image: Option<PathBuf>,
    /// Build the reference from a frame of this dataset.
    pub dataset: Option<PathBuf>,
    /// Episode of the dataset (default: `[keypoints.reference] episode`, else 0).
    pub episode: Option<usize>,
    /// Frame of that episode (default: `[keypoints.reference] frame`, else 0).
    pub frame: Option<usize>,
    /// Build the reference from a fresh simulator render of the episode with this seed.
    pub seed: Option<u64>,
    /// Output folder (default: the dataset's folder when one is given, else `runs/<task>/`).
    pub out: Option<PathBuf>,
    /// Replace an existing `reference.safetensors` / `reference.png` in the output folder.
    pub overwrite: bool,
}

impl ReferenceOptions {
    /// The reference of `spec` as its `[keypoints.reference]` says, into `runs/<task>/`.
    pub fn new(spec: impl Into<PathBuf>) -> Self {
        Self {
            spec: spec.into(),
            ..Self::default()
        }
    }

    /// The same from the first frame `[keypoints.reference]` names of `dataset`, written beside it.
    pub fn from_dataset(mut self, dataset: impl Into<PathBuf>) -> Self {
        self.dataset = Some(dataset.into());
        self
    }

    /// The same, replacing an existing reference.
    pub fn overwrite(mut self, overwrite: bool) -> Self {
        self.overwrite = overwrite;
        self
    }
}

/// How long each part of building the reference took.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceTimes {
    /// Reading or rendering the image.
    pub image: Duration,
    /// The mask.
    pub mask: Duration,
    /// The backbone's features.
    pub features: Duration,
    /// The keypoint proposals.
    pub proposals: Duration,
}

/// What [`reference()`] built.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceReport {
    /// The task's name.
    pub task: String,
    /// Where the image came from, e.g. `dataset DIR episode 0 frame 0`.
    pub source: String,
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// SHA-256 of the image.
    pub image_hash: String,
    /// The mask source's name.
    pub mask: String,
    /// Pixels the mask selects.
    pub selected: usize,
    /// The backbone and its weights.
    pub backbone: BackboneId,
    /// Patch grid (rows, columns).
    pub grid: (usize, usize),
    /// Feature dimension.
    pub feature_dim: usize,
    /// Keypoints N.
    pub count: usize,
    /// Whether the reference has ground-truth anchors (its frame had segment poses).
    pub anchored: bool,
    /// The proposer's name.
    pub proposer: String,
    /// The proposer's seed (`[task] seed`).
    pub seed: u64,
    /// Time per part.
    pub times: ReferenceTimes,
    /// `reference.safetensors`.
    pub file: PathBuf,
    /// `reference.png`.
    pub png: PathBuf,
}

/// Where the reference image came from, for messages.
enum Source {
    Image(PathBuf),
    Dataset {
        dir: PathBuf,
        episode: usize,
        frame: usize,
    },
    Render {
        seed: u64,
    },
}

impl std::fmt::Display for Source {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Source::Image(p) => write!(f, "image {}", p.display()),
            Source::Dataset {
                dir,
                episode,
                frame,
            } => write!(
                f,
                "dataset {} episode {episode} frame {frame}",
                dir.display()
            ),
            Source::Render { seed } => write!(f, "simulator render, seed {seed}"),
        }
    }
}

/// Reads an 8-bit RGB PNG; other channel counts or bit depths are errors.
fn read_rgb_png(path: &Path) -> anyhow::Result<RgbImage> {
    let img = image::ImageReader::open(path)
        .with_context(|| format!("cannot open {}", path.display()))?
        .with_guessed_format()
        .with_context(|| format!("cannot read {}", path.display()))?
        .decode()
        .with_context(|| format!("{} is not a readable image", path.display()))?;
    let colour = img.color();
    if colour != image::ColorType::Rgb8 {
        bail!(
            "{}: the reference image must be 8-bit RGB (3 channels), but it is {colour:?} \
             ({} channel{}, {} bits per pixel); convert it, e.g. `convert IN.png -alpha off \
             -type TrueColor -depth 8 PNG24:OUT.png`",
            path.display(),
            colour.channel_count(),
            if colour.channel_count() == 1 { "" } else { "s" },
            colour.bits_per_pixel()
        );
    }
    let rgb = img.into_rgb8();
    let (w, h) = rgb.dimensions();
    Ok(RgbImage::from_raw(w, h, rgb.into_raw())?)
}

/// A camera frame for an image file: the spec's camera (which must have the image's size), no
/// depth (all holes) and no segmentation.
fn frame_from_image(spec: &TaskSpec, path: &Path) -> anyhow::Result<CameraFrame> {
    let rgb = read_rgb_png(path)?;
    let (w, h) = (rgb.width(), rgb.height());
    let (intrinsics, extrinsics) = match spec.camera_model() {
        Some((k, e)) => {
            if (k.width, k.height) != (w, h) {
                bail!(
                    "{} is {w}×{h}, but [camera] of {} is {}×{}: the reference image must have \
                     the camera's size (frames are matched at that size)",
                    path.display(),
                    spec.path().display(),
                    k.width,
                    k.height
                );
            }
            (k, e)
        }
        None => (
            CameraIntrinsics::from_fov_y(w, h, 60.0),
            CameraExtrinsics {
                camera_to_base: nalgebra::Isometry3::identity(),
            },
        ),
    };
    Ok(CameraFrame {
        rgb,
        depth: DepthImage::filled(w, h, 0.0),
        segmentation: None,
        labels: None,
        segment_poses: None,
        intrinsics,
        extrinsics,
        stamp: 0.0,
    })
}

/// A fresh render of the spec's scene (robot at home) for the episode with `seed`.
fn render(spec: &TaskSpec, registry: &Registry, seed: u64) -> anyhow::Result<CameraFrame> {
    let mut task = skil_sim::SimRun::from_spec(spec, registry).map_err(|e| {
        anyhow::anyhow!(
            "cannot build the simulator of {}:\n{e}",
            spec.path().display()
        )
    })?;
    task.reset(&EpisodeSetup {
        seed,
        split: Split::Train,
        situation: 0,
        instance: None,
    })
    .context("cannot reset the simulator")?;
    Ok(task.render())
}

/// The mask source of `[keypoints.mask]`, `file` paths resolved against the spec's folder.
fn mask_source(
    spec: &TaskSpec,
    k: &KeypointsSection,
    registry: &Registry,
) -> anyhow::Result<Option<(String, Box<dyn MaskSource>)>> {
    let Some(m) = &k.mask else { return Ok(None) };
    let name = spec.plugin_name(&m.source);
    let mut params = m.params.clone();
    if let Some(toml::Value::String(p)) = params.get("path") {
        let resolved = spec.resolve_path(Path::new(p)).display().to_string();
        params.insert("path".into(), toml::Value::String(resolved));
    }
    let source = registry
        .create::<kind::Mask>(&name, &params)
        .with_context(|| format!("cannot create the mask source `{name}` ([keypoints.mask])"))?;
    Ok(Some((name, source)))
}

/// Builds the reference: `reference.safetensors` and `reference.png` in the output folder.
pub fn reference(pipeline: &Pipeline, args: &ReferenceOptions) -> anyhow::Result<ReferenceReport> {
    let registry = pipeline.registry();
    let spec = load_spec(pipeline, &args.spec)?;
    let k = keypoints_section(&spec)?.clone();
    let spec_ref = k.reference.clone().unwrap_or_default();
    let out = match (&args.out, &args.dataset) {
        (Some(o), _) => o.clone(),
        (None, Some(d)) => d.clone(),
        (None, None) => run_dir(&spec),
    };
    let file = out.join(REFERENCE_FILE);
    let png = out.join("reference.png");
    if !args.overwrite {
        // Before any work: descriptors and policies were built on the reference already there.
        crate::outputs::refuse_existing(&[file.clone(), png.clone()], "--overwrite to replace it")?;
    }

    // The reference image.
    let t0 = Instant::now();
    let (source, frame) = if let Some(p) = &args.image {
        (Source::Image(p.clone()), frame_from_image(&spec, p)?)
    } else if let Some(dir) = &args.dataset {
        let data = Dataset::open(dir)?;
        let episode = args
            .episode
            .or(spec_ref.episode.map(|e| e as usize))
            .unwrap_or(0);
        let t = args
            .frame
            .or(spec_ref.frame.map(|f| f as usize))
            .unwrap_or(0);
        let ep = data.load_episode(episode)?;
        let frame = data.camera_frame(episode, &ep, t, dt(&spec))?;
        (
            Source::Dataset {
                dir: dir.clone(),
                episode,
                frame: t,
            },
            frame,
        )
    } else if let Some(seed) = args.seed {
        (Source::Render { seed }, render(&spec, registry, seed)?)
    } else if let Some(p) = &spec_ref.image {
        let p = spec.resolve_path(p);
        let frame = frame_from_image(&spec, &p)?;
        (Source::Image(p), frame)
    } else {
        let seed = spec_ref.render_seed.unwrap_or(spec.task.seed);
        if spec_ref.episode.is_some() {
            pipeline.reporter().warn(&format!(
                "note: [keypoints.reference] names a dataset episode but no --dataset was given; \
                 using a fresh simulator render (seed {seed})"
            ));
        }
        (Source::Render { seed }, render(&spec, registry, seed)?)
    };
    let t_image = t0.elapsed();
    let (w, h) = (frame.rgb.width(), frame.rgb.height());

    // The mask, checked before the backbone runs.
    let t1 = Instant::now();
    let (mask_name, mask) = match mask_source(&spec, &k, registry)? {
        Some((name, mut m)) => {
            let mask = m
                .mask(&frame)
                .with_context(|| format!("mask source `{name}` failed on the {source}"))?;
            (name, mask)
        }
        None => ("(none: whole image)".to_string(), Mask::full(w, h)),
    };
    if (mask.width(), mask.height()) != (w, h) {
        bail!(
            "mask from `{mask_name}` is {}×{}, the reference image is {w}×{h}",
            mask.width(),
            mask.height()
        );
    }
    let selected = mask.count();
    if selected == 0 {
        bail!(
            "the mask from `{mask_name}` ([keypoints.mask]) selects no pixel of the {source}: \
             are the objects in view, and are their names right?"
        );
    }
    if k.count > selected {
        bail!(
            "[keypoints] count = {} keypoints, but the mask from `{mask_name}` selects only \
             {selected} pixels of the {source}",
            k.count
        );
    }
    let t_mask = t1.elapsed();

    // Features, proposals, reference features.
    let mut extractor = extractor(&spec, registry)?;
    let backbone = extractor.backbone_id();
    let t2 = Instant::now();
    let features = extractor
        .extract(&frame.rgb)
        .with_context(|| format!("backbone `{}` failed on the {source}", backbone.model))?;
    let t_features = t2.elapsed();
    if features.image_size() != (w, h) {
        bail!(
            "backbone `{}` describes a {}×{} image, the reference image is {w}×{h}",
            backbone.model,
            features.image_size().0,
            features.image_size().1
        );
    }
    let proposer_name = spec.plugin_name(&k.proposer);
    let mut proposer: Box<dyn KeypointProposer> = registry
        .create::<kind::Proposer>(&proposer_name, &k.params)
        .with_context(|| format!("cannot create the proposer `{proposer_name}` ([keypoints])"))?;
    let t3 = Instant::now();
    let pixels = proposer
        .propose(&features, &mask, k.count, spec.task.seed)
        .with_context(|| format!("proposer `{proposer_name}` failed"))?;
    let t_propose = t3.elapsed();
    let reference = Reference::from_feature_map(
        &features,
        pixels,
        backbone.clone(),
        Reference::hash_image(&frame.rgb),
    )?;
    // Ground-truth anchors whenever the frame allows (a simulator's): `source = "ground-truth"`
    // needs them, and with matched keypoints they measure the matcher's error.
    let anchors = GroundTruthAnchors::from_reference_frame(reference.pixels(), &frame);
    let reference = match anchors {
        Ok(a) => reference.with_anchors(a)?,
        Err(e) if k.source == KeypointSource::GroundTruth => {
            return Err(e).with_context(|| {
                format!("[keypoints] source = \"ground-truth\" needs anchors on the {source}")
            });
        }
        Err(_) => reference,
    };

    // Outputs.
    std::fs::create_dir_all(&out)
        .with_context(|| format!("cannot create the output folder {}", out.display()))?;
    reference.save(&file)?;
    // The whole image, and a zoom on the mask with the keypoints numbered.
    let full = overlay::View::full(w, h, 448);
    let mut whole = overlay::canvas(&frame.rgb, full);
    overlay::mask_outline(&mut whole, &mask, full, [255, 255, 0]);
    overlay::keypoints(&mut whole, reference.pixels(), full, false);
    let zoom = overlay::View::around(mask.pixels(), w, h, 448);
    let mut close = overlay::canvas(&frame.rgb, zoom);
    overlay::mask_outline(&mut close, &mask, zoom, [255, 255, 0]);
    overlay::keypoints(&mut close, reference.pixels(), zoom, true);
    overlay::write_file(&png, &overlay::png(&overlay::strip(&[whole, close], 4))?)?;

    let report = ReferenceReport {
        task: spec.task.name.clone(),
        source: source.to_string(),
        width: w,
        height: h,
        image_hash: reference.image_hash().to_string(),
        mask: mask_name,
        selected,
        backbone,
        grid: (features.grid_h(), features.grid_w()),
        feature_dim: features.dim(),
        count: reference.count(),
        anchored: reference.anchors().is_some(),
        proposer: proposer_name,
        seed: spec.task.seed,
        times: ReferenceTimes {
            image: t_image,
            mask: t_mask,
            features: t_features,
            proposals: t_propose,
        },
        file,
        png,
    };
    pipeline
        .reporter()
        .stage_done(StageReport::Reference(&report));
    Ok(report)
}
