//! Scripted experts: the spec's `[[expert.phase]]` program, run one control tick at a time.
//!
//! Each tick the expert looks at the scene (privileged: object frames and contacts, which a
//! policy never sees) and the robot state, and returns a [`TcpTarget`]. The robot plugin turns
//! it into an action of its own action space (`Robot::action_towards`), which then takes the
//! policy's path: action → command → safety guard → HAL. So a demonstration contains only
//! actions a policy could have produced.
//!
//! A phase may move the TCP (`move_to` a pose relative to an object or part frame, or
//! `move_by` an offset), set the gripper, and wait for a condition; it ends when all of them
//! are done. Moves go at `speed` (m/s) along a straight line, and end when the measured TCP is
//! within `tolerance` of the goal.

use crate::spec::{ExpertSection, GripperSpec, PhaseSpec, WaitCondition};
use bevy_ecs::prelude::*;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use skil_core::types::{RobotState, TcpTarget};

use crate::contact::is_held;
use crate::error::{SimError, SimResult};
use crate::style::{HOVER_HEIGHT, MotionStyle};
use crate::view::SceneView;

/// TCP speed of a move without `speed`, m/s.
pub const DEFAULT_SPEED: f64 = 0.25;
/// Position tolerance of a move without `tolerance`, metres.
pub const DEFAULT_TOLERANCE: f64 = 0.01;
/// The TCP's largest acceleration, m/s²: moves start and stop smoothly, so a held object is not
/// jerked out of the fingers.
pub const ACCELERATION: f64 = 0.5;
/// How fast the expert turns the TCP, rad/s.
const TURN_SPEED: f64 = 1.5;
/// Orientation error that ends a move, radians.
const TURN_TOLERANCE: f64 = 0.05;
/// Extra time a move may take beyond its straight-line duration, seconds.
const MOVE_SLACK: f64 = 3.0;
/// Ticks a gripper-only phase waits at least, and at most in seconds, for the fingers to stop.
const GRIPPER_MIN_TICKS: u32 = 3;
const GRIPPER_MAX_SECONDS: f64 = 1.5;
/// Finger motion below which the gripper counts as stopped, metres per tick.
const GRIPPER_STILL: f64 = 2e-4;
/// Body speed below which an object counts as settled, m/s.
const SETTLED_SPEED: f64 = 5e-3;

/// Where the expert stands after a tick.
#[derive(Debug, Clone, PartialEq)]
pub enum ExpertStatus {
    /// Working on phase `index`.
    Running {
        /// Phase index.
        index: usize,
    },
    /// Every phase is done.
    Done,
    /// A phase could not be completed; the reason names it.
    Failed(String),
}

/// The output of one tick.
#[derive(Debug, Clone, PartialEq)]
pub struct ExpertStep {
    /// Where the TCP should go this tick.
    pub target: TcpTarget,
    /// Progress.
    pub status: ExpertStatus,
}

/// A running expert program.
#[derive(Debug, Clone)]
pub struct Expert {
    phases: Vec<PhaseSpec>,
    dt: f64,
    index: usize,
    ticks: u32,
    /// Ticks since the phase's move (if any) reached its goal.
    settled_ticks: u32,
    /// Ticks the current move may take, fixed when it starts.
    move_budget: Option<u32>,
    grip: f64,
    /// The commanded TCP pose, moving towards the phase goal.
    command: Option<Isometry3<f64>>,
    /// The commanded TCP velocity, m/s.
    velocity: Vector3<f64>,
    /// The measured TCP position of this tick.
    measured: Option<Vector3<f64>>,
    /// The orientation the TCP starts episodes at (moves keep its tilt, frames set its yaw).
    home_rotation: Option<UnitQuaternion<f64>>,
    /// The goal of a `move_by` phase, fixed at the phase's start.
    move_by_goal: Option<Isometry3<f64>>,
    last_width: Option<f64>,
    failure: Option<String>,
    /// How the demonstrator moves (the robot's: the phases as written).
    style: MotionStyle,
    /// Ticks left of the pause after the last completed phase.
    pause_left: u32,
}

impl Expert {
    /// The expert of a spec's `[expert]`, ticking every `dt` seconds.
    pub fn new(section: &ExpertSection, dt: f64) -> Self {
        Self {
            phases: section.phase.clone(),
            dt,
            index: 0,
            ticks: 0,
            settled_ticks: 0,
            move_budget: None,
            grip: 0.0,
            command: None,
            velocity: Vector3::zeros(),
            measured: None,
            home_rotation: None,
            move_by_goal: None,
            last_width: None,
            failure: None,
            style: MotionStyle::default(),
            pause_left: 0,
        }
    }

    /// Performs the program in `style` from now on (until [`Expert::reset`]).
    pub fn set_style(&mut self, style: MotionStyle) {
        self.style = style;
    }

    /// The style in use.
    pub fn style(&self) -> &MotionStyle {
        &self.style
    }

    /// Back to the first phase for a new episode.
    pub fn reset(&mut self) {
        *self = Self::new(
            &ExpertSection {
                phase: std::mem::take(&mut self.phases),
                noise: None,
            },
            self.dt,
        );
    }

    /// The phases.
    pub fn phases(&self) -> &[PhaseSpec] {
        &self.phases
    }

    /// One tick: the TCP target from the scene in `world` and the robot's `state`.
    pub fn step(&mut self, world: &World, state: &RobotState) -> ExpertStep {
        let command = *self.command.get_or_insert(state.ee_pose);
        self.measured = Some(state.ee_pose.translation.vector);
        self.home_rotation.get_or_insert(state.ee_pose.rotation);
        if let Some(reason) = &self.failure {
            return self.output(command, ExpertStatus::Failed(reason.clone()));
        }
        loop {
            if self.pause_left > 0 {
                self.pause_left -= 1;
                let c = self.command.unwrap_or(command);
                return self.output(c, ExpertStatus::Running { index: self.index });
            }
            if self.index >= self.phases.len() {
                let c = self.command.unwrap_or(command);
                return self.output(c, ExpertStatus::Done);
            }
            match self.tick_phase(world, state) {
                Ok(true) => {
                    self.pause_left = self.style.pause_after(self.index);
                    self.index += 1;
                    self.ticks = 0;
                    self.settled_ticks = 0;
                    self.move_budget = None;
                    self.move_by_goal = None;
                    // The next phase starts in this same tick.
                }
                Ok(false) => {
                    let c = self.command.unwrap_or(command);
                    return self.output(c, ExpertStatus::Running { index: self.index });
                }
                Err(reason) => {
                    self.failure = Some(reason.clone());
                    let c = self.command.unwrap_or(command);
                    return self.output(c, ExpertStatus::Failed(reason));
                }
            }
        }
    }

    fn output(&self, pose: Isometry3<f64>, status: ExpertStatus) -> ExpertStep {
        ExpertStep {
            target: TcpTarget {
                pose,
                grip: self.grip,
            },
            status,
        }
    }

    /// Advances the current phase by one tick; `Ok(true)` when it is complete.
    fn tick_phase(&mut self, world: &World, state: &RobotState) -> Result<bool, String> {
        let phase = self.phases[self.index].clone();
        let name = &phase.name;
        let first = self.ticks == 0;
        self.ticks += 1;
        if let Some(g) = phase.gripper {
            self.grip = match g {
                GripperSpec::Open => 0.0,
                GripperSpec::Close => 1.0,
            };
        }
        // 1. The move.
        let goal = self
            .goal(world, &phase, first)
            .map_err(|e| format!("phase `{name}`: {e}"))?;
        let mut moved = true;
        if let Some(goal) = goal {
            let speed = phase.speed.unwrap_or(DEFAULT_SPEED) * self.style.speed_scale;
            let tolerance = phase.tolerance.unwrap_or(DEFAULT_TOLERANCE);
            let command = self.command.unwrap_or(state.ee_pose);
            let (next, velocity) = step_towards(
                &command,
                &goal,
                &self.velocity,
                speed,
                ACCELERATION,
                TURN_SPEED * self.dt,
                self.dt,
            );
            self.command = Some(next);
            self.velocity = velocity;
            let error = (state.ee_pose.translation.vector - goal.translation.vector).norm();
            let turn = state.ee_pose.rotation.angle_to(&goal.rotation);
            moved = next == goal && error <= tolerance && turn <= TURN_TOLERANCE.max(tolerance);
            if !moved {
                let distance = (command.translation.vector - goal.translation.vector).norm();
                let allowed = *self.move_budget.get_or_insert(
                    (((distance / speed + MOVE_SLACK) / self.dt).ceil() as u32).max(10),
                );
                if self.ticks > allowed {
                    return Err(format!(
                        "phase `{name}`: the TCP did not reach its target {:?} within {} ticks \
                         (still {error:.3} m and {turn:.2} rad away; the target may be \
                         unreachable or outside the safety workspace)",
                        goal.translation.vector.as_slice(),
                        self.ticks
                    ));
                }
            }
        }
        if !moved {
            return Ok(false);
        }
        self.settled_ticks += 1;
        // 2. The wait, counted from when the move is done.
        if let Some(wait) = &phase.wait {
            let object = wait.object.as_deref().unwrap_or("");
            let done = match wait.until {
                WaitCondition::Steps => self.settled_ticks >= wait.timeout_steps,
                // Held, and the fingers have stopped closing: the grip force is established.
                WaitCondition::Grasped => {
                    let still = self.gripper_still(state);
                    is_held(world, object).map_err(|e| e.to_string())? && still
                }
                WaitCondition::Released => !is_held(world, object).map_err(|e| e.to_string())?,
                WaitCondition::Settled => settled(world).map_err(|e| e.to_string())?,
            };
            if done {
                return Ok(true);
            }
            if self.settled_ticks >= wait.timeout_steps {
                return Err(format!(
                    "phase `{name}`: waited {} ticks and `{}` is still not {}",
                    wait.timeout_steps,
                    if object.is_empty() {
                        "the scene"
                    } else {
                        object
                    },
                    match wait.until {
                        WaitCondition::Grasped => "grasped",
                        WaitCondition::Released => "released",
                        WaitCondition::Settled => "at rest",
                        WaitCondition::Steps => "done",
                    }
                ));
            }
            return Ok(false);
        }
        // 3. A gripper change without a wait: until the fingers stop.
        if phase.gripper.is_some() && goal.is_none() {
            let still = self.gripper_still(state);
            let timeout = (GRIPPER_MAX_SECONDS / self.dt).ceil() as u32;
            return Ok(
                (still && self.settled_ticks >= GRIPPER_MIN_TICKS) || self.settled_ticks >= timeout
            );
        }
        Ok(true)
    }

    /// Whether the gripper opening (or the first hand joint) moved less than [`GRIPPER_STILL`]
    /// since the last call.
    fn gripper_still(&mut self, state: &RobotState) -> bool {
        let width = state
            .gripper_width
            .or_else(|| state.hand_joints.first().copied());
        let still = match (width, self.last_width) {
            (Some(w), Some(l)) => (w - l).abs() < GRIPPER_STILL,
            (None, _) => true,
            _ => false,
        };
        self.last_width = width;
        still
    }

    /// The phase's TCP goal, `None` for phases that do not move.
    fn goal(
        &mut self,
        world: &World,
        phase: &PhaseSpec,
        first: bool,
    ) -> SimResult<Option<Isometry3<f64>>> {
        if let Some(m) = &phase.move_to {
            let view = SceneView::new(world);
            let frame = view.frame_pose(&m.frame)?;
            let offset = Vector3::from(m.offset);
            let mut position = if m.offset_in_base {
                Point3::from(frame.translation.vector + offset)
            } else {
                frame * Point3::from(offset)
            };
            if let (Some(carried), Some(tcp)) = (&m.carried, self.measured) {
                // Keep the carried frame where it hangs from the TCP now.
                position += tcp - view.frame_pose(carried)?.translation.vector;
            }
            // With the gripper open the TCP turns to the frame's yaw (to grasp a part across);
            // with it closed it keeps its orientation, so a held object is not spun.
            let rotation = match (self.grip > 0.5, self.command) {
                (true, Some(c)) => c.rotation,
                _ => {
                    let home = self.home_rotation.unwrap_or_else(UnitQuaternion::identity);
                    let yaw = wrap_half_turn(yaw_of(&frame.rotation) + m.yaw_deg.to_radians());
                    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw) * home
                }
            };
            // A hover before an approach, taken with the hand open: where the style comes from.
            if self.grip <= 0.5 && m.carried.is_none() && m.offset[2] >= HOVER_HEIGHT {
                position += rotation * Vector3::x() * self.style.approach_side
                    + Vector3::z() * self.style.approach_up;
            }
            return Ok(Some(Isometry3::from_parts(
                Translation3::from(position.coords),
                rotation,
            )));
        }
        if let Some(offset) = phase.move_by {
            if first || self.move_by_goal.is_none() {
                let from = self.command.ok_or_else(|| {
                    SimError::spec("expert", "move_by before the first robot state")
                })?;
                self.move_by_goal = Some(Isometry3::from_parts(
                    Translation3::from(from.translation.vector + Vector3::from(offset)),
                    from.rotation,
                ));
            }
            return Ok(self.move_by_goal);
        }
        Ok(None)
    }
}

/// The rotation about the base z axis of `r`'s x axis.
fn yaw_of(r: &UnitQuaternion<f64>) -> f64 {
    let x = r * Vector3::x();
    x.y.atan2(x.x)
}

/// An angle folded into [−π/2, π/2]: a parallel gripper is symmetric under a half turn, so
/// the expert never turns the wrist further than a quarter turn.
fn wrap_half_turn(a: f64) -> f64 {
    let pi = std::f64::consts::PI;
    let mut a = a.rem_euclid(pi);
    if a > pi / 2.0 {
        a -= pi;
    }
    a
}

/// `from` moved one tick of `dt` towards `to` with a velocity that changes by at most
/// `accel · dt` (up to twice that in the tick that lands on `to`), never exceeds `speed`, and
/// slows down in time to stop at `to`; the rotation
/// turns by at most `turn` radians. Returns the new pose and velocity.
fn step_towards(
    from: &Isometry3<f64>,
    to: &Isometry3<f64>,
    velocity: &Vector3<f64>,
    speed: f64,
    accel: f64,
    turn: f64,
    dt: f64,
) -> (Isometry3<f64>, Vector3<f64>) {
    let d = to.translation.vector - from.translation.vector;
    let n = d.norm();
    // The speed that still stops at the goal when slowing by `accel·dt` per tick (from speed
    // k·a·dt the ticks to rest cover a·dt²·k(k+1)/2), then the acceleration limit.
    let stop_speed = accel * dt * ((0.25 + 2.0 * n / (accel * dt * dt)).sqrt() - 0.5);
    let wanted = if n > 1e-12 {
        d * (speed.min(stop_speed) / n)
    } else {
        Vector3::zeros()
    };
    let change = wanted - velocity;
    let max_change = accel * dt;
    let mut v = if change.norm() > max_change {
        velocity + change * (max_change / change.norm())
    } else {
        wanted
    };
    let mut t = from.translation.vector + v * dt;
    // Close enough to land on the goal this tick (or about to pass it): arrive and stop.
    if n <= (v.norm() * dt).max(accel * dt * dt) || (to.translation.vector - t).dot(&d) <= 0.0 {
        t = to.translation.vector;
        v = Vector3::zeros();
    }
    let angle = from.rotation.angle_to(&to.rotation);
    let r = if angle <= turn {
        to.rotation
    } else {
        from.rotation
            .try_slerp(&to.rotation, turn / angle, 1e-9)
            .unwrap_or(to.rotation)
    };
    (Isometry3::from_parts(Translation3::from(t), r), v)
}

/// Whether every dynamic body of the scene moves slower than [`SETTLED_SPEED`].
fn settled(world: &World) -> SimResult<bool> {
    let Some(physics) = world.get_resource::<crate::physics::Physics>() else {
        return Ok(true);
    };
    Ok(physics
        .0
        .bodies
        .iter()
        .filter(|(_, b)| b.is_dynamic())
        .all(|(_, b)| (b.linvel().length() as f64) < SETTLED_SPEED))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn half_turns_fold_to_a_quarter() {
        let pi = std::f64::consts::PI;
        for (a, want) in [
            (0.0, 0.0),
            (pi, 0.0),
            (0.75 * pi, -0.25 * pi),
            (-0.6 * pi, 0.4 * pi),
        ] {
            assert!((wrap_half_turn(a) - want).abs() < 1e-12, "{a}");
        }
    }

    #[test]
    fn moves_accelerate_cruise_and_stop_on_the_goal() {
        let from = Isometry3::identity();
        let to = Isometry3::from_parts(
            Translation3::new(1.0, 0.0, 0.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 1.0),
        );
        let (dt, speed, accel) = (0.1, 0.25, 0.5);
        let (mut pose, mut v) = (from, Vector3::zeros());
        let mut top = 0.0f64;
        for tick in 0..100 {
            let (p, nv) = step_towards(&pose, &to, &v, speed, accel, 0.2, dt);
            // Arriving off the tick grid may stop from up to two ticks' worth of speed.
            let limit = if p == to { 2.0 } else { 1.0 } * accel * dt;
            assert!(
                (nv - v).norm() <= limit + 1e-9,
                "tick {tick}: jerk {v:?} -> {nv:?} at {:?}",
                p.translation.vector
            );
            assert!(nv.norm() <= speed + 1e-12);
            assert!(p.translation.vector.x <= 1.0 + 1e-12);
            top = top.max(nv.norm());
            (pose, v) = (p, nv);
            if pose == to {
                break;
            }
        }
        assert_eq!(pose, to, "the move ends exactly on the goal");
        assert!((top - speed).abs() < 1e-9, "cruises at the speed limit");
    }
}
