//! `skil keypoints SPEC --dataset DIR --episode E`: matches the reference keypoints on every frame
//! of an episode and draws them with their trails (the paper's keypoint-movement figure), as a
//! GIF and a PNG strip of about eight frames, so a user sees whether matching holds before
//! training. With `--accuracy` it instead measures every matched keypoint of the dataset against
//! its ground-truth track (a simulated dataset) and writes `DIR/keypoints/accuracy.{md,json}`.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use indicatif::ProgressBar;
use skil_core::types::Pixel;
use skil_dataset::Dataset;
use skil_keypoints::Matcher;
use skil_pipeline::spec::{dt, extractor, load_reference, load_spec, reference_path};
use skil_pipeline::{AccuracyOptions, Pipeline, keypoint_accuracy, overlay};

/// Frames in the PNG strip.
const STRIP_FRAMES: usize = 8;

/// Frames of history each trail shows.
const TRAIL: usize = 20;

/// Two corners of the box that holds the middle 90 % of the matched pixels' columns and rows, so
/// a few far-off matches (e.g. while the gripper hides the object) do not widen the zoom.
fn robust_box(matched: &[Vec<Pixel>]) -> Vec<Pixel> {
    let mut us: Vec<u32> = matched.iter().flatten().map(|p| p.u).collect();
    let mut vs: Vec<u32> = matched.iter().flatten().map(|p| p.v).collect();
    if us.is_empty() {
        return Vec::new();
    }
    us.sort_unstable();
    vs.sort_unstable();
    let q = |v: &[u32], f: f64| v[((v.len() - 1) as f64 * f).round() as usize];
    vec![
        Pixel::new(q(&us, 0.05), q(&vs, 0.05)),
        Pixel::new(q(&us, 0.95), q(&vs, 0.95)),
    ]
}

/// Arguments of `skil keypoints`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Task spec (TOML) with `[features]`.
    #[arg(value_name = "SPEC")]
    pub spec: PathBuf,
    /// The dataset.
    #[arg(long, value_name = "DIR")]
    dataset: PathBuf,
    /// The episode to draw.
    #[arg(long, value_name = "E", default_value_t = 0)]
    episode: usize,
    /// The reference (default: `DIR/reference.safetensors`, else
    /// `runs/<task>/reference.safetensors`).
    #[arg(long, value_name = "FILE")]
    reference: Option<PathBuf>,
    /// The GIF to write (default `DIR/keypoints/episode_EEEEE.gif`); the strip goes beside it
    /// with the extension `.png` (given `X.png`, the GIF is `X.gif`).
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// Measure the matched keypoints of every episode against their ground-truth tracks (a
    /// dataset the simulator recorded, a reference made on it) instead of drawing one episode;
    /// writes `DIR/keypoints/accuracy.md`, `.json` and `.svg` (or `--out X.md`, …).
    #[arg(long, conflicts_with_all = ["episode", "rerun", "rerun_connect"])]
    accuracy: bool,
    #[command(flatten)]
    pub overrides: super::spec_args::SpecOverrides,
    #[command(flatten)]
    pub rerun: super::rerun_args::RerunArgs,
}

/// `skil keypoints --accuracy`.
fn accuracy(args: &Args, pipeline: &Pipeline) -> anyhow::Result<ExitCode> {
    let report = keypoint_accuracy(
        pipeline,
        &AccuracyOptions {
            spec: args.spec.clone(),
            dataset: args.dataset.clone(),
            reference: args.reference.clone(),
        },
    )?;
    let md_path = args
        .out
        .clone()
        .unwrap_or_else(|| args.dataset.join("keypoints/accuracy.md"));
    let md = super::write_report(&md_path, report.markdown(), report.json()?)?;
    report.write_plot(&md_path.with_extension("svg"))?;
    println!("{md}\nwrote {} (and .json, .svg)", md_path.display());
    Ok(ExitCode::SUCCESS)
}

/// Progress bar over `n` frames on stderr.
fn progress(n: u64, what: &str) -> ProgressBar {
    let bar = crate::progress::bar(
        n,
        "{msg} [{bar:30}] {pos}/{len} frames, {per_sec}, eta {eta}",
    );
    bar.set_message(what.to_string());
    bar
}

/// Runs `skil keypoints`; with `--rerun`, every frame also goes to the recording with its
/// matched keypoints.
pub fn run(
    args: &Args,
    pipeline: &Pipeline,
    session: Option<&crate::rerun::Session>,
) -> anyhow::Result<ExitCode> {
    if args.accuracy {
        return accuracy(args, pipeline);
    }
    let registry = pipeline.registry();
    let spec = load_spec(pipeline, &args.spec)?;
    let data = Dataset::open(&args.dataset)?;
    let ep = data.load_episode(args.episode)?;
    let mut extractor = extractor(&spec, registry)?;
    let ref_path = reference_path(&spec, args.reference.as_deref(), Some(&args.dataset));
    let reference = load_reference(&spec, &ref_path, extractor.as_ref())?;
    let backbone = extractor.backbone_id();
    let (w, h) = (ep.width(), ep.height());

    let mut recording = session.map(crate::rerun::Session::frames);
    let mut matcher = Matcher::new();
    let mut matched: Vec<Vec<Pixel>> = Vec::with_capacity(ep.frames());
    let bar = progress(ep.frames() as u64, "matching");
    let t0 = Instant::now();
    for t in 0..ep.frames() {
        let frame = data.camera_frame(args.episode, &ep, t, dt(&spec))?;
        let features = extractor
            .extract(&frame.rgb)
            .with_context(|| format!("backbone failed on frame {t}"))?;
        let m = matcher
            .match_features(&features, &backbone, &reference)
            .with_context(|| format!("frame {t}"))?;
        if let Some(r) = recording.as_mut() {
            r.log(args.episode, t, &frame, m.pixels());
        }
        matched.push(m.pixels().to_vec());
        bar.inc(1);
    }
    bar.finish_and_clear();
    let per_frame = t0.elapsed().as_secs_f64() / ep.frames().max(1) as f64;

    let n = matched.len();
    let picks: Vec<usize> = if n <= STRIP_FRAMES {
        (0..n).collect()
    } else {
        (0..STRIP_FRAMES)
            .map(|i| i * (n - 1) / (STRIP_FRAMES - 1))
            .collect()
    };
    // Each frame: the whole image with small keypoints and trails, and a zoom on where the
    // keypoints went over the episode, numbered.
    let full = overlay::View::full(w, h, 448);
    let zoom = overlay::View::around(robust_box(&matched).into_iter(), w, h, 448);
    let mut chosen = Vec::with_capacity(picks.len());
    let drawn = (0..n).map(|t| {
        let (rgb, _, _) = ep.images_at(t);
        let from = (t + 1).saturating_sub(TRAIL);
        let history: Vec<&[Pixel]> = matched[from..=t].iter().map(Vec::as_slice).collect();
        let mut views = Vec::with_capacity(2);
        for (view, numbers) in [(full, false), (zoom, true)] {
            let mut c = overlay::canvas(&rgb, view);
            overlay::trails(&mut c, &history, view);
            overlay::keypoints(&mut c, &matched[t], view, numbers);
            views.push(c);
        }
        if picks.contains(&t) {
            // The strip shows the zooms only.
            let mut z = views[1].clone();
            overlay::text(&mut z, 4, 4, &t.to_string(), 3, [255, 255, 255]);
            chosen.push(z);
        }
        let mut c = overlay::strip(&views, 4);
        overlay::text(&mut c, 4, 4, &t.to_string(), 3, [255, 255, 255]);
        c
    });
    let delay_ms = (1000.0 * dt(&spec)).round().clamp(20.0, 2000.0) as u32;
    let gif = overlay::gif(drawn, delay_ms)?;

    let base = args.out.clone().unwrap_or_else(|| {
        args.dataset
            .join("keypoints")
            .join(format!("episode_{:05}.gif", args.episode))
    });
    let (gif_path, strip_path) = (base.with_extension("gif"), base.with_extension("png"));
    overlay::write_file(&gif_path, &gif)?;
    overlay::write_file(&strip_path, &overlay::png(&overlay::strip(&chosen, 4))?)?;

    // How far each keypoint moved over the episode: a quick read of whether matching holds.
    let travel: Vec<f64> = (0..reference.count())
        .map(|i| {
            matched
                .windows(2)
                .map(|p| {
                    let (a, b) = (p[0][i], p[1][i]);
                    let (du, dv) = (a.u as f64 - b.u as f64, a.v as f64 - b.v as f64);
                    (du * du + dv * dv).sqrt()
                })
                .sum()
        })
        .collect();
    let mean_travel = travel.iter().sum::<f64>() / travel.len().max(1) as f64;
    println!(
        "episode {} of {}: {} frames, N = {} keypoints ({} against {})",
        args.episode,
        args.dataset.display(),
        n,
        reference.count(),
        backbone.model,
        ref_path.display()
    );
    println!(
        "  {:.0} ms per frame (features + matching); mean path length {mean_travel:.1} px",
        per_frame * 1e3
    );
    println!(
        "wrote {} ({} frames, {delay_ms} ms each)",
        gif_path.display(),
        n
    );
    println!("wrote {} (frames {:?})", strip_path.display(), picks);
    Ok(ExitCode::SUCCESS)
}
