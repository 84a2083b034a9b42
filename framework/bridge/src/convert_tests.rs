//! Checks of the message conversions: values survive the round trip, and every malformed field
//! is refused with its name.

use std::sync::Arc;

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use skil_core::types::{SegmentLabel, SegmentLabels};

use super::*;

fn camera(
    w: u32,
    h: u32,
    depth: proto::PixelFormat,
    segmentation: bool,
) -> proto::CameraDescription {
    proto::CameraDescription {
        name: "front".into(),
        width: w,
        height: h,
        intrinsics: Some(proto::Intrinsics {
            fx: 50.0,
            fy: 50.0,
            cx: w as f64 / 2.0,
            cy: h as f64 / 2.0,
        }),
        camera_to_base: Some(pose_to(&Isometry3::identity())),
        depth_format: depth as i32,
        segmentation,
    }
}

fn description() -> proto::EnvDescription {
    proto::EnvDescription {
        protocol: PROTOCOL.into(),
        server: "test".into(),
        task: "reach".into(),
        control_hz: 80.0,
        max_steps: 100,
        cameras: vec![camera(4, 3, proto::PixelFormat::DepthF32Metres, true)],
        segment_labels: vec![proto::SegmentLabel {
            object: "ball".into(),
            part: String::new(),
        }],
        robot: Some(proto::RobotSpace {
            joint_names: vec!["a".into(), "b".into()],
            state_names: vec!["x".into()],
        }),
        action_space: Some(proto::ActionSpace {
            kind: proto::ActionKind::Vector as i32,
            dim: 2,
            low: vec![-1.0; 2],
            high: vec![1.0; 2],
            names: vec![],
        }),
        train_instances: 1,
        test_instances: 1,
        has_expert: true,
        object_names: vec!["ball".into()],
    }
}

fn image(w: u32, h: u32, format: proto::PixelFormat, data: Vec<u8>) -> Option<proto::Image> {
    Some(proto::Image {
        width: w,
        height: h,
        format: format as i32,
        data,
    })
}

fn observation(w: u32, h: u32) -> proto::CameraObservation {
    let n = (w * h) as usize;
    proto::CameraObservation {
        camera: "front".into(),
        rgb: image(
            w,
            h,
            proto::PixelFormat::Rgb8,
            (0..n * 3).map(|i| i as u8).collect(),
        ),
        depth: image(
            w,
            h,
            proto::PixelFormat::DepthF32Metres,
            (0..n)
                .flat_map(|i| (0.5 + i as f32).to_le_bytes())
                .collect(),
        ),
        segmentation: image(
            w,
            h,
            proto::PixelFormat::LabelU16,
            (0..n)
                .flat_map(|i| ((i % 2) as u16).to_le_bytes())
                .collect(),
        ),
        segment_poses: vec![proto::SegmentPose {
            id: 1,
            pose: Some(pose_to(&Isometry3::translation(0.1, 0.2, 0.3))),
        }],
    }
}

fn wire_field(e: BridgeError) -> String {
    match e {
        BridgeError::Wire { field, .. } => field,
        other => panic!("expected a wire error, got {other}"),
    }
}

#[test]
fn a_pose_survives_the_round_trip() {
    let pose = Isometry3::from_parts(
        Translation3::new(0.1, -0.2, 0.3),
        UnitQuaternion::from_euler_angles(0.3, -0.5, 1.2),
    );
    let back = pose_from("p", Some(&pose_to(&pose))).unwrap();
    assert!((back.translation.vector - pose.translation.vector).norm() < 1e-12);
    assert!(back.rotation.angle_to(&pose.rotation) < 1e-12);
}

#[test]
fn bad_poses_name_their_field() {
    let short = proto::Pose {
        position: vec![0.0, 0.0],
        orientation: vec![0.0, 0.0, 0.0, 1.0],
    };
    assert_eq!(
        wire_field(pose_from("p", Some(&short)).unwrap_err()),
        "p.position"
    );
    let nan = proto::Pose {
        position: vec![0.0, f64::NAN, 0.0],
        orientation: vec![0.0, 0.0, 0.0, 1.0],
    };
    assert_eq!(
        wire_field(pose_from("p", Some(&nan)).unwrap_err()),
        "p.position[1]"
    );
    let zero = proto::Pose {
        position: vec![0.0; 3],
        orientation: vec![0.0; 4],
    };
    assert_eq!(
        wire_field(pose_from("p", Some(&zero)).unwrap_err()),
        "p.orientation"
    );
    assert_eq!(wire_field(pose_from("p", None).unwrap_err()), "p");
}

#[test]
fn a_description_is_checked_field_by_field() {
    let info = EnvInfo::from_description(&description()).unwrap();
    assert_eq!(info.cameras[0].intrinsics.width, 4);
    assert_eq!(info.action.dim, 2);
    assert_eq!(info.labels.len(), 1);

    let mut d = description();
    d.protocol = "skil.v0".into();
    assert_eq!(
        wire_field(EnvInfo::from_description(&d).unwrap_err()),
        "EnvDescription.protocol"
    );
    let mut d = description();
    d.action_space.as_mut().unwrap().high.pop();
    assert_eq!(
        wire_field(EnvInfo::from_description(&d).unwrap_err()),
        "EnvDescription.action_space.high"
    );
    let mut d = description();
    d.cameras[0].depth_format = proto::PixelFormat::Rgb8 as i32;
    assert_eq!(
        wire_field(EnvInfo::from_description(&d).unwrap_err()),
        "EnvDescription.cameras[0].depth_format"
    );
    let mut d = description();
    d.cameras.clear();
    assert_eq!(
        wire_field(EnvInfo::from_description(&d).unwrap_err()),
        "EnvDescription.cameras"
    );
}

#[test]
fn a_camera_observation_becomes_the_frame_it_describes() {
    let info = EnvInfo::from_description(&description()).unwrap();
    let frame = frame_from(
        "obs",
        &observation(4, 3),
        &info.cameras[0],
        &info.labels,
        0.5,
    )
    .unwrap();
    frame.check().unwrap();
    assert_eq!(frame.rgb.as_slice()[5], 5);
    assert_eq!(frame.depth.as_slice()[7], 7.5);
    assert_eq!(frame.segmentation.as_ref().unwrap().as_slice()[3], 1);
    let pose = frame.segment_poses.as_ref().unwrap().get(1).unwrap();
    assert!((pose.translation.vector.z - 0.3).abs() < 1e-12);
    assert_eq!(frame.stamp, 0.5);
    // The framework's image messages decode to the same images.
    let again = proto::CameraObservation {
        rgb: Some(rgb_to(&frame.rgb)),
        depth: Some(depth_to(&frame.depth)),
        segmentation: Some(segmentation_to(frame.segmentation.as_ref().unwrap())),
        ..observation(4, 3)
    };
    let back = frame_from("obs", &again, &info.cameras[0], &info.labels, 0.5).unwrap();
    assert_eq!(back, frame);
}

#[test]
fn millimetre_depth_is_read_in_metres() {
    let mut d = description();
    d.cameras[0] = camera(2, 1, proto::PixelFormat::DepthU16Millimetres, false);
    let info = EnvInfo::from_description(&d).unwrap();
    let mut obs = observation(2, 1);
    obs.depth = image(
        2,
        1,
        proto::PixelFormat::DepthU16Millimetres,
        [1500u16, 0].iter().flat_map(|d| d.to_le_bytes()).collect(),
    );
    let frame = frame_from("obs", &obs, &info.cameras[0], &info.labels, 0.0).unwrap();
    assert_eq!(frame.depth.as_slice(), [1.5, 0.0]);
    assert!(frame.segmentation.is_none());
}

#[test]
fn malformed_images_name_their_field() {
    let info = EnvInfo::from_description(&description()).unwrap();
    let cam = &info.cameras[0];
    let labels = &info.labels;
    // A 63×64-style mistake: the wrong size.
    let mut obs = observation(4, 3);
    obs.rgb = observation(3, 3).rgb;
    let e = frame_from("obs", &obs, cam, labels, 0.0).unwrap_err();
    assert_eq!(wire_field(e), "obs.rgb");
    // Too few bytes for the size.
    let mut obs = observation(4, 3);
    obs.depth.as_mut().unwrap().data.pop();
    assert_eq!(
        wire_field(frame_from("obs", &obs, cam, labels, 0.0).unwrap_err()),
        "obs.depth.data"
    );
    // The wrong format.
    let mut obs = observation(4, 3);
    obs.segmentation.as_mut().unwrap().format = proto::PixelFormat::Rgb8 as i32;
    assert_eq!(
        wire_field(frame_from("obs", &obs, cam, labels, 0.0).unwrap_err()),
        "obs.segmentation.format"
    );
    // A segment id Describe did not label.
    let mut obs = observation(4, 3);
    obs.segmentation.as_mut().unwrap().data[0] = 7;
    assert_eq!(
        wire_field(frame_from("obs", &obs, cam, labels, 0.0).unwrap_err()),
        "obs.segmentation"
    );
    // A missing image.
    let mut obs = observation(4, 3);
    obs.rgb = None;
    assert_eq!(
        wire_field(frame_from("obs", &obs, cam, labels, 0.0).unwrap_err()),
        "obs.rgb"
    );
}

#[test]
fn robot_readings_are_checked_against_the_declared_joints() {
    let info = EnvInfo::from_description(&description()).unwrap();
    let ok = proto::RobotObservation {
        joint_positions: vec![0.1, 0.2],
        state: vec![1.0],
        ..Default::default()
    };
    let r = robot_from("robot", Some(&ok), &info).unwrap();
    assert_eq!(r.velocities, [0.0, 0.0]);
    let short = proto::RobotObservation {
        joint_positions: vec![0.1],
        ..ok.clone()
    };
    assert_eq!(
        wire_field(robot_from("robot", Some(&short), &info).unwrap_err()),
        "robot.joint_positions"
    );
    let nan = proto::RobotObservation {
        state: vec![f64::NAN],
        ..ok.clone()
    };
    assert_eq!(
        wire_field(robot_from("robot", Some(&nan), &info).unwrap_err()),
        "robot.state[0]"
    );
}

#[test]
fn labels_keep_their_ids() {
    let labels = Arc::new(SegmentLabels::new(vec![SegmentLabel {
        object: "ball".into(),
        part: String::new(),
    }]));
    let info = EnvInfo::from_description(&description()).unwrap();
    assert_eq!(info.labels, labels);
}
