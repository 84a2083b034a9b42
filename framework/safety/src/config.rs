//! [`SafetyConfig`]: what the guard enforces, as plain values (filled from the spec's `[safety]`
//! section and the task's control rate).

use nalgebra::Isometry3;

/// The spec's types are the guard's: one definition, parsed from `[safety]`.
pub use skil_core::spec::{Obstacle, WorkspaceBox};
use skil_kinematics::{Primitive, pose_from_xyz_rpy};

/// The solid of an obstacle and its pose in the base frame.
pub fn obstacle_solid(obstacle: &Obstacle) -> (Primitive, Isometry3<f64>) {
    match *obstacle {
        Obstacle::Box {
            size,
            position,
            rpy,
        } => (Primitive::Box { size }, pose_from_xyz_rpy(position, rpy)),
        Obstacle::Sphere { radius, position } => (
            Primitive::Sphere { radius },
            pose_from_xyz_rpy(position, [0.0; 3]),
        ),
        Obstacle::Cylinder {
            radius,
            length,
            position,
            rpy,
        } => (
            Primitive::Cylinder { radius, length },
            pose_from_xyz_rpy(position, rpy),
        ),
    }
}

/// Everything [`super::SafetyGuard`] enforces. Speeds are per second; the guard turns them into
/// per-tick limits with `tick_period`.
#[derive(Debug, Clone, PartialEq)]
pub struct SafetyConfig {
    /// Box the TCP must stay in (checked at every sample of the path); `None`: no box.
    pub workspace: Option<WorkspaceBox>,
    /// Clearance kept from the table, the obstacles and between links, metres.
    pub margin: f64,
    /// TCP speed limit, m/s (path length of the TCP over one tick); `None`: none.
    pub max_ee_speed: Option<f64>,
    /// Joint speed limit for arm and hand joints, rad/s (m/s for prismatic ones); the URDF's
    /// per-joint velocity limits apply as well. `None`: only the URDF's.
    pub max_joint_speed: Option<f64>,
    /// Static obstacles in the base frame.
    pub obstacles: Vec<Obstacle>,
    /// Height of the table top in the base frame (the half-space below is an obstacle); `None`:
    /// no table.
    pub table_height: Option<f64>,
    /// Seconds per control tick (1 / the task's control rate).
    pub tick_period: f64,
    /// How far (rad or m) a joint target may lie beyond its limit and still be clamped to it
    /// rather than rejected.
    pub joint_limit_tolerance: f64,
    /// Largest distance between a command's `ee_target` and the FK of its joint targets before the
    /// command counts as a failed IK, metres.
    pub ik_position_tolerance: f64,
    /// The same for orientation, radians.
    pub ik_angle_tolerance: f64,
    /// Link pairs (URDF link names) never checked against each other, e.g. a hand's thumb and
    /// palm when grasps press them together; pairs that touch in the zero pose and adjacent links
    /// are excluded without being listed.
    pub allowed_contacts: Vec<[String; 2]>,
    /// The robot's joint positions are an IK fit to a measured TCP pose, not measurements (an
    /// environment that moves a hand, e.g. MetaWorld's mocap Sawyer). Only the hand's pose is
    /// known then: the guard checks the hand's links (those below the arm's last joint) along the
    /// straight TCP path against the table and the obstacles, the workspace box along that path,
    /// and the TCP speed as its length; it leaves out the per-tick joint speeds (one TCP motion
    /// can move a fit's joints by any amount) and the fitted arm's other links.
    pub joints_fitted: bool,
    /// Cut a command whose path breaks the margin or leaves the workspace box at its last safe
    /// point (a clamp: the robot moves up to the margin and stops) instead of refusing it (the
    /// robot holds its last safe command). `[safety] stop_before_collision`.
    pub stop_before_collision: bool,
}

impl Default for SafetyConfig {
    /// 1 cm margin, table at z = 0, 10 Hz, no box, no speed limits beyond the URDF's.
    fn default() -> Self {
        Self {
            workspace: None,
            margin: 0.01,
            max_ee_speed: None,
            max_joint_speed: None,
            obstacles: Vec::new(),
            table_height: Some(0.0),
            tick_period: 0.1,
            joint_limit_tolerance: 0.02,
            ik_position_tolerance: 5e-3,
            ik_angle_tolerance: 5e-2,
            allowed_contacts: Vec::new(),
            joints_fitted: false,
            stop_before_collision: false,
        }
    }
}

impl SafetyConfig {
    /// Checks that every number is usable; the error names the field.
    pub fn validate(&self) -> Result<(), String> {
        let nonneg = |name: &str, x: f64| {
            if x.is_finite() && x >= 0.0 {
                Ok(())
            } else {
                Err(format!(
                    "safety `{name}` must be a finite number ≥ 0, got {x}"
                ))
            }
        };
        nonneg("margin", self.margin)?;
        nonneg("joint_limit_tolerance", self.joint_limit_tolerance)?;
        nonneg("ik_position_tolerance", self.ik_position_tolerance)?;
        nonneg("ik_angle_tolerance", self.ik_angle_tolerance)?;
        if !(self.tick_period.is_finite() && self.tick_period > 0.0) {
            return Err(format!(
                "safety `tick_period` must be > 0 s, got {}",
                self.tick_period
            ));
        }
        for (name, v) in [
            ("max_ee_speed", self.max_ee_speed),
            ("max_joint_speed", self.max_joint_speed),
        ] {
            if let Some(x) = v
                && !(x.is_finite() && x > 0.0)
            {
                return Err(format!("safety `{name}` must be > 0, got {x}"));
            }
        }
        if let Some(t) = self.table_height
            && !t.is_finite()
        {
            return Err(format!("safety `table_height` must be finite, got {t}"));
        }
        if let Some(w) = &self.workspace {
            for i in 0..3 {
                if !(w.min[i].is_finite() && w.max[i].is_finite() && w.min[i] < w.max[i]) {
                    return Err(format!(
                        "safety `workspace` needs finite min < max on every axis, got {:?} – {:?}",
                        w.min, w.max
                    ));
                }
            }
        }
        for (i, o) in self.obstacles.iter().enumerate() {
            let (solid, pose) = obstacle_solid(o);
            solid
                .validate()
                .map_err(|m| format!("safety `obstacles[{i}]` ({}): {m}", o.kind()))?;
            let finite = pose.translation.vector.iter().all(|x| x.is_finite())
                && pose.rotation.coords.iter().all(|x| x.is_finite());
            if !finite {
                return Err(format!(
                    "safety `obstacles[{i}]` ({}): position and rpy must be finite",
                    o.kind()
                ));
            }
        }
        Ok(())
    }
}
