//! Criterion benchmark of the safety guard on the Panda:
//! `cargo bench -p skil-safety --bench guard`.
//!
//! - `guard_check/*`: [`SafetyGuard::check`] of one command of a 10 Hz loop against a scene with
//!   the table and ten obstacles (box, sphere and cylinder), including the IK-consistency check,
//!   speed limits, workspace box and the swept-path collision checks.

use std::f64::consts::FRAC_PI_2;
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use skil_core::types::{Command, GripperCommand, RobotState};
use skil_kinematics::RobotModel;
use skil_kinematics::fixtures::panda;
use skil_safety::{CommandGuard, Obstacle, SafetyConfig, SafetyGuard, Verdict, WorkspaceBox};

const READY: [f64; 7] = [0.0, -0.3, 0.0, -2.2, 0.0, 1.9, 0.785];

fn obstacles() -> Vec<Obstacle> {
    let b = |size: [f64; 3], position: [f64; 3], yaw: f64| Obstacle::Box {
        size,
        position,
        rpy: [0.0, 0.0, yaw],
    };
    let s = |radius: f64, position: [f64; 3]| Obstacle::Sphere { radius, position };
    let c = |radius: f64, length: f64, position: [f64; 3], roll: f64| Obstacle::Cylinder {
        radius,
        length,
        position,
        rpy: [roll, 0.0, 0.0],
    };
    vec![
        b([0.3, 0.3, 0.2], [0.55, 0.3, 0.1], 0.0),
        b([0.1, 0.3, 0.05], [0.5, -0.35, 0.75], 0.0),
        s(0.1, [0.3, -0.45, 0.3]),
        s(0.08, [-0.3, 0.45, 0.6]),
        c(0.05, 0.6, [0.75, -0.3, 0.3], 0.0),
        c(0.04, 0.5, [-0.45, -0.3, 0.5], FRAC_PI_2),
        b([0.2, 0.2, 0.4], [-0.55, 0.0, 0.2], 0.0),
        s(0.06, [0.0, 0.55, 0.95]),
        b([0.5, 0.05, 0.3], [0.2, 0.65, 0.3], 0.3),
        c(0.1, 0.1, [0.0, -0.6, 0.2], 0.0),
    ]
}

fn state(model: &RobotModel, q: &[f64]) -> RobotState {
    RobotState {
        joint_positions: q.to_vec(),
        joint_velocities: vec![0.0; q.len()],
        ee_pose: model.tcp_pose(q).expect("FK"),
        gripper_width: Some(0.04),
        hand_joints: Vec::new(),
        stamp: 0.0,
    }
}

fn bench_guard(c: &mut Criterion) {
    let model = panda();
    let config = SafetyConfig {
        workspace: Some(WorkspaceBox {
            min: [-1.0, -1.0, 0.0],
            max: [1.0, 1.0, 1.4],
        }),
        margin: 0.02,
        max_ee_speed: Some(1.0),
        max_joint_speed: Some(2.0),
        obstacles: obstacles(),
        table_height: Some(0.0),
        tick_period: 0.1,
        ..SafetyConfig::default()
    };
    let mut guard = SafetyGuard::new(model.clone(), config).expect("guard");
    let s = state(&model, &READY);
    // A typical 10 Hz command: every joint moves, the largest by 0.1 rad (1 rad/s).
    let step = [0.05, -0.05, 0.05, 0.1, 0.05, -0.05, 0.1];
    let goal: Vec<f64> = READY.iter().zip(step).map(|(a, d)| a + d).collect();
    let accept = Command {
        joint_targets: goal.clone(),
        hand_targets: Vec::new(),
        ee_target: Some(model.tcp_pose(&goal).expect("FK")),
        gripper: Some(GripperCommand::Width(0.06)),
    };
    assert_eq!(
        guard.check(&s, &accept),
        Verdict::Accept,
        "the benchmark command must pass"
    );
    let fast: Vec<f64> = READY.iter().zip(step).map(|(a, d)| a + 4.0 * d).collect();
    let clamp = Command {
        ee_target: Some(model.tcp_pose(&fast).expect("FK")),
        joint_targets: fast,
        ..accept.clone()
    };
    assert!(
        matches!(guard.check(&s, &clamp), Verdict::Clamp { .. }),
        "the fast command must be scaled down"
    );
    let mut group = c.benchmark_group("guard_check");
    group.bench_function("panda_10_obstacles_accept", |b| {
        b.iter(|| guard.check(black_box(&s), black_box(&accept)))
    });
    group.bench_function("panda_10_obstacles_speed_clamp", |b| {
        b.iter(|| guard.check(black_box(&s), black_box(&clamp)))
    });
    group.finish();
}

criterion_group!(benches, bench_guard);
criterion_main!(benches);
