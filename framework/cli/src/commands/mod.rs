//! One module per subcommand.

pub mod plugins;
pub mod robot;
pub mod validate;
