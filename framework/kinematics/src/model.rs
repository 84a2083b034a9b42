//! [`RobotModel`]: a validated URDF split into arm, gripper and hand joints, with k chains for
//! forward kinematics, the Jacobian and IK.
//!
//! Joint vectors come in two sizes. *Arm* vectors hold the movable joints on the path from the
//! root link to the TCP, root first (what [`skil_core::types::Command::joint_targets`] holds). *Full*
//! configurations hold every movable joint: the arm joints, then the gripper's finger joints, then
//! the remaining (hand) joints in URDF order.

use std::sync::{Mutex, MutexGuard, PoisonError};

use nalgebra::{DMatrix, Isometry3};

use super::chain::KinChains;
use super::error::{KinematicsError, check_vector};
use super::ik::{self, IkError, IkOptions, IkSolution};
use super::urdf::{JointInfo, JointKind, JointLimits, LinkInfo, UrdfTree};

pub use skil_core::types::{FingerLayout, GripperLayout, ModelLayout};

/// A resolved gripper: finger joints as full-configuration indices.
#[derive(Debug, Clone, PartialEq)]
pub struct Gripper {
    /// Joint indices (into [`RobotModel::joints`]) of the fingers.
    pub joints: Vec<usize>,
    /// Position at width 0 of each finger.
    pub offsets: Vec<f64>,
    /// Position per metre of width of each finger.
    pub per_width: Vec<f64>,
    /// Limits of each finger joint.
    pub limits: Vec<JointLimits>,
    /// Largest opening, metres.
    pub max_width: f64,
}

impl Gripper {
    /// Finger joint positions for opening `width` (clamped into `[0, max_width]` and the limits).
    pub fn finger_positions(&self, width: f64) -> Vec<f64> {
        let w = width.clamp(0.0, self.max_width);
        self.offsets
            .iter()
            .zip(&self.per_width)
            .zip(&self.limits)
            .map(|((o, k), l)| l.clamp(o + k * w))
            .collect()
    }

    /// The opening that a normalised effort asks for, MetaWorld's convention: −1 fully open, +1
    /// closed, linear in between (how kinematic backends and the guard read an effort command).
    pub fn width_for_effort(&self, effort: f64) -> f64 {
        self.max_width * (1.0 - effort.clamp(-1.0, 1.0)) / 2.0
    }

    /// The opening that finger positions `q` correspond to (the mean over the fingers).
    pub fn width(&self, q: &[f64]) -> f64 {
        let n = self.offsets.len().max(1) as f64;
        let sum: f64 = q
            .iter()
            .zip(&self.offsets)
            .zip(&self.per_width)
            .map(|((x, o), k)| if *k != 0.0 { (x - o) / k } else { 0.0 })
            .sum();
        (sum / n).clamp(0.0, self.max_width)
    }
}

/// A robot's kinematic and collision model, loaded from a URDF.
///
/// Queries take `&self`; k's chains are mutated under an internal mutex, so a model can be shared
/// between threads (the HAL and the guard each keep a clone in practice).
#[derive(Debug)]
pub struct RobotModel {
    tree: UrdfTree,
    tcp_link: usize,
    arm_joints: Vec<usize>,
    gripper: Option<Gripper>,
    hand_joints: Vec<usize>,
    /// Full-configuration order: joint indices.
    movable: Vec<usize>,
    /// Full-configuration index of each joint (`None` for fixed joints).
    config_index: Vec<Option<usize>>,
    layout: ModelLayout,
    /// Upper bound of the TCP's distance from the base origin, metres (see [`arm_reach`]).
    reach: f64,
    chains: Mutex<KinChains>,
}

impl Clone for RobotModel {
    fn clone(&self) -> Self {
        // Rebuilding from the validated tree gives fresh, unshared k nodes; it cannot fail for a
        // tree that built once.
        let chains = KinChains::build(&self.tree, &self.config_index, self.tcp_link)
            .unwrap_or_else(|e| unreachable!("a validated model failed to rebuild: {e}"));
        Self {
            tree: self.tree.clone(),
            tcp_link: self.tcp_link,
            arm_joints: self.arm_joints.clone(),
            gripper: self.gripper.clone(),
            hand_joints: self.hand_joints.clone(),
            movable: self.movable.clone(),
            config_index: self.config_index.clone(),
            layout: self.layout.clone(),
            reach: self.reach,
            chains: Mutex::new(chains),
        }
    }
}

impl RobotModel {
    /// Loads the URDF file at `path`.
    pub fn from_urdf_file(
        path: &std::path::Path,
        layout: &ModelLayout,
    ) -> Result<Self, KinematicsError> {
        Self::from_tree(UrdfTree::from_file(path)?, layout)
    }

    /// Loads URDF `text`; `source` names it in errors (a path, or `<string>`).
    pub fn from_urdf_str(
        text: &str,
        source: &str,
        layout: &ModelLayout,
    ) -> Result<Self, KinematicsError> {
        Self::from_tree(UrdfTree::from_str(text, source)?, layout)
    }

    /// The model a robot plugin describes: its URDF text with its TCP and gripper layout.
    pub fn from_description(
        description: &skil_core::types::RobotDescription,
    ) -> Result<Self, KinematicsError> {
        Self::from_urdf_str(
            &description.urdf,
            &description.urdf_source,
            &description.layout,
        )
    }

    /// The full configuration of `home` (arm, gripper opening, hand), checked for length.
    pub fn home_configuration(
        &self,
        home: &skil_core::types::RobotHome,
    ) -> Result<Vec<f64>, KinematicsError> {
        self.full_configuration(&home.arm, home.gripper_width, &home.hand)
    }

    /// Builds the model of a validated tree.
    pub fn from_tree(tree: UrdfTree, layout: &ModelLayout) -> Result<Self, KinematicsError> {
        let src = tree.source.clone();
        let tcp_link = match &layout.tcp_link {
            Some(name) => tree.link_index(name).ok_or_else(|| {
                KinematicsError::invalid(
                    &src,
                    format!("TCP link `{name}`"),
                    "is not a link of the URDF",
                )
            })?,
            None => default_tcp(&tree),
        };
        let arm_joints: Vec<usize> = tree
            .joints_to(tcp_link)
            .into_iter()
            .filter(|&j| tree.joints[j].kind.is_movable())
            .collect();
        if arm_joints.is_empty() {
            return Err(KinematicsError::invalid(
                &src,
                format!("TCP link `{}`", tree.links[tcp_link].name),
                "has no movable joint between it and the root link",
            ));
        }
        let gripper = match &layout.gripper {
            None => None,
            Some(g) => Some(resolve_gripper(&tree, g, &arm_joints)?),
        };
        let finger_joints: Vec<usize> = gripper
            .as_ref()
            .map(|g| g.joints.clone())
            .unwrap_or_default();
        // A mask rather than `contains`, which is quadratic for a long arm.
        let mut grouped = vec![false; tree.joints.len()];
        for &j in arm_joints.iter().chain(&finger_joints) {
            grouped[j] = true;
        }
        let hand_joints: Vec<usize> = (0..tree.joints.len())
            .filter(|&j| tree.joints[j].kind.is_movable() && !grouped[j])
            .collect();
        let movable: Vec<usize> = arm_joints
            .iter()
            .chain(&finger_joints)
            .chain(&hand_joints)
            .copied()
            .collect();
        let mut config_index = vec![None; tree.joints.len()];
        for (i, &j) in movable.iter().enumerate() {
            config_index[j] = Some(i);
        }
        let chains = KinChains::build(&tree, &config_index, tcp_link)?;
        let reach = arm_reach(&tree, tcp_link);
        Ok(Self {
            tree,
            tcp_link,
            arm_joints,
            gripper,
            hand_joints,
            movable,
            config_index,
            layout: layout.clone(),
            reach,
            chains: Mutex::new(chains),
        })
    }

    fn chains(&self) -> MutexGuard<'_, KinChains> {
        // A panic while holding the lock leaves k's positions half-written, which is harmless:
        // every query writes the full configuration it needs first.
        self.chains.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// The `<robot name>`.
    pub fn name(&self) -> &str {
        &self.tree.name
    }

    /// Where the URDF came from.
    pub fn source(&self) -> &str {
        &self.tree.source
    }

    /// The validated URDF tree.
    pub fn tree(&self) -> &UrdfTree {
        &self.tree
    }

    /// The layout the model was built with.
    pub fn layout(&self) -> &ModelLayout {
        &self.layout
    }

    /// All links, URDF order.
    pub fn links(&self) -> &[LinkInfo] {
        &self.tree.links
    }

    /// All joints, URDF order.
    pub fn joints(&self) -> &[JointInfo] {
        &self.tree.joints
    }

    /// Name of the root (base) link: every pose is in its frame.
    pub fn base_link(&self) -> &str {
        &self.tree.links[self.tree.root].name
    }

    /// Index of the TCP link.
    pub fn tcp_index(&self) -> usize {
        self.tcp_link
    }

    /// Name of the TCP link.
    pub fn tcp_link(&self) -> &str {
        &self.tree.links[self.tcp_link].name
    }

    /// Joint indices of the arm, root first.
    pub fn arm_joints(&self) -> &[usize] {
        &self.arm_joints
    }

    /// Number of arm joints.
    pub fn arm_dof(&self) -> usize {
        self.arm_joints.len()
    }

    /// Names of the arm joints, root first.
    pub fn arm_joint_names(&self) -> Vec<String> {
        self.names(&self.arm_joints)
    }

    /// Limits of the arm joints.
    pub fn arm_limits(&self) -> Vec<JointLimits> {
        self.limits_of(&self.arm_joints)
    }

    /// The parallel gripper, if any.
    pub fn gripper(&self) -> Option<&Gripper> {
        self.gripper.as_ref()
    }

    /// Joint indices of the hand (movable joints that are neither arm nor gripper), URDF order.
    pub fn hand_joints(&self) -> &[usize] {
        &self.hand_joints
    }

    /// Names of the hand joints.
    pub fn hand_joint_names(&self) -> Vec<String> {
        self.names(&self.hand_joints)
    }

    /// Limits of the hand joints.
    pub fn hand_limits(&self) -> Vec<JointLimits> {
        self.limits_of(&self.hand_joints)
    }

    /// Joint indices in full-configuration order.
    pub fn movable_joints(&self) -> &[usize] {
        &self.movable
    }

    /// Names of the movable joints in full-configuration order.
    pub fn full_joint_names(&self) -> Vec<String> {
        self.names(&self.movable)
    }

    /// Length of a full configuration.
    pub fn full_dof(&self) -> usize {
        self.movable.len()
    }

    /// Limits of every movable joint, full-configuration order.
    pub fn full_limits(&self) -> Vec<JointLimits> {
        self.limits_of(&self.movable)
    }

    /// Full-configuration index of joint `j`.
    pub fn config_index(&self, joint: usize) -> Option<usize> {
        self.config_index.get(joint).copied().flatten()
    }

    fn names(&self, joints: &[usize]) -> Vec<String> {
        joints
            .iter()
            .map(|&j| self.tree.joints[j].name.clone())
            .collect()
    }

    fn limits_of(&self, joints: &[usize]) -> Vec<JointLimits> {
        joints
            .iter()
            .map(|&j| {
                self.tree.joints[j].limits.unwrap_or(JointLimits {
                    lower: 0.0,
                    upper: 0.0,
                    velocity: 0.0,
                    effort: 0.0,
                })
            })
            .collect()
    }

    /// The zero configuration clamped into the joint limits (full order).
    pub fn zero_configuration(&self) -> Vec<f64> {
        self.full_limits().iter().map(|l| l.clamp(0.0)).collect()
    }

    /// Assembles a full configuration from arm positions, a gripper opening (ignored without a
    /// gripper; `None` closes it) and hand positions.
    pub fn full_configuration(
        &self,
        arm: &[f64],
        gripper_width: Option<f64>,
        hand: &[f64],
    ) -> Result<Vec<f64>, KinematicsError> {
        check_vector("arm joint positions", arm, self.arm_dof())?;
        check_vector("hand joint positions", hand, self.hand_joints.len())?;
        let mut q = Vec::with_capacity(self.full_dof());
        q.extend_from_slice(arm);
        if let Some(g) = &self.gripper {
            let w = gripper_width.unwrap_or(0.0);
            if !w.is_finite() {
                return Err(KinematicsError::NotFinite {
                    what: "gripper width".into(),
                });
            }
            q.extend(g.finger_positions(w));
        }
        q.extend_from_slice(hand);
        Ok(q)
    }

    /// Splits a full configuration into (arm, finger, hand) slices.
    pub fn split_configuration<'a>(&self, full: &'a [f64]) -> (&'a [f64], &'a [f64], &'a [f64]) {
        let a = self.arm_dof().min(full.len());
        let f = (a + self.gripper.as_ref().map_or(0, |g| g.joints.len())).min(full.len());
        (&full[..a], &full[a..f], &full[f..])
    }

    /// The pose of every link (indexed like [`RobotModel::links`]) in the base frame.
    pub fn link_poses(&self, full_q: &[f64]) -> Result<Vec<Isometry3<f64>>, KinematicsError> {
        let mut out = vec![Isometry3::identity(); self.tree.links.len()];
        self.link_poses_into(full_q, &mut out)?;
        Ok(out)
    }

    /// [`RobotModel::link_poses`] into a caller's buffer (resized to the link count), so the guard's
    /// sweep allocates nothing per sample.
    pub fn link_poses_into(
        &self,
        full_q: &[f64],
        out: &mut Vec<Isometry3<f64>>,
    ) -> Result<(), KinematicsError> {
        check_vector("full joint configuration", full_q, self.full_dof())?;
        out.resize(self.tree.links.len(), Isometry3::identity());
        self.chains().link_poses(full_q, out);
        Ok(())
    }

    /// The pose of link or frame `name` for full configuration `full_q`.
    pub fn frame_pose(
        &self,
        name: &str,
        full_q: &[f64],
    ) -> Result<Isometry3<f64>, KinematicsError> {
        let i = self
            .tree
            .link_index(name)
            .ok_or_else(|| KinematicsError::UnknownFrame {
                robot: self.name().to_owned(),
                name: name.to_owned(),
            })?;
        Ok(self.link_poses(full_q)?[i])
    }

    /// The TCP pose in the base frame for arm positions `arm_q`.
    pub fn tcp_pose(&self, arm_q: &[f64]) -> Result<Isometry3<f64>, KinematicsError> {
        check_vector("arm joint positions", arm_q, self.arm_dof())?;
        Ok(self.chains().tcp_pose(arm_q))
    }

    /// The 6 × arm-dof geometric Jacobian of the TCP, in the base frame: rows 0–2 map joint
    /// velocities to TCP linear velocity, rows 3–5 to angular velocity.
    pub fn jacobian(&self, arm_q: &[f64]) -> Result<DMatrix<f64>, KinematicsError> {
        check_vector("arm joint positions", arm_q, self.arm_dof())?;
        Ok(self.chains().jacobian(arm_q))
    }

    /// An upper bound of the TCP's distance from the base link's origin over every configuration,
    /// metres: the sum of the joint offsets from the base to the TCP plus the travel of its
    /// prismatic joints (infinite when a prismatic joint has no finite limit).
    pub fn reach(&self) -> f64 {
        self.reach
    }

    /// Arm positions that put the TCP at `target`, starting from `seed` (usually the current
    /// configuration), with restarts as [`IkOptions`] says.
    ///
    /// A target farther from the base than [`RobotModel::reach`] (plus the position tolerance)
    /// fails at once with [`IkError::OutOfReach`]: no configuration reaches it, and huge
    /// coordinates would otherwise overflow inside the solver.
    pub fn solve_ik(
        &self,
        target: &Isometry3<f64>,
        seed: &[f64],
        options: &IkOptions,
    ) -> Result<IkSolution, IkError> {
        check_vector("IK seed", seed, self.arm_dof())?;
        let finite = target.translation.vector.iter().all(|x| x.is_finite())
            && target.rotation.coords.iter().all(|x| x.is_finite());
        if !finite {
            return Err(KinematicsError::NotFinite {
                what: "IK target pose".into(),
            }
            .into());
        }
        let norm = target.rotation.coords.norm();
        if (norm - 1.0).abs() > 1e-6 {
            return Err(KinematicsError::OutOfRange {
                what: "IK target orientation".into(),
                message: format!("is not a unit quaternion (its norm is {norm})"),
            }
            .into());
        }
        // Scaled so that coordinates whose squares overflow (from about 1.3e154 up) still give
        // their distance rather than infinity.
        let v = target.translation.vector;
        let largest = v.amax();
        let distance = if largest > 0.0 {
            largest * (v / largest).norm()
        } else {
            0.0
        };
        // The relative slack keeps a target at exactly full stretch from being refused by rounding.
        if distance > self.reach * (1.0 + 1e-9) + options.position_tolerance.max(0.0) {
            return Err(IkError::OutOfReach {
                distance,
                reach: self.reach,
                base_link: self.base_link().to_owned(),
            });
        }
        let limits = self.arm_limits();
        ik::solve(&mut self.chains(), &limits, target, seed, options)
    }
}

/// Links in an order where every parent comes before its children, starting at the root.
fn root_down_order(tree: &UrdfTree) -> Vec<usize> {
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); tree.links.len()];
    for j in &tree.joints {
        children[j.parent].push(j.child);
    }
    let mut order = Vec::with_capacity(tree.links.len());
    order.push(tree.root);
    let mut next = 0;
    while next < order.len() {
        order.extend_from_slice(&children[order[next]]);
        next += 1;
    }
    order
}

/// The leaf link with the most movable joints above it (ties: the first in URDF order).
///
/// Depths are computed root-down in one pass: walking up from every leaf is quadratic for a long
/// chain, and so is testing every link against every joint for leafhood.
fn default_tcp(tree: &UrdfTree) -> usize {
    let mut depth = vec![0usize; tree.links.len()];
    for link in root_down_order(tree) {
        if let Some(j) = tree.links[link].parent_joint {
            let joint = &tree.joints[j];
            depth[link] = depth[joint.parent] + usize::from(joint.kind.is_movable());
        }
    }
    let mut is_leaf = vec![true; tree.links.len()];
    for j in &tree.joints {
        is_leaf[j.parent] = false;
    }
    let mut best = tree.root;
    let mut best_depth = 0;
    for link in 0..tree.links.len() {
        if is_leaf[link] && depth[link] > best_depth {
            best = link;
            best_depth = depth[link];
        }
    }
    best
}

/// An upper bound of the distance of `tcp`'s origin from the root's over every configuration: by
/// the triangle inequality, the sum of the joint origins' offsets on the path plus the largest
/// travel of each prismatic joint on it (rotations keep lengths).
fn arm_reach(tree: &UrdfTree, tcp: usize) -> f64 {
    tree.joints_to(tcp)
        .iter()
        .map(|&j| {
            let joint = &tree.joints[j];
            let travel = match (joint.kind, joint.limits) {
                (JointKind::Prismatic, Some(l)) => l.lower.abs().max(l.upper.abs()),
                (JointKind::Prismatic, None) => f64::INFINITY,
                _ => 0.0,
            };
            joint.origin.translation.vector.norm() + travel
        })
        .sum()
}

fn resolve_gripper(
    tree: &UrdfTree,
    layout: &GripperLayout,
    arm_joints: &[usize],
) -> Result<Gripper, KinematicsError> {
    let src = &tree.source;
    if layout.fingers.is_empty() || !(layout.max_width.is_finite() && layout.max_width > 0.0) {
        return Err(KinematicsError::invalid(
            src,
            "gripper layout",
            format!(
                "needs at least one finger and a positive max width (got {} fingers, {} m)",
                layout.fingers.len(),
                layout.max_width
            ),
        ));
    }
    let mut g = Gripper {
        joints: Vec::new(),
        offsets: Vec::new(),
        per_width: Vec::new(),
        limits: Vec::new(),
        max_width: layout.max_width,
    };
    for f in &layout.fingers {
        let what = format!("gripper joint `{}`", f.joint);
        let j = tree
            .joint_index(&f.joint)
            .ok_or_else(|| KinematicsError::invalid(src, &what, "is not a joint of the URDF"))?;
        let Some(limits) = tree.joints[j].limits else {
            return Err(KinematicsError::invalid(src, what, "is a fixed joint"));
        };
        if arm_joints.contains(&j) {
            return Err(KinematicsError::invalid(
                src,
                what,
                "lies between the root and the TCP, so it is an arm joint",
            ));
        }
        if !(f.offset.is_finite() && f.per_width.is_finite()) {
            return Err(KinematicsError::invalid(
                src,
                what,
                "offset and per_width must be finite",
            ));
        }
        g.joints.push(j);
        g.offsets.push(f.offset);
        g.per_width.push(f.per_width);
        g.limits.push(limits);
    }
    Ok(g)
}
