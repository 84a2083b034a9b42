//! Arguments shared by the simulator commands.

use skil_core::plugin::Split;
use skil_sim::Embodiment;

/// `--split train|test`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum SplitArg {
    /// The task's training instances.
    Train,
    /// The unseen test instances.
    Test,
}

impl From<SplitArg> for Split {
    fn from(s: SplitArg) -> Self {
        match s {
            SplitArg::Train => Split::Train,
            SplitArg::Test => Split::Test,
        }
    }
}

/// `--embodiment`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum EmbodimentArg {
    /// The spec's robot.
    Robot,
    /// A human hand in place of the robot.
    Human,
}

impl From<EmbodimentArg> for Embodiment {
    fn from(e: EmbodimentArg) -> Self {
        match e {
            EmbodimentArg::Robot => Embodiment::Robot,
            EmbodimentArg::Human => Embodiment::Human,
        }
    }
}
