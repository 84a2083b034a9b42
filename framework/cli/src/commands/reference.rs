//! `skil reference SPEC`: the one-time reference keypoints (paper, "One-time Reference Features
//! Generation"): features of one reference image, the task objects' mask, N proposed keypoints,
//! and their features, saved as `reference.safetensors` with a picture `reference.png`.
//!
//! Also the spec → plugin helpers `skil keypoints` and `skil describe` share.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, bail};
use skil_core::dataset::Dataset;
use skil_core::keypoints::{REFERENCE_FILE, Reference};
use skil_core::plugin::{
    EpisodeSetup, FeatureExtractor, KeypointProposer, MaskSource, Registry, Split, kind,
};
use skil_core::spec::{KeypointsSection, TaskSpec};
use skil_core::types::{
    CameraExtrinsics, CameraFrame, CameraIntrinsics, DepthImage, Mask, RgbImage,
};

use super::overlay;

/// Arguments of `skil reference`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Task spec (TOML) with `[features]` and `[keypoints]`.
    #[arg(value_name = "SPEC")]
    spec: PathBuf,
    /// Build the reference from this image (an 8-bit RGB PNG of the camera's size).
    #[arg(long, value_name = "PNG", conflicts_with_all = ["dataset", "seed"])]
    image: Option<PathBuf>,
    /// Build the reference from a frame of this dataset.
    #[arg(long, value_name = "DIR", conflicts_with = "seed")]
    dataset: Option<PathBuf>,
    /// Episode of the dataset (default: `[keypoints.reference] episode`, else 0).
    #[arg(long, value_name = "E", requires = "dataset")]
    episode: Option<usize>,
    /// Frame of that episode (default: `[keypoints.reference] frame`, else 0).
    #[arg(long, value_name = "F", requires = "dataset")]
    frame: Option<usize>,
    /// Build the reference from a fresh simulator render of the episode with this seed
    /// (training instances, no environment change).
    #[arg(long, value_name = "S")]
    seed: Option<u64>,
    /// Output folder (default: the dataset's folder when one is given, else `runs/<task>/`).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Replace an existing `reference.safetensors` / `reference.png` in the output folder.
    #[arg(long)]
    overwrite: bool,
}

/// `runs/<task name>`: where outputs of a task go when no dataset folder is involved.
pub(crate) fn run_dir(spec: &TaskSpec) -> PathBuf {
    Path::new("runs").join(&spec.task.name)
}

/// The spec at `path`, fully checked against `registry`.
pub(crate) fn load_spec(path: &Path, registry: &Registry) -> anyhow::Result<TaskSpec> {
    TaskSpec::validate(path, registry)
        .map_err(|e| anyhow::anyhow!("invalid spec {}:\n{e}", path.display()))
}

/// The spec's `[keypoints]` section.
pub(crate) fn keypoints_section(spec: &TaskSpec) -> anyhow::Result<&KeypointsSection> {
    spec.keypoints.as_ref().with_context(|| {
        format!(
            "{} has no [keypoints] section (proposer, count, mask): add one, e.g.\n\
             [keypoints]\nproposer = \"kmeans\"\ncount = 20\n\
             mask = {{ source = \"sim-segmentation\", objects = [\"cup\"] }}",
            spec.path().display()
        )
    })
}

/// The feature extractor of the spec's `[features]`.
pub(crate) fn extractor(
    spec: &TaskSpec,
    registry: &Registry,
) -> anyhow::Result<Box<dyn FeatureExtractor>> {
    let features = spec.features.as_ref().with_context(|| {
        format!(
            "{} has no [features] section: add one, e.g.\n[features]\nplugin = \"dinov2\"\n\
             params = {{ weights = \"dinov2-small\", resolution = 224 }}",
            spec.path().display()
        )
    })?;
    let name = spec.plugin_name(&features.plugin);
    registry
        .create::<kind::Features>(&name, &features.params)
        .with_context(|| format!("cannot create the feature extractor `{name}` ([features])"))
}

/// The reference file given, else `DIR/reference.safetensors` of the dataset, else
/// `runs/<task>/reference.safetensors`.
pub(crate) fn reference_path(
    spec: &TaskSpec,
    given: Option<&Path>,
    dataset: Option<&Path>,
) -> PathBuf {
    if let Some(p) = given {
        return p.to_path_buf();
    }
    if let Some(d) = dataset {
        let beside = d.join(REFERENCE_FILE);
        if beside.exists() {
            return beside;
        }
    }
    run_dir(spec).join(REFERENCE_FILE)
}

/// Loads the reference at `path` and checks it was made with `extractor`'s backbone and weights.
pub(crate) fn load_reference(
    path: &Path,
    extractor: &dyn FeatureExtractor,
) -> anyhow::Result<Reference> {
    let reference = Reference::load(path)?;
    reference
        .check_backbone(&extractor.backbone_id())
        .with_context(|| format!("reference {} does not fit [features]", path.display()))?;
    if extractor.feature_dim() != reference.dim() {
        bail!(
            "reference {} has features of dimension {}, the backbone gives {}",
            path.display(),
            reference.dim(),
            extractor.feature_dim()
        );
    }
    Ok(reference)
}

/// Seconds per frame from `[task] control_hz`.
pub(crate) fn dt(spec: &TaskSpec) -> f64 {
    1.0 / spec.task.control_hz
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
pub(crate) fn read_rgb_png(path: &Path) -> anyhow::Result<RgbImage> {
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
        intrinsics,
        extrinsics,
        stamp: 0.0,
    })
}

/// A fresh render of the spec's scene (robot at home) for the episode with `seed`.
pub(crate) fn render(
    spec: &TaskSpec,
    registry: &Registry,
    seed: u64,
) -> anyhow::Result<CameraFrame> {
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

/// Builds the reference: `skil reference`.
pub fn run(args: &Args, registry: &Registry) -> anyhow::Result<ExitCode> {
    let spec = load_spec(&args.spec, registry)?;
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
        super::outputs::refuse_existing(&[file.clone(), png.clone()], "--overwrite to replace it")?;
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
            eprintln!(
                "note: [keypoints.reference] names a dataset episode but no --dataset was given; \
                 using a fresh simulator render (seed {seed})"
            );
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

    println!("reference of {} from the {source}", spec.task.name);
    println!(
        "  image      {w}×{h}, sha256 {}",
        &reference.image_hash()[..16]
    );
    println!("  mask       `{mask_name}`: {selected} pixels");
    println!(
        "  backbone   {} (weights sha256 {}), {}×{} patches × {}",
        backbone.model,
        &backbone.weights[..backbone.weights.len().min(16)],
        features.grid_h(),
        features.grid_w(),
        features.dim()
    );
    println!(
        "  keypoints  N = {} by `{proposer_name}` (seed {})",
        reference.count(),
        spec.task.seed
    );
    println!(
        "  time       image {:.0} ms, mask {:.0} ms, features {:.0} ms, proposals {:.0} ms",
        t_image.as_secs_f64() * 1e3,
        t_mask.as_secs_f64() * 1e3,
        t_features.as_secs_f64() * 1e3,
        t_propose.as_secs_f64() * 1e3
    );
    println!("wrote {}", file.display());
    println!("wrote {}", png.display());
    Ok(ExitCode::SUCCESS)
}
