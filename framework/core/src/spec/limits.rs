//! The accepted range of every kind of number a task spec holds, in one place.
//!
//! Every float of a spec must first be finite (the loader rejects `nan` and `inf` anywhere in the
//! merged file chain, plugin `params` included); the typed keys must then lie within the limit of
//! their kind below. The limits are generous (a real task sits far inside them) but small enough
//! that a value outside one is a typo or a unit mistake, never an intention: a table 10⁹ m wide
//! or a camera 1 km away would only fail later, in the simulator or the renderer, and further
//! from the key that caused it.
//!
//! | limit | range | keys |
//! |---|---|---|
//! | [`COORDINATE`] | [−100, 100] m | `camera.position`, `camera.look_at`, `camera.pose.position`, `scene.table.position`, `scene.objects[].position.{x,y,z}`, `success.*.part_in_box.{min,max}`, `safety.workspace.{min,max}`, `safety.obstacles[].position` |
//! | [`OFFSET`] | [−10, 10] m | `expert.phase[].move_to.offset`, `expert.phase[].move_by` |
//! | [`SIZE`] | (0, 10] m | `scene.table.size`, `safety.obstacles[].{size,radius,length}`, `success.*.lifted.height` |
//! | [`DISTANCE`] | [0, 10] m (or rad) | `success.*.object_in_region.margin`, `success.*.joint_at_limit.tolerance` |
//! | [`TOLERANCE`] | (0, 1] m | `expert.phase[].tolerance` |
//! | [`EXPERT_NOISE`] | [0, 0.1] m | `expert.noise.position` |
//! | [`SAFETY_MARGIN`] | [0, 1] m | `safety.margin` |
//! | [`YAW_DEG`] | [−360, 360] ° | `scene.objects[].yaw_deg`, `expert.phase[].move_to.yaw_deg` |
//! | [`ANGLE_RAD`] | [−2π, 2π] rad | `safety.obstacles[].rpy` |
//! | [`FIELD_OF_VIEW`] | (0, 180) ° | `camera.fov_y_deg` |
//! | [`FOCAL_LENGTH`] | (0, 10⁵] px | `camera.intrinsics.{fx,fy}` (`cx`, `cy` lie within the image) |
//! | [`CONTROL_RATE`] | (0, 1000] Hz | `task.control_hz` |
//! | [`PHYSICS_STEP`] | (0, 0.1] s | `scene.physics.dt` |
//! | [`TCP_SPEED`] | (0, 10] m/s | `expert.phase[].speed`, `safety.max_ee_speed` |
//! | [`JOINT_SPEED`] | (0, 100] rad/s | `safety.max_joint_speed` |
//! | [`DEPTH_NOISE`] | [0, 1] m | `camera.depth_noise.std` |
//! | [`UNIT_INTERVAL`] | [0, 1] | colours, `camera.depth_noise.dropout`, normalised `joint_above.threshold` |
//! | [`JOINT_VALUE`] | [−100, 100] rad or m | raw `success.*.joint_above.threshold` |
//! | [`LEARNING_RATE`] | (0, 1] | `policy.train.lr` |
//! | [`WEIGHT_DECAY`] | [0, 1] | `policy.train.weight_decay` |
//! | [`VALIDATION_FRACTION`] | [0, 1) | `policy.train.validation_fraction` |
//!
//! `camera.up` and `camera.pose.quaternion` are normalised on use, so they need only be finite
//! and non-zero. Object `params` are ranged by their category (in the simulator), plugin `params`
//! by their plugin.

use std::f64::consts::TAU;
use std::fmt;

/// An interval of accepted values with its unit; each end is open or closed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limit {
    /// Lower end.
    pub min: f64,
    /// Whether `min` itself is refused.
    pub min_open: bool,
    /// Upper end.
    pub max: f64,
    /// Whether `max` itself is refused.
    pub max_open: bool,
    /// Unit shown in messages (empty for plain numbers).
    pub unit: &'static str,
}

impl Limit {
    /// `[min, max]`.
    pub const fn closed(min: f64, max: f64, unit: &'static str) -> Self {
        Self {
            min,
            min_open: false,
            max,
            max_open: false,
            unit,
        }
    }

    /// `(min, max]`: for quantities that must be strictly positive.
    pub const fn above(min: f64, max: f64, unit: &'static str) -> Self {
        Self {
            min,
            min_open: true,
            max,
            max_open: false,
            unit,
        }
    }

    /// The same interval with `max` refused.
    pub const fn below_max(self) -> Self {
        Self {
            max_open: true,
            ..self
        }
    }

    /// Whether `x` lies in the interval (never for NaN).
    pub fn contains(&self, x: f64) -> bool {
        let lo = if self.min_open {
            x > self.min
        } else {
            x >= self.min
        };
        let hi = if self.max_open {
            x < self.max
        } else {
            x <= self.max
        };
        lo && hi
    }
}

impl fmt::Display for Limit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}{}, {}{}",
            if self.min_open { '(' } else { '[' },
            self.min,
            self.max,
            if self.max_open { ')' } else { ']' }
        )?;
        if !self.unit.is_empty() {
            write!(f, " {}", self.unit)?;
        }
        Ok(())
    }
}

/// A point of the robot base frame, per axis: a tabletop scene spans about a metre.
pub const COORDINATE: Limit = Limit::closed(-100.0, 100.0, "m");
/// A displacement the expert asks for, per axis.
pub const OFFSET: Limit = Limit::closed(-10.0, 10.0, "m");
/// An extent, radius or height.
pub const SIZE: Limit = Limit::above(0.0, 10.0, "m");
/// A margin or closeness (metres, or radians for revolute joints).
pub const DISTANCE: Limit = Limit::closed(0.0, 10.0, "m");
/// How close a move must come to its target.
pub const TOLERANCE: Limit = Limit::above(0.0, 1.0, "m");
/// The clearance the safety guard keeps.
pub const SAFETY_MARGIN: Limit = Limit::closed(0.0, 1.0, "m");
/// A yaw angle.
pub const YAW_DEG: Limit = Limit::closed(-360.0, 360.0, "degrees");
/// A roll, pitch or yaw angle.
pub const ANGLE_RAD: Limit = Limit::closed(-TAU, TAU, "rad");
/// A vertical field of view.
pub const FIELD_OF_VIEW: Limit = Limit::above(0.0, 180.0, "degrees").below_max();
/// A focal length.
pub const FOCAL_LENGTH: Limit = Limit::above(0.0, 1e5, "px");
/// The control loop's rate (real arms run at most 1 kHz).
pub const CONTROL_RATE: Limit = Limit::above(0.0, 1000.0, "Hz");
/// The physics time step.
pub const PHYSICS_STEP: Limit = Limit::above(0.0, 0.1, "s");
/// A tool-centre-point speed.
pub const TCP_SPEED: Limit = Limit::above(0.0, 10.0, "m/s");
/// A joint speed.
pub const JOINT_SPEED: Limit = Limit::above(0.0, 100.0, "rad/s");
/// The standard deviation of the noise a scripted expert injects into its TCP targets: beyond a
/// few centimetres the demonstrations show the noise more than the task.
pub const EXPERT_NOISE: Limit = Limit::closed(0.0, 0.1, "m");
/// The standard deviation of depth noise.
pub const DEPTH_NOISE: Limit = Limit::closed(0.0, 1.0, "m");
/// A fraction or colour component.
pub const UNIT_INTERVAL: Limit = Limit::closed(0.0, 1.0, "");
/// A joint position.
pub const JOINT_VALUE: Limit = Limit::closed(-100.0, 100.0, "rad or m");
/// The optimiser's peak learning rate.
pub const LEARNING_RATE: Limit = Limit::above(0.0, 1.0, "");
/// AdamW's weight decay.
pub const WEIGHT_DECAY: Limit = Limit::closed(0.0, 1.0, "");
/// The fraction of episodes held out (all of them would leave nothing to train on).
pub const VALIDATION_FRACTION: Limit = Limit::closed(0.0, 1.0, "").below_max();

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ends_open_and_closed() {
        assert!(SIZE.contains(10.0) && !SIZE.contains(0.0) && !SIZE.contains(10.1));
        assert!(FIELD_OF_VIEW.contains(179.9) && !FIELD_OF_VIEW.contains(180.0));
        assert!(!COORDINATE.contains(f64::NAN) && !COORDINATE.contains(f64::INFINITY));
        assert_eq!(SIZE.to_string(), "(0, 10] m");
        assert_eq!(VALIDATION_FRACTION.to_string(), "[0, 1)");
    }
}
