//! One module per subcommand.

pub mod bench;
pub mod collect;
pub mod compare;
pub mod completions;
pub mod dataset;
pub mod describe;
pub mod eval;
pub mod keypoints;
pub mod plugins;
pub mod reference;
pub mod render;
pub mod replay;
pub mod rerun_args;
pub mod robot;
pub mod run;
pub mod serve;
mod sim_args;
pub mod spec_args;
pub mod sweep;
pub mod tasks;
pub mod track;
pub mod train;
pub mod validate;
pub mod weights;

/// Writes a report as Markdown at `md_path` and as JSON beside it (`.json`), creating the
/// folder; the Markdown is returned for printing.
pub(crate) fn write_report(
    md_path: &std::path::Path,
    markdown: String,
    json: String,
) -> anyhow::Result<String> {
    use anyhow::Context;
    if let Some(dir) = md_path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    for (path, text) in [
        (md_path.to_path_buf(), markdown.as_str()),
        (md_path.with_extension("json"), json.as_str()),
    ] {
        std::fs::write(&path, text).with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(markdown)
}
