//! The safety guard: every command passes through a [`CommandGuard`] before the HAL sees it.
//!
//! [`BasicGuard`] checks what needs no robot model (finite numbers, lengths). [`SafetyGuard`]
//! checks against the robot's URDF model and the scene: workspace box, joint limits, per-tick
//! joint and TCP speed, IK success, and parry3d collision checks of every link along the swept
//! path against the table, the obstacles and the other links. Its [`SafetyConfig`] is plain
//! values, filled from the spec's `[safety]` section.

mod collision;
mod config;
mod from_spec;
mod guard;
mod rejection;

#[cfg(test)]
mod guard_tests;

pub use collision::{CollisionWorld, PairKey, Violation};
pub use config::{Obstacle, SafetyConfig, WorkspaceBox, obstacle_solid};
pub use guard::{GuardStats, MAX_SWEEP_STEPS, SafetyGuard};
pub use rejection::Rejection;

use skil_core::types::{Command, RobotState};

/// The guard's decision about one command.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// The command is safe as it is.
    Accept,
    /// The command was changed to be safe (e.g. a speed limit scaled it down).
    Clamp {
        /// The safe command to execute instead.
        command: Command,
        /// Why it was changed.
        reason: String,
    },
    /// The command is unsafe; the last safe command is held.
    Reject {
        /// Why it was refused.
        reason: Rejection,
    },
}

/// Checks commands before they reach the robot.
pub trait CommandGuard: Send {
    /// Judges `command` given the robot's current `state`.
    fn check(&mut self, state: &RobotState, command: &Command) -> Verdict;
}

/// Rejects commands with non-finite numbers or with a joint-target count that differs from the
/// robot's state.
#[derive(Debug, Clone, Default)]
pub struct BasicGuard;

impl CommandGuard for BasicGuard {
    fn check(&mut self, state: &RobotState, command: &Command) -> Verdict {
        if !command.is_finite() {
            return Verdict::Reject {
                reason: Rejection::NonFinite,
            };
        }
        if command.joint_targets.len() != state.joint_positions.len() {
            return Verdict::Reject {
                reason: Rejection::JointCount {
                    got: command.joint_targets.len(),
                    expected: state.joint_positions.len(),
                },
            };
        }
        Verdict::Accept
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn basic_guard_rejects_nan_and_wrong_length() {
        let state = RobotState::zeros(3);
        let mut g = BasicGuard;
        assert_eq!(g.check(&state, &Command::hold(&state)), Verdict::Accept);
        let mut nan = Command::hold(&state);
        nan.joint_targets[0] = f64::NAN;
        assert_eq!(
            g.check(&state, &nan),
            Verdict::Reject {
                reason: Rejection::NonFinite
            }
        );
        let mut short = Command::hold(&state);
        short.joint_targets.pop();
        let Verdict::Reject { reason } = g.check(&state, &short) else {
            panic!("short command accepted")
        };
        assert_eq!(
            reason,
            Rejection::JointCount {
                got: 2,
                expected: 3
            }
        );
        assert_eq!(
            reason.to_string(),
            "command has 2 joint targets, the robot has 3 joints"
        );
    }
}
