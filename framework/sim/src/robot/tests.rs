//! A grasp holds by friction alone: the Franka closes on a cylinder, lifts it, and drops it
//! when it opens.

use std::path::Path;

use nalgebra::{Isometry3, Vector3};
use skil_core::plugin::JointBackend;
use skil_core::plugin::{EpisodeSetup, Split};
use skil_core::spec::TaskSpec;
use skil_kinematics::{FingerLayout, GripperLayout, IkOptions, ModelLayout, RobotModel};

use crate::env::SimEnvironment;

const HOME: [f64; 7] = [
    0.0,
    -std::f64::consts::FRAC_PI_4,
    0.0,
    -3.0 * std::f64::consts::FRAC_PI_4,
    0.0,
    std::f64::consts::FRAC_PI_2,
    std::f64::consts::FRAC_PI_4,
];

fn panda() -> RobotModel {
    let finger = |joint: &str| FingerLayout {
        joint: joint.into(),
        offset: 0.0,
        per_width: 0.5,
    };
    let layout = ModelLayout {
        tcp_link: Some("panda_hand_tcp".into()),
        gripper: Some(GripperLayout {
            fingers: vec![finger("panda_finger_joint1"), finger("panda_finger_joint2")],
            max_width: 0.08,
        }),
    };
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../robots/franka/urdf/panda.urdf");
    RobotModel::from_urdf_file(&path, &layout).unwrap()
}

const SPEC: &str = r#"
[task]
name = "grasp"
control_hz = 10
[robot]
plugin = "franka"
[camera]
width = 64
height = 64
fov_y_deg = 55.0
position = [1.05, 0.0, 0.75]
look_at = [0.5, 0.0, 0.0]
[scene]
table = { size = [1.0, 1.0, 0.04], position = [0.5, 0.0, 0.0] }
physics = { dt = 0.002, substeps = 50 }
[[scene.objects]]
name = "can"
category = "cylinder"
params = { size = 0.04 }
position = { x = [0.5, 0.5], y = [0.0, 0.0] }
"#;

struct Rig {
    env: SimEnvironment,
    backend: crate::robot::SimJointBackend,
    model: RobotModel,
    arm: Vec<f64>,
    width: f64,
}

impl Rig {
    fn new() -> Self {
        let spec = TaskSpec::parse_str(SPEC, Path::new("grasp.toml")).unwrap();
        let mut env = SimEnvironment::from_spec(&spec).unwrap();
        let model = panda();
        let full = model.full_configuration(&HOME, Some(0.08), &[]).unwrap();
        let mut backend = env.attach_robot(model.clone(), &full).unwrap();
        use skil_core::plugin::Environment;
        env.reset(&EpisodeSetup {
            seed: 0,
            split: Split::Train,
            situation: 0,
            instance: None,
        })
        .unwrap();
        backend.reset(&full).unwrap();
        Self {
            env,
            backend,
            model,
            arm: HOME.to_vec(),
            width: 0.08,
        }
    }

    /// Runs one 0.1 s tick with the TCP commanded to `tcp` and the gripper to `width`.
    fn tick(&mut self, tcp: &Isometry3<f64>, width: f64) {
        let ik = self
            .model
            .solve_ik(tcp, &self.arm, &IkOptions::default())
            .unwrap();
        self.arm = ik.joints;
        self.width = width;
        let full = self
            .model
            .full_configuration(&self.arm, Some(width), &[])
            .unwrap();
        self.backend.write(&full, 0.1).unwrap();
        self.env.step_world(0.1);
    }

    /// Moves the TCP in a straight line to `to` over `ticks` ticks.
    fn move_to(&mut self, from: Vector3<f64>, to: Vector3<f64>, ticks: u32, down: &Isometry3<f64>) {
        for k in 1..=ticks {
            let p = from + (to - from) * (f64::from(k) / f64::from(ticks));
            let pose = Isometry3::from_parts(p.into(), down.rotation);
            self.tick(&pose, self.width);
        }
    }

    fn can_z(&self) -> f64 {
        self.env.scene().frame_pose("can").unwrap().translation.z
    }

    fn measured_width(&mut self) -> f64 {
        let (q, _) = self.backend.read().unwrap();
        q[7] + q[8]
    }
}

#[test]
fn a_grasped_cylinder_lifts_with_the_gripper_and_drops_when_it_opens() {
    let mut rig = Rig::new();
    let down = rig.model.tcp_pose(&HOME).unwrap();
    let above = Vector3::new(0.5, 0.0, 0.15);
    let at = Vector3::new(0.5, 0.0, 0.012);
    let high = Vector3::new(0.5, 0.0, 0.2);
    // From home to above the can, then down around it, gripper open.
    rig.move_to(down.translation.vector, above, 10, &down);
    rig.move_to(above, at, 10, &down);
    assert!(
        rig.can_z().abs() < 0.005,
        "the fingers knocked the can: z {}",
        rig.can_z()
    );
    // Close: the fingers stop on the can (4 cm), not at 0.
    for _ in 0..5 {
        rig.tick(&Isometry3::from_parts(at.into(), down.rotation), 0.0);
    }
    let w = rig.measured_width();
    assert!((w - 0.04).abs() < 0.006, "closed on the can at width {w}");
    // Lift: friction carries the can.
    rig.move_to(at, high, 10, &down);
    let z = rig.can_z();
    assert!(z > 0.15, "the can stayed behind (z {z})");
    // Open: it drops back onto the table.
    for _ in 0..10 {
        rig.tick(&Isometry3::from_parts(high.into(), down.rotation), 0.08);
    }
    let z = rig.can_z();
    assert!(
        z < 0.05,
        "the can did not fall when the gripper opened (z {z})"
    );
}

#[test]
fn the_robot_is_rendered_and_segmented_by_link() {
    let mut rig = Rig::new();
    let down = rig.model.tcp_pose(&HOME).unwrap();
    rig.move_to(
        down.translation.vector,
        Vector3::new(0.5, 0.0, 0.15),
        5,
        &down,
    );
    let f = rig.env.render_frame();
    let hand = rig.env.segments().ids_of("robot.panda_hand").unwrap()[0];
    let seen = f
        .segmentation
        .unwrap()
        .as_slice()
        .iter()
        .filter(|&&id| id == hand)
        .count();
    assert!(seen > 0, "the hand is in view of the tabletop camera");
}
