//! [`SafetyGuard`]: the URDF- and parry3d-based [`CommandGuard`].
//!
//! Order of the checks, cheapest first: numbers and lengths; joint limits (clamp within a
//! tolerance, reject beyond); IK success (the command's `ee_target` against the FK of its joint
//! targets); per-tick joint speed (unless the joints are an IK fit to a measured TCP) and TCP
//! speed (scale the motion down: clamp); the workspace box and collisions at every sample of the
//! joint-space path (reject).
//!
//! The path is sampled finely enough that no point of any link moves more than a third of the
//! margin between samples (a bound from the joint changes and each joint's lever arm), so a
//! path whose samples all keep the margin keeps at least a third of it everywhere, also between
//! two moving links: an accepted command's swept path does not collide.
//!
//! When the joints are an IK fit to a measured TCP ([`SafetyConfig::joints_fitted`]) only the
//! hand is known: the guard checks the hand's links along the straight line from the measured to
//! the commanded TCP pose, against the table and the obstacles, and leaves out the fitted arm's
//! joint speeds, links and joint path.

use nalgebra::{Isometry3, Vector3};

use skil_core::types::{Command, GripperCommand, RobotState};
use skil_kinematics::{JointKind, JointLimits, RobotModel};

use super::collision::{CollisionWorld, PairKey};
use super::config::SafetyConfig;
use super::{CommandGuard, Rejection, Verdict};

/// Most samples one command's path may need; a longer motion is rejected (it cannot be a single
/// tick of a sane controller, and checking it would blow the guard's time budget).
pub const MAX_SWEEP_STEPS: usize = 4096;

/// Finest sampling resolution (metres of link motion per sample) when the margin is tiny.
const MIN_RESOLUTION: f64 = 1e-3;

/// Counts of the guard's verdicts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct GuardStats {
    /// Commands accepted as they were.
    pub accepted: u64,
    /// Commands changed to be safe.
    pub clamped: u64,
    /// Commands refused.
    pub rejected: u64,
}

/// Checks each command against the robot model and the scene; see the module docs.
#[derive(Debug, Clone)]
pub struct SafetyGuard {
    model: RobotModel,
    config: SafetyConfig,
    world: CollisionWorld,
    limits: Vec<JointLimits>,
    /// Largest change per tick of each joint (full order); infinite for the gripper fingers,
    /// whose speed is the gripper's business.
    step_limits: Vec<f64>,
    /// Upper bound on the speed of any link point per unit speed of each joint (full order).
    lever: Vec<f64>,
    /// Metres of link motion allowed between two samples.
    resolution: f64,
    /// The links whose poses follow from the TCP pose and the fingers alone (below the arm's
    /// last joint): with fitted joints, the only links the guard knows where they are.
    hand: Vec<usize>,
    poses: Vec<Isometry3<f64>>,
    stats: GuardStats,
}

/// For each joint of the full configuration: how fast any point of a link below it can move per
/// unit speed of the joint (1 for prismatic joints; for revolute ones, the longest path from the
/// joint's origin through the joint origins below it to the farthest solid).
fn lever_arms(model: &RobotModel) -> Vec<f64> {
    let tree = model.tree();
    let reach: Vec<f64> = tree
        .links
        .iter()
        .map(|l| l.collisions.iter().map(|c| c.reach()).fold(0.0, f64::max))
        .collect();
    let travel = |j: usize| -> f64 {
        let joint = &tree.joints[j];
        let t = joint.origin.translation.vector.norm();
        match (joint.kind, joint.limits) {
            (JointKind::Prismatic, Some(l)) => t + l.lower.abs().max(l.upper.abs()),
            _ => t,
        }
    };
    model
        .movable_joints()
        .iter()
        .map(|&j| {
            if tree.joints[j].kind == JointKind::Prismatic {
                return 1.0;
            }
            let mut longest: f64 = 0.0;
            for (d, r) in reach.iter().enumerate() {
                let path = tree.joints_to(d);
                let Some(pos) = path.iter().position(|&k| k == j) else {
                    continue;
                };
                let length: f64 = path[pos + 1..].iter().map(|&k| travel(k)).sum();
                longest = longest.max(length + r);
            }
            longest
        })
        .collect()
}

/// The links below the last arm joint on the TCP's chain: their poses follow from the TCP pose
/// and the finger joints alone. Every link when the TCP has no arm joint above it.
fn hand_links(model: &RobotModel) -> Vec<usize> {
    let tree = model.tree();
    let wrist = tree
        .joints_to(model.tcp_index())
        .into_iter()
        .rev()
        .find(|j| model.arm_joints().contains(j));
    (0..tree.links.len())
        .filter(|&l| wrist.is_none_or(|w| tree.is_ancestor(tree.joints[w].child, l)))
        .collect()
}

impl SafetyGuard {
    /// A guard for `model` enforcing `config`; the error names the bad config field.
    pub fn new(model: RobotModel, config: SafetyConfig) -> Result<Self, String> {
        config.validate()?;
        let hand = hand_links(&model);
        // With fitted joints only the hand's links are where the model puts them.
        let mut world = CollisionWorld::of_links(
            &model,
            &config.obstacles,
            config.table_height,
            config.margin,
            |l| !config.joints_fitted || hand.contains(&l),
        );
        for (i, [a, b]) in config.allowed_contacts.iter().enumerate() {
            let find = |name: &str| {
                model.tree().link_index(name).ok_or_else(|| {
                    format!(
                        "safety `allowed_contacts[{i}]`: robot `{}` has no link `{name}`",
                        model.name()
                    )
                })
            };
            world.allow_contact(find(a)?, find(b)?);
        }
        let limits = model.full_limits();
        let fingers: Vec<usize> = model
            .gripper()
            .map(|g| g.joints.clone())
            .unwrap_or_default();
        let step_limits = model
            .movable_joints()
            .iter()
            .zip(&limits)
            .map(|(j, l)| {
                if fingers.contains(j) {
                    return f64::INFINITY;
                }
                let speed = config
                    .max_joint_speed
                    .map_or(l.velocity, |s| s.min(l.velocity));
                speed * config.tick_period
            })
            .collect();
        let lever = lever_arms(&model);
        let resolution = (config.margin / 3.0).max(MIN_RESOLUTION);
        Ok(Self {
            limits,
            step_limits,
            lever,
            resolution,
            hand,
            world,
            config,
            model,
            poses: Vec::new(),
            stats: GuardStats::default(),
        })
    }

    /// The model the guard checks against.
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// The configuration.
    pub fn config(&self) -> &SafetyConfig {
        &self.config
    }

    /// The collision scene (pairs checked, links tested against the table).
    pub fn world(&self) -> &CollisionWorld {
        &self.world
    }

    /// Verdict counts so far.
    pub fn stats(&self) -> GuardStats {
        self.stats
    }

    /// Samples the guard takes along the joint-space path from `from` to `to` (full
    /// configurations).
    /// (Pairs within the margin at `from` can make the actual sweep finer.)
    pub fn sweep_steps(&self, from: &[f64], to: &[f64]) -> usize {
        self.steps_at(from, to, self.resolution)
    }

    fn tcp_path_length(&self, from: &[f64], to: &[f64], steps: usize) -> Result<f64, Rejection> {
        let n = self.model.arm_dof();
        if self.config.joints_fitted {
            // The hand moves along the straight line (see `sweep_hand`).
            let a = self.model.tcp_pose(&from[..n])?.translation.vector;
            let b = self.model.tcp_pose(&to[..n])?.translation.vector;
            return Ok((b - a).norm());
        }
        let mut q = from[..n].to_vec();
        let mut last = self.model.tcp_pose(&q)?;
        let mut length = 0.0;
        for s in 1..=steps {
            let t = s as f64 / steps as f64;
            for (i, x) in q.iter_mut().enumerate() {
                *x = from[i] + t * (to[i] - from[i]);
            }
            let p = self.model.tcp_pose(&q)?;
            length += (p.translation.vector - last.translation.vector).norm();
            last = p;
        }
        Ok(length)
    }

    /// Samples for the path from `from` to `to` at `resolution` metres of link motion per sample.
    fn steps_at(&self, from: &[f64], to: &[f64], resolution: f64) -> usize {
        let motion: f64 = from
            .iter()
            .zip(to)
            .zip(&self.lever)
            .map(|((a, b), l)| (b - a).abs() * l)
            .sum();
        ((motion / resolution).ceil() as usize).max(1)
    }

    /// The pairs within the margin where a motion starts (link poses `poses`), which may stay
    /// there if they come no closer, and the smallest of their distances; a pair already in
    /// contact is refused.
    fn tolerated_at(
        &mut self,
        poses: &[Isometry3<f64>],
    ) -> Result<(Vec<(PairKey, f32)>, f64), Rejection> {
        let tolerated = self.world.within_margin(poses);
        let closest = tolerated
            .iter()
            .map(|(_, d)| f64::from(*d))
            .fold(f64::INFINITY, f64::min);
        if closest <= 0.0 {
            return Err(Rejection::InContact {
                what: self.world.describe(tolerated[0].0),
            });
        }
        Ok((tolerated, closest))
    }

    /// One sample of a path, at `fraction` of it: the TCP at `tcp` in the workspace box, and the
    /// links at `poses` clear of everything but the `tolerated` pairs.
    fn check_sample(
        &mut self,
        tcp: Vector3<f64>,
        poses: &[Isometry3<f64>],
        tolerated: &[(PairKey, f32)],
        fraction: f64,
    ) -> Result<(), Rejection> {
        if let Some(w) = &self.config.workspace
            && !w.contains(&tcp)
        {
            return Err(Rejection::Workspace {
                min: w.min,
                max: w.max,
                at: [tcp.x, tcp.y, tcp.z],
                fraction,
            });
        }
        if let Some(v) = self.world.first_violation_except(poses, tolerated) {
            return Err(Rejection::Collision {
                what: v.what,
                distance: v.distance,
                margin: self.config.margin,
                fraction,
            });
        }
        Ok(())
    }

    /// Checks every sample of the path from `from` to `to` for the workspace box and collisions.
    ///
    /// Pairs already within the margin at `from` may stay there if they do not come closer (a
    /// robot resting near the table can lift off); the path is then sampled finely enough that
    /// such a pair cannot touch between samples either.
    fn sweep(&mut self, from: &[f64], to: &[f64]) -> Result<(), Rejection> {
        if self.config.joints_fitted {
            return self.sweep_hand(from, to);
        }
        let mut poses = std::mem::take(&mut self.poses);
        self.model.link_poses_into(from, &mut poses)?;
        let (tolerated, closest) = match self.tolerated_at(&poses) {
            Ok(t) => t,
            Err(e) => {
                self.poses = poses;
                return Err(e);
            }
        };
        let resolution = self.resolution.min(closest / 3.0);
        let steps = self.steps_at(from, to, resolution);
        if steps > MAX_SWEEP_STEPS {
            self.poses = poses;
            return Err(Rejection::MotionTooLarge {
                steps,
                max: MAX_SWEEP_STEPS,
            });
        }
        let tcp = self.model.tcp_index();
        let mut q = from.to_vec();
        let result = (|| {
            for s in 1..=steps {
                let t = s as f64 / steps as f64;
                for (i, x) in q.iter_mut().enumerate() {
                    *x = from[i] + t * (to[i] - from[i]);
                }
                self.model.link_poses_into(&q, &mut poses)?;
                self.check_sample(poses[tcp].translation.vector, &poses, &tolerated, t)?;
            }
            Ok(())
        })();
        self.poses = poses;
        result
    }

    /// [`Self::sweep`] for fitted joints: only the hand's pose is known, and the environment
    /// moves it from the measured TCP pose towards the commanded one, so the hand's links are
    /// checked along that straight line (positions interpolated, orientations slerped), with the
    /// fingers at their targets from the first sample on. The fitted arm's joint path, which can
    /// swing the fit's elbow anywhere, is not checked.
    fn sweep_hand(&mut self, from: &[f64], to: &[f64]) -> Result<(), Rejection> {
        let tcp = self.model.tcp_index();
        let start = self.model.link_poses(from)?;
        let mut poses = self.model.link_poses(to)?;
        let (tcp0, tcp1) = (start[tcp], poses[tcp]);
        // Each hand link relative to the TCP, where the command puts it.
        let relative: Vec<Isometry3<f64>> = poses.iter().map(|p| tcp1.inverse() * p).collect();
        let (tolerated, closest) = self.tolerated_at(&start)?;
        // Motion bound of any hand point: the TCP's travel, the turn times the hand's reach,
        // and the fingers' travel.
        let tree = self.model.tree();
        let reach = self
            .hand
            .iter()
            .map(|&l| {
                let solid = tree.links[l]
                    .collisions
                    .iter()
                    .map(|c| c.reach())
                    .fold(0.0, f64::max);
                relative[l].translation.vector.norm() + solid
            })
            .fold(0.0, f64::max);
        let fingers: f64 = self.model.gripper().map_or(0.0, |g| {
            let joints = self.model.movable_joints();
            g.joints
                .iter()
                .filter_map(|j| joints.iter().position(|m| m == j))
                .map(|i| (to[i] - from[i]).abs())
                .sum()
        });
        let motion = (tcp1.translation.vector - tcp0.translation.vector).norm()
            + tcp0.rotation.angle_to(&tcp1.rotation) * reach
            + fingers;
        let resolution = self.resolution.min(closest / 3.0);
        let steps = ((motion / resolution).ceil() as usize).max(1);
        if steps > MAX_SWEEP_STEPS {
            return Err(Rejection::MotionTooLarge {
                steps,
                max: MAX_SWEEP_STEPS,
            });
        }
        for s in 1..=steps {
            let t = s as f64 / steps as f64;
            // `None` only for a half turn, whose axis is undefined: no tick turns a hand so far.
            let tcp_t = tcp0
                .try_lerp_slerp(&tcp1, t, 1e-9)
                .ok_or(Rejection::MotionTooLarge {
                    steps,
                    max: MAX_SWEEP_STEPS,
                })?;
            for &l in &self.hand {
                poses[l] = tcp_t * relative[l];
            }
            self.check_sample(tcp_t.translation.vector, &poses, &tolerated, t)?;
        }
        Ok(())
    }

    /// The longest prefix of the motion `from → to` that keeps the margin and the workspace box
    /// ([`SafetyConfig::stop_before_collision`]) and the fraction of the motion it covers. The
    /// arm and hand joints stop part-way, the fingers keep their targets (as a speed limit
    /// scales a motion). `refused` is the sweep's verdict on the whole motion: a collision or a
    /// box exit at some fraction of it; anything else, a prefix too short to move (under 1 %),
    /// or no safe prefix after a few cuts is refused with it.
    fn safe_prefix(
        &mut self,
        from: &[f64],
        to: &[f64],
        fingers: &[bool],
        mut refused: Rejection,
    ) -> Result<(Vec<f64>, f64), Rejection> {
        let mut at = 1.0;
        for _ in 0..8 {
            let fraction = match &refused {
                Rejection::Collision { fraction, .. } | Rejection::Workspace { fraction, .. } => {
                    *fraction
                }
                _ => return Err(refused),
            };
            // The sample that broke the limit lies at `fraction` of the last motion tried; stop
            // a little before it.
            at *= 0.95 * fraction;
            if at < 0.01 {
                return Err(refused);
            }
            let prefix = partial_motion(from, to, fingers, at);
            match self.sweep(from, &prefix) {
                Ok(()) => return Ok((prefix, at)),
                Err(e) => refused = e,
            }
        }
        Err(refused)
    }

    /// The verdict, as `Ok(None)` (accept), `Ok(Some(..))` (clamp) or `Err(reason)` (reject).
    fn judge(
        &mut self,
        state: &RobotState,
        command: &Command,
    ) -> Result<Option<(Command, String)>, Rejection> {
        let m = &self.model;
        if !command.is_finite() {
            return Err(Rejection::NonFinite);
        }
        if command.joint_targets.len() != m.arm_dof() {
            return Err(Rejection::JointCount {
                got: command.joint_targets.len(),
                expected: m.arm_dof(),
            });
        }
        let n_hand = m.hand_joints().len();
        if !command.hand_targets.is_empty() && command.hand_targets.len() != n_hand {
            return Err(Rejection::HandCount {
                got: command.hand_targets.len(),
                expected: n_hand,
            });
        }
        let current = m
            .full_configuration(
                &state.joint_positions,
                state.gripper_width,
                &state.hand_joints,
            )
            .map_err(Rejection::State)?;
        let mut reasons: Vec<String> = Vec::new();
        let tol = self.config.joint_limit_tolerance;
        let width = match (command.gripper, m.gripper()) {
            (None, _) => state.gripper_width,
            (Some(_), None) => {
                return Err(Rejection::NoGripper {
                    robot: m.name().to_string(),
                });
            }
            (Some(GripperCommand::Width(w)), Some(g)) => {
                if w < -tol || w > g.max_width + tol {
                    return Err(Rejection::GripperWidth {
                        width: w,
                        max: g.max_width,
                    });
                }
                Some(w)
            }
            (Some(GripperCommand::Effort(e)), Some(g)) => {
                if !(-1.0..=1.0).contains(&e) {
                    return Err(Rejection::GripperEffort(e));
                }
                Some(g.width_for_effort(e))
            }
        };
        let hand: &[f64] = if command.hand_targets.is_empty() {
            &state.hand_joints
        } else {
            &command.hand_targets
        };
        let mut target = m
            .full_configuration(&command.joint_targets, width, hand)
            .map_err(Rejection::Command)?;

        // Joint limits: clamp small excursions (rounding, IK at the boundary), refuse large ones.
        let mut clamped_joints = Vec::new();
        for (i, (&j, l)) in m.movable_joints().iter().zip(&self.limits).enumerate() {
            let x = target[i];
            if x < l.lower - tol || x > l.upper + tol {
                return Err(Rejection::JointLimit {
                    joint: m.joints()[j].name.clone(),
                    target: x,
                    lower: l.lower,
                    upper: l.upper,
                });
            }
            let c = l.clamp(x);
            if c != x {
                clamped_joints.push(m.joints()[j].name.clone());
                target[i] = c;
            }
        }
        if !clamped_joints.is_empty() {
            reasons.push(format!(
                "clamped into joint limits: {}",
                clamped_joints.join(", ")
            ));
        }

        // IK success: the joint targets must put the TCP where the command says it goes.
        if let Some(goal) = &command.ee_target {
            let reached = m.tcp_pose(&command.joint_targets)?;
            let dp = (reached.translation.vector - goal.translation.vector).norm();
            let da = reached.rotation.angle_to(&goal.rotation);
            if dp > self.config.ik_position_tolerance || da > self.config.ik_angle_tolerance {
                return Err(Rejection::IkFailed {
                    position_error: dp,
                    angle_error: da,
                });
            }
        }

        // Per-tick joint speed: scale the whole motion so its direction is kept (not for fitted
        // joints, whose motion says nothing about the robot's).
        let mut alpha: f64 = 1.0;
        if !self.config.joints_fitted {
            for ((a, b), limit) in current.iter().zip(&target).zip(&self.step_limits) {
                let d = (b - a).abs();
                if d > *limit {
                    alpha = alpha.min(limit / d);
                }
            }
        }
        let fingers: Vec<bool> = m
            .movable_joints()
            .iter()
            .map(|j| m.gripper().is_some_and(|g| g.joints.contains(j)))
            .collect();
        let scaled = |alpha: f64| partial_motion(&current, &target, &fingers, alpha);
        let mut goal = if alpha < 1.0 {
            reasons.push(format!(
                "joint speed limit: motion scaled to {:.1} %",
                100.0 * alpha
            ));
            scaled(alpha)
        } else {
            target.clone()
        };

        // Per-tick TCP speed, as path length over the tick. Scaling the joint motion shortens the
        // path roughly in proportion, so a few corrections converge.
        if let Some(v) = self.config.max_ee_speed {
            let allowed = v * self.config.tick_period;
            let before = alpha;
            for _ in 0..8 {
                let steps = self.sweep_steps(&current, &goal);
                let length = self.tcp_path_length(&current, &goal, steps)?;
                if length <= allowed {
                    break;
                }
                alpha *= 0.98 * allowed / length;
                goal = scaled(alpha);
            }
            let steps = self.sweep_steps(&current, &goal);
            let length = self.tcp_path_length(&current, &goal, steps)?;
            if length > allowed * (1.0 + 1e-9) {
                return Err(Rejection::TcpSpeed {
                    limit: v,
                    speed: length / self.config.tick_period,
                });
            }
            if alpha < before {
                reasons.push(format!(
                    "TCP speed limit {v} m/s: motion scaled to {:.1} %",
                    100.0 * alpha
                ));
            }
        }

        match self.sweep(&current, &goal) {
            Ok(()) => {}
            Err(refused) if self.config.stop_before_collision => {
                let (safe, at) = self.safe_prefix(&current, &goal, &fingers, refused)?;
                reasons.push(format!(
                    "stopped before the margin or the workspace box at {:.1} % of the motion",
                    100.0 * at
                ));
                goal = safe;
            }
            Err(refused) => return Err(refused),
        }

        if reasons.is_empty() {
            return Ok(None);
        }
        let (arm, _, hand) = self.model.split_configuration(&goal);
        let safe = Command {
            joint_targets: arm.to_vec(),
            hand_targets: if command.hand_targets.is_empty() {
                Vec::new()
            } else {
                hand.to_vec()
            },
            ee_target: match command.ee_target {
                Some(_) => Some(self.model.tcp_pose(arm)?),
                None => None,
            },
            gripper: command.gripper,
        };
        Ok(Some((safe, reasons.join("; "))))
    }
}

/// The configuration `alpha` of the way from `from` to `to` for the arm and hand joints, with the
/// fingers (`fingers[i]`) at their targets: how the guard shortens a motion, for a speed limit or
/// to stop before the margin.
fn partial_motion(from: &[f64], to: &[f64], fingers: &[bool], alpha: f64) -> Vec<f64> {
    from.iter()
        .zip(to)
        .zip(fingers)
        .map(|((a, b), f)| if *f { *b } else { a + alpha * (b - a) })
        .collect()
}

impl CommandGuard for SafetyGuard {
    fn check(&mut self, state: &RobotState, command: &Command) -> Verdict {
        match self.judge(state, command) {
            Ok(None) => {
                self.stats.accepted += 1;
                Verdict::Accept
            }
            Ok(Some((command, reason))) => {
                self.stats.clamped += 1;
                Verdict::Clamp { command, reason }
            }
            Err(reason) => {
                self.stats.rejected += 1;
                tracing::debug!(%reason, "safety guard rejected a command");
                Verdict::Reject { reason }
            }
        }
    }
}
