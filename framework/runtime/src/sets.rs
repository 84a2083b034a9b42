//! The seven system sets of a control tick, run in this order.

use bevy_ecs::schedule::{IntoScheduleConfigs, Schedule, SystemSet};

use super::metrics::stamp;

/// One stage of a control tick. [`configure_sets`] chains them in declaration order.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SkilSet {
    /// Read the robot state and capture the camera frame.
    Sense,
    /// Features → keypoints → descriptors.
    Perceive,
    /// Run the policy when the action queue is empty; map the next action to a command.
    Decide,
    /// Safety check of the next command.
    Guard,
    /// Send the guarded command to the robot (HAL).
    Act,
    /// Advance the physics (simulation only).
    Step,
    /// Success predicates and episode bookkeeping.
    Evaluate,
}

impl SkilSet {
    /// Every set in tick order.
    pub const ORDER: [SkilSet; 7] = [
        Self::Sense,
        Self::Perceive,
        Self::Decide,
        Self::Guard,
        Self::Act,
        Self::Step,
        Self::Evaluate,
    ];

    /// Lower-case name used in metrics and reports.
    pub fn name(self) -> &'static str {
        match self {
            Self::Sense => "sense",
            Self::Perceive => "perceive",
            Self::Decide => "decide",
            Self::Guard => "guard",
            Self::Act => "act",
            Self::Step => "step",
            Self::Evaluate => "evaluate",
        }
    }
}

/// The last system of [`SkilSet::Evaluate`]: the task status, the episode's end and the clock's
/// advance. A system that observes a finished tick (a viewer, a logger) runs
/// `.in_set(SkilSet::Evaluate).after(TickBookkeeping)`, where [`crate::Episode::end`] says how the
/// tick ended the episode and [`crate::Clock::tick`] already counts it.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct TickBookkeeping;

/// Chains the seven sets in `schedule` and adds the boundary timestamps that measure each set's
/// latency (see [`super::Metrics`]). Systems of a host added to a set run inside its timing.
pub fn configure_sets(schedule: &mut Schedule) {
    let [a, b, c, d, e, f, g] = SkilSet::ORDER;
    schedule.configure_sets((a, b, c, d, e, f, g).chain());
    // Boundary i runs after set i-1 and before set i; boundary 7 closes the tick.
    schedule.add_systems(stamp::<0>.before(a));
    schedule.add_systems(stamp::<1>.after(a).before(b));
    schedule.add_systems(stamp::<2>.after(b).before(c));
    schedule.add_systems(stamp::<3>.after(c).before(d));
    schedule.add_systems(stamp::<4>.after(d).before(e));
    schedule.add_systems(stamp::<5>.after(e).before(f));
    schedule.add_systems(stamp::<6>.after(f).before(g));
    schedule.add_systems(stamp::<7>.after(g));
}
