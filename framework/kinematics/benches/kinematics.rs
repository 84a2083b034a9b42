//! Criterion benchmarks of inverse kinematics on the Panda:
//! `cargo bench -p skil-kinematics --bench kinematics`.
//!
//! - `ik_solve/*`: one full-pose IK solve with the default options, from the current
//!   configuration (the control-loop case) and from a far seed (restarts needed).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use skil_kinematics::{FingerLayout, GripperLayout, IkOptions, ModelLayout, RobotModel};

const READY: [f64; 7] = [0.0, -0.3, 0.0, -2.2, 0.0, 1.9, 0.785];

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
    let urdf = include_str!("../../../robots/franka/urdf/panda.urdf");
    RobotModel::from_urdf_str(urdf, "robots/franka/urdf/panda.urdf", &layout)
        .expect("the Panda URDF loads")
}

fn bench_ik(c: &mut Criterion) {
    let model = panda();
    let step = [0.05, -0.05, 0.05, 0.1, 0.05, -0.05, 0.1];
    let goal: Vec<f64> = READY.iter().zip(step).map(|(a, d)| a + d).collect();
    let target = model.tcp_pose(&goal).expect("FK");
    let options = IkOptions::default();
    let mut group = c.benchmark_group("ik_solve");
    group.bench_function("panda_from_current_configuration", |b| {
        b.iter(|| model.solve_ik(black_box(&target), &READY, &options))
    });
    let far = [1.5, 1.0, -1.5, -0.5, 2.0, 3.0, -2.0];
    group.bench_function("panda_from_far_seed", |b| {
        b.iter(|| model.solve_ik(black_box(&target), &far, &options))
    });
    group.finish();
}

criterion_group!(benches, bench_ik);
criterion_main!(benches);
