//! `skil render SPEC --seed S`: the camera's first frame as PNGs (and `--episode`: a GIF of an
//! expert episode), to look at a task before training on it.

use std::path::PathBuf;
use std::process::ExitCode;

use super::sim_args::{EmbodimentArg, SplitArg};
use anyhow::Context;
use skil_core::plugin::EpisodeSetup;
use skil_core::types::RgbImage;
use skil_pipeline::overlay::write_gif;
use skil_pipeline::{Pipeline, load_spec};
use skil_sim::camera::{depth_colour_map, save_png, segmentation_colour_map};
use skil_sim::{SimRun, run_expert_episode_with};

/// Arguments of `skil render`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Task spec (TOML).
    #[arg(value_name = "SPEC")]
    spec: PathBuf,
    /// Episode seed (object poses, instances, colours).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Object instances.
    #[arg(long, value_enum, default_value_t = SplitArg::Train)]
    split: SplitArg,
    /// The paper's situation 0–3.
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u8).range(0..=3))]
    situation: u8,
    /// Also write `episode.gif`: the expert's episode from this seed.
    #[arg(long)]
    episode: bool,
    /// Who performs the task: the spec's robot, or a human hand (as `skil collect`).
    #[arg(long, value_enum, default_value_t = EmbodimentArg::Robot)]
    embodiment: EmbodimentArg,
    /// Output folder.
    #[arg(long, value_name = "DIR", default_value = "render")]
    out: PathBuf,
    #[command(flatten)]
    pub overrides: super::spec_args::SpecOverrides,
}

/// Writes `rgb.png`, `depth.png` (colour map), `seg.png` and optionally `episode.gif`.
pub fn run(args: &Args, pipeline: &Pipeline) -> anyhow::Result<ExitCode> {
    let registry = pipeline.registry();
    let spec = load_spec(pipeline, &args.spec)?;
    let mut task = SimRun::for_embodiment(&spec, registry, args.embodiment.into())
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let setup = EpisodeSetup {
        seed: args.seed,
        split: args.split.into(),
        situation: args.situation,
        instance: None,
    };
    task.reset(&setup)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let frame = task.render();
    let write = |img: &RgbImage, name: &str| -> anyhow::Result<PathBuf> {
        let p = args.out.join(name);
        save_png(img, &p)?;
        Ok(p)
    };
    let mut written = vec![
        write(&frame.rgb, "rgb.png")?,
        write(&depth_colour_map(&frame.depth), "depth.png")?,
    ];
    if let Some(seg) = &frame.segmentation {
        written.push(write(&segmentation_colour_map(seg), "seg.png")?);
    }
    if args.episode {
        // The expert's episode through the runtime: each tick's frame is the state before its
        // action; the last frame shows where the episode ended.
        let mut frames = Vec::new();
        let ep = run_expert_episode_with(&mut task, &setup, false, |rt| {
            if let Some(f) = rt.latest_frame() {
                frames.push(f.rgb.clone());
            }
        })?;
        frames.push(task.render().rgb);
        let outcome = if ep.success {
            "success".to_string()
        } else {
            ep.failure.unwrap_or_default()
        };
        let gif = args.out.join("episode.gif");
        write_gif(&frames, task.dt(), &gif)?;
        println!("expert episode: {} frames, {outcome}", frames.len());
        written.push(gif);
    }
    for p in written {
        println!("wrote {}", p.display());
    }
    Ok(ExitCode::SUCCESS)
}
