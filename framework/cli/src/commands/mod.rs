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
