//! Result files a command would replace: every command that writes results refuses to replace
//! existing ones unless told to (`--overwrite`, or `--resume` where a run can continue), as
//! `skil collect` does for a non-empty dataset folder. Charts are written here too, atomically.

use std::path::{Path, PathBuf};

/// Fails naming the first of `files` that exists and how to go on: `options` lists the flags
/// that allow it (e.g. "--overwrite to replace it").
pub fn refuse_existing(files: &[PathBuf], options: &str) -> anyhow::Result<()> {
    match files.iter().find(|f| f.exists()) {
        None => Ok(()),
        Some(file) => anyhow::bail!(
            "{} exists and would be replaced: pass {options}, or choose another output",
            file.display()
        ),
    }
}

/// Removes those of `files` that exist (what `--overwrite` replaces), so that a run killed
/// before writing its own never leaves the previous run's files beside it.
pub fn remove_existing(files: &[PathBuf]) -> anyhow::Result<()> {
    for f in files.iter().filter(|f| f.exists()) {
        std::fs::remove_file(f).map_err(|e| anyhow::anyhow!("removing {}: {e}", f.display()))?;
    }
    Ok(())
}

/// Draws `chart` on a canvas of `size` into `path` (SVG or PNG by its extension), atomically;
/// `what` names the chart in errors.
pub fn write_chart(
    chart: &impl skil_plot::Chart,
    size: (u32, u32),
    path: &Path,
    what: &str,
) -> anyhow::Result<()> {
    let bytes = skil_plot::render_for(chart, path, size)
        .map_err(|e| anyhow::anyhow!("{what} {}: {e}", path.display()))?;
    skil_dataset::write_atomic(path, &bytes)?;
    Ok(())
}
