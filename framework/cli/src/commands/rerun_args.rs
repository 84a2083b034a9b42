//! `--rerun FILE.rrd` and `--rerun-connect ADDR`, shared by the commands that can record a run
//! for the rerun viewer.

use std::path::PathBuf;

/// Where to send a rerun recording of the command's run.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct RerunArgs {
    /// Record the run for the rerun viewer into FILE.rrd: camera frames with the matched
    /// keypoints and their trails, the 3-D keypoints and the robot's links, commanded and
    /// executed actions, guard verdicts, training curves. Open it with `rerun FILE.rrd`
    /// (needs a skil built with `--features rerun`).
    #[arg(long, value_name = "FILE.rrd", conflicts_with = "rerun_connect")]
    pub rerun: Option<PathBuf>,
    /// Stream the same to a running rerun viewer: HOST:PORT (its gRPC port, 9876 by default)
    /// or a rerun+http://HOST:PORT/proxy URL.
    #[arg(long, value_name = "ADDR")]
    pub rerun_connect: Option<String>,
}

impl RerunArgs {
    /// Whether a recording was asked for.
    pub fn wanted(&self) -> bool {
        self.rerun.is_some() || self.rerun_connect.is_some()
    }
}
