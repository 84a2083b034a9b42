//! One module per subcommand.

pub mod collect;
pub mod describe;
pub mod keypoints;
mod overlay;
pub mod plugins;
pub mod reference;
pub mod render;
pub mod robot;
mod sim_args;
pub mod validate;
pub mod weights;
