//! `reach`: a kinematic world for the arm, exported through the same library. It keeps the
//! joint positions itself (its joint backend moves each joint towards its target at a bounded
//! speed), renders a flat floor seen from above with a red disc under the goal and a blue disc
//! under the tool (segment ids 1 and 2), and succeeds when every joint is within a tolerance of
//! the goal configuration.

use std::sync::{Arc, Mutex, PoisonError};

use skil_abi::{
    AbiParamDoc, CameraFrame, Environment, EpisodeSetup, Error, Intrinsics, JointBackend, Params,
    Pose, RobotRef, SegmentLabel, TaskStatus,
};

use crate::tool_position;

/// The configuration the task asks the arm to reach `[yaw, shoulder, elbow]`.
pub const GOAL: [f64; 3] = [0.3, 0.2, 1.0];
/// Fastest joint motion of the backend, rad/s.
pub const MAX_SPEED: f64 = 1.0;
/// Image size of the rendered frames.
pub const WIDTH: u32 = 32;
/// Image height.
pub const HEIGHT: u32 = 24;
/// Depth of the floor plane seen by the camera, metres.
pub const FLOOR_DEPTH: f32 = 1.0;
/// Focal length of the camera, pixels.
pub const FOCAL: f64 = 30.0;
/// Floor colour.
pub const FLOOR: [u8; 3] = [90, 90, 90];
/// Colour of the disc under the goal.
pub const GOAL_COLOUR: [u8; 3] = [220, 30, 30];
/// Colour of the disc under the tool.
pub const TOOL_COLOUR: [u8; 3] = [30, 30, 220];

/// Joint positions and velocities shared by the world and its backend.
#[derive(Debug, Default)]
struct Joints {
    q: Vec<f64>,
    qd: Vec<f64>,
}

type Shared = Arc<Mutex<Joints>>;

fn lock(joints: &Shared) -> std::sync::MutexGuard<'_, Joints> {
    // A panic while holding the lock leaves plain numbers behind; keep using them.
    joints.lock().unwrap_or_else(PoisonError::into_inner)
}

/// The `reach` world.
#[derive(Debug)]
pub struct Reach {
    tolerance: f64,
    joints: Shared,
    stamp: f64,
}

/// The pixel under base-frame point `p` for the camera of [`Reach`] (above `[0.3, 0, 1]`,
/// looking straight down), rounded.
pub fn pixel_under(p: [f64; 3]) -> (i64, i64) {
    // Camera axes: x along base x, y along −base y (a half turn about x).
    let (x, y) = (p[0] - 0.3, -p[1]);
    let cx = (f64::from(WIDTH) - 1.0) / 2.0;
    let cy = (f64::from(HEIGHT) - 1.0) / 2.0;
    let z = f64::from(FLOOR_DEPTH);
    (
        (FOCAL * x / z + cx).round() as i64,
        (FOCAL * y / z + cy).round() as i64,
    )
}

impl Environment for Reach {
    const NAME: &'static str = "reach";
    const DESCRIPTION: &'static str =
        "a kinematic world: move the arm3 joints to a goal configuration, seen from above";
    const PARAMS: &'static [AbiParamDoc] = &[AbiParamDoc::new(
        "tolerance",
        "float > 0",
        "0.02",
        "largest joint error, rad, that counts as reached",
    )];
    type Backend = KinematicJoints;

    fn create(mut params: Params<'_>) -> Result<Self, Error> {
        let tolerance = params.f64("tolerance", 0.02)?;
        if !(tolerance > 0.0 && tolerance.is_finite()) {
            return Err(Error::param(
                "tolerance",
                format!("expected a float > 0, found {tolerance}"),
            ));
        }
        params.finish()?;
        Ok(Self {
            tolerance,
            joints: Shared::default(),
            stamp: 0.0,
        })
    }

    fn reset(&mut self, _: EpisodeSetup) -> Result<(), Error> {
        self.stamp = 0.0;
        Ok(())
    }

    fn render(&mut self) -> Result<CameraFrame, Error> {
        let q = lock(&self.joints).q.clone();
        let pixels = (WIDTH * HEIGHT) as usize;
        let mut rgb = FLOOR.repeat(pixels);
        let mut seg = vec![0u16; pixels];
        let mut discs = vec![(pixel_under(tool_position(&GOAL)), GOAL_COLOUR, 1u16)];
        if let [a, b, c] = q[..] {
            discs.push((pixel_under(tool_position(&[a, b, c])), TOOL_COLOUR, 2));
        }
        for ((u0, v0), colour, id) in discs {
            for v in 0..i64::from(HEIGHT) {
                for u in 0..i64::from(WIDTH) {
                    if (u - u0).pow(2) + (v - v0).pow(2) <= 4 {
                        let i = (v * i64::from(WIDTH) + u) as usize;
                        rgb[3 * i..3 * i + 3].copy_from_slice(&colour);
                        seg[i] = id;
                    }
                }
            }
        }
        Ok(CameraFrame {
            width: WIDTH,
            height: HEIGHT,
            rgb,
            depth: vec![FLOOR_DEPTH; pixels],
            segmentation: Some(seg),
            labels: Some(vec![
                SegmentLabel {
                    object: "goal".into(),
                    part: "disc".into(),
                },
                SegmentLabel {
                    object: "robot".into(),
                    part: "tool".into(),
                },
            ]),
            intrinsics: Intrinsics {
                fx: FOCAL,
                fy: FOCAL,
                cx: (f64::from(WIDTH) - 1.0) / 2.0,
                cy: (f64::from(HEIGHT) - 1.0) / 2.0,
            },
            camera_to_base: Pose::new([0.3, 0.0, f64::from(FLOOR_DEPTH)], [1.0, 0.0, 0.0, 0.0]),
            stamp: self.stamp,
        })
    }

    fn step(&mut self, dt: f64) -> Result<(), Error> {
        self.stamp += dt;
        Ok(())
    }

    fn status(&mut self) -> Result<TaskStatus, Error> {
        let j = lock(&self.joints);
        let reached = j.q.len() == GOAL.len()
            && j.q
                .iter()
                .zip(GOAL)
                .all(|(q, g)| (q - g).abs() <= self.tolerance);
        Ok(TaskStatus {
            success: reached,
            failed: false,
        })
    }

    fn connect_robot(&mut self, robot: RobotRef<'_>) -> Result<Option<KinematicJoints>, Error> {
        if robot.home_arm.len() != GOAL.len() {
            return Err(Error::new(format!(
                "reach moves a {}-joint arm, `{}` has {} arm joints",
                GOAL.len(),
                robot.urdf_source,
                robot.home_arm.len()
            )));
        }
        *lock(&self.joints) = Joints {
            q: robot.home_arm.to_vec(),
            qd: vec![0.0; robot.home_arm.len()],
        };
        Ok(Some(KinematicJoints {
            joints: Arc::clone(&self.joints),
        }))
    }
}

/// The backend of [`Reach`]: each joint moves towards its target at most [`MAX_SPEED`].
#[derive(Debug)]
pub struct KinematicJoints {
    joints: Shared,
}

impl JointBackend for KinematicJoints {
    const NAME: &'static str = "reach-kinematic";

    fn read(&mut self) -> Result<(Vec<f64>, Vec<f64>), Error> {
        let j = lock(&self.joints);
        Ok((j.q.clone(), j.qd.clone()))
    }

    fn write(&mut self, targets: &[f64], dt: f64) -> Result<(), Error> {
        let mut j = lock(&self.joints);
        if targets.len() != j.q.len() || !dt.is_finite() || dt <= 0.0 {
            return Err(Error::invalid_input(format!(
                "{} targets for {} joints over dt = {dt}",
                targets.len(),
                j.q.len()
            )));
        }
        let step = MAX_SPEED * dt;
        let moved: Vec<f64> =
            j.q.iter()
                .zip(targets)
                .map(|(q, t)| q + (t - q).clamp(-step, step))
                .collect();
        j.qd = moved.iter().zip(&j.q).map(|(a, b)| (a - b) / dt).collect();
        j.q = moved;
        Ok(())
    }

    fn reset(&mut self, positions: &[f64]) -> Result<(), Error> {
        let mut j = lock(&self.joints);
        j.q = positions.to_vec();
        j.qd = vec![0.0; positions.len()];
        Ok(())
    }
}
