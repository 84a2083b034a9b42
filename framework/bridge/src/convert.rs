//! Messages of `skil.v1` to and from the framework's types, checked field by field: every
//! length against what `Describe` declared, every number for finiteness. Errors name the field
//! (`StepReply.observation.cameras[0].rgb: 63×64 image, the camera is 64×64`).

use std::sync::Arc;

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use skil_core::types::{
    CameraExtrinsics, CameraFrame, CameraIntrinsics, DepthImage, RgbImage, SegmentLabel,
    SegmentLabels, SegmentPoses, SegmentationImage,
};

use crate::error::{BridgeError, BridgeResult};
use crate::proto;

/// The protocol version this crate speaks (`EnvDescription.protocol`).
pub const PROTOCOL: &str = "skil.v1";

/// A pose message as an isometry; `field` names it in errors.
pub fn pose_from(field: &str, pose: Option<&proto::Pose>) -> BridgeResult<Isometry3<f64>> {
    let pose = pose.ok_or_else(|| BridgeError::wire(field, "missing"))?;
    let [x, y, z] = finite_array::<3>(&format!("{field}.position"), &pose.position)?;
    let [qx, qy, qz, qw] = finite_array::<4>(&format!("{field}.orientation"), &pose.orientation)?;
    let q = Quaternion::new(qw, qx, qy, qz);
    if q.norm() < 1e-6 {
        return Err(BridgeError::wire(
            format!("{field}.orientation"),
            "is not a rotation (a zero quaternion)",
        ));
    }
    Ok(Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_quaternion(q),
    ))
}

/// An isometry as a pose message.
pub fn pose_to(pose: &Isometry3<f64>) -> proto::Pose {
    let t = pose.translation.vector;
    let q = pose.rotation.coords; // [i, j, k, w]
    proto::Pose {
        position: vec![t.x, t.y, t.z],
        orientation: vec![q[0], q[1], q[2], q[3]],
    }
}

fn finite_array<const N: usize>(field: &str, values: &[f64]) -> BridgeResult<[f64; N]> {
    let a: [f64; N] = values.try_into().map_err(|_| {
        BridgeError::wire(field, format!("has {} values, expected {N}", values.len()))
    })?;
    check_finite(field, &a)?;
    Ok(a)
}

/// Fails at the first non-finite value of `values`, naming its index.
pub fn check_finite(field: &str, values: &[f64]) -> BridgeResult<()> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(BridgeError::wire(
            format!("{field}[{i}]"),
            format!("is {}, expected a finite number", values[i]),
        )),
        None => Ok(()),
    }
}

/// The action space of `StepRequest`.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionSpec {
    /// What `StepRequest.action` means.
    pub kind: proto::ActionKind,
    /// Length of one action.
    pub dim: usize,
    /// Lower bounds.
    pub low: Vec<f64>,
    /// Upper bounds.
    pub high: Vec<f64>,
}

/// One camera as the env described it.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraSetup {
    /// Its name.
    pub name: String,
    /// Its intrinsics (with the image size).
    pub intrinsics: CameraIntrinsics,
    /// Its pose in the robot base frame.
    pub extrinsics: CameraExtrinsics,
    /// How its depth arrives.
    pub depth_format: proto::PixelFormat,
    /// Whether its observations carry segmentation.
    pub segmentation: bool,
}

/// What `EnvService.Describe` declared, checked.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvInfo {
    /// The server's name and version.
    pub server: String,
    /// The env's task name.
    pub task: String,
    /// Control ticks per second.
    pub control_hz: f64,
    /// The env's episode cap (0: none).
    pub max_steps: u32,
    /// The cameras, in observation order.
    pub cameras: Vec<CameraSetup>,
    /// Names of the segmentation ids.
    pub labels: Arc<SegmentLabels>,
    /// Joints reported in observations, in order.
    pub joint_names: Vec<String>,
    /// Names of the env's own state vector.
    pub state_names: Vec<String>,
    /// The action space.
    pub action: ActionSpec,
    /// Instances per split.
    pub train_instances: u32,
    /// Instances of the test split.
    pub test_instances: u32,
    /// Whether `ExpertAction` answers.
    pub has_expert: bool,
    /// Objects whose poses observations carry.
    pub object_names: Vec<String>,
}

impl EnvInfo {
    /// Checks a description: the protocol version, at least one camera with a size, finite
    /// intrinsics and a pose, a known depth format, an action space with matching bounds.
    pub fn from_description(d: &proto::EnvDescription) -> BridgeResult<Self> {
        let f = "EnvDescription";
        if d.protocol != PROTOCOL {
            return Err(BridgeError::wire(
                format!("{f}.protocol"),
                format!(
                    "is {:?}; this skil speaks {PROTOCOL:?} (update the server or skil)",
                    d.protocol
                ),
            ));
        }
        if !(d.control_hz.is_finite() && d.control_hz > 0.0) {
            return Err(BridgeError::wire(
                format!("{f}.control_hz"),
                format!("is {}, expected > 0", d.control_hz),
            ));
        }
        if d.cameras.is_empty() {
            return Err(BridgeError::wire(
                format!("{f}.cameras"),
                "is empty; skil needs one camera",
            ));
        }
        let cameras = d
            .cameras
            .iter()
            .enumerate()
            .map(|(i, c)| camera_from(&format!("{f}.cameras[{i}]"), c))
            .collect::<BridgeResult<Vec<_>>>()?;
        let robot = d.robot.clone().unwrap_or_default();
        let a = d
            .action_space
            .as_ref()
            .ok_or_else(|| BridgeError::wire(format!("{f}.action_space"), "missing"))?;
        let dim = a.dim as usize;
        if dim == 0 {
            return Err(BridgeError::wire(format!("{f}.action_space.dim"), "is 0"));
        }
        for (name, bounds) in [("low", &a.low), ("high", &a.high)] {
            let field = format!("{f}.action_space.{name}");
            if bounds.len() != dim {
                return Err(BridgeError::wire(
                    field,
                    format!("has {} values, the action has {dim}", bounds.len()),
                ));
            }
        }
        if let Some(i) =
            (0..dim).find(|&i| a.low[i].is_nan() || a.high[i].is_nan() || a.low[i] > a.high[i])
        {
            return Err(BridgeError::wire(
                format!("{f}.action_space"),
                format!("bound {i} is [{}, {}]", a.low[i], a.high[i]),
            ));
        }
        let kind = proto::ActionKind::try_from(a.kind).map_err(|_| {
            BridgeError::wire(
                format!("{f}.action_space.kind"),
                format!("{} is not an ActionKind", a.kind),
            )
        })?;
        if kind == proto::ActionKind::JointPositions && dim != robot.joint_names.len() {
            return Err(BridgeError::wire(
                format!("{f}.action_space.dim"),
                format!(
                    "is {dim}, but joint-position actions need one per joint of robot.joint_names ({})",
                    robot.joint_names.len()
                ),
            ));
        }
        let labels = d
            .segment_labels
            .iter()
            .map(|l| SegmentLabel {
                object: l.object.clone(),
                part: l.part.clone(),
            })
            .collect();
        Ok(Self {
            server: d.server.clone(),
            task: d.task.clone(),
            control_hz: d.control_hz,
            max_steps: d.max_steps,
            cameras,
            labels: Arc::new(SegmentLabels::new(labels)),
            joint_names: robot.joint_names,
            state_names: robot.state_names,
            action: ActionSpec {
                kind,
                dim,
                low: a.low.clone(),
                high: a.high.clone(),
            },
            train_instances: d.train_instances,
            test_instances: d.test_instances,
            has_expert: d.has_expert,
            object_names: d.object_names.clone(),
        })
    }

    /// The index of the camera called `name`, or the first camera for `None`.
    pub fn camera_index(&self, name: Option<&str>) -> Result<usize, String> {
        match name {
            None => Ok(0),
            Some(n) => self
                .cameras
                .iter()
                .position(|c| c.name == n)
                .ok_or_else(|| {
                    let names: Vec<&str> = self.cameras.iter().map(|c| c.name.as_str()).collect();
                    format!("the env has no camera {n:?}; it has {names:?}")
                }),
        }
    }
}

fn camera_from(field: &str, c: &proto::CameraDescription) -> BridgeResult<CameraSetup> {
    if c.width == 0 || c.height == 0 {
        return Err(BridgeError::wire(
            field,
            format!("image size {}×{} is empty", c.width, c.height),
        ));
    }
    let k = c
        .intrinsics
        .as_ref()
        .ok_or_else(|| BridgeError::wire(format!("{field}.intrinsics"), "missing"))?;
    check_finite(&format!("{field}.intrinsics"), &[k.fx, k.fy, k.cx, k.cy])?;
    if k.fx <= 0.0 || k.fy <= 0.0 {
        return Err(BridgeError::wire(
            format!("{field}.intrinsics"),
            format!("focal lengths must be > 0, got fx {} fy {}", k.fx, k.fy),
        ));
    }
    let depth_format = proto::PixelFormat::try_from(c.depth_format)
        .ok()
        .filter(|p| {
            matches!(
                p,
                proto::PixelFormat::DepthF32Metres | proto::PixelFormat::DepthU16Millimetres
            )
        })
        .ok_or_else(|| {
            BridgeError::wire(
                format!("{field}.depth_format"),
                format!(
                    "{} is not a depth format (PIXEL_FORMAT_DEPTH_F32_METRES or \
                     PIXEL_FORMAT_DEPTH_U16_MILLIMETRES)",
                    c.depth_format
                ),
            )
        })?;
    Ok(CameraSetup {
        name: c.name.clone(),
        intrinsics: CameraIntrinsics {
            fx: k.fx,
            fy: k.fy,
            cx: k.cx,
            cy: k.cy,
            width: c.width,
            height: c.height,
        },
        extrinsics: CameraExtrinsics {
            camera_to_base: pose_from(
                &format!("{field}.camera_to_base"),
                c.camera_to_base.as_ref(),
            )?,
        },
        depth_format,
        segmentation: c.segmentation,
    })
}

/// The bytes of `image`, checked against the camera's size and `format`.
fn pixels<'a>(
    field: &str,
    image: Option<&'a proto::Image>,
    camera: &CameraSetup,
    format: proto::PixelFormat,
    bytes_per_pixel: usize,
) -> BridgeResult<&'a [u8]> {
    let image = image.ok_or_else(|| BridgeError::wire(field, "missing"))?;
    let (w, h) = (camera.intrinsics.width, camera.intrinsics.height);
    if (image.width, image.height) != (w, h) {
        return Err(BridgeError::wire(
            field,
            format!(
                "{}×{} image, camera {:?} is {w}×{h}",
                image.width, image.height, camera.name
            ),
        ));
    }
    if image.format != format as i32 {
        return Err(BridgeError::wire(
            format!("{field}.format"),
            format!("is {}, expected {}", image.format, format.as_str_name()),
        ));
    }
    let expected = w as usize * h as usize * bytes_per_pixel;
    if image.data.len() != expected {
        return Err(BridgeError::wire(
            format!("{field}.data"),
            format!(
                "has {} bytes, a {w}×{h} {} image has {expected}",
                image.data.len(),
                format.as_str_name()
            ),
        ));
    }
    Ok(&image.data)
}

/// The camera frame in one camera observation.
pub fn frame_from(
    field: &str,
    obs: &proto::CameraObservation,
    camera: &CameraSetup,
    labels: &Arc<SegmentLabels>,
    time: f64,
) -> BridgeResult<CameraFrame> {
    let (w, h) = (camera.intrinsics.width, camera.intrinsics.height);
    let wire = |f: &str, e: skil_core::types::ShapeError| BridgeError::wire(f, e.to_string());
    let rgb_field = format!("{field}.rgb");
    let rgb = pixels(
        &rgb_field,
        obs.rgb.as_ref(),
        camera,
        proto::PixelFormat::Rgb8,
        3,
    )?;
    let rgb = RgbImage::from_raw(w, h, rgb.to_vec()).map_err(|e| wire(&rgb_field, e))?;
    let depth_field = format!("{field}.depth");
    let depth = match camera.depth_format {
        proto::PixelFormat::DepthU16Millimetres => pixels(
            &depth_field,
            obs.depth.as_ref(),
            camera,
            camera.depth_format,
            2,
        )?
        .chunks_exact(2)
        .map(|b| f32::from(u16::from_le_bytes([b[0], b[1]])) / 1000.0)
        .collect(),
        _ => pixels(
            &depth_field,
            obs.depth.as_ref(),
            camera,
            camera.depth_format,
            4,
        )?
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect(),
    };
    let depth = DepthImage::from_raw(w, h, depth).map_err(|e| wire(&depth_field, e))?;
    let segmentation = if camera.segmentation {
        let seg_field = format!("{field}.segmentation");
        let ids: Vec<u16> = pixels(
            &seg_field,
            obs.segmentation.as_ref(),
            camera,
            proto::PixelFormat::LabelU16,
            2,
        )?
        .chunks_exact(2)
        .map(|b| u16::from_le_bytes([b[0], b[1]]))
        .collect();
        if let Some(&bad) = ids.iter().find(|&&id| usize::from(id) > labels.len()) {
            return Err(BridgeError::wire(
                seg_field,
                format!(
                    "holds segment id {bad}, but Describe labelled only ids 1..={}",
                    labels.len()
                ),
            ));
        }
        Some(SegmentationImage::from_raw(w, h, ids).map_err(|e| wire(&seg_field, e))?)
    } else {
        None
    };
    let segment_poses = if obs.segment_poses.is_empty() {
        None
    } else {
        let mut poses = vec![None; labels.len()];
        for (i, p) in obs.segment_poses.iter().enumerate() {
            let f = format!("{field}.segment_poses[{i}]");
            let slot = usize::try_from(p.id)
                .ok()
                .and_then(|id| id.checked_sub(1))
                .filter(|&k| k < poses.len())
                .ok_or_else(|| {
                    BridgeError::wire(
                        format!("{f}.id"),
                        format!(
                            "{} is not a labelled segment id (1..={})",
                            p.id,
                            labels.len()
                        ),
                    )
                })?;
            poses[slot] = Some(pose_from(&format!("{f}.pose"), p.pose.as_ref())?);
        }
        Some(SegmentPoses::new(poses))
    };
    Ok(CameraFrame {
        rgb,
        depth,
        segmentation,
        labels: Some(labels.clone()),
        segment_poses,
        intrinsics: camera.intrinsics,
        extrinsics: camera.extrinsics,
        stamp: time,
    })
}

/// The robot part of an observation, checked against the declared joints.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RobotReading {
    /// Joint positions, `EnvInfo::joint_names` order.
    pub positions: Vec<f64>,
    /// Joint velocities, same order (zeros when the env sends none).
    pub velocities: Vec<f64>,
    /// The measured TCP pose, when the env sends one.
    pub tcp: Option<Isometry3<f64>>,
    /// The measured gripper opening, metres, when the env sends one.
    pub gripper_width: Option<f64>,
}

/// The joints of `robot`, checked against `info`.
pub fn robot_from(
    field: &str,
    robot: Option<&proto::RobotObservation>,
    info: &EnvInfo,
) -> BridgeResult<RobotReading> {
    let n = info.joint_names.len();
    let empty = proto::RobotObservation::default();
    let robot = robot.unwrap_or(&empty);
    let check_len = |name: &str, v: &[f64], allow_empty: bool| -> BridgeResult<()> {
        if v.len() == n || (allow_empty && v.is_empty()) {
            Ok(())
        } else {
            Err(BridgeError::wire(
                format!("{field}.{name}"),
                format!("has {} values, Describe declared {n} joints", v.len()),
            ))
        }
    };
    check_len("joint_positions", &robot.joint_positions, false)?;
    check_len("joint_velocities", &robot.joint_velocities, true)?;
    check_finite(&format!("{field}.joint_positions"), &robot.joint_positions)?;
    check_finite(
        &format!("{field}.joint_velocities"),
        &robot.joint_velocities,
    )?;
    check_finite(&format!("{field}.state"), &robot.state)?;
    if !info.state_names.is_empty() && robot.state.len() != info.state_names.len() {
        return Err(BridgeError::wire(
            format!("{field}.state"),
            format!(
                "has {} values, Describe named {}",
                robot.state.len(),
                info.state_names.len()
            ),
        ));
    }
    if let Some(w) = robot.gripper_width {
        check_finite(&format!("{field}.gripper_width"), &[w])?;
    }
    let tcp = match &robot.tcp_pose {
        Some(p) => Some(pose_from(&format!("{field}.tcp_pose"), Some(p))?),
        None => None,
    };
    let velocities = if robot.joint_velocities.is_empty() {
        vec![0.0; n]
    } else {
        robot.joint_velocities.clone()
    };
    Ok(RobotReading {
        positions: robot.joint_positions.clone(),
        velocities,
        tcp,
        gripper_width: robot.gripper_width,
    })
}

/// An RGB image message.
pub fn rgb_to(image: &RgbImage) -> proto::Image {
    proto::Image {
        width: image.width(),
        height: image.height(),
        format: proto::PixelFormat::Rgb8 as i32,
        data: image.as_slice().to_vec(),
    }
}

/// A float32 metric depth image message.
pub fn depth_to(image: &DepthImage) -> proto::Image {
    proto::Image {
        width: image.width(),
        height: image.height(),
        format: proto::PixelFormat::DepthF32Metres as i32,
        data: image
            .as_slice()
            .iter()
            .flat_map(|d| d.to_le_bytes())
            .collect(),
    }
}

/// A segmentation image message.
pub fn segmentation_to(image: &SegmentationImage) -> proto::Image {
    proto::Image {
        width: image.width(),
        height: image.height(),
        format: proto::PixelFormat::LabelU16 as i32,
        data: image
            .as_slice()
            .iter()
            .flat_map(|d| d.to_le_bytes())
            .collect(),
    }
}

#[cfg(test)]
#[path = "convert_tests.rs"]
mod tests;
