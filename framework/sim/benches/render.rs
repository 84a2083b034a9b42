//! Simulator timings on the pick-mouse scene with the Franka in it: one 128×128 and one 224×224
//! RGB-D render, one control tick of physics (50 steps of 2 ms), and a full tick (physics +
//! render). Targets: a full tick with a 128² render at ≥ 100 ticks/s, 224² at ≥ 30.
//!
//! `cargo bench -p skil-sim --bench render`

use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use skil_core::plugin::JointBackend;
use skil_core::plugin::{Environment, EpisodeSetup, Split};
use skil_core::spec::TaskSpec;
use skil_core::types::CameraIntrinsics;
use skil_kinematics::{FingerLayout, GripperLayout, ModelLayout, RobotModel};
use skil_sim::{RayCamera, SimEnvironment};

const HOME: [f64; 7] = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785];

fn scene(size: u32) -> SimEnvironment {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let spec = TaskSpec::load(&root.join("tasks/real/pick_mouse.toml")).expect("pick_mouse spec");
    let mut env = SimEnvironment::from_spec(&spec).expect("pick_mouse scene");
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
    let model = RobotModel::from_urdf_file(&root.join("robots/franka/urdf/panda.urdf"), &layout)
        .expect("panda URDF");
    let home = model
        .full_configuration(&HOME, Some(0.08), &[])
        .expect("home");
    let mut backend = env.attach_robot(model, &home).expect("robot");
    env.reset(&EpisodeSetup {
        seed: 1,
        split: Split::Train,
        situation: 3,
        instance: None,
    })
    .expect("reset");
    backend.reset(&home).expect("robot reset");
    let e = *env.camera().extrinsics();
    let fov = spec
        .camera
        .as_ref()
        .and_then(|c| c.fov_y_deg)
        .unwrap_or(55.0);
    env.set_camera(RayCamera::new(
        CameraIntrinsics::from_fov_y(size, size, fov),
        e,
    ));
    env.step_world(0.1);
    env
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("sim");
    g.sample_size(30);
    for size in [128u32, 224] {
        let mut env = scene(size);
        g.bench_function(format!("render_{size}"), |b| b.iter(|| env.render_frame()));
        g.bench_function(format!("tick_{size}"), |b| {
            b.iter(|| {
                env.step_world(0.1);
                env.render_frame()
            })
        });
    }
    let mut env = scene(128);
    g.bench_function("physics_tick_50_steps", |b| b.iter(|| env.step_world(0.1)));
    // The expert moving the arm through the whole task: expert, IK, guard, HAL, physics and a
    // render per tick, as `skil collect` runs it.
    for size in [128u32, 224] {
        let mut task = expert_task(size);
        let setup = EpisodeSetup {
            seed: 1,
            split: Split::Train,
            situation: 0,
            instance: None,
        };
        task.reset(&setup).expect("reset");
        g.bench_function(format!("expert_tick_{size}"), |b| {
            b.iter(|| {
                let end = task.runtime_mut().tick();
                let running = matches!(
                    task.expert().map(skil_sim::ExpertProgress::status),
                    Some(skil_sim::ExpertStatus::Running { .. })
                );
                if end.is_some() || !running {
                    task.reset(&setup).expect("reset");
                }
                end
            })
        });
    }
    g.finish();
}

/// The pick-mouse task with its Franka, camera resized to `size`².
fn expert_task(size: u32) -> skil_sim::SimRun {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let spec = TaskSpec::load(&root.join("tasks/real/pick_mouse.toml")).expect("pick_mouse spec");
    let registry = skil_core::plugin::Registry::new();
    skil_robot_franka::register(&registry).expect("franka");
    let task = skil_sim::SimRun::from_spec(&spec, &registry).expect("pick_mouse task");
    let mut env = task.env();
    let e = *env.camera().extrinsics();
    env.set_camera(RayCamera::new(
        CameraIntrinsics::from_fov_y(size, size, 55.0),
        e,
    ));
    drop(env);
    task
}

criterion_group!(benches, bench);
criterion_main!(benches);
