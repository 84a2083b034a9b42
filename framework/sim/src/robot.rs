//! The simulated robot: its URDF links as rapier bodies. Arm links (and dexterous-hand links)
//! are kinematic bodies that follow the commanded joint targets, interpolated over the physics
//! steps of a tick; the parallel gripper's fingers are dynamic bodies on prismatic joints to
//! their parent link, driven by force-limited position motors, so an object is held only by
//! contact and friction (nothing is welded to the hand).
//!
//! The robot's HAL talks to it through [`SimJointBackend`], a `skil_core::plugin::JointBackend`
//! that shares the targets and the measured joint positions with the [`SimRobot`] resource of
//! the simulator's world. The robot comes in as its plugin's [`RobotDescription`] (URDF, layout,
//! home), from which [`described_robot`] builds the same model the HAL and the guard use.

use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use bevy_ecs::prelude::*;
use nalgebra::Isometry3;
use rapier3d::prelude::*;
use skil_core::plugin::{JointBackend, PluginError, PluginResult};
use skil_core::types::RobotDescription;
use skil_kinematics::convert_glam::{isometry_from_pose, isometry_to_pose, vector_to_glam};
use skil_kinematics::{JointKind as UrdfJointKind, RobotModel};

use crate::colour::Rgb;
use crate::error::{SimError, SimResult};
use crate::physics::{Physics, SimBody, groups};
use crate::segment::{SegmentKind, SegmentTable};

/// Object name of every robot segment (parts are link names).
pub const ROBOT: &str = "robot";
/// Lightest finger body, kg: much lighter fingers than the objects they hold make rapier's
/// contact solver slip (URDF finger masses are often 15 g).
const MIN_FINGER_MASS: f64 = 0.1;
/// Friction coefficient of finger pads.
const FINGER_FRICTION: f32 = 1.5;
/// Finger motor stiffness (N/m): the force limit is reached about 2 mm short of a target.
const FINGER_STIFFNESS: f32 = 1.0e4;
/// Finger motor force when the URDF gives no effort limit, N.
const DEFAULT_FINGER_FORCE: f64 = 40.0;

/// The kinematic model of a described robot and its full home configuration.
pub fn described_robot(robot: &RobotDescription) -> PluginResult<(RobotModel, Vec<f64>)> {
    let fail = |e: skil_kinematics::KinematicsError| {
        PluginError::failed("sim", format!("robot `{}`: {e}", robot.urdf_source))
    };
    let model = RobotModel::from_description(robot).map_err(fail)?;
    let home = model.home_configuration(&robot.home).map_err(fail)?;
    Ok((model, home))
}

/// Joint state shared by the HAL's backend and the simulator.
#[derive(Debug, Clone, Default)]
pub struct RobotShared {
    /// Commanded positions, full configuration.
    pub targets: Vec<f64>,
    /// Measured positions after the last tick, full configuration.
    pub positions: Vec<f64>,
    /// Measured velocities, full configuration.
    pub velocities: Vec<f64>,
    /// A configuration to put the robot at, at rest, before the next step or render.
    pub reset_to: Option<Vec<f64>>,
}

/// The HAL side of the simulated robot: commands go to the simulator, states come from it.
#[derive(Debug, Clone)]
pub struct SimJointBackend {
    shared: Arc<Mutex<RobotShared>>,
}

fn lock(shared: &Mutex<RobotShared>) -> MutexGuard<'_, RobotShared> {
    // The data is plain numbers: a panic elsewhere cannot leave it inconsistent.
    shared.lock().unwrap_or_else(PoisonError::into_inner)
}

impl JointBackend for SimJointBackend {
    fn name(&self) -> &str {
        "sim"
    }

    fn read(&mut self) -> PluginResult<(Vec<f64>, Vec<f64>)> {
        let s = lock(&self.shared);
        Ok((s.positions.clone(), s.velocities.clone()))
    }

    fn write(&mut self, targets: &[f64], _dt: f64) -> PluginResult<()> {
        let mut s = lock(&self.shared);
        if targets.len() != s.targets.len() {
            return Err(PluginError::failed(
                "sim backend",
                format!("{} targets for {} joints", targets.len(), s.targets.len()),
            ));
        }
        s.targets = targets.to_vec();
        Ok(())
    }

    fn reset(&mut self, positions: &[f64]) -> PluginResult<()> {
        let mut s = lock(&self.shared);
        if positions.len() != s.targets.len() {
            return Err(PluginError::failed(
                "sim backend",
                format!(
                    "{} positions for {} joints",
                    positions.len(),
                    s.targets.len()
                ),
            ));
        }
        s.targets = positions.to_vec();
        s.positions = positions.to_vec();
        s.velocities = vec![0.0; positions.len()];
        s.reset_to = Some(positions.to_vec());
        Ok(())
    }
}

/// A gripper finger: a dynamic body on a prismatic joint.
#[derive(Debug, Clone)]
struct Finger {
    /// Index in the full configuration.
    config: usize,
    /// The URDF joint.
    joint_index: usize,
    /// rapier's joint.
    handle: ImpulseJointHandle,
    /// The finger body and its parent's.
    body: RigidBodyHandle,
    parent: RigidBodyHandle,
    /// Joint frame (at position 0) in the parent link frame, and the axis in that frame.
    origin: Isometry3<f64>,
    axis: nalgebra::Unit<nalgebra::Vector3<f64>>,
    /// Largest motor force, N.
    max_force: f64,
}

/// The simulated robot in the simulator's world.
#[derive(Resource)]
pub struct SimRobot {
    model: RobotModel,
    shared: Arc<Mutex<RobotShared>>,
    /// Kinematic body of each link that has one (links with collision geometry whose pose
    /// the arm or hand joints set).
    kinematic: Vec<(usize, RigidBodyHandle)>,
    fingers: Vec<Finger>,
    /// Configuration at the start of the current tick (interpolation start).
    start: Vec<f64>,
    poses: Vec<Isometry3<f64>>,
}

impl std::fmt::Debug for SimRobot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimRobot")
            .field("robot", &self.model.name())
            .field("kinematic_links", &self.kinematic.len())
            .field("fingers", &self.fingers.len())
            .finish()
    }
}

/// What attaching a robot needs to keep: the model and the shared state, to respawn the robot
/// in every episode's fresh physics world.
#[derive(Debug, Clone)]
pub struct RobotAttachment {
    /// The model.
    pub model: RobotModel,
    /// The state shared with the backend.
    pub shared: Arc<Mutex<RobotShared>>,
}

impl RobotAttachment {
    /// An attachment for `model` at `home` (full configuration), and the HAL backend that
    /// shares its state.
    pub fn new(model: RobotModel, home: &[f64]) -> SimResult<(Self, SimJointBackend)> {
        if home.len() != model.full_dof() || home.iter().any(|x| !x.is_finite()) {
            return Err(SimError::Robot(format!(
                "home configuration needs {} finite values, got {home:?}",
                model.full_dof()
            )));
        }
        let shared = Arc::new(Mutex::new(RobotShared {
            targets: home.to_vec(),
            positions: home.to_vec(),
            velocities: vec![0.0; home.len()],
            reset_to: None,
        }));
        let backend = SimJointBackend {
            shared: shared.clone(),
        };
        Ok((Self { model, shared }, backend))
    }
}

/// Spawns the robot of `attachment` at its current positions into `world` (whose [`Physics`]
/// holds the episode's scene), with one segment per link, and inserts the [`SimRobot`].
pub fn spawn_robot(
    world: &mut World,
    attachment: &RobotAttachment,
    segments: &mut SegmentTable,
) -> SimResult<()> {
    let model = attachment.model.clone();
    let q = lock(&attachment.shared).positions.clone();
    let poses = model
        .link_poses(&q)
        .map_err(|e| SimError::Robot(e.to_string()))?;
    let gripper_joints: Vec<usize> = model
        .gripper()
        .map(|g| g.joints.clone())
        .unwrap_or_default();
    let finger_links: Vec<usize> = gripper_joints
        .iter()
        .map(|&j| model.joints()[j].child)
        .collect();

    let mut kinematic = Vec::new();
    let mut fingers = Vec::new();
    let mut link_body: Vec<Option<RigidBodyHandle>> = vec![None; model.links().len()];
    let mut entities = Vec::new();
    {
        let mut physics = world.resource_mut::<Physics>();
        let p = &mut physics.0;
        for (li, link) in model.links().iter().enumerate() {
            let is_finger = finger_links.contains(&li);
            // Links without geometry need no body, except a finger's parent (the joint needs it).
            let is_finger_parent = gripper_joints
                .iter()
                .any(|&j| model.joints()[j].parent == li);
            if link.collisions.is_empty() && !is_finger_parent {
                continue;
            }
            // The URDF's material colour, else light grey links and dark fingers.
            let colour = match link.colour {
                Some([r, g, b]) => Rgb([r as f32, g as f32, b as f32]),
                None if is_finger => Rgb([0.2, 0.2, 0.22]),
                None => Rgb([0.85, 0.85, 0.87]),
            };
            let id = segments.add(ROBOT, &link.name, colour, SegmentKind::Robot)?;
            let builder = if is_finger {
                RigidBodyBuilder::dynamic()
            } else {
                RigidBodyBuilder::kinematic_position_based()
            };
            let h = p
                .bodies
                .insert(builder.pose(isometry_to_pose(&poses[li])).can_sleep(false));
            let n = link.collisions.len().max(1) as f32;
            for c in &link.collisions {
                let shape = c.primitive.to_parry();
                let pose = c.origin * c.primitive.parry_offset();
                let mut col = ColliderBuilder::new(shape)
                    .position(isometry_to_pose(&pose))
                    .user_data(u128::from(id))
                    .collision_groups(groups::robot());
                if is_finger {
                    let mass = link.mass.max(MIN_FINGER_MASS) as f32;
                    col = col.mass(mass / n).friction(FINGER_FRICTION);
                }
                p.colliders.insert_with_parent(col, h, &mut p.bodies);
            }
            link_body[li] = Some(h);
            if !is_finger {
                kinematic.push((li, h));
            }
            entities.push(SimBody {
                handle: h,
                object: ROBOT.into(),
                body: link.name.clone(),
            });
        }
        for &ji in &gripper_joints {
            let j = &model.joints()[ji];
            let (Some(parent), Some(body)) = (link_body[j.parent], link_body[j.child]) else {
                return Err(SimError::Robot(format!(
                    "finger joint `{}` needs bodies on both of its links",
                    j.name
                )));
            };
            if j.kind != UrdfJointKind::Prismatic {
                return Err(SimError::Robot(format!(
                    "finger joint `{}` is {}, the simulator drives prismatic fingers only",
                    j.name,
                    j.kind.as_str()
                )));
            }
            let limits = j.limits.unwrap_or(skil_kinematics::JointLimits {
                lower: 0.0,
                upper: 0.0,
                velocity: 0.0,
                effort: 0.0,
            });
            let max_force = if limits.effort.is_finite() && limits.effort > 0.0 {
                limits.effort
            } else {
                DEFAULT_FINGER_FORCE
            };
            let config = model.config_index(ji).ok_or_else(|| {
                SimError::Robot(format!("finger joint `{}` is not movable", j.name))
            })?;
            let mut joint = PrismaticJointBuilder::new(vector_to_glam(&j.axis.into_inner()))
                .limits([limits.lower as f32, limits.upper as f32])
                .motor_model(MotorModel::ForceBased)
                .motor_position(
                    q[config] as f32,
                    FINGER_STIFFNESS,
                    finger_damping(MIN_FINGER_MASS),
                )
                .motor_max_force(max_force as f32)
                .contacts_enabled(false)
                .build();
            // The joint frame sits at the URDF origin in the parent link and at the child link's
            // origin (which is the joint frame at position 0).
            let frame1 = isometry_to_pose(&j.origin) * joint.data.local_frame1;
            joint.data.set_local_frame1(frame1);
            let handle = p.impulse_joints.insert(parent, body, joint, true);
            fingers.push(Finger {
                config,
                joint_index: ji,
                handle,
                body,
                parent,
                origin: j.origin,
                axis: j.axis,
                max_force,
            });
        }
    }
    for e in entities {
        world.spawn(e);
    }
    let n = model.links().len();
    world.insert_resource(SimRobot {
        model,
        shared: attachment.shared.clone(),
        kinematic,
        fingers,
        start: q,
        poses: vec![Isometry3::identity(); n],
    });
    Ok(())
}

/// Critical damping of a finger motor for a finger of `mass`.
fn finger_damping(mass: f64) -> f32 {
    2.0 * (FINGER_STIFFNESS * mass as f32).sqrt()
}

impl SimRobot {
    /// The model.
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// The bodies of the parallel gripper's fingers (empty for hands and grippers without
    /// dynamic fingers).
    pub fn finger_bodies(&self) -> Vec<RigidBodyHandle> {
        self.fingers.iter().map(|f| f.body).collect()
    }

    /// Applies a pending reset: every link at the reset configuration, at rest.
    pub fn apply_reset(&mut self, physics: &mut Physics) {
        let Some(q) = lock(&self.shared).reset_to.take() else {
            return;
        };
        self.start = q.clone();
        if self.model.link_poses_into(&q, &mut self.poses).is_err() {
            return;
        }
        let p = &mut physics.0;
        for &(li, h) in &self.kinematic {
            if let Some(b) = p.bodies.get_mut(h) {
                b.set_position(isometry_to_pose(&self.poses[li]), true);
            }
        }
        for f in &self.fingers {
            let link = self.model.joints()[f.joint_index].child;
            if let Some(b) = p.bodies.get_mut(f.body) {
                b.set_position(isometry_to_pose(&self.poses[link]), true);
                b.set_linvel(Vector::ZERO, true);
                b.set_angvel(Vector::ZERO, true);
            }
        }
        // The camera ray-casts the colliders, which rapier moves with their bodies only when it
        // steps: without this the first frame after a reset shows the robot where the previous
        // episode left it.
        p.bodies
            .propagate_modified_body_positions_to_colliders(&mut p.colliders);
    }

    /// Before physics step `k` of `n`: kinematic links to the configuration `k/n` of the way
    /// from the tick's start to the targets, finger motors to their targets.
    pub fn before_substep(&mut self, physics: &mut Physics, k: u32, n: u32) {
        if k == 1 {
            self.apply_reset(physics);
        }
        let targets = lock(&self.shared).targets.clone();
        let t = f64::from(k) / f64::from(n.max(1));
        let q: Vec<f64> = self
            .start
            .iter()
            .zip(&targets)
            .map(|(a, b)| a + (b - a) * t)
            .collect();
        if self.model.link_poses_into(&q, &mut self.poses).is_err() {
            return;
        }
        let p = &mut physics.0;
        for &(li, h) in &self.kinematic {
            if let Some(b) = p.bodies.get_mut(h) {
                b.set_next_kinematic_position(isometry_to_pose(&self.poses[li]));
            }
        }
        if k == 1 {
            for f in &self.fingers {
                if let Some(j) = p.impulse_joints.get_mut(f.handle, true) {
                    j.data.set_motor_position(
                        JointAxis::LinX,
                        targets[f.config] as f32,
                        FINGER_STIFFNESS,
                        finger_damping(MIN_FINGER_MASS),
                    );
                    j.data
                        .set_motor_max_force(JointAxis::LinX, f.max_force as f32);
                }
            }
        }
    }

    /// After a tick: the measured positions and velocities into the shared state (arm joints
    /// are where they were sent; fingers where the physics put them).
    pub fn after_tick(&mut self, physics: &Physics, dt: f64) {
        let mut s = lock(&self.shared);
        let mut q = s.targets.clone();
        for f in &self.fingers {
            if let Some(x) = finger_position(physics, f) {
                q[f.config] = x;
            }
        }
        let v: Vec<f64> = q
            .iter()
            .zip(&s.positions)
            .map(|(a, b)| if dt > 0.0 { (a - b) / dt } else { 0.0 })
            .collect();
        s.positions = q.clone();
        s.velocities = v;
        // The next tick interpolates from the commanded configuration (the fingers' targets
        // do not interpolate: their motors take them there).
        self.start = s.targets.clone();
    }
}

/// A finger's joint position from its body and its parent's poses.
fn finger_position(physics: &Physics, f: &Finger) -> Option<f64> {
    let parent = isometry_from_pose(physics.0.bodies.get(f.parent)?.position());
    let child = isometry_from_pose(physics.0.bodies.get(f.body)?.position());
    let frame = parent * f.origin;
    let d = child.translation.vector - frame.translation.vector;
    Some(d.dot(&(frame.rotation * f.axis.into_inner())))
}

#[cfg(test)]
mod tests;
