//! Writes the first frame (RGB, depth colour map, segmentation) of each in-tree simulated task
//! as PNGs into a folder, e.g. to refresh the pictures under `docs/`:
//!
//! `cargo run -p skil-sim --example dump_first_frames -- <dir>`

use std::path::{Path, PathBuf};

use skil_core::plugin::{Environment, EpisodeSetup, Split};
use skil_core::spec::TaskSpec;
use skil_sim::SimEnvironment;
use skil_sim::camera::{depth_colour_map, save_png, segmentation_colour_map};

const TASKS: [&str; 5] = [
    "real/pick_mouse.toml",
    "real/grasp_cup_handle.toml",
    "real/grasp_cup_wall.toml",
    "metaworld/button_press.toml",
    "dexart/laptop.toml",
];

fn main() -> Result<(), String> {
    let Some(dir) = std::env::args_os().nth(1).map(PathBuf::from) else {
        return Err("usage: dump_first_frames <output dir>".into());
    };
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let tasks = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tasks");
    for rel in TASKS {
        let spec = TaskSpec::load(&tasks.join(rel)).map_err(|e| format!("{rel}: {e}"))?;
        let mut env = SimEnvironment::from_spec(&spec).map_err(|e| format!("{rel}: {e}"))?;
        let setup = EpisodeSetup {
            seed: 0,
            split: Split::Train,
            situation: 0,
            instance: None,
        };
        env.reset(&setup).map_err(|e| format!("{rel}: {e}"))?;
        let f = env.render().map_err(|e| format!("{rel}: {e}"))?;
        let stem = Path::new(rel)
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_else(|| rel.into());
        let segmentation = f
            .segmentation
            .as_ref()
            .ok_or_else(|| format!("{rel}: the frame has no segmentation"))?;
        let write = |image: &skil_core::types::RgbImage, what: &str| {
            let path = dir.join(format!("{stem}_{what}.png"));
            save_png(image, &path).map_err(|e| format!("{}: {e}", path.display()))?;
            println!("{}", path.display());
            Ok::<(), String>(())
        };
        write(&f.rgb, "rgb")?;
        write(&depth_colour_map(&f.depth), "depth")?;
        write(&segmentation_colour_map(segmentation), "seg")?;
    }
    Ok(())
}
